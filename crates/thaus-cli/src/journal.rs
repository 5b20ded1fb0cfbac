//! The record file of a campaign: one JSON line that says which campaign it is, then one
//! JSON line per finished (episode, controller) job with every measure the statistics
//! need (the per-step tracking errors and solve times included), so that an interrupted
//! campaign can go on (`journal.jsonl`, streamed while it runs) and shards can be pooled
//! and summarised exactly (`records.jsonl`, written in order with the results).
//!
//! Numbers that may have a fraction are written as strings in Rust's shortest
//! round-trip form, which read back bit for bit; a record is one `write` of one line, so
//! a crash can cut only the last line, which is then ignored.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use anyhow::{Context, Result, anyhow, bail};
use serde_json::{Value, json};
use thaus::sim::EpisodeResult;
use thaus::sim::campaign::{EpisodeMetrics, OutcomeCounts, Shard};

/// The first line's format tag; a file without it is no record file of this tool.
const FORMAT: &str = "thaus-campaign-records-1";

/// Which campaign a record file belongs to: what must agree for its records to be
/// resumed or pooled, and what its summary repeats (the identity `campaign merge` checks,
/// in `thaus_sim::merge`).
pub use thaus::sim::merge::CampaignId as Header;

/// SHA-256 of `bytes` as lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn num(x: f64) -> Value {
    Value::String(x.to_string())
}

fn get<'a>(v: &'a Value, key: &str) -> Result<&'a Value> {
    v.get(key).ok_or_else(|| anyhow!("no `{key}`"))
}

fn get_u64(v: &Value, key: &str) -> Result<u64> {
    get(v, key)?
        .as_u64()
        .ok_or_else(|| anyhow!("`{key}` is not a whole number"))
}

fn get_str<'a>(v: &'a Value, key: &str) -> Result<&'a str> {
    get(v, key)?
        .as_str()
        .ok_or_else(|| anyhow!("`{key}` is not a string"))
}

fn get_f64(v: &Value, key: &str) -> Result<f64> {
    parse_f64(get(v, key)?).with_context(|| format!("`{key}`"))
}

fn parse_f64(v: &Value) -> Result<f64> {
    v.as_str()
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| anyhow!("{v} is not a number in a string"))
}

/// The first line of a record file of campaign `h` (with its line break).
pub fn header_line(h: &Header) -> String {
    let this = h;
    {
        let v = json!({
            "format": FORMAT,
            "scenario_sha256": this.scenario_sha256,
            "scenario": this.scenario,
            "file": this.file,
            "runs": this.runs,
            "seed": this.seed,
            "shard": this.shard.to_string(),
            "controllers": this.controllers,
            "steps_per_episode": this.steps_per_episode,
            "dt": num(this.dt),
            "collision_radius": num(this.collision_radius),
        });
        format!("{v}\n")
    }
}

fn parse_header(line: &str) -> Result<Header> {
    {
        let v: Value = serde_json::from_str(line)?;
        if v.get("format").and_then(Value::as_str) != Some(FORMAT) {
            bail!("not a record file of `thaus campaign` (no format `{FORMAT}`)");
        }
        let controllers = get(&v, "controllers")?
            .as_array()
            .ok_or_else(|| anyhow!("`controllers` is not a list"))?
            .iter()
            .map(|c| c.as_str().map(str::to_owned))
            .collect::<Option<Vec<_>>>()
            .ok_or_else(|| anyhow!("`controllers` holds a non-string"))?;
        Ok(Header {
            scenario_sha256: get_str(&v, "scenario_sha256")?.to_owned(),
            scenario: get_str(&v, "scenario")?.to_owned(),
            file: get_str(&v, "file")?.to_owned(),
            runs: get_u64(&v, "runs")?,
            seed: get_u64(&v, "seed")?,
            shard: Shard::parse(get_str(&v, "shard")?)?,
            controllers,
            steps_per_episode: get_u64(&v, "steps_per_episode")? as usize,
            dt: get_f64(&v, "dt")?,
            collision_radius: get_f64(&v, "collision_radius")?,
        })
    }
}

