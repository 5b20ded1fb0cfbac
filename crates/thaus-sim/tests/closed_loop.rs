//! Closed-loop behaviour of the simulator: reproducibility (golden hash), independent
//! noise streams, sensor rates and dropouts, and the controllers.

use nalgebra::{Vector2, Vector3, Vector4};
use thaus_diver::{ConstantVelocity, Diver};
use thaus_dynamics::coupled::{Input, State};
use thaus_dynamics::pid::{AntiWindup, Coordinate, PidConfig, PidGains};
use thaus_sim::*;

mod common;

fn world(noise: bool, steps: usize) -> WorldConfig {
    common::world(noise, steps, (0.3, 2.5), Vector4::zeros(), Vec::new())
}

use common::tracker;

fn potential_field(w: &WorldConfig) -> PotentialFieldController {
    PotentialFieldController::new(
        "plain",
        thaus_reactive::ReactiveSettings::plain(),
        0,
        tracker(w),
    )
    .unwrap()
}

/// The S3 set-up with noise, 60 s. The hex below was produced by this code and is
/// checked in: if anything in the truth, the sensors, the noise streams, the filters or
/// the field changes a single bit of the log, this test fails. It is platform-specific
/// only through libm's sin/cos/atan2, which are correctly rounded on the CI target.
#[test]
fn golden_hash_of_the_reference_trajectory() {
    let w = world(true, 240);
    let t = run(&w, &mut potential_field(&w)).unwrap();
    assert_eq!(t.times.len(), 241);
    assert_eq!(
        t.truth_hash(),
        "f32f5ecbf44c5c73b3eae7e95bafb220743b7ad16159853ced74472873d8e8ed"
    );
}

#[test]
fn a_run_is_bit_for_bit_reproducible_and_the_seed_matters() {
    let w = world(true, 120);
    let mut c = potential_field(&w);
    let a = run(&w, &mut c).unwrap();
    let b = run(&w, &mut c).unwrap(); // the controller is reset by run
    assert_eq!(a, b);
    let other = WorldConfig {
        seed: 4,
        ..w.clone()
    };
    assert_ne!(a.truth_hash(), run(&other, &mut c).unwrap().truth_hash());
    let quiet = WorldConfig { noise: false, ..w };
    let q = run(&quiet, &mut c).unwrap();
    assert_ne!(a.truth_hash(), q.truth_hash());
}

/// A controller that applies a fixed command and records what it was shown.
struct Open {
    tau: Input,
    seen: Vec<(bool, Vec<bool>)>,
}

impl Controller for Open {
    fn name(&self) -> &str {
        "open"
    }
    fn reset(&mut self) {
        self.seen.clear();
    }
    fn control(&mut self, obs: &Observation<'_>) -> Result<ControlOutput, SimError> {
        self.seen.push((
            obs.robot.is_some(),
            obs.divers.iter().map(Option::is_some).collect(),
        ));
        Ok(ControlOutput {
            tau: self.tau,
            status: ControlStatus::Nominal,
        })
    }
}

#[test]
fn adding_a_diver_does_not_change_the_vehicle_noise() {
    let w = world(true, 80);
    let mut c = Open {
        tau: Input::new(5.0, -3.0, 0.5),
        seen: vec![],
    };
    let one = run(&w, &mut c).unwrap();
    let mut two_divers = w.clone();
    two_divers.divers.push(DiverConfig {
        motion: DiverMotion::Model(Diver::ConstantVelocity(
            ConstantVelocity::reference(0.25).unwrap(),
        )),
        initial: Vector4::new(3.0, 3.0, 0.1, 0.0),
        heading: 0.0,
        sensor: Sensor::every_step(GaussianNoise::from_std("v_d", [0.1, 0.1]).unwrap()),
    });
    let two = run(&two_divers, &mut c).unwrap();
    assert_eq!(one.robot, two.robot);
    assert_eq!(one.divers[0], two.divers[0]);
    assert_ne!(two.divers[1][80].state, two.divers[1][0].state);
    // The commands are saturated by the plant.
    let mut hard = Open {
        tau: Input::new(100.0, -100.0, 10.0),
        seen: vec![],
    };
    let h = run(&w, &mut hard).unwrap();
    assert_eq!(h.commands[0], Input::new(30.0, -30.0, 3.0));
}

#[test]
fn sensors_fire_at_their_rate_and_not_in_dropouts() {
    let mut w = world(true, 40);
    w.robot_sensor.period = 4;
    w.divers[0].sensor.dropouts = vec![Interval {
        start: 2.0,
        end: 3.0,
    }];
    let mut c = Open {
        tau: Input::zeros(),
        seen: vec![],
    };
    run(&w, &mut c).unwrap();
    for (k, (robot, divers)) in c.seen.iter().enumerate() {
        let t = k as f64 * 0.25;
        assert_eq!(*robot, k % 4 == 0, "step {k}");
        assert_eq!(divers[0], !(2.0..3.0).contains(&t), "step {k}");
    }
}

