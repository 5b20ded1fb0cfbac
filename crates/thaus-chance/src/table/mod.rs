//! The κ look-up table: its grid, its construction from the exact probability, its
//! text format, and the conservative, monotone run-time interpolation.
//!
//! See the crate documentation for the mathematics; in short, a node holds
//! r* = √κ(δ, ρ, a), the smallest Mahalanobis radius whose worst-bearing exact collision
//! probability is ≤ δ, for Σ_C normalised to diag(1, a²) and R to ρ = R/σ_max. The run
//! time interpolates v = y(r*) + margin, y(r) = √(1 + r²) − 1, trilinearly with weights
//! linear in (log₁₀ δ, ρ, 1/a).

mod build;
mod grid;
mod lookup;
mod text;

pub use build::{MARGIN_FACTOR, MARGIN_FLOOR};
pub use grid::{Axis, Grid, KappaTable, kappa_from_y, to_y};
pub use lookup::{Kappa, KappaLookup, KappaSource};
