//! Exact evaluation of a plan: the means and covariances that follow from the controls
//! alone, the exact expected cost, every constraint's margin, and the first-order
//! information the convex subproblem needs.

use nalgebra::{Matrix2, Matrix3, Matrix4, Matrix6, Vector2, Vector3, Vector6};
use thaus_core::Gaussian;
use thaus_diver::DiverState;
use thaus_dynamics::coupled::Input;
use thaus_estimation::{BeliefPropagator, Model, Propagation, RobotModel};

use thaus_core::obstacle::{Face, Obstacle};

use crate::kappa::KappaEval;
use crate::problem::Problem;

/// The violation charged for a margin that is not a number: far beyond any tolerance,
/// but finite so that the merit arithmetic stays meaningful.
pub(crate) const UNUSABLE: f64 = 1e6;

/// The weight of a collision violation (Mahalanobis distance) against a linear one
/// (metres) in the ℓ₁ merit and the subproblem's slack prices. Diver safety comes before
/// the walls: when the problem is infeasible the planner gives up wall clearance first.
/// Measured on S5-CL (40 PCL episodes, seed 2025): with equal weights 30 of the 42
/// collision steps followed an infeasible step whose plan violated the collision
/// constraint.
pub(crate) const COLLISION_PRIORITY: f64 = 10.0;

/// The back-off of every chance constraint in the SCP (metres for the linear
/// constraints, Mahalanobis distance for collisions): the subproblems ask for a margin of
/// at least this, and the ℓ₁ merit charges what is missing to it, while feasibility is
/// judged on the margin itself. A subproblem holds the covariances, κ and the tightening
/// fixed at the plan it is built at, so an SCP that aims at margin 0 ends a few 1e-4 short
/// of it on some problems (S5 OLRHC, the long horizons of B1) and returns no feasible
/// plan; aimed at 1e-2, it ends feasible (the measurements are in `docs/performance.md`).
/// 1e-2 in Mahalanobis distance is 1 % of one standard deviation of the separation along
/// the constraint's normal.
pub(crate) const BACKOFF: f64 = 1e-2;

/// The hysteresis of the polygons' face choice (metres): at an accepted SCP iterate a
/// polygon keeps the face of the previous iterate at a stage unless another face's margin
/// exceeds it by more than this ([`Evaluator::reselect_faces`]). A tenth of [`BACKOFF`]:
/// near a corner, where two faces' margins cross, the subproblems then keep one face
/// instead of alternating between the two.
pub(crate) const FACE_SWITCH: f64 = 0.1 * BACKOFF;

/// How much a constraint with this margin (feasible when ≥ 0) is violated. A NaN margin
/// — a degenerate covariance, a diverged rollout — counts as [`UNUSABLE`], never as
/// satisfied (`f64::max` would silently drop it).
#[inline]
pub(crate) fn violation(margin: f64) -> f64 {
    if margin >= 0.0 {
        0.0
    } else if margin.is_nan() {
        UNUSABLE
    } else {
        (-margin).min(UNUSABLE)
    }
}

/// The 2×2 position block of a covariance.
#[inline]
pub(crate) fn pos_block6(s: &Matrix6<f64>) -> Matrix2<f64> {
    s.fixed_view::<2, 2>(0, 0).into_owned()
}

/// What does not depend on the plan: the divers' predicted beliefs and the goals.
#[derive(Debug, Clone)]
pub(crate) struct Prediction {
    /// `diver_means[d][i]`, stages 0..=m.
    pub diver_means: Vec<Vec<DiverState>>,
    /// `diver_covs[d][i]`, stages 0..=m.
    pub diver_covs: Vec<Vec<Matrix4<f64>>>,
    /// Goal positions, stages 0..=m.
    pub goals: Vec<Vector2<f64>>,
    /// Goal headings ψ_g,i, stages 0..=m: the bearing from the goal to the reference
    /// diver's predicted position (its heading where the two coincide); read only with
    /// [`Cost::q_heading`](crate::Cost::q_heading) > 0.
    pub goal_headings: Vec<f64>,
    /// The position block of each diver's covariance as the chance constraints use it,
    /// `diver_chance_pp[d][i]`, stages 0..=m (see [`chance_covariance`]).
    pub diver_chance_pp: Vec<Vec<Matrix2<f64>>>,
}

