//! `thaus.RobotEkf` and `thaus.DiverKf`: the filters of `thaus-estimation` holding their
//! belief, on NumPy arrays.

use nalgebra::{Matrix2, SVector, Vector3};
use pyo3::prelude::*;
use thaus::diver::{ConstantVelocity, DiverNoise};
use thaus::dynamics::{CoupledModel, VehicleParams};
use thaus::estimation::{Ekf, FilterSettings, Model, RejectReason, RobotModel, UpdateOutcome};
use thaus::prelude::Gaussian;

use crate::arrays::{self, array, row_major};
use crate::errors::{self, guard};

/// The outcome's name and its NIS (for an accepted or gated measurement).
fn outcome(o: UpdateOutcome) -> (&'static str, Option<f64>) {
    match o {
        UpdateOutcome::Accepted { nis } => ("accepted", Some(nis)),
        UpdateOutcome::Rejected(RejectReason::Gate { nis, .. }) => ("gated", Some(nis)),
        UpdateOutcome::Rejected(RejectReason::NonFinite) => ("non_finite", None),
        UpdateOutcome::Rejected(_) => ("singular", None),
        UpdateOutcome::NoMeasurement => ("no_measurement", None),
    }
}

fn settings(gate_probability: Option<f64>) -> PyResult<FilterSettings> {
    let s = FilterSettings { gate_probability };
    s.validate()
        .map_err(|e| errors::other("gate_probability", e))?;
    Ok(s)
}

/// The robot's EKF on the coupled model (eq. 31 with E5 and the second-order term;
/// Joseph-form updates with a χ² gate), holding its belief over [x, y, psi, u, v, r].
///
/// ``RobotEkf(mean, cov, *, dt=0.25, measurement_cov=None, gate_probability=0.9999)``:
/// ``measurement_cov`` (3, 3) of the pose [x, y, psi] (default docs/spec.md §3);
/// ``gate_probability=None`` switches the gate off.
#[pyclass(module = "thaus._thaus")]
pub struct RobotEkf {
    filter: Ekf<RobotModel, 6, 3, 3>,
    belief: Gaussian<6>,
    nis: Option<f64>,
}

#[pymethods]
impl RobotEkf {
    #[new]
    #[pyo3(signature = (mean, cov, *, dt = 0.25, measurement_cov = None, gate_probability = Some(0.9999)))]
    fn new(
        mean: &Bound<'_, PyAny>,
        cov: &Bound<'_, PyAny>,
        dt: f64,
        measurement_cov: Option<&Bound<'_, PyAny>>,
        gate_probability: Option<f64>,
    ) -> PyResult<RobotEkf> {
        guard(|| {
            let m = arrays::vector::<6>("mean", mean)?;
            let c = arrays::matrix::<6>("cov", cov)?;
            let belief = Gaussian::new("belief", m, c).map_err(errors::input)?;
            let substeps = CoupledModel::reference().substeps();
            let dynamics = CoupledModel::new(VehicleParams::table_iv(), dt, substeps)
                .map_err(|e| errors::other("dt", e))?;
            let model = match measurement_cov {
                None => RobotModel::with_dynamics(dynamics),
                Some(v) => RobotModel::new(dynamics, arrays::matrix::<3>("measurement_cov", v)?)
                    .map_err(|e| errors::other("measurement_cov", e))?,
            };
            let filter = Ekf::new(model, settings(gate_probability)?)
                .map_err(|e| errors::other("filter", e))?;
            Ok(RobotEkf {
                filter,
                belief,
                nis: None,
            })
        })
    }

    /// Prediction with the body command ``u`` (3,) = [X, Y, N].
    fn predict(&mut self, u: &Bound<'_, PyAny>) -> PyResult<()> {
        guard(|| {
            let u: Vector3<f64> = arrays::vector("u", u)?;
            self.filter
                .predict(&mut self.belief, &u)
                .map_err(|e| errors::other("u", e))
        })
    }

    /// Update with a pose measurement ``y`` (3,) = [x, y, psi]. Returns ``"accepted"``,
    /// ``"gated"`` (refused by the χ² gate), ``"non_finite"`` or ``"singular"``; a refused
    /// measurement leaves the belief as it was. :attr:`nis` is then its NIS, if any.
    fn update(&mut self, y: &Bound<'_, PyAny>) -> PyResult<&'static str> {
        guard(|| {
            let (s, v) = arrays::floats("y", y)?;
            if s != [3] {
                return Err(errors::value_error(format!(
                    "y = {}: expected shape (3,)",
                    arrays::repr(y)
                )));
            }
            let (name, nis) = outcome(
                self.filter
                    .update(&mut self.belief, &Vector3::from_column_slice(&v)),
            );
            self.nis = nis;
            Ok(name)
        })
    }

    /// The belief mean (6,).
    #[getter]
    fn mean<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        array(py, &[6], self.belief.mean.iter().copied().collect()).into_any()
    }

