//! `cargo xtask layering`: checks the layering invariant of `docs/ARCHITECTURE.md`, and
//! that the page's dependency diagram is the real dependency graph.
//!
//! The diagram is the first ```` ```text ```` block of the page's "Bird's-eye view": one
//! line per workspace crate, `LAYER  CRATE  → DEP, DEP, …` (or `→ (nothing)`), listing the
//! crate's direct normal and build dependencies inside the workspace. The page is the one
//! source of the layer numbers. Against `cargo metadata` (so the check sees exactly what
//! cargo builds) this command fails when
//! - a workspace crate is missing from the diagram, or the diagram names a crate that is
//!   not in the workspace;
//! - a crate's listed dependencies differ from its real ones (an edge missing or extra);
//! - any dependency — normal, build, or dev (tests and benches) — points to a crate of the
//!   same or a higher layer.

use std::collections::{BTreeMap, BTreeSet};
use std::process::Command;

use anyhow::{Context, Result, bail};
use serde_json::Value;

/// One line of the diagram: the crate's layer and its listed dependencies.
struct Node {
    layer: u32,
    deps: BTreeSet<String>,
}

/// Reads the diagram from the text of `docs/ARCHITECTURE.md`.
fn diagram(arch: &str) -> Result<BTreeMap<String, Node>> {
    let view = arch
        .split("## Bird's-eye view")
        .nth(1)
        .context("docs/ARCHITECTURE.md has no \"## Bird's-eye view\" section")?;
    let block = view
        .split("```text")
        .nth(1)
        .and_then(|b| b.split("```").next())
        .context("the bird's-eye view has no ```text diagram")?;
    let mut nodes = BTreeMap::new();
    for line in block.lines().map(str::trim).filter(|l| !l.is_empty()) {
        let Some((head, deps)) = line.split_once('→') else {
            continue; // a heading line of the diagram
        };
        let mut words = head.split_whitespace();
        let (Some(layer), Some(name), None) = (words.next(), words.next(), words.next()) else {
            bail!("diagram line `{line}`: expected `LAYER CRATE → DEPS`");
        };
        let layer: u32 = layer
            .parse()
            .with_context(|| format!("diagram line `{line}`: layer `{layer}` is not a number"))?;
        let deps = deps.trim();
        let deps = if deps == "(nothing)" {
            BTreeSet::new()
        } else {
            deps.split(',').map(|d| d.trim().to_string()).collect()
        };
        if nodes
            .insert(name.to_string(), Node { layer, deps })
            .is_some()
        {
            bail!("the diagram lists `{name}` twice");
        }
    }
    Ok(nodes)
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
    let nodes = diagram(&arch)?;
    let packages = meta["packages"]
        .as_array()
        .context("metadata has no packages")?;
    let workspace: BTreeSet<&str> = packages.iter().filter_map(|p| p["name"].as_str()).collect();
    let mut problems = Vec::new();
    for name in nodes.keys() {
        if !workspace.contains(name.as_str()) {
            problems.push(format!(
                "the diagram lists `{name}`, which is not a workspace crate"
            ));
        }
    }
    for p in packages {
        let name = p["name"].as_str().unwrap_or_default();
        let Some(node) = nodes.get(name) else {
            problems.push(format!(
                "the diagram of docs/ARCHITECTURE.md has no `{name}`"
            ));
            continue;
        };
        if !arch.contains(&format!("### `{name}`")) {
            problems.push(format!(
                "docs/ARCHITECTURE.md's code map has no section for `{name}`"
            ));
        }
        let mut real = BTreeSet::new();
        for d in p["dependencies"].as_array().into_iter().flatten() {
            let dep = d["name"].as_str().unwrap_or_default();
            if !workspace.contains(dep) {
                continue;
            }
            // `kind` is null for normal dependencies, "build" or "dev" otherwise.
            if d["kind"].as_str() != Some("dev") {
                real.insert(dep.to_string());
            }
            if let Some(l) = nodes.get(dep).map(|n| n.layer).filter(|l| *l >= node.layer) {
                problems.push(format!(
                    "`{name}` (layer {}) depends on `{dep}` (layer {l}): a crate may only depend on lower layers",
                    node.layer
                ));
            }
        }
        for missing in real.difference(&node.deps) {
            problems.push(format!(
                "`{name}` depends on `{missing}`, but the diagram does not draw that edge"
            ));
        }
        for extra in node.deps.difference(&real) {
            problems.push(format!(
                "the diagram draws `{name}` → `{extra}`, but `{name}` does not depend on it"
            ));
        }
    }
    if problems.is_empty() {
        println!(
            "layering: {} crates, the diagram matches cargo metadata, all dependencies point down",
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

#[cfg(test)]
mod tests {
    use super::diagram;

    #[test]
    fn diagram_lines_parse_into_layers_and_edges() {
        let page = "## Bird's-eye view\n```text\nlayer crate deps\n3  a-b  → c, d\n0  c    → (nothing)\n```\n";
        let nodes = diagram(page).unwrap();
        assert_eq!(nodes["a-b"].layer, 3);
        assert_eq!(nodes["a-b"].deps.len(), 2);
        assert!(nodes["c"].deps.is_empty());
        assert!(diagram("## Bird's-eye view\n```text\nx a → b\n```").is_err());
    }
}
