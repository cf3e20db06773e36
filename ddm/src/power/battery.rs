//! Traction battery system (TBS): one battery pack behind a DC/DC converter. The pack's
//! one-way efficiency follows a characteristic curve over the C-rate; the state of charge is
//! the integral of the cell power and stays inside its window.

use super::{BatteryFile, Flow, History, Limits, ModuleKind, PowerModule, StepContext};
use crate::physics::{interpolate, per_step};

#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BatteryState {
    pub soc: f64,
    /// Power at the cells: > 0 discharging, < 0 charging.
    pub cell_w: f64,
    pub bus_w: f64,
    pub c_rate: f64,
}

impl BatteryState {
    /// The columns a history records, in the order of [`row`](Self::row).
    pub const COLUMNS: [&'static str; 3] = ["battery_power_kw", "battery_soc", "battery_c_rate"];
    /// This state as the time series records it (output units).
    pub fn row(&self) -> [f64; 3] {
        let s = self;
        [s.bus_w / 1e3, s.soc, s.c_rate]
    }
}

#[derive(Debug, Clone)]
pub struct Battery {
    capacity_j: f64,
    capacity_wh: f64,
    soc_min: f64,
    soc_max: f64,
    max_discharge_w: f64,
    max_charge_w: f64,
    curve: Vec<(f64, f64)>,
    /// The curve as segments `(from, to, a, b)` of the C-rate with η = dcdc·(a + b·x) on each,
    /// the ends extended flat: what `apply` solves on exactly.
    segments: Vec<(f64, f64, f64, f64)>,
    /// For each segment, the bus C-rates (discharging, charging) above which its solution
    /// certainly lies beyond its end, so that `cell_power` need not try it (`INFINITY` where
    /// that is not certain): see [`skip_bounds`].
    skip: Vec<(f64, f64)>,
    dcdc: f64,
    /// The efficiency at the largest discharge and charge power: the limits' usual case (the
    /// cells far from empty and full), worked out once.
    efficiency_at_max: (f64, f64),
    mass_kg: f64,
    volume_m3: f64,
    pub state: BatteryState,
    pub history: History<3>,
}

impl Battery {
    pub fn new(f: &BatteryFile) -> Battery {
        let curve: Vec<(f64, f64)> = f.efficiency_curve.iter().map(|[x, y]| (*x, *y)).collect();
        let mut segments = Vec::with_capacity(curve.len() + 1);
        if let (Some(&(x0, e0)), Some(&(xn, en))) = (curve.first(), curve.last()) {
            segments.push((f64::NEG_INFINITY, x0, e0, 0.0));
            for w in curve.windows(2) {
                let ((xa, ea), (xb, eb)) = (w[0], w[1]);
                if xb > xa {
                    let b = (eb - ea) / (xb - xa);
                    segments.push((xa, xb, ea - b * xa, b));
                }
            }
            segments.push((xn, f64::INFINITY, en, 0.0));
        }
        let skip = segments.iter().map(|&s| skip_bounds(s, f.dcdc_efficiency)).collect();
        let mut battery = Battery {
            segments,
            skip,
            capacity_j: f.capacity_kwh * 3.6e6,
            capacity_wh: f.capacity_kwh * 1e3,
            soc_min: f.soc_min,
            soc_max: f.soc_max,
            max_discharge_w: f.max_discharge_c_rate * f.capacity_kwh * 1e3,
            max_charge_w: f.max_charge_c_rate * f.capacity_kwh * 1e3,
            curve,
            dcdc: f.dcdc_efficiency,
            mass_kg: f.mass_kg,
            volume_m3: f.volume_m3,
            state: BatteryState { soc: f.soc_initial, ..Default::default() },
            efficiency_at_max: (1.0, 1.0),
            history: History::new(BatteryState::COLUMNS),
        };
        battery.efficiency_at_max =
            (battery.cell_efficiency(battery.max_discharge_w), battery.cell_efficiency(battery.max_charge_w));
        battery
    }

    pub fn soc_window(&self) -> (f64, f64) {
        (self.soc_min, self.soc_max)
    }

    pub fn capacity_j(&self) -> f64 {
        self.capacity_j
    }

    fn cell_efficiency(&self, cell_w: f64) -> f64 {
        interpolate(&self.curve, cell_w.abs() / self.capacity_wh) * self.dcdc
    }

