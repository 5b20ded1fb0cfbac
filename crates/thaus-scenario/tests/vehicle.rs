//! `[vehicle]` and `[vehicle.model]`: the hull of a file reaches the truth, the
//! estimators and the planner; the default preset changes nothing; a non-default hull's
//! channels are recovered by the S1 identification; every bad key is refused naming the
//! key and the value.

mod bad_input_support;

use std::path::{Path, PathBuf};

use nalgebra::{Vector2, Vector3};
use thaus_core::testing::assert_close;
use thaus_dynamics::VehicleParams;
use thaus_dynamics::channel::{Channel, Sampled, add_noise, identify_first_order};
use thaus_dynamics::coupled::{CoupledModel, Input, State};
use thaus_scenario::world::VehicleKind;
use thaus_scenario::{Scenario, parse};
use thaus_sim::{Observation, Plant};

fn file(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../data/scenarios")
        .join(name)
}

fn text(name: &str) -> String {
    std::fs::read_to_string(file(name)).unwrap()
}

/// `name`'s text with `vehicle` (TOML, one or more tables) put after the description.
fn with_vehicle(name: &str, vehicle: &str) -> String {
    let t = text(name);
    let at = t.find("\ndescription = ").unwrap();
    let end = at + 1 + t[at + 1..].find('\n').unwrap();
    format!("{}\n{vehicle}\n{}", &t[..=end], &t[end + 1..])
}

fn load(name: &str, vehicle: &str) -> Scenario {
    parse(Path::new(name), &with_vehicle(name, vehicle))
        .unwrap_or_else(|e| panic!("{vehicle}: {e}"))
}

/// The message of `name` with `vehicle` added, which must be refused.
#[track_caller]
fn refused(name: &str, vehicle: &str) -> String {
    let t = with_vehicle(name, vehicle);
    bad_input_support::exercise(Path::new(name), &t, DEPTH).unwrap();
    let e = parse(Path::new(name), &t)
        .expect_err(&format!("{vehicle} was accepted"))
        .to_string();
    assert!(e.starts_with(&format!("{name}: ")), "{e}");
    assert!(!e.contains('\n'), "{e}");
    e
}

/// As the loader's property test: two simulated steps, a planner step.
const DEPTH: bad_input_support::Depth = bad_input_support::Depth {
    sim_steps: 2,
    plan_horizon: 20,
};

const S5CL: &str = "s5_closed_loop.toml";
const S5: &str = "s5_rendezvous.toml";
const S1: &str = "s1_identification.toml";

/// Table IV scaled by ±20 %, key by key, with linear damping: a hull far enough from the
/// default that anything still on Table IV shows.
const HULL_20: &str = "[vehicle]
m = 25.08
iz = 0.72
x_udot = -23.424
y_vdot = -13.648
n_rdot = -1.0872
x_uu = -33.072
y_vv = -8.796
n_rr = -0.2792
x_u = -4.0
y_v = -2.5
n_r = -0.3
";

fn hull_20() -> VehicleParams {
    VehicleParams {
        m: 25.08,
        iz: 0.72,
        x_udot: -23.424,
        y_vdot: -13.648,
        n_rdot: -1.0872,
        x_uu: -33.072,
        y_vv: -8.796,
        n_rr: -0.2792,
        x_u: -4.0,
        y_v: -2.5,
        n_r: -0.3,
    }
}

fn coupled(s: &Scenario) -> CoupledModel {
    match s.closed_loop().unwrap().unwrap().world.plant {
        Plant::Coupled(m) => m,
        p => panic!("not coupled: {p:?}"),
    }
}

