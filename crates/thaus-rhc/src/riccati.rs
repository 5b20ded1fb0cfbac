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
//! 6×6 and 3×3 kernels are in `dense.rs`.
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

use crate::dense::{
    Chol3, mm, mtm, mtv, mv, pose_mm, pose_mtm, pose_mtv, pose_mv, pose_riccati_into,
    pose_structured, sym_mtm,
};
use crate::stage_qp::{LayoutMismatch, QpLayout, QpSolution, QpSolver, StageQp, slack_price};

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
    /// Divers.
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
        let nd = qp.diver_count();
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

    /// gz ← Gz at the iterate or the direction.
    fn row_products(&mut self, at: Point) {
        let (u, x, s) = match at {
            Point::Iterate => (&self.u, &self.x, &self.s),
            Point::Direction => (&self.du, &self.dx, &self.ds),
        };
        let (m, nl, nd, ls, ns, nsr) = (self.m, self.nl, self.nd, self.ls, self.ns, self.nsr);
        // Stage by stage over equal-length blocks, so that the indexing is checked once
        // per block rather than per row.
        let (gz_u, gz_x) = self.gz.split_at_mut(6 * m);
        for (g, u) in gz_u.chunks_exact_mut(6).zip(u) {
            for c in 0..3 {
                g[2 * c] = u[c];
                g[2 * c + 1] = -u[c];
            }
        }
        for (k, (g, xi)) in gz_x.chunks_exact_mut(nsr).zip(&x[1..]).enumerate() {
            let s = &s[k * ns..(k + 1) * ns];
            let normal = &self.normal[k * nd..(k + 1) * nd];
            g[0] = xi[2];
            g[1] = -xi[2];
            let (lin, rest) = g[2..].split_at_mut(nl);
            let (col, bound) = rest.split_at_mut(nd);
            lin.fill(0.0);
            for &(l, c, v) in &self.alpha_nz {
                lin[l] += v * xi[c];
            }
            for gl in lin.iter_mut() {
                *gl -= s[0];
            }
            for ((gc, n), sc) in col.iter_mut().zip(normal).zip(&s[ls..]) {
                *gc = n[0] * xi[0] + n[1] * xi[1] - sc;
            }
            for (gb, sq) in bound.iter_mut().zip(s) {
                *gb = -sq;
            }
        }
    }

    /// (gu, gx, gs) += Gᵀv.
    fn add_transpose(
        &self,
        v: &[f64],
        gu: &mut [Vector3<f64>],
        gx: &mut [Vector6<f64>],
        gs: &mut [f64],
    ) {
        let (m, nl, nd, ls, ns, nsr) = (self.m, self.nl, self.nd, self.ls, self.ns, self.nsr);
        let (v_u, v_x) = v.split_at(6 * m);
        for (g, v) in gu.iter_mut().zip(v_u.chunks_exact(6)) {
            for c in 0..3 {
                g[c] += v[2 * c] - v[2 * c + 1];
            }
        }
        for (k, (v, gxi)) in v_x.chunks_exact(nsr).zip(&mut gx[1..]).enumerate() {
            let gs = &mut gs[k * ns..(k + 1) * ns];
            let normal = &self.normal[k * nd..(k + 1) * nd];
            let mut g = *gxi;
            g[2] += v[0] - v[1];
            let (lin, rest) = v[2..].split_at(nl);
            let (col, bound) = rest.split_at(nd);
            for &(l, c, ac) in &self.alpha_nz {
                g[c] += lin[l] * ac;
            }
            for vl in lin {
                gs[0] -= vl;
            }
            for ((&vd, n), gsd) in col.iter().zip(normal).zip(&mut gs[ls..]) {
                g[0] += vd * n[0];
                g[1] += vd * n[1];
                *gsd -= vd;
            }
            for (gsq, vq) in gs.iter_mut().zip(bound) {
                *gsq -= vq;
            }
            *gxi = g;
        }
    }

    /// Residuals at the iterate.
    fn residuals(&mut self) -> Residuals {
        let m = self.m;
        for j in 0..m {
            self.rd_u[j] = self.r2 * self.u[j] + self.g_u[j] - mtv(&self.b[j], &self.nu[j + 1]);
        }
        for i in 1..=m {
            let mut r = self.g_x[i] + self.nu[i];
            let qp = self.q2[i] * self.x[i].fixed_rows::<2>(0);
            r[0] += qp[0];
            r[1] += qp[1];
            if i < m {
                r -= if self.pose[i] {
                    pose_mtv(&self.a[i], &self.nu[i + 1])
                } else {
                    mtv(&self.a[i], &self.nu[i + 1])
                };
            }
            self.rd_x[i] = r;
        }
        self.rd_s.copy_from_slice(&self.g_s);
        let (mut rd_u, mut rd_x, mut rd_s) = (
            std::mem::take(&mut self.rd_u),
            std::mem::take(&mut self.rd_x),
            std::mem::take(&mut self.rd_s),
        );
        self.add_transpose(&self.lam, &mut rd_u, &mut rd_x, &mut rd_s);
        (self.rd_u, self.rd_x, self.rd_s) = (rd_u, rd_x, rd_s);
        self.row_products(Point::Iterate);
        let mut pres = 0.0f64;
        for r in 0..self.rp.len() {
            self.rp[r] = self.gz[r] + self.t[r] - self.h[r];
            pres = pres.max(self.rp[r].abs());
        }
        for i in 0..m {
            let mut e = self.x[i + 1] - mv(&self.b[i], &self.u[i]);
            if i > 0 {
                e -= if self.pose[i] {
                    pose_mv(&self.a[i], &self.x[i])
                } else {
                    mv(&self.a[i], &self.x[i])
                };
            }
            self.re[i] = e;
            pres = pres.max(e.amax());
        }
        self.re_zero = self.re.iter().all(|e| e.iter().all(|&v| v == 0.0));
        let dres = self
            .rd_u
            .iter()
            .map(|v| v.amax())
            .chain(self.rd_x[1..].iter().map(|v| v.amax()))
            .fold(0.0f64, f64::max);
        let dres_s = self.rd_s.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let gap = self
            .t
            .iter()
            .zip(&self.lam)
            .map(|(t, l)| t * l)
            .sum::<f64>();
        Residuals {
            primal: pres,
            dual: dres,
            dual_slack: dres_s,
            gap,
        }
    }

    /// Forms H + GᵀWG, eliminates the slacks and runs the backward Riccati recursion.
    /// Returns false if a stage Hessian is not positive definite.
    #[inline(never)]
    fn factor(&mut self) -> bool {
        let (m, nl, nd, ls, ns) = (self.m, self.nl, self.nd, self.ls, self.ns);
        for (((it, il), w), (t, l)) in self
            .inv_t
            .iter_mut()
            .zip(&mut self.inv_lam)
            .zip(&mut self.w)
            .zip(self.t.iter().zip(&self.lam))
        {
            *it = 1.0 / t;
            *il = 1.0 / l;
            *w = l * *it;
        }
        for j in 0..m {
            let mut ru = self.r2;
            for c in 0..3 {
                ru[(c, c)] += self.w[6 * j + 2 * c] + self.w[6 * j + 2 * c + 1];
            }
            self.ru[j] = ru;
        }
        for i in 1..=m {
            let r = self.state_row(i);
            let sb = (i - 1) * ns;
            let wb = r + 2 + nl + nd;
            // Built in place: a 6×6 temporary costs a memcpy per stage.
            let q = &mut self.qx[i];
            *q = Matrix6::zeros();
            q.fixed_view_mut::<2, 2>(0, 0).copy_from(&self.q2[i]);
            q[(2, 2)] += self.w[r] + self.w[r + 1];
            // Each slack is eliminated by a Schur complement on its (diagonal) block. For
            // the linear slack shared by rows with weights w_l and normals a_l, and its
            // bound's weight w₀, Σw_l a_l a_lᵀ − (Σw_l a_l)(Σw_l a_l)ᵀ/S equals
            // [w₀Σw_l a_l a_lᵀ + Σ_{l<l'} w_l w_l'(a_l − a_l')(a_l − a_l')ᵀ]/S with
            // S = w₀ + Σw_l: no cancellation where an active row's slack is positive
            // (w_l ≫ w₀), where the plain difference would lose every digit.
            if ls == 1 {
                let w0 = self.w[wb];
                let wl = &self.w[r + 2..r + 2 + nl];
                let mut s_tot = w0;
                let mut v = Vector6::zeros();
                for l in 0..nl {
                    s_tot += wl[l];
                    v += wl[l] * self.alpha[l];
                }
                for l in 0..nl {
                    self.elim_w[l] = w0 * wl[l];
                }
                for (ew, &(l, l2)) in self.elim_w[nl..].iter_mut().zip(&self.pairs) {
                    *ew = wl[l] * wl[l2];
                }
                // Only the entries on the normals' support can be non-zero; the
                // complement is symmetric.
                for &(a, b, start, end) in &self.elim_entries {
                    let mut e = 0.0;
                    for &(k, c) in &self.elim_terms[start..end] {
                        e += self.elim_w[k] * c;
                    }
                    let e = e / s_tot;
                    q[(a, b)] += e;
                    if a != b {
                        q[(b, a)] += e;
                    }
                }
                self.ss[sb] = s_tot;
                self.sv[sb] = v;
            }
            for d in 0..nd {
                let wc = self.w[r + 2 + nl + d];
                let w0 = self.w[wb + ls + d];
                let n = self.normal[(i - 1) * nd + d];
                let s_tot = wc + w0;
                let weff = wc * w0 / s_tot;
                q[(0, 0)] += weff * n[0] * n[0];
                q[(0, 1)] += weff * n[0] * n[1];
                q[(1, 0)] += weff * n[0] * n[1];
                q[(1, 1)] += weff * n[1] * n[1];
                self.ss[sb + ls + d] = s_tot;
                self.sv[sb + ls + d] = Vector6::new(wc * n[0], wc * n[1], 0.0, 0.0, 0.0, 0.0);
            }
        }
        // Backward recursion.
        self.p[m] = self.qx[m];
        for i in (0..m).rev() {
            if self.pose[i] {
                // The results are written in place (temporaries cost a memcpy each).
                let (p_lo, p_hi) = self.p.split_at_mut(i + 1);
                let p_next = &p_hi[0];
                let pb = mm(p_next, &self.b[i]);
                let huu = self.ru[i] + sym_mtm(&self.b[i], &pb);
                let Some(ch) = Chol3::new(&huu) else {
                    return false;
                };
                if i >= 1 {
                    let a = &self.a[i];
                    let hux = &mut self.hux[i];
                    *hux = pose_mtm(&pb, a);
                    let k = &mut self.k[i];
                    ch.neg_solve_into(hux, k);
                    let pa = pose_mm(p_next, a);
                    pose_riccati_into(&mut p_lo[i], &self.qx[i], a, &pa, hux, k);
                }
                self.chol[i] = ch;
                continue;
            }
            let pb = mm(&self.p[i + 1], &self.b[i]);
            let huu = self.ru[i] + mtm(&self.b[i], &pb);
            let Some(ch) = Chol3::new(&huu) else {
                return false;
            };
            if i >= 1 {
                let hux = mtm(&pb, &self.a[i]);
                let k = -ch.solve_mat(&hux);
                let pa = mm(&self.p[i + 1], &self.a[i]);
                let p = self.qx[i] + mtm(&self.a[i], &pa) + mtm(&hux, &k);
                self.p[i] = 0.5 * (p + p.transpose());
                self.hux[i] = hux;
                self.k[i] = k;
            }
            self.chol[i] = ch;
        }
        true
    }

    /// Solves the Newton system for the complementarity residual `rc − shift`, with the
    /// factorisation of the current W; fills du, dx, ds, dt, dlam (and dnu if
    /// `corrector`), and returns the largest step in (0, 1] that keeps t and λ
    /// non-negative.
    fn newton(&mut self, shift: f64, corrector: bool) -> f64 {
        let m = self.m;
        // Reduced gradient r̃ = r_d + Gᵀ((λ∘r_p − r_c)/t).
        self.n_u.copy_from_slice(&self.rd_u);
        self.n_x.copy_from_slice(&self.rd_x);
        self.n_s.copy_from_slice(&self.rd_s);
        for (g, (((l, rp), rc), it)) in self
            .gz
            .iter_mut()
            .zip(self.lam.iter().zip(&self.rp).zip(&self.rc).zip(&self.inv_t))
        {
            *g = (l * rp - (rc - shift)) * it;
        }
        let (mut n_u, mut n_x, mut n_s) = (
            std::mem::take(&mut self.n_u),
            std::mem::take(&mut self.n_x),
            std::mem::take(&mut self.n_s),
        );
        self.add_transpose(&self.gz, &mut n_u, &mut n_x, &mut n_s);
        (self.n_u, self.n_x, self.n_s) = (n_u, n_x, n_s);
        // Slack elimination: g_x ← g_x + v g_s / S.
        // Stage by stage (an integer division per slack to find its stage cost more
        // than the update).
        let (ns, nsl) = (self.ns, self.ss.len());
        let (n_s, ss, sv) = (&self.n_s[..nsl], &self.ss[..nsl], &self.sv[..nsl]);
        for i in 1..=m {
            let mut g = self.n_x[i];
            for k in (i - 1) * ns..i * ns {
                g += (n_s[k] / ss[k]) * sv[k];
            }
            self.n_x[i] = g;
        }
        // Backward pass on the affine terms; the dynamics residual enters as c_i = −e_i.
        self.pv[m] = self.n_x[m];
        for i in (0..m).rev() {
            let y = if self.re_zero {
                self.pv[i + 1]
            } else {
                self.pv[i + 1] - mv(&self.p[i + 1], &self.re[i])
            };
            let hu = self.n_u[i] + mtv(&self.b[i], &y);
            self.kv[i] = -self.chol[i].solve(&hu);
            if i >= 1 {
                let ay = if self.pose[i] {
                    pose_mtv(&self.a[i], &y)
                } else {
                    mtv(&self.a[i], &y)
                };
                self.pv[i] = self.n_x[i] + ay + mtv(&self.hux[i], &self.kv[i]);
            }
        }
        // Forward pass.
        self.du[0] = self.kv[0];
        self.dx[1] = mv(&self.b[0], &self.du[0]);
        if !self.re_zero {
            self.dx[1] -= self.re[0];
        }
        for i in 1..m {
            self.du[i] = mv(&self.k[i], &self.dx[i]) + self.kv[i];
            let ax = if self.pose[i] {
                pose_mv(&self.a[i], &self.dx[i])
            } else {
                mv(&self.a[i], &self.dx[i])
            };
            self.dx[i + 1] = ax + mv(&self.b[i], &self.du[i]);
            if !self.re_zero {
                self.dx[i + 1] -= self.re[i];
            }
        }
        // The multipliers' step is only taken along the corrector's direction.
        if corrector {
            for i in 1..=m {
                self.dnu[i] = -(mv(&self.p[i], &self.dx[i]) + self.pv[i]);
            }
        }
        let (n_s, ss, sv) = (&self.n_s[..nsl], &self.ss[..nsl], &self.sv[..nsl]);
        let ds = &mut self.ds[..nsl];
        for i in 1..=m {
            let dx = &self.dx[i];
            for k in (i - 1) * ns..i * ns {
                ds[k] = -(n_s[k] - sv[k].dot(dx)) / ss[k];
            }
        }
        self.row_products(Point::Direction);
        // The step to the boundary, in the same pass: min(1, min over Δv < 0 of
        // v/(−Δv)) = 1/max(1, max of −Δv·(1/v)), with the reciprocals of the
        // factorisation: no division and no branch per row.
        let mut worst = 1.0f64;
        let n = self.t.len();
        let (dt, dlam) = (&mut self.dt[..n], &mut self.dlam[..n]);
        let (lam, gz, rp) = (&self.lam[..n], &self.gz[..n], &self.rp[..n]);
        let (rc, inv_t, inv_l) = (&self.rc[..n], &self.inv_t[..n], &self.inv_lam[..n]);
        // Two passes: the first vectorises, the running maximum of the second does not.
        for r in 0..n {
            let (gdz, rp) = (gz[r], rp[r]);
            dt[r] = -rp - gdz;
            dlam[r] = (lam[r] * (gdz + rp) - (rc[r] - shift)) * inv_t[r];
        }
        for r in 0..n {
            let (ct, cl) = (-dt[r] * inv_t[r], -dlam[r] * inv_l[r]);
            worst = if ct > worst { ct } else { worst };
            worst = if cl > worst { cl } else { worst };
        }
        1.0 / worst
    }

    fn interior_point(&mut self) -> QpSolution {
        let (m, nl, nd, ls, ns) = (self.m, self.nl, self.nd, self.ls, self.ns);
        let RiccatiSettings {
            max_iterations,
            tol_residual,
            tol_gap,
            tol_gap_relative,
            tol_almost,
            min_step,
            step_fraction,
            trace,
        } = self.settings;
        self.u.iter_mut().for_each(|v| *v = Vector3::zeros());
        self.x.iter_mut().for_each(|v| *v = Vector6::zeros());
        self.nu.iter_mut().for_each(|v| *v = Vector6::zeros());
        self.s.iter_mut().for_each(|v| *v = 0.0);
        for r in 0..self.t.len() {
            self.t[r] = self.h[r].max(1.0);
            self.lam[r] = 1.0;
        }
        // The rows of each slack start with multipliers that split its price, so that
        // the slacks' dual residual starts at zero: from λ = 1 against prices of
        // 10²–10⁷ the first Newton steps head for huge slacks.
        for i in 1..=m {
            let r = self.state_row(i);
            let sb = (i - 1) * ns;
            let wb = r + 2 + nl + nd;
            if ls == 1 {
                let share = self.g_s[sb] / (nl + 1) as f64;
                for l in 0..nl {
                    self.lam[r + 2 + l] = share;
                }
                self.lam[wb] = share;
            }
            for d in 0..nd {
                let share = 0.5 * self.g_s[sb + ls + d];
                self.lam[r + 2 + nl + d] = share;
                self.lam[wb + ls + d] = share;
            }
        }
        // The slack prices (up to 10⁷) are far larger than the gradients of the controls
        // and states, whose Hessian is as small as 2R = 2e-3 on S5: each block's dual
        // residual is measured against its own data, or a residual that is small next to
        // the prices would leave the control step inaccurate.
        let scale_p = 1.0 + self.h.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let scale_d = 1.0
            + self
                .g_u
                .iter()
                .map(|v| v.amax())
                .chain(self.g_x[1..].iter().map(|v| v.amax()))
                .fold(0.0f64, f64::max);
        let scale_s = 1.0 + self.g_s.iter().fold(0.0f64, |a, v| a.max(*v));
        // The objective is only needed for the relative gap test: evaluated on demand.
        let converged = |r: &Residuals, obj: &dyn Fn() -> f64, tol: f64, tol_gap: f64| {
            r.primal <= tol * scale_p
                && r.dual <= tol * scale_d
                && r.dual_slack <= tol * scale_s
                && (r.gap <= tol_gap || r.gap <= tol_gap_relative * obj().abs())
        };
        let n_rows = self.t.len() as f64;
        let mut iterations = 0;
        let mut stalled = false;
        let solved;
        // The KKT system is linear, so a step of length α along the Newton direction
        // scales every residual (primal, dynamics, dual) by exactly 1 − α: they are
        // updated, not recomputed, and recomputed from scratch once at the end.
        let mut res = self.residuals();
        for (rc, (t, l)) in self.rc.iter_mut().zip(self.t.iter().zip(&self.lam)) {
            *rc = t * l;
        }
        loop {
            if trace {
                eprintln!("ipm {iterations} {res:?} obj {:.6e}", self.objective());
            }
            if converged(&res, &|| self.objective(), tol_residual, tol_gap) {
                solved = true;
                break;
            }
            let finite = res.primal.is_finite()
                && res.dual.is_finite()
                && res.dual_slack.is_finite()
                && res.gap.is_finite();
            if iterations >= max_iterations || stalled || !finite || !self.factor() {
                let obj = self.objective();
                solved =
                    finite && converged(&res, &|| obj, tol_almost, tol_almost * (1.0 + obj.abs()));
                break;
            }
            iterations += 1;
            let mu = res.gap / n_rows;
            // Predictor (affine scaling): r_c = t∘λ (formed with the gap).
            let a_aff = self.newton(0.0, false);
            // The corrector's r_c = t∘λ + Δt_aff∘Δλ_aff − σμ is formed in the same pass,
            // σμ subtracted in the Newton solve.
            let mut mu_aff = 0.0;
            for ((t, dt), (l, dl)) in self
                .t
                .iter()
                .zip(&self.dt)
                .zip(self.lam.iter().zip(&self.dlam))
            {
                mu_aff += (t + a_aff * dt) * (l + a_aff * dl);
            }
            // A pass of its own, which vectorises (the sum above does not).
            for ((rc, (t, l)), (dt, dl)) in self
                .rc
                .iter_mut()
                .zip(self.t.iter().zip(&self.lam))
                .zip(self.dt.iter().zip(&self.dlam))
            {
                *rc = t * l + dt * dl;
            }
            mu_aff /= n_rows;
            let sigma = (mu_aff / mu).powi(3).clamp(0.0, 1.0);
            let shift = sigma * mu;
            let alpha = (step_fraction * self.newton(shift, true)).min(1.0);
            if trace {
                eprintln!("   a_aff {a_aff:.3} sigma {sigma:.2e} alpha {alpha:.3}");
            }
            if alpha < min_step {
                // Stalled (rounding): the iterate is judged by the looser test on exit.
                stalled = true;
            }
            for j in 0..m {
                self.u[j] += alpha * self.du[j];
            }
            for i in 1..=m {
                self.x[i] += alpha * self.dx[i];
                self.nu[i] += alpha * self.dnu[i];
            }
            for k in 0..self.s.len() {
                self.s[k] += alpha * self.ds[k];
            }
            let f = 1.0 - alpha;
            // The next predictor's r_c = t∘λ in the same pass, and the gap from it.
            for (((t, dt), (l, dl)), (rc, rp)) in self
                .t
                .iter_mut()
                .zip(&self.dt)
                .zip(self.lam.iter_mut().zip(&self.dlam))
                .zip(self.rc.iter_mut().zip(&mut self.rp))
            {
                *t += alpha * dt;
                *l += alpha * dl;
                *rc = *t * *l;
                *rp *= f;
            }
            let gap = self.rc.iter().sum::<f64>();
            self.rd_u.iter_mut().for_each(|v| *v *= f);
            self.rd_x.iter_mut().for_each(|v| *v *= f);
            self.rd_s.iter_mut().for_each(|v| *v *= f);
            self.re.iter_mut().for_each(|v| *v *= f);
            res.primal *= f;
            res.dual *= f;
            res.dual_slack *= f;
            res.gap = gap;
        }
        if !solved {
            return QpSolution::failed();
        }
        let res = self.residuals();
        // Rounding makes the updated residuals drift from the true ones: judge the
        // returned point by the recomputed residuals.
        let obj = self.objective();
        if !converged(&res, &|| obj, tol_almost, tol_almost * (1.0 + obj.abs())) {
            return QpSolution::failed();
        }
        self.step.copy_from_slice(&self.u);
        let max_slack = self.s.iter().fold(0.0f64, |a, v| a.max(*v));
        // In units of ρ: a collision row's multiplier is priced at ρ·COLLISION_PRIORITY.
        let mut max_chance_dual = 0.0f64;
        for i in 1..=m {
            let r = self.state_row(i) + 2;
            for l in 0..nl {
                max_chance_dual = max_chance_dual.max(self.lam[r + l].abs());
            }
            for d in 0..nd {
                max_chance_dual =
                    max_chance_dual.max(self.lam[r + nl + d].abs() / slack_price(1.0, false));
            }
        }
        QpSolution {
            solved: true,
            objective: obj,
            max_chance_dual,
            max_slack,
            kkt_residual: res
                .primal
                .max(res.dual)
                .max(res.dual_slack)
                .max(res.gap.abs()),
            iterations,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Propagation;
    use crate::problem::Problem;

    /// A subproblem of S5 shape (walls, one diver) built from the model's Jacobians along
    /// a turning trajectory; some rows are violated at z = 0.
    fn s5_like(problem: &Problem) -> StageQp {
        let mut qp = StageQp::new(problem);
        let (m, nl, nd) = (qp.horizon(), qp.linear_count(), qp.diver_count());
        let tau_max = problem.model.tau_max();
        let mut x = Vector6::new(0.0, 0.0, 0.3, 0.2, 0.0, 0.0);
        for j in 0..m {
            let tau = Vector3::new(0.4, 0.2 * (j as f64).sin(), 0.1).component_mul(&tau_max);
            let (next, a, b) = problem.model.step_with_jacobians(&x, &tau);
            qp.state_jacobians_mut()[j] = a;
            qp.input_jacobians_mut()[j] = b;
            qp.control_gradients_mut()[j] = Vector3::new(0.1, -0.05, 0.02) * (j as f64 * 0.3).cos();
            qp.control_upper_mut()[j] = 0.5 * tau_max;
            qp.control_lower_mut()[j] = 0.3 * tau_max;
            x = next;
        }
        qp.set_yaw_bound(0.4);
        for i in 1..=m {
            qp.state_gradients_mut()[i - 1] =
                Vector6::new(-1.0, 0.5, 0.01, 0.0, 0.0, 0.0) * (i as f64 / m as f64);
            for l in 0..nl {
                qp.linear_bounds_mut()[(i - 1) * nl + l] = 0.5 - 0.1 * ((i + l) % 7) as f64;
            }
            for d in 0..nd {
                let k = (i - 1) * nd + d;
                let phi = 0.2 * i as f64;
                qp.collision_normals_mut()[k] = Vector2::new(phi.cos(), phi.sin());
                qp.collision_bounds_mut()[k] = 0.2 - 0.03 * i as f64;
            }
        }
        qp.set_slack_prices(slack_price(100.0, true), slack_price(100.0, false));
        qp
    }

    #[test]
    fn structured_and_dense_recursions_reach_the_same_solution() {
        let problem = Problem::s5(Propagation::PartiallyClosedLoop);
        let stage = s5_like(&problem);
        let mut qp = RiccatiQp::new(&stage, RiccatiSettings::default());
        qp.load(&stage);
        assert!(qp.pose.iter().all(|&p| p), "the fast path is exercised");
        let fast = qp.interior_point();
        let fast_step = qp.u.clone();
        qp.pose.iter_mut().for_each(|p| *p = false);
        let dense = qp.interior_point();
        assert!(fast.solved && dense.solved, "{fast:?} {dense:?}");
        assert!(fast.max_slack > 1e-3, "some rows are violated: {fast:?}");
        let scale = 1.0 + dense.objective.abs();
        assert!((fast.objective - dense.objective).abs() <= 1e-9 * scale);
        for (f, d) in fast_step.iter().zip(&qp.u) {
            assert!((f - d).amax() <= 1e-6 * (1.0 + d.amax()), "{f} vs {d}");
        }
    }

    #[test]
    fn settings_are_validated() {
        assert!(RiccatiSettings::default().validate().is_ok());
        let bad = [
            RiccatiSettings {
                max_iterations: 0,
                ..RiccatiSettings::default()
            },
            RiccatiSettings {
                tol_residual: -1.0,
                ..RiccatiSettings::default()
            },
            RiccatiSettings {
                step_fraction: 1.0,
                ..RiccatiSettings::default()
            },
        ];
        let fields = [
            "riccati.max_iterations",
            "riccati.tol_residual",
            "riccati.step_fraction",
        ];
        for (s, f) in bad.iter().zip(fields) {
            assert_eq!(s.validate().unwrap_err().field(), f);
        }
    }
}
