//! The vehicle file (TOML, `config/vehicles/*.toml`) and the validated [`Vehicle`] in SI units.
//!
//! A file states each value with its unit in the key (`max_power_kw`) and names, in its
//! `[sources]` table, where every value comes from (a source, or "estimate"). The power
//! architecture (`[power]`) is read by [`crate::power::Architecture`].

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use crate::physics::{G, KMH};
use crate::power::Range;
use crate::power::{Architecture, ArchitectureFile};

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleFile {
    pub id: String,
    pub name: String,
    pub mass: MassFile,
    pub dimensions: DimensionsFile,
    pub resistance: ResistanceFile,
    pub traction: TractionFile,
    pub braking: BrakingFile,
    pub performance: PerformanceFile,
    pub power: ArchitectureFile,
    /// Towed carriages behind the powered unit (the paper's railway-carriage model): a
    /// locomotive-hauled train is the locomotive's file with its coaches here. Empty for a
    /// multiple unit.
    #[serde(default, rename = "carriage")]
    pub carriages: Vec<CarriageFile>,
    /// Key path (e.g. `mass.service_mass_kg`) → where the value comes from.
    #[serde(default)]
    pub sources: BTreeMap<String, String>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MassFile {
    /// Mass in service, without passengers.
    pub service_mass_kg: f64,
    #[serde(default)]
    pub payload_kg: f64,
    pub rotating_mass_factor: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DimensionsFile {
    pub length_m: f64,
    pub axles: u32,
    pub driven_axles: u32,
    pub seats: u32,
    #[serde(default)]
    pub cars: Option<u32>,
}

/// The keys of a resistance's seven numbers (in `ResistanceFile`'s field order), under
/// `prefix`: `[resistance]`'s and a carriage's.
macro_rules! resistance_keys {
    ($prefix:literal) => {
        [
            concat!($prefix, "davis_a_n"),
            concat!($prefix, "davis_b_n_per_mps"),
            concat!($prefix, "davis_c_n_per_mps2"),
            concat!($prefix, "rolling_coefficient"),
            concat!($prefix, "bearing_n_per_axle"),
            concat!($prefix, "drag_area_m2"),
            concat!($prefix, "air_density_kg_per_m3"),
        ]
    };
}
const UNIT_RESISTANCE_KEYS: [&str; 7] = resistance_keys!("resistance.");
const CARRIAGE_RESISTANCE_KEYS: [&str; 7] = resistance_keys!("carriage.resistance.");

impl ResistanceFile {
    /// The ranges of the numbers it states, named by `keys` (in the field order). Running
    /// resistance of any train up to 600 km/h stays below 1 MN: A up to 100 kN (a 10,000 t
    /// train at 1 %), B up to 10 kN/(m/s), C up to 1 kN/(m/s)²; rolling coefficients of rail
    /// vehicles are 0.0005–0.003, bearings a few hundred N, cd·A of a train ≤ 30 m², air
    /// density 0.7 (high plateau) … 1.5 (cold sea level) [E].
    fn ranges(&self, keys: [&'static str; 7]) -> Vec<Range> {
        let values = [
            (self.davis_a_n, 0.0, 1e5),
            (self.davis_b_n_per_mps, 0.0, 1e4),
            (self.davis_c_n_per_mps2, 0.0, 1e3),
            (self.rolling_coefficient, 0.0, 0.05),
            (self.bearing_n_per_axle, 0.0, 1e4),
            (self.drag_area_m2, 0.0, 100.0),
            (self.air_density_kg_per_m3, 0.5, 1.5),
        ];
        keys.into_iter()
            .zip(values)
            .filter_map(|(key, (value, min, max))| value.map(|value| Range { key, value, min, min_open: false, max }))
            .collect()
    }

    /// The Davis form of this resistance for `mass_kg` on `axles` axles; `None` when the file
    /// states neither form, or both.
    fn resolve(&self, mass_kg: f64, axles: u32) -> Option<Resistance> {
        let b = self.davis_b_n_per_mps.unwrap_or(0.0);
        match (self.davis_a_n, self.rolling_coefficient) {
            (Some(a), None) => Some(Resistance {
                rolling_n: a,
                bearing_n: 0.0,
                bearing_n_per_mps: b,
                drag_n_per_mps2: self.davis_c_n_per_mps2.unwrap_or(0.0),
            }),
            (None, Some(cr)) => Some(Resistance {
                rolling_n: cr * mass_kg * G,
                bearing_n: self.bearing_n_per_axle.unwrap_or(0.0) * f64::from(axles),
                bearing_n_per_mps: b,
                drag_n_per_mps2: 0.5 * self.air_density_kg_per_m3.unwrap_or(1.225) * self.drag_area_m2.unwrap_or(0.0),
            }),
            _ => None,
        }
    }
}

/// A group of identical towed carriages (`[[carriage]]`): unpowered, braked by the driver
/// control together with the powered unit (their friction brakes add to its brake force).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CarriageFile {
    /// What they are, e.g. "n-Wagen Bnrz (2nd class)".
    pub name: String,
    /// How many of them.
    pub count: u32,
    /// Empty mass of one.
    pub mass_kg: f64,
    #[serde(default)]
    pub payload_kg: f64,
    pub rotating_mass_factor: f64,
    pub length_m: f64,
    pub axles: u32,
    #[serde(default)]
    pub seats: u32,
    /// Its own running resistance in the train (as `[resistance]`: Davis, or rolling
    /// coefficient with bearing and drag area).
    pub resistance: ResistanceFile,
    /// Largest force of its friction brakes.
    pub brake_force_kn: f64,
}

/// Running resistance, either as Davis coefficients or from the parameters they derive from.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResistanceFile {
    pub davis_a_n: Option<f64>,
    pub davis_b_n_per_mps: Option<f64>,
    pub davis_c_n_per_mps2: Option<f64>,
    /// Rolling resistance coefficient (force / weight).
    pub rolling_coefficient: Option<f64>,
    /// Bearing resistance per axle.
    pub bearing_n_per_axle: Option<f64>,
    /// Drag coefficient × frontal area.
    pub drag_area_m2: Option<f64>,
    /// Air density; default 1.225 kg/m³ (ISA sea level).
    pub air_density_kg_per_m3: Option<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TractionFile {
    /// Maximum tractive force at the wheel (start).
    pub max_force_kn: f64,
    /// Maximum power at the wheel (the P_max hyperbola).
    pub max_power_kw: f64,
    /// Optional measured diagram, `[[speed_kmh, force_kn], …]`, instead of F_max + P_max.
    #[serde(default)]
    pub curve: Vec<[f64; 2]>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BrakingFile {
    /// Service-brake deceleration the driver uses on level track.
    pub service_deceleration_mps2: f64,
    /// Maximum brake force of all brakes together; default: adhesion of all axles.
    pub max_force_kn: Option<f64>,
    /// Dynamic (electric or hydrodynamic) brake of the propulsion unit: force and power limits.
    pub dynamic_max_force_kn: f64,
    pub dynamic_max_power_kw: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerformanceFile {
    pub max_speed_kmh: f64,
}

impl VehicleFile {
    /// The admissible range of every number of the vehicle outside `[power]` (that part has
    /// [`ArchitectureFile::ranges`]), in one place, checked first when a vehicle is read: a
    /// value outside, NaN or infinite is an error naming the key, the value and the range.
    /// [E] estimates of what any train can have, wide enough for idealised test vehicles.
    pub fn ranges(&self) -> Vec<Range> {
        let r = |key, value, min, min_open, max| Range { key, value, min, min_open, max };
        let (m, d, res, t, b) = (&self.mass, &self.dimensions, &self.resistance, &self.traction, &self.braking);
        // Masses up to 10,000 t (the heaviest freight trains); lengths up to 1 km (EU freight
        // trains reach 740 m, passenger trains 400 m); up to 1,000 axles.
        let mut v = vec![
            r("mass.service_mass_kg", m.service_mass_kg, 0.0, true, 1e7),
            r("mass.payload_kg", m.payload_kg, 0.0, false, 1e7),
            r("mass.rotating_mass_factor", m.rotating_mass_factor, 1.0, false, 1.5),
            r("dimensions.length_m", d.length_m, 0.0, true, 1000.0),
            r("dimensions.axles", f64::from(d.axles), 1.0, false, 1000.0),
            // Forces up to 100 MN and powers up to 1 GW: far beyond any train (a locomotive's
            // 300–600 kN, ≈ 10 MW), so that signs, NaN and unit slips fail, not test vehicles.
            r("traction.max_force_kn", t.max_force_kn, 0.0, true, 1e5),
            r("traction.max_power_kw", t.max_power_kw, 0.0, true, 1e6),
            // Braking: service brakes 0.5–1.2 m/s², emergency with track brakes ≈ 2.7 m/s².
            r("braking.service_deceleration_mps2", b.service_deceleration_mps2, 0.05, false, 3.0),
            r("braking.dynamic_max_force_kn", b.dynamic_max_force_kn, 0.0, false, 1e5),
            r("braking.dynamic_max_power_kw", b.dynamic_max_power_kw, 0.0, false, 1e6),
            // Trains run at 10 km/h (shunting) to 350–600 km/h.
            r("performance.max_speed_kmh", self.performance.max_speed_kmh, 10.0, false, 600.0),
        ];
        if let Some(f) = b.max_force_kn {
            v.push(r("braking.max_force_kn", f, 0.0, true, 1e5));
        }
        v.extend(res.ranges(UNIT_RESISTANCE_KEYS));
        for c in &self.carriages {
            v.push(r("carriage.count", f64::from(c.count), 1.0, false, 100.0));
            v.push(r("carriage.mass_kg", c.mass_kg, 0.0, true, 2e5));
            v.push(r("carriage.payload_kg", c.payload_kg, 0.0, false, 2e5));
            v.push(r("carriage.rotating_mass_factor", c.rotating_mass_factor, 1.0, false, 1.5));
            v.push(r("carriage.length_m", c.length_m, 0.0, true, 50.0));
            v.push(r("carriage.axles", f64::from(c.axles), 1.0, false, 12.0));
            v.push(r("carriage.brake_force_kn", c.brake_force_kn, 0.0, false, 1e3));
            v.extend(c.resistance.ranges(CARRIAGE_RESISTANCE_KEYS));
        }
        for [speed, force] in &t.curve {
            v.push(r("traction.curve (speed km/h)", *speed, 0.0, false, 600.0));
            v.push(r("traction.curve (force kN)", *force, 0.0, false, 1e5));
        }
        v
    }
}

/// Why a vehicle file cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}: {key}: {message}")]
pub struct VehicleError {
    pub file: String,
    pub key: String,
    pub message: String,
}

/// Davis-form running resistance split into the paper's named parts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Resistance {
    /// Rolling resistance, constant.
    pub rolling_n: f64,
    /// Bearing resistance: constant part and speed-proportional part.
    pub bearing_n: f64,
    pub bearing_n_per_mps: f64,
    /// Aerodynamic drag coefficient: W_drag = c · v².
    pub drag_n_per_mps2: f64,
}

impl Resistance {
    /// Each term × `n` (n identical carriages).
    pub fn times(&self, n: f64) -> Resistance {
        Resistance {
            rolling_n: self.rolling_n * n,
            bearing_n: self.bearing_n * n,
            bearing_n_per_mps: self.bearing_n_per_mps * n,
            drag_n_per_mps2: self.drag_n_per_mps2 * n,
        }
    }

    /// Term by term, the resistance of two vehicles coupled.
    pub fn plus(&self, o: &Resistance) -> Resistance {
        Resistance {
            rolling_n: self.rolling_n + o.rolling_n,
            bearing_n: self.bearing_n + o.bearing_n,
            bearing_n_per_mps: self.bearing_n_per_mps + o.bearing_n_per_mps,
            drag_n_per_mps2: self.drag_n_per_mps2 + o.drag_n_per_mps2,
        }
    }

    /// Rolling, bearing and drag at speed `v`.
    #[inline]
    pub fn parts(&self, v: f64) -> (f64, f64, f64) {
        (self.rolling_n, self.bearing_n + self.bearing_n_per_mps * v, self.drag_n_per_mps2 * v * v)
    }
    #[inline]
    pub fn total(&self, v: f64) -> f64 {
        let (r, b, d) = self.parts(v);
        r + b + d
    }
}

/// The power file's architecture, its error named as the vehicle file's `power.<module>`.
fn architecture_of(raw: &VehicleFile, file: &str) -> Result<Architecture, VehicleError> {
    Architecture::new(raw.power.clone()).map_err(|e| VehicleError {
        file: file.into(),
        key: format!("power.{}", e.module),
        message: e.message,
    })
}

/// A validated vehicle in SI units.
#[derive(Debug, Clone)]
pub struct Vehicle {
    pub id: String,
    pub name: String,
    /// Mass in the equations of motion: service mass + payload.
    pub mass_kg: f64,
    pub rotating_mass_factor: f64,
    pub length_m: f64,
    pub axles: u32,
    pub driven_axles: u32,
    /// Mass resting on the driven axles: the powered unit's, its axle loads equal.
    pub adhesive_mass_kg: f64,
    pub seats: u32,
    pub resistance: Resistance,
    pub max_force_n: f64,
    pub max_power_w: f64,
    /// `(v_mps, force_n)` points of a measured diagram, sorted by speed; empty for F_max + P_max.
    pub traction_curve: Vec<(f64, f64)>,
    pub service_deceleration_mps2: f64,
    pub max_brake_force_n: f64,
    pub dynamic_brake_force_n: f64,
    pub dynamic_brake_power_w: f64,
    pub max_speed_mps: f64,
    pub architecture: Architecture,
    pub file: VehicleFile,
}

impl Vehicle {
    pub fn load(path: &Path) -> Result<Vehicle, VehicleError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| VehicleError {
            file: file.clone(),
            key: "file".into(),
            message: format!("cannot read: {e}"),
        })?;
        Vehicle::from_toml(&text, &file)
    }

    pub fn from_toml(text: &str, file: &str) -> Result<Vehicle, VehicleError> {
        let raw: VehicleFile = toml::from_str(text).map_err(|e| VehicleError {
            file: file.into(),
            key: e.span().map_or("file".into(), |s| {
                format!("line {}", 1 + text[..s.start.min(text.len())].matches('\n').count())
            }),
            message: e.message().to_string(),
        })?;
        Vehicle::from_file(raw, file)
    }

    pub fn from_file(raw: VehicleFile, file: &str) -> Result<Vehicle, VehicleError> {
        Vehicle::build(raw, file, None)
    }

    /// [`from_file`](Self::from_file) for a vehicle being sized, whose wheel power follows
    /// from its power modules: `traction.max_power_kw` is read as the traction drive's rating,
    /// and the vehicle's wheel power is the lower of it and what the modules reach at the
    /// wheel ([`Architecture::reachable_wheel_power_w`]), at least 1 kW. The architecture and
    /// its reach are worked out once, for the cap and for the vehicle.
    pub fn from_file_within_reach(mut raw: VehicleFile, file: &str) -> Result<Vehicle, VehicleError> {
        let architecture = architecture_of(&raw, file)?;
        let reachable = architecture.reachable_wheel_power_w();
        raw.traction.max_power_kw = raw.traction.max_power_kw.min(reachable / 1e3).max(1.0);
        Vehicle::build(raw, file, Some((architecture, reachable)))
    }

    /// `raw` checked and resolved; `known`: its power file's architecture and reach, where the
    /// caller has them.
    fn build(raw: VehicleFile, file: &str, known: Option<(Architecture, f64)>) -> Result<Vehicle, VehicleError> {
        let err = |key: &str, message: String| VehicleError { file: file.into(), key: key.into(), message };
        let known_reach = known.as_ref().map(|(_, r)| *r);
        if let Some(bad) = raw.ranges().into_iter().find(|r| !r.holds()) {
            return Err(err(bad.key, bad.describe()));
        }
        // Every number is within its range from here on (signs, NaN and units included).
        let unit_mass = raw.mass.service_mass_kg + raw.mass.payload_kg;
        let rho = raw.mass.rotating_mass_factor;
        let d = &raw.dimensions;
        if d.driven_axles == 0 || d.driven_axles > d.axles {
            return Err(err(
                "dimensions.driven_axles",
                format!("= {}: expected 1 … axles ({})", d.driven_axles, d.axles),
            ));
        }
        let either = "expected either davis_a_n (with davis_b_n_per_mps, davis_c_n_per_mps2) or \
                      rolling_coefficient (with bearing_n_per_axle, drag_area_m2), not both or neither";
        let unit_resistance =
            raw.resistance.resolve(unit_mass, d.axles).ok_or_else(|| err("resistance", either.into()))?;
        // The consist: the powered unit and its towed carriages, as one train in the equation
        // of motion. Masses, lengths, axles, seats and resistances add up; the rotating-mass
        // factor is the mass-weighted mean; adhesion is the powered unit's alone; the
        // carriages' friction brakes add to the brake force the driver applies.
        let (mut mass, mut inertial, mut length, mut axles, mut seats) =
            (unit_mass, unit_mass * rho, d.length_m, d.axles, d.seats);
        let mut resistance = unit_resistance;
        let mut carriage_brakes_n = 0.0;
        for (k, c) in raw.carriages.iter().enumerate() {
            let n = f64::from(c.count);
            let m = c.mass_kg + c.payload_kg;
            let r = c
                .resistance
                .resolve(m, c.axles)
                .ok_or_else(|| err(&format!("carriage[{k}] ({}).resistance", c.name), either.into()))?;
            mass += n * m;
            inertial += n * m * c.rotating_mass_factor;
            length += n * c.length_m;
            axles += c.count * c.axles;
            seats += c.count * c.seats;
            resistance = resistance.plus(&r.times(n));
            carriage_brakes_n += n * c.brake_force_kn * 1000.0;
        }
        let rho = inertial / mass;
        let adhesive_mass_kg = unit_mass * d.driven_axles as f64 / d.axles as f64;
        let mut curve: Vec<(f64, f64)> = Vec::with_capacity(raw.traction.curve.len());
        for (i, [v, f]) in raw.traction.curve.iter().copied().enumerate() {
            if curve.last().is_some_and(|&(pv, _)| v * KMH <= pv) {
                return Err(err(
                    &format!("traction.curve[{i}]"),
                    format!("= [{v}, {f}]: expected speeds rising from point to point"),
                ));
            }
            curve.push((v * KMH, f * 1000.0));
        }
        let b = &raw.braking;
        let all_axle_adhesion = crate::physics::adhesion_coefficient(0.0) * unit_mass * G;
        let vehicle = Vehicle {
            id: raw.id.clone(),
            name: raw.name.clone(),
            mass_kg: mass,
            rotating_mass_factor: rho,
            length_m: length,
            axles,
            driven_axles: d.driven_axles,
            adhesive_mass_kg,
            seats,
            resistance,
            max_force_n: raw.traction.max_force_kn * 1000.0,
            max_power_w: raw.traction.max_power_kw * 1000.0,
            traction_curve: curve,
            service_deceleration_mps2: b.service_deceleration_mps2,
            max_brake_force_n: b.max_force_kn.map_or(all_axle_adhesion, |f| f * 1000.0) + carriage_brakes_n,
            dynamic_brake_force_n: b.dynamic_max_force_kn * 1000.0,
            dynamic_brake_power_w: b.dynamic_max_power_kw * 1000.0,
            max_speed_mps: raw.performance.max_speed_kmh * KMH,
            architecture: match known {
                Some((a, _)) => a,
                None => architecture_of(&raw, file)?,
            },
            file: raw,
        };
        // `traction.max_power_kw` is the power at the wheel: the sources' powers (engine shaft,
        // wire, storage at the bus) less the auxiliaries, through the propulsion unit, must
        // reach it, else the file promises a wheel power no run can give.
        let reachable = known_reach.unwrap_or_else(|| vehicle.reachable_wheel_power_w());
        if vehicle.max_power_w > reachable * (1.0 + 1e-6) + 1.0 {
            return Err(err(
                "traction.max_power_kw",
                format!(
                    "= {}: the wheel can get at most {:.1} kW (what the power modules deliver at their limits, less \
                     {:.1} kW of auxiliaries, through the propulsion unit's efficiency {}): state the power at the wheel",
                    vehicle.max_power_w / 1e3,
                    reachable / 1e3,
                    vehicle.file.power.auxiliaries.power_kw,
                    vehicle.file.power.propulsion.efficiency
                ),
            ));
        }
        Ok(vehicle)
    }

    /// The most power the wheel can get ([`Architecture::reachable_wheel_power_w`]). W.
    pub fn reachable_wheel_power_w(&self) -> f64 {
        self.architecture.reachable_wheel_power_w()
    }

    /// M·ρ, the inertial mass of the equation of motion.
    #[inline]
    pub fn inertial_mass_kg(&self) -> f64 {
        self.mass_kg * self.rotating_mass_factor
    }

    /// The tractive effort diagram at speed `v`: the measured curve, or min(F_max, P_max / v).
    #[inline]
    pub fn tractive_effort_n(&self, v: f64) -> f64 {
        if self.traction_curve.is_empty() {
            if v > 0.0 { self.max_force_n.min(self.max_power_w / v) } else { self.max_force_n }
        } else {
            crate::physics::interpolate(&self.traction_curve, v)
        }
    }
}