#[test]
fn without_vehicle_or_with_the_preset_every_hull_is_table_iv() {
    let iv = VehicleParams::table_iv();
    let explicit = format!(
        "[vehicle]\nm = {}\niz = {}\nx_udot = {}\ny_vdot = {}\nn_rdot = {}\nx_uu = {}\n\
         y_vv = {}\nn_rr = {}\n",
        iv.m, iv.iz, iv.x_udot, iv.y_vdot, iv.n_rdot, iv.x_uu, iv.y_vv, iv.n_rr
    );
    let base = parse(Path::new(S5CL), &text(S5CL)).unwrap();
    let reference = base.closed_loop().unwrap().unwrap();
    for v in [
        "[vehicle]\npreset = \"vlbv300\"\n",
        "[vehicle]\npreset = \"vlbv300\"\n[vehicle.model]\n",
        "[vehicle]\npreset = \"vlbv300\"\nx_u = 0.0\n[vehicle.model]\npreset = \"vlbv300\"\n",
        explicit.as_str(),
    ] {
        let s = load(S5CL, v);
        let h = s.hulls().unwrap();
        assert_eq!((h.truth, h.model), (iv, iv), "{v}");
        let cl = s.closed_loop().unwrap().unwrap();
        assert_eq!(cl.world, reference.world, "{v}");
        let p = s.planning.as_ref().unwrap();
        assert_eq!(
            p.problem("planning", &h.model).unwrap().model,
            base.planning
                .as_ref()
                .unwrap()
                .problem("planning", &base.hulls().unwrap().model)
                .unwrap()
                .model,
            "{v}"
        );
        // The same run, bit for bit, for every controller: truth, commands and beliefs.
        let mut world = cl.world.clone();
        world.steps = 8;
        for name in cl.controller_names() {
            let run = |c: &thaus_scenario::ClosedLoop| {
                thaus_sim::run(&world, c.controller(Some(name)).unwrap().as_mut()).unwrap()
            };
            let (a, b) = (run(&reference), run(&cl));
            assert_eq!(a.truth_hash(), b.truth_hash(), "{v}: {name}");
            assert_eq!(a.commands, b.commands, "{v}: {name}");
            assert_eq!(a.robot_beliefs, b.robot_beliefs, "{v}: {name}");
        }
    }
}

#[test]
fn the_hull_reaches_the_truth_the_planner_and_the_estimators() {
    let s = load(S5CL, HULL_20);
    let h = s.hulls().unwrap();
    assert_eq!((h.truth, h.model), (hull_20(), hull_20()));
    let cl = s.closed_loop().unwrap().unwrap();
    assert_eq!(cl.hulls(), &h);
    assert_eq!(*coupled(&s).params(), hull_20());
    let problem = s
        .planning
        .as_ref()
        .unwrap()
        .problem("planning", &h.model)
        .unwrap();
    assert_eq!(*problem.model.params(), hull_20());
    // The decoupled plant's force map is the hull's (acceleration matching).
    let Plant::Decoupled(d) = cl.with_vehicle(VehicleKind::Decoupled).unwrap().world.plant else {
        panic!("not decoupled")
    };
    let md = hull_20().mass_diagonal();
    for (j, k) in d.force_to_joystick().iter().enumerate() {
        assert_close(1.0 / (md[j] * d.plants()[j].gain()), *k, 1e-15, 0.0);
    }
    // The estimator predicts with the hull: one thrust step from a measured pose.
    let tracker_mean = |cl: &thaus_scenario::ClosedLoop| {
        let mut t = cl.belief_tracker(None).unwrap();
        let divers = [Some(Vector2::new(2.0, 0.0))];
        let mut obs = Observation {
            step: 0,
            t: 0.0,
            dt: cl.world.dt,
            last_command: Input::zeros(),
            robot: Some(Vector3::zeros()),
            divers: &divers,
        };
        t.update(&obs).unwrap();
        obs.step = 1;
        obs.t = obs.dt;
        obs.robot = None;
        obs.last_command = Input::new(20.0, -10.0, 1.0);
        t.update(&obs).unwrap();
        t.robot().unwrap().mean
    };
    let dt = cl.world.dt;
    let substeps = coupled(&s).substeps();
    let expect = |p: VehicleParams| {
        CoupledModel::new(p, dt, substeps)
            .unwrap()
            .step(&State::zeros(), &Input::new(20.0, -10.0, 1.0))
    };
    assert_eq!(tracker_mean(&cl), expect(hull_20()));
    let default = parse(Path::new(S5CL), &text(S5CL))
        .unwrap()
        .closed_loop()
        .unwrap()
        .unwrap();
    assert_eq!(tracker_mean(&default), expect(VehicleParams::table_iv()));
    assert!((expect(hull_20()) - expect(VehicleParams::table_iv())).amax() > 1e-3);
}

