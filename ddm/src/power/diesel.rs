//! Diesel engine system (DES): engine + generator + AC/DC chain (or the bare engine shaft of a
//! hydrodynamic transmission). The paper assumes a controller that holds the optimal operating
//! point, so the efficiency depends on the requested power only: a load curve.

use super::{DieselFile, Flow, History, Limits, ModuleKind, PowerModule, StepContext};
use crate::physics::interpolate;

#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DieselState {
    pub on: bool,
    /// Time since the last start or stop.
    pub time_in_state_s: f64,
    pub power_w: f64,
    pub fuel_w: f64,
    pub efficiency: f64,
    pub fuel_used_l: f64,
}

impl DieselState {
    /// The columns a history records, in the order of [`row`](Self::row).
    pub const COLUMNS: [&'static str; 5] =
        ["diesel_power_kw", "diesel_fuel_power_kw", "diesel_efficiency", "diesel_on", "diesel_fuel_l"];
    /// This state as the time series records it (output units).
    pub fn row(&self) -> [f64; 5] {
        let s = self;
        [s.power_w / 1e3, s.fuel_w / 1e3, s.efficiency, f64::from(u8::from(s.on)), s.fuel_used_l]
    }
}

#[derive(Debug, Clone)]
pub struct Diesel {
    pub max_power_w: f64,
    curve: Vec<(f64, f64)>,
    chain_efficiency: f64,
    /// The shaft's rated power, `max_power_w / chain_efficiency`: the load curve's scale,
    /// worked out once (the same division every step gave).
    shaft_max_w: f64,
    idle_fuel_w: f64,
    start_stop: bool,
    min_on_time_s: f64,
    min_off_time_s: f64,
    fuel_j_per_l: f64,
    mass_kg: f64,
    volume_m3: f64,
    stop_allowed: bool,
    pub state: DieselState,
    pub history: History<5>,
}

impl Diesel {
    pub fn new(f: &DieselFile) -> Diesel {
        Diesel {
            max_power_w: f.max_power_kw * 1e3,
            curve: f.efficiency_curve.iter().map(|[x, y]| (*x, *y)).collect(),
            chain_efficiency: f.chain_efficiency,
            shaft_max_w: f.max_power_kw * 1e3 / f.chain_efficiency,
            idle_fuel_w: f.idle_fuel_kw * 1e3,
            start_stop: f.start_stop,
            min_on_time_s: f.min_on_time_s,
            min_off_time_s: f.min_off_time_s,
            fuel_j_per_l: f.fuel_kwh_per_l * 3.6e6,
            mass_kg: f.mass_kg,
            volume_m3: f.volume_m3,
            stop_allowed: true,
            state: DieselState { on: true, time_in_state_s: f64::INFINITY, ..Default::default() },
            history: History::new(DieselState::COLUMNS),
        }
    }

    /// Chemical fuel power for `power_w` at the bus, and the engine efficiency used.
    pub fn fuel_power_w(&self, power_w: f64) -> (f64, f64) {
        if power_w <= 0.0 {
            return (self.idle_fuel_w, 0.0);
        }
        let shaft = power_w / self.chain_efficiency;
        let eta = interpolate(&self.curve, shaft / self.shaft_max_w);
        ((shaft / eta).max(self.idle_fuel_w), eta)
    }

    /// Whether the engine could be stopped now (start-stop, minimum on-time served).
    pub fn may_stop(&self) -> bool {
        self.start_stop && self.stop_allowed && self.state.on && self.state.time_in_state_s >= self.min_on_time_s
    }
}

impl PowerModule for Diesel {
    fn kind(&self) -> ModuleKind {
        ModuleKind::Diesel
    }

    fn limits(&self, _ctx: &StepContext) -> Limits {
        let can_run = self.state.on || self.state.time_in_state_s >= self.min_off_time_s;
        Limits { max_out_w: if can_run { self.max_power_w } else { 0.0 }, max_in_w: 0.0, min_out_w: 0.0 }
    }

    fn apply(&mut self, bus_w: f64, ctx: &StepContext) -> Flow {
        let p = bus_w.clamp(0.0, self.max_power_w);
        let want_on = p > 0.0 || (self.state.on && !self.may_stop());
        if want_on != self.state.on {
            self.state.on = want_on;
            self.state.time_in_state_s = 0.0;
        }
        self.state.time_in_state_s += ctx.dt_s;
        let (fuel_w, eta) = if self.state.on { self.fuel_power_w(p) } else { (0.0, 0.0) };
        self.state.power_w = p;
        self.state.fuel_w = fuel_w;
        self.state.efficiency = eta;
        self.state.fuel_used_l += fuel_w * ctx.dt_s / self.fuel_j_per_l;
        Flow { bus_w: p, loss_w: fuel_w - p, fuel_w, ..Default::default() }
    }

    fn steady_for_s(&self, dt_s: f64, asked_w: f64) -> f64 {
        // Running and asked for nothing, a stop waits for the minimum on-time; stopped and
        // asked for power, a start for the minimum off-time. In the step after it ran out,
        // what it held back may happen; past that, or where it does what it is asked, nothing
        // of its own changes.
        let holds_back = if self.state.on { asked_w <= 0.0 && self.start_stop } else { asked_w > 0.0 };
        if !holds_back {
            return f64::INFINITY;
        }
        let until = if self.state.on { self.min_on_time_s } else { self.min_off_time_s };
        let left = until - self.state.time_in_state_s;
        if left > 0.0 {
            left
        } else if left > -dt_s {
            0.0
        } else {
            f64::INFINITY
        }
    }

    fn allow_stop(&mut self, allowed: bool) {
        self.stop_allowed = allowed;
    }
    fn restart_delay_s(&self) -> f64 {
        if self.start_stop { self.min_off_time_s } else { 0.0 }
    }
    super::module_plumbing!(mass, volume);
}

impl Diesel {
    pub fn fuel_j_per_l(&self) -> f64 {
        self.fuel_j_per_l
    }
}
