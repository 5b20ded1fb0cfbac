//! First-order optimality of the planning problem itself: exact gradients of the cost
//! and of every chance-constraint margin with respect to the controls (covariance
//! sensitivities included), and the certificate [`NlpKkt`] built from them.
//!
//! # Exact gradients (reverse mode)
//!
//! A function F of the plan — the cost J, or one margin — depends on the controls τ
//! through the means μ̂_i = f(μ̂_{i−1}, τ_{i−1}) and the covariances. F's dependence is
//! written as weights: direct partials ∂F/∂μ̂_i and ∂F/∂τ_i, and matrix weights on the
//! covariances it reads: the posterior Σ_i, the prediction
//! P_i = A_{i−1}Σ_{i−1}A_{i−1}ᵀ + W, or the open-loop chain
//! O_i = A_{i−1}O_{i−1}A_{i−1}ᵀ + W (O_0 = Σ_0) of the first
//! [`crate::Problem::open_loop_stages`] stages.
//!
//! One backward pass over the covariances (the adjoint of `eval.rs`, with these weights)
//! turns the weights into partials through each Jacobian A_k(μ̂_k, τ_k):
//!
//! * Γ_i = L_iᵀΛ_iL_i + W^P_i, with L_i = I − K_iC in PCL and I in OL;
//! * ∂F/∂A_{i−1} = 2Γ_iA_{i−1}Σ_{i−1} + 2Ω_iA_{i−1}O_{i−1};
//! * Λ_{i−1} = A_{i−1}ᵀΓ_iA_{i−1} + W^Σ_{i−1} and Ω_{i−1} = A_{i−1}ᵀΩ_iA_{i−1} + W^O_{i−1}.
//!
//! One backward pass over the means, p_k = ∂F/∂μ̂_k + A_kᵀp_{k+1} and
//! dF/dτ_k = ∂F/∂τ_k + B_kᵀp_{k+1}, gives the total gradient. ∂A_k/∂(μ̂_k, τ_k) comes
//! from the model's symmetry for ψ (∂A/∂x = ∂A/∂y = 0) and central differences of the
//! exact Jacobian for the others, computed once per plan ([`Sensitivity::prepare`]).
//!
//! The weights of a margin (eq. 28–29):
//! * linear, h = χ − z√(αᵀSα) − αᵀμ̂_i: ∂h/∂μ̂_i = −α, ∂h/∂S = −z ααᵀ/(2√(αᵀSα));
//! * collision with a body (a diver, or a circular structure: crate docs, "Static
//!   structures"), g = √(rᵀS_C⁻¹r) − √κ(R, S_C), S_C = S_pp + Σ_B,pp, r = p̂_i − p̂_B,i,
//!   with the diver's predicted Σ_D,pp and p̂_D,i, or a structure's Σ_B,pp = 0 and fixed
//!   centre, and the body's combined radius R:
//!   ∂g/∂p̂_i = S_C⁻¹r/√(rᵀS_C⁻¹r), ∂g/∂S_C = −S_C⁻¹rrᵀS_C⁻¹/(2√(rᵀS_C⁻¹r)) −
//!   ∂κ/∂S_C/(2√κ), the κ derivative by central differences of the κ evaluation (table
//!   or small-object formula) in the three entries of S_C;
//! * a polygon's face k, h = n_kᵀp̂_i − c_k − R_robot − z√(n_kᵀS_pp n_k), the face held
//!   fixed: the linear margin's weights with α = (n_k, 0): ∂h/∂p̂_i = n_k,
//!   ∂h/∂S = −z ααᵀ/(2√(αᵀSα)).
//!
//! S is the chance covariance of the stage (`eval::chance_covariance`).
//!
//! # The certificate
//!
//! The planner's problem is the user's with every chance constraint asked to hold with a
//! margin of [`BACKOFF`] (module docs of `eval.rs`): min J(τ) subject to
//! c_j(τ) = margin_j(τ) − BACKOFF ≥ 0 and |τ| ≤ τ_max. At a plan τ, with the near-active
//! set 𝒜 (the constraints with c_j ≤ [`NEAR_ACTIVE`], the inputs within [`NEAR_LIMIT`]
//! of their limits), the
//! multipliers are the nonnegative least-squares estimate
//! λ = argmin_{λ ≥ 0} ‖∇J − Σ_{j∈𝒜} λ_j∇c_j‖ (Lawson–Hanson), and
//!
//! * stationarity = ‖∇J − Σλ_j∇c_j‖_∞ / max(1, ‖∇J‖_∞);
//! * feasibility = the largest violation of the user's constraints, max(0, −margin_j)
//!   (metres, or Mahalanobis distance);
//! * complementarity = max_j λ_j|c_j| / max(1, |J|), the input limits' gaps included;
//!
//! and `residual` is the largest of the three. Dual feasibility holds by construction.
//! The constraints are every wall, every collision row (divers and structures) and, for a
//! polygon, the face of each stage that the plan was evaluated with: the certificate is
//! that of the problem with those faces fixed.

use nalgebra::{Matrix2, Matrix6, Vector2, Vector3, Vector6};
use thaus_dynamics::coupled::Input;
use thaus_estimation::{Model, Propagation};

