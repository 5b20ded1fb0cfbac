//! The exact probability that a 2-D Gaussian falls in a disc.
//!
//! P(‖d + e‖ ≤ R) with e ~ 𝒩(0, Σ_C): the isotropic case in closed form (the noncentral
//! χ² distribution with two degrees of freedom, 1 − Q₁ of Marcum), the general case as a
//! one-dimensional integral in the eigenframe of Σ_C. See the crate documentation for
//! the derivation and the error bound.

use crate::erf::{ErfcTable, TABLE_END, erfc};
use nalgebra::{Matrix2, Vector2};
use statrs::function::gamma::{checked_gamma_lr, ln_gamma};

use crate::{ChanceError, check_cov, check_radius};

/// Half-width of the integration windows in standard deviations. The mass of a standard
/// normal beyond it is Φ(−7.5) = 3.2e-14, so truncating three such tails costs < 1e-13.
pub const WINDOW_SIGMAS: f64 = 7.5;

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

/// √(a² + b²) for a, b ≥ 0 (or NaN): the plain formula where the squares can neither
/// overflow nor lose a subnormal, else `f64::hypot`.
#[inline(always)]
fn hypot(a: f64, b: f64) -> f64 {
    let big = a.max(b);
    if (1e-140..=1e140).contains(&big) {
        (a * a + b * b).sqrt()
    } else {
        a.hypot(b)
    }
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
        // x₂·(x₂/(R + chord)): no overflow of x₂² for lengths up to 2⁹⁰⁰.
        (m1 - r) + x2 * (x2 / (r + chord))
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

/// The most break points of a panel layout: the window's two ends, five of the Gaussian
/// factor and two for each chord length of [`CHORD_STEPS`].
const MAX_BREAKS: usize = 7 + 2 * CHORD_STEPS.len();

/// The geometry of the integral in the standardised coordinate z = (x₂ − m₂)/s₂ of the
/// minor axis, and its integrand in z and in the edge maps (see the crate docs).
///
/// Every quadrature node is a z, a u or a t, never an absolute x₂: z carries the
/// Gaussian factor without loss however large m₂/s₂ is, and R ∓ x₂ = (R ∓ m₂) ∓ s₂z
/// keeps the digits of s₂z.
#[derive(Clone, Copy)]
pub(crate) struct Frame {
    m1: f64,
    m2: f64,
    s2: f64,
    inv_s2: f64,
    k1: f64,
    r: f64,
    /// R − m₂ (exact where m₂ ∈ [R/2, 2R], by Sterbenz's lemma) and R + m₂.
    dm: f64,
    dp: f64,
    /// z of the disc's edges x₂ = R and x₂ = −R.
    z_top: f64,
    z_bot: f64,
    /// R/s₂ (finite wherever an edge map is used: see [`Frame::edge_point`]).
    r_s2: f64,
    /// R > `FAR_RATIO`·s₁: m₁ − chord through [`chord_gap`]'s deficit form.
    far: bool,
    /// √(pq) as √p·√q: lengths whose squares could over- or underflow.
    roots: bool,
}

impl Frame {
    fn new(m1: f64, m2: f64, s1: f64, s2: f64, r: f64) -> Self {
        let far = r > FAR_RATIO * s1;
        // Squares of lengths over R ≈ 1e140 or under 1e-140 would over- or underflow.
        let roots = far || !(1e-140..=1e140).contains(&r);
        let inv_s2 = 1.0 / s2;
        let (dm, dp) = (r - m2, r + m2);
        Self {
            m1,
            m2,
            s2,
            inv_s2,
            k1: std::f64::consts::FRAC_1_SQRT_2 / s1,
            r,
            dm,
            dp,
            z_top: dm * inv_s2,
            z_bot: -dp * inv_s2,
            r_s2: r * inv_s2,
            far,
            roots,
        }
    }

    /// G(c) = ½[erfc((m₁ − c)k₁) − erfc((m₁ + c)k₁)] for the chord half-length c at x₂
    /// (x₂ for the deficit form of m₁ − c only). A term whose argument is ≥ 6 is below
    /// erfc(6)/2 = 1.1e-17 and is not evaluated (≤ 2.2e-17 on G, so on P: the Gaussian
    /// factor integrates to ≤ 1).
    #[inline(always)]
    fn g(&self, chord: f64, x2: f64, erfc: &impl Fn(f64) -> f64) -> f64 {
        let a = chord_gap(self.m1, self.r, x2, chord, self.far) * self.k1;
        if a >= TABLE_END {
            return 0.0;
        }
        let b = (self.m1 + chord) * self.k1;
        let far_term = if b >= TABLE_END { 0.0 } else { erfc(b) };
        0.5 * (erfc(a) - far_term)
    }

    /// φ(z)·G(c(z)): the integrand in z.
    #[inline(always)]
    fn at_z(&self, z: f64, erfc: &impl Fn(f64) -> f64) -> f64 {
        let x2 = self.m2 + self.s2 * z;
        // R − x₂ and R + x₂ from the mean's distances to the edges (≥ 0 but for rounding).
        let (rm, rp) = (self.dm - self.s2 * z, self.dp + self.s2 * z);
        let chord = root_product(rm.max(0.0), rp.max(0.0), self.roots);
        norm_pdf(z) * self.g(chord, x2, erfc)
    }

    /// The integrand in u = 1 − |t| of the map x₂ = R·t(3 − t²)/2 on the side x₂ ≥ 0
    /// (`top`) or x₂ ≤ 0: R ∓ x₂ = R·u²(3 − u)/2, the chord R·u(2 − u)√((1 + u)(3 − u))/2
    /// and |dz/du| = (R/s₂)·3u(2 − u)/2, all without cancellation next to the edge u = 0.
    #[inline(always)]
    fn at_u(&self, u: f64, top: bool, erfc: &impl Fn(f64) -> f64) -> f64 {
        let e = 0.5 * u * u * (3.0 - u);
        let w = u * (2.0 - u);
        let z = if top {
            self.z_top - self.r_s2 * e
        } else {
            self.z_bot + self.r_s2 * e
        };
        let chord = 0.5 * self.r * w * ((1.0 + u) * (3.0 - u)).sqrt();
        let x2 = self.r - self.r * e;
        1.5 * self.r_s2 * w * norm_pdf(z) * self.g(chord, x2, erfc)
    }

    /// The integrand in t itself, for a piece that crosses x₂ = 0 (there R/s₂ < 7.5, so
    /// z = (x₂(t) − m₂)/s₂ loses nothing): chord R(1 − t²)√(4 − t²)/2,
    /// dz/dt = (R/s₂)·3(1 − t²)/2.
    #[inline(always)]
    fn at_t(&self, t: f64, erfc: &impl Fn(f64) -> f64) -> f64 {
        let w = 1.0 - t * t;
        let x2 = 0.5 * self.r * t * (3.0 - t * t);
        let z = (x2 - self.m2) * self.inv_s2;
        let chord = 0.5 * self.r * w * (4.0 - t * t).sqrt();
        1.5 * self.r_s2 * w * norm_pdf(z) * self.g(chord, x2, erfc)
    }

    /// A bound of ∫ φ(z)·G(c(z)) over [za, zb]: the largest Gaussian density on it times
    /// its width, times the largest G (G grows with the chord, largest nearest x₂ = 0).
    #[inline(always)]
    fn mass(&self, table: &ErfcTable, za: f64, zb: f64) -> f64 {
        let dist = if za > 0.0 {
            za
        } else if zb < 0.0 {
            -zb
        } else {
            0.0
        };
        let (xa, xb) = (self.m2 + self.s2 * za, self.m2 + self.s2 * zb);
        let (x_in, rm, rp) = if xa > 0.0 {
            (xa, self.dm - self.s2 * za, self.dp + self.s2 * za)
        } else if xb < 0.0 {
            (-xb, self.dp + self.s2 * zb, self.dm - self.s2 * zb)
        } else {
            (0.0, self.r, self.r)
        };
        let c_max = root_product(rm.max(0.0), rp.max(0.0), self.roots);
        let gap = chord_gap(self.m1, self.r, x_in, c_max, self.far);
        norm_pdf(dist) * (zb - za) * 0.5 * table.erfc(gap * self.k1)
    }

    /// z at the point `v` of an edge piece's variable.
    #[inline]
    fn z_of(&self, var: Var, v: f64) -> f64 {
        let e = 0.5 * v * v * (3.0 - v);
        match var {
            Var::Z => v,
            Var::UTop => self.z_top - self.r_s2 * e,
            Var::UBot => self.z_bot + self.r_s2 * e,
            Var::T => (0.5 * self.r * v * (3.0 - v * v) - self.m2) * self.inv_s2,
        }
    }

    /// The edge map's coordinates (side ±1, u) of the point z, and z re-derived from
    /// them, so that the panels on both sides of a break point meet exactly.
    ///
    /// Only points within 7.5 of an edge in z, or with R/s₂ < 7.5, are mapped by the
    /// panels (at most 3 wide, and an edge panel is within 1.5 widths of its edge), so
    /// R/s₂ is finite there and z = z_edge ∓ (R/s₂)·u²(3 − u)/2 is a difference of terms
    /// below 7.5 + 7.5 in size: its rounding is ~1e-15 in z.
    #[inline]
    fn edge_point(&self, z: f64) -> (f64, f64, f64) {
        let x2 = self.m2 + self.s2 * z;
        let (side, rest) = if x2 >= 0.0 {
            (1.0, self.dm - self.s2 * z)
        } else {
            (-1.0, self.dp + self.s2 * z)
        };
        let u = invert_edge_map((rest / self.r).clamp(0.0, 1.0));
        let e = 0.5 * u * u * (3.0 - u);
        let z = if side > 0.0 {
            self.z_top - self.r_s2 * e
        } else {
            self.z_bot + self.r_s2 * e
        };
        (z, side, u)
    }
}

/// The u ∈ [0, 1] with u²(3 − u)/2 ≈ e for e ∈ [0, 1]: the series u ≈ y + y²/6 + 5y³/72,
/// y = √(2e/3) (relative error < 4 % at e = 1), then two Newton steps (the function is
/// convex on [0, 1]: < 1e-5 relative, test
/// `the_edge_map_inverse_is_accurate_enough_to_only_move_break_points`). The callers
/// re-derive z from u, so this only moves break points: a window end at |z| = 7.5 by
/// < 2e-5·15 = 3e-4, where the density is 2.4e-13: < 1e-16 of mass.
#[inline]
fn invert_edge_map(e: f64) -> f64 {
    let y = (e * (2.0 / 3.0)).sqrt();
    if y == 0.0 {
        return 0.0;
    }
    let mut u = y * (1.0 + y * (1.0 / 6.0 + y * (5.0 / 72.0)));
    for _ in 0..2 {
        u -= (0.5 * u * u * (3.0 - u) - e) / (1.5 * u * (2.0 - u));
    }
    u.clamp(0.0, 1.0)
}

/// The window of the integral in z: the Gaussian factor's |z| ≤ 7.5 and the chords
/// √(R² − x₂²) ≥ m₁ − 7.5s₁ (G is below Φ(−7.5) elsewhere); `None` if it is empty.
#[inline]
fn window(fr: &Frame, s1: f64) -> Option<(f64, f64)> {
    let (l, m1, r) = (WINDOW_SIGMAS, fr.m1, fr.r);
    let t0 = m1 - l * s1;
    // Far from the disc's scale, R − t₀ = L s₁ − (m₁ − R) keeps the digits that
    // m₁ − L s₁ rounds away.
    let r_minus_t0 = if fr.far { l * s1 - (m1 - r) } else { r - t0 };
    if r_minus_t0 <= 0.0 {
        return None;
    }
    let (lo, hi) = if t0 <= 0.0 {
        (fr.z_bot.max(-l), fr.z_top.min(l))
    } else {
        let xmax = root_product(r_minus_t0, r + t0, fr.roots);
        (
            (-(xmax + fr.m2) * fr.inv_s2).max(-l),
            ((xmax - fr.m2) * fr.inv_s2).min(l),
        )
    };
    (lo < hi).then_some((lo, hi))
}

/// The chord lengths at which G's rise is broken up, in units of s₁ above m₁: every
/// `SPACING` from −6 to 9 (G from Φ(−6) to 1 − Φ(−9)). Beyond m₁ + [`UNIT_G`]·s₁ the
/// computed G is exactly 1, so the integrand is the Gaussian factor alone there,
/// whatever G's continuation off the real line does.
const CHORD_STEPS: [f64; 6] = [-6.0, -3.0, 0.0, 3.0, 6.0, 9.0];

/// Chords above m₁ + `UNIT_G`·s₁ have G = 1 exactly: both erfc arguments are then past
/// ±8.5/√2 = ±6.01, where the table returns 0 and 2 (the break point at 9 leaves room
/// for rounding).
pub(crate) const UNIT_G: f64 = 8.5;

/// Appends to `pts` the z in (lo, hi) where the chord is m₁ + k·s₁ for k in
/// [`CHORD_STEPS`], on both sides of the centre.
fn chord_breaks(fr: &Frame, s1: f64, lo: f64, hi: f64, pts: &mut [f64; MAX_BREAKS], n: &mut usize) {
    for k in CHORD_STEPS {
        let step = k * s1;
        let c = fr.m1 + step;
        let r_minus_c = if fr.far {
            (fr.r - fr.m1) - step
        } else {
            fr.r - c
        };
        if c > 0.0 && r_minus_c > 0.0 {
            let x = root_product(r_minus_c, fr.r + c, fr.roots);
            for p in [(x - fr.m2) * fr.inv_s2, -(x + fr.m2) * fr.inv_s2] {
                if p > lo && p < hi && *n < MAX_BREAKS {
                    pts[*n] = p;
                    *n += 1;
                }
            }
        }
    }
}

/// Insertion sort (at most [`MAX_BREAKS`] points).
fn sort(pts: &mut [f64]) {
    for i in 1..pts.len() {
        let mut j = i;
        while j > 0 && pts[j - 1] > pts[j] {
            pts.swap(j - 1, j);
            j -= 1;
        }
    }
}

/// The slow, adaptive cross-check of [`probability_panels`] (same integral, same
/// coordinates, fdlibm's rational erfc instead of the table), with its diagnostics.
///
/// Within 16 s₂ of an edge x₂ = ±R the variable is u of the t-map (which removes the
/// chord's square-root branch point), elsewhere z; where both edge regions overlap
/// (R/s₂ < 16) they meet at x₂ = 0. Break points at z = ±2, ±4.5 and at G's rise.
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
    let mut out = crate::quad::Quad {
        value: 0.0,
        error: 0.0,
        evaluations: 0,
    };
    let fr = Frame::new(m1, m2, s1, s2, r);
    let Some((lo, hi)) = window(&fr, s1) else {
        return out;
    };
    let erfc = crate::erf::erfc;
    // Where the edge regions [z_bot, z_bot + E] and [z_top − E, z_top] begin and end.
    let e = CHECK_EDGE_SIGMAS;
    let (mut bot_end, mut top_start) = (lo, hi);
    if lo < fr.z_bot + e {
        bot_end = (fr.z_bot + e).min(hi);
    }
    if hi > fr.z_top - e {
        top_start = (fr.z_top - e).max(lo);
    }
    if bot_end > top_start {
        bot_end = (-fr.m2 * fr.inv_s2).clamp(lo, hi);
        top_start = bot_end;
    }
    // Region boundaries through the edge map, so that the regions meet exactly: z for
    // the middle region and u for the edge region, from one inversion.
    let (mut u_bot_end, mut u_top_start) = (0.0, 0.0);
    if bot_end > lo {
        (bot_end, _, u_bot_end) = fr.edge_point(bot_end);
    }
    if top_start < hi {
        (top_start, _, u_top_start) = fr.edge_point(top_start);
    }
    let mut all = [0.0f64; MAX_BREAKS];
    let mut n = 0;
    for p in [-4.5, -2.0, 2.0, 4.5] {
        if p > lo && p < hi {
            all[n] = p;
            n += 1;
        }
    }
    chord_breaks(&fr, s1, lo, hi, &mut all, &mut n);
    let inner = &all[..n];
    let mut add = |q: crate::quad::Quad| {
        out.value += q.value;
        out.error += q.error;
        out.evaluations += q.evaluations;
    };
    // The region [a, b] in z as break points in its variable; `ends` are the variable's
    // values at a and b.
    let region = |a: f64,
                  b: f64,
                  ends: (f64, f64),
                  map: &dyn Fn(f64) -> f64,
                  pts: &mut [f64; MAX_BREAKS + 2]| {
        let mut k = 0;
        pts[k] = ends.0;
        k += 1;
        pts[k] = ends.1;
        k += 1;
        for &p in inner {
            if p > a && p < b {
                pts[k] = map(p);
                k += 1;
            }
        }
        sort(&mut pts[..k]);
        k
    };
    let mut pts = [0.0f64; MAX_BREAKS + 2];
    let to_u = |z: f64| fr.edge_point(z).2;
    if bot_end > lo {
        let k = region(lo, bot_end, (to_u(lo), u_bot_end), &to_u, &mut pts);
        add(crate::quad::integrate(
            |u| fr.at_u(u, false, &erfc),
            &pts[..k],
            tol / 3.0,
        ));
    }
    if top_start > bot_end {
        let k = region(bot_end, top_start, (bot_end, top_start), &|z| z, &mut pts);
        add(crate::quad::integrate(
            |z| fr.at_z(z, &erfc),
            &pts[..k],
            tol / 3.0,
        ));
    }
    if hi > top_start {
        let k = region(top_start, hi, (u_top_start, to_u(hi)), &to_u, &mut pts);
        add(crate::quad::integrate(
            |u| fr.at_u(u, true, &erfc),
            &pts[..k],
            tol / 3.0,
        ));
    }
    out.value = out.value.clamp(0.0, 1.0);
    out
}

