//! The error type of `thaus-dynamics`.

/// Everything that can go wrong in `thaus-dynamics`: bad input (wrapping
/// [`thaus_core::InputError`], which names the field and the value) or a numerical
/// failure that says what failed and with which value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DynamicsError {
    /// Bad input: the field and the value.
    #[error(transparent)]
    Input(#[from] thaus_core::InputError),
    /// A sampled response too short or too flat to identify a model from.
    #[error("identification from `{signal}` failed: {reason}")]
    Identification {
        /// The signal identified (e.g. `velocity step response`).
        signal: String,
        /// What went wrong, with the value that made it fail.
        reason: String,
    },
    /// A sampled response whose overshoot or peak cannot be measured (e.g. it never
    /// exceeds its final value, so eq. 5 has no solution).
    #[error("cannot measure {quantity} of the response: {reason}")]
    Measurement {
        /// The quantity asked for (`percent overshoot`, `peak time`, `rise time`, ...).
        quantity: &'static str,
        /// Why, with the value that made it fail.
        reason: String,
    },
}