#[test]
fn a_mismatch_study_gives_the_controllers_another_hull() {
    // The truth is the ±20 % hull; the controllers believe in Table IV.
    let s = load(
        S5CL,
        &format!("{HULL_20}\n[vehicle.model]\npreset = \"vlbv300\"\n"),
    );
    let h = s.hulls().unwrap();
    assert_eq!(h.truth, hull_20());
    assert_eq!(h.model, VehicleParams::table_iv());
    assert_eq!(*coupled(&s).params(), hull_20());
    let p = s.planning.as_ref().unwrap();
    assert_eq!(
        *p.problem("planning", &h.model).unwrap().model.params(),
        VehicleParams::table_iv()
    );
    // [vehicle.model] without a preset replaces keys of the truth's hull.
    let s = load(
        S5CL,
        &format!("{HULL_20}\n[vehicle.model]\nm = 20.0\nx_u = 0.0\n"),
    );
    let h = s.hulls().unwrap();
    assert_eq!(h.truth, hull_20());
    assert_eq!(
        h.model,
        VehicleParams {
            m: 20.0,
            x_u: 0.0,
            ..hull_20()
        }
    );
    // The closed loop runs on both, every controller.
    let cl = s.closed_loop().unwrap().unwrap();
    let mut world = cl.world.clone();
    world.steps = 12;
    for name in cl.controller_names() {
        let log = thaus_sim::run(&world, cl.controller(Some(name)).unwrap().as_mut())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(log.steps(), 12, "{name}");
    }
}

#[test]
fn a_preset_with_overrides_replaces_only_the_keys_given() {
    let s = load(
        S5,
        "[vehicle]\npreset = \"vlbv300\"\nm = 30.0\nn_r = -0.2\n",
    );
    let h = s.hulls().unwrap();
    let expected = VehicleParams {
        m: 30.0,
        n_r: -0.2,
        ..VehicleParams::table_iv()
    };
    assert_eq!((h.truth, h.model), (expected, expected));
    // A full hull without a preset, linear damping defaulting to 0.
    let h = load(
        S5,
        HULL_20
            .replace("x_u = -4.0\ny_v = -2.5\nn_r = -0.3\n", "")
            .as_str(),
    )
    .hulls()
    .unwrap();
    assert_eq!(
        h.truth,
        VehicleParams {
            x_u: 0.0,
            y_v: 0.0,
            n_r: 0.0,
            ..hull_20()
        }
    );
}

/// The planner follows the hull: on the S5 problem the ±20 % hull plans another first
/// command and other covariances (the chance constraints see them) than Table IV.
#[test]
fn the_planner_plans_on_the_files_hull() {
    let solve = |s: &Scenario| {
        let p = s.planning.as_ref().unwrap();
        let problem = p.problem("planning", &s.hulls().unwrap().model).unwrap();
        let (robot, divers) = p.beliefs("planning").unwrap();
        let mut planner =
            thaus_rhc::Planner::new(problem, p.settings("planning").unwrap()).unwrap();
        planner.step(&robot, &divers).unwrap();
        let t = &planner.plan().trajectory;
        (*t.control(0), t.robot(5).cov)
    };
    let iv = solve(&parse(Path::new(S5), &text(S5)).unwrap());
    let preset = solve(&load(S5, "[vehicle]\npreset = \"vlbv300\"\n"));
    assert_eq!(format!("{iv:?}"), format!("{preset:?}"));
    let other = solve(&load(S5, HULL_20));
    assert!(
        (other.0 - iv.0).amax() > 1e-3,
        "{:?} vs {:?}",
        other.0,
        iv.0
    );
    assert!((other.1 - iv.1).amax() > 1e-9);
}

