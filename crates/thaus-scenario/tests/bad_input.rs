//! The loader never panics, on any text: a property test over mutated scenario files and
//! arbitrary strings (issue 7, "Bad input"), and regression cases for the gaps found by
//! it, by the audit of the shipped files and by the fuzz target (`fuzz/`, see
//! docs/fuzzing.md).
//!
//! A case starts from one file of `data/scenarios` and applies one to four mutations —
//! delete, duplicate or truncate a line, put a hostile token in place of a value or of
//! one number of it, insert random bytes, swap two keys — or is an arbitrary string.
//! [`bad_input_support::exercise`] then parses it; a rejection must be one line starting
//! with the file's name, and a scenario that passes must build everything the commands
//! build and survive two steps of simulation and one planner step.

mod bad_input_support;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use bad_input_support::{Depth, exercise};
use proptest::prelude::*;

/// Two simulated steps per controller, and a planner step for horizons up to the
/// shipped files' 20 (a mutated horizon of hundreds would only cost time).
const DEPTH: Depth = Depth {
    sim_steps: 2,
    plan_horizon: 20,
};

/// Values hostile to a loader: non-finite, signed zero, out of range, subnormal, too
/// large for any integer type, and every other TOML type.
const TOKENS: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "-0.0",
    "1",
    "0.5",
    "1e308",
    "-1e308",
    "1e-320",
    "2001",
    "99999999999999999999999",
    "\"x\"",
    "\"\"",
    "[]",
    "[1, 2]",
    "{}",
    "{ a = 1 }",
    "true",
    "1979-05-27",
];

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/scenarios")
}

/// Every scenario file shipped, by name, in name order.
fn files() -> &'static [(String, String)] {
    static FILES: OnceLock<Vec<(String, String)>> = OnceLock::new();
    FILES.get_or_init(|| {
        let mut v: Vec<(String, String)> = std::fs::read_dir(data_dir())
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .map(|p| {
                let name = p.file_name().unwrap().to_string_lossy().into_owned();
                (name, std::fs::read_to_string(&p).unwrap())
            })
            .collect();
        v.sort();
        assert!(
            v.len() >= 6,
            "expected the six scenario files, got {}",
            v.len()
        );
        v
    })
}

#[derive(Debug, Clone)]
enum Mutation {
    DeleteLine(usize),
    DuplicateLine(usize),
    /// Replace the value of a `key = value` line (slot 0) or one number in it.
    ReplaceValue {
        line: usize,
        slot: usize,
        token: usize,
    },
    Truncate(usize),
    InsertBytes {
        at: usize,
        bytes: Vec<u8>,
    },
    SwapKeys(usize, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let n = any::<usize>;
    prop_oneof![
        1 => n().prop_map(Mutation::DeleteLine),
        1 => n().prop_map(Mutation::DuplicateLine),
        6 => (n(), n(), 0..TOKENS.len())
            .prop_map(|(line, slot, token)| Mutation::ReplaceValue { line, slot, token }),
        1 => n().prop_map(Mutation::Truncate),
        1 => (n(), prop::collection::vec(any::<u8>(), 1..8))
            .prop_map(|(at, bytes)| Mutation::InsertBytes { at, bytes }),
        1 => (n(), n()).prop_map(|(a, b)| Mutation::SwapKeys(a, b)),
    ]
}

/// The byte range of the key and of the value of a `key = value` line (the value ends at
/// a `#` comment), or `None` for any other line.
fn key_value(line: &str) -> Option<((usize, usize), (usize, usize))> {
    let eq = line.find('=')?;
    let key = line[..eq].trim();
    if key.is_empty()
        || !key
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-.\"".contains(c))
    {
        return None;
    }
    let k0 = line.find(key)?;
    let end = line[eq..].find('#').map_or(line.len(), |h| eq + h);
    Some(((k0, k0 + key.len()), (eq + 1, end)))
}

