//! Benchmarks of the coupled model's discrete map (issue 2 target: one step with its
//! exact Jacobians in ≤ 200 ns).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use thaus_dynamics::coupled::{CoupledModel, Input, State};

fn coupled(c: &mut Criterion) {
    let model = CoupledModel::reference();
    // A state inside the operating envelope: every velocity away from zero, so the
    // |·| branches are exercised as in a manoeuvre.
    let x = State::new(0.5, -0.3, 0.7, 0.4, -0.2, 0.3);
    let tau = Input::new(10.0, -5.0, 0.5);

    c.bench_function("coupled/step_with_jacobians", |b| {
        b.iter(|| model.step_with_jacobians(black_box(&x), black_box(&tau)))
    });
    c.bench_function("coupled/step", |b| {
        b.iter(|| model.step(black_box(&x), black_box(&tau)))
    });
    c.bench_function("coupled/derivative_jacobians", |b| {
        b.iter(|| model.derivative_jacobians(black_box(&x), black_box(&tau)))
    });

    let fine = CoupledModel::new(*model.params(), model.dt(), 4).expect("valid model");
    c.bench_function("coupled/step_with_jacobians_4_substeps", |b| {
        b.iter(|| fine.step_with_jacobians(black_box(&x), black_box(&tau)))
    });
}

criterion_group!(benches, coupled);
criterion_main!(benches);
