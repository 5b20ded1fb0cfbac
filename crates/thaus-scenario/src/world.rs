//! Closed-loop scenarios (S3, S4, spec §5): the sections `[world]`, `[[divers]]`,
//! `[[controllers]]` and `[metrics]`, and their conversion into `thaus-sim` types.
//!
//! Units are SI (m, s, rad, N, N·m) except `metrics.heading_tolerance_deg`. Every
//! process-noise standard deviation is per step at the reference step 0.25 s and scales
//! with dt (spec §3: variance ∝ dt); measurement standard deviations belong to the
//! sensors and do not scale.
//!
//! * `[world]`: `seed`, `dt`, `duration`, `vehicle` (`"coupled"`: Table IV; or
//!   `"decoupled"`: the Table I channel models driven per world axis, see
//!   [`thaus_sim::DecoupledPlant`]), `substeps` (RK4 substeps of the coupled model),
//!   `noise` (on/off), `process_std` (x, y, ψ, u, v, r), `initial_robot`
//!   (x, y, ψ, u, v, r), and `[world.robot_sensor]` with `period` (steps), `std`
//!   (x, y, ψ), `dropouts` (a list of `[start, end)` times) and, optionally, outliers:
//!   `outlier_probability` (per measurement, in [0, 1]) with `outlier_sigma` (the
//!   spike's length in standard deviations, > 0), both or neither
//!   ([`thaus_sim::Outliers`]).
//! * `[[divers]]`: `kind` (`cv`, `stationary`, `goal`, `scripted`), `initial`
//!   (x, y, ẋ, ẏ), `heading`, `[divers.sensor]` (`period`, `std` (x, y), `dropouts`, and
//!   the optional `outlier_probability`, `outlier_sigma`), and per kind: `process_std`
//!   (cv, goal: W_D on the velocity), `position_jitter_std` (stationary), `goal`,
//!   `nominal_speed`, `relax_time`, `arrival_radius` (goal), `segments` (scripted:
//!   `{ start, end, velocity = [vx, vy] }`, zero velocity outside), and for a `cv` diver
//!   an optional `[divers.manoeuvre]` (`kind` = `"stop"`, `"turn_left"`, `"turn_right"`
//!   or `"sprint"`, `at` in s within the run, `speed` in m/s for a sprint only;
//!   [`thaus_sim::Manoeuvre`]). A key that does not belong to the kind is an error.
//! * `[[controllers]]`: `name`, `kind` (`potential_field`, `pid` or `rhc`), `[controllers.estimator]`
//!   (the controller's own filters: `robot_process_std`, `diver_process_std`,
//!   `robot_velocity_std`, `diver_velocity_std`, `heading_speed_threshold`,
//!   `gate_probability`; the measurement covariances are the sensors'), and the section
//!   of its kind: `[controllers.potential_field]` (every field of
//!   `thaus_reactive::ReactiveSettings` plus `reference_diver`), `[controllers.pid]`
//!   (`setpoint`, and `x`, `y`, `yaw` each with `kp`, `ki`, `kd`, `u_max`,
//!   `derivative_filter`) or `[controllers.rhc]` (`kind = "rhc"`: `mode` = `"ol"` or
//!   `"pcl"`, optional `max_iterations`; the problem is the file's `[planning]`
//!   section, whose `dt` and number of divers must match `[world]` and `[[divers]]`;
//!   S5-CL).
//! * `[metrics]`: the goal geometry the run is judged against (`reference_diver`,
//!   `goal_port_offset`, `goal_lookahead`), `final_window` (s), `position_tolerance` (m),
//!   `heading_tolerance_deg`, `settle_by` (s), and for a swimming reference diver
//!   `return_band` (m) and `swim_window` (s).

use serde::Deserialize;
use thaus_core::InputError;
use thaus_core::validate::{finite, non_negative, open_interval, out_of_range, positive};
use thaus_diver::{ConstantVelocity, Diver, DiverNoise, GoalDirected, GoalParams, Stationary};
use thaus_dynamics::coupled::{CoupledModel, State, VehicleParams};
use thaus_dynamics::pid::{AntiWindup, Coordinate, PidConfig, PidGains};
use thaus_sim::estimation::{FilterSettings, RobotModel};
use thaus_sim::reactive::ReactiveSettings;
use thaus_sim::{
    BeliefTracker, Controller, DecoupledPlant, DiverConfig, DiverMotion, EstimatorConfig,
    GaussianNoise, GoalGeometry, Interval, Manoeuvre, ManoeuvreKind, Outliers, PidStationKeeping,
    Plant, PotentialFieldController, Script, Segment, Sensor, SimError, SummarySettings,
    WorldConfig,
};

use crate::Scenario;

/// The vehicle plant of the truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VehicleKind {
    /// The coupled model of Table IV.
    Coupled,
    /// The decoupled channel models of Table I.
    Decoupled,
}

/// `[world]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldSpec {
    /// Seed of every noise stream.
    pub seed: u64,
    /// Step (s).
    pub dt: f64,
    /// Length of the run (s); a whole number of steps.
    pub duration: f64,
    /// The plant.
    pub vehicle: VehicleKind,
    /// RK4 substeps of the coupled model per step.
    pub substeps: usize,
    /// Whether noise is drawn.
    pub noise: bool,
    /// Process-noise standard deviations of (x, y, ψ, u, v, r) per step at 0.25 s.
    pub process_std: [f64; 6],
    /// Initial robot state (x, y, ψ, u, v, r).
    pub initial_robot: [f64; 6],
    /// The pose sensor.
    pub robot_sensor: PoseSensorSpec,
}

/// `[world.robot_sensor]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSensorSpec {
    /// Steps between measurements.
    pub period: usize,
    /// Noise standard deviations of (x, y, ψ).
    pub std: [f64; 3],
    /// `[start, end)` intervals without measurements (s).
    pub dropouts: Vec<[f64; 2]>,
    /// Probability that a measurement is an outlier (fault injection).
    pub outlier_probability: Option<f64>,
    /// Length of an outlier spike in standard deviations of the noise.
    pub outlier_sigma: Option<f64>,
}

