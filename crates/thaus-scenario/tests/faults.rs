//! Fault injection on S5-CL (issue 7), through the scenario keys: each fault's keys are
//! validated naming the key and the value; under every fault the closed loop keeps
//! running, never panics and flags its fallbacks; dropouts leave the filters predicting;
//! outlier spikes are refused by the χ² gates; manoeuvres change the true diver only.
//!
//! Every variant is the shipped `s5_closed_loop.toml` with the fault's keys set in the
//! parsed TOML and the text parsed again, as `cargo xtask repro` builds them. Runs are
//! short (20 steps, 5 s), so the timed faults start at 1 s (dropouts: [1, 4) s) or 2 s.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use thaus_core::Gaussian;
use thaus_scenario::{ClosedLoop, parse};
use thaus_sim::{
    ControlOutput, ControlStatus, Controller, FallbackKind, Observation, PlanOutcome,
    PlannerRecord, RejectionCounter, SimError, Trajectory, episode_seed, run,
};
use toml::{Table, Value};

const STEPS: usize = 20;

fn file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/scenarios/s5_closed_loop.toml")
}

fn base() -> Table {
    std::fs::read_to_string(file()).unwrap().parse().unwrap()
}

/// The table at `path` (keys, and indices into arrays of tables).
fn table<'a>(t: &'a mut Table, path: &[&str]) -> &'a mut Table {
    let mut v: &mut Table = t;
    let mut i = 0;
    while i < path.len() {
        let mut x = v.get_mut(path[i]).unwrap_or_else(|| panic!("{path:?}"));
        if let Value::Array(a) = x {
            i += 1;
            x = &mut a[path[i].parse::<usize>().unwrap()];
        }
        v = x.as_table_mut().unwrap();
        i += 1;
    }
    v
}

fn text(edit: impl FnOnce(&mut Table)) -> String {
    let mut t = base();
    edit(&mut t);
    toml::to_string(&t).unwrap()
}

fn variant(edit: impl FnOnce(&mut Table)) -> ClosedLoop {
    let mut cl = parse(Path::new("s5cl.toml"), &text(edit))
        .unwrap()
        .closed_loop()
        .unwrap()
        .unwrap();
    cl.world.steps = STEPS;
    cl
}

fn err(edit: impl FnOnce(&mut Table)) -> String {
    parse(Path::new("s5cl.toml"), &text(edit))
        .unwrap_err()
        .to_string()
}

fn floats(v: &[f64]) -> Value {
    Value::Array(v.iter().map(|x| Value::Float(*x)).collect())
}

const ROBOT_SENSOR: &[&str] = &["world", "robot_sensor"];
const DIVER_SENSOR: &[&str] = &["divers", "0", "sensor"];

fn dropout(t: &mut Table, sensor: &[&str], start: f64, end: f64) {
    table(t, sensor).insert("dropouts".into(), Value::Array(vec![floats(&[start, end])]));
}

fn outliers(t: &mut Table, p: f64) {
    for s in [ROBOT_SENSOR, DIVER_SENSOR] {
        let s = table(t, s);
        s.insert("outlier_probability".into(), Value::Float(p));
        s.insert("outlier_sigma".into(), Value::Float(10.0));
    }
}

fn manoeuvre(t: &mut Table, kind: &str, at: f64) {
    let mut m = Table::new();
    m.insert("kind".into(), Value::String(kind.into()));
    m.insert("at".into(), Value::Float(at));
    if kind == "sprint" {
        m.insert("speed".into(), Value::Float(0.8));
    }
    table(t, &["divers", "0"]).insert("manoeuvre".into(), Value::Table(m));
}

fn budget_one(t: &mut Table) {
    for i in 0..3 {
        let c = table(t, &["controllers", &i.to_string()]);
        if let Some(Value::Table(rhc)) = c.get_mut("rhc") {
            rhc.insert("max_iterations".into(), Value::Integer(1));
        }
    }
}

/// 0.6 m from the diver's initial (2, −1.5): inside the 1 m combined disc.
const INSIDE: [f64; 6] = [2.0, -2.1, 0.0, 0.0, 0.0, 0.0];

fn start_inside(t: &mut Table) {
    table(t, &["world"]).insert("initial_robot".into(), floats(&INSIDE));
}

