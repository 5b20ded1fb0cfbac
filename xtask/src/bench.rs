//! `cargo xtask bench`: runs the criterion benchmarks and collects their medians.
//!
//! Criterion writes `target/criterion/<group>/<bench>/new/estimates.json`; this command
//! runs `cargo bench` for the workspace and then gathers every estimate into
//! `target/bench/summary.json` (median and its confidence bounds, in nanoseconds), so
//! that numbers can be compared across commits as ratios. Then it measures benchmark B1
//! (see `horizon.rs`) and writes `target/bench/horizon.json`, and the overhead of
//! `thaus serve` per step (`serve_bench.rs`, `target/bench/serve.json`).

use std::path::Path;
use std::process::Command;

use anyhow::{Context, Result, bail};
use serde_json::{Value, json};

pub fn run(args: &[String]) -> Result<()> {
    // `--serve-only` measures the overhead of `thaus serve` alone.
    if args.iter().any(|a| a == "--serve-only") {
        return crate::serve_bench::run();
    }
    // `--b1-only` skips the criterion benches and measures B1 alone.
    if args.iter().any(|a| a == "--b1-only") {
        let cases = crate::horizon::run_cases(&|m| eprintln!("{m}"))?;
        crate::horizon::write(&cases)?;
        return Ok(());
    }
    let root = crate::root();
    let mut cmd = Command::new(env!("CARGO"));
    cmd.current_dir(&root)
        .args(["bench", "--workspace", "--benches"]);
    if !args.is_empty() {
        cmd.arg("--").args(args);
    }
    let status = cmd.status().context("running cargo bench")?;
    if !status.success() {
        bail!("cargo bench failed with {status}");
    }
    let mut entries = Vec::new();
    collect(&root.join("target/criterion"), &mut entries)?;
    entries.sort_by(|a, b| a["id"].as_str().cmp(&b["id"].as_str()));
    let out = root.join("target/bench");
    std::fs::create_dir_all(&out)?;
    let path = out.join("summary.json");
    std::fs::write(
        &path,
        serde_json::to_string_pretty(&json!({ "benchmarks": entries }))?,
    )?;
    for e in &entries {
        println!(
            "{:<60} median {:>12.1} ns",
            e["id"].as_str().unwrap_or("?"),
            e["median_ns"].as_f64().unwrap_or(f64::NAN)
        );
    }
    println!("wrote {}", path.display());
    let cases = crate::horizon::run_cases(&|m| eprintln!("{m}"))?;
    crate::horizon::write(&cases)?;
    println!("wrote {}", root.join("target/bench/horizon.json").display());
    crate::serve_bench::run()
}

/// Walks `dir` for `new/estimates.json` files written by criterion.
fn collect(dir: &Path, out: &mut Vec<Value>) -> Result<()> {
    if !dir.is_dir() {
        return Ok(());
    }
    for entry in std::fs::read_dir(dir)? {
        let path = entry?.path();
        if path.is_dir() {
            let est = path.join("new/estimates.json");
            if est.is_file() {
                let v: Value = serde_json::from_str(&std::fs::read_to_string(&est)?)?;
                let id = path
                    .strip_prefix(
                        dir.ancestors()
                            .find(|p| p.ends_with("criterion"))
                            .unwrap_or(dir),
                    )
                    .unwrap_or(&path)
                    .display()
                    .to_string();
                out.push(json!({
                    "id": id,
                    "median_ns": v["median"]["point_estimate"],
                    "median_lower_ns": v["median"]["confidence_interval"]["lower_bound"],
                    "median_upper_ns": v["median"]["confidence_interval"]["upper_bound"],
                }));
            } else {
                collect(&path, out)?;
            }
        }
    }
    Ok(())
}
