//! The planner on S5: convergence, feasibility, consistency of the reported beliefs with
//! the controls, optimality, and the honesty of its outcome flags.

mod common;

use common::{s5_diver, s5_robot};
use nalgebra::{Matrix6, Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use thaus_core::Gaussian;
use thaus_estimation::{Ekf, FilterSettings, Model, RobotModel};
use thaus_rhc::{KappaSource, PlanStatus, Planner, Problem, Propagation, ScpSettings, StopReason};

/// SCP tolerances tight enough that the S5 PCL solve reaches a certified first-order
/// point (with the defaults it stops earlier, flagged `NotStationary`).
fn tight() -> ScpSettings {
    ScpSettings {
        max_iterations: 200,
        reduction_tolerance: 1e-10,
        step_tolerance: 1e-7,
        ..ScpSettings::default()
    }
}

fn pcl_plan() -> (Planner, thaus_rhc::Plan) {
    let mut planner = Planner::new(Problem::s5(Propagation::PartiallyClosedLoop), tight()).unwrap();
    let plan = planner.step(&s5_robot(), &[s5_diver()]).unwrap().clone();
    (planner, plan)
}

#[test]
fn pcl_s5_converges_feasible_and_reaches_the_goal() {
    let (planner, plan) = pcl_plan();
    assert_eq!(plan.status, PlanStatus::Converged);
    assert!(
        plan.info.nlp_kkt.residual <= 1e-4,
        "{:?}",
        plan.info.nlp_kkt
    );
    assert!(plan.trajectory.max_violation() <= planner.settings().scp.violation_tolerance);
    assert!(
        plan.info.kkt_residual <= 1e-6,
        "KKT residual {}",
        plan.info.kkt_residual
    );
    let m = planner.problem().horizon;
    let end = plan.trajectory.means()[m].fixed_rows::<2>(0);
    let dist = (end - plan.trajectory.goal(m)).norm();
    assert!(dist < 0.2, "final distance to goal {dist}");
    assert!(plan.trajectory.max_collision_violation() <= 1e-9);
    assert!(plan.trajectory.max_linear_violation() <= 1e-9);
    let tau_max = planner.problem().model.tau_max();
    for c in plan.trajectory.controls() {
        for k in 0..3 {
            assert!(c[k].abs() <= tau_max[k] + 1e-12);
        }
    }
}

/// The reported means and covariances follow from the controls alone: re-propagate them
/// through a different path — a first-order prediction written out here (eq. 31 with E5:
/// the planner's propagation is first order, while the EKF adds a second-order term) and
/// the EKF's update with the most likely measurement (y = Cμ̂, so the mean does not move
/// and the covariance gets eq. 33).
#[test]
fn means_and_covariances_are_consistent_with_the_controls() {
    let (planner, plan) = pcl_plan();
    let model = RobotModel::new(planner.problem().model, planner.problem().v).unwrap();
    let ekf = Ekf::new(
        model,
        FilterSettings {
            gate_probability: None,
        },
    )
    .unwrap();
    let mut b = s5_robot();
    for (i, u) in plan.trajectory.controls().iter().enumerate() {
        let (mean, a, _) = model.step_with_jacobians(&b.mean, u);
        b = Gaussian {
            mean,
            cov: a * b.cov * a.transpose() + model.process_cov(),
        };
        let y = model.measurement_matrix() * b.mean;
        let before = b.mean;
        let outcome = ekf.update(&mut b, &y);
        assert!(outcome.is_accepted());
        assert!((b.mean - before).amax() < 1e-12);
        let dm = (b.mean - plan.trajectory.means()[i + 1]).amax();
        let dc = (b.cov - plan.trajectory.covariances()[i + 1]).amax();
        assert!(dm < 1e-9, "stage {}: mean differs by {dm}", i + 1);
        assert!(dc < 1e-9, "stage {}: covariance differs by {dc}", i + 1);
    }
}

/// At the solution, no feasible direction decreases the exact cost: finite-difference
/// directional derivatives along random directions that keep every constraint are not
/// negative beyond tolerance. Solved to a tight tolerance so that the check measures the
/// optimality of the SCP fixed point, not the early stop.
#[test]
fn no_feasible_descent_direction_at_the_solution() {
    let mut planner = Planner::new(Problem::s5(Propagation::PartiallyClosedLoop), tight()).unwrap();
    let robot = s5_robot();
    let diver = [s5_diver()];
    let plan = planner.step(&robot, &diver).unwrap().clone();
    assert_eq!(plan.status, PlanStatus::Converged);
    let tau_max = planner.problem().model.tau_max();
    let (j0, v0) = planner
        .evaluate(&robot, &diver, plan.trajectory.controls())
        .unwrap();
    assert!(v0 <= 1e-6);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let h = 1e-4;
    let mut checked = 0;
    let mut worst: f64 = f64::INFINITY;
    // Random directions until 30 feasible ones are checked: at this solution several
    // controls sit just inside their input limits, and most random directions leave the
    // input box (measured: 30 feasible of 921 tried). No chance constraint is near active
    // there (smallest margins 3.5 in Mahalanobis distance and 1.7 m), so the 1e-2
    // back-off of the SCP's constraints does not move this fixed point.
    for _ in 0..4000 {
        if checked >= 30 {
            break;
        }
        // Components at an input limit stay there: moving them inward would always
        // raise the cost (their multipliers are positive) and hide the free gradient.
        let dir: Vec<Vector3<f64>> = plan
            .trajectory
            .controls()
            .iter()
            .map(|c| {
                Vector3::from_fn(|k, _| {
                    let d = rng.random_range(-1.0..1.0) * tau_max[k];
                    if c[k].abs() >= tau_max[k] - 1e-9 {
                        0.0
                    } else {
                        d
                    }
                })
            })
            .collect();
        let norm = dir.iter().map(|d| d.norm_squared()).sum::<f64>().sqrt();
        let trial: Vec<Vector3<f64>> = plan
            .trajectory
            .controls()
            .iter()
            .zip(&dir)
            .map(|(c, d)| c + d * (h / norm))
            .collect();
        // Feasible directions only: inside the input box and every chance constraint.
        if trial
            .iter()
            .any(|c| (0..3).any(|k| c[k].abs() > tau_max[k]))
        {
            continue;
        }
        let (j1, v1) = planner.evaluate(&robot, &diver, &trial).unwrap();
        if v1 > 1e-9 {
            continue;
        }
        checked += 1;
        // Central difference: along ±d, both must be feasible; the smaller one-sided
        // slope is the one that would reveal a descent direction.
        let back: Vec<Vector3<f64>> = plan
            .trajectory
            .controls()
            .iter()
            .zip(&dir)
            .map(|(c, d)| c - d * (h / norm))
            .collect();
        let (jm, vm) = planner.evaluate(&robot, &diver, &back).unwrap();
        if vm > 1e-9 {
            continue;
        }
        worst = worst.min((j1 - j0) / h).min((jm - j0) / h);
    }
    assert!(checked >= 20, "only {checked} feasible directions");
    // Measured (seed 11, 30 feasible directions): the worst slope is −1.0e-5 per N.
    // Without the adjoint gradient of tr(QΣ) (`covariance_gradient: false`) the SCP stops
    // at a point whose worst slope is −1.8e-4. What is left with it is the dependence of
    // κ and of the tightening on the plan's covariances, which a subproblem holds fixed
    // (see the crate docs). The tolerance lies between the two.
    assert!(
        worst >= -7e-5,
        "descent slope {worst} along a feasible direction"
    );
}

/// OL on S5 (paper Figs. 14–15): the open-loop covariances grow to σ ≈ 1 m by stage 20,
/// so the plan keeps away from the goal, while PCL ends close to it. Whatever its status,
/// a plan labelled feasible satisfies every constraint, and an infeasible one is flagged.
#[test]
fn ol_s5_is_pushed_away_from_the_goal_and_pcl_is_not() {
    for kappa in [KappaSource::Table, KappaSource::SmallObject] {
        let mut final_distance = Vec::new();
        for mode in [Propagation::OpenLoop, Propagation::PartiallyClosedLoop] {
            let mut problem = Problem::s5(mode);
            problem.collision.kappa = kappa;
            let mut planner = Planner::new(problem, ScpSettings::default()).unwrap();
            let tol = planner.settings().scp.violation_tolerance;
            let plan = planner.step(&s5_robot(), &[s5_diver()]).unwrap();
            if plan.is_feasible() {
                assert!(plan.trajectory.max_violation() <= tol, "{kappa:?} {mode:?}");
                assert!(plan.status.fallback().is_none());
            } else {
                assert!(plan.status.fallback().is_some(), "{kappa:?} {mode:?}");
                assert!(plan.trajectory.max_violation() > tol);
            }
            let t = &plan.trajectory;
            let m = t.horizon();
            let end = t.means()[m].fixed_rows::<2>(0) - t.goal(m);
            final_distance.push(end.norm());
        }
        // Measured: OL 2.9 m, PCL 0.074 m from the goal at stage 20 (both κ sources).
        assert!(final_distance[0] > 1.0, "{kappa:?}: OL {final_distance:?}");
        assert!(final_distance[1] < 0.2, "{kappa:?}: PCL {final_distance:?}");
    }
}

/// Whatever the budget, a plan reported as feasible satisfies every constraint, and the
/// exact collision probability (from thaus-chance, not from κ) is ≤ δ at every stage.
#[test]
fn a_plan_reported_feasible_is_safe_whatever_the_budget() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut feasible = 0;
    for budget in [1usize, 2, 3, 30] {
        for _ in 0..3 {
            let settings = ScpSettings {
                max_iterations: budget,
                ..ScpSettings::default()
            };
            let mut planner =
                Planner::new(Problem::s5(Propagation::PartiallyClosedLoop), settings).unwrap();
            let mut diver = s5_diver();
            diver.belief.mean[0] = rng.random_range(0.5..3.0);
            diver.belief.mean[1] = rng.random_range(-2.0..2.0);
            let tol = planner.settings().scp.violation_tolerance;
            let delta = planner.problem().collision.delta;
            let r = planner.problem().combined_radius();
            let plan = planner.step(&s5_robot(), &[diver]).unwrap();
            if !plan.is_feasible() {
                assert!(matches!(plan.status, PlanStatus::Infeasible(_)));
                continue;
            }
            if budget < 30 && plan.status != PlanStatus::Converged {
                assert_eq!(
                    plan.status.stop_reason(),
                    Some(StopReason::IterationBudget),
                    "budget {budget}: {:?} after {} iterations",
                    plan.status,
                    plan.info.scp_iterations
                );
            }
            assert!(plan.trajectory.max_violation() <= tol);
            feasible += 1;
            let t = &plan.trajectory;
            for i in 1..=t.horizon() {
                let (robot, diver) = (t.robot(i), t.diver(i, 0));
                let pr = robot.cov.fixed_view::<2, 2>(0, 0).into_owned();
                let sc = pr + diver.cov.fixed_view::<2, 2>(0, 0);
                let off =
                    Vector2::new(robot.mean[0] - diver.mean[0], robot.mean[1] - diver.mean[1]);
                let p = thaus_chance::collision_probability(&off, r, &sc).unwrap();
                assert!(
                    p <= delta * (1.0 + 1e-6),
                    "stage {i}: P = {p} > δ (budget {budget})"
                );
            }
        }
    }
    assert!(
        feasible >= 6,
        "only {feasible} of 12 plans feasible: the check checked little"
    );
}

