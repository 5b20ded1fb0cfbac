//! `thaus serve SCENARIO.toml [--controller NAME] [--listen 127.0.0.1:PORT] [--frame ned|enu]
//! [--deadline-ms D]`: one controller of a closed-loop scenario, live, over a line protocol
//! (JSON Lines). The protocol, its fields and units are in `docs/serve.md`.
//!
//! A session holds the controller the simulator would run (built by the same
//! `ClosedLoop::controller`, so its estimator, planner and settings are the file's) and
//! turns each `step` request into the [`Observation`] the simulator would give it: the
//! measurements of the request, and as the previous command the one the request says was
//! applied, or else the last one this session returned. The command returned is
//! saturated to the limits of the scenario's plant, as the simulator applies it, so that
//! sending the rows of `thaus run`'s `measurements.csv` to a fresh session returns the
//! commands of its `controls.csv` bit for bit.
//!
//! Standard input and output by default; with `--listen`, TCP on a loopback address, one
//! independent session per connection (each on its own thread, with its own controller).
//! A line that is not a valid request is answered with an error naming the field and the
//! value, and leaves the session as it was.

use std::io::{BufRead, BufReader, Write};
use std::net::{SocketAddr, TcpListener};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use crate::recording::{self, Frame, Recorder};
use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, ValueEnum};
use nalgebra::{SMatrix, SVector, Vector2, Vector3};
use serde::Serialize;
use serde_json::{Map, Value, json};
use thaus::core::frame;
use thaus::scenario::ClosedLoop;
use thaus::sim::{Controller, Observation, step_status_name};

/// The protocol version of the `hello` line.
pub const VERSION: u64 = 1;

/// The longest request line accepted (bytes, without its line break).
pub const MAX_LINE: usize = 1 << 20;

/// Arguments of `thaus serve`.
#[derive(Debug, Args)]
pub struct ServeArgs {
    /// A closed-loop scenario file (`[world]`, `[[divers]]`, `[[controllers]]`).
    pub scenario: PathBuf,
    /// Which `[[controllers]]` entry to serve (default: the first).
    #[arg(long)]
    pub controller: Option<String>,
    /// Serve TCP connections on this loopback address (e.g. 127.0.0.1:7878; port 0 picks
    /// a free port, printed on standard error), one session per connection, instead of
    /// standard input and output.
    #[arg(long, value_name = "ADDR")]
    pub listen: Option<String>,
    /// The frames of the requests and answers: ned (THAUS's: x north, y east, yaw
    /// clockwise; body FRD) or enu (ROS REP 103/105: x east, y north, yaw anticlockwise
    /// from east; body FLU).
    #[arg(long, value_enum, default_value = "ned")]
    pub frame: FrameArg,
    /// A wall-time budget per planning step (ms); on expiry the planner returns its best
    /// safe command, flagged. Off by default, so that a session is reproducible bit for
    /// bit.
    #[arg(long, value_name = "D")]
    pub deadline_ms: Option<f64>,
    /// Record each session as an MCAP file (channels in `docs/serve.md`): FILE on
    /// standard input and output; with --listen, session n (from 1) goes to FILE with
    /// `-n` before its extension. Written beside FILE and renamed onto it when the
    /// session ends.
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Replace existing recordings.
    #[arg(long)]
    pub force: bool,
}

/// `--frame`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FrameArg {
    /// x north, y east, yaw clockwise from north; body x forward, y right.
    Ned,
    /// x east, y north, yaw anticlockwise from east; body x forward, y left.
    Enu,
}

impl FrameArg {
    fn name(self) -> &'static str {
        match self {
            FrameArg::Ned => "ned",
            FrameArg::Enu => "enu",
        }
    }
}

/// What every session of one `thaus serve` shares: the scenario and the options.
struct Server {
    cl: ClosedLoop,
    controller: Option<String>,
    frame: FrameArg,
    deadline: Option<Duration>,
    record: Option<PathBuf>,
    force: bool,
    /// TCP sessions accepted so far (numbering the recordings).
    sessions: AtomicU64,
}

impl Server {
    fn controller(&self) -> Result<Box<dyn Controller>> {
        let name = self.controller.as_deref();
        Ok(self.cl.controller_with_deadline(name, self.deadline)?)
    }

