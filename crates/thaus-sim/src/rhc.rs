//! The receding-horizon controller: OLRHC or PCLRHC (`thaus-rhc`) re-planned every step
//! from the beliefs of a [`BeliefTracker`], the first control applied (docs/spec.md §5 S5-CL).

use std::time::Duration;

use nalgebra::Vector2;
use thaus_core::Gaussian;
use thaus_dynamics::coupled::{CoupledModel, Input};
use thaus_rhc::{
    DiverBelief, Fallback, PlanStatus, Planner, PlannerSettings, Problem, Propagation,
};

use crate::SimError;
use crate::controller::{BeliefTracker, ControlOutput, ControlStatus, Controller, Observation};

/// How a planning step ended, as logged per step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum PlanOutcome {
    /// The SCP converged to a plan that satisfies every chance constraint.
    Converged,
    /// The SCP stopped before it converged (its iteration or time budget ran out, or it
    /// stalled); the best feasible plan was applied.
    BudgetExceeded,
    /// No feasible plan was found; the planner's flagged fallback plan was applied.
    Infeasible,
    /// The planner returned an error (or a non-finite control); the controller's own
    /// brake command was applied.
    Failed,
}

impl PlanOutcome {
    /// Every outcome, in log order.
    pub const ALL: [PlanOutcome; 4] = [
        PlanOutcome::Converged,
        PlanOutcome::BudgetExceeded,
        PlanOutcome::Infeasible,
        PlanOutcome::Failed,
    ];

    /// A short lower-case name, for logs: `converged`, `budget`, `infeasible`, `failed`.
    pub fn name(&self) -> &'static str {
        match self {
            PlanOutcome::Converged => "converged",
            PlanOutcome::BudgetExceeded => "budget",
            PlanOutcome::Infeasible => "infeasible",
            PlanOutcome::Failed => "failed",
        }
    }
}

/// Which fallback command a step applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum FallbackKind {
    /// The previous plan's tail ([`Fallback::PreviousTail`]).
    PreviousTail,
    /// The planner's stop-and-keep-clear plan ([`Fallback::StopAndKeepClear`]).
    StopAndKeepClear,
    /// The last SCP iterate ([`Fallback::LastIterate`]).
    LastIterate,
    /// This controller's brake-and-keep-clear command, after a planner error.
    Brake,
}

impl FallbackKind {
    /// A short lower-case name, for logs.
    pub fn name(&self) -> &'static str {
        match self {
            FallbackKind::PreviousTail => "previous_tail",
            FallbackKind::StopAndKeepClear => "stop_and_keep_clear",
            FallbackKind::LastIterate => "last_iterate",
            FallbackKind::Brake => "brake",
        }
    }
}

impl From<Fallback> for FallbackKind {
    fn from(f: Fallback) -> Self {
        match f {
            Fallback::PreviousTail => FallbackKind::PreviousTail,
            Fallback::StopAndKeepClear => FallbackKind::StopAndKeepClear,
            Fallback::LastIterate => FallbackKind::LastIterate,
        }
    }
}

/// The planner's record of one step: outcome, fallback, effort and solve time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannerRecord {
    /// How the step ended.
    pub outcome: PlanOutcome,
    /// The fallback applied, if any (always set for `Infeasible` and `Failed`).
    pub fallback: Option<FallbackKind>,
    /// SCP iterations (0 for `Failed`).
    pub iterations: usize,
    /// Interior-point iterations over all the step's convex subproblems (0 for
    /// `Failed`): with `iterations`, the planner's effort in numbers that do not depend
    /// on the machine.
    pub qp_iterations: u32,
    /// Wall time of the planning step (machine dependent; not part of any hash).
    pub solve_time: Duration,
    /// Exact expected cost of the applied plan (NaN for `Failed`).
    pub cost: f64,
    /// Largest constraint violation of the applied plan (NaN for `Failed`).
    pub max_violation: f64,
    /// Largest collision-constraint violation of the applied plan, in Mahalanobis
    /// distance: max over stages and divers of √κ − √(rᵀΣ_C⁻¹r), or 0 (NaN for `Failed`).
    pub collision_violation: f64,
    /// Largest linear-constraint violation of the applied plan, in the constraint's units
    /// (metres for walls), or 0 (NaN for `Failed`).
    pub linear_violation: f64,
}

