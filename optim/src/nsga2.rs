//! NSGA-II (Deb et al. 2002) with constraint domination ("feasibility first") in both the
//! tournament and the survival, as pymoo does it: a feasible design beats an infeasible one,
//! of two infeasible ones the smaller violation wins, of two feasible ones the better rank,
//! then the larger crowding distance.
//!
//! Operators: SBX crossover (η = 15, probability 0.9, each variable exchanged with probability
//! 0.5) and polynomial mutation (η = 20, probability 1/n per variable) for real variables;
//! uniform crossover and random reset for choices; stepped variables are put back on their
//! grid after both. Duplicates of designs already in the population are not admitted, and a
//! design met again later (one that had left the population) is not evaluated again: its
//! evaluation is taken from the run's archive of every design evaluated so far. Evaluation
//! runs in parallel (rayon); all random numbers are drawn in one thread from one seeded
//! generator, and the archive is filled between generations in the children's order, so the
//! same seed gives bit-identical results. A child is evaluated with the `extra` of the
//! nearest design evaluated in an earlier generation that the problem accepts as a warm start
//! (`Problem::warm_starts`; kept in evaluation order, the first of equals taken), else with
//! its first parent's; the places the problem names smooth (`Problem::warm_fitted`) from a
//! weighted least-squares plane through its nearest.

use std::collections::HashMap;

use rayon::prelude::*;

use crate::rng::Rng;
use crate::{Evaluation, Problem, Variable};

#[derive(Debug, Clone, PartialEq)]
pub struct Nsga2 {
    pub population: usize,
    pub generations: usize,
    pub seed: u64,
    pub crossover_probability: f64,
    pub sbx_eta: f64,
    /// Probability that SBX exchanges a given variable.
    pub sbx_variable_probability: f64,
    pub mutation_eta: f64,
    /// Per-variable mutation probability; `None` for 1/n.
    pub mutation_probability: Option<f64>,
    pub eliminate_duplicates: bool,
}

