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
        assert_eq!(a.iterations, b.iterations, "{mode:?}");
        if a.status == PlanStatus::Converged {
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
