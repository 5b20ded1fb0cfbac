//! Criterion benchmarks of one diver step: the mean map with its Jacobian (what an EKF
//! prediction needs) and one sampled truth step.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use thaus_core::Gaussian;
use thaus_diver::{ConstantVelocity, Diver, DiverModel, DiverState, GoalDirected};

fn bench(c: &mut Criterion) {
    let dt = 0.25;
    let cv: Diver = ConstantVelocity::reference(dt).unwrap().into();
    let goal: Diver = GoalDirected::reference(dt, Vector2::new(6.0, -3.0))
        .unwrap()
        .into();
    let x = DiverState::new(2.0, -1.5, 0.25, 0.0);
    let belief =
        Gaussian::<4>::from_std("diver", x, DiverState::new(0.1, 0.1, 0.05, 0.05)).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);

    c.bench_function("goal_step_and_jacobian", |b| {
        b.iter(|| {
            let x = black_box(&x);
            (goal.step(x), goal.jacobian(x))
        })
    });
    c.bench_function("goal_propagate_belief", |b| {
        b.iter(|| goal.propagate(black_box(&belief)))
    });
    c.bench_function("cv_propagate_belief", |b| {
        b.iter(|| cv.propagate(black_box(&belief)))
    });
    c.bench_function("cv_sample_step", |b| {
        b.iter(|| cv.sample_step(black_box(&x), &mut rng))
    });
    c.bench_function("goal_sample_step", |b| {
        b.iter(|| goal.sample_step(black_box(&x), &mut rng))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
