//! S5-CL under fault injection (issue 7): one campaign per fault, each a variant of
//! `data/scenarios/s5_closed_loop.toml` built here by setting the fault's keys in the
//! parsed TOML and handing the text back to `thaus::scenario::parse` — so every variant
//! goes through the validation a user's file does, and no copy of the file is kept.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use thaus::dynamics::coupled::Input;
use thaus::scenario::ClosedLoop;
use thaus::sim::campaign::ControllerSummary;
use thaus::sim::{
    ControlOutput, ControlStatus, Controller, Observation, SimError, episode_seed,
    summarize_campaign,
};
use toml::{Table, Value};

use super::Repro;

/// Episodes per fault and controller; sized so that the whole section stays within
/// about a minute on the 2-core reference machine (see the report's timing line): with
/// the Riccati solver 8 episodes took about 1 s of wall time per row.
const RUNS: u64 = 40;
/// The campaign seed of every fault (the same paired episodes in every row).
const SEED: u64 = 7;
/// The controllers of every row, as named in the scenario file. OLRHC is left out to
/// keep the section within its time budget (an OL episode costs about a PCL one).
const CONTROLLERS: [&str; 2] = ["potential_field", "pclrhc"];
/// When the timed faults (dropouts, manoeuvres) begin (s): a third of the way into the
/// 15 s run, once the robot is near its goal beside the diver.
const AT: f64 = 5.0;
/// Length of a dropout (s): the "up to 3 s".
const DROPOUT: f64 = 3.0;
/// The start inside the combined disc: 0.6 m from the diver's initial (2, −1.5), on its
/// port side — the side away from the goal, so the robot must also get around it.
const INSIDE: [f64; 6] = [2.0, -2.1, 0.0, 0.0, 0.0, 0.0];

/// One row of the report: a name, the keys it sets (for the table), and the edit.
struct Fault {
    name: &'static str,
    keys: &'static str,
    set: fn(&mut Table) -> Result<()>,
}

const FAULTS: &[Fault] = &[
    Fault {
        name: "none",
        keys: "—",
        set: |_| Ok(()),
    },
    Fault {
        name: "robot pose dropout 3 s",
        keys: "`world.robot_sensor.dropouts = [[5.0, 8.0]]`",
        set: |t| set(t, &["world", "robot_sensor", "dropouts"], dropout()),
    },
    Fault {
        name: "diver position dropout 3 s",
        keys: "`divers[0].sensor.dropouts = [[5.0, 8.0]]`",
        set: |t| set(t, &["divers", "0", "sensor", "dropouts"], dropout()),
    },
    Fault {
        name: "outliers 10σ, 1 % (both sensors)",
        keys: "`outlier_probability = 0.01`, `outlier_sigma = 10.0` in `[world.robot_sensor]` and `[divers.sensor]`",
        set: |t| {
            for sensor in [
                &["world", "robot_sensor"][..],
                &["divers", "0", "sensor"][..],
            ] {
                let key = |k: &'static str| [sensor, &[k]].concat();
                set(t, &key("outlier_probability"), Value::Float(0.01))?;
                set(t, &key("outlier_sigma"), Value::Float(10.0))?;
            }
            Ok(())
        },
    },
    Fault {
        name: "diver stops at 5 s",
        keys: "`[divers.manoeuvre] kind = \"stop\", at = 5.0`",
        set: |t| manoeuvre(t, "stop", None),
    },
    Fault {
        name: "diver turns 90° right at 5 s",
        keys: "`[divers.manoeuvre] kind = \"turn_right\", at = 5.0`",
        set: |t| manoeuvre(t, "turn_right", None),
    },
    Fault {
        name: "diver sprints 0.8 m/s at 5 s",
        keys: "`[divers.manoeuvre] kind = \"sprint\", at = 5.0, speed = 0.8`",
        set: |t| manoeuvre(t, "sprint", Some(0.8)),
    },
    Fault {
        name: "planner budget 1 SCP iteration",
        keys: "`[controllers.rhc] max_iterations = 1`",
        set: |t| {
            let Some(Value::Array(cs)) = t.get_mut("controllers") else {
                bail!("S5-CL has no [[controllers]]");
            };
            for c in cs.iter_mut().filter_map(Value::as_table_mut) {
                if let Some(Value::Table(rhc)) = c.get_mut("rhc") {
                    rhc.insert("max_iterations".into(), Value::Integer(1));
                }
            }
            Ok(())
        },
    },
    Fault {
        name: "start 0.6 m from the diver",
        keys: "`world.initial_robot = [2.0, -2.1, 0, 0, 0, 0]`",
        set: |t| {
            let start = INSIDE.iter().map(|v| Value::Float(*v)).collect();
            set(t, &["world", "initial_robot"], Value::Array(start))
        },
    },
];

fn dropout() -> Value {
    Value::Array(vec![Value::Array(vec![
        Value::Float(AT),
        Value::Float(AT + DROPOUT),
    ])])
}

