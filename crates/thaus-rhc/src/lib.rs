//! Receding-horizon planning for THAUS: OLRHC and PCLRHC (paper Sec. V-C–E).
//!
//! A [`Problem`] fixes what stays the same from one step to the next (the vehicle, the
//! divers' models, the horizon, the cost, the goal, the chance constraints); a
//! [`Planner`] built from it solves the problem from the current beliefs at every
//! [`Planner::step`] and returns a [`Plan`]: how the step ended ([`PlanStatus`]), the
//! planned beliefs ([`Trajectory`]) and the solver's effort ([`SolveInfo`]).
//!
//! ```
//! use nalgebra::{Vector4, Vector6};
//! use thaus_core::Gaussian;
//! use thaus_diver::{ConstantVelocity, Diver};
//! use thaus_dynamics::coupled::CoupledModel;
//! use thaus_rhc::{DiverBelief, HalfPlane, PlanStatus, Planner, PlannerSettings, Problem};
//!
//! let model = CoupledModel::reference();
//! let diver = Diver::ConstantVelocity(ConstantVelocity::reference(model.dt())?);
//! let problem = Problem::new(model, vec![diver])
//!     .with_linear(HalfPlane::tank((-2.0, 8.0), (-4.0, 4.0)));
//! let mut planner = Planner::new(problem, PlannerSettings::default())?;
//!
//! let std = |v: [f64; 6]| Vector6::from(v);
//! let robot = Gaussian::from_std("robot", Vector6::zeros(), std([0.1, 0.1, 0.05, 0.05, 0.05, 0.01]))?;
//! let diver = DiverBelief {
//!     belief: Gaussian::from_std(
//!         "diver",
//!         Vector4::new(2.0, -1.5, 0.25, 0.0),
//!         Vector4::new(0.1, 0.1, 0.05, 0.05),
//!     )?,
//!     heading: 0.0,
//! };
//! let plan = planner.step(&robot, &[diver])?;
//! // `Converged` only at a certified first-order point of the problem (`plan.info.nlp_kkt`
//! // below `ScpSettings::kkt_tolerance`); a feasible plan short of one is `Stopped` with
//! // its reason, and a step with no feasible plan `Infeasible` with its flagged fallback.
//! assert!(!matches!(plan.status, PlanStatus::Infeasible(_)));
//! let tau = plan.trajectory.control(0); // apply τ₀, then plan again at the next step
//! assert!(tau.iter().all(|t| t.is_finite()));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # The problem (paper eq. 27, `docs/spec.md §5 S5`)
//!
//! Over a horizon of m stages of dt, choose controls τ_0..τ_{m−1} that minimise
//!
//! J(τ) = Σ_{i=1}^{m} E[(p_i − g_i)ᵀQ_i(p_i − g_i)] + Σ_{i=0}^{m−1} τ_iᵀRτ_i
//!      = Σ_{i=1}^{m} [(p̂_i − g_i)ᵀQ_i(p̂_i − g_i) + tr(Q_iΣ_pp,i)] + Σ τ_iᵀRτ_i,
//!
//! where the robot belief follows the EKF recursion of the coupled model (eq. 22),
//! μ̂_i = f_d(μ̂_{i−1}, τ_{i−1}) and Σ_i = A_{i−1}Σ_{i−1}A_{i−1}ᵀ + W (eq. 31 with
//! erratum E5), followed in PCL mode ([`Propagation::PartiallyClosedLoop`]) by the
//! anticipated-measurement update Σ_i ← (I − K_iC)Σ_i (eq. 33); each diver's belief
//! follows its own model the same way. g_i is the goal: the reference diver's predicted
//! mean plus an offset to its right along its predicted heading ([`GoalSpec`]).
//! Optionally (not in the paper; [`Cost::q_heading`] = w_ψ > 0, S6) J adds a heading
//! term Σ_{i=1}^{m} w_ψ[wrap(ψ̂_i − ψ_g,i)² + Σ_ψψ,i], the small-angle expectation of
//! w_ψ·wrap(ψ_i − ψ_g,i)², with ψ_g,i the bearing from g_i to the diver's predicted
//! position: the bow, where the light is, towards the diver. Its Hessian 2w_ψ enters
//! every subproblem's heading deviation (a Gauss–Newton model exact up to the wrap).
//! Subject to
//!
//! * hard input bounds |τ| ≤ τ_max;
//! * linear chance constraints P(αᵀμ_i ≤ χ) ≥ β ([`HalfPlane`]), i.e.
//!   αᵀμ̂_i ≤ χ − Φ⁻¹(β)√(αᵀΣ_iα) (eq. 28);
//! * a collision chance constraint per diver, P(‖p_i − p_D,i‖ ≤ R) ≤ δ
//!   ([`CollisionSpec`]), enforced as (μ̂ − μ̂_D)ᵀΣ_C⁻¹(μ̂ − μ̂_D) ≥ κ(δ, R, Σ_C) with
//!   Σ_C = Σ_pp + Σ_D,pp (eq. 29 with errata E6 and E7); κ from the exact table of
//!   `thaus-chance` (E8) or the small-object formula ([`KappaSource`]);
//! * the static structures of [`Problem::obstacles`] (below).
//!
//! # Static structures
//!
//! A structure's position is exact; only the robot's is uncertain, with the stage's
//! chance covariance S (the one the walls and the divers' constraints read, by
//! [`ChanceCovariance`] and [`Problem::open_loop_stages`]).
//!
//! * **A circle** (centre c, radius r: a piling, a mooring) is the chance constraint
//!   P(‖p_i − c‖ ≤ R_robot + r) ≤ δ, the probability that the robot's disc touches it. It
//!   is the diver's collision constraint with a *collision body* of fixed mean c, zero
//!   covariance and radius r: (p̂_i − c)ᵀS_pp⁻¹(p̂_i − c) ≥ κ(δ, R_robot + r, S_pp), κ from
//!   the problem's [`KappaSource`]. Divers and circles are the same rows everywhere (the
//!   evaluation, the subproblem's tangent half-planes, the merit, the feasibility phase,
//!   the certificate and [`ScpSettings::constraint_sensitivity`]). With the table, κ is
//!   certified conservative (the exact probability is ≤ δ wherever the margin is ≥ 0) for
//!   R/σ_min ≤ 10⁶; [`Problem::validate`] refuses a circle that could leave that range
//!   ([`Problem::sigma_floor`]: the robot's position covariance never falls below the
//!   floor that W and V set). Beyond the table's grid (R/σ_max > 56) the half-plane bound
//!   is used, conservative too. The small-object κ is not conservative (as for divers).
//! * **A convex polygon** (a hull section, a pier face) is kept outside with probability
//!   ≥ β through one of its faces at each stage: face k (outward unit normal n_k, offset
//!   c_k) gives the linear chance constraint P(n_kᵀp_i ≥ c_k + R_robot) ≥ β, i.e.
//!   n_kᵀp̂_i − c_k − R_robot ≥ Φ⁻¹(β)√(n_kᵀS_pp n_k), the walls' tightening. It is
//!   **conservative**: the polygon lies in the half-plane n_kᵀq ≤ c_k, so every p with
//!   n_kᵀp ≥ c_k + R_robot is at least R_robot from the polygon and the robot's disc about
//!   it misses the polygon; the event of one face is contained in the event "outside",
//!   whose probability is then ≥ β too. The face is a stage's own and changes between SCP
//!   iterations, so the row is a collision-type row (its own normal and slack, priced as a
//!   collision: structures before walls), not a wall.
//!
//! **The face rule.** The polygon constraint is a disjunction (some face holds), which the
//! SCP makes convex by choosing one face per stage: at every fresh evaluation of a plan,
//! the face of the largest *tightened* margin n_kᵀp̂ − c_k − R − Φ⁻¹(β)√(n_kᵀS_pp n_k)
//! (ties to the lower index). Where S_pp is isotropic this is
//! [`thaus_core::obstacle::Obstacle::separating_face`], the face the mean is furthest
//! outside; otherwise it also weighs the spread along each normal, so that it is the face
//! whose chance constraint is best met. Within an SCP solve, a trial step is judged on
//! the faces of the iterate its subproblem was built at, and at an accepted iterate a
//! stage keeps its face unless another face's margin is larger by more than 10⁻³ m
//! (hysteresis, against alternating between two faces at a corner). A switch only raises
//! that row's margin, so it never raises the ℓ₁ merit: the merit still decreases along
//! the accepted iterates, and the face choice cannot make the SCP cycle. Alternatives,
//! not taken: the geometric `separating_face` at the mean (can pick the face whose
//! tightened constraint is the worse one, so a switch could raise the merit); the
//! half-plane through the nearest boundary point, normal towards the mean (less
//! conservative at a vertex, but not a face: its normal moves continuously with the
//! plan); a smooth maximum over all faces (a non-convex constraint in the subproblem);
//! an integer choice of faces per stage (a mixed-integer program). The choice is local:
//! a plan that passes the polygon on one side is not compared with one that passes on
//! the other.
//!
//! **What is certified.** [`SolveInfo::nlp_kkt`] is the first-order certificate of the
//! problem with every polygon's final faces fixed (the faces of the returned plan): a
//! `Converged` plan is a KKT point of that problem, all its constraints (walls, divers,
//! circles and the chosen faces) included, and it satisfies every structure's
//! constraint; it is not a claim about the other faces' choices.
//!
//! # The solver: sequential convex programming
//!
//! Each SCP iteration linearises the discrete dynamics about the current plan (exact
//! Jacobians of the RK4 map), takes the covariances, the tightening and κ from the
//! current plan, and replaces each collision constraint by the half-plane tangent to the
//! κ-ellipse at the current relative mean. √(rᵀΣ_C⁻¹r) is a norm, hence convex, so its
//! linearisation is a lower bound: the half-plane lies outside the ellipse, and a plan
//! that meets the linearised constraint meets the exact one at the same covariances. The
//! result is a convex QP in the control deviations, described once per SCP iteration by
//! a [`StageQp`].
//!
//! Globalisation, and the invariants it keeps:
//!
//! * **Every subproblem is feasible.** Each chance row has an elastic slack priced in
//!   the objective, so the QP always has a solution, and the SCP an exact ℓ₁ merit
//!   J + ρ·Σ violation.
//! * **The merit is exact.** ρ is kept above the constraint multipliers: it is raised
//!   when a subproblem's solution has no slack, without solving it again, since that
//!   solution is optimal for the larger ρ as well.
//! * **Steps are judged on the exact problem.** A trust region bounds the control step;
//!   a trial plan is re-evaluated exactly and accepted on the ratio of actual to
//!   predicted merit reduction. A rejected step is tried once more at half its length
//!   (an evaluation, not a new subproblem) before the trust region shrinks.
//! * **Feasibility is judged on the constraint itself.** The subproblems and the merit
//!   aim at a margin of 1e-2 (metres, or Mahalanobis distance) on every chance
//!   constraint: with the covariances lagged (below), an SCP aimed at 0 can end slightly
//!   short of it. The returned plan's beliefs are then evaluated again from the controls
//!   alone, and its exact cost and largest violation reported ([`Trajectory::cost`],
//!   [`Trajectory::max_violation`]).
//!
//! ## Covariances inside the subproblem
//!
//! The covariances depend on the plan only through the Jacobians A_i(μ̂_i, τ_i). The
//! cost's tr(QΣ) term is differentiated exactly by an adjoint pass, so the SCP fixed
//! point is a stationary point of the exact cost. In the constraints (the back-off
//! √(αᵀΣα), Σ_C and κ) the covariances are *lagged*: held at their values at the current
//! plan within one subproblem, then re-evaluated exactly at the trial plan, which the
//! merit test judges. The divers' beliefs do not depend on the plan at all.
//!
//! ## The subproblem's solvers
//!
//! Three solvers of the same QP, chosen by [`PlannerSettings::qp`], each with its own
//! settings, behind the [`QpSolver`] trait:
//!
//! * [`QpBackend::Riccati`] (the default): a primal–dual interior-point method
//!   (Mehrotra's predictor–corrector) whose Newton systems are solved by a backward
//!   Riccati recursion over the stages, the slacks eliminated stage by stage: O(m) per
//!   iteration in dense 6×6 and 3×3 blocks, no sparse factorisation, nothing allocated
//!   after set-up.
//! * [`QpBackend::Banded`]: Clarabel on the banded layout, the state deviations kept as
//!   variables with the linearised dynamics as equality constraints; the KKT matrix is
//!   banded and its factorisation grows linearly with m.
//! * [`QpBackend::Condensed`]: Clarabel with the states eliminated through the
//!   sensitivities Φ_{i,j}: 3m control variables, a dense Hessian and dense rows.
//!
//! Clarabel is built once per planner; each SCP iteration only overwrites the values of
//! its matrices. Tests keep the three in agreement (on single subproblems and on whole
//! solves); their speeds are compared in `docs/performance.md` (benchmark B1).
//!
//! ## What `Converged` claims
//!
//! A plan is [`PlanStatus::Converged`] only when it is a first-order point of the
//! planning problem itself: its certificate [`SolveInfo::nlp_kkt`] ([`NlpKkt`]) —
//! stationarity of the Lagrangian with the exact gradients of the cost and of every
//! chance-constraint margin (covariance sensitivities included, by reverse mode) and
//! nonnegative least-squares multipliers, primal feasibility, complementarity — is at most
//! [`ScpSettings::kkt_tolerance`]. An SCP that stops making progress above it reports
//! [`StopReason::NotStationary`]. [`ScpSettings::constraint_sensitivity`] adds the chance
//! constraints' covariance sensitivities to the subproblems' linear terms (the zero-order
//! subproblems above miss them). What each variant reaches on S5 is measured in
//! `docs/optimality.md`.
//!
//! # Safety choices beyond the paper
//!
//! [`Problem::s5`] constrains the stage covariance as the paper does. In closed loop
//! that lets PCLRHC collide more often than δ; three settings and two fixed rules
//! change that (their measured effect is in `docs/performance.md`):
//!
//! * [`ChanceCovariance::Predicted`] (the default of [`Problem::new`] and of the
//!   scenario files): the chance constraints of stage i use the covariance predicted
//!   from stage i − 1, before the anticipated measurement of stage i — the true state
//!   reaches stage i before that measurement can act, and at stage 1 the constraint is
//!   the exact one-step risk of the command applied. [`ChanceCovariance::Updated`] is the
//!   paper's. In OL both are the same.
//! * [`Problem::open_loop_stages`] = k: stages 1..=k use the open-loop covariance. PCL
//!   assumes the controls react to every future measurement, but within a second the
//!   vehicle can hardly move in reaction, so the true spread there is close to the
//!   open-loop one.
//! * A collision violation weighs 10× a wall violation (metres) in the ℓ₁ merit and the
//!   slack prices, and an infeasible step's fallback is the candidate with the smallest
//!   collision violation first: when not everything can hold, diver clearance comes
//!   before the walls. The structures' rows (circles and polygons) count as collisions.
//! * A warm start that became infeasible is replaced by the stop-and-keep-clear plan
//!   ([`stop_and_keep_clear`]) when that one is feasible, so a step returns a feasible
//!   plan whenever one of the two is.
//!
//! With the noise of `docs/spec.md §3`, open loop on S5 is conservative, as the paper
//! says: the open-loop covariances reach σ ≈ 1 m by the end of the 5 s horizon, and the
//! tightened walls and the κ-ellipse around the diver leave only points far from the
//! goal, while PCL ends close to it (`thaus plan data/scenarios/s5_rendezvous.toml
//! --mode ol`).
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
//! Its [`PlanStatus`] is [`Converged`](PlanStatus::Converged),
//! [`Stopped`](PlanStatus::Stopped) with a [`StopReason`] (the best feasible plan found),
//! or [`Infeasible`](PlanStatus::Infeasible) with the [`Fallback`] returned (no feasible
//! plan: the least violating candidate, flagged, never labelled safe).

mod banded;
mod certificate;
mod clarabel_qp;
mod condensed;
mod dense;
mod error;
mod eval;
mod fallback;
mod kappa;
mod plan;
mod planner;
mod problem;
mod riccati;
mod scp;
mod settings;
mod stage_qp;

pub use certificate::NlpKkt;
pub use clarabel_qp::ClarabelSettings;

pub use error::RhcError;
pub use fallback::stop_and_keep_clear;
pub use plan::{
    DiverBelief, Fallback, InitialGuess, Plan, PlanStatus, SolveInfo, StopReason, Trajectory,
};
pub use planner::Planner;
pub use problem::{
    ChanceCovariance, CollisionSpec, Cost, GoalSpec, HalfPlane, KappaSource, MAX_HORIZON, Problem,
};
pub use riccati::RiccatiSettings;
pub use scp::ScpSettings;
pub use settings::{PlannerSettings, QpBackend};
pub use stage_qp::{LayoutMismatch, QpSolution, QpSolver, StageQp};
pub use thaus_estimation::Propagation;
