//! The true world: vehicle plants, divers (models or scripts), sensors, and the noise
//! streams that drive them.

use nalgebra::{Matrix2, Matrix3, Matrix6, SMatrix, SVector, Vector2, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use thaus_core::obstacle::Obstacle;
use thaus_core::validate::{finite, non_negative, out_of_range, positive, psd};
use thaus_core::{InputError, angle};
use thaus_diver::{Diver, DiverModel, DiverState, Site, Swimmer, SwimmerState, Walls};
use thaus_dynamics::channel::{Channel, ChannelState, FirstOrderPlant, IntegratedChannel};
use thaus_dynamics::coupled::{CoupledModel, Input, State};

use crate::SimError;
use crate::faults::{Manoeuvre, ManoeuvreKind, Outliers, stream_diver_outliers};

/// Stream id of the vehicle process noise (see [`noise_stream`]).
pub const STREAM_VEHICLE: u64 = 0;
/// Stream id of the robot pose sensor.
pub const STREAM_ROBOT_SENSOR: u64 = 1;

/// Stream id of the water current's random walk, 2³³ (clear of the diver streams and of
/// the fault streams at 2³² + …): a current never changes another source's numbers.
pub const STREAM_CURRENT: u64 = 1 << 33;

/// Stream id of diver `i`'s motion noise: 2 + 2i.
pub fn stream_diver_motion(i: usize) -> u64 {
    2 + 2 * i as u64
}

/// Stream id of diver `i`'s position sensor: 3 + 2i.
pub fn stream_diver_sensor(i: usize) -> u64 {
    3 + 2 * i as u64
}

/// The generator of one noise source: ChaCha8 keyed by the run's `seed`, on its own
/// ChaCha stream `stream` (ChaCha's 64-bit stream counter, so the sources are
/// independent sequences of one key). Adding a sensor or a diver never changes the
/// numbers another source draws.
pub fn noise_stream(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// A zero-mean Gaussian sampler with a square-root factor computed once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaussianNoise<const N: usize> {
    cov: SMatrix<f64, N, N>,
    sqrt: SMatrix<f64, N, N>,
}

impl<const N: usize> GaussianNoise<N> {
    /// Noise with covariance `cov` (symmetric positive semi-definite, named `field`).
    ///
    /// # Errors
    ///
    /// `InputError` naming `field` (or, for a NaN or infinite entry, `field[r][c]`) when `cov` is
    /// not finite (`NotFinite`), symmetric (`NotSymmetric`) and positive semi-definite
    /// (`NotPositive`).
    pub fn new(field: &str, cov: SMatrix<f64, N, N>) -> Result<Self, InputError> {
        psd(field, &cov)?;
        let cov = (cov + cov.transpose()) * 0.5;
        let sqrt = psd_cholesky(&cov);
        Ok(Self { cov, sqrt })
    }

    /// Noise with independent axes of standard deviations `std` (each ≥ 0).
    ///
    /// # Errors
    ///
    /// `InputError` naming `field[i]` when a standard deviation is not finite or negative, or
    /// `field[i][i]` when its square overflows.
    pub fn from_std(field: &str, std: [f64; N]) -> Result<Self, InputError> {
        for (i, s) in std.iter().enumerate() {
            non_negative(&format!("{field}[{i}]"), *s)?;
        }
        Self::new(
            field,
            SMatrix::<f64, N, N>::from_diagonal(&SVector::from(std.map(|s| s * s))),
        )
    }

    /// The covariance.
    pub fn cov(&self) -> &SMatrix<f64, N, N> {
        &self.cov
    }

    /// The lower-triangular square-root factor L, L·Lᵀ = the covariance.
    pub fn factor(&self) -> &SMatrix<f64, N, N> {
        &self.sqrt
    }

    /// One draw.
    #[inline]
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> SVector<f64, N> {
        let z = SVector::<f64, N>::from_fn(|_, _| StandardNormal.sample(rng));
        self.sqrt * z
    }
}

/// A lower-triangular L with L·Lᵀ = `a` for a symmetric positive semi-definite `a`:
/// the Cholesky recursion, with a column whose pivot is zero (to round-off) left zero, so
/// a semi-definite covariance (a noise-free axis) samples exactly zero on that axis.
fn psd_cholesky<const N: usize>(a: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    let scale = a.diagonal().iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let tol = scale * 1e-14;
    let mut l = SMatrix::<f64, N, N>::zeros();
    for j in 0..N {
        let d = a[(j, j)] - (0..j).map(|k| l[(j, k)] * l[(j, k)]).sum::<f64>();
        if d <= tol {
            continue;
        }
        let ljj = d.sqrt();
        l[(j, j)] = ljj;
        for i in j + 1..N {
            let s = a[(i, j)] - (0..j).map(|k| l[(i, k)] * l[(j, k)]).sum::<f64>();
            l[(i, j)] = s / ljj;
        }
    }
    l
}

/// The decoupled channel models of paper Sec. III as a planar plant: each world axis
/// (x, y) and the yaw is an independent first-order velocity channel integrated to
/// position, exactly discretised under a zero-order hold
/// ([`thaus_dynamics::channel::IntegratedChannel`]).
///
/// **Forces to joystick units.** The controllers command body forces τ = (X, Y, N). The
/// plant turns them into world forces with the vehicle's true heading,
/// (F_x, F_y) = R(ψ)(X, Y), and each into the joystick units of its channel by
/// f_j = F_j / (M_jj·b_j), with M_jj the effective mass of the matching axis of the
/// coupled model (Table IV: 40.42 kg surge for x, 37.96 kg sway for y, 1.806 kg·m² yaw)
/// and b_j the numerator of the channel plant. This is the map under which a channel
/// at rest accelerates exactly as the coupled model does, b_j·f_j = F_j/M_jj: the two
/// plants differ only in their damping (linear −a_j·v here, quadratic in Table IV).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecoupledPlant {
    channels: [IntegratedChannel; 3],
    force_to_joystick: [f64; 3],
    tau_max: Input,
}

