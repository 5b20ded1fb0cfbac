//! The condensed formulation of the SCP subproblem: the state deviations are eliminated,
//! δx_i = Σ_{j<i} Φ_{i,j} δτ_j with Φ_{i,i−1} = B_{i−1} and Φ_{i,j} = A_{i−1}Φ_{i−1,j}, so
//! the QP has only the control steps and the elastic slacks as variables. Its Hessian
//! 2R + Σ_i G_iᵀ(2Q_i)G_i (G_i the position rows of Φ_{i,·}) is dense, and so are the
//! constraint rows of late stages: fewer variables than the banded form, but a dense
//! KKT block whose factorisation grows as O(m³). Same constraints, same slacks, same
//! trust regions as `banded.rs`: both solve the same [`StageQp`].

#![allow(clippy::needless_range_loop)]

use clarabel::algebra::CscMatrix;
use clarabel::solver::{NonnegativeConeT, SupportedConeT};
use nalgebra::{Matrix2x3, Matrix6x3, Vector3, Vector6};

use crate::clarabel_qp::{ClarabelQp, ClarabelSettings, Layout, placeholder};
use crate::error::RhcError;
use crate::stage_qp::{LayoutMismatch, QpLayout, QpSolution, QpSolver, StageQp};

/// The condensed QP and its persistent solver.
pub(crate) struct CondensedQp {
    lay: Layout,
    /// The layout the solver was built for.
    layout: QpLayout,
    qp: ClarabelQp,
    /// ∂J/∂δx_i through the states (scratch).
    gx: Vec<Vector6<f64>>,
    /// Φ_{i,j} for 1 ≤ i ≤ m, 0 ≤ j < i, at `phi_index(i, j)`.
    phi: Vec<Matrix6x3<f64>>,
    /// 2Q_iΦ_{i,j} restricted to the position rows (scratch for the Hessian).
    wphi: Vec<Matrix2x3<f64>>,
    /// Dense Hessian of the controls, row-major 3m × 3m (scratch).
    h: Vec<f64>,
    /// The control step δτ of the last solve.
    step: Vec<Vector3<f64>>,
}

fn phi_index(i: usize, j: usize) -> usize {
    (i - 1) * i / 2 + j
}

/// Emits A column by column, rows increasing; `None` closes a column. With `values`
/// false the values are placeholders of the right pattern.
fn a_entries(
    lay: &Layout,
    phi: &[Matrix6x3<f64>],
    qp: &StageQp,
    values: bool,
    mut emit: impl FnMut(Option<(usize, f64)>),
) {
    {
        let m = lay.m;
        let me = lay;
        for j in 0..m {
            for c in 0..3 {
                emit(Some((me.row_ub(j, c), 1.0)));
                emit(Some((me.row_lb(j, c), -1.0)));
                for i in j + 1..=m {
                    let col = phi[phi_index(i, j)].column(c).into_owned();
                    for (l, alpha) in qp.linear_normals().iter().enumerate() {
                        emit(Some((
                            me.row_lin(i, l),
                            placeholder(values, alpha.dot(&col)),
                        )));
                    }
                }
                for i in j + 1..=m {
                    let col = phi[phi_index(i, j)].column(c).into_owned();
                    for d in 0..me.d {
                        let v = if values {
                            // The margin's gradient ∇g = −n.
                            let g = -qp.collision_normals()[(i - 1) * me.d + d];
                            -(g[0] * col[0] + g[1] * col[1])
                        } else {
                            1.0
                        };
                        emit(Some((me.row_col(i, d), v)));
                    }
                }
                for i in j + 1..=m {
                    let v = phi[phi_index(i, j)][(2, c)];
                    emit(Some((me.row_psi(i, 0), placeholder(values, v))));
                    emit(Some((me.row_psi(i, 1), -placeholder(values, v))));
                }
                emit(None);
            }
        }
        for k in 0..me.ns() {
            if k < m * me.ls {
                for l in 0..me.l {
                    emit(Some((me.row_lin(k + 1, l), -1.0)));
                }
            } else {
                let kc = k - m * me.ls;
                emit(Some((me.row_col(kc / me.d + 1, kc % me.d), -1.0)));
            }
            emit(Some((me.row_slack(k), -1.0)));
            emit(None);
        }
    }
}

