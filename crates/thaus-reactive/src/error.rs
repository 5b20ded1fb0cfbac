//! The error type of `thaus-reactive`.

/// Everything that can go wrong in `thaus-reactive`: a bad setting or input (wrapping
/// [`thaus_core::InputError`], which names the field and the value), or inputs that do not
/// fit together (no diver, a reference index past the end of the diver list).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ReactiveError {
    /// Bad input: the field and the value.
    #[error(transparent)]
    Input(#[from] thaus_core::InputError),
    /// The command needs at least one diver: the goal is defined relative to one.
    #[error("no diver given: the goal is defined relative to a reference diver")]
    NoDivers,
    /// The reference-diver index does not name a diver of the list.
    #[error("reference diver index {index} out of range for {count} diver(s)")]
    ReferenceOutOfRange {
        /// The index given.
        index: usize,
        /// How many divers were given.
        count: usize,
    },
}
