//! The closed loop built from the file structs: the true world (plant, sensors, divers),
//! the goal and the summary settings, checked key by key and named by the full key path.

use thaus_core::InputError;
use thaus_core::validate::{compact, finite, non_negative, out_of_range, positive};
use thaus_diver::{
    ConstantVelocity, Diver, DiverNoise, GoalDirected, GoalParams, Stationary, Swimmer,
    SwimmerParams, Walls,
};
use thaus_dynamics::coupled::{CoupledModel, State, VehicleParams};
use thaus_sim::{
    BeliefTracker, Controller, DecoupledPlant, DiverConfig, DiverMotion, GaussianNoise,
    GoalGeometry, Interval, Manoeuvre, ManoeuvreKind, Outliers, Plant, Script, Segment, Sensor,
    SimError, SummarySettings, WorldConfig,
};

use super::controllers::{build_controller, build_tracker, check_planning};
use super::spec::{
    ControllerKind, ControllerSpec, DiverKind, DiverSpec, ManoeuvreKindSpec, ManoeuvreSpec,
    SensorSpec, VehicleKind, WorldSpec,
};
use crate::fields::{
    count, diag, divers_count, finite_all, missing, must, must_not, prefixed, std_dev, std_devs,
    step,
};
use crate::{Hulls, Scenario};

/// A validated closed-loop scenario, converted.
#[derive(Debug, Clone)]
pub struct ClosedLoop {
    /// The truth.
    pub world: WorldConfig,
    /// The goal the run is judged against.
    pub goal: GoalGeometry,
    /// How the end of the run is judged.
    pub summary: SummarySettings,
    /// Time by which the run must have settled (s).
    pub settle_by: f64,
    /// The reference diver's swim [start, stop), if it is scripted with segments.
    pub swim: Option<(f64, f64)>,
    /// Band of "returned" (m).
    pub return_band: f64,
    /// Window at the end of the swim (s).
    pub swim_window: f64,
    controllers: Vec<ControllerSpec>,
    planning: Option<crate::PlanningSpec>,
    hulls: Hulls,
}

impl ClosedLoop {
    /// The controller names, in file order.
    pub fn controller_names(&self) -> Vec<&str> {
        self.controllers.iter().map(|c| c.name.as_str()).collect()
    }

    /// A fresh controller: `name`, or the first one of the file with `None`.
    ///
    /// # Errors
    /// No controller of that name, or (not after [`crate::load`]) bad settings.
    pub fn controller(&self, name: Option<&str>) -> Result<Box<dyn Controller>, SimError> {
        self.controller_with_deadline(name, None)
    }

    /// As [`ClosedLoop::controller`], with a planner's wall-time budget per step of
    /// `deadline` if given (replacing `[planning.solver] time_budget_ms`; `None` keeps the
    /// file's); the other controllers do not plan and ignore it. A planner whose budget runs out returns its best safe
    /// plan, flagged (`thaus serve --deadline-ms`).
    ///
    /// # Errors
    /// As [`ClosedLoop::controller`].
    pub fn controller_with_deadline(
        &self,
        name: Option<&str>,
        deadline: Option<std::time::Duration>,
    ) -> Result<Box<dyn Controller>, SimError> {
        build_controller(
            self.spec(name)?,
            &self.world,
            self.planning.as_ref(),
            &self.hulls.model,
            deadline,
        )
    }

    /// A fresh copy of the belief tracker of controller `name` (the first with `None`):
    /// the same filters and gates, so that fed the observations the controller sees it
    /// holds the controller's beliefs and refuses the same measurements — what
    /// [`thaus_sim::RejectionCounter`] needs to count the gate's rejections.
    ///
    /// # Errors
    /// No controller of that name, or (not after [`crate::load`]) bad settings.
    pub fn belief_tracker(&self, name: Option<&str>) -> Result<BeliefTracker, SimError> {
        build_tracker(self.spec(name)?, &self.world, &self.hulls.model)
    }

