//! Shared fixtures: the S5 beliefs of docs/spec.md §5, and S5 with three divers.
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

/// S5 (PCL) with three divers of S5's model, and their beliefs: S5's diver, one 4 m from
/// it in y and one 2 m from it in x. Apart from each other, so that an index error
/// between divers shows.
pub fn s5_three_divers() -> (thaus_rhc::Problem, Vec<DiverBelief>) {
    let mut problem = thaus_rhc::Problem::s5(thaus_rhc::Propagation::PartiallyClosedLoop);
    problem.divers = vec![problem.divers[0]; 3];
    let mut d1 = s5_diver();
    d1.belief.mean[1] = 2.5;
    let mut d2 = s5_diver();
    d2.belief.mean[0] = 4.0;
    (problem, vec![s5_diver(), d1, d2])
}
