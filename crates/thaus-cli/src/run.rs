//! `thaus run SCENARIO.toml --out DIR`: one closed-loop run of a scenario (S3, S4, S5-CL).
//!
//! Writes `DIR/truth.csv` (`t,x,y,psi,u,v,r,X,Y,N`: true robot state and the applied,
//! saturated command), `DIR/divers.csv` (`t,diver,x,y,vx,vy`: true diver states),
//! `DIR/summary.json` (`min_separation`, `final_goal_error`, `final_heading_error`,
//! `steps`, the settling time, `collision_radius`, `collision_steps`,
//! `structure_collision_steps` (the robot touching a `[[world.obstacles]]` structure) and the tracking
//! error's `tracking_median`/`tracking_p95` over rows 1.., for a swimming reference diver
//! the three measures of Fig. 13, and for a planning controller `planner`: its outcome
//! counts and solve-time median/p99/max) and `DIR/paths.svg` (the robot's and the
//! divers' paths, the 0.5 m circle around each diver's start and the final goal), and for
//! a replay through `thaus serve` (`docs/serve.md`) `DIR/measurements.csv`
//! (`step,t,pose_x,pose_y,pose_psi,diver0_x,diver0_y,…`: what the controller received,
//! empty cells where nothing arrived) and `DIR/controls.csv` (`step,t,X,Y,N,status`: the
//! applied command and the status as `thaus serve` names it).
//!
//! A controller that keeps beliefs adds `DIR/beliefs.csv`:
//! `t,x,y,psi,std_x,std_y` (the robot belief's mean and position standard deviations)
//! then, per diver i, `d{i}_x,d{i}_y,d{i}_vx,d{i}_vy,d{i}_std_x,d{i}_std_y` (empty before
//! the first measurement). A planning controller (`kind = "rhc"`) adds
//! `DIR/planner.csv`: `t,status,fallback,iterations,solve_time_us,cost,max_violation,
//! collision_violation,linear_violation` (the last two: the largest violation of each kind,
//! Mahalanobis distance and metres)
//! per row, `status` one of `converged`, `budget`, `infeasible`, `failed` (or `none` for a
//! row without a plan) and `fallback` empty or `previous_tail`, `stop_and_keep_clear`,
//! `last_iterate`, `brake`.
//!
//! `DIR` is checked before the run (it must not exist, or be empty, unless `--force`);
//! the run is simulated in memory, every file is written into one temporary directory
//! beside `DIR`, and that directory is renamed onto `DIR` (see `out.rs`): a failure
//! leaves nothing new behind, and a replaced `DIR` never mixes old and new files. A
//! result that is not a finite number is an error naming it, never `NaN` or `null` in a
//! file.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow};
use clap::{Args, ValueEnum};
use plotters::prelude::*;
use serde_json::json;

use crate::out::{Staged, Temp};
use crate::recording::{self, Frame, Recorder};
use nalgebra::Vector6;
use thaus::scenario::world::{ClosedLoop, VehicleKind};
use thaus::sim::campaign::{
    NonFinite, OutcomeCounts, csv_bytes, episode_metrics, finite, percentile,
};
use thaus::sim::{
    EpisodeMetrics, Summary, TrackingMetrics, Trajectory, run as simulate, run_observed, summarize,
    tracking_metrics,
};

/// Arguments of `thaus run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The scenario file (with `[world]`, `[[divers]]`, `[[controllers]]`, `[metrics]`).
    pub scenario: PathBuf,
    /// Output directory: created (with its parents) if missing; an existing non-empty one
    /// is refused unless --force.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an existing non-empty --out as a whole (its old files are removed, never
    /// mixed with the new ones).
    #[arg(long)]
    pub force: bool,
    /// Which `[[controllers]]` entry to run (default: the first).
    #[arg(long)]
    pub controller: Option<String>,
    /// Override the scenario's plant.
    #[arg(long, value_enum)]
    pub vehicle: Option<Vehicle>,
    /// Also write the run as an MCAP file, for Foxglove (channels in `docs/serve.md`); an
    /// existing file is replaced only with --force.
    #[arg(long, value_name = "FILE")]
    pub mcap: Option<PathBuf>,
}

