//! The exact probability that a 2-D Gaussian falls in a disc.
//!
//! P(‖d + e‖ ≤ R) with e ~ 𝒩(0, Σ_C): the isotropic case in closed form (the noncentral
//! χ² distribution with two degrees of freedom, 1 − Q₁ of Marcum), the general case as a
//! one-dimensional integral in the eigenframe of Σ_C. See the crate documentation for
//! the derivation and the error bound.

use crate::erf::{erfc, erfc_tail};
use nalgebra::{Matrix2, Vector2};
use statrs::function::gamma::{checked_gamma_lr, ln_gamma};

use crate::{ChanceError, check_cov, check_radius};

/// Half-width of the integration windows in standard deviations. The mass of a standard
/// normal beyond it is Φ(−7) = 1.28e-12, so truncating three such tails costs < 4e-12.
pub const WINDOW_SIGMAS: f64 = 7.0;

/// Inside |x₂| ≤ EDGE·R the chord half-length √(R² − x₂²) is smooth enough to integrate
/// in x₂ (the adaptive cross-check only).
const EDGE: f64 = 0.9;

/// Target of the summed Gauss–Kronrod error estimates (the adaptive cross-check).
pub const QUADRATURE_TOL: f64 = 1e-10;

const FRAC_1_SQRT_2PI: f64 = 0.398_942_280_401_432_7;

/// Φ(z), the standard normal distribution function, accurate in absolute terms for all z.
#[inline]
pub fn norm_cdf(z: f64) -> f64 {
    0.5 * erfc(-z * std::f64::consts::FRAC_1_SQRT_2)
}

/// φ(z), the standard normal density.
#[inline]
pub fn norm_pdf(z: f64) -> f64 {
    FRAC_1_SQRT_2PI * (-0.5 * z * z).exp()
}

/// Largest entry magnitude that [`Eigen2::new`] decomposes without scaling: its square
/// and its square's reciprocal stay far from over- and underflow.
const SCALE_LIMIT: f64 = 3.2e144; // ≈ 2^480

/// The eigen-decomposition of a symmetric 2×2 matrix: λ₁ ≥ λ₂ and the unit eigenvector
/// of λ₁ (that of λ₂ is its rotation by +90°).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Eigen2 {
    /// The larger eigenvalue.
    pub l1: f64,
    /// The smaller eigenvalue.
    pub l2: f64,
    /// Unit eigenvector of `l1` (the major axis).
    pub v1: Vector2<f64>,
}

impl Eigen2 {
    /// Closed-form decomposition of the symmetric part of `m`.
    ///
    /// Entries whose squares would over- or underflow (largest magnitude outside
    /// [2⁻⁴⁸⁰, 2⁴⁸⁰]) are first scaled by a power of 4, exactly, and a determinant near
    /// underflow is replaced by the Schur complement, so that e.g. Σ = 1e-300·I or
    /// 1e300·I decompose like I.
    #[inline]
    pub fn new(m: &Matrix2<f64>) -> Self {
        let (a, b, c) = (m[(0, 0)], 0.5 * (m[(0, 1)] + m[(1, 0)]), m[(1, 1)]);
        let big = a.abs().max(b.abs()).max(c.abs());
        if !(1.0 / SCALE_LIMIT..=SCALE_LIMIT).contains(&big) {
            return Self::scaled(a, b, c, big);
        }
        Self::unscaled(a, b, c)
    }

    /// [`Self::new`] for extreme magnitudes: a, b, c scaled by 4⁻ᵏ ≈ 1/`big` (exact),
    /// decomposed, and the eigenvalues scaled back.
    #[cold]
    fn scaled(a: f64, b: f64, c: f64, big: f64) -> Self {
        if !big.is_finite() || big == 0.0 {
            // Non-finite (garbage) or zero: the unscaled formulas give NaN or zeros.
            return Self::unscaled(a, b, c);
        }
        let k = (big.log2() * 0.5).round() as i32;
        // 2^{−k} twice: each factor stays a normal number for |k| ≤ 512.
        let f = 2f64.powi(-k);
        let (a, b, c) = (a * f * f, b * f * f, c * f * f);
        let mut e = Self::unscaled(a, b, c);
        let g = 2f64.powi(k);
        e.l1 = e.l1 * g * g;
        e.l2 = e.l2 * g * g;
        e
    }

    /// The closed-form decomposition without range checks.
    #[inline]
    fn unscaled(a: f64, b: f64, c: f64) -> Self {
        let mean = 0.5 * (a + c);
        // sqrt rather than hypot: the entries are scaled away from overflow.
        let h = (0.25 * (a - c) * (a - c) + b * b).sqrt();
        let l1 = mean + h;
        // λ₂ = det/λ₁ avoids the cancellation of mean − h for thin ellipses.
        let det = a * c - b * b;
        let l2 = if l1.is_nan() || l1 <= 0.0 {
            mean - h
        } else if det.abs() >= 1e-290 {
            det / l1
        } else {
            // det near underflow: λ₂ = (a/λ₁)(c − b·(b/a)) for a ≥ c, the Schur complement
            // (|b/a| ≤ √(c/a) ≤ 1 for a positive semi-definite matrix: no underflow
            // beyond λ₂'s own).
            let (hi, lo) = if a >= c { (a, c) } else { (c, a) };
            if hi > 0.0 {
                (hi / l1) * (lo - b * (b / hi))
            } else {
                det / l1
            }
        };
        // Of the two candidate eigenvectors (λ₁ − c, b) and (b, λ₁ − a), take the longer.
        let (p, q) = ((l1 - c, b), (b, l1 - a));
        let (x, y) = if p.0 * p.0 + p.1 * p.1 >= q.0 * q.0 + q.1 * q.1 {
            p
        } else {
            q
        };
        let n = (x * x + y * y).sqrt();
        let v1 = if n > 0.0 {
            Vector2::new(x / n, y / n)
        } else {
            Vector2::new(1.0, 0.0)
        };
        Self { l1, l2, v1 }
    }

