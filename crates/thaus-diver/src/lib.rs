//! Diver motion models of THAUS (paper Sec. V-B, docs/spec.md §1, §3, §4), and the
//! swimmer, a realistic truth model of a diver (issue 17).
//!
//! The state of a diver is x^D = (x, y, ẋ, ẏ) in the world frame of docs/spec.md §1 (x north,
//! y east); the robot measures the diver's position.
//!
//! # Constant velocity (paper eqs. 24–25)
//!
//! ```text
//! x^D_i = A_D x^D_{i−1} + F_D ω^D_{i−1},   ω^D ~ 𝒩(0, W_D)
//! y^D_i = C_D x^D_i + γ^D_i,               γ^D ~ 𝒩(0, V_D)
//!
//!       ⎡1 0 Δt 0 ⎤
//! A_D = ⎢0 1 0  Δt⎥    F_D = ⎡0₂ₓ₂⎤    C_D = [I₂ₓ₂ 0₂ₓ₂]
//!       ⎢0 0 1  0 ⎥          ⎣I₂ₓ₂⎦
//!       ⎣0 0 0  1 ⎦
//! ```
//!
//! with Δt = dt (docs/spec.md §4). The disturbance acts on the velocity, so the per-step process
//! covariance of the state is F_D W_D F_Dᵀ, and a belief propagates as
//! Σ_{i} = A_D Σ_{i−1} A_Dᵀ + F_D W_D F_Dᵀ (erratum E5: the discrete form).
//!
//! # Stationary, working diver
//!
//! The mean position is fixed and the velocity is zero:
//!
//! ```text
//! x^D_i = diag(1, 1, 0, 0)·x^D_{i−1} + [I₂; 0₂]·ε_{i−1},   ε ~ 𝒩(0, J).
//! ```
//!
//! The position jitter J is the small random motion of a diver at work; by default
//! J = 0.25²·W_D per step at 0.25 s (the position spread one step of the
//! constant-velocity disturbance produces, 2.5 cm; a random walk, so 0.39 m after 60 s),
//! and J = 0 keeps the diver exactly still ([`Stationary::still`]).
//!
//! # Goal-directed diver (the paper's planned extension)
//!
//! The velocity relaxes toward a nominal speed aimed at a goal g:
//!
//! ```text
//! ṗ = v,   v̇ = (v_des(p) − v)/T + noise,
//! v_des(p) = v_nom·σ(d/r)·(g − p)/d,   d = ‖g − p‖,   σ(u) = u(2 − u) for u < 1, 1 for u ≥ 1,
//! ```
//!
//! so the desired speed is v_nom outside the arrival radius r and falls smoothly (C¹) to
//! zero at the goal. The discrete map holds v_des at its start-of-step value and solves
//! the relaxation exactly, α = e^(−dt/T):
//!
//! ```text
//! v_i = v_des + α·(v_{i−1} − v_des)
//! p_i = p_{i−1} + dt·v_des + T(1 − α)·(v_{i−1} − v_des)
//! ```
//!
//! plus F_D ω^D as above. The map is nonlinear; [`DiverModel::jacobian`] is its exact
//! analytic Jacobian, which is what an EKF needs, and [`DiverModel::linearize`] gives the
//! "linear prediction matrices" about a state. As T → ∞ the map becomes A_D exactly.
//!
//! # Swimmer (a truth model, issue 17)
//!
//! The simulated truth of a diver who swims like a diver, for closed-loop runs in which
//! the planners keep the constant-velocity model (a model mismatch, as on a real site).
//! Its state is the position p, the speed s, the heading θ and a wandering turn rate
//! ω_w ([`SwimmerState`]); its diver state is (p, s·cos θ, s·sin θ). Continuous model:
//!
//! ```text
//! ds   = −(s − μ)/T_s dt + σ_s √(2/T_s) dB_s            speed: Ornstein–Uhlenbeck about cruise μ
//! dω_w = −ω_w/T_ω dt   + σ_ω √(2/T_ω) dB_ω            wandering turn rate: Ornstein–Uhlenbeck about 0
//! θ̇    = ω = sat_{ω_max}(ω_w + ω_a(p, θ))             turn rate, bounded
//! ṗ    = s·(cos θ, sin θ)
//! ```
//!
//! with σ_s, σ_ω the stationary standard deviations and T_s, T_ω the correlation times.
//! Over a step dt the Ornstein–Uhlenbeck processes are discretised exactly,
//! α = e^(−dt/T), ξ ~ 𝒩(0, 1) from the diver's own noise stream:
//!
//! ```text
//! s_{k+1}   = clamp(μ + α_s(s_k − μ) + σ_s √(1 − α_s²) ξ_s, 0, s_max)
//! ω_w,k+1   = α_ω ω_w,k + σ_ω √(1 − α_ω²) ξ_ω
//! ```
//!
//! so E[s_{k+n}] = μ + (s_k − μ)e^(−n·dt/T_s) and Var = σ_s²(1 − e^(−2n·dt/T_s)) at any
//! step (before the clamp, which acts with probability below 10⁻⁴ per step at the
//! defaults, μ = 0.4, σ_s = 0.1, s_max = 1 m/s: 4σ and 6σ away). The speed and the turn
//! rate ω_k are held over the step, and the position follows the arc exactly:
//!
//! ```text
//! Δp_k = s_k·dt·sinc(ω_k dt/2)·(cos(θ_k + ω_k dt/2), sin(θ_k + ω_k dt/2)),   θ_{k+1} = θ_k + ω_k dt.
//! ```
//!
//! **Turning away.** Every boundary b of the [`Site`] — each tank wall ([`Walls`]), each
//! structure ([`thaus_core::obstacle::Obstacle`]) — has at p the margin m_b = d_b − c (its
//! distance minus the clearance c, the diver's body radius) and the unit direction n_b
//! away from it. Within the turning distance L it asks for a turn toward
//! e = Σ_b w_b n_b, w_b = S((L − m_b)/(L/2)) with the smoothstep S(u) = 3u² − 2u³ on [0, 1]
//! (0 for m_b ≥ L, 1 for m_b ≤ L/2, C¹):
//!
//! ```text
//! ω_a = ω_max · max_b w_b · clamp(2Δ/π, −1, 1),   Δ = wrap(atan2(e) − θ),
//! ```
//!
//! full rate whenever the diver swims toward or along the boundary, less as it turns
//! away, none beyond L. Head on (Δ = −π by the wrap of docs/spec.md §1) it turns to port.
//!
//! **Braking.** With a bounded turn rate a fast diver could still reach a wall, so no
//! step may close a boundary's margin by more than β m_b, β = min(dt/τ, 1/2) with the
//! braking time τ: the approach −n_bᵀΔp of the boundary most in excess is cut to β m_b
//! (Δp' = Δp + (−n_bᵀΔp − β m_b)·n_b: the diver slides along it), then Δp' is scaled by
//! f = min(1, min_b β m_b/(−n_bᵀΔp')) over the boundaries it still approaches. Both
//! only shorten the step. A boundary's distance d_b is convex in p (linear for a wall;
//! the distance to a convex structure), with n_b a subgradient, so
//! d_b(p + fΔp') ≥ d_b(p) + f n_bᵀΔp' ≥ d_b(p) − β m_b: every margin shrinks by at most
//! the factor 1 − β ≥ 1/2 per step. A swimmer that starts with positive margins
//! therefore keeps them at every step, for any parameters and any dt — it never leaves
//! the walls nor comes within c of a structure. (In floating point a margin pushed into
//! a corner for minutes shrinks to round-off; a step that would leave one ≤ 0 is not
//! taken.) The speed state s is not changed by braking: the diver wants to swim on, and
//! does once turned away.
//!
//! Parameters ([`SwimmerParams`], defaults with their reasons at the constants):
//! μ = [`DEFAULT_CRUISE_SPEED`] 0.4 m/s, σ_s = [`DEFAULT_SPEED_STD`] 0.1 m/s,
//! T_s = [`DEFAULT_SPEED_TIME`] 5 s, s_max = [`DEFAULT_MAX_SPEED`] 1 m/s,
//! σ_ω = [`DEFAULT_TURN_RATE_STD`] 0.05 rad/s, T_ω = [`DEFAULT_TURN_RATE_TIME`] 2 s,
//! ω_max = [`DEFAULT_MAX_TURN_RATE`] 0.5 rad/s, L = [`DEFAULT_TURN_DISTANCE`] 2 m,
//! τ = [`DEFAULT_BRAKE_TIME`] 1 s, c = [`DEFAULT_CLEARANCE`] 0.5 m. Unlike the models
//! above it is no [`DiverModel`] (not Gaussian, no prediction matrices): the simulator
//! steps it as a truth of its own.
//!
//! # Noise scaling
//!
//! W_D and V_D are given per step at the reference step dt = 0.25 s (docs/spec.md §3,
//! [`thaus_core::params`]). A process covariance (W_D, the stationary jitter J) scales
//! linearly with dt — the white-noise intensity is W_D/0.25 s — while V_D belongs to the
//! sensor and does not scale. [`DiverNoise`] holds the reference values.
//!
//! # Heading
//!
//! A diver's heading is the direction of its (mean) velocity; below 1e-6 m/s it keeps the
//! heading it had ([`heading`], docs/spec.md §1).
//!
//! # Many divers
//!
//! [`Diver`] is an enum over the three Gaussian models that implements [`DiverModel`], so a
//! scenario holds any number of divers as `Vec<Diver>` (the trait's sampling methods are
//! generic over the generator, which rules out trait objects). Every matrix is a
//! fixed-size nalgebra `SMatrix` of `f64`; square-root factors are computed once in the
//! constructors, so stepping and sampling allocate nothing.
//!
//! # Example
//!
//! ```
//! use nalgebra::Vector2;
//! use rand::SeedableRng;
//! use rand_chacha::ChaCha8Rng;
//! use thaus_core::Gaussian;
//! use thaus_diver::{ConstantVelocity, Diver, DiverModel, DiverState, GoalDirected, Stationary};
//!
//! let dt = 0.25;
//! let divers: Vec<Diver> = vec![
//!     ConstantVelocity::reference(dt)?.into(),
//!     Stationary::reference(dt)?.into(),
//!     GoalDirected::reference(dt, Vector2::new(5.0, 2.0))?.into(),
//! ];
//!
//! // Open-loop prediction of the S5 diver belief over the 5 s horizon.
//! let mut belief = Gaussian::<4>::from_std(
//!     "diver",
//!     DiverState::new(2.0, -1.5, 0.25, 0.0),
//!     DiverState::new(0.1, 0.1, 0.05, 0.05),
//! )?;
//! for _ in 0..20 {
//!     belief = divers[0].propagate(&belief);
//! }
//! assert!((belief.mean[0] - 3.25).abs() < 1e-12);
//! assert!(belief.cov[(0, 0)] > 0.1 * 0.1);
//!
//! // Seeded truth for every diver.
//! let mut rng = ChaCha8Rng::seed_from_u64(7);
//! for d in &divers {
//!     let path = d.sample_trajectory(&DiverState::new(0.0, 0.0, 0.1, 0.0), 40, &mut rng);
//!     assert_eq!(path.len(), 41);
//!     let _y = d.sample_measurement(&path[40], &mut rng);
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod any;
mod cv;
mod error;
mod goal;
mod heading;
mod model;
mod noise;
mod stationary;
mod swimmer;

pub use any::Diver;
pub use cv::{ConstantVelocity, a_d};
pub use error::DiverError;
pub use goal::{
    DEFAULT_ARRIVAL_RADIUS, DEFAULT_NOMINAL_SPEED, DEFAULT_RELAX_TIME, GoalDirected, GoalParams,
};
pub use heading::{HEADING_MIN_SPEED, heading, headings, state_heading};
pub use model::{DiverModel, DiverState, LinearPrediction, c_d, f_d};
pub use noise::{DiverNoise, sample_belief};
pub use stationary::{Stationary, default_position_jitter};
pub use swimmer::{
    DEFAULT_BRAKE_TIME, DEFAULT_CLEARANCE, DEFAULT_CRUISE_SPEED, DEFAULT_MAX_SPEED,
    DEFAULT_MAX_TURN_RATE, DEFAULT_SPEED_STD, DEFAULT_SPEED_TIME, DEFAULT_TURN_DISTANCE,
    DEFAULT_TURN_RATE_STD, DEFAULT_TURN_RATE_TIME, Site, Swimmer, SwimmerParams, SwimmerState,
    Walls,
};
