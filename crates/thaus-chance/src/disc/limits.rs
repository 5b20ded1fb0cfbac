//! The certain cases: where a rigorous tail bound puts the probability within 1e-300 of
//! 0 or 1, it is returned as exactly that.

/// A standardised distance z ≥ `TAIL_SIGMAS_CERTAIN` has Gaussian tails
/// ½e^{−z²/2} ≤ ½e^{−722} < 1e-313 and e^{−z²/2} < 1e-313, both below [`NEGLIGIBLE`].
pub(super) const TAIL_SIGMAS_CERTAIN: f64 = 38.0;

/// Probabilities rigorously bounded by this are returned as exactly 0 (or 1).
pub(super) const NEGLIGIBLE: f64 = 1e-300;

/// 0 or 1 where a rigorous bound puts the probability within [`NEGLIGIBLE`] of it.
///
/// For ‖d‖ = `dist`, σ_max = `s1` ≥ σ_min = `s2`:
/// * d − R ≥ 38σ_max: the disc lies in the half-plane ûᵀy ≤ R (û = d/‖d‖), so
///   P ≤ P(ûᵀe ≤ R − ‖d‖) = Φ((R − ‖d‖)/√(ûᵀΣû)) ≤ Φ(−38) ≤ ½e^{−722};
/// * R − d ≥ 38σ_max: the disc contains the disc of radius R − ‖d‖ around d, and
///   ‖e‖² ≤ σ_max²‖z‖² with ‖z‖² ~ χ²₂, so 1 − P ≤ P(‖e‖ > R − ‖d‖) ≤ e^{−722}.
///   (σ_min would not do: a thin Gaussian with σ_max ≫ R leaves any disc along its
///   major axis whatever R/σ_min is.)
/// * R²/(2σ_maxσ_min) < 1e-300: the density is ≤ 1/(2πσ_maxσ_min), so P ≤ πR² times that.
#[inline]
pub(super) fn certain(dist: f64, r: f64, s1: f64, s2: f64) -> Option<f64> {
    if dist - r >= TAIL_SIGMAS_CERTAIN * s1 {
        Some(0.0)
    } else if r - dist >= TAIL_SIGMAS_CERTAIN * s1 {
        Some(1.0)
    } else if 0.5 * (r / s1) * (r / s2) < NEGLIGIBLE {
        Some(0.0)
    } else {
        None
    }
}
