//! Automatic drive control (ADC): the virtual driver (paper, 3.1.2).
//!
//! The three driving strategies:
//! 1. **minimum time** — maximum tractive effort (limited by P_max and adhesion) up to the
//!    envelope, hold it, brake on the braking curves;
//! 2. **timed, constant speed** — the same with the envelope capped at a constant `v_target`,
//!    solved so that the section's track time is met;
//! 3. **timed, coast and cruise** — accelerate to the envelope, coast until the speed has
//!    fallen to `v_cruise`, cruise there, brake; `v_cruise` solved so the track time is met.
//!
//! Each with torpa's rules (service braking, strategy 3 up to 1.25 v_cruise) or the paper's
//! (`SimOptions::brake`, `coast_band`, `traction_share`; README "Driving strategies").
//!
//! One step integrates the equation of motion with Heun's method (max effort or coasting) or,
//! where that would exceed the envelope, follows the envelope exactly (cruise or brake). The
//! last step before a stop is shortened so that the train stops on the station point.

use std::str::FromStr;

use crate::envelope::Envelope;
use crate::physics::{G, adhesion_coefficient, per_step};
use crate::profile::SectionProfile;
use crate::vehicle::Vehicle;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Strategy {
    MinimumTime,
    ConstantSpeed,
    CoastCruise,
}

impl Strategy {
    pub fn name(self) -> &'static str {
        match self {
            Strategy::MinimumTime => "min-time",
            Strategy::ConstantSpeed => "constant-speed",
            Strategy::CoastCruise => "coast-cruise",
        }
    }
    pub fn is_timed(self) -> bool {
        self != Strategy::MinimumTime
    }
}

impl FromStr for Strategy {
    type Err = String;
    fn from_str(s: &str) -> Result<Strategy, String> {
        match s {
            "min-time" | "minimum-time" | "1" => Ok(Strategy::MinimumTime),
            "constant-speed" | "timed" | "2" => Ok(Strategy::ConstantSpeed),
            "coast-cruise" | "timed-coast" | "3" => Ok(Strategy::CoastCruise),
            other => Err(format!(
                "unknown strategy {other:?}: expected min-time (1), constant-speed (2) or coast-cruise (3)"
            )),
        }
    }
}

/// The driving dynamic condition, as the paper's ADC defines it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[repr(u8)]
pub enum DrivingState {
    #[default]
    Standstill = 0,
    Accelerate = 1,
    Cruise = 2,
    Coast = 3,
    Brake = 4,
}

impl DrivingState {
    pub fn name(self) -> &'static str {
        match self {
            DrivingState::Standstill => "standstill",
            DrivingState::Accelerate => "accelerate",
            DrivingState::Cruise => "cruise",
            DrivingState::Coast => "coast",
            DrivingState::Brake => "brake",
        }
    }
}

/// Forces acting on the train, N. Resistances are positive when they oppose motion; the
/// gradient force is the paper's F_N (negative uphill).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Forces {
    pub traction_n: f64,
    pub brake_n: f64,
    pub gradient_n: f64,
    pub rolling_n: f64,
    pub bearing_n: f64,
    pub drag_n: f64,
    pub curve_n: f64,
}

impl Forces {
    /// Sum of resistances (gradient counted as resistance: −F_N).
    pub fn resistance_n(&self) -> f64 {
        self.rolling_n + self.bearing_n + self.drag_n + self.curve_n - self.gradient_n
    }
    /// The mean of two parts of a step, each weighted by the distance it covers (so that each
    /// force's work over the step is the sum of the parts').
    fn weighted(a: &Forces, da: f64, b: &Forces, db: f64) -> Forces {
        let d = da + db;
        if d.is_nan() || d <= 0.0 {
            return *b;
        }
        let (wa, wb) = (da / d, db / d);
        let w = |x: f64, y: f64| wa * x + wb * y;
        Forces {
            traction_n: w(a.traction_n, b.traction_n),
            brake_n: w(a.brake_n, b.brake_n),
            gradient_n: w(a.gradient_n, b.gradient_n),
            rolling_n: w(a.rolling_n, b.rolling_n),
            bearing_n: w(a.bearing_n, b.bearing_n),
            drag_n: w(a.drag_n, b.drag_n),
            curve_n: w(a.curve_n, b.curve_n),
        }
    }
    fn mean(a: &Forces, b: &Forces) -> Forces {
        Forces {
            traction_n: 0.5 * (a.traction_n + b.traction_n),
            brake_n: 0.5 * (a.brake_n + b.brake_n),
            gradient_n: 0.5 * (a.gradient_n + b.gradient_n),
            rolling_n: 0.5 * (a.rolling_n + b.rolling_n),
            bearing_n: 0.5 * (a.bearing_n + b.bearing_n),
            drag_n: 0.5 * (a.drag_n + b.drag_n),
            curve_n: 0.5 * (a.curve_n + b.curve_n),
        }
    }
}