/// The plant, for `--vehicle`.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Vehicle {
    /// The coupled model of Table IV.
    Coupled,
    /// The decoupled channel models of Table I.
    Decoupled,
}

/// Runs the command.
pub fn run(args: &RunArgs) -> Result<()> {
    let scenario = thaus::scenario::load(&args.scenario)?;
    if let Some(m) = &args.mcap {
        recording::check_destination("--mcap", m, args.force)?;
    }
    let staged = Staged::prepare("--out", &args.out, args.force, Temp::Private)?;
    let cl = crate::closed_loop(&scenario, &args.scenario)?;
    let cl = match args.vehicle {
        None => cl,
        Some(Vehicle::Coupled) => cl.with_vehicle(VehicleKind::Coupled)?,
        Some(Vehicle::Decoupled) => cl.with_vehicle(VehicleKind::Decoupled)?,
    };
    let file = || args.scenario.display().to_string();
    let mut controller = cl
        .controller(args.controller.as_deref())
        .with_context(file)?;
    // The plan of each step, for the recording (the trajectory keeps none).
    let mut plans: Vec<Option<Vec<Vector6<f64>>>> = Vec::new();
    let traj = if args.mcap.is_some() {
        run_observed(&cl.world, controller.as_mut(), &mut |_, c| {
            plans.push(c.plan().map(|p| p.trajectory.means().to_vec()));
        })
    } else {
        simulate(&cl.world, controller.as_mut())
    }
    .with_context(file)?;
    let summary = summarize(&traj, &cl.goal, &cl.summary)?;
    let tracking = match cl.swim {
        Some((a, b)) => Some(tracking_metrics(
            &traj,
            &cl.goal,
            a,
            b,
            cl.return_band,
            cl.swim_window,
        )?),
        None => None,
    };
    let episode = episode_metrics(&traj, &cl.goal, cl.collision_radius())?;
    let mut files = vec![
        ("truth.csv", truth_csv(&traj)?),
        ("divers.csv", divers_csv(&traj)?),
        (
            "summary.json",
            summary_json(
                &scenario.name,
                controller.name(),
                cl.world.plant.name(),
                &cl,
                &summary,
                tracking.as_ref(),
                &episode,
            )?
            .into_bytes(),
        ),
        (
            "paths.svg",
            paths_svg(&scenario.name, &traj, &cl)?.into_bytes(),
        ),
        ("measurements.csv", measurements_csv(&traj)?),
        ("controls.csv", controls_csv(&traj)?),
    ];
    if traj.robot_beliefs.iter().any(Option::is_some) {
        files.push(("beliefs.csv", beliefs_csv(&traj)?));
    }
    if traj.planner.iter().any(Option::is_some) {
        files.push(("planner.csv", planner_csv(&traj)?));
    }
    for (name, bytes) in &files {
        staged.write(name, bytes)?;
    }
    // The recording is finished (renamed onto its name) just before the directory is
    // committed; an error before leaves neither.
    if let Some(m) = &args.mcap {
        record(m, &traj, plans)?;
    }
    staged.commit()?;
    let f = |k: &str, x: f64| finite(|| format!("summary.json: {k}"), x);
    println!(
        "{}",
        serde_json::to_string(&json!({
            "out": args.out.display().to_string(),
            "min_separation": f("min_separation", summary.min_separation)?,
            "final_goal_error": f("final_goal_error", summary.final_goal_error)?,
            "final_heading_error": f("final_heading_error", summary.final_heading_error)?,
            "steps": summary.steps,
        }))?
    );
    Ok(())
}

/// The numbers of one CSV row, each checked finite and written in Rust's shortest
/// round-trip form; `what` names the file and the row for the error.
fn nums(what: impl Fn() -> String, cols: &[&str], xs: &[f64]) -> Result<Vec<String>, NonFinite> {
    xs.iter()
        .zip(cols)
        .map(|(x, c)| finite(|| format!("{} column {c}", what()), *x).map(|x| x.to_string()))
        .collect()
}

