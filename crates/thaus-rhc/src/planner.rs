//! The receding-horizon planner: warm starts, budgets, outcomes and the fallback.

use std::time::Instant;

use nalgebra::Vector2;
use thaus_core::{Gaussian, validate};
use thaus_dynamics::coupled::Input;
use thaus_estimation::{BeliefPropagator, RobotModel};

use crate::RhcError;
use crate::certificate::Sensitivity;
use crate::eval::{Evaluation, Evaluator, Prediction};
use crate::fallback::stop_and_keep_clear_plan;
use crate::kappa::KappaEval;
use crate::plan::{
    DiverBelief, Fallback, InitialGuess, Plan, PlanStatus, SolveInfo, StopReason, shift_one_stage,
};
use crate::problem::Problem;
use crate::scp::ScpSettings;
use crate::scp::{Scp, ScpEnd};
use crate::settings::PlannerSettings;
use crate::stage_qp::StageQp;

mod multistart;

/// What a planner fixes at construction: the problem and what is derived from it.
struct Fixed {
    problem: Problem,
    robot_model: RobotModel,
    settings: PlannerSettings,
    kappa: KappaEval,
    /// Φ⁻¹(β).
    z_beta: f64,
    /// V⁻¹.
    v_inv: nalgebra::Matrix3<f64>,
}

impl Fixed {
    fn evaluator<'a>(
        &'a self,
        prediction: &'a Prediction,
        robot: &'a Gaussian<6>,
        with_cov_gradient: bool,
    ) -> Evaluator<'a> {
        Evaluator {
            problem: &self.problem,
            robot_model: &self.robot_model,
            kappa: &self.kappa,
            prediction,
            robot,
            z_beta: self.z_beta,
            v_inv: self.v_inv,
            with_cov_gradient,
            feasibility_phase: false,
        }
    }
}

/// The receding-horizon planner.
///
/// All storage is allocated in [`Planner::new`], sized by the problem; a step allocates
/// nothing of its own, so that a planner can run inside a control loop (the convex
/// solver may allocate internally).
pub struct Planner {
    fixed: Fixed,
    diver_prop: BeliefPropagator<4, 0>,
    scp: Scp,
    prediction: Prediction,
    controls: Vec<Input>,
    candidate: Vec<Input>,
    /// The feasibility phase's iterate.
    restoration: Vec<Input>,
    /// The best plan's controls so far in a multi-start (`multistart.rs`).
    multi_best: Vec<Input>,
    has_previous: bool,
    plan: Plan,
}

impl Planner {
    /// A planner for `problem`; validates the problem and the settings and builds the
    /// solver of the convex subproblem once. `settings` may be [`crate::ScpSettings`]
    /// alone, with the default backend.
    ///
    /// # Errors
    /// [`RhcError::Input`] naming the field and the value when the problem or the
    /// settings are invalid (see [`Problem::validate`] and
    /// [`PlannerSettings::validate`]);
    /// [`RhcError::Chance`] when the κ table cannot be sliced at the problem's δ;
    /// [`RhcError::Estimation`] when the robot or diver models cannot be set up;
    /// [`RhcError::Solver`] when the convex solver rejects the problem data.
    pub fn new(problem: Problem, settings: impl Into<PlannerSettings>) -> Result<Self, RhcError> {
        let settings = settings.into();
        problem.validate()?;
        settings.validate()?;
        let m = problem.horizon;
        let kappa = KappaEval::new(problem.collision.kappa, problem.collision.delta)?;
        let z_beta = thaus_chance::LinearChance::new(problem.beta)?.z();
        let v_inv = problem.v.try_inverse().ok_or_else(|| {
            RhcError::Input(thaus_core::InputError::Invalid {
                field: "v".into(),
                value: format!("{:?}", problem.v),
                reason: "not invertible".into(),
            })
        })?;
        let robot_model = RobotModel::new(problem.model, problem.v)?;
        let diver_prop = BeliefPropagator::new(problem.mode, m)?;
        let stage = StageQp::new(&problem);
        let scp = Scp {
            backend: settings.qp.build(&stage)?,
            stage,
            current: Evaluation::new(&problem),
            trial: Evaluation::new(&problem),
            trial_controls: vec![Input::zeros(); m],
            best_controls: vec![Input::zeros(); m],
            sensitivity: Sensitivity::new(m, m * (problem.linear.len() + problem.collision_rows())),
            last_trust: settings.scp.trust_initial,
        };
        Ok(Self {
            diver_prop,
            prediction: Prediction::new(&problem),
            plan: Plan::new(&problem),
            controls: vec![Input::zeros(); m],
            candidate: vec![Input::zeros(); m],
            restoration: vec![Input::zeros(); m],
            multi_best: vec![Input::zeros(); m],
            has_previous: false,
            scp,
            fixed: Fixed {
                problem,
                robot_model,
                settings,
                kappa,
                z_beta,
                v_inv,
            },
        })
    }