/// Gauss–Legendre rules on [−1, 1]: the positive nodes in increasing order and their
/// weights (the rules are symmetric). Computed to 50 digits by Newton's method on Pₙ in
/// decimal arithmetic (the 6- and 10-point values agree with QUADPACK's to 30 digits);
/// the test `gauss_rules_are_exact_to_degree_2n_minus_1` checks them.
#[allow(clippy::excessive_precision, clippy::unreadable_literal)] // 33 digits
mod gauss {
    /// 2-point nodes.
    pub const X2: [f64; 1] = [0.577_350_269_189_625_764_509_148_780_501_957];
    /// 2-point weights.
    pub const W2: [f64; 1] = [1.000_000_000_000_000_000_000_000_000_000_000];
    /// 4-point nodes.
    pub const X4: [f64; 2] = [
        0.339_981_043_584_856_264_802_665_759_103_245,
        0.861_136_311_594_052_575_223_946_488_892_810,
    ];
    /// 4-point weights.
    pub const W4: [f64; 2] = [
        0.652_145_154_862_546_142_626_936_050_778_001,
        0.347_854_845_137_453_857_373_063_949_221_999,
    ];
    /// 6-point nodes.
    pub const X6: [f64; 3] = [
        0.238_619_186_083_196_908_630_501_721_680_712,
        0.661_209_386_466_264_513_661_399_595_019_905,
        0.932_469_514_203_152_027_812_301_554_493_995,
    ];
    /// 6-point weights.
    pub const W6: [f64; 3] = [
        0.467_913_934_572_691_047_389_870_343_989_551,
        0.360_761_573_048_138_607_569_833_513_837_716,
        0.171_324_492_379_170_345_040_296_142_172_733,
    ];
    /// 8-point nodes.
    pub const X8: [f64; 4] = [
        0.183_434_642_495_649_804_939_476_142_360_184,
        0.525_532_409_916_328_985_817_739_049_189_246,
        0.796_666_477_413_626_739_591_553_936_475_830,
        0.960_289_856_497_536_231_683_560_868_569_473,
    ];
    /// 8-point weights.
    pub const W8: [f64; 4] = [
        0.362_683_783_378_361_982_965_150_449_277_196,
        0.313_706_645_877_887_287_337_962_201_986_601,
        0.222_381_034_453_374_470_544_355_994_426_241,
        0.101_228_536_290_376_259_152_531_354_309_962,
    ];
    /// 10-point nodes.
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
        0.219_086_362_515_982_043_995_534_934_228_163,
        0.149_451_349_150_580_593_145_776_339_657_697,
        0.066_671_344_308_688_137_593_568_809_893_332,
    ];
    /// 12-point nodes.
    pub const X12: [f64; 6] = [
        0.125_233_408_511_468_915_472_441_369_463_853,
        0.367_831_498_998_180_193_752_691_536_643_718,
        0.587_317_954_286_617_447_296_702_418_940_534,
        0.769_902_674_194_304_687_036_893_833_212_818,
        0.904_117_256_370_474_856_678_465_866_119_096,
        0.981_560_634_246_719_250_690_549_090_149_281,
    ];
    /// 12-point weights.
    pub const W12: [f64; 6] = [
        0.249_147_045_813_402_785_000_562_436_042_951,
        0.233_492_536_538_354_808_760_849_898_924_878,
        0.203_167_426_723_065_921_749_064_455_809_798,
        0.160_078_328_543_346_226_334_652_529_543_359,
        0.106_939_325_995_318_430_960_254_718_193_996,
        0.047_175_336_386_511_827_194_615_961_485_017,
    ];
    /// 14-point nodes.
    pub const X14: [f64; 7] = [
        0.108_054_948_707_343_662_066_244_650_219_835,
        0.319_112_368_927_889_760_435_671_824_168_475,
        0.515_248_636_358_154_091_965_290_718_551_189,
        0.687_292_904_811_685_470_148_019_803_019_334,
        0.827_201_315_069_764_993_189_794_742_650_395,
        0.928_434_883_663_573_517_336_391_139_377_874,
        0.986_283_808_696_812_338_841_597_266_704_053,
    ];
    /// 14-point weights.
    pub const W14: [f64; 7] = [
        0.215_263_853_463_157_790_195_876_443_316_260,
        0.205_198_463_721_295_603_965_924_065_661_218,
        0.185_538_397_477_937_813_741_716_590_125_157,
        0.157_203_167_158_193_534_569_601_938_623_842,
        0.121_518_570_687_903_184_689_414_809_072_477,
        0.080_158_087_159_760_209_805_633_277_062_854,
        0.035_119_460_331_751_863_031_832_876_138_192,
    ];
}

