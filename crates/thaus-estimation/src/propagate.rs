//! Belief propagation over a planning horizon: open loop (eqs. 30–31 with erratum E5)
//! and partially closed loop (eqs. 32–33).

use nalgebra::{SMatrix, SVector};
use thaus_core::Gaussian;

use crate::error::EstimationError;
use crate::kernels::pcl_posterior;
use crate::measurement::MeasurementMap;
use crate::model::Model;

/// How future measurements are anticipated over the horizon.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Propagation {
    /// OLRHC (eqs. 30–31, erratum E5): every future measurement is ignored; prediction
    /// only, μ̂_i = f_d(μ̂_{i−1}, τ_{i−1}), Σ_i = A_{i−1}Σ_{i−1}A_{i−1}ᵀ + W.
    OpenLoop,
    /// PCLRHC (eqs. 32–33): the prediction of eq. 31, then the covariance update with
    /// the most likely measurement, Σ_i ← (I − K_iC)Σ_i (in the symmetric form
    /// Σ_i − K_iSK_iᵀ), the mean unchanged.
    PartiallyClosedLoop,
}

/// Propagates a belief over a horizon of up to `max_horizon` stages for a control
/// sequence, in open or partially closed loop, into storage it owns.
///
/// All storage is allocated once, in [`new`](BeliefPropagator::new); every call of
/// [`propagate`](BeliefPropagator::propagate) overwrites it and allocates nothing. After
/// a call with m inputs the propagator exposes, for stages i = 0..=m, the means μ̂_i and
/// covariances Σ_i (stage 0 is the initial belief, stage i follows τ_{i−1}), and for
/// i = 0..m the Jacobians A_i = ∂f_d/∂x and B_i = ∂f_d/∂τ of the discrete map at
/// (μ̂_i, τ_i) — what a planner needs to linearise the mean dynamics
/// μ̂_{i+1} ≈ f_d(μ̂_i, τ_i) + A_i δμ_i + B_i δτ_i.
///
/// The covariances are not differentiated with respect to the plan: see the crate
/// documentation, "Covariances inside the planner", for why a sequential-convex planner
/// may hold them fixed within one convex subproblem.
#[derive(Debug, Clone)]
pub struct BeliefPropagator<const N: usize, const U: usize> {
    mode: Propagation,
    capacity: usize,
    len: usize,
    means: Vec<SVector<f64, N>>,
    covs: Vec<SMatrix<f64, N, N>>,
    a: Vec<SMatrix<f64, N, N>>,
    b: Vec<SMatrix<f64, N, U>>,
}

impl<const N: usize, const U: usize> BeliefPropagator<N, U> {
    /// A propagator in `mode` with room for horizons of up to `max_horizon` stages.
    ///
    /// # Errors
    /// [`EstimationError::ZeroHorizon`] if `max_horizon` is 0.
    pub fn new(mode: Propagation, max_horizon: usize) -> Result<Self, EstimationError> {
        if max_horizon == 0 {
            return Err(EstimationError::ZeroHorizon {
                field: "max_horizon",
            });
        }
        Ok(Self {
            mode,
            capacity: max_horizon,
            len: 0,
            means: vec![SVector::zeros(); max_horizon + 1],
            covs: vec![SMatrix::zeros(); max_horizon + 1],
            a: vec![SMatrix::zeros(); max_horizon],
            b: vec![SMatrix::zeros(); max_horizon],
        })
    }

    /// The propagation mode.
    pub fn mode(&self) -> Propagation {
        self.mode
    }

    /// Changes the propagation mode for the next calls (the storage is kept).
    pub fn set_mode(&mut self, mode: Propagation) {
        self.mode = mode;
    }

    /// The largest horizon this propagator can hold.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// The horizon m of the last successful propagation (0 before the first).
    pub fn horizon(&self) -> usize {
        self.len
    }

