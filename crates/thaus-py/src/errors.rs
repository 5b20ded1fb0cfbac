//! The library's errors as Python exceptions, and the panic guard.

use std::panic::{AssertUnwindSafe, catch_unwind};

use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use thaus::prelude::{InputError, ScenarioError};
use thaus::rhc::RhcError;
use thaus::sim::SimError;

/// Runs `f`, turning a Rust panic into a `RuntimeError` (PyO3's own `PanicException`
/// derives from `BaseException`, which `except Exception` does not catch).
pub fn guard<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => {
            let msg = payload
                .downcast_ref::<&str>()
                .map(|s| (*s).to_owned())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "(no message)".to_owned());
            Err(PyRuntimeError::new_err(format!(
                "internal error in thaus (a Rust panic, please report it): {msg}"
            )))
        }
    }
}

/// `ValueError(msg)`.
pub fn value_error(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}

/// An input error (it names the field and the value) as `ValueError`.
pub fn input(e: InputError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A scenario error: `FileNotFoundError`/`OSError` for a file that cannot be read,
/// `ValueError` for one that does not parse or validate (the message names the file,
/// the key and the value, as `thaus scenario check` prints it).
pub fn scenario(e: ScenarioError) -> PyErr {
    match &e {
        ScenarioError::Io { error, .. } if error.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(e.to_string())
        }
        ScenarioError::Io { .. } | ScenarioError::TooLarge { .. } => {
            PyOSError::new_err(e.to_string())
        }
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// A planner error: `ValueError` for a bad input (naming it) and for beliefs whose
/// propagation fails numerically (a belief too wide or degenerate to propagate),
/// `RuntimeError` for a solver that could not be set up.
pub fn rhc(e: RhcError) -> PyErr {
    match e {
        RhcError::Solver(_) => PyRuntimeError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// A simulator error: `ValueError` for bad configuration, `RuntimeError` for a run
/// that failed.
pub fn sim(e: SimError) -> PyErr {
    sim_in("", e)
}

/// [`sim`], the message prefixed by `file: ` unless `file` is empty.
pub fn sim_in(file: &str, e: SimError) -> PyErr {
    let msg = if file.is_empty() {
        e.to_string()
    } else {
        format!("{file}: {e}")
    };
    match e {
        SimError::NonFiniteCommand { .. } | SimError::Diverged { .. } => {
            PyRuntimeError::new_err(msg)
        }
        SimError::Rhc(RhcError::Solver(_)) => PyRuntimeError::new_err(msg),
        _ => PyValueError::new_err(msg),
    }
}

/// Any other library error, with `what` in front, as `ValueError`.
pub fn other(what: &str, e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(format!("{what}: {e}"))
}

/// Panics, for the test that a panic arrives as `RuntimeError` (not part of the API).
#[pyfunction]
#[pyo3(name = "_panic_for_test")]
pub fn panic_for_test() -> PyResult<()> {
    guard(|| panic!("a deliberate panic, for the test of the guard"))
}
