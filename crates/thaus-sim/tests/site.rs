//! The site of issue 17 in the closed loop: static structures counted as collisions when
//! the robot's disc touches them, the potential field steering around them, and swimmer
//! divers that stay inside the walls and clear of the structures, reproducibly.

use nalgebra::{Vector2, Vector4};
use thaus_core::obstacle::Obstacle;
use thaus_diver::{Swimmer, SwimmerParams, Walls};
use thaus_dynamics::coupled::Input;
use thaus_sim::campaign::episode_metrics;
use thaus_sim::*;

mod common;

/// A still diver at (8, 0) heading north; the robot at rest at (0, −1), heading north:
/// the potential field's goal, 1 m to the diver's port side, is (8, −1), straight ahead.
fn world(noise: bool, steps: usize, obstacles: Vec<Obstacle>) -> WorldConfig {
    common::world(
        noise,
        steps,
        (0.0, -1.0),
        Vector4::new(8.0, 0.0, 0.0, 0.0),
        obstacles,
    )
}

use common::tracker;

fn goal() -> GoalGeometry {
    GoalGeometry {
        port_offset: 1.0,
        lookahead: 1.0,
        reference: 0,
    }
}

/// Pushes full surge ahead, whatever it sees.
struct FullAhead;

impl Controller for FullAhead {
    fn name(&self) -> &str {
        "full_ahead"
    }
    fn reset(&mut self) {}
    fn control(&mut self, _: &Observation<'_>) -> Result<ControlOutput, SimError> {
        Ok(ControlOutput {
            tau: Input::new(30.0, 0.0, 0.0),
            status: ControlStatus::Nominal,
        })
    }
}

// The path of the potential field toward (8, −1) that knows no structure dips to
// y = −1.70 at x = 4 and −1.74 at x = 4.5 (it turns to the 45° goal heading on the way).

/// A piling 0.09 m off that path.
fn piling() -> Obstacle {
    Obstacle::circle("piling", [4.4, -1.65], 0.5).unwrap()
}

/// A pier whose corner is 0.3 m off that path, inside the robot's 0.5 m radius.
fn pier() -> Obstacle {
    Obstacle::polygon("pier", &[[4.0, -1.4], [5.2, -1.4], [5.2, 0.0], [4.0, 0.0]]).unwrap()
}

#[test]
fn a_robot_driven_into_a_piling_registers_a_structure_collision() {
    // Full ahead from (0, −1) along +x: through a piling at (4, −0.9).
    let w = world(
        false,
        60,
        vec![Obstacle::circle("piling", [4.0, -0.9], 0.5).unwrap()],
    );
    let traj = run(&w, &mut FullAhead).unwrap();
    assert_eq!(traj.structure_clearance.len(), 61);
    let m = episode_metrics(&traj, &goal(), 1.0).unwrap();
    // Exactly the rows whose centre is within robot radius + piling radius of the centre.
    let touching = traj.robot[1..]
        .iter()
        .filter(|x| (Vector2::new(x[0], x[1]) - Vector2::new(4.0, -0.9)).norm() < 1.0)
        .count();
    assert!(touching > 0);
    assert_eq!(m.structure_collision_steps, touching);
    // The diver (at (8, 0)) is not hit in these 15 s, and a diver collision is no
    // structure collision.
    assert_eq!(m.collision_steps, 0, "{m:?}");
    // Without the piling the same run counts none, and logs no clearance.
    let open = run(&world(false, 60, Vec::new()), &mut FullAhead).unwrap();
    assert!(open.structure_clearance.is_empty());
    assert_eq!(
        episode_metrics(&open, &goal(), 1.0)
            .unwrap()
            .structure_collision_steps,
        0
    );
    // The truth is the same with and without the structure: it only counts.
    assert_eq!(traj.truth_hash(), open.truth_hash());
}

fn field_with(structure: &Obstacle, w: &WorldConfig) -> PotentialFieldController {
    PotentialFieldController::new(
        "pf",
        thaus_reactive::ReactiveSettings::default(),
        0,
        tracker(w),
    )
    .unwrap()
    .with_structures(vec![structure.clone()])
}

fn closest(traj: &Trajectory) -> f64 {
    traj.structure_clearance
        .iter()
        .fold(f64::INFINITY, |a, c| a.min(*c))
}

