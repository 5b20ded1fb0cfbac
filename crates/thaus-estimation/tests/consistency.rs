//! Filter consistency over 500 Monte Carlo runs of the S5 closed-loop truth (docs/spec.md §5,
//! S5-CL: 60 steps of 0.25 s, W and W_D on the truth, V and V_D on the measurements,
//! the EKF for the robot and the KF for the diver), with the robot's control sequence
//! fixed.
//!
//! For a consistent filter the NEES eᵀΣ⁻¹e of an n-dimensional state is χ²_n, so the
//! average over M independent runs at one step satisfies M·ANEES ~ χ²_{M·n}; likewise
//! the NIS with the measurement dimension. The 95 % interval of one step's average is
//! I = [χ²_{Mn}(0.025), χ²_{Mn}(0.975)]/M (statrs). Each of the four statistics (robot
//! NEES and NIS, diver NEES and NIS) must satisfy one family-wise rule over its 60 steps:
//!
//! 1. the average over the steps of the per-step averages lies in I: it has mean n and,
//!    being an average of correlated variables, a variance no larger than one step's,
//!    so a consistent filter leaves it outside with probability at most 5 %;
//! 2. at most K steps lie outside I, where K = 7 is the 0.99 quantile of
//!    Binomial(60, 0.05) (statrs): about 3 steps out of 60 fall outside a 95 % interval
//!    by chance. The count is binomial only for independent steps; the runs carry their
//!    errors from step to step, which leaves each step's rate at 5 % but widens the
//!    count's distribution, so for a consistent filter this rule is somewhat stricter
//!    than its nominal 1 %.
//!
//! The intervals are the plain 95 % χ² intervals for every statistic, the robot's NEES
//! included: the robot EKF's prediction carries the second-order term of its bilinear
//! dynamics (crate docs, "The second-order term"). What remains of its NEES excess is
//! a property of any Gaussian belief on this model, not of the filter's arithmetic (crate
//! docs, "Consistency"). A filter fed a W four times too small must fail: the test can
//! tell an inconsistent filter.

mod common;

