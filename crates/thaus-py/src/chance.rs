//! `thaus.chance`: κ, the exact collision probability and linear tightening, on flat
//! arrays (python/thaus/chance.py broadcasts the leading dimensions and reshapes).

use nalgebra::{Matrix2, SMatrix, SVector, Vector2};
use pyo3::prelude::*;
use thaus::chance::{self, KappaTable, LinearChance};

use crate::arrays::{self, array};
use crate::errors::{self, guard};

/// The number of rows of flat arguments, each of `len` entries per row; `ValueError`
/// when the lengths disagree.
fn rows(name: &str, v: &[f64], per_row: usize, n: usize) -> PyResult<()> {
    if v.len() != per_row * n {
        return Err(errors::value_error(format!(
            "{name}: expected {n} rows of {per_row}, got {} numbers",
            v.len()
        )));
    }
    Ok(())
}

fn cov2(v: &[f64], k: usize) -> Matrix2<f64> {
    Matrix2::from_row_slice(&v[4 * k..4 * k + 4])
}

/// The text of row `k` for messages (only when there is more than one).
fn at(n: usize, k: usize) -> String {
    if n == 1 {
        String::new()
    } else {
        format!("[{k}]")
    }
}

/// κ for each row: ``delta`` (n,), ``radius`` (n,), ``cov`` (n, 2, 2) flat; ``source``
/// ``"table"`` (the exact, conservative table), ``"small-object"`` or ``"exact"``.
#[pyfunction]
#[pyo3(name = "_kappa")]
pub fn kappa<'py>(
    py: Python<'py>,
    delta: &Bound<'py, PyAny>,
    radius: &Bound<'py, PyAny>,
    cov: &Bound<'py, PyAny>,
    source: &str,
) -> PyResult<Bound<'py, PyAny>> {
    guard(|| {
        let (_, delta) = arrays::floats("delta", delta)?;
        let (_, radius) = arrays::floats("radius", radius)?;
        let (_, cov) = arrays::floats("cov", cov)?;
        let n = delta.len();
        rows("radius", &radius, 1, n)?;
        rows("cov", &cov, 4, n)?;
        let table = match source {
            "table" => Some(KappaTable::builtin().map_err(|e| errors::other("kappa table", e))?),
            "small-object" | "exact" => None,
            other => {
                return Err(errors::value_error(format!(
                    "source = {other:?}: expected \"table\", \"small-object\" or \"exact\""
                )));
            }
        };
        let out = py.detach(|| {
            let mut out = Vec::with_capacity(n);
            for k in 0..n {
                let c = cov2(&cov, k);
                let r = match (table, source) {
                    (Some(t), _) => t.kappa(delta[k], radius[k], &c).map(|k| k.kappa),
                    (None, "small-object") => {
                        chance::small_object_kappa(delta[k], radius[k], &c).map(|k| k.kappa)
                    }
                    _ => chance::exact_kappa(delta[k], radius[k], &c),
                };
                out.push(r.map_err(|e| {
                    format!(
                        "kappa(delta{i} = {}, radius{i} = {}, cov{i} = [[{}, {}], [{}, {}]]): {e}",
                        delta[k],
                        radius[k],
                        c[(0, 0)],
                        c[(0, 1)],
                        c[(1, 0)],
                        c[(1, 1)],
                        i = at(n, k)
                    )
                })?);
            }
            Ok::<_, String>(out)
        });
        let out = out.map_err(errors::value_error)?;
        Ok(array(py, &[n], out).into_any())
    })
}

