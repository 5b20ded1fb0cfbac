//! Diver motion models of THAUS (paper Sec. V-B, spec §1, §3, §4).
//!
//! The state of a diver is x^D = (x, y, ẋ, ẏ) in the world frame of spec §1 (x north,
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
//! with Δt = dt (spec §4). The disturbance acts on the velocity, so the per-step process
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
//! W_D and V_D are given per step at the reference step dt = 0.25 s (spec §3,
//! [`thaus_core::params`]). A process covariance (W_D, the stationary jitter J) scales
//! linearly with dt — the white-noise intensity is W_D/0.25 s — while V_D belongs to the
//! sensor and does not scale. [`DiverNoise`] holds the reference values.
//!
//! # Heading
//!
//! A diver's heading is the direction of its (mean) velocity; below 1e-6 m/s it keeps the
//! heading it had ([`heading`], spec §1).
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

mod cv;
mod error;
mod goal;
mod heading;
mod noise;
mod stationary;

use nalgebra::{Matrix2, Matrix2x4, Matrix4, Matrix4x2, Vector2, Vector4};
use rand::Rng;
use thaus_core::Gaussian;

pub use cv::{ConstantVelocity, a_d};
pub use error::DiverError;
pub use goal::{
    DEFAULT_ARRIVAL_RADIUS, DEFAULT_NOMINAL_SPEED, DEFAULT_RELAX_TIME, GoalDirected, GoalParams,
};
pub use heading::{HEADING_MIN_SPEED, heading, headings, state_heading};
pub use noise::{DiverNoise, sample_belief};
pub use stationary::{Stationary, default_position_jitter};

/// A diver state (x, y, ẋ, ẏ): world-frame position (m) and velocity (m/s).
pub type DiverState = Vector4<f64>;

/// F_D = [0₂ₓ₂; I₂ₓ₂] of eq. 25: the velocity disturbance enters the velocity.
#[inline]
pub fn f_d() -> Matrix4x2<f64> {
    let mut f = Matrix4x2::zeros();
    f[(2, 0)] = 1.0;
    f[(3, 1)] = 1.0;
    f
}

/// C_D = [I₂ₓ₂ 0₂ₓ₂] of eq. 25: the position is measured.
#[inline]
pub fn c_d() -> Matrix2x4<f64> {
    let mut c = Matrix2x4::zeros();
    c[(0, 0)] = 1.0;
    c[(1, 1)] = 1.0;
    c
}

/// The linear prediction matrices of a model about a state x̄:
/// step(x) ≈ `a`·x + `offset` near x̄, with per-step process covariance `q`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearPrediction {
    /// The Jacobian ∂step/∂x at x̄ (A_D for the constant-velocity model).
    pub a: Matrix4<f64>,
    /// step(x̄) − a·x̄ (zero for the linear models).
    pub offset: DiverState,
    /// The process covariance per step, as [`DiverModel::process_cov`].
    pub q: Matrix4<f64>,
}

/// A discrete-time diver motion model with Gaussian noise.
pub trait DiverModel {
    /// The step dt (s).
    fn dt(&self) -> f64;

    /// The noise-free map x_{i−1} ↦ x_i (the mean map of the truth model).
    fn step(&self, x: &DiverState) -> DiverState;

    /// ∂step/∂x at `x`, exactly (A_D for the constant-velocity model).
    fn jacobian(&self, x: &DiverState) -> Matrix4<f64>;

    /// The additive process covariance per step (F_D W_D F_Dᵀ for the moving models).
    fn process_cov(&self) -> Matrix4<f64>;

    /// The measurement matrix, C_D.
    fn measurement_matrix(&self) -> Matrix2x4<f64>;

    /// The measurement noise covariance V_D.
    fn measurement_cov(&self) -> Matrix2<f64>;

    /// One true step: step(x) plus a process-noise draw.
    fn sample_step<R: Rng + ?Sized>(&self, x: &DiverState, rng: &mut R) -> DiverState;

