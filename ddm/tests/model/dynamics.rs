//! The equation of motion against closed forms.

use ddm::Strategy;
use ddm::envelope::Envelope;
use ddm::profile::SectionProfile;

use crate::common::*;

#[test]
fn constant_force_on_level_track_follows_the_closed_form() {
    // No resistance, a constant 100 kN (power limit far away): a = F / (M·ρ), v = a·t, s = ½·a·t².
    let v = test_vehicle((0.0, 0.0, 0.0), 100.0, 1.0e6, "");
    let t = track(vec![vec![sub(20_000.0, 0.0, 200.0)]]);
    let r = run(&t, &v, Strategy::MinimumTime, 1.0);
    let s = r.series.as_ref().unwrap();
    let a = 100e3 / (100e3 * 1.1);
    let mut checked = 0;
    for i in 1..s.len() {
        if s.state[i] != ddm::DrivingState::Accelerate {
            break;
        }
        let time = s.t_s[i];
        assert!((s.v_mps[i] - a * time).abs() < 1e-9 * a * time, "v at {time} s");
        assert!((s.s_m[i] - 0.5 * a * time * time).abs() < 1e-9 * a * time * time, "s at {time} s");
        checked += 1;
    }
    assert!(checked > 30, "only {checked} accelerating steps checked");
}

#[test]
fn coasting_deceleration_follows_the_davis_law() {
    // dv/dt = −(A + C·v²)/(M·ρ) has v(t) = √(A/C)·tan(atan(v0·√(C/A)) − t·√(A·C)/(M·ρ)).
    let (a, c) = (3000.0, 6.0);
    let v = test_vehicle((a, 0.0, c), 100.0, 1.0e6, "");
    let t = track(vec![vec![sub(50_000.0, 0.0, 200.0)]]);
    let profile = SectionProfile::new(&t.sections[0], v.length_m);
    let envelope = Envelope::build(&profile, &v, f64::INFINITY, 2.0, ddm::envelope::BrakeRule::Service).unwrap();
    let adc = ddm::driver::Adc {
        vehicle: &v,
        profile: &profile,
        envelope: &envelope,
        params: ddm::driver::DriveParams { cruise_mps: f64::INFINITY, traction_share: 1.0 },
    };
    let mr = v.inertial_mass_kg();
    let v0 = 40.0;
    let (mut s, mut speed) = (1000.0, v0);
    let mut phase = Default::default();
    for _ in 0..120 {
        // No power available: zero traction above standstill, i.e. coasting.
        let step = adc.step(s, speed, 1.0, 0.0, &mut phase);
        s = step.s1;
        speed = step.v1;
    }
    let k = (a / c).sqrt();
    let expected = k * ((v0 / k).atan() - 120.0 * (a * c).sqrt() / mr).tan();
    assert!((speed - expected).abs() < 1e-3 * expected, "after 120 s: {speed} m/s, closed form {expected} m/s");
}

#[test]
fn wheel_power_on_a_10_permille_rise_grows_by_m_g_sin_alpha_v() {
    let v = test_vehicle((2000.0, 20.0, 5.0), 200.0, 5000.0, "");
    let level = run(&track(vec![vec![sub(30_000.0, 0.0, 80.0)]]), &v, Strategy::MinimumTime, 1.0);
    let rising = run(&track(vec![vec![sub(30_000.0, 10.0, 80.0)]]), &v, Strategy::MinimumTime, 1.0);
    let at = |r: &ddm::RunResult, pos: f64| {
        let s = r.series.as_ref().unwrap();
        let i = s.s_m.iter().position(|&x| x >= pos).unwrap();
        assert_eq!(s.state[i], ddm::DrivingState::Cruise);
        (s.p_wheel_w[i], s.v_mps[i])
    };
    let (p0, v0) = at(&level, 15_000.0);
    let (p1, v1) = at(&rising, 15_000.0);
    assert!((v0 - 80.0 / 3.6).abs() < 1e-6 && (v1 - v0).abs() < 1e-6);
    let alpha = (0.01f64).atan();
    let expected = v.mass_kg * ddm::physics::G * alpha.sin() * v0;
    assert!(((p1 - p0) - expected).abs() < 1e-4 * expected, "Δp = {} W, expected {expected} W", p1 - p0);
}

