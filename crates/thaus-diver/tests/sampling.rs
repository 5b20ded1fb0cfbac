//! Seeded sampling, mixed diver populations and belief propagation invariants.

use nalgebra::{Matrix4, Vector2};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use thaus_core::Gaussian;
use thaus_core::testing::is_close;
use thaus_diver::{
    ConstantVelocity, Diver, DiverModel, DiverNoise, DiverState, GoalDirected, GoalParams,
    Stationary, c_d,
};

fn population(dt: f64) -> Vec<Diver> {
    vec![
        ConstantVelocity::reference(dt).unwrap().into(),
        Stationary::reference(dt).unwrap().into(),
        GoalDirected::reference(dt, Vector2::new(4.0, -2.0))
            .unwrap()
            .into(),
    ]
}

fn run(divers: &[Diver], seed: u64) -> Vec<Vec<DiverState>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let x0 = DiverState::new(0.5, -0.5, 0.2, 0.1);
    divers
        .iter()
        .map(|d| d.sample_trajectory(&x0, 60, &mut rng))
        .collect()
}

#[test]
fn seeded_sampling_is_bit_for_bit_reproducible() {
    let divers = population(0.25);
    let a = run(&divers, 42);
    let b = run(&divers, 42);
    let bits = |runs: &Vec<Vec<DiverState>>| -> Vec<u64> {
        runs.iter()
            .flatten()
            .flat_map(|x| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>())
            .collect()
    };
    assert_eq!(bits(&a), bits(&b));
    assert_ne!(
        bits(&a),
        bits(&run(&divers, 43)),
        "a different seed must give a different path"
    );

    let mut r1 = ChaCha8Rng::seed_from_u64(5);
    let mut r2 = ChaCha8Rng::seed_from_u64(5);
    for d in &divers {
        let x = DiverState::new(1.0, 2.0, 0.0, 0.0);
        assert_eq!(
            d.sample_measurement(&x, &mut r1),
            d.sample_measurement(&x, &mut r2)
        );
    }
}

#[test]
fn enum_dispatch_agrees_with_the_models() {
    let cv = ConstantVelocity::reference(0.25).unwrap();
    let goal = GoalDirected::reference(0.25, Vector2::new(4.0, -2.0)).unwrap();
    let x = DiverState::new(1.0, 0.5, -0.1, 0.2);
    let d: Diver = cv.into();
    assert_eq!(d.step(&x), cv.step(&x));
    assert_eq!(d.jacobian(&x), *cv.a());
    assert_eq!(d.process_cov(), cv.process_cov());
    let d: Diver = goal.into();
    assert_eq!(d.jacobian(&x), goal.jacobian(&x));
    assert_eq!(d.measurement_matrix(), c_d());
    assert_eq!(d.measurement_cov(), DiverNoise::default().v_d);
    assert_eq!(d.dt(), 0.25);
    // The linear models have a zero offset; the goal model's offset reproduces its step.
    assert_eq!(
        population(0.25)[0].linearize(&x).offset,
        DiverState::zeros()
    );
    let lin = d.linearize(&x);
    assert!((lin.a * x + lin.offset - goal.step(&x)).norm() < 1e-15);
}

fn min_eigenvalue(m: &Matrix4<f64>) -> f64 {
    m.symmetric_eigen().eigenvalues.min()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Propagating any valid belief through any model keeps the covariance symmetric
    /// positive semi-definite, and never shrinks it below the process covariance.
    #[test]
    fn propagation_keeps_covariance_psd(
        dt in 0.01f64..2.0,
        std in prop::array::uniform4(0.0f64..1.0),
        rho in -0.99f64..0.99,
        mean in prop::array::uniform4(-5.0f64..5.0),
        speed in 0.0f64..1.0, relax in 0.1f64..10.0, radius in 0.1f64..3.0,
    ) {
        let mut cov = Matrix4::from_diagonal(&DiverState::from(std).component_mul(&DiverState::from(std)));
        cov[(0, 2)] = rho * std[0] * std[2];
        cov[(2, 0)] = cov[(0, 2)];
        let b = Gaussian::new("b", DiverState::from(mean), cov).unwrap();
        let params = GoalParams { goal: Vector2::new(1.0, -1.0), nominal_speed: speed, relax_time: relax, arrival_radius: radius };
        let mut divers = population(dt);
        divers.push(GoalDirected::new(dt, &params, &DiverNoise::default()).unwrap().into());
        for d in &divers {
            let mut p = b;
            for _ in 0..10 {
                p = d.propagate(&p);
                prop_assert!(p.cov == p.cov.transpose());
                let scale = p.cov.amax().max(1e-300);
                prop_assert!(min_eigenvalue(&p.cov) >= -1e-12 * scale);
                prop_assert!(min_eigenvalue(&(p.cov - d.process_cov())) >= -1e-12 * scale);
            }
            prop_assert!(is_close(d.dt(), dt, 0.0, 0.0));
        }
    }
}
