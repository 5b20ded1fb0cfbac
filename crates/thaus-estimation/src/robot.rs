//! The robot as a filter model: the coupled dynamics of `thaus-dynamics` with the pose
//! measurement of eq. 23.

use nalgebra::{Matrix3, Matrix3x6, Matrix6, Matrix6x3, Vector3};
use thaus_core::{angle, params, validate};
use thaus_dynamics::coupled::{CoupledModel, Input, State};

use crate::{EstimationError, Model};

/// A robot pose measurement y = (x, y, ψ) (m, m, rad).
pub type PoseMeasurement = Vector3<f64>;

/// Index of the yaw ψ in the robot state and in the pose measurement.
const YAW: usize = 2;

/// The robot model of the filters (paper eqs. 22–23): the discrete coupled dynamics
/// f_d (RK4, ψ wrapped) with W = [`CoupledModel::process_noise`], and the pose
/// measurement y = Cμ + γ, C = [I₃ 0₃], γ ~ 𝒩(0, V).
///
/// Angles: the yaw innovation is the wrapped difference
/// [`angle::diff`]`(y_ψ, ψ̂)`, the updated ψ is re-wrapped into [−π, π), and the state
/// error used for NEES wraps its yaw component.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotModel {
    dynamics: CoupledModel,
    v: Matrix3<f64>,
}

impl RobotModel {
    /// The reference robot: [`CoupledModel::reference`] (Table IV, dt = 0.25 s) and the
    /// spec §3 V = diag(0.2², 0.2², 0.05²).
    pub fn reference() -> Self {
        Self {
            dynamics: CoupledModel::reference(),
            v: reference_v(),
        }
    }

    /// A robot with the given dynamics and the spec §3 V (a sensor property: it does
    /// not scale with dt).
    pub fn with_dynamics(dynamics: CoupledModel) -> Self {
        Self {
            dynamics,
            v: reference_v(),
        }
    }

    /// A robot with the given dynamics and measurement covariance `v`.
    ///
    /// # Errors
    /// [`EstimationError::Input`] naming `measurement_cov` if `v` is not finite,
    /// symmetric and positive definite.
    pub fn new(dynamics: CoupledModel, v: Matrix3<f64>) -> Result<Self, EstimationError> {
        validate::pd("measurement_cov", &v)?;
        Ok(Self { dynamics, v })
    }

    /// The coupled dynamics.
    pub fn dynamics(&self) -> &CoupledModel {
        &self.dynamics
    }
}

impl Default for RobotModel {
    fn default() -> Self {
        Self::reference()
    }
}

fn reference_v() -> Matrix3<f64> {
    let s = params::ROBOT_V_STD;
    Matrix3::from_diagonal(&Vector3::new(s[0] * s[0], s[1] * s[1], s[2] * s[2]))
}

impl Model<6, 3, 3> for RobotModel {
    #[inline]
    fn step(&self, x: &State, u: &Input) -> State {
        self.dynamics.step(x, u)
    }

    #[inline]
    fn step_with_jacobians(&self, x: &State, u: &Input) -> (State, Matrix6<f64>, Matrix6x3<f64>) {
        self.dynamics.step_with_jacobians(x, u)
    }

    #[inline]
    fn process_cov(&self) -> Matrix6<f64> {
        *self.dynamics.process_noise()
    }

    #[inline]
    fn measurement_matrix(&self) -> Matrix3x6<f64> {
        Matrix3x6::identity()
    }

    #[inline]
    fn measurement_cov(&self) -> Matrix3<f64> {
        self.v
    }

    #[inline]
    fn innovation(&self, y: &PoseMeasurement, y_hat: &PoseMeasurement) -> PoseMeasurement {
        let mut nu = y - y_hat;
        nu[YAW] = angle::diff(y[YAW], y_hat[YAW]);
        nu
    }

    #[inline]
    fn difference(&self, a: &State, b: &State) -> State {
        let mut d = a - b;
        d[YAW] = angle::diff(a[YAW], b[YAW]);
        d
    }

    #[inline]
    fn normalize(&self, x: &mut State) {
        x[YAW] = angle::wrap(x[YAW]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Ekf, FilterSettings, UpdateOutcome};
    use std::f64::consts::PI;
    use thaus_core::testing::assert_close;
    use thaus_core::{Gaussian, InputError};

    #[test]
    fn measurement_matrix_selects_the_pose() {
        let c = RobotModel::reference().measurement_matrix();
        let x = State::new(1.0, 2.0, 0.3, 4.0, 5.0, 6.0);
        assert_eq!(c * x, Vector3::new(1.0, 2.0, 0.3));
        assert_close(
            0.05 * 0.05,
            RobotModel::reference().measurement_cov()[(2, 2)],
            1e-15,
            0.0,
        );
    }

    #[test]
    fn bad_measurement_covariance_is_a_typed_error() {
        let v = Matrix3::from_diagonal(&Vector3::new(0.04, -0.04, 0.0025));
        assert!(matches!(
            RobotModel::new(CoupledModel::reference(), v),
            Err(EstimationError::Input(InputError::NotPositive { field, .. })) if field == "measurement_cov"
        ));
    }

    #[test]
    fn yaw_innovation_and_update_wrap_across_pi() {
        let f = Ekf::new(RobotModel::reference(), FilterSettings::default()).unwrap();
        // Heading just below +π, measured just above −π: a 0.02 rad innovation, not 2π.
        let mut b = Gaussian {
            mean: State::new(0.0, 0.0, PI - 0.01, 0.0, 0.0, 0.0),
            cov: Matrix6::from_diagonal(&State::new(0.04, 0.04, 0.0025, 0.01, 0.01, 1e-4)),
        };
        let y = PoseMeasurement::new(0.0, 0.0, -PI + 0.01);
        let out = f.update(&mut b, &y);
        match out {
            UpdateOutcome::Accepted { nis } => {
                // ν_ψ = 0.02, S_ψψ = 2·0.0025.
                assert_close(0.02 * 0.02 / 0.005, nis, 1e-9, 0.0);
            }
            other => panic!("{other:?}"),
        }
        // The posterior heading is halfway, i.e. on π itself, which wraps to −π.
        assert!((-PI..PI).contains(&b.mean[2]));
        assert_close(0.0, angle::diff(b.mean[2], PI), 0.0, 1e-12);
        let e = RobotModel::reference()
            .difference(&State::new(0.0, 0.0, -PI + 0.01, 0.0, 0.0, 0.0), &b.mean);
        assert_close(0.01, e[2], 1e-9, 1e-12);
    }
}