#[test]
fn halving_the_time_step_changes_time_and_energy_by_less_than_half_a_percent() {
    let t = ulm_track();
    let v = vehicle("vt612");
    let coarse = run(&t, &v, Strategy::MinimumTime, 1.0);
    let fine = run(&t, &v, Strategy::MinimumTime, 0.5);
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    assert!(rel(coarse.running_time_s(), fine.running_time_s()) < 0.005);
    assert!(rel(coarse.books.wheel_traction_j, fine.books.wheel_traction_j) < 0.005);
    assert!(rel(coarse.books.wheel_brake_j, fine.books.wheel_brake_j) < 0.005);
}

/// The grid the runs' envelopes are drawn on, m (`SimOptions::grid_m`'s default): where a
/// braking curve starts is known to within it.
const GRID_M: f64 = 2.0;

#[test]
fn a_cruise_ends_where_the_braking_curve_begins() {
    // Level, a constant resistance A, a limit of 30 m/s held until the braking curve of the
    // service deceleration b to the stop: the traction's work is the kinetic energy plus A over
    // the distance before braking, ½·M·ρ·v² + A·(L − v²/2b) — to within A over one grid cell
    // where the curve starts between two nodes, and over a thousandth of a step where the start
    // falls within a step's first thousandth (no event so near). A 2 s step across the curve's start netted
    // the cruise's traction against the braking: short by up to A·v·dt (60 times the cell).
    // Eleven lengths, so that the curve's start falls everywhere within a step.
    let (a, v, b) = (5000.0, 30.0, 0.5);
    let vehicle = test_vehicle((a, 0.0, 0.0), 100.0, 1.0e6, "");
    for k in 0..11 {
        let length = 6000.0 + 5.3 * k as f64;
        let r = run(&track(vec![vec![sub(length, 0.0, v * 3.6)]]), &vehicle, Strategy::MinimumTime, 2.0);
        let expected = 0.5 * vehicle.inertial_mass_kg() * v * v + a * (length - v * v / (2.0 * b));
        let traction = r.books.wheel_traction_j;
        let within = a * (GRID_M + 1e-3 * v * 2.0);
        assert!(
            (traction - expected).abs() <= within,
            "{length} m: traction {traction} J, closed form {expected} J (±{within} J)"
        );
    }
}

#[test]
fn accelerating_into_a_braking_curve_the_traction_ends_where_they_meet() {
    // Too short a section to reach the limit: max effort F against a constant resistance A
    // (a = (F − A)/(M·ρ), v² = 2·a·s) until the braking curve (v² = 2·b·(L − s)); they meet
    // at s* = b·L/(a + b), and the traction's work is F·s*, to within F over one grid cell.
    // A 2 s step across the meeting netted max effort against the braking (up to F·v·dt).
    let (a_n, f_n, b) = (5000.0, 100e3, 0.5);
    let vehicle = test_vehicle((a_n, 0.0, 0.0), f_n / 1e3, 1.0e6, "");
    let a = (f_n - a_n) / vehicle.inertial_mass_kg();
    for k in 0..11 {
        let length = 1200.0 + 7.1 * k as f64;
        let r = run(&track(vec![vec![sub(length, 0.0, 200.0)]]), &vehicle, Strategy::MinimumTime, 2.0);
        let meet = b * length / (a + b);
        let expected = f_n * meet;
        let traction = r.books.wheel_traction_j;
        assert!(
            (traction - expected).abs() <= f_n * GRID_M,
            "{length} m: traction {traction} J, closed form {expected} J (meeting at {meet:.1} m, ±{} J)",
            f_n * GRID_M
        );
    }
}

#[test]
fn the_default_step_is_as_accurate_as_a_step_of_one_second_without_events_was() {
    // Against steps of 0.1 s (the limit the model converges to, first order in the step): the
    // VT612 on Ulm–Oberstdorf at the default step stays within what steps of 1 s without the
    // events erred by (−0.04 % running time, −0.19 % traction energy, −0.16 % fuel: BENCHMARKS.md,
    // tenth sitting's convergence study).
    let (t, v) = (ulm_track(), vehicle("vt612"));
    let fine = run(&t, &v, Strategy::MinimumTime, 0.1);
    let default = run(&t, &v, Strategy::MinimumTime, ddm::SimOptions::default().dt_s);
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    let time = rel(default.running_time_s(), fine.running_time_s());
    let traction = rel(default.books.wheel_traction_j, fine.books.wheel_traction_j);
    let fuel = rel(default.diesel_fuel_l, fine.diesel_fuel_l);
    assert!(
        time <= 0.04e-2 && traction <= 0.19e-2 && fuel <= 0.16e-2,
        "time {time:e}, traction {traction:e}, fuel {fuel:e}"
    );
}

