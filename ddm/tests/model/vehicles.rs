//! The vehicle library: every file loads, every value names its source, limits are enforced.

use crate::common::*;

fn leaf_keys(prefix: &str, v: &toml::Value, out: &mut Vec<String>) {
    if let toml::Value::Table(t) = v {
        for (k, x) in t {
            if prefix.is_empty() && k == "sources" {
                continue;
            }
            let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
            match x {
                toml::Value::Table(_) => leaf_keys(&key, x, out),
                // An array of tables (`[[carriage]]`): each one's keys, sourced under the
                // array's name (`carriage.mass_kg`).
                toml::Value::Array(a) if a.iter().all(toml::Value::is_table) && !a.is_empty() => {
                    for t in a {
                        leaf_keys(&key, t, out);
                    }
                }
                _ => out.push(key),
            }
        }
    }
}

fn vehicle_files() -> Vec<std::path::PathBuf> {
    let mut files: Vec<_> = std::fs::read_dir(root().join("config/vehicles"))
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}

#[test]
fn every_vehicle_value_names_its_source() {
    let files = vehicle_files();
    assert!(files.len() >= 6, "the library has {} vehicles", files.len());
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        let doc: toml::Value = toml::from_str(&text).unwrap();
        let sources = doc.get("sources").and_then(|s| s.as_table()).cloned().unwrap_or_default();
        let mut keys = Vec::new();
        leaf_keys("", &doc, &mut keys);
        for k in keys.iter().filter(|k| *k != "id" && *k != "name" && !k.ends_with(".enabled")) {
            let s = sources.get(k).and_then(|s| s.as_str()).unwrap_or("");
            assert!(
                s.starts_with("[S]") || s.starts_with("[E]") || s == "—",
                "{}: {k} has no source ([S] …, [E] … or — for a choice)",
                f.display()
            );
        }
        ddm::Vehicle::load(&f).unwrap_or_else(|e| panic!("{e}"));
    }
}

#[test]
fn a_heavy_propulsion_unit_is_refused_naming_module_limit_and_value() {
    let text = std::fs::read_to_string(root().join("config/vehicles/vt612.toml")).unwrap();
    let heavy = text.replace("mass_kg = 1600.0", "mass_kg = 5600.0");
    assert_ne!(heavy, text);
    let e = ddm::Vehicle::from_toml(&heavy, "heavy.toml").unwrap_err();
    let msg = e.to_string();
    for f in [
        "heavy.toml",
        "propulsion unit",
        "mass 5600 kg",
        "pu_mass_limit_kg = 5000 kg",
        "energy system besides: 3000 kg",
    ] {
        assert!(msg.contains(f), "{msg:?} lacks {f:?}");
    }
}

#[test]
fn a_fuel_cell_without_storage_is_a_configuration_error() {
    let text = std::fs::read_to_string(root().join("config/vehicles/mireo-plus-h.toml")).unwrap();
    let no_storage = text.replace("[power.battery]\nenabled = true", "[power.battery]\nenabled = false");
    assert_ne!(no_storage, text, "the fixture must switch the battery off");
    let e = ddm::Vehicle::from_toml(&no_storage, "fc.toml").unwrap_err().to_string();
    assert!(e.contains("fuel_cell") && e.contains("needs an electrical energy storage"), "{e}");
}

#[test]
fn a_volume_over_budget_is_refused() {
    let text = std::fs::read_to_string(root().join("config/vehicles/vt612.toml")).unwrap();
    let tight = text.replace("pu_mass_limit_kg = 5000.0", "pu_mass_limit_kg = 5000.0\nvolume_budget_m3 = 2.0");
    let e = ddm::Vehicle::from_toml(&tight, "tight.toml").unwrap_err().to_string();
    assert!(e.contains("volume 4.60 m³ exceeds volume_budget_m3 = 2.00 m³"), "{e}");
}

#[test]
fn every_vehicle_drives_the_validation_track() {
    let t = ulm_track();
    for f in vehicle_files() {
        let v = ddm::Vehicle::load(&f).unwrap();
        match ddm::simulate(&t, &v, ddm::Strategy::MinimumTime, &Default::default()) {
            Ok(r) => check_invariants(&t, &v, &r),
            // An EMU has no energy on board: past the wire at Neu-Ulm it must say so, and where.
            Err(ddm::RunError::EnergyExhausted { section, offset_m, .. }) if v.id == "mireo-emu" => {
                assert_eq!((section, offset_m), (1, 0.0), "the EMU stops where the wire ends");
            }
            // A third-rail unit has no pantograph: Ulm's overhead line does not feed it.
            Err(ddm::RunError::EnergyExhausted { section, offset_m, .. }) if v.id == "s-bahn-481" => {
                assert_eq!((section, offset_m), (0, 0.0), "the third-rail unit cannot start under a wire");
            }
            Err(e) => panic!("{}: {e}", f.display()),
        }
    }
}

