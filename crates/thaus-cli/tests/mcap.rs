//! MCAP recordings: `thaus run --mcap` read back with the `mcap` crate's reader and checked
//! against the run's CSV files (every channel, its schema, message counts, log times and
//! the values: poses converted to ENU exactly, commands bit for bit, statuses, solve
//! times, beliefs); `thaus serve --record` on standard input and on TCP checked against
//! the session's own answers; and the destinations a recording refuses.

mod common;

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use common::{fails, ok, scratch, short_s5cl, thaus};
use serde_json::{Value, json};

/// The rows of a CSV file as maps from the header's names.
fn rows(path: &Path) -> Vec<BTreeMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    lines
        .map(|l| {
            header
                .iter()
                .cloned()
                .zip(l.split(',').map(String::from))
                .collect()
        })
        .collect()
}

fn num(row: &BTreeMap<String, String>, k: &str) -> Option<f64> {
    let s = &row[k];
    (!s.is_empty()).then(|| s.parse().unwrap())
}

/// A recording: its channels (topic → schema name) and its messages per topic, in
/// file order, as (log time, JSON).
struct Recording {
    channels: BTreeMap<String, String>,
    counts: BTreeMap<String, u64>,
    messages: BTreeMap<String, Vec<(u64, Value)>>,
}

fn read(path: &Path) -> Recording {
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    let mut channels = BTreeMap::new();
    let mut counts = BTreeMap::new();
    let stats = summary.stats.as_ref().expect("statistics");
    for (id, c) in &summary.channels {
        let schema = c.schema.as_ref().expect("a schema");
        assert_eq!(schema.encoding, "jsonschema", "{}", c.topic);
        assert_eq!(c.message_encoding, "json", "{}", c.topic);
        let s: Value = serde_json::from_slice(&schema.data).unwrap();
        assert_eq!(s["title"], json!(schema.name), "{}", c.topic);
        channels.insert(c.topic.clone(), schema.name.clone());
        counts.insert(
            c.topic.clone(),
            stats.channel_message_counts.get(id).copied().unwrap_or(0),
        );
    }
    let mut messages: BTreeMap<String, Vec<(u64, Value)>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        assert_eq!(m.log_time, m.publish_time);
        let v: Value = serde_json::from_slice(&m.data).unwrap();
        messages
            .entry(m.channel.topic.clone())
            .or_default()
            .push((m.log_time, v));
    }
    Recording {
        channels,
        counts,
        messages,
    }
}

impl Recording {
    fn of(&self, topic: &str) -> &[(u64, Value)] {
        self.messages.get(topic).map_or(&[], Vec::as_slice)
    }
}

fn ns(t: f64) -> u64 {
    (t * 1e9).round() as u64
}

/// A message's timestamp in nanoseconds.
fn stamp(v: &Value) -> u64 {
    v["sec"].as_u64().unwrap() * 1_000_000_000 + v["nsec"].as_u64().unwrap()
}

/// A Foxglove pose (ENU) as THAUS's NED (x, y, ψ), ψ in (−π, π].
fn ned(pose: &Value) -> (f64, f64, f64) {
    let (e, n) = (
        pose["position"]["x"].as_f64().unwrap(),
        pose["position"]["y"].as_f64().unwrap(),
    );
    let o = &pose["orientation"];
    let yaw = 2.0 * o["z"].as_f64().unwrap().atan2(o["w"].as_f64().unwrap());
    let psi = thaus::core::angle::wrap(std::f64::consts::FRAC_PI_2 - yaw);
    (n, e, psi)
}

fn angle_close(a: f64, b: f64) -> bool {
    thaus::core::angle::wrap(a - b).abs() < 1e-12
}

const RUN_TOPICS: [(&str, &str); 8] = [
    ("/belief/divers", "foxglove.SceneUpdate"),
    ("/belief/robot", "foxglove.SceneUpdate"),
    ("/control/command", "thaus.Command"),
    ("/measurement/robot", "foxglove.PoseInFrame"),
    ("/planner/path", "foxglove.PosesInFrame"),
    ("/planner/status", "thaus.PlannerStatus"),
    ("/truth/divers", "foxglove.SceneUpdate"),
    ("/truth/robot", "foxglove.PoseInFrame"),
];

