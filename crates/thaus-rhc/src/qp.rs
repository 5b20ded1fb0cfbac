//! The convex subproblem of one SCP iteration, as a sparse QP on Clarabel.
//!
//! Variables z = [δτ_0..δτ_{m−1} (3 each), δx_1..δx_m (6 each), s_lin (L·m), s_col (D·m)]:
//! deviations of the controls and the states from the current plan, and elastic slacks
//! of the chance constraints. The states are kept as variables (the banded, "sparse"
//! formulation) rather than eliminated (the condensed one): the KKT matrix is then banded,
//! its LDLᵀ factorisation costs O(m), and the solve time grows linearly with the horizon.
//!
//! minimise ½ zᵀPz + qᵀz  subject to  Az + s = b, s ∈ {0}^{6m} × ℝ₊^{6m + 2m(L+D)}:
//! * dynamics (zero cone): δx_i − A_{i−1}δx_{i−1} − B_{i−1}δτ_{i−1} = 0;
//! * controls (box): lb ≤ δτ ≤ ub, the input limits and the trust region together;
//! * linear chance constraints: αᵀδx_i − s ≤ h_i − b (h the exact margin at the plan,
//!   b = 10⁻² the back-off of `eval::BACKOFF`);
//! * collision: −∇gᵀδp_i − s ≤ g_i − b, the half-plane tangent to the κ-ellipse;
//! * slacks: s ≥ 0, priced at ρ in q (an exact ℓ₁ penalty: the subproblem is always feasible).
//!
//! The sparsity pattern depends only on (m, L, D) and the constant normals α, so the
//! Clarabel solver is built once and each iteration only overwrites values through
//! `update_A`, `update_q` and `update_b` (Clarabel has no warm start of its own; what is
//! saved is the set-up: allocation, symbolic factorisation, equilibration).

// The layout is index arithmetic over several parallel arrays (controls, goals, rows,
// columns); explicit index loops read closer to the formulas than zipped iterators.
#![allow(clippy::needless_range_loop)]

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT,
    SolverStatus, SupportedConeT, ZeroConeT,
};
use nalgebra::{Matrix2, Vector3};

use crate::RhcError;
use crate::eval::{Evaluation, stage_q};
use crate::problem::Problem;

/// Index arithmetic of the layout. The linear constraints of one stage share one
/// slack (their ℓ₁ penalty is on the stage's largest violation); each collision
/// constraint has its own.
#[derive(Debug, Clone, Copy)]
struct Layout {
    m: usize,
    /// Linear constraints per stage.
    l: usize,
    /// Divers.
    d: usize,
    /// Linear-constraint slacks per stage (1 if there are linear constraints).
    ls: usize,
}

impl Layout {
    fn new(m: usize, l: usize, d: usize) -> Self {
        Self {
            m,
            l,
            d,
            ls: usize::from(l > 0),
        }
    }
    fn tau(&self, j: usize, c: usize) -> usize {
        3 * j + c
    }
    /// State column of stage i ∈ 1..=m.
    fn x(&self, i: usize, s: usize) -> usize {
        3 * self.m + 6 * (i - 1) + s
    }
    fn n(&self) -> usize {
        9 * self.m + self.n_slack()
    }
    fn n_slack(&self) -> usize {
        self.m * (self.ls + self.d)
    }
    fn row_dyn(&self, i: usize, s: usize) -> usize {
        6 * (i - 1) + s
    }
    fn row_ub(&self, j: usize, c: usize) -> usize {
        6 * self.m + 3 * j + c
    }
    fn row_lb(&self, j: usize, c: usize) -> usize {
        9 * self.m + 3 * j + c
    }
    fn row_lin(&self, i: usize, l: usize) -> usize {
        12 * self.m + (i - 1) * self.l + l
    }
    fn row_col(&self, i: usize, d: usize) -> usize {
        12 * self.m + self.m * self.l + (i - 1) * self.d + d
    }
    /// First row of the chance constraints, and their count.
    fn chance_rows(&self) -> (usize, usize) {
        (12 * self.m, self.m * (self.l + self.d))
    }
    fn row_slack(&self, k: usize) -> usize {
        12 * self.m + self.m * (self.l + self.d) + k
    }
    /// Trust-region rows on the yaw deviation of stage i: upper (s = 0), lower (s = 1).
    fn row_psi(&self, i: usize, s: usize) -> usize {
        12 * self.m + self.m * (self.l + self.d) + self.n_slack() + 2 * (i - 1) + s
    }
    fn rows(&self) -> usize {
        12 * self.m + self.m * (self.l + self.d) + self.n_slack() + 2 * self.m
    }
}