/// Break points are placed every `SPACING` standard deviations of both factors.
pub const SPACING: f64 = 3.0;
/// Longest panel in z that the merge of two panels may make (the `SPACING` of the
/// Gaussian factor's break points: no piece spans more than 3 of its deviations).
const MERGE_Z: f64 = 3.0;
/// A panel closer to the disc's edge than this many of its half-widths is integrated in
/// the edge map (u or t), whose branch points are then outside its pieces' ellipses.
const EDGE_HALF_WIDTHS: f64 = 3.0;
/// Longest piece in u: a longer edge panel is split in two.
const U_PANEL: f64 = 1.0;
/// Longest piece in t (across x₂ = 0, where R/s₂ < 7.5 and the map's distortion over a
/// piece is larger): a longer one is split in two.
const T_PANEL: f64 = 0.5;
/// A piece whose integral is bounded by this is skipped (at most 2·(MAX_BREAKS − 1) = 36
/// pieces: ≤ 3.6e-12).
const SKIP_BOUND: f64 = 1e-13;
/// Half-width in z of the edge regions of the adaptive cross-check.
const CHECK_EDGE_SIGMAS: f64 = 16.0;

/// The variable of a piece of the integral.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Var {
    /// z = (x₂ − m₂)/s₂.
    Z,
    /// u = 1 − t of the t-map on the side x₂ ≥ 0.
    UTop,
    /// u = 1 + t on the side x₂ ≤ 0.
    UBot,
    /// t itself (a piece across x₂ = 0).
    T,
}

