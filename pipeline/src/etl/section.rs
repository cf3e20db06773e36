//! Sectioning (issue 4, item 6 in part): a routed path between two stations — its points with
//! the track attributes OSM gives, and the elevation profile — becomes the subsections of one
//! track section: split where the speed limit or the power supply changes (hard boundaries)
//! or where the gradient class changes for longer than a minimum length (hysteresis), with
//! equal neighbours merged. Altitudes telescope, so lengths and the total rise are kept
//! exactly. Curve radii come from the geometry.

use ddm::track::{Subsection, SupplyType};

use super::dem::Profile;
use super::graph::haversine_m;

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
}

impl Default for SectionRules {
    fn default() -> SectionRules {
        SectionRules { grade_class_permille: 2.0, min_length_m: 300.0, radius_chord_m: 60.0, straight_radius_m: 3000.0 }
    }
}

/// Radius of the circle through three points (planar, metres around the middle point).
pub fn circumradius_m(a: (f64, f64), b: (f64, f64), c: (f64, f64)) -> f64 {
    let m_per_deg_lat = 111_132.0;
    let m_per_deg_lon = 111_320.0 * b.0.to_radians().cos();
    let xy = |p: (f64, f64)| ((p.1 - b.1) * m_per_deg_lon, (p.0 - b.0) * m_per_deg_lat);
    let (ax, ay) = xy(a);
    let (cx, cy) = xy(c);
    let (ab, bc, ca) =
        ((ax * ax + ay * ay).sqrt(), (cx * cx + cy * cy).sqrt(), ((ax - cx).powi(2) + (ay - cy).powi(2)).sqrt());
    let cross = (ax * cy - ay * cx).abs();
    if cross < 1e-9 { f64::INFINITY } else { ab * bc * ca / (2.0 * cross) }
}

/// The attributes that start a new subsection when they change.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Key {
    speed: f64,
    supply: SupplyType,
    class: i64,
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
        if pieces[k].key.class != pieces[k - 1].key.class && !hard(&pieces[k].key, &pieces[k - 1].key) {
            let start = pieces[k].from;
            let mut j = k;
            while j < pieces.len() && pieces[j].key == pieces[k].key {
                j += 1;
            }
            let run = pieces[j - 1].to - start;
            if run < rules.min_length_m && j < pieces.len() {
                let class = pieces[k - 1].key.class;
                for p in &mut pieces[k..j] {
                    p.key.class = class;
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
            // Tightest radius over the subsection, measured over chords of ~radius_chord_m.
            let inside: Vec<&PathPoint> = points.iter().filter(|p| p.s_m >= from && p.s_m <= to).collect();
            let mut radius = f64::INFINITY;
            for (i, b) in inside.iter().enumerate() {
                let before = inside[..i].iter().rev().find(|p| b.s_m - p.s_m >= rules.radius_chord_m);
                let after = inside[i + 1..].iter().find(|p| p.s_m - b.s_m >= rules.radius_chord_m);
                if let (Some(x), Some(y)) = (before, after) {
                    radius = radius.min(circumradius_m(
                        (x.lat_deg, x.lon_deg),
                        (b.lat_deg, b.lon_deg),
                        (y.lat_deg, y.lon_deg),
                    ));
                }
            }
            Subsection {
                length_m: length,
                altitude_difference_m: dh,
                inclination_permille: dh / length * 1e3,
                max_speed_kmh: key.speed,
                supply_type: key.supply,
                power_supply_kw: None,
                voltage_v: (key.supply != SupplyType::None).then_some(a.voltage_v).flatten(),
                frequency_hz: (key.supply != SupplyType::None).then_some(a.frequency_hz).flatten(),
                curve_radius_m: (radius < rules.straight_radius_m).then_some(radius),
                tunnel: inside.iter().any(|p| p.tunnel),
                source: Some("OSM (speed, supply, geometry); SRTM via GDAL (elevation)".into()),
            }
        })
        .collect()
}

/// Cumulative distances for a polyline, for building [`PathPoint`]s.
pub fn cumulative_m(points: &[(f64, f64)]) -> Vec<f64> {
    let mut c = vec![0.0];
    for w in points.windows(2) {
        c.push(c.last().unwrap() + haversine_m(w[0], w[1]));
    }
    c
}

#[cfg(test)]
mod tests {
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
        let m_lat = 111_132.0;
        let m_lon = 111_320.0 * lat0.to_radians().cos();
        let pts: Vec<PathPoint> = (0..=40)
            .map(|k| {
                let a = k as f64 * 0.02;
                let (x, y) = (r * a.sin(), r * (1.0 - a.cos()));
                PathPoint {
                    s_m: r * a,
                    lat_deg: lat0 + y / m_lat,
                    lon_deg: lon0 + x / m_lon,
                    ..point(0.0, 100.0, SupplyType::None)
                }
            })
            .collect();
        let len = pts.last().unwrap().s_m;
        let subs = subsections(&pts, &profile(len, |_| 100.0), &SectionRules::default());
        let radius = subs[0].curve_radius_m.expect("curved");
        assert!((radius - 500.0).abs() / 500.0 < 0.02, "radius {radius}");
        assert!(circumradius_m((49.0, 8.0), (49.0, 8.001), (49.0, 8.002)).is_infinite());
    }
}
