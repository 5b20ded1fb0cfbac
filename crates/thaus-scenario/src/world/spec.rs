//! The file structs of the closed-loop sections, as serde reads them: every key, its unit
//! and its meaning. They are checked and converted in `build.rs` and `controllers.rs`.

use serde::Deserialize;
use thaus_sim::reactive::{
    DEFAULT_STRUCTURE_ETA, DEFAULT_STRUCTURE_MIN_DISTANCE, DEFAULT_STRUCTURE_Q_STAR,
    ReactiveSettings,
};

use crate::obstacles::ObstacleSpec;
use crate::planning::WallsSpec;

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
    #[serde(deserialize_with = "crate::de::exact")]
    pub process_std: [f64; 6],
    /// Initial robot state (x, y, ψ, u, v, r).
    #[serde(deserialize_with = "crate::de::exact")]
    pub initial_robot: [f64; 6],
    /// The pose sensor.
    #[serde(deserialize_with = "crate::de::table")]
    pub robot_sensor: PoseSensorSpec,
    /// The site's tank walls (issue 17), the form of `[planning] walls`: swimmer divers
    /// stay inside them.
    #[serde(default, deserialize_with = "crate::de::table_opt")]
    pub walls: Option<WallsSpec>,
    /// The site's static structures (`[[world.obstacles]]`, issue 17): the simulator
    /// counts the robot's contacts with them, the potential field is repelled by them,
    /// swimmer divers turn away from them.
    #[serde(default, deserialize_with = "crate::de::table_vec_opt")]
    pub obstacles: Option<Vec<ObstacleSpec>>,
}

// `WorldSpec` compares its fields; `[planning]`'s walls need no comparison of their own.
impl PartialEq for WallsSpec {
    fn eq(&self, o: &Self) -> bool {
        (self.x_min, self.x_max, self.y_min, self.y_max) == (o.x_min, o.x_max, o.y_min, o.y_max)
    }
}

/// A sensor measuring `N` coordinates: `[world.robot_sensor]` (x, y, ψ) and
/// `[divers.sensor]` (x, y).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSpec<const N: usize> {
    /// Steps between measurements.
    pub period: usize,
    /// Noise standard deviations of the coordinates.
    #[serde(deserialize_with = "crate::de::exact")]
    pub std: [f64; N],
    /// `[start, end)` intervals without measurements (s).
    #[serde(deserialize_with = "crate::de::exact_vec")]
    pub dropouts: Vec<[f64; 2]>,
    /// Probability that a measurement is an outlier (fault injection).
    pub outlier_probability: Option<f64>,
    /// Length of an outlier spike in standard deviations of the noise.
    pub outlier_sigma: Option<f64>,
}

/// `[world.robot_sensor]`: the pose sensor, (x, y, ψ).
pub type PoseSensorSpec = SensorSpec<3>;

/// `[divers.sensor]`: the robot's sensor of a diver's position, (x, y).
pub type PositionSensorSpec = SensorSpec<2>;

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
    /// A diver who swims like a diver (`thaus_diver::Swimmer`, issue 17).
    Swimmer,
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
    #[serde(deserialize_with = "crate::de::exact")]
    pub velocity: [f64; 2],
}

/// `[[divers]]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiverSpec {
    /// The model.
    pub kind: DiverKind,
    /// Initial state (x, y, ẋ, ẏ).
    #[serde(deserialize_with = "crate::de::exact")]
    pub initial: [f64; 4],
    /// Initial heading (rad).
    pub heading: f64,
    /// The robot's sensor of this diver.
    #[serde(deserialize_with = "crate::de::table")]
    pub sensor: PositionSensorSpec,
    /// cv, goal: W_D standard deviations on the velocity per step at 0.25 s.
    #[serde(default, deserialize_with = "crate::de::exact_opt")]
    pub process_std: Option<[f64; 2]>,
    /// stationary: position jitter standard deviations per step at 0.25 s.
    #[serde(default, deserialize_with = "crate::de::exact_opt")]
    pub position_jitter_std: Option<[f64; 2]>,
    /// goal: the goal point.
    #[serde(default, deserialize_with = "crate::de::exact_opt")]
    pub goal: Option<[f64; 2]>,
    /// goal: nominal speed (m/s).
    pub nominal_speed: Option<f64>,
    /// goal: relaxation time (s).
    pub relax_time: Option<f64>,
    /// goal: arrival radius (m).
    pub arrival_radius: Option<f64>,
    /// scripted: the velocity segments.
    #[serde(default, deserialize_with = "crate::de::table_vec_opt")]
    pub segments: Option<Vec<SegmentSpec>>,
    /// cv: a manoeuvre (fault injection).
    #[serde(default, deserialize_with = "crate::de::table_opt")]
    pub manoeuvre: Option<ManoeuvreSpec>,
    /// swimmer: cruise speed μ (m/s).
    pub cruise_speed: Option<f64>,
    /// swimmer: stationary standard deviation of the speed (m/s).
    pub speed_std: Option<f64>,
    /// swimmer: correlation time of the speed (s).
    pub speed_time: Option<f64>,
    /// swimmer: hard speed bound (m/s).
    pub max_speed: Option<f64>,
    /// swimmer: stationary standard deviation of the wandering turn rate (rad/s).
    pub turn_rate_std: Option<f64>,
    /// swimmer: correlation time of the wandering turn rate (s).
    pub turn_rate_time: Option<f64>,
    /// swimmer: bound of the turn rate (rad/s).
    pub max_turn_rate: Option<f64>,
    /// swimmer: distance from a wall or structure at which it starts to turn (m).
    pub turn_distance: Option<f64>,
    /// swimmer: braking time near a wall or structure (s).
    pub brake_time: Option<f64>,
    /// swimmer: clearance of its centre from the walls and structures (m).
    pub clearance: Option<f64>,
}