/// Starting inside the 1 m combined disc, no plan can satisfy the collision constraint
/// at stage 1; the planner flags it and returns a fallback that moves away.
#[test]
fn a_start_inside_the_combined_disc_is_flagged() {
    let mut planner = Planner::new(
        Problem::s5(Propagation::PartiallyClosedLoop),
        ScpSettings::default(),
    )
    .unwrap();
    let mut diver = s5_diver();
    diver.belief.mean[0] = 0.3;
    diver.belief.mean[1] = 0.2;
    let plan = planner.step(&s5_robot(), &[diver]).unwrap();
    assert!(
        matches!(plan.status, PlanStatus::Infeasible(_)),
        "{:?}",
        plan.status
    );
    // The fallback is one of the candidates, and it is what the trajectory holds.
    assert!(plan.status.fallback().is_some());
    assert!(plan.trajectory.max_violation() > 0.0);
}

/// The warm start: a receding-horizon step from the predicted stage-1 beliefs starts
/// from the previous plan shifted: to the tight tolerances it reaches a certified point
/// in fewer iterations than the cold solve (measured 16 against 26), and with the
/// defaults it stops within a few iterations, feasible.
#[test]
fn warm_start_converges_in_few_iterations() {
    for settings in [tight(), ScpSettings::default()] {
        let mut planner =
            Planner::new(Problem::s5(Propagation::PartiallyClosedLoop), settings).unwrap();
        let plan = planner.step(&s5_robot(), &[s5_diver()]).unwrap().clone();
        let cold_iterations = plan.info.scp_iterations;
        let robot = plan.trajectory.robot(1);
        let mut diver = s5_diver();
        diver.belief.mean = plan.trajectory.diver(1, 0).mean;
        let warm = planner.step(&robot, &[diver]).unwrap();
        let iterations = warm.info.scp_iterations;
        assert!(
            iterations < cold_iterations,
            "warm {iterations} vs cold {cold_iterations}"
        );
        if settings == tight() {
            assert_eq!(
                warm.status,
                PlanStatus::Converged,
                "{:?}",
                warm.info.nlp_kkt
            );
        } else {
            assert!(warm.status.fallback().is_none(), "{:?}", warm.status);
            assert!(iterations <= 5, "warm start took {iterations} iterations");
        }
    }
}

