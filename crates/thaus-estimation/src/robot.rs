//! The robot as a filter model: the coupled dynamics of `thaus-dynamics` with the pose
//! measurement of eq. 23.

use nalgebra::{Matrix3, Matrix3x6, Matrix6, Matrix6x3, Vector3};
use thaus_core::{angle, params, validate};
use thaus_dynamics::coupled::{CoupledModel, Input, State};

use crate::error::EstimationError;
use crate::model::Model;

/// A robot pose measurement y = (x, y, ψ) (m, m, rad).
pub type PoseMeasurement = Vector3<f64>;

/// Index of the yaw ψ in the robot state and in the pose measurement.
const YAW: usize = 2;

/// The robot model of the filters (paper eqs. 22–23): the discrete coupled dynamics
/// f_d (RK4, ψ wrapped) with W = [`CoupledModel::process_noise`], and the pose
/// measurement y = Cμ + γ, C = [I₃ 0₃], γ ~ 𝒩(0, V).
///
/// Angles: the yaw innovation is the wrapped difference
/// [`angle::diff`]`(y_ψ, ψ̂)`, the updated ψ is re-wrapped into [−π, π), and the state
/// error used for NEES wraps its yaw component.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotModel {
    dynamics: CoupledModel,
    v: Matrix3<f64>,
    hessian: VelocityHessians,
    /// Whether the filter prediction adds the second-order term.
    second_order: bool,
}

/// The constant parts of the Hessians of the continuous velocity dynamics (the
/// bilinear Coriolis products and the quadratic damping), and dt.
#[derive(Debug, Clone, Copy, PartialEq)]
struct VelocityHessians {
    /// ∂²u̇/∂v∂r = M₂₂/M₁₁.
    a_vr: f64,
    /// ∂²v̇/∂u∂r = −M₁₁/M₂₂.
    b_ur: f64,
    /// ∂²ṙ/∂u∂v = (M₁₁ − M₂₂)/M₃₃.
    c_uv: f64,
    /// 2X_{u|u|}/M₁₁, 2Y_{v|v|}/M₂₂, 2N_{r|r|}/M₃₃: ∂²(damping)/∂ν² = these times sgn ν.
    damp2: [f64; 3],
    /// The step dt (s).
    dt: f64,
}

impl VelocityHessians {
    fn of(dynamics: &CoupledModel) -> Self {
        let p = dynamics.params();
        let md = p.mass_diagonal();
        Self {
            a_vr: md[1] / md[0],
            b_ur: -md[0] / md[1],
            c_uv: (md[0] - md[1]) / md[2],
            damp2: [
                2.0 * p.x_uu / md[0],
                2.0 * p.y_vv / md[1],
                2.0 * p.n_rr / md[2],
            ],
            dt: dynamics.dt(),
        }
    }

    /// Cq_kl = ½ tr(H_k P H_l P) for the continuous Hessians H_u, H_v, H_r of
    /// (u̇, v̇, ṙ) in the velocity block, at the velocity `nu` (only the signs of the
    /// damping terms depend on it), in closed form. With the bilinear form
    /// B(S, S') = ½ tr(S P S' P), E_aa the diagonal units and F_ab = E_ab + E_ba:
    /// B(E_aa, E_bb) = ½P_ab², B(E_aa, F_bc) = P_ab P_ac, B(F_ab, F_cd) = P_bc P_ad +
    /// P_bd P_ac, and H_u = h_u E_uu + a F_vr, H_v = h_v E_vv + b F_ur,
    /// H_r = h_r E_rr + c F_uv.
    #[inline]
    fn quadratic_cov(&self, nu: &Vector3<f64>, p: &Matrix3<f64>) -> Matrix3<f64> {
        let [hu, hv, hr] = [0, 1, 2].map(|k| self.damp2[k] * nu[k].signum());
        let (a, b, c) = (self.a_vr, self.b_ur, self.c_uv);
        let (p00, p11, p22) = (p[(0, 0)], p[(1, 1)], p[(2, 2)]);
        let (p01, p02, p12) = (p[(0, 1)], p[(0, 2)], p[(1, 2)]);
        let uu =
            0.5 * hu * hu * p00 * p00 + 2.0 * hu * a * p01 * p02 + a * a * (p12 * p12 + p11 * p22);
        let vv =
            0.5 * hv * hv * p11 * p11 + 2.0 * hv * b * p01 * p12 + b * b * (p02 * p02 + p00 * p22);
        let rr =
            0.5 * hr * hr * p22 * p22 + 2.0 * hr * c * p02 * p12 + c * c * (p01 * p01 + p00 * p11);
        let uv = 0.5 * hu * hv * p01 * p01
            + hu * b * p00 * p02
            + a * hv * p11 * p12
            + a * b * (p02 * p12 + p22 * p01);
        let ur = 0.5 * hu * hr * p02 * p02
            + hu * c * p00 * p01
            + a * hr * p12 * p22
            + a * c * (p02 * p11 + p12 * p01);
        let vr = 0.5 * hv * hr * p12 * p12
            + hv * c * p01 * p11
            + b * hr * p02 * p22
            + b * c * (p02 * p01 + p12 * p00);
        Matrix3::new(uu, uv, ur, uv, vv, vr, ur, vr, rr)
    }

