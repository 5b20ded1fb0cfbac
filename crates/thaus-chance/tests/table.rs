//! The κ table: conservative on the boundary of its ellipse at every bearing, tight at
//! the worst bearing, honest outside its grid, refusing what it cannot certify, and E8's
//! failure of the small-object κ.

use std::f64::consts::PI;

use nalgebra::{Matrix2, Vector2};
use proptest::prelude::*;
use thaus_chance::kappa::{
    exact_radius_normalised, probability_on_ellipse, worst_bearing_normalised,
};
use thaus_chance::{
    ChanceError, KappaSource, KappaTable, MAX_RADIUS_RATIO, collision_probability,
    half_plane_kappa, small_object_kappa, worst_bearing,
};

/// Σ_C with major standard deviation `s1`, axis ratio `a`, rotated by `rot`.
fn cov(s1: f64, a: f64, rot: f64) -> Matrix2<f64> {
    let (s, c) = rot.sin_cos();
    let q = Matrix2::new(c, -s, s, c);
    q * Matrix2::new(s1 * s1, 0.0, 0.0, (a * s1).powi(2)) * q.transpose()
}

/// The point of bearing `t` on the ellipse dᵀΣ⁻¹d = κ.
fn on_ellipse(cov: &Matrix2<f64>, kappa: f64, t: f64) -> Vector2<f64> {
    cov.cholesky().unwrap().l() * Vector2::new(t.cos(), t.sin()) * kappa.sqrt()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn conservative_on_the_ellipse_at_every_bearing(
        ld in -4.0f64..(0.2f64).log10(), lrho in (0.05f64).log10()..(50f64).log10(),
        la in -2.0f64..0.0, ls in -1.0f64..1.0, rot in 0.0..PI, t in 0.0..2.0 * PI,
    ) {
        let (delta, s1, a) = (10f64.powf(ld), 10f64.powf(ls), 10f64.powf(la));
        let r = 10f64.powf(lrho) * s1;
        let c = cov(s1, a, rot);
        let k = KappaTable::builtin().unwrap().kappa(delta, r, &c).unwrap();
        let p = collision_probability(&on_ellipse(&c, k.kappa, t), r, &c).unwrap();
        prop_assert!(p <= delta * (1.0 + 1e-6), "P = {p:e} > δ = {delta:e} (κ = {}, {:?})", k.kappa, k.source);
    }

    /// Monotone everywhere, the κ = 0 region and the grid's edges included: κ is
    /// non-increasing in δ, non-decreasing in R/σ_max and non-increasing in the axis ratio
    /// (the interpolated node values are monotone and the weights are multilinear).
    #[test]
    fn monotone_in_delta_radius_and_axis_ratio(
        ld in -4.2f64..-0.35, lrho in -1.5f64..1.9, la in -2.1f64..0.0,
        fd in 1.0f64..2.0, fr in 1.0f64..1.5, fa in 1.0f64..1.5,
    ) {
        let t = KappaTable::builtin().unwrap();
        let (delta, rho, a) = (10f64.powf(ld), 10f64.powf(lrho), 10f64.powf(la));
        let k = |d: f64, r: f64, a: f64| t.kappa(d, r, &cov(1.0, a.min(1.0), 0.3)).unwrap().kappa;
        let base = k(delta, rho, a);
        prop_assert!(k((delta * fd).min(0.49), rho, a) <= base * (1.0 + 1e-12) + 1e-12);
        prop_assert!(k(delta, rho * fr, a) >= base * (1.0 - 1e-12) - 1e-12);
        prop_assert!(k(delta, rho, a * fa) <= base * (1.0 + 1e-12) + 1e-12);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// Every query of the certified range, in the grid or outside it: δ from 10⁻⁸ to 0.49,
    /// R/σ_min from 10⁻³ to just below 10⁶ (so R/σ_max from 10⁻⁷), axis ratios from 10⁻⁴ to
    /// 1, any scale and rotation. The exact probability on κ's ellipse is at most δ, up to
    /// the probability's own error, at a random bearing and at the worst one.
    #[test]
    fn conservative_on_the_whole_certified_range(
        ld in -8.0f64..(0.49f64).log10(), lq in -3.0f64..5.99, la in -4.0f64..0.0,
        ls in -3.0f64..3.0, rot in 0.0..PI, t in 0.0..2.0 * PI,
    ) {
        let (delta, s1, a) = (10f64.powf(ld), 10f64.powf(ls), 10f64.powf(la));
        let r = 10f64.powf(lq) * a * s1;
        let c = cov(s1, a, rot);
        let k = KappaTable::builtin().unwrap().kappa(delta, r, &c).unwrap();
        prop_assert!(k.kappa.is_finite() && k.source != KappaSource::Uncertified);
        let tol = delta * (1.0 + 1e-6) + 1e-12;
        let p = collision_probability(&on_ellipse(&c, k.kappa, t), r, &c).unwrap();
        prop_assert!(p <= tol, "P = {p:e} > δ = {delta:e} (κ = {}, {:?})", k.kappa, k.source);
        let (w, _) = worst_bearing(k.kappa, r, &c).unwrap();
        prop_assert!(w <= tol, "worst P = {w:e} > δ = {delta:e} (κ = {}, {:?})", k.kappa, k.source);
    }

    /// Every κ function, at any magnitude from 10⁻³⁰⁰ to 10³⁰⁰: a finite κ ≥ 0 or a typed
    /// error, never an infinite or NaN κ; and the worst bearing at a κ it returns is a
    /// probability.
    #[test]
    fn extreme_magnitudes_in_the_kappa_functions_give_finite_values_or_typed_errors(
        lr in -300.0f64..300.0, e1 in -150.0f64..150.0, e2 in -150.0f64..150.0,
        rot in 0.0..PI, delta in 1e-6f64..0.49,
    ) {
        let r = 10f64.powf(lr);
        let (l1, l2) = (10f64.powf(2.0 * e1), 10f64.powf(2.0 * e2));
        let (s, c) = rot.sin_cos();
        let cov = Matrix2::new(
            c * c * l1 + s * s * l2,
            c * s * (l1 - l2),
            c * s * (l1 - l2),
            s * s * l1 + c * c * l2,
        );
        let table = KappaTable::builtin().unwrap();
        for k in [
            small_object_kappa(delta, r, &cov).map(|k| k.kappa),
            half_plane_kappa(delta, r, &cov),
            table.kappa(delta, r, &cov).map(|k| k.kappa),
        ] {
            match k {
                Ok(k) => {
                    prop_assert!(k.is_finite() && k >= 0.0, "κ = {k}");
                    match worst_bearing(k, r, &cov) {
                        Ok((p, _)) => prop_assert!((0.0..=1.0).contains(&p)),
                        Err(ChanceError::Input(_)) => {}
                        Err(e) => prop_assert!(false, "unexpected error {e}"),
                    }
                }
                Err(ChanceError::Input(_) | ChanceError::OutOfRange { .. }) => {}
                Err(e) => prop_assert!(false, "unexpected error {e}"),
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// Tight wherever the exact κ is positive (the probability at zero separation above δ).
    #[test]
    fn tight_at_the_worst_bearing(
        ld in -4.0f64..(0.2f64).log10(), lrho in (0.05f64).log10()..(50f64).log10(), la in -2.0f64..0.0,
    ) {
        let (delta, rho, a) = (10f64.powf(ld), 10f64.powf(lrho), 10f64.powf(la));
        prop_assume!(probability_on_ellipse(0.0, 0.0, rho, a) > delta);
        let k = KappaTable::builtin().unwrap().at_delta(delta).unwrap().kappa_normalised(rho, a, rho / a);
        let w = worst_bearing_normalised(k.kappa.sqrt(), rho, a, 96);
        prop_assert!(w.probability >= 0.9 * delta, "ratio {} at δ {delta}, ρ {rho}, a {a}", w.probability / delta);
        prop_assert!(w.probability <= delta * (1.0 + 1e-6));
    }
}

#[test]
fn nodes_reproduce_the_exact_solve() {
    let t = KappaTable::builtin().unwrap();
    let g = *t.grid();
    for (i, j, k) in [
        (0, 0, 0),
        (16, 12, 8),
        (28, 25, 16),
        (8, 20, 3),
        (24, 5, 12),
    ] {
        let exact = exact_radius_normalised(g.delta.node(i), g.rho.node(j), g.ratio.node(k));
        let (stored, _) = t.node(i, j, k);
        assert!(
            stored >= exact && stored - exact <= 2e-9 * (1.0 + exact),
            "node ({i},{j},{k}): {stored} vs {exact}"
        );
    }
}

#[test]
fn small_object_kappa_is_not_conservative_where_e8_says() {
    // Spec E8: isotropic, δ = 0.01, R/σ = 1: κ_small = 7.82, exact 9.19, P(κ_small) = 0.0175.
    let i = Matrix2::identity();
    let small = small_object_kappa(0.01, 1.0, &i).unwrap();
    assert!((small.kappa - 7.82).abs() < 0.005 && !small.clamped);
    let exact = thaus_chance::exact_kappa(0.01, 1.0, &i).unwrap();
    assert!((exact - 9.19).abs() < 0.005, "exact κ {exact}");
    let p = collision_probability(&Vector2::new(small.kappa.sqrt(), 0.0), 1.0, &i).unwrap();
    assert!((p - 0.0175).abs() < 5e-5, "P at κ_small = {p}");
    let table = KappaTable::builtin().unwrap().kappa(0.01, 1.0, &i).unwrap();
    assert!(
        table.kappa >= exact && table.kappa <= exact * 1.01,
        "table κ {}",
        table.kappa
    );
    // For a small object it is nearly exact.
    let small = small_object_kappa(1e-4, 0.05, &i).unwrap();
    let exact = thaus_chance::exact_kappa(1e-4, 0.05, &i).unwrap();
    assert!((small.kappa - exact).abs() < 0.01 * exact);
    // And it clamps when its log argument reaches 1.
    assert!(small_object_kappa(0.3, 1.0, &(i * 100.0)).unwrap().clamped);
}

#[test]
fn outside_the_grid_is_conservative_and_says_so() {
    let t = KappaTable::builtin().unwrap();
    let cases = [
        (5e-5, 1.0, cov(1.0, 0.5, 0.2), KappaSource::HalfPlane), // δ below the grid
        (0.4, 1.0, cov(1.0, 0.5, 0.2), KappaSource::TableEdge),  // δ above it
        (0.01, 0.02, cov(1.0, 0.5, 0.2), KappaSource::TableEdge), // R/σ_max below it
        (0.01, 80.0, cov(1.0, 0.5, 0.2), KappaSource::HalfPlane), // R/σ_max above it
        (0.01, 1.0, cov(1.0, 0.005, 0.2), KappaSource::HalfPlane), // axis ratio below 0.01
    ];
    for (delta, r, c, source) in cases {
        let k = t.kappa(delta, r, &c).unwrap();
        assert!(!k.in_grid);
        assert_eq!(k.source, source, "δ {delta}, R {r}");
        let (p, _) = thaus_chance::worst_bearing(k.kappa, r, &c).unwrap();
        assert!(p <= delta * (1.0 + 1e-6), "δ {delta}, R {r}: P {p}");
    }
    assert!(t.kappa(0.01, 1.0, &Matrix2::identity()).unwrap().in_grid);
}

#[test]
fn table_round_trips_through_text() {
    let t = KappaTable::builtin().unwrap();
    let back = KappaTable::from_text(&t.to_text()).unwrap();
    assert_eq!(t.max_difference(&back), Some((0.0, 0.0)));
    assert!(KappaTable::from_text("axis,delta,-4,0.25,15\n").is_err());
    assert!(KappaTable::from_text(&t.to_text().replace("\n0,0,0,", "\n0,0,0,x")).is_err());
}

/// Outside the certified range the half-plane bound, the only candidate there, is not
/// conservative in floating point, so the validated functions refuse the query with the
/// range in the message, and the hot-loop look-up returns the flagged κ = ∞.
#[test]
fn outside_the_certified_range_is_refused_and_says_why() {
    let t = KappaTable::builtin().unwrap();
    let i = Matrix2::identity();
    // Issue 18: R/σ = 10¹⁷. The raw bound (R/σ + Φ⁻¹(1 − δ))² rounds to (R/σ)², whose
    // ellipse passes through the disc's edge: P = ½ there, not ≤ δ.
    let raw = (1e17f64 + 2.326).powi(2);
    let (p, _) = worst_bearing(raw, 1e17, &i).unwrap();
    assert!(p > 0.4, "P = {p}");
    for r in [1e17, 1e300, 2.0 * MAX_RADIUS_RATIO] {
        let e = t.kappa(0.01, r, &i).unwrap_err();
        let ChanceError::OutOfRange { field, .. } = &e else {
            panic!("{e}");
        };
        assert_eq!(*field, "radius");
        let msg = e.to_string();
        assert!(msg.starts_with("radius = "), "{msg}");
        assert!(
            msg.contains("R/σ_min ≤ 1e6") && msg.contains("σ_min/σ_max ≥ 1e-4"),
            "{msg}"
        );
        assert!(!msg.contains("inf") && msg.len() < 200, "{msg}");
        assert!(matches!(
            half_plane_kappa(0.01, r, &i),
            Err(ChanceError::OutOfRange {
                field: "radius",
                ..
            })
        ));
        assert!(matches!(
            thaus_chance::exact_kappa(0.01, r, &i),
            Err(ChanceError::OutOfRange {
                field: "radius",
                ..
            })
        ));
        let k = t.at_delta(0.01).unwrap().kappa_unchecked(r, &i);
        assert_eq!(k.kappa, f64::INFINITY);
        assert_eq!(k.source, KappaSource::Uncertified);
        assert!(!k.in_grid);
    }
    // 1e300 is printed compactly, not as 301 digits.
    let msg = t.kappa(0.01, 1e300, &i).unwrap_err().to_string();
    assert!(msg.starts_with("radius = 1e300: R/σ_min = 1e300"), "{msg}");
    // An axis ratio below 10⁻⁴ names the covariance.
    let thin = cov(1.0, 1e-5, 0.7);
    assert!(matches!(
        t.kappa(0.01, 1.0, &thin),
        Err(ChanceError::OutOfRange { field: "cov", .. })
    ));
    // Just inside the range, the half-plane bound is returned and is conservative.
    let r = 0.99 * MAX_RADIUS_RATIO;
    let k = t.kappa(0.01, r, &i).unwrap();
    assert_eq!(k.source, KappaSource::HalfPlane);
    let (p, _) = worst_bearing(k.kappa, r, &i).unwrap();
    assert!(p <= 0.01, "P = {p}");
    // The small-object κ, never certified, is still never infinite.
    assert!(matches!(
        small_object_kappa(0.01, 1e300, &i),
        Err(ChanceError::OutOfRange {
            field: "radius",
            ..
        })
    ));
}
