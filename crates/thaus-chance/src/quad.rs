//! Adaptive Gauss–Kronrod quadrature (G10/K21) on a fixed-size interval stack.
//!
//! The stack lives on the call frame, so an evaluation allocates nothing. The error
//! estimate of an interval is |K21 − G10|: it bounds the error of the 10-point Gauss rule,
//! and for an integrand analytic in a neighbourhood of the interval the 21-point Kronrod
//! value that is returned is far more accurate than that (its error decays like the
//! square of the Gauss rule's error in practice), so the sum of the estimates is a
//! pessimistic bound of the returned value's error.

/// Kronrod abscissae on [−1, 1] (positive half; the last is the centre). QUADPACK `qk21`.
#[allow(clippy::excessive_precision)] // QUADPACK's published digits, kept verbatim.
const XGK: [f64; 11] = [
    0.995_657_163_025_808_080_735_527_280_689_003,
    0.973_906_528_517_171_720_077_964_012_084_452,
    0.930_157_491_355_708_226_001_207_180_059_508,
    0.865_063_366_688_984_510_732_096_688_423_493,
    0.780_817_726_586_416_897_063_717_578_345_042,
    0.679_409_568_299_024_406_234_327_365_114_874,
    0.562_757_134_668_604_683_339_000_099_272_694,
    0.433_395_394_129_247_190_799_265_943_165_784,
    0.294_392_862_701_460_198_131_126_603_103_866,
    0.148_874_338_981_631_210_884_826_001_129_720,
    0.0,
];
/// Kronrod weights matching [`XGK`].
#[allow(clippy::excessive_precision)] // QUADPACK's published digits, kept verbatim.
const WGK: [f64; 11] = [
    0.011_694_638_867_371_874_278_064_396_062_192,
    0.032_558_162_307_964_727_478_818_972_459_390,
    0.054_755_896_574_351_996_031_381_300_244_580,
    0.075_039_674_810_919_952_767_043_140_916_190,
    0.093_125_454_583_697_605_535_065_465_083_366,
    0.109_387_158_802_297_641_899_210_590_325_805,
    0.123_491_976_262_065_851_077_600_174_255_425,
    0.134_709_217_311_473_325_928_054_001_771_707,
    0.142_775_938_577_060_080_797_094_273_138_717,
    0.147_739_104_901_338_491_374_841_515_972_068,
    0.149_445_554_002_916_905_664_936_468_389_821,
];
/// Gauss weights for the odd-indexed Kronrod abscissae `XGK[1], XGK[3], …, XGK[9]`.
#[allow(clippy::excessive_precision)] // QUADPACK's published digits, kept verbatim.
const WG: [f64; 5] = [
    0.066_671_344_308_688_137_593_568_809_893_332,
    0.149_451_349_150_580_593_145_776_339_657_697,
    0.219_086_362_515_982_043_995_534_934_889_506,
    0.269_266_719_309_996_355_091_226_921_569_469,
    0.295_524_224_714_752_870_173_892_994_651_338,
];

/// Most intervals kept on the stack; beyond this the best estimate is returned.
pub(crate) const MAX_INTERVALS: usize = 128;

/// One K21 panel: (Kronrod value, |Kronrod − Gauss|).
#[inline]
fn k21(f: &mut impl FnMut(f64) -> f64, a: f64, b: f64) -> (f64, f64) {
    let c = 0.5 * (a + b);
    let h = 0.5 * (b - a);
    let fc = f(c);
    let mut k = WGK[10] * fc;
    let mut g = 0.0;
    for j in 0..10 {
        let dx = h * XGK[j];
        let s = f(c - dx) + f(c + dx);
        k += WGK[j] * s;
        if j % 2 == 1 {
            g += WG[j / 2] * s;
        }
    }
    (k * h, ((k - g) * h).abs())
}

/// Result of [`integrate`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct Quad {
    /// The integral (sum of the Kronrod values).
    pub value: f64,
    /// Sum of the per-interval error estimates.
    pub error: f64,
    /// Integrand evaluations used.
    pub evaluations: usize,
}

/// ∫ f over [pts[0], pts[last]], starting from the panels between consecutive `pts`
/// (which must localise any feature narrower than a panel: a K21 panel that misses a
/// narrow peak entirely reports a small estimate, as every sampling rule would)
/// and bisecting the panel with the largest estimate until the total estimate is ≤ `tol`
/// or [`MAX_INTERVALS`] panels are in use.
pub(crate) fn integrate(mut f: impl FnMut(f64) -> f64, pts: &[f64], tol: f64) -> Quad {
    let mut lo = [0.0; MAX_INTERVALS];
    let mut hi = [0.0; MAX_INTERVALS];
    let mut val = [0.0; MAX_INTERVALS];
    let mut err = [0.0; MAX_INTERVALS];
    let mut n = 0;
    let mut evaluations = 0;
    for w in pts.windows(2) {
        if w[1] > w[0] && n < MAX_INTERVALS {
            let (v, e) = k21(&mut f, w[0], w[1]);
            lo[n] = w[0];
            hi[n] = w[1];
            val[n] = v;
            err[n] = e;
            n += 1;
            evaluations += 21;
        }
    }
    if n == 0 {
        return Quad {
            value: 0.0,
            error: 0.0,
            evaluations,
        };
    }
    loop {
        let total: f64 = err[..n].iter().sum();
        if total <= tol || n == MAX_INTERVALS {
            let value = val[..n].iter().sum();
            return Quad {
                value,
                error: total,
                evaluations,
            };
        }
        let mut worst = 0;
        for i in 1..n {
            if err[i] > err[worst] {
                worst = i;
            }
        }
        let (a0, b0) = (lo[worst], hi[worst]);
        let m = 0.5 * (a0 + b0);
        if m <= a0 || m >= b0 {
            // The interval cannot be split further in floating point.
            let value = val[..n].iter().sum();
            return Quad {
                value,
                error: total,
                evaluations,
            };
        }
        let (v1, e1) = k21(&mut f, a0, m);
        let (v2, e2) = k21(&mut f, m, b0);
        evaluations += 42;
        lo[worst] = a0;
        hi[worst] = m;
        val[worst] = v1;
        err[worst] = e1;
        lo[n] = m;
        hi[n] = b0;
        val[n] = v2;
        err[n] = e2;
        n += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use thaus_core::testing::assert_close;

    #[test]
    fn kronrod_is_exact_for_degree_31_and_gauss_for_19() {
        // ∫₋₁¹ x³⁰ = 2/31; the Gauss–Kronrod pair integrates it exactly (K21 to degree 31).
        let (k, _) = k21(&mut |x: f64| x.powi(30), -1.0, 1.0);
        assert_close(2.0 / 31.0, k, 1e-14, 0.0);
        // The Gauss part alone is exact to degree 19, so |K − G| vanishes for x¹⁸.
        let (k, e) = k21(&mut |x: f64| x.powi(18), -1.0, 1.0);
        assert_close(2.0 / 19.0, k, 1e-14, 0.0);
        assert!(e < 1e-15, "estimate {e}");
    }

    #[test]
    fn adaptive_resolves_a_narrow_peak_between_break_points() {
        // As in the collision integral, break points at the peak ± 2 widths localise it.
        let s = 1e-3;
        let pts = [0.0, 0.3 - 2.0 * s, 0.3 + 2.0 * s, 1.0];
        let q = integrate(|x: f64| (-0.5 * ((x - 0.3) / s).powi(2)).exp(), &pts, 1e-14);
        assert_close((2.0 * std::f64::consts::PI).sqrt() * s, q.value, 1e-12, 0.0);
        assert!(q.error <= 1e-14);
    }
}