/// Every fault of issue 7, timed for a 20-step run.
fn faults() -> Vec<(&'static str, ClosedLoop)> {
    vec![
        ("none", variant(|_| {})),
        (
            "robot dropout",
            variant(|t| dropout(t, ROBOT_SENSOR, 1.0, 4.0)),
        ),
        (
            "diver dropout",
            variant(|t| dropout(t, DIVER_SENSOR, 1.0, 4.0)),
        ),
        ("outliers", variant(|t| outliers(t, 0.01))),
        ("stop", variant(|t| manoeuvre(t, "stop", 2.0))),
        ("turn_right", variant(|t| manoeuvre(t, "turn_right", 2.0))),
        ("turn_left", variant(|t| manoeuvre(t, "turn_left", 2.0))),
        ("sprint", variant(|t| manoeuvre(t, "sprint", 2.0))),
        ("budget 1", variant(budget_one)),
        ("start inside", variant(start_inside)),
    ]
}

/// The fallback flags of a planning controller's log agree with its outcomes: every
/// infeasible or failed step names its fallback, and a step is flagged
/// [`ControlStatus::Fallback`] exactly when it applied one.
fn assert_flagged(what: &str, t: &Trajectory) {
    for (k, (s, p)) in t.status.iter().zip(&t.planner).enumerate() {
        let Some(p) = p else {
            assert_eq!(*s, ControlStatus::NoEstimate, "{what}: row {k}");
            continue;
        };
        if matches!(p.outcome, PlanOutcome::Infeasible | PlanOutcome::Failed) {
            assert!(p.fallback.is_some(), "{what}: row {k}: {p:?}");
        }
        if p.outcome == PlanOutcome::Failed {
            assert_eq!(p.fallback, Some(FallbackKind::Brake), "{what}: row {k}");
        }
        assert_eq!(
            *s == ControlStatus::Fallback,
            p.fallback.is_some(),
            "{what}: row {k}: {s:?} {p:?}"
        );
    }
}

#[test]
fn every_fault_keeps_the_loop_running_and_flags_its_fallbacks() {
    let mut fallbacks = 0;
    for (fault, cl) in faults() {
        for name in ["potential_field", "pclrhc"] {
            let what = format!("{fault} / {name}");
            let mut c = cl.controller(Some(name)).unwrap();
            let t = run(&cl.world, c.as_mut()).unwrap_or_else(|e| panic!("{what}: {e}"));
            assert_eq!(t.times.len(), STEPS + 1, "{what}");
            assert!(t.commands.iter().flatten().all(|v| v.is_finite()), "{what}");
            if name == "potential_field" {
                // No planner: nothing to fall back from, nothing flagged.
                assert!(t.planner.iter().all(Option::is_none), "{what}");
                assert!(
                    t.status.iter().all(|s| *s == ControlStatus::Nominal),
                    "{what}"
                );
            } else {
                // Both sensors measure at row 0, so the planner runs at every row.
                assert!(t.planner.iter().all(Option::is_some), "{what}");
                assert_flagged(&what, &t);
                fallbacks += t
                    .status
                    .iter()
                    .filter(|s| **s == ControlStatus::Fallback)
                    .count();
            }
        }
    }
    // The check above must have met flagged steps to mean anything.
    assert!(fallbacks > 0);
}

#[test]
fn a_start_inside_the_disc_is_flagged_at_step_0() {
    let cl = variant(start_inside);
    let d0 = cl.world.divers[0].initial;
    let r0 = cl.world.initial_robot;
    let sep = ((r0[0] - d0[0]).powi(2) + (r0[1] - d0[1]).powi(2)).sqrt();
    assert!(sep < cl.collision_radius(), "{sep}");
    for name in ["pclrhc", "olrhc"] {
        let mut c = cl.controller(Some(name)).unwrap();
        let t = run(&cl.world, c.as_mut()).unwrap();
        let p: PlannerRecord = t.planner[0].unwrap();
        // No plan can leave a disc 0.4 m deep within one 0.25 s stage: the chance
        // constraints cannot all hold, and the step says so at once (the planner today
        // reports it infeasible; a planner error would be flagged `failed`).
        assert!(
            matches!(p.outcome, PlanOutcome::Infeasible | PlanOutcome::Failed),
            "{name}: {p:?}"
        );
        assert!(p.fallback.is_some(), "{name}: {p:?}");
        assert_eq!(t.status[0], ControlStatus::Fallback, "{name}");
        if p.outcome == PlanOutcome::Infeasible {
            assert!(p.max_violation > 0.0, "{name}: {p:?}");
        }
        assert_flagged(name, &t);
    }
}