/// S1's identification (the Levenberg–Marquardt fit of (v_f, t_c) on a sampled velocity
/// step with S1's sample rate, record length, noise and seed) recovers the channels of a
/// non-default hull from the coupled model itself: a pure surge (sway, yaw) step of the
/// hull's truth is the first-order plant b/(s + a), b = 1/M_jj, a = −D_j/M_jj
/// (`VehicleParams::channel_plant`), and not Table IV's masses. The hulls are Table IV's
/// masses and added masses scaled by 1.2 and by 0.8, with linear damping for time
/// constants of 1.5 s and no quadratic damping (with it the channel is not first order).
#[test]
fn s1_identification_recovers_a_non_default_hulls_channels() {
    let iv = VehicleParams::table_iv();
    let iv_mass = iv.mass_diagonal();
    for f in [1.2, 0.8] {
        let md = iv_mass * f;
        let hull = format!(
            "[vehicle]\nm = {}\niz = {}\nx_udot = {}\ny_vdot = {}\nn_rdot = {}\n\
             x_uu = 0.0\ny_vv = 0.0\nn_rr = 0.0\nx_u = {}\ny_v = {}\nn_r = {}\n",
            iv.m * f,
            iv.iz * f,
            iv.x_udot * f,
            iv.y_vdot * f,
            iv.n_rdot * f,
            -md[0] / 1.5,
            -md[1] / 1.5,
            -md[2] / 1.5,
        );
        let s = load(S1, &hull);
        let p = s.hulls().unwrap().truth;
        let id = s.identification.as_ref().unwrap();
        let dt = 1.0 / id.velocity_sample_rate;
        let n = (id.velocity_duration * id.velocity_sample_rate).round() as usize + 1;
        let model = CoupledModel::new(p, dt, 1).unwrap();
        let mut rng = id.rng();
        for ch in Channel::ALL {
            let j = ch.index();
            let plant = p.channel_plant(ch).unwrap();
            assert_close(1.5, plant.time_constant(), 1e-12, 0.0);
            // A step to 0.5 m/s (rad/s), well above S1's noise of the channel.
            let force = 0.5 * plant.pole() / plant.gain();
            let mut tau = Input::zeros();
            tau[j] = force;
            let mut x = State::zeros();
            let mut truth = Sampled::default();
            for k in 0..n {
                truth.times.push(k as f64 * dt);
                truth.values.push(x[3 + j]);
                x = model.step(&x, &tau);
            }
            let measured = add_noise(&truth, id.channel(ch).velocity_noise_std, &mut rng);
            let fit = identify_first_order(&measured.times, &measured.values, force).unwrap();
            let name = format!("{} at {f}", ch.name());
            assert_close(plant.gain(), fit.plant.gain(), 0.01, 0.0);
            assert_close(plant.pole(), fit.plant.pole(), 0.01, 0.0);
            assert_close(md[j], 1.0 / fit.plant.gain(), 0.01, 0.0);
            // Far from Table IV's effective mass: the fit saw this hull.
            let off = (1.0 / fit.plant.gain() - iv_mass[j]).abs() / iv_mass[j];
            assert!(off > 0.15, "{name}: {off}");
            // Four standard errors cover the truth.
            assert!(
                (fit.time_constant - 1.5).abs() < 4.0 * fit.time_constant_std,
                "{name}: t_c {} ± {}",
                fit.time_constant,
                fit.time_constant_std,
            );
        }
    }
    // A channel without linear damping has no first-order plant: an error naming the key.
    let e = iv.channel_plant(Channel::Sway).unwrap_err().to_string();
    assert!(e.contains("y_v = 0"), "{e}");
}

