//! Sequential convex programming with a trust region and an exact ℓ₁ merit function.

use std::time::{Duration, Instant};

use nalgebra::Vector3;
use thaus_core::{InputError, validate};

use crate::certificate::Sensitivity;
use crate::error::RhcError;
use crate::eval::{Evaluation, Evaluator};
use crate::stage_qp::{QpSolver, StageQp};

/// Settings of the SCP solver. The defaults are those every measurement in the crate's
/// documentation was taken with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScpSettings {
    /// Largest number of convex subproblems per solve (the iteration budget; default 30).
    pub max_iterations: usize,
    /// Optional wall-time budget. `None` (the default) keeps runs bit-for-bit
    /// reproducible: a time budget makes the result depend on the machine's speed.
    pub time_budget: Option<Duration>,
    /// Initial trust radius, as a fraction of each input limit (∞-norm on δτ; default
    /// 0.5).
    pub trust_initial: f64,
    /// The solve stops when the trust radius shrinks below this (default 1e-6).
    pub trust_min: f64,
    /// Largest trust radius (default 2, which covers the whole input box).
    pub trust_max: f64,
    /// The factor on the trust radius after a step the model predicted well
    /// ([`trust_grow_ratio`](Self::trust_grow_ratio)) that reached the trust boundary
    /// (default 2).
    pub trust_growth: f64,
    /// The actual/predicted reduction ratio above which a step that reached the trust
    /// boundary grows the radius (default 0.75).
    pub trust_grow_ratio: f64,
    /// The factor on the trust radius (on the step's length if shorter) after a rejected
    /// step, and on the radius after a subproblem the solver failed (default 0.25).
    pub trust_shrink: f64,
    /// The fraction of a rejected step tried once more before the trust region shrinks:
    /// accepted on the same ratio test against that fraction of the predicted reduction,
    /// it sets the radius to the same fraction of the step (default 0.5, the half step).
    pub backtrack: f64,
    /// A warm start resumes the trust radius its previous solve ended with, within
    /// [floor·[`trust_initial`](Self::trust_initial), `trust_initial`] (default 0.25).
    pub warm_trust_floor: f64,
    /// Initial ℓ₁ penalty ρ on constraint violation; raised when the duals exceed it
    /// (default 100).
    pub penalty_initial: f64,
    /// The penalty is not raised beyond this: larger values only ruin the subproblem's
    /// conditioning (default 1e6).
    pub penalty_max: f64,
    /// Convergence: the largest step, as a fraction of the input limit (default 1e-3).
    pub step_tolerance: f64,
    /// Largest constraint violation accepted as feasible (units of the constraint:
    /// metres for linear constraints, Mahalanobis distance for collisions; default
    /// 1e-6).
    pub violation_tolerance: f64,
    /// Convergence: predicted merit reduction below this (relative to 1 + |merit|;
    /// default 1e-3).
    pub reduction_tolerance: f64,
    /// Step acceptance threshold on actual/predicted reduction (default 0.1).
    pub accept_ratio: f64,
    /// Include the gradient of tr(QΣ) with respect to the plan (the adjoint pass; default
    /// on).
    pub covariance_gradient: bool,
    /// First-order-correct subproblems: add to each subproblem's linear terms the
    /// chance constraints' covariance sensitivities (∂Σ/∂τ through the tightening √(αᵀΣα),
    /// Σ_C and κ), weighted by the least-squares multipliers at the current plan, so
    /// that a fixed point of the SCP meets the first-order conditions of the planning
    /// problem, not only of its zero-order model (`certificate.rs`; default off: the
    /// zero-order subproblems of acados' zoRO, which hold Σ, κ and the tightening at the
    /// plan they are built at). Needs [`covariance_gradient`](Self::covariance_gradient).
    pub constraint_sensitivity: bool,
    /// A plan is [`Converged`](crate::PlanStatus::Converged) only when its certificate
    /// [`SolveInfo::nlp_kkt`](crate::SolveInfo::nlp_kkt) is at most this (default 1e-3);
    /// an SCP that stops making progress above it reports
    /// [`StopReason::NotStationary`](crate::StopReason::NotStationary).
    pub kkt_tolerance: f64,
    /// When the SCP ends without a feasible plan, run the feasibility phase: the SCP
    /// again from its last iterate, minimising the ℓ₁ violation alone; a feasible end
    /// point is optimised from, an infeasible one is the evidence of the `Infeasible`
    /// verdict ([`NlpKkt::violation_stationarity`](crate::NlpKkt::violation_stationarity);
    /// default on).
    pub feasibility_phase: bool,
    /// On a cold step (the first, or the one after a reset or a failure) of
    /// [`Planner::step`](crate::Planner::step), solve from each of the starts of
    /// [`InitialGuess::COLD`](crate::InitialGuess::COLD) — zero controls, the goal-seeking
    /// rollout, the stop-and-keep-clear plan — and keep the best: the feasible plan of
    /// least cost, else the least-violating one (collisions first). Costs up to three
    /// solves, within one time budget (default off).
    pub multi_start: bool,
    /// Print one line per SCP iteration on standard error: trust radius, penalty, merit,
    /// predicted and actual reduction, the QP solver's iteration count and wall time,
    /// penalty raises, failed subproblems (default off). It changes no result.
    pub trace: bool,
}

