//! NSGA-II against the reference values of `../shared/reference/moo-validation.md`.

use optim::hypervolume::hypervolume;
use optim::problems::{Osy, Zdt};
use optim::{Evaluation, Nsga2, Problem, Variable};

fn zdt(problem: Zdt, threshold: f64) {
    // 25,000 evaluations: population 100, 249 generations after the initial one.
    let nsga = Nsga2 { population: 100, generations: 249, seed: 1, ..Default::default() };
    let pop = nsga.run(&problem);
    assert_eq!(pop.evaluations, 25_000);
    let hv = hypervolume(&pop.front_objectives(), &[1.1, 1.1]);
    println!("{problem:?}: HV {hv:.4} after {} evaluations (threshold {threshold})", pop.evaluations);
    assert!(hv >= threshold, "{problem:?}: HV {hv} < {threshold}");
}

#[test]
fn zdt1_reaches_the_reference_hypervolume() {
    zdt(Zdt::One, 0.865);
}

#[test]
fn zdt2_reaches_the_reference_hypervolume() {
    zdt(Zdt::Two, 0.532);
}

#[test]
fn zdt3_reaches_the_reference_hypervolume() {
    zdt(Zdt::Three, 1.320);
}

#[test]
fn osy_reaches_95_percent_of_the_reference_hypervolume_for_five_seeds() {
    let reference = 16_793.17;
    for seed in 1..=5 {
        let nsga = Nsga2 { population: 100, generations: 500, seed, ..Default::default() };
        let pop = nsga.run(&Osy);
        let front = pop.front_objectives();
        assert!(!front.is_empty(), "seed {seed}: no feasible design");
        for ind in pop.front() {
            assert!(ind.eval.constraints.iter().all(|g| *g <= 1e-12), "infeasible design on the front");
        }
        let ratio = hypervolume(&front, &[0.0, 80.0]) / reference;
        println!("OSY seed {seed}: HV ratio {ratio:.4}");
        assert!(ratio >= 0.95, "seed {seed}: HV ratio {ratio}");
    }
}

#[test]
fn the_same_seed_gives_bit_identical_results() {
    let nsga = Nsga2 { population: 40, generations: 30, seed: 9, ..Default::default() };
    let a = nsga.run(&Osy);
    let b = nsga.run(&Osy);
    assert_eq!(a, b);
    let c = Nsga2 { seed: 10, ..nsga }.run(&Osy);
    assert_ne!(a, c);
}

/// A mixed problem: a choice of three "architectures", each with a different trade-off, and a
/// continuous size; architecture 2 is infeasible below size 0.5.
struct Mixed;

impl Problem for Mixed {
    fn variables(&self) -> Vec<Variable> {
        vec![Variable::Choice { n: 3 }, Variable::Real { low: 0.0, high: 1.0 }]
    }
    fn n_objectives(&self) -> usize {
        2
    }
    fn evaluate(&self, x: &[f64]) -> Evaluation {
        let (arch, s) = (x[0] as usize, x[1]);
        let offset = [0.3, 0.0, -0.2][arch];
        Evaluation {
            objectives: vec![s, 1.0 - s + offset],
            constraints: vec![if arch == 2 { 0.5 - s } else { -1.0 }],
            ..Default::default()
        }
    }
}

#[test]
fn mixed_variables_find_the_best_choice_and_respect_constraints() {
    let pop = Nsga2 { population: 60, generations: 60, seed: 3, ..Default::default() }.run(&Mixed);
    let front = pop.front();
    assert!(front.len() > 20);
    for ind in &front {
        let arch = ind.x[0] as usize;
        assert!(ind.x[0].fract() == 0.0 && arch < 3, "choices stay whole numbers");
        // Below 0.5 only architecture 1 is best (2 is infeasible there); above, architecture 2.
        if ind.x[1] < 0.5 {
            assert_eq!(arch, 1, "at size {}", ind.x[1]);
        } else {
            assert_eq!(arch, 2, "at size {}", ind.x[1]);
        }
    }
    // No two designs alike.
    for (i, a) in pop.individuals.iter().enumerate() {
        for b in &pop.individuals[i + 1..] {
            assert_ne!(a.x, b.x);
        }
    }
}

