//! Paper Sec. V: S5 solved by OLRHC and PCLRHC (Figs. 14 and 15), with both κ sources,
//! and the exact collision probability of every planned stage.

use anyhow::{Context, Result};
use thaus::chance::collision_probability;
use thaus::rhc::{KappaSource, Plan, PlanStatus, Planner, Propagation};

use super::Repro;
use crate::plot::{Chart, Series, circle, ellipse};

/// Belief ellipses are drawn at this many standard deviations.
const ELLIPSE_SIGMAS: f64 = 2.0;

pub(super) struct Row {
    pub mode: Propagation,
    pub kappa: KappaSource,
    pub plan: Plan,
    pub delta: f64,
    pub probability: Vec<f64>,
    pub min_separation: f64,
    pub goal_distance: f64,
}

impl Row {
    /// The largest exact collision probability over the stages.
    pub fn max_probability(&self) -> f64 {
        self.probability.iter().copied().fold(0.0f64, f64::max)
    }
}

/// One cold solve of S5 (`data/scenarios/s5_rendezvous.toml`) in `mode` with `kappa`
/// and `settings`, with the exact collision probability of every planned stage.
pub(super) fn solve_s5(
    scenario: &thaus::scenario::Scenario,
    mode: Propagation,
    kappa: KappaSource,
    settings: thaus::rhc::ScpSettings,
) -> Result<Row> {
    let spec = scenario.planning.as_ref().context("S5 has no [planning]")?;
    let (robot, divers) = spec.beliefs("planning")?;
    let mut problem = spec.problem("planning", &scenario.hulls()?.model)?;
    problem.mode = mode;
    problem.collision.kappa = kappa;
    let radius = problem.combined_radius();
    let delta = problem.collision.delta;
    let mut planner = Planner::new(problem, settings)?;
    let plan = planner.step(&robot, &divers)?.clone();
    let t = &plan.trajectory;
    let m = t.horizon();
    let mut probability = Vec::with_capacity(m);
    let mut min_separation = f64::INFINITY;
    for i in 1..=m {
        let (robot, diver) = (t.robot(i), t.diver(i, 0));
        let sc =
            robot.cov.fixed_view::<2, 2>(0, 0).into_owned() + diver.cov.fixed_view::<2, 2>(0, 0);
        let off =
            nalgebra::Vector2::new(robot.mean[0] - diver.mean[0], robot.mean[1] - diver.mean[1]);
        probability.push(collision_probability(&off, radius, &sc)?);
        min_separation = min_separation.min(off.norm());
    }
    let (end, goal) = (t.means()[m], t.goal(m));
    let goal_distance = ((end[0] - goal[0]).powi(2) + (end[1] - goal[1]).powi(2)).sqrt();
    Ok(Row {
        mode,
        kappa,
        plan,
        delta,
        probability,
        min_separation,
        goal_distance,
    })
}

pub(super) fn mode_name(m: Propagation) -> &'static str {
    match m {
        Propagation::OpenLoop => "OL",
        Propagation::PartiallyClosedLoop => "PCL",
    }
}

pub(super) fn kappa_name(k: KappaSource) -> &'static str {
    match k {
        KappaSource::Table => "table",
        KappaSource::SmallObject => "small-object",
    }
}

pub fn run(r: &mut Repro) -> Result<()> {
    let scenario = thaus::scenario::load(r.scenario("s5_rendezvous.toml"))?;
    let spec = scenario.planning.as_ref().context("S5 has no [planning]")?;
    let settings = spec.settings("planning")?;
    let mut rows = Vec::new();
    for mode in [Propagation::OpenLoop, Propagation::PartiallyClosedLoop] {
        for kappa in [KappaSource::Table, KappaSource::SmallObject] {
            r.progress(&format!("S5 {} / {}", mode_name(mode), kappa_name(kappa)));
            rows.push(solve_s5(&scenario, mode, kappa, settings)?);
        }
    }
    for (stem, mode, title) in [
        (
            "fig14_olrhc",
            Propagation::OpenLoop,
            "Fig. 14 analogue: OLRHC plan for S5 (table κ)",
        ),
        (
            "fig15_pclrhc",
            Propagation::PartiallyClosedLoop,
            "Fig. 15 analogue: PCLRHC plan for S5 (table κ)",
        ),
    ] {
        let row = rows
            .iter()
            .find(|x| x.mode == mode && x.kappa == KappaSource::Table)
            .context("case computed above")?;
        r.figure(stem, &figure(title, &row.plan))?;
    }
    r.section(report(&rows));
    Ok(())
}