impl Default for ScpSettings {
    fn default() -> Self {
        Self {
            max_iterations: 30,
            time_budget: None,
            trust_initial: 0.5,
            trust_min: 1e-6,
            trust_max: 2.0,
            trust_growth: 2.0,
            trust_grow_ratio: 0.75,
            trust_shrink: 0.25,
            backtrack: 0.5,
            warm_trust_floor: 0.25,
            penalty_initial: 100.0,
            penalty_max: 1e6,
            step_tolerance: 1e-3,
            violation_tolerance: 1e-6,
            reduction_tolerance: 1e-3,
            accept_ratio: 0.1,
            covariance_gradient: true,
            constraint_sensitivity: false,
            kkt_tolerance: 1e-3,
            feasibility_phase: true,
            multi_start: false,
            trace: false,
        }
    }
}

impl ScpSettings {
    /// Checks every field.
    ///
    /// # Errors
    ///
    /// [`InputError`] naming the first field out of its range.
    pub fn validate(&self) -> Result<(), InputError> {
        if self.max_iterations == 0 {
            return Err(validate::out_of_range("scp.max_iterations", 0.0, ">= 1"));
        }
        validate::positive("scp.trust_initial", self.trust_initial)?;
        validate::positive("scp.trust_min", self.trust_min)?;
        validate::positive("scp.trust_max", self.trust_max)?;
        if self.trust_min > self.trust_initial || self.trust_initial > self.trust_max {
            return Err(validate::out_of_range(
                "scp.trust_initial",
                self.trust_initial,
                "between scp.trust_min and scp.trust_max",
            ));
        }
        validate::finite("scp.trust_growth", self.trust_growth)?;
        if self.trust_growth <= 1.0 {
            return Err(validate::out_of_range(
                "scp.trust_growth",
                self.trust_growth,
                "> 1",
            ));
        }
        validate::open_interval("scp.trust_grow_ratio", self.trust_grow_ratio, 0.0, 1.0)?;
        validate::open_interval("scp.trust_shrink", self.trust_shrink, 0.0, 1.0)?;
        validate::open_interval("scp.backtrack", self.backtrack, 0.0, 1.0)?;
        validate::positive("scp.warm_trust_floor", self.warm_trust_floor)?;
        if self.warm_trust_floor > 1.0 {
            return Err(validate::out_of_range(
                "scp.warm_trust_floor",
                self.warm_trust_floor,
                "<= 1",
            ));
        }
        validate::positive("scp.penalty_initial", self.penalty_initial)?;
        validate::finite("scp.penalty_max", self.penalty_max)?;
        if self.penalty_max < self.penalty_initial {
            return Err(validate::out_of_range(
                "scp.penalty_max",
                self.penalty_max,
                ">= scp.penalty_initial",
            ));
        }
        validate::positive("scp.step_tolerance", self.step_tolerance)?;
        validate::positive("scp.violation_tolerance", self.violation_tolerance)?;
        validate::positive("scp.reduction_tolerance", self.reduction_tolerance)?;
        validate::open_interval("scp.accept_ratio", self.accept_ratio, 0.0, 1.0)?;
        validate::positive("scp.kkt_tolerance", self.kkt_tolerance)?;
        Ok(())
    }
}

/// A step reached the trust boundary when its largest component is at least this
/// fraction of the radius (the solver's tolerances keep it from reaching it exactly).
const AT_BOUNDARY: f64 = 0.99;

/// An accepted step whose ratio of actual to predicted reduction lies in this band
/// confirms the convex model: if it gained less than the reduction tolerance, the next
/// subproblem would predict less still.
const MODEL_CONFIRMED: std::ops::RangeInclusive<f64> = 0.5..=1.5;

/// How an SCP solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ScpEnd {
    /// Small step (or no predicted progress) and a feasible plan.
    Converged,
    /// Iteration or time budget spent.
    Budget,
    /// The trust region collapsed without a feasible plan, or the convex solver failed.
    Stalled,
}

