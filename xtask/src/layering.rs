//! `cargo xtask layering`: checks the layering invariant of `docs/ARCHITECTURE.md`.
//!
//! Every workspace crate has a layer number; a crate may depend (normally, for builds, or
//! for tests and benches alike) only on workspace crates of a strictly lower layer. The
//! dependency graph comes from `cargo metadata`, so the check sees exactly what cargo
//! builds. It also checks that `docs/ARCHITECTURE.md` names every crate.

use std::process::Command;

use anyhow::{Context, Result, bail};
use serde_json::Value;

/// The layers, bottom first. Keep in step with `docs/ARCHITECTURE.md`.
pub const LAYERS: &[(&str, u32)] = &[
    ("thaus-core", 0),
    ("thaus-dynamics", 1),
    ("thaus-diver", 1),
    ("thaus-chance", 1),
    ("thaus-estimation", 2),
    ("thaus-reactive", 2),
    ("thaus-rhc", 3),
    ("thaus-sim", 4),
    ("thaus-scenario", 5),
    ("thaus", 6),
    ("thaus-cli", 7),
    ("xtask", 7),
];

fn layer(name: &str) -> Option<u32> {
    LAYERS.iter().find(|(n, _)| *n == name).map(|(_, l)| *l)
}

pub fn run(_args: &[String]) -> Result<()> {
    let root = crate::root();
    let out = Command::new(env!("CARGO"))
        .current_dir(&root)
        .args(["metadata", "--format-version", "1", "--no-deps"])
        .output()
        .context("running cargo metadata")?;
    if !out.status.success() {
        bail!(
            "cargo metadata failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let meta: Value = serde_json::from_slice(&out.stdout)?;
    let arch = std::fs::read_to_string(root.join("docs/ARCHITECTURE.md"))
        .context("reading docs/ARCHITECTURE.md")?;
    let mut problems = Vec::new();
    let packages = meta["packages"]
        .as_array()
        .context("metadata has no packages")?;
    for p in packages {
        let name = p["name"].as_str().unwrap_or_default();
        let Some(own) = layer(name) else {
            problems.push(format!(
                "crate `{name}` has no layer in xtask/src/layering.rs"
            ));
            continue;
        };
        if name != "xtask" && !arch.contains(&format!("`{name}`")) {
            problems.push(format!("docs/ARCHITECTURE.md does not describe `{name}`"));
        }
        for d in p["dependencies"].as_array().into_iter().flatten() {
            let dep = d["name"].as_str().unwrap_or_default();
            if let Some(l) = layer(dep).filter(|l| *l >= own) {
                problems.push(format!(
                    "`{name}` (layer {own}) depends on `{dep}` (layer {l}): a crate may only depend on lower layers"
                ));
            }
        }
    }
    if problems.is_empty() {
        println!(
            "layering: {} crates, all dependencies point down",
            packages.len()
        );
        Ok(())
    } else {
        for p in &problems {
            eprintln!("layering: {p}");
        }
        bail!("{} layering problem(s)", problems.len())
    }
}