    /// The Hessians themselves (for tests of the closed form).
    #[cfg(test)]
    fn hessians(&self, nu: &Vector3<f64>) -> [Matrix3<f64>; 3] {
        let [hu, hv, hr] = [0, 1, 2].map(|k| self.damp2[k] * nu[k].signum());
        let (a, b, c) = (self.a_vr, self.b_ur, self.c_uv);
        [
            Matrix3::new(hu, 0.0, 0.0, 0.0, 0.0, a, 0.0, a, 0.0),
            Matrix3::new(0.0, 0.0, b, 0.0, hv, 0.0, b, 0.0, 0.0),
            Matrix3::new(0.0, c, 0.0, c, 0.0, 0.0, 0.0, 0.0, hr),
        ]
    }
}

impl RobotModel {
    /// The reference robot: [`CoupledModel::reference`] (Table IV, dt = 0.25 s) and the
    /// docs/spec.md §3 V = diag(0.2², 0.2², 0.05²).
    pub fn reference() -> Self {
        Self::with_dynamics(CoupledModel::reference())
    }

    /// A robot with the given dynamics and docs/spec.md §3 V (a sensor property: it does
    /// not scale with dt).
    pub fn with_dynamics(dynamics: CoupledModel) -> Self {
        Self {
            dynamics,
            v: reference_v(),
            hessian: VelocityHessians::of(&dynamics),
            second_order: true,
        }
    }

    /// A robot with the given dynamics and measurement covariance `v`.
    ///
    /// # Errors
    /// [`EstimationError::Input`] naming `measurement_cov` if `v` is not finite,
    /// symmetric and positive definite.
    pub fn new(dynamics: CoupledModel, v: Matrix3<f64>) -> Result<Self, EstimationError> {
        validate::pd("measurement_cov", &v)?;
        Ok(Self {
            v,
            ..Self::with_dynamics(dynamics)
        })
    }

    /// The coupled dynamics.
    pub fn dynamics(&self) -> &CoupledModel {
        &self.dynamics
    }

    /// The same robot without the second-order term: the filter's prediction is then
    /// the paper's first-order eq. 31 (with E5), the map the planner's
    /// [`BeliefPropagator`](crate::BeliefPropagator) uses. Every constructor includes
    /// the term; this is for comparing with the first-order EKF, or with the
    /// propagator.
    pub fn first_order(self) -> Self {
        Self {
            second_order: false,
            ..self
        }
    }

    /// Whether [`Model::add_second_order_cov`] adds the second-order term (true unless
    /// made [`first_order`](RobotModel::first_order)).
    pub fn is_second_order(&self) -> bool {
        self.second_order
    }
}

impl Default for RobotModel {
    fn default() -> Self {
        Self::reference()
    }
}

fn reference_v() -> Matrix3<f64> {
    let s = params::ROBOT_V_STD;
    Matrix3::from_diagonal(&Vector3::new(s[0] * s[0], s[1] * s[1], s[2] * s[2]))
}

impl Model<6, 3, 3> for RobotModel {
    #[inline]
    fn step(&self, x: &State, u: &Input) -> State {
        self.dynamics.step(x, u)
    }

    #[inline]
    fn step_with_jacobians(&self, x: &State, u: &Input) -> (State, Matrix6<f64>, Matrix6x3<f64>) {
        self.dynamics.step_with_jacobians(x, u)
    }

    #[inline]
    fn process_cov(&self) -> Matrix6<f64> {
        *self.dynamics.process_noise()
    }

