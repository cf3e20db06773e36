//! The energy manager (EM): builds the architecture from its configuration and splits each
//! step's bus demand among the modules, so that the books balance exactly.
//!
//! Every strategy uses a wayside supply first where the track offers one (it also recharges
//! the storage from it), then:
//! - `primary_only`: the engine or fuel cell covers the rest; storage only buffers what it must;
//! - `catenary_first` / `storage_first`: storage covers the rest down to its reserve
//!   (`soc_target`); below it the primary source supports and recharges;
//! - `charge_sustaining`: the engine holds the storage around `soc_target` (proportional control
//!   with time constant `soc_time_constant_s`) and is stopped when little is asked and the
//!   storage is above target; storage covers peaks and takes braking energy;
//! - `fc_follow_soc`: the fuel cell's power is set from the buffer's SOC (ramp-limited); the
//!   buffer covers the difference.
//!
//! Surplus that neither storage nor a receptive line can take goes to the backup brake.

use super::{
    ArchitectureFile, Auxiliaries, BackupBrake, Battery, Diesel, ExternalSupply, Flow, Flywheel, FuelCell, Limits,
    ModuleKind, ModuleTotals, PowerModule, StepContext, StrategyName, Supercapacitor, Transmission,
};
use crate::track::SupplyType;

/// The paper's propulsion-unit mass limit (3.2, from EcoTrain: axle loads), used when a
/// vehicle file sets none. It applies to the traction drive (`[power.propulsion]`).
pub const DEFAULT_PU_MASS_LIMIT_KG: f64 = 5000.0;

/// Why an architecture cannot run: names the module, the limit and the value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{module}: {message}")]
pub struct ArchitectureError {
    pub module: String,
    pub message: String,
}

/// The validated architecture: what the design framework and the driving model agree on.
#[derive(Debug, Clone)]
pub struct Architecture {
    pub file: ArchitectureFile,
}

impl Architecture {
    /// Check the configuration and its mass and volume limits.
    pub fn new(file: ArchitectureFile) -> Result<Architecture, ArchitectureError> {
        for r in file.ranges() {
            if !r.holds() {
                let short = r.key.strip_prefix("power.").unwrap_or(r.key);
                let (module, key) = short.rsplit_once('.').unwrap_or(("architecture", short));
                return Err(ArchitectureError { module: module.into(), message: format!("{key} {}", r.describe()) });
            }
        }
        let arch = Architecture { file };
        let em = arch.build()?;
        let f = &arch.file;
        let e = |module: &str, message: String| ArchitectureError { module: module.into(), message };
        let fractions = [
            ("propulsion.efficiency", f.propulsion.efficiency, false),
            ("propulsion.regeneration_efficiency", f.propulsion.regeneration_efficiency, true),
        ];
        for (key, v, zero_ok) in fractions {
            if !((MIN_EFFICIENCY..=1.0).contains(&v) || (zero_ok && v == 0.0)) {
                let zero = if zero_ok { " (or 0: no recuperation)" } else { "" };
                return Err(e(key, format!("= {v:?}: expected an efficiency in [{MIN_EFFICIENCY}, 1]{zero}")));
            }
        }
        if f.propulsion.transmission == Transmission::Hydrodynamic && f.propulsion.regeneration_efficiency > 0.0 {
            return Err(e(
                "propulsion",
                "a hydrodynamic transmission cannot recuperate: expected regeneration_efficiency = 0".into(),
            ));
        }
        // The paper's limit is on the propulsion unit — the traction drive that turns power into
        // force at the driven axles (motors, converters, gears, or the hydrodynamic gear) — whose
        // mass sits in the powered bogies. The energy system's mass counts in the vehicle mass.
        let mass = f.propulsion.mass_kg;
        let limit = f.pu_mass_limit_kg.unwrap_or(DEFAULT_PU_MASS_LIMIT_KG);
        if mass > limit {
            return Err(e(
                "propulsion unit",
                format!(
                    "mass {mass:.0} kg exceeds pu_mass_limit_kg = {limit:.0} kg (energy system besides: {:.0} kg)",
                    em.propulsion_mass_kg() - mass
                ),
            ));
        }
        let volume = em.propulsion_volume_m3();
        if let Some(limit) = f.volume_budget_m3
            && volume > limit
        {
            return Err(e(
                "propulsion system",
                format!("volume {volume:.2} m³ exceeds volume_budget_m3 = {limit:.2} m³"),
            ));
        }
        Ok(arch)
    }

    /// The most power the wheel can get: every power module at its rating (a wayside supply
    /// where its kind of wire or rail is; a storage by its power limits at its initial state;
    /// a fuel cell or engine past its ramp, judged over a long step), less the auxiliaries,
    /// through the propulsion unit. W.
    pub fn reachable_wheel_power_w(&self) -> f64 {
        let Ok(em) = self.build() else { return 0.0 };
        let ctx = |supply_type: SupplyType, dt_s: f64| StepContext {
            dt_s,
            v_mps: 10.0,
            standstill: false,
            supply_type,
            supply_power_w: None,
            stationary_power_w: None,
        };
        [SupplyType::None, SupplyType::Overhead, SupplyType::ThirdRail]
            .into_iter()
            .map(|supply| {
                let (short, long) = (ctx(supply, 1.0), ctx(supply, 1e6));
                let out: f64 =
                    em.modules.iter().map(|m| m.limits(&short).max_out_w.max(m.limits(&long).max_out_w)).sum();
                ((out - em.aux.demand_w(&short)) * em.efficiency).max(0.0)
            })
            .fold(0.0, f64::max)
    }

