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
/// exactly the traction energy of constant speed). Coasting here is driving without traction
/// above the cruise speed: down a gradient (Ulm – Neu-Ulm falls 13 m) a coasting train is
/// held on the envelope by its brakes.
#[test]
fn coast_cruise_coasts_in_every_section_and_needs_less_than_constant_speed() {
    let (t, v) = (ulm_track(), vehicle("vt612"));
    let cc = run(&t, &v, Strategy::CoastCruise, 1.0);
    let cs = run(&t, &v, Strategy::ConstantSpeed, 1.0);
    let s = cc.series.as_ref().unwrap();
    for (a, b) in cc.sections.iter().zip(&cs.sections) {
        let Timing::Met { parameter_mps: cruise } = a.timing else { panic!("section {}: {:?}", a.index, a.timing) };
        let coasting = (0..s.len())
            .filter(|&i| {
                s.section[i] as usize == a.index
                    && s.f_traction_n[i] == 0.0
                    && s.v_mps[i] > cruise
                    && (s.state[i] == ddm::DrivingState::Coast
                        || (s.state[i] == ddm::DrivingState::Cruise && s.f_brake_n[i] > 0.0))
            })
            .count();
        assert!(coasting >= 5, "section {}: {coasting} coasting steps", a.index);
        let (ea, eb) = (a.books.wheel_traction_j / 3.6e6, b.books.wheel_traction_j / 3.6e6);
        // Where the section falls (Ulm – Neu-Ulm, 13 m), coasting above v_cruise gains
        // nothing: the train is held on the envelope by its brakes (+0.09 % there). Nowhere more.
        assert!(ea < eb * 1.005, "section {}: coast-cruise {ea:.4} kWh, constant speed {eb:.4} kWh", a.index);
    }
    // Over the line, coasting saves (the defect: exactly as much as constant speed).
    let (ea, eb) = (cc.books.wheel_traction_j, cs.books.wheel_traction_j);
    assert!(ea < 0.97 * eb, "coast-cruise {:.1} kWh, constant speed {:.1} kWh", ea / 3.6e6, eb / 3.6e6);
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
            assert!(
                matches!(s.timing, Timing::Met { .. } | Timing::Missed { .. }),
                "{}: section {}: {:?}",
                strategy.name(),
                s.index,
                s.timing
            );
        }
    }
}

