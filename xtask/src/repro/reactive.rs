//! Paper Sec. IV: the potential field (Fig. 11 analogue), S3 around a static diver on the
//! coupled and the decoupled plants (Fig. 12), and S4 with and without velocity matching
//! and the integral (Fig. 13).

use anyhow::{Context, Result, anyhow};
use thaus::reactive::{DiverState, PotentialField};
use thaus::scenario::world::{ClosedLoop, VehicleKind};
use thaus::sim::{
    Summary, TrackingMetrics, Trajectory, run as simulate, summarize, tracking_metrics,
};

use super::Repro;
use crate::plot::{
    BLACK_INK, BLUE, Chart, GREEN, GREY, Heatmap, ORANGE, PURPLE, Series, VERMILLION, circle,
};

fn load(r: &Repro, file: &str) -> Result<ClosedLoop> {
    thaus::scenario::load(r.scenario(file))?
        .closed_loop()?
        .ok_or_else(|| anyhow!("{file} has no [world]"))
}

fn run_one(cl: &ClosedLoop, controller: Option<&str>) -> Result<Trajectory> {
    let mut c = cl.controller(controller)?;
    Ok(simulate(&cl.world, c.as_mut())?)
}

/// Plan view: east (y) to the right, north (x) up.
fn plan(t: &Trajectory) -> Vec<(f64, f64)> {
    t.robot.iter().map(|x| (x[1], x[0])).collect()
}

pub fn run(r: &mut Repro) -> Result<()> {
    r.progress("Fig. 11: potential field");
    let s3 = load(r, "s3_static_diver.toml")?;
    let s4 = load(r, "s4_moving_diver.toml")?;
    fig11(r)?;

    r.progress("Fig. 12: S3 on both plants");
    let mut s3_rows = Vec::new();
    let mut series = Vec::new();
    for (i, v) in [VehicleKind::Coupled, VehicleKind::Decoupled]
        .into_iter()
        .enumerate()
    {
        let cl = s3.with_vehicle(v)?;
        let t = run_one(&cl, None)?;
        let s = summarize(&t, &cl.goal, &cl.summary)?;
        let label = match v {
            VehicleKind::Coupled => "coupled model (Table IV)",
            VehicleKind::Decoupled => "decoupled channels (Table I)",
        };
        series.push(Series::line(label, [BLUE, VERMILLION][i], plan(&t)));
        s3_rows.push((label, s));
    }
    series.push(Series::dashed(
        "0.5 m around the diver",
        PURPLE,
        circle((0.0, 0.0), 0.5, 96),
    ));
    series.push(Series::dashed(
        "Q* = 0.8 m",
        GREY,
        circle((0.0, 0.0), 0.8, 96),
    ));
    series.push(Series::points("diver", BLACK_INK, vec![(0.0, 0.0)]));
    let g = s3.goal.goal(0.0, 0.0, 0.0);
    series.push(Series::points("goal", GREEN, vec![(g.y, g.x)]));
    series.push(Series::points(
        "start",
        ORANGE,
        vec![(s3.world.initial_robot[1], s3.world.initial_robot[0])],
    ));
    r.figure(
        "fig12_s3_paths",
        &Chart {
            title: "S3: potential field around a static diver (Fig. 12)".into(),
            x_label: "y (east, m)".into(),
            y_label: "x (north, m)".into(),
            series,
            equal_aspect: true,
            ..Default::default()
        },
    )?;

    r.progress("Fig. 13: S4 plain vs improved");
    let (a, b) = s4
        .swim
        .context("S4's reference diver has no swim schedule")?;
    let mut s4_rows = Vec::new();
    let mut series = Vec::new();
    for (i, (name, label)) in [
        ("plain", "potential field alone"),
        ("improved", "with velocity matching + integral"),
    ]
    .into_iter()
    .enumerate()
    {
        let t = run_one(&s4, Some(name))?;
        let e = s4.goal.errors(&t)?;
        series.push(Series::line(
            label,
            i,
            t.times.iter().copied().zip(e.iter().map(|x| x.0)).collect(),
        ));
        let m = tracking_metrics(&t, &s4.goal, a, b, s4.return_band, s4.swim_window)?;
        s4_rows.push((label, m));
    }
    let top = s4_rows
        .iter()
        .map(|(_, m)| m.peak_error)
        .fold(0.0, f64::max)
        * 1.1;
    series.push(Series::dashed(
        "0.2 m",
        7,
        vec![
            (0.0, s4.return_band),
            (s4.world.steps as f64 * s4.world.dt, s4.return_band),
        ],
    ));
    series.push(Series::dashed(
        "diver swims",
        3,
        vec![(a, 0.0), (a, top), (b, top), (b, 0.0)],
    ));
    r.figure(
        "fig13_s4_error",
        &Chart {
            title: "S4: position error to the goal, diver swimming 5–35 s (Fig. 13)".into(),
            x_label: "t (s)".into(),
            y_label: "‖p − p_goal‖ (m)".into(),
            series,
            y_range: Some((0.0, top)),
            ..Default::default()
        },
    )?;

    r.section(report(&s3, &s3_rows, &s4_rows, a, b));
    Ok(())
}

