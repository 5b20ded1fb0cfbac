//! `thaus campaign SCENARIO.toml --runs N --seed S [--threads T] [--shard I/K]
//! [--controller NAME]... [--force] [--resume] --out DIR`: N closed-loop episodes of a
//! scenario per controller, in parallel (the engine is `thaus_sim::campaign`, whose docs
//! give the seed derivation, the sharding rule and the statistics); and
//! `thaus campaign merge --out DIR SHARD_DIR...`: the shards of one campaign pooled into
//! the results of the whole.
//!
//! Writes, once every episode has run:
//!
//! * `DIR/episodes.csv` — one row per (episode, controller), by episode then controller
//!   in file order: `episode,seed,controller,steps,collision_steps,
//!   structure_collision_steps,min_separation,tracking_median,tracking_p95,converged,
//!   budget,infeasible,failed,fallback_steps,no_estimate_steps,scp_iterations,
//!   qp_iterations,error` (`collision_steps` are the diver collisions,
//!   `structure_collision_steps` the rows at which the robot's disc touches a
//!   `[[world.obstacles]]` structure, 0 without any; `scp_iterations` and
//!   `qp_iterations` the planner's SCP and interior-point iterations over the episode,
//!   its effort in numbers that do not depend on the machine). A function of (scenario, S, k) alone: bit-for-bit the same
//!   for any `--threads`, and the rows of the K shards `--shard 1/K` … `--shard K/K`
//!   together, sorted by episode, are the unsharded file's rows.
//! * `DIR/timing.csv` — the machine-dependent numbers: `episode,controller,wall_time_us,
//!   planned_steps,solve_time_median_us,solve_time_p99_us,solve_time_max_us`.
//! * `DIR/summary.json` — the campaign (`scenario`, `scenario_sha256`, `runs`, `seed`,
//!   `shard`, `collision_radius`, `wall_time_s`, …) and under `controllers.NAME`:
//!   `collision_step_rate` with `collision_step_rate_ci95` (Wilson, steps as independent)
//!   and `collision_step_rate_ci95_episode` (cluster-robust over episodes),
//!   `episodes_with_collision` with `episodes_with_collision_ci95` (Clopper–Pearson),
//!   the same five for the structures (`structure_collision_steps`,
//!   `structure_collision_step_rate` with `…_ci95` and `…_ci95_episode`,
//!   `episodes_with_structure_collision` with `…_ci95`),
//!   `min_separation` {`p1`, `p5`, `p50`}, `tracking_error` {`median`, `p95`}, and
//!   `planner` (outcome counts, `scp_iterations` and `qp_iterations` summed over the
//!   planned steps, and `solve_time_us` {`median`, `p99`, `max`}; null for a controller
//!   that does not plan).
//! * `DIR/records.jsonl` — every job's measures in full (see `journal.rs`): what
//!   `campaign merge` pools.
//!
//! `DIR` is checked before any episode runs, and every file is written into one
//! temporary directory beside it that is renamed onto `DIR` at the end (see `out.rs`).
//! While the campaign runs, that directory holds `journal.jsonl`, to which every
//! finished job is appended as it finishes; after SIGINT, SIGTERM or a crash,
//! `--resume` with the same arguments goes on from it, and the result is bit for bit
//! the uninterrupted one.
//!
//! Progress and an estimated time to completion go to standard error (hidden when it
//! is not a terminal).

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, Subcommand};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde_json::{Map, Value, json};
use thaus::sim::campaign::{
    Campaign, CampaignSettings, ControllerSummary, MAX_EPISODES, MAX_THREADS, RunControl, Shard,
    episode_count, finite, run_campaign_with,
};
use thaus::sim::merge::{ShardRecords, merge_shards};
use thaus::sim::summarize_campaign;

use crate::journal::{self, Header};
use crate::out::{Staged, Temp};

/// How to spread a campaign over shards and pool them (shown by `--help`).
const SHARDING_HELP: &str = "\
Sharding: `--shard I/K` (1 <= I <= K) runs the episodes k with k mod K = I - 1. Run the K \
shards anywhere, each into its own --out, then pool them with
    thaus campaign merge --out DIR SHARD_DIR...
