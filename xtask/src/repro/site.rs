//! S6, the work site (issue 17): one episode of each controller drawn among the site's
//! structures, and a campaign of both controllers with the hull the file gives the
//! controllers' models and with it 20 % lighter and 20 % heavier than the truth's
//! (`[vehicle.model]`: every coefficient of Table IV scaled), diver and structure
//! collisions counted apart.

use anyhow::{Context, Result};
use thaus::core::obstacle::Obstacle;
use thaus::dynamics::coupled::VehicleParams;
use thaus::scenario::ClosedLoop;
use thaus::sim::campaign::ControllerSummary;
use thaus::sim::{run as simulate, summarize, summarize_campaign};
use toml::{Table, Value};

use super::Repro;
use crate::plot::{
    BLACK_INK, BLUE, Chart, GREEN, GREY, ORANGE, PURPLE, Series, VERMILLION, circle,
};

/// Episodes per controller and hull: 100 episodes of 120 steps.
const RUNS: u64 = 100;
/// The campaign seed.
const SEED: u64 = 2025;
/// The models' hull relative to the truth's, per row of the table.
const HULLS: [(&str, f64); 3] = [
    ("hull as the truth's", 1.0),
    ("model hull −20 %", 0.8),
    ("model hull +20 %", 1.2),
];

fn closed_loop(path: &std::path::Path, t: &Table) -> Result<ClosedLoop> {
    thaus::scenario::parse(path, &toml::to_string(t)?)?
        .closed_loop()?
        .context("S6 has no closed-loop sections")
}

/// `[vehicle.model]` with every coefficient of Table IV times `f`.
fn scaled_model(t: &mut Table, f: f64) {
    let h = VehicleParams::table_iv();
    let mut m = Table::new();
    for (k, v) in [
        ("m", h.m),
        ("iz", h.iz),
        ("x_udot", h.x_udot),
        ("y_vdot", h.y_vdot),
        ("n_rdot", h.n_rdot),
        ("x_uu", h.x_uu),
        ("y_vv", h.y_vv),
        ("n_rr", h.n_rr),
    ] {
        m.insert(k.into(), Value::Float(v * f));
    }
    let mut vehicle = Table::new();
    vehicle.insert("preset".into(), Value::String("vlbv300".into()));
    vehicle.insert("model".into(), Value::Table(m));
    t.insert("vehicle".into(), Value::Table(vehicle));
}

pub fn run(r: &mut Repro) -> Result<()> {
    let file = r.scenario("s6_work_site.toml");
    let text =
        std::fs::read_to_string(&file).with_context(|| format!("reading {}", file.display()))?;
    let base: Table = text.parse().context("S6 is not TOML")?;
    let cl = closed_loop(&file, &base)?;
    let names: Vec<String> = cl
        .controller_names()
        .iter()
        .map(|s| s.to_string())
        .collect();

    // One episode of each controller (the file's seed).
    r.progress("S6 paths");
    let mut series = Vec::new();
    let mut runs = Vec::new();
    for (i, name) in names.iter().enumerate() {
        let mut c = cl.controller(Some(name))?;
        let t = simulate(&cl.world, c.as_mut())?;
        let s = summarize(&t, &cl.goal, &cl.summary)?;
        series.push(Series::line(
            name,
            [BLUE, VERMILLION][i % 2],
            t.robot.iter().map(|x| (x[1], x[0])).collect(),
        ));
        if i == 0 {
            let d = &t.divers[0];
            series.push(Series::line(
                "diver (true)",
                PURPLE,
                d.iter().map(|s| (s.state[1], s.state[0])).collect(),
            ));
            let last = &d[d.len() - 1];
            let g = cl.goal.goal(last.state[0], last.state[1], last.heading);
            series.push(Series::points(
                "station (at the end)",
                GREEN,
                vec![(g.y, g.x)],
            ));
        }
        runs.push((name.clone(), s));
    }
    for (k, o) in cl.world.obstacles.iter().enumerate() {
        let label = if k == 0 { "structures" } else { "" };
        let points = match o {
            Obstacle::Circle { centre, radius } => circle((centre.x, centre.y), *radius, 48)
                .into_iter()
                .map(|(x, y)| (y, x))
                .collect(),
            Obstacle::Polygon { vertices, .. } => vertices
                .iter()
                .chain(vertices.first())
                .map(|v| (v.y, v.x))
                .collect(),
        };
        series.push(Series::line(label, BLACK_INK, points));
    }
    let x0 = cl.world.initial_robot;
    series.push(Series::points("start", ORANGE, vec![(x0[1], x0[0])]));
    if let Some(w) = &cl.world.walls {
        let (a, b, c, d) = (w.x_min, w.x_max, w.y_min, w.y_max);
        series.push(Series::dashed(
            "site bounds",
            GREY,
            vec![(c, a), (d, a), (d, b), (c, b), (c, a)],
        ));
    }
    r.figure(
        "s6_work_site_paths",
        &Chart {
            title: "S6: a work site (hull section, pilings, 0.2 m/s current)".into(),
            x_label: "y (east, m)".into(),
            y_label: "x (north, m)".into(),
            series,
            equal_aspect: true,
            ..Default::default()
        },
    )?;

    let mut rows = Vec::new();
    for (i, (label, f)) in HULLS.iter().enumerate() {
        let mut t = base.clone();
        if *f != 1.0 {
            scaled_model(&mut t, *f);
        }
        let path = file.with_file_name(format!("s6_work_site+hull{i}.toml"));
        let cl = closed_loop(&path, &t)?;
        let campaign = super::campaign::run_with_progress(
            r,
            &cl,
            &names,
            RUNS,
            SEED,
            &format!("S6, {label}"),
            |n| cl.controller(Some(n)),
        )?;
        rows.push((
            *label,
            summarize_campaign(&campaign),
            campaign.wall_time.as_secs_f64(),
        ));
    }
    r.section(report(&runs, &rows));
    Ok(())
}

