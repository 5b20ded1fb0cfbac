//! Messages (issue 18, "Messages" and "Non-finite results are errors"): clap's errors in
//! full on one line, compact numbers, arguments named rather than internal values, no
//! megabyte echo of a bad line, and non-finite results refused with a name, never
//! written as `inf`, `NaN` or `null` with exit status 0.

mod common;

use std::path::Path;

use common::{clean_failure, scenario, scratch, thaus};

fn fails(args: &[&str], needles: &[&str]) -> String {
    let o = thaus().args(args).output().unwrap();
    let p = clean_failure(&o, needles);
    assert!(p.is_empty(), "thaus {}: {}", args.join(" "), p.join("\n"));
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn a_missing_argument_is_named() {
    let err = fails(
        &["kappa", "--delta", "0.01"],
        &["required arguments were not provided", "--radius", "--cov"],
    );
    assert!(!err.contains("For more information"), "{err}");
}

#[test]
fn the_argument_is_named_and_numbers_are_compact() {
    fails(
        &[
            "kappa", "--delta", "0.01", "--radius", "1e300", "--cov", "1,0,1",
        ],
        &["--radius 1e300", "radius = 1e300", "certified conservative"],
    );
    fails(
        &[
            "kappa", "--delta", "1e-320", "--radius", "-1", "--cov", "1,0,1",
        ],
        &["--radius = -1"],
    );
    // Beyond the table's certified range the κ is not conservative: refused, not printed.
    fails(
        &[
            "kappa", "--delta", "0.01", "--radius", "1e17", "--cov", "1,0,1",
        ],
        &["--radius 1e17", "R/σ_min = 1e17", "certified conservative"],
    );
    let err = fails(
        &[
            "campaign", "x.toml", "--runs", "1", "--seed", "1", "--shard", "1/0", "--out", "o",
        ],
        &["--shard = 1/0", "K in I/K must be at least 1"],
    );
    assert!(!err.contains("--shard = 0"), "{err}");
    let dir = scratch("messages", "tiny");
    let text = std::fs::read_to_string(scenario("s5_rendezvous.toml")).unwrap();
    let from = "dt = 0.25";
    assert!(text.contains(from));
    let file = dir.join("tiny.toml");
    std::fs::write(&file, text.replacen(from, "dt = -1e-320", 1)).unwrap();
    let err = fails(&["scenario", "check", file.to_str().unwrap()], &["-1e-320"]);
    assert!(err.len() < 300, "{} characters: {err}", err.len());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_50_mb_bad_line_is_not_echoed_whole() {
    let dir = scratch("messages", "long-line");
    let text = std::fs::read_to_string(scenario("s5_rendezvous.toml")).unwrap();
    let file = dir.join("long.toml");
    let line = format!("junk {} = = 1\n", "x".repeat(50_000_000));
    std::fs::write(&file, format!("{line}{text}")).unwrap();
    let o = thaus()
        .args(["scenario", "check"])
        .arg(&file)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(o.stderr.len() < 2000, "{} bytes of stderr", o.stderr.len());
    let _ = std::fs::remove_dir_all(&dir);
}

/// S5-CL with 2 s episodes and the robot starting `x0` m north, in `dir`.
fn far_robot(dir: &Path, x0: &str) -> std::path::PathBuf {
    let text = std::fs::read_to_string(scenario("s5_closed_loop.toml")).unwrap();
    let from = "initial_robot = [0.0, 0.0";
    assert_eq!(text.matches(from).count(), 1);
    let p = dir.join("far.toml");
    let text = text.replacen("duration = 15.0", "duration = 2.0", 1);
    std::fs::write(
        &p,
        text.replacen(from, &format!("initial_robot = [{x0}, 0.0"), 1),
    )
    .unwrap();
    p
}

#[test]
fn non_finite_results_are_errors_that_name_the_number() {
    let dir = scratch("messages", "non-finite");
    let file = far_robot(&dir, "1e300");
    let f = file.to_str().unwrap();
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    fails(
        &["run", f, "--controller", "potential_field", "--out", o],
        &["min_separation is inf", "not a finite number"],
    );
    assert!(!out.exists());
    fails(
        &[
            "campaign",
            f,
            "--runs",
            "2",
            "--seed",
            "1",
            "--controller",
            "potential_field",
            "--out",
            o,
        ],
        &["min_separation", "not a finite number"],
    );
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn help_documents_force_resume_and_the_shard_workflow() {
    for (cmd, needles) in [
        (
            vec!["run", "--help"],
            vec!["--force", "refused unless --force", "as a whole"],
        ),
        (
            vec!["campaign", "--help"],
            vec![
                "--force",
                "--resume",
                "campaign merge",
                "parallel",
                "SLURM_ARRAY_TASK_ID",
                "1 <= I <= K",
            ],
        ),
        (
            vec!["campaign", "merge", "--help"],
            vec!["--out", "SHARD_DIR", "--force"],
        ),
    ] {
        let o = thaus().args(&cmd).output().unwrap();
        assert!(o.status.success(), "{cmd:?}");
        let help = String::from_utf8_lossy(&o.stdout);
        for n in needles {
            assert!(
                help.contains(n),
                "thaus {}: no {n:?} in\n{help}",
                cmd.join(" ")
            );
        }
    }
}
