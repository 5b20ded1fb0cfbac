//! The [`StageQp`] as a sparse QP on Clarabel, the states kept as variables.
//!
//! Variables z = [δτ_0..δτ_{m−1} (3 each), δx_1..δx_m (6 each), s_lin (L·m), s_col (K·m)]:
//! deviations of the controls and the states from the current plan, and elastic slacks
//! of the chance constraints. The states are kept as variables (the banded, "sparse"
//! formulation) rather than eliminated (the condensed one): the KKT matrix is then banded,
//! its LDLᵀ factorisation costs O(m), and the solve time grows linearly with the horizon.
//!
//! minimise ½ zᵀPz + qᵀz  subject to  Az + s = b, s ∈ {0}^{6m} × ℝ₊^{6m + 2m(L+K)}:
//! * dynamics (zero cone): δx_i − A_{i−1}δx_{i−1} − B_{i−1}δτ_{i−1} = 0;
//! * controls (box): lb ≤ δτ ≤ ub, the input limits and the trust region together;
//! * linear chance constraints: αᵀδx_i − s ≤ h_i (the margin at the plan less the
//!   back-off);
//! * collision: nᵀδp_i − s ≤ c_i, K rows a stage: the half-plane tangent to the κ-ellipse
//!   of a diver or a circular structure, or a polygon's face;
//! * slacks: s ≥ 0, priced in q (an exact ℓ₁ penalty: the subproblem is always feasible);
//! * the yaw trust region ±δψ_i ≤ ψ_max.
//!
//! The sparsity pattern depends only on the subproblem's layout (m, L, K and the constant
//! normals α), so it is laid out once (`clarabel_qp.rs`).

// The layout is index arithmetic over several parallel arrays (controls, goals, rows,
// columns); explicit index loops read closer to the formulas than zipped iterators.
#![allow(clippy::needless_range_loop)]

use clarabel::algebra::CscMatrix;
use clarabel::solver::{NonnegativeConeT, SupportedConeT, ZeroConeT};
use nalgebra::{Matrix2, Vector3};

use crate::clarabel_qp::{ClarabelQp, ClarabelSettings, Layout, placeholder};
use crate::error::RhcError;
use crate::stage_qp::{LayoutMismatch, QpLayout, QpSolution, QpSolver, StageQp};

/// The banded layout's own columns and rows; the shared rows follow the 6m dynamics rows.
impl Layout {
    fn tau(&self, j: usize, c: usize) -> usize {
        3 * j + c
    }
    /// State column of stage i ∈ 1..=m.
    fn x(&self, i: usize, s: usize) -> usize {
        3 * self.m + 6 * (i - 1) + s
    }
    fn n(&self) -> usize {
        9 * self.m + self.ns()
    }
    fn row_dyn(&self, i: usize, s: usize) -> usize {
        6 * (i - 1) + s
    }
}

/// The banded QP and its persistent Clarabel solver.
pub(crate) struct BandedQp {
    lay: Layout,
    /// The layout the solver was built for.
    layout: QpLayout,
    qp: ClarabelQp,
    /// The control step δτ of the last solve.
    step: Vec<Vector3<f64>>,
}

