//! Issue 14: the first-order-correct SCP against the zero-order one. S5 in all four
//! combinations of mode and κ with each variant (status, cost, distance to the goal,
//! exact collision probability, certificate), and S5-CL PCLRHC on paired episodes with
//! the zero-order subproblems, the first-order-correct ones and multi-start cold steps.

use anyhow::{Context, Result};
use thaus::rhc::{KappaSource, Propagation, ScpSettings};
use thaus::sim::campaign::ControllerSummary;
use thaus::sim::summarize_campaign;
use toml::{Table, Value};

use super::Repro;
use super::planning::{Row, kappa_name, mode_name, solve_s5, status};

/// Paired PCLRHC episodes per variant: about 20 s each on this 2-core machine.
const RUNS: u64 = 200;
/// The campaign seed (that of the S5-CL campaign).
const SEED: u64 = 2025;

/// The closed-loop variants: the `[planning.solver]` key each sets, if any.
const VARIANTS: [(&str, Option<&str>); 3] = [
    ("zero-order (default)", None),
    (
        "first-order (`constraint_sensitivity`)",
        Some("constraint_sensitivity"),
    ),
    (
        "multi-start cold steps (`multi_start`)",
        Some("multi_start"),
    ),
];

struct Closed {
    name: &'static str,
    summary: ControllerSummary,
    wall: f64,
}

pub fn run(r: &mut Repro) -> Result<()> {
    let scenario = thaus::scenario::load(r.scenario("s5_rendezvous.toml"))?;
    let spec = scenario.planning.as_ref().context("S5 has no [planning]")?;
    let zero = spec.settings("planning")?;
    let first = ScpSettings {
        constraint_sensitivity: true,
        ..zero
    };
    let mut rows: Vec<(Row, Row)> = Vec::new();
    for mode in [Propagation::OpenLoop, Propagation::PartiallyClosedLoop] {
        for kappa in [KappaSource::Table, KappaSource::SmallObject] {
            r.progress(&format!("S5 {} / {}", mode_name(mode), kappa_name(kappa)));
            rows.push((
                solve_s5(&scenario, mode, kappa, zero)?,
                solve_s5(&scenario, mode, kappa, first)?,
            ));
        }
    }

    let file = r.scenario("s5_closed_loop.toml");
    let text =
        std::fs::read_to_string(&file).with_context(|| format!("reading {}", file.display()))?;
    let base: Table = text.parse().context("S5-CL is not TOML")?;
    let names = ["pclrhc".to_owned()];
    let mut closed = Vec::new();
    for (i, (name, key)) in VARIANTS.iter().enumerate() {
        let mut t = base.clone();
        if let Some(key) = key {
            super::faults::set(&mut t, &["planning", "solver", key], Value::Boolean(true))?;
        }
        let path = file.with_file_name(format!("s5_closed_loop+optimality{i}.toml"));
        let cl = thaus::scenario::parse(&path, &toml::to_string(&t)?)?
            .closed_loop()?
            .context("S5-CL has no closed-loop sections")?;
        let campaign = super::campaign::run_with_progress(
            r,
            &cl,
            &names,
            RUNS,
            SEED,
            &format!("S5-CL PCLRHC, {name}"),
            |n| cl.controller(Some(n)),
        )?;
        let summary = summarize_campaign(&campaign)
            .pop()
            .context("one controller was run")?;
        closed.push(Closed {
            name,
            summary,
            wall: campaign.wall_time.as_secs_f64(),
        });
    }
    r.section(report(&rows, &closed));
    Ok(())
}

fn report(rows: &[(Row, Row)], closed: &[Closed]) -> String {
    let mut md = String::from(
        "## The planner's optimality: first-order-correct against zero-order SCP (issue 14)\n\n",
    );
    md.push_str(
        "S5 (`data/scenarios/s5_rendezvous.toml`, its `[planning.solver]` settings), one cold \
         solve per row. *Zero-order* subproblems hold Σ, κ and the wall tightening fixed at \
         the plan they are built at (the default); *first-order* ones add the chance \
         constraints' covariance sensitivities to the linear terms \
         (`constraint_sensitivity = true`, docs/optimality.md). `nlp_kkt` is the certificate \
         of the planning problem; `converged` requires it ≤ 1e-3. Exact max P is the \
         largest exact collision probability over the stages, against δ = 0.01.\n\n\
         | mode | κ | variant | status | iterations | cost | final distance to goal (m) | exact max P | nlp_kkt |\n\
         |---|---|---|---|---|---|---|---|---|\n",
    );
    for (zero, first) in rows {
        for (variant, row) in [("zero-order", zero), ("first-order", first)] {
            md.push_str(&format!(
                "| {} | {} | {variant} | {} | {} | {:.3} | {:.3} | {:.3e} | {:.1e} |\n",
                mode_name(row.mode),
                kappa_name(row.kappa),
                status(&row.plan),
                row.plan.info.scp_iterations,
                row.plan.trajectory.cost(),
                row.goal_distance,
                row.max_probability(),
                row.plan.info.nlp_kkt.residual,
            ));
        }
    }
    md.push_str(&format!(
        "\nS5-CL (`data/scenarios/s5_closed_loop.toml`), PCLRHC only, {RUNS} episodes of seed \
         {SEED} per variant: episode k of every variant has the same truth and measurement \
         noise (paired episodes), so the differences are the planner's. Infeasible: the \
         share of planned steps that ended `infeasible` (and fell back). Wall time on this \
         machine, all worker threads; its ratio to the zero-order run of the same \
         `cargo xtask repro`.\n\n\
         | variant | collision step rate (Wilson 95 %) | infeasible steps | converged steps | tracking error median / p95 (m) | SCP iterations per step | wall time (s) | ratio |\n\
         |---|---|---|---|---|---|---|---|\n",
    ));
    let base = closed.first().map_or(f64::NAN, |c| c.wall);
    for c in closed {
        let s = &c.summary;
        let o = &s.outcomes;
        let planned = (o.converged + o.budget + o.infeasible + o.failed).max(1) as f64;
        md.push_str(&format!(
            "| {} | {:.4} [{:.4}, {:.4}] ({} of {}) | {:.2} % ({}) | {:.2} % | {:.3} / {:.3} | {:.2} | {:.1} | {:.2}× |\n",
            c.name,
            s.collision_step_rate,
            s.collision_step_rate_wilson.0,
            s.collision_step_rate_wilson.1,
            s.collision_steps,
            s.steps,
            100.0 * o.infeasible as f64 / planned,
            o.infeasible,
            100.0 * o.converged as f64 / planned,
            s.tracking_median,
            s.tracking_p95,
            o.scp_iterations as f64 / planned,
            c.wall,
            c.wall / base,
        ));
    }
    md
}
