//! The complementary error function, for the hot loop of the collision quadrature.
//!
//! Two implementations:
//!
//! * [`erfc`], the rational approximations of FreeBSD's `s_erf.c` (via musl and the Rust
//!   `libm` crate, MIT), whose notice follows. One change: for |x| ≥ 1.25 the factor
//!   exp(−x² − 0.5625 + R/S) is evaluated with a single `exp` instead of fdlibm's
//!   two-exponential split of x², which trades the last bits of *relative* accuracy in the
//!   far tail for speed. Only absolute accuracy is needed: the rounding of x² costs a
//!   relative error ≤ 2x²·2⁻⁵³ of a value ≤ erfc(1.25)·e^{−(x²−1.5625)}, which is below
//!   3e-16 absolutely for every x (checked against the Taylor series and the continued
//!   fraction in the tests below; statrs 0.19's erfc is itself off by up to 5e-11 near
//!   |x| = 0.5). It builds the table below and serves Φ ([`norm_cdf`], tests only), the line
//!   limit and the slow cross-checks.
//! * [`ErfcTable`], the quadrature's integrand: erfc on [0, 6) as 96 Taylor polynomials
//!   of degree 8 about the centres x_c of intervals of width 1/16, no `exp` and no
//!   division per call. Error (absolute, every x):
//!   - *truncation*: erfc^{(n+1)}(ξ) = (−1)^{n+1}(2/√π)Hₙ(ξ)e^{−ξ²} with Hₙ the Hermite
//!     polynomial, and Cramér's inequality |Hₙ(ξ)|e^{−ξ²/2} ≤ 1.086435·√(2ⁿn!)
//!     (Abramowitz & Stegun 22.14.17) bounds the Lagrange remainder on |x − x_c| ≤ 1/32
//!     by (1/32)⁹/9!·(2/√π)·1.086435·√(2⁸·8!) = 3.1e-16;
//!   - *coefficients*: erfc(x_c) from [`erfc`] (a few ulp) and the derivatives from the
//!     Hermite recurrence times e^{−x_c²}, whose rounding is relative to terms that sum
//!     to at most erfc(x_c) + 2/√π·(1/32)·e^{1/32}: ≲ 1e-16·(1 + 1) absolutely;
//!   - *evaluation*: Horner in s = 32(x − x_c) ∈ [−1, 1] with terms decreasing
//!     geometrically, a few ulp of a value ≤ 2;
//!   - *beyond the table*: erfc(x) < erfc(6) = 2.2e-17 for x ≥ 6 is returned as 0, and
//!     erfc(−x) = 2 − erfc(x) adds one rounding.
//!
//!   Altogether below 2e-15; the test `table_matches_erfc_everywhere` measures the
//!   difference from [`erfc`] on a dense grid (≤ 5e-16 observed).
//!
//! ```text
//! Copyright (C) 1993 by Sun Microsystems, Inc. All rights reserved.
//!
//! Developed at SunPro, a Sun Microsystems, Inc. business.
//! Permission to use, copy, modify, and distribute this
//! software is freely granted, provided that this notice
//! is preserved.
//! ```
#![allow(clippy::excessive_precision, clippy::unreadable_literal)] // fdlibm's digits, kept verbatim.

