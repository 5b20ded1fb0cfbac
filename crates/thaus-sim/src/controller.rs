//! The controller interface of the closed loop, the shared belief tracker, and the
//! controllers of this crate: the potential field (paper Sec. IV) and PID station
//! keeping (Sec. III-B).

use nalgebra::{Matrix4, Matrix6, Vector2, Vector3, Vector4, Vector6};
use thaus_core::validate::{non_negative, positive};
use thaus_core::{Gaussian, angle};
use thaus_diver::ConstantVelocity;
use thaus_dynamics::coupled::Input;
use thaus_dynamics::pid::{Pid, PidConfig};
use thaus_estimation::{
    CurrentEkf, CurrentRobotModel, DiverFilter, FilterSettings, RobotEkf, RobotModel, UpdateOutcome,
};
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

    /// The plan behind the last command, for a controller that plans and did plan at its
    /// last step; `None` otherwise.
    fn plan(&self) -> Option<&thaus_rhc::Plan> {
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
    ///
    /// # Errors
    ///
    /// `SimError::Input` naming `estimator.robot_velocity_std[i]`, `estimator.diver_velocity_std`
    /// or `estimator.heading_speed_threshold` when it is not finite or negative.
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
///
/// A belief that is lost restarts at the measurement, as at the first one (counted in
/// [`BeliefTracker::restarts`]):
/// * after [`REACQUIRE_AFTER`] gate rejections in a row — a diver that turned or
///   sprinted beyond what W_D predicts leaves the gate, and every refused measurement
///   leaves the prediction further behind;
/// * for the robot, when a pose arrives while the heading's standard deviation exceeds
///   [`MAX_HEADING_STD`] — after a long pose dropout the EKF's linearisation through
///   the rotation is meaningless, and updating through it diverged (measured: a 3 s
///   dropout grew the heading variance to 12 rad², and the update then ran the
///   velocities to hundreds of m/s and the belief to NaN);
/// * when a cycle leaves a non-finite belief: it is dropped and restarts at the next
///   measurement, never handed to a controller.
///
/// A restarted robot belief takes its velocity prior from the larger of the configured
/// one and [`RESTART_VELOCITY_STD`]: the vehicle may be moving.
#[derive(Debug, Clone)]
pub struct BeliefTracker {
    /// Consecutive gate rejections of the robot belief, then of each diver's.
    streak: Vec<usize>,
    restarts: usize,
    /// The robot belief was dropped and awaits its restart.
    robot_lost: bool,
    config: EstimatorConfig,
    robot_ekf: RobotEkf,
    diver_kf: DiverFilter<ConstantVelocity>,
    robot: Option<Gaussian<6>>,
    divers: Vec<Option<Gaussian<4>>>,
    headings: Vec<f64>,
    initial_headings: Vec<f64>,
    rejected: usize,
    /// The augmented robot EKF of an estimated current, its prior standard deviation
    /// (m/s) and its belief (the robot belief is then its μ marginal).
    current_ekf: Option<(CurrentEkf, f64)>,
    robot_aug: Option<Gaussian<8>>,
}

/// Gate rejections in a row after which a belief restarts at the next measurement.
pub const REACQUIRE_AFTER: usize = 3;
/// Heading standard deviation (rad) above which a pose measurement restarts the robot
/// belief instead of updating it.
pub const MAX_HEADING_STD: f64 = 0.5;
/// Velocity prior (u, v, r standard deviations) of a restarted robot belief, at least.
pub const RESTART_VELOCITY_STD: [f64; 3] = [0.5, 0.5, 0.5];

impl BeliefTracker {
    /// A tracker for `initial_headings.len()` divers; the initial headings are what the
    /// robot is told of each diver's facing before the diver moves (docs/spec.md §1: a
    /// scenario gives them).
    ///
    /// # Errors
    ///
    /// `SimError::Input` naming the prior or threshold that `EstimatorConfig::validate` rejects;
    /// `SimError::Estimation` when the robot or the diver filter cannot be built from
    /// `config.filter` and the models (invalid filter settings or model covariances).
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
            streak: vec![0; 1 + initial_headings.len()],
            restarts: 0,
            robot_lost: false,
            current_ekf: None,
            robot_aug: None,
        })
    }

    /// The same tracker estimating the water current (issue 17): the robot belief is
    /// the μ marginal of the augmented EKF of `model` (velocities relative to the water,
    /// the current a random walk), started at each pose restart with the current's prior
    /// 𝒩(0, `prior_std`² I₂), uncorrelated with μ. [`BeliefTracker::current`] is its
    /// estimate.
    ///
    /// # Errors
    /// `SimError::Input` naming `estimator.current_prior_std` when it is not finite or
    /// ≤ 0; `SimError::Estimation` when the filter cannot be built.
    pub fn with_current_estimator(
        mut self,
        model: CurrentRobotModel,
        prior_std: f64,
    ) -> Result<Self, SimError> {
        thaus_core::validate::positive("estimator.current_prior_std", prior_std)?;
        self.current_ekf = Some((CurrentEkf::new(model, self.config.filter)?, prior_std));
        Ok(self)
    }

    /// The estimated water current (north, east; m/s), with a current estimator and a
    /// robot belief.
    pub fn current(&self) -> Option<Vector2<f64>> {
        self.robot_aug
            .as_ref()
            .map(|b| Vector2::new(b.mean[6], b.mean[7]))
    }

    /// Forgets every belief.
    pub fn reset(&mut self) {
        self.robot = None;
        self.divers.iter_mut().for_each(|d| *d = None);
        for (h, h0) in self.headings.iter_mut().zip(&self.initial_headings) {
            *h = angle::wrap(*h0);
        }
        self.rejected = 0;
        self.streak.iter_mut().for_each(|s| *s = 0);
        self.restarts = 0;
        self.robot_lost = false;
        self.robot_aug = None;
    }

    /// One filter cycle for every belief.
    ///
    /// # Errors
    ///
    /// `SimError::Estimation` (`EstimationError::NonFiniteInput`) when a robot belief is being
    /// tracked and `obs.last_command` has a NaN or infinite entry; no belief is changed then.
    pub fn update(&mut self, obs: &Observation<'_>) -> Result<(), SimError> {
        let lost = self.robot.as_ref().is_some_and(|b| {
            obs.robot.is_some()
                && (self.streak[0] >= REACQUIRE_AFTER
                    || b.cov[(2, 2)] > MAX_HEADING_STD * MAX_HEADING_STD)
        });
        if lost {
            self.robot = None;
            self.restarts += 1;
            self.robot_lost = true;
        }
        match (&mut self.robot, obs.robot) {
            (Some(b), y) => {
                let out = match (&self.current_ekf, &mut self.robot_aug) {
                    (Some((ekf, _)), Some(z)) => {
                        let out = ekf.step(z, &obs.last_command, y.as_ref())?;
                        *b = Gaussian {
                            mean: z.mean.fixed_rows::<6>(0).into_owned(),
                            cov: z.cov.fixed_view::<6, 6>(0, 0).into_owned(),
                        };
                        if !z.mean.iter().chain(z.cov.iter()).all(|v| v.is_finite()) {
                            b.mean[0] = f64::NAN;
                        }
                        out
                    }
                    _ => self.robot_ekf.step(b, &obs.last_command, y.as_ref())?,
                };
                let refused = matches!(out, UpdateOutcome::Rejected(_));
                self.rejected += usize::from(refused);
                self.streak[0] = if refused { self.streak[0] + 1 } else { 0 };
                if !b.mean.iter().chain(b.cov.iter()).all(|v| v.is_finite()) {
                    self.robot = None;
                    self.restarts += 1;
                    self.robot_lost = true;
                }
            }
            (None, Some(y)) => {
                self.streak[0] = 0;
                let mut vs = self.config.robot_velocity_std;
                if std::mem::take(&mut self.robot_lost) {
                    for (v, r) in vs.iter_mut().zip(RESTART_VELOCITY_STD) {
                        *v = v.max(r);
                    }
                }
                let mut cov = Matrix6::zeros();
                let r = thaus_estimation::Model::measurement_cov(&self.config.robot);
                cov.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
                for j in 0..3 {
                    cov[(3 + j, 3 + j)] = vs[j] * vs[j];
                }
                let mean = Vector6::new(y.x, y.y, angle::wrap(y.z), 0.0, 0.0, 0.0);
                if let Some((_, s)) = &self.current_ekf {
                    let mut z = Gaussian {
                        mean: nalgebra::SVector::<f64, 8>::zeros(),
                        cov: nalgebra::SMatrix::<f64, 8, 8>::zeros(),
                    };
                    z.mean.fixed_rows_mut::<6>(0).copy_from(&mean);
                    z.cov.fixed_view_mut::<6, 6>(0, 0).copy_from(&cov);
                    z.cov[(6, 6)] = s * s;
                    z.cov[(7, 7)] = s * s;
                    self.robot_aug = Some(z);
                }
                self.robot = Some(Gaussian { mean, cov });
            }
            (None, None) => {}
        }
        for (i, slot) in self.divers.iter_mut().enumerate() {
            let y = obs.divers.get(i).copied().flatten();
            let streak = &mut self.streak[1 + i];
            if slot.is_some() && y.is_some() && *streak >= REACQUIRE_AFTER {
                *slot = None;
                self.restarts += 1;
            }
            match (slot.as_mut(), y) {
                (Some(b), y) => {
                    let out =
                        self.diver_kf
                            .step(b, &nalgebra::SVector::<f64, 0>::zeros(), y.as_ref())?;
                    let refused = matches!(out, UpdateOutcome::Rejected(_));
                    self.rejected += usize::from(refused);
                    *streak = if refused { *streak + 1 } else { 0 };
                    if !b.mean.iter().chain(b.cov.iter()).all(|v| v.is_finite()) {
                        *slot = None;
                        self.restarts += 1;
                    }
                }
                (None, Some(y)) => {
                    *streak = 0;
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

    /// The robot belief's mean with its velocities over ground: the filter's are
    /// relative to the water, ν = ν_r + R(ψ)ᵀv_c with v_c the estimated current or the
    /// filter model's known one (the mean itself in still water, bit for bit).
    pub fn robot_over_ground(&self) -> Option<Vector6<f64>> {
        let b = self.robot.as_ref()?;
        let c = self
            .current()
            .unwrap_or_else(|| self.config.robot.dynamics().current());
        if c == Vector2::zeros() {
            return Some(b.mean);
        }
        let (s, co) = b.mean[2].sin_cos();
        let mut m = b.mean;
        m[3] += co * c.x + s * c.y;
        m[4] += -s * c.x + co * c.y;
        Some(m)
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

    /// How many times a lost belief was restarted at a measurement so far.
    pub fn restarts(&self) -> usize {
        self.restarts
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
    ///
    /// # Errors
    ///
    /// `SimError::Reactive`: `ReactiveError::ReferenceOutOfRange` when `reference` is not an index
    /// of the tracker's divers, or `ReactiveError::Input` naming the first bad field of `settings`.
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

    /// The controller with the site's static structures (a map of the site, in the world
    /// frame, known beforehand), each of which repels the robot
    /// ([`ReactiveController::with_structures`]).
    #[must_use]
    pub fn with_structures(mut self, structures: Vec<thaus_core::obstacle::Obstacle>) -> Self {
        self.field = self.field.with_structures(structures);
        self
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
        let robot = self.tracker.robot_over_ground().unwrap_or_default();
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
    ///
    /// # Errors
    ///
    /// `SimError::Input` naming `setpoint[i]` when it is not finite, or `pid.dt` when an axis's
    /// `dt` is not finite or ≤ 0; `SimError::Dynamics` naming the field of an axis's `PidConfig`
    /// that `PidConfig::validate` rejects.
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

#[cfg(test)]
mod tests {
    use super::*;
    use thaus_estimation::FilterSettings;

    fn tracker() -> BeliefTracker {
        let model = thaus_dynamics::coupled::CoupledModel::reference();
        let v = nalgebra::Matrix3::from_diagonal(&Vector3::new(0.04, 0.04, 0.0025));
        let config = EstimatorConfig {
            robot: RobotModel::new(model, v).unwrap(),
            diver: ConstantVelocity::reference(0.25).unwrap(),
            filter: FilterSettings::default(),
            robot_velocity_std: [0.05, 0.05, 0.01],
            diver_velocity_std: 0.3,
            heading_speed_threshold: 0.1,
        };
        BeliefTracker::new(config, &[0.0]).unwrap()
    }

    fn observe(t: &mut BeliefTracker, k: usize, robot: Option<Vector3<f64>>, diver: Vector2<f64>) {
        let divers = [Some(diver)];
        t.update(&Observation {
            step: k,
            t: 0.25 * k as f64,
            dt: 0.25,
            last_command: Input::zeros(),
            robot,
            divers: &divers,
        })
        .unwrap();
    }

    #[test]
    fn a_diver_lost_by_the_gate_is_reacquired_at_the_measurement() {
        let mut t = tracker();
        for k in 0..8 {
            observe(&mut t, k, Some(Vector3::zeros()), Vector2::new(2.0, 0.0));
        }
        assert_eq!(t.rejected(), 0);
        // The diver is suddenly measured 5 m away (it swam off unpredicted): refused
        // REACQUIRE_AFTER times, then the belief restarts there.
        let far = Vector2::new(2.0, 5.0);
        for k in 8..8 + REACQUIRE_AFTER {
            observe(&mut t, k, Some(Vector3::zeros()), far);
        }
        assert_eq!(t.rejected(), REACQUIRE_AFTER);
        assert_eq!(t.restarts(), 0);
        observe(&mut t, 20, Some(Vector3::zeros()), far);
        assert_eq!(t.restarts(), 1);
        let b = t.divers()[0].unwrap();
        assert!((b.mean.fixed_rows::<2>(0) - far).norm() < 1e-12, "{b:?}");
        // And it tracks again: the next measurement nearby is accepted.
        observe(
            &mut t,
            21,
            Some(Vector3::zeros()),
            far + Vector2::new(0.05, 0.0),
        );
        assert_eq!(t.rejected(), REACQUIRE_AFTER);
    }

    #[test]
    fn a_robot_belief_with_a_lost_heading_restarts_at_the_next_pose() {
        let mut t = tracker();
        observe(&mut t, 0, Some(Vector3::zeros()), Vector2::new(2.0, 0.0));
        // A long pose dropout: prediction only, the heading variance grows.
        let mut k = 1;
        while t.robot().unwrap().cov[(2, 2)] <= MAX_HEADING_STD * MAX_HEADING_STD {
            observe(&mut t, k, None, Vector2::new(2.0, 0.0));
            k += 1;
            assert!(k < 100_000, "the heading variance does not grow");
        }
        assert_eq!(t.restarts(), 0);
        let pose = Vector3::new(1.0, -1.0, 0.3);
        observe(&mut t, k, Some(pose), Vector2::new(2.0, 0.0));
        assert_eq!(t.restarts(), 1);
        let b = t.robot().unwrap();
        assert!((b.mean.fixed_rows::<3>(0) - pose).norm() < 1e-12, "{b:?}");
        // The restarted velocity prior is the wider one.
        assert!((b.cov[(3, 3)] - RESTART_VELOCITY_STD[0].powi(2)).abs() < 1e-12);
    }
}
