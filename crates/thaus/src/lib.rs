//! THAUS — diver-relative navigation for a small hovering AUV (the SeaBotix vLBV300 class).
//!
//! This facade re-exports the layered crates of the workspace and offers a [`prelude`].
//! It owns no algorithm of its own; each crate's documentation states its mathematics
//! with the paper's equation numbers:
//!
//! | module | crate | paper |
//! |---|---|---|
//! | [`core`] | `thaus-core` | frames and parameters (spec §1, §3) |
//! | [`dynamics`] | `thaus-dynamics` | Sec. III (eqs. 1–10), Sec. V-A (eqs. 17–23) |
//! | [`diver`] | `thaus-diver` | Sec. V-B (eqs. 24–25) |
//! | [`estimation`] | `thaus-estimation` | eqs. 26, 30–33 |
//! | [`chance`] | `thaus-chance` | eqs. 28–29 |
//! | [`reactive`] | `thaus-reactive` | Sec. IV (eqs. 11–16) |
//! | [`rhc`] | `thaus-rhc` | Sec. V-C–E (eq. 27) |
//! | [`sim`] | `thaus-sim` | closed-loop simulation |
//! | [`scenario`] | `thaus-scenario` | the scenario files of spec §5 |

pub use thaus_chance as chance;
pub use thaus_core as core;
pub use thaus_diver as diver;
pub use thaus_dynamics as dynamics;
pub use thaus_estimation as estimation;
pub use thaus_reactive as reactive;
pub use thaus_rhc as rhc;
pub use thaus_scenario as scenario;
pub use thaus_sim as sim;

/// The names most programs need.
pub mod prelude {
    pub use thaus_core::{Gaussian, InputError, angle};
    pub use thaus_scenario::{Scenario, ScenarioError};
}
