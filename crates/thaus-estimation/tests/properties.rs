//! Property tests: covariances stay symmetric positive semi-definite over long random
//! filter runs, and the PCL covariance never exceeds the OL covariance.

mod common;

use nalgebra::{SMatrix, SVector, Vector2, Vector3, Vector4, Vector6};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use thaus_core::{Gaussian, params};
use thaus_diver::{ConstantVelocity, Diver, DiverModel, GoalDirected, Stationary};
use thaus_estimation::{
    BeliefPropagator, Ekf, FilterSettings, Model, Propagation, RobotModel, UpdateOutcome,
};

/// Steps per random filter run (the issue asks for 10,000).
const STEPS: usize = 10_000;

/// Symmetric (exactly: the crate symmetrises) and PSD up to rounding, relative to the
/// largest entry.
fn check_psd<const N: usize>(cov: &SMatrix<f64, N, N>, step: usize) -> Result<(), TestCaseError> {
    prop_assert!(
        cov.iter().all(|v| v.is_finite()),
        "non-finite covariance at step {step}"
    );
    prop_assert_eq!(
        *cov,
        cov.transpose(),
        "asymmetric covariance at step {}",
        step
    );
    let lmin = min_eig(cov);
    prop_assert!(
        lmin >= -1e-12 * cov.amax(),
        "min eigenvalue {lmin:e} at step {step} (max entry {:e})",
        cov.amax()
    );
    Ok(())
}

/// The smallest eigenvalue of a symmetric matrix (a dynamic copy keeps it generic over N).
fn min_eig<const N: usize>(m: &SMatrix<f64, N, N>) -> f64 {
    nalgebra::DMatrix::from_iterator(N, N, m.iter().copied())
        .symmetric_eigenvalues()
        .min()
}

fn normal<R: Rng>(rng: &mut R) -> f64 {
    rng.sample(StandardNormal)
}

/// What the random run feeds the filter in one step.
enum Feed<const P: usize> {
    Good(SVector<f64, P>),
    Dropout,
    NonFinite,
    Outlier(SVector<f64, P>),
}

fn feed<const P: usize, R: Rng>(rng: &mut R, good: SVector<f64, P>) -> Feed<P> {
    match rng.random_range(0..100) {
        0..=7 => Feed::Dropout,
        8..=9 => Feed::NonFinite,
        10..=11 => Feed::Outlier(good.map(|g| g + 1e3 * normal(rng))),
        _ => Feed::Good(good),
    }
}

