//! The `[planning]` section: a receding-horizon planning problem (S5 and B1).
//!
//! ```toml
//! [planning]
//! dt = 0.25            # s, the planning step (also the model's)
//! horizon = 20         # stages
//! mode = "pcl"         # "ol" | "pcl"
//! kappa = "table"      # "table" | "small_object"
//! chance_covariance = "predicted"  # optional: "predicted" (default) | "updated"
//! open_loop_stages = 0  # optional: stages 1..=k constrained on the open-loop covariance
//! beta = 0.99          # level of the linear chance constraints, in (0.5, 1)
//! delta = 0.01         # collision bound, in (0, 0.5)
//! robot_radius = 0.5   # m
//! diver_radius = 0.5   # m
//! walls = { x_min = -2.0, x_max = 8.0, y_min = -4.0, y_max = 4.0 }
//!
//! [[planning.obstacles]]   # optional: static structures (crate::obstacles)
//! kind = "circle"
//! centre = [4.0, -2.0]
//! radius = 0.3
//! ```
//! with sub-tables `cost`, `goal`, `robot`, `solver` and arrays `divers` (at most
//! [`MAX_DIVERS`](crate::MAX_DIVERS)) and `obstacles` (at most
//! [`MAX_OBSTACLES`](crate::obstacles::MAX_OBSTACLES): a circle is the chance constraint
//! P(the robot's disc touches it) ≤ `delta`, a convex polygon the robot's disc outside it
//! with probability ≥ `beta`; `thaus_rhc::Problem::obstacles`); see
//! `data/scenarios/s5_rendezvous.toml` for every key. The planner's model is the file's
//! controllers' hull ([`Hulls::model`](crate::Hulls::model): `[vehicle.model]`, else
//! `[vehicle]`, else Table IV), passed to [`PlanningSpec::problem`].

use crate::fields::{count, diag, divers_count, finite_all, missing, prefixed, std_devs, step};
use crate::obstacles::{ObstacleSpec, obstacles};
use nalgebra::{Matrix2, Matrix3, Matrix4, Matrix6, SMatrix, Vector2, Vector3, Vector4, Vector6};
use serde::Deserialize;
use thaus_core::validate::compact;
use thaus_core::{Gaussian, InputError, params, validate};
use thaus_diver::{ConstantVelocity, Diver, DiverNoise, GoalDirected, GoalParams, Stationary};
use thaus_dynamics::coupled::{CoupledModel, VehicleParams};
use thaus_rhc::{
    ChanceCovariance, CollisionSpec, Cost, DiverBelief, GoalSpec, HalfPlane, KappaSource,
    MAX_HORIZON, Problem, Propagation, ScpSettings,
};

/// Belief propagation mode, as written in a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModeSpec {
    /// Open loop (OLRHC).
    Ol,
    /// Partially closed loop (PCLRHC).
    Pcl,
}

impl From<ModeSpec> for Propagation {
    fn from(m: ModeSpec) -> Self {
        match m {
            ModeSpec::Ol => Propagation::OpenLoop,
            ModeSpec::Pcl => Propagation::PartiallyClosedLoop,
        }
    }
}

/// κ source, as written in a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KappaSpec {
    /// The exact table.
    Table,
    /// The small-object formula.
    SmallObject,
}

impl From<KappaSpec> for KappaSource {
    fn from(k: KappaSpec) -> Self {
        match k {
            KappaSpec::Table => KappaSource::Table,
            KappaSpec::SmallObject => KappaSource::SmallObject,
        }
    }
}

/// Which stage covariance the chance constraints use, as written in a file
/// (see [`ChanceCovariance`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ChanceCovarianceSpec {
    /// Before the stage's anticipated measurement (default).
    #[default]
    Predicted,
    /// After it (the paper's PCL constraint).
    Updated,
}

impl From<ChanceCovarianceSpec> for ChanceCovariance {
    fn from(k: ChanceCovarianceSpec) -> Self {
        match k {
            ChanceCovarianceSpec::Predicted => ChanceCovariance::Predicted,
            ChanceCovarianceSpec::Updated => ChanceCovariance::Updated,
        }
    }
}

