//! Benchmark B1 (docs/spec.md §5): receding-horizon solve times for S5 across horizons, for the
//! cases of [`thaus::b1::cases`], each cold and warm (see [`thaus::b1`]). Every case is
//! solved `REPS` times in this process; the wall time of each solve gives the median and
//! the 90th percentile.

use std::time::Instant;

use anyhow::{Result, anyhow};
use serde_json::{Value, json};
use thaus::b1::{Run, cases};
use thaus::rhc::{Plan, PlanStatus};

/// Solves per case.
const REPS: usize = 25;

/// One measured case.
pub struct Case {
    pub formulation: &'static str,
    pub mode: &'static str,
    pub m: usize,
    pub start: &'static str,
    pub median_us: f64,
    pub p90_us: f64,
    pub iterations: usize,
    /// Interior-point iterations of the measured solve, summed over its SCP iterations.
    pub qp_iterations: u32,
    /// The plan's exact cost, to check that a refactoring changes no result.
    pub cost: f64,
    pub status: String,
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    let k = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[k]
}

/// The status as the table and `horizon.json` name it.
fn status_name(plan: &Plan) -> &'static str {
    match plan.status {
        PlanStatus::Converged => "Converged",
        PlanStatus::Stopped(_) => "BudgetExceeded",
        PlanStatus::Infeasible(_) => "Infeasible",
    }
}

/// Runs every B1 case and returns them.
pub fn run_cases(progress: &dyn Fn(&str)) -> Result<Vec<Case>> {
    let path = crate::root().join("data/scenarios/s5_rendezvous.toml");
    let mut out = Vec::new();
    // `write` takes the targets from the first case of each (mode, m): B1 proper.
    for case in &cases() {
        let (name, fname, m) = (case.mode_name(), case.solver_name(), case.horizon);
        progress(&format!("B1 {name} m={m} {fname}"));
        let mut run = Run::new(&path, case).map_err(|e| anyhow!(e))?;
        for start in ["cold", "warm"] {
            let mut times = Vec::with_capacity(REPS);
            let mut iterations = 0;
            let mut qp_iterations = 0;
            let mut cost = f64::NAN;
            let mut status = "";
            for _ in 0..REPS {
                let t = Instant::now();
                let mut plan = run.cold()?;
                let mut elapsed = t.elapsed();
                if start == "warm" {
                    let t = Instant::now();
                    plan = run.warm()?;
                    elapsed = t.elapsed();
                }
                (iterations, qp_iterations, cost, status) = (
                    plan.info.scp_iterations,
                    plan.info.qp_iterations,
                    plan.trajectory.cost(),
                    status_name(plan),
                );
                times.push(elapsed.as_secs_f64() * 1e6);
            }
            times.sort_by(f64::total_cmp);
            out.push(Case {
                formulation: fname,
                mode: name,
                m,
                start,
                median_us: percentile(&times, 0.5),
                p90_us: percentile(&times, 0.9),
                iterations,
                qp_iterations,
                cost,
                status: status.to_owned(),
            });
        }
    }
    Ok(out)
}

/// Writes `target/bench/horizon.json` and prints a table with the targets.
pub fn write(cases: &[Case]) -> Result<Value> {
    let entries: Vec<Value> = cases
        .iter()
        .map(|c| {
            json!({
                "formulation": c.formulation, "mode": c.mode, "m": c.m, "start": c.start,
                "median_us": c.median_us, "p90_us": c.p90_us,
                "iterations": c.iterations, "qp_iterations": c.qp_iterations,
                "cost": c.cost, "status": c.status,
            })
        })
        .collect();
    let find = |mode: &str, m: usize, start: &str| {
        cases
            .iter()
            .find(|c| c.mode == mode && c.m == m && c.start == start)
            .map(|c| c.median_us)
    };
    let growth = match (find("pcl", 20, "warm"), find("pcl", 160, "warm")) {
        (Some(a), Some(b)) => (b / a).powf(1.0 / 3.0),
        _ => f64::NAN,
    };
    let summary = json!({
        "benchmark": "B1",
        "reps_per_case": REPS,
        "cases": entries,
        "targets": {
            "warm_pcl_m20_median_us": { "measured": find("pcl", 20, "warm"), "target": 1000.0 },
            "cold_pcl_m20_median_us": { "measured": find("pcl", 20, "cold"), "target": 5000.0 },
            "warm_growth_per_doubling_20_to_160": { "measured": growth, "target": 2.3 },
        },
    });
    let dir = crate::root().join("target/bench");
    std::fs::create_dir_all(&dir)?;
    std::fs::write(
        dir.join("horizon.json"),
        serde_json::to_string_pretty(&summary)?,
    )?;
    println!(
        "{:<10} {:<5} {:>4} {:<5} {:>12} {:>12} {:>5} {:>6}  status",
        "solver", "mode", "m", "start", "median µs", "p90 µs", "iter", "ipm"
    );
    for c in cases {
        println!(
            "{:<10} {:<5} {:>4} {:<5} {:>12.0} {:>12.0} {:>5} {:>6}  {}",
            c.formulation,
            c.mode,
            c.m,
            c.start,
            c.median_us,
            c.p90_us,
            c.iterations,
            c.qp_iterations,
            c.status
        );
    }
    println!("warm growth per doubling (m = 20 → 160): {growth:.2}");
    Ok(summary)
}