fn truth_csv(t: &Trajectory) -> Result<Vec<u8>, NonFinite> {
    const COLS: [&str; 10] = ["t", "x", "y", "psi", "u", "v", "r", "X", "Y", "N"];
    let mut rows = Vec::with_capacity(t.times.len());
    for k in 0..t.times.len() {
        let r = &t.robot[k];
        let c = &t.commands[k];
        rows.push(nums(
            || format!("truth.csv row {}", k + 1),
            &COLS,
            &[
                t.times[k], r[0], r[1], r[2], r[3], r[4], r[5], c[0], c[1], c[2],
            ],
        )?);
    }
    Ok(csv_bytes(&COLS.join(","), rows))
}

fn divers_csv(t: &Trajectory) -> Result<Vec<u8>, NonFinite> {
    let mut rows = Vec::new();
    for k in 0..t.times.len() {
        for (i, d) in t.divers.iter().enumerate() {
            let x = &d[k].state;
            let mut row = nums(
                || format!("divers.csv row of t = {} diver {i}", t.times[k]),
                &["t"],
                &[t.times[k]],
            )?;
            row.push(i.to_string());
            row.extend(nums(
                || format!("divers.csv row of t = {} diver {i}", t.times[k]),
                &["x", "y", "vx", "vy"],
                &[x[0], x[1], x[2], x[3]],
            )?);
            rows.push(row);
        }
    }
    Ok(csv_bytes("t,diver,x,y,vx,vy", rows))
}

fn beliefs_csv(t: &Trajectory) -> Result<Vec<u8>, NonFinite> {
    let mut header = String::from("t,x,y,psi,std_x,std_y");
    for i in 0..t.diver_beliefs.len() {
        let _ = write!(
            header,
            ",d{i}_x,d{i}_y,d{i}_vx,d{i}_vy,d{i}_std_x,d{i}_std_y"
        );
    }
    let mut rows = Vec::with_capacity(t.times.len());
    for k in 0..t.times.len() {
        let what = || format!("beliefs.csv row {}", k + 1);
        let mut row = nums(what, &["t"], &[t.times[k]])?;
        match t.robot_beliefs.get(k).copied().flatten() {
            Some(b) => {
                let m = b.mean;
                row.extend(nums(
                    what,
                    &["x", "y", "psi", "std_x", "std_y"],
                    &[m[0], m[1], m[2], b.cov[(0, 0)].sqrt(), b.cov[(1, 1)].sqrt()],
                )?);
            }
            None => row.extend(std::iter::repeat_n(String::new(), 5)),
        }
        for (i, d) in t.diver_beliefs.iter().enumerate() {
            match d.get(k).copied().flatten() {
                Some(b) => {
                    let m = b.mean;
                    let cols =
                        ["x", "y", "vx", "vy", "std_x", "std_y"].map(|c| format!("d{i}_{c}"));
                    let cols: Vec<&str> = cols.iter().map(String::as_str).collect();
                    row.extend(nums(
                        what,
                        &cols,
                        &[
                            m[0],
                            m[1],
                            m[2],
                            m[3],
                            b.cov[(0, 0)].sqrt(),
                            b.cov[(1, 1)].sqrt(),
                        ],
                    )?);
                }
                None => row.extend(std::iter::repeat_n(String::new(), 6)),
            }
        }
        rows.push(row);
    }
    Ok(csv_bytes(&header, rows))
}