/// A rectangular tank: four linear chance constraints on the robot position.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallsSpec {
    /// Lower x wall (m).
    pub x_min: f64,
    /// Upper x wall (m).
    pub x_max: f64,
    /// Lower y wall (m).
    pub y_min: f64,
    /// Upper y wall (m).
    pub y_max: f64,
}

/// An extra half-plane αᵀμ ≤ χ on the robot state (x, y, ψ, u, v, r).
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HalfPlaneSpec {
    /// The normal α.
    #[serde(deserialize_with = "crate::de::exact")]
    pub alpha: [f64; 6],
    /// The bound χ.
    pub chi: f64,
}

/// The cost weights (diagonals).
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CostSpec {
    /// Diagonal of the stage weight Q on the position error.
    #[serde(deserialize_with = "crate::de::exact")]
    pub q: [f64; 2],
    /// Diagonal of the terminal weight Q_m.
    #[serde(deserialize_with = "crate::de::exact")]
    pub q_terminal: [f64; 2],
    /// Diagonal of the input weight R (X, Y, N).
    #[serde(deserialize_with = "crate::de::exact")]
    pub r: [f64; 3],
    /// Weight on the heading error towards the diver (`thaus_rhc::Cost::q_heading`,
    /// per rad²; default 0, none).
    #[serde(default)]
    pub q_heading: f64,
}

/// The goal relative to a diver.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoalSpecFile {
    /// Index of the reference diver in `divers`.
    pub diver: usize,
    /// Offset to the right of the diver's heading (m); negative for port.
    pub right: f64,
    /// Offset ahead of the diver (m).
    #[serde(default)]
    pub ahead: f64,
    /// Speed (m/s) below which the diver's predicted heading is kept
    /// (`thaus_rhc::GoalSpec::heading_speed_threshold`; default 1e-6).
    #[serde(default)]
    pub heading_speed_threshold: Option<f64>,
}

/// The robot: its initial belief, its noise and its input limits.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// Initial mean (x, y, ψ, u, v, r).
    #[serde(deserialize_with = "crate::de::exact")]
    pub mean: [f64; 6],
    /// Initial standard deviations (a diagonal covariance); or give `cov`.
    #[serde(default, deserialize_with = "crate::de::exact_opt")]
    pub std: Option<[f64; 6]>,
    /// Initial covariance, 36 numbers row-major; or give `std`.
    pub cov: Option<Vec<f64>>,
    /// Process-noise standard deviations per step at dt = 0.25 s (scaled with dt).
    #[serde(deserialize_with = "crate::de::exact")]
    pub process_std: [f64; 6],
    /// Pose measurement standard deviations (x, y, ψ).
    #[serde(deserialize_with = "crate::de::exact")]
    pub measurement_std: [f64; 3],
    /// Input limits (X, Y, N).
    #[serde(deserialize_with = "crate::de::exact")]
    pub tau_max: [f64; 3],
    /// RK4 substeps per dt.
    #[serde(default = "one")]
    pub substeps: usize,
}

fn one() -> usize {
    1
}

/// A diver's model, as written in a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanningDiverKind {
    /// Constant velocity (eqs. 24–25).
    ConstantVelocity,
    /// Working in place.
    Stationary,
    /// Swimming toward `goal`.
    GoalDirected,
}

/// A diver of the planning problem: its model and its initial belief.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanningDiverSpec {
    /// The model.
    pub kind: PlanningDiverKind,
    /// Initial mean (x, y, ẋ, ẏ).
    #[serde(deserialize_with = "crate::de::exact")]
    pub mean: [f64; 4],
    /// Initial standard deviations; or give `cov`.
    #[serde(default, deserialize_with = "crate::de::exact_opt")]
    pub std: Option<[f64; 4]>,
    /// Initial covariance, 16 numbers row-major; or give `std`.
    pub cov: Option<Vec<f64>>,
    /// Initial heading (rad), kept while the diver is (nearly) still.
    #[serde(default)]
    pub heading: f64,
    /// Velocity process-noise standard deviations per step at dt = 0.25 s.
    #[serde(deserialize_with = "crate::de::exact")]
    pub process_std: [f64; 2],
    /// Position measurement standard deviations.
    #[serde(deserialize_with = "crate::de::exact")]
    pub measurement_std: [f64; 2],
    /// Goal point, for `goal_directed` divers.
    #[serde(default, deserialize_with = "crate::de::exact_opt")]
    pub goal: Option<[f64; 2]>,
}