    /// The cell power (> 0 discharging) that puts `bus_w` on the bus, solved exactly: on a
    /// segment where η = d·(a + b·x) of the C-rate x, discharging (bus = cell·η) is a quadratic
    /// in x and charging (cell = bus·η) a linear equation. Both relations rise with x, so the
    /// first segment whose solution lies on it is the one. The segments the bus power is
    /// certainly beyond are not tried (`skip`): the same segment, the same solution.
    fn cell_power(&self, bus_w: f64) -> f64 {
        if bus_w == 0.0 || self.capacity_wh <= 0.0 {
            return 0.0;
        }
        let y = bus_w.abs() / self.capacity_wh;
        let first = if bus_w > 0.0 {
            self.skip.iter().position(|&(out, _)| y <= out)
        } else {
            self.skip.iter().position(|&(_, into)| y <= into)
        };
        self.cell_power_from(bus_w, y, first.unwrap_or(0))
    }

    /// `cell_power`, trying the segments from `first` on; `y` is the bus C-rate,
    /// `|bus_w| / capacity_wh`.
    fn cell_power_from(&self, bus_w: f64, y: f64, first: usize) -> f64 {
        let d = self.dcdc;
        for &(from, to, a, b) in &self.segments[first..] {
            let x = if bus_w > 0.0 {
                // d·b·x² + d·a·x − y = 0, the root that is positive, in its stable form.
                let disc = (d * a) * (d * a) + 4.0 * d * b * y;
                if disc < 0.0 {
                    continue;
                }
                2.0 * y / (d * a + disc.sqrt())
            } else {
                // x = y·d·(a + b·x)
                y * d * a / (1.0 - y * d * b)
            };
            let slack = 1e-12 * (1.0 + x.abs());
            if x.is_finite() && x >= 0.0 && x >= from - slack && x <= to + slack {
                return bus_w.signum() * x * self.capacity_wh;
            }
        }
        // Not reached for a curve of positive efficiencies; the fixed point as a fallback.
        let mut cell_w = bus_w;
        for _ in 0..50 {
            let eta = self.cell_efficiency(cell_w);
            cell_w = if bus_w >= 0.0 { bus_w / eta } else { bus_w * eta };
        }
        cell_w
    }
}

/// The bus C-rates (discharging, charging) above which the solution of segment
/// `(from, to, a, b)` (η = d·(a + b·x)) lies beyond `to` by more than `cell_power`'s slack,
/// so that the segment cannot be the one (`INFINITY` where that is not certain).
///
/// Both are the bus C-rate at a point `to'` a little beyond `to` (twice the slack), raised by
/// 1e-9 for rounding. Discharging, the bus C-rate is g(x) = d·x·(a + b·x); where g rises from
/// 0 to `to'`, a bus C-rate above g(to') has its smaller root — the one `cell_power` takes —
/// beyond `to'`, or none. Charging, the cell C-rate is x(y) = y·d·a / (1 − y·d·b), rising in
/// y for a > 0 up to its pole (past which it is rejected as negative): above the y that gives
/// `to'`, x(y) is beyond `to'`. Where the efficiency is not positive there, or g does not rise,
/// nothing is skipped.
fn skip_bounds((_, to, a, b): (f64, f64, f64, f64), d: f64) -> (f64, f64) {
    if !to.is_finite() {
        return (f64::INFINITY, f64::INFINITY);
    }
    let to = to + 2e-12 * (1.0 + to.abs());
    let rises = a > 0.0 && a + 2.0 * b * to > 0.0 && a + b * to > 0.0;
    if !rises || to <= 0.0 {
        return (f64::INFINITY, f64::INFINITY);
    }
    let out = d * to * (a + b * to) * (1.0 + 1e-9);
    let into = to / (d * (a + b * to)) * (1.0 + 1e-9);
    (out, into)
}

impl PowerModule for Battery {
    fn kind(&self) -> ModuleKind {
        ModuleKind::Battery
    }

    fn limits(&self, ctx: &StepContext) -> Limits {
        let dt = ctx.dt_s.max(1e-9);
        let out_cell =
            self.max_discharge_w.min(per_step((self.state.soc - self.soc_min) * self.capacity_j, dt).max(0.0));
        let in_cell = self.max_charge_w.min(per_step((self.soc_max - self.state.soc) * self.capacity_j, dt).max(0.0));
        // A hair inside the limits, so that the efficiency fixed point in `apply` cannot
        // carry the cells past them.
        const INSIDE: f64 = 1.0 - 1e-9;
        let eta_out =
            if out_cell == self.max_discharge_w { self.efficiency_at_max.0 } else { self.cell_efficiency(out_cell) };
        let eta_in =
            if in_cell == self.max_charge_w { self.efficiency_at_max.1 } else { self.cell_efficiency(in_cell) };
        Limits { max_out_w: out_cell * eta_out * INSIDE, max_in_w: in_cell / eta_in * INSIDE, min_out_w: 0.0 }
    }

