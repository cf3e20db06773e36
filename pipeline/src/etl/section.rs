//! Sectioning (issue 4, item 6 in part): a routed path between two stations — its points with
//! the track attributes OSM gives, and the elevation profile — becomes the subsections of one
//! track section: split where the speed limit or the power supply changes (hard boundaries)
//! or where the gradient class changes for longer than a minimum length (hysteresis), with
//! equal neighbours merged. Altitudes telescope, so lengths and the total rise are kept
//! exactly. Curve radii come from the geometry: the path's local radius at every point, its
//! Röckl curve resistance integrated along the path; subsections split where that resistance
//! changes class (as for gradients), and each states the **equivalent radius**, at which
//! Röckl's law gives the subsection's mean curve resistance, so that ∫ r(R(s)) ds over it —
//! the curve work — is the path's (issue 20, item 2; before, the tightest radius stood for
//! the whole subsection and a subsection "turned" three to seven times what its path does).

use ddm::track::{Subsection, SupplyType};

use super::dem::Profile;
use super::geom::local_xy;

/// One point of the routed path, with the attributes of the track that leaves it.
#[derive(Debug, Clone, PartialEq)]
pub struct PathPoint {
    pub s_m: f64,
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub max_speed_kmh: f64,
    pub supply_type: SupplyType,
    pub voltage_v: Option<f64>,
    pub frequency_hz: Option<f64>,
    pub tunnel: bool,
}

#[derive(Debug, Clone, Copy)]
pub struct SectionRules {
    /// Width of a gradient class, ‰.
    pub grade_class_permille: f64,
    /// A gradient change shorter than this does not start a subsection, m.
    pub min_length_m: f64,
    /// Spacing of the points a curve radius is measured over, m.
    pub radius_chord_m: f64,
    /// Radii above this count as straight, m.
    pub straight_radius_m: f64,
    /// Width of a curve-resistance class, ‰ (an equivalent gradient, like the gradient's).
    pub curve_class_permille: f64,
}

impl Default for SectionRules {
    fn default() -> SectionRules {
        SectionRules {
            grade_class_permille: 2.0,
            min_length_m: 300.0,
            radius_chord_m: 60.0,
            straight_radius_m: 3000.0,
            // 0.5 ‰: class 0 is straight or nearly (R > 2,650 m), the next R 1,355–2,650 m
            // (estimate, as fine as a gradient class is for the force it stands for).
            curve_class_permille: 0.5,
        }
    }
}

#[cfg(test)]
/// Radius of the circle through three points (planar, metres around the middle point).
pub fn circumradius_m(a: (f64, f64), b: (f64, f64), c: (f64, f64)) -> f64 {
    let (ax, ay) = local_xy(b, a);
    let (cx, cy) = local_xy(b, c);
    let (ab, bc, ca) =
        ((ax * ax + ay * ay).sqrt(), (cx * cx + cy * cy).sqrt(), ((ax - cx).powi(2) + (ay - cy).powi(2)).sqrt());
    let cross = (ax * cy - ay * cx).abs();
    if cross < 1e-9 { f64::INFINITY } else { ab * bc * ca / (2.0 * cross) }
}