/// The Gauss–Legendre rule of a piece: its number of points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Rule {
    G2,
    G4,
    G6,
    G8,
    G10,
    G12,
    G14,
}

impl Rule {
    /// Integrand evaluations.
    pub(crate) fn points(self) -> usize {
        match self {
            Rule::G2 => 2,
            Rule::G4 => 4,
            Rule::G6 => 6,
            Rule::G8 => 8,
            Rule::G10 => 10,
            Rule::G12 => 12,
            Rule::G14 => 14,
        }
    }

    /// The first rule of `table` whose limit exceeds the piece's mass bound.
    #[inline]
    fn for_mass(table: &[(f64, Rule)], mass: f64) -> Rule {
        for &(limit, rule) in table {
            if mass < limit {
                return rule;
            }
        }
        Rule::G14
    }
}

/// Rules by the mass bound B of a piece, for pieces in z, in u (one side of an edge) and
/// in t: the rule of the first entry with B below its limit. The limits are those of
/// `bounds::rule_tables_stay_below_their_derived_limits` (the smallest B whose a-priori error bound exceeds
/// 2.5e-13 + 5e-12·B among the pieces of 8000 random cases), rounded down; the crate docs
/// give the argument and `bounds::slow_every_case_meets_the_quadrature_error_bound` the
/// check.
const RULES_Z: [(f64, Rule); 6] = [
    (3e-12, Rule::G2),
    (5e-11, Rule::G4),
    (1.2e-9, Rule::G6),
    (7e-8, Rule::G8),
    (7e-4, Rule::G10),
    (f64::INFINITY, Rule::G12),
];
const RULES_U: [(f64, Rule); 7] = [
    (2.5e-12, Rule::G2),
    (2e-11, Rule::G4),
    (1.2e-9, Rule::G6),
    (1e-8, Rule::G8),
    (3e-6, Rule::G10),
    (1e-4, Rule::G12),
    (f64::INFINITY, Rule::G14),
];
const RULES_T: [(f64, Rule); 6] = [
    (3e-12, Rule::G2),
    (1e-10, Rule::G4),
    (1.2e-8, Rule::G6),
    (1.5e-6, Rule::G8),
    (1e-3, Rule::G10),
    (f64::INFINITY, Rule::G12),
];

/// ∫ₐᵇ of the integrand in `var` by `rule`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Piece {
    pub(crate) var: Var,
    pub(crate) a: f64,
    pub(crate) b: f64,
    pub(crate) rule: Rule,
    /// The bound B of its integral that chose its rule (read by the tests' error bounds).
    #[cfg_attr(not(test), allow(dead_code))]
    pub(crate) mass: f64,
}

/// At most two pieces per panel.
#[cfg(test)]
const MAX_PIECES: usize = 2 * MAX_BREAKS;

/// The pieces of [`probability_panels`]: the quadrature's whole plan, for the tests'
/// inspection of every piece.
#[cfg(test)]
pub(crate) struct Layout {
    pub(crate) frame: Frame,
    pub(crate) pieces: [Piece; MAX_PIECES],
    pub(crate) len: usize,
}

#[cfg(test)]
impl Layout {
    /// The panel layout of the crate docs, collected; `None` where the window is empty
    /// (P < 4e-12).
    pub(crate) fn new(m1: f64, m2: f64, s1: f64, s2: f64, r: f64) -> Option<Self> {
        let fr = Frame::new(m1, m2, s1, s2, r);
        let empty = Piece {
            var: Var::Z,
            a: 0.0,
            b: 0.0,
            rule: Rule::G2,
            mass: 0.0,
        };
        let mut out = Self {
            frame: fr,
            pieces: [empty; MAX_PIECES],
            len: 0,
        };
        plan(&fr, s1, &mut |p| {
            if out.len < MAX_PIECES {
                out.pieces[out.len] = p;
                out.len += 1;
            }
        })
        .then_some(out)
    }

    /// The pieces in use.
    pub(crate) fn pieces(&self) -> &[Piece] {
        &self.pieces[..self.len]
    }

    /// ∫ of one piece with the error function `erfc`.
    pub(crate) fn piece_value(&self, p: &Piece, erfc: &impl Fn(f64) -> f64) -> f64 {
        piece_value(&self.frame, p, erfc)
    }
}

/// ∫ of one piece with the error function `erfc`.
#[inline(always)]
fn piece_value(fr: &Frame, p: &Piece, erfc: &impl Fn(f64) -> f64) -> f64 {
    match p.var {
        Var::Z => rule(p, |z| fr.at_z(z, erfc)),
        Var::UTop => rule(p, |u| fr.at_u(u, true, erfc)),
        Var::UBot => rule(p, |u| fr.at_u(u, false, erfc)),
        Var::T => rule(p, |t| fr.at_t(t, erfc)),
    }
}

/// The panel layout of the crate docs: emits every piece (variable, range, rule, mass
/// bound) to `emit`; false where the window is empty (P < 4e-12).
#[inline(always)]
fn plan(fr: &Frame, s1: f64, emit: &mut impl FnMut(Piece)) -> bool {
    let Some((lo, hi)) = window(fr, s1) else {
        return false;
    };
    // Break points: the window's ends, every SPACING in z, and G's rise.
    let mut z = [0.0f64; MAX_BREAKS];
    z[0] = lo;
    z[1] = hi;
    let mut n = 2;
    for k in -2..=2 {
        let p = SPACING * f64::from(k);
        if p > lo && p < hi {
            z[n] = p;
            n += 1;
        }
    }
    chord_breaks(fr, s1, lo, hi, &mut z, &mut n);
    sort(&mut z[..n]);
    // Merge: drop an interior break point where the panels on both sides of it
    // together span at most MERGE_Z in z and SPACING·s₁ in chord length (G's rise
    // is then no steeper than the panels allow anyway). Chord spans from the gaps
    // m₁ − c (the deficit form far from the disc's scale).
    let z_centre = -fr.m2 * fr.inv_s2;
    let mut gap = [0.0f64; MAX_BREAKS];
    for i in 0..n {
        let x2 = fr.m2 + fr.s2 * z[i];
        let c = root_product(
            (fr.dm - fr.s2 * z[i]).max(0.0),
            (fr.dp + fr.s2 * z[i]).max(0.0),
            fr.roots,
        );
        gap[i] = chord_gap(fr.m1, fr.r, x2, c, fr.far);
    }
    let mut kept = 1;
    for i in 1..n - 1 {
        let (za, zb) = (z[kept - 1], z[i + 1]);
        let lowest = if za < z_centre && z_centre < zb {
            fr.m1 - fr.r
        } else {
            gap[kept - 1].min(gap[i + 1])
        };
        // gap = m₁ − c: the merged panel's chord span, or all of it where G = 1.
        let span = gap[kept - 1].max(gap[i + 1]) - lowest;
        let unit = gap[kept - 1].max(gap[i + 1]) <= -UNIT_G * s1;
        if zb - za <= MERGE_Z && (span <= SPACING * s1 || unit) {
            continue;
        }
        z[kept] = z[i];
        gap[kept] = gap[i];
        kept += 1;
    }
    z[kept] = z[n - 1];
    let n = kept + 1;
    // Panels near an edge (within EDGE_HALF_WIDTHS of their half-widths) go to the
    // edge map; their ends are re-derived from the map's coordinates.
    let mut edge = [false; MAX_BREAKS];
    let mut mapped = [false; MAX_BREAKS];
    for i in 1..n {
        let reach = EDGE_HALF_WIDTHS * 0.5 * (z[i] - z[i - 1]);
        if fr.z_top - z[i] < reach || z[i - 1] - fr.z_bot < reach {
            edge[i] = true;
            mapped[i - 1] = true;
            mapped[i] = true;
        }
    }
    let mut side = [0.0f64; MAX_BREAKS];
    let mut u = [0.0f64; MAX_BREAKS];
    for i in 0..n {
        if mapped[i] {
            (z[i], side[i], u[i]) = fr.edge_point(z[i]);
        }
    }
    let table = ErfcTable::get();
    for i in 1..n {
        let (za, zb) = (z[i - 1], z[i]);
        if zb <= za {
            continue;
        }
        if !edge[i] {
            add(fr, table, emit, Var::Z, za, zb, (za, zb), &RULES_Z);
            continue;
        }
        let (sa, sb) = (side[i - 1], side[i]);
        // u falls towards the top edge; a panel across x₂ = 0 is integrated in t.
        let (var, a, b, rules) = if sa != sb {
            (Var::T, u[i - 1] - 1.0, 1.0 - u[i], &RULES_T[..])
        } else if sa > 0.0 {
            (Var::UTop, u[i], u[i - 1], &RULES_U[..])
        } else {
            (Var::UBot, u[i - 1], u[i], &RULES_U[..])
        };
        if b - a > if var == Var::T { T_PANEL } else { U_PANEL } {
            let mid = 0.5 * (a + b);
            let zm = fr.z_of(var, mid);
            // z rises with t and with u on the bottom side, falls with u on the top.
            let (first, second) = if var == Var::UTop {
                ((zm, zb), (za, zm))
            } else {
                ((za, zm), (zm, zb))
            };
            add(fr, table, emit, var, a, mid, first, rules);
            add(fr, table, emit, var, mid, b, second, rules);
        } else {
            add(fr, table, emit, var, a, b, (za, zb), rules);
        }
    }
    true
}

