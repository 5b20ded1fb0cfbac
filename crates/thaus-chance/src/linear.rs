//! Linear chance constraints, paper eq. 28.
//!
//! P(αᵀμ ≤ χ) ≥ β for μ ~ 𝒩(μ̂, Σ) holds exactly when αᵀμ̂ ≤ χ − Φ⁻¹(β)·√(αᵀΣα): the
//! constraint on the belief is the deterministic one, backed off by Φ⁻¹(β) standard
//! deviations of αᵀμ.

use nalgebra::{SMatrix, SVector};
use statrs::distribution::{ContinuousCDF, Normal};

use crate::error::ChanceError;

/// The tightening of linear chance constraints at level β, with Φ⁻¹(β) computed once.
///
/// ```
/// use nalgebra::{Matrix2, Vector2};
/// use thaus_chance::LinearChance;
/// let lc = LinearChance::new(0.99).unwrap();
/// // x ≤ 8 with σ_x = 0.1: the mean must stay below 8 − 2.326·0.1.
/// let b = lc.tightened_bound(&Vector2::new(1.0, 0.0), &Matrix2::new(0.01, 0.0, 0.0, 0.04), 8.0);
/// assert!((b - (8.0 - 0.232_634_787_4)).abs() < 1e-9);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearChance {
    beta: f64,
    z: f64,
}

/// One linear chance constraint g(μ̂, Σ) = αᵀμ̂ + Φ⁻¹(β)·√(αᵀΣα) − χ ≤ 0, evaluated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearValue {
    /// g: ≤ 0 when the chance constraint holds.
    pub g: f64,
    /// The tightened bound χ − Φ⁻¹(β)√(αᵀΣα).
    pub bound: f64,
    /// The back-off Φ⁻¹(β)√(αᵀΣα).
    pub back_off: f64,
    /// √(αᵀΣα), the standard deviation of αᵀμ.
    pub std_dev: f64,
}

impl LinearChance {
    /// Level β ∈ (0, 1) (the project's value is `thaus_core::params::BETA` = 0.99).
    ///
    /// # Errors
    ///
    /// `ChanceError::Input` naming `beta` when β is not finite or not in (0, 1).
    pub fn new(beta: f64) -> Result<Self, ChanceError> {
        thaus_core::validate::open_interval("beta", beta, 0.0, 1.0)?;
        let n = Normal::standard();
        Ok(Self {
            beta,
            z: n.inverse_cdf(beta),
        })
    }

    /// β.
    pub fn beta(&self) -> f64 {
        self.beta
    }

    /// Φ⁻¹(β).
    pub fn z(&self) -> f64 {
        self.z
    }

    /// χ − Φ⁻¹(β)·√(αᵀΣα), the bound on αᵀμ̂ of eq. 28. `sigma` must be positive
    /// semi-definite (negative αᵀΣα from rounding is treated as 0).
    #[inline]
    pub fn tightened_bound<const N: usize>(
        &self,
        alpha: &SVector<f64, N>,
        sigma: &SMatrix<f64, N, N>,
        chi: f64,
    ) -> f64 {
        chi - self.z * alpha.dot(&(sigma * alpha)).max(0.0).sqrt()
    }

    /// The constraint value g and its parts (see [`LinearValue`]).
    #[inline]
    pub fn evaluate<const N: usize>(
        &self,
        alpha: &SVector<f64, N>,
        mu_hat: &SVector<f64, N>,
        sigma: &SMatrix<f64, N, N>,
        chi: f64,
    ) -> LinearValue {
        let std_dev = alpha.dot(&(sigma * alpha)).max(0.0).sqrt();
        let back_off = self.z * std_dev;
        let bound = chi - back_off;
        LinearValue {
            g: alpha.dot(mu_hat) - bound,
            bound,
            back_off,
            std_dev,
        }
    }

    /// ∂g/∂μ̂ = α (the tightening does not depend on μ̂).
    #[inline]
    pub fn gradient_mu<const N: usize>(&self, alpha: &SVector<f64, N>) -> SVector<f64, N> {
        *alpha
    }

    /// ∂g/∂Σ = Φ⁻¹(β)·ααᵀ / (2√(αᵀΣα)), the derivative of the back-off with respect to the
    /// entries of Σ (treated as independent; the matrix is symmetric). `None` when
    /// αᵀΣα = 0, where the square root is not differentiable.
    #[inline]
    pub fn gradient_sigma<const N: usize>(
        &self,
        alpha: &SVector<f64, N>,
        sigma: &SMatrix<f64, N, N>,
    ) -> Option<SMatrix<f64, N, N>> {
        let var = alpha.dot(&(sigma * alpha));
        if var <= 0.0 || !var.is_finite() {
            return None;
        }
        Some(alpha * alpha.transpose() * (self.z / (2.0 * var.sqrt())))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Vector3};
    use thaus_core::testing::assert_close;

    #[test]
    fn z_is_the_normal_quantile() {
        assert_close(
            2.326_347_874_040_841,
            LinearChance::new(0.99).unwrap().z(),
            1e-12,
            0.0,
        );
        assert!(LinearChance::new(1.0).is_err());
        assert!(LinearChance::new(f64::NAN).is_err());
    }

    #[test]
    fn gradient_sigma_matches_finite_differences() {
        let lc = LinearChance::new(0.95).unwrap();
        let a = Vector3::new(0.3, -1.0, 0.5);
        let s = Matrix3::new(0.5, 0.1, 0.0, 0.1, 0.4, 0.05, 0.0, 0.05, 0.3);
        let g = lc.gradient_sigma(&a, &s).unwrap();
        let h = 1e-6;
        for i in 0..9 {
            let mut sp = s;
            sp[i] += h;
            let mut sm = s;
            sm[i] -= h;
            let fd =
                (lc.evaluate(&a, &a, &sp, 1.0).g - lc.evaluate(&a, &a, &sm, 1.0).g) / (2.0 * h);
            assert_close(fd, g[i], 1e-6, 1e-9);
        }
        assert_eq!(lc.gradient_mu(&a), a);
        assert!(lc.gradient_sigma(&a, &Matrix3::zeros()).is_none());
    }
}