    /// Propagates `initial` (stage 0) through the control sequence `inputs`
    /// (τ_0..τ_{m−1}, m = `inputs.len()`) with `model`, in the propagator's mode.
    ///
    /// `model` is trusted to be valid (W PSD, V PD: see
    /// [`validate_model`](crate::validate_model)); `initial` should be a validated
    /// [`Gaussian`] (only its finiteness is checked here).
    ///
    /// # Errors
    /// [`EstimationError::ZeroHorizon`] for an empty sequence,
    /// [`EstimationError::HorizonExceedsCapacity`] for one longer than the capacity,
    /// [`EstimationError::NonFiniteInput`] / [`EstimationError::NonFiniteBelief`] for NaN
    /// or infinite entries, and [`EstimationError::SingularInnovation`] if a PCL update
    /// cannot be formed. On error the propagator holds no result
    /// ([`horizon`](BeliefPropagator::horizon) is 0).
    pub fn propagate<M, const P: usize>(
        &mut self,
        model: &M,
        initial: &Gaussian<N>,
        inputs: &[SVector<f64, U>],
    ) -> Result<(), EstimationError>
    where
        M: Model<N, U, P> + ?Sized,
    {
        self.len = 0;
        self.check_horizon(inputs.len(), "inputs.len()")?;
        for (stage, u) in inputs.iter().enumerate() {
            if let Some(value) = u.iter().copied().find(|v| !v.is_finite()) {
                return Err(EstimationError::NonFiniteInput { stage, value });
            }
        }
        self.run(model, initial, inputs.iter().copied())
    }

    fn check_horizon(&self, m: usize, field: &'static str) -> Result<(), EstimationError> {
        if m == 0 {
            return Err(EstimationError::ZeroHorizon { field });
        }
        if m > self.capacity {
            return Err(EstimationError::HorizonExceedsCapacity {
                requested: m,
                capacity: self.capacity,
            });
        }
        Ok(())
    }

    /// The recursion itself, over inputs already checked for length and finiteness.
    fn run<M, const P: usize>(
        &mut self,
        model: &M,
        initial: &Gaussian<N>,
        inputs: impl ExactSizeIterator<Item = SVector<f64, U>>,
    ) -> Result<(), EstimationError>
    where
        M: Model<N, U, P> + ?Sized,
    {
        if let Some(value) = initial.mean.iter().copied().find(|v| !v.is_finite()) {
            return Err(EstimationError::NonFiniteBelief {
                field: "initial.mean",
                value,
            });
        }
        if let Some(value) = initial.cov.iter().copied().find(|v| !v.is_finite()) {
            return Err(EstimationError::NonFiniteBelief {
                field: "initial.cov",
                value,
            });
        }
        let m = inputs.len();
        let w = model.process_cov();
        let c = MeasurementMap::new(model.measurement_matrix());
        let v = model.measurement_cov();
        let mut mean = initial.mean;
        let mut cov = initial.cov;
        self.means[0] = mean;
        self.covs[0] = cov;
        let pcl = self.mode == Propagation::PartiallyClosedLoop;
        // The mean recursion does not depend on the covariances. For a small model the
        // two recursions are interleaved, so that the processor overlaps them; for a
        // larger one (the robot, whose step dominates) all steps come first and then the
        // covariances, which the compiler optimises a little better as two loops (the
        // criterion measurement is in `docs/performance.md`).
        if N <= 4 {
            for (i, u) in inputs.enumerate() {
                let (mut next, a, b) = model.step_with_jacobians(&mean, &u);
                model.normalize(&mut next);
                self.a[i] = a;
                self.b[i] = b;
                cov = model.predicted_cov(&a, &cov, &w);
                if pcl {
                    cov = pcl_posterior(&cov, &c, &v)
                        .ok_or(EstimationError::SingularInnovation { stage: i + 1 })?;
                }
                mean = next;
                self.means[i + 1] = mean;
                self.covs[i + 1] = cov;
            }
        } else {
            for (i, u) in inputs.enumerate() {
                let (mut next, a, b) = model.step_with_jacobians(&mean, &u);
                model.normalize(&mut next);
                self.a[i] = a;
                self.b[i] = b;
                mean = next;
                self.means[i + 1] = mean;
            }
            for i in 0..m {
                cov = model.predicted_cov(&self.a[i], &cov, &w);
                if pcl {
                    cov = pcl_posterior(&cov, &c, &v)
                        .ok_or(EstimationError::SingularInnovation { stage: i + 1 })?;
                }
                self.covs[i + 1] = cov;
            }
        }
        self.len = m;
        Ok(())
    }

    /// The means μ̂_0..μ̂_m of the last propagation (m + 1 of them).
    pub fn means(&self) -> &[SVector<f64, N>] {
        &self.means[..self.stages()]
    }

    /// The covariances Σ_0..Σ_m of the last propagation (m + 1 of them): posterior to
    /// the anticipated measurement in PCL, prior (prediction only) in OL.
    pub fn covariances(&self) -> &[SMatrix<f64, N, N>] {
        &self.covs[..self.stages()]
    }

