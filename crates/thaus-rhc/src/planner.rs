//! The receding-horizon planner: warm starts, budgets, outcomes and the fallback.

use std::time::{Duration, Instant};

use nalgebra::{Matrix4, Matrix6, Vector2, Vector3};
use thaus_core::{Gaussian, validate};
use thaus_diver::DiverState;
use thaus_dynamics::coupled::{Input, State};
use thaus_estimation::{BeliefPropagator, Propagation, RobotModel};

use crate::RhcError;
use crate::eval::{Evaluation, Evaluator, Prediction};
use crate::kappa::KappaEval;
use crate::problem::{Mode, Problem};
use crate::scp::{Scp, ScpEnd};
use crate::settings::PlannerSettings;
use crate::stage_qp::StageQp;

/// A diver's current belief, as the planner receives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiverBelief {
    /// The belief over (x, y, ẋ, ẏ).
    pub belief: Gaussian<4>,
    /// The diver's current heading (rad), kept while its predicted speed is below
    /// 1e-6 m/s (spec §1).
    pub heading: f64,
}

/// The outcome of a planning step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanStatus {
    /// The SCP converged to a plan that satisfies every constraint within tolerance.
    Converged,
    /// The SCP did not converge — the budget ran out, or the trust region collapsed
    /// first — but a feasible iterate was found: the plan is the best feasible one.
    BudgetExceeded,
    /// No feasible plan was found; the plan is a fallback (see [`Plan::fallback`]) and
    /// must not be taken as safe.
    Infeasible,
}

/// Which fallback an infeasible step returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fallback {
    /// The previous plan, shifted by one stage.
    PreviousTail,
    /// Brake, and push away from the nearest diver.
    StopAndKeepClear,
    /// The last SCP iterate (when it violates less than both others).
    LastIterate,
}

/// A plan over the horizon, with its exact evaluation.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The outcome.
    pub status: PlanStatus,
    /// Set when `status` is [`PlanStatus::Infeasible`].
    pub fallback: Option<Fallback>,
    /// SCP iterations (convex subproblems solved).
    pub iterations: usize,
    /// Interior-point iterations (Clarabel's or the Riccati method's), summed over the
    /// subproblems.
    pub qp_iterations: u32,
    /// KKT residual of the last convex subproblem (max of the primal and dual residual
    /// ∞-norms and the complementarity gap, on the unscaled data).
    pub kkt_residual: f64,
    /// Wall time of the step.
    pub solve_time: Duration,
    /// Exact expected cost of the plan.
    pub cost: f64,
    /// Largest constraint violation of the plan, evaluated exactly (0 when feasible).
    pub max_violation: f64,
    /// The controls τ_0..τ_{m−1}.
    pub controls: Vec<Input>,
    /// Robot means μ̂_0..μ̂_m.
    pub means: Vec<State>,
    /// Robot covariances Σ_0..Σ_m.
    pub covariances: Vec<Matrix6<f64>>,
    /// `diver_means[d][i]`, i = 0..=m.
    pub diver_means: Vec<Vec<DiverState>>,
    /// `diver_covariances[d][i]`, i = 0..=m.
    pub diver_covariances: Vec<Vec<Matrix4<f64>>>,
    /// Goal positions g_0..g_m.
    pub goals: Vec<Vector2<f64>>,
    /// κ per stage and diver, `kappa[(i − 1)·D + d]` for stages i = 1..m.
    pub kappa: Vec<f64>,
    /// Whether each κ came from outside the table's grid (then a conservative bound).
    pub kappa_outside_grid: Vec<bool>,
    /// Collision margins √(rᵀΣ_C⁻¹r) − √κ, same indexing as `kappa` (≥ 0 is safe).
    pub collision_margin: Vec<f64>,
    /// Linear-constraint margins, `linear_margin[(i − 1)·L + l]` (≥ 0 is satisfied).
    pub linear_margin: Vec<f64>,
}

