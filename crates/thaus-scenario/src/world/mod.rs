//! Closed-loop scenarios (S3, S4, docs/spec.md §5): the sections `[world]`, `[[divers]]`,
//! `[[controllers]]` and `[metrics]`, and their conversion into `thaus-sim` types.
//!
//! The file structs are in `spec.rs`; `build.rs` checks them and builds the true world,
//! `controllers.rs` the controllers, each error naming the full key path.
//!
//! Units are SI (m, s, rad, N, N·m) except `metrics.heading_tolerance_deg`. Every
//! process-noise standard deviation is per step at the reference step 0.25 s and scales
//! with dt (docs/spec.md §3: variance ∝ dt); measurement standard deviations belong to the
//! sensors and do not scale.
//!
//! * `[world]`: `seed`, `dt`, `duration`, `vehicle` (`"coupled"`: the coupled model on the
//!   file's hull, `[vehicle]`, Table IV by default; or `"decoupled"`: the Table I channel
//!   models driven per world axis with the hull's force map, see
//!   [`thaus_sim::DecoupledPlant`]), `substeps` (RK4 substeps of the coupled model),
//!   `noise` (on/off), `process_std` (x, y, ψ, u, v, r), `initial_robot`
//!   (x, y, ψ, u, v, r), and `[world.robot_sensor]` with `period` (steps), `std`
//!   (x, y, ψ), `dropouts` (a list of `[start, end)` times) and, optionally, outliers:
//!   `outlier_probability` (per measurement, in [0, 1]) with `outlier_sigma` (the
//!   spike's length in standard deviations, > 0), both or neither
//!   ([`thaus_sim::Outliers`]). The site (issue 17): optional `walls = { x_min, x_max,
//!   y_min, y_max }` (the tank, the form of `[planning] walls`: each bound finite, max >
//!   min), which swimmer divers stay inside, and `[[world.obstacles]]` (at most
//!   [`MAX_OBSTACLES`](crate::obstacles::MAX_OBSTACLES): `kind = "circle"` with `centre`,
//!   `radius`, or `"polygon"` with convex `vertices`; [`crate::obstacles`]), the static
//!   structures: the simulator counts the robot's contacts with them (disc of the
//!   `[planning]` `robot_radius`, else 0.5 m), the potential-field controllers are
//!   repelled by them, swimmer divers turn away from them, and the receding-horizon
//!   controllers plan around them: the `[planning]` problem takes them unless it has its
//!   own `obstacles` (`PlanningSpec::problem_at_site`).
//! * `[[divers]]` (at most [`MAX_DIVERS`](crate::MAX_DIVERS)): `kind` (`cv`, `stationary`, `goal`, `scripted`, `swimmer`), `initial`
//!   (x, y, ẋ, ẏ), `heading`, `[divers.sensor]` (`period`, `std` (x, y), `dropouts`, and
//!   the optional `outlier_probability`, `outlier_sigma`), and per kind: `process_std`
//!   (cv, goal: W_D on the velocity), `position_jitter_std` (stationary), `goal`,
//!   `nominal_speed`, `relax_time`, `arrival_radius` (goal), `segments` (scripted:
//!   `{ start, end, velocity = [vx, vy] }`, zero velocity outside), and for a `cv` diver
//!   an optional `[divers.manoeuvre]` (`kind` = `"stop"`, `"turn_left"`, `"turn_right"`
//!   or `"sprint"`, `at` in s within the run, `speed` in m/s for a sprint only;
//!   [`thaus_sim::Manoeuvre`]), and for a `swimmer` (`thaus_diver::Swimmer`, issue 17)
//!   the optional `cruise_speed`, `speed_std`, `speed_time`, `max_speed` (at most
//!   [`MAX_SWIMMER_SPEED`](crate::MAX_SWIMMER_SPEED)), `turn_rate_std`,
//!   `turn_rate_time`, `max_turn_rate` (at most
//!   [`MAX_SWIMMER_TURN_RATE`](crate::MAX_SWIMMER_TURN_RATE)), `turn_distance`,
//!   `brake_time`, `clearance` (each defaulting to `thaus_diver::SwimmerParams`'s; a
//!   swimmer starts at most at `max_speed`, inside the walls and `clearance` clear of
//!   every structure). A key that does not belong to the kind is an error.
//! * `[[controllers]]`: `name`, `kind` (`potential_field`, `pid` or `rhc`), `[controllers.estimator]`
//!   (the controller's own filters: `robot_process_std`, `diver_process_std`,
//!   `robot_velocity_std`, `diver_velocity_std`, `heading_speed_threshold`,
//!   `gate_probability`; the measurement covariances are the sensors', the robot model the
//!   controllers' hull, `[vehicle.model]` or else `[vehicle]`), and the section
//!   of its kind: `[controllers.potential_field]` (every field of
//!   `thaus_reactive::ReactiveSettings` plus `reference_diver`; the structure settings
//!   `structure_eta`, `structure_q_star`, `structure_min_distance` are optional, with
//!   the crate's defaults), `[controllers.pid]`
//!   (`setpoint`, and `x`, `y`, `yaw` each with `kp`, `ki`, `kd`, `u_max`,
//!   `derivative_filter`) or `[controllers.rhc]` (`kind = "rhc"`: `mode` = `"ol"` or
//!   `"pcl"`, optional `max_iterations`; the problem is the file's `[planning]`
//!   section, whose `dt` and number of divers must match `[world]` and `[[divers]]`;
//!   S5-CL).
//! * `[metrics]`: the goal geometry the run is judged against (`reference_diver`,
//!   `goal_port_offset`, `goal_lookahead`), `final_window` (s), `position_tolerance` (m),
//!   `heading_tolerance_deg`, `settle_by` (s), and for a swimming reference diver
//!   `return_band` (m) and `swim_window` (s).

mod build;
mod controllers;
mod spec;
#[cfg(test)]
mod tests;

pub use build::ClosedLoop;
pub(crate) use build::validate_sections;
pub use spec::{
    ControllerKind, ControllerSpec, DiverKind, DiverSpec, EstimatorSpec, ManoeuvreKindSpec,
    ManoeuvreSpec, MetricsSpec, PidAxisSpec, PidSpec, PoseSensorSpec, PositionSensorSpec,
    PotentialFieldSpec, RhcSpec, SegmentSpec, SensorSpec, VehicleKind, WorldSpec,
};