/// What the strategy asks of the driver in this section.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveParams {
    /// Strategy 3: the cruise speed after coasting; `INFINITY` for no coasting.
    pub cruise_mps: f64,
    /// The share of the largest tractive force the driver uses (1: max effort; the paper's
    /// strategies 2 and 3 drive with a traction force given as their parameter).
    pub traction_share: f64,
}

/// The driver's memory within a section (strategy 3's phases).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DriverPhase {
    coasting: bool,
    cruising: bool,
}

/// Result of one step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Step {
    pub dt_s: f64,
    pub s1: f64,
    pub v1: f64,
    /// Mean forces over the step (work = force × distance).
    pub forces: Forces,
    pub state: DrivingState,
    pub arrived: bool,
}

/// A step of steady cruise, kept to be repeated. Where the envelope is level at the train's
/// speed, the whole train stands on one subsection (so the gradient and curvature under it are
/// that subsection's own) and the bus offers the same power, a step on the envelope has the same
/// forces wherever it starts: the driver repeats the kept step instead of evaluating it again.
///
/// Invariant: a kept step is valid for any start `s0 ≥ from` with `s0 + reach < until`, at the
/// same speed, step length, power and phase — a repeated step is bit for bit the step
/// [`Adc::step`] would take there (a test drives every vehicle and strategy both ways).
#[derive(Debug, Clone, Copy, Default)]
pub struct Steady {
    kept: Option<Step>,
    v: f64,
    dt: f64,
    power_w: f64,
    phase: DriverPhase,
    from: f64,
    /// How far ahead of its start a step looks (the free step's predicted end), m.
    reach: f64,
    /// What the step's outcome turned on, for a power other than its own: the resistance at
    /// its start (the free step's), the envelope's speed (the step's mean speed is that of it
    /// and `v`) and the force needed to follow the envelope (below max effort, the force does
    /// not depend on the power).
    resistance_n: f64,
    envelope_mps: f64,
    needed_n: f64,
    /// [`Adc::effort_n`] at the step's speed and at its mean with the envelope's.
    effort_n: (f64, f64),
    until: f64,
    /// The envelope is level from `level.0` to `level.1` (the last look; a `Steady` serves
    /// one envelope, one section's drive).
    level: (f64, f64),
}

/// How many grid nodes ahead a steady cruise looks for the end of the level envelope at once
/// (2 km on the default grid; looked again from there).
const LEVEL_LOOK_NODES: usize = 1024;

/// The nearest share of a step at which an event ends it ([`Adc::on_level`],
/// [`Adc::meets_falling`]): nearer, the step goes on across it.
const EVENT_NEAREST: f64 = 1e-3;

impl Steady {
    /// The kept step's power at the wheel, traction and braking, W (as the drive loop works
    /// it out from the step's forces and mean speed).
    pub fn kept_wheel_w(&self) -> Option<(f64, f64)> {
        self.kept.map(|k| (k.forces.traction_n * self.v, k.forces.brake_n * self.v))
    }

    fn holds_at(&self, s0: f64, v0: f64, dt: f64, phase: &DriverPhase) -> bool {
        self.kept.is_some() && v0 == self.v && dt == self.dt && *phase == self.phase && s0 >= self.from
    }
}