fn manoeuvre(t: &mut Table, kind: &str, speed: Option<f64>) -> Result<()> {
    let mut m = Table::new();
    m.insert("kind".into(), Value::String(kind.into()));
    m.insert("at".into(), Value::Float(AT));
    if let Some(v) = speed {
        m.insert("speed".into(), Value::Float(v));
    }
    set(t, &["divers", "0", "manoeuvre"], Value::Table(m))
}

/// Sets `path` to `value`: table keys, and array indices for an array of tables
/// (`["divers", "0", "sensor"]`); every step but the last must exist.
pub(super) fn set(t: &mut Table, path: &[&str], value: Value) -> Result<()> {
    let (last, init) = path.split_last().context("empty key path")?;
    let mut at = t;
    let mut i = 0;
    while i < init.len() {
        let mut v = at
            .get_mut(init[i])
            .with_context(|| format!("S5-CL has no {}", path[..=i].join(".")))?;
        if let Value::Array(a) = v {
            i += 1;
            let n: usize = init
                .get(i)
                .and_then(|n| n.parse().ok())
                .with_context(|| format!("{} needs an index", path[..i].join(".")))?;
            v = a
                .get_mut(n)
                .with_context(|| format!("S5-CL has no {}", path[..=i].join(".")))?;
        }
        at = v
            .as_table_mut()
            .with_context(|| format!("{} is not a table", path[..=i].join(".")))?;
        i += 1;
    }
    at.insert((*last).into(), value);
    Ok(())
}

/// A controller that never moves: the outlier spikes of an episode depend only on its
/// seed and the sensors' schedules, so one cheap run per episode counts them.
struct Idle;

impl Controller for Idle {
    fn name(&self) -> &str {
        "idle"
    }
    fn reset(&mut self) {}
    fn control(&mut self, _: &Observation<'_>) -> Result<ControlOutput, SimError> {
        Ok(ControlOutput {
            tau: Input::zeros(),
            status: ControlStatus::Nominal,
        })
    }
}

/// The measured numbers of one fault.
struct Row {
    fault: &'static Fault,
    summaries: Vec<ControllerSummary>,
    rejections: Vec<u64>,
    outliers: u64,
    measurements: u64,
    wall: Duration,
    /// Sum of the jobs' wall times: the CPU time the row needed.
    busy: Duration,
}

pub fn run(r: &mut Repro) -> Result<()> {
    let file = r.scenario("s5_closed_loop.toml");
    let text =
        std::fs::read_to_string(&file).with_context(|| format!("reading {}", file.display()))?;
    let base: Table = text.parse().context("S5-CL is not TOML")?;
    let names: Vec<String> = CONTROLLERS.iter().map(|s| s.to_string()).collect();
    let start = Instant::now();
    let mut rows = Vec::new();
    for (i, fault) in FAULTS.iter().enumerate() {
        let mut t = base.clone();
        (fault.set)(&mut t).with_context(|| format!("fault {}", fault.name))?;
        let variant = toml::to_string(&t)?;
        let path = file.with_file_name(format!("s5_closed_loop+fault{i}.toml"));
        let cl = thaus::scenario::parse(&path, &variant)?
            .closed_loop()?
            .context("S5-CL has no closed-loop sections")?;
        let counters: Vec<Arc<AtomicU64>> = names.iter().map(|_| Arc::default()).collect();
        let t0 = Instant::now();
        let label = format!("fault {}:", fault.name);
        let campaign =
            super::campaign::run_with_progress(r, &cl, &names, RUNS, SEED, &label, |n| {
                let k = names.iter().position(|m| m == n).unwrap_or(0);
                cl.counted_controller(Some(n), counters[k].clone())
            })?;
        let (outliers, measurements) = spikes(&cl)?;
        rows.push(Row {
            fault,
            summaries: summarize_campaign(&campaign),
            rejections: counters.iter().map(|c| c.load(Ordering::Relaxed)).collect(),
            outliers,
            measurements,
            wall: t0.elapsed(),
            busy: campaign.episodes.iter().map(|e| e.wall_time).sum(),
        });
    }
    r.section(report(&rows, start.elapsed()));
    Ok(())
}

/// Outlier spikes and measurements over the campaign's episodes (both sensors).
fn spikes(cl: &ClosedLoop) -> Result<(u64, u64)> {
    let (mut spiked, mut measured) = (0, 0);
    let mut w = cl.world.clone();
    for k in 0..RUNS {
        w.seed = episode_seed(SEED, k);
        let t = thaus::sim::run(&w, &mut Idle)?;
        let rows = t
            .robot_outliers
            .iter()
            .chain(t.diver_outliers.iter().flatten());
        spiked += rows.filter(|s| **s).count() as u64;
        measured += (0..t.times.len())
            .map(|j| {
                let time = t.times[j];
                u64::from(w.robot_sensor.fires(j, time))
                    + w.divers
                        .iter()
                        .map(|d| u64::from(d.sensor.fires(j, time)))
                        .sum::<u64>()
            })
            .sum::<u64>();
    }
    Ok((spiked, measured))
}

