//! The speed envelope of a section, built stage by stage as OSRD names them:
//! 1. **speed limits**: the most restrictive limit under the whole train (a train speeds up
//!    only once its tail has left a slower zone), capped by the vehicle's maximum speed and by
//!    the strategy's cruise cap;
//! 2. **braking curves**: backward from every drop in the limits and from the stop at the
//!    destination, with the service deceleration held within what the brakes and the gradient
//!    allow;
//! 3. **max effort** and 4. **allowances** (timed strategies) are the driver's, in `driver.rs`.
//!
//! The envelope is sampled on a uniform grid (`grid_m`) as v², which is linear in distance for
//! a constant deceleration. Limits take effect one grid cell early and end one cell late, so
//! interpolation never lets the train exceed a limit.

use crate::physics::{G, adhesion_coefficient, sin_of_inclination};
use crate::profile::SectionProfile;
use crate::vehicle::Vehicle;

#[derive(Debug, Clone)]
pub struct Envelope {
    ds: f64,
    /// v² of the envelope at each grid node.
    v2: Vec<f64>,
    /// The static limit (stage 1), m/s, before `cap_mps`: an envelope
    /// [`capped`](Self::capped) shares the limits of the one it was taken from (only a recorded
    /// run reads them), and caps them as it reads.
    limit: std::sync::Arc<StaticLimits>,
    /// The cap on `limit`, m/s (`INFINITY` for none).
    cap_mps: f64,
    /// The braking curves were drawn at this one deceleration throughout (the shortcut of
    /// `constant_deceleration`): then the envelope under a lower cap is this one capped.
    constant_mps2: Option<f64>,
    /// The highest v² at or after each node, computed the first time it is asked for
    /// ([`peak_ahead`](Self::peak_ahead)); an envelope built, not capped, only.
    peak_v2: std::sync::OnceLock<Vec<f64>>,
    /// The built envelope a [`capped`](Self::capped) one was taken from: it reads that one's
    /// peaks ahead, capped — the highest of capped values is the capped highest, exactly (min
    /// and max round nothing) — so that the trials of a search, one cap each, share one
    /// set of peaks, worked out where one is first asked for.
    source: Option<std::sync::Arc<Envelope>>,
}

/// Stage 1, the most restrictive limit under the train at each grid node, as each limit below
/// the top speed over its range of nodes: the envelope's v² is laid out from them, and a
/// recorded run's `limit_at` reads them where it looks (no node array).
///
/// Invariant: the ranges are in the profile's order, and both their first and their last
/// nodes rise with it (a subsection's nodes start and end after its predecessor's), so those
/// over a node are one run of them.
#[derive(Debug)]
struct StaticLimits {
    top: f64,
    /// (first node, last node, limit m/s).
    ranges: Vec<(usize, usize, f64)>,
}

impl StaticLimits {
    /// The lower limit of nodes `i` and `i + 1`: the least of the ranges over either.
    fn of_pair(&self, i: usize) -> f64 {
        let first = self.ranges.partition_point(|r| r.1 < i);
        let mut limit = self.top;
        for &(from, _, l) in &self.ranges[first..] {
            if from > i + 1 {
                break;
            }
            limit = limit.min(l);
        }
        limit
    }
}

/// The last `i < j` at which a braking curve of `step` (the v² it gains a node) starts:
/// `v2[i + 1] + step < v2[i]`; `None` where there is none. Chunks are tested whole (no early
/// exit, so the comparisons run side by side), the one that has it searched from its end.
#[inline]
fn last_curve_start(v2: &[f64], j: usize, step: f64) -> Option<usize> {
    const CHUNK: usize = 32;
    let starts = |lo: usize, hi: usize| (lo..hi).rev().find(|&i| v2[i + 1] + step < v2[i]);
    let mut hi = j;
    while hi >= CHUNK {
        let lo = hi - CHUNK;
        let w: &[f64; CHUNK + 1] = v2[lo..=hi].try_into().expect("a chunk and the node after it");
        let mut any = false;
        for k in 0..CHUNK {
            any |= w[k + 1] + step < w[k];
        }
        if any {
            return starts(lo, hi);
        }
        hi = lo;
    }
    starts(0, hi)
}

