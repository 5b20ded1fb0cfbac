//! Shared inputs of the tests and benches: the S5 beliefs of docs/spec.md §5 and a fixed plan.
//!
//! `data/scenarios/` is read by `thaus-scenario`, a layer above this crate; the S5
//! start beliefs are repeated here (docs/spec.md §5) so that this crate's tests stay inside it.

#![allow(dead_code)]

use nalgebra::{Vector3, Vector4, Vector6};
use thaus_core::{Gaussian, params};

/// S5 step (s): the reference step.
pub const DT: f64 = params::DT_REF;
/// S5 horizon.
pub const HORIZON: usize = 20;

/// The S5 robot belief at the start: mean 0, Σ₀ = diag(0.1², 0.1², 0.05², 0.05², 0.05², 0.01²).
pub fn s5_robot_belief() -> Gaussian<6> {
    Gaussian::from_std(
        "robot",
        Vector6::zeros(),
        Vector6::new(0.1, 0.1, 0.05, 0.05, 0.05, 0.01),
    )
    .unwrap()
}

/// The S5 diver belief at the start: mean (2, −1.5, 0.25, 0), Σ = diag(0.1², 0.1², 0.05², 0.05²).
pub fn s5_diver_belief() -> Gaussian<4> {
    Gaussian::from_std(
        "diver",
        Vector4::new(2.0, -1.5, 0.25, 0.0),
        Vector4::new(0.1, 0.1, 0.05, 0.05),
    )
    .unwrap()
}

/// A fixed, plausible robot plan: surge toward the rendezvous with a slow weave in sway
/// and yaw, well inside docs/spec.md §3 input limits (|X|, |Y| ≤ 30 N, |N| ≤ 3 N·m).
pub fn fixed_plan(steps: usize) -> Vec<Vector3<f64>> {
    (0..steps)
        .map(|k| {
            let t = k as f64 * DT;
            Vector3::new(
                12.0 + 6.0 * (0.4 * t).cos(),
                -8.0 * (0.3 * t).sin(),
                0.4 * (0.5 * t).sin(),
            )
        })
        .collect()
}