impl DecoupledPlant {
    /// The plant of the given channel plants (x from `plants[0]`, y from `plants[1]`, yaw
    /// from `plants[2]`) with `force_to_joystick` (joystick units per N, per N, per N·m,
    /// each > 0), step `dt` and input limits `tau_max`.
    ///
    /// # Errors
    ///
    /// `SimError::Input` naming `force_to_joystick[j]` or `tau_max[j]` when that entry is not
    /// finite or ≤ 0; `SimError::Dynamics` naming `dt` when `dt` is not finite or ≤ 0.
    pub fn new(
        plants: [FirstOrderPlant; 3],
        force_to_joystick: [f64; 3],
        dt: f64,
        tau_max: Input,
    ) -> Result<Self, SimError> {
        for (j, k) in force_to_joystick.iter().enumerate() {
            positive(&format!("force_to_joystick[{j}]"), *k)?;
        }
        for (j, t) in tau_max.iter().enumerate() {
            positive(&format!("tau_max[{j}]"), *t)?;
        }
        Ok(Self {
            channels: [
                IntegratedChannel::new(plants[0], dt)?,
                IntegratedChannel::new(plants[1], dt)?,
                IntegratedChannel::new(plants[2], dt)?,
            ],
            force_to_joystick,
            tau_max,
        })
    }

    /// The Table I velocity plants (surge for x, sway for y, yaw) with the
    /// acceleration-matching force map of the coupled model `model` (see the type docs),
    /// at the model's step and input limits.
    ///
    /// # Errors
    ///
    /// Only the errors of `DecoupledPlant::new`, which a `CoupledModel` does not produce: its
    /// constructor has validated the masses (so every force map is finite and > 0), the step and
    /// the input limits.
    pub fn table_i(model: &CoupledModel) -> Result<Self, SimError> {
        let plants = Channel::ALL.map(FirstOrderPlant::table_i);
        let m = model.params().mass_diagonal();
        let k = [0, 1, 2].map(|j| 1.0 / (m[j] * plants[j].gain()));
        Self::new(plants, k, model.dt(), model.tau_max())
    }

    /// Joystick units per unit force of (x, y, yaw).
    pub fn force_to_joystick(&self) -> [f64; 3] {
        self.force_to_joystick
    }

    /// The channel plants of (x, y, yaw).
    pub fn plants(&self) -> [FirstOrderPlant; 3] {
        self.channels.map(|c| *c.plant())
    }

    /// One step from the state (x, y, ψ, u, v, r) under the body command τ (used as
    /// given; see [`Plant::saturate`]). The body velocities are rotated into the world
    /// frame with ψ before the step and back with the new ψ after it.
    pub fn step(&self, x: &State, tau: &Input) -> State {
        self.step_in(x, tau, None)
    }