use crate::ChanceCovariance;
use crate::eval::{BACKOFF, Evaluation, Evaluator, heading_error, pos_block6, stage_q};

/// A constraint whose backed-off margin c_j is at most this (metres, or Mahalanobis
/// distance) joins the multiplier estimate.
pub(crate) const NEAR_ACTIVE: f64 = 1e-2;

/// An input within this fraction of its limit joins the multiplier estimate (an
/// interior-point subproblem leaves the controls just inside their limits; the gap
/// enters the complementarity).
const NEAR_LIMIT: f64 = 1e-4;

/// The step of the central differences of the exact Jacobians (as in `eval.rs`).
const H: f64 = 1e-6;

/// First-order optimality of the planning problem at a plan (module docs of
/// `certificate.rs`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NlpKkt {
    /// The largest of the three measures below.
    pub residual: f64,
    /// ‖∇J − Σλ_j∇c_j‖_∞ / max(1, ‖∇J‖_∞) with the least-squares multipliers.
    pub stationarity: f64,
    /// The largest violation of a chance constraint of the user's problem.
    pub feasibility: f64,
    /// max_j λ_j|c_j| / max(1, |J|).
    pub complementarity: f64,
    /// For an `Infeasible` step: how far the end point of the feasibility phase
    /// ([`crate::ScpSettings::feasibility_phase`]) is from a stationary point of its
    /// violation, ‖∇V − Σθ_j∇margin_j‖_∞ / ‖∇V‖_∞ over the constraints at their bound
    /// and the input limits (θ ≥ 0, least squares), with V the weighted ℓ₁ violation the
    /// feasibility phase minimises (a collision's counts 10×, as in the merit); 0 means
    /// that no first-order change of the controls reduces the violation, which is the
    /// evidence of an `Infeasible` verdict. NaN otherwise.
    pub violation_stationarity: f64,
    /// Constraints and input limits in the multiplier estimate.
    pub active: usize,
    /// Of these, the ones with a positive multiplier.
    pub binding: usize,
}

impl NlpKkt {
    /// No certificate (nothing was evaluated): every measure NaN.
    pub fn unknown() -> Self {
        Self {
            residual: f64::NAN,
            stationarity: f64::NAN,
            feasibility: f64::NAN,
            complementarity: f64::NAN,
            violation_stationarity: f64::NAN,
            active: 0,
            binding: 0,
        }
    }
}

/// Which covariance a chance constraint of stage i reads.
#[derive(Clone, Copy)]
enum Read {
    Posterior,
    Predicted,
    OpenLoop,
}

fn chance_read(ev: &Evaluator<'_>, i: usize) -> Read {
    let p = ev.problem;
    if i <= p.open_loop_stages {
        Read::OpenLoop
    } else if p.chance_covariance == ChanceCovariance::Predicted {
        Read::Predicted
    } else {
        Read::Posterior
    }
}

fn embed2(q: &Matrix2<f64>) -> Matrix6<f64> {
    let mut out = Matrix6::zeros();
    out.fixed_view_mut::<2, 2>(0, 0).copy_from(q);
    out
}

/// The per-stage control gradients `g` as one vector of 3m, stage-major.
fn flatten(g: &[Vector3<f64>], out: &mut [f64]) {
    for (k, v) in g.iter().enumerate() {
        out[3 * k..3 * k + 3].copy_from_slice(v.as_slice());
    }
}

/// ⟨A, B⟩ = Σ A_ij B_ij.
fn inner(a: &Matrix6<f64>, b: &Matrix6<f64>) -> f64 {
    a.component_mul(b).sum()
}

/// The storage of the reverse passes and of the certificate, allocated once per
/// planner.
pub(crate) struct Sensitivity {
    m: usize,
    /// ∂A_k/∂(ψ, u, v, r, τ_0, τ_1, τ_2) at the plan, k = 0..m−1.
    da: Vec<[Matrix6<f64>; 7]>,
    /// The open-loop chain O_0..O_m.
    ol: Vec<Matrix6<f64>>,
    /// The PCL factors L_i = I − K_iC (I in OL), i = 0..m (0 unused).
    l_fac: Vec<Matrix6<f64>>,
    /// The last stage with a weight (the passes start there), and whether any weight
    /// is on the open-loop chain.
    top: usize,
    any_ol: bool,
    c_mu: Vec<Vector6<f64>>,
    c_tau: Vec<Vector3<f64>>,
    w_post: Vec<Matrix6<f64>>,
    w_pred: Vec<Matrix6<f64>>,
    w_ol: Vec<Matrix6<f64>>,
    /// The partials through A_k of the covariance part of F (the linear terms the SCP's
    /// subproblem takes), k = 0..m−1 (`mu[0]` unused: μ̂_0 is fixed).
    pub partial_mu: Vec<Vector6<f64>>,
    pub partial_tau: Vec<Vector3<f64>>,
    /// dF/dτ_k, the total gradient.
    pub grad: Vec<Vector3<f64>>,
    nnls: Nnls,
    /// The backed-off margins c_j of the columns of `nnls` (a limit's is 0).
    col_value: Vec<f64>,
    /// What each constraint column is: (collision row?, stage i, index l or row k).
    col_what: Vec<(bool, usize, usize)>,
    /// Constraint columns of the last certificate (the first columns of `nnls`).
    constraint_cols: usize,
    /// Per control component: 0, or the sign of its limit's column (−1 at τ_max, +1 at
    /// −τ_max) for one within [`NEAR_LIMIT`] of it.
    limit_sign: Vec<f64>,
}

