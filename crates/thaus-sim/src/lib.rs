//! The THAUS closed-loop simulator: the true world, its sensors, and the controller
//! trait that every planner implements.
//!
//! # The loop
//!
//! At a fixed step dt, for k = 0, 1, …, K (t_k = k·dt):
//!
//! ```text
//! y_k   = C x_k + γ_k,          γ_k ~ 𝒩(0, V)     if the pose sensor is due (every p steps) and not in a dropout
//! y^D_k = C_D x^D_k + γ^D_k,    γ^D_k ~ 𝒩(0, V_D)  per diver, likewise
//! τ_k   = controller(y_k, y^D_k, τ_{k−1})          the controller sees measurements only
//! x_{k+1}   = f(x_k, sat(τ_k)) + ω_k,  ω_k ~ 𝒩(0, W)   (eq. 22; f the coupled RK4 map or the decoupled channels)
//! x^D_{k+1} = diver model (eqs. 24–25, stationary, goal-directed), a swimmer, or a scripted velocity schedule
//! ```
//!
//! * **Plants** ([`Plant`]): the coupled model of Table IV (paper eqs. 17–22, errata E1–E2)
//!   or the decoupled first-order channel models of Sec. III (Table I), each world axis
//!   and the yaw driven through its own channel, body forces mapped to joystick units
//!   so that a channel at rest accelerates exactly as the coupled model
//!   ([`DecoupledPlant`]).
//! * **Divers** ([`DiverMotion`]): any `thaus-diver` model, a [`Script`] of
//!   piecewise-constant velocities integrated exactly (S4's diver), or a
//!   [`thaus_diver::Swimmer`] (issue 17: an Ornstein–Uhlenbeck speed under a bound, a
//!   wandering heading, turns away from the site's walls and structures).
//! * **Site** (issue 17): optional tank walls ([`WorldConfig::walls`]) and static
//!   structures ([`WorldConfig::obstacles`], `thaus_core::obstacle::Obstacle`). The
//!   swimmer divers stay inside the walls and clear of the structures; a row at which the
//!   robot's disc (radius [`WorldConfig::robot_radius`]) touches a structure is a
//!   structure collision, logged as [`Trajectory::structure_clearance`] and counted by
//!   the campaigns apart from the diver collisions.
//! * **Sensors** ([`Sensor`]): a rate (every `period` steps), Gaussian noise, and
//!   dropout intervals.
//! * **Faults** ([`faults`], issue 7): outlier spikes on a sensor ([`Outliers`]) and a
//!   diver that stops, turns or sprints ([`Manoeuvre`]).
//! * **Noise** (docs/spec.md §3): one ChaCha8 generator per noise source, all keyed by the run's
//!   seed, each on its own ChaCha stream ([`noise_stream`]; ids: vehicle 0, pose sensor 1,
//!   diver i motion 2 + 2i, diver i sensor 3 + 2i; outliers 2³² and 2³² + 1 + i), so that
//!   adding a sensor, a diver or a fault does not change any other source's numbers. With
//!   `noise = false` the truth follows the mean maps and the sensors are exact.
//! * **Reproducibility**: a run depends only on the [`WorldConfig`] and the controller's
//!   settings; [`Trajectory::truth_hash`] (SHA-256 of the f64 bit patterns of the truth
//!   log) is pinned by a golden test.
//!
//! # Controllers
//!
//! [`Controller`] is object safe and sees an [`Observation`]: time, its previous applied
//! command and this step's measurements. It returns a body command and a
//! [`ControlStatus`] (a receding-horizon planner reports its solver outcome there) and
//! may expose its beliefs. [`BeliefTracker`] is the estimation a controller composes:
//! the robot EKF on the coupled model (`thaus-estimation`'s `RobotModel`) and one
//! constant-velocity Kalman filter per diver, each started at its first measurement.
//! Implemented here:
//!
//! * [`PotentialFieldController`] — the potential field of Sec. IV (eqs. 11–16,
//!   `thaus-reactive`) on the filter means, repelled by the site's structures too when
//!   given them ([`PotentialFieldController::with_structures`]: a map of the site, not
//!   a measurement). The EKF is used even with the world's noise
//!   off: with exact measurements it converges to the truth within a few steps, and one
//!   code path serves both cases.
//! * [`PidStationKeeping`] — PID station keeping (Sec. III-B) in the world frame,
//!   rotated into the body frame.
//! * [`RhcController`] — OLRHC or PCLRHC (Sec. V-C–E, eq. 27, `thaus-rhc`) re-planned
//!   every step from the tracker's beliefs, warm-started, first control applied; its
//!   per-step [`PlannerRecord`] (outcome, fallback, iterations, solve time) is logged in
//!   [`Trajectory::planner`]. Infeasible steps apply the planner's flagged fallback, a
//!   planner error a flagged brake command ([`PlanOutcome::Failed`]).
//!
//! Every run also logs the controller's beliefs ([`Trajectory::robot_beliefs`],
//! [`Trajectory::diver_beliefs`]).
//!
//! # Campaigns
//!
//! [`run_campaign`] runs N seeded episodes of a world per controller in parallel (rayon):
//! episode k's seed is [`episode_seed`]`(S, k)` (SplitMix64), results are identical for
//! any thread count, and shards `k ≡ I (mod K)` partition the campaign.
//! [`summarize_campaign`] gives the collision step rate with Wilson, episode-level and
//! Clopper–Pearson intervals (for diver and for structure collisions apart), minimum-separation percentiles, tracking errors, planner
//! outcomes and solve times (see [`campaign`]).
//!
//! # Metrics
//!
//! [`summarize`] gives the smallest true robot–diver distance, the final goal errors
//! (averaged over a final window) and the settling time; [`tracking_metrics`] the three
//! measures of Fig. 13 (peak error, time to return within a band, mean error over the
//! last seconds of a swim).
//!
//! # Example
//!
//! ```
//! use nalgebra::Vector4;
//! use thaus_diver::{Diver, Stationary};
//! use thaus_dynamics::CoupledModel;
//! use thaus_dynamics::coupled::State;
//! use thaus_estimation::{FilterSettings, RobotModel};
//! use thaus_sim::*;
//!
//! let model = CoupledModel::reference();
//! let pose_noise = GaussianNoise::from_std("v", [0.01, 0.01, 0.01])?;
//! let diver_noise = GaussianNoise::from_std("v_d", [0.05, 0.05])?;
//! let world = WorldConfig {
//!     dt: 0.25,
//!     steps: 360,
//!     plant: Plant::Coupled(model),
//!     noise: true,
//!     process_noise: GaussianNoise::from_std("w", [0.002, 0.002, 0.001, 0.005, 0.005, 0.002])?,
//!     initial_robot: State::new(0.3, 2.5, 0.0, 0.0, 0.0, 0.0),
//!     robot_sensor: Sensor::every_step(pose_noise),
//!     divers: vec![DiverConfig {
//!         motion: DiverMotion::Model(Diver::Stationary(Stationary::still(0.25)?)),
//!         initial: Vector4::zeros(),
//!         heading: 0.0,
//!         sensor: Sensor::every_step(diver_noise),
//!     }],
//!     seed: 3,
//!     current: None,
//!     walls: None,
//!     obstacles: Vec::new(),
//!     robot_radius: 0.5,
//! };
//! // The filter's W is wider than the truth's: it must also cover model error.
//! let filter_w = *GaussianNoise::from_std("fw", [0.02, 0.02, 0.01, 0.05, 0.05, 0.02])?.cov();
//! let estimator = EstimatorConfig {
//!     robot: RobotModel::new(model.with_process_noise(filter_w)?, world.robot_measurement_cov())?,
//!     diver: thaus_diver::ConstantVelocity::from_step_covariances(
//!         0.25,
//!         nalgebra::Matrix2::identity() * 0.02f64.powi(2),
//!         world.diver_measurement_cov(0).unwrap(),
//!     )?,
//!     filter: FilterSettings::default(),
//!     robot_velocity_std: [0.05, 0.05, 0.05],
//!     diver_velocity_std: 0.05,
//!     heading_speed_threshold: 0.1,
//! };
//! let tracker = BeliefTracker::new(estimator, &[0.0])?;
//! let mut pf = PotentialFieldController::new(
//!     "plain", thaus_reactive::ReactiveSettings::plain(), 0, tracker)?;
//! let traj = run(&world, &mut pf)?;
//! let goal = GoalGeometry { port_offset: 1.0, lookahead: 1.0, reference: 0 };
//! let s = summarize(&traj, &goal, &SummarySettings {
//!     final_window: 5.0, position_tolerance: 0.1, heading_tolerance: 10f64.to_radians() })?;
//! assert!(s.min_separation > 0.5);          // S3: never within 0.5 m of the diver
//! assert!(s.final_goal_error < 0.1);        // and at the goal on the far side
//! assert_eq!(traj.truth_hash(), run(&world, &mut pf)?.truth_hash()); // reproducible
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod campaign;
mod controller;
mod error;
pub mod faults;
pub mod merge;
mod metrics;
mod rhc;
mod sim;
mod world;