impl Default for Nsga2 {
    /// pymoo's defaults (`../shared/reference/anchors.md`).
    fn default() -> Nsga2 {
        Nsga2 {
            population: 100,
            generations: 100,
            seed: 1,
            crossover_probability: 0.9,
            sbx_eta: 15.0,
            sbx_variable_probability: 0.5,
            mutation_eta: 20.0,
            mutation_probability: None,
            eliminate_duplicates: true,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Individual {
    pub x: Vec<f64>,
    pub eval: Evaluation,
    pub violation: f64,
    /// Front index (0 = non-dominated among the feasible).
    pub rank: usize,
    pub crowding: f64,
}

impl Individual {
    pub fn feasible(&self) -> bool {
        self.violation <= 0.0
    }
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct Population {
    pub individuals: Vec<Individual>,
    /// Designs evaluated so far (each distinct design once).
    pub evaluations: usize,
    /// Children that repeated a design evaluated before and took its evaluation from the
    /// archive; `evaluations + repeats` is the population times the generations run.
    pub repeats: usize,
    pub generation: usize,
}

impl Population {
    /// The feasible non-dominated designs.
    pub fn front(&self) -> Vec<&Individual> {
        self.individuals.iter().filter(|i| i.rank == 0 && i.feasible()).collect()
    }

    pub fn front_objectives(&self) -> Vec<Vec<f64>> {
        self.front().iter().map(|i| i.eval.objectives.clone()).collect()
    }
}

/// `a` dominates `b` (minimisation). A NaN objective is the worst value there is: it is
/// dominated by any number and dominates nothing (plain comparisons with NaN are all false,
/// which would leave it never dominated).
pub fn dominates(a: &[f64], b: &[f64]) -> bool {
    let mut better = false;
    for (x, y) in a.iter().zip(b) {
        let (x, y) = (worst_if_nan(*x), worst_if_nan(*y));
        if x > y {
            return false;
        }
        if x < y {
            better = true;
        }
    }
    better
}

/// An objective as [`dominates`] compares it: NaN as the worst value there is.
fn worst_if_nan(v: f64) -> f64 {
    if v.is_nan() { f64::INFINITY } else { v }
}

/// Which of `points` no other point [`dominates`]: the same answer as testing every pair, in
/// O(n log n + n·f) for a front of f, not O(n²). In lexicographic order of the objectives
/// (NaN as the worst value, −0 as 0, as [`dominates`] compares) every point's dominators come
/// before it, and a dominated point is dominated by one on the front (dominance is
/// transitive): so each point is tested against the front found so far alone. Equal points
/// dominate nothing and are all kept.
pub fn non_dominated(points: &[&[f64]]) -> Vec<bool> {
    let lexicographic = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(&x, &y)| worst_if_nan(x).partial_cmp(&worst_if_nan(y)).unwrap_or(std::cmp::Ordering::Equal))
            .find(|o| o.is_ne())
            .unwrap_or(std::cmp::Ordering::Equal)
    };
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by(|&i, &j| lexicographic(points[i], points[j]));
    let mut front: Vec<usize> = Vec::new();
    let mut keep = vec![false; points.len()];
    for i in order {
        if !front.iter().any(|&f| dominates(points[f], points[i])) {
            front.push(i);
            keep[i] = true;
        }
    }
    keep
}

/// Constraint domination: feasibility first, then violation, then Pareto dominance.
pub fn constraint_dominates(a: &Individual, b: &Individual) -> bool {
    match (a.feasible(), b.feasible()) {
        (true, false) => true,
        (false, true) => false,
        (false, false) => a.violation < b.violation,
        (true, true) => dominates(&a.eval.objectives, &b.eval.objectives),
    }
}

impl Nsga2 {
    pub fn run<P: Problem>(&self, problem: &P) -> Population {
        self.run_with(problem, |_| {})
    }

    /// Run, calling `each_generation` after every survival (generation 0 is the initial one).
    pub fn run_with<P: Problem>(&self, problem: &P, mut each_generation: impl FnMut(&Population)) -> Population {
        self.run_observed(problem, |_, _, survivors| each_generation(survivors))
    }

    /// Run, calling `observe(generation, newly evaluated designs, survivors)` once per
    /// generation (generation 0: the initial population), in a deterministic order.
    pub fn run_observed<P: Problem>(
        &self,
        problem: &P,
        mut observe: impl FnMut(usize, &[Individual], &Population),
    ) -> Population {
        let vars = problem.variables();
        let mut rng = Rng::new(self.seed);
        let n = self.population.max(4);
        let mut xs: Vec<Vec<f64>> = Vec::with_capacity(n);
        let mut attempts = 0;
        while xs.len() < n {
            let x = random_design(&vars, &mut rng);
            attempts += 1;
            if !self.eliminate_duplicates || attempts > 100 * n || !xs.contains(&x) {
                xs.push(x);
            }
        }
        let xs: Vec<(Vec<f64>, Option<usize>)> = xs.into_iter().map(|x| (x, None)).collect();
        let mut archive = Archive::default();
        let mut warm = WarmStarts::new(problem, &vars);
        let mut pop =
            Population { individuals: evaluate(problem, xs, &[], &warm), evaluations: n, ..Default::default() };
        archive.add(&pop.individuals);
        warm.add(problem, &pop.individuals);
        assign_ranks(&mut pop.individuals);
        let initial = pop.individuals.clone();
        observe(0, &initial, &pop);
        let pm = self.mutation_probability.unwrap_or(1.0 / vars.len().max(1) as f64);
        for generation in 1..=self.generations {
            // Each child remembers its first parent, whose state warm-starts its evaluation.
            let mut children: Vec<(Vec<f64>, Option<usize>)> = Vec::with_capacity(n);
            let mut attempts = 0;
            while children.len() < n {
                let a = tournament(&pop.individuals, &mut rng);
                let b = tournament(&pop.individuals, &mut rng);
                let (mut c1, mut c2) = self.crossover(&vars, &pop.individuals[a].x, &pop.individuals[b].x, &mut rng);
                self.mutate(&vars, &mut c1, pm, &mut rng);
                self.mutate(&vars, &mut c2, pm, &mut rng);
                for mut c in [c1, c2] {
                    for (v, x) in vars.iter().zip(c.iter_mut()) {
                        *x = v.snap(*x);
                    }
                    attempts += 1;
                    let duplicate = self.eliminate_duplicates
                        && (pop.individuals.iter().any(|i| i.x == c) || children.iter().any(|(x, _)| *x == c));
                    if children.len() < n && (!duplicate || attempts > 100 * n) {
                        children.push((c, Some(a)));
                    }
                }
            }
            // Designs met before take their evaluation from the archive; the rest are evaluated.
            let known: Vec<Option<Evaluation>> = children.iter().map(|(x, _)| archive.get(x)).collect();
            let fresh: Vec<(Vec<f64>, Option<usize>)> =
                children.iter().zip(&known).filter(|(_, k)| k.is_none()).map(|(c, _)| c.clone()).collect();
            let evaluated = evaluate(problem, fresh, &pop.individuals, &warm);
            archive.add(&evaluated);
            warm.add(problem, &evaluated);
            let mut fresh = evaluated.iter();
            let offspring: Vec<Individual> = children
                .into_iter()
                .zip(known)
                .map(|((x, _), k)| match k {
                    Some(eval) => individual(x, eval),
                    None => fresh.next().expect("one evaluation per new design").clone(),
                })
                .collect();
            let mut all = std::mem::take(&mut pop.individuals);
            all.extend(offspring);
            pop.evaluations += evaluated.len();
            pop.repeats += n - evaluated.len();
            pop.individuals = survive(all, n);
            pop.generation = generation;
            observe(generation, &evaluated, &pop);
        }
        pop
    }

    fn crossover(&self, vars: &[Variable], p1: &[f64], p2: &[f64], rng: &mut Rng) -> (Vec<f64>, Vec<f64>) {
        let (mut c1, mut c2) = (p1.to_vec(), p2.to_vec());
        if rng.uniform() >= self.crossover_probability {
            return (c1, c2);
        }
        for (i, v) in vars.iter().enumerate() {
            match *v {
                Variable::Real { low, high } | Variable::Stepped { low, high, .. } => {
                    if rng.uniform() >= self.sbx_variable_probability || (p1[i] - p2[i]).abs() <= 1e-14 {
                        continue;
                    }
                    let (y1, y2) = if p1[i] < p2[i] { (p1[i], p2[i]) } else { (p2[i], p1[i]) };
                    let eta = self.sbx_eta;
                    let u = rng.uniform();
                    let spread = |beta: f64| {
                        let alpha = 2.0 - beta.powf(-(eta + 1.0));
                        if u <= 1.0 / alpha {
                            (u * alpha).powf(1.0 / (eta + 1.0))
                        } else {
                            (1.0 / (2.0 - u * alpha)).powf(1.0 / (eta + 1.0))
                        }
                    };
                    let d = y2 - y1;
                    let b1 = spread(1.0 + 2.0 * (y1 - low) / d);
                    let b2 = spread(1.0 + 2.0 * (high - y2) / d);
                    let mut a = (0.5 * ((y1 + y2) - b1 * d)).clamp(low, high);
                    let mut b = (0.5 * ((y1 + y2) + b2 * d)).clamp(low, high);
                    if rng.uniform() < 0.5 {
                        std::mem::swap(&mut a, &mut b);
                    }
                    c1[i] = a;
                    c2[i] = b;
                }
                Variable::Choice { .. } => {
                    if rng.uniform() < 0.5 {
                        c1[i] = p2[i];
                        c2[i] = p1[i];
                    }
                }
            }
        }
        (c1, c2)
    }

    fn mutate(&self, vars: &[Variable], x: &mut [f64], pm: f64, rng: &mut Rng) {
        for (i, v) in vars.iter().enumerate() {
            if rng.uniform() >= pm {
                continue;
            }
            match *v {
                Variable::Real { low, high } | Variable::Stepped { low, high, .. } => {
                    let range = high - low;
                    if range <= 0.0 {
                        continue;
                    }
                    let y = x[i];
                    let (d1, d2) = ((y - low) / range, (high - y) / range);
                    let power = 1.0 / (self.mutation_eta + 1.0);
                    let u = rng.uniform();
                    let dq = if u < 0.5 {
                        let val = 2.0 * u + (1.0 - 2.0 * u) * (1.0 - d1).powf(self.mutation_eta + 1.0);
                        val.powf(power) - 1.0
                    } else {
                        let val = 2.0 * (1.0 - u) + 2.0 * (u - 0.5) * (1.0 - d2).powf(self.mutation_eta + 1.0);
                        1.0 - val.powf(power)
                    };
                    x[i] = (y + dq * range).clamp(low, high);
                }
                Variable::Choice { n } => x[i] = rng.below(n) as f64,
            }
        }
    }
}

fn random_design(vars: &[Variable], rng: &mut Rng) -> Vec<f64> {
    vars.iter()
        .map(|v| match *v {
            Variable::Real { low, high } | Variable::Stepped { low, high, .. } => {
                v.snap(low + (high - low) * rng.uniform())
            }
            Variable::Choice { n } => rng.below(n) as f64,
        })
        .collect()
}

/// Evaluate designs `(x, first parent)` in parallel, each warm-started from the nearest of
/// `warm`, else from its first parent.
fn evaluate<P: Problem>(
    problem: &P,
    xs: Vec<(Vec<f64>, Option<usize>)>,
    parents: &[Individual],
    warm: &WarmStarts,
) -> Vec<Individual> {
    xs.into_par_iter()
        .map(|(x, parent)| {
            let fitted = warm.start_for(&x);
            let from = match &fitted {
                Some(extra) => Some(extra.as_slice()),
                None => parent.map(|p| parents[p].eval.extra.as_slice()),
            };
            let eval = problem.evaluate_warm(&x, from);
            individual(x, eval)
        })
        .collect()
}

/// The designs evaluated so far that may warm-start a child (`Problem::warm_starts`), in
/// evaluation order: their variables and `extra`; how each variable enters the distance; and
/// the places of `extra` a child's warm start takes from a linear fit to its nearest
/// (`Problem::warm_fitted`).
struct WarmStarts {
    designs: Vec<(Vec<f64>, Vec<f64>)>,
    /// Per variable, how it enters the distance.
    axes: Vec<Axis>,
    /// The first variable that varies (`Scaled`) with its scale, and the designs in the
    /// order of its value (index order among equals): the search starts at a child's value
    /// and goes outwards, and stops on a side where that variable's term alone exceeds the
    /// k-th nearest's distance. `None` where no variable varies.
    lead: Option<(usize, f64)>,
    by_lead: Vec<usize>,
    fitted: Vec<usize>,
    /// How many nearest designs a child's start is taken from: 1, or 3(d + 1) to fit a plane
    /// in the d variables that vary.
    k: usize,
}

/// The first variable that varies, and its scale.
fn lead_of(axes: &[Axis]) -> Option<(usize, f64)> {
    axes.iter().enumerate().find_map(|(i, a)| match *a {
        Axis::Scaled(s) => Some((i, s)),
        Axis::Choice | Axis::Fixed => None,
    })
}

/// How a variable enters the warm starts' distance.
#[derive(Clone, Copy)]
enum Axis {
    /// Real or stepped with `high > low`: scaled by its range.
    Scaled(f64),
    /// A choice: a design with another one is no warm start.
    Choice,
    /// A fixed value: it does not enter.
    Fixed,
}

impl WarmStarts {
    fn new<P: Problem>(problem: &P, vars: &[Variable]) -> WarmStarts {
        let axes: Vec<Axis> = vars
            .iter()
            .map(|v| match v.bounds() {
                Some((low, high)) if high > low => Axis::Scaled(high - low),
                Some(_) => Axis::Fixed,
                None => Axis::Choice,
            })
            .collect();
        let fitted = problem.warm_fitted();
        let varying = axes.iter().filter(|a| matches!(a, Axis::Scaled(_))).count();
        let k = if fitted.is_empty() { 1 } else { 3 * (varying + 1) };
        WarmStarts { designs: Vec::new(), lead: lead_of(&axes), axes, by_lead: Vec::new(), fitted, k }
    }

    fn add<P: Problem>(&mut self, problem: &P, evaluated: &[Individual]) {
        let accepted = evaluated.iter().filter(|i| problem.warm_starts(&i.eval.extra));
        self.designs.extend(accepted.map(|i| (i.x.clone(), i.eval.extra.clone())));
        self.order_by_lead();
    }

    /// `by_lead` for the designs as they are now.
    fn order_by_lead(&mut self) {
        if let Some((l, _)) = self.lead {
            let designs = &self.designs;
            self.by_lead = (0..designs.len()).collect();
            self.by_lead.sort_by(|&a, &b| designs[a].0[l].total_cmp(&designs[b].0[l]).then(a.cmp(&b)));
        }
    }

    /// Design `index` among the `k` nearest to `x` so far (`near`, sorted by distance, then
    /// evaluation order): its place there, or nothing where it is no nearer than the k-th.
    fn consider(&self, x: &[f64], index: usize, near: &mut Vec<(f64, usize)>) {
        let k = self.k;
        // A design whose partial sum already exceeds the k-th nearest's distance is no
        // nearer in full (the terms are not negative): left there. (Until k are known, NaN:
        // no sum exceeds it.) An equal one may still come first by its evaluation order.
        let farthest = if near.len() == k { near[k - 1].0 } else { f64::NAN };
        let mut d = 0.0;
        for ((a, b), axis) in x.iter().zip(&self.designs[index].0).zip(&self.axes) {
            match *axis {
                Axis::Scaled(s) => {
                    d += ((a - b) / s).powi(2);
                    if d > farthest {
                        return;
                    }
                }
                Axis::Choice if a != b => return,
                Axis::Choice | Axis::Fixed => {}
            }
        }
        let at = near.partition_point(|&(e, i)| e < d || (e == d && i < index));
        if at < k {
            near.insert(at, (d, index));
            near.truncate(k);
        }
    }

    /// The `k` nearest designs to `x` with their squared scaled distances, by (distance,
    /// evaluation order): as a scan of every design in evaluation order finds them, without
    /// reaching those whose lead variable alone puts them farther than the k-th nearest.
    /// (The lead term is one of the distance's non-negative terms, and a rounded sum is
    /// never below one of its terms, so a design beyond that bound cannot enter; the term
    /// grows monotonically away from `x`'s value, so neither can any beyond it.)
    fn nearest(&self, x: &[f64]) -> Vec<(f64, usize)> {
        let mut near: Vec<(f64, usize)> = Vec::with_capacity(self.k + 1);
        let Some((l, s)) = self.lead else {
            for index in 0..self.designs.len() {
                self.consider(x, index, &mut near);
            }
            return near;
        };
        let term = |index: usize| ((x[l] - self.designs[index].0[l]) / s).powi(2);
        let order = &self.by_lead;
        let split = order.partition_point(|&i| self.designs[i].0[l] < x[l]);
        let (mut below, mut above) = (split, split);
        loop {
            // A side is done once its next design's lead term exceeds the k-th distance.
            let open = |t: &f64| near.len() < self.k || *t <= near[self.k - 1].0;
            let down = (below > 0).then(|| term(order[below - 1])).filter(open);
            let up = (above < order.len()).then(|| term(order[above])).filter(open);
            match (down, up) {
                (Some(a), Some(b)) if a <= b => {
                    below -= 1;
                    self.consider(x, order[below], &mut near);
                }
                (_, Some(_)) => {
                    self.consider(x, order[above], &mut near);
                    above += 1;
                }
                (Some(_), None) => {
                    below -= 1;
                    self.consider(x, order[below], &mut near);
                }
                (None, None) => return near,
            }
        }
    }

    /// The `extra` a child `x` starts from: the nearest design's (the least sum of squared
    /// differences of the variables, each scaled to its bounds, among those whose choices are
    /// `x`'s; the first of equals), its fitted places from a weighted linear fit to the
    /// nearest `3(d + 1)` (d: the variables that vary) where that many are known and those
    /// places finite in all of them. `None` where no design has `x`'s choices.
    fn start_for(&self, x: &[f64]) -> Option<Vec<f64>> {
        let k = self.k;
        let near = self.nearest(x);
        let &(_, first) = near.first()?;
        let mut extra = self.designs[first].1.clone();
        if near.len() < k || self.fitted.is_empty() {
            return Some(extra);
        }
        // Offsets of the neighbours from x in the varying variables, scaled.
        let rows: Vec<Vec<f64>> = near
            .iter()
            .map(|&(_, i)| {
                let y = &self.designs[i].0;
                x.iter()
                    .zip(y)
                    .zip(&self.axes)
                    .filter_map(|((a, b), axis)| match *axis {
                        Axis::Scaled(s) => Some((b - a) / s),
                        Axis::Choice | Axis::Fixed => None,
                    })
                    .collect()
            })
            .collect();
        // Each weighted by the inverse of its squared distance (the nearest count most).
        let weights: Vec<f64> = near.iter().map(|&(d, _)| 1.0 / (d + 1e-12)).collect();
        let Some(weights) = local_linear_weights(&rows, &weights) else { return Some(extra) };
        for &j in &self.fitted {
            let values: Vec<f64> =
                near.iter().map(|&(_, i)| self.designs[i].1.get(j).copied().unwrap_or(f64::NAN)).collect();
            if values.iter().any(|v| !v.is_finite()) {
                continue;
            }
            let (lo, hi) = values.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| (l.min(v), h.max(v)));
            let fit: f64 = weights.iter().zip(&values).map(|(w, v)| w * v).sum();
            // No further out than the neighbours' own spread beyond them.
            extra[j] = fit.clamp(lo - (hi - lo), hi + (hi - lo));
        }
        Some(extra)
    }
}

/// The weights `w` (Σ w = 1) that give a weighted least-squares plane's value at the origin
/// from values at the points `rows` (offsets from it), each point weighted by `om`:
/// `f(0) ≈ Σ wᵢ fᵢ` for f fitted as a + b·z. A small
/// ridge on the slopes keeps a direction the points do not span at a slope of zero (the
/// nearest values' mean along it). `None` where the system cannot be solved.
fn local_linear_weights(rows: &[Vec<f64>], om: &[f64]) -> Option<Vec<f64>> {
    debug_assert_eq!(rows.len(), om.len());
    let d = rows.first()?.len();
    let n = d + 1;
    // Normal matrix AᵀΩA + λ·diag(0, 1, …, 1), A's rows (1, z), Ω = diag(om).
    let mut m = vec![0.0; n * n];
    for (z, o) in rows.iter().zip(om) {
        let a = |c: usize| if c == 0 { 1.0 } else { z[c - 1] };
        for r in 0..n {
            for c in 0..n {
                m[r * n + c] += o * a(r) * a(c);
            }
        }
    }
    // The ridge relative to the slopes' largest diagonal: it biases a spanned direction's
    // slope by about 1e-12 of itself.
    let ridge = 1e-12 * (1..n).map(|r| m[r * n + r]).fold(0.0, f64::max);
    for r in 1..n {
        m[r * n + r] += ridge;
    }
    // Solve M u = e₀ (Gaussian elimination, partial pivoting); then wᵢ = omᵢ·u·(1, zᵢ).
    let mut u = vec![0.0; n];
    u[0] = 1.0;
    for col in 0..n {
        let pivot = (col..n).max_by(|&a, &b| m[a * n + col].abs().total_cmp(&m[b * n + col].abs()))?;
        if m[pivot * n + col].abs() < 1e-300 {
            return None;
        }
        if pivot != col {
            for c in 0..n {
                m.swap(col * n + c, pivot * n + c);
            }
            u.swap(col, pivot);
        }
        for r in col + 1..n {
            let f = m[r * n + col] / m[col * n + col];
            for c in col..n {
                m[r * n + c] -= f * m[col * n + c];
            }
            u[r] -= f * u[col];
        }
    }
    for col in (0..n).rev() {
        let tail: f64 = (col + 1..n).map(|c| m[col * n + c] * u[c]).sum();
        u[col] = (u[col] - tail) / m[col * n + col];
    }
    let w: Vec<f64> =
        rows.iter().zip(om).map(|(z, o)| o * (u[0] + z.iter().zip(&u[1..]).map(|(a, b)| a * b).sum::<f64>())).collect();
    w.iter().all(|w| w.is_finite()).then_some(w)
}

fn individual(x: Vec<f64>, eval: Evaluation) -> Individual {
    let violation = eval.violation();
    Individual { x, eval, violation, rank: 0, crowding: 0.0 }
}

/// Every design evaluated in a run, by the bits of its variables: the first evaluation of a
/// design is the one kept.
#[derive(Default)]
struct Archive(HashMap<Vec<u64>, Evaluation>);

impl Archive {
    fn key(x: &[f64]) -> Vec<u64> {
        x.iter().map(|v| v.to_bits()).collect()
    }