#[test]
fn the_potential_field_steers_around_a_circle_and_a_polygon_to_its_goal() {
    // With noise, 40 s.
    for structure in [piling(), pier()] {
        let w = world(true, 160, vec![structure.clone()]);
        let traj = run(&w, &mut field_with(&structure, &w)).unwrap();
        let m = episode_metrics(&traj, &goal(), 1.0).unwrap();
        assert_eq!(m.structure_collision_steps, 0, "{structure:?}");
        assert!(closest(&traj) > 0.05, "{structure:?}: {}", closest(&traj));
        let end = traj.robot.last().unwrap();
        let err = (Vector2::new(end[0], end[1]) - Vector2::new(8.0, -1.0)).norm();
        assert!(
            err < 0.2,
            "{structure:?}: ends {err} m off the goal at {end}"
        );
        // It had to go around: the field that is not told of the structure runs into it.
        let mut blind = PotentialFieldController::new(
            "pf",
            thaus_reactive::ReactiveSettings::default(),
            0,
            tracker(&w),
        )
        .unwrap();
        let traj = run(&w, &mut blind).unwrap();
        let m = episode_metrics(&traj, &goal(), 1.0).unwrap();
        assert!(m.structure_collision_steps > 0, "{structure:?}");
    }
}

#[test]
fn square_on_to_a_face_with_the_goal_behind_the_field_stops_short_of_it() {
    // A face square to the line from the robot to its goal, across it: the repulsion
    // and the attraction are both along that line, and the field has a local minimum in
    // front of the face — it cannot go around (the planners' structure constraints are
    // for that), but it must not touch the face it comes in at fast.
    let face = Obstacle::polygon(
        "face",
        &[[3.5, -1.4], [4.6, -1.4], [4.6, -0.45], [3.5, -0.45]],
    )
    .unwrap();
    let w = world(true, 160, vec![face.clone()]);
    let traj = run(&w, &mut field_with(&face, &w)).unwrap();
    assert!(closest(&traj) > 0.03, "{}", closest(&traj));
    let top = traj
        .robot
        .iter()
        .map(|x| x[3].hypot(x[4]))
        .fold(0.0, f64::max);
    assert!(top > 0.8, "{top}");
    let end = traj.robot.last().unwrap();
    assert!(end[0] < 3.5, "{end}");
}

/// The world with a swimmer for its diver, in a 10 m × 8 m tank with the piling and the
/// pier, the robot holding station on it with the potential field.
fn swimmer_world(seed: u64) -> WorldConfig {
    let mut w = world(true, 400, vec![piling(), pier()]);
    w.walls = Some(Walls::new("walls", -2.0, 8.0, -4.0, 4.0).unwrap());
    w.divers[0].motion = DiverMotion::Swimmer(
        Swimmer::new(
            0.25,
            &SwimmerParams {
                cruise_speed: 0.6,
                ..Default::default()
            },
        )
        .unwrap(),
    );
    w.divers[0].initial = Vector4::new(2.0, 2.0, 0.4, 0.3);
    w.seed = seed;
    w
}

#[test]
fn swimmer_divers_stay_in_the_tank_clear_of_the_structures_reproducibly() {
    let mut closest_wall = f64::INFINITY;
    for seed in 0..40 {
        let w = swimmer_world(seed);
        let mut pf = field_with(&piling(), &w);
        let traj = run(&w, &mut pf).unwrap();
        let walls = w.walls.unwrap();
        for d in &traj.divers[0] {
            let p = d.state.xy();
            let wall = walls
                .distances(&p)
                .iter()
                .fold(f64::INFINITY, |a, x| a.min(x.0));
            assert!(wall > 0.5, "seed {seed}: {p} is {wall} m from a wall");
            closest_wall = closest_wall.min(wall);
            for o in &w.obstacles {
                assert!(o.signed_distance(&p) > 0.5, "seed {seed}: {p} by {o:?}");
            }
            assert!(d.state.fixed_rows::<2>(2).norm() <= 1.0 + 1e-12);
        }
        // Reproducible, bit for bit; the seed matters.
        if seed < 3 {
            let again = run(&w, &mut field_with(&piling(), &w)).unwrap();
            assert_eq!(traj.truth_hash(), again.truth_hash());
            assert_ne!(
                traj.truth_hash(),
                run(&swimmer_world(seed + 100), &mut field_with(&piling(), &w))
                    .unwrap()
                    .truth_hash()
            );
        }
    }
    // In 100 s at 0.6 m/s the divers met the walls (turning within 2 m of their bodies).
    assert!(closest_wall < 0.5 + 1.0, "{closest_wall}");
    // A swimmer that would start inside a structure's clearance is refused, naming it.
    let mut w = swimmer_world(1);
    w.divers[0].initial = Vector4::new(4.4, -1.0, 0.0, 0.0);
    let e = w.validate().unwrap_err().to_string();
    assert!(e.contains("divers[0].initial"), "{e}");
    w.divers[0].initial = Vector4::new(2.0, 2.0, 1.5, 0.0);
    let e = w.validate().unwrap_err().to_string();
    assert!(
        e.contains("divers[0].initial") && e.contains("max_speed"),
        "{e}"
    );
}

