//! Property tests: random tracks and architectures; the books close, SOC stays in its window,
//! the fuel cell's ramp holds, no module exceeds its limits.

use proptest::prelude::*;

use crate::common::*;

fn architectures() -> Vec<(String, String)> {
    let read = |n: &str| std::fs::read_to_string(root().join(format!("config/vehicles/{n}.toml"))).unwrap();
    let supercap = read("vt642-supercap");
    let flywheel = supercap
        .replace("[power.supercapacitor]\nenabled = true", "[power.supercapacitor]\nenabled = false")
        .replace("[power.flywheel]\nenabled = false", "[power.flywheel]\nenabled = true");
    vec![
        ("vt612".into(), read("vt612")),
        ("vt612-hybrid".into(), read("vt612-hybrid")),
        ("mireo-plus-h".into(), read("mireo-plus-h")),
        ("flirt-akku".into(), read("flirt-akku")),
        ("vt642-supercap".into(), supercap),
        ("vt642-flywheel".into(), flywheel),
    ]
}

prop_compose! {
    fn subsection()(len in 300.0f64..4000.0, permille in -15.0f64..15.0, kmh in 40.0f64..160.0, wire in 0u8..3) -> ddm::track::Subsection {
        let mut s = sub(len, permille, kmh);
        if wire == 2 {
            s.supply_type = ddm::track::SupplyType::Overhead;
        }
        s
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn random_tracks_and_architectures_keep_every_invariant(
        sections in prop::collection::vec(prop::collection::vec(subsection(), 1..4), 1..4),
        arch in 0usize..6,
        strategy in 0usize..3,
        scale in 0.7f64..1.5,
    ) {
        let (name, text) = &architectures()[arch];
        // Resize the storages: a random sizing as the optimiser would propose.
        let text = text
            .replace("capacity_kwh = 150.0", &format!("capacity_kwh = {:.1}", 150.0 * scale))
            .replace("capacity_kwh = 250.0", &format!("capacity_kwh = {:.1}", 250.0 * scale));
        // A resized storage changes the power the wheel can reach: restate it, as the design
        // framework does.
        let mut file: ddm::vehicle::VehicleFile = toml::from_str(&text).unwrap();
        let reachable_kw = ddm::power::Architecture::new(file.power.clone()).unwrap().reachable_wheel_power_w() / 1e3;
        file.traction.max_power_kw = file.traction.max_power_kw.min(reachable_kw);
        let v = ddm::Vehicle::from_file(file, name).unwrap();
        let t = track(sections);
        let strategy = [ddm::Strategy::MinimumTime, ddm::Strategy::ConstantSpeed, ddm::Strategy::CoastCruise][strategy];
        let mut t = t;
        if strategy.is_timed() {
            for s in &mut t.sections {
                s.track_time_s = Some(s.length_m() / 15.0 + 40.0);
            }
        }
        let r = match ddm::simulate(&t, &v, strategy, &Default::default()) {
            Ok(r) => r,
            // A battery train may run empty on a long unwired track: an error, never a panic.
            Err(ddm::RunError::EnergyExhausted { .. }) if name == "flirt-akku" => return Ok(()),
            Err(e) => panic!("{name}: {e}"),
        };
        check_invariants(&t, &v, &r);
        let s = r.series.as_ref().unwrap();
        let col = |n: &str| s.modules.iter().find(|c| c.name == n).map(|c| c.values.clone());
        if let Some(soc) = col("battery_soc") {
            let f = v.architecture.file.battery.as_ref().unwrap();
            for x in &soc {
                prop_assert!(*x >= f.soc_min - 1e-9 && *x <= f.soc_max + 1e-9, "battery SOC {x}");
            }
            let c = col("battery_c_rate").unwrap();
            for x in &c {
                prop_assert!(*x <= f.max_discharge_c_rate * (1.0 + 1e-6) && *x >= -f.max_charge_c_rate * (1.0 + 1e-6), "C-rate {x}");
            }
        }
        if let Some(p) = col("fuel_cell_power_kw") {
            let f = v.architecture.file.fuel_cell.as_ref().unwrap();
            for w in p.windows(2).enumerate() {
                let (i, w) = w;
                let dt = s.t_s[i + 1] - s.t_s[i];
                prop_assert!(w[1] <= f.max_power_kw + 1e-9);
                if w[0] > 0.0 && w[1] > 0.0 {
                    prop_assert!((w[1] - w[0]).abs() <= f.ramp_kw_per_s * dt + 1e-6, "ramp {} kW in {dt} s", w[1] - w[0]);
                }
                if w[1] > 0.0 {
                    prop_assert!(w[1] >= f.min_power_kw - 1e-9);
                }
            }
        }
        if let Some(vs) = col("supercapacitor_voltage_v") {
            let f = v.architecture.file.supercapacitor.as_ref().unwrap();
            for x in &vs {
                // Self-discharge through R_ISO cannot be stopped: a hair below V_min is allowed.
                prop_assert!(*x >= f.voltage_min_v * (1.0 - 1e-3) && *x <= f.voltage_max_v + 1e-6, "voltage {x}");
            }
        }
        if let Some(rpm) = col("flywheel_speed_rpm") {
            let f = v.architecture.file.flywheel.as_ref().unwrap();
            for x in &rpm {
                prop_assert!(*x <= f.speed_max_rpm + 1e-6, "speed {x}");
            }
        }
        if let Some(p) = col("diesel_power_kw") {
            let f = v.architecture.file.diesel.as_ref().unwrap();
            for x in &p {
                prop_assert!(*x >= 0.0 && *x <= f.max_power_kw + 1e-9);
            }
        }
    }
}