    /// [`DecoupledPlant::step`] in a water current `current` (world, m/s): each world
    /// channel's damping acts on its velocity relative to the water, v̇ = −a(v − v_c) + b·f,
    /// so the channel steps (p, v − v_c) exactly and the result is shifted back by
    /// (v_c·dt, v_c). `None` is still water, bit for bit.
    pub fn step_in(&self, x: &State, tau: &Input, current: Option<Vector2<f64>>) -> State {
        let (s, c) = x[2].sin_cos();
        let (mut vx, mut vy) = (c * x[3] - s * x[4], s * x[3] + c * x[4]);
        if let Some(w) = current {
            vx -= w.x;
            vy -= w.y;
        }
        let (fx, fy) = (c * tau[0] - s * tau[1], s * tau[0] + c * tau[1]);
        let k = &self.force_to_joystick;
        let ch = |j: usize, p: f64, v: f64, f: f64| {
            self.channels[j].step(
                ChannelState {
                    position: p,
                    velocity: v,
                },
                f * k[j],
            )
        };
        let nx = ch(0, x[0], vx, fx);
        let ny = ch(1, x[1], vy, fy);
        let np = ch(2, x[2], x[5], tau[2]);
        let psi = angle::wrap(np.position);
        let (s, c) = psi.sin_cos();
        let (mut wx, mut wy) = (nx.velocity, ny.velocity);
        let (mut px, mut py) = (nx.position, ny.position);
        if let Some(w) = current {
            wx += w.x;
            wy += w.y;
            px += w.x * self.channels[0].dt();
            py += w.y * self.channels[1].dt();
        }
        State::new(px, py, psi, c * wx + s * wy, -s * wx + c * wy, np.velocity)
    }
}

/// The vehicle plant of the truth.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
// One plant per run, on the stack of the caller: the size difference costs nothing, and
// boxing would cost `Copy`.
#[allow(clippy::large_enum_variant)]
pub enum Plant {
    /// The coupled model of Table IV (paper Sec. V-A).
    Coupled(CoupledModel),
    /// The decoupled channel models of Sec. III.
    Decoupled(DecoupledPlant),
}

impl Plant {
    /// The noise-free step under an (already saturated) command.
    #[inline]
    pub fn step(&self, x: &State, tau: &Input) -> State {
        match self {
            Plant::Coupled(m) => m.step(x, tau),
            Plant::Decoupled(d) => d.step(x, tau),
        }
    }

    /// The noise-free step in a water current `current` (velocities over ground; `None`
    /// is [`Plant::step`], bit for bit).
    ///
    /// # Errors
    /// `SimError::Dynamics` naming `current[j]` when the current is not finite.
    #[inline]
    pub fn step_in(
        &self,
        x: &State,
        tau: &Input,
        current: Option<Vector2<f64>>,
    ) -> Result<State, SimError> {
        let Some(c) = current else {
            return Ok(self.step(x, tau));
        };
        Ok(match self {
            Plant::Coupled(m) => m.with_current(c)?.step_over_ground(x, tau),
            Plant::Decoupled(d) => d.step_in(x, tau, Some(c)),
        })
    }

    /// τ clamped to the plant's input limits.
    #[inline]
    pub fn saturate(&self, tau: &Input) -> Input {
        let m = self.tau_max();
        tau.zip_map(&m, |t, l| t.clamp(-l, l))
    }

    /// The input limits (X, Y, N).
    pub fn tau_max(&self) -> Input {
        match self {
            Plant::Coupled(m) => m.tau_max(),
            Plant::Decoupled(d) => d.tau_max,
        }
    }

    /// `coupled` or `decoupled`.
    pub fn name(&self) -> &'static str {
        match self {
            Plant::Coupled(_) => "coupled",
            Plant::Decoupled(_) => "decoupled",
        }
    }
}

/// A half-open time interval [start, end) (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Start (s).
    pub start: f64,
    /// End (s), after the start.
    pub end: f64,
}

impl Interval {
    /// Whether `t` lies in [start, end).
    #[inline]
    pub fn contains(&self, t: f64) -> bool {
        t >= self.start && t < self.end
    }

    /// Checks start and end are finite and end > start.
    ///
    /// # Errors
    ///
    /// `InputError` naming `field.start` or `field.end` when it is not finite, or `field.end`
    /// (`OutOfRange`) when the end is not after the start.
    pub fn validate(&self, field: &str) -> Result<(), InputError> {
        finite(&format!("{field}.start"), self.start)?;
        finite(&format!("{field}.end"), self.end)?;
        if self.end <= self.start {
            return Err(out_of_range(
                &format!("{field}.end"),
                self.end,
                &format!("> start = {}", self.start),
            ));
        }
        Ok(())
    }
}

/// A sensor: a measurement every `period` steps (from step 0), none inside a dropout
/// interval, with additive Gaussian noise of covariance `noise` when the world's noise
/// is on, and optionally outliers ([`Outliers`], a fault of issue 7).
#[derive(Debug, Clone, PartialEq)]
pub struct Sensor<const P: usize> {
    /// Steps between measurements (≥ 1).
    pub period: usize,
    /// Measurement noise.
    pub noise: GaussianNoise<P>,
    /// Intervals of time with no measurement.
    pub dropouts: Vec<Interval>,
    /// Spikes added to some measurements (`None`: none).
    pub outliers: Option<Outliers>,
}

