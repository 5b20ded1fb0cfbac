//! Sections of the decoupled-channel scenarios S1 (`[identification]`) and S2
//! (`[station_keeping]`), docs/spec.md §5, and their conversion to `thaus_dynamics` types.
//!
//! Units: every number is in the units of the channel models of paper Sec. III —
//! joystick units for commands, m (surge, sway) or rad (yaw) for positions, per second for
//! velocities — except the S2 setpoint schedule, whose unit is named beside it
//! (`schedule_unit`: `m`, `rad` or `deg`).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;
use thaus_core::InputError;
use thaus_core::validate::{compact, finite, non_negative, out_of_range, positive};
use thaus_dynamics::DynamicsError;
use thaus_dynamics::channel::{
    Channel, FirstOrderPlant, PositionExperiment, PositionRoundTrip, VelocityExperiment,
    VelocityRoundTrip,
};
use thaus_dynamics::pid::{
    AntiWindup, Coordinate, PidConfig, PidGains, SetpointSchedule, StationKeepingRun,
    simulate_station_keeping,
};

use crate::fields::{missing, prefixed};

/// A first-order plant `gain/(s + pole)` (joystick units), as in Tables I and II.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSpec {
    /// Numerator b.
    pub gain: f64,
    /// Pole a = 1/t_c (1/s).
    pub pole: f64,
}

impl PlantSpec {
    /// Checks gain and pole (> 0), naming `path.gain` or `path.pole`.
    ///
    /// # Errors
    ///
    /// `InputError` naming `path.gain` or `path.pole` when it is not finite or ≤ 0.
    pub fn validate(&self, path: &str) -> Result<(), InputError> {
        positive(&format!("{path}.gain"), self.gain)?;
        positive(&format!("{path}.pole"), self.pole).map_err(|e| match e {
            InputError::OutOfRange { field, value, .. } => InputError::OutOfRange {
                field,
                value,
                expected: "> 0 (the pole is 1/t_c, and a time constant must be positive)".into(),
            },
            e => e,
        })?;
        Ok(())
    }

    /// The typed plant.
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` naming `gain` or `pole` when it is not finite or ≤ 0.
    pub fn plant(&self) -> Result<FirstOrderPlant, DynamicsError> {
        FirstOrderPlant::new(self.gain, self.pole)
    }
}

/// The three channel sections of a scenario section, in table order.
fn by_channel<'a, T>(surge: &'a T, sway: &'a T, yaw: &'a T, ch: Channel) -> &'a T {
    match ch {
        Channel::Surge => surge,
        Channel::Sway => sway,
        Channel::Yaw => yaw,
    }
}

// ---------------------------------------------------------------------------------------
// S1
// ---------------------------------------------------------------------------------------

/// `[identification]`: the S1 round trips (docs/spec.md §5 S1).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdentificationSpec {
    /// Seed of the measurement noise (ChaCha8).
    pub seed: u64,
    /// Sample rate of the velocity records (Hz).
    pub velocity_sample_rate: f64,
    /// Length of the velocity records after the step (s).
    pub velocity_duration: f64,
    /// Sample rate of the closed-loop position records (Hz).
    pub position_sample_rate: f64,
    /// Length of the position records after the step (s).
    pub position_duration: f64,
    /// Surge.
    #[serde(deserialize_with = "crate::de::table")]
    pub surge: IdentificationChannelSpec,
    /// Sway.
    #[serde(deserialize_with = "crate::de::table")]
    pub sway: IdentificationChannelSpec,
    /// Yaw.
    #[serde(deserialize_with = "crate::de::table")]
    pub yaw: IdentificationChannelSpec,
}

/// `[identification.<channel>]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdentificationChannelSpec {
    /// The known plant of the velocity round trip (Table I).
    #[serde(deserialize_with = "crate::de::table")]
    pub velocity_plant: PlantSpec,
    /// The known plant of the position round trip (Table II).
    #[serde(deserialize_with = "crate::de::table")]
    pub position_plant: PlantSpec,
    /// Velocity step magnitude K_j (joystick units, ≠ 0), eq. 2.
    pub k_j: f64,
    /// Position-error gain K_ej of Fig. 6 (joystick units per m or per rad, > 0), eq. 8.
    pub k_ej: f64,
    /// Reference step of the position loop (m, or rad for yaw; ≠ 0).
    pub position_step: f64,
    /// Standard deviation of the velocity measurement noise (m/s or rad/s, ≥ 0).
    pub velocity_noise_std: f64,
    /// Standard deviation of the position measurement noise (m or rad, ≥ 0).
    pub position_noise_std: f64,
}

/// The S1 results of one channel.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelIdentification {
    /// The channel.
    pub channel: Channel,
    /// The velocity round trip (Table I plant, first-order fit).
    pub velocity: VelocityRoundTrip,
    /// The position round trip (Table II plant, eq. 5 and eq. 10).
    pub position: PositionRoundTrip,
}

