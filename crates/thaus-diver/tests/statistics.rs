//! Monte Carlo check that sampled constant-velocity truth matches the propagated belief
//! Σ_{k+1} = A_D Σ_k A_Dᵀ + F_D W_D F_Dᵀ (paper eqs. 24–25, erratum E5).

use nalgebra::Matrix2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use statrs::distribution::{ContinuousCDF, Normal};
use thaus_core::Gaussian;
use thaus_diver::{ConstantVelocity, DiverModel, DiverNoise, DiverState, sample_belief};

const PATHS: usize = 10_000;
const STEPS: usize = 20;
/// Family-wise false-alarm rate of [`compare`]: the probability that a correct model
/// fails the whole test.
const FAMILY_ALPHA: f64 = 1e-3;
/// Comparisons per step: 4 mean entries and the 10 distinct covariance entries.
const PER_STEP: usize = 4 + 10;

/// The S5 diver belief: mean (2, −1.5, 0.25, 0), covariance diag(0.1², 0.1², 0.05², 0.05²).
fn s5_belief() -> Gaussian<4> {
    Gaussian::from_std(
        "diver",
        DiverState::new(2.0, -1.5, 0.25, 0.0),
        DiverState::new(0.1, 0.1, 0.05, 0.05),
    )
    .unwrap()
}

/// The largest |z| over all comparisons and where it was, plus the Bonferroni critical
/// value.
struct Outcome {
    max_z: f64,
    at: String,
    z_crit: f64,
}

/// Simulates `PATHS` paths of `STEPS` steps with `truth` from states drawn from the S5
/// belief and compares, at every step k = 1..=20, the sample mean and sample covariance
/// with the belief that `predictor` propagates.
///
/// Statistics: for the mean, z = (x̄_i − μ_i)/√(Σ_ii/n), exactly 𝒩(0, 1) under a correct
/// model; for the covariance, z = (S_ij − Σ_ij)/√((Σ_ii Σ_jj + Σ_ij²)/(n − 1)), the
/// standardised entry of a Wishart matrix, 𝒩(0, 1) to O(n^(−1/2)) at n = 10,000. All
/// 20 × 14 = 280 two-sided comparisons are made at the Bonferroni level
/// FAMILY_ALPHA/280, so that a correct model fails with probability at most
/// FAMILY_ALPHA = 1e-3 (about 4.64 standard errors per entry).
fn compare(truth: &ConstantVelocity, predictor: &ConstantVelocity, seed: u64) -> Outcome {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let b0 = s5_belief();
    let mut states: Vec<DiverState> = (0..PATHS).map(|_| sample_belief(&b0, &mut rng)).collect();
    let mut belief = b0;
    let comparisons = (STEPS * PER_STEP) as f64;
    let z_crit = Normal::standard().inverse_cdf(1.0 - FAMILY_ALPHA / (2.0 * comparisons));
    let n = PATHS as f64;
    let mut out = Outcome {
        max_z: 0.0,
        at: String::new(),
        z_crit,
    };
    let mut record = |z: f64, what: String| {
        if z.abs() > out.max_z {
            out.max_z = z.abs();
            out.at = what;
        }
    };
    for k in 1..=STEPS {
        for x in states.iter_mut() {
            *x = truth.sample_step(x, &mut rng);
        }
        belief = predictor.propagate(&belief);
        let mean = states.iter().fold(DiverState::zeros(), |a, x| a + x) / n;
        let cov = states
            .iter()
            .fold(nalgebra::Matrix4::<f64>::zeros(), |a, x| {
                let d = x - mean;
                a + d * d.transpose()
            })
            / (n - 1.0);
        let (mu, s) = (belief.mean, belief.cov);
        for i in 0..4 {
            record(
                (mean[i] - mu[i]) / (s[(i, i)] / n).sqrt(),
                format!("step {k}, mean[{i}]"),
            );
            for j in i..4 {
                let se = ((s[(i, i)] * s[(j, j)] + s[(i, j)] * s[(i, j)]) / (n - 1.0)).sqrt();
                record(
                    (cov[(i, j)] - s[(i, j)]) / se,
                    format!("step {k}, cov[{i}][{j}]"),
                );
            }
        }
    }
    eprintln!(
        "max |z| = {:.2} at {} (critical {:.2})",
        out.max_z, out.at, out.z_crit
    );
    out
}

fn cv_with_w_scale(scale: f64) -> ConstantVelocity {
    let noise = DiverNoise::default();
    let noise = DiverNoise {
        w_d: noise.w_d * scale,
        ..noise
    };
    ConstantVelocity::new(0.25, &noise).unwrap()
}

/// 10,000 simulated paths match the propagated mean and covariance at every step; the
/// false-alarm rate of this test is at most 1e-3 (see [`compare`]).
#[test]
fn sampled_paths_match_propagated_covariance() {
    let m = ConstantVelocity::reference(0.25).unwrap();
    let o = compare(&m, &m, 2024);
    assert!(
        o.max_z < o.z_crit,
        "rejected a correct model: |z| = {} at {} (critical {})",
        o.max_z,
        o.at,
        o.z_crit
    );
}

/// The same test rejects a wrong process noise: truth sampled with W_D doubled.
#[test]
fn doubled_process_noise_is_rejected() {
    let o = compare(
        &cv_with_w_scale(2.0),
        &ConstantVelocity::reference(0.25).unwrap(),
        2024,
    );
    assert!(
        o.max_z > o.z_crit,
        "accepted doubled W_D: |z| = {} at {}",
        o.max_z,
        o.at
    );
}

/// The test has power against small errors too: W_D 20 % too large is rejected, and so
/// is truth whose velocity disturbance is correlated across axes.
#[test]
fn small_or_correlated_noise_errors_are_rejected() {
    let reference = ConstantVelocity::reference(0.25).unwrap();
    let o = compare(&cv_with_w_scale(1.2), &reference, 7);
    assert!(
        o.max_z > o.z_crit,
        "accepted 1.2 W_D: |z| = {} at {}",
        o.max_z,
        o.at
    );
    let correlated = ConstantVelocity::from_step_covariances(
        0.25,
        Matrix2::new(0.01, 0.003, 0.003, 0.01),
        Matrix2::identity() * 0.01,
    )
    .unwrap();
    let o = compare(&correlated, &reference, 7);
    assert!(
        o.max_z > o.z_crit,
        "accepted correlated W_D: |z| = {} at {}",
        o.max_z,
        o.at
    );
}
