//! Campaigns at scale (issue 18): shards numbered 1..=K that `thaus campaign merge`
//! pools into exactly the unsharded campaign (also when GNU parallel runs them), the
//! checks that refuse shards of different campaigns or an incomplete set, and a campaign
//! stopped by SIGINT that `--resume` finishes bit for bit as if uninterrupted.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Output, Stdio};
use std::time::{Duration, Instant};

use common::{fails, ok, scratch, short_s5cl, snapshot, thaus};
use serde_json::Value;

const CONTROLLERS: [&str; 4] = ["--controller", "potential_field", "--controller", "pclrhc"];

/// A campaign of 5 episodes with `--seed 11`, unless `extra` gives other `--runs` or
/// `--seed`.
fn campaign(file: &Path, out: &Path, extra: &[&str]) -> Output {
    let default = |flag: &'static str, value: &'static str| -> Vec<&'static str> {
        if extra.contains(&flag) {
            vec![]
        } else {
            vec![flag, value]
        }
    };
    thaus()
        .arg("campaign")
        .arg(file)
        .args(default("--runs", "5"))
        .args(default("--seed", "11"))
        .args(CONTROLLERS)
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

fn merge(out: &Path, shards: &[PathBuf]) -> Output {
    thaus()
        .args(["campaign", "merge", "--out"])
        .arg(out)
        .args(shards)
        .output()
        .unwrap()
}