/// SCP settings; every key optional, defaulting to [`ScpSettings::default`].
#[derive(Debug, Clone, Copy, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverSpec {
    /// Iteration budget.
    pub max_iterations: Option<usize>,
    /// Wall-time budget (ms); off by default, which keeps runs reproducible.
    pub time_budget_ms: Option<f64>,
    /// Initial trust radius (fraction of the input limits).
    pub trust_initial: Option<f64>,
    /// Relative predicted-reduction tolerance.
    pub reduction_tolerance: Option<f64>,
    /// Step tolerance (fraction of the input limits).
    pub step_tolerance: Option<f64>,
    /// Constraint-violation tolerance.
    pub violation_tolerance: Option<f64>,
    /// First-order-correct subproblems (`ScpSettings::constraint_sensitivity`).
    pub constraint_sensitivity: Option<bool>,
    /// One line per SCP iteration on standard error (`ScpSettings::trace`).
    pub trace: Option<bool>,
    /// The certificate a converged plan must meet (`ScpSettings::kkt_tolerance`).
    pub kkt_tolerance: Option<f64>,
    /// The feasibility phase after an SCP without a feasible plan
    /// (`ScpSettings::feasibility_phase`).
    pub feasibility_phase: Option<bool>,
    /// Multi-start cold solves (`ScpSettings::multi_start`).
    pub multi_start: Option<bool>,
}

/// The `[planning]` section.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanningSpec {
    /// Planning step (s).
    pub dt: f64,
    /// Horizon m.
    pub horizon: usize,
    /// OL or PCL.
    pub mode: ModeSpec,
    /// κ source.
    pub kappa: KappaSpec,
    /// Which stage covariance the chance constraints use.
    #[serde(default)]
    pub chance_covariance: ChanceCovarianceSpec,
    /// Stages 1..=k whose chance constraints use the open-loop covariance.
    #[serde(default)]
    pub open_loop_stages: usize,
    /// Linear chance-constraint level β.
    pub beta: f64,
    /// Collision bound δ.
    pub delta: f64,
    /// Robot radius (m).
    pub robot_radius: f64,
    /// Diver radius (m).
    pub diver_radius: f64,
    /// Tank walls.
    #[serde(default, deserialize_with = "crate::de::table_opt")]
    pub walls: Option<WallsSpec>,
    /// Further half-planes.
    #[serde(default)]
    #[serde(deserialize_with = "crate::de::table_vec")]
    pub linear: Vec<HalfPlaneSpec>,
    /// Cost weights.
    #[serde(deserialize_with = "crate::de::table")]
    pub cost: CostSpec,
    /// Goal.
    #[serde(deserialize_with = "crate::de::table")]
    pub goal: GoalSpecFile,
    /// Robot.
    #[serde(deserialize_with = "crate::de::table")]
    pub robot: RobotSpec,
    /// Divers.
    #[serde(deserialize_with = "crate::de::table_vec")]
    pub divers: Vec<PlanningDiverSpec>,
    /// Static structures of the planning problem (`[[planning.obstacles]]`). `None` when
    /// the file has none: a closed-loop file's planners may then take the world's.
    #[serde(default, deserialize_with = "crate::de::table_vec_opt")]
    pub obstacles: Option<Vec<ObstacleSpec>>,
    /// SCP settings.
    #[serde(default)]
    #[serde(deserialize_with = "crate::de::table")]
    pub solver: SolverSpec,
}

/// A covariance from exactly one of `std` (diagonal) and `cov` (row-major), checked
/// symmetric positive semi-definite.
fn covariance<const N: usize>(
    path: &str,
    std: &Option<[f64; N]>,
    cov: &Option<Vec<f64>>,
) -> Result<SMatrix<f64, N, N>, InputError> {
    let m = match (std, cov) {
        (Some(s), None) => {
            std_devs(&format!("{path}.std"), s, true)?;
            diag(s)
        }
        (None, Some(c)) => {
            if c.len() != N * N {
                return Err(InputError::Invalid {
                    field: format!("{path}.cov"),
                    value: format!("{} numbers", c.len()),
                    reason: format!("needs {} (row-major {N}×{N})", N * N),
                });
            }
            finite_all(&format!("{path}.cov"), c)?;
            SMatrix::from_row_slice(c)
        }
        (Some(_), Some(_)) => {
            return Err(InputError::Invalid {
                field: format!("{path}.cov"),
                value: "both std and cov".into(),
                reason: "give one of std and cov".into(),
            });
        }
        (None, None) => return Err(missing(&format!("{path}.std"), "give std or cov")),
    };
    validate::psd(&format!("{path}.cov"), &m)?;
    Ok(m)
}