impl Sensitivity {
    pub fn new(m: usize, constraints: usize) -> Self {
        let n = 3 * m;
        Self {
            m,
            da: vec![[Matrix6::zeros(); 7]; m],
            ol: vec![Matrix6::zeros(); m + 1],
            l_fac: vec![Matrix6::identity(); m + 1],
            top: m,
            any_ol: true,
            c_mu: vec![Vector6::zeros(); m + 1],
            c_tau: vec![Vector3::zeros(); m],
            w_post: vec![Matrix6::zeros(); m + 1],
            w_pred: vec![Matrix6::zeros(); m + 1],
            w_ol: vec![Matrix6::zeros(); m + 1],
            partial_mu: vec![Vector6::zeros(); m],
            partial_tau: vec![Vector3::zeros(); m],
            grad: vec![Vector3::zeros(); m],
            nnls: Nnls::new(n, constraints.max(1)),
            col_value: vec![0.0; constraints.max(1)],
            col_what: vec![(false, 0, 0); constraints],
            constraint_cols: 0,
            limit_sign: vec![0.0; n],
        }
    }

    /// The second-derivative data of the plan `controls` that `e` evaluates.
    pub fn prepare(&mut self, ev: &Evaluator<'_>, controls: &[Input], e: &Evaluation) {
        let model = ev.robot_model;
        let means = e.prop.means();
        let ajac = e.prop.state_jacobians();
        for k in 0..self.m {
            let a = &ajac[k];
            let d = &mut self.da[k];
            let mut psi = Matrix6::zeros();
            for j in 2..6 {
                psi[(0, j)] = -a[(1, j)];
                psi[(1, j)] = a[(0, j)];
            }
            d[0] = psi;
            let (x, u) = (means[k], controls[k]);
            for s in 3..6 {
                let (mut xp, mut xm) = (x, x);
                xp[s] += H;
                xm[s] -= H;
                let (_, ap, _) = model.step_with_jacobians(&xp, &u);
                let (_, am, _) = model.step_with_jacobians(&xm, &u);
                d[s - 2] = (ap - am) / (2.0 * H);
            }
            for c in 0..3 {
                let (mut up, mut um) = (u, u);
                up[c] += H;
                um[c] -= H;
                let (_, ap, _) = model.step_with_jacobians(&x, &up);
                let (_, am, _) = model.step_with_jacobians(&x, &um);
                d[4 + c] = (ap - am) / (2.0 * H);
            }
        }
        let w = ev.robot_model.process_cov();
        let covs = e.prop.covariances();
        self.ol[0] = covs[0];
        for i in 1..=self.m {
            self.ol[i] = ajac[i - 1] * self.ol[i - 1] * ajac[i - 1].transpose() + w;
            self.l_fac[i] = match ev.problem.mode {
                Propagation::OpenLoop => Matrix6::identity(),
                Propagation::PartiallyClosedLoop => crate::eval::pcl_factor(&covs[i], &ev.v_inv),
            };
        }
    }

    /// Zeroes the weights (those up to the last stage that has one).
    pub fn clear(&mut self) {
        let top = self.top;
        self.c_mu[..=top]
            .iter_mut()
            .for_each(|v| *v = Vector6::zeros());
        self.c_tau[..top]
            .iter_mut()
            .for_each(|v| *v = Vector3::zeros());
        for w in [&mut self.w_post, &mut self.w_pred, &mut self.w_ol] {
            w[..=top].iter_mut().for_each(|v| *v = Matrix6::zeros());
        }
        self.top = 0;
        self.any_ol = false;
    }

    /// The chance covariance of stage i.
    fn chance_cov(&self, ev: &Evaluator<'_>, e: &Evaluation, i: usize) -> Matrix6<f64> {
        let covs = e.prop.covariances();
        match chance_read(ev, i) {
            Read::OpenLoop => self.ol[i],
            Read::Predicted => {
                let a = &e.prop.state_jacobians()[i - 1];
                a * covs[i - 1] * a.transpose() + ev.robot_model.process_cov()
            }
            Read::Posterior => covs[i],
        }
    }

    fn add_cov_weight(&mut self, ev: &Evaluator<'_>, i: usize, w: &Matrix6<f64>) {
        self.top = self.top.max(i);
        match chance_read(ev, i) {
            Read::OpenLoop => {
                self.any_ol = true;
                self.w_ol[i] += w;
            }
            Read::Predicted => self.w_pred[i] += w,
            Read::Posterior => self.w_post[i] += w,
        }
    }