/// Values that used to panic (`f64::clamp` with min > max or NaN) or gave absurd results that
/// "closed" (negative fuel, negative auxiliaries): each is refused when the vehicle is read,
/// naming the key, the value and the admissible range. (file, the line as in the file, its
/// replacement, the key the error must name.)
#[test]
fn values_outside_their_range_are_refused_when_read_never_a_panic() {
    let cases = [
        ("vt612.toml", "max_power_kw = 1120.0", "max_power_kw = -1.0", "max_power_kw = -1"),
        ("vt612.toml", "max_power_kw = 1120.0", "max_power_kw = nan", "max_power_kw = NaN"),
        ("vt612.toml", "fuel_kwh_per_l = 9.8", "fuel_kwh_per_l = -9.8", "fuel_kwh_per_l = -9.8"),
        ("vt612.toml", "fuel_kwh_per_l = 9.8", "fuel_kwh_per_l = 0.0", "fuel_kwh_per_l = 0"),
        ("vt612.toml", "fuel_kwh_per_l = 9.8", "fuel_kwh_per_l = 1e-300", "fuel_kwh_per_l = 1e-300"),
        ("vt612.toml", "power_kw = 138.0", "power_kw = -138.0", "power_kw = -138"),
        ("vt612.toml", "idle_fuel_kw = 15.0", "idle_fuel_kw = -15.0", "idle_fuel_kw = -15"),
        ("vt612.toml", "idle_fuel_kw = 15.0", "idle_fuel_kw = nan", "idle_fuel_kw = NaN"),
        ("vt612-hybrid.toml", "capacity_kwh = 150.0", "capacity_kwh = -1.0", "capacity_kwh = -1"),
        ("vt612-hybrid.toml", "capacity_kwh = 150.0", "capacity_kwh = 1e308", "capacity_kwh = 1e308"),
        ("vt612-hybrid.toml", "max_discharge_c_rate = 4.0", "max_discharge_c_rate = -2.0", "max_discharge_c_rate = -2"),
        ("vt612-hybrid.toml", "soc_target = 0.6", "soc_target = -1.0", "soc_target = -1"),
        ("vt612-hybrid.toml", "soc_target = 0.6", "soc_target = 2.0", "soc_target = 2"),
        ("vt612-hybrid.toml", "soc_target = 0.6", "soc_target = nan", "soc_target = NaN"),
        ("flirt-akku.toml", "max_power_kw = 2000.0", "max_power_kw = -1.0", "max_power_kw = -1"),
        // A NaN limit would never bind: the check off (issue 20, item 6).
        ("vt612.toml", "pu_mass_limit_kg = 5000.0", "pu_mass_limit_kg = nan", "pu_mass_limit_kg = NaN"),
        ("vt612.toml", "pu_mass_limit_kg = 5000.0", "pu_mass_limit_kg = -1.0", "pu_mass_limit_kg = -1"),
        ("mireo-plus-h.toml", "ramp_kw_per_s = 20.0", "ramp_kw_per_s = -20.0", "ramp_kw_per_s = -20"),
        (
            "mireo-plus-h.toml",
            "hydrogen_kwh_per_kg = 33.33",
            "hydrogen_kwh_per_kg = -33.3",
            "hydrogen_kwh_per_kg = -33.3",
        ),
    ];
    for (file, line, replacement, names) in cases {
        let path = root().join("config/vehicles").join(file);
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.contains(line), "{file} has no line {line:?}");
        // In [power.*] only: the same key may stand under [traction] too.
        let power = text.find("[power").unwrap();
        let (head, tail) = text.split_at(power);
        let changed = format!("{head}{}", tail.replacen(line, replacement, 1));
        let result = std::panic::catch_unwind(|| ddm::Vehicle::from_toml(&changed, file));
        let Ok(result) = result else { panic!("{file} with {replacement:?}: a panic") };
        let e = result.err().unwrap_or_else(|| panic!("{file} with {replacement:?} was accepted")).to_string();
        assert!(e.contains(names) && e.contains("expected a number in"), "{file} {replacement}: {e}");
    }
}

