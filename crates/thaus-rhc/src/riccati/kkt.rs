//! The row products Gz, Gᵀλ and the residuals of the KKT conditions at an iterate.

use nalgebra::{Vector3, Vector6};

use super::{Point, Residuals, RiccatiQp};
use crate::dense::{mtv, mv, pose_mtv, pose_mv};

impl RiccatiQp {
    /// gz ← Gz at the iterate or the direction.
    pub(super) fn row_products(&mut self, at: Point) {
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
    pub(super) fn add_transpose(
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
    pub(super) fn residuals(&mut self) -> Residuals {
        let m = self.m;
        for j in 0..m {
            self.rd_u[j] = self.r2 * self.u[j] + self.g_u[j] - mtv(&self.b[j], &self.nu[j + 1]);
        }
        for i in 1..=m {
            let mut r = self.g_x[i] + self.nu[i];
            let qp = self.q2[i] * self.x[i].fixed_rows::<2>(0);
            r[0] += qp[0];
            r[1] += qp[1];
            if self.psi2 != 0.0 {
                r[2] += self.psi2 * self.x[i][2];
            }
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
}