    fn apply(&mut self, bus_w: f64, ctx: &StepContext) -> Flow {
        let cell_w = self.cell_power(bus_w);
        self.state.soc -= cell_w * ctx.dt_s / self.capacity_j;
        self.state.cell_w = cell_w;
        self.state.bus_w = bus_w;
        self.state.c_rate = cell_w / self.capacity_wh;
        Flow { bus_w, loss_w: cell_w - bus_w, ..Default::default() }
    }

    fn usable_j(&self) -> f64 {
        ((self.state.soc - self.soc_min) * self.capacity_j).max(0.0)
    }
    fn stored_j(&self) -> f64 {
        self.state.soc * self.capacity_j
    }
    fn soc(&self) -> Option<f64> {
        Some(self.state.soc)
    }
    fn soc_scale_j(&self) -> f64 {
        self.capacity_j
    }
    super::module_plumbing!(mass, volume);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn battery() -> Battery {
        let f: BatteryFile = toml::from_str(
            "capacity_kwh = 150\nsoc_min = 0.1\nsoc_max = 0.9\nsoc_initial = 0.5\nmax_discharge_c_rate = 3\n\
             max_charge_c_rate = 3\nefficiency_curve = [[0.0, 0.99], [1.0, 0.978], [2.0, 0.95], [3.0, 0.92]]\n\
             dcdc_efficiency = 0.97\nmass_kg = 1500\nvolume_m3 = 1.5",
        )
        .unwrap();
        Battery::new(&f)
    }

    #[test]
    fn the_cell_power_puts_exactly_the_bus_power_on_the_bus() {
        let b = battery();
        // From a trickle to beyond the curve's last point (3.5 C), both ways.
        for k in 1..=70 {
            let bus = k as f64 * 7.5e3;
            let cell = b.cell_power(bus);
            assert!((cell * b.cell_efficiency(cell) - bus).abs() <= 1e-9 * bus, "discharging {bus} W: cell {cell} W");
            let cell = b.cell_power(-bus);
            assert!((cell - -bus * b.cell_efficiency(cell)).abs() <= 1e-9 * bus, "charging {bus} W: cell {cell} W");
        }
        assert_eq!(b.cell_power(0.0), 0.0);
    }

    /// Skipping the segments a bus power is beyond gives bit for bit what trying every segment
    /// gives, on the library's curves and a test curve, from a trickle to beyond the curve's
    /// end both ways; and it skips (else the test would compare nothing).
    #[test]
    fn skipping_segments_changes_no_bit_of_the_cell_power() {
        let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
        let mut batteries = vec![battery()];
        for name in ["vt612-hybrid", "flirt-akku", "mireo-plus-h"] {
            let v = crate::Vehicle::load(&root.join(format!("config/vehicles/{name}.toml"))).unwrap();
            if let Some(f) = v.architecture.file.battery.as_ref() {
                batteries.push(Battery::new(f));
            }
        }
        assert!(batteries.len() >= 3);
        let mut skipped = 0;
        for b in &batteries {
            let top = b.max_discharge_w.max(b.max_charge_w) * 1.5;
            for k in 0..=4000 {
                // Log-spaced from 1e-9 of the top, and the segment ends' bus powers exactly.
                let bus = top * 10f64.powf(-9.0 + 9.0 * k as f64 / 4000.0);
                for bus in [bus, -bus] {
                    let fast = b.cell_power(bus);
                    assert_eq!(
                        fast.to_bits(),
                        b.cell_power_from(bus, bus.abs() / b.capacity_wh, 0).to_bits(),
                        "{bus} W"
                    );
                }
            }
            for &(_, to, a, c) in &b.segments {
                let g = b.dcdc * to * (a + c * to) * b.capacity_wh;
                let h = to / (b.dcdc * (a + c * to)) * b.capacity_wh;
                for bus in
                    [g, -h, g * (1.0 + 1e-12), -h * (1.0 - 1e-12)].into_iter().filter(|x| x.is_finite() && *x != 0.0)
                {
                    assert_eq!(
                        b.cell_power(bus).to_bits(),
                        b.cell_power_from(bus, bus.abs() / b.capacity_wh, 0).to_bits(),
                        "{bus} W"
                    );
                }
            }
            skipped += b.skip.iter().filter(|s| s.0.is_finite()).count();
        }
        assert!(skipped > 5, "{skipped} segments may be skipped");
    }
}
