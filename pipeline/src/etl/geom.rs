//! Geometry on the sphere for the ETL stages, on the crates made for it: distances, bearings
//! and points along a path from `geo` (haversine on the GRS80 mean radius), the local plane a
//! curve is fitted in from geo's distance and bearing (azimuthal equidistant), and a grid index
//! for "what lies within r metres of here".
//!
//! Positions are `(lat, lon)` in degrees throughout the ETL (the order OSM, GTFS and the
//! station list use); geo's points are `(x = lon, y = lat)`, and the conversion lives here only.

use geo::{Bearing, Distance, Haversine, InterpolatePoint, Point};

/// A position: latitude and longitude, degrees.
pub type LatLon = (f64, f64);

fn point(p: LatLon) -> Point<f64> {
    Point::new(p.1, p.0)
}

/// Great-circle distance, metres (haversine, GRS80 mean radius 6,371,008.8 m).
pub fn distance_m(a: LatLon, b: LatLon) -> f64 {
    Haversine.distance(point(a), point(b))
}

/// Initial bearing from `a` to `b`, degrees clockwise from north, in [0, 360).
pub fn bearing_deg(a: LatLon, b: LatLon) -> f64 {
    Haversine.bearing(point(a), point(b))
}

/// The point `d_m` metres from `a` along the great circle to `b`.
pub fn point_between(a: LatLon, b: LatLon, d_m: f64) -> LatLon {
    let p = Haversine.point_at_distance_between(point(a), point(b), d_m);
    (p.y(), p.x())
}

/// Distance along a polyline at each of its points, from 0 at the first.
pub fn cumulative_m(points: &[LatLon]) -> Vec<f64> {
    let mut c = Vec::with_capacity(points.len());
    c.push(0.0);
    for w in points.windows(2) {
        c.push(c[c.len() - 1] + distance_m(w[0], w[1]));
    }
    c
}

/// The point at distance `s_m` along a polyline whose [`cumulative_m`] is `cum` (clamped to
/// its ends).
pub fn point_along(points: &[LatLon], cum: &[f64], s_m: f64) -> LatLon {
    let i = cum.partition_point(|&c| c <= s_m).clamp(1, points.len() - 1);
    let seg = cum[i] - cum[i - 1];
    if seg <= 0.0 {
        return points[i - 1];
    }
    point_between(points[i - 1], points[i], (s_m - cum[i - 1]).clamp(0.0, seg))
}

/// `p` in a plane around `origin`, metres east and north: the azimuthal equidistant
/// projection (distance and bearing from the origin kept exactly), good to a few parts per
/// million for the 100 m windows curves are fitted over.
pub fn local_xy(origin: LatLon, p: LatLon) -> (f64, f64) {
    let d = distance_m(origin, p);
    if d == 0.0 {
        return (0.0, 0.0);
    }
    let b = bearing_deg(origin, p).to_radians();
    (d * b.sin(), d * b.cos())
}

/// The inverse of [`local_xy`]: the position `xy` metres east and north of `origin`.
#[cfg(test)]
pub fn from_local_xy(origin: LatLon, xy: (f64, f64)) -> LatLon {
    use geo::Destination;
    let d = xy.0.hypot(xy.1);
    if d == 0.0 {
        return origin;
    }
    let p = Haversine.destination(point(origin), xy.0.atan2(xy.1).to_degrees(), d);
    (p.y(), p.x())
}

/// Metres in one degree of latitude on the haversine sphere.
fn m_per_deg() -> f64 {
    Haversine.radius().to_radians()
}

