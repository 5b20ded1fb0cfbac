//! The convex subproblem of one SCP iteration, solved by a primal–dual interior-point
//! method whose Newton systems are solved by a Riccati recursion over the stages.
//!
//! It solves the [`StageQp`] of `stage_qp.rs`, as the banded Clarabel layout (`banded.rs`)
//! does, in the same variables
//! z = (δτ_0..δτ_{m−1}, δx_1..δx_m, elastic slacks):
//!
//! minimise Σ_j ½δτ_jᵀ(2R)δτ_j + g_τ,jᵀδτ_j + Σ_i ½δp_iᵀ(2Q_i)δp_i + g_x,iᵀδx_i + Σ_k ρ_k s_k
//! subject to δx_{i+1} = A_iδx_i + B_iδτ_i (δx_0 = 0) and Gz ≤ h,
//!
//! where the rows of G are the control box (input limits and trust region), the yaw
//! trust region, the linear chance constraints αᵀδx_i − s ≤ h, the tangent half-planes
//! of the collision constraints −∇gᵀδp_i − s ≤ g (h and g the margins less the back-off),
//! and s ≥ 0.
//!
//! # Method
//!
//! Mehrotra's predictor–corrector on the KKT conditions with slack t ≥ 0 and multiplier
//! λ ≥ 0 of Gz ≤ h (Gz + t = h, t∘λ = σμ). Each Newton system reduces, after
//! eliminating Δt and Δλ, to an equality-constrained QP with Hessian H + GᵀWG,
//! W = diag(λ/t) (Rao, Wright & Rawlings 1998). Its structure is that of a linear–quadratic
//! regulator: every row of G touches one stage only, and each elastic slack belongs to one
//! stage, so the slacks are eliminated stage by stage (a Schur complement on a diagonal
//! block) and the remaining system in (δx, δτ) is solved by the backward Riccati recursion
//!
//!   H_uu,i = R̃_i + B_iᵀP_{i+1}B_i,  K_i = −H_uu,i⁻¹B_iᵀP_{i+1}A_i,
//!   P_i = Q̃_i + A_iᵀP_{i+1}A_i + (B_iᵀP_{i+1}A_i)ᵀK_i,
//!
//! and a forward pass; the costates P_iδx_i + p_i are the dynamics multipliers. The cost
//! is O(m) per iteration with 6×6 and 3×3 dense blocks and no fill-in, against the general
//! sparse LDLᵀ of the banded KKT matrix in Clarabel. One factorisation serves the
//! predictor and the corrector.
//!
//! The iterate starts at z = 0 (which meets the dynamics), t = max(h, 1), λ = 1, and the
//! method stops when the primal and dual residuals are below
//! [`RiccatiSettings::tol_residual`] relative to the data and the complementarity gap tᵀλ
//! below [`RiccatiSettings::tol_gap`] (or [`RiccatiSettings::tol_gap_relative`] relative to
//! the objective). The
//! residuals reported are recomputed from scratch at the returned point, in the same form
//! as for Clarabel: max(‖Gz + t − h‖∞, ‖Ez‖∞, ‖∇f + Eᵀν + Gᵀλ‖∞, tᵀλ).
//!
//! Every buffer is allocated in [`RiccatiQp::new`]; a solve allocates nothing. The dense
//! 6×6 and 3×3 kernels are in `dense.rs`. This module holds the settings, the buffers and
//! the row layout; `kkt.rs` the row products and the KKT residuals, `recursion.rs` the
//! factorisation and the Newton step, `ipm.rs` the predictor–corrector iteration.
//!
//! The coupled model's state Jacobians have the form A = [e₀ | e₁ | (p₀, p₁, 1, 0, 0, 0)ᵀ |
//! three general columns] (the kinetics do not depend on the pose): a stage whose A_i
//! has it exactly takes products that skip the known zeros and ones and form the
//! symmetric P_i, H_uu,i by one triangle; any other A_i takes the dense products. The
//! dynamics residuals e_i are exactly zero from the start (z = 0 meets the dynamics,
//! and so does every step), and their terms are then skipped.
//!
//! Written here rather than taken from a crate: the Rust QP solvers that are kept up
//! (Clarabel, OSQP) take a general sparse matrix and factorise it as such; none exploits
//! the stage structure of an optimal-control QP (as HPIPM does in C). Clarabel stays
//! available ([`crate::QpBackend::Banded`]) and the tests check the two against each
//! other.