/// The initial belief at `path` (given by `std` or by `cov`) no wider than
/// [`MAX_PRIOR_RATIO`](crate::MAX_PRIOR_RATIO) times the measurement in each measured
/// component (the first `P` of the state: the position, and the heading of the robot).
fn measured_prior<const N: usize, const P: usize>(
    path: &str,
    std: &Option<[f64; N]>,
    cov: &SMatrix<f64, N, N>,
    measurement_std: &[f64; P],
) -> Result<(), InputError> {
    for (k, m) in measurement_std.iter().enumerate() {
        let bound = crate::MAX_PRIOR_RATIO * m;
        let (field, value, limit) = match std {
            Some(s) => (format!("{path}.std[{k}]"), s[k], bound),
            None => (format!("{path}.cov[{k}][{k}]"), cov[(k, k)], bound * bound),
        };
        if value > limit {
            return Err(validate::out_of_range(
                &field,
                value,
                &format!(
                    "<= {} (the measurement_std[{k}] {} times {}: a Kalman update of a prior \
                     wider than that loses its positive definiteness in double precision)",
                    compact(limit),
                    compact(*m),
                    compact(crate::MAX_PRIOR_RATIO)
                ),
            ));
        }
    }
    Ok(())
}

impl PlanningSpec {
    /// Checks every key by building everything once, the model on the hull `hull`.
    ///
    /// # Errors
    ///
    /// `InputError` naming the first bad key under `path`, as `PlanningSpec::problem`,
    /// `PlanningSpec::beliefs` and `PlanningSpec::settings` report it.
    pub fn validate(&self, path: &str, hull: &VehicleParams) -> Result<(), InputError> {
        self.problem(path, hull)?;
        self.beliefs(path)?;
        self.settings(path)?;
        Ok(())
    }

    /// The planning problem, its robot model on the hull `hull` (a scenario's
    /// [`Hulls::model`](crate::Hulls::model), from [`Scenario::hulls`](crate::Scenario::hulls)).
    ///
    /// # Errors
    ///
    /// `InputError` naming the first bad key under `path`: `dt` not in (0, `MAX_DT`], `horizon` not
    /// between 1 and `MAX_HORIZON`; a robot mean, standard deviation, input limit or `substeps` out
    /// of range; more than `MAX_DIVERS` divers, none, or a bad diver model; a negative `cost.q` or
    /// `cost.q_terminal` weight or a `cost.r` weight ≤ 0; walls not finite or empty; a half-plane
    /// not finite or with a zero normal; `beta` not in (0.5, 1), `delta` not in (0, 0.5), a radius
    /// not in (0, `MAX_RADIUS`], a goal offset not finite, `goal.diver` not an index of the divers;
    /// a bad `obstacles[i]` entry (`crate::obstacles::obstacles`: a key of the other kind, a
    /// radius not in (0, `MAX_RADIUS`], a polygon that is not convex, more than
    /// `MAX_OBSTACLES` entries; a circle outside κ's certified range, as
    /// `Problem::validate` refuses it, under `obstacles[i].radius`);
    /// or a field that `Problem::validate` rejects (e.g. `open_loop_stages`); a `hull` that
    /// `VehicleParams::validate` rejects (under `path.robot`; a scenario's hulls are checked
    /// before, under `vehicle`).
    pub fn problem(&self, path: &str, hull: &VehicleParams) -> Result<Problem, InputError> {
        self.problem_at_site(path, hull, &[])
    }