#[test]
fn bad_settings_and_beliefs_are_typed_errors() {
    let mut p = Problem::s5(Propagation::PartiallyClosedLoop);
    p.horizon = 0;
    let e = Planner::new(p, ScpSettings::default()).err().unwrap();
    assert!(e.to_string().contains("horizon"), "{e}");
    let mut p = Problem::s5(Propagation::PartiallyClosedLoop);
    p.horizon = 1_000_000;
    assert!(Planner::new(p, ScpSettings::default()).is_err());
    let mut p = Problem::s5(Propagation::PartiallyClosedLoop);
    p.collision.delta = 0.7;
    let e = Planner::new(p, ScpSettings::default()).err().unwrap();
    assert!(e.to_string().contains("collision.delta = 0.7"), "{e}");
    let mut p = Problem::s5(Propagation::PartiallyClosedLoop);
    p.beta = 0.4;
    assert!(
        Planner::new(p, ScpSettings::default())
            .err()
            .unwrap()
            .to_string()
            .contains("beta")
    );
    let mut p = Problem::s5(Propagation::PartiallyClosedLoop);
    p.collision.robot_radius = 0.0;
    assert!(Planner::new(p, ScpSettings::default()).is_err());
    let bad = ScpSettings {
        max_iterations: 0,
        ..ScpSettings::default()
    };
    assert!(Planner::new(Problem::s5(Propagation::OpenLoop), bad).is_err());

    let mut planner = Planner::new(
        Problem::s5(Propagation::PartiallyClosedLoop),
        ScpSettings::default(),
    )
    .unwrap();
    let mut robot = s5_robot();
    robot.mean[0] = f64::NAN;
    assert!(planner.step(&robot, &[s5_diver()]).is_err());
    assert!(planner.step(&s5_robot(), &[]).is_err());
    assert!(
        planner
            .step(&s5_robot(), &[s5_diver(), s5_diver()])
            .is_err()
    );
    robot = s5_robot();
    robot.cov = Matrix6::from_element(f64::INFINITY);
    assert!(planner.step(&robot, &[s5_diver()]).is_err());
}

