//! The swimmer: a truth model of a diver who swims like a diver (issue 17). The maths is
//! in the crate docs ("Swimmer").

use nalgebra::Vector2;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use thaus_core::obstacle::Obstacle;
use thaus_core::validate::{self, out_of_range};
use thaus_core::{InputError, angle, params};

use crate::error::DiverError;
use crate::model::DiverState;
use crate::noise::check_dt;

/// Default cruise speed μ (m/s): the middle of the 0.3–0.6 m/s at which divers fin
/// while they swim to a task (a relaxed scuba cruise; the 0.25 m/s of S4 and S5 is the
/// slow end).
pub const DEFAULT_CRUISE_SPEED: f64 = 0.4;
/// Default stationary standard deviation σ_s of the speed about cruise (m/s): the speed
/// varies by about ±0.1 m/s with the kick cycle and the diver's attention, so that 95 %
/// of the time it is within 0.2–0.6 m/s.
pub const DEFAULT_SPEED_STD: f64 = 0.1;
/// Default correlation time T_s of the speed (s): a diver changes pace over several kick
/// cycles (a cycle is 1–2 s), not from one kick to the next.
pub const DEFAULT_SPEED_TIME: f64 = 5.0;
/// Default hard speed bound s_max (m/s): about the sprint speed of a finning diver with
/// equipment; no diver of the model ever swims faster.
pub const DEFAULT_MAX_SPEED: f64 = 1.0;
/// Default stationary standard deviation σ_ω of the wandering turn rate (rad/s): with
/// [`DEFAULT_TURN_RATE_TIME`] the heading's spread grows as √(2σ_ω²T_ω·t), 0.39 rad (22°)
/// after 15 s, as a diver keeps a course to a task within some tens of degrees.
pub const DEFAULT_TURN_RATE_STD: f64 = 0.05;
/// Default correlation time T_ω of the wandering turn rate (s): a course correction
/// lasts a couple of seconds, so the heading changes smoothly.
pub const DEFAULT_TURN_RATE_TIME: f64 = 2.0;
/// Default bound ω_max on the turn rate (rad/s), the wandering and the avoiding turn
/// together: 29°/s, a half turn in 6.3 s, a turning circle of radius 0.8 m at the default
/// cruise speed (2 m at the speed bound).
pub const DEFAULT_MAX_TURN_RATE: f64 = 0.5;
/// Default turning distance L (m): the diver starts to turn away from a wall or a
/// structure once its body is within L of it, and turns at the full rate within L/2 —
/// 1 m, more than the 0.8 m turning radius at cruise speed, so a diver at cruise turns
/// parallel to a wall before it has to brake.
pub const DEFAULT_TURN_DISTANCE: f64 = 2.0;
/// Default braking time τ (s): near a wall or a structure the diver's approach speed
/// toward it is at most its body's distance over τ (0.5 m/s at 0.5 m), so a diver that
/// has not turned away in time slows down instead of touching it.
pub const DEFAULT_BRAKE_TIME: f64 = 1.0;
/// Default clearance c (m): the diver's body radius of docs/spec.md §3 (0.5 m); the
/// diver's centre stays at least c inside the walls and c away from every structure.
pub const DEFAULT_CLEARANCE: f64 = params::DIVER_RADIUS;

/// The parameters of a [`Swimmer`]; [`Default`] gives the documented defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwimmerParams {
    /// Cruise speed μ (m/s), 0 ≤ μ ≤ `max_speed`: the mean the speed reverts to.
    pub cruise_speed: f64,
    /// Stationary standard deviation σ_s ≥ 0 of the speed about μ (m/s).
    pub speed_std: f64,
    /// Correlation time T_s > 0 of the speed (s).
    pub speed_time: f64,
    /// Hard speed bound s_max > 0 (m/s).
    pub max_speed: f64,
    /// Stationary standard deviation σ_ω ≥ 0 of the wandering turn rate (rad/s).
    pub turn_rate_std: f64,
    /// Correlation time T_ω > 0 of the wandering turn rate (s).
    pub turn_rate_time: f64,
    /// Bound ω_max > 0 of the turn rate (rad/s).
    pub max_turn_rate: f64,
    /// Turning distance L > 0 (m) of the body from a wall or a structure.
    pub turn_distance: f64,
    /// Braking time τ > 0 (s).
    pub brake_time: f64,
    /// Clearance c ≥ 0 (m) of the diver's centre from the walls and the structures.
    pub clearance: f64,
}

