//! The model abstraction every filter and propagator of this crate works on.

use nalgebra::{SMatrix, SVector};
use thaus_core::validate;

use crate::error::EstimationError;

/// A discrete-time stochastic model with `N` states, `U` inputs and `P` measurements:
///
/// x_{i} = f_d(x_{i−1}, τ_{i−1}) + ω_{i−1},  ω ~ 𝒩(0, W)   (paper eq. 22 / eq. 24)
/// y_{i} = C x_{i} + γ_{i},                 γ ~ 𝒩(0, V)   (paper eq. 23 / eq. 24)
///
/// The measurement model is linear, as it is for the robot (C = [I₃ 0]) and for the
/// diver (C_D = [I₂ 0]); the nonlinearity the EKF handles is that of the discrete map.
/// Models with no input use `U = 0`.
///
/// Implementations must be cheap to call and must not allocate: the planner calls
/// [`step_with_jacobians`](Model::step_with_jacobians) thousands of times a second.
pub trait Model<const N: usize, const U: usize, const P: usize> {
    /// The discrete map f_d(x, τ) (noise-free).
    fn step(&self, x: &SVector<f64, N>, u: &SVector<f64, U>) -> SVector<f64, N>;

    /// f_d(x, τ) together with the Jacobians A = ∂f_d/∂x and B = ∂f_d/∂τ of the
    /// *discrete* map at (x, τ) (docs/spec.md §4, erratum E5).
    fn step_with_jacobians(
        &self,
        x: &SVector<f64, N>,
        u: &SVector<f64, U>,
    ) -> (SVector<f64, N>, SMatrix<f64, N, N>, SMatrix<f64, N, U>);

    /// f_d(x, τ) and A only, for the filter's prediction. The default calls
    /// [`step_with_jacobians`](Model::step_with_jacobians) and drops B; override it
    /// when B is expensive.
    fn step_with_jacobian(
        &self,
        x: &SVector<f64, N>,
        u: &SVector<f64, U>,
    ) -> (SVector<f64, N>, SMatrix<f64, N, N>) {
        let (next, a, _) = self.step_with_jacobians(x, u);
        (next, a)
    }

    /// The per-step process-noise covariance W (symmetric positive semi-definite).
    fn process_cov(&self) -> SMatrix<f64, N, N>;

    /// The predicted covariance AΣAᵀ + W of eq. 31 (erratum E5), exactly symmetric,
    /// for this model's Jacobian `a` (as [`step_with_jacobians`](Model::step_with_jacobians)
    /// returns it), a symmetric Σ = `cov` and W = `w`. The default is the dense
    /// product with one triangle computed and mirrored. A model whose A has a known
    /// sparsity may override it with a structured product; it must agree with the
    /// default to rounding.
    #[inline]
    fn predicted_cov(
        &self,
        a: &SMatrix<f64, N, N>,
        cov: &SMatrix<f64, N, N>,
        w: &SMatrix<f64, N, N>,
    ) -> SMatrix<f64, N, N> {
        crate::kernels::congruence(a, cov, w)
    }

    /// Adds the second-order (Hessian) term of the prediction covariance to `cov_next`:
    ///
    /// ```text
    /// Σ_{i|i−1} += ½ Σ_jk tr(H_j Σ H_k Σ) e_j e_kᵀ,   H_j = ∂²f_d,j/∂x² at (x, τ)
    /// ```
    ///
    /// with Σ = `cov` the covariance of the belief at `x` (before the step) and `a` the
    /// Jacobian A = ∂f_d/∂x at (x, τ) that the caller has already computed. It is what
    /// a quadratic map adds to the covariance of a Gaussian beyond AΣAᵀ (exactly, for
    /// a quadratic map), and what the truth adds when f_d has products of uncertain
    /// states. The default adds nothing (the first-order EKF of eq. 31 with E5), which
    /// is exact for linear models. [`Ekf::predict`](crate::Ekf::predict) calls it; the
    /// [`BeliefPropagator`](crate::BeliefPropagator) does not (see the crate docs).
    /// The added term must be symmetric positive semi-definite.
    #[inline]
    fn add_second_order_cov(
        &self,
        _x: &SVector<f64, N>,
        _u: &SVector<f64, U>,
        _a: &SMatrix<f64, N, N>,
        _cov: &SMatrix<f64, N, N>,
        _cov_next: &mut SMatrix<f64, N, N>,
    ) {
    }

