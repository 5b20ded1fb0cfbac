//! Monte-Carlo campaigns: many closed-loop episodes of one world, in parallel, with
//! reproducible seeds, sharding, and the safety statistics of a campaign.
//!
//! # Seeds
//!
//! Episode k of a campaign with seed S runs the world with the seed
//! [`episode_seed`]`(S, k)` = the (k + 1)-th output of SplitMix64 started at state S:
//! z = S + (k + 1)·0x9E3779B97F4A7C15 (wrapping), then the SplitMix64 finaliser
//! z ← (z ⊕ z≫30)·0xBF58476D1CE4E5B9, z ← (z ⊕ z≫27)·0x94D049BB133111EB, z ⊕ z≫31.
//! It depends on (S, k) alone — not on the thread count, the shard or the order in
//! which episodes run — and consecutive k give well-mixed, distinct seeds. Every
//! controller of episode k sees the same seed (common random numbers: the same truth
//! noise and sensor noise sequences), so the controllers are compared on paired
//! episodes.
//!
//! # Parallelism and sharding
//!
//! Each (episode, controller) pair is one job with its own freshly built controller, so
//! no state crosses jobs; rayon runs the jobs and collects them in (episode, controller)
//! order, which makes the results bit-for-bit identical for any number of threads.
//! Shard I of K ([`Shard`], numbered 1..=K) runs the episodes k ∈ [0, N) with
//! k ≡ I − 1 (mod K): the union of the K shards' rows, sorted by episode, is exactly the
//! unsharded campaign, so a large campaign can be spread over machines by any batch
//! scheduler.
//!
//! # Interruption
//!
//! [`run_campaign_with`] hands every finished job to a callback as it finishes (a
//! journal can stream them to disk), skips the jobs of an earlier, interrupted run, and
//! starts no new job once its stop flag is set. Since a job depends on (S, k, controller)
//! alone, a campaign pieced together from several interrupted runs is the uninterrupted
//! one.
//!
//! # Measures (per episode and controller, from the truth)
//!
//! Rows k = 1..=steps are judged (row 0 is the initial state, before any command):
//! a *collision step* is a row whose true centre distance to some diver is below the
//! combined radius R; a *structure collision step* one at which the robot's disc touches
//! a static structure of the world (the signed distance of its true centre below the
//! robot radius, [`WorldConfig::robot_radius`]), counted apart and with the same three
//! intervals; the *minimum separation* is the smallest such distance; the
//! *tracking error* is ‖p_k − g_k‖ with g_k the goal of [`GoalGeometry`] on the true
//! diver. Planner outcomes, solve times and controller statuses are counted over every
//! row k = 0..=steps at which the controller ran (the trajectory's planner records).
//!
//! # Statistics ([`summarize_campaign`])
//!
//! `collision_step_rate` p̂ = Σ collision steps / Σ steps, with
//! * the Wilson score interval on the pooled steps ([`wilson`]). Steps of one episode are
//!   correlated (a robot inside the disc at k is likely inside at k + 1), so this interval
//!   treats them as independent and is too narrow when collisions cluster;
//! * the episode-level (cluster-robust) interval: p̂ ± z·se with the ratio-estimator
//!   standard error se² = Σ_e (c_e − p̂·n_e)² / (n̄² E (E − 1)) over the E episodes — the
//!   one to quote when collisions occur;
//! * `episodes_with_collision` with its exact Clopper–Pearson interval
//!   ([`clopper_pearson`]). Since an episode's step rate c/n ≤ 1{c > 0}, the upper bound
//!   of this interval is also a (conservative) upper bound of the step rate that holds
//!   even when no collision was seen.
//!
//! Percentiles use linear interpolation between order statistics (type 7).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use nalgebra::Vector2;
use rayon::prelude::*;
use statrs::distribution::{Beta, ContinuousCDF, Normal};
use thaus_core::InputError;
use thaus_core::validate::{out_of_range, positive};

use crate::{
    ControlStatus, Controller, GoalGeometry, PlanOutcome, SimError, Trajectory, WorldConfig, run,
};