#[test]
fn every_evaluated_design_is_reported_once_in_order() {
    let nsga = Nsga2 { population: 20, generations: 5, seed: 4, ..Default::default() };
    let mut seen = Vec::new();
    let pop = nsga.run_observed(&Osy, |generation, evaluated, _survivors| {
        seen.push((generation, evaluated.len()));
    });
    assert_eq!(seen, (0..=5).map(|g| (g, 20)).collect::<Vec<_>>());
    assert_eq!(pop.evaluations, 120);
}

/// ZDT1 whose objectives are NaN where x0 > 0.9: a model that cannot judge part of its space.
struct Zdt1NanBeyond09;

impl Problem for Zdt1NanBeyond09 {
    fn variables(&self) -> Vec<Variable> {
        Zdt::One.variables()
    }
    fn n_objectives(&self) -> usize {
        2
    }
    fn evaluate(&self, x: &[f64]) -> Evaluation {
        if x[0] > 0.9 {
            Evaluation { objectives: vec![f64::NAN; 2], ..Default::default() }
        } else {
            Zdt::One.evaluate(x)
        }
    }
}

#[test]
fn a_nan_objective_counts_as_worst_and_never_reaches_the_front() {
    let pop = Nsga2 { population: 100, generations: 249, seed: 1, ..Default::default() }.run(&Zdt1NanBeyond09);
    let front = pop.front();
    assert!(!front.is_empty());
    for ind in &front {
        assert!(ind.eval.objectives.iter().all(|f| f.is_finite()), "NaN design on the front: {:?}", ind.x[0]);
        assert!(!ind.crowding.is_nan(), "NaN crowding distance");
    }
    // The reachable part of ZDT1's front is f2 = 1 − √f1 for f1 ∈ [0, 0.9]. Its exact
    // hypervolume against (1.1, 1.1): the strip f1 ∈ [0, 0.9] up to f2 = 1.1 less the area
    // under the front, plus the box f1 ∈ [0.9, 1.1] above the front's end point.
    let area_under = 0.9 - 2.0 / 3.0 * 0.9f64.powf(1.5); // ∫₀^0.9 (1 − √f) df
    let f2_end = 1.0 - 0.9f64.sqrt();
    let exact = 0.9 * 1.1 - area_under + (1.1 - 0.9) * (1.1 - f2_end);
    let hv = hypervolume(&pop.front_objectives(), &[1.1, 1.1]);
    println!("ZDT1 with NaN beyond x0 = 0.9: HV {hv:.4} of the reachable front's {exact:.4}");
    assert!(hv >= 0.99 * exact, "HV {hv} < 99 % of the reachable front's {exact}");
    // Dominance itself: a NaN is dominated by a number and dominates nothing.
    assert!(optim::nsga2::dominates(&[1.0, 0.5], &[f64::NAN, 0.5]));
    assert!(!optim::nsga2::dominates(&[f64::NAN, 0.5], &[1.0, 1.0]));
}

/// OSY whose first constraint is NaN where x0 < 2: such designs must count as violated.
struct OsyNanConstraint;

impl Problem for OsyNanConstraint {
    fn variables(&self) -> Vec<Variable> {
        Osy.variables()
    }
    fn n_objectives(&self) -> usize {
        2
    }
    fn evaluate(&self, x: &[f64]) -> Evaluation {
        let mut e = Osy.evaluate(x);
        if x[0] < 2.0 {
            e.constraints[0] = f64::NAN;
        }
        e
    }
}