/// Points indexed for radius and nearest look-ups, answered in metres: a query takes the
/// latitude–longitude box around the circle and keeps what lies within the radius by
/// great-circle distance.
///
/// The index is a grid of [`CELL_DEG`] cells over the points, each cell's points contiguous in
/// one array: 20 bytes a point with the point itself (an R-tree of the same points, `rstar`,
/// took 88; a country's track graph has millions of nodes). A query visits the cells the box
/// touches, a few for the radii the stages ask (150 m – 1 km).
#[derive(Debug, Clone)]
pub struct PointIndex {
    points: Vec<LatLon>,
    /// The indices of the finite points, grouped by cell in key order, rising within a cell.
    order: Vec<u32>,
    /// Each occupied cell's key and the start of its points in `order`, by rising key; one
    /// more entry (key `u64::MAX`) ends the last.
    cells: Vec<(u64, u32)>,
}

/// The side of a grid cell, degrees [E: ≈ 220 m of latitude, so that a 150 m query touches
/// a few cells and a cell of a busy station holds a few dozen track nodes].
const CELL_DEG: f64 = 0.002;
/// Cells along a circle of latitude: the key is row × COLUMNS + column.
const COLUMNS: u64 = (360.0 / CELL_DEG) as u64 + 2;

/// The row (latitude) and column (longitude) of the cell holding a position, clamped to the
/// globe.
fn cell_of(lat: f64, lon: f64) -> (u64, u64) {
    let row = ((lat.clamp(-90.0, 90.0) + 90.0) / CELL_DEG).floor() as u64;
    let col = ((lon.clamp(-180.0, 180.0) + 180.0) / CELL_DEG).floor() as u64;
    (row, col.min(COLUMNS - 1))
}

impl PointIndex {
    /// Index `points`, each known by its position in the slice; points that are not finite
    /// are left out.
    pub fn new(points: impl IntoIterator<Item = LatLon>) -> PointIndex {
        let points: Vec<LatLon> = points.into_iter().collect();
        let key = |p: LatLon| {
            let (row, col) = cell_of(p.0, p.1);
            row * COLUMNS + col
        };
        let mut order: Vec<u32> = (0..points.len())
            .filter(|&i| points[i].0.is_finite() && points[i].1.is_finite())
            .map(|i| u32::try_from(i).expect("fewer than 2³² points"))
            .collect();
        order.sort_by_key(|&i| (key(points[i as usize]), i));
        let mut cells: Vec<(u64, u32)> = Vec::new();
        for (at, &i) in order.iter().enumerate() {
            let k = key(points[i as usize]);
            if cells.last().is_none_or(|&(last, _)| last != k) {
                cells.push((k, at as u32));
            }
        }
        cells.push((u64::MAX, order.len() as u32));
        PointIndex { points, order, cells }
    }

    /// Every point within `radius_m` of `at`, with its distance, nearest first (ties by index).
    pub fn within(&self, at: LatLon, radius_m: f64) -> Vec<(usize, f64)> {
        if !(at.0.is_finite() && at.1.is_finite() && radius_m >= 0.0) {
            return Vec::new();
        }
        // A small margin over the sphere's degree, so that the box holds the whole circle.
        let dlat = radius_m / m_per_deg() * 1.001 + 1e-9;
        let widest = (at.0.abs() + dlat).min(89.9).to_radians().cos();
        let dlon = (dlat / widest).min(180.0);
        let (south, north, west, east) = (at.0 - dlat, at.0 + dlat, at.1 - dlon, at.1 + dlon);
        let ((row0, col0), (row1, col1)) = (cell_of(south, west), cell_of(north, east));
        let mut out: Vec<(usize, f64)> = Vec::new();
        for row in row0..=row1 {
            // The occupied cells of this row within the box: one run of `cells`.
            let first = self.cells.partition_point(|&(k, _)| k < row * COLUMNS + col0);
            let mut c = first;
            while self.cells[c].0 <= row * COLUMNS + col1 {
                let (from, to) = (self.cells[c].1 as usize, self.cells[c + 1].1 as usize);
                for &i in &self.order[from..to] {
                    let p = self.points[i as usize];
                    if (south..=north).contains(&p.0) && (west..=east).contains(&p.1) {
                        let d = distance_m(at, p);
                        if d <= radius_m {
                            out.push((i as usize, d));
                        }
                    }
                }
                c += 1;
            }
        }
        out.sort_by(|x, y| x.1.total_cmp(&y.1).then(x.0.cmp(&y.0)));
        out
    }