    /// Controller `name` wrapped in a [`thaus_sim::RejectionCounter`] that adds its
    /// filters' gate rejections to `counter`.
    ///
    /// # Errors
    /// As [`ClosedLoop::controller`].
    pub fn counted_controller(
        &self,
        name: Option<&str>,
        counter: std::sync::Arc<std::sync::atomic::AtomicU64>,
    ) -> Result<Box<dyn Controller>, SimError> {
        Ok(Box::new(thaus_sim::RejectionCounter::new(
            self.controller(name)?,
            self.belief_tracker(name)?,
            counter,
        )))
    }

    fn spec(&self, name: Option<&str>) -> Result<&ControllerSpec, SimError> {
        Ok(match name {
            None => self.controllers.first(),
            Some(n) => self.controllers.iter().find(|c| c.name == n),
        }
        .ok_or_else(|| InputError::Invalid {
            field: "controllers".into(),
            value: format!("{:?}", name.unwrap_or("")),
            reason: format!(
                "no such controller; the file has {:?}",
                self.controller_names()
            ),
        })?)
    }

    /// The hulls of the truth and of the controllers' models (`[vehicle]`,
    /// `[vehicle.model]`).
    pub fn hulls(&self) -> &Hulls {
        &self.hulls
    }

    /// The robot's radius (m) against which its contacts with the `[[world.obstacles]]`
    /// structures are judged: the `[planning]` section's `robot_radius` if the file has
    /// one, else docs/spec.md §3's 0.5 m.
    pub fn robot_radius(&self) -> f64 {
        self.world.robot_radius
    }

    /// The combined collision radius R (m): the `[planning]` section's robot and diver
    /// radii if the file has one, else docs/spec.md §3's 0.5 m + 0.5 m.
    pub fn collision_radius(&self) -> f64 {
        self.planning.as_ref().map_or(
            thaus_core::params::ROBOT_RADIUS + thaus_core::params::DIVER_RADIUS,
            |p| p.robot_radius + p.diver_radius,
        )
    }

    /// The same scenario on another plant (the decoupled run of S3).
    ///
    /// # Errors
    ///
    /// `SimError::Dynamics` naming `dt` when the loop's plant is decoupled and `world.dt` is not
    /// finite or ≤ 0 (the coupled model is rebuilt at that step, on the truth's hull);
    /// `DecoupledPlant::table_i` adds none for a valid model. Neither happens unless `world` was
    /// changed after loading.
    pub fn with_vehicle(&self, vehicle: VehicleKind) -> Result<Self, SimError> {
        let mut c = self.clone();
        let model = coupled_of(&self.world, &self.hulls.truth)?;
        c.world.plant = plant(vehicle, &model)?;
        Ok(c)
    }
}

/// The robot's radius of a file with `planning` (its `robot_radius`) or without (0.5 m,
/// docs/spec.md §3).
fn robot_radius(planning: Option<&crate::PlanningSpec>) -> f64 {
    planning.map_or(thaus_core::params::ROBOT_RADIUS, |p| p.robot_radius)
}

/// The truth's coupled model: the plant's, or `truth` at the world's step with one RK4
/// substep when the plant is decoupled.
fn coupled_of(world: &WorldConfig, truth: &VehicleParams) -> Result<CoupledModel, SimError> {
    Ok(match world.plant {
        Plant::Coupled(m) => m,
        _ => CoupledModel::new(*truth, world.dt, 1)?,
    })
}

/// The controllers' coupled model: the hull `model` at the world's step with the truth's
/// substeps (one on a decoupled plant). With the truth's hull it is the truth's model.
pub(super) fn model_of(
    world: &WorldConfig,
    model: &VehicleParams,
) -> Result<CoupledModel, SimError> {
    let substeps = match world.plant {
        Plant::Coupled(m) => m.substeps(),
        _ => 1,
    };
    Ok(CoupledModel::new(*model, world.dt, substeps)?)
}

fn plant(kind: VehicleKind, model: &CoupledModel) -> Result<Plant, SimError> {
    Ok(match kind {
        VehicleKind::Coupled => Plant::Coupled(*model),
        VehicleKind::Decoupled => Plant::Decoupled(DecoupledPlant::table_i(model)?),
    })
}