/// A braking curve that cannot be built: the brakes cannot hold the train on the gradient.
#[derive(Debug, Clone, PartialEq)]
pub struct BrakingImpossible {
    pub offset_m: f64,
    pub gradient_permille: f64,
    pub brake_force_n: f64,
    pub gradient_force_n: f64,
}

/// How the driver brakes: the braking curves of the envelope follow it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum BrakeRule {
    /// torpa's default: the vehicle's service deceleration (`braking.service_deceleration_mps2`),
    /// held within what brakes, adhesion and gradient allow — as drivers brake in service.
    #[default]
    Service,
    /// The paper's strategy 1: the maximum braking force, limited by P_max (the wheel power
    /// `traction.max_power_kw`): F = min(F_brake,max, adhesion, P_max / v).
    MaxEffort,
    /// The paper's strategies 2 and 3: a braking deceleration given as the strategy's
    /// parameter, m/s², held within what brakes, adhesion and gradient allow.
    Deceleration(f64),
}

impl BrakeRule {
    /// The deceleration the driver aims for, where the rule gives one (the service
    /// deceleration, or the strategy's); `None` for the largest force P_max allows.
    fn target_mps2(self, vehicle: &Vehicle) -> Option<f64> {
        match self {
            BrakeRule::Service => Some(vehicle.service_deceleration_mps2),
            BrakeRule::Deceleration(a) => Some(a),
            BrakeRule::MaxEffort => None,
        }
    }
}

/// The deceleration the driver brakes with at speed `v`, head at `s` (m/s², > 0), or `None`
/// when the brakes cannot decelerate the train there.
#[inline]
pub fn braking_deceleration(
    vehicle: &Vehicle,
    profile: &SectionProfile,
    v: f64,
    s: f64,
    rule: BrakeRule,
) -> Option<f64> {
    let m = vehicle.mass_kg;
    let mr = vehicle.inertial_mass_kg();
    let (grade, curve) = profile.train_mean(s);
    let resist = vehicle.resistance.total(v) + m * G * (sin_of_inclination(grade) + curve * 1e-3);
    let brake_max = vehicle.max_brake_force_n.min(adhesion_coefficient(v) * m * G);
    let possible = (brake_max + resist) / mr;
    if possible < 0.02 {
        return None;
    }
    match rule.target_mps2(vehicle) {
        Some(a) => Some(a.max(resist / mr).min(possible)),
        None => {
            let force = if v > 0.0 { brake_max.min(vehicle.max_power_w / v) } else { brake_max };
            Some(((force + resist) / mr).max(0.02).min(possible))
        }
    }
}

/// The braking deceleration of the whole section when it is the service deceleration wherever
/// the driver may brake (speeds up to `top`): neither the gradient and resistance can raise it
/// above nor the brakes and adhesion hold it below. Then it is exactly the number
/// [`braking_deceleration`] gives at every point, and the braking curves need no evaluation.
fn constant_deceleration(vehicle: &Vehicle, profile: &SectionProfile, top: f64, rule: BrakeRule) -> Option<f64> {
    let service = rule.target_mps2(vehicle)?;
    let r = &vehicle.resistance;
    // Resistance rises with speed only when no coefficient is negative.
    if [r.rolling_n, r.bearing_n, r.bearing_n_per_mps, r.drag_n_per_mps2].iter().any(|c| !(*c >= 0.0)) {
        return None;
    }
    let (m, mr) = (vehicle.mass_kg, vehicle.inertial_mass_kg());
    let (lowest, highest, curve) = profile.gradient_bounds();
    let resist_max = r.total(top) + m * G * (sin_of_inclination(highest) + curve * 1e-3);
    let resist_min = r.total(0.0) + m * G * sin_of_inclination(lowest);
    let brake_min = vehicle.max_brake_force_n.min(adhesion_coefficient(top) * m * G);
    let possible_min = (brake_min + resist_min) / mr;
    // A margin for rounding: the bounds are computed in other orders than the points.
    let margin = 1e-9 * service;
    (service >= 0.02 && resist_max / mr <= service - margin && possible_min >= service + margin).then_some(service)
}

