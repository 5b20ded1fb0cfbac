//! Estimation for THAUS: the Kalman filter and EKF (paper eqs. 22–23, 31 with erratum E5, 33), and open-loop / partially-closed-loop belief propagation over a planning horizon.
//!
//! This crate is created by the foundation issue and filled by a later one; see
//! `docs/ARCHITECTURE.md` for its place in the layering.
