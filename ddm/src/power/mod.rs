//! The vehicle's power system: exchangeable power modules behind one interface, and the
//! energy manager that splits each moment's power request among them (paper, 3.1.2).
//!
//! Every module sits on one power node, the *bus* (the DC link of an electric train, the engine
//! shaft of a diesel-hydraulic one). Each step runs in two phases, as in NREL ALTRIOS:
//! 1. every module states its [`Limits`] for the step (what it can deliver to or absorb from
//!    the bus now, given its state); the driver's tractive force is limited by what the bus
//!    can deliver;
//! 2. the [`EnergyManager`] splits the bus demand (propulsion unit + auxiliaries) among the
//!    modules, each of which applies its share, updates its `State` and records it.
//!
//! Sign convention on the bus: a module's `bus_w > 0` delivers power to the bus, `< 0` takes
//! power from it. Every step the books balance exactly: Σ bus_w = bus demand.

mod auxiliary;
mod backup_brake;
mod battery;
mod config;
mod diesel;
mod external;
mod flywheel;
mod fuel_cell;
mod manager;
mod supercap;

pub use auxiliary::Auxiliaries;
pub use backup_brake::BackupBrake;
pub use battery::Battery;
pub use config::{
    ArchitectureFile, AuxiliaryFile, BatteryFile, DieselFile, ExternalFile, FlywheelFile, FuelCellFile, PropulsionFile,
    Range, StrategyName, SupercapFile, Transmission,
};
pub use diesel::Diesel;
pub use external::ExternalSupply;
pub use flywheel::Flywheel;
pub use fuel_cell::FuelCell;
pub use manager::{Architecture, ArchitectureError, Books, EnergyManager, MERGED_SOC_STEP, StepBooks};
pub use supercap::Supercapacitor;

use crate::track::SupplyType;

/// What a module needs to know about the moment.
#[derive(Debug, Clone, Copy, Default)]
pub struct StepContext {
    pub dt_s: f64,
    pub v_mps: f64,
    /// The train stands in a station (dwell).
    pub standstill: bool,
    /// Wayside supply under the pantograph / shoe.
    pub supply_type: SupplyType,
    /// Power the wayside supply offers; `None` when the track states none ("N/A") while
    /// electrified: the module's own rating limits then.
    pub supply_power_w: Option<f64>,
    /// Power of the stationary charger during a dwell, if the station has one.
    pub stationary_power_w: Option<f64>,
}

/// What a module can deliver to the bus (`max_out_w`) or absorb from it (`max_in_w`) this
/// step; both ≥ 0. `min_out_w` is the least it can deliver while staying in its current
/// state (a fuel cell cannot ramp down faster than its ramp rate; 0 for most modules).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Limits {
    pub max_out_w: f64,
    pub max_in_w: f64,
    pub min_out_w: f64,
}

/// The kinds of power module of the paper's vehicle model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ModuleKind {
    Diesel,
    FuelCell,
    Overhead,
    ThirdRail,
    StationaryCharging,
    Battery,
    Supercapacitor,
    Flywheel,
    BackupBrake,
    Auxiliaries,
}

impl ModuleKind {
    pub fn name(self) -> &'static str {
        match self {
            ModuleKind::Diesel => "diesel",
            ModuleKind::FuelCell => "fuel_cell",
            ModuleKind::Overhead => "overhead_line",
            ModuleKind::ThirdRail => "third_rail",
            ModuleKind::StationaryCharging => "stationary_charging",
            ModuleKind::Battery => "battery",
            ModuleKind::Supercapacitor => "supercapacitor",
            ModuleKind::Flywheel => "flywheel",
            ModuleKind::BackupBrake => "backup_brake",
            ModuleKind::Auxiliaries => "auxiliaries",
        }
    }
    pub fn is_storage(self) -> bool {
        matches!(self, ModuleKind::Battery | ModuleKind::Supercapacitor | ModuleKind::Flywheel)
    }
    pub fn is_external(self) -> bool {
        matches!(self, ModuleKind::Overhead | ModuleKind::ThirdRail | ModuleKind::StationaryCharging)
    }
    pub fn is_primary(self) -> bool {
        matches!(self, ModuleKind::Diesel | ModuleKind::FuelCell)
    }
}

/// What a module did in one step, in W (power) — the entries of the energy books.
///
/// The field order is chosen for speed: `loss_w` and `fuel_w` not side by side, so that the
/// energy manager's totals (loss and fuel, side by side in `ModuleTotals`) are not summed
/// from one wide load of a `Flow` that `apply` has just stored field by field (a load that
/// waits for the stores: VT612 on Ulm, 3 % of a run).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Flow {
    /// Delivered to the bus (> 0) or taken from it (< 0).
    pub bus_w: f64,
    /// Converted to heat inside the module.
    pub loss_w: f64,
    /// Drawn from the wayside supply (> 0) or fed back into it (< 0).
    pub external_w: f64,
    /// Consumed by a load (auxiliaries) or dissipated by the backup brake.
    pub consumed_w: f64,
    /// Chemical power drawn from the tank (diesel or hydrogen, lower heating value).
    pub fuel_w: f64,
}

