//! The controllers of the closed loop built from `[[controllers]]`: each one's belief
//! tracker (`[controllers.estimator]` on the world's sensors) and the controller of its
//! kind, potential field, PID or receding horizon on the file's `[planning]` problem.

use thaus_core::InputError;
use thaus_core::validate::{compact, open_interval, out_of_range};
use thaus_diver::ConstantVelocity;
use thaus_dynamics::VehicleParams;
use thaus_dynamics::pid::{AntiWindup, Coordinate, PidConfig, PidGains};
use thaus_sim::estimation::{CurrentRobotModel, FilterSettings, RobotModel};
use thaus_sim::{
    BeliefTracker, Controller, EstimatorConfig, PidStationKeeping, PotentialFieldController,
    SimError, WorldConfig,
};

use super::build::{model_of, process};
use super::spec::{ControllerKind, ControllerSpec, CurrentBelief, EstimatorSpec, PidAxisSpec};
use crate::PlanningSpec;
use crate::fields::{missing, prefixed, rename};

/// The belief tracker of controller `c`: its `[controllers.estimator]` filters on the
/// world's sensors, the robot EKF on the controllers' hull `hull`.
pub(super) fn build_tracker(
    c: &ControllerSpec,
    world: &WorldConfig,
    hull: &VehicleParams,
) -> Result<BeliefTracker, SimError> {
    let e = &c.estimator;
    let belief = e.current.unwrap_or_default();
    let estimated = belief == CurrentBelief::Estimated;
    for (key, v) in [
        ("estimator.current_walk_std", e.current_walk_std),
        ("estimator.current_prior_std", e.current_prior_std),
    ] {
        if !estimated && v.is_some() {
            return Err(InputError::Invalid {
                field: key.into(),
                value: compact(v.unwrap_or_default()),
                reason: "applies to estimator.current = \"estimated\" only".into(),
            }
            .into());
        }
    }
    let model = model_of(world, hull)?.with_current(believed_current(e, world))?;
    let robot = RobotModel::new(
        model.with_process_noise(
            *process("estimator.robot_process_std", e.robot_process_std, world.dt)?.cov(),
        )?,
        world.robot_measurement_cov(),
    )?;
    let v_d = world
        .diver_measurement_cov(0)
        .unwrap_or_else(nalgebra::Matrix2::identity);
    let diver = ConstantVelocity::from_step_covariances(
        world.dt,
        *process("estimator.diver_process_std", e.diver_process_std, world.dt)?.cov(),
        v_d,
    )?;
    open_interval("estimator.gate_probability", e.gate_probability, 0.0, 1.0)?;
    let config = EstimatorConfig {
        robot,
        diver,
        filter: FilterSettings {
            gate_probability: Some(e.gate_probability),
        },
        robot_velocity_std: e.robot_velocity_std,
        diver_velocity_std: e.diver_velocity_std,
        heading_speed_threshold: e.heading_speed_threshold,
    };
    let headings: Vec<f64> = world.divers.iter().map(|d| d.heading).collect();
    let tracker = BeliefTracker::new(config, &headings)?;
    if !estimated {
        return Ok(tracker);
    }
    let walk = e.current_walk_std.unwrap_or(DEFAULT_CURRENT_WALK_STD);
    let prior = e.current_prior_std.unwrap_or(DEFAULT_CURRENT_PRIOR_STD);
    thaus_core::validate::non_negative("estimator.current_walk_std", walk)?;
    if prior > crate::current::MAX_CURRENT_SPEED {
        return Err(out_of_range(
            "estimator.current_prior_std",
            prior,
            &format!("<= {} m/s", crate::current::MAX_CURRENT_SPEED),
        )
        .into());
    }
    let scaled = walk * (world.dt / thaus_core::params::DT_REF).sqrt();
    let model = CurrentRobotModel::new(robot, scaled)?;
    tracker.with_current_estimator(model, prior)
}

/// The estimator's random-walk standard deviation of the current per 0.25 s step
/// (m/s) unless `current_walk_std` is given.
pub const DEFAULT_CURRENT_WALK_STD: f64 = 0.002;
/// The estimator's prior standard deviation of the current (m/s) unless
/// `current_prior_std` is given.
pub const DEFAULT_CURRENT_PRIOR_STD: f64 = 0.3;