    /// The problem of a file whose site has the structures `site` (`[[world.obstacles]]`,
    /// [`Scenario::site_obstacles`](crate::Scenario::site_obstacles)): as
    /// [`problem`](Self::problem), with the site's structures when `[planning]` gives no
    /// `obstacles` of its own (an empty list is its own: no structures). This is the
    /// problem of a closed-loop file's `rhc` controllers and of `thaus plan`.
    ///
    /// # Errors
    ///
    /// As [`problem`](Self::problem); a site circle outside κ's certified range under
    /// `world.obstacles[i].radius`.
    pub fn problem_at_site(
        &self,
        path: &str,
        hull: &VehicleParams,
        site: &[thaus_core::obstacle::Obstacle],
    ) -> Result<Problem, InputError> {
        let mut problem = self.problem_own(path, hull)?;
        if self.obstacles.is_none() && !site.is_empty() {
            problem.obstacles = site.to_vec();
            problem
                .validate()
                .map_err(|e| e.map_field(|f| format!("world.{f}")))?;
        }
        Ok(problem)
    }

    fn problem_own(&self, path: &str, hull: &VehicleParams) -> Result<Problem, InputError> {
        let p = |k: &str| format!("{path}.{k}");
        step(&p("dt"), self.dt)?;
        count(&p("horizon"), self.horizon, MAX_HORIZON)?;
        let r = &self.robot;
        finite_all(&p("robot.mean"), &r.mean)?;
        std_devs(&p("robot.process_std"), &r.process_std, true)?;
        std_devs(&p("robot.measurement_std"), &r.measurement_std, false)?;
        for (i, s) in r.tau_max.iter().enumerate() {
            validate::positive(&format!("{}[{i}]", p("robot.tau_max")), *s)?;
        }
        count(&p("robot.substeps"), r.substeps, crate::MAX_SUBSTEPS)?;
        let w = diag(&r.process_std) * (self.dt / params::DT_REF);
        let model = CoupledModel::new(*hull, self.dt, r.substeps)
            .and_then(|m| m.with_tau_max(Vector3::from(r.tau_max)))
            .and_then(|m| m.with_process_noise(w))
            .map_err(|e| prefixed(&p("robot"), e))?;
        divers_count(&p("divers"), self.divers.len())?;
        let mut divers = Vec::with_capacity(self.divers.len());
        for (k, d) in self.divers.iter().enumerate() {
            divers.push(self.diver_model(&format!("{path}.divers[{k}]"), d)?);
        }
        for (i, q) in self.cost.q.iter().chain(&self.cost.q_terminal).enumerate() {
            let key = if i < 2 { "cost.q" } else { "cost.q_terminal" };
            validate::non_negative(&format!("{}[{}]", p(key), i % 2), *q)?;
        }
        for (i, v) in self.cost.r.iter().enumerate() {
            validate::positive(&format!("{}[{i}]", p("cost.r")), *v)?;
        }
        let mut linear = Vec::new();
        if let Some(w) = &self.walls {
            for (k, v) in [
                ("x_min", w.x_min),
                ("x_max", w.x_max),
                ("y_min", w.y_min),
                ("y_max", w.y_max),
            ] {
                validate::finite(&p(&format!("walls.{k}")), v)?;
            }
            if w.x_min >= w.x_max {
                return Err(validate::out_of_range(
                    &p("walls.x_max"),
                    w.x_max,
                    "> walls.x_min",
                ));
            }
            if w.y_min >= w.y_max {
                return Err(validate::out_of_range(
                    &p("walls.y_max"),
                    w.y_max,
                    "> walls.y_min",
                ));
            }
            linear.extend(HalfPlane::tank((w.x_min, w.x_max), (w.y_min, w.y_max)));
        }
        for (k, h) in self.linear.iter().enumerate() {
            finite_all(&p(&format!("linear[{k}].alpha")), &h.alpha)?;
            validate::finite(&p(&format!("linear[{k}].chi")), h.chi)?;
            if h.alpha.iter().all(|a| *a == 0.0) {
                return Err(InputError::Invalid {
                    field: p(&format!("linear[{k}].alpha")),
                    value: "[0, 0, 0, 0, 0, 0]".into(),
                    reason: "a half-plane needs a non-zero normal".into(),
                });
            }
            linear.push(HalfPlane {
                alpha: Vector6::from(h.alpha),
                chi: h.chi,
            });
        }
        // The file's keys, checked here so that messages name them (the problem's own
        // validation below names its struct fields).
        validate::open_interval(&p("beta"), self.beta, 0.5, 1.0)?;
        validate::open_interval(&p("delta"), self.delta, 0.0, 0.5)?;
        for (key, r) in [
            ("robot_radius", self.robot_radius),
            ("diver_radius", self.diver_radius),
        ] {
            validate::positive(&p(key), r)?;
            if r > crate::MAX_RADIUS {
                return Err(validate::out_of_range(
                    &p(key),
                    r,
                    &format!("<= {} m", crate::MAX_RADIUS),
                ));
            }
        }
        validate::finite(&p("goal.right"), self.goal.right)?;
        validate::finite(&p("goal.ahead"), self.goal.ahead)?;
        if self.divers.is_empty() {
            return Err(InputError::Invalid {
                field: p("divers"),
                value: "[]".into(),
                reason: "the goal is relative to a diver: give at least one [[planning.divers]]"
                    .into(),
            });
        }
        if self.goal.diver >= self.divers.len() {
            return Err(validate::out_of_range(
                &p("goal.diver"),
                self.goal.diver as f64,
                &format!(
                    "an index below the number of [[planning.divers]] ({})",
                    self.divers.len()
                ),
            ));
        }
        let structures = match &self.obstacles {
            Some(specs) => obstacles(&p("obstacles"), specs)?,
            None => Vec::new(),
        };
        let problem = Problem {
            model,
            v: diag(&r.measurement_std),
            divers,
            horizon: self.horizon,
            mode: self.mode.into(),
            cost: Cost {
                q: Matrix2::from_diagonal(&Vector2::from(self.cost.q)),
                q_terminal: Matrix2::from_diagonal(&Vector2::from(self.cost.q_terminal)),
                r: Matrix3::from_diagonal(&Vector3::from(self.cost.r)),
                q_heading: self.cost.q_heading,
            },
            goal: GoalSpec {
                diver: self.goal.diver,
                right: self.goal.right,
                ahead: self.goal.ahead,
                heading_speed_threshold: self
                    .goal
                    .heading_speed_threshold
                    .unwrap_or(thaus_diver::HEADING_MIN_SPEED),
            },
            linear,
            beta: self.beta,
            collision: CollisionSpec {
                delta: self.delta,
                robot_radius: self.robot_radius,
                diver_radius: self.diver_radius,
                kappa: self.kappa.into(),
            },
            chance_covariance: self.chance_covariance.into(),
            open_loop_stages: self.open_loop_stages,
            obstacles: structures,
        };
        // The problem's own validation names its fields without the section prefix.
        problem.validate().map_err(|e| prefixed(path, e))?;
        Ok(problem)
    }