    fn get(&self, x: &[f64]) -> Option<Evaluation> {
        self.0.get(&Self::key(x)).cloned()
    }

    fn add(&mut self, evaluated: &[Individual]) {
        for i in evaluated {
            self.0.entry(Self::key(&i.x)).or_insert_with(|| i.eval.clone());
        }
    }
}

/// Binary tournament by constraint domination, rank and crowding.
fn tournament(pop: &[Individual], rng: &mut Rng) -> usize {
    let a = rng.below(pop.len());
    let b = rng.below(pop.len());
    let (x, y) = (&pop[a], &pop[b]);
    let better = match (x.feasible(), y.feasible()) {
        (true, false) => a,
        (false, true) => b,
        (false, false) => {
            if x.violation <= y.violation {
                a
            } else {
                b
            }
        }
        (true, true) => {
            if x.rank != y.rank {
                if x.rank < y.rank { a } else { b }
            } else if x.crowding >= y.crowding {
                a
            } else {
                b
            }
        }
    };
    better
}

/// Fronts by constraint domination: feasible designs by non-dominated sorting; infeasible ones
/// after them, one front each, by increasing violation. Returns the fronts as index lists.
fn fronts(pop: &[Individual]) -> Vec<Vec<usize>> {
    let feasible: Vec<usize> = (0..pop.len()).filter(|&i| pop[i].feasible()).collect();
    let mut out = Vec::new();
    // Fast non-dominated sort on the feasible designs.
    let m = feasible.len();
    let mut dominated_by: Vec<Vec<usize>> = vec![Vec::new(); m];
    let mut count = vec![0usize; m];
    for a in 0..m {
        for b in (a + 1)..m {
            let (oa, ob) = (&pop[feasible[a]].eval.objectives, &pop[feasible[b]].eval.objectives);
            if dominates(oa, ob) {
                dominated_by[a].push(b);
                count[b] += 1;
            } else if dominates(ob, oa) {
                dominated_by[b].push(a);
                count[a] += 1;
            }
        }
    }
    let mut current: Vec<usize> = (0..m).filter(|&a| count[a] == 0).collect();
    while !current.is_empty() {
        let mut next = Vec::new();
        for &a in &current {
            for &b in &dominated_by[a] {
                count[b] -= 1;
                if count[b] == 0 {
                    next.push(b);
                }
            }
        }
        next.sort_unstable();
        out.push(current.iter().map(|&a| feasible[a]).collect());
        current = next;
    }
    let mut infeasible: Vec<usize> = (0..pop.len()).filter(|&i| !pop[i].feasible()).collect();
    infeasible.sort_by(|&a, &b| pop[a].violation.total_cmp(&pop[b].violation).then(a.cmp(&b)));
    out.extend(infeasible.into_iter().map(|i| vec![i]));
    out
}

fn crowding(pop: &mut [Individual], front: &[usize]) {
    for &i in front {
        pop[i].crowding = 0.0;
    }
    if front.len() <= 2 {
        for &i in front {
            pop[i].crowding = f64::INFINITY;
        }
        return;
    }
    let k = pop[front[0]].eval.objectives.len();
    let mut order = front.to_vec();
    for obj in 0..k {
        order.sort_by(|&a, &b| pop[a].eval.objectives[obj].total_cmp(&pop[b].eval.objectives[obj]).then(a.cmp(&b)));
        let lo = pop[order[0]].eval.objectives[obj];
        let hi = pop[order[order.len() - 1]].eval.objectives[obj];
        pop[order[0]].crowding = f64::INFINITY;
        pop[order[order.len() - 1]].crowding = f64::INFINITY;
        if hi - lo <= 0.0 {
            continue;
        }
        for w in 1..order.len() - 1 {
            let d = (pop[order[w + 1]].eval.objectives[obj] - pop[order[w - 1]].eval.objectives[obj]) / (hi - lo);
            pop[order[w]].crowding += d;
        }
    }
}

/// Rank and crowding for a whole population (no truncation).
pub fn assign_ranks(pop: &mut [Individual]) {
    for (r, front) in fronts(pop).iter().enumerate() {
        for &i in front {
            pop[i].rank = r;
        }
        crowding(pop, front);
    }
}

/// Keep the best `n` of `all`: whole fronts while they fit, then the most crowded-apart of
/// the front that does not.
fn survive(mut all: Vec<Individual>, n: usize) -> Vec<Individual> {
    let fs = fronts(&all);
    let mut keep: Vec<usize> = Vec::with_capacity(n);
    for (r, front) in fs.iter().enumerate() {
        for &i in front {
            all[i].rank = r;
        }
        crowding(&mut all, front);
        if keep.len() + front.len() <= n {
            keep.extend(front);
        } else {
            let mut f = front.clone();
            f.sort_by(|&a, &b| all[b].crowding.total_cmp(&all[a].crowding).then(a.cmp(&b)));
            keep.extend(f.into_iter().take(n - keep.len()));
        }
        if keep.len() >= n {
            break;
        }
    }
    keep.sort_unstable();
    let mut taken: Vec<Option<Individual>> = all.into_iter().map(Some).collect();
    let mut out: Vec<Individual> = keep.into_iter().map(|i| taken[i].take().expect("each index once")).collect();
    // Crowding within the survivors' last front is recomputed for the next tournament.
    assign_ranks(&mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::{Axis, WarmStarts, dominates, lead_of, local_linear_weights, non_dominated};
    use crate::rng::Rng;

    #[test]
    fn the_pruned_search_finds_the_nearest_as_a_scan_of_all_does() {
        // Designs on a coarse grid (equal distances, equal designs), with a choice and a fixed
        // variable among scaled ones: the k nearest by (distance, evaluation order) as sorting
        // every design's full distance gives them.
        let mut rng = Rng::new(11);
        for case in 0..300 {
            let mut axes = vec![Axis::Scaled(1.0 + rng.below(4) as f64), Axis::Scaled(0.5)];
            match case % 4 {
                0 => axes.insert(0, Axis::Choice),
                1 => axes.push(Axis::Fixed),
                2 => axes.insert(1, Axis::Scaled(3.0)),
                _ => {}
            }
            let grid = |rng: &mut Rng| rng.below(7) as f64 * 0.5;
            let n = rng.below(150);
            let designs: Vec<(Vec<f64>, Vec<f64>)> = (0..n)
                .map(|_| {
                    (
                        axes.iter()
                            .map(|a| if matches!(a, Axis::Choice) { rng.below(2) as f64 } else { grid(&mut rng) })
                            .collect(),
                        vec![],
                    )
                })
                .collect();
            let k = 1 + rng.below(12);
            let mut warm = WarmStarts {
                designs: designs.clone(),
                lead: lead_of(&axes),
                axes: axes.clone(),
                by_lead: vec![],
                fitted: vec![],
                k,
            };
            warm.order_by_lead();
            let x: Vec<f64> = axes
                .iter()
                .map(|a| {
                    if matches!(a, Axis::Choice) {
                        rng.below(2) as f64
                    } else {
                        grid(&mut rng) + 0.25 * rng.below(2) as f64
                    }
                })
                .collect();
            let mut all: Vec<(f64, usize)> = designs
                .iter()
                .enumerate()
                .filter(|(_, (y, _))| {
                    x.iter().zip(y).zip(&axes).all(|((a, b), ax)| !matches!(ax, Axis::Choice) || a == b)
                })
                .map(|(i, (y, _))| {
                    let d = x.iter().zip(y).zip(&axes).fold(0.0, |d, ((a, b), ax)| match ax {
                        Axis::Scaled(s) => d + ((a - b) / s).powi(2),
                        _ => d,
                    });
                    (d, i)
                })
                .collect();
            all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            all.truncate(k);
            assert_eq!(warm.nearest(&x), all, "case {case}: x {x:?}, k {k}, designs {designs:?}");
        }
    }

    #[test]
    fn the_sorted_front_is_every_pair_tested() {
        // Points on a coarse grid (many ties and equal points), with NaN, -0 and 0, in two to
        // four objectives: the kept set is the points no other point dominates, by definition.
        let mut rng = Rng::new(7);
        for case in 0..200 {
            let (n, m) = (1 + rng.below(120), 2 + case % 3);
            let points: Vec<Vec<f64>> = (0..n)
                .map(|_| {
                    (0..m)
                        .map(|_| match rng.below(20) {
                            0 => f64::NAN,
                            1 => -0.0,
                            _ => rng.below(6) as f64,
                        })
                        .collect()
                })
                .collect();
            let refs: Vec<&[f64]> = points.iter().map(|p| p.as_slice()).collect();
            let by_pairs: Vec<bool> = refs.iter().map(|a| !refs.iter().any(|b| dominates(b, a))).collect();
            assert_eq!(non_dominated(&refs), by_pairs, "case {case}: {points:?}");
            assert!(by_pairs.iter().any(|&k| k), "a nonempty set has a front");
        }
    }

    #[test]
    fn local_linear_weights_reproduce_a_plane_and_sum_to_one() {
        let rows = vec![vec![0.1, -0.2], vec![-0.3, 0.05], vec![0.2, 0.3], vec![-0.1, -0.1], vec![0.4, 0.0]];
        let om = [1.0, 2.0, 0.5, 4.0, 1.0];
        let w = local_linear_weights(&rows, &om).unwrap();
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        let f = |z: &[f64]| 1.5 - 2.0 * z[0] + 0.7 * z[1];
        let fit: f64 = w.iter().zip(&rows).map(|(w, z)| w * f(z)).sum();
        assert!((fit - 1.5).abs() < 1e-9, "{fit}");
    }

    #[test]
    fn a_direction_the_points_do_not_span_gets_no_slope() {
        // All points on z₁ = 0: the fit along z₀ is exact, z₁ enters nothing.
        let rows = vec![vec![0.1, 0.0], vec![-0.2, 0.0], vec![0.3, 0.0]];
        let w = local_linear_weights(&rows, &[1.0; 3]).unwrap();
        let fit: f64 = w.iter().zip(&rows).map(|(w, z)| w * (4.0 + 10.0 * z[0])).sum();
        assert!((fit - 4.0).abs() < 1e-9, "{fit}");
    }
}