    /// Adds `scale`·J: the exact cost (mean part, controls and tr(Q_iΣ_pp,i)).
    pub fn add_cost(&mut self, ev: &Evaluator<'_>, controls: &[Input], e: &Evaluation, scale: f64) {
        let p = ev.problem;
        let means = e.prop.means();
        self.top = self.m;
        for (i, mean) in means.iter().enumerate().skip(1) {
            let q = stage_q(p, i);
            let err = mean.fixed_rows::<2>(0) - ev.prediction.goals[i];
            let g = 2.0 * q * err * scale;
            self.c_mu[i][0] += g[0];
            self.c_mu[i][1] += g[1];
            self.w_post[i] += embed2(&q) * scale;
            let w = p.cost.q_heading;
            if w > 0.0 {
                self.c_mu[i][2] += 2.0 * w * heading_error(mean, ev.prediction, i) * scale;
                self.w_post[i][(2, 2)] += w * scale;
            }
        }
        for (c, u) in self.c_tau.iter_mut().zip(controls) {
            *c += 2.0 * p.cost.r * u * scale;
        }
    }

    /// Adds `scale`·(the linear margin l of stage i); with `means` false only its
    /// covariance part.
    pub fn add_linear(
        &mut self,
        ev: &Evaluator<'_>,
        e: &Evaluation,
        i: usize,
        l: usize,
        scale: f64,
        means: bool,
    ) {
        let h = &ev.problem.linear[l];
        self.top = self.top.max(i);
        if means {
            self.c_mu[i] -= h.alpha * scale;
        }
        self.add_tightening(ev, e, i, &h.alpha, scale);
    }

    /// Adds `scale`·(the weight of the tightening −z√(αᵀSα) of stage i on its chance
    /// covariance S): −z ααᵀ/(2√(αᵀSα)).
    fn add_tightening(
        &mut self,
        ev: &Evaluator<'_>,
        e: &Evaluation,
        i: usize,
        alpha: &Vector6<f64>,
        scale: f64,
    ) {
        let s = self.chance_cov(ev, e, i);
        let var = (alpha.transpose() * s * alpha)[0];
        if var > 0.0 {
            let w = alpha * alpha.transpose() * (-ev.z_beta / (2.0 * var.sqrt()) * scale);
            self.add_cov_weight(ev, i, &w);
        }
    }

    /// Adds `scale`·(the margin of collision row k of stage i: diver k, or the structure
    /// `obstacles[k − D]`); with `means` false only its covariance part.
    pub fn add_collision(
        &mut self,
        ev: &Evaluator<'_>,
        e: &Evaluation,
        i: usize,
        k: usize,
        scale: f64,
        means: bool,
    ) {
        let row = (i - 1) * ev.problem.collision_rows() + k;
        self.top = self.top.max(i);
        if means {
            let g = e.col_grad[row] * scale;
            self.c_mu[i][0] += g[0];
            self.c_mu[i][1] += g[1];
        }
        let Some(body) = ev.body(i, k) else {
            // A polygon's face, n_kᵀp̂ − c_k − R − z√(n_kᵀS_pp n_k), the face held fixed.
            let n = ev.face(e, i, k - ev.problem.divers.len()).normal;
            let alpha = Vector6::new(n.x, n.y, 0.0, 0.0, 0.0, 0.0);
            self.add_tightening(ev, e, i, &alpha, scale);
            return;
        };
        let s = self.chance_cov(ev, e, i);
        let sc = pos_block6(&s) + body.cov;
        let r: Vector2<f64> = e.prop.means()[i].fixed_rows::<2>(0) - body.centre;
        let Some(inv) = sc.try_inverse() else {
            return;
        };
        let y = inv * r;
        let q = r.dot(&y);
        let kappa = e.kappa[row];
        if q <= 1e-18 || kappa.is_nan() || kappa <= 0.0 || !kappa.is_finite() {
            return;
        }
        let mut w = -(y * y.transpose()) / (2.0 * q.sqrt());
        // ∂κ/∂S_C by central differences in (S_11, S_12 = S_21, S_22).
        let hstep = 1e-6 * sc[(0, 0)].max(sc[(1, 1)]);
        let kap = |ds: Matrix2<f64>| ev.kappa.kappa(body.radius, &(sc + ds)).0;
        let e11 = Matrix2::new(hstep, 0.0, 0.0, 0.0);
        let e12 = Matrix2::new(0.0, hstep, hstep, 0.0);
        let e22 = Matrix2::new(0.0, 0.0, 0.0, hstep);
        let d11 = (kap(e11) - kap(-e11)) / (2.0 * hstep);
        let d12 = (kap(e12) - kap(-e12)) / (2.0 * hstep);
        let d22 = (kap(e22) - kap(-e22)) / (2.0 * hstep);
        let dk = Matrix2::new(d11, 0.5 * d12, 0.5 * d12, d22);
        if dk.iter().all(|v| v.is_finite()) {
            w -= dk / (2.0 * kappa.sqrt());
        }
        self.add_cov_weight(ev, i, &embed2(&(w * scale)));
    }

