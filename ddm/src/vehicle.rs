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
        // Running resistance of any train up to 600 km/h stays below 1 MN: A up to 100 kN
        // (a 10,000 t train at 1 %), B up to 10 kN/(m/s), C up to 1 kN/(m/s)².
        for (key, value, max) in [
            ("resistance.davis_a_n", res.davis_a_n, 1e5),
            ("resistance.davis_b_n_per_mps", res.davis_b_n_per_mps, 1e4),
            ("resistance.davis_c_n_per_mps2", res.davis_c_n_per_mps2, 1e3),
            // Rolling coefficients of rail vehicles: 0.0005–0.003; bearings ≤ a few hundred N;
            // cd·A of a train ≤ 30 m²; air density 0.7 (high plateau) … 1.5 (cold sea level).
            ("resistance.rolling_coefficient", res.rolling_coefficient, 0.05),
            ("resistance.bearing_n_per_axle", res.bearing_n_per_axle, 1e4),
            ("resistance.drag_area_m2", res.drag_area_m2, 100.0),
        ] {
            if let Some(x) = value {
                v.push(r(key, x, 0.0, false, max));
            }
        }
        if let Some(rho) = res.air_density_kg_per_m3 {
            v.push(r("resistance.air_density_kg_per_m3", rho, 0.5, false, 1.5));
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
        let err = |key: &str, message: String| VehicleError { file: file.into(), key: key.into(), message };
        if let Some(bad) = raw.ranges().into_iter().find(|r| !r.holds()) {
            return Err(err(bad.key, bad.describe()));
        }
        let positive = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 { Ok(v) } else { Err(err(key, format!("= {v}: expected a value > 0"))) }
        };
        let non_negative = |key: &str, v: f64| {
            if v.is_finite() && v >= 0.0 { Ok(v) } else { Err(err(key, format!("= {v}: expected a value ≥ 0"))) }
        };
        let mass = positive("mass.service_mass_kg", raw.mass.service_mass_kg)?
            + non_negative("mass.payload_kg", raw.mass.payload_kg)?;
        let rho = raw.mass.rotating_mass_factor;
        if !(1.0..=1.5).contains(&rho) {
            return Err(err("mass.rotating_mass_factor", format!("= {rho}: expected 1.0 … 1.5")));
        }
        let d = &raw.dimensions;
        positive("dimensions.length_m", d.length_m)?;
        if d.driven_axles == 0 || d.driven_axles > d.axles {
            return Err(err(
                "dimensions.driven_axles",
                format!("= {}: expected 1 … axles ({})", d.driven_axles, d.axles),
            ));
        }
        let r = &raw.resistance;
        let resistance = match (r.davis_a_n, r.rolling_coefficient) {
            (Some(a), None) => Resistance {
                rolling_n: non_negative("resistance.davis_a_n", a)?,
                bearing_n: 0.0,
                bearing_n_per_mps: non_negative("resistance.davis_b_n_per_mps", r.davis_b_n_per_mps.unwrap_or(0.0))?,
                drag_n_per_mps2: non_negative("resistance.davis_c_n_per_mps2", r.davis_c_n_per_mps2.unwrap_or(0.0))?,
            },
            (None, Some(cr)) => {
                let air = r.air_density_kg_per_m3.unwrap_or(1.225);
                Resistance {
                    rolling_n: non_negative("resistance.rolling_coefficient", cr)? * mass * G,
                    bearing_n: non_negative("resistance.bearing_n_per_axle", r.bearing_n_per_axle.unwrap_or(0.0))?
                        * d.axles as f64,
                    bearing_n_per_mps: non_negative(
                        "resistance.davis_b_n_per_mps",
                        r.davis_b_n_per_mps.unwrap_or(0.0),
                    )?,
                    drag_n_per_mps2: 0.5
                        * air
                        * non_negative("resistance.drag_area_m2", r.drag_area_m2.unwrap_or(0.0))?,
                }
            }
            _ => {
                return Err(err(
                    "resistance",
                    "expected either davis_a_n (with davis_b_n_per_mps, davis_c_n_per_mps2) or \
                     rolling_coefficient (with bearing_n_per_axle, drag_area_m2), not both or neither"
                        .into(),
                ));
            }
        };
        let mut curve: Vec<(f64, f64)> = Vec::with_capacity(raw.traction.curve.len());
        for (i, [v, f]) in raw.traction.curve.iter().copied().enumerate() {
            if v < 0.0 || f < 0.0 || curve.last().is_some_and(|&(pv, _)| v * KMH <= pv) {
                return Err(err(
                    &format!("traction.curve[{i}]"),
                    format!("= [{v}, {f}]: expected speeds rising from ≥ 0 km/h and forces ≥ 0 kN"),
                ));
            }
            curve.push((v * KMH, f * 1000.0));
        }
        let b = &raw.braking;
        let all_axle_adhesion = crate::physics::adhesion_coefficient(0.0) * mass * G;
        let vehicle = Vehicle {
            id: raw.id.clone(),
            name: raw.name.clone(),
            mass_kg: mass,
            rotating_mass_factor: rho,
            length_m: d.length_m,
            axles: d.axles,
            driven_axles: d.driven_axles,
            seats: d.seats,
            resistance,
            max_force_n: positive("traction.max_force_kn", raw.traction.max_force_kn)? * 1000.0,
            max_power_w: positive("traction.max_power_kw", raw.traction.max_power_kw)? * 1000.0,
            traction_curve: curve,
            service_deceleration_mps2: positive("braking.service_deceleration_mps2", b.service_deceleration_mps2)?,
            max_brake_force_n: match b.max_force_kn {
                Some(f) => positive("braking.max_force_kn", f)? * 1000.0,
                None => all_axle_adhesion,
            },
            dynamic_brake_force_n: non_negative("braking.dynamic_max_force_kn", b.dynamic_max_force_kn)? * 1000.0,
            dynamic_brake_power_w: non_negative("braking.dynamic_max_power_kw", b.dynamic_max_power_kw)? * 1000.0,
            max_speed_mps: positive("performance.max_speed_kmh", raw.performance.max_speed_kmh)? * KMH,
            architecture: Architecture::new(raw.power.clone())
                .map_err(|e| err(&format!("power.{}", e.module), e.message))?,
            file: raw,
        };
        // `traction.max_power_kw` is the power at the wheel: the sources' powers (engine shaft,
        // wire, storage at the bus) less the auxiliaries, through the propulsion unit, must
        // reach it, else the file promises a wheel power no run can give.
        let reachable = vehicle.reachable_wheel_power_w();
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

    /// Mass resting on the driven axles (equal axle loads).
    #[inline]
    pub fn adhesive_mass_kg(&self) -> f64 {
        self.mass_kg * self.driven_axles as f64 / self.axles as f64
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
