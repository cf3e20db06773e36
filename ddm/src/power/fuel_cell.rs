//! Fuel cell system (FCS): off below its minimum power, ramp-rate limited (its reaction time),
//! efficiency against load; its power is set by the energy manager from the buffer's state of
//! charge. Hydrogen is counted in kg at its lower heating value.

use super::{Flow, FuelCellFile, History, Limits, ModuleKind, PowerModule, StepContext};
use crate::physics::interpolate;

#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FuelCellState {
    pub on: bool,
    pub power_w: f64,
    pub hydrogen_w: f64,
    pub hydrogen_used_kg: f64,
    /// The last step's power was held by the ramp rate, short of what was asked.
    pub ramping: bool,
}

impl FuelCellState {
    /// The columns a history records, in the order of [`row`](Self::row).
    pub const COLUMNS: [&'static str; 2] = ["fuel_cell_power_kw", "fuel_cell_hydrogen_kg"];
    /// This state as the time series records it (output units).
    pub fn row(&self) -> [f64; 2] {
        let s = self;
        [s.power_w / 1e3, s.hydrogen_used_kg]
    }
}

#[derive(Debug, Clone)]
pub struct FuelCell {
    pub max_power_w: f64,
    pub min_power_w: f64,
    pub ramp_w_per_s: f64,
    curve: Vec<(f64, f64)>,
    pub soc_full_power: f64,
    pub soc_off: f64,
    h2_j_per_kg: f64,
    mass_kg: f64,
    volume_m3: f64,
    pub state: FuelCellState,
    pub history: History<2>,
}

impl FuelCell {
    pub fn new(f: &FuelCellFile) -> FuelCell {
        FuelCell {
            max_power_w: f.max_power_kw * 1e3,
            min_power_w: f.min_power_kw * 1e3,
            ramp_w_per_s: f.ramp_kw_per_s * 1e3,
            curve: f.efficiency_curve.iter().map(|[x, y]| (*x, *y)).collect(),
            soc_full_power: f.soc_full_power,
            soc_off: f.soc_off,
            h2_j_per_kg: f.hydrogen_kwh_per_kg * 3.6e6,
            mass_kg: f.mass_kg,
            volume_m3: f.volume_m3,
            state: FuelCellState::default(),
            history: History::new(FuelCellState::COLUMNS),
        }
    }

    /// The power the fuel cell may deliver next step if it stays on (or starts): `(low, high)`.
    pub fn ramp_window(&self, dt: f64) -> (f64, f64) {
        if self.state.on {
            let step = self.ramp_w_per_s * dt;
            ((self.state.power_w - step).max(self.min_power_w), (self.state.power_w + step).min(self.max_power_w))
        } else {
            // A start goes to the minimum power, or as far as the ramp allows in one step.
            (self.min_power_w, self.min_power_w.max((self.ramp_w_per_s * dt).min(self.max_power_w)))
        }
    }

    /// Power set from the buffer's SOC: full power at `soc_full_power`, minimum just below
    /// `soc_off`, off at or above it.
    pub fn setpoint_w(&self, soc: f64) -> f64 {
        if soc >= self.soc_off {
            return 0.0;
        }
        let x = ((self.soc_off - soc) / (self.soc_off - self.soc_full_power)).clamp(0.0, 1.0);
        self.min_power_w + x * (self.max_power_w - self.min_power_w)
    }

    /// What the system delivers when asked `request_w` with this step's ramp window: off
    /// below half its minimum power, else within the window.
    fn held(&self, request_w: f64, (low, high): (f64, f64)) -> f64 {
        if request_w < 0.5 * self.min_power_w.max(1.0) { 0.0 } else { request_w.clamp(low, high) }
    }

    pub fn h2_j_per_kg(&self) -> f64 {
        self.h2_j_per_kg
    }
}

impl PowerModule for FuelCell {
    fn kind(&self) -> ModuleKind {
        ModuleKind::FuelCell
    }

    fn limits(&self, ctx: &StepContext) -> Limits {
        let (low, high) = self.ramp_window(ctx.dt_s);
        Limits { max_out_w: high, max_in_w: 0.0, min_out_w: if self.state.on { low } else { 0.0 } }
    }

    /// A request below half the minimum power switches the system off; otherwise it is held
    /// within the ramp window.
    fn preview_w(&self, request_w: f64, _limits: &Limits, ctx: &StepContext) -> f64 {
        self.held(request_w, self.ramp_window(ctx.dt_s))
    }

    fn steady_for_s(&self, _dt_s: f64, _asked_w: f64) -> f64 {
        if self.state.ramping { 0.0 } else { f64::INFINITY }
    }

    fn soc_thresholds(&self) -> Option<(f64, f64)> {
        Some((self.soc_full_power, self.soc_off))
    }

    fn soc_setpoint_w(&self, buffer_soc: f64) -> Option<f64> {
        Some(self.setpoint_w(buffer_soc))
    }

    fn apply(&mut self, bus_w: f64, ctx: &StepContext) -> Flow {
        let (low, high) = self.ramp_window(ctx.dt_s);
        let p = self.held(bus_w, (low, high));
        // Held by the ramp (a start too: it goes no further than the ramp allows).
        self.state.ramping =
            p > 0.0 && ((p == high && high < self.max_power_w) || (p == low && low > self.min_power_w));
        self.state.on = p > 0.0;
        let h2_w = if p > 0.0 { p / interpolate(&self.curve, p / self.max_power_w) } else { 0.0 };
        self.state.power_w = p;
        self.state.hydrogen_w = h2_w;
        self.state.hydrogen_used_kg += h2_w * ctx.dt_s / self.h2_j_per_kg;
        Flow { bus_w: p, loss_w: h2_w - p, fuel_w: h2_w, ..Default::default() }
    }
    super::module_plumbing!(mass, volume);
}
