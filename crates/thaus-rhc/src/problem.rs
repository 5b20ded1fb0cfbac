//! The planning problem: everything that stays fixed from one receding-horizon step to
//! the next. Beliefs, which change every step, are passed to the planner separately.

use nalgebra::{Matrix2, Matrix3, Vector6};
use thaus_core::obstacle::Obstacle;
use thaus_core::{InputError, params, validate};
use thaus_diver::Diver;
use thaus_dynamics::coupled::CoupledModel;
use thaus_estimation::Propagation;

/// Which covariance of stage i the chance constraints (linear and collision) use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ChanceCovariance {
    /// The covariance predicted for stage i from stage i − 1, before the anticipated
    /// measurement at stage i: A_{i−1}Σ_{i−1}A_{i−1}ᵀ + W (the same as Σ_i in OL).
    /// Default. The state at stage i is reached before its measurement can be used, so
    /// this is the covariance the true state has for the plan made at stage i − 1; at
    /// stage 1 it makes the constraint the exact one-step-ahead risk of the command about
    /// to be applied. With [`Updated`](Self::Updated) closed-loop PCLRHC starts inside
    /// the κ-ellipse noticeably more often (`docs/performance.md`).
    #[default]
    Predicted,
    /// Σ_i itself: in PCL the covariance after the anticipated measurement (eq. 33), as
    /// the paper constrains it; optimistic by one measurement update.
    Updated,
}

/// Where the collision threshold κ comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KappaSource {
    /// The exact, conservative look-up table of `thaus-chance` (erratum E8). Default.
    Table,
    /// Du Toit and Burdick's closed-form small-object κ (non-conservative once R/σ ≳ 0.5).
    SmallObject,
}

/// A linear chance constraint P(αᵀμ ≤ χ) ≥ β on the robot state μ = (x, y, ψ, u, v, r).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HalfPlane {
    /// The normal α (need not be a unit vector).
    pub alpha: Vector6<f64>,
    /// The bound χ.
    pub chi: f64,
}

impl HalfPlane {
    /// The wall x ≤ `x_max` (in the world frame).
    pub fn x_max(x_max: f64) -> Self {
        Self {
            alpha: Vector6::new(1.0, 0.0, 0.0, 0.0, 0.0, 0.0),
            chi: x_max,
        }
    }
    /// The wall x ≥ `x_min`.
    pub fn x_min(x_min: f64) -> Self {
        Self {
            alpha: Vector6::new(-1.0, 0.0, 0.0, 0.0, 0.0, 0.0),
            chi: -x_min,
        }
    }
    /// The wall y ≤ `y_max`.
    pub fn y_max(y_max: f64) -> Self {
        Self {
            alpha: Vector6::new(0.0, 1.0, 0.0, 0.0, 0.0, 0.0),
            chi: y_max,
        }
    }
    /// The wall y ≥ `y_min`.
    pub fn y_min(y_min: f64) -> Self {
        Self {
            alpha: Vector6::new(0.0, -1.0, 0.0, 0.0, 0.0, 0.0),
            chi: -y_min,
        }
    }
    /// The four walls of a rectangular tank.
    pub fn tank(x: (f64, f64), y: (f64, f64)) -> Vec<Self> {
        vec![
            Self::x_min(x.0),
            Self::x_max(x.1),
            Self::y_min(y.0),
            Self::y_max(y.1),
        ]
    }
}

/// The quadratic cost of S5: Σ_{i=1}^{m} E[(p_i − g_i)ᵀ Q_i (p_i − g_i)] + Σ_{i=0}^{m−1} τ_iᵀ R τ_i,
/// with Q_i = `q` for i < m and `q_terminal` for i = m. The expectation over the robot
/// belief adds tr(Q_i Σ_pp,i).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cost {
    /// Stage weight Q on the position error (positive semi-definite).
    pub q: Matrix2<f64>,
    /// Terminal weight Q_m (positive semi-definite).
    pub q_terminal: Matrix2<f64>,
    /// Input weight R (positive definite).
    pub r: Matrix3<f64>,
    /// Weight w_ψ ≥ 0 (per rad², every stage 1..=m) on the heading error: the expected
    /// cost adds w_ψ·E[wrap(ψ_i − ψ_g,i)²] ≈ w_ψ·(wrap(ψ̂_i − ψ_g,i)² + Σ_ψψ,i), with ψ_g,i
    /// the bearing from the stage's goal to the reference diver's predicted position: the
    /// robot's bow, where its light is, towards the diver (S6). 0 (the paper's cost, the
    /// default): no heading term.
    pub q_heading: f64,
}

