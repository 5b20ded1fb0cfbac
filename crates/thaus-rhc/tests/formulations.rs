//! The banded and the condensed Clarabel layouts solve the same QP with the same
//! interior-point method: the same plans, within an SCP iteration. The Riccati
//! interior-point method solves that QP too, more accurately than Clarabel's default
//! tolerances (see the crate's unit test against Clarabel on single subproblems), so its
//! SCP path may differ by rounding: the same outcome and the same cost, controls within
//! the SCP's own step tolerance.

mod common;

use common::{s5_diver, s5_robot};
use thaus_rhc::{
    DiverBelief, Formulation, Plan, PlanStatus, Planner, Problem, Propagation, ScpSettings,
};

fn plan(problem: &Problem, formulation: Formulation, divers: &[DiverBelief]) -> Plan {
    let settings = ScpSettings {
        formulation,
        ..ScpSettings::default()
    };
    let mut planner = Planner::new(problem.clone(), settings).unwrap();
    planner.step(&s5_robot(), divers).unwrap().clone()
}

/// Banded against `other`; `same_path` for the two Clarabel layouts.
fn assert_same(a: &Plan, b: &Plan, same_path: bool, what: &str) {
    assert_eq!(a.status, b.status, "{what}");
    assert!(
        b.info.kkt_residual <= 1e-6,
        "{what}: KKT residual {}",
        b.info.kkt_residual
    );
    if same_path {
        // The same interior-point method on two KKT systems: rounding may move the last
        // accepted SCP step by one iteration on the long OL solve (about 20 iterations).
        assert!(
            a.info.scp_iterations.abs_diff(b.info.scp_iterations) <= 1,
            "{what}: {} vs {} iterations",
            a.info.scp_iterations,
            b.info.scp_iterations
        );
    }
    if a.status != PlanStatus::Converged {
        return;
    }
    let (a, b) = (&a.trajectory, &b.trajectory);
    let dcost = (a.cost() - b.cost()).abs() / a.cost().abs();
    let (cost_tol, control_tol) = if same_path {
        (1e-6, 1e-4)
    } else {
        (1e-6, 5e-3)
    };
    assert!(
        dcost < cost_tol,
        "{what}: costs {} vs {}",
        a.cost(),
        b.cost()
    );
    for (x, y) in a.controls().iter().zip(b.controls()) {
        assert!(
            (x - y).amax() < control_tol,
            "{what}: controls differ: {x} vs {y}"
        );
    }
}

#[test]
fn formulations_give_the_same_plan() {
    for mode in [Propagation::PartiallyClosedLoop, Propagation::OpenLoop] {
        let problem = Problem::s5(mode);
        let banded = plan(&problem, Formulation::Banded, &[s5_diver()]);
        let condensed = plan(&problem, Formulation::Condensed, &[s5_diver()]);
        let riccati = plan(&problem, Formulation::Riccati, &[s5_diver()]);
        assert_same(&banded, &condensed, true, &format!("{mode:?} condensed"));
        assert_same(&banded, &riccati, false, &format!("{mode:?} riccati"));
    }
}

/// The same with three divers and with no linear constraints, where index errors of
/// one layout would show.
#[test]
fn formulations_agree_with_several_divers_and_without_walls() {
    let mut three = Problem::s5(Propagation::PartiallyClosedLoop);
    three.divers = vec![three.divers[0]; 3];
    let mut d1 = s5_diver();
    d1.belief.mean[1] = 2.5;
    let mut d2 = s5_diver();
    d2.belief.mean[0] = 4.0;
    let divers3 = [s5_diver(), d1, d2];
    let mut no_walls = Problem::s5(Propagation::PartiallyClosedLoop);
    no_walls.linear.clear();
    for (problem, divers, what) in [
        (three, &divers3[..], "three divers"),
        (no_walls, &divers3[..1], "no walls"),
    ] {
        let banded = plan(&problem, Formulation::Banded, divers);
        let condensed = plan(&problem, Formulation::Condensed, divers);
        let riccati = plan(&problem, Formulation::Riccati, divers);
        assert_same(&banded, &condensed, true, &format!("{what} condensed"));
        assert_same(&banded, &riccati, false, &format!("{what} riccati"));
    }
}
