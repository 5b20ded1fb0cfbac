//! PID station keeping on the decoupled channels (paper Sec. III-B, Table III, Figs. 8–10).
//!
//! One discrete PID per channel, sampled every `dt` with the command held over the step
//! (zero-order hold), acting on a channel plant integrated to position
//! ([`IntegratedChannel`]): the velocity-model plant (Table I) or the position-model
//! plant (Table II). With e_k = r_k − y_k:
//!
//! ```text
//! u_k    = sat( K_p·e_k + I_k − K_d·ẏ_k ),     |u| ≤ u_max (joystick units)
//! ẏ_k    = (T_f·ẏ_{k−1} + (y_k − y_{k−1})) / (T_f + dt)     derivative on measurement,
//!                                                            first-order filter T_f ≥ 0
//! I_{k+1} = I_k + dt·K_i·e_k                                 (no anti-windup)
//!         = I_k + dt·K_i·e_k, unless u_k is saturated and e_k pushes further into
//!           the limit, then I_k                               (conditional integration)
//!         = I_k + dt·(K_i·e_k + (u_k − v_k)/T_t)             (back-calculation, v_k unsaturated)
//! ```
//!
//! Taking the derivative of the measurement rather than of the error means a setpoint
//! step moves the command by K_p·Δr only, with no K_d·Δr/dt "derivative kick". The
//! integrator state is kept in command units, so gain changes do not bump the output.
//!
//! Units: the decoupled channel models are in joystick units per m (surge, sway) and per
//! rad (yaw); the Table III gains are used as printed in those units. For yaw the error
//! and the measurement increments are wrapped angle differences ([`Coordinate::Angle`]).
//!
//! ```
//! use thaus_dynamics::channel::{Channel, FirstOrderPlant};
//! use thaus_dynamics::pid::{PidConfig, SetpointSchedule, simulate_station_keeping};
//! let config = PidConfig::table_iii(Channel::Surge, 0.01, 1000.0)?;
//! let schedule = SetpointSchedule::new(vec![(0.0, 0.0), (5.0, 1.0)])?;
//! let run = simulate_station_keeping(&FirstOrderPlant::table_ii(Channel::Surge), &config, &schedule, 60.0)?;
//! assert!((run.positions.last().unwrap() - 1.0).abs() < 0.05);
//! # Ok::<(), thaus_dynamics::DynamicsError>(())
//! ```

use thaus_core::InputError;
use thaus_core::angle;
use thaus_core::params;
use thaus_core::validate::{finite, non_negative, positive};

use crate::channel::{Channel, ChannelState, FirstOrderPlant, IntegratedChannel, StepMetrics};
use crate::error::DynamicsError;

/// PID gains (K_p, K_i, K_d), each finite and ≥ 0, in joystick units per m (or per rad),
/// per m·s, and per m/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidGains {
    /// Proportional gain K_p.
    pub kp: f64,
    /// Integral gain K_i.
    pub ki: f64,
    /// Derivative gain K_d.
    pub kd: f64,
}

impl PidGains {
    /// Table III gains of `channel` (docs/spec.md §3).
    pub fn table_iii(channel: Channel) -> Self {
        let (kp, ki, kd) = params::TABLE_III[channel.index()];
        Self { kp, ki, kd }
    }

    /// Checks that every gain is finite and ≥ 0.
    ///
    /// # Errors
    ///
    /// `InputError` naming `kp`, `ki` or `kd` when that gain is NaN or infinite (`NotFinite`) or
    /// negative (`OutOfRange`).
    pub fn validate(&self) -> Result<(), InputError> {
        non_negative("kp", self.kp)?;
        non_negative("ki", self.ki)?;
        non_negative("kd", self.kd)?;
        Ok(())
    }
}