    /// A fresh energy manager with every enabled module at its initial state.
    pub fn build(&self) -> Result<EnergyManager, ArchitectureError> {
        let f = &self.file;
        let e = |module: &str, message: String| ArchitectureError { module: module.into(), message };
        let mut modules: Vec<Box<dyn PowerModule>> = Vec::new();
        for (kind, ext) in [
            (ModuleKind::Overhead, &f.overhead_line),
            (ModuleKind::ThirdRail, &f.third_rail),
            (ModuleKind::StationaryCharging, &f.stationary_charging),
        ] {
            if let Some(x) = ext.as_ref().filter(|x| x.enabled) {
                check_fraction(kind.name(), "efficiency", x.efficiency)?;
                modules.push(Box::new(ExternalSupply::new(kind, x)));
            }
        }
        if let Some(d) = f.diesel.as_ref().filter(|d| d.enabled) {
            check_curve("diesel", &d.efficiency_curve)?;
            check_fraction("diesel", "chain_efficiency", d.chain_efficiency)?;
            modules.push(Box::new(Diesel::new(d)));
        }
        if let Some(c) = f.fuel_cell.as_ref().filter(|c| c.enabled) {
            check_curve("fuel_cell", &c.efficiency_curve)?;
            if c.min_power_kw >= c.max_power_kw || c.soc_full_power >= c.soc_off {
                return Err(e(
                    "fuel_cell",
                    format!(
                        "min_power_kw = {} must be below max_power_kw = {}, soc_full_power = {} below soc_off = {}",
                        c.min_power_kw, c.max_power_kw, c.soc_full_power, c.soc_off
                    ),
                ));
            }
            modules.push(Box::new(FuelCell::new(c)));
        }
        if let Some(b) = f.battery.as_ref().filter(|b| b.enabled) {
            check_curve("battery", &b.efficiency_curve)?;
            check_fraction("battery", "dcdc_efficiency", b.dcdc_efficiency)?;
            if !(0.0 <= b.soc_min && b.soc_min < b.soc_max && b.soc_max <= 1.0)
                || !(b.soc_min..=b.soc_max).contains(&b.soc_initial)
            {
                return Err(e(
                    "battery",
                    format!(
                        "SOC window {} … {} with initial {}: expected 0 ≤ soc_min ≤ soc_initial ≤ soc_max ≤ 1",
                        b.soc_min, b.soc_max, b.soc_initial
                    ),
                ));
            }
            modules.push(Box::new(Battery::new(b)));
        }
        if let Some(s) = f.supercapacitor.as_ref().filter(|s| s.enabled) {
            check_fraction("supercapacitor", "dcdc_efficiency", s.dcdc_efficiency)?;
            if !(0.0 < s.voltage_min_v && s.voltage_min_v < s.voltage_max_v)
                || !(s.voltage_min_v..=s.voltage_max_v).contains(&s.voltage_initial_v)
            {
                return Err(e(
                    "supercapacitor",
                    "expected 0 < voltage_min_v ≤ voltage_initial_v ≤ voltage_max_v".into(),
                ));
            }
            modules.push(Box::new(Supercapacitor::new(s)));
        }
        if let Some(w) = f.flywheel.as_ref().filter(|w| w.enabled) {
            check_fraction("flywheel", "efficiency", w.efficiency)?;
            if !(0.0 <= w.speed_min_rpm && w.speed_min_rpm < w.speed_max_rpm)
                || !(w.speed_min_rpm..=w.speed_max_rpm).contains(&w.speed_initial_rpm)
            {
                return Err(e("flywheel", "expected 0 ≤ speed_min_rpm ≤ speed_initial_rpm ≤ speed_max_rpm".into()));
            }
            modules.push(Box::new(Flywheel::new(w)));
        }
        let has_storage = modules.iter().any(|m| m.kind().is_storage());
        if modules.iter().any(|m| m.kind() == ModuleKind::FuelCell) && !has_storage {
            return Err(e(
                "fuel_cell",
                "a fuel cell system needs an electrical energy storage (battery, supercapacitor or flywheel) \
                 to buffer its reaction time: enable one"
                    .into(),
            ));
        }
        if !modules.iter().any(|m| m.kind().is_primary() || m.kind().is_storage() || m.kind().is_external()) {
            return Err(e("power", "no power source is enabled".into()));
        }
        if matches!(f.strategy, StrategyName::FcFollowSoc) && !modules.iter().any(|m| m.kind() == ModuleKind::FuelCell)
        {
            return Err(e("strategy", "fc_follow_soc needs an enabled fuel_cell".into()));
        }
        if matches!(f.strategy, StrategyName::ChargeSustaining | StrategyName::StorageFirst) && !has_storage {
            return Err(e("strategy", format!("{:?} needs an enabled storage", f.strategy)));
        }
        let bbs = f.backup_brake.as_ref().map_or((0.0, 0.0), |b| (b.mass_kg, b.volume_m3));
        let n = modules.len();
        let kinds: Vec<ModuleKind> = modules.iter().map(|m| m.kind()).collect();
        let having = |role: fn(ModuleKind) -> bool| (0..n).filter(|&i| role(kinds[i])).collect::<Vec<usize>>();
        let (externals, primaries, storages) =
            (having(ModuleKind::is_external), having(ModuleKind::is_primary), having(ModuleKind::is_storage));
        // Every module has one role: the split writes each share once, and only there.
        debug_assert_eq!(externals.len() + primaries.len() + storages.len(), n);
        let restart_delay_s = primaries.iter().map(|&i| modules[i].restart_delay_s()).fold(0.0, f64::max);
        Ok(EnergyManager {
            strategy: f.strategy,
            soc_target: f.soc_target.unwrap_or(0.6),
            soc_tau_s: f.soc_time_constant_s.unwrap_or(600.0),
            efficiency: f.propulsion.efficiency,
            regeneration_efficiency: f.propulsion.regeneration_efficiency,
            propulsion_mass_kg: f.propulsion.mass_kg,
            propulsion_volume_m3: f.propulsion.volume_m3,
            modules,
            aux: Auxiliaries::new(&f.auxiliaries),
            bbs: BackupBrake::new(bbs.0, bbs.1),
            limits: vec![Limits::default(); n],
            kinds,
            externals,
            primaries,
            storages,
            restart_delay_s,
            shares: vec![0.0; n],
            totals: vec![ModuleTotals::default(); n + 2],
            books: Books::default(),
            accounting: true,
            last: LastSplit::default(),
            merged: (0.0, 0.0),
        })
    }
}

