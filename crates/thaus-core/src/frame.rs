//! The conversion between THAUS's frames and those of ROS (REP 103 and REP 105).
//!
//! THAUS works in NED: the world x north, y east (z down), yaw ψ from north, positive
//! toward east (clockwise seen from above); the body frame is FRD (x forward, y right,
//! z down), so that the command (X, Y, N) is surge force, sway force to starboard and the
//! yaw moment about the downward axis. ROS works in ENU: the world x east, y north (z up),
//! yaw from east, positive toward north; the body frame FLU (x forward, y left, z up).
//!
//! With the same origin, the maps are
//!
//! ```text
//! world position   (x, y)_ENU = S (x, y)_NED,        S = [0 1; 1 0]
//! yaw              ψ_ENU = π/2 − ψ_NED               (wrapped into [−π, π))
//! body vectors     (X, Y, N)_FLU = F (X, Y, N)_FRD,  F = diag(1, −1, −1)
//! ```
//!
//! and the body velocities (u, v, r) transform as the command does. A robot state
//! (x, y, ψ, u, v, r) maps by the affine map with linear part J_R = blockdiag(S, −1, F),
//! its covariance by J_R Σ J_Rᵀ; a diver state (x, y, ẋ, ẏ) by J_D = blockdiag(S, S).
//! Every map is its own inverse (S² = F² = I and π/2 − (π/2 − ψ) = ψ), so the same
//! functions convert both ways. The round trip is exact except for the yaw, whose
//! subtraction from π/2 and wrap round to within a few ulps of π.

use nalgebra::{Matrix4, Matrix6, Vector2, Vector3, Vector4, Vector6};

use crate::angle::wrap;

/// A world position (x, y) in the other frame.
pub fn position(p: &Vector2<f64>) -> Vector2<f64> {
    Vector2::new(p[1], p[0])
}

/// A yaw angle in the other frame: π/2 − ψ, wrapped into [−π, π).
pub fn yaw(psi: f64) -> f64 {
    wrap(std::f64::consts::FRAC_PI_2 - psi)
}

/// A pose (x, y, ψ) in the other frame.
pub fn pose(p: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(p[1], p[0], yaw(p[2]))
}

/// A body-frame vector (X, Y, N) — a command, or the velocities (u, v, r) — in the other
/// body frame: (X, −Y, −N).
pub fn body(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v[0], -v[1], -v[2])
}

/// J_R, the linear part of the robot-state map.
pub fn robot_jacobian() -> Matrix6<f64> {
    let mut j = Matrix6::zeros();
    j[(0, 1)] = 1.0;
    j[(1, 0)] = 1.0;
    j[(2, 2)] = -1.0;
    j[(3, 3)] = 1.0;
    j[(4, 4)] = -1.0;
    j[(5, 5)] = -1.0;
    j
}

/// A robot state (x, y, ψ, u, v, r) in the other frame.
pub fn robot_state(x: &Vector6<f64>) -> Vector6<f64> {
    let p = pose(&Vector3::new(x[0], x[1], x[2]));
    let v = body(&Vector3::new(x[3], x[4], x[5]));
    Vector6::new(p[0], p[1], p[2], v[0], v[1], v[2])
}

/// A robot-state covariance in the other frame, J_R Σ J_Rᵀ (exactly symmetric if Σ is:
/// J_R only permutes and negates).
pub fn robot_cov(s: &Matrix6<f64>) -> Matrix6<f64> {
    let j = robot_jacobian();
    j * s * j.transpose()
}

/// J_D, the linear part of the diver-state map.
pub fn diver_jacobian() -> Matrix4<f64> {
    let mut j = Matrix4::zeros();
    j[(0, 1)] = 1.0;
    j[(1, 0)] = 1.0;
    j[(2, 3)] = 1.0;
    j[(3, 2)] = 1.0;
    j
}

/// A diver state (x, y, ẋ, ẏ) in the other frame.
pub fn diver_state(x: &Vector4<f64>) -> Vector4<f64> {
    diver_jacobian() * x
}

/// A diver-state covariance in the other frame, J_D Σ J_Dᵀ.
pub fn diver_cov(s: &Matrix4<f64>) -> Matrix4<f64> {
    let j = diver_jacobian();
    j * s * j.transpose()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    #[test]
    fn the_axes_map_as_rep_103_says() {
        // North in NED is +y in ENU; a heading due north (ψ_NED = 0) is ψ_ENU = π/2, due
        // east (ψ_NED = π/2) is ψ_ENU = 0.
        assert_eq!(position(&Vector2::new(1.0, 0.0)), Vector2::new(0.0, 1.0));
        assert_eq!(yaw(0.0), FRAC_PI_2);
        assert_eq!(yaw(FRAC_PI_2), 0.0);
        assert!((yaw(PI / 4.0) - PI / 4.0).abs() < 1e-15);
        // Sway to starboard (right) is −y in FLU; a clockwise yaw moment is −N in FLU.
        assert_eq!(
            body(&Vector3::new(1.0, 2.0, 3.0)),
            Vector3::new(1.0, -2.0, -3.0)
        );
    }

    #[test]
    fn every_map_is_its_own_inverse() {
        let x = Vector6::new(1.5, -2.25, 2.9, 0.3, -0.1, 0.05);
        let back = robot_state(&robot_state(&x));
        assert_eq!(back.fixed_rows::<2>(0), x.fixed_rows::<2>(0));
        assert_eq!(back.fixed_rows::<3>(3), x.fixed_rows::<3>(3));
        assert!((back[2] - x[2]).abs() < 1e-15);
        let d = Vector4::new(1.0, 2.0, 3.0, 4.0);
        assert_eq!(diver_state(&diver_state(&d)), d);
        let s = Matrix6::from_fn(|i, j| 1.0 / (1.0 + i as f64 + j as f64));
        assert_eq!(robot_cov(&robot_cov(&s)), s);
        let s4 = Matrix4::from_fn(|i, j| 1.0 / (1.0 + i as f64 + j as f64));
        assert_eq!(diver_cov(&diver_cov(&s4)), s4);
    }

    #[test]
    fn the_covariance_map_is_the_jacobian_of_the_state_map() {
        // Finite differences of robot_state along each axis give J_R (away from the wrap).
        let x = Vector6::new(1.0, 2.0, 0.4, 0.3, -0.2, 0.1);
        let j = robot_jacobian();
        for k in 0..6 {
            let mut e = Vector6::zeros();
            e[k] = 1e-6;
            let fd = (robot_state(&(x + e)) - robot_state(&(x - e))) / 2e-6;
            assert!((fd - j.column(k)).amax() < 1e-9, "column {k}: {fd}");
        }
    }
}
