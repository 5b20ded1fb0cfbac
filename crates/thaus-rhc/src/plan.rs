//! What a planning step returns: how it ended ([`PlanStatus`]), the planned beliefs
//! ([`Trajectory`]) and the solver's effort ([`SolveInfo`]).

use std::time::Duration;

use nalgebra::{Matrix2, Matrix4, Matrix6, Vector2};
use thaus_core::Gaussian;
use thaus_core::obstacle::Obstacle;
use thaus_diver::DiverState;
use thaus_dynamics::coupled::{Input, State};

use crate::certificate::NlpKkt;
use crate::eval::{Evaluation, Prediction};
use crate::problem::Problem;

/// A diver's current belief, as the planner receives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiverBelief {
    /// The belief over (x, y, ẋ, ẏ).
    pub belief: Gaussian<4>,
    /// The diver's current heading (rad), kept while its predicted speed is below
    /// 1e-6 m/s (docs/spec.md §1).
    pub heading: f64,
}

/// How a planning step ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanStatus {
    /// The SCP converged to a plan that satisfies every constraint within the violation
    /// tolerance.
    Converged,
    /// The SCP stopped before it converged, for the reason given, but a feasible iterate
    /// was found: the plan is the best (least-cost) feasible one, and satisfies every
    /// constraint.
    Stopped(StopReason),
    /// No feasible plan was found. The plan is the given fallback, the least violating
    /// candidate (collisions ranked before walls), and must not be taken as safe.
    Infeasible(Fallback),
}

impl PlanStatus {
    /// Whether the plan satisfies every constraint ([`Converged`](Self::Converged) or
    /// [`Stopped`](Self::Stopped)).
    pub fn is_feasible(&self) -> bool {
        !matches!(self, Self::Infeasible(_))
    }

    /// The fallback returned, for an infeasible step.
    pub fn fallback(&self) -> Option<Fallback> {
        match self {
            Self::Infeasible(f) => Some(*f),
            _ => None,
        }
    }

    /// Why the SCP stopped before it converged, for a feasible step that did not
    /// converge.
    pub fn stop_reason(&self) -> Option<StopReason> {
        match self {
            Self::Stopped(r) => Some(*r),
            _ => None,
        }
    }

    /// The name `thaus plan` and the Python package give the status: `converged`,
    /// `budget_exceeded` (stopped before converging, with a feasible plan) or `infeasible`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Converged => "converged",
            Self::Stopped(_) => "budget_exceeded",
            Self::Infeasible(_) => "infeasible",
        }
    }
}

impl StopReason {
    /// A short lower-case name: `iteration_budget`, `time_budget`, `stalled` or
    /// `not_stationary`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::IterationBudget => "iteration_budget",
            Self::TimeBudget => "time_budget",
            Self::Stalled => "stalled",
            Self::NotStationary => "not_stationary",
        }
    }
}

impl Fallback {
    /// A short lower-case name: `previous_tail`, `stop_and_keep_clear` or `last_iterate`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::PreviousTail => "previous_tail",
            Self::StopAndKeepClear => "stop_and_keep_clear",
            Self::LastIterate => "last_iterate",
        }
    }
}

/// Where the SCP of a step started.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum InitialGuess {
    /// Zero controls (a cold start).
    Zero,
    /// The previous plan shifted by one stage (a warm start), or the stop-and-keep-clear
    /// plan in its place when the shifted plan violates a constraint and that one does not.
    Warm,
    /// The controls given to [`Planner::solve_from`](crate::Planner::solve_from).
    Given,
    /// A saturated PD law toward each stage's goal, rolled out on the model's means
    /// (`goal_seeking_plan` in `fallback.rs`); a cold start of
    /// [`ScpSettings::multi_start`](crate::ScpSettings::multi_start).
    GoalSeeking,
    /// The stop-and-keep-clear plan ([`stop_and_keep_clear`](crate::stop_and_keep_clear)
    /// at every stage); a cold start of
    /// [`ScpSettings::multi_start`](crate::ScpSettings::multi_start).
    StopAndKeepClear,
}