fn fig11(r: &mut Repro) -> Result<()> {
    // The plain field's potential, as a user would tune it: the S3 gains.
    let settings = thaus::reactive::ReactiveSettings::plain();
    let field = PotentialField::new(settings)?;
    let divers = [DiverState::at_rest(0.0, 0.0, 0.0)];
    let goal = field.goal(&divers[0]);
    let (lo, hi, n) = (-2.0, 2.0, 120);
    let step = (hi - lo) / n as f64;
    // Cells run over east (plot x) fastest, north (plot y) slowest; the repulsion grows
    // without bound near the diver, so the colour scale is capped at the potential of the
    // start of S3 to keep the attractive bowl visible.
    let cap = field.potential_xy(0.3, 2.5, &divers, &goal);
    let mut values = Vec::with_capacity(n * n);
    for j in 0..n {
        for i in 0..n {
            let (east, north) = (lo + (i as f64 + 0.5) * step, lo + (j as f64 + 0.5) * step);
            values.push(field.potential_xy(north, east, &divers, &goal).min(cap));
        }
    }
    let mut series = Vec::new();
    let m = 15;
    let d = (hi - lo) / m as f64;
    for j in 0..m {
        for i in 0..m {
            let (east, north) = (lo + (i as f64 + 0.5) * d, lo + (j as f64 + 0.5) * d);
            let g = field.gradient_xy(north, east, &divers, &goal);
            // The force is −∇U; arrows of fixed length show its direction.
            let (fe, fn_) = (-g.y, -g.x);
            let norm = fe.hypot(fn_);
            if norm < 1e-9 {
                continue;
            }
            let (ue, un) = (fe / norm * 0.35 * d, fn_ / norm * 0.35 * d);
            let tip = (east + ue, north + un);
            let head = |s: f64| (tip.0 - 0.4 * (ue - s * un), tip.1 - 0.4 * (un + s * ue));
            series.push(Series::line(
                "",
                7,
                vec![(east - ue, north - un), tip, head(0.5), tip, head(-0.5)],
            ));
        }
    }
    series.push(Series::dashed(
        "0.5 m: attraction off",
        VERMILLION,
        circle((0.0, 0.0), 0.5, 96),
    ));
    series.push(Series::dashed(
        "Q* = 0.8 m",
        ORANGE,
        circle((0.0, 0.0), 0.8, 96),
    ));
    series.push(Series::points(
        "diver (heading +x)",
        BLACK_INK,
        vec![(0.0, 0.0)],
    ));
    series.push(Series::points(
        "goal",
        GREEN,
        vec![(goal.pose.y, goal.pose.x)],
    ));
    r.figure(
        "fig11_potential",
        &Chart {
            title: "Potential U (capped) and force direction −∇U around a diver (Fig. 11)".into(),
            x_label: "y (east, m)".into(),
            y_label: "x (north, m)".into(),
            series,
            heatmap: Some(Heatmap {
                x: (lo, hi),
                y: (lo, hi),
                nx: n,
                ny: n,
                values,
            }),
            x_range: Some((lo, hi)),
            y_range: Some((lo, hi)),
            equal_aspect: true,
        },
    )
}