/// `diag(σ²)` scaled from 0.25 s to `dt`.
pub(super) fn process<const N: usize>(
    field: &str,
    std: [f64; N],
    dt: f64,
) -> Result<GaussianNoise<N>, InputError> {
    std_devs(field, &std, true)?;
    let s = (dt / thaus_core::params::DT_REF).sqrt();
    GaussianNoise::from_std(field, std.map(|x| x * s))
}

fn dropouts(field: &str, d: &[[f64; 2]]) -> Result<Vec<Interval>, InputError> {
    d.iter()
        .enumerate()
        .map(|(i, [a, b])| {
            let iv = Interval { start: *a, end: *b };
            iv.validate(&format!("{field}.dropouts[{i}]"))?;
            Ok(iv)
        })
        .collect()
}

/// The sensor `field` (a period of at least one step, positive standard deviations).
fn sensor<const N: usize>(field: &str, s: &SensorSpec<N>) -> Result<Sensor<N>, InputError> {
    if s.period == 0 {
        return Err(out_of_range(&format!("{field}.period"), 0.0, ">= 1"));
    }
    let std = format!("{field}.std");
    std_devs(&std, &s.std, false)?;
    Ok(Sensor {
        period: s.period,
        noise: GaussianNoise::from_std(&std, s.std)?,
        dropouts: dropouts(field, &s.dropouts)?,
        outliers: outliers(field, s.outlier_probability, s.outlier_sigma)?,
    })
}

/// The outliers of the sensor `field` (`field.outlier_probability` with
/// `field.outlier_sigma`): both or neither.
fn outliers(
    field: &str,
    probability: Option<f64>,
    sigma: Option<f64>,
) -> Result<Option<Outliers>, InputError> {
    let o = match (probability, sigma) {
        (None, None) => return Ok(None),
        (Some(probability), Some(sigma)) => Outliers { probability, sigma },
        (p, _) => {
            let (absent, given) = if p.is_some() {
                ("outlier_sigma", "outlier_probability")
            } else {
                ("outlier_probability", "outlier_sigma")
            };
            return Err(missing(
                &format!("{field}.{absent}"),
                format!("required with {field}.{given}"),
            ));
        }
    };
    o.validate(field)?;
    Ok(Some(o))
}

