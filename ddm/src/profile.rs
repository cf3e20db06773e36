//! A section compiled for driving: positions from the start station in metres, speeds in m/s,
//! gradients as ratios. Altitude and curve resistance are kept as cumulative values at the
//! subsection boundaries, so that averaging them over the train's length costs two look-ups
//! (as NREL ALTRIOS and OSRD do).
//!
//! Invariant: a train standing at a station reaches back into the section it came from by its
//! length. So that the train-length rule and the averages over the train hold line-continuously,
//! a profile begins with a **lead-in**: the subsections of the previous sections under the last
//! train length before the start (at negative positions), whole subsections, as many as it
//! takes. Only the first section of a track has none; there its first subsection continues
//! backwards (what lies before the line's first station is not in the track).

use crate::physics::{KMH, curve_resistance_permille, sin_of_inclination};
use crate::track::{Section, Subsection, SupplyType};

/// One subsection as the look-ups use it. `lo`/`hi` bound the positions it answers for (the
/// first and last extend beyond the section's ends: −∞ and +∞); `start` is its real start,
/// where `altitude` (relative to the start station) and `curve_cum` (∫ curve resistance ds)
/// hold.
#[derive(Debug, Clone, Copy)]
struct Cell {
    lo: f64,
    hi: f64,
    start: f64,
    altitude: f64,
    inclination: f64,
    /// `sin_of_inclination(inclination)`, worked out once: what a train standing on this
    /// subsection alone feels of it.
    sin_inclination: f64,
    curve_cum: f64,
    curve_permille: f64,
}

/// Where a train stands on a profile ([`SectionProfile::span`]).
enum Span {
    /// On this subsection (cell) alone.
    On(usize),
    /// Across subsections: the mean inclination (ratio) and curve resistance (‰) under it.
    Across(f64, f64),
}

#[derive(Debug, Clone)]
pub struct SectionProfile {
    pub length_m: f64,
    /// Subsection boundaries, `n + 1` rising positions from `-lead_in_m` (0 without a
    /// lead-in) to `length_m`.
    pub bounds: Vec<f64>,
    /// How far the lead-in reaches back before the start, m (≥ the train length, or 0).
    pub lead_in_m: f64,
    /// Per subsection: inclination (ratio), curve resistance (‰), speed limit (m/s), supply.
    pub inclination: Vec<f64>,
    pub curve_permille: Vec<f64>,
    pub limit_mps: Vec<f64>,
    pub supply: Vec<(SupplyType, Option<f64>)>,
    pub train_length_m: f64,
    /// Altitude of the destination relative to the start station.
    altitude_gain_m: f64,
    /// Per subsection, for the look-ups a step makes (head and tail, twice a step): its bounds,
    /// and the altitude and ∫ curve resistance (‰) ds at its start, with its inclination and
    /// curve resistance — one record, one bounds check.
    cells: Vec<Cell>,
    /// Last subsection index found for the head and for the tail: look-ups move forward with
    /// the train, so most hit their own (one shared hint flipped between the two ends of a
    /// train that spans a subsection boundary, and each look-up searched).
    hint: std::cell::Cell<usize>,
    tail_hint: std::cell::Cell<usize>,
}

impl SectionProfile {
    /// The profile of `section` alone, without a lead-in (a track's first section).
    pub fn new(section: &Section, train_length_m: f64) -> SectionProfile {
        SectionProfile::with_lead_in(&[], section, train_length_m)
    }

