//! `thaus serve`: a replay of `thaus run`'s measurements returns its commands bit for bit
//! (potential field and PCLRHC, NED; ENU to 1e-12 and 1e-8), bad lines are answered and
//! change nothing, reset, shutdown, the end of the input, and TCP sessions that do not
//! disturb each other. Waits for the server's exit are bounded (20 s) and TCP reads time
//! out (60 s); a pipe read blocks until the server answers or exits.

mod common;

use std::io::{BufRead, BufReader, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::{ok, scenario, scratch, thaus};
use serde_json::{Value, json};

/// S5-CL with 5 s episodes, written into `dir`.
fn s5cl(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(scenario("s5_closed_loop.toml")).unwrap();
    assert!(text.contains("duration = 15.0"));
    let p = dir.join("s5cl.toml");
    std::fs::write(&p, text.replacen("duration = 15.0", "duration = 5.0", 1)).unwrap();
    p
}

/// The rows of a CSV file as maps from the header's names.
fn rows(path: &Path) -> Vec<Vec<(String, String)>> {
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

fn get<'a>(row: &'a [(String, String)], k: &str) -> &'a str {
    &row.iter().find(|(n, _)| n == k).unwrap().1
}

fn num(row: &[(String, String)], k: &str) -> Option<f64> {
    let s = get(row, k);
    (!s.is_empty()).then(|| s.parse().unwrap())
}

/// The step requests of a `measurements.csv`, in NED, or converted to ENU by the maps of
/// REP 103 written out here independently of `thaus_core::frame`.
fn requests(measurements: &Path, enu: bool) -> Vec<Value> {
    rows(measurements)
        .iter()
        .map(|r| {
            let pose = num(r, "pose_x").map(|x| {
                let (y, psi) = (num(r, "pose_y").unwrap(), num(r, "pose_psi").unwrap());
                if enu {
                    let mut e = std::f64::consts::FRAC_PI_2 - psi;
                    if e >= std::f64::consts::PI {
                        e -= 2.0 * std::f64::consts::PI;
                    }
                    json!([y, x, e])
                } else {
                    json!([x, y, psi])
                }
            });
            let diver = num(r, "diver0_x").map(|x| {
                let y = num(r, "diver0_y").unwrap();
                if enu { json!([y, x]) } else { json!([x, y]) }
            });
            json!({
                "type": "step",
                "step": get(r, "step").parse::<u64>().unwrap(),
                "t": num(r, "t").unwrap(),
                "pose": pose,
                "divers": [diver],
            })
        })
        .collect()
}

/// A running `thaus serve` on pipes.
struct Server {
    child: Child,
    out: BufReader<std::process::ChildStdout>,
}

impl Server {
    fn start(file: &Path, extra: &[&str]) -> Server {
        let mut child = thaus()
            .arg("serve")
            .arg(file)
            .args(extra)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let out = BufReader::new(child.stdout.take().unwrap());
        Server { child, out }
    }

    fn send(&mut self, line: &str) {
        let stdin = self.child.stdin.as_mut().unwrap();
        writeln!(stdin, "{line}").unwrap();
        stdin.flush().unwrap();
    }

    fn read(&mut self) -> Value {
        let mut l = String::new();
        assert!(self.out.read_line(&mut l).unwrap() > 0, "the server closed");
        serde_json::from_str(&l).unwrap()
    }

    fn ask(&mut self, line: &str) -> Value {
        self.send(line);
        self.read()
    }