/// How the integrator is kept from winding up while the command saturates.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum AntiWindup {
    /// Plain integration (for comparison only: winds up under saturation).
    None,
    /// Conditional integration (clamping): the integrator holds while the command is
    /// saturated and the error would drive it further into the limit.
    #[default]
    Clamping,
    /// Back-calculation: the integrator is bled by (u − v)/T_t, v the unsaturated and u
    /// the saturated command, with tracking time `tracking_time` T_t > 0 (s).
    BackCalculation {
        /// Tracking time constant T_t (s).
        tracking_time: f64,
    },
}

/// What the controlled quantity is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Coordinate {
    /// A position (m): plain differences.
    #[default]
    Linear,
    /// An angle (rad): differences wrapped into [−π, π) (docs/spec.md §1).
    Angle,
}

/// Settings of one discrete PID.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidConfig {
    /// Gains.
    pub gains: PidGains,
    /// Sample time (s, > 0).
    pub dt: f64,
    /// Command limit |u| ≤ u_max (joystick units, > 0; `f64::INFINITY` for none).
    pub u_max: f64,
    /// Anti-windup scheme.
    pub anti_windup: AntiWindup,
    /// Time constant T_f of the first-order filter on the measured rate (s, ≥ 0; 0 is a
    /// plain backward difference).
    pub derivative_filter: f64,
    /// Linear or angular quantity.
    pub coordinate: Coordinate,
}

impl PidConfig {
    /// Table III gains of `channel` at sample time `dt` with limit `u_max`, clamping
    /// anti-windup, no derivative filter, and [`Coordinate::Angle`] for yaw.
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` naming `dt` when it is not finite or ≤ 0, or `u_max` when it is NaN
    /// or ≤ 0 (the Table III gains themselves are valid).
    pub fn table_iii(channel: Channel, dt: f64, u_max: f64) -> Result<Self, DynamicsError> {
        let c = Self {
            gains: PidGains::table_iii(channel),
            dt,
            u_max,
            anti_windup: AntiWindup::Clamping,
            derivative_filter: 0.0,
            coordinate: if channel == Channel::Yaw {
                Coordinate::Angle
            } else {
                Coordinate::Linear
            },
        };
        c.validate()?;
        Ok(c)
    }

    /// Checks every field; errors name it (`kp`, `dt`, `u_max`, …).
    ///
    /// # Errors
    ///
    /// `InputError` naming the first bad field: `kp`, `ki` or `kd` not finite or negative, `dt` not
    /// finite or ≤ 0, `u_max` NaN or ≤ 0 (+∞ is allowed), `derivative_filter` not finite or
    /// negative, or, with back-calculation, `tracking_time` not finite or ≤ 0.
    pub fn validate(&self) -> Result<(), InputError> {
        self.gains.validate()?;
        positive("dt", self.dt)?;
        // u_max may be +∞ (no limit) but never NaN or ≤ 0.
        if self.u_max.is_nan() || self.u_max <= 0.0 {
            return Err(thaus_core::validate::out_of_range(
                "u_max", self.u_max, "> 0",
            ));
        }
        non_negative("derivative_filter", self.derivative_filter)?;
        if let AntiWindup::BackCalculation { tracking_time } = self.anti_windup {
            positive("tracking_time", tracking_time)?;
        }
        Ok(())
    }
}

/// A discrete PID with derivative on measurement and anti-windup (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Pid {
    config: PidConfig,
    integral: f64,
    rate: f64,
    previous: Option<f64>,
}

impl Pid {
    /// A controller at rest (zero integrator, no previous measurement).
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` naming the field that `PidConfig::validate` rejects.
    pub fn new(config: PidConfig) -> Result<Self, DynamicsError> {
        config.validate()?;
        Ok(Self {
            config,
            integral: 0.0,
            rate: 0.0,
            previous: None,
        })
    }

    /// The settings.
    pub fn config(&self) -> &PidConfig {
        &self.config
    }

