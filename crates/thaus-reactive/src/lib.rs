//! Reactive planning for THAUS: the potential-field planner of paper Sec. IV (eqs. 11–16).
//!
//! The robot is a particle at q = (x, y, ψ) in the world frame of docs/spec.md §1 (x north, y east,
//! ψ positive clockwise from +x) driven by the negative gradient of a potential, turned
//! into a body-frame force and moment (X, Y, N) for the coupled model.
//!
//! # Goal
//! The goal is relative to a reference diver at p_D with heading θ (docs/spec.md §5 S3):
//! `goal_port_offset` o = 1 m to its port side, p_g = p_D + o·(sin θ, −cos θ), with the
//! heading pointed at the point `goal_lookahead` L = 1 m ahead of the diver,
//! a = p_D + L·(cos θ, sin θ), ψ_g = atan2(a_y − p_g,y, a_x − p_g,x). For the static diver of
//! S3 at the origin with θ = 0 the goal is (0, −1) with ψ_g = 45°. The goal moves with the
//! diver, V_goal = (ẋ_D, ẏ_D, 0).
//!
//! # Potentials
//! * Eq. 11: U(q) = U_att(q) + Σ_i U_rep,i(q), one repulsive term per diver (plus one
//!   per static structure, below).
//! * Eqs. 12–13, per channel: U_att = ½ Σ_k ζ_k e_k², ∇U_att = ζ ⊙ e, with
//!   e = (x − x_g, y − y_g, diff(ψ, ψ_g)) and the heading error wrapped into [−π, π).
//!   Within `attractive_off_radius` (0.5 m, docs/spec.md §3) of any diver the position channels
//!   of U_att are switched off; the heading channel stays on because turning does not
//!   move the robot toward the diver.
//! * Eqs. 14–15, per diver: U_rep = ½η(1/D − 1/Q*)², ∇U_rep = η(1/Q* − 1/D)(1/D²)∇D for
//!   D ≤ Q* = 0.8 m, zero beyond, with ∇D = (p − p_D)/D. D is the distance between the
//!   robot's and the diver's **centres**, as in the paper ("the distance between the ROV
//!   and the diver"): the goal sits 1 m from the diver's centre, so a distance between
//!   surfaces (minus the two 0.5 m radii) would put the goal in contact.
//! * Guard D → 0: below `min_distance` (0.1 m) U_rep continues linearly in D with its
//!   slope there, so ∇U_rep keeps that magnitude as a cap and U stays finite and C¹. With
//!   the robot on the diver's centre (D < 1e-12 m), where ∇D is undefined, the repulsive
//!   force pushes along the diver's port direction, toward the goal.
//! * Static structures (issue 17; [`ReactiveController::with_structures`]): a piling or
//!   a hull section s repels with eq. 14's form on D_s, the distance from the robot's
//!   centre to the structure's boundary (`thaus_core::obstacle::Obstacle`, negative
//!   inside), U_s = ½η_s(1/D_s − 1/Q*_s)² for D_s ≤ Q*_s with ∇D_s the unit direction away
//!   from it, and the same linear continuation below `structure_min_distance` (the
//!   robot radius: contact), which pushes a robot inside a structure out of it. Settings
//!   `structure_eta` (80 N·m³), `structure_q_star` (2 m), `structure_min_distance`
//!   (0.5 m); their reasons are at [`ReactiveSettings`]. Structures switch off neither
//!   the attraction nor the integral. Without structures the field, the command and
//!   every bit of them are as before.
//!
//! # Velocity terms and integral
//! * Eq. 16, velocity matching: ∇U_vel = ζ_v ⊙ (V − V_goal), with V = (ẋ, ẏ, r) the
//!   world velocity ẋ = cos ψ·u − sin ψ·v, ẏ = sin ψ·u + cos ψ·v and the yaw rate.
//! * Damping: a potential field on a second-order vehicle without linear hydrodynamic
//!   damping (Table IV has only quadratic terms) oscillates almost undamped, so the
//!   plain field of S3 and of the first S4 run carries −k_d ⊙ V (`damping`): eq. 16 with
//!   V_goal = 0. [`ReactiveSettings::plain`] uses it; the improved field
//!   ([`ReactiveSettings::default`]) moves the same gains to ζ_v, so the only
//!   difference between the two is the V_goal feed-forward and the integral. The yaw
//!   rate is damped the same way (yaw entries of `damping`/`zeta_v`).
//! * Integral: ∇U_int = ζ_int ⊙ ∫(q − q_goal) dt, forward Euler over the controller step
//!   dt, heading error wrapped.
//!
//! # Command
//! The world wrench F = −∇U_att − Σ∇U_rep − Σ∇U_s − k_d⊙V − ζ_v⊙(V − V_goal) − ζ_int⊙∫e dt is
//! rotated into the body frame with the robot's yaw,
//! X = cos ψ·F_x + sin ψ·F_y, Y = −sin ψ·F_x + cos ψ·F_y, N = F_ψ,
//! and each of (X, Y, N) is clamped to `tau_max` (|X|, |Y| ≤ 30 N, |N| ≤ 3 N·m).
//!
//! # Anti-windup
//! Three mechanisms. (1) Conditional integration: the integral of (x, y) advances only if
//! the force its step adds, rotated into the body frame, does not push a saturated axis
//! (X or Y) further into saturation; the same for yaw with N. (2) A clamp of the state to
//! `integral_limit`. (3) Within `integral_off_radius` (default Q*, never less than the
//! attractive switch-off radius) of any diver the position integral is frozen and its
//! force is off: there the repulsion holds the robot off its goal on purpose, which is
//! a saturation of its own kind, and an integral charged against it would later push
//! the robot toward the diver. The yaw integral is not affected.
//!
//! # Example
//! ```
//! use thaus_reactive::{DiverState, Inputs, ReactiveController, ReactiveSettings, RobotState};
//!
//! let mut ctl = ReactiveController::new(ReactiveSettings::default())?;
//! let divers = [DiverState::at_rest(0.0, 0.0, 0.0)];
//! // S3: the robot at rest on the far side of the diver from the goal (0, −1).
//! let robot = RobotState { x: 0.3, y: 2.5, ..Default::default() };
//! let cmd = ctl.command(&Inputs { robot, divers: &divers, reference: 0 }, 0.25)?;
//! // The goal is toward −y: with ψ = 0 that is the robot's port side (negative sway).
//! assert!(cmd.sway_force < 0.0);
//! assert!(cmd.sway_force.abs() <= 30.0 && cmd.yaw_moment.abs() <= 3.0);
//!
//! // The field alone, e.g. for a plot of the potential around the diver (Fig. 11).
//! let field = ctl.field();
//! let goal = field.goal(&divers[0]);
//! assert!(field.potential_xy(0.0, 0.6, &divers, &goal) > field.potential_xy(0.0, -1.0, &divers, &goal));
//! # Ok::<(), thaus_reactive::ReactiveError>(())
//! ```

mod controller;
mod error;
mod field;
mod settings;

pub use controller::{Command, Inputs, ReactiveController, Report, Terms};
pub use error::ReactiveError;
pub use field::{
    DiverState, Goal, HEADING_SPEED_THRESHOLD, PotentialField, RobotState, heading_from_velocity,
};
pub use settings::{
    CHANNELS, DEFAULT_STRUCTURE_ETA, DEFAULT_STRUCTURE_MIN_DISTANCE, DEFAULT_STRUCTURE_Q_STAR,
    ReactiveSettings,
};