    /// The reverse passes: `partial_*` (the covariance part through each A_k) and
    /// `grad` (the total gradient) of the function whose weights were added.
    pub fn reverse(&mut self, e: &Evaluation) {
        let (m, top) = (self.m, self.top);
        let covs = e.prop.covariances();
        let ajac = e.prop.state_jacobians();
        let bjac = e.prop.input_jacobians();
        // Nothing after the last weighted stage depends on the controls from there on.
        for k in top..m {
            self.partial_mu[k] = Vector6::zeros();
            self.partial_tau[k] = Vector3::zeros();
            self.grad[k] = self.c_tau[k];
        }
        let mut lambda = self.w_post[top];
        let mut omega = self.w_ol[top];
        for i in (1..=top).rev() {
            let l = &self.l_fac[i];
            let gamma = l.transpose() * lambda * l + self.w_pred[i];
            let a = &ajac[i - 1];
            let mut d_a = gamma * a * covs[i - 1] * 2.0;
            if self.any_ol {
                d_a += omega * a * self.ol[i - 1] * 2.0;
            }
            let da = &self.da[i - 1];
            let mut mu = Vector6::zeros();
            if i > 1 {
                for s in 0..4 {
                    mu[2 + s] = inner(&d_a, &da[s]);
                }
            }
            self.partial_mu[i - 1] = mu;
            self.partial_tau[i - 1] = Vector3::new(
                inner(&d_a, &da[4]),
                inner(&d_a, &da[5]),
                inner(&d_a, &da[6]),
            );
            lambda = a.transpose() * gamma * a + self.w_post[i - 1];
            if self.any_ol {
                omega = a.transpose() * omega * a + self.w_ol[i - 1];
            }
        }
        let mut p = self.c_mu[top];
        for k in (0..top).rev() {
            self.grad[k] = self.c_tau[k] + self.partial_tau[k] + bjac[k].transpose() * p;
            if k > 0 {
                p = self.c_mu[k] + self.partial_mu[k] + ajac[k].transpose() * p;
            }
        }
    }

    /// Writes into `e.grad_cov_*` the partials through each A_k of tr(QΣ) − Σ_j λ_j·(the
    /// covariance part of margin_j), with the multipliers of the last [`certify`] at the
    /// same plan: the linear terms that make the subproblem's first-order conditions
    /// those of the planning problem (the constraint rows carry only the margins'
    /// dependence on the stage's own mean).
    ///
    /// [`certify`]: Self::certify
    pub fn corrected_gradient(
        &mut self,
        ev: &Evaluator<'_>,
        controls: &[Input],
        e: &mut Evaluation,
    ) {
        self.clear();
        self.add_cost(ev, controls, e, 1.0);
        for j in 0..self.constraint_cols {
            let lambda = self.nnls.solution()[j];
            if lambda > 0.0 {
                let (collision, i, k) = self.col_what[j];
                if collision {
                    self.add_collision(ev, e, i, k, -lambda, false);
                } else {
                    self.add_linear(ev, e, i, k, -lambda, false);
                }
            }
        }
        self.reverse(e);
        e.grad_cov_mu.copy_from_slice(&self.partial_mu);
        e.grad_cov_tau.copy_from_slice(&self.partial_tau);
        e.gradient_valid = true;
    }

    /// [`NlpKkt::violation_stationarity`] of the plan `controls` that `e` evaluates (after
    /// [`Sensitivity::prepare`] at it). Overwrites the multiplier estimate.
    fn violation_stationarity(
        &mut self,
        ev: &Evaluator<'_>,
        controls: &[Input],
        e: &Evaluation,
    ) -> f64 {
        use crate::eval::COLLISION_PRIORITY;
        let p = ev.problem;
        let (m, nl, nd) = (self.m, p.linear.len(), p.collision_rows());
        // ∇V = −Σ_{violated} w_j ∇margin_j; the linear constraints of a stage count once
        // (their largest violation, as the merit does).
        self.clear();
        for i in 1..=m {
            let worst = (0..nl)
                .filter(|&l| e.lin_margin[(i - 1) * nl + l] < 0.0)
                .min_by(|&a, &b| {
                    e.lin_margin[(i - 1) * nl + a].total_cmp(&e.lin_margin[(i - 1) * nl + b])
                });
            if let Some(l) = worst {
                self.add_linear(ev, e, i, l, -1.0, true);
            }
            for d in 0..nd {
                if e.col_margin[(i - 1) * nd + d] < 0.0 {
                    self.add_collision(ev, e, i, d, -COLLISION_PRIORITY, true);
                }
            }
        }
        self.reverse(e);
        let n = 3 * m;
        flatten(&self.grad, self.nnls.target_mut());
        let norm = self
            .nnls
            .target()
            .iter()
            .fold(0.0f64, |a, v| a.max(v.abs()));
        if norm == 0.0 {
            return 0.0;
        }
        // The constraints at their bound: satisfied, within NEAR_ACTIVE of 0.
        let mut cols = 0;
        for i in 1..=m {
            for l in 0..nl {
                let c = e.lin_margin[(i - 1) * nl + l];
                if (0.0..=NEAR_ACTIVE).contains(&c) {
                    self.gradient_column(ev, e, (false, i, l), cols);
                    cols += 1;
                }
            }
            for d in 0..nd {
                let c = e.col_margin[(i - 1) * nd + d];
                if (0.0..=NEAR_ACTIVE).contains(&c) {
                    self.gradient_column(ev, e, (true, i, d), cols);
                    cols += 1;
                }
            }
        }
        debug_assert!(cols <= self.col_value.len() && n > 0);
        self.constraint_cols = 0;
        self.limited_residual(ev, controls, cols).0 / norm
    }