    fn diver_model(&self, path: &str, d: &PlanningDiverSpec) -> Result<Diver, InputError> {
        std_devs(&format!("{path}.process_std"), &d.process_std, true)?;
        std_devs(
            &format!("{path}.measurement_std"),
            &d.measurement_std,
            false,
        )?;
        let noise = DiverNoise {
            w_d: diag(&d.process_std),
            v_d: diag(&d.measurement_std),
        };
        let wrap = |e: thaus_diver::DiverError| prefixed(path, e);
        Ok(match d.kind {
            PlanningDiverKind::ConstantVelocity => {
                if d.goal.is_some() {
                    return Err(InputError::Invalid {
                        field: format!("{path}.goal"),
                        value: format!("{:?}", d.goal),
                        reason: "only goal_directed divers have a goal".into(),
                    });
                }
                Diver::ConstantVelocity(ConstantVelocity::new(self.dt, &noise).map_err(wrap)?)
            }
            PlanningDiverKind::Stationary => Diver::Stationary(
                Stationary::new(self.dt, thaus_diver::default_position_jitter(), noise.v_d)
                    .map_err(wrap)?,
            ),
            PlanningDiverKind::GoalDirected => {
                let Some(g) = d.goal else {
                    return Err(missing(
                        &format!("{path}.goal"),
                        "a goal_directed diver needs a goal [x, y]",
                    ));
                };
                finite_all(&format!("{path}.goal"), &g)?;
                let params = GoalParams::toward(Vector2::from(g));
                Diver::GoalDirected(GoalDirected::new(self.dt, &params, &noise).map_err(wrap)?)
            }
        })
    }