/// The byte ranges of the numbers in `s` (a digit, or a sign before a digit, then digits,
/// `.`, `e`, `E`, `+`, `-`, `_`).
fn numbers(s: &str) -> Vec<(usize, usize)> {
    let b = s.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts =
            b[i].is_ascii_digit() || (b[i] == b'-' && i + 1 < b.len() && b[i + 1].is_ascii_digit());
        let inside_word = i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_');
        if starts && !inside_word {
            let j0 = i;
            i += 1;
            while i < b.len() && (b[i].is_ascii_digit() || b".eE+-_".contains(&b[i])) {
                i += 1;
            }
            out.push((j0, i));
        } else {
            i += 1;
        }
    }
    out
}

fn floor_char_boundary(s: &str, i: usize) -> usize {
    let mut i = i.min(s.len());
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

fn apply(text: &str, m: &Mutation) -> String {
    let mut lines: Vec<String> = text.split('\n').map(str::to_owned).collect();
    let kv: Vec<usize> = (0..lines.len())
        .filter(|&i| key_value(&lines[i]).is_some())
        .collect();
    match m {
        Mutation::DeleteLine(i) => {
            lines.remove(i % lines.len());
        }
        Mutation::DuplicateLine(i) => {
            let i = i % lines.len();
            let l = lines[i].clone();
            lines.insert(i, l);
        }
        Mutation::ReplaceValue { line, slot, token } if !kv.is_empty() => {
            let l = &mut lines[kv[line % kv.len()]];
            let (_, (v0, v1)) = key_value(l).unwrap();
            let spans = numbers(&l[v0..v1]);
            let (a, b) = match slot % (1 + spans.len()) {
                0 => (v0, v1),
                k => (v0 + spans[k - 1].0, v0 + spans[k - 1].1),
            };
            let pad = if a == v0 { " " } else { "" };
            l.replace_range(a..b, &format!("{pad}{}", TOKENS[*token]));
        }
        Mutation::SwapKeys(a, b) if !kv.is_empty() => {
            let (ia, ib) = (kv[a % kv.len()], kv[b % kv.len()]);
            let ((a0, a1), _) = key_value(&lines[ia]).unwrap();
            let ((b0, b1), _) = key_value(&lines[ib]).unwrap();
            let ka = lines[ia][a0..a1].to_owned();
            let kb = lines[ib][b0..b1].to_owned();
            lines[ia].replace_range(a0..a1, &kb);
            lines[ib].replace_range(b0..b1, &ka);
        }
        Mutation::Truncate(n) => {
            let t = lines.join("\n");
            let cut = floor_char_boundary(&t, n % (t.len() + 1));
            return t[..cut].to_owned();
        }
        Mutation::InsertBytes { at, bytes } => {
            let mut t = lines.join("\n");
            let at = floor_char_boundary(&t, at % (t.len() + 1));
            t.insert_str(at, &String::from_utf8_lossy(bytes));
            return t;
        }
        Mutation::ReplaceValue { .. } | Mutation::SwapKeys(..) => {}
    }
    lines.join("\n")
}

fn check(name: &str, text: &str) -> Result<(), TestCaseError> {
    let path = PathBuf::from("mutated").join(name);
    exercise(&path, text, DEPTH).map_err(|e| TestCaseError::fail(format!("{e}\n--- text:\n{text}")))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1500))]

    #[test]
    fn mutated_scenario_files_never_panic(
        file in any::<prop::sample::Index>(),
        mutations in prop::collection::vec(mutation(), 1..=4),
    ) {
        let (name, text) = &files()[file.index(files().len())];
        let mut t = text.clone();
        for m in &mutations {
            t = apply(&t, m);
        }
        check(name, &t)?;
    }
}

