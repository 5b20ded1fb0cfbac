//! What `thaus run`, `thaus campaign` and `thaus campaign merge` leave on disk (issue 18,
//! "Output integrity"): the destination is checked before any work, the files appear
//! in one rename, and on any error nothing new is left behind — neither files nor
//! temporary directories nor created parents. An existing non-empty `--out` is refused
//! unless `--force`, which replaces it as a whole.
//!
//! A full disk is simulated with the binary's test hook `THAUS_TEST_FAULT=write:FILE`
//! (the write of FILE fails half-way with "no space left on device"), a rename blocked
//! at the end with `THAUS_TEST_FAULT=rename`.

mod common;

use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::{Duration, Instant};

use common::{fails, ok, scratch, short_s5cl, snapshot, thaus};

fn run(file: &Path, out: &Path, extra: &[&str], fault: Option<&str>) -> Output {
    let mut c = thaus();
    c.arg("run")
        .arg(file)
        .args(["--controller", "potential_field"]);
    c.args(extra).arg("--out").arg(out);
    if let Some(f) = fault {
        c.env("THAUS_TEST_FAULT", f);
    }
    c.output().unwrap()
}

fn campaign(file: &Path, out: &Path, extra: &[&str], fault: Option<&str>) -> Output {
    let mut c = thaus();
    c.arg("campaign")
        .arg(file)
        .args(["--runs", "2", "--seed", "3"]);
    c.args(["--controller", "potential_field"]);
    c.args(extra).arg("--out").arg(out);
    if let Some(f) = fault {
        c.env("THAUS_TEST_FAULT", f);
    }
    c.output().unwrap()
}