fn opt(v: Option<f64>) -> String {
    v.map_or_else(|| "never".to_owned(), |x| format!("{x:.2} s"))
}

fn report(
    s3: &ClosedLoop,
    s3_rows: &[(&str, Summary)],
    s4_rows: &[(&str, TrackingMetrics)],
    a: f64,
    b: f64,
) -> String {
    let mut md = String::from("## Reactive planning (paper Sec. IV, Figs. 11–13)\n\n");
    md.push_str(&format!(
        "Scenario files `data/scenarios/s3_static_diver.toml` and `s4_moving_diver.toml`; \
         closed loop in `thaus-sim` with noise on (seed in the file; motion-capture-grade \
         sensors, robot EKF and diver Kalman filter in the loop). Final errors are means \
         over the last {} s; \"settled\" is the first time after which position and \
         heading errors stay within {} m and {:.0}° to the end of the run.\n\n",
        s3.summary.final_window,
        s3.summary.position_tolerance,
        s3.summary.heading_tolerance.to_degrees()
    ));
    md.push_str("**S3, static diver (Fig. 12, `fig12_s3_paths`).**\n\n");
    md.push_str("| plant | min separation (true) | final position error | final heading error | settled at |\n");
    md.push_str("|---|---|---|---|---|\n");
    md.push_str("| paper's claim | > 0.5 m | ≤ 0.1 m | ≤ 10° | ≤ 60 s |\n");
    for (label, s) in s3_rows {
        md.push_str(&format!(
            "| {label} | {:.3} m (t = {:.2} s) | {:.3} m | {:.2}° | {} |\n",
            s.min_separation,
            s.min_separation_time,
            s.final_goal_error,
            s.final_heading_error.to_degrees(),
            opt(s.settling_time)
        ));
    }
    md.push_str(&format!(
        "\n**S4, diver swimming 0.25 m/s along +x from {a} s to {b} s (Fig. 13, `fig13_s4_error`).** \
         The paper claims the improved field has \"a quicker response, less peak error, and \
         smaller steady state error\".\n\n"
    ));
    md.push_str("| field | peak error | time to return within 0.2 m after the start | mean error, last 10 s of swimming |\n");
    md.push_str("|---|---|---|---|\n");
    for (label, m) in s4_rows {
        md.push_str(&format!(
            "| {label} | {:.3} m (t = {:.2} s) | {} | {:.3} m |\n",
            m.peak_error,
            m.peak_time,
            opt(m.return_time),
            m.swim_mean_error
        ));
    }
    if let [(_, p), (_, i)] = s4_rows {
        let better = i.peak_error < p.peak_error
            && i.return_time.unwrap_or(f64::INFINITY) < p.return_time.unwrap_or(f64::INFINITY)
            && i.swim_mean_error < p.swim_mean_error;
        md.push_str(&format!(
            "\nImproved better on all three measures: **{}**. The plain field lags the \
             swimming diver by about 1 m (its damping −k_d·V opposes the very velocity it \
             needs) and returns within 0.2 m only after the diver stops.\n",
            if better { "yes" } else { "NO" }
        ));
    }
    md.push_str(
        "\nFig. 11 (`fig11_potential`): the plain field's potential around a diver at the \
         origin heading +x, capped at its value at the S3 start, with arrows along −∇U.\n",
    );
    md
}
