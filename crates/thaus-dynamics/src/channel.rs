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

use std::f64::consts::PI;

use nalgebra::{Matrix2, Matrix3, SMatrix, SVector, Vector2};
use rand::Rng;
use rand_distr::StandardNormal;
use thaus_core::validate::{finite, non_negative, out_of_range, positive};
use thaus_core::{InputError, params};

use crate::DynamicsError;

/// One decoupled planar channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Channel {
    /// Body x (forward); position in m.
    Surge,
    /// Body y (to the right); position in m.
    Sway,
    /// Yaw about z (down), positive clockwise; angle in rad.
    Yaw,
}

impl Channel {
    /// The three channels in table order.
    pub const ALL: [Channel; 3] = [Channel::Surge, Channel::Sway, Channel::Yaw];

    /// The unit of the channel command, which the paper's models are written in.
    pub const COMMAND_UNIT: &'static str = "joystick units";

    /// Row of the channel in Tables I–III.
    pub fn index(self) -> usize {
        match self {
            Channel::Surge => 0,
            Channel::Sway => 1,
            Channel::Yaw => 2,
        }
    }

    /// Lower-case name, as used for scenario keys (`surge`, `sway`, `yaw`).
    pub fn name(self) -> &'static str {
        match self {
            Channel::Surge => "surge",
            Channel::Sway => "sway",
            Channel::Yaw => "yaw",
        }
    }

    /// Unit of the channel position: `m`, or `rad` for yaw.
    pub fn position_unit(self) -> &'static str {
        match self {
            Channel::Yaw => "rad",
            _ => "m",
        }
    }

    /// Unit of the channel velocity: `m/s`, or `rad/s` for yaw.
    pub fn velocity_unit(self) -> &'static str {
        match self {
            Channel::Yaw => "rad/s",
            _ => "m/s",
        }
    }
}

/// A first-order channel plant P(s) = b/(s + a) from joystick command to velocity
/// (eq. 3); `b` is [`gain`](Self::gain) and `a` is [`pole`](Self::pole), both > 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstOrderPlant {
    gain: f64,
    pole: f64,
}

impl FirstOrderPlant {
    /// P(s) = `gain`/(s + `pole`), both finite and > 0.
    pub fn new(gain: f64, pole: f64) -> Result<Self, DynamicsError> {
        positive("gain", gain)?;
        positive("pole", pole)?;
        Ok(Self { gain, pole })
    }

    /// The plant whose response to a command step of `k_j` joystick units settles at
    /// `v_f` with time constant `t_c` (eq. 3, in the form that really ends at v_f).
    pub fn from_step(v_f: f64, t_c: f64, k_j: f64) -> Result<Self, DynamicsError> {
        finite("v_f", v_f)?;
        positive("t_c", t_c)?;
        nonzero("k_j", k_j)?;
        let gain = v_f / (k_j * t_c);
        if !(gain > 0.0 && gain.is_finite()) {
            return Err(InputError::Invalid {
                field: "v_f".into(),
                value: v_f.to_string(),
                reason: format!("must have the sign of k_j = {k_j} (the plant gain must be > 0)"),
            }
            .into());
        }
        Self::new(gain, 1.0 / t_c)
    }

    /// Table I: the plant identified from the velocity response (spec §3).
    pub fn table_i(channel: Channel) -> Self {
        let (gain, pole) = params::TABLE_I[channel.index()];
        Self { gain, pole }
    }

    /// Table II: the plant derived from the position response (spec §3).
    pub fn table_ii(channel: Channel) -> Self {
        let (gain, pole) = params::TABLE_II[channel.index()];
        Self { gain, pole }
    }

    /// Numerator b ((unit/s)/s per joystick unit).
    pub fn gain(&self) -> f64 {
        self.gain
    }

    /// Pole a = 1/t_c (1/s).
    pub fn pole(&self) -> f64 {
        self.pole
    }

    /// Time constant t_c = 1/a (s).
    pub fn time_constant(&self) -> f64 {
        1.0 / self.pole
    }

    /// DC gain b/a: steady velocity per joystick unit.
    pub fn dc_gain(&self) -> f64 {
        self.gain / self.pole
    }

    /// Steady velocity v_f after a command step of `k_j` joystick units.
    pub fn final_velocity(&self, k_j: f64) -> f64 {
        k_j * self.dc_gain()
    }

    /// Closed-form velocity step response v(t) = K_j·(b/a)·(1 − e^{−a t}) for t ≥ 0
    /// (0 before the step).
    pub fn step_response(&self, k_j: f64, t: f64) -> f64 {
        if t <= 0.0 {
            return 0.0;
        }
        // −expm1(−at) = 1 − e^{−at} without cancellation for small at.
        -k_j * self.dc_gain() * (-self.pole * t).exp_m1()
    }

    /// Closed-form position step response of the integrated channel,
    /// x(t) = K_j·(b/a)·(t − (1 − e^{−a t})/a), from rest.
    pub fn position_step_response(&self, k_j: f64, t: f64) -> f64 {
        if t <= 0.0 {
            return 0.0;
        }
        let a = self.pole;
        k_j * self.dc_gain() * (t + (-a * t).exp_m1() / a)
    }