fn build_diver(f: &str, d: &DiverSpec, dt: f64, duration: f64) -> Result<DiverConfig, InputError> {
    finite_all(&format!("{f}.initial"), &d.initial)?;
    finite(&format!("{f}.heading"), d.heading)?;
    let sensor = sensor(&format!("{f}.sensor"), &d.sensor)?;
    let kind = match d.kind {
        DiverKind::Cv => "cv",
        DiverKind::Stationary => "stationary",
        DiverKind::Goal => "goal",
        DiverKind::Scripted => "scripted",
        DiverKind::Swimmer => "swimmer",
    };
    let is = |k: DiverKind| d.kind == k;
    let field = |k: &str| format!("{f}.{k}");
    let moving = is(DiverKind::Cv) || is(DiverKind::Goal);
    let check = |name: &str, present: bool, v_some: bool| -> Result<(), InputError> {
        if present {
            if !v_some {
                must::<()>(&field(name), kind, &None)?;
            }
        } else if v_some {
            must_not(&field(name), kind, &Some(()))?;
        }
        Ok(())
    };
    check("process_std", moving, d.process_std.is_some())?;
    check(
        "position_jitter_std",
        is(DiverKind::Stationary),
        d.position_jitter_std.is_some(),
    )?;
    for (name, v) in [
        ("goal", d.goal.is_some()),
        ("nominal_speed", d.nominal_speed.is_some()),
        ("relax_time", d.relax_time.is_some()),
        ("arrival_radius", d.arrival_radius.is_some()),
    ] {
        check(name, is(DiverKind::Goal), v)?;
    }
    check("segments", is(DiverKind::Scripted), d.segments.is_some())?;
    if !is(DiverKind::Swimmer) {
        for (name, v) in d.swimmer_keys() {
            must_not(&field(name), kind, &v)?;
        }
    }
    // A manoeuvre is a fault of the constant-velocity model the robot assumes.
    if !is(DiverKind::Cv) {
        must_not(&field("manoeuvre"), kind, &d.manoeuvre)?;
    }
    let manoeuvre = d
        .manoeuvre
        .map(|m| manoeuvre(&field("manoeuvre"), &m, duration))
        .transpose()?;
    let v_d = diag(&d.sensor.std);
    let pre = |e: thaus_diver::DiverError| prefixed(f, e);
    let motion = match d.kind {
        DiverKind::Cv | DiverKind::Goal => {
            let w = d.process_std.unwrap_or_default();
            std_devs(&field("process_std"), &w, true)?;
            let noise = DiverNoise { w_d: diag(&w), v_d };
            if is(DiverKind::Cv) {
                let model =
                    Diver::ConstantVelocity(ConstantVelocity::new(dt, &noise).map_err(pre)?);
                match manoeuvre {
                    Some(manoeuvre) => DiverMotion::Manoeuvring { model, manoeuvre },
                    None => DiverMotion::Model(model),
                }
            } else {
                let g = d.goal.unwrap_or_default();
                let p = GoalParams {
                    goal: nalgebra::Vector2::new(g[0], g[1]),
                    nominal_speed: d.nominal_speed.unwrap_or_default(),
                    relax_time: d.relax_time.unwrap_or_default(),
                    arrival_radius: d.arrival_radius.unwrap_or_default(),
                };
                DiverMotion::Model(Diver::GoalDirected(
                    GoalDirected::new(dt, &p, &noise).map_err(pre)?,
                ))
            }
        }
        DiverKind::Stationary => {
            let j = d.position_jitter_std.unwrap_or_default();
            std_devs(&field("position_jitter_std"), &j, true)?;
            DiverMotion::Model(Diver::Stationary(
                Stationary::new(dt, diag(&j), v_d).map_err(pre)?,
            ))
        }
        DiverKind::Scripted => {
            let segs = d.segments.clone().unwrap_or_default();
            let script = Script::new(
                f,
                segs.iter()
                    .map(|s| Segment {
                        start: s.start,
                        end: s.end,
                        velocity: nalgebra::Vector2::new(s.velocity[0], s.velocity[1]),
                    })
                    .collect(),
            )?;
            let v0 = script.velocity(0.0);
            for (i, (given, script)) in [d.initial[2], d.initial[3]]
                .iter()
                .zip([v0.x, v0.y])
                .enumerate()
            {
                if *given != script {
                    return Err(InputError::Invalid {
                        field: format!("{f}.initial[{}]", 2 + i),
                        value: compact(*given),
                        reason: format!(
                            "a scripted diver's initial velocity is its script's at t = 0, {}",
                            compact(script)
                        ),
                    });
                }
            }
            DiverMotion::Scripted(script)
        }
        DiverKind::Swimmer => DiverMotion::Swimmer(swimmer(f, d, dt)?),
    };
    Ok(DiverConfig {
        motion,
        initial: nalgebra::Vector4::from(d.initial),
        heading: d.heading,
        sensor,
    })
}