    /// The problem being solved.
    pub fn problem(&self) -> &Problem {
        &self.fixed.problem
    }

    /// The settings.
    pub fn settings(&self) -> &PlannerSettings {
        &self.fixed.settings
    }

    /// Replaces the settings (for instance the iteration budget). A change of the QP
    /// backend or of its settings builds the new solver, which allocates.
    ///
    /// # Errors
    /// [`RhcError::Input`] naming the setting when `settings` are invalid,
    /// [`RhcError::Solver`] if the new solver cannot be built; the planner then keeps its
    /// settings.
    pub fn set_settings(&mut self, settings: PlannerSettings) -> Result<(), RhcError> {
        settings.validate()?;
        if settings.qp != self.fixed.settings.qp {
            self.scp.backend = settings.qp.build(&self.scp.stage)?;
        }
        self.fixed.settings = settings;
        Ok(())
    }

    /// Replaces the water current of the planner's model (`thaus_dynamics::coupled`,
    /// "Water current": a drift of the position, A and B unchanged), as an estimator
    /// believes it; the warm start is kept.
    ///
    /// # Errors
    /// [`RhcError::Input`] naming `current` when a component is not finite; the planner
    /// is then unchanged.
    pub fn set_current(&mut self, current: nalgebra::Vector2<f64>) -> Result<(), RhcError> {
        let model = self
            .fixed
            .problem
            .model
            .with_current(current)
            .map_err(|e| thaus_core::InputError::Invalid {
                field: "current".into(),
                value: format!("({}, {})", current.x, current.y),
                reason: e.to_string(),
            })?;
        self.fixed.robot_model = RobotModel::new(model, self.fixed.problem.v)?;
        self.fixed.problem.model = model;
        Ok(())
    }

    /// Forgets the previous plan: the next step starts cold (zero controls).
    pub fn reset(&mut self) {
        self.has_previous = false;
    }

    /// The last plan. Before the first step it is a placeholder of zero controls,
    /// flagged [`PlanStatus::Infeasible`].
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// One receding-horizon step: plans from the current beliefs, warm-started from the
    /// previous plan shifted by one stage (or from zero controls on the first step).
    ///
    /// # Errors
    /// [`RhcError::Mismatch`] when `divers` does not hold one belief per diver of the
    /// problem; [`RhcError::Input`] naming the belief when a belief is not finite or its
    /// covariance not positive semi-definite (then nothing changes, not even the warm
    /// start); [`RhcError::Estimation`] when the propagation of the beliefs fails during
    /// the solve, after which the next step starts cold.
    pub fn step(&mut self, robot: &Gaussian<6>, divers: &[DiverBelief]) -> Result<&Plan, RhcError> {
        // Checked before the warm start is shifted, so a refused step changes nothing.
        self.check_beliefs(robot, divers)?;
        if !self.has_previous && self.fixed.settings.scp.multi_start {
            return self.run_multi_start(robot, divers);
        }
        let guess = if self.has_previous {
            shift_one_stage(&mut self.controls);
            InitialGuess::Warm
        } else {
            self.controls.iter_mut().for_each(|c| *c = Input::zeros());
            InitialGuess::Zero
        };
        let s = &self.fixed.settings.scp;
        // Warm: resume the trust radius of the last solve, within [¼, 1]× the initial
        // one. The shifted plan is close to the new optimum, so a full-size first step
        // would mostly be rejected; but a radius that collapsed on the last problem
        // would cost one doubling per SCP iteration to recover on this one.
        let trust = if self.has_previous {
            self.scp
                .last_trust
                .clamp(s.warm_trust_floor * s.trust_initial, s.trust_initial)
        } else {
            s.trust_initial
        };
        self.run(robot, divers, trust, guess)
    }

    /// Solves once from the given initial controls (a cold start when they are zero),
    /// with the initial trust radius, ignoring and then replacing the warm start.
    ///
    /// # Errors
    /// As [`Planner::step`], and [`RhcError::Mismatch`] when `initial` does not hold one
    /// control per stage, [`RhcError::Input`] when one of them is not finite.
    pub fn solve_from(
        &mut self,
        robot: &Gaussian<6>,
        divers: &[DiverBelief],
        initial: &[Input],
    ) -> Result<&Plan, RhcError> {
        self.check_controls("initial", initial)?;
        self.controls.copy_from_slice(initial);
        self.run(
            robot,
            divers,
            self.fixed.settings.scp.trust_initial,
            InitialGuess::Given,
        )
    }

