//! Receding-horizon planning for THAUS: OLRHC and PCLRHC (paper Sec. V-C–E).
//!
//! # The problem (paper eq. 27, spec S5)
//!
//! Over a horizon of m stages of dt, choose controls τ_0..τ_{m−1} that minimise
//!
//! J(τ) = Σ_{i=1}^{m} E[(p_i − g_i)ᵀQ_i(p_i − g_i)] + Σ_{i=0}^{m−1} τ_iᵀRτ_i
//!      = Σ_{i=1}^{m} [(p̂_i − g_i)ᵀQ_i(p̂_i − g_i) + tr(Q_iΣ_pp,i)] + Σ τ_iᵀRτ_i,
//!
//! where the robot belief follows the EKF recursion of the coupled model (eq. 22),
//! μ̂_i = f_d(μ̂_{i−1}, τ_{i−1}) and Σ_i = A_{i−1}Σ_{i−1}A_{i−1}ᵀ + W (eq. 31 with
//! erratum E5), followed in PCL mode by the anticipated-measurement update
//! Σ_i ← (I − K_iC)Σ_i (eq. 33), and each diver's belief follows its own model the same
//! way. g_i is the goal: the reference diver's predicted mean plus an offset to its
//! right (2 m in S5) along its predicted heading. Subject to
//!
//! * hard input bounds |τ| ≤ τ_max;
//! * linear chance constraints P(αᵀμ_i ≤ χ) ≥ β, i.e. αᵀμ̂_i ≤ χ − Φ⁻¹(β)√(αᵀΣ_iα) (eq. 28);
//! * a collision chance constraint per diver, P(‖p_i − p_D,i‖ ≤ R) ≤ δ, enforced as
//!   (μ̂ − μ̂_D)ᵀΣ_C⁻¹(μ̂ − μ̂_D) ≥ κ(δ, R, Σ_C) with Σ_C = Σ_pp + Σ_D,pp (eq. 29 with
//!   errata E6 and E7), κ from the exact table of `thaus-chance` (E8) or the small-object
//!   formula.
//!
//! # The solver: sequential convex programming
//!
//! Each iteration linearises the discrete dynamics about the current plan (exact
//! Jacobians of the RK4 map), takes the covariances, the tightening and κ from the
//! current plan, replaces each collision constraint by the half-plane tangent to the
//! κ-ellipse at the current relative mean — √(rᵀΣ_C⁻¹r) is a norm, so its linearisation
//! is a lower bound and the half-plane lies outside the ellipse — and solves the
//! resulting QP ([`StageQp`]). Globalisation: a trust region on the
//! control step and an exact ℓ₁ merit J + ρ·Σ violation, with elastic slacks so that
//! every subproblem is feasible; steps are accepted on the ratio of actual to predicted
//! merit reduction. A rejected step is tried once more at half its length (an
//! evaluation, not a new subproblem) before the trust region shrinks. ρ is raised above
//! the constraint multipliers when a subproblem's solution has no slack, without solving
//! it again (the same solution is optimal for the larger ρ). The subproblems and the
//! merit aim at a margin of 1e-2 (metres, or Mahalanobis distance) on every chance
//! constraint, while feasibility is judged on the margin itself: with the covariances
//! lagged (below), an SCP aimed at 0 can end a few 1e-4 short of it. Then the plan's
//! means and covariances are evaluated again from the controls alone, exactly, and the
//! exact cost and largest violation reported.
//!
//! ## Covariances inside the subproblem
//!
//! The covariances depend on the plan only through the Jacobians A_i(μ̂_i, τ_i). The
//! cost's tr(QΣ) term is differentiated exactly by an adjoint pass (see
//! `eval.rs`), so the SCP fixed point is a stationary point of the exact cost. In the
//! constraints (the back-off √(αᵀΣα) and Σ_C, κ) the covariances are *lagged*: held at
//! their values at the current plan within one subproblem, then re-evaluated exactly at
//! the trial plan, which the merit test judges. The diver's beliefs do not depend on the
//! plan at all.
//!
//! ## The subproblem's solver, measured
//!
//! Three solvers of the same QP, chosen by [`PlannerSettings::qp`], each with its own
//! settings, behind the [`QpSolver`] trait:
//!
//! * [`QpBackend::Riccati`] (the default): THAUS's own primal–dual interior-point
//!   method (Mehrotra's predictor–corrector) whose Newton systems are solved by a
//!   backward Riccati recursion over the stages, the slacks eliminated stage by stage
//!   (`riccati.rs`): O(m) per iteration in dense 6×6 and 3×3 blocks, no sparse
//!   factorisation, nothing allocated after set-up.
//! * [`QpBackend::Banded`]: Clarabel on the banded layout: the state deviations kept as
//!   variables with the linearised dynamics as equality constraints; the KKT matrix is
//!   banded and QDLDL's factorisation grows linearly with m.
//! * [`QpBackend::Condensed`]: Clarabel with the states eliminated through the
//!   sensitivities Φ_{i,j}: 3m control variables, a dense Hessian and dense rows.
//!
//! Clarabel is built once per planner and each SCP iteration only overwrites the values
//! of A, q and b (and P for the condensed layout) through its `update_*` functions;
//! iterative refinement is off (it doubled the solve time and the KKT residual of
//! converged subproblems stays below 1e-9 without it). Measured in one run of
//! `cargo xtask bench --b1-only` (B1, S5 PCL, median of 25, a noisy machine: read the
//! ratios): the warm receding-horizon step at m = 20 took 917 µs (Riccati), 2397 µs
//! (banded) and 7732 µs (condensed); the cold solve 2.7, 10.7 and 28.9 ms; at m = 80 warm
//! 0.89 vs 4.7 ms. A profile of the
//! banded layout (callgrind) put 87 % of the instructions in Clarabel, 55 % of those in
//! QDLDL; the Riccati method spends about 11 µs per interior-point iteration at m = 20
//! (100 µs at m = 160), 12–18 iterations per subproblem. Tests check that all three agree: the two Clarabel
//! layouts on cost and controls (within an SCP iteration), the Riccati method against
//! Clarabel on single subproblems (objective, step and slacks; it converges to tighter
//! residuals than Clarabel's defaults) and on whole solves (outcome and cost). See
//! `docs/performance.md`.
//!
//! ## Open loop on S5 is conservative
//!
//! With the spec's noise (W puts 0.2 m of position noise on every 0.25 s step), the
//! open-loop covariances at the end of the 5 s horizon reach σ ≈ 1 m in x and y for the
//! robot, and the diver's grow alike. The tightened walls and the κ-ellipse around the
//! diver then leave only points far from the goal: the OL plan ends 2.9 m from it (both
//! κ sources, `thaus plan data/scenarios/s5_rendezvous.toml --mode ol`), the paper's "OL
//! is conservative". PCL converges to a plan that ends within 0.1 m of the goal. (Before
//! collisions were weighted above walls in the merit, see below, the SCP stalled on OL at
//! an infeasible point; before the 1e-2 back-off of the constraints it was
//! budget-limited or, with the half step, ended 2.7e-4 short of feasible. It now
//! converges: 14 iterations, cost 214.6, κ table.)
//!
//! ## Safety choices beyond the paper
//!
//! The spec's S5 ([`Problem::s5`], `data/scenarios/s5_rendezvous.toml`) constrains the
//! stage covariance as the paper does. In closed loop that let PCLRHC collide more often
//! than δ; three settings, and two fixed rules, change that:
//!
//! * [`ChanceCovariance::Predicted`] (the scenario-file default): the chance constraints
//!   of stage i use the covariance predicted from stage i − 1, before the anticipated
//!   measurement of stage i — the true state reaches stage i before that measurement can
//!   act, and at stage 1 the constraint is the exact one-step risk of the command applied.
//!   [`ChanceCovariance::Updated`] is the paper's. In OL both are the same.
//! * [`Problem::open_loop_stages`] = k: stages 1..=k use the open-loop covariance. PCL
//!   assumes the controls react to every future measurement, but within a second the
//!   vehicle can hardly move in reaction, so the true spread there is close to the
//!   open-loop one.
//! * A collision violation weighs 10× a wall violation (metres) in the ℓ₁ merit and the
//!   slack prices, and an infeasible step's fallback is the candidate with the smallest
//!   collision violation first: when not everything can hold, diver clearance comes
//!   before the walls.
//! * A warm start that became infeasible is replaced by the stop-and-keep-clear plan when
//!   that one is feasible, so a step returns a feasible plan whenever one of the two is.
//!
//! Measured on S5-CL (PCLRHC, campaign seed 2025, `thaus campaign
//! data/scenarios/s5_closed_loop.toml --controller pclrhc`, or `cargo run --release -p
//! thaus --example cl_diag -- 40` for the per-outcome split), collision step rate:
//! the spec's S5 constraints 0.0175 (40 episodes); `Predicted` with the weights 0.0118
//! (200 episodes, Wilson 95 % 0.0100–0.0139); and with `open_loop_stages = 4` (the S5-CL
//! file) 0.0017 (100 episodes, 0.0009–0.0031), tracking error median 2.59 m against
//! OLRHC's 3.47 m; with the Riccati solver and the file's 1 % SCP reduction tolerance,
//! 0.0014 (1000 episodes, 0.0011–0.0017), tracking 2.54 m; with the half step, the
//! back-off and the warm trust floor, 0.0014 (1000 episodes, 0.0011–0.0017), tracking
//! 2.37 m, in 42–47 s for the 1000 episodes on two cores. Of the 82 collision steps left
//! (`cl_diag 1000`), 77 follow an infeasible step whose plan already violated the
//! collision constraint at its first stages (the beliefs moved inside the κ-ellipse),
//! 1 an infeasible step that gave up a wall, and 4 a converged step (4 in 39,888: the
//! plan's constraint holds with probability 1 − δ, not with certainty).
//!
//! For tuning, [`ScpSettings::trace`] prints one line per SCP iteration on standard error
//! (trust radius, penalty, merit, predicted and actual reduction, the QP solver's
//! iteration count and wall time, penalty raises, failed subproblems), and
//! [`RiccatiSettings::trace`] one line per interior-point iteration of the Riccati solver.
//! They change no result.
//!
//! # Receding horizon
//!
//! [`Planner::step`] solves from the current beliefs, warm-started from the previous plan
//! shifted by one stage, within a budget of SCP iterations (and optionally of wall time).
//! Its outcome is [`PlanStatus::Converged`], [`PlanStatus::BudgetExceeded`] (the best
//! feasible plan found) or [`PlanStatus::Infeasible`] (no feasible plan: a fallback plan,
//! flagged, never labelled safe).
//!
//! ```
//! use thaus_core::Gaussian;
//! use thaus_rhc::{DiverBelief, Mode, Planner, Problem, ScpSettings};
//! use nalgebra::{Vector4, Vector6, Matrix4, Matrix6};
//!
//! let problem = Problem::s5(Mode::PartiallyClosedLoop);
//! let mut planner = Planner::new(problem, ScpSettings::default())?;
//! let robot = Gaussian { mean: Vector6::zeros(), cov: Matrix6::from_diagonal(
//!     &Vector6::new(0.01, 0.01, 0.0025, 0.0025, 0.0025, 0.0001)) };
//! let diver = DiverBelief {
//!     belief: Gaussian { mean: Vector4::new(2.0, -1.5, 0.25, 0.0),
//!         cov: Matrix4::from_diagonal(&Vector4::new(0.01, 0.01, 0.0025, 0.0025)) },
//!     heading: 0.0,
//! };
//! let plan = planner.step(&robot, &[diver])?;
//! assert_eq!(plan.controls.len(), 20);
//! # Ok::<(), thaus_rhc::RhcError>(())
//! ```

mod banded;
mod clarabel_qp;
mod condensed;
mod dense;
mod error;
mod eval;
mod kappa;
mod planner;
mod problem;
mod riccati;
mod scp;
mod settings;
mod stage_qp;

pub use clarabel_qp::ClarabelSettings;
pub use error::RhcError;
pub use planner::{DiverBelief, Fallback, Plan, PlanStatus, Planner};
pub use problem::{
    ChanceCovariance, CollisionSpec, Cost, GoalSpec, HalfPlane, KappaSource, MAX_HORIZON, Mode,
    Problem,
};
pub use riccati::RiccatiSettings;
pub use scp::ScpSettings;
pub use settings::{PlannerSettings, QpBackend};
pub use stage_qp::{LayoutMismatch, QpSolution, QpSolver, StageQp};