/// Yaw-deviation trust radius (rad) per unit of the control trust radius. Measured on
/// S5 for m = 10..160: 0.1 and 0.25 rad slow every horizon down, 0.5 and 1.0 cut the
/// iterations of the long horizons by two or three times against none at all; 1.0 was
/// fastest overall.
pub(crate) const YAW_TRUST: f64 = 1.0;

/// Result of one subproblem solve.
#[derive(Debug, Clone, Copy)]
pub(crate) struct QpResult {
    /// Whether Clarabel reported a solution (full or reduced accuracy).
    pub solved: bool,
    /// ½zᵀPz + qᵀz at the solution, including the slack penalty.
    pub objective: f64,
    /// The largest dual multiplier of a chance constraint.
    pub max_chance_dual: f64,
    /// The largest elastic slack at the solution (0 when the linearised constraints
    /// are met within the trust region).
    pub max_slack: f64,
    /// KKT residual of the solution (∞-norms of primal and dual residuals and the
    /// complementarity gap, whichever is largest), on the unscaled data.
    pub kkt_residual: f64,
    /// Clarabel's iteration count.
    pub iterations: u32,
}

impl QpResult {
    /// A subproblem Clarabel did not solve.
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

/// A QP in Clarabel's form, its persistent solver, and scratch for the KKT residual:
/// shared by the banded and the condensed formulations.
pub(crate) struct ClarabelQp {
    pub p: CscMatrix<f64>,
    pub a: CscMatrix<f64>,
    pub q: Vec<f64>,
    pub b: Vec<f64>,
    solver: DefaultSolver<f64>,
    resid_n: Vec<f64>,
    resid_m: Vec<f64>,
    /// Wall time of the last Clarabel solve (µs), for tracing.
    pub last_solve_us: f64,
}

/// A margin as the subproblem's right-hand side, less the [`crate::eval::BACKOFF`] the
/// subproblem aims at: a NaN margin (see [`crate::eval::violation`]) becomes a large
/// violation, so that the solver sees finite data and the elastic slack absorbs it.
pub(crate) fn qp_margin(margin: f64) -> f64 {
    if margin.is_nan() {
        -crate::eval::UNUSABLE
    } else {
        (margin - crate::eval::BACKOFF).max(-crate::eval::UNUSABLE)
    }
}

/// The price of an elastic slack: ρ for a linear constraint, ρ·[`COLLISION_PRIORITY`]
/// for a collision.
///
/// [`COLLISION_PRIORITY`]: crate::eval::COLLISION_PRIORITY
pub(crate) fn slack_price(rho: f64, linear: bool) -> f64 {
    if linear {
        rho
    } else {
        rho * crate::eval::COLLISION_PRIORITY
    }
}

/// The box on one control step: the input limit and the trust region together, as
/// (upper bound, −lower bound), both ≥ 0 while the plan is within the limits.
pub(crate) fn control_box(tau_max: f64, t: f64, trust: f64) -> (f64, f64) {
    let ub = (tau_max - t).min(trust * tau_max).max(0.0);
    let lb = (-tau_max - t).max(-trust * tau_max).min(0.0);
    (ub, -lb)
}

impl ClarabelQp {
    /// After a successful [`solve`](Self::solve): copies the control step (the first
    /// 3m variables in both layouts) into `step` and summarises the solution; the
    /// slacks start at variable `slack_start`, the chance-constraint rows are
    /// `chance.0 .. chance.0 + chance.1`, the first `linear_rows` of them linear.
    pub fn finish(
        &mut self,
        iterations: u32,
        step: &mut [Vector3<f64>],
        slack_start: usize,
        chance: (usize, usize),
        linear_rows: usize,
    ) -> QpResult {
        let x = self.x();
        for (j, s) in step.iter_mut().enumerate() {
            *s = Vector3::new(x[3 * j], x[3 * j + 1], x[3 * j + 2]);
        }
        let max_slack = x[slack_start..].iter().fold(0.0f64, |a, v| a.max(*v));
        // In units of ρ: a collision row's multiplier is priced at ρ·COLLISION_PRIORITY.
        let max_chance_dual = self.z()[chance.0..chance.0 + chance.1]
            .iter()
            .enumerate()
            .fold(0.0f64, |a, (k, z)| {
                a.max(z.abs() / slack_price(1.0, k < linear_rows))
            });
        QpResult {
            solved: true,
            objective: self.objective(),
            max_chance_dual,
            max_slack,
            kkt_residual: self.kkt_residual(),
            iterations,
        }
    }

