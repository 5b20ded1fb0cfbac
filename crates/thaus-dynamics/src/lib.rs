//! Vehicle dynamics for THAUS.
//!
//! * [`channel`] — the decoupled first-order channel models of paper Sec. III
//!   (eqs. 1–10, Tables I–II, errata E3–E4).
//! * [`pid`] — PID station keeping on those channels (Table III).
//! * [`coupled`] — the coupled planar 3-DOF hydrodynamic model of Sec. V-A
//!   (eqs. 17–22, Table IV, errata E1–E2), its RK4 discrete map and exact Jacobians:
//!   η̇ = J(ψ)ν with J the body-to-world rotation (E1, eqs. 17–18);
//!   Mν̇ = −C(ν)ν + (X_{u|u|}|u|u + X_u u, Y_{v|v|}|v|v + Y_v v, N_{r|r|}|r|r + N_r r) + τ
//!   (eqs. 19–20, with linear damping X_u, Y_v, N_r added, 0 for Table IV) with
//!   M = diag(m − X_u̇, m − Y_v̇, I_z − N_ṙ), Fossen's skew-symmetric Coriolis matrix C and
//!   damping that opposes motion (E2), for any hull [`VehicleParams`] that validates; μᵢ = f_d(μᵢ₋₁, τᵢ₋₁) + ω (eq. 22) with f_d classic
//!   RK4 under zero-order hold, A = ∂f_d/∂μ and B = ∂f_d/∂τ exact, input saturation and
//!   seeded process noise ω ~ 𝒩(0, W). In a constant water current v_c (Fossen: damping,
//!   added mass and Coriolis act on ν_r = ν − R(ψ)ᵀv_c) the water-relative model is
//!   η̇ = J(ψ)ν_r + v_c, ν̇_r = eq. 20 at ν_r (a pure drift, A and B unchanged); the truth's
//!   over-ground form and its exact Jacobians follow by the change of variables.
//!
//! # Example
//!
//! ```
//! use nalgebra::{Vector3, Vector6};
//! use thaus_dynamics::CoupledModel;
//!
//! // The reference model (Table IV, dt = 0.25 s): from rest, a surge force X = 10 N
//! // moves the robot forward, along +x at ψ = 0.
//! let model = CoupledModel::reference();
//! let x0 = Vector6::zeros();
//! let tau = Vector3::new(10.0, 0.0, 0.0);
//! let (x1, a, b) = model.step_with_jacobians(&x0, &tau);
//! assert!(x1[0] > 0.0 && x1[3] > 0.0); // x and u
//! assert_eq!(x1, model.step(&x0, &tau));
//!
//! // B = ∂f_d/∂τ is exact: a central difference of f_d agrees with it.
//! let h = Vector3::new(1e-4, 0.0, 0.0);
//! let fd = (model.step(&x0, &(tau + h)) - model.step(&x0, &(tau - h))) / 2e-4;
//! assert!((b.column(0) - fd).amax() < 1e-9);
//! // ∂x/∂u = dt to first order: the position integrates the surge velocity.
//! assert!((a[(0, 3)] - 0.25).abs() < 0.01);
//!
//! // Inputs are clamped to the limits |X|, |Y| ≤ 30 N, |N| ≤ 3 N·m.
//! assert_eq!(
//!     model.saturate(&Vector3::new(100.0, 0.0, -5.0)),
//!     Vector3::new(30.0, 0.0, -3.0)
//! );
//! ```

pub mod channel;
pub mod coupled;
mod error;
pub mod pid;

pub use coupled::{CoupledModel, VehicleParams};
pub use error::DynamicsError;