impl<const P: usize> Sensor<P> {
    /// A sensor measuring every step with noise `noise` and no dropouts.
    pub fn every_step(noise: GaussianNoise<P>) -> Self {
        Self {
            period: 1,
            noise,
            dropouts: Vec::new(),
            outliers: None,
        }
    }

    /// Checks the period, the dropouts and the outliers, naming `field.period`,
    /// `field.dropouts[i]`, `field.outlier_probability`, `field.outlier_sigma`.
    ///
    /// # Errors
    ///
    /// `InputError` naming `field.period` when the period is 0, `field.dropouts[i].start` or
    /// `field.dropouts[i].end` for a bad dropout (see `Interval::validate`), or
    /// `field.outlier_probability` or `field.outlier_sigma` for bad outliers (see
    /// `Outliers::validate`).
    pub fn validate(&self, field: &str) -> Result<(), InputError> {
        if self.period == 0 {
            return Err(out_of_range(&format!("{field}.period"), 0.0, ">= 1"));
        }
        for (i, d) in self.dropouts.iter().enumerate() {
            d.validate(&format!("{field}.dropouts[{i}]"))?;
        }
        if let Some(o) = &self.outliers {
            o.validate(field)?;
        }
        Ok(())
    }

    /// Whether the sensor delivers a measurement at `step` (time `t`).
    #[inline]
    pub fn fires(&self, step: usize, t: f64) -> bool {
        step.is_multiple_of(self.period) && !self.dropouts.iter().any(|d| d.contains(t))
    }
}

/// One velocity segment of a scripted diver: velocity `velocity` during [start, end).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Start (s).
    pub start: f64,
    /// End (s).
    pub end: f64,
    /// World velocity (m/s).
    pub velocity: Vector2<f64>,
}

/// A scripted diver: a piecewise-constant velocity, zero outside the segments, which
/// must not overlap. The position is the exact integral of that velocity, so a script
/// is reproduced to rounding at any step. Scripts carry no noise: they are the stand-in
/// for a recorded or choreographed diver (S4).
#[derive(Debug, Clone, PartialEq)]
pub struct Script {
    segments: Vec<Segment>,
}

impl Script {
    /// A script from segments, sorted by start; errors name `field.segments[i]`.
    ///
    /// # Errors
    ///
    /// `InputError` naming `field.segments[i].start` or `field.segments[i].end` when a segment's
    /// times are not finite or its end is not after its start, `field.segments[i].velocity[0]` or
    /// `[1]` when a velocity is not finite, or `field.segments[i].start` (i in start order) when a
    /// segment starts before the previous one ends.
    pub fn new(field: &str, mut segments: Vec<Segment>) -> Result<Self, InputError> {
        for (i, s) in segments.iter().enumerate() {
            let f = format!("{field}.segments[{i}]");
            Interval {
                start: s.start,
                end: s.end,
            }
            .validate(&f)?;
            finite(&format!("{f}.velocity[0]"), s.velocity.x)?;
            finite(&format!("{f}.velocity[1]"), s.velocity.y)?;
        }
        segments.sort_by(|a, b| a.start.total_cmp(&b.start));
        for (i, w) in segments.windows(2).enumerate() {
            if w[1].start < w[0].end {
                return Err(out_of_range(
                    &format!("{field}.segments[{}].start", i + 1),
                    w[1].start,
                    &format!(">= the previous segment's end {}", w[0].end),
                ));
            }
        }
        Ok(Self { segments })
    }

    /// The segments, by start time.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// The velocity at time `t`.
    pub fn velocity(&self, t: f64) -> Vector2<f64> {
        self.segments
            .iter()
            .find(|s| t >= s.start && t < s.end)
            .map_or_else(Vector2::zeros, |s| s.velocity)
    }

    /// ∫ v dt over [t0, t1].
    pub fn displacement(&self, t0: f64, t1: f64) -> Vector2<f64> {
        self.segments.iter().fold(Vector2::zeros(), |acc, s| {
            let overlap = (t1.min(s.end) - t0.max(s.start)).max(0.0);
            acc + s.velocity * overlap
        })
    }

    /// The first segment's start and the last segment's end, if there is a segment.
    pub fn span(&self) -> Option<(f64, f64)> {
        Some((self.segments.first()?.start, self.segments.last()?.end))
    }
}