impl InitialGuess {
    /// The cold starts [`ScpSettings::multi_start`](crate::ScpSettings::multi_start) tries,
    /// in order.
    pub const COLD: [Self; 3] = [Self::Zero, Self::GoalSeeking, Self::StopAndKeepClear];

    /// A short lower-case name: `zero`, `warm`, `given`, `goal_seeking` or
    /// `stop_and_keep_clear`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Zero => "zero",
            Self::Warm => "warm",
            Self::Given => "given",
            Self::GoalSeeking => "goal_seeking",
            Self::StopAndKeepClear => "stop_and_keep_clear",
        }
    }
}

/// Why the SCP stopped before it converged.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum StopReason {
    /// All of the settings' SCP iterations were spent.
    IterationBudget,
    /// The settings' wall-time budget ran out (the only outcome that depends on the
    /// machine's speed).
    TimeBudget,
    /// The SCP could make no more progress from its last iterate, which violates a
    /// constraint: the trust region collapsed, the subproblem predicted no reduction,
    /// or the convex solver failed. An earlier iterate was feasible.
    Stalled,
    /// The SCP stopped making progress (small steps, or small predicted reductions) at
    /// a feasible plan that is not first-order optimal: its certificate
    /// [`SolveInfo::nlp_kkt`] is above [`crate::ScpSettings::kkt_tolerance`].
    NotStationary,
}

/// Which fallback an infeasible step returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Fallback {
    /// The previous plan, shifted by one stage.
    PreviousTail,
    /// Brake, and push away from the nearest diver (see
    /// [`stop_and_keep_clear`](crate::stop_and_keep_clear)).
    StopAndKeepClear,
    /// The last SCP iterate (when it violates less than both others).
    LastIterate,
}

/// What the solver spent on a step. None of it describes the plan itself.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct SolveInfo {
    /// SCP iterations (convex subproblems solved).
    pub scp_iterations: usize,
    /// Interior-point iterations, summed over the step's convex subproblems.
    pub qp_iterations: u32,
    /// KKT residual of the last convex subproblem solved: the largest of the primal and
    /// dual residual ∞-norms and the complementarity gap, on the unscaled data (NaN when
    /// no subproblem was solved).
    pub kkt_residual: f64,
    /// The ℓ₁ penalty ρ on constraint violation the SCP ended with.
    pub penalty: f64,
    /// First-order optimality of the planning problem at the returned plan, with exact
    /// gradients (covariance sensitivities included) and least-squares multipliers:
    /// the certificate of the problem itself, where `kkt_residual` is the last
    /// subproblem's ([`NlpKkt`]).
    pub nlp_kkt: NlpKkt,
    /// Wall time of the step (machine dependent), every start of a multi-start included.
    pub solve_time: Duration,
    /// Where the SCP started; with [`ScpSettings::multi_start`](crate::ScpSettings::multi_start)
    /// on a cold step, the start whose plan was kept.
    pub initial_guess: InitialGuess,
}

/// The planned beliefs over the horizon and their exact evaluation.
///
/// Stages are indexed as in the paper: the states and the goal at i = 0..=m (0 is the
/// current belief), the controls τ_i at i = 0..m−1, the chance constraints at
/// i = 1..=m. Divers are indexed d = 0..D−1 in the problem's order, the linear
/// constraints l = 0..L−1 and the structures o = 0..O−1 ([`Problem::obstacles`])
/// likewise. An index out of these ranges panics, as a slice index does.
#[derive(Debug, Clone)]
pub struct Trajectory {
    controls: Vec<Input>,
    means: Vec<State>,
    covariances: Vec<Matrix6<f64>>,
    /// `[d][i]`.
    diver_means: Vec<Vec<DiverState>>,
    /// `[d][i]`.
    diver_covariances: Vec<Vec<Matrix4<f64>>>,
    goals: Vec<Vector2<f64>>,
    /// The position block of the chance covariance of each stage, 0..=m.
    chance_pp: Vec<Matrix2<f64>>,
    /// Stage-major: `[(i − 1)·K + k]`, K = D + O collision rows a stage (the divers, then
    /// the structures), the layout of the evaluation it is copied from.
    kappa: Vec<f64>,
    /// Same layout as `kappa`.
    kappa_outside_grid: Vec<bool>,
    /// Same layout as `kappa`.
    collision_margin: Vec<f64>,
    /// `[(i − 1)·L + l]`.
    linear_margin: Vec<f64>,
    /// The face of each polygon, `[(i − 1)·O + o]`.
    face: Vec<usize>,
    /// The structures, and the robot's radius their constraints use.
    obstacles: Vec<Obstacle>,
    robot_radius: f64,
    divers: usize,
    linear: usize,
    cost: f64,
    max_violation: f64,
}

