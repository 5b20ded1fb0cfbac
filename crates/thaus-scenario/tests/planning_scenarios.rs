//! The `[planning]` section: the shipped S5 file is the problem of docs/spec.md §5 S5, and every bad
//! value is reported with its key.

use std::path::Path;

use thaus_core::params;
use thaus_rhc::{KappaSource, Propagation};
use thaus_scenario::{ScenarioError, load, parse};

fn s5_text() -> String {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../data/scenarios/s5_rendezvous.toml"
    );
    std::fs::read_to_string(path).unwrap()
}

#[test]
fn s5_file_holds_the_spec_problem() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../data/scenarios/s5_rendezvous.toml"
    );
    let s = load(path).unwrap();
    let spec = s.planning.as_ref().unwrap();
    let p = spec.problem("planning", &s.hulls().unwrap().model).unwrap();
    assert_eq!(p.horizon, 20);
    assert_eq!(p.mode, Propagation::PartiallyClosedLoop);
    assert_eq!(p.collision.kappa, KappaSource::Table);
    assert_eq!(p.model.dt(), params::DT_REF);
    assert_eq!(p.beta, params::BETA);
    assert_eq!(p.collision.delta, params::DELTA);
    assert_eq!(
        p.combined_radius(),
        params::ROBOT_RADIUS + params::DIVER_RADIUS
    );
    for k in 0..3 {
        assert_eq!(p.model.tau_max()[k], params::TAU_MAX[k]);
        assert_eq!(p.v[(k, k)], params::ROBOT_V_STD[k].powi(2));
    }
    for k in 0..6 {
        assert_eq!(
            p.model.process_noise()[(k, k)],
            params::ROBOT_W_STD[k].powi(2)
        );
    }
    assert_eq!(p.linear.len(), 4);
    let (robot, divers) = spec.beliefs("planning").unwrap();
    assert_eq!(robot.cov[(0, 0)], 0.1f64.powi(2));
    assert_eq!(divers.len(), 1);
    assert_eq!(divers[0].belief.mean[0], 2.0);
    assert_eq!(divers[0].belief.mean[1], -1.5);
    assert_eq!(divers[0].belief.mean[2], 0.25);
}

