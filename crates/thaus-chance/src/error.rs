//! The crate's error type and the checks of its inputs.

use nalgebra::Matrix2;
use thaus_core::InputError;

use crate::eigen::Eigen2;

/// Errors of this crate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ChanceError {
    /// Bad input (names the argument and its value).
    #[error(transparent)]
    Input(#[from] InputError),
    /// A κ table file that cannot be read.
    #[error("kappa table, line {line}: {reason}")]
    Table {
        /// 1-based line number (0: the file as a whole).
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// A κ query outside the range on which κ is certified conservative (see
    /// [`MAX_RADIUS_RATIO`](crate::MAX_RADIUS_RATIO) and
    /// [`MIN_AXIS_RATIO`](crate::MIN_AXIS_RATIO)), or whose κ is not finite.
    #[error("{field} = {value}: {reason}")]
    OutOfRange {
        /// The argument that puts the query outside: `radius` or `cov`.
        field: &'static str,
        /// Its value, compactly formatted.
        value: String,
        /// The quantity that is out of range, and the range.
        reason: String,
    },
}

/// δ ∈ (0, 0.5): a collision bound of one half or more is no constraint at all.
pub(crate) fn check_delta(delta: f64) -> Result<f64, ChanceError> {
    Ok(thaus_core::validate::open_interval(
        "delta", delta, 0.0, 0.5,
    )?)
}

/// R > 0 and finite.
pub(crate) fn check_radius(radius: f64) -> Result<f64, ChanceError> {
    Ok(thaus_core::validate::positive("radius", radius)?)
}

/// Σ_C finite, symmetric and positive definite, checked without allocating; only a
/// failing matrix goes through `thaus_core::validate::pd` to build the error.
pub(crate) fn check_cov(cov: &Matrix2<f64>) -> Result<(), ChanceError> {
    let (a, b, c, d) = (cov[(0, 0)], cov[(0, 1)], cov[(1, 0)], cov[(1, 1)]);
    let finite = a.is_finite() && b.is_finite() && c.is_finite() && d.is_finite();
    let sym = (b - c).abs() <= 1e-9 * (1.0 + cov.amax());
    let sb = 0.5 * (b + c);
    let ad = a * d;
    // Where a·d over- or underflows, compare |b| with √a·√d instead (no overflow).
    let det = ad - sb * sb;
    let pd = if ad.is_finite() && ad >= 1e-290 {
        det > 0.0
    } else {
        sb.abs() < a.sqrt() * d.sqrt()
    };
    // Where the determinant over- or underflows, the eigen-decomposition (scaled, with the
    // Schur complement) decides, so that every accepted matrix has λ₂ > 0 there too.
    let pd = pd && (det.is_finite() && det >= 1e-290 || Eigen2::new(cov).l2 > 0.0);
    if finite && sym && a > 0.0 && d > 0.0 && pd {
        return Ok(());
    }
    thaus_core::validate::pd("cov", cov)?;
    let e = Eigen2::new(cov);
    Err(InputError::NotPositive {
        field: "cov".into(),
        kind: "definite",
        min_eigenvalue: e.l2,
    }
    .into())
}