impl Prediction {
    pub fn new(problem: &Problem) -> Self {
        let m = problem.horizon;
        let n = problem.divers.len();
        Self {
            diver_means: vec![vec![DiverState::zeros(); m + 1]; n],
            diver_covs: vec![vec![Matrix4::zeros(); m + 1]; n],
            goals: vec![Vector2::zeros(); m + 1],
            goal_headings: vec![0.0; m + 1],
            diver_chance_pp: vec![vec![Matrix2::zeros(); m + 1]; n],
        }
    }
}

/// The covariance of stage i (1..=m) that the chance constraints use, from the stage
/// before: the prediction A_{i−1}Σ_{i−1}A_{i−1}ᵀ + W, before the stage's anticipated
/// measurement (see [`crate::ChanceCovariance::Predicted`]), or Σ_i itself.
pub(crate) fn chance_covariance<const N: usize>(
    predicted: bool,
    a_prev: &nalgebra::SMatrix<f64, N, N>,
    cov_prev: &nalgebra::SMatrix<f64, N, N>,
    w: &nalgebra::SMatrix<f64, N, N>,
    cov: &nalgebra::SMatrix<f64, N, N>,
) -> nalgebra::SMatrix<f64, N, N> {
    if predicted {
        a_prev * cov_prev * a_prev.transpose() + w
    } else {
        *cov
    }
}

/// The evaluation of one plan.
#[derive(Debug, Clone)]
pub(crate) struct Evaluation {
    /// The robot's belief propagation (`thaus-estimation`): means μ̂_0..μ̂_m,
    /// covariances Σ_0..Σ_m (posterior to the anticipated measurement in PCL), and the
    /// Jacobians A_i, B_i of the discrete map at (μ̂_i, τ_i).
    pub prop: BeliefPropagator<6, 3>,
    /// Exact expected cost.
    pub cost: f64,
    /// The part of the cost from the means and the controls.
    pub cost_mean: f64,
    /// The part tr(Q_i Σ_pp,i) of the expectation.
    pub cost_cov: f64,
    /// Linear-constraint margins h[i·L + l] = χ − Φ⁻¹(β)√(αᵀΣα) − αᵀμ̂, stages 1..m
    /// (index i − 1); feasible when ≥ 0.
    pub lin_margin: Vec<f64>,
    /// The collision rows' margins, stages 1..m, K = D + O rows a stage (the divers, then
    /// the structures in the problem's order), row k of stage i at (i − 1)·K + k: for a
    /// diver or a circle g = √(rᵀΣ_C⁻¹r) − √κ (Mahalanobis units), for a polygon the
    /// face's margin n_kᵀp̂ − c_k − R_robot − Φ⁻¹(β)√(n_kᵀS_pp n_k) (metres).
    pub col_margin: Vec<f64>,
    /// ∂g/∂p for each collision row (the normal of the tangent half-plane; a polygon's
    /// face normal n_k).
    pub col_grad: Vec<Vector2<f64>>,
    /// κ used for each collision row (NaN for a polygon's).
    pub kappa: Vec<f64>,
    /// Whether each κ came from outside the table's grid (a conservative bound).
    pub kappa_outside_grid: Vec<bool>,
    /// The face of each polygon at each stage, `obstacles[o]` at stage i at
    /// (i − 1)·O + o (unused for a circle): an input of
    /// [`Evaluator::evaluate_with_faces`], chosen by [`Evaluator::evaluate`].
    pub face: Vec<usize>,
    /// The chance covariance S_i of each stage, i = 1..=m (index 0: Σ_0), the one every
    /// chance constraint of the stage reads ([`chance_covariance`], or the open-loop one
    /// of the first [`Problem::open_loop_stages`]).
    pub chance_cov: Vec<Matrix6<f64>>,
    /// The ℓ₁ violation of the merit, against the margins less [`BACKOFF`]: Σ over
    /// stages of the largest linear violation, plus [`COLLISION_PRIORITY`]·Σ
    /// max(0, BACKOFF − margin) over the collision rows (structures included).
    pub violation_sum: f64,
    /// max(0, −margin) over every constraint.
    pub max_violation: f64,
    /// max(0, −margin) over the collision rows (divers and structures).
    pub max_collision_violation: f64,
    /// ∂(cost_cov)/∂μ̂_i (partial, through A_i), i = 0..m−1.
    pub grad_cov_mu: Vec<Vector6<f64>>,
    /// ∂(cost_cov)/∂τ_i (partial, through A_i).
    pub grad_cov_tau: Vec<Vector3<f64>>,
    /// Whether the two gradients belong to the current contents (see
    /// [`Evaluator::ensure_gradient`]).
    pub gradient_valid: bool,
    /// Evaluated for the feasibility phase ([`Evaluator::feasibility_phase`]): `cost` is
    /// 0 and the subproblem's linear terms vanish.
    pub feasibility_phase: bool,
}