/// Radius of curvature fitted by least squares through `points` (lat, lon), metres; infinite
/// on a straight line. In a local plane with the x axis along the chord from the first to the
/// last point, a parabola y = a + b·x + c·x² is fitted to all points (well conditioned for the
/// shallow arcs of railway curves, unlike an algebraic circle fit over a short arc), and its
/// curvature 2c / (1 + b²)^{3/2} is taken at the middle point. Over a window of many points it
/// averages out the noise of OSM geometry that three points alone pass on.
pub fn fitted_radius_m(points: &[(f64, f64)]) -> f64 {
    if points.len() < 3 {
        return f64::INFINITY;
    }
    let mid = points[points.len() / 2];
    let xy: Vec<(f64, f64)> = points.iter().map(|&p| local_xy(mid, p)).collect();
    let (first, last) = (xy[0], xy[xy.len() - 1]);
    let chord = ((last.0 - first.0).powi(2) + (last.1 - first.1).powi(2)).sqrt();
    if chord < 1e-6 {
        return f64::INFINITY;
    }
    let (cos, sin) = ((last.0 - first.0) / chord, (last.1 - first.1) / chord);
    // Rotated onto the chord, around the middle point, and scaled to the chord.
    let uv: Vec<(f64, f64)> =
        xy.iter().map(|&(x, y)| ((x * cos + y * sin) / chord, (-x * sin + y * cos) / chord)).collect();
    let a = nalgebra::DMatrix::from_fn(uv.len(), 3, |i, j| [1.0, uv[i].0, uv[i].0 * uv[i].0][j]);
    let rhs = nalgebra::DVector::from_fn(uv.len(), |i, _| uv[i].1);
    let Ok(sol) = a.svd(true, true).solve(&rhs, 1e-12) else { return f64::INFINITY };
    let (a0, b, c) = (sol[0], sol[1], sol[2]);
    let curvature = 2.0 * c / (1.0 + b * b).powf(1.5) / chord;
    if !(curvature.is_finite() && curvature.abs() > 1e-7) {
        return f64::INFINITY;
    }
    // The parabola's osculating circle starts a geometric fit (Gauss–Newton on the distances
    // of the points from the circle), which removes the parabola's bias on longer arcs.
    let r0 = 1.0 / curvature.abs();
    let normal = (-b, 1.0);
    let norm = (normal.0 * normal.0 + normal.1 * normal.1).sqrt();
    let side = curvature.signum();
    let (cu, cv) = (side * normal.0 / norm * r0 / chord, a0 + side * normal.1 / norm * r0 / chord);
    // Back to metres around the middle point.
    let (mut cx, mut cy, mut r) = ((cu * cos - cv * sin) * chord, (cu * sin + cv * cos) * chord, r0);
    for _ in 0..8 {
        let mut jtj = nalgebra::Matrix3::<f64>::zeros();
        let mut jtr = nalgebra::Vector3::<f64>::zeros();
        for &(x, y) in &xy {
            let d = ((x - cx).powi(2) + (y - cy).powi(2)).sqrt().max(1e-9);
            let j = nalgebra::Vector3::new(-(x - cx) / d, -(y - cy) / d, -1.0);
            jtj += j * j.transpose();
            jtr += j * (d - r);
        }
        let Some(step) = jtj.lu().solve(&(-jtr)) else { break };
        (cx, cy, r) = (cx + step[0], cy + step[1], r + step[2]);
        if step.norm() < 1e-9 * r.abs().max(1.0) {
            break;
        }
    }
    if r.is_finite() && r > 0.0 { r } else { r0 }
}

/// The attributes that start a new subsection when they change: hard (speed, supply) and
/// soft (the gradient's and the curve resistance's classes, subject to the minimum length).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Key {
    speed: f64,
    supply: SupplyType,
    class: i64,
    curve: i64,
}

impl Key {
    fn soft(&self) -> (i64, i64) {
        (self.class, self.curve)
    }
}

/// The path's curve resistance as ∫ r ds from its first point: Röckl's law at the local radius
/// of every point (a fit over the points within ±`radius_chord_m`, [`fitted_radius_m`];
/// straight above `straight_radius_m`), each point's value standing for the stretch from
/// halfway to the point before to halfway to the next.
struct CurveWork {
    /// Cell bounds: point k's value holds over [bounds[k], bounds[k + 1]).
    bounds: Vec<f64>,
    permille: Vec<f64>,
    /// ∫ r ds at each bound.
    cumulative: Vec<f64>,
}