/// Regression: a horizon of 1 (and 2) survives many receding-horizon steps, including the
/// shift of the warm start and the previous-tail fallback.
#[test]
fn short_horizons_step_repeatedly() {
    for m in [1usize, 2] {
        let mut problem = Problem::s5(Propagation::PartiallyClosedLoop);
        problem.horizon = m;
        let mut planner = Planner::new(problem, ScpSettings::default()).unwrap();
        let mut robot = s5_robot();
        let mut diver = s5_diver();
        for _ in 0..6 {
            let plan = planner.step(&robot, &[diver]).unwrap().clone();
            assert_eq!(plan.trajectory.controls().len(), m);
            let (r, d, _) = plan.trajectory.predicted_start(&[diver]);
            robot = r;
            diver = d[0];
        }
        // A diver on top of the robot forces the fallback path too.
        diver.belief.mean[0] = robot.mean[0];
        diver.belief.mean[1] = robot.mean[1];
        let plan = planner.step(&robot, &[diver]).unwrap();
        assert!(!plan.is_feasible(), "{:?}", plan.status);
    }
}

/// Regression: a covariance that is not positive semi-definite is refused (it once made
/// every κ NaN, and NaN margins were counted as satisfied).
#[test]
fn beliefs_with_indefinite_covariances_are_refused() {
    let mut planner =
        Planner::new(Problem::s5(Propagation::OpenLoop), ScpSettings::default()).unwrap();
    let mut robot = s5_robot();
    robot.cov[(0, 0)] = -6.0;
    robot.cov[(1, 1)] = -6.0;
    let e = planner.step(&robot, &[s5_diver()]).err().unwrap();
    assert!(e.to_string().contains("robot belief covariance"), "{e}");
    let mut diver = s5_diver();
    diver.belief.cov[(0, 0)] = -1.0;
    let e = planner.step(&s5_robot(), &[diver]).err().unwrap();
    assert!(e.to_string().contains("diver[0] belief covariance"), "{e}");
}