#[test]
fn a_budget_of_one_iteration_is_kept_by_either_key() {
    let via_planning = variant(|t| {
        table(t, &["planning", "solver"]).insert("max_iterations".into(), Value::Integer(1));
    });
    for (how, cl) in [
        ("controllers.rhc", variant(budget_one)),
        ("planning.solver", via_planning),
    ] {
        let mut c = cl.controller(Some("pclrhc")).unwrap();
        let t = run(&cl.world, c.as_mut()).unwrap();
        let records: Vec<PlannerRecord> = t.planner.iter().flatten().copied().collect();
        assert_eq!(records.len(), STEPS + 1, "{how}");
        assert!(records.iter().all(|p| p.iterations <= 1), "{how}");
        // One iteration: the best feasible plan so far is applied, flagged as out of
        // budget (converging in it would need an optimal warm start).
        assert!(
            records
                .iter()
                .any(|p| p.outcome == PlanOutcome::BudgetExceeded),
            "{how}"
        );
    }
    // The unmodified file's planner iterates beyond one and ends within its budget of
    // 30 (its steps are `Converged` when certified, else stopped `NotStationary`).
    let cl = variant(|_| {});
    let t = run(&cl.world, cl.controller(Some("pclrhc")).unwrap().as_mut()).unwrap();
    let records: Vec<PlannerRecord> = t.planner.iter().flatten().copied().collect();
    assert!(records.iter().any(|p| p.iterations > 1));
    assert!(records.iter().all(|p| p.iterations < 30), "{records:?}");
}

/// Position variance (x, y) of a belief.
fn pos_var<const N: usize>(b: &Gaussian<N>) -> f64 {
    b.cov[(0, 0)] + b.cov[(1, 1)]
}

#[test]
fn dropouts_leave_the_filters_predicting_only_and_the_planner_planning() {
    // Rows 4..16 (t = 1.0 … 3.75 s) have no measurement of the sensor in dropout.
    let (first, after) = (4, 16);
    for (which, cl) in [
        ("robot", variant(|t| dropout(t, ROBOT_SENSOR, 1.0, 4.0))),
        ("diver", variant(|t| dropout(t, DIVER_SENSOR, 1.0, 4.0))),
    ] {
        let mut c = cl.controller(Some("pclrhc")).unwrap();
        let t = run(&cl.world, c.as_mut()).unwrap();
        let var: Vec<f64> = (0..=STEPS)
            .map(|k| match which {
                "robot" => pos_var(&t.robot_beliefs[k].unwrap()),
                _ => pos_var(&t.diver_beliefs[0][k].unwrap()),
            })
            .collect();
        let other: Vec<f64> = (0..=STEPS)
            .map(|k| match which {
                "robot" => pos_var(&t.diver_beliefs[0][k].unwrap()),
                _ => pos_var(&t.robot_beliefs[k].unwrap()),
            })
            .collect();
        // Prediction only: the uncertainty grows at every row of the dropout …
        for k in first..after {
            assert!(var[k] > var[k - 1], "{which}: row {k}: {var:?}");
        }
        // … and the first measurement after it shrinks it again.
        assert!(var[after] < var[after - 1], "{which}: {var:?}");
        // The other sensor still measures: its belief does not grow like that.
        assert!(
            other[after - 1] < 2.0 * other[first - 1],
            "{which}: {other:?}"
        );
        // The planner keeps planning on the predicted beliefs.
        assert!(t.planner.iter().all(Option::is_some), "{which}");
        assert_flagged(which, &t);
    }
}

/// A controller run next to a [`RejectionCounter`] of itself, recording per row how
/// many measurements its gates refused.
struct PerRow {
    inner: RejectionCounter,
    rows: Vec<usize>,
}

impl Controller for PerRow {
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn reset(&mut self) {
        self.inner.reset();
        self.rows.clear();
    }
    fn control(&mut self, obs: &Observation<'_>) -> Result<ControlOutput, SimError> {
        let before = self.inner.rejected();
        let out = self.inner.control(obs);
        self.rows.push(self.inner.rejected() - before);
        out
    }
}