impl IdentificationSpec {
    /// Checks every key; errors name the full path, e.g. `identification.yaw.k_ej`.
    ///
    /// # Errors
    ///
    /// `InputError` naming the first bad key under `path`: a sample rate or duration not finite or
    /// ≤ 0, or a record of fewer than 10 or more than `MAX_SAMPLES` samples
    /// (`path.velocity_duration`, …); for a channel, a bad plant
    /// (`path.yaw.velocity_plant.gain`, …), `k_j` or `position_step` zero or not finite, `k_ej` not
    /// finite or ≤ 0, or a noise standard deviation not finite or negative.
    pub fn validate(&self, path: &str) -> Result<(), InputError> {
        positive(
            &format!("{path}.velocity_sample_rate"),
            self.velocity_sample_rate,
        )?;
        positive(&format!("{path}.velocity_duration"), self.velocity_duration)?;
        positive(
            &format!("{path}.position_sample_rate"),
            self.position_sample_rate,
        )?;
        positive(&format!("{path}.position_duration"), self.position_duration)?;
        for ch in Channel::ALL {
            let p = format!("{path}.{}", ch.name());
            let c = self.channel(ch);
            c.velocity_plant.validate(&format!("{p}.velocity_plant"))?;
            c.position_plant.validate(&format!("{p}.position_plant"))?;
            nonzero(&format!("{p}.k_j"), c.k_j)?;
            positive(&format!("{p}.k_ej"), c.k_ej)?;
            nonzero(&format!("{p}.position_step"), c.position_step)?;
            non_negative(&format!("{p}.velocity_noise_std"), c.velocity_noise_std)?;
            non_negative(&format!("{p}.position_noise_std"), c.position_noise_std)?;
            // The experiments' own checks (record length, sample count) under the file's
            // keys: the experiments name their struct fields (`duration`, `sample_rate`,
            // `noise_std`, `step`), which are section-wide or channel keys here.
            let (path, p) = (path, p.as_str());
            let key = |kind: &'static str| {
                move |e: DynamicsError| {
                    prefixed(p, e).map_field(|f| {
                        let leaf = f.rsplit('.').next().unwrap_or(f);
                        match leaf {
                            "duration" | "sample_rate" => format!("{path}.{kind}_{leaf}"),
                            "noise_std" => format!("{p}.{kind}_noise_std"),
                            "step" => format!("{p}.position_step"),
                            _ => f.to_owned(),
                        }
                    })
                }
            };
            self.velocity_experiment(ch)
                .and_then(|e| e.validate())
                .map_err(key("velocity"))?;
            self.position_experiment(ch)
                .and_then(|e| e.validate())
                .map_err(key("position"))?;
        }
        Ok(())
    }

    /// The section of `channel`.
    pub fn channel(&self, channel: Channel) -> &IdentificationChannelSpec {
        by_channel(&self.surge, &self.sway, &self.yaw, channel)
    }

    /// The velocity experiment of `channel`.
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` naming `gain` or `pole` when the channel's `velocity_plant` value is
    /// not finite or ≤ 0. The other fields are checked when the experiment is validated or run.
    pub fn velocity_experiment(
        &self,
        channel: Channel,
    ) -> Result<VelocityExperiment, DynamicsError> {
        let c = self.channel(channel);
        Ok(VelocityExperiment {
            plant: c.velocity_plant.plant()?,
            k_j: c.k_j,
            sample_rate: self.velocity_sample_rate,
            duration: self.velocity_duration,
            noise_std: c.velocity_noise_std,
        })
    }

    /// The position experiment of `channel`.
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` naming `gain` or `pole` when the channel's `position_plant` value is
    /// not finite or ≤ 0. The other fields are checked when the experiment is validated or run.
    pub fn position_experiment(
        &self,
        channel: Channel,
    ) -> Result<PositionExperiment, DynamicsError> {
        let c = self.channel(channel);
        Ok(PositionExperiment {
            plant: c.position_plant.plant()?,
            k_ej: c.k_ej,
            step: c.position_step,
            sample_rate: self.position_sample_rate,
            duration: self.position_duration,
            noise_std: c.position_noise_std,
        })
    }

    /// The noise generator: ChaCha8 seeded with [`seed`](Self::seed).
    pub fn rng(&self) -> ChaCha8Rng {
        ChaCha8Rng::seed_from_u64(self.seed)
    }

    /// Runs every round trip from one generator seeded with `seed`, in the order surge
    /// velocity, surge position, sway velocity, …, so the results are reproducible bit
    /// for bit.
    ///
    /// # Errors
    ///
    /// The first failing round trip's error: `DynamicsError::Input` for a bad plant or experiment
    /// field, `DynamicsError::Identification` or `DynamicsError::Measurement` when a model cannot
    /// be recovered from the noisy record (see `VelocityExperiment::run` and
    /// `PositionExperiment::run`).
    pub fn run(&self) -> Result<Vec<ChannelIdentification>, DynamicsError> {
        let mut rng = self.rng();
        Channel::ALL
            .iter()
            .map(|&channel| {
                let velocity = self.velocity_experiment(channel)?.run(&mut rng)?;
                let position = self.position_experiment(channel)?.run(&mut rng)?;
                Ok(ChannelIdentification {
                    channel,
                    velocity,
                    position,
                })
            })
            .collect()
    }
}