impl Evaluation {
    /// The gradient of the exact cost in τ_j with the states held fixed: 2Rτ_j plus the
    /// partial ∂J_Σ/∂τ_j of the covariance term. The linear term of every subproblem
    /// layout.
    pub fn control_gradient(
        &self,
        problem: &Problem,
        controls: &[Input],
        j: usize,
    ) -> Vector3<f64> {
        if self.feasibility_phase {
            return Vector3::zeros();
        }
        2.0 * problem.cost.r * controls[j] + self.grad_cov_tau[j]
    }

    /// The gradient of the exact cost in μ̂_i (i ∈ 1..=m): 2Q_i(p̂_i − g_i) on the position,
    /// 2w_ψ·wrap(ψ̂_i − ψ_g,i) on the heading, plus ∂J_Σ/∂μ̂_i through A_i, which exists
    /// for i ≤ m − 1 (A_m is never formed).
    pub fn state_gradient(
        &self,
        problem: &Problem,
        prediction: &Prediction,
        i: usize,
    ) -> Vector6<f64> {
        if self.feasibility_phase {
            return Vector6::zeros();
        }
        let mean = &self.prop.means()[i];
        let err = mean.fixed_rows::<2>(0) - prediction.goals[i];
        let g2 = 2.0 * stage_q(problem, i) * err;
        let mut g = if i < problem.horizon {
            self.grad_cov_mu[i]
        } else {
            Vector6::zeros()
        };
        g[0] += g2[0];
        g[1] += g2[1];
        if problem.cost.q_heading > 0.0 {
            g[2] += 2.0 * problem.cost.q_heading * heading_error(mean, prediction, i);
        }
        g
    }

    pub fn new(problem: &Problem) -> Self {
        let m = problem.horizon;
        let nl = problem.linear.len() * m;
        let nc = problem.collision_rows() * m;
        let mode = problem.mode;
        Self {
            prop: BeliefPropagator::new(mode, m.max(1)).expect("a validated horizon is >= 1"),
            cost: 0.0,
            cost_mean: 0.0,
            cost_cov: 0.0,
            lin_margin: vec![0.0; nl],
            col_margin: vec![0.0; nc],
            col_grad: vec![Vector2::zeros(); nc],
            kappa: vec![0.0; nc],
            kappa_outside_grid: vec![false; nc],
            face: vec![0; problem.obstacles.len() * m],
            chance_cov: vec![Matrix6::zeros(); m + 1],
            violation_sum: 0.0,
            max_violation: 0.0,
            max_collision_violation: 0.0,
            grad_cov_mu: vec![Vector6::zeros(); m],
            grad_cov_tau: vec![Vector3::zeros(); m],
            gradient_valid: false,
            feasibility_phase: false,
        }
    }
}