    /// The belief at stage `i` (0..=m).
    ///
    /// # Panics
    /// If `i` > [`horizon`](BeliefPropagator::horizon) (a programming error).
    pub fn belief(&self, i: usize) -> Gaussian<N> {
        assert!(i < self.stages(), "stage {i} beyond horizon {}", self.len);
        Gaussian {
            mean: self.means[i],
            cov: self.covs[i],
        }
    }

    /// The state Jacobians A_0..A_{m−1} (A_i at (μ̂_i, τ_i)).
    pub fn state_jacobians(&self) -> &[SMatrix<f64, N, N>] {
        &self.a[..self.len]
    }

    /// The input Jacobians B_0..B_{m−1} (B_i at (μ̂_i, τ_i)).
    pub fn input_jacobians(&self) -> &[SMatrix<f64, N, U>] {
        &self.b[..self.len]
    }

    fn stages(&self) -> usize {
        if self.len == 0 { 0 } else { self.len + 1 }
    }
}

impl<const N: usize> BeliefPropagator<N, 0> {
    /// Propagates an input-free model (a diver) over `stages` stages: the same as
    /// [`propagate`](BeliefPropagator::propagate) with `stages` empty inputs.
    ///
    /// # Errors
    /// As [`propagate`](BeliefPropagator::propagate).
    pub fn propagate_autonomous<M, const P: usize>(
        &mut self,
        model: &M,
        initial: &Gaussian<N>,
        stages: usize,
    ) -> Result<(), EstimationError>
    where
        M: Model<N, 0, P> + ?Sized,
    {
        self.len = 0;
        self.check_horizon(stages, "stages")?;
        self.run(
            model,
            initial,
            std::iter::repeat_n(SVector::<f64, 0>::zeros(), stages),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::{Ekf, FilterSettings};
    use crate::robot::RobotModel;
    use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};
    use thaus_core::testing::assert_close;

    fn s5_robot_belief() -> Gaussian<6> {
        let std = Vector6::new(0.1, 0.1, 0.05, 0.05, 0.05, 0.01);
        Gaussian {
            mean: Vector6::zeros(),
            cov: Matrix6::from_diagonal(&std.component_mul(&std)),
        }
    }

    pub(super) fn plan(m: usize) -> Vec<Vector3<f64>> {
        (0..m)
            .map(|i| {
                let t = i as f64;
                Vector3::new(
                    20.0 * (0.3 * t).cos(),
                    10.0 * (0.2 * t).sin(),
                    1.5 * (0.4 * t).sin(),
                )
            })
            .collect()
    }

    #[test]
    fn bad_horizons_and_inputs_are_typed_errors() {
        assert!(matches!(
            BeliefPropagator::<6, 3>::new(Propagation::OpenLoop, 0),
            Err(EstimationError::ZeroHorizon {
                field: "max_horizon"
            })
        ));
        let robot = RobotModel::reference();
        let b0 = s5_robot_belief();
        let mut p = BeliefPropagator::<6, 3>::new(Propagation::PartiallyClosedLoop, 5).unwrap();
        assert!(matches!(
            p.propagate(&robot, &b0, &[]),
            Err(EstimationError::ZeroHorizon {
                field: "inputs.len()"
            })
        ));
        assert_eq!(
            p.propagate(&robot, &b0, &plan(6)),
            Err(EstimationError::HorizonExceedsCapacity {
                requested: 6,
                capacity: 5
            })
        );
        let mut bad = plan(5);
        bad[3][1] = f64::NAN;
        assert!(matches!(
            p.propagate(&robot, &b0, &bad),
            Err(EstimationError::NonFiniteInput { stage: 3, .. })
        ));
        let mut nan_belief = b0;
        nan_belief.cov[(1, 1)] = f64::INFINITY;
        assert!(matches!(
            p.propagate(&robot, &nan_belief, &plan(5)),
            Err(EstimationError::NonFiniteBelief {
                field: "initial.cov",
                ..
            })
        ));
        assert_eq!(p.horizon(), 0);
        assert!(p.means().is_empty() && p.covariances().is_empty());
        // A successful call after failures works and a shorter one after a longer one
        // exposes only its own stages.
        p.propagate(&robot, &b0, &plan(5)).unwrap();
        assert_eq!(p.means().len(), 6);
        p.propagate(&robot, &b0, &plan(2)).unwrap();
        assert_eq!((p.means().len(), p.state_jacobians().len()), (3, 2));
    }

    /// OL propagation is the first-order prediction of eq. 31 with E5, and the filter's
    /// prediction is the same plus the model's second-order term (which the propagator
    /// leaves out, see the crate docs).
    #[test]
    fn open_loop_is_eq_31_and_the_filter_prediction_adds_the_second_order_term() {
        let robot = RobotModel::reference();
        let ekf = Ekf::new(robot, FilterSettings::default()).unwrap();
        let first = Ekf::new(robot.first_order(), FilterSettings::default()).unwrap();
        assert!(robot.is_second_order() && !first.model().is_second_order());
        let b0 = s5_robot_belief();
        let taus = plan(20);
        let mut ol = BeliefPropagator::<6, 3>::new(Propagation::OpenLoop, 20).unwrap();
        ol.propagate(&robot, &b0, &taus).unwrap();
        assert_eq!(ol.horizon(), 20);
        assert_eq!(ol.belief(0), b0);
        let mut sigma = b0.cov;
        for (i, tau) in taus.iter().enumerate() {
            let mean = ol.means()[i];
            let (_, a, bj) = robot.dynamics().step_with_jacobians(&mean, tau);
            assert_eq!(ol.state_jacobians()[i], a);
            assert_eq!(ol.input_jacobians()[i], bj);
            // E5 by hand: AΣAᵀ + W (not AΣ + ΣAᵀ + W).
            let expected = a * sigma * a.transpose() + robot.process_cov();
            let mut b = Gaussian { mean, cov: sigma };
            ekf.predict(&mut b, tau).unwrap();
            assert_eq!(ol.means()[i + 1], b.mean);
            let mut second = Matrix6::zeros();
            robot.add_second_order_cov(&mean, tau, &a, &sigma, &mut second);
            for ((e, g), f) in expected
                .iter()
                .zip(ol.covariances()[i + 1].iter())
                .zip((b.cov - second).iter())
            {
                assert_close(*e, *g, 1e-12, 1e-15);
                assert_close(*e, *f, 1e-12, 1e-15);
            }
            assert!(second.norm() > 1e-6, "the filter adds nothing at stage {i}");
            // Made first order, the filter's prediction is the propagator's.
            let mut c = Gaussian { mean, cov: sigma };
            first.predict(&mut c, tau).unwrap();
            assert_eq!(c.cov, ol.covariances()[i + 1]);
            sigma = ol.covariances()[i + 1];
        }
    }

    #[test]
    fn partially_closed_loop_matches_eq_33_with_the_mean_unchanged() {
        let robot = RobotModel::reference();
        let b0 = s5_robot_belief();
        let taus = plan(20);
        let mut ol = BeliefPropagator::<6, 3>::new(Propagation::OpenLoop, 20).unwrap();
        let mut pcl = BeliefPropagator::<6, 3>::new(Propagation::PartiallyClosedLoop, 20).unwrap();
        ol.propagate(&robot, &b0, &taus).unwrap();
        pcl.propagate(&robot, &b0, &taus).unwrap();
        assert_eq!(ol.means(), pcl.means());
        let c = robot.measurement_matrix();
        let v: Matrix3<f64> = robot.measurement_cov();
        let mut sigma = b0.cov;
        for i in 0..20 {
            let a = pcl.state_jacobians()[i];
            let prior = a * sigma * a.transpose() + robot.process_cov();
            // Eq. 33 in its printed form, with an explicit inverse.
            let k = prior * c.transpose() * (c * prior * c.transpose() + v).try_inverse().unwrap();
            sigma = (Matrix6::identity() - k * c) * prior;
            for (e, g) in sigma.iter().zip(pcl.covariances()[i + 1].iter()) {
                assert_close(*e, *g, 1e-9, 1e-14);
            }
        }
    }

    /// The first-order filter, fed the most likely measurement y = Cμ̂ at every stage,
    /// is the PCL propagator (eq. 33 through the filter's Joseph update): what a planner
    /// may use to re-check its beliefs independently.
    #[test]
    fn first_order_filter_with_most_likely_measurements_is_pcl_propagation() {
        let robot = RobotModel::reference();
        let ekf = Ekf::new(
            robot.first_order(),
            FilterSettings {
                gate_probability: None,
            },
        )
        .unwrap();
        let b0 = s5_robot_belief();
        let taus = plan(20);
        let mut pcl = BeliefPropagator::<6, 3>::new(Propagation::PartiallyClosedLoop, 20).unwrap();
        pcl.propagate(&robot, &b0, &taus).unwrap();
        let mut b = b0;
        for (i, tau) in taus.iter().enumerate() {
            ekf.predict(&mut b, tau).unwrap();
            let y = robot.measurement_matrix() * b.mean;
            assert!(ekf.update(&mut b, &y).is_accepted());
            assert_eq!(b.mean, pcl.means()[i + 1]);
            assert!(
                (b.cov - pcl.covariances()[i + 1]).amax() < 1e-12,
                "stage {}",
                i + 1
            );
        }
    }

    #[test]
    fn set_mode_switches_propagation() {
        let robot = RobotModel::reference();
        let b0 = s5_robot_belief();
        let mut p = BeliefPropagator::<6, 3>::new(Propagation::OpenLoop, 4).unwrap();
        p.propagate(&robot, &b0, &plan(4)).unwrap();
        let ol = p.covariances()[4];
        p.set_mode(Propagation::PartiallyClosedLoop);
        assert_eq!(p.mode(), Propagation::PartiallyClosedLoop);
        p.propagate(&robot, &b0, &plan(4)).unwrap();
        assert!(p.covariances()[4][(0, 0)] < ol[(0, 0)]);
        assert_eq!(p.capacity(), 4);
    }
}

#[cfg(test)]
mod generic_path_tests {
    //! The structured products (the robot's and the constant-velocity diver's
    //! `predicted_cov`, the leading-block measurement map) against the generic path.
    use super::tests::plan;
    use super::*;
    use crate::filter::{Ekf, FilterSettings};
    use crate::model::LinearModel;
    use crate::robot::RobotModel;
    use nalgebra::{Matrix2, Matrix2x4, Matrix3, Matrix3x6, Matrix4, Matrix6, Matrix6x3};
    use nalgebra::{Vector3, Vector4, Vector6};
    use thaus_core::testing::assert_close;
    use thaus_diver::{ConstantVelocity, DiverModel};