impl Trajectory {
    /// Zero storage for `problem`'s dimensions.
    fn new(problem: &Problem) -> Self {
        let m = problem.horizon;
        let nd = problem.divers.len();
        let nl = problem.linear.len();
        let nk = problem.collision_rows();
        Self {
            controls: vec![Input::zeros(); m],
            means: vec![State::zeros(); m + 1],
            covariances: vec![Matrix6::zeros(); m + 1],
            diver_means: vec![vec![DiverState::zeros(); m + 1]; nd],
            diver_covariances: vec![vec![Matrix4::zeros(); m + 1]; nd],
            goals: vec![Vector2::zeros(); m + 1],
            chance_pp: vec![Matrix2::zeros(); m + 1],
            kappa: vec![0.0; m * nk],
            kappa_outside_grid: vec![false; m * nk],
            collision_margin: vec![0.0; m * nk],
            linear_margin: vec![0.0; m * nl],
            face: vec![0; m * problem.obstacles.len()],
            obstacles: problem.obstacles.clone(),
            robot_radius: problem.collision.robot_radius,
            divers: nd,
            linear: nl,
            cost: f64::NAN,
            max_violation: f64::NAN,
        }
    }

    /// The horizon m.
    pub fn horizon(&self) -> usize {
        self.controls.len()
    }

    /// The number of divers D.
    pub fn diver_count(&self) -> usize {
        self.divers
    }

    /// The number of linear chance constraints L per stage.
    pub fn linear_count(&self) -> usize {
        self.linear
    }

    /// Exact expected cost J of the plan (paper eq. 27).
    pub fn cost(&self) -> f64 {
        self.cost
    }

    /// Largest constraint violation of the plan, evaluated exactly (0 when every chance
    /// constraint holds): metres for a linear constraint, Mahalanobis distance for a
    /// collision constraint.
    pub fn max_violation(&self) -> f64 {
        self.max_violation
    }

    /// The controls τ_0..τ_{m−1}.
    pub fn controls(&self) -> &[Input] {
        &self.controls
    }

    /// The control τ_i, i < m.
    pub fn control(&self, i: usize) -> &Input {
        &self.controls[i]
    }

    /// The robot means μ̂_0..μ̂_m.
    pub fn means(&self) -> &[State] {
        &self.means
    }

    /// The robot covariances Σ_0..Σ_m (after the anticipated measurement in PCL).
    pub fn covariances(&self) -> &[Matrix6<f64>] {
        &self.covariances
    }

    /// The robot belief at stage i ≤ m.
    pub fn robot(&self, i: usize) -> Gaussian<6> {
        Gaussian {
            mean: self.means[i],
            cov: self.covariances[i],
        }
    }

    /// The predicted means of diver d, stages 0..=m.
    pub fn diver_means(&self, d: usize) -> &[DiverState] {
        &self.diver_means[d]
    }

    /// The predicted covariances of diver d, stages 0..=m.
    pub fn diver_covariances(&self, d: usize) -> &[Matrix4<f64>] {
        &self.diver_covariances[d]
    }

    /// The predicted belief of diver d at stage i ≤ m.
    pub fn diver(&self, i: usize, d: usize) -> Gaussian<4> {
        Gaussian {
            mean: self.diver_means[d][i],
            cov: self.diver_covariances[d][i],
        }
    }

    /// The goal positions g_0..g_m.
    pub fn goals(&self) -> &[Vector2<f64>] {
        &self.goals
    }