use nalgebra::{Matrix3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use statrs::distribution::{Binomial, ChiSquared, ContinuousCDF, DiscreteCDF};
use thaus_core::{angle, params};
use thaus_diver::{ConstantVelocity, DiverModel, sample_belief};
use thaus_dynamics::coupled::{CoupledModel, State};
use thaus_estimation::{Ekf, FilterSettings, RobotModel, UpdateOutcome};

const RUNS: usize = 500;
const STEPS: usize = 60;

/// Per-step sums over the runs of NEES and NIS, and how many updates were refused.
struct Sums {
    robot_nees: Vec<f64>,
    robot_nis: Vec<f64>,
    robot_nis_count: Vec<usize>,
    diver_nees: Vec<f64>,
    diver_nis: Vec<f64>,
    diver_nis_count: Vec<usize>,
    rejected: usize,
}

fn robot_state_sample(rng: &mut ChaCha8Rng) -> State {
    let b = common::s5_robot_belief();
    // Σ₀ is diagonal: sample each axis.
    State::from_fn(|i, _| {
        let z: f64 = StandardNormal.sample(rng);
        b.mean[i] + b.cov[(i, i)].sqrt() * z
    })
}

/// The robot filter's model, with W scaled by `w_scale` (1 = the truth's W).
fn robot_model(w_scale: f64) -> RobotModel {
    let w = CoupledModel::reference().process_noise() * w_scale;
    RobotModel::with_dynamics(CoupledModel::reference().with_process_noise(w).unwrap())
}

/// Runs the Monte Carlo with `filter_robot` for the robot and the diver filter's W_D
/// scaled by `diver_w_scale`.
fn monte_carlo(seed: u64, filter_robot: RobotModel, diver_w_scale: f64) -> Sums {
    let truth_robot = CoupledModel::reference();
    let robot_ekf = Ekf::new(filter_robot, FilterSettings::default()).unwrap();
    let truth_diver = ConstantVelocity::reference(common::DT).unwrap();
    let filter_diver = ConstantVelocity::from_step_covariances(
        common::DT,
        truth_diver.w_d() * diver_w_scale,
        DiverModel::measurement_cov(&truth_diver),
    )
    .unwrap();
    let diver_kf = Ekf::new(filter_diver, FilterSettings::default()).unwrap();
    let v_std = Vector3::from(params::ROBOT_V_STD);
    let c = Matrix3::<f64>::identity();
    let plan = common::fixed_plan(STEPS);
    let mut sums = Sums {
        robot_nees: vec![0.0; STEPS],
        robot_nis: vec![0.0; STEPS],
        robot_nis_count: vec![0; STEPS],
        diver_nees: vec![0.0; STEPS],
        diver_nis: vec![0.0; STEPS],
        diver_nis_count: vec![0; STEPS],
        rejected: 0,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let u0 = nalgebra::SVector::<f64, 0>::zeros();
    for _ in 0..RUNS {
        let mut robot_belief = common::s5_robot_belief();
        let mut diver_belief = common::s5_diver_belief();
        let mut robot = robot_state_sample(&mut rng);
        let mut diver = sample_belief(&diver_belief, &mut rng);
        for (k, tau) in plan.iter().enumerate() {
            robot = truth_robot.step_noisy(&robot, tau, &mut rng);
            let noise = v_std.map(|s| {
                let z: f64 = StandardNormal.sample(&mut rng);
                s * z
            });
            let mut y = c * Vector3::new(robot[0], robot[1], robot[2]) + noise;
            y[2] = angle::wrap(y[2]);
            match robot_ekf.step(&mut robot_belief, tau, Some(&y)).unwrap() {
                UpdateOutcome::Accepted { nis } => {
                    sums.robot_nis[k] += nis;
                    sums.robot_nis_count[k] += 1;
                }
                _ => sums.rejected += 1,
            }
            sums.robot_nees[k] += robot_ekf.nees(&robot_belief, &robot).unwrap();

            diver = truth_diver.sample_step(&diver, &mut rng);
            let yd = truth_diver.sample_measurement(&diver, &mut rng);
            match diver_kf.step(&mut diver_belief, &u0, Some(&yd)).unwrap() {
                UpdateOutcome::Accepted { nis } => {
                    sums.diver_nis[k] += nis;
                    sums.diver_nis_count[k] += 1;
                }
                _ => sums.rejected += 1,
            }
            sums.diver_nees[k] += diver_kf.nees(&diver_belief, &diver).unwrap();
        }
    }
    sums
}

/// The 95 % interval of the average of `runs` independent χ²_dof variables.
fn interval(dof: usize, runs: usize) -> (f64, f64) {
    let chi = ChiSquared::new((dof * runs) as f64).unwrap();
    (
        chi.inverse_cdf(0.025) / runs as f64,
        chi.inverse_cdf(0.975) / runs as f64,
    )
}

/// Per-step averages, how many fall outside the interval, and their mean over steps.
fn check(name: &str, sums: &[f64], counts: &[usize], dof: usize) -> (usize, f64, (f64, f64)) {
    let runs = counts.iter().copied().min().unwrap();
    let (lo, hi) = interval(dof, runs);
    let averages: Vec<f64> = sums
        .iter()
        .zip(counts)
        .map(|(s, &c)| s / c as f64)
        .collect();
    let outside = averages.iter().filter(|a| **a < lo || **a > hi).count();
    let overall = averages.iter().sum::<f64>() / averages.len() as f64;
    eprintln!(
        "{name}: mean over steps {overall:.3} (n = {dof}), 95 % interval [{lo:.3}, {hi:.3}], \
         {outside}/{} steps outside",
        averages.len()
    );
    (outside, overall, (lo, hi))
}

/// The largest number of steps that may lie outside their 95 % interval: the 0.99
/// quantile of Binomial(STEPS, 0.05).
fn max_steps_outside() -> usize {
    let count = Binomial::new(0.05, STEPS as u64).unwrap().inverse_cdf(0.99);
    usize::try_from(count).unwrap()
}

/// The family-wise rule of the module docs.
fn assert_consistent(name: &str, sums: &[f64], counts: &[usize], dof: usize) {
    let (outside, overall, (lo, hi)) = check(name, sums, counts, dof);
    let k = max_steps_outside();
    assert!(
        outside <= k,
        "{name}: {outside} of {STEPS} steps outside the 95 % interval (at most {k})"
    );
    assert!(
        (lo..=hi).contains(&overall),
        "{name}: average {overall} outside [{lo}, {hi}]"
    );
}

#[test]
fn filters_are_consistent_over_500_monte_carlo_runs_of_s5() {
    let sums = monte_carlo(2024, robot_model(1.0), 1.0);
    let all = vec![RUNS; STEPS];
    assert_consistent("robot NIS", &sums.robot_nis, &sums.robot_nis_count, 3);
    assert_consistent("robot NEES", &sums.robot_nees, &all, 6);
    assert_consistent("diver NEES", &sums.diver_nees, &all, 4);
    assert_consistent("diver NIS", &sums.diver_nis, &sums.diver_nis_count, 2);
    // The 0.9999 gate refuses about one good measurement in ten thousand.
    let updates = 2 * RUNS * STEPS;
    assert!(
        sums.rejected * 1000 < updates,
        "{} of {updates} refused",
        sums.rejected
    );
}

/// The first-order EKF (no second-order term), on the same runs, fails the rule: the
/// excess NEES of the bilinear dynamics that the term removes is what the test sees.
#[test]
fn the_first_order_robot_ekf_fails_the_rule() {
    let sums = monte_carlo(2024, robot_model(1.0).first_order(), 1.0);
    let (outside, _, _) = check(
        "robot NEES, first order",
        &sums.robot_nees,
        &[RUNS; STEPS],
        6,
    );
    assert!(outside > max_steps_outside(), "{outside} steps outside");
}

#[test]
fn the_step_count_limit_is_the_binomial_quantile() {
    // P(X ≤ 6) ≈ 0.970 and P(X ≤ 7) ≈ 0.990 for X ~ Binomial(60, 0.05).
    assert_eq!(max_steps_outside(), 7);
}

#[test]
fn consistency_check_detects_an_overconfident_filter() {
    let sums = monte_carlo(7, robot_model(0.25), 0.25);
    let all = vec![RUNS; STEPS];
    let (_, robot, (_, hi)) = check("robot NEES (W/4)", &sums.robot_nees, &all, 6);
    assert!(robot > hi, "robot NEES {robot} not above {hi} with W/4");
    let (_, diver, (_, hi)) = check("diver NEES (W_D/4)", &sums.diver_nees, &all, 4);
    assert!(diver > hi, "diver NEES {diver} not above {hi} with W_D/4");
}