impl Default for SwimmerParams {
    fn default() -> Self {
        Self {
            cruise_speed: DEFAULT_CRUISE_SPEED,
            speed_std: DEFAULT_SPEED_STD,
            speed_time: DEFAULT_SPEED_TIME,
            max_speed: DEFAULT_MAX_SPEED,
            turn_rate_std: DEFAULT_TURN_RATE_STD,
            turn_rate_time: DEFAULT_TURN_RATE_TIME,
            max_turn_rate: DEFAULT_MAX_TURN_RATE,
            turn_distance: DEFAULT_TURN_DISTANCE,
            brake_time: DEFAULT_BRAKE_TIME,
            clearance: DEFAULT_CLEARANCE,
        }
    }
}

impl SwimmerParams {
    /// Checks every field (`diver.cruise_speed`, …, `diver.clearance`).
    ///
    /// # Errors
    ///
    /// `DiverError::Input` naming the first bad field: a value not finite, a standard
    /// deviation or the clearance negative, a time, a bound or the turning distance ≤ 0,
    /// or `diver.cruise_speed` above `max_speed`.
    pub fn validate(&self) -> Result<(), DiverError> {
        validate::non_negative("diver.cruise_speed", self.cruise_speed)?;
        validate::non_negative("diver.speed_std", self.speed_std)?;
        validate::positive("diver.speed_time", self.speed_time)?;
        validate::positive("diver.max_speed", self.max_speed)?;
        validate::non_negative("diver.turn_rate_std", self.turn_rate_std)?;
        validate::positive("diver.turn_rate_time", self.turn_rate_time)?;
        validate::positive("diver.max_turn_rate", self.max_turn_rate)?;
        validate::positive("diver.turn_distance", self.turn_distance)?;
        validate::positive("diver.brake_time", self.brake_time)?;
        validate::non_negative("diver.clearance", self.clearance)?;
        if self.cruise_speed > self.max_speed {
            return Err(out_of_range(
                "diver.cruise_speed",
                self.cruise_speed,
                &format!("<= max_speed = {}", validate::compact(self.max_speed)),
            )
            .into());
        }
        Ok(())
    }
}

/// The walls of a rectangular tank, x_min ≤ x ≤ x_max, y_min ≤ y ≤ y_max (m, world
/// frame): the site's boundary a [`Swimmer`] stays inside.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Walls {
    /// Lower x wall (m).
    pub x_min: f64,
    /// Upper x wall (m).
    pub x_max: f64,
    /// Lower y wall (m).
    pub y_min: f64,
    /// Upper y wall (m).
    pub y_max: f64,
}

impl Walls {
    /// Walls with the bounds given; `field` names them in errors (`field.x_min`, …).
    ///
    /// # Errors
    ///
    /// `InputError` naming `field.x_min` … `field.y_max` when a bound is not finite, or
    /// `field.x_max` (`field.y_max`) when it is not above `x_min` (`y_min`).
    pub fn new(
        field: &str,
        x_min: f64,
        x_max: f64,
        y_min: f64,
        y_max: f64,
    ) -> Result<Self, InputError> {
        let w = Self {
            x_min,
            x_max,
            y_min,
            y_max,
        };
        w.validate(field)?;
        Ok(w)
    }

    /// Checks the bounds, as [`Walls::new`].
    ///
    /// # Errors
    ///
    /// As [`Walls::new`].
    pub fn validate(&self, field: &str) -> Result<(), InputError> {
        for (k, v) in [
            ("x_min", self.x_min),
            ("x_max", self.x_max),
            ("y_min", self.y_min),
            ("y_max", self.y_max),
        ] {
            validate::finite(&format!("{field}.{k}"), v)?;
        }
        if self.x_min >= self.x_max {
            return Err(out_of_range(
                &format!("{field}.x_max"),
                self.x_max,
                &format!("> {field}.x_min = {}", validate::compact(self.x_min)),
            ));
        }
        if self.y_min >= self.y_max {
            return Err(out_of_range(
                &format!("{field}.y_max"),
                self.y_max,
                &format!("> {field}.y_min = {}", validate::compact(self.y_min)),
            ));
        }
        Ok(())
    }

