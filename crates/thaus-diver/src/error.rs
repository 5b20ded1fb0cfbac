//! The crate's error type.

use thaus_core::InputError;

/// What can go wrong when building a diver model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DiverError {
    /// Bad user input: the field and the value are named by the wrapped [`InputError`].
    #[error(transparent)]
    Input(#[from] InputError),
}