/// Totals of one module over a run or a section, in J (and the extremes seen).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ModuleTotals {
    pub delivered_j: f64,
    pub absorbed_j: f64,
    pub loss_j: f64,
    pub fuel_j: f64,
    pub external_in_j: f64,
    pub external_out_j: f64,
    pub consumed_j: f64,
    pub peak_out_w: f64,
    pub peak_in_w: f64,
    pub stored_start_j: f64,
    pub stored_end_j: f64,
    pub soc_min: Option<f64>,
    pub soc_max: Option<f64>,
}

impl ModuleTotals {
    pub fn add(&mut self, f: &Flow, dt: f64) {
        // The peaks as `max` keeps them, for a peak that is a number (it starts at 0): a
        // comparison, not `max`'s NaN handling.
        if f.bus_w >= 0.0 {
            self.delivered_j += f.bus_w * dt;
            if f.bus_w > self.peak_out_w {
                self.peak_out_w = f.bus_w;
            }
        } else {
            self.absorbed_j -= f.bus_w * dt;
            if -f.bus_w > self.peak_in_w {
                self.peak_in_w = -f.bus_w;
            }
        }
        self.loss_j += f.loss_w * dt;
        self.fuel_j += f.fuel_w * dt;
        if f.external_w >= 0.0 {
            self.external_in_j += f.external_w * dt;
        } else {
            self.external_out_j -= f.external_w * dt;
        }
        self.consumed_j += f.consumed_w * dt;
    }

    /// Add the totals of a later stretch (a following section).
    pub fn merge(&mut self, b: &ModuleTotals) {
        self.delivered_j += b.delivered_j;
        self.absorbed_j += b.absorbed_j;
        self.loss_j += b.loss_j;
        self.fuel_j += b.fuel_j;
        self.external_in_j += b.external_in_j;
        self.external_out_j += b.external_out_j;
        self.consumed_j += b.consumed_j;
        self.peak_out_w = self.peak_out_w.max(b.peak_out_w);
        self.peak_in_w = self.peak_in_w.max(b.peak_in_w);
        self.stored_end_j = b.stored_end_j;
        self.see_soc(b.soc_min);
        self.see_soc(b.soc_max);
    }

    pub fn see_soc(&mut self, soc: Option<f64>) {
        if let Some(s) = soc {
            self.soc_min = Some(self.soc_min.map_or(s, |m| m.min(s)));
            self.soc_max = Some(self.soc_max.map_or(s, |m| m.max(s)));
        }
    }
}

/// One column of a module's history, for the time series.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    pub name: String,
    pub values: Vec<f64>,
}

/// The harmonised interface of every power module.
pub trait PowerModule: Send + Sync + std::fmt::Debug {
    fn kind(&self) -> ModuleKind;
    /// Phase 1: what the module can deliver or absorb this step.
    fn limits(&self, ctx: &StepContext) -> Limits;
    /// [`limits`](Self::limits) written into `out`: through `dyn`, a returned `Limits` lands
    /// in a temporary, stored field by field, and is then copied wide into place — a load
    /// that waits for the stores (2.7 % of a storage train's run); compiled per module, this
    /// stores the fields where they go.
    #[inline]
    fn limits_into(&self, ctx: &StepContext, out: &mut Limits) {
        *out = self.limits(ctx);
    }
    /// Phase 2: take `bus_w` (within the limits stated), update the state, return the flow.
    fn apply(&mut self, bus_w: f64, ctx: &StepContext) -> Flow;
    /// What the module would deliver (> 0) or absorb (< 0) this step if asked `request_w`:
    /// the request held within the limits stated for this step. Modules with further rules (a fuel cell switches
    /// off below its minimum) say so here, and `apply` follows the same rule.
    fn preview_w(&self, request_w: f64, limits: &Limits, _ctx: &StepContext) -> f64 {
        request_w.clamp(-limits.max_in_w, limits.max_out_w)
    }
    /// The power a source wants to run at for the buffer's state of charge (fuel cell).
    fn soc_setpoint_w(&self, _buffer_soc: f64) -> Option<f64> {
        None
    }
    /// The buffer SOCs at which the power a source wants for it changes course (a fuel cell:
    /// full power at or below the first, off at or above the second).
    fn soc_thresholds(&self) -> Option<(f64, f64)> {
        None
    }
    /// Energy a storage can still deliver before its lower limit (SOC floor, V_min, ω_min), J.
    fn usable_j(&self) -> f64 {
        0.0
    }
    /// The energy manager's word whether a source asked for nothing may stop this step
    /// (start-stop), or must keep idling because nothing could stand in for it.
    fn allow_stop(&mut self, _allowed: bool) {}
    /// Once stopped, how long a source must stay off before it can deliver again, s: a
    /// constant of its configuration (the manager reads it once, when it is built).
    fn restart_delay_s(&self) -> f64 {
        0.0
    }
    /// How long this module's own rules keep its limits and decisions as they are while its
    /// share holds steady, in steps of `dt_s`, s, a primary source asked for `asked_w`: until
    /// a timer holding back what it is asked runs out (an engine asked for nothing kept on
    /// by its minimum on-time, asked for power kept off by its minimum off-time; 0 in the
    /// step after it ran out, where what it held back happens); 0
    /// while a fuel cell ramps. What the energy manager's merged steps must stay within
    /// ([`EnergyManager::steady_steps`]; it checks the storages' limits itself).
    fn steady_for_s(&self, _dt_s: f64, _asked_w: f64) -> f64 {
        f64::INFINITY
    }
    /// Energy held (storages, tanks not counted), J.
    fn stored_j(&self) -> f64 {
        0.0
    }
    /// State of charge 0 … 1 (storages).
    fn soc(&self) -> Option<f64> {
        None
    }
    /// The energy one whole unit of [`soc`](Self::soc) stands for, J (storages): a battery's
    /// capacity; a supercapacitor's or flywheel's window from its lower to its upper limit
    /// (their SOC counts within it, their stored energy also below it).
    fn soc_scale_j(&self) -> f64 {
        0.0
    }
    fn mass_kg(&self) -> f64;
    fn volume_m3(&self) -> f64;
    /// Append the current state to the history, as the time series' values.
    fn record(&mut self);
    /// The recorded columns, whatever their number (cleared, reserved, taken by the manager).
    fn history_mut(&mut self) -> &mut dyn Recorder;
    fn box_clone(&self) -> Box<dyn PowerModule>;
}