    /// The distance of `p` to each wall (positive inside) with the wall's inward unit
    /// normal: x_min, x_max, y_min, y_max.
    pub fn distances(&self, p: &Vector2<f64>) -> [(f64, Vector2<f64>); 4] {
        [
            (p.x - self.x_min, Vector2::new(1.0, 0.0)),
            (self.x_max - p.x, Vector2::new(-1.0, 0.0)),
            (p.y - self.y_min, Vector2::new(0.0, 1.0)),
            (self.y_max - p.y, Vector2::new(0.0, -1.0)),
        ]
    }
}

/// What a [`Swimmer`] swims among: the tank walls (if any) and the static structures.
#[derive(Debug, Clone, Copy, Default)]
pub struct Site<'a> {
    /// The walls it stays inside; `None`: open water.
    pub walls: Option<&'a Walls>,
    /// The structures it stays away from.
    pub obstacles: &'a [Obstacle],
}

impl Site<'_> {
    /// Every boundary of the site at `p`: its distance to `p` (positive on the free side)
    /// and the unit direction away from it (a subgradient of the distance).
    fn boundaries<'s>(
        &'s self,
        p: &'s Vector2<f64>,
    ) -> impl Iterator<Item = (f64, Vector2<f64>)> + 's {
        self.walls
            .into_iter()
            .flat_map(move |w| w.distances(p))
            .chain(
                self.obstacles
                    .iter()
                    .map(move |o| o.distance_and_direction(p)),
            )
    }
}

/// The state of a [`Swimmer`]: position, speed, heading and the wandering part of its
/// turn rate (the state the Ornstein–Uhlenbeck processes need beyond (x, y, ẋ, ẏ)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwimmerState {
    /// Position (m, world frame).
    pub position: Vector2<f64>,
    /// Speed s, in [0, s_max] (m/s).
    pub speed: f64,
    /// Heading θ (rad), the direction of swimming, wrapped to [−π, π).
    pub heading: f64,
    /// The wandering turn rate ω_w (rad/s).
    pub turn_rate: f64,
}

impl SwimmerState {
    /// The diver state (x, y, ẋ, ẏ): the position and the swimming velocity s·(cos θ,
    /// sin θ).
    pub fn diver_state(&self) -> DiverState {
        let (sin, cos) = self.heading.sin_cos();
        DiverState::new(
            self.position.x,
            self.position.y,
            self.speed * cos,
            self.speed * sin,
        )
    }
}

/// A diver who swims like a diver: an Ornstein–Uhlenbeck speed about a cruise speed
/// under a hard bound, a slowly wandering heading (an Ornstein–Uhlenbeck turn rate), and
/// smooth turns, at a bounded rate, away from the tank walls and the site's structures;
/// near them it brakes, so it never leaves the walls nor comes within its clearance of a
/// structure. A truth model only: it is not Gaussian and has no prediction matrices (the
/// planners keep the constant-velocity model). The maths is in the crate docs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Swimmer {
    dt: f64,
    params: SwimmerParams,
    /// e^(−dt/T_s) and σ_s·√(1 − e^(−2dt/T_s)).
    speed_decay: f64,
    speed_noise: f64,
    /// e^(−dt/T_ω) and σ_ω·√(1 − e^(−2dt/T_ω)).
    turn_decay: f64,
    turn_noise: f64,
    /// β = min(dt/τ, 1/2): the largest fraction of its margin a step may close.
    brake: f64,
}

impl Swimmer {
    /// A swimmer at step `dt` with `params`.
    ///
    /// # Errors
    ///
    /// `DiverError::Input` naming `diver.dt` when `dt` is not finite or ≤ 0, or the field
    /// [`SwimmerParams::validate`] refuses.
    pub fn new(dt: f64, params: &SwimmerParams) -> Result<Self, DiverError> {
        let dt = check_dt(dt)?;
        params.validate()?;
        // exp_m1 keeps 1 − e^(−x) accurate for short steps.
        let ou = |time: f64, std: f64| {
            let one_minus = -(-2.0 * dt / time).exp_m1();
            ((-dt / time).exp(), std * one_minus.sqrt())
        };
        let (speed_decay, speed_noise) = ou(params.speed_time, params.speed_std);
        let (turn_decay, turn_noise) = ou(params.turn_rate_time, params.turn_rate_std);
        Ok(Self {
            dt,
            params: *params,
            speed_decay,
            speed_noise,
            turn_decay,
            turn_noise,
            brake: (dt / params.brake_time).min(0.5),
        })
    }

