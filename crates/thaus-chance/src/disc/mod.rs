//! The exact probability that a 2-D Gaussian falls in a disc.
//!
//! P(‖d + e‖ ≤ R) with e ~ 𝒩(0, Σ_C): the isotropic case in closed form (the noncentral
//! χ² distribution with two degrees of freedom, 1 − Q₁ of Marcum, [`probability_isotropic`]), the
//! general case as a one-dimensional integral in the eigenframe of Σ_C (`frame`,
//! `panels`). See the crate documentation for the derivation and the error bound.

#[cfg(test)]
mod adaptive;
#[cfg(test)]
mod bounds;
mod frame;
mod gauss;
mod isotropic;
mod lengths;
mod limits;
mod panels;
#[cfg(test)]
mod tests;

use nalgebra::{Matrix2, Vector2};

use crate::eigen::Eigen2;
use crate::erf::erfc;
use crate::error::{ChanceError, check_cov, check_radius};

pub use isotropic::probability_isotropic;

use frame::WINDOW_SIGMAS;
use isotropic::probability_isotropic_counted;
use lengths::{FAR_RATIO, chord_gap, hypot, normalise};
use limits::certain;
use panels::probability_panels;

/// P(‖d + e‖ ≤ R) for e ~ 𝒩(0, Σ_C): the exact collision probability of two circular
/// objects whose combined radius is `radius` and whose mean offset is `offset`.
///
/// Validates its input; see [`collision_probability_unchecked`] for the hot loop.
///
/// # Errors
///
/// `ChanceError::Input` naming `offset.x` or `offset.y` when the offset is not finite, `radius`
/// when R is not finite or ≤ 0, or `cov` (or one of its entries) when Σ_C is not finite, symmetric
/// and positive definite.
///
/// ```
/// use nalgebra::{Matrix2, Vector2};
/// let p = thaus_chance::collision_probability(
///     &Vector2::new(2.0, 0.0), 1.0, &Matrix2::new(0.25, 0.0, 0.0, 0.04)).unwrap();
/// assert!(p > 0.0 && p < 0.05);
/// ```
pub fn collision_probability(
    offset: &Vector2<f64>,
    radius: f64,
    cov: &Matrix2<f64>,
) -> Result<f64, ChanceError> {
    thaus_core::validate::finite("offset.x", offset.x)?;
    thaus_core::validate::finite("offset.y", offset.y)?;
    check_radius(radius)?;
    check_cov(cov)?;
    Ok(collision_probability_unchecked(offset, radius, cov))
}

/// [`collision_probability`] without validation: `radius` > 0, `cov` symmetric positive
/// definite and `offset` finite are the caller's promise (garbage in, garbage out,
/// never a panic). Allocates nothing.
#[inline]
pub fn collision_probability_unchecked(
    offset: &Vector2<f64>,
    radius: f64,
    cov: &Matrix2<f64>,
) -> f64 {
    let e = Eigen2::new(cov);
    let m1 = e.v1.dot(offset).abs();
    let m2 = e.v2().dot(offset).abs();
    probability_eigenframe(m1, m2, e.l1.sqrt(), e.l2.max(0.0).sqrt(), radius)
}

/// [`collision_probability`] and its work (series terms or integrand evaluations), for
/// the tests' bound on it.
#[cfg(test)]
fn collision_probability_counted(
    offset: &Vector2<f64>,
    radius: f64,
    cov: &Matrix2<f64>,
) -> Result<(f64, usize), ChanceError> {
    collision_probability(offset, radius, cov)?;
    let e = Eigen2::new(cov);
    let m1 = e.v1.dot(offset).abs();
    let m2 = e.v2().dot(offset).abs();
    Ok(probability_eigenframe_counted(
        m1,
        m2,
        e.l1.sqrt(),
        e.l2.max(0.0).sqrt(),
        radius,
    ))
}

/// P(‖x‖ ≤ R) for x ~ 𝒩((m₁, m₂), diag(s₁², s₂²)), s₁, s₂ ≥ 0: the eigenframe form of
/// [`collision_probability`]. The signs of m₁, m₂ do not matter (the disc is symmetric).
///
/// Total for every argument (never a panic, bounded work): 0 or 1 where a rigorous tail
/// bound puts P within 1e-300 of it (see [`TAIL_SIGMAS_CERTAIN`]), the degenerate limits
/// for s₂ = 0 (and s₁ = 0), and NaN only for NaN, negative or infinite-and-undecided
/// arguments.
pub(crate) fn probability_eigenframe(m1: f64, m2: f64, s1: f64, s2: f64, r: f64) -> f64 {
    probability_eigenframe_counted(m1, m2, s1, s2, r).0
}

/// [`probability_eigenframe`] and its work: series terms or integrand evaluations.
fn probability_eigenframe_counted(m1: f64, m2: f64, s1: f64, s2: f64, r: f64) -> (f64, usize) {
    // s₁ < s₂ (by rounding, e.g. λ₂ = det/λ₁ of a multiple of I): swap the axes, which
    // reflects the problem about the diagonal and leaves P unchanged.
    let (m1, m2, s1, s2) = if s1 >= s2 {
        (m1.abs(), m2.abs(), s1, s2)
    } else {
        (m2.abs(), m1.abs(), s2, s1)
    };
    if !(r >= 0.0 && s2 >= 0.0) {
        // NaN, a negative radius or deviation: no probability.
        return (f64::NAN, 0);
    }
    let dist = hypot(m1, m2);
    if s1 == 0.0 {
        // A point mass (the closed disc).
        return (if dist <= r { 1.0 } else { 0.0 }, 0);
    }
    if let Some(p) = certain(dist, r, s1, s2) {
        return (p, 0);
    }
    if !(s1.is_finite() && r.is_finite() && dist.is_finite()) {
        return (f64::NAN, 0);
    }
    let (m1, m2, s1, s2, r) = normalise(m1, m2, s1, s2, r);
    let dist = hypot(m1, m2);
    if s1 - s2 <= 1e-13 * s1 {
        // Isotropic to rounding: the closed form is exact and independent of the bearing.
        let s = 0.5 * (s1 + s2);
        return probability_isotropic_counted(dist, r, s);
    }
    let w = WINDOW_SIGMAS * s2;
    if m2 - w == m2 + w || !(1.0 / s2).is_finite() {
        // s₂ below the resolution of m₂ (or zero): the one-dimensional limit.
        return (line_probability(m1, m2, s1, r), 1);
    }
    probability_panels(m1, m2, s1, s2, r)
}

/// The limit s₂ → 0: x₂ = m₂ and P = G(√(R² − m₂²)) = P(|x₁| ≤ chord).
fn line_probability(m1: f64, m2: f64, s1: f64, r: f64) -> f64 {
    if m2 >= r {
        return 0.0;
    }
    let chord = (r - m2).sqrt() * (r + m2).sqrt();
    let k1 = std::f64::consts::FRAC_1_SQRT_2 / s1;
    let gap = chord_gap(m1, r, m2, chord, r > FAR_RATIO * s1);
    (0.5 * (erfc(gap * k1) - erfc((m1 + chord) * k1))).clamp(0.0, 1.0)
}
