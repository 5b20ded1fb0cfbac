//! `thaus.Scenario`: a validated scenario file.

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::PyTuple;
use thaus::scenario::{ClosedLoop, PlanningSpec};

use crate::arrays;
use crate::errors::{self, guard};

/// A validated scenario file (docs/spec.md §5): the same files, validation and messages
/// as ``thaus scenario check``.
///
/// Load one with :meth:`Scenario.load`; it pickles (as its text), so it can be sent to
/// worker processes.
#[pyclass(module = "thaus._thaus", frozen)]
pub struct Scenario {
    pub path: PathBuf,
    pub text: String,
    pub inner: thaus::scenario::Scenario,
}

/// SHA-256 of `bytes` as lower-case hex (the identity `thaus campaign merge` checks).
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

impl Scenario {
    /// Its `[planning]` section; `ValueError` naming the file when it has none.
    pub fn planning(&self) -> PyResult<&PlanningSpec> {
        self.inner.planning.as_ref().ok_or_else(|| {
            errors::value_error(format!("{}: no [planning] section", self.path.display()))
        })
    }

    /// Its closed loop; `ValueError` naming the file when it has no `[world]`.
    pub fn closed_loop(&self) -> PyResult<ClosedLoop> {
        self.inner
            .closed_loop()
            .map_err(|e| errors::value_error(format!("{}: {e}", self.path.display())))?
            .ok_or_else(|| {
                errors::value_error(format!(
                    "{}: not a closed-loop scenario (no [world] section)",
                    self.path.display()
                ))
            })
    }

    /// The file's SHA-256.
    pub fn sha256(&self) -> String {
        sha256_hex(self.text.as_bytes())
    }
}

/// `scenario` as a Scenario: a Scenario itself, or a path (str or os.PathLike) loaded.
pub fn from_arg(obj: &Bound<'_, PyAny>) -> PyResult<Py<Scenario>> {
    if let Ok(s) = obj.cast::<Scenario>() {
        return Ok(s.clone().unbind());
    }
    let path: PathBuf = obj.extract().map_err(|_| {
        pyo3::exceptions::PyTypeError::new_err(format!(
            "scenario = {}: expected a thaus.Scenario or a path",
            arrays::repr(obj)
        ))
    })?;
    Py::new(obj.py(), Scenario::load_path(path)?)
}

impl Scenario {
    fn load_path(path: PathBuf) -> PyResult<Scenario> {
        let inner = thaus::scenario::load(&path).map_err(errors::scenario)?;
        // The text as loaded (the loader read it whole and checked it is UTF-8).
        let text = std::fs::read_to_string(&path).map_err(|e| {
            pyo3::exceptions::PyOSError::new_err(format!("{}: {e}", path.display()))
        })?;
        Ok(Scenario { path, text, inner })
    }
}

#[pymethods]
impl Scenario {
    /// Loads and validates a scenario file.
    ///
    /// Raises FileNotFoundError or OSError when it cannot be read, ValueError naming the
    /// file, the key and the value when it does not parse or validate.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Scenario> {
        guard(|| Scenario::load_path(path))
    }

    /// Parses and validates scenario text; ``path`` is used in messages only.
    #[staticmethod]
    #[pyo3(signature = (text, path = "<string>".into()))]
    fn parse(text: String, path: PathBuf) -> PyResult<Scenario> {
        guard(|| {
            let inner = thaus::scenario::parse(&path, &text).map_err(errors::scenario)?;
            Ok(Scenario { path, text, inner })
        })
    }

    /// The scenario's name (e.g. ``"S5"``).
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// Its one-sentence description.
    #[getter]
    fn description(&self) -> String {
        self.inner.description.clone()
    }

    /// The file it was loaded from.
    #[getter]
    fn path(&self) -> PathBuf {
        self.path.clone()
    }

    /// The file's text.
    #[getter]
    fn text(&self) -> String {
        self.text.clone()
    }

    /// SHA-256 of the file's bytes, lower-case hex.
    #[getter(sha256)]
    fn sha256_py(&self) -> String {
        self.sha256()
    }

    /// Whether it has a ``[planning]`` section (for :class:`Planner`).
    #[getter]
    fn has_planning(&self) -> bool {
        self.inner.planning.is_some()
    }

    /// Whether it is a closed loop (``[world]``; for :func:`run` and :func:`campaign`).
    #[getter]
    fn has_world(&self) -> bool {
        self.inner.world.is_some()
    }

    /// The ``[[controllers]]`` names, in file order (empty without a closed loop).
    #[getter]
    fn controllers(&self) -> PyResult<Vec<String>> {
        guard(|| {
            if self.inner.world.is_none() {
                return Ok(Vec::new());
            }
            let cl = self.closed_loop()?;
            Ok(cl
                .controller_names()
                .iter()
                .map(|s| s.to_string())
                .collect())
        })
    }

    /// The ``[planning]`` beliefs: ``(robot_mean, robot_cov, divers)`` with
    /// ``divers = [(mean, cov, heading), ...]``, the arguments of :meth:`Planner.plan`
    /// that ``thaus plan`` solves from.
    fn planning_beliefs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        guard(|| {
            let (robot, divers) = self
                .planning()?
                .beliefs("planning")
                .map_err(errors::input)?;
            let rm = arrays::array(py, &[6], robot.mean.iter().copied().collect());
            let rc = arrays::array(py, &[6, 6], arrays::row_major(&robot.cov).collect());
            let mut ds = Vec::new();
            for d in &divers {
                let m = arrays::array(py, &[4], d.belief.mean.iter().copied().collect());
                let c = arrays::array(py, &[4, 4], arrays::row_major(&d.belief.cov).collect());
                ds.push((m, c, d.heading).into_pyobject(py)?.into_any());
            }
            (rm, rc, ds).into_pyobject(py)
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario({:?}, name={:?})",
            self.path.display().to_string(),
            self.inner.name
        )
    }

    /// Pickles as ``Scenario.parse(text, path)``.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let s = slf.get();
        let parse = py.get_type::<Scenario>().getattr("parse")?;
        (parse, (s.text.clone(), s.path.clone())).into_pyobject(py)
    }
}
