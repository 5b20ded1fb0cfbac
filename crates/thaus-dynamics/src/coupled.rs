//! The coupled planar 3-DOF hydrodynamic model of the vLBV300 (paper Sec. V-A,
//! eqs. 17–22, Table IV, errata E1 and E2 of docs/spec.md §2), for any valid hull:
//! [`VehicleParams`] holds the coefficients, Table IV ([`VehicleParams::table_iv`]) is one
//! hull among others, and optional linear damping X_u, Y_v, N_r extends eq. 20 (zero for
//! Table IV, the quadratic-only hull of the paper).
//!
//! # State, input and frames (docs/spec.md §1)
//!
//! The state is μ = (ηᵀ, νᵀ)ᵀ = (x, y, ψ, u, v, r): the world pose η = (x, y, ψ)
//! (x north, y east, yaw ψ ∈ [−π, π) positive clockwise from +x toward +y) and the body
//! velocities ν = (u, v, r) (surge, sway, yaw rate). The input is the body force and
//! moment τ = (X, Y, N).
//!
//! # Continuous dynamics (eqs. 17–21)
//!
//! Kinematics, eqs. 17–18 with erratum **E1** (the paper prints the transpose, which maps
//! world to body; with the frame of docs/spec.md §1, ψ = +90° and pure surge must move the vehicle
//! toward +y):
//!
//! ```text
//! η̇ = J(ψ) ν,   J(ψ) = [[cos ψ, −sin ψ, 0],
//!                        [sin ψ,  cos ψ, 0],
//!                        [0,      0,     1]]
//! ```
//!
//! Kinetics, eqs. 19–20, with the diagonal mass matrix (rigid body plus added mass)
//!
//! ```text
//! M = diag(M₁₁, M₂₂, M₃₃) = diag(m − X_u̇, m − Y_v̇, I_z − N_ṙ)
//! ```
//!
//! and damping in Fossen's form D(ν)ν = −(D_L + D_Q(ν))ν, linear plus quadratic, erratum
//! **E2** (the printed "−X_{u|u}|u|" does not oppose motion for u < 0; with negative
//! coefficients the terms X_u u + X_{u|u|}|u|u, … always do):
//!
//! ```text
//! u̇ = ( M₂₂ v r            + X_{u|u|} |u| u + X_u u + X ) / M₁₁
//! v̇ = (−M₁₁ u r            + Y_{v|v|} |v| v + Y_v v + Y ) / M₂₂
//! ṙ = ( (M₁₁ − M₂₂) u v    + N_{r|r|} |r| r + N_r r + N ) / M₃₃
//! ```
//!
//! The linear coefficients X_u, Y_v, N_r are 0 for Table IV (the paper's eq. 20 is the
//! quadratic-only special case). A hull whose three are all zero computes exactly the
//! arithmetic of the quadratic-only model, bit for bit (the linear terms are skipped, not
//! added as zeros), so that the reference trajectories do not move.
//!
//! The Coriolis and centripetal terms are Fossen's 3-DOF rigid-body plus added-mass
//! terms, −C(ν)ν with C = C_RB + C_A. In the yaw equation
//! M₁₁ − M₂₂ = (m − X_u̇) − (m − Y_v̇) = −(X_u̇ − Y_v̇), which is exactly the term the paper
//! prints, so eq. 20's yaw Coriolis term needs no correction. Its sign is fixed by
//! energy: with E = ½νᵀMν,
//!
//! ```text
//! dE/dt = νᵀMν̇ = u·M₂₂vr − v·M₁₁ur + r·(M₁₁ − M₂₂)uv      (= 0, C is skew)
//!               + X_{u|u|}|u|u² + Y_{v|v|}|v|v² + N_{r|r|}|r|r²   (≤ 0)
//!               + X_u u² + Y_v v² + N_r r²                        (≤ 0)
//!               + uX + vY + rN,
//! ```
//!
//! so the Coriolis terms exchange energy between the axes without creating any, the
//! damping (every coefficient ≤ 0, [`VehicleParams::validate`]) only removes it, and with τ = 0 the kinetic energy never increases. The
//! opposite yaw sign would leave 2(M₁₁ − M₂₂)uvr of spurious power. Eq. 21 stacks the
//! two parts as μ̇ = f(μ, τ) + ω ([`CoupledModel::derivative`] is f).
//!
//! # Discrete map (eq. 22, docs/spec.md §4)
//!
//! f_d(μ, τ) is classic fourth-order Runge–Kutta over the step dt with τ held constant
//! (zero-order hold), split into `substeps` RK4 steps of h = dt/substeps, and ψ wrapped
//! into [−π, π) once after the full step:
//!
//! ```text
//! k₁ = f(μ, τ),  k₂ = f(μ + h/2·k₁, τ),  k₃ = f(μ + h/2·k₂, τ),  k₄ = f(μ + h·k₃, τ)
//! μ ← μ + h/6·(k₁ + 2k₂ + 2k₃ + k₄)
//! ```
//!
//! The process noise of eq. 22, μᵢ = f_d(μᵢ₋₁, τᵢ₋₁) + ωᵢ₋₁ with ω ~ 𝒩(0, W), uses the
//! docs/spec.md §3 covariance W = diag(0.2², 0.2², 0.01², 0.1², 0.1², 0.01²) given per step at
//! dt = 0.25 s and scaled linearly with dt (white-noise intensity W/0.25 s).
//!
//! # Exact Jacobians
//!
//! [`CoupledModel::step_with_jacobians`] returns A = ∂f_d/∂μ and B = ∂f_d/∂τ of this
//! discrete map, not of the continuous model times dt (docs/spec.md §4, erratum E5 uses them).
//! They are the chain rule carried through the RK4 stages (forward mode): with the
//! stage states μ₁ = μ, μ₂ = μ + h/2·k₁, μ₃ = μ + h/2·k₂, μ₄ = μ + h·k₃ and their
//! sensitivities Sᵢ = ∂μᵢ/∂(μ₀, τ) (6×9 blocks: S₁ = S, S₂ = S + h/2·K₁, S₃ = S + h/2·K₂,
//! S₄ = S + h·K₃, with S = [I | 0] at the start of the step),
//! Kᵢ = ∂kᵢ/∂(μ₀, τ) = F_μ(μᵢ) Sᵢ + [0 | F_τ], where the nonzero entries of F_μ = ∂f/∂μ are
//!
//! ```text
//! ∂ẋ/∂ψ = −sin ψ·u − cos ψ·v   ∂ẋ/∂u = cos ψ   ∂ẋ/∂v = −sin ψ
//! ∂ẏ/∂ψ =  cos ψ·u − sin ψ·v   ∂ẏ/∂u = sin ψ   ∂ẏ/∂v =  cos ψ      ∂ψ̇/∂r = 1
//! ∂u̇/∂u = (2X_{u|u|}|u| + X_u)/M₁₁   ∂u̇/∂v = M₂₂r/M₁₁  ∂u̇/∂r = M₂₂v/M₁₁
//! ∂v̇/∂u = −M₁₁r/M₂₂            ∂v̇/∂v = (2Y_{v|v|}|v| + Y_v)/M₂₂  ∂v̇/∂r = −M₁₁u/M₂₂
//! ∂ṙ/∂u = (M₁₁−M₂₂)v/M₃₃       ∂ṙ/∂v = (M₁₁−M₂₂)u/M₃₃   ∂ṙ/∂r = (2N_{r|r|}|r| + N_r)/M₃₃
//! ```
//!
//! and F_τ = [0; M⁻¹]; at the end of a substep S ← S + h/6·(K₁ + 2K₂ + 2K₃ + K₄), and
//! substeps chain through S. The derivative of |u|u is 2|u|, continuous, so f is C¹ and
//! the Jacobians exist everywhere (RK4 drops below fourth order only on steps where a
//! velocity crosses zero). The wrap of ψ has derivative 1 wherever it is defined.
//!
//! The structure of f is used by hand: ν̇ does not depend on the pose and nothing
//! depends on (x, y), so the columns of S for x₀ and y₀ stay (e₀, e₁), the column for ψ₀
//! is (∂x/∂ψ₀, ∂y/∂ψ₀, 1, 0, 0, 0) at every stage, and only the six columns for
//! (u₀, v₀, r₀, X, Y, N) are propagated in full, two columns at a time so that each row
//! update is one two-lane SIMD operation. A step with its Jacobians is about a thousand
//! flops on the stack and allocates nothing.
//!
//! # Water current (issue 17; docs/conventions.md §6)
//!
//! A constant, irrotational current v_c = (v_N, v_E) over ground in the world frame
//! ([`CoupledModel::with_current`]) enters as in Fossen (2011, §10.3): damping and added
//! mass act on the velocity relative to the water, ν_r = ν − ν_c, ν_c = R(ψ)ᵀ(v_N, v_E, 0):
//!
//! ```text
//! η̇ = J(ψ) ν,    M ν̇_r + C_RB(ν_r)ν_r + C_A(ν_r)ν_r + D(ν_r)ν_r = τ
//! ```
//!
//! For a constant current M_RB ν̇ + C_RB(ν)ν = M_RB ν̇_r + C_RB(ν_r)ν_r exactly (the
//! rigid-body terms are the world-frame acceleration in body axes, and v_c has none), so
//! every Coriolis term — rigid body **and added mass** — is taken at ν_r: the kinetics
//! are eq. 20 with (u, v) replaced by (u_r, v_r), and r_r = r. In the water-relative
//! variables (η, ν_r) the model is then
//!
//! ```text
//! η̇ = J(ψ) ν_r + (v_N, v_E, 0),    ν̇_r = eq. 20 at ν_r
//! ```
//!
//! — the current is a constant drift of the position and nothing else. This is the form
//! [`CoupledModel::step`] computes (its state's velocities are relative to the water):
//! f_d(μ, τ) + (v_N·dt, v_E·dt, 0, 0, 0, 0), RK4 integrating the constant drift exactly,
//! so A = ∂f_d/∂μ and B = ∂f_d/∂τ are those of still water and ∂f_d/∂v_c = (dt·I₂; 0)
//! ([`CoupledModel::current_jacobian`]). Every structural property above (nothing
//! depends on (x, y), the ψ column, the rotation symmetry the planner uses) still holds.
//! With v_c = 0 it is eq. 20, bit for bit (the drift is skipped, not added as zeros).
//!
//! The simulated truth keeps velocities over ground:
//! [`CoupledModel::step_over_ground`] maps ν → ν_r = ν − ν_c(ψ₀), steps, and maps back
//! with the new heading, ν₁ = ν_r,₁ + ν_c(ψ₁); its exact Jacobians
//! ([`CoupledModel::step_over_ground_with_jacobians`]) are the chain rule through the two
//! changes of variables, with ∂ν_c/∂ψ = (v_c, −u_c) for ν_c = (u_c, v_c):
//!
//! ```text
//! A_g = J_out A J_in,  B_g = J_out B,  C_g = J_out (A ∂ν_r/∂v_c + ∂f_d/∂v_c) + ∂ν₁/∂v_c
//! J_in  = I with rows (u, v) of column ψ set to (−v_c(ψ₀), +u_c(ψ₀))
//! J_out = I with rows (u, v) of column ψ set to (+v_c(ψ₁), −u_c(ψ₁))
//! ∂ν_r/∂v_c = −R(ψ₀)ᵀ on rows (u, v),  ∂ν₁/∂v_c = +R(ψ₁)ᵀ on rows (u, v)
//! ```
//!
//! Energy: with E_r = ½ν_rᵀMν_r, dE_r/dt = ν_rᵀτ − ν_rᵀD(ν_r)ν_r (C skew), so without
//! thrust the energy relative to the water dissipates in a current as in still water
//! ([`CoupledModel::relative_kinetic_energy`]), and the vehicle drifts to ν_r = 0: its
//! velocity over ground tends to the current's.
//!
//! # Input limits and noise
//!
//! [`CoupledModel::saturate`] clamps τ to docs/spec.md §3 limits |X| ≤ 30 N, |Y| ≤ 30 N,
//! |N| ≤ 3 N·m; [`CoupledModel::step`] itself does not saturate (planners and filters
//! linearise the unsaturated map), [`CoupledModel::step_noisy`] does, as the truth
//! simulator needs. Process noise is drawn from any `rand::Rng` (seed a
//! `rand_chacha::ChaCha8Rng` for reproducible runs) through a square-root factor of W
//! computed once when W is set.
//!
//! # Example
//!
//! ```
//! use thaus_dynamics::coupled::{CoupledModel, Input, State};
//!
//! let model = CoupledModel::reference(); // Table IV, dt = 0.25 s, one RK4 substep
//! // Heading +90° (east), surging forward at 0.5 m/s, full forward thrust.
//! let x = State::new(0.0, 0.0, std::f64::consts::FRAC_PI_2, 0.5, 0.0, 0.0);
//! let tau = model.saturate(&Input::new(100.0, 0.0, 0.0));
//! assert_eq!(tau[0], 30.0);
//! let (x1, a, b) = model.step_with_jacobians(&x, &tau);
//! assert!(x1[1] > 0.1 && x1[0].abs() < 1e-12); // toward +y (erratum E1)
//! assert!(a[(1, 3)] > 0.0 && b[(3, 0)] > 0.0);
//! // With no thrust the kinetic energy ½νᵀMν can only decrease.
//! let coast = model.step(&x, &Input::zeros());
//! assert!(model.kinetic_energy(&coast) < model.kinetic_energy(&x));
//! ```

