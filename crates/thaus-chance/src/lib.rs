//! Chance constraints for THAUS: linear tightening (paper eq. 28), the exact probability that a 2-D Gaussian falls in a disc, and the Du Toit–Burdick κ table for two circular objects (eq. 29 with errata E6–E8).
//!
//! This crate is created by the foundation issue and filled by a later one; see
//! `docs/ARCHITECTURE.md` for its place in the layering.
