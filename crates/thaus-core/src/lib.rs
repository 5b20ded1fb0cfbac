//! Shared types of THAUS, the bottom layer every other crate builds on.
//!
//! * [`angle`] — the yaw convention of docs/spec.md §1: ψ ∈ [−π, π), zero along +x, positive
//!   clockwise (from +x toward +y). [`angle::wrap`] maps any angle into that interval.
//! * [`frame`] — the conversion to and from the ENU world and FLU body frames of ROS
//!   (REP 103/105), for poses, positions, commands, states and covariances.
//! * [`Gaussian`] — a belief 𝒩(μ̂, Σ) over a fixed-size state, stack allocated
//!   (nalgebra `SVector`/`SMatrix`), with the mean and covariance of paper eq. 26.
//! * [`obstacle`] — static structures of a work site (circles, convex polygons): their
//!   validation, faces, separating face and signed distance.
//! * [`params`] — the single source of truth for every number of docs/spec.md §3 (Tables I–IV of
//!   the paper, the noise covariances W, V, W_D, V_D, the chance-constraint levels and radii).
//! * [`validate`] — the checks every constructor and loader applies to user input
//!   (finite numbers, positive values, symmetric positive (semi-)definite matrices), all
//!   returning [`InputError`], which names the field and the value.
//! * [`testing`] — the one tolerance helper, [`testing::assert_close`], used by the tests
//!   of every crate.
//!
//! ```
//! use std::f64::consts::PI;
//! use thaus_core::Gaussian;
//! use thaus_core::angle::{diff, wrap};
//!
//! // Every angle lives in [−π, π): 3π is −π, and two headings either side of the cut
//! // differ by a small angle, not by almost 2π.
//! assert!((wrap(3.0 * PI) + PI).abs() < 1e-12);
//! assert!((diff(-PI + 0.1, PI - 0.1) - 0.2).abs() < 1e-12);
//!
//! // A belief is checked when it is built, and a bad entry is named.
//! let b = Gaussian::<2>::from_std("diver", [1.0, 2.0].into(), [0.1, 0.2].into())?;
//! assert_eq!(b.cov[(1, 1)], 0.2 * 0.2);
//! let err = Gaussian::<2>::from_std("diver", [f64::NAN, 0.0].into(), [0.1, 0.1].into());
//! assert_eq!(err.unwrap_err().field(), "diver.mean[0]");
//! # Ok::<(), thaus_core::InputError>(())
//! ```

pub mod angle;
pub mod frame;
mod gaussian;
pub mod obstacle;
pub mod params;
pub mod testing;
pub mod validate;

pub use gaussian::Gaussian;
pub use validate::InputError;