/// `[divers.sensor]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PositionSensorSpec {
    /// Steps between measurements.
    pub period: usize,
    /// Noise standard deviations of (x, y).
    pub std: [f64; 2],
    /// `[start, end)` intervals without measurements (s).
    pub dropouts: Vec<[f64; 2]>,
    /// Probability that a measurement is an outlier (fault injection).
    pub outlier_probability: Option<f64>,
    /// Length of an outlier spike in standard deviations of the noise.
    pub outlier_sigma: Option<f64>,
}

/// What a diver does at its manoeuvre.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ManoeuvreKindSpec {
    /// Stops and holds still.
    Stop,
    /// Turns 90° to its left.
    TurnLeft,
    /// Turns 90° to its right.
    TurnRight,
    /// Swims at `speed` along its direction.
    Sprint,
}

/// `[divers.manoeuvre]`: a sudden change of a `cv` diver's true velocity (fault
/// injection; the robot's models stay constant velocity).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManoeuvreSpec {
    /// What the diver does.
    pub kind: ManoeuvreKindSpec,
    /// When (s), in [0, world.duration].
    pub at: f64,
    /// sprint: the new speed (m/s).
    pub speed: Option<f64>,
}

/// The kind of a diver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DiverKind {
    /// Constant velocity (eqs. 24–25).
    Cv,
    /// Working in place.
    Stationary,
    /// Swimming toward a goal.
    Goal,
    /// A velocity schedule.
    Scripted,
}

/// One velocity segment of a scripted diver.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SegmentSpec {
    /// Start (s).
    pub start: f64,
    /// End (s).
    pub end: f64,
    /// Velocity (m/s).
    pub velocity: [f64; 2],
}

/// `[[divers]]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiverSpec {
    /// The model.
    pub kind: DiverKind,
    /// Initial state (x, y, ẋ, ẏ).
    pub initial: [f64; 4],
    /// Initial heading (rad).
    pub heading: f64,
    /// The robot's sensor of this diver.
    pub sensor: PositionSensorSpec,
    /// cv, goal: W_D standard deviations on the velocity per step at 0.25 s.
    pub process_std: Option<[f64; 2]>,
    /// stationary: position jitter standard deviations per step at 0.25 s.
    pub position_jitter_std: Option<[f64; 2]>,
    /// goal: the goal point.
    pub goal: Option<[f64; 2]>,
    /// goal: nominal speed (m/s).
    pub nominal_speed: Option<f64>,
    /// goal: relaxation time (s).
    pub relax_time: Option<f64>,
    /// goal: arrival radius (m).
    pub arrival_radius: Option<f64>,
    /// scripted: the velocity segments.
    pub segments: Option<Vec<SegmentSpec>>,
    /// cv: a manoeuvre (fault injection).
    pub manoeuvre: Option<ManoeuvreSpec>,
}

/// The kind of a controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// The potential field of Sec. IV.
    PotentialField,
    /// PID station keeping.
    Pid,
    /// Receding-horizon planning, OLRHC or PCLRHC, on the `[planning]` problem.
    Rhc,
}

/// `[controllers.rhc]`: the receding-horizon controller. Its problem (model, horizon,
/// cost, goal, chance constraints, solver) is the file's `[planning]` section, with
/// the mode and optionally the iteration budget replaced by these keys.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RhcSpec {
    /// `"ol"` (OLRHC) or `"pcl"` (PCLRHC).
    pub mode: crate::planning::ModeSpec,
    /// SCP iteration budget per step, replacing `planning.solver.max_iterations`.
    pub max_iterations: Option<usize>,
}

/// `[controllers.estimator]`: the controller's filters.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorSpec {
    /// The robot EKF's process-noise standard deviations (x, y, ψ, u, v, r) per step at
    /// 0.25 s (the filter's own W: it also covers model error).
    pub robot_process_std: [f64; 6],
    /// The diver filters' W_D standard deviations per step at 0.25 s.
    pub diver_process_std: [f64; 2],
    /// Prior standard deviations of (u, v, r) at the first pose measurement.
    pub robot_velocity_std: [f64; 3],
    /// Prior standard deviation of a diver's velocity at its first measurement.
    pub diver_velocity_std: f64,
    /// Estimated speed below which a diver's estimated heading is kept (m/s).
    pub heading_speed_threshold: f64,
    /// Probability of the χ² innovation gate, in (0, 1).
    pub gate_probability: f64,
}

/// `[controllers.potential_field]`: [`ReactiveSettings`] and the reference diver.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct PotentialFieldSpec {
    /// Index of the diver the goal is relative to.
    pub reference_diver: usize,
    pub zeta: [f64; 3],
    pub eta: f64,
    pub q_star: f64,
    pub attractive_off_radius: f64,
    pub integral_off_radius: f64,
    pub min_distance: f64,
    pub goal_port_offset: f64,
    pub goal_lookahead: f64,
    pub damping: [f64; 3],
    pub zeta_v: [f64; 3],
    pub zeta_int: [f64; 3],
    pub integral_limit: [f64; 3],
    pub tau_max: [f64; 3],
}

impl PotentialFieldSpec {
    /// The settings.
    pub fn settings(&self) -> ReactiveSettings {
        ReactiveSettings {
            zeta: self.zeta,
            eta: self.eta,
            q_star: self.q_star,
            attractive_off_radius: self.attractive_off_radius,
            integral_off_radius: self.integral_off_radius,
            min_distance: self.min_distance,
            goal_port_offset: self.goal_port_offset,
            goal_lookahead: self.goal_lookahead,
            damping: self.damping,
            zeta_v: self.zeta_v,
            zeta_int: self.zeta_int,
            integral_limit: self.integral_limit,
            tau_max: self.tau_max,
        }
    }
}

