//! The exact probability that a 2-D Gaussian falls in a disc.
//!
//! P(‖d + e‖ ≤ R) with e ~ 𝒩(0, Σ_C): the isotropic case in closed form (the noncentral
//! χ² distribution with two degrees of freedom, 1 − Q₁ of Marcum), the general case as a
//! one-dimensional integral in the eigenframe of Σ_C. See the crate documentation for
//! the derivation and the error bound.

use crate::erf::erfc;
use nalgebra::{Matrix2, Vector2};
use statrs::function::gamma::{gamma_lr, ln_gamma};

use crate::{ChanceError, check_cov, check_radius};

/// Half-width of the integration windows in standard deviations. The mass of a standard
/// normal beyond it is Φ(−7) = 1.28e-12, so truncating three such tails costs < 4e-12.
pub const WINDOW_SIGMAS: f64 = 7.0;

/// Inside |x₂| ≤ EDGE·R the chord half-length √(R² − x₂²) is smooth enough to integrate in x₂.
const EDGE: f64 = 0.9;

/// Target of the summed Gauss–Kronrod error estimates.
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
    #[inline]
    pub fn new(m: &Matrix2<f64>) -> Self {
        let (a, b, c) = (m[(0, 0)], 0.5 * (m[(0, 1)] + m[(1, 0)]), m[(1, 1)]);
        let mean = 0.5 * (a + c);
        // sqrt rather than hypot: covariance entries are far from overflow, and it is faster.
        let h = (0.25 * (a - c) * (a - c) + b * b).sqrt();
        let l1 = mean + h;
        // λ₂ = det/λ₁ avoids the cancellation of mean − h for thin ellipses.
        let det = a * c - b * b;
        let l2 = if l1 > 0.0 { det / l1 } else { mean - h };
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

/// P(‖x‖ ≤ R) for x ~ 𝒩((m₁, m₂), diag(s₁², s₂²)), s₁ ≥ s₂ > 0: the eigenframe form of
/// [`collision_probability`]. The signs of m₁, m₂ do not matter (the disc is symmetric).
pub fn probability_eigenframe(m1: f64, m2: f64, s1: f64, s2: f64, r: f64) -> f64 {
    let (m1, m2) = (m1.abs(), m2.abs());
    if s1 - s2 <= 1e-13 * s1 {
        // Isotropic to rounding: the closed form is exact and independent of the bearing.
        let s = 0.5 * (s1 + s2);
        return probability_isotropic(m1.hypot(m2), r, s);
    }
    probability_quadrature(m1, m2, s1, s2, r).value
}

/// The isotropic closed form: P(‖d + e‖ ≤ R) for e ~ 𝒩(0, σ²I) and ‖d‖ = `dist`, i.e. the
/// distribution function of the noncentral χ² with two degrees of freedom,
/// P(χ'²₂(λ) ≤ R²/σ²) with λ = ‖d‖²/σ², which equals 1 − Q₁(‖d‖/σ, R/σ).
///
/// Summed as Σⱼ Pois(j; u)·P(Pois(v) ≥ j + 1), u = ‖d‖²/2σ², v = R²/2σ², from the mode of
/// Pois(u) outward with both recurrences, until the Poisson weights fall below 1e-20.
pub fn probability_isotropic(dist: f64, r: f64, sigma: f64) -> f64 {
    let u = 0.5 * (dist / sigma).powi(2);
    let v = 0.5 * (r / sigma).powi(2);
    if u == 0.0 {
        return -(-v).exp_m1();
    }
    let j0 = u.floor();
    // log Pois(j0; u) and log Pois(j0; v).
    let lp0 = j0 * u.ln() - u - ln_gamma(j0 + 1.0);
    let lq0 = j0 * v.ln() - v - ln_gamma(j0 + 1.0);
    let p0 = lp0.exp();
    let q0 = lq0.exp();
    // P(Pois(v) ≥ j0 + 1) = P(Gamma(j0 + 1, 1) ≤ v), the regularised lower gamma.
    let s0 = gamma_lr(j0 + 1.0, v);
    const TINY: f64 = 1e-20;
    let mut sum = p0 * s0;
    // Upward: j0 + 1, j0 + 2, …
    let (mut p, mut q, mut s, mut j) = (p0, q0, s0, j0);
    loop {
        j += 1.0;
        p *= u / j;
        q *= v / j;
        s = (s - q).max(0.0);
        sum += p * s;
        if p < TINY || s == 0.0 {
            break;
        }
    }
    // Downward: j0 − 1, …, 0.
    let (mut p, mut q, mut s, mut j) = (p0, q0, s0, j0);
    while j > 0.0 {
        s = (s + q).min(1.0);
        q *= j / v;
        p *= j / u;
        j -= 1.0;
        sum += p * s;
        if p < TINY {
            break;
        }
    }
    sum.clamp(0.0, 1.0)
}

/// The quadrature behind [`probability_eigenframe`], with its diagnostics.
///
/// With x₂ = R·t(3 − t²)/2 along the minor axis (chord c(t) = R(1 − t²)√(4 − t²)/2),
/// P = ∫ (3R(1 − t²)/2s₂) φ((x₂(t) − m₂)/s₂) · G(c(t)) dt,
/// G(c) = Φ((c − m₁)/s₁) − Φ((−c − m₁)/s₁), over the window where the Gaussian factor
/// and G are not below Φ(−7); break points at m₂ ± 2s₂ and m₂ ± 4.5s₂; x₂ itself as the
/// variable where |x₂| ≤ 0.9R on the whole window, else x₂ = R·t(3 − t²)/2.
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

/// The general-case quadrature at tolerance `tol` (of the summed Gauss–Kronrod
/// estimates), for studies of its accuracy: (value, summed estimate, evaluations).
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
}
