//! The S3 closed loop (coupled truth with noise, sensors, robot EKF, diver KF, potential
//! field): one full 90 s run of 360 steps. Divide the median by 361 for one step.
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Matrix2, Vector4};
use thaus_diver::{ConstantVelocity, Diver, Stationary};
use thaus_dynamics::CoupledModel;
use thaus_dynamics::coupled::State;
use thaus_estimation::{FilterSettings, RobotModel};
use thaus_sim::*;

fn s3() -> (WorldConfig, PotentialFieldController) {
    let model = CoupledModel::reference();
    let w = WorldConfig {
        dt: 0.25,
        steps: 360,
        plant: Plant::Coupled(model),
        noise: true,
        process_noise: GaussianNoise::from_std("w", [0.002, 0.002, 0.001, 0.005, 0.005, 0.002])
            .unwrap(),
        initial_robot: State::new(0.3, 2.5, 0.0, 0.0, 0.0, 0.0),
        robot_sensor: Sensor::every_step(GaussianNoise::from_std("v", [0.01; 3]).unwrap()),
        divers: vec![DiverConfig {
            motion: DiverMotion::Model(Diver::Stationary(Stationary::still(0.25).unwrap())),
            initial: Vector4::zeros(),
            heading: 0.0,
            sensor: Sensor::every_step(GaussianNoise::from_std("v_d", [0.05; 2]).unwrap()),
        }],
        seed: 3,
        current: None,
        walls: None,
        obstacles: Vec::new(),
        robot_radius: 0.5,
    };
    let fw = *GaussianNoise::from_std("fw", [0.02, 0.02, 0.01, 0.05, 0.05, 0.02])
        .unwrap()
        .cov();
    let config = EstimatorConfig {
        robot: RobotModel::new(
            model.with_process_noise(fw).unwrap(),
            w.robot_measurement_cov(),
        )
        .unwrap(),
        diver: ConstantVelocity::from_step_covariances(
            0.25,
            Matrix2::identity() * 4e-4,
            w.diver_measurement_cov(0).unwrap(),
        )
        .unwrap(),
        filter: FilterSettings::default(),
        robot_velocity_std: [0.05; 3],
        diver_velocity_std: 0.05,
        heading_speed_threshold: 0.1,
    };
    let tracker = BeliefTracker::new(config, &[0.0]).unwrap();
    let pf = PotentialFieldController::new(
        "plain",
        thaus_reactive::ReactiveSettings::plain(),
        0,
        tracker,
    )
    .unwrap();
    (w, pf)
}

fn bench(c: &mut Criterion) {
    let (w, mut pf) = s3();
    c.bench_function("s3_run_360_steps", |b| {
        b.iter(|| black_box(run(black_box(&w), &mut pf).unwrap()))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