    /// The belief covariance (6, 6).
    #[getter]
    fn cov<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        array(py, &[6, 6], row_major(&self.belief.cov).collect()).into_any()
    }

    /// The NIS of the last update (None before one, or for a non-finite measurement).
    #[getter]
    fn nis(&self) -> Option<f64> {
        self.nis
    }

    /// The χ² gate on the NIS (inf with the gate off).
    #[getter]
    fn gate_threshold(&self) -> f64 {
        self.filter.gate_threshold()
    }
}

/// The diver's Kalman filter, constant velocity (eqs. 24–25), holding its belief over
/// [x, y, vx, vy]; position measurements.
///
/// ``DiverKf(mean, cov, *, dt=0.25, w_d=None, v_d=None, gate_probability=None)``:
/// ``w_d`` (2, 2) the velocity disturbance per step at 0.25 s, scaled with dt, and
/// ``v_d`` (2, 2) the measurement noise (defaults docs/spec.md §3). Its matrices are
/// :attr:`F`, :attr:`Q`, :attr:`H`, :attr:`R`, as ``filterpy.kalman.KalmanFilter``
/// names them.
#[pyclass(module = "thaus._thaus")]
pub struct DiverKf {
    filter: Ekf<ConstantVelocity, 4, 0, 2>,
    belief: Gaussian<4>,
    nis: Option<f64>,
}

#[pymethods]
impl DiverKf {
    #[new]
    #[pyo3(signature = (mean, cov, *, dt = 0.25, w_d = None, v_d = None, gate_probability = None))]
    fn new(
        mean: &Bound<'_, PyAny>,
        cov: &Bound<'_, PyAny>,
        dt: f64,
        w_d: Option<&Bound<'_, PyAny>>,
        v_d: Option<&Bound<'_, PyAny>>,
        gate_probability: Option<f64>,
    ) -> PyResult<DiverKf> {
        guard(|| {
            let m = arrays::vector::<4>("mean", mean)?;
            let c = arrays::matrix::<4>("cov", cov)?;
            let belief = Gaussian::new("belief", m, c).map_err(errors::input)?;
            let d = DiverNoise::default();
            let noise = DiverNoise {
                w_d: match w_d {
                    Some(w) => arrays::matrix::<2>("w_d", w)?,
                    None => d.w_d,
                },
                v_d: match v_d {
                    Some(v) => arrays::matrix::<2>("v_d", v)?,
                    None => d.v_d,
                },
            };
            let model =
                ConstantVelocity::new(dt, &noise).map_err(|e| errors::other("DiverKf", e))?;
            let filter = Ekf::new(model, settings(gate_probability)?)
                .map_err(|e| errors::other("filter", e))?;
            Ok(DiverKf {
                filter,
                belief,
                nis: None,
            })
        })
    }

    /// Prediction over one step.
    fn predict(&mut self) -> PyResult<()> {
        guard(|| {
            self.filter
                .predict(&mut self.belief, &SVector::<f64, 0>::zeros())
                .map_err(|e| errors::other("predict", e))
        })
    }

    /// Update with a position measurement ``y`` (2,) = [x, y]; returns as
    /// :meth:`RobotEkf.update`.
    fn update(&mut self, y: &Bound<'_, PyAny>) -> PyResult<&'static str> {
        guard(|| {
            let y = arrays::vector::<2>("y", y)?;
            let (name, nis) = outcome(self.filter.update(&mut self.belief, &y));
            self.nis = nis;
            Ok(name)
        })
    }

    /// The belief mean (4,).
    #[getter]
    fn mean<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        array(py, &[4], self.belief.mean.iter().copied().collect()).into_any()
    }

    /// The belief covariance (4, 4).
    #[getter]
    fn cov<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        array(py, &[4, 4], row_major(&self.belief.cov).collect()).into_any()
    }

    /// The NIS of the last update.
    #[getter]
    fn nis(&self) -> Option<f64> {
        self.nis
    }

    /// The state transition matrix (4, 4).
    #[getter(F)]
    fn f<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let x = self.belief.mean;
        let (_, a, _) = self
            .filter
            .model()
            .step_with_jacobians(&x, &SVector::zeros());
        array(py, &[4, 4], row_major(&a).collect()).into_any()
    }

    /// The process covariance per step (4, 4).
    #[getter(Q)]
    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let w = Model::<4, 0, 2>::process_cov(self.filter.model());
        array(py, &[4, 4], row_major(&w).collect()).into_any()
    }

    /// The measurement matrix (2, 4).
    #[getter(H)]
    fn h<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let c = Model::<4, 0, 2>::measurement_matrix(self.filter.model());
        array(py, &[2, 4], row_major(&c).collect()).into_any()
    }

    /// The measurement covariance (2, 2).
    #[getter(R)]
    fn r<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let v: Matrix2<f64> = Model::<4, 0, 2>::measurement_cov(self.filter.model());
        array(py, &[2, 2], row_major(&v).collect()).into_any()
    }
}
