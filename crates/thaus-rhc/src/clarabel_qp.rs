//! What the two Clarabel layouts (`banded.rs`, `condensed.rs`) share: the QP in Clarabel's
//! form with its persistent solver, Clarabel's settings, and the summary of a solution.
//!
//! The sparsity pattern of each layout depends only on the subproblem's layout, so the
//! Clarabel solver is built once and each SCP iteration only overwrites values through
//! `update_A`, `update_q`, `update_b` (and `update_P` for the condensed layout): Clarabel has
//! no warm start of its own; what is saved is the set-up (allocation, symbolic
//! factorisation, equilibration).

// Index loops over the CSC arrays read closer to the sparse products than zips.
#![allow(clippy::needless_range_loop)]

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::Vector3;
use thaus_core::{InputError, validate};

use crate::error::RhcError;
use crate::stage_qp::{QpSolution, StageQp, slack_price};

/// `v` when the values are laid out, else the placeholder 1 that marks an entry of the
/// pattern.
#[inline]
pub(crate) fn placeholder(values: bool, v: f64) -> f64 {
    if values { v } else { 1.0 }
}

/// The settings of Clarabel on either layout. The defaults are Clarabel's own tolerances
/// with a limit of 100 iterations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClarabelSettings {
    /// Largest number of interior-point iterations (default 100).
    pub max_iterations: u32,
    /// Primal and dual feasibility tolerance (default 1e-8, Clarabel's).
    pub tol_feas: f64,
    /// Absolute duality-gap tolerance (default 1e-8, Clarabel's).
    pub tol_gap_abs: f64,
    /// Relative duality-gap tolerance (default 1e-8, Clarabel's).
    pub tol_gap_rel: f64,
    /// Clarabel's own printing on standard output (default off). It changes no result.
    pub verbose: bool,
}

impl Default for ClarabelSettings {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            tol_feas: 1e-8,
            tol_gap_abs: 1e-8,
            tol_gap_rel: 1e-8,
            verbose: false,
        }
    }
}

impl ClarabelSettings {
    /// Checks every field.
    ///
    /// # Errors
    ///
    /// [`InputError`] naming the first field out of its range.
    pub fn validate(&self) -> Result<(), InputError> {
        if self.max_iterations == 0 {
            return Err(validate::out_of_range(
                "clarabel.max_iterations",
                0.0,
                ">= 1",
            ));
        }
        validate::positive("clarabel.tol_feas", self.tol_feas)?;
        validate::positive("clarabel.tol_gap_abs", self.tol_gap_abs)?;
        validate::positive("clarabel.tol_gap_rel", self.tol_gap_rel)?;
        Ok(())
    }

    /// Clarabel's settings.
    fn clarabel(&self) -> Result<DefaultSettings<f64>, RhcError> {
        self.validate()?;
        // Iterative refinement off: measured on S5 it halves the solve time (the KKT
        // solves dominate) while the KKT residual of converged subproblems stays below
        // 1e-9. Clarabel's default tolerances (1e-8): measured on S5, 1e-7 and 1e-6 save
        // no interior-point iterations worth having.
        DefaultSettingsBuilder::default()
            .iterative_refinement_enable(false)
            .verbose(self.verbose)
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .max_iter(self.max_iterations)
            .tol_feas(self.tol_feas)
            .tol_gap_abs(self.tol_gap_abs)
            .tol_gap_rel(self.tol_gap_rel)
            .max_threads(1)
            .build()
            .map_err(|e| RhcError::Solver(format!("Clarabel settings: {e}")))
    }
}

/// The index arithmetic both Clarabel layouts share: after the `first` rows (the
/// linearised dynamics of the banded layout, none in the condensed one), the same
/// inequality rows in the same order — control box upper and lower, the linear chance
/// rows, the collision rows, the slack bounds, the yaw trust region — and the elastic
/// slacks, one per stage for the linear constraints (their ℓ₁ penalty is on the stage's
/// largest violation) and one per collision constraint.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Layout {
    pub m: usize,
    /// Linear constraints per stage.
    pub l: usize,
    /// Collision rows per stage (divers, then structures).
    pub d: usize,
    /// Linear-constraint slacks per stage (1 if there are linear constraints).
    pub ls: usize,
    /// Rows before the inequalities.
    first: usize,
}

impl Layout {
    pub fn new(qp: &StageQp, first: usize) -> Self {
        let l = qp.linear_count();
        Self {
            m: qp.horizon(),
            l,
            d: qp.collision_count(),
            ls: usize::from(l > 0),
            first,
        }
    }
    /// The number of elastic slacks.
    pub fn ns(&self) -> usize {
        self.m * (self.ls + self.d)
    }
    /// Upper control-box row of stage j's component c.
    pub fn row_ub(&self, j: usize, c: usize) -> usize {
        self.first + 3 * j + c
    }
    /// Lower control-box row of stage j's component c.
    pub fn row_lb(&self, j: usize, c: usize) -> usize {
        self.first + 3 * self.m + 3 * j + c
    }
    /// Row of linear constraint l at stage i ∈ 1..=m.
    pub fn row_lin(&self, i: usize, l: usize) -> usize {
        self.first + 6 * self.m + (i - 1) * self.l + l
    }
    /// Row of collision row d (a diver or a structure) at stage i ∈ 1..=m.
    pub fn row_col(&self, i: usize, d: usize) -> usize {
        self.first + 6 * self.m + self.m * self.l + (i - 1) * self.d + d
    }
    /// First row of the chance constraints, and their count.
    pub fn chance_rows(&self) -> (usize, usize) {
        (self.first + 6 * self.m, self.m * (self.l + self.d))
    }
    /// Row of the bound s_k ≥ 0.
    pub fn row_slack(&self, k: usize) -> usize {
        self.first + 6 * self.m + self.m * (self.l + self.d) + k
    }
    /// Trust-region rows on the yaw deviation of stage i: upper (s = 0), lower (s = 1).
    pub fn row_psi(&self, i: usize, s: usize) -> usize {
        self.first + 6 * self.m + self.m * (self.l + self.d) + self.ns() + 2 * (i - 1) + s
    }
    /// The number of rows.
    pub fn rows(&self) -> usize {
        self.first + 6 * self.m + self.m * (self.l + self.d) + self.ns() + 2 * self.m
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
    ) -> QpSolution {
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
        QpSolution {
            solved: true,
            objective: self.objective(),
            max_chance_dual,
            max_slack,
            kkt_residual: self.kkt_residual(),
            iterations,
        }
    }

    /// Builds the solver once, on the pattern of P and A.
    pub fn new(
        p: CscMatrix<f64>,
        a: CscMatrix<f64>,
        q: Vec<f64>,
        b: Vec<f64>,
        cones: &[SupportedConeT<f64>],
        settings: &ClarabelSettings,
    ) -> Result<Self, RhcError> {
        let solver = DefaultSolver::new(&p, &q, &a, &b, cones, settings.clarabel()?)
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
        self.solver.solve();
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_tolerances_are_clarabels() {
        let ours = ClarabelSettings::default();
        let theirs = DefaultSettings::<f64>::default();
        assert_eq!(ours.tol_feas, theirs.tol_feas);
        assert_eq!(ours.tol_gap_abs, theirs.tol_gap_abs);
        assert_eq!(ours.tol_gap_rel, theirs.tol_gap_rel);
        let bad = ClarabelSettings {
            tol_feas: 0.0,
            ..ours
        };
        assert_eq!(bad.validate().unwrap_err().field(), "clarabel.tol_feas");
    }
}