    /// The integrator state I_k (joystick units).
    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// Back to rest.
    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.rate = 0.0;
        self.previous = None;
    }

    /// One sample: the saturated command for `setpoint` and `measurement` (m or rad).
    /// The first call after [`new`](Self::new) or [`reset`](Self::reset) has no rate.
    #[inline]
    pub fn update(&mut self, setpoint: f64, measurement: f64) -> f64 {
        let c = &self.config;
        let (error, dy) = match c.coordinate {
            Coordinate::Linear => (
                setpoint - measurement,
                self.previous.map_or(0.0, |p| measurement - p),
            ),
            Coordinate::Angle => (
                angle::diff(setpoint, measurement),
                self.previous.map_or(0.0, |p| angle::diff(measurement, p)),
            ),
        };
        self.previous = Some(measurement);
        let tf = c.derivative_filter;
        self.rate = (tf * self.rate + dy) / (tf + c.dt);
        let g = c.gains;
        let raw = g.kp * error + self.integral - g.kd * self.rate;
        let u = raw.clamp(-c.u_max, c.u_max);
        let di = c.dt * g.ki * error;
        self.integral += match c.anti_windup {
            AntiWindup::None => di,
            AntiWindup::Clamping => {
                let pushing = (raw > c.u_max && error > 0.0) || (raw < -c.u_max && error < 0.0);
                if pushing { 0.0 } else { di }
            }
            AntiWindup::BackCalculation { tracking_time } => di + c.dt * (u - raw) / tracking_time,
        };
        u
    }
}

/// A piecewise-constant setpoint: the value of the last point whose time is ≤ t.
#[derive(Debug, Clone, PartialEq)]
pub struct SetpointSchedule {
    points: Vec<(f64, f64)>,
}

impl SetpointSchedule {
    /// Points (time s, value) with the first at t = 0 and strictly increasing times, all
    /// finite.
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input`: `InputError::Invalid` naming `schedule` when `points` is empty;
    /// `InputError::OutOfRange` naming `schedule[0].time` when the first time is not 0;
    /// `InputError::NotFinite` naming `schedule[i].time` or `schedule[i].value`;
    /// `InputError::OutOfRange` naming `schedule[i].time` when the times do not increase strictly.
    pub fn new(points: Vec<(f64, f64)>) -> Result<Self, DynamicsError> {
        let Some(first) = points.first() else {
            return Err(InputError::Invalid {
                field: "schedule".into(),
                value: "[]".into(),
                reason: "needs at least one point".into(),
            }
            .into());
        };
        if first.0 != 0.0 {
            return Err(
                thaus_core::validate::out_of_range("schedule[0].time", first.0, "= 0").into(),
            );
        }
        for (i, (t, v)) in points.iter().enumerate() {
            finite(&format!("schedule[{i}].time"), *t)?;
            finite(&format!("schedule[{i}].value"), *v)?;
            if i > 0 && *t <= points[i - 1].0 {
                return Err(thaus_core::validate::out_of_range(
                    &format!("schedule[{i}].time"),
                    *t,
                    &format!("> schedule[{}].time = {}", i - 1, points[i - 1].0),
                )
                .into());
            }
        }
        Ok(Self { points })
    }

    /// The points.
    pub fn points(&self) -> &[(f64, f64)] {
        &self.points
    }

    /// The setpoint at time `t` (the first value before t = 0).
    pub fn at(&self, t: f64) -> f64 {
        let k = self.points.partition_point(|p| p.0 <= t);
        self.points[k.saturating_sub(1)].1
    }
}

/// A station-keeping run: samples at t_k = k·dt.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StationKeepingRun {
    /// Sample times (s).
    pub times: Vec<f64>,
    /// Setpoints r_k.
    pub setpoints: Vec<f64>,
    /// Positions y_k (m or rad).
    pub positions: Vec<f64>,
    /// Velocities (m/s or rad/s).
    pub velocities: Vec<f64>,
    /// Saturated commands u_k (joystick units), held over [t_k, t_{k+1}).
    pub commands: Vec<f64>,
}

impl StationKeepingRun {
    /// Metrics of every setpoint change: one entry per change, measured from the change
    /// up to the next one (or the end of the run).
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` from `StepMetrics::measure` on a segment: a NaN or infinite time or
    /// position (`times[i]` or `values[i]`, indexed within the segment), times that do not
    /// increase, or a setpoint change to the value it already had (`final_value - initial` = 0).
    pub fn step_metrics(
        &self,
        schedule: &SetpointSchedule,
    ) -> Result<Vec<StepMetrics>, DynamicsError> {
        let pts = schedule.points();
        let mut out = Vec::new();
        for i in 1..pts.len() {
            let (t0, to) = pts[i];
            let from = pts[i - 1].1;
            let t1 = pts.get(i + 1).map_or(f64::INFINITY, |p| p.0);
            let a = self.times.partition_point(|&t| t < t0 - 1e-9);
            let b = self.times.partition_point(|&t| t < t1 - 1e-9);
            if b <= a + 1 {
                continue;
            }
            out.push(StepMetrics::measure(
                &self.times[a..b],
                &self.positions[a..b],
                from,
                to,
            )?);
        }
        Ok(out)
    }
}