    /// A new session, recorded to `record` if given.
    fn session(&self, record: Option<&Path>) -> Result<Session<'_>> {
        let controller = self.controller()?;
        let recorder = match record {
            None => None,
            Some(dest) => {
                recording::check_destination("--record", dest, self.force)?;
                Some(Recorder::create(dest, false)?)
            }
        };
        Ok(Session {
            server: self,
            controller,
            last_tau: Vector3::zeros(),
            last: None,
            recorder,
        })
    }
}

/// One session: a controller and what it was last told.
struct Session<'a> {
    server: &'a Server,
    controller: Box<dyn Controller>,
    /// The last command returned (NED/FRD), the default `applied` of the next step.
    last_tau: Vector3<f64>,
    /// The last step answered, (step, t).
    last: Option<(u64, f64)>,
    /// The session's recording (`--record`).
    recorder: Option<Recorder>,
}

/// An error line.
fn error_line(message: &str) -> String {
    json!({ "type": "error", "message": message }).to_string()
}

/// `v` as an array of `N` finite numbers; `field` names it in the error.
fn numbers<const N: usize>(field: &str, v: &Value) -> Result<[f64; N], String> {
    let a = v
        .as_array()
        .ok_or_else(|| format!("{field} = {}: must be an array of {N} numbers", short(v)))?;
    if a.len() != N {
        return Err(format!(
            "{field} = {}: must have {N} numbers, not {}",
            short(v),
            a.len()
        ));
    }
    let mut out = [0.0; N];
    for (i, (o, x)) in out.iter_mut().zip(a).enumerate() {
        *o = x
            .as_f64()
            .filter(|x| x.is_finite())
            .ok_or_else(|| format!("{field}[{i}] = {}: must be a finite number", short(x)))?;
    }
    Ok(out)
}

/// A value as a message quotes it: at most 80 characters.
fn short(v: &Value) -> String {
    let s = v.to_string();
    if s.chars().count() <= 80 {
        s
    } else {
        format!("{}…", s.chars().take(80).collect::<String>())
    }
}

/// A Gaussian as an answer sends it: the mean, and the covariance row-major.
#[derive(Serialize)]
struct Moments {
    cov: Vec<f64>,
    mean: Vec<f64>,
}

impl Moments {
    fn of<const N: usize>(mean: &SVector<f64, N>, cov: &SMatrix<f64, N, N>) -> Self {
        Moments {
            cov: cov.transpose().as_slice().to_vec(),
            mean: mean.as_slice().to_vec(),
        }
    }
}

/// The beliefs of an answer.
#[derive(Serialize)]
struct BeliefOut {
    divers: Vec<Option<Moments>>,
    robot: Option<Moments>,
}

/// The plan of an answer: the planned means and controls.
#[derive(Serialize)]
struct PlanOut {
    controls: Vec<[f64; 3]>,
    means: Vec<[f64; 6]>,
}

/// A `control` answer, serialised directly (no `serde_json::Value` is built: that was
/// most of the server's own time per step). The fields are in sorted order, as the
/// other lines' keys are (`docs/serve.md`).
#[derive(Serialize)]
struct ControlLine {
    belief: BeliefOut,
    fallback: Option<&'static str>,
    /// Present only when the request asked for the plan (`null` when there is none).
    #[serde(skip_serializing_if = "Option::is_none")]
    plan: Option<Option<PlanOut>>,
    solve_time_us: f64,
    status: &'static str,
    step: u64,
    t: f64,
    tau: [f64; 3],
    #[serde(rename = "type")]
    kind: &'static str,
}

/// A step request, checked.
struct Step {
    step: u64,
    t: f64,
    pose: Option<Vector3<f64>>,
    divers: Vec<Option<Vector2<f64>>>,
    applied: Option<Vector3<f64>>,
    plan: bool,
}

