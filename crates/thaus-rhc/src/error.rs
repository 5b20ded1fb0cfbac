use thaus_chance::ChanceError;
use thaus_core::InputError;
use thaus_estimation::EstimationError;

/// Errors of the receding-horizon planner. The errors of the crates it builds on are
/// kept as they are, as the [`source`](std::error::Error::source) of a variant.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RhcError {
    /// A setting or a belief is invalid (the error names the field and the value).
    #[error(transparent)]
    Input(#[from] InputError),
    /// The beliefs or controls handed to the planner do not match the problem (e.g. the
    /// number of divers).
    #[error("{what}: expected {expected}, got {got}")]
    Mismatch {
        /// What does not match.
        what: &'static str,
        /// The expected count.
        expected: usize,
        /// The count given.
        got: usize,
    },
    /// The robot's filter model could not be set up, or the propagation of the beliefs
    /// over the horizon failed (a non-finite value, or a singular innovation covariance).
    #[error("belief propagation failed: {0}")]
    Estimation(#[from] EstimationError),
    /// The chance constraints could not be set up (β, or the κ table at δ).
    #[error("chance constraint set-up failed: {0}")]
    Chance(#[from] ChanceError),
    /// The convex solver could not be set up (a programming error in the QP layout, or
    /// problem data Clarabel rejects).
    #[error("convex solver set-up failed: {0}")]
    Solver(String),
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::error::Error;

    /// The errors of the crates below arrive as themselves, reachable through `source`,
    /// with their message in the planner's.
    #[test]
    fn errors_of_the_crates_below_keep_their_source() {
        let below = EstimationError::SingularInnovation { stage: 3 };
        let e = RhcError::from(below.clone());
        assert_eq!(e, RhcError::Estimation(below.clone()));
        assert_eq!(e.source().unwrap().to_string(), below.to_string());
        assert!(e.to_string().contains("stage 3"), "{e}");

        let below = ChanceError::Table {
            line: 7,
            reason: "not a number".into(),
        };
        let e = RhcError::from(below.clone());
        assert_eq!(e, RhcError::Chance(below.clone()));
        assert_eq!(e.source().unwrap().to_string(), below.to_string());
    }
}
