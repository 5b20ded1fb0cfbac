//! Estimation for THAUS: the Kalman filter and the EKF, and open-loop /
//! partially-closed-loop belief propagation over a planning horizon (paper Sec. V,
//! eqs. 22–23, 26, 30–33, erratum E5 of the spec).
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
//!   A = ∂f_d/∂x, B = ∂f_d/∂τ (spec §4), W = its per-step process noise, and the pose
//!   measurement C = [I₃ 0₃], V = diag(0.2², 0.2², 0.05²) (spec §3). The yaw innovation
//!   is wrapped with [`thaus_core::angle::diff`], the updated ψ re-wrapped into
//!   [−π, π), and the NEES error wraps the yaw component.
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
//! form AΣ + ΣAᵀ + W; the discrete map needs):
//!
//! ```text
//! μ̂_{i|i−1} = f_d(μ̂_{i−1|i−1}, τ_{i−1})
//! Σ_{i|i−1} = A_{i−1} Σ_{i−1|i−1} A_{i−1}ᵀ + W,    A_{i−1} = ∂f_d/∂x |(μ̂_{i−1|i−1}, τ_{i−1})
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
//! triangle of AΣAᵀ and mirrors it, the Joseph update is symmetrised, (Σ + Σᵀ)/2.
//! Products with C are taken as row/column selections when C only selects states (as
//! for the robot and the diver); S⁻¹ is applied by Cholesky solves.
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
//!   symmetric form Σ_i − GᵀG with G = L⁻¹CΣ_i and S = LLᵀ (Cholesky), which equals
//!   (I − K_iC)Σ_i = Σ_i − K_iSK_iᵀ in exact arithmetic, is exactly symmetric as
//!   computed, and costs a third of the Joseph form. (With the optimal gain and a
//!   well-conditioned S, as here, it loses nothing; the filter's update, which sees real
//!   measurements and may be handed any belief, keeps the Joseph form.)
//!
//! Because the PCL mean equals the OL mean, both modes linearise at the same points, and
//! Σ_i^PCL ≤ Σ_i^OL in the Loewner order at every stage (a property test checks it).
//! For the robot the inputs are the plan; divers have no input
//! ([`BeliefPropagator::propagate_autonomous`]). The propagator owns storage for
//! `max_horizon` stages, allocated once, and after each call exposes μ̂_i and Σ_i for
//! i = 0..=m and the Jacobians A_i, B_i at (μ̂_i, τ_i) for i = 0..m−1. Nothing allocates
//! in [`Ekf::predict`], [`Ekf::update`] or [`BeliefPropagator::propagate`].
//!
//! # Covariances inside the planner
//!
//! A sequential-convex (SCP) planner linearises the mean dynamics with the exposed
//! A_i, B_i. It does **not** need the sensitivity of the covariances to the plan, and
//! this crate does not compute it, for these reasons:
//!
//! * In both modes Σ_i depends on the plan only through the Jacobians A_j(μ̂_j, τ_j),
//!   j < i; W, C and V are constant, and in PCL the anticipated measurement has zero
//!   innovation, so no measurement value enters either.
//! * The diver's covariances do not depend on the plan at all (the diver has no input),
//!   so they are exact constants of every subproblem.
//! * For the robot, the planner evaluates Σ_i at the current iterate, holds them fixed
//!   in the convex subproblem (the chance-constraint back-offs and the cost term
//!   tr(QΣ_pp) become constants), and re-evaluates them exactly with the new plan before
//!   the next iteration — the standard "lagged covariance" approximation of SCP. What
//!   it drops is the first-order term (∂Σ_i/∂τ)·δτ, which enters only through how A_j
//!   moves with ψ and the velocities; over one trust-region step that change is small
//!   next to W's contribution, and the trust region bounds it. Every iterate, and the
//!   final plan, is judged with its exact covariances, so the constraints the plan is
//!   accepted on are never evaluated with stale ones; the price is that a converged
//!   plan is a fixed point of the lagged iteration and may be slightly suboptimal with
//!   respect to the covariance-shaping effect of the plan, never infeasible. The means
//!   and covariances of the final plan follow from τ alone, exactly (spec S5).
//!
//! # Consistency
//!
//! Over 500 Monte Carlo runs of the S5 closed-loop truth with a fixed plan
//! (`tests/consistency.rs`), the diver KF's NEES and NIS and the robot EKF's NIS lie in
//! their 95 % χ² intervals. The robot EKF's NEES is 3–8 % above its expected value:
//! the yaw equation's Coriolis term (M₁₁ − M₂₂)uv/M₃₃ is bilinear in the unmeasured
//! velocities, and W's large velocity noise (0.1 m/s per step against 0.01 rad/s on r)
//! makes its second-order part, which the linearisation ignores, a visible source of
//! yaw-rate variance. At hover (u = v = 0, where that term's Jacobian vanishes) the
//! excess is large (average NEES ≈ 9.8 for n = 6). This is the EKF on the paper's
//! model, not a defect of the implementation; a second-order or sigma-point filter
//! would remove it.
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

mod diver;
mod error;
mod filter;
mod model;
mod propagate;
mod robot;

pub use diver::DiverMeasurement;
pub use error::EstimationError;
pub use filter::{Ekf, FilterSettings, KalmanFilter, RejectReason, UpdateOutcome};
pub use model::{LinearModel, Model, validate_model};
pub use propagate::{BeliefPropagator, Propagation};
pub use robot::{PoseMeasurement, RobotModel};

/// The EKF of the robot.
pub type RobotEkf = Ekf<RobotModel, 6, 3, 3>;

/// The Kalman filter of a diver (linear for the constant-velocity diver, an EKF for the
/// goal-directed one).
pub type DiverFilter<D> = Ekf<D, 4, 0, 2>;
