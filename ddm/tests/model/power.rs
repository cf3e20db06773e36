//! Power modules against closed forms, and the energy manager's books.

use ddm::power::*;

use crate::common::*;

fn ctx(dt: f64) -> StepContext {
    StepContext { dt_s: dt, ..Default::default() }
}

#[test]
fn supercapacitor_esr_loss_at_constant_current_is_i_squared_r_t() {
    let f = SupercapFile {
        enabled: true,
        capacitance_f: 50.0,
        voltage_max_v: 800.0,
        voltage_min_v: 300.0,
        voltage_initial_v: 700.0,
        esr_ohm: 0.01,
        r_iso_ohm: 1e15,
        max_current_a: 500.0,
        dcdc_efficiency: 1.0,
        mass_kg: 100.0,
        volume_m3: 0.1,
    };
    let mut sc = Supercapacitor::new(&f);
    let (i, r, dt, steps) = (200.0, 0.01, 0.01, 1000);
    let mut loss = 0.0;
    for _ in 0..steps {
        let v = sc.state.voltage_v;
        let flow = sc.apply(v * i - i * i * r, &ctx(dt));
        assert!((sc.state.current_a - i).abs() < 1e-6, "current {}", sc.state.current_a);
        loss += flow.loss_w * dt;
    }
    let t = dt * steps as f64;
    assert!((loss - i * i * r * t).abs() < 1e-6 * i * i * r * t, "ESR loss {loss} J, i²Rt = {} J", i * i * r * t);
    // Constant current: dV/dt = −i/C.
    let expected_v = 700.0 - i * t / 50.0;
    assert!(
        (sc.state.voltage_v - expected_v).abs() < 1e-3 * expected_v,
        "V = {}, expected {expected_v}",
        sc.state.voltage_v
    );
}

#[test]
fn supercapacitor_self_discharges_through_r_iso() {
    // Idle: dV/dt = −V/(R·C): V(t) = V0·exp(−t/(R·C)).
    let f = SupercapFile {
        enabled: true,
        capacitance_f: 100.0,
        voltage_max_v: 800.0,
        voltage_min_v: 100.0,
        voltage_initial_v: 800.0,
        esr_ohm: 0.01,
        r_iso_ohm: 50.0,
        max_current_a: 500.0,
        dcdc_efficiency: 0.97,
        mass_kg: 100.0,
        volume_m3: 0.1,
    };
    let mut sc = Supercapacitor::new(&f);
    for _ in 0..5000 {
        sc.apply(0.0, &ctx(1.0));
    }
    let expected = 800.0 * (-5000.0f64 / (50.0 * 100.0)).exp();
    assert!((sc.state.voltage_v - expected).abs() < 2e-3 * expected, "V = {}, expected {expected}", sc.state.voltage_v);
}

#[test]
fn flywheel_spins_down_exponentially() {
    // P = k·ω² ⇒ I·ω·dω/dt = −k·ω² ⇒ ω(t) = ω0·exp(−k·t/I).
    let f = FlywheelFile {
        enabled: true,
        inertia_kg_m2: 10.0,
        speed_max_rpm: 20000.0,
        speed_min_rpm: 5000.0,
        speed_initial_rpm: 20000.0,
        spin_loss_w_per_rad2_s2: 0.01,
        max_power_kw: 300.0,
        efficiency: 0.95,
        mass_kg: 500.0,
        volume_m3: 0.3,
    };
    let mut fw = Flywheel::new(&f);
    let w0 = 20000.0 * std::f64::consts::PI / 30.0;
    let mut spin_loss = 0.0;
    for _ in 0..6000 {
        spin_loss += fw.apply(0.0, &ctx(0.1)).loss_w * 0.1;
    }
    let expected = w0 * (-0.01 * 600.0 / 10.0f64).exp();
    assert!(
        (fw.state.speed_rad_s - expected).abs() < 1e-3 * expected,
        "ω = {}, expected {expected}",
        fw.state.speed_rad_s
    );
    let lost = 0.5 * 10.0 * (w0 * w0 - fw.state.speed_rad_s.powi(2));
    assert!((spin_loss - lost).abs() < 1e-9 * lost, "losses {spin_loss} J against the energy drop {lost} J");
}