/// The most a merged steady step may move the buffer's SOC [E: 3 % of its window, so that
/// what a module works out from its state at the step's start (a supercapacitor's current
/// from its voltage) is close to what each step it stands for would: with it, the
/// vt642-supercap's minimum-time fuel on 11 lines moves by at most 1.2·10⁻⁴ of itself
/// (2.6·10⁻⁵ at 1 %, 4·10⁻⁴ without a limit), and its Ulm run takes 16 % less time than at 1 %].
pub const MERGED_SOC_STEP: f64 = 0.03;

/// Charge sustaining stops the engine while its request is below this share of the primary
/// sources' power [E] and the SOC above `soc_target` less [`STOP_SOC_BELOW_TARGET`] [E]: the
/// split's rule, and the thresholds `steady_steps` keeps merged steps apart from.
const STOP_REQUEST_SHARE: f64 = 0.15;
const STOP_SOC_BELOW_TARGET: f64 = 0.02;

/// Two powers (W) the same but for rounding: within 1e-9 of the larger, or of 1 W.
fn same(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0)
}

/// The lowest efficiency a power module's part may state [E: no traction part is built below
/// a few per cent; the lowest in the library is a diesel at 7 % load, 36 %]. Below, a typo
/// (1e-3 for 0.92, 1e-300) would turn a litre of fuel into 10³⁰⁰.
pub const MIN_EFFICIENCY: f64 = 0.05;

fn check_fraction(module: &str, key: &str, v: f64) -> Result<(), ArchitectureError> {
    if (MIN_EFFICIENCY..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(ArchitectureError {
            module: module.into(),
            message: format!("{key} = {v:?}: expected an efficiency in [{MIN_EFFICIENCY}, 1]"),
        })
    }
}

fn check_curve(module: &str, curve: &[[f64; 2]]) -> Result<(), ArchitectureError> {
    let ok = !curve.is_empty()
        && curve.windows(2).all(|w| w[1][0] > w[0][0])
        && curve.iter().all(|[x, y]| (0.0..=1e3).contains(x) && (MIN_EFFICIENCY..=1.0).contains(y));
    if ok {
        Ok(())
    } else {
        Err(ArchitectureError {
            module: module.into(),
            message: format!(
                "efficiency_curve {curve:?}: expected [[x, efficiency], …] with rising x in [0, 1000] and efficiencies in [{MIN_EFFICIENCY}, 1]"
            ),
        })
    }
}

/// The energy books of one step, in W. Balance:
/// `fuel + external + storage_out + wheel_brake = wheel_traction + losses + auxiliaries + backup_brake`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepBooks {
    pub wheel_traction_w: f64,
    pub wheel_brake_w: f64,
    /// Braking taken by the propulsion unit's dynamic brake (the rest is friction, in the BBS).
    pub dynamic_brake_w: f64,
    /// Power the propulsion unit draws from the bus (< 0 when it recuperates).
    pub pu_bus_w: f64,
    pub pu_loss_w: f64,
    pub auxiliaries_w: f64,
    /// Backup brake: friction at the wheel + braking resistor on the bus.
    pub backup_brake_w: f64,
    /// Chemical power of diesel and hydrogen.
    pub fuel_w: f64,
    /// Net from the wayside and stationary supplies (< 0 fed back).
    pub external_w: f64,
    /// Net power out of the storages (decrease of stored energy).
    pub storage_out_w: f64,
    pub module_loss_w: f64,
    /// Demand nobody could supply (a depleted architecture); 0 in a feasible run.
    pub shortfall_w: f64,
}