    /// Exact zero-order-hold discretisation at step `dt` > 0.
    pub fn discretize(&self, dt: f64) -> Result<DiscreteFirstOrder, DynamicsError> {
        positive("dt", dt)?;
        let phi = (-self.pole * dt).exp();
        let gamma = -self.dc_gain() * (-self.pole * dt).exp_m1();
        Ok(DiscreteFirstOrder { phi, gamma })
    }

    /// Simulated velocity step response: `n` samples v(k·dt), k = 0..n, from rest, by the
    /// exact ZOH map (so it matches [`step_response`](Self::step_response) to rounding).
    pub fn simulate_step(&self, k_j: f64, dt: f64, n: usize) -> Result<Vec<f64>, DynamicsError> {
        finite("k_j", k_j)?;
        let d = self.discretize(dt)?;
        let mut v = 0.0;
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            out.push(v);
            v = d.step(v, k_j);
        }
        Ok(out)
    }
}

/// The exact ZOH discretisation of a first-order plant: v_{k+1} = φ·v_k + γ·f_k with
/// φ = e^{−a·dt} and γ = (b/a)(1 − e^{−a·dt}).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscreteFirstOrder {
    /// φ = e^{−a·dt}.
    pub phi: f64,
    /// γ = (b/a)(1 − e^{−a·dt}).
    pub gamma: f64,
}

impl DiscreteFirstOrder {
    /// One step with the command held over the step.
    #[inline]
    pub fn step(&self, v: f64, f: f64) -> f64 {
        self.phi * v + self.gamma * f
    }
}

/// Position and velocity of one channel (m and m/s, or rad and rad/s for yaw).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ChannelState {
    /// Position (m, or rad).
    pub position: f64,
    /// Velocity (m/s, or rad/s).
    pub velocity: f64,
}

/// A first-order plant integrated to position (ẋ = v, v̇ = −a·v + b·f), discretised
/// exactly under a zero-order hold at step `dt`:
///
/// ```text
/// v⁺ = φ·v + (b/a)(1−φ)·f
/// x⁺ = x + v·(1−φ)/a + (b/a)·(dt − (1−φ)/a)·f,      φ = e^{−a·dt}
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntegratedChannel {
    plant: FirstOrderPlant,
    dt: f64,
    phi: f64,
    one_minus_phi_over_a: f64,
    dc: f64,
}

impl IntegratedChannel {
    /// The integrated plant at step `dt` > 0.
    pub fn new(plant: FirstOrderPlant, dt: f64) -> Result<Self, DynamicsError> {
        positive("dt", dt)?;
        let a = plant.pole;
        let one_minus_phi = -(-a * dt).exp_m1();
        Ok(Self {
            plant,
            dt,
            phi: 1.0 - one_minus_phi,
            one_minus_phi_over_a: one_minus_phi / a,
            dc: plant.dc_gain(),
        })
    }

    /// The plant.
    pub fn plant(&self) -> &FirstOrderPlant {
        &self.plant
    }

    /// The step (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// One step with command `f` (joystick units) held over the step.
    #[inline]
    pub fn step(&self, s: ChannelState, f: f64) -> ChannelState {
        let h = self.one_minus_phi_over_a;
        ChannelState {
            position: s.position + s.velocity * h + self.dc * (self.dt - h) * f,
            velocity: self.phi * s.velocity + self.dc * (1.0 - self.phi) * f,
        }
    }
}

// ---------------------------------------------------------------------------------------
// Identification of (v_f, t_c)
// ---------------------------------------------------------------------------------------

/// The result of [`identify_first_order`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstOrderFit {
    /// Identified steady velocity v_f.
    pub final_velocity: f64,
    /// Identified time constant t_c (s).
    pub time_constant: f64,
    /// The plant of eq. 3 for the step magnitude K_j given.
    pub plant: FirstOrderPlant,
    /// Standard error of v_f from the residuals (σ̂²·(JᵀJ)⁻¹ at the optimum).
    pub final_velocity_std: f64,
    /// Standard error of t_c (delta method through t_c = 1/λ).
    pub time_constant_std: f64,
    /// Root-mean-square residual: an estimate of the measurement noise level.
    pub rms_residual: f64,
    /// Levenberg–Marquardt iterations used.
    pub iterations: usize,
}

