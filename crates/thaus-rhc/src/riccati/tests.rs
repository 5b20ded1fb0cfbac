//! The structured and the dense products of the recursion agree, and bad settings are refused.

use super::*;
use crate::Propagation;
use crate::problem::Problem;
use crate::stage_qp::slack_price;

/// A subproblem of S5 shape (walls, one diver) built from the model's Jacobians along
/// a turning trajectory; some rows are violated at z = 0.
fn s5_like(problem: &Problem) -> StageQp {
    let mut qp = StageQp::new(problem);
    let (m, nl, nd) = (qp.horizon(), qp.linear_count(), qp.collision_count());
    let tau_max = problem.model.tau_max();
    let mut x = Vector6::new(0.0, 0.0, 0.3, 0.2, 0.0, 0.0);
    for j in 0..m {
        let tau = Vector3::new(0.4, 0.2 * (j as f64).sin(), 0.1).component_mul(&tau_max);
        let (next, a, b) = problem.model.step_with_jacobians(&x, &tau);
        qp.state_jacobians_mut()[j] = a;
        qp.input_jacobians_mut()[j] = b;
        qp.control_gradients_mut()[j] = Vector3::new(0.1, -0.05, 0.02) * (j as f64 * 0.3).cos();
        qp.control_upper_mut()[j] = 0.5 * tau_max;
        qp.control_lower_mut()[j] = 0.3 * tau_max;
        x = next;
    }
    qp.set_yaw_bound(0.4);
    for i in 1..=m {
        qp.state_gradients_mut()[i - 1] =
            Vector6::new(-1.0, 0.5, 0.01, 0.0, 0.0, 0.0) * (i as f64 / m as f64);
        for l in 0..nl {
            qp.linear_bounds_mut()[(i - 1) * nl + l] = 0.5 - 0.1 * ((i + l) % 7) as f64;
        }
        for d in 0..nd {
            let k = (i - 1) * nd + d;
            let phi = 0.2 * i as f64;
            qp.collision_normals_mut()[k] = Vector2::new(phi.cos(), phi.sin());
            qp.collision_bounds_mut()[k] = 0.2 - 0.03 * i as f64;
        }
    }
    qp.set_slack_prices(slack_price(100.0, true), slack_price(100.0, false));
    qp
}

#[test]
fn structured_and_dense_recursions_reach_the_same_solution() {
    let problem = Problem::s5(Propagation::PartiallyClosedLoop);
    let stage = s5_like(&problem);
    let mut qp = RiccatiQp::new(&stage, RiccatiSettings::default());
    qp.load(&stage);
    assert!(qp.pose.iter().all(|&p| p), "the fast path is exercised");
    let fast = qp.interior_point();
    let fast_step = qp.u.clone();
    qp.pose.iter_mut().for_each(|p| *p = false);
    let dense = qp.interior_point();
    assert!(fast.solved && dense.solved, "{fast:?} {dense:?}");
    assert!(fast.max_slack > 1e-3, "some rows are violated: {fast:?}");
    let scale = 1.0 + dense.objective.abs();
    assert!((fast.objective - dense.objective).abs() <= 1e-9 * scale);
    for (f, d) in fast_step.iter().zip(&qp.u) {
        assert!((f - d).amax() <= 1e-6 * (1.0 + d.amax()), "{f} vs {d}");
    }
}

#[test]
fn settings_are_validated() {
    assert!(RiccatiSettings::default().validate().is_ok());
    let bad = [
        RiccatiSettings {
            max_iterations: 0,
            ..RiccatiSettings::default()
        },
        RiccatiSettings {
            tol_residual: -1.0,
            ..RiccatiSettings::default()
        },
        RiccatiSettings {
            step_fraction: 1.0,
            ..RiccatiSettings::default()
        },
    ];
    let fields = [
        "riccati.max_iterations",
        "riccati.tol_residual",
        "riccati.step_fraction",
    ];
    for (s, f) in bad.iter().zip(fields) {
        assert_eq!(s.validate().unwrap_err().field(), f);
    }
}