    /// The unit eigenvector of the smaller eigenvalue.
    #[inline]
    pub fn v2(&self) -> Vector2<f64> {
        Vector2::new(-self.v1.y, self.v1.x)
    }
}

/// P(‖d + e‖ ≤ R) for e ~ 𝒩(0, Σ_C): the exact collision probability of two circular
/// objects whose combined radius is `radius` and whose mean offset is `offset`.
///
/// Validates its input; see [`collision_probability_unchecked`] for the hot loop.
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

/// A standardised distance z ≥ `TAIL_SIGMAS_CERTAIN` has Gaussian tails
/// ½e^{−z²/2} ≤ ½e^{−722} < 1e-313 and e^{−z²/2} < 1e-313, both below [`NEGLIGIBLE`].
pub const TAIL_SIGMAS_CERTAIN: f64 = 38.0;

/// Probabilities rigorously bounded by this are returned as exactly 0 (or 1).
pub const NEGLIGIBLE: f64 = 1e-300;

/// Above this u = ‖d‖²/2σ² or v = R²/2σ² (ratios above 40) the isotropic case goes to
/// the quadrature: the series needs O(√u) terms, and its log-Poisson weights
/// j·ln u − u − ln Γ(j + 1) lose ~1e-16·u·ln u to cancellation.
const SERIES_MAX: f64 = 800.0;

/// Cap on the terms of each direction of the isotropic series. At u ≤ [`SERIES_MAX`]
/// the weights fall below 1e-20 within 9.6√u + 60 < 340 terms of the mode.
const SERIES_TERMS: usize = 1000;