/// Identifies (v_f, t_c) of eq. 3 from a sampled velocity step response.
///
/// `times` are seconds since the step (a command of `k_j` joystick units applied at
/// t = 0, the vehicle at rest before it), `values` the measured velocities. The method
/// is nonlinear least squares on v(t) = v_f·(1 − e^{−λt}), λ = 1/t_c, by
/// Levenberg–Marquardt (Marquardt's diagonal scaling) started from v_f⁰ = the mean of the
/// last fifth of the record and t_c⁰ = the first time the record reaches 63.2 % of v_f⁰.
/// Least squares on the full record is the maximum-likelihood estimate under white
/// Gaussian noise, so it stays unbiased where a log-linear fit of ln(1 − v/v_f) would
/// not. Standard errors come from σ̂²·(JᵀJ)⁻¹.
///
/// Errors: mismatched or short (< 10 samples) input, non-finite samples, times that do
/// not increase, `k_j` zero, or a record with no visible step.
pub fn identify_first_order(
    times: &[f64],
    values: &[f64],
    k_j: f64,
) -> Result<FirstOrderFit, DynamicsError> {
    check_record(times, values, 10)?;
    nonzero("k_j", k_j)?;
    let fail = |reason: String| DynamicsError::Identification {
        signal: "velocity step response".into(),
        reason,
    };
    let n = values.len();
    let tail = &values[n - n / 5..];
    let v0 = mean(tail);
    let tail_std = std_dev(tail, v0);
    if !(v0.abs() > 3.0 * tail_std && v0 != 0.0) {
        return Err(fail(format!(
            "no step visible: final level {v0:e} is within 3 standard deviations ({tail_std:e}) of 0"
        )));
    }
    let span = times[n - 1] - times[0];
    let t63 = times
        .iter()
        .zip(values)
        .find(|(_, v)| **v / v0 >= 1.0 - (-1.0f64).exp())
        .map(|(t, _)| *t)
        .unwrap_or(span / 5.0);
    let mut p = Vector2::new(v0, 1.0 / t63.max(span / n as f64).max(1e-9 * span));

    let sse = |p: &Vector2<f64>| -> f64 {
        times
            .iter()
            .zip(values)
            .map(|(t, y)| {
                let r = y - p[0] * (-(-p[1] * t).exp_m1());
                r * r
            })
            .sum()
    };
    let normal = |p: &Vector2<f64>| -> (Matrix2<f64>, Vector2<f64>) {
        let mut h = Matrix2::zeros();
        let mut g = Vector2::zeros();
        for (t, y) in times.iter().zip(values) {
            let e = (-p[1] * t).exp();
            let j = Vector2::new(1.0 - e, p[0] * t * e);
            let r = y - p[0] * (1.0 - e);
            h += j * j.transpose();
            g += j * r;
        }
        (h, g)
    };

    let mut cost = sse(&p);
    let mut mu = 1e-3;
    let mut converged = false;
    let mut iterations = 0;
    const MAX_ITER: usize = 200;
    while iterations < MAX_ITER {
        iterations += 1;
        let (h, g) = normal(&p);
        let mut accepted = false;
        for _ in 0..60 {
            let mut a = h;
            a[(0, 0)] += mu * h[(0, 0)];
            a[(1, 1)] += mu * h[(1, 1)];
            let Some(delta) = a.cholesky().map(|c| c.solve(&g)) else {
                mu *= 10.0;
                continue;
            };
            let trial = p + delta;
            let trial_cost = if trial[1] > 0.0 {
                sse(&trial)
            } else {
                f64::INFINITY
            };
            if trial_cost <= cost {
                let small = delta[0].abs() <= 1e-12 * p[0].abs() && delta[1].abs() <= 1e-12 * p[1];
                p = trial;
                let flat = cost - trial_cost <= 1e-15 * cost;
                cost = trial_cost;
                mu = (mu / 3.0).max(1e-12);
                accepted = true;
                converged = small || flat;
                break;
            }
            mu *= 4.0;
        }
        if !accepted {
            // No step in any direction lowers the cost: p is a minimum to rounding.
            converged = true;
        }
        if converged {
            break;
        }
    }
    if !converged || !p.iter().all(|x| x.is_finite()) || p[1] <= 0.0 {
        return Err(fail(format!(
            "Levenberg–Marquardt did not converge in {MAX_ITER} iterations (v_f = {:e}, 1/t_c = {:e})",
            p[0], p[1]
        )));
    }
    let (h, _) = normal(&p);
    let sigma2 = cost / (n as f64 - 2.0);
    let cov = h
        .try_inverse()
        .ok_or_else(|| fail("singular normal matrix at the optimum".into()))?
        * sigma2;
    let (v_f, lambda) = (p[0], p[1]);
    let t_c = 1.0 / lambda;
    let plant = FirstOrderPlant::from_step(v_f, t_c, k_j).map_err(|e| fail(e.to_string()))?;
    Ok(FirstOrderFit {
        final_velocity: v_f,
        time_constant: t_c,
        plant,
        final_velocity_std: cov[(0, 0)].sqrt(),
        time_constant_std: cov[(1, 1)].sqrt() / (lambda * lambda),
        rms_residual: (cost / n as f64).sqrt(),
        iterations,
    })
}

// ---------------------------------------------------------------------------------------
// Second-order relations, eqs. 4–10
// ---------------------------------------------------------------------------------------

/// The standard second-order closed loop G_e(s) = ω_n²/(s² + 2ζω_n·s + ω_n²) (eq. 4 with
/// erratum E3), unit DC gain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SecondOrder {
    zeta: f64,
    omega_n: f64,
}

