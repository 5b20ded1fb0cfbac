//! The diver state, the matrices F_D and C_D of eq. 25, and the model trait every
//! diver model implements.

use nalgebra::{Matrix2, Matrix2x4, Matrix4, Matrix4x2, Vector2, Vector4};
use rand::Rng;
use thaus_core::Gaussian;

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