/// The seed of episode `episode` of a campaign with seed `seed`: the (episode + 1)-th
/// output of SplitMix64 started at `seed` (see the module docs).
pub fn episode_seed(seed: u64, episode: u64) -> u64 {
    let mut z = seed.wrapping_add(episode.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Shard `index` of `count`: the episodes k with k ≡ index (mod count). `index` is
/// 0-based; on the command line and in files a shard is written 1-based, `index + 1`/`count`
/// ([`Shard::parse`], [`std::fmt::Display`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// The 0-based index, in [0, K).
    pub index: u64,
    /// K ≥ 1.
    pub count: u64,
}

impl Shard {
    /// The whole campaign (0/1).
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `I/K` with 1 ≤ I ≤ K, numbered from 1 as cargo-nextest's
    /// `--partition count:I/K` (and a Slurm job array `--array=1-K`) number them: shard
    /// `I/K` holds the episodes k with k mod K = I − 1. The error names `--shard`, the
    /// value and what is wrong with it.
    ///
    /// # Errors
    ///
    /// `InputError::Invalid` naming `--shard`, with the text, when it is not `I/K`, I or K is not a
    /// whole number, K is 0, or I is not in 1..=K.
    pub fn parse(text: &str) -> Result<Self, InputError> {
        let bad = |reason: &str| InputError::Invalid {
            field: "--shard".into(),
            value: text.to_owned(),
            reason: reason.to_owned(),
        };
        let (i, k) = text
            .split_once('/')
            .ok_or_else(|| bad("expected I/K with 1 <= I <= K, e.g. 1/4"))?;
        let i: u64 = i
            .trim()
            .parse()
            .map_err(|_| bad("I in I/K is not a whole number"))?;
        let count: u64 = k
            .trim()
            .parse()
            .map_err(|_| bad("K in I/K is not a whole number"))?;
        if count == 0 {
            return Err(bad("the shard count K in I/K must be at least 1"));
        }
        if i == 0 || i > count {
            return Err(bad(
                "I in I/K must be between 1 and K (shards are numbered from 1)",
            ));
        }
        let s = Shard {
            index: i - 1,
            count,
        };
        s.validate()?;
        Ok(s)
    }

    /// K ≥ 1 and I < K (the 0-based index).
    ///
    /// # Errors
    ///
    /// `InputError::Invalid` naming `--shard` when `count` is 0 or `index` is not below `count`.
    pub fn validate(&self) -> Result<(), InputError> {
        if self.count == 0 {
            return Err(InputError::Invalid {
                field: "--shard".into(),
                value: format!("{}/0", self.index + 1),
                reason: "the shard count K in I/K must be at least 1".into(),
            });
        }
        if self.index >= self.count {
            return Err(InputError::Invalid {
                field: "--shard".into(),
                value: self.to_string(),
                reason: "I in I/K must be between 1 and K (shards are numbered from 1)".into(),
            });
        }
        Ok(())
    }

    /// Whether episode `k` belongs to this shard.
    pub fn contains(&self, k: u64) -> bool {
        k % self.count == self.index
    }
}

impl std::fmt::Display for Shard {
    /// `I/K`, 1-based, as [`Shard::parse`] reads it.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index + 1, self.count)
    }
}

/// What a campaign runs and how it judges.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CampaignSettings {
    /// Episodes N of the whole campaign (≥ 1); a shard runs its part of 0..N.
    pub runs: u64,
    /// The campaign seed S.
    pub seed: u64,
    /// Which part of the campaign to run.
    pub shard: Shard,
    /// Worker threads; `None` uses rayon's default (one per core).
    pub threads: Option<usize>,
    /// Combined collision radius R (m).
    pub collision_radius: f64,
    /// The goal the tracking error is measured against.
    pub goal: GoalGeometry,
}

impl CampaignSettings {
    /// Checks the numbers; errors name the CLI flag.
    ///
    /// # Errors
    ///
    /// `InputError::OutOfRange` naming `--runs` when `runs` is 0 or `--threads` when `threads` is
    /// `Some(0)`; `InputError::Invalid` naming `--shard` for a bad shard (see `Shard::validate`);
    /// `InputError::NotFinite` or `InputError::OutOfRange` naming `collision_radius` when it is not
    /// finite or ≤ 0.
    pub fn validate(&self) -> Result<(), InputError> {
        if self.runs == 0 {
            return Err(out_of_range("--runs", 0.0, ">= 1"));
        }
        self.shard.validate()?;
        if self.threads == Some(0) {
            return Err(out_of_range("--threads", 0.0, ">= 1"));
        }
        positive("collision_radius", self.collision_radius)?;
        Ok(())
    }
}

/// Steps per planner outcome and per controller status.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct OutcomeCounts {
    /// Planner steps that converged.
    pub converged: u64,
    /// Planner steps that ran out of budget (best feasible plan applied).
    pub budget: u64,
    /// Planner steps without a feasible plan (flagged fallback applied).
    pub infeasible: u64,
    /// Planner steps that failed (brake applied).
    pub failed: u64,
    /// Steps the controller flagged as a fallback ([`ControlStatus::Fallback`]).
    pub fallback: u64,
    /// Steps without beliefs yet ([`ControlStatus::NoEstimate`]).
    pub no_estimate: u64,
    /// SCP iterations over the planned steps: the planner's effort in a number that does
    /// not depend on the machine.
    pub scp_iterations: u64,
    /// Interior-point iterations over the planned steps (all their subproblems).
    pub qp_iterations: u64,
}

impl OutcomeCounts {
    fn add(&mut self, o: &OutcomeCounts) {
        self.converged += o.converged;
        self.budget += o.budget;
        self.infeasible += o.infeasible;
        self.failed += o.failed;
        self.fallback += o.fallback;
        self.no_estimate += o.no_estimate;
        self.scp_iterations += o.scp_iterations;
        self.qp_iterations += o.qp_iterations;
    }

