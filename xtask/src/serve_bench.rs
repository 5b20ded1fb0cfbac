//! The overhead of `thaus serve` per step: the round trip of a step request (write, the
//! server's parse, the controller, the answer, read) less the controller's own time,
//! which the answer reports as `solve_time_us`. Measured on standard input and output
//! and on TCP (loopback), for PCLRHC on S5-CL: the requests are the measurements of a
//! `thaus run` of the shipped file, replayed `REPEATS` times with a reset in between.
//!
//! Two floors, in the same run and on the same transport: an echo of the same lines that
//! answers at once (the transport alone), and one that first busy-waits the controller's
//! median step time (the transport, and waking a client that has waited that long: on
//! this virtual machine most of the round trip's extra time, whatever the server does).
//! `serve` less the busy echo is what `thaus serve` itself adds. Writes
//! `target/bench/serve.json`; the target is a median ≤ 50 µs.

use std::io::{BufRead, BufReader, ErrorKind, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use serde_json::{Value, json};

/// Replays of the episode per transport.
const REPEATS: usize = 10;

/// The step requests of a `measurements.csv` (one diver).
fn requests(path: &Path) -> Result<Vec<String>> {
    let text = std::fs::read_to_string(path).with_context(|| path.display().to_string())?;
    let mut out = Vec::new();
    for l in text.lines().skip(1) {
        let c: Vec<&str> = l.split(',').collect();
        if c.len() != 7 {
            bail!(
                "{}: a row of {} columns, not 7: {l}",
                path.display(),
                c.len()
            );
        }
        let num = |i: usize| -> Option<f64> { c[i].parse().ok() };
        let pose = num(2).map(|x| json!([x, num(3), num(4)]));
        let diver = num(5).map(|x| json!([x, num(6)]));
        let q = json!({"type": "step", "step": c[0].parse::<u64>()?, "t": num(1),
                       "pose": pose, "divers": [diver]});
        out.push(format!("{q}\n"));
    }
    Ok(out)
}

/// A line reader that reads what has arrived (`BufRead::read_line` would do, but the
/// echo's and the server's answers are read the same way).
struct Lines<R> {
    r: R,
    buf: Vec<u8>,
}

impl<R: Read> Lines<R> {
    fn new(r: R) -> Self {
        Lines { r, buf: Vec::new() }
    }

    /// The next line, without its `\n`.
    fn next(&mut self) -> Result<String> {
        let mut chunk = [0u8; 8192];
        loop {
            if let Some(i) = self.buf.iter().position(|&b| b == b'\n') {
                let line: Vec<u8> = self.buf.drain(..=i).collect();
                return Ok(String::from_utf8(line[..i].to_vec())?);
            }
            match self.r.read(&mut chunk) {
                Ok(0) => bail!("the stream closed"),
                Ok(n) => self.buf.extend_from_slice(&chunk[..n]),
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(e.into()),
            }
        }
    }
}

/// What answers the requests of [`round_trips`].
#[derive(Clone, Copy)]
enum Peer {
    /// `thaus serve`: the controller's own time, its `solve_time_us`, is subtracted.
    Serve,
    /// An echo that busy-waits this long before it answers (zero: at once), which is
    /// subtracted: the transport and the wake-ups alone, for a server as busy as the
    /// controller.
    Echo(Duration),
}

/// Round trips (µs) of `REPEATS` replays of `reqs`, less the peer's own time (see
/// [`Peer`]); for `thaus serve` the hello is read first and a reset sent between
/// replays.
fn round_trips(mut w: impl Write, r: impl Read, reqs: &[String], peer: Peer) -> Result<Vec<f64>> {
    let mut r = Lines::new(r);
    let serve = matches!(peer, Peer::Serve);
    if serve {
        r.next()?;
    }
    let mut out = Vec::with_capacity(REPEATS * reqs.len());
    for _ in 0..REPEATS {
        for q in reqs {
            let t0 = Instant::now();
            w.write_all(q.as_bytes())?;
            w.flush()?;
            let line = r.next()?;
            let rtt = t0.elapsed().as_secs_f64() * 1e6;
            let own = match peer {
                Peer::Serve => {
                    let a: Value = serde_json::from_str(&line)?;
                    a["solve_time_us"]
                        .as_f64()
                        .with_context(|| format!("not a control answer: {line}"))?
                }
                Peer::Echo(d) => d.as_secs_f64() * 1e6,
            };
            out.push(rtt - own);
        }
        if serve {
            w.write_all(b"{\"type\":\"reset\"}\n")?;
            w.flush()?;
            r.next()?;
        }
    }
    Ok(out)
}

/// Echoes the lines of `r` to `w`, each after busy-waiting `delay`, until the end.
fn echo(r: impl Read, mut w: impl Write, delay: Duration) -> Result<()> {
    let mut r = BufReader::new(r);
    let mut line = String::new();
    while r.read_line(&mut line)? > 0 {
        let t0 = Instant::now();
        while t0.elapsed() < delay {
            std::hint::spin_loop();
        }
        w.write_all(line.as_bytes())?;
        w.flush()?;
        line.clear();
    }
    Ok(())
}

/// The echo of [`round_trips`] on pipes (a thread of this process, as a second process
/// would be reached) or on loopback TCP.
fn echo_round_trips(reqs: &[String], delay: Duration, tcp: bool) -> Result<Vec<f64>> {
    if tcp {
        let listener = TcpListener::bind("127.0.0.1:0")?;
        let addr = listener.local_addr()?;
        let server = std::thread::spawn(move || -> Result<()> {
            let (s, _) = listener.accept()?;
            s.set_nodelay(true)?;
            echo(s.try_clone()?, s, delay)
        });
        let s = TcpStream::connect(addr)?;
        s.set_nodelay(true)?;
        let out = round_trips(s.try_clone()?, s.try_clone()?, reqs, Peer::Echo(delay))?;
        s.shutdown(std::net::Shutdown::Write)?;
        server
            .join()
            .map_err(|_| anyhow::anyhow!("the echo thread panicked"))??;
        Ok(out)
    } else {
        let (to_echo_r, to_echo_w) = std::io::pipe()?;
        let (from_echo_r, from_echo_w) = std::io::pipe()?;
        let server = std::thread::spawn(move || echo(to_echo_r, from_echo_w, delay));
        let out = round_trips(&to_echo_w, from_echo_r, reqs, Peer::Echo(delay))?;
        drop(to_echo_w);
        server
            .join()
            .map_err(|_| anyhow::anyhow!("the echo thread panicked"))??;
        Ok(out)
    }
}

/// `thaus serve` on standard input and output, or on loopback TCP.
fn serve_round_trips(thaus: &Path, file: &Path, reqs: &[String], tcp: bool) -> Result<Vec<f64>> {
    let mut cmd = Command::new(thaus);
    cmd.arg("serve")
        .arg(file)
        .args(["--controller", "pclrhc"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    if tcp {
        cmd.args(["--listen", "127.0.0.1:0"]);
    }
    let mut child = cmd.spawn()?;
    let out = if tcp {
        let mut err = BufReader::new(child.stderr.take().context("stderr")?);
        let mut line = String::new();
        err.read_line(&mut line)?;
        let addr = line
            .trim()
            .strip_prefix("listening on ")
            .with_context(|| format!("thaus serve --listen said {line:?}"))?
            .to_owned();
        let s = TcpStream::connect(&addr)?;
        s.set_nodelay(true)?;
        let out = round_trips(s.try_clone()?, s, reqs, Peer::Serve);
        child.kill()?;
        out
    } else {
        let w = child.stdin.take().context("stdin")?;
        let r = child.stdout.take().context("stdout")?;
        round_trips(w, r, reqs, Peer::Serve)
    };
    child.wait()?;
    out
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

pub fn run() -> Result<()> {
    let root = crate::root();
    let status = Command::new(env!("CARGO"))
        .current_dir(&root)
        .args(["build", "--release", "-p", "thaus-cli"])
        .status()?;
    if !status.success() {
        bail!("building thaus failed");
    }
    let thaus = root.join("target/release/thaus");
    let file = root.join("data/scenarios/s5_closed_loop.toml");
    let out = root.join("target/bench/serve-run");
    let run = Command::new(&thaus)
        .arg("run")
        .arg(&file)
        .args(["--controller", "pclrhc", "--force", "--out"])
        .arg(&out)
        .output()?;
    if !run.status.success() {
        bail!("thaus run: {}", String::from_utf8_lossy(&run.stderr));
    }
    let reqs = requests(&out.join("measurements.csv"))?;
    // The delayed echo waits as long as the controller's median step, from the run's
    // planner.csv (its `solve_time_us` column).
    let planner = std::fs::read_to_string(out.join("planner.csv"))?;
    let mut solve: Vec<f64> = planner
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').nth(4)?.parse().ok())
        .collect();
    if solve.is_empty() {
        bail!("{}: no solve times", out.join("planner.csv").display());
    }
    let delay = Duration::from_secs_f64(median(&mut solve) * 1e-6);
    let mut rows = Vec::new();
    let mut table = Vec::new();
    for tcp in [false, true] {
        let transport = if tcp { "tcp" } else { "stdio" };
        let mut serve = serve_round_trips(&thaus, &file, &reqs, tcp)?;
        let mut busy = echo_round_trips(&reqs, delay, tcp)?;
        let mut at_once = echo_round_trips(&reqs, Duration::ZERO, tcp)?;
        let n = serve.len();
        let (m, b, e) = (median(&mut serve), median(&mut busy), median(&mut at_once));
        table.push(format!(
            "  {transport:5}: serve {m:6.1} µs; echo after {:.0} µs busy {b:6.1} µs \
             (serve over it {:+.1} µs); echo at once {e:5.1} µs  ({n} steps)",
            delay.as_secs_f64() * 1e6,
            m - b
        ));
        rows.push(json!({
            "transport": transport,
            "steps": n,
            "serve_median_us": m,
            "busy_echo_median_us": b,
            "serve_over_busy_echo_us": m - b,
            "echo_median_us": e,
        }));
    }
    println!(
        "serve overhead per step (PCLRHC, S5-CL; the round trip less the controller's \
         solve_time_us; target ≤ 50 µs):"
    );
    for l in &table {
        println!("{l}");
    }
    let path = root.join("target/bench/serve.json");
    std::fs::write(
        &path,
        serde_json::to_string_pretty(&json!({
            "benchmark": "thaus serve: round trip less the controller's solve_time_us; \
                          echoes of the same lines (after a busy wait of the median \
                          solve time, and at once) as floors",
            "controller": "pclrhc",
            "busy_wait_us": delay.as_secs_f64() * 1e6,
            "rows": rows,
            "target_us": 50.0,
        }))?,
    )?;
    println!("wrote {}", path.display());
    Ok(())
}