/// Emits ∫ₐᵇ in `var` over the z-range `zr`, with the rule that `rules` gives its mass
/// bound, unless that bound is below [`SKIP_BOUND`].
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn add(
    fr: &Frame,
    table: &ErfcTable,
    emit: &mut impl FnMut(Piece),
    var: Var,
    a: f64,
    b: f64,
    zr: (f64, f64),
    rules: &[(f64, Rule)],
) {
    let mass = fr.mass(table, zr.0, zr.1);
    if mass > SKIP_BOUND {
        emit(Piece {
            var,
            a,
            b,
            rule: Rule::for_mass(rules, mass),
            mass,
        });
    }
}

/// The piece's rule applied to `f`.
#[inline(always)]
fn rule(p: &Piece, f: impl Fn(f64) -> f64) -> f64 {
    use gauss::*;
    match p.rule {
        Rule::G2 => gauss(&f, p.a, p.b, &X2, &W2),
        Rule::G4 => gauss(&f, p.a, p.b, &X4, &W4),
        Rule::G6 => gauss(&f, p.a, p.b, &X6, &W6),
        Rule::G8 => gauss(&f, p.a, p.b, &X8, &W8),
        Rule::G10 => gauss(&f, p.a, p.b, &X10, &W10),
        Rule::G12 => gauss(&f, p.a, p.b, &X12, &W12),
        Rule::G14 => gauss(&f, p.a, p.b, &X14, &W14),
    }
}

/// The general-case quadrature with fixed Gauss–Legendre panels (see the crate docs for
/// the layout and the error bound): (probability, integrand evaluations).
pub(crate) fn probability_panels(m1: f64, m2: f64, s1: f64, s2: f64, r: f64) -> (f64, usize) {
    let fr = Frame::new(m1, m2, s1, s2, r);
    let table = ErfcTable::get();
    let erfc = |x: f64| table.erfc(x);
    let (mut sum, mut evaluations) = (0.0, 0);
    plan(&fr, s1, &mut |p| {
        sum += piece_value(&fr, &p, &erfc);
        evaluations += p.rule.points();
    });
    (sum.clamp(0.0, 1.0), evaluations)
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
            assert!(e <= 2e-12, "d = {d}, R = {r}: {series:e} vs {panels:e}");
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

    /// The line limit to second order in s₂: P = L(m₂) + (s₂²/2)L″(m₂) + O(s₂⁴), with
    /// L(x) = P(|x₁| ≤ √(R² − x²)) smooth away from the edge (L″ by central differences).
    fn line_limit_second_order(m1: f64, m2: f64, s2: f64, r: f64) -> f64 {
        let l = |x: f64| line_probability(m1, x, 1.0, r);
        let h = 1e-4;
        let l2 = (l(m2 + h) - 2.0 * l(m2) + l(m2 - h)) / (h * h);
        l(m2) + 0.5 * s2 * s2 * l2
    }

    #[test]
    fn thin_ellipses_match_the_second_order_line_limit() {
        // σ_min/σ_max from 1e-6 to 1e-9 with m₂/s₂ from 3e5 to 9e8: the quadrature's
        // nodes are standardised z, so no digit of m₂ is lost (the old absolute nodes
        // were off by 7e-10 at 1e-8).
        let mut worst: f64 = 0.0;
        for &a in &[1e-6, 1e-7, 1e-8, 1e-9] {
            for &(m1, m2) in &[(0.0, 0.5), (0.5, 0.5), (1.2, 0.3), (0.3, 0.9), (2.0, 0.0)] {
                let want = line_limit_second_order(m1, m2, a, 1.0);
                let cov = Matrix2::new(1.0, 0.0, 0.0, a * a);
                let (got, work) =
                    collision_probability_counted(&Vector2::new(m1, m2), 1.0, &cov).unwrap();
                assert!(
                    (got - want).abs() <= 2e-12,
                    "a = {a:e}, m = ({m1}, {m2}): {got:e} vs {want:e}"
                );
                assert!(work <= 2000);
                // The same in the eigenframe, at another scale (R = 3e-7).
                let k = 3e-7;
                let p = probability_eigenframe(m1 * k, m2 * k, k, a * k, k);
                assert!((p - want).abs() <= 2e-12, "scaled: {p:e} vs {want:e}");
                worst = worst.max((got - want).abs());
            }
        }
        eprintln!("largest |thin − line limit|: {worst:e}");
    }

    #[test]
    fn thin_ellipses_at_the_disc_edge_match_the_edge_limit_and_the_adaptive_quadrature() {
        // m₂ = R − k·s₂: as s₂ → 0, c² = 2Rs₂(k − z)(1 + O(s₂)) and G(c) = 2φ(m₁)c(1 + O(c²)),
        // so P → 2φ(m₁)√(2Rs₂)·J(k), J(k) = ∫_{z<k} φ(z)√(k − z) dz = 2∫₀^∞ v²φ(k − v²) dv.
        let j = |k: f64| {
            let q = crate::quad::integrate(
                |v: f64| 2.0 * v * v * norm_pdf(k - v * v),
                &[0.0, 1.0, 2.0, 3.0, 4.0, 6.0],
                1e-18,
            );
            q.value
        };
        let mut worst: f64 = 0.0;
        for &a in &[1e-6, 1e-7, 1e-8, 1e-9] {
            for &k in &[-3.0, -1.0, 0.0, 1.0, 3.0, 6.0] {
                for &m1 in &[0.0, 0.7] {
                    let (r, m2) = (1.0, 1.0 - k * a);
                    let got = probability_eigenframe(m1, m2, 1.0, a, r);
                    let slow = quadrature_diagnostics(m1, m2, 1.0, a, r, 1e-15).0;
                    assert!(
                        (got - slow).abs() <= 1e-13,
                        "a = {a:e}, k = {k}, m₁ = {m1}: {got:e} vs adaptive {slow:e}"
                    );
                    worst = worst.max((got - slow).abs());
                    if a <= 1e-8 {
                        let limit = 2.0 * norm_pdf(m1) * (2.0 * r * a).sqrt() * j(k);
                        assert!(
                            (got - limit).abs() <= 1e-6 * limit + 1e-15,
                            "a = {a:e}, k = {k}, m₁ = {m1}: {got:e} vs edge limit {limit:e}"
                        );
                    }
                }
            }
        }
        eprintln!("largest |thin edge − adaptive|: {worst:e}");
    }

    #[test]
    fn the_edge_map_inverse_is_accurate_enough_to_only_move_break_points() {
        // Two Newton steps after the series: relative error < 1e-5 everywhere on [0, 1].
        let mut worst: f64 = 0.0;
        for i in 0..=10_000 {
            let e = (i as f64 / 10_000.0).powi(3);
            let u = invert_edge_map(e);
            assert!((0.0..=1.0).contains(&u));
            let back = 0.5 * u * u * (3.0 - u);
            if e > 0.0 {
                worst = worst.max((back - e).abs() / e);
            } else {
                assert_eq!(u, 0.0);
            }
        }
        assert!(worst < 1e-5, "relative error {worst:e}");
        // The panels on both sides of a mapped break point meet exactly: z from (side, u).
        let fr = Frame::new(0.3, 0.9, 1.0, 0.05, 1.0);
        for z in [-6.5, -2.0, 0.0, 1.7] {
            let (zm, side, u) = fr.edge_point(z);
            let var = if side > 0.0 { Var::UTop } else { Var::UBot };
            assert_eq!(zm, fr.z_of(var, u));
            assert!((zm - z).abs() < 1e-4 * (1.0 + z.abs()));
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
                e < 1e-12,
                "m = ({m1}, {m2}), s₂ = {s2}, R = {r}: {fast:e} vs {slow:e}"
            );
            worst = worst.max(e);
        }
        eprintln!("largest |panels − adaptive|: {worst:e}");
    }
}