    /// The count of planner outcome `o`.
    pub fn of(&self, o: PlanOutcome) -> u64 {
        match o {
            PlanOutcome::Converged => self.converged,
            PlanOutcome::BudgetExceeded => self.budget,
            PlanOutcome::Infeasible => self.infeasible,
            PlanOutcome::Failed => self.failed,
        }
    }
}

/// The measures of one episode of one controller.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeMetrics {
    /// Rows judged (the world's steps).
    pub steps: usize,
    /// Rows with a true separation below R (diver collisions).
    pub collision_steps: usize,
    /// Rows at which the robot's disc touches a static structure
    /// ([`Trajectory::structure_clearance`] negative); 0 without structures.
    pub structure_collision_steps: usize,
    /// Smallest true separation over the judged rows (m).
    pub min_separation: f64,
    /// Tracking error per judged row (m).
    pub tracking_errors: Vec<f64>,
    /// Median of `tracking_errors`.
    pub tracking_median: f64,
    /// 95th percentile of `tracking_errors`.
    pub tracking_p95: f64,
    /// Planner outcomes and controller statuses over rows 0..=steps.
    pub outcomes: OutcomeCounts,
    /// Solve time of every planned row (µs); machine dependent.
    pub solve_times_us: Vec<f64>,
}

/// One (episode, controller) job of a campaign.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeResult {
    /// k.
    pub episode: u64,
    /// The world seed of episode k.
    pub seed: u64,
    /// Index into [`Campaign::controllers`].
    pub controller: usize,
    /// The measures, or the error that stopped the run (the campaign goes on).
    pub metrics: Result<EpisodeMetrics, String>,
    /// Wall time of the job; machine dependent.
    pub wall_time: Duration,
}

/// The results of a campaign (or of one shard of it).
#[derive(Debug, Clone, PartialEq)]
pub struct Campaign {
    /// The settings it ran with.
    pub settings: CampaignSettings,
    /// The controller names, in the order given.
    pub controllers: Vec<String>,
    /// One result per (episode, controller), by episode then controller.
    pub episodes: Vec<EpisodeResult>,
    /// Wall time of the whole campaign.
    pub wall_time: Duration,
}

/// The measures of a finished trajectory (see the module docs).
///
/// # Errors
/// The goal's reference diver is not in the log.
pub fn episode_metrics(
    traj: &Trajectory,
    goal: &GoalGeometry,
    radius: f64,
) -> Result<EpisodeMetrics, SimError> {
    let errors = goal.errors(traj)?;
    let n = traj.times.len();
    let mut collision_steps = 0;
    let mut min_separation = f64::INFINITY;
    for k in 1..n {
        let r = &traj.robot[k];
        let p = Vector2::new(r[0], r[1]);
        let d = traj
            .divers
            .iter()
            .map(|d| (p - d[k].state.xy()).norm())
            .fold(f64::INFINITY, f64::min);
        collision_steps += usize::from(d < radius);
        min_separation = min_separation.min(d);
    }
    // A world without structures logs no clearance, and has no structure collision.
    let structure_collision_steps = traj
        .structure_clearance
        .iter()
        .skip(1)
        .filter(|c| **c < 0.0)
        .count();
    let tracking_errors: Vec<f64> = errors.iter().skip(1).map(|e| e.0).collect();
    let mut sorted = tracking_errors.clone();
    sorted.sort_by(f64::total_cmp);
    let mut outcomes = OutcomeCounts::default();
    let mut solve_times_us = Vec::new();
    // Every planning step counts, row 0's too: the outcome log is of the planner's work.
    for (s, p) in traj.status.iter().zip(&traj.planner) {
        outcomes.fallback += u64::from(*s == ControlStatus::Fallback);
        outcomes.no_estimate += u64::from(*s == ControlStatus::NoEstimate);
        if let Some(p) = p {
            match p.outcome {
                PlanOutcome::Converged => outcomes.converged += 1,
                PlanOutcome::BudgetExceeded => outcomes.budget += 1,
                PlanOutcome::Infeasible => outcomes.infeasible += 1,
                _ => outcomes.failed += 1,
            }
            outcomes.scp_iterations += p.iterations as u64;
            outcomes.qp_iterations += u64::from(p.qp_iterations);
            solve_times_us.push(p.solve_time.as_secs_f64() * 1e6);
        }
    }
    Ok(EpisodeMetrics {
        steps: n.saturating_sub(1),
        collision_steps,
        structure_collision_steps,
        min_separation,
        tracking_median: percentile(&sorted, 50.0),
        tracking_p95: percentile(&sorted, 95.0),
        tracking_errors,
        outcomes,
        solve_times_us,
    })
}