    /// The swimmer with the default [`SwimmerParams`].
    ///
    /// # Errors
    ///
    /// `DiverError::Input` naming `diver.dt` when `dt` is not finite or ≤ 0.
    pub fn reference(dt: f64) -> Result<Self, DiverError> {
        Self::new(dt, &SwimmerParams::default())
    }

    /// The step dt (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The parameters.
    pub fn params(&self) -> &SwimmerParams {
        &self.params
    }

    /// The swimmer state of a diver at `x` = (x, y, ẋ, ẏ): speed ‖(ẋ, ẏ)‖ (at most
    /// s_max), heading that of the velocity, or `heading` below 1e-6 m/s
    /// (docs/spec.md §1), and no wandering turn rate yet.
    pub fn start(&self, x: &DiverState, heading: f64) -> SwimmerState {
        let v = Vector2::new(x[2], x[3]);
        SwimmerState {
            position: Vector2::new(x[0], x[1]),
            speed: v.norm().min(self.params.max_speed),
            heading: crate::heading::heading(&v, heading),
            turn_rate: 0.0,
        }
    }

    /// The smallest margin of `p` over the site's boundaries: distance minus the
    /// clearance c, positive when the diver's body is clear of every wall and structure;
    /// +∞ on a site without any.
    pub fn margin(&self, p: &Vector2<f64>, site: &Site<'_>) -> f64 {
        site.boundaries(p)
            .map(|(d, _)| d - self.params.clearance)
            .fold(f64::INFINITY, f64::min)
    }

    /// The avoidance turn rate ω_a at position `p` and heading `heading` (rad/s): zero
    /// with every boundary further than L from the body, up to ω_max near one.
    pub fn avoidance(&self, p: &Vector2<f64>, heading: f64, site: &Site<'_>) -> f64 {
        let l = self.params.turn_distance;
        let half = 0.5 * l;
        let mut escape = Vector2::zeros();
        let mut strength: f64 = 0.0;
        for (d, n) in site.boundaries(p) {
            let m = d - self.params.clearance;
            if m >= l {
                continue;
            }
            // Smoothstep from 0 at m = L to 1 at m = L/2 (C¹): the strength of the turn.
            let u = ((l - m) / half).clamp(0.0, 1.0);
            let w = u * u * (3.0 - 2.0 * u);
            strength = strength.max(w);
            // Its say in the direction grows as L/2 over the margin inside L/2, so that
            // the nearest boundary decides between two close ones (a corridor).
            escape += n * (w * half / m.max(1e-9 * half));
        }
        if strength == 0.0 || escape.norm_squared() == 0.0 {
            return 0.0;
        }
        let off = angle::diff(escape.y.atan2(escape.x), heading);
        self.params.max_turn_rate * strength * (off / std::f64::consts::FRAC_PI_2).clamp(-1.0, 1.0)
    }

    /// The step's displacement `chord` from `p` after braking: the approach to the
    /// boundary that is most in excess is cut to β of its margin (the diver slides along
    /// it), then the whole displacement is scaled so that no boundary's margin closes by
    /// more than β of itself.
    fn brake(&self, p: &Vector2<f64>, chord: Vector2<f64>, site: &Site<'_>) -> Vector2<f64> {
        let c = self.params.clearance;
        let excess = |delta: &Vector2<f64>, d: f64, n: &Vector2<f64>| {
            -n.dot(delta) - self.brake * (d - c).max(0.0)
        };
        let worst = site
            .boundaries(p)
            .map(|(d, n)| (excess(&chord, d, &n), n))
            .fold(
                (0.0, Vector2::zeros()),
                |a, b| if b.0 > a.0 { b } else { a },
            );
        if worst.0 <= 0.0 {
            return chord;
        }
        let slid = chord + worst.1 * worst.0;
        let mut scale: f64 = 1.0;
        for (d, n) in site.boundaries(p) {
            let approach = -n.dot(&slid);
            if approach > 0.0 {
                scale = scale.min(self.brake * (d - c).max(0.0) / approach);
            }
        }
        slid * scale
    }