/// Replaces the first line starting with `key =` by `key = value`.
fn with(text: &str, key: &str, value: &str) -> String {
    let mut done = false;
    text.lines()
        .map(|l| {
            if !done && l.trim_start().starts_with(&format!("{key} =")) {
                done = true;
                format!("{key} = {value}")
            } else {
                l.to_owned()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn error(text: &str) -> String {
    let e = parse(Path::new("s5.toml"), text).unwrap_err();
    let msg = e.to_string();
    assert!(!msg.contains('\n'), "{msg}");
    assert!(msg.starts_with("s5.toml: "), "{msg}");
    msg
}

#[test]
fn bad_values_name_their_key_and_value() {
    let t = s5_text();
    let cases = [
        ("dt", "0.0", "planning.dt = 0"),
        ("dt", "nan", "planning.dt = NaN"),
        ("horizon", "0", "planning.horizon = 0"),
        ("horizon", "1000000", "planning.horizon = 1e6"),
        ("delta", "0.5", "planning.delta = 0.5"),
        ("beta", "0.4", "planning.beta = 0.4"),
        ("robot_radius", "-1.0", "planning.robot_radius = -1"),
        ("diver", "3", "planning.goal.diver = 3"),
        (
            "std",
            "[0.1, 0.1, -0.05, 0.05, 0.05, 0.01]",
            "planning.robot.std[2] = -0.05",
        ),
    ];
    for (key, value, expected) in cases {
        let msg = error(&with(&t, key, value));
        assert!(msg.contains(expected), "{key} = {value}: {msg}");
    }
}

#[test]
fn a_covariance_that_is_not_positive_semi_definite_is_refused() {
    let t = s5_text().replace(
        "std = [0.1, 0.1, 0.05, 0.05, 0.05, 0.01]",
        "cov = [1, 2, 0, 0, 0, 0,  2, 1, 0, 0, 0, 0,  0, 0, 1, 0, 0, 0,  0, 0, 0, 1, 0, 0,  0, 0, 0, 0, 1, 0,  0, 0, 0, 0, 0, 1]",
    );
    let msg = error(&t);
    assert!(
        msg.contains("planning.robot.cov") && msg.contains("semi-definite"),
        "{msg}"
    );
}

#[test]
fn unknown_keys_and_wrong_types_are_errors() {
    let t = s5_text();
    let msg = error(&t.replace("[planning.goal]", "[planning.goal]\nbogus = 1"));
    assert!(msg.contains("bogus"), "{msg}");
    let msg = error(&with(&t, "horizon", "\"twenty\""));
    assert!(msg.contains("horizon"), "{msg}");
    let msg = error(&with(&t, "mode", "\"closed\""));
    assert!(msg.contains("mode") || msg.contains("closed"), "{msg}");
    assert!(matches!(
        parse(Path::new("s5.toml"), &with(&t, "horizon", "0")),
        Err(ScenarioError::Invalid { .. })
    ));
}

/// A planning step of 20–60 s (the RK4 map is far outside its accurate range there):
/// whatever the SCP manages, no plan is labelled `converged` without a certificate, and
/// the zero-controls stop (the old `converged` of this case, with the goal reachable)
/// is reported as not stationary.
#[test]
fn long_planning_steps_end_in_a_truthful_status() {
    use thaus_rhc::{PlanStatus, Planner};
    for dt in ["20.0", "40.0", "60.0"] {
        let text = with(&s5_text(), "dt", dt);
        let s = parse(Path::new("s5.toml"), &text).unwrap();
        let spec = s.planning.as_ref().unwrap();
        for mode in [Propagation::PartiallyClosedLoop, Propagation::OpenLoop] {
            let mut p = spec.problem("planning", &s.hulls().unwrap().model).unwrap();
            p.mode = mode;
            let (robot, divers) = spec.beliefs("planning").unwrap();
            let mut planner = Planner::new(p, spec.settings("planning").unwrap()).unwrap();
            let plan = planner.step(&robot, &divers).unwrap();
            let c = plan.info.nlp_kkt;
            match plan.status {
                PlanStatus::Converged => assert!(c.residual <= 1e-3, "dt {dt} {mode:?}: {c:?}"),
                PlanStatus::Stopped(_) => {
                    assert!(c.residual > 1e-3, "dt {dt} {mode:?}: {c:?}");
                    assert_eq!(c.feasibility, 0.0, "dt {dt} {mode:?}: {c:?}");
                }
                PlanStatus::Infeasible(_) => {
                    assert!(c.feasibility > 0.0, "dt {dt} {mode:?}: {c:?}");
                    assert!(plan.trajectory.max_violation() > 0.0);
                }
            }
            if plan.trajectory.controls().iter().all(|u| u.norm() == 0.0) {
                assert!(
                    !matches!(plan.status, PlanStatus::Converged),
                    "dt {dt} {mode:?}"
                );
            }
        }
    }
}

/// `[[planning.obstacles]]`: circles and polygons into `Problem::obstacles` (none, and
/// `None` in the spec, without the key), and every bad entry named by its key: geometry,
/// kind-specific keys, unknown keys, and a circle outside κ's certified range for the
/// file's noise.
#[test]
fn planning_obstacles_build_into_the_problem_and_bad_ones_are_named() {
    use thaus_core::obstacle::Obstacle;
    let s5 = s5_text();
    let circle = "[[planning.obstacles]]\nkind = \"circle\"\ncentre = [1.6, 0.4]\nradius = 0.3\n";
    let polygon = "[[planning.obstacles]]\nkind = \"polygon\"\n\
                   vertices = [[2.4, -0.9], [3.4, -0.6], [3.2, 0.1], [2.3, -0.2]]\n";
    let build = |text: &str| {
        let s = parse(Path::new("s5.toml"), text).unwrap();
        let spec = s.planning.clone().unwrap();
        let problem = spec.problem("planning", &s.hulls().unwrap().model).unwrap();
        (spec, problem)
    };
    let (spec, problem) = build(&s5);
    assert!(spec.obstacles.is_none() && problem.obstacles.is_empty());
    let (spec, problem) = build(&format!("{s5}\n{circle}{polygon}"));
    assert_eq!(spec.obstacles.as_ref().map(Vec::len), Some(2));
    assert_eq!(
        problem.obstacles[0],
        Obstacle::circle("x", [1.6, 0.4], 0.3).unwrap()
    );
    assert_eq!(problem.obstacles[1].faces().len(), 4);
    // The problem plans, and its plan reports both structures.
    let mut planner = thaus_rhc::Planner::new(problem, spec.settings("planning").unwrap()).unwrap();
    let (robot, divers) = spec.beliefs("planning").unwrap();
    let plan = planner.step(&robot, &divers).unwrap();
    assert_eq!(plan.trajectory.obstacle_count(), 2);

    let cases = [
        (
            circle.replace("radius = 0.3", "radius = -1.0"),
            "planning.obstacles[0].radius = -1",
        ),
        (
            circle.replace("radius = 0.3", "radius = 1e9"),
            "planning.obstacles[0].radius = 1e9",
        ),
        (
            circle.replace("radius = 0.3\n", ""),
            "planning.obstacles[0].radius",
        ),
        (
            format!("{circle}vertices = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]\n"),
            "planning.obstacles[0].vertices",
        ),
        (
            polygon.replace("[3.2, 0.1]", "[2.5, -0.6]"),
            "planning.obstacles[0].vertices",
        ),
        (
            polygon.replace("[2.3, -0.2]]", "[2.3, nan]]"),
            "planning.obstacles[0].vertices[3][1] = NaN",
        ),
        (
            format!("{polygon}radius = 0.3\n"),
            "planning.obstacles[0].radius",
        ),
        (
            circle.replace("centre = [1.6, 0.4]", "centre = [1.6, inf]"),
            "planning.obstacles[0].centre[1] = inf",
        ),
    ];
    for (entry, expected) in cases {
        let msg = error(&format!("{s5}\n{entry}"));
        assert!(msg.contains(expected), "{entry}: {msg}");
    }
    // A second entry is named by its index.
    let msg = error(&format!(
        "{s5}\n{circle}{}",
        circle.replace("radius = 0.3", "radius = 0.0")
    ));
    assert!(msg.contains("planning.obstacles[1].radius = 0"), "{msg}");
    // serde refuses an unknown key or kind, naming it.
    let msg = error(&format!("{s5}\n{}", circle.replace("centre", "center")));
    assert!(msg.contains("center"), "{msg}");
    let msg = error(&format!(
        "{s5}\n{}",
        circle.replace("\"circle\"", "\"square\"")
    ));
    assert!(msg.contains("square"), "{msg}");
    // A robot whose position the noise lets be known to 1e-9 m: κ is not certified for
    // R/σ_min = 0.8 m / 7e-10 m.
    let precise = with(
        &with(&s5, "process_std", "[1e-9, 1e-9, 1e-9, 1e-9, 1e-9, 1e-9]"),
        "measurement_std",
        "[1e-9, 1e-9, 1e-9]",
    )
    .replace(
        "std = [0.1, 0.1, 0.05, 0.05, 0.05, 0.01]",
        "std = [1e-9, 1e-9, 1e-9, 1e-9, 1e-9, 1e-9]",
    );
    let msg = error(&format!("{precise}\n{circle}"));
    assert!(
        msg.contains("planning.obstacles[0].radius = 0.3") && msg.contains("certified"),
        "{msg}"
    );
    // Polygons need no κ: the same noise with a polygon is accepted.
    parse(Path::new("s5.toml"), &format!("{precise}\n{polygon}")).unwrap();
}