impl SecondOrder {
    /// ζ > 0 and ω_n > 0 (rad/s), both finite.
    pub fn new(zeta: f64, omega_n: f64) -> Result<Self, DynamicsError> {
        positive("zeta", zeta)?;
        positive("omega_n", omega_n)?;
        Ok(Self { zeta, omega_n })
    }

    /// Eq. 5: ζ = −ln(OS)/√(π² + ln² OS), ω_n = π/(T_p·√(1 − ζ²)), with OS the fractional
    /// overshoot `percent_overshoot`/100 ∈ (0, 1) and T_p > 0 the peak time (s).
    pub fn from_overshoot(percent_overshoot: f64, peak_time: f64) -> Result<Self, DynamicsError> {
        finite("percent_overshoot", percent_overshoot)?;
        if !(percent_overshoot > 0.0 && percent_overshoot < 100.0) {
            return Err(out_of_range("percent_overshoot", percent_overshoot, "in (0, 100)").into());
        }
        positive("peak_time", peak_time)?;
        let l = (percent_overshoot / 100.0).ln();
        let zeta = -l / (PI * PI + l * l).sqrt();
        let omega_n = PI / (peak_time * (1.0 - zeta * zeta).sqrt());
        Self::new(zeta, omega_n)
    }

    /// Eqs. 6 and 8: the closed loop of `plant` under the proportional position loop
    /// f = K_ej·(r − x) (Fig. 6): ω_n² = K_ej·b, 2ζω_n = a.
    pub fn closed_loop_of(plant: &FirstOrderPlant, k_ej: f64) -> Result<Self, DynamicsError> {
        OpenLoop::from_plant(plant, k_ej)?.closed_loop()
    }

    /// Damping ratio ζ.
    pub fn zeta(&self) -> f64 {
        self.zeta
    }

    /// Natural frequency ω_n (rad/s).
    pub fn omega_n(&self) -> f64 {
        self.omega_n
    }

    /// Percent overshoot 100·e^{−ζπ/√(1−ζ²)} of the unit step (0 when ζ ≥ 1): the inverse
    /// of eq. 5.
    pub fn overshoot_percent(&self) -> f64 {
        if self.zeta >= 1.0 {
            return 0.0;
        }
        100.0 * (-self.zeta * PI / (1.0 - self.zeta * self.zeta).sqrt()).exp()
    }

    /// Peak time T_p = π/(ω_n·√(1−ζ²)); an error when ζ ≥ 1 (no peak).
    pub fn peak_time(&self) -> Result<f64, DynamicsError> {
        if self.zeta >= 1.0 {
            return Err(DynamicsError::Measurement {
                quantity: "peak time",
                reason: format!("zeta = {} >= 1: the step response has no peak", self.zeta),
            });
        }
        Ok(PI / (self.omega_n * (1.0 - self.zeta * self.zeta).sqrt()))
    }

    /// Eq. 7: the open loop G = G_e/(1 − G_e) = ω_n²/(s·(s + 2ζω_n)).
    pub fn open_loop(&self) -> OpenLoop {
        OpenLoop {
            gain: self.omega_n * self.omega_n,
            pole: 2.0 * self.zeta * self.omega_n,
        }
    }

    /// Eq. 10 with erratum E4: the plant P(s) = (ω_n²/K_ej)/(s + 2ζω_n) whose
    /// proportional position loop with gain K_ej is this closed loop.
    pub fn plant(&self, k_ej: f64) -> Result<FirstOrderPlant, DynamicsError> {
        self.open_loop().plant(k_ej)
    }

    /// Closed-form unit step response from rest (t < 0 gives 0), for every ζ > 0.
    pub fn step_response(&self, t: f64) -> f64 {
        if t <= 0.0 {
            return 0.0;
        }
        let (z, w) = (self.zeta, self.omega_n);
        if (z - 1.0).abs() < 1e-9 {
            return 1.0 - (-w * t).exp() * (1.0 + w * t);
        }
        if z < 1.0 {
            let r = (1.0 - z * z).sqrt();
            let wd = w * r;
            1.0 - (-z * w * t).exp() * ((wd * t).cos() + z / r * (wd * t).sin())
        } else {
            let r = (z * z - 1.0).sqrt();
            let (s1, s2) = (-w * (z - r), -w * (z + r));
            1.0 + (s2 * (s1 * t).exp() - s1 * (s2 * t).exp()) / (s1 - s2)
        }
    }

    /// Simulated unit step response: `n` samples y(k·dt), k = 0..n, from rest, by the
    /// exact ZOH map of the state (y, ẏ) (matrix exponential of the augmented system), so
    /// it matches [`step_response`](Self::step_response) to rounding.
    pub fn simulate_step(&self, dt: f64, n: usize) -> Result<Vec<f64>, DynamicsError> {
        positive("dt", dt)?;
        let (z, w) = (self.zeta, self.omega_n);
        // exp([[A, B], [0, 0]]·dt) = [[Φ, Γ], [0, 1]] for ẋ = A x + B r with r held.
        #[rustfmt::skip]
        let aug = Matrix3::new(
            0.0, 1.0, 0.0,
            -w * w, -2.0 * z * w, w * w,
            0.0, 0.0, 0.0,
        ) * dt;
        let e = aug.exp();
        let phi = e.fixed_view::<2, 2>(0, 0).into_owned();
        let gamma = e.fixed_view::<2, 1>(0, 2).into_owned();
        let mut x = Vector2::zeros();
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            out.push(x[0]);
            x = phi * x + gamma;
        }
        Ok(out)
    }
}