/// A section is reported met only when it is met (issue 20, item 4): where the running time
/// jumps across the track time, the section is missed, with the deviation it is driven at.
/// Strategy 3's running time jumps where (1 + band)·v_cruise crosses a restriction's speed
/// that the section's limit rises from: just below, the train reaches its coast-start speed
/// in the restriction and coasts from there; just above, it holds the restriction and coasts
/// only after it (a 70 / 90 / 100 km/h section as in the heidelberg sample: ≈ 15 s at
/// v_cruise = 72 km/h).
#[test]
fn a_timed_section_is_met_within_a_second_or_reported_missed_with_its_deviation() {
    let jump = track(vec![vec![sub(150.0, 0.0, 70.0), sub(1915.0, 0.0, 90.0), sub(2363.0, 0.0, 100.0)]]);
    let v = vehicle("vt612");
    let t_min = run(&jump, &v, Strategy::MinimumTime, 1.0).running_time_s();
    let tracks = (1..=60).map(|k| {
        let mut t = jump.clone();
        t.sections[0].track_time_s = Some((t_min + k as f64).round());
        t
    });
    let mut missed = 0;
    for (name, t) in ["flirt-akku", "vt612", "mireo-plus-h"]
        .map(|n| (n, ulm_track()))
        .into_iter()
        .chain(tracks.map(|t| ("vt612", t)))
    {
        let v = vehicle(name);
        for strategy in [Strategy::ConstantSpeed, Strategy::CoastCruise] {
            let r = ddm::simulate(&t, &v, strategy, &Default::default()).unwrap();
            for s in &r.sections {
                let off = s.running_time_s - s.track_time_s.unwrap();
                match s.timing {
                    Timing::Met { .. } => assert!(
                        off.abs() <= ddm::sim::MET_WITHIN_S,
                        "{name} {}: section {} reported met {off:+.1} s off its track time",
                        strategy.name(),
                        s.index
                    ),
                    Timing::Missed { deviation_s, .. } => {
                        missed += 1;
                        assert!((deviation_s - off).abs() < 1e-9, "the deviation reported is the one driven");
                        assert!(off.abs() > ddm::sim::MET_WITHIN_S, "{off} s is met");
                    }
                    other => panic!("{name} {}: section {}: {other:?}", strategy.name(), s.index),
                }
            }
        }
    }
    // The synthetic section's jump holds several whole seconds of track time.
    assert!(missed >= 3, "{missed} track times in the jump reported missed");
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

/// The paper's strategy 1 brakes with the largest force P_max allows (issue 10, item 7):
/// F(v) = min(F_brake, P_max / v). On a flat track without resistance the braking distance
/// from v0 has a closed form: above v1 = P/F the power-limited part, m_r·(v0³ − v1³)/(3P);
/// below it the force-limited part, m_r·v1²/(2F).
#[test]
fn the_papers_braking_rule_gives_the_closed_form_braking_distance() {
    let mut v = test_vehicle((0.0, 0.0, 0.0), 150.0, 1000.0, "");
    // Below the adhesion of every speed up to 200 km/h (μ ≥ 0.19 of 100 t), so that the
    // brake force, not adhesion, limits.
    v.max_brake_force_n = 100e3;
    let t = track(vec![vec![sub(5000.0, 0.0, 120.0)]]);
    let profile = ddm::profile::SectionProfile::with_lead_in(&[], &t.sections[0], v.length_m);
    let env = ddm::envelope::Envelope::build(&profile, &v, f64::INFINITY, 0.5, ddm::BrakeRule::MaxEffort).unwrap();
    let (v0, p, f, mr) = (120.0 / 3.6, v.max_power_w, v.max_brake_force_n, v.inertial_mass_kg());
    let v1 = p / f;
    assert!(v1 < v0, "both parts are driven");
    let closed = mr * (v0.powi(3) - v1.powi(3)) / (3.0 * p) + mr * v1 * v1 / (2.0 * f);
    // Where the envelope leaves 120 km/h: the braking distance.
    let start = (0..=10_000).map(|k| k as f64 * 0.5).find(|&s| env.speed_at(s) < v0 - 1e-9).unwrap();
    let distance = 5000.0 - start;
    assert!((distance / closed - 1.0).abs() < 0.005, "{distance:.1} m against {closed:.1} m");
    // torpa's service braking (0.5 m/s² for this vehicle) needs v0²/(2a).
    let service = ddm::envelope::Envelope::build(&profile, &v, f64::INFINITY, 0.5, ddm::BrakeRule::Service).unwrap();
    let start = (0..=10_000).map(|k| k as f64 * 0.5).find(|&s| service.speed_at(s) < v0 - 1e-9).unwrap();
    let closed = v0 * v0 / (2.0 * v.service_deceleration_mps2);
    assert!(((5000.0 - start) / closed - 1.0).abs() < 0.005, "{} m against {closed:.1} m", 5000.0 - start);
}

/// The paper's strategy 3 accelerates to v_max before coasting (an infinite coast band);
/// torpa's to 1.25 · v_cruise at most.
#[test]
fn the_papers_strategy_3_reaches_v_max_before_coasting() {
    let v = test_vehicle((2000.0, 0.0, 5.0), 150.0, 1000.0, "");
    let mut t = track(vec![vec![sub(12_000.0, 0.0, 140.0)]]);
    let min = run(&t, &v, Strategy::MinimumTime, 1.0).running_time_s();
    let mut drive = |band: f64, margin: f64| {
        t.sections[0].track_time_s = Some(min * (1.0 + margin));
        let opts = ddm::SimOptions { coast_band: band, ..Default::default() };
        let r = ddm::simulate(&t, &v, Strategy::CoastCruise, &opts).unwrap();
        check_invariants(&t, &v, &r);
        let cruise = match r.sections[0].timing {
            ddm::sim::Timing::Met { parameter_mps } => parameter_mps,
            other => panic!("{band}: {other:?}"),
        };
        (r.sections[0].max_speed_mps, cruise)
    };
    // A margin coasting from v_max can take up: from 140 km/h against 2 kN + 5 v² N the train
    // loses little speed, so the paper's rule meets only small margins (25 % arrives early
    // even at the slowest cruise speed).
    let (top, cruise) = drive(f64::INFINITY, 0.04);
    assert!((top * 3.6 - 140.0).abs() < 0.5 && cruise < top, "the paper's: up to v_max, reached {} km/h", top * 3.6);
    let (top, cruise) = drive(0.25, 0.25);
    assert!(
        (top / (1.25 * cruise) - 1.0).abs() < 0.01 && top * 3.6 < 139.0,
        "torpa's: up to 1.25 v_cruise, {top} and {cruise}"
    );
}

/// Strategies 2 and 3 drive with a given traction force: a share of the largest. On a flat
/// track without resistance, below the power limit, the acceleration is share · F / m_r.
#[test]
fn a_traction_share_scales_the_tractive_force() {
    let v = test_vehicle((0.0, 0.0, 0.0), 150.0, 1.0e5, "");
    let t = track(vec![vec![sub(3000.0, 0.0, 100.0)]]);
    for share in [1.0, 0.6, 0.25] {
        let opts = ddm::SimOptions { traction_share: share, dt_s: 0.5, ..Default::default() };
        let r = ddm::simulate(&t, &v, Strategy::MinimumTime, &opts).unwrap();
        let s = r.series.as_ref().unwrap();
        let k = (1..s.len()).find(|&i| s.v_mps[i] > 0.0).unwrap();
        let expected = share * 150e3 / v.inertial_mass_kg();
        assert!((s.a_mps2[k] / expected - 1.0).abs() < 1e-9, "share {share}: {} against {expected}", s.a_mps2[k]);
    }
    let bad = ddm::SimOptions { traction_share: 0.0, ..Default::default() };
    assert!(matches!(ddm::simulate(&t, &v, Strategy::MinimumTime, &bad), Err(ddm::RunError::BadRules { .. })));
}

/// Runs that share their envelopes (an optimisation's designs: one train body, other masses
/// and power modules) give bit for bit the results of runs that build their own, under every
/// strategy; and the envelopes are shared (one a section), else this compares nothing.
#[test]
fn runs_sharing_their_envelopes_give_the_results_of_runs_that_build_them() {
    let t = ulm_track();
    let shared = ddm::SharedEnvelopes::default();
    let base = vehicle("vt612");
    for factor in [1.0, 1.12, 0.93] {
        let v = ddm::Vehicle { mass_kg: base.mass_kg * factor, ..base.clone() };
        for strategy in [Strategy::MinimumTime, Strategy::ConstantSpeed, Strategy::CoastCruise] {
            let opts = ddm::SimOptions::default();
            let own = ddm::simulate(&t, &v, strategy, &opts).unwrap();
            let with = ddm::simulate_shared(&t, &v, strategy, &opts, &shared).unwrap();
            assert!(own == with, "mass × {factor}, {}: the shared run differs", strategy.name());
        }
    }
    assert_eq!(shared.len(), t.sections.len(), "one envelope a section, shared by every run");
}
