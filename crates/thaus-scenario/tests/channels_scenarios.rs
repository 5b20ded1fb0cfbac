//! The shipped S1 and S2 files: they load, agree with `thaus_core::params`, reject bad
//! values naming the key, and reproduce the round trips and station keeping.

use std::path::{Path, PathBuf};

use thaus_core::params::{TABLE_I, TABLE_II, TABLE_III};
use thaus_core::testing::assert_close;
use thaus_dynamics::channel::Channel;
use thaus_scenario::channels::{AntiWindupKind, PlantModel, ScheduleUnit};
use thaus_scenario::{Scenario, ScenarioError, load, parse};

fn file(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../data/scenarios")
        .join(name)
}

fn text(name: &str) -> String {
    std::fs::read_to_string(file(name)).unwrap()
}

fn s1() -> Scenario {
    load(file("s1_identification.toml")).unwrap()
}

fn s2() -> Scenario {
    load(file("s2_station_keeping.toml")).unwrap()
}

/// Parses `name` with `from` replaced by `to` (exactly once) and returns the error text.
#[track_caller]
fn error_after(name: &str, from: &str, to: &str) -> String {
    let t = text(name);
    assert_eq!(
        t.matches(from).count(),
        1,
        "`{from}` must occur once in {name}"
    );
    let e = parse(Path::new(name), &t.replacen(from, to, 1)).unwrap_err();
    let msg = e.to_string();
    assert!(!msg.contains('\n'), "{msg}");
    msg
}

#[test]
fn shipped_files_load() {
    let a = s1();
    assert_eq!(a.name, "S1");
    assert!(a.identification.is_some() && a.station_keeping.is_none());
    let b = s2();
    assert_eq!(b.name, "S2");
    assert!(b.station_keeping.is_some() && b.identification.is_none());
}

#[test]
fn shipped_files_agree_with_params() {
    let id = s1().identification.unwrap();
    let sk = s2().station_keeping.unwrap();
    for ch in Channel::ALL {
        let i = ch.index();
        let c = id.channel(ch);
        assert_eq!(
            (c.velocity_plant.gain, c.velocity_plant.pole),
            TABLE_I[i],
            "{ch:?}"
        );
        assert_eq!(
            (c.position_plant.gain, c.position_plant.pole),
            TABLE_II[i],
            "{ch:?}"
        );
        // Documented choice: K_ej is the Table III proportional gain.
        assert_eq!(c.k_ej, TABLE_III[i].0, "{ch:?}");
        let c = sk.channel(ch);
        assert_eq!(
            (c.velocity_plant.gain, c.velocity_plant.pole),
            TABLE_I[i],
            "{ch:?}"
        );
        assert_eq!(
            (c.position_plant.gain, c.position_plant.pole),
            TABLE_II[i],
            "{ch:?}"
        );
        assert_eq!((c.kp, c.ki, c.kd), TABLE_III[i], "{ch:?}");
    }
}

#[test]
fn s2_holds_the_spec_schedule() {
    // Spec §5 S2: 0 → 1 m at 5 s → 0 at 65 s (surge, sway); 0 → 45° at 5 s → 0 (yaw); 120 s.
    let sk = s2().station_keeping.unwrap();
    assert_eq!(sk.duration, 120.0);
    assert_eq!(sk.anti_windup, AntiWindupKind::Clamping);
    for ch in Channel::ALL {
        let s = sk.schedule(ch).unwrap();
        let step = if ch == Channel::Yaw {
            std::f64::consts::FRAC_PI_4
        } else {
            1.0
        };
        assert_eq!(s.points().len(), 3);
        for (t, v) in [
            (0.0, 0.0),
            (4.99, 0.0),
            (5.0, step),
            (64.99, step),
            (65.0, 0.0),
            (120.0, 0.0),
        ] {
            assert_close(v, s.at(t), 1e-15, 0.0);
        }
    }
    assert_eq!(sk.yaw.schedule_unit, ScheduleUnit::Deg);
}

#[test]
fn s1_round_trips_recover_the_known_models() {
    // Same tolerances as the thaus-dynamics round-trip tests, which state their
    // justification from the noise level: v_f and t_c within 5 Cramér–Rao standard
    // deviations (here taken as the fit's own standard errors, within 20 % of the bound),
    // and the position-derived plant within 2.5 %.
    let id = s1().identification.unwrap();
    let results = id.run().unwrap();
    assert_eq!(results.len(), 3);
    for r in &results {
        let v = id.velocity_experiment(r.channel).unwrap();
        let f = &r.velocity.fit;
        assert_close(
            v.plant.final_velocity(v.k_j),
            f.final_velocity,
            0.0,
            6.0 * f.final_velocity_std,
        );
        assert_close(
            v.plant.time_constant(),
            f.time_constant,
            0.0,
            6.0 * f.time_constant_std,
        );
        let p = id.position_experiment(r.channel).unwrap();
        assert_close(p.plant.gain(), r.position.plant.gain(), 0.025, 0.0);
        assert_close(p.plant.pole(), r.position.plant.pole(), 0.025, 0.0);
    }
    // Bit-for-bit reproducible from the seed.
    assert_eq!(results, id.run().unwrap());
}