/// The vehicle's body, resistance, traction and brakes are ranged too (issue 14: a train of
/// 1,000 km, a 100 m/s² service brake and a NaN in the traction curve were accepted; the
/// fuzz suite found a resistance of 1e308 that stalled the train at "resistance inf kN" and
/// a chain efficiency of 1e-300 that burnt 10³⁰⁷ J of fuel).
#[test]
fn body_resistance_traction_and_efficiencies_outside_their_range_are_refused() {
    let cases = [
        ("vt612.toml", "length_m = 51.75", "length_m = 1e6", "dimensions.length_m: = 1000000.0"),
        (
            "vt612.toml",
            "service_deceleration_mps2 = 0.6",
            "service_deceleration_mps2 = 100.0",
            "braking.service_deceleration_mps2: = 100.0",
        ),
        (
            "vt612.toml",
            "[traction]\n",
            "[traction]\ncurve = [[0.0, 100.0], [nan, 50.0]]\n",
            "traction.curve (speed km/h): = NaN",
        ),
        ("vt612.toml", "max_speed_kmh = 120.0", "max_speed_kmh = 1e9", "performance.max_speed_kmh: = 1000000000.0"),
        (
            "vt612-hybrid.toml",
            "chain_efficiency = 0.92",
            "chain_efficiency = 1e-300",
            "chain_efficiency = 1e-300: expected an efficiency in [0.05, 1]",
        ),
        (
            "vt612.toml",
            "efficiency = 0.775",
            "efficiency = 0.001",
            "propulsion.efficiency: = 0.001: expected an efficiency in [0.05, 1]",
        ),
    ];
    for (file, line, replacement, names) in cases {
        let text = std::fs::read_to_string(root().join("config/vehicles").join(file)).unwrap();
        assert!(text.contains(line), "{file} has no line {line:?}");
        let changed = text.replacen(line, replacement, 1);
        let e =
            ddm::Vehicle::from_toml(&changed, file).err().unwrap_or_else(|| panic!("{file} {replacement}: accepted"));
        assert!(e.to_string().contains(names), "{file} {replacement}: {e}");
    }
}

/// `traction.max_power_kw` is the power at the wheel and must be reachable there: the VT612's
/// engines (1120 kW at the shaft) serve the 138 kW of auxiliaries first, and the hydrodynamic
/// transmission passes 77.5 % (issue 10, defect 5: its file stated 868 kW, the wheel never got
/// more than 761 kW).
#[test]
fn the_wheel_power_a_file_states_is_reachable_at_the_wheel() {
    let v = vehicle("vt612");
    let closed_form = (1120.0 - 138.0) * 0.775 * 1e3;
    assert!((v.reachable_wheel_power_w() - closed_form).abs() < 1e-6, "{}", v.reachable_wheel_power_w());
    assert!(v.max_power_w <= closed_form + 1e-6);
    let text = std::fs::read_to_string(root().join("config/vehicles/vt612.toml")).unwrap();
    let e = ddm::Vehicle::from_toml(&text.replace("max_power_kw = 761.05", "max_power_kw = 868.0"), "vt612-868")
        .unwrap_err()
        .to_string();
    assert!(e.contains("traction.max_power_kw") && e.contains("761.0 kW") && e.contains("138.0 kW"), "{e}");
    // A vehicle being sized states its drive's rating instead: its wheel power is the lower
    // of that and the reach (the closed form above), at least 1 kW.
    let rated = |kw: &str| {
        let file: ddm::vehicle::VehicleFile =
            toml::from_str(&text.replace("max_power_kw = 761.05", &format!("max_power_kw = {kw}"))).unwrap();
        ddm::Vehicle::from_file_within_reach(file, "vt612-rated").unwrap()
    };
    assert!((rated("868.0").max_power_w - closed_form).abs() < 1e-6);
    assert_eq!(rated("700.0").max_power_w, 700e3);
    assert_eq!(rated("0.5").max_power_w, 1e3);
    // Every vehicle of the library states a wheel power it can reach.
    for f in vehicle_files() {
        let v = ddm::Vehicle::load(&f).unwrap();
        assert!(v.max_power_w <= v.reachable_wheel_power_w() * (1.0 + 1e-6) + 1.0, "{}", f.display());
    }
}