/// The swimmer of `[[divers]]` entry `d` (at key `f`): its keys, each defaulting to
/// `thaus_diver::SwimmerParams::default()`'s value, checked and named `f.key`.
fn swimmer(f: &str, d: &DiverSpec, dt: f64) -> Result<Swimmer, InputError> {
    let def = SwimmerParams::default();
    let [
        cruise_speed,
        speed_std,
        speed_time,
        max_speed,
        turn_rate_std,
        turn_rate_time,
        max_turn_rate,
        turn_distance,
        brake_time,
        clearance,
    ] = d.swimmer_keys().map(|(_, v)| v);
    let p = SwimmerParams {
        cruise_speed: cruise_speed.unwrap_or(def.cruise_speed),
        speed_std: speed_std.unwrap_or(def.speed_std),
        speed_time: speed_time.unwrap_or(def.speed_time),
        max_speed: max_speed.unwrap_or(def.max_speed),
        turn_rate_std: turn_rate_std.unwrap_or(def.turn_rate_std),
        turn_rate_time: turn_rate_time.unwrap_or(def.turn_rate_time),
        max_turn_rate: max_turn_rate.unwrap_or(def.max_turn_rate),
        turn_distance: turn_distance.unwrap_or(def.turn_distance),
        brake_time: brake_time.unwrap_or(def.brake_time),
        clearance: clearance.unwrap_or(def.clearance),
    };
    // The bounds that keep a file's numbers physical: standard deviations as every
    // other's, speeds of a swimming diver, distances of a site (the model itself only
    // needs them finite and positive).
    for (key, v) in [
        ("speed_std", p.speed_std),
        ("turn_rate_std", p.turn_rate_std),
    ] {
        std_dev(&format!("{f}.{key}"), v, true)?;
    }
    for (key, v, max) in [
        ("max_speed", p.max_speed, crate::MAX_SWIMMER_SPEED),
        (
            "max_turn_rate",
            p.max_turn_rate,
            crate::MAX_SWIMMER_TURN_RATE,
        ),
        ("turn_distance", p.turn_distance, crate::MAX_RADIUS),
        ("clearance", p.clearance, crate::MAX_RADIUS),
    ] {
        if v > max {
            return Err(out_of_range(
                &format!("{f}.{key}"),
                v,
                &format!("<= {}", compact(max)),
            ));
        }
    }
    Swimmer::new(dt, &p).map_err(|e| {
        prefixed(f, e).map_field(|k| k.replacen(&format!("{f}.diver."), &format!("{f}."), 1))
    })
}

/// `[divers.manoeuvre]` (`field`) of a run of `duration` s.
fn manoeuvre(field: &str, m: &ManoeuvreSpec, duration: f64) -> Result<Manoeuvre, InputError> {
    let speed = format!("{field}.speed");
    let kind = match (m.kind, m.speed) {
        (ManoeuvreKindSpec::Sprint, Some(v)) => ManoeuvreKind::Sprint { speed: v },
        (ManoeuvreKindSpec::Sprint, None) => {
            return Err(missing(&speed, "required for kind = \"sprint\""));
        }
        (_, Some(_)) => {
            return Err(InputError::Invalid {
                field: speed,
                value: "given".into(),
                reason: "only a sprint (kind = \"sprint\") has a speed".into(),
            });
        }
        (ManoeuvreKindSpec::Stop, None) => ManoeuvreKind::Stop,
        (ManoeuvreKindSpec::TurnLeft, None) => ManoeuvreKind::TurnLeft,
        (ManoeuvreKindSpec::TurnRight, None) => ManoeuvreKind::TurnRight,
    };
    let out = Manoeuvre { kind, at: m.at };
    out.validate(field)?;
    if m.at > duration {
        return Err(out_of_range(
            &format!("{field}.at"),
            m.at,
            &format!(
                "<= world.duration = {} (the run ends before)",
                compact(duration)
            ),
        ));
    }
    Ok(out)
}

