//! The shipped S5-CL file: it holds docs/spec.md §3's numbers, builds its three controllers
//! (potential field, OLRHC, PCLRHC), runs them, and rejects bad `rhc` keys naming them.

use std::path::{Path, PathBuf};

use thaus_core::params;
use thaus_rhc::Propagation;
use thaus_scenario::{ClosedLoop, load, parse};
use thaus_sim::{ControlStatus, run};

fn file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/scenarios/s5_closed_loop.toml")
}

fn text() -> String {
    std::fs::read_to_string(file()).unwrap()
}

fn closed_loop() -> ClosedLoop {
    load(file()).unwrap().closed_loop().unwrap().unwrap()
}

fn err(from: &str, to: &str) -> String {
    let t = text();
    assert_eq!(t.matches(from).count(), 1, "{from}");
    parse(Path::new("s5cl.toml"), &t.replacen(from, to, 1))
        .unwrap_err()
        .to_string()
}

#[test]
fn the_file_holds_the_spec_numbers() {
    let cl = closed_loop();
    let w = &cl.world;
    assert_eq!(w.steps, 60);
    assert_eq!(w.dt, params::DT_REF);
    assert!(w.noise);
    let diag = |m: &dyn Fn(usize) -> f64, n: usize| (0..n).map(m).collect::<Vec<f64>>();
    let sq = |s: &[f64]| s.iter().map(|x| x * x).collect::<Vec<f64>>();
    let pc = w.process_cov();
    assert_eq!(diag(&|i| pc[(i, i)], 6), sq(&params::ROBOT_W_STD));
    let v = w.robot_measurement_cov();
    assert_eq!(diag(&|i| v[(i, i)], 3), sq(&params::ROBOT_V_STD));
    let vd = w.diver_measurement_cov(0).unwrap();
    assert_eq!(diag(&|i| vd[(i, i)], 2), sq(&params::DIVER_V_STD));
    assert_eq!(w.divers.len(), 1);
    assert_eq!(
        cl.collision_radius(),
        params::ROBOT_RADIUS + params::DIVER_RADIUS
    );
    assert_eq!(
        cl.controller_names(),
        ["potential_field", "olrhc", "pclrhc"]
    );
    let s = load(file()).unwrap();
    let d = &s.divers.as_ref().unwrap()[0];
    assert_eq!(d.process_std, Some(params::DIVER_W_STD));
}

#[test]
fn every_controller_runs_and_only_the_planners_log_plans() {
    let mut cl = closed_loop();
    cl.world.steps = 4;
    for name in ["potential_field", "olrhc", "pclrhc"] {
        let mut c = cl.controller(Some(name)).unwrap();
        let t = run(&cl.world, c.as_mut()).unwrap();
        let planned = t.planner.iter().filter(|p| p.is_some()).count();
        if name == "potential_field" {
            assert_eq!(planned, 0);
            assert!(t.status.iter().all(|s| *s == ControlStatus::Nominal));
        } else {
            assert_eq!(planned, 5, "{name}");
        }
        assert!(t.robot_beliefs.iter().all(Option::is_some), "{name}");
    }
}

#[test]
fn the_rhc_mode_replaces_the_planning_mode() {
    // The file's [planning] says pcl; the olrhc entry must plan open loop, whose wider
    // covariances give another plan, so another first command.
    let s = load(file()).unwrap();
    assert_eq!(
        Propagation::from(s.planning.as_ref().unwrap().mode),
        Propagation::PartiallyClosedLoop
    );
    let mut cl = closed_loop();
    cl.world.steps = 0;
    let first = |name: &str| {
        let mut c = cl.controller(Some(name)).unwrap();
        run(&cl.world, c.as_mut()).unwrap().commands[0]
    };
    let (ol, pcl) = (first("olrhc"), first("pclrhc"));
    assert!((ol - pcl).norm() > 1e-6, "{ol:?} {pcl:?}");
}

#[test]
fn bad_rhc_keys_are_refused_naming_the_full_key() {
    for (from, to, key) in [
        (
            "[controllers.rhc]\nmode = \"ol\"",
            "[controllers.rhc]\nmode = \"olx\"",
            "olx",
        ),
        (
            "[controllers.rhc]\nmode = \"ol\"",
            "[controllers.rhc]\nmode = \"ol\"\nmax_iterations = 0",
            "controllers[1].rhc.max_iterations",
        ),
        (
            "[controllers.rhc]\nmode = \"ol\"",
            "[controllers.rhc]\nmode = \"ol\"\nbogus = 1",
            "bogus",
        ),
        ("[controllers.rhc]\nmode = \"ol\"", "", "controllers[1].rhc"),
        (
            "name = \"olrhc\"\nkind = \"rhc\"",
            "name = \"olrhc\"\nkind = \"potential_field\"",
            "controllers[1].potential_field",
        ),
        ("horizon = 20", "horizon = 0", "planning.horizon"),
        ("dt = 0.25\nhorizon", "dt = 0.5\nhorizon", "planning.dt"),
    ] {
        let msg = err(from, to);
        assert!(msg.contains(key), "{key}: {msg}");
        assert!(msg.contains("s5cl.toml"), "{msg}");
        assert!(!msg.contains('\n'), "{msg}");
    }
    // Without [planning] an rhc controller has no problem to plan.
    let t = text();
    let cut = t.find("\n[planning]\n").unwrap();
    let msg = parse(Path::new("s5cl.toml"), &t[..cut])
        .unwrap_err()
        .to_string();
    assert!(msg.contains("planning = missing"), "{msg}");
    assert!(msg.contains("controllers[1]"), "{msg}");
    // A second diver in [[divers]] that [planning] does not describe.
    let diver = &t[t.find("\n[[divers]]\n").unwrap()..t.find("\n# ----").unwrap()];
    let two = t.replacen(diver, &format!("{diver}{diver}"), 1);
    let msg = parse(Path::new("s5cl.toml"), &two).unwrap_err().to_string();
    assert!(msg.contains("planning.divers"), "{msg}");
}
