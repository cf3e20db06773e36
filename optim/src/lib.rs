//! # optim — multi-objective optimisation for torpa
//!
//! What it is for: finding Pareto-optimal designs — NSGA-II ([`nsga2`]) with constraint
//! domination in tournament and survival, SBX crossover and polynomial mutation for continuous
//! variables, uniform crossover and random reset for choices (mixed variables), duplicate
//! elimination, parallel evaluation (rayon) and bit-identical results for the same seed; and
//! the exact hypervolume for two and three objectives ([`hypervolume`]) to judge a front.
//! [`problems`] holds the standard test problems it is validated on (ZDT1–3, OSY).
//!
//! What it is not: it knows nothing of trains. The design framework that turns design
//! variables into a vehicle and runs the driving model lives in the `torpa` pipeline.
//!
//! Minimisation throughout; a constraint value `g ≤ 0` is satisfied.

pub mod hypervolume;
pub mod nsga2;
pub mod problems;
pub mod rng;

pub use nsga2::{Individual, Nsga2, Population};

/// A design variable.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Variable {
    /// A continuous value in `[low, high]`.
    Real { low: f64, high: f64 },
    /// A value in `[low, high]` on the grid `low + k·step` (a size bought in steps: an engine
    /// by the 10 kW, a battery by the kWh). Crossed and mutated as a real value, then put on
    /// the nearest grid point within the bounds (pymoo's rounding repair), so that designs a
    /// buyer could not tell apart are one design, evaluated once.
    Stepped { low: f64, high: f64, step: f64 },
    /// One of `n` choices, encoded as 0, 1, …, n − 1 (an architecture, a component type).
    Choice { n: usize },
}

impl Variable {
    /// The bounds of a real or stepped variable; `None` for a choice.
    pub fn bounds(&self) -> Option<(f64, f64)> {
        match *self {
            Variable::Real { low, high } | Variable::Stepped { low, high, .. } => Some((low, high)),
            Variable::Choice { .. } => None,
        }
    }

    /// `x` as this variable can take it: a stepped value on the nearest grid point within the
    /// bounds (computed as `low + k·step`, so that equal designs have equal bits); others as
    /// they are.
    pub fn snap(&self, x: f64) -> f64 {
        match *self {
            Variable::Stepped { low, high, step } if step > 0.0 => {
                let last = ((high - low) / step + 1e-9).floor().max(0.0);
                low + ((x - low) / step).round().clamp(0.0, last) * step
            }
            _ => x,
        }
    }
}

/// The objectives and constraint values of one design.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Evaluation {
    /// To be minimised.
    pub objectives: Vec<f64>,
    /// Satisfied when ≤ 0; the violation is Σ max(0, g).
    pub constraints: Vec<f64>,
    /// Further numbers the problem wants kept with the design (metrics, diagnostics); the
    /// optimiser carries them along and never looks at them.
    pub extra: Vec<f64>,
}

impl Evaluation {
    /// Σ max(0, g) over the constraints. A design the problem could not judge never wins: a
    /// NaN constraint counts as violated without bound (`f64::max` alone would take NaN as
    /// satisfied), and so does an objective that is not finite (NaN, ±∞). Such a design is
    /// infeasible with an infinite violation, so it ranks behind every design with finite
    /// objectives and never enters a front, a tournament win over a judged design, or the
    /// crowding distance (where a NaN would turn its neighbours' distances to NaN).
    pub fn violation(&self) -> f64 {
        if self.objectives.iter().any(|f| !f.is_finite()) || self.constraints.iter().any(|g| g.is_nan()) {
            return f64::INFINITY;
        }
        self.constraints.iter().map(|g| g.max(0.0)).sum()
    }
}

/// What the optimiser optimises.
pub trait Problem: Sync {
    fn variables(&self) -> Vec<Variable>;
    fn n_objectives(&self) -> usize;
    fn evaluate(&self, x: &[f64]) -> Evaluation;
    /// Evaluate a child with the `extra` of a design evaluated before at hand, for a warm
    /// start (an inner loop may begin from that design's converged state): the nearest
    /// design evaluated in an earlier generation that [`warm_starts`](Self::warm_starts)
    /// accepts, else the child's first parent. Must give the same result as `evaluate` up to
    /// the inner loop's tolerance; by default it is `evaluate`.
    fn evaluate_warm(&self, x: &[f64], _warm_extra: Option<&[f64]>) -> Evaluation {
        self.evaluate(x)
    }
    /// Whether a design evaluated so far, by its `extra`, may warm-start a child (an inner
    /// loop that converged may; one that failed may not). A child starts from the nearest of
    /// those — its variables scaled to their bounds, its choices the same — so that an inner
    /// loop begins as close to its answer as the run knows (in torpa's design framework, a
    /// 100 × 100 run's designs with a storage needed a second inner-loop run in 3,206 of
    /// 4,901 cases from their first parent's state, in 1,510 of 4,927 from the nearest's).
    /// By default none may, and a child has its first parent's `extra`.
    fn warm_starts(&self, _extra: &[f64]) -> bool {
        false
    }
    /// The places of `extra` that vary smoothly with the variables (an inner loop's converged
    /// state): a child's warm start takes them from a least-squares plane through its
    /// `3(d + 1)` nearest accepted designs (d: the variables that vary; each weighted by the
    /// inverse of its squared distance), evaluated at the child, no further out than their
    /// spread beyond them — the rest of `extra` is the
    /// nearest's. By default none: the nearest's `extra` as it is.
    fn warm_fitted(&self) -> Vec<usize> {
        Vec::new()
    }
}