/// One PID axis of `[controllers.pid]` (force units: N/m, N/(m·s), N·s/m; N·m per rad
/// for yaw).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidAxisSpec {
    /// Proportional gain.
    pub kp: f64,
    /// Integral gain.
    pub ki: f64,
    /// Derivative gain.
    pub kd: f64,
    /// Output limit.
    pub u_max: f64,
    /// Derivative filter time constant (s).
    pub derivative_filter: f64,
}

/// `[controllers.pid]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidSpec {
    /// The pose held (x, y, ψ).
    pub setpoint: [f64; 3],
    /// World x.
    pub x: PidAxisSpec,
    /// World y.
    pub y: PidAxisSpec,
    /// Yaw.
    pub yaw: PidAxisSpec,
}

/// `[[controllers]]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    /// Name, unique in the file (`thaus run --controller NAME`).
    pub name: String,
    /// Which controller.
    pub kind: ControllerKind,
    /// Its filters.
    pub estimator: EstimatorSpec,
    /// For `kind = "potential_field"`.
    pub potential_field: Option<PotentialFieldSpec>,
    /// For `kind = "pid"`.
    pub pid: Option<PidSpec>,
    /// For `kind = "rhc"`.
    pub rhc: Option<RhcSpec>,
}

/// `[metrics]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MetricsSpec {
    /// The diver the goal is relative to.
    pub reference_diver: usize,
    /// Goal distance to the diver's port side (m).
    pub goal_port_offset: f64,
    /// Distance ahead of the diver the goal heading looks at (m).
    pub goal_lookahead: f64,
    /// Window at the end over which the final errors are averaged (s).
    pub final_window: f64,
    /// Position tolerance (m).
    pub position_tolerance: f64,
    /// Heading tolerance (degrees).
    pub heading_tolerance_deg: f64,
    /// Time by which the run must have settled (s).
    pub settle_by: f64,
    /// Band of "returned" after a diver starts swimming (m).
    pub return_band: f64,
    /// Window at the end of a swim over which the mean error is taken (s).
    pub swim_window: f64,
}

/// A validated closed-loop scenario, converted.
#[derive(Debug, Clone)]
pub struct ClosedLoop {
    /// The truth.
    pub world: WorldConfig,
    /// The goal the run is judged against.
    pub goal: GoalGeometry,
    /// How the end of the run is judged.
    pub summary: SummarySettings,
    /// Time by which the run must have settled (s).
    pub settle_by: f64,
    /// The reference diver's swim [start, stop), if it is scripted with segments.
    pub swim: Option<(f64, f64)>,
    /// Band of "returned" (m).
    pub return_band: f64,
    /// Window at the end of the swim (s).
    pub swim_window: f64,
    controllers: Vec<ControllerSpec>,
    planning: Option<crate::PlanningSpec>,
}

impl ClosedLoop {
    /// The controller names, in file order.
    pub fn controller_names(&self) -> Vec<&str> {
        self.controllers.iter().map(|c| c.name.as_str()).collect()
    }

    /// A fresh controller: `name`, or the first one of the file with `None`.
    ///
    /// # Errors
    /// No controller of that name, or (not after [`crate::load`]) bad settings.
    pub fn controller(&self, name: Option<&str>) -> Result<Box<dyn Controller>, SimError> {
        build_controller(self.spec(name)?, &self.world, self.planning.as_ref())
    }

    /// A fresh copy of the belief tracker of controller `name` (the first with `None`):
    /// the same filters and gates, so that fed the observations the controller sees it
    /// holds the controller's beliefs and refuses the same measurements — what
    /// [`thaus_sim::RejectionCounter`] needs to count the gate's rejections.
    ///
    /// # Errors
    /// No controller of that name, or (not after [`crate::load`]) bad settings.
    pub fn belief_tracker(&self, name: Option<&str>) -> Result<BeliefTracker, SimError> {
        build_tracker(self.spec(name)?, &self.world)
    }

    /// Controller `name` wrapped in a [`thaus_sim::RejectionCounter`] that adds its
    /// filters' gate rejections to `counter`.
    ///
    /// # Errors
    /// As [`ClosedLoop::controller`].
    pub fn counted_controller(
        &self,
        name: Option<&str>,
        counter: std::sync::Arc<std::sync::atomic::AtomicU64>,
    ) -> Result<Box<dyn Controller>, SimError> {
        Ok(Box::new(thaus_sim::RejectionCounter::new(
            self.controller(name)?,
            self.belief_tracker(name)?,
            counter,
        )))
    }

    fn spec(&self, name: Option<&str>) -> Result<&ControllerSpec, SimError> {
        Ok(match name {
            None => self.controllers.first(),
            Some(n) => self.controllers.iter().find(|c| c.name == n),
        }
        .ok_or_else(|| InputError::Invalid {
            field: "controllers".into(),
            value: format!("{:?}", name.unwrap_or("")),
            reason: format!(
                "no such controller; the file has {:?}",
                self.controller_names()
            ),
        })?)
    }

    /// The combined collision radius R (m): the `[planning]` section's robot and diver
    /// radii if the file has one, else spec §3's 0.5 m + 0.5 m.
    pub fn collision_radius(&self) -> f64 {
        self.planning.as_ref().map_or(
            thaus_core::params::ROBOT_RADIUS + thaus_core::params::DIVER_RADIUS,
            |p| p.robot_radius + p.diver_radius,
        )
    }

    /// The same scenario on another plant (the decoupled run of S3).
    pub fn with_vehicle(&self, vehicle: VehicleKind) -> Result<Self, SimError> {
        let mut c = self.clone();
        let model = coupled_of(&self.world)?;
        c.world.plant = plant(vehicle, &model)?;
        Ok(c)
    }
}

fn coupled_of(world: &WorldConfig) -> Result<CoupledModel, SimError> {
    Ok(match world.plant {
        Plant::Coupled(m) => m,
        _ => CoupledModel::new(VehicleParams::table_iv(), world.dt, 1)?,
    })
}