impl CurveWork {
    fn new(points: &[PathPoint], rules: &SectionRules) -> CurveWork {
        let n = points.len();
        let (first, last) = (points.first().map_or(0.0, |p| p.s_m), points.last().map_or(0.0, |p| p.s_m));
        let reach = rules.radius_chord_m + 1e-9;
        let low = ddm::track::range("curve_radius_m").low;
        let mut permille = vec![0.0; n];
        let (mut lo, mut hi) = (0, 0);
        for k in 1..n.saturating_sub(1) {
            let s = points[k].s_m;
            while points[lo].s_m < s - reach {
                lo += 1;
            }
            while hi < n && points[hi].s_m <= s + reach {
                hi += 1;
            }
            // The window always holds the neighbours: where the mapped points lie farther
            // apart than the chord (a gentle curve drawn with few nodes), the circle through
            // them is the curvature there.
            let window: Vec<(f64, f64)> =
                points[lo.min(k - 1)..hi.max(k + 2)].iter().map(|q| (q.lat_deg, q.lon_deg)).collect();
            let radius = fitted_radius_m(&window);
            // A kink sharper than a track file holds is an artefact of the mapped geometry:
            // the tightest radius a line can have stands for it.
            if radius < rules.straight_radius_m {
                permille[k] = ddm::physics::curve_resistance_permille(radius.max(low));
            }
        }
        // The end points, which have no neighbour on one side, take their neighbour's value.
        if n >= 3 {
            (permille[0], permille[n - 1]) = (permille[1], permille[n - 2]);
        }
        // Cell k runs from bounds[k] to bounds[k + 1]: the path's first point, the halfway
        // points, its last point.
        let mut bounds = Vec::with_capacity(n + 1);
        bounds.push(first);
        bounds.extend(points.windows(2).map(|w| 0.5 * (w[0].s_m + w[1].s_m)));
        bounds.push(last);
        let mut cumulative = vec![0.0; n + 1];
        for k in 0..n {
            cumulative[k + 1] = cumulative[k] + permille[k] * (bounds[k + 1] - bounds[k]);
        }
        CurveWork { bounds, permille, cumulative }
    }

    /// ∫ r ds from the path's first point to `s`, ‰·m (continued with the end values
    /// beyond the path's ends).
    fn at(&self, s: f64) -> f64 {
        let n = self.permille.len();
        if n == 0 {
            return 0.0;
        }
        let k = self.bounds[1..n].partition_point(|&b| b <= s);
        self.cumulative[k] + self.permille[k] * (s - self.bounds[k])
    }

    /// The mean curve resistance over [from, to], ‰.
    fn mean(&self, from: f64, to: f64) -> f64 {
        if to > from { (self.at(to) - self.at(from)) / (to - from) } else { 0.0 }
    }
}

/// Build the subsections of one section.
/// The points of the path driven the other way: positions from the other end, each point
/// carrying the attributes of the edge that now leaves it (the one that reached it before);
/// `total_m` is the path's length.
pub fn reverse_points(points: &[PathPoint], total_m: f64) -> Vec<PathPoint> {
    let n = points.len();
    (0..n)
        .map(|i| {
            let at = &points[n - 1 - i];
            let edge = &points[(n as isize - 2 - i as isize).max(0) as usize];
            PathPoint { s_m: total_m - at.s_m, lat_deg: at.lat_deg, lon_deg: at.lon_deg, ..edge.clone() }
        })
        .collect()
}

/// Subsections of the other direction: in reverse order, rises and inclinations negated.
pub fn reverse_subsections(subs: Vec<Subsection>) -> Vec<Subsection> {
    subs.into_iter()
        .rev()
        .map(|s| Subsection {
            // (+ 0.0 keeps a level stretch at 0, not −0.)
            altitude_difference_m: -s.altitude_difference_m + 0.0,
            inclination_permille: -s.inclination_permille + 0.0,
            ..s
        })
        .collect()
}