    /// One step from `s` on `site`, with the standard normal draws `xi` = (ξ_s, ξ_ω) of
    /// the speed and the wandering turn rate (zero: the noise-free mean step).
    pub fn step_with(&self, s: &SwimmerState, site: &Site<'_>, xi: [f64; 2]) -> SwimmerState {
        let p = &self.params;
        let dt = self.dt;
        let omega = (s.turn_rate + self.avoidance(&s.position, s.heading, site))
            .clamp(-p.max_turn_rate, p.max_turn_rate);
        // The arc at speed s and turn rate ω held over the step: the chord has the mean
        // heading θ + ω·dt/2 and the length s·dt·sinc(ω·dt/2).
        let half = 0.5 * omega * dt;
        let sinc = if half.abs() < 1e-4 {
            1.0 - half * half / 6.0
        } else {
            half.sin() / half
        };
        let (sin, cos) = (s.heading + half).sin_cos();
        let chord = Vector2::new(cos, sin) * (s.speed * dt * sinc);
        let speed = (p.cruise_speed
            + self.speed_decay * (s.speed - p.cruise_speed)
            + self.speed_noise * xi[0])
            .clamp(0.0, p.max_speed);
        // Round-off guard: a step that would leave a margin non-positive in floating point
        // (after many steps of pushing into a corner the margins are tiny) is not taken.
        let mut position = s.position + self.brake(&s.position, chord, site);
        if self.margin(&position, site) <= 0.0 && self.margin(&s.position, site) > 0.0 {
            position = s.position;
        }
        SwimmerState {
            position,
            speed,
            heading: angle::wrap(s.heading + omega * dt),
            turn_rate: self.turn_decay * s.turn_rate + self.turn_noise * xi[1],
        }
    }

    /// The noise-free step (ξ = 0).
    pub fn mean_step(&self, s: &SwimmerState, site: &Site<'_>) -> SwimmerState {
        self.step_with(s, site, [0.0, 0.0])
    }

    /// One true step, its two standard normal draws (speed first) from `rng`.
    pub fn sample_step<R: Rng + ?Sized>(
        &self,
        s: &SwimmerState,
        site: &Site<'_>,
        rng: &mut R,
    ) -> SwimmerState {
        let a: f64 = StandardNormal.sample(rng);
        let b: f64 = StandardNormal.sample(rng);
        self.step_with(s, site, [a, b])
    }