/// The open loop G(s) = gain/(s·(s + pole)) of Fig. 6, eqs. 7–8.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OpenLoop {
    /// Numerator: ω_n², or K_ej·b.
    pub gain: f64,
    /// Pole: 2ζω_n, or the plant pole a.
    pub pole: f64,
}

impl OpenLoop {
    /// Eq. 8: G(s) = K_ej·P(s)/s for K_ej > 0 (joystick units per m, or per rad).
    pub fn from_plant(plant: &FirstOrderPlant, k_ej: f64) -> Result<Self, DynamicsError> {
        positive("k_ej", k_ej)?;
        Ok(Self {
            gain: k_ej * plant.gain,
            pole: plant.pole,
        })
    }

    /// Eq. 6: G_e = G/(1 + G) = gain/(s² + pole·s + gain).
    pub fn closed_loop(&self) -> Result<SecondOrder, DynamicsError> {
        positive("gain", self.gain)?;
        positive("pole", self.pole)?;
        let omega_n = self.gain.sqrt();
        SecondOrder::new(self.pole / (2.0 * omega_n), omega_n)
    }

    /// Eq. 9: P(s) = G(s)·s/K_ej = (gain/K_ej)/(s + pole).
    pub fn plant(&self, k_ej: f64) -> Result<FirstOrderPlant, DynamicsError> {
        positive("k_ej", k_ej)?;
        FirstOrderPlant::new(self.gain / k_ej, self.pole)
    }
}

// ---------------------------------------------------------------------------------------
// Measuring sampled responses
// ---------------------------------------------------------------------------------------

/// The first peak of a sampled step response, measured by [`measure_peak`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    /// Peak time T_p since the step (s).
    pub time: f64,
    /// Peak value, in the units of the response.
    pub value: f64,
    /// Percent overshoot 100·(peak − final)/(final − initial).
    pub overshoot_percent: f64,
}

/// Measures %OS and T_p (the inputs of eq. 5) from a sampled, possibly noisy step
/// response that moves from `initial` to `final_value`; `times` are seconds since the
/// step.
///
/// Method: the coarse peak is the maximum of a moving average (half-width n/400 samples,
/// at least 1) of the response normalised to a unit step; a degree-6 polynomial is then
/// fitted by least squares to the samples within ±0.4·T of it (T the coarse peak time),
/// and the peak is that polynomial's maximum (Newton on its derivative); the window is
/// re-centred on the maximum and the fit repeated twice. Near its first peak a
/// second-order response is smooth enough that the polynomial's bias is about 3e-5 of
/// T_p and 1e-6 of the step, far below the noise of a real record, while the fit
/// averages hundreds of samples instead of trusting the single largest (noise-biased)
/// one.
///
/// Errors: bad input, no overshoot (eq. 5 then has no solution), or a peak too close to
/// the end of the record to fit.
pub fn measure_peak(
    times: &[f64],
    values: &[f64],
    initial: f64,
    final_value: f64,
) -> Result<Peak, DynamicsError> {
    check_record(times, values, 7)?;
    finite("initial", initial)?;
    finite("final_value", final_value)?;
    let step = final_value - initial;
    nonzero("final_value - initial", step)?;
    let fail = |reason: String| DynamicsError::Measurement {
        quantity: "peak",
        reason,
    };
    let n = values.len();
    let y: Vec<f64> = values.iter().map(|v| (v - initial) / step).collect();
    let half = (n / 400).max(1);
    let mut best = (0usize, f64::NEG_INFINITY);
    let mut sum: f64 = y[..(2 * half + 1).min(n)].iter().sum();
    for k in half..n.saturating_sub(half) {
        if k > half {
            sum += y[k + half] - y[k - half - 1];
        }
        let m = sum / (2 * half + 1) as f64;
        if m > best.1 {
            best = (k, m);
        }
    }
    if best.1 <= 1.0 {
        return Err(fail(format!(
            "the response never exceeds its final value (smoothed maximum {:.4} of the step)",
            best.1
        )));
    }
    let mut centre = times[best.0];
    if centre <= 0.0 {
        return Err(fail(format!(
            "the peak at {centre} s is not after the step at t = 0"
        )));
    }
    let width = PEAK_WINDOW * centre;
    let mut peak = (centre, best.1);
    for _ in 0..3 {
        let idx: Vec<usize> = (0..n)
            .filter(|&i| (times[i] - centre).abs() <= width)
            .collect();
        if idx.len() < 7 {
            return Err(fail(format!(
                "only {} samples within ±{width:.3} s of the peak at {centre:.3} s",
                idx.len()
            )));
        }
        let (first, last) = (times[idx[0]] - centre, times[idx[idx.len() - 1]] - centre);
        if first > -0.9 * width || last < 0.9 * width {
            return Err(fail(format!(
                "the peak at {centre:.3} s is too close to an end of the record"
            )));
        }
        let mut ata = SMatrix::<f64, PEAK_FIT_TERMS, PEAK_FIT_TERMS>::zeros();
        let mut atb = SVector::<f64, PEAK_FIT_TERMS>::zeros();
        for &i in &idx {
            let s = (times[i] - centre) / width;
            let mut row = SVector::<f64, PEAK_FIT_TERMS>::zeros();
            let mut x = 1.0;
            for r in row.iter_mut() {
                *r = x;
                x *= s;
            }
            ata += row * row.transpose();
            atb += row * y[i];
        }
        let c = ata
            .cholesky()
            .ok_or_else(|| fail("singular fit near the peak".into()))?
            .solve(&atb);
        // Horner evaluation of the polynomial and its first two derivatives.
        let p = |s: f64| c.iter().rev().fold(0.0, |acc, ci| acc * s + ci);
        let dp = |s: f64| {
            (1..PEAK_FIT_TERMS)
                .rev()
                .fold(0.0, |acc, k| acc * s + k as f64 * c[k])
        };
        let ddp = |s: f64| {
            (2..PEAK_FIT_TERMS)
                .rev()
                .fold(0.0, |acc, k| acc * s + (k * (k - 1)) as f64 * c[k])
        };
        let mut s = 0.0;
        for _ in 0..50 {
            let curv = ddp(s);
            if curv >= 0.0 {
                return Err(fail(
                    "the fitted response is not concave at its peak".into(),
                ));
            }
            let ds = -dp(s) / curv;
            s = (s + ds).clamp(-1.0, 1.0);
            if ds.abs() < 1e-13 {
                break;
            }
        }
        if s.abs() >= 1.0 {
            return Err(fail("the fitted peak lies outside the fit window".into()));
        }
        peak = (centre + s * width, p(s));
        centre = peak.0;
    }
    let (time, yp) = peak;
    if yp <= 1.0 {
        return Err(fail(format!(
            "the fitted peak {yp:.4} does not exceed the final value"
        )));
    }
    Ok(Peak {
        time,
        value: initial + yp * step,
        overshoot_percent: 100.0 * (yp - 1.0),
    })
}