/// Regression: a plan whose rollout diverges is never reported as satisfying the
/// constraints (NaN margins used to count as zero violation).
#[test]
fn a_diverging_rollout_counts_as_violated() {
    let mut planner =
        Planner::new(Problem::s5(Propagation::OpenLoop), ScpSettings::default()).unwrap();
    let mut robot = s5_robot();
    robot.mean[3] = 1e150;
    let controls = vec![nalgebra::Vector3::zeros(); 20];
    if let Ok((_, violation)) = planner.evaluate(&robot, &[s5_diver()], &controls) {
        assert!(violation > 1.0, "violation {violation}");
    }
    if let Ok(plan) = planner.step(&robot, &[s5_diver()]) {
        assert!(!plan.is_feasible(), "{:?}", plan.status);
        assert!(plan.trajectory.max_violation() > 1.0);
    }
}

/// With `open_loop_stages = m` a PCL problem constrains every stage on the open-loop
/// covariance: its constraint violation for any controls is the OL problem's, while with
/// 0 it is smaller (PCL covariances are smaller).
#[test]
fn open_loop_stages_constrain_on_the_open_loop_covariance() {
    let controls = vec![Vector3::new(10.0, -5.0, 0.5); 20];
    let violation = |mode, k| {
        let mut problem = Problem::s5(mode);
        problem.open_loop_stages = k;
        let mut planner = Planner::new(problem, ScpSettings::default()).unwrap();
        planner
            .evaluate(&s5_robot(), &[s5_diver()], &controls)
            .unwrap()
            .1
    };
    let ol = violation(Propagation::OpenLoop, 0);
    let pcl_all_ol = violation(Propagation::PartiallyClosedLoop, 20);
    let pcl = violation(Propagation::PartiallyClosedLoop, 0);
    assert!(ol > 0.0, "{ol}");
    assert!((ol - pcl_all_ol).abs() <= 1e-9 * ol, "{ol} vs {pcl_all_ol}");
    assert!(pcl < ol, "{pcl} vs {ol}");
    // And the setting is validated against the horizon.
    let mut bad = Problem::s5(Propagation::PartiallyClosedLoop);
    bad.open_loop_stages = 21;
    let err = Planner::new(bad, ScpSettings::default()).err().unwrap();
    assert!(err.to_string().contains("open_loop_stages"), "{err}");
}

/// `Problem::new` and its `with_*` methods build S5 without `Problem::s5`: the same plan,
/// bit for bit; and the documented defaults hold.
#[test]
fn a_problem_built_from_scratch_plans_as_s5() {
    let model = thaus_dynamics::coupled::CoupledModel::reference();
    let diver = thaus_diver::ConstantVelocity::reference(model.dt()).unwrap();
    let fresh = Problem::new(model, vec![thaus_diver::Diver::ConstantVelocity(diver)]);
    assert_eq!(fresh.horizon, 20);
    assert_eq!(fresh.mode, Propagation::PartiallyClosedLoop);
    assert_eq!(
        fresh.chance_covariance,
        thaus_rhc::ChanceCovariance::Predicted
    );
    assert!(fresh.linear.is_empty());
    assert_eq!(fresh.open_loop_stages, 0);
    let built = fresh
        .with_mode(Propagation::OpenLoop)
        .with_linear(thaus_rhc::HalfPlane::tank((-2.0, 8.0), (-4.0, 4.0)))
        .with_chance_covariance(thaus_rhc::ChanceCovariance::Updated);
    let s5 = Problem::s5(Propagation::OpenLoop);
    let mut a = Planner::new(built, ScpSettings::default()).unwrap();
    let mut b = Planner::new(s5, ScpSettings::default()).unwrap();
    let pa = a.step(&s5_robot(), &[s5_diver()]).unwrap();
    let pb = b.step(&s5_robot(), &[s5_diver()]).unwrap();
    assert_eq!(pa.status, pb.status);
    assert_eq!(
        pa.trajectory.cost().to_bits(),
        pb.trajectory.cost().to_bits()
    );
    assert_eq!(pa.trajectory.controls(), pb.trajectory.controls());
}