/// A float for a TOML file: any `f64` (NaN and ±∞ as TOML spells them), or one of a
/// few orders of magnitude around the files' own numbers, which more often passes
/// validation and so reaches the simulation and the planner.
fn toml_float() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<f64>(),
        -10.0..10.0f64,
        (-12..12i32, -1.0..1.0f64).prop_map(|(e, m)| m * 10f64.powi(e)),
    ]
    .prop_map(|x| {
        if x.is_nan() {
            "nan".to_owned()
        } else if x.is_infinite() {
            if x > 0.0 { "inf" } else { "-inf" }.to_owned()
        } else {
            format!("{x:?}")
        }
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn numbers_replaced_by_any_float_never_panic(
        file in any::<prop::sample::Index>(),
        edits in prop::collection::vec((any::<usize>(), any::<usize>(), toml_float()), 1..=3),
    ) {
        let (name, text) = &files()[file.index(files().len())];
        let mut lines: Vec<String> = text.split('\n').map(str::to_owned).collect();
        let kv: Vec<usize> = (0..lines.len())
            .filter(|&i| key_value(&lines[i]).is_some_and(|(_, (a, b))| !numbers(&lines[i][a..b]).is_empty()))
            .collect();
        for (line, slot, x) in &edits {
            let l = &mut lines[kv[line % kv.len()]];
            let (_, (v0, v1)) = key_value(l).unwrap();
            let spans = numbers(&l[v0..v1]);
            let (a, b) = spans[slot % spans.len()];
            l.replace_range(v0 + a..v0 + b, x);
        }
        check(name, &lines.join("\n"))?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    #[test]
    fn arbitrary_text_never_panics(text in "\\PC{0,300}") {
        check("arbitrary.toml", &text)?;
    }

    /// Strings over TOML's own punctuation reach the parser's deeper states (tables,
    /// arrays, dotted keys) more often than arbitrary characters do.
    #[test]
    fn toml_like_text_never_panics(text in "[a-z_=\\[\\]{}., \"'#0-9\\n+-]{0,300}") {
        check("toml_like.toml", &text)?;
    }
}

// ---------------------------------------------------------------------------------------
// The mutations themselves, and the regression cases.
// ---------------------------------------------------------------------------------------

#[test]
fn value_replacement_hits_the_value_and_its_numbers() {
    let line = "std = [0.1, 0.2]   # m";
    let ((k0, k1), (v0, v1)) = key_value(line).unwrap();
    assert_eq!(&line[k0..k1], "std");
    assert_eq!(line[v0..v1].trim(), "[0.1, 0.2]");
    assert_eq!(numbers(&line[v0..v1]).len(), 2);
    let whole = apply(
        line,
        &Mutation::ReplaceValue {
            line: 0,
            slot: 0,
            token: 0,
        },
    );
    assert_eq!(whole, "std = nan# m");
    let second = apply(
        line,
        &Mutation::ReplaceValue {
            line: 0,
            slot: 2,
            token: 2,
        },
    );
    assert_eq!(second, "std = [0.1, -inf]   # m");
    assert!(key_value("[world.robot_sensor]").is_none());
    assert_eq!(
        apply("a = 1\nb = 2", &Mutation::SwapKeys(0, 1)),
        "b = 1\na = 2"
    );
}

fn text(file: &str) -> String {
    std::fs::read_to_string(data_dir().join(file)).unwrap()
}

/// `file` with `from` (which must occur once) replaced by `to`, rejected; the message.
fn rejected(file: &str, from: &str, to: &str) -> String {
    let t = text(file);
    assert_eq!(t.matches(from).count(), 1, "{file}: {from}");
    let path = Path::new("regression").join(file);
    let t = t.replacen(from, to, 1);
    exercise(&path, &t, DEPTH).unwrap();
    thaus_scenario::parse(&path, &t)
        .expect_err(&format!("{file}: {to} was accepted"))
        .to_string()
}

#[test]
fn shipped_files_build_and_run_whole() {
    for (name, t) in files() {
        let path = data_dir().join(name);
        exercise(&path, t, DEPTH).unwrap();
        thaus_scenario::parse(&path, t).unwrap();
    }
}

/// Each gap found, with the key its message must name (a derived matrix's name, such as
/// `planning.v` or `cov[0][0]`, or an empty value, was named before the fix).
#[test]
fn regressions_name_the_files_key() {
    let cases: &[(&str, &str, &str, &str)] = &[
        // A standard deviation whose square overflows or underflows.
        (
            "s5_rendezvous.toml",
            "measurement_std = [0.2, 0.2, 0.05]",
            "measurement_std = [1e308, 0.2, 0.05]",
            "planning.robot.measurement_std[0]",
        ),
        (
            "s5_rendezvous.toml",
            "measurement_std = [0.2, 0.2, 0.05]",
            "measurement_std = [1e-320, 0.2, 0.05]",
            "planning.robot.measurement_std[0]",
        ),
        (
            "s5_rendezvous.toml",
            "std = [0.1, 0.1, 0.05, 0.05, 0.05, 0.01]",
            "std = [1e200, 0.1, 0.05, 0.05, 0.05, 0.01]",
            "planning.robot.std[0]",
        ),
        (
            "s5_rendezvous.toml",
            "process_std = [0.2, 0.2, 0.01, 0.1, 0.1, 0.01]",
            "process_std = [1e308, 0.2, 0.01, 0.1, 0.1, 0.01]",
            "planning.robot.process_std[0]",
        ),
        (
            "s5_closed_loop.toml",
            "process_std = [0.1, 0.1]           # W_D (docs/spec.md §3)",
            "process_std = [1e308, 0.1]           # W_D (docs/spec.md §3)",
            "divers[0].process_std[0]",
        ),
        (
            "s3_static_diver.toml",
            "std = [0.05, 0.05]",
            "std = [1e-320, 0.05]",
            "divers[0].sensor.std[0]",
        ),
        (
            "s3_static_diver.toml",
            "std = [0.01, 0.01, 0.01]",
            "std = [0.01, 1e-320, 0.01]",
            "world.robot_sensor.std[1]",
        ),
        (
            "s3_static_diver.toml",
            "position_jitter_std = [0.0, 0.0]",
            "position_jitter_std = [1e308, 0.0]",
            "divers[0].position_jitter_std[0]",
        ),
        // A step so long that the scaled process noise overflows.
        (
            "s5_rendezvous.toml",
            "dt = 0.25",
            "dt = 1e308",
            "planning.dt",
        ),
        ("s3_static_diver.toml", "dt = 0.25", "dt = 61.0", "world.dt"),
        // Absurd counts: substeps (a hang), a run's log (memory), radii (a panic in
        // the collision probability of `thaus plan`).
        (
            "s5_rendezvous.toml",
            "substeps = 1",
            "substeps = 1000000000000",
            "planning.robot.substeps",
        ),
        (
            "s3_static_diver.toml",
            "substeps = 1",
            "substeps = 1000000000000",
            "world.substeps",
        ),
        (
            "s3_static_diver.toml",
            "duration = 90.0",
            "duration = 250000.25",
            "world.duration",
        ),
        (
            "s5_rendezvous.toml",
            "robot_radius = 0.5",
            "robot_radius = 1e300",
            "planning.robot_radius",
        ),
        (
            "s5_rendezvous.toml",
            "diver_radius = 0.5",
            "diver_radius = 100.5",
            "planning.diver_radius",
        ),
        // S1's experiments named their struct fields, not the file's keys.
        (
            "s1_identification.toml",
            "velocity_duration = 10.0",
            "velocity_duration = 1e300",
            "identification.velocity_duration",
        ),
        (
            "s1_identification.toml",
            "position_duration = 60.0",
            "position_duration = 0.01",
            "identification.position_duration",
        ),
    ];
    for (file, from, to, key) in cases {
        let msg = rejected(file, from, to);
        assert!(msg.contains(&format!("{key} =")), "{to}: {msg}");
        assert!(!msg.contains('\n'), "{msg}");
    }
}

#[test]
fn limits_accept_what_they_document() {
    // The largest run of one diver, the longest step, the most substeps, the largest
    // radius and the extreme standard deviations are accepted.
    let ok = |file: &str, from: &str, to: &str| {
        let t = text(file).replacen(from, to, 1);
        thaus_scenario::parse(Path::new(file), &t).unwrap_or_else(|e| panic!("{to}: {e}"));
    };
    ok(
        "s3_static_diver.toml",
        "duration = 90.0",
        "duration = 250000.0",
    );
    ok("s5_rendezvous.toml", "substeps = 1", "substeps = 1000");
    ok(
        "s5_rendezvous.toml",
        "robot_radius = 0.5",
        "robot_radius = 100.0",
    );
    ok(
        "s5_rendezvous.toml",
        "process_std = [0.2, 0.2, 0.01, 0.1, 0.1, 0.01]",
        "process_std = [1e-9, 1e9, 0.01, 0.1, 0.1, 0.01]",
    );
    let t = text("s3_static_diver.toml")
        .replacen("dt = 0.25", "dt = 60.0", 1)
        .replacen("duration = 90.0", "duration = 120.0", 1);
    thaus_scenario::parse(Path::new("s3"), &t).unwrap();
    assert_eq!(thaus_scenario::MAX_DT, 60.0);
}

/// Found by the property test: a lone carriage return made the parser's message two
/// lines on a terminal, and the excerpt of the file echoed its control characters raw.
#[test]
fn a_lone_carriage_return_or_an_escape_stays_out_of_the_message() {
    for text in [
        "\rname = \"x\"",
        "name = \"x\u{1b}[2J\"\ndescription = 1\r\n",
        "\u{1b}[31m = 1",
    ] {
        let msg = thaus_scenario::parse(Path::new("cr.toml"), text)
            .unwrap_err()
            .to_string();
        assert!(msg.starts_with("cr.toml: "), "{msg:?}");
        assert!(!msg.chars().any(char::is_control), "{msg:?}");
    }
}

/// `text` with `from` (which must occur once) replaced by `to`, rejected by `parse` (and
/// not panicking when exercised); the message.
fn refused(name: &str, t: &str) -> String {
    let path = Path::new("refused").join(name);
    exercise(&path, t, DEPTH).unwrap();
    let msg = thaus_scenario::parse(&path, t)
        .expect_err(&format!("{name} was accepted"))
        .to_string();
    assert!(!msg.contains('\n'), "{msg}");
    msg
}

/// Issue 18, "Inputs it should refuse": each input that passed before, with what its
/// message must say (the key, the value, and the limit or the expected form).
#[test]
fn inputs_it_should_refuse_are_refused_naming_the_key_and_the_value() {
    let cases: &[(&str, &str, &str, &[&str])] = &[
        // Fixed-length arrays with one element too many (the extra was ignored).
        (
            "s5_rendezvous.toml",
            "q = [1.0, 1.0]",
            "q = [1.0, 1.0, nan]",
            &[
                "q = [1.0, 1.0, nan]",
                "invalid length 3",
                "exactly 2 numbers",
            ],
        ),
        (
            "s3_static_diver.toml",
            "initial_robot = [0.3, 2.5, 0.0, 0.0, 0.0, 0.0]",
            "initial_robot = [0.3, 2.5, 0.0, 0.0, 0.0, 0.0, 7.0]",
            &[
                "initial_robot = [0.3, 2.5, 0.0, 0.0, 0.0, 0.0, 7.0]",
                "exactly 6 numbers",
            ],
        ),
        (
            "s5_rendezvous.toml",
            "tau_max = [30.0, 30.0, 3.0]",
            "tau_max = [30, 30, 3, -5]",
            &[
                "tau_max = [30, 30, 3, -5]",
                "invalid length 4",
                "exactly 3 numbers",
            ],
        ),
        // One too few was refused already; it stays so, with the same wording.
        (
            "s5_rendezvous.toml",
            "tau_max = [30.0, 30.0, 3.0]",
            "tau_max = [30, 30]",
            &[
                "tau_max = [30, 30]",
                "invalid length 2",
                "exactly 3 numbers",
            ],
        ),
        // A list of fixed-length arrays: each must have its length.
        (
            "s3_static_diver.toml",
            "dropouts = []\n\n[[divers]]",
            "dropouts = [[1.0, 2.0, 3.0]]\n\n[[divers]]",
            &["dropouts = [[1.0, 2.0, 3.0]]", "exactly 2 numbers"],
        ),
        // A table written as a positional array.
        (
            "s5_rendezvous.toml",
            "walls = { x_min = -2.0, x_max = 8.0, y_min = -4.0, y_max = 4.0 }",
            "walls = [-2.0, 8.0, -4.0, 4.0]",
            &["walls = [-2.0, 8.0, -4.0, 4.0]", "table of named keys"],
        ),
        // A duration shorter than one step (inf and NaN in the results before).
        (
            "s3_static_diver.toml",
            "duration = 90.0",
            "duration = 1e-10",
            &["world.duration = 1e-10", "at least one step"],
        ),
        (
            "s2_station_keeping.toml",
            "duration = 120.0",
            "duration = 1e-10",
            &["station_keeping.duration = 1e-10", "at least one step"],
        ),
        // An initial belief far wider than its measurement (the partially closed-loop
        // propagation failed on a non-positive-definite innovation covariance).
        (
            "s5_rendezvous.toml",
            "std = [0.1, 0.1, 0.05, 0.05]",
            "std = [1e9, 1e9, 1e9, 1e9]",
            &[
                "planning.divers[0].std[0] = 1e9:",
                "<= 100000 (the measurement_std[0] 0.1 times",
            ],
        ),
        (
            "s5_rendezvous.toml",
            "std = [0.1, 0.1, 0.05, 0.05, 0.05, 0.01]",
            "std = [0.1, 0.1, 1e5, 0.05, 0.05, 0.01]",
            &[
                "planning.robot.std[2] = 100000:",
                "<= 50000 (the measurement_std[2] 0.05 times",
            ],
        ),
        // Numbers in messages are compact: 1e-320, not its 300-odd digit expansion.
        (
            "s5_rendezvous.toml",
            "measurement_std = [0.2, 0.2, 0.05]",
            "measurement_std = [1e-320, 0.2, 0.05]",
            &["planning.robot.measurement_std[0] = 1e-320:", "in [1e-9, "],
        ),
        (
            "s3_static_diver.toml",
            "duration = 90.0",
            "duration = 1e300",
            &["world.duration = 1e300:"],
        ),
    ];
    for (file, from, to, needles) in cases {
        let t = text(file);
        assert_eq!(t.matches(from).count(), 1, "{file}: {from}");
        let msg = refused(file, &t.replacen(from, to, 1));
        for n in *needles {
            assert!(msg.contains(n), "{to}: {n:?} not in {msg}");
        }
        assert!(msg.len() < 400, "{to}: {} characters: {msg}", msg.len());
    }
}

/// `[[planning.divers]]` and `[[divers]]` hold at most `MAX_DIVERS` divers each: one more
/// is refused with the key, the count and the limit; the limit itself is accepted.
#[test]
fn the_number_of_divers_is_bounded() {
    let max = thaus_scenario::MAX_DIVERS;
    // The planning problem: the S5 diver repeated.
    let s5 = text("s5_rendezvous.toml");
    let block = s5
        .split("[[planning.divers]]")
        .nth(1)
        .unwrap()
        .split("[planning.solver]")
        .next()
        .unwrap();
    let divers = |n: usize| {
        s5.replacen(
            &format!("[[planning.divers]]{block}"),
            &format!("[[planning.divers]]{block}").repeat(n),
            1,
        )
    };
    thaus_scenario::parse(Path::new("s5"), &divers(max)).unwrap();
    let msg = refused("s5_rendezvous.toml", &divers(max + 1));
    let want = format!("planning.divers = {} divers: at most {max} divers", max + 1);
    assert!(msg.contains(&want), "{msg}");
    // The closed loop's divers: the S3 diver repeated.
    let s3 = text("s3_static_diver.toml");
    let start = s3.find("[[divers]]").unwrap();
    let end = s3[start..].find("[[controllers]]").unwrap() + start;
    let one = &s3[start..end];
    let many = |n: usize| s3.replacen(one, &one.repeat(n), 1);
    thaus_scenario::parse(Path::new("s3"), &many(max)).unwrap();
    let msg = refused("s3_static_diver.toml", &many(max + 1));
    let want = format!("divers = {} divers: at most {max} divers", max + 1);
    assert!(msg.contains(&want), "{msg}");
}

/// `load` reads at most `MAX_FILE_BYTES`: a larger file, and a device without end, are
/// refused with the limit, without reading them whole; a file at the limit is read.
#[test]
fn the_file_size_is_bounded() {
    let max = thaus_scenario::MAX_FILE_BYTES as usize;
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("scenario-file-size");
    std::fs::create_dir_all(&dir).unwrap();
    let s1 = text("s1_identification.toml");
    let padded = |n: usize| format!("{s1}\n{}", "#".repeat(n - s1.len() - 1));
    let at = dir.join("at_limit.toml");
    std::fs::write(&at, padded(max)).unwrap();
    thaus_scenario::load(&at).unwrap();
    let over = dir.join("over_limit.toml");
    std::fs::write(&over, padded(max + 1)).unwrap();
    let too_large = |path: &Path| {
        let e = thaus_scenario::load(path).unwrap_err();
        assert!(
            matches!(e, thaus_scenario::ScenarioError::TooLarge { .. }),
            "{e}"
        );
        let msg = e.to_string();
        assert!(
            msg.starts_with(&format!("{}: ", path.display()))
                && msg.contains(&format!("larger than {max} bytes")),
            "{msg}"
        );
    };
    too_large(&over);
    let zero = Path::new("/dev/zero");
    if zero.exists() {
        too_large(zero);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// At the widest initial belief accepted (`MAX_PRIOR_RATIO` times the measurement, for the
/// smallest, a middle and the largest measurement standard deviation), the partially
/// closed-loop planner step runs: its propagation keeps the covariances positive definite.
#[test]
fn the_widest_prior_accepted_plans_in_closed_loop_mode() {
    let ratio = thaus_scenario::MAX_PRIOR_RATIO;
    let s5 = text("s5_rendezvous.toml");
    for m in [thaus_scenario::MIN_STD, 0.1, 1e3] {
        let p = m * ratio;
        let t = s5
            .replacen(
                "std = [0.1, 0.1, 0.05, 0.05]",
                &format!("std = [{p:e}, {p:e}, 0.05, 0.05]"),
                1,
            )
            .replacen(
                "measurement_std = [0.1, 0.1]",
                &format!("measurement_std = [{m:e}, {m:e}]"),
                1,
            )
            .replacen(
                "std = [0.1, 0.1, 0.05, 0.05, 0.05, 0.01]",
                &format!("std = [{p:e}, {p:e}, {p:e}, 0.05, 0.05, 0.01]"),
                1,
            )
            .replacen(
                "measurement_std = [0.2, 0.2, 0.05]",
                &format!("measurement_std = [{m:e}, {m:e}, {m:e}]"),
                1,
            );
        let s = thaus_scenario::parse(Path::new("wide.toml"), &t)
            .unwrap_or_else(|e| panic!("measurement std {m:e}: {e}"));
        let hull = s.hulls().unwrap().model;
        let planning = s.planning.unwrap();
        assert_eq!(planning.mode, thaus_scenario::planning::ModeSpec::Pcl);
        let problem = planning.problem("planning", &hull).unwrap();
        let (robot, divers) = planning.beliefs("planning").unwrap();
        let settings = planning.settings("planning").unwrap();
        let mut planner = thaus_rhc::Planner::new(problem, settings).unwrap();
        if let Err(e) = planner.step(&robot, &divers) {
            panic!("measurement std {m:e}, prior {p:e}: {e}");
        }
    }
}
