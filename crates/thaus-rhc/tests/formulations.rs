//! The QP backends against each other, through the public [`QpSolver`] trait and the
//! planner's own subproblems.
//!
//! On single subproblems: the Riccati interior-point method against Clarabel (objective,
//! step, slacks; it converges to tighter residuals than Clarabel's defaults), and the two
//! Clarabel layouts against each other. On whole solves: the banded and the condensed
//! layouts run the same interior-point method, so they give the same plans within an SCP
//! iteration; the Riccati method may take another SCP path by rounding: the same outcome
//! and the same cost, controls within the SCP's own step tolerance.

mod common;

use common::{s5_diver, s5_robot};
use nalgebra::Vector3;
use thaus_rhc::{
    ClarabelSettings, DiverBelief, Plan, PlanStatus, Planner, PlannerSettings, Problem,
    Propagation, QpBackend, QpSolver, RiccatiSettings, ScpSettings, StageQp,
};

fn riccati() -> QpBackend {
    QpBackend::Riccati(RiccatiSettings::default())
}

fn banded() -> QpBackend {
    QpBackend::Banded(ClarabelSettings::default())
}

fn condensed() -> QpBackend {
    QpBackend::Condensed(ClarabelSettings::default())
}

fn plan(problem: &Problem, qp: QpBackend, divers: &[DiverBelief]) -> Plan {
    let settings = PlannerSettings {
        scp: ScpSettings::default(),
        qp,
    };
    let mut planner = Planner::new(problem.clone(), settings).unwrap();
    planner.step(&s5_robot(), divers).unwrap().clone()
}

/// The problems of the cross-solver tests: S5 in both modes, three divers, and no walls,
/// where index errors of one layout would show.
fn cases() -> Vec<(Problem, Vec<DiverBelief>, &'static str)> {
    let (three, divers3) = common::s5_three_divers();
    let mut no_walls = Problem::s5(Propagation::PartiallyClosedLoop);
    no_walls.linear.clear();
    let mut heading = Problem::s5(Propagation::PartiallyClosedLoop);
    heading.cost.q_heading = 10.0;
    vec![
        (
            Problem::s5(Propagation::PartiallyClosedLoop),
            vec![s5_diver()],
            "PCL",
        ),
        (Problem::s5(Propagation::OpenLoop), vec![s5_diver()], "OL"),
        (three, divers3, "three divers"),
        (no_walls, vec![s5_diver()], "no walls"),
        (heading, vec![s5_diver()], "heading term"),
    ]
}

/// Whole solves: `a` against `b`; `same_path` for the two Clarabel layouts.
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
    let control_tol = if same_path { 1e-4 } else { 5e-3 };
    assert!(dcost < 1e-6, "{what}: costs {} vs {}", a.cost(), b.cost());
    for (x, y) in a.controls().iter().zip(b.controls()) {
        assert!(
            (x - y).amax() < control_tol,
            "{what}: controls differ: {x} vs {y}"
        );
    }
}

#[test]
fn backends_give_the_same_plan() {
    for (problem, divers, what) in cases() {
        let b = plan(&problem, banded(), &divers);
        let c = plan(&problem, condensed(), &divers);
        let r = plan(&problem, riccati(), &divers);
        assert_same(&b, &c, true, &format!("{what} condensed"));
        assert_same(&b, &r, false, &format!("{what} riccati"));
    }
}

/// One subproblem, two solvers: the same objective and largest slack, steps within 1e-3 of
/// the input limits. With `b_tight` (the Riccati method), `b`'s KKT residual is bounded by
/// 1e-6, or by 1e-10 of the largest slack price: at ρ = 10⁴ the collision slacks are
/// priced 10⁵ and the residuals are rounding at that scale (measured at the S5 plan:
/// Riccati 3.1e-6, Clarabel 1.3e-5). Clarabel's default tolerances allow more.
fn assert_same_solution(
    a: &mut dyn QpSolver,
    b: &mut dyn QpSolver,
    b_tight: bool,
    qp: &StageQp,
    tau_max: &Vector3<f64>,
    what: &str,
) {
    let x = a.solve(qp).unwrap();
    let y = b.solve(qp).unwrap();
    assert!(x.solved && y.solved, "{what}: {x:?} {y:?}");
    let bound = 1e-6f64.max(1e-10 * qp.slack_prices().1);
    assert!(
        !b_tight || y.kkt_residual <= bound,
        "{what}: KKT residual {} above {bound} (the other's {})",
        y.kkt_residual,
        x.kkt_residual
    );
    let scale = 1.0 + x.objective.abs();
    assert!(
        (x.objective - y.objective).abs() <= 1e-6 * scale,
        "{what}: objectives {} vs {}",
        x.objective,
        y.objective
    );
    assert!(
        (x.max_slack - y.max_slack).abs() <= 1e-6 * (1.0 + x.max_slack),
        "{what}: largest slacks {} vs {}",
        x.max_slack,
        y.max_slack
    );
    for (u, v) in a.step().iter().zip(b.step()) {
        let d = (u - v).component_div(tau_max).amax();
        assert!(d <= 1e-3, "{what}: steps differ by {d} ({x:?} vs {y:?})");
    }
}

