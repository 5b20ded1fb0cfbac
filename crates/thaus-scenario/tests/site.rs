//! The site of issue 17 in scenario files: `[world] walls`, `[[world.obstacles]]` and
//! `kind = "swimmer"` divers — the shipped S5-CL-swimmer file is S5-CL but for its truth
//! diver, its campaigns are reproducible whatever the thread count, the potential field
//! takes the world's structures, and every bad key is named with its value.

use std::path::{Path, PathBuf};

use thaus_scenario::{ClosedLoop, load, parse};
use thaus_sim::campaign::{CampaignSettings, Shard};
use thaus_sim::{DiverMotion, run, run_campaign};

fn data(file: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../data/scenarios")
        .join(file)
}

fn text(file: &str) -> String {
    std::fs::read_to_string(data(file)).unwrap()
}

fn closed_loop(text: &str) -> ClosedLoop {
    parse(Path::new("x.toml"), text)
        .unwrap()
        .closed_loop()
        .unwrap()
        .unwrap()
}

/// `from` (once in S5-CL) replaced by `to`, parsed: the error message.
fn err(file: &str, from: &str, to: &str) -> String {
    let t = text(file);
    assert_eq!(t.matches(from).count(), 1, "{from}");
    parse(Path::new("x.toml"), &t.replacen(from, to, 1))
        .unwrap_err()
        .to_string()
}

const SWIMMER: &str = "s5_closed_loop_swimmer.toml";
const S5CL: &str = "s5_closed_loop.toml";

#[test]
fn the_swimmer_file_is_s5_cl_but_for_its_truth_diver() {
    let table = |f: &str| -> toml::Table { toml::from_str(&text(f)).unwrap() };
    let (mut a, mut b) = (table(SWIMMER), table(S5CL));
    for t in [&mut a, &mut b] {
        t.remove("name");
        t.remove("description");
        t["world"].as_table_mut().unwrap().remove("walls");
        let d = t["divers"].as_array_mut().unwrap()[0]
            .as_table_mut()
            .unwrap();
        for k in [
            "kind",
            "process_std",
            "cruise_speed",
            "speed_std",
            "speed_time",
            "max_speed",
            "turn_rate_std",
            "turn_rate_time",
            "max_turn_rate",
            "turn_distance",
            "brake_time",
            "clearance",
        ] {
            d.remove(k);
        }
    }
    assert_eq!(a, b);
    // The swimmer's walls are the planner's.
    let s = load(data(SWIMMER)).unwrap();
    let (w, p) = (
        s.world.as_ref().unwrap().walls.unwrap(),
        s.planning.as_ref().unwrap().walls.unwrap(),
    );
    assert_eq!(
        (w.x_min, w.x_max, w.y_min, w.y_max),
        (p.x_min, p.x_max, p.y_min, p.y_max)
    );
    let cl = s.closed_loop().unwrap().unwrap();
    let DiverMotion::Swimmer(m) = &cl.world.divers[0].motion else {
        panic!("not a swimmer: {:?}", cl.world.divers[0].motion);
    };
    assert_eq!(m.params().cruise_speed, 0.25);
    assert_eq!(
        cl.world.walls.unwrap(),
        thaus_diver::Walls::new("w", -2.0, 8.0, -4.0, 4.0).unwrap()
    );
    assert!(cl.world.obstacles.is_empty());
    assert_eq!(cl.robot_radius(), 0.5);
}