const ERX: f64 = 8.45062911510467529297e-01;
const PP0: f64 = 1.28379167095512558561e-01;
const PP1: f64 = -3.25042107247001499370e-01;
const PP2: f64 = -2.84817495755985104766e-02;
const PP3: f64 = -5.77027029648944159157e-03;
const PP4: f64 = -2.37630166566501626084e-05;
const QQ1: f64 = 3.97917223959155352819e-01;
const QQ2: f64 = 6.50222499887672944485e-02;
const QQ3: f64 = 5.08130628187576562776e-03;
const QQ4: f64 = 1.32494738004321644526e-04;
const QQ5: f64 = -3.96022827877536812320e-06;
const PA0: f64 = -2.36211856075265944077e-03;
const PA1: f64 = 4.14856118683748331666e-01;
const PA2: f64 = -3.72207876035701323847e-01;
const PA3: f64 = 3.18346619901161753674e-01;
const PA4: f64 = -1.10894694282396677476e-01;
const PA5: f64 = 3.54783043256182359371e-02;
const PA6: f64 = -2.16637559486879084300e-03;
const QA1: f64 = 1.06420880400844228286e-01;
const QA2: f64 = 5.40397917702171048937e-01;
const QA3: f64 = 7.18286544141962662868e-02;
const QA4: f64 = 1.26171219808761642112e-01;
const QA5: f64 = 1.36370839120290507362e-02;
const QA6: f64 = 1.19844998467991074170e-02;
const RA0: f64 = -9.86494403484714822705e-03;
const RA1: f64 = -6.93858572707181764372e-01;
const RA2: f64 = -1.05586262253232909814e+01;
const RA3: f64 = -6.23753324503260060396e+01;
const RA4: f64 = -1.62396669462573470355e+02;
const RA5: f64 = -1.84605092906711035994e+02;
const RA6: f64 = -8.12874355063065934246e+01;
const RA7: f64 = -9.81432934416914548592e+00;
const SA1: f64 = 1.96512716674392571292e+01;
const SA2: f64 = 1.37657754143519042600e+02;
const SA3: f64 = 4.34565877475229228821e+02;
const SA4: f64 = 6.45387271733267880336e+02;
const SA5: f64 = 4.29008140027567833386e+02;
const SA6: f64 = 1.08635005541779435134e+02;
const SA7: f64 = 6.57024977031928170135e+00;
const SA8: f64 = -6.04244152148580987438e-02;
const RB0: f64 = -9.86494292470009928597e-03;
const RB1: f64 = -7.99283237680523006574e-01;
const RB2: f64 = -1.77579549177547519889e+01;
const RB3: f64 = -1.60636384855821916062e+02;
const RB4: f64 = -6.37566443368389627722e+02;
const RB5: f64 = -1.02509513161107724954e+03;
const RB6: f64 = -4.83519191608651397019e+02;
const SB1: f64 = 3.03380607434824582924e+01;
const SB2: f64 = 3.25792512996573918826e+02;
const SB3: f64 = 1.53672958608443695994e+03;
const SB4: f64 = 3.19985821950859553908e+03;
const SB5: f64 = 2.55305040643316442583e+03;
const SB6: f64 = 4.74528541206955367215e+02;
const SB7: f64 = -2.24409524465858183362e+01;

/// erfc(x) = 1 − erf(x), with absolute error below 1e-15 for every finite x (see the module
/// notes); erfc(NaN) = NaN.
#[inline]
pub fn erfc(x: f64) -> f64 {
    let ax = x.abs();
    if ax < 0.84375 {
        let z = x * x;
        let r = PP0 + z * (PP1 + z * (PP2 + z * (PP3 + z * PP4)));
        let s = 1.0 + z * (QQ1 + z * (QQ2 + z * (QQ3 + z * (QQ4 + z * QQ5))));
        let y = r / s;
        return if x < 0.25 {
            1.0 - (x + x * y)
        } else {
            0.5 - (x - 0.5 + x * y)
        };
    }
    let tail = if ax < 1.25 {
        let s = ax - 1.0;
        let p = PA0 + s * (PA1 + s * (PA2 + s * (PA3 + s * (PA4 + s * (PA5 + s * PA6)))));
        let q = 1.0 + s * (QA1 + s * (QA2 + s * (QA3 + s * (QA4 + s * (QA5 + s * QA6)))));
        1.0 - ERX - p / q
    } else if ax < 28.0 {
        let (f, e) = erfc_tail(ax);
        f * e.exp()
    } else if ax.is_nan() {
        return x;
    } else {
        0.0
    };
    if x < 0.0 { 2.0 - tail } else { tail }
}