/// The same subproblems for each pair of solvers: at zero controls (constraints violated,
/// the elastic slacks positive) and at the converged plan (constraints active), at several
/// trust radii and penalties.
#[test]
fn backends_solve_the_same_subproblem() {
    let pairs = [(banded(), riccati(), true), (banded(), condensed(), false)];
    let mut compared = 0;
    for (problem, divers, what) in cases() {
        let m = problem.horizon;
        let tau_max = problem.model.tau_max();
        let mut planner = Planner::new(problem.clone(), ScpSettings::default()).unwrap();
        let solved = planner
            .step(&s5_robot(), &divers)
            .unwrap()
            .trajectory
            .controls()
            .to_vec();
        let layout = StageQp::new(&problem);
        for (a, b, b_tight) in pairs {
            let mut sa = a.build(&layout).unwrap();
            let mut sb = b.build(&layout).unwrap();
            for controls in [vec![Vector3::zeros(); m], solved.clone()] {
                for (trust, rho) in [(0.05, 100.0), (0.5, 100.0), (2.0, 1e4)] {
                    let qp = planner
                        .subproblem(&s5_robot(), &divers, &controls, trust, rho)
                        .unwrap();
                    let what = format!(
                        "{what}, {} vs {}, trust {trust}, rho {rho}",
                        a.name(),
                        b.name()
                    );
                    assert_same_solution(&mut *sa, &mut *sb, b_tight, qp, &tau_max, &what);
                    compared += 1;
                }
            }
        }
    }
    assert_eq!(compared, 60);
}

/// A solver refuses a subproblem of another layout rather than reading it out of bounds.
#[test]
fn a_solver_refuses_another_layout() {
    let s5 = Problem::s5(Propagation::PartiallyClosedLoop);
    let mut three = s5.clone();
    three.divers = vec![three.divers[0]; 3];
    let mut walls = s5.clone();
    walls.linear[0].alpha[0] *= -1.0;
    for backend in [riccati(), banded(), condensed()] {
        let mut solver = backend.build(&StageQp::new(&s5)).unwrap();
        assert!(solver.solve(&StageQp::new(&s5)).is_ok());
        let err = solver.solve(&StageQp::new(&three)).unwrap_err();
        assert_eq!(err.divers, 3);
        assert!(solver.solve(&StageQp::new(&walls)).is_err());
    }
}

/// `set_settings` with another backend rebuilds the solver: the plan is then the one a
/// planner built with that backend returns, bit for bit.
#[test]
fn set_settings_switches_the_backend() {
    let problem = Problem::s5(Propagation::PartiallyClosedLoop);
    let fresh = plan(&problem, banded(), &[s5_diver()]);
    let mut planner = Planner::new(problem, ScpSettings::default()).unwrap();
    let settings = PlannerSettings {
        qp: banded(),
        ..*planner.settings()
    };
    planner.set_settings(settings).unwrap();
    assert_eq!(planner.settings().qp, banded());
    let switched = planner.step(&s5_robot(), &[s5_diver()]).unwrap();
    assert_eq!(switched.info.scp_iterations, fresh.info.scp_iterations);
    assert_eq!(switched.info.qp_iterations, fresh.info.qp_iterations);
    let (switched, fresh) = (&switched.trajectory, &fresh.trajectory);
    assert_eq!(switched.cost().to_bits(), fresh.cost().to_bits());
    assert_eq!(switched.controls(), fresh.controls());
    let bad = PlannerSettings {
        qp: QpBackend::Riccati(RiccatiSettings {
            max_iterations: 0,
            ..RiccatiSettings::default()
        }),
        ..settings
    };
    let err = planner.set_settings(bad).unwrap_err();
    assert!(err.to_string().contains("riccati.max_iterations"), "{err}");
    assert_eq!(
        planner.settings().qp,
        banded(),
        "a refused change keeps the settings"
    );
}