// Index loops over parallel per-stage arrays read closer to the recursion than zips.
#![allow(clippy::needless_range_loop)]

use nalgebra::{Matrix2, Matrix3, Matrix3x6, Matrix6, Matrix6x3, Vector2, Vector3, Vector6};
use thaus_core::{InputError, validate};

use crate::dense::{Chol3, pose_structured};
use crate::stage_qp::{LayoutMismatch, QpLayout, QpSolution, QpSolver, StageQp};

mod ipm;
mod kkt;
mod recursion;
#[cfg(test)]
mod tests;

/// The limits and tolerances of the Riccati interior-point method.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RiccatiSettings {
    /// Largest number of interior-point iterations (default 60).
    pub max_iterations: u32,
    /// Tolerance of the primal and dual residuals, each relative to its own data
    /// (1 + the largest right-hand side, gradient or slack price; default 1e-7).
    pub tol_residual: f64,
    /// Absolute tolerance of the complementarity gap tᵀλ (default 1e-7).
    pub tol_gap: f64,
    /// Tolerance of the gap relative to the objective, met instead of
    /// [`tol_gap`](Self::tol_gap) (default 1e-10).
    pub tol_gap_relative: f64,
    /// The looser tolerance of the residuals, and of the gap relative to 1 + |objective|,
    /// that a solve accepts when it stops early (iteration limit, stalled step, or a stage
    /// Hessian not positive definite) and that the returned point must meet ("almost
    /// solved"; default 1e-6).
    pub tol_almost: f64,
    /// A step shorter than this ends the iteration: no progress is left in double
    /// precision (default 1e-10).
    pub min_step: f64,
    /// Fraction of the step to the boundary of the positive orthant (default 0.995).
    pub step_fraction: f64,
    /// Print one line per interior-point iteration on standard error (default off). It
    /// changes no result.
    pub trace: bool,
}

impl Default for RiccatiSettings {
    fn default() -> Self {
        Self {
            max_iterations: 60,
            tol_residual: 1e-7,
            tol_gap: 1e-7,
            tol_gap_relative: 1e-10,
            tol_almost: 1e-6,
            min_step: 1e-10,
            step_fraction: 0.995,
            trace: false,
        }
    }
}

impl RiccatiSettings {
    /// Checks every field.
    ///
    /// # Errors
    ///
    /// [`InputError`] naming the first field out of its range.
    pub fn validate(&self) -> Result<(), InputError> {
        if self.max_iterations == 0 {
            return Err(validate::out_of_range(
                "riccati.max_iterations",
                0.0,
                ">= 1",
            ));
        }
        validate::positive("riccati.tol_residual", self.tol_residual)?;
        validate::positive("riccati.tol_gap", self.tol_gap)?;
        validate::positive("riccati.tol_gap_relative", self.tol_gap_relative)?;
        validate::positive("riccati.tol_almost", self.tol_almost)?;
        validate::open_interval("riccati.min_step", self.min_step, 0.0, 1.0)?;
        validate::open_interval("riccati.step_fraction", self.step_fraction, 0.0, 1.0)?;
        Ok(())
    }
}