impl CondensedQp {
    /// Lays out the condensed QP for the layout of `qp` and builds its solver once.
    pub fn new(qp: &StageQp, settings: &ClarabelSettings) -> Result<Self, RhcError> {
        let m = qp.horizon();
        let me = Layout::new(qp, 0);
        let phi = vec![Matrix6x3::zeros(); m * (m + 1) / 2];
        let n = 3 * m + me.ns();
        let rows = me.rows();
        let mut colptr = vec![0usize];
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        a_entries(&me, &phi, qp, false, |entry| match entry {
            Some((r, v)) => {
                rowval.push(r);
                nzval.push(v);
            }
            None => colptr.push(rowval.len()),
        });
        let a = CscMatrix::new(rows, n, colptr, rowval, nzval);
        // P: the dense upper triangle over the controls; a positive diagonal placeholder
        // keeps the set-up problem convex.
        let mut colptr = vec![0usize];
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        for col in 0..3 * m {
            for row in 0..=col {
                rowval.push(row);
                nzval.push(if row == col { 1.0 } else { 0.0 });
            }
            colptr.push(rowval.len());
        }
        for _ in 0..me.ns() {
            colptr.push(rowval.len());
        }
        let p = CscMatrix::new(n, n, colptr, rowval, nzval);
        let mut b = vec![0.0; rows];
        for j in 0..m {
            for c in 0..3 {
                b[me.row_ub(j, c)] = 1.0;
                b[me.row_lb(j, c)] = 1.0;
            }
        }
        let cones: Vec<SupportedConeT<f64>> = vec![NonnegativeConeT(rows)];
        Ok(Self {
            lay: me,
            layout: qp.layout().clone(),
            qp: ClarabelQp::new(p, a, vec![0.0; n], b, &cones, settings)?,
            gx: vec![Vector6::zeros(); m + 1],
            phi,
            wphi: vec![Matrix2x3::zeros(); m * (m + 1) / 2],
            h: vec![0.0; 9 * m * m],
            step: vec![Vector3::zeros(); m],
        })
    }
}