/// How a diver of the truth moves.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
// A handful of divers per run: the size difference costs nothing worth a box.
#[allow(clippy::large_enum_variant)]
pub enum DiverMotion {
    /// Any `thaus-diver` model; with the world's noise on, its process noise is sampled.
    Model(Diver),
    /// A piecewise-constant velocity schedule.
    Scripted(Script),
    /// A model diver that changes its velocity once ([`Manoeuvre`], a fault of issue 7).
    Manoeuvring {
        /// The model before and (except after a stop) after the manoeuvre.
        model: Diver,
        /// The change.
        manoeuvre: Manoeuvre,
    },
    /// A diver who swims like a diver ([`Swimmer`], issue 17): it turns away from the
    /// world's walls and structures ([`WorldConfig::walls`], [`WorldConfig::obstacles`]).
    /// With the world's noise off it follows its noise-free mean step.
    Swimmer(Swimmer),
}

/// One diver of the truth: motion, initial state (x, y, ẋ, ẏ), initial heading and its
/// position sensor.
#[derive(Debug, Clone, PartialEq)]
pub struct DiverConfig {
    /// How it moves.
    pub motion: DiverMotion,
    /// Initial state. For a scripted diver the velocity is the script's at t = 0.
    pub initial: DiverState,
    /// Initial heading (rad), kept while the diver is slower than 1e-6 m/s (docs/spec.md §1).
    pub heading: f64,
    /// The robot's sensor of this diver's position.
    pub sensor: Sensor<2>,
}

/// The water current of the truth (`[current]`, issue 17): a velocity over ground in
/// the world frame, optionally a random walk of it.
///
/// v_c,0 = `velocity`; after each step, with the world's noise on,
/// v_c,k+1 = v_c,k + σ·ξ_k, ξ_k ~ 𝒩(0, I₂) from the stream [`STREAM_CURRENT`], σ =
/// `walk_std` (m/s per step at the world's dt). The current of step k acts over the
/// whole step (zero-order hold).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WaterCurrent {
    /// The initial (and, without a walk, constant) current (north, east), m/s.
    pub velocity: Vector2<f64>,
    /// The random walk's standard deviation per step and axis (m/s), ≥ 0.
    pub walk_std: f64,
}

impl WaterCurrent {
    /// Checks the numbers.
    ///
    /// # Errors
    /// `InputError` naming `current.velocity[j]` (not finite) or `current.walk_std` (not
    /// finite or negative).
    pub fn validate(&self) -> Result<(), InputError> {
        finite("current.velocity[0]", self.velocity.x)?;
        finite("current.velocity[1]", self.velocity.y)?;
        non_negative("current.walk_std", self.walk_std)?;
        Ok(())
    }
}

/// Everything the truth of a run needs.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldConfig {
    /// Step (s); the plant and the diver models must use the same.
    pub dt: f64,
    /// Number of steps; the run logs `steps + 1` states, t = 0 … steps·dt.
    pub steps: usize,
    /// The vehicle plant.
    pub plant: Plant,
    /// Whether process and measurement noise are drawn; without, the truth follows the
    /// mean maps and the sensors are exact.
    pub noise: bool,
    /// Vehicle process-noise covariance per step at `dt`, on (x, y, ψ, u, v, r).
    pub process_noise: GaussianNoise<6>,
    /// Initial robot state (x, y, ψ, u, v, r).
    pub initial_robot: State,
    /// The robot's pose sensor.
    pub robot_sensor: Sensor<3>,
    /// The divers.
    pub divers: Vec<DiverConfig>,
    /// Seed of every noise stream.
    pub seed: u64,
    /// The water current (`None`: still water, as before issue 17).
    pub current: Option<WaterCurrent>,
    /// The tank walls of the site (issue 17), which swimmer divers stay inside; `None`:
    /// open water. The robot's contacts with them are not counted.
    pub walls: Option<Walls>,
    /// The site's static structures (issue 17): swimmer divers turn away from them, and a
    /// row at which the robot's disc touches one (signed distance of its centre below
    /// `robot_radius`) is a structure collision ([`Trajectory::structure_clearance`]).
    ///
    /// [`Trajectory::structure_clearance`]: crate::Trajectory::structure_clearance
    pub obstacles: Vec<Obstacle>,
    /// The robot's body radius (m) against which structure contacts are judged.
    pub robot_radius: f64,
}