/// One record line (with its line break) of job `e` of a campaign of `controllers`.
pub fn record_line(e: &EpisodeResult, controllers: &[String]) -> String {
    let mut v = json!({
        "episode": e.episode,
        "seed": e.seed,
        "controller": controllers[e.controller],
        "wall_time_ns": u64::try_from(e.wall_time.as_nanos()).unwrap_or(u64::MAX),
    });
    match &e.metrics {
        Ok(m) => {
            let o = &m.outcomes;
            v["metrics"] = json!({
                "steps": m.steps,
                "collision_steps": m.collision_steps,
                "structure_collision_steps": m.structure_collision_steps,
                "min_separation": num(m.min_separation),
                "tracking_median": num(m.tracking_median),
                "tracking_p95": num(m.tracking_p95),
                "outcomes": [o.converged, o.budget, o.infeasible, o.failed, o.fallback,
                             o.no_estimate, o.scp_iterations, o.qp_iterations],
                "tracking_errors": m.tracking_errors.iter().map(|x| num(*x)).collect::<Vec<_>>(),
                "solve_times_us": m.solve_times_us.iter().map(|x| num(*x)).collect::<Vec<_>>(),
            });
        }
        Err(msg) => v["error"] = Value::String(msg.clone()),
    }
    format!("{v}\n")
}

fn parse_record(line: &str, controllers: &[String]) -> Result<EpisodeResult> {
    let v: Value = serde_json::from_str(line)?;
    let name = get_str(&v, "controller")?;
    let controller = controllers
        .iter()
        .position(|c| c == name)
        .ok_or_else(|| anyhow!("controller {name:?} is not of this campaign"))?;
    let metrics = match v.get("metrics") {
        Some(m) => {
            let list = |key: &str| -> Result<Vec<f64>> {
                get(m, key)?
                    .as_array()
                    .ok_or_else(|| anyhow!("`{key}` is not a list"))?
                    .iter()
                    .map(parse_f64)
                    .collect()
            };
            let o: Vec<u64> = get(m, "outcomes")?
                .as_array()
                .map(|a| a.iter().filter_map(Value::as_u64).collect())
                .unwrap_or_default();
            let [
                converged,
                budget,
                infeasible,
                failed,
                fallback,
                no_estimate,
                scp,
                qp,
            ] = <[u64; 8]>::try_from(o).map_err(|_| anyhow!("`outcomes` is not 8 counts"))?;
            Ok(EpisodeMetrics {
                steps: get_u64(m, "steps")? as usize,
                collision_steps: get_u64(m, "collision_steps")? as usize,
                // Records written before issue 17's structures have none.
                structure_collision_steps: match m.get("structure_collision_steps") {
                    Some(_) => get_u64(m, "structure_collision_steps")? as usize,
                    None => 0,
                },
                min_separation: get_f64(m, "min_separation")?,
                tracking_errors: list("tracking_errors")?,
                tracking_median: get_f64(m, "tracking_median")?,
                tracking_p95: get_f64(m, "tracking_p95")?,
                outcomes: OutcomeCounts {
                    converged,
                    budget,
                    infeasible,
                    failed,
                    fallback,
                    no_estimate,
                    scp_iterations: scp,
                    qp_iterations: qp,
                },
                solve_times_us: list("solve_times_us")?,
            })
        }
        None => Err(get_str(&v, "error")?.to_owned()),
    };
    Ok(EpisodeResult {
        episode: get_u64(&v, "episode")?,
        seed: get_u64(&v, "seed")?,
        controller,
        metrics,
        wall_time: Duration::from_nanos(get_u64(&v, "wall_time_ns")?),
    })
}

/// A record file read back.
#[derive(Debug)]
pub struct Records {
    /// Its first line.
    pub header: Header,
    /// Its records, in file order.
    pub episodes: Vec<EpisodeResult>,
    /// The length in bytes of its complete lines (a cut last line is not counted).
    pub complete_len: u64,
}

/// Reads record file `path`. A last line without its line break (cut by a crash) is
/// left out.
///
/// # Errors
/// The file cannot be read, or a complete line is not a record of its header's campaign.
pub fn read(path: &Path) -> Result<Records> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let complete = text.rfind('\n').map_or(0, |i| i + 1);
    let mut lines = text[..complete].lines();
    let header = parse_header(lines.next().unwrap_or(""))
        .with_context(|| format!("{}: line 1", path.display()))?;
    let mut episodes = Vec::new();
    let mut seen = BTreeMap::new();
    for (i, line) in lines.enumerate() {
        let e = parse_record(line, &header.controllers)
            .with_context(|| format!("{}: line {}", path.display(), i + 2))?;
        if seen.insert((e.episode, e.controller), i + 2).is_some() {
            bail!(
                "{}: line {}: episode {} of {} is recorded twice",
                path.display(),
                i + 2,
                e.episode,
                header.controllers[e.controller]
            );
        }
        episodes.push(e);
    }
    Ok(Records {
        header,
        episodes,
        complete_len: complete as u64,
    })
}

/// The record file of a finished campaign: its header, then its jobs in order.
pub fn records_file(header: &Header, episodes: &[EpisodeResult]) -> Vec<u8> {
    let mut out = header_line(header);
    for e in episodes {
        out.push_str(&record_line(e, &header.controllers));
    }
    out.into_bytes()
}