use nalgebra::{Matrix6, Matrix6x2, Matrix6x3, Vector2, Vector3, Vector6};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use thaus_core::{InputError, angle, params, validate};

use crate::channel::{Channel, FirstOrderPlant};
use crate::error::DynamicsError;

/// The state μ = (x, y, ψ, u, v, r): world pose and body velocities.
pub type State = Vector6<f64>;
/// The input τ = (X, Y, N): body force (N) and yaw moment (N·m).
pub type Input = Vector3<f64>;

/// Rigid-body and hydrodynamic coefficients of the planar model (a hull; paper Table IV
/// is [`VehicleParams::table_iv`]).
///
/// Added-mass and damping coefficients use the SNAME sign convention: they are
/// negative for a real vehicle. The linear damping `x_u`, `y_v`, `n_r` is an extension of
/// eq. 20 (0 for Table IV).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleParams {
    /// In-air mass m (kg).
    pub m: f64,
    /// Yaw moment of inertia I_z (kg·m²).
    pub iz: f64,
    /// Surge added mass X_u̇ (kg).
    pub x_udot: f64,
    /// Sway added mass Y_v̇ (kg).
    pub y_vdot: f64,
    /// Yaw added inertia N_ṙ (kg·m²/rad).
    pub n_rdot: f64,
    /// Quadratic surge damping X_{u|u|} (kg/m), ≤ 0.
    pub x_uu: f64,
    /// Quadratic sway damping Y_{v|v|} (kg/m), ≤ 0.
    pub y_vv: f64,
    /// Quadratic yaw damping N_{r|r|} (kg·m²/rad²), ≤ 0.
    pub n_rr: f64,
    /// Linear surge damping X_u (kg/s), ≤ 0.
    pub x_u: f64,
    /// Linear sway damping Y_v (kg/s), ≤ 0.
    pub y_v: f64,
    /// Linear yaw damping N_r (kg·m²/(s·rad)), ≤ 0.
    pub n_r: f64,
}

