//! The convex subproblem of one SCP iteration, described once for every solver, and the
//! trait the solvers implement.
//!
//! The planner builds a [`StageQp`] once per SCP iteration from its evaluation of the
//! current plan and hands it to a [`QpSolver`]: the Riccati interior-point method
//! (`riccati/`) or Clarabel on the banded (`banded.rs`) or the condensed
//! (`condensed.rs`) layout, chosen by [`crate::QpBackend`]. Each backend lays the data out
//! in its own variables and rows; the meaning of every number, and the order of the
//! chance-constraint rows and their slacks, are defined here.
//!
//! This is the extension API of the crate: it lets a new solver be tested against the
//! built-in ones on the planner's own subproblems ([`crate::Planner::subproblem`]).

use nalgebra::{Matrix2, Matrix3, Matrix6, Matrix6x3, Vector2, Vector3, Vector6};

use crate::eval::{BACKOFF, COLLISION_PRIORITY, Evaluation, UNUSABLE, stage_q};
use crate::problem::Problem;

/// Yaw-deviation trust radius (rad) per unit of the control trust radius. Measured on
/// S5 for m = 10..160: 0.1 and 0.25 rad slow every horizon down, 0.5 and 1.0 cut the
/// iterations of the long horizons by two or three times against none at all; 1.0 was
/// fastest overall.
pub(crate) const YAW_TRUST: f64 = 1.0;

/// A margin as the subproblem's right-hand side, less the [`BACKOFF`] the subproblem aims
/// at: a NaN margin (see [`crate::eval::violation`]) becomes a large violation, so that
/// the solver sees finite data and the elastic slack absorbs it.
pub(crate) fn qp_margin(margin: f64) -> f64 {
    if margin.is_nan() {
        -UNUSABLE
    } else {
        (margin - BACKOFF).max(-UNUSABLE)
    }
}

/// The price of an elastic slack: ρ for a linear constraint, ρ·[`COLLISION_PRIORITY`]
/// for a collision.
pub(crate) fn slack_price(rho: f64, linear: bool) -> f64 {
    if linear {
        rho
    } else {
        rho * COLLISION_PRIORITY
    }
}

/// The box on one control step: the input limit and the trust region together, as
/// (upper bound, −lower bound), both ≥ 0 while the plan is within the limits.
pub(crate) fn control_box(tau_max: f64, t: f64, trust: f64) -> (f64, f64) {
    let ub = (tau_max - t).min(trust * tau_max).max(0.0);
    let lb = (-tau_max - t).max(-trust * tau_max).min(0.0);
    (ub, -lb)
}

/// What a solver's layout is built from: the dimensions and the data that stay fixed for
/// a problem. A solver refuses a [`StageQp`] whose layout differs from the one it was
/// built for (its sparsity pattern and its eliminations depend on all of it).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct QpLayout {
    /// Stages m.
    pub m: usize,
    /// Linear constraints per stage, L.
    pub l: usize,
    /// Collision rows per stage, K = D + O.
    pub d: usize,
    /// Of these, the structures' O (the last O rows of a stage).
    pub obstacles: usize,
    /// The normals α_l of the linear constraints.
    pub alpha: Vec<Vector6<f64>>,
    /// 2R.
    pub r2: Matrix3<f64>,
    /// 2Q_i for stage i at index i − 1.
    pub q2: Vec<Matrix2<f64>>,
    /// 2w_ψ, the Hessian of the heading term at every stage (0 without one).
    pub psi2: f64,
}

