//! S5-CL campaign (issue 7): the potential field, OLRHC and PCLRHC in closed loop over
//! many seeded episodes — collision rates with confidence intervals, minimum
//! separations, tracking errors, planner outcomes and solve times — and the
//! distributions of minimum separation and tracking error.

use std::sync::atomic::{AtomicU64, Ordering};

use anyhow::{Context, Result};
use thaus::scenario::ClosedLoop;
use thaus::sim::campaign::{CampaignSettings, ControllerSummary, Shard};
use thaus::sim::{Campaign, Controller, SimError, run_campaign, summarize_campaign};

use super::Repro;
use crate::plot::{Chart, Series};

/// Episodes per controller of the comparison table. With the Riccati solver the three
/// controllers take about 35 s of wall time for 100 episodes on this 2-core machine.
const RUNS: u64 = 100;
/// Episodes of the PCLRHC throughput campaign, run on its own so that its wall time is
/// the measure (1000 episodes ≤ 60 s on 2 cores) rather than an extrapolation.
const THROUGHPUT_RUNS: u64 = 1000;
/// The campaign seed.
const SEED: u64 = 2025;

/// Runs `runs` episodes of every controller of `names` on the closed loop `cl` (all
/// shards, every thread), reporting progress as `label n/total` every ten jobs.
pub(super) fn run_with_progress<F>(
    r: &Repro,
    cl: &ClosedLoop,
    names: &[String],
    runs: u64,
    seed: u64,
    label: &str,
    factory: F,
) -> Result<Campaign>
where
    F: Fn(&str) -> Result<Box<dyn Controller>, SimError> + Sync,
{
    let settings = CampaignSettings {
        runs,
        seed,
        shard: Shard::ALL,
        threads: None,
        collision_radius: cl.collision_radius(),
        goal: cl.goal,
    };
    let total = runs * names.len() as u64;
    let done = AtomicU64::new(0);
    let progress = || {
        let n = done.fetch_add(1, Ordering::Relaxed) + 1;
        if n.is_multiple_of(10) || n == total {
            r.progress(&format!("{label} {n}/{total}"));
        }
    };
    Ok(run_campaign(
        &cl.world, names, factory, &settings, &progress,
    )?)
}

pub fn run(r: &mut Repro) -> Result<()> {
    let file = r.scenario("s5_closed_loop.toml");
    let scenario = thaus::scenario::load(&file)?;
    let cl = scenario
        .closed_loop()?
        .context("S5-CL has no closed-loop sections")?;
    let names: Vec<String> = cl
        .controller_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    let campaign = run_with_progress(r, &cl, &names, RUNS, SEED, "S5-CL campaign", |n| {
        cl.controller(Some(n))
    })?;
    let settings = campaign.settings;
    let summaries = summarize_campaign(&campaign);
    r.figure(
        "campaign_min_separation_cdf",
        &cdf_chart(&campaign, true, settings.collision_radius),
    )?;
    r.figure("campaign_tracking_cdf", &cdf_chart(&campaign, false, 0.0))?;
    let pcl = ["pclrhc".to_owned()];
    let throughput = if names.contains(&pcl[0]) {
        let big = run_with_progress(
            r,
            &cl,
            &pcl,
            THROUGHPUT_RUNS,
            SEED,
            "S5-CL PCLRHC throughput",
            |n| cl.controller(Some(n)),
        )?;
        let summary = summarize_campaign(&big).pop();
        summary.map(|s| (big.wall_time.as_secs_f64(), s))
    } else {
        None
    };
    r.section(report(
        &campaign,
        &summaries,
        settings.collision_radius,
        throughput.as_ref(),
    ));
    Ok(())
}

/// Empirical CDFs per controller: of the episodes' minimum separation (`min = true`) or
/// of every step's tracking error.
fn cdf_chart(c: &Campaign, min: bool, radius: f64) -> Chart {
    let mut series = Vec::new();
    for (i, name) in c.controllers.iter().enumerate() {
        let mut v: Vec<f64> = c
            .episodes
            .iter()
            .filter(|e| e.controller == i)
            .filter_map(|e| e.metrics.as_ref().ok())
            .flat_map(|m| {
                if min {
                    vec![m.min_separation]
                } else {
                    m.tracking_errors.clone()
                }
            })
            .collect();
        v.sort_by(f64::total_cmp);
        let n = v.len().max(1) as f64;
        let mut pts = Vec::with_capacity(2 * v.len());
        for (k, x) in v.iter().enumerate() {
            pts.push((*x, k as f64 / n));
            pts.push((*x, (k + 1) as f64 / n));
        }
        series.push(Series::line(name, i, pts));
    }
    if min {
        series.push(Series::dashed(
            &format!("combined radius R = {radius} m"),
            7,
            vec![(radius, 0.0), (radius, 1.0)],
        ));
    }
    Chart {
        title: if min {
            "S5-CL: minimum true separation per episode (empirical CDF)".into()
        } else {
            "S5-CL: goal-tracking error over all steps (empirical CDF)".into()
        },
        x_label: if min {
            "minimum robot–diver distance (m)".into()
        } else {
            "distance to the goal 2 m right of the diver (m)".into()
        },
        y_label: "fraction".into(),
        series,
        y_range: Some((0.0, 1.0)),
        ..Chart::default()
    }
}

fn interval(p: (f64, f64)) -> String {
    format!("[{:.4}, {:.4}]", p.0, p.1)
}