/// From R/σ_max above this, the chord's rounding (≈ 2.2e-16·R in absolute terms) would
/// exceed 2e-12·σ_max, so the integrand forms m₁ − chord from m₁ − R and the chord's
/// deficit x₂²/(R + chord) instead (no cancellation of two large numbers).
const FAR_RATIO: f64 = 1e4;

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
fn certain(dist: f64, r: f64, s1: f64, s2: f64) -> Option<f64> {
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

/// [`collision_probability`] and its work (series terms or integrand evaluations), for
/// the tests' bound on it.
#[cfg(test)]
pub(crate) fn collision_probability_counted(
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
pub fn probability_eigenframe(m1: f64, m2: f64, s1: f64, s2: f64, r: f64) -> f64 {
    probability_eigenframe_counted(m1, m2, s1, s2, r).0
}

/// [`probability_eigenframe`] and its work: series terms or integrand evaluations.
pub(crate) fn probability_eigenframe_counted(
    m1: f64,
    m2: f64,
    s1: f64,
    s2: f64,
    r: f64,
) -> (f64, usize) {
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
    let dist = m1.hypot(m2);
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
    let dist = m1.hypot(m2);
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

/// √(p·q), as √p·√q where the product could over- or underflow (`split`).
#[inline(always)]
fn root_product(p: f64, q: f64, split: bool) -> f64 {
    if split {
        p.sqrt() * q.sqrt()
    } else {
        (p * q).sqrt()
    }
}

/// Lengths rescaled by a power of two (exact; P is scale invariant) so that σ_max is
/// near 1 where that keeps the largest length below 2⁹⁰⁰, else so that it is 2⁹⁰⁰.
fn normalise(m1: f64, m2: f64, s1: f64, s2: f64, r: f64) -> (f64, f64, f64, f64, f64) {
    let big = r.max(m1).max(m2);
    let lim = 2f64.powi(400);
    if s1 >= 1.0 / lim && s1 <= lim && big <= lim * lim {
        return (m1, m2, s1, s2, r);
    }
    let exp = |x: f64| x.log2().floor() as i32;
    let k = (-exp(s1)).min(900 - exp(big));
    // Two half-steps, each a normal power of two.
    let (f, g) = (2f64.powi(k / 2), 2f64.powi(k - k / 2));
    let sc = |x: f64| x * f * g;
    (sc(m1), sc(m2), sc(s1), sc(s2), sc(r))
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

/// m₁ − chord for the chord √(R² − x₂²) at x₂: directly, or (far from the disc's scale)
/// as (m₁ − R) + x₂²/(R + chord) where the chord is long (≥ R/2) and the direct
/// difference would cancel.
#[inline(always)]
fn chord_gap(m1: f64, r: f64, x2: f64, chord: f64, far: bool) -> f64 {
    if far && chord >= 0.5 * r {
        (m1 - r) + x2 * x2 / (r + chord)
    } else {
        m1 - chord
    }
}

/// The isotropic closed form: P(‖d + e‖ ≤ R) for e ~ 𝒩(0, σ²I) and ‖d‖ = `dist`, i.e. the
/// distribution function of the noncentral χ² with two degrees of freedom,
/// P(χ'²₂(λ) ≤ R²/σ²) with λ = ‖d‖²/σ², which equals 1 − Q₁(‖d‖/σ, R/σ).
///
/// Summed as Σⱼ Pois(j; u)·P(Pois(v) ≥ j + 1), u = ‖d‖²/2σ², v = R²/2σ², from the mode of
/// Pois(u) outward with both recurrences, until the Poisson weights fall below 1e-20,
/// while u, v ≤ 800 (‖d‖/σ, R/σ ≤ 40; at most a few hundred terms). Beyond, 0 or 1 where
/// a Gaussian tail bound puts P within 1e-300 of it (|‖d‖ − R| ≥ 38σ or R²/2σ² < 1e-300),
/// else the eigenframe quadrature with s₁ = s₂ = σ (a few hundred evaluations). Never
/// panics: σ = 0 is the point mass, NaN or negative arguments give NaN.
pub fn probability_isotropic(dist: f64, r: f64, sigma: f64) -> f64 {
    probability_isotropic_counted(dist, r, sigma).0
}

/// [`probability_isotropic`] and its work (series terms or integrand evaluations).
pub(crate) fn probability_isotropic_counted(dist: f64, r: f64, sigma: f64) -> (f64, usize) {
    let dist = dist.abs();
    if !(r >= 0.0 && sigma >= 0.0) {
        return (f64::NAN, 0);
    }
    if sigma == 0.0 {
        return (if dist <= r { 1.0 } else { 0.0 }, 0);
    }
    if let Some(p) = certain(dist, r, sigma, sigma) {
        return (p, 0);
    }
    let u = 0.5 * (dist / sigma).powi(2);
    let v = 0.5 * (r / sigma).powi(2);
    if u <= SERIES_MAX
        && v <= SERIES_MAX
        && let Some(out) = isotropic_series(u, v)
    {
        return out;
    }
    if !(sigma.is_finite() && r.is_finite() && dist.is_finite()) {
        return (f64::NAN, 0);
    }
    let (dist, _, sigma, _, r) = normalise(dist, 0.0, sigma, sigma, r);
    probability_panels(dist, 0.0, sigma, sigma, r)
}

/// The Poisson-mixture series for 0 ≤ u, v ≤ [`SERIES_MAX`], v > 0 (None if statrs
/// rejects an argument).
fn isotropic_series(u: f64, v: f64) -> Option<(f64, usize)> {
    if u == 0.0 {
        return Some((-(-v).exp_m1(), 1));
    }
    if v == 0.0 {
        return Some((0.0, 1));
    }
    let j0 = u.floor();
    // log Pois(j0; u) and log Pois(j0; v).
    let lp0 = j0 * u.ln() - u - ln_gamma(j0 + 1.0);
    let lq0 = j0 * v.ln() - v - ln_gamma(j0 + 1.0);
    let p0 = lp0.exp();
    let q0 = lq0.exp();
    // P(Pois(v) ≥ j0 + 1) = P(Gamma(j0 + 1, 1) ≤ v), the regularised lower gamma.
    let s0 = checked_gamma_lr(j0 + 1.0, v).ok()?;
    const TINY: f64 = 1e-20;
    let mut sum = p0 * s0;
    let mut terms = 1;
    // Upward: j0 + 1, j0 + 2, …
    let (mut p, mut q, mut s, mut j) = (p0, q0, s0, j0);
    for _ in 0..SERIES_TERMS {
        j += 1.0;
        p *= u / j;
        q *= v / j;
        s = (s - q).max(0.0);
        sum += p * s;
        terms += 1;
        if p < TINY || s == 0.0 {
            break;
        }
    }
    // Downward: j0 − 1, …, 0 (j0 ≤ 800 steps at most).
    let (mut p, mut q, mut s, mut j) = (p0, q0, s0, j0);
    while j > 0.0 {
        s = (s + q).min(1.0);
        q *= j / v;
        p *= j / u;
        j -= 1.0;
        sum += p * s;
        terms += 1;
        if p < TINY {
            break;
        }
    }
    Some((sum.clamp(0.0, 1.0), terms))
}

/// The quadrature behind [`probability_eigenframe`], with its diagnostics.
///
/// With x₂ = R·t(3 − t²)/2 along the minor axis (chord c(t) = R(1 − t²)√(4 − t²)/2),
/// P = ∫ (3R(1 − t²)/2s₂) φ((x₂(t) − m₂)/s₂) · G(c(t)) dt,
/// G(c) = Φ((c − m₁)/s₁) − Φ((−c − m₁)/s₁), over the window where the Gaussian factor
/// and G are not below Φ(−7); break points at m₂ ± 2s₂ and m₂ ± 4.5s₂; x₂ itself as the
/// variable where |x₂| ≤ 0.9R on the whole window, else x₂ = R·t(3 − t²)/2.
#[cfg(test)]
pub(crate) fn probability_quadrature(
    m1: f64,
    m2: f64,
    s1: f64,
    s2: f64,
    r: f64,
) -> crate::quad::Quad {
    probability_quadrature_tol(m1, m2, s1, s2, r, QUADRATURE_TOL)
}

pub(crate) fn probability_quadrature_tol(
    m1: f64,
    m2: f64,
    s1: f64,
    s2: f64,
    r: f64,
    tol: f64,
) -> crate::quad::Quad {
    let l = WINDOW_SIGMAS;
    let empty = crate::quad::Quad {
        value: 0.0,
        error: 0.0,
        evaluations: 0,
    };
    // G is below Φ(−L) unless the chord √(R² − x₂²) ≥ m₁ − L s₁, i.e. |x₂| ≤ c.
    let t = m1 - l * s1;
    let c = if t <= 0.0 {
        r
    } else if t < r {
        ((r - t) * (r + t)).sqrt()
    } else {
        return empty;
    };
    let lo = (m2 - l * s2).max(-c);
    let hi = (m2 + l * s2).min(c);
    if lo >= hi {
        return empty;
    }
    // Break points: the window ends and m₂ ± 2s₂, so each starting panel holds a
    // well-resolved piece of the Gaussian factor.
    let mut pts = [
        lo,
        m2 - 4.5 * s2,
        m2 - 2.0 * s2,
        m2 + 2.0 * s2,
        m2 + 4.5 * s2,
        hi,
    ];
    for p in &mut pts[1..5] {
        *p = p.clamp(lo, hi);
    }
    let inv_s2 = 1.0 / s2;
    let k1 = std::f64::consts::FRAC_1_SQRT_2 / s1;
    // G(c) = ½[erfc((m₁ − c)k₁) − erfc((m₁ + c)k₁)]; the second term is < erfc(6)/2 = 1.1e-17
    // once (m₁ + c)k₁ ≥ 6 and is then skipped (an absolute error of G ≤ 1.1e-17, so of P
    // ≤ 1.1e-17, since the Gaussian factor integrates to ≤ 1).
    // Likewise the first term is within erfc(6) of 2 below −6 and of 0 above 6.
    let g = |half: f64| {
        let (a, b) = ((m1 - half) * k1, (m1 + half) * k1);
        if a >= 6.0 {
            return 0.0;
        }
        let near = if a <= -6.0 { 2.0 } else { erfc(a) };
        let far = if b >= 6.0 { 0.0 } else { erfc(b) };
        0.5 * (near - far)
    };
    let mut q = if lo >= -EDGE * r && hi <= EDGE * r {
        // Away from the disc's edge the integrand is smooth in x₂ itself.
        let f = |x2: f64| {
            let half = ((r - x2) * (r + x2)).sqrt();
            inv_s2 * norm_pdf((x2 - m2) * inv_s2) * g(half)
        };
        crate::quad::integrate(f, &pts, tol)
    } else {
        // x₂ = R·t(3 − t²)/2 (t ∈ [−1, 1]) removes the square-root singularity of the chord
        // at |x₂| = R without trigonometry: the chord is R(1 − t²)√(4 − t²)/2 and
        // dx₂/dt = 3R(1 − t²)/2, both polynomial up to a square root bounded away from 0.
        // Its inverse is t = 2 sin(asin(x₂/R)/3) (x₂/R = sin 3φ for t = 2 sin φ).
        for p in &mut pts {
            *p = 2.0 * ((*p / r).clamp(-1.0, 1.0).asin() / 3.0).sin();
        }
        let (half_r, jac) = (0.5 * r, 1.5 * r * inv_s2);
        let f = |t: f64| {
            let w = 1.0 - t * t;
            let x2 = half_r * t * (3.0 - t * t);
            let half = half_r * w * (4.0 - t * t).sqrt();
            jac * w * norm_pdf((x2 - m2) * inv_s2) * g(half)
        };
        crate::quad::integrate(f, &pts, tol)
    };
    q.value = q.value.clamp(0.0, 1.0);
    q
}

/// Gauss–Legendre rules on [−1, 1] (positive half; the rules are symmetric).
#[allow(clippy::excessive_precision, clippy::unreadable_literal)] // published digits
mod gauss {
    /// 10-point nodes (the odd Kronrod abscissae of QUADPACK's `qk21`).
    pub const X10: [f64; 5] = [
        0.148_874_338_981_631_210_884_826_001_129_720,
        0.433_395_394_129_247_190_799_265_943_165_784,
        0.679_409_568_299_024_406_234_327_365_114_874,
        0.865_063_366_688_984_510_732_096_688_423_493,
        0.973_906_528_517_171_720_077_964_012_084_452,
    ];
    /// 10-point weights.
    pub const W10: [f64; 5] = [
        0.295_524_224_714_752_870_173_892_994_651_338,
        0.269_266_719_309_996_355_091_226_921_569_469,
        0.219_086_362_515_982_043_995_534_934_889_506,
        0.149_451_349_150_580_593_145_776_339_657_697,
        0.066_671_344_308_688_137_593_568_809_893_332,
    ];
    /// 16-point nodes.
    pub const X16: [f64; 8] = [
        0.095_012_509_837_637_440_185_319_335_424_958,
        0.281_603_550_779_258_913_230_460_501_460_497,
        0.458_016_777_657_227_386_342_419_442_983_578,
        0.617_876_244_402_643_748_446_671_764_048_791,
        0.755_404_408_355_003_033_895_101_194_847_442,
        0.865_631_202_387_831_743_880_467_897_712_393,
        0.944_575_023_073_232_576_077_988_415_534_608,
        0.989_400_934_991_649_932_596_154_173_450_333,
    ];
    /// 16-point weights.
    pub const W16: [f64; 8] = [
        0.189_450_610_455_068_496_285_396_723_208_283,
        0.182_603_415_044_923_588_866_763_667_969_220,
        0.169_156_519_395_002_538_189_312_079_030_360,
        0.149_595_988_816_576_732_081_501_730_547_479,
        0.124_628_971_255_533_872_052_476_282_192_016,
        0.095_158_511_682_492_784_809_925_107_602_246,
        0.062_253_523_938_647_892_862_843_836_994_378,
        0.027_152_459_411_754_094_851_780_572_456_018,
    ];
    /// 6-point nodes.
    pub const X6: [f64; 3] = [
        0.238_619_186_083_196_908_630_501_721_680_712,
        0.661_209_386_466_264_513_661_399_595_019_906,
        0.932_469_514_203_152_027_812_301_554_493_995,
    ];
    /// 6-point weights.
    pub const W6: [f64; 3] = [
        0.467_913_934_572_691_047_389_870_343_989_551,
        0.360_761_573_048_138_607_569_833_513_837_716,
        0.171_324_492_379_170_345_040_296_142_172_732,
    ];
}

/// Break points are placed every `SPACING` standard deviations of both factors.
pub const SPACING: f64 = 3.0;
/// A panel at least this many σ₂ from m₂ carries < 1e-5 of the Gaussian mass: 6 points.
const TAIL_SIGMAS: f64 = 4.5;
/// A panel closer to the disc's edge than this many of its half-widths is integrated in t.
const EDGE_HALF_WIDTHS: f64 = 3.0;
/// Longest panel in t.
const T_PANEL: f64 = 1.0;
/// A panel whose integral is bounded by this is skipped (at most 16 panels: ≤ 1.6e-12).
const SKIP_BOUND: f64 = 1e-13;
/// A panel whose integral is bounded by this gets the 6-point rule (relative error of
/// that rule on a panel of ≤ 3 standard deviations < 3e-3, so ≤ 3e-12 absolute).
const LOW_BOUND: f64 = 1e-9;

/// The general-case quadrature with fixed Gauss–Legendre panels (see the crate docs for
/// the layout and the error bound): (probability, integrand evaluations).
pub(crate) fn probability_panels(m1: f64, m2: f64, s1: f64, s2: f64, r: f64) -> (f64, usize) {
    let l = WINDOW_SIGMAS;
    let far = r > FAR_RATIO * s1;
    // Squares of lengths over R ≈ 1e140 or under 1e-140 would over- or underflow.
    let roots = far || !(1e-140..=1e140).contains(&r);
    // G is below Φ(−L) unless the chord √(R² − x₂²) ≥ m₁ − L s₁, i.e. |x₂| ≤ x_max.
    let t0 = m1 - l * s1;
    // Far from the disc's scale, R − t₀ = L s₁ − (m₁ − R) keeps the digits that
    // m₁ − L s₁ rounds away.
    let r_minus_t0 = if far { l * s1 - (m1 - r) } else { r - t0 };
    if r_minus_t0 <= 0.0 {
        return (0.0, 0);
    }
    let xmax = if t0 <= 0.0 {
        r
    } else {
        root_product(r_minus_t0, r + t0, roots)
    };
    let lo = (m2 - l * s2).max(-xmax);
    let hi = (m2 + l * s2).min(xmax);
    if lo >= hi {
        return (0.0, 0);
    }
    // Break points: the window's ends, every SPACING·s₂ around m₂, and the x₂ where the
    // chord is m₁ + k·SPACING·s₁ (G's rise from 0 to 1), on both sides of the centre.
    let mut pts = [0.0f64; 16];
    pts[0] = lo;
    pts[1] = hi;
    let mut n = 2;
    for k in -2..=2 {
        let p = m2 + SPACING * f64::from(k) * s2;
        if p > lo && p < hi {
            pts[n] = p;
            n += 1;
        }
    }
    for k in -2..=2 {
        let c = m1 + SPACING * f64::from(k) * s1;
        let r_minus_c = if far {
            (r - m1) - SPACING * f64::from(k) * s1
        } else {
            r - c
        };
        if c > 0.0 && r_minus_c > 0.0 {
            let x = root_product(r_minus_c, r + c, roots);
            for p in [x, -x] {
                if p > lo && p < hi {
                    pts[n] = p;
                    n += 1;
                }
            }
        }
    }
    let pts = &mut pts[..n];
    // Insertion sort: at most 16 points.
    for i in 1..n {
        let mut j = i;
        while j > 0 && pts[j - 1] > pts[j] {
            pts.swap(j - 1, j);
            j -= 1;
        }
    }
    let inv_s2 = 1.0 / s2;
    let k1 = std::f64::consts::FRAC_1_SQRT_2 / s1;
    let (half_r, jac) = (0.5 * r, 1.5 * r * inv_s2);
    let integrand = Integrand {
        m1,
        m2,
        k1,
        inv_s2,
        r,
        far,
    };
    let fx = |x2: f64| inv_s2 * integrand.eval(x2, root_product(r - x2, r + x2, roots));
    // x₂ = R·t(3 − t²)/2: chord R(1 − t²)√(4 − t²)/2, dx₂/dt = 3R(1 − t²)/2.
    let ft = |t: f64| {
        let w = 1.0 - t * t;
        let x2 = half_r * t * (3.0 - t * t);
        jac * w * integrand.eval(x2, half_r * w * (4.0 - t * t).sqrt())
    };
    // The inverse of x₂(t): t = 2 sin(asin(x₂/R)/3).
    let to_t = |x2: f64| 2.0 * ((x2 / r).clamp(-1.0, 1.0).asin() * (1.0 / 3.0)).sin();
    let mut sum = 0.0;
    let mut evaluations = 0;
    for i in 1..n {
        let (xa, xb) = (pts[i - 1], pts[i]);
        if xb <= xa {
            continue;
        }
        let dist = if xa > m2 {
            (xa - m2) * inv_s2
        } else if xb < m2 {
            (m2 - xb) * inv_s2
        } else {
            0.0
        };
        // A bound of the panel's integral: the largest Gaussian density on it times its
        // width, times the largest G (G grows with the chord, largest nearest x₂ = 0).
        let x_in = if xa > 0.0 {
            xa
        } else if xb < 0.0 {
            -xb
        } else {
            0.0
        };
        let c_max = root_product((r - x_in).max(0.0), r + x_in, roots);
        let gap = chord_gap(m1, r, x_in, c_max, far);
        let bound = norm_pdf(dist) * (xb - xa) * inv_s2 * 0.5 * erfc(gap * k1);
        if bound <= SKIP_BOUND {
            continue;
        }
        let low = dist >= TAIL_SIGMAS || bound <= LOW_BOUND;
        let h = 0.5 * (xb - xa);
        if xa.abs().max(xb.abs()) > r - EDGE_HALF_WIDTHS * h {
            let (ta, tb) = (to_t(xa), to_t(xb));
            // The low-order rule on two halves: in t the Gaussian factor is distorted
            // (its exponent is quartic next to the edge).
            let pieces = ((tb - ta) * (1.0 / T_PANEL))
                .ceil()
                .max(if low { 2.0 } else { 1.0 });
            let step = (tb - ta) / pieces;
            let pieces = pieces as usize;
            for j in 0..pieces {
                let a = ta + step * j as f64;
                let b = if j + 1 == pieces { tb } else { a + step };
                sum += if low {
                    gauss(&ft, a, b, &gauss::X6, &gauss::W6)
                } else {
                    gauss(&ft, a, b, &gauss::X16, &gauss::W16)
                };
            }
            evaluations += pieces * if low { 6 } else { 16 };
        } else if low {
            sum += gauss(&fx, xa, xb, &gauss::X6, &gauss::W6);
            evaluations += 6;
        } else {
            sum += gauss(&fx, xa, xb, &gauss::X10, &gauss::W10);
            evaluations += 10;
        }
    }
    (sum.clamp(0.0, 1.0), evaluations)
}

/// φ((x₂ − m₂)/s₂)·G(c), the integrand without its Jacobian.
struct Integrand {
    m1: f64,
    m2: f64,
    k1: f64,
    inv_s2: f64,
    r: f64,
    /// R > `FAR_RATIO`·s₁: m₁ − chord through [`chord_gap`]'s deficit form.
    far: bool,
}

impl Integrand {
    /// φ(z)·½[erfc((m₁ − c)k₁) − erfc((m₁ + c)k₁)], z = (x₂ − m₂)/s₂. A term whose
    /// argument is beyond 6 is below erfc(6)/2 = 1.1e-17 and is not evaluated (≤ 2.2e-17 on P, since
    /// the Gaussian factor integrates to ≤ 1).
    #[inline(always)]
    fn eval(&self, x2: f64, chord: f64) -> f64 {
        let z = (x2 - self.m2) * self.inv_s2;
        let q = -0.5 * z * z;
        let (a, b) = (
            chord_gap(self.m1, self.r, x2, chord, self.far) * self.k1,
            (self.m1 + chord) * self.k1,
        );
        if a >= 6.0 {
            return 0.0;
        }
        // b ≥ a, b ≥ 0. In erfc's tail range the Gaussian factor's exponent is added to
        // erfc's own, so that each term costs one `exp`.
        let far = if b >= 6.0 {
            0.0
        } else if b >= 1.25 {
            let (f, e) = erfc_tail(b);
            f * (q + e).exp()
        } else {
            erfc(b) * q.exp()
        };
        let near = if a >= 1.25 {
            let (f, e) = erfc_tail(a);
            f * (q + e).exp()
        } else if a <= -6.0 {
            2.0 * q.exp()
        } else {
            erfc(a) * q.exp()
        };
        FRAC_1_SQRT_2PI * 0.5 * (near - far)
    }
}

/// ∫ₐᵇ f by the symmetric Gauss–Legendre rule with positive nodes `x` and weights `w`.
#[inline(always)]
fn gauss<const N: usize>(
    f: &impl Fn(f64) -> f64,
    a: f64,
    b: f64,
    x: &[f64; N],
    w: &[f64; N],
) -> f64 {
    let (c, h) = (0.5 * (a + b), 0.5 * (b - a));
    let mut s = 0.0;
    for (x, w) in x.iter().zip(w) {
        s += w * (f(c - h * x) + f(c + h * x));
    }
    s * h
}

/// The adaptive Gauss–Kronrod (G10/K21) quadrature of the same integral at tolerance
/// `tol` (of the summed estimates): the slow cross-check of the fixed panels, for studies
/// of their accuracy: (value, summed estimate, evaluations).
pub fn quadrature_diagnostics(
    m1: f64,
    m2: f64,
    s1: f64,
    s2: f64,
    r: f64,
    tol: f64,
) -> (f64, f64, usize) {
    let q = probability_quadrature_tol(m1, m2, s1, s2, r, tol);
    (q.value, q.error, q.evaluations)
}

/// The fixed-panel quadrature that [`probability_eigenframe`] uses in the general case,
/// with its number of integrand evaluations: (value, evaluations).
pub fn panel_diagnostics(m1: f64, m2: f64, s1: f64, s2: f64, r: f64) -> (f64, usize) {
    probability_panels(m1.abs(), m2.abs(), s1, s2, r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use thaus_core::testing::assert_close;

    #[test]
    fn eigen2_reconstructs_the_matrix() {
        for m in [
            Matrix2::new(2.0, 0.3, 0.3, 1.0),
            Matrix2::new(1.0, 0.0, 0.0, 3.0),
            Matrix2::new(1.0, -0.9999, -0.9999, 1.0),
            Matrix2::new(1e-4, 0.0, 0.0, 1.0),
        ] {
            let e = Eigen2::new(&m);
            let v2 = e.v2();
            let back = e.v1 * e.v1.transpose() * e.l1 + v2 * v2.transpose() * e.l2;
            for i in 0..4 {
                assert_close(m[i], back[i], 1e-12, 1e-14);
            }
            assert!(e.l1 >= e.l2);
        }
    }

    #[test]
    fn isotropic_series_matches_the_centred_closed_form_and_the_quadrature() {
        // Centred: P = 1 − exp(−R²/2σ²).
        assert_close(
            1.0 - (-0.5f64).exp(),
            probability_isotropic(0.0, 1.0, 1.0),
            1e-14,
            0.0,
        );
        // Off centre, the anisotropic quadrature with a hair of anisotropy must agree.
        for &(d, r, s) in &[
            (1.0, 1.0, 1.0),
            (3.0, 1.0, 0.5),
            (0.2, 5.0, 1.0),
            (40.0, 38.0, 1.0),
        ] {
            let iso = probability_isotropic(d, r, s);
            let quad = probability_quadrature(d, 0.0, s * (1.0 + 1e-12), s, r).value;
            assert_close(iso, quad, 0.0, 1e-11);
        }
    }

    /// Φ(t) − φ(t)·[E δ/s₁ + t·E(δ/s₁)²/2], δ = x₂²/(2R) the chord's deficit at
    /// x₂ ~ 𝒩(0, s₂²): the curvature expansion of P for m₂ = 0, R ≫ s₁, error O((s₂/R)³).
    fn curvature_expansion(t: f64, s1: f64, s2: f64, r: f64) -> f64 {
        let e1 = s2 * s2 / (2.0 * r * s1);
        let e2 = 3.0 * s2.powi(4) / (4.0 * r * r * s1 * s1);
        norm_cdf(t) - norm_pdf(t) * (e1 + 0.5 * t * e2)
    }

    #[test]
    fn far_from_the_disc_scale_matches_the_curvature_expansion() {
        // d ≈ R ≫ σ: neither 0 nor 1, and the naive chord would round by ~1e-16·R.
        for &ratio in &[1e4, 1e5, 1e7, 1e10, 1e15, 1e20, 1e100, 1e250] {
            for &t in &[-6.0, -1.5, 0.0, 0.4, 2.0, 5.0] {
                for &(s1, s2) in &[(1.0, 1.0), (1.0, 0.3), (1.0, 1e-3)] {
                    let r = ratio * s1;
                    let m1 = r - t * s1;
                    // The expansion at the t that m₁ rounded to (R − m₁ is exact).
                    let t = (r - m1) / s1;
                    let want = curvature_expansion(t, s1, s2, r);
                    let (got, work) = probability_eigenframe_counted(m1, 0.0, s1, s2, r);
                    assert!(
                        (got - want).abs() <= 1e-10,
                        "R/σ = {ratio:e}, t = {t}, s₂ = {s2}: {got:e} vs {want:e}"
                    );
                    assert!(work <= 2000, "{work} evaluations");
                }
            }
        }
    }

    #[test]
    fn isotropic_series_and_quadrature_agree_where_both_apply() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut worst: f64 = 0.0;
        for _ in 0..400 {
            let r = 10f64.powf(-1.0 + 2.6 * rng.random::<f64>());
            let d = rng.random::<f64>() * 40.0;
            let (series, terms) = probability_isotropic_counted(d, r, 1.0);
            let (panels, _) = probability_panels(d, 0.0, 1.0, 1.0, r);
            assert!(terms <= 2 * SERIES_TERMS + 2);
            let e = (series - panels).abs();
            assert!(e <= 2e-11, "d = {d}, R = {r}: {series:e} vs {panels:e}");
            worst = worst.max(e);
        }
        eprintln!("largest |series − panels| (isotropic): {worst:e}");
    }

    #[test]
    fn certain_cases_are_exact_limits_with_continuous_neighbours() {
        for &(s1, s2) in &[(1.0, 1.0), (1.0, 0.5)] {
            // Just outside the cut-offs the computed value is already within 1e-10 of
            // the limit that the cut-off returns.
            let r = 60.0;
            let out = TAIL_SIGMAS_CERTAIN - 1e-9;
            assert!(probability_eigenframe(r + out, 0.0, s1, s2, r) <= 1e-10);
            assert_eq!(
                probability_eigenframe(r + TAIL_SIGMAS_CERTAIN, 0.0, s1, s2, r),
                0.0
            );
            assert!(probability_eigenframe(r - out, 0.0, s1, s2, r) >= 1.0 - 1e-10);
            assert_eq!(
                probability_eigenframe(r - TAIL_SIGMAS_CERTAIN, 0.0, s1, s2, r),
                1.0
            );
        }
        // The bounds themselves: Φ(−38) and e^{−38²/2} are below 1e-300.
        assert!(0.5 * (-0.5 * TAIL_SIGMAS_CERTAIN.powi(2)).exp() < NEGLIGIBLE);
        assert!(erfc(TAIL_SIGMAS_CERTAIN * std::f64::consts::FRAC_1_SQRT_2) < NEGLIGIBLE);
        // A disc far below the deviation: P ≈ R²/2σ² (small-object limit) down to the
        // cut-off, and exactly 0 past it.
        assert_close(
            0.5e-200,
            probability_isotropic(0.0, 1e-100, 1.0),
            1e-10,
            0.0,
        );
        assert_eq!(probability_isotropic(0.0, 1e-160, 1.0), 0.0);
        assert_eq!(probability_isotropic(3.0, 0.0, 1.0), 0.0);
        // σ = 0: the point mass.
        assert_eq!(probability_isotropic(0.5, 1.0, 0.0), 1.0);
        assert_eq!(probability_eigenframe(0.5, 1.0, 0.0, 0.0, 1.0), 0.0);
        // Garbage gives NaN, not a panic.
        assert!(probability_isotropic(f64::NAN, 1.0, 1.0).is_nan());
        assert!(probability_eigenframe(1.0, 0.0, -1.0, 0.5, 1.0).is_nan());
        // s₁ < s₂ is the same problem reflected about the diagonal.
        assert_eq!(
            probability_eigenframe(1.0, 0.3, 0.5, 2.0, 1.0),
            probability_eigenframe(0.3, 1.0, 2.0, 0.5, 1.0)
        );
    }

    #[test]
    fn a_vanishing_minor_axis_gives_the_line_limit() {
        // s₂ → 0 along the minor axis: P → P(|x₁| ≤ √(R² − m₂²)) = erf(√0.75/√2).
        let want = statrs::function::erf::erf((0.75f64).sqrt() * std::f64::consts::FRAC_1_SQRT_2);
        // (From s₂ ≈ 1e-17 the window m₂ ± 7s₂ is below the resolution of m₂; above,
        // the quadrature nodes carry that resolution, see the crate docs.)
        for &s2 in &[1e-18, 1e-30, 1e-100, 1e-150] {
            let cov = Matrix2::new(1.0, 0.0, 0.0, s2 * s2);
            let (p, work) =
                collision_probability_counted(&Vector2::new(0.0, 0.5), 1.0, &cov).unwrap();
            assert_close(want, p, 0.0, 1e-10);
            assert!(work <= 2000);
        }
    }

    #[test]
    fn invariant_under_scaling_to_extreme_magnitudes() {
        let cov = Matrix2::new(0.09, 0.02, 0.02, 0.05);
        let d = Vector2::new(0.7, -0.4);
        let p = collision_probability(&d, 1.0, &cov).unwrap();
        for &k in &[1e-150, 1e-100, 2f64.powi(-300), 1e100, 1e150] {
            let q = collision_probability(&(d * k), k, &(cov * (k * k))).unwrap();
            assert_close(p, q, 1e-12, 1e-13);
            let e = Eigen2::new(&(cov * (k * k)));
            let e0 = Eigen2::new(&cov);
            assert_close(e0.l1, e.l1 / (k * k), 1e-13, 0.0);
            assert_close(e0.l2, e.l2 / (k * k), 1e-12, 0.0);
        }
    }

    /// log₁₀-uniform magnitudes over 1e-300..1e300 with a random sign.
    fn magnitude() -> impl proptest::strategy::Strategy<Value = f64> {
        use proptest::prelude::*;
        (-300.0f64..300.0, any::<bool>()).prop_map(|(e, neg)| {
            let v = 10f64.powf(e);
            if neg { -v } else { v }
        })
    }

    /// A covariance with eigenvalues σ₁², σ₂² (σ from 1e-150 to 1e150) and an angle.
    fn covariance() -> impl proptest::strategy::Strategy<Value = Matrix2<f64>> {
        use proptest::prelude::*;
        (
            -150.0f64..150.0,
            -150.0f64..150.0,
            0.0f64..std::f64::consts::PI,
        )
            .prop_map(|(e1, e2, th)| {
                let (l1, l2) = (10f64.powf(2.0 * e1), 10f64.powf(2.0 * e2));
                let (s, c) = th.sin_cos();
                let (a, b, d) = (
                    c * c * l1 + s * s * l2,
                    c * s * (l1 - l2),
                    s * s * l1 + c * c * l2,
                );
                Matrix2::new(a, b, b, d)
            })
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(2000))]

        #[test]
        fn extreme_magnitudes_give_a_probability_or_a_typed_error_with_bounded_work(
            dx in magnitude(), dy in magnitude(), r in magnitude(), cov in covariance(),
            zero in 0u8..4,
        ) {
            // Some offsets on an axis, or zero.
            let d = match zero {
                0 => Vector2::new(dx, 0.0),
                1 => Vector2::new(0.0, dy),
                2 => Vector2::zeros(),
                _ => Vector2::new(dx, dy),
            };
            match collision_probability_counted(&d, r, &cov) {
                Ok((p, work)) => {
                    proptest::prop_assert!((0.0..=1.0).contains(&p), "P = {p}");
                    proptest::prop_assert!(work <= 2000, "{work} evaluations");
                    proptest::prop_assert_eq!(p, collision_probability_unchecked(&d, r, &cov));
                }
                Err(ChanceError::Input(_)) => {}
                Err(e) => proptest::prop_assert!(false, "unexpected error {e}"),
            }
            let (p, work) = probability_isotropic_counted(dx.abs(), r.abs(), cov[(0, 0)].sqrt());
            proptest::prop_assert!((0.0..=1.0).contains(&p), "isotropic P = {p}");
            proptest::prop_assert!(work <= 2 * SERIES_TERMS + 2000, "{work}");
        }

        #[test]
        fn extreme_scales_near_the_disc_edge_give_a_probability_with_bounded_work(
            scale in -280.0f64..280.0, ratio in -2.0f64..20.0, axis in -20.0f64..0.0,
            t in -40.0f64..40.0, psi in 0.0f64..std::f64::consts::FRAC_PI_2,
            th in 0.0f64..std::f64::consts::PI,
        ) {
            // The hard cases: ‖d‖ within 40 σ_max of R, at all scales and R/σ_max up to 1e20.
            let s1 = 10f64.powf(scale);
            let s2 = s1 * 10f64.powf(axis);
            let r = s1 * 10f64.powf(ratio);
            let dist = (r + t * s1).abs();
            let d = Vector2::new(dist * (th + psi).cos(), dist * (th + psi).sin());
            let (s, c) = th.sin_cos();
            let (l1, l2) = (s1 * s1, s2 * s2);
            let cov = Matrix2::new(
                c * c * l1 + s * s * l2,
                c * s * (l1 - l2),
                c * s * (l1 - l2),
                s * s * l1 + c * c * l2,
            );
            match collision_probability_counted(&d, r, &cov) {
                Ok((p, work)) => {
                    proptest::prop_assert!((0.0..=1.0).contains(&p), "P = {p}");
                    proptest::prop_assert!(work <= 2000, "{work} evaluations");
                }
                Err(ChanceError::Input(_)) => {}
                Err(e) => proptest::prop_assert!(false, "unexpected error {e}"),
            }
            let (p, work) = probability_eigenframe_counted(dist * psi.cos(), dist * psi.sin(), s1, s2, r);
            proptest::prop_assert!((0.0..=1.0).contains(&p), "eigenframe P = {p}");
            proptest::prop_assert!(work <= 2000, "{work} evaluations");
        }

        #[test]
        fn extreme_magnitudes_in_the_kappa_functions_give_values_or_typed_errors(
            r in magnitude(), cov in covariance(), delta in 1e-6f64..0.49,
        ) {
            let table = crate::KappaTable::builtin().unwrap();
            for k in [
                crate::small_object_kappa(delta, r, &cov).map(|k| k.kappa),
                crate::half_plane_kappa(delta, r, &cov),
                table.kappa(delta, r, &cov).map(|k| k.kappa),
            ] {
                match k {
                    Ok(k) => {
                        proptest::prop_assert!(k >= 0.0, "κ = {k}");
                        // The worst bearing at that κ: a probability or a typed error
                        // (an infinite κ is not a valid argument).
                        match crate::worst_bearing(k, r, &cov) {
                            Ok((p, _)) => proptest::prop_assert!((0.0..=1.0).contains(&p)),
                            Err(ChanceError::Input(_)) => {}
                            Err(e) => proptest::prop_assert!(false, "unexpected error {e}"),
                        }
                    }
                    Err(ChanceError::Input(_)) => {}
                    Err(e) => proptest::prop_assert!(false, "unexpected error {e}"),
                }
            }
        }
    }

    #[test]
    fn panels_match_the_adaptive_quadrature() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut worst: f64 = 0.0;
        for _ in 0..3000 {
            let s2 = 10f64.powf(-3.0 * rng.random::<f64>());
            let r = 10f64.powf(-1.7 + 3.7 * rng.random::<f64>());
            let near = |rng: &mut rand_chacha::ChaCha8Rng| {
                if rng.random::<f64>() < 0.3 { 0.1 } else { 1.0 }
            };
            let m1 = rng.random::<f64>() * 1.2 * (r + 8.0) * near(&mut rng);
            let m2 = rng.random::<f64>() * 1.2 * (r + 8.0 * s2) * near(&mut rng);
            let (slow, _, _) = quadrature_diagnostics(m1, m2, 1.0, s2, r, 1e-14);
            let (fast, _) = panel_diagnostics(m1, m2, 1.0, s2, r);
            let e = (fast - slow).abs();
            assert!(
                e < 2e-11,
                "m = ({m1}, {m2}), s₂ = {s2}, R = {r}: {fast:e} vs {slow:e}"
            );
            worst = worst.max(e);
        }
        eprintln!("largest |panels − adaptive|: {worst:e}");
    }
}