impl Default for Cost {
    /// The S5 cost: Q = I, Q_m = 10 I, R = diag(1e-3, 1e-3, 1e-2).
    fn default() -> Self {
        Self {
            q: Matrix2::identity(),
            q_terminal: Matrix2::identity() * 10.0,
            r: Matrix3::from_diagonal(&nalgebra::Vector3::new(1e-3, 1e-3, 1e-2)),
            q_heading: 0.0,
        }
    }
}

/// The goal: a point fixed relative to the reference diver's predicted mean and heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoalSpec {
    /// Index of the reference diver.
    pub diver: usize,
    /// Offset to the right of the diver's heading (m); negative for port.
    pub right: f64,
    /// Offset ahead of the diver (m).
    pub ahead: f64,
    /// The diver's heading over the horizon is the direction of its predicted velocity
    /// where that is at least this fast (m/s), else the heading it had (the belief's at
    /// stage 0). Default [`thaus_diver::HEADING_MIN_SPEED`] (1e-6 m/s, the paper's: any
    /// motion); a working diver's jitter, estimated as a small random velocity, would
    /// otherwise swing the goal around it (S6 sets 0.5 m/s).
    pub heading_speed_threshold: f64,
}

impl Default for GoalSpec {
    /// The S5 goal: 2 m to the right of the first diver.
    fn default() -> Self {
        Self {
            diver: 0,
            right: 2.0,
            ahead: 0.0,
            heading_speed_threshold: thaus_diver::HEADING_MIN_SPEED,
        }
    }
}

/// The collision chance constraint P(‖p − p_D‖ ≤ R) ≤ δ, per diver and stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CollisionSpec {
    /// The bound δ ∈ (0, 0.5) (erratum E7).
    pub delta: f64,
    /// The robot's effective radius (m).
    pub robot_radius: f64,
    /// Each diver's effective radius (m).
    pub diver_radius: f64,
    /// The κ source.
    pub kappa: KappaSource,
}

impl Default for CollisionSpec {
    fn default() -> Self {
        Self {
            delta: params::DELTA,
            robot_radius: params::ROBOT_RADIUS,
            diver_radius: params::DIVER_RADIUS,
            kappa: KappaSource::Table,
        }
    }
}

/// The largest horizon accepted; longer ones are almost certainly a typo, and the
/// planner's memory grows linearly with it.
pub const MAX_HORIZON: usize = 2000;

/// A receding-horizon planning problem (the general form of S5).
#[derive(Debug, Clone)]
pub struct Problem {
    /// The robot's coupled model: its dt is the planning step, its input limits are the
    /// hard input bounds, its process noise is W.
    pub model: CoupledModel,
    /// Robot measurement noise V of the pose measurement y = [I₃ 0] μ + γ (eq. 23).
    pub v: Matrix3<f64>,
    /// The divers' motion models.
    pub divers: Vec<Diver>,
    /// The horizon m (stages 1..m).
    pub horizon: usize,
    /// OL or PCL belief propagation, of the robot and of the divers.
    pub mode: Propagation,
    /// The cost.
    pub cost: Cost,
    /// The goal.
    pub goal: GoalSpec,
    /// Linear chance constraints on the robot state, at every stage.
    pub linear: Vec<HalfPlane>,
    /// The level β ∈ (0.5, 1) of the linear chance constraints.
    pub beta: f64,
    /// The collision chance constraint, for every diver at every stage.
    pub collision: CollisionSpec,
    /// Which stage covariance the chance constraints use.
    pub chance_covariance: ChanceCovariance,
    /// The chance constraints of stages 1..=k use the open-loop covariance (prediction
    /// only, from the current belief), whatever `mode` and `chance_covariance` say;
    /// 0 (the paper, docs/spec.md §5 S5) for none.
    ///
    /// PCL assumes that the controls will react to every future measurement, but the
    /// vehicle's authority over its position within a few steps is small (at the input
    /// limits about 3 cm in one 0.25 s step from rest): over the first stages the true
    /// spread is close to the open-loop one. In closed loop on S5-CL, 0 let PCLRHC collide
    /// more often than δ and 4 (one second) did not (the rates are in
    /// `docs/performance.md`).
    pub open_loop_stages: usize,
    /// Static structures (pilings, moorings, hull sections, pier faces), constraints at
    /// every stage; none by default. A circle of radius r is the chance constraint
    /// P(‖p − c‖ ≤ `robot_radius` + r) ≤ δ on the robot's chance covariance alone (the
    /// structure's position is exact), with the κ of [`CollisionSpec::kappa`]; a convex
    /// polygon is the linear chance constraint P(n_kᵀp ≥ c_k + `robot_radius`) ≥ β of one
    /// of its faces, chosen per stage by the SCP (crate docs, "Static structures").
    pub obstacles: Vec<Obstacle>,
}