/// The current the controller's models start from: the world's for `"known"`, still
/// water otherwise (an estimated current is the filter's state).
fn believed_current(e: &EstimatorSpec, world: &WorldConfig) -> nalgebra::Vector2<f64> {
    match e.current.unwrap_or_default() {
        CurrentBelief::Known => world
            .current
            .map_or_else(nalgebra::Vector2::zeros, |c| c.velocity),
        CurrentBelief::Ignored | CurrentBelief::Estimated => nalgebra::Vector2::zeros(),
    }
}

/// Controller `c` with its tracker, its models on the controllers' hull `hull`.
pub(super) fn build_controller(
    c: &ControllerSpec,
    world: &WorldConfig,
    planning: Option<&PlanningSpec>,
    hull: &VehicleParams,
    deadline: Option<std::time::Duration>,
) -> Result<Box<dyn Controller>, SimError> {
    let tracker = build_tracker(c, world, hull)?;
    // An error of a lower crate about the value of `key`, under that key.
    let under = |key: &'static str| move |e: SimError| SimError::Input(prefixed(key, e));
    Ok(match c.kind {
        ControllerKind::PotentialField => {
            let p = c.potential_field.as_ref().ok_or_else(|| {
                missing("potential_field", "required for kind = \"potential_field\"")
            })?;
            Box::new(
                PotentialFieldController::new(&c.name, p.settings(), p.reference_diver, tracker)
                    .map_err(under("potential_field"))?
                    .with_structures(world.obstacles.clone()),
            )
        }
        ControllerKind::Pid => {
            let p = c
                .pid
                .as_ref()
                .ok_or_else(|| missing("pid", "required for kind = \"pid\""))?;
            let axis = |a: &PidAxisSpec, coordinate| -> Result<PidConfig, SimError> {
                let cfg = PidConfig {
                    gains: PidGains {
                        kp: a.kp,
                        ki: a.ki,
                        kd: a.kd,
                    },
                    dt: world.dt,
                    u_max: a.u_max,
                    anti_windup: AntiWindup::Clamping,
                    derivative_filter: a.derivative_filter,
                    coordinate,
                };
                cfg.validate()?;
                Ok(cfg)
            };
            let axes = [
                axis(&p.x, Coordinate::Linear).map_err(under("x"))?,
                axis(&p.y, Coordinate::Linear).map_err(under("y"))?,
                axis(&p.yaw, Coordinate::Angle).map_err(under("yaw"))?,
            ];
            let sp = nalgebra::Vector3::from(p.setpoint);
            Box::new(PidStationKeeping::new(&c.name, axes, sp, tracker).map_err(under("pid"))?)
        }
        ControllerKind::Rhc => {
            let r = c
                .rhc
                .as_ref()
                .ok_or_else(|| missing("rhc", "required for kind = \"rhc\""))?;
            let p = check_planning(&format!("controller {:?}", c.name), planning, world)?;
            // The site's structures unless [planning] has its own.
            let mut problem = p.problem_at_site("planning", hull, &world.obstacles)?;
            problem.model = problem
                .model
                .with_current(believed_current(&c.estimator, world))?;
            problem.mode = r.mode.into();
            let mut settings = p.settings("planning")?;
            if let Some(n) = r.max_iterations {
                settings.max_iterations = n;
                settings
                    .validate()
                    .map_err(|e| rename("rhc.max_iterations", e))?;
            }
            if deadline.is_some() {
                settings.time_budget = deadline;
            }
            Box::new(thaus_sim::RhcController::new(
                &c.name, problem, settings, tracker,
            )?)
        }
    })
}

/// The `[planning]` section an `rhc` controller (`field`) plans: present, at the
/// world's dt, with the world's number of divers; the section.
pub(super) fn check_planning<'a>(
    field: &str,
    planning: Option<&'a PlanningSpec>,
    world: &WorldConfig,
) -> Result<&'a PlanningSpec, InputError> {
    let p = planning.ok_or_else(|| {
        missing(
            "planning",
            format!("{field} (kind = \"rhc\") plans the file's [planning] problem"),
        )
    })?;
    if (p.dt - world.dt).abs() > 1e-12 * world.dt {
        return Err(out_of_range(
            "planning.dt",
            p.dt,
            &format!("= world.dt = {}", compact(world.dt)),
        ));
    }
    if p.divers.len() != world.divers.len() {
        return Err(out_of_range(
            "planning.divers",
            p.divers.len() as f64,
            &format!("= the number of [[divers]], {}", world.divers.len()),
        ));
    }
    Ok(p)
}