/// The solver and all its buffers.
///
/// Rows of G, in order: for each stage j = 0..m−1 the control box, rows 6j + 2c (upper,
/// +δτ_j\[c\] ≤ h) and 6j + 2c + 1 (lower, −δτ_j\[c\] ≤ h); then for each stage i = 1..=m a
/// block of `nsr` rows from `state_row(i)`: the yaw trust region (+δψ_i, −δψ_i), the
/// L linear constraints αᵀδx_i − s_lin ≤ h, the D collision half-planes n_kᵀδp_i − s_k ≤ h,
/// and the stage's slack bounds −s ≤ 0. Slacks of stage i: (i − 1)·ns + [lin, col_0..].
pub(crate) struct RiccatiQp {
    settings: RiccatiSettings,
    /// The layout the solver was built for.
    layout: QpLayout,
    m: usize,
    /// Linear constraints per stage.
    nl: usize,
    /// Collision rows per stage (divers, then structures).
    nd: usize,
    /// Linear slacks per stage (0 or 1).
    ls: usize,
    /// Slacks per stage.
    ns: usize,
    /// State rows per stage.
    nsr: usize,
    alpha: Vec<Vector6<f64>>,
    /// The non-zero entries (l, component, value) of the α_l, by l: wall normals touch
    /// one or two components, and the row products run over them only.
    alpha_nz: Vec<(usize, usize, f64)>,
    /// The linear slack's Schur complement, entry by entry: for each (a, b) with a ≤ b on
    /// the normals' support, the range of `elim_terms` that holds its non-zero
    /// coefficients (weight index, coefficient): α_l\[a\]α_l\[b\] for weight w₀w_l (index
    /// l), (α_l − α_l')\[a\](α_l − α_l')\[b\] for weight w_l w_l' (index nl + pair).
    elim_entries: Vec<(usize, usize, usize, usize)>,
    elim_terms: Vec<(usize, f64)>,
    /// The pairs (l, l'), l < l', in the order of the weights below.
    pairs: Vec<(usize, usize)>,
    /// The weights of one stage (w₀w_l, then w_l w_l'), a scratch buffer.
    elim_w: Vec<f64>,
    // Data of the current subproblem.
    a: Vec<Matrix6<f64>>,
    /// Whether A_i has the coupled model's pose structure ([`pose_structured`]).
    pose: Vec<bool>,
    b: Vec<Matrix6x3<f64>>,
    r2: Matrix3<f64>,
    q2: Vec<Matrix2<f64>>,
    /// 2w_ψ (`StageQp::heading_hessian`).
    psi2: f64,
    g_u: Vec<Vector3<f64>>,
    g_x: Vec<Vector6<f64>>,
    g_s: Vec<f64>,
    normal: Vec<Vector2<f64>>,
    h: Vec<f64>,
    // The iterate.
    u: Vec<Vector3<f64>>,
    x: Vec<Vector6<f64>>,
    s: Vec<f64>,
    nu: Vec<Vector6<f64>>,
    t: Vec<f64>,
    lam: Vec<f64>,
    // Residuals at the iterate.
    rd_u: Vec<Vector3<f64>>,
    rd_x: Vec<Vector6<f64>>,
    rd_s: Vec<f64>,
    re: Vec<Vector6<f64>>,
    /// Whether every e_i is exactly zero: z = 0 meets the dynamics and so does every
    /// step, so the Newton solves can skip the terms in e.
    re_zero: bool,
    rp: Vec<f64>,
    // Newton system.
    w: Vec<f64>,
    /// 1/t and 1/λ, computed once per iteration (divisions dominated the Newton solves).
    inv_t: Vec<f64>,
    inv_lam: Vec<f64>,
    rc: Vec<f64>,
    gz: Vec<f64>,
    n_u: Vec<Vector3<f64>>,
    n_x: Vec<Vector6<f64>>,
    n_s: Vec<f64>,
    du: Vec<Vector3<f64>>,
    dx: Vec<Vector6<f64>>,
    ds: Vec<f64>,
    dnu: Vec<Vector6<f64>>,
    dt: Vec<f64>,
    dlam: Vec<f64>,
    // Factorisation.
    ru: Vec<Matrix3<f64>>,
    qx: Vec<Matrix6<f64>>,
    ss: Vec<f64>,
    sv: Vec<Vector6<f64>>,
    p: Vec<Matrix6<f64>>,
    pv: Vec<Vector6<f64>>,
    k: Vec<Matrix3x6<f64>>,
    kv: Vec<Vector3<f64>>,
    hux: Vec<Matrix3x6<f64>>,
    chol: Vec<Chol3>,
    /// The control step δτ of the last solve.
    step: Vec<Vector3<f64>>,
}

