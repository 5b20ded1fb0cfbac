//! Estimation for THAUS: the Kalman filter and the EKF, and open-loop /
//! partially-closed-loop belief propagation over a planning horizon (paper Sec. V,
//! eqs. 22–23, 26, 30–33, erratum E5 of docs/spec.md §2).
//!
//! # Models
//!
//! Everything here works on a [`Model`] with `N` states, `U` inputs and `P`
//! measurements, all fixed-size nalgebra matrices on the stack:
//!
//! ```text
//! x_i = f_d(x_{i−1}, τ_{i−1}) + ω_{i−1},   ω ~ 𝒩(0, W)      (eq. 22; eq. 24 for the diver)
//! y_i = C x_i + γ_i,                      γ ~ 𝒩(0, V)      (eq. 23; eq. 24 for the diver)
//! ```
//!
//! * [`RobotModel`] (N = 6, U = 3, P = 3): the coupled RK4 map of
//!   [`thaus_dynamics::coupled::CoupledModel`], with its *exact discrete* Jacobians
//!   A = ∂f_d/∂x, B = ∂f_d/∂τ (docs/spec.md §4), W = its per-step process noise, and the pose
//!   measurement C = [I₃ 0₃], V = diag(0.2², 0.2², 0.05²) (docs/spec.md §3). The yaw innovation
//!   is wrapped with [`thaus_core::angle::diff`], the updated ψ re-wrapped into
//!   [−π, π), and the NEES error wraps the yaw component. Its filter prediction adds
//!   the second-order term of the bilinear velocity dynamics (see below).
//! * [`CurrentRobotModel`] (N = 8, U = 3, P = 3): the robot with the water current
//!   v_c as two more states, a random walk, z = (μ, v_c) with velocities relative to the
//!   water: z_i = (f_d(μ, τ) + (v_c·dt, 0), v_c) + ω, A_z = [[A, (dt·I₂; 0)], [0, I₂]]
//!   (the current is a pure drift of the position, `thaus_dynamics::coupled`,
//!   "Water current"), W_z = blkdiag(W, σ_c²I₂), C = [I₃ 0].
//! * Every [`thaus_diver::DiverModel`] (N = 4, U = 0, P = 2): A = A_D (or the exact
//!   Jacobian of the goal-directed map), W = F_D W_D F_Dᵀ, C = C_D, V = V_D (eqs. 24–25).
//! * [`LinearModel`]: any linear time-invariant model. The linear Kalman filter
//!   ([`KalmanFilter`]) *is* the EKF on a linear model; a test checks that they agree
//!   with a textbook implementation.
//!
//! # The filter ([`Ekf`]): the belief of eq. 26
//!
//! The belief b_i = p(x_i | τ_{0:i−1}, y_{0:i}) (eq. 26) is a [`thaus_core::Gaussian`]
//! 𝒩(μ̂, Σ), owned by the caller and changed in place.
//!
//! Prediction (eq. 31 **with erratum E5** — the paper prints the continuous Lyapunov
//! form AΣ + ΣAᵀ + W; the discrete map needs), plus the model's second-order term
//! Σ⁽²⁾ (zero for linear models; for the robot see "The second-order term" below — an
//! addition to the paper's first-order EKF):
//!
//! ```text
//! μ̂_{i|i−1} = f_d(μ̂_{i−1|i−1}, τ_{i−1})
//! Σ_{i|i−1} = A_{i−1} Σ_{i−1|i−1} A_{i−1}ᵀ + W + Σ⁽²⁾(μ̂_{i−1|i−1}, Σ_{i−1|i−1}),
//!             A_{i−1} = ∂f_d/∂x |(μ̂_{i−1|i−1}, τ_{i−1})
//! ```
//!
//! Update, in Joseph form (positive semi-definite under rounding, unlike (I − KC)Σ):
//!
//! ```text
//! ν = y ⊖ Cμ̂_{i|i−1}        (⊖ wraps the yaw component for the robot)
//! S = CΣ_{i|i−1}Cᵀ + V      (factored by Cholesky; S⁻¹ is never formed)
//! K = Σ_{i|i−1}CᵀS⁻¹
//! μ̂_{i|i} = μ̂_{i|i−1} + Kν
//! Σ_{i|i} = (I − KC)Σ_{i|i−1}(I − KC)ᵀ + KVKᵀ
//! ```
//!
//! Every covariance is exactly symmetric after each step: the prediction computes one
//! triangle of AΣAᵀ (and of Σ⁽²⁾) and mirrors it, the Joseph update is symmetrised,
//! (Σ + Σᵀ)/2. AΣAᵀ + W is [`Model::predicted_cov`]: a dense product by default,
//! one that skips A's known zeros where its structure is known — the robot's A (nothing
//! depends on x, y: 23 of 36 entries may be nonzero), in two thirds of the
//! multiplications, and the constant-velocity diver's A_D = [I dt·I; 0 I], in a fifth
//! (recognised entry by entry, so any other diver Jacobian takes the dense product).
//! Both keep the dense product's sums in its order, so their results are the dense
//! one's bit for bit (tests check it): the structure changes no result downstream. Products with C are a fixed-size block view when C = [I 0] (the robot and the
//! diver), row/column selections when C only selects states, a product otherwise; the
//! filter applies S⁻¹ by Cholesky solves. Tests check every structured path against the
//! generic one.
//!
//! **Rejections.** A measurement with a NaN or infinite entry, or one whose normalised
//! innovation squared NIS = νᵀS⁻¹ν exceeds the χ²_P quantile at
//! [`FilterSettings::gate_probability`] (default 0.9999, computed once with statrs),
//! is refused: [`Ekf::update`] returns [`UpdateOutcome::Rejected`] with the
//! [`RejectReason`], and the belief is left bit-for-bit unchanged. [`Ekf::step`] is
//! prediction followed by the update: with `None` (a dropout) it is prediction only and
//! returns [`UpdateOutcome::NoMeasurement`]; with a rejected measurement the belief
//! holds the prediction. A measurement is never absorbed silently.
//!
//! # Belief propagation over a horizon ([`BeliefPropagator`])
//!
//! For a control sequence τ_0..τ_{m−1} from the current belief b_0:
//!
//! * **OL** (OLRHC, eqs. 30–31 with E5): prediction only,
//!   μ̂_i = f_d(μ̂_{i−1}, τ_{i−1}), Σ_i = A_{i−1}Σ_{i−1}A_{i−1}ᵀ + W.
//! * **PCL** (PCLRHC, eqs. 32–33): the same prediction, then the update with the most
//!   likely measurement ŷ_i = Cμ̂_i, whose innovation is zero: the mean is unchanged and
//!   Σ_i ← (I − K_iC)Σ_i, K_i = Σ_iCᵀ(CΣ_iCᵀ + V)⁻¹ (eq. 33), evaluated in the
//!   symmetric form Σ_i − (CΣ_i)ᵀ adj(S) (CΣ_i)/det S, S = CΣ_iCᵀ + V, one triangle
//!   computed: it equals (I − K_iC)Σ_i = Σ_i − K_iSK_iᵀ in exact arithmetic, is
//!   exactly symmetric as computed, and costs a third of the Joseph form. For P ≤ 3
//!   the adjugate costs one division and no square root, where a Cholesky factor puts
//!   P of each in the stage-to-stage dependency chain (larger P use the Cholesky
//!   factor, Σ_i − GᵀG with G = L⁻¹CΣ_i). With the optimal gain and S ≥ V well
//!   conditioned, as here, this loses nothing; the filter's update, which sees real
//!   measurements and may be handed any belief, keeps the Joseph form.
//!
//!   For a model of more than 4 states (the robot) the propagator runs all the steps,
//!   then the covariance recursion; for a smaller one it interleaves them. The mean
//!   recursion does not depend on the covariances, so the results are the same either
//!   way; only the speed differs (see `propagate.rs`).
//!
//! Because the PCL mean equals the OL mean, both modes linearise at the same points, and
//! Σ_i^PCL ≤ Σ_i^OL in the Loewner order at every stage (a property test checks it).
//! For the robot the inputs are the plan; divers have no input
//! ([`BeliefPropagator::propagate_autonomous`]). The propagator owns storage for
//! `max_horizon` stages, allocated once, and after each call exposes μ̂_i and Σ_i for
//! i = 0..=m and the Jacobians A_i, B_i at (μ̂_i, τ_i) for i = 0..m−1. Nothing allocates
//! in [`Ekf::predict`], [`Ekf::update`] or [`BeliefPropagator::propagate`].
//!
//! **Decision: the propagator stays first order.** It uses eqs. 31 (E5) and 33 as
//! printed, *without* the filter's second-order term Σ⁽²⁾, for three reasons. The
//! planner (`thaus-rhc`) differentiates its tr(QΣ) cost through exactly this map by an
//! adjoint pass (dΣ_i through A_{i−1} and the PCL factor I − K_iC); Σ⁽²⁾ depends on μ̂
//! and Σ themselves, so with it in the map that gradient would no longer be exact.
//! OLRHC and PCLRHC are defined by eqs. 31 and 33, and the S5 comparison is made with
//! them. And the term matters most for the filter, which runs for minutes on real
//! measurements, while a plan spans 5 s and starts from the filter's belief, which
//! already carries it. [`Model::add_second_order_cov`] is the hook by which a
//! propagator could include it; [`RobotModel::first_order`] gives the filter without
//! it, whose prediction is then the propagator's exactly.
//!
//! # Covariances inside the planner
//!
//! A sequential-convex (SCP) planner linearises the mean dynamics with the exposed
//! A_i, B_i. The propagator does not differentiate the covariances with respect to the
//! plan; what a planner needs of that follows from the map's structure:
//!
//! * In both modes Σ_i depends on the plan only through the Jacobians A_j(μ̂_j, τ_j),
//!   j < i; W, C and V are constant, and in PCL the anticipated measurement has zero
//!   innovation, so no measurement value enters either.
//! * The diver's covariances do not depend on the plan at all (the diver has no input),
//!   so they are exact constants of every subproblem.
//! * For the robot, `thaus-rhc` differentiates the cost's tr(QΣ) exactly by an adjoint
//!   pass over this first-order map (the partials of A_j from the exact Jacobians), and
//!   in the chance constraints holds Σ_i at the current iterate within a convex
//!   subproblem (the "lagged covariance" approximation of SCP), re-evaluating them
//!   exactly at every trial plan. Every iterate, and the final plan, is judged with its
//!   exact covariances; the means and covariances of the final plan follow from τ
//!   alone (docs/spec.md §5 S5).
//!
//! # The second-order term
//!
//! The first-order prediction treats f_d as linear over the spread of the belief. For
//! x ~ 𝒩(μ̂, Σ) and δ = x − μ̂, f_d(x) = f_d(μ̂) + Aδ + ½Σ_j e_j δᵀT_jδ + O(δ³) with
//! the Hessians T_j = ∂²f_{d,j}/∂x², and since a Gaussian's odd moments vanish,
//!
//! ```text
//! Cov f_d(x) = AΣAᵀ + Σ⁽²⁾ + (terms of the cubic and higher parts),
//! Σ⁽²⁾_jk = ½ tr(T_j Σ T_k Σ)
//! ```
//!
//! exactly for a quadratic map: the covariance term of the second-order EKF, which
//! [`Model::add_second_order_cov`] adds and [`Ekf::predict`] calls. Its mean term
//! ½tr(T_jΣ) is not applied (measured: it would lower the robot's average NEES by
//! 0.015).
//!
//! **The robot.** The coupled model's velocity dynamics are bilinear, u̇ ∋ (M₂₂/M₁₁)vr,
//! v̇ ∋ −(M₁₁/M₂₂)ur, ṙ ∋ ((M₁₁ − M₂₂)/M₃₃)uv, plus the quadratic damping
//! X_{u|u|}|u|u/M₁₁ and its like, so the continuous Hessians H_u, H_v, H_r live in the
//! velocity block and are constant but for the damping's 2X_{u|u|}sgn(u)/M₁₁, taken at
//! the mean (the sign does not change the diagonal part; at u = 0, where the Hessian
//! jumps, that part is 2/3 of the true variance of |u|u). A hull's linear damping
//! X_u u/M₁₁, … has no second derivative and adds nothing to H; it enters through A. With the unmeasured velocities
//! as uncertain as W makes them (0.1 m/s per step on u and v, against 0.01 rad/s on r),
//! the yaw-rate part ≈ c²(Σ_uuΣ_vv + Σ_uv²)·dt², c = (M₁₁ − M₂₂)/M₃₃ ≈ 1.36, is of the
//! order of W_rr itself. The discrete Hessians follow from the second-order sensitivity
//! equation Ṫ_j = Σ_k F_jk T_k + Φᵀ H_j Φ, T(0) = 0, by the midpoint rule with the
//! half-step maps Φ(dt/2) ≈ Ψ(dt, dt/2) ≈ (I + A)/2 (local error O(dt³)):
//!
//! ```text
//! T_j ≈ Σ_k Ψ_jk MᵀH_kM,   Ψ = (dt/2)(I + A)[:, ν],   M = (I + A_νν)/2,
//! Σ⁽²⁾ = Ψ Cq Ψᵀ,          Cq_kl = ½ tr(H_k P_m H_l P_m),   P_m = M Σ_νν Mᵀ.
//! ```
//!
//! Only Σ_νν enters, because A's velocity rows do not depend on the pose; Cq has a
//! closed form, and the whole term costs about 200 multiply-adds. The midpoint rule
//! matters: dt·H_k alone misses most of the ψ row (ψ integrates r, so T_ψ ≈ (dt²/2)H_r)
//! and ignores the damping and coupling over the step (the ψ–r entry comes out about
//! 20 % too large in the tests' cruise case, which then fail). The x and y rows are
//! left out: their own Hessians (ψ times u or v, e.g. ∂²ẋ/∂ψ∂u = −sin ψ) and the
//! velocity terms they integrate add of the order of dt²Σ_ψψ(Σ_uu + Σ_vv) ≈ 10⁻⁶ m²
//! against W_xx = 0.04 m². Tests check the term against the exact Hessians of the RK4
//! map (central differences of its exact Jacobian; within 8 %) and against a
//! 10⁵-sample Monte Carlo of one step (within 12 %, the sample holding the map's higher
//! orders too). What a second-order filter omits, the cross term 2Cov(Aδ, cubic part)
//! of the same order in Σ, was −10 to −45 % of Σ⁽²⁾_rr in three of those cases.
//!
//! # Consistency
//!
//! Over 500 Monte Carlo runs of the S5 closed-loop truth with a fixed plan
//! (`tests/consistency.rs`), every statistic meets one family-wise rule with the plain
//! 95 % χ² intervals: its average over the 60 steps inside the interval, and at most
//! 7 steps (the 0.99 quantile of Binomial(60, 0.05)) outside it. Measured (seed 2024):
//! diver NEES 3.97 (n = 4), 3 steps outside; diver NIS 2.01 (n = 2), 3; robot NIS
//! 2.98 (n = 3), 2; robot NEES 6.11 (n = 6), 4 steps outside. The first-order EKF had
//! 6.27 and 24 steps outside; a test checks that it still fails the rule.
//!
//! A residual remains in the robot NEES. Over 30 other seeds its average is 6.10
//! (+1.7 %), and its count of steps outside exceeds 7 for about half of them (the exact
//! diver KF, for comparison: for 3 of 30, the steps being correlated). It is not the
//! approximation of the term: the exact discrete Hessians give the same NEES to 0.002,
//! and a moment-matching prediction by Gauss–Hermite quadrature (3⁶ points), which
//! keeps the higher orders the term drops, gives 6.14 where the term gives 6.09 (six
//! seeds). It is the Gaussian belief itself:
//! the velocity errors persist from step to step, so the products δu·δv that drive the
//! yaw-rate error are correlated in time, and the yaw-rate error becomes correlated
//! with the current product (normalised E[e_r(δuδv − Σ_uv)] ≈ 0.1 with the plan, 0.44 at
//! hover) — a third moment, which a filter carrying only a mean and a covariance sets
//! to zero. At hover (τ = 0, where the first-order EKF's NEES is 9.3) the term brings
//! the NEES to 6.7; the rest is this effect. Removing it needs a filter that carries
//! higher moments, or particles. The robot NIS, on which the gate works, is consistent.
//!
//! # Example
//!
//! ```
//! use nalgebra::{Matrix6, Vector3, Vector4, Matrix4};
//! use thaus_core::Gaussian;
//! use thaus_diver::ConstantVelocity;
//! use thaus_estimation::{
//!     BeliefPropagator, Ekf, FilterSettings, Propagation, RejectReason, RobotModel,
//!     UpdateOutcome,
//! };
//!
//! // The S5 robot belief and one EKF cycle with a pose measurement.
//! let robot = RobotModel::reference();
//! let ekf = Ekf::new(robot, FilterSettings::default())?;
//! let s0 = Matrix6::from_diagonal(&[0.1, 0.1, 0.05, 0.05, 0.05, 0.01].map(|s: f64| s * s).into());
//! let mut belief = Gaussian::new("robot", nalgebra::Vector6::zeros(), s0)?;
//! let tau = Vector3::new(10.0, 0.0, 0.0);
//! let out = ekf.step(&mut belief, &tau, Some(&Vector3::new(0.02, 0.0, 0.0)))?;
//! assert!(out.is_accepted());
//! // A NaN measurement is refused, and says so.
//! let out = ekf.step(&mut belief, &tau, Some(&Vector3::new(f64::NAN, 0.0, 0.0)))?;
//! assert_eq!(out, UpdateOutcome::Rejected(RejectReason::NonFinite));
//!
//! // PCL belief propagation of the robot over the S5 horizon (m = 20) ...
//! let mut pcl = BeliefPropagator::<6, 3>::new(Propagation::PartiallyClosedLoop, 20)?;
//! pcl.propagate(&robot, &belief, &[tau; 20])?;
//! assert_eq!(pcl.covariances().len(), 21);
//! assert_eq!(pcl.input_jacobians().len(), 20);
//!
//! // ... and OL / PCL propagation of the S5 diver.
//! let diver = ConstantVelocity::reference(0.25)?;
//! let d0 = Gaussian::new(
//!     "diver",
//!     Vector4::new(2.0, -1.5, 0.25, 0.0),
//!     Matrix4::from_diagonal(&Vector4::new(0.01, 0.01, 0.0025, 0.0025)),
//! )?;
//! let mut ol = BeliefPropagator::<4, 0>::new(Propagation::OpenLoop, 20)?;
//! let mut dpcl = BeliefPropagator::<4, 0>::new(Propagation::PartiallyClosedLoop, 20)?;
//! ol.propagate_autonomous(&diver, &d0, 20)?;
//! dpcl.propagate_autonomous(&diver, &d0, 20)?;
//! assert!((ol.means()[20][0] - 3.25).abs() < 1e-12);
//! assert_eq!(ol.means()[20], dpcl.means()[20]); // PCL leaves the mean alone
//! assert!(dpcl.covariances()[20][(0, 0)] < ol.covariances()[20][(0, 0)]);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod current;
mod diver;
mod error;
mod filter;
mod kernels;
mod measurement;
mod model;
mod propagate;
mod robot;

pub use current::{CurrentRobotModel, CurrentState};
pub use diver::DiverMeasurement;
pub use error::EstimationError;
pub use filter::{Ekf, FilterSettings, KalmanFilter, RejectReason, UpdateOutcome};
pub use model::{LinearModel, Model, validate_model};
pub use propagate::{BeliefPropagator, Propagation};
pub use robot::{PoseMeasurement, RobotModel};

/// The EKF of the robot.
pub type RobotEkf = Ekf<RobotModel, 6, 3, 3>;
/// The robot EKF augmented with the water current ([`CurrentRobotModel`], issue 17).
pub type CurrentEkf = Ekf<CurrentRobotModel, 8, 3, 3>;

/// The Kalman filter of a diver (linear for the constant-velocity diver, an EKF for the
/// goal-directed one).
pub type DiverFilter<D> = Ekf<D, 4, 0, 2>;
