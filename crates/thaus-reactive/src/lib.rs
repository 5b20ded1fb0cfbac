//! Reactive planning for THAUS: attractive and repulsive potential fields (paper eqs. 11–16).
//!
//! This crate is created by the foundation issue and filled by a later one; see
//! `docs/ARCHITECTURE.md` for its place in the layering.