/// Runs a campaign: for every episode k of `settings.shard` and every controller of
/// `controllers`, a fresh controller from `factory(name)` runs `world` with the seed
/// [`episode_seed`]`(settings.seed, k)`. `progress` is called once per finished job
/// (from worker threads).
///
/// A job whose run fails (a diverging truth, a failing filter) is recorded with its
/// error and the campaign goes on; it never panics on bad input.
///
/// # Errors
/// Bad settings, a world that does not validate, or a controller the factory cannot
/// build (checked once per controller before any episode runs).
pub fn run_campaign<F>(
    world: &WorldConfig,
    controllers: &[String],
    factory: F,
    settings: &CampaignSettings,
    progress: &(dyn Fn() + Sync),
) -> Result<Campaign, SimError>
where
    F: Fn(&str) -> Result<Box<dyn Controller>, SimError> + Sync,
{
    let never = AtomicBool::new(false);
    run_campaign_with(
        world,
        controllers,
        factory,
        settings,
        RunControl {
            done: Vec::new(),
            on_result: &|_| progress(),
            stop: &never,
        },
    )
}

/// What a long campaign is given and told while it runs ([`run_campaign_with`]).
pub struct RunControl<'a> {
    /// Jobs finished by an earlier, interrupted run of the same campaign: not run again,
    /// and part of the result.
    pub done: Vec<EpisodeResult>,
    /// Called with every newly finished job, from worker threads, as it finishes.
    pub on_result: &'a (dyn Fn(&EpisodeResult) + Sync),
    /// Once set, no further job starts; the jobs already running finish and are kept.
    pub stop: &'a AtomicBool,
}

/// [`run_campaign`] with a journal's hooks: `control.done` jobs are taken as they are,
/// every other job of the shard runs and is handed to `control.on_result`, and once
/// `control.stop` is set the remaining jobs are left out. The result holds the jobs that
/// finished (done and new), by episode then controller; it is the whole shard exactly
/// when [`Campaign::is_complete`].
///
/// # Errors
/// As [`run_campaign`]; also a `done` job that is not of this shard or controller list.
pub fn run_campaign_with<F>(
    world: &WorldConfig,
    controllers: &[String],
    factory: F,
    settings: &CampaignSettings,
    control: RunControl<'_>,
) -> Result<Campaign, SimError>
where
    F: Fn(&str) -> Result<Box<dyn Controller>, SimError> + Sync,
{
    settings.validate()?;
    world.validate()?;
    if controllers.is_empty() {
        return Err(InputError::Invalid {
            field: "--controller".into(),
            value: "[]".into(),
            reason: "at least one controller is needed".into(),
        }
        .into());
    }
    for c in controllers {
        factory(c)?;
    }
    let nc = controllers.len() as u64;
    let jobs = episode_count(settings.runs, settings.shard) * nc;
    let mut done = std::collections::HashSet::new();
    for e in &control.done {
        if !settings.shard.contains(e.episode)
            || e.episode >= settings.runs
            || e.controller >= controllers.len()
            || !done.insert((e.episode, e.controller))
        {
            return Err(InputError::Invalid {
                field: "journal".into(),
                value: format!("episode {} controller {}", e.episode, e.controller),
                reason: "not a job of this campaign, or recorded twice".into(),
            }
            .into());
        }
    }
    let start = Instant::now();
    let job = |j: u64| -> Option<EpisodeResult> {
        let k = settings.shard.index + settings.shard.count * (j / nc);
        let c = (j % nc) as usize;
        if done.contains(&(k, c)) || control.stop.load(Ordering::SeqCst) {
            return None;
        }
        let seed = episode_seed(settings.seed, k);
        let t = Instant::now();
        let metrics = factory(&controllers[c]).and_then(|mut ctl| {
            let mut w = world.clone();
            w.seed = seed;
            let traj = run(&w, ctl.as_mut())?;
            episode_metrics(&traj, &settings.goal, settings.collision_radius)
        });
        let r = EpisodeResult {
            episode: k,
            seed,
            controller: c,
            metrics: metrics.map_err(|e| e.to_string()),
            wall_time: t.elapsed(),
        };
        (control.on_result)(&r);
        Some(r)
    };
    let new: Vec<Option<EpisodeResult>> = match settings.threads {
        None => (0..jobs).into_par_iter().map(job).collect(),
        Some(t) => rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .map_err(|e| InputError::Invalid {
                field: "--threads".into(),
                value: t.to_string(),
                reason: e.to_string(),
            })?
            .install(|| (0..jobs).into_par_iter().map(job).collect()),
    };
    let mut episodes = control.done;
    episodes.extend(new.into_iter().flatten());
    episodes.sort_by_key(|e| (e.episode, e.controller));
    Ok(Campaign {
        settings: *settings,
        controllers: controllers.to_vec(),
        episodes,
        wall_time: start.elapsed(),
    })
}

