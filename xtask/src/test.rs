//! `cargo xtask test [--python-only] [-- PYTEST_ARGS...]`: every test of the project.
//!
//! 1. `cargo test --workspace` (skipped with `--python-only`);
//! 2. a virtual environment `target/python/venv` made with `python3 -m venv` (or
//!    `$THAUS_PYTHON -m venv`), into which pip installs the packages of
//!    [`REQUIREMENTS`] from the package registry (once: a stamp file remembers them);
//! 3. the extension `crates/thaus-py` built by maturin into a wheel
//!    (`target/python/wheels`, release profile) and that wheel installed, as a user would;
//! 4. pytest on `crates/thaus-py/tests`, with `THAUS_BIN` the CLI built by step 1 (the
//!    tests compare the package with it).
//!
//! The time of steps 2–4 is printed at the end. `CARGO_BUILD_JOBS` is passed on to
//! maturin as `-j`.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, Result, bail};

/// What the tests need from the package registry, besides the package's own numpy.
pub const REQUIREMENTS: &[&str] = &[
    "maturin>=1.9.4,<2",
    "pytest",
    "numpy",
    "scipy",
    "filterpy",
    "hypothesis",
    "dask[distributed]",
];

fn run(cmd: &mut Command, what: &str) -> Result<()> {
    let status = cmd.status().with_context(|| format!("starting {what}"))?;
    if !status.success() {
        bail!("{what} failed ({status})");
    }
    Ok(())
}

/// The virtual environment, made and filled if needed; returns its `bin/`.
fn venv(root: &Path) -> Result<PathBuf> {
    let dir = root.join("target/python/venv");
    let bin = dir.join("bin");
    if !bin.join("python").exists() {
        let python = std::env::var("THAUS_PYTHON").unwrap_or_else(|_| "python3".into());
        eprintln!("xtask test: creating {} with {python}", dir.display());
        run(
            Command::new(&python).args(["-m", "venv"]).arg(&dir),
            &format!(
                "`{python} -m venv` (on Debian and Ubuntu it needs the python3-venv package: \
                 apt-get install python3-venv)"
            ),
        )?;
    }
    let stamp = dir.join("thaus-requirements.txt");
    let wanted = REQUIREMENTS.join("\n");
    if std::fs::read_to_string(&stamp).ok().as_deref() != Some(wanted.as_str()) {
        eprintln!("xtask test: pip install {}", REQUIREMENTS.join(" "));
        run(
            Command::new(bin.join("python"))
                .args([
                    "-m",
                    "pip",
                    "install",
                    "--quiet",
                    "--disable-pip-version-check",
                ])
                .args(REQUIREMENTS),
            "pip install",
        )?;
        std::fs::write(&stamp, &wanted)?;
    }
    Ok(bin)
}

pub fn run_tests(args: &[String]) -> Result<()> {
    let root = crate::root();
    let (flags, pytest_args) = match args.iter().position(|a| a == "--") {
        Some(i) => (&args[..i], &args[i + 1..]),
        None => (args, &[][..]),
    };
    let python_only = flags.iter().any(|a| a == "--python-only");
    if let Some(other) = flags.iter().find(|a| *a != "--python-only") {
        bail!("xtask test: unknown option `{other}`; expected --python-only or -- PYTEST_ARGS");
    }
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    if !python_only {
        run(
            Command::new(&cargo)
                .current_dir(&root)
                .args(["test", "--workspace"]),
            "cargo test --workspace",
        )?;
    }
    // The CLI the tests compare with (built by the workspace tests already; a no-op then).
    run(
        Command::new(&cargo)
            .current_dir(&root)
            .args(["build", "--package", "thaus-cli"]),
        "cargo build --package thaus-cli",
    )?;
    let start = Instant::now();
    let bin = venv(&root)?;
    let wheels = root.join("target/python/wheels");
    if wheels.exists() {
        std::fs::remove_dir_all(&wheels)?;
    }
    let mut maturin = Command::new(bin.join("maturin"));
    maturin
        .current_dir(&root)
        .args(["build", "--release", "--quiet", "--manifest-path"])
        .arg(root.join("crates/thaus-py/Cargo.toml"))
        .arg("--out")
        .arg(&wheels)
        .args(["--interpreter"])
        .arg(bin.join("python"));
    if let Ok(jobs) = std::env::var("CARGO_BUILD_JOBS") {
        maturin.args(["-j", &jobs]);
    }
    run(&mut maturin, "maturin build")?;
    let wheel = std::fs::read_dir(&wheels)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.extension().is_some_and(|x| x == "whl"))
        .context("maturin built no wheel")?;
    run(
        Command::new(bin.join("python"))
            .args([
                "-m",
                "pip",
                "install",
                "--quiet",
                "--disable-pip-version-check",
                "--force-reinstall",
                "--no-deps",
            ])
            .arg(&wheel),
        "pip install of the wheel",
    )?;
    let built = start.elapsed();
    let tests = Instant::now();
    let result = run(
        Command::new(bin.join("python"))
            // Outside the source tree, so that `import thaus` is the installed wheel.
            .current_dir(root.join("target/python"))
            .args(["-m", "pytest", "-p", "no:cacheprovider"])
            .arg(root.join("crates/thaus-py/tests"))
            .args(pytest_args)
            .env("THAUS_BIN", root.join("target/debug/thaus")),
        "pytest",
    );
    eprintln!(
        "xtask test: the Python part took {:.0} s (venv, wheel and install {:.0} s, pytest {:.0} s)",
        start.elapsed().as_secs_f64(),
        built.as_secs_f64(),
        tests.elapsed().as_secs_f64()
    );
    result
}