/// Everything the driver needs to drive one section.
pub struct Adc<'a> {
    pub vehicle: &'a Vehicle,
    pub profile: &'a SectionProfile,
    pub envelope: &'a Envelope,
    pub params: DriveParams,
}

impl Adc<'_> {
    /// Resistances at speed `v` with the head at `s`.
    #[inline(always)]
    pub fn resistances(&self, v: f64, s: f64) -> Forces {
        let m = self.vehicle.mass_kg;
        let (sin, curve) = self.profile.train_slope(s);
        let (rolling, bearing, drag) = self.vehicle.resistance.parts(v);
        Forces {
            gradient_n: -m * G * sin,
            rolling_n: rolling,
            bearing_n: bearing,
            drag_n: drag,
            curve_n: m * G * curve * 1e-3,
            ..Default::default()
        }
    }

    /// Largest tractive force the driver uses at `v`: the effort diagram × the strategy's
    /// traction share, the power the bus can feed, adhesion.
    #[inline]
    pub fn max_traction_n(&self, v: f64, power_w: f64) -> f64 {
        power_limited(self.effort_n(v), v, power_w)
    }

    /// The largest tractive force at `v` before the bus's power enters: the effort diagram ×
    /// the strategy's traction share, adhesion.
    #[inline]
    fn effort_n(&self, v: f64) -> f64 {
        let adhesion = adhesion_coefficient(v) * self.vehicle.adhesive_mass_kg * G;
        (self.params.traction_share * self.vehicle.tractive_effort_n(v)).min(adhesion)
    }

    /// The first stage of Heun's step of `dt` at max effort (or coasting) from `(s0, v0)`:
    /// the forces at the start, the acceleration, and the predicted speed and position.
    #[inline(always)]
    fn predict(&self, s0: f64, v0: f64, dt: f64, power_w: f64, coasting: bool) -> (Forces, f64, f64, f64) {
        let mr = self.vehicle.inertial_mass_kg();
        let traction_n = if coasting { 0.0 } else { self.max_traction_n(v0, power_w) };
        let f0 = Forces { traction_n, ..self.resistances(v0, s0) };
        let a0 = (f0.traction_n - f0.resistance_n()) / mr;
        let vp = (v0 + a0 * dt).max(0.0);
        (f0, a0, vp, s0 + 0.5 * (v0 + vp) * dt)
    }

    /// The second stage: the mean of the forces at the start and at the prediction, kept so
    /// that the mean force times the mean speed stays within the power the bus can feed
    /// (lowering the force lowers the mean speed, so one correction suffices). The end
    /// position, speed and mean forces.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn correct(
        &self,
        s0: f64,
        v0: f64,
        dt: f64,
        power_w: f64,
        coasting: bool,
        f0: &Forces,
        vp: f64,
        sp: f64,
    ) -> (f64, f64, Forces) {
        let mr = self.vehicle.inertial_mass_kg();
        let traction_n = if coasting { 0.0 } else { self.max_traction_n(vp, power_w) };
        let fp = Forces { traction_n, ..self.resistances(vp, sp) };
        let mut mean = Forces::mean(f0, &fp);
        let mut v1 = (v0 + (mean.traction_n - mean.resistance_n()) / mr * dt).max(0.0);
        let vm = 0.5 * (v0 + v1);
        if mean.traction_n * vm > power_w {
            mean.traction_n = power_w / vm;
            v1 = (v0 + (mean.traction_n - mean.resistance_n()) / mr * dt).max(0.0);
        }
        (s0 + 0.5 * (v0 + v1) * dt, v1, mean)
    }

    /// One step of nominal length `dt` from `(s0, v0)`; `power_w` is the traction power the
    /// energy system can feed at the wheel this step. An event within the step (a level limit
    /// ends, a braking curve is met) ends it there, as does the station point.
    pub fn step(&self, s0: f64, v0: f64, dt: f64, power_w: f64, phase: &mut DriverPhase) -> Step {
        self.step_noting(s0, v0, dt, power_w, phase, None, true)
    }

    /// [`step`](Self::step), repeating the kept step of a steady cruise where it holds and
    /// keeping a new one where this step is one. `events`: whether an event may end the step
    /// early; without, it takes all of `dt` (but where it stops on the station point) — for a
    /// step whose length an event set, taken again at the power the power systems can feed
    /// in that shorter time, which must not end shorter still (where the envelope is not
    /// straight, the meeting found from a shorter look moves).
    #[allow(clippy::too_many_arguments)]
    pub fn step_steady(
        &self,
        s0: f64,
        v0: f64,
        dt: f64,
        power_w: f64,
        phase: &mut DriverPhase,
        steady: &mut Steady,
        events: bool,
    ) -> Step {
        if let Some(kept) = steady.kept
            && self.repeats(steady, s0, v0, dt, power_w, phase)
        {
            // As the envelope-following step computes them with v1 = v0.
            let s1 = (s0 + 0.5 * (v0 + v0) * dt).min(self.profile.length_m);
            return Step { s1, ..kept };
        }
        self.step_noting(s0, v0, dt, power_w, phase, Some(steady), events)
    }

    /// Whether the step from `(s0, v0)` with this step length, power and phase is the kept one.
    /// At another power, it is where the free step still overshoots the envelope and max
    /// effort still exceeds the force needed to follow it (the two places the power enters).
    #[inline]
    pub fn repeats(&self, steady: &Steady, s0: f64, v0: f64, dt: f64, power_w: f64, phase: &DriverPhase) -> bool {
        if !steady.holds_at(s0, v0, dt, phase) {
            return false;
        }
        if power_w == steady.power_w {
            return s0 + steady.reach < steady.until;
        }
        // The free step's prediction, as `predict` computes it (the efforts before the power
        // are the kept step's: the same speeds).
        let traction_n = if phase.coasting { 0.0 } else { power_limited(steady.effort_n.0, v0, power_w) };
        let a0 = (traction_n - steady.resistance_n) / self.vehicle.inertial_mass_kg();
        let vp = (v0 + a0 * dt).max(0.0);
        vp > steady.envelope_mps
            && s0 + 0.5 * (v0 + vp) * dt + 1.0 < steady.until
            && steady.needed_n <= power_limited(steady.effort_n.1, 0.5 * (v0 + steady.envelope_mps), power_w)
    }

    /// How many of the kept steady-cruise steps, up to `most`, follow one another from `s0`
    /// at the speed, step length and phase they were kept at, judged at the kept power: the
    /// last one starts `(n − 1)·v·dt` on and must still repeat. `None` where fewer than two
    /// do (nothing to merge).
    pub fn steady_span(
        &self,
        steady: &Steady,
        s0: f64,
        v0: f64,
        dt: f64,
        phase: &DriverPhase,
        most: usize,
    ) -> Option<usize> {
        if most < 2 || !steady.holds_at(s0, v0, dt, phase) || v0 <= 0.0 {
            return None;
        }
        // s_last + reach < until, with s_last = s0 + (n − 1)·v·dt.
        let room = (steady.until - steady.reach - s0) / (v0 * dt);
        if room.is_nan() || room <= 1.0 {
            return None;
        }
        let n = (room.ceil() as usize).min(most);
        (n >= 2).then_some(n)
    }

    /// `n` steps of a steady cruise merged into one of `n·dt` at `power_w` (the bus's power
    /// over that time): the train holds the envelope's speed with the kept step's forces, as
    /// each of the `n` steps would, where the kept step repeats at that power from the last
    /// one's start (so from every start before it: only positions enter the conditions).
    /// `None` where it does not.
    #[allow(clippy::too_many_arguments)]
    pub fn merged_steady(
        &self,
        steady: &Steady,
        s0: f64,
        v0: f64,
        dt: f64,
        power_w: f64,
        phase: &DriverPhase,
        n: usize,
    ) -> Option<Step> {
        let kept = steady.kept?;
        let last = s0 + (n - 1) as f64 * (v0 * dt);
        if !self.repeats(steady, last, v0, dt, power_w, phase) {
            return None;
        }
        let dt_n = n as f64 * dt;
        let s1 = (s0 + 0.5 * (v0 + v0) * dt_n).min(self.profile.length_m);
        Some(Step { dt_s: dt_n, s1, ..kept })
    }

    /// The time at which the free step from `(s0, v0)`, at its first-order acceleration `a0`
    /// to its predicted end `sp`, meets the envelope where that falls over the step (a
    /// braking curve): where the train's v² (rising by 2·a0 a metre) meets the chord of the
    /// envelope's v² from `s0` to `sp` (exact on a braking curve of one deceleration). `None`
    /// where the envelope does not fall, the train is not below it at `s0`, or the meeting
    /// is not within the step after its first thousandth (see [`EVENT_NEAREST`]). Not asked
    /// under strategy 3: its phases (coast from a speed, cruise at another) follow speeds of
    /// their own, where its steps end as they did before the events (its running time as a
    /// function of v_cruise kept as continuous across a restriction's speed as it was).
    #[inline]
    fn meets_falling(&self, s0: f64, v0: f64, dt: f64, a0: f64, sp: f64) -> Option<f64> {
        if self.params.cruise_mps.is_finite() {
            return None;
        }
        let (e0, e1) = (self.envelope.v2_at(s0), self.envelope.v2_at(sp));
        let span = sp - s0;
        let gap = e0 - v0 * v0;
        if !(span > 0.0 && e1 < e0 && gap > 0.0) {
            return None;
        }
        let closing = 2.0 * a0 - (e1 - e0) / span;
        let d = gap / closing;
        let v1 = (v0 * v0 + 2.0 * a0 * d).max(0.0).sqrt();
        let tau = 2.0 * d / (v0 + v1);
        (closing > 0.0 && tau > EVENT_NEAREST * dt && tau < dt).then_some(tau)
    }

    /// Where the train holds the level envelope at `(s0, v0)` (its speed is the envelope's,
    /// which stays so past `s0`): the time it may cruise, `dt` or less where the level ends
    /// within the step. `None` elsewhere, where the level ends within the step's first
    /// thousandth (so close, a step across the end errs by at most that share of it), and under
    /// strategy 3 (see [`Adc::meets_falling`]).
    #[inline]
    fn on_level(&self, s0: f64, v0: f64, dt: f64) -> Option<f64> {
        if self.params.cruise_mps.is_finite() || v0 <= 0.0 || !self.envelope.holds(s0, v0) {
            return None;
        }
        let span = v0 * dt;
        match self.envelope.level_ends_within(s0, span) {
            None => (self.envelope.level_until(s0, 1) > s0).then_some(dt),
            Some(end) => (end - s0 >= EVENT_NEAREST * span).then(|| (end - s0) / v0),
        }
    }

    /// [`step`](Self::step), keeping the step in `steady` (when given) where it is one of a
    /// steady cruise; `events`: whether an event may end the step early.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn step_noting(
        &self,
        s0: f64,
        v0: f64,
        dt: f64,
        power_w: f64,
        phase: &mut DriverPhase,
        steady: Option<&mut Steady>,
        events: bool,
    ) -> Step {
        let mr = self.vehicle.inertial_mass_kg();
        let len = self.profile.length_m;
        let cruise = self.params.cruise_mps;
        let target = |s: f64, phase: &DriverPhase| {
            let e = self.envelope.speed_at(s);
            if phase.cruising { e.min(cruise) } else { e }
        };
        // `v <= target(s, phase)`, without the envelope's square root where it is not needed.
        let within =
            |s: f64, v: f64, phase: &DriverPhase| (!phase.cruising || v <= cruise) && self.envelope.allows(s, v);

        // A free step's end, as it ends the step.
        let free_end = |phase: &mut DriverPhase, dt: f64, s1: f64, v1: f64, forces: Forces| {
            let state = if phase.coasting { DrivingState::Coast } else { DrivingState::Accelerate };
            // Strategy 3: coast once the cruise speed is passed on the way up.
            if phase.coasting && v1 <= cruise {
                phase.coasting = false;
                phase.cruising = true;
            }
            Step { dt_s: dt, s1, v1, forces, state, arrived: false }
        };

        // On a level envelope at its speed, the train does not speed up before the level ends.
        let level = self.on_level(s0, v0, dt);
        // Free step: max effort, or coasting.
        let (f0, a0, vp, sp) = self.predict(s0, v0, dt, power_w, phase.coasting);
        // Where even the first-order prediction overshoots the target, the step follows the
        // envelope below (which still caps the force at max effort): skip the second stage.
        if within(sp, vp, phase) && sp < len && (level.is_none() || vp <= v0) {
            let (s1, v1, mean) = self.correct(s0, v0, dt, power_w, phase.coasting, &f0, vp, sp);
            if within(s1, v1, phase) && s1 < len {
                return free_end(phase, dt, s1, v1, mean);
            }
        }

        // Strategy 3: the envelope is reached — start coasting if above the cruise speed and at
        // the highest speed the envelope allows from here to the stop. Reached below either, the
        // envelope is a restriction: follow it, and accelerate on once it rises, so that a
        // section starting with a slow zone still coasts (and a cruise speed just below a
        // restriction's does not end the acceleration there, which made the running time jump
        // by many seconds as v_cruise crossed the restriction's speed).
        let restricted = !phase.coasting && !phase.cruising && cruise.is_finite() && v0 > cruise;
        if restricted {
            let reach = self.envelope.speed_at(sp);
            if reach >= self.envelope.peak_ahead(sp) * (1.0 - 1e-9) {
                phase.coasting = true;
                // Coasting begins where the speed reaches the envelope, within the step: first the
                // part of the step at max effort that reaches it, then coasting for the rest (so
                // that where coasting begins, and the running time, changes smoothly with
                // v_cruise, not by a step's worth where the step that reaches the envelope moves).
                let tau = if a0 > 0.0 && reach > v0 { ((reach - v0) / a0).min(dt) } else { 0.0 };
                if tau > 1e-6 * dt && tau < dt {
                    let (f0, _, vp, sp) = self.predict(s0, v0, tau, power_w, false);
                    let (sa, va, fa) = self.correct(s0, v0, tau, power_w, false, &f0, vp, sp);
                    let rest = self.step(sa, va, dt - tau, power_w, phase);
                    let (da, db) = (sa - s0, rest.s1 - sa);
                    let mut forces = Forces::weighted(&fa, da, &rest.forces, db);
                    // One wheel force a step: where the rest brakes (down a gradient, on the
                    // envelope), traction and braking net out.
                    let net = forces.traction_n - forces.brake_n;
                    (forces.traction_n, forces.brake_n) = (net.max(0.0), (-net).max(0.0));
                    return Step { dt_s: tau + rest.dt_s, forces, ..rest };
                }
                return self.step(s0, v0, dt, power_w, phase);
            }
        }

        // The last step: stop on the station point.
        let d = len - s0;
        // Stop within this step (or the next, merged into one) when the remaining distance
        // can be covered at the present speed: the shortened step ends on the station point.
        if v0 * dt >= d || d <= 1e-9 {
            let dt_stop = if v0 > 0.0 { 2.0 * d / v0 } else { 0.0 };
            let r = self.resistances(0.5 * v0, s0 + 0.5 * d);
            let net = if dt_stop > 0.0 { -mr * v0 / dt_stop } else { 0.0 };
            let forces = split_force(net + r.resistance_n(), r);
            return Step { dt_s: dt_stop, s1: len, v1: 0.0, forces, state: DrivingState::Brake, arrived: true };
        }

        // An event ends the step: where the free step runs into a braking curve, the step
        // ends where it meets the curve, and the next one brakes from there. A step across the
        // point netted the free step's traction against the curve's braking.
        if events && let Some(tau) = self.meets_falling(s0, v0, dt, a0, sp) {
            let (f0, _, vp, sp) = self.predict(s0, v0, tau, power_w, phase.coasting);
            let (s1, v1, mean) = self.correct(s0, v0, tau, power_w, phase.coasting, &f0, vp, sp);
            // The chord lies above an envelope that levels out within the step (a curve ending
            // in a lower limit): met there, the step would end above it, and follows it instead.
            // On a straight curve it ends on it, to rounding.
            if s1 < len && v1 * v1 <= self.envelope.v2_at(s1) * (1.0 + 1e-9) {
                return free_end(phase, tau, s1, v1, mean);
            }
        }

        // An event ends the step: where the level envelope the train holds ends within the
        // step (a braking curve begins, or a restriction ends), the step holds the speed to that
        // point and ends there, and the next one brakes, or accelerates, from it. A step across
        // the point netted the cruise's traction against the curve's braking over all its
        // length: an error of the order of the step in both energies.
        let dt = if events { level.unwrap_or(dt) } else { dt };

        // Follow the envelope: v1 = target(s1), s1 = s0 + (v0 + v1)/2·dt, by fixed point.
        let mut v1 = target(s0 + v0 * dt, phase).min(v0 + 2.0);
        let mut s1 = s0;
        for _ in 0..3 {
            s1 = (s0 + 0.5 * (v0 + v1) * dt).min(len);
            let next = target(s1, phase);
            let settled = (next - v1).abs() < 1e-12;
            v1 = next;
            if settled {
                break;
            }
        }
        let vm = 0.5 * (v0 + v1);
        let r = self.resistances(vm, 0.5 * (s0 + s1));
        let needed_n = per_step(mr * (v1 - v0), dt) + r.resistance_n();
        let needed = needed_n.min(self.max_traction_n(vm, power_w));
        let forces = split_force(needed, r);
        let envelope_mps = v1;
        // Recompute v1 from the force actually applied (differs only when traction is short).
        let v1 = (v0 + (forces.traction_n - forces.brake_n - r.resistance_n()) / mr * dt).max(0.0);
        let s1 = (s0 + 0.5 * (v0 + v1) * dt).min(len);
        let state = if (v1 - v0).abs() < 1e-3 * dt {
            DrivingState::Cruise
        } else if forces.brake_n > 0.0 {
            DrivingState::Brake
        } else if forces.traction_n > 0.0 {
            DrivingState::Cruise
        } else {
            DrivingState::Coast
        };
        let step = Step { dt_s: dt, s1, v1, forces, state, arrived: s1 >= len && v1 <= 1e-6 };
        // A steady cruise: on the envelope at the speed it started with. Every value this step
        // read is the same from any start while the envelope stays level, the train on its
        // subsection and the stop out of reach, as far ahead as this step looked (the free
        // step's predicted end; the position of the step's end is the only thing that moves).
        if let Some(steady) = steady {
            steady.kept = None;
            if v1 == v0 && !restricted && sp < len {
                let level = if steady.level.0 <= s0 && s0 < steady.level.1 {
                    steady.level
                } else {
                    (s0, self.envelope.level_until(s0, LEVEL_LOOK_NODES))
                };
                steady.level = level;
                let until = self.profile.uniform_until(s0).map(|u| u.min(level.1).min(len));
                if let Some(until) = until.filter(|&u| u > sp + 1.0) {
                    *steady = Steady {
                        kept: Some(step),
                        v: v0,
                        dt,
                        power_w,
                        phase: *phase,
                        from: s0,
                        reach: sp - s0 + 1.0,
                        resistance_n: f0.resistance_n(),
                        envelope_mps,
                        needed_n,
                        effort_n: (self.effort_n(v0), self.effort_n(0.5 * (v0 + envelope_mps))),
                        until,
                        level,
                    };
                }
            }
        }
        step
    }
}

/// A force `f` at `v` limited by the power the bus can feed (never below zero).
#[inline(always)]
fn power_limited(f: f64, v: f64, power_w: f64) -> f64 {
    let mut f = f;
    if v > 0.0 {
        f = f.min(power_w / v);
    }
    f.max(0.0)
}

/// A net wheel force (> 0 traction, < 0 braking) with the resistances.
fn split_force(wheel_n: f64, r: Forces) -> Forces {
    if wheel_n >= 0.0 { Forces { traction_n: wheel_n, ..r } } else { Forces { brake_n: -wheel_n, ..r } }
}