fn plant(kind: VehicleKind, model: &CoupledModel) -> Result<Plant, SimError> {
    Ok(match kind {
        VehicleKind::Coupled => Plant::Coupled(*model),
        VehicleKind::Decoupled => Plant::Decoupled(DecoupledPlant::table_i(model)?),
    })
}

/// `diag(σ²)` scaled from 0.25 s to `dt`.
fn process<const N: usize>(
    field: &str,
    std: [f64; N],
    dt: f64,
) -> Result<GaussianNoise<N>, InputError> {
    non_negative_all(field, &std)?;
    let s = (dt / thaus_core::params::DT_REF).sqrt();
    GaussianNoise::from_std(field, std.map(|x| x * s))
}

fn dropouts(field: &str, d: &[[f64; 2]]) -> Result<Vec<Interval>, InputError> {
    d.iter()
        .enumerate()
        .map(|(i, [a, b])| {
            let iv = Interval { start: *a, end: *b };
            iv.validate(&format!("{field}.dropouts[{i}]"))?;
            Ok(iv)
        })
        .collect()
}

/// The outliers of the sensor `field` (`field.outlier_probability` with
/// `field.outlier_sigma`): both or neither.
fn outliers(
    field: &str,
    probability: Option<f64>,
    sigma: Option<f64>,
) -> Result<Option<Outliers>, InputError> {
    let o = match (probability, sigma) {
        (None, None) => return Ok(None),
        (Some(probability), Some(sigma)) => Outliers { probability, sigma },
        (p, _) => {
            let (missing, given) = if p.is_some() {
                ("outlier_sigma", "outlier_probability")
            } else {
                ("outlier_probability", "outlier_sigma")
            };
            return Err(InputError::Invalid {
                field: format!("{field}.{missing}"),
                value: "missing".into(),
                reason: format!("required with {field}.{given}"),
            });
        }
    };
    o.validate(field)?;
    Ok(Some(o))
}

fn positive_std<const N: usize>(field: &str, std: &[f64; N]) -> Result<(), InputError> {
    for (i, s) in std.iter().enumerate() {
        crate::std_dev(&format!("{field}[{i}]"), *s, false)?;
    }
    Ok(())
}

/// Standard deviations that may be 0 (no noise).
fn non_negative_all(field: &str, v: &[f64]) -> Result<(), InputError> {
    for (i, s) in v.iter().enumerate() {
        crate::std_dev(&format!("{field}[{i}]"), *s, true)?;
    }
    Ok(())
}

/// Prefixes the field of an error with `path.` (for errors of the lower crates, which
/// name the field alone).
fn prefixed(path: &str, e: SimError) -> InputError {
    let full = |f: String| {
        if f.starts_with(path) {
            f
        } else {
            format!("{path}.{f}")
        }
    };
    let e = match e {
        SimError::Input(e) => e,
        SimError::Dynamics(thaus_dynamics::DynamicsError::Input(e)) => e,
        SimError::Diver(thaus_diver::DiverError::Input(e)) => e,
        SimError::Estimation(thaus_sim::estimation::EstimationError::Input(e)) => e,
        SimError::Reactive(thaus_sim::reactive::ReactiveError::Input(e)) => e,
        SimError::Rhc(thaus_rhc::RhcError::Input(e)) => e,
        other => {
            return InputError::Invalid {
                field: path.to_owned(),
                value: String::new(),
                reason: other.to_string(),
            };
        }
    };
    e.map_field(|f| full(f.to_owned()))
}

/// `e` with its field renamed to `field` (for an error of a lower crate about a value
/// this file gave under another key).
fn rename(field: &str, e: InputError) -> InputError {
    e.map_field(|_| field.to_owned())
}

fn diag2(std: [f64; 2]) -> nalgebra::Matrix2<f64> {
    nalgebra::Matrix2::from_diagonal(&nalgebra::Vector2::new(std[0] * std[0], std[1] * std[1]))
}

fn must<T>(field: &str, kind: &str, v: &Option<T>) -> Result<(), InputError> {
    match v {
        Some(_) => Ok(()),
        None => Err(InputError::Invalid {
            field: field.into(),
            value: "missing".into(),
            reason: format!("required for kind = \"{kind}\""),
        }),
    }
}

fn must_not<T>(field: &str, kind: &str, v: &Option<T>) -> Result<(), InputError> {
    match v {
        None => Ok(()),
        Some(_) => Err(InputError::Invalid {
            field: field.into(),
            value: "given".into(),
            reason: format!("does not apply to kind = \"{kind}\""),
        }),
    }
}

