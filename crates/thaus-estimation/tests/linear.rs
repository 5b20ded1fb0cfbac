//! The linear Kalman filter against the EKF and a textbook implementation, and the PCL
//! covariance of the constant-velocity diver against the discrete algebraic Riccati
//! equation.

mod common;

use nalgebra::{Matrix2, Matrix2x4, Matrix4, SMatrix, SVector, Vector2, Vector4};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use thaus_core::Gaussian;
use thaus_core::testing::assert_close;
use thaus_diver::{ConstantVelocity, DiverModel, a_d, c_d, f_d};
use thaus_estimation::{
    BeliefPropagator, Ekf, FilterSettings, KalmanFilter, LinearModel, Model, Propagation,
    UpdateOutcome,
};

/// A general (nonlinear-interface) model that happens to be linear: its Jacobian is
/// taken by central finite differences of the map, so the EKF machinery does not know
/// it is linear.
struct FiniteDifference(LinearModel<4, 1, 2>);

impl Model<4, 1, 2> for FiniteDifference {
    fn step(&self, x: &SVector<f64, 4>, u: &SVector<f64, 1>) -> SVector<f64, 4> {
        self.0.step(x, u)
    }

    fn step_with_jacobians(
        &self,
        x: &SVector<f64, 4>,
        u: &SVector<f64, 1>,
    ) -> (SVector<f64, 4>, Matrix4<f64>, SMatrix<f64, 4, 1>) {
        let h = 1e-4;
        let a = Matrix4::from_fn(|i, j| {
            let mut e = SVector::<f64, 4>::zeros();
            e[j] = h;
            (self.step(&(x + e), u)[i] - self.step(&(x - e), u)[i]) / (2.0 * h)
        });
        let e = SVector::<f64, 1>::new(h);
        let b = (self.step(x, &(u + e)) - self.step(x, &(u - e))) / (2.0 * h);
        (self.step(x, u), a, b)
    }

    fn process_cov(&self) -> Matrix4<f64> {
        self.0.process_cov()
    }

    fn measurement_matrix(&self) -> Matrix2x4<f64> {
        self.0.measurement_matrix()
    }

    fn measurement_cov(&self) -> Matrix2<f64> {
        self.0.measurement_cov()
    }
}

/// A lightly damped oscillator in x and a driven integrator in y, partially measured.
fn linear_model() -> LinearModel<4, 1, 2> {
    let dt = 0.1;
    let a = Matrix4::new(
        1.0,
        0.0,
        dt,
        0.0, //
        0.0,
        1.0,
        0.0,
        dt, //
        -0.2 * dt,
        0.0,
        1.0 - 0.05 * dt,
        0.0, //
        0.0,
        0.0,
        0.0,
        0.98,
    );
    let b = SMatrix::<f64, 4, 1>::new(0.0, 0.0, 0.0, dt);
    let w = Matrix4::from_diagonal(&Vector4::new(1e-4, 1e-4, 4e-3, 4e-3));
    let c = Matrix2x4::new(1.0, 0.0, 0.0, 0.0, 0.3, 1.0, 0.0, 0.0);
    let v = Matrix2::new(0.02, 0.005, 0.005, 0.03);
    LinearModel::new(a, b, w, c, v).unwrap()
}

/// The textbook Kalman filter, written independently of the crate: explicit inverse and
/// the short form Σ⁺ = (I − KC)Σ.
fn textbook_step(
    m: &LinearModel<4, 1, 2>,
    b: &mut Gaussian<4>,
    u: &SVector<f64, 1>,
    y: Option<&Vector2<f64>>,
) {
    let (a, bm) = (*m.a(), *m.b());
    b.mean = a * b.mean + bm * u;
    b.cov = a * b.cov * a.transpose() + m.process_cov();
    if let Some(y) = y {
        let c = m.measurement_matrix();
        let s = c * b.cov * c.transpose() + m.measurement_cov();
        let k = b.cov * c.transpose() * s.try_inverse().unwrap();
        b.mean += k * (y - c * b.mean);
        b.cov = (Matrix4::identity() - k * c) * b.cov;
    }
}

