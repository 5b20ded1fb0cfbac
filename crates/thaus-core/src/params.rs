//! The reference parameters of docs/spec.md §3: one source of truth for the whole project.
//!
//! Data files under `data/scenarios/` repeat these numbers (they are what users edit);
//! a test of `thaus-scenario` checks that the shipped files agree with this module.

/// Reference discrete step at which W, V, W_D and V_D are given (s).
pub const DT_REF: f64 = 0.25;

/// Table I: first-order velocity plants (joystick units), `gain/(s + pole)` for
/// surge, sway and yaw.
pub const TABLE_I: [(f64, f64); 3] = [(0.000622, 0.769), (0.000267, 0.667), (0.0045, 2.5)];

/// Table II: first-order plants derived from the position response (joystick units),
/// `gain/(s + pole)` for surge, sway and yaw.
pub const TABLE_II: [(f64, f64); 3] = [(0.000246, 0.238), (0.000126, 0.217), (0.00381, 0.714)];

/// Table III: PID gains (P, I, D) for surge, sway and yaw.
pub const TABLE_III: [(f64, f64, f64); 3] = [
    (885.0, 10.0, 3175.0),
    (1500.0, 10.0, 6000.0),
    (315.0, 4.0, 320.0),
];

/// Table IV: rigid-body and hydrodynamic coefficients of the vLBV300.
pub mod table_iv {
    /// In-air mass m (kg).
    pub const M: f64 = 20.9;
    /// Yaw moment of inertia I_z (kg·m²).
    pub const IZ: f64 = 0.90;
    /// Surge added mass X_u̇ (kg).
    pub const X_UDOT: f64 = -19.52;
    /// Sway added mass Y_v̇ (kg).
    pub const Y_VDOT: f64 = -17.06;
    /// Yaw added inertia N_ṙ (kg·m²/rad).
    pub const N_RDOT: f64 = -0.906;
    /// Quadratic surge damping X_{u|u|} (kg/m).
    pub const X_UU: f64 = -41.34;
    /// Quadratic sway damping Y_{v|v|} (kg/m).
    pub const Y_VV: f64 = -7.33;
    /// Quadratic yaw damping N_{r|r|} (kg·m²/rad²).
    pub const N_RR: f64 = -0.349;
}

/// Robot process noise W, per step at [`DT_REF`]: standard deviations of
/// (x, y, ψ, u, v, r).
pub const ROBOT_W_STD: [f64; 6] = [0.2, 0.2, 0.01, 0.1, 0.1, 0.01];
/// Robot measurement noise V: standard deviations of (x, y, ψ).
pub const ROBOT_V_STD: [f64; 3] = [0.2, 0.2, 0.05];
/// Diver process noise W_D on velocity, per step at [`DT_REF`]: standard deviations.
pub const DIVER_W_STD: [f64; 2] = [0.1, 0.1];
/// Diver measurement noise V_D on position: standard deviations.
pub const DIVER_V_STD: [f64; 2] = [0.1, 0.1];

/// Input limits of the coupled model: |X| ≤ 30 N, |Y| ≤ 30 N, |N| ≤ 3 N·m.
pub const TAU_MAX: [f64; 3] = [30.0, 30.0, 3.0];

/// Repulsive-potential threshold distance Q* (m).
pub const Q_STAR: f64 = 0.8;
/// Distance from a diver below which the attractive potential is switched off (m).
pub const ATTRACTIVE_OFF_RADIUS: f64 = 0.5;

/// Level of linear chance constraints, P(αᵀμ ≤ χ) ≥ β.
pub const BETA: f64 = 0.99;
/// Bound of collision chance constraints, P(Coll) ≤ δ (erratum E7).
pub const DELTA: f64 = 0.01;
/// Effective radius of the robot (m).
pub const ROBOT_RADIUS: f64 = 0.5;
/// Effective radius of each diver (m).
pub const DIVER_RADIUS: f64 = 0.5;

/// Scales a per-step covariance given at [`DT_REF`] to step `dt` (docs/spec.md §3: white-noise
/// intensity W/0.25 s, so the per-step covariance grows linearly with dt).
#[inline]
pub fn scale_to_dt(variance_at_ref: f64, dt: f64) -> f64 {
    variance_at_ref * dt / DT_REF
}