    /// AΣAᵀ + W with the structure of the coupled model's A (see
    /// [`thaus_dynamics::coupled`], "Exact Jacobians"): nothing depends on (x, y), so
    /// the x and y columns of A are e_x, e_y, its ψ column is (∂x/∂ψ, ∂y/∂ψ, 1, 0, 0, 0)
    /// and its velocity rows vanish on the pose columns — 23 of A's 36 entries may be
    /// nonzero. The product skips the others and nothing else: every sum keeps the
    /// order of the dense product's (ΣAᵀ column by column, then one triangle of dot
    /// products), and a skipped term is an exact zero, so the result is the dense one
    /// bit for bit (a test checks it), in about two thirds of its multiplications.
    #[inline]
    fn predicted_cov(
        &self,
        a: &Matrix6<f64>,
        cov: &Matrix6<f64>,
        w: &Matrix6<f64>,
    ) -> Matrix6<f64> {
        debug_assert!(
            (0..6).all(|i| (0..2).all(|j| a[(i, j)] == f64::from(u8::from(i == j))))
                && (3..6).all(|i| a[(i, 2)] == 0.0)
                && a[(2, 2)] == 1.0,
            "not the coupled model's Jacobian: {a}"
        );
        let c = |k: usize| cov.column(k);
        // T = ΣAᵀ, column i = Σ_k Σ_{·k}·A_ik with k ascending, as the dense product
        // (A_ii = 1 for the pose rows, and the dense product's leading ±0 terms vanish).
        let t = [
            c(0) + c(2) * a[(0, 2)] + c(3) * a[(0, 3)] + c(4) * a[(0, 4)] + c(5) * a[(0, 5)],
            c(1) + c(2) * a[(1, 2)] + c(3) * a[(1, 3)] + c(4) * a[(1, 4)] + c(5) * a[(1, 5)],
            c(2) + c(3) * a[(2, 3)] + c(4) * a[(2, 4)] + c(5) * a[(2, 5)],
            c(3) * a[(3, 3)] + c(4) * a[(3, 4)] + c(5) * a[(3, 5)],
            c(3) * a[(4, 3)] + c(4) * a[(4, 4)] + c(5) * a[(4, 5)],
            c(3) * a[(5, 3)] + c(4) * a[(5, 4)] + c(5) * a[(5, 5)],
        ];
        // (AΣAᵀ)_ji = A_{j·}·T_{·i}, r ascending, over the nonzeros of A's row j.
        let row = |j: usize, ti: &State| match j {
            0 => {
                ti[0]
                    + ti[2] * a[(0, 2)]
                    + ti[3] * a[(0, 3)]
                    + ti[4] * a[(0, 4)]
                    + ti[5] * a[(0, 5)]
            }
            1 => {
                ti[1]
                    + ti[2] * a[(1, 2)]
                    + ti[3] * a[(1, 3)]
                    + ti[4] * a[(1, 4)]
                    + ti[5] * a[(1, 5)]
            }
            2 => ti[2] + ti[3] * a[(2, 3)] + ti[4] * a[(2, 4)] + ti[5] * a[(2, 5)],
            _ => ti[3] * a[(j, 3)] + ti[4] * a[(j, 4)] + ti[5] * a[(j, 5)],
        };
        // One triangle, mirrored. W is stored symmetrised by the coupled model, so
        // w_ij = (w_ij + w_ji)/2 exactly.
        let mut out = Matrix6::zeros();
        for j in 0..6 {
            for i in j..6 {
                let v = row(j, &t[i]) + w[(i, j)];
                out[(i, j)] = v;
                out[(j, i)] = v;
            }
        }
        out
    }