impl WorldConfig {
    /// Checks the numbers and their consistency (every diver model at `dt`), naming
    /// the field.
    ///
    /// # Errors
    ///
    /// `SimError::Input` naming the first bad field: `world.dt` not finite or ≤ 0,
    /// `world.initial_robot[i]` not finite, a bad `world.robot_sensor` (see `Sensor::validate`),
    /// `world.plant.dt` when the plant's step is not `dt`; for diver i, `divers[i].initial[j]` or
    /// `divers[i].heading` not finite, a bad `divers[i].sensor` or `divers[i].manoeuvre`, or
    /// `divers[i].dt` when its model's step is not `dt`.
    pub fn validate(&self) -> Result<(), SimError> {
        positive("world.dt", self.dt)?;
        for (i, v) in self.initial_robot.iter().enumerate() {
            finite(&format!("world.initial_robot[{i}]"), *v)?;
        }
        self.robot_sensor.validate("world.robot_sensor")?;
        if let Some(c) = &self.current {
            c.validate()?;
        }
        if let Some(w) = &self.walls {
            w.validate("world.walls")?;
        }
        positive("world.robot_radius", self.robot_radius)?;
        let plant_dt = match &self.plant {
            Plant::Coupled(m) => m.dt(),
            Plant::Decoupled(d) => d.channels[0].dt(),
        };
        if plant_dt != self.dt {
            return Err(out_of_range(
                "world.plant.dt",
                plant_dt,
                &format!("= world.dt = {}", self.dt),
            )
            .into());
        }
        for (i, d) in self.divers.iter().enumerate() {
            let f = format!("divers[{i}]");
            for (j, v) in d.initial.iter().enumerate() {
                finite(&format!("{f}.initial[{j}]"), *v)?;
            }
            finite(&format!("{f}.heading"), d.heading)?;
            d.sensor.validate(&format!("{f}.sensor"))?;
            let model_dt = match &d.motion {
                DiverMotion::Model(m) => Some(m.dt()),
                DiverMotion::Manoeuvring { model, manoeuvre } => {
                    manoeuvre.validate(&format!("{f}.manoeuvre"))?;
                    Some(model.dt())
                }
                DiverMotion::Scripted(_) => None,
                DiverMotion::Swimmer(m) => {
                    self.check_swimmer_start(&f, m, d)?;
                    Some(m.dt())
                }
            };
            if let Some(dt) = model_dt
                && dt != self.dt
            {
                return Err(out_of_range(
                    &format!("{f}.dt"),
                    dt,
                    &format!("= world.dt = {}", self.dt),
                )
                .into());
            }
        }
        Ok(())
    }

    /// The site the swimmer divers swim among: the walls and the structures.
    pub fn site(&self) -> Site<'_> {
        Site {
            walls: self.walls.as_ref(),
            obstacles: &self.obstacles,
        }
    }

    /// A swimmer diver (`field`, its config `d`) starts at most at its speed bound, inside
    /// the walls and clear of every structure by its clearance.
    ///
    /// # Errors
    /// `InputError` naming `field.initial` when it does not.
    pub fn check_swimmer_start(
        &self,
        field: &str,
        m: &Swimmer,
        d: &DiverConfig,
    ) -> Result<(), InputError> {
        let speed = Vector2::new(d.initial[2], d.initial[3]).norm();
        if speed > m.params().max_speed {
            return Err(out_of_range(
                &format!("{field}.initial"),
                speed,
                &format!(
                    "a swimmer's initial speed <= its max_speed = {} m/s",
                    m.params().max_speed
                ),
            ));
        }
        let margin = m.margin(&Vector2::new(d.initial[0], d.initial[1]), &self.site());
        if margin <= 0.0 {
            return Err(InputError::Invalid {
                field: format!("{field}.initial"),
                value: format!(
                    "[{}, {}]",
                    thaus_core::validate::compact(d.initial[0]),
                    thaus_core::validate::compact(d.initial[1])
                ),
                reason: format!(
                    "a swimmer starts inside the walls and clear of every structure by its \
                     clearance {} m (here {:.3} m short)",
                    thaus_core::validate::compact(m.params().clearance),
                    -margin
                ),
            });
        }
        Ok(())
    }

    /// The pose measurement noise V of the robot sensor.
    pub fn robot_measurement_cov(&self) -> Matrix3<f64> {
        *self.robot_sensor.noise.cov()
    }

    /// The process noise W per step.
    pub fn process_cov(&self) -> Matrix6<f64> {
        *self.process_noise.cov()
    }

    /// The position measurement noise V_D of diver `i`'s sensor.
    pub fn diver_measurement_cov(&self, i: usize) -> Option<Matrix2<f64>> {
        self.divers.get(i).map(|d| *d.sensor.noise.cov())
    }
}

/// Whether a row at time `t` is at or after `at`, with a tolerance of round-off in k·dt.
fn reached(t: f64, at: f64, dt: f64) -> bool {
    t >= at - 1e-9 * dt
}

/// The running truth of a diver.
#[derive(Debug, Clone)]
pub(crate) struct DiverTruth {
    pub state: DiverState,
    pub heading: f64,
    /// A swimmer's own state (speed, heading, wandering turn rate).
    swim: Option<SwimmerState>,
    /// Whether its manoeuvre (if any) has happened.
    manoeuvred: bool,
    motion_rng: ChaCha8Rng,
    sensor_rng: ChaCha8Rng,
    outlier_rng: ChaCha8Rng,
}