#[test]
fn a_run_recording_matches_the_csv_logs() {
    let dir = scratch("mcap", "run");
    let file = short_s5cl(&dir);
    for controller in ["potential_field", "pclrhc"] {
        let out = dir.join(controller);
        let rec_path = dir.join(format!("{controller}.mcap"));
        ok(&thaus()
            .arg("run")
            .arg(&file)
            .args(["--controller", controller, "--out"])
            .arg(&out)
            .arg("--mcap")
            .arg(&rec_path)
            .output()
            .unwrap());
        let rec = read(&rec_path);
        let expected: BTreeMap<String, String> = RUN_TOPICS
            .iter()
            .map(|(t, s)| (t.to_string(), s.to_string()))
            .collect();
        assert_eq!(rec.channels, expected, "{controller}");
        for (topic, n) in &rec.counts {
            assert_eq!(*n as usize, rec.of(topic).len(), "{controller} {topic}");
        }
        let truth = rows(&out.join("truth.csv"));
        let controls = rows(&out.join("controls.csv"));
        let measurements = rows(&out.join("measurements.csv"));
        let divers = rows(&out.join("divers.csv"));
        assert!(truth.len() > 5);

        // The truth: one pose per row, at the row's time, in ENU exactly.
        let poses = rec.of("/truth/robot");
        assert_eq!(poses.len(), truth.len(), "{controller}");
        for ((time, m), r) in poses.iter().zip(&truth) {
            let t = num(r, "t").unwrap();
            assert_eq!(*time, ns(t));
            assert_eq!(stamp(&m["timestamp"]), ns(t));
            assert_eq!(m["frame_id"], "world");
            let (x, y, psi) = ned(&m["pose"]);
            assert_eq!((x, y), (num(r, "x").unwrap(), num(r, "y").unwrap()));
            assert!(angle_close(psi, num(r, "psi").unwrap()), "{psi}");
        }
        let scenes = rec.of("/truth/divers");
        assert_eq!(scenes.len(), truth.len());
        for (k, (_, m)) in scenes.iter().enumerate() {
            let s = &m["entities"][0]["spheres"][0]["pose"];
            let d = &divers[k];
            assert_eq!(ned(s).0, num(d, "x").unwrap());
            assert_eq!(ned(s).1, num(d, "y").unwrap());
        }

        // The measurements: one message per row that has a pose.
        let with_pose: Vec<_> = measurements
            .iter()
            .filter(|r| num(r, "pose_x").is_some())
            .collect();
        let measured = rec.of("/measurement/robot");
        assert_eq!(measured.len(), with_pose.len());
        for ((time, m), r) in measured.iter().zip(&with_pose) {
            assert_eq!(*time, ns(num(r, "t").unwrap()));
            let (x, y, psi) = ned(&m["pose"]);
            assert_eq!(
                (x, y),
                (num(r, "pose_x").unwrap(), num(r, "pose_y").unwrap())
            );
            assert!(angle_close(psi, num(r, "pose_psi").unwrap()));
        }

        // The commands bit for bit, and the statuses, every row.
        let commands = rec.of("/control/command");
        let statuses = rec.of("/planner/status");
        assert_eq!(commands.len(), controls.len());
        assert_eq!(statuses.len(), controls.len());
        for (((tc, c), (ts, s)), r) in commands.iter().zip(statuses).zip(&controls) {
            let t = num(r, "t").unwrap();
            assert_eq!((*tc, *ts), (ns(t), ns(t)));
            assert_eq!(c["step"].to_string(), r["step"]);
            for k in ["X", "Y", "N"] {
                assert_eq!(c[k].as_f64().unwrap(), num(r, k).unwrap(), "{k}");
            }
            assert_eq!(s["status"].as_str().unwrap(), r["status"]);
            assert!(s["code"].is_u64(), "{s}");
        }

        // The planner: solve times as planner.csv has them, a path per planned step.
        let planned = if controller == "pclrhc" {
            let planner = rows(&out.join("planner.csv"));
            assert_eq!(planner.len(), statuses.len());
            for ((_, s), p) in statuses.iter().zip(&planner) {
                let logged = num(p, "solve_time_us").unwrap();
                let recorded = s["solve_time_us"].as_f64().unwrap();
                assert!(
                    (logged - recorded).abs() <= 0.05 + 1e-9,
                    "{logged} {recorded}"
                );
            }
            planner
                .iter()
                .filter(|p| p["status"] != "failed" && p["status"] != "none")
                .count()
        } else {
            for (_, s) in statuses {
                assert!(s["solve_time_us"].is_null());
                assert_eq!(s["status"], "nominal");
            }
            0
        };
        let paths = rec.of("/planner/path");
        assert_eq!(paths.len(), planned, "{controller}");
        for (_, p) in paths {
            assert_eq!(p["poses"].as_array().unwrap().len(), 21, "{p}");
        }

        // The robot's belief: its mean as beliefs.csv has it.
        let beliefs = rows(&out.join("beliefs.csv"));
        let with_belief: Vec<_> = beliefs.iter().filter(|r| num(r, "x").is_some()).collect();
        let b = rec.of("/belief/robot");
        assert_eq!(b.len(), with_belief.len());
        for ((time, m), r) in b.iter().zip(&with_belief) {
            assert_eq!(*time, ns(num(r, "t").unwrap()));
            let e = &m["entities"][0];
            let (x, y, _) = ned(&e["arrows"][0]["pose"]);
            assert_eq!((x, y), (num(r, "x").unwrap(), num(r, "y").unwrap()));
            let pts = e["lines"][0]["points"].as_array().unwrap();
            assert_eq!(pts.len(), 48);
            // The loop's north extent is ±k·std_x about the mean, k² = −2 ln 0.05.
            let north: Vec<f64> = pts.iter().map(|p| p["y"].as_f64().unwrap() - x).collect();
            let reach = north.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            let k_std = (-2.0 * 0.05f64.ln()).sqrt() * num(r, "std_x").unwrap();
            assert!(
                reach <= k_std * (1.0 + 1e-12) && reach >= k_std * 0.99,
                "{reach} {k_std}"
            );
        }
        let d = rec.of("/belief/divers");
        let with_diver = beliefs.iter().filter(|r| num(r, "d0_x").is_some()).count();
        assert_eq!(d.len(), with_diver);
    }
}