which checks that the shards are of the same scenario file (by content hash), seed, runs \
and controllers, disjoint and complete (naming any missing shard), and recomputes every \
statistic from the pooled episodes: the result is the unsharded campaign's.

On one machine, with GNU parallel:
    parallel thaus campaign S.toml --runs 1000 --seed 7 --threads 1 --shard {}/4 \\
        --out shard{} ::: 1 2 3 4
    thaus campaign merge --out all shard1 shard2 shard3 shard4

As a Slurm job array (one task per shard, numbered from 1):
    #SBATCH --array=1-4
    thaus campaign S.toml --runs 1000 --seed 7 --threads \"$SLURM_CPUS_PER_TASK\" \\
        --shard \"$SLURM_ARRAY_TASK_ID/4\" --out \"shard$SLURM_ARRAY_TASK_ID\"
then, once the array is done: thaus campaign merge --out all shard1 shard2 shard3 shard4

Interrupted (SIGINT, SIGTERM, a crash or a job's time limit), a campaign keeps its \
finished episodes in a journal beside --out; the same command with --resume goes on \
from it.";

/// `thaus campaign`: the arguments of a campaign, or `merge`.
#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, after_long_help = SHARDING_HELP)]
pub struct CampaignCommand {
    /// Pool shards.
    #[command(subcommand)]
    pub merge: Option<MergeCommand>,
    /// The campaign.
    #[command(flatten)]
    pub run: Option<CampaignArgs>,
}

/// `thaus campaign merge`.
#[derive(Debug, Subcommand)]
pub enum MergeCommand {
    /// Pool the shard directories of one campaign into the results of the whole:
    /// episodes.csv, timing.csv, summary.json and records.jsonl, every statistic
    /// recomputed from the pooled episodes.
    Merge(MergeArgs),
}

/// Arguments of `thaus campaign merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// Output directory; an existing non-empty one is refused unless --force.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an existing non-empty --out as a whole.
    #[arg(long)]
    pub force: bool,
    /// The --out directories of the shards (each with its records.jsonl).
    #[arg(required = true, value_name = "SHARD_DIR")]
    pub shards: Vec<PathBuf>,
}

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
    /// Run only shard I of K (1 <= I <= K): the episodes k with k mod K = I - 1.
    #[arg(long, value_name = "I/K", value_parser = parse_shard)]
    pub shard: Option<Shard>,
    /// A `[[controllers]]` entry to run; repeat for several (default: all, file order).
    #[arg(long = "controller")]
    pub controllers: Vec<String>,
    /// Output directory, checked before any episode runs: created (with its parents) if
    /// missing; an existing non-empty one is refused unless --force.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an existing non-empty --out as a whole (never mixing old and new files),
    /// and discard an interrupted campaign's journal there.
    #[arg(long, conflicts_with = "resume")]
    pub force: bool,
    /// Go on with the interrupted campaign whose journal is beside --out (the same
    /// scenario file, --seed, --runs, --shard and controllers; any other is refused).
    #[arg(long)]
    pub resume: bool,
}

/// The journal's name inside the temporary directory.
const JOURNAL: &str = "journal.jsonl";
/// The exit status after SIGINT or SIGTERM (128 + SIGINT, as a shell reports it).
const INTERRUPTED: u8 = 130;

fn parse_shard(s: &str) -> Result<Shard, String> {
    Shard::parse(s).map_err(|e| e.to_string())
}

/// Runs `thaus campaign` or `thaus campaign merge`; `Some(status)` for an interrupted
/// campaign.
pub fn command(cmd: &CampaignCommand) -> Result<Option<u8>> {
    match (&cmd.merge, &cmd.run) {
        (Some(MergeCommand::Merge(m)), _) => merge(m).map(|()| None),
        (None, Some(args)) => campaign(args),
        (None, None) => bail!(
            "thaus campaign: give a scenario file and --runs, --seed, --out, or `merge` (see --help)"
        ),
    }
}

