//! Criterion benchmarks: κ look-up, exact collision probability, linear tightening.
//! Inputs are those of the reference planning problem S5 (R = 1 m, δ = 0.01, β = 0.99,
//! position covariances of a few tenths of a metre).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Matrix2, Matrix6, Vector2, Vector6};
use thaus_chance::{KappaTable, LinearChance, collision_probability_unchecked};
use thaus_core::params;

fn benches(c: &mut Criterion) {
    let r = params::ROBOT_RADIUS + params::DIVER_RADIUS;
    let cov = Matrix2::new(0.09, 0.02, 0.02, 0.05);
    let table = KappaTable::builtin().expect("the committed table parses");
    let lookup = table.at_delta(params::DELTA).expect("δ is valid");
    c.bench_function("kappa_lookup", |b| {
        b.iter(|| lookup.kappa_unchecked(black_box(r), black_box(&cov)))
    });
    c.bench_function("kappa_lookup_with_delta", |b| {
        b.iter(|| {
            table
                .at_delta_unchecked(black_box(params::DELTA))
                .kappa_unchecked(black_box(r), black_box(&cov))
        })
    });
    let offsets = [
        Vector2::new(1.6, 0.4),
        Vector2::new(0.3, -1.2),
        Vector2::new(2.5, 1.0),
        Vector2::new(-0.8, 0.9),
    ];
    c.bench_function("collision_probability", |b| {
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) % offsets.len();
            collision_probability_unchecked(black_box(&offsets[i]), black_box(r), black_box(&cov))
        })
    });
    let lc = LinearChance::new(params::BETA).expect("β is valid");
    let alpha = Vector6::new(1.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let sigma = Matrix6::from_diagonal(&Vector6::new(0.01, 0.01, 0.0025, 0.0025, 0.0025, 0.0001));
    c.bench_function("linear_tightening", |b| {
        b.iter(|| lc.tightened_bound(black_box(&alpha), black_box(&sigma), black_box(8.0)))
    });
    let alpha2 = Vector2::new(0.0, 1.0);
    let sigma2 = Matrix2::new(0.01, 0.002, 0.002, 0.02);
    c.bench_function("linear_tightening_2d_with_gradient", |b| {
        b.iter(|| {
            let v = lc.evaluate(
                black_box(&alpha2),
                black_box(&alpha2),
                black_box(&sigma2),
                black_box(4.0),
            );
            (v, lc.gradient_sigma(black_box(&alpha2), black_box(&sigma2)))
        })
    });
}

criterion_group!(chance, benches);
criterion_main!(chance);
