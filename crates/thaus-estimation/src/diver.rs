//! Every diver model of `thaus-diver` as a filter model with 4 states, no input and 2
//! measurements (paper eqs. 24–25).

use nalgebra::{Matrix2, Matrix2x4, Matrix4, SMatrix, SVector};
use thaus_diver::{DiverModel, DiverState};

use crate::kernels::congruence;
use crate::model::Model;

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

    /// AΣAᵀ + W, blockwise when A is the constant-velocity A_D = [I dt·I; 0 I]
    /// (checked entry by entry, so any other Jacobian takes the dense product): with
    /// Σ = [Σ_pp Σ_pv; Σ_vp Σ_vv] and T = ΣA_Dᵀ = [Σ_pp + dt·Σ_pv, Σ_pv; Σ_vp + dt·Σ_vv, Σ_vv],
    ///
    /// ```text
    /// A_D Σ A_Dᵀ = A_D T = [T_p· + dt·T_v·; T_v·]
    /// ```
    ///
    /// a fifth of the multiplications of the dense product. Every sum is the dense
    /// product's, in its order, less terms that are exact zeros, so the result is the
    /// dense one bit for bit (a test checks it).
    #[inline(always)]
    fn predicted_cov(
        &self,
        a: &Matrix4<f64>,
        cov: &Matrix4<f64>,
        w: &Matrix4<f64>,
    ) -> Matrix4<f64> {
        let dt = a[(0, 2)];
        let a_d = Matrix4::new(
            1.0, 0.0, dt, 0.0, //
            0.0, 1.0, 0.0, dt, //
            0.0, 0.0, 1.0, 0.0, //
            0.0, 0.0, 0.0, 1.0,
        );
        if *a != a_d {
            return congruence(a, cov, w);
        }
        // T's column i: Σ_{·i} + dt·Σ_{·,i+2} for the position columns.
        let t = |r: usize, i: usize| {
            if i < 2 {
                cov[(r, i)] + cov[(r, i + 2)] * dt
            } else {
                cov[(r, i)]
            }
        };
        let mut out = Matrix4::zeros();
        for j in 0..4 {
            for i in j..4 {
                let e = if j < 2 {
                    t(j, i) + t(j + 2, i) * dt
                } else {
                    t(j, i)
                };
                let v = e + 0.5 * (w[(i, j)] + w[(j, i)]);
                out[(i, j)] = v;
                out[(j, i)] = v;
            }
        }
        out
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
