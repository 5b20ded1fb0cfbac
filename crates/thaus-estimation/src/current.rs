//! The robot EKF augmented with the water current (issue 17): the state
//! (x, y, ψ, u_r, v_r, r, v_N, v_E), the velocities relative to the water and the
//! current over ground, the current a random walk.

use nalgebra::{Matrix3, SMatrix, SVector, Vector2, Vector3};
use thaus_core::{angle, validate};
use thaus_dynamics::coupled::{Input, State};

use crate::error::EstimationError;
use crate::model::Model;
use crate::robot::RobotModel;

/// The augmented state (x, y, ψ, u_r, v_r, r, v_N, v_E).
pub type CurrentState = SVector<f64, 8>;

/// The robot with an unknown current, N = 8, U = 3, P = 3.
///
/// In the water-relative variables the current is a drift of the position
/// (`thaus_dynamics::coupled`, "Water current"), so with z = (μ, v_c)
///
/// ```text
/// z_i = ( f_d(μ, τ) + (v_c·dt, 0, 0, 0, 0),  v_c ) + ω,   ω ~ 𝒩(0, blkdiag(W, σ_c² I₂))
/// A_z = [[A, (dt·I₂; 0)], [0, I₂]],   B_z = (B; 0),   C_z = [I₃ 0]
/// ```
///
/// with f_d, A, B those of the still-water robot. The current enters linearly, so the
/// robot's second-order term (its Hessians) is the same, on the μ block, and has no
/// current rows or columns. The yaw is wrapped as for [`RobotModel`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurrentRobotModel {
    robot: RobotModel,
    walk_var: f64,
}

impl CurrentRobotModel {
    /// The robot `robot` (its dynamics must be in still water: the current is the
    /// state's) with a current random walk of standard deviation `walk_std` per step and
    /// axis (m/s).
    ///
    /// # Errors
    /// [`EstimationError::Input`] naming `current_walk_std` when it is not finite or
    /// negative, or `current` when `robot`'s dynamics already have a current.
    pub fn new(robot: RobotModel, walk_std: f64) -> Result<Self, EstimationError> {
        validate::non_negative("current_walk_std", walk_std)?;
        let c = robot.dynamics().current();
        if c != Vector2::zeros() {
            return Err(validate::out_of_range(
                "current",
                c.norm(),
                "= 0 (the augmented filter estimates the current; its model is in still water)",
            )
            .into());
        }
        Ok(Self {
            robot,
            walk_var: walk_std * walk_std,
        })
    }

    /// The robot model of the μ block.
    pub fn robot(&self) -> &RobotModel {
        &self.robot
    }

    fn split(x: &CurrentState) -> (State, Vector2<f64>) {
        (x.fixed_rows::<6>(0).into_owned(), Vector2::new(x[6], x[7]))
    }

    fn join(mu: &State, c: &Vector2<f64>) -> CurrentState {
        let mut z = CurrentState::zeros();
        z.fixed_rows_mut::<6>(0).copy_from(mu);
        z[6] = c.x;
        z[7] = c.y;
        z
    }

    fn drifted(&self, mut mu: State, c: &Vector2<f64>) -> State {
        let dt = self.robot.dynamics().dt();
        mu[0] += c.x * dt;
        mu[1] += c.y * dt;
        mu
    }
}

impl Model<8, 3, 3> for CurrentRobotModel {
    fn step(&self, x: &CurrentState, u: &Input) -> CurrentState {
        let (mu, c) = Self::split(x);
        Self::join(&self.drifted(self.robot.step(&mu, u), &c), &c)
    }

    fn step_with_jacobians(
        &self,
        x: &CurrentState,
        u: &Input,
    ) -> (CurrentState, SMatrix<f64, 8, 8>, SMatrix<f64, 8, 3>) {
        let (mu, c) = Self::split(x);
        let (next, a, b) = self.robot.step_with_jacobians(&mu, u);
        let mut az = SMatrix::<f64, 8, 8>::identity();
        az.fixed_view_mut::<6, 6>(0, 0).copy_from(&a);
        let dt = self.robot.dynamics().dt();
        az[(0, 6)] = dt;
        az[(1, 7)] = dt;
        let mut bz = SMatrix::<f64, 8, 3>::zeros();
        bz.fixed_view_mut::<6, 3>(0, 0).copy_from(&b);
        (Self::join(&self.drifted(next, &c), &c), az, bz)
    }

