//! `thaus campaign SCENARIO.toml --runs N --seed S [--threads T] [--shard I/K]
//! [--controller NAME]... --out DIR`: N closed-loop episodes of a scenario per
//! controller, in parallel (the engine is `thaus_sim::campaign`, whose docs give the
//! seed derivation, the sharding rule and the statistics).
//!
//! Writes, only once every episode has run:
//!
//! * `DIR/episodes.csv` — one row per (episode, controller), by episode then controller
//!   in file order: `episode,seed,controller,steps,collision_steps,min_separation,
//!   tracking_median,tracking_p95,converged,budget,infeasible,failed,fallback_steps,
//!   no_estimate_steps,scp_iterations,qp_iterations,error` (the last two: the planner's
//!   SCP and interior-point iterations over the episode, its effort in numbers that do
//!   not depend on the machine). A function of (scenario, S, k) alone: bit-for-bit the same
//!   for any `--threads`, and the rows of the K shards `--shard 0/K` … `--shard K-1/K`
//!   together, sorted by episode, are the unsharded file's rows.
//! * `DIR/timing.csv` — the machine-dependent numbers: `episode,controller,wall_time_us,
//!   planned_steps,solve_time_median_us,solve_time_p99_us,solve_time_max_us`.
//! * `DIR/summary.json` — the campaign (`scenario`, `runs`, `seed`, `shard`,
//!   `collision_radius`, `wall_time_s`, …) and under `controllers.NAME`:
//!   `collision_step_rate` with `collision_step_rate_ci95` (Wilson, steps as independent)
//!   and `collision_step_rate_ci95_episode` (cluster-robust over episodes),
//!   `episodes_with_collision` with `episodes_with_collision_ci95` (Clopper–Pearson),
//!   `min_separation` {`p1`, `p5`, `p50`}, `tracking_error` {`median`, `p95`}, and
//!   `planner` (outcome counts, `scp_iterations` and `qp_iterations` summed over the
//!   planned steps, and `solve_time_us` {`median`, `p99`, `max`}; null for a controller
//!   that does not plan).
//!
//! Progress and an estimated time to completion go to standard error (hidden when it
//! is not a terminal). Bad arguments or a bad file print one line and exit 2 with
//! nothing written: the files go to a temporary directory beside `DIR` first, which is
//! renamed into place (or, if `DIR` exists, each file is renamed into it).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde_json::{Map, Value, json};
use thaus::sim::campaign::{CampaignSettings, ControllerSummary, Shard, episode_count};
use thaus::sim::{run_campaign, summarize_campaign};

/// Arguments of `thaus campaign`.
#[derive(Debug, Args)]
pub struct CampaignArgs {
    /// The closed-loop scenario file (e.g. data/scenarios/s5_closed_loop.toml).
    pub scenario: PathBuf,
    /// Episodes N of the whole campaign (each run by every controller); at most
    /// 1,000,000 in one invocation (its shard), whose results are held in memory.
    #[arg(long)]
    pub runs: u64,
    /// The campaign seed S; episode k's world seed is derived from (S, k) alone.
    #[arg(long)]
    pub seed: u64,
    /// Worker threads (default: one per core; at most 1024).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Run only shard I of K: the episodes k with k mod K = I.
    #[arg(long, value_name = "I/K", value_parser = parse_shard)]
    pub shard: Option<Shard>,
    /// A `[[controllers]]` entry to run; repeat for several (default: all, file order).
    #[arg(long = "controller")]
    pub controllers: Vec<String>,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
}

/// The most episodes one invocation runs: every episode's row is kept until the end.
const MAX_EPISODES: u64 = 1_000_000;
/// The most worker threads: each has its own stack, and far more than cores only costs.
const MAX_THREADS: usize = 1024;

fn parse_shard(s: &str) -> Result<Shard, String> {
    Shard::parse(s).map_err(|e| e.to_string())
}

