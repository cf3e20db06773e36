//! The design framework and its inner loop (paper, Figure 1): design variables x̄ → masses,
//! powers and energies z̄ (a vehicle) → the driving model → energy w̄ → resize, until the fuel
//! the train must carry agrees with the fuel it burns; then the metric function.
//!
//! Infeasible designs (a run that cannot be completed, a missed timetable, a propulsion system
//! over its mass limit or volume budget, an empty hydrogen tank, a battery train that cannot
//! recharge what it used, an inner loop that does not converge) are graded constraint
//! violations (g ≤ 0 satisfied), never a crash.

use anyhow::Context;
use ddm::power::ModuleKind;
use ddm::power::{
    ArchitectureFile, AuxiliaryFile, BatteryFile, DieselFile, ExternalFile, FlywheelFile, FuelCellFile, PropulsionFile,
    StrategyName, SupercapFile, Transmission,
};
use ddm::track::Track;
use ddm::vehicle::{
    BrakingFile, DimensionsFile, MassFile, PerformanceFile, ResistanceFile, TractionFile, Vehicle, VehicleFile,
};
use ddm::{RunError, SimOptions, Strategy};

use super::catalog::{ArchitectureCatalog, ArchitectureSpec, ComponentCatalog};
use super::config::DesignConfig;
use super::metrics::{Capital, Consumption, Metrics, metrics};

/// Grid to bus through a stationary or depot charger. [E] rectifier and converter losses.
pub const CHARGER_EFFICIENCY: f64 = 0.95;

/// The size variables, in the order they follow the architecture choice in x̄.
pub const SIZE_VARIABLES: [&str; N_SIZES] = [
    "diesel_kw",
    "battery_kwh",
    "supercapacitor_kwh",
    "flywheel_kwh",
    "fuel_cell_kw",
    "hydrogen_tank_kg",
    "overhead_line_kw",
    "stationary_charging_kw",
    "third_rail_kw",
];

/// How many size variables there are.
pub const N_SIZES: usize = 9;

/// Names of the constraint values, in order (g ≤ 0 satisfied).
pub const CONSTRAINTS: [&str; 8] =
    ["g_run", "g_timetable", "g_pu_mass", "g_volume", "g_hydrogen", "g_recharge", "g_charge_balance", "g_convergence"];

/// The failure each constraint names when it is the one violated most, in [`CONSTRAINTS`]' order.
const CONSTRAINT_FAILURES: [&str; 8] =
    ["no_arrival", "timetable", "pu_mass", "volume", "hydrogen_tank", "recharge", "charge_balance", "convergence"];