/// Tracing prints, and changes nothing: the same plan bit for bit.
#[test]
fn tracing_changes_no_result() {
    let problem = Problem::s5(Propagation::PartiallyClosedLoop);
    let quiet = plan(&problem, riccati(), &[s5_diver()]);
    let settings = PlannerSettings {
        scp: ScpSettings {
            trace: true,
            ..ScpSettings::default()
        },
        qp: QpBackend::Riccati(RiccatiSettings {
            trace: true,
            ..RiccatiSettings::default()
        }),
    };
    let mut planner = Planner::new(problem, settings).unwrap();
    let traced = planner.step(&s5_robot(), &[s5_diver()]).unwrap();
    assert_eq!(traced.info.scp_iterations, quiet.info.scp_iterations);
    assert_eq!(traced.info.qp_iterations, quiet.info.qp_iterations);
    let (traced, quiet) = (&traced.trajectory, &quiet.trajectory);
    assert_eq!(traced.cost().to_bits(), quiet.cost().to_bits());
    assert_eq!(traced.controls(), quiet.controls());
}

/// The documented defaults are the values the planner was tuned with.
#[test]
fn the_defaults_are_the_documented_ones() {
    assert_eq!(QpBackend::default(), riccati());
    let r = RiccatiSettings::default();
    assert_eq!(
        (r.max_iterations, r.step_fraction, r.min_step),
        (60, 0.995, 1e-10)
    );
    assert_eq!(
        (r.tol_residual, r.tol_gap, r.tol_gap_relative, r.tol_almost),
        (1e-7, 1e-7, 1e-10, 1e-6)
    );
    assert!(!r.trace);
    let s = ScpSettings::default();
    assert_eq!(
        (s.trust_initial, s.trust_growth, s.trust_shrink, s.backtrack),
        (0.5, 2.0, 0.25, 0.5)
    );
    assert_eq!(
        (s.warm_trust_floor, s.trust_grow_ratio, s.accept_ratio),
        (0.25, 0.75, 0.1)
    );
    assert_eq!((s.penalty_initial, s.penalty_max), (100.0, 1e6));
    assert!(!s.trace);
    for (bad, field) in [
        (
            ScpSettings {
                trust_growth: 1.0,
                ..s
            },
            "scp.trust_growth",
        ),
        (
            ScpSettings {
                backtrack: 0.0,
                ..s
            },
            "scp.backtrack",
        ),
        (
            ScpSettings {
                warm_trust_floor: 1.5,
                ..s
            },
            "scp.warm_trust_floor",
        ),
        (
            ScpSettings {
                penalty_max: 10.0,
                ..s
            },
            "scp.penalty_max",
        ),
    ] {
        assert_eq!(bad.validate().unwrap_err().field(), field);
    }
}

/// S5 with a circle and a polygon beside the path: their rows (tangent half-planes and a
/// face with its own normal per stage) are solved alike by the three backends, on single
/// subproblems and on whole solves; a structure changes the layout a solver was built for.
#[test]
fn backends_agree_with_structures() {
    use thaus_core::obstacle::Obstacle;
    let problem = Problem::s5(Propagation::PartiallyClosedLoop).with_obstacles(vec![
        Obstacle::circle("c", [1.6, 0.4], 0.3).unwrap(),
        Obstacle::polygon("p", &[[2.4, -0.9], [3.4, -0.6], [3.2, 0.1], [2.3, -0.2]]).unwrap(),
    ]);
    let divers = [s5_diver()];
    let b = plan(&problem, banded(), &divers);
    let c = plan(&problem, condensed(), &divers);
    let r = plan(&problem, riccati(), &divers);
    assert!(b.is_feasible(), "{:?}", b.status);
    assert_same(&b, &c, true, "structures condensed");
    assert_same(&b, &r, false, "structures riccati");

    let m = problem.horizon;
    let tau_max = problem.model.tau_max();
    let mut planner = Planner::new(problem.clone(), ScpSettings::default()).unwrap();
    let solved = b.trajectory.controls().to_vec();
    let layout = StageQp::new(&problem);
    assert_eq!(
        (
            layout.diver_count(),
            layout.obstacle_count(),
            layout.collision_count()
        ),
        (1, 2, 3)
    );
    for (x, y, tight) in [(banded(), riccati(), true), (banded(), condensed(), false)] {
        let mut sa = x.build(&layout).unwrap();
        let mut sb = y.build(&layout).unwrap();
        for controls in [vec![Vector3::zeros(); m], solved.clone()] {
            for (trust, rho) in [(0.05, 100.0), (0.5, 100.0), (2.0, 1e4)] {
                let qp = planner
                    .subproblem(&s5_robot(), &divers, &controls, trust, rho)
                    .unwrap();
                let what = format!("structures, {} vs {}, trust {trust}", x.name(), y.name());
                assert_same_solution(&mut *sa, &mut *sb, tight, qp, &tau_max, &what);
            }
        }
        let plain = StageQp::new(&Problem::s5(Propagation::PartiallyClosedLoop));
        let err = sa.solve(&plain).unwrap_err();
        assert_eq!((err.divers, err.obstacles), (1, 0));
    }
}