/// What the controller received at each step, for a replay through `thaus serve`: the
/// pose and each diver's position, empty cells where no measurement arrived.
fn measurements_csv(t: &Trajectory) -> Result<Vec<u8>, NonFinite> {
    let n = t.diver_measurements.len();
    let mut header = "step,t,pose_x,pose_y,pose_psi".to_owned();
    for i in 0..n {
        header.push_str(&format!(",diver{i}_x,diver{i}_y"));
    }
    let cols: Vec<&str> = header.split(',').skip(1).collect();
    let mut rows = Vec::with_capacity(t.times.len());
    for k in 0..t.times.len() {
        let what = || format!("measurements.csv row {}", k + 1);
        let mut row = vec![k.to_string()];
        row.extend(nums(what, &cols[..1], &[t.times[k]])?);
        match t.robot_measurements[k] {
            Some(y) => row.extend(nums(what, &cols[1..4], y.as_slice())?),
            None => row.extend(std::iter::repeat_n(String::new(), 3)),
        }
        for (i, d) in t.diver_measurements.iter().enumerate() {
            match d[k] {
                Some(y) => row.extend(nums(what, &cols[4 + 2 * i..6 + 2 * i], y.as_slice())?),
                None => row.extend(std::iter::repeat_n(String::new(), 2)),
            }
        }
        rows.push(row);
    }
    Ok(csv_bytes(&header, rows))
}

/// The command of each step as applied (saturated) and the controller's status, as
/// `thaus serve` answers them.
/// Writes the MCAP recording of a run (`recording.rs`): every row, with its truth, its
/// measurement, the beliefs, the step's plan, the command and the status.
fn record(dest: &Path, t: &Trajectory, mut plans: Vec<Option<Vec<Vector6<f64>>>>) -> Result<()> {
    let mut rec = Recorder::create(dest, true)?;
    for k in 0..t.times.len() {
        let record = t.planner.get(k).copied().flatten();
        let divers: Vec<_> = t.diver_beliefs.iter().map(|d| d[k]).collect();
        rec.record(&Frame {
            step: k as u64,
            t: t.times[k],
            truth: Some((
                &t.robot[k],
                t.divers.iter().map(|d| d[k].state.xy()).collect(),
            )),
            pose: t.robot_measurements[k],
            robot: t.robot_beliefs[k].as_ref(),
            divers: &divers,
            plan: plans.get_mut(k).and_then(Option::take),
            tau: t.commands[k],
            status: thaus::sim::step_status_name(record.as_ref(), t.status[k]),
            fallback: record.and_then(|r| r.fallback).map(|f| f.name()),
            solve_time_us: record.map(|r| r.solve_time.as_secs_f64() * 1e6),
        })
        .with_context(|| format!("--mcap {}", dest.display()))?;
    }
    rec.finish()
}

fn controls_csv(t: &Trajectory) -> Result<Vec<u8>, NonFinite> {
    const COLS: [&str; 4] = ["t", "X", "Y", "N"];
    let mut rows = Vec::with_capacity(t.times.len());
    for k in 0..t.times.len() {
        let what = || format!("controls.csv row {}", k + 1);
        let c = &t.commands[k];
        let mut row = vec![k.to_string()];
        row.extend(nums(what, &COLS, &[t.times[k], c[0], c[1], c[2]])?);
        let record = t.planner.get(k).copied().flatten();
        row.push(thaus::sim::step_status_name(record.as_ref(), t.status[k]).to_owned());
        rows.push(row);
    }
    Ok(csv_bytes("step,t,X,Y,N,status", rows))
}

fn planner_csv(t: &Trajectory) -> Result<Vec<u8>, NonFinite> {
    let mut rows = Vec::with_capacity(t.times.len());
    for k in 0..t.times.len() {
        let what = || format!("planner.csv row {}", k + 1);
        let mut row = nums(what, &["t"], &[t.times[k]])?;
        match t.planner.get(k).copied().flatten() {
            Some(p) => {
                row.extend([
                    p.outcome.name().to_owned(),
                    p.fallback.map_or("", |f| f.name()).to_owned(),
                    p.iterations.to_string(),
                    format!("{:.1}", p.solve_time.as_secs_f64() * 1e6),
                ]);
                row.extend(nums(
                    what,
                    &[
                        "cost",
                        "max_violation",
                        "collision_violation",
                        "linear_violation",
                    ],
                    &[
                        p.cost,
                        p.max_violation,
                        p.collision_violation,
                        p.linear_violation,
                    ],
                )?);
            }
            None => {
                row.push("none".into());
                row.extend(std::iter::repeat_n(String::new(), 7));
            }
        }
        rows.push(row);
    }
    Ok(csv_bytes(
        "t,status,fallback,iterations,solve_time_us,cost,max_violation,collision_violation,linear_violation",
        rows,
    ))
}