    pub fn new(
        p: CscMatrix<f64>,
        a: CscMatrix<f64>,
        q: Vec<f64>,
        b: Vec<f64>,
        cones: &[SupportedConeT<f64>],
    ) -> Result<Self, RhcError> {
        let solver = DefaultSolver::new(&p, &q, &a, &b, cones, settings(100))
            .map_err(|e| RhcError::Solver(format!("{e:?}")))?;
        let (n, rows) = (p.n, a.m);
        Ok(Self {
            p,
            a,
            q,
            b,
            solver,
            resid_n: vec![0.0; n],
            resid_m: vec![0.0; rows],
            last_solve_us: 0.0,
        })
    }

    /// Hands the current values to Clarabel (P too if `with_p`) and solves. Returns
    /// Clarabel's iteration count when it reports a solution.
    pub fn solve(&mut self, with_p: bool) -> Option<u32> {
        let updated = if with_p {
            self.solver.update_P(&self.p.nzval)
        } else {
            Ok(())
        }
        .and_then(|_| self.solver.update_A(&self.a.nzval))
        .and_then(|_| self.solver.update_q(&self.q))
        .and_then(|_| self.solver.update_b(&self.b));
        if updated.is_err() {
            return None;
        }
        let t0 = std::time::Instant::now();
        self.solver.solve();
        self.last_solve_us = t0.elapsed().as_secs_f64() * 1e6;
        let sol = &self.solver.solution;
        matches!(
            sol.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        )
        .then_some(sol.iterations)
    }

    /// The primal solution.
    pub fn x(&self) -> &[f64] {
        &self.solver.solution.x
    }