#[test]
fn a_nan_constraint_counts_as_violated() {
    let e = Evaluation { objectives: vec![0.0], constraints: vec![f64::NAN, -1.0], extra: vec![] };
    assert!(e.violation() > 0.0 && e.violation().is_infinite());
    let pop = Nsga2 { population: 100, generations: 100, seed: 2, ..Default::default() }.run(&OsyNanConstraint);
    let front = pop.front();
    assert!(!front.is_empty());
    // OSY's front has a piece at x0 = 0 (and 1): without the fix, NaN-constraint designs count
    // as satisfied there and fill that part of the front.
    for ind in &front {
        assert!(ind.x[0] >= 2.0, "a design with a NaN constraint is on the front: x0 = {}", ind.x[0]);
    }
}

/// A trade-off over two stepped sizes (an engine by the 10 kW, a battery by the kWh) that
/// counts how often it is asked to evaluate each design.
struct SteppedSizes {
    calls: std::sync::Mutex<std::collections::BTreeMap<Vec<u64>, usize>>,
}

impl Problem for SteppedSizes {
    fn variables(&self) -> Vec<Variable> {
        vec![
            Variable::Stepped { low: 300.0, high: 405.0, step: 10.0 },
            Variable::Stepped { low: 0.0, high: 20.0, step: 1.0 },
        ]
    }
    fn n_objectives(&self) -> usize {
        2
    }
    fn evaluate(&self, x: &[f64]) -> Evaluation {
        *self.calls.lock().unwrap().entry(x.iter().map(|v| v.to_bits()).collect()).or_default() += 1;
        Evaluation { objectives: vec![x[0] + 5.0 * x[1], 1e5 / x[0] - 2.0 * x[1]], ..Default::default() }
    }
}

#[test]
fn stepped_sizes_stay_on_their_grid_and_each_design_is_evaluated_once() {
    let problem = SteppedSizes { calls: Default::default() };
    let nsga = Nsga2 { population: 12, generations: 40, seed: 5, ..Default::default() };
    let mut reported = 0;
    let pop = nsga.run_observed(&problem, |_, evaluated, _| reported += evaluated.len());
    let calls = problem.calls.lock().unwrap();
    // Grid: 300, 310, …, 400 (405 is not on it) × 0, 1, …, 20.
    for bits in calls.keys() {
        let (p, e) = (f64::from_bits(bits[0]), f64::from_bits(bits[1]));
        assert!((300.0..=400.0).contains(&p) && ((p - 300.0) / 10.0).fract() == 0.0, "engine {p} off the grid");
        assert!((0.0..=20.0).contains(&e) && e.fract() == 0.0, "battery {e} off the grid");
    }
    assert!(calls.values().all(|&n| n == 1), "a design evaluated twice: {calls:?}");
    assert_eq!(pop.evaluations, calls.len());
    assert_eq!(reported, calls.len(), "each evaluated design is reported once");
    assert_eq!(pop.evaluations + pop.repeats, 12 * 41, "every child is evaluated or repeated");
    assert!(pop.repeats > 0, "on an 11 × 21 grid 492 children must repeat designs");
    assert!(calls.len() <= 11 * 21);
    // The archive does not change what a seed gives.
    let again = Nsga2 { ..nsga }.run(&SteppedSizes { calls: Default::default() });
    assert_eq!(again, pop);
}

#[test]
fn a_stepped_value_snaps_to_the_nearest_grid_point_within_the_bounds() {
    let v = Variable::Stepped { low: 1.0, high: 12.0, step: 0.1 };
    assert_eq!(v.snap(1.04), 1.0);
    assert_eq!(v.snap(1.06), 1.0 + 1.0 * 0.1);
    assert_eq!(v.snap(11.99), 1.0 + 110.0 * 0.1, "the last grid point at or below high");
    assert_eq!(v.snap(0.0), 1.0);
    assert_eq!(v.snap(99.0), 1.0 + 110.0 * 0.1);
    let w = Variable::Stepped { low: 300.0, high: 405.0, step: 10.0 };
    assert_eq!(w.snap(404.0), 400.0, "405 is not on the grid: 400 is its last point");
    assert_eq!(Variable::Real { low: 0.0, high: 1.0 }.snap(0.123), 0.123);
}