    /// The goal g_i, i ≤ m.
    pub fn goal(&self, i: usize) -> &Vector2<f64> {
        &self.goals[i]
    }

    /// κ of the collision constraint of diver d at stage i, 1 ≤ i ≤ m.
    pub fn kappa(&self, i: usize, d: usize) -> f64 {
        self.kappa[self.collision_index(i, d)]
    }

    /// Whether κ(i, d) came from outside the table's grid (then it is a conservative
    /// bound).
    pub fn kappa_outside_grid(&self, i: usize, d: usize) -> bool {
        self.kappa_outside_grid[self.collision_index(i, d)]
    }

    /// The margin √(rᵀΣ_C⁻¹r) − √κ of the collision constraint of diver d at stage i,
    /// 1 ≤ i ≤ m (≥ 0 is safe).
    pub fn collision_margin(&self, i: usize, d: usize) -> f64 {
        self.collision_margin[self.collision_index(i, d)]
    }

    /// The exact probability that the robot and diver d, of combined radius `radius`,
    /// overlap at stage i, 1 ≤ i ≤ m, at the planned beliefs: P(‖d + e‖ ≤ R) for the
    /// offset of the planned means and e ~ 𝒩(0, Σ_robot,xy + Σ_diver,xy)
    /// ([`thaus_chance::collision_probability`]); NaN where that refuses the arguments
    /// (a covariance that is not finite or not positive semi-definite).
    pub fn collision_probability(&self, i: usize, d: usize, radius: f64) -> f64 {
        let (robot, diver) = (&self.covariances[i], &self.diver_covariances[d][i]);
        let sc = robot.fixed_view::<2, 2>(0, 0).into_owned() + diver.fixed_view::<2, 2>(0, 0);
        let (x, xd) = (&self.means[i], &self.diver_means[d][i]);
        let off = Vector2::new(x[0] - xd[0], x[1] - xd[1]);
        thaus_chance::collision_probability(&off, radius, &sc).unwrap_or(f64::NAN)
    }

    /// The margin χ − αᵀμ̂ − Φ⁻¹(β)√(αᵀΣα) of linear constraint l at stage i,
    /// 1 ≤ i ≤ m (≥ 0 is satisfied).
    pub fn linear_margin(&self, i: usize, l: usize) -> f64 {
        assert!(
            (1..=self.horizon()).contains(&i) && l < self.linear,
            "linear constraint ({i}, {l}) outside stages 1..={} and constraints 0..{}",
            self.horizon(),
            self.linear
        );
        self.linear_margin[(i - 1) * self.linear + l]
    }

    /// The largest collision-constraint violation max(0, −margin) over every stage and
    /// diver, in Mahalanobis distance (NaN if a margin is NaN, which counts as violated).
    /// The structures' are [`max_obstacle_violation`](Self::max_obstacle_violation).
    pub fn max_collision_violation(&self) -> f64 {
        let k = self.divers + self.obstacles.len();
        worst_deficit(
            self.collision_margin
                .chunks(k.max(1))
                .flat_map(|stage| &stage[..self.divers]),
        )
    }

    /// The number of structures O.
    pub fn obstacle_count(&self) -> usize {
        self.obstacles.len()
    }

    /// The structures of the problem, in its order.
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    /// The margin of structure o at stage i, 1 ≤ i ≤ m (≥ 0 is safe): for a circle
    /// √(rᵀS_pp⁻¹r) − √κ in Mahalanobis units, r the offset of the robot's mean from the
    /// centre and S_pp the [`chance_position_covariance`](Self::chance_position_covariance);
    /// for a polygon n_kᵀp̂ − c_k − R_robot − Φ⁻¹(β)√(n_kᵀS_pp n_k) in metres, for the face
    /// k = [`obstacle_face`](Self::obstacle_face) the plan was made with.
    pub fn obstacle_margin(&self, i: usize, o: usize) -> f64 {
        self.collision_margin[self.obstacle_index(i, o)]
    }