/// The planner block of `summary.json`: outcome counts and solve-time statistics.
pub fn planner_json(o: &OutcomeCounts, solve_time_us: Option<[f64; 3]>) -> serde_json::Value {
    json!({
        "converged": o.converged,
        "budget": o.budget,
        "infeasible": o.infeasible,
        "failed": o.failed,
        "fallback_steps": o.fallback,
        "no_estimate_steps": o.no_estimate,
        "scp_iterations": o.scp_iterations,
        "qp_iterations": o.qp_iterations,
        "solve_time_us": solve_time_us.map(|[median, p99, max]| json!({
            "median": median, "p99": p99, "max": max,
        })),
    })
}

#[allow(clippy::too_many_arguments)]
fn summary_json(
    scenario: &str,
    controller: &str,
    plant: &str,
    cl: &ClosedLoop,
    s: &Summary,
    tracking: Option<&TrackingMetrics>,
    episode: &EpisodeMetrics,
) -> Result<String> {
    let f = |k: &str, x: f64| finite(|| format!("summary.json: {k}"), x);
    let mut v = json!({
        "scenario": scenario,
        "controller": controller,
        "vehicle": plant,
        "seed": cl.world.seed,
        "steps": s.steps,
        "dt": cl.world.dt,
        "min_separation": f("min_separation", s.min_separation)?,
        "min_separation_time": f("min_separation_time", s.min_separation_time)?,
        "final_goal_error": f("final_goal_error", s.final_goal_error)?,
        "final_heading_error": f("final_heading_error", s.final_heading_error)?,
        "final_window": cl.summary.final_window,
        "last_goal_error": f("last_goal_error", s.last_goal_error)?,
        "last_heading_error": f("last_heading_error", s.last_heading_error)?,
        "settling_time": s.settling_time.map(|x| f("settling_time", x)).transpose()?,
        "collision_radius": cl.collision_radius(),
        "collision_steps": episode.collision_steps,
        "structure_collision_steps": episode.structure_collision_steps,
        "tracking_median": f("tracking_median", episode.tracking_median)?,
        "tracking_p95": f("tracking_p95", episode.tracking_p95)?,
    });
    if !episode.solve_times_us.is_empty() {
        let mut t = episode.solve_times_us.clone();
        t.sort_by(f64::total_cmp);
        let stats = [percentile(&t, 50.0), percentile(&t, 99.0), t[t.len() - 1]];
        v["planner"] = planner_json(&episode.outcomes, Some(stats));
    }
    if let Some(m) = tracking {
        v["peak_error"] = json!(f("peak_error", m.peak_error)?);
        v["peak_time"] = json!(f("peak_time", m.peak_time)?);
        v["return_time"] = json!(m.return_time.map(|x| f("return_time", x)).transpose()?);
        v["swim_mean_error"] = json!(f("swim_mean_error", m.swim_mean_error)?);
    }
    let mut text = serde_json::to_string_pretty(&v)?;
    text.push('\n');
    Ok(text)
}

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../../data/fonts/DejaVuSans.ttf");
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, bytes);
    });
}

/// The colours of paths.svg, from Okabe & Ito's colour-blind-safe set (the palette of
/// the repro figures): every series its own colour, and the circles dashed.
const ROBOT: RGBColor = RGBColor(0, 114, 178);
const DIVER: RGBColor = RGBColor(213, 94, 0);
const CIRCLE: RGBColor = RGBColor(204, 121, 167);
const GOAL: RGBColor = RGBColor(0, 158, 115);