/// Simulates the PID of `config` on `plant` integrated to position, from rest at the
/// first setpoint, for `duration` seconds at the PID's sample time, the command held
/// between samples (exact ZOH discretisation of the plant).
///
/// # Errors
///
/// `DynamicsError::Input` naming `duration` when it is not finite or ≤ 0 or gives more than
/// `MAX_SAMPLES` steps at the PID's `dt`, or the field of `config` that `PidConfig::validate`
/// rejects.
pub fn simulate_station_keeping(
    plant: &FirstOrderPlant,
    config: &PidConfig,
    schedule: &SetpointSchedule,
    duration: f64,
) -> Result<StationKeepingRun, DynamicsError> {
    positive("duration", duration)?;
    let mut pid = Pid::new(*config)?;
    let model = IntegratedChannel::new(*plant, config.dt)?;
    let steps = (duration / config.dt).round();
    if steps > crate::channel::MAX_SAMPLES as f64 {
        return Err(InputError::Invalid {
            field: "duration".into(),
            value: duration.to_string(),
            reason: format!(
                "gives {steps} steps at dt = {}; at most {}",
                config.dt,
                crate::channel::MAX_SAMPLES
            ),
        }
        .into());
    }
    let n = steps as usize + 1;
    let mut run = StationKeepingRun {
        times: Vec::with_capacity(n),
        setpoints: Vec::with_capacity(n),
        positions: Vec::with_capacity(n),
        velocities: Vec::with_capacity(n),
        commands: Vec::with_capacity(n),
    };
    let mut s = ChannelState {
        position: schedule.at(0.0),
        velocity: 0.0,
    };
    for k in 0..n {
        let t = k as f64 * config.dt;
        let r = schedule.at(t + 1e-9 * config.dt);
        let u = pid.update(r, s.position);
        run.times.push(t);
        run.setpoints.push(r);
        run.positions.push(s.position);
        run.velocities.push(s.velocity);
        run.commands.push(u);
        s = model.step(s, u);
        if config.coordinate == Coordinate::Angle {
            s.position = angle::wrap(s.position);
        }
    }
    Ok(run)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedule_is_piecewise_constant() {
        let s = SetpointSchedule::new(vec![(0.0, 0.0), (5.0, 1.0), (65.0, 0.0)]).unwrap();
        assert_eq!(s.at(-1.0), 0.0);
        assert_eq!(s.at(4.999), 0.0);
        assert_eq!(s.at(5.0), 1.0);
        assert_eq!(s.at(64.9), 1.0);
        assert_eq!(s.at(200.0), 0.0);
    }

    #[test]
    fn angle_error_is_wrapped() {
        let mut c = PidConfig::table_iii(Channel::Yaw, 0.01, f64::INFINITY).unwrap();
        c.gains = PidGains {
            kp: 1.0,
            ki: 0.0,
            kd: 0.0,
        };
        let mut pid = Pid::new(c).unwrap();
        // 179° → −179° is a 2° turn, not 358°.
        let u = pid.update((-179.0f64).to_radians(), 179.0f64.to_radians());
        assert!((u - 2.0f64.to_radians()).abs() < 1e-12, "{u}");
    }
}
