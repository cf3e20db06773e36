//! The three driving strategies on the validation track and on synthetic sections.

use ddm::Strategy;
use ddm::sim::Timing;

use crate::common::*;

fn timed_strategies_meet_every_feasible_track_time(strategy: Strategy) {
    let t = ulm_track();
    let v = vehicle("vt612");
    let r = run(&t, &v, strategy, 1.0);
    for s in &r.sections {
        let target = s.track_time_s.expect("the validation track has track times");
        match s.timing {
            Timing::Met { .. } => {
                assert!(
                    (s.running_time_s - target).abs() <= 1.0,
                    "section {}: {} s against {target} s",
                    s.index,
                    s.running_time_s
                )
            }
            other => panic!("section {}: {other:?}", s.index),
        }
    }
    let min = run(&t, &v, Strategy::MinimumTime, 1.0);
    assert!(r.books.wheel_traction_j < min.books.wheel_traction_j, "a timed run must need less traction energy");
}

#[test]
fn constant_speed_meets_track_times() {
    timed_strategies_meet_every_feasible_track_time(Strategy::ConstantSpeed);
}

#[test]
fn coast_cruise_meets_track_times_and_coasts() {
    timed_strategies_meet_every_feasible_track_time(Strategy::CoastCruise);
    let r = run(&ulm_track(), &vehicle("vt612"), Strategy::CoastCruise, 1.0);
    let s = r.series.as_ref().unwrap();
    let coasting = s.state.iter().filter(|&&x| x == ddm::DrivingState::Coast).count();
    assert!(coasting > 100, "only {coasting} coasting steps");
}

/// Strategy 3 coasts wherever time allows: also in sections that begin with a restriction
/// below the cruise speed (issue 10, defect 3: six of the fourteen never coasted and needed
/// exactly the traction energy of constant speed).
#[test]
fn coast_cruise_coasts_in_every_section_and_needs_less_than_constant_speed() {
    let (t, v) = (ulm_track(), vehicle("vt612"));
    let cc = run(&t, &v, Strategy::CoastCruise, 1.0);
    let cs = run(&t, &v, Strategy::ConstantSpeed, 1.0);
    let s = cc.series.as_ref().unwrap();
    for (a, b) in cc.sections.iter().zip(&cs.sections) {
        let coasting = (0..s.len())
            .filter(|&i| s.section[i] as usize == a.index && s.state[i] == ddm::DrivingState::Coast)
            .count();
        assert!(coasting >= 5, "section {}: {coasting} coasting steps", a.index);
        let (ea, eb) = (a.books.wheel_traction_j / 3.6e6, b.books.wheel_traction_j / 3.6e6);
        assert!(ea < eb - 0.05, "section {}: coast-cruise {ea:.4} kWh, constant speed {eb:.4} kWh", a.index);
    }
}

/// A slow trial of the speed search may drain a battery train's storage with the auxiliaries
/// before it arrives; that trial only bounds the search (issue 10, defect 2: the FLIRT Akku's
/// timed runs failed where its minimum-time run succeeds with 147.6 kWh left).
#[test]
fn a_failing_trial_of_the_speed_search_does_not_end_the_run() {
    let (t, v) = (ulm_track(), vehicle("flirt-akku"));
    ddm::simulate(&t, &v, Strategy::MinimumTime, &Default::default()).expect("minimum time runs");
    for strategy in [Strategy::ConstantSpeed, Strategy::CoastCruise] {
        let r =
            ddm::simulate(&t, &v, strategy, &Default::default()).unwrap_or_else(|e| panic!("{}: {e}", strategy.name()));
        check_invariants(&t, &v, &r);
        for s in &r.sections {
            assert!(matches!(s.timing, Timing::Met { .. }), "{}: section {}: {:?}", strategy.name(), s.index, s.timing);
        }
    }
}

#[test]
fn an_infeasible_track_time_is_reported_with_its_shortfall() {
    let v = test_vehicle((2000.0, 0.0, 5.0), 150.0, 1000.0, "");
    let mut t = track(vec![vec![sub(8000.0, 0.0, 120.0)]]);
    let min = run(&t, &v, Strategy::MinimumTime, 1.0).running_time_s();
    t.sections[0].track_time_s = Some(min - 40.0);
    let r = run(&t, &v, Strategy::ConstantSpeed, 1.0);
    match r.sections[0].timing {
        Timing::Infeasible { shortfall_s } => assert!((shortfall_s - 40.0).abs() < 0.5, "shortfall {shortfall_s}"),
        other => panic!("expected infeasible, got {other:?}"),
    }
    assert!((r.running_time_s() - min).abs() < 1e-6, "driven at minimum time");
}

#[test]
fn minimum_time_accelerates_only_when_the_tail_has_left_a_slow_zone() {
    let v = test_vehicle((0.0, 0.0, 0.0), 300.0, 1.0e5, "");
    let t = track(vec![vec![sub(2000.0, 0.0, 60.0), sub(4000.0, 0.0, 120.0)]]);
    let r = run(&t, &v, Strategy::MinimumTime, 0.5);
    let s = r.series.as_ref().unwrap();
    // Up to 2000 m + train length the speed stays at or below 60 km/h.
    for i in 0..s.len() {
        if s.s_m[i] <= 2000.0 + v.length_m {
            assert!(s.v_mps[i] * 3.6 <= 60.5, "{} km/h at {} m", s.v_mps[i] * 3.6, s.s_m[i]);
        }
    }
    let first_fast = (0..s.len()).find(|&i| s.v_mps[i] * 3.6 > 61.0).unwrap();
    assert!(s.s_m[first_fast] > 2000.0 + v.length_m && s.s_m[first_fast] < 2000.0 + v.length_m + 30.0);
}

#[test]
fn the_validation_run_is_within_three_percent_of_the_dlr_running_time() {
    let r = run(&ulm_track(), &vehicle("vt612"), Strategy::MinimumTime, 1.0);
    assert_eq!(r.sections.len(), 14);
    assert!((r.distance_m() - 129_700.0).abs() < 1.0, "distance {}", r.distance_m());
    let t = r.running_time_s();
    assert!((t - 5993.0).abs() / 5993.0 < 0.03, "running time {t} s against the DLR model's 5993 s");
}
