//! Noise covariances of the diver models, their scaling with dt, and the square-root
//! factors that let sampling run without allocation.

use nalgebra::{Matrix2, Matrix4, Matrix4x2, SVector, Vector2};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use thaus_core::{Gaussian, params, validate};

use crate::error::DiverError;
use crate::model::{DiverState, c_d};

/// The noise of a diver model as docs/spec.md §3 states it: per-step covariances at the
/// reference step [`params::DT_REF`] = 0.25 s.
///
/// The process covariance `w_d` scales linearly with dt (white-noise intensity
/// W_D/0.25 s); the measurement covariance `v_d` belongs to the sensor and does not.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiverNoise {
    /// W_D: covariance of the velocity disturbance ω^D per step at [`params::DT_REF`]
    /// ((m/s)²), symmetric positive semi-definite.
    pub w_d: Matrix2<f64>,
    /// V_D: covariance of the position measurement noise γ^D (m²), symmetric positive
    /// definite.
    pub v_d: Matrix2<f64>,
}

impl Default for DiverNoise {
    /// Spec §3: W_D = V_D = diag(0.1², 0.1²).
    fn default() -> Self {
        Self {
            w_d: diag_from_std(params::DIVER_W_STD),
            v_d: diag_from_std(params::DIVER_V_STD),
        }
    }
}

impl DiverNoise {
    /// Checks that W_D is symmetric PSD and V_D symmetric PD (fields `diver.w_d`,
    /// `diver.v_d`).
    ///
    /// # Errors
    ///
    /// `DiverError::Input` naming `diver.w_d` (or one of its entries) when W_D is not finite,
    /// symmetric and positive semi-definite, or `diver.v_d` when V_D is not finite, symmetric and
    /// positive definite.
    pub fn validate(&self) -> Result<(), DiverError> {
        validate::psd("diver.w_d", &self.w_d)?;
        validate::pd("diver.v_d", &self.v_d)?;
        Ok(())
    }

    /// W_D per step at `dt`: `w_d · dt / 0.25 s` (docs/spec.md §3).
    pub fn w_d_at(&self, dt: f64) -> Matrix2<f64> {
        self.w_d * (dt / params::DT_REF)
    }
}

/// diag(σ₁², σ₂²) from standard deviations.
/// The noise of one diver model in the form its trait methods use: the state process
/// covariance Q = E S Eᵀ of a 2-D noise S entering through E (4×2), its factor E·√S for
/// sampling, and V_D with its factor. Built once in each model's constructor, so that
/// sampling allocates nothing; shared by the three models.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct NoiseFactors {
    pub q: Matrix4<f64>,
    pub q_sqrt: Matrix4x2<f64>,
    pub v_d: Matrix2<f64>,
    pub v_sqrt: Matrix2<f64>,
}

impl NoiseFactors {
    /// Noise `s` entering the state through `embed`, measurement noise `v_d`.
    pub fn new(embed: Matrix4x2<f64>, s: &Matrix2<f64>, v_d: Matrix2<f64>) -> Self {
        Self {
            q: embed * s * embed.transpose(),
            q_sqrt: embed * psd_sqrt(s),
            v_d,
            v_sqrt: psd_sqrt(&v_d),
        }
    }

    /// One draw of the process noise.
    #[inline]
    pub fn sample_process<R: Rng + ?Sized>(&self, rng: &mut R) -> DiverState {
        self.q_sqrt * standard_normal::<2, R>(rng)
    }

    /// A position measurement of the true state `x`.
    #[inline]
    pub fn sample_measurement<R: Rng + ?Sized>(&self, x: &DiverState, rng: &mut R) -> Vector2<f64> {
        c_d() * x + self.v_sqrt * standard_normal::<2, R>(rng)
    }
}

pub(crate) fn diag_from_std(std: [f64; 2]) -> Matrix2<f64> {
    Matrix2::from_diagonal(&Vector2::new(std[0] * std[0], std[1] * std[1]))
}

/// Validates a time step: finite and > 0 (field `diver.dt`).
pub(crate) fn check_dt(dt: f64) -> Result<f64, DiverError> {
    Ok(validate::positive("diver.dt", dt)?)
}

/// Defines a function returning a factor `L` with `L Lᵀ = m` for a symmetric PSD `m`:
/// the Cholesky factor when `m` is definite, otherwise `U·√Λ` from the symmetric
/// eigendecomposition, so that singular covariances (a noise-free axis, a zero jitter)
/// are still sampled exactly. A macro rather than a const generic because nalgebra's
/// eigensolver needs dimension bounds a generic `N` cannot state concisely.
macro_rules! psd_sqrt_fn {
    ($name:ident, $mat:ty, $n:expr) => {
        pub(crate) fn $name(m: &$mat) -> $mat {
            if let Some(ch) = m.cholesky() {
                return ch.l();
            }
            let eig = m.symmetric_eigen();
            let mut l = eig.eigenvectors;
            for (j, lambda) in eig.eigenvalues.iter().enumerate() {
                let s = lambda.max(0.0).sqrt();
                for i in 0..$n {
                    l[(i, j)] *= s;
                }
            }
            l
        }
    };
}

psd_sqrt_fn!(psd_sqrt, Matrix2<f64>, 2);
psd_sqrt_fn!(psd_sqrt4, Matrix4<f64>, 4);

/// A vector of independent standard normal draws.
#[inline]
pub(crate) fn standard_normal<const N: usize, R: Rng + ?Sized>(rng: &mut R) -> SVector<f64, N> {
    let mut z = SVector::<f64, N>::zeros();
    for zi in z.iter_mut() {
        *zi = StandardNormal.sample(rng);
    }
    z
}

/// Draws one state from a diver belief 𝒩(μ̂, Σ) — for instance the true initial state
/// of a simulation. Singular covariances are allowed (PSD square root).
pub fn sample_belief<R: Rng + ?Sized>(belief: &Gaussian<4>, rng: &mut R) -> DiverState {
    belief.mean + psd_sqrt4(&belief.cov) * standard_normal::<4, R>(rng)
}

#[cfg(test)]
mod tests {
    use super::*;
    use thaus_core::testing::assert_close;

    #[test]
    fn psd_sqrt_reproduces_singular_and_definite_matrices() {
        let cases = [
            Matrix2::new(0.04, 0.01, 0.01, 0.09),
            Matrix2::new(1.0, 1.0, 1.0, 1.0),
            Matrix2::zeros(),
            Matrix2::new(0.0, 0.0, 0.0, 0.01),
        ];
        for m in cases {
            let l = psd_sqrt(&m);
            let back = l * l.transpose();
            for (a, b) in m.iter().zip(back.iter()) {
                assert_close(*a, *b, 1e-12, 1e-15);
            }
        }
    }

    #[test]
    fn default_noise_is_spec_and_scales_linearly() {
        let n = DiverNoise::default();
        assert_close(0.01, n.w_d[(0, 0)], 1e-15, 0.0);
        assert_close(0.01, n.v_d[(1, 1)], 1e-15, 0.0);
        assert_close(0.02, n.w_d_at(0.5)[(1, 1)], 1e-15, 0.0);
        assert_close(0.0, n.w_d_at(0.5)[(0, 1)], 0.0, 0.0);
        let m4 = Matrix4::<f64>::identity();
        assert_close(1.0, psd_sqrt4(&m4)[(3, 3)], 1e-15, 0.0);
    }
}