/// The convex subproblem of one SCP iteration, in the deviations δτ_j of the controls and
/// δx_i of the states from the current plan, with elastic slacks s ≥ 0:
///
/// minimise Σ_{j=0}^{m−1} [½δτ_jᵀ(2R)δτ_j + g_τ,jᵀδτ_j] + Σ_{i=1}^{m} [½δp_iᵀ(2Q_i)δp_i +
/// g_x,iᵀδx_i] + Σ_k ρ_k s_k subject to
///
/// * the linearised dynamics δx_1 = B_0δτ_0, δx_{i+1} = A_iδx_i + B_iδτ_i;
/// * the control box −ℓ_j ≤ δτ_j ≤ u_j (the input limits and the trust region together);
/// * the yaw trust region |δψ_i| ≤ ψ_max, i = 1..=m;
/// * the linear chance constraints α_lᵀδx_i − s_lin,i ≤ h_il: the L rows of a stage share
///   one slack, so that the ℓ₁ penalty is on the stage's largest violation;
/// * the collision half-planes n_idᵀδp_i − s_col,id ≤ c_id, one slack each, K = D + O of
///   them a stage: for a diver and for a circular structure the tangent to the κ-ellipse
///   at the current relative mean, n = −∇g; for a polygon n = −n_k, its face k's outward
///   normal (the face chosen at the current plan; the row is its linear chance
///   constraint with the tightening held at the plan);
/// * s ≥ 0, a linear slack priced ρ and a collision slack ρ·10 (diver and structure
///   clearance before the walls), so that every subproblem is feasible.
///
/// δp_i are the position components of δx_i. The right-hand sides h and c are the exact
/// margins at the plan less the back-off of 10⁻² the SCP aims at.
///
/// Every per-stage array is indexed from 0: control stage j at j, state stage i (1..=m) at
/// i − 1, the linear row (i, l) at (i − 1)·L + l and the collision row (i, d) at
/// (i − 1)·K + d (the divers d < D, then the structures of [`Problem::obstacles`] in
/// their order), the order in which every backend reads them. The dimensions, the normals
/// α_l and the weights R and Q_i come from the [`Problem`] at [`StageQp::new`] and stay
/// fixed; the rest may be overwritten through the `_mut` accessors (whose slices cannot
/// change length).
#[derive(Debug, Clone)]
pub struct StageQp {
    layout: QpLayout,
    a: Vec<Matrix6<f64>>,
    b: Vec<Matrix6x3<f64>>,
    g_u: Vec<Vector3<f64>>,
    g_x: Vec<Vector6<f64>>,
    upper: Vec<Vector3<f64>>,
    lower: Vec<Vector3<f64>>,
    yaw_bound: f64,
    h_lin: Vec<f64>,
    normal: Vec<Vector2<f64>>,
    h_col: Vec<f64>,
    price_linear: f64,
    price_collision: f64,
}

impl StageQp {
    /// The subproblem layout of `problem`, its data zero.
    pub fn new(problem: &Problem) -> Self {
        let m = problem.horizon;
        let l = problem.linear.len();
        let d = problem.collision_rows();
        Self {
            layout: QpLayout {
                m,
                l,
                d,
                obstacles: problem.obstacles.len(),
                alpha: problem.linear.iter().map(|h| h.alpha).collect(),
                r2: 2.0 * problem.cost.r,
                q2: (1..=m).map(|i| 2.0 * stage_q(problem, i)).collect(),
                psi2: 2.0 * problem.cost.q_heading,
            },
            a: vec![Matrix6::zeros(); m],
            b: vec![Matrix6x3::zeros(); m],
            g_u: vec![Vector3::zeros(); m],
            g_x: vec![Vector6::zeros(); m],
            upper: vec![Vector3::zeros(); m],
            lower: vec![Vector3::zeros(); m],
            yaw_bound: 0.0,
            h_lin: vec![0.0; m * l],
            normal: vec![Vector2::zeros(); m * d],
            h_col: vec![0.0; m * d],
            price_linear: 0.0,
            price_collision: 0.0,
        }
    }

    /// Writes the subproblem at the plan `controls` with evaluation `e`, trust radius
    /// `trust` (a fraction of each input limit) and penalty `rho`.
    pub(crate) fn load(
        &mut self,
        problem: &Problem,
        prediction: &crate::eval::Prediction,
        controls: &[Vector3<f64>],
        e: &Evaluation,
        trust: f64,
        rho: f64,
    ) {
        let QpLayout {
            m, l: nl, d: nd, ..
        } = self.layout;
        let ajac = e.prop.state_jacobians();
        let bjac = e.prop.input_jacobians();
        let tau_max = problem.model.tau_max();
        for j in 0..m {
            self.a[j] = ajac[j];
            self.b[j] = bjac[j];
            self.g_u[j] = e.control_gradient(problem, controls, j);
            for c in 0..3 {
                let (ub, neg_lb) = control_box(tau_max[c], controls[j][c], trust);
                self.upper[j][c] = ub;
                self.lower[j][c] = neg_lb;
            }
        }
        for i in 1..=m {
            self.g_x[i - 1] = e.state_gradient(problem, prediction, i);
            for l in 0..nl {
                let k = (i - 1) * nl + l;
                self.h_lin[k] = qp_margin(e.lin_margin[k]);
            }
            for d in 0..nd {
                let k = (i - 1) * nd + d;
                self.h_col[k] = qp_margin(e.col_margin[k]);
                self.normal[k] = -e.col_grad[k];
            }
        }
        // The yaw enters the dynamics through the rotation J(ψ), the model's strongest
        // nonlinearity: its deviation gets a trust region of its own.
        self.yaw_bound = trust * YAW_TRUST;
        self.price_linear = slack_price(rho, true);
        self.price_collision = slack_price(rho, false);
    }