fn paths_svg(name: &str, t: &Trajectory, cl: &ClosedLoop) -> Result<String> {
    register_font();
    let robot: Vec<(f64, f64)> = t.robot.iter().map(|r| (r[1], r[0])).collect();
    let divers: Vec<Vec<(f64, f64)>> = t
        .divers
        .iter()
        .map(|d| d.iter().map(|s| (s.state[1], s.state[0])).collect())
        .collect();
    let last = t.times.len().saturating_sub(1);
    let g = &t.divers[cl.goal.reference][last];
    let goal = cl.goal.goal(g.state[0], g.state[1], g.heading);
    // East (y) to the right, north (x) up: the plan view of docs/spec.md §1.
    let mut lo = (f64::INFINITY, f64::INFINITY);
    let mut hi = (f64::NEG_INFINITY, f64::NEG_INFINITY);
    for &(e, n) in robot.iter().chain(divers.iter().flatten()) {
        lo = (lo.0.min(e), lo.1.min(n));
        hi = (hi.0.max(e), hi.1.max(n));
    }
    // The goal widens the view unless it is far off (a goal 1e300 m away would leave
    // nothing else visible, and plotters cannot map such a point to pixels): then it is
    // named in the legend only.
    let span = (hi.0 - lo.0).max(hi.1 - lo.1).max(1.0);
    let goal_shown = goal.y.is_finite()
        && goal.x.is_finite()
        && (goal.y - lo.0).min(hi.0 - goal.y) > -50.0 * span
        && (goal.x - lo.1).min(hi.1 - goal.x) > -50.0 * span;
    if goal_shown {
        lo = (lo.0.min(goal.y), lo.1.min(goal.x));
        hi = (hi.0.max(goal.y), hi.1.max(goal.x));
    }
    let pad = 1.0;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (800, 700)).into_drawing_area();
        let e = |err: DrawingAreaErrorKind<_>| anyhow!("drawing: {err:?}");
        root.fill(&WHITE).map_err(e)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("{name}: paths ({})", cl.world.plant.name()),
                ("sans-serif", 20),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(lo.0 - pad..hi.0 + pad, lo.1 - pad..hi.1 + pad)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("y (east, m)")
            .y_desc("x (north, m)")
            .draw()
            .map_err(e)?;
        chart
            .draw_series(LineSeries::new(robot.clone(), ROBOT.stroke_width(2)))
            .map_err(e)?
            .label("robot")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], ROBOT.stroke_width(2)));
        for (i, d) in divers.iter().enumerate() {
            let a = chart
                .draw_series(LineSeries::new(d.clone(), DIVER.stroke_width(2)))
                .map_err(e)?;
            if i == 0 {
                a.label("divers").legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], DIVER.stroke_width(2))
                });
            }
            let (e0, n0) = d[0];
            let circle: Vec<(f64, f64)> = (0..=64)
                .map(|i| {
                    let a = i as f64 / 64.0 * std::f64::consts::TAU;
                    (e0 + 0.5 * a.cos(), n0 + 0.5 * a.sin())
                })
                .collect();
            let a = chart
                .draw_series(DashedLineSeries::new(circle, 5, 4, CIRCLE.stroke_width(2)))
                .map_err(e)?;
            if i == 0 {
                a.label("0.5 m around each diver's start").legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 6, y)], CIRCLE.stroke_width(2))
                });
            }
        }
        let goal_marker = (goal_shown).then(|| {
            EmptyElement::at((goal.y, goal.x))
                + Circle::new((0, 0), 7, GOAL.filled())
                + Circle::new((0, 0), 7, BLACK.stroke_width(1))
        });
        chart
            .draw_series(goal_marker)
            .map_err(e)?
            .label(if goal_shown {
                "final goal"
            } else {
                "final goal (far off the plot)"
            })
            .legend(|(x, y)| Circle::new((x + 9, y), 5, GOAL.filled()));
        chart
            .configure_series_labels()
            .border_style(BLACK)
            .draw()
            .map_err(e)?;
        root.present().map_err(e)?;
    }
    Ok(svg)
}