impl Clone for Box<dyn PowerModule> {
    fn clone(&self) -> Self {
        self.box_clone()
    }
}

/// A module's recorded past: `N` named, unit-suffixed columns, one value each per step.
///
/// A module's `record` pushes its `State` as one row of output values (its state type's
/// `row`, next to the `COLUMNS` naming them): each value is written once, where a history of
/// `State`s would be written, then read and written again as columns at the end of the run.
///
/// Cloning a module clones its state, not its recorded past: a clone is a what-if copy (the
/// timed strategies try several speeds from the same state), and copying the past would make
/// every trial cost as much as the run so far.
#[derive(Debug)]
pub struct History<const N: usize> {
    names: [&'static str; N],
    columns: [Vec<f64>; N],
}

impl<const N: usize> History<N> {
    pub fn new(names: [&'static str; N]) -> History<N> {
        History { names, columns: std::array::from_fn(|_| Vec::new()) }
    }
    #[inline]
    pub fn push(&mut self, row: [f64; N]) {
        for (column, value) in self.columns.iter_mut().zip(row) {
            column.push(value);
        }
    }
}

impl<const N: usize> Clone for History<N> {
    fn clone(&self) -> Self {
        History::new(self.names)
    }
}

/// What the energy manager does with a module's history, whatever its width.
pub trait Recorder {
    /// Make room for `steps` more rows (one allocation instead of many).
    fn reserve(&mut self, steps: usize);
    /// The columns recorded so far, moved out (the history is left empty).
    fn take_columns(&mut self) -> Vec<Column>;
}

impl<const N: usize> Recorder for History<N> {
    fn reserve(&mut self, steps: usize) {
        for c in &mut self.columns {
            if c.is_empty() && c.capacity() < steps {
                crate::spare::give(std::mem::replace(c, crate::spare::take(steps)));
            } else {
                c.reserve(steps);
            }
        }
    }
    fn take_columns(&mut self) -> Vec<Column> {
        self.names
            .iter()
            .zip(&mut self.columns)
            .map(|(name, values)| Column { name: (*name).to_string(), values: std::mem::take(values) })
            .collect()
    }
}

/// The plumbing every power module repeats, written once: recording its `state` (whose
/// `row()` gives the values) in its `history`, a boxed clone, and — with `mass, volume` —
/// its `mass_kg` and `volume_m3` fields. Used inside `impl PowerModule for …`.
macro_rules! module_plumbing {
    () => {
        fn record(&mut self) {
            self.history.push(self.state.row());
        }
        fn history_mut(&mut self) -> &mut dyn $crate::power::Recorder {
            &mut self.history
        }
        fn box_clone(&self) -> Box<dyn $crate::power::PowerModule> {
            Box::new(self.clone())
        }
    };
    (mass, volume) => {
        $crate::power::module_plumbing!();
        fn mass_kg(&self) -> f64 {
            self.mass_kg
        }
        fn volume_m3(&self) -> f64 {
            self.volume_m3
        }
    };
}
pub(crate) use module_plumbing;
