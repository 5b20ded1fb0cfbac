//! Collision κ: the closed-form small-object κ, the half-plane bound, the worst-bearing
//! probability on a Mahalanobis ellipse, and the exact κ by root finding (the slow
//! reference from which the table is built).
//!
//! Everything below works in the *normalised eigenframe*: Σ_C = diag(1, a²) with
//! a = σ_min/σ_max ∈ (0, 1] and the radius ρ = R/σ_max. A point of the ellipse
//! dᵀΣ_C⁻¹d = r² is d = r·(cos ψ, a sin ψ), ψ its parametric bearing (ψ = 0 on the major
//! axis); by the symmetry of the disc and of the Gaussian, ψ ∈ [0, π/2] covers all bearings.

use std::f64::consts::FRAC_PI_2;

use nalgebra::{Matrix2, Vector2};
use statrs::function::erf::erfc_inv;
use thaus_core::validate::compact;

use crate::disc::probability_eigenframe;
use crate::eigen::Eigen2;
use crate::error::{ChanceError, check_cov, check_delta, check_radius};
use crate::range::certify;

/// Φ⁻¹(1 − δ), the one-sided normal quantile of δ.
#[inline]
pub fn upper_quantile(delta: f64) -> f64 {
    std::f64::consts::SQRT_2 * erfc_inv(2.0 * delta)
}

/// The closed-form small-object κ of Du Toit and Burdick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SmallObjectKappa {
    /// κ = −2 ln(δ·√det(2πΣ_C)/(πR²)), or 0 when clamped.
    pub kappa: f64,
    /// The log argument δ·√det(2πΣ_C)/(πR²) was ≥ 1: the formula would give κ ≤ 0, which
    /// means "no constraint". It is clamped to 0, and the approximation is meaningless there.
    pub clamped: bool,
}

/// κ = −2 ln(δ·√det(2πΣ_C)/(πR²)): exact only as R → 0 (the density is then constant over
/// the disc); E8 shows it under-estimates κ once R/σ ≳ 0.5.
///
/// # Errors
/// [`ChanceError::Input`] for δ outside (0, 0.5), a radius that is not finite and
/// positive or a covariance that is not symmetric positive definite;
/// [`ChanceError::OutOfRange`] naming `radius` where κ is not finite (R/σ so large
/// that the log argument underflows).
pub fn small_object_kappa(
    delta: f64,
    radius: f64,
    cov: &Matrix2<f64>,
) -> Result<SmallObjectKappa, ChanceError> {
    check_delta(delta)?;
    check_radius(radius)?;
    check_cov(cov)?;
    let e = Eigen2::new(cov);
    let k = small_object_normalised(delta, radius / e.l1.sqrt(), (e.l2 / e.l1).sqrt());
    if !k.kappa.is_finite() {
        return Err(ChanceError::OutOfRange {
            field: "radius",
            value: compact(radius),
            reason: format!(
                "the small-object κ is not finite (R/σ_max = {})",
                compact(radius / e.l1.sqrt())
            ),
        });
    }
    Ok(k)
}

/// [`small_object_kappa`] in normalised form: √det(2πΣ) = 2π·a for Σ = diag(1, a²).
pub fn small_object_normalised(delta: f64, rho: f64, a: f64) -> SmallObjectKappa {
    let arg = delta * 2.0 * a / (rho * rho);
    if arg >= 1.0 {
        SmallObjectKappa {
            kappa: 0.0,
            clamped: true,
        }
    } else {
        SmallObjectKappa {
            kappa: -2.0 * arg.ln(),
            clamped: false,
        }
    }
}

/// The half-plane bound κ_hp = (R/σ_min + Φ⁻¹(1 − δ))², valid for every δ < 1/2.
///
/// With v = Σ_C⁻¹d/‖Σ_C⁻¹d‖ every point y = d + e of the disc has vᵀy ≤ R, so
/// P ≤ Φ((R − vᵀd)/√(vᵀΣ_Cv)) ≤ Φ(R/σ_min − √(dᵀΣ_C⁻¹d)), which is ≤ δ once dᵀΣ_C⁻¹d ≥ κ_hp.
///
/// # Errors
/// As [`KappaLookup::kappa`](crate::KappaLookup::kappa): [`ChanceError::Input`] for bad
/// arguments, [`ChanceError::OutOfRange`] outside the certified range, where the bound's
/// margin is below the rounding of R/σ_min.
pub fn half_plane_kappa(delta: f64, radius: f64, cov: &Matrix2<f64>) -> Result<f64, ChanceError> {
    check_delta(delta)?;
    check_radius(radius)?;
    check_cov(cov)?;
    certify(radius, cov)?;
    let e = Eigen2::new(cov);
    Ok((radius / e.l2.sqrt() + upper_quantile(delta)).powi(2))
}