/// Declares [`Extra`], the numbers kept with each design (optim's `extra`), and [`EXTRA`],
/// their names in order, from one list, so that the two can never disagree.
macro_rules! extras {
    ($($(#[$doc:meta])* $name:ident,)*) => {
        /// The numbers kept with each design beside objectives and constraints. NaN means not
        /// computed (a run that did not complete has no metrics); the tables write it as null.
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub struct Extra {
            $($(#[$doc])* pub $name: f64,)*
        }

        /// The names of [`Extra`]'s fields, in order.
        pub const EXTRA: &[&str] = &[$(stringify!($name)),*];

        impl Extra {
            /// Every value not computed.
            pub fn unknown() -> Extra {
                Extra { $($name: f64::NAN,)* }
            }
            pub fn to_vec(&self) -> Vec<f64> {
                vec![$(self.$name),*]
            }
            /// From optim's `extra`, in [`EXTRA`]'s order; `None` when the length differs.
            pub fn from_slice(v: &[f64]) -> Option<Extra> {
                let mut it = v.iter().copied();
                let e = Extra { $($name: it.next()?,)* };
                it.next().is_none().then_some(e)
            }
        }
    };
}

extras! {
    /// Fuel (diesel or hydrogen) burnt per km in the converged run, refill included (or in an
    /// alternating day, which needs none): what the train carries for a day; warm-starts a
    /// child's inner loop.
    fuel_kg_per_km,
    /// Index into the architecture catalogue (internal: the tables write the id).
    architecture_index,
    iterations,
    /// 1 when fuel and storage both converged, else 0.
    converged,
    /// Index into [`FAILURES`] (internal: the tables write the name).
    failure_code,
    running_time_s,
    distance_m,
    mass_t,
    pu_mass_kg,
    volume_m3,
    system_mass_kg,
    /// Diesel burnt per run, the storage refill included.
    diesel_l,
    /// Hydrogen used per run, the storage refill included.
    hydrogen_kg,
    /// Electricity from the line and from chargers per run, the depot/charger refill included.
    electricity_kwh,
    energy_kwh_per_km,
    co2_ttw_kg_per_km,
    co2_wtw_kg_per_km,
    energy_cost_eur_per_year,
    energy_cost_eur_per_km,
    capital_eur,
    lcc_eur,
    lcc_eur_per_km,
    lcc_capital_eur_per_km,
    lcc_replacement_eur_per_km,
    lcc_energy_eur_per_km,
    lcc_maintenance_eur_per_km,
    propulsion_kw,
    co2_ttw_t_per_year,
    co2_wtw_t_per_year,
    /// The usable window of all storage modules, summed.
    storage_usable_kwh,
    /// Stored energy at the start and the end of the run the metrics come from, summed (of
    /// an alternating day: the day's start, for both).
    storage_start_kwh,
    storage_end_kwh,
    /// The day's deepest stored energy, summed over the storages (a plug-in train's after
    /// its last run; a charge-neutral train's within its run); null without storage.
    storage_min_kwh,
    /// Stored energy charged for bringing the storage back to its start (Σ max(0, start − end)).
    storage_refill_kwh,
    /// What that refill cost at its source: fuel at its heating value, or grid energy.
    storage_refill_source_kwh,
    /// Where the loop's runs have no fixed point and a day alternates between a run that ends
    /// above its start and one that ends below, the share of the day's runs of the first
    /// kind (the two kinds in the shares that leave the storage where the day began; the
    /// metrics are the day's); null where one run repeats.
    alternating_share,
    /// Each storage's state where the next run of the day starts (the end of this one), as a
    /// share of its window (internal: a child's inner loop starts there).
    start_battery,
    start_supercapacitor,
    start_flywheel,
    /// The run's own deepest stored energy, and the storages' floor (the bottom of their
    /// windows), summed (internal: the network judges a day at its chargers from them).
    storage_run_min_kwh,
    storage_floor_kwh,
    /// Bus energy into the storages per stored energy gained, in this run (internal).
    storage_charge_efficiency,
}

/// Extras that steer the optimiser or are written under another name, not as columns.
pub const INTERNAL_EXTRA: [&str; 8] = [
    "architecture_index",
    "failure_code",
    "start_battery",
    "start_supercapacitor",
    "start_flywheel",
    "storage_run_min_kwh",
    "storage_floor_kwh",
    "storage_charge_efficiency",
];

/// Why a design is not feasible, as a category for the tables: first why a run failed, then
/// which constraint is violated most. `none` for a feasible design.
pub const FAILURES: [&str; 14] = [
    "none",
    "energy_exhausted",
    "stalled",
    "cannot_brake",
    "no_arrival",
    "configuration",
    "timetable",
    "pu_mass",
    "volume",
    "hydrogen_tank",
    "recharge",
    "charge_balance",
    "convergence",
    "not_finite",
];

/// The storage modules whose start state the inner loop carries, in [`StorageStart`]'s order.
const STORAGE_KINDS: [ModuleKind; 3] = [ModuleKind::Battery, ModuleKind::Supercapacitor, ModuleKind::Flywheel];

/// Each storage module's state at the start of a run, as a share of its usable window (0 at
/// its bottom, 1 at its top), in [`STORAGE_KINDS`]' order; `None`: the module's default.
/// A share rather than joules, so that a child with another size starts where its parent's
/// converged state was.
pub type StorageStart = [Option<f64>; 3];

/// A decoded design: an architecture and the sizes it uses.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    pub architecture: usize,
    pub sizes: [Option<f64>; N_SIZES],
}

/// The overhead-line equipment of an architecture that has the module but does not size it
/// (a battery train charging under the wire): a 1.5 MW pantograph and transformer, kW [E].
pub const FIXED_OVERHEAD_LINE_KW: f64 = 1500.0;

impl Design {
    pub fn size(&self, name: &str) -> f64 {
        self.sized(name).unwrap_or(0.0)
    }

    /// The size, where the design has one.
    pub fn sized(&self, name: &str) -> Option<f64> {
        SIZE_VARIABLES.iter().position(|v| *v == name).and_then(|i| self.sizes[i])
    }
}

/// Everything a design evaluation needs, shared by all evaluations of one track.
pub struct DesignSpace {
    pub track: Track,
    pub catalog: ArchitectureCatalog,
    pub components: ComponentCatalog,
    pub config: DesignConfig,
    /// Chargers are the network's (`torpa network`), not the train's: none is in the train's
    /// capital or placed on the track for its run (a plug-in train starts it full, as it
    /// does in the per-line model), and the day at the termini is judged by the network,
    /// which knows the chargers it builds there (`g_recharge` is 0 here; `storage_min_kwh`
    /// is the run's own deepest state). `false`: the per-line model — chargers at
    /// [`charger_sections`] of the design's `stationary_charging_kw`, paid by each train.
    pub network_day: bool,
    /// The sections' envelopes, built by the first design's run and shared by the rest (they
    /// depend on the train body, not on its power modules): for `track` only.
    pub envelopes: ddm::SharedEnvelopes,
}

/// What evaluating a design gave.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignResult {
    pub design: Design,
    pub metrics: Option<Metrics>,
    pub constraints: [f64; 8],
    pub extra: Extra,
}

/// Where a storage module's stored energy may lie, J.
#[derive(Debug, Clone, Copy)]
struct StorageWindow {
    kind: ModuleKind,
    min_j: f64,
    max_j: f64,
    /// The stored energy at SOC 0 and per unit of SOC, as the module states its SOC: a
    /// battery's of its capacity (0, capacity), a supercapacitor's or flywheel's of its
    /// window (min_j, usable).
    soc_zero_j: f64,
    soc_scale_j: f64,
}

impl StorageWindow {
    /// A window whose module states SOC as the share of it (supercapacitor, flywheel).
    fn of_window(kind: ModuleKind, min_j: f64, max_j: f64) -> StorageWindow {
        StorageWindow { kind, min_j, max_j, soc_zero_j: min_j, soc_scale_j: max_j - min_j }
    }

    /// The stored energy at `soc`, J.
    fn stored_at(&self, soc: f64) -> f64 {
        self.soc_zero_j + soc * self.soc_scale_j
    }

    fn usable_j(&self) -> f64 {
        self.max_j - self.min_j
    }
    /// The share of the window that `stored_j` fills, in [0, 1].
    fn share(&self, stored_j: f64) -> f64 {
        ((stored_j - self.min_j) / self.usable_j()).clamp(0.0, 1.0)
    }
}

/// What the components of a design weigh, take up and cost.
#[derive(Debug, Clone, Default)]
struct Bill {
    /// The whole propulsion system (traction drive + energy system), without fuel.
    system_mass_kg: f64,
    /// The propulsion unit (traction drive) alone, which the paper limits to 5000 kg.
    pu_mass_kg: f64,
    volume_m3: f64,
    capital: Capital,
    propulsion_kw: f64,
    storage: Vec<StorageWindow>,
    /// The primary source's best efficiency from fuel to bus (engine × generator chain, or
    /// fuel cell): what a storage refill costs if the run never ran that source.
    primary_best_efficiency: f64,
}

impl DesignSpace {
    /// The vehicle of a design carrying `fuel_kg` of fuel (diesel or hydrogen), its storage
    /// modules starting a run at `start`.
    fn vehicle(&self, d: &Design, fuel_kg: f64, start: &StorageStart) -> anyhow::Result<(Vehicle, Bill)> {
        let spec = &self.catalog.architectures[d.architecture];
        let c = &self.components;
        let v = |g: &str, k: &str| c.value(g, k);
        let has = |m: &str| spec.has(m);
        let mut bill = Bill::default();
        let electric = spec.transmission == Transmission::Electric;
        let diesel_kw = d.size("diesel_kw");
        let mut source_kw = 0.0;

        let diesel = if has("diesel") {
            let chain = if electric { v("generator_chain", "efficiency")? } else { 1.0 };
            add_component(&mut bill, c, "diesel_engine", Per::Kw, diesel_kw)?;
            if electric {
                add_component(&mut bill, c, "generator_chain", Per::Kw, diesel_kw)?;
            }
            bill.capital.stack_eur += diesel_kw * v("diesel_engine", "cost_eur_per_kw")?;
            bill.capital.stack_life_h = v("diesel_engine", "life_h")?;
            source_kw += diesel_kw * chain;
            let curve = c.curve("diesel_engine")?;
            bill.primary_best_efficiency = chain * curve.iter().map(|p| p[1]).fold(0.0, f64::max);
            Some(DieselFile {
                enabled: true,
                max_power_kw: diesel_kw * chain,
                efficiency_curve: curve,
                chain_efficiency: chain,
                // [E] about 1.3 % of rated power, as the VT612 file's 15 kW for 1120 kW.
                idle_fuel_kw: 0.013 * diesel_kw,
                start_stop: true,
                min_on_time_s: 60.0,
                min_off_time_s: 30.0,
                fuel_kwh_per_l: v("energy", "diesel_lhv_kwh_per_l")?,
                mass_kg: 0.0,
                volume_m3: 0.0,
            })
        } else {
            None
        };
        let battery = if has("battery") {
            let kwh = d.size("battery_kwh");
            add_component(&mut bill, c, "battery", Per::Kwh, kwh)?;
            bill.capital.storage_eur += kwh * v("battery", "cost_eur_per_kwh")?;
            bill.capital.storage_life_years = v("battery", "life_years")?;
            let c_rate = v("battery", "max_c_rate")?;
            source_kw += kwh * c_rate;
            // A plug-in train leaves the depot or charger full; a hybrid starts where the
            // inner loop says (first at the energy manager's 0.6 target).
            let (soc_min, soc_max) = (0.2, 0.9);
            let default = if spec.attributes().plug_in { soc_max } else { 0.6 };
            bill.storage.push(StorageWindow {
                kind: ModuleKind::Battery,
                min_j: soc_min * kwh * 3.6e6,
                max_j: soc_max * kwh * 3.6e6,
                soc_zero_j: 0.0,
                soc_scale_j: kwh * 3.6e6,
            });
            Some(BatteryFile {
                enabled: true,
                capacity_kwh: kwh,
                soc_min,
                soc_max,
                soc_initial: start[0].map_or(default, |f| soc_min + f * (soc_max - soc_min)),
                max_discharge_c_rate: c_rate,
                max_charge_c_rate: c_rate,
                efficiency_curve: c.curve("battery")?,
                dcdc_efficiency: 0.98,
                mass_kg: 0.0,
                volume_m3: 0.0,
            })
        } else {
            None
        };
        let supercapacitor = if has("supercapacitor") {
            let kwh = d.size("supercapacitor_kwh");
            let (vmax, vmin) = (750.0, 375.0);
            let capacitance = 2.0 * kwh * 3.6e6 / (vmax * vmax - vmin * vmin);
            let power_kw = 130.0 * kwh; // [E] as the library's 3 kWh / 400 kW buffer
            add(
                &mut bill,
                (kwh * v("supercapacitor", "mass_kg_per_kwh")?).max(power_kw * v("supercapacitor", "mass_kg_per_kw")?),
                kwh * v("supercapacitor", "volume_m3_per_kwh")?,
                kwh * v("supercapacitor", "cost_eur_per_kwh")?,
            );
            source_kw += power_kw;
            let energy = |volts: f64| 0.5 * capacitance * volts * volts;
            bill.storage.push(StorageWindow::of_window(ModuleKind::Supercapacitor, energy(vmin), energy(vmax)));
            Some(SupercapFile {
                enabled: true,
                capacitance_f: capacitance,
                voltage_max_v: vmax,
                voltage_min_v: vmin,
                voltage_initial_v: start[1].map_or(600.0, |f| (vmin * vmin + f * (vmax * vmax - vmin * vmin)).sqrt()),
                esr_ohm: 1.04 / capacitance,
                r_iso_ohm: 1e5,
                max_current_a: power_kw * 1e3 / vmin,
                dcdc_efficiency: 0.97,
                mass_kg: 0.0,
                volume_m3: 0.0,
            })
        } else {
            None
        };
        let flywheel = if has("flywheel") {
            let kwh = d.size("flywheel_kwh");
            let rpm = std::f64::consts::PI / 30.0;
            let (wmax, wmin) = (22_000.0 * rpm, 11_000.0 * rpm);
            let inertia = 2.0 * kwh * 3.6e6 / (wmax * wmax - wmin * wmin);
            let power_kw = 130.0 * kwh;
            add(
                &mut bill,
                (kwh * v("flywheel", "mass_kg_per_kwh")?).max(power_kw * v("flywheel", "mass_kg_per_kw")?),
                kwh * v("flywheel", "volume_m3_per_kwh")?,
                kwh * v("flywheel", "cost_eur_per_kwh")?,
            );
            source_kw += power_kw;
            let energy = |w: f64| 0.5 * inertia * w * w;
            bill.storage.push(StorageWindow::of_window(ModuleKind::Flywheel, energy(wmin), energy(wmax)));
            let (rmin, rmax) = (11_000.0f64, 22_000.0f64);
            Some(FlywheelFile {
                enabled: true,
                inertia_kg_m2: inertia,
                speed_max_rpm: rmax,
                speed_min_rpm: rmin,
                speed_initial_rpm: start[2]
                    .map_or(18_000.0, |f| (rmin * rmin + f * (rmax * rmax - rmin * rmin)).sqrt()),
                spin_loss_w_per_rad2_s2: 0.002 * inertia / 11.0,
                max_power_kw: power_kw,
                efficiency: 0.95,
                mass_kg: 0.0,
                volume_m3: 0.0,
            })
        } else {
            None
        };
        let fuel_cell = if has("fuel_cell") {
            let kw = d.size("fuel_cell_kw");
            let tank = d.size("hydrogen_tank_kg");
            add_component(&mut bill, c, "fuel_cell", Per::Kw, kw)?;
            add_component(&mut bill, c, "hydrogen_tank", Per::KgH2, tank)?;
            bill.capital.stack_eur += kw * v("fuel_cell", "cost_eur_per_kw")?;
            bill.capital.stack_life_h = v("fuel_cell", "life_h")?;
            source_kw += kw;
            let curve = c.curve("fuel_cell")?;
            bill.primary_best_efficiency = curve.iter().map(|p| p[1]).fold(0.0, f64::max);
            Some(FuelCellFile {
                enabled: true,
                max_power_kw: kw,
                min_power_kw: 0.1 * kw,
                ramp_kw_per_s: kw / 20.0,
                efficiency_curve: curve,
                soc_full_power: 0.45,
                soc_off: 0.8,
                hydrogen_kwh_per_kg: v("energy", "hydrogen_lhv_kwh_per_kg")?,
                mass_kg: 0.0,
                volume_m3: 0.0,
            })
        } else {
            None
        };
        let overhead_line = if has("overhead_line") {
            // Sized by the design where the architecture has the variable; else the fixed
            // pantograph and transformer of a battery train charging under the wire.
            let kw = d.sized("overhead_line_kw").unwrap_or(FIXED_OVERHEAD_LINE_KW);
            add_component(&mut bill, c, "pantograph_transformer", Per::Kw, kw)?;
            source_kw = source_kw.max(kw);
            Some(ExternalFile {
                enabled: true,
                max_power_kw: kw,
                efficiency: 0.92,
                receptive: true,
                mass_kg: 0.0,
                volume_m3: 0.0,
            })
        } else {
            None
        };
        // Collector shoes on a DC conductor rail (750 V in Berlin, 1200 V in Hamburg): no
        // transformer, the line feeds the traction converters' DC link.
        let third_rail = if has("third_rail") {
            let kw = d.size("third_rail_kw");
            add_component(&mut bill, c, "third_rail_equipment", Per::Kw, kw)?;
            source_kw = source_kw.max(kw);
            Some(ExternalFile {
                enabled: true,
                max_power_kw: kw,
                efficiency: v("third_rail_equipment", "efficiency")?,
                receptive: true,
                mass_kg: 0.0,
                volume_m3: 0.0,
            })
        } else {
            None
        };
        let charging_kw = d.size("stationary_charging_kw");
        // The chargers are infrastructure, but the architecture needs them: their share counts.
        // Per line, each train pays its share of the chargers (their site and power); in a
        // network, the network pays each once.
        if !self.network_day && has("stationary_charging") && charging_kw > 0.0 {
            bill.capital.capital_eur += (v("stationary_charger", "site_eur")?
                + charging_kw * v("stationary_charger", "cost_eur_per_kw")?)
                * v("stationary_charger", "chargers_per_train")?;
        }
        let stationary_charging = (has("stationary_charging") && charging_kw > 0.0).then(|| ExternalFile {
            enabled: true,
            max_power_kw: charging_kw,
            efficiency: CHARGER_EFFICIENCY,
            receptive: false,
            mass_kg: 0.0,
            volume_m3: 0.0,
        });

        // The propulsion unit: a hydrodynamic gear sized by the engine, or traction motors sized
        // by what the sources can feed (capped at a two-car unit's 1600 kW [E]).
        let (efficiency, regeneration, pu_kw, dyn_force, dyn_power) = if electric {
            let eff = v("traction_motor_chain", "efficiency")?;
            let kw = (source_kw * eff).min(1600.0);
            add_component(&mut bill, c, "traction_motor_chain", Per::Kw, kw)?;
            bill.pu_mass_kg = kw * v("traction_motor_chain", "mass_kg_per_kw")?;
            (eff, 0.85, kw, 150.0, kw)
        } else {
            let eff = v("hydrodynamic_transmission", "efficiency")?;
            add_component(&mut bill, c, "hydrodynamic_transmission", Per::Kw, diesel_kw)?;
            bill.pu_mass_kg = diesel_kw * v("hydrodynamic_transmission", "mass_kg_per_kw")?;
            (eff, 0.0, diesel_kw * eff, 100.0, 800.0)
        };
        bill.propulsion_kw = pu_kw.max(1.0);

        let cfg = &self.config;
        let t = &cfg.train;
        let body = cfg.mass_model.mass(t.seats, t.cabs, t.bogies, t.tilting, bill.system_mass_kg + fuel_kg);
        let empty_kg = body.total_kg() - body.payload_kg;
        let file = VehicleFile {
            id: spec.id.clone(),
            name: spec.name.clone(),
            mass: MassFile {
                service_mass_kg: empty_kg,
                payload_kg: body.payload_kg,
                rotating_mass_factor: t.rotating_mass_factor,
            },
            dimensions: DimensionsFile {
                length_m: t.length_m,
                axles: t.axles,
                driven_axles: t.driven_axles,
                seats: t.seats,
                cars: None,
            },
            resistance: ResistanceFile {
                davis_a_n: Some(t.davis_a_n_per_t * body.total_kg() / 1e3),
                davis_b_n_per_mps: Some(0.0),
                davis_c_n_per_mps2: Some(t.davis_c_n_per_mps2),
                rolling_coefficient: None,
                bearing_n_per_axle: None,
                drag_area_m2: None,
                air_density_kg_per_m3: None,
            },
            traction: TractionFile { max_force_kn: t.max_force_kn, max_power_kw: bill.propulsion_kw, curve: vec![] },
            braking: BrakingFile {
                service_deceleration_mps2: t.service_deceleration_mps2,
                max_force_kn: None,
                dynamic_max_force_kn: dyn_force,
                dynamic_max_power_kw: dyn_power,
            },
            performance: PerformanceFile { max_speed_kmh: t.max_speed_kmh },
            power: ArchitectureFile {
                strategy: spec.strategy,
                soc_target: Some(if spec.strategy == StrategyName::CatenaryFirst { 0.2 } else { 0.6 }),
                soc_time_constant_s: Some(300.0),
                // Limits are graded constraints here, not load errors.
                // The framework grades the limit itself (g_pu_mass): the vehicle's check is set
                // to the most a vehicle file may state, above any design the catalogue builds.
                pu_mass_limit_kg: Some(1e5),
                volume_budget_m3: None,
                propulsion: PropulsionFile {
                    transmission: spec.transmission,
                    efficiency,
                    regeneration_efficiency: regeneration,
                    mass_kg: 0.0,
                    volume_m3: 0.0,
                },
                auxiliaries: AuxiliaryFile { power_kw: t.auxiliary_kw, standstill_power_kw: None },
                diesel,
                fuel_cell,
                overhead_line,
                third_rail,
                stationary_charging,
                battery,
                supercapacitor,
                flywheel,
                backup_brake: None,
            },
            carriages: Vec::new(),
            sources: Default::default(),
        };
        // The wheel power is the lower of the traction drive's rating and what the sources
        // reach at the wheel once the auxiliaries they serve first are fed.
        let vehicle = Vehicle::from_file_within_reach(file, &spec.id).map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok((vehicle, bill))
    }

    /// A day of service as the inner loop's answer stands for it: `runs` runs one after
    /// another, each starting where the last ended, from the state a design's loop converged
    /// to (`from`: its `extra`), carrying the fuel it found. What the runs burn is their own
    /// (no refill): a check of the loop's answer against what the day does. For a train
    /// whose storage is recharged on board; a plug-in train's day is its chargers'
    /// (`g_recharge`), not driven here.
    pub fn day_of_runs(&self, d: &Design, from: &Extra, runs: usize) -> anyhow::Result<DayOfRuns> {
        let spec = &self.catalog.architectures[d.architecture];
        anyhow::ensure!(!spec.attributes().plug_in, "{}: a plug-in train's day is judged at its chargers", spec.id);
        let track = self.track_for(spec, d.size("stationary_charging_kw"));
        let fuel_kg = from.fuel_kg_per_km * self.config.service.daily_range_km;
        let mut start: StorageStart =
            [from.start_battery, from.start_supercapacitor, from.start_flywheel].map(|f| f.is_finite().then_some(f));
        let opts = SimOptions { record: false, ..Default::default() };
        let mut day = DayOfRuns { runs, ..Default::default() };
        for _ in 0..runs {
            let (vehicle, bill) = self.vehicle(d, fuel_kg, &start)?;
            let r = ddm::simulate_shared(&track, &vehicle, Strategy::MinimumTime, &opts, &self.envelopes)
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            let balance = ChargeBalance::of(&r, &bill, false);
            day.diesel_l += r.diesel_fuel_l;
            day.hydrogen_kg += r.hydrogen_kg;
            if let Some((_, _, ds)) = storage_move(&balance) {
                day.rising += usize::from(ds > 0.0);
            }
            start = balance.end;
        }
        Ok(day)
    }

    /// The track as a design with stationary charging sees it: chargers at the origin and
    /// wherever the train reverses or stands 5 minutes or more. The turnaround before the run
    /// is not driven: a plug-in train starts the run full, and what the turnaround's charger
    /// gives back is accounted over the day in `g_recharge` (driving it would also charge
    /// only charger designs for 20 minutes of auxiliaries).
    fn track_for(&self, spec: &ArchitectureSpec, charging_kw: f64) -> std::borrow::Cow<'_, Track> {
        if self.network_day || !(spec.modules.iter().any(|m| m == "stationary_charging") && charging_kw > 0.0) {
            return std::borrow::Cow::Borrowed(&self.track);
        }
        let mut t = self.track.clone();
        for i in charger_sections(&self.track) {
            t.sections[i].stationary_power_supply_kw = Some(charging_kw);
        }
        std::borrow::Cow::Owned(t)
    }

    /// Evaluate one design: the inner loop, then the metrics and constraints. `warm` is a
    /// parent's converged state (same architecture), which the loop starts from.
    pub fn evaluate(&self, d: &Design, warm: Option<&Extra>) -> DesignResult {
        match self.evaluate_inner(d, warm) {
            Ok(r) => r,
            Err(e) => {
                tracing::debug!("design {d:?}: {e:#}");
                let mut extra = Extra::unknown();
                extra.architecture_index = d.architecture as f64;
                extra.failure_code = failure_index("configuration");
                DesignResult {
                    design: d.clone(),
                    metrics: None,
                    constraints: [2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                    extra,
                }
            }
        }
    }

    /// The inner loop (paper, Figure 1), charge-neutral: each iteration drives the track with
    /// the fuel the last run needed for a day, and — for a train whose storage is recharged
    /// on board (hybrids, fuel cell + buffer) — from the storage state the last run ended
    /// in, as the next run of a day's service would. It has converged when the fuel changes
    /// the day's fuel by at most `inner_loop.fuel_mass_tolerance` of the vehicle's mass and
    /// every storage ends within
    /// `inner_loop.charge_tolerance` of its usable window of where it started. What the run
    /// still took out of its storage is then refilled at the cost of the source that would
    /// refill it ([`ChargeBalance`]). A plug-in train starts each run full, and its grid
    /// refill is checked against the chargers a day's service meets (`g_recharge`).
    fn evaluate_inner(&self, d: &Design, warm: Option<&Extra>) -> anyhow::Result<DesignResult> {
        let cfg = &self.config;
        let spec = &self.catalog.architectures[d.architecture];
        let plug_in = spec.attributes().plug_in;
        let track = self.track_for(spec, d.size("stationary_charging_kw"));
        let distance_km = track.length_m() / 1e3;
        let opts = SimOptions { record: false, ..Default::default() };
        let diesel_kg_per_l = self.components.value("diesel_tank", "mass_kg_per_l")?;
        // A fitted warm start may lie a little outside what a run can end in: kept within it.
        let mut guess = warm.map_or(0.0, |w| w.fuel_kg_per_km.max(0.0));
        let mut start: StorageStart = match warm {
            Some(w) if !plug_in => [w.start_battery, w.start_supercapacitor, w.start_flywheel]
                .map(|f| f.is_finite().then(|| f.clamp(0.0, 1.0))),
            _ => [None; 3],
        };
        let mut iterations = 0;
        let mut converged = false;
        let (mut change, mut gap) = (f64::INFINITY, f64::INFINITY);
        let mut last: Option<(RunFigures, Vehicle, ChargeBalance)> = None;
        // The runs before the last, for a day that alternates between two kinds of run.
        let mut earlier: Vec<Judged> = Vec::new();
        let mut alternating = f64::NAN;
        let mut failure: Option<(&str, f64)> = None;
        let mut bill = None;
        while iterations < cfg.inner_loop.max_iterations {
            iterations += 1;
            let (vehicle, b) = self.vehicle(d, guess * cfg.service.daily_range_km, &start)?;
            let b = bill.insert(b);
            match ddm::simulate_shared(&track, &vehicle, Strategy::MinimumTime, &opts, &self.envelopes) {
                Ok(r) => {
                    let balance = ChargeBalance::of(&r, b, plug_in);
                    let fuel_kg = (r.diesel_fuel_l + balance.refill_diesel_l) * diesel_kg_per_l
                        + r.hydrogen_kg
                        + balance.refill_hydrogen_kg;
                    let new = fuel_kg / distance_km;
                    // What a wrong guess changes is the mass carried: the loop has converged
                    // when the day's fuel it would add or take away is a small share of the
                    // vehicle's mass (its effect on the fuel burnt is smaller still).
                    change = (new - guess).abs() * cfg.service.daily_range_km / vehicle.mass_kg;
                    gap = if plug_in { 0.0 } else { balance.gap };
                    let used = guess;
                    guess = new;
                    let figures = RunFigures::of(&r);
                    if change <= cfg.inner_loop.fuel_mass_tolerance && gap <= cfg.inner_loop.charge_tolerance {
                        last = Some((figures, vehicle, balance));
                        converged = true;
                        break;
                    }
                    let judged = Judged { figures, balance, guess: used, mass_kg: vehicle.mass_kg };
                    if let Some(day) = (!plug_in)
                        .then(|| alternating_day(&earlier, &judged, diesel_kg_per_l, distance_km, cfg))
                        .flatten()
                    {
                        (guess, change, gap) = (day.fuel_kg_per_km, day.change, 0.0);
                        alternating = day.rising_share;
                        last = Some((day.figures, vehicle, day.balance));
                        converged = true;
                        break;
                    }
                    earlier.push(judged);
                    if !plug_in {
                        start = next_run_start(&earlier);
                    }
                    last = Some((figures, vehicle, balance));
                }
                Err(e) => {
                    failure = Some(failure_of(&e, &track));
                    last = None;
                    break;
                }
            }
        }
        let bill = match bill {
            Some(b) => b,
            None => self.vehicle(d, guess * cfg.service.daily_range_km, &start)?.1,
        };
        let mut g = [0.0; 8];
        let mut extra = Extra::unknown();
        extra.fuel_kg_per_km = guess;
        extra.architecture_index = d.architecture as f64;
        extra.iterations = iterations as f64;
        extra.converged = f64::from(u8::from(converged));
        extra.distance_m = track.length_m();
        g[2] = (bill.pu_mass_kg - cfg.limits.pu_mass_limit_kg) / cfg.limits.pu_mass_limit_kg;
        g[3] = (bill.volume_m3 - cfg.limits.volume_budget_m3) / cfg.limits.volume_budget_m3;
        extra.pu_mass_kg = bill.pu_mass_kg;
        extra.volume_m3 = bill.volume_m3;
        extra.system_mass_kg = bill.system_mass_kg;
        extra.propulsion_kw = bill.propulsion_kw;
        let Some((run, vehicle, balance)) = last else {
            let (failure, completed) = failure.unwrap_or(("configuration", 0.0));
            // A run that gets further is less infeasible: 2 − completed share ∈ [1, 2].
            g[0] = 2.0 - completed;
            extra.failure_code = failure_index(failure);
            return Ok(DesignResult { design: d.clone(), metrics: None, constraints: g, extra });
        };
        // Timetable: lateness against the track times, relative.
        let (late, planned) = (run.late_s, run.planned_s);
        g[1] = if planned > 0.0 { late / planned } else { 0.0 };
        g[0] = -1.0;
        let diesel_l = run.diesel_l + balance.refill_diesel_l;
        let hydrogen_kg = run.hydrogen_kg + balance.refill_hydrogen_kg;
        // Hydrogen: what a day needs against the tank.
        let tank = d.size("hydrogen_tank_kg");
        let h2_day = hydrogen_kg / distance_km * cfg.service.daily_range_km;
        g[4] = if tank > 0.0 { (h2_day - tank) / tank } else { 0.0 };
        // A plug-in train leaves the depot full. Each turnaround's chargers give back what they
        // can; over the day's runs it must never fall below its window.
        // The day's deepest stored energy: a charge-neutral train repeats its run, so the
        // run's own; a plug-in train's falls run by run by what the turnarounds do not give
        // back, and within the last run by as much below its end as the run dips.
        let mut day_min_j = balance.run_min_j;
        g[5] = if plug_in && balance.usable_j > 0.0 && !self.network_day {
            let used_j = balance.start_j - balance.end_j;
            let recharge_j = d.size("stationary_charging_kw")
                * 1e3
                * cfg.service.turnaround_s
                * CHARGER_EFFICIENCY
                * balance.charge_efficiency;
            let runs = (cfg.service.daily_range_km / distance_km).ceil().max(1.0);
            let day_j = if used_j > 0.0 { used_j + (runs - 1.0) * (used_j - recharge_j).max(0.0) } else { 0.0 };
            day_min_j = balance.start_j - day_j + (balance.run_min_j - balance.end_j).min(0.0);
            // Never below the window, within the day's last run too: a run that dips below
            // where it ends (it recharges on the way, at a reversal) dips so in every run.
            (bill.storage.iter().map(|w| w.min_j).sum::<f64>() - day_min_j) / balance.usable_j
        } else {
            0.0
        };
        g[6] = gap - cfg.inner_loop.charge_tolerance;
        g[7] = change - cfg.inner_loop.fuel_mass_tolerance;
        let grid_j = run.external_j + balance.refill_grid_j;
        // What the storages still differ by after the refill: a surplus (end above start).
        let residual_storage_j = balance.start_j - balance.end_j - balance.refill_j;
        let consumption = Consumption {
            diesel_l_per_km: diesel_l / distance_km,
            hydrogen_kg_per_km: hydrogen_kg / distance_km,
            electricity_kwh_per_km: grid_j / 3.6e6 / distance_km,
            energy_kwh_per_km: (run.fuel_j + balance.refill_fuel_j + grid_j + residual_storage_j) / 3.6e6 / distance_km,
        };
        let mut capital = bill.capital;
        if capital.storage_eur > 0.0 && balance.usable_j > 0.0 {
            // Battery life from cycles: full-equivalent cycles per year from the throughput.
            let runs_per_year = cfg.service.annual_km / distance_km;
            let throughput_j = run.storage_absorbed_j;
            let capacity_j = d.size("battery_kwh") * 3.6e6;
            let cycles_per_year = throughput_j * runs_per_year / capacity_j;
            let cycles = self.components.value("battery", "cycles")?;
            if cycles_per_year > 0.0 && capacity_j > 0.0 {
                capital.storage_life_years = capital.storage_life_years.min(cycles / cycles_per_year);
            }
        }
        let average_speed_kmh = distance_km / (run.running_time_s / 3600.0);
        let m = metrics(
            &consumption,
            &capital,
            vehicle.mass_kg / 1e3,
            bill.volume_m3,
            average_speed_kmh,
            &self.components,
            cfg,
        )
        .context("metrics")?;
        if !m.is_finite() {
            tracing::debug!("design {d:?}: a metric is not finite: {m:?}");
            g[0] = 2.0;
            extra.failure_code = failure_index("not_finite");
            return Ok(DesignResult { design: d.clone(), metrics: None, constraints: g, extra });
        }
        extra.running_time_s = run.running_time_s;
        extra.mass_t = vehicle.mass_kg / 1e3;
        extra.diesel_l = diesel_l;
        extra.hydrogen_kg = hydrogen_kg;
        extra.electricity_kwh = grid_j / 3.6e6;
        extra.energy_kwh_per_km = m.energy_kwh_per_km;
        extra.co2_ttw_kg_per_km = m.co2_ttw_kg_per_km;
        extra.co2_wtw_kg_per_km = m.co2_wtw_kg_per_km;
        extra.energy_cost_eur_per_year = m.energy_cost_eur_per_year;
        extra.energy_cost_eur_per_km = m.energy_cost_eur_per_km;
        extra.capital_eur = m.capital_eur;
        extra.lcc_eur = m.lcc_eur;
        extra.lcc_eur_per_km = m.lcc_eur_per_km;
        extra.lcc_capital_eur_per_km = m.lcc_capital_eur_per_km;
        extra.lcc_replacement_eur_per_km = m.lcc_replacement_eur_per_km;
        extra.lcc_energy_eur_per_km = m.lcc_energy_eur_per_km;
        extra.lcc_maintenance_eur_per_km = m.lcc_maintenance_eur_per_km;
        extra.co2_ttw_t_per_year = m.co2_ttw_t_per_year;
        extra.co2_wtw_t_per_year = m.co2_wtw_t_per_year;
        extra.storage_usable_kwh = balance.usable_j / 3.6e6;
        extra.storage_start_kwh = balance.start_j / 3.6e6;
        extra.storage_end_kwh = balance.end_j / 3.6e6;
        extra.storage_min_kwh = if balance.usable_j > 0.0 { day_min_j / 3.6e6 } else { f64::NAN };
        extra.storage_refill_kwh = balance.refill_j / 3.6e6;
        extra.storage_refill_source_kwh = (balance.refill_fuel_j + balance.refill_grid_j) / 3.6e6;
        extra.alternating_share = alternating;
        if balance.usable_j > 0.0 {
            extra.storage_run_min_kwh = balance.run_min_j / 3.6e6;
            extra.storage_floor_kwh = bill.storage.iter().map(|w| w.min_j).sum::<f64>() / 3.6e6;
            extra.storage_charge_efficiency = balance.charge_efficiency;
        }
        // Where the next run would start: a child of this design starts there.
        [extra.start_battery, extra.start_supercapacitor, extra.start_flywheel] =
            balance.end.map(|f| f.unwrap_or(f64::NAN));
        let violated = g.iter().any(|v| *v > 0.0);
        extra.failure_code = if !violated {
            failure_index("none")
        } else {
            // The constraint violated most names the failure.
            let worst = (1..g.len()).max_by(|&a, &b| g[a].total_cmp(&g[b])).unwrap_or(1);
            failure_index(CONSTRAINT_FAILURES[worst])
        };
        Ok(DesignResult { design: d.clone(), metrics: Some(m), constraints: g, extra })
    }
}

/// Where a design with stationary charging has its chargers: the sections whose departure
/// station gets one — the origin, and wherever the train reverses or stands 5 minutes or
/// more [E].
pub fn charger_sections(track: &Track) -> Vec<usize> {
    let s = &track.sections;
    (0..s.len()).filter(|&i| i == 0 || s[i].reversal || s[i].stationary_time_s >= 300.0).collect()
}

/// What a catalogue component is priced and weighed per.
#[derive(Clone, Copy)]
enum Per {
    Kw,
    Kwh,
    KgH2,
}

impl Per {
    /// The catalogue's keys for mass, volume and cost per this unit.
    fn keys(self) -> [&'static str; 3] {
        match self {
            Per::Kw => ["mass_kg_per_kw", "volume_m3_per_kw", "cost_eur_per_kw"],
            Per::Kwh => ["mass_kg_per_kwh", "volume_m3_per_kwh", "cost_eur_per_kwh"],
            Per::KgH2 => ["mass_kg_per_kg_h2", "volume_m3_per_kg_h2", "cost_eur_per_kg_h2"],
        }
    }
}

/// Add `amount` of a catalogue component, priced and weighed `per` its unit.
fn add_component(bill: &mut Bill, c: &ComponentCatalog, group: &str, per: Per, amount: f64) -> anyhow::Result<()> {
    let [mass, volume, cost] = per.keys();
    add(bill, amount * c.value(group, mass)?, amount * c.value(group, volume)?, amount * c.value(group, cost)?);
    Ok(())
}

fn add(bill: &mut Bill, mass_kg: f64, volume_m3: f64, cost_eur: f64) {
    bill.system_mass_kg += mass_kg;
    bill.volume_m3 += volume_m3;
    bill.capital.capital_eur += cost_eur;
}

/// Where in [`FAILURES`] a failure stands.
fn failure_index(name: &str) -> f64 {
    FAILURES.iter().position(|f| *f == name).expect("a known failure") as f64
}

/// A storage module's totals in a run.
fn totals(r: &ddm::RunResult, kind: ModuleKind) -> Option<&ddm::power::ModuleTotals> {
    r.modules.iter().find(|(k, _)| *k == kind).map(|(_, t)| t)
}

/// A run's storage books closed: what the storages held at its start and end, and what
/// bringing them back costs, charged to the source that would refill them — the engine or
/// fuel cell at its mean efficiency from fuel to bus in this run (its best efficiency if it
/// never ran), or for a plug-in train the grid through the charger. The storage's own
/// charging loss is its mean loss per unit of energy through it in the run.
#[derive(Debug, Clone, Copy, Default)]
struct ChargeBalance {
    usable_j: f64,
    start_j: f64,
    end_j: f64,
    /// The least stored energy within the run, summed over the storages.
    run_min_j: f64,
    /// The largest |end − start| of one storage, as a share of its usable window.
    gap: f64,
    /// Stored energy put back: Σ max(0, start − end) over the storages.
    refill_j: f64,
    /// Bus energy into the storages per stored energy gained (their charging efficiency).
    charge_efficiency: f64,
    /// What the refill costs: fuel at its heating value, or grid energy (J), and as litres
    /// or kilograms.
    refill_fuel_j: f64,
    refill_grid_j: f64,
    refill_diesel_l: f64,
    refill_hydrogen_kg: f64,
    /// Each storage's start and end state as a share of its window.
    start: StorageStart,
    end: StorageStart,
}

/// What [`DesignSpace::day_of_runs`] drove: the runs' fuel, summed, and how many of them
/// ended with more in the storage than they began with.
#[derive(Debug, Clone, Copy, Default)]
pub struct DayOfRuns {
    pub runs: usize,
    pub diesel_l: f64,
    pub hydrogen_kg: f64,
    pub rising: usize,
}

/// What the framework reads of a run: its own fuel (before any refill), its books' fuel and
/// grid energy, the energy its storages took in, its running time and its lateness.
#[derive(Debug, Clone, Copy)]
struct RunFigures {
    diesel_l: f64,
    hydrogen_kg: f64,
    fuel_j: f64,
    /// Energy from wayside supplies less what went back to them, J.
    external_j: f64,
    storage_absorbed_j: f64,
    running_time_s: f64,
    /// Time behind the track times, summed over the sections that have one, and those times.
    late_s: f64,
    planned_s: f64,
}

impl RunFigures {
    fn of(r: &ddm::RunResult) -> RunFigures {
        let (late_s, planned_s) = r.sections.iter().fold((0.0, 0.0), |(l, p), s| match s.track_time_s {
            Some(tt) => (l + (s.running_time_s - tt).max(0.0), p + tt),
            None => (l, p),
        });
        RunFigures {
            diesel_l: r.diesel_fuel_l,
            hydrogen_kg: r.hydrogen_kg,
            fuel_j: r.books.fuel_j,
            external_j: r.books.external_in_j - r.books.external_out_j,
            storage_absorbed_j: r.modules.iter().filter(|(k, _)| k.is_storage()).map(|(_, t)| t.absorbed_j).sum(),
            running_time_s: r.running_time_s(),
            late_s,
            planned_s,
        }
    }

    /// A day of runs `a` and `b` in the shares `wa` and `1 − wa`: the energy and time their
    /// mean, the lateness the worse of the two (each run of the day keeps its times or not).
    fn mix(a: &RunFigures, wa: f64, b: &RunFigures) -> RunFigures {
        let wb = 1.0 - wa;
        let m = |x: f64, y: f64| wa * x + wb * y;
        RunFigures {
            diesel_l: m(a.diesel_l, b.diesel_l),
            hydrogen_kg: m(a.hydrogen_kg, b.hydrogen_kg),
            fuel_j: m(a.fuel_j, b.fuel_j),
            external_j: m(a.external_j, b.external_j),
            storage_absorbed_j: m(a.storage_absorbed_j, b.storage_absorbed_j),
            running_time_s: m(a.running_time_s, b.running_time_s),
            late_s: a.late_s.max(b.late_s),
            planned_s: a.planned_s.max(b.planned_s),
        }
    }
}

/// A run of the inner loop that did not converge alone, kept to pair with a later one.
struct Judged {
    figures: RunFigures,
    balance: ChargeBalance,
    /// The fuel per km the run carried (the guess it was driven with), and its vehicle's mass.
    guess: f64,
    mass_kg: f64,
}

/// A day that alternates between two kinds of run, as one run's figures.
struct AlternatingDay {
    /// The share of the day's runs that end above their start.
    rising_share: f64,
    figures: RunFigures,
    balance: ChargeBalance,
    fuel_kg_per_km: f64,
    /// The fuel criterion's figure for the day (the larger of the two runs').
    change: f64,
}

/// The one storage (its place in [`STORAGE_KINDS`]), its start share and its change over a
/// run (end − start), as a share of its window; `None` where the run has not exactly one
/// storage.
fn storage_move(b: &ChargeBalance) -> Option<(usize, f64, f64)> {
    let mut moves =
        b.start.iter().zip(&b.end).enumerate().filter_map(|(k, (s, e))| s.zip(*e).map(|(s, e)| (k, s, e - s)));
    let one = moves.next()?;
    moves.next().is_none().then_some(one)
}

/// Where the next run starts once two runs moved the one storage opposite ways, if `next`
/// (the plain or secant step) leaves the narrowest such pair: the root of the line through
/// the pair (false position), kept within its middle half, so that the bracket narrows by a
/// quarter at least — where the end state jumps across the start, the secant from two runs
/// on one side of the jump threw the start far off, and the loop never came within the
/// tolerance of it. `None` without such a pair, or where `next` lies within it.
fn bracketed_start(runs: &[Judged], next: StorageStart) -> Option<(usize, f64)> {
    let moves: Vec<(usize, f64, f64)> = runs.iter().filter_map(|r| storage_move(&r.balance)).collect();
    let mut best: Option<((f64, f64), (f64, f64))> = None;
    for &(k, s, ds) in &moves {
        for &(k0, s0, ds0) in &moves {
            if k != k0 || ds <= 0.0 || ds0 >= 0.0 {
                continue;
            }
            if best.is_none_or(|(p, n)| (s0 - s).abs() < (n.0 - p.0).abs()) {
                best = Some(((s, ds), (s0, ds0)));
            }
        }
    }
    let ((sp, gp), (sn, gn)) = best?;
    let (k, ..) = moves[0];
    let root = sp - gp * (sn - sp) / (gn - gp);
    let (lo, hi) = (sp.min(sn), sp.max(sn));
    if next[k].is_some_and(|s| lo < s && s < hi) {
        return None;
    }
    let quarter = 0.25 * (hi - lo);
    Some((k, root.clamp(lo + quarter, hi - quarter)))
}

/// Where the loop's runs have no fixed point — on a short line, the end state jumps across
/// the start where a start-stop decision of the engine flips, so that a run started a little
/// lower ends above its start and one started a little higher ends below — a day of service
/// alternates between the two kinds of run, in the shares that leave the storage where the
/// day began: `wa·Δa + (1 − wa)·Δb = 0`. Such a pair is the last run and an earlier one whose
/// storage moved the other way, started within `inner_loop.charge_tolerance` of the window
/// of each other (the nearest, the latest of equals), each run carrying within the fuel
/// tolerance of the day's fuel. The day is then charge-neutral: nothing is refilled, and its
/// fuel and energy are the two runs' in those shares. (Where the end state is continuous the
/// same pair brackets the fixed point, and the shares interpolate to it.)
fn alternating_day(
    earlier: &[Judged],
    last: &Judged,
    diesel_kg_per_l: f64,
    distance_km: f64,
    cfg: &DesignConfig,
) -> Option<AlternatingDay> {
    let (_, s, ds) = storage_move(&last.balance)?;
    // The latest of equals: the first minimum, from the last run back.
    let (other, s0, ds0) = earlier
        .iter()
        .rev()
        .filter_map(|e| {
            let (_, s0, ds0) = storage_move(&e.balance)?;
            (ds0 * ds < 0.0 && (s0 - s).abs() <= cfg.inner_loop.charge_tolerance).then_some((e, s0, ds0))
        })
        .min_by(|a, b| (a.1 - s).abs().total_cmp(&(b.1 - s).abs()))?;
    // The earlier run's share of the day.
    let wa = ds / (ds - ds0);
    let figures = RunFigures::mix(&other.figures, wa, &last.figures);
    let fuel_kg_per_km = (figures.diesel_l * diesel_kg_per_l + figures.hydrogen_kg) / distance_km;
    let change = [other, last]
        .iter()
        .map(|j| (fuel_kg_per_km - j.guess).abs() * cfg.service.daily_range_km / j.mass_kg)
        .fold(0.0, f64::max);
    if change > cfg.inner_loop.fuel_mass_tolerance {
        return None;
    }
    let (a, b) = (&other.balance, &last.balance);
    let share = wa * s0 + (1.0 - wa) * s;
    let start_j = wa * a.start_j + (1.0 - wa) * b.start_j;
    let end = b.start.map(|k| k.map(|_| share));
    let balance = ChargeBalance {
        usable_j: b.usable_j,
        start_j,
        end_j: start_j,
        run_min_j: a.run_min_j.min(b.run_min_j),
        gap: 0.0,
        refill_j: 0.0,
        charge_efficiency: 1.0,
        refill_fuel_j: 0.0,
        refill_grid_j: 0.0,
        refill_diesel_l: 0.0,
        refill_hydrogen_kg: 0.0,
        start: end,
        end,
    };
    let rising_share = if ds0 > 0.0 { wa } else { 1.0 - wa };
    Some(AlternatingDay { rising_share, figures, balance, fuel_kg_per_km, change })
}

/// Where the loop's next run starts after `runs` (in order, the last the one just driven):
/// the secant's step from the last two ([`next_start`]), or, where that leaves the narrowest
/// pair of runs that moved the storage opposite ways, within that pair ([`bracketed_start`]).
fn next_run_start(runs: &[Judged]) -> StorageStart {
    let Some((this, before)) = runs.split_last() else { return [None; 3] };
    let mut next = next_start(before.last().map(|j| &j.balance), &this.balance);
    if let Some((k, s)) = bracketed_start(runs, next) {
        next[k] = Some(s);
    }
    next
}

/// The largest factor by which [`next_start`] moves a start beyond where the run ended.
const SECANT_MOST: f64 = 10.0;

/// Where each storage's next run starts: where this one ended, or, from the second run on, the
/// secant's estimate of the run's fixed point (the start that the run ends in): with
/// `g(s) = end − start`, `s − g(s)·(s − s′)/(g(s) − g(s′))` from this run and the one
/// before (`before`, the loop's last run). Where the run hardly moves the state — a short line, whose
/// charge-sustaining controller barely acts in one run — the plain iteration creeps towards the
/// fixed point by a few per cent of the gap a run (the end state's slope in the start near 1)
/// and stopped wherever the tolerance was first met, or not within the loop's runs at all;
/// the secant goes to it. Taken only where the slope it sees is below 1 (the run contracts),
/// at most [`SECANT_MOST`] times the plain step, within the window.
fn next_start(before: Option<&ChargeBalance>, balance: &ChargeBalance) -> StorageStart {
    let mut next = balance.end;
    let Some(before) = before else { return next };
    for (k, slot) in next.iter_mut().enumerate() {
        let (Some(s), Some(e), Some(s0), Some(e0)) = (balance.start[k], balance.end[k], before.start[k], before.end[k])
        else {
            continue;
        };
        let (g, g0) = (e - s, e0 - s0);
        // The end state's slope in the start, 1 + (g − g0)/(s − s0), below 1.
        if s != s0 && (g - g0) / (s - s0) < 0.0 {
            let factor = ((s - s0) / (g0 - g)).min(SECANT_MOST);
            *slot = Some((s + factor * g).clamp(0.0, 1.0));
        }
    }
    next
}

impl ChargeBalance {
    fn of(r: &ddm::RunResult, bill: &Bill, plug_in: bool) -> ChargeBalance {
        let mut b = ChargeBalance { charge_efficiency: 1.0, ..Default::default() };
        let mut refill_bus_j = 0.0;
        for w in &bill.storage {
            let Some(t) = totals(r, w.kind) else { continue };
            b.usable_j += w.usable_j();
            b.start_j += t.stored_start_j;
            b.end_j += t.stored_end_j;
            b.run_min_j += t.soc_min.map_or(t.stored_start_j.min(t.stored_end_j), |s| w.stored_at(s));
            b.gap = b.gap.max((t.stored_end_j - t.stored_start_j).abs() / w.usable_j());
            if let Some(k) = STORAGE_KINDS.iter().position(|k| *k == w.kind) {
                b.start[k] = Some(w.share(t.stored_start_j));
                b.end[k] = Some(w.share(t.stored_end_j));
            }
            let deficit_j = (t.stored_start_j - t.stored_end_j).max(0.0);
            let throughput_j = t.absorbed_j + t.delivered_j;
            let eta = if throughput_j > 0.0 { (1.0 - t.loss_j / throughput_j).clamp(0.5, 1.0) } else { 1.0 };
            b.refill_j += deficit_j;
            refill_bus_j += deficit_j / eta;
        }
        if b.refill_j > 0.0 {
            b.charge_efficiency = b.refill_j / refill_bus_j;
        }
        if refill_bus_j <= 0.0 {
            return b;
        }
        let mean_efficiency = |t: Option<&ddm::power::ModuleTotals>| match t {
            Some(t) if t.fuel_j > 0.0 && t.delivered_j > 0.0 => t.delivered_j / t.fuel_j,
            _ => bill.primary_best_efficiency,
        };
        let (diesel, fuel_cell) = (totals(r, ModuleKind::Diesel), totals(r, ModuleKind::FuelCell));
        match (r.fuel_j_per_l, r.hydrogen_j_per_kg) {
            (Some(j_per_l), _) if !plug_in && diesel.is_some() => {
                b.refill_fuel_j = refill_bus_j / mean_efficiency(diesel);
                b.refill_diesel_l = b.refill_fuel_j / j_per_l;
            }
            (_, Some(j_per_kg)) if !plug_in && fuel_cell.is_some() => {
                b.refill_fuel_j = refill_bus_j / mean_efficiency(fuel_cell);
                b.refill_hydrogen_kg = b.refill_fuel_j / j_per_kg;
            }
            // Plug-in, or no source on board: the grid, through a charger.
            _ => b.refill_grid_j = refill_bus_j / CHARGER_EFFICIENCY,
        }
        b
    }
}

/// Failure name and the share of the track completed.
fn failure_of(e: &RunError, track: &Track) -> (&'static str, f64) {
    let done = |section: usize, offset: f64| {
        let before: f64 = track.sections.iter().take(section).map(|s| s.length_m()).sum();
        ((before + offset) / track.length_m()).clamp(0.0, 1.0)
    };
    match e {
        RunError::EnergyExhausted { section, offset_m, .. } => ("energy_exhausted", done(*section, *offset_m)),
        RunError::Stalled { section, offset_m, .. } => ("stalled", done(*section, *offset_m)),
        RunError::CannotBrake { section, offset_m, .. } => ("cannot_brake", done(*section, *offset_m)),
        RunError::NoArrival { section, offset_m, .. } | RunError::NoMotion { section, offset_m, .. } => {
            ("no_arrival", done(*section, *offset_m))
        }
        RunError::BadStep { .. } | RunError::BadRules { .. } | RunError::TooLarge { .. } => ("configuration", 0.0),
    }
}

/// The optimisation problem of one architecture on one track for `optim`: the paper's GA
/// "optimizes each propulsion architecture by its specific set of design variables", so the
/// variables are that architecture's sizes alone, within its bounds.
pub struct TrackProblem<'a> {
    pub space: &'a DesignSpace,
    pub architecture: usize,
    pub objectives: Vec<String>,
}

impl TrackProblem<'_> {
    /// The design a point of this problem's variable space stands for.
    pub fn decode(&self, x: &[f64]) -> Design {
        let spec = &self.space.catalog.architectures[self.architecture];
        let mut sizes = [None; N_SIZES];
        for (v, value) in spec.variables.iter().zip(x) {
            if let Some(i) = SIZE_VARIABLES.iter().position(|n| *n == v.name) {
                sizes[i] = Some(value.clamp(v.low, v.high));
            }
        }
        // A module the architecture has at a fixed size is a size of the design too: a
        // battery train's pantograph is in its row, not null.
        if let Some(i) = SIZE_VARIABLES.iter().position(|n| *n == "overhead_line_kw")
            && sizes[i].is_none()
            && spec.modules.iter().any(|m| m == "overhead_line")
        {
            sizes[i] = Some(FIXED_OVERHEAD_LINE_KW);
        }
        Design { architecture: self.architecture, sizes }
    }
}

