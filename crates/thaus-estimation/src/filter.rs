//! The Kalman filter / EKF: prediction (eq. 31 with erratum E5) and the Joseph-form
//! measurement update with a χ² innovation gate.

use std::marker::PhantomData;

use nalgebra::SVector;
use statrs::distribution::{ChiSquared, ContinuousCDF};
use thaus_core::{Gaussian, InputError, validate};

use crate::error::EstimationError;
use crate::kernels::{InnovationFactor, joseph};
use crate::measurement::MeasurementMap;
use crate::model::{Model, validate_model};

/// Settings of [`Ekf`]. Build with [`Default`] and change fields; [`Ekf::new`] calls
/// [`validate`](FilterSettings::validate).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilterSettings {
    /// Probability of the χ² innovation gate: a measurement whose normalised innovation
    /// squared NIS = νᵀS⁻¹ν exceeds the `gate_probability` quantile of χ²_P is rejected.
    /// Must lie in (0, 1). `None` switches the gate off (only non-finite measurements
    /// are then rejected). Default `Some(0.9999)`: a consistent filter rejects one
    /// good measurement in ten thousand, while a 5σ outlier on one axis
    /// (NIS ≥ 25 > χ²₃(0.9999) ≈ 21.1) is refused.
    pub gate_probability: Option<f64>,
}

impl Default for FilterSettings {
    fn default() -> Self {
        Self {
            gate_probability: Some(0.9999),
        }
    }
}

impl FilterSettings {
    /// Checks the settings.
    ///
    /// # Errors
    /// [`EstimationError::Input`] naming `gate_probability` if it is not in (0, 1).
    pub fn validate(&self) -> Result<(), EstimationError> {
        if let Some(p) = self.gate_probability {
            validate::open_interval("gate_probability", p, 0.0, 1.0)?;
        }
        Ok(())
    }
}

/// Why a measurement was not absorbed.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum RejectReason {
    /// The measurement has a NaN or infinite entry.
    NonFinite,
    /// The measurement failed the χ² innovation gate.
    Gate {
        /// Its normalised innovation squared νᵀS⁻¹ν.
        nis: f64,
        /// The gate, the `gate_probability` quantile of χ²_P.
        threshold: f64,
    },
    /// The innovation covariance S = CΣCᵀ + V is not numerically positive definite
    /// (only possible when the belief itself has blown up or is not finite).
    SingularInnovation,
}

/// What a measurement update did. The filter never absorbs a measurement silently: the
/// caller learns whether it was used, refused (and why), or absent.
#[derive(Debug, Clone, Copy, PartialEq)]
#[must_use]
pub enum UpdateOutcome {
    /// The measurement was absorbed; its normalised innovation squared νᵀS⁻¹ν (for
    /// consistency monitoring) is given.
    Accepted {
        /// νᵀS⁻¹ν, χ²_P distributed for a consistent filter.
        nis: f64,
    },
    /// The measurement was refused and the belief left bit-for-bit as it was.
    Rejected(RejectReason),
    /// There was no measurement this step (a dropout): prediction only.
    NoMeasurement,
}

impl UpdateOutcome {
    /// Whether the measurement was absorbed.
    pub fn is_accepted(&self) -> bool {
        matches!(self, Self::Accepted { .. })
    }
}

/// The (extended) Kalman filter on a [`Model`] with `N` states, `U` inputs and `P`
/// measurements. On a [`LinearModel`](crate::LinearModel) it is the linear Kalman
/// filter ([`KalmanFilter`]).
///
/// The filter holds the model and the gate threshold (the χ² quantile is computed once,
/// in [`new`](Ekf::new)); beliefs are [`Gaussian`]s owned by the caller and changed in
/// place. Nothing allocates after construction.
#[derive(Debug, Clone)]
pub struct Ekf<M, const N: usize, const U: usize, const P: usize> {
    model: M,
    settings: FilterSettings,
    gate_threshold: f64,
    _dims: PhantomData<([(); N], [(); U], [(); P])>,
}

/// The linear Kalman filter: the EKF on a linear model.
pub type KalmanFilter<const N: usize, const U: usize, const P: usize> =
    Ekf<crate::model::LinearModel<N, U, P>, N, U, P>;