impl VehicleParams {
    /// The vLBV300 coefficients of paper Table IV (docs/spec.md §3), which has no linear
    /// damping (`x_u`, `y_v`, `n_r` are 0).
    pub fn table_iv() -> Self {
        use params::table_iv as t;
        Self {
            m: t::M,
            iz: t::IZ,
            x_udot: t::X_UDOT,
            y_vdot: t::Y_VDOT,
            n_rdot: t::N_RDOT,
            x_uu: t::X_UU,
            y_vv: t::Y_VV,
            n_rr: t::N_RR,
            x_u: 0.0,
            y_v: 0.0,
            n_r: 0.0,
        }
    }

    /// The diagonal of the mass matrix, (m − X_u̇, m − Y_v̇, I_z − N_ṙ).
    pub fn mass_diagonal(&self) -> Vector3<f64> {
        Vector3::new(
            self.m - self.x_udot,
            self.m - self.y_vdot,
            self.iz - self.n_rdot,
        )
    }

    /// Checks that every coefficient is finite, the mass and inertia are positive, the
    /// mass matrix M is positive definite (effective mass m − X_u̇, m − Y_v̇ and inertia
    /// I_z − N_ṙ > 0) and every damping coefficient, quadratic and linear, is ≤ 0 (so that
    /// damping opposes motion, erratum E2). The error names the first offending field.
    ///
    /// # Errors
    ///
    /// `InputError` naming the first bad field: `m` or `iz` not finite or ≤ 0; `x_udot`, `y_vdot`
    /// or `n_rdot` not finite, or not below `m` (`iz` for `n_rdot`); `x_uu`, `y_vv`, `n_rr`, `x_u`,
    /// `y_v` or `n_r` not finite or > 0. `NotFinite` for a NaN or infinite value, `OutOfRange`
    /// otherwise.
    pub fn validate(&self) -> Result<(), InputError> {
        validate::positive("m", self.m)?;
        validate::positive("iz", self.iz)?;
        let added = [
            ("x_udot", self.x_udot, self.m),
            ("y_vdot", self.y_vdot, self.m),
        ];
        for (field, value, rigid) in added {
            validate::finite(field, value)?;
            if rigid - value <= 0.0 {
                return Err(validate::out_of_range(
                    field,
                    value,
                    &format!("< m = {rigid} (the effective mass m − {field} must be > 0)"),
                ));
            }
        }
        validate::finite("n_rdot", self.n_rdot)?;
        if self.iz - self.n_rdot <= 0.0 {
            return Err(validate::out_of_range(
                "n_rdot",
                self.n_rdot,
                &format!(
                    "< iz = {} (the effective inertia iz − n_rdot must be > 0)",
                    self.iz
                ),
            ));
        }
        for (field, value) in [
            ("x_uu", self.x_uu),
            ("y_vv", self.y_vv),
            ("n_rr", self.n_rr),
            ("x_u", self.x_u),
            ("y_v", self.y_v),
            ("n_r", self.n_r),
        ] {
            validate::finite(field, value)?;
            if value > 0.0 {
                return Err(validate::out_of_range(
                    field,
                    value,
                    "<= 0 (damping must oppose motion)",
                ));
            }
        }
        Ok(())
    }