fn build_diver(f: &str, d: &DiverSpec, dt: f64, duration: f64) -> Result<DiverConfig, InputError> {
    for (i, v) in d.initial.iter().enumerate() {
        finite(&format!("{f}.initial[{i}]"), *v)?;
    }
    finite(&format!("{f}.heading"), d.heading)?;
    let sf = format!("{f}.sensor");
    if d.sensor.period == 0 {
        return Err(out_of_range(&format!("{sf}.period"), 0.0, ">= 1"));
    }
    positive_std(&format!("{sf}.std"), &d.sensor.std)?;
    let sensor = Sensor {
        period: d.sensor.period,
        noise: GaussianNoise::from_std(&format!("{sf}.std"), d.sensor.std)?,
        dropouts: dropouts(&sf, &d.sensor.dropouts)?,
        outliers: outliers(&sf, d.sensor.outlier_probability, d.sensor.outlier_sigma)?,
    };
    let kind = match d.kind {
        DiverKind::Cv => "cv",
        DiverKind::Stationary => "stationary",
        DiverKind::Goal => "goal",
        DiverKind::Scripted => "scripted",
    };
    let is = |k: DiverKind| d.kind == k;
    let field = |k: &str| format!("{f}.{k}");
    let moving = is(DiverKind::Cv) || is(DiverKind::Goal);
    let check = |name: &str, present: bool, v_some: bool| -> Result<(), InputError> {
        if present {
            if !v_some {
                must::<()>(&field(name), kind, &None)?;
            }
        } else if v_some {
            must_not(&field(name), kind, &Some(()))?;
        }
        Ok(())
    };
    check("process_std", moving, d.process_std.is_some())?;
    check(
        "position_jitter_std",
        is(DiverKind::Stationary),
        d.position_jitter_std.is_some(),
    )?;
    for (name, v) in [
        ("goal", d.goal.is_some()),
        ("nominal_speed", d.nominal_speed.is_some()),
        ("relax_time", d.relax_time.is_some()),
        ("arrival_radius", d.arrival_radius.is_some()),
    ] {
        check(name, is(DiverKind::Goal), v)?;
    }
    check("segments", is(DiverKind::Scripted), d.segments.is_some())?;
    // A manoeuvre is a fault of the constant-velocity model the robot assumes.
    if !is(DiverKind::Cv) {
        must_not(&field("manoeuvre"), kind, &d.manoeuvre)?;
    }
    let manoeuvre = d
        .manoeuvre
        .map(|m| manoeuvre(&field("manoeuvre"), &m, duration))
        .transpose()?;
    let v_d = diag2(d.sensor.std);
    let pre = |e: thaus_diver::DiverError| prefixed(f, SimError::Diver(e));
    let motion = match d.kind {
        DiverKind::Cv | DiverKind::Goal => {
            let w = d.process_std.unwrap_or_default();
            non_negative_all(&field("process_std"), &w)?;
            let noise = DiverNoise { w_d: diag2(w), v_d };
            if is(DiverKind::Cv) {
                let model =
                    Diver::ConstantVelocity(ConstantVelocity::new(dt, &noise).map_err(pre)?);
                match manoeuvre {
                    Some(manoeuvre) => DiverMotion::Manoeuvring { model, manoeuvre },
                    None => DiverMotion::Model(model),
                }
            } else {
                let g = d.goal.unwrap_or_default();
                let p = GoalParams {
                    goal: nalgebra::Vector2::new(g[0], g[1]),
                    nominal_speed: d.nominal_speed.unwrap_or_default(),
                    relax_time: d.relax_time.unwrap_or_default(),
                    arrival_radius: d.arrival_radius.unwrap_or_default(),
                };
                DiverMotion::Model(Diver::GoalDirected(
                    GoalDirected::new(dt, &p, &noise).map_err(pre)?,
                ))
            }
        }
        DiverKind::Stationary => {
            let j = d.position_jitter_std.unwrap_or_default();
            non_negative_all(&field("position_jitter_std"), &j)?;
            DiverMotion::Model(Diver::Stationary(
                Stationary::new(dt, diag2(j), v_d).map_err(pre)?,
            ))
        }
        DiverKind::Scripted => {
            let segs = d.segments.clone().unwrap_or_default();
            let script = Script::new(
                f,
                segs.iter()
                    .map(|s| Segment {
                        start: s.start,
                        end: s.end,
                        velocity: nalgebra::Vector2::new(s.velocity[0], s.velocity[1]),
                    })
                    .collect(),
            )?;
            let v0 = script.velocity(0.0);
            for (i, (given, script)) in [d.initial[2], d.initial[3]]
                .iter()
                .zip([v0.x, v0.y])
                .enumerate()
            {
                if *given != script {
                    return Err(InputError::Invalid {
                        field: format!("{f}.initial[{}]", 2 + i),
                        value: given.to_string(),
                        reason: format!(
                            "a scripted diver's initial velocity is its script's at t = 0, {script}"
                        ),
                    });
                }
            }
            DiverMotion::Scripted(script)
        }
    };
    Ok(DiverConfig {
        motion,
        initial: nalgebra::Vector4::from(d.initial),
        heading: d.heading,
        sensor,
    })
}

/// `[divers.manoeuvre]` (`field`) of a run of `duration` s.
fn manoeuvre(field: &str, m: &ManoeuvreSpec, duration: f64) -> Result<Manoeuvre, InputError> {
    let speed = format!("{field}.speed");
    let kind = match (m.kind, m.speed) {
        (ManoeuvreKindSpec::Sprint, Some(v)) => ManoeuvreKind::Sprint { speed: v },
        (ManoeuvreKindSpec::Sprint, None) => {
            return Err(InputError::Invalid {
                field: speed,
                value: "missing".into(),
                reason: "required for kind = \"sprint\"".into(),
            });
        }
        (_, Some(_)) => {
            return Err(InputError::Invalid {
                field: speed,
                value: "given".into(),
                reason: "only a sprint (kind = \"sprint\") has a speed".into(),
            });
        }
        (ManoeuvreKindSpec::Stop, None) => ManoeuvreKind::Stop,
        (ManoeuvreKindSpec::TurnLeft, None) => ManoeuvreKind::TurnLeft,
        (ManoeuvreKindSpec::TurnRight, None) => ManoeuvreKind::TurnRight,
    };
    let out = Manoeuvre { kind, at: m.at };
    out.validate(field)?;
    if m.at > duration {
        return Err(out_of_range(
            &format!("{field}.at"),
            m.at,
            &format!("<= world.duration = {duration} (the run ends before)"),
        ));
    }
    Ok(out)
}