    /// The dual solution.
    pub fn z(&self) -> &[f64] {
        &self.solver.solution.z
    }
}

/// The banded QP of one SCP iteration.
pub(crate) struct Subproblem {
    lay: Layout,
    pub qp: ClarabelQp,
    /// The control step δτ of the last solve.
    pub step: Vec<Vector3<f64>>,
}

/// Appends one column's entries in row order; used both to lay out the pattern and to
/// refresh the values, so the two can never disagree.
fn a_entries(
    lay: &Layout,
    problem: &Problem,
    e: Option<&Evaluation>,
    mut emit: impl FnMut(Option<(usize, f64)>),
) {
    // `None` closes a column.
    let m = lay.m;
    // Control columns.
    for j in 0..m {
        for c in 0..3 {
            for s in 0..6 {
                emit(Some((
                    lay.row_dyn(j + 1, s),
                    e.map_or(1.0, |e| -e.prop.input_jacobians()[j][(s, c)]),
                )));
            }
            emit(Some((lay.row_ub(j, c), 1.0)));
            emit(Some((lay.row_lb(j, c), -1.0)));
            emit(None);
        }
    }
    // State columns.
    for i in 1..=m {
        for s in 0..6 {
            emit(Some((lay.row_dyn(i, s), 1.0)));
            if i < m {
                for t in 0..6 {
                    emit(Some((
                        lay.row_dyn(i + 1, t),
                        e.map_or(1.0, |e| -e.prop.state_jacobians()[i][(t, s)]),
                    )));
                }
            }
            for (l, h) in problem.linear.iter().enumerate() {
                if h.alpha[s] != 0.0 {
                    emit(Some((lay.row_lin(i, l), h.alpha[s])));
                }
            }
            if s < 2 {
                for d in 0..lay.d {
                    let k = (i - 1) * lay.d + d;
                    emit(Some((
                        lay.row_col(i, d),
                        e.map_or(1.0, |e| -e.col_grad[k][s]),
                    )));
                }
            }
            if s == 2 {
                emit(Some((lay.row_psi(i, 0), 1.0)));
                emit(Some((lay.row_psi(i, 1), -1.0)));
            }
            emit(None);
        }
    }
    // Slack columns.
    for k in 0..lay.n_slack() {
        if k < m * lay.ls {
            for l in 0..lay.l {
                emit(Some((lay.row_lin(k + 1, l), -1.0)));
            }
        } else {
            let kc = k - m * lay.ls;
            emit(Some((lay.row_col(kc / lay.d + 1, kc % lay.d), -1.0)));
        }
        emit(Some((lay.row_slack(k), -1.0)));
        emit(None);
    }
}

fn settings(max_iter: u32) -> DefaultSettings<f64> {
    // Iterative refinement off: measured on S5 it halves the solve time (the KKT solves
    // dominate) while the KKT residual of converged subproblems stays below 1e-9.
    // Clarabel's default tolerances (1e-8): measured on S5, 1e-7 and 1e-6 save no
    // interior-point iterations worth having.
    DefaultSettingsBuilder::default()
        .iterative_refinement_enable(false)
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .max_iter(max_iter)
        .max_threads(1)
        .build()
        .expect("static Clarabel settings are valid")
}

impl Subproblem {
    /// Lays out the QP for `problem` and builds the Clarabel solver once.
    pub fn new(problem: &Problem) -> Result<Self, RhcError> {
        let lay = Layout::new(problem.horizon, problem.linear.len(), problem.divers.len());
        let n = lay.n();
        let rows = lay.rows();
        // A, with placeholder values of the right pattern.
        let mut colptr = vec![0usize];
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        a_entries(&lay, problem, None, |entry| match entry {
            Some((r, v)) => {
                rowval.push(r);
                nzval.push(v);
            }
            None => colptr.push(rowval.len()),
        });
        debug_assert_eq!(colptr.len(), n + 1);
        let a = CscMatrix::new(rows, n, colptr, rowval, nzval);
        // P (upper triangle): 2R on each control block, 2Q_i on each position block.
        let mut colptr = vec![0usize];
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        let r = problem.cost.r;
        for j in 0..lay.m {
            for c in 0..3 {
                for c2 in 0..=c {
                    rowval.push(lay.tau(j, c2));
                    nzval.push(2.0 * r[(c2, c)]);
                }
                colptr.push(rowval.len());
            }
        }
        for i in 1..=lay.m {
            let q: Matrix2<f64> = stage_q(problem, i);
            for s in 0..6 {
                if s < 2 {
                    for s2 in 0..=s {
                        rowval.push(lay.x(i, s2));
                        nzval.push(2.0 * q[(s2, s)]);
                    }
                }
                colptr.push(rowval.len());
            }
        }
        for _ in 0..lay.n_slack() {
            colptr.push(rowval.len());
        }
        let p = CscMatrix::new(n, n, colptr, rowval, nzval);
        let q = vec![0.0; n];
        let mut b = vec![0.0; rows];
        // Placeholder bounds that keep the set-up problem feasible.
        for j in 0..lay.m {
            for c in 0..3 {
                b[lay.row_ub(j, c)] = 1.0;
                b[lay.row_lb(j, c)] = 1.0;
            }
        }
        let cones: Vec<SupportedConeT<f64>> =
            vec![ZeroConeT(6 * lay.m), NonnegativeConeT(rows - 6 * lay.m)];
        Ok(Self {
            lay,
            qp: ClarabelQp::new(p, a, q, b, &cones)?,
            step: vec![Vector3::zeros(); lay.m],
        })
    }