    /// Column `col` of `nnls`: the exact gradient of the margin `what` = (collision row?,
    /// stage i, index l or row k).
    fn gradient_column(
        &mut self,
        ev: &Evaluator<'_>,
        e: &Evaluation,
        what: (bool, usize, usize),
        col: usize,
    ) {
        let (collision, i, k) = what;
        self.clear();
        if collision {
            self.add_collision(ev, e, i, k, 1.0, true);
        } else {
            self.add_linear(ev, e, i, k, 1.0, true);
        }
        self.reverse(e);
        flatten(&self.grad, self.nnls.column_mut(col));
    }

    /// The residual ‖b − Aλ‖_∞ of the first `cols` columns of `nnls` with the input
    /// limits: the rows of inputs within [`NEAR_LIMIT`] of a limit are left out of the
    /// least squares, and their residual is its part of the wrong sign (the limit's
    /// multiplier ν ≥ 0 takes the rest: at τ = τ_max, b − Aλ + ν = 0 needs b − Aλ ≤ 0).
    /// This λ is not the least-squares optimum over the constraints and the limits
    /// together, so the residual is an upper bound of that optimum's: never smaller than
    /// the exact measure. Returns (residual, the largest ν·gap, (limits near, limits
    /// with ν > 0)).
    fn limited_residual(
        &mut self,
        ev: &Evaluator<'_>,
        controls: &[Input],
        cols: usize,
    ) -> (f64, f64, (usize, usize)) {
        let tau_max = ev.problem.model.tau_max();
        let mut near = 0;
        for (k, u) in controls.iter().enumerate() {
            for c in 0..3 {
                let limit = tau_max[c] * (1.0 - NEAR_LIMIT);
                // τ ≤ τ_max has ∇(τ_max − τ) = −e; τ ≥ −τ_max has +e.
                self.limit_sign[3 * k + c] = if u[c] >= limit {
                    -1.0
                } else if u[c] <= -limit {
                    1.0
                } else {
                    0.0
                };
                if self.limit_sign[3 * k + c] != 0.0 {
                    near += 1;
                }
            }
        }
        self.nnls.set_mask(&self.limit_sign);
        self.nnls.solve(cols);
        let (mut res, mut gap, mut binding) = (0.0f64, 0.0f64, 0);
        for (k, u) in controls.iter().enumerate() {
            for c in 0..3 {
                let i = 3 * k + c;
                let r = self.nnls.r[i];
                let sign = self.limit_sign[i];
                if sign == 0.0 {
                    res = res.max(r.abs());
                } else {
                    res = res.max((-sign * r).max(0.0));
                    let nu = (sign * r).max(0.0);
                    if nu > 0.0 {
                        binding += 1;
                    }
                    gap = gap.max(nu * (tau_max[c] - u[c].abs()));
                }
            }
        }
        (res, gap, (near, binding))
    }

    /// The certificate of the plan `controls` that `e` evaluates; with `with_violation`,
    /// for a plan that violates a constraint, its [`NlpKkt::violation_stationarity`] too
    /// (which replaces the multiplier estimate [`Self::corrected_gradient`] reads).
    pub fn certify(
        &mut self,
        ev: &Evaluator<'_>,
        controls: &[Input],
        e: &Evaluation,
        with_violation: bool,
    ) -> NlpKkt {
        if !e.cost.is_finite() {
            return NlpKkt {
                feasibility: e.max_violation,
                ..NlpKkt::unknown()
            };
        }
        self.prepare(ev, controls, e);
        let p = ev.problem;
        let (m, nl, nd) = (self.m, p.linear.len(), p.collision_rows());
        self.clear();
        self.add_cost(ev, controls, e, 1.0);
        self.reverse(e);
        flatten(&self.grad, self.nnls.target_mut());
        let grad_norm = self
            .nnls
            .target()
            .iter()
            .fold(0.0f64, |a, v| a.max(v.abs()));
        let mut cols = 0;
        for i in 1..=m {
            for l in 0..nl {
                let c = e.lin_margin[(i - 1) * nl + l] - BACKOFF;
                if c <= NEAR_ACTIVE && c.is_finite() {
                    self.gradient_column(ev, e, (false, i, l), cols);
                    self.col_value[cols] = c;
                    self.col_what[cols] = (false, i, l);
                    cols += 1;
                }
            }
            for d in 0..nd {
                let c = e.col_margin[(i - 1) * nd + d] - BACKOFF;
                if c <= NEAR_ACTIVE && c.is_finite() {
                    self.gradient_column(ev, e, (true, i, d), cols);
                    self.col_value[cols] = c;
                    self.col_what[cols] = (true, i, d);
                    cols += 1;
                }
            }
        }
        self.constraint_cols = cols;
        let (residual, limit_gap, limits) = self.limited_residual(ev, controls, cols);
        let lambda = self.nnls.solution();
        let complementarity = (0..cols)
            .map(|j| lambda[j] * self.col_value[j].abs())
            .fold(limit_gap, f64::max)
            / e.cost.abs().max(1.0);
        let stationarity = residual / grad_norm.max(1.0);
        let feasibility = e.max_violation;
        let binding = lambda[..cols].iter().filter(|&&l| l > 0.0).count() + limits.1;
        let violation_stationarity = if feasibility > 0.0 && with_violation {
            self.violation_stationarity(ev, controls, e)
        } else {
            f64::NAN
        };
        NlpKkt {
            residual: stationarity.max(feasibility).max(complementarity),
            stationarity,
            feasibility,
            complementarity,
            violation_stationarity,
            active: cols + limits.0,
            binding,
        }
    }
}