/// The a-priori error bound of every quadrature piece (Gauss–Legendre remainder as a
/// contour integral), the random cases of the rule tables, and their tests.
#[cfg(test)]
pub(crate) mod bounds {
    use super::*;

    /// A complex number (only what the bounds need).
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct C {
        pub re: f64,
        pub im: f64,
    }

    impl C {
        pub fn new(re: f64, im: f64) -> Self {
            Self { re, im }
        }
        pub fn r(re: f64) -> Self {
            Self { re, im: 0.0 }
        }
        pub fn add(self, o: C) -> C {
            C::new(self.re + o.re, self.im + o.im)
        }
        pub fn sub(self, o: C) -> C {
            C::new(self.re - o.re, self.im - o.im)
        }
        pub fn mul(self, o: C) -> C {
            C::new(
                self.re * o.re - self.im * o.im,
                self.re * o.im + self.im * o.re,
            )
        }
        pub fn div(self, o: C) -> C {
            let d = o.re * o.re + o.im * o.im;
            C::new(
                (self.re * o.re + self.im * o.im) / d,
                (self.im * o.re - self.re * o.im) / d,
            )
        }
        pub fn scale(self, k: f64) -> C {
            C::new(self.re * k, self.im * k)
        }
        pub fn abs(self) -> f64 {
            self.re.hypot(self.im)
        }
        pub fn ln(self) -> C {
            C::new(self.abs().ln(), self.im.atan2(self.re))
        }
        /// The principal square root.
        pub fn sqrt(self) -> C {
            let m = self.abs();
            let re = (0.5 * (m + self.re)).max(0.0).sqrt();
            let im = (0.5 * (m - self.re)).max(0.0).sqrt();
            C::new(re, if self.im < 0.0 { -im } else { im })
        }
    }

    /// |φ(z)| = φ(Re z)·e^{(Im z)²/2}.
    fn phi_abs(z: C) -> f64 {
        FRAC_1_SQRT_2PI * (-0.5 * (z.re * z.re - z.im * z.im)).exp()
    }

    /// An upper bound of |G(c)| at complex c: with w = x + iy,
    /// |Φ(w) − Φ(x)| = |∫₀^y φ(x + iη) dη| ≤ φ(x)|y|e^{y²/2}.
    fn g_abs(fr: &Frame, c: C) -> f64 {
        let s1 = std::f64::consts::FRAC_1_SQRT_2 / fr.k1;
        let (x1, x2) = ((c.re - fr.m1) / s1, (-c.re - fr.m1) / s1);
        let y = (c.im / s1).abs();
        let real = norm_cdf(x1) - norm_cdf(x2);
        // φ(x)e^{y²/2} as one exponential: each factor alone may over- or underflow.
        let grow = |x: f64| FRAC_1_SQRT_2PI * (0.5 * (y * y - x * x)).exp();
        real.abs() + (grow(x1) + grow(x2)) * y
    }

    /// An upper bound of the integrand's modulus at the complex point v of `var`, with
    /// G's continuation, or with G ≡ 1 (`unit`: the piece's chords are all above
    /// m₁ + 8.5s₁, where the computed G is exactly 1).
    pub(crate) fn f_abs(fr: &Frame, var: Var, v: C, unit: bool) -> f64 {
        let g_abs = |fr: &Frame, c: C| if unit { 1.0 } else { g_abs(fr, c) };
        let (one, three) = (C::r(1.0), C::r(3.0));
        match var {
            Var::Z => {
                let s2z = v.scale(fr.s2);
                let c = C::r(fr.dm).sub(s2z).mul(C::r(fr.dp).add(s2z)).sqrt();
                phi_abs(v) * g_abs(fr, c)
            }
            Var::UTop | Var::UBot => {
                let e = v.mul(v).mul(three.sub(v)).scale(0.5);
                let w = v.mul(C::r(2.0).sub(v));
                let z = if var == Var::UTop {
                    C::r(fr.z_top).sub(e.scale(fr.r_s2))
                } else {
                    C::r(fr.z_bot).add(e.scale(fr.r_s2))
                };
                let c = w.mul(one.add(v).mul(three.sub(v)).sqrt()).scale(0.5 * fr.r);
                w.scale(1.5 * fr.r_s2).abs() * phi_abs(z) * g_abs(fr, c)
            }
            Var::T => {
                let w = one.sub(v.mul(v));
                let x2 = v.mul(three.sub(v.mul(v))).scale(0.5 * fr.r);
                let z = x2.sub(C::r(fr.m2)).scale(fr.inv_s2);
                let c = w.mul(C::r(4.0).sub(v.mul(v)).sqrt()).scale(0.5 * fr.r);
                w.scale(1.5 * fr.r_s2).abs() * phi_abs(z) * g_abs(fr, c)
            }
        }
    }

    /// The production rules' point counts.
    pub(crate) const NS: [usize; 7] = [2, 4, 6, 8, 10, 12, 14];
    const RULES: [Rule; 7] = [
        Rule::G2,
        Rule::G4,
        Rule::G6,
        Rule::G8,
        Rule::G10,
        Rule::G12,
        Rule::G14,
    ];
    const NMAX: usize = 14;

    /// The n-point rule's nodes and weights on [−1, 1].
    pub(crate) fn rule_nodes(n: usize) -> (Vec<f64>, Vec<f64>) {
        use gauss::*;
        let (x, w): (&[f64], &[f64]) = match n {
            2 => (&X2, &W2),
            4 => (&X4, &W4),
            6 => (&X6, &W6),
            8 => (&X8, &W8),
            10 => (&X10, &W10),
            12 => (&X12, &W12),
            14 => (&X14, &W14),
            _ => panic!("no {n}-point rule"),
        };
        let xs = x
            .iter()
            .rev()
            .map(|x| -x)
            .chain(x.iter().copied())
            .collect();
        let ws = w.iter().rev().chain(w.iter()).copied().collect();
        (xs, ws)
    }

