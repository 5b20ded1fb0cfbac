//! THAUS — diver-relative navigation for a small hovering AUV (the SeaBotix vLBV300 class).
//!
//! This facade re-exports the layered crates of the workspace and offers a [`prelude`].
//! It owns no algorithm of its own; each crate's documentation states its mathematics
//! with the paper's equation numbers:
//!
//! | module | crate | paper |
//! |---|---|---|
//! | [`core`] | `thaus-core` | frames and parameters (docs/spec.md §1, §3) |
//! | [`dynamics`] | `thaus-dynamics` | Sec. III (eqs. 1–10), Sec. V-A (eqs. 17–23) |
//! | [`diver`] | `thaus-diver` | Sec. V-B (eqs. 24–25) |
//! | [`estimation`] | `thaus-estimation` | eqs. 26, 30–33 |
//! | [`chance`] | `thaus-chance` | eqs. 28–29 |
//! | [`reactive`] | `thaus-reactive` | Sec. IV (eqs. 11–16) |
//! | [`rhc`] | `thaus-rhc` | Sec. V-C–E (eq. 27) |
//! | [`sim`] | `thaus-sim` | closed-loop simulation |
//! | [`scenario`] | `thaus-scenario` | the scenario files of docs/spec.md §5 |
//!
//! [`b1`] defines benchmark B1, the receding-horizon solve times that `cargo xtask bench`
//! and the criterion bench measure.
//!
//! # A rendezvous from scratch
//!
//! One receding-horizon step of PCLRHC toward the point 2 m to the right of a swimming
//! diver, inside a 10 m × 8 m tank, with no scenario file:
//!
//! ```
//! use nalgebra::{Vector4, Vector6};
//! use thaus::prelude::*;
//! use thaus::rhc::{DiverBelief, HalfPlane, Planner, PlannerSettings, Problem, Propagation};
//! use thaus::{diver::{ConstantVelocity, Diver}, dynamics::coupled::CoupledModel};
//!
//! let model = CoupledModel::reference();
//! let diver = Diver::ConstantVelocity(ConstantVelocity::reference(model.dt())?);
//! let problem = Problem::new(model, vec![diver])
//!     .with_mode(Propagation::PartiallyClosedLoop)
//!     .with_horizon(20)
//!     .with_linear(HalfPlane::tank((-2.0, 8.0), (-4.0, 4.0)));
//! let mut planner = Planner::new(problem, PlannerSettings::default())?;
//! let sd = Vector6::new(0.1, 0.1, 0.05, 0.05, 0.05, 0.01);
//! let robot = Gaussian::from_std("robot", Vector6::zeros(), sd)?;
//! let mean = Vector4::new(2.0, -1.5, 0.25, 0.0);
//! let sd = Vector4::new(0.1, 0.1, 0.05, 0.05);
//! let diver = DiverBelief { belief: Gaussian::from_std("diver", mean, sd)?, heading: 0.0 };
//! let plan = planner.step(&robot, &[diver])?;
//! assert!(plan.is_feasible());
//! let end = plan.trajectory.means()[20].fixed_rows::<2>(0) - plan.trajectory.goal(20);
//! assert!(end.norm() < 0.2, "PCL ends close to the goal");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod b1;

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