impl Plan {
    fn new(problem: &Problem) -> Self {
        let m = problem.horizon;
        let nd = problem.divers.len();
        Self {
            status: PlanStatus::Infeasible,
            fallback: None,
            iterations: 0,
            qp_iterations: 0,
            kkt_residual: f64::NAN,
            solve_time: Duration::ZERO,
            cost: f64::NAN,
            max_violation: f64::NAN,
            controls: vec![Input::zeros(); m],
            means: vec![State::zeros(); m + 1],
            covariances: vec![Matrix6::zeros(); m + 1],
            diver_means: vec![vec![DiverState::zeros(); m + 1]; nd],
            diver_covariances: vec![vec![Matrix4::zeros(); m + 1]; nd],
            goals: vec![Vector2::zeros(); m + 1],
            kappa: vec![0.0; m * nd],
            kappa_outside_grid: vec![false; m * nd],
            collision_margin: vec![0.0; m * nd],
            linear_margin: vec![0.0; m * problem.linear.len()],
        }
    }

    /// The start of the next receding-horizon step if everything goes as planned: the
    /// robot and diver beliefs predicted for stage 1 (each diver's heading updated from
    /// its predicted velocity, as the goal is) and the controls shifted by one stage, the
    /// last repeated — the warm start [`Planner::step`] uses. For simulations and
    /// benchmarks; it allocates.
    pub fn predicted_start(
        &self,
        divers: &[DiverBelief],
    ) -> (Gaussian<6>, Vec<DiverBelief>, Vec<Input>) {
        let robot = Gaussian {
            mean: self.means[1],
            cov: self.covariances[1],
        };
        let divers = divers
            .iter()
            .enumerate()
            .map(|(d, b)| {
                let mean = self.diver_means[d][1];
                DiverBelief {
                    belief: Gaussian {
                        mean,
                        cov: self.diver_covariances[d][1],
                    },
                    heading: thaus_diver::heading(&Vector2::new(mean[2], mean[3]), b.heading),
                }
            })
            .collect();
        let mut controls = self.controls.clone();
        controls.rotate_left(1);
        let m = controls.len();
        if m > 1 {
            controls[m - 1] = controls[m - 2];
        }
        (robot, divers, controls)
    }

    /// Whether the plan satisfies every constraint (Converged or BudgetExceeded).
    pub fn is_feasible(&self) -> bool {
        self.status != PlanStatus::Infeasible
    }

    fn copy_evaluation(&mut self, controls: &[Input], e: &Evaluation, pred: &Prediction) {
        self.controls.copy_from_slice(controls);
        self.means.copy_from_slice(e.prop.means());
        self.covariances.copy_from_slice(e.prop.covariances());
        for (dst, src) in self.diver_means.iter_mut().zip(&pred.diver_means) {
            dst.copy_from_slice(src);
        }
        for (dst, src) in self.diver_covariances.iter_mut().zip(&pred.diver_covs) {
            dst.copy_from_slice(src);
        }
        self.goals.copy_from_slice(&pred.goals);
        self.kappa.copy_from_slice(&e.kappa);
        self.kappa_outside_grid
            .copy_from_slice(&e.kappa_outside_grid);
        self.collision_margin.copy_from_slice(&e.col_margin);
        self.linear_margin.copy_from_slice(&e.lin_margin);
        self.cost = e.cost;
        self.max_violation = e.max_violation;
    }
}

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
        }
    }
}

/// The receding-horizon planner. All storage is allocated in [`Planner::new`]; a step
/// allocates nothing of its own. Measured (valgrind's dhat, and a counting allocator),
/// the only allocation left is one per SCP iteration inside Clarabel's solve (its timer
/// map).
pub struct Planner {
    fixed: Fixed,
    diver_prop: BeliefPropagator<4, 0>,
    scp: Scp,
    prediction: Prediction,
    controls: Vec<Input>,
    candidate: Vec<Input>,
    has_previous: bool,
    plan: Plan,
}