    /// Writes the data of the subproblem at the plan `controls` with evaluation `e`,
    /// trust radius `trust` (a fraction of each input limit) and penalty `rho`, and solves.
    pub fn solve(
        &mut self,
        problem: &Problem,
        goals: &[nalgebra::Vector2<f64>],
        controls: &[Vector3<f64>],
        e: &Evaluation,
        trust: f64,
        rho: f64,
    ) -> QpResult {
        let lay = self.lay;
        let m = lay.m;
        // A values, in pattern order.
        let mut k = 0;
        let nz = &mut self.qp.a.nzval;
        a_entries(&lay, problem, Some(e), |entry| {
            if let Some((_, v)) = entry {
                nz[k] = v;
                k += 1;
            }
        });
        // q: 2Rτ + ∂J_Σ/∂τ on controls; 2Q_i(p_i − g_i) + ∂J_Σ/∂μ on states; ρ on slacks.
        let tau_max = problem.model.tau_max();
        for j in 0..m {
            let g = e.control_gradient(problem, controls, j);
            for c in 0..3 {
                self.qp.q[lay.tau(j, c)] = g[c];
            }
        }
        for i in 1..=m {
            let g = e.state_gradient(problem, goals, i);
            for s in 0..6 {
                self.qp.q[lay.x(i, s)] = g[s];
            }
        }
        for kk in 0..lay.n_slack() {
            self.qp.q[9 * m + kk] = slack_price(rho, kk < m * lay.ls);
        }
        // b.
        for v in self.qp.b.iter_mut().take(6 * m) {
            *v = 0.0;
        }
        for j in 0..m {
            for c in 0..3 {
                let (ub, neg_lb) = control_box(tau_max[c], controls[j][c], trust);
                self.qp.b[lay.row_ub(j, c)] = ub;
                self.qp.b[lay.row_lb(j, c)] = neg_lb;
            }
        }
        for i in 1..=m {
            for l in 0..lay.l {
                self.qp.b[lay.row_lin(i, l)] = qp_margin(e.lin_margin[(i - 1) * lay.l + l]);
            }
            for d in 0..lay.d {
                self.qp.b[lay.row_col(i, d)] = qp_margin(e.col_margin[(i - 1) * lay.d + d]);
            }
        }
        for kk in 0..lay.n_slack() {
            self.qp.b[lay.row_slack(kk)] = 0.0;
        }
        // The yaw enters the dynamics through the rotation J(ψ), the model's strongest
        // nonlinearity: its deviation gets a trust region of its own.
        for i in 1..=m {
            self.qp.b[lay.row_psi(i, 0)] = trust * YAW_TRUST;
            self.qp.b[lay.row_psi(i, 1)] = trust * YAW_TRUST;
        }
        match self.qp.solve(false) {
            Some(it) => self
                .qp
                .finish(it, &mut self.step, 9 * m, lay.chance_rows(), m * lay.l),
            None => QpResult::failed(),
        }
    }
}

impl ClarabelQp {
    /// ½xᵀPx + qᵀx (P stored as its upper triangle).
    pub fn objective(&self) -> f64 {
        let x = &self.solver.solution.x;
        let mut quad = 0.0;
        for col in 0..self.p.n {
            for idx in self.p.colptr[col]..self.p.colptr[col + 1] {
                let row = self.p.rowval[idx];
                let v = self.p.nzval[idx] * x[row] * x[col];
                quad += if row == col { 0.5 * v } else { v };
            }
        }
        quad + self.q.iter().zip(x).map(|(a, b)| a * b).sum::<f64>()
    }