/// Number of coefficients of the polynomial that [`measure_peak`] fits near the peak.
const PEAK_FIT_TERMS: usize = 7;
/// Half-width of the fit window of [`measure_peak`], as a fraction of the peak time.
const PEAK_WINDOW: f64 = 0.4;

/// Overshoot, rise and settling time of one step of a sampled response.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepMetrics {
    /// Percent overshoot beyond the final value, relative to the step size (≥ 0).
    pub overshoot_percent: f64,
    /// Time of the extreme sample since the step (s).
    pub peak_time: f64,
    /// 10–90 % rise time (s), linearly interpolated between samples; `None` if the
    /// response never reaches 90 % within the record.
    pub rise_time: Option<f64>,
    /// 2 % settling time since the step (s): after it the response stays within ±2 % of
    /// the step size about the final value until the end of the record; `None` if the last
    /// sample is outside that band.
    pub settling_time: Option<f64>,
}

/// Band of the settling time: ±2 % of the step size.
pub const SETTLING_BAND: f64 = 0.02;

impl StepMetrics {
    /// Measures the step from `initial` to `final_value` applied at `times[0]`, over the
    /// samples given (pass the segment up to the next command change).
    pub fn measure(
        times: &[f64],
        values: &[f64],
        initial: f64,
        final_value: f64,
    ) -> Result<Self, DynamicsError> {
        check_record(times, values, 2)?;
        finite("initial", initial)?;
        finite("final_value", final_value)?;
        let step = final_value - initial;
        nonzero("final_value - initial", step)?;
        let t0 = times[0];
        let y: Vec<f64> = values.iter().map(|v| (v - initial) / step).collect();
        let (imax, ymax) =
            y.iter()
                .copied()
                .enumerate()
                .fold(
                    (0, f64::NEG_INFINITY),
                    |b, (i, v)| if v > b.1 { (i, v) } else { b },
                );
        let crossing = |level: f64| -> Option<f64> {
            if y[0] >= level {
                return Some(times[0]);
            }
            y.windows(2)
                .zip(times.windows(2))
                .find(|(w, _)| w[1] >= level)
                .map(|(w, t)| t[0] + (t[1] - t[0]) * (level - w[0]) / (w[1] - w[0]))
        };
        let rise_time = match (crossing(0.1), crossing(0.9)) {
            (Some(a), Some(b)) => Some(b - a),
            _ => None,
        };
        let outside = |v: f64| (v - 1.0).abs() > SETTLING_BAND;
        let settling_time = match y.iter().rposition(|&v| outside(v)) {
            None => Some(0.0),
            Some(last) if last + 1 == y.len() => None,
            Some(last) => {
                // Interpolate where the response enters the band for the last time.
                let (a, b) = (y[last], y[last + 1]);
                let edge = if a > 1.0 {
                    1.0 + SETTLING_BAND
                } else {
                    1.0 - SETTLING_BAND
                };
                let frac = if (b - a).abs() > 0.0 {
                    ((edge - a) / (b - a)).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                Some(times[last] + frac * (times[last + 1] - times[last]) - t0)
            }
        };
        Ok(Self {
            overshoot_percent: 100.0 * (ymax - 1.0).max(0.0),
            peak_time: times[imax] - t0,
            rise_time,
            settling_time,
        })
    }
}

// ---------------------------------------------------------------------------------------
// S1 round trips
// ---------------------------------------------------------------------------------------

/// A sampled signal.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Sampled {
    /// Sample times (s).
    pub times: Vec<f64>,
    /// Values.
    pub values: Vec<f64>,
}