    pub(crate) fn layout(&self) -> &QpLayout {
        &self.layout
    }

    /// The stages m.
    pub fn horizon(&self) -> usize {
        self.layout.m
    }

    /// Linear chance constraints per stage, L.
    pub fn linear_count(&self) -> usize {
        self.layout.l
    }

    /// Collision rows per stage, K = D + O: one per diver, then one per structure of
    /// [`Problem::obstacles`] (a circle's tangent half-plane, or a polygon's face).
    pub fn collision_count(&self) -> usize {
        self.layout.d
    }

    /// Divers, D: the first D collision rows of a stage.
    pub fn diver_count(&self) -> usize {
        self.layout.d - self.layout.obstacles
    }

    /// Structures, O: the last O collision rows of a stage.
    pub fn obstacle_count(&self) -> usize {
        self.layout.obstacles
    }

    /// The normals α_l of the linear constraints (fixed by the problem).
    pub fn linear_normals(&self) -> &[Vector6<f64>] {
        &self.layout.alpha
    }

    /// The Hessian 2R of each control step (fixed by the problem).
    pub fn control_hessian(&self) -> &Matrix3<f64> {
        &self.layout.r2
    }

    /// The Hessians 2Q_i of the position deviations, stage i at i − 1 (fixed by the
    /// problem).
    pub fn position_hessians(&self) -> &[Matrix2<f64>] {
        &self.layout.q2
    }

    /// The Hessian 2w_ψ of the heading deviation δψ_i at every stage (0 when the cost has
    /// no heading term, [`Cost::q_heading`](crate::Cost::q_heading)).
    pub fn heading_hessian(&self) -> f64 {
        self.layout.psi2
    }

    /// The state Jacobians A_j, j = 0..m−1 (A_0 multiplies δx_0 = 0 and is not used).
    pub fn state_jacobians(&self) -> &[Matrix6<f64>] {
        &self.a
    }

    /// Mutable [`state_jacobians`](Self::state_jacobians).
    pub fn state_jacobians_mut(&mut self) -> &mut [Matrix6<f64>] {
        &mut self.a
    }

    /// The input Jacobians B_j, j = 0..m−1.
    pub fn input_jacobians(&self) -> &[Matrix6x3<f64>] {
        &self.b
    }

    /// Mutable [`input_jacobians`](Self::input_jacobians).
    pub fn input_jacobians_mut(&mut self) -> &mut [Matrix6x3<f64>] {
        &mut self.b
    }

    /// The linear cost terms g_τ,j of the control steps.
    pub fn control_gradients(&self) -> &[Vector3<f64>] {
        &self.g_u
    }

    /// Mutable [`control_gradients`](Self::control_gradients).
    pub fn control_gradients_mut(&mut self) -> &mut [Vector3<f64>] {
        &mut self.g_u
    }

    /// The linear cost terms g_x,i of the state deviations, stage i at i − 1.
    pub fn state_gradients(&self) -> &[Vector6<f64>] {
        &self.g_x
    }

    /// Mutable [`state_gradients`](Self::state_gradients).
    pub fn state_gradients_mut(&mut self) -> &mut [Vector6<f64>] {
        &mut self.g_x
    }

    /// The upper bounds u_j of the control box, δτ_j ≤ u_j.
    pub fn control_upper(&self) -> &[Vector3<f64>] {
        &self.upper
    }

    /// Mutable [`control_upper`](Self::control_upper).
    pub fn control_upper_mut(&mut self) -> &mut [Vector3<f64>] {
        &mut self.upper
    }

    /// The negated lower bounds ℓ_j of the control box, −δτ_j ≤ ℓ_j.
    pub fn control_lower(&self) -> &[Vector3<f64>] {
        &self.lower
    }

    /// Mutable [`control_lower`](Self::control_lower).
    pub fn control_lower_mut(&mut self) -> &mut [Vector3<f64>] {
        &mut self.lower
    }

    /// The yaw trust radius ψ_max (rad), the same at every stage.
    pub fn yaw_bound(&self) -> f64 {
        self.yaw_bound
    }