    /// The measurement matrix C.
    fn measurement_matrix(&self) -> SMatrix<f64, P, N>;

    /// The measurement-noise covariance V (symmetric positive definite).
    fn measurement_cov(&self) -> SMatrix<f64, P, P>;

    /// The innovation ν = y − ŷ. The default is the plain difference; the robot wraps
    /// the yaw component so that a measurement of −π + ε against a prediction of
    /// π − ε is a small innovation, not a 2π one.
    #[inline]
    fn innovation(&self, y: &SVector<f64, P>, y_hat: &SVector<f64, P>) -> SVector<f64, P> {
        y - y_hat
    }

    /// The state error a − b (for NEES and for comparing states). The default is the
    /// plain difference; the robot wraps the yaw component.
    #[inline]
    fn difference(&self, a: &SVector<f64, N>, b: &SVector<f64, N>) -> SVector<f64, N> {
        a - b
    }

    /// Brings a state back to its canonical form after an update (the robot wraps ψ
    /// into [−π, π)). The default does nothing.
    #[inline]
    fn normalize(&self, _x: &mut SVector<f64, N>) {}
}

/// Checks what the filters assume of a model: W symmetric positive semi-definite, V
/// symmetric positive definite, C finite.
///
/// [`Ekf::new`](crate::Ekf::new) calls it once; the propagator does not (it runs in the
/// planner's inner loop), so validate a model once before propagating with it.
///
/// # Errors
/// [`EstimationError::Input`] naming `process_cov`, `measurement_cov` or
/// `measurement_matrix` and the offending value.
pub fn validate_model<M, const N: usize, const U: usize, const P: usize>(
    model: &M,
) -> Result<(), EstimationError>
where
    M: Model<N, U, P> + ?Sized,
{
    validate::psd("process_cov", &model.process_cov())?;
    validate::pd("measurement_cov", &model.measurement_cov())?;
    finite_matrix("measurement_matrix", &model.measurement_matrix())?;
    Ok(())
}

pub(crate) fn finite_matrix<const R: usize, const C: usize>(
    field: &str,
    m: &SMatrix<f64, R, C>,
) -> Result<(), EstimationError> {
    for (k, v) in m.iter().enumerate() {
        validate::finite(&format!("{field}[{}][{}]", k % R, k / R), *v)?;
    }
    Ok(())
}

/// A linear time-invariant model x' = A x + B τ + ω, y = C x + γ: the model of the
/// linear Kalman filter, which is the EKF on this model (its Jacobians are A and B
/// everywhere).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearModel<const N: usize, const U: usize, const P: usize> {
    a: SMatrix<f64, N, N>,
    b: SMatrix<f64, N, U>,
    w: SMatrix<f64, N, N>,
    c: SMatrix<f64, P, N>,
    v: SMatrix<f64, P, P>,
}

impl<const N: usize, const U: usize, const P: usize> LinearModel<N, U, P> {
    /// A linear model from its matrices.
    ///
    /// # Errors
    /// [`EstimationError::Input`] if any entry is not finite, W is not symmetric
    /// positive semi-definite, or V is not symmetric positive definite (naming `a`,
    /// `b`, `process_cov`, `measurement_matrix` or `measurement_cov`).
    pub fn new(
        a: SMatrix<f64, N, N>,
        b: SMatrix<f64, N, U>,
        w: SMatrix<f64, N, N>,
        c: SMatrix<f64, P, N>,
        v: SMatrix<f64, P, P>,
    ) -> Result<Self, EstimationError> {
        finite_matrix("a", &a)?;
        finite_matrix("b", &b)?;
        let model = Self { a, b, w, c, v };
        validate_model(&model)?;
        Ok(model)
    }