#[test]
fn outlier_spikes_are_refused_by_the_gates() {
    // A higher rate than the report's 1 % so that a short test meets enough spikes.
    let mut cl = variant(|t| outliers(t, 0.05));
    let mut clean = variant(|_| {});
    cl.world.steps = 60;
    clean.world.steps = 60;
    let name = Some("potential_field");
    let total = Arc::new(AtomicU64::new(0));
    let (mut spikes, mut refused, mut measurements, mut baseline) = (0, 0, 0, 0);
    for k in 0..10 {
        let seed = episode_seed(11, k);
        cl.world.seed = seed;
        clean.world.seed = seed;
        let mut c = PerRow {
            inner: RejectionCounter::new(
                cl.controller(name).unwrap(),
                cl.belief_tracker(name).unwrap(),
                total.clone(),
            ),
            rows: vec![],
        };
        let t = run(&cl.world, &mut c).unwrap();
        for (j, r) in c.rows.iter().enumerate() {
            let spiked = usize::from(t.robot_outliers[j]) + usize::from(t.diver_outliers[0][j]);
            spikes += spiked;
            refused += (*r).min(spiked);
        }
        measurements += 2 * t.times.len();
        let mut quiet = RejectionCounter::new(
            clean.controller(name).unwrap(),
            clean.belief_tracker(name).unwrap(),
            Arc::default(),
        );
        run(&clean.world, &mut quiet).unwrap();
        baseline += quiet.rejected();
    }
    // The shared counter saw every run's rejections.
    assert!(total.load(Ordering::Relaxed) as usize >= refused);
    // Binomial(1220, 0.05): mean 61, sd 7.6.
    let expected = 0.05 * measurements as f64;
    assert!((spikes as f64 - expected).abs() < 4.0 * 7.6, "{spikes}");
    // A spike alone has NIS = 100 under V. Both filters' innovation covariances S stay
    // within about 3 V here (W ≈ V per step), so a spike's NIS is about 33 or more
    // against gates at 18.4 (χ²₂) and 21.1 (χ²₃) for p = 0.9999; only the measurement's
    // own noise pointing against the spike can pull one back in.
    assert!(
        refused as f64 >= 0.8 * spikes as f64,
        "{refused} of {spikes}"
    );
    // Without outliers the gates (p = 0.9999) refuse next to nothing.
    assert!(baseline <= 2, "{baseline}");
}

#[test]
fn manoeuvres_change_the_true_diver_at_their_time() {
    // Noise off: the diver swims at exactly (0.25, 0) until t = 2 s (row 8).
    for (kind, v) in [
        ("stop", [0.0, 0.0]),
        ("turn_right", [0.0, 0.25]),
        ("turn_left", [0.0, -0.25]),
        ("sprint", [0.8, 0.0]),
    ] {
        let mut cl = variant(|t| manoeuvre(t, kind, 2.0));
        cl.world.noise = false;
        let t = run(
            &cl.world,
            cl.controller(Some("potential_field")).unwrap().as_mut(),
        )
        .unwrap();
        let d = &t.divers[0];
        for (k, s) in d.iter().enumerate() {
            let expect = if k < 8 { [0.25, 0.0] } else { v };
            assert_eq!([s.state[2], s.state[3]], expect, "{kind}: row {k}");
        }
        let p8 = d[8].state.xy();
        assert_eq!(p8, nalgebra::Vector2::new(2.0 + 0.25 * 2.0, -1.5), "{kind}");
        let end = d[STEPS].state.xy();
        let moved = (end - p8) / ((STEPS - 8) as f64 * 0.25);
        thaus_core::testing::assert_close(v[0], moved.x, 1e-9, 1e-12);
        thaus_core::testing::assert_close(v[1], moved.y, 1e-9, 1e-12);
        // The robot's diver filter still believes in constant velocity: its estimate
        // lags the change.
        let b = t.diver_beliefs[0][8].unwrap().mean;
        assert!(
            (b[2] - v[0]).abs() + (b[3] - v[1]).abs() > 0.1,
            "{kind}: {b:?}"
        );
    }
}

/// A change to the parsed S5-CL file.
type Edit<'a> = Box<dyn FnOnce(&mut Table) + 'a>;