impl Problem {
    /// A problem for the robot `model` beside `divers`, with these defaults, each changed
    /// by the `with_*` method of the same name:
    ///
    /// | field | default |
    /// |---|---|
    /// | `horizon` | 20 stages (5 s at the reference dt of 0.25 s) |
    /// | `mode` | [`Propagation::PartiallyClosedLoop`] |
    /// | `v` | the reference pose-measurement noise, diag(σ²) of `params::ROBOT_V_STD` |
    /// | `cost` | [`Cost::default`]: Q = I, Q_m = 10 I, R = diag(1e-3, 1e-3, 1e-2) |
    /// | `goal` | [`GoalSpec::default`]: 2 m to the right of diver 0 |
    /// | `linear` | none (no walls) |
    /// | `beta` | `params::BETA` = 0.99 |
    /// | `collision` | [`CollisionSpec::default`]: δ = 0.01, R = 0.5 + 0.5 m, the κ table |
    /// | `chance_covariance` | [`ChanceCovariance::Predicted`] |
    /// | `open_loop_stages` | 0 |
    /// | `obstacles` | none |
    ///
    /// Nothing is checked here; [`Planner::new`](crate::Planner::new) validates the
    /// problem (see [`Problem::validate`]).
    pub fn new(model: CoupledModel, divers: Vec<Diver>) -> Self {
        Self {
            model,
            v: Matrix3::from_diagonal(&nalgebra::Vector3::from_iterator(
                params::ROBOT_V_STD.iter().map(|s| s * s),
            )),
            divers,
            horizon: 20,
            mode: Propagation::PartiallyClosedLoop,
            cost: Cost::default(),
            goal: GoalSpec::default(),
            linear: Vec::new(),
            beta: params::BETA,
            collision: CollisionSpec::default(),
            chance_covariance: ChanceCovariance::default(),
            open_loop_stages: 0,
            obstacles: Vec::new(),
        }
    }

    /// The horizon m (stages 1..m).
    pub fn with_horizon(mut self, horizon: usize) -> Self {
        self.horizon = horizon;
        self
    }

    /// OL or PCL belief propagation.
    pub fn with_mode(mut self, mode: Propagation) -> Self {
        self.mode = mode;
        self
    }

    /// The robot's pose-measurement noise covariance V.
    pub fn with_v(mut self, v: Matrix3<f64>) -> Self {
        self.v = v;
        self
    }

    /// The cost weights.
    pub fn with_cost(mut self, cost: Cost) -> Self {
        self.cost = cost;
        self
    }

    /// The goal relative to a diver.
    pub fn with_goal(mut self, goal: GoalSpec) -> Self {
        self.goal = goal;
        self
    }

    /// The linear chance constraints (walls), replacing any set before; see
    /// [`HalfPlane::tank`].
    pub fn with_linear(mut self, linear: Vec<HalfPlane>) -> Self {
        self.linear = linear;
        self
    }

    /// The level β of the linear chance constraints.
    pub fn with_beta(mut self, beta: f64) -> Self {
        self.beta = beta;
        self
    }

    /// The collision chance constraint.
    pub fn with_collision(mut self, collision: CollisionSpec) -> Self {
        self.collision = collision;
        self
    }

    /// Which stage covariance the chance constraints use.
    pub fn with_chance_covariance(mut self, chance_covariance: ChanceCovariance) -> Self {
        self.chance_covariance = chance_covariance;
        self
    }

    /// The number of first stages constrained on the open-loop covariance.
    pub fn with_open_loop_stages(mut self, open_loop_stages: usize) -> Self {
        self.open_loop_stages = open_loop_stages;
        self
    }