impl DiverTruth {
    pub fn new(cfg: &DiverConfig, seed: u64, i: usize, dt: f64) -> Self {
        let mut state = cfg.initial;
        if let DiverMotion::Scripted(s) = &cfg.motion {
            let v = s.velocity(0.0);
            state[2] = v.x;
            state[3] = v.y;
        }
        let swim = match &cfg.motion {
            DiverMotion::Swimmer(m) => Some(m.start(&state, cfg.heading)),
            _ => None,
        };
        if let Some(s) = &swim {
            state = s.diver_state();
        }
        let mut heading = thaus_diver::state_heading(&state, cfg.heading);
        let mut manoeuvred = false;
        if let DiverMotion::Manoeuvring { manoeuvre, .. } = &cfg.motion
            && reached(0.0, manoeuvre.at, dt)
        {
            state = manoeuvre.apply(&state, heading);
            heading = thaus_diver::state_heading(&state, heading);
            manoeuvred = true;
        }
        Self {
            state,
            heading,
            swim,
            manoeuvred,
            motion_rng: noise_stream(seed, stream_diver_motion(i)),
            sensor_rng: noise_stream(seed, stream_diver_sensor(i)),
            outlier_rng: noise_stream(seed, stream_diver_outliers(i)),
        }
    }

    /// Advances from time `t` to `t + dt` on `site`.
    pub fn step(&mut self, cfg: &DiverConfig, site: &Site<'_>, noise: bool, t: f64, dt: f64) {
        let model = |m: &Diver, x: &DiverState, rng: &mut ChaCha8Rng| {
            if noise {
                m.sample_step(x, rng)
            } else {
                m.step(x)
            }
        };
        self.state = match &cfg.motion {
            DiverMotion::Model(m) => model(m, &self.state, &mut self.motion_rng),
            DiverMotion::Scripted(s) => {
                let p = self.state.xy() + s.displacement(t, t + dt);
                let v = s.velocity(t + dt);
                DiverState::new(p.x, p.y, v.x, v.y)
            }
            DiverMotion::Manoeuvring {
                model: m,
                manoeuvre,
            } => {
                // A stopped diver holds still: its model (and its noise) no longer acts.
                let next = if self.manoeuvred && matches!(manoeuvre.kind, ManoeuvreKind::Stop) {
                    self.state
                } else {
                    model(m, &self.state, &mut self.motion_rng)
                };
                if !self.manoeuvred && reached(t + dt, manoeuvre.at, dt) {
                    self.manoeuvred = true;
                    manoeuvre.apply(&next, self.heading)
                } else {
                    next
                }
            }
            DiverMotion::Swimmer(m) => {
                let s = self
                    .swim
                    .get_or_insert_with(|| m.start(&self.state, self.heading));
                *s = if noise {
                    m.sample_step(s, site, &mut self.motion_rng)
                } else {
                    m.mean_step(s, site)
                };
                s.diver_state()
            }
        };
        self.heading = thaus_diver::state_heading(&self.state, self.heading);
    }

    /// A position measurement, and whether it carries an outlier spike.
    pub fn measure(&mut self, cfg: &DiverConfig, noise: bool) -> (Vector2<f64>, bool) {
        let mut p = self.state.xy();
        if noise {
            p += cfg.sensor.noise.sample(&mut self.sensor_rng);
        }
        let spike = cfg
            .sensor
            .outliers
            .and_then(|o| o.draw(&cfg.sensor.noise, &mut self.outlier_rng));
        if let Some(s) = spike {
            p += s;
        }
        (p, spike.is_some())
    }
}