    /// The point nearest to `at` within `radius_m` (the lowest index among equals).
    pub fn nearest(&self, at: LatLon, radius_m: f64) -> Option<usize> {
        self.within(at, radius_m).first().map(|&(i, _)| i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances_and_bearings_match_closed_forms_on_the_sphere() {
        let r = 6_371_008.8;
        // Along a meridian: R·Δφ.
        let d = distance_m((48.0, 10.0), (49.0, 10.0));
        assert!((d - r * 1f64.to_radians()).abs() < 1e-6, "{d}");
        // Along the equator: R·Δλ; bearing east.
        assert!((distance_m((0.0, 10.0), (0.0, 11.0)) - r * 1f64.to_radians()).abs() < 1e-6);
        assert!((bearing_deg((0.0, 10.0), (0.0, 11.0)) - 90.0).abs() < 1e-9);
        assert!((bearing_deg((49.0, 10.0), (48.0, 10.0)) - 180.0).abs() < 1e-9);
        // A point along the way lies on it: distances add up.
        let (a, b) = ((47.5, 9.9), (47.6, 10.2));
        let m = point_between(a, b, 1234.5);
        assert!((distance_m(a, m) - 1234.5).abs() < 1e-6);
        assert!((distance_m(a, m) + distance_m(m, b) - distance_m(a, b)).abs() < 1e-6);
    }

    #[test]
    fn the_local_plane_keeps_distances_from_its_origin_and_is_nearly_flat_nearby() {
        let o = (49.4, 8.7);
        let p = point_between(o, (49.401, 8.702), 80.0);
        let (x, y) = local_xy(o, p);
        assert!(((x * x + y * y).sqrt() - 80.0).abs() < 1e-6, "{}", (x * x + y * y).sqrt());
        let back = from_local_xy(o, (x, y));
        assert!(distance_m(back, p) < 1e-6, "{back:?} against {p:?}");
        assert!(x > 0.0 && y > 0.0, "north-east of the origin: ({x}, {y})");
        // Two points 100 m apart 50 m from the origin: the plane's distance within 1e-5.
        let (a, b) = (point_between(o, (49.41, 8.7), 50.0), point_between(o, (49.4, 8.71), 50.0));
        let (ax, ay) = local_xy(o, a);
        let (bx, by) = local_xy(o, b);
        let plane = ((ax - bx).powi(2) + (ay - by).powi(2)).sqrt();
        assert!((plane / distance_m(a, b) - 1.0).abs() < 1e-5, "{plane} against {}", distance_m(a, b));
    }

    #[test]
    fn the_index_finds_exactly_what_a_full_scan_finds() {
        // A deterministic cloud around 54° N (where a degree of longitude is 0.59 of one of
        // latitude), checked against a brute-force scan for several radii.
        let mut s = 12345u64;
        let mut next = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let pts: Vec<LatLon> = (0..3000).map(|_| (53.9 + 0.2 * next(), 9.9 + 0.2 * next())).collect();
        let idx = PointIndex::new(pts.iter().copied());
        for (k, radius) in [(0, 50.0), (1, 400.0), (2, 1500.0)] {
            let at = pts[k * 100];
            let mut scan: Vec<(usize, f64)> =
                pts.iter().enumerate().map(|(i, &p)| (i, distance_m(at, p))).filter(|&(_, d)| d <= radius).collect();
            scan.sort_by(|x, y| x.1.total_cmp(&y.1).then(x.0.cmp(&y.0)));
            assert_eq!(idx.within(at, radius), scan, "radius {radius}");
            assert_eq!(idx.nearest(at, radius), Some(k * 100));
        }
        assert!(idx.within((f64::NAN, 10.0), 100.0).is_empty());
    }
}