fn battery_file() -> BatteryFile {
    BatteryFile {
        enabled: true,
        capacity_kwh: 100.0,
        soc_min: 0.2,
        soc_max: 0.9,
        soc_initial: 0.6,
        max_discharge_c_rate: 3.0,
        max_charge_c_rate: 2.0,
        efficiency_curve: vec![[0.0, 0.995], [1.0, 0.978], [2.0, 0.95], [3.0, 0.92]],
        dcdc_efficiency: 0.98,
        mass_kg: 1000.0,
        volume_m3: 1.0,
    }
}

#[test]
fn battery_soc_is_the_integral_of_its_cell_power() {
    let mut b = Battery::new(&battery_file());
    let cap = 100.0 * 3.6e6;
    let mut integral = 0.0;
    for k in 0..600 {
        let request = 150e3 * ((k as f64) / 37.0).sin();
        let l = b.limits(&ctx(1.0));
        let p = request.clamp(-l.max_in_w, l.max_out_w);
        let flow = b.apply(p, &ctx(1.0));
        integral += b.state.cell_w;
        // Discharging, the cells give more than the bus gets; charging, less.
        assert!(flow.loss_w >= 0.0);
        assert!((b.state.cell_w - (flow.bus_w + flow.loss_w)).abs() < 1e-9);
    }
    let expected = 0.6 - integral / cap;
    assert!((b.state.soc - expected).abs() < 1e-12, "SOC {} against ∫P = {expected}", b.state.soc);
}

#[test]
fn battery_limits_keep_the_soc_window_and_c_rate() {
    let mut b = Battery::new(&battery_file());
    for _ in 0..4000 {
        let l = b.limits(&ctx(1.0));
        assert!(l.max_out_w <= 300e3 + 1e-6);
        b.apply(l.max_out_w, &ctx(1.0));
        assert!(b.state.soc >= 0.2 - 1e-9, "SOC {}", b.state.soc);
    }
    assert!((b.state.soc - 0.2).abs() < 1e-6);
    for _ in 0..4000 {
        let l = b.limits(&ctx(1.0));
        assert!(l.max_in_w <= 200e3 / (0.95 * 0.98) + 1.0);
        b.apply(-l.max_in_w, &ctx(1.0));
        assert!(b.state.soc <= 0.9 + 1e-9, "SOC {}", b.state.soc);
    }
}

#[test]
fn diesel_fuel_follows_the_load_curve_with_idle_and_start_stop() {
    let f = DieselFile {
        enabled: true,
        max_power_kw: 1000.0,
        efficiency_curve: vec![[0.1, 0.30], [0.5, 0.40], [1.0, 0.42]],
        chain_efficiency: 0.9,
        idle_fuel_kw: 20.0,
        start_stop: true,
        min_on_time_s: 60.0,
        min_off_time_s: 30.0,
        fuel_kwh_per_l: 9.8,
        mass_kg: 2000.0,
        volume_m3: 2.0,
    };
    let mut d = Diesel::new(&f);
    d.state.time_in_state_s = 0.0; // just started
    // 450 kW at the bus = 500 kW at the shaft of 1111 kW = 45 % load → 38.75 % on the curve.
    let flow = d.apply(450e3, &ctx(1.0));
    assert!((flow.fuel_w - 500e3 / 0.3875).abs() < 1e-6, "{}", flow.fuel_w);
    assert!((flow.loss_w - (flow.fuel_w - 450e3)).abs() < 1e-9);
    // Asked for nothing: it may stop only after its minimum on-time.
    let (mut on_steps, mut fuel) = (0, 0.0);
    for _ in 0..100 {
        let fl = d.apply(0.0, &ctx(1.0));
        if d.state.on {
            on_steps += 1;
            fuel += fl.fuel_w;
        }
    }
    assert_eq!(on_steps, 59, "stays on for the rest of its 60 s minimum on-time");
    assert!((fuel - 59.0 * 20e3).abs() < 1e-6, "idle fuel");
    assert!(!d.state.on);
    // Just stopped: it cannot restart before its minimum off-time.
    let mut d2 = d.clone();
    d2.state.time_in_state_s = 10.0;
    assert_eq!(d2.limits(&ctx(1.0)).max_out_w, 0.0);
    d2.state.time_in_state_s = 30.0;
    assert_eq!(d2.limits(&ctx(1.0)).max_out_w, 1000e3);
}