/// A pose measurement (x, y, ψ) of `x`, ψ wrapped, and whether it carries an outlier
/// spike (drawn from `outlier_rng`).
pub(crate) fn measure_pose<R: Rng + ?Sized>(
    x: &State,
    sensor: &Sensor<3>,
    noise: bool,
    rng: &mut R,
    outlier_rng: &mut R,
) -> (Vector3<f64>, bool) {
    let mut y = Vector3::new(x[0], x[1], x[2]);
    if noise {
        y += sensor.noise.sample(rng);
    }
    let spike = sensor
        .outliers
        .and_then(|o| o.draw(&sensor.noise, outlier_rng));
    if let Some(s) = spike {
        y += s;
    }
    // Only a drawn error can leave the wrapped interval: an exact measurement of the
    // truth is left bit for bit as it is.
    if noise || spike.is_some() {
        y[2] = angle::wrap(y[2]);
    }
    (y, spike.is_some())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngCore;
    use thaus_core::testing::assert_close;

    #[test]
    fn streams_are_independent_of_each_other_and_deterministic() {
        let mut a = noise_stream(7, STREAM_VEHICLE);
        let mut b = noise_stream(7, STREAM_ROBOT_SENSOR);
        let mut a2 = noise_stream(7, STREAM_VEHICLE);
        let (x, y, x2) = (a.next_u64(), b.next_u64(), a2.next_u64());
        assert_eq!(x, x2);
        assert_ne!(x, y);
        assert_ne!(stream_diver_motion(0), stream_diver_sensor(0));
        assert_ne!(stream_diver_sensor(0), stream_diver_motion(1));
    }

    #[test]
    fn script_integrates_exactly_across_segment_boundaries() {
        let s = Script::new(
            "d",
            vec![Segment {
                start: 5.0,
                end: 35.0,
                velocity: Vector2::new(0.25, 0.0),
            }],
        )
        .unwrap();
        assert_eq!(s.velocity(4.99), Vector2::zeros());
        assert_eq!(s.velocity(5.0).x, 0.25);
        assert_eq!(s.velocity(35.0), Vector2::zeros());
        assert_close(0.25 * 0.1, s.displacement(4.9, 5.1).x, 1e-12, 0.0);
        assert_close(7.5, s.displacement(0.0, 100.0).x, 1e-12, 0.0);
        assert_eq!(s.span(), Some((5.0, 35.0)));
    }

    #[test]
    fn overlapping_segments_are_rejected_naming_the_segment() {
        let seg = |start, end| Segment {
            start,
            end,
            velocity: Vector2::zeros(),
        };
        let e = Script::new("divers[0]", vec![seg(0.0, 2.0), seg(1.0, 3.0)]).unwrap_err();
        assert!(e.to_string().contains("divers[0].segments[1].start"), "{e}");
        let e = Script::new("divers[0]", vec![seg(2.0, 1.0)]).unwrap_err();
        assert!(e.to_string().contains("divers[0].segments[0].end"), "{e}");
    }

    #[test]
    fn sensor_rate_and_dropouts() {
        let s = Sensor {
            period: 2,
            noise: GaussianNoise::from_std("v", [0.1, 0.1, 0.1]).unwrap(),
            dropouts: vec![Interval {
                start: 1.0,
                end: 2.0,
            }],
            outliers: None,
        };
        let fired: Vec<usize> = (0..12).filter(|&k| s.fires(k, k as f64 * 0.25)).collect();
        assert_eq!(fired, vec![0, 2, 8, 10]);
        assert!(
            Sensor {
                period: 0,
                ..s.clone()
            }
            .validate("robot_sensor")
            .unwrap_err()
            .to_string()
            .contains("robot_sensor.period")
        );
    }

    #[test]
    fn decoupled_plant_accelerates_like_the_coupled_model_from_rest() {
        let m = CoupledModel::reference();
        let d = DecoupledPlant::table_i(&m).unwrap();
        // Heading 90°: a body surge force pushes along world +y, through the y channel.
        let x = State::new(0.0, 0.0, std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0);
        let tau = Input::new(10.0, 0.0, 0.0);
        let (a, b) = (m.step(&x, &tau), d.step(&x, &tau));
        // After one step from rest both move ≈ ½(F/M)dt² along +y; the sway channel has
        // the sway effective mass, the coupled model the surge one.
        let mass = m.params().mass_diagonal();
        assert_close(0.5 * 10.0 / mass[0] * 0.0625, a[1], 0.02, 0.0);
        // Exactly: v̇ = −a·v + F/M from rest gives x(dt) = (F/M)(dt − (1 − e^{−a·dt})/a)/a.
        let a_sway = FirstOrderPlant::table_i(Channel::Sway).pole();
        let exact = 10.0 / mass[1] * (0.25 + (-a_sway * 0.25f64).exp_m1() / a_sway) / a_sway;
        assert_close(exact, b[1], 1e-12, 0.0);
        assert_close(0.5 * 10.0 / mass[1] * 0.0625, b[1], 0.1, 0.0);
        assert_close(0.0, b[0], 0.0, 1e-12);
        // The body surge velocity is what the plant reports back.
        assert!(b[3] > 0.0 && b[4].abs() < 1e-12);
    }

    #[test]
    fn gaussian_noise_handles_a_zero_axis() {
        let n = GaussianNoise::from_std("w", [0.0, 0.2]).unwrap();
        let mut rng = noise_stream(1, 0);
        let s = n.sample(&mut rng);
        assert_eq!(s[0], 0.0);
        assert!(s[1] != 0.0);
        assert!(
            GaussianNoise::from_std("w", [-1.0, 0.2])
                .unwrap_err()
                .to_string()
                .contains("w[0]")
        );
    }
}