// ---------------------------------------------------------------------------------------
// S2
// ---------------------------------------------------------------------------------------

/// Anti-windup scheme, as written in a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AntiWindupKind {
    /// No anti-windup.
    None,
    /// Conditional integration.
    Clamping,
    /// Back-calculation; needs `tracking_time`.
    BackCalculation,
}

/// Unit of the setpoint values of a schedule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScheduleUnit {
    /// Metres (surge, sway).
    M,
    /// Radians (yaw).
    Rad,
    /// Degrees (yaw), converted to radians on loading.
    Deg,
}

/// `[station_keeping]`: scenario S2 (docs/spec.md §5 S2).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StationKeepingSpec {
    /// PID sample time and plant step (s, > 0).
    pub dt: f64,
    /// Length of the run (s, > 0).
    pub duration: f64,
    /// Anti-windup scheme of every channel.
    pub anti_windup: AntiWindupKind,
    /// Tracking time T_t of back-calculation (s, > 0); only with `back_calculation`.
    pub tracking_time: Option<f64>,
    /// Surge.
    #[serde(deserialize_with = "crate::de::table")]
    pub surge: StationKeepingChannelSpec,
    /// Sway.
    #[serde(deserialize_with = "crate::de::table")]
    pub sway: StationKeepingChannelSpec,
    /// Yaw.
    #[serde(deserialize_with = "crate::de::table")]
    pub yaw: StationKeepingChannelSpec,
}

/// `[station_keeping.<channel>]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StationKeepingChannelSpec {
    /// Proportional gain (Table III; joystick units per m or per rad).
    pub kp: f64,
    /// Integral gain (Table III).
    pub ki: f64,
    /// Derivative gain (Table III).
    pub kd: f64,
    /// Command limit |u| ≤ u_max (joystick units, > 0).
    pub u_max: f64,
    /// Time constant of the filter on the measured rate (s, ≥ 0; 0 for none).
    pub derivative_filter: f64,
    /// The velocity-model plant (Table I), integrated to position.
    #[serde(deserialize_with = "crate::de::table")]
    pub velocity_plant: PlantSpec,
    /// The position-model plant (Table II), integrated to position.
    #[serde(deserialize_with = "crate::de::table")]
    pub position_plant: PlantSpec,
    /// Setpoint schedule: `[time (s), value]` pairs, the first at t = 0, times
    /// increasing; the value holds until the next pair.
    #[serde(deserialize_with = "crate::de::exact_vec")]
    pub schedule: Vec<[f64; 2]>,
    /// Unit of the schedule values.
    pub schedule_unit: ScheduleUnit,
}