#[test]
fn fuel_cell_ramps_and_switches_off_below_its_minimum() {
    let f = FuelCellFile {
        enabled: true,
        max_power_kw: 400.0,
        min_power_kw: 40.0,
        ramp_kw_per_s: 20.0,
        efficiency_curve: vec![[0.0, 0.5], [1.0, 0.42]],
        soc_full_power: 0.4,
        soc_off: 0.8,
        hydrogen_kwh_per_kg: 33.33,
        mass_kg: 1000.0,
        volume_m3: 1.0,
    };
    let mut fc = FuelCell::new(&f);
    let mut last = 0.0;
    for _ in 0..10 {
        let p = fc.preview_w(400e3, &fc.limits(&ctx(1.0)), &ctx(1.0));
        fc.apply(400e3, &ctx(1.0));
        assert_eq!(fc.state.power_w, p);
        assert!(fc.state.power_w - last <= 40e3f64.max(20e3) + 1e-9);
        last = fc.state.power_w;
    }
    // A start goes to the minimum, then 20 kW/s.
    assert!((fc.state.power_w - 40e3 - 9.0 * 20e3).abs() < 1e-6, "{}", fc.state.power_w);
    fc.apply(10e3, &ctx(1.0));
    assert_eq!(fc.state.power_w, 0.0, "off below its minimum");
    assert!((fc.setpoint_w(0.4) - 400e3).abs() < 1e-9 && fc.setpoint_w(0.8) == 0.0);
    let h2 = fc.state.hydrogen_used_kg;
    assert!(h2 > 0.0);
}

#[test]
fn the_energy_manager_balances_every_step_of_a_hybrid_run() {
    let t = ulm_track();
    for name in ["vt612-hybrid", "mireo-plus-h", "flirt-akku", "vt642-supercap"] {
        let v = vehicle(name);
        let r = run(&t, &v, ddm::Strategy::MinimumTime, 1.0);
        let b = &r.books;
        assert!(b.relative_imbalance().abs() < 1e-3, "{name}: {}", b.relative_imbalance());
        assert_eq!(b.shortfall_j, 0.0, "{name}: shortfall");
    }
}

#[test]
fn recuperated_braking_feeds_the_auxiliaries_first() {
    // A hybrid with a full battery brakes with 500 kW at the wheel: 500 · 0.85 = 425 kW reach
    // the bus; 138 kW feed the auxiliaries, the rest goes to the braking resistor; the engine
    // gives nothing.
    let text = std::fs::read_to_string(root().join("config/vehicles/vt612-hybrid.toml")).unwrap();
    let full = text.replace("soc_initial = 0.6", "soc_initial = 0.9");
    let v = ddm::Vehicle::from_toml(&full, "full battery").unwrap();
    let mut em = v.architecture.build().unwrap();
    let c = StepContext { dt_s: 1.0, v_mps: 20.0, ..Default::default() };
    em.traction_limit_w(&c);
    let books = em.step(0.0, 500e3, 1e9, &c, false);
    assert!((books.pu_bus_w + 425e3).abs() < 1e-6);
    assert!((books.auxiliaries_w - 138e3).abs() < 1e-6);
    assert!(books.fuel_w <= 15e3, "no more than idle fuel: {}", books.fuel_w);
    assert!((books.backup_brake_w - (425e3 - 138e3)).abs() < 1.0, "braking resistor {}", books.backup_brake_w);
    assert!(books.imbalance_w().abs() < 1e-6);
}

#[test]
fn the_diesel_hybrid_saves_fuel_against_the_diesel_hydraulic_train() {
    let t = ulm_track();
    let base = run(&t, &vehicle("vt612"), ddm::Strategy::MinimumTime, 1.0);
    let hybrid = run(&t, &vehicle("vt612-hybrid"), ddm::Strategy::MinimumTime, 1.0);
    assert!(
        hybrid.diesel_fuel_l < 0.9 * base.diesel_fuel_l,
        "hybrid {} l, diesel {} l",
        hybrid.diesel_fuel_l,
        base.diesel_fuel_l
    );
}

#[test]
fn an_emu_draws_from_the_line_and_feeds_braking_energy_back() {
    let mut subs = vec![sub(8000.0, 0.0, 140.0), sub(4000.0, -5.0, 140.0)];
    for s in &mut subs {
        s.supply_type = ddm::track::SupplyType::Overhead;
    }
    let t = track(vec![subs.clone(), subs]);
    let v = vehicle("mireo-emu");
    let r = run(&t, &v, ddm::Strategy::MinimumTime, 1.0);
    let b = &r.books;
    assert!(b.external_in_j > 0.0 && b.external_out_j > 0.0);
    assert_eq!(r.diesel_fuel_l, 0.0);
    // What goes back into the line is the recuperated braking energy less the auxiliaries
    // and the losses: less than the dynamic braking energy × regeneration efficiency × line efficiency.
    assert!(b.external_out_j < b.dynamic_brake_j * 0.86 * 0.92 + 1.0);
    assert!(b.external_out_j > 0.3 * b.dynamic_brake_j * 0.86 * 0.92);
}