impl DiverSpec {
    /// The swimmer keys, with their values if given (in the order of
    /// `thaus_diver::SwimmerParams`).
    pub(crate) fn swimmer_keys(&self) -> [(&'static str, Option<f64>); 10] {
        [
            ("cruise_speed", self.cruise_speed),
            ("speed_std", self.speed_std),
            ("speed_time", self.speed_time),
            ("max_speed", self.max_speed),
            ("turn_rate_std", self.turn_rate_std),
            ("turn_rate_time", self.turn_rate_time),
            ("max_turn_rate", self.max_turn_rate),
            ("turn_distance", self.turn_distance),
            ("brake_time", self.brake_time),
            ("clearance", self.clearance),
        ]
    }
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
    #[serde(deserialize_with = "crate::de::exact")]
    pub robot_process_std: [f64; 6],
    /// The diver filters' W_D standard deviations per step at 0.25 s.
    #[serde(deserialize_with = "crate::de::exact")]
    pub diver_process_std: [f64; 2],
    /// Prior standard deviations of (u, v, r) at the first pose measurement.
    #[serde(deserialize_with = "crate::de::exact")]
    pub robot_velocity_std: [f64; 3],
    /// Prior standard deviation of a diver's velocity at its first measurement.
    pub diver_velocity_std: f64,
    /// Estimated speed below which a diver's estimated heading is kept (m/s).
    pub heading_speed_threshold: f64,
    /// Probability of the χ² innovation gate, in (0, 1).
    pub gate_probability: f64,
    /// What the models believe of the water current (`[current]`): `"known"` (the
    /// default), `"ignored"` or `"estimated"`.
    pub current: Option<CurrentBelief>,
    /// estimated: the current's random-walk standard deviation per axis per 0.25 s step
    /// (m/s); 0.002 by default.
    pub current_walk_std: Option<f64>,
    /// estimated: the prior standard deviation of the current (m/s); 0.3 by default.
    pub current_prior_std: Option<f64>,
}

/// What a controller's models believe of the water current.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CurrentBelief {
    /// The file's `[current] velocity` (its mean: a random walk is not known).
    #[default]
    Known,
    /// Still water.
    Ignored,
    /// Estimated by the robot EKF augmented with the current (two states, a random walk);
    /// the planner's model drifts with the estimate.
    Estimated,
}

/// `[controllers.potential_field]`: [`ReactiveSettings`] and the reference diver.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct PotentialFieldSpec {
    /// Index of the diver the goal is relative to.
    pub reference_diver: usize,
    #[serde(deserialize_with = "crate::de::exact")]
    pub zeta: [f64; 3],
    pub eta: f64,
    pub q_star: f64,
    pub attractive_off_radius: f64,
    pub integral_off_radius: f64,
    pub min_distance: f64,
    pub goal_port_offset: f64,
    pub goal_lookahead: f64,
    #[serde(deserialize_with = "crate::de::exact")]
    pub damping: [f64; 3],
    #[serde(deserialize_with = "crate::de::exact")]
    pub zeta_v: [f64; 3],
    #[serde(deserialize_with = "crate::de::exact")]
    pub zeta_int: [f64; 3],
    #[serde(deserialize_with = "crate::de::exact")]
    pub integral_limit: [f64; 3],
    #[serde(deserialize_with = "crate::de::exact")]
    pub tau_max: [f64; 3],
    /// Repulsive gain of a `[[world.obstacles]]` structure (N·m³); 80 by default.
    pub structure_eta: Option<f64>,
    /// Distance beyond which a structure does not repel (m); 2 by default.
    pub structure_q_star: Option<f64>,
    /// Distance of the cap of a structure's repulsion (m); 0.5 by default.
    pub structure_min_distance: Option<f64>,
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
            structure_eta: self.structure_eta.unwrap_or(DEFAULT_STRUCTURE_ETA),
            structure_q_star: self.structure_q_star.unwrap_or(DEFAULT_STRUCTURE_Q_STAR),
            structure_min_distance: self
                .structure_min_distance
                .unwrap_or(DEFAULT_STRUCTURE_MIN_DISTANCE),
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
    #[serde(deserialize_with = "crate::de::exact")]
    pub setpoint: [f64; 3],
    /// World x.
    #[serde(deserialize_with = "crate::de::table")]
    pub x: PidAxisSpec,
    /// World y.
    #[serde(deserialize_with = "crate::de::table")]
    pub y: PidAxisSpec,
    /// Yaw.
    #[serde(deserialize_with = "crate::de::table")]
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
    #[serde(deserialize_with = "crate::de::table")]
    pub estimator: EstimatorSpec,
    /// For `kind = "potential_field"`.
    #[serde(default, deserialize_with = "crate::de::table_opt")]
    pub potential_field: Option<PotentialFieldSpec>,
    /// For `kind = "pid"`.
    #[serde(default, deserialize_with = "crate::de::table_opt")]
    pub pid: Option<PidSpec>,
    /// For `kind = "rhc"`.
    #[serde(default, deserialize_with = "crate::de::table_opt")]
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