    /// The second-order term of the coupled model (crate docs, "The second-order
    /// term"): with the velocity block Σ_νν of Σ, the half-step map
    /// M = (I + A_νν)/2, P_m = M Σ_νν Mᵀ, the continuous Hessians H_k of (u̇, v̇, ṙ)
    /// and Ψ = (dt/2)·(I + A) restricted to the rows (ψ, u, v, r) and the velocity
    /// columns,
    ///
    /// ```text
    /// Σ_{i|i−1}[ψνr, ψνr] += Ψ Cq Ψᵀ,   (Cq)_kl = ½ tr(H_k P_m H_l P_m),
    /// ```
    ///
    /// which is ½ tr(T_j Σ T_l Σ) for the midpoint-rule discrete Hessians
    /// T_j = Σ_k Ψ_jk MᵀH_kM. The x and y rows are left out (see the crate docs).
    #[inline]
    fn add_second_order_cov(
        &self,
        x: &State,
        _u: &Input,
        a: &Matrix6<f64>,
        cov: &Matrix6<f64>,
        cov_next: &mut Matrix6<f64>,
    ) {
        if !self.second_order {
            return;
        }
        let hs = &self.hessian;
        let half = 0.5 * hs.dt;
        // Ψ on the rows (ψ, u, v, r), and M = Ψ_νν/dt = (I + A_νν)/2. Plain arrays:
        // every product below is 3×3 or 4×3, and symmetric results are computed once.
        let mut psi = [[0.0; 3]; 4];
        let mut m = [[0.0; 3]; 3];
        for k in 0..3 {
            psi[0][k] = half * a[(2, 3 + k)];
            for i in 0..3 {
                let id = f64::from(u8::from(i == k));
                m[i][k] = 0.5 * (a[(3 + i, 3 + k)] + id);
                psi[1 + i][k] = hs.dt * m[i][k];
            }
        }
        // P_m = M Σ_νν Mᵀ.
        let mut mp = [[0.0; 3]; 3];
        for (i, row) in mp.iter_mut().enumerate() {
            for (k, e) in row.iter_mut().enumerate() {
                *e = (0..3).map(|l| m[i][l] * cov[(3 + l, 3 + k)]).sum();
            }
        }
        let mut p_m = Matrix3::zeros();
        for j in 0..3 {
            for i in j..3 {
                let v = (0..3).map(|l| mp[i][l] * m[j][l]).sum();
                p_m[(i, j)] = v;
                p_m[(j, i)] = v;
            }
        }
        let cq = hs.quadratic_cov(&x.fixed_rows::<3>(3).into_owned(), &p_m);
        // Ψ Cq Ψᵀ, one triangle.
        let mut z = [[0.0; 3]; 4];
        for (zi, pi) in z.iter_mut().zip(&psi) {
            for (k, e) in zi.iter_mut().enumerate() {
                *e = (0..3).map(|l| pi[l] * cq[(l, k)]).sum();
            }
        }
        for j in 0..4 {
            for i in j..4 {
                let q: f64 = (0..3).map(|l| z[i][l] * psi[j][l]).sum();
                let v = cov_next[(2 + i, 2 + j)] + q;
                cov_next[(2 + i, 2 + j)] = v;
                cov_next[(2 + j, 2 + i)] = v;
            }
        }
    }

    #[inline]
    fn measurement_matrix(&self) -> Matrix3x6<f64> {
        Matrix3x6::identity()
    }

    #[inline]
    fn measurement_cov(&self) -> Matrix3<f64> {
        self.v
    }

    #[inline]
    fn innovation(&self, y: &PoseMeasurement, y_hat: &PoseMeasurement) -> PoseMeasurement {
        let mut nu = y - y_hat;
        nu[YAW] = angle::diff(y[YAW], y_hat[YAW]);
        nu
    }

    #[inline]
    fn difference(&self, a: &State, b: &State) -> State {
        let mut d = a - b;
        d[YAW] = angle::diff(a[YAW], b[YAW]);
        d
    }

