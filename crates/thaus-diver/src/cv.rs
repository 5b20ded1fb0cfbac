//! The constant-velocity diver of paper eqs. 24–25.

use nalgebra::{Matrix2, Matrix2x4, Matrix4, Vector2};
use rand::Rng;
use thaus_core::validate;

use crate::error::DiverError;
use crate::model::{DiverModel, DiverState, c_d, f_d};
use crate::noise::{DiverNoise, NoiseFactors, check_dt};

/// The constant-velocity diver (paper eqs. 24–25):
/// x^D_i = A_D x^D_{i−1} + F_D ω^D_{i−1}, y^D_i = C_D x^D_i + γ^D_i, with
/// ω^D ~ 𝒩(0, W_D) on the velocity and γ^D ~ 𝒩(0, V_D) on the position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConstantVelocity {
    dt: f64,
    a: Matrix4<f64>,
    w_d: Matrix2<f64>,
    noise: NoiseFactors,
}

impl ConstantVelocity {
    /// A model at step `dt` whose noise is given at the reference step 0.25 s and
    /// scaled to `dt` (docs/spec.md §3).
    ///
    /// # Errors
    ///
    /// `DiverError::Input` naming `diver.dt` when `dt` is not finite or ≤ 0, `diver.w_d` (or one of
    /// its entries) when W_D is not finite, symmetric and positive semi-definite, or `diver.v_d`
    /// when V_D is not finite, symmetric and positive definite.
    pub fn new(dt: f64, noise: &DiverNoise) -> Result<Self, DiverError> {
        let dt = check_dt(dt)?;
        noise.validate()?;
        Self::build(dt, noise.w_d_at(dt), noise.v_d)
    }

    /// The model at step `dt` with docs/spec.md §3 noise (W_D = V_D = diag(0.1², 0.1²) at
    /// 0.25 s).
    ///
    /// # Errors
    ///
    /// `DiverError::Input` naming `diver.dt` when `dt` is not finite or ≤ 0.
    pub fn reference(dt: f64) -> Result<Self, DiverError> {
        Self::new(dt, &DiverNoise::default())
    }

    /// A model whose W_D is already the per-step covariance at `dt` (no scaling).
    ///
    /// # Errors
    ///
    /// `DiverError::Input` naming `diver.dt` when `dt` is not finite or ≤ 0, `diver.w_d` (or one of
    /// its entries) when `w_d` is not finite, symmetric and positive semi-definite, or `diver.v_d`
    /// when `v_d` is not finite, symmetric and positive definite.
    pub fn from_step_covariances(
        dt: f64,
        w_d: Matrix2<f64>,
        v_d: Matrix2<f64>,
    ) -> Result<Self, DiverError> {
        let dt = check_dt(dt)?;
        validate::psd("diver.w_d", &w_d)?;
        validate::pd("diver.v_d", &v_d)?;
        Self::build(dt, w_d, v_d)
    }

    fn build(dt: f64, w_d: Matrix2<f64>, v_d: Matrix2<f64>) -> Result<Self, DiverError> {
        let f = f_d();
        Ok(Self {
            dt,
            a: a_d(dt),
            w_d,
            noise: NoiseFactors::new(f, &w_d, v_d),
        })
    }

    /// A_D of eq. 25.
    pub fn a(&self) -> &Matrix4<f64> {
        &self.a
    }

    /// W_D per step at this model's dt.
    pub fn w_d(&self) -> &Matrix2<f64> {
        &self.w_d
    }
}

/// A_D of eq. 25 for step `dt`.
pub fn a_d(dt: f64) -> Matrix4<f64> {
    let mut a = Matrix4::identity();
    a[(0, 2)] = dt;
    a[(1, 3)] = dt;
    a
}

impl DiverModel for ConstantVelocity {
    fn dt(&self) -> f64 {
        self.dt
    }

    #[inline]
    fn step(&self, x: &DiverState) -> DiverState {
        self.a * x
    }

    fn jacobian(&self, _x: &DiverState) -> Matrix4<f64> {
        self.a
    }

    fn process_cov(&self) -> Matrix4<f64> {
        self.noise.q
    }

    fn measurement_matrix(&self) -> Matrix2x4<f64> {
        c_d()
    }

    fn measurement_cov(&self) -> Matrix2<f64> {
        self.noise.v_d
    }

    #[inline]
    fn sample_step<R: Rng + ?Sized>(&self, x: &DiverState, rng: &mut R) -> DiverState {
        self.step(x) + self.noise.sample_process(rng)
    }

    #[inline]
    fn sample_measurement<R: Rng + ?Sized>(&self, x: &DiverState, rng: &mut R) -> Vector2<f64> {
        self.noise.sample_measurement(x, rng)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use thaus_core::testing::assert_close;

    #[test]
    fn mean_moves_at_constant_velocity() {
        let m = ConstantVelocity::reference(0.25).unwrap();
        let mut x = DiverState::new(2.0, -1.5, 0.25, -0.1);
        for _ in 0..20 {
            x = m.step(&x);
        }
        assert_close(2.0 + 20.0 * 0.25 * 0.25, x[0], 1e-14, 0.0);
        assert_close(-1.5 - 20.0 * 0.25 * 0.1, x[1], 1e-14, 0.0);
        assert_close(0.25, x[2], 0.0, 0.0);
    }

    #[test]
    fn process_noise_enters_only_the_velocity_and_scales_with_dt() {
        let m = ConstantVelocity::reference(0.5).unwrap();
        let q = m.process_cov();
        for r in 0..4 {
            for c in 0..4 {
                let expected = if r == c && r >= 2 { 0.02 } else { 0.0 };
                assert_close(expected, q[(r, c)], 1e-15, 0.0);
            }
        }
        // Position of a sampled step is exactly the mean step: noise is on velocity.
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let x = DiverState::new(1.0, 2.0, 0.3, 0.4);
        let y = m.sample_step(&x, &mut rng);
        assert_close(1.15, y[0], 1e-15, 0.0);
        assert_close(2.2, y[1], 1e-15, 0.0);
        assert!(y[2] != 0.3 && y[3] != 0.4);
    }

    #[test]
    fn singular_w_d_samples_without_noise_on_the_null_axis() {
        let w = Matrix2::new(0.01, 0.0, 0.0, 0.0);
        let m =
            ConstantVelocity::from_step_covariances(0.25, w, Matrix2::identity() * 0.01).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let y = m.sample_step(&DiverState::new(0.0, 0.0, 0.0, 0.5), &mut rng);
        assert_close(0.5, y[3], 0.0, 1e-15);
    }
}
