//! Belief propagation over a planning horizon: open loop (eqs. 30–31 with erratum E5)
//! and partially closed loop (eqs. 32–33).

use nalgebra::{SMatrix, SVector};
use thaus_core::Gaussian;

use crate::filter::{InnovationFactor, congruence};
use crate::model::MeasurementMap;
use crate::{EstimationError, Model};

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
        let c = MeasurementMap::of(model);
        let v = model.measurement_cov();
        let mut mean = initial.mean;
        let mut cov = initial.cov;
        self.means[0] = mean;
        self.covs[0] = cov;
        for (i, u) in inputs.enumerate() {
            let (mut next, a, b) = model.step_with_jacobians(&mean, &u);
            model.normalize(&mut next);
            self.a[i] = a;
            self.b[i] = b;
            cov = congruence(&a, &cov, &w);
            if self.mode == Propagation::PartiallyClosedLoop {
                let f = InnovationFactor::new(&cov, &c, &v)
                    .ok_or(EstimationError::SingularInnovation { stage: i + 1 })?;
                cov = f.posterior_cov(&cov);
            }
            mean = next;
            self.means[i + 1] = mean;
            self.covs[i + 1] = cov;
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
    use crate::{Ekf, FilterSettings, RobotModel};
    use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};
    use thaus_core::testing::assert_close;

    fn s5_robot_belief() -> Gaussian<6> {
        let std = Vector6::new(0.1, 0.1, 0.05, 0.05, 0.05, 0.01);
        Gaussian {
            mean: Vector6::zeros(),
            cov: Matrix6::from_diagonal(&std.component_mul(&std)),
        }
    }

    fn plan(m: usize) -> Vec<Vector3<f64>> {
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

    #[test]
    fn open_loop_is_repeated_filter_prediction_with_exact_jacobians() {
        let robot = RobotModel::reference();
        let ekf = Ekf::new(robot, FilterSettings::default()).unwrap();
        let b0 = s5_robot_belief();
        let taus = plan(20);
        let mut ol = BeliefPropagator::<6, 3>::new(Propagation::OpenLoop, 20).unwrap();
        ol.propagate(&robot, &b0, &taus).unwrap();
        assert_eq!(ol.horizon(), 20);
        let mut b = b0;
        assert_eq!(ol.belief(0), b0);
        for (i, tau) in taus.iter().enumerate() {
            let (_, a, bj) = robot.dynamics().step_with_jacobians(&b.mean, tau);
            assert_eq!(ol.state_jacobians()[i], a);
            assert_eq!(ol.input_jacobians()[i], bj);
            // E5 by hand: AΣAᵀ + W (not AΣ + ΣAᵀ + W).
            let expected = a * b.cov * a.transpose() + robot.process_cov();
            ekf.predict(&mut b, tau).unwrap();
            assert_eq!(ol.means()[i + 1], b.mean);
            for (e, g) in expected.iter().zip(ol.covariances()[i + 1].iter()) {
                assert_close(*e, *g, 1e-12, 1e-15);
            }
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