#[test]
fn bad_fault_keys_name_the_key_and_the_value() {
    let set = |path: &'static [&'static str], key: &'static str, v: Value| {
        move |t: &mut Table| {
            table(t, path).insert(key.into(), v);
        }
    };
    let m = |fields: &[(&str, Value)]| {
        let mut m = Table::new();
        for (k, v) in fields {
            m.insert((*k).into(), v.clone());
        }
        set(&["divers", "0"], "manoeuvre", Value::Table(m))
    };
    let s = |x: &str| Value::String(x.into());
    let f = Value::Float;
    let cases: Vec<(Edit<'_>, &str, &str)> = vec![
        (
            Box::new(|t| {
                outliers(t, 0.01);
                table(t, ROBOT_SENSOR).insert("outlier_probability".into(), f(1.5));
            }),
            "world.robot_sensor.outlier_probability",
            "1.5",
        ),
        (
            Box::new(|t| {
                outliers(t, 0.01);
                table(t, DIVER_SENSOR).insert("outlier_sigma".into(), f(-10.0));
            }),
            "divers[0].sensor.outlier_sigma",
            "-10",
        ),
        (
            Box::new(|t| {
                outliers(t, 0.01);
                table(t, DIVER_SENSOR).insert("outlier_sigma".into(), f(f64::NAN));
            }),
            "divers[0].sensor.outlier_sigma",
            "NaN",
        ),
        (
            Box::new(set(ROBOT_SENSOR, "outlier_probability", f(0.01))),
            "world.robot_sensor.outlier_sigma",
            "missing",
        ),
        (
            Box::new(set(DIVER_SENSOR, "outlier_sigma", f(10.0))),
            "divers[0].sensor.outlier_probability",
            "missing",
        ),
        (
            Box::new(m(&[("kind", s("sprint")), ("at", f(5.0))])),
            "divers[0].manoeuvre.speed",
            "missing",
        ),
        (
            Box::new(m(&[("kind", s("stop")), ("at", f(5.0)), ("speed", f(0.8))])),
            "divers[0].manoeuvre.speed",
            "given",
        ),
        (
            Box::new(m(&[
                ("kind", s("sprint")),
                ("at", f(5.0)),
                ("speed", f(0.0)),
            ])),
            "divers[0].manoeuvre.speed",
            "0",
        ),
        (
            Box::new(m(&[("kind", s("stop")), ("at", f(-1.0))])),
            "divers[0].manoeuvre.at",
            "-1",
        ),
        (
            Box::new(m(&[("kind", s("stop")), ("at", f(15.5))])),
            "divers[0].manoeuvre.at",
            "15.5",
        ),
        (
            Box::new(m(&[("kind", s("jump")), ("at", f(5.0))])),
            "jump",
            "unknown variant",
        ),
        (
            Box::new(m(&[("kind", s("stop")), ("at", f(5.0)), ("bogus", f(1.0))])),
            "bogus",
            "unknown field",
        ),
        (Box::new(m(&[("kind", s("stop"))])), "`at`", "missing field"),
        (
            Box::new(set(
                &["world"],
                "initial_robot",
                floats(&[f64::INFINITY, 0.0, 0.0, 0.0, 0.0, 0.0]),
            )),
            "world.initial_robot[0]",
            "inf",
        ),
        (
            Box::new(set(
                &["controllers", "2", "rhc"],
                "max_iterations",
                Value::Integer(0),
            )),
            "controllers[2].rhc.max_iterations",
            "0",
        ),
    ];
    for (edit, key, value) in cases {
        let msg = err(edit);
        assert!(msg.contains("s5cl.toml"), "{msg}");
        assert!(msg.contains(key), "{key}: {msg}");
        assert!(msg.contains(value), "{key} = {value}: {msg}");
        assert!(!msg.contains('\n'), "{msg}");
    }
    // A manoeuvre belongs to a constant-velocity diver only.
    let s3 = std::fs::read_to_string(file().with_file_name("s3_static_diver.toml")).unwrap();
    let bad = s3.replacen(
        "[divers.sensor]",
        "[divers.manoeuvre]\nkind = \"stop\"\nat = 1.0\n\n[divers.sensor]",
        1,
    );
    assert_ne!(bad, s3);
    let msg = parse(Path::new("s3.toml"), &bad).unwrap_err().to_string();
    assert!(msg.contains("divers[0].manoeuvre"), "{msg}");
    assert!(msg.contains("stationary"), "{msg}");
}

/// Regression: after a 3 s pose dropout the robot EKF's heading and velocity covariance
/// had grown by orders of magnitude (the coupled model's yaw is unstable while the robot
/// moves sideways), the returning pose measurements drove the velocity estimate to
/// hundreds of m/s and the belief to NaN, and the potential field stopped with an error
/// ("robot.x = NaN"; 2 of 20 episodes of the report's fault row). The `BeliefTracker` now
/// restarts a robot belief whose heading standard deviation exceeds `MAX_HEADING_STD` at
/// the returning pose.
#[test]
fn regression_ekf_survives_a_3_s_pose_dropout() {
    let mut cl = variant(|t| dropout(t, ROBOT_SENSOR, 5.0, 8.0));
    cl.world.steps = 60;
    cl.world.seed = episode_seed(7, 2);
    let t = run(
        &cl.world,
        cl.controller(Some("potential_field")).unwrap().as_mut(),
    );
    let t = t.unwrap();
    assert!(
        t.robot_beliefs
            .iter()
            .flatten()
            .all(|b| b.mean.iter().all(|v| v.is_finite()))
    );
}
