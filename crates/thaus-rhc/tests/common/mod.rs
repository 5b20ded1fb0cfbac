//! Shared fixtures: the S5 beliefs of the spec.
#![allow(dead_code)]

use nalgebra::{Matrix4, Matrix6, Vector4, Vector6};
use thaus_core::Gaussian;
use thaus_rhc::DiverBelief;

/// The S5 robot belief: mean 0, Σ₀ = diag(0.1², 0.1², 0.05², 0.05², 0.05², 0.01²).
pub fn s5_robot() -> Gaussian<6> {
    Gaussian {
        mean: Vector6::zeros(),
        cov: Matrix6::from_diagonal(&Vector6::new(0.01, 0.01, 0.0025, 0.0025, 0.0025, 0.0001)),
    }
}

/// The S5 diver belief: mean (2, −1.5, 0.25, 0), covariance diag(0.1², 0.1², 0.05², 0.05²).
pub fn s5_diver() -> DiverBelief {
    DiverBelief {
        belief: Gaussian {
            mean: Vector4::new(2.0, -1.5, 0.25, 0.0),
            cov: Matrix4::from_diagonal(&Vector4::new(0.01, 0.01, 0.0025, 0.0025)),
        },
        heading: 0.0,
    }
}