fn report(rows: &[Row], wall: Duration) -> String {
    let steps = rows
        .first()
        .and_then(|r| r.summaries.first())
        .map_or(0, |x| x.steps / x.episodes.max(1));
    let mut md = String::from("## S5-CL under fault injection (issue 7)\n\n");
    md.push_str(&format!(
        "Each row is a campaign of {RUNS} episodes of {steps} steps per controller (seed \
         {SEED}, the same paired episodes in every row) on a variant of \
         `data/scenarios/s5_closed_loop.toml` that sets the row's keys (see \
         `docs/campaigns.md`); the timed faults begin at t = {AT} s. Collision steps are \
         judged against R = 1 m on the truth; the Wilson bound treats steps as independent \
         (too narrow when collisions cluster: read it beside the episode count). Planner \
         outcomes are counted over every planned row, `fallback` is the rows the controller \
         flagged (`ControlStatus::Fallback`); the potential field has no planner and flags \
         nothing. Gate rejections are the measurements the controller's χ² gates (p = 0.9999) \
         refused, counted by a shadow copy of its filters (`RejectionCounter`). The \
         planner's diver model stays constant velocity in every row (the `turn_left` \
         manoeuvre exists too; it is left out of the report for time, as OLRHC is). Wall \
         time of the section: **{:.1} s** on this machine ({} cores), {:.1} s of worker \
         time (the sum of the episodes' run times).\n\n",
        wall.as_secs_f64(),
        std::thread::available_parallelism().map_or(1, |n| n.get()),
        rows.iter().map(|r| r.busy.as_secs_f64()).sum::<f64>(),
    ));
    md.push_str(
        "| fault | controller | collision step rate | Wilson 95 % upper | episodes with collision | min separation p1 / p50 (m) | converged / budget / infeasible / failed | fallback rows | gate rejections |\n\
         |---|---|---|---|---|---|---|---|---|\n",
    );
    for row in rows {
        for (x, rej) in row.summaries.iter().zip(&row.rejections) {
            let [p1, _, p50] = x.min_separation_percentiles;
            let o = &x.outcomes;
            let outcomes = if x.solve_time_us.is_some() {
                format!(
                    "{} / {} / {} / {}",
                    o.converged, o.budget, o.infeasible, o.failed
                )
            } else {
                "—".to_owned()
            };
            let failed = if x.episodes_failed > 0 {
                format!(
                    " (**{} episodes stopped with an error**)",
                    x.episodes_failed
                )
            } else {
                String::new()
            };
            md.push_str(&format!(
                "| {} | {}{} | {:.4} ({} of {}) | {:.4} | {} of {} | {:.3} / {:.3} | {} | {} | {} |\n",
                row.fault.name,
                x.name,
                failed,
                x.collision_step_rate,
                x.collision_steps,
                x.steps,
                x.collision_step_rate_wilson.1,
                x.episodes_with_collision,
                x.episodes,
                p1,
                p50,
                outcomes,
                o.fallback,
                rej,
            ));
        }
    }
    md.push_str("\nKeys set per row:\n\n");
    for row in rows {
        md.push_str(&format!("- {}: {}\n", row.fault.name, row.fault.keys));
    }
    if let Some(o) = rows.iter().find(|r| r.outliers > 0) {
        let base = rows.first().map_or(vec![], |b| b.rejections.clone());
        md.push_str(&format!(
            "\nOutliers: {} spikes among {} measurements ({:.2} %) per controller over the \
             {RUNS} episodes. Gate rejections with outliers vs without (row `none`): {}.\n",
            o.outliers,
            o.measurements,
            100.0 * o.outliers as f64 / o.measurements.max(1) as f64,
            o.summaries
                .iter()
                .zip(&o.rejections)
                .zip(&base)
                .map(|((x, with), without)| format!("{} {with} vs {without}", x.name))
                .collect::<Vec<_>>()
                .join(", "),
        ));
    }
    md.push_str(
        "\nA row whose gate rejections exceed its spikes has a filter that lost its track: a \
         refused measurement leaves the prediction uncorrected, so the next one is further \
         off (after a sharp turn of a fast diver), or the belief itself went wrong (after a \
         pose dropout); see docs/campaigns.md.\n",
    );
    md.push_str("\nWall / worker time per row (s): ");
    md.push_str(
        &rows
            .iter()
            .map(|r| {
                format!(
                    "{} {:.1} / {:.1}",
                    r.fault.name,
                    r.wall.as_secs_f64(),
                    r.busy.as_secs_f64()
                )
            })
            .collect::<Vec<_>>()
            .join("; "),
    );
    md.push_str(".\n");
    md
}