#[test]
fn s2_loops_are_stable_and_reach_their_setpoints() {
    let sk = s2().station_keeping.unwrap();
    for ch in Channel::ALL {
        let u_max = sk.channel(ch).u_max;
        for model in PlantModel::ALL {
            let run = sk.run(ch, model).unwrap();
            assert_eq!(run.times.len(), 12_001);
            assert!(run.commands.iter().all(|u| u.abs() <= u_max));
            let m = run.step_metrics(&sk.schedule(ch).unwrap()).unwrap();
            assert_eq!(m.len(), 2);
            for step in &m {
                // Sensible loops: modest overshoot, rise within the 60 s hold.
                assert!(step.overshoot_percent < 20.0, "{ch:?} {model:?}: {step:?}");
                assert!(
                    step.rise_time.is_some_and(|t| t < 30.0),
                    "{ch:?} {model:?}: {step:?}"
                );
            }
            // Back at the origin by the end, within 5 % of the step.
            let last = *run.positions.last().unwrap();
            let step = sk.schedule(ch).unwrap().points()[1].1;
            assert!(last.abs() < 0.05 * step, "{ch:?} {model:?}: {last}");
        }
    }
}

#[test]
fn bad_values_name_their_key() {
    let s1 = "s1_identification.toml";
    let s2 = "s2_station_keeping.toml";
    let cases = [
        // NaN.
        (
            s2,
            "kd = 3175.0",
            "kd = nan",
            "station_keeping.surge.kd = NaN",
        ),
        (
            s1,
            "k_ej = 315.0",
            "k_ej = nan",
            "identification.yaw.k_ej = NaN",
        ),
        // Negative time constant (the pole is 1/t_c).
        (
            s1,
            "pole = 0.769",
            "pole = -0.769",
            "identification.surge.velocity_plant.pole = -0.769",
        ),
        (
            s2,
            "pole = 0.217",
            "pole = -0.217",
            "station_keeping.sway.position_plant.pole = -0.217",
        ),
        // dt ≤ 0.
        (s2, "dt = 0.01", "dt = 0.0", "station_keeping.dt = 0"),
        (s2, "dt = 0.01", "dt = -0.01", "station_keeping.dt = -0.01"),
        (
            s1,
            "velocity_sample_rate = 100.0",
            "velocity_sample_rate = -1.0",
            "identification.velocity_sample_rate = -1",
        ),
        // Other ranges.
        (
            s1,
            "velocity_noise_std = 0.02",
            "velocity_noise_std = -0.02",
            "identification.yaw.velocity_noise_std = -0.02",
        ),
        (
            s2,
            "kp = 1500.0",
            "kp = -1500.0",
            "station_keeping.sway.kp = -1500",
        ),
        (
            s2,
            "schedule = [[0.0, 0.0], [5.0, 45.0], [65.0, 0.0]]",
            "schedule = [[0.0, 0.0], [65.0, 45.0], [5.0, 0.0]]",
            "station_keeping.yaw.schedule[2][0] = 5",
        ),
        (
            s2,
            "schedule_unit = \"deg\"",
            "schedule_unit = \"m\"",
            "station_keeping.yaw.schedule_unit = m",
        ),
        (
            s2,
            "duration = 120.0",
            "duration = 1e9",
            "station_keeping.duration = 1e9",
        ),
        (
            s2,
            "anti_windup = \"clamping\"",
            "anti_windup = \"back_calculation\"",
            "station_keeping.tracking_time",
        ),
    ];
    for (name, from, to, expected) in cases {
        let msg = error_after(name, from, to);
        assert!(
            msg.contains(expected),
            "{name}: {to}: got `{msg}`, expected `{expected}`"
        );
        assert!(msg.contains(name), "{msg}");
    }
}

#[test]
fn unknown_keys_and_bad_enums_are_parse_errors_naming_them() {
    let cases = [
        (
            "s2_station_keeping.toml",
            "ki = 4.0",
            "ki = 4.0\nkpp = 1.0",
            "kpp",
        ),
        (
            "s2_station_keeping.toml",
            "dt = 0.01",
            "dt = 0.01\nsubsteps = 2",
            "substeps",
        ),
        (
            "s1_identification.toml",
            "seed = 20110509",
            "seed = 20110509\nnoise = 1.0",
            "noise",
        ),
        (
            "s1_identification.toml",
            "{ gain = 0.0045, pole = 2.5 }",
            "{ gain = 0.0045, pole = 2.5, zero = 1.0 }",
            "zero",
        ),
        (
            "s2_station_keeping.toml",
            "anti_windup = \"clamping\"",
            "anti_windup = \"clamp\"",
            "clamp",
        ),
    ];
    for (name, from, to, key) in cases {
        let t = text(name);
        let e = parse(Path::new(name), &t.replacen(from, to, 1)).unwrap_err();
        assert!(matches!(e, ScenarioError::Parse { .. }), "{e:?}");
        let msg = e.to_string();
        assert!(msg.contains(key) && !msg.contains('\n'), "{msg}");
    }
}