fn build_world(w: &WorldSpec, divers: &[DiverSpec]) -> Result<WorldConfig, InputError> {
    positive("world.dt", w.dt)?;
    if w.dt > crate::MAX_DT {
        return Err(out_of_range(
            "world.dt",
            w.dt,
            &format!("<= {} s", crate::MAX_DT),
        ));
    }
    positive("world.duration", w.duration)?;
    let steps = (w.duration / w.dt).round();
    if (steps * w.dt - w.duration).abs() > 1e-9 * w.duration.max(1.0) {
        return Err(InputError::Invalid {
            field: "world.duration".into(),
            value: w.duration.to_string(),
            reason: format!("must be a whole number of steps of world.dt = {}", w.dt),
        });
    }
    // The log of a run is held in memory: bound its size (see MAX_DIVER_STEPS).
    let per_step = divers.len().max(1) as f64;
    if steps * per_step > crate::MAX_DIVER_STEPS {
        return Err(out_of_range(
            "world.duration",
            w.duration,
            &format!(
                "at most {} steps × divers (here {steps:.0} steps of {} s × {per_step} divers)",
                crate::MAX_DIVER_STEPS,
                w.dt
            ),
        ));
    }
    if w.substeps == 0 || w.substeps > crate::MAX_SUBSTEPS {
        return Err(out_of_range(
            "world.substeps",
            w.substeps as f64,
            &format!("an integer in [1, {}]", crate::MAX_SUBSTEPS),
        ));
    }
    for (i, v) in w.initial_robot.iter().enumerate() {
        finite(&format!("world.initial_robot[{i}]"), *v)?;
    }
    let model = CoupledModel::new(VehicleParams::table_iv(), w.dt, w.substeps)
        .map_err(|e| prefixed("world", e.into()))?;
    let rs = &w.robot_sensor;
    if rs.period == 0 {
        return Err(out_of_range("world.robot_sensor.period", 0.0, ">= 1"));
    }
    positive_std("world.robot_sensor.std", &rs.std)?;
    let mut initial = State::from(w.initial_robot);
    initial[2] = thaus_core::angle::wrap(initial[2]);
    let world = WorldConfig {
        dt: w.dt,
        steps: steps as usize,
        plant: plant(w.vehicle, &model).map_err(|e| prefixed("world", e))?,
        noise: w.noise,
        process_noise: process("world.process_std", w.process_std, w.dt)?,
        initial_robot: initial,
        robot_sensor: Sensor {
            period: rs.period,
            noise: GaussianNoise::from_std("world.robot_sensor.std", rs.std)?,
            dropouts: dropouts("world.robot_sensor", &rs.dropouts)?,
            outliers: outliers(
                "world.robot_sensor",
                rs.outlier_probability,
                rs.outlier_sigma,
            )?,
        },
        divers: divers
            .iter()
            .enumerate()
            .map(|(i, d)| build_diver(&format!("divers[{i}]"), d, w.dt, w.duration))
            .collect::<Result<_, _>>()?,
        seed: w.seed,
    };
    world.validate().map_err(|e| prefixed("world", e))?;
    Ok(world)
}

/// The belief tracker of controller `c`: its `[controllers.estimator]` filters on the
/// world's sensors.
fn build_tracker(c: &ControllerSpec, world: &WorldConfig) -> Result<BeliefTracker, SimError> {
    let e = &c.estimator;
    let model = coupled_of(world)?;
    let robot = RobotModel::new(
        model.with_process_noise(
            *process("estimator.robot_process_std", e.robot_process_std, world.dt)?.cov(),
        )?,
        world.robot_measurement_cov(),
    )?;
    let v_d = world
        .diver_measurement_cov(0)
        .unwrap_or_else(nalgebra::Matrix2::identity);
    non_negative_all("estimator.diver_process_std", &e.diver_process_std)?;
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
    BeliefTracker::new(config, &headings)
}

fn build_controller(
    c: &ControllerSpec,
    world: &WorldConfig,
    planning: Option<&crate::PlanningSpec>,
) -> Result<Box<dyn Controller>, SimError> {
    let tracker = build_tracker(c, world)?;
    Ok(match c.kind {
        ControllerKind::PotentialField => {
            let p = c
                .potential_field
                .as_ref()
                .ok_or_else(|| InputError::Invalid {
                    field: "potential_field".into(),
                    value: "missing".into(),
                    reason: "required for kind = \"potential_field\"".into(),
                })?;
            Box::new(
                PotentialFieldController::new(&c.name, p.settings(), p.reference_diver, tracker)
                    .map_err(|e| SimError::Input(prefixed("potential_field", e)))?,
            )
        }
        ControllerKind::Pid => {
            let p = c.pid.as_ref().ok_or_else(|| InputError::Invalid {
                field: "pid".into(),
                value: "missing".into(),
                reason: "required for kind = \"pid\"".into(),
            })?;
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
                axis(&p.x, Coordinate::Linear).map_err(|e| SimError::Input(prefixed("x", e)))?,
                axis(&p.y, Coordinate::Linear).map_err(|e| SimError::Input(prefixed("y", e)))?,
                axis(&p.yaw, Coordinate::Angle).map_err(|e| SimError::Input(prefixed("yaw", e)))?,
            ];
            let sp = nalgebra::Vector3::from(p.setpoint);
            Box::new(
                PidStationKeeping::new(&c.name, axes, sp, tracker)
                    .map_err(|e| SimError::Input(prefixed("pid", e)))?,
            )
        }
        ControllerKind::Rhc => {
            let r = c.rhc.as_ref().ok_or_else(|| InputError::Invalid {
                field: "rhc".into(),
                value: "missing".into(),
                reason: "required for kind = \"rhc\"".into(),
            })?;
            let p = planning.ok_or_else(|| InputError::Invalid {
                field: "planning".into(),
                value: "missing".into(),
                reason: "a controller of kind = \"rhc\" plans the file's [planning] problem".into(),
            })?;
            let mut problem = p.problem("planning")?;
            problem.mode = r.mode.into();
            let mut settings = p.settings("planning")?;
            if let Some(n) = r.max_iterations {
                settings.max_iterations = n;
                settings
                    .validate()
                    .map_err(|e| rename("rhc.max_iterations", e))?;
            }
            if (problem.model.dt() - world.dt).abs() > 1e-12 * world.dt {
                return Err(out_of_range(
                    "planning.dt",
                    problem.model.dt(),
                    &format!("= world.dt = {}", world.dt),
                )
                .into());
            }
            if problem.divers.len() != world.divers.len() {
                return Err(out_of_range(
                    "planning.divers",
                    problem.divers.len() as f64,
                    &format!("= the number of [[divers]], {}", world.divers.len()),
                )
                .into());
            }
            Box::new(thaus_sim::RhcController::new(
                &c.name, problem, settings, tracker,
            )?)
        }
    })
}

