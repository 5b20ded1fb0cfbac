//! Process-noise sampling: seeded, reproducible, and with the covariance W.

use nalgebra::{Matrix6, Vector6};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use thaus_dynamics::coupled::{CoupledModel, State};

const DRAWS: usize = 20_000;
/// Per-entry two-sided z threshold. For a Gaussian, the sample second moment
/// ŝᵢⱼ = (1/n)Σωᵢωⱼ (the mean is known to be zero) is unbiased with variance
/// (WᵢᵢWⱼⱼ + Wᵢⱼ²)/n and, at n = 20 000, very nearly normal. P(|z| > 5) = 5.7e-7, so by
/// the union bound over the 21 distinct entries a correct sampler fails this check with
/// probability below 1.2e-5 (the false-alarm rate of each covariance test).
const Z_MAX: f64 = 5.0;

fn sample_moment(model: &CoupledModel, seed: u64) -> Matrix6<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut s = Matrix6::zeros();
    for _ in 0..DRAWS {
        let w = model.sample_process_noise(&mut rng);
        s += w * w.transpose();
    }
    s / DRAWS as f64
}

/// The largest |z| over the distinct entries of ŝ against the covariance `w`; entries
/// whose variance is zero must match to rounding.
fn max_z(s: &Matrix6<f64>, w: &Matrix6<f64>) -> f64 {
    let mut worst: f64 = 0.0;
    for i in 0..6 {
        for j in i..6 {
            let var = (w[(i, i)] * w[(j, j)] + w[(i, j)] * w[(i, j)]) / DRAWS as f64;
            let err = (s[(i, j)] - w[(i, j)]).abs();
            if var > 0.0 {
                worst = worst.max(err / var.sqrt());
            } else {
                assert!(
                    err < 1e-15 * w.amax(),
                    "entry ({i}, {j}) should vanish: {err:e}"
                );
            }
        }
    }
    worst
}

#[test]
fn sampling_is_seeded_and_reproducible() {
    let model = CoupledModel::reference();
    let draw = |seed| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..5)
            .map(|_| model.sample_process_noise(&mut rng))
            .collect::<Vec<State>>()
    };
    assert_eq!(draw(7), draw(7));
    assert_ne!(draw(7), draw(8));
    let run = |seed| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut x = State::zeros();
        for _ in 0..50 {
            x = model.step_noisy(&x, &nalgebra::Vector3::new(10.0, 0.0, 1.0), &mut rng);
        }
        x
    };
    assert_eq!(run(3), run(3));
}

#[test]
fn sample_covariance_matches_reference_w() {
    let model = CoupledModel::reference();
    let w = *model.process_noise();
    let s = sample_moment(&model, 2024);
    let z = max_z(&s, &w);
    assert!(z <= Z_MAX, "max |z| = {z}");
    // The test has power: the same draws are far from a W off by 10 %.
    assert!(max_z(&s, &(w * 1.1)) > 2.0 * Z_MAX);
}

#[test]
fn sample_covariance_matches_correlated_and_singular_w() {
    let l = Matrix6::from_fn(|i, j| {
        if j <= i {
            0.1 * (1.0 + i as f64) / (1.0 + (i - j) as f64)
        } else {
            0.0
        }
    });
    let correlated = l * l.transpose();
    // Rank 5: the yaw and yaw-rate noises are the same draw, so there is no Cholesky
    // factor and the eigen square root must be used.
    let b = Matrix6::from_columns(&[
        Vector6::new(0.2, 0.0, 0.0, 0.0, 0.0, 0.0),
        Vector6::new(0.05, 0.2, 0.0, 0.0, 0.0, 0.0),
        Vector6::new(0.0, 0.0, 0.01, 0.0, 0.0, 0.01),
        Vector6::new(0.0, 0.0, 0.0, 0.1, 0.0, 0.0),
        Vector6::new(0.0, 0.0, 0.0, 0.02, 0.1, 0.0),
        Vector6::zeros(),
    ]);
    let singular = b * b.transpose();
    for (name, w) in [("correlated", correlated), ("singular", singular)] {
        let model = CoupledModel::reference().with_process_noise(w).unwrap();
        assert_eq!(model.process_noise(), &w);
        let z = max_z(&sample_moment(&model, 99), &w);
        assert!(z <= Z_MAX, "{name}: max |z| = {z}");
    }
}

#[test]
fn process_noise_scales_linearly_with_dt() {
    let p = *CoupledModel::reference().params();
    let coarse = CoupledModel::new(p, 0.5, 2).unwrap();
    let w_ref = *CoupledModel::reference().process_noise();
    assert!((coarse.process_noise() - w_ref * 2.0).amax() < 1e-18);
    // Zero noise gives the deterministic map exactly.
    let quiet = coarse.with_process_noise(Matrix6::zeros()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    assert_eq!(quiet.sample_process_noise(&mut rng), State::zeros());
}
