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
//!   same or a higher layer;
//! - inside a crate's `src/`, two top-level modules refer to each other (`crate::a::…` in
//!   module `b` and `crate::b::…` in module `a`, `use crate::{…}` groups included): the
//!   page's invariant that shared pieces get a module of their own. The check reads the
//!   source as text, comments removed; `lib.rs` and `main.rs` (the root) are not modules.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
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
    for p in packages {
        let name = p["name"].as_str().unwrap_or_default();
        let manifest = Path::new(p["manifest_path"].as_str().unwrap_or_default());
        let src = manifest.with_file_name("src");
        for (a, b) in module_cycles(&src)? {
            problems.push(format!(
                "`{name}`: modules `{a}` and `{b}` import each other (give what they share a \
                 module of its own)"
            ));
        }
    }
    if problems.is_empty() {
        println!(
            "layering: {} crates, the diagram matches cargo metadata, all dependencies point \
             down, no two modules of a crate import each other",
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

/// The top-level modules of the crate whose `src/` is `src` that `text` (one file of
/// module `own`) refers to through `crate::`.
fn references(own: &str, text: &str) -> BTreeSet<String> {
    let code: String = text
        .lines()
        .map(|l| l.split("//").next().unwrap_or_default())
        .collect::<Vec<_>>()
        .join("\n");
    let ident = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect()
    };
    let mut out = BTreeSet::new();
    for (i, _) in code.match_indices("crate::") {
        let before = code[..i].chars().next_back();
        if before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_' || c == '$') {
            continue; // `thaus_crate::`, `$crate::`
        }
        let rest = &code[i + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            // `crate::{a::X, b, c::{..}}`: the first name of each top-level item.
            let (mut depth, mut item) = (0usize, String::new());
            for c in group.chars() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        out.insert(ident(item.trim()));
                        item.clear();
                        continue;
                    }
                    _ => {}
                }
                if depth == 0 {
                    item.push(c);
                }
            }
            out.insert(ident(item.trim()));
        } else {
            out.insert(ident(rest));
        }
    }
    out.retain(|m| !m.is_empty() && m != own && m != "self");
    out
}

/// The pairs of top-level modules of `src/` that refer to each other.
fn module_cycles(src: &Path) -> Result<Vec<(String, String)>> {
    let mut refs: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut stack = vec![src.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).with_context(|| format!("reading {}", dir.display()))? {
            let path = e?.path();
            if path.is_dir() {
                stack.push(path);
                continue;
            }
            if path.extension().is_none_or(|x| x != "rs") {
                continue;
            }
            let rel = path.strip_prefix(src).unwrap_or(&path);
            let first = rel
                .components()
                .next()
                .map(|c| c.as_os_str().to_string_lossy());
            let Some(first) = first else { continue };
            let top = first.trim_end_matches(".rs").to_string();
            if top == "lib" || top == "main" || top == "bin" {
                continue;
            }
            let text = std::fs::read_to_string(&path)
                .with_context(|| format!("reading {}", path.display()))?;
            refs.entry(top.clone())
                .or_default()
                .extend(references(&top, &text));
        }
    }
    let mut cycles = Vec::new();
    for (a, to) in &refs {
        for b in to {
            if a < b && refs.get(b).is_some_and(|r| r.contains(a)) {
                cycles.push((a.clone(), b.clone()));
            }
        }
    }
    Ok(cycles)
}

#[cfg(test)]
mod tests {
    use super::{diagram, module_cycles, references};

    #[test]
    fn diagram_lines_parse_into_layers_and_edges() {
        let page = "## Bird's-eye view\n```text\nlayer crate deps\n3  a-b  → c, d\n0  c    → (nothing)\n```\n";
        let nodes = diagram(page).unwrap();
        assert_eq!(nodes["a-b"].layer, 3);
        assert_eq!(nodes["a-b"].deps.len(), 2);
        assert!(nodes["c"].deps.is_empty());
        assert!(diagram("## Bird's-eye view\n```text\nx a → b\n```").is_err());
    }

    #[test]
    fn references_read_paths_and_groups_but_not_comments() {
        let text = "use crate::{a::X, b, c::{d, e}};\nfn f() { crate::g::h(); }\n\
                    // crate::z::w\nuse thaus_crate::q; let _ = $crate::r;\nuse crate::own::y;";
        let r: Vec<String> = references("own", text).into_iter().collect();
        assert_eq!(r, ["a", "b", "c", "g"]);
    }

    #[test]
    fn two_modules_that_import_each_other_are_found() {
        let dir = std::env::temp_dir().join(format!("xtask-layering-{}", std::process::id()));
        let src = dir.join("src");
        std::fs::create_dir_all(src.join("c")).unwrap();
        std::fs::write(src.join("lib.rs"), "use crate::a::A;").unwrap();
        std::fs::write(src.join("a.rs"), "use crate::b::B;").unwrap();
        std::fs::write(src.join("b.rs"), "use crate::c::C;").unwrap();
        std::fs::write(src.join("c/mod.rs"), "mod d;").unwrap();
        std::fs::write(src.join("c/d.rs"), "use crate::{a::A, e};").unwrap();
        std::fs::write(src.join("e.rs"), "use crate::c::C;").unwrap();
        let cycles = module_cycles(&src).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(cycles, [("c".to_string(), "e".to_string())]);
    }
}