#[test]
fn kalman_filter_and_ekf_agree_on_a_linear_model() {
    let lin = linear_model();
    let settings = FilterSettings {
        gate_probability: None,
    };
    let kf: KalmanFilter<4, 1, 2> = Ekf::new(lin, settings).unwrap();
    let ekf = Ekf::new(FiniteDifference(lin), settings).unwrap();
    let init = Gaussian::from_std(
        "x0",
        Vector4::new(1.0, -1.0, 0.0, 0.5),
        Vector4::repeat(0.3),
    )
    .unwrap();
    let (mut b_kf, mut b_ekf, mut b_ref) = (init, init, init);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut truth = Vector4::new(1.2, -0.8, 0.1, 0.4);
    for k in 0..300 {
        let u = SVector::<f64, 1>::new((0.05 * k as f64).sin());
        truth = lin.step(&truth, &u)
            + Vector4::from_fn(|i, _| {
                let z: f64 = StandardNormal.sample(&mut rng);
                lin.process_cov()[(i, i)].sqrt() * z
            });
        let noise: f64 = StandardNormal.sample(&mut rng);
        let y = lin.measurement_matrix() * truth + Vector2::new(0.1 * noise, 0.05 * noise);
        // Every fifth step is a dropout.
        let y = (k % 5 != 4).then_some(y);
        let o1 = kf.step(&mut b_kf, &u, y.as_ref()).unwrap();
        let o2 = ekf.step(&mut b_ekf, &u, y.as_ref()).unwrap();
        textbook_step(&lin, &mut b_ref, &u, y.as_ref());
        assert_eq!(o1.is_accepted(), y.is_some());
        if let (UpdateOutcome::Accepted { nis: n1 }, UpdateOutcome::Accepted { nis: n2 }) = (o1, o2)
        {
            assert_close(n1, n2, 1e-6, 1e-9);
        }
        for i in 0..4 {
            assert_close(b_ref.mean[i], b_kf.mean[i], 1e-9, 1e-10);
            assert_close(b_kf.mean[i], b_ekf.mean[i], 1e-6, 1e-8);
            for j in 0..4 {
                assert_close(b_ref.cov[(i, j)], b_kf.cov[(i, j)], 1e-8, 1e-13);
                assert_close(b_kf.cov[(i, j)], b_ekf.cov[(i, j)], 1e-6, 1e-10);
            }
        }
    }
}