/// The residuals of the KKT conditions at an iterate (∞-norms; the gap is tᵀλ).
#[derive(Debug, Clone, Copy)]
struct Residuals {
    /// Gz + t − h and the dynamics.
    primal: f64,
    /// Stationarity in the controls and states.
    dual: f64,
    /// Stationarity in the slacks.
    dual_slack: f64,
    gap: f64,
}

/// Which iterate a row product reads.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Point {
    Iterate,
    Direction,
}

impl RiccatiQp {
    /// Lays out the rows for the layout of `qp` and allocates every buffer.
    pub fn new(qp: &StageQp, settings: RiccatiSettings) -> Self {
        let m = qp.horizon();
        let nl = qp.linear_count();
        let nd = qp.collision_count();
        let ls = usize::from(nl > 0);
        let ns = ls + nd;
        let nsr = 2 + nl + nd + ns;
        let nr = 6 * m + m * nsr;
        let nsl = m * ns;
        let v3 = vec![Vector3::zeros(); m];
        let v6 = vec![Vector6::zeros(); m + 1];
        let f = |n: usize| vec![0.0; n];
        let alpha: Vec<Vector6<f64>> = qp.linear_normals().to_vec();
        let outer: Vec<Matrix6<f64>> = alpha.iter().map(|a| a * a.transpose()).collect();
        let mut pairs = Vec::new();
        let mut diffs = Vec::new();
        for l in 0..nl {
            for l2 in l + 1..nl {
                let d = alpha[l] - alpha[l2];
                pairs.push((l, l2));
                diffs.push(d * d.transpose());
            }
        }
        let support: Vec<usize> = (0..6)
            .filter(|&c| alpha.iter().any(|a| a[c] != 0.0))
            .collect();
        let mut elim_entries = Vec::new();
        let mut elim_terms = Vec::new();
        for (ia, &a) in support.iter().enumerate() {
            for &b in &support[ia..] {
                let start = elim_terms.len();
                let coefs = outer.iter().chain(&diffs).map(|o| o[(a, b)]);
                elim_terms.extend(coefs.enumerate().filter(|(_, c)| *c != 0.0));
                elim_entries.push((a, b, start, elim_terms.len()));
            }
        }
        Self {
            settings,
            layout: qp.layout().clone(),
            m,
            nl,
            nd,
            ls,
            ns,
            nsr,
            alpha_nz: alpha
                .iter()
                .enumerate()
                .flat_map(|(l, a)| (0..6).filter(|&c| a[c] != 0.0).map(move |c| (l, c, a[c])))
                .collect(),
            alpha,
            elim_w: f(nl + pairs.len()),
            pairs,
            elim_entries,
            elim_terms,
            a: vec![Matrix6::zeros(); m],
            pose: vec![false; m],
            b: vec![Matrix6x3::zeros(); m],
            r2: *qp.control_hessian(),
            q2: std::iter::once(Matrix2::zeros())
                .chain(qp.position_hessians().iter().copied())
                .collect(),
            psi2: qp.heading_hessian(),
            g_u: v3.clone(),
            g_x: v6.clone(),
            g_s: f(nsl),
            normal: vec![Vector2::zeros(); m * nd],
            h: f(nr),
            u: v3.clone(),
            x: v6.clone(),
            s: f(nsl),
            nu: v6.clone(),
            t: f(nr),
            lam: f(nr),
            rd_u: v3.clone(),
            rd_x: v6.clone(),
            rd_s: f(nsl),
            re: vec![Vector6::zeros(); m],
            re_zero: true,
            rp: f(nr),
            w: f(nr),
            inv_t: f(nr),
            inv_lam: f(nr),
            rc: f(nr),
            gz: f(nr),
            n_u: v3.clone(),
            n_x: v6.clone(),
            n_s: f(nsl),
            du: v3.clone(),
            dx: v6.clone(),
            ds: f(nsl),
            dnu: v6.clone(),
            dt: f(nr),
            dlam: f(nr),
            ru: vec![Matrix3::zeros(); m],
            qx: vec![Matrix6::zeros(); m + 1],
            ss: f(nsl),
            sv: vec![Vector6::zeros(); nsl],
            p: vec![Matrix6::zeros(); m + 1],
            pv: v6,
            k: vec![Matrix3x6::zeros(); m],
            kv: v3.clone(),
            hux: vec![Matrix3x6::zeros(); m],
            chol: vec![Chol3::default(); m],
            step: v3,
        }
    }

