//! The channel plants of Tables I and II (eq. 3) and their exact zero-order-hold
//! discretisation, alone and integrated to position.

use thaus_core::validate::{finite, positive};
use thaus_core::{InputError, params};

use crate::error::DynamicsError;

use super::record::nonzero;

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
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` naming `gain` or `pole` when it is not finite or ≤ 0.
    pub fn new(gain: f64, pole: f64) -> Result<Self, DynamicsError> {
        positive("gain", gain)?;
        positive("pole", pole)?;
        Ok(Self { gain, pole })
    }

    /// The plant whose response to a command step of `k_j` joystick units settles at
    /// `v_f` with time constant `t_c` (eq. 3, in the form that really ends at v_f).
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` naming `v_f` when it is not finite, `t_c` when it is not finite or
    /// ≤ 0, `k_j` when it is zero or not finite, `v_f` again (`InputError::Invalid`) when
    /// v_f/(k_j·t_c) is not a finite gain > 0 (v_f zero or of the other sign than k_j), or `pole`
    /// when 1/t_c overflows.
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

    /// Table I: the plant identified from the velocity response (docs/spec.md §3).
    pub fn table_i(channel: Channel) -> Self {
        let (gain, pole) = params::TABLE_I[channel.index()];
        Self { gain, pole }
    }

    /// Table II: the plant derived from the position response (docs/spec.md §3).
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
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` naming `dt` when it is not finite or ≤ 0.
    pub fn discretize(&self, dt: f64) -> Result<DiscreteFirstOrder, DynamicsError> {
        positive("dt", dt)?;
        let phi = (-self.pole * dt).exp();
        let gamma = -self.dc_gain() * (-self.pole * dt).exp_m1();
        Ok(DiscreteFirstOrder { phi, gamma })
    }

    /// Simulated velocity step response: `n` samples v(k·dt), k = 0..n, from rest, by the
    /// exact ZOH map (so it matches [`step_response`](Self::step_response) to rounding).
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` naming `k_j` when it is not finite, or `dt` when it is not finite or
    /// ≤ 0.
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
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` naming `dt` when it is not finite or ≤ 0.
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
}