impl Session<'_> {
    fn hello(&self) -> String {
        let s = self.server;
        json!({
            "type": "hello",
            "version": VERSION,
            "controller": self.controller.name(),
            "dt": s.cl.world.dt,
            "divers": s.cl.world.divers.len(),
            "frame": s.frame.name(),
        })
        .to_string()
    }

    /// The answer to one line, and whether the session ends with it.
    fn handle(&mut self, line: &str) -> (String, bool) {
        let v: Value = match serde_json::from_str(line) {
            Ok(v) => v,
            Err(e) => return (error_line(&format!("not a JSON object: {e}")), false),
        };
        let Some(obj) = v.as_object() else {
            return (
                error_line(&format!("{}: a request must be a JSON object", short(&v))),
                false,
            );
        };
        let ty = match obj.get("type") {
            Some(Value::String(t)) => t.as_str(),
            Some(other) => {
                return (
                    error_line(&format!("type = {}: must be a string", short(other))),
                    false,
                );
            }
            None => return (error_line("missing field `type`"), false),
        };
        match ty {
            "step" => match self.parse_step(obj).and_then(|s| self.step(&s)) {
                Ok(answer) => (answer, false),
                Err(message) => (error_line(&message), false),
            },
            "reset" => {
                self.controller.reset();
                self.last_tau = Vector3::zeros();
                self.last = None;
                (self.hello(), false)
            }
            "shutdown" => (json!({ "type": "bye" }).to_string(), true),
            other => (
                error_line(&format!(
                    "type = {other:?}: must be one of \"step\", \"reset\", \"shutdown\""
                )),
                false,
            ),
        }
    }

    /// The fields of a step request, checked and in THAUS's frames.
    fn parse_step(&self, obj: &Map<String, Value>) -> Result<Step, String> {
        const KEYS: [&str; 7] = ["type", "step", "t", "pose", "divers", "applied", "plan"];
        if let Some(k) = obj.keys().find(|k| !KEYS.contains(&k.as_str())) {
            return Err(format!(
                "unknown field `{k}` (a step has {})",
                KEYS[1..].join(", ")
            ));
        }
        let field = |k: &str| obj.get(k).ok_or_else(|| format!("missing field `{k}`"));
        let step_v = field("step")?;
        let step = step_v
            .as_u64()
            .ok_or_else(|| format!("step = {}: must be an integer ≥ 0", short(step_v)))?;
        let t_v = field("t")?;
        let t = t_v
            .as_f64()
            .filter(|t| t.is_finite())
            .ok_or_else(|| format!("t = {}: must be a finite number (s)", short(t_v)))?;
        if self.recorder.is_some() {
            recording::nanoseconds(t).map_err(|e| format!("{e} (--record)"))?;
        }
        if let Some((k0, t0)) = self.last
            && (step <= k0 || t <= t0)
        {
            return Err(format!(
                "step = {step}, t = {}: not after the last step (step = {k0}, t = {}); send \
                 {{\"type\":\"reset\"}} to start again",
                crate::compact(t),
                crate::compact(t0)
            ));
        }
        let enu = self.server.frame == FrameArg::Enu;
        let pose = match field("pose")? {
            Value::Null => None,
            v => {
                let p = Vector3::from(numbers::<3>("pose", v)?);
                Some(if enu { frame::pose(&p) } else { p })
            }
        };
        let n = self.server.cl.world.divers.len();
        let divers_v = field("divers")?;
        let list = divers_v.as_array().ok_or_else(|| {
            format!(
                "divers = {}: must be an array of {n} entries ([x, y] or null)",
                short(divers_v)
            )
        })?;
        if list.len() != n {
            return Err(format!(
                "divers = {}: must have {n} entries (one per diver), not {}",
                short(divers_v),
                list.len()
            ));
        }
        let divers = list
            .iter()
            .enumerate()
            .map(|(i, v)| match v {
                Value::Null => Ok(None),
                v => {
                    let p = Vector2::from(numbers::<2>(&format!("divers[{i}]"), v)?);
                    Ok(Some(if enu { frame::position(&p) } else { p }))
                }
            })
            .collect::<Result<Vec<_>, String>>()?;
        let applied = match obj.get("applied") {
            None | Some(Value::Null) => None,
            Some(v) => {
                let a = Vector3::from(numbers::<3>("applied", v)?);
                Some(if enu { frame::body(&a) } else { a })
            }
        };
        let plan = match obj.get("plan") {
            None | Some(Value::Null) => false,
            Some(Value::Bool(b)) => *b,
            Some(v) => return Err(format!("plan = {}: must be true or false", short(v))),
        };
        Ok(Step {
            step,
            t,
            pose,
            divers,
            applied,
            plan,
        })
    }

    /// One controller step: the answer line.
    fn step(&mut self, s: &Step) -> Result<String, String> {
        let world = &self.server.cl.world;
        let obs = Observation {
            step: usize::try_from(s.step).unwrap_or(usize::MAX),
            t: s.t,
            dt: world.dt,
            last_command: s.applied.unwrap_or(self.last_tau),
            robot: s.pose,
            divers: &s.divers,
        };
        let start = Instant::now();
        let out = self.controller.control(&obs);
        let solve_time = start.elapsed();
        // The controller has taken the step, whatever it answers: the step order moves on
        // (and the default `applied` stays the last command returned).
        self.last = Some((s.step, s.t));
        let out = out.map_err(|e| format!("step = {}: the controller failed: {e}", s.step))?;
        // Checked before the saturation, which would clamp ±∞ to full thrust.
        if let Some(v) = out.tau.iter().find(|v| !v.is_finite()) {
            return Err(format!(
                "step = {}: the controller's command is not finite ({})",
                s.step,
                crate::compact(*v)
            ));
        }
        let tau = world.plant.saturate(&out.tau);
        let record = self.controller.planner_record();
        let status = step_status_name(record.as_ref(), out.status);
        // JSON has no NaN or ∞ (serde_json would write null, which reads as a value).
        let finite = |what: &str, xs: &[f64]| match xs.iter().find(|x| !x.is_finite()) {
            None => Ok(()),
            Some(x) => Err(format!(
                "step = {}: the {what} is not finite ({})",
                s.step,
                crate::compact(*x)
            )),
        };
        if let Some(b) = self.controller.robot_belief() {
            finite("robot belief", b.mean.as_slice())?;
            finite("robot belief", b.cov.as_slice())?;
        }
        for b in self.controller.diver_beliefs().iter().flatten() {
            finite("diver belief", b.mean.as_slice())?;
            finite("diver belief", b.cov.as_slice())?;
        }
        // A plan with a number that is not finite is not sent (`"plan": null`).
        let plan = (s.plan || self.recorder.is_some())
            .then(|| self.controller.plan())
            .flatten()
            .filter(|p| {
                let t = &p.trajectory;
                t.means().iter().all(|x| x.iter().all(|v| v.is_finite()))
                    && t.controls().iter().all(|u| u.iter().all(|v| v.is_finite()))
            });
        let enu = self.server.frame == FrameArg::Enu;
        let robot = self.controller.robot_belief().map(|b| {
            if enu {
                Moments::of(&frame::robot_state(&b.mean), &frame::robot_cov(&b.cov))
            } else {
                Moments::of(&b.mean, &b.cov)
            }
        });
        let divers = self
            .controller
            .diver_beliefs()
            .iter()
            .map(|b| {
                b.as_ref().map(|b| {
                    if enu {
                        Moments::of(&frame::diver_state(&b.mean), &frame::diver_cov(&b.cov))
                    } else {
                        Moments::of(&b.mean, &b.cov)
                    }
                })
            })
            .collect();
        if let Some(rec) = &mut self.recorder {
            let frame = Frame {
                step: s.step,
                t: s.t,
                truth: None,
                pose: s.pose,
                robot: self.controller.robot_belief(),
                divers: self.controller.diver_beliefs(),
                plan: plan.map(|p| p.trajectory.means().to_vec()),
                tau,
                status,
                fallback: record.and_then(|r| r.fallback).map(|f| f.name()),
                solve_time_us: Some(solve_time.as_secs_f64() * 1e6),
            };
            // The vehicle's control goes on: a recording that fails is given up (its
            // temporary file removed), not the session.
            if let Err(e) = rec.record(&frame) {
                eprintln!("warning: --record: {e:#}; the recording is given up");
                self.recorder = None;
            }
        }
        let plan = s.plan.then(|| {
            plan.map(|p| {
                let t = &p.trajectory;
                PlanOut {
                    means: t
                        .means()
                        .iter()
                        .map(|x| (if enu { frame::robot_state(x) } else { *x }).into())
                        .collect(),
                    controls: t
                        .controls()
                        .iter()
                        .map(|u| (if enu { frame::body(u) } else { *u }).into())
                        .collect(),
                }
            })
        });
        let answer = ControlLine {
            belief: BeliefOut { divers, robot },
            fallback: record.and_then(|r| r.fallback).map(|f| f.name()),
            plan,
            solve_time_us: solve_time.as_secs_f64() * 1e6,
            status,
            step: s.step,
            t: s.t,
            tau: (if enu { frame::body(&tau) } else { tau }).into(),
            kind: "control",
        };
        self.last_tau = tau;
        serde_json::to_string(&answer).map_err(|e| format!("step = {}: {e}", s.step))
    }
}