/// The status of one step as `thaus serve` answers it and `controls.csv` logs it: the
/// planner's outcome where the controller planned (`converged`, `budget_exceeded` —
/// spelt out as `thaus plan` does —, `infeasible`, `failed`), else the controller's
/// [`ControlStatus::name`].
pub fn step_status_name(record: Option<&PlannerRecord>, status: ControlStatus) -> &'static str {
    match record.map(|r| r.outcome) {
        Some(PlanOutcome::BudgetExceeded) => "budget_exceeded",
        Some(outcome) => outcome.name(),
        None => status.name(),
    }
}

/// A receding-horizon controller (paper Sec. V-C–E): at every step the
/// [`BeliefTracker`] filters the measurements (EKF robot, KF per diver); the
/// [`Planner`] solves the chance-constrained problem from those beliefs, warm-started
/// from its previous plan shifted by one stage; the first control τ₀ is applied.
///
/// Never panics and never fails silently: an infeasible step applies the planner's
/// flagged fallback ([`ControlStatus::Fallback`]); a planner error applies a brake
/// command — every body velocity braked within about a second, plus half the force
/// limit pushing away from the nearest diver belief ([`thaus_rhc::stop_and_keep_clear`])
/// — flagged [`PlanOutcome::Failed`] / [`FallbackKind::Brake`], and the error is kept in
/// [`RhcController::last_error`]. The planner's budget is whatever its settings say
/// (a scenario option), so a one-iteration budget is a configuration, not a code path.
pub struct RhcController {
    name: String,
    tracker: BeliefTracker,
    planner: Planner,
    model: CoupledModel,
    inputs: Vec<DiverBelief>,
    record: Option<PlannerRecord>,
    last_error: Option<String>,
}

impl std::fmt::Debug for RhcController {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RhcController")
            .field("name", &self.name)
            .field("mode", &self.planner.problem().mode)
            .field("record", &self.record)
            .finish_non_exhaustive()
    }
}

impl RhcController {
    /// A controller named `name` that plans `problem` with `settings` (the SCP settings
    /// alone select the default QP backend) on the beliefs of `tracker`.
    ///
    /// # Errors
    /// A bad problem or settings ([`SimError::Rhc`]), or a tracker with a different
    /// number of divers than the problem ([`SimError::Input`], naming `divers`).
    pub fn new(
        name: &str,
        problem: Problem,
        settings: impl Into<PlannerSettings>,
        tracker: BeliefTracker,
    ) -> Result<Self, SimError> {
        let n = tracker.divers().len();
        if n != problem.divers.len() {
            return Err(thaus_core::validate::out_of_range(
                "divers",
                n as f64,
                &format!(
                    "= the planning problem's number of divers, {}",
                    problem.divers.len()
                ),
            )
            .into());
        }
        let model = problem.model;
        let planner = Planner::new(problem, settings)?;
        let inputs = vec![
            DiverBelief {
                belief: Gaussian {
                    mean: Default::default(),
                    cov: Default::default(),
                },
                heading: 0.0,
            };
            n
        ];
        Ok(Self {
            name: name.to_owned(),
            tracker,
            planner,
            model,
            inputs,
            record: None,
            last_error: None,
        })
    }

    /// OL or PCL.
    pub fn mode(&self) -> Propagation {
        self.planner.problem().mode
    }

    /// The planner (its last plan, problem and settings).
    pub fn planner(&self) -> &Planner {
        &self.planner
    }

    /// The belief tracker.
    pub fn tracker(&self) -> &BeliefTracker {
        &self.tracker
    }

    /// The planner error of the last step, if it failed.
    pub fn last_error(&self) -> Option<&str> {
        self.last_error.as_deref()
    }

    /// The planner's stop-and-keep-clear command against the diver means the tracker
    /// holds: brake every body velocity within about a second and push at half the force
    /// limit away from the nearest diver. Zero if the robot belief is not finite.
    fn brake(&self, robot: &Gaussian<6>) -> Input {
        let divers = self.tracker.divers().iter().flatten();
        let tau = thaus_rhc::stop_and_keep_clear(
            &self.model,
            &robot.mean,
            divers.map(|d| Vector2::new(d.mean[0], d.mean[1])),
        );
        if tau.iter().all(|v| v.is_finite()) {
            tau
        } else {
            Input::zeros()
        }
    }
}

