//! `thaus plan` with static structures (`[[planning.obstacles]]`): a planning file with a
//! circle and a polygon plans and reports each structure; a bad structure key or value
//! exits 2 with one line naming it.

mod common;

use common::{clean_failure, ok, scenario, scratch, thaus};

const CIRCLE: &str =
    "\n[[planning.obstacles]]\nkind = \"circle\"\ncentre = [1.6, 0.4]\nradius = 0.3\n";
const POLYGON: &str = "\n[[planning.obstacles]]\nkind = \"polygon\"\n\
                       vertices = [[2.4, -0.9], [3.4, -0.6], [3.2, 0.1], [2.3, -0.2]]\n";

fn s5() -> String {
    std::fs::read_to_string(scenario("s5_rendezvous.toml")).unwrap()
}

#[test]
fn a_planning_file_with_a_circle_and_a_polygon_plans() {
    let dir = scratch("plan-cli", "structures");
    let file = dir.join("s5_structures.toml");
    std::fs::write(&file, format!("{}{CIRCLE}{POLYGON}", s5())).unwrap();
    let out = thaus().arg("plan").arg(&file).output().unwrap();
    ok(&out);
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let m = j["horizon"].as_u64().unwrap() as usize;
    let obstacles = j["obstacles"].as_array().unwrap();
    assert_eq!(obstacles.len(), 2);
    assert_eq!(obstacles[0]["kind"], "circle");
    assert_eq!(obstacles[1]["kind"], "polygon");
    let feasible = j["status"] != "infeasible";
    assert!(feasible, "{}", j["status"]);
    for o in obstacles {
        let margin = o["margin"].as_array().unwrap();
        assert_eq!(margin.len(), m);
        for g in margin {
            assert!(g.as_f64().unwrap() >= -1e-6, "{o}");
        }
    }
    let p = obstacles[0]["collision_probability"].as_array().unwrap();
    assert_eq!(p.len(), m);
    assert!(p.iter().all(|p| p.as_f64().unwrap() <= 0.01 * (1.0 + 1e-6)));
    assert_eq!(obstacles[0]["kappa_values"].as_array().unwrap().len(), m);
    let faces = obstacles[1]["face"].as_array().unwrap();
    assert!(faces.len() == m && faces.iter().all(|k| k.as_u64().unwrap() < 4));

    // Without structures the list is empty.
    let out = thaus()
        .arg("plan")
        .arg(scenario("s5_rendezvous.toml"))
        .output()
        .unwrap();
    ok(&out);
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["obstacles"], serde_json::json!([]));
}

#[test]
fn a_bad_structure_exits_2_naming_the_key() {
    let dir = scratch("plan-cli", "bad-structure");
    let cases = [
        (CIRCLE.replace("centre", "center"), vec!["center"]),
        (
            CIRCLE.replace("radius = 0.3", "radius = -1.0"),
            vec!["planning.obstacles[0].radius", "-1"],
        ),
        (
            POLYGON.replace("[3.2, 0.1]", "[2.5, -0.6]"),
            vec!["planning.obstacles[0].vertices", "convex"],
        ),
        (
            format!(
                "{CIRCLE}{}",
                POLYGON.replace("kind = \"polygon\"", "kind = \"polygon\"\nradius = 1.0")
            ),
            vec!["planning.obstacles[1].radius"],
        ),
    ];
    let mut problems = Vec::new();
    for (i, (entry, needles)) in cases.iter().enumerate() {
        let file = dir.join(format!("case{i}.toml"));
        std::fs::write(&file, format!("{}{entry}", s5())).unwrap();
        let name = file.display().to_string();
        for cmd in [vec!["plan"], vec!["scenario", "check"]] {
            let out = thaus().args(&cmd).arg(&file).output().unwrap();
            let mut n = needles.clone();
            n.push(&name);
            for p in clean_failure(&out, &n) {
                problems.push(format!("case {i} {cmd:?}: {p}"));
            }
        }
    }
    assert!(problems.is_empty(), "{problems:#?}");
}
