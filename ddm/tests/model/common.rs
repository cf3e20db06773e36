//! Builders for synthetic tracks and vehicles, and checks every run must pass.

use std::path::PathBuf;

use ddm::track::{Section, Station, Subsection, SupplyType, Track};
use ddm::{RunResult, SimOptions, Strategy, Vehicle};

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

pub fn ulm_track() -> Track {
    ddm::read_track(&root().join("data/tracks/ulm-oberstdorf.xml")).expect("validation track reads")
}

pub fn vehicle(name: &str) -> Vehicle {
    Vehicle::load(&root().join("config/vehicles").join(format!("{name}.toml"))).expect("vehicle loads")
}

/// A subsection: length m, inclination ‰, speed limit km/h.
pub fn sub(length_m: f64, permille: f64, kmh: f64) -> Subsection {
    Subsection {
        length_m,
        altitude_difference_m: length_m * permille / 1e3,
        inclination_permille: permille,
        max_speed_kmh: kmh,
        supply_type: SupplyType::None,
        ..Default::default()
    }
}

/// A track of one or more sections, each a list of subsections.
pub fn track(sections: Vec<Vec<Subsection>>) -> Track {
    let n = sections.len();
    Track {
        id: "synthetic".into(),
        name: "synthetic".into(),
        stations: (0..=n)
            .map(|i| Station { id: format!("S{i}"), name: format!("Station {i}"), ..Default::default() })
            .collect(),
        sections: sections
            .into_iter()
            .enumerate()
            .map(|(i, subsections)| Section {
                from: format!("S{i}"),
                to: format!("S{}", i + 1),
                stationary_time_s: if i == 0 { 0.0 } else { 30.0 },
                subsections,
                ..Default::default()
            })
            .collect(),
        ..Default::default()
    }
}

/// A test vehicle: 100 t, ρ = 1.1, 50 m, no running resistance unless given, a diesel of
/// 2 MW on an electric bus so that the power limit is `power_kw` at the wheel.
pub fn test_vehicle(davis: (f64, f64, f64), force_kn: f64, power_kw: f64, extra: &str) -> Vehicle {
    let text = format!(
        r#"
id = "test"
name = "test vehicle"
[mass]
service_mass_kg = 100000
rotating_mass_factor = 1.1
[dimensions]
length_m = 50
axles = 8
driven_axles = 8
seats = 100
[resistance]
davis_a_n = {a}
davis_b_n_per_mps = {b}
davis_c_n_per_mps2 = {c}
[traction]
max_force_kn = {force_kn}
max_power_kw = {power_kw}
[braking]
service_deceleration_mps2 = 0.5
dynamic_max_force_kn = 150
dynamic_max_power_kw = 1500
[performance]
max_speed_kmh = 200
[power]
strategy = "primary_only"
[power.propulsion]
efficiency = 0.9
regeneration_efficiency = 0.8
mass_kg = 1000
volume_m3 = 1
[power.auxiliaries]
power_kw = 0
[power.diesel]
max_power_kw = {diesel_kw}
efficiency_curve = [[0.0, 0.4], [1.0, 0.4]]
idle_fuel_kw = 0
fuel_kwh_per_l = 9.8
mass_kg = 1000
volume_m3 = 1
{extra}
"#,
        a = davis.0,
        b = davis.1,
        c = davis.2,
        // An engine beyond the wheel's power, so that `power_kw` at the wheel is reachable
        // (within the engine's admissible 1 GW; "far away" stays far away at 0.9 GW).
        diesel_kw = (2.0 * power_kw).clamp(100_000.0, 1.0e6),
        power_kw = power_kw.min(0.9e6),
    );
    Vehicle::from_toml(&text, "test vehicle").expect("test vehicle is valid")
}

pub fn run(track: &Track, vehicle: &Vehicle, strategy: Strategy, dt: f64) -> RunResult {
    let r =
        ddm::simulate(track, vehicle, strategy, &SimOptions { dt_s: dt, ..Default::default() }).expect("run succeeds");
    check_invariants(track, vehicle, &r);
    r
}

/// What every run must satisfy: the energy books close to 0.1 %, stops on the station point,
/// the speed limit under the whole train never exceeded by more than 0.5 km/h (along the line,
/// across section starts).
pub fn check_invariants(track: &Track, vehicle: &Vehicle, r: &RunResult) {
    let imbalance = r.books.relative_imbalance();
    assert!(imbalance.abs() < 1e-3, "energy books do not close: relative error {imbalance:e}");
    // Per step too: the absolute imbalance summed over steps.
    assert!(
        r.books.abs_imbalance_j <= 1e-6 * r.books.inputs_j().max(1.0),
        "step books do not close: Σ|imbalance| = {} J",
        r.books.abs_imbalance_j
    );
    let Some(s) = &r.series else { return };
    let mut start = 0.0;
    for (k, sec) in track.sections.iter().enumerate() {
        let end = start + sec.length_m();
        let last = (0..s.len()).filter(|&i| s.section[i] as usize == k).map(|i| s.s_m[i]).fold(f64::MIN, f64::max);
        assert!((last - end).abs() < 1.0, "section {k}: stopped at {last:.2} m, station at {end:.2} m");
        start = end;
    }
    // The limit under the whole train, computed from the track itself, line-continuously: a
    // train leaving a station still has its tail on the section it came from.
    let mut subs: Vec<(f64, f64, f64)> = Vec::new(); // (from, to, limit km/h) along the line
    let mut x = 0.0;
    for sec in &track.sections {
        for sub in &sec.subsections {
            subs.push((x, x + sub.length_m, sub.max_speed_kmh));
            x += sub.length_m;
        }
    }
    for i in 0..s.len() {
        let head = s.s_m[i];
        let tail = head - vehicle.length_m;
        let mut limit = vehicle.max_speed_mps * 3.6;
        for &(a, b, l) in &subs {
            if b > tail && a < head.max(1e-9) {
                limit = limit.min(l);
            }
        }
        let v = s.v_mps[i] * 3.6;
        assert!(v <= limit + 0.5, "row {i}: {v:.2} km/h above the limit {limit:.1} km/h at {:.1} m", s.s_m[i]);
    }
}