#[test]
fn curve_resistance_follows_roeckl_over_the_train_length() {
    let v = test_vehicle((0.0, 0.0, 0.0), 200.0, 5000.0, "");
    let mut curved = sub(20_000.0, 0.0, 80.0);
    curved.curve_radius_m = Some(500.0);
    let r = run(&track(vec![vec![curved]]), &v, Strategy::MinimumTime, 1.0);
    let s = r.series.as_ref().unwrap();
    let i = s.s_m.iter().position(|&x| x >= 10_000.0).unwrap();
    let expected = v.mass_kg * ddm::physics::G * 650.0 / (500.0 - 55.0) * 1e-3;
    assert!((s.f_curve_n[i] - expected).abs() < 1e-6 * expected);
    // Cruising: traction balances exactly the curve resistance.
    assert!((s.f_traction_n[i] - expected).abs() < 1e-6 * expected);
}

#[test]
fn a_train_too_weak_for_the_gradient_reports_where_it_stalls() {
    let v = test_vehicle((0.0, 0.0, 0.0), 20.0, 5000.0, "");
    let t = track(vec![vec![sub(1000.0, 0.0, 80.0), sub(3000.0, 40.0, 80.0)]]);
    let err = ddm::simulate(&t, &v, Strategy::MinimumTime, &Default::default()).unwrap_err();
    match err {
        ddm::RunError::Stalled { section, offset_m, gradient_permille, tractive_force_n, resistance_n, .. } => {
            assert_eq!(section, 0, "sections are numbered from 0, as in summary.json");
            assert!(offset_m > 1000.0 && offset_m < 4000.0, "offset {offset_m}");
            assert!(gradient_permille > 20.0);
            assert!(tractive_force_n < resistance_n);
        }
        other => panic!("expected a stall, got {other}"),
    }
}

#[test]
fn braking_uses_the_service_deceleration_and_stops_on_the_point() {
    let v = test_vehicle((0.0, 0.0, 0.0), 300.0, 1.0e5, "");
    let r = run(&track(vec![vec![sub(5000.0, 0.0, 100.0)]]), &v, Strategy::MinimumTime, 1.0);
    let s = r.series.as_ref().unwrap();
    let braking: Vec<usize> = (1..s.len()).filter(|&i| s.state[i] == ddm::DrivingState::Brake).collect();
    assert!(braking.len() > 20);
    // The first braking step starts before the curve, the last ones are the stop.
    for &i in &braking[1..braking.len() - 2] {
        assert!((s.a_mps2[i] + 0.5).abs() < 0.01, "row {i}: a = {}", s.a_mps2[i]);
    }
    assert!((s.s_m[s.len() - 1] - 5000.0).abs() < 1e-6);
}

/// A train standing at a station reaches back into the section it came from: leaving, it may
/// not speed up before its tail has left a slower zone there, and the gradient under its tail
/// acts on it (issue 10, defect 1).
#[test]
fn leaving_a_station_the_tail_still_feels_the_section_it_came_from() {
    // The last 100 m before the station are limited to 40 km/h and climb at 30 ‰.
    let t = track(vec![vec![sub(2000.0, 0.0, 100.0), sub(100.0, 30.0, 40.0)], vec![sub(3000.0, 0.0, 120.0)]]);
    // 50 m long, strong enough to pass 40 km/h within 25 m.
    let v = test_vehicle((0.0, 0.0, 0.0), 300.0, 3000.0, "");
    // The limits and train-length rule along the line are checked by `run` (check_invariants).
    let r = run(&t, &v, Strategy::MinimumTime, 0.25);
    let s = r.series.as_ref().unwrap();
    let start = t.sections[0].length_m();
    let leaving: Vec<usize> = (0..s.len()).filter(|&i| s.section[i] == 1 && s.v_mps[i] > 0.0).collect();
    let first = leaving[0];
    // On the first step the whole train but a metre or two is still on the climb.
    let full = -v.mass_kg * 9.80665 * (0.030f64.atan().sin());
    assert!(s.f_gradient_n[first] < 0.9 * full, "gradient force {} N, climb alone {full} N", s.f_gradient_n[first]);
    // Until the tail has cleared the zone (head 50 m past the station) it stays at 40 km/h.
    for &i in leaving.iter().filter(|&&i| s.s_m[i] - start < 50.0) {
        assert!(s.v_mps[i] * 3.6 <= 40.5, "{:.1} km/h with the head {:.1} m out", s.v_mps[i] * 3.6, s.s_m[i] - start);
    }
    assert!(leaving.iter().any(|&i| s.v_mps[i] * 3.6 > 60.0), "it speeds up once the tail is clear");
}

