//! The gains and geometry of the potential field, with their validation.

use thaus_core::InputError;
use thaus_core::params;
use thaus_core::validate::{finite, non_negative, out_of_range, positive};

use crate::error::ReactiveError;

/// Names of the three channels, in the order of every `[f64; 3]` of [`ReactiveSettings`].
pub const CHANNELS: [&str; 3] = ["x", "y", "yaw"];

/// Gains and geometry of the reactive planner (paper eqs. 11–16).
///
/// Every `[f64; 3]` is per channel, in the order (x, y, yaw) of [`CHANNELS`]: x and y
/// act on the world-frame position, yaw on the wrapped heading error. Units: the
/// position entries are in N/m (stiffness), N/(m/s) (damping), N/(m·s) (integral),
/// the yaw entries in N·m/rad, N·m/(rad/s), N·m/(rad·s).
///
/// [`Default`] is the improved field of Sec. IV (eqs. 11–16: velocity matching and
/// integral on); [`ReactiveSettings::plain`] is the potential field alone (eqs. 11–15)
/// with plain velocity damping. Both are tuned for the coupled model of Table IV
/// (effective masses 40.42 kg surge, 37.96 kg sway, 1.806 kg·m² yaw, no linear damping)
/// under the input limits of docs/spec.md §3:
///
/// * stiffness ζ = 10 N/m gives ω_n = √(ζ/m) ≈ 0.5 rad/s in x and y; the damping
///   36 N/(m/s) is ξ ≈ 0.9 of critical. In yaw ζ_ψ = 4 N·m/rad (ω_n ≈ 1.5 rad/s, so
///   a 45° error just reaches the 3 N·m limit) with 4.9 N·m/(rad/s) (ξ ≈ 0.9).
/// * η = 100 N·m³ makes the repulsion balance the 15–20 N attractive pull of a goal
///   1.5–2 m behind the diver at D ≈ 0.74 m and reach the 30 N force limit at
///   D ≈ 0.71 m, so the robot slides around the diver well outside the 0.5 m switch
///   (on the surrogate of S3, the closest approach is 0.61 m for the plain field and
///   0.58 m for the improved one; η = 30 gave 0.56 m and 0.53 m).
/// * ζ_int = 2 N/(m·s) respects the Routh bound k_d·ζ > m·ζ_int (36·10 > 40·2 by a
///   factor 4.5); its clamp of 2 m·s caps the integral force at 4 N, 1.5 times the
///   2.6 N surge drag at the 0.25 m/s of S4. The integral is frozen, and its force off,
///   within Q* of a diver (`integral_off_radius`): there the repulsion holds the robot
///   off its goal on purpose, and an integral charged against it would later push the
///   robot into the diver.
/// * Structures (issue 17): the diver repulsion's form on the distance D_s from the
///   robot's centre to a structure's boundary, η_s = 80 N·m³, Q*_s = 2 m. The robot
///   (radius 0.5 m, docs/spec.md §3) touches a structure at D_s = 0.5 m, where the
///   repulsion is capped (`structure_min_distance`, 480 N, far beyond the limits). The
///   force is 5.9 N at D_s = 1.5 m, 18.5 N at 1.2 m and reaches the 30 N force limit at
///   1.07 m, 0.57 m off the robot's body: from there the 30 N thrust and the drag stop
///   the robot from the 1.1 m/s the default field reaches toward a goal 8 m away (the
///   `thaus-sim` site tests; η_s = 20 with Q*_s = 1.5 m let it touch a face square to
///   its path, η_s = 60 with Q*_s = 2 m stopped it 3 mm short, 80 stops it 6.5 cm short
///   and passes a piling 0.21 m off). The price is a goal inside Q*_s of a structure held
///   off by F/ζ: 0.59 m at D_s = 1.5 m. Q*_s is larger than the divers' Q* because D_s is
///   measured to the robot's centre and the structures do not move out of the way. The
///   attractive switch and the integral freeze stay diver-only: a structure never needs
///   the goal switched off, and a goal next to a hull (station keeping in a current)
///   needs the integral. A face square to the path with the goal straight behind it is
///   a local minimum the field cannot leave (it stops in front of it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReactiveSettings {
    /// Attractive proportional constants ζ of eqs. 12–13, per channel (x, y, yaw).
    pub zeta: [f64; 3],
    /// Repulsive gain η of eqs. 14–15 (N·m³: U_rep is in J and (1/D − 1/Q*)² in 1/m²).
    pub eta: f64,
    /// Threshold distance Q* beyond which a diver does not repel (m).
    pub q_star: f64,
    /// Distance from any diver below which the attractive position potential and the
    /// integral force are switched off and the integral is frozen (m).
    pub attractive_off_radius: f64,
    /// Distance from any diver below which the position integral is frozen and its
    /// force is off (m); in effect never smaller than `attractive_off_radius`.
    pub integral_off_radius: f64,
    /// Distance below which the repulsive potential continues linearly with the slope it
    /// has at this distance, so that its gradient stays finite as D → 0 (m).
    pub min_distance: f64,
    /// Distance of the goal to the reference diver's port side (m); negative puts it to
    /// starboard.
    pub goal_port_offset: f64,
    /// Distance ahead of the reference diver of the point the goal heading looks at (m).
    pub goal_lookahead: f64,
    /// Velocity damping k_d on the absolute robot velocity, per channel: the term
    /// −k_d·V that damps the plain field (eq. 16 with V_goal = 0).
    pub damping: [f64; 3],
    /// Velocity-matching constants ζ_v of eq. 16, on V − V_goal, per channel.
    pub zeta_v: [f64; 3],
    /// Integral constants ζ_int of ∇U_int = ζ_int ∫(q − q_goal) dt, per channel.
    pub zeta_int: [f64; 3],
    /// Anti-windup clamp of the integral state |∫(q − q_goal) dt|, per channel
    /// (m·s for x and y, rad·s for yaw).
    pub integral_limit: [f64; 3],
    /// Input limits of the body-frame command (|X| N, |Y| N, |N| N·m).
    pub tau_max: [f64; 3],
    /// Repulsive gain η_s of a static structure (N·m³): the form of eqs. 14–15 on the
    /// distance D_s from the robot's centre to the structure's boundary.
    pub structure_eta: f64,
    /// Distance D_s beyond which a structure does not repel (m).
    pub structure_q_star: f64,
    /// Distance D_s below which a structure's repulsive potential continues linearly
    /// with the slope it has there (m): the cap of its force, which also pushes a robot
    /// that is inside a structure out of it.
    pub structure_min_distance: f64,
}