/// Each evaluated design and the `extra` it was started from.
type Started = Vec<(Vec<f64>, Option<Vec<f64>>)>;

/// A problem whose `extra` is its design, accepted as a warm start where x₀ < 0.7, and which
/// records the `extra` each evaluation was started from.
struct WarmRecorder {
    started: std::sync::Mutex<Started>,
}

impl Problem for WarmRecorder {
    fn variables(&self) -> Vec<Variable> {
        // Bounds of different scales, so that an unscaled distance would choose otherwise.
        vec![
            Variable::Real { low: 0.0, high: 1.0 },
            Variable::Real { low: 0.0, high: 100.0 },
            Variable::Choice { n: 2 },
        ]
    }
    fn n_objectives(&self) -> usize {
        2
    }
    fn evaluate(&self, x: &[f64]) -> Evaluation {
        let f2 = (1.0 + x[1] / 100.0 + x[2]) * (1.0 - x[0].sqrt());
        Evaluation { objectives: vec![x[0], f2], constraints: vec![], extra: x.to_vec() }
    }
    fn evaluate_warm(&self, x: &[f64], warm: Option<&[f64]>) -> Evaluation {
        self.started.lock().unwrap().push((x.to_vec(), warm.map(<[f64]>::to_vec)));
        self.evaluate(x)
    }
    fn warm_starts(&self, extra: &[f64]) -> bool {
        extra[0] < 0.7
    }
}

#[test]
fn a_child_starts_from_the_nearest_accepted_design_of_an_earlier_generation() {
    let problem = WarmRecorder { started: Default::default() };
    let nsga = Nsga2 { population: 24, generations: 12, seed: 5, ..Default::default() };
    let mut generations: Vec<Vec<Vec<f64>>> = Vec::new();
    nsga.run_observed(&problem, |_, evaluated, _| generations.push(evaluated.iter().map(|i| i.x.clone()).collect()));
    let started = problem.started.into_inner().unwrap();
    let scaled = |a: &[f64], b: &[f64]| ((a[0] - b[0]) / 1.0).powi(2) + ((a[1] - b[1]) / 100.0).powi(2);
    let unscaled = |a: &[f64], b: &[f64]| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2);
    let nearest = |x: &[f64], pool: &[Vec<f64>], d: &dyn Fn(&[f64], &[f64]) -> f64| {
        let mut best: Option<(f64, Vec<f64>)> = None;
        for y in pool.iter().filter(|y| y[0] < 0.7 && y[2] == x[2]) {
            if best.as_ref().is_none_or(|(least, _)| d(x, y) < *least) {
                best = Some((d(x, y), y.clone()));
            }
        }
        best.map(|(_, y)| y)
    };
    let (mut checked, mut scaling_mattered) = (0, 0);
    let mut before: Vec<Vec<f64>> = Vec::new();
    for (g, designs) in generations.iter().enumerate() {
        for x in designs {
            let warm = &started.iter().find(|(y, _)| y == x).expect("every evaluation recorded").1;
            match nearest(x, &before, &scaled) {
                Some(y) => {
                    assert_eq!(warm.as_ref(), Some(&y), "generation {g}: design {x:?}");
                    checked += 1;
                    scaling_mattered += usize::from(nearest(x, &before, &unscaled) != Some(y));
                }
                // No accepted design yet with its choice: the first parent's (none at first).
                None if g == 0 => assert_eq!(*warm, None),
                None => assert!(warm.is_some(), "generation {g}: a child without its parent's extra"),
            }
        }
        before.extend(designs.iter().cloned());
    }
    assert!(checked > 100, "only {checked} children checked");
    assert!(scaling_mattered > 0, "no child where scaling the variables chose another design");
}

