//! `thaus run`: a good scenario writes the four files with the documented headers and
//! meets the S3 claims; a bad one exits with status 2, one line of error, and no output.

use std::path::{Path, PathBuf};
use std::process::Command;

fn thaus() -> Command {
    Command::new(env!("CARGO_BIN_EXE_thaus"))
}

fn scenario(file: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../data/scenarios")
        .join(file)
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("thaus-run-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn number(json: &serde_json::Value, key: &str) -> f64 {
    json[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing in {json}"))
}

#[test]
fn good_run_writes_files_with_the_right_headers() {
    let out = scratch("s3");
    let o = thaus()
        .arg("run")
        .arg(scenario("s3_static_diver.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let truth = std::fs::read_to_string(out.join("truth.csv")).unwrap();
    let mut lines = truth.lines();
    assert_eq!(lines.next(), Some("t,x,y,psi,u,v,r,X,Y,N"));
    assert_eq!(lines.next().unwrap().split(',').count(), 10);
    assert_eq!(truth.lines().count(), 1 + 361);
    let divers = std::fs::read_to_string(out.join("divers.csv")).unwrap();
    assert_eq!(divers.lines().next(), Some("t,diver,x,y,vx,vy"));
    assert!(
        std::fs::read_to_string(out.join("paths.svg"))
            .unwrap()
            .starts_with("<svg")
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["steps"].as_u64(), Some(360));
    // S3: never within 0.5 m of the diver, ends within 0.1 m and 10° of the goal, settled by 60 s.
    assert!(number(&s, "min_separation") > 0.5, "{s}");
    assert!(number(&s, "final_goal_error") <= 0.1, "{s}");
    assert!(
        number(&s, "final_heading_error") <= 10f64.to_radians(),
        "{s}"
    );
    assert!(number(&s, "settling_time") <= 60.0, "{s}");
    // No temporary files are left behind.
    let names: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    // truth, divers, summary, paths, measurements, controls, and the potential field's
    // beliefs.
    assert_eq!(names.len(), 7, "{names:?}");
    let measurements = std::fs::read_to_string(out.join("measurements.csv")).unwrap();
    assert_eq!(
        measurements.lines().next(),
        Some("step,t,pose_x,pose_y,pose_psi,diver0_x,diver0_y")
    );
    assert_eq!(measurements.lines().count(), 1 + 361);
    let controls = std::fs::read_to_string(out.join("controls.csv")).unwrap();
    assert_eq!(controls.lines().next(), Some("step,t,X,Y,N,status"));
    assert_eq!(controls.lines().count(), 1 + 361);
    let beliefs = std::fs::read_to_string(out.join("beliefs.csv")).unwrap();
    assert_eq!(
        beliefs.lines().next(),
        Some("t,x,y,psi,std_x,std_y,d0_x,d0_y,d0_vx,d0_vy,d0_std_x,d0_std_y")
    );
    assert_eq!(beliefs.lines().count(), 1 + 361);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn s4_controllers_are_selectable_and_report_the_fig_13_measures() {
    let out = scratch("s4");
    let measures = |name: &str| {
        let o = thaus()
            .args([
                "run",
                scenario("s4_moving_diver.toml").to_str().unwrap(),
                "--out",
            ])
            .arg(&out)
            // The second run replaces the first one's directory.
            .args(["--controller", name, "--force"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(s["controller"].as_str(), Some(name));
        (
            number(&s, "peak_error"),
            number(&s, "return_time"),
            number(&s, "swim_mean_error"),
        )
    };
    let plain = measures("plain");
    let improved = measures("improved");
    assert!(
        improved.0 < plain.0 && improved.1 < plain.1 && improved.2 < plain.2,
        "{plain:?} {improved:?}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

fn fails_cleanly(args: &[&str], out: &Path, needle: &str) {
    let o = thaus().args(args).arg("--out").arg(out).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains(needle), "{needle}: {err}");
    assert!(!out.exists(), "{} was created", out.display());
}

#[test]
fn bad_scenario_exits_2_and_writes_nothing() {
    let dir = scratch("bad-input");
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(scenario("s3_static_diver.toml")).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, text.replacen("eta = 100.0", "eta = -5.0", 1)).unwrap();
    let unknown = dir.join("unknown.toml");
    std::fs::write(
        &unknown,
        text.replacen("seed = 3", "seed = 3\nspeed = 1", 1),
    )
    .unwrap();
    let out = dir.join("out");
    fails_cleanly(
        &["run", bad.to_str().unwrap()],
        &out,
        "controllers[0].potential_field.eta",
    );
    fails_cleanly(&["run", unknown.to_str().unwrap()], &out, "speed");
    fails_cleanly(
        &["run", dir.join("missing.toml").to_str().unwrap()],
        &out,
        "missing.toml",
    );
    let s4 = scenario("s4_moving_diver.toml");
    fails_cleanly(
        &["run", s4.to_str().unwrap(), "--controller", "nope"],
        &out,
        "nope",
    );
    let _ = std::fs::remove_dir_all(&dir);
}
