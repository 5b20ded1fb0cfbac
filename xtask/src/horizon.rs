//! Benchmark B1 (spec §5): receding-horizon solve times for S5 across horizons.
//!
//! PCL for m ∈ {10, 20, 40, 80, 160} and OL for m ∈ {10, 20}, each cold (zero initial
//! plan, from the S5 beliefs) and warm (a receding-horizon `step` right after the cold
//! solve, at the beliefs the cold plan predicted for stage 1: the planner starts from
//! that plan shifted by one stage). The diver keeps
//! swimming and the walls are S5's. Every case is solved `REPS` times in this process;
//! the wall time of each solve gives the median and the 90th percentile.

use std::time::Instant;

use anyhow::{Context, Result};
use serde_json::{Value, json};
use thaus::rhc::{Mode, Planner};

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

/// Runs every B1 case and returns them.
pub fn run_cases(progress: &dyn Fn(&str)) -> Result<Vec<Case>> {
    let path = crate::root().join("data/scenarios/s5_rendezvous.toml");
    let scenario = thaus::scenario::load(&path)?;
    let spec = scenario
        .planning
        .as_ref()
        .context("S5 has no [planning] section")?;
    let (robot0, divers0) = spec.beliefs("planning")?;
    let settings = spec.settings("planning")?;
    use thaus::rhc::{ClarabelSettings, PlannerSettings, QpBackend, RiccatiSettings};
    let riccati = QpBackend::Riccati(RiccatiSettings::default());
    let banded = QpBackend::Banded(ClarabelSettings::default());
    let condensed = QpBackend::Condensed(ClarabelSettings::default());
    // B1 proper (the Riccati interior-point method, the default), then the two Clarabel
    // layouts on the horizons where they could compete, for the comparison the planner's
    // docs quote. `write` takes the targets from the first case of each (mode, m).
    let cases: &[(&'static str, Mode, usize, QpBackend)] = &[
        ("pcl", Mode::PartiallyClosedLoop, 10, riccati),
        ("pcl", Mode::PartiallyClosedLoop, 20, riccati),
        ("pcl", Mode::PartiallyClosedLoop, 40, riccati),
        ("pcl", Mode::PartiallyClosedLoop, 80, riccati),
        ("pcl", Mode::PartiallyClosedLoop, 160, riccati),
        ("ol", Mode::OpenLoop, 10, riccati),
        ("ol", Mode::OpenLoop, 20, riccati),
        ("pcl", Mode::PartiallyClosedLoop, 10, banded),
        ("pcl", Mode::PartiallyClosedLoop, 20, banded),
        ("pcl", Mode::PartiallyClosedLoop, 40, banded),
        ("pcl", Mode::PartiallyClosedLoop, 80, banded),
        ("pcl", Mode::PartiallyClosedLoop, 10, condensed),
        ("pcl", Mode::PartiallyClosedLoop, 20, condensed),
    ];
    let mut out = Vec::new();
    for &(name, mode, m, qp) in cases {
        let fname = qp.name();
        progress(&format!("B1 {name} m={m} {fname}"));
        let mut problem = spec.problem("planning")?;
        problem.mode = mode;
        problem.horizon = m;
        let mut planner = Planner::new(problem, PlannerSettings { scp: settings, qp })?;
        let zeros = vec![nalgebra::Vector3::zeros(); m];
        // The first receding-horizon step, cold; its plan gives the warm case.
        let first = planner.solve_from(&robot0, &divers0, &zeros)?.clone();
        let (robot1, divers1, _) = first.predicted_start(&divers0);
        for start in ["cold", "warm"] {
            let mut times = Vec::with_capacity(REPS);
            let mut iterations = 0;
            let mut qp_iterations = 0;
            let mut cost = f64::NAN;
            let mut status = String::new();
            for _ in 0..REPS {
                // Cold: from zero controls at the S5 beliefs. Warm: a receding-horizon
                // step from the beliefs the cold plan predicted for stage 1, which the
                // planner starts from the cold plan shifted (and its trust radius).
                let t = Instant::now();
                let plan = planner.solve_from(&robot0, &divers0, &zeros)?;
                let mut elapsed = t.elapsed();
                if start == "warm" {
                    let t = Instant::now();
                    let plan = planner.step(&robot1, &divers1)?;
                    elapsed = t.elapsed();
                    (iterations, qp_iterations, cost) =
                        (plan.iterations, plan.qp_iterations, plan.cost);
                    status = format!("{:?}", plan.status);
                } else {
                    (iterations, qp_iterations, cost) =
                        (plan.iterations, plan.qp_iterations, plan.cost);
                    status = format!("{:?}", plan.status);
                }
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
                status,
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