/// Reads one line of at most [`MAX_LINE`] bytes into `buf` (without the line break):
/// `Ok(None)` at the end of the input, `Ok(Some(false))` for a longer line, which is
/// consumed to its end.
fn read_line(r: &mut impl BufRead, buf: &mut Vec<u8>) -> std::io::Result<Option<bool>> {
    buf.clear();
    let (mut any, mut too_long) = (false, false);
    // The line as read, `\r` included: at most MAX_LINE + 1 bytes are kept.
    let ends = |buf: &mut Vec<u8>, too_long: bool| {
        if buf.last() == Some(&b'\r') {
            buf.pop();
        }
        let ok = !too_long && buf.len() <= MAX_LINE;
        if !ok {
            buf.clear();
        }
        ok
    };
    loop {
        let chunk = match r.fill_buf() {
            Ok(c) => c,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        if chunk.is_empty() {
            return Ok(any.then(|| ends(buf, too_long)));
        }
        any = true;
        let (take, done) = match chunk.iter().position(|&b| b == b'\n') {
            Some(i) => (i + 1, true),
            None => (chunk.len(), false),
        };
        if !too_long {
            let part = &chunk[..if done { take - 1 } else { take }];
            if buf.len() + part.len() > MAX_LINE + 1 {
                too_long = true;
                buf.clear();
            } else {
                buf.extend_from_slice(part);
            }
        }
        r.consume(take);
        if done {
            return Ok(Some(ends(buf, too_long)));
        }
    }
}

/// Serves session `s` on `input` and `output` until the end of the input or a
/// `shutdown` (or a failure of either), then finishes its recording.
fn session(mut s: Session<'_>, input: impl BufRead, output: impl Write) -> Result<()> {
    let served = serve_lines(&mut s, input, output);
    let finished = s.recorder.take().map_or(Ok(()), Recorder::finish);
    served.and(finished)
}

fn serve_lines(s: &mut Session<'_>, mut input: impl BufRead, mut output: impl Write) -> Result<()> {
    // Each answer goes out in one write (a TCP stream is unbuffered, and a line in two
    // writes is two wake-ups of the client).
    let mut send = |line: String| -> std::io::Result<()> {
        let mut bytes = line.into_bytes();
        bytes.push(b'\n');
        output.write_all(&bytes)?;
        output.flush()
    };
    send(s.hello())?;
    let mut buf = Vec::new();
    while let Some(ok) = read_line(&mut input, &mut buf)? {
        let (answer, end) = if !ok {
            (
                error_line(&format!(
                    "a line of more than {MAX_LINE} bytes (1 MiB): not read"
                )),
                false,
            )
        } else {
            match std::str::from_utf8(&buf) {
                Ok(line) if line.trim().is_empty() => continue,
                Ok(line) => s.handle(line),
                Err(e) => (error_line(&format!("not UTF-8: {e}")), false),
            }
        };
        send(answer)?;
        if end {
            break;
        }
    }
    Ok(())
}

/// Runs the command.
pub fn serve(args: &ServeArgs) -> Result<()> {
    let scenario = thaus::scenario::load(&args.scenario)?;
    let file = || args.scenario.display().to_string();
    let cl = crate::closed_loop(&scenario, &args.scenario)?;
    let deadline = args
        .deadline_ms
        .map(|ms| thaus::scenario::time_budget("--deadline-ms", ms))
        .transpose()?;
    let server = Arc::new(Server {
        cl,
        controller: args.controller.clone(),
        frame: args.frame,
        deadline,
        record: args.record.clone(),
        force: args.force,
        sessions: AtomicU64::new(0),
    });
    // A bad controller name or setting, or a recording that cannot be made, fails now,
    // with exit status 2, not per session.
    let first = match &args.listen {
        None => server.session(args.record.as_deref()),
        Some(_) => {
            if let Some(dest) = &args.record {
                recording::check_destination("--record", &numbered(dest, 1), args.force)?;
            }
            server.session(None)
        }
    }
    .with_context(file)?;
    match &args.listen {
        None => session(first, std::io::stdin().lock(), std::io::stdout().lock()),
        Some(addr) => {
            drop(first);
            listen(server, addr)
        }
    }
}

/// The recording of TCP session `n`: `dest` with `-n` before its extension.
fn numbered(dest: &Path, n: u64) -> PathBuf {
    let stem = dest.file_stem().unwrap_or_default().to_string_lossy();
    let name = match dest.extension() {
        Some(ext) => format!("{stem}-{n}.{}", ext.to_string_lossy()),
        None => format!("{stem}-{n}"),
    };
    dest.with_file_name(name)
}

/// Accepts connections on `addr` (loopback only), one thread and session each.
fn listen(server: Arc<Server>, addr: &str) -> Result<()> {
    let parsed: SocketAddr = addr
        .parse()
        .map_err(|e| anyhow!("--listen = {addr:?}: not an address and port ({e})"))?;
    if !parsed.ip().is_loopback() {
        bail!(
            "--listen = {addr:?}: must be a loopback address (127.0.0.1 or ::1); the protocol \
             has no authentication"
        );
    }
    let listener = TcpListener::bind(parsed).with_context(|| format!("--listen = {addr:?}"))?;
    eprintln!("listening on {}", listener.local_addr()?);
    for stream in listener.incoming() {
        let stream = match stream {
            Ok(s) => s,
            Err(e) => {
                // E.g. out of file descriptors: wait rather than spin.
                eprintln!("warning: a connection failed: {e}");
                std::thread::sleep(Duration::from_millis(100));
                continue;
            }
        };
        let server = Arc::clone(&server);
        let spawned = std::thread::Builder::new().spawn(move || {
            let peer = stream
                .peer_addr()
                .map_or_else(|_| "?".to_owned(), |a| a.to_string());
            let _ = stream.set_nodelay(true);
            let n = server.sessions.fetch_add(1, Ordering::Relaxed) + 1;
            let dest = server.record.as_deref().map(|d| numbered(d, n));
            let result = stream
                .try_clone()
                .map_err(anyhow::Error::from)
                .and_then(|w| {
                    let s = server.session(dest.as_deref())?;
                    session(s, BufReader::new(stream), w)
                });
            if let Err(e) = result {
                eprintln!("warning: session {peer}: {e:#}");
            }
        });
        if let Err(e) = spawned {
            // The connection is dropped (closed); the server goes on.
            eprintln!("warning: no thread for a new session: {e}");
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_are_read_whole_and_too_long_ones_skipped() {
        let long = "x".repeat(MAX_LINE + 1);
        let text = format!("a\r\n{long}\nb\nc");
        let mut r = std::io::Cursor::new(text.into_bytes());
        let mut buf = Vec::new();
        assert_eq!(read_line(&mut r, &mut buf).unwrap(), Some(true));
        assert_eq!(buf, b"a");
        assert_eq!(read_line(&mut r, &mut buf).unwrap(), Some(false));
        assert_eq!(read_line(&mut r, &mut buf).unwrap(), Some(true));
        assert_eq!(buf, b"b");
        assert_eq!(read_line(&mut r, &mut buf).unwrap(), Some(true));
        assert_eq!(buf, b"c");
        assert_eq!(read_line(&mut r, &mut buf).unwrap(), None);
    }

    #[test]
    fn the_limit_holds_with_a_carriage_return_and_at_the_end_of_the_input() {
        let text = format!(
            "{}\r\n{}\r\n{}",
            "y".repeat(MAX_LINE),
            "z".repeat(MAX_LINE + 1),
            "w".repeat(MAX_LINE + 1)
        );
        let mut r = std::io::Cursor::new(text.into_bytes());
        let mut buf = Vec::new();
        assert_eq!(read_line(&mut r, &mut buf).unwrap(), Some(true));
        assert_eq!(buf.len(), MAX_LINE);
        assert_eq!(read_line(&mut r, &mut buf).unwrap(), Some(false));
        assert_eq!(read_line(&mut r, &mut buf).unwrap(), Some(false));
        assert_eq!(read_line(&mut r, &mut buf).unwrap(), None);
    }

    #[test]
    fn a_line_of_exactly_the_limit_is_read() {
        let text = format!("{}\n", "y".repeat(MAX_LINE));
        let mut r = std::io::Cursor::new(text.into_bytes());
        let mut buf = Vec::new();
        assert_eq!(read_line(&mut r, &mut buf).unwrap(), Some(true));
        assert_eq!(buf.len(), MAX_LINE);
    }
}
