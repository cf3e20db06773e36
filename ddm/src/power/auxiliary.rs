//! Auxiliaries (lights, heating, air conditioning, compressors): a load on the bus, constant
//! while running and (optionally) another value while standing.

use super::{AuxiliaryFile, Flow, History, Limits, ModuleKind, PowerModule, StepContext};

#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AuxState {
    pub power_w: f64,
}

impl AuxState {
    /// The columns a history records, in the order of [`row`](Self::row).
    pub const COLUMNS: [&'static str; 1] = ["auxiliaries_power_kw"];
    /// This state as the time series records it (output units).
    pub fn row(&self) -> [f64; 1] {
        let s = self;
        [s.power_w / 1e3]
    }
}

#[derive(Debug, Clone)]
pub struct Auxiliaries {
    running_w: f64,
    standstill_w: f64,
    pub state: AuxState,
    pub history: History<1>,
}

impl Auxiliaries {
    pub fn new(f: &AuxiliaryFile) -> Auxiliaries {
        Auxiliaries {
            running_w: f.power_kw * 1e3,
            standstill_w: f.standstill_power_kw.unwrap_or(f.power_kw) * 1e3,
            state: AuxState::default(),
            history: History::new(AuxState::COLUMNS),
        }
    }

    /// The load this step.
    pub fn demand_w(&self, ctx: &StepContext) -> f64 {
        if ctx.standstill { self.standstill_w } else { self.running_w }
    }
}

impl PowerModule for Auxiliaries {
    fn kind(&self) -> ModuleKind {
        ModuleKind::Auxiliaries
    }
    fn limits(&self, ctx: &StepContext) -> Limits {
        let d = self.demand_w(ctx);
        Limits { max_out_w: 0.0, max_in_w: d, min_out_w: 0.0 }
    }
    fn apply(&mut self, bus_w: f64, _ctx: &StepContext) -> Flow {
        self.state.power_w = -bus_w;
        Flow { bus_w, consumed_w: -bus_w, ..Default::default() }
    }
    fn mass_kg(&self) -> f64 {
        0.0
    }
    fn volume_m3(&self) -> f64 {
        0.0
    }
    super::module_plumbing!();
}