fn build_world(
    w: &WorldSpec,
    divers: &[DiverSpec],
    truth: &VehicleParams,
    current: Option<&crate::CurrentSpec>,
    robot_radius: f64,
) -> Result<WorldConfig, InputError> {
    step("world.dt", w.dt)?;
    positive("world.duration", w.duration)?;
    let steps = (w.duration / w.dt).round();
    if steps < 1.0 {
        return Err(out_of_range(
            "world.duration",
            w.duration,
            &format!(">= world.dt = {} (at least one step)", compact(w.dt)),
        ));
    }
    if (steps * w.dt - w.duration).abs() > 1e-9 * w.duration.max(1.0) {
        return Err(out_of_range(
            "world.duration",
            w.duration,
            &format!("a whole number of steps of world.dt = {}", compact(w.dt)),
        ));
    }
    // The log of a run is held in memory: bound its size (see MAX_DIVER_STEPS).
    let per_step = divers.len().max(1) as f64;
    if steps * per_step > crate::MAX_DIVER_STEPS {
        return Err(out_of_range(
            "world.duration",
            w.duration,
            &format!(
                "at most {} steps × divers (here {} steps of {} s × {per_step} divers)",
                compact(crate::MAX_DIVER_STEPS),
                compact(steps),
                compact(w.dt)
            ),
        ));
    }
    count("world.substeps", w.substeps, crate::MAX_SUBSTEPS)?;
    finite_all("world.initial_robot", &w.initial_robot)?;
    let model = CoupledModel::new(*truth, w.dt, w.substeps).map_err(|e| prefixed("world", e))?;
    let mut initial = State::from(w.initial_robot);
    initial[2] = thaus_core::angle::wrap(initial[2]);
    let world = WorldConfig {
        dt: w.dt,
        steps: steps as usize,
        plant: plant(w.vehicle, &model).map_err(|e| prefixed("world", e))?,
        noise: w.noise,
        process_noise: process("world.process_std", w.process_std, w.dt)?,
        initial_robot: initial,
        robot_sensor: sensor("world.robot_sensor", &w.robot_sensor)?,
        divers: divers
            .iter()
            .enumerate()
            .map(|(i, d)| build_diver(&format!("divers[{i}]"), d, w.dt, w.duration))
            .collect::<Result<_, _>>()?,
        seed: w.seed,
        current: current.map(|c| c.water(w.dt)),
        walls: w
            .walls
            .as_ref()
            .map(|x| x.walls("world.walls"))
            .transpose()?,
        obstacles: crate::obstacles::obstacles(
            "world.obstacles",
            w.obstacles.as_deref().unwrap_or_default(),
        )?,
        robot_radius,
    };
    for (i, d) in world.divers.iter().enumerate() {
        if let thaus_sim::DiverMotion::Swimmer(m) = &d.motion {
            world.check_swimmer_start(&format!("divers[{i}]"), m, d)?;
        }
    }
    world.validate().map_err(|e| prefixed("world", e))?;
    Ok(world)
}

impl crate::planning::WallsSpec {
    /// The walls of this table at key `field` (`world.walls`), checked: every bound
    /// finite, `x_max` above `x_min`, `y_max` above `y_min`.
    pub(crate) fn walls(&self, field: &str) -> Result<Walls, InputError> {
        Walls::new(field, self.x_min, self.x_max, self.y_min, self.y_max)
    }
}

/// Validates the closed-loop sections of `s` (all four or none), naming the full key.
pub(crate) fn validate_sections(s: &Scenario) -> Result<(), InputError> {
    let present = [
        s.world.is_some(),
        s.divers.is_some(),
        s.controllers.is_some(),
        s.metrics.is_some(),
    ];
    if present.iter().all(|p| !p) {
        return Ok(());
    }
    for (name, p) in ["world", "divers", "controllers", "metrics"]
        .iter()
        .zip(present)
    {
        if !p {
            return Err(missing(
                name,
                "a closed-loop scenario needs [world], [[divers]], [[controllers]] and [metrics]",
            ));
        }
    }
    build(s).map(|_| ())
}

