//! The overhead of `thaus serve` per step: the round trip of a step request (write, the
//! server's parse, the controller, the answer, read) less the controller's own time,
//! which the answer reports as `solve_time_us`. Measured on standard input and output
//! and on TCP (loopback), for PCLRHC on S5-CL: the requests are the measurements of a
//! `thaus run` of the shipped file, replayed `REPEATS` times with a reset in between.
//! Writes `target/bench/serve.json`; the target is a median ≤ 50 µs.

use std::io::{BufRead, BufReader, Write};
use std::net::TcpStream;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Instant;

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

/// Round trips (µs) of `REPEATS` replays of `reqs`. Through `thaus serve` (`serve`), less
/// the controller's time each answer reports, with the hello read first and a reset
/// between replays; else through an echo (`cat`, or a TCP echo thread): the cost of the
/// transport alone on this machine, the floor under any server's overhead.
fn round_trips(
    mut w: impl Write,
    mut r: impl BufRead,
    reqs: &[String],
    serve: bool,
) -> Result<Vec<f64>> {
    let mut line = String::new();
    if serve {
        r.read_line(&mut line)?;
    }
    let mut out = Vec::with_capacity(REPEATS * reqs.len());
    for _ in 0..REPEATS {
        for q in reqs {
            let t0 = Instant::now();
            w.write_all(q.as_bytes())?;
            w.flush()?;
            line.clear();
            if r.read_line(&mut line)? == 0 {
                bail!("the server closed the stream");
            }
            let rtt = t0.elapsed().as_secs_f64() * 1e6;
            let solve = if serve {
                let a: Value = serde_json::from_str(&line)?;
                a["solve_time_us"]
                    .as_f64()
                    .with_context(|| format!("not a control answer: {line}"))?
            } else {
                0.0
            };
            out.push(rtt - solve);
        }
        if serve {
            w.write_all(b"{\"type\":\"reset\"}\n")?;
            w.flush()?;
            line.clear();
            r.read_line(&mut line)?;
        }
    }
    Ok(out)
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
    let serve = |extra: &[&str]| {
        Command::new(&thaus)
            .arg("serve")
            .arg(&file)
            .args(["--controller", "pclrhc"])
            .args(extra)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
    };
    let mut child = serve(&[])?;
    let w = child.stdin.take().context("stdin")?;
    let r = BufReader::new(child.stdout.take().context("stdout")?);
    let mut stdio = round_trips(w, r, &reqs, true)?;
    child.wait()?;
    let mut child = serve(&["--listen", "127.0.0.1:0"])?;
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
    let mut tcp = round_trips(s.try_clone()?, BufReader::new(s), &reqs, true)?;
    child.kill()?;
    child.wait()?;
    // The transports alone: `cat` on pipes, and an echo thread on loopback TCP.
    let mut cat = Command::new("cat")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .context("running cat")?;
    let w = cat.stdin.take().context("stdin")?;
    let r = BufReader::new(cat.stdout.take().context("stdout")?);
    let mut stdio_echo = round_trips(w, r, &reqs, false)?;
    cat.kill()?;
    cat.wait()?;
    let listener = std::net::TcpListener::bind("127.0.0.1:0")?;
    let addr = listener.local_addr()?;
    std::thread::spawn(move || -> std::io::Result<()> {
        let (s, _) = listener.accept()?;
        s.set_nodelay(true)?;
        let mut w = s.try_clone()?;
        let mut r = BufReader::new(s);
        let mut line = String::new();
        while r.read_line(&mut line)? > 0 {
            w.write_all(line.as_bytes())?;
            line.clear();
        }
        Ok(())
    });
    let s = TcpStream::connect(addr)?;
    s.set_nodelay(true)?;
    let mut tcp_echo = round_trips(s.try_clone()?, BufReader::new(s), &reqs, false)?;
    let n = stdio.len();
    let (m_stdio, m_tcp) = (median(&mut stdio), median(&mut tcp));
    let (e_stdio, e_tcp) = (median(&mut stdio_echo), median(&mut tcp_echo));
    println!(
        "serve overhead per step (PCLRHC, S5-CL, {n} steps each): stdio median {m_stdio:.1} µs, \
         TCP median {m_tcp:.1} µs (target ≤ 50 µs); an echo of the same lines: stdio (cat) \
         {e_stdio:.1} µs, TCP {e_tcp:.1} µs"
    );
    let path = root.join("target/bench/serve.json");
    std::fs::write(
        &path,
        serde_json::to_string_pretty(&json!({
            "benchmark": "thaus serve: round trip less the controller's solve_time_us",
            "controller": "pclrhc",
            "steps": n,
            "stdio_median_us": m_stdio,
            "tcp_median_us": m_tcp,
            "stdio_echo_median_us": e_stdio,
            "tcp_echo_median_us": e_tcp,
            "target_us": 50.0,
        }))?,
    )?;
    println!("wrote {}", path.display());
    Ok(())
}