/// A plane in the variables of [`WarmRecorder`], at scales of its bounds: what a smoothly
/// varying converged state stands for.
fn plane(x: &[f64]) -> f64 {
    2.0 + 3.0 * x[0] - 0.04 * x[1] + 0.5 * x[2]
}

/// [`WarmRecorder`] with `extra` = the design, the plane at it and its square; the plane is
/// fitted, the square is not.
struct FittedRecorder(WarmRecorder);

impl Problem for FittedRecorder {
    fn variables(&self) -> Vec<Variable> {
        self.0.variables()
    }
    fn n_objectives(&self) -> usize {
        2
    }
    fn evaluate(&self, x: &[f64]) -> Evaluation {
        let mut e = self.0.evaluate(x);
        e.extra.extend([plane(x), plane(x).powi(2)]);
        e
    }
    fn evaluate_warm(&self, x: &[f64], warm: Option<&[f64]>) -> Evaluation {
        self.0.started.lock().unwrap().push((x.to_vec(), warm.map(<[f64]>::to_vec)));
        self.evaluate(x)
    }
    fn warm_starts(&self, extra: &[f64]) -> bool {
        self.0.warm_starts(extra)
    }
    fn warm_fitted(&self) -> Vec<usize> {
        vec![3]
    }
}

#[test]
fn a_fitted_warm_start_is_exact_for_a_plane_and_the_rest_is_the_nearest_designs() {
    let problem = FittedRecorder(WarmRecorder { started: Default::default() });
    let nsga = Nsga2 { population: 24, generations: 12, seed: 5, ..Default::default() };
    let mut generations: Vec<Vec<Vec<f64>>> = Vec::new();
    nsga.run_observed(&problem, |_, evaluated, _| generations.push(evaluated.iter().map(|i| i.x.clone()).collect()));
    let started = problem.0.started.into_inner().unwrap();
    let scaled = |a: &[f64], b: &[f64]| (a[0] - b[0]).powi(2) + ((a[1] - b[1]) / 100.0).powi(2);
    let (mut exact, mut nearest_exact, mut checked) = (0, 0, 0);
    let mut before: Vec<Vec<f64>> = Vec::new();
    for designs in &generations {
        for x in designs {
            let pool: Vec<&Vec<f64>> = before.iter().filter(|y| y[0] < 0.7 && y[2] == x[2]).collect();
            let mut nearest: Option<&Vec<f64>> = None;
            for y in &pool {
                if nearest.is_none_or(|n| scaled(x, y) < scaled(x, n)) {
                    nearest = Some(y);
                }
            }
            let Some(nearest) = nearest else { continue };
            let warm = started.iter().find(|(y, _)| y == x).expect("every evaluation recorded").1.clone().unwrap();
            // The design's places and the square are the nearest design's, as they are.
            assert_eq!(&warm[..3], &nearest[..], "design {x:?}");
            assert_eq!(warm[4], plane(nearest).powi(2), "design {x:?}");
            // Two varying variables: a fit takes the nearest 3 · 3 of the design's choice.
            if pool.len() >= 9 {
                checked += 1;
                exact += usize::from((warm[3] - plane(x)).abs() < 1e-9);
                nearest_exact += usize::from((plane(nearest) - plane(x)).abs() < 1e-9);
            } else {
                assert_eq!(warm[3], plane(nearest), "too few to fit: the nearest's, design {x:?}");
            }
        }
        before.extend(designs.iter().cloned());
    }
    assert!(checked > 100, "only {checked} children fitted");
    // Exact but where the child lies so far out that the fit is held to the neighbours' spread.
    assert!(exact * 10 >= checked * 9, "{exact} of {checked} children started on the plane");
    assert!(nearest_exact * 10 < checked, "the nearest design alone was on the plane for {nearest_exact} of {checked}");
}
