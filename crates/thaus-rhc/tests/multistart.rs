//! Multi-start cold solves (`ScpSettings::multi_start`): on S5 and on variants of it (other
//! diver starts and velocities, three divers, both modes and κ sources), the kept plan is
//! never worse than the zero start's, is as safe as every plan reported feasible, and says
//! which start it came from.

mod common;

use common::{s5_diver, s5_robot, s5_three_divers};
use thaus_rhc::{
    DiverBelief, InitialGuess, KappaSource, Plan, Planner, Problem, Propagation, ScpSettings,
};

fn variants() -> Vec<(String, Problem, Vec<DiverBelief>)> {
    let mut out = Vec::new();
    for mode in [Propagation::OpenLoop, Propagation::PartiallyClosedLoop] {
        for kappa in [KappaSource::Table, KappaSource::SmallObject] {
            let mut p = Problem::s5(mode);
            p.collision.kappa = kappa;
            // S5; the diver ahead and swimming across; the diver closer, coming back.
            let mut across = s5_diver();
            across.belief.mean = nalgebra::Vector4::new(3.0, 1.0, 0.0, -0.3);
            across.heading = -std::f64::consts::FRAC_PI_2;
            let mut back = s5_diver();
            back.belief.mean = nalgebra::Vector4::new(1.5, -1.0, -0.2, 0.0);
            back.heading = std::f64::consts::PI - 1e-9;
            for (name, d) in [("s5", s5_diver()), ("across", across), ("back", back)] {
                out.push((format!("{mode:?}/{kappa:?}/{name}"), p.clone(), vec![d]));
            }
        }
    }
    let (p, d) = s5_three_divers();
    out.push(("three divers".into(), p, d));
    out
}

fn solve(problem: &Problem, divers: &[DiverBelief], multi_start: bool) -> Plan {
    let settings = ScpSettings {
        multi_start,
        ..ScpSettings::default()
    };
    let mut planner = Planner::new(problem.clone(), settings).unwrap();
    planner.step(&s5_robot(), divers).unwrap().clone()
}

#[test]
fn the_kept_plan_is_never_worse_than_the_zero_start() {
    let tol = ScpSettings::default().violation_tolerance;
    let mut other_starts_won = 0;
    for (name, problem, divers) in variants() {
        let zero = solve(&problem, &divers, false);
        let multi = solve(&problem, &divers, true);
        // The table of docs/optimality.md, "Good optima from a cold start" (--nocapture).
        eprintln!(
            "| {name} | {} {:.3} | {} {:.3} | {} |",
            zero.status.name(),
            zero.trajectory.cost(),
            multi.status.name(),
            multi.trajectory.cost(),
            multi.info.initial_guess.name()
        );
        assert_eq!(zero.info.initial_guess, InitialGuess::Zero, "{name}");
        assert!(
            InitialGuess::COLD.contains(&multi.info.initial_guess),
            "{name}: {:?}",
            multi.info.initial_guess
        );
        if multi.info.initial_guess != InitialGuess::Zero {
            other_starts_won += 1;
        }
        if zero.is_feasible() {
            assert!(multi.is_feasible(), "{name}: the zero start was feasible");
            assert!(
                multi.trajectory.cost() <= zero.trajectory.cost() + 1e-9,
                "{name}: multi-start {} > zero start {}",
                multi.trajectory.cost(),
                zero.trajectory.cost()
            );
        } else if !multi.is_feasible() {
            assert!(
                multi.trajectory.max_collision_violation()
                    <= zero.trajectory.max_collision_violation() + 1e-12,
                "{name}"
            );
        }
        if multi.is_feasible() {
            assert!(multi.trajectory.max_violation() <= tol, "{name}");
        }
    }
    // The starts are not decoration: some variant keeps a plan from another start.
    assert!(other_starts_won >= 1, "the zero start won every variant");
}

#[test]
fn multi_start_acts_on_cold_steps_only() {
    let settings = ScpSettings {
        multi_start: true,
        ..ScpSettings::default()
    };
    let mut planner =
        Planner::new(Problem::s5(Propagation::PartiallyClosedLoop), settings).unwrap();
    planner.step(&s5_robot(), &[s5_diver()]).unwrap();
    let second = planner.step(&s5_robot(), &[s5_diver()]).unwrap();
    assert_eq!(second.info.initial_guess, InitialGuess::Warm);
    planner.reset();
    let cold = planner.step(&s5_robot(), &[s5_diver()]).unwrap();
    assert!(InitialGuess::COLD.contains(&cold.info.initial_guess));
    let given = planner
        .solve_from(
            &s5_robot(),
            &[s5_diver()],
            &vec![nalgebra::Vector3::zeros(); 20],
        )
        .unwrap();
    assert_eq!(given.info.initial_guess, InitialGuess::Given);
}