/// The names in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn a_non_empty_out_is_refused_without_force_and_replaced_whole_with_force() {
    let dir = scratch("integrity", "force");
    let file = short_s5cl(&dir);
    for (cmd, expected) in [
        (
            "run",
            vec![
                "beliefs.csv",
                "controls.csv",
                "divers.csv",
                "measurements.csv",
                "paths.svg",
                "summary.json",
                "truth.csv",
            ],
        ),
        (
            "campaign",
            vec![
                "episodes.csv",
                "records.jsonl",
                "summary.json",
                "timing.csv",
            ],
        ),
    ] {
        let out = dir.join(format!("{cmd}-out"));
        std::fs::create_dir(&out).unwrap();
        // A planner.csv of an earlier PCLRHC run, and a note.
        std::fs::write(out.join("planner.csv"), "old\n").unwrap();
        std::fs::write(out.join("notes.txt"), "old\n").unwrap();
        let go = |extra: &[&str]| {
            if cmd == "run" {
                run(&file, &out, extra, None)
            } else {
                campaign(&file, &out, extra, None)
            }
        };
        let before = snapshot(&dir);
        fails(&go(&[]), &["--out", "not empty", "--force"]);
        assert_eq!(snapshot(&dir), before, "{cmd}: refused, but wrote");
        ok(&go(&["--force"]));
        // The old files are gone: the directory is the new result alone.
        let expected: Vec<String> = expected.iter().map(|s| s.to_string()).collect();
        assert_eq!(names(&out), expected, "{cmd}");
        // An empty existing directory needs no --force.
        let empty = dir.join(format!("{cmd}-empty"));
        std::fs::create_dir(&empty).unwrap();
        let o = if cmd == "run" {
            run(&file, &empty, &[], None)
        } else {
            campaign(&file, &empty, &[], None)
        };
        ok(&o);
        assert_eq!(names(&empty), expected, "{cmd}");
    }
    // Nothing temporary beside the outputs.
    assert!(
        names(&dir).iter().all(|n| !n.starts_with('.')),
        "{:?}",
        names(&dir)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_full_disk_leaves_nothing_new_behind() {
    let dir = scratch("integrity", "full-disk");
    let file = short_s5cl(&dir);
    // The output goes under two parents that do not exist yet: they must go too.
    let out = dir.join("new-parent/deeper/out");
    let before = snapshot(&dir);
    for f in ["truth.csv", "summary.json", "paths.svg"] {
        let o = run(&file, &out, &[], Some(&format!("write:{f}")));
        fails(&o, &[f, "no space left on device"]);
        assert_eq!(snapshot(&dir), before, "run, write of {f} failed");
    }
    for f in [
        "journal.jsonl",
        "episodes.csv",
        "summary.json",
        "records.jsonl",
    ] {
        let o = campaign(&file, &out, &[], Some(&format!("write:{f}")));
        fails(&o, &[f, "no space left on device"]);
        assert_eq!(snapshot(&dir), before, "campaign, write of {f} failed");
    }
    // An existing destination with --force stays as it was.
    let kept = dir.join("kept");
    std::fs::create_dir(&kept).unwrap();
    std::fs::write(kept.join("summary.json"), "old\n").unwrap();
    let before = snapshot(&dir);
    let o = campaign(&file, &kept, &["--force"], Some("write:episodes.csv"));
    fails(&o, &["episodes.csv", "no space left on device"]);
    assert_eq!(snapshot(&dir), before);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_blocked_final_rename_keeps_the_old_directory_intact() {
    let dir = scratch("integrity", "blocked");
    let file = short_s5cl(&dir);
    let out = dir.join("out");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("summary.json"), "of the old campaign\n").unwrap();
    std::fs::write(out.join("episodes.csv"), "of the old campaign\n").unwrap();
    let before = snapshot(&dir);
    fails(
        &campaign(&file, &out, &["--force"], Some("rename")),
        &["moving", "no space left on device"],
    );
    assert_eq!(snapshot(&dir), before, "campaign");
    fails(
        &run(&file, &out, &["--force"], Some("rename")),
        &["moving", "no space left on device"],
    );
    assert_eq!(snapshot(&dir), before, "run");
    // The rename fails after the old directory was moved aside: it is moved back.
    for (what, o) in [
        (
            "campaign",
            campaign(&file, &out, &["--force"], Some("rename-after-aside")),
        ),
        (
            "run",
            run(&file, &out, &["--force"], Some("rename-after-aside")),
        ),
    ] {
        fails(&o, &["moving", "no space left on device"]);
        assert_eq!(
            snapshot(&dir),
            before,
            "{what}, the rename after the move aside"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_destinations_are_refused_before_any_work() {
    let dir = scratch("integrity", "bad-dest");
    let file = short_s5cl(&dir);
    let a_file = dir.join("a-file");
    std::fs::write(&a_file, "x\n").unwrap();
    let dangling = dir.join("dangling");
    std::os::unix::fs::symlink(dir.join("nowhere"), &dangling).unwrap();
    let to_file = dir.join("to-file");
    std::os::unix::fs::symlink(&a_file, &to_file).unwrap();
    let cases: Vec<(PathBuf, Vec<&str>)> = vec![
        (a_file.clone(), vec!["exists and is not a directory"]),
        (a_file.join("sub"), vec!["Not a directory"]),
        (dangling.clone(), vec!["a symlink to nothing"]),
        (to_file.clone(), vec!["a symlink to a file"]),
        // No one can create a directory in /proc, root included.
        (
            PathBuf::from("/proc/thaus-no-such-dir/out"),
            vec!["creating"],
        ),
    ];
    // The entries under `dir`, not followed through symlinks (one dangles).
    fn entries(d: &Path) -> Vec<PathBuf> {
        let mut v = Vec::new();
        for e in std::fs::read_dir(d).unwrap() {
            let p = e.unwrap().path();
            if std::fs::symlink_metadata(&p).unwrap().is_dir() {
                v.extend(entries(&p));
            }
            v.push(p);
        }
        v.sort();
        v
    }
    for (out, needles) in &cases {
        let before = entries(&dir);
        // A million episodes would run for hours: a quick failure was checked first.
        let t = Instant::now();
        let o = thaus()
            .arg("campaign")
            .arg(&file)
            .args(["--runs", "1000000", "--seed", "1", "--out"])
            .arg(out)
            .output()
            .unwrap();
        let mut all = vec!["--out"];
        all.extend(needles);
        fails(&o, &all);
        assert!(t.elapsed() < Duration::from_secs(20), "{}", out.display());
        assert_eq!(entries(&dir), before, "{}", out.display());
        let o = run(&file, out, &[], None);
        fails(&o, &all);
        assert_eq!(entries(&dir), before, "{}", out.display());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_destination_on_another_file_system_is_written_there() {
    let dir = scratch("integrity", "xdev");
    let shm = Path::new("/dev/shm");
    let other = shm.join(format!("thaus-xdev-{}", std::process::id()));
    let same_fs = std::fs::metadata(shm).map(|m| m.dev()).ok()
        == std::fs::metadata(&dir).map(|m| m.dev()).ok();
    if std::fs::create_dir_all(&other).is_err() || same_fs {
        eprintln!("skipped: /dev/shm is missing or on the same file system as the scratch dir");
        return;
    }
    let file = short_s5cl(&dir);
    // --out is a symlink to an (empty) directory on the other file system.
    let link = dir.join("link");
    std::fs::create_dir(other.join("target")).unwrap();
    std::os::unix::fs::symlink(other.join("target"), &link).unwrap();
    ok(&campaign(&file, &link, &[], None));
    assert!(other.join("target/episodes.csv").is_file());
    // --out inside a symlinked directory of the other file system.
    let parent = dir.join("parent-link");
    std::os::unix::fs::symlink(&other, &parent).unwrap();
    ok(&run(&file, &parent.join("run-out"), &[], None));
    assert!(other.join("run-out/summary.json").is_file());
    // Nothing temporary left on either side.
    for d in [&dir, &other] {
        assert!(
            names(d).iter().all(|n| !n.starts_with('.')),
            "{:?}",
            names(d)
        );
    }
    let _ = std::fs::remove_dir_all(&other);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_250_character_directory_name_works() {
    let dir = scratch("integrity", "long");
    let file = short_s5cl(&dir);
    let long = "d".repeat(250);
    let out = dir.join(&long);
    ok(&campaign(&file, &out, &[], None));
    assert!(out.join("episodes.csv").is_file());
    ok(&run(&file, &out, &["--force"], None));
    assert!(out.join("truth.csv").is_file());
    assert_eq!(names(&dir), vec![long, "s5cl_short.toml".to_owned()]);
    let _ = std::fs::remove_dir_all(&dir);
}