impl StepBooks {
    /// Inputs minus outputs: zero up to rounding.
    pub fn imbalance_w(&self) -> f64 {
        self.fuel_w + self.external_w + self.storage_out_w + self.wheel_brake_w + self.shortfall_w
            - self.wheel_traction_w
            - self.pu_loss_w
            - self.module_loss_w
            - self.auxiliaries_w
            - self.backup_brake_w
    }
}

/// Running sums of [`StepBooks`], in J.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Books {
    pub wheel_traction_j: f64,
    pub wheel_brake_j: f64,
    pub dynamic_brake_j: f64,
    pub pu_bus_in_j: f64,
    pub pu_bus_out_j: f64,
    pub pu_loss_j: f64,
    pub auxiliaries_j: f64,
    pub backup_brake_j: f64,
    pub fuel_j: f64,
    pub external_in_j: f64,
    pub external_out_j: f64,
    pub storage_out_j: f64,
    pub module_loss_j: f64,
    pub shortfall_j: f64,
    pub abs_imbalance_j: f64,
}

impl Books {
    pub fn add(&mut self, s: &StepBooks, dt: f64) {
        self.wheel_traction_j += s.wheel_traction_w * dt;
        self.wheel_brake_j += s.wheel_brake_w * dt;
        self.dynamic_brake_j += s.dynamic_brake_w * dt;
        if s.pu_bus_w >= 0.0 {
            self.pu_bus_in_j += s.pu_bus_w * dt;
        } else {
            self.pu_bus_out_j -= s.pu_bus_w * dt;
        }
        self.pu_loss_j += s.pu_loss_w * dt;
        self.auxiliaries_j += s.auxiliaries_w * dt;
        self.backup_brake_j += s.backup_brake_w * dt;
        self.fuel_j += s.fuel_w * dt;
        if s.external_w >= 0.0 {
            self.external_in_j += s.external_w * dt;
        } else {
            self.external_out_j -= s.external_w * dt;
        }
        self.storage_out_j += s.storage_out_w * dt;
        self.module_loss_j += s.module_loss_w * dt;
        self.shortfall_j += s.shortfall_w * dt;
        self.abs_imbalance_j += s.imbalance_w().abs() * dt;
    }

    /// Add the books of a later stretch (a following section).
    pub fn merge(&mut self, b: &Books) {
        self.wheel_traction_j += b.wheel_traction_j;
        self.wheel_brake_j += b.wheel_brake_j;
        self.dynamic_brake_j += b.dynamic_brake_j;
        self.pu_bus_in_j += b.pu_bus_in_j;
        self.pu_bus_out_j += b.pu_bus_out_j;
        self.pu_loss_j += b.pu_loss_j;
        self.auxiliaries_j += b.auxiliaries_j;
        self.backup_brake_j += b.backup_brake_j;
        self.fuel_j += b.fuel_j;
        self.external_in_j += b.external_in_j;
        self.external_out_j += b.external_out_j;
        self.storage_out_j += b.storage_out_j;
        self.module_loss_j += b.module_loss_j;
        self.shortfall_j += b.shortfall_j;
        self.abs_imbalance_j += b.abs_imbalance_j;
    }

    /// Σ inputs (fuel, external in, storage out, braking at the wheel) of the balance.
    pub fn inputs_j(&self) -> f64 {
        self.fuel_j + self.external_in_j + self.storage_out_j.max(0.0) + self.wheel_brake_j + self.shortfall_j
    }

    /// Σ outputs minus Σ inputs over the run, relative to the inputs.
    pub fn relative_imbalance(&self) -> f64 {
        let inputs = self.fuel_j + self.external_in_j - self.external_out_j + self.storage_out_j + self.wheel_brake_j;
        let outputs =
            self.wheel_traction_j + self.pu_loss_j + self.module_loss_j + self.auxiliaries_j + self.backup_brake_j;
        (inputs + self.shortfall_j - outputs) / self.inputs_j().max(1.0)
    }
}

/// Splits the power demand among the modules every step; keeps the books.
#[derive(Debug, Clone)]
pub struct EnergyManager {
    pub strategy: StrategyName,
    pub soc_target: f64,
    pub soc_tau_s: f64,
    pub efficiency: f64,
    pub regeneration_efficiency: f64,
    propulsion_mass_kg: f64,
    propulsion_volume_m3: f64,
    /// Wayside supplies, primary sources and storages, in that order.
    pub modules: Vec<Box<dyn PowerModule>>,
    pub aux: Auxiliaries,
    pub bbs: BackupBrake,
    limits: Vec<Limits>,
    kinds: Vec<ModuleKind>,
    /// The modules by role, in module order (indices into `modules`), and the longest time a
    /// primary source must stay off once stopped: read once at build (a module's kind and
    /// restart delay are constants of its configuration), not asked every step.
    externals: Vec<usize>,
    primaries: Vec<usize>,
    storages: Vec<usize>,
    restart_delay_s: f64,
    /// Scratch for the split, kept to avoid an allocation per step.
    shares: Vec<f64>,
    /// Per module (then auxiliaries, then backup brake) since the last `take_totals`.
    totals: Vec<ModuleTotals>,
    books: Books,
    /// Whether steps add to `totals` and `books` (not in a what-if copy, whose books nobody
    /// reads).
    accounting: bool,
    /// What the last step's split started from, for [`steady_steps`](Self::steady_steps).
    last: LastSplit,
    /// A merged step's length (s) as `steady_steps` allowed it, and how far the buffer's SOC
    /// moves before the middle of the steps it stands for; the next step of that length
    /// splits at that SOC (then both are cleared).
    merged: (f64, f64),
}