    /// A true trajectory of `steps` steps from `s0`: `steps + 1` states, `s0` first.
    pub fn sample_trajectory<R: Rng + ?Sized>(
        &self,
        s0: &SwimmerState,
        site: &Site<'_>,
        steps: usize,
        rng: &mut R,
    ) -> Vec<SwimmerState> {
        let mut out = Vec::with_capacity(steps + 1);
        let mut s = *s0;
        out.push(s);
        for _ in 0..steps {
            s = self.sample_step(&s, site, rng);
            out.push(s);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use thaus_core::testing::assert_close;

    #[test]
    fn noise_free_speed_follows_the_exact_ou_mean_at_any_step() {
        // E[s_t] = μ + (s_0 − μ)e^(−t/T_s), whatever dt divides t.
        let p = SwimmerParams::default();
        for dt in [0.1, 0.25, 1.0, 2.5] {
            let m = Swimmer::new(dt, &p).unwrap();
            let mut s = m.start(&DiverState::new(0.0, 0.0, 0.9, 0.0), 0.0);
            let steps = (10.0 / dt) as usize;
            for _ in 0..steps {
                s = m.mean_step(&s, &Site::default());
            }
            let expected = p.cruise_speed + (0.9 - p.cruise_speed) * (-10.0 / p.speed_time).exp();
            assert_close(expected, s.speed, 1e-12, 0.0);
        }
    }

    #[test]
    fn a_held_turn_rate_swims_the_arc_exactly() {
        let p = SwimmerParams {
            speed_std: 0.0,
            turn_rate_std: 0.0,
            ..Default::default()
        };
        let m = Swimmer::new(0.5, &p).unwrap();
        // From the origin, heading 0 at 0.4 m/s, turning at 0.2 rad/s in open water.
        let s = SwimmerState {
            position: Vector2::zeros(),
            speed: 0.4,
            heading: 0.0,
            turn_rate: 0.2,
        };
        let next = m.mean_step(&s, &Site::default());
        // x = (s/ω) sin(ω dt), y = (s/ω)(1 − cos(ω dt)).
        assert_close(2.0 * (0.1f64).sin(), next.position.x, 1e-14, 0.0);
        assert_close(2.0 * (1.0 - (0.1f64).cos()), next.position.y, 1e-12, 0.0);
        assert_close(0.1, next.heading, 1e-15, 0.0);
        assert_close(
            0.2 * (-0.5f64 / p.turn_rate_time).exp(),
            next.turn_rate,
            1e-15,
            0.0,
        );
    }

    #[test]
    fn bad_parameters_are_named() {
        let d = SwimmerParams::default();
        for (p, field) in [
            (
                SwimmerParams {
                    cruise_speed: 1.5,
                    ..d
                },
                "diver.cruise_speed",
            ),
            (
                SwimmerParams {
                    speed_std: -0.1,
                    ..d
                },
                "diver.speed_std",
            ),
            (
                SwimmerParams {
                    speed_time: 0.0,
                    ..d
                },
                "diver.speed_time",
            ),
            (
                SwimmerParams {
                    max_speed: f64::NAN,
                    ..d
                },
                "diver.max_speed",
            ),
            (
                SwimmerParams {
                    max_turn_rate: 0.0,
                    ..d
                },
                "diver.max_turn_rate",
            ),
            (
                SwimmerParams {
                    turn_distance: -1.0,
                    ..d
                },
                "diver.turn_distance",
            ),
            (
                SwimmerParams {
                    brake_time: f64::INFINITY,
                    ..d
                },
                "diver.brake_time",
            ),
            (
                SwimmerParams {
                    clearance: -0.5,
                    ..d
                },
                "diver.clearance",
            ),
        ] {
            let e = Swimmer::new(0.25, &p).unwrap_err().to_string();
            assert!(e.starts_with(field), "{field}: {e}");
        }
        let e = Walls::new("world.walls", 0.0, -1.0, 0.0, 1.0).unwrap_err();
        assert_eq!(e.field(), "world.walls.x_max");
        let e = Walls::new("world.walls", 0.0, 1.0, f64::NAN, 1.0).unwrap_err();
        assert_eq!(e.field(), "world.walls.y_min");
    }

    #[test]
    fn head_on_at_a_wall_the_diver_turns_back_without_touching_it() {
        // Noise off: straight at the x_max wall at the speed bound.
        let p = SwimmerParams {
            cruise_speed: 1.0,
            speed_std: 0.0,
            turn_rate_std: 0.0,
            ..Default::default()
        };
        let m = Swimmer::new(0.25, &p).unwrap();
        let walls = Walls::new("w", -10.0, 10.0, -10.0, 10.0).unwrap();
        let site = Site {
            walls: Some(&walls),
            obstacles: &[],
        };
        let mut s = m.start(&DiverState::new(0.0, 0.0, 1.0, 0.0), 0.0);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut min_margin = f64::INFINITY;
        // 15 s: 7.5 s to the turning band, the turn, and away again.
        for _ in 0..60 {
            let next = m.sample_step(&s, &site, &mut rng);
            let turn = angle::diff(next.heading, s.heading).abs();
            assert!(turn <= p.max_turn_rate * 0.25 + 1e-12, "turned {turn}");
            s = next;
            min_margin = min_margin.min(m.margin(&s.position, &site));
        }
        assert!(min_margin > 0.0, "{min_margin}");
        // It came close (at the speed bound it brakes as well as turns), and swims away.
        assert!(min_margin < 0.5 * p.turn_distance, "{min_margin}");
        assert!(s.heading.cos() < 0.0, "heading {}", s.heading);
    }
}
