//! Environment module: the laws of driving dynamics (paper, Eq. 1–2).
//!
//! M·ρ·dv/dt = F_N − W_roll − W_bearing − W_drag − W_curve + F_Z − F_B, with the gradient
//! force F_N = −M·g·sin α. Gradient and curvature are averaged over the train's length by the
//! compiled profile (`crate::profile`); this module holds the point laws.

/// Standard gravity, m/s².
pub const G: f64 = 9.80665;
/// One km/h in m/s.
pub const KMH: f64 = 1.0 / 3.6;
/// Joules per kWh.
pub const J_PER_KWH: f64 = 3.6e6;

/// Curtius–Kniffler wheel–rail adhesion coefficient, μ(v) = 0.161 + 7.5 / (v_kmh + 44)
/// (physics.md [S]); 0.331 at standstill.
#[inline]
pub fn adhesion_coefficient(v_mps: f64) -> f64 {
    0.161 + 7.5 / (v_mps * 3.6 + 44.0)
}

/// Specific curve resistance after Röckl for standard gauge, in N per kN of train weight
/// (= ‰ of equivalent gradient): 650/(R − 55) for R ≥ 300 m, 500/(R − 30) below (physics.md [S]).
#[inline]
pub fn curve_resistance_permille(radius_m: f64) -> f64 {
    if radius_m >= 300.0 {
        650.0 / (radius_m - 55.0)
    } else if radius_m > 30.0 {
        500.0 / (radius_m - 30.0)
    } else {
        // Tighter than any running line; cap at the 50 m value rather than divide by zero.
        25.0
    }
}

/// The radius at which Röckl's law gives `permille` (the inverse of
/// [`curve_resistance_permille`]): the equivalent radius of a stretch whose curve resistance,
/// averaged over its length, is `permille`. Where both branches of the law reach the value
/// (1.85–2.65 ‰, around the law's step at 300 m), the wider radius; `None` for straight
/// track (0 ‰ or less); at most 25 ‰ (the law's cap, 50 m).
pub fn equivalent_curve_radius_m(permille: f64) -> Option<f64> {
    if !(permille > 0.0) {
        return None;
    }
    let wide = 650.0 / permille + 55.0;
    Some(if wide >= 300.0 { wide } else { (500.0 / permille.min(25.0) + 30.0).min(300.0) })
}

/// `x / dt`, without the division where `dt` is 1 (the default step), where it is exactly
/// `x`: a step's rates are on the chain of dependent operations that sets a step's time.
#[inline(always)]
pub fn per_step(x: f64, dt: f64) -> f64 {
    if dt == 1.0 { x } else { x / dt }
}

/// sin α for an inclination given as a ratio (rise over run).
#[inline]
pub fn sin_of_inclination(ratio: f64) -> f64 {
    ratio / (1.0 + ratio * ratio).sqrt()
}

/// Linear interpolation in sorted `(x, y)` points, clamped at both ends. The tables are short
/// (efficiency curves, effort diagrams), so a linear scan beats a binary search.
#[inline]
pub fn interpolate(points: &[(f64, f64)], x: f64) -> f64 {
    let Some(&(x0, y0)) = points.first() else { return 0.0 };
    if x <= x0 {
        return y0;
    }
    let mut prev = (x0, y0);
    for &(x1, y1) in &points[1..] {
        if x < x1 {
            return prev.1 + (y1 - prev.1) * (x - prev.0) / (x1 - prev.0);
        }
        prev = (x1, y1);
    }
    prev.1
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_equivalent_radius_inverts_rockls_law() {
        use super::{curve_resistance_permille as r, equivalent_curve_radius_m as inv};
        for radius in [50.0, 120.0, 299.0, 300.0, 500.0, 1000.0, 5000.0] {
            let back = inv(r(radius)).unwrap();
            assert!((r(back) / r(radius) - 1.0).abs() < 1e-12, "{radius} m: {back} m");
        }
        assert_eq!(inv(0.0), None);
        assert_eq!(inv(-1.0), None);
        assert_eq!(inv(f64::NAN), None);
    }

    use super::*;

    #[test]
    fn adhesion_at_standstill_is_the_dry_rail_value() {
        assert!((adhesion_coefficient(0.0) - (0.161 + 7.5 / 44.0)).abs() < 1e-12);
        assert!((adhesion_coefficient(100.0 * KMH) - (0.161 + 7.5 / 144.0)).abs() < 1e-12);
    }

    #[test]
    fn roeckl_branches() {
        assert!((curve_resistance_permille(355.0) - 650.0 / 300.0).abs() < 1e-12);
        assert!((curve_resistance_permille(280.0) - 500.0 / 250.0).abs() < 1e-12);
    }

    #[test]
    fn interpolation_is_linear_and_clamped() {
        let p = [(0.0, 1.0), (2.0, 3.0), (4.0, 3.0)];
        assert_eq!(interpolate(&p, -1.0), 1.0);
        assert_eq!(interpolate(&p, 1.0), 2.0);
        assert_eq!(interpolate(&p, 3.0), 3.0);
        assert_eq!(interpolate(&p, 9.0), 3.0);
    }
}