    /// The decoupled channel of this hull along `channel` (surge u, sway v or yaw r), in
    /// force units. Along one axis alone (the other two velocities zero, so the Coriolis
    /// terms vanish) the kinetics reduce to M_jj ν̇ = D_j ν + D_jj|ν|ν + τ_j, which without
    /// quadratic damping is the first-order plant b/(s + a) of the S1 channels with
    /// b = 1/M_jj (per N, or per N·m for yaw) and a = −D_j/M_jj, D_j the linear damping
    /// (`x_u`, `y_v`, `n_r`). With quadratic damping it is the linearisation at rest.
    ///
    /// # Errors
    ///
    /// [`DynamicsError::Input`] naming the channel's linear-damping field (`x_u`, `y_v` or
    /// `n_r`) when it is 0 (at rest the channel is then an integrator, with no first-order
    /// plant) or the hull fails [`VehicleParams::validate`].
    pub fn channel_plant(&self, channel: Channel) -> Result<FirstOrderPlant, DynamicsError> {
        self.validate()?;
        let j = channel.index();
        let (field, d) = [("x_u", self.x_u), ("y_v", self.y_v), ("n_r", self.n_r)][j];
        if d == 0.0 {
            return Err(validate::out_of_range(
                field,
                d,
                "< 0 (without linear damping the channel at rest is an integrator, not a \
                 first-order plant)",
            )
            .into());
        }
        let m = self.mass_diagonal()[j];
        FirstOrderPlant::new(1.0 / m, -d / m)
    }
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self::table_iv()
    }
}

/// Coefficients of f precomputed from the parameters, so the hot loop has no division.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Coeffs {
    /// M⁻¹ diagonal: the input gains of u̇, v̇, ṙ.
    inv_m: [f64; 3],
    /// M₂₂/M₁₁ (surge Coriolis).
    a_vr: f64,
    /// −M₁₁/M₂₂ (sway Coriolis).
    b_ur: f64,
    /// (M₁₁ − M₂₂)/M₃₃ (yaw Coriolis).
    c_uv: f64,
    /// X_{u|u|}/M₁₁, Y_{v|v|}/M₂₂, N_{r|r|}/M₃₃.
    damp: [f64; 3],
    /// X_u/M₁₁, Y_v/M₂₂, N_r/M₃₃.
    lin: [f64; 3],
    /// Whether any linear damping is non-zero; without, the linear terms are skipped so
    /// that the quadratic-only hull computes exactly as eq. 20 (bit for bit).
    linear: bool,
}

impl Coeffs {
    fn new(p: &VehicleParams) -> Self {
        let md = p.mass_diagonal();
        Self {
            inv_m: [1.0 / md[0], 1.0 / md[1], 1.0 / md[2]],
            a_vr: md[1] / md[0],
            b_ur: -md[0] / md[1],
            c_uv: (md[0] - md[1]) / md[2],
            damp: [p.x_uu / md[0], p.y_vv / md[1], p.n_rr / md[2]],
            lin: [p.x_u / md[0], p.y_v / md[1], p.n_r / md[2]],
            linear: p.x_u != 0.0 || p.y_v != 0.0 || p.n_r != 0.0,
        }
    }

    /// `s` plus the linear damping term of kinetic row `j` at the velocity `nu`, or `s`
    /// itself for a hull without linear damping (no `+ 0.0`, which would turn a −0 into
    /// +0 and so differ from eq. 20 in the last bit).
    #[inline(always)]
    fn plus_linear(&self, j: usize, s: f64, nu: f64) -> f64 {
        if self.linear { s + self.lin[j] * nu } else { s }
    }

    /// `s` plus the linear damping's derivative of kinetic row `j` (as [`Self::plus_linear`]).
    #[inline(always)]
    fn plus_linear_rate(&self, j: usize, s: f64) -> f64 {
        if self.linear { s + self.lin[j] } else { s }
    }
}

/// F_μ at one RK4 stage, by its nonzero entries (see the module docs); ∂ψ̇/∂r = 1.
#[derive(Debug, Clone, Copy)]
struct StageJac {
    /// ∂(ẋ, ẏ)/∂(ψ, u, v).
    kin: [[f64; 3]; 2],
    /// ∂(u̇, v̇, ṙ)/∂(u, v, r).
    kinetic: [[f64; 3]; 3],
}

/// Two tangent (sensitivity) columns side by side: each row update is then one
/// two-lane SIMD operation, and a column pair's six rows fit in registers.
type Pair = [f64; 2];

/// A tangent pair, rows (x, y, ψ, u, v, r).
type Tangent = [Pair; 6];

/// `g · (a, b, c)` for a pair of columns.
#[inline(always)]
fn dot3(g: &[f64; 3], a: &Pair, b: &Pair, c: &Pair) -> Pair {
    std::array::from_fn(|l| g[0] * a[l] + g[1] * b[l] + g[2] * c[l])
}

/// K = F_μ·s + [0; 0; 0; b]: the tangent of a stage derivative, with `b` the direct
/// input term M⁻¹·∂τ of the pair's columns.
#[inline(always)]
fn stage_tangent(j: &StageJac, s: &Tangent, b: &[Pair; 3]) -> Tangent {
    let [_, _, sp, su, sv, sr] = s;
    let mut k = [
        dot3(&j.kin[0], sp, su, sv),
        dot3(&j.kin[1], sp, su, sv),
        *sr,
        dot3(&j.kinetic[0], su, sv, sr),
        dot3(&j.kinetic[1], su, sv, sr),
        dot3(&j.kinetic[2], su, sv, sr),
    ];
    for i in 0..3 {
        for l in 0..2 {
            k[3 + i][l] += b[i][l];
        }
    }
    k
}

/// `t + c·k`, row by row.
#[inline(always)]
fn tangent_axpy(t: &Tangent, c: f64, k: &Tangent) -> Tangent {
    std::array::from_fn(|i| std::array::from_fn(|l| t[i][l] + c * k[i][l]))
}

/// Carries a tangent pair through one RK4 substep of length `h` whose stage Jacobians
/// are `jac` (forward-mode chain rule, the same combination as the state update).
#[inline(always)]
fn propagate_tangent(jac: &[StageJac; 4], h: f64, t: &mut Tangent, b: &[Pair; 3]) {
    let k1 = stage_tangent(&jac[0], t, b);
    let k2 = stage_tangent(&jac[1], &tangent_axpy(t, 0.5 * h, &k1), b);
    let k3 = stage_tangent(&jac[2], &tangent_axpy(t, 0.5 * h, &k2), b);
    let k4 = stage_tangent(&jac[3], &tangent_axpy(t, h, &k3), b);
    let w = h / 6.0;
    for i in 0..6 {
        for l in 0..2 {
            t[i][l] += w * (k1[i][l] + 2.0 * (k2[i][l] + k3[i][l]) + k4[i][l]);
        }
    }
}