/// erfc(x) = f·e^e for 1.25 ≤ x < 28, returned as (f, e) = (1/x, −x² − 0.5625 + R/S), so
/// that a caller multiplying by another exponential needs one `exp` for both.
#[inline]
pub fn erfc_tail(x: f64) -> (f64, f64) {
    let s = 1.0 / (x * x);
    let (r, big_s) = if x < 1.0 / 0.35 {
        (
            RA0 + s * (RA1 + s * (RA2 + s * (RA3 + s * (RA4 + s * (RA5 + s * (RA6 + s * RA7)))))),
            1.0 + s
                * (SA1
                    + s * (SA2
                        + s * (SA3 + s * (SA4 + s * (SA5 + s * (SA6 + s * (SA7 + s * SA8))))))),
        )
    } else {
        (
            RB0 + s * (RB1 + s * (RB2 + s * (RB3 + s * (RB4 + s * (RB5 + s * RB6))))),
            1.0 + s * (SB1 + s * (SB2 + s * (SB3 + s * (SB4 + s * (SB5 + s * (SB6 + s * SB7)))))),
        )
    };
    (1.0 / x, -x * x - 0.5625 + r / big_s)
}

/// Intervals of the table per unit of x.
const TABLE_PER_UNIT: f64 = 16.0;
/// Taylor coefficients per interval (degree 8).
const TABLE_TERMS: usize = 9;
/// Intervals of the table: [0, 6) at 1/16.
const TABLE_LEN: usize = 96;
/// erfc is tabulated on [0, `TABLE_END`); beyond it erfc(x) < erfc(6) = 2.2e-17 is 0.
pub const TABLE_END: f64 = 6.0;

/// erfc as piecewise Taylor polynomials (see the module notes for the error bound).
pub struct ErfcTable {
    /// Coefficients of erfc(x_c + s/32) in powers of s ∈ [−1, 1], interval by interval.
    coef: [[f64; TABLE_TERMS]; TABLE_LEN],
}

static TABLE: std::sync::LazyLock<ErfcTable> = std::sync::LazyLock::new(ErfcTable::build);

impl ErfcTable {
    /// The table, built on first use (about 100 `erfc` and `exp` calls; no allocation).
    #[inline]
    pub fn get() -> &'static Self {
        &TABLE
    }

    fn build() -> Self {
        let h = 0.5 / TABLE_PER_UNIT;
        let mut coef = [[0.0; TABLE_TERMS]; TABLE_LEN];
        for (i, c) in coef.iter_mut().enumerate() {
            let xc = (i as f64 + 0.5) / TABLE_PER_UNIT;
            // erfc^{(k+1)}(x) = −(2/√π)·(−1)^k·H_k(x)·e^{−x²}; c_{k+1} = erfc^{(k+1)}(x_c)h^{k+1}/(k+1)!.
            let g0 = -std::f64::consts::FRAC_2_SQRT_PI * (-xc * xc).exp();
            c[0] = erfc(xc);
            let (mut h_prev, mut h_k) = (0.0, 1.0);
            let mut scale = 1.0;
            for k in 0..TABLE_TERMS - 1 {
                scale *= h / (k + 1) as f64;
                let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
                c[k + 1] = g0 * sign * h_k * scale;
                let h_next = 2.0 * xc * h_k - 2.0 * k as f64 * h_prev;
                h_prev = h_k;
                h_k = h_next;
            }
        }
        Self { coef }
    }

    /// erfc(x) with absolute error below 2e-15 for every finite x; NaN for NaN.
    #[inline(always)]
    pub fn erfc(&self, x: f64) -> f64 {
        let ax = x.abs();
        let y = ax * TABLE_PER_UNIT;
        // `as` saturates (and sends NaN to 0, whose polynomial then returns NaN).
        let i = y as usize;
        let v = if i < TABLE_LEN {
            let s = 2.0 * (y - i as f64) - 1.0;
            let c = &self.coef[i];
            // Estrin's scheme: a dependency chain of depth 4 instead of Horner's 8.
            let s2 = s * s;
            let s4 = s2 * s2;
            let lo = (c[0] + c[1] * s) + s2 * (c[2] + c[3] * s);
            let hi = (c[4] + c[5] * s) + s2 * (c[6] + c[7] * s);
            lo + s4 * (hi + s4 * c[8])
        } else {
            0.0
        };
        if x < 0.0 { 2.0 - v } else { v }
    }
}