/// The S1 velocity experiment: a command step of K_j on a known plant, sampled at a
/// fixed rate with additive white Gaussian measurement noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityExperiment {
    /// The known ("true") plant.
    pub plant: FirstOrderPlant,
    /// Step magnitude K_j (joystick units, ≠ 0).
    pub k_j: f64,
    /// Sample rate (Hz, > 0).
    pub sample_rate: f64,
    /// Record length after the step (s, > 0).
    pub duration: f64,
    /// Standard deviation of the measurement noise (velocity units, ≥ 0).
    pub noise_std: f64,
}

/// The outcome of a [`VelocityExperiment`].
#[derive(Debug, Clone, PartialEq)]
pub struct VelocityRoundTrip {
    /// The noise-free response at the sample times.
    pub truth: Sampled,
    /// The noisy measurement the fit saw.
    pub measured: Sampled,
    /// The identified model.
    pub fit: FirstOrderFit,
}

impl VelocityExperiment {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), DynamicsError> {
        nonzero("k_j", self.k_j)?;
        positive("sample_rate", self.sample_rate)?;
        positive("duration", self.duration)?;
        non_negative("noise_std", self.noise_std)?;
        sample_count(self.sample_rate, self.duration)?;
        Ok(())
    }

    /// Simulates, adds noise from `rng`, and identifies (v_f, t_c).
    pub fn run(&self, rng: &mut impl Rng) -> Result<VelocityRoundTrip, DynamicsError> {
        self.validate()?;
        let dt = 1.0 / self.sample_rate;
        let n = sample_count(self.sample_rate, self.duration)?;
        let values = self.plant.simulate_step(self.k_j, dt, n)?;
        let truth = Sampled {
            times: (0..n).map(|k| k as f64 * dt).collect(),
            values,
        };
        let measured = add_noise(&truth, self.noise_std, rng);
        let fit = identify_first_order(&measured.times, &measured.values, self.k_j)?;
        Ok(VelocityRoundTrip {
            truth,
            measured,
            fit,
        })
    }
}

/// The S1 position experiment: the proportional position loop f = K_ej·(r − x) of Fig. 6
/// on a known plant, a step of the reference r, sampled with additive white Gaussian
/// measurement noise; then %OS and T_p are measured ([`measure_peak`]), (ζ, ω_n) follow
/// from eq. 5 and the plant from eq. 10 (E4).
///
/// The loop is continuous and linear, as eqs. 6–10 assume: no saturation, and the response
/// is simulated exactly ([`SecondOrder::simulate_step`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionExperiment {
    /// The known ("true") plant.
    pub plant: FirstOrderPlant,
    /// Position-error gain K_ej (joystick units per m, or per rad; > 0).
    pub k_ej: f64,
    /// Reference step (m, or rad; ≠ 0).
    pub step: f64,
    /// Sample rate (Hz, > 0).
    pub sample_rate: f64,
    /// Record length after the step (s, > 0).
    pub duration: f64,
    /// Standard deviation of the measurement noise (position units, ≥ 0).
    pub noise_std: f64,
}

/// The outcome of a [`PositionExperiment`].
#[derive(Debug, Clone, PartialEq)]
pub struct PositionRoundTrip {
    /// The closed loop of the known plant.
    pub true_loop: SecondOrder,
    /// The noise-free response at the sample times.
    pub truth: Sampled,
    /// The noisy measurement.
    pub measured: Sampled,
    /// %OS and T_p as measured.
    pub peak: Peak,
    /// (ζ, ω_n) from the measured %OS and T_p (eq. 5).
    pub identified_loop: SecondOrder,
    /// The plant from eq. 10 (E4).
    pub plant: FirstOrderPlant,
}