    fn process_cov(&self) -> SMatrix<f64, 8, 8> {
        let mut w = SMatrix::<f64, 8, 8>::zeros();
        w.fixed_view_mut::<6, 6>(0, 0)
            .copy_from(&self.robot.process_cov());
        w[(6, 6)] = self.walk_var;
        w[(7, 7)] = self.walk_var;
        w
    }

    fn add_second_order_cov(
        &self,
        x: &CurrentState,
        u: &Input,
        a: &SMatrix<f64, 8, 8>,
        cov: &SMatrix<f64, 8, 8>,
        cov_next: &mut SMatrix<f64, 8, 8>,
    ) {
        let (mu, _) = Self::split(x);
        let a6 = a.fixed_view::<6, 6>(0, 0).into_owned();
        let c6 = cov.fixed_view::<6, 6>(0, 0).into_owned();
        let mut n6 = cov_next.fixed_view::<6, 6>(0, 0).into_owned();
        self.robot.add_second_order_cov(&mu, u, &a6, &c6, &mut n6);
        cov_next.fixed_view_mut::<6, 6>(0, 0).copy_from(&n6);
    }

    fn measurement_matrix(&self) -> SMatrix<f64, 3, 8> {
        let mut c = SMatrix::<f64, 3, 8>::zeros();
        c.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&Matrix3::identity());
        c
    }

    fn measurement_cov(&self) -> Matrix3<f64> {
        self.robot.measurement_cov()
    }

    fn innovation(&self, y: &Vector3<f64>, y_hat: &Vector3<f64>) -> Vector3<f64> {
        self.robot.innovation(y, y_hat)
    }

    fn difference(&self, a: &CurrentState, b: &CurrentState) -> CurrentState {
        let mut d = a - b;
        d[2] = angle::diff(a[2], b[2]);
        d
    }

    fn normalize(&self, x: &mut CurrentState) {
        x[2] = angle::wrap(x[2]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::{Ekf, FilterSettings};
    use rand::SeedableRng;
    use thaus_core::Gaussian;
    use thaus_dynamics::CoupledModel;

    /// The augmented EKF, fed poses of a vehicle holding still in the water of a
    /// 0.2 m/s current (it drifts with it), converges to the current.
    #[test]
    fn the_augmented_filter_finds_a_constant_current() {
        let truth = CoupledModel::reference()
            .with_current(Vector2::new(0.2, -0.1))
            .unwrap();
        let model = CurrentRobotModel::new(RobotModel::reference(), 0.002).unwrap();
        let ekf = Ekf::new(model, FilterSettings::default()).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut x = State::zeros();
        let cov = SMatrix::<f64, 8, 8>::from_diagonal(&SVector::from([
            0.04, 0.04, 0.0025, 0.01, 0.01, 1e-4, 0.09, 0.09,
        ]));
        let mut b = Gaussian {
            mean: CurrentState::zeros(),
            cov,
        };
        let tau = Input::zeros();
        for _ in 0..240 {
            x = truth.step(&x, &tau);
            let noise: Vector3<f64> = Vector3::from_fn(|_, _| {
                rand_distr::Distribution::<f64>::sample(&rand_distr::StandardNormal, &mut rng)
            });
            let y =
                Vector3::new(x[0], x[1], x[2]) + noise.component_mul(&Vector3::new(0.2, 0.2, 0.05));
            let _ = ekf.step(&mut b, &tau, Some(&y)).unwrap();
        }
        assert!((b.mean[6] - 0.2).abs() < 0.05, "{}", b.mean);
        assert!((b.mean[7] + 0.1).abs() < 0.05, "{}", b.mean);
        // With the reference W (0.2 m of position noise per step) a current of 0.05 m per
        // step is only slowly observable: after 60 s the prior 0.3 m/s is down to ≈ 0.13.
        assert!(b.cov[(6, 6)].sqrt() < 0.2, "{}", b.cov[(6, 6)].sqrt());
    }

    #[test]
    fn a_negative_walk_or_a_model_with_a_current_is_refused() {
        let e = CurrentRobotModel::new(RobotModel::reference(), -1.0).unwrap_err();
        assert!(e.to_string().contains("current_walk_std"), "{e}");
        let r = RobotModel::with_dynamics(
            CoupledModel::reference()
                .with_current(Vector2::new(0.1, 0.0))
                .unwrap(),
        );
        assert!(CurrentRobotModel::new(r, 0.0).is_err());
    }
}