/// The `[planning]` section an `rhc` controller (`field`) plans: present, at the
/// world's dt, with the world's number of divers.
fn check_planning(
    field: &str,
    planning: Option<&crate::PlanningSpec>,
    world: &WorldConfig,
) -> Result<(), InputError> {
    let p = planning.ok_or_else(|| InputError::Invalid {
        field: "planning".into(),
        value: "missing".into(),
        reason: format!("{field} (kind = \"rhc\") plans the file's [planning] problem"),
    })?;
    if (p.dt - world.dt).abs() > 1e-12 * world.dt {
        return Err(out_of_range(
            "planning.dt",
            p.dt,
            &format!("= world.dt = {}", world.dt),
        ));
    }
    if p.divers.len() != world.divers.len() {
        return Err(out_of_range(
            "planning.divers",
            p.divers.len() as f64,
            &format!("= the number of [[divers]], {}", world.divers.len()),
        ));
    }
    Ok(())
}

/// Validates the closed-loop sections of `s` (all four or none), naming the full key.
pub(crate) fn validate_sections(s: &Scenario) -> Result<(), InputError> {
    let present = [
        s.world.is_some(),
        s.divers.is_some(),
        s.controllers.is_some(),
        s.metrics.is_some(),
    ];
    if present.iter().all(|p| !p) {
        return Ok(());
    }
    for (name, p) in ["world", "divers", "controllers", "metrics"]
        .iter()
        .zip(present)
    {
        if !p {
            return Err(InputError::Invalid {
                field: (*name).into(),
                value: "missing".into(),
                reason: "a closed-loop scenario needs [world], [[divers]], [[controllers]] and [metrics]".into(),
            });
        }
    }
    build(s).map(|_| ())
}

fn build(s: &Scenario) -> Result<ClosedLoop, InputError> {
    let (Some(w), Some(divers), Some(controllers), Some(m)) =
        (&s.world, &s.divers, &s.controllers, &s.metrics)
    else {
        return Err(InputError::Invalid {
            field: "world".into(),
            value: "missing".into(),
            reason: "not a closed-loop scenario".into(),
        });
    };
    if divers.is_empty() {
        return Err(InputError::Invalid {
            field: "divers".into(),
            value: "[]".into(),
            reason: "at least one diver is needed: the goal is relative to one".into(),
        });
    }
    let world = build_world(w, divers)?;
    if controllers.is_empty() {
        return Err(InputError::Invalid {
            field: "controllers".into(),
            value: "[]".into(),
            reason: "at least one controller is needed".into(),
        });
    }
    for (i, c) in controllers.iter().enumerate() {
        let f = format!("controllers[{i}]");
        if c.name.trim().is_empty() {
            return Err(InputError::Invalid {
                field: format!("{f}.name"),
                value: format!("{:?}", c.name),
                reason: "must not be empty".into(),
            });
        }
        if controllers[..i].iter().any(|o| o.name == c.name) {
            return Err(InputError::Invalid {
                field: format!("{f}.name"),
                value: format!("{:?}", c.name),
                reason: "names must be unique".into(),
            });
        }
        match c.kind {
            ControllerKind::PotentialField => {
                must(
                    &format!("{f}.potential_field"),
                    "potential_field",
                    &c.potential_field,
                )?;
                must_not(&format!("{f}.pid"), "potential_field", &c.pid)?;
                must_not(&format!("{f}.rhc"), "potential_field", &c.rhc)?;
            }
            ControllerKind::Pid => {
                must(&format!("{f}.pid"), "pid", &c.pid)?;
                must_not(&format!("{f}.potential_field"), "pid", &c.potential_field)?;
                must_not(&format!("{f}.rhc"), "pid", &c.rhc)?;
            }
            ControllerKind::Rhc => {
                must(&format!("{f}.rhc"), "rhc", &c.rhc)?;
                must_not(&format!("{f}.potential_field"), "rhc", &c.potential_field)?;
                must_not(&format!("{f}.pid"), "rhc", &c.pid)?;
                check_planning(&f, s.planning.as_ref(), &world)?;
            }
        }
        if let Some(p) = &c.potential_field
            && p.reference_diver >= divers.len()
        {
            return Err(out_of_range(
                &format!("{f}.potential_field.reference_diver"),
                p.reference_diver as f64,
                &format!("< the number of divers, {}", divers.len()),
            ));
        }
        build_controller(c, &world, s.planning.as_ref()).map_err(|e| prefixed(&f, e))?;
    }
    if m.reference_diver >= divers.len() {
        return Err(out_of_range(
            "metrics.reference_diver",
            m.reference_diver as f64,
            &format!("< the number of divers, {}", divers.len()),
        ));
    }
    finite("metrics.goal_port_offset", m.goal_port_offset)?;
    non_negative("metrics.goal_lookahead", m.goal_lookahead)?;
    positive("metrics.heading_tolerance_deg", m.heading_tolerance_deg)?;
    non_negative("metrics.settle_by", m.settle_by)?;
    positive("metrics.return_band", m.return_band)?;
    positive("metrics.swim_window", m.swim_window)?;
    let summary = SummarySettings {
        final_window: m.final_window,
        position_tolerance: m.position_tolerance,
        heading_tolerance: m.heading_tolerance_deg.to_radians(),
    };
    summary.validate().map_err(|e| prefixed("metrics", e))?;
    let swim = match &world.divers[m.reference_diver].motion {
        DiverMotion::Scripted(s) => s.span(),
        _ => None,
    };
    Ok(ClosedLoop {
        world,
        goal: GoalGeometry {
            port_offset: m.goal_port_offset,
            lookahead: m.goal_lookahead,
            reference: m.reference_diver,
        },
        summary,
        settle_by: m.settle_by,
        swim,
        return_band: m.return_band,
        swim_window: m.swim_window,
        controllers: controllers.clone(),
        planning: s.planning.clone(),
    })
}