    /// The state-transition matrix A.
    pub fn a(&self) -> &SMatrix<f64, N, N> {
        &self.a
    }

    /// The input matrix B.
    pub fn b(&self) -> &SMatrix<f64, N, U> {
        &self.b
    }
}

impl<const N: usize, const U: usize, const P: usize> Model<N, U, P> for LinearModel<N, U, P> {
    #[inline]
    fn step(&self, x: &SVector<f64, N>, u: &SVector<f64, U>) -> SVector<f64, N> {
        self.a * x + self.b * u
    }

    #[inline]
    fn step_with_jacobians(
        &self,
        x: &SVector<f64, N>,
        u: &SVector<f64, U>,
    ) -> (SVector<f64, N>, SMatrix<f64, N, N>, SMatrix<f64, N, U>) {
        (self.step(x, u), self.a, self.b)
    }

    #[inline]
    fn process_cov(&self) -> SMatrix<f64, N, N> {
        self.w
    }

    #[inline]
    fn measurement_matrix(&self) -> SMatrix<f64, P, N> {
        self.c
    }

    #[inline]
    fn measurement_cov(&self) -> SMatrix<f64, P, P> {
        self.v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix1, Matrix1x2, Matrix2, Matrix2x1};
    use thaus_core::InputError;

    type Matrices = (
        Matrix2<f64>,
        Matrix2x1<f64>,
        Matrix2<f64>,
        Matrix1x2<f64>,
        Matrix1<f64>,
    );

    fn matrices() -> Matrices {
        (
            Matrix2::new(1.0, 0.1, 0.0, 1.0),
            Matrix2x1::new(0.0, 0.1),
            Matrix2::from_diagonal_element(0.01),
            Matrix1x2::new(1.0, 0.0),
            Matrix1::new(0.04),
        )
    }

    #[test]
    fn linear_model_rejects_bad_covariances() {
        let (a, b, w, c, v) = matrices();
        assert!(LinearModel::new(a, b, w, c, v).is_ok());
        let bad_w = Matrix2::new(0.01, 0.0, 0.0, -0.01);
        assert!(matches!(
            LinearModel::new(a, b, bad_w, c, v),
            Err(EstimationError::Input(InputError::NotPositive { field, .. })) if field == "process_cov"
        ));
        assert!(matches!(
            LinearModel::new(a, b, w, c, Matrix1::new(0.0)),
            Err(EstimationError::Input(InputError::NotPositive { field, .. })) if field == "measurement_cov"
        ));
        let asym_w = Matrix2::new(0.01, 0.005, 0.0, 0.01);
        assert!(matches!(
            LinearModel::new(a, b, asym_w, c, v),
            Err(EstimationError::Input(InputError::NotSymmetric { .. }))
        ));
        let mut nan_a = a;
        nan_a[(1, 0)] = f64::NAN;
        assert!(matches!(
            LinearModel::new(nan_a, b, w, c, v),
            Err(EstimationError::Input(InputError::NotFinite { field, .. })) if field == "a[1][0]"
        ));
    }

    #[test]
    fn linear_model_jacobians_are_its_matrices() {
        let (a, b, w, c, v) = matrices();
        let m = LinearModel::new(a, b, w, c, v).unwrap();
        let x = SVector::<f64, 2>::new(1.0, 2.0);
        let u = SVector::<f64, 1>::new(3.0);
        let (next, ja, jb) = m.step_with_jacobians(&x, &u);
        assert_eq!(next, a * x + b * u);
        assert_eq!(ja, a);
        assert_eq!(jb, b);
    }
}
