//! The fault-injection machinery of the simulator (issue 7): outlier spikes touch only
//! the spiked measurements and no other noise stream, manoeuvres change the true diver
//! at their time, the rejection counter sees exactly what a controller's own gates
//! refuse, and bad fault settings are refused naming the field.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use nalgebra::{Matrix2, Vector2, Vector3, Vector4};
use thaus_core::angle;
use thaus_diver::{ConstantVelocity, Diver};
use thaus_dynamics::CoupledModel;
use thaus_dynamics::coupled::{Input, State};
use thaus_estimation::{FilterSettings, RobotModel};
use thaus_sim::*;

/// A swimming constant-velocity diver with docs/spec.md §3's noise and a robot beside it.
fn world(steps: usize) -> WorldConfig {
    WorldConfig {
        dt: 0.25,
        steps,
        plant: Plant::Coupled(CoupledModel::reference()),
        noise: true,
        process_noise: GaussianNoise::from_std("w", [0.02, 0.02, 0.01, 0.02, 0.02, 0.01]).unwrap(),
        initial_robot: State::new(0.0, 2.0, 0.0, 0.0, 0.0, 0.0),
        robot_sensor: Sensor::every_step(GaussianNoise::from_std("v", [0.2, 0.2, 0.05]).unwrap()),
        divers: vec![DiverConfig {
            motion: DiverMotion::Model(Diver::ConstantVelocity(
                ConstantVelocity::reference(0.25).unwrap(),
            )),
            initial: Vector4::new(0.0, 0.0, 0.25, 0.0),
            heading: 0.0,
            sensor: Sensor::every_step(GaussianNoise::from_std("v_d", [0.1, 0.1]).unwrap()),
        }],
        seed: 17,
        current: None,
        walls: None,
        obstacles: Vec::new(),
        robot_radius: 0.5,
    }
}

fn with_outliers(mut w: WorldConfig, probability: f64) -> WorldConfig {
    let o = Some(Outliers {
        probability,
        sigma: 10.0,
    });
    w.robot_sensor.outliers = o;
    w.divers[0].sensor.outliers = o;
    w
}

/// A fixed command, and every measurement it was shown.
#[derive(Default)]
struct Recorder {
    robot: Vec<Option<Vector3<f64>>>,
    diver: Vec<Option<Vector2<f64>>>,
}

impl Controller for Recorder {
    fn name(&self) -> &str {
        "recorder"
    }
    fn reset(&mut self) {
        self.robot.clear();
        self.diver.clear();
    }
    fn control(&mut self, obs: &Observation<'_>) -> Result<ControlOutput, SimError> {
        self.robot.push(obs.robot);
        self.diver.push(obs.divers[0]);
        Ok(ControlOutput {
            tau: Input::new(4.0, -2.0, 0.3),
            status: ControlStatus::Nominal,
        })
    }
}

#[test]
fn outliers_change_only_the_spiked_measurements_and_no_other_stream() {
    let clean = world(200);
    let spiky = with_outliers(clean.clone(), 0.1);
    let (mut a, mut b) = (Recorder::default(), Recorder::default());
    let ta = run(&clean, &mut a).unwrap();
    let tb = run(&spiky, &mut b).unwrap();
    // The truth under a fixed command is untouched: the vehicle, diver-motion and sensor
    // streams draw exactly the same numbers with outliers on.
    assert_eq!(ta.truth_hash(), tb.truth_hash());
    assert!(ta.robot_outliers.iter().all(|s| !s));
    let v_inv = clean.robot_measurement_cov().try_inverse().unwrap();
    let vd_inv = clean
        .diver_measurement_cov(0)
        .unwrap()
        .try_inverse()
        .unwrap();
    let mut spikes = 0;
    for k in 0..=200 {
        let (ya, yb) = (a.robot[k].unwrap(), b.robot[k].unwrap());
        if tb.robot_outliers[k] {
            spikes += 1;
            let mut d = yb - ya;
            d[2] = angle::diff(yb[2], ya[2]);
            // Mahalanobis length 10 under V (to the round-off of the heading wrap).
            let m = (d.transpose() * v_inv * d)[0].sqrt();
            thaus_core::testing::assert_close(10.0, m, 1e-9, 0.0);
        } else {
            assert_eq!(ya, yb, "row {k}");
        }
        let (da, db) = (a.diver[k].unwrap(), b.diver[k].unwrap());
        if tb.diver_outliers[0][k] {
            spikes += 1;
            let d = db - da;
            thaus_core::testing::assert_close(
                10.0,
                (d.transpose() * vd_inv * d)[0].sqrt(),
                1e-9,
                0.0,
            );
        } else {
            assert_eq!(da, db, "row {k}");
        }
    }
    // Binomial(402, 0.1): mean 40, sd 6.
    assert!((spikes as i64 - 40).abs() < 24, "{spikes}");
    // A dropout removes a measurement, never marks it as an outlier.
    let mut dropped = spiky.clone();
    dropped.robot_sensor.dropouts = vec![Interval {
        start: 0.0,
        end: 50.0,
    }];
    let t = run(&dropped, &mut Recorder::default()).unwrap();
    assert!(t.robot_outliers.iter().all(|s| !s));
}