fn interval(p: (f64, f64)) -> String {
    format!("[{:.4}, {:.4}]", p.0, p.1)
}

fn report(
    runs: &[(String, thaus::sim::Summary)],
    rows: &[(&str, Vec<ControllerSummary>, f64)],
) -> String {
    let mut md = String::from("## S6: a work site (issue 17)\n\n");
    md.push_str(
        "`data/scenarios/s6_work_site.toml`: reach and hold a station 1.5 m to the port side \
         of a diver who works 1 m off a hull section (stationary, 5 cm jitter), past a row of \
         three pilings, in a 0.2 m/s current onto the hull; 30 s, 120 steps; the potential \
         field (S4's gains, the structures' repulsion) and PCLRHC (the site's structures as \
         chance constraints). Figure `s6_work_site_paths`: one episode of each (the file's \
         seed). Its summary: \n\n\
         | controller | final goal error (m) | final heading error (rad) | min separation from the diver (m) |\n|---|---|---|---|\n",
    );
    for (name, s) in runs {
        md.push_str(&format!(
            "| {name} | {:.3} | {:.3} | {:.3} |\n",
            s.final_goal_error, s.final_heading_error, s.min_separation
        ));
    }
    md.push_str(&format!(
        "\nBoth hold the lit side towards the diver: the potential field's goal heading looks \
         at it, and PCLRHC's cost weighs the heading error towards it \
         (`[planning.cost] q_heading = 2.0`).\n\n\
         Campaign: {RUNS} episodes per controller and hull, seed {SEED} (paired episodes). \
         A diver collision step: true separation below R = 1 m; a structure collision step: \
         the robot's disc (0.5 m) touches a structure. Intervals 95 %: Wilson on the steps, \
         Clopper–Pearson on the episodes. The hull rows give the controllers' models \
         (filters and planner) every coefficient of Table IV times 0.8 or 1.2 \
         (`[vehicle.model]`), the truth keeps Table IV.\n\n\
         | hull | controller | diver collision steps (Wilson 95 %) | episodes with one (CP 95 %) | structure collision steps (Wilson 95 %) | episodes with one (CP 95 %) | tracking error median / p95 (m) | infeasible steps | wall (s) |\n\
         |---|---|---|---|---|---|---|---|---|\n"
    ));
    for (label, summaries, wall) in rows {
        for s in summaries {
            let o = &s.outcomes;
            let planned = o.converged + o.budget + o.infeasible + o.failed;
            md.push_str(&format!(
                "| {label} | {} | {} of {}, {:.4} {} | {} of {} {} | {} of {}, {:.4} {} | {} of {} {} | {:.3} / {:.3} | {} | {wall:.1} |\n",
                s.name,
                s.collision_steps,
                s.steps,
                s.collision_step_rate,
                interval(s.collision_step_rate_wilson),
                s.episodes_with_collision,
                s.episodes,
                interval(s.episodes_with_collision_ci),
                s.structure_collision_steps,
                s.steps,
                s.structure_collision_step_rate,
                interval(s.structure_collision_step_rate_wilson),
                s.episodes_with_structure_collision,
                s.episodes,
                interval(s.episodes_with_structure_collision_ci),
                s.tracking_median,
                s.tracking_p95,
                if planned > 0 {
                    format!("{} of {planned}", o.infeasible)
                } else {
                    "—".into()
                },
            ));
        }
    }
    md
}