    /// The static structures, replacing any set before (see [`Problem::obstacles`]).
    pub fn with_obstacles(mut self, obstacles: Vec<Obstacle>) -> Self {
        self.obstacles = obstacles;
        self
    }

    /// S5 of `docs/spec.md §5` with the given mode: the reference vehicle, one
    /// constant-velocity diver, m = 20, the tank walls x ∈ [−2, 8] m, y ∈ [−4, 4] m,
    /// β = 0.99, δ = 0.01, R = 1 m, and the chance constraints on the stage covariance as
    /// docs/spec.md §5 S5 writes them ([`ChanceCovariance::Updated`]).
    pub fn s5(mode: Propagation) -> Self {
        let model = CoupledModel::reference();
        let diver = thaus_diver::ConstantVelocity::reference(model.dt())
            .expect("the reference diver is valid");
        Self::new(model, vec![Diver::ConstantVelocity(diver)])
            .with_mode(mode)
            .with_linear(HalfPlane::tank((-2.0, 8.0), (-4.0, 4.0)))
            // Spec S5: Σ_C = Σ_pp + Σ_D,pp of the stage, after its update in PCL.
            .with_chance_covariance(ChanceCovariance::Updated)
    }

    /// Checks every setting.
    ///
    /// # Errors
    /// An [`InputError`] naming the field and the value: a horizon outside
    /// [1, [`MAX_HORIZON`]], more open-loop stages than the horizon, V not positive
    /// definite, Q or Q_m not positive semi-definite, R not positive definite, β outside
    /// (0.5, 1), δ outside (0, 0.5), a radius not positive, a goal offset not finite, no
    /// diver or a goal diver out of range, a diver whose dt differs from the robot's, a
    /// half-plane with a non-finite or zero normal, a structure whose geometry
    /// [`Obstacle::circle`] or [`Obstacle::polygon`] refuses (`obstacles[k]…`; a polygon
    /// whose faces are not those of its vertices), or a circle outside the range on which
    /// κ is certified conservative (`obstacles[k].radius`, see [`Problem::sigma_floor`]).
    pub fn validate(&self) -> Result<(), InputError> {
        if self.horizon == 0 || self.horizon > MAX_HORIZON {
            return Err(validate::out_of_range(
                "horizon",
                self.horizon as f64,
                &format!("an integer in [1, {MAX_HORIZON}]"),
            ));
        }
        if self.open_loop_stages > self.horizon {
            return Err(validate::out_of_range(
                "open_loop_stages",
                self.open_loop_stages as f64,
                &format!("an integer in [0, horizon = {}]", self.horizon),
            ));
        }
        validate::pd("v", &self.v)?;
        validate::psd("cost.q", &self.cost.q)?;
        validate::psd("cost.q_terminal", &self.cost.q_terminal)?;
        validate::pd("cost.r", &self.cost.r)?;
        validate::non_negative("cost.q_heading", self.cost.q_heading)?;
        validate::open_interval("beta", self.beta, 0.5, 1.0)?;
        validate::open_interval("collision.delta", self.collision.delta, 0.0, 0.5)?;
        validate::positive("collision.robot_radius", self.collision.robot_radius)?;
        validate::positive("collision.diver_radius", self.collision.diver_radius)?;
        validate::finite("goal.right", self.goal.right)?;
        validate::finite("goal.ahead", self.goal.ahead)?;
        validate::non_negative(
            "goal.heading_speed_threshold",
            self.goal.heading_speed_threshold,
        )?;
        if self.divers.is_empty() {
            return Err(InputError::Invalid {
                field: "divers".into(),
                value: "[]".into(),
                reason: "the goal is relative to a diver, so at least one is needed".into(),
            });
        }
        if self.goal.diver >= self.divers.len() {
            return Err(validate::out_of_range(
                "goal.diver",
                self.goal.diver as f64,
                &format!(
                    "an index below the number of divers ({})",
                    self.divers.len()
                ),
            ));
        }
        for (k, d) in self.divers.iter().enumerate() {
            use thaus_diver::DiverModel;
            if (d.dt() - self.model.dt()).abs() > 1e-12 * self.model.dt() {
                return Err(validate::out_of_range(
                    &format!("divers[{k}].dt"),
                    d.dt(),
                    &format!("equal to the robot's dt = {}", self.model.dt()),
                ));
            }
        }
        for (k, h) in self.linear.iter().enumerate() {
            for (j, a) in h.alpha.iter().enumerate() {
                validate::finite(&format!("linear[{k}].alpha[{j}]"), *a)?;
            }
            validate::finite(&format!("linear[{k}].chi"), h.chi)?;
            if h.alpha.norm() == 0.0 {
                return Err(InputError::Invalid {
                    field: format!("linear[{k}].alpha"),
                    value: "0".into(),
                    reason: "a half-plane needs a non-zero normal".into(),
                });
            }
        }
        self.validate_obstacles()
    }