/// The coupled planar model with its discretisation, input limits and process noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoupledModel {
    params: VehicleParams,
    k: Coeffs,
    dt: f64,
    substeps: usize,
    /// dt / substeps.
    h: f64,
    tau_max: Input,
    w: Matrix6<f64>,
    /// A square root of W: `w_sqrt · w_sqrtᵀ = W`.
    w_sqrt: Matrix6<f64>,
    /// The water current v_c (world frame, north and east, m/s); zero unless set.
    current: Vector2<f64>,
    /// Whether `current` is non-zero: without, no current arithmetic is done, so that
    /// still water computes exactly as before (bit for bit).
    has_current: bool,
}

impl CoupledModel {
    /// A model with the given coefficients, step `dt` (s) and `substeps` RK4 steps per
    /// step. The process noise is docs/spec.md §3 W scaled to `dt` (linearly, W·dt/0.25 s)
    /// and the input limits are those of docs/spec.md §3.
    ///
    /// # Errors
    /// [`DynamicsError::Input`] naming the field and value when the parameters fail
    /// [`VehicleParams::validate`], `dt` is not finite and positive, or `substeps` is 0.
    pub fn new(params: VehicleParams, dt: f64, substeps: usize) -> Result<Self, DynamicsError> {
        params.validate()?;
        validate::positive("dt", dt)?;
        if substeps == 0 {
            return Err(validate::out_of_range("substeps", 0.0, ">= 1").into());
        }
        let w_diag = Vector6::from_iterator(
            params::ROBOT_W_STD
                .iter()
                .map(|s| params::scale_to_dt(s * s, dt)),
        );
        let w = Matrix6::from_diagonal(&w_diag);
        Ok(Self {
            params,
            k: Coeffs::new(&params),
            dt,
            substeps,
            h: dt / substeps as f64,
            tau_max: Input::from(params::TAU_MAX),
            w,
            w_sqrt: Matrix6::from_diagonal(&w_diag.map(f64::sqrt)),
            current: Vector2::zeros(),
            has_current: false,
        })
    }

    /// The same model in a constant water current `current` = v_c = (north, east) over
    /// ground, m/s (see the module docs, "Water current"): the state's velocities ν are
    /// then relative to the water and the position drifts by v_c, so [`Self::step`]
    /// returns f_d(μ, τ) + (v_c·dt, 0, 0, 0, 0) and A, B do not change. A zero current
    /// is still water, bit for bit.
    ///
    /// # Errors
    /// [`DynamicsError::Input`] naming `current[0]` or `current[1]` when a component is
    /// not finite.
    pub fn with_current(mut self, current: Vector2<f64>) -> Result<Self, DynamicsError> {
        validate::finite("current[0]", current.x)?;
        validate::finite("current[1]", current.y)?;
        self.current = current;
        self.has_current = current.x != 0.0 || current.y != 0.0;
        Ok(self)
    }

    /// The water current v_c (north, east; m/s), zero in still water.
    pub fn current(&self) -> Vector2<f64> {
        self.current
    }

    /// The current in the body frame at heading `psi`, ν_c = R(ψ)ᵀ v_c = (u_c, v_c), the
    /// third (yaw) component 0.
    #[inline]
    pub fn body_current(&self, psi: f64) -> Vector3<f64> {
        let (s, c) = psi.sin_cos();
        let (n, e) = (self.current.x, self.current.y);
        Vector3::new(c * n + s * e, -s * n + c * e, 0.0)
    }

    /// The state with its velocities over ground ν turned into velocities relative to
    /// the water, ν_r = ν − R(ψ)ᵀ v_c (the identity in still water).
    #[inline]
    pub fn water_relative(&self, x: &State) -> State {
        let mut r = *x;
        if self.has_current {
            let c = self.body_current(x[2]);
            r[3] -= c[0];
            r[4] -= c[1];
        }
        r
    }

    /// The inverse of [`Self::water_relative`]: ν = ν_r + R(ψ)ᵀ v_c.
    #[inline]
    pub fn over_ground(&self, x: &State) -> State {
        let mut g = *x;
        if self.has_current {
            let c = self.body_current(x[2]);
            g[3] += c[0];
            g[4] += c[1];
        }
        g
    }

    /// ∂f_d/∂v_c of [`Self::step`] (water-relative velocities): (dt·I₂; 0), exactly, for
    /// the position drifts by v_c·dt and nothing else depends on v_c.
    pub fn current_jacobian(&self) -> Matrix6x2<f64> {
        let mut c = Matrix6x2::zeros();
        c[(0, 0)] = self.dt;
        c[(1, 1)] = self.dt;
        c
    }

    /// One step of the model with the velocities **over ground** (the simulated truth's
    /// state): ν → ν_r at the start, [`Self::step`] in the water-relative variables, and
    /// ν_r → ν with the new heading. In still water it is [`Self::step`], bit for bit.
    #[inline]
    pub fn step_over_ground(&self, x: &State, tau: &Input) -> State {
        if !self.has_current {
            return self.step(x, tau);
        }
        self.over_ground(&self.step(&self.water_relative(x), tau))
    }

    /// [`Self::step_over_ground`] with its exact Jacobians A = ∂/∂μ, B = ∂/∂τ and
    /// C = ∂/∂v_c, by the chain rule through the two changes of variables (module docs,
    /// "Water current").
    pub fn step_over_ground_with_jacobians(
        &self,
        x: &State,
        tau: &Input,
    ) -> (State, Matrix6<f64>, Matrix6x3<f64>, Matrix6x2<f64>) {
        let xr = self.water_relative(x);
        let (yr, ar, br) = self.step_with_jacobians(&xr, tau);
        let y = self.over_ground(&yr);
        // ∂ν_c/∂ψ = (v_c, −u_c) for ν_c = (u_c, v_c).
        let c0 = self.body_current(x[2]);
        let c1 = self.body_current(yr[2]);
        let mut j_in = Matrix6::identity();
        j_in[(3, 2)] = -c0[1];
        j_in[(4, 2)] = c0[0];
        let mut j_out = Matrix6::identity();
        j_out[(3, 2)] = c1[1];
        j_out[(4, 2)] = -c1[0];
        let rot_t = |psi: f64| {
            let (s, c) = psi.sin_cos();
            nalgebra::Matrix2::new(c, s, -s, c)
        };
        // ∂ν_r/∂v_c = −R(ψ₀)ᵀ at the start; ∂ν/∂v_c = +R(ψ₁)ᵀ at the end.
        let mut in_v = Matrix6x2::zeros();
        in_v.fixed_view_mut::<2, 2>(3, 0).copy_from(&(-rot_t(x[2])));
        let mut out_v = Matrix6x2::zeros();
        out_v.fixed_view_mut::<2, 2>(3, 0).copy_from(&rot_t(yr[2]));
        let a = j_out * ar * j_in;
        let b = j_out * br;
        let c = j_out * (ar * in_v + self.current_jacobian()) + out_v;
        (y, a, b, c)
    }

