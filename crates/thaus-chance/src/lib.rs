//! Chance constraints for THAUS: linear tightening (paper eq. 28), the exact probability
//! that a 2-D Gaussian falls in a disc, and the collision κ of Du Toit and Burdick for two
//! circular objects (eq. 29 with errata E6–E8 of the spec).
//!
//! # Linear chance constraints (eq. 28) — [`LinearChance`]
//! For αᵀμ ≤ χ with μ ~ 𝒩(μ̂, Σ), P(αᵀμ ≤ χ) ≥ β ⇔ αᵀμ̂ ≤ χ − Φ⁻¹(β)·√(αᵀΣα), exactly
//! (αᵀμ is scalar Gaussian). Φ⁻¹(β) (statrs) is computed once by [`LinearChance::new`].
//! For the planner, g(μ̂, Σ) = αᵀμ̂ + Φ⁻¹(β)√(αᵀΣα) − χ ≤ 0 has ∂g/∂μ̂ = α and
//! ∂g/∂Σ = Φ⁻¹(β)·ααᵀ/(2√(αᵀΣα)) (undefined, `None`, where αᵀΣα = 0). Generic over the
//! dimension (nalgebra `SVector<f64, N>`), allocation free.
//!
//! # Exact collision probability — [`collision_probability`]
//! Two circular objects of combined radius R collide when ‖μ₁ − μ₂‖ ≤ R; with
//! μ₁ − μ₂ = d + e, e ~ 𝒩(0, Σ_C), Σ_C = Σ₁ + Σ₂ (eq. 29), P(Coll) = P(‖d + e‖ ≤ R).
//! In the eigenframe of Σ_C (λ₁ = s₁² ≥ λ₂ = s₂², closed-form 2×2 decomposition) with
//! m = (|v₁ᵀd|, |v₂ᵀd|) (the disc is symmetric about both axes):
//!
//! P = ∫_{−R}^{R} φ((x₂ − m₂)/s₂)/s₂ · G(√(R² − x₂²)) dx₂,
//! G(c) = Φ((c − m₁)/s₁) − Φ((−c − m₁)/s₁),
//!
//! the outer variable along the *minor* axis so that the inner, closed-form factor G is the
//! smoother one. Evaluation ([`disc::probability_eigenframe`]):
//! * Isotropic (s₁ − s₂ ≤ 1e-13·s₁): the closed form P = P(χ′²₂(‖d‖²/σ²) ≤ R²/σ²)
//!   = 1 − Q₁(‖d‖/σ, R/σ), summed as Σⱼ Pois(j; u)·P(Pois(v) ≥ j + 1), u = ‖d‖²/2σ²,
//!   v = R²/2σ², from the mode outward until the weights drop below 1e-20
//!   ([`disc::probability_isotropic`]).
//! * General: the window |x₂ − m₂| ≤ 7s₂ and the window where G ≥ Φ(−7) (chord √(R² − x₂²) ≥ m₁ − 7s₁)
//!   are kept; what is dropped is bounded by 3Φ(−7) < 4e-12 (G ≤ 1 and the Gaussian
//!   factor integrates to ≤ 1). On |x₂| ≤ 0.9R the integrand is analytic in x₂; otherwise
//!   x₂ = R·t(3 − t²)/2 removes the √ endpoint singularity without trigonometry (chord
//!   R(1 − t²)√(4 − t²)/2, Jacobian 3R(1 − t²)/2: the integrand is analytic in t).
//!   Break points at m₂ ± 2s₂ and m₂ ± 4.5s₂ localise the Gaussian factor, then adaptive
//!   Gauss–Kronrod G10/K21 bisects the panel with the largest |K21 − G10| until the sum of
//!   those estimates is ≤ 1e-10 (at most 128 panels, stack arrays: no allocation).
//!   |K21 − G10| estimates the error of the 10-point Gauss rule; the returned 21-point
//!   Kronrod value is, for analytic integrands, far more accurate (measured: the first
//!   pass is already exact to rounding where the estimate is 1e-9). G uses the crate's
//!   own erfc (fdlibm's rational approximations, absolute error < 1e-15, module `erf`),
//!   and terms of G below erfc(6)/2 = 1.1e-17 are skipped (≤ 2.2e-17 on P). Documented
//!   error bound: truncation ≤ 4e-12 plus the quadrature estimate ≤ 1e-10 plus < 1e-15 of
//!   erfc; verified against 500 independent reference values (`data/chance/reference.csv`,
//!   polar trapezoidal rule with statrs' erfc, `cargo xtask chance-reference`): largest
//!   error 1.5e-11, and against Monte Carlo.
//!
//! # Small-object κ and the half-plane bound — [`small_object_kappa`], [`half_plane_kappa`]
//! κ_small = −2 ln(δ·√det(2πΣ_C)/(πR²)) approximates the density as constant over the disc;
//! it is kept for comparison and as an option, and is clamped to 0 (flagged) when the log
//! argument is ≥ 1. E8: it under-estimates κ once R/σ ≳ 0.5 (isotropic, δ = 0.01,
//! R/σ = 1: κ_small = 7.82, exact 9.19, P(κ_small) = 0.0175).
//!
//! Half-plane bound: with v = Σ_C⁻¹d/‖Σ_C⁻¹d‖, every y = d + e in the disc has vᵀy ≤ R, and
//! vᵀe ~ 𝒩(0, vᵀΣ_Cv), so P ≤ Φ((R − vᵀd)/√(vᵀΣ_Cv)). Here vᵀd/√(vᵀΣ_Cv) = √(dᵀΣ_C⁻¹d)
//! and R/√(vᵀΣ_Cv) ≤ R/σ_min, so P ≤ Φ(R/σ_min − √(dᵀΣ_C⁻¹d)) ≤ δ once
//! dᵀΣ_C⁻¹d ≥ κ_hp = (R/σ_min + Φ⁻¹(1 − δ))², for every δ < ½.
//!
//! # The κ table (eq. 29, E6, E8) — [`KappaTable`]
//! Meaning (E6): if (μ̂₁ − μ̂₂)ᵀΣ_C⁻¹(μ̂₁ − μ̂₂) ≥ κ, the exact collision probability is ≤ δ
//! whatever the bearing of the offset.
//!
//! *Normalisation.* The Mahalanobis distance and P are invariant under rotation and under
//! scaling of d, R and √Σ_C together, so κ depends only on δ, ρ = R/σ_max and
//! a = σ_min/σ_max: Σ_C = diag(1, a²), R = ρ, ellipse points d = r(cos ψ, a sin ψ), r = √κ.
//!
//! *Construction* (`cargo xtask kappa-table`, [`KappaTable::generate`]). Whitening
//! (x = Σ_C^{−½}y) turns the problem into: 𝒩(m, I) with ‖m‖ = r hitting the ellipse E(ρ, ρ/a)
//! with semi-axes ρ and ρ/a. By Anderson's theorem (E symmetric convex, Gaussian centred)
//! P is non-increasing along every ray, so the worst-bearing probability G(r) is
//! non-increasing and r* = min{r : G(r) ≤ δ} is found by root search between 0 and the
//! half-plane radius: Illinois iterations along one bearing, then a dense bearing scan
//! (240 uniform bearings plus bearings clustered geometrically towards both axes down to
//! 0.2/r, the two best local maxima refined by golden section); if the scan finds P > δ
//! the search resumes along the new worst bearing ([`kappa::exact_radius_normalised`]).
//! The worst bearing is the minor axis almost everywhere in the range, but not by
//! assumption. Node values are rounded up. Grid: log₁₀ δ from −4 to −0.5 (step 1/8),
//! log₁₀ ρ from −1.375 to 1.75 (step 1/8), log₁₀ a from −2 to 0 (step 1/8): 29×26×17 nodes.
//!
//! *Interpolation, and why it is conservative.* Set inclusion makes r* monotone: E(ρ, ρ/a)
//! grows with ρ and as a shrinks, and a larger set has a larger probability for every m,
//! so r* is non-decreasing in ρ, non-increasing in a, and non-increasing in δ. Hence the
//! cell corner (δ_lo, ρ_hi, a_lo) is a proven upper bound, but a loose one. The table
//! instead interpolates trilinearly, in (log δ, log ρ, log a), the quantity
//! w = y(r*) − ρ/a with y(r) = r²/(1 + r) (smooth at the κ = 0 kink, where r* grows like a
//! square root, and ≈ r − 1 for large r, where r* ≈ ρ/a + const), and adds a per-cell
//! certified margin: at the centre, the 6 face centres and the 12 edge midpoints of every
//! cell the exact r* is computed and the margin is 1.25× the largest shortfall of the
//! interpolant there (+1e-6). For a locally quadratic function the trilinear error is
//! −Σᵢ fᵢᵢhᵢ²tᵢ(1 − tᵢ)/2 (mixed terms are interpolated exactly), whose maximum over the
//! cell is attained exactly at those check points; the factor 1.25 covers the higher
//! order. Property tests then check the whole claim: random Σ_C (axis ratio to 0.01),
//! R, δ and bearing, P on the table's ellipse ≤ δ(1 + 1e-6).
//!
//! *Outside the grid* ([`KappaSource`]): δ above the grid or ρ below it return the edge
//! value (conservative by the monotonicity above), flagged `TableEdge`; δ below 10⁻⁴,
//! ρ above the grid or a below 0.01 return the half-plane bound, flagged `HalfPlane`.
//! In the grid the smaller of the table value and the half-plane bound is returned (both
//! are upper bounds). Nothing is extrapolated.
//!
//! *Tightness* (measured; see `cargo xtask repro`): over random points of the range with
//! κ_exact > 0, the worst-bearing probability on the table's ellipse is ≥ 0.9δ except
//! within a thin band next to the κ = 0 boundary (P at zero separation < 2δ).
//!
//! ```
//! use nalgebra::{Matrix2, Vector2};
//! use thaus_chance::{KappaTable, collision_probability, small_object_kappa};
//! let cov = Matrix2::new(0.09, 0.02, 0.02, 0.05);
//! let table = KappaTable::builtin().unwrap();
//! let k = table.at_delta(0.01).unwrap().kappa(1.0, &cov).unwrap();
//! // A point on the table's ellipse: P(collision) ≤ δ.
//! let d = cov.cholesky().unwrap().l() * Vector2::new(0.6, 0.8) * k.kappa.sqrt();
//! assert!(collision_probability(&d, 1.0, &cov).unwrap() <= 0.01 * (1.0 + 1e-6));
//! // The small-object κ is smaller here, and not safe.
//! assert!(small_object_kappa(0.01, 1.0, &cov).unwrap().kappa < k.kappa);
//! ```

pub mod disc;
mod erf;
pub mod kappa;
pub mod linear;
mod quad;
pub mod table;

use nalgebra::Matrix2;
use thaus_core::InputError;

/// The linear-algebra crate of the API (so that callers need not pin it themselves).
pub use nalgebra;

pub use disc::{collision_probability, collision_probability_unchecked};
pub use kappa::{
    SmallObjectKappa, WorstBearing, exact_kappa, half_plane_kappa, small_object_kappa,
    worst_bearing,
};
pub use linear::{LinearChance, LinearValue};
pub use table::{Kappa, KappaLookup, KappaSource, KappaTable};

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
    if finite && sym && a > 0.0 && d > 0.0 && a * d - sb * sb > 0.0 {
        return Ok(());
    }
    thaus_core::validate::pd("cov", cov)?;
    let e = disc::Eigen2::new(cov);
    Err(InputError::NotPositive {
        field: "cov".into(),
        kind: "definite",
        min_eigenvalue: e.l2,
    }
    .into())
}