/// Plan view, as the other figures: east (y) to the right, north (x) up.
fn figure(title: &str, plan: &Plan) -> Chart {
    let plan = &plan.trajectory;
    let m = plan.horizon();
    let swap = |v: Vec<(f64, f64)>| v.into_iter().map(|(x, y)| (y, x)).collect::<Vec<_>>();
    let mut series = vec![
        Series::line(
            "robot plan (means)",
            0,
            plan.means().iter().map(|x| (x[1], x[0])).collect(),
        ),
        Series::line(
            "diver prediction (means)",
            1,
            plan.diver_means(0).iter().map(|x| (x[1], x[0])).collect(),
        ),
        Series::points(
            "goal",
            2,
            plan.goals().iter().map(|g| (g[1], g[0])).collect(),
        ),
    ];
    for i in (0..=m).step_by(4.max(m / 5)) {
        let (robot, diver) = (plan.robot(i), plan.diver(i, 0));
        let (rc, dc) = (robot.cov, diver.cov);
        let label = |s: &str| if i == 0 { s.to_owned() } else { String::new() };
        series.push(Series::dashed(
            &label(&format!("robot belief ({ELLIPSE_SIGMAS}σ)")),
            0,
            swap(ellipse(
                (robot.mean[0], robot.mean[1]),
                [[rc[(0, 0)], rc[(0, 1)]], [rc[(1, 0)], rc[(1, 1)]]],
                ELLIPSE_SIGMAS,
                72,
            )),
        ));
        series.push(Series::dashed(
            &label(&format!("diver belief ({ELLIPSE_SIGMAS}σ)")),
            1,
            swap(ellipse(
                (diver.mean[0], diver.mean[1]),
                [[dc[(0, 0)], dc[(0, 1)]], [dc[(1, 0)], dc[(1, 1)]]],
                ELLIPSE_SIGMAS,
                72,
            )),
        ));
    }
    let last = &plan.means()[m];
    let diver = &plan.diver_means(0)[m];
    series.push(Series::line(
        "robot 0.5 m circle (stage m)",
        6,
        swap(circle((last[0], last[1]), 0.5, 72)),
    ));
    series.push(Series::line(
        "diver 0.5 m circle (stage m)",
        3,
        swap(circle((diver[0], diver[1]), 0.5, 72)),
    ));
    Chart {
        title: title.to_owned(),
        x_label: "east y (m)".into(),
        y_label: "north x (m)".into(),
        series,
        x_range: Some((-4.0, 4.0)),
        y_range: Some((-2.0, 8.0)),
        equal_aspect: true,
        ..Chart::default()
    }
}

pub(super) fn status(plan: &Plan) -> String {
    match plan.status {
        PlanStatus::Converged => "converged".into(),
        PlanStatus::Stopped(_) => "budget exceeded (best feasible)".into(),
        PlanStatus::Infeasible(fallback) => format!("**infeasible**, fallback {fallback:?}"),
    }
}

fn report(rows: &[Row]) -> String {
    let mut md = String::from("## S5: OLRHC vs PCLRHC (Figs. 14–15)\n\n");
    md.push_str(
        "Paper: OL is pushed away from the goal by the growth of uncertainty; PCL reaches \
         close to the goal. One horizon solve of `data/scenarios/s5_rendezvous.toml` \
         (m = 20, dt = 0.25 s) per row; `exact max P` is the largest exact collision \
         probability over stages 1..m (from `thaus-chance`), against δ = 0.01.\n\n",
    );
    md.push_str("| mode | κ | status | iterations | cost | final distance to goal (m) | min predicted separation (m) | exact max P | max violation |\n|---|---|---|---|---|---|---|---|---|\n");
    for row in rows {
        let maxp = row.max_probability();
        md.push_str(&format!(
            "| {} | {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3e}{} | {:.3e} |\n",
            mode_name(row.mode),
            kappa_name(row.kappa),
            status(&row.plan),
            row.plan.info.scp_iterations,
            row.plan.trajectory.cost(),
            row.goal_distance,
            row.min_separation,
            maxp,
            if maxp <= row.delta {
                " ≤ δ"
            } else {
                " > δ"
            },
            row.plan.trajectory.max_violation(),
        ));
    }
    md.push_str("\nExact collision probability at every stage:\n\n| stage |");
    for row in rows {
        md.push_str(&format!(
            " {} / {} |",
            mode_name(row.mode),
            kappa_name(row.kappa)
        ));
    }
    md.push_str("\n|---|");
    for _ in rows {
        md.push_str("---|");
    }
    md.push('\n');
    let m = rows.first().map_or(0, |r| r.probability.len());
    for i in 0..m {
        md.push_str(&format!("| {} |", i + 1));
        for row in rows {
            md.push_str(&format!(" {:.2e} |", row.probability[i]));
        }
        md.push('\n');
    }
    let pcl_table = rows
        .iter()
        .find(|r| r.mode == Propagation::PartiallyClosedLoop && r.kappa == KappaSource::Table);
    if let Some(row) = pcl_table {
        let ok = row.plan.is_feasible() && row.probability.iter().all(|p| *p <= row.delta);
        md.push_str(&format!(
            "\nPCL with the table κ: exact P ≤ δ at every stage: **{}**.\n",
            if ok { "yes" } else { "NO" }
        ));
    }
    // What the rows show, from the rows (the distance to the goal at stage m).
    let distance = |mode: Propagation| {
        rows.iter()
            .filter(|r| r.mode == mode)
            .map(|r| {
                let t = &r.plan.trajectory;
                let m = t.horizon();
                (t.means()[m].fixed_rows::<2>(0) - t.goal(m)).norm()
            })
            .fold(f64::NAN, f64::max)
    };
    md.push_str(&format!(
        "\nOL is pushed away from the goal: its open-loop covariances grow to σ ≈ 1 m by \
         the last stages, and the tightened walls and the κ-ellipse around the diver leave \
         only points far from it (final distance up to {:.2} m); PCL ends within {:.2} m. \
         A row whose status is `infeasible` is the planner's flagged least-violating plan, \
         never labelled safe. The small-object κ is not conservative here (E8): with it the \
         exact probability can exceed δ on a plan that satisfies its constraints.\n",
        distance(Propagation::OpenLoop),
        distance(Propagation::PartiallyClosedLoop)
    ));
    md
}