    /// The reference model: Table IV, dt = 0.25 s, one RK4 substep, docs/spec.md §3 W and limits.
    pub fn reference() -> Self {
        // The Table IV and docs/spec.md §3 constants pass validation (a unit test checks it), so
        // this cannot fail.
        Self::new(VehicleParams::table_iv(), params::DT_REF, 1)
            .expect("Table IV parameters are valid")
    }

    /// The same model with input limits |τⱼ| ≤ `tau_max[j]`.
    ///
    /// # Errors
    /// [`DynamicsError::Input`] if a limit is not finite and positive (field `tau_max[j]`).
    pub fn with_tau_max(mut self, tau_max: Input) -> Result<Self, DynamicsError> {
        for (j, t) in tau_max.iter().enumerate() {
            validate::positive(&format!("tau_max[{j}]"), *t)?;
        }
        self.tau_max = tau_max;
        Ok(self)
    }

    /// The same model with process-noise covariance `w`, per step at this model's dt
    /// (no further scaling is applied).
    ///
    /// # Errors
    /// [`DynamicsError::Input`] if `w` is not finite, symmetric and positive
    /// semi-definite (field `process_noise`).
    pub fn with_process_noise(mut self, w: Matrix6<f64>) -> Result<Self, DynamicsError> {
        validate::psd("process_noise", &w)?;
        let w = (w + w.transpose()) * 0.5;
        self.w_sqrt = match w.cholesky() {
            Some(c) => c.unpack(),
            // A singular (semi-definite) W has no Cholesky factor; the eigen square root
            // Q·√Λ serves the same purpose, with tiny negative round-off clipped to zero.
            None => {
                let e = w.symmetric_eigen();
                e.eigenvectors * Matrix6::from_diagonal(&e.eigenvalues.map(|l| l.max(0.0).sqrt()))
            }
        };
        self.w = w;
        Ok(self)
    }

    /// The vehicle coefficients.
    pub fn params(&self) -> &VehicleParams {
        &self.params
    }

    /// The discrete step dt (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The number of RK4 substeps per step.
    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// The input limits (X, Y, N).
    pub fn tau_max(&self) -> Input {
        self.tau_max
    }

    /// The process-noise covariance W per step.
    pub fn process_noise(&self) -> &Matrix6<f64> {
        &self.w
    }

    /// f(μ, τ): the continuous dynamics of eq. 21 without noise (errata E1, E2).
    #[inline(always)]
    pub fn derivative(&self, x: &State, tau: &Input) -> State {
        let k = &self.k;
        let (s, c) = x[2].sin_cos();
        let (u, v, r) = (x[3], x[4], x[5]);
        let mut f = State::new(
            c * u - s * v,
            s * u + c * v,
            r,
            k.plus_linear(0, k.a_vr * v * r + k.damp[0] * u.abs() * u, u) + k.inv_m[0] * tau[0],
            k.plus_linear(1, k.b_ur * u * r + k.damp[1] * v.abs() * v, v) + k.inv_m[1] * tau[1],
            k.plus_linear(2, k.c_uv * u * v + k.damp[2] * r.abs() * r, r) + k.inv_m[2] * tau[2],
        );
        if self.has_current {
            f[0] += self.current.x;
            f[1] += self.current.y;
        }
        f
    }

    /// ∂f/∂μ and ∂f/∂τ of the continuous dynamics at (μ, τ).
    pub fn derivative_jacobians(&self, x: &State, tau: &Input) -> (Matrix6<f64>, Matrix6x3<f64>) {
        let _ = tau; // f is affine in τ, so neither Jacobian depends on it.
        let k = &self.k;
        let (s, c) = x[2].sin_cos();
        let (u, v, r) = (x[3], x[4], x[5]);
        let mut fx = Matrix6::zeros();
        fx[(0, 2)] = -s * u - c * v;
        fx[(0, 3)] = c;
        fx[(0, 4)] = -s;
        fx[(1, 2)] = c * u - s * v;
        fx[(1, 3)] = s;
        fx[(1, 4)] = c;
        fx[(2, 5)] = 1.0;
        fx[(3, 3)] = k.plus_linear_rate(0, 2.0 * k.damp[0] * u.abs());
        fx[(3, 4)] = k.a_vr * r;
        fx[(3, 5)] = k.a_vr * v;
        fx[(4, 3)] = k.b_ur * r;
        fx[(4, 4)] = k.plus_linear_rate(1, 2.0 * k.damp[1] * v.abs());
        fx[(4, 5)] = k.b_ur * u;
        fx[(5, 3)] = k.c_uv * v;
        fx[(5, 4)] = k.c_uv * u;
        fx[(5, 5)] = k.plus_linear_rate(2, 2.0 * k.damp[2] * r.abs());
        let mut fu = Matrix6x3::zeros();
        for j in 0..3 {
            fu[(3 + j, j)] = k.inv_m[j];
        }
        (fx, fu)
    }

