//! Vehicle dynamics for THAUS.
//!
//! * [`channel`] — the decoupled first-order channel models of paper Sec. III
//!   (eqs. 1–10, Tables I–II, errata E3–E4).
//! * [`pid`] — PID station keeping on those channels (Table III).
//! * [`coupled`] — the coupled planar 3-DOF hydrodynamic model of Sec. V-A
//!   (eqs. 17–22, Table IV, errata E1–E2), its RK4 discrete map and exact Jacobians:
//!   η̇ = J(ψ)ν with J the body-to-world rotation (E1, eqs. 17–18);
//!   Mν̇ = −C(ν)ν + (X_{u|u|}|u|u, Y_{v|v|}|v|v, N_{r|r|}|r|r) + τ (eqs. 19–20) with
//!   M = diag(m − X_u̇, m − Y_v̇, I_z − N_ṙ), Fossen's skew-symmetric Coriolis matrix C and
//!   damping that opposes motion (E2); μᵢ = f_d(μᵢ₋₁, τᵢ₋₁) + ω (eq. 22) with f_d classic
//!   RK4 under zero-order hold, A = ∂f_d/∂μ and B = ∂f_d/∂τ exact, input saturation and
//!   seeded process noise ω ~ 𝒩(0, W).

pub mod channel;
pub mod coupled;
mod error;
pub mod pid;

pub use coupled::{CoupledModel, VehicleParams};
pub use error::DynamicsError;
