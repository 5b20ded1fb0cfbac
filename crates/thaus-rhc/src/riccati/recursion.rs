//! The Newton system of one interior-point iteration: H + GᵀWG formed stage by stage, the
//! slacks eliminated, the backward Riccati recursion and the forward pass.

use nalgebra::{Matrix6, Vector6};

use super::{Point, RiccatiQp};
use crate::dense::{
    Chol3, mm, mtm, mtv, mv, pose_mm, pose_mtm, pose_mtv, pose_mv, pose_riccati_into, sym_mtm,
};

impl RiccatiQp {
    /// Forms H + GᵀWG, eliminates the slacks and runs the backward Riccati recursion.
    /// Returns false if a stage Hessian is not positive definite.
    #[inline(never)]
    pub(super) fn factor(&mut self) -> bool {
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
            if self.psi2 != 0.0 {
                q[(2, 2)] += self.psi2;
            }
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
    pub(super) fn newton(&mut self, shift: f64, corrector: bool) -> f64 {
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
}