/// A robot that drifts with full surge, with a little sway from the noise: some episodes
/// graze the piling, some run into it, some miss it.
fn drifting_world() -> WorldConfig {
    let mut w = world(
        true,
        30,
        vec![Obstacle::circle("piling", [4.0, -0.2], 0.3).unwrap()],
    );
    w.process_noise = GaussianNoise::from_std("w", [0.05, 0.05, 0.01, 0.05, 0.05, 0.01]).unwrap();
    w
}

#[test]
fn campaigns_count_structure_collisions_apart_and_pool_them_exactly() {
    use thaus_sim::campaign::{Shard, summarize_campaign};
    use thaus_sim::merge::{CampaignId, ShardRecords, merge_shards};
    let w = drifting_world();
    let settings = |threads, shard| CampaignSettings {
        runs: 30,
        seed: 5,
        shard,
        threads: Some(threads),
        collision_radius: 1.0,
        goal: goal(),
    };
    let factory = |_: &str| -> Result<Box<dyn Controller>, SimError> { Ok(Box::new(FullAhead)) };
    let names = vec!["full_ahead".to_owned()];
    let whole = run_campaign(&w, &names, factory, &settings(2, Shard::ALL), &|| {}).unwrap();
    let one = run_campaign(&w, &names, factory, &settings(1, Shard::ALL), &|| {}).unwrap();
    assert_eq!(whole.episodes_csv().unwrap(), one.episodes_csv().unwrap());
    let s = &summarize_campaign(&whole)[0];
    let per: Vec<usize> = whole
        .episodes
        .iter()
        .map(|e| e.metrics.as_ref().unwrap().structure_collision_steps)
        .collect();
    let hits = per.iter().filter(|c| **c > 0).count() as u64;
    // Some but not all episodes hit it: both the counts and the intervals are tested.
    assert!(hits > 0 && hits < 30, "{per:?}");
    assert_eq!(
        s.structure_collision_steps,
        per.iter().sum::<usize>() as u64
    );
    assert_eq!(s.episodes_with_structure_collision, hits);
    assert_eq!(
        s.structure_collision_step_rate,
        s.structure_collision_steps as f64 / s.steps as f64
    );
    let (lo, hi) = s.structure_collision_step_rate_wilson;
    assert!(lo < s.structure_collision_step_rate && s.structure_collision_step_rate < hi);
    let (lo, hi) = s.structure_collision_step_rate_cluster;
    assert!(lo < s.structure_collision_step_rate && s.structure_collision_step_rate < hi);
    let (lo, hi) = s.episodes_with_structure_collision_ci;
    assert!(lo < hits as f64 / 30.0 && hits as f64 / 30.0 < hi);
    // The diver, at (8, 0), is not reached in 7.5 s: the two counts are apart.
    assert_eq!(s.collision_steps, 0);
    // The structure column of episodes.csv.
    let csv = String::from_utf8(whole.episodes_csv().unwrap()).unwrap();
    let col = csv
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == "structure_collision_steps")
        .unwrap();
    let from_csv: Vec<usize> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
        .collect();
    assert_eq!(from_csv, per);
    // Three shards pooled are the whole campaign, every statistic (no planner: no solve
    // times either).
    let id = |shard| CampaignId {
        scenario_sha256: "0".repeat(64),
        scenario: "site".into(),
        file: "site.toml".into(),
        runs: 30,
        seed: 5,
        shard,
        controllers: names.clone(),
        steps_per_episode: 30,
        dt: 0.25,
        collision_radius: 1.0,
    };
    let parts = (0..3)
        .map(|index| {
            let shard = Shard { index, count: 3 };
            let c = run_campaign(&w, &names, factory, &settings(1, shard), &|| {}).unwrap();
            ShardRecords {
                label: format!("shard {index}"),
                id: id(shard),
                episodes: c.episodes,
            }
        })
        .collect();
    let (_, merged) = merge_shards(parts).unwrap();
    assert_eq!(
        merged.episodes_csv().unwrap(),
        whole.episodes_csv().unwrap()
    );
    assert_eq!(summarize_campaign(&merged), summarize_campaign(&whole));
}
