//! The stationary, working diver.

use nalgebra::{Matrix2, Matrix2x4, Matrix4, Matrix4x2, Vector2};
use rand::Rng;
use thaus_core::{params, validate};

use crate::error::DiverError;
use crate::model::{DiverModel, DiverState, c_d};
use crate::noise::{DiverNoise, NoiseFactors, check_dt};

/// The default position jitter of a working diver per step at the reference step 0.25 s:
/// DT_REF²·W_D = diag(0.025², 0.025²) m², the position spread that one step of the
/// constant-velocity model's velocity disturbance produces. It is a random walk, so the
/// spread grows as √t: 5 cm after 1 s, 0.39 m after 60 s.
pub fn default_position_jitter() -> Matrix2<f64> {
    DiverNoise::default().w_d * (params::DT_REF * params::DT_REF)
}

/// A diver working in place: the mean position is fixed and the velocity is zero.
///
/// Mean map x^D_i = diag(1, 1, 0, 0)·x^D_{i−1}, truth
/// x^D_i = diag(1, 1, 0, 0)·x^D_{i−1} + G ε_{i−1}, G = [I₂; 0₂], ε ~ 𝒩(0, J), where J is
/// the position jitter per step (the small random motion of a diver at work). A zero
/// jitter keeps the diver exactly still. Its heading never changes (velocity zero).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stationary {
    dt: f64,
    jitter: Matrix2<f64>,
    noise: NoiseFactors,
}

impl Stationary {
    /// A working diver at step `dt` with position jitter `jitter_ref` (per step at the
    /// reference step 0.25 s, scaled linearly to `dt` like every process covariance,
    /// docs/spec.md §3; symmetric PSD, field `diver.position_jitter`) and measurement noise `v_d`
    /// (symmetric PD, field `diver.v_d`).
    ///
    /// # Errors
    ///
    /// `DiverError::Input` naming `diver.dt` when `dt` is not finite or ≤ 0,
    /// `diver.position_jitter` (or one of its entries) when `jitter_ref` is not finite, symmetric
    /// and positive semi-definite, or `diver.v_d` when `v_d` is not finite, symmetric and positive
    /// definite.
    pub fn new(dt: f64, jitter_ref: Matrix2<f64>, v_d: Matrix2<f64>) -> Result<Self, DiverError> {
        let dt = check_dt(dt)?;
        validate::psd("diver.position_jitter", &jitter_ref)?;
        validate::pd("diver.v_d", &v_d)?;
        let jitter = jitter_ref * (dt / params::DT_REF);
        let mut g = Matrix4x2::zeros();
        g[(0, 0)] = 1.0;
        g[(1, 1)] = 1.0;
        Ok(Self {
            dt,
            jitter,
            noise: NoiseFactors::new(g, &jitter, v_d),
        })
    }

    /// The reference diver at work: [`default_position_jitter`] and V_D of docs/spec.md §3.
    ///
    /// # Errors
    ///
    /// `DiverError::Input` naming `diver.dt` when `dt` is not finite or ≤ 0.
    pub fn reference(dt: f64) -> Result<Self, DiverError> {
        Self::new(dt, default_position_jitter(), DiverNoise::default().v_d)
    }

    /// A diver that does not move at all (zero jitter), with V_D of docs/spec.md §3.
    ///
    /// # Errors
    ///
    /// `DiverError::Input` naming `diver.dt` when `dt` is not finite or ≤ 0.
    pub fn still(dt: f64) -> Result<Self, DiverError> {
        Self::new(dt, Matrix2::zeros(), DiverNoise::default().v_d)
    }

    /// The position jitter J per step at this model's dt.
    pub fn jitter(&self) -> &Matrix2<f64> {
        &self.jitter
    }
}

impl DiverModel for Stationary {
    fn dt(&self) -> f64 {
        self.dt
    }

    #[inline]
    fn step(&self, x: &DiverState) -> DiverState {
        DiverState::new(x[0], x[1], 0.0, 0.0)
    }

    fn jacobian(&self, _x: &DiverState) -> Matrix4<f64> {
        Matrix4::from_diagonal(&nalgebra::Vector4::new(1.0, 1.0, 0.0, 0.0))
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
    use crate::heading::headings;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use thaus_core::testing::assert_close;

    #[test]
    fn still_diver_stays_put_and_keeps_heading() {
        let m = Stationary::still(0.25).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        // A stray initial velocity is dropped on the first step, never integrated.
        let traj = m.sample_trajectory(&DiverState::new(1.0, -2.0, 0.3, 0.0), 400, &mut rng);
        assert_eq!(traj.len(), 401);
        for x in &traj[1..] {
            assert_eq!(*x, DiverState::new(1.0, -2.0, 0.0, 0.0));
        }
        let h = headings(&traj, 1.2);
        // The first state still moves along +x; afterwards the heading is kept.
        assert_close(0.0, h[0], 0.0, 1e-15);
        assert!(h[1..].iter().all(|&hk| hk == h[0]));
        let h = headings(&traj[1..], 1.2);
        assert!(h.iter().all(|&hk| hk == 1.2));
    }

    #[test]
    fn jitter_moves_only_the_position_by_the_stated_amount() {
        let m = Stationary::reference(0.25).unwrap();
        assert_close(0.025 * 0.025, m.process_cov()[(0, 0)], 1e-12, 0.0);
        assert_close(0.0, m.process_cov()[(2, 2)], 0.0, 0.0);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let x0 = DiverState::new(0.0, 0.0, 0.0, 0.0);
        let n = 4000;
        let mut sum_sq = 0.0;
        for _ in 0..n {
            let x = m.sample_step(&x0, &mut rng);
            assert_eq!((x[2], x[3]), (0.0, 0.0));
            sum_sq += x[0] * x[0];
        }
        // Variance estimate of a 𝒩(0, σ²) from 4000 draws: relative sd √(2/4000) ≈ 2.2 %;
        // 12 % is 5.4 standard errors (false alarm < 1e-7).
        assert_close(0.025 * 0.025, sum_sq / n as f64, 0.12, 0.0);
        let m2 = Stationary::reference(0.5).unwrap();
        assert_close(2.0 * 0.025 * 0.025, m2.jitter()[(1, 1)], 1e-12, 0.0);
    }
}