/// The worst bearing on an ellipse and its probability.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorstBearing {
    /// The largest exact collision probability on the ellipse.
    pub probability: f64,
    /// Parametric bearing ψ ∈ [0, π/2] in the normalised eigenframe (0: major axis).
    pub psi: f64,
}

/// Exact collision probability at the point of parametric bearing ψ on the normalised
/// ellipse of Mahalanobis radius r.
#[inline]
pub fn probability_on_ellipse(r: f64, psi: f64, rho: f64, a: f64) -> f64 {
    let (s, c) = psi.sin_cos();
    probability_eigenframe(r * c, a * r * s, 1.0, a, rho)
}

/// Maximises ψ ↦ [`probability_on_ellipse`] over ψ ∈ [0, π/2].
///
/// A uniform scan of `n_uniform` + 1 bearings is joined by bearings clustered
/// geometrically towards both axes, from 0.2/r up (the probability peak around an axis
/// can be as narrow as 1/r in ψ when the ellipse is long); the two best local maxima of
/// the scan are refined by golden-section search between their neighbours.
pub fn worst_bearing_normalised(r: f64, rho: f64, a: f64, n_uniform: usize) -> WorstBearing {
    if a >= 1.0 - 1e-13 || r == 0.0 {
        return WorstBearing {
            probability: probability_on_ellipse(r, 0.0, rho, a),
            psi: 0.0,
        };
    }
    let mut psi = [0.0f64; 512];
    let mut n = 0;
    let n_uniform = n_uniform.clamp(4, 400);
    let step = FRAC_PI_2 / n_uniform as f64;
    for i in 0..=n_uniform {
        psi[n] = step * i as f64;
        n += 1;
    }
    let mut eps = 0.2 / r.max(1.0);
    while eps < step && n + 2 <= psi.len() {
        psi[n] = eps;
        psi[n + 1] = FRAC_PI_2 - eps;
        n += 2;
        eps *= 1.7;
    }
    let psi = &mut psi[..n];
    psi.sort_by(|x, y| x.total_cmp(y));
    let mut p = [0.0f64; 512];
    for i in 0..n {
        p[i] = probability_on_ellipse(r, psi[i], rho, a);
    }
    // The two best local maxima of the scan.
    let mut best = [usize::MAX; 2];
    for i in 0..n {
        let left = i == 0 || p[i] >= p[i - 1];
        let right = i + 1 == n || p[i] >= p[i + 1];
        if left && right {
            if best[0] == usize::MAX || p[i] > p[best[0]] {
                best[1] = best[0];
                best[0] = i;
            } else if best[1] == usize::MAX || p[i] > p[best[1]] {
                best[1] = i;
            }
        }
    }
    let mut out = WorstBearing {
        probability: p[best[0]],
        psi: psi[best[0]],
    };
    for &i in best.iter().filter(|&&i| i != usize::MAX) {
        let lo = if i == 0 { psi[0] } else { psi[i - 1] };
        let hi = if i + 1 == n { psi[n - 1] } else { psi[i + 1] };
        let (x, v) = golden_max(|s| probability_on_ellipse(r, s, rho, a), lo, hi, 40);
        if v > out.probability {
            out = WorstBearing {
                probability: v,
                psi: x,
            };
        }
    }
    out
}

/// Golden-section maximisation of f on [lo, hi]; also tries both ends.
fn golden_max(f: impl Fn(f64) -> f64, lo: f64, hi: f64, iters: usize) -> (f64, f64) {
    const G: f64 = 0.618_033_988_749_894_8;
    let (mut a, mut b) = (lo, hi);
    let mut c = b - G * (b - a);
    let mut d = a + G * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..iters {
        if fc >= fd {
            b = d;
            d = c;
            fd = fc;
            c = b - G * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + G * (b - a);
            fd = f(d);
        }
    }
    let mut best = if fc >= fd { (c, fc) } else { (d, fd) };
    for x in [lo, hi] {
        let v = f(x);
        if v > best.1 {
            best = (x, v);
        }
    }
    best
}

/// The worst-bearing exact collision probability on the ellipse dᵀΣ_C⁻¹d = κ, and the
/// offset d where it is reached (in the world frame).
///
/// # Errors
/// [`ChanceError::Input`] for a κ that is not finite and ≥ 0, a radius that is not finite
/// and positive or a covariance that is not symmetric positive definite.
pub fn worst_bearing(
    kappa: f64,
    radius: f64,
    cov: &Matrix2<f64>,
) -> Result<(f64, Vector2<f64>), ChanceError> {
    thaus_core::validate::non_negative("kappa", kappa)?;
    check_radius(radius)?;
    check_cov(cov)?;
    let e = Eigen2::new(cov);
    let (s1, s2) = (e.l1.sqrt(), e.l2.sqrt());
    let r = kappa.sqrt();
    let w = worst_bearing_normalised(r, radius / s1, s2 / s1, 96);
    let (s, c) = w.psi.sin_cos();
    let d = e.v1 * (r * c * s1) + e.v2() * (r * s * s2);
    Ok((w.probability, d))
}