#[test]
fn the_potential_field_survives_a_pose_dropout() {
    let mut w = world(true, 360);
    w.robot_sensor.dropouts = vec![Interval {
        start: 10.0,
        end: 14.0,
    }];
    let t = run(&w, &mut potential_field(&w)).unwrap();
    let goal = GoalGeometry {
        port_offset: 1.0,
        lookahead: 1.0,
        reference: 0,
    };
    let s = summarize(
        &t,
        &goal,
        &SummarySettings {
            final_window: 10.0,
            position_tolerance: 0.1,
            heading_tolerance: 0.17,
        },
    )
    .unwrap();
    assert!(s.min_separation > 0.5 && s.final_goal_error < 0.1, "{s:?}");
    assert!(t.status.iter().all(|s| *s == ControlStatus::Nominal));
}

#[test]
fn no_command_before_the_first_measurement() {
    let mut w = world(false, 20);
    w.divers[0].sensor.dropouts = vec![Interval {
        start: 0.0,
        end: 1.0,
    }];
    let t = run(&w, &mut potential_field(&w)).unwrap();
    assert_eq!(t.status[0], ControlStatus::NoEstimate);
    assert_eq!(t.commands[0], Input::zeros());
    assert_eq!(t.status[4], ControlStatus::Nominal);
}

#[test]
fn pid_station_keeping_holds_a_pose_on_the_coupled_model() {
    let mut w = world(true, 240);
    w.initial_robot = State::new(1.0, -0.5, 0.3, 0.0, 0.0, 0.0);
    let axis = |kp, ki, kd, coordinate| PidConfig {
        gains: PidGains { kp, ki, kd },
        dt: 0.25,
        u_max: 30.0,
        anti_windup: AntiWindup::Clamping,
        derivative_filter: 0.5,
        coordinate,
    };
    let mut c = PidStationKeeping::new(
        "pid",
        [
            axis(10.0, 0.5, 36.0, Coordinate::Linear),
            axis(10.0, 0.5, 36.0, Coordinate::Linear),
            axis(4.0, 0.1, 4.9, Coordinate::Angle),
        ],
        Vector3::new(0.0, 0.0, 0.0),
        tracker(&w),
    )
    .unwrap();
    let t = run(&w, &mut c).unwrap();
    let end = t.robot.last().unwrap();
    assert!(Vector2::new(end[0], end[1]).norm() < 0.1, "{end:?}");
    assert!(end[2].abs() < 0.05, "{end:?}");
}

#[test]
fn a_non_finite_command_is_an_error_naming_the_controller_and_step() {
    let w = world(false, 10);
    let mut c = Open {
        tau: Input::new(f64::NAN, 0.0, 0.0),
        seen: vec![],
    };
    let e = run(&w, &mut c).unwrap_err();
    assert!(
        matches!(e, SimError::NonFiniteCommand { step: 0, .. }),
        "{e}"
    );
    assert!(e.to_string().contains("open"));
}

#[test]
fn tracking_metrics_of_a_swimming_diver() {
    // Noise off, scripted diver: the three Fig. 13 measures are well defined and the
    // improved field wins on each.
    let mut w = world(false, 240);
    w.initial_robot = State::new(0.0, -1.0, std::f64::consts::FRAC_PI_4, 0.0, 0.0, 0.0);
    w.divers[0].motion = DiverMotion::Scripted(
        Script::new(
            "d",
            vec![Segment {
                start: 5.0,
                end: 35.0,
                velocity: Vector2::new(0.25, 0.0),
            }],
        )
        .unwrap(),
    );
    let goal = GoalGeometry {
        port_offset: 1.0,
        lookahead: 1.0,
        reference: 0,
    };
    let m = |s| {
        let mut c = PotentialFieldController::new("pf", s, 0, tracker(&w)).unwrap();
        let t = run(&w, &mut c).unwrap();
        tracking_metrics(&t, &goal, 5.0, 35.0, 0.2, 10.0).unwrap()
    };
    let plain = m(thaus_reactive::ReactiveSettings::plain());
    let improved = m(thaus_reactive::ReactiveSettings::default());
    assert!(improved.peak_error < plain.peak_error);
    assert!(improved.return_time.unwrap() < plain.return_time.unwrap_or(f64::INFINITY));
    assert!(improved.swim_mean_error < plain.swim_mean_error);
}
