//! Fixtures shared by the closed-loop tests: the test world and its estimators.
#![allow(dead_code)]

use nalgebra::{Matrix2, Vector4};
use thaus_core::obstacle::Obstacle;
use thaus_diver::{ConstantVelocity, Diver, Stationary};
use thaus_dynamics::CoupledModel;
use thaus_dynamics::coupled::State;
use thaus_estimation::{FilterSettings, RobotModel};
use thaus_sim::*;

/// The simulator's test world: the reference coupled plant with small noise, a still diver
/// at `diver` (x, y, ẋ, ẏ) heading north measured every step, the robot at rest at
/// `robot` (x, y), heading north, and the structures `obstacles`.
pub fn world(
    noise: bool,
    steps: usize,
    robot: (f64, f64),
    diver: Vector4<f64>,
    obstacles: Vec<Obstacle>,
) -> WorldConfig {
    let model = CoupledModel::reference();
    WorldConfig {
        dt: 0.25,
        steps,
        plant: Plant::Coupled(model),
        noise,
        process_noise: GaussianNoise::from_std("w", [0.002, 0.002, 0.001, 0.005, 0.005, 0.002])
            .unwrap(),
        initial_robot: State::new(robot.0, robot.1, 0.0, 0.0, 0.0, 0.0),
        robot_sensor: Sensor::every_step(GaussianNoise::from_std("v", [0.01, 0.01, 0.01]).unwrap()),
        divers: vec![DiverConfig {
            motion: DiverMotion::Model(Diver::Stationary(Stationary::still(0.25).unwrap())),
            initial: diver,
            heading: 0.0,
            sensor: Sensor::every_step(GaussianNoise::from_std("v_d", [0.05, 0.05]).unwrap()),
        }],
        seed: 3,
        current: None,
        walls: None,
        obstacles,
        robot_radius: 0.5,
    }
}

/// The controllers' estimators for [`world`]: EKF and constant-velocity KF.
pub fn tracker(w: &WorldConfig) -> BeliefTracker {
    let model = CoupledModel::reference();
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
            Matrix2::identity() * 0.02f64.powi(2),
            w.diver_measurement_cov(0).unwrap(),
        )
        .unwrap(),
        filter: FilterSettings::default(),
        robot_velocity_std: [0.05; 3],
        diver_velocity_std: 0.05,
        heading_speed_threshold: 0.1,
    };
    let headings: Vec<f64> = w.divers.iter().map(|d| d.heading).collect();
    BeliefTracker::new(config, &headings).unwrap()
}