    /// The robot with every default of [`Model`] but the second-order term: the dense
    /// AΣAᵀ + W.
    struct Dense(RobotModel);

    impl Model<6, 3, 3> for Dense {
        fn step(&self, x: &Vector6<f64>, u: &Vector3<f64>) -> Vector6<f64> {
            self.0.step(x, u)
        }
        fn step_with_jacobians(
            &self,
            x: &Vector6<f64>,
            u: &Vector3<f64>,
        ) -> (Vector6<f64>, Matrix6<f64>, Matrix6x3<f64>) {
            self.0.step_with_jacobians(x, u)
        }
        fn process_cov(&self) -> Matrix6<f64> {
            self.0.process_cov()
        }
        fn add_second_order_cov(
            &self,
            x: &Vector6<f64>,
            u: &Vector3<f64>,
            a: &Matrix6<f64>,
            cov: &Matrix6<f64>,
            cov_next: &mut Matrix6<f64>,
        ) {
            self.0.add_second_order_cov(x, u, a, cov, cov_next);
        }
        fn measurement_matrix(&self) -> Matrix3x6<f64> {
            self.0.measurement_matrix()
        }
        fn measurement_cov(&self) -> Matrix3<f64> {
            self.0.measurement_cov()
        }
        fn innovation(&self, y: &Vector3<f64>, y_hat: &Vector3<f64>) -> Vector3<f64> {
            self.0.innovation(y, y_hat)
        }
        fn difference(&self, a: &Vector6<f64>, b: &Vector6<f64>) -> Vector6<f64> {
            self.0.difference(a, b)
        }
        fn normalize(&self, x: &mut Vector6<f64>) {
            self.0.normalize(x);
        }
    }