    /// The face of polygon o that the plan keeps the robot outside of at stage i,
    /// 1 ≤ i ≤ m (an index of [`Obstacle::faces`]); `None` for a circle.
    pub fn obstacle_face(&self, i: usize, o: usize) -> Option<usize> {
        self.obstacle_index(i, o);
        match self.obstacles[o] {
            Obstacle::Circle { .. } => None,
            Obstacle::Polygon { .. } => Some(self.face[(i - 1) * self.obstacles.len() + o]),
        }
    }

    /// κ of circle o at stage i, 1 ≤ i ≤ m; NaN for a polygon.
    pub fn obstacle_kappa(&self, i: usize, o: usize) -> f64 {
        self.kappa[self.obstacle_index(i, o)]
    }

    /// The exact probability that the robot's disc touches circle o at stage i,
    /// 1 ≤ i ≤ m, on the covariance the chance constraint reads:
    /// P(‖p − c‖ ≤ R_robot + r) for p ~ 𝒩(p̂_i, S_pp,i)
    /// ([`thaus_chance::collision_probability`]); `None` for a polygon, NaN where that
    /// refuses the arguments.
    pub fn obstacle_collision_probability(&self, i: usize, o: usize) -> Option<f64> {
        self.obstacle_index(i, o);
        let Obstacle::Circle { centre, radius } = &self.obstacles[o] else {
            return None;
        };
        let x = &self.means[i];
        let off = Vector2::new(x[0] - centre.x, x[1] - centre.y);
        let r = self.robot_radius + radius;
        Some(thaus_chance::collision_probability(&off, r, &self.chance_pp[i]).unwrap_or(f64::NAN))
    }

    /// The largest violation max(0, −margin) of a structure's constraint over every stage
    /// and structure (Mahalanobis distance for a circle, metres for a polygon; NaN if a
    /// margin is NaN, which counts as violated; 0 without structures).
    pub fn max_obstacle_violation(&self) -> f64 {
        let k = self.divers + self.obstacles.len();
        worst_deficit(
            self.collision_margin
                .chunks(k.max(1))
                .flat_map(|stage| &stage[self.divers..]),
        )
    }

    /// The position block of the covariance the chance constraints of stage i read,
    /// 1 ≤ i ≤ m (the prediction, the posterior or the open-loop covariance, as
    /// [`Problem::chance_covariance`] and [`Problem::open_loop_stages`] say).
    pub fn chance_position_covariance(&self, i: usize) -> &Matrix2<f64> {
        assert!(
            (1..=self.horizon()).contains(&i),
            "stage {i} outside 1..={}",
            self.horizon()
        );
        &self.chance_pp[i]
    }

    /// The largest linear-constraint violation max(0, −margin) over every stage and
    /// constraint, in the constraint's units (NaN if a margin is NaN).
    pub fn max_linear_violation(&self) -> f64 {
        worst_deficit(&self.linear_margin)
    }

    /// The start of the next receding-horizon step if everything goes as planned: the
    /// robot and diver beliefs predicted for stage 1 (each diver's heading updated from
    /// its predicted velocity, as the goal's is) and the controls shifted by one stage —
    /// the warm start [`Planner::step`](crate::Planner::step) uses. `divers` are the
    /// beliefs the plan was made from (for their headings). For simulations and
    /// benchmarks; it allocates.
    pub fn predicted_start(
        &self,
        divers: &[DiverBelief],
    ) -> (Gaussian<6>, Vec<DiverBelief>, Vec<Input>) {
        let divers = divers
            .iter()
            .enumerate()
            .map(|(d, b)| {
                let belief = self.diver(1, d);
                DiverBelief {
                    heading: thaus_diver::heading(
                        &Vector2::new(belief.mean[2], belief.mean[3]),
                        b.heading,
                    ),
                    belief,
                }
            })
            .collect();
        let mut controls = self.controls.clone();
        shift_one_stage(&mut controls);
        (self.robot(1), divers, controls)
    }

    fn collision_index(&self, i: usize, d: usize) -> usize {
        assert!(
            (1..=self.horizon()).contains(&i) && d < self.divers,
            "collision constraint ({i}, {d}) outside stages 1..={} and divers 0..{}",
            self.horizon(),
            self.divers
        );
        (i - 1) * (self.divers + self.obstacles.len()) + d
    }

