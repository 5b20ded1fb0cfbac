//! Mehrotra's predictor–corrector iteration, its stopping rule and the solution it reports.

use nalgebra::{Vector3, Vector6};

use super::{Residuals, RiccatiQp, RiccatiSettings};
use crate::stage_qp::{QpSolution, slack_price};

impl RiccatiQp {
    pub(super) fn interior_point(&mut self) -> QpSolution {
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
}
