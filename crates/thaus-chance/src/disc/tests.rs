//! Tests of the collision probability against closed forms, limits and the adaptive
//! cross-check.

use super::adaptive::*;
use super::frame::*;
use super::isotropic::*;
use super::limits::*;
use super::panels::*;
use super::*;
use crate::erf::{norm_cdf, norm_pdf};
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
        let (p, work) = collision_probability_counted(&Vector2::new(0.0, 0.5), 1.0, &cov).unwrap();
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
                let slow = probability_quadrature_tol(m1, m2, 1.0, a, r, 1e-15).value;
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
        let slow = probability_quadrature_tol(m1, m2, 1.0, s2, r, 1e-14).value;
        let (fast, _) = probability_panels(m1, m2, 1.0, s2, r);
        let e = (fast - slow).abs();
        assert!(
            e < 1e-12,
            "m = ({m1}, {m2}), s₂ = {s2}, R = {r}: {fast:e} vs {slow:e}"
        );
        worst = worst.max(e);
    }
    eprintln!("largest |panels − adaptive|: {worst:e}");
}