impl optim::Problem for TrackProblem<'_> {
    fn variables(&self) -> Vec<optim::Variable> {
        let spec = &self.space.catalog.architectures[self.architecture];
        let catalog = &self.space.catalog;
        spec.variables
            .iter()
            .map(|v| match catalog.step(&v.name) {
                Some(step) => optim::Variable::Stepped { low: v.low, high: v.high, step },
                None => optim::Variable::Real { low: v.low, high: v.high },
            })
            .collect()
    }
    fn n_objectives(&self) -> usize {
        self.objectives.len()
    }
    fn evaluate(&self, x: &[f64]) -> optim::Evaluation {
        self.evaluate_warm(x, None)
    }
    fn evaluate_warm(&self, x: &[f64], from: Option<&[f64]>) -> optim::Evaluation {
        let d = self.decode(x);
        // Warm start from a converged state: the nearest converged design's, else the parent's.
        let warm = from.and_then(Extra::from_slice).filter(|p| p.converged > 0.0);
        let r = self.space.evaluate(&d, warm.as_ref());
        let objectives = match &r.metrics {
            Some(m) => self.objectives.iter().map(|o| m.objective(o)).collect(),
            // The optimiser's internal penalty; never written (the tables write null).
            None => vec![1e12; self.objectives.len()],
        };
        optim::Evaluation { objectives, constraints: r.constraints.to_vec(), extra: r.extra.to_vec() }
    }
    /// A design whose inner loop converged: its fuel and storage state are where a child of
    /// similar sizes settles.
    fn warm_starts(&self, extra: &[f64]) -> bool {
        Extra::from_slice(extra).is_some_and(|e| e.converged > 0.0)
    }
    /// The converged fuel and storage states, which vary smoothly with the sizes: a child's
    /// inner loop starts from a plane fitted through its nearest converged designs' (a
    /// supercapacitor's converged share moves by about 1 % of its window per 10 kW of diesel,
    /// as much as the loop's tolerance).
    fn warm_fitted(&self) -> Vec<usize> {
        ["fuel_kg_per_km", "start_battery", "start_supercapacitor", "start_flywheel"]
            .iter()
            .filter_map(|name| EXTRA.iter().position(|e| e == name))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run whose storage (the supercapacitor's place) ends at `a + b·start`.
    fn linear_run(start: f64, a: f64, b: f64) -> ChargeBalance {
        let mut balance = ChargeBalance::default();
        balance.start[1] = Some(start);
        balance.end[1] = Some(a + b * start);
        balance
    }

    #[test]
    fn the_secant_goes_to_the_fixed_point_of_a_linear_run() {
        // End = 0.05 + 0.9·start: the fixed point 0.5; the plain iteration closes a tenth of the
        // gap a run (from 0.2: 0.23, 0.257, …), the secant lands on it at the second run.
        let (a, b) = (0.05, 0.9);
        let run1 = linear_run(0.2, a, b);
        let first = next_start(None, &run1);
        assert_eq!(first[1], Some(a + b * 0.2), "the first run: where it ended");
        assert_eq!([first[0], first[2]], [None, None]);
        let second = next_start(Some(&run1), &linear_run(first[1].unwrap(), a, b));
        assert!((second[1].unwrap() - a / (1.0 - b)).abs() < 1e-12, "{second:?}");
        // A slope near 1: at most SECANT_MOST plain steps; a slope above 1: the plain step.
        for (b, factor) in [(0.99, SECANT_MOST), (1.2, 1.0)] {
            let run1 = linear_run(0.3, 0.0, b);
            let s1 = next_start(None, &run1)[1].unwrap();
            let s2 = next_start(Some(&run1), &linear_run(s1, 0.0, b))[1].unwrap();
            let plain = b * s1 - s1;
            assert!((s2 - (s1 + factor * plain).clamp(0.0, 1.0)).abs() < 1e-12, "slope {b}: {s2}");
        }
    }

    /// A run of the loop: its storage (the battery's place) from `start` to `end`, the diesel
    /// it burnt, the fuel per km it carried.
    fn judged(start: f64, end: f64, diesel_l: f64, guess: f64) -> Judged {
        let mut balance = ChargeBalance { usable_j: 1e8, start_j: 1e8 * start, end_j: 1e8 * end, ..Default::default() };
        (balance.start[0], balance.end[0]) = (Some(start), Some(end));
        let figures = RunFigures {
            diesel_l,
            hydrogen_kg: 0.0,
            fuel_j: diesel_l * 3.6e7,
            external_j: 0.0,
            storage_absorbed_j: 0.0,
            running_time_s: 600.0,
            late_s: if diesel_l > 10.5 { 12.0 } else { 0.0 },
            planned_s: 600.0,
        };
        Judged { figures, balance, guess, mass_kg: 1e5 }
    }

    #[test]
    fn a_day_alternating_between_two_runs_is_charge_neutral_in_their_shares() {
        let cfg = space().config;
        // Per km at 0.84 kg/l over 10 km: 10.6 l a run is 0.8904 kg/km.
        let (kg_per_l, km) = (0.84, 10.0);
        let guess = 10.6 * kg_per_l / km;
        // Run A rises by 3 % of the window, run B, started 0.5 % higher, falls by 2 %: the day
        // runs A 40 % of the time (0.4·3 − 0.6·2 = 0).
        let (a, b) = (judged(0.30, 0.33, 10.0, guess), judged(0.305, 0.285, 11.0, guess));
        let day = alternating_day(&[a], &b, kg_per_l, km, &cfg).expect("a pair");
        assert!((day.rising_share - 0.4).abs() < 1e-12, "{}", day.rising_share);
        assert!((day.figures.diesel_l - 10.6).abs() < 1e-12 && (day.fuel_kg_per_km - guess).abs() < 1e-12);
        assert_eq!(day.change, 0.0);
        // Late in one kind of run is late in the day.
        assert_eq!(day.figures.late_s, 12.0);
        // Nothing refilled, the storage where the day began, the next day from the mean start.
        let bal = &day.balance;
        assert_eq!((bal.refill_j, bal.refill_diesel_l, bal.gap), (0.0, 0.0, 0.0));
        assert_eq!(bal.start_j, bal.end_j);
        assert!((bal.end[0].unwrap() - (0.4 * 0.30 + 0.6 * 0.305)).abs() < 1e-12);
        // The same pair in the other order: the same day.
        let day2 =
            alternating_day(&[judged(0.305, 0.285, 11.0, guess)], &judged(0.30, 0.33, 10.0, guess), kg_per_l, km, &cfg)
                .unwrap();
        assert!((day2.figures.diesel_l - 10.6).abs() < 1e-12 && (day2.rising_share - 0.4).abs() < 1e-12);
        // No pair: both rising; starts 2 % of the window apart (beyond the 1 % tolerance); a
        // day whose fuel is 0.2 % of the mass away from what the runs carried (0.1 % allowed).
        let rising = judged(0.305, 0.31, 11.0, guess);
        assert!(alternating_day(&[judged(0.30, 0.33, 10.0, guess)], &rising, kg_per_l, km, &cfg).is_none());
        let far = judged(0.32, 0.30, 11.0, guess);
        assert!(alternating_day(&[judged(0.30, 0.33, 10.0, guess)], &far, kg_per_l, km, &cfg).is_none());
        let off = guess + 0.002 * 1e5 / cfg.service.daily_range_km;
        assert!(
            alternating_day(&[judged(0.30, 0.33, 10.0, off)], &judged(0.305, 0.285, 11.0, off), kg_per_l, km, &cfg)
                .is_none()
        );
        // The nearest earlier run of the other kind pairs (0.303, not 0.296).
        let day3 = alternating_day(
            &[judged(0.296, 0.326, 10.0, guess), judged(0.303, 0.333, 10.0, guess)],
            &b,
            kg_per_l,
            km,
            &cfg,
        )
        .unwrap();
        assert!((day3.balance.end[0].unwrap() - (0.4 * 0.303 + 0.6 * 0.305)).abs() < 1e-12);
    }

    #[test]
    fn a_bracketed_fixed_point_is_approached_from_within_the_bracket() {
        let runs = [judged(0.2, 0.22, 10.0, 0.0), judged(0.3, 0.27, 10.0, 0.0), judged(0.5, 0.45, 10.0, 0.0)];
        // The narrowest pair that moved opposite ways: 0.2 (+0.02) and 0.3 (−0.03); the line
        // through them is zero at 0.24, within the pair's middle half.
        let away: StorageStart = [Some(0.6), None, None];
        let (k, s) = bracketed_start(&runs, away).unwrap();
        assert!(k == 0 && (s - 0.24).abs() < 1e-12, "{s}");
        // A next start within the pair stands.
        assert!(bracketed_start(&runs, [Some(0.25), None, None]).is_none());
        // A root near one end: held a quarter of the pair inside.
        let lopsided = [judged(0.2, 0.201, 10.0, 0.0), judged(0.3, 0.25, 10.0, 0.0)];
        assert!((bracketed_start(&lopsided, away).unwrap().1 - 0.225).abs() < 1e-12);
        // No pair, no bracket.
        assert!(bracketed_start(&runs[1..], away).is_none());
    }

    fn root() -> std::path::PathBuf {
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
    }

    pub fn space() -> DesignSpace {
        let r = root();
        DesignSpace {
            track: ddm::read_track(&r.join("data/tracks/ulm-oberstdorf.xml")).unwrap(),
            catalog: ArchitectureCatalog::load(&r.join("config/architectures.toml")).unwrap(),
            components: ComponentCatalog::load(&r.join("config/components.toml")).unwrap(),
            config: DesignConfig::load(&r.join("config/design.toml")).unwrap(),
            network_day: false,
            envelopes: Default::default(),
        }
    }

    fn design(space: &DesignSpace, arch: &str, sizes: &[(&str, f64)]) -> Design {
        let architecture = space.catalog.architectures.iter().position(|a| a.id == arch).unwrap();
        let mut d = Design { architecture, sizes: [None; N_SIZES] };
        for (name, v) in sizes {
            d.sizes[SIZE_VARIABLES.iter().position(|s| s == name).unwrap()] = Some(*v);
        }
        d
    }

    fn show(r: &DesignResult) -> String {
        let named: Vec<String> = EXTRA.iter().zip(r.extra.to_vec()).map(|(n, v)| format!("{n}={v:.3}")).collect();
        format!("g={:?} {}", r.constraints, named.join(" "))
    }

    fn get(r: &DesignResult, name: &str) -> f64 {
        r.extra.to_vec()[EXTRA.iter().position(|n| *n == name).unwrap()]
    }

    fn feasible(r: &DesignResult) -> bool {
        r.constraints.iter().all(|g| *g <= 0.0)
    }

    /// Stored energy taken out of the storages and not paid for, as a share of their window.
    fn unpaid(r: &DesignResult) -> f64 {
        let e = &r.extra;
        (e.storage_start_kwh - e.storage_end_kwh - e.storage_refill_kwh) / e.storage_usable_kwh.max(1e-9)
    }

    #[test]
    fn a_vt612_sized_diesel_reproduces_the_vt612_and_the_hybrid_is_charge_neutral() {
        let s = space();
        let diesel = s.evaluate(&design(&s, "diesel_hydraulic", &[("diesel_kw", 1120.0)]), None);
        println!("diesel: {}", show(&diesel));
        assert!(feasible(&diesel));
        // The mass model gives a VT612-like train: 116 t in service (de.wikipedia).
        assert!((get(&diesel, "mass_t") - 116.0).abs() < 5.0, "mass {}", get(&diesel, "mass_t"));
        // Table 3's DLR fuel, 248 l, within its 10 %.
        assert!((get(&diesel, "diesel_l") - 248.0).abs() / 248.0 < 0.10, "fuel {}", get(&diesel, "diesel_l"));
        assert!(get(&diesel, "iterations") >= 2.0 && get(&diesel, "converged") == 1.0);
        assert_eq!(get(&diesel, "storage_usable_kwh"), 0.0);
        assert!(get(&diesel, "storage_min_kwh").is_nan(), "no storage, no deepest state: null");
        // The retrofit of the vehicle library: one engine out, a 150 kWh battery in.
        let hybrid = s.evaluate(&design(&s, "diesel_battery", &[("diesel_kw", 560.0), ("battery_kwh", 150.0)]), None);
        println!("hybrid: {}", show(&hybrid));
        assert!(feasible(&hybrid));
        // Charge-neutral: it ends within 1 % of its window of where it started, and what it
        // took out is paid for.
        let e = &hybrid.extra;
        assert!((e.storage_start_kwh - e.storage_end_kwh).abs() <= 0.01 * e.storage_usable_kwh, "{}", show(&hybrid));
        assert!(unpaid(&hybrid) <= 1e-12, "unpaid {}", unpaid(&hybrid));
        assert!((e.storage_usable_kwh - 0.7 * 150.0).abs() < 1e-9, "SOC window 0.2 … 0.9");
        // Its day's deepest state is within its run, inside the window (0.2 × 150 kWh).
        assert!(e.storage_min_kwh <= e.storage_start_kwh.min(e.storage_end_kwh) && e.storage_min_kwh >= 30.0 - 1e-9);
        // Saving: positive, and not above the best published figure for such a retrofit
        // (physics.md: > 15 % on the Staudenbahn, up to 20 % simulated on Radolfzell–
        // Friedrichshafen). The README says where it stands against the 13 % lower end.
        let saving = 1.0 - get(&hybrid, "diesel_l") / get(&diesel, "diesel_l");
        println!("charge-neutral fuel saving of the retrofit: {:.1} %", saving * 100.0);
        assert!(saving > 0.0 && saving <= 0.20, "saving {:.1} %", saving * 100.0);
        // A warm start from the converged state needs fewer iterations and gives the same result.
        let warm = s.evaluate(&hybrid.design, Some(&hybrid.extra));
        assert!(get(&warm, "iterations") < get(&hybrid, "iterations"));
        assert!((get(&warm, "diesel_l") - get(&hybrid, "diesel_l")).abs() / get(&hybrid, "diesel_l") < 0.005);
    }

    #[test]
    fn the_charge_neutral_state_does_not_depend_on_where_the_loop_starts() {
        let s = space();
        for (arch, sizes) in [
            ("diesel_battery", vec![("diesel_kw", 400.0), ("battery_kwh", 300.0)]),
            ("diesel_supercapacitor", vec![("diesel_kw", 600.0), ("supercapacitor_kwh", 8.0)]),
            ("fuel_cell_battery", vec![("fuel_cell_kw", 400.0), ("battery_kwh", 300.0), ("hydrogen_tank_kg", 250.0)]),
        ] {
            let d = design(&s, arch, &sizes);
            let from = |share: f64| {
                let mut warm = Extra::unknown();
                warm.converged = 1.0;
                warm.fuel_kg_per_km = 0.0;
                [warm.start_battery, warm.start_supercapacitor, warm.start_flywheel] = [share; 3];
                s.evaluate(&d, Some(&warm))
            };
            // From low in the window (not its bottom: a fuel cell ramps too slowly to start a run
            // from an empty buffer) and from its top.
            let (empty, full) = (from(0.3), from(1.0));
            println!("{arch} from empty: {}\n{arch} from full: {}", show(&empty), show(&full));
            for r in [&empty, &full] {
                assert_eq!(get(r, "converged"), 1.0, "{arch}: {:?}", r.constraints);
                assert!(r.constraints[6] <= 0.0 && r.constraints[0] < 0.0, "{arch}: {:?}", r.constraints);
                assert!(unpaid(r) <= 1e-12);
            }
            // Fuel or hydrogen: the same periodic run from either end, to the loops' tolerances
            // (0.1 % of the mass carried, 1 % of the window refilled at ≈ 40 % efficiency).
            let fuel = |r: &DesignResult| get(r, "diesel_l") + get(r, "hydrogen_kg");
            let diff = (fuel(&empty) - fuel(&full)).abs() / fuel(&full);
            assert!(diff < 0.015, "{arch}: {:.2} % apart", diff * 100.0);
            // Without the refill, a run begun full would be cheaper than one begun empty.
            assert!(full.extra.storage_refill_kwh >= 0.0 && empty.extra.storage_refill_kwh >= 0.0);
        }
    }

    #[test]
    fn a_battery_train_needs_chargers_that_give_back_what_a_day_of_runs_uses() {
        let s = space();
        let bemu = |s: &DesignSpace, kwh: f64, charger_kw: f64| {
            s.evaluate(
                &design(s, "battery_electric", &[("battery_kwh", kwh), ("stationary_charging_kw", charger_kw)]),
                None,
            )
        };
        // Too small for the 129.7 km without charging: it runs empty, graded by how far it got.
        let small = bemu(&s, 900.0, 0.0);
        println!("900 kWh, no charging: {}", show(&small));
        assert!(small.constraints[0] > 1.0 && small.constraints[0] < 2.0);
        assert_eq!(FAILURES[get(&small, "failure_code") as usize], "energy_exhausted");
        assert!(small.metrics.is_none() && get(&small, "lcc_eur_per_km").is_nan(), "no metrics for a failed run");
        // Sized for the line, it completes a run, but a 600 km day is five runs with nothing to
        // recharge between them.
        let big = bemu(&s, 1400.0, 0.0);
        println!("1400 kWh, no charging: {}", show(&big));
        assert_eq!(big.constraints[0], -1.0);
        assert!(big.constraints[5] > 0.0, "{:?}", big.constraints);
        assert_eq!(FAILURES[get(&big, "failure_code") as usize], "recharge");
        // Its day's deepest state: full, less what each of the day's runs uses (no charger
        // gives any back), below the window's 0.2 × 1400 kWh — why it is infeasible.
        let e = &big.extra;
        let runs = (s.config.service.daily_range_km / (s.track.length_m() / 1e3)).ceil();
        assert!(e.storage_min_kwh <= e.storage_start_kwh - runs * (e.storage_start_kwh - e.storage_end_kwh) + 1e-6);
        assert!(e.storage_min_kwh < 0.2 * 1400.0, "{}", show(&big));
        // With a day of one run (the depot charges it overnight) it is feasible.
        let mut one_run = space();
        one_run.config.service.daily_range_km = one_run.track.length_m() / 1e3;
        let big_one = bemu(&one_run, 1400.0, 0.0);
        assert!(feasible(&big_one), "{:?}", big_one.constraints);
        // The grid pays for what the run used: the refill through the charger.
        let e = &big_one.extra;
        assert!(e.storage_refill_kwh > 0.0 && e.storage_refill_source_kwh >= e.storage_refill_kwh / CHARGER_EFFICIENCY);
        assert!(e.electricity_kwh >= e.storage_refill_source_kwh - 1e-9);
        assert!(unpaid(&big_one) <= 1e-12);
        // A plug-in train shows the day's deepest state, not only start and end (the charger
        // refills it to the start: start = end + refill).
        assert!(
            e.storage_min_kwh <= e.storage_end_kwh && e.storage_min_kwh >= 0.2 * 1400.0 - 1e-9,
            "{}",
            show(&big_one)
        );
        assert!(e.storage_min_kwh < e.storage_start_kwh - 100.0);
        // Its pantograph, fixed in size, is one of its sizes (issue 20, item 6: it was null).
        let architecture = s.catalog.architectures.iter().position(|a| a.id == "battery_electric").unwrap();
        let problem = TrackProblem { space: &s, architecture, objectives: vec![] };
        let x: Vec<f64> = s.catalog.architectures[architecture].variables.iter().map(|v| v.low).collect();
        assert_eq!(problem.decode(&x).sized("overhead_line_kw"), Some(FIXED_OVERHEAD_LINE_KW));
        // The smaller battery becomes feasible with chargers at the termini (it also charges
        // during the reversal at Immenstadt) that give back the run's energy in the turnaround.
        let charged = bemu(&s, 900.0, 2000.0);
        println!("900 kWh, 2 MW chargers: {}", show(&charged));
        assert!(feasible(&charged), "{:?}", charged.constraints);
        assert_eq!(get(&charged, "diesel_l"), 0.0);
        assert!(get(&charged, "electricity_kwh") > 0.0);
        // Feasible only where the day's deepest state stays in the window, the dip within the
        // day's last run included (Immenstadt's reversal recharges mid-run, so the run dips
        // below where it ends): 936 kWh with 1560 kW chargers, the front's cheapest before,
        // ended its last run at 241 kWh and dipped to 91 kWh in it, below the 187 kWh floor.
        for (kwh, kw) in [(900.0, 2000.0), (936.0, 1560.0), (1200.0, 1500.0), (1400.0, 2500.0)] {
            let r = bemu(&s, kwh, kw);
            let floor = 0.2 * kwh;
            assert_eq!(
                r.constraints[5] <= 0.0,
                get(&r, "storage_min_kwh") >= floor - 1e-9,
                "{kwh} kWh, {kw} kW: {}",
                show(&r)
            );
        }
        assert!(bemu(&s, 936.0, 1560.0).constraints[5] > 0.0, "its day runs below the window");
        // A charger too weak to give the energy back in the turnaround is not enough.
        let weak = bemu(&s, 900.0, 300.0);
        assert!(weak.constraints[0] > 0.0 || weak.constraints[5] > 0.0, "{:?}", weak.constraints);
    }

    #[test]
    fn an_infeasible_configuration_is_graded_not_a_crash() {
        let s = space();
        // An EMU on a line without wire beyond Neu-Ulm.
        let emu = s.evaluate(&design(&s, "emu", &[("overhead_line_kw", 2000.0)]), None);
        assert!(emu.constraints[0] > 1.0);
        assert!(emu.metrics.is_none());
        // A fuel cell with a tank too small for the day.
        let fc = s.evaluate(
            &design(
                &s,
                "fuel_cell_battery",
                &[("fuel_cell_kw", 400.0), ("battery_kwh", 200.0), ("hydrogen_tank_kg", 50.0)],
            ),
            None,
        );
        assert!(fc.constraints[4] > 0.0, "hydrogen tank: {:?}", fc.constraints);
    }

    /// The third rail, exercised through the design framework: on the validation line with a
    /// conductor rail instead of its wires the third-rail EMU is feasible and draws nothing
    /// but the rail's electricity; on the line as it is (no rail) it cannot start, and an
    /// overhead-line EMU cannot use the rail.
    #[test]
    fn a_third_rail_emu_is_feasible_on_a_conductor_rail_and_only_there() {
        let mut s = space();
        let on_rail = |s: &DesignSpace| s.evaluate(&design(s, "third_rail_emu", &[("third_rail_kw", 1500.0)]), None);
        let r = on_rail(&s);
        assert!(r.metrics.is_none() && r.constraints[0] >= 1.99, "no rail, no start: {}", show(&r));
        for sec in &mut s.track.sections {
            for sub in &mut sec.subsections {
                sub.supply_type = ddm::track::SupplyType::ThirdRail;
                sub.power_supply_kw = None;
            }
        }
        let r = on_rail(&s);
        assert!(feasible(&r), "{}", show(&r));
        assert_eq!((get(&r, "diesel_l"), get(&r, "hydrogen_kg")), (0.0, 0.0));
        assert!(get(&r, "electricity_kwh") > 100.0, "{}", show(&r));
        let emu = s.evaluate(&design(&s, "emu", &[("overhead_line_kw", 2000.0)]), None);
        assert!(emu.metrics.is_none(), "a pantograph cannot use the rail: {}", show(&emu));
        let spec = s.catalog.architectures.iter().find(|a| a.id == "third_rail_emu").unwrap();
        let a = spec.attributes();
        assert!(a.zero_emission && a.needs_wire && !a.plug_in, "{a:?}");
    }
}