/// Runs the command; `Some(status)` when a signal stopped it (the journal is kept).
pub fn campaign(args: &CampaignArgs) -> Result<Option<u8>> {
    let scenario = thaus::scenario::load(&args.scenario)?;
    // The content hash that ties the journal and the shards to this very file.
    let bytes = std::fs::read(&args.scenario)
        .with_context(|| format!("reading {}", args.scenario.display()))?;
    let cl = crate::closed_loop(&scenario, &args.scenario)?;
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
    let header = Header {
        scenario_sha256: journal::sha256_hex(&bytes),
        scenario: scenario.name.clone(),
        file: args.scenario.display().to_string(),
        runs: settings.runs,
        seed: settings.seed,
        shard: settings.shard,
        controllers: names.clone(),
        steps_per_episode: cl.world.steps,
        dt: cl.world.dt,
        collision_radius: settings.collision_radius,
    };
    let staged = Staged::prepare(
        "--out",
        &args.out,
        args.force,
        Temp::Journal {
            resume: args.resume,
        },
    )?;
    let journal_path = staged.path().join(JOURNAL);
    let done = if staged.resumed() {
        let r = journal::read(&journal_path)
            .with_context(|| format!("--resume: the journal of --out {}", args.out.display()))?;
        if let Some(why) = header.mismatch(&r.header, true) {
            // `staged` was reused: dropping it keeps the other campaign's journal.
            bail!(
                "--resume: the journal {} is of another campaign: {why}; resume that one \
                 with its own arguments, or pass --force (without --resume) to discard it",
                journal_path.display()
            );
        }
        // A crash may have cut the last line: drop it before appending.
        std::fs::OpenOptions::new()
            .write(true)
            .open(&journal_path)
            .and_then(|f| f.set_len(r.complete_len))
            .with_context(|| format!("truncating {}", journal_path.display()))?;
        r.episodes
    } else {
        if args.resume {
            bail!(
                "--resume: no interrupted campaign's journal beside --out {} (run without \
                 --resume to start it)",
                args.out.display()
            );
        }
        staged.write(JOURNAL, journal::header_line(&header).as_bytes())?;
        Vec::new()
    };
    let file = std::fs::OpenOptions::new()
        .append(true)
        .open(&journal_path)
        .with_context(|| format!("opening {}", journal_path.display()))?;
    let file = Mutex::new(file);
    let journal_error: Mutex<Option<std::io::Error>> = Mutex::new(None);

    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // A second signal while the running jobs finish ends the process at once (the
        // journal already holds every finished job).
        signal_hook::flag::register_conditional_shutdown(
            sig,
            i32::from(INTERRUPTED),
            Arc::clone(&stop),
        )
        .and_then(|_| signal_hook::flag::register(sig, Arc::clone(&stop)))
        .context("installing the SIGINT/SIGTERM handler")?;
    }

    let jobs = episodes * names.len() as u64;
    let resumed = done.len() as u64;
    let bar = ProgressBar::with_draw_target(Some(jobs), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template(
            "[{elapsed_precise}] {bar:30} {pos}/{len} episodes × controllers, ETA {eta}",
        )
        .map_err(|e| anyhow!("progress template: {e}"))?,
    );
    bar.set_position(resumed);
    let finished = AtomicU64::new(resumed);
    let on_result = |e: &thaus::sim::EpisodeResult| {
        let line = journal::record_line(e, &names);
        // One write of one line: a crash cuts at most the last record.
        let written = file
            .lock()
            .map_err(|_| std::io::Error::other("journal lock poisoned"))
            .and_then(|mut f| f.write_all(line.as_bytes()));
        if let Err(err) = written {
            if let Ok(mut slot) = journal_error.lock() {
                slot.get_or_insert(err);
            }
            stop.store(true, Ordering::SeqCst);
        }
        finished.fetch_add(1, Ordering::Relaxed);
        bar.inc(1);
    };
    let result = run_campaign_with(
        &cl.world,
        &names,
        |n| cl.controller(Some(n)),
        &settings,
        RunControl {
            done,
            on_result: &on_result,
            stop: &stop,
        },
    );
    bar.finish_and_clear();
    let c = result?;
    if let Some(err) = journal_error.lock().ok().and_then(|mut e| e.take()) {
        return Err(anyhow!(err).context(format!("writing {}", journal_path.display())));
    }
    if !c.is_complete() {
        let n = finished.load(Ordering::Relaxed);
        let path = staged.keep();
        eprintln!(
            "interrupted: {n} of {jobs} jobs (episode × controller) are done and kept in {}; \
             continue with: {}",
            path.join(JOURNAL).display(),
            resume_command()
        );
        return Ok(Some(INTERRUPTED));
    }
    let wall_time = c.wall_time.as_secs_f64();
    write_results(staged, &header, &c, settings.threads, wall_time)?;
    print_brief(&args.out, &c, wall_time)?;
    Ok(None)
}