/// The exact κ: the smallest κ with worst-bearing probability ≤ δ on the ellipse
/// dᵀΣ_C⁻¹d = κ (slow: a root search over worst-bearing maximisations).
///
/// # Errors
/// As [`KappaLookup::kappa`](crate::KappaLookup::kappa): [`ChanceError::Input`] for bad
/// arguments, [`ChanceError::OutOfRange`] outside the certified range.
pub fn exact_kappa(delta: f64, radius: f64, cov: &Matrix2<f64>) -> Result<f64, ChanceError> {
    check_delta(delta)?;
    check_radius(radius)?;
    check_cov(cov)?;
    certify(radius, cov)?;
    let e = Eigen2::new(cov);
    Ok(exact_radius_normalised(delta, radius / e.l1.sqrt(), (e.l2 / e.l1).sqrt()).powi(2))
}

/// √κ of [`exact_kappa`] in normalised form: the smallest Mahalanobis radius r ≥ 0 whose
/// worst-bearing probability is ≤ δ.
///
/// Along every ray from the disc's centre the probability is non-increasing (Anderson's
/// theorem: the disc is symmetric and convex, the Gaussian centred), so the
/// worst-bearing probability is non-increasing in r and the root is bracketed by r = 0
/// and the half-plane radius R/σ_min + Φ⁻¹(1 − δ). The search alternates two steps:
/// (1) the root along one bearing ψ (Illinois method on ln P − ln δ′, δ′ = δ(1 − 1e-10), bracket closed to
/// 1e-12 relative, keeping the end with P ≤ δ); (2) a dense scan of all bearings at that
/// root ([`worst_bearing_normalised`] with 240 uniform bearings). If the scan finds a
/// bearing with P > δ, the root lies further out: the search continues from there along
/// the new worst bearing. It starts on the minor axis (ψ = π/2), which is the worst
/// bearing in most of the table. The returned r has a scanned worst-bearing
/// probability ≤ δ, so every error of the root finder is on the conservative side.
pub fn exact_radius_normalised(delta: f64, rho: f64, a: f64) -> f64 {
    // The rays aim a hair below δ, so that the scan's own rounding (1e-13 relative)
    // cannot send the search round in circles.
    let ld = delta.ln() + (-1e-10f64).ln_1p();
    let h = |r: f64, psi: f64| probability_on_ellipse(r, psi, rho, a).max(1e-300).ln() - ld;
    if probability_on_ellipse(0.0, 0.0, rho, a) <= delta {
        return 0.0;
    }
    let r_hp = rho / a + upper_quantile(delta);
    let mut lo = 0.0;
    let mut psi = FRAC_PI_2;
    for _ in 0..100 {
        let r = ray_root(&|r| h(r, psi), lo, r_hp);
        let w = worst_bearing_normalised(r, rho, a, 240);
        if w.probability <= delta {
            return r;
        }
        lo = r;
        psi = w.psi;
    }
    // Not reached in practice; the half-plane radius is always safe.
    r_hp
}

/// The root of the non-increasing `h` in [lo, hi] (h(lo) > 0 ≥ h(hi) expected), returning
/// a point with h ≤ 0 within 1e-12 relative of the root.
fn ray_root(h: &dyn Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    let mut hlo = h(lo);
    if hlo <= 0.0 {
        return lo;
    }
    let mut hhi = h(hi);
    // Only rounding can put the half-plane radius inside the root; step out, by 1 % and
    // then doubling, so that the loop ends (at the latest where hi overflows and P = 0).
    for i in 0..2200 {
        if hhi <= 0.0 || hi.is_nan() {
            break;
        }
        lo = hi;
        hlo = hhi;
        hi = if i < 10 {
            hi * 1.01 + 0.01
        } else {
            hi * 2.0 + 1.0
        };
        hhi = h(hi);
    }
    let mut side = 0i8;
    for _ in 0..200 {
        if hi - lo <= 1e-12 * (1.0 + hi) {
            break;
        }
        let mut x = hi - hhi * (hi - lo) / (hhi - hlo);
        if !(x > lo && x < hi) || side.abs() > 3 {
            x = 0.5 * (lo + hi);
            side = 0;
        }
        let hx = h(x);
        if hx > 0.0 {
            lo = x;
            hlo = hx;
            if side < 0 {
                hhi *= 0.5;
            }
            side = if side < 0 { side - 1 } else { -1 };
        } else {
            hi = x;
            hhi = hx;
            if hx > -1e-12 {
                break;
            }
            if side > 0 {
                hlo *= 0.5;
            }
            side = if side > 0 { side + 1 } else { 1 };
        }
    }
    hi
}
