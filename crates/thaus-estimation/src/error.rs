//! The error type of `thaus-estimation`.

/// Everything that can go wrong in `thaus-estimation`: bad input (wrapping
/// [`thaus_core::InputError`], which names the field and the value), a horizon the
/// propagator cannot hold, or a numerical failure that says where it happened.
///
/// A measurement that the filter refuses is *not* an error: it is an
/// [`UpdateOutcome::Rejected`](crate::UpdateOutcome::Rejected), because rejecting
/// outliers and dropouts is part of normal operation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum EstimationError {
    /// Bad input: the field and the value.
    #[error(transparent)]
    Input(#[from] thaus_core::InputError),
    /// A horizon of zero stages (a propagator must hold at least one).
    #[error("{field} = 0: the horizon must have at least one stage")]
    ZeroHorizon {
        /// The argument or field that was zero (`max_horizon`, `inputs.len()`, `stages`).
        field: &'static str,
    },
    /// A horizon longer than the storage the propagator was built with.
    #[error("horizon of {requested} stages exceeds the propagator's capacity of {capacity}")]
    HorizonExceedsCapacity {
        /// Stages asked for.
        requested: usize,
        /// Stages the propagator was built for (`BeliefPropagator::new(max_horizon)`).
        capacity: usize,
    },
    /// A control input with a NaN or infinite entry.
    #[error("control input at stage {stage} has a non-finite entry {value}")]
    NonFiniteInput {
        /// The stage whose input is bad (0 for a single filter prediction).
        stage: usize,
        /// The offending entry.
        value: f64,
    },
    /// A belief with a NaN or infinite entry in its mean or covariance.
    #[error("{field} has a non-finite entry {value}")]
    NonFiniteBelief {
        /// `initial.mean`, `initial.cov`, or the belief handed to the filter.
        field: &'static str,
        /// The offending entry.
        value: f64,
    },
    /// The innovation covariance S = CΣCᵀ + V is not numerically positive definite, so
    /// the anticipated-measurement update of eq. 33 cannot be formed. With a validated
    /// model (V positive definite) this only happens when Σ has blown up.
    #[error("innovation covariance is not positive definite at stage {stage}")]
    SingularInnovation {
        /// The stage of the horizon (1..=m).
        stage: usize,
    },
}