/// Nonnegative least squares, min_{x ≥ 0} ‖Ax − b‖, by the active-set method of Lawson
/// and Hanson (1974, ch. 23), on the normal equations of the passive set. Written here
/// because nalgebra has no NNLS and the planner allocates nothing per step: every buffer
/// is sized at construction (rows × columns at most).
struct Nnls {
    rows: usize,
    /// Column-major A, `max_cols` columns of `rows`.
    a: Vec<f64>,
    b: Vec<f64>,
    x: Vec<f64>,
    z: Vec<f64>,
    w: Vec<f64>,
    passive: Vec<bool>,
    /// The passive columns' indices, and the Gram matrix and right-hand side on them.
    idx: Vec<usize>,
    gram: Vec<f64>,
    rhs: Vec<f64>,
    r: Vec<f64>,
    /// Row weights of the least squares: 1, or 0 for a row left out.
    mask: Vec<f64>,
}

impl Nnls {
    fn new(rows: usize, max_cols: usize) -> Self {
        Self {
            rows,
            a: vec![0.0; rows * max_cols],
            b: vec![0.0; rows],
            x: vec![0.0; max_cols],
            z: vec![0.0; max_cols],
            w: vec![0.0; max_cols],
            passive: vec![false; max_cols],
            idx: Vec::with_capacity(max_cols),
            gram: vec![0.0; rows.min(max_cols).max(1) * rows.min(max_cols).max(1)],
            rhs: vec![0.0; max_cols],
            r: vec![0.0; rows],
            mask: vec![1.0; rows],
        }
    }

    /// Leaves out of the least squares the rows where `skip` is nonzero.
    fn set_mask(&mut self, skip: &[f64]) {
        for (m, s) in self.mask.iter_mut().zip(skip) {
            *m = if *s == 0.0 { 1.0 } else { 0.0 };
        }
    }

    fn target_mut(&mut self) -> &mut [f64] {
        &mut self.b
    }

    fn target(&self) -> &[f64] {
        &self.b
    }

    fn column_mut(&mut self, j: usize) -> &mut [f64] {
        &mut self.a[j * self.rows..(j + 1) * self.rows]
    }

    fn column(&self, j: usize) -> &[f64] {
        &self.a[j * self.rows..(j + 1) * self.rows]
    }

    fn solution(&self) -> &[f64] {
        &self.x
    }

    /// r = b − A x over the first `n` columns.
    fn residual_into(&mut self, n: usize) {
        self.r.copy_from_slice(&self.b);
        for j in 0..n {
            let xj = self.x[j];
            if xj != 0.0 {
                let col = &self.a[j * self.rows..(j + 1) * self.rows];
                for (ri, aij) in self.r.iter_mut().zip(col) {
                    *ri -= aij * xj;
                }
            }
        }
    }

    /// The least-squares solution on the passive columns, into `z` (0 elsewhere);
    /// false if their Gram matrix is not numerically positive definite.
    fn passive_solve(&mut self, n: usize) -> bool {
        self.idx.clear();
        self.idx.extend((0..n).filter(|&j| self.passive[j]));
        let k = self.idx.len();
        if k > self.rows {
            return false;
        }
        for (p, &jp) in self.idx.iter().enumerate() {
            let cp = &self.a[jp * self.rows..(jp + 1) * self.rows];
            for (q, &jq) in self.idx.iter().enumerate().take(p + 1) {
                let cq = &self.a[jq * self.rows..(jq + 1) * self.rows];
                let g: f64 = (0..self.rows).map(|i| cp[i] * cq[i] * self.mask[i]).sum();
                self.gram[p * k + q] = g;
                self.gram[q * k + p] = g;
            }
            self.rhs[p] = (0..self.rows)
                .map(|i| cp[i] * self.b[i] * self.mask[i])
                .sum();
        }
        // Cholesky in place (lower triangle), with a relative floor on the pivots.
        let scale = (0..k).map(|p| self.gram[p * k + p]).fold(0.0f64, f64::max);
        for p in 0..k {
            let mut d = self.gram[p * k + p];
            for s in 0..p {
                d -= self.gram[p * k + s] * self.gram[p * k + s];
            }
            if d.is_nan() || d <= 1e-13 * scale {
                return false;
            }
            let d = d.sqrt();
            self.gram[p * k + p] = d;
            for q in p + 1..k {
                let mut v = self.gram[q * k + p];
                for s in 0..p {
                    v -= self.gram[q * k + s] * self.gram[p * k + s];
                }
                self.gram[q * k + p] = v / d;
            }
        }
        for p in 0..k {
            let mut v = self.rhs[p];
            for s in 0..p {
                v -= self.gram[p * k + s] * self.rhs[s];
            }
            self.rhs[p] = v / self.gram[p * k + p];
        }
        for p in (0..k).rev() {
            let mut v = self.rhs[p];
            for s in p + 1..k {
                v -= self.gram[s * k + p] * self.rhs[s];
            }
            self.rhs[p] = v / self.gram[p * k + p];
        }
        self.z[..n].iter_mut().for_each(|v| *v = 0.0);
        for (p, &j) in self.idx.iter().enumerate() {
            self.z[j] = self.rhs[p];
        }
        true
    }