/// The last step's demand and the state its split started from.
#[derive(Debug, Clone, Copy, Default)]
struct LastSplit {
    wheel_traction_w: f64,
    wheel_brake_w: f64,
    dt_s: f64,
    /// The bus demand left after the wayside supplies, and what the storages could not
    /// cover of it, W.
    rem_w: f64,
    uncovered_w: f64,
    /// The buffer's SOC (0 without one) and the storages' usable energy, J.
    soc: f64,
    usable_j: f64,
    /// What the primary sources were asked for, before and after what the storages could not
    /// cover, W.
    asked_w: (f64, f64),
}

impl EnergyManager {
    pub fn propulsion_mass_kg(&self) -> f64 {
        self.propulsion_mass_kg + self.modules.iter().map(|m| m.mass_kg()).sum::<f64>() + self.bbs.mass_kg()
    }

    pub fn propulsion_volume_m3(&self) -> f64 {
        self.propulsion_volume_m3 + self.modules.iter().map(|m| m.volume_m3()).sum::<f64>() + self.bbs.volume_m3()
    }

    /// Phase 1: ask every module for its limits; return the largest traction power at the
    /// wheel the bus can feed this step.
    pub fn traction_limit_w(&mut self, ctx: &StepContext) -> f64 {
        for (l, m) in self.limits.iter_mut().zip(&self.modules) {
            m.limits_into(ctx, l);
        }
        let supply: f64 = self.limits.iter().map(|l| l.max_out_w).sum();
        ((supply - self.aux.demand_w(ctx)) * self.efficiency).max(0.0)
    }

    /// A what-if copy: the same state, stepping the same way (each step's books are still
    /// returned, a shortfall still reported), but adding nothing to the totals and books — the
    /// timed strategies' trial drives read only their running time.
    pub fn what_if(&self) -> EnergyManager {
        EnergyManager { accounting: false, ..self.clone() }
    }

    /// Whether a steady demand may be split once for a longer step, to rounding what the
    /// steps it stands for give: where no storage is, nothing the split decides turns on a
    /// state that moves with time (the wayside and primary sources' limits and shares follow
    /// the demand alone; a primary source may stop only on a storage). Where a storage is, its
    /// state of charge steers the split (an engine stopped while the storage is above its
    /// target, a fuel cell set from it, limits at the window's ends): merged steps that reach
    /// across where those decisions change moved a charge-sustaining hybrid's start-stop
    /// cycle, 5 % of its fuel on a sample track with steps of 10 s; [`steady_steps`](Self::steady_steps)
    /// keeps them apart.
    pub fn splits_steady_demand_once(&self) -> bool {
        self.storages.is_empty()
    }