    /// First row of stage i's state rows (i ∈ 1..=m).
    #[inline]
    fn state_row(&self, i: usize) -> usize {
        6 * self.m + (i - 1) * self.nsr
    }

    /// Copies the data of `qp` into the solver's rows.
    fn load(&mut self, qp: &StageQp) {
        let (m, nl, nd, ls, ns) = (self.m, self.nl, self.nd, self.ls, self.ns);
        let (ajac, bjac) = (qp.state_jacobians(), qp.input_jacobians());
        let (upper, lower) = (qp.control_upper(), qp.control_lower());
        let (h_lin, h_col, normal) = (
            qp.linear_bounds(),
            qp.collision_bounds(),
            qp.collision_normals(),
        );
        let (price_lin, price_col) = qp.slack_prices();
        let yaw = qp.yaw_bound();
        for j in 0..m {
            self.a[j] = ajac[j];
            self.pose[j] = pose_structured(&ajac[j]);
            self.b[j] = bjac[j];
            self.g_u[j] = qp.control_gradients()[j];
            for c in 0..3 {
                self.h[6 * j + 2 * c] = upper[j][c];
                self.h[6 * j + 2 * c + 1] = lower[j][c];
            }
        }
        for i in 1..=m {
            self.g_x[i] = qp.state_gradients()[i - 1];
            let r = self.state_row(i);
            self.h[r] = yaw;
            self.h[r + 1] = yaw;
            for l in 0..nl {
                self.h[r + 2 + l] = h_lin[(i - 1) * nl + l];
            }
            for d in 0..nd {
                let k = (i - 1) * nd + d;
                self.h[r + 2 + nl + d] = h_col[k];
                self.normal[k] = normal[k];
            }
            for q in 0..ns {
                self.h[r + 2 + nl + nd + q] = 0.0;
                self.g_s[(i - 1) * ns + q] = if q < ls { price_lin } else { price_col };
            }
        }
    }

    /// ½zᵀHz + gᵀz at the iterate.
    fn objective(&self) -> f64 {
        let mut f = 0.0;
        for j in 0..self.m {
            f += 0.5 * self.u[j].dot(&(self.r2 * self.u[j])) + self.g_u[j].dot(&self.u[j]);
        }
        for i in 1..=self.m {
            let p = self.x[i].fixed_rows::<2>(0);
            f += 0.5 * p.dot(&(self.q2[i] * p)) + self.g_x[i].dot(&self.x[i]);
            if self.psi2 != 0.0 {
                f += 0.5 * self.psi2 * self.x[i][2] * self.x[i][2];
            }
        }
        f + self
            .g_s
            .iter()
            .zip(&self.s)
            .map(|(g, s)| g * s)
            .sum::<f64>()
    }
}

impl QpSolver for RiccatiQp {
    fn solve(&mut self, qp: &StageQp) -> Result<QpSolution, LayoutMismatch> {
        qp.check_layout(&self.layout)?;
        self.load(qp);
        Ok(self.interior_point())
    }

    fn step(&self) -> &[Vector3<f64>] {
        &self.step
    }
}