impl Scenario {
    /// The closed-loop part of the scenario, converted; `None` if the file has no
    /// `[world]`.
    ///
    /// # Errors
    /// Only for a `Scenario` that did not come through [`crate::load`] or
    /// [`crate::parse`] (which validate it).
    pub fn closed_loop(&self) -> Result<Option<ClosedLoop>, InputError> {
        if self.world.is_none() {
            return Ok(None);
        }
        build(self).map(Some)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::{Path, PathBuf};
    use thaus_sim::{run, summarize, tracking_metrics};

    fn data(file: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../data/scenarios")
            .join(file)
    }

    fn closed_loop(file: &str) -> ClosedLoop {
        crate::load(data(file))
            .unwrap()
            .closed_loop()
            .unwrap()
            .unwrap()
    }

    #[test]
    fn s3_clears_the_diver_and_settles_at_the_goal_on_both_plants() {
        let s3 = closed_loop("s3_static_diver.toml");
        for v in [VehicleKind::Coupled, VehicleKind::Decoupled] {
            let c = s3.with_vehicle(v).unwrap();
            let mut ctl = c.controller(None).unwrap();
            let t = run(&c.world, ctl.as_mut()).unwrap();
            let s = summarize(&t, &c.goal, &c.summary).unwrap();
            assert!(s.min_separation > 0.5, "{v:?}: {s:?}");
            assert!(s.final_goal_error <= 0.1, "{v:?}: {s:?}");
            assert!(s.final_heading_error <= 10f64.to_radians(), "{v:?}: {s:?}");
            let settled = s.settling_time.expect("settled");
            assert!(settled <= c.settle_by, "{v:?}: {s:?}");
            // The robot went around the diver: it started at y = 2.5 and ends near −1.
            assert!(t.robot.last().unwrap()[1] < -0.8);
        }
    }

    #[test]
    fn s4_improved_field_beats_the_plain_one_on_all_three_measures() {
        let s4 = closed_loop("s4_moving_diver.toml");
        assert_eq!(s4.controller_names(), ["plain", "improved"]);
        let (a, b) = s4.swim.unwrap();
        assert_eq!((a, b), (5.0, 35.0));
        let m = |name| {
            let mut ctl = s4.controller(Some(name)).unwrap();
            let t = run(&s4.world, ctl.as_mut()).unwrap();
            tracking_metrics(&t, &s4.goal, a, b, s4.return_band, s4.swim_window).unwrap()
        };
        let (plain, improved) = (m("plain"), m("improved"));
        assert!(
            improved.peak_error < plain.peak_error,
            "{plain:?} {improved:?}"
        );
        let never = f64::INFINITY;
        assert!(
            improved.return_time.unwrap_or(never) < plain.return_time.unwrap_or(never),
            "{plain:?} {improved:?}"
        );
        assert!(
            improved.return_time.unwrap() < b - a,
            "returns while the diver swims"
        );
        assert!(
            improved.swim_mean_error < plain.swim_mean_error,
            "{plain:?} {improved:?}"
        );
    }

    fn err(text: &str) -> String {
        crate::parse(Path::new("x.toml"), text)
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn bad_closed_loop_values_name_the_full_key() {
        let s3 = std::fs::read_to_string(data("s3_static_diver.toml")).unwrap();
        for (from, to, key) in [
            ("dt = 0.25", "dt = -0.25", "world.dt"),
            ("duration = 90.0", "duration = 90.1", "world.duration"),
            (
                "period = 1                  # every",
                "period = 0 #",
                "world.robot_sensor.period",
            ),
            (
                "std = [0.05, 0.05]",
                "std = [0.05, 0.0]",
                "divers[0].sensor.std[1]",
            ),
            (
                "eta = 100.0",
                "eta = -1.0",
                "controllers[0].potential_field.eta",
            ),
            (
                "gate_probability = 0.9999",
                "gate_probability = 1.5",
                "controllers[0].estimator.gate_probability",
            ),
            (
                "dropouts = []\n\n[[divers]]",
                "dropouts = [[2.0, 1.0]]\n\n[[divers]]",
                "world.robot_sensor.dropouts[0].end",
            ),
            (
                "position_jitter_std = [0.0, 0.0]",
                "goal = [1.0, 2.0]",
                "divers[0].position_jitter_std",
            ),
            (
                "reference_diver = 0\nzeta",
                "reference_diver = 3\nzeta",
                "controllers[0].potential_field.reference_diver",
            ),
            (
                "heading_tolerance_deg = 10.0",
                "heading_tolerance_deg = 0.0",
                "metrics.heading_tolerance_deg",
            ),
        ] {
            assert!(s3.contains(from), "{from}");
            let msg = err(&s3.replacen(from, to, 1));
            assert!(msg.contains(key), "{key}: {msg}");
            assert!(!msg.contains('\n'));
        }
        let msg = err(&s3.replacen("eta = 100.0", "eta = 100.0\nbogus = 1", 1));
        assert!(msg.contains("bogus"), "{msg}");
        let msg = err(&s3.replacen("[metrics]", "[nometrics]", 1));
        assert!(msg.contains("nometrics"), "{msg}");
    }

    #[test]
    fn a_scripted_diver_must_start_at_its_scripts_velocity() {
        let s4 = std::fs::read_to_string(data("s4_moving_diver.toml")).unwrap();
        let bad = s4.replacen(
            "initial = [0.0, 0.0, 0.0, 0.0]",
            "initial = [0.0, 0.0, 0.3, 0.0]",
            1,
        );
        assert!(err(&bad).contains("divers[0].initial[2]"), "{}", err(&bad));
    }
}