    /// The initial beliefs of the robot and of every diver.
    ///
    /// # Errors
    ///
    /// `InputError` naming the first bad key under `path`: for the robot and each diver, neither or
    /// both of `std` and `cov`, a `cov` of the wrong length or not finite, a standard deviation out
    /// of range, a covariance not symmetric positive semi-definite, a prior wider than
    /// `MAX_PRIOR_RATIO` times the measurement, or a mean not finite; a diver `heading` not finite.
    pub fn beliefs(&self, path: &str) -> Result<(Gaussian<6>, Vec<DiverBelief>), InputError> {
        let r = &self.robot;
        let robot_cov: Matrix6<f64> = covariance(&format!("{path}.robot"), &r.std, &r.cov)?;
        measured_prior(
            &format!("{path}.robot"),
            &r.std,
            &robot_cov,
            &r.measurement_std,
        )?;
        let robot = Gaussian::new(&format!("{path}.robot"), Vector6::from(r.mean), robot_cov)?;
        let mut divers = Vec::with_capacity(self.divers.len());
        for (k, d) in self.divers.iter().enumerate() {
            let dp = format!("{path}.divers[{k}]");
            let cov: Matrix4<f64> = covariance(&dp, &d.std, &d.cov)?;
            measured_prior(&dp, &d.std, &cov, &d.measurement_std)?;
            let belief = Gaussian::new(&dp, Vector4::from(d.mean), cov)?;
            validate::finite(&format!("{dp}.heading"), d.heading)?;
            divers.push(DiverBelief {
                belief,
                heading: thaus_core::angle::wrap(d.heading),
            });
        }
        Ok((robot, divers))
    }

    /// The SCP settings.
    ///
    /// # Errors
    ///
    /// `InputError` naming `path.solver.time_budget_ms` when it is not finite, ≤ 0 or above one day
    /// (86 400 000 ms), or the `path.solver` key that `ScpSettings::validate` rejects.
    pub fn settings(&self, path: &str) -> Result<ScpSettings, InputError> {
        let d = ScpSettings::default();
        let s = &self.solver;
        let settings = ScpSettings {
            max_iterations: s.max_iterations.unwrap_or(d.max_iterations),
            time_budget: s
                .time_budget_ms
                .map(|ms| time_budget(&format!("{path}.solver.time_budget_ms"), ms))
                .transpose()?,
            trust_initial: s.trust_initial.unwrap_or(d.trust_initial),
            reduction_tolerance: s.reduction_tolerance.unwrap_or(d.reduction_tolerance),
            step_tolerance: s.step_tolerance.unwrap_or(d.step_tolerance),
            violation_tolerance: s.violation_tolerance.unwrap_or(d.violation_tolerance),
            constraint_sensitivity: s.constraint_sensitivity.unwrap_or(d.constraint_sensitivity),
            trace: s.trace.unwrap_or(d.trace),
            kkt_tolerance: s.kkt_tolerance.unwrap_or(d.kkt_tolerance),
            feasibility_phase: s.feasibility_phase.unwrap_or(d.feasibility_phase),
            multi_start: s.multi_start.unwrap_or(d.multi_start),
            ..d
        };
        settings
            .validate()
            .map_err(|e| prefixed(&format!("{path}.solver"), rename_scp(e)))?;
        Ok(settings)
    }
}

/// `scp.x` → `x`, for messages under `planning.solver`.
fn rename_scp(e: InputError) -> InputError {
    e.map_field(|f| f.strip_prefix("scp.").unwrap_or(f).to_owned())
}

/// A planner's wall-time budget per step, `ms` milliseconds under the name `field`: a
/// number in (0, 86400000]. At most a day: anything longer is a typo, and `Duration`
/// overflows somewhere above 1e19 s.
///
/// # Errors
/// `InputError` naming `field` and `ms` when it is not finite, ≤ 0 or above a day.
pub fn time_budget(field: &str, ms: f64) -> Result<std::time::Duration, InputError> {
    validate::positive(field, ms)?;
    if ms > 8.64e7 {
        return Err(validate::out_of_range(field, ms, "<= 86400000 (one day)"));
    }
    Ok(std::time::Duration::from_secs_f64(ms / 1e3))
}