    fn obstacle_index(&self, i: usize, o: usize) -> usize {
        let no = self.obstacles.len();
        assert!(
            (1..=self.horizon()).contains(&i) && o < no,
            "structure ({i}, {o}) outside stages 1..={} and structures 0..{no}",
            self.horizon(),
        );
        (i - 1) * (self.divers + no) + self.divers + o
    }

    /// Copies the controls and their exact evaluation.
    fn copy_from(&mut self, controls: &[Input], e: &Evaluation, pred: &Prediction) {
        self.controls.copy_from_slice(controls);
        self.means.copy_from_slice(e.prop.means());
        self.covariances.copy_from_slice(e.prop.covariances());
        for (dst, src) in self.diver_means.iter_mut().zip(&pred.diver_means) {
            dst.copy_from_slice(src);
        }
        for (dst, src) in self.diver_covariances.iter_mut().zip(&pred.diver_covs) {
            dst.copy_from_slice(src);
        }
        self.goals.copy_from_slice(&pred.goals);
        for (dst, s) in self.chance_pp.iter_mut().zip(&e.chance_cov) {
            *dst = s.fixed_view::<2, 2>(0, 0).into_owned();
        }
        self.face.copy_from_slice(&e.face);
        self.kappa.copy_from_slice(&e.kappa);
        self.kappa_outside_grid
            .copy_from_slice(&e.kappa_outside_grid);
        self.collision_margin.copy_from_slice(&e.col_margin);
        self.linear_margin.copy_from_slice(&e.lin_margin);
        self.cost = e.cost;
        self.max_violation = e.max_violation;
    }
}

/// The largest deficit −margin over the margins, 0 when every margin is ≥ 0; a NaN
/// margin, which the planner counts as violated, gives NaN.
fn worst_deficit<'a>(margins: impl IntoIterator<Item = &'a f64>) -> f64 {
    margins.into_iter().fold(
        0.0f64,
        |w, &m| if m.is_nan() { f64::NAN } else { w.max(-m) },
    )
}

/// Shifts a control sequence by one stage, in place: τ_i ← τ_{i+1}, the last control
/// repeated. The warm start of the next receding-horizon step, whose stage 0 is this
/// plan's stage 1.
pub(crate) fn shift_one_stage(controls: &mut [Input]) {
    let m = controls.len();
    if m > 1 {
        controls.copy_within(1..m, 0);
        controls[m - 1] = controls[m - 2];
    }
}

/// A plan over the horizon: how the step ended, the planned beliefs, and the solver's
/// effort.
#[derive(Debug, Clone)]
pub struct Plan {
    /// How the step ended, with the stop reason or the fallback.
    pub status: PlanStatus,
    /// The planned controls and beliefs, with their exact evaluation.
    pub trajectory: Trajectory,
    /// What the solver spent.
    pub info: SolveInfo,
}

impl Plan {
    /// Storage for `problem`'s dimensions: zero controls, flagged infeasible, until the
    /// first step overwrites it.
    pub(crate) fn new(problem: &Problem) -> Self {
        Self {
            status: PlanStatus::Infeasible(Fallback::LastIterate),
            trajectory: Trajectory::new(problem),
            info: SolveInfo {
                scp_iterations: 0,
                qp_iterations: 0,
                kkt_residual: f64::NAN,
                nlp_kkt: NlpKkt::unknown(),
                penalty: f64::NAN,
                solve_time: Duration::ZERO,
                initial_guess: InitialGuess::Zero,
            },
        }
    }

    /// Whether the plan satisfies every constraint (see [`PlanStatus::is_feasible`]).
    pub fn is_feasible(&self) -> bool {
        self.status.is_feasible()
    }

    /// Copies `controls` and their exact evaluation into the trajectory.
    pub(crate) fn set_trajectory(&mut self, controls: &[Input], e: &Evaluation, pred: &Prediction) {
        self.trajectory.copy_from(controls, e, pred);
    }
}