#[test]
fn swimmer_campaigns_are_reproducible_and_the_diver_stays_in_the_tank() {
    let mut cl = closed_loop(&text(SWIMMER));
    let names: Vec<String> = vec!["potential_field".into(), "pclrhc".into()];
    cl.world.steps = 8;
    let settings = |threads| CampaignSettings {
        runs: 4,
        seed: 2025,
        shard: Shard::ALL,
        threads: Some(threads),
        collision_radius: cl.collision_radius(),
        goal: cl.goal,
    };
    let go = |threads| {
        run_campaign(
            &cl.world,
            &names,
            |n| cl.controller(Some(n)),
            &settings(threads),
            &|| {},
        )
        .unwrap()
        .episodes_csv()
        .unwrap()
    };
    assert_eq!(go(1), go(2));
    // The truth diver over 200 episodes of the full 15 s: inside the walls by its 0.5 m
    // clearance, never above 1 m/s.
    let cl = closed_loop(&text(SWIMMER));
    let walls = cl.world.walls.unwrap();
    let mut fastest: f64 = 0.0;
    for k in 0..200 {
        let mut w = cl.world.clone();
        w.seed = thaus_sim::episode_seed(2025, k);
        let mut c = cl.controller(Some("potential_field")).unwrap();
        let t = run(&w, c.as_mut()).unwrap();
        for d in &t.divers[0] {
            let near = walls
                .distances(&d.state.xy())
                .iter()
                .fold(f64::INFINITY, |a, x| a.min(x.0));
            assert!(near > 0.5, "episode {k}: {:?}", d.state);
            fastest = fastest.max(d.state.fixed_rows::<2>(2).norm());
        }
    }
    assert!(fastest <= 1.0, "{fastest}");
}

/// A piling on the potential field's way in S5-CL: without noise the field that does not
/// know it passes (2.12, 0.44) at t = 4 s, 0.57 m from its centre, within the 0.9 m of
/// contact.
const PILING: &str =
    "\n[[world.obstacles]]\nkind = \"circle\"\ncentre = [2.0, 1.0]\nradius = 0.4\n\n[[divers]]\n";

#[test]
fn every_controller_takes_the_worlds_structures_unless_planning_has_its_own() {
    let plain = closed_loop(&text(S5CL));
    let t = text(S5CL);
    assert_eq!(t.matches("\n[[divers]]\n").count(), 1);
    let site = closed_loop(&t.replacen("\n[[divers]]\n", PILING, 1));
    assert_eq!(site.world.obstacles.len(), 1);
    let mut w = plain.world.clone();
    w.noise = false;
    let mut ws = site.world.clone();
    ws.noise = false;
    // The potential field steers around the piling: its truth changes, and it does not
    // touch the piling.
    let a = run(
        &w,
        plain.controller(Some("potential_field")).unwrap().as_mut(),
    )
    .unwrap();
    let b = run(
        &ws,
        site.controller(Some("potential_field")).unwrap().as_mut(),
    )
    .unwrap();
    assert_ne!(a.truth_hash(), b.truth_hash());
    assert!(
        b.structure_clearance.iter().all(|c| *c > 0.0),
        "{:?}",
        b.structure_clearance
    );
    // Without the repulsion the same robot would touch it (the piling is on its way).
    let touches = a
        .robot
        .iter()
        .any(|x| ((x[0] - 2.0).hypot(x[1] - 1.0)) < 0.4 + 0.5);
    assert!(touches);
    // The planners take the world's structures: their truth changes. With
    // `obstacles = []` in [planning] (its own list: none) it is S5-CL's again.
    assert_eq!(t.matches("\n[planning]\n").count(), 1);
    let own = closed_loop(&t.replacen("\n[[divers]]\n", PILING, 1).replacen(
        "\n[planning]\n",
        "\n[planning]\nobstacles = []\n",
        1,
    ));
    for name in ["olrhc", "pclrhc"] {
        let mut w4 = w.clone();
        w4.steps = 6;
        let mut ws4 = ws.clone();
        ws4.steps = 6;
        let a = run(&w4, plain.controller(Some(name)).unwrap().as_mut()).unwrap();
        let b = run(&ws4, site.controller(Some(name)).unwrap().as_mut()).unwrap();
        let c = run(&ws4, own.controller(Some(name)).unwrap().as_mut()).unwrap();
        assert_ne!(a.truth_hash(), b.truth_hash(), "{name}");
        assert_eq!(a.truth_hash(), c.truth_hash(), "{name}");
    }
}

