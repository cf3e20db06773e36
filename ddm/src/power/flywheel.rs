//! Flywheel system (FWS): a rotor E = ½·I·ω², full at its maximum speed, driven by a motor /
//! generator through a converter. Spinning losses P = k·ω² (air and bearings) run all the
//! time, also at standstill; charge and discharge pass the one-way efficiency.

use super::{Flow, FlywheelFile, History, Limits, ModuleKind, PowerModule, StepContext};
use crate::physics::per_step;

#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FlywheelState {
    pub speed_rad_s: f64,
    pub bus_w: f64,
    pub spin_loss_w: f64,
}

impl FlywheelState {
    /// The columns a history records, in the order of [`row`](Self::row).
    pub const COLUMNS: [&'static str; 2] = ["flywheel_power_kw", "flywheel_speed_rpm"];
    /// This state as the time series records it (output units).
    pub fn row(&self) -> [f64; 2] {
        let s = self;
        [s.bus_w / 1e3, s.speed_rad_s / RPM]
    }
}

#[derive(Debug, Clone)]
pub struct Flywheel {
    inertia: f64,
    w_max: f64,
    w_min: f64,
    k: f64,
    max_power_w: f64,
    efficiency: f64,
    mass_kg: f64,
    volume_m3: f64,
    pub state: FlywheelState,
    pub history: History<2>,
}

const RPM: f64 = std::f64::consts::PI / 30.0;

impl Flywheel {
    pub fn new(f: &FlywheelFile) -> Flywheel {
        Flywheel {
            inertia: f.inertia_kg_m2,
            w_max: f.speed_max_rpm * RPM,
            w_min: f.speed_min_rpm * RPM,
            k: f.spin_loss_w_per_rad2_s2,
            max_power_w: f.max_power_kw * 1e3,
            efficiency: f.efficiency,
            mass_kg: f.mass_kg,
            volume_m3: f.volume_m3,
            state: FlywheelState { speed_rad_s: f.speed_initial_rpm * RPM, ..Default::default() },
            history: History::new(FlywheelState::COLUMNS),
        }
    }

    pub fn energy_j(&self) -> f64 {
        0.5 * self.inertia * self.state.speed_rad_s * self.state.speed_rad_s
    }
}

impl PowerModule for Flywheel {
    fn kind(&self) -> ModuleKind {
        ModuleKind::Flywheel
    }

    fn limits(&self, ctx: &StepContext) -> Limits {
        let dt = ctx.dt_s.max(1e-9);
        let w = self.state.speed_rad_s;
        let spin = self.k * w * w;
        let usable = (per_step(0.5 * self.inertia * (w * w - self.w_min * self.w_min), dt) - spin).max(0.0);
        let room = (per_step(0.5 * self.inertia * (self.w_max * self.w_max - w * w), dt) + spin).max(0.0);
        Limits {
            max_out_w: self.max_power_w.min(0.9 * usable) * self.efficiency,
            max_in_w: self.max_power_w.min(0.9 * room) / self.efficiency,
            min_out_w: 0.0,
        }
    }

    fn apply(&mut self, bus_w: f64, ctx: &StepContext) -> Flow {
        let w = self.state.speed_rad_s;
        let spin = self.k * w * w;
        let mech_w = if bus_w >= 0.0 { bus_w / self.efficiency } else { bus_w * self.efficiency };
        let energy = (self.energy_j() - (mech_w + spin) * ctx.dt_s).max(0.0);
        self.state.speed_rad_s = (2.0 * energy / self.inertia).sqrt();
        self.state.bus_w = bus_w;
        self.state.spin_loss_w = spin;
        Flow { bus_w, loss_w: mech_w + spin - bus_w, ..Default::default() }
    }

    fn usable_j(&self) -> f64 {
        (self.energy_j() - 0.5 * self.inertia * self.w_min * self.w_min).max(0.0)
    }
    fn stored_j(&self) -> f64 {
        self.energy_j()
    }
    fn soc(&self) -> Option<f64> {
        let w = self.state.speed_rad_s;
        Some(((w * w - self.w_min * self.w_min) / (self.w_max * self.w_max - self.w_min * self.w_min)).clamp(0.0, 1.0))
    }
    fn soc_scale_j(&self) -> f64 {
        0.5 * self.inertia * (self.w_max * self.w_max - self.w_min * self.w_min)
    }
    super::module_plumbing!(mass, volume);
}