    /// The profile of `section` with the lead-in taken from `before`, the sections driven
    /// before it in order (the last one ends where `section` starts).
    pub fn with_lead_in(before: &[Section], section: &Section, train_length_m: f64) -> SectionProfile {
        // Whole subsections of the previous sections, backwards, until the train length is covered.
        let mut lead: Vec<&Subsection> = Vec::new();
        let mut covered = 0.0;
        'back: for previous in before.iter().rev() {
            for sub in previous.subsections.iter().rev() {
                if covered >= train_length_m {
                    break 'back;
                }
                covered += sub.length_m;
                lead.push(sub);
            }
        }
        lead.reverse();
        let n = lead.len() + section.subsections.len();
        let rise: f64 = lead.iter().map(|s| s.altitude_difference_m).sum();
        let mut p = SectionProfile {
            length_m: 0.0,
            bounds: Vec::with_capacity(n + 1),
            lead_in_m: covered,
            inclination: Vec::with_capacity(n),
            curve_permille: Vec::with_capacity(n),
            limit_mps: Vec::with_capacity(n),
            supply: Vec::with_capacity(n),
            train_length_m,
            altitude_gain_m: 0.0,
            cells: Vec::with_capacity(n),
            hint: std::cell::Cell::new(0),
            tail_hint: std::cell::Cell::new(0),
        };
        // Altitude and ∫ curve resistance are 0 at the start station: the lead-in is below 0.
        let curve_of = |sub: &Subsection| sub.curve_radius_m.map_or(0.0, curve_resistance_permille);
        let lead_curve: f64 = lead.iter().map(|s| curve_of(s) * s.length_m).sum();
        let (mut s, mut h, mut c) = (-covered, -rise, -lead_curve);
        p.bounds.push(s);
        for (k, sub) in lead.iter().copied().chain(&section.subsections).enumerate() {
            let curve = curve_of(sub);
            let inclination = sub.altitude_difference_m / sub.length_m;
            // Bounds of the look-up filled in below, once every start is known.
            p.cells.push(Cell {
                lo: s,
                hi: f64::INFINITY,
                start: s,
                altitude: h,
                inclination,
                sin_inclination: sin_of_inclination(inclination),
                curve_cum: c,
                curve_permille: curve,
            });
            s += sub.length_m;
            h += sub.altitude_difference_m;
            c += curve * sub.length_m;
            if k + 1 == lead.len() {
                // The start station exactly at 0, whatever the rounding of the sums.
                (s, h, c) = (0.0, 0.0, 0.0);
            }
            p.bounds.push(s);
            p.inclination.push(inclination);
            p.curve_permille.push(curve);
            p.limit_mps.push(sub.max_speed_kmh * KMH);
            p.supply.push((sub.supply_type, sub.power_supply_kw.map(|k| k * 1e3)));
        }
        p.length_m = s;
        p.altitude_gain_m = h;
        // The first and last subsections answer for everything before and after the section.
        for i in 1..n {
            p.cells[i - 1].hi = p.bounds[i];
        }
        if let Some(first) = p.cells.first_mut() {
            first.lo = f64::NEG_INFINITY;
        }
        p
    }

    /// Index of the subsection containing `x` (clamped to the first and last).
    #[inline]
    pub fn index_at(&self, x: f64) -> usize {
        self.index_with(x, &self.hint)
    }

    #[inline]
    fn index_with(&self, x: f64, hint: &std::cell::Cell<usize>) -> usize {
        let h = hint.get();
        // The first and last subsections extend beyond the ends of the section (their cells'
        // −∞ and +∞ bounds).
        if let Some(c) = self.cells.get(h)
            && c.lo <= x
            && x < c.hi
        {
            return h;
        }
        let n = self.inclination.len();
        let i = self.bounds[1..n].partition_point(|&b| b <= x);
        hint.set(i);
        i
    }

    /// Altitude relative to the start and ∫ curve resistance ds at `x` in subsection `i` (the
    /// one containing `x`; the end subsections continue beyond the ends).
    #[inline]
    fn cumulative_in(&self, i: usize, x: f64) -> (f64, f64) {
        let c = &self.cells[i];
        let dx = x - c.start;
        (c.altitude + c.inclination * dx, c.curve_cum + c.curve_permille * dx)
    }

    /// Where the train whose head is at `head` stands: on one subsection (a train without
    /// length stands on the one under its head), or across several, with their inclination
    /// (ratio) and curve resistance (‰) averaged over its length.
    #[inline]
    fn span(&self, head: f64) -> Span {
        let l = self.train_length_m;
        if l <= 0.0 {
            return Span::On(self.index_at(head));
        }
        let (i1, i0) = (self.index_with(head, &self.hint), self.index_with(head - l, &self.tail_hint));
        // The whole train on one subsection: its own values, exactly (as the difference of the
        // cumulative values would give them only to rounding).
        if i1 == i0 {
            return Span::On(i1);
        }
        let (h1, c1) = self.cumulative_in(i1, head);
        let (h0, c0) = self.cumulative_in(i0, head - l);
        Span::Across((h1 - h0) / l, (c1 - c0) / l)
    }

    /// Inclination (ratio) and curve resistance (‰) averaged over the train whose head is at `head`.
    #[inline]
    pub fn train_mean(&self, head: f64) -> (f64, f64) {
        match self.span(head) {
            Span::On(i) => (self.cells[i].inclination, self.cells[i].curve_permille),
            Span::Across(grade, curve) => (grade, curve),
        }
    }

    /// [`train_mean`](Self::train_mean) with the inclination as its sine (the gradient force
    /// per unit weight): the subsection's own, worked out once, where the whole train stands
    /// on one; else the sine of the mean, as `sin_of_inclination` gives it.
    #[inline]
    pub fn train_slope(&self, head: f64) -> (f64, f64) {
        match self.span(head) {
            Span::On(i) => (self.cells[i].sin_inclination, self.cells[i].curve_permille),
            Span::Across(grade, curve) => (sin_of_inclination(grade), curve),
        }
    }

    /// Where the train whose head is at `head` lies within one subsection (or the train has no
    /// length): the position up to which its head can move on with [`train_mean`](Self::train_mean)
    /// bit for bit the same (the subsection's end; `INFINITY` for the last). `None` where it
    /// spans a boundary, as the mean then changes with every metre.
    pub fn uniform_until(&self, head: f64) -> Option<f64> {
        let c = &self.cells[self.index_at(head)];
        (c.lo <= head - self.train_length_m.max(0.0)).then_some(c.hi)
    }

    /// The lowest and highest inclination (ratio) and the highest curve resistance (‰) of any
    /// subsection, lead-in included: every average over the train lies within them.
    pub fn gradient_bounds(&self) -> (f64, f64, f64) {
        let lo = self.inclination.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = self.inclination.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let curve = self.curve_permille.iter().copied().fold(0.0, f64::max);
        (lo, hi, curve)
    }

    /// Altitude gained from the start station to the destination.
    pub fn altitude_gain_m(&self) -> f64 {
        self.altitude_gain_m
    }

    /// The speed limit under the head at `x` (the subsection containing it), m/s.
    pub fn limit_at(&self, x: f64) -> f64 {
        self.limit_mps[self.index_at(x)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::track::Subsection;

    fn sub(len: f64, dh: f64) -> Subsection {
        Subsection {
            length_m: len,
            altitude_difference_m: dh,
            inclination_permille: dh / len * 1e3,
            max_speed_kmh: 100.0,
            ..Default::default()
        }
    }

    #[test]
    fn gradient_is_averaged_over_the_train_length() {
        let s = Section { subsections: vec![sub(1000.0, 0.0), sub(1000.0, 10.0)], ..Default::default() };
        let p = SectionProfile::new(&s, 100.0);
        assert!((p.train_mean(500.0).0).abs() < 1e-12);
        // Head 40 m into the 10 ‰ stretch: 40 % of the train on it.
        assert!((p.train_mean(1040.0).0 - 0.004).abs() < 1e-12);
        assert!((p.train_mean(1500.0).0 - 0.010).abs() < 1e-12);
        // Before the start the first gradient continues.
        assert!((p.train_mean(20.0).0).abs() < 1e-12);
    }

    #[test]
    fn the_lead_in_carries_the_previous_sections_under_the_standing_train() {
        // Previous section: 1000 m flat, then 60 m at +30 ‰ limited to 40 km/h; the train is 75 m.
        let mut slow = sub(60.0, 1.8);
        slow.max_speed_kmh = 40.0;
        let before = [Section { subsections: vec![sub(1000.0, 0.0), slow], ..Default::default() }];
        let s = Section { subsections: vec![sub(500.0, 0.0)], ..Default::default() };
        let p = SectionProfile::with_lead_in(&before, &s, 75.0);
        assert_eq!(p.lead_in_m, 1060.0, "whole subsections until 75 m are covered");
        assert_eq!(p.bounds.first(), Some(&-1060.0));
        assert_eq!(p.length_m, 500.0);
        // Standing at the station: 60 of 75 m on +30 ‰, 15 m on the flat.
        assert!((p.train_mean(0.0).0 - 0.030 * 60.0 / 75.0).abs() < 1e-12, "{:?}", p.train_mean(0.0));
        // 30 m out: 30 m of the train still on the climb.
        assert!((p.train_mean(45.0).0 - 0.030 * 30.0 / 75.0).abs() < 1e-12);
        assert!(p.train_mean(75.0).0.abs() < 1e-12, "the tail has left the climb");
        assert_eq!(p.limit_at(-1.0), 40.0 * KMH);
        assert_eq!(p.limit_at(0.0), 100.0 * KMH, "the head is on the new section");
        assert_eq!(p.altitude_gain_m(), 0.0);
        // Without a lead-in the climb is unknown to the section.
        assert!(SectionProfile::new(&s, 75.0).train_mean(0.0).0.abs() < 1e-12);
    }
}