    /// Evaluates an arbitrary control sequence exactly from the given beliefs, without
    /// planning: its expected cost and its largest constraint violation (0 when every
    /// chance constraint holds). Controls outside the input limits are saturated first,
    /// as the planner would. The warm start is left untouched.
    ///
    /// # Errors
    /// As [`Planner::step`], and [`RhcError::Mismatch`] when `controls` does not hold one
    /// control per stage, [`RhcError::Input`] when one of them is not finite.
    pub fn evaluate(
        &mut self,
        robot: &Gaussian<6>,
        divers: &[DiverBelief],
        controls: &[Input],
    ) -> Result<(f64, f64), RhcError> {
        self.check_beliefs(robot, divers)?;
        self.check_controls("controls", controls)?;
        let model = &self.fixed.problem.model;
        for (dst, c) in self.candidate.iter_mut().zip(controls) {
            *dst = model.saturate(c);
        }
        self.predict(divers)?;
        let ev = self.fixed.evaluator(&self.prediction, robot, false);
        ev.evaluate(&self.candidate, &mut self.scp.trial)?;
        Ok((self.scp.trial.cost, self.scp.trial.max_violation))
    }

    /// The convex subproblem the SCP would solve at the plan `controls` from these
    /// beliefs, with trust radius `trust` (a fraction of each input limit) and penalty
    /// `rho`: for testing a [`crate::QpSolver`] on the planner's own subproblems. Controls
    /// outside the input limits are clamped first, as the planner would. The warm start
    /// is left untouched.
    ///
    /// # Errors
    /// As [`Planner::evaluate`], and [`RhcError::Input`] for a `trust` or `rho` that is
    /// not positive.
    pub fn subproblem(
        &mut self,
        robot: &Gaussian<6>,
        divers: &[DiverBelief],
        controls: &[Input],
        trust: f64,
        rho: f64,
    ) -> Result<&StageQp, RhcError> {
        validate::positive("trust", trust)?;
        validate::positive("rho", rho)?;
        // Checks, predicts the divers and evaluates the clamped controls into `candidate`
        // and `scp.trial`.
        self.evaluate(robot, divers, controls)?;
        let grad = self.fixed.settings.scp.covariance_gradient;
        let ev = self.fixed.evaluator(&self.prediction, robot, grad);
        ev.ensure_gradient(&self.candidate, &mut self.scp.trial);
        let (problem, e) = (&self.fixed.problem, &self.scp.trial);
        self.scp
            .stage
            .load(problem, &self.prediction, &self.candidate, e, trust, rho);
        Ok(&self.scp.stage)
    }

    /// Refuses a control sequence that does not hold one finite control per stage; `name`
    /// names it in the error.
    fn check_controls(&self, name: &'static str, controls: &[Input]) -> Result<(), RhcError> {
        let m = self.fixed.problem.horizon;
        if controls.len() != m {
            return Err(RhcError::Mismatch {
                what: name,
                expected: m,
                got: controls.len(),
            });
        }
        // The names are formatted only on failure.
        for (j, c) in controls.iter().enumerate() {
            for k in 0..3 {
                if !c[k].is_finite() {
                    validate::finite(&format!("{name}[{j}][{k}]"), c[k])?;
                }
            }
        }
        Ok(())
    }

    /// The divers' predicted beliefs and the goals, into `self.prediction`.
    fn predict(&mut self, divers: &[DiverBelief]) -> Result<(), RhcError> {
        predict_divers(
            &self.fixed.problem,
            divers,
            &mut self.diver_prop,
            &mut self.prediction,
        )
    }

    fn check_beliefs(&self, robot: &Gaussian<6>, divers: &[DiverBelief]) -> Result<(), RhcError> {
        if divers.len() != self.fixed.problem.divers.len() {
            return Err(RhcError::Mismatch {
                what: "diver beliefs",
                expected: self.fixed.problem.divers.len(),
                got: divers.len(),
            });
        }
        // The names are formatted only on failure: this runs every step.
        if let Some(v) = robot
            .mean
            .iter()
            .chain(robot.cov.iter())
            .find(|v| !v.is_finite())
        {
            validate::finite("robot belief", *v)?;
        }
        validate::psd("robot belief covariance", &robot.cov)?;
        for (k, d) in divers.iter().enumerate() {
            if validate::psd("diver belief covariance", &d.belief.cov).is_err() {
                validate::psd(&format!("diver[{k}] belief covariance"), &d.belief.cov)?;
            }
            let values = d.belief.mean.iter().chain(d.belief.cov.iter());
            if let Some(v) = values
                .chain(std::iter::once(&d.heading))
                .find(|v| !v.is_finite())
            {
                validate::finite(&format!("diver[{k}] belief"), *v)?;
            }
        }
        Ok(())
    }

    /// Plans; after a failure the warm start is forgotten (the next step starts cold).
    fn run(
        &mut self,
        robot: &Gaussian<6>,
        divers: &[DiverBelief],
        trust: f64,
        guess: InitialGuess,
    ) -> Result<&Plan, RhcError> {
        if let Err(e) = self.run_inner(robot, divers, trust, guess, Instant::now()) {
            self.has_previous = false;
            return Err(e);
        }
        Ok(&self.plan)
    }

