//! Shared types of THAUS, the bottom layer every other crate builds on.
//!
//! * [`angle`] — the yaw convention of spec §1: ψ ∈ [−π, π), zero along +x, positive
//!   clockwise (from +x toward +y). [`angle::wrap`] maps any angle into that interval.
//! * [`Gaussian`] — a belief 𝒩(μ̂, Σ) over a fixed-size state, stack allocated
//!   (nalgebra `SVector`/`SMatrix`), with the mean and covariance of paper eq. 26.
//! * [`params`] — the single source of truth for every number of spec §3 (Tables I–IV of
//!   the paper, the noise covariances W, V, W_D, V_D, the chance-constraint levels and radii).
//! * [`validate`] — the checks every constructor and loader applies to user input
//!   (finite numbers, positive values, symmetric positive (semi-)definite matrices), all
//!   returning [`InputError`], which names the field and the value.
//! * [`testing`] — the one tolerance helper, [`testing::assert_close`], used by the tests
//!   of every crate.
//!
//! ```
//! use thaus_core::angle::wrap;
//! let a = wrap(3.0 * std::f64::consts::PI);
//! assert!((-std::f64::consts::PI..std::f64::consts::PI).contains(&a));
//! ```

pub mod angle;
mod gaussian;
pub mod params;
pub mod testing;
pub mod validate;

pub use gaussian::Gaussian;
pub use validate::InputError;
