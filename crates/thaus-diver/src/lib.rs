//! Diver models for THAUS (placeholder while the foundation is written).