/// Statistics of a solve.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ScpStats {
    pub end: ScpEnd,
    pub iterations: usize,
    pub qp_iterations: u32,
    pub kkt_residual: f64,
    pub rho: f64,
}

/// Workspace of the SCP loop: built once per planner.
pub(crate) struct Scp {
    /// The solver of the subproblems.
    pub backend: Box<dyn QpSolver + Send>,
    /// The subproblem of the current iteration.
    pub stage: StageQp,
    pub current: Evaluation,
    pub trial: Evaluation,
    pub trial_controls: Vec<Vector3<f64>>,
    pub best_controls: Vec<Vector3<f64>>,
    /// The exact gradients and the certificate.
    pub sensitivity: Sensitivity,
    /// The trust radius the last solve ended with: a warm start begins there, since the
    /// shifted plan is close to the optimum and the first full-size step would mostly be
    /// rejected.
    pub last_trust: f64,
}

impl Scp {
    /// Improves `controls` in place; on return `controls` and `self.current` hold the
    /// final iterate, and `best_controls` the best feasible one if any (`best_found`).
    pub fn solve(
        &mut self,
        ev: &Evaluator<'_>,
        settings: &ScpSettings,
        controls: &mut [Vector3<f64>],
        start: Instant,
        initial_trust: f64,
    ) -> Result<(ScpStats, bool), RhcError> {
        let problem = ev.problem;
        let tol = settings.violation_tolerance;
        let trace = settings.trace;
        ev.evaluate(controls, &mut self.current)?;
        let mut best_found = false;
        let mut best_cost = f64::INFINITY;
        // Only the controls of the best feasible iterate are kept (copying a whole
        // evaluation would allocate); the planner re-evaluates them if it returns them.
        let mut record_best = |scp: &mut Self, c: &[Vector3<f64>]| {
            if scp.current.max_violation <= tol && scp.current.cost < best_cost {
                best_cost = scp.current.cost;
                scp.best_controls.copy_from_slice(c);
                best_found = true;
            }
        };
        record_best(self, controls);
        let mut rho = settings.penalty_initial;
        let mut trust = initial_trust;
        let mut stats = ScpStats {
            end: ScpEnd::Budget,
            iterations: 0,
            qp_iterations: 0,
            kkt_residual: f64::NAN,
            rho,
        };
        for _ in 0..settings.max_iterations {
            if settings
                .time_budget
                .is_some_and(|budget| start.elapsed() >= budget)
            {
                stats.end = ScpEnd::Budget;
                break;
            }
            stats.iterations += 1;
            if settings.constraint_sensitivity && ev.with_cov_gradient {
                if !self.current.gradient_valid {
                    self.sensitivity.certify(ev, controls, &self.current, false);
                    self.sensitivity
                        .corrected_gradient(ev, controls, &mut self.current);
                }
            } else {
                ev.ensure_gradient(controls, &mut self.current);
            }
            let t0 = trace.then(Instant::now);
            self.stage
                .load(problem, ev.prediction, controls, &self.current, trust, rho);
            let res = self
                .backend
                .solve(&self.stage)
                .map_err(|e| RhcError::Solver(e.to_string()))?;
            let solve_us = t0.map_or(0.0, |t| t.elapsed().as_secs_f64() * 1e6);
            stats.qp_iterations += res.iterations;
            if !res.solved {
                if trace {
                    eprintln!("qp-failed it {}", stats.iterations);
                }
                trust *= settings.trust_shrink;
                if trust < settings.trust_min {
                    stats.end = ScpEnd::Stalled;
                    break;
                }
                continue;
            }
            stats.kkt_residual = res.kkt_residual;
            // Keep the penalty above the multipliers, or the ℓ₁ merit is not exact. Only
            // when the linearised constraints are met: with a positive slack the
            // multiplier equals ρ by construction, and raising ρ would not end. The
            // subproblem is not solved again: its solution has no slack (≤ the
            // violation tolerance) and multipliers ≤ ρ, so it meets the optimality
            // conditions of the subproblem priced with any larger ρ as well (up to the
            // slack's price·s, below 1e-6·ρ per linear row and 1e-5·ρ per collision
            // row, whose price is 10ρ). Solving again returned the same step
            // and, with multipliers a rounding error above the new ρ/2, raised ρ again
            // (measured: 6 % of all subproblems on S5-CL).
            if res.max_slack <= settings.violation_tolerance
                && res.max_chance_dual > 0.5 * rho
                && rho < settings.penalty_max
            {
                rho = (2.0 * res.max_chance_dual).min(settings.penalty_max);
                stats.rho = rho;
                if trace {
                    eprintln!("rho-raise it {} rho {rho:.1}", stats.iterations);
                }
            }
            let merit = self.current.cost + rho * self.current.violation_sum;
            let predicted = merit - (self.current.cost + res.objective);
            let step_max = self
                .backend
                .step()
                .iter()
                .zip(std::iter::repeat(problem.model.tau_max()))
                .map(|(s, t)| s.component_div(&t).amax())
                .fold(0.0f64, f64::max);
            if predicted <= settings.reduction_tolerance * (1.0 + merit.abs())
                || step_max <= settings.step_tolerance
            {
                stats.end = if self.current.max_violation <= tol {
                    ScpEnd::Converged
                } else {
                    ScpEnd::Stalled
                };
                break;
            }
            let trial_merit = self.try_step(ev, controls, 1.0, rho);
            let ratio = (merit - trial_merit) / predicted;
            if trace {
                eprintln!(
                    "qp {:.0}us it {} trust {trust:.2e} rho {rho:.1} merit {merit:.6} pred {predicted:.3e} trial {trial_merit:.6} ratio {ratio:.3} step {step_max:.2e} viol {:.2e} qpit {}",
                    solve_us, stats.iterations, self.current.max_violation, res.iterations
                );
            }
            if ratio >= settings.accept_ratio {
                controls.copy_from_slice(&self.trial_controls);
                std::mem::swap(&mut self.current, &mut self.trial);
                ev.reselect_faces(&mut self.current);
                record_best(self, controls);
                // A step the model predicted well (ratio near 1) that gained less than
                // the tolerance: the next subproblem would predict less still, so stop
                // here rather than solve it only to confirm.
                let gained = merit - trial_merit;
                if MODEL_CONFIRMED.contains(&ratio)
                    && gained <= settings.reduction_tolerance * (1.0 + merit.abs())
                    && self.current.max_violation <= tol
                {
                    stats.end = ScpEnd::Converged;
                    break;
                }
                if ratio > settings.trust_grow_ratio && step_max >= AT_BOUNDARY * trust {
                    trust = (settings.trust_growth * trust).min(settings.trust_max);
                }
            } else {
                // One step back along the same direction before the trust region
                // shrinks: a trial costs an evaluation, a new subproblem about ten
                // times as much. The half step is held to an Armijo-type test: the same
                // ratio against half the predicted reduction, which the convex model's
                // reduction at α = ½ is at least (so the test is weaker than the model's
                // own prediction at ½ would be). Measured on S5-CL (1000 PCLRHC episodes,
                // seed 2025): SCP iterations per step 7.67 → 6.67, wall time 61 → 46 s,
                // collision step rate 0.0014 → 0.0013, tracking median 2.54 → 2.46 m; a
                // second halving did not pay (6.50 iterations, 48 s).
                let half_merit = self.try_step(ev, controls, settings.backtrack, rho);
                let half_ratio = (merit - half_merit) / (settings.backtrack * predicted);
                if trace {
                    eprintln!("half-step trial {half_merit:.6} ratio {half_ratio:.3}");
                }
                if half_ratio >= settings.accept_ratio {
                    controls.copy_from_slice(&self.trial_controls);
                    std::mem::swap(&mut self.current, &mut self.trial);
                    ev.reselect_faces(&mut self.current);
                    record_best(self, controls);
                    trust = settings.backtrack * step_max.min(trust);
                    continue;
                }
                trust = settings.trust_shrink * step_max.min(trust);
                if trust < settings.trust_min {
                    stats.end = if self.current.max_violation <= tol {
                        ScpEnd::Converged
                    } else {
                        ScpEnd::Stalled
                    };
                    break;
                }
            }
        }
        stats.rho = rho;
        self.last_trust = trust;
        Ok((stats, best_found))
    }

    /// Evaluates the trial plan `controls + α·step` (clamped to the input limits) into
    /// `self.trial`, on the polygons' faces of the current iterate (those its subproblem
    /// was built with, so that the actual and the predicted reductions are of the same
    /// problem), and returns its merit; a trial whose propagation fails gets an infinite
    /// merit, so it is rejected like one that does not descend.
    fn try_step(
        &mut self,
        ev: &Evaluator<'_>,
        controls: &[Vector3<f64>],
        alpha: f64,
        rho: f64,
    ) -> f64 {
        let model = &ev.problem.model;
        for ((t, c), s) in self
            .trial_controls
            .iter_mut()
            .zip(controls.iter())
            .zip(self.backend.step())
        {
            *t = model.saturate(&(c + s * alpha));
        }
        self.trial.face.copy_from_slice(&self.current.face);
        match ev.evaluate_with_faces(&self.trial_controls, &mut self.trial) {
            Ok(()) => self.trial.cost + rho * self.trial.violation_sum,
            Err(_) => f64::INFINITY,
        }
    }
}
