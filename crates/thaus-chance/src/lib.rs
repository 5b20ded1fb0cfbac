//! Chance constraints for THAUS: linear tightening (paper eq. 28), the exact probability
//! that a 2-D Gaussian falls in a disc, and the collision κ of Du Toit and Burdick for two
//! circular objects (eq. 29 with errata E6–E8 of docs/spec.md §2).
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
//! smoother one. Evaluation (`disc::probability_eigenframe`):
//! * Certain cases (rigorous, any magnitudes): P = 0 when ‖d‖ − R ≥ 38σ_max (the disc
//!   lies in the half-plane ûᵀy ≤ R, û = d/‖d‖, so P ≤ Φ(−38) ≤ ½e^{−722} < 1e-313);
//!   P = 1 when R − ‖d‖ ≥ 38σ_max (the disc contains the disc of radius R − ‖d‖ about d,
//!   and ‖e‖² ≤ σ_max²χ²₂, so 1 − P ≤ e^{−722}; σ_min would not do, a thin Gaussian with
//!   σ_max ≫ R leaves every disc along its major axis); P = 0 when
//!   R²/(2σ_maxσ_min) < 1e-300 (the density is ≤ 1/(2πσ_maxσ_min)). The returned value is
//!   within 1e-300 of the exact one.
//! * Isotropic (s₁ − s₂ ≤ 1e-13·s₁): the closed form P = P(χ′²₂(‖d‖²/σ²) ≤ R²/σ²)
//!   = 1 − Q₁(‖d‖/σ, R/σ), summed as Σⱼ Pois(j; u)·P(Pois(v) ≥ j + 1), u = ‖d‖²/2σ²,
//!   v = R²/2σ², from the mode outward until the weights drop below 1e-20, normalised by
//!   the sum of the weights used, and as 1 minus the complement's series where v > u, for
//!   u, v ≤ 50 (‖d‖/σ, R/σ ≤ 10: about a hundred terms at most; beyond, the series needs
//!   O(√u) terms and its log-weights lose ~1e-16·v ln v to cancellation; within 4e-14 of
//!   40-digit values on 300 random cases). Otherwise the quadrature below with s₁ = s₂
//!   ([`disc::probability_isotropic`]).
//! * General: fixed Gauss–Legendre pieces, no adaptivity; each piece's rule, 2 to 16
//!   points, is chosen from a bound of its integral (28.7 integrand evaluations on
//!   average, at most 118, over the 3000 random cases of `panels_match_the_adaptive_quadrature`;
//!   22.5 and 100 with the looser tables before 2026-12).
//!   - *Coordinates*: every node is the standardised z = (x₂ − m₂)/s₂ (or the u or t of
//!     the edge map below), never an absolute x₂. The Gaussian factor φ(z) is then exact
//!     however large m₂/s₂ is, and R ∓ x₂ = (R ∓ m₂) ∓ s₂z keeps the digits of s₂z
//!     (R − m₂ is exact by Sterbenz's lemma where it is small). Absolute nodes lose
//!     1.1e-16·m₂ in units of s₂, which cost 7e-10 at σ_min/σ_max = 1e-8.
//!   - *Truncation* (rigorous): only |z| ≤ 8 and the chords √(R² − x₂²) ≥ m₁ − 8s₁
//!     are kept. G ≤ 1 and the Gaussian factor integrates to ≤ 1, so the dropped mass is
//!     ≤ 3Φ(−8) < 2e-15.
//!   - *Panels*: break points at z = 3k, k = −2…2 (the Gaussian factor), and where the
//!     chord is m₁ + k·s₁, k ∈ {−6, −3, 0, 3, 6, 9} (G's rise). A break point is dropped
//!     where the two panels it separates together span ≤ 3 in z and ≤ 3s₁ in chord length,
//!     or lie wholly above m₁ + 8.5s₁, where the computed G is exactly 1 (both erfc
//!     arguments are past ±6, where the table returns 2 and 0). A panel closer to the
//!     disc's edge x₂ = ±R than three of its half-widths is integrated in the map
//!     x₂ = R·t(3 − t²)/2, which removes the chord's square-root branch point: in
//!     u = 1 − |t| on each side (R ∓ x₂ = R·u²(3 − u)/2, chord R·u(2 − u)√((1 + u)(3 − u))/2,
//!     |dz/du| = (R/s₂)·3u(2 − u)/2, no cancellation next to the edge), and in t itself
//!     for a panel across x₂ = 0 (which happens only where R/s₂ < 8); pieces are at
//!     most 1 long in u and ½ in t. An edge panel's ends are mapped to u by a series and
//!     two Newton steps, and their z re-derived from u, so that the pieces meet exactly.
//!   - *Rule choice*: a piece's mass bound B — the largest Gaussian density on it × its
//!     width in z × the largest G on it (G grows with the chord, so at the point nearest
//!     x₂ = 0) — bounds its integral. A piece with B ≤ 1e-16 is skipped (at most 36 of
//!     them: < 3.6e-15). Otherwise its rule is the first entry of its class's table
//!     (`RULES_Z`, `RULES_U`, `RULES_T` in module `disc::panels`) whose limit exceeds B, from
//!     2 points for B < 1e-14 (any rule with positive weights errs by at most B) to 14 (z,
//!     t) or 16 (u) points.
//!   - *Error bound* (a priori per piece, rigorous): for an integrand f analytic inside
//!     the ellipse E_ϱ with foci at the ends of a piece of half-width h, the n-point
//!     rule's error is Eₙ(f) = (1/2πi)∮_{∂E_ϱ} Kₙ(w)f(w) dw with the kernel
//!     Kₙ = 2Qₙ/Pₙ (Legendre functions of the second and first kind; Gautschi & Varga,
//!     SIAM J. Numer. Anal. 20, 1983), so |Eₙ| ≤ (h/2π)∮|Kₙ||f||dw| for every ϱ short of
//!     the integrand's singular points. Those are the chord's branch points only (x₂ = ±R
//!     in z, u = −1 and 3, t = ±2; φ and G are entire). On the contour
//!     |φ(x + iy)| = φ(x)e^{y²/2} and, since |Φ(a + ib) − Φ(a)| = |∫₀^b φ(a + iβ) dβ|
//!     ≤ φ(a)|b|e^{b²/2}, |G(c)| ≤ |G(Re c)| + (φ(a₁) + φ(a₂))·|b|e^{b²/2} with
//!     a₁,₂ = (±Re c − m₁)/s₁ and b = Im c/s₁; where the computed G is exactly 1 the
//!     integrand is φ alone and is bounded as such. The bound (test module `disc::bounds`:
//!     the kernel by Miller's backward recurrence, the contour integral by the periodic
//!     trapezoidal rule, ϱ from 1.02 to 2000) is 1–10× the measured error. The tables
//!     were derived from it on 8000 random cases (the test
//!     `rule_tables_stay_below_their_derived_limits` checks them on the first 1500 and,
//!     with `THAUS_DERIVE_RULES=1`, reruns all 8000 and prints the limits): for each class
//!     and rule, the limit is the smallest B of a piece whose bound exceeds
//!     1e-15 + 2e-14·B, rounded down. On 1500 other cases (axis ratios 1 to 1e-9,
//!     R/σ_max 0.02 to 200 with offsets near the disc and a tenth on each axis, and far
//!     from the disc's scale up to R/σ_max = 1e8) the test
//!     `slow_every_case_meets_the_quadrature_error_bound` checks that every B bounds its
//!     piece's integral, that every piece's measured error is within its bound, and that
//!     each case's bounds sum to ≤ 2e-14 (largest: 2.0e-15). That the tables keep every
//!     case of the whole input range within 2e-14 rests on these samples, not on a
//!     proof; the bound of each piece is rigorous (up to the trapezoidal sum of the
//!     contour integral).
//!   - *Error budget*: quadrature ≤ 2e-14 + truncation 2e-15 + skipped pieces 3.6e-15 +
//!     G's table erfc ≤ 2e-15 (module `erf`; the Gaussian factor integrates to ≤ 1) +
//!     erfc terms below erfc(6)/2 not evaluated ≤ 2.2e-17: < 3e-14. Measured: against
//!     the independent reference values of `data/reference.csv` of this crate (whitened
//!     polar integral, `cargo xtask chance-reference`): largest difference 7.2e-15
//!     (`matches_reference_values_to_1e_13`; 1.6e-13 with the looser budget before
//!     2026-12). The adaptive Gauss–Kronrod quadrature at tolerance 1e-14 in the same
//!     coordinates (the test-only module `disc::adaptive`) over random cases with axis
//!     ratios to 10⁻³ and R/σ_max from 0.02 to 100 (`panels_match_the_adaptive_quadrature`)
//!     differs by up to 1.8e-13, and that is the adaptive rule's error: on its 18 cases
//!     beyond 5e-14, 40-digit mpmath values put the panels within 1.2e-15 of the truth.
//!   - *Thin ellipses*: against the line limit to second order in s₂, P = L(m₂) +
//!     (s₂²/2)L″(m₂) + O(s₂⁴) with L(x) = G(√(R² − x²)), for axis ratios 1e-6 to 1e-9 and
//!     m₂/s₂ up to 9e8 (`thin_ellipses_match_the_second_order_line_limit`): within 4e-14;
//!     at the disc's edge (m₂ = R − k·s₂, k from −3 to 6) against the adaptive quadrature
//!     and, for axis ratios ≤ 1e-8, the edge limit P → 2φ(m₁/s₁)·√(2Rs₂)/s₁·∫_{z<k}φ(z)√(k − z)dz
//!     (`thin_ellipses_at_the_disc_edge_match_the_edge_limit_and_the_adaptive_quadrature`).
//!     Where the window m₂ ± 7.5s₂ is below the resolution of m₂ altogether (s₂ ≲ 1e-17·m₂)
//!     or s₂ = 0, the limit s₂ → 0, P = G(√(R² − m₂²)), is returned.
//!   - *Far from the disc's scale* (R > 10⁴σ_max) the chord's rounding, ≈ 2e-16·R, would
//!     exceed 2e-12σ_max, so m₁ − chord is formed as (m₁ − R) + x₂²/(R + chord) where
//!     the chord is ≥ R/2, and R − (m₁ − 7.5s₁) as 7.5s₁ − (m₁ − R); square roots of
//!     products are taken as products of square roots where the product could over- or
//!     underflow, and the lengths are rescaled by a power of two (P is scale invariant).
//!     Measured against the curvature expansion Φ(t) − φ(t)(E δ + t·E δ²/2), δ = x₂²/2R,
//!     for R/σ_max from 10⁴ to 10²⁵⁰
//!     (`far_from_the_disc_scale_matches_the_curvature_expansion`): within 1e-10.
//!   - Every case gives a value in [0, 1] after a bounded number of evaluations (≤ 2000;
//!     tests `extreme_magnitudes_*`, magnitudes 1e-300 to 1e300).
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
//! *Exact κ at a point* ([`kappa::exact_radius_normalised`]). Whitening
//! (x = Σ_C^{−½}y) turns the problem into: 𝒩(m, I) with ‖m‖ = r hitting the ellipse E(ρ, ρ/a)
//! with semi-axes ρ and ρ/a. By Anderson's theorem (E symmetric convex, Gaussian centred)
//! P is non-increasing along every ray, so the worst-bearing probability G(r) is
//! non-increasing and r* = min{r : G(r) ≤ δ} is found by root search between 0 and the
//! half-plane radius: Illinois iterations along one bearing, then a dense bearing scan
//! (240 uniform bearings plus bearings clustered geometrically towards both axes down to
//! 0.2/r, the two best local maxima refined by golden section); if the scan finds P > δ
//! the search resumes along the new worst bearing. The worst bearing is the minor axis
//! almost everywhere in the range, but not by assumption. r* = 0 when P₀ = P(r = 0) ≤ δ.
//!
//! *Grid.* log₁₀ δ from −4 to −0.5 (step 1/8), log₁₀ ρ from −1.375 to 1.75 (step 1/16),
//! log₁₀ a from −2 to 0 (step 1/8): 29 × 51 × 17 nodes (`cargo xtask kappa-table`,
//! [`KappaTable::generate`]; `--check` regenerates it in memory).
//!
//! *What is interpolated.* y = √(1 + κ) − 1, trilinearly, with weights linear in
//! (log₁₀ δ, ρ, 1/a) inside each cell. For large R/σ_min, r* ≈ R/σ_min + c(δ, …) with c
//! slowly varying, and R/σ_min = ρ·(1/a) is bilinear in (ρ, 1/a): multilinear weights
//! reproduce it exactly, so only the slowly varying part is interpolated. Near κ = 0,
//! κ* = max(0, f) for a smooth f (G(r) is a smooth function of κ = r² with G′ < 0), so
//! y is analytic in κ there, and at the nodes where κ* = 0 (P₀ ≤ δ) the table stores the
//! reflection y = −y(r*(P₀²/δ)) in log δ about the surface P₀ = δ, which continues
//! f across the kink to first order (C¹): the interpolant does not round the kink off. The
//! result is clamped at y = 0 (κ = 0).
//!
//! *Why it is conservative.* At every check point of every cell (its centre, the 6 face
//! centres and the 12 edge midpoints, in log coordinates) the exact y is computed and the
//! cell's margin is 1.25× the largest shortfall of the clamped interpolant there (+1e-6).
//! For a locally quadratic function the trilinear error is −Σᵢ fᵢᵢhᵢ²tᵢ(1 − tᵢ)/2 (mixed
//! terms are interpolated exactly), whose maximum over the cell is attained at those check
//! points; the factor 1.25 covers the higher order. Each node carries the largest margin
//! of the cells it is a corner of, and the margin is interpolated with y, so that inside a
//! cell it is at least that cell's margin. Node values are rounded up. A property test
//! checks the whole claim: random Σ_C (axis ratio to 0.01), R, δ and bearing, P on the
//! table's ellipse ≤ δ(1 + 1e-6).
//!
//! *Why it is monotone.* Set inclusion makes the exact r* monotone: E(ρ, ρ/a) grows with ρ
//! and as a shrinks, and a larger set has a larger probability for every m, so r* is
//! non-decreasing in ρ, non-increasing in a and non-increasing in δ. The stored values
//! v = y + margin are replaced by their monotone envelope (running maxima towards smaller
//! δ, larger ρ and smaller a — this only raises them, and `from_text` rejects a file
//! whose values are not monotone). Multilinear interpolation of node values monotone
//! along each axis is monotone along each axis (in each cell it is, for fixed other
//! coordinates, a convex combination of monotone linear pieces), and it is continuous
//! across cells; the clamp at 0, the edge rules below and the minimum with the
//! half-plane bound (itself monotone in the same directions) keep that. So κ from the
//! table is non-increasing in δ, non-decreasing in R/σ_max and non-increasing in
//! σ_min/σ_max everywhere, κ = 0 region included (test
//! `monotone_in_delta_radius_and_axis_ratio`).
//!
//! *Look-up* ([`KappaLookup`], δ fixed once): ρ² = R²/λ₁ and 1/a² = λ₁²/det Σ_C, three
//! square roots; the cells are found from the floating-point exponent and a quadratic in
//! the mantissa (no logarithm), corrected against the stored node values; eight stored
//! values, seven linear interpolations, and κ = y(y + 2): no division but λ₁'s.
//!
//! *Outside the grid* ([`KappaSource`]): δ above the grid or ρ below it return the edge
//! value (conservative by the monotonicity above), flagged `TableEdge`; δ below 10⁻⁴,
//! ρ above the grid or a below 0.01 return the half-plane bound, flagged `HalfPlane`.
//! In the grid the smaller of the table value and the half-plane bound is returned (both
//! are upper bounds). Nothing is extrapolated.
//!
//! # The certified range
//! κ is certified conservative — every offset with dᵀΣ_C⁻¹d ≥ κ has exact collision
//! probability ≤ δ — on
//!
//! | quantity | certified range | why |
//! |---|---|---|
//! | δ | (0, 0.5) | table on [10⁻⁴, 10^−0.5], its edge above, the half-plane bound below |
//! | R/σ_max | (0, ∞), within the bound on R/σ_min | table on [10^−1.375, 10^1.75], its edge below, the half-plane bound above |
//! | σ_min/σ_max | [10⁻⁴, 1] ([`MIN_AXIS_RATIO`]) | table on [0.01, 1], the half-plane bound below |
//! | R/σ_min | ≤ 10⁶ ([`MAX_RADIUS_RATIO`]) | the half-plane bound's margin over the exact κ stays far above rounding |
//!
//! In the grid the table's margins certify it (above, and the property test
//! `conservative_on_the_ellipse_at_every_bearing`); at the edges monotonicity does; in
//! the half-plane region the bound is rigorous, and the property test
//! `conservative_on_the_whole_certified_range` checks the floating-point values against
//! the exact probability (P ≤ δ(1 + 10⁻⁶) + 10⁻¹², with rotated Σ_C, axis ratios to 10⁻⁴
//! and R/σ_min to 10⁶). Outside the range the half-plane bound is the only candidate and
//! fails in floating point: at R/σ_min = 10¹⁷, (R/σ_min + Φ⁻¹(1 − δ))² rounds to
//! (R/σ_min)², the ellipse through the disc's edge, where P = ½. So outside it
//! [`KappaLookup::kappa`], [`half_plane_kappa`] and [`exact_kappa`] refuse the query with
//! [`ChanceError::OutOfRange`], which names `radius` or `cov` and states the range, and
//! the unchecked look-ups of the planner's hot loop return κ = ∞, flagged
//! [`KappaSource::Uncertified`] (no offset meets it: conservative). No κ is ever infinite
//! or NaN without that flag or that error.
//!
//! *Tightness* (measured by `cargo xtask repro`, section "Tightness of the κ table", and
//! by the test `tight_at_the_worst_bearing`): over 2000 quasi-random points of the range
//! with κ_exact > 0, the worst-bearing probability on the table's ellipse is between
//! 0.9δ and δ; the loosest points are at small R/σ_max (≲ 0.2), where κ* grows like
//! the logarithm of ρ²/a and the linear weights in ρ and 1/a are least accurate.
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
mod eigen;
mod erf;
mod error;
pub mod kappa;
pub mod linear;
#[cfg(test)]
mod quad;
mod range;
pub mod table;

/// The linear-algebra crate of the API (so that callers need not pin it themselves).
pub use nalgebra;

pub use disc::{collision_probability, collision_probability_unchecked};
pub use error::ChanceError;
pub use kappa::{
    SmallObjectKappa, WorstBearing, exact_kappa, half_plane_kappa, small_object_kappa,
    worst_bearing,
};
pub use linear::{LinearChance, LinearValue};
pub use range::{MAX_RADIUS_RATIO, MIN_AXIS_RATIO};
pub use table::{Kappa, KappaLookup, KappaSource, KappaTable};