    /// Solves over the first `n` columns; returns ‖b − Ax‖_∞.
    fn solve(&mut self, n: usize) -> f64 {
        self.x[..n].iter_mut().for_each(|v| *v = 0.0);
        self.passive[..n].iter_mut().for_each(|p| *p = false);
        let bnorm = (0..self.rows).fold(0.0f64, |a, i| a.max((self.b[i] * self.mask[i]).abs()));
        let tol = 1e-12 * bnorm.max(1.0);
        // Lawson–Hanson terminates in finitely many steps; the cap guards against cycling
        // in floating point.
        for _ in 0..3 * n + 10 {
            self.residual_into(n);
            let mut best = None;
            for j in 0..n {
                if self.passive[j] {
                    continue;
                }
                let col = self.column(j);
                let wj: f64 = (0..self.rows)
                    .map(|i| col[i] * self.r[i] * self.mask[i])
                    .sum();
                self.w[j] = wj;
                if wj > tol && best.is_none_or(|(_, bw)| wj > bw) {
                    best = Some((j, wj));
                }
            }
            let Some((j, _)) = best else {
                break;
            };
            self.passive[j] = true;
            let mut inner_ok = true;
            for _ in 0..n + 1 {
                if !self.passive_solve(n) {
                    // A column dependent on the passive ones: leave it out.
                    self.passive[j] = false;
                    inner_ok = false;
                    break;
                }
                if (0..n).all(|i| !self.passive[i] || self.z[i] > 0.0) {
                    break;
                }
                let mut alpha = f64::INFINITY;
                for i in 0..n {
                    if self.passive[i] && self.z[i] <= 0.0 {
                        let d = self.x[i] - self.z[i];
                        if d > 0.0 {
                            alpha = alpha.min(self.x[i] / d);
                        }
                    }
                }
                if !alpha.is_finite() {
                    alpha = 0.0;
                }
                for i in 0..n {
                    if self.passive[i] {
                        self.x[i] += alpha * (self.z[i] - self.x[i]);
                        if self.x[i] <= 1e-15 {
                            self.x[i] = 0.0;
                            self.passive[i] = false;
                        }
                    }
                }
            }
            if !inner_ok {
                // Stop adding columns once the passive set cannot grow.
                break;
            }
            for i in 0..n {
                if self.passive[i] {
                    self.x[i] = self.z[i];
                }
            }
        }
        self.residual_into(n);
        self.r.iter().fold(0.0f64, |a, v| a.max(v.abs()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute force: the best of the least-squares solutions on every subset with a
    /// nonnegative solution.
    fn brute(a: &[Vec<f64>], b: &[f64]) -> f64 {
        let n = a.len();
        let rows = b.len();
        let mut best = f64::INFINITY;
        for mask in 0u32..(1 << n) {
            let cols: Vec<usize> = (0..n).filter(|j| mask & (1 << j) != 0).collect();
            let k = cols.len();
            let g = nalgebra::DMatrix::from_fn(k, k, |p, q| {
                (0..rows)
                    .map(|i| a[cols[p]][i] * a[cols[q]][i])
                    .sum::<f64>()
            });
            let rhs = nalgebra::DVector::from_fn(k, |p, _| {
                (0..rows).map(|i| a[cols[p]][i] * b[i]).sum::<f64>()
            });
            let Some(ch) = g.cholesky() else { continue };
            let x = ch.solve(&rhs);
            if x.iter().any(|v| *v < 0.0) {
                continue;
            }
            let r: f64 = (0..rows)
                .map(|i| {
                    let fit: f64 = cols.iter().zip(x.iter()).map(|(&j, xj)| a[j][i] * xj).sum();
                    (b[i] - fit).powi(2)
                })
                .sum();
            best = best.min(r);
        }
        best
    }

    #[test]
    fn nnls_finds_the_nonnegative_least_squares_optimum() {
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        for trial in 0..200 {
            let rows = 3 + trial % 5;
            let n = 1 + trial % 6;
            let a: Vec<Vec<f64>> = (0..n).map(|_| (0..rows).map(|_| rnd()).collect()).collect();
            let b: Vec<f64> = (0..rows).map(|_| rnd()).collect();
            let mut s = Nnls::new(rows, n);
            s.target_mut().copy_from_slice(&b);
            for (j, c) in a.iter().enumerate() {
                s.column_mut(j).copy_from_slice(c);
            }
            s.solve(n);
            assert!(s.solution()[..n].iter().all(|v| *v >= 0.0));
            s.residual_into(n);
            let got: f64 = s.r.iter().map(|v| v * v).sum();
            let want = brute(&a, &b);
            assert!(
                got <= want * (1.0 + 1e-9) + 1e-12,
                "trial {trial}: {got} against {want}"
            );
        }
    }
}
