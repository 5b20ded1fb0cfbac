//! Helpers shared by the CLI integration tests that declare `mod common;`.

#![allow(dead_code)] // each test binary uses its own subset

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `thaus` binary under test.
pub fn thaus() -> Command {
    Command::new(env!("CARGO_BIN_EXE_thaus"))
}

/// A shipped scenario file.
pub fn scenario(file: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../data/scenarios")
        .join(file)
}

/// A fresh, empty directory for test `name` of binary `binary`.
pub fn scratch(binary: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("thaus-{binary}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Every file under `dir` (recursively) with its contents; empty if `dir` is missing.
pub fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return out;
    };
    for e in entries {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.insert(p.clone(), Vec::new());
            out.extend(snapshot(&p));
        } else {
            out.insert(p.clone(), std::fs::read(&p).unwrap());
        }
    }
    out
}

/// The problems with a failed command's output: it must exit with status 2 and print one
/// line to standard error containing every needle. Empty when all is well.
pub fn clean_failure(o: &Output, needles: &[&str]) -> Vec<String> {
    let err = String::from_utf8_lossy(&o.stderr);
    let mut problems = Vec::new();
    if o.status.code() != Some(2) {
        problems.push(format!("exit status {:?}, not 2", o.status.code()));
    }
    if err.trim_end().lines().count() != 1 {
        problems.push("standard error is not one line".to_owned());
    }
    for n in needles {
        if !err.contains(n) {
            problems.push(format!("does not name {n:?}"));
        }
    }
    if problems.is_empty() {
        return problems;
    }
    vec![format!("{}: {err:?}", problems.join("; "))]
}

/// Asserts that a command succeeded, showing its standard error if not.
pub fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "{:?}: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Asserts that a command failed cleanly ([`clean_failure`]).
pub fn fails(o: &Output, needles: &[&str]) {
    let p = clean_failure(o, needles);
    assert!(p.is_empty(), "{}", p.join("\n"));
}

/// S5-CL with 2 s episodes (fast), written into `dir`.
pub fn short_s5cl(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(scenario("s5_closed_loop.toml")).unwrap();
    assert!(text.contains("duration = 15.0"));
    let p = dir.join("s5cl_short.toml");
    std::fs::write(&p, text.replacen("duration = 15.0", "duration = 2.0", 1)).unwrap();
    p
}