    /// Entry by entry within 10⁻¹² of the largest entry.
    fn assert_matrices_close<const N: usize>(want: &SMatrix<f64, N, N>, got: &SMatrix<f64, N, N>) {
        let scale = want.amax();
        for (w, g) in want.iter().zip(got.iter()) {
            assert_close(*w, *g, 1e-12, 1e-12 * scale);
        }
    }

    fn robot_belief() -> Gaussian<6> {
        // A full covariance, so that every block of the structured product matters.
        let l = Matrix6::from_fn(|i, j| {
            if j <= i {
                0.05 + 0.02 * ((i * 7 + j * 3) % 5) as f64
            } else {
                0.0
            }
        });
        Gaussian {
            mean: Vector6::new(0.3, -0.2, 2.9, 0.4, -0.2, 0.3),
            cov: l * l.transpose(),
        }
    }

    #[test]
    fn robot_structured_product_agrees_with_the_dense_one() {
        let robot = RobotModel::reference();
        let b0 = robot_belief();
        let (_, a, _) = robot.step_with_jacobians(&b0.mean, &plan(1)[0]);
        let w = robot.process_cov();
        let got = robot.predicted_cov(&a, &b0.cov, &w);
        assert_eq!(got, got.transpose());
        assert_matrices_close(&(a * b0.cov * a.transpose() + w), &got);
        // Bit for bit the dense product (the same sums in the same order).
        assert_eq!(crate::kernels::congruence(&a, &b0.cov, &w), got);
        for mode in [Propagation::OpenLoop, Propagation::PartiallyClosedLoop] {
            let mut fast = BeliefPropagator::<6, 3>::new(mode, 20).unwrap();
            let mut slow = BeliefPropagator::<6, 3>::new(mode, 20).unwrap();
            fast.propagate(&robot, &b0, &plan(20)).unwrap();
            slow.propagate(&Dense(robot), &b0, &plan(20)).unwrap();
            assert_eq!(fast.means(), slow.means());
            for (s, f) in slow.covariances().iter().zip(fast.covariances()) {
                assert_matrices_close(s, f);
            }
        }
        // The filter's prediction takes the same path.
        let fast = Ekf::new(robot, FilterSettings::default()).unwrap();
        let slow = Ekf::new(Dense(robot), FilterSettings::default()).unwrap();
        let (mut bf, mut bs) = (b0, b0);
        for tau in plan(20) {
            let y = Vector3::new(bf.mean[0] + 0.05, bf.mean[1] - 0.03, bf.mean[2] + 0.01);
            assert!(fast.step(&mut bf, &tau, Some(&y)).unwrap().is_accepted());
            assert!(slow.step(&mut bs, &tau, Some(&y)).unwrap().is_accepted());
            assert_matrices_close(&bs.cov, &bf.cov);
        }
    }