/// The third rail, exercised (issue 10, item 12): on a line with a conductor rail the S-Bahn
/// unit takes every joule from it and gives its braking energy back to it; the books close
/// through the shoes' efficiency; an overhead line does not feed it.
#[test]
fn a_third_rail_unit_runs_on_the_conductor_rail_and_only_there() {
    let v = vehicle("s-bahn-481");
    let rail = |supply| {
        let mut s = sub(2500.0, 0.0, 100.0);
        s.supply_type = supply;
        s
    };
    let t = track(vec![vec![rail(ddm::track::SupplyType::ThirdRail)], vec![rail(ddm::track::SupplyType::ThirdRail)]]);
    let r = run(&t, &v, ddm::Strategy::MinimumTime, 1.0);
    let b = &r.books;
    assert_eq!(b.fuel_j, 0.0);
    assert!(b.shortfall_j == 0.0 && b.external_in_j > 0.0 && b.external_out_j > 0.0, "{b:?}");
    // What came off the rail, through the shoes (0.97), fed the traction drive's DC link and
    // the auxiliaries; what went back was the recuperated energy through the shoes (the rail
    // takes it all: nothing reaches the braking resistor, the backup brake is friction alone).
    let eta = 0.97;
    let into_link = b.external_in_j * eta - b.external_out_j / eta;
    let used = b.pu_bus_in_j - b.pu_bus_out_j + b.auxiliaries_j;
    assert!((into_link - used).abs() <= 1e-6 * used, "rail {into_link} J, link {used} J");
    assert!(r.running_time_s() < 2.0 * 2500.0 / (60.0 / 3.6), "an S-Bahn pace");
    // Under an overhead line it cannot start.
    let wire = track(vec![vec![rail(ddm::track::SupplyType::Overhead)]]);
    let e = ddm::simulate(&wire, &v, ddm::Strategy::MinimumTime, &Default::default()).unwrap_err();
    assert!(matches!(e, ddm::RunError::EnergyExhausted { section: 0, .. }), "{e}");
}

/// The railway-carriage model (issue 10, item 11): a locomotive with towed coaches is one
/// train whose mass, inertia, length, axles, seats, resistance and brakes add up, with the
/// locomotive's adhesion alone; on a long climb it settles at the speed where its wheel power
/// meets the summed resistance, P / v = A + C·v² + M·g·sin α (a closed form).
#[test]
fn a_locomotive_hauled_train_adds_up_and_climbs_at_its_balancing_speed() {
    let v = vehicle("br218-n-wagen");
    let g = 9.80665;
    let (loco, coach, n) = (78_500.0, 31_000.0, 4.0);
    let mass = loco + n * coach;
    assert_eq!(v.mass_kg, mass);
    assert!((v.inertial_mass_kg() - (loco * 1.15 + n * coach * 1.04)).abs() < 1e-6);
    assert!((v.length_m - (16.4 + n * 26.4)).abs() < 1e-9);
    assert_eq!((v.axles, v.driven_axles, v.seats), (4 + 4 * 4, 4, 4 * 96));
    assert_eq!(v.adhesive_mass_kg, loco, "only the locomotive's axles are driven");
    let (a, c) = (0.0024 * g * mass, 0.5 * 1.225 * (5.0 + n * 1.45));
    assert!((v.resistance.total(0.0) - a).abs() < 1e-6 && (v.resistance.total(10.0) - a - 100.0 * c).abs() < 1e-6);
    // The coaches' brakes add to the locomotive's (the adhesion of its 78.5 t at standstill).
    let loco_brake = ddm::physics::adhesion_coefficient(0.0) * loco * g;
    assert!((v.max_brake_force_n - (loco_brake + n * 31_000.0)).abs() < 1e-6);

    // 20 km at +20 ‰, limit 140 km/h: P / v = A + C v² + M g sin α, solved by bisection.
    let t = track(vec![vec![sub(20_000.0, 20.0, 140.0)]]);
    let r = run(&t, &v, ddm::Strategy::MinimumTime, 0.5);
    let grade = mass * g * (0.02f64).atan().sin();
    let (mut lo, mut hi) = (1.0, 60.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if v.max_power_w / mid > a + c * mid * mid + grade { lo = mid } else { hi = mid }
    }
    let balancing = 0.5 * (lo + hi);
    assert!(balancing < 140.0 / 3.6, "the climb, not the limit, sets the speed");
    let s = r.series.as_ref().unwrap();
    let at = (0..s.len()).find(|&i| s.s_m[i] >= 15_000.0).unwrap();
    assert!(
        (s.v_mps[at] / balancing - 1.0).abs() < 0.002,
        "{:.2} km/h at 15 km against {:.2} km/h",
        s.v_mps[at] * 3.6,
        balancing * 3.6
    );
}

/// A recorded run reuses the buffers of the last one dropped on its thread (`spare`); reuse
/// must not change a value. The hybrid records the most module columns of the library.
#[test]
fn a_run_recorded_into_reused_buffers_equals_the_first() {
    let t = ulm_track();
    let v = vehicle("vt612-hybrid");
    let first = run(&t, &v, ddm::Strategy::MinimumTime, 1.0);
    let expected = first.series.clone().expect("recorded");
    drop(first);
    // A shorter run in between leaves its own (shorter) columns behind.
    let short = track(vec![vec![sub(3000.0, 5.0, 100.0)]]);
    drop(run(&short, &v, ddm::Strategy::MinimumTime, 1.0));
    let again = run(&t, &v, ddm::Strategy::MinimumTime, 1.0);
    let s = again.series.as_ref().expect("recorded");
    assert!(s.len() > 1000);
    assert_eq!(s, &expected);
}
