//! Bad input on the command line (issue 7, "Bad input"): every problem of the issue's
//! list, in every kind of scenario file shipped, given to every command that reads the
//! file — `thaus scenario check`, `thaus run`, `thaus campaign` (closed-loop files) and
//! `thaus plan` (files with `[planning]`) — gets one line naming the file, the key and the
//! value, exit status 2, and leaves `--out` as it was: not created when missing, and
//! unchanged (nothing added, nothing removed) when it exists. Bad arguments likewise.

mod common;

use std::path::Path;

use common::{clean_failure, scenario, scratch, snapshot, thaus};

/// A problem: in `file`, `from` (which occurs once) becomes `to`; the message must
/// contain `key` and `value`.
struct Case {
    file: &'static str,
    from: &'static str,
    to: &'static str,
    key: &'static str,
    value: &'static str,
}

const fn case(
    file: &'static str,
    from: &'static str,
    to: &'static str,
    key: &'static str,
    value: &'static str,
) -> Case {
    Case {
        file,
        from,
        to,
        key,
        value,
    }
}

const S1: &str = "s1_identification.toml";
const S2: &str = "s2_station_keeping.toml";
const S3: &str = "s3_static_diver.toml";
const S4: &str = "s4_moving_diver.toml";
const S5: &str = "s5_rendezvous.toml";
const S5CL: &str = "s5_closed_loop.toml";
const S5SW: &str = "s5_closed_loop_swimmer.toml";

/// The commands that read `file`, with `out` as their output directory where they have one.
fn commands(file: &Path, text: &str, out: &Path) -> Vec<Vec<String>> {
    let f = file.display().to_string();
    let o = out.display().to_string();
    let mut v = vec![vec!["scenario".into(), "check".into(), f.clone()]];
    if text.contains("\n[world]") {
        v.push(vec!["run".into(), f.clone(), "--out".into(), o.clone()]);
        v.push(
            ["campaign", &f, "--runs", "2", "--seed", "1", "--out", &o]
                .map(String::from)
                .to_vec(),
        );
    }
    if text.contains("\n[planning]") {
        v.push(vec!["plan".into(), f]);
    }
    v
}

