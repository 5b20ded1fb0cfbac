//! Decoupled channel models of paper Sec. III (eqs. 1–10, Tables I–II, errata E3 and E4).
//!
//! Each planar channel — surge, sway, yaw — is a first-order plant from the joystick
//! command f (joystick units, [`Channel::COMMAND_UNIT`]) to the channel velocity v
//! (m/s, or rad/s for yaw):
//!
//! ```text
//! P(s) = V(s)/F(s) = b / (s + a),     a = 1/t_c,   b = v_f / (K_j·t_c)        (eqs. 1–3)
//! ```
//!
//! so that a step f(t) = K_j·1(t) (eq. 2) gives v(t) = v_f·(1 − e^{−t/t_c}). The paper
//! prints `K_p = v_f/K_j` beside eq. 3; that is the DC gain of the *time-constant* form
//! K_p/(t_c·s + 1), and in the pole form of eq. 3 the numerator is K_p/t_c. This module
//! uses the form whose step response really ends at v_f (see `docs/conventions.md`).
//!
//! Integrated to position, a channel is ẋ = v, v̇ = −a·v + b·f. Closing a proportional
//! position loop f = K_ej·(r − x) (Fig. 6) gives the standard second-order system (eq. 4
//! with erratum E3)
//!
//! ```text
//! G_e(s) = ω_n² / (s² + 2ζω_n·s + ω_n²),   ζ = −ln(OS)/√(π² + ln² OS),  ω_n = π/(T_p·√(1−ζ²))  (eqs. 4–5)
//! G(s)   = G_e/(1 − G_e) = ω_n² / (s·(s + 2ζω_n)) = K_ej·P(s)/s                             (eqs. 6–8)
//! P(s)   = G(s)·s/K_ej = (ω_n²/K_ej) / (s + 2ζω_n)                                  (eqs. 9–10, E4)
//! ```
//!
//! What the module provides:
//!
//! * [`Channel`] and [`FirstOrderPlant`] — Tables I and II as typed data
//!   ([`FirstOrderPlant::table_i`], [`FirstOrderPlant::table_ii`]), with closed-form and
//!   simulated step responses. Simulation uses the *exact* zero-order-hold discretisation
//!   ([`DiscreteFirstOrder`], [`IntegratedChannel`]), so closed form and simulation agree
//!   to rounding.
//! * [`identify_first_order`] — (v_f, t_c) from a sampled, noisy velocity step response by
//!   nonlinear least squares (Levenberg–Marquardt), with standard errors.
//! * [`SecondOrder`] and [`OpenLoop`] — eqs. 4–10: (ζ, ω_n) from %OS and T_p, the
//!   closed/open-loop conversions, and the plant from a closed-loop response.
//! * [`measure_peak`] and [`StepMetrics`] — %OS and T_p measured from a sampled (noisy)
//!   response by a local polynomial fit; overshoot, 10–90 % rise time and 2 % settling
//!   time of a step.
//! * [`VelocityExperiment`] and [`PositionExperiment`] — the S1 round trips: simulate a
//!   known model, add seeded measurement noise, identify, recover.
//!
//! ```
//! use thaus_dynamics::channel::{Channel, FirstOrderPlant, SecondOrder};
//! // Table II surge plant under a proportional position loop with K_ej = 885.
//! let plant = FirstOrderPlant::table_ii(Channel::Surge);
//! let loop_ = SecondOrder::closed_loop_of(&plant, 885.0)?;
//! // Eq. 5 applied to the loop's own %OS and T_p gives (ζ, ω_n) back, and eq. 10 the plant.
//! let again = SecondOrder::from_overshoot(loop_.overshoot_percent(), loop_.peak_time()?)?;
//! let back = again.plant(885.0)?;
//! assert!((back.gain() - plant.gain()).abs() < 1e-12);
//! assert!((back.pole() - plant.pole()).abs() < 1e-12);
//! # Ok::<(), thaus_dynamics::DynamicsError>(())
//! ```

mod experiment;
mod identify;
mod measure;
mod plant;
mod record;
mod second_order;

pub use experiment::{
    PositionExperiment, PositionRoundTrip, Sampled, VelocityExperiment, VelocityRoundTrip,
    add_noise,
};
pub use identify::{FirstOrderFit, identify_first_order};
pub use measure::{Peak, SETTLING_BAND, StepMetrics, measure_peak};
pub use plant::{Channel, ChannelState, DiscreteFirstOrder, FirstOrderPlant, IntegratedChannel};
pub use record::MAX_SAMPLES;
pub use second_order::{OpenLoop, SecondOrder};