pub use campaign::{
    Campaign, CampaignSettings, ControllerSummary, EpisodeMetrics, EpisodeResult, Shard,
    episode_seed, run_campaign, summarize_campaign,
};
pub use controller::{
    BeliefTracker, ControlOutput, ControlStatus, Controller, EstimatorConfig, MAX_HEADING_STD,
    Observation, PidStationKeeping, PotentialFieldController, REACQUIRE_AFTER,
    RESTART_VELOCITY_STD,
};
pub use error::SimError;
pub use faults::{
    Manoeuvre, ManoeuvreKind, Outliers, RejectionCounter, STREAM_ROBOT_OUTLIERS,
    stream_diver_outliers,
};
pub use metrics::{
    GoalGeometry, Summary, SummarySettings, TrackingMetrics, summarize, tracking_metrics,
};
pub use rhc::{FallbackKind, PlanOutcome, PlannerRecord, RhcController, step_status_name};
pub use sim::{DiverSample, Trajectory, run, run_observed};
/// The estimation crate the controllers use, for callers that build their settings.
pub use thaus_estimation as estimation;
/// The potential-field crate, for callers that build its settings.
pub use thaus_reactive as reactive;
pub use world::{
    DecoupledPlant, DiverConfig, DiverMotion, GaussianNoise, Interval, Plant, STREAM_CURRENT,
    STREAM_ROBOT_SENSOR, STREAM_VEHICLE, Script, Segment, Sensor, WaterCurrent, WorldConfig,
    noise_stream, stream_diver_motion, stream_diver_sensor,
};
