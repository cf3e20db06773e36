//! External power supply (EPS): overhead line (AC or DC), third rail, and stationary charging
//! during a section's stationary time. Available only where the track (or station) offers it.

use super::{ExternalFile, Flow, History, Limits, ModuleKind, PowerModule, StepContext};
use crate::track::SupplyType;

#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ExternalState {
    pub available: bool,
    pub bus_w: f64,
    /// From the supply (> 0) or back into it (< 0).
    pub supply_w: f64,
    pub energy_in_j: f64,
    pub energy_out_j: f64,
}

impl ExternalState {
    /// This state as the time series records it (output units); the column is named for the
    /// supply (`<kind>_power_kw`).
    pub fn row(&self) -> [f64; 1] {
        [self.bus_w / 1e3]
    }
}

#[derive(Debug, Clone)]
pub struct ExternalSupply {
    kind: ModuleKind,
    max_power_w: f64,
    efficiency: f64,
    receptive: bool,
    mass_kg: f64,
    volume_m3: f64,
    pub state: ExternalState,
    pub history: History<1>,
}

impl ExternalSupply {
    pub fn new(kind: ModuleKind, f: &ExternalFile) -> ExternalSupply {
        debug_assert!(kind.is_external());
        ExternalSupply {
            kind,
            max_power_w: f.max_power_kw * 1e3,
            efficiency: f.efficiency,
            receptive: f.receptive,
            mass_kg: f.mass_kg,
            volume_m3: f.volume_m3,
            state: ExternalState::default(),
            history: History::new([match kind {
                ModuleKind::Overhead => "overhead_line_power_kw",
                ModuleKind::ThirdRail => "third_rail_power_kw",
                _ => "stationary_charging_power_kw",
            }]),
        }
    }

    /// Power the supply offers now, before this module's own rating.
    fn offered_w(&self, ctx: &StepContext) -> Option<f64> {
        match self.kind {
            ModuleKind::Overhead if ctx.supply_type == SupplyType::Overhead => {
                Some(ctx.supply_power_w.unwrap_or(f64::INFINITY))
            }
            ModuleKind::ThirdRail if ctx.supply_type == SupplyType::ThirdRail => {
                Some(ctx.supply_power_w.unwrap_or(f64::INFINITY))
            }
            ModuleKind::StationaryCharging if ctx.standstill => ctx.stationary_power_w,
            _ => None,
        }
    }
}

impl PowerModule for ExternalSupply {
    fn kind(&self) -> ModuleKind {
        self.kind
    }

    fn limits(&self, ctx: &StepContext) -> Limits {
        match self.offered_w(ctx) {
            Some(offer) => {
                let p = self.max_power_w.min(offer * self.efficiency);
                Limits { max_out_w: p, max_in_w: if self.receptive { p } else { 0.0 }, min_out_w: 0.0 }
            }
            None => Limits::default(),
        }
    }

    fn apply(&mut self, bus_w: f64, ctx: &StepContext) -> Flow {
        let available = self.offered_w(ctx).is_some();
        let supply_w = if bus_w >= 0.0 { bus_w / self.efficiency } else { bus_w * self.efficiency };
        self.state.available = available;
        self.state.bus_w = bus_w;
        self.state.supply_w = supply_w;
        if supply_w >= 0.0 {
            self.state.energy_in_j += supply_w * ctx.dt_s;
        } else {
            self.state.energy_out_j -= supply_w * ctx.dt_s;
        }
        Flow { bus_w, loss_w: (supply_w - bus_w).abs(), external_w: supply_w, ..Default::default() }
    }
    super::module_plumbing!(mass, volume);
}