    /// Waits at most 20 s for the exit; the status code.
    fn wait(mut self) -> Option<i32> {
        drop(self.child.stdin.take());
        let t = Instant::now();
        loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                return s.code();
            }
            if t.elapsed() > Duration::from_secs(20) {
                let _ = self.child.kill();
                panic!("thaus serve did not exit");
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

/// `thaus run` of `controller` into `dir/name`: its measurements.csv and controls.csv.
fn run(file: &Path, dir: &Path, controller: &str) -> (PathBuf, PathBuf) {
    let out = dir.join(controller);
    ok(&thaus()
        .arg("run")
        .arg(file)
        .args(["--controller", controller, "--out"])
        .arg(&out)
        .output()
        .unwrap());
    (out.join("measurements.csv"), out.join("controls.csv"))
}

fn tau(answer: &Value) -> [f64; 3] {
    let a = answer["tau"]
        .as_array()
        .unwrap_or_else(|| panic!("{answer}"));
    [0, 1, 2].map(|i| a[i].as_f64().unwrap())
}

/// The largest relative difference (|Δ|/max(|τ|, 1)) between an ENU replay's commands
/// and the run's: 1e-12 for the potential field (measured 4.0e-15); the planner's SCP
/// carries the yaw's one-ulp rounding through its iterations and warm starts (measured
/// 3.0e-10 over the 21 steps), so 1e-8 for PCLRHC.
fn enu_tolerance(controller: &str) -> f64 {
    if controller == "pclrhc" { 1e-8 } else { 1e-12 }
}

#[test]
fn a_replay_returns_the_commands_of_the_run_bit_for_bit() {
    let dir = scratch("serve", "replay");
    let file = s5cl(&dir);
    for controller in ["potential_field", "pclrhc"] {
        let (measurements, controls) = run(&file, &dir, controller);
        let expected = rows(&controls);
        for enu in [false, true] {
            let frame = if enu { "enu" } else { "ned" };
            let mut s = Server::start(&file, &["--controller", controller, "--frame", frame]);
            let hello = s.read();
            assert_eq!(hello["type"], "hello", "{hello}");
            assert_eq!(hello["controller"], controller);
            assert_eq!(hello["frame"], frame);
            let reqs = requests(&measurements, enu);
            let mut worst = 0.0f64;
            assert_eq!(reqs.len(), expected.len());
            assert_eq!(reqs.len(), 21, "5 s of 0.25 s steps");
            for (req, row) in reqs.iter().zip(&expected) {
                let a = s.ask(&req.to_string());
                assert_eq!(a["type"], "control", "{a}");
                assert_eq!(a["status"], get(row, "status"), "{controller} {frame}: {a}");
                let want = [num(row, "X"), num(row, "Y"), num(row, "N")].map(Option::unwrap);
                let got = tau(&a);
                if enu {
                    // FLU back to FRD: (X, −Y, −N). The yaw π/2 − ψ rounds (the client's
                    // conversion and the server's do not cancel to the last bit), and the
                    // planner's iterations carry that ulp on: close, not equal.
                    let got = [got[0], -got[1], -got[2]];
                    for c in 0..3 {
                        let d = (got[c] - want[c]).abs() / want[c].abs().max(1.0);
                        worst = worst.max(d);
                    }
                } else {
                    assert_eq!(
                        got.map(f64::to_bits),
                        want.map(f64::to_bits),
                        "{controller} step {}",
                        a["step"]
                    );
                }
            }
            assert_eq!(s.ask(r#"{"type":"shutdown"}"#)["type"], "bye");
            assert_eq!(s.wait(), Some(0));
            eprintln!("{controller} {frame}: worst relative difference {worst:e}");
            assert!(
                worst <= enu_tolerance(controller),
                "{controller} {frame}: {worst:e}"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The lines a session must refuse, each with a word its message must hold.
fn bad_lines() -> Vec<(String, &'static str)> {
    let ok_step = |extra: &str| {
        format!(r#"{{"type":"step","step":100,"t":25.0,"pose":null,"divers":[null]{extra}}}"#)
    };
    vec![
        ("not json".into(), "JSON"),
        ("[1, 2, 3]".into(), "object"),
        (r#"{"step": 1}"#.into(), "`type`"),
        (r#"{"type": 3}"#.into(), "type"),
        (r#"{"type": "jump"}"#.into(), "\"jump\""),
        (r#"{"type":"step"}"#.into(), "`step`"),
        (
            r#"{"type":"step","step":-1,"t":0,"pose":null,"divers":[null]}"#.into(),
            "step = -1",
        ),
        (
            r#"{"type":"step","step":1.5,"t":0,"pose":null,"divers":[null]}"#.into(),
            "step = 1.5",
        ),
        (
            r#"{"type":"step","step":1,"t":"x","pose":null,"divers":[null]}"#.into(),
            "t = \"x\"",
        ),
        (
            r#"{"type":"step","step":1,"pose":null,"divers":[null]}"#.into(),
            "`t`",
        ),
        (
            r#"{"type":"step","step":100,"t":25.0,"divers":[null]}"#.into(),
            "`pose`",
        ),
        (
            r#"{"type":"step","step":100,"t":25.0,"pose":[1,2],"divers":[null]}"#.into(),
            "pose",
        ),
        (
            r#"{"type":"step","step":100,"t":25.0,"pose":[1,2,"a"],"divers":[null]}"#.into(),
            "pose[2]",
        ),
        (
            r#"{"type":"step","step":100,"t":25.0,"pose":[1,2,1e999],"divers":[null]}"#.into(),
            "JSON",
        ),
        (
            r#"{"type":"step","step":100,"t":25.0,"pose":null,"divers":[]}"#.into(),
            "1 entries",
        ),
        (
            r#"{"type":"step","step":100,"t":25.0,"pose":null,"divers":[[1]]}"#.into(),
            "divers[0]",
        ),
        (
            r#"{"type":"step","step":100,"t":25.0,"pose":null,"divers":null}"#.into(),
            "divers = null",
        ),
        (ok_step(r#","applied":[1,2]"#), "applied"),
        (ok_step(r#","plan":"yes""#), "plan = \"yes\""),
        (ok_step(r#","colour":1"#), "`colour`"),
        // Backwards in time: the sessions below have answered step 2 at t = 0.5.
        (
            r#"{"type":"step","step":2,"t":0.5,"pose":null,"divers":[null]}"#.into(),
            "not after the last step",
        ),
        (
            r#"{"type":"step","step":9,"t":0.25,"pose":null,"divers":[null]}"#.into(),
            "not after the last step",
        ),
        (
            format!("{{\"type\":\"step\",\"pad\":\"{}\"}}", "x".repeat(1 << 20)),
            "1 MiB",
        ),
        ("\u{1b}[31m".into(), "JSON"),
        (
            format!("{{\"type\":\"{}\"}}", "é".repeat(10)),
            "must be one of",
        ),
    ]
}

#[test]
fn bad_lines_are_answered_and_leave_the_session_as_it_was() {
    let dir = scratch("serve", "bad-lines");
    let file = s5cl(&dir);
    let (measurements, _) = run(&file, &dir, "pclrhc");
    let reqs = requests(&measurements, false);
    let (first, rest) = reqs.split_at(3);
    let answers = |bad: bool| -> Vec<[u64; 3]> {
        let mut s = Server::start(&file, &["--controller", "pclrhc"]);
        s.read();
        let mut taus = Vec::new();
        for r in first {
            taus.push(tau(&s.ask(&r.to_string())).map(f64::to_bits));
        }
        if bad {
            let lines = bad_lines();
            assert!(lines.len() >= 20);
            for (line, needle) in lines {
                let a = s.ask(&line);
                assert_eq!(a["type"], "error", "{line:.80}: {a}");
                let m = a["message"].as_str().unwrap();
                assert!(
                    m.contains(needle),
                    "{line:.80}: {m} does not name {needle:?}"
                );
            }
        }
        for r in rest {
            taus.push(tau(&s.ask(&r.to_string())).map(f64::to_bits));
        }
        assert_eq!(s.wait(), Some(0), "the end of the input ends the session");
        taus
    };
    assert_eq!(answers(true), answers(false));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn reset_starts_afresh_and_shutdown_ends_the_session() {
    let dir = scratch("serve", "reset");
    let file = s5cl(&dir);
    let (measurements, _) = run(&file, &dir, "pclrhc");
    let reqs = requests(&measurements, false);
    let mut s = Server::start(&file, &["--controller", "pclrhc"]);
    let hello = s.read();
    let once: Vec<Value> = reqs[..4].iter().map(|r| s.ask(&r.to_string())).collect();
    assert_eq!(
        s.ask(r#"{"type":"reset"}"#),
        hello,
        "reset answers a fresh hello"
    );
    for (r, a) in reqs[..4].iter().zip(&once) {
        let b = s.ask(&r.to_string());
        assert_eq!(tau(&b), tau(a));
        assert_eq!(b["belief"], a["belief"]);
    }
    // With "plan": true the answer carries the plan: m + 1 means, m controls, the first
    // control the command.
    let mut r = reqs[4].clone();
    r["plan"] = json!(true);
    let a = s.ask(&r.to_string());
    let plan = &a["plan"];
    let controls = plan["controls"].as_array().unwrap();
    assert_eq!(plan["means"].as_array().unwrap().len(), controls.len() + 1);
    let first = [0, 1, 2].map(|i| controls[0][i].as_f64().unwrap());
    assert_eq!(first, tau(&a), "the first planned control is the command");
    assert_eq!(s.ask(r#"{"type":"shutdown"}"#)["type"], "bye");
    let mut rest = String::new();
    s.out.read_line(&mut rest).unwrap();
    assert!(rest.is_empty(), "an answer after shutdown: {rest}");
    assert_eq!(s.wait(), Some(0));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A line read from a TCP stream, as JSON.
fn read_tcp(r: &mut BufReader<TcpStream>) -> Value {
    let mut l = String::new();
    assert!(r.read_line(&mut l).unwrap() > 0, "the connection closed");
    serde_json::from_str(&l).unwrap()
}

#[test]
fn tcp_sessions_are_independent_of_each_other() {
    let dir = scratch("serve", "tcp");
    let file = s5cl(&dir);
    let (measurements, controls) = run(&file, &dir, "pclrhc");
    let reqs = requests(&measurements, false);
    let expected: Vec<[u64; 3]> = rows(&controls)
        .iter()
        .map(|r| [num(r, "X"), num(r, "Y"), num(r, "N")].map(|x| x.unwrap().to_bits()))
        .collect();
    let mut child = Command::new(env!("CARGO_BIN_EXE_thaus"))
        .arg("serve")
        .arg(&file)
        .args(["--controller", "pclrhc", "--listen", "127.0.0.1:0"])
        .stdin(Stdio::null())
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
        .unwrap_or_else(|| panic!("{line}"))
        .to_owned();
    let connect = || {
        let s = TcpStream::connect(&addr).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
        let r = BufReader::new(s.try_clone().unwrap());
        (s, r)
    };
    // Two sessions at once, their requests interleaved; a third that starts later and
    // stops early. Each must answer what one session alone answers.
    let (mut wa, mut ra) = connect();
    let (mut wb, mut rb) = connect();
    assert_eq!(read_tcp(&mut ra)["type"], "hello");
    assert_eq!(read_tcp(&mut rb)["type"], "hello");
    let (mut got_a, mut got_b) = (Vec::new(), Vec::new());
    for (k, r) in reqs.iter().enumerate() {
        writeln!(wa, "{r}").unwrap();
        if k % 2 == 0 {
            // b lags a by a step, and sends a bad line now and then.
            writeln!(wb, "{{\"type\":\"nope\"}}").unwrap();
            assert_eq!(read_tcp(&mut rb)["type"], "error");
        }
        got_a.push(tau(&read_tcp(&mut ra)).map(f64::to_bits));
        writeln!(wb, "{r}").unwrap();
        got_b.push(tau(&read_tcp(&mut rb)).map(f64::to_bits));
        if k == 5 {
            let (mut wc, mut rc) = connect();
            assert_eq!(read_tcp(&mut rc)["type"], "hello");
            for r in &reqs[..3] {
                writeln!(wc, "{r}").unwrap();
                let a = read_tcp(&mut rc);
                assert_eq!(a["type"], "control");
            }
            writeln!(wc, r#"{{"type":"shutdown"}}"#).unwrap();
            assert_eq!(read_tcp(&mut rc)["type"], "bye");
        }
    }
    assert_eq!(got_a, expected, "session a");
    assert_eq!(got_b, expected, "session b");
    drop((wa, wb));
    let _ = child.kill();
    let _ = child.wait();
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_arguments_exit_2_with_one_line() {
    let dir = scratch("serve", "args");
    let file = s5cl(&dir);
    for (args, needle) in [
        (vec!["--controller", "nope"], "nope"),
        (vec!["--listen", "10.0.0.1:80"], "loopback"),
        (vec!["--listen", "here"], "--listen"),
        (vec!["--deadline-ms", "0"], "--deadline-ms"),
        (vec!["--frame", "xyz"], "--frame"),
    ] {
        let o = thaus()
            .arg("serve")
            .arg(&file)
            .args(&args)
            .stdin(Stdio::null())
            .output()
            .unwrap();
        let p = common::clean_failure(&o, &[needle]);
        assert!(p.is_empty(), "{args:?}: {p:?}");
    }
    let o = thaus()
        .arg("serve")
        .arg(scenario("s5_rendezvous.toml"))
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert!(common::clean_failure(&o, &["not a closed-loop scenario"]).is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}