#[test]
fn stationary_charging_refills_the_battery_during_a_dwell() {
    let mut t = ulm_track();
    // Charging at every stop where the train stands.
    for s in &mut t.sections {
        s.stationary_power_supply_kw = Some(1000.0);
    }
    let v = vehicle("flirt-akku");
    let plain = run(&ulm_track(), &v, ddm::Strategy::MinimumTime, 1.0);
    let charged = run(&t, &v, ddm::Strategy::MinimumTime, 1.0);
    let soc_end = |r: &ddm::RunResult| {
        r.series
            .as_ref()
            .unwrap()
            .modules
            .iter()
            .find(|c| c.name == "battery_soc")
            .unwrap()
            .values
            .last()
            .copied()
            .unwrap()
    };
    assert!(soc_end(&charged) > soc_end(&plain) + 0.05, "{} vs {}", soc_end(&charged), soc_end(&plain));
    let charging = charged.modules.iter().find(|(k, _)| *k == ModuleKind::StationaryCharging).unwrap().1;
    assert!(charging.delivered_j > 0.0);
}

#[test]
fn merged_steady_steps_switch_the_sources_when_single_steps_do() {
    // A steady demand for 25 minutes, split in steps of 1 s, and again in steps as long as
    // `EnergyManager::steady_steps` allows (up to 10 s): the engine or fuel cell must start and
    // stop at the same moments, as no merged step may reach across a decision, and the fuel
    // agree to a tenth of the model's 0.23 % against the independent reference. Low demands
    // let a charge-sustaining engine cycle on its SOC thresholds and timers; high ones run
    // the sources near their limits.
    let (mut merged_steps, mut single_steps, mut switched) = (0, 0, 0);
    for name in ["vt612-hybrid", "vt642-supercap", "mireo-plus-h", "flirt-akku"] {
        let v = vehicle(name);
        // Traction and braking at the wheel, kW (a brake recuperates all it can).
        for (traction_kw, brake_kw) in
            [(0.0, 0.0), (40.0, 0.0), (120.0, 0.0), (300.0, 0.0), (600.0, 0.0), (0.0, 120.0), (0.0, 160.0)]
        {
            let (wheel, brake): (f64, f64) = (traction_kw * 1e3, brake_kw * 1e3);
            let ctx = |dt: f64| StepContext { dt_s: dt, v_mps: 20.0, ..Default::default() };
            let switches = |em: &mut EnergyManager, times: &[f64]| {
                let columns = em.take_history();
                let on = columns.iter().find(|c| c.name == "diesel_on" || c.name == "fuel_cell_power_kw");
                on.map(|c| {
                    c.values
                        .windows(2)
                        .zip(&times[1..])
                        .filter(|(w, _)| (w[0] > 0.0) != (w[1] > 0.0))
                        .map(|(_, &t)| t)
                        .collect::<Vec<f64>>()
                })
            };
            let run = |merge: bool| {
                let mut em = v.architecture.build().unwrap();
                em.record_all();
                let (mut t, mut times, mut fuel, mut last_limit) = (0.0f64, vec![0.0], 0.0, f64::INFINITY);
                while t < 1500.0 {
                    let most = (1500.0 - t).min(10.0) as usize;
                    let n = if merge { em.steady_steps(&ctx(1.0), most, (wheel.min(last_limit), brake)) } else { 1 };
                    let c = ctx(n as f64);
                    let limit = em.traction_limit_w(&c);
                    last_limit = limit;
                    let books = em.step(wheel.min(limit), brake, f64::INFINITY, &c, true);
                    fuel += books.fuel_w * c.dt_s;
                    t += c.dt_s;
                    times.push(t);
                }
                let on = switches(&mut em, &times);
                (on, fuel, times.len() - 1)
            };
            let (single, merged) = (run(false), run(true));
            assert_eq!(merged.0, single.0, "{name} at {traction_kw} / {brake_kw} kW: when the source switches");
            assert!(
                (merged.1 - single.1).abs() <= 0.023e-2 * single.1,
                "{name} at {traction_kw} / {brake_kw} kW: fuel {} J merged, {} J in steps of 1 s",
                merged.1,
                single.1
            );
            merged_steps += merged.2;
            single_steps += single.2;
            switched += single.0.map_or(0, |s| s.len());
        }
    }
    assert!(merged_steps * 3 < single_steps, "{merged_steps} merged steps against {single_steps}");
    assert!(switched >= 10, "the sources switched {switched} times");
}

