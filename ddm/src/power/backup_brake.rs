//! Backup braking system (BBS): takes the braking power nothing else can absorb — the
//! friction brake for what the dynamic brake cannot take at the wheel, and a braking
//! resistor for what the bus cannot store or feed back.

use super::{Flow, History, Limits, ModuleKind, PowerModule, StepContext};

#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BackupBrakeState {
    /// Taken from the bus (braking resistor).
    pub bus_w: f64,
    /// Taken at the wheel (friction brake).
    pub wheel_w: f64,
    pub energy_j: f64,
}

impl BackupBrakeState {
    /// The columns a history records, in the order of [`row`](Self::row).
    pub const COLUMNS: [&'static str; 1] = ["backup_brake_power_kw"];
    /// This state as the time series records it (output units).
    pub fn row(&self) -> [f64; 1] {
        let s = self;
        [(s.bus_w + s.wheel_w) / 1e3]
    }
}

#[derive(Debug, Clone)]
pub struct BackupBrake {
    mass_kg: f64,
    volume_m3: f64,
    pub state: BackupBrakeState,
    pub history: History<1>,
}

impl BackupBrake {
    pub fn new(mass_kg: f64, volume_m3: f64) -> BackupBrake {
        BackupBrake {
            mass_kg,
            volume_m3,
            state: BackupBrakeState::default(),
            history: History::new(BackupBrakeState::COLUMNS),
        }
    }

    /// Friction braking at the wheel for this step (not through the bus).
    pub fn set_wheel(&mut self, wheel_w: f64, dt: f64) {
        self.state.wheel_w = wheel_w;
        self.state.energy_j += wheel_w * dt;
    }
}

impl PowerModule for BackupBrake {
    fn kind(&self) -> ModuleKind {
        ModuleKind::BackupBrake
    }
    fn limits(&self, _ctx: &StepContext) -> Limits {
        Limits { max_out_w: 0.0, max_in_w: f64::INFINITY, min_out_w: 0.0 }
    }
    fn apply(&mut self, bus_w: f64, ctx: &StepContext) -> Flow {
        let taken = (-bus_w).max(0.0);
        self.state.bus_w = taken;
        self.state.energy_j += taken * ctx.dt_s;
        Flow { bus_w: -taken, consumed_w: taken, ..Default::default() }
    }
    super::module_plumbing!(mass, volume);
}