    /// A position measurement of the true state `x`: C_D x plus a draw of 𝒩(0, V_D).
    fn sample_measurement<R: Rng + ?Sized>(&self, x: &DiverState, rng: &mut R) -> Vector2<f64>;

    /// The linear prediction matrices about `x` (see [`LinearPrediction`]).
    fn linearize(&self, x: &DiverState) -> LinearPrediction {
        let a = self.jacobian(x);
        LinearPrediction {
            a,
            offset: self.step(x) - a * x,
            q: self.process_cov(),
        }
    }

    /// The open-loop (EKF) prediction of a belief: mean step(μ̂), covariance
    /// A Σ Aᵀ + Q with A the Jacobian at μ̂ (erratum E5), symmetrised against round-off.
    /// For the linear models this is the exact Kalman prediction.
    fn propagate(&self, belief: &Gaussian<4>) -> Gaussian<4> {
        let a = self.jacobian(&belief.mean);
        let cov = a * belief.cov * a.transpose() + self.process_cov();
        Gaussian {
            mean: self.step(&belief.mean),
            cov: (cov + cov.transpose()) * 0.5,
        }
    }

    /// A true trajectory of `steps` steps from `x0`: `steps + 1` states, `x0` first.
    fn sample_trajectory<R: Rng + ?Sized>(
        &self,
        x0: &DiverState,
        steps: usize,
        rng: &mut R,
    ) -> Vec<DiverState> {
        let mut out = Vec::with_capacity(steps + 1);
        let mut x = *x0;
        out.push(x);
        for _ in 0..steps {
            x = self.sample_step(&x, rng);
            out.push(x);
        }
        out
    }
}

/// Any of the diver models, so that a scenario can hold any number of divers of mixed
/// kinds as `Vec<Diver>`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Diver {
    /// The constant-velocity diver of eqs. 24–25.
    ConstantVelocity(ConstantVelocity),
    /// A diver working in place.
    Stationary(Stationary),
    /// A diver swimming toward a goal.
    GoalDirected(GoalDirected),
}

macro_rules! dispatch {
    ($self:ident, $m:ident => $e:expr) => {
        match $self {
            Diver::ConstantVelocity($m) => $e,
            Diver::Stationary($m) => $e,
            Diver::GoalDirected($m) => $e,
        }
    };
}

impl DiverModel for Diver {
    fn dt(&self) -> f64 {
        dispatch!(self, m => m.dt())
    }

    #[inline]
    fn step(&self, x: &DiverState) -> DiverState {
        dispatch!(self, m => m.step(x))
    }

    #[inline]
    fn jacobian(&self, x: &DiverState) -> Matrix4<f64> {
        dispatch!(self, m => m.jacobian(x))
    }

    fn process_cov(&self) -> Matrix4<f64> {
        dispatch!(self, m => m.process_cov())
    }

    fn measurement_matrix(&self) -> Matrix2x4<f64> {
        dispatch!(self, m => m.measurement_matrix())
    }

    fn measurement_cov(&self) -> Matrix2<f64> {
        dispatch!(self, m => m.measurement_cov())
    }

    #[inline]
    fn sample_step<R: Rng + ?Sized>(&self, x: &DiverState, rng: &mut R) -> DiverState {
        dispatch!(self, m => m.sample_step(x, rng))
    }

    #[inline]
    fn sample_measurement<R: Rng + ?Sized>(&self, x: &DiverState, rng: &mut R) -> Vector2<f64> {
        dispatch!(self, m => m.sample_measurement(x, rng))
    }
}

impl From<ConstantVelocity> for Diver {
    fn from(m: ConstantVelocity) -> Self {
        Diver::ConstantVelocity(m)
    }
}

impl From<Stationary> for Diver {
    fn from(m: Stationary) -> Self {
        Diver::Stationary(m)
    }
}

impl From<GoalDirected> for Diver {
    fn from(m: GoalDirected) -> Self {
        Diver::GoalDirected(m)
    }
}