/// The summary's statistics: `controllers` without the machine-dependent solve times.
fn statistics(dir: &Path) -> Value {
    let mut s: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let c = s["controllers"].as_object_mut().unwrap();
    for v in c.values_mut() {
        if let Some(p) = v["planner"].as_object_mut() {
            p.remove("solve_time_us");
        }
    }
    s["controllers"].take()
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn merged_shards_equal_the_unsharded_campaign_for_2_and_3_shards() {
    let dir = scratch("shards", "merge");
    let file = short_s5cl(&dir);
    let whole = dir.join("whole");
    ok(&campaign(&file, &whole, &[]));
    for k in [2, 3] {
        let shards: Vec<PathBuf> = (1..=k)
            .map(|i| dir.join(format!("k{k}-shard{i}")))
            .collect();
        for (i, out) in shards.iter().enumerate() {
            ok(&campaign(
                &file,
                out,
                &["--shard", &format!("{}/{k}", i + 1)],
            ));
        }
        let merged = dir.join(format!("k{k}-merged"));
        // Given in any order.
        let mut given = shards.clone();
        given.reverse();
        ok(&merge(&merged, &given));
        assert_eq!(
            read(&merged.join("episodes.csv")),
            read(&whole.join("episodes.csv")),
            "K = {k}"
        );
        assert_eq!(statistics(&merged), statistics(&whole), "K = {k}");
        let s: Value =
            serde_json::from_str(&std::fs::read_to_string(merged.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(s["shard"], "1/1");
        assert_eq!(s["episodes"], 5);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn merge_refuses_shards_that_do_not_make_one_campaign() {
    let dir = scratch("shards", "refuse");
    let file = short_s5cl(&dir);
    let shard = |name: &str, file: &Path, extra: &[&str]| {
        let out = dir.join(name);
        ok(&campaign(file, &out, extra));
        out
    };
    let s1 = shard("s1", &file, &["--shard", "1/3"]);
    let s2 = shard("s2", &file, &["--shard", "2/3"]);
    let s3_seed = shard("s3-seed", &file, &["--shard", "3/3", "--seed", "12"]);
    let edited = dir.join("edited.toml");
    let text = std::fs::read_to_string(&file).unwrap();
    std::fs::write(&edited, format!("{text}\n# an edit\n")).unwrap();
    let s3_file = shard("s3-file", &edited, &["--shard", "3/3"]);
    let s3_of2 = shard("s3-of-2", &file, &["--shard", "2/2"]);
    let s3_runs = shard("s3-runs", &file, &["--shard", "3/3", "--runs", "6"]);
    let out = dir.join("merged");
    let before = snapshot(&dir);
    fails(
        &merge(&out, &[s1.clone(), s2.clone()]),
        &["missing --shard 3/3"],
    );
    fails(
        &merge(&out, &[s1.clone(), s2.clone(), s3_seed]),
        &["s3-seed", "--seed 12, not 11"],
    );
    fails(
        &merge(&out, &[s1.clone(), s2.clone(), s3_file]),
        &["s3-file", "scenario file differs"],
    );
    fails(
        &merge(&out, &[s1.clone(), s2.clone(), s3_of2]),
        &["s3-of-2", "of 2 shards, not 3"],
    );
    fails(
        &merge(&out, &[s1.clone(), s2.clone(), s3_runs]),
        &["s3-runs", "--runs 6, not 5"],
    );
    fails(
        &merge(&out, &[s1.clone(), s2.clone(), s1.clone()]),
        &["both shard 1/3"],
    );
    fails(
        &merge(&out, &[s1.clone(), dir.join("nope")]),
        &["nope", "records.jsonl"],
    );
    assert_eq!(snapshot(&dir), before, "a refused merge wrote");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn gnu_parallel_runs_the_shards_and_merge_pools_them() {
    let have = std::process::Command::new("parallel")
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !have {
        assert!(
            std::env::var_os("THAUS_REQUIRE_PARALLEL").is_none(),
            "THAUS_REQUIRE_PARALLEL is set but GNU parallel is not installed"
        );
        eprintln!("skipped: GNU parallel is not installed (apt-get install parallel)");
        return;
    }
    let dir = scratch("shards", "parallel");
    let file = short_s5cl(&dir);
    let whole = dir.join("whole");
    ok(&campaign(&file, &whole, &[]));
    let o = std::process::Command::new("parallel")
        .arg("--will-cite")
        .arg("--halt")
        .arg("now,fail=1")
        .arg(env!("CARGO_BIN_EXE_thaus"))
        .arg("campaign")
        .arg(&file)
        .args(["--runs", "5", "--seed", "11", "--threads", "1"])
        .args(CONTROLLERS)
        .args(["--shard", "{}/3", "--out"])
        .arg(dir.join("shard{}"))
        .args([":::", "1", "2", "3"])
        .output()
        .unwrap();
    ok(&o);
    let merged = dir.join("merged");
    let shards: Vec<PathBuf> = (1..=3).map(|i| dir.join(format!("shard{i}"))).collect();
    ok(&merge(&merged, &shards));
    assert_eq!(
        read(&merged.join("episodes.csv")),
        read(&whole.join("episodes.csv"))
    );
    assert_eq!(statistics(&merged), statistics(&whole));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The journal of an unfinished campaign into `out`.
fn journal(out: &Path) -> PathBuf {
    out.parent().unwrap().join(format!(
        ".{}.thaus-partial/journal.jsonl",
        out.file_name().unwrap().to_string_lossy()
    ))
}

/// The number of records in the journal of an interrupted campaign at `out`.
fn journal_records(out: &Path) -> usize {
    std::fs::read_to_string(journal(out)).map_or(0, |t| t.lines().count().saturating_sub(1))
}

#[test]
fn sigint_or_sigterm_then_resume_gives_the_uninterrupted_campaign_bit_for_bit() {
    let dir = scratch("shards", "resume");
    let file = short_s5cl(&dir);
    let args = |out: &Path| -> Vec<String> {
        let mut v: Vec<String> = [
            "campaign",
            file.to_str().unwrap(),
            "--runs",
            "12",
            "--seed",
            "5",
        ]
        .map(String::from)
        .to_vec();
        v.extend(["--controller", "pclrhc", "--threads", "1", "--out"].map(String::from));
        v.push(out.display().to_string());
        v
    };
    let whole = dir.join("whole");
    ok(&thaus().args(args(&whole)).output().unwrap());

    // SIGINT (a terminal's Ctrl-C) and SIGTERM (a batch system's stop) alike.
    for signal in ["-INT", "-TERM"] {
        let out = dir.join(format!("out{signal}"));
        let mut child = thaus()
            .args(args(&out))
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let t = Instant::now();
        while journal_records(&out) < 2 {
            assert!(t.elapsed() < Duration::from_secs(120), "no progress");
            assert!(
                child.try_wait().unwrap().is_none(),
                "finished before the signal"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        let kill = std::process::Command::new("kill")
            .args([signal, &child.id().to_string()])
            .status()
            .unwrap();
        assert!(kill.success());
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(130), "{err}");
        assert!(
            err.contains("interrupted") && err.contains("--resume"),
            "{err}"
        );
        assert!(err.contains("of 12 jobs"), "{err}");
        assert!(!out.exists(), "an interrupted campaign made --out visible");
        let kept = journal_records(&out);
        assert!((2..12).contains(&kept), "{kept} records kept");
        let kept_lines: Vec<String> = std::fs::read_to_string(journal(&out))
            .unwrap()
            .lines()
            .skip(1)
            .map(String::from)
            .collect();

        // Without --resume, the journal is not silently discarded; with another seed, it is
        // refused with the reason.
        let o = thaus().args(args(&out)).output().unwrap();
        fails(&o, &["--resume", "journal"]);
        let mut other = args(&out);
        other.extend(["--resume".into()]);
        let seed = other.iter().position(|a| a == "5").unwrap();
        other[seed] = "6".into();
        fails(
            &thaus().args(&other).output().unwrap(),
            &["another campaign", "--seed 5, not 6"],
        );
        assert_eq!(
            journal_records(&out),
            kept,
            "a refused resume touched the journal"
        );

        let mut resume = args(&out);
        resume.push("--resume".into());
        ok(&thaus().args(&resume).output().unwrap());
        assert_eq!(
            read(&out.join("episodes.csv")),
            read(&whole.join("episodes.csv"))
        );
        assert_eq!(statistics(&out), statistics(&whole));
        assert_eq!(journal_records(&out), 0, "the journal was left behind");
        // The kept jobs were carried over, not run again: their records, wall times
        // included (which a second run would not reproduce), stand in records.jsonl as the
        // journal had them.
        let records = String::from_utf8(read(&out.join("records.jsonl"))).unwrap();
        let lines: std::collections::HashSet<&str> = records.lines().collect();
        for l in &kept_lines {
            assert!(lines.contains(l.as_str()), "a kept job was run again: {l}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
