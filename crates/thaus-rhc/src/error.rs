use thaus_core::InputError;

/// Errors of the receding-horizon planner.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RhcError {
    /// A setting or a belief is invalid.
    #[error(transparent)]
    Input(#[from] InputError),
    /// The beliefs handed to `step` do not match the problem (e.g. the number of divers).
    #[error("{what}: expected {expected}, got {got}")]
    Mismatch {
        /// What does not match.
        what: &'static str,
        /// The expected count.
        expected: usize,
        /// The count given.
        got: usize,
    },
    /// The belief propagation failed on the given beliefs (a non-finite value, or a
    /// singular innovation covariance).
    #[error("belief propagation failed: {0}")]
    Propagation(String),
    /// The convex solver could not be set up (a programming error in the QP layout, or
    /// problem data Clarabel rejects).
    #[error("convex solver set-up failed: {0}")]
    Solver(String),
}
