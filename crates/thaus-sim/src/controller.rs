//! The controller interface of the closed loop, the shared belief tracker, and the
//! controllers of this crate: the potential field (paper Sec. IV) and PID station
//! keeping (Sec. III-B).

use nalgebra::{Matrix4, Matrix6, Vector2, Vector3, Vector4, Vector6};
use thaus_core::validate::{non_negative, positive};
use thaus_core::{Gaussian, angle};
use thaus_diver::ConstantVelocity;
use thaus_dynamics::coupled::Input;
use thaus_dynamics::pid::{Pid, PidConfig};
use thaus_estimation::{DiverFilter, FilterSettings, RobotEkf, RobotModel, UpdateOutcome};
use thaus_reactive::{
    DiverState, Inputs, ReactiveController, ReactiveSettings, Report, RobotState,
};

use crate::SimError;

/// What a controller is given at one step: the time, its own previous command as the
/// actuators applied it (after saturation), and this step's measurements — never the
/// true state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation<'a> {
    /// Step index k (t = k·dt).
    pub step: usize,
    /// Time (s).
    pub t: f64,
    /// The fixed step (s).
    pub dt: f64,
    /// The command applied over the previous step (zero at k = 0).
    pub last_command: Input,
    /// The robot pose measurement (x, y, ψ), `None` between samples or in a dropout.
    pub robot: Option<Vector3<f64>>,
    /// Each diver's position measurement, in diver order.
    pub divers: &'a [Option<Vector2<f64>>],
}

/// How a controller's step went. A receding-horizon planner reports its solver outcome
/// here; the reactive controllers report [`ControlStatus::Nominal`] once they have
/// beliefs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ControlStatus {
    /// The command is the controller's normal output.
    Nominal,
    /// No belief yet (no measurement received): the command is zero.
    NoEstimate,
    /// The controller's normal computation failed and a fallback command was used
    /// (e.g. a planner's budget ran out and it applied its previous plan).
    Fallback,
}

impl ControlStatus {
    /// A short lower-case name, for logs.
    pub fn name(&self) -> &'static str {
        match self {
            ControlStatus::Nominal => "nominal",
            ControlStatus::NoEstimate => "no_estimate",
            ControlStatus::Fallback => "fallback",
        }
    }
}

/// A controller's output for one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    /// Body-frame command (X, Y, N); the plant saturates it to its limits.
    pub tau: Input,
    /// How the step went.
    pub status: ControlStatus,
}

/// A closed-loop controller: the potential field, PID station keeping, and the
/// receding-horizon planners of later issues.
///
/// It sees only [`Observation`]s, so whatever it knows of the world is its own belief.
/// The trait is object safe: the simulator runs any `&mut dyn Controller`.
pub trait Controller {
    /// A short name for logs and errors.
    fn name(&self) -> &str;

    /// Back to the state before the first step of a run.
    fn reset(&mut self);

    /// The command for this step.
    fn control(&mut self, obs: &Observation<'_>) -> Result<ControlOutput, SimError>;

    /// The controller's belief of the robot after its last step, if it keeps one.
    fn robot_belief(&self) -> Option<&Gaussian<6>> {
        None
    }

    /// The controller's beliefs of the divers after its last step (empty if it keeps
    /// none; `None` for a diver not yet measured).
    fn diver_beliefs(&self) -> &[Option<Gaussian<4>>] {
        &[]
    }

    /// The planner's record of the last step (outcome, fallback, solve time), for a
    /// controller that plans; `None` otherwise or when it did not plan this step.
    fn planner_record(&self) -> Option<crate::PlannerRecord> {
        None
    }
}

/// Settings of the [`BeliefTracker`]: the filter models and priors.
///
/// The robot EKF uses the coupled model (whatever the truth's plant is: a controller
/// does not know which plant it drives) with its process noise W and the pose
/// measurement noise V. Each diver has a constant-velocity Kalman filter (eqs. 24–25)
/// whatever the diver really does, with W_D and V_D of its own.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorConfig {
    /// The robot filter model (dynamics, W, V).
    pub robot: RobotModel,
    /// The diver filter model (W_D, V_D at the step).
    pub diver: ConstantVelocity,
    /// Gate of both filters.
    pub filter: FilterSettings,
    /// Prior standard deviations of the body velocities (u, v, r) at the first pose
    /// measurement (m/s, m/s, rad/s).
    pub robot_velocity_std: [f64; 3],
    /// Prior standard deviation of a diver's velocity at its first measurement (m/s).
    pub diver_velocity_std: f64,
    /// Estimated diver speed v₀ below which the estimated heading keeps its previous
    /// value (m/s); above it the heading moves toward the direction of the estimated
    /// velocity by the fraction clamp((|v| − v₀)/v₀, 0, 1) per step, so it follows fully
    /// from 2v₀ on. Spec §1's 1e-6 m/s is for the true velocity; an estimate always carries
    /// noise of a few cm/s, and a heading taken from that noise would swing the
    /// diver-relative goal around a diver at rest.
    pub heading_speed_threshold: f64,
}

