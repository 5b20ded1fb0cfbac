//! `thaus kappa` and `thaus collision-probability` (filled by the chance-constraint issue).

use anyhow::{Result, bail};
use clap::Args;

/// Arguments of `thaus kappa`.
#[derive(Debug, Args)]
pub struct KappaArgs {
    /// Collision probability bound δ, in (0, 0.5).
    #[arg(long)]
    pub delta: f64,
    /// Combined radius R > 0 (m).
    #[arg(long)]
    pub radius: f64,
    /// Combined covariance as SXX,SXY,SYY.
    #[arg(long)]
    pub cov: String,
}

/// Arguments of `thaus collision-probability`.
#[derive(Debug, Args)]
pub struct CollisionArgs {
    /// Offset between the means as DX,DY (m).
    #[arg(long, allow_hyphen_values = true)]
    pub offset: String,
    /// Combined radius R > 0 (m).
    #[arg(long)]
    pub radius: f64,
    /// Combined covariance as SXX,SXY,SYY.
    #[arg(long)]
    pub cov: String,
}

pub fn kappa(_args: &KappaArgs) -> Result<()> {
    bail!("kappa is not built yet")
}

pub fn collision_probability(_args: &CollisionArgs) -> Result<()> {
    bail!("collision-probability is not built yet")
}
