//! Receding-horizon planning for THAUS: OLRHC and PCLRHC (paper eqs. 27–33) by sequential convex programming.
//!
//! This crate is created by the foundation issue and filled by a later one; see
//! `docs/ARCHITECTURE.md` for its place in the layering.
