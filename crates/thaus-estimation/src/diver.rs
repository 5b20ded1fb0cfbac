//! Every diver model of `thaus-diver` as a filter model with 4 states, no input and 2
//! measurements (paper eqs. 24–25).

use nalgebra::{Matrix2, Matrix2x4, Matrix4, SMatrix, SVector};
use thaus_diver::{DiverModel, DiverState};

use crate::Model;

/// A diver position measurement y^D = (x, y) (m).
pub type DiverMeasurement = nalgebra::Vector2<f64>;

/// Any [`DiverModel`] — [`thaus_diver::Diver`], or one of its variants on its own — is a
/// [`Model`] with no input: f_d = [`DiverModel::step`], A = [`DiverModel::jacobian`]
/// (A_D for the constant-velocity diver, so the EKF is the linear Kalman filter there),
/// W = F_D W_D F_Dᵀ = [`DiverModel::process_cov`], C = C_D, V = V_D.
impl<D: DiverModel> Model<4, 0, 2> for D {
    #[inline]
    fn step(&self, x: &DiverState, _u: &SVector<f64, 0>) -> DiverState {
        DiverModel::step(self, x)
    }

    #[inline]
    fn step_with_jacobians(
        &self,
        x: &DiverState,
        _u: &SVector<f64, 0>,
    ) -> (DiverState, Matrix4<f64>, SMatrix<f64, 4, 0>) {
        (
            DiverModel::step(self, x),
            self.jacobian(x),
            SMatrix::zeros(),
        )
    }

    #[inline]
    fn process_cov(&self) -> Matrix4<f64> {
        DiverModel::process_cov(self)
    }

    #[inline]
    fn measurement_matrix(&self) -> Matrix2x4<f64> {
        DiverModel::measurement_matrix(self)
    }

    #[inline]
    fn measurement_cov(&self) -> Matrix2<f64> {
        DiverModel::measurement_cov(self)
    }
}
