//! NumPy arrays in and out.

use nalgebra::{SMatrix, SVector};
use numpy::ndarray::{ArrayD, IxDyn};
use numpy::{IntoPyArray, PyArrayDyn, PyReadonlyArrayDyn};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// `repr(obj)`, cut to 120 characters, for messages.
pub fn repr(obj: &Bound<'_, PyAny>) -> String {
    let r = obj
        .repr()
        .map(|r| r.to_string())
        .unwrap_or_else(|_| "<unrepresentable>".into());
    if r.chars().count() > 120 {
        let head: String = r.chars().take(117).collect();
        format!("{head}...")
    } else {
        r
    }
}

/// `obj` as a float64 array (anything `numpy.asarray` takes): its shape and its entries
/// in C (row-major) order. `TypeError` naming `name` and the value when it is not an
/// array of numbers.
pub fn floats(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<(Vec<usize>, Vec<f64>)> {
    let py = obj.py();
    let np = py.import("numpy")?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", "float64")?;
    let arr = np
        .call_method("asarray", (obj,), Some(&kwargs))
        .map_err(|e| {
            PyTypeError::new_err(format!(
                "{name} = {}: expected an array of numbers ({})",
                repr(obj),
                e.value(py)
            ))
        })?;
    let arr: PyReadonlyArrayDyn<'_, f64> = arr.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "{name} = {}: expected an array of numbers",
            repr(obj)
        ))
    })?;
    let view = arr.as_array();
    Ok((view.shape().to_vec(), view.iter().copied().collect()))
}

fn shape_text(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// `obj` as an array of exactly `shape`; `ValueError` naming `name` otherwise.
pub fn shaped(name: &str, obj: &Bound<'_, PyAny>, shape: &[usize]) -> PyResult<Vec<f64>> {
    let (s, v) = floats(name, obj)?;
    if s != shape {
        return Err(PyValueError::new_err(format!(
            "{name} = {}: expected shape {}, got {}",
            repr(obj),
            shape_text(shape),
            shape_text(&s)
        )));
    }
    Ok(v)
}

/// `obj` as a vector of length `N`.
pub fn vector<const N: usize>(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<SVector<f64, N>> {
    Ok(SVector::from_column_slice(&shaped(name, obj, &[N])?))
}

/// `obj` as an `N`×`N` matrix (NumPy's row-major entries).
pub fn matrix<const N: usize>(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<SMatrix<f64, N, N>> {
    Ok(SMatrix::from_row_slice(&shaped(name, obj, &[N, N])?))
}

/// A new float64 array of `shape` holding `data` in C order.
pub fn array<'py>(py: Python<'py>, shape: &[usize], data: Vec<f64>) -> Bound<'py, PyArrayDyn<f64>> {
    ArrayD::from_shape_vec(IxDyn(shape), data)
        .expect("the data has the shape's length")
        .into_pyarray(py)
}

/// The entries of a square matrix in row-major order.
pub fn row_major<const R: usize, const C: usize>(
    m: &SMatrix<f64, R, C>,
) -> impl Iterator<Item = f64> + '_ {
    (0..R).flat_map(move |r| (0..C).map(move |c| m[(r, c)]))
}

/// `obj` as an unsigned integer of type `T`: `TypeError` naming `name` and the value when
/// it is not an integer, `ValueError` when it is out of `T`'s range (Python's own
/// conversion would raise `OverflowError`).
pub fn uint<T: TryFrom<i128> + num_bound::Bounded>(
    name: &str,
    obj: &Bound<'_, PyAny>,
) -> PyResult<T> {
    let v: i128 = obj.extract().map_err(|_| {
        PyTypeError::new_err(format!("{name} = {}: expected an integer", repr(obj)))
    })?;
    T::try_from(v).map_err(|_| {
        PyValueError::new_err(format!(
            "{name} = {v}: must be an integer in [0, {}]",
            T::MAX_TEXT
        ))
    })
}

/// `uint` of an optional argument.
pub fn opt_uint<T: TryFrom<i128> + num_bound::Bounded>(
    name: &str,
    obj: Option<&Bound<'_, PyAny>>,
) -> PyResult<Option<T>> {
    match obj {
        None => Ok(None),
        Some(o) if o.is_none() => Ok(None),
        Some(o) => uint(name, o).map(Some),
    }
}

/// The largest value of an unsigned type, for messages.
pub mod num_bound {
    /// An unsigned integer type's maximum as text.
    pub trait Bounded {
        /// The maximum, in decimal.
        const MAX_TEXT: &'static str;
    }
    impl Bounded for u64 {
        const MAX_TEXT: &'static str = "18446744073709551615";
    }
    impl Bounded for usize {
        const MAX_TEXT: &'static str = "18446744073709551615";
    }
    impl Bounded for u32 {
        const MAX_TEXT: &'static str = "4294967295";
    }
}