    #[test]
    fn constant_velocity_blockwise_product_and_update_agree_with_the_generic_path() {
        let diver = ConstantVelocity::reference(0.25).unwrap();
        let l = Matrix4::new(
            0.1, 0.0, 0.0, 0.0, //
            0.03, 0.12, 0.0, 0.0, //
            -0.02, 0.01, 0.05, 0.0, //
            0.01, -0.03, 0.02, 0.06,
        );
        let d0 = Gaussian {
            mean: Vector4::new(2.0, -1.5, 0.25, 0.1),
            cov: l * l.transpose(),
        };
        let a = diver.jacobian(&d0.mean);
        let w = DiverModel::process_cov(&diver);
        let got = Model::<4, 0, 2>::predicted_cov(&diver, &a, &d0.cov, &w);
        assert_eq!(got, got.transpose());
        assert_matrices_close(&(a * d0.cov * a.transpose() + w), &got);
        // Bit for bit the dense product (the same sums in the same order).
        assert_eq!(crate::kernels::congruence(&a, &d0.cov, &w), got);
        // Any other Jacobian takes the dense product.
        let mut other = a;
        other[(2, 0)] = 0.1;
        assert_matrices_close(
            &(other * d0.cov * other.transpose() + w),
            &Model::<4, 0, 2>::predicted_cov(&diver, &other, &d0.cov, &w),
        );
        // The fully generic path: a linear model with the dense product and a C that
        // is not a selection, C' = TC_D with V' = TV_DTᵀ — the same measurement, so the
        // same PCL covariances.
        let t = Matrix2::new(1.0, 0.5, -0.3, 2.0);
        let generic = LinearModel::new(
            a,
            SMatrix::<f64, 4, 0>::zeros(),
            w,
            t * Matrix2x4::identity(),
            t * DiverModel::measurement_cov(&diver) * t.transpose(),
        )
        .unwrap();
        for mode in [Propagation::OpenLoop, Propagation::PartiallyClosedLoop] {
            let mut fast = BeliefPropagator::<4, 0>::new(mode, 20).unwrap();
            let mut slow = BeliefPropagator::<4, 0>::new(mode, 20).unwrap();
            fast.propagate_autonomous(&diver, &d0, 20).unwrap();
            slow.propagate_autonomous(&generic, &d0, 20).unwrap();
            for (s, f) in slow.means().iter().zip(fast.means()) {
                assert_close(s[0], f[0], 1e-12, 1e-12);
                assert_close(s[1], f[1], 1e-12, 1e-12);
            }
            for (s, f) in slow.covariances().iter().zip(fast.covariances()) {
                assert_matrices_close(s, f);
            }
        }
    }
}