#[test]
fn every_bad_key_is_refused_naming_the_key_and_the_value() {
    let p = "[vehicle]\npreset = \"vlbv300\"\n";
    let cases: &[(String, &[&str])] = &[
        (format!("{p}m = -1.0"), &["vehicle.m = -1", "> 0"]),
        (format!("{p}m = nan"), &["vehicle.m = NaN"]),
        (format!("{p}iz = 0.0"), &["vehicle.iz = 0", "> 0"]),
        (
            format!("{p}x_udot = 25.0"),
            &["vehicle.x_udot = 25", "effective mass m − x_udot"],
        ),
        (
            format!("{p}m = 10.0\nx_udot = 10.0"),
            &["vehicle.x_udot = 10", "< m = 10", "effective mass"],
        ),
        (
            format!("{p}y_vdot = 21.0"),
            &["vehicle.y_vdot = 21", "effective mass m − y_vdot"],
        ),
        (
            format!("{p}n_rdot = 0.9"),
            &["vehicle.n_rdot = 0.9", "effective inertia iz − n_rdot"],
        ),
        (
            format!("{p}x_uu = 41.34"),
            &["vehicle.x_uu = 41.34", "oppose motion"],
        ),
        (
            format!("{p}y_vv = 0.5"),
            &["vehicle.y_vv = 0.5", "oppose motion"],
        ),
        (
            format!("{p}n_rr = 0.5"),
            &["vehicle.n_rr = 0.5", "oppose motion"],
        ),
        (
            format!("{p}x_u = 2.0"),
            &["vehicle.x_u = 2", "oppose motion"],
        ),
        (
            format!("{p}y_v = 0.001"),
            &["vehicle.y_v = 0.001", "oppose motion"],
        ),
        (format!("{p}n_r = inf"), &["vehicle.n_r = inf"]),
        (format!("{p}x_u = -1e9"), &["vehicle.x_u = -1e9", "<= 1e7"]),
        (
            format!("{p}[vehicle.model]\nx_u = 3.0"),
            &["vehicle.model.x_u = 3", "oppose motion"],
        ),
        (
            format!("{p}[vehicle.model]\nm = 5.0\nx_udot = 6.0"),
            &["vehicle.model.x_udot = 6", "effective mass"],
        ),
        (
            format!("{p}[vehicle.model]\n[vehicle.model.model]\nm = 1.0"),
            &["vehicle.model.model", "no model of its own"],
        ),
        // Without a preset every coefficient but the linear damping is required.
        (
            "[vehicle]\nm = 20.9".into(),
            &["vehicle.iz = missing", "preset = \"vlbv300\""],
        ),
        ("[vehicle]".into(), &["vehicle.m = missing"]),
        (
            HULL_20.replace("n_rr = -0.2792\n", ""),
            &["vehicle.n_rr = missing"],
        ),
        // Unknown keys, presets and types: the parser's message names the key and shows
        // the value.
        (
            format!("{p}mass = 20.9"),
            &["unknown field `mass`", "mass = 20.9"],
        ),
        (
            format!("{p}[vehicle.model]\nx_uu_typo = -1.0"),
            &["unknown field `x_uu_typo`"],
        ),
        (
            "[vehicle]\npreset = \"rov\"".into(),
            &["preset = \"rov\"", "unknown variant `rov`", "vlbv300"],
        ),
        (
            format!("{p}m = \"heavy\""),
            &["m = \"heavy\"", "invalid type"],
        ),
        ("vehicle = [1, 2]".into(), &["vehicle = [1, 2]"]),
    ];
    for file in [S5CL, S5, S1] {
        for (v, needles) in cases {
            let msg = refused(file, v);
            for n in *needles {
                assert!(msg.contains(n), "{file}: {v:?}: {n:?} not in {msg}");
            }
        }
    }
}

/// Valid but extreme hulls — feather-light, ship-heavy, stiff — load, build everything the
/// commands build, and survive simulation and a planner step without a panic (a run may
/// stop with a typed error once a state is no longer finite).
#[test]
fn extreme_valid_hulls_never_panic() {
    let p = "[vehicle]\npreset = \"vlbv300\"\n";
    let hulls = [
        format!("{p}m = 1e-300\nx_udot = 0.0\ny_vdot = 0.0"),
        format!("{p}iz = 1e-300\nn_rdot = 0.0\nn_rr = -1e7"),
        format!("{p}m = 1e7\nx_udot = -1e7\ny_vdot = -1e7\nx_u = -1e7\ny_v = -1e7"),
        format!("{p}x_uu = -1e7\ny_vv = -1e7\nn_rr = -1e7\nn_r = -1e7"),
        format!("{p}x_uu = 0.0\ny_vv = 0.0\nn_rr = 0.0"),
        format!("{p}[vehicle.model]\nm = 1e-300\nx_udot = 0.0\nx_u = -1e7"),
    ];
    for file in [S5CL, S5, S1] {
        for v in &hulls {
            let t = with_vehicle(file, v);
            bad_input_support::exercise(Path::new(file), &t, DEPTH)
                .unwrap_or_else(|e| panic!("{file}: {v:?}: {e}"));
            parse(Path::new(file), &t).unwrap_or_else(|e| panic!("{file}: {v:?}: {e}"));
        }
    }
}
