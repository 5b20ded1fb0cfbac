//! Closed-loop scenarios S3 and S4 end to end, and the messages of bad closed-loop values.

use super::{ClosedLoop, VehicleKind};
use std::path::{Path, PathBuf};
use thaus_sim::{run, summarize, tracking_metrics};

fn data(file: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../data/scenarios")
        .join(file)
}

fn closed_loop(file: &str) -> ClosedLoop {
    crate::load(data(file))
        .unwrap()
        .closed_loop()
        .unwrap()
        .unwrap()
}

#[test]
fn s3_clears_the_diver_and_settles_at_the_goal_on_both_plants() {
    let s3 = closed_loop("s3_static_diver.toml");
    for v in [VehicleKind::Coupled, VehicleKind::Decoupled] {
        let c = s3.with_vehicle(v).unwrap();
        let mut ctl = c.controller(None).unwrap();
        let t = run(&c.world, ctl.as_mut()).unwrap();
        let s = summarize(&t, &c.goal, &c.summary).unwrap();
        assert!(s.min_separation > 0.5, "{v:?}: {s:?}");
        assert!(s.final_goal_error <= 0.1, "{v:?}: {s:?}");
        assert!(s.final_heading_error <= 10f64.to_radians(), "{v:?}: {s:?}");
        let settled = s.settling_time.expect("settled");
        assert!(settled <= c.settle_by, "{v:?}: {s:?}");
        // The robot went around the diver: it started at y = 2.5 and ends near −1.
        assert!(t.robot.last().unwrap()[1] < -0.8);
    }
}

#[test]
fn s4_improved_field_beats_the_plain_one_on_all_three_measures() {
    let s4 = closed_loop("s4_moving_diver.toml");
    assert_eq!(s4.controller_names(), ["plain", "improved"]);
    let (a, b) = s4.swim.unwrap();
    assert_eq!((a, b), (5.0, 35.0));
    let m = |name| {
        let mut ctl = s4.controller(Some(name)).unwrap();
        let t = run(&s4.world, ctl.as_mut()).unwrap();
        tracking_metrics(&t, &s4.goal, a, b, s4.return_band, s4.swim_window).unwrap()
    };
    let (plain, improved) = (m("plain"), m("improved"));
    assert!(
        improved.peak_error < plain.peak_error,
        "{plain:?} {improved:?}"
    );
    let never = f64::INFINITY;
    assert!(
        improved.return_time.unwrap_or(never) < plain.return_time.unwrap_or(never),
        "{plain:?} {improved:?}"
    );
    assert!(
        improved.return_time.unwrap() < b - a,
        "returns while the diver swims"
    );
    assert!(
        improved.swim_mean_error < plain.swim_mean_error,
        "{plain:?} {improved:?}"
    );
}

fn err(text: &str) -> String {
    crate::parse(Path::new("x.toml"), text)
        .unwrap_err()
        .to_string()
}

#[test]
fn bad_closed_loop_values_name_the_full_key() {
    let s3 = std::fs::read_to_string(data("s3_static_diver.toml")).unwrap();
    for (from, to, key) in [
        ("dt = 0.25", "dt = -0.25", "world.dt"),
        ("duration = 90.0", "duration = 90.1", "world.duration"),
        (
            "period = 1                  # every",
            "period = 0 #",
            "world.robot_sensor.period",
        ),
        (
            "std = [0.05, 0.05]",
            "std = [0.05, 0.0]",
            "divers[0].sensor.std[1]",
        ),
        (
            "eta = 100.0",
            "eta = -1.0",
            "controllers[0].potential_field.eta",
        ),
        (
            "gate_probability = 0.9999",
            "gate_probability = 1.5",
            "controllers[0].estimator.gate_probability",
        ),
        (
            "dropouts = []\n\n[[divers]]",
            "dropouts = [[2.0, 1.0]]\n\n[[divers]]",
            "world.robot_sensor.dropouts[0].end",
        ),
        (
            "position_jitter_std = [0.0, 0.0]",
            "goal = [1.0, 2.0]",
            "divers[0].position_jitter_std",
        ),
        (
            "reference_diver = 0\nzeta",
            "reference_diver = 3\nzeta",
            "controllers[0].potential_field.reference_diver",
        ),
        (
            "heading_tolerance_deg = 10.0",
            "heading_tolerance_deg = 0.0",
            "metrics.heading_tolerance_deg",
        ),
    ] {
        assert!(s3.contains(from), "{from}");
        let msg = err(&s3.replacen(from, to, 1));
        assert!(msg.contains(key), "{key}: {msg}");
        assert!(!msg.contains('\n'));
    }
    let msg = err(&s3.replacen("eta = 100.0", "eta = 100.0\nbogus = 1", 1));
    assert!(msg.contains("bogus"), "{msg}");
    let msg = err(&s3.replacen("[metrics]", "[nometrics]", 1));
    assert!(msg.contains("nometrics"), "{msg}");
}

#[test]
fn a_scripted_diver_must_start_at_its_scripts_velocity() {
    let s4 = std::fs::read_to_string(data("s4_moving_diver.toml")).unwrap();
    let bad = s4.replacen(
        "initial = [0.0, 0.0, 0.0, 0.0]",
        "initial = [0.0, 0.0, 0.3, 0.0]",
        1,
    );
    assert!(err(&bad).contains("divers[0].initial[2]"), "{}", err(&bad));
}