pub fn subsections(points: &[PathPoint], profile: &Profile, rules: &SectionRules) -> Vec<Subsection> {
    let n = profile.s_m.len();
    if n < 2 || points.is_empty() {
        return vec![];
    }
    let attrs_at = |s: f64| {
        let i = points.partition_point(|p| p.s_m <= s).saturating_sub(1);
        &points[i]
    };
    let curves = CurveWork::new(points, rules);
    // Fine pieces at the profile's resolution.
    struct Piece {
        from: f64,
        to: f64,
        z0: f64,
        z1: f64,
        key: Key,
        attrs: usize,
    }
    let index_of = |s: f64| points.partition_point(|p| p.s_m <= s).saturating_sub(1);
    let mut pieces: Vec<Piece> = (0..n - 1)
        .map(|k| {
            let (s0, s1) = (profile.s_m[k], profile.s_m[k + 1]);
            let (z0, z1) = (profile.elevation_m[k], profile.elevation_m[k + 1]);
            let p = attrs_at(0.5 * (s0 + s1));
            let grade = (z1 - z0) / (s1 - s0) * 1e3;
            Piece {
                from: s0,
                to: s1,
                z0,
                z1,
                key: Key {
                    speed: p.max_speed_kmh,
                    supply: p.supply_type,
                    class: (grade / rules.grade_class_permille).round() as i64,
                    curve: (curves.mean(s0, s1) / rules.curve_class_permille).round() as i64,
                },
                attrs: index_of(0.5 * (s0 + s1)),
            }
        })
        .collect();
    // Hysteresis: a run of one gradient class shorter than the minimum length, between hard
    // boundaries that do not change, takes the class of the piece before it.
    let mut k = 1;
    while k < pieces.len() {
        let hard = |a: &Key, b: &Key| a.speed != b.speed || a.supply != b.supply;
        if pieces[k].key.soft() != pieces[k - 1].key.soft() && !hard(&pieces[k].key, &pieces[k - 1].key) {
            let start = pieces[k].from;
            let mut j = k;
            while j < pieces.len() && pieces[j].key == pieces[k].key {
                j += 1;
            }
            let run = pieces[j - 1].to - start;
            if run < rules.min_length_m && j < pieces.len() {
                let (class, curve) = pieces[k - 1].key.soft();
                for p in &mut pieces[k..j] {
                    (p.key.class, p.key.curve) = (class, curve);
                }
            }
            k = j.max(k + 1);
        } else {
            k += 1;
        }
    }
    // Merge equal neighbours.
    let mut out: Vec<(f64, f64, f64, f64, Key, usize)> = Vec::new();
    for p in pieces {
        match out.last_mut() {
            Some(last) if last.4 == p.key => {
                last.1 = p.to;
                last.3 = p.z1;
            }
            _ => out.push((p.from, p.to, p.z0, p.z1, p.key, p.attrs)),
        }
    }
    // A run still shorter than the minimum (at a section's end, or squeezed between two
    // others) joins a neighbour with the same speed and supply, keeping that neighbour's class.
    let same_hard = |a: &Key, b: &Key| a.speed == b.speed && a.supply == b.supply;
    let mut i = 0;
    while i < out.len() {
        if out[i].1 - out[i].0 < rules.min_length_m && out.len() > 1 {
            let prev_ok = i > 0 && same_hard(&out[i - 1].4, &out[i].4);
            let next_ok = i + 1 < out.len() && same_hard(&out[i + 1].4, &out[i].4);
            if prev_ok {
                let cur = out.remove(i);
                out[i - 1].1 = cur.1;
                out[i - 1].3 = cur.3;
                i = i.saturating_sub(1);
                continue;
            } else if next_ok {
                let cur = out.remove(i);
                out[i].0 = cur.0;
                out[i].2 = cur.2;
                continue;
            }
        }
        i += 1;
    }
    // Neighbours that became equal merge too.
    let mut merged: Vec<(f64, f64, f64, f64, Key, usize)> = Vec::new();
    for o in out {
        match merged.last_mut() {
            Some(last) if last.4 == o.4 => {
                last.1 = o.1;
                last.3 = o.3;
            }
            _ => merged.push(o),
        }
    }
    let out = merged;
    out.into_iter()
        .map(|(from, to, z0, z1, key, ai)| {
            let a = &points[ai];
            let length = to - from;
            let dh = z1 - z0;
            // The equivalent radius: Röckl's law at it gives the path's mean curve resistance
            // over the subsection (none where that is nil, or wider than a track file holds).
            let radius = ddm::physics::equivalent_curve_radius_m(curves.mean(from, to))
                .filter(|&r| r <= ddm::track::range("curve_radius_m").high);
            Subsection {
                length_m: length,
                altitude_difference_m: dh,
                inclination_permille: dh / length * 1e3,
                max_speed_kmh: key.speed,
                supply_type: key.supply,
                power_supply_kw: None,
                voltage_v: (key.supply != SupplyType::None).then_some(a.voltage_v).flatten(),
                frequency_hz: (key.supply != SupplyType::None).then_some(a.frequency_hz).flatten(),
                curve_radius_m: radius,
                tunnel: points.iter().any(|p| p.s_m >= from && p.s_m <= to && p.tunnel),
                source: Some("OSM (speed, supply, geometry); SRTM via GDAL (elevation)".into()),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::super::geom::{distance_m, from_local_xy, point_between};
    use super::*;

    fn point(s: f64, kmh: f64, supply: SupplyType) -> PathPoint {
        PathPoint {
            s_m: s,
            lat_deg: 49.0,
            lon_deg: 8.0 + s / 73_000.0,
            max_speed_kmh: kmh,
            supply_type: supply,
            voltage_v: Some(15000.0),
            frequency_hz: Some(16.7),
            tunnel: false,
        }
    }

    fn profile(len: f64, z: impl Fn(f64) -> f64) -> Profile {
        let n = (len / 25.0) as usize;
        let s: Vec<f64> = (0..=n).map(|k| k as f64 * len / n as f64).collect();
        Profile { elevation_m: s.iter().map(|&x| z(x)).collect(), s_m: s, voids_filled: 0 }
    }

    #[test]
    fn speed_and_supply_changes_split_and_lengths_and_rise_are_kept() {
        let pts = vec![
            point(0.0, 80.0, SupplyType::None),
            point(2000.0, 120.0, SupplyType::None),
            point(5000.0, 120.0, SupplyType::Overhead),
        ];
        // 4 ‰ up to 3 km, then level.
        let prof = profile(8000.0, |s| 100.0 + 0.004 * s.min(3000.0));
        let subs = subsections(&pts, &prof, &SectionRules::default());
        let total: f64 = subs.iter().map(|s| s.length_m).sum();
        let rise: f64 = subs.iter().map(|s| s.altitude_difference_m).sum();
        assert!((total - 8000.0).abs() < 1e-9);
        assert!((rise - 12.0).abs() < 1e-9);
        let bounds: Vec<f64> = subs
            .iter()
            .scan(0.0, |acc, s| {
                *acc += s.length_m;
                Some(*acc)
            })
            .collect();
        assert_eq!(subs.len(), 4, "{subs:?}");
        assert!(
            (bounds[0] - 2000.0).abs() < 1e-9 && (bounds[1] - 3000.0).abs() < 1e-9 && (bounds[2] - 5000.0).abs() < 1e-9
        );
        assert_eq!((subs[0].max_speed_kmh, subs[3].supply_type), (80.0, SupplyType::Overhead));
        assert!((subs[0].inclination_permille - 4.0).abs() < 1e-9 && subs[2].inclination_permille.abs() < 1e-9);
        assert_eq!(subs[3].voltage_v, Some(15000.0));
        assert_eq!(subs[0].voltage_v, None);
    }

    #[test]
    fn a_short_bump_does_not_start_a_subsection() {
        let pts = vec![point(0.0, 100.0, SupplyType::None)];
        // Level, with a 150 m, 10 ‰ bump in the middle: shorter than the 300 m minimum.
        let prof = profile(3000.0, |s| {
            if (1500.0..1650.0).contains(&s) {
                200.0 + 0.01 * (s - 1500.0)
            } else if s >= 1650.0 {
                201.5
            } else {
                200.0
            }
        });
        let subs = subsections(&pts, &prof, &SectionRules::default());
        assert_eq!(subs.len(), 1, "{subs:?}");
        assert!((subs[0].altitude_difference_m - 1.5).abs() < 1e-9);
    }

    #[test]
    fn the_curve_radius_comes_from_the_geometry() {
        // Points on a 500 m circle.
        let r = 500.0;
        let (lat0, lon0) = (49.0f64, 8.0f64);
        let pts: Vec<PathPoint> = (0..=40)
            .map(|k| {
                let a = k as f64 * 0.02;
                let (lat_deg, lon_deg) = from_local_xy((lat0, lon0), (r * a.sin(), r * (1.0 - a.cos())));
                PathPoint { s_m: r * a, lat_deg, lon_deg, ..point(0.0, 100.0, SupplyType::None) }
            })
            .collect();
        let len = pts.last().unwrap().s_m;
        let subs = subsections(&pts, &profile(len, |_| 100.0), &SectionRules::default());
        let radius = subs[0].curve_radius_m.expect("curved");
        assert!((radius - 500.0).abs() / 500.0 < 0.02, "radius {radius}");
        // Three points on a great circle: straight. (A parallel is not: at 49° N it curves
        // with the radius R / tan 49° ≈ 5,538 km.)
        let (a, c) = ((49.0, 8.0), (49.0, 8.002));
        assert!(circumradius_m(a, point_between(a, c, distance_m(a, c) / 2.0), c) > 1e8);
        let parallel = circumradius_m(a, (49.0, 8.001), c);
        assert!((parallel / (6_371_008.8 / 49f64.to_radians().tan()) - 1.0).abs() < 0.01, "{parallel}");
    }

    /// A path of known arcs — 500 m straight, 90° at 500 m, 1,000 m straight, 30° at 300 m,
    /// 600 m straight — gives the closed-form curve work ∫ r(R) ds (Röckl) within 2 %, and its
    /// subsections turn (Σ length / radius) what the path turns, within 5 % (issue 20, item 2;
    /// the tightest radius over a subsection gave several times both).
    #[test]
    fn subsections_keep_the_curve_work_and_the_turning_of_known_arcs() {
        use std::f64::consts::FRAC_PI_2;
        let arcs = [
            (500.0, 0.0),
            (500.0 * FRAC_PI_2, 1.0 / 500.0),
            (1000.0, 0.0),
            (300.0 * FRAC_PI_2 / 3.0, -1.0 / 300.0),
            (600.0, 0.0),
        ];
        let total: f64 = arcs.iter().map(|a| a.0).sum();
        let heading = |s: f64| {
            let (mut h, mut at) = (0.0, 0.0);
            for &(len, k) in &arcs {
                h += k * (s - at).clamp(0.0, len);
                at += len;
            }
            h
        };
        let step = 10.0;
        let pts: Vec<PathPoint> = along(total, step, heading, |_| (0.0, 0.0))
            .into_iter()
            .enumerate()
            .map(|(k, (lat_deg, lon_deg))| PathPoint {
                s_m: k as f64 * step,
                lat_deg,
                lon_deg,
                ..point(0.0, 100.0, SupplyType::None)
            })
            .collect();
        let len = pts.last().unwrap().s_m;
        let subs = subsections(&pts, &profile(len, |_| 100.0), &SectionRules::default());
        let r = ddm::physics::curve_resistance_permille;
        let work: f64 = subs.iter().map(|s| s.curve_radius_m.map_or(0.0, r) * s.length_m).sum();
        let closed = r(500.0) * 500.0 * FRAC_PI_2 + r(300.0) * 300.0 * FRAC_PI_2 / 3.0;
        assert!((work / closed - 1.0).abs() < 0.02, "curve work {work:.1} ‰·m, closed form {closed:.1}: {subs:#?}");
        let turning: f64 = subs.iter().map(|s| s.curve_radius_m.map_or(0.0, |r| s.length_m / r)).sum();
        let geometric = FRAC_PI_2 + FRAC_PI_2 / 3.0;
        assert!(
            (turning / geometric - 1.0).abs() < 0.05,
            "turning {:.1}°, the path's {:.1}°",
            turning.to_degrees(),
            geometric.to_degrees()
        );
    }

    /// Points (lat, lon) at arc length `s` along a curve whose heading at `s` is `heading(s)`,
    /// integrated in the local plane at (49° N, 8° E), every `step` metres.
    fn along(
        length: f64,
        step: f64,
        heading: impl Fn(f64) -> f64,
        noise: impl Fn(usize) -> (f64, f64),
    ) -> Vec<(f64, f64)> {
        let (mut x, mut y, mut out) = (0.0, 0.0, Vec::new());
        let n = (length / step) as usize;
        for k in 0..=n {
            let (dx, dy) = noise(k);
            out.push(from_local_xy((49.0, 8.0), (x + dx, y + dy)));
            // Midpoint rule on the heading over the step.
            let h = heading((k as f64 + 0.5) * step);
            x += step * h.cos();
            y += step * h.sin();
        }
        out
    }

    #[test]
    fn a_fitted_circle_gives_the_radius_of_a_real_circle() {
        for r in [190.0, 500.0, 1200.0] {
            let pts = along(120.0, 10.0, |s| s / r, |_| (0.0, 0.0));
            let fit = fitted_radius_m(&pts);
            assert!((fit - r).abs() / r < 0.002, "{r} m: fitted {fit} m");
        }
        let straight = along(120.0, 10.0, |_| 0.3, |_| (0.0, 0.0));
        assert!(fitted_radius_m(&straight) > 1e5, "a straight line is straight");
    }

    /// OSM geometry carries noise of a metre or so: over a window of points the fit stays near
    /// the true radius where three points 60 m apart do not.
    #[test]
    fn on_noisy_geometry_the_fit_beats_three_points() {
        let r = 500.0;
        // Deterministic ±0.6 m noise across the track.
        let noise = |k: usize| {
            let u = ((k as f64 * 12.9898).sin() * 43758.5453).fract() - 0.5;
            (0.0, 1.2 * u)
        };
        let (mut fit_err, mut three_err) = (Vec::new(), Vec::new());
        for start in 0..20 {
            let pts = along(120.0, 5.0, |s| (s + start as f64 * 7.0) / r, |k| noise(k + 31 * start));
            fit_err.push((fitted_radius_m(&pts) - r).abs() / r);
            let (a, b, c) = (pts[0], pts[pts.len() / 2], pts[pts.len() - 1]);
            three_err.push((circumradius_m(a, b, c) - r).abs() / r);
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        assert!(mean(&fit_err) < mean(&three_err), "fit {:.3}, three points {:.3}", mean(&fit_err), mean(&three_err));
        assert!(mean(&fit_err) < 0.15, "fit error {:.3}", mean(&fit_err));
    }

    /// A clothoid (curvature rising linearly to 1/300 m over 300 m): the fit over a ±60 m
    /// window follows the local radius, as the closed form 300 m · 300 m / s says.
    #[test]
    fn on_a_clothoid_the_fit_follows_the_local_radius() {
        let (l, r_end) = (300.0, 300.0);
        let pts = along(l, 5.0, |s| s * s / (2.0 * r_end * l), |_| (0.0, 0.0));
        for centre in [150.0, 200.0, 240.0] {
            let k = (centre / 5.0) as usize;
            let window = &pts[k - 12..=k + 12];
            let local = r_end * l / centre;
            let fit = fitted_radius_m(window);
            assert!((fit - local).abs() / local < 0.03, "at {centre} m: fitted {fit} m, local {local} m");
        }
    }
}