    /// Sets [`yaw_bound`](Self::yaw_bound).
    pub fn set_yaw_bound(&mut self, bound: f64) {
        self.yaw_bound = bound;
    }

    /// The right-hand sides h of the linear rows, row (i, l) at (i − 1)·L + l.
    pub fn linear_bounds(&self) -> &[f64] {
        &self.h_lin
    }

    /// Mutable [`linear_bounds`](Self::linear_bounds).
    pub fn linear_bounds_mut(&mut self) -> &mut [f64] {
        &mut self.h_lin
    }

    /// The normals n of the collision half-planes, row (i, d) at (i − 1)·K + d.
    pub fn collision_normals(&self) -> &[Vector2<f64>] {
        &self.normal
    }

    /// Mutable [`collision_normals`](Self::collision_normals).
    pub fn collision_normals_mut(&mut self) -> &mut [Vector2<f64>] {
        &mut self.normal
    }

    /// The right-hand sides c of the collision rows, row (i, d) at (i − 1)·K + d.
    pub fn collision_bounds(&self) -> &[f64] {
        &self.h_col
    }

    /// Mutable [`collision_bounds`](Self::collision_bounds).
    pub fn collision_bounds_mut(&mut self) -> &mut [f64] {
        &mut self.h_col
    }

    /// The prices of a linear slack and of a collision slack.
    pub fn slack_prices(&self) -> (f64, f64) {
        (self.price_linear, self.price_collision)
    }

    /// Sets the [`slack_prices`](Self::slack_prices).
    pub fn set_slack_prices(&mut self, linear: f64, collision: f64) {
        self.price_linear = linear;
        self.price_collision = collision;
    }

    /// `Ok` if this subproblem has `layout`.
    pub(crate) fn check_layout(&self, layout: &QpLayout) -> Result<(), LayoutMismatch> {
        if &self.layout == layout {
            Ok(())
        } else {
            Err(LayoutMismatch {
                horizon: self.layout.m,
                linear: self.layout.l,
                divers: self.layout.d - self.layout.obstacles,
                obstacles: self.layout.obstacles,
            })
        }
    }
}

/// A [`StageQp`] handed to a solver built for another layout (other dimensions, normals
/// or weights).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error(
    "a stage QP of horizon {horizon} with {linear} linear constraints, {divers} divers and \
     {obstacles} structures does not have the layout the solver was built for"
)]
pub struct LayoutMismatch {
    /// The subproblem's horizon.
    pub horizon: usize,
    /// Its linear constraints per stage.
    pub linear: usize,
    /// Its divers.
    pub divers: usize,
    /// Its structures.
    pub obstacles: usize,
}

/// The summary of a [`StageQp`] solve, the same for every backend.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpSolution {
    /// Whether the solver met its tolerances (or its looser "almost solved" ones).
    pub solved: bool,
    /// The objective at the solution, the slack penalty included.
    pub objective: f64,
    /// The largest multiplier of a chance-constraint row in units of ρ (a collision
    /// row's divided by the factor its slack's price carries): ρ keeps the ℓ₁ merit exact
    /// while it is above this.
    pub max_chance_dual: f64,
    /// The largest elastic slack (0 when the linearised constraints are met within the
    /// trust region).
    pub max_slack: f64,
    /// The KKT residual at the solution on the unscaled data: the largest of the primal
    /// and dual residuals' ∞-norms and the complementarity gap.
    pub kkt_residual: f64,
    /// The solver's interior-point iterations (0 for a failed solve).
    pub iterations: u32,
}

impl QpSolution {
    /// A subproblem the solver did not solve.
    pub fn failed() -> Self {
        Self {
            solved: false,
            objective: f64::NAN,
            max_chance_dual: 0.0,
            max_slack: 0.0,
            kkt_residual: f64::INFINITY,
            iterations: 0,
        }
    }
}

/// A solver of the SCP's convex subproblem. Built once for a layout (all its storage
/// allocated then), it solves a new [`StageQp`] of that layout every SCP iteration.
pub trait QpSolver {
    /// Solves `qp`.
    ///
    /// # Errors
    ///
    /// [`LayoutMismatch`] if `qp` does not have the layout the solver was built for.
    fn solve(&mut self, qp: &StageQp) -> Result<QpSolution, LayoutMismatch>;

    /// The control step δτ_0..δτ_{m−1} of the last solve that succeeded.
    fn step(&self) -> &[Vector3<f64>];
}