impl Controller for RhcController {
    fn name(&self) -> &str {
        &self.name
    }

    fn plan(&self) -> Option<&thaus_rhc::Plan> {
        self.record
            .filter(|r| r.outcome != PlanOutcome::Failed)
            .map(|_| self.planner.plan())
    }

    fn reset(&mut self) {
        self.tracker.reset();
        self.planner.reset();
        self.record = None;
        self.last_error = None;
    }

    fn control(&mut self, obs: &Observation<'_>) -> Result<ControlOutput, SimError> {
        self.tracker.update(obs)?;
        self.last_error = None;
        // An estimated current: the planner's model drifts with the estimate.
        if let Some(c) = self.tracker.current() {
            self.planner.set_current(c)?;
        }
        let Some(robot) = self
            .tracker
            .robot()
            .copied()
            .filter(|_| self.tracker.ready())
        else {
            self.record = None;
            return Ok(ControlOutput {
                tau: Input::zeros(),
                status: ControlStatus::NoEstimate,
            });
        };
        for (i, (slot, b)) in self
            .inputs
            .iter_mut()
            .zip(self.tracker.divers())
            .enumerate()
        {
            if let Some(b) = b {
                *slot = DiverBelief {
                    belief: *b,
                    heading: self.tracker.heading(i),
                };
            }
        }
        let outcome = match self.planner.step(&robot, &self.inputs) {
            Ok(plan) if plan.trajectory.control(0).iter().all(|v| v.is_finite()) => {
                let (outcome, fallback) = match plan.status {
                    PlanStatus::Converged => (PlanOutcome::Converged, None),
                    PlanStatus::Stopped(_) => (PlanOutcome::BudgetExceeded, None),
                    PlanStatus::Infeasible(f) => {
                        (PlanOutcome::Infeasible, Some(FallbackKind::from(f)))
                    }
                };
                let t = &plan.trajectory;
                Ok((
                    *t.control(0),
                    PlannerRecord {
                        outcome,
                        fallback,
                        iterations: plan.info.scp_iterations,
                        qp_iterations: plan.info.qp_iterations,
                        solve_time: plan.info.solve_time,
                        cost: t.cost(),
                        max_violation: t.max_violation(),
                        collision_violation: t.max_collision_violation(),
                        linear_violation: t.max_linear_violation(),
                    },
                ))
            }
            Ok(_) => Err("the plan's first control is not finite".to_owned()),
            Err(e) => Err(e.to_string()),
        };
        let (tau, record) = match outcome {
            Ok(x) => x,
            Err(msg) => {
                // The next step must not warm-start from a plan that failed.
                self.planner.reset();
                self.last_error = Some(msg);
                (
                    self.brake(&robot),
                    PlannerRecord {
                        outcome: PlanOutcome::Failed,
                        fallback: Some(FallbackKind::Brake),
                        iterations: 0,
                        qp_iterations: 0,
                        solve_time: Duration::ZERO,
                        cost: f64::NAN,
                        max_violation: f64::NAN,
                        collision_violation: f64::NAN,
                        linear_violation: f64::NAN,
                    },
                )
            }
        };
        self.record = Some(record);
        Ok(ControlOutput {
            tau,
            status: if record.fallback.is_some() {
                ControlStatus::Fallback
            } else {
                ControlStatus::Nominal
            },
        })
    }

    fn robot_belief(&self) -> Option<&Gaussian<6>> {
        self.tracker.robot()
    }

    fn diver_beliefs(&self) -> &[Option<Gaussian<4>>] {
        self.tracker.divers()
    }

