//! The THAUS closed-loop simulator: the true world, its sensors, and the controller trait.
//!
//! This crate is created by the foundation issue and filled by a later one; see
//! `docs/ARCHITECTURE.md` for its place in the layering.