/// Which plant a station-keeping run uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PlantModel {
    /// Table I, integrated to position.
    Velocity,
    /// Table II, integrated to position.
    Position,
}

impl PlantModel {
    /// Both, in report order.
    pub const ALL: [PlantModel; 2] = [PlantModel::Velocity, PlantModel::Position];

    /// `velocity model` or `position model`.
    pub fn name(self) -> &'static str {
        match self {
            PlantModel::Velocity => "velocity model",
            PlantModel::Position => "position model",
        }
    }
}

impl StationKeepingSpec {
    /// Checks every key; errors name the full path, e.g. `station_keeping.surge.kp`.
    ///
    /// # Errors
    ///
    /// `InputError` naming the first bad key under `path`: `dt` or `duration` not finite or ≤ 0, a
    /// `duration` of less than one or more than `MAX_SAMPLES` steps, a `tracking_time` missing with
    /// back-calculation, not finite or ≤ 0, or given without it; for a channel, a gain not finite
    /// or negative, `u_max` not finite or ≤ 0, `derivative_filter` not finite or negative, a bad
    /// plant, a `schedule_unit` that does not fit the channel, or a `schedule` that is empty, not
    /// finite, does not start at 0, does not increase or goes past `duration`.
    pub fn validate(&self, path: &str) -> Result<(), InputError> {
        positive(&format!("{path}.dt"), self.dt)?;
        positive(&format!("{path}.duration"), self.duration)?;
        let steps = self.duration / self.dt;
        if steps.round() < 1.0 {
            return Err(out_of_range(
                &format!("{path}.duration"),
                self.duration,
                &format!(">= dt = {} (at least one step)", compact(self.dt)),
            ));
        }
        if steps > thaus_dynamics::channel::MAX_SAMPLES as f64 {
            return Err(out_of_range(
                &format!("{path}.duration"),
                self.duration,
                &format!(
                    "at most {} steps of dt = {} (here {})",
                    thaus_dynamics::channel::MAX_SAMPLES,
                    compact(self.dt),
                    compact(steps.round())
                ),
            ));
        }
        match (self.anti_windup, self.tracking_time) {
            (AntiWindupKind::BackCalculation, None) => {
                return Err(missing(
                    &format!("{path}.tracking_time"),
                    "is required with anti_windup = \"back_calculation\"",
                ));
            }
            (AntiWindupKind::BackCalculation, Some(t)) => {
                positive(&format!("{path}.tracking_time"), t)?;
            }
            (_, Some(t)) => {
                return Err(InputError::Invalid {
                    field: format!("{path}.tracking_time"),
                    value: compact(t),
                    reason: "is only used with anti_windup = \"back_calculation\"".into(),
                });
            }
            (_, None) => {}
        }
        for ch in Channel::ALL {
            let p = format!("{path}.{}", ch.name());
            let c = self.channel(ch);
            non_negative(&format!("{p}.kp"), c.kp)?;
            non_negative(&format!("{p}.ki"), c.ki)?;
            non_negative(&format!("{p}.kd"), c.kd)?;
            positive(&format!("{p}.u_max"), c.u_max)?;
            non_negative(&format!("{p}.derivative_filter"), c.derivative_filter)?;
            c.velocity_plant.validate(&format!("{p}.velocity_plant"))?;
            c.position_plant.validate(&format!("{p}.position_plant"))?;
            let unit_ok = match ch {
                Channel::Yaw => matches!(c.schedule_unit, ScheduleUnit::Rad | ScheduleUnit::Deg),
                _ => c.schedule_unit == ScheduleUnit::M,
            };
            if !unit_ok {
                return Err(InputError::Invalid {
                    field: format!("{p}.schedule_unit"),
                    value: format!("{:?}", c.schedule_unit).to_lowercase(),
                    reason: match ch {
                        Channel::Yaw => "must be \"rad\" or \"deg\" for yaw".into(),
                        _ => format!("must be \"m\" for {}", ch.name()),
                    },
                });
            }
            if c.schedule.is_empty() {
                return Err(InputError::Invalid {
                    field: format!("{p}.schedule"),
                    value: "[]".into(),
                    reason: "needs at least one [time, value] pair".into(),
                });
            }
            for (i, [t, v]) in c.schedule.iter().enumerate() {
                finite(&format!("{p}.schedule[{i}][0]"), *t)?;
                finite(&format!("{p}.schedule[{i}][1]"), *v)?;
                if i == 0 && *t != 0.0 {
                    return Err(out_of_range(&format!("{p}.schedule[0][0]"), *t, "= 0"));
                }
                if i > 0 && *t <= c.schedule[i - 1][0] {
                    return Err(out_of_range(
                        &format!("{p}.schedule[{i}][0]"),
                        *t,
                        &format!(
                            "> schedule[{}][0] = {}",
                            i - 1,
                            compact(c.schedule[i - 1][0])
                        ),
                    ));
                }
                if *t > self.duration {
                    return Err(out_of_range(
                        &format!("{p}.schedule[{i}][0]"),
                        *t,
                        &format!("<= duration = {}", compact(self.duration)),
                    ));
                }
            }
            self.schedule(ch).map_err(|e| prefixed(&p, e))?;
            self.pid_config(ch).map_err(|e| prefixed(&p, e))?;
        }
        Ok(())
    }