/// Position stiffness of the defaults (N/m).
const ZETA_POS: f64 = 10.0;
/// Heading stiffness of the defaults (N·m/rad).
const ZETA_YAW: f64 = 4.0;
/// Position velocity gain of the defaults (N/(m/s)), about 0.9 of critical damping.
const KD_POS: f64 = 36.0;
/// Yaw-rate gain of the defaults (N·m/(rad/s)), about 0.9 of critical damping.
const KD_YAW: f64 = 4.9;
/// Default repulsive gain of a structure (N·m³), see [`ReactiveSettings`].
pub const DEFAULT_STRUCTURE_ETA: f64 = 80.0;
/// Default threshold distance of a structure's repulsion (m), see [`ReactiveSettings`].
pub const DEFAULT_STRUCTURE_Q_STAR: f64 = 2.0;
/// Default distance of the cap of a structure's repulsion (m): the robot radius of
/// docs/spec.md §3, at which the robot touches the structure.
pub const DEFAULT_STRUCTURE_MIN_DISTANCE: f64 = params::ROBOT_RADIUS;

impl Default for ReactiveSettings {
    fn default() -> Self {
        Self {
            zeta: [ZETA_POS, ZETA_POS, ZETA_YAW],
            eta: 100.0,
            q_star: params::Q_STAR,
            attractive_off_radius: params::ATTRACTIVE_OFF_RADIUS,
            integral_off_radius: params::Q_STAR,
            min_distance: 0.1,
            goal_port_offset: 1.0,
            goal_lookahead: 1.0,
            damping: [0.0; 3],
            zeta_v: [KD_POS, KD_POS, KD_YAW],
            zeta_int: [2.0, 2.0, 0.5],
            integral_limit: [2.0, 2.0, 2.0],
            tau_max: params::TAU_MAX,
            structure_eta: DEFAULT_STRUCTURE_ETA,
            structure_q_star: DEFAULT_STRUCTURE_Q_STAR,
            structure_min_distance: DEFAULT_STRUCTURE_MIN_DISTANCE,
        }
    }
}

