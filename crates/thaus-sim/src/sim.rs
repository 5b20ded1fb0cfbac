//! The closed loop: truth, sensors and a controller, stepped at a fixed dt.

use nalgebra::{Vector2, Vector3};
use sha2::{Digest, Sha256};
use thaus_diver::DiverState;
use thaus_dynamics::coupled::{Input, State};

use thaus_core::Gaussian;

use crate::controller::{ControlStatus, Controller, Observation};
use crate::faults::STREAM_ROBOT_OUTLIERS;
use crate::world::{
    DiverTruth, STREAM_CURRENT, STREAM_ROBOT_SENSOR, STREAM_VEHICLE, WorldConfig, measure_pose,
    noise_stream,
};
use crate::{PlannerRecord, SimError};

/// A true diver state with its heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiverSample {
    /// (x, y, ẋ, ẏ).
    pub state: DiverState,
    /// Heading (rad).
    pub heading: f64,
}

/// The log of one run: `steps + 1` rows, row k at t = k·dt.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// The step (s).
    pub dt: f64,
    /// Times (s).
    pub times: Vec<f64>,
    /// True robot states (x, y, ψ, u, v, r).
    pub robot: Vec<State>,
    /// The command applied from row k to row k + 1, saturated (the last row's command
    /// is computed but the run ends before it acts).
    pub commands: Vec<Input>,
    /// True diver samples, `divers[i][k]`.
    pub divers: Vec<Vec<DiverSample>>,
    /// The controller's status per row.
    pub status: Vec<ControlStatus>,
    /// The controller's robot-belief mean per row, if it keeps one.
    pub robot_estimates: Vec<Option<State>>,
    /// The controller's robot belief (mean and covariance) per row, if it keeps one.
    pub robot_beliefs: Vec<Option<Gaussian<6>>>,
    /// The controller's diver beliefs, `diver_beliefs[i][k]` (empty if it keeps none).
    pub diver_beliefs: Vec<Vec<Option<Gaussian<4>>>>,
    /// The planner's record per row, for a controller that plans
    /// ([`Controller::planner_record`]).
    pub planner: Vec<Option<PlannerRecord>>,
    /// Whether the pose measurement of row k carried an outlier spike
    /// ([`crate::Outliers`]); `false` where there was no measurement.
    pub robot_outliers: Vec<bool>,
    /// Whether diver i's position measurement of row k carried an outlier spike,
    /// `diver_outliers[i][k]`.
    pub diver_outliers: Vec<Vec<bool>>,
    /// The pose measurement (x, y, ψ) the controller received at row k, `None` where none
    /// arrived (between sensor samples, in a dropout): with [`Trajectory::diver_measurements`]
    /// exactly the controller's input, which a replay (`thaus serve`) sends again.
    pub robot_measurements: Vec<Option<Vector3<f64>>>,
    /// Diver i's position measurement at row k, `diver_measurements[i][k]`.
    pub diver_measurements: Vec<Vec<Option<Vector2<f64>>>>,
    /// The robot's clearance of the structures at row k (m): the smallest signed
    /// distance of its true centre to a structure ([`WorldConfig::obstacles`]) minus its
    /// radius ([`WorldConfig::robot_radius`]), negative when its disc touches one (a
    /// structure collision). Empty for a world without structures.
    pub structure_clearance: Vec<f64>,
}

impl Trajectory {
    /// Number of steps (rows − 1).
    pub fn steps(&self) -> usize {
        self.times.len().saturating_sub(1)
    }

    /// SHA-256 of the truth log, as lower-case hex: for every row k in order, the
    /// little-endian bytes of `f64::to_bits` of t, the six robot states, the three
    /// commands, then for each diver its four states and heading. Any change of any bit
    /// of any logged number changes the hash; the golden test pins it.
    pub fn truth_hash(&self) -> String {
        let mut h = Sha256::new();
        let mut put = |v: f64| h.update(v.to_bits().to_le_bytes());
        for k in 0..self.times.len() {
            put(self.times[k]);
            self.robot[k].iter().for_each(|v| put(*v));
            self.commands[k].iter().for_each(|v| put(*v));
            for d in &self.divers {
                d[k].state.iter().for_each(|v| put(*v));
                put(d[k].heading);
            }
        }
        h.finalize().iter().map(|b| format!("{b:02x}")).collect()
    }