impl Envelope {
    pub fn build(
        profile: &SectionProfile,
        vehicle: &Vehicle,
        cap_mps: f64,
        grid_m: f64,
        brake: BrakeRule,
    ) -> Result<Envelope, BrakingImpossible> {
        Envelope::build_with(profile, vehicle, cap_mps, grid_m, brake, true)
    }

    /// `build`, with the constant-deceleration shortcut allowed or not (tests compare both).
    fn build_with(
        profile: &SectionProfile,
        vehicle: &Vehicle,
        cap_mps: f64,
        grid_m: f64,
        brake: BrakeRule,
        shortcut: bool,
    ) -> Result<Envelope, BrakingImpossible> {
        let len = profile.length_m;
        let cells = (len / grid_m).ceil().max(1.0) as usize;
        let ds = len / cells as f64;
        let n = cells + 1;
        let top = vehicle.max_speed_mps.min(cap_mps);

        // Stage 1: the most restrictive limit under the train, one cell of margin each side:
        // subsection j limits every node s with start_j − ds < s < end_j + L + ds. The lead-in's
        // subsections (before 0) limit the start while the tail is still on them.
        let mut ranges = Vec::new();
        for (j, &l) in profile.limit_mps.iter().enumerate() {
            if l >= top || profile.bounds[j + 1] + profile.train_length_m + ds < 0.0 {
                continue;
            }
            let from = ((profile.bounds[j] - ds) / ds).floor().max(0.0) as usize;
            let to = (((profile.bounds[j + 1] + profile.train_length_m + ds) / ds).ceil() as usize).min(n - 1);
            ranges.push((from, to, l));
        }
        // v² of the limits, laid out from the same ranges: squaring is monotone in floating
        // point too, so the least of the squares is the square of the least limit, bit for bit.
        let mut v2 = vec![top * top; n];
        for &(from, to, l) in &ranges {
            let l2 = l * l;
            for v in &mut v2[from..=to] {
                *v = if l2 < *v { l2 } else { *v };
            }
        }
        debug_assert!(ranges.windows(2).all(|w| w[0].0 <= w[1].0 && w[0].1 <= w[1].1));
        let limit = StaticLimits { top, ranges };

        // Stage 2: braking curves, one backward sweep from the stop.
        v2[n - 1] = 0.0;
        let constant = if shortcut { constant_deceleration(vehicle, profile, top, brake) } else { None };
        // Where even the weakest braking the driver may rely on (0.02 m/s²) stays above the
        // limit, the limit holds and nothing needs evaluating.
        let weakest = 2.0 * 0.02 * ds;
        if let Some(a) = constant {
            // The same sweep with one deceleration, no look-up. With `step ≥ weakest` (the
            // shortcut's deceleration is at least the weakest braking) the sweep's node is
            // min(v², next + step) wherever it looks — where next + weakest ≥ v², next + step
            // is too, floating point being monotone — so a node changes only where
            // next + step < v². Away from a braking curve the node after is its own limit, so
            // the test needs no node before it: the search for where a curve starts is a
            // scan without a chain of dependent steps, and only the curve itself, from its
            // start back to where it meets the limit, is swept node by node. Bit for bit the
            // one sweep.
            let step = 2.0 * a * ds;
            debug_assert!(step >= weakest);
            let mut j = n - 1;
            while let Some(start) = last_curve_start(&v2, j, step) {
                let mut k = start;
                v2[k] = v2[k + 1] + step;
                while k > 0 && v2[k] + step < v2[k - 1] {
                    k -= 1;
                    v2[k] = v2[k + 1] + step;
                }
                j = k;
            }
        } else {
            for i in (0..n - 1).rev() {
                let next = v2[i + 1];
                if next + weakest < v2[i] {
                    let s = (i + 1) as f64 * ds;
                    let a = braking_deceleration(vehicle, profile, next.sqrt(), s, brake);
                    match a {
                        Some(a) => v2[i] = v2[i].min(next + 2.0 * a * ds),
                        None => return Err(impossible(vehicle, profile, s)),
                    }
                }
            }
        }
        Ok(Envelope {
            ds,
            v2,
            limit: std::sync::Arc::new(limit),
            cap_mps: f64::INFINITY,
            constant_mps2: constant,
            peak_v2: Default::default(),
            source: None,
        })
    }