impl EstimatorConfig {
    /// Checks the priors and the threshold.
    pub fn validate(&self) -> Result<(), SimError> {
        for (i, s) in self.robot_velocity_std.iter().enumerate() {
            non_negative(&format!("estimator.robot_velocity_std[{i}]"), *s)?;
        }
        non_negative("estimator.diver_velocity_std", self.diver_velocity_std)?;
        non_negative(
            "estimator.heading_speed_threshold",
            self.heading_speed_threshold,
        )?;
        Ok(())
    }
}

/// The beliefs a controller keeps: an EKF of the robot and a Kalman filter per diver,
/// started at each one's first measurement, plus the estimated diver headings.
///
/// One cycle per step: predict with the previous applied command, then update with
/// this step's measurement if there is one (a dropout is prediction only, a measurement
/// failing the χ² gate is counted in [`BeliefTracker::rejected`]). Nothing allocates
/// after [`BeliefTracker::new`].
#[derive(Debug, Clone)]
pub struct BeliefTracker {
    config: EstimatorConfig,
    robot_ekf: RobotEkf,
    diver_kf: DiverFilter<ConstantVelocity>,
    robot: Option<Gaussian<6>>,
    divers: Vec<Option<Gaussian<4>>>,
    headings: Vec<f64>,
    initial_headings: Vec<f64>,
    rejected: usize,
}

impl BeliefTracker {
    /// A tracker for `initial_headings.len()` divers; the initial headings are what the
    /// robot is told of each diver's facing before the diver moves (spec §1: a
    /// scenario gives them).
    pub fn new(config: EstimatorConfig, initial_headings: &[f64]) -> Result<Self, SimError> {
        config.validate()?;
        Ok(Self {
            robot_ekf: RobotEkf::new(config.robot, config.filter)?,
            diver_kf: DiverFilter::new(config.diver, config.filter)?,
            config,
            robot: None,
            divers: vec![None; initial_headings.len()],
            headings: initial_headings.iter().map(|h| angle::wrap(*h)).collect(),
            initial_headings: initial_headings.to_vec(),
            rejected: 0,
        })
    }

    /// Forgets every belief.
    pub fn reset(&mut self) {
        self.robot = None;
        self.divers.iter_mut().for_each(|d| *d = None);
        for (h, h0) in self.headings.iter_mut().zip(&self.initial_headings) {
            *h = angle::wrap(*h0);
        }
        self.rejected = 0;
    }