    /// Kₙ(z) = 2Qₙ(z)/Pₙ(z) for n = 0..=NMAX at z ∉ [−1, 1], the kernel of the
    /// Gauss–Legendre remainder Eₙ(f) = (1/2πi)∮ Kₙ(z)f(z)dz (Gautschi & Varga 1983): Pₙ by
    /// its forward recurrence, Qₙ by Miller's backward recurrence normalised by
    /// Q₀ = ½ln((z + 1)/(z − 1)).
    pub(crate) fn kernels(z: C) -> [C; NMAX + 1] {
        let one = C::r(1.0);
        let mut p = [C::r(0.0); NMAX + 1];
        p[0] = one;
        p[1] = z;
        for k in 1..NMAX {
            p[k + 1] = z
                .mul(p[k])
                .scale((2 * k + 1) as f64)
                .sub(p[k - 1].scale(k as f64))
                .scale(1.0 / (k + 1) as f64);
        }
        // Qₙ falls like ζ^{−n}, |ζ| = |z + √(z² − 1)|: start far enough above NMAX.
        let zeta = z.add(z.mul(z).sub(one).sqrt());
        let rz = zeta.abs().max(1.0 / zeta.abs());
        let top = NMAX + ((40.0 / rz.ln().max(1e-3)) as usize).clamp(20, 40_000);
        let mut q = [C::r(0.0); NMAX + 1];
        let (mut above, mut here) = (C::r(0.0), C::r(1e-30));
        for k in (1..=top).rev() {
            let below = z
                .mul(here)
                .scale((2 * k + 1) as f64)
                .sub(above.scale((k + 1) as f64))
                .scale(1.0 / k as f64);
            above = here;
            here = below;
            if k - 1 <= NMAX {
                q[k - 1] = here;
            }
            if here.abs() > 1e100 {
                here = here.scale(1e-100);
                above = above.scale(1e-100);
                for v in q.iter_mut() {
                    *v = v.scale(1e-100);
                }
            }
        }
        let norm = z.add(one).div(z.sub(one)).ln().scale(0.5).div(q[0]);
        let mut out = [C::r(0.0); NMAX + 1];
        for n in 0..=NMAX {
            out[n] = q[n].mul(norm).scale(2.0).div(p[n]);
        }
        out
    }

    /// Samples of the contours ∂E_ρ (ρ from 1.02 by factors 1.1 to 2000) and the weights
    /// |Kₙ(s)||ds/dθ|/SAMPLES of the periodic trapezoidal rule on them.
    const SAMPLES: usize = 192;
    struct Contours {
        rho: Vec<f64>,
        pts: Vec<Vec<C>>,
        w: Vec<Vec<[f64; NS.len()]>>,
    }