/// The trajectory's accessors index by stage and diver: with three divers, each
/// collision margin is the one computed here from the robot's and that diver's beliefs
/// at that stage, and κ of that pair.
#[test]
fn trajectory_margins_are_indexed_by_stage_and_diver() {
    let (problem, divers) = common::s5_three_divers();
    let mut planner = Planner::new(problem, ScpSettings::default()).unwrap();
    let plan = planner.step(&s5_robot(), &divers).unwrap();
    let t = &plan.trajectory;
    assert_eq!((t.horizon(), t.diver_count(), t.linear_count()), (20, 3, 4));
    let mut distinct = 0;
    for i in 1..=t.horizon() {
        for d in 0..t.diver_count() {
            let (robot, diver) = (t.robot(i), t.diver(i, d));
            let sc = robot.cov.fixed_view::<2, 2>(0, 0).into_owned()
                + diver.cov.fixed_view::<2, 2>(0, 0);
            let r = Vector2::new(robot.mean[0] - diver.mean[0], robot.mean[1] - diver.mean[1]);
            let md = (r.transpose() * sc.try_inverse().unwrap() * r)[0].sqrt();
            let margin = md - t.kappa(i, d).sqrt();
            assert!(
                (margin - t.collision_margin(i, d)).abs() <= 1e-9 * (1.0 + margin.abs()),
                "stage {i}, diver {d}: {margin} vs {}",
                t.collision_margin(i, d)
            );
            distinct += usize::from(d > 0 && t.collision_margin(i, d) != t.collision_margin(i, 0));
        }
    }
    // The divers are apart, so a wrong index would have been seen.
    assert!(distinct > 30, "{distinct}");
    assert!(t.max_collision_violation() <= 1e-9);
}

#[test]
#[should_panic(expected = "outside stages")]
fn a_collision_index_past_the_divers_panics() {
    let (_, plan) = pcl_plan();
    let _ = plan.trajectory.kappa(1, 1);
}

/// The certificate is small where the plan is a first-order point — PCL on S5 at
/// m = 10, 20 and 40, both κ sources, solved to tight SCP tolerances (measured: 1.5e-5 …
/// 3.8e-5) — and a `Converged` status always carries a certificate below the tolerance.
#[test]
fn the_certificate_is_small_at_m_10_20_and_40() {
    for m in [10, 20, 40] {
        for kappa in [KappaSource::Table, KappaSource::SmallObject] {
            let mut problem = Problem::s5(Propagation::PartiallyClosedLoop);
            problem.horizon = m;
            problem.collision.kappa = kappa;
            let mut planner = Planner::new(problem, tight()).unwrap();
            let plan = planner.step(&s5_robot(), &[s5_diver()]).unwrap();
            let c = plan.info.nlp_kkt;
            assert_eq!(
                plan.status,
                PlanStatus::Converged,
                "m = {m} {kappa:?}: {c:?}"
            );
            assert!(c.residual <= 1e-4, "m = {m} {kappa:?}: {c:?}");
            assert_eq!(c.feasibility, 0.0);
            assert!(c.binding > 0 && c.binding <= c.active);
        }
    }
}