#[test]
fn a_repeated_steady_cruise_step_is_the_step_the_driver_would_take() {
    // `Adc::step_steady` repeats a kept step of steady cruise instead of evaluating it. Drive
    // every section of the validation line and of a line of short subsections (the train
    // spanning a boundary every few steps, a restriction, gradients), with every vehicle, under
    // the three strategies' envelopes, both ways: every step must be bit for bit the same, and
    // most cruise steps repeated. The power the bus offers changes every step, as a storage's
    // or a fuel cell's limits do: a kept step holds at another power only where the power does
    // not bind.
    let short = short_subsections(90.0, 13.0);
    let tracks = [ulm_track(), track(vec![short.clone(), short])];
    let names = library_vehicles();
    let (mut steps, mut repeated, mut cruise) = (0usize, 0usize, 0usize);
    for name in &names {
        let v = vehicle(name);
        for t in &tracks {
            for i in 0..t.sections.len() {
                let profile = SectionProfile::with_lead_in(&t.sections[..i], &t.sections[i], v.length_m);
                let full = std::sync::Arc::new(
                    Envelope::build(&profile, &v, f64::INFINITY, 2.0, ddm::envelope::BrakeRule::Service).unwrap(),
                );
                let top = full.top_speed();
                let min_time = (None, f64::INFINITY);
                let constant = (full.capped(0.7 * top), f64::INFINITY);
                let coast = (full.capped(1.25 * 0.6 * top), 0.6 * top);
                for (capped, cruise_mps) in [min_time, constant, coast] {
                    let envelope = capped.as_ref().unwrap_or(&full);
                    let params = ddm::driver::DriveParams { cruise_mps, traction_share: 1.0 };
                    let adc = ddm::driver::Adc { vehicle: &v, profile: &profile, envelope, params };
                    let (mut phase, mut phase_steady) = (Default::default(), Default::default());
                    let mut steady = ddm::driver::Steady::default();
                    let (mut s, mut speed) = (0.0, 0.0);
                    for k in 0..20_000 {
                        // The power changes every step, mostly by up to a fifth, and for a while
                        // now and then between a fifth and all of it.
                        let wide = k % 97 < 19;
                        let share = if wide { 0.2 } else { 0.8 }
                            + if wide { 0.8 } else { 0.2 } * ((k * 7919) % 13) as f64 / 12.0;
                        let power = share * v.max_power_w;
                        repeated += usize::from(adc.repeats(&steady, s, speed, 1.0, power, &phase_steady));
                        let a = adc.step(s, speed, 1.0, power, &mut phase);
                        let b = adc.step_steady(s, speed, 1.0, power, &mut phase_steady, &mut steady, true);
                        assert_eq!(a, b, "{name}, section {i}, step {k} from {s} m at {speed} m/s");
                        assert_eq!(phase, phase_steady);
                        steps += 1;
                        cruise += usize::from(a.state == ddm::DrivingState::Cruise);
                        (s, speed) = (a.s1, a.v1);
                        if a.arrived {
                            break;
                        }
                    }
                }
            }
        }
    }
    assert!(repeated * 2 > cruise, "{repeated} of {cruise} cruise steps repeated ({steps} steps)");
}

