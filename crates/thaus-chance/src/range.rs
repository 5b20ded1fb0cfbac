//! The range on which κ is certified conservative, and the error that names the
//! argument of a query outside it.

use nalgebra::Matrix2;
use thaus_core::validate::compact;

use crate::eigen::Eigen2;
use crate::error::ChanceError;

/// The largest R/σ_min on which κ is certified conservative. Beyond it the half-plane
/// bound (R/σ_min + Φ⁻¹(1 − δ))², the only bound used there, exceeds the exact κ by less
/// than the rounding of R/σ_min itself once the disc is flat on the scale of σ_min (at
/// R/σ_min = 10¹⁷, (R/σ_min + 2.33)² rounds to (R/σ_min)², an ellipse through the
/// disc's edge, where P = ½), and a Mahalanobis distance that large cannot be compared
/// with a threshold to the precision it needs.
pub const MAX_RADIUS_RATIO: f64 = 1e6;

/// The smallest σ_min/σ_max on which κ is certified conservative. λ₂ = det Σ_C/λ₁ of a
/// rotated Σ_C loses about 2⁻⁵³/a² of its digits to the cancellation in det Σ_C, so R/σ_min
/// is uncertain by 2⁻⁵⁴·R/σ_min/a²: below 10⁻⁴ that is no longer small against the
/// half-plane bound's margin.
pub const MIN_AXIS_RATIO: f64 = 1e-4;

/// The certified range, for messages.
const RANGE: &str = "κ is certified conservative for delta in (0, 0.5), R/σ_min ≤ 1e6 and \
                     σ_min/σ_max ≥ 1e-4";

/// Ok if R/σ_min ≤ [`MAX_RADIUS_RATIO`] and σ_min/σ_max ≥ [`MIN_AXIS_RATIO`] (R and Σ_C
/// already validated).
pub(crate) fn certify(radius: f64, cov: &Matrix2<f64>) -> Result<(), ChanceError> {
    let e = Eigen2::new(cov);
    let (s1, s2) = (e.l1.sqrt(), e.l2.max(0.0).sqrt());
    if radius / s2 <= MAX_RADIUS_RATIO && s2 / s1 >= MIN_AXIS_RATIO {
        Ok(())
    } else {
        Err(out_of_range(radius, cov))
    }
}

/// The error of a query outside the certified range: names `cov` where the axis ratio
/// is too small, else `radius`, with the ratio that is out of range and the range.
pub(crate) fn out_of_range(radius: f64, cov: &Matrix2<f64>) -> ChanceError {
    let e = Eigen2::new(cov);
    let (s1, s2) = (e.l1.sqrt(), e.l2.max(0.0).sqrt());
    let a = s2 / s1;
    if a.is_nan() || a < MIN_AXIS_RATIO {
        ChanceError::OutOfRange {
            field: "cov",
            value: format!(
                "[{}, {}; {}, {}]",
                compact(cov[(0, 0)]),
                compact(cov[(0, 1)]),
                compact(cov[(1, 0)]),
                compact(cov[(1, 1)])
            ),
            reason: format!(
                "σ_min/σ_max = {} is below {}; {RANGE}",
                compact(a),
                compact(MIN_AXIS_RATIO)
            ),
        }
    } else {
        ChanceError::OutOfRange {
            field: "radius",
            value: compact(radius),
            reason: format!(
                "R/σ_min = {} (σ_min = {} from cov) is above {}; {RANGE}",
                compact(radius / s2),
                compact(s2),
                compact(MAX_RADIUS_RATIO)
            ),
        }
    }
}