impl QpSolver for CondensedQp {
    fn solve(&mut self, stage: &StageQp) -> Result<QpSolution, LayoutMismatch> {
        stage.check_layout(&self.layout)?;
        let m = self.lay.m;
        let lay = self.lay;
        let a_mats = stage.state_jacobians();
        let b_mats = stage.input_jacobians();
        // Sensitivities Φ.
        for i in 1..=m {
            self.phi[phi_index(i, i - 1)] = b_mats[i - 1];
            for j in 0..i - 1 {
                self.phi[phi_index(i, j)] = a_mats[i - 1] * self.phi[phi_index(i - 1, j)];
            }
        }
        // A values, in pattern order.
        let mut nz = std::mem::take(&mut self.qp.a.nzval);
        let mut k = 0;
        a_entries(&lay, &self.phi, stage, true, |entry| {
            if let Some((_, v)) = entry {
                nz[k] = v;
                k += 1;
            }
        });
        self.qp.a.nzval = nz;
        // Hessian H = 2R ⊕ … + Σ_i G_iᵀ(2Q_i)G_i, dense, then into P's upper triangle.
        let n3 = 3 * m;
        self.h.iter_mut().for_each(|v| *v = 0.0);
        let r2 = *stage.control_hessian();
        for j in 0..m {
            for c in 0..3 {
                for c2 in 0..3 {
                    self.h[(3 * j + c) * n3 + 3 * j + c2] = r2[(c, c2)];
                }
            }
        }
        for i in 1..=m {
            let q2 = stage.position_hessians()[i - 1];
            for j in 0..i {
                let pos = self.phi[phi_index(i, j)].fixed_rows::<2>(0).into_owned();
                self.wphi[phi_index(i, j)] = q2 * pos;
            }
            for j in 0..i {
                let pj = self.phi[phi_index(i, j)].fixed_rows::<2>(0).into_owned();
                for j2 in j..i {
                    let blk = pj.transpose() * self.wphi[phi_index(i, j2)];
                    for c in 0..3 {
                        for c2 in 0..3 {
                            self.h[(3 * j + c) * n3 + 3 * j2 + c2] += blk[(c, c2)];
                        }
                    }
                }
            }
            // The heading term: 2w_ψ·(row ψ of G_i)ᵀ(row ψ of G_i).
            let psi2 = stage.heading_hessian();
            if psi2 != 0.0 {
                for j in 0..i {
                    let yj = self.phi[phi_index(i, j)].row(2).into_owned();
                    for j2 in j..i {
                        let yj2 = self.phi[phi_index(i, j2)].row(2).into_owned();
                        for c in 0..3 {
                            for c2 in 0..3 {
                                self.h[(3 * j + c) * n3 + 3 * j2 + c2] += psi2 * yj[c] * yj2[c2];
                            }
                        }
                    }
                }
            }
        }
        let mut idx = 0;
        for col in 0..n3 {
            for row in 0..=col {
                // Upper triangle: row ≤ col; blocks were accumulated for j ≤ j2.
                let v = if row / 3 == col / 3 {
                    0.5 * (self.h[row * n3 + col] + self.h[col * n3 + row])
                } else {
                    self.h[row * n3 + col]
                };
                self.qp.p.nzval[idx] = v;
                idx += 1;
            }
        }
        // q: ∂J/∂τ through the states, plus 2Rτ and the covariance gradient.
        let gx = &mut self.gx;
        gx[1..].copy_from_slice(stage.state_gradients());
        for j in 0..m {
            let mut g = stage.control_gradients()[j];
            for i in j + 1..=m {
                g += self.phi[phi_index(i, j)].transpose() * gx[i];
            }
            for c in 0..3 {
                self.qp.q[3 * j + c] = g[c];
            }
        }
        let (price_lin, price_col) = stage.slack_prices();
        for kk in 0..lay.ns() {
            self.qp.q[3 * m + kk] = if kk < m * lay.ls {
                price_lin
            } else {
                price_col
            };
        }
        // b.
        for j in 0..m {
            for c in 0..3 {
                self.qp.b[lay.row_ub(j, c)] = stage.control_upper()[j][c];
                self.qp.b[lay.row_lb(j, c)] = stage.control_lower()[j][c];
            }
        }
        for i in 1..=m {
            for l in 0..lay.l {
                let r = lay.row_lin(i, l);
                self.qp.b[r] = stage.linear_bounds()[(i - 1) * lay.l + l];
            }
            for d in 0..lay.d {
                let r = lay.row_col(i, d);
                self.qp.b[r] = stage.collision_bounds()[(i - 1) * lay.d + d];
            }
            let (r0, r1) = (lay.row_psi(i, 0), lay.row_psi(i, 1));
            self.qp.b[r0] = stage.yaw_bound();
            self.qp.b[r1] = stage.yaw_bound();
        }
        for kk in 0..lay.ns() {
            let r = lay.row_slack(kk);
            self.qp.b[r] = 0.0;
        }
        Ok(match self.qp.solve(true) {
            Some(it) => self
                .qp
                .finish(it, &mut self.step, 3 * m, lay.chance_rows(), m * lay.l),
            None => QpSolution::failed(),
        })
    }

    fn step(&self) -> &[Vector3<f64>] {
        &self.step
    }
}