    /// One solve from `self.controls`, its time budget counted from `start`.
    fn run_inner(
        &mut self,
        robot: &Gaussian<6>,
        divers: &[DiverBelief],
        trust: f64,
        guess: InitialGuess,
        start: Instant,
    ) -> Result<(), RhcError> {
        self.check_beliefs(robot, divers)?;
        let model = self.fixed.problem.model;
        for c in self.controls.iter_mut() {
            *c = model.saturate(c);
        }
        self.predict(divers)?;
        let grad = self.fixed.settings.scp.covariance_gradient;
        let ev = self.fixed.evaluator(&self.prediction, robot, grad);
        let tol = self.fixed.settings.scp.violation_tolerance;
        // A warm start that violates a constraint (the beliefs moved since the last
        // plan) is replaced by the stop-and-keep-clear plan when that one is feasible: the
        // SCP then starts from, and always keeps, a feasible plan.
        if self.has_previous {
            stop_and_keep_clear_plan(
                &model,
                &robot.mean,
                &self.prediction.diver_means,
                &mut self.candidate,
            );
            let warm_ok = ev.evaluate(&self.controls, &mut self.scp.trial).is_ok()
                && self.scp.trial.max_violation <= tol;
            if !warm_ok
                && ev.evaluate(&self.candidate, &mut self.scp.trial).is_ok()
                && self.scp.trial.max_violation <= tol
            {
                self.controls.copy_from_slice(&self.candidate);
            }
        }
        let settings = self.fixed.settings.scp;
        let (mut stats, mut best_found) =
            self.scp
                .solve(&ev, &settings, &mut self.controls, start, trust)?;
        // SCP and interior-point iterations of the feasibility phase and of a second solve.
        let (mut extra_scp, mut extra_qp) = (0, 0);
        let mut phase_evidence = f64::NAN;
        if !best_found && settings.feasibility_phase {
            // The feasibility phase: from the last iterate, the SCP minimises the ℓ₁
            // violation alone. If it reaches a feasible plan, the problem is solved again
            // from there; if not, its end point is the evidence of the verdict: how far
            // it is from a stationary point of the violation.
            let phase = Evaluator {
                feasibility_phase: true,
                with_cov_gradient: false,
                ..ev
            };
            let phase_settings = ScpSettings {
                constraint_sensitivity: false,
                ..settings
            };
            self.restoration.copy_from_slice(&self.controls);
            let (ps, _) = self.scp.solve(
                &phase,
                &phase_settings,
                &mut self.restoration,
                start,
                settings.trust_initial,
            )?;
            extra_scp += ps.iterations;
            extra_qp += ps.qp_iterations;
            self.controls.copy_from_slice(&self.restoration);
            ev.evaluate(&self.controls, &mut self.scp.current)?;
            if self.scp.current.max_violation <= tol {
                extra_scp += stats.iterations;
                extra_qp += stats.qp_iterations;
                (stats, best_found) = self.scp.solve(
                    &ev,
                    &settings,
                    &mut self.controls,
                    start,
                    settings.trust_initial,
                )?;
            } else {
                let c = self
                    .scp
                    .sensitivity
                    .certify(&ev, &self.controls, &self.scp.current, true);
                phase_evidence = c.violation_stationarity;
            }
        }
        let converged = stats.end == ScpEnd::Converged && self.scp.current.max_violation <= tol;
        let status = if converged {
            self.plan
                .set_trajectory(&self.controls, &self.scp.current, &self.prediction);
            // `trial` evaluates the returned plan in every branch, for the certificate.
            std::mem::swap(&mut self.scp.current, &mut self.scp.trial);
            PlanStatus::Converged
        } else if best_found {
            self.controls.copy_from_slice(&self.scp.best_controls);
            ev.evaluate(&self.controls, &mut self.scp.trial)?;
            self.plan
                .set_trajectory(&self.controls, &self.scp.trial, &self.prediction);
            // The time budget is checked before an iteration starts, so a solve it ended
            // spent fewer than `max_iterations`.
            PlanStatus::Stopped(match stats.end {
                ScpEnd::Budget if stats.iterations >= self.fixed.settings.scp.max_iterations => {
                    StopReason::IterationBudget
                }
                ScpEnd::Budget => StopReason::TimeBudget,
                ScpEnd::Stalled | ScpEnd::Converged => StopReason::Stalled,
            })
        } else {
            // No feasible plan: pick the least-violating of the previous plan's tail, a
            // stop-and-keep-clear plan and the last iterate — collisions first, then
            // everything else (see `violation_key`); flag it.
            let mut choice = (Fallback::LastIterate, violation_key(&self.scp.current));
            self.scp.best_controls.copy_from_slice(&self.controls);
            if self.has_previous {
                self.candidate
                    .copy_from_slice(self.plan.trajectory.controls());
                shift_one_stage(&mut self.candidate);
                if ev.evaluate(&self.candidate, &mut self.scp.trial).is_ok()
                    && violation_key(&self.scp.trial) < choice.1
                {
                    choice = (Fallback::PreviousTail, violation_key(&self.scp.trial));
                    self.scp.best_controls.copy_from_slice(&self.candidate);
                }
            }
            stop_and_keep_clear_plan(
                &model,
                &robot.mean,
                &self.prediction.diver_means,
                &mut self.candidate,
            );
            if ev.evaluate(&self.candidate, &mut self.scp.trial).is_ok()
                && violation_key(&self.scp.trial) < choice.1
            {
                choice = (Fallback::StopAndKeepClear, violation_key(&self.scp.trial));
                self.scp.best_controls.copy_from_slice(&self.candidate);
            }
            self.controls.copy_from_slice(&self.scp.best_controls);
            ev.evaluate(&self.controls, &mut self.scp.trial)?;
            self.plan
                .set_trajectory(&self.controls, &self.scp.trial, &self.prediction);
            PlanStatus::Infeasible(choice.0)
        };
        let mut nlp_kkt = self
            .scp
            .sensitivity
            .certify(&ev, &self.controls, &self.scp.trial, false);
        nlp_kkt.violation_stationarity = phase_evidence;
        // `converged` is a claim about the planning problem: its certificate decides.
        let status = match status {
            PlanStatus::Converged
                if nlp_kkt.residual.is_nan()
                    || nlp_kkt.residual > self.fixed.settings.scp.kkt_tolerance =>
            {
                PlanStatus::Stopped(StopReason::NotStationary)
            }
            s => s,
        };
        self.plan.status = status;
        self.plan.info = SolveInfo {
            scp_iterations: stats.iterations + extra_scp,
            qp_iterations: stats.qp_iterations + extra_qp,
            kkt_residual: stats.kkt_residual,
            nlp_kkt,
            penalty: stats.rho,
            solve_time: start.elapsed(),
            initial_guess: guess,
        };
        self.has_previous = true;
        Ok(())
    }
}

