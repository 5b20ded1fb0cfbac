//! Linear chance constraints (eq. 28) against Monte Carlo.

use nalgebra::{Matrix3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use thaus_chance::LinearChance;

#[test]
fn violation_frequency_is_one_minus_beta_on_the_tightened_bound() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let lc = LinearChance::new(thaus_core::params::BETA).unwrap();
    let alpha = Vector3::new(0.6, -0.8, 0.3);
    let sigma = Matrix3::new(0.04, 0.01, 0.0, 0.01, 0.09, -0.02, 0.0, -0.02, 0.25);
    let l = sigma.cholesky().unwrap().l();
    let chi = 8.0;
    let bound = lc.tightened_bound(&alpha, &sigma, chi);
    // A mean exactly on the tightened bound, and one strictly inside it.
    let on = alpha * (bound / alpha.norm_squared());
    let inside = alpha * ((bound - 0.05) / alpha.norm_squared());
    let n = 200_000;
    let mut viol = [0usize; 2];
    for _ in 0..n {
        let z = Vector3::new(
            StandardNormal.sample(&mut rng),
            StandardNormal.sample(&mut rng),
            StandardNormal.sample(&mut rng),
        );
        let e = l * z;
        for (v, mu) in viol.iter_mut().zip([on, inside]) {
            if alpha.dot(&(mu + e)) > chi {
                *v += 1;
            }
        }
    }
    let p = 1.0 - lc.beta();
    let sd = (p * (1.0 - p) / n as f64).sqrt();
    let f_on = viol[0] as f64 / n as f64;
    let f_in = viol[1] as f64 / n as f64;
    // ±4.5σ two-sided on the bound (false alarm 7e-6), one-sided below it inside.
    assert!(
        (f_on - p).abs() <= 4.5 * sd,
        "on the bound: {f_on} vs 1 − β = {p}"
    );
    assert!(f_in <= p + 4.5 * sd && f_in < f_on, "inside: {f_in}");
    assert!(lc.evaluate(&alpha, &on, &sigma, chi).g.abs() < 1e-12);
}
