//! `thaus kappa` and `thaus collision-probability` end to end.

use std::process::Command;

fn thaus(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_thaus"))
        .args(args)
        .output()
        .expect("thaus runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn json(s: &str) -> serde_json::Value {
    serde_json::from_str(s).expect("stdout is JSON")
}

#[test]
fn kappa_reports_table_small_object_and_worst_probability() {
    // E8: isotropic, δ = 0.01, R/σ = 1: κ_small = 7.82, exact κ = 9.19, P(κ_small) = 0.0175.
    let (code, out, err) = thaus(&[
        "kappa", "--delta", "0.01", "--radius", "1", "--cov", "1,0,1",
    ]);
    assert_eq!(code, 0, "{err}");
    let v = json(&out);
    let kt = v["kappa_table"].as_f64().unwrap();
    let ks = v["kappa_small_object"].as_f64().unwrap();
    let p = v["p_exact_worst_at_kappa"].as_f64().unwrap();
    let ps = v["p_exact_worst_at_small_object"].as_f64().unwrap();
    assert!((9.19..9.3).contains(&kt), "kappa_table {kt}");
    assert!((ks - 7.82).abs() < 0.005, "kappa_small_object {ks}");
    assert!(
        (0.009..=0.01 * (1.0 + 1e-6)).contains(&p),
        "p at table kappa {p}"
    );
    assert!((ps - 0.0175).abs() < 1e-4, "p at small-object kappa {ps}");
    assert_eq!(v["kappa_source"], "table");
}

#[test]
fn collision_probability_prints_p_exact() {
    let (code, out, err) = thaus(&[
        "collision-probability",
        "--offset",
        "-3,0",
        "--radius",
        "1",
        "--cov",
        "1,0,1",
    ]);
    assert_eq!(code, 0, "{err}");
    let p = json(&out)["p_exact"].as_f64().unwrap();
    // The noncentral χ²₂(λ = 9) distribution function at 1, summed independently as
    // Σⱼ Pois(j; 4.5)·P(Pois(0.5) > j): 0.010829450.
    assert!((p - 0.010_829_450).abs() < 1e-8, "p_exact {p}");
}

#[test]
fn bad_arguments_exit_2_with_one_line_naming_the_argument() {
    let cases: &[(&[&str], &str)] = &[
        (
            &["kappa", "--delta", "0.7", "--radius", "1", "--cov", "1,0,1"],
            "delta = 0.7",
        ),
        (
            &["kappa", "--delta", "0", "--radius", "1", "--cov", "1,0,1"],
            "delta = 0",
        ),
        (
            &["kappa", "--delta", "NaN", "--radius", "1", "--cov", "1,0,1"],
            "delta = NaN",
        ),
        (
            &[
                "kappa", "--delta", "0.01", "--radius", "-1", "--cov", "1,0,1",
            ],
            "radius = -1",
        ),
        (
            &[
                "kappa", "--delta", "0.01", "--radius", "1", "--cov", "1,2,1",
            ],
            "--cov 1,2,1",
        ),
        (
            &["kappa", "--delta", "0.01", "--radius", "1", "--cov", "1,0"],
            "--cov 1,0",
        ),
        (
            &[
                "collision-probability",
                "--offset",
                "1,x",
                "--radius",
                "1",
                "--cov",
                "1,0,1",
            ],
            "--offset 1,x",
        ),
        (
            &[
                "collision-probability",
                "--offset",
                "1,0",
                "--radius",
                "0",
                "--cov",
                "1,0,1",
            ],
            "radius = 0",
        ),
        (
            &[
                "collision-probability",
                "--offset",
                "1,0",
                "--radius",
                "1",
                "--cov",
                "1,0,-1",
            ],
            "not positive definite",
        ),
        (
            &[
                "collision-probability",
                "--offset",
                "NaN,0",
                "--radius",
                "1",
                "--cov",
                "1,0,1",
            ],
            "offset.x = NaN",
        ),
    ];
    for (args, needle) in cases {
        let (code, out, err) = thaus(args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(out.is_empty(), "{args:?} printed {out}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: `{err}` lacks `{needle}`");
    }
}
