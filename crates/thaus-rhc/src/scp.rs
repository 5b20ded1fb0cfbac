//! Sequential convex programming with a trust region and an exact ℓ₁ merit function.

use std::time::{Duration, Instant};

use nalgebra::Vector3;
use thaus_core::{InputError, validate};

use crate::RhcError;
use crate::eval::{Evaluation, Evaluator};
use crate::qp::Qp;

/// Settings of the SCP solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScpSettings {
    /// Largest number of convex subproblems per solve (the iteration budget).
    pub max_iterations: usize,
    /// Optional wall-time budget. `None` (the default) keeps runs bit-for-bit
    /// reproducible: a time budget makes the result depend on the machine's speed.
    pub time_budget: Option<Duration>,
    /// Initial trust radius, as a fraction of each input limit (∞-norm on δτ).
    pub trust_initial: f64,
    /// The solve stops when the trust radius shrinks below this.
    pub trust_min: f64,
    /// Largest trust radius (2 covers the whole input box).
    pub trust_max: f64,
    /// Initial ℓ₁ penalty ρ on constraint violation; raised when the duals exceed it.
    pub penalty_initial: f64,
    /// Convergence: the largest step, as a fraction of the input limit.
    pub step_tolerance: f64,
    /// Largest constraint violation accepted as feasible (units of the constraint:
    /// metres for linear constraints, Mahalanobis distance for collisions).
    pub violation_tolerance: f64,
    /// Convergence: predicted merit reduction below this (relative to 1 + |merit|).
    pub reduction_tolerance: f64,
    /// Step acceptance threshold on actual/predicted reduction.
    pub accept_ratio: f64,
    /// Include the gradient of tr(QΣ) with respect to the plan (the adjoint pass).
    pub covariance_gradient: bool,
    /// How the convex subproblem is laid out and solved.
    pub formulation: Formulation,
}

/// How the convex subproblem is laid out and solved (all three solve the same QP).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Formulation {
    /// States kept as variables with the dynamics as equality constraints: a banded KKT
    /// matrix, O(m) per factorisation.
    Banded,
    /// States eliminated through the sensitivities: 3m control variables, a dense
    /// Hessian and dense constraint rows, O(m³) per factorisation.
    Condensed,
    /// The banded QP solved by THAUS's own interior-point method, whose Newton systems
    /// are solved stage by stage with a Riccati recursion: O(m) with dense 6×6 blocks and
    /// no general sparse factorisation (`riccati.rs`).
    Riccati,
}

impl Default for ScpSettings {
    fn default() -> Self {
        Self {
            max_iterations: 30,
            time_budget: None,
            trust_initial: 0.5,
            trust_min: 1e-6,
            trust_max: 2.0,
            penalty_initial: 100.0,
            step_tolerance: 1e-3,
            violation_tolerance: 1e-6,
            reduction_tolerance: 1e-3,
            accept_ratio: 0.1,
            covariance_gradient: true,
            formulation: Formulation::Riccati,
        }
    }
}

impl ScpSettings {
    /// Checks every field.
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
        validate::positive("scp.penalty_initial", self.penalty_initial)?;
        validate::positive("scp.step_tolerance", self.step_tolerance)?;
        validate::positive("scp.violation_tolerance", self.violation_tolerance)?;
        validate::positive("scp.reduction_tolerance", self.reduction_tolerance)?;
        validate::open_interval("scp.accept_ratio", self.accept_ratio, 0.0, 1.0)?;
        Ok(())
    }
}

/// The penalty is not raised beyond this: larger values only ruin the subproblem's
/// conditioning.
const MAX_PENALTY: f64 = 1e6;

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
    pub qp: Qp,
    pub current: Evaluation,
    pub trial: Evaluation,
    pub trial_controls: Vec<Vector3<f64>>,
    pub best_controls: Vec<Vector3<f64>>,
    /// The trust radius the last solve ended with: a warm start begins there, since the
    /// shifted plan is close to the optimum and the first full-size step would mostly be
    /// rejected.
    pub last_trust: f64,
    /// `THAUS_SCP_TRACE` was set when the planner was built (read once, not per solve).
    pub trace: bool,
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
        let trace = self.trace;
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
            ev.ensure_gradient(controls, &mut self.current);
            let res = self.qp.solve(
                problem,
                &ev.prediction.goals,
                controls,
                &self.current,
                trust,
                rho,
            );
            stats.qp_iterations += res.iterations;
            if !res.solved {
                if trace {
                    eprintln!("qp-failed it {}", stats.iterations);
                }
                trust *= 0.25;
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
                && rho < MAX_PENALTY
            {
                rho = (2.0 * res.max_chance_dual).min(MAX_PENALTY);
                stats.rho = rho;
                if trace {
                    eprintln!("rho-raise it {} rho {rho:.1}", stats.iterations);
                }
            }
            let merit = self.current.cost + rho * self.current.violation_sum;
            let predicted = merit - (self.current.cost + res.objective);
            let step_max = self
                .qp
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
                    self.qp.last_solve_us(),
                    stats.iterations,
                    self.current.max_violation,
                    res.iterations
                );
            }
            if ratio >= settings.accept_ratio {
                controls.copy_from_slice(&self.trial_controls);
                std::mem::swap(&mut self.current, &mut self.trial);
                record_best(self, controls);
                // A step the model predicted well (ratio near 1) that gained less than
                // the tolerance: the next subproblem would predict less still, so stop
                // here rather than solve it only to confirm.
                let gained = merit - trial_merit;
                if (0.5..=1.5).contains(&ratio)
                    && gained <= settings.reduction_tolerance * (1.0 + merit.abs())
                    && self.current.max_violation <= tol
                {
                    stats.end = ScpEnd::Converged;
                    break;
                }
                if ratio > 0.75 && step_max >= 0.99 * trust {
                    trust = (2.0 * trust).min(settings.trust_max);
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
                let half_merit = self.try_step(ev, controls, 0.5, rho);
                let half_ratio = (merit - half_merit) / (0.5 * predicted);
                if trace {
                    eprintln!("half-step trial {half_merit:.6} ratio {half_ratio:.3}");
                }
                if half_ratio >= settings.accept_ratio {
                    controls.copy_from_slice(&self.trial_controls);
                    std::mem::swap(&mut self.current, &mut self.trial);
                    record_best(self, controls);
                    trust = 0.5 * step_max.min(trust);
                    continue;
                }
                trust = 0.25 * step_max.min(trust);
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
    /// `self.trial` and returns its merit; a trial whose propagation fails gets an
    /// infinite merit, so it is rejected like one that does not descend.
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
            .zip(self.qp.step())
        {
            *t = model.saturate(&(c + s * alpha));
        }
        match ev.evaluate(&self.trial_controls, &mut self.trial) {
            Ok(()) => self.trial.cost + rho * self.trial.violation_sum,
            Err(_) => f64::INFINITY,
        }
    }
}