    /// The envelope `build` gives under the lower cap `cap_mps`, taken from this one where its
    /// braking curves have one deceleration: then every node is exactly this node's value
    /// capped (v² at cap², the limit at the cap), because a braking curve drawn down to a
    /// capped limit meets the cap where the uncapped curve crosses it, node for node, in
    /// floating point too (each step of the sweep is a monotone min and sum; the weakest
    /// braking it tests, 0.02 m/s², is at most the deceleration). `None` where the
    /// deceleration varies: build it. The timed strategies' trials, one cap each, take their
    /// envelopes here (the limits shared, not copied).
    pub fn capped(self: &std::sync::Arc<Self>, cap_mps: f64) -> Option<Envelope> {
        self.constant_mps2?;
        let cap2 = cap_mps * cap_mps;
        Some(Envelope {
            ds: self.ds,
            v2: self.v2.iter().map(|&v2| v2.min(cap2)).collect(),
            limit: self.limit.clone(),
            cap_mps: cap_mps.min(self.cap_mps),
            constant_mps2: self.constant_mps2,
            peak_v2: Default::default(),
            source: Some(self.source.clone().unwrap_or_else(|| self.clone())),
        })
    }

    /// The highest speed the envelope allows anywhere from `s` to the stop (from the first
    /// node at or after `s`): where the train meets the envelope below it, the envelope will
    /// rise again — a restriction, not the section's top.
    pub fn peak_ahead(&self, s: f64) -> f64 {
        let peak = self.source.as_ref().map_or_else(|| self.peak(), |built| built.peak());
        let i = ((s / self.ds).max(0.0).ceil() as usize).min(peak.len() - 1);
        peak[i].min(self.cap_mps * self.cap_mps).max(0.0).sqrt()
    }

    /// The highest v² at or after each node (see `peak_v2`).
    fn peak(&self) -> &[f64] {
        self.peak_v2.get_or_init(|| {
            let mut peak = self.v2.clone();
            for i in (0..peak.len() - 1).rev() {
                peak[i] = peak[i].max(peak[i + 1]);
            }
            peak
        })
    }

    /// How far ahead of `s` the envelope stays level at the speed it has at `s`, looking at most
    /// `nodes` grid nodes ahead: every head position from `s` to the returned one (exclusive)
    /// has `speed_at` bit for bit the same as at `s` (`INFINITY`: to the end and beyond; `s`
    /// itself: not level at `s`).
    pub fn level_until(&self, s: f64, nodes: usize) -> f64 {
        let (i, _) = self.locate(s);
        let n = self.v2.len();
        let last = (i + 1).saturating_add(nodes).min(n);
        let level = self.v2[i];
        // k: the first node after i with another v², or `last` — tested a chunk at a time
        // without an early exit (the comparisons side by side), then searched in the chunk.
        let first_other = |lo: usize, hi: usize| (lo..hi).find(|&k| self.v2[k] != level);
        const CHUNK: usize = 32;
        let mut lo = i + 1;
        let mut k = None;
        while lo + CHUNK <= last {
            let w: &[f64; CHUNK] = self.v2[lo..lo + CHUNK].try_into().expect("a chunk");
            let mut other = false;
            for x in w {
                other |= *x != level;
            }
            if other {
                k = first_other(lo, lo + CHUNK);
                break;
            }
            lo += CHUNK;
        }
        let k = k.or_else(|| first_other(lo.min(last), last)).unwrap_or(last);
        // A head between nodes m and m + 1 reads both: level while m + 1 is still in the run.
        if k <= i + 1 {
            s
        } else if k == n {
            f64::INFINITY
        } else {
            // A hair short of node k − 1, so that no rounding of `s / ds` reaches node k.
            ((k - 1) as f64 - 1e-6) * self.ds
        }
    }