    /// One filter cycle for every belief.
    pub fn update(&mut self, obs: &Observation<'_>) -> Result<(), SimError> {
        match (&mut self.robot, obs.robot) {
            (Some(b), y) => {
                let out = self.robot_ekf.step(b, &obs.last_command, y.as_ref())?;
                self.rejected += usize::from(matches!(out, UpdateOutcome::Rejected(_)));
            }
            (None, Some(y)) => {
                let vs = self.config.robot_velocity_std;
                let mut cov = Matrix6::zeros();
                let r = thaus_estimation::Model::measurement_cov(&self.config.robot);
                cov.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
                for j in 0..3 {
                    cov[(3 + j, 3 + j)] = vs[j] * vs[j];
                }
                self.robot = Some(Gaussian {
                    mean: Vector6::new(y.x, y.y, angle::wrap(y.z), 0.0, 0.0, 0.0),
                    cov,
                });
            }
            (None, None) => {}
        }
        for (i, slot) in self.divers.iter_mut().enumerate() {
            let y = obs.divers.get(i).copied().flatten();
            match (slot.as_mut(), y) {
                (Some(b), y) => {
                    let out =
                        self.diver_kf
                            .step(b, &nalgebra::SVector::<f64, 0>::zeros(), y.as_ref())?;
                    self.rejected += usize::from(matches!(out, UpdateOutcome::Rejected(_)));
                }
                (None, Some(y)) => {
                    let r = thaus_diver::DiverModel::measurement_cov(&self.config.diver);
                    let s = self.config.diver_velocity_std;
                    let mut cov = Matrix4::zeros();
                    cov.fixed_view_mut::<2, 2>(0, 0).copy_from(&r);
                    cov[(2, 2)] = s * s;
                    cov[(3, 3)] = s * s;
                    *slot = Some(Gaussian {
                        mean: Vector4::new(y.x, y.y, 0.0, 0.0),
                        cov,
                    });
                }
                (None, None) => {}
            }
            if let Some(b) = slot {
                let v = Vector2::new(b.mean[2], b.mean[3]);
                let lo = self
                    .config
                    .heading_speed_threshold
                    .max(thaus_diver::HEADING_MIN_SPEED);
                // Blend toward the velocity's direction by a weight rising from 0 at the
                // threshold to 1 at twice it: a diver slowing down leaves the heading it
                // swam with, not the direction of the estimate's noise at the crossing.
                let w = ((v.norm() - lo) / lo).clamp(0.0, 1.0);
                if w > 0.0 {
                    let h = self.headings[i];
                    self.headings[i] = angle::wrap(h + w * angle::diff(v.y.atan2(v.x), h));
                }
            }
        }
        Ok(())
    }

    /// The robot belief, once the first pose measurement arrived.
    pub fn robot(&self) -> Option<&Gaussian<6>> {
        self.robot.as_ref()
    }

    /// The diver beliefs.
    pub fn divers(&self) -> &[Option<Gaussian<4>>] {
        &self.divers
    }

    /// The estimated heading of diver `i` (rad).
    pub fn heading(&self, i: usize) -> f64 {
        self.headings[i]
    }

    /// Whether every belief has been started.
    pub fn ready(&self) -> bool {
        self.robot.is_some() && self.divers.iter().all(Option::is_some)
    }

    /// How many measurements the gates have refused so far.
    pub fn rejected(&self) -> usize {
        self.rejected
    }
}

/// The potential-field planner of paper Sec. IV (`thaus-reactive`) on the beliefs of a
/// [`BeliefTracker`]: the robot's EKF mean and each diver's filtered position, velocity
/// and heading go into the field; the saturated body command comes out. Until every
/// belief exists the command is zero ([`ControlStatus::NoEstimate`]).
#[derive(Debug, Clone)]
pub struct PotentialFieldController {
    name: String,
    tracker: BeliefTracker,
    field: ReactiveController,
    reference: usize,
    inputs: Vec<DiverState>,
    last: Option<Report>,
}

impl PotentialFieldController {
    /// A controller named `name` with the field `settings`, goal relative to diver
    /// `reference`, and beliefs from `tracker`.
    pub fn new(
        name: &str,
        settings: ReactiveSettings,
        reference: usize,
        tracker: BeliefTracker,
    ) -> Result<Self, SimError> {
        let n = tracker.divers().len();
        if reference >= n {
            return Err(thaus_reactive::ReactiveError::ReferenceOutOfRange {
                index: reference,
                count: n,
            }
            .into());
        }
        Ok(Self {
            name: name.to_owned(),
            tracker,
            field: ReactiveController::new(settings)?,
            reference,
            inputs: vec![DiverState::default(); n],
            last: None,
        })
    }

    /// The field's report of the last step (terms, goal, saturation), if any.
    pub fn last_report(&self) -> Option<&Report> {
        self.last.as_ref()
    }

    /// The field settings.
    pub fn settings(&self) -> &ReactiveSettings {
        self.field.settings()
    }

    /// The belief tracker.
    pub fn tracker(&self) -> &BeliefTracker {
        &self.tracker
    }
}

impl Controller for PotentialFieldController {
    fn name(&self) -> &str {
        &self.name
    }

    fn reset(&mut self) {
        self.tracker.reset();
        self.field.reset();
        self.last = None;
    }