    /// For how many steps of `dt_s`, up to `most`, the last step's demand (its wheel power
    /// `wheel_w`, traction and braking, must be the last step's) may be split once for a step
    /// of their whole length: none of the split's decisions changes within it.
    ///
    /// Without a storage, all of them (see [`splits_steady_demand_once`](Self::splits_steady_demand_once)).
    /// With one, the state of charge moves, and the decisions that turn on it are held
    /// apart from its path: the buffer's SOC and the storages' usable energy go on at the
    /// last step's rates, and the merged time stays within half the time to the first of
    ///   - the strategy's SOC thresholds (an engine stopped above `soc_target − 0.02` while
    ///     the charge-sustaining request is below 15 % of the sources' power, that request
    ///     crossing 0 or what the storages cannot cover; the recharge below `soc_target` of
    ///     the catenary- and storage-first strategies, which starts and stops their primary
    ///     source; a fuel cell's `soc_off` and `soc_full_power`);
    ///   - the usable energy crossing what a primary source may stop on;
    ///   - each module's own rules ([`PowerModule::steady_for_s`]: an engine's timer holding
    ///     back what it is asked, a fuel cell ramping or starting);
    ///   - the SOC moving by [`MERGED_SOC_STEP`].
    ///
    /// The storages' limits over the merged step (their energy to the window's ends spread
    /// over it) must bind nothing their steps' do not (`storage_limits_hold`; the steps are
    /// halved until they do). The merged step then splits at the SOC of the middle of the
    /// steps it stands for, so that the split's continuous terms (the charge-sustaining
    /// recharge, the fuel cell's setpoint) take their mean; what still differs is what a
    /// module works out from its state at the step's start (a supercapacitor's current from
    /// its voltage, a battery's efficiency), within `MERGED_SOC_STEP` of the window.
    pub fn steady_steps(&mut self, ctx: &StepContext, most: usize, wheel_w: (f64, f64)) -> usize {
        let dt_s = ctx.dt_s;
        if self.splits_steady_demand_once() || most < 2 {
            return most;
        }
        let last = &self.last;
        if last.dt_s <= 0.0 || !same(wheel_w.0, last.wheel_traction_w) || !same(wheel_w.1, last.wheel_brake_w) {
            return 1;
        }
        let mut horizon =
            self.modules.iter().map(|m| m.steady_for_s(dt_s, last.asked_w.1)).fold(f64::INFINITY, f64::min);
        // The state now, and its rates over the last step.
        let soc = self.buffer_soc().unwrap_or(0.0);
        let usable: f64 = self.storages.iter().map(|&i| self.modules[i].usable_j()).sum();
        let soc_rate = (soc - last.soc) / last.dt_s;
        let usable_rate = (usable - last.usable_j) / last.dt_s;
        // The time until a quantity at `x`, moving at `rate`, reaches `at` (∞ moving away);
        // 0 where it crossed it in the last step (from `x − rate·dt`), as what turns on it
        // changes in this one.
        let until = |x: f64, rate: f64, at: f64| {
            let t = (at - x) / rate;
            let before = x - rate * last.dt_s;
            if x == at || t.is_nan() || (before - at) * (x - at) <= 0.0 {
                0.0
            } else if t > 0.0 {
                t
            } else {
                f64::INFINITY
            }
        };
        let lim = &self.limits;
        let primary_max: f64 = self.primaries.iter().map(|&i| lim[i].max_out_w).sum();
        if !self.primaries.is_empty() && self.restart_delay_s > 0.0 {
            horizon = horizon.min(until(usable, usable_rate, primary_max * self.restart_delay_s));
        }
        // What the split's primary request turned on in the last step.
        let (rem, uncovered) = (last.rem_w, last.uncovered_w);
        let capacity = self.buffer().map_or(0.0, |m| m.soc_scale_j());
        let mut soc_at = |threshold: f64| horizon = horizon.min(until(soc, soc_rate, threshold));
        match self.strategy {
            StrategyName::PrimaryOnly => {}
            StrategyName::CatenaryFirst | StrategyName::StorageFirst => soc_at(self.soc_target),
            StrategyName::ChargeSustaining => {
                soc_at(self.soc_target - STOP_SOC_BELOW_TARGET);
                if capacity > 0.0 {
                    // p = rem + (target − s)·capacity/τ at 15 % of the sources, at 0, at
                    // what the storages cannot cover.
                    let s_of = |p: f64| self.soc_target + (rem - p) * self.soc_tau_s / capacity;
                    soc_at(s_of(STOP_REQUEST_SHARE * primary_max));
                    soc_at(s_of(0.0));
                    soc_at(s_of(uncovered));
                }
            }
            StrategyName::FcFollowSoc => {
                for m in self.primaries.iter().map(|&i| &self.modules[i]) {
                    if let Some(fc) = m.soc_thresholds() {
                        soc_at(fc.0);
                        soc_at(fc.1);
                    }
                }
            }
        }
        // And the buffer moves by at most MERGED_SOC_STEP in a merged step.
        horizon = horizon.min(2.0 * MERGED_SOC_STEP / soc_rate.abs());
        let steps = (0.5 * horizon / dt_s + 1e-9).floor();
        let mut n = if steps >= most as f64 {
            most
        } else if steps >= 1.0 {
            steps as usize
        } else {
            1
        };
        // The storages' limits over the merged step (their energy to the window's ends spread
        // over it) must not bind where those of its steps do not: each storage's share well
        // inside them, what the storages cannot cover and the room they leave a wayside
        // supply as in the last step. Halved until they hold.
        while n >= 2 && !self.storage_limits_hold(&StepContext { dt_s: n as f64 * dt_s, ..*ctx }, rem) {
            n /= 2;
        }
        // The split of the merged step reads the SOC at the middle of the steps it stands
        // for (their mean, the SOC moving at its rate): the midpoint rule for the request's
        // SOC-dependent terms, where the first step's SOC would be the rectangle rule.
        let length = n as f64 * dt_s;
        self.merged = (length, soc_rate * 0.5 * (length - dt_s));
        n
    }

    /// Whether the storages' limits for the step `ctx` leave the last step's split as it was:
    /// each storage's limits the last step's (which then clamp its share as each of the
    /// steps would), or its share within 0.9 of them; the power they cannot cover (of `rem`,
    /// the demand past the wayside supplies) the same, or below what the primary sources are
    /// asked for anyway; the room they offer a wayside supply the same.
    fn storage_limits_hold(&self, ctx: &StepContext, rem: f64) -> bool {
        let (mut out, mut room, mut out_now, mut room_now) = (0.0, 0.0, 0.0, 0.0);
        for &i in &self.storages {
            let l = self.modules[i].limits(ctx);
            let share = self.shares[i];
            // Limits the same as the last step's clamp the share as each of its steps would;
            // spread over the longer step, they must leave it room.
            let now = &self.limits[i];
            let kept = same(l.max_out_w, now.max_out_w) && same(l.max_in_w, now.max_in_w);
            if !kept && (share > 0.9 * l.max_out_w || -share > 0.9 * l.max_in_w) {
                return false;
            }
            out += l.max_out_w;
            room += l.max_in_w;
            out_now += now.max_out_w;
            room_now += now.max_in_w;
        }
        let wayside = self.externals.iter().any(|&i| self.limits[i].max_out_w > 0.0 || self.limits[i].max_in_w > 0.0);
        // What they cannot cover enters the request as a floor (added to it, for the
        // catenary- and storage-first strategies).
        let (uncovered, uncovered_now) = ((rem - out).max(0.0), (rem - out_now).max(0.0));
        let floor = !matches!(self.strategy, StrategyName::CatenaryFirst | StrategyName::StorageFirst);
        let covered = same(uncovered, uncovered_now)
            || (floor && uncovered <= self.last.asked_w.0 && uncovered_now <= self.last.asked_w.0);
        covered && (!wayside || same(room, room_now))
    }