    fn planner_record(&self) -> Option<PlannerRecord> {
        self.record
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::EstimatorConfig;
    use nalgebra::{Matrix6, Vector3, Vector6};
    use thaus_core::params;
    use thaus_estimation::{FilterSettings, RobotModel};

    fn controller() -> RhcController {
        let problem = Problem::s5(Propagation::PartiallyClosedLoop);
        let config = EstimatorConfig {
            robot: RobotModel::new(problem.model, problem.v).unwrap(),
            diver: thaus_diver::ConstantVelocity::reference(0.25).unwrap(),
            filter: FilterSettings::default(),
            robot_velocity_std: [0.05, 0.05, 0.01],
            diver_velocity_std: 0.3,
            heading_speed_threshold: 0.1,
        };
        let tracker = BeliefTracker::new(config, &[0.0]).unwrap();
        RhcController::new("pcl", problem, PlannerSettings::default(), tracker).unwrap()
    }

    fn observe(c: &mut RhcController, robot: Vector3<f64>, diver: Vector2<f64>) -> ControlOutput {
        let divers = [Some(diver)];
        c.control(&Observation {
            step: 0,
            t: 0.0,
            dt: 0.25,
            last_command: Input::zeros(),
            robot: Some(robot),
            divers: &divers,
        })
        .unwrap()
    }

    #[test]
    fn a_nominal_step_applies_the_first_planned_control() {
        let mut c = controller();
        let out = observe(&mut c, Vector3::zeros(), Vector2::new(2.0, -1.5));
        let rec = c.planner_record().unwrap();
        assert_eq!(out.tau, *c.planner().plan().trajectory.control(0));
        assert_eq!(
            out.status == ControlStatus::Fallback,
            rec.fallback.is_some()
        );
        assert!(rec.iterations >= 1);
    }

    #[test]
    fn absurd_beliefs_give_a_finite_flagged_command_never_a_panic() {
        for robot in [
            Vector3::new(1e150, -1e150, 0.0),
            Vector3::new(0.0, 0.0, 1e300),
            Vector3::new(2.0, -1.5, 0.0), // on top of the diver
        ] {
            let mut c = controller();
            let out = observe(&mut c, robot, Vector2::new(2.0, -1.5));
            assert!(out.tau.iter().all(|v| v.is_finite()), "{robot:?}: {out:?}");
            let rec = c.planner_record().unwrap();
            if matches!(rec.outcome, PlanOutcome::Infeasible | PlanOutcome::Failed) {
                assert_eq!(out.status, ControlStatus::Fallback, "{robot:?}: {rec:?}");
                assert!(rec.fallback.is_some());
            }
            if rec.outcome == PlanOutcome::Failed {
                assert!(c.last_error().is_some());
            }
        }
    }

    #[test]
    fn a_planner_error_applies_the_brake_flagged_failed() {
        // A NaN pose reaches the planner as a NaN belief, which it refuses.
        let mut c = controller();
        let out = observe(
            &mut c,
            Vector3::new(f64::NAN, 0.0, 0.0),
            Vector2::new(2.0, -1.5),
        );
        let rec = c.planner_record().unwrap();
        assert_eq!(rec.outcome, PlanOutcome::Failed);
        assert_eq!(rec.fallback, Some(FallbackKind::Brake));
        assert_eq!(out.status, ControlStatus::Fallback);
        assert!(out.tau.iter().all(|v| v.is_finite()));
        assert!(
            c.last_error().unwrap().contains("robot belief"),
            "{:?}",
            c.last_error()
        );
    }

    #[test]
    fn brake_opposes_the_velocity_and_pushes_away_from_the_diver() {
        let mut c = controller();
        // One step to start the diver belief at (2, 0), robot at the origin.
        observe(&mut c, Vector3::zeros(), Vector2::new(2.0, 0.0));
        let robot = Gaussian {
            mean: Vector6::new(0.0, 0.0, 0.0, 0.2, -0.1, 0.05),
            cov: Matrix6::identity() * 0.01,
        };
        let tau = c.brake(&robot);
        let mass = c.model.params().mass_diagonal();
        let half = 0.5 * params::TAU_MAX[0];
        // Surge: brake −M·u plus the push along −x (away from the diver at +x).
        assert!((tau[0] - (-mass[0] * 0.2 - half)).abs() < 1e-9, "{tau:?}");
        assert!((tau[1] - mass[1] * 0.1).abs() < 1e-9, "{tau:?}");
        assert!(tau[2] < 0.0);
    }
}
