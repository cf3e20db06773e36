//! The `[power]` part of a vehicle file: which modules the architecture has (each with an
//! `enabled` flag), their sizes and characteristics, and the energy manager's strategy.

use serde::Deserialize;

/// Energy-manager strategies (see `manager.rs` for what each does).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum StrategyName {
    /// The primary source (engine or fuel cell) covers everything; storage only absorbs braking.
    #[default]
    PrimaryOnly,
    /// Wayside supply first wherever present, storage next, primary source last.
    CatenaryFirst,
    /// Storage covers demand until its reserve; the engine supports and recharges.
    StorageFirst,
    /// Engine holds the storage around a SOC target; storage covers peaks and takes braking.
    ChargeSustaining,
    /// Fuel cell power set from the buffer's SOC, ramp-limited; buffer covers the rest.
    FcFollowSoc,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Transmission {
    /// Electric: traction motors and inverters on a DC link; can recuperate.
    #[default]
    Electric,
    /// Hydrodynamic (or mechanical) gear: the engine drives the wheels; the dynamic brake is a
    /// hydrodynamic retarder that turns braking energy into heat.
    Hydrodynamic,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArchitectureFile {
    #[serde(default)]
    pub strategy: StrategyName,
    /// SOC the charge-sustaining and fuel-cell strategies hold.
    pub soc_target: Option<f64>,
    /// Time constant of the SOC control, s.
    pub soc_time_constant_s: Option<f64>,
    /// Axle-load constraint on the propulsion system's mass (paper: 5000 kg).
    pub pu_mass_limit_kg: Option<f64>,
    pub volume_budget_m3: Option<f64>,
    pub propulsion: PropulsionFile,
    pub auxiliaries: AuxiliaryFile,
    pub diesel: Option<DieselFile>,
    pub fuel_cell: Option<FuelCellFile>,
    pub overhead_line: Option<ExternalFile>,
    pub third_rail: Option<ExternalFile>,
    pub stationary_charging: Option<ExternalFile>,
    pub battery: Option<BatteryFile>,
    pub supercapacitor: Option<SupercapFile>,
    pub flywheel: Option<FlywheelFile>,
    /// Backup braking system (friction brake / braking resistor); always present.
    pub backup_brake: Option<BackupBrakeFile>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PropulsionFile {
    #[serde(default)]
    pub transmission: Transmission,
    /// Bus → wheel efficiency when motoring (motor + inverter + gear, or the hydrodynamic gear).
    pub efficiency: f64,
    /// Wheel → bus efficiency of the dynamic brake; 0 when it cannot recuperate.
    pub regeneration_efficiency: f64,
    /// Mass and volume of motors, inverters, gears (counted in the propulsion system).
    pub mass_kg: f64,
    pub volume_m3: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AuxiliaryFile {
    /// Average auxiliary power while running.
    pub power_kw: f64,
    /// While standing in a station; default: the running value.
    pub standstill_power_kw: Option<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DieselFile {
    #[serde(default = "yes")]
    pub enabled: bool,
    /// Output at the bus (after generator and rectifier, or the engine shaft).
    pub max_power_kw: f64,
    /// Engine efficiency against load fraction, `[[load, efficiency], …]`.
    pub efficiency_curve: Vec<[f64; 2]>,
    /// Generator + AC/DC chain efficiency; 1 for a hydrodynamic transmission.
    #[serde(default = "one")]
    pub chain_efficiency: f64,
    /// Fuel power burnt at idle (engine on, no output).
    pub idle_fuel_kw: f64,
    #[serde(default)]
    pub start_stop: bool,
    #[serde(default)]
    pub min_on_time_s: f64,
    #[serde(default)]
    pub min_off_time_s: f64,
    /// Lower heating value of the fuel per litre (physics.md: 9.7–9.8 kWh/l).
    pub fuel_kwh_per_l: f64,
    pub mass_kg: f64,
    pub volume_m3: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FuelCellFile {
    #[serde(default = "yes")]
    pub enabled: bool,
    pub max_power_kw: f64,
    /// Below this the system is switched off.
    pub min_power_kw: f64,
    /// Ramp-rate limit (its reaction time).
    pub ramp_kw_per_s: f64,
    /// System efficiency against load fraction.
    pub efficiency_curve: Vec<[f64; 2]>,
    /// SOC of the buffer at which the fuel cell runs at full and at minimum power.
    pub soc_full_power: f64,
    pub soc_off: f64,
    /// Hydrogen lower heating value, kWh/kg (33.3).
    pub hydrogen_kwh_per_kg: f64,
    pub mass_kg: f64,
    pub volume_m3: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExternalFile {
    #[serde(default = "yes")]
    pub enabled: bool,
    /// Rating of the pantograph / shoe / charging inlet chain.
    pub max_power_kw: f64,
    /// Transformer / converter efficiency between the supply and the bus.
    pub efficiency: f64,
    /// Braking energy may be fed back into the supply.
    #[serde(default)]
    pub receptive: bool,
    pub mass_kg: f64,
    pub volume_m3: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatteryFile {
    #[serde(default = "yes")]
    pub enabled: bool,
    pub capacity_kwh: f64,
    pub soc_min: f64,
    pub soc_max: f64,
    pub soc_initial: f64,
    pub max_discharge_c_rate: f64,
    pub max_charge_c_rate: f64,
    /// One-way cell efficiency against C-rate, `[[c_rate, efficiency], …]`.
    pub efficiency_curve: Vec<[f64; 2]>,
    pub dcdc_efficiency: f64,
    pub mass_kg: f64,
    pub volume_m3: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SupercapFile {
    #[serde(default = "yes")]
    pub enabled: bool,
    pub capacitance_f: f64,
    pub voltage_max_v: f64,
    pub voltage_min_v: f64,
    pub voltage_initial_v: f64,
    pub esr_ohm: f64,
    pub r_iso_ohm: f64,
    pub max_current_a: f64,
    pub dcdc_efficiency: f64,
    pub mass_kg: f64,
    pub volume_m3: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlywheelFile {
    #[serde(default = "yes")]
    pub enabled: bool,
    pub inertia_kg_m2: f64,
    pub speed_max_rpm: f64,
    pub speed_min_rpm: f64,
    pub speed_initial_rpm: f64,
    /// Spinning loss P = k·ω² (air and bearing drag), W/(rad/s)².
    pub spin_loss_w_per_rad2_s2: f64,
    pub max_power_kw: f64,
    /// One-way motor/generator + converter efficiency.
    pub efficiency: f64,
    pub mass_kg: f64,
    pub volume_m3: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BackupBrakeFile {
    pub mass_kg: f64,
    pub volume_m3: f64,
}

fn yes() -> bool {
    true
}
fn one() -> f64 {
    1.0
}

/// One value's admissible range, for [`ArchitectureFile::ranges`].
#[derive(Debug, Clone, Copy)]
pub struct Range {
    pub key: &'static str,
    pub value: f64,
    pub min: f64,
    /// `min` itself is not admissible (a power or capacity of 0 is none).
    pub min_open: bool,
    pub max: f64,
}

impl Range {
    pub fn holds(&self) -> bool {
        self.value.is_finite()
            && (self.value > self.min || (!self.min_open && self.value == self.min))
            && self.value <= self.max
    }

    /// "= v: expected a number in [min, max]", for an error message.
    pub fn describe(&self) -> String {
        format!(
            "= {:?}: expected a number in {}{}, {}]",
            self.value,
            if self.min_open { "(" } else { "[" },
            self.min,
            self.max
        )
    }
}

impl ArchitectureFile {
    /// The admissible range of every number of the `[power]` part, in one place, checked
    /// when a vehicle is read (`Architecture::new`): a value outside, NaN or infinite is an
    /// error naming the key, the value and the range — never a panic later, never a result
    /// that "closes" with a negative power. The bounds are [E] estimates of what any rail
    /// vehicle can have, wide enough for every real one; the grounds are with each group.
    pub fn ranges(&self) -> Vec<Range> {
        let r = |key, value, min, min_open, max| Range { key, value, min, min_open, max };
        let mut v = vec![
            r("power.propulsion.mass_kg", self.propulsion.mass_kg, 0.0, false, 1e5),
            r("power.propulsion.volume_m3", self.propulsion.volume_m3, 0.0, false, 500.0),
            // Auxiliaries: a train's HVAC, compressors, lighting: up to a few hundred kW.
            r("power.auxiliaries.power_kw", self.auxiliaries.power_kw, 0.0, false, 2000.0),
        ];
        if let Some(s) = self.auxiliaries.standstill_power_kw {
            v.push(r("power.auxiliaries.standstill_power_kw", s, 0.0, false, 2000.0));
        }
        if let Some(s) = self.soc_target {
            v.push(r("power.soc_target", s, 0.0, false, 1.0));
        }
        // A propulsion unit or energy system of up to 100 t and 500 m³ (a locomotive's whole
        // mass is below that); NaN, which would switch the check off, is out of range.
        if let Some(m) = self.pu_mass_limit_kg {
            v.push(r("power.pu_mass_limit_kg", m, 0.0, true, 1e5));
        }
        if let Some(b) = self.volume_budget_m3 {
            v.push(r("power.volume_budget_m3", b, 0.0, true, 500.0));
        }
        if let Some(t) = self.soc_time_constant_s {
            v.push(r("power.soc_time_constant_s", t, 0.0, true, 86_400.0));
        }
        let mass = |v: &mut Vec<Range>, keys: [&'static str; 2], mass_kg: f64, volume_m3: f64| {
            v.push(r(keys[0], mass_kg, 0.0, false, 1e5));
            v.push(r(keys[1], volume_m3, 0.0, false, 500.0));
        };
        if let Some(d) = &self.diesel {
            // Powers up to 1 GW: far beyond any rail vehicle (the largest locomotives' ≈ 10 MW),
            // so that idealised test vehicles pass and signs, NaN and unit slips do not.
            // Liquid fuels hold 5–15 kWh/l (diesel 9.8, HVO 9.4).
            v.push(r("power.diesel.max_power_kw", d.max_power_kw, 0.0, true, 1e6));
            v.push(r("power.diesel.idle_fuel_kw", d.idle_fuel_kw, 0.0, false, d.max_power_kw.max(0.0)));
            v.push(r("power.diesel.min_on_time_s", d.min_on_time_s, 0.0, false, 3600.0));
            v.push(r("power.diesel.min_off_time_s", d.min_off_time_s, 0.0, false, 3600.0));
            v.push(r("power.diesel.fuel_kwh_per_l", d.fuel_kwh_per_l, 5.0, false, 15.0));
            mass(&mut v, ["power.diesel.mass_kg", "power.diesel.volume_m3"], d.mass_kg, d.volume_m3);
        }
        if let Some(c) = &self.fuel_cell {
            // Hydrogen's heating value: 33.3 kWh/kg (lower), 39.4 (upper).
            v.push(r("power.fuel_cell.max_power_kw", c.max_power_kw, 0.0, true, 1e6));
            v.push(r("power.fuel_cell.min_power_kw", c.min_power_kw, 0.0, false, 1e6));
            v.push(r("power.fuel_cell.ramp_kw_per_s", c.ramp_kw_per_s, 0.0, true, 1e6));
            v.push(r("power.fuel_cell.soc_full_power", c.soc_full_power, 0.0, false, 1.0));
            v.push(r("power.fuel_cell.soc_off", c.soc_off, 0.0, false, 1.0));
            v.push(r("power.fuel_cell.hydrogen_kwh_per_kg", c.hydrogen_kwh_per_kg, 25.0, false, 40.0));
            mass(&mut v, ["power.fuel_cell.mass_kg", "power.fuel_cell.volume_m3"], c.mass_kg, c.volume_m3);
        }
        for (keys, x) in [
            (
                ["power.overhead_line.max_power_kw", "power.overhead_line.mass_kg", "power.overhead_line.volume_m3"],
                &self.overhead_line,
            ),
            (
                ["power.third_rail.max_power_kw", "power.third_rail.mass_kg", "power.third_rail.volume_m3"],
                &self.third_rail,
            ),
            (
                [
                    "power.stationary_charging.max_power_kw",
                    "power.stationary_charging.mass_kg",
                    "power.stationary_charging.volume_m3",
                ],
                &self.stationary_charging,
            ),
        ] {
            if let Some(x) = x {
                v.push(r(keys[0], x.max_power_kw, 0.0, true, 1e6));
                mass(&mut v, [keys[1], keys[2]], x.mass_kg, x.volume_m3);
            }
        }
        if let Some(b) = &self.battery {
            // Traction batteries: up to 100 MWh, C-rates up to 50 (power cells ≈ 10–20).
            v.push(r("power.battery.capacity_kwh", b.capacity_kwh, 0.0, true, 1e5));
            v.push(r("power.battery.max_discharge_c_rate", b.max_discharge_c_rate, 0.0, true, 50.0));
            v.push(r("power.battery.max_charge_c_rate", b.max_charge_c_rate, 0.0, true, 50.0));
            mass(&mut v, ["power.battery.mass_kg", "power.battery.volume_m3"], b.mass_kg, b.volume_m3);
        }
        if let Some(s) = &self.supercapacitor {
            v.push(r("power.supercapacitor.capacitance_f", s.capacitance_f, 0.0, true, 1e7));
            v.push(r("power.supercapacitor.voltage_max_v", s.voltage_max_v, 0.0, true, 10_000.0));
            v.push(r("power.supercapacitor.voltage_min_v", s.voltage_min_v, 0.0, true, 10_000.0));
            v.push(r("power.supercapacitor.esr_ohm", s.esr_ohm, 0.0, true, 100.0));
            v.push(r("power.supercapacitor.r_iso_ohm", s.r_iso_ohm, 0.0, true, 1e15));
            v.push(r("power.supercapacitor.max_current_a", s.max_current_a, 0.0, true, 1e6));
            mass(&mut v, ["power.supercapacitor.mass_kg", "power.supercapacitor.volume_m3"], s.mass_kg, s.volume_m3);
        }
        if let Some(w) = &self.flywheel {
            v.push(r("power.flywheel.inertia_kg_m2", w.inertia_kg_m2, 0.0, true, 1e6));
            v.push(r("power.flywheel.speed_max_rpm", w.speed_max_rpm, 0.0, true, 1e6));
            v.push(r("power.flywheel.speed_min_rpm", w.speed_min_rpm, 0.0, false, 1e6));
            v.push(r("power.flywheel.spin_loss_w_per_rad2_s2", w.spin_loss_w_per_rad2_s2, 0.0, false, 1e6));
            v.push(r("power.flywheel.max_power_kw", w.max_power_kw, 0.0, true, 1e6));
            mass(&mut v, ["power.flywheel.mass_kg", "power.flywheel.volume_m3"], w.mass_kg, w.volume_m3);
        }
        v
    }
}
