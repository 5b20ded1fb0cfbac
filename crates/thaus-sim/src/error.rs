//! The error type of `thaus-sim`.

/// Everything that can go wrong in `thaus-sim`: a bad configuration (wrapping the lower
/// crates' errors, which name the field and the value), or a controller that fails or
/// returns a non-finite command during a run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// Bad input: the field and the value.
    #[error(transparent)]
    Input(#[from] thaus_core::InputError),
    /// A vehicle model could not be built.
    #[error(transparent)]
    Dynamics(#[from] thaus_dynamics::DynamicsError),
    /// A diver model could not be built.
    #[error(transparent)]
    Diver(#[from] thaus_diver::DiverError),
    /// A filter could not be built or run.
    #[error(transparent)]
    Estimation(#[from] thaus_estimation::EstimationError),
    /// The potential-field planner refused its settings or inputs.
    #[error(transparent)]
    Reactive(#[from] thaus_reactive::ReactiveError),
    /// The receding-horizon planner refused its problem or settings.
    #[error(transparent)]
    Rhc(#[from] thaus_rhc::RhcError),
    /// The controller returned a command with a NaN or infinite entry.
    #[error("controller `{controller}` returned a non-finite command {value} at step {step}")]
    NonFiniteCommand {
        /// The controller's name.
        controller: String,
        /// The step at which it happened.
        step: usize,
        /// The offending entry.
        value: f64,
    },
    /// The truth diverged (a state entry became NaN or infinite).
    #[error("the true {what} became non-finite at step {step}")]
    Diverged {
        /// `robot` or `diver i`.
        what: String,
        /// The step.
        step: usize,
    },
}