/// The exact P(‖d + e‖ ≤ R), e ~ 𝒩(0, Σ), for each row: ``offset`` (n, 2), ``radius``
/// (n,), ``cov`` (n, 2, 2) flat.
#[pyfunction]
#[pyo3(name = "_collision_probability")]
pub fn collision_probability<'py>(
    py: Python<'py>,
    offset: &Bound<'py, PyAny>,
    radius: &Bound<'py, PyAny>,
    cov: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    guard(|| {
        let (_, offset) = arrays::floats("offset", offset)?;
        let (_, radius) = arrays::floats("radius", radius)?;
        let (_, cov) = arrays::floats("cov", cov)?;
        let n = radius.len();
        rows("offset", &offset, 2, n)?;
        rows("cov", &cov, 4, n)?;
        let out = py.detach(|| {
            let mut out = Vec::with_capacity(n);
            for k in 0..n {
                let c = cov2(&cov, k);
                let d = Vector2::new(offset[2 * k], offset[2 * k + 1]);
                let p = chance::collision_probability(&d, radius[k], &c).map_err(|e| {
                    format!(
                        "collision_probability(offset{i} = [{}, {}], radius{i} = {}, cov{i} = \
                         [[{}, {}], [{}, {}]]): {e}",
                        d.x,
                        d.y,
                        radius[k],
                        c[(0, 0)],
                        c[(0, 1)],
                        c[(1, 0)],
                        c[(1, 1)],
                        i = at(n, k)
                    )
                })?;
                out.push(p);
            }
            Ok::<_, String>(out)
        });
        let out = out.map_err(errors::value_error)?;
        Ok(array(py, &[n], out).into_any())
    })
}

fn tighten_n<const N: usize>(
    z: &LinearChance,
    alpha: &[f64],
    cov: &[f64],
    chi: &[f64],
) -> PyResult<Vec<f64>> {
    let n = chi.len();
    (0..n)
        .map(|k| {
            let a = SVector::<f64, N>::from_column_slice(&alpha[N * k..N * (k + 1)]);
            let s = SMatrix::<f64, N, N>::from_row_slice(&cov[N * N * k..N * N * (k + 1)]);
            for (j, x) in a.iter().enumerate() {
                thaus::core::validate::finite(&format!("alpha{}[{j}]", at(n, k)), *x)
                    .map_err(errors::input)?;
            }
            thaus::core::validate::finite(&format!("chi{}", at(n, k)), chi[k])
                .map_err(errors::input)?;
            thaus::core::validate::psd(&format!("cov{}", at(n, k)), &s).map_err(errors::input)?;
            Ok(z.tightened_bound(&a, &s, chi[k]))
        })
        .collect()
}

/// The tightened bound χ − Φ⁻¹(β)·√(αᵀΣα) of a linear chance constraint (eq. 28) for
/// each row: ``alpha`` (n, k), ``chi`` (n,), ``cov`` (n, k, k) flat, k in 1..=6.
#[pyfunction]
#[pyo3(name = "_tighten")]
pub fn tighten<'py>(
    py: Python<'py>,
    alpha: &Bound<'py, PyAny>,
    chi: &Bound<'py, PyAny>,
    cov: &Bound<'py, PyAny>,
    beta: f64,
    dim: usize,
) -> PyResult<Bound<'py, PyAny>> {
    guard(|| {
        let (_, alpha) = arrays::floats("alpha", alpha)?;
        let (_, chi) = arrays::floats("chi", chi)?;
        let (_, cov) = arrays::floats("cov", cov)?;
        let n = chi.len();
        rows("alpha", &alpha, dim, n)?;
        rows("cov", &cov, dim * dim, n)?;
        let z = LinearChance::new(beta).map_err(|e| errors::value_error(e.to_string()))?;
        let out = match dim {
            1 => tighten_n::<1>(&z, &alpha, &cov, &chi)?,
            2 => tighten_n::<2>(&z, &alpha, &cov, &chi)?,
            3 => tighten_n::<3>(&z, &alpha, &cov, &chi)?,
            4 => tighten_n::<4>(&z, &alpha, &cov, &chi)?,
            5 => tighten_n::<5>(&z, &alpha, &cov, &chi)?,
            6 => tighten_n::<6>(&z, &alpha, &cov, &chi)?,
            _ => {
                return Err(errors::value_error(format!(
                    "alpha: rows of {dim} entries; expected 1 to 6"
                )));
            }
        };
        Ok(array(py, &[n], out).into_any())
    })
}