/// The stage weight Q_i on the position.
#[inline]
pub(crate) fn stage_q(problem: &Problem, i: usize) -> Matrix2<f64> {
    if i == problem.horizon {
        problem.cost.q_terminal
    } else {
        problem.cost.q
    }
}

/// The stage weight on the pose (x, y, ψ): Q_i ⊕ w_ψ.
#[inline]
pub(crate) fn stage_q3(problem: &Problem, i: usize) -> Matrix3<f64> {
    let mut q = Matrix3::zeros();
    q.fixed_view_mut::<2, 2>(0, 0)
        .copy_from(&stage_q(problem, i));
    q[(2, 2)] = problem.cost.q_heading;
    q
}

/// wrap(ψ̂_i − ψ_g,i), the heading error of the cost's heading term.
#[inline]
pub(crate) fn heading_error(mean: &Vector6<f64>, prediction: &Prediction, i: usize) -> f64 {
    thaus_core::angle::diff(mean[2], prediction.goal_headings[i])
}

/// The measurement factor L = I − K C of the PCL update, from the posterior: K = Σ⁺CᵀV⁻¹.
#[inline]
pub(crate) fn pcl_factor(post: &Matrix6<f64>, v_inv: &nalgebra::Matrix3<f64>) -> Matrix6<f64> {
    let mut kc = Matrix6::zeros();
    // C = [I₃ 0], so K C has K = Σ⁺[:, 0..3] V⁻¹ in its first three columns.
    let k = post.fixed_view::<6, 3>(0, 0) * v_inv;
    kc.fixed_view_mut::<6, 3>(0, 0).copy_from(&k);
    Matrix6::identity() - kc
}

/// Context shared by every evaluation within one solve.
pub(crate) struct Evaluator<'a> {
    pub problem: &'a Problem,
    /// The robot as a filter model (the problem's dynamics and V).
    pub robot_model: &'a RobotModel,
    pub kappa: &'a KappaEval,
    pub prediction: &'a Prediction,
    pub robot: &'a Gaussian<6>,
    /// Φ⁻¹(β).
    pub z_beta: f64,
    pub v_inv: nalgebra::Matrix3<f64>,
    /// Whether to compute the covariance-cost gradient (the adjoint pass).
    pub with_cov_gradient: bool,
    /// The feasibility phase: the SCP minimises the ℓ₁ violation alone (the cost counts
    /// 0; the subproblem keeps its quadratic terms, a proximal term on the step).
    pub feasibility_phase: bool,
}