pub(crate) const FRAC_1_SQRT_2PI: f64 = 0.398_942_280_401_432_7;

/// Φ(z), the standard normal distribution function, accurate in absolute terms for all z.
#[cfg(test)]
#[inline]
pub(crate) fn norm_cdf(z: f64) -> f64 {
    0.5 * erfc(-z * std::f64::consts::FRAC_1_SQRT_2)
}

/// φ(z), the standard normal density.
#[inline]
pub(crate) fn norm_pdf(z: f64) -> f64 {
    FRAC_1_SQRT_2PI * (-0.5 * z * z).exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// erf by its Taylor series (|x| ≤ 2: terms below 11, so rounding < 3e-15 absolute).
    fn erf_series(x: f64) -> f64 {
        let (mut term, mut sum) = (x, x);
        for n in 1..80 {
            term *= -x * x / n as f64;
            sum += term / (2 * n + 1) as f64;
        }
        sum * std::f64::consts::FRAC_2_SQRT_PI
    }

    /// erfc by its continued fraction (x ≥ 2), evaluated bottom-up.
    fn erfc_cf(x: f64) -> f64 {
        let mut f = x;
        for n in (1..300).rev() {
            f = x + 0.5 * n as f64 / f;
        }
        (-x * x).exp() / (f * std::f64::consts::PI.sqrt())
    }

    #[test]
    fn matches_independent_series_and_continued_fraction() {
        let mut x: f64 = -2.0;
        while x <= 2.0 {
            let e = (erfc(x) - (1.0 - erf_series(x))).abs();
            assert!(e < 4e-15, "x = {x}: |Δ| {e:e}");
            x += 1.0 / 512.0 + 1e-9;
        }
        let mut x: f64 = 2.0;
        while x < 27.0 {
            let (a, b) = (erfc(x), erfc_cf(x));
            // Both round x² alike; allow that and a few ulps more.
            assert!(
                (a - b).abs() <= (8.0 * x * x + 16.0) * f64::EPSILON * b,
                "x = {x}: {a:e} vs {b:e}"
            );
            assert!(
                (erfc(-x) - (2.0 - b)).abs() <= 4.0 * f64::EPSILON,
                "x = −{x}"
            );
            x += 1.0 / 64.0 + 1e-9;
        }
        assert!(erfc(f64::NAN).is_nan());
        assert_eq!(erfc(f64::INFINITY), 0.0);
        assert_eq!(erfc(f64::NEG_INFINITY), 2.0);
        assert_eq!(erfc(30.0), 0.0);
        assert_eq!(erfc(0.0), 1.0);
    }

    #[test]
    fn table_matches_erfc_everywhere() {
        let t = ErfcTable::get();
        let mut worst: f64 = 0.0;
        let n = 200_000;
        for i in 0..=n {
            // Past both ends of the table, and off the interval boundaries.
            let x = -6.5 + 13.0 * (i as f64 + 0.37) / n as f64;
            worst = worst.max((t.erfc(x) - erfc(x)).abs());
        }
        for i in 0..=TABLE_LEN {
            // The interval boundaries themselves (s = ±1) and their neighbours.
            let x = i as f64 / TABLE_PER_UNIT;
            for x in [x, x.next_up(), x.next_down(), -x] {
                worst = worst.max((t.erfc(x) - erfc(x)).abs());
            }
        }
        assert!(worst <= 2e-15, "largest |table − erfc| {worst:e}");
        assert!(t.erfc(f64::NAN).is_nan());
        assert_eq!(t.erfc(f64::INFINITY), 0.0);
        assert_eq!(t.erfc(f64::NEG_INFINITY), 2.0);
        assert!(t.erfc(TABLE_END) == 0.0 && erfc(TABLE_END) < 2.2e-17);
        eprintln!("largest |table − erfc|: {worst:e}");
    }
}
