//! Multi-start cold solves ([`ScpSettings::multi_start`](crate::ScpSettings::multi_start)):
//! a cold step solves from each start of [`InitialGuess::COLD`] and keeps the best plan.
//!
//! The SCP converges to a stationary point near where it starts; on S5 the cold PCL plans
//! with the two κ sources already end in different basins (docs/optimality.md). The starts
//! are cheap rollouts that need no solver: zero controls (the default start), a
//! critically damped run to the goals, and the stop-and-keep-clear plan (brake, and push
//! away from the nearest diver). Each is solved in full — SCP, feasibility phase,
//! fallbacks — and ranked: a feasible plan by its expected cost, ahead of any infeasible
//! one, which ranks by its largest collision violation and then its largest violation.
//! The best start's end point is solved once more when it was not the last solve, so
//! that the planner's state (plan, evaluation, certificate) is that of the kept plan;
//! from a point where the SCP stopped this takes one or two iterations. All solves share
//! the step's time budget.

use std::time::Instant;

use thaus_core::Gaussian;
use thaus_dynamics::coupled::Input;

use super::Planner;
use crate::RhcError;
use crate::fallback::{goal_seeking_plan, stop_and_keep_clear_plan};
use crate::plan::{DiverBelief, InitialGuess, Plan};

/// How a start's plan ranks (smaller is better).
fn rank(plan: &Plan) -> (u8, f64, f64) {
    let t = &plan.trajectory;
    let key = if plan.is_feasible() {
        (0, t.cost(), 0.0)
    } else {
        (1, t.max_collision_violation(), t.max_violation())
    };
    // A NaN ranks last.
    if key.1.is_nan() || key.2.is_nan() {
        (2, 0.0, 0.0)
    } else {
        key
    }
}

impl Planner {
    /// A cold step with every start of [`InitialGuess::COLD`]; the beliefs are checked.
    pub(super) fn run_multi_start(
        &mut self,
        robot: &Gaussian<6>,
        divers: &[DiverBelief],
    ) -> Result<&Plan, RhcError> {
        let start = Instant::now();
        let trust = self.fixed.settings.scp.trust_initial;
        let trace = self.fixed.settings.scp.trace;
        let model = self.fixed.problem.model;
        self.predict(divers)?;
        let mut best: Option<((u8, f64, f64), usize)> = None;
        let mut last_error = None;
        let mut last_ok = usize::MAX;
        for (k, guess) in InitialGuess::COLD.into_iter().enumerate() {
            match guess {
                InitialGuess::GoalSeeking => goal_seeking_plan(
                    &model,
                    &robot.mean,
                    &self.prediction.goals,
                    &mut self.controls,
                ),
                InitialGuess::StopAndKeepClear => stop_and_keep_clear_plan(
                    &model,
                    &robot.mean,
                    &self.prediction.diver_means,
                    &mut self.controls,
                ),
                _ => self.controls.iter_mut().for_each(|c| *c = Input::zeros()),
            }
            self.has_previous = false;
            match self.run_inner(robot, divers, trust, guess, start) {
                Ok(()) => {
                    let r = rank(&self.plan);
                    if trace {
                        eprintln!(
                            "multi-start {}: {} cost {:.6} violation {:.3e} nlp_kkt {:.3e}",
                            guess.name(),
                            self.plan.status.name(),
                            self.plan.trajectory.cost(),
                            self.plan.trajectory.max_violation(),
                            self.plan.info.nlp_kkt.residual
                        );
                    }
                    if best.is_none_or(|(b, _)| r < b) {
                        best = Some((r, k));
                        self.multi_best
                            .copy_from_slice(self.plan.trajectory.controls());
                    }
                    last_ok = k;
                }
                Err(e) => {
                    if trace {
                        eprintln!("multi-start {}: failed: {e}", guess.name());
                    }
                    last_error = Some(e);
                }
            }
        }
        let Some((_, k)) = best else {
            self.has_previous = false;
            return Err(last_error.expect("three starts were tried"));
        };
        let guess = InitialGuess::COLD[k];
        if k != last_ok {
            self.controls.copy_from_slice(&self.multi_best);
            self.has_previous = false;
            if let Err(e) = self.run_inner(robot, divers, trust, guess, start) {
                self.has_previous = false;
                return Err(e);
            }
        }
        Ok(&self.plan)
    }
}