#[test]
fn bad_site_and_swimmer_keys_are_named_with_their_values() {
    let obstacle = |body: &str| format!("\n[[world.obstacles]]\n{body}\n\n[[divers]]\n");
    for (file, from, to, key, value) in [
        (
            S5CL,
            "\n[[divers]]\n".to_owned(),
            obstacle("kind = \"circle\"\ncentre = [2.0, 1.0]\nradius = -0.4"),
            "world.obstacles[0].radius",
            "-0.4",
        ),
        (
            S5CL,
            "\n[[divers]]\n".to_owned(),
            obstacle("kind = \"polygon\"\nvertices = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]"),
            "world.obstacles[0].vertices",
            "[[0, 0], [1, 1], [2, 2]]",
        ),
        (
            S5CL,
            "\n[[divers]]\n".to_owned(),
            obstacle(
                "kind = \"circle\"\ncentre = [2.0, 1.0]\nradius = 0.4\nvertices = [[0.0, 0.0]]",
            ),
            "world.obstacles[0].vertices",
            "",
        ),
        (
            S5CL,
            "\n[[divers]]\n".to_owned(),
            obstacle("kind = \"circle\"\ncenter = [2.0, 1.0]\nradius = 0.4"),
            "center",
            "",
        ),
        (
            SWIMMER,
            "below).\nwalls = { x_min = -2.0, x_max = 8.0,".to_owned(),
            "below).\nwalls = { x_min = -2.0, x_max = -3.0,".to_owned(),
            "world.walls.x_max",
            "-3",
        ),
        (
            SWIMMER,
            "below).\nwalls = { x_min = -2.0".to_owned(),
            "below).\nwalls = { x_min = nan".to_owned(),
            "world.walls.x_min",
            "NaN",
        ),
        (
            SWIMMER,
            "cruise_speed = 0.25".to_owned(),
            "cruise_speed = 1.5".to_owned(),
            "divers[0].cruise_speed",
            "1.5",
        ),
        (
            SWIMMER,
            "max_turn_rate = 0.5".to_owned(),
            "max_turn_rate = 0.0".to_owned(),
            "divers[0].max_turn_rate",
            "0",
        ),
        (
            SWIMMER,
            "max_speed = 1.0".to_owned(),
            "max_speed = 1e9".to_owned(),
            "divers[0].max_speed",
            "1e9",
        ),
        (
            SWIMMER,
            "speed_time = 5.0".to_owned(),
            "speed_time = -5.0".to_owned(),
            "divers[0].speed_time",
            "-5",
        ),
        (
            SWIMMER,
            "clearance = 0.5 ".to_owned(),
            "clearance = 3.0 ".to_owned(),
            "divers[0].initial",
            "[2, -1.5]",
        ),
        (
            SWIMMER,
            "initial = [2.0, -1.5, 0.25, 0.0]".to_owned(),
            "initial = [9.0, -1.5, 0.25, 0.0]".to_owned(),
            "divers[0].initial",
            "[9, -1.5]",
        ),
        (
            SWIMMER,
            "initial = [2.0, -1.5, 0.25, 0.0]".to_owned(),
            "initial = [2.0, -1.5, 1.25, 0.0]".to_owned(),
            "divers[0].initial",
            "1.25",
        ),
        (
            SWIMMER,
            "cruise_speed = 0.25".to_owned(),
            "cruise_speed = 0.25\nprocess_std = [0.1, 0.1]".to_owned(),
            "divers[0].process_std",
            "",
        ),
        (
            S5CL,
            "process_std = [0.1, 0.1]           #".to_owned(),
            "max_speed = 1.0\nprocess_std = [0.1, 0.1]           #".to_owned(),
            "divers[0].max_speed",
            "",
        ),
        (
            S5CL,
            "tau_max = [30.0, 30.0, 3.0]\n\n[[controllers]]".to_owned(),
            "tau_max = [30.0, 30.0, 3.0]\nstructure_q_star = 0.2\n\n[[controllers]]".to_owned(),
            "structure_min_distance",
            "0.5",
        ),
    ] {
        let e = err(file, &from, &to);
        assert!(
            e.contains(key) && e.contains(value) && !e.contains('\n'),
            "{file}: {to:?}: {e}"
        );
    }
}