    /// The smallest true centre distance between the robot and any diver over the run
    /// (m), with the row at which it happened; `None` without divers.
    pub fn min_separation(&self) -> Option<(f64, usize)> {
        let mut best: Option<(f64, usize)> = None;
        for d in &self.divers {
            for (k, s) in d.iter().enumerate() {
                let r = &self.robot[k];
                let dist = (Vector2::new(r[0], r[1]) - s.state.xy()).norm();
                if best.is_none_or(|(b, _)| dist < b) {
                    best = Some((dist, k));
                }
            }
        }
        best
    }
}

/// Runs `controller` in the world `world` from t = 0 for `world.steps` steps.
///
/// Each step k: the sensors measure the truth x_k (each from its own noise stream, if
/// due and not in a dropout; a sensor with [`crate::Outliers`] spikes some measurements,
/// logged in [`Trajectory::robot_outliers`] and [`Trajectory::diver_outliers`]); the
/// controller turns the measurements into τ_k; the plant
/// saturates τ_k and steps x_{k+1} = f(x_k, sat τ_k) + ω_k (ω from the vehicle stream when
/// the noise is on); the divers step. The controller is reset first, so a run depends
/// only on `world` (and its seed) and the controller's settings: it is bit-for-bit
/// reproducible.
///
/// # Errors
/// A bad `world` ([`WorldConfig::validate`]), a failing controller, a non-finite
/// command ([`SimError::NonFiniteCommand`]) or a diverging truth ([`SimError::Diverged`]).
pub fn run(world: &WorldConfig, controller: &mut dyn Controller) -> Result<Trajectory, SimError> {
    run_observed(world, controller, &mut |_, _| {})
}