fn report(
    c: &Campaign,
    s: &[ControllerSummary],
    radius: f64,
    throughput: Option<&(f64, ControllerSummary)>,
) -> String {
    let steps = s.first().map_or(0, |x| x.steps / x.episodes.max(1));
    let mut md =
        String::from("## S5-CL campaign: potential field vs OLRHC vs PCLRHC (issue 7)\n\n");
    md.push_str(&format!(
        "`data/scenarios/s5_closed_loop.toml`: {} episodes of {steps} steps (dt = 0.25 s) per \
         controller, campaign seed {SEED} (`thaus campaign … --runs {RUNS} --seed {SEED}` \
         reproduces `episodes.csv` bit for bit). Truth with docs/spec.md §3 W and W_D, measurements \
         every step with V and V_D, EKF and KF in every controller, re-planning every step. \
         Episode k of every controller uses the same seed (paired episodes). A collision step \
         is a step whose true separation is below R = {radius} m. Intervals are 95 %: Wilson on \
         the pooled steps (steps taken as independent: too narrow when collisions cluster), \
         the episode-level cluster-robust interval, and Clopper–Pearson on the fraction of \
         episodes with a collision (its upper bound also bounds the step rate). Wall time of \
         the campaign: {:.1} s on this machine.\n\n",
        RUNS,
        c.wall_time.as_secs_f64()
    ));
    md.push_str(
        "| controller | collision step rate | Wilson 95 % | episode-level 95 % | episodes with collision | Clopper–Pearson 95 % | min separation p1 / p5 / p50 (m) | tracking error median / p95 (m) | converged / budget / infeasible / failed | solve time median / p99 / max (ms) |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    for x in s {
        let [p1, p5, p50] = x.min_separation_percentiles;
        let o = &x.outcomes;
        let solve = x.solve_time_us.map_or("—".to_owned(), |[a, b, m]| {
            format!("{:.1} / {:.1} / {:.1}", a / 1e3, b / 1e3, m / 1e3)
        });
        let outcomes = if x.solve_time_us.is_some() {
            format!(
                "{} / {} / {} / {}",
                o.converged, o.budget, o.infeasible, o.failed
            )
        } else {
            "—".to_owned()
        };
        md.push_str(&format!(
            "| {} | {:.4} ({} of {}) | {} | {} | {} of {} | {} | {:.3} / {:.3} / {:.3} | {:.3} / {:.3} | {} | {} |\n",
            x.name,
            x.collision_step_rate,
            x.collision_steps,
            x.steps,
            interval(x.collision_step_rate_wilson),
            interval(x.collision_step_rate_cluster),
            x.episodes_with_collision,
            x.episodes,
            interval(x.episodes_with_collision_ci),
            p1,
            p5,
            p50,
            x.tracking_median,
            x.tracking_p95,
            outcomes,
            solve,
        ));
    }
    let failed: u64 = s.iter().map(|x| x.episodes_failed).sum();
    if failed > 0 {
        md.push_str(&format!(
            "\n**{failed} episode(s) stopped with an error** (see `error` in episodes.csv); \
             they are excluded above.\n"
        ));
    }
    let find = |n: &str| s.iter().find(|x| x.name == n);
    if let (Some(pcl), Some(ol)) = (find("pclrhc"), find("olrhc")) {
        md.push_str("\nTargets of issue 7:\n\n");
        let ub = pcl.collision_step_rate_wilson.1;
        let ub_ep = pcl.collision_step_rate_cluster.1;
        md.push_str(&format!(
            "- PCLRHC collision step rate ≤ δ = 0.01: measured {:.4}, upper 95 % bounds {:.4} \
             (Wilson) and {:.4} (episode-level): **{}**.\n",
            pcl.collision_step_rate,
            ub,
            ub_ep,
            if pcl.collision_step_rate <= 0.01 && ub.max(ub_ep) <= 0.01 {
                "met, with its upper bound"
            } else if pcl.collision_step_rate <= 0.01 {
                "estimate met, upper bound above δ at this campaign size"
            } else {
                "NOT met"
            }
        ));
        md.push_str(&format!(
            "- PCLRHC tracking error below OLRHC's: median {:.3} m vs {:.3} m, p95 {:.3} m vs \
             {:.3} m: **{}**.\n",
            pcl.tracking_median,
            ol.tracking_median,
            pcl.tracking_p95,
            ol.tracking_p95,
            if pcl.tracking_median < ol.tracking_median {
                "yes"
            } else {
                "NO"
            }
        ));
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        if let Some((wall, big)) = throughput {
            let o = &big.outcomes;
            let planned = o.converged + o.budget + o.infeasible + o.failed;
            let effort = (
                o.scp_iterations as f64 / planned.max(1) as f64,
                o.qp_iterations as f64 / o.scp_iterations.max(1) as f64,
            );
            md.push_str(&format!(
                "- {THROUGHPUT_RUNS} PCL episodes of {steps} steps ≤ 60 s on 2 cores: a campaign \
                 of {THROUGHPUT_RUNS} PCLRHC episodes alone (same seed, {cores} worker \
                 threads) took **{wall:.1} s** of wall time: **{}**. Its collision step rate: \
                 {:.4} ({} of {} steps; Wilson 95 % {}, episode-level {}), {} of {} episodes \
                 with a collision, tracking error median {:.3} m. The planner's effort, which \
                 does not depend on the machine: {:.2} SCP iterations per planned step, {:.1} \
                 interior-point iterations per SCP iteration.\n",
                if *wall <= 60.0 { "met" } else { "NOT met" },
                big.collision_step_rate,
                big.collision_steps,
                big.steps,
                interval(big.collision_step_rate_wilson),
                interval(big.collision_step_rate_cluster),
                big.episodes_with_collision,
                big.episodes,
                big.tracking_median,
                effort.0,
                effort.1,
            ));
        }
    }
    md.push_str(
        "\nFigures: `campaign_min_separation_cdf` (per-episode minimum separation) and \
         `campaign_tracking_cdf` (tracking error over every step).\n",
    );
    md
}
