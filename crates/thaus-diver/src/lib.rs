//! Diver motion models of THAUS (paper Sec. V-B, docs/spec.md §1, §3, §4).
//!
//! The state of a diver is x^D = (x, y, ẋ, ẏ) in the world frame of docs/spec.md §1 (x north,
//! y east); the robot measures the diver's position.
//!
//! # Constant velocity (paper eqs. 24–25)
//!
//! ```text
//! x^D_i = A_D x^D_{i−1} + F_D ω^D_{i−1},   ω^D ~ 𝒩(0, W_D)
//! y^D_i = C_D x^D_i + γ^D_i,               γ^D ~ 𝒩(0, V_D)
//!
//!       ⎡1 0 Δt 0 ⎤
//! A_D = ⎢0 1 0  Δt⎥    F_D = ⎡0₂ₓ₂⎤    C_D = [I₂ₓ₂ 0₂ₓ₂]
//!       ⎢0 0 1  0 ⎥          ⎣I₂ₓ₂⎦
//!       ⎣0 0 0  1 ⎦
//! ```
//!
//! with Δt = dt (docs/spec.md §4). The disturbance acts on the velocity, so the per-step process
//! covariance of the state is F_D W_D F_Dᵀ, and a belief propagates as
//! Σ_{i} = A_D Σ_{i−1} A_Dᵀ + F_D W_D F_Dᵀ (erratum E5: the discrete form).
//!
//! # Stationary, working diver
//!
//! The mean position is fixed and the velocity is zero:
//!
//! ```text
//! x^D_i = diag(1, 1, 0, 0)·x^D_{i−1} + [I₂; 0₂]·ε_{i−1},   ε ~ 𝒩(0, J).
//! ```
//!
//! The position jitter J is the small random motion of a diver at work; by default
//! J = 0.25²·W_D per step at 0.25 s (the position spread one step of the
//! constant-velocity disturbance produces, 2.5 cm; a random walk, so 0.39 m after 60 s),
//! and J = 0 keeps the diver exactly still ([`Stationary::still`]).
//!
//! # Goal-directed diver (the paper's planned extension)
//!
//! The velocity relaxes toward a nominal speed aimed at a goal g:
//!
//! ```text
//! ṗ = v,   v̇ = (v_des(p) − v)/T + noise,
//! v_des(p) = v_nom·σ(d/r)·(g − p)/d,   d = ‖g − p‖,   σ(u) = u(2 − u) for u < 1, 1 for u ≥ 1,
//! ```
//!
//! so the desired speed is v_nom outside the arrival radius r and falls smoothly (C¹) to
//! zero at the goal. The discrete map holds v_des at its start-of-step value and solves
//! the relaxation exactly, α = e^(−dt/T):
//!
//! ```text
//! v_i = v_des + α·(v_{i−1} − v_des)
//! p_i = p_{i−1} + dt·v_des + T(1 − α)·(v_{i−1} − v_des)
//! ```
//!
//! plus F_D ω^D as above. The map is nonlinear; [`DiverModel::jacobian`] is its exact
//! analytic Jacobian, which is what an EKF needs, and [`DiverModel::linearize`] gives the
//! "linear prediction matrices" about a state. As T → ∞ the map becomes A_D exactly.
//!
//! # Noise scaling
//!
//! W_D and V_D are given per step at the reference step dt = 0.25 s (docs/spec.md §3,
//! [`thaus_core::params`]). A process covariance (W_D, the stationary jitter J) scales
//! linearly with dt — the white-noise intensity is W_D/0.25 s — while V_D belongs to the
//! sensor and does not scale. [`DiverNoise`] holds the reference values.
//!
//! # Heading
//!
//! A diver's heading is the direction of its (mean) velocity; below 1e-6 m/s it keeps the
//! heading it had ([`heading`], docs/spec.md §1).
//!
//! # Many divers
//!
//! [`Diver`] is an enum over the three models that implements [`DiverModel`], so a
//! scenario holds any number of divers as `Vec<Diver>` (the trait's sampling methods are
//! generic over the generator, which rules out trait objects). Every matrix is a
//! fixed-size nalgebra `SMatrix` of `f64`; square-root factors are computed once in the
//! constructors, so stepping and sampling allocate nothing.
//!
//! # Example
//!
//! ```
//! use nalgebra::Vector2;
//! use rand::SeedableRng;
//! use rand_chacha::ChaCha8Rng;
//! use thaus_core::Gaussian;
//! use thaus_diver::{ConstantVelocity, Diver, DiverModel, DiverState, GoalDirected, Stationary};
//!
//! let dt = 0.25;
//! let divers: Vec<Diver> = vec![
//!     ConstantVelocity::reference(dt)?.into(),
//!     Stationary::reference(dt)?.into(),
//!     GoalDirected::reference(dt, Vector2::new(5.0, 2.0))?.into(),
//! ];
//!
//! // Open-loop prediction of the S5 diver belief over the 5 s horizon.
//! let mut belief = Gaussian::<4>::from_std(
//!     "diver",
//!     DiverState::new(2.0, -1.5, 0.25, 0.0),
//!     DiverState::new(0.1, 0.1, 0.05, 0.05),
//! )?;
//! for _ in 0..20 {
//!     belief = divers[0].propagate(&belief);
//! }
//! assert!((belief.mean[0] - 3.25).abs() < 1e-12);
//! assert!(belief.cov[(0, 0)] > 0.1 * 0.1);
//!
//! // Seeded truth for every diver.
//! let mut rng = ChaCha8Rng::seed_from_u64(7);
//! for d in &divers {
//!     let path = d.sample_trajectory(&DiverState::new(0.0, 0.0, 0.1, 0.0), 40, &mut rng);
//!     assert_eq!(path.len(), 41);
//!     let _y = d.sample_measurement(&path[40], &mut rng);
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod any;
mod cv;
mod error;
mod goal;
mod heading;
mod model;
mod noise;
mod stationary;

pub use any::Diver;
pub use cv::{ConstantVelocity, a_d};
pub use error::DiverError;
pub use goal::{
    DEFAULT_ARRIVAL_RADIUS, DEFAULT_NOMINAL_SPEED, DEFAULT_RELAX_TIME, GoalDirected, GoalParams,
};
pub use heading::{HEADING_MIN_SPEED, heading, headings, state_heading};
pub use model::{DiverModel, DiverState, LinearPrediction, c_d, f_d};
pub use noise::{DiverNoise, sample_belief};
pub use stationary::{Stationary, default_position_jitter};
