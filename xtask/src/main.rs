//! Project automation for THAUS.
//!
//! * `cargo xtask repro` — regenerates every figure and table into `target/repro/`
//!   (SVG and PNG per figure, and `REPORT.md` with the measured numbers beside the
//!   paper's claims).
//! * `cargo xtask bench` — runs the criterion benchmarks and writes a machine-readable
//!   summary under `target/bench/`.
//! * `cargo xtask kappa-table [--check]` — regenerates the κ look-up table in `data/`
//!   from the exact collision probability; `--check` fails if the committed file differs.
//! * `cargo xtask chance-reference [--check]` — regenerates the independent reference values
//!   of the exact collision probability, `data/chance/reference.csv`.
//! * `cargo xtask layering` — checks that every crate depends only on lower layers.
//! * `cargo xtask test [--python-only] [-- PYTEST_ARGS]` — every test: the workspace's,
//!   then the Python package's (a virtual environment under `target/python/`, the
//!   extension built by maturin, pytest); see `test.rs`.
//!
//! The repository root is found from `CARGO_MANIFEST_DIR`, never from the current
//! directory, so every command works from anywhere in the tree.

mod bench;
mod chance_reference;
mod horizon;
mod kappa;
mod layering;
mod plot;
mod repro;
mod serve_bench;
mod test;

use std::path::PathBuf;

use anyhow::{Result, bail};

/// The repository root (the parent of `xtask/`).
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask lives one level below the repository root")
        .to_path_buf()
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some((cmd, rest)) = args.split_first() else {
        bail!(
            "usage: cargo xtask <repro|bench|kappa-table|chance-reference|layering|test> [options]"
        );
    };
    match cmd.as_str() {
        "repro" => repro::run(rest),
        "bench" => bench::run(rest),
        "kappa-table" => kappa::run(rest),
        "chance-reference" => chance_reference::run(rest),
        "layering" => layering::run(rest),
        "test" => test::run_tests(rest),
        other => {
            bail!(
                "unknown xtask command `{other}`; expected repro, bench, kappa-table, chance-reference, layering or test"
            )
        }
    }
}