impl Evaluator<'_> {
    /// Evaluates `controls` exactly into `e`, each polygon's face chosen afresh at every
    /// stage (the one with the largest margin; see [`FACE_SWITCH`]). Fails only if the
    /// belief propagation does (a non-finite belief, or a singular innovation covariance).
    pub fn evaluate(
        &self,
        controls: &[Input],
        e: &mut Evaluation,
    ) -> Result<(), thaus_estimation::EstimationError> {
        self.propagate(controls, e)?;
        self.choose_faces(e, false);
        self.constraints(e);
        Ok(())
    }

    /// [`evaluate`](Self::evaluate) with the polygons' faces that `e.face` holds: an SCP
    /// trial is judged on the faces of the iterate its subproblem was built at.
    pub fn evaluate_with_faces(
        &self,
        controls: &[Input],
        e: &mut Evaluation,
    ) -> Result<(), thaus_estimation::EstimationError> {
        self.propagate(controls, e)?;
        self.constraints(e);
        Ok(())
    }

    /// At an accepted SCP iterate: keeps each polygon's face unless another face's margin
    /// exceeds its own by more than [`FACE_SWITCH`], and re-evaluates the constraints if a
    /// face changed. A switch only raises a margin, so it never raises the merit: the
    /// merit still decreases along the accepted iterates, and the face choice cannot make
    /// the SCP cycle.
    pub fn reselect_faces(&self, e: &mut Evaluation) {
        if self.choose_faces(e, true) {
            self.constraints(e);
        }
    }

    /// The beliefs, the cost and the chance covariances of `controls`, into `e`.
    fn propagate(
        &self,
        controls: &[Input],
        e: &mut Evaluation,
    ) -> Result<(), thaus_estimation::EstimationError> {
        let p = self.problem;
        let m = p.horizon;
        e.prop.propagate(self.robot_model, self.robot, controls)?;
        let means = e.prop.means();
        let covs = e.prop.covariances();

        // Cost: Σ_{i=1}^{m} (p_i − g_i)ᵀQ_i(p_i − g_i) + tr(Q_iΣ_pp,i) + Σ_{i=0}^{m−1} τ_iᵀRτ_i,
        // and w_ψ Σ_{i=1}^{m} wrap(ψ_i − ψ_g,i)² + Σ_ψψ,i.
        let mut cost_mean = 0.0;
        let mut cost_cov = 0.0;
        for i in 1..=m {
            let q = stage_q(p, i);
            let err = means[i].fixed_rows::<2>(0) - self.prediction.goals[i];
            cost_mean += (err.transpose() * q * err)[0];
            cost_cov += (q * pos_block6(&covs[i])).trace();
        }
        let w = p.cost.q_heading;
        if w > 0.0 {
            for i in 1..=m {
                let h = heading_error(&means[i], self.prediction, i);
                cost_mean += w * h * h;
                cost_cov += w * covs[i][(2, 2)];
            }
        }
        for u in controls.iter().take(m) {
            cost_mean += (u.transpose() * p.cost.r * u)[0];
        }
        e.cost_mean = cost_mean;
        e.cost_cov = cost_cov;
        e.cost = if self.feasibility_phase {
            0.0
        } else {
            cost_mean + cost_cov
        };
        e.feasibility_phase = self.feasibility_phase;

        let predicted = p.chance_covariance == crate::ChanceCovariance::Predicted;
        let w = self.robot_model.process_cov();
        let jac = e.prop.state_jacobians();
        // The open-loop covariance of the first stages (see `Problem::open_loop_stages`).
        let mut ol = covs[0];
        e.chance_cov[0] = covs[0];
        for i in 1..=m {
            e.chance_cov[i] = if i <= p.open_loop_stages {
                ol = jac[i - 1] * ol * jac[i - 1].transpose() + w;
                ol
            } else {
                chance_covariance(predicted, &jac[i - 1], &covs[i - 1], &w, &covs[i])
            };
        }
        e.gradient_valid = false;
        Ok(())
    }

    /// The collision body of row k (0..D + O) of a stage at stage i: diver k (k < D), or
    /// the circle `obstacles[k − D]`; `None` for a polygon's row.
    pub fn body(&self, i: usize, k: usize) -> Option<Body<'_>> {
        let p = self.problem;
        let nd = p.divers.len();
        if k < nd {
            let dm = &self.prediction.diver_means[k][i];
            return Some(Body {
                centre: dm.fixed_rows::<2>(0).into_owned(),
                cov: self.prediction.diver_chance_pp[k][i],
                radius: p.combined_radius(),
                diver: Some(dm),
            });
        }
        match &p.obstacles[k - nd] {
            Obstacle::Circle { centre, radius } => Some(Body {
                centre: *centre,
                cov: Matrix2::zeros(),
                radius: p.collision.robot_radius + radius,
                diver: None,
            }),
            Obstacle::Polygon { .. } => None,
        }
    }

    /// The face of polygon `obstacles[o]` that the row of stage i uses.
    pub fn face(&self, e: &Evaluation, i: usize, o: usize) -> Face {
        let no = self.problem.obstacles.len();
        self.problem.obstacles[o].faces()[e.face[(i - 1) * no + o]]
    }

    /// The margin n_kᵀp̂ − c_k − R_robot − Φ⁻¹(β)√(n_kᵀS_pp n_k) of `face` (metres) at the
    /// position mean `p` and the chance covariance's position block `s_pp`.
    pub fn face_margin(&self, face: &Face, p: &Vector2<f64>, s_pp: &Matrix2<f64>) -> f64 {
        let var = (face.normal.transpose() * s_pp * face.normal)[0].max(0.0);
        face.margin(p) - self.problem.collision.robot_radius - self.z_beta * var.sqrt()
    }

    /// Chooses each polygon's face at every stage from `e`'s means and chance
    /// covariances: the face of the largest margin, or with `keep` the face `e.face`
    /// holds unless another's margin exceeds its own by more than [`FACE_SWITCH`] (ties
    /// go to the lower index). Returns whether a face changed.
    fn choose_faces(&self, e: &mut Evaluation, keep: bool) -> bool {
        let p = self.problem;
        let no = p.obstacles.len();
        let mut changed = false;
        for (o, obstacle) in p.obstacles.iter().enumerate() {
            let faces = obstacle.faces();
            if faces.is_empty() {
                continue;
            }
            for i in 1..=p.horizon {
                let mean = e.prop.means()[i].fixed_rows::<2>(0).into_owned();
                let pp = pos_block6(&e.chance_cov[i]);
                let slot = (i - 1) * no + o;
                let mut best = (0, f64::NEG_INFINITY);
                for (k, f) in faces.iter().enumerate() {
                    let h = self.face_margin(f, &mean, &pp);
                    if h > best.1 {
                        best = (k, h);
                    }
                }
                let kept = e.face[slot].min(faces.len() - 1);
                let choice = if keep {
                    let h = self.face_margin(&faces[kept], &mean, &pp);
                    if best.1 > h + FACE_SWITCH {
                        best.0
                    } else {
                        kept
                    }
                } else {
                    best.0
                };
                changed |= choice != e.face[slot];
                e.face[slot] = choice;
            }
        }
        changed
    }

    /// Every constraint's margin and the violations, from the beliefs `e` holds and the
    /// faces of `e.face`.
    fn constraints(&self, e: &mut Evaluation) {
        let p = self.problem;
        let means = e.prop.means();
        let nl = p.linear.len();
        let nd = p.divers.len();
        let nk = nd + p.obstacles.len();
        let mut vsum = 0.0;
        let mut vmax: f64 = 0.0;
        let mut cmax: f64 = 0.0;
        for (i, mu) in means.iter().enumerate().take(p.horizon + 1).skip(1) {
            let s = &e.chance_cov[i];
            // The linear constraints of a stage share one slack in the subproblem, so
            // the merit charges the stage's largest linear violation.
            let mut stage_lin: f64 = 0.0;
            let mut stage_lin_merit: f64 = 0.0;
            for (l, h) in p.linear.iter().enumerate() {
                let var = (h.alpha.transpose() * s * h.alpha)[0].max(0.0);
                let margin = h.chi - self.z_beta * var.sqrt() - h.alpha.dot(mu);
                e.lin_margin[(i - 1) * nl + l] = margin;
                stage_lin = stage_lin.max(violation(margin));
                stage_lin_merit = stage_lin_merit.max(violation(margin - BACKOFF));
            }
            vsum += stage_lin_merit;
            vmax = vmax.max(stage_lin);
            let pp = pos_block6(s);
            let mean: Vector2<f64> = mu.fixed_rows::<2>(0).into_owned();
            for k in 0..nk {
                let row = (i - 1) * nk + k;
                let (g, grad) = match self.body(i, k) {
                    Some(b) => {
                        let sc = pp + b.cov;
                        let r: Vector2<f64> = mean - b.centre;
                        let (kappa, outside) = self.kappa.kappa(b.radius, &sc);
                        e.kappa[row] = kappa;
                        e.kappa_outside_grid[row] = outside;
                        mahalanobis_margin(&sc, &r, kappa, &b)
                    }
                    None => {
                        let face = self.face(e, i, k - nd);
                        e.kappa[row] = f64::NAN;
                        e.kappa_outside_grid[row] = false;
                        (self.face_margin(&face, &mean, &pp), face.normal)
                    }
                };
                e.col_margin[row] = g;
                e.col_grad[row] = grad;
                // Each collision constraint keeps its own slack: a wall violation at
                // the same stage must not make a collision violation free (measured:
                // one shared slack per stage raised the S5-CL collision steps, PCL 136 →
                // 147 and OL 5 → 16 of 6000, seed 2025).
                let viol = violation(g);
                vsum += COLLISION_PRIORITY * violation(g - BACKOFF);
                vmax = vmax.max(viol);
                cmax = cmax.max(viol);
            }
        }
        // A cost that is not finite (a diverged rollout) makes the plan unusable.
        if !(e.cost_mean + e.cost_cov).is_finite() {
            vsum += UNUSABLE;
            vmax = UNUSABLE;
            cmax = UNUSABLE;
        }
        e.violation_sum = vsum;
        e.max_violation = vmax;
        e.max_collision_violation = cmax;
    }

    /// Fills `e.grad_cov_*` for the plan `controls` that `e` evaluates, once: only the
    /// plan a subproblem is built at needs them (a rejected trial never does).
    pub fn ensure_gradient(&self, controls: &[Input], e: &mut Evaluation) {
        if e.gradient_valid {
            return;
        }
        if self.with_cov_gradient {
            self.covariance_cost_gradient(controls, e);
        } else {
            e.grad_cov_mu.iter_mut().for_each(|g| *g = Vector6::zeros());
            e.grad_cov_tau
                .iter_mut()
                .for_each(|g| *g = Vector3::zeros());
        }
        e.gradient_valid = true;
    }

    /// The adjoint pass for J_Σ = Σ_i tr(Q̃_iΣ_i), with Q̃_i the position weight in 6×6.
    ///
    /// Σ_i = Φ(P_i), P_i = A_{i−1}Σ_{i−1}A_{i−1}ᵀ + W, and at the optimal gain the PCL
    /// update has the differential dΣ_i = L_i dP_i L_iᵀ, L_i = I − K_iC (OL: L_i = I).
    /// Backwards from Λ_m = Q̃_m: Γ_i = L_iᵀΛ_iL_i, ∂J/∂A_{i−1} = 2Γ_iA_{i−1}Σ_{i−1},
    /// Λ_{i−1} = Q̃_{i−1} + A_{i−1}ᵀΓ_iA_{i−1}. The partials of A_{i−1} with respect to
    /// (μ̂_{i−1}, τ_{i−1}) follow from the symmetry of the coupled model (module docs of
    /// `thaus_dynamics::coupled`): nothing depends on (x, y), so ∂A/∂x = ∂A/∂y = 0; the
    /// kinetics do not depend on the pose and the position increment of a step is
    /// R(ψ₀)·d(ν₀, τ), so ∂A/∂ψ is S·A on the position rows (S the 90° rotation, the
    /// identity columns excepted) and zero elsewhere. The six others (ν₀, τ) are central
    /// differences of the exact Jacobian (second derivatives of the RK4 map; step 1e-6,
    /// truncation error O(1e-12)): 12 evaluations of the Jacobians per stage instead of 18.
    fn covariance_cost_gradient(&self, controls: &[Input], e: &mut Evaluation) {
        let p = self.problem;
        let m = p.horizon;
        let embed = |q: Matrix3<f64>| {
            let mut out = Matrix6::zeros();
            out.fixed_view_mut::<3, 3>(0, 0).copy_from(&q);
            out
        };
        let mut lambda = embed(stage_q3(p, m));
        const H: f64 = 1e-6;
        let model = self.robot_model;
        for i in (1..=m).rev() {
            let covs = e.prop.covariances();
            let l = match p.mode {
                Propagation::OpenLoop => Matrix6::identity(),
                Propagation::PartiallyClosedLoop => pcl_factor(&covs[i], &self.v_inv),
            };
            let gamma = l.transpose() * lambda * l;
            let a = e.prop.state_jacobians()[i - 1];
            let sigma = &covs[i - 1];
            let d_a = gamma * a * sigma * 2.0;
            let x = e.prop.means()[i - 1];
            let u = controls[i - 1];
            let mut g_mu = Vector6::zeros();
            let mut g_tau = Vector3::zeros();
            // The mean at stage 0 is the current belief: its gradient is not needed.
            if i > 1 {
                // ∂A/∂ψ: rows 0 and 1 are S·A = (−A₁ⱼ, A₀ⱼ) on the columns j ≥ 2.
                g_mu[2] = (2..6)
                    .map(|j| -d_a[(0, j)] * a[(1, j)] + d_a[(1, j)] * a[(0, j)])
                    .sum();
                for k in 3..6 {
                    let mut xp = x;
                    let mut xm = x;
                    xp[k] += H;
                    xm[k] -= H;
                    let (_, ap, _) = model.step_with_jacobians(&xp, &u);
                    let (_, am, _) = model.step_with_jacobians(&xm, &u);
                    g_mu[k] = d_a.dot(&((ap - am) / (2.0 * H)));
                }
            }
            for k in 0..3 {
                let mut up = u;
                let mut um = u;
                up[k] += H;
                um[k] -= H;
                let (_, ap, _) = model.step_with_jacobians(&x, &up);
                let (_, am, _) = model.step_with_jacobians(&x, &um);
                g_tau[k] = d_a.dot(&((ap - am) / (2.0 * H)));
            }
            e.grad_cov_mu[i - 1] = g_mu;
            e.grad_cov_tau[i - 1] = g_tau;
            lambda = a.transpose() * gamma * a;
            if i > 1 {
                lambda += embed(stage_q3(p, i - 1));
            }
        }
    }
}