/// [`run`], calling `observe(k, controller)` after the controller's step of row k (and
/// the row's logging): a caller that wants more of the controller than the
/// [`Trajectory`] keeps (its plan of each step, say, for a recording) reads it there.
/// The run is the same as [`run`]'s, bit for bit.
///
/// # Errors
/// As [`run`].
pub fn run_observed(
    world: &WorldConfig,
    controller: &mut dyn Controller,
    observe: &mut dyn FnMut(usize, &dyn Controller),
) -> Result<Trajectory, SimError> {
    world.validate()?;
    controller.reset();
    let n = world.steps + 1;
    let mut vehicle_rng = noise_stream(world.seed, STREAM_VEHICLE);
    let mut sensor_rng = noise_stream(world.seed, STREAM_ROBOT_SENSOR);
    let mut outlier_rng = noise_stream(world.seed, STREAM_ROBOT_OUTLIERS);
    let mut divers: Vec<DiverTruth> = world
        .divers
        .iter()
        .enumerate()
        .map(|(i, d)| DiverTruth::new(d, world.seed, i, world.dt))
        .collect();
    let mut log = Trajectory {
        dt: world.dt,
        times: Vec::with_capacity(n),
        robot: Vec::with_capacity(n),
        commands: Vec::with_capacity(n),
        divers: vec![Vec::with_capacity(n); world.divers.len()],
        status: Vec::with_capacity(n),
        robot_estimates: Vec::with_capacity(n),
        robot_beliefs: Vec::with_capacity(n),
        diver_beliefs: Vec::new(),
        planner: Vec::with_capacity(n),
        robot_outliers: Vec::with_capacity(n),
        diver_outliers: vec![Vec::with_capacity(n); world.divers.len()],
        robot_measurements: Vec::with_capacity(n),
        diver_measurements: vec![Vec::with_capacity(n); world.divers.len()],
        structure_clearance: Vec::with_capacity(if world.obstacles.is_empty() { 0 } else { n }),
    };
    let site = world.site();
    let mut measurements: Vec<Option<Vector2<f64>>> = vec![None; world.divers.len()];
    let mut x = world.initial_robot;
    let mut last = Input::zeros();
    let mut current = world.current.map(|c| c.velocity);
    let mut current_rng = noise_stream(world.seed, STREAM_CURRENT);
    for k in 0..n {
        // Time as k·dt, not a running sum, so that it does not drift.
        let t = k as f64 * world.dt;
        let robot_y = world.robot_sensor.fires(k, t).then(|| {
            measure_pose(
                &x,
                &world.robot_sensor,
                world.noise,
                &mut sensor_rng,
                &mut outlier_rng,
            )
        });
        log.robot_outliers.push(robot_y.is_some_and(|y| y.1));
        let robot_y = robot_y.map(|y| y.0);
        for (((m, d), cfg), spiked) in measurements
            .iter_mut()
            .zip(&mut divers)
            .zip(&world.divers)
            .zip(&mut log.diver_outliers)
        {
            let y = cfg.sensor.fires(k, t).then(|| d.measure(cfg, world.noise));
            spiked.push(y.is_some_and(|y| y.1));
            *m = y.map(|y| y.0);
        }
        let out = controller.control(&Observation {
            step: k,
            t,
            dt: world.dt,
            last_command: last,
            robot: robot_y,
            divers: &measurements,
        })?;
        if let Some(v) = out.tau.iter().copied().find(|v| !v.is_finite()) {
            return Err(SimError::NonFiniteCommand {
                controller: controller.name().to_owned(),
                step: k,
                value: v,
            });
        }
        let tau = world.plant.saturate(&out.tau);
        log.robot_measurements.push(robot_y);
        for (l, m) in log.diver_measurements.iter_mut().zip(&measurements) {
            l.push(*m);
        }
        log.times.push(t);
        log.robot.push(x);
        if !world.obstacles.is_empty() {
            let p = Vector2::new(x[0], x[1]);
            let d = world
                .obstacles
                .iter()
                .map(|o| o.signed_distance(&p))
                .fold(f64::INFINITY, f64::min);
            log.structure_clearance.push(d - world.robot_radius);
        }
        log.commands.push(tau);
        log.status.push(out.status);
        let robot_belief = controller.robot_belief().copied();
        log.robot_estimates.push(robot_belief.map(|b| b.mean));
        log.robot_beliefs.push(robot_belief);
        let beliefs = controller.diver_beliefs();
        if log.diver_beliefs.len() < beliefs.len() {
            log.diver_beliefs.resize(beliefs.len(), vec![None; k]);
        }
        for (i, l) in log.diver_beliefs.iter_mut().enumerate() {
            l.push(beliefs.get(i).copied().flatten());
        }
        log.planner.push(controller.planner_record());
        observe(k, &*controller);
        for (l, d) in log.divers.iter_mut().zip(&divers) {
            l.push(DiverSample {
                state: d.state,
                heading: d.heading,
            });
        }
        if k + 1 == n {
            break;
        }
        let mut next = world.plant.step_in(&x, &tau, current)?;
        if let (Some(c), Some(w)) = (current.as_mut(), world.current)
            && world.noise
            && w.walk_std > 0.0
        {
            let xi: [f64; 2] = std::array::from_fn(|_| {
                rand_distr::Distribution::sample(&rand_distr::StandardNormal, &mut current_rng)
            });
            *c += Vector2::new(xi[0], xi[1]) * w.walk_std;
        }
        if world.noise {
            next += world.process_noise.sample(&mut vehicle_rng);
            next[2] = thaus_core::angle::wrap(next[2]);
        }
        if next.iter().any(|v| !v.is_finite()) {
            return Err(SimError::Diverged {
                what: "robot".into(),
                step: k + 1,
            });
        }
        x = next;
        last = tau;
        for (i, (d, cfg)) in divers.iter_mut().zip(&world.divers).enumerate() {
            d.step(cfg, &site, world.noise, t, world.dt);
            if d.state.iter().any(|v| !v.is_finite()) {
                return Err(SimError::Diverged {
                    what: format!("diver {i}"),
                    step: k + 1,
                });
            }
        }
    }
    Ok(log)
}