impl<M, const N: usize, const U: usize, const P: usize> Ekf<M, N, U, P>
where
    M: Model<N, U, P>,
{
    /// A filter for `model` with `settings`.
    ///
    /// # Errors
    /// [`EstimationError::Input`] if the settings are invalid or the model's W is not
    /// symmetric positive semi-definite, its V not symmetric positive definite, or its C
    /// not finite.
    pub fn new(model: M, settings: FilterSettings) -> Result<Self, EstimationError> {
        settings.validate()?;
        validate_model(&model)?;
        let gate_threshold = match settings.gate_probability {
            None => f64::INFINITY,
            Some(p) => chi_squared_quantile(P, p)?,
        };
        Ok(Self {
            model,
            settings,
            gate_threshold,
            _dims: PhantomData,
        })
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The settings.
    pub fn settings(&self) -> &FilterSettings {
        &self.settings
    }

    /// The NIS above which a measurement is gated out (∞ with the gate off).
    pub fn gate_threshold(&self) -> f64 {
        self.gate_threshold
    }

    /// The prediction step (eq. 31 with erratum E5):
    /// μ̂ ← f_d(μ̂, τ), Σ ← AΣAᵀ + W, A = ∂f_d/∂x at (μ̂, τ).
    ///
    /// # Errors
    /// [`EstimationError::NonFiniteInput`] if τ has a NaN or infinite entry; the belief
    /// is then left unchanged.
    pub fn predict(
        &self,
        belief: &mut Gaussian<N>,
        u: &SVector<f64, U>,
    ) -> Result<(), EstimationError> {
        if let Some(value) = u.iter().copied().find(|v| !v.is_finite()) {
            return Err(EstimationError::NonFiniteInput { stage: 0, value });
        }
        predict_in_place(&self.model, belief, u);
        Ok(())
    }

    /// The measurement update in Joseph form:
    ///
    /// ν = y ⊖ Cμ̂, S = CΣCᵀ + V, K = ΣCᵀS⁻¹ (Cholesky solve),
    /// μ̂ ← μ̂ + Kν, Σ ← (I − KC)Σ(I − KC)ᵀ + KVKᵀ (then symmetrised),
    ///
    /// where ⊖ is [`Model::innovation`] (the robot wraps yaw) and the updated mean is
    /// [normalised](Model::normalize). A measurement with a non-finite entry, or whose
    /// NIS = νᵀS⁻¹ν exceeds [`gate_threshold`](Ekf::gate_threshold), is rejected and
    /// the belief is left bit-for-bit unchanged.
    pub fn update(&self, belief: &mut Gaussian<N>, y: &SVector<f64, P>) -> UpdateOutcome {
        if y.iter().any(|v| !v.is_finite()) {
            return UpdateOutcome::Rejected(RejectReason::NonFinite);
        }
        let c = MeasurementMap::new(self.model.measurement_matrix());
        let v = self.model.measurement_cov();
        let nu = self.model.innovation(y, &c.left(&belief.mean));
        let Some(f) = InnovationFactor::new(&belief.cov, &c, &v) else {
            return UpdateOutcome::Rejected(RejectReason::SingularInnovation);
        };
        // z = L⁻¹ν, so NIS = νᵀS⁻¹ν = zᵀz without forming S⁻¹.
        let z = f.whiten(nu);
        let nis = z.norm_squared();
        if !nis.is_finite() {
            return UpdateOutcome::Rejected(RejectReason::SingularInnovation);
        }
        if nis > self.gate_threshold {
            return UpdateOutcome::Rejected(RejectReason::Gate {
                nis,
                threshold: self.gate_threshold,
            });
        }
        let k = f.gain();
        let mut mean = belief.mean + k * nu;
        self.model.normalize(&mut mean);
        belief.mean = mean;
        belief.cov = joseph(&belief.cov, &f.cs, &k, &c, &v);
        UpdateOutcome::Accepted { nis }
    }

    /// One filter cycle: [`predict`](Ekf::predict) with τ, then
    /// [`update`](Ekf::update) with `y` if there is one. With `y = None` (a dropout)
    /// this is prediction only and returns [`UpdateOutcome::NoMeasurement`]; a rejected
    /// measurement leaves the belief at the prediction.
    ///
    /// # Errors
    /// [`EstimationError::NonFiniteInput`] if τ is not finite; the belief is then left
    /// unchanged and `y` is not looked at.
    pub fn step(
        &self,
        belief: &mut Gaussian<N>,
        u: &SVector<f64, U>,
        y: Option<&SVector<f64, P>>,
    ) -> Result<UpdateOutcome, EstimationError> {
        self.predict(belief, u)?;
        Ok(match y {
            Some(y) => self.update(belief, y),
            None => UpdateOutcome::NoMeasurement,
        })
    }

    /// The normalised estimation error squared eᵀΣ⁻¹e, e = x ⊖ μ̂ (with
    /// [`Model::difference`], so the robot's yaw error is wrapped); `None` if Σ is not
    /// positive definite. χ²_N distributed for a consistent filter.
    pub fn nees(&self, belief: &Gaussian<N>, truth: &SVector<f64, N>) -> Option<f64> {
        let e = self.model.difference(truth, &belief.mean);
        let chol = belief.cov.cholesky()?;
        Some(e.dot(&chol.solve(&e)))
    }
}

/// The `p` quantile of χ² with `dof` degrees of freedom (statrs).
pub(crate) fn chi_squared_quantile(dof: usize, p: f64) -> Result<f64, EstimationError> {
    let dist = ChiSquared::new(dof as f64).map_err(|e| InputError::Invalid {
        field: "measurement dimension".to_owned(),
        value: dof.to_string(),
        reason: e.to_string(),
    })?;
    Ok(dist.inverse_cdf(p))
}

/// The prediction of eq. 31 with E5, in place, with no checks.
#[inline]
pub(crate) fn predict_in_place<M, const N: usize, const U: usize, const P: usize>(
    model: &M,
    belief: &mut Gaussian<N>,
    u: &SVector<f64, U>,
) where
    M: Model<N, U, P> + ?Sized,
{
    let (mut next, a) = model.step_with_jacobian(&belief.mean, u);
    model.normalize(&mut next);
    let mut cov = model.predicted_cov(&a, &belief.cov, &model.process_cov());
    model.add_second_order_cov(&belief.mean, u, &a, &belief.cov, &mut cov);
    belief.mean = next;
    belief.cov = cov;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::LinearModel;
    use nalgebra::{Matrix2, Matrix2x4, Matrix4, SMatrix, Vector2, Vector4};
    use thaus_core::testing::assert_close;

    /// A constant-velocity target with position measurements (paper eqs. 24–25).
    fn cv_model(dt: f64) -> LinearModel<4, 0, 2> {
        let mut a = Matrix4::identity();
        a[(0, 2)] = dt;
        a[(1, 3)] = dt;
        let mut w = Matrix4::zeros();
        w[(2, 2)] = 0.01;
        w[(3, 3)] = 0.01;
        let mut c = Matrix2x4::zeros();
        c[(0, 0)] = 1.0;
        c[(1, 1)] = 1.0;
        LinearModel::new(
            a,
            SMatrix::zeros(),
            w,
            c,
            Matrix2::from_diagonal_element(0.01),
        )
        .unwrap()
    }

    fn belief() -> Gaussian<4> {
        Gaussian {
            mean: Vector4::new(2.0, -1.5, 0.25, 0.0),
            cov: Matrix4::from_diagonal(&Vector4::new(0.01, 0.01, 0.0025, 0.0025)),
        }
    }

    #[test]
    fn settings_validate_gate_probability() {
        assert!(FilterSettings::default().validate().is_ok());
        assert!(
            FilterSettings {
                gate_probability: None
            }
            .validate()
            .is_ok()
        );
        for p in [0.0, 1.0, -0.1, 1.5, f64::NAN] {
            let s = FilterSettings {
                gate_probability: Some(p),
            };
            assert!(
                matches!(s.validate(), Err(EstimationError::Input(_))),
                "gate probability {p} accepted"
            );
            assert!(Ekf::new(cv_model(0.25), s).is_err());
        }
    }

    #[test]
    fn gate_threshold_is_the_chi_squared_quantile() {
        let f = Ekf::new(
            cv_model(0.25),
            FilterSettings {
                gate_probability: Some(0.95),
            },
        )
        .unwrap();
        // χ²₂ has the closed-form quantile −2 ln(1 − p).
        assert_close(-2.0 * (0.05f64).ln(), f.gate_threshold(), 1e-8, 0.0);
        let off = Ekf::new(
            cv_model(0.25),
            FilterSettings {
                gate_probability: None,
            },
        )
        .unwrap();
        assert_eq!(off.gate_threshold(), f64::INFINITY);
    }

    #[test]
    fn rejected_measurements_leave_the_belief_bit_for_bit_unchanged() {
        let f = Ekf::new(cv_model(0.25), FilterSettings::default()).unwrap();
        let mut b = belief();
        let before = b;
        let nan = Vector2::new(f64::NAN, 0.0);
        assert_eq!(
            f.update(&mut b, &nan),
            UpdateOutcome::Rejected(RejectReason::NonFinite)
        );
        assert_eq!(b, before);
        let inf = Vector2::new(2.0, f64::INFINITY);
        assert_eq!(
            f.update(&mut b, &inf),
            UpdateOutcome::Rejected(RejectReason::NonFinite)
        );
        assert_eq!(b, before);
        // 100 m away with σ ≈ 0.14 m: far outside any gate.
        let outlier = Vector2::new(102.0, -1.5);
        match f.update(&mut b, &outlier) {
            UpdateOutcome::Rejected(RejectReason::Gate { nis, threshold }) => {
                assert!(nis > threshold);
                assert_eq!(threshold, f.gate_threshold());
            }
            other => panic!("outlier not gated: {other:?}"),
        }
        assert!(
            b.mean
                .iter()
                .zip(before.mean.iter())
                .all(|(x, y)| x.to_bits() == y.to_bits())
        );
        assert!(
            b.cov
                .iter()
                .zip(before.cov.iter())
                .all(|(x, y)| x.to_bits() == y.to_bits())
        );
        // The same outlier with the gate off is absorbed: the gate did the refusing.
        let off = Ekf::new(
            cv_model(0.25),
            FilterSettings {
                gate_probability: None,
            },
        )
        .unwrap();
        assert!(off.update(&mut b, &outlier).is_accepted());
        assert!(b != before);
    }

    #[test]
    fn dropout_is_prediction_only() {
        let f = Ekf::new(cv_model(0.25), FilterSettings::default()).unwrap();
        let mut with_step = belief();
        let out = f.step(&mut with_step, &SVector::zeros(), None).unwrap();
        assert_eq!(out, UpdateOutcome::NoMeasurement);
        let mut predicted = belief();
        f.predict(&mut predicted, &SVector::zeros()).unwrap();
        assert_eq!(with_step, predicted);
        assert_close(2.0 + 0.25 * 0.25, predicted.mean[0], 1e-15, 0.0);
        // Σ_xx grows by dt²σ_u² (from the velocity) and by nothing else.
        assert_close(0.01 + 0.0625 * 0.0025, predicted.cov[(0, 0)], 1e-12, 0.0);
    }

    #[test]
    fn rejected_measurement_in_step_keeps_the_prediction() {
        let f = Ekf::new(cv_model(0.25), FilterSettings::default()).unwrap();
        let mut b = belief();
        let out = f
            .step(
                &mut b,
                &SVector::zeros(),
                Some(&Vector2::new(f64::NAN, 1.0)),
            )
            .unwrap();
        assert_eq!(out, UpdateOutcome::Rejected(RejectReason::NonFinite));
        let mut predicted = belief();
        f.predict(&mut predicted, &SVector::zeros()).unwrap();
        assert_eq!(b, predicted);
    }

    #[test]
    fn non_finite_input_is_an_error_and_changes_nothing() {
        let a = Matrix2::new(1.0, 0.1, 0.0, 1.0);
        let m = LinearModel::new(
            a,
            SMatrix::<f64, 2, 1>::new(0.0, 1.0),
            Matrix2::identity() * 0.01,
            SMatrix::<f64, 1, 2>::new(1.0, 0.0),
            SMatrix::<f64, 1, 1>::new(0.1),
        )
        .unwrap();
        let f = Ekf::new(m, FilterSettings::default()).unwrap();
        let mut b = Gaussian {
            mean: Vector2::new(1.0, 0.0),
            cov: Matrix2::identity(),
        };
        let before = b;
        let err = f
            .step(&mut b, &SVector::<f64, 1>::new(f64::NAN), None)
            .unwrap_err();
        assert!(matches!(
            err,
            EstimationError::NonFiniteInput { stage: 0, .. }
        ));
        assert_eq!(b, before);
    }

    #[test]
    fn accepted_update_reports_nis_and_shrinks_the_covariance() {
        let f = Ekf::new(cv_model(0.25), FilterSettings::default()).unwrap();
        let mut b = belief();
        let y = Vector2::new(2.1, -1.5);
        // S = Σ_pp + V = 0.02 I, ν = (0.1, 0): NIS = 0.01/0.02.
        match f.update(&mut b, &y) {
            UpdateOutcome::Accepted { nis } => assert_close(0.5, nis, 1e-12, 0.0),
            other => panic!("{other:?}"),
        }
        // Equal prior and measurement variance: the posterior mean is halfway and the
        // position variance halves.
        assert_close(2.05, b.mean[0], 1e-12, 0.0);
        assert_close(0.005, b.cov[(0, 0)], 1e-12, 0.0);
        assert_close(0.0025, b.cov[(2, 2)], 1e-12, 0.0);
    }

    /// A hand-written model that skips `LinearModel::new`'s checks.
    #[derive(Debug)]
    struct Unchecked {
        w: Matrix4<f64>,
        v: Matrix2<f64>,
    }

    impl Model<4, 0, 2> for Unchecked {
        fn step(&self, x: &Vector4<f64>, _u: &SVector<f64, 0>) -> Vector4<f64> {
            *x
        }
        fn step_with_jacobians(
            &self,
            x: &Vector4<f64>,
            _u: &SVector<f64, 0>,
        ) -> (Vector4<f64>, Matrix4<f64>, SMatrix<f64, 4, 0>) {
            (*x, Matrix4::identity(), SMatrix::zeros())
        }
        fn process_cov(&self) -> Matrix4<f64> {
            self.w
        }
        fn measurement_matrix(&self) -> Matrix2x4<f64> {
            Matrix2x4::identity()
        }
        fn measurement_cov(&self) -> Matrix2<f64> {
            self.v
        }
    }

    #[test]
    fn a_model_with_bad_covariances_is_refused_by_the_filter() {
        let good = Unchecked {
            w: Matrix4::identity() * 0.01,
            v: Matrix2::identity() * 0.01,
        };
        assert!(Ekf::new(good, FilterSettings::default()).is_ok());
        let mut w = Matrix4::identity() * 0.01;
        w[(3, 3)] = -0.01;
        let err = Ekf::new(
            Unchecked {
                w,
                v: Matrix2::identity(),
            },
            FilterSettings::default(),
        )
        .unwrap_err();
        assert!(matches!(
            err,
            EstimationError::Input(InputError::NotPositive { ref field, .. }) if field == "process_cov"
        ));
        // V must be definite, not just semi-definite: S = CΣCᵀ + V must be invertible
        // even for a belief that is certain of its position.
        let v = Matrix2::new(0.01, 0.0, 0.0, 0.0);
        let err = Ekf::new(
            Unchecked {
                w: Matrix4::zeros(),
                v,
            },
            FilterSettings::default(),
        )
        .unwrap_err();
        assert!(matches!(
            err,
            EstimationError::Input(InputError::NotPositive { ref field, .. }) if field == "measurement_cov"
        ));
    }

    #[test]
    fn a_blown_up_belief_is_refused_not_absorbed() {
        let f = Ekf::new(cv_model(0.25), FilterSettings::default()).unwrap();
        let y = Vector2::new(2.0, -1.5);
        for bad in [f64::NAN, f64::INFINITY, -1.0] {
            let mut b = belief();
            b.cov[(0, 0)] = bad;
            let before = b;
            assert_eq!(
                f.update(&mut b, &y),
                UpdateOutcome::Rejected(RejectReason::SingularInnovation),
                "Σ_xx = {bad}"
            );
            assert!(
                b.cov
                    .iter()
                    .zip(before.cov.iter())
                    .all(|(x, y)| x.to_bits() == y.to_bits())
            );
        }
    }

    #[test]
    fn nees_of_a_unit_error() {
        let f = Ekf::new(cv_model(0.25), FilterSettings::default()).unwrap();
        let b = belief();
        let mut truth = b.mean;
        truth[0] += 0.1;
        truth[3] += 0.05;
        assert_close(2.0, f.nees(&b, &truth).unwrap(), 1e-12, 0.0);
        let singular = Gaussian {
            mean: b.mean,
            cov: Matrix4::zeros(),
        };
        assert!(f.nees(&singular, &truth).is_none());
    }
}