#[test]
fn fault_streams_never_collide_with_the_noise_streams() {
    let noise: Vec<u64> = [STREAM_VEHICLE, STREAM_ROBOT_SENSOR]
        .into_iter()
        .chain((0..10_000).flat_map(|i| [stream_diver_motion(i), stream_diver_sensor(i)]))
        .collect();
    assert!(!noise.contains(&STREAM_ROBOT_OUTLIERS));
    assert!((0..10_000).all(|i| !noise.contains(&stream_diver_outliers(i))));
    assert_ne!(STREAM_ROBOT_OUTLIERS, stream_diver_outliers(0));
}

fn manoeuvring(w: &mut WorldConfig, kind: ManoeuvreKind, at: f64) {
    w.divers[0].motion = DiverMotion::Manoeuvring {
        model: Diver::ConstantVelocity(ConstantVelocity::reference(0.25).unwrap()),
        manoeuvre: Manoeuvre { kind, at },
    };
}

#[test]
fn a_stopped_diver_holds_still_even_with_noise_on() {
    let mut w = world(40);
    manoeuvring(&mut w, ManoeuvreKind::Stop, 1.0);
    let t = run(&w, &mut Recorder::default()).unwrap();
    let d = &t.divers[0];
    // Up to row 4 the diver is the unmodified noisy CV diver …
    let free = run(&world(40), &mut Recorder::default()).unwrap();
    assert_eq!(d[..4], free.divers[0][..4]);
    // … from t = 1 s on it does not move.
    for k in 4..=40 {
        assert_eq!(d[k].state, d[4].state.xy().push(0.0).push(0.0), "row {k}");
    }
    assert_eq!(d[4].state.xy(), free.divers[0][4].state.xy());
    // It keeps the heading it had when it stopped.
    assert_eq!(d[40].heading, d[3].heading);
}

#[test]
fn a_manoeuvre_at_zero_acts_from_the_first_row() {
    let mut w = world(8);
    w.noise = false;
    manoeuvring(&mut w, ManoeuvreKind::Sprint { speed: 0.8 }, 0.0);
    let t = run(&w, &mut Recorder::default()).unwrap();
    assert!(
        t.divers[0]
            .iter()
            .all(|s| s.state[2] == 0.8 && s.state[3] == 0.0)
    );
    thaus_core::testing::assert_close(0.8 * 2.0, t.divers[0][8].state.x, 1e-12, 0.0);
}

fn tracker(w: &WorldConfig) -> BeliefTracker {
    let model = CoupledModel::reference();
    let fw = *w.process_noise.cov();
    let config = EstimatorConfig {
        robot: RobotModel::new(
            model.with_process_noise(fw).unwrap(),
            w.robot_measurement_cov(),
        )
        .unwrap(),
        diver: ConstantVelocity::from_step_covariances(
            0.25,
            Matrix2::identity() * 0.1f64.powi(2),
            w.diver_measurement_cov(0).unwrap(),
        )
        .unwrap(),
        filter: FilterSettings::default(),
        robot_velocity_std: [0.05; 3],
        diver_velocity_std: 0.3,
        heading_speed_threshold: 0.1,
    };
    BeliefTracker::new(config, &[0.0]).unwrap()
}

#[test]
fn the_rejection_counter_sees_what_the_controllers_own_gates_refuse() {
    let w = with_outliers(world(120), 0.1);
    let field = || {
        PotentialFieldController::new(
            "pf",
            thaus_reactive::ReactiveSettings::default(),
            0,
            tracker(&w),
        )
        .unwrap()
    };
    let mut alone = field();
    let t_alone = run(&w, &mut alone).unwrap();
    let own = alone.tracker().rejected();
    assert!(own > 0, "the spikes must meet the gates");
    let total = Arc::new(AtomicU64::new(0));
    let mut counted = RejectionCounter::new(Box::new(field()), tracker(&w), total.clone());
    let t = run(&w, &mut counted).unwrap();
    // The wrapper changes nothing the controller does …
    assert_eq!(t, t_alone);
    // … and counts exactly its gates' refusals, per run and summed over runs.
    assert_eq!(counted.rejected(), own);
    assert_eq!(total.load(Ordering::Relaxed), own as u64);
    run(&w, &mut counted).unwrap();
    assert_eq!(counted.rejected(), own);
    assert_eq!(total.load(Ordering::Relaxed), 2 * own as u64);
}

#[test]
fn bad_fault_settings_are_refused_naming_the_field() {
    let mut w = world(4);
    manoeuvring(&mut w, ManoeuvreKind::TurnLeft, f64::NAN);
    let e = w.validate().unwrap_err().to_string();
    assert!(e.contains("divers[0].manoeuvre.at"), "{e}");
    assert!(run(&w, &mut Recorder::default()).is_err());
    let w = with_outliers(world(4), 2.0);
    let e = w.validate().unwrap_err().to_string();
    assert!(e.contains("world.robot_sensor.outlier_probability"), "{e}");
    let mut w = world(4);
    w.divers[0].sensor.outliers = Some(Outliers {
        probability: 0.5,
        sigma: f64::INFINITY,
    });
    let e = w.validate().unwrap_err().to_string();
    assert!(e.contains("divers[0].sensor.outlier_sigma"), "{e}");
}