impl Planner {
    /// A planner for `problem`; validates the problem and the settings and builds the
    /// solver of the convex subproblem once. `settings` may be [`crate::ScpSettings`]
    /// alone, with the default backend.
    pub fn new(problem: Problem, settings: impl Into<PlannerSettings>) -> Result<Self, RhcError> {
        let settings = settings.into();
        problem.validate()?;
        settings.validate()?;
        let m = problem.horizon;
        let kappa = KappaEval::new(
            problem.collision.kappa,
            problem.collision.delta,
            problem.combined_radius(),
        )?;
        let z_beta = thaus_chance::LinearChance::new(problem.beta)
            .map_err(|e| RhcError::Solver(e.to_string()))?
            .z();
        let v_inv = problem.v.try_inverse().ok_or_else(|| {
            RhcError::Input(thaus_core::InputError::Invalid {
                field: "v".into(),
                value: format!("{:?}", problem.v),
                reason: "not invertible".into(),
            })
        })?;
        let robot_model = RobotModel::new(problem.model, problem.v)
            .map_err(|e| RhcError::Solver(e.to_string()))?;
        let diver_prop = BeliefPropagator::new(
            match problem.mode {
                Mode::OpenLoop => Propagation::OpenLoop,
                Mode::PartiallyClosedLoop => Propagation::PartiallyClosedLoop,
            },
            m,
        )
        .map_err(|e| RhcError::Solver(e.to_string()))?;
        let stage = StageQp::new(&problem);
        let scp = Scp {
            backend: settings.qp.build(&stage)?,
            stage,
            current: Evaluation::new(&problem),
            trial: Evaluation::new(&problem),
            trial_controls: vec![Input::zeros(); m],
            best_controls: vec![Input::zeros(); m],
            last_trust: settings.scp.trust_initial,
        };
        Ok(Self {
            diver_prop,
            prediction: Prediction::new(&problem),
            plan: Plan::new(&problem),
            controls: vec![Input::zeros(); m],
            candidate: vec![Input::zeros(); m],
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
    ///
    /// [`RhcError::Input`] for invalid settings, [`RhcError::Solver`] if the new solver
    /// cannot be built; the planner then keeps its settings.
    pub fn set_settings(&mut self, settings: PlannerSettings) -> Result<(), RhcError> {
        settings.validate()?;
        if settings.qp != self.fixed.settings.qp {
            self.scp.backend = settings.qp.build(&self.scp.stage)?;
        }
        self.fixed.settings = settings;
        Ok(())
    }

    /// Forgets the previous plan: the next step starts cold (zero controls).
    pub fn reset(&mut self) {
        self.has_previous = false;
    }

    /// The last plan.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// One receding-horizon step: plans from the current beliefs, warm-started from the
    /// previous plan shifted by one stage (or from zero controls on the first step).
    pub fn step(&mut self, robot: &Gaussian<6>, divers: &[DiverBelief]) -> Result<&Plan, RhcError> {
        // Checked before the warm start is shifted, so a refused step changes nothing.
        self.check_beliefs(robot, divers)?;
        if self.has_previous {
            let m = self.fixed.problem.horizon;
            self.controls.copy_within(1..m, 0);
            self.controls[m - 1] = self.controls[m.saturating_sub(2)];
        } else {
            self.controls.iter_mut().for_each(|c| *c = Input::zeros());
        }
        let s = &self.fixed.settings.scp;
        // Warm: resume the trust radius of the last solve, within [¼, 1]× the initial
        // one: a radius that collapsed on the last problem costs a doubling per SCP
        // iteration to recover on this one. Measured on S5-CL (1000 PCLRHC episodes,
        // seed 2025, `cl_diag 1000`): floor 10⁻² → ¼: 6.37 → 6.01 SCP iterations per
        // step, interior-point iterations −6.5 %, collision steps 87 → 82; with no
        // floor below 1× (always the initial radius) −12.6 % but 104 collision steps.
        let trust = if self.has_previous {
            self.scp
                .last_trust
                .clamp(s.warm_trust_floor * s.trust_initial, s.trust_initial)
        } else {
            s.trust_initial
        };
        self.run(robot, divers, trust)
    }

    /// Solves once from the given initial controls (a cold start when they are zero),
    /// with the initial trust radius, ignoring and then replacing the warm start.
    pub fn solve_from(
        &mut self,
        robot: &Gaussian<6>,
        divers: &[DiverBelief],
        initial: &[Input],
    ) -> Result<&Plan, RhcError> {
        if initial.len() != self.fixed.problem.horizon {
            return Err(RhcError::Mismatch {
                what: "initial controls",
                expected: self.fixed.problem.horizon,
                got: initial.len(),
            });
        }
        for (j, c) in initial.iter().enumerate() {
            for k in 0..3 {
                if !c[k].is_finite() {
                    validate::finite(&format!("initial[{j}][{k}]"), c[k])?;
                }
            }
        }
        self.controls.copy_from_slice(initial);
        self.run(robot, divers, self.fixed.settings.scp.trust_initial)
    }

    /// Evaluates an arbitrary control sequence exactly from the given beliefs, without
    /// planning: its expected cost and its largest constraint violation (0 when every
    /// chance constraint holds). Controls outside the input limits are clamped first, as
    /// the planner would. The warm start is left untouched.
    pub fn evaluate(
        &mut self,
        robot: &Gaussian<6>,
        divers: &[DiverBelief],
        controls: &[Input],
    ) -> Result<(f64, f64), RhcError> {
        self.check_beliefs(robot, divers)?;
        if controls.len() != self.fixed.problem.horizon {
            return Err(RhcError::Mismatch {
                what: "controls",
                expected: self.fixed.problem.horizon,
                got: controls.len(),
            });
        }
        let tau_max = self.fixed.problem.model.tau_max();
        for (dst, c) in self.candidate.iter_mut().zip(controls) {
            for k in 0..3 {
                validate::finite("controls", c[k])?;
                dst[k] = c[k].clamp(-tau_max[k], tau_max[k]);
            }
        }
        predict_divers(
            &self.fixed.problem,
            divers,
            &mut self.diver_prop,
            &mut self.prediction,
        )?;
        let ev = self.fixed.evaluator(&self.prediction, robot, false);
        ev.evaluate(&self.candidate, &mut self.scp.trial)
            .map_err(|e| RhcError::Propagation(e.to_string()))?;
        Ok((self.scp.trial.cost, self.scp.trial.max_violation))
    }

    /// The convex subproblem the SCP would solve at the plan `controls` from these
    /// beliefs, with trust radius `trust` (a fraction of each input limit) and penalty
    /// `rho`: for testing a [`crate::QpSolver`] on the planner's own subproblems. Controls
    /// outside the input limits are clamped first, as the planner would. The warm start
    /// is left untouched.
    ///
    /// # Errors
    ///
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
        let goals = &self.prediction.goals;
        let (problem, e) = (&self.fixed.problem, &self.scp.trial);
        self.scp
            .stage
            .load(problem, goals, &self.candidate, e, trust, rho);
        Ok(&self.scp.stage)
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
    ) -> Result<&Plan, RhcError> {
        if let Err(e) = self.run_inner(robot, divers, trust) {
            self.has_previous = false;
            return Err(e);
        }
        Ok(&self.plan)
    }

    fn run_inner(
        &mut self,
        robot: &Gaussian<6>,
        divers: &[DiverBelief],
        trust: f64,
    ) -> Result<(), RhcError> {
        let start = Instant::now();
        self.check_beliefs(robot, divers)?;
        let tau_max = self.fixed.problem.model.tau_max();
        for c in self.controls.iter_mut() {
            for k in 0..3 {
                c[k] = c[k].clamp(-tau_max[k], tau_max[k]);
            }
        }
        predict_divers(
            &self.fixed.problem,
            divers,
            &mut self.diver_prop,
            &mut self.prediction,
        )?;
        let grad = self.fixed.settings.scp.covariance_gradient;
        let ev = self.fixed.evaluator(&self.prediction, robot, grad);
        let tol = self.fixed.settings.scp.violation_tolerance;
        // A warm start that violates a constraint (the beliefs moved since the last
        // plan) is replaced by the stop-and-keep-clear plan when that one is feasible: the
        // SCP then starts from, and always keeps, a feasible plan.
        if self.has_previous {
            stop_and_keep_clear(
                &self.fixed.problem,
                robot,
                &self.prediction,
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
        let (stats, best_found) = self.scp.solve(
            &ev,
            &self.fixed.settings.scp,
            &mut self.controls,
            start,
            trust,
        )?;
        let plan = &mut self.plan;
        plan.iterations = stats.iterations;
        plan.qp_iterations = stats.qp_iterations;
        plan.kkt_residual = stats.kkt_residual;
        plan.fallback = None;
        if stats.end == ScpEnd::Converged && self.scp.current.max_violation <= tol {
            plan.status = PlanStatus::Converged;
            plan.copy_evaluation(&self.controls, &self.scp.current, &self.prediction);
        } else if best_found {
            plan.status = PlanStatus::BudgetExceeded;
            self.controls.copy_from_slice(&self.scp.best_controls);
            ev.evaluate(&self.controls, &mut self.scp.trial)
                .map_err(|e| RhcError::Propagation(e.to_string()))?;
            let plan = &mut self.plan;
            plan.copy_evaluation(&self.controls, &self.scp.trial, &self.prediction);
        } else {
            // No feasible plan: pick the least-violating of the previous plan's tail, a
            // stop-and-keep-clear plan and the last iterate — collisions first, then
            // everything else (see `violation_key`); flag it.
            plan.status = PlanStatus::Infeasible;
            let mut choice = (Fallback::LastIterate, violation_key(&self.scp.current));
            self.scp.best_controls.copy_from_slice(&self.controls);
            if self.has_previous {
                let m = self.fixed.problem.horizon;
                self.candidate.copy_from_slice(&self.plan.controls);
                self.candidate.copy_within(1..m, 0);
                self.candidate[m - 1] = self.candidate[m.saturating_sub(2)];
                if ev.evaluate(&self.candidate, &mut self.scp.trial).is_ok()
                    && violation_key(&self.scp.trial) < choice.1
                {
                    choice = (Fallback::PreviousTail, violation_key(&self.scp.trial));
                    self.scp.best_controls.copy_from_slice(&self.candidate);
                }
            }
            stop_and_keep_clear(
                &self.fixed.problem,
                robot,
                &self.prediction,
                &mut self.candidate,
            );
            if ev.evaluate(&self.candidate, &mut self.scp.trial).is_ok()
                && violation_key(&self.scp.trial) < choice.1
            {
                choice = (Fallback::StopAndKeepClear, violation_key(&self.scp.trial));
                self.scp.best_controls.copy_from_slice(&self.candidate);
            }
            self.controls.copy_from_slice(&self.scp.best_controls);
            ev.evaluate(&self.controls, &mut self.scp.trial)
                .map_err(|e| RhcError::Propagation(e.to_string()))?;
            let plan = &mut self.plan;
            plan.fallback = Some(choice.0);
            plan.copy_evaluation(&self.controls, &self.scp.trial, &self.prediction);
        }
        self.has_previous = true;
        self.plan.solve_time = start.elapsed();
        Ok(())
    }
}

/// How a fallback candidate ranks (smaller is better): its largest collision violation
/// first — diver safety before walls — then its largest violation of any kind.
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
        heading = thaus_diver::heading(&Vector2::new(x[2], x[3]), heading);
        let [rx, ry] = thaus_core::angle::right_of(heading);
        let ahead = Vector2::new(heading.cos(), heading.sin());
        out.goals[i] = Vector2::new(x[0], x[1]) + Vector2::new(rx, ry) * g.right + ahead * g.ahead;
    }
    Ok(())
}

/// The stop-and-keep-clear plan: brake every body velocity within about a second and
/// push, at half the force limit, away from the nearest diver's predicted position.
fn stop_and_keep_clear(
    problem: &Problem,
    robot: &Gaussian<6>,
    pred: &Prediction,
    out: &mut [Input],
) {
    let model = &problem.model;
    let mass = model.params().mass_diagonal();
    let tau_max = model.tau_max();
    let mut x = robot.mean;
    for (i, u) in out.iter_mut().enumerate() {
        let p = Vector2::new(x[0], x[1]);
        let mut away = Vector2::zeros();
        let mut nearest = f64::INFINITY;
        for d in &pred.diver_means {
            let r = p - Vector2::new(d[i][0], d[i][1]);
            if r.norm() < nearest {
                nearest = r.norm();
                away = if r.norm() > 1e-9 {
                    r / r.norm()
                } else {
                    Vector2::new(0.0, 1.0)
                };
            }
        }
        let (c, s) = (x[2].cos(), x[2].sin());
        let f = away * 0.5;
        // World → body: X = c·Fx + s·Fy, Y = −s·Fx + c·Fy.
        let push = Vector3::new(
            (c * f[0] + s * f[1]) * tau_max[0],
            (-s * f[0] + c * f[1]) * tau_max[1],
            0.0,
        );
        let brake = Vector3::new(-mass[0] * x[3], -mass[1] * x[4], -mass[2] * x[5]);
        let raw = push + brake;
        *u = model.saturate(&raw);
        x = model.step(&x, u);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ScpSettings;
    use nalgebra::{Vector4, Vector6};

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
        for mode in [Mode::PartiallyClosedLoop, Mode::OpenLoop] {
            let problem = Problem::s5(mode);
            let m = problem.horizon;
            let mut planner = Planner::new(problem.clone(), ScpSettings::default()).unwrap();
            let solved = planner.step(&robot, &[diver]).unwrap().controls.clone();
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
        assert_eq!(checked, 16);
    }
}
