//! The isotropic case in closed form: the noncentral χ² distribution with two degrees of
//! freedom, 1 − Q₁ of Marcum, summed as a Poisson mixture.

use statrs::function::gamma::{checked_gamma_lr, checked_gamma_ur, ln_gamma};

use super::lengths::normalise;
use super::limits::certain;
use super::panels::probability_panels;

/// Above this u = ‖d‖²/2σ² or v = R²/2σ² (ratios above 10) the isotropic case goes to
/// the quadrature: the series needs O(√u) terms, and its log-Poisson weights
/// j·ln v − v − ln Γ(j + 1) lose ~1e-16·v·ln v to cancellation, a relative error common
/// to the increments of P(Pois(v) ≥ j + 1) (at u, v ≈ 70 measured 6e-14 against
/// 40-digit values, against ≤ 1e-15 of the quadrature; at 50, 4e-14).
const SERIES_MAX: f64 = 50.0;

/// Cap on the terms of each direction of the isotropic series. At u ≤ [`SERIES_MAX`]
/// the weights fall below 1e-20 within 9.6√u + 60 < 130 terms of the mode.
pub(super) const SERIES_TERMS: usize = 1000;

/// The isotropic closed form: P(‖d + e‖ ≤ R) for e ~ 𝒩(0, σ²I) and ‖d‖ = `dist`, i.e. the
/// distribution function of the noncentral χ² with two degrees of freedom,
/// P(χ'²₂(λ) ≤ R²/σ²) with λ = ‖d‖²/σ², which equals 1 − Q₁(‖d‖/σ, R/σ).
///
/// Summed as Σⱼ Pois(j; u)·P(Pois(v) ≥ j + 1), u = ‖d‖²/2σ², v = R²/2σ², from the mode of
/// Pois(u) outward with both recurrences, until the Poisson weights fall below 1e-20,
/// while u, v ≤ 50 (‖d‖/σ, R/σ ≤ 10; at most about a hundred terms). Beyond, 0 or 1 where
/// a Gaussian tail bound puts P within 1e-300 of it (|‖d‖ − R| ≥ 38σ or R²/2σ² < 1e-300),
/// else the eigenframe quadrature with s₁ = s₂ = σ (a few hundred evaluations). Never
/// panics: σ = 0 is the point mass, NaN or negative arguments give NaN.
pub fn probability_isotropic(dist: f64, r: f64, sigma: f64) -> f64 {
    probability_isotropic_counted(dist, r, sigma).0
}

/// [`probability_isotropic`] and its work (series terms or integrand evaluations).
pub(super) fn probability_isotropic_counted(dist: f64, r: f64, sigma: f64) -> (f64, usize) {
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
///
/// Two details keep it within 4e-14 of the exact value (measured against 40-digit mpmath
/// on 300 random cases; before them 1.5e-13):
/// * the Poisson weights come from one exp(log Pois(j₀; u)), whose log loses
///   ~1e-16·u·ln u, a relative error common to every weight: the sum is divided by the
///   sum of the weights it used, which cancels it;
/// * where v > u (P ≳ ½) the complement Σⱼ Pois(j; u)·P(Pois(v) ≤ j) is summed, small
///   where the weights are large, and P is 1 minus it: the direct sum of terms near 1
///   collected rounding of 1.5e-13 at R/σ = 20.
fn isotropic_series(u: f64, v: f64) -> Option<(f64, usize)> {
    if u == 0.0 {
        return Some((-(-v).exp_m1(), 1));
    }
    if v == 0.0 {
        return Some((0.0, 1));
    }
    let complement = v > u;
    let j0 = u.floor();
    // log Pois(j0; u) and log Pois(j0; v).
    let lp0 = j0 * u.ln() - u - ln_gamma(j0 + 1.0);
    let lq0 = j0 * v.ln() - v - ln_gamma(j0 + 1.0);
    let p0 = lp0.exp();
    let q0 = lq0.exp();
    // s_j = P(Pois(v) ≥ j + 1) = P(Gamma(j + 1, 1) ≤ v), the regularised lower gamma, or
    // in the complement 1 − s_j = P(Pois(v) ≤ j), the regularised upper gamma. Up one
    // step s loses Pois(j + 1; v) and the complement gains it; down one step the reverse.
    let s0 = if complement {
        checked_gamma_ur(j0 + 1.0, v).ok()?
    } else {
        checked_gamma_lr(j0 + 1.0, v).ok()?
    };
    let sign = if complement { 1.0 } else { -1.0 };
    const TINY: f64 = 1e-20;
    let mut sum = p0 * s0;
    let mut weights = p0;
    let mut terms = 1;
    // Upward: j0 + 1, j0 + 2, … until the weights are negligible (all of them, as they
    // normalise the sum, even where s is already 0).
    let (mut p, mut q, mut s, mut j) = (p0, q0, s0, j0);
    for _ in 0..SERIES_TERMS {
        j += 1.0;
        p *= u / j;
        q *= v / j;
        s = (s + sign * q).clamp(0.0, 1.0);
        sum += p * s;
        weights += p;
        terms += 1;
        if p < TINY {
            break;
        }
    }
    // Downward: j0 − 1, …, 0 (j0 ≤ 50 steps at most).
    let (mut p, mut q, mut s, mut j) = (p0, q0, s0, j0);
    while j > 0.0 {
        s = (s - sign * q).clamp(0.0, 1.0);
        q *= j / v;
        p *= j / u;
        j -= 1.0;
        sum += p * s;
        weights += p;
        terms += 1;
        if p < TINY {
            break;
        }
    }
    let sum = sum / weights;
    Some((
        if complement { 1.0 - sum } else { sum }.clamp(0.0, 1.0),
        terms,
    ))
}