/// Appends one column's entries in row order; used both to lay out the pattern (`values`
/// false: placeholders) and to refresh the values, so the two can never disagree.
fn a_entries(lay: &Layout, qp: &StageQp, values: bool, mut emit: impl FnMut(Option<(usize, f64)>)) {
    // `None` closes a column.
    let m = lay.m;
    // Control columns.
    for j in 0..m {
        for c in 0..3 {
            for s in 0..6 {
                emit(Some((
                    lay.row_dyn(j + 1, s),
                    placeholder(values, -qp.input_jacobians()[j][(s, c)]),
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
                        placeholder(values, -qp.state_jacobians()[i][(t, s)]),
                    )));
                }
            }
            for (l, alpha) in qp.linear_normals().iter().enumerate() {
                if alpha[s] != 0.0 {
                    emit(Some((lay.row_lin(i, l), alpha[s])));
                }
            }
            if s < 2 {
                for d in 0..lay.d {
                    let k = (i - 1) * lay.d + d;
                    emit(Some((
                        lay.row_col(i, d),
                        placeholder(values, qp.collision_normals()[k][s]),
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
    for k in 0..lay.ns() {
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

impl BandedQp {
    /// Lays out the QP for the layout of `qp` and builds the Clarabel solver once.
    pub fn new(qp: &StageQp, settings: &ClarabelSettings) -> Result<Self, RhcError> {
        let lay = Layout::new(qp, 6 * qp.horizon());
        let n = lay.n();
        let rows = lay.rows();
        // A, with placeholder values of the right pattern.
        let mut colptr = vec![0usize];
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        a_entries(&lay, qp, false, |entry| match entry {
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
        let r2 = qp.control_hessian();
        for j in 0..lay.m {
            for c in 0..3 {
                for c2 in 0..=c {
                    rowval.push(lay.tau(j, c2));
                    nzval.push(r2[(c2, c)]);
                }
                colptr.push(rowval.len());
            }
        }
        for i in 1..=lay.m {
            let q2: Matrix2<f64> = qp.position_hessians()[i - 1];
            for s in 0..6 {
                if s < 2 {
                    for s2 in 0..=s {
                        rowval.push(lay.x(i, s2));
                        nzval.push(q2[(s2, s)]);
                    }
                }
                // The heading term's diagonal entry, only with one (the pattern is fixed).
                if s == 2 && qp.heading_hessian() != 0.0 {
                    rowval.push(lay.x(i, 2));
                    nzval.push(qp.heading_hessian());
                }
                colptr.push(rowval.len());
            }
        }
        for _ in 0..lay.ns() {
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
            layout: qp.layout().clone(),
            qp: ClarabelQp::new(p, a, q, b, &cones, settings)?,
            step: vec![Vector3::zeros(); lay.m],
        })
    }
}

impl QpSolver for BandedQp {
    fn solve(&mut self, stage: &StageQp) -> Result<QpSolution, LayoutMismatch> {
        stage.check_layout(&self.layout)?;
        let lay = self.lay;
        let m = lay.m;
        // A values, in pattern order.
        let mut k = 0;
        let nz = &mut self.qp.a.nzval;
        a_entries(&lay, stage, true, |entry| {
            if let Some((_, v)) = entry {
                nz[k] = v;
                k += 1;
            }
        });
        // q: 2Rτ + ∂J_Σ/∂τ on controls; 2Q_i(p_i − g_i) + ∂J_Σ/∂μ on states; ρ on slacks.
        for j in 0..m {
            let g = stage.control_gradients()[j];
            for c in 0..3 {
                self.qp.q[lay.tau(j, c)] = g[c];
            }
        }
        for i in 1..=m {
            let g = stage.state_gradients()[i - 1];
            for s in 0..6 {
                self.qp.q[lay.x(i, s)] = g[s];
            }
        }
        let (price_lin, price_col) = stage.slack_prices();
        for kk in 0..lay.ns() {
            self.qp.q[9 * m + kk] = if kk < m * lay.ls {
                price_lin
            } else {
                price_col
            };
        }
        // b.
        for v in self.qp.b.iter_mut().take(6 * m) {
            *v = 0.0;
        }
        for j in 0..m {
            for c in 0..3 {
                self.qp.b[lay.row_ub(j, c)] = stage.control_upper()[j][c];
                self.qp.b[lay.row_lb(j, c)] = stage.control_lower()[j][c];
            }
        }
        for i in 1..=m {
            for l in 0..lay.l {
                self.qp.b[lay.row_lin(i, l)] = stage.linear_bounds()[(i - 1) * lay.l + l];
            }
            for d in 0..lay.d {
                self.qp.b[lay.row_col(i, d)] = stage.collision_bounds()[(i - 1) * lay.d + d];
            }
        }
        for kk in 0..lay.ns() {
            self.qp.b[lay.row_slack(kk)] = 0.0;
        }
        for i in 1..=m {
            self.qp.b[lay.row_psi(i, 0)] = stage.yaw_bound();
            self.qp.b[lay.row_psi(i, 1)] = stage.yaw_bound();
        }
        Ok(match self.qp.solve(false) {
            Some(it) => self
                .qp
                .finish(it, &mut self.step, 9 * m, lay.chance_rows(), m * lay.l),
            None => QpSolution::failed(),
        })
    }

    fn step(&self) -> &[Vector3<f64>] {
        &self.step
    }
}