/// The most episodes one invocation (one shard) runs: every episode's row is kept until
/// the end (`thaus campaign` and the Python package refuse more).
pub const MAX_EPISODES: u64 = 1_000_000;
/// The most worker threads a campaign is given: each has its own stack, and far more than
/// cores only costs.
pub const MAX_THREADS: usize = 1024;

/// The number of episodes of `shard` among 0..runs.
pub fn episode_count(runs: u64, shard: Shard) -> u64 {
    if shard.count == 0 || shard.index >= runs {
        0
    } else {
        (runs - shard.index).div_ceil(shard.count)
    }
}

/// The header of [`Campaign::episodes_csv`].
pub const EPISODES_CSV_HEADER: &str = "episode,seed,controller,steps,collision_steps,structure_collision_steps,min_separation,tracking_median,tracking_p95,converged,budget,infeasible,failed,fallback_steps,no_estimate_steps,scp_iterations,qp_iterations,error";

/// The header of [`Campaign::timing_csv`].
pub const TIMING_CSV_HEADER: &str = "episode,controller,wall_time_us,planned_steps,solve_time_median_us,solve_time_p99_us,solve_time_max_us";

/// A result that is not a finite number where a file needs one: the writers refuse it
/// rather than write `NaN`, `inf` or a JSON `null`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{what} is {value}, not a finite number; nothing was written")]
pub struct NonFinite {
    /// What the number is (the column or key, with the episode and controller).
    pub what: String,
    /// The value.
    pub value: f64,
}

/// `x` if it is finite, else the error naming `what`.
///
/// # Errors
/// `x` is NaN or infinite.
pub fn finite(what: impl Fn() -> String, x: f64) -> Result<f64, NonFinite> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(NonFinite {
            what: what(),
            value: x,
        })
    }
}

/// The bytes of a CSV file written through the `csv` crate: a field holding the
/// delimiter, a quote or a line break is quoted, so no name or message can shift the
/// columns; every other field is written as it is given.
pub fn csv_bytes<R, I, F>(header: &str, rows: R) -> Vec<u8>
where
    R: IntoIterator<Item = I>,
    I: IntoIterator<Item = F>,
    F: AsRef<[u8]>,
{
    let mut w = csv::WriterBuilder::new()
        .flexible(false)
        .from_writer(Vec::new());
    // The header is written as raw bytes: it holds no field that needs quoting.
    let mut out = Vec::new();
    out.extend_from_slice(header.as_bytes());
    out.push(b'\n');
    for row in rows {
        // Writing to a Vec cannot fail, and every row has the header's field count
        // (checked by the tests that parse the files).
        let _ = w.write_record(row);
    }
    match w.into_inner() {
        Ok(body) => out.extend_from_slice(&body),
        Err(e) => out.extend_from_slice(e.into_inner().get_ref()),
    }
    out
}

impl Campaign {
    /// Whether every job of the shard is in [`Campaign::episodes`] (false after a stop).
    pub fn is_complete(&self) -> bool {
        self.episodes.len() as u64
            == episode_count(self.settings.runs, self.settings.shard)
                * self.controllers.len() as u64
    }

    /// `episodes.csv`: one row per (episode, controller), by episode then controller,
    /// with every measure that is a function of the seed alone — bit-for-bit the same
    /// for any thread count, and the union of the shards' rows is the unsharded file.
    /// Numbers are written in Rust's shortest round-trip form. A failed job has empty
    /// measures and its error in `error`. A controller name or an error holding a comma,
    /// a quote or a line break is quoted (RFC 4180), so the columns never shift.
    ///
    /// # Errors
    /// A measure of a job that ran is not finite.
    pub fn episodes_csv(&self) -> Result<Vec<u8>, NonFinite> {
        let mut rows = Vec::with_capacity(self.episodes.len());
        for e in &self.episodes {
            let name = &self.controllers[e.controller];
            let mut row = vec![e.episode.to_string(), e.seed.to_string(), name.clone()];
            match &e.metrics {
                Ok(m) => {
                    let o = &m.outcomes;
                    let num = |col: &str, x: f64| {
                        finite(
                            || format!("episodes.csv: {col} of episode {} of {name}", e.episode),
                            x,
                        )
                        .map(|x| x.to_string())
                    };
                    row.extend([
                        m.steps.to_string(),
                        m.collision_steps.to_string(),
                        m.structure_collision_steps.to_string(),
                        num("min_separation", m.min_separation)?,
                        num("tracking_median", m.tracking_median)?,
                        num("tracking_p95", m.tracking_p95)?,
                    ]);
                    row.extend(
                        [
                            o.converged,
                            o.budget,
                            o.infeasible,
                            o.failed,
                            o.fallback,
                            o.no_estimate,
                            o.scp_iterations,
                            o.qp_iterations,
                        ]
                        .map(|n| n.to_string()),
                    );
                    row.push(String::new());
                }
                Err(msg) => {
                    row.extend(std::iter::repeat_n(String::new(), 14));
                    row.push(msg.clone());
                }
            }
            rows.push(row);
        }
        Ok(csv_bytes(EPISODES_CSV_HEADER, rows))
    }