    /// Whether `v` is the envelope's speed at `s`, to 1e-9 of it (compared as squares: no root).
    #[inline]
    pub fn holds(&self, s: f64, v: f64) -> bool {
        let x = self.v2_at(s);
        (v * v - x).abs() <= 2e-9 * x
    }

    /// Where the envelope, level at `s`, stops being level within `span` metres ahead: the
    /// end as [`level_until`](Self::level_until) gives it, where it lies after `s` and before
    /// `s + span`; `None` where the envelope is level over the whole span (or not at `s`).
    pub fn level_ends_within(&self, s: f64, span: f64) -> Option<f64> {
        // Two nodes more than the span covers: a look that ends at its last node without a
        // change returns a point beyond the span.
        let nodes = (span / self.ds).ceil().min(1e9) as usize + 2;
        let end = self.level_until(s, nodes);
        (end > s && end < s + span).then_some(end)
    }

    #[inline]
    fn locate(&self, s: f64) -> (usize, f64) {
        let x = (s / self.ds).max(0.0);
        // Through i64: x ≥ 0 (NaN is 0 here), where both conversions saturate alike, and the
        // signed one is a single instruction on x86-64 (the unsigned one branches).
        let i = (x as i64 as usize).min(self.v2.len() - 2);
        (i, (x - i as f64).min(1.0))
    }

    /// Highest permitted speed with the head at `s`.
    #[inline]
    pub fn speed_at(&self, s: f64) -> f64 {
        self.v2_at(s).sqrt()
    }

    /// The square of [`speed_at`](Self::speed_at), m²/s² (no root taken).
    #[inline]
    pub fn v2_at(&self, s: f64) -> f64 {
        let (i, f) = self.locate(s);
        (self.v2[i] + (self.v2[i + 1] - self.v2[i]) * f).max(0.0)
    }

    /// Whether speed `v` is within the envelope at `s`: `v <= speed_at(s)`, bit for bit, the
    /// square root taken only where `v²` is within 1e-14 of the envelope's v² (each of v²,
    /// the bound and the root is rounded by at most 2⁻⁵³ of itself, so farther apart the
    /// comparison of squares decides it as the root would). The free step asks this twice a
    /// step; a root is a long wait.
    #[inline]
    pub fn allows(&self, s: f64, v: f64) -> bool {
        let x = self.v2_at(s);
        let q = v * v;
        if v >= 0.0 && q < x * (1.0 - 1e-14) {
            true
        } else if v > 0.0 && q > x * (1.0 + 1e-14) {
            false
        } else {
            v <= x.sqrt()
        }
    }

    /// The static limit under the train (stage 1) at `s`; the lower of the two nodes around it.
    #[inline]
    pub fn limit_at(&self, s: f64) -> f64 {
        let (i, _) = self.locate(s);
        self.limit.of_pair(i).min(self.cap_mps)
    }

    /// The highest speed of the envelope.
    pub fn top_speed(&self) -> f64 {
        self.v2.iter().copied().fold(0.0, f64::max).sqrt()
    }
}

/// The full envelopes of one track's sections, shared by its runs (an optimisation's designs,
/// a batch's inner loops) where they depend on the train only through its length, top speed
/// and braking deceleration: where the braking curves have one deceleration throughout (the
/// shortcut of `constant_deceleration`, checked for each vehicle), the envelope is a function
/// of the section's profile, the top speed, the deceleration and the grid alone. Elsewhere
/// each run builds its own.
///
/// One per track: a section is known by its index, so every run given the same
/// `SharedEnvelopes` must drive a track with the same sections' subsections (stationary
/// supplies may differ).
#[derive(Debug, Default)]
pub struct SharedEnvelopes {
    built: std::sync::Mutex<Vec<(EnvelopeKey, std::sync::Arc<Envelope>)>>,
}