/// A `thaus serve` of `file` with `args`, fed `lines`; its answers.
fn serve(file: &Path, args: &[&str], lines: &[String]) -> (Vec<Value>, std::process::Output) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_thaus"))
        .arg("serve")
        .arg(file)
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut input = child.stdin.take().unwrap();
    for l in lines {
        writeln!(input, "{l}").unwrap();
    }
    drop(input);
    let out = child.wait_with_output().unwrap();
    let answers = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    (answers, out)
}

/// Step requests from a run's measurements.csv (one diver).
fn requests(measurements: &Path) -> Vec<String> {
    rows(measurements)
        .iter()
        .map(|r| {
            let pose = num(r, "pose_x")
                .map(|x| json!([x, num(r, "pose_y").unwrap(), num(r, "pose_psi").unwrap()]));
            let diver = num(r, "diver0_x").map(|x| json!([x, num(r, "diver0_y").unwrap()]));
            json!({"type": "step", "step": r["step"].parse::<u64>().unwrap(),
                   "t": num(r, "t").unwrap(), "pose": pose, "divers": [diver]})
            .to_string()
        })
        .collect()
}

#[test]
fn a_session_recording_holds_what_the_session_answered() {
    let dir = scratch("mcap", "serve");
    let file = short_s5cl(&dir);
    let out = dir.join("run");
    ok(&thaus()
        .arg("run")
        .arg(&file)
        .args(["--controller", "pclrhc", "--out"])
        .arg(&out)
        .output()
        .unwrap());
    let mut lines = requests(&out.join("measurements.csv"));
    let n = lines.len();
    // A step before t = 0 cannot be recorded: refused, and the session goes on.
    lines.insert(
        1,
        json!({"type": "step", "step": 99, "t": -1.0, "pose": null, "divers": [null]}).to_string(),
    );
    let rec_path = dir.join("session.mcap");
    let rec_arg = rec_path.to_str().unwrap();
    let (answers, o) = serve(
        &file,
        &["--controller", "pclrhc", "--record", rec_arg],
        &lines,
    );
    ok(&o);
    assert_eq!(answers[2]["type"], "error", "{}", answers[2]);
    let msg = answers[2]["message"].as_str().unwrap();
    assert!(msg.contains("t = -1") && msg.contains("--record"), "{msg}");
    let controls: Vec<&Value> = answers.iter().filter(|a| a["type"] == "control").collect();
    assert_eq!(controls.len(), n);
    let rec = read(&rec_path);
    assert!(!rec.channels.contains_key("/truth/robot"));
    assert_eq!(rec.channels.len(), 6);
    let commands = rec.of("/control/command");
    let statuses = rec.of("/planner/status");
    assert_eq!(commands.len(), n);
    for (((time, c), (_, s)), a) in commands.iter().zip(statuses).zip(&controls) {
        assert_eq!(*time, ns(a["t"].as_f64().unwrap()));
        for (i, k) in ["X", "Y", "N"].iter().enumerate() {
            assert_eq!(c[*k], a["tau"][i], "{k}");
        }
        assert_eq!(s["status"], a["status"]);
        assert_eq!(s["solve_time_us"], a["solve_time_us"]);
    }
    assert_eq!(rec.of("/planner/path").len(), n);
    // No temporary file is left beside the recording.
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|f| f.contains("partial"))
        .collect();
    assert!(left.is_empty(), "{left:?}");

    // An existing recording is kept unless --force.
    let before = std::fs::read(&rec_path).unwrap();
    let (_, o) = serve(
        &file,
        &["--controller", "pclrhc", "--record", rec_arg],
        &lines[..2],
    );
    fails(&o, &["--record", "exists"]);
    assert_eq!(std::fs::read(&rec_path).unwrap(), before);
    let (_, o) = serve(
        &file,
        &["--controller", "pclrhc", "--record", rec_arg, "--force"],
        &lines[..3],
    );
    ok(&o);
    assert_eq!(read(&rec_path).of("/control/command").len(), 2);
}

