//! `cargo xtask kappa-table [--check]` (filled by the chance-constraint issue).

use anyhow::{Result, bail};

pub fn run(_args: &[String]) -> Result<()> {
    bail!("kappa-table is not built yet (issue: chance-constraint geometry)")
}
