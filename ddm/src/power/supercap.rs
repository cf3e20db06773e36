//! Supercapacitor storage system (SCS): one equivalent capacitor C with a series resistance
//! R_ESR (wires, contacts) and a parallel insulation resistance R_ISO (self-discharge),
//! behind a DC/DC converter (paper, Figure 5). E = ½·C·V².

use super::{Flow, History, Limits, ModuleKind, PowerModule, StepContext, SupercapFile};
use crate::physics::per_step;

#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SupercapState {
    pub voltage_v: f64,
    pub current_a: f64,
    pub bus_w: f64,
    pub esr_loss_w: f64,
    pub leak_w: f64,
}

impl SupercapState {
    /// The columns a history records, in the order of [`row`](Self::row).
    pub const COLUMNS: [&'static str; 3] =
        ["supercapacitor_power_kw", "supercapacitor_voltage_v", "supercapacitor_current_a"];
    /// This state as the time series records it (output units).
    pub fn row(&self) -> [f64; 3] {
        let s = self;
        [s.bus_w / 1e3, s.voltage_v, s.current_a]
    }
}

#[derive(Debug, Clone)]
pub struct Supercapacitor {
    capacitance_f: f64,
    v_max: f64,
    v_min: f64,
    /// `v_min²` and `v_max² − v_min²` (the SOC's window in V²), worked out once: the same
    /// products every step gave.
    v_min2: f64,
    window_v2: f64,
    esr: f64,
    r_iso: f64,
    i_max: f64,
    dcdc: f64,
    mass_kg: f64,
    volume_m3: f64,
    pub state: SupercapState,
    pub history: History<3>,
}

impl Supercapacitor {
    pub fn new(f: &SupercapFile) -> Supercapacitor {
        Supercapacitor {
            capacitance_f: f.capacitance_f,
            v_max: f.voltage_max_v,
            v_min: f.voltage_min_v,
            v_min2: f.voltage_min_v * f.voltage_min_v,
            window_v2: f.voltage_max_v * f.voltage_max_v - f.voltage_min_v * f.voltage_min_v,
            esr: f.esr_ohm,
            r_iso: f.r_iso_ohm,
            i_max: f.max_current_a,
            dcdc: f.dcdc_efficiency,
            mass_kg: f.mass_kg,
            volume_m3: f.volume_m3,
            state: SupercapState { voltage_v: f.voltage_initial_v, ..Default::default() },
            history: History::new(SupercapState::COLUMNS),
        }
    }

    pub fn energy_j(&self) -> f64 {
        0.5 * self.capacitance_f * self.state.voltage_v * self.state.voltage_v
    }

    /// Terminal power (before the DC/DC) at discharge current `i`: V·i − i²·R.
    fn terminal_out_w(&self, i: f64) -> f64 {
        self.state.voltage_v * i - i * i * self.esr
    }

    pub fn esr_ohm(&self) -> f64 {
        self.esr
    }
}

impl PowerModule for Supercapacitor {
    fn kind(&self) -> ModuleKind {
        ModuleKind::Supercapacitor
    }

    fn limits(&self, ctx: &StepContext) -> Limits {
        let v = self.state.voltage_v.max(1e-6);
        let dt = ctx.dt_s.max(1e-9);
        let half_c = 0.5 * self.capacitance_f;
        let r = self.esr;
        // Discharge: the current limit, the matched-load maximum (i = V/2R), and the internal
        // energy down to V_min (10 % margin for the voltage change within the step).
        let leak = v * v / self.r_iso;
        let usable = (per_step(half_c * (v * v - self.v_min2), dt) - leak).max(0.0);
        let i_out = self.i_max.min(if r > 0.0 { v / (2.0 * r) } else { f64::INFINITY }).min(0.9 * usable / v);
        // Charge: the current limit and the room up to V_max.
        let room = per_step(half_c * (self.v_max * self.v_max - v * v), dt).max(0.0);
        let i_in = self.i_max.min(0.9 * room / v);
        Limits {
            max_out_w: self.terminal_out_w(i_out).max(0.0) * self.dcdc,
            max_in_w: (v * i_in + i_in * i_in * r) / self.dcdc,
            min_out_w: 0.0,
        }
    }

    fn apply(&mut self, bus_w: f64, ctx: &StepContext) -> Flow {
        let v = self.state.voltage_v;
        let r = self.esr;
        // Current from the terminal power: discharge P = V·i − i²R, charge P = V·i + i²R.
        let (i, internal_w) = if bus_w >= 0.0 {
            let p = bus_w / self.dcdc;
            let disc = (v * v - 4.0 * r * p).max(0.0);
            let i = if r > 0.0 { (v - disc.sqrt()) / (2.0 * r) } else { p / v };
            (i, v * i)
        } else {
            let p = -bus_w * self.dcdc;
            let i = if r > 0.0 { (-v + (v * v + 4.0 * r * p).sqrt()) / (2.0 * r) } else { p / v };
            (-i, -v * i)
        };
        let esr_loss = i * i * r;
        let leak = v * v / self.r_iso;
        let energy = (self.energy_j() - (internal_w + leak) * ctx.dt_s).max(0.0);
        self.state.voltage_v = (2.0 * energy / self.capacitance_f).sqrt();
        self.state.current_a = i;
        self.state.bus_w = bus_w;
        self.state.esr_loss_w = esr_loss;
        self.state.leak_w = leak;
        // Stored-energy decrease = internal + leak = bus + loss.
        Flow { bus_w, loss_w: internal_w + leak - bus_w, ..Default::default() }
    }

    fn usable_j(&self) -> f64 {
        (self.energy_j() - 0.5 * self.capacitance_f * self.v_min * self.v_min).max(0.0)
    }
    fn stored_j(&self) -> f64 {
        self.energy_j()
    }
    fn soc(&self) -> Option<f64> {
        let v = self.state.voltage_v;
        Some(((v * v - self.v_min2) / self.window_v2).clamp(0.0, 1.0))
    }
    fn soc_scale_j(&self) -> f64 {
        0.5 * self.capacitance_f * self.window_v2
    }
    super::module_plumbing!(mass, volume);
}