#[test]
fn constant_velocity_diver_filter_is_the_linear_kalman_filter() {
    let diver = ConstantVelocity::reference(common::DT).unwrap();
    let lin = LinearModel::new(
        a_d(common::DT),
        SMatrix::<f64, 4, 0>::zeros(),
        f_d() * Matrix2::from_diagonal_element(0.01) * f_d().transpose(),
        c_d(),
        Matrix2::from_diagonal_element(0.01),
    )
    .unwrap();
    let kf = Ekf::new(lin, FilterSettings::default()).unwrap();
    let ekf = Ekf::new(diver, FilterSettings::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut truth = common::s5_diver_belief().mean;
    let (mut b1, mut b2) = (common::s5_diver_belief(), common::s5_diver_belief());
    for _ in 0..100 {
        truth = diver.sample_step(&truth, &mut rng);
        let y = diver.sample_measurement(&truth, &mut rng);
        let u = SVector::<f64, 0>::zeros();
        match (
            kf.step(&mut b1, &u, Some(&y)),
            ekf.step(&mut b2, &u, Some(&y)),
        ) {
            (Ok(UpdateOutcome::Accepted { nis: n1 }), Ok(UpdateOutcome::Accepted { nis: n2 })) => {
                assert_close(n1, n2, 1e-10, 1e-14)
            }
            other => panic!("{other:?}"),
        }
        for (a, b) in b1
            .cov
            .iter()
            .zip(b2.cov.iter())
            .chain(b1.mean.iter().zip(b2.mean.iter()))
        {
            assert_close(*a, *b, 1e-12, 1e-15);
        }
    }
}

/// The stabilising solution P of the filter DARE
/// P = APAᵀ − APCᵀ(CPCᵀ + V)⁻¹CPAᵀ + W, by the structure-preserving doubling algorithm
/// (Chu, Fan & Lin 2005) on the dual control problem (A → Aᵀ, B → Cᵀ, Q → W, R → V):
/// A₀ = Aᵀ, G₀ = CᵀV⁻¹C, H₀ = W;
/// A_{k+1} = A_k(I + G_kH_k)⁻¹A_k, G_{k+1} = G_k + A_k(I + G_kH_k)⁻¹G_kA_kᵀ,
/// H_{k+1} = H_k + A_kᵀH_k(I + G_kH_k)⁻¹A_k, and H_k → P quadratically.
/// Nothing of the Riccati recursion the crate runs is reused.
fn dare_prior(
    a: &Matrix4<f64>,
    w: &Matrix4<f64>,
    c: &Matrix2x4<f64>,
    v: &Matrix2<f64>,
) -> Matrix4<f64> {
    let mut ak = a.transpose();
    let mut g = c.transpose() * v.try_inverse().unwrap() * c;
    let mut h = *w;
    for _ in 0..60 {
        let inv = (Matrix4::identity() + g * h).try_inverse().unwrap();
        let a_next = ak * inv * ak;
        let g_next = g + ak * inv * g * ak.transpose();
        let h_next = h + ak.transpose() * h * inv * ak;
        let change = (h_next - h).norm();
        ak = a_next;
        g = g_next;
        h = h_next;
        if change <= 1e-15 * h.norm() {
            break;
        }
    }
    h
}

#[test]
fn pcl_covariance_of_the_constant_velocity_diver_converges_to_the_dare() {
    let diver = ConstantVelocity::reference(common::DT).unwrap();
    let (a, w, c, v) = (
        *diver.a(),
        DiverModel::process_cov(&diver),
        DiverModel::measurement_matrix(&diver),
        DiverModel::measurement_cov(&diver),
    );
    let p = dare_prior(&a, &w, &c, &v);
    // P solves the DARE (a residual check of the independent solver itself) ...
    let s = c * p * c.transpose() + v;
    let residual = a * p * a.transpose()
        - a * p * c.transpose() * s.try_inverse().unwrap() * c * p * a.transpose()
        + w
        - p;
    assert!(
        residual.norm() < 1e-12 * p.norm(),
        "DARE residual {residual}"
    );
    // ... and the propagator's PCL covariance is the posterior of that prior,
    // Σ∞ = P − PCᵀ(CPCᵀ + V)⁻¹CP, from the S5 belief and from a far larger one.
    let posterior = p - p * c.transpose() * s.try_inverse().unwrap() * c * p;
    let mut pcl = BeliefPropagator::<4, 0>::new(Propagation::PartiallyClosedLoop, 200).unwrap();
    let broad = Gaussian::new("broad", Vector4::zeros(), Matrix4::identity() * 100.0).unwrap();
    for start in [common::s5_diver_belief(), broad] {
        pcl.propagate_autonomous(&diver, &start, 200).unwrap();
        let last = pcl.covariances()[200];
        for (e, g) in posterior.iter().zip(last.iter()) {
            assert_close(*e, *g, 1e-8, 1e-14);
        }
    }
    // Within the 20-stage S5 horizon it is already close to its limit (velocity
    // variance within 15 %), whereas open loop keeps growing.
    pcl.propagate_autonomous(&diver, &common::s5_diver_belief(), 20)
        .unwrap();
    assert_close(posterior[(2, 2)], pcl.covariances()[20][(2, 2)], 0.15, 0.0);
    let mut ol = BeliefPropagator::<4, 0>::new(Propagation::OpenLoop, 20).unwrap();
    ol.propagate_autonomous(&diver, &common::s5_diver_belief(), 20)
        .unwrap();
    assert!(ol.covariances()[20][(0, 0)] > 10.0 * posterior[(0, 0)]);
}