#[test]
fn tcp_sessions_are_recorded_one_file_each() {
    let dir = scratch("mcap", "tcp");
    let file = short_s5cl(&dir);
    let rec_path = dir.join("live.mcap");
    let mut child = Command::new(env!("CARGO_BIN_EXE_thaus"))
        .arg("serve")
        .arg(&file)
        .args(["--listen", "127.0.0.1:0", "--record"])
        .arg(&rec_path)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    err.read_line(&mut line).unwrap();
    let addr = line
        .trim()
        .strip_prefix("listening on ")
        .unwrap()
        .to_owned();
    for (session, steps) in [(1, 3), (2, 2)] {
        let s = std::net::TcpStream::connect(&addr).unwrap();
        s.set_read_timeout(Some(std::time::Duration::from_secs(60)))
            .unwrap();
        let mut w = s.try_clone().unwrap();
        let mut r = BufReader::new(s);
        let mut answer = String::new();
        r.read_line(&mut answer).unwrap(); // hello
        for k in 0..steps {
            let q = json!({"type": "step", "step": k, "t": 0.25 * k as f64,
                           "pose": [0.0, 0.0, 0.0], "divers": [[2.0, -1.5]]});
            writeln!(w, "{q}").unwrap();
            answer.clear();
            r.read_line(&mut answer).unwrap();
            assert!(answer.contains("\"control\""), "{answer}");
        }
        writeln!(w, "{{\"type\":\"shutdown\"}}").unwrap();
        answer.clear();
        r.read_line(&mut answer).unwrap();
        // The recording is renamed into place when the session ends, after `bye`.
        let p: PathBuf = dir.join(format!("live-{session}.mcap"));
        let t0 = std::time::Instant::now();
        while !p.exists() && t0.elapsed().as_secs() < 20 {
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        let rec = read(&p);
        assert_eq!(rec.of("/control/command").len(), steps, "session {session}");
        assert_eq!(rec.of("/measurement/robot").len(), steps);
    }
    child.kill().unwrap();
    child.wait().unwrap();
}

#[test]
fn bad_recording_destinations_are_refused_before_the_run() {
    let dir = scratch("mcap", "bad");
    let file = short_s5cl(&dir);
    let out = dir.join("out");
    // A directory.
    let o = thaus()
        .arg("run")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .arg("--mcap")
        .arg(&dir)
        .output()
        .unwrap();
    fails(&o, &["--mcap", "is a directory"]);
    assert!(!out.exists());
    // A missing directory.
    let o = thaus()
        .arg("run")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .arg("--mcap")
        .arg(dir.join("no/such/dir/x.mcap"))
        .output()
        .unwrap();
    fails(&o, &["--mcap", "does not exist"]);
    assert!(!out.exists());
    // An existing file, without --force.
    let existing = dir.join("old.mcap");
    std::fs::write(&existing, b"old").unwrap();
    let o = thaus()
        .arg("run")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .arg("--mcap")
        .arg(&existing)
        .output()
        .unwrap();
    fails(&o, &["--mcap", "exists", "--force"]);
    assert_eq!(std::fs::read(&existing).unwrap(), b"old");
    assert!(!out.exists());
}