/// This process's command line with `--resume` (once), quoted for a POSIX shell.
fn resume_command() -> String {
    let mut args: Vec<String> = std::env::args().collect();
    if let Some(first) = args.first_mut() {
        *first = "thaus".into();
    }
    if !args.iter().any(|a| a == "--resume") {
        args.push("--resume".into());
    }
    args.iter()
        .map(|a| {
            if !a.is_empty()
                && a.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c))
            {
                a.clone()
            } else {
                format!("'{}'", a.replace('\'', r"'\''"))
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// Writes episodes.csv, timing.csv, summary.json and records.jsonl of the complete
/// campaign `c` into `staged`, and makes them visible.
fn write_results(
    staged: Staged,
    header: &Header,
    c: &Campaign,
    threads: Option<usize>,
    wall_time_s: f64,
) -> Result<()> {
    let summaries = summarize_campaign(c);
    let mut controllers = Map::new();
    for s in &summaries {
        controllers.insert(s.name.clone(), controller_json(s)?);
    }
    let summary = json!({
        "scenario": header.scenario,
        "file": header.file,
        "scenario_sha256": header.scenario_sha256,
        "runs": header.runs,
        "seed": header.seed,
        "shard": header.shard.to_string(),
        "episodes": episode_count(header.runs, header.shard),
        "threads": threads,
        "steps_per_episode": header.steps_per_episode,
        "dt": header.dt,
        "collision_radius": header.collision_radius,
        "wall_time_s": wall_time_s,
        "seed_derivation": "episode k runs the world seed splitmix64(S, k): the (k+1)-th output of SplitMix64 started at state S",
        "intervals": "collision_step_rate_ci95: Wilson score, steps as independent (too narrow when collisions cluster); collision_step_rate_ci95_episode: cluster-robust normal interval over episodes; episodes_with_collision_ci95: Clopper-Pearson, whose upper bound also bounds the step rate",
        "controllers": Value::Object(controllers),
    });
    let mut summary_text = serde_json::to_string_pretty(&summary)?;
    summary_text.push('\n');
    staged.write("episodes.csv", &c.episodes_csv()?)?;
    staged.write("timing.csv", &c.timing_csv())?;
    staged.write("summary.json", summary_text.as_bytes())?;
    staged.write("records.jsonl", &journal::records_file(header, &c.episodes))?;
    let j = staged.path().join(JOURNAL);
    if j.exists() {
        std::fs::remove_file(&j).with_context(|| format!("removing {}", j.display()))?;
    }
    staged.commit()
}

/// The one line on standard output: where the results are and the headline numbers.
fn print_brief(out: &Path, c: &Campaign, wall_time_s: f64) -> Result<()> {
    let mut brief = Map::new();
    for s in summarize_campaign(c) {
        let f = |k: &str, x: f64| finite(|| format!("{}: {k}", s.name), x);
        brief.insert(
            s.name.clone(),
            json!({
                "collision_step_rate": f("collision_step_rate", s.collision_step_rate)?,
                "ci95": [s.collision_step_rate_wilson.0, s.collision_step_rate_wilson.1],
                "episodes_with_collision": s.episodes_with_collision,
                "structure_collision_steps": s.structure_collision_steps,
                "tracking_median": f("tracking_median", s.tracking_median)?,
            }),
        );
    }
    println!(
        "{}",
        serde_json::to_string(&json!({
            "out": out.display().to_string(),
            "episodes": episode_count(c.settings.runs, c.settings.shard),
            "wall_time_s": wall_time_s,
            "controllers": brief,
        }))?
    );
    Ok(())
}

/// `thaus campaign merge`: checks the shards and pools their records.
pub fn merge(args: &MergeArgs) -> Result<()> {
    let staged = Staged::prepare("--out", &args.out, args.force, Temp::Private)?;
    let mut parts: Vec<(PathBuf, journal::Records)> = Vec::new();
    for dir in &args.shards {
        let path = dir.join("records.jsonl");
        let r = journal::read(&path).with_context(|| {
            format!(
                "{}: not a finished campaign shard (its records.jsonl)",
                dir.display()
            )
        })?;
        parts.push((dir.clone(), r));
    }
    let mut wall_time_s = 0.0;
    for (dir, _) in &parts {
        let s: Value = std::fs::read_to_string(dir.join("summary.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or(Value::Null);
        wall_time_s += s["wall_time_s"].as_f64().unwrap_or(0.0);
    }
    let shards = parts
        .into_iter()
        .map(|(dir, r)| ShardRecords {
            label: dir.display().to_string(),
            id: r.header,
            episodes: r.episodes,
        })
        .collect();
    let (whole, c) = merge_shards(shards)?;
    write_results(staged, &whole, &c, None, wall_time_s)?;
    print_brief(&args.out, &c, wall_time_s)
}

fn controller_json(s: &ControllerSummary) -> Result<Value> {
    let f = |k: &str, x: f64| finite(|| format!("summary.json: controllers.{}.{k}", s.name), x);
    let pair = |k: &str, p: (f64, f64)| -> Result<Value> { Ok(json!([f(k, p.0)?, f(k, p.1)?])) };
    if s.episodes == 0 {
        bail!(
            "controller {}: all {} of its episodes failed, so none of its statistics \
             exists",
            s.name,
            s.episodes_failed
        );
    }
    let [p1, p5, p50] = s.min_separation_percentiles;
    let planner = s
        .solve_time_us
        .map(|t| crate::run::planner_json(&s.outcomes, Some(t)));
    Ok(json!({
        "episodes": s.episodes,
        "episodes_failed": s.episodes_failed,
        "steps": s.steps,
        "collision_steps": s.collision_steps,
        "collision_step_rate": f("collision_step_rate", s.collision_step_rate)?,
        "collision_step_rate_ci95": pair("collision_step_rate_ci95", s.collision_step_rate_wilson)?,
        "collision_step_rate_ci95_episode": pair("collision_step_rate_ci95_episode", s.collision_step_rate_cluster)?,
        "episodes_with_collision": s.episodes_with_collision,
        "episodes_with_collision_ci95": pair("episodes_with_collision_ci95", s.episodes_with_collision_ci)?,
        "structure_collision_steps": s.structure_collision_steps,
        "structure_collision_step_rate": f("structure_collision_step_rate", s.structure_collision_step_rate)?,
        "structure_collision_step_rate_ci95": pair("structure_collision_step_rate_ci95", s.structure_collision_step_rate_wilson)?,
        "structure_collision_step_rate_ci95_episode": pair("structure_collision_step_rate_ci95_episode", s.structure_collision_step_rate_cluster)?,
        "episodes_with_structure_collision": s.episodes_with_structure_collision,
        "episodes_with_structure_collision_ci95": pair("episodes_with_structure_collision_ci95", s.episodes_with_structure_collision_ci)?,
        "min_separation": {
            "p1": f("min_separation.p1", p1)?,
            "p5": f("min_separation.p5", p5)?,
            "p50": f("min_separation.p50", p50)?,
        },
        "tracking_error": {
            "median": f("tracking_error.median", s.tracking_median)?,
            "p95": f("tracking_error.p95", s.tracking_p95)?,
        },
        "fallback_steps": s.outcomes.fallback,
        "planner": planner,
    }))
}