    /// The structures' geometry, and each circle inside κ's certified range.
    fn validate_obstacles(&self) -> Result<(), InputError> {
        let floor = self.sigma_floor();
        for (k, o) in self.obstacles.iter().enumerate() {
            let field = format!("obstacles[{k}]");
            match o {
                Obstacle::Circle { centre, radius } => {
                    Obstacle::circle(&field, [centre.x, centre.y], *radius)?;
                    // The chance constraint of a circle reads the robot's covariance
                    // alone; κ is certified for R/σ_min ≤ MAX_RADIUS_RATIO, and σ_min is
                    // at least `floor` at every constrained stage.
                    let r = self.collision.robot_radius + radius;
                    let ratio = r / floor;
                    if ratio.is_nan() || ratio > thaus_chance::MAX_RADIUS_RATIO {
                        return Err(validate::out_of_range(
                            &format!("{field}.radius"),
                            *radius,
                            &format!(
                                "a radius whose sum with the robot's radius ({} m), over \
                                 the smallest standard deviation the robot's position can \
                                 have ({:.3e} m, Problem::sigma_floor, from the process noise \
                                 W and the measurement noise V), is at most {}: κ is \
                                 certified conservative only up to that R/σ_min",
                                validate::compact(self.collision.robot_radius),
                                floor,
                                validate::compact(thaus_chance::MAX_RADIUS_RATIO)
                            ),
                        ));
                    }
                }
                Obstacle::Polygon { vertices, faces } => {
                    let v: Vec<[f64; 2]> = vertices.iter().map(|q| [q.x, q.y]).collect();
                    let rebuilt = Obstacle::polygon(&field, &v)?;
                    if rebuilt.faces() != faces.as_slice() {
                        return Err(InputError::Invalid {
                            field: format!("{field}.faces"),
                            value: format!("{} faces", faces.len()),
                            reason: "not the faces of the vertices; build a polygon with \
                                     Obstacle::polygon"
                                .into(),
                        });
                    }
                }
            }
        }
        Ok(())
    }

    /// A lower bound σ_floor on the standard deviation of the robot's position along any
    /// direction, in the covariance every chance constraint of stages 1..=m reads (0 if
    /// the process noise W leaves the position exact).
    ///
    /// Every such covariance is a prediction P = AΣAᵀ + W ⪰ W, or (PCL, updated) its
    /// update by the pose measurement (x, y, ψ) with noise V. The update is monotone in
    /// the prior, so the pose block of either is at least that of W's own update,
    /// W_pose − W_pose(W_pose + V)⁻¹W_pose (⪯ W_pose), and σ_floor² is the smallest
    /// eigenvalue of that matrix's position block. With the S5 noise
    /// (W_pp = V_pp = 0.04 I m²) σ_floor = 0.14 m.
    pub fn sigma_floor(&self) -> f64 {
        let w = self
            .model
            .process_noise()
            .fixed_view::<3, 3>(0, 0)
            .into_owned();
        let Some(inv) = (w + self.v).try_inverse() else {
            return 0.0;
        };
        let post = w - w * inv * w;
        let pp = post.fixed_view::<2, 2>(0, 0).into_owned();
        let l = pp.symmetric_eigenvalues().min();
        if l > 0.0 { l.sqrt() } else { 0.0 }
    }

    /// The combined collision radius R = robot radius + diver radius.
    pub fn combined_radius(&self) -> f64 {
        self.collision.robot_radius + self.collision.diver_radius
    }

    /// The collision rows of a stage, K = D + O: one per diver, then one per structure.
    pub(crate) fn collision_rows(&self) -> usize {
        self.divers.len() + self.obstacles.len()
    }
}