/// The certificate is honest the other way too: a solve cut off after one SCP iteration,
/// and the default tolerances' early stop, are not first-order points, and are not
/// labelled converged.
#[test]
fn a_plan_that_is_not_stationary_is_not_labelled_converged() {
    let problem = Problem::s5(Propagation::PartiallyClosedLoop);
    let one = ScpSettings {
        max_iterations: 1,
        ..ScpSettings::default()
    };
    let mut planner = Planner::new(problem.clone(), one).unwrap();
    let plan = planner.step(&s5_robot(), &[s5_diver()]).unwrap();
    assert_eq!(
        plan.status,
        PlanStatus::Stopped(StopReason::IterationBudget)
    );
    assert!(
        plan.info.nlp_kkt.stationarity > 1e-2,
        "{:?}",
        plan.info.nlp_kkt
    );
    for mode in [Propagation::PartiallyClosedLoop, Propagation::OpenLoop] {
        let mut planner = Planner::new(Problem::s5(mode), ScpSettings::default()).unwrap();
        let tol = planner.settings().scp.kkt_tolerance;
        let plan = planner.step(&s5_robot(), &[s5_diver()]).unwrap();
        let c = plan.info.nlp_kkt;
        match plan.status {
            PlanStatus::Converged => assert!(c.residual <= tol, "{mode:?}: {c:?}"),
            PlanStatus::Stopped(StopReason::NotStationary) => {
                assert!(c.residual > tol, "{mode:?}: {c:?}")
            }
            other => panic!("{mode:?}: {other:?}"),
        }
    }
}

#[test]
fn a_slow_diver_keeps_its_heading_for_the_goal_above_the_threshold() {
    // A diver estimated to drift at 0.14 m/s towards north-east, believed heading north.
    let mut diver = s5_diver();
    diver.belief.mean[2] = 0.1;
    diver.belief.mean[3] = 0.1;
    let goals = |threshold: f64| {
        let mut problem = Problem::s5(Propagation::PartiallyClosedLoop);
        problem.goal.heading_speed_threshold = threshold;
        let mut planner = Planner::new(problem, ScpSettings::default()).unwrap();
        let plan = planner.step(&s5_robot(), &[diver]).unwrap();
        let t = &plan.trajectory;
        (0..=t.horizon())
            .map(|i| (t.goal(i) - t.diver_means(0)[i].fixed_rows::<2>(0)).into_owned())
            .collect::<Vec<_>>()
    };
    // Default (any motion): the goal is 2 m to the right of the velocity, 45° off +y.
    for g in goals(thaus_diver::HEADING_MIN_SPEED) {
        assert!(
            (g - Vector2::new(-2f64.sqrt(), 2f64.sqrt())).norm() < 1e-9,
            "{g:?}"
        );
    }
    // Above the drift: the believed heading (north) is kept, the goal 2 m east.
    for g in goals(0.5) {
        assert!((g - Vector2::new(0.0, 2.0)).norm() < 1e-9, "{g:?}");
    }
    // A negative threshold is refused, named.
    let mut problem = Problem::s5(Propagation::PartiallyClosedLoop);
    problem.goal.heading_speed_threshold = -1.0;
    let e = Planner::new(problem, ScpSettings::default()).err().unwrap();
    assert!(
        e.to_string().contains("goal.heading_speed_threshold"),
        "{e}"
    );
}

#[test]
fn the_heading_term_turns_the_bow_towards_the_diver() {
    // S5 PCL: the goal is 2 m to the diver's right, so facing the diver is a heading of
    // −π/2 at the goal (west of north). Without the term the heading is free.
    let heading_error = |q_heading: f64| {
        let mut problem = Problem::s5(Propagation::PartiallyClosedLoop);
        problem.cost.q_heading = q_heading;
        let mut planner = Planner::new(problem, tight()).unwrap();
        let plan = planner.step(&s5_robot(), &[s5_diver()]).unwrap();
        assert!(plan.is_feasible());
        let t = &plan.trajectory;
        let m = t.horizon();
        let d = t.diver_means(0)[m];
        let g = t.goal(m);
        let bearing = (d[1] - g[1]).atan2(d[0] - g[0]);
        thaus_core::angle::diff(t.means()[m][2], bearing).abs()
    };
    let free = heading_error(0.0);
    let held = heading_error(10.0);
    assert!(held < 0.2, "with the term: {held} rad off");
    assert!(
        free > 1.0,
        "without it the bow happened to face the diver: {free} rad"
    );
    let mut bad = Problem::s5(Propagation::PartiallyClosedLoop);
    bad.cost.q_heading = f64::NAN;
    let e = Planner::new(bad, ScpSettings::default()).err().unwrap();
    assert!(e.to_string().contains("cost.q_heading"), "{e}");
}