#[test]
fn a_merged_steady_cruise_is_the_steps_it_stands_for() {
    // Where no storage steers the energy manager, a steady cruise is driven in steps of up to
    // `cruise_dt_s` (10 s), each standing for so many steps of `dt_s` with the same forces.
    // Against the run in steps of `dt_s` (`cruise_dt_s` = `dt_s`; 1, 0.5 and 2 s), minimum
    // time over the validation line and a line of short subsections, every vehicle of the
    // library. What may differ is rounding: a
    // sum of n equal terms against their product, so n·ε of a total over the run's n steps
    // (taken as 8 ε a step). Every section's running time, the energy books and the fuel
    // agree to that; every row of the merged time series is a row of the other's at the same
    // time, place and speed, its fuel used so far the same.
    //
    // Where a storage is, its state of charge moves within a merged step, and the energy
    // manager merges only where none of its decisions can change (`steady_steps`): the
    // engine starts and stops and the fuel cell switches as often as in steps of `dt_s`,
    // and what the split's continuous terms make of the longer step stays far inside what
    // the model is validated to — a tenth of its 0.23 % against the independent reference —
    // for the fuel and the energy from the storages (of all the energy the train takes in),
    // and a section's running time within the timed strategies' tolerance (0.1 s).
    let short = short_subsections(400.0, 130.0);
    // The same under the wire (the EMUs run; a battery train charges from it).
    let wired: Vec<_> = short
        .iter()
        .map(|s| ddm::track::Subsection { supply_type: ddm::track::SupplyType::Overhead, ..s.clone() })
        .collect();
    let tracks = [ulm_track(), track(vec![short.clone(), short]), track(vec![wired.clone(), wired])];
    let names = library_vehicles();
    let (mut merged_rows, mut rows, mut storage_runs, mut wire_runs) = (0usize, 0usize, 0usize, 0usize);
    let (mut merged_storage_rows, mut storage_rows) = (0usize, 0usize);
    for name in &names {
        let v = vehicle(name);
        for (t, dt_s) in tracks.iter().flat_map(|t| [(t, 1.0), (t, 0.5), (t, 2.0)]) {
            let opts = |cruise_dt_s: f64| ddm::SimOptions { dt_s, cruise_dt_s, ..Default::default() };
            let (merged, single) = match (
                ddm::simulate(t, &v, Strategy::MinimumTime, &opts(10.0)),
                ddm::simulate(t, &v, Strategy::MinimumTime, &opts(dt_s)),
            ) {
                (Ok(m), Ok(s)) => (m, s),
                // An EMU off the wire: the same error, where the train first stands.
                (m, s) => {
                    assert_eq!(m.err(), s.err(), "{name}");
                    continue;
                }
            };
            check_invariants(t, &v, &merged);
            if merged.modules.iter().any(|(k, _)| k.is_storage()) {
                storage_runs += 1;
                let (a, b) = (merged.series.as_ref().unwrap(), single.series.as_ref().unwrap());
                merged_storage_rows += a.len();
                storage_rows += b.len();
                for column in ["diesel_on", "fuel_cell_power_kw"] {
                    let switches = |ts: &ddm::sim::Timeseries| {
                        let c = ts.modules.iter().find(|c| c.name == column)?;
                        Some(c.values.windows(2).filter(|w| (w[0] > 0.0) != (w[1] > 0.0)).count())
                    };
                    assert_eq!(switches(a), switches(b), "{name}, {dt_s} s: {column} switches");
                }
                let within = |x: f64, y: f64, of: f64, what: &str| {
                    assert!(
                        (x - y).abs() <= 0.023e-2 * of,
                        "{name}, {dt_s} s, {what}: {x} merged, {y} in steps of {dt_s} s (of {of})"
                    );
                };
                let (bm, bs) = (&merged.books, &single.books);
                within(bm.fuel_j, bs.fuel_j, bs.fuel_j, "fuel energy");
                within(bm.storage_out_j, bs.storage_out_j, bs.inputs_j(), "energy from the storages");
                within(bm.external_in_j, bs.external_in_j, bs.inputs_j(), "energy from the wire");
                assert!(bm.relative_imbalance().abs() < 1e-12, "{name}: books {}", bm.relative_imbalance());
                for (m, s) in merged.sections.iter().zip(&single.sections) {
                    let d = m.running_time_s - s.running_time_s;
                    assert!(d.abs() <= 0.1, "{name}, {dt_s} s, section {}: running time {d:+} s", m.index);
                }
                continue;
            }
            let (a, b) = (merged.series.as_ref().unwrap(), single.series.as_ref().unwrap());
            let tol = 8.0 * f64::EPSILON * b.len() as f64;
            let close = |x: f64, y: f64, what: &str| {
                assert!(
                    (x - y).abs() <= tol * y.abs().max(1.0),
                    "{name}, {dt_s} s, {what}: {x} merged, {y} in steps of {dt_s} s"
                );
            };
            for (m, s) in merged.sections.iter().zip(&single.sections) {
                close(m.running_time_s, s.running_time_s, &format!("section {} running time", m.index));
            }
            let (bm, bs) = (&merged.books, &single.books);
            close(bm.wheel_traction_j, bs.wheel_traction_j, "traction at the wheel");
            close(bm.fuel_j, bs.fuel_j, "fuel energy");
            close(bm.external_in_j, bs.external_in_j, "energy from the wire");
            wire_runs += usize::from(bs.external_in_j > 0.0);
            close(bm.auxiliaries_j, bs.auxiliaries_j, "auxiliaries");
            close(bm.pu_loss_j, bs.pu_loss_j, "propulsion losses");
            close(merged.diesel_fuel_l, single.diesel_fuel_l, "fuel");
            let fuel = |ts: &ddm::sim::Timeseries| {
                ts.modules.iter().find(|c| c.name == "diesel_fuel_l").map(|c| c.values.clone())
            };
            let (fa, fb) = (fuel(a), fuel(b));
            let length = t.length_m();
            let mut j = 0;
            for i in 0..a.len() {
                while j < b.len() && b.t_s[j] < a.t_s[i] - tol * a.t_s[i].max(1.0) {
                    j += 1;
                }
                assert!(j < b.len(), "{name}: merged row at {} s has no row in steps of {dt_s} s", a.t_s[i]);
                close(a.t_s[i], b.t_s[j], "a row's time");
                // Positions agree to n·ε of the line's length; a speed on a braking curve or at
                // max effort, v² linear in s, by (a/v)·Δs more (a ≤ 2 m/s²).
                let ds = tol * length;
                let dv = tol * b.v_mps[j] + 2.0 * ds / b.v_mps[j].max(1e-3);
                let at = a.t_s[i];
                assert!(
                    (a.s_m[i] - b.s_m[j]).abs() <= ds,
                    "{name}: position at {at} s: {} against {}",
                    a.s_m[i],
                    b.s_m[j]
                );
                assert!(
                    (a.v_mps[i] - b.v_mps[j]).abs() <= dv,
                    "{name}: speed at {at} s: {} against {}",
                    a.v_mps[i],
                    b.v_mps[j]
                );
                if let (Some(fa), Some(fb)) = (&fa, &fb) {
                    close(fa[i], fb[j], &format!("fuel used by {at} s"));
                }
            }
            merged_rows += a.len();
            rows += b.len();
        }
    }
    assert!(storage_runs > 0 && wire_runs > 0, "storage trains {storage_runs}, trains under the wire {wire_runs}");
    // Steady cruise is half the validation line's steps: merging must shorten the series.
    assert!(merged_rows * 10 < rows * 7, "{merged_rows} rows merged against {rows}");
    // Trains with a storage merge less (near the strategies' thresholds, while a fuel cell
    // ramps), but still much of their cruise.
    assert!(
        merged_storage_rows * 10 < storage_rows * 8,
        "storage trains: {merged_storage_rows} rows merged against {storage_rows}"
    );
}

/// Every vehicle of the library, by file stem, sorted.
fn library_vehicles() -> Vec<String> {
    let mut names: Vec<_> = std::fs::read_dir(root().join("config/vehicles"))
        .unwrap()
        .map(|e| e.unwrap().path().file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// Sixty subsections of `shortest_m` plus up to six times `step_m`, gradients 0, 4, −6 and
/// 12 ‰ in turn, 120 km/h with one 60 km/h restriction.
fn short_subsections(shortest_m: f64, step_m: f64) -> Vec<ddm::track::Subsection> {
    (0..60)
        .map(|k| {
            let kmh = if k == 31 { 60.0 } else { 120.0 };
            sub(shortest_m + step_m * (k % 7) as f64, [0.0, 4.0, -6.0, 12.0][k % 4], kmh)
        })
        .collect()
}