/// A collision body of a stage: a diver (its predicted belief) or a circular structure
/// (exact: a fixed centre and no covariance), with the combined radius of the robot and
/// the body.
pub(crate) struct Body<'a> {
    /// The body's mean position.
    pub centre: Vector2<f64>,
    /// The position block of the body's covariance as the chance constraints read it
    /// (zero for a structure).
    pub cov: Matrix2<f64>,
    /// R = the robot's radius + the body's.
    pub radius: f64,
    /// The diver's predicted state, for a diver.
    pub diver: Option<&'a DiverState>,
}

impl Body<'_> {
    /// The direction the robot is pushed in when its mean coincides with the body's: to
    /// the right of a diver's heading, +x (north) from a structure's centre (as
    /// `Obstacle::distance_and_direction`). Deterministic choices.
    fn push_direction(&self) -> Vector2<f64> {
        let Some(diver) = self.diver else {
            return Vector2::x();
        };
        let v = Vector2::new(diver[2], diver[3]);
        let heading = if v.norm() > 1e-6 {
            v[1].atan2(v[0])
        } else {
            0.0
        };
        let [ex, ey] = thaus_core::angle::right_of(heading);
        Vector2::new(ex, ey)
    }
}

/// g = √(rᵀΣ⁻¹r) − √κ and ∂g/∂r = Σ⁻¹r/√(rᵀΣ⁻¹r). Where r is (numerically) zero the
/// gradient is undefined; the robot is then pushed along the body's
/// [`push_direction`](Body::push_direction).
#[inline]
pub(crate) fn mahalanobis_margin(
    sc: &Matrix2<f64>,
    r: &Vector2<f64>,
    kappa: f64,
    body: &Body<'_>,
) -> (f64, Vector2<f64>) {
    let r = *r;
    let Some(inv) = sc.try_inverse() else {
        // No metric to measure the separation in: not a constraint that holds.
        return (f64::NAN, Vector2::zeros());
    };
    let q = (r.transpose() * inv * r)[0].max(0.0);
    let d = q.sqrt();
    if d > 1e-9 {
        (d - kappa.sqrt(), inv * r / d)
    } else {
        let e = body.push_direction();
        let n = (e.transpose() * inv * e)[0].sqrt();
        (-kappa.sqrt(), inv * e / n)
    }
}
