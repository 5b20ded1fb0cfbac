//! Vehicle dynamics for THAUS.
//!
//! * [`channel`] — the decoupled first-order channel models of paper Sec. III
//!   (eqs. 1–10, Tables I–II, errata E3–E4).
//! * [`pid`] — PID station keeping on those channels (Table III).
//! * [`coupled`] — the coupled planar 3-DOF hydrodynamic model of Sec. V-A
//!   (eqs. 17–22, Table IV, errata E1–E2), its RK4 discrete map and exact Jacobians.

pub mod channel;
pub mod coupled;
pub mod pid;
