//! The banded and the condensed layouts solve the same QP: the same plans.

mod common;

use common::{s5_diver, s5_robot};
use thaus_rhc::{Formulation, Mode, PlanStatus, Planner, Problem, ScpSettings};

#[test]
fn banded_and_condensed_give_the_same_plan() {
    for mode in [Mode::PartiallyClosedLoop, Mode::OpenLoop] {
        let mut plans = Vec::new();
        for formulation in [Formulation::Banded, Formulation::Condensed] {
            let settings = ScpSettings {
                formulation,
                ..ScpSettings::default()
            };
            let mut planner = Planner::new(Problem::s5(mode), settings).unwrap();
            plans.push(planner.step(&s5_robot(), &[s5_diver()]).unwrap().clone());
        }
        let (a, b) = (&plans[0], &plans[1]);
        assert_eq!(a.status, b.status, "{mode:?}");
        // OL is infeasible on S5 (see the crate docs): both layouts spend the budget on
        // the same elastic problem, and rounding may shift the last accepted step by one
        // iteration; compare the plans only when they converged.
        if a.status != PlanStatus::Converged {
            assert!(a.iterations.abs_diff(b.iterations) <= 1, "{mode:?}");
            continue;
        }
        assert_eq!(a.iterations, b.iterations, "{mode:?}");
        {
            assert!(
                b.kkt_residual <= 1e-6,
                "{mode:?}: condensed KKT residual {}",
                b.kkt_residual
            );
        }
        let dcost = (a.cost - b.cost).abs() / a.cost.abs();
        assert!(dcost < 1e-6, "{mode:?}: costs {} vs {}", a.cost, b.cost);
        for (x, y) in a.controls.iter().zip(&b.controls) {
            assert!(
                (x - y).amax() < 1e-4,
                "{mode:?}: controls differ: {x} vs {y}"
            );
        }
    }
}

/// The same with three divers and with no linear constraints, where index errors of
/// one layout would show.
#[test]
fn layouts_agree_with_several_divers_and_without_walls() {
    let mut three = Problem::s5(Mode::PartiallyClosedLoop);
    three.divers = vec![three.divers[0]; 3];
    let mut d1 = s5_diver();
    d1.belief.mean[1] = 2.5;
    let mut d2 = s5_diver();
    d2.belief.mean[0] = 4.0;
    let divers3 = [s5_diver(), d1, d2];
    let mut no_walls = Problem::s5(Mode::PartiallyClosedLoop);
    no_walls.linear.clear();
    for (problem, divers) in [(three, &divers3[..]), (no_walls, &divers3[..1])] {
        let mut costs = Vec::new();
        for formulation in [Formulation::Banded, Formulation::Condensed] {
            let settings = ScpSettings {
                formulation,
                ..ScpSettings::default()
            };
            let mut planner = Planner::new(problem.clone(), settings).unwrap();
            let plan = planner.step(&s5_robot(), divers).unwrap();
            costs.push((plan.status, plan.iterations, plan.cost));
        }
        assert_eq!(costs[0].0, costs[1].0);
        assert_eq!(costs[0].1, costs[1].1);
        assert!(
            (costs[0].2 - costs[1].2).abs() <= 1e-6 * costs[0].2.abs(),
            "{costs:?}"
        );
    }
}