    /// f(μ, τ) and the nonzero entries of F_μ(μ), sharing one sin/cos.
    #[inline(always)]
    fn derivative_and_jacobian(&self, x: &State, tau: &Input) -> (State, StageJac) {
        let k = &self.k;
        let (sn, cs) = x[2].sin_cos();
        let (u, v, r) = (x[3], x[4], x[5]);
        let (au, av, ar) = (u.abs(), v.abs(), r.abs());
        let f = State::new(
            cs * u - sn * v,
            sn * u + cs * v,
            r,
            k.plus_linear(0, k.a_vr * v * r + k.damp[0] * au * u, u) + k.inv_m[0] * tau[0],
            k.plus_linear(1, k.b_ur * u * r + k.damp[1] * av * v, v) + k.inv_m[1] * tau[1],
            k.plus_linear(2, k.c_uv * u * v + k.damp[2] * ar * r, r) + k.inv_m[2] * tau[2],
        );
        let jac = StageJac {
            kin: [[-sn * u - cs * v, cs, -sn], [cs * u - sn * v, sn, cs]],
            kinetic: [
                [
                    k.plus_linear_rate(0, 2.0 * k.damp[0] * au),
                    k.a_vr * r,
                    k.a_vr * v,
                ],
                [
                    k.b_ur * r,
                    k.plus_linear_rate(1, 2.0 * k.damp[1] * av),
                    k.b_ur * u,
                ],
                [
                    k.c_uv * v,
                    k.c_uv * u,
                    k.plus_linear_rate(2, 2.0 * k.damp[2] * ar),
                ],
            ],
        };
        (f, jac)
    }