fn run_feed<M, const N: usize, const U: usize, const P: usize>(
    ekf: &Ekf<M, N, U, P>,
    belief: &mut Gaussian<N>,
    u: &SVector<f64, U>,
    f: Feed<P>,
) -> Result<UpdateOutcome, TestCaseError>
where
    M: Model<N, U, P>,
{
    let out = match f {
        Feed::Good(y) | Feed::Outlier(y) => ekf.step(belief, u, Some(&y)),
        Feed::Dropout => ekf.step(belief, u, None),
        Feed::NonFinite => {
            let mut y = SVector::<f64, P>::zeros();
            y[0] = f64::NAN;
            ekf.step(belief, u, Some(&y))
        }
    };
    prop_assert!(out.is_ok());
    Ok(out.unwrap())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 8, ..ProptestConfig::default() })]

    /// 10,000 random EKF steps of the robot: random inputs within the limits, truth from
    /// the noisy model, random dropouts, NaN measurements and outliers, from an initial
    /// covariance scaled over eight decades.
    #[test]
    fn robot_covariance_stays_symmetric_psd(seed in any::<u64>(), log_scale in -6.0f64..2.0) {
        let robot = RobotModel::reference();
        let ekf = Ekf::new(robot, FilterSettings::default()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut belief = common::s5_robot_belief();
        belief.cov *= 10f64.powf(log_scale);
        let mut truth = belief.mean;
        let v_std = Vector3::from(params::ROBOT_V_STD);
        let tau_max = Vector3::from(params::TAU_MAX);
        let mut accepted = 0;
        for step in 0..STEPS {
            let tau = tau_max.map(|m| rng.random_range(-m..m));
            truth = robot.dynamics().step_noisy(&truth, &tau, &mut rng);
            let y = Vector3::new(truth[0], truth[1], truth[2])
                + v_std.map(|s| s * normal(&mut rng));
            let out = run_feed(&ekf, &mut belief, &tau, feed(&mut rng, y))?;
            accepted += usize::from(out.is_accepted());
            check_psd(&belief.cov, step)?;
            prop_assert!((-std::f64::consts::PI..std::f64::consts::PI).contains(&belief.mean[2]));
        }
        // The run exercised updates, not only predictions.
        prop_assert!(accepted > STEPS / 2);
    }

    /// 10,000 random KF/EKF steps of each diver model.
    #[test]
    fn diver_covariance_stays_symmetric_psd(seed in any::<u64>(), kind in 0usize..3, log_scale in -6.0f64..2.0) {
        let dt = common::DT;
        let diver: Diver = match kind {
            0 => ConstantVelocity::reference(dt).unwrap().into(),
            1 => Stationary::reference(dt).unwrap().into(),
            _ => GoalDirected::reference(dt, Vector2::new(5.0, 2.0)).unwrap().into(),
        };
        let ekf = Ekf::new(diver, FilterSettings::default()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut belief = common::s5_diver_belief();
        belief.cov *= 10f64.powf(log_scale);
        let mut truth = belief.mean;
        let u = SVector::<f64, 0>::zeros();
        for step in 0..STEPS {
            truth = diver.sample_step(&truth, &mut rng);
            let y = diver.sample_measurement(&truth, &mut rng);
            let _ = run_feed(&ekf, &mut belief, &u, feed(&mut rng, y))?;
            check_psd(&belief.cov, step)?;
        }
    }
}

/// A random covariance: LLᵀ + εI with L lower triangular from `entries`.
fn random_cov<const N: usize>(entries: &[f64], scale: f64) -> SMatrix<f64, N, N> {
    let l = SMatrix::<f64, N, N>::from_fn(|i, j| if j <= i { entries[i * N + j] } else { 0.0 });
    (l * l.transpose()) * scale + SMatrix::identity() * 1e-9
}

/// Σ_OL − Σ_PCL ⪰ 0 at every stage, up to rounding relative to Σ_OL.
fn check_loewner<const N: usize>(
    ol: &[SMatrix<f64, N, N>],
    pcl: &[SMatrix<f64, N, N>],
) -> Result<(), TestCaseError> {
    prop_assert_eq!(ol.len(), pcl.len());
    for (i, (o, p)) in ol.iter().zip(pcl).enumerate() {
        let d = o - p;
        let lmin = min_eig(&((d + d.transpose()) * 0.5));
        prop_assert!(
            lmin >= -1e-10 * o.amax(),
            "stage {i}: min eig(Σ_OL − Σ_PCL) = {lmin:e}"
        );
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    /// The robot, for random start beliefs (pose, velocities, full covariance) and
    /// random plans within the input limits, m = 1..=20.
    #[test]
    fn robot_pcl_covariance_never_exceeds_ol(
        mean in proptest::collection::vec(-1.0f64..1.0, 6),
        l in proptest::collection::vec(-1.0f64..1.0, 36),
        log_scale in -4.0f64..0.0,
        plan in proptest::collection::vec((-30.0f64..30.0, -30.0f64..30.0, -3.0f64..3.0), 1..=20),
    ) {
        let robot = RobotModel::reference();
        let mut mu = Vector6::from_column_slice(&mean);
        mu[2] *= std::f64::consts::PI;
        let b0 = Gaussian { mean: mu, cov: random_cov::<6>(&l, 10f64.powf(log_scale)) };
        let taus: Vec<Vector3<f64>> = plan.iter().map(|&(x, y, n)| Vector3::new(x, y, n)).collect();
        let mut ol = BeliefPropagator::<6, 3>::new(Propagation::OpenLoop, 20).unwrap();
        let mut pcl = BeliefPropagator::<6, 3>::new(Propagation::PartiallyClosedLoop, 20).unwrap();
        ol.propagate(&robot, &b0, &taus).unwrap();
        pcl.propagate(&robot, &b0, &taus).unwrap();
        prop_assert_eq!(ol.means(), pcl.means());
        check_loewner::<6>(ol.covariances(), pcl.covariances())?;
        // Strictly smaller where it is measured: the position variance after stage 1.
        prop_assert!(pcl.covariances()[1][(0, 0)] < ol.covariances()[1][(0, 0)]);
    }

    /// Every diver model, for random start beliefs, m = 1..=20.
    #[test]
    fn diver_pcl_covariance_never_exceeds_ol(
        kind in 0usize..3,
        mean in proptest::collection::vec(-3.0f64..3.0, 4),
        l in proptest::collection::vec(-1.0f64..1.0, 16),
        log_scale in -4.0f64..0.0,
        m in 1usize..=20,
    ) {
        let dt = common::DT;
        let diver: Diver = match kind {
            0 => ConstantVelocity::reference(dt).unwrap().into(),
            1 => Stationary::reference(dt).unwrap().into(),
            _ => GoalDirected::reference(dt, Vector2::new(5.0, 2.0)).unwrap().into(),
        };
        let b0 = Gaussian {
            mean: Vector4::from_column_slice(&mean),
            cov: random_cov::<4>(&l, 10f64.powf(log_scale)),
        };
        let mut ol = BeliefPropagator::<4, 0>::new(Propagation::OpenLoop, 20).unwrap();
        let mut pcl = BeliefPropagator::<4, 0>::new(Propagation::PartiallyClosedLoop, 20).unwrap();
        ol.propagate_autonomous(&diver, &b0, m).unwrap();
        pcl.propagate_autonomous(&diver, &b0, m).unwrap();
        prop_assert_eq!(ol.means(), pcl.means());
        check_loewner::<4>(ol.covariances(), pcl.covariances())?;
    }
}

/// The outcome enum is what the random runs rely on to tell rejections apart.
#[test]
fn huge_outlier_is_gated_and_nan_is_rejected_for_the_robot() {
    let ekf = Ekf::new(RobotModel::reference(), FilterSettings::default()).unwrap();
    let mut b = common::s5_robot_belief();
    let before = b;
    let out = ekf.update(&mut b, &Vector3::new(50.0, 0.0, 0.0));
    assert!(matches!(
        out,
        UpdateOutcome::Rejected(thaus_estimation::RejectReason::Gate { .. })
    ));
    assert!(matches!(
        ekf.update(&mut b, &Vector3::new(0.0, 0.0, f64::NAN)),
        UpdateOutcome::Rejected(thaus_estimation::RejectReason::NonFinite)
    ));
    assert_eq!(b, before);
}