/// What a shared envelope is a function of, bit for bit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct EnvelopeKey {
    /// The section's index, with its length and number of subsections and lead-in's as a check.
    section: usize,
    length_m: u64,
    cells: usize,
    train_length_m: u64,
    top_mps: u64,
    deceleration_mps2: u64,
    grid_m: u64,
}

impl SharedEnvelopes {
    /// How many envelopes are kept for sharing.
    pub fn len(&self) -> usize {
        self.built.lock().unwrap_or_else(|p| p.into_inner()).len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The full (uncapped) envelope of section `section`, whose profile is `profile`: the one
    /// built before for the same key, or built now (and kept where it can be shared).
    pub fn full(
        &self,
        section: usize,
        profile: &SectionProfile,
        vehicle: &Vehicle,
        grid_m: f64,
        brake: BrakeRule,
    ) -> Result<std::sync::Arc<Envelope>, BrakingImpossible> {
        let top = vehicle.max_speed_mps;
        let Some(a) = constant_deceleration(vehicle, profile, top, brake) else {
            return Envelope::build(profile, vehicle, f64::INFINITY, grid_m, brake).map(std::sync::Arc::new);
        };
        let key = EnvelopeKey {
            section,
            length_m: profile.length_m.to_bits(),
            cells: profile.bounds.len(),
            train_length_m: profile.train_length_m.to_bits(),
            top_mps: top.to_bits(),
            deceleration_mps2: a.to_bits(),
            grid_m: grid_m.to_bits(),
        };
        let find = |built: &[(EnvelopeKey, std::sync::Arc<Envelope>)]| {
            built.iter().find(|(k, _)| *k == key).map(|(_, e)| e.clone())
        };
        // A poisoned lock only means another thread panicked while holding it; the list is
        // still whole (pushes are the only writes).
        if let Some(e) = find(&self.built.lock().unwrap_or_else(|p| p.into_inner())) {
            return Ok(e);
        }
        let e = std::sync::Arc::new(Envelope::build(profile, vehicle, f64::INFINITY, grid_m, brake)?);
        let mut built = self.built.lock().unwrap_or_else(|p| p.into_inner());
        Ok(find(&built).unwrap_or_else(|| {
            built.push((key, e.clone()));
            e
        }))
    }
}

fn impossible(vehicle: &Vehicle, profile: &SectionProfile, s: f64) -> BrakingImpossible {
    let (grade, _) = profile.train_mean(s);
    BrakingImpossible {
        offset_m: s,
        gradient_permille: grade * 1e3,
        brake_force_n: vehicle.max_brake_force_n,
        gradient_force_n: -vehicle.mass_kg * G * sin_of_inclination(grade),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn root() -> std::path::PathBuf {
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
    }

    /// The shortcut gives bit for bit the envelope that evaluating every point gives, and it
    /// is taken where it applies (else this test would compare nothing).
    #[test]
    fn the_constant_deceleration_shortcut_changes_no_bit() {
        let track = crate::read_track(&root().join("data/tracks/ulm-oberstdorf.xml")).unwrap();
        let mut taken = 0;
        for name in ["vt612", "flirt-akku", "vt642-supercap"] {
            let v = Vehicle::load(&root().join(format!("config/vehicles/{name}.toml"))).unwrap();
            for (i, section) in track.sections.iter().enumerate() {
                let p = SectionProfile::with_lead_in(&track.sections[..i], section, v.length_m);
                for cap in [f64::INFINITY, 15.0] {
                    let fast = Envelope::build_with(&p, &v, cap, 2.0, BrakeRule::Service, true).unwrap();
                    let slow = Envelope::build_with(&p, &v, cap, 2.0, BrakeRule::Service, false).unwrap();
                    assert_eq!(fast.v2, slow.v2, "{name}, section {i}, cap {cap}");
                    taken += usize::from(
                        constant_deceleration(&v, &p, v.max_speed_mps.min(cap), BrakeRule::Service).is_some(),
                    );
                }
            }
        }
        assert!(taken > 40, "shortcut taken in {taken} of 84 envelopes");
    }

    /// The limit under the train read from the limits' ranges is, at every node and between
    /// nodes, the lower of the two nodes' limits laid out node by node (stage 1 as a
    /// per-node array: each subsection's limit over its nodes, the train's length and a cell
    /// each side), over the validation line (with its lead-ins) and a line of short
    /// subsections with their limits up and down.
    #[test]
    fn the_limit_under_the_train_is_the_lower_of_its_nodes_laid_out() {
        let ulm = crate::read_track(&root().join("data/tracks/ulm-oberstdorf.xml")).unwrap();
        let mut short = ulm.sections[3].clone();
        short.subsections = (0..40)
            .map(|k| crate::track::Subsection {
                length_m: 20.0 + 37.0 * (k % 5) as f64,
                max_speed_kmh: [160.0, 40.0, 80.0, 60.0, 120.0, 30.0][k % 6],
                ..short.subsections[0].clone()
            })
            .collect();
        let mut compared = 0;
        for name in ["vt612", "br218-n-wagen"] {
            let v = Vehicle::load(&root().join(format!("config/vehicles/{name}.toml"))).unwrap();
            let sections: Vec<_> = ulm.sections.iter().cloned().chain([short.clone(), short.clone()]).collect();
            for (i, section) in sections.iter().enumerate() {
                let p = SectionProfile::with_lead_in(&sections[..i], section, v.length_m);
                let e = Envelope::build(&p, &v, f64::INFINITY, 2.0, BrakeRule::Service).unwrap();
                let n = e.v2.len();
                let mut nodes = vec![v.max_speed_mps; n];
                for (j, &l) in p.limit_mps.iter().enumerate() {
                    let (lo, hi) = (p.bounds[j] - e.ds, p.bounds[j + 1] + p.train_length_m + e.ds);
                    for (k, node) in nodes.iter_mut().enumerate() {
                        let x = k as f64 * e.ds;
                        if lo < x + e.ds && x - e.ds < hi {
                            *node = node.min(l);
                        }
                    }
                }
                for k in 0..n - 1 {
                    for f in [0.0, 0.5] {
                        let s = (k as f64 + f) * e.ds;
                        let (j, _) = e.locate(s);
                        assert_eq!(e.limit_at(s), nodes[j].min(nodes[j + 1]), "{name}, section {i}, {s} m");
                        compared += 1;
                    }
                }
            }
        }
        assert!(compared > 100_000, "{compared}");
    }

    /// `allows(s, v)` is `v <= speed_at(s)` for every speed tried: at and next to the
    /// envelope's speed (a few units in the last place either way, where only the root can
    /// tell), well apart, zero, and at the stop where the envelope is 0.
    #[test]
    fn allows_is_the_comparison_with_the_envelopes_speed() {
        let track = crate::read_track(&root().join("data/tracks/ulm-oberstdorf.xml")).unwrap();
        let v = Vehicle::load(&root().join("config/vehicles/vt612.toml")).unwrap();
        let (mut close, mut total) = (0usize, 0usize);
        for (i, section) in track.sections.iter().enumerate() {
            let p = SectionProfile::with_lead_in(&track.sections[..i], section, v.length_m);
            let e = Envelope::build(&p, &v, f64::INFINITY, 2.0, BrakeRule::Service).unwrap();
            let mut s = 0.0;
            while s <= p.length_m + 3.0 {
                let e_v = e.speed_at(s);
                let mut speeds = vec![0.0, -0.0, 0.5 * e_v, 2.0 * e_v + 1.0, e_v * (1.0 + 1e-13), e_v * (1.0 - 1e-13)];
                let mut u = e_v;
                for _ in 0..6 {
                    u = u.next_down();
                    speeds.push(u);
                }
                u = e_v;
                for _ in 0..6 {
                    u = u.next_up();
                    speeds.push(u);
                }
                speeds.push(e_v);
                for w in speeds {
                    assert_eq!(e.allows(s, w), w <= e_v, "section {i}, {s} m, {w} m/s against {e_v} m/s");
                    close += usize::from((w - e_v).abs() <= 8.0 * f64::EPSILON * e_v);
                    total += 1;
                }
                s += 0.731;
            }
        }
        assert!(close > total / 2, "{close} of {total} next to the envelope");
    }

    /// An envelope capped from the uncapped one reads, at every node and between nodes, as
    /// the one built under the cap, bit for bit (its peaks ahead too, capped once or twice);
    /// where the deceleration varies there is none.
    #[test]
    fn a_capped_envelope_reads_as_the_one_built_under_the_cap() {
        let track = crate::read_track(&root().join("data/tracks/ulm-oberstdorf.xml")).unwrap();
        let mut compared = 0;
        for name in ["vt612", "flirt-akku", "vt642-supercap", "br218-n-wagen"] {
            let v = Vehicle::load(&root().join(format!("config/vehicles/{name}.toml"))).unwrap();
            for (i, section) in track.sections.iter().enumerate() {
                let p = SectionProfile::with_lead_in(&track.sections[..i], section, v.length_m);
                let full =
                    std::sync::Arc::new(Envelope::build(&p, &v, f64::INFINITY, 2.0, BrakeRule::Service).unwrap());
                for cap in [5.0, 13.7, 22.22, 30.0, 1e3] {
                    let built = Envelope::build(&p, &v, cap, 2.0, BrakeRule::Service).unwrap();
                    let Some(capped) = full.capped(cap) else {
                        assert!(full.constant_mps2.is_none());
                        continue;
                    };
                    compared += 1;
                    assert_eq!(capped.v2, built.v2, "{name}, section {i}, cap {cap}");
                    // Capped again, from the capped one (its peaks are still the source's).
                    let twice = std::sync::Arc::new(capped.clone()).capped(cap * 1.5).unwrap();
                    for s in (0..(p.length_m as usize)).map(|s| s as f64 + 0.37) {
                        assert_eq!(capped.speed_at(s).to_bits(), built.speed_at(s).to_bits(), "{name} {i} {cap} {s}");
                        assert_eq!(capped.limit_at(s).to_bits(), built.limit_at(s).to_bits(), "{name} {i} {cap} {s}");
                        assert_eq!(
                            capped.peak_ahead(s).to_bits(),
                            built.peak_ahead(s).to_bits(),
                            "{name} {i} {cap} {s}"
                        );
                        assert_eq!(
                            twice.peak_ahead(s).to_bits(),
                            built.peak_ahead(s).to_bits(),
                            "{name} {i} {cap} {s}"
                        );
                    }
                    assert_eq!(capped.top_speed(), built.top_speed());
                }
            }
        }
        assert!(compared > 100, "{compared} capped envelopes compared");
    }

    /// Where the gradient can hold the train back harder than the service brake (a steep climb
    /// for a weakly braked train), the shortcut does not apply.
    #[test]
    fn a_steep_climb_or_weak_brakes_need_every_point_evaluated() {
        let v = Vehicle::load(&root().join("config/vehicles/vt612.toml")).unwrap();
        let sub = |dh: f64| crate::track::Subsection {
            length_m: 1000.0,
            altitude_difference_m: dh,
            inclination_permille: dh,
            max_speed_kmh: 100.0,
            ..Default::default()
        };
        let steep = crate::track::Section { subsections: vec![sub(0.0), sub(80.0)], ..Default::default() };
        assert!(
            constant_deceleration(&v, &SectionProfile::new(&steep, v.length_m), 30.0, BrakeRule::Service).is_none()
        );
        let flat = crate::track::Section { subsections: vec![sub(0.0)], ..Default::default() };
        let weak = Vehicle { max_brake_force_n: 1e3, ..v.clone() };
        assert!(
            constant_deceleration(&weak, &SectionProfile::new(&flat, v.length_m), 30.0, BrakeRule::Service).is_none()
        );
        assert!(constant_deceleration(&v, &SectionProfile::new(&flat, v.length_m), 30.0, BrakeRule::Service).is_some());
    }
}