    /// max(‖Ax + s − b‖∞, ‖Px + q + Aᵀz‖∞, |sᵀz|) at Clarabel's solution.
    pub fn kkt_residual(&mut self) -> f64 {
        let sol = &self.solver.solution;
        let (x, z, s) = (&sol.x, &sol.z, &sol.s);
        // Primal: Ax + s − b.
        self.resid_m.copy_from_slice(s);
        for (r, b) in self.resid_m.iter_mut().zip(&self.b) {
            *r -= b;
        }
        for col in 0..self.a.n {
            for idx in self.a.colptr[col]..self.a.colptr[col + 1] {
                self.resid_m[self.a.rowval[idx]] += self.a.nzval[idx] * x[col];
            }
        }
        let rp = self.resid_m.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        // Dual: Px + q + Aᵀz (P symmetric from its upper triangle).
        self.resid_n.copy_from_slice(&self.q);
        for col in 0..self.p.n {
            for idx in self.p.colptr[col]..self.p.colptr[col + 1] {
                let row = self.p.rowval[idx];
                let v = self.p.nzval[idx];
                self.resid_n[row] += v * x[col];
                if row != col {
                    self.resid_n[col] += v * x[row];
                }
            }
        }
        for col in 0..self.a.n {
            for idx in self.a.colptr[col]..self.a.colptr[col + 1] {
                self.resid_n[col] += self.a.nzval[idx] * z[self.a.rowval[idx]];
            }
        }
        let rd = self.resid_n.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let gap = s.iter().zip(z).map(|(a, b)| a * b).sum::<f64>().abs();
        rp.max(rd).max(gap)
    }
}

/// The subproblem in either formulation.
pub(crate) enum Qp {
    /// States kept as variables (`Subproblem`).
    Banded(Subproblem),
    /// States eliminated (`crate::condensed::Condensed`).
    Condensed(crate::condensed::Condensed),
    /// States kept, solved by the Riccati interior-point method.
    Riccati(Box<crate::riccati::RiccatiQp>),
}

impl Qp {
    /// Lays out the subproblem of `problem` in `formulation`.
    pub fn new(problem: &Problem, formulation: crate::Formulation) -> Result<Self, RhcError> {
        Ok(match formulation {
            crate::Formulation::Banded => Self::Banded(Subproblem::new(problem)?),
            crate::Formulation::Condensed => {
                Self::Condensed(crate::condensed::Condensed::new(problem)?)
            }
            crate::Formulation::Riccati => {
                Self::Riccati(Box::new(crate::riccati::RiccatiQp::new(problem)))
            }
        })
    }

    /// Writes and solves the subproblem at the plan (see [`Subproblem::solve`]).
    pub fn solve(
        &mut self,
        problem: &Problem,
        goals: &[nalgebra::Vector2<f64>],
        controls: &[Vector3<f64>],
        e: &Evaluation,
        trust: f64,
        rho: f64,
    ) -> QpResult {
        match self {
            Self::Banded(q) => q.solve(problem, goals, controls, e, trust, rho),
            Self::Condensed(q) => q.solve(problem, goals, controls, e, trust, rho),
            Self::Riccati(q) => q.solve(problem, goals, controls, e, trust, rho),
        }
    }

    /// The control step of the last solve.
    pub fn step(&self) -> &[Vector3<f64>] {
        match self {
            Self::Banded(q) => &q.step,
            Self::Condensed(q) => &q.step,
            Self::Riccati(q) => &q.step,
        }
    }

    /// Wall time of the last Clarabel solve (µs).
    pub fn last_solve_us(&self) -> f64 {
        match self {
            Self::Banded(q) => q.qp.last_solve_us,
            Self::Condensed(q) => q.qp.last_solve_us,
            Self::Riccati(q) => q.last_solve_us,
        }
    }
}