/// How a fallback candidate ranks (smaller is better): its largest collision violation
/// (divers and structures) first — diver and structure clearance before walls — then its
/// largest violation of any kind.
fn violation_key(e: &Evaluation) -> (f64, f64) {
    (e.max_collision_violation, e.max_violation)
}

/// The divers' predicted beliefs (OL or PCL, as the robot's) and the goal at every stage.
fn predict_divers(
    problem: &Problem,
    divers: &[DiverBelief],
    prop: &mut BeliefPropagator<4, 0>,
    out: &mut Prediction,
) -> Result<(), RhcError> {
    let m = problem.horizon;
    for (d, (model, belief)) in problem.divers.iter().zip(divers).enumerate() {
        prop.propagate_autonomous(model, &belief.belief, m)
            .map_err(|e| {
                RhcError::Input(thaus_core::InputError::Invalid {
                    field: format!("diver[{d}] belief"),
                    value: format!("{:?}", belief.belief.mean.as_slice()),
                    reason: e.to_string(),
                })
            })?;
        out.diver_means[d].copy_from_slice(prop.means());
        out.diver_covs[d].copy_from_slice(prop.covariances());
        let predicted = problem.chance_covariance == crate::ChanceCovariance::Predicted;
        let w = thaus_estimation::Model::process_cov(model);
        let covs = prop.covariances();
        let jac = prop.state_jacobians();
        out.diver_chance_pp[d][0] = covs[0].fixed_view::<2, 2>(0, 0).into_owned();
        let mut ol = covs[0];
        for i in 1..=m {
            let c = if i <= problem.open_loop_stages {
                ol = jac[i - 1] * ol * jac[i - 1].transpose() + w;
                ol
            } else {
                crate::eval::chance_covariance(predicted, &jac[i - 1], &covs[i - 1], &w, &covs[i])
            };
            out.diver_chance_pp[d][i] = c.fixed_view::<2, 2>(0, 0).into_owned();
        }
    }
    let g = problem.goal;
    let mut heading = divers[g.diver].heading;
    for i in 0..=m {
        let x = &out.diver_means[g.diver][i];
        let v = Vector2::new(x[2], x[3]);
        if v.norm() >= g.heading_speed_threshold {
            heading = thaus_diver::heading(&v, heading);
        }
        let [rx, ry] = thaus_core::angle::right_of(heading);
        let ahead = Vector2::new(heading.cos(), heading.sin());
        out.goals[i] = Vector2::new(x[0], x[1]) + Vector2::new(rx, ry) * g.right + ahead * g.ahead;
        // The bow towards the diver: the bearing from the goal to it (read only by a
        // heading term, so computed only for one).
        if problem.cost.q_heading > 0.0 {
            let to_diver = Vector2::new(x[0], x[1]) - out.goals[i];
            out.goal_headings[i] = if to_diver.norm() > 1e-9 {
                to_diver.y.atan2(to_diver.x)
            } else {
                heading
            };
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Propagation, ScpSettings};
    use nalgebra::{Matrix4, Matrix6, Vector4, Vector6};

    fn beliefs() -> (Gaussian<6>, DiverBelief) {
        let robot = Gaussian {
            mean: Vector6::zeros(),
            cov: Matrix6::from_diagonal(&Vector6::new(0.01, 0.01, 0.0025, 0.0025, 0.0025, 1e-4)),
        };
        let diver = DiverBelief {
            belief: Gaussian {
                mean: Vector4::new(2.0, -1.5, 0.25, 0.0),
                cov: Matrix4::from_diagonal(&Vector4::new(0.01, 0.01, 0.0025, 0.0025)),
            },
            heading: 0.0,
        };
        (robot, diver)
    }

    /// The adjoint gradient of J_Σ = Σ tr(Q̃_iΣ_i) (with ∂A/∂(x, y, ψ) from the model's
    /// symmetry) against a central difference of the exact J_Σ along directions in the
    /// controls: the chain rule through the linearised means must give the same slope.
    #[test]
    fn covariance_cost_gradient_matches_the_slope_of_the_exact_cost() {
        let (robot, diver) = beliefs();
        let mut checked = 0;
        for (mode, q_heading) in [
            (Propagation::PartiallyClosedLoop, 0.0),
            (Propagation::OpenLoop, 0.0),
            (Propagation::PartiallyClosedLoop, 5.0),
        ] {
            let mut problem = Problem::s5(mode);
            problem.cost.q_heading = q_heading;
            let m = problem.horizon;
            let mut planner = Planner::new(problem.clone(), ScpSettings::default()).unwrap();
            let solved = planner
                .step(&robot, &[diver])
                .unwrap()
                .trajectory
                .controls()
                .to_vec();
            let ev = planner.fixed.evaluator(&planner.prediction, &robot, true);
            let mut e = Evaluation::new(&problem);
            let mut probe = Evaluation::new(&problem);
            // A plan that turns the vehicle through several radians, so that the ψ
            // derivative is exercised away from ψ = 0.
            let turning: Vec<Input> = (0..m)
                .map(|j| {
                    let j = j as f64;
                    Input::new(
                        10.0 * (0.7 * j).sin(),
                        8.0 * (0.3 * j).cos(),
                        2.5 * (0.5 * j).sin(),
                    )
                })
                .collect();
            for controls in [solved, turning] {
                ev.evaluate(&controls, &mut e).unwrap();
                ev.ensure_gradient(&controls, &mut e);
                let (ajac, bjac) = (e.prop.state_jacobians(), e.prop.input_jacobians());
                for k in 0..4 {
                    let dir: Vec<Input> = (0..m)
                        .map(|j| {
                            let t = (j * 7 + k * 13) as f64;
                            Input::new(t.sin(), (1.3 * t).cos(), 0.1 * (0.7 * t).sin())
                        })
                        .collect();
                    let mut predicted = 0.0;
                    let mut dmu = Vector6::zeros();
                    for j in 0..m {
                        predicted += e.grad_cov_tau[j].dot(&dir[j]);
                        if j > 0 {
                            predicted += e.grad_cov_mu[j].dot(&dmu);
                        }
                        dmu = ajac[j] * dmu + bjac[j] * dir[j];
                    }
                    let h = 1e-4;
                    let mut at = |sign: f64| {
                        let c: Vec<Input> = controls
                            .iter()
                            .zip(&dir)
                            .map(|(c, d)| c + d * (sign * h))
                            .collect();
                        ev.evaluate(&c, &mut probe).unwrap();
                        probe.cost_cov
                    };
                    let slope = (at(1.0) - at(-1.0)) / (2.0 * h);
                    // Measured: relative differences 6e-10 … 2.3e-6 (the central
                    // differences inside the adjoint and here); leaving out ∂A/∂ψ gives 19 %.
                    assert!(
                        (slope - predicted).abs() <= 1e-5 * slope.abs() + 1e-10,
                        "{mode:?} direction {k}: slope {slope} against {predicted}"
                    );
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, 24);
    }

    /// The reverse-mode gradients of the certificate (`certificate.rs`) of the cost and
    /// of every chance-constraint margin, against central differences of the exact
    /// evaluation along directions in the controls, for OL and PCL, both κ sources, the
    /// predicted and the updated chance covariance and open-loop first stages.
    #[test]
    fn exact_gradients_match_the_slopes_of_the_cost_and_every_margin() {
        use crate::{ChanceCovariance, KappaSource};
        let (robot, diver) = beliefs();
        let mut worst: f64 = 0.0;
        let mut checked = 0;
        let mut collisions = 0;
        for mode in [Propagation::PartiallyClosedLoop, Propagation::OpenLoop] {
            for kappa in [KappaSource::Table, KappaSource::SmallObject] {
                for (cc, ol_stages) in [
                    (ChanceCovariance::Predicted, 0),
                    (ChanceCovariance::Updated, 0),
                    (ChanceCovariance::Predicted, 3),
                ] {
                    let mut problem = Problem::s5(mode);
                    problem.collision.kappa = kappa;
                    problem.chance_covariance = cc;
                    problem.open_loop_stages = ol_stages;
                    // The heading term of the cost too, in one covariance setting.
                    if ol_stages == 3 {
                        problem.cost.q_heading = 5.0;
                    }
                    let m = problem.horizon;
                    let mut planner =
                        Planner::new(problem.clone(), ScpSettings::default()).unwrap();
                    let solved = planner
                        .step(&robot, &[diver])
                        .unwrap()
                        .trajectory
                        .controls()
                        .to_vec();
                    let ev = planner.fixed.evaluator(&planner.prediction, &robot, true);
                    let mut e = Evaluation::new(&problem);
                    let mut probe = Evaluation::new(&problem);
                    let mut sens = Sensitivity::new(m, m * (problem.linear.len() + 1));
                    // The robot driven towards the diver, so that collision margins are
                    // small and κ is exercised in its grid.
                    let towards: Vec<Input> = (0..m)
                        .map(|j| {
                            let j = j as f64;
                            Input::new(12.0 + 3.0 * (0.7 * j).sin(), -6.0, 1.5 * (0.5 * j).sin())
                        })
                        .collect();
                    for controls in [solved, towards] {
                        ev.evaluate(&controls, &mut e).unwrap();
                        sens.prepare(&ev, &controls, &e);
                        // Function f: 0 the cost, 1 + k the linear margin k, then the
                        // collision margins.
                        let nl = e.lin_margin.len();
                        let nc = e.col_margin.len();
                        for f in 0..1 + nl + nc {
                            sens.clear();
                            if f == 0 {
                                sens.add_cost(&ev, &controls, &e, 1.0);
                            } else if f <= nl {
                                let k = f - 1;
                                let l = problem.linear.len();
                                sens.add_linear(&ev, &e, k / l + 1, k % l, 1.0, true);
                            } else {
                                let k = f - 1 - nl;
                                if e.col_margin[k].is_nan() || e.col_margin[k] >= 3.0 {
                                    continue; // far from the diver: skip the expensive κ
                                }
                                collisions += 1;
                                sens.add_collision(&ev, &e, k + 1, 0, 1.0, true);
                            }
                            sens.reverse(&e);
                            let value = |e: &Evaluation| match f {
                                0 => e.cost,
                                f if f <= nl => e.lin_margin[f - 1],
                                f => e.col_margin[f - 1 - nl],
                            };
                            for k in 0..2 {
                                let dir: Vec<Input> = (0..m)
                                    .map(|j| {
                                        let t = (j * 7 + k * 13 + f) as f64;
                                        Input::new(t.sin(), (1.3 * t).cos(), 0.2 * (0.7 * t).sin())
                                    })
                                    .collect();
                                let predicted: f64 =
                                    sens.grad.iter().zip(&dir).map(|(g, d)| g.dot(d)).sum();
                                let h = 1e-4;
                                let mut at = |sign: f64| {
                                    let c: Vec<Input> = controls
                                        .iter()
                                        .zip(&dir)
                                        .map(|(c, d)| c + d * (sign * h))
                                        .collect();
                                    ev.evaluate(&c, &mut probe).unwrap();
                                    value(&probe)
                                };
                                let slope = (at(1.0) - at(-1.0)) / (2.0 * h);
                                let err = (slope - predicted).abs() / (slope.abs().max(1e-2));
                                worst = worst.max(err);
                                assert!(
                                    err <= 1e-4,
                                    "{mode:?} {kappa:?} {cc:?} ol={ol_stages} function {f}: \
                                     slope {slope} against {predicted}"
                                );
                                checked += 1;
                            }
                        }
                    }
                }
            }
        }
        assert!(checked > 500, "{checked}");
        assert!(collisions > 50, "{collisions} collision margins checked");
        eprintln!(
            "worst relative difference {worst:e} over {checked} slopes, {collisions} collision margins"
        );
    }

    /// S5 with a circle and a polygon beside the path (the site of the structure tests).
    fn with_structures(mut problem: Problem) -> Problem {
        use thaus_core::obstacle::Obstacle;
        problem.obstacles = vec![
            Obstacle::circle("c", [1.6, 0.4], 0.3).unwrap(),
            Obstacle::polygon("p", &[[2.4, -0.9], [3.4, -0.6], [3.2, 0.1], [2.3, -0.2]]).unwrap(),
        ];
        problem
    }

    /// The reverse-mode gradients of the structures' margins (a circle's Mahalanobis
    /// margin with its κ, a polygon's face margin with its tightening, the faces held
    /// fixed as the certificate holds them) against central differences of the exact
    /// evaluation with the same faces, in the style of the test above: OL and PCL, both κ
    /// sources, the predicted and the updated chance covariance and open-loop first
    /// stages, at the solved plan and at one driven through the structures.
    #[test]
    fn exact_gradients_of_the_structures_margins_match_their_slopes() {
        use crate::{ChanceCovariance, KappaSource};
        let (robot, diver) = beliefs();
        let mut worst: f64 = 0.0;
        let (mut circles, mut faces) = (0, 0);
        let mut face_changes = std::collections::BTreeSet::new();
        for mode in [Propagation::PartiallyClosedLoop, Propagation::OpenLoop] {
            for kappa in [KappaSource::Table, KappaSource::SmallObject] {
                for (cc, ol_stages) in [
                    (ChanceCovariance::Predicted, 0),
                    (ChanceCovariance::Updated, 0),
                    (ChanceCovariance::Predicted, 3),
                ] {
                    let mut problem = with_structures(Problem::s5(mode));
                    problem.collision.kappa = kappa;
                    problem.chance_covariance = cc;
                    problem.open_loop_stages = ol_stages;
                    let m = problem.horizon;
                    let nd = problem.divers.len();
                    let nk = problem.collision_rows();
                    let mut planner =
                        Planner::new(problem.clone(), ScpSettings::default()).unwrap();
                    let solved = planner
                        .step(&robot, &[diver])
                        .unwrap()
                        .trajectory
                        .controls()
                        .to_vec();
                    let ev = planner.fixed.evaluator(&planner.prediction, &robot, true);
                    let mut e = Evaluation::new(&problem);
                    let mut probe = Evaluation::new(&problem);
                    let mut sens = Sensitivity::new(m, m * (problem.linear.len() + nk));
                    // North-east, through the circle, then east along the polygon's
                    // northern faces.
                    let through: Vec<Input> = (0..m)
                        .map(|j| {
                            let j = j as f64;
                            Input::new(14.0 - 1.2 * j, 4.0 + 2.0 * (0.4 * j).sin(), 0.8)
                        })
                        .collect();
                    for controls in [solved, through] {
                        ev.evaluate(&controls, &mut e).unwrap();
                        sens.prepare(&ev, &controls, &e);
                        for i in 1..=m {
                            for k in nd..nk {
                                let row = (i - 1) * nk + k;
                                let polygon = ev.body(i, k).is_none();
                                if polygon {
                                    face_changes.insert(e.face[(i - 1) * (nk - nd) + k - nd]);
                                }
                                if e.col_margin[row].is_nan() || e.col_margin[row] >= 4.0 {
                                    continue;
                                }
                                sens.clear();
                                sens.add_collision(&ev, &e, i, k, 1.0, true);
                                sens.reverse(&e);
                                for d in 0..2 {
                                    let dir: Vec<Input> = (0..m)
                                        .map(|j| {
                                            let t = (j * 7 + d * 13 + row) as f64;
                                            Input::new(
                                                t.sin(),
                                                (1.3 * t).cos(),
                                                0.2 * (0.7 * t).sin(),
                                            )
                                        })
                                        .collect();
                                    let predicted: f64 =
                                        sens.grad.iter().zip(&dir).map(|(g, d)| g.dot(d)).sum();
                                    let h = 1e-4;
                                    let mut at = |sign: f64| {
                                        let c: Vec<Input> = controls
                                            .iter()
                                            .zip(&dir)
                                            .map(|(c, d)| c + d * (sign * h))
                                            .collect();
                                        probe.face.copy_from_slice(&e.face);
                                        ev.evaluate_with_faces(&c, &mut probe).unwrap();
                                        probe.col_margin[row]
                                    };
                                    let slope = (at(1.0) - at(-1.0)) / (2.0 * h);
                                    let err = (slope - predicted).abs() / (slope.abs().max(1e-2));
                                    worst = worst.max(err);
                                    assert!(
                                        err <= 1e-4,
                                        "{mode:?} {kappa:?} {cc:?} ol={ol_stages} stage {i} row \
                                         {k} (polygon: {polygon}): slope {slope} against \
                                         {predicted}"
                                    );
                                    if polygon {
                                        faces += 1;
                                    } else {
                                        circles += 1;
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
        // Both kinds checked many times, and the polygon's rows on more than one face.
        assert!(
            circles > 200 && faces > 200,
            "{circles} circle, {faces} face slopes"
        );
        assert!(face_changes.len() >= 2, "faces used: {face_changes:?}");
        eprintln!(
            "worst relative difference {worst:e} over {circles} circle and {faces} face slopes"
        );
    }
}