    /// `timing.csv`: the machine-dependent numbers of every job (wall time, solve-time
    /// statistics of its planned steps), kept out of `episodes.csv` so that file stays
    /// reproducible.
    pub fn timing_csv(&self) -> Vec<u8> {
        let rows = self.episodes.iter().map(|e| {
            let mut row = vec![
                e.episode.to_string(),
                self.controllers[e.controller].clone(),
                format!("{:.0}", e.wall_time.as_secs_f64() * 1e6),
            ];
            match &e.metrics {
                Ok(m) if !m.solve_times_us.is_empty() => {
                    let mut t = m.solve_times_us.clone();
                    t.sort_by(f64::total_cmp);
                    row.extend([
                        t.len().to_string(),
                        format!("{:.1}", percentile(&t, 50.0)),
                        format!("{:.1}", percentile(&t, 99.0)),
                        format!("{:.1}", t[t.len() - 1]),
                    ]);
                }
                _ => row.extend(["0".into(), String::new(), String::new(), String::new()]),
            }
            row
        });
        csv_bytes(TIMING_CSV_HEADER, rows)
    }
}

/// A two-sided interval (lower, upper).
pub type Interval95 = (f64, f64);

/// The campaign statistics of one controller (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerSummary {
    /// The controller.
    pub name: String,
    /// Episodes that ran to the end.
    pub episodes: u64,
    /// Episodes whose run failed (excluded from every measure below).
    pub episodes_failed: u64,
    /// Judged steps, summed.
    pub steps: u64,
    /// Collision steps, summed.
    pub collision_steps: u64,
    /// p̂ = collision steps / steps.
    pub collision_step_rate: f64,
    /// Wilson 95 % interval of p̂, steps taken as independent.
    pub collision_step_rate_wilson: Interval95,
    /// Episode-level (cluster-robust) 95 % interval of p̂.
    pub collision_step_rate_cluster: Interval95,
    /// Episodes with at least one collision step.
    pub episodes_with_collision: u64,
    /// Clopper–Pearson 95 % interval of the fraction of episodes with a collision.
    pub episodes_with_collision_ci: Interval95,
    /// Structure collision steps (the robot's disc touching a static structure), summed.
    pub structure_collision_steps: u64,
    /// Structure collision steps / steps.
    pub structure_collision_step_rate: f64,
    /// Wilson 95 % interval of the structure collision step rate.
    pub structure_collision_step_rate_wilson: Interval95,
    /// Episode-level (cluster-robust) 95 % interval of the structure collision step rate.
    pub structure_collision_step_rate_cluster: Interval95,
    /// Episodes with at least one structure collision step.
    pub episodes_with_structure_collision: u64,
    /// Clopper–Pearson 95 % interval of the fraction of episodes with a structure
    /// collision.
    pub episodes_with_structure_collision_ci: Interval95,
    /// Percentiles 1, 5, 50 of the episodes' minimum separation (m).
    pub min_separation_percentiles: [f64; 3],
    /// Median of the tracking error over every judged step of every episode (m).
    pub tracking_median: f64,
    /// 95th percentile of the same (m).
    pub tracking_p95: f64,
    /// Planner outcomes and statuses, summed.
    pub outcomes: OutcomeCounts,
    /// Solve-time median, p99 and maximum over every planned step (µs); `None` for a
    /// controller that does not plan.
    pub solve_time_us: Option<[f64; 3]>,
}

/// The statistics of every controller of `c`, in its order.
pub fn summarize_campaign(c: &Campaign) -> Vec<ControllerSummary> {
    (0..c.controllers.len())
        .map(|i| {
            let ok: Vec<&EpisodeMetrics> = c
                .episodes
                .iter()
                .filter(|e| e.controller == i)
                .filter_map(|e| e.metrics.as_ref().ok())
                .collect();
            let failed = c
                .episodes
                .iter()
                .filter(|e| e.controller == i && e.metrics.is_err())
                .count() as u64;
            summarize_controller(&c.controllers[i], &ok, failed)
        })
        .collect()
}