    fn control(&mut self, obs: &Observation<'_>) -> Result<ControlOutput, SimError> {
        self.tracker.update(obs)?;
        if !self.tracker.ready() {
            self.last = None;
            return Ok(ControlOutput {
                tau: Input::zeros(),
                status: ControlStatus::NoEstimate,
            });
        }
        let robot = self.tracker.robot().map(|b| b.mean).unwrap_or_default();
        for (i, (slot, b)) in self
            .inputs
            .iter_mut()
            .zip(self.tracker.divers())
            .enumerate()
        {
            let m = b.map(|b| b.mean).unwrap_or_default();
            *slot = DiverState {
                x: m[0],
                y: m[1],
                vx: m[2],
                vy: m[3],
                heading: self.tracker.heading(i),
            };
        }
        let report = self.field.step(
            &Inputs {
                robot: RobotState::from_array(robot.into()),
                divers: &self.inputs,
                reference: self.reference,
            },
            obs.dt,
        )?;
        self.last = Some(report);
        Ok(ControlOutput {
            tau: report.command.to_vector(),
            status: ControlStatus::Nominal,
        })
    }

    fn robot_belief(&self) -> Option<&Gaussian<6>> {
        self.tracker.robot()
    }

    fn diver_beliefs(&self) -> &[Option<Gaussian<4>>] {
        self.tracker.divers()
    }
}

/// PID station keeping (paper Sec. III-B) on the coupled vehicle: one
/// [`thaus_dynamics::pid::Pid`] per world axis (x, y, yaw) on the robot EKF's pose,
/// holding the pose `setpoint`; the world force (F_x, F_y) is rotated into the body
/// frame with the estimated heading, X = cos ψ·F_x + sin ψ·F_y, Y = −sin ψ·F_x + cos ψ·F_y,
/// and N = F_ψ. The gains are in N/m, N/(m·s), N·s/m (N·m per rad for yaw): the Table III
/// gains are in joystick units and belong to the decoupled models, so a scenario
/// chooses force gains for this plant.
#[derive(Debug, Clone)]
pub struct PidStationKeeping {
    name: String,
    tracker: BeliefTracker,
    axes: [Pid; 3],
    setpoint: Vector3<f64>,
}

impl PidStationKeeping {
    /// A controller holding `setpoint` = (x, y, ψ) with one PID per axis (x, y, yaw; the
    /// yaw one should use [`thaus_dynamics::pid::Coordinate::Angle`]).
    pub fn new(
        name: &str,
        axes: [PidConfig; 3],
        setpoint: Vector3<f64>,
        tracker: BeliefTracker,
    ) -> Result<Self, SimError> {
        for (i, v) in setpoint.iter().enumerate() {
            thaus_core::validate::finite(&format!("setpoint[{i}]"), *v)?;
        }
        for a in &axes {
            positive("pid.dt", a.dt)?;
        }
        Ok(Self {
            name: name.to_owned(),
            tracker,
            axes: [Pid::new(axes[0])?, Pid::new(axes[1])?, Pid::new(axes[2])?],
            setpoint,
        })
    }
}

impl Controller for PidStationKeeping {
    fn name(&self) -> &str {
        &self.name
    }

    fn reset(&mut self) {
        self.tracker.reset();
        self.axes.iter_mut().for_each(Pid::reset);
    }

    fn control(&mut self, obs: &Observation<'_>) -> Result<ControlOutput, SimError> {
        self.tracker.update(obs)?;
        let Some(b) = self.tracker.robot() else {
            return Ok(ControlOutput {
                tau: Input::zeros(),
                status: ControlStatus::NoEstimate,
            });
        };
        let m = b.mean;
        let fx = self.axes[0].update(self.setpoint.x, m[0]);
        let fy = self.axes[1].update(self.setpoint.y, m[1]);
        let n = self.axes[2].update(self.setpoint.z, m[2]);
        let (s, c) = m[2].sin_cos();
        Ok(ControlOutput {
            tau: Input::new(c * fx + s * fy, -s * fx + c * fy, n),
            status: ControlStatus::Nominal,
        })
    }

    fn robot_belief(&self) -> Option<&Gaussian<6>> {
        self.tracker.robot()
    }
}
