//! Benchmarks of the filter and the belief propagation on the S5 reference problem
//! (docs/spec.md §5): one robot EKF cycle, and PCL (and OL) propagation over m = 20 stages for
//! the robot and the diver.

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use thaus_diver::{ConstantVelocity, Diver};
use thaus_estimation::{BeliefPropagator, Ekf, FilterSettings, Propagation, RobotModel};

fn filter(c: &mut Criterion) {
    let ekf = Ekf::new(RobotModel::reference(), FilterSettings::default()).unwrap();
    let b0 = common::s5_robot_belief();
    let tau = common::fixed_plan(1)[0];
    // A measurement near the prediction, so the update is accepted (the full path).
    let y = Vector3::new(0.05, -0.02, 0.01);
    c.bench_function("robot_ekf_predict_update", |bench| {
        bench.iter(|| {
            let mut b = black_box(b0);
            let out = ekf
                .step(&mut b, black_box(&tau), Some(black_box(&y)))
                .unwrap();
            black_box((b, out))
        })
    });
    // The parts, to see where the cycle's time goes.
    c.bench_function("robot_ekf_predict", |bench| {
        bench.iter(|| {
            let mut b = black_box(b0);
            ekf.predict(&mut b, black_box(&tau)).unwrap();
            black_box(b)
        })
    });
    c.bench_function("robot_ekf_update", |bench| {
        bench.iter(|| {
            let mut b = black_box(b0);
            let out = ekf.update(&mut b, black_box(&y));
            black_box((b, out))
        })
    });
    let dynamics = *ekf.model().dynamics();
    c.bench_function("robot_step_with_jacobians", |bench| {
        bench.iter(|| black_box(dynamics.step_with_jacobians(black_box(&b0.mean), black_box(&tau))))
    });
}

fn propagation(c: &mut Criterion) {
    let robot = RobotModel::reference();
    let b0 = common::s5_robot_belief();
    let plan = common::fixed_plan(common::HORIZON);
    for (name, mode) in [
        ("robot_pcl_m20", Propagation::PartiallyClosedLoop),
        ("robot_ol_m20", Propagation::OpenLoop),
    ] {
        let mut p = BeliefPropagator::<6, 3>::new(mode, common::HORIZON).unwrap();
        c.bench_function(name, |bench| {
            bench.iter(|| {
                p.propagate(&robot, black_box(&b0), black_box(&plan))
                    .unwrap();
                black_box(p.covariances()[common::HORIZON])
            })
        });
    }

    let diver: Diver = ConstantVelocity::reference(common::DT).unwrap().into();
    let d0 = common::s5_diver_belief();
    for (name, mode) in [
        ("diver_pcl_m20", Propagation::PartiallyClosedLoop),
        ("diver_ol_m20", Propagation::OpenLoop),
    ] {
        let mut p = BeliefPropagator::<4, 0>::new(mode, common::HORIZON).unwrap();
        c.bench_function(name, |bench| {
            bench.iter(|| {
                p.propagate_autonomous(black_box(&diver), black_box(&d0), common::HORIZON)
                    .unwrap();
                black_box(p.covariances()[common::HORIZON])
            })
        });
    }
}

criterion_group!(benches, filter, propagation);
criterion_main!(benches);
