//! `thaus campaign` and `thaus run` on S5-CL: the files and their headers, identical
//! results for any thread count, shard unions, and bad arguments (exit 2, one line,
//! nothing written). Episodes are shortened to 2 s to keep the tests fast.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn thaus() -> Command {
    Command::new(env!("CARGO_BIN_EXE_thaus"))
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("thaus-campaign-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// S5-CL with 2 s episodes, written into `dir`.
fn short_s5cl(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/scenarios/s5_closed_loop.toml"),
    )
    .unwrap();
    assert!(text.contains("duration = 15.0"));
    let p = dir.join("s5cl_short.toml");
    std::fs::write(&p, text.replacen("duration = 15.0", "duration = 2.0", 1)).unwrap();
    p
}

fn campaign(file: &Path, out: &Path, extra: &[&str]) -> Output {
    thaus()
        .arg("campaign")
        .arg(file)
        .args(["--seed", "11"])
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

fn ok(o: &Output) {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn rows(csv: &str) -> Vec<String> {
    csv.lines().skip(1).map(str::to_owned).collect()
}

#[test]
fn campaign_writes_its_files_identically_for_any_thread_count() {
    let dir = scratch("threads");
    let file = short_s5cl(&dir);
    let (a, b) = (dir.join("t1"), dir.join("t2"));
    ok(&campaign(&file, &a, &["--runs", "3", "--threads", "1"]));
    ok(&campaign(&file, &b, &["--runs", "3", "--threads", "2"]));
    let ea = std::fs::read_to_string(a.join("episodes.csv")).unwrap();
    let eb = std::fs::read_to_string(b.join("episodes.csv")).unwrap();
    assert_eq!(ea, eb);
    assert!(ea.starts_with(
        "episode,seed,controller,steps,collision_steps,structure_collision_steps,min_separation,tracking_median,tracking_p95,converged,budget,infeasible,failed,fallback_steps,no_estimate_steps,scp_iterations,qp_iterations,error\n"
    ));
    // Three episodes × three controllers, each 8 steps.
    assert_eq!(rows(&ea).len(), 9);
    assert!(rows(&ea).iter().all(|r| r.split(',').nth(3) == Some("8")));
    let timing = std::fs::read_to_string(a.join("timing.csv")).unwrap();
    assert_eq!(rows(&timing).len(), 9);
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("summary.json")).unwrap()).unwrap();
    for name in ["potential_field", "olrhc", "pclrhc"] {
        let c = &s["controllers"][name];
        let rate = c["collision_step_rate"].as_f64().unwrap();
        let ci = c["collision_step_rate_ci95"].as_array().unwrap();
        assert!(
            ci[0].as_f64().unwrap() <= rate && rate <= ci[1].as_f64().unwrap(),
            "{c}"
        );
        assert_eq!(c["steps"].as_u64(), Some(24));
        assert!(c["episodes_with_collision"].as_u64().unwrap() <= 3);
        for key in ["p1", "p5", "p50"] {
            assert!(c["min_separation"][key].as_f64().is_some(), "{c}");
        }
        assert!(c["tracking_error"]["median"].as_f64().is_some());
        let planner = &c["planner"];
        if name == "potential_field" {
            assert!(planner.is_null());
        } else {
            let n: u64 = ["converged", "budget", "infeasible", "failed"]
                .iter()
                .map(|k| planner[k].as_u64().unwrap())
                .sum();
            // Rows 0..=8 of each of the three episodes were planned.
            assert_eq!(n, 27, "{planner}");
            assert!(planner["solve_time_us"]["p99"].as_f64().unwrap() > 0.0);
        }
    }
    // Nothing temporary is left beside the output.
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("tmp"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn union_of_shards_equals_the_unsharded_campaign() {
    let dir = scratch("shards");
    let file = short_s5cl(&dir);
    let pf = ["--controller", "potential_field", "--controller", "pclrhc"];
    let whole = dir.join("whole");
    ok(&campaign(
        &file,
        &whole,
        &[&["--runs", "5"][..], &pf].concat(),
    ));
    let mut merged: Vec<(u64, String)> = Vec::new();
    for i in 1..=2 {
        let out = dir.join(format!("shard{i}"));
        let shard = format!("{i}/2");
        ok(&campaign(
            &file,
            &out,
            &[&["--runs", "5", "--shard", &shard][..], &pf].concat(),
        ));
        let csv = std::fs::read_to_string(out.join("episodes.csv")).unwrap();
        for r in rows(&csv) {
            merged.push((r.split(',').next().unwrap().parse().unwrap(), r));
        }
    }
    merged.sort_by_key(|r| r.0);
    let expected = rows(&std::fs::read_to_string(whole.join("episodes.csv")).unwrap());
    assert_eq!(
        merged.into_iter().map(|r| r.1).collect::<Vec<_>>(),
        expected
    );
    assert_eq!(expected.len(), 10);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_campaign_arguments_exit_2_with_one_line_and_write_nothing() {
    let dir = scratch("bad");
    let file = short_s5cl(&dir);
    let out = dir.join("out");
    let fails = |o: Output, needle: &str| {
        assert_eq!(o.status.code(), Some(2), "{needle}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(err.contains(needle), "{needle}: {err}");
        assert!(!out.exists(), "{} was created", out.display());
    };
    fails(campaign(&file, &out, &["--runs", "0"]), "--runs");
    fails(
        campaign(&file, &out, &["--runs", "3", "--shard", "3/2"]),
        "--shard = 3/2",
    );
    fails(
        campaign(&file, &out, &["--runs", "3", "--shard", "0/2"]),
        "between 1 and K",
    );
    fails(
        campaign(&file, &out, &["--runs", "3", "--shard", "1/0"]),
        "--shard = 1/0",
    );
    fails(
        campaign(&file, &out, &["--runs", "3", "--shard", "1/0"]),
        "the shard count K in I/K must be at least 1",
    );
    fails(
        campaign(&file, &out, &["--runs", "3", "--shard", "a/b"]),
        "a/b",
    );
    fails(
        campaign(&file, &out, &["--runs", "3", "--threads", "0"]),
        "--threads",
    );
    fails(
        campaign(&file, &out, &["--runs", "3", "--controller", "nope"]),
        "nope",
    );
    fails(campaign(&file, &out, &["--runs", "-1"]), "-1");
    fails(
        campaign(&dir.join("missing.toml"), &out, &["--runs", "3"]),
        "missing.toml",
    );
    let bad = dir.join("bad.toml");
    let text = std::fs::read_to_string(&file).unwrap();
    std::fs::write(&bad, text.replacen("delta = 0.01", "delta = 0.7", 1)).unwrap();
    fails(campaign(&bad, &out, &["--runs", "3"]), "delta = 0.7");
    let s3 =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/scenarios/s1_identification.toml");
    fails(
        campaign(&s3, &out, &["--runs", "3"]),
        "not a closed-loop scenario",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn run_logs_beliefs_and_planner_outcomes_for_s5cl() {
    let dir = scratch("run");
    let file = short_s5cl(&dir);
    let out = dir.join("out");
    let o = thaus()
        .arg("run")
        .arg(&file)
        .args(["--controller", "pclrhc", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    ok(&o);
    let planner = std::fs::read_to_string(out.join("planner.csv")).unwrap();
    let mut lines = planner.lines();
    assert_eq!(
        lines.next(),
        Some(
            "t,status,fallback,iterations,solve_time_us,cost,max_violation,collision_violation,linear_violation"
        )
    );
    let body: Vec<&str> = lines.collect();
    assert_eq!(body.len(), 9);
    for l in &body {
        let f: Vec<&str> = l.split(',').collect();
        assert!(
            ["converged", "budget", "infeasible", "failed"].contains(&f[1]),
            "{l}"
        );
        // A fallback is named exactly when the step was infeasible or failed.
        assert_eq!(
            !f[2].is_empty(),
            f[1] == "infeasible" || f[1] == "failed",
            "{l}"
        );
        assert!(f[4].parse::<f64>().unwrap() >= 0.0);
    }
    let beliefs = std::fs::read_to_string(out.join("beliefs.csv")).unwrap();
    assert_eq!(beliefs.lines().count(), 10);
    let first: Vec<f64> = beliefs
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    assert_eq!(first.len(), 12);
    // At the first measurement the position std is the sensor's, V = 0.2 m; the diver's V_D = 0.1 m.
    assert!(
        (first[4] - 0.2).abs() < 1e-12 && (first[10] - 0.1).abs() < 1e-12,
        "{first:?}"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let p = &s["planner"];
    let n: u64 = ["converged", "budget", "infeasible", "failed"]
        .iter()
        .map(|k| p[k].as_u64().unwrap())
        .sum();
    assert_eq!(n, 9);
    let t = &p["solve_time_us"];
    assert!(t["median"].as_f64().unwrap() <= t["p99"].as_f64().unwrap());
    assert!(t["p99"].as_f64().unwrap() <= t["max"].as_f64().unwrap());
    assert_eq!(s["collision_radius"].as_f64(), Some(1.0));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_controller_name_with_a_comma_quote_or_line_break_keeps_the_columns() {
    let dir = scratch("csv-names");
    let file = short_s5cl(&dir);
    let text = std::fs::read_to_string(&file).unwrap();
    let from = "name = \"potential_field\"";
    assert_eq!(text.matches(from).count(), 1);
    let odd = dir.join("odd.toml");
    // A TOML basic string: `pf, "fast"` and `line` on two lines.
    std::fs::write(
        &odd,
        text.replacen(from, r#"name = "pf, \"fast\"\nline""#, 1),
    )
    .unwrap();
    let out = dir.join("out");
    ok(&campaign(
        &odd,
        &out,
        &["--runs", "2", "--controller", "pf, \"fast\"\nline"],
    ));
    for (f, cols, name_col) in [("episodes.csv", 18, 2), ("timing.csv", 7, 1)] {
        let mut r = csv::Reader::from_path(out.join(f)).unwrap();
        assert_eq!(r.headers().unwrap().len(), cols, "{f}");
        let rows: Vec<csv::StringRecord> = r.records().map(Result::unwrap).collect();
        assert_eq!(rows.len(), 2, "{f}");
        for row in rows {
            assert_eq!(row.len(), cols, "{f}: {row:?}");
            assert_eq!(&row[name_col], "pf, \"fast\"\nline", "{f}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
