//! `thaus._thaus`: the native module of the Python package `thaus` (python/thaus/).
//!
//! A thin layer over the facade crate `thaus`: it converts NumPy arrays and Python
//! values into the library's types and back, and maps the library's errors onto Python
//! exceptions. It owns no algorithm (docs/ARCHITECTURE.md): scenario files are loaded by
//! `thaus::scenario`, plans solved by `thaus::rhc::Planner`, runs and campaigns by
//! `thaus::sim`, shards pooled by `thaus::sim::merge` — the functions the `thaus` CLI
//! calls, so that the package gives the CLI's numbers.
//!
//! * Bad arguments raise `TypeError` (not an array of numbers, not a known name type) or
//!   `ValueError` (a wrong shape, or a value the library refuses: the message names the
//!   argument or the file key and the value); an unreadable file raises `OSError`.
//! * Nothing panics across the boundary: every entry point runs under
//!   `errors::guard`, which turns a Rust panic into a `RuntimeError`.
//! * Long computations (runs, campaigns, plans) release the GIL.

mod arrays;
mod campaign;
mod chance;
mod errors;
mod estimation;
mod planning;
mod scenario;
mod sim;

use pyo3::prelude::*;

/// The module `thaus._thaus`.
#[pymodule]
fn _thaus(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<scenario::Scenario>()?;
    m.add_class::<planning::Problem>()?;
    m.add_class::<planning::Planner>()?;
    m.add_class::<planning::Plan>()?;
    m.add_class::<estimation::RobotEkf>()?;
    m.add_class::<estimation::DiverKf>()?;
    m.add_class::<campaign::CampaignResult>()?;
    m.add_function(wrap_pyfunction!(chance::kappa, m)?)?;
    m.add_function(wrap_pyfunction!(chance::collision_probability, m)?)?;
    m.add_function(wrap_pyfunction!(chance::tighten, m)?)?;
    m.add_function(wrap_pyfunction!(sim::run, m)?)?;
    m.add_function(wrap_pyfunction!(campaign::campaign, m)?)?;
    m.add_function(wrap_pyfunction!(campaign::campaign_merge, m)?)?;
    m.add_function(wrap_pyfunction!(campaign::campaign_from_state, m)?)?;
    m.add_function(wrap_pyfunction!(errors::panic_for_test, m)?)?;
    Ok(())
}