    /// f_d(μ, τ): RK4 over dt with τ held constant, in `substeps` steps, ψ wrapped into
    /// [−π, π). τ is used as given (see [`CoupledModel::saturate`]).
    #[inline]
    pub fn step(&self, x: &State, tau: &Input) -> State {
        let h = self.h;
        let mut x = *x;
        for _ in 0..self.substeps {
            let k1 = self.derivative_still(&x, tau);
            let k2 = self.derivative_still(&(x + k1 * (0.5 * h)), tau);
            let k3 = self.derivative_still(&(x + k2 * (0.5 * h)), tau);
            let k4 = self.derivative_still(&(x + k3 * h), tau);
            x += (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
        }
        x[2] = angle::wrap(x[2]);
        self.drift(&mut x);
        x
    }

    /// Adds the current's drift v_c·dt to the position (nothing in still water). The
    /// drift is constant, so RK4 integrates it exactly and adding it after the step is
    /// the same map.
    #[inline(always)]
    fn drift(&self, x: &mut State) {
        if self.has_current {
            x[0] += self.current.x * self.dt;
            x[1] += self.current.y * self.dt;
        }
    }

    /// f without the current's drift.
    #[inline(always)]
    fn derivative_still(&self, x: &State, tau: &Input) -> State {
        let k = &self.k;
        let (s, c) = x[2].sin_cos();
        let (u, v, r) = (x[3], x[4], x[5]);
        State::new(
            c * u - s * v,
            s * u + c * v,
            r,
            k.plus_linear(0, k.a_vr * v * r + k.damp[0] * u.abs() * u, u) + k.inv_m[0] * tau[0],
            k.plus_linear(1, k.b_ur * u * r + k.damp[1] * v.abs() * v, v) + k.inv_m[1] * tau[1],
            k.plus_linear(2, k.c_uv * u * v + k.damp[2] * r.abs() * r, r) + k.inv_m[2] * tau[2],
        )
    }

    /// f_d(μ, τ) with its exact Jacobians A = ∂f_d/∂μ and B = ∂f_d/∂τ (the chain rule
    /// through the RK4 stages and substeps; see the module docs).
    #[inline]
    pub fn step_with_jacobians(
        &self,
        x: &State,
        tau: &Input,
    ) -> (State, Matrix6<f64>, Matrix6x3<f64>) {
        let h = self.h;
        let im = self.k.inv_m;
        let mut x = *x;
        // The six general columns (u₀, v₀ | r₀, X | Y, N) as three pairs, starting from
        // [I | 0]; `b` is each pair's direct input term M⁻¹·∂τ.
        let mut cols: [Tangent; 3] = [[[0.0; 2]; 6]; 3];
        cols[0][3][0] = 1.0;
        cols[0][4][1] = 1.0;
        cols[1][5][0] = 1.0;
        let b: [[Pair; 3]; 3] = [
            [[0.0; 2]; 3],
            [[0.0, im[0]], [0.0; 2], [0.0; 2]],
            [[0.0; 2], [im[1], 0.0], [0.0, im[2]]],
        ];
        // ∂(x, y)/∂ψ₀; the rest of the ψ₀ column is (1, 0, 0, 0) at every stage.
        let mut p_psi = [0.0; 2];
        for _ in 0..self.substeps {
            let (k1, j1) = self.derivative_and_jacobian(&x, tau);
            let (k2, j2) = self.derivative_and_jacobian(&(x + k1 * (0.5 * h)), tau);
            let (k3, j3) = self.derivative_and_jacobian(&(x + k2 * (0.5 * h)), tau);
            let (k4, j4) = self.derivative_and_jacobian(&(x + k3 * h), tau);
            x += (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
            let jac = [j1, j2, j3, j4];
            for (t, b) in cols.iter_mut().zip(&b) {
                propagate_tangent(&jac, h, t, b);
            }
            for (i, p) in p_psi.iter_mut().enumerate() {
                *p += h / 6.0 * (j1.kin[i][0] + 2.0 * (j2.kin[i][0] + j3.kin[i][0]) + j4.kin[i][0]);
            }
        }
        x[2] = angle::wrap(x[2]);
        self.drift(&mut x);
        let col = |c: usize, i: usize| cols[c / 2][i][c % 2];
        let a = Matrix6::from_fn(|i, j| match j {
            0 | 1 => f64::from(u8::from(i == j)),
            2 => match i {
                0 | 1 => p_psi[i],
                2 => 1.0,
                _ => 0.0,
            },
            _ => col(j - 3, i),
        });
        let b = Matrix6x3::from_fn(|i, j| col(3 + j, i));
        (x, a, b)
    }

    /// τ with each component clamped to ±`tau_max` (docs/spec.md §3 limits by default).
    #[inline]
    pub fn saturate(&self, tau: &Input) -> Input {
        tau.zip_map(&self.tau_max, |t, m| t.clamp(-m, m))
    }

    /// A draw ω ~ 𝒩(0, W). Adding it to a state can push ψ out of [−π, π); use
    /// [`CoupledModel::step_noisy`] or re-wrap ψ with [`thaus_core::angle::wrap`].
    pub fn sample_process_noise<R: Rng + ?Sized>(&self, rng: &mut R) -> State {
        let z = State::from_fn(|_, _| StandardNormal.sample(rng));
        self.w_sqrt * z
    }

    /// One step of the truth model, eq. 22: f_d(μ, sat(τ)) + ω with ω ~ 𝒩(0, W), ψ
    /// wrapped into [−π, π).
    pub fn step_noisy<R: Rng + ?Sized>(&self, x: &State, tau: &Input, rng: &mut R) -> State {
        let mut next = self.step(x, &self.saturate(tau)) + self.sample_process_noise(rng);
        next[2] = angle::wrap(next[2]);
        next
    }

    /// The kinetic energy ½νᵀMν (J), which damping (linear and quadratic) can only decrease.
    /// In a current it is the energy relative to the water when `x` holds water-relative
    /// velocities (the state of [`Self::step`]); for velocities over ground use
    /// [`Self::relative_kinetic_energy`].
    #[inline]
    pub fn kinetic_energy(&self, x: &State) -> f64 {
        let md = self.params.mass_diagonal();
        0.5 * (md[0] * x[3] * x[3] + md[1] * x[4] * x[4] + md[2] * x[5] * x[5])
    }

    /// The kinetic energy relative to the water ½ν_rᵀMν_r of a state with velocities over
    /// ground (J): without thrust it can only decrease, in a current as in still water.
    #[inline]
    pub fn relative_kinetic_energy(&self, x: &State) -> f64 {
        self.kinetic_energy(&self.water_relative(x))
    }
}

impl Default for CoupledModel {
    fn default() -> Self {
        Self::reference()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use thaus_core::testing::assert_close;

    #[test]
    fn reference_is_valid_and_scales_w() {
        let m = CoupledModel::reference();
        assert_eq!(m.dt(), 0.25);
        assert_eq!(m.substeps(), 1);
        assert_close(0.2 * 0.2, m.process_noise()[(0, 0)], 1e-15, 0.0);
        let half = CoupledModel::new(VehicleParams::table_iv(), 0.125, 2).unwrap();
        assert_close(0.5 * 0.01 * 0.01, half.process_noise()[(5, 5)], 1e-15, 0.0);
        assert_eq!(m.tau_max(), Input::new(30.0, 30.0, 3.0));
    }

    /// The symmetry the planner's covariance gradient relies on (`thaus-rhc`, eval.rs):
    /// nothing depends on (x, y), and turning ψ₀ by θ turns the position rows of A (the
    /// ψ and velocity columns) and of B by R(θ), leaving every other entry — for any
    /// number of substeps.
    #[test]
    fn jacobians_are_invariant_to_translation_and_turn_with_the_heading() {
        for substeps in [1, 3] {
            let m = CoupledModel::new(VehicleParams::table_iv(), 0.25, substeps).unwrap();
            let x = State::new(0.3, -0.2, 2.1, 0.4, -0.7, 1.3);
            let tau = Input::new(13.0, -20.0, 1.5);
            let (_, a, b) = m.step_with_jacobians(&x, &tau);
            let mut moved = x;
            moved[0] += 4.0;
            moved[1] -= 7.0;
            let (_, am, bm) = m.step_with_jacobians(&moved, &tau);
            assert_eq!((a, b), (am, bm), "translation changed the Jacobians");
            for theta in [0.4, -2.5, 3.0] {
                let mut turned = x;
                turned[2] = angle::wrap(x[2] + theta);
                let (_, at, bt) = m.step_with_jacobians(&turned, &tau);
                let (c, s) = (theta.cos(), theta.sin());
                let rot = |v0: f64, v1: f64| (c * v0 - s * v1, s * v0 + c * v1);
                for j in 0..6 {
                    let (r0, r1) = if j < 2 {
                        (a[(0, j)], a[(1, j)])
                    } else {
                        rot(a[(0, j)], a[(1, j)])
                    };
                    assert_close(r0, at[(0, j)], 1e-12, 1e-12);
                    assert_close(r1, at[(1, j)], 1e-12, 1e-12);
                    for i in 2..6 {
                        assert_close(a[(i, j)], at[(i, j)], 1e-12, 1e-12);
                    }
                }
                for j in 0..3 {
                    let (r0, r1) = rot(b[(0, j)], b[(1, j)]);
                    assert_close(r0, bt[(0, j)], 1e-12, 1e-12);
                    assert_close(r1, bt[(1, j)], 1e-12, 1e-12);
                    for i in 2..6 {
                        assert_close(b[(i, j)], bt[(i, j)], 1e-12, 1e-12);
                    }
                }
            }
        }
    }

    #[test]
    fn sparse_stage_jacobian_matches_dense_jacobian() {
        let m = CoupledModel::reference();
        let x = State::new(0.3, -0.2, 2.1, 0.4, -0.7, 1.3);
        let tau = Input::new(3.0, -2.0, 0.5);
        let (f, j) = m.derivative_and_jacobian(&x, &tau);
        let (fx, fu) = m.derivative_jacobians(&x, &tau);
        assert_eq!(f, m.derivative(&x, &tau));
        let mut dense = Matrix6::zeros();
        for i in 0..2 {
            for c in 0..3 {
                dense[(i, 2 + c)] = j.kin[i][c];
            }
        }
        dense[(2, 5)] = 1.0;
        for i in 0..3 {
            for c in 0..3 {
                dense[(3 + i, 3 + c)] = j.kinetic[i][c];
            }
        }
        // Also the structure the tangent propagation relies on: nothing depends on
        // (x, y), and ψ̇, ν̇ do not depend on ψ.
        assert_eq!(dense, fx);
        // The input enters only through M⁻¹ on the velocity rows.
        let im = m.k.inv_m;
        assert_eq!(
            fu.fixed_rows::<3>(3).into_owned(),
            nalgebra::Matrix3::from_diagonal(&Vector3::from(im))
        );
        assert_eq!(fu.fixed_rows::<3>(0).amax(), 0.0);
        // One tangent step from [e_u, e_v] over a tiny h moves like I + h·F_μ.
        let mut t: Tangent = [[0.0; 2]; 6];
        t[3][0] = 1.0;
        t[4][1] = 1.0;
        propagate_tangent(&[j; 4], 1e-8, &mut t, &[[0.0; 2]; 3]);
        for i in 0..6 {
            assert!((t[i][0] - (f64::from(u8::from(i == 3)) + 1e-8 * fx[(i, 3)])).abs() < 1e-15);
            assert!((t[i][1] - (f64::from(u8::from(i == 4)) + 1e-8 * fx[(i, 4)])).abs() < 1e-15);
        }
    }
}