impl ReactiveSettings {
    /// The potential field alone (eqs. 11–15, the first run of S4 and the field of S3):
    /// the [`Default`] gains with velocity matching and integral off, and the same
    /// velocity gains applied as plain damping −k_d·V instead.
    pub fn plain() -> Self {
        let d = Self::default();
        Self {
            damping: d.zeta_v,
            zeta_v: [0.0; 3],
            zeta_int: [0.0; 3],
            ..d
        }
    }

    /// Checks every field; the error names the first bad field and its value.
    ///
    /// Gains, radii and limits must be finite and non-negative; η, Q*, the minimum
    /// distance and the input limits strictly positive, with the minimum distance below
    /// Q* (and likewise the three structure settings); the port offset finite and the look-ahead non-negative, not both zero (the
    /// goal heading would be undefined).
    ///
    /// # Errors
    ///
    /// `ReactiveError::Input` naming the first bad field, a channel as in `zeta[2] (yaw)`:
    /// `InputError::NotFinite` or `InputError::OutOfRange` for a value outside the ranges above,
    /// `InputError::OutOfRange` naming `min_distance` when it is not below `q_star`,
    /// `InputError::Invalid` naming `goal_lookahead` when it and `goal_port_offset` are both 0.
    pub fn validate(&self) -> Result<(), ReactiveError> {
        fn channels(
            name: &str,
            v: &[f64; 3],
            check: fn(&str, f64) -> Result<f64, InputError>,
        ) -> Result<(), InputError> {
            for (k, x) in v.iter().enumerate() {
                check(&format!("{name}[{k}] ({})", CHANNELS[k]), *x)?;
            }
            Ok(())
        }
        channels("zeta", &self.zeta, non_negative)?;
        positive("eta", self.eta)?;
        positive("q_star", self.q_star)?;
        non_negative("attractive_off_radius", self.attractive_off_radius)?;
        non_negative("integral_off_radius", self.integral_off_radius)?;
        positive("min_distance", self.min_distance)?;
        if self.min_distance >= self.q_star {
            return Err(out_of_range(
                "min_distance",
                self.min_distance,
                &format!("< q_star = {}", self.q_star),
            )
            .into());
        }
        finite("goal_port_offset", self.goal_port_offset)?;
        non_negative("goal_lookahead", self.goal_lookahead)?;
        if self.goal_port_offset == 0.0 && self.goal_lookahead == 0.0 {
            return Err(InputError::Invalid {
                field: "goal_lookahead".to_owned(),
                value: "0".to_owned(),
                reason: "with goal_port_offset = 0 the goal heading is undefined".to_owned(),
            }
            .into());
        }
        channels("damping", &self.damping, non_negative)?;
        channels("zeta_v", &self.zeta_v, non_negative)?;
        channels("zeta_int", &self.zeta_int, non_negative)?;
        channels("integral_limit", &self.integral_limit, non_negative)?;
        channels("tau_max", &self.tau_max, positive)?;
        positive("structure_eta", self.structure_eta)?;
        positive("structure_q_star", self.structure_q_star)?;
        positive("structure_min_distance", self.structure_min_distance)?;
        if self.structure_min_distance >= self.structure_q_star {
            return Err(out_of_range(
                "structure_min_distance",
                self.structure_min_distance,
                &format!("< structure_q_star = {}", self.structure_q_star),
            )
            .into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_use_spec_parameters() {
        let d = ReactiveSettings::default();
        d.validate().unwrap();
        ReactiveSettings::plain().validate().unwrap();
        assert_eq!(d.q_star, params::Q_STAR);
        assert_eq!(d.attractive_off_radius, params::ATTRACTIVE_OFF_RADIUS);
        assert_eq!(d.tau_max, params::TAU_MAX);
        let p = ReactiveSettings::plain();
        assert_eq!(p.zeta_v, [0.0; 3]);
        assert_eq!(p.zeta_int, [0.0; 3]);
        assert!(p.damping.iter().all(|&k| k > 0.0));
    }

    fn field_of(e: ReactiveError) -> (String, String) {
        match e {
            ReactiveError::Input(InputError::OutOfRange { field, value, .. })
            | ReactiveError::Input(InputError::NotFinite { field, value }) => {
                (field, value.to_string())
            }
            ReactiveError::Input(InputError::Invalid { field, value, .. }) => (field, value),
            other => panic!("unexpected error {other:?}"),
        }
    }

    #[test]
    fn bad_settings_give_typed_errors_naming_field_and_value() {
        let d = ReactiveSettings::default();
        let cases: Vec<(ReactiveSettings, &str, &str)> = vec![
            (ReactiveSettings { eta: -1.0, ..d }, "eta", "-1"),
            (ReactiveSettings { eta: 0.0, ..d }, "eta", "0"),
            (
                ReactiveSettings {
                    zeta: [1.0, f64::NAN, 1.0],
                    ..d
                },
                "zeta[1] (y)",
                "NaN",
            ),
            (ReactiveSettings { q_star: 0.0, ..d }, "q_star", "0"),
            (
                ReactiveSettings {
                    min_distance: 0.9,
                    ..d
                },
                "min_distance",
                "0.9",
            ),
            (
                ReactiveSettings {
                    attractive_off_radius: -0.5,
                    ..d
                },
                "attractive_off_radius",
                "-0.5",
            ),
            (
                ReactiveSettings {
                    integral_off_radius: -0.1,
                    ..d
                },
                "integral_off_radius",
                "-0.1",
            ),
            (
                ReactiveSettings {
                    goal_lookahead: -1.0,
                    ..d
                },
                "goal_lookahead",
                "-1",
            ),
            (
                ReactiveSettings {
                    goal_port_offset: 0.0,
                    goal_lookahead: 0.0,
                    ..d
                },
                "goal_lookahead",
                "0",
            ),
            (
                ReactiveSettings {
                    damping: [0.0, 0.0, -2.0],
                    ..d
                },
                "damping[2] (yaw)",
                "-2",
            ),
            (
                ReactiveSettings {
                    zeta_v: [-1.0, 0.0, 0.0],
                    ..d
                },
                "zeta_v[0] (x)",
                "-1",
            ),
            (
                ReactiveSettings {
                    zeta_int: [0.0, f64::INFINITY, 0.0],
                    ..d
                },
                "zeta_int[1] (y)",
                "inf",
            ),
            (
                ReactiveSettings {
                    integral_limit: [-1.0, 0.0, 0.0],
                    ..d
                },
                "integral_limit[0] (x)",
                "-1",
            ),
            (
                ReactiveSettings {
                    tau_max: [30.0, 30.0, 0.0],
                    ..d
                },
                "tau_max[2] (yaw)",
                "0",
            ),
            (
                ReactiveSettings {
                    structure_eta: -1.0,
                    ..d
                },
                "structure_eta",
                "-1",
            ),
            (
                ReactiveSettings {
                    structure_q_star: f64::NAN,
                    ..d
                },
                "structure_q_star",
                "NaN",
            ),
            (
                ReactiveSettings {
                    structure_min_distance: 2.0,
                    ..d
                },
                "structure_min_distance",
                "2",
            ),
        ];
        for (s, field, value) in cases {
            let e = s.validate().unwrap_err();
            let msg = e.to_string();
            assert!(msg.contains(field) && msg.contains(value), "{msg}");
            assert_eq!(field_of(e), (field.to_owned(), value.to_owned()));
        }
    }
}