fn build(s: &Scenario) -> Result<ClosedLoop, InputError> {
    let (Some(w), Some(divers), Some(controllers), Some(m)) =
        (&s.world, &s.divers, &s.controllers, &s.metrics)
    else {
        return Err(missing("world", "not a closed-loop scenario"));
    };
    if divers.is_empty() {
        return Err(InputError::Invalid {
            field: "divers".into(),
            value: "[]".into(),
            reason: "at least one diver is needed: the goal is relative to one".into(),
        });
    }
    divers_count("divers", divers.len())?;
    let hulls = s.hulls()?;
    let world = build_world(
        w,
        divers,
        &hulls.truth,
        s.current.as_ref(),
        robot_radius(s.planning.as_ref()),
    )?;
    if controllers.is_empty() {
        return Err(InputError::Invalid {
            field: "controllers".into(),
            value: "[]".into(),
            reason: "at least one controller is needed".into(),
        });
    }
    for (i, c) in controllers.iter().enumerate() {
        let f = format!("controllers[{i}]");
        if c.name.trim().is_empty() {
            return Err(InputError::Invalid {
                field: format!("{f}.name"),
                value: format!("{:?}", c.name),
                reason: "must not be empty".into(),
            });
        }
        if controllers[..i].iter().any(|o| o.name == c.name) {
            return Err(InputError::Invalid {
                field: format!("{f}.name"),
                value: format!("{:?}", c.name),
                reason: "names must be unique".into(),
            });
        }
        match c.kind {
            ControllerKind::PotentialField => {
                must(
                    &format!("{f}.potential_field"),
                    "potential_field",
                    &c.potential_field,
                )?;
                must_not(&format!("{f}.pid"), "potential_field", &c.pid)?;
                must_not(&format!("{f}.rhc"), "potential_field", &c.rhc)?;
            }
            ControllerKind::Pid => {
                must(&format!("{f}.pid"), "pid", &c.pid)?;
                must_not(&format!("{f}.potential_field"), "pid", &c.potential_field)?;
                must_not(&format!("{f}.rhc"), "pid", &c.rhc)?;
            }
            ControllerKind::Rhc => {
                must(&format!("{f}.rhc"), "rhc", &c.rhc)?;
                must_not(&format!("{f}.potential_field"), "rhc", &c.potential_field)?;
                must_not(&format!("{f}.pid"), "rhc", &c.pid)?;
                check_planning(&f, s.planning.as_ref(), &world)?;
            }
        }
        if let Some(p) = &c.potential_field
            && p.reference_diver >= divers.len()
        {
            return Err(out_of_range(
                &format!("{f}.potential_field.reference_diver"),
                p.reference_diver as f64,
                &format!("< the number of divers, {}", divers.len()),
            ));
        }
        build_controller(c, &world, s.planning.as_ref(), &hulls.model, None)
            .map_err(|e| prefixed(&f, e))?;
    }
    if m.reference_diver >= divers.len() {
        return Err(out_of_range(
            "metrics.reference_diver",
            m.reference_diver as f64,
            &format!("< the number of divers, {}", divers.len()),
        ));
    }
    finite("metrics.goal_port_offset", m.goal_port_offset)?;
    non_negative("metrics.goal_lookahead", m.goal_lookahead)?;
    positive("metrics.heading_tolerance_deg", m.heading_tolerance_deg)?;
    non_negative("metrics.settle_by", m.settle_by)?;
    positive("metrics.return_band", m.return_band)?;
    positive("metrics.swim_window", m.swim_window)?;
    let summary = SummarySettings {
        final_window: m.final_window,
        position_tolerance: m.position_tolerance,
        heading_tolerance: m.heading_tolerance_deg.to_radians(),
    };
    summary.validate().map_err(|e| prefixed("metrics", e))?;
    let swim = match &world.divers[m.reference_diver].motion {
        DiverMotion::Scripted(s) => s.span(),
        _ => None,
    };
    Ok(ClosedLoop {
        world,
        goal: GoalGeometry {
            port_offset: m.goal_port_offset,
            lookahead: m.goal_lookahead,
            reference: m.reference_diver,
        },
        summary,
        settle_by: m.settle_by,
        swim,
        return_band: m.return_band,
        swim_window: m.swim_window,
        controllers: controllers.clone(),
        planning: s.planning.clone(),
        hulls,
    })
}

impl Scenario {
    /// The closed-loop part of the scenario, converted; `None` if the file has no
    /// `[world]`.
    ///
    /// # Errors
    /// Only for a `Scenario` that did not come through [`crate::load`] or
    /// [`crate::parse`] (which validate it).
    pub fn closed_loop(&self) -> Result<Option<ClosedLoop>, InputError> {
        if self.world.is_none() {
            return Ok(None);
        }
        build(self).map(Some)
    }
}