    /// SOC of the buffer the strategies steer by: the first storage.
    pub fn buffer_soc(&self) -> Option<f64> {
        self.buffer().and_then(|m| m.soc())
    }

    fn buffer(&self) -> Option<&dyn PowerModule> {
        self.storages.first().map(|&i| &*self.modules[i])
    }

    /// Phase 2: the propulsion unit's wheel power (traction ≥ 0, braking ≥ 0 with the part the
    /// dynamic brake may take) becomes a bus demand, split among the modules. Call after
    /// [`traction_limit_w`](Self::traction_limit_w) for the same step.
    pub fn step(
        &mut self,
        wheel_traction_w: f64,
        wheel_brake_w: f64,
        dynamic_brake_limit_w: f64,
        ctx: &StepContext,
        record: bool,
    ) -> StepBooks {
        let mut books = StepBooks { wheel_traction_w, wheel_brake_w, ..Default::default() };
        let dynamic = wheel_brake_w.min(dynamic_brake_limit_w).max(0.0);
        let friction = wheel_brake_w - dynamic;
        books.dynamic_brake_w = dynamic;
        if wheel_traction_w > 0.0 {
            books.pu_bus_w = wheel_traction_w / self.efficiency;
            books.pu_loss_w = books.pu_bus_w - wheel_traction_w;
        } else {
            books.pu_bus_w = -dynamic * self.regeneration_efficiency;
            books.pu_loss_w = dynamic + books.pu_bus_w;
        }
        let aux_w = self.aux.demand_w(ctx);
        let demand = books.pu_bus_w + aux_w;
        self.last.wheel_traction_w = wheel_traction_w;
        self.last.wheel_brake_w = wheel_brake_w;
        self.last.dt_s = ctx.dt_s;
        self.split(demand, ctx);

        let mut rem = demand;
        let (accounting, dt) = (self.accounting, ctx.dt_s);
        let modules = self.modules.iter_mut().zip(&self.shares);
        for ((m, &share), (&kind, totals)) in modules.zip(self.kinds.iter().zip(&mut self.totals)) {
            let f = m.apply(share, ctx);
            rem -= f.bus_w;
            account(&mut books, &f, kind);
            if accounting {
                totals.add(&f, dt);
                // Only storages have a state of charge.
                if kind.is_storage() {
                    totals.see_soc(m.soc());
                }
            }
            if record {
                m.record();
            }
        }
        let n = self.modules.len();
        let fa = self.aux.apply(-aux_w, ctx);
        books.auxiliaries_w = aux_w;
        // What is left: surplus to the braking resistor, deficit is a shortfall.
        let fb = self.bbs.apply(rem.min(0.0), ctx);
        self.bbs.set_wheel(friction, dt);
        books.backup_brake_w = fb.consumed_w + friction;
        books.shortfall_w = rem.max(0.0);
        if record {
            self.aux.record();
            self.bbs.record();
        }
        if accounting {
            self.totals[n].add(&fa, dt);
            self.totals[n + 1].add(&Flow { consumed_w: fb.consumed_w + friction, ..fb }, dt);
            self.books.add(&books, dt);
        }
        books
    }