fn summarize_controller(name: &str, ok: &[&EpisodeMetrics], failed: u64) -> ControllerSummary {
    let e = ok.len() as u64;
    let steps: u64 = ok.iter().map(|m| m.steps as u64).sum();
    let coll: u64 = ok.iter().map(|m| m.collision_steps as u64).sum();
    let rate_of = |c: u64| {
        if steps > 0 {
            c as f64 / steps as f64
        } else {
            f64::NAN
        }
    };
    let rate = rate_of(coll);
    let with = ok.iter().filter(|m| m.collision_steps > 0).count() as u64;
    let s_coll: u64 = ok.iter().map(|m| m.structure_collision_steps as u64).sum();
    let s_with = ok
        .iter()
        .filter(|m| m.structure_collision_steps > 0)
        .count() as u64;
    let mut mins: Vec<f64> = ok.iter().map(|m| m.min_separation).collect();
    mins.sort_by(f64::total_cmp);
    let mut track: Vec<f64> = ok
        .iter()
        .flat_map(|m| m.tracking_errors.iter().copied())
        .collect();
    track.sort_by(f64::total_cmp);
    let mut outcomes = OutcomeCounts::default();
    ok.iter().for_each(|m| outcomes.add(&m.outcomes));
    let mut solve: Vec<f64> = ok
        .iter()
        .flat_map(|m| m.solve_times_us.iter().copied())
        .collect();
    solve.sort_by(f64::total_cmp);
    let cluster_of = |count: fn(&EpisodeMetrics) -> usize| {
        cluster_interval(
            &ok.iter()
                .map(|m| (count(m) as f64, m.steps as f64))
                .collect::<Vec<_>>(),
        )
    };
    let cluster = cluster_of(|m| m.collision_steps);
    ControllerSummary {
        name: name.to_owned(),
        episodes: e,
        episodes_failed: failed,
        steps,
        collision_steps: coll,
        collision_step_rate: rate,
        collision_step_rate_wilson: wilson(coll, steps),
        collision_step_rate_cluster: cluster,
        episodes_with_collision: with,
        episodes_with_collision_ci: clopper_pearson(with, e),
        structure_collision_steps: s_coll,
        structure_collision_step_rate: rate_of(s_coll),
        structure_collision_step_rate_wilson: wilson(s_coll, steps),
        structure_collision_step_rate_cluster: cluster_of(|m| m.structure_collision_steps),
        episodes_with_structure_collision: s_with,
        episodes_with_structure_collision_ci: clopper_pearson(s_with, e),
        min_separation_percentiles: [1.0, 5.0, 50.0].map(|p| percentile(&mins, p)),
        tracking_median: percentile(&track, 50.0),
        tracking_p95: percentile(&track, 95.0),
        outcomes,
        solve_time_us: (!solve.is_empty()).then(|| {
            [
                percentile(&solve, 50.0),
                percentile(&solve, 99.0),
                solve[solve.len() - 1],
            ]
        }),
    }
}

/// The p-th percentile (0 ≤ p ≤ 100) of ascending `sorted`, interpolating linearly
/// between order statistics (type 7); NaN when empty.
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        1 => sorted[0],
        n => {
            let h = (n - 1) as f64 * (p / 100.0).clamp(0.0, 1.0);
            let lo = h.floor() as usize;
            let hi = (lo + 1).min(n - 1);
            sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
        }
    }
}

fn z95() -> f64 {
    Normal::standard().inverse_cdf(0.975)
}

/// The Wilson score 95 % interval of a binomial proportion `k` of `n`; (0, 1) for n = 0.
pub fn wilson(k: u64, n: u64) -> Interval95 {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (k, n, z) = (k as f64, n as f64, z95());
    let p = k / n;
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = z / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    // At k = 0 (k = n) the bound is exactly 0 (1); the formula leaves round-off there.
    let lo = if k == 0.0 {
        0.0
    } else {
        (centre - half).max(0.0)
    };
    let hi = if k == n {
        1.0
    } else {
        (centre + half).min(1.0)
    };
    (lo, hi)
}

/// The exact (Clopper–Pearson) 95 % interval of a binomial proportion `k` of `n`;
/// (0, 1) for n = 0.
pub fn clopper_pearson(k: u64, n: u64) -> Interval95 {
    if n == 0 {
        return (0.0, 1.0);
    }
    let q = |a: f64, b: f64, p: f64| Beta::new(a, b).map_or(f64::NAN, |d| d.inverse_cdf(p));
    let (kf, nf) = (k as f64, n as f64);
    let lo = if k == 0 {
        0.0
    } else {
        q(kf, nf - kf + 1.0, 0.025)
    };
    let hi = if k == n {
        1.0
    } else {
        q(kf + 1.0, nf - kf, 0.975)
    };
    (lo, hi)
}