#[test]
fn a_charge_sustaining_engine_recharges_the_buffer_in_proportion_to_its_window() {
    // The request is p = demand + (target − SOC)·E/τ, with E the energy a whole unit of SOC
    // stands for: a supercapacitor's window ½·C·(V_max² − V_min²). Its stored energy counts
    // also below V_min, so stored/SOC is not E (at SOC 0 it is nothing: an empty buffer was
    // never recharged). The engine neither stops nor runs at its limit here, so the buffer
    // takes exactly the rest.
    let text = std::fs::read_to_string(root().join("config/vehicles/vt642-supercap.toml")).unwrap();
    let (c, v_max, v_min, target, tau) = (52.0, 750.0f64, 375.0f64, 0.4, 60.0);
    for (v0, soc) in [(375.0f64, 0.0), (600.0, (600.0f64.powi(2) - v_min * v_min) / (v_max * v_max - v_min * v_min))] {
        // (The wheel rated below what the engine alone reaches, as the empty buffer adds nothing.)
        let text = text
            .replace("voltage_initial_v = 600.0", &format!("voltage_initial_v = {v0:.1}"))
            .replace("\nmax_power_kw = 520", "\nmax_power_kw = 380");
        let vehicle = ddm::Vehicle::from_toml(&text, "vt642-supercap").unwrap();
        let mut em = vehicle.architecture.build().unwrap();
        em.record_all();
        let ctx = StepContext { dt_s: 1.0, v_mps: 20.0, ..Default::default() };
        em.traction_limit_w(&ctx);
        em.step(0.0, 0.0, f64::INFINITY, &ctx, true);
        let columns = em.take_history();
        let bus_w = 1e3 * columns.iter().find(|c| c.name == "supercapacitor_power_kw").unwrap().values[1];
        let expected = -(target - soc) * 0.5 * c * (v_max * v_max - v_min * v_min) / tau;
        assert!(
            (bus_w - expected).abs() < 1e-9 * expected.abs(),
            "at {v0} V: the buffer takes {bus_w} W, expected {expected} W"
        );
    }
}

#[test]
fn a_step_longer_than_the_nominal_one_keeps_the_battery_in_its_window() {
    // The property test's minimal failing input (found at the 2 s step): a FLIRT Akku,
    // charged from the wire, stops in a 40 km/h zone. The step onto the
    // station point lasts 2·d/v, up to twice the nominal step: fed limits worked out for the
    // nominal step, the battery took more than its room and ended at SOC 0.95038 > 0.95.
    let text = std::fs::read_to_string(root().join("config/vehicles/flirt-akku.toml")).unwrap();
    let mut file: ddm::vehicle::VehicleFile = toml::from_str(&text).unwrap();
    let reachable_kw = Architecture::new(file.power.clone()).unwrap().reachable_wheel_power_w() / 1e3;
    file.traction.max_power_kw = file.traction.max_power_kw.min(reachable_kw);
    let v = ddm::Vehicle::from_file(file, "flirt-akku").unwrap();
    let wired = |mut s: ddm::track::Subsection| {
        s.supply_type = ddm::track::SupplyType::Overhead;
        s
    };
    let t = track(vec![
        vec![wired(sub(300.0, 0.0, 74.18813762283747)), sub(3904.722577971089, 0.0, 156.74588052984578), {
            let mut s = sub(1741.7576427950796, 3.229947291455923, 40.0);
            s.altitude_difference_m = 5.62578538071862;
            s
        }],
        vec![wired(sub(1178.4679500358936, 0.0, 97.56167694917623))],
    ]);
    let r = ddm::simulate(&t, &v, ddm::Strategy::MinimumTime, &Default::default()).unwrap();
    let soc_max = v.architecture.file.battery.as_ref().unwrap().soc_max;
    let series = r.series.as_ref().unwrap();
    let soc = &series.modules.iter().find(|c| c.name == "battery_soc").unwrap().values;
    let highest = soc.iter().copied().fold(f64::MIN, f64::max);
    assert!(highest <= soc_max + 1e-9, "battery SOC {highest} above its window's {soc_max}");
}