    /// Decide each module's bus power for `demand` (W, > 0 needed from the modules), into
    /// `shares`. Every module has one role (wayside, primary, storage), so every share is
    /// written once.
    fn split(&mut self, demand: f64, ctx: &StepContext) {
        let lim = &self.limits;
        // The storages' limits and what they could carry the train with, in one pass (in
        // module order, as a sum from -0.0 adds them).
        let (mut storage_out, mut storage_room, mut usable) = (0.0, 0.0, -0.0);
        for &i in &self.storages {
            storage_out += lim[i].max_out_w;
            storage_room += lim[i].max_in_w;
            usable += self.modules[i].usable_j();
        }
        let mut rem = demand;

        // 1. Wayside / stationary supply first; it also fills the storage.
        for &i in &self.externals {
            let want = rem + storage_room;
            let take = want.clamp(-lim[i].max_in_w, lim[i].max_out_w);
            self.shares[i] = take;
            rem -= take;
        }

        // 2. The primary sources, by strategy. The buffer (the first storage): its SOC and
        // the energy a whole unit of that SOC stands for.
        let (soc, capacity) = match self.buffer() {
            Some(m) => (m.soc(), m.soc_scale_j()),
            None => (None, 0.0),
        };
        self.last.soc = soc.unwrap_or(0.0);
        self.last.usable_j = usable;
        // A merged step splits at the SOC of the middle of the steps it stands for.
        let ahead = if self.merged.0 == ctx.dt_s { self.merged.1 } else { 0.0 };
        self.merged = (0.0, 0.0);
        let soc = soc.map(|s| s + ahead);
        let recharge = |target: f64| match soc {
            Some(s) if s < target => (target - s) * capacity / self.soc_tau_s,
            _ => 0.0,
        };
        let uncovered = (rem - storage_out).max(0.0);
        (self.last.rem_w, self.last.uncovered_w) = (rem, uncovered);
        // A primary source may stop only if the storage could carry the train at the sources'
        // full power for as long as they must then stay off.
        let primary_max: f64 = self.primaries.iter().map(|&i| lim[i].max_out_w).sum();
        let may_stop = usable >= primary_max * self.restart_delay_s;
        let mut request = match self.strategy {
            StrategyName::PrimaryOnly => rem.max(0.0),
            StrategyName::CatenaryFirst | StrategyName::StorageFirst => uncovered + recharge(self.soc_target),
            StrategyName::ChargeSustaining => {
                let s = soc.unwrap_or(self.soc_target);
                let p = rem + (self.soc_target - s) * capacity / self.soc_tau_s;
                let stop =
                    may_stop && p < STOP_REQUEST_SHARE * primary_max && s > self.soc_target - STOP_SOC_BELOW_TARGET;
                if stop { 0.0 } else { p.max(0.0) }
            }
            StrategyName::FcFollowSoc => match soc {
                Some(s) => self.fc_setpoint(s),
                None => rem.max(0.0),
            },
        };
        self.last.asked_w = (request, request.max(uncovered));
        request = request.max(uncovered);
        for &i in &self.primaries {
            let take = self.modules[i].preview_w(request, &lim[i], ctx);
            self.shares[i] = take;
            rem -= take;
            request = (request - take).max(0.0);
        }

        for &i in &self.primaries {
            self.modules[i].allow_stop(may_stop);
        }

        // 3. Storages take what is left, both ways, in order.
        for &i in &self.storages {
            let take = rem.clamp(-lim[i].max_in_w, lim[i].max_out_w);
            self.shares[i] = take;
            rem -= take;
        }
    }

    fn fc_setpoint(&self, soc: f64) -> f64 {
        self.modules.iter().find_map(|m| m.soc_setpoint_w(soc)).unwrap_or(0.0)
    }

    /// Per-module totals since the last call (order: modules, auxiliaries, backup brake), and
    /// the vehicle's books; resets both.
    pub fn take_totals(&mut self) -> (Vec<(ModuleKind, ModuleTotals)>, Books) {
        let mut kinds: Vec<ModuleKind> = self.modules.iter().map(|m| m.kind()).collect();
        kinds.push(ModuleKind::Auxiliaries);
        kinds.push(ModuleKind::BackupBrake);
        let stored: Vec<f64> = self.modules.iter().map(|m| m.stored_j()).chain([0.0, 0.0]).collect();
        let socs: Vec<Option<f64>> = self.modules.iter().map(|m| m.soc()).chain([None, None]).collect();
        let out: Vec<(ModuleKind, ModuleTotals)> = kinds
            .into_iter()
            .zip(self.totals.iter_mut())
            .enumerate()
            .map(|(i, (k, t))| {
                let mut done = *t;
                done.stored_end_j = stored[i];
                *t = ModuleTotals { stored_start_j: stored[i], ..Default::default() };
                t.see_soc(socs[i]);
                (k, done)
            })
            .collect();
        (out, std::mem::take(&mut self.books))
    }

    /// Mark the start of accounting: stored energies and SOC now.
    pub fn start_totals(&mut self) {
        let _ = self.take_totals();
    }

    /// Every module's history (modules, auxiliaries, backup brake).
    fn histories(&mut self) -> impl Iterator<Item = &mut dyn super::Recorder> {
        let aux: &mut dyn super::Recorder = self.aux.history_mut();
        let bbs: &mut dyn super::Recorder = self.bbs.history_mut();
        self.modules.iter_mut().map(|m| m.history_mut()).chain([aux, bbs])
    }

    /// The history columns of every module, moved out (modules, auxiliaries, backup brake).
    pub fn take_history(&mut self) -> Vec<super::Column> {
        self.histories().flat_map(|h| h.take_columns()).collect()
    }

    pub fn reserve_history(&mut self, steps: usize) {
        self.histories().for_each(|h| h.reserve(steps));
    }

    /// Record the current state of every module without stepping (e.g. the start).
    pub fn record_all(&mut self) {
        for m in &mut self.modules {
            m.record();
        }
        self.aux.record();
        self.bbs.record();
    }
}

fn account(books: &mut StepBooks, f: &Flow, kind: ModuleKind) {
    books.fuel_w += f.fuel_w;
    books.external_w += f.external_w;
    books.module_loss_w += f.loss_w;
    if kind.is_storage() {
        books.storage_out_w += f.bus_w + f.loss_w;
    }
}