    /// The section of `channel`.
    pub fn channel(&self, channel: Channel) -> &StationKeepingChannelSpec {
        by_channel(&self.surge, &self.sway, &self.yaw, channel)
    }

    /// The PID of `channel`.
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` naming the field that `PidConfig::validate` rejects
    /// (`kp`, `dt`, `u_max`, …; `tracking_time`, as NaN, when back-calculation has none).
    pub fn pid_config(&self, channel: Channel) -> Result<PidConfig, DynamicsError> {
        let c = self.channel(channel);
        let anti_windup = match self.anti_windup {
            AntiWindupKind::None => AntiWindup::None,
            AntiWindupKind::Clamping => AntiWindup::Clamping,
            AntiWindupKind::BackCalculation => AntiWindup::BackCalculation {
                tracking_time: self.tracking_time.unwrap_or(f64::NAN),
            },
        };
        let config = PidConfig {
            gains: PidGains {
                kp: c.kp,
                ki: c.ki,
                kd: c.kd,
            },
            dt: self.dt,
            u_max: c.u_max,
            anti_windup,
            derivative_filter: c.derivative_filter,
            coordinate: if channel == Channel::Yaw {
                Coordinate::Angle
            } else {
                Coordinate::Linear
            },
        };
        config.validate()?;
        Ok(config)
    }

    /// The setpoint schedule of `channel`, in m or rad.
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` naming `schedule`, `schedule[i].time` or `schedule[i].value` when the
    /// schedule is empty, does not start at 0, is not finite (also after the conversion from
    /// degrees) or does not increase (see `SetpointSchedule::new`).
    pub fn schedule(&self, channel: Channel) -> Result<SetpointSchedule, DynamicsError> {
        let c = self.channel(channel);
        let scale = match c.schedule_unit {
            ScheduleUnit::Deg => std::f64::consts::PI / 180.0,
            ScheduleUnit::M | ScheduleUnit::Rad => 1.0,
        };
        SetpointSchedule::new(c.schedule.iter().map(|[t, v]| (*t, v * scale)).collect())
    }

    /// The plant of `channel` for `model`.
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` naming `gain` or `pole` when that value of the chosen plant is not
    /// finite or ≤ 0.
    pub fn plant(
        &self,
        channel: Channel,
        model: PlantModel,
    ) -> Result<FirstOrderPlant, DynamicsError> {
        let c = self.channel(channel);
        match model {
            PlantModel::Velocity => c.velocity_plant.plant(),
            PlantModel::Position => c.position_plant.plant(),
        }
    }

    /// Simulates the station keeping of `channel` on the `model` plant.
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` for a bad plant, PID setting, schedule or `duration` (see
    /// `StationKeepingSpec::plant`, `StationKeepingSpec::pid_config`,
    /// `StationKeepingSpec::schedule` and `simulate_station_keeping`).
    pub fn run(
        &self,
        channel: Channel,
        model: PlantModel,
    ) -> Result<StationKeepingRun, DynamicsError> {
        simulate_station_keeping(
            &self.plant(channel, model)?,
            &self.pid_config(channel)?,
            &self.schedule(channel)?,
            self.duration,
        )
    }
}

fn nonzero(field: &str, value: f64) -> Result<f64, InputError> {
    finite(field, value)?;
    if value == 0.0 {
        return Err(out_of_range(field, value, "!= 0"));
    }
    Ok(value)
}
