//! The exact collision probability against the independent reference values of
//! `data/reference.csv` of this crate (`cargo xtask chance-reference`) and against Monte Carlo.

use nalgebra::{Matrix2, Vector2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use thaus_chance::disc::probability_isotropic;
use thaus_chance::{ChanceError, collision_probability};

const REFERENCE: &str = include_str!("../data/reference.csv");

fn reference() -> Vec<[f64; 7]> {
    REFERENCE
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("sxx"))
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|s| s.parse().expect("a number")).collect();
            v.try_into().expect("seven columns")
        })
        .collect()
}

#[test]
fn matches_reference_values_to_1e_13() {
    let rows = reference();
    assert!(rows.len() >= 400);
    let mut worst: f64 = 0.0;
    for [sxx, sxy, syy, dx, dy, r, p] in rows {
        let got =
            collision_probability(&Vector2::new(dx, dy), r, &Matrix2::new(sxx, sxy, sxy, syy))
                .unwrap();
        let err = (got - p).abs();
        assert!(
            err <= 1e-13,
            "Σ = [{sxx}, {sxy}; {sxy}, {syy}], d = ({dx}, {dy}), R = {r}: {got:e} vs {p:e}"
        );
        worst = worst.max(err);
    }
    eprintln!("largest |error| against the reference: {worst:e}");
}

#[test]
fn isotropic_closed_form_matches_reference_values() {
    let mut n = 0;
    for [sxx, sxy, syy, dx, dy, r, p] in reference() {
        if (sxx - syy).abs() < 1e-12 * sxx && sxy.abs() < 1e-12 * sxx {
            let got = probability_isotropic(dx.hypot(dy), r, sxx.sqrt());
            assert!(
                (got - p).abs() <= 1e-10,
                "σ² = {sxx}, |d| = {}, R = {r}: {got:e} vs {p:e}",
                dx.hypot(dy)
            );
            n += 1;
        }
    }
    assert!(n >= 20, "only {n} isotropic rows");
}

#[test]
fn agrees_with_monte_carlo() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let n = 200_000;
    for (d, r, cov) in [
        (
            Vector2::new(1.0, 0.5),
            1.0,
            Matrix2::new(0.5, 0.2, 0.2, 0.3),
        ),
        (
            Vector2::new(0.0, 2.0),
            1.0,
            Matrix2::new(1.0, 0.0, 0.0, 0.04),
        ),
        (
            Vector2::new(-2.5, 1.0),
            2.0,
            Matrix2::new(0.2, -0.1, -0.1, 0.9),
        ),
    ] {
        let l = cov.cholesky().unwrap().l();
        let hits = (0..n)
            .filter(|_| {
                let z = Vector2::new(
                    StandardNormal.sample(&mut rng),
                    StandardNormal.sample(&mut rng),
                );
                (d + l * z).norm() <= r
            })
            .count();
        let freq = hits as f64 / n as f64;
        let p = collision_probability(&d, r, &cov).unwrap();
        // 5 binomial standard deviations: a false alarm once in 1.7 million runs.
        let sd = (p * (1.0 - p) / n as f64).sqrt();
        assert!(
            (freq - p).abs() <= 5.0 * sd,
            "d = {d:?}: Monte Carlo {freq} vs exact {p} (σ {sd:e})"
        );
    }
}

#[test]
fn bad_input_is_a_typed_error() {
    let i = Matrix2::identity();
    let d = Vector2::new(1.0, 0.0);
    let msg = |e: ChanceError| e.to_string();
    assert!(msg(collision_probability(&d, 0.0, &i).unwrap_err()).contains("radius = 0"));
    assert!(msg(collision_probability(&d, f64::NAN, &i).unwrap_err()).contains("radius = NaN"));
    assert!(
        msg(collision_probability(&Vector2::new(f64::NAN, 0.0), 1.0, &i).unwrap_err())
            .contains("offset.x")
    );
    let not_pd = Matrix2::new(1.0, 2.0, 2.0, 1.0);
    assert!(matches!(
        collision_probability(&d, 1.0, &not_pd),
        Err(ChanceError::Input(_))
    ));
    assert!(msg(collision_probability(&d, 1.0, &not_pd).unwrap_err()).contains("cov"));
    let asym = Matrix2::new(1.0, 0.2, 0.3, 1.0);
    assert!(collision_probability(&d, 1.0, &asym).is_err());
    let nan = Matrix2::new(1.0, f64::NAN, f64::NAN, 1.0);
    assert!(collision_probability(&d, 1.0, &nan).is_err());
    for delta in [0.0, 0.5, -0.1, f64::NAN] {
        let e = thaus_chance::small_object_kappa(delta, 1.0, &i).unwrap_err();
        assert!(msg(e).contains("delta"));
        assert!(
            thaus_chance::KappaTable::builtin()
                .unwrap()
                .kappa(delta, 1.0, &i)
                .is_err()
        );
        assert!(thaus_chance::half_plane_kappa(delta, 1.0, &i).is_err());
    }
    assert!(thaus_chance::exact_kappa(0.01, -1.0, &i).is_err());
    assert!(thaus_chance::worst_bearing(-1.0, 1.0, &i).is_err());
}