    #[inline]
    fn normalize(&self, x: &mut State) {
        x[YAW] = angle::wrap(x[YAW]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::{Ekf, FilterSettings, UpdateOutcome};
    use std::f64::consts::PI;
    use thaus_core::testing::assert_close;
    use thaus_core::{Gaussian, InputError};

    /// The second-order term from the exact Hessians T_j = ∂²f_d,j/∂x² of the RK4 map,
    /// by central differences of its exact Jacobian: ½ tr(T_j Σ T_k Σ).
    fn exact_second_order(
        m: &RobotModel,
        x: &State,
        u: &Input,
        cov: &Matrix6<f64>,
    ) -> Matrix6<f64> {
        const H: f64 = 1e-5;
        let mut t = [Matrix6::<f64>::zeros(); 6];
        for b in 0..6 {
            let (mut xp, mut xm) = (*x, *x);
            xp[b] += H;
            xm[b] -= H;
            let d = (m.dynamics().step_with_jacobians(&xp, u).1
                - m.dynamics().step_with_jacobians(&xm, u).1)
                / (2.0 * H);
            for (j, tj) in t.iter_mut().enumerate() {
                for a in 0..6 {
                    tj[(a, b)] = d[(j, a)];
                }
            }
        }
        let tp = t.map(|tj| (tj + tj.transpose()) * 0.5 * cov);
        Matrix6::from_fn(|j, k| 0.5 * (tp[j] * tp[k]).trace())
    }

    fn added(m: &RobotModel, x: &State, u: &Input, cov: &Matrix6<f64>) -> Matrix6<f64> {
        let (_, a, _) = m.step_with_jacobians(x, u);
        let mut out = Matrix6::zeros();
        m.add_second_order_cov(x, u, &a, cov, &mut out);
        out
    }

    /// States of the S5 envelope: cruising, turning while sliding, reversing, hovering.
    fn cases() -> [(State, Input, Matrix6<f64>); 4] {
        let d = |s: [f64; 6]| Matrix6::from_diagonal(&State::from(s.map(|v| v * v)));
        let mut coupled = d([0.2, 0.2, 0.03, 0.18, 0.16, 0.1]);
        coupled[(3, 4)] = 0.3 * 0.18 * 0.16;
        coupled[(4, 3)] = coupled[(3, 4)];
        coupled[(4, 5)] = -0.4 * 0.16 * 0.1;
        coupled[(5, 4)] = coupled[(4, 5)];
        coupled[(2, 5)] = 0.5 * 0.03 * 0.1;
        coupled[(5, 2)] = coupled[(2, 5)];
        [
            (
                State::new(1.0, 2.0, 0.3, 0.6, -0.1, 0.05),
                Input::new(15.0, -5.0, 0.3),
                coupled,
            ),
            (
                State::new(0.0, 0.0, -2.5, 0.4, 0.3, -0.4),
                Input::new(8.0, 10.0, -1.5),
                coupled,
            ),
            (
                State::new(0.0, 0.0, 1.0, -0.5, 0.2, 0.2),
                Input::new(-10.0, 0.0, 0.5),
                coupled,
            ),
            (
                State::zeros(),
                Input::zeros(),
                d([0.2, 0.2, 0.05, 0.2, 0.2, 0.07]),
            ),
        ]
    }

    /// `got` against `want`, entry by entry: within `rel` of √(want_ii·want_jj) plus
    /// 2·10⁻³·√(W_ii·W_jj), a difference that is negligible next to the process noise
    /// (it covers the omitted pose-kinematics Hessians and the weak correlations).
    fn assert_second_order_close(got: &Matrix6<f64>, want: &Matrix6<f64>, rel: f64, what: &str) {
        let w = RobotModel::reference().process_cov();
        for i in 0..6 {
            for j in 0..6 {
                let tol = rel * (want[(i, i)] * want[(j, j)]).sqrt()
                    + 2e-3 * (w[(i, i)] * w[(j, j)]).sqrt();
                let err = (got[(i, j)] - want[(i, j)]).abs();
                assert!(
                    err <= tol,
                    "{what}: entry ({i}, {j}) {:.4e} against {:.4e} (tolerance {tol:.3e})",
                    got[(i, j)],
                    want[(i, j)]
                );
            }
        }
    }

    #[test]
    fn closed_form_quadratic_covariance_is_half_the_trace_of_the_hessian_products() {
        let hs = RobotModel::reference().hessian;
        let l = Matrix3::new(0.2, 0.0, 0.0, 0.05, 0.15, 0.0, -0.03, 0.04, 0.08);
        let p = l * l.transpose();
        for nu in [
            Vector3::new(0.5, -0.2, 0.1),
            Vector3::new(-0.3, 0.4, -0.2),
            Vector3::zeros(),
        ] {
            let h = hs.hessians(&nu);
            let want = Matrix3::from_fn(|k, l| 0.5 * (h[k] * p * h[l] * p).trace());
            let got = hs.quadratic_cov(&nu, &p);
            for (w, g) in want.iter().zip(got.iter()) {
                assert_close(*w, *g, 1e-12, 1e-18);
            }
        }
    }

    #[test]
    fn second_order_term_matches_the_exact_discrete_hessians() {
        let m = RobotModel::reference();
        // Away from zero velocities: at ν_k = 0 the Hessian of the damping |ν_k|ν_k jumps
        // (±2 times its coefficient), and central differences average it to zero.
        for (x, u, cov) in &cases()[..3] {
            let got = added(&m, x, u, cov);
            let exact = exact_second_order(&m, x, u, cov);
            assert_second_order_close(&got, &exact, 0.08, "against the exact Hessians");
            // The term is symmetric positive semi-definite, and not negligible: on the
            // yaw rate it is of the order of W_rr itself.
            assert_eq!(got, got.transpose());
            assert!(got.symmetric_eigen().eigenvalues.min() > -1e-18);
            assert!(got[(5, 5)] > 0.5 * m.process_cov()[(5, 5)]);
        }
    }

    /// The covariance of the second-order part of one step, f_d(x) ⊖ f_d(μ) − A(x − μ)
    /// with x ~ 𝒩(μ, Σ), sampled: what the term claims the truth adds beyond AΣAᵀ.
    /// (The sample also holds the higher-order terms of the RK4 map, hence a looser
    /// tolerance than against the exact Hessians; at hover it also checks the damping
    /// terms, whose Hessian jumps at ν = 0.)
    #[test]
    fn second_order_term_matches_monte_carlo_of_one_step() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let m = RobotModel::reference();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        const SAMPLES: usize = 100_000;
        for (case, (x, u, cov)) in cases().iter().enumerate() {
            let (fx, a, _) = m.step_with_jacobians(x, u);
            let l = cov.cholesky().unwrap().unpack();
            let (mut sum, mut sum2) = (State::zeros(), Matrix6::zeros());
            for _ in 0..SAMPLES {
                let d = l * State::from_fn(|_, _| StandardNormal.sample(&mut rng));
                let r = m.difference(&m.step(&(x + d), u), &fx) - a * d;
                sum += r;
                sum2 += r * r.transpose();
            }
            let n = SAMPLES as f64;
            let sampled = (sum2 - sum * sum.transpose() / n) / (n - 1.0);
            let got = added(&m, x, u, cov);
            assert_second_order_close(&got, &sampled, 0.12, &format!("case {case}, Monte Carlo"));
        }
    }

    #[test]
    fn measurement_matrix_selects_the_pose() {
        let c = RobotModel::reference().measurement_matrix();
        let x = State::new(1.0, 2.0, 0.3, 4.0, 5.0, 6.0);
        assert_eq!(c * x, Vector3::new(1.0, 2.0, 0.3));
        assert_close(
            0.05 * 0.05,
            RobotModel::reference().measurement_cov()[(2, 2)],
            1e-15,
            0.0,
        );
    }

    #[test]
    fn bad_measurement_covariance_is_a_typed_error() {
        let v = Matrix3::from_diagonal(&Vector3::new(0.04, -0.04, 0.0025));
        assert!(matches!(
            RobotModel::new(CoupledModel::reference(), v),
            Err(EstimationError::Input(InputError::NotPositive { field, .. })) if field == "measurement_cov"
        ));
    }

    #[test]
    fn yaw_innovation_and_update_wrap_across_pi() {
        let f = Ekf::new(RobotModel::reference(), FilterSettings::default()).unwrap();
        // Heading just below +π, measured just above −π: a 0.02 rad innovation, not 2π.
        let mut b = Gaussian {
            mean: State::new(0.0, 0.0, PI - 0.01, 0.0, 0.0, 0.0),
            cov: Matrix6::from_diagonal(&State::new(0.04, 0.04, 0.0025, 0.01, 0.01, 1e-4)),
        };
        let y = PoseMeasurement::new(0.0, 0.0, -PI + 0.01);
        let out = f.update(&mut b, &y);
        match out {
            UpdateOutcome::Accepted { nis } => {
                // ν_ψ = 0.02, S_ψψ = 2·0.0025.
                assert_close(0.02 * 0.02 / 0.005, nis, 1e-9, 0.0);
            }
            other => panic!("{other:?}"),
        }
        // The posterior heading is halfway, i.e. on π itself, which wraps to −π.
        assert!((-PI..PI).contains(&b.mean[2]));
        assert_close(0.0, angle::diff(b.mean[2], PI), 0.0, 1e-12);
        let e = RobotModel::reference()
            .difference(&State::new(0.0, 0.0, -PI + 0.01, 0.0, 0.0, 0.0), &b.mean);
        assert_close(0.01, e[2], 1e-9, 1e-12);
    }
}
