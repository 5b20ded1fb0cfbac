use nalgebra::{SMatrix, SVector};

use crate::validate::{self, InputError};

/// A Gaussian belief 𝒩(μ̂, Σ) over an `N`-dimensional state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gaussian<const N: usize> {
    /// The mean μ̂.
    pub mean: SVector<f64, N>,
    /// The covariance Σ, symmetric positive semi-definite.
    pub cov: SMatrix<f64, N, N>,
}

impl<const N: usize> Gaussian<N> {
    /// A belief from a mean and a covariance, after checking that every entry is finite
    /// and that the covariance is symmetric positive semi-definite.
    ///
    /// # Errors
    ///
    /// `InputError::NotFinite` naming `field.mean[i]` when a mean entry is NaN or infinite; for
    /// `field.cov` the errors of `validate::psd`: `NotFinite` (naming the entry), `NotSymmetric` or
    /// `NotPositive` when the covariance is not finite, symmetric and positive semi-definite.
    pub fn new(
        field: &str,
        mean: SVector<f64, N>,
        cov: SMatrix<f64, N, N>,
    ) -> Result<Self, InputError> {
        for (i, m) in mean.iter().enumerate() {
            validate::finite(&format!("{field}.mean[{i}]"), *m)?;
        }
        validate::psd(&format!("{field}.cov"), &cov)?;
        Ok(Self { mean, cov })
    }

    /// A belief with a diagonal covariance given by standard deviations.
    ///
    /// # Errors
    ///
    /// As `Gaussian::new`: a non-finite mean entry (`field.mean[i]`), or a standard deviation that
    /// is NaN or whose square is infinite (`field.cov[i][i]`). The signs of `std` are not checked:
    /// the entries are squared.
    pub fn from_std(
        field: &str,
        mean: SVector<f64, N>,
        std: SVector<f64, N>,
    ) -> Result<Self, InputError> {
        let cov = SMatrix::<f64, N, N>::from_diagonal(&std.component_mul(&std));
        Self::new(field, mean, cov)
    }
}