/// Runs the command.
pub fn campaign(args: &CampaignArgs) -> Result<()> {
    let scenario = thaus::scenario::load(&args.scenario)?;
    let cl = scenario.closed_loop()?.ok_or_else(|| {
        anyhow!(
            "{}: not a closed-loop scenario (no [world] section)",
            args.scenario.display()
        )
    })?;
    let names: Vec<String> = if args.controllers.is_empty() {
        cl.controller_names()
            .iter()
            .map(|s| s.to_string())
            .collect()
    } else {
        args.controllers.clone()
    };
    for (i, n) in names.iter().enumerate() {
        if !cl.controller_names().contains(&n.as_str()) {
            bail!(
                "--controller {n}: no such controller in {}; it has {:?}",
                args.scenario.display(),
                cl.controller_names()
            );
        }
        if names[..i].contains(n) {
            bail!("--controller {n}: given twice");
        }
    }
    let settings = CampaignSettings {
        runs: args.runs,
        seed: args.seed,
        shard: args.shard.unwrap_or(Shard::ALL),
        threads: args.threads,
        collision_radius: cl.collision_radius(),
        goal: cl.goal,
    };
    settings.validate()?;
    let episodes = episode_count(settings.runs, settings.shard);
    if episodes > MAX_EPISODES {
        bail!(
            "--runs {}: gives {episodes} episodes in this invocation; at most {MAX_EPISODES} \
             (split the campaign with --shard I/K)",
            settings.runs
        );
    }
    if let Some(t) = settings.threads
        && t > MAX_THREADS
    {
        bail!("--threads {t}: at most {MAX_THREADS}");
    }
    let jobs = episodes * names.len() as u64;
    let bar = ProgressBar::with_draw_target(Some(jobs), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template(
            "[{elapsed_precise}] {bar:30} {pos}/{len} episodes × controllers, ETA {eta}",
        )
        .map_err(|e| anyhow!("progress template: {e}"))?,
    );
    let progress = || bar.inc(1);
    let result = run_campaign(
        &cl.world,
        &names,
        |n| cl.controller(Some(n)),
        &settings,
        &progress,
    );
    bar.finish_and_clear();
    let c = result?;
    let summaries = summarize_campaign(&c);
    let summary = json!({
        "scenario": scenario.name,
        "file": args.scenario.display().to_string(),
        "runs": settings.runs,
        "seed": settings.seed,
        "shard": format!("{}/{}", settings.shard.index, settings.shard.count),
        "episodes": episode_count(settings.runs, settings.shard),
        "threads": settings.threads,
        "steps_per_episode": cl.world.steps,
        "dt": cl.world.dt,
        "collision_radius": settings.collision_radius,
        "wall_time_s": c.wall_time.as_secs_f64(),
        "seed_derivation": "episode k runs the world seed splitmix64(S, k): the (k+1)-th output of SplitMix64 started at state S",
        "intervals": "collision_step_rate_ci95: Wilson score, steps as independent (too narrow when collisions cluster); collision_step_rate_ci95_episode: cluster-robust normal interval over episodes; episodes_with_collision_ci95: Clopper-Pearson, whose upper bound also bounds the step rate",
        "controllers": Value::Object(
            summaries.iter().map(|s| (s.name.clone(), controller_json(s))).collect::<Map<_, _>>()
        ),
    });
    let mut summary_text = serde_json::to_string_pretty(&summary)?;
    summary_text.push('\n');
    let files = [
        ("episodes.csv", c.episodes_csv()),
        ("timing.csv", c.timing_csv()),
        ("summary.json", summary_text),
    ];
    write_dir(&args.out, &files)?;
    let brief: Map<String, Value> = summaries
        .iter()
        .map(|s| {
            (
                s.name.clone(),
                json!({
                    "collision_step_rate": s.collision_step_rate,
                    "ci95": [s.collision_step_rate_wilson.0, s.collision_step_rate_wilson.1],
                    "episodes_with_collision": s.episodes_with_collision,
                    "tracking_median": s.tracking_median,
                }),
            )
        })
        .collect();
    println!(
        "{}",
        serde_json::to_string(&json!({
            "out": args.out.display().to_string(),
            "episodes": episode_count(settings.runs, settings.shard),
            "wall_time_s": c.wall_time.as_secs_f64(),
            "controllers": brief,
        }))?
    );
    Ok(())
}

fn pair(p: (f64, f64)) -> Value {
    json!([p.0, p.1])
}

fn controller_json(s: &ControllerSummary) -> Value {
    let [p1, p5, p50] = s.min_separation_percentiles;
    let planner = s
        .solve_time_us
        .map(|t| crate::run::planner_json(&s.outcomes, Some(t)));
    json!({
        "episodes": s.episodes,
        "episodes_failed": s.episodes_failed,
        "steps": s.steps,
        "collision_steps": s.collision_steps,
        "collision_step_rate": s.collision_step_rate,
        "collision_step_rate_ci95": pair(s.collision_step_rate_wilson),
        "collision_step_rate_ci95_episode": pair(s.collision_step_rate_cluster),
        "episodes_with_collision": s.episodes_with_collision,
        "episodes_with_collision_ci95": pair(s.episodes_with_collision_ci),
        "min_separation": { "p1": p1, "p5": p5, "p50": p50 },
        "tracking_error": { "median": s.tracking_median, "p95": s.tracking_p95 },
        "fallback_steps": s.outcomes.fallback,
        "planner": planner,
    })
}

/// Writes `files` into a fresh temporary directory beside `dir`, then moves them into
/// place: the directory itself if `dir` does not exist, else file by file.
fn write_dir(dir: &Path, files: &[(&str, String)]) -> Result<()> {
    let name = dir
        .file_name()
        .ok_or_else(|| anyhow!("--out {}: not a directory name", dir.display()))?
        .to_string_lossy()
        .into_owned();
    let parent = match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).with_context(|| format!("creating {}", parent.display()))?;
    let tmp = parent.join(format!(".{name}.tmp-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    let written = (|| -> Result<()> {
        for (f, text) in files {
            std::fs::write(tmp.join(f), text)
                .with_context(|| format!("writing {}", tmp.join(f).display()))?;
        }
        if dir.exists() {
            for (f, _) in files {
                std::fs::rename(tmp.join(f), dir.join(f))
                    .with_context(|| format!("writing {}", dir.join(f).display()))?;
            }
            std::fs::remove_dir(&tmp).with_context(|| format!("removing {}", tmp.display()))?;
        } else {
            std::fs::rename(&tmp, dir).with_context(|| format!("writing {}", dir.display()))?;
        }
        Ok(())
    })();
    if written.is_err() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    written
}
