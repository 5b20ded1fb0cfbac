//! Angle conventions (docs/spec.md §1).
//!
//! Yaw is measured from +x, positive clockwise toward +y (x north, y east, z down).
//! Every stored or compared angle lives in [−π, π).

use std::f64::consts::PI;

/// Wraps `a` into [−π, π).
///
/// Non-finite input is returned unchanged so that validation upstream can report it
/// instead of this function hiding it.
#[inline]
pub fn wrap(a: f64) -> f64 {
    if !a.is_finite() {
        return a;
    }
    if (-PI..PI).contains(&a) {
        return a;
    }
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    // rem_euclid can round up to exactly 2π for inputs just below a multiple of 2π.
    if w >= PI { w - 2.0 * PI } else { w }
}

/// The signed smallest difference `a − b`, wrapped into [−π, π).
#[inline]
pub fn diff(a: f64, b: f64) -> f64 {
    wrap(a - b)
}

/// The unit vector to the right of heading `theta` (docs/spec.md §1): (−sin θ, cos θ).
#[inline]
pub fn right_of(theta: f64) -> [f64; 2] {
    [-theta.sin(), theta.cos()]
}

/// The unit vector to the port (left) of heading `theta` (docs/spec.md §1): (sin θ, −cos θ).
#[inline]
pub fn port_of(theta: f64) -> [f64; 2] {
    [theta.sin(), -theta.cos()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_stays_in_half_open_interval() {
        for k in -2000..2000 {
            let a = k as f64 * 0.0137 - 3.0;
            let w = wrap(a);
            assert!((-PI..PI).contains(&w), "{a} -> {w}");
            assert!(((w - a) / (2.0 * PI) - ((w - a) / (2.0 * PI)).round()).abs() < 1e-9);
        }
        assert_eq!(wrap(PI), -PI);
        assert_eq!(wrap(-PI), -PI);
        assert!(wrap(f64::NAN).is_nan());
    }

    #[test]
    fn right_and_port_follow_spec_frame() {
        // Heading 0 points along +x (north); its right is +y (east).
        let r = right_of(0.0);
        assert!((r[0]).abs() < 1e-15 && (r[1] - 1.0).abs() < 1e-15);
        let p = port_of(0.0);
        assert!((p[1] + 1.0).abs() < 1e-15);
        assert!((diff(0.1, 2.0 * PI) - 0.1).abs() < 1e-12);
    }
}