/// The cluster-robust 95 % interval of the ratio Σc/Σn over clusters (c_e, n_e).
fn cluster_interval(clusters: &[(f64, f64)]) -> Interval95 {
    let e = clusters.len() as f64;
    let total: f64 = clusters.iter().map(|c| c.1).sum();
    if clusters.len() < 2 || total <= 0.0 {
        return (0.0, 1.0);
    }
    let p = clusters.iter().map(|c| c.0).sum::<f64>() / total;
    let nbar = total / e;
    let ss: f64 = clusters.iter().map(|(c, n)| (c - p * n).powi(2)).sum();
    let se = (ss / (nbar * nbar * e * (e - 1.0))).sqrt();
    ((p - z95() * se).max(0.0), (p + z95() * se).min(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use thaus_core::testing::assert_close;

    #[test]
    fn episode_seed_is_splitmix64() {
        // SplitMix64's reference outputs for the state 1234567 (Vigna's splitmix64.c):
        // the first three of the sequence.
        let mut state: u64 = 1234567;
        let mut next = || {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        let seq = [next(), next(), next()];
        assert_eq!(seq[0], 6457827717110365317);
        assert_eq!(seq[1], 3203168211198807973);
        assert_eq!(seq[2], 9817491932198370423);
        for (k, s) in seq.iter().enumerate() {
            assert_eq!(episode_seed(1234567, k as u64), *s);
        }
        // Distinct for consecutive episodes and for neighbouring campaign seeds.
        let mut all: Vec<u64> = (0..1000)
            .flat_map(|k| [episode_seed(7, k), episode_seed(8, k)])
            .collect();
        all.sort_unstable();
        all.dedup();
        assert_eq!(all.len(), 2000);
    }

    #[test]
    fn shards_partition_the_episodes() {
        let runs = 23;
        for count in 1..6 {
            let mut seen = vec![0; runs as usize];
            let mut total = 0;
            for index in 0..count {
                let s = Shard { index, count };
                for k in (0..runs).filter(|k| s.contains(*k)) {
                    seen[k as usize] += 1;
                }
                total += episode_count(runs, s);
            }
            assert!(seen.iter().all(|n| *n == 1), "{count}: {seen:?}");
            assert_eq!(total, runs);
        }
        assert_eq!(episode_count(2, Shard { index: 3, count: 4 }), 0);
        // Numbered from 1, as cargo-nextest's --partition count:M/N.
        assert_eq!(Shard::parse("1/4").unwrap(), Shard { index: 0, count: 4 });
        assert_eq!(Shard::parse("4/4").unwrap(), Shard { index: 3, count: 4 });
        assert_eq!(Shard::parse("2/3").unwrap().to_string(), "2/3");
        for (bad, why) in [
            ("5/4", "between 1 and K"),
            ("0/4", "between 1 and K"),
            ("1/0", "K in I/K must be at least 1"),
            ("x/2", "not a whole number"),
            ("3", "expected I/K"),
            ("-1/2", "not a whole number"),
        ] {
            let e = Shard::parse(bad).unwrap_err().to_string();
            assert!(
                e.contains(&format!("--shard = {bad}")) && e.contains(why),
                "{bad}: {e}"
            );
        }
    }

    #[test]
    fn percentile_interpolates_order_statistics() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_close(3.0, percentile(&v, 50.0), 0.0, 1e-12);
        assert_close(1.04 + 0.0, percentile(&v, 1.0), 0.0, 1e-12);
        assert_close(4.8, percentile(&v, 95.0), 0.0, 1e-12);
        assert_close(5.0, percentile(&v, 100.0), 0.0, 1e-12);
        assert!(percentile(&[], 50.0).is_nan());
    }

    #[test]
    fn intervals_match_textbook_values() {
        // Wilson, 10 of 100: (0.0552, 0.1744) (Newcombe 1998, Table I method 3).
        let (lo, hi) = wilson(10, 100);
        assert_close(0.0552, lo, 0.0, 1e-4);
        assert_close(0.1744, hi, 0.0, 1e-4);
        // Clopper–Pearson, 0 of n: upper = 1 − 0.025^{1/n} (the "rule of three" exactly).
        let (lo, hi) = clopper_pearson(0, 100);
        assert_eq!(lo, 0.0);
        assert_close(1.0 - 0.025f64.powf(0.01), hi, 1e-9, 0.0);
        // Clopper–Pearson, 10 of 100: (0.0490, 0.1762).
        let (lo, hi) = clopper_pearson(10, 100);
        assert_close(0.0490, lo, 0.0, 1e-4);
        assert_close(0.1762, hi, 0.0, 1e-4);
        // Each interval holds the estimate.
        for (k, n) in [(1, 7), (3, 1000), (999, 1000)] {
            let p = k as f64 / n as f64;
            for (lo, hi) in [wilson(k, n), clopper_pearson(k, n)] {
                assert!(lo <= p && p <= hi, "{k}/{n}: ({lo}, {hi})");
            }
        }
    }

    #[test]
    fn cluster_interval_widens_when_collisions_cluster() {
        // The same pooled rate 0.1: spread evenly, or all in one episode of ten.
        let even: Vec<(f64, f64)> = (0..10).map(|_| (6.0, 60.0)).collect();
        let clustered: Vec<(f64, f64)> = (0..10)
            .map(|i| (if i == 0 { 60.0 } else { 0.0 }, 60.0))
            .collect();
        let (a, b) = cluster_interval(&even);
        assert_close(0.1, a, 0.0, 1e-12);
        assert_close(0.1, b, 0.0, 1e-12);
        let (a, b) = cluster_interval(&clustered);
        assert!(a < 0.01 && b > 0.25, "({a}, {b})");
        let (wa, wb) = wilson(60, 600);
        assert!(wa > a && wb < b);
    }
}