/// Runs every command on every case, twice where there is an output directory (missing,
/// then existing with a file in it), and returns every broken promise.
fn check(test: &str, cases: &[Case]) {
    let dir = scratch("bad-input", test);
    let mut problems = Vec::new();
    for (i, c) in cases.iter().enumerate() {
        let text = std::fs::read_to_string(scenario(c.file)).unwrap();
        assert_eq!(text.matches(c.from).count(), 1, "{}: {:?}", c.file, c.from);
        let bad = text.replacen(c.from, c.to, 1);
        let file = dir.join(format!("case{i:02}-{}", c.file));
        std::fs::write(&file, &bad).unwrap();
        let file_name = file.display().to_string();
        let missing = dir.join(format!("out{i:02}"));
        let existing = dir.join(format!("kept{i:02}"));
        std::fs::create_dir_all(&existing).unwrap();
        std::fs::write(existing.join("notes.txt"), "written before the run\n").unwrap();
        for out in [&missing, &existing] {
            for args in commands(&file, &text, out) {
                if out == &existing && !args.iter().any(|a| a == "--out") {
                    continue;
                }
                let before = snapshot(&dir);
                let o = thaus().args(&args).output().unwrap();
                let what = format!("case {i} ({} {:?}), thaus {}", c.file, c.to, args.join(" "));
                for p in clean_failure(&o, &[&file_name, c.key, c.value]) {
                    problems.push(format!("{what}: {p}"));
                }
                if snapshot(&dir) != before {
                    problems.push(format!("{what}: wrote into {}", dir.display()));
                }
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `[vehicle]` and `[vehicle.model]` (issue 17): an impossible hull, a key missing from a
/// hull without a preset, an unknown key or preset, each in a closed-loop, a planning and
/// an identification file, named with its value, exit 2.
#[test]
fn bad_hulls_name_the_key_and_the_value() {
    check(
        "vehicle",
        &[
            case(
                S5CL,
                "\n[world]\n",
                "\n[vehicle]\npreset = \"vlbv300\"\nx_u = 2.0\n\n[world]\n",
                "vehicle.x_u = 2",
                "oppose motion",
            ),
            case(
                S5,
                "\n[planning]\n",
                "\n[vehicle]\npreset = \"vlbv300\"\nx_udot = 25.0\n\n[planning]\n",
                "vehicle.x_udot = 25",
                "effective mass",
            ),
            case(
                S5CL,
                "\n[world]\n",
                "\n[vehicle]\npreset = \"vlbv300\"\n[vehicle.model]\nn_r = 0.5\n\n[world]\n",
                "vehicle.model.n_r = 0.5",
                "oppose motion",
            ),
            case(
                S1,
                "\n[identification]\n",
                "\n[vehicle]\nm = 20.9\n\n[identification]\n",
                "vehicle.iz",
                "missing",
            ),
            case(
                S5CL,
                "\n[world]\n",
                "\n[vehicle]\nmass = 20.9\n\n[world]\n",
                "mass",
                "unknown field",
            ),
            case(
                S5,
                "\n[planning]\n",
                "\n[vehicle]\npreset = \"rov\"\n\n[planning]\n",
                "preset",
                "rov",
            ),
        ],
    );
}

/// `[current]` and the estimator's `current*` keys (issue 17): each bad value named with
/// its key, in a closed-loop and a planning file, exit 2.
#[test]
fn bad_currents_name_the_key_and_the_value() {
    let cl = |to: &'static str, key: &'static str, value: &'static str| {
        case(S5CL, "\n[world]\n", to, key, value)
    };
    check(
        "current",
        &[
            cl(
                "\n[current]\nvelocity = [nan, 0.0]\n\n[world]\n",
                "current.velocity[0]",
                "NaN",
            ),
            cl(
                "\n[current]\nvelocity = [0.0, 12.0]\n\n[world]\n",
                "current.velocity = 12",
                "5 m/s",
            ),
            cl(
                "\n[current]\nvelocity = [0.2, 0.0]\nwalk_std = -0.1\n\n[world]\n",
                "current.walk_std = -0.1",
                ">= 0",
            ),
            cl(
                "\n[current]\nvelocity = [0.2]\n\n[world]\n",
                "velocity",
                "2",
            ),
            cl(
                "\n[current]\nspeed = 0.2\n\n[world]\n",
                "speed",
                "unknown field",
            ),
            case(
                S5,
                "\n[planning]\n",
                "\n[current]\nvelocity = [inf, 0.0]\n\n[planning]\n",
                "current.velocity[0]",
                "inf",
            ),
            case(
                S5CL,
                "gate_probability = 0.9999\n\n# The improved field",
                "gate_probability = 0.9999\ncurrent = \"guessed\"\n\n# The improved field",
                "current",
                "guessed",
            ),
            case(
                S5CL,
                "gate_probability = 0.9999\n\n# The improved field",
                "gate_probability = 0.9999\ncurrent_walk_std = 0.01\n\n# The improved field",
                "controllers[0].estimator.current_walk_std = 0.01",
                "estimated",
            ),
            case(
                S5CL,
                "gate_probability = 0.9999\n\n# The improved field",
                "gate_probability = 0.9999\ncurrent = \"estimated\"\ncurrent_walk_std = -1.0\n\n# The improved field",
                "controllers[0].estimator.current_walk_std = -1",
                ">= 0",
            ),
            case(
                S5CL,
                "gate_probability = 0.9999\n\n# The improved field",
                "gate_probability = 0.9999\ncurrent = \"estimated\"\ncurrent_prior_std = 0.0\n\n# The improved field",
                "controllers[0].estimator.current_prior_std = 0",
                "> 0",
            ),
        ],
    );
}

/// `[[world.obstacles]]`, `[world] walls` and a `kind = "swimmer"` diver (issue 17): each
/// bad key named with its value, exit 2, nothing written.
#[test]
fn bad_structures_walls_and_swimmers_name_the_key_and_the_value() {
    let structure = |to: &'static str, key: &'static str, value: &'static str| {
        case(S5CL, "\n[[divers]]\n", to, key, value)
    };
    check(
        "site",
        &[
            structure(
                "\n[[world.obstacles]]\nkind = \"circle\"\ncentre = [2.0, 1.0]\nradius = -0.4\n\n[[divers]]\n",
                "world.obstacles[0].radius = -0.4",
                "> 0",
            ),
            structure(
                "\n[[world.obstacles]]\nkind = \"circle\"\ncentre = [2.0, nan]\nradius = 0.4\n\n[[divers]]\n",
                "world.obstacles[0].centre[1]",
                "NaN",
            ),
            structure(
                "\n[[world.obstacles]]\nkind = \"circle\"\ncentre = [2.0, 1.0]\n\n[[divers]]\n",
                "world.obstacles[0].radius",
                "circle",
            ),
            structure(
                "\n[[world.obstacles]]\nkind = \"polygon\"\nvertices = [[0.0, 0.0], [2.0, 0.0], [1.0, 0.2], [2.0, 2.0]]\n\n[[divers]]\n",
                "world.obstacles[0].vertices",
                "convex",
            ),
            structure(
                "\n[[world.obstacles]]\nkind = \"square\"\n\n[[divers]]\n",
                "square",
                "circle",
            ),
            structure(
                "\n[[world.obstacles]]\nkind = \"circle\"\ncenter = [2.0, 1.0]\nradius = 0.4\n\n[[divers]]\n",
                "center",
                "unknown field",
            ),
            case(
                S5SW,
                "below).\nwalls = { x_min = -2.0, x_max = 8.0,",
                "below).\nwalls = { x_min = -2.0, x_max = -8.0,",
                "world.walls.x_max = -8",
                "world.walls.x_min",
            ),
            case(
                S5SW,
                "below).\nwalls = { x_min = -2.0,",
                "below).\nwalls = { x_low = -2.0,",
                "x_low",
                "unknown field",
            ),
            case(
                S5SW,
                "cruise_speed = 0.25 ",
                "cruise_speed = 2.0 ",
                "divers[0].cruise_speed = 2",
                "max_speed",
            ),
            case(
                S5SW,
                "turn_distance = 2.0 ",
                "turn_distance = -2.0 ",
                "divers[0].turn_distance = -2",
                "> 0",
            ),
            case(
                S5SW,
                "initial = [2.0, -1.5, 0.25, 0.0]",
                "initial = [7.8, -1.5, 0.25, 0.0]",
                "divers[0].initial = [7.8, -1.5]",
                "clearance",
            ),
            case(
                S5SW,
                "kind = \"swimmer\"",
                "kind = \"cv\"\nprocess_std = [0.1, 0.1]",
                "divers[0].cruise_speed",
                "cv",
            ),
        ],
    );
}

#[test]
fn unknown_keys_wrong_types_and_missing_fields() {
    check(
        "schema",
        &[
            // Unknown keys, in each kind of section.
            case(
                S1,
                "[identification.surge]\n",
                "[identification.surge]\nk_jj = 1.0\n",
                "k_jj",
                "unknown field",
            ),
            case(
                S2,
                "[station_keeping]\n",
                "[station_keeping]\ndtt = 0.01\n",
                "dtt",
                "unknown field",
            ),
            case(
                S3,
                "[world.robot_sensor]\n",
                "[world.robot_sensor]\nrate = 4\n",
                "rate",
                "unknown field",
            ),
            case(
                S3,
                "name = \"S3\"",
                "name = \"S3\"\nversion = 2",
                "version",
                "unknown field",
            ),
            case(
                S4,
                "[metrics]\n",
                "[metrics]\nfinal_windows = 1.0\n",
                "final_windows",
                "unknown field",
            ),
            case(
                S5CL,
                "mode = \"ol\"\n",
                "mode = \"ol\"\nhorizon = 5\n",
                "horizon",
                "unknown field",
            ),
            case(
                S5,
                "[planning.solver]\n",
                "[planning.solver]\nmax_iter = 3\n",
                "max_iter",
                "unknown field",
            ),
            case(
                S5,
                "[planning.solver]\n",
                "[planning.solver]\nkkt_tolerance = -1\n",
                "planning.solver.kkt_tolerance",
                "= -1",
            ),
            case(
                S5,
                "[planning.solver]\n",
                "[planning.solver]\nconstraint_sensitivity = 1\n",
                "constraint_sensitivity",
                "integer `1`",
            ),
            case(
                S5,
                "[planning.solver]\n",
                "[planning.solver]\nmulti_start = 1\n",
                "multi_start",
                "integer `1`",
            ),
            case(
                S5,
                "[planning.cost]\n",
                "[planning.cost]\nq_heading = -2.0\n",
                "planning.cost.q_heading",
                "= -2",
            ),
            case(
                S5,
                "[planning.goal]\n",
                "[planning.goal]\nheading_speed_threshold = nan\n",
                "planning.goal.heading_speed_threshold",
                "NaN",
            ),
            // Wrong types.
            case(
                S1,
                "seed = 20110509",
                "seed = \"20110509\"",
                "seed",
                "string",
            ),
            case(
                S2,
                "anti_windup = \"clamping\"",
                "anti_windup = \"clamp\"",
                "anti_windup",
                "clamp",
            ),
            case(S3, "noise = true", "noise = 1", "noise", "integer `1`"),
            case(
                S4,
                "kind = \"scripted\"",
                "kind = \"swimming\"",
                "kind",
                "swimming",
            ),
            case(S5, "horizon = 20 ", "horizon = 20.5 ", "horizon", "20.5"),
            case(S5CL, "seed = 5\n", "seed = -5\n", "seed", "-5"),
            case(
                S5CL,
                "tau_max = [30.0, 30.0, 3.0]\nsubsteps",
                "tau_max = [30.0, 30.0]\nsubsteps",
                "tau_max",
                "length 2",
            ),
            // Missing fields.
            case(S1, "k_ej = 1500.0", "", "k_ej", "missing field"),
            case(
                S2,
                "u_max = 1000.0             # joystick units",
                "",
                "u_max",
                "missing field",
            ),
            case(
                S3,
                "heading = 0.0\nposition_jitter_std",
                "position_jitter_std",
                "heading",
                "missing field",
            ),
            case(S5, "dt = 0.25 ", "", "dt", "missing field"),
            case(
                S5CL,
                "final_window = 5.0 ",
                "",
                "final_window",
                "missing field",
            ),
        ],
    );
}

#[test]
fn non_finite_numbers_and_bad_covariances() {
    check(
        "numbers",
        &[
            // NaN and ±∞ are TOML floats.
            case(
                S1,
                "k_ej = 885.0",
                "k_ej = -inf",
                "identification.surge.k_ej",
                "-inf",
            ),
            case(
                S2,
                "kp = 885.0",
                "kp = nan",
                "station_keeping.surge.kp",
                "NaN",
            ),
            case(
                S3,
                "eta = 100.0",
                "eta = nan",
                "controllers[0].potential_field.eta",
                "NaN",
            ),
            case(
                S4,
                "initial = [0.0, 0.0, 0.0, 0.0]",
                "initial = [nan, 0.0, 0.0, 0.0]",
                "divers[0].initial[0]",
                "NaN",
            ),
            case(S5, "beta = 0.99 ", "beta = inf ", "planning.beta", "inf"),
            case(
                S5CL,
                "initial_robot = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
                "initial_robot = [inf, 0.0, 0.0, 0.0, 0.0, 0.0]",
                "world.initial_robot[0]",
                "inf",
            ),
            case(
                S5CL,
                "mean = [2.0, -1.5, 0.25, 0.0]",
                "mean = [2.0, nan, 0.25, 0.0]",
                "planning.divers[0].mean",
                "NaN",
            ),
            // Covariances: indefinite, asymmetric, the wrong size, a negative or overflowing
            // standard deviation.
            case(
                S5,
                "std = [0.1, 0.1, 0.05, 0.05, 0.05, 0.01]",
                "cov = [1, 2, 0, 0, 0, 0,  2, 1, 0, 0, 0, 0,  0, 0, 1, 0, 0, 0,  0, 0, 0, 1, 0, 0,  0, 0, 0, 0, 1, 0,  0, 0, 0, 0, 0, 1]",
                "planning.robot.cov",
                "smallest eigenvalue -1e0",
            ),
            case(
                S5CL,
                "std = [0.1, 0.1, 0.05, 0.05]",
                "cov = [1, 0.5, 0, 0,  0, 1, 0, 0,  0, 0, 1, 0,  0, 0, 0, 1]",
                "planning.divers[0].cov",
                "not symmetric",
            ),
            case(
                S5,
                "std = [0.1, 0.1, 0.05, 0.05]",
                "cov = [1, 0, 0, 1]",
                "planning.divers[0].cov",
                "4 numbers",
            ),
            case(
                S3,
                "std = [0.05, 0.05]",
                "std = [0.05, -0.05]",
                "divers[0].sensor.std[1]",
                "-0.05",
            ),
            case(
                S4,
                "std = [0.01, 0.01, 0.01]",
                "std = [0.01, 0.01, 1e300]",
                "world.robot_sensor.std[2]",
                "must be in [1e-9, 1e9]",
            ),
            case(
                S5,
                "measurement_std = [0.2, 0.2, 0.05]",
                "measurement_std = [0.2, 1e-320, 0.05]",
                "planning.robot.measurement_std[1]",
                "must be in [1e-9, 1e9]",
            ),
        ],
    );
}

#[test]
fn steps_horizons_and_sizes() {
    check(
        "sizes",
        &[
            // dt ≤ 0, or absurdly long.
            case(S2, "dt = 0.01 ", "dt = 0.0 ", "station_keeping.dt", "= 0:"),
            case(S3, "dt = 0.25", "dt = 0.0", "world.dt", "= 0:"),
            case(S4, "dt = 0.25", "dt = 3600.0", "world.dt", "3600"),
            case(S5, "dt = 0.25 ", "dt = -0.25 ", "planning.dt", "-0.25"),
            case(
                S5CL,
                "dt = 0.25\nduration",
                "dt = -1.0\nduration",
                "world.dt",
                "-1",
            ),
            case(
                S5CL,
                "dt = 0.25\nhorizon",
                "dt = 0.5\nhorizon",
                "planning.dt",
                "0.5",
            ),
            case(
                S1,
                "velocity_sample_rate = 100.0",
                "velocity_sample_rate = 0.0",
                "identification.velocity_sample_rate",
                "= 0:",
            ),
            // A horizon of 0, above the documented maximum, or beyond any integer.
            case(
                S5,
                "horizon = 20 ",
                "horizon = 0 ",
                "planning.horizon",
                "= 0:",
            ),
            case(
                S5CL,
                "horizon = 20\n",
                "horizon = 2001\n",
                "planning.horizon",
                "2001",
            ),
            case(
                S5,
                "horizon = 20 ",
                "horizon = 99999999999999999999 ",
                "horizon",
                "99999999999999999999",
            ),
            // Runs and models too large to hold or to step.
            case(
                S3,
                "duration = 90.0",
                "duration = 1e9",
                "world.duration",
                "1e9",
            ),
            case(
                S5CL,
                "substeps = 1\nnoise",
                "substeps = 100000\nnoise",
                "world.substeps",
                "100000",
            ),
            case(
                S5,
                "substeps = 1",
                "substeps = 100000",
                "planning.robot.substeps",
                "100000",
            ),
            // Radii ≤ 0, or kilometres.
            case(
                S5,
                "robot_radius = 0.5",
                "robot_radius = 0.0",
                "planning.robot_radius",
                "= 0:",
            ),
            case(
                S5CL,
                "diver_radius = 0.5",
                "diver_radius = -0.5",
                "planning.diver_radius",
                "-0.5",
            ),
            case(
                S5,
                "diver_radius = 0.5",
                "diver_radius = 1000.0",
                "planning.diver_radius",
                "1000",
            ),
            case(
                S3,
                "q_star = 0.8",
                "q_star = 0.0",
                "controllers[0].potential_field.q_star",
                "= 0:",
            ),
            case(
                S4,
                "return_band = 0.2",
                "return_band = -0.2",
                "metrics.return_band",
                "-0.2",
            ),
            // δ outside (0, 0.5), β outside (0.5, 1).
            case(S5, "delta = 0.01 ", "delta = 0.5 ", "planning.delta", "0.5"),
            case(
                S5CL,
                "delta = 0.01\n",
                "delta = 0.0\n",
                "planning.delta",
                "= 0:",
            ),
            case(S5, "beta = 0.99 ", "beta = 0.5 ", "planning.beta", "0.5"),
            case(
                S5CL,
                "beta = 0.99\n",
                "beta = 1.0\n",
                "planning.beta",
                "= 1:",
            ),
        ],
    );
}

#[test]
fn more_divers_than_the_file_describes() {
    let second_planning_diver = "[[planning.divers]]\nkind = \"stationary\"\n\
        mean = [5.0, 0.0, 0.0, 0.0]\nstd = [0.1, 0.1, 0.05, 0.05]\n\
        process_std = [0.1, 0.1]\nmeasurement_std = [0.1, 0.1]\n\n[planning.solver]";
    check(
        "divers",
        &[
            case(
                S5,
                "diver = 0 ",
                "diver = 1 ",
                "planning.goal.diver",
                "= 1:",
            ),
            case(
                S5CL,
                "[planning.goal]\ndiver = 0",
                "[planning.goal]\ndiver = 3",
                "planning.goal.diver",
                "= 3:",
            ),
            case(
                S3,
                "reference_diver = 0\nzeta",
                "reference_diver = 1\nzeta",
                "controllers[0].potential_field.reference_diver",
                "= 1:",
            ),
            case(
                S4,
                "[metrics]\nreference_diver = 0",
                "[metrics]\nreference_diver = 2",
                "metrics.reference_diver",
                "= 2:",
            ),
            // The planner of an rhc controller plans for two divers, the world has one.
            case(
                S5CL,
                "[planning.solver]",
                second_planning_diver,
                "planning.divers",
                "= 2:",
            ),
        ],
    );
}

#[test]
fn unreadable_and_empty_files() {
    let dir = scratch("bad-input", "files");
    let empty = dir.join("empty.toml");
    std::fs::write(&empty, "").unwrap();
    let binary = dir.join("binary.toml");
    std::fs::write(&binary, [0x6e, 0x61, 0xff, 0xfe, 0x0a]).unwrap();
    let carriage = dir.join("carriage.toml");
    std::fs::write(&carriage, "\rname = \"x\"\u{1b}[2J").unwrap();
    let missing = dir.join("missing.toml");
    let mut problems = Vec::new();
    for (file, needle) in [
        (&empty, "missing field `name`"),
        (&binary, "cannot read"),
        (&carriage, "TOML parse error"),
        (&missing, "cannot read"),
        (&dir, "cannot read"),
    ] {
        let f = file.display().to_string();
        let out = dir.join("out");
        for args in [
            vec!["scenario", "check", &f],
            vec!["run", &f, "--out", out.to_str().unwrap()],
            vec![
                "campaign",
                &f,
                "--runs",
                "1",
                "--seed",
                "1",
                "--out",
                out.to_str().unwrap(),
            ],
            vec!["plan", &f],
        ] {
            let o = thaus().args(&args).output().unwrap();
            for p in clean_failure(&o, &[&f, needle]) {
                problems.push(format!("thaus {}: {p}", args.join(" ")));
            }
            // A control character of the file is shown escaped, never sent raw.
            if o.stderr.iter().any(|&b| b == 0x1b || b == b'\r') {
                problems.push(format!("thaus {}: raw control character", args.join(" ")));
            }
            if out.exists() {
                problems.push(format!(
                    "thaus {}: created {}",
                    args.join(" "),
                    out.display()
                ));
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_arguments_name_the_argument_and_write_nothing() {
    let dir = scratch("bad-input", "args");
    let out = dir.join("out");
    let s5 = scenario(S5).display().to_string();
    let s4 = scenario(S4).display().to_string();
    let s5cl = scenario(S5CL).display().to_string();
    let o = out.display().to_string();
    let mut problems = Vec::new();
    let cases: Vec<(Vec<&str>, Vec<&str>)> = vec![
        (vec!["plan", &s5, "--horizon", "0"], vec!["--horizon", "0"]),
        (
            vec!["plan", &s5, "--horizon", "2001"],
            vec!["--horizon", "2001"],
        ),
        (vec!["plan", &s5, "--horizon", "-3"], vec!["-3"]),
        (
            vec!["plan", &s5, "--mode", "closed"],
            vec!["--mode", "closed"],
        ),
        (
            vec!["run", &s4, "--controller", "nope", "--out", &o],
            vec![&s4, "nope"],
        ),
        (
            vec!["run", &s4, "--vehicle", "boat", "--out", &o],
            vec!["--vehicle", "boat"],
        ),
        (vec!["run", &s4, "--out", &o, "--bogus"], vec!["--bogus"]),
        (
            vec![
                "campaign", &s5cl, "--runs", "2000000", "--seed", "1", "--out", &o,
            ],
            vec!["--runs", "2000000"],
        ),
        // The limit is on the episodes of one invocation, its shard.
        (
            vec![
                "campaign", &s5cl, "--runs", "2000002", "--seed", "1", "--shard", "1/2", "--out",
                &o,
            ],
            vec!["1000001 episodes"],
        ),
        (
            vec![
                "campaign",
                &s5cl,
                "--runs",
                "2",
                "--seed",
                "1",
                "--threads",
                "5000",
                "--out",
                &o,
            ],
            vec!["--threads", "5000"],
        ),
        (
            vec!["campaign", &s5cl, "--runs", "2", "--seed", "x", "--out", &o],
            vec!["--seed", "x"],
        ),
    ];
    for (args, needles) in &cases {
        let o = thaus().args(args).output().unwrap();
        for p in clean_failure(&o, needles) {
            problems.push(format!("thaus {}: {p}", args.join(" ")));
        }
        if out.exists() {
            problems.push(format!(
                "thaus {}: created {}",
                args.join(" "),
                out.display()
            ));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The nulls a `thaus plan` JSON may hold: `stop_reason` and `fallback` are null when
/// they do not apply; any other null would be a NaN or an infinity that serde_json wrote
/// as null, which reads as a result.
fn unexpected_nulls(v: &serde_json::Value, path: &str, out: &mut Vec<String>) {
    match v {
        serde_json::Value::Null if !matches!(path, ".stop_reason" | ".fallback") => {
            out.push(path.to_owned());
        }
        serde_json::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                unexpected_nulls(x, &format!("{path}[{i}]"), out);
            }
        }
        serde_json::Value::Object(o) => {
            for (k, x) in o {
                unexpected_nulls(x, &format!("{path}.{k}"), out);
            }
        }
        _ => {}
    }
}

/// A robot or a diver 1e300 m away: `thaus plan` either prints a plan whose every number
/// is finite or fails with one line naming the number that is not; it never prints
/// `null` for a number with exit status 0.
#[test]
fn plan_with_beliefs_far_away_fails_cleanly_or_prints_finite_numbers() {
    let dir = scratch("bad-input", "far-beliefs");
    let text = std::fs::read_to_string(scenario(S5)).unwrap();
    let cases = [
        (
            "mean = [2.0, -1.5, 0.25, 0.0]",
            "mean = [1e300, -1.5, 0.25, 0.0]",
        ),
        (
            "mean = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
            "mean = [1e300, 0.0, 0.0, 0.0, 0.0, 0.0]",
        ),
    ];
    let mut problems = Vec::new();
    for (k, (from, to)) in cases.iter().enumerate() {
        assert_eq!(text.matches(from).count(), 1, "{from}");
        let file = dir.join(format!("far{k}.toml"));
        std::fs::write(&file, text.replacen(from, to, 1)).unwrap();
        let o = thaus().arg("plan").arg(&file).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        if o.status.success() {
            let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
            let mut nulls = Vec::new();
            unexpected_nulls(&v, "", &mut nulls);
            if !nulls.is_empty() {
                problems.push(format!("{to}: exit 0 with null at {nulls:?}"));
            }
        } else {
            problems.extend(
                clean_failure(&o, &["not a finite number"])
                    .into_iter()
                    .map(|p| format!("{to}: {p}: {err}")),
            );
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
    let _ = std::fs::remove_dir_all(&dir);
}