    fn contours() -> &'static Contours {
        static T: std::sync::OnceLock<Contours> = std::sync::OnceLock::new();
        T.get_or_init(|| {
            let mut t = Contours {
                rho: vec![],
                pts: vec![],
                w: vec![],
            };
            let mut rho: f64 = 1.02;
            while rho < 2e3 {
                let (ax, bx) = (0.5 * (rho + 1.0 / rho), 0.5 * (rho - 1.0 / rho));
                let (mut pts, mut w) = (vec![], vec![]);
                for k in 0..SAMPLES {
                    let th = 2.0 * std::f64::consts::PI * (k as f64 + 0.5) / SAMPLES as f64;
                    let s = C::new(ax * th.cos(), bx * th.sin());
                    let ds = C::new(-ax * th.sin(), bx * th.cos()).abs();
                    let kn = kernels(s);
                    let mut row = [0.0; NS.len()];
                    for (r, &n) in row.iter_mut().zip(&NS) {
                        *r = kn[n].abs() * ds / SAMPLES as f64;
                    }
                    pts.push(s);
                    w.push(row);
                }
                t.rho.push(rho);
                t.pts.push(pts);
                t.w.push(w);
                rho *= 1.1;
            }
            t
        })
    }

    /// |Eₙ| ≤ (h/2π)∮_{∂E_ρ}|Kₙ(s)|·|f(c + hs)|·|ds| for every ellipse E_ρ (foci ±1) whose
    /// image avoids the integrand's singular points, minimised over the ρ grid, for each
    /// rule of [`NS`].
    pub(crate) fn piece_bounds(fr: &Frame, p: &Piece) -> [f64; NS.len()] {
        let t = contours();
        let (c, h) = (0.5 * (p.a + p.b), 0.5 * (p.b - p.a));
        // The chord's square-root branch points: x₂ = ±R in z, u = −1, 3 and t = ±2.
        let singular = match p.var {
            Var::Z => [fr.z_top, fr.z_bot],
            Var::UTop | Var::UBot => [-1.0, 3.0],
            Var::T => [-2.0, 2.0],
        };
        let mut rho_max = f64::INFINITY;
        for s in singular {
            if s.is_finite() {
                let q = ((s - c) / h).abs();
                if q <= 1.0 {
                    return [f64::INFINITY; NS.len()];
                }
                rho_max = rho_max.min(q + (q * q - 1.0).sqrt());
            }
        }
        let unit = unit_g(fr, p);
        let mut best = [f64::INFINITY; NS.len()];
        for j in 0..t.rho.len() {
            if t.rho[j] >= rho_max {
                break;
            }
            let mut acc = [0.0; NS.len()];
            for (s, w) in t.pts[j].iter().zip(&t.w[j]) {
                let fa = f_abs(fr, p.var, C::new(c + h * s.re, h * s.im), unit);
                for (a, w) in acc.iter_mut().zip(w) {
                    *a += w * fa;
                }
            }
            for (b, a) in best.iter_mut().zip(&acc) {
                if (h * a).is_finite() {
                    *b = b.min(h * a);
                }
            }
        }
        best
    }

    /// Whether the computed G is 1 on the whole piece: its shortest chord (at one of its
    /// ends: the chord is unimodal in x₂) is above m₁ + 8.5s₁.
    pub(crate) fn unit_g(fr: &Frame, p: &Piece) -> bool {
        let s1 = std::f64::consts::FRAC_1_SQRT_2 / fr.k1;
        [p.a, p.b].iter().all(|&v| {
            let z = fr.z_of(p.var, v);
            let x2 = fr.m2 + fr.s2 * z;
            let c = root_product(
                (fr.dm - fr.s2 * z).max(0.0),
                (fr.dp + fr.s2 * z).max(0.0),
                fr.roots,
            );
            chord_gap(fr.m1, fr.r, x2, c, fr.far) <= -UNIT_G * s1
        })
    }

    /// The bound of the rule a piece uses.
    pub(crate) fn piece_bound(fr: &Frame, p: &Piece) -> f64 {
        let k = RULES
            .iter()
            .position(|&r| r == p.rule)
            .expect("a production rule");
        piece_bounds(fr, p)[k]
    }

    /// The exact integral of a piece (adaptive Gauss–Kronrod at 1e-18, fdlibm's erfc).
    pub(crate) fn piece_exact(fr: &Frame, p: &Piece) -> f64 {
        let erfc = crate::erf::erfc;
        let f = |v: f64| match p.var {
            Var::Z => fr.at_z(v, &erfc),
            Var::UTop => fr.at_u(v, true, &erfc),
            Var::UBot => fr.at_u(v, false, &erfc),
            Var::T => fr.at_t(v, &erfc),
        };
        crate::quad::integrate(f, &[p.a, p.b], 1e-18).value
    }

    /// A random eigenframe case (m₁, m₂, s₂, R) with s₁ = 1: axis ratios 1 to 1e-9, R
    /// from 0.02 to 200 with offsets near the disc, a tenth of them on each axis, and one
    /// case in eight far from the disc's scale (R to 1e8, ‖d‖ within 8 of R).
    pub(crate) fn random_case(rng: &mut rand_chacha::ChaCha8Rng, i: usize) -> (f64, f64, f64, f64) {
        use rand::Rng;
        let s2 = match i % 4 {
            0 => 10f64.powf(-3.0 * rng.random::<f64>()),
            1 => 10f64.powf(-0.5 * rng.random::<f64>()),
            2 => 10f64.powf(-9.0 * rng.random::<f64>()),
            _ => 0.5 + 0.5 * rng.random::<f64>(),
        };
        if i % 8 == 7 {
            let r = 10f64.powf(2.0 + 6.0 * rng.random::<f64>());
            let dist = r + 16.0 * (rng.random::<f64>() - 0.5);
            let psi = std::f64::consts::FRAC_PI_2 * rng.random::<f64>();
            return (dist * psi.cos(), dist * psi.sin(), s2, r);
        }
        let r = 10f64.powf(-1.7 + 4.0 * rng.random::<f64>());
        let near = |rng: &mut rand_chacha::ChaCha8Rng| {
            if rng.random::<f64>() < 0.3 { 0.1 } else { 1.0 }
        };
        let m1 = rng.random::<f64>() * 1.2 * (r + 8.0) * near(rng);
        let m2 = rng.random::<f64>() * 1.2 * (r + 8.0 * s2) * near(rng);
        match (i / 4) % 10 {
            0 => (m1, 0.0, s2, r),
            1 => (0.0, m2, s2, r),
            _ => (m1, m2, s2, r),
        }
    }

    /// The per-piece budget the rule tables were derived for: 2.5e-13 + 5e-12·B.
    fn budget(mass: f64) -> f64 {
        2.5e-13 + 5e-12 * mass
    }

    /// The rule tables (`RULES_Z`, `RULES_U`, `RULES_T`) against their derivation: for each
    /// class and rule, the smallest mass bound B among the pieces of random cases (seed 11)
    /// whose error bound with that rule exceeds [`budget`]; every table threshold must lie
    /// below it. The tables were derived from 8000 cases and rounded down; the test runs the
    /// first 1500 of the same sequence (a smaller sample can only raise the limits), and
    /// `THAUS_DERIVE_RULES=1 cargo test -p thaus-chance --lib rule_tables -- --nocapture`
    /// runs all 8000 and prints the limits, to regenerate the tables (≈ 1 min).
    #[test]
    fn rule_tables_stay_below_their_derived_limits() {
        use rand::SeedableRng;
        let derive = std::env::var_os("THAUS_DERIVE_RULES").is_some();
        let cases = if derive { 8000 } else { 1500 };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut limit = [[f64::INFINITY; NS.len()]; 3];
        for i in 0..cases {
            let (m1, m2, s2, r) = random_case(&mut rng, i);
            let Some(l) = Layout::new(m1, m2, 1.0, s2, r) else {
                continue;
            };
            for p in l.pieces() {
                let b = piece_bounds(&l.frame, p);
                let class = match p.var {
                    Var::Z => 0,
                    Var::UTop | Var::UBot => 1,
                    Var::T => 2,
                };
                for (k, &bk) in b.iter().enumerate() {
                    if bk > budget(p.mass) {
                        limit[class][k] = limit[class][k].min(p.mass);
                    }
                }
            }
        }
        if derive {
            eprintln!("rule:  {}", NS.map(|n| format!("{n:>8}")).join(" "));
            for (class, name) in ["Z", "U", "T"].iter().enumerate() {
                eprintln!(
                    "{name}:     {}",
                    limit[class].map(|l| format!("{l:8.1e}")).join(" ")
                );
            }
        }
        let tables: [&[(f64, Rule)]; 3] = [&RULES_Z, &RULES_U, &RULES_T];
        let mut checked = 0;
        for (class, table) in tables.iter().enumerate() {
            for &(threshold, rule) in table.iter() {
                let Some(k) = NS.iter().position(|&n| n == rule.points()) else {
                    continue;
                };
                assert!(
                    threshold <= limit[class][k],
                    "class {class}, {} points: threshold {threshold:e} above the derived limit {:e}",
                    rule.points(),
                    limit[class][k]
                );
                checked += 1;
            }
        }
        assert!(checked >= 15, "only {checked} table entries checked");
    }

    #[test]
    fn gauss_rules_are_exact_to_degree_2n_minus_1() {
        for n in NS {
            let (x, w) = rule_nodes(n);
            for d in 0..2 * n as i32 {
                let got: f64 = x.iter().zip(&w).map(|(x, w)| w * x.powi(d)).sum();
                let want = if d % 2 == 0 {
                    2.0 / f64::from(d + 1)
                } else {
                    0.0
                };
                assert!(
                    (got - want).abs() < 1e-15,
                    "{n} points, x^{d}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn kernel_is_the_gauss_error_of_a_pole() {
        // f(t) = 1/(w − t): I = ln((w + 1)/(w − 1)) and Eₙ(f) = Kₙ(w) exactly.
        let one = C::r(1.0);
        for n in NS {
            let (x, wt) = rule_nodes(n);
            for w in [
                C::new(1.5, 0.3),
                C::new(0.2, 0.8),
                C::new(-3.0, 0.0),
                C::new(1.05, 0.0),
            ] {
                let mut q = C::r(0.0);
                for (x, wt) in x.iter().zip(&wt) {
                    q = q.add(one.div(w.sub(C::r(*x))).scale(*wt));
                }
                let e = w.add(one).div(w.sub(one)).ln().sub(q);
                let k = kernels(w)[n];
                assert!(
                    e.sub(k).abs() <= 1e-13 * (1.0 + k.abs()),
                    "{n} points at {w:?}: {e:?} vs {k:?}"
                );
            }
        }
    }

    /// The quadrature's error budget on 1500 random cases independent of the ones the
    /// rule tables come from (seed 12): every piece's mass bound B bounds its integral,
    /// every piece's measured error is within its a-priori bound, and each case's bounds
    /// sum to ≤ 5e-11.
    #[test]
    fn slow_every_case_meets_the_quadrature_error_bound() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
        let table = ErfcTable::get();
        let erfc = |x: f64| table.erfc(x);
        let (mut worst_sum, mut worst_ratio, mut pieces): (f64, f64, usize) = (0.0, 0.0, 0);
        for i in 0..1500 {
            let (m1, m2, s2, r) = random_case(&mut rng, i);
            let Some(l) = Layout::new(m1, m2, 1.0, s2, r) else {
                continue;
            };
            let mut sum = 0.0;
            for p in l.pieces() {
                let bound = piece_bound(&l.frame, p);
                sum += bound;
                pieces += 1;
                // The measured error on every fourth case (the adaptive reference is slow).
                if i % 4 == 0 {
                    let exact = piece_exact(&l.frame, p);
                    let err = (l.piece_value(p, &erfc) - exact).abs();
                    assert!(
                        p.mass >= exact * (1.0 - 1e-12),
                        "B {:e} < {exact:e}",
                        p.mass
                    );
                    // Rounding (and the table's 2e-15 on G) floors the measured error.
                    assert!(
                        err <= bound + 4e-15 * exact + 1e-17,
                        "case {i} ({m1}, {m2}, {s2}, {r}) {p:?}: error {err:e} > bound {bound:e}"
                    );
                    if err > 1e-15 {
                        worst_ratio = worst_ratio.max(err / bound);
                    }
                }
            }
            assert!(
                sum <= 5e-11,
                "case {i} (m = ({m1}, {m2}), s₂ = {s2}, R = {r}): bounds sum to {sum:e}"
            );
            worst_sum = worst_sum.max(sum);
        }
        eprintln!(
            "{pieces} pieces: largest per-case bound {worst_sum:e}, largest error/bound {worst_ratio:.2}"
        );
    }
}