impl PositionExperiment {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), DynamicsError> {
        positive("k_ej", self.k_ej)?;
        nonzero("step", self.step)?;
        positive("sample_rate", self.sample_rate)?;
        positive("duration", self.duration)?;
        non_negative("noise_std", self.noise_std)?;
        sample_count(self.sample_rate, self.duration)?;
        Ok(())
    }

    /// Simulates, adds noise from `rng`, measures %OS and T_p, and recovers the plant.
    pub fn run(&self, rng: &mut impl Rng) -> Result<PositionRoundTrip, DynamicsError> {
        self.validate()?;
        let true_loop = SecondOrder::closed_loop_of(&self.plant, self.k_ej)?;
        let dt = 1.0 / self.sample_rate;
        let n = sample_count(self.sample_rate, self.duration)?;
        let values = true_loop
            .simulate_step(dt, n)?
            .into_iter()
            .map(|y| y * self.step)
            .collect();
        let truth = Sampled {
            times: (0..n).map(|k| k as f64 * dt).collect(),
            values,
        };
        let measured = add_noise(&truth, self.noise_std, rng);
        // A type-1 loop (the plant is integrated) has no steady-state error: the final
        // value is the reference itself.
        let peak = measure_peak(&measured.times, &measured.values, 0.0, self.step)?;
        let identified_loop = SecondOrder::from_overshoot(peak.overshoot_percent, peak.time)?;
        let plant = identified_loop.plant(self.k_ej)?;
        Ok(PositionRoundTrip {
            true_loop,
            truth,
            measured,
            peak,
            identified_loop,
            plant,
        })
    }
}

/// `signal` plus independent 𝒩(0, σ²) noise on every sample, drawn from `rng`.
pub fn add_noise(signal: &Sampled, std: f64, rng: &mut impl Rng) -> Sampled {
    Sampled {
        times: signal.times.clone(),
        values: signal
            .values
            .iter()
            .map(|v| v + std * rng.sample::<f64, _>(StandardNormal))
            .collect(),
    }
}

/// Largest record the experiments build (samples), so that a typo in a data file cannot
/// exhaust memory.
pub const MAX_SAMPLES: usize = 10_000_000;

fn sample_count(rate: f64, duration: f64) -> Result<usize, DynamicsError> {
    let n = (rate * duration).floor() + 1.0;
    if !(n >= 10.0 && n <= MAX_SAMPLES as f64) {
        return Err(InputError::Invalid {
            field: "duration".into(),
            value: duration.to_string(),
            reason: format!(
                "with sample_rate {rate} Hz gives {n} samples; need 10 to {MAX_SAMPLES}"
            ),
        }
        .into());
    }
    Ok(n as usize)
}

fn nonzero(field: &str, value: f64) -> Result<f64, InputError> {
    finite(field, value)?;
    if value == 0.0 {
        return Err(out_of_range(field, value, "!= 0"));
    }
    Ok(value)
}

fn check_record(times: &[f64], values: &[f64], min: usize) -> Result<(), InputError> {
    if times.len() != values.len() {
        return Err(InputError::Invalid {
            field: "values".into(),
            value: format!("{} samples", values.len()),
            reason: format!("must have as many samples as times ({})", times.len()),
        });
    }
    if times.len() < min {
        return Err(InputError::Invalid {
            field: "times".into(),
            value: format!("{} samples", times.len()),
            reason: format!("need at least {min}"),
        });
    }
    for (i, (t, v)) in times.iter().zip(values).enumerate() {
        finite(&format!("times[{i}]"), *t)?;
        finite(&format!("values[{i}]"), *v)?;
        if i > 0 && *t <= times[i - 1] {
            return Err(out_of_range(
                &format!("times[{i}]"),
                *t,
                &format!("> times[{}]", i - 1),
            ));
        }
    }
    Ok(())
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

fn std_dev(x: &[f64], m: f64) -> f64 {
    if x.len() < 2 {
        return 0.0;
    }
    (x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (x.len() - 1) as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use thaus_core::testing::assert_close;

    #[test]
    fn tables_are_typed_data() {
        for ch in Channel::ALL {
            let p = FirstOrderPlant::table_i(ch);
            assert_eq!((p.gain(), p.pole()), params::TABLE_I[ch.index()]);
            let p = FirstOrderPlant::table_ii(ch);
            assert_eq!((p.gain(), p.pole()), params::TABLE_II[ch.index()]);
        }
    }

    #[test]
    fn from_step_ends_at_v_f() {
        let p = FirstOrderPlant::from_step(0.4, 1.3, 500.0).unwrap();
        assert_close(0.4, p.final_velocity(500.0), 1e-14, 0.0);
        assert_close(
            0.4 * (1.0 - (-1.0f64).exp()),
            p.step_response(500.0, 1.3),
            1e-13,
            0.0,
        );
    }

    #[test]
    fn open_and_closed_loop_are_inverse() {
        let g = OpenLoop {
            gain: 0.3,
            pole: 0.4,
        };
        let ge = g.closed_loop().unwrap();
        let g2 = ge.open_loop();
        assert_close(g.gain, g2.gain, 1e-14, 0.0);
        assert_close(g.pole, g2.pole, 1e-14, 0.0);
    }

    #[test]
    fn eq5_inverts_overshoot_and_peak_time() {
        let s = SecondOrder::new(0.3, 1.7).unwrap();
        let back =
            SecondOrder::from_overshoot(s.overshoot_percent(), s.peak_time().unwrap()).unwrap();
        assert_close(0.3, back.zeta(), 1e-12, 0.0);
        assert_close(1.7, back.omega_n(), 1e-12, 0.0);
    }
}
