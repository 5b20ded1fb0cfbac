//! Campaigns of S5-CL-like episodes built in code: the receding-horizon controller in
//! the loop, determinism across thread counts, shard unions, and the summary.

use nalgebra::{Matrix2, Matrix3, Matrix6, Vector4};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use thaus_core::params;
use thaus_diver::{ConstantVelocity, Diver};
use thaus_dynamics::CoupledModel;
use thaus_dynamics::coupled::State;
use thaus_estimation::{FilterSettings, RobotModel};
use thaus_rhc::{Problem, Propagation, ScpSettings};

use thaus_sim::campaign::{EPISODES_CSV_HEADER, RunControl, episode_count, run_campaign_with};
use thaus_sim::*;

/// `episodes.csv` of `c` as text.
fn csv_text(c: &Campaign) -> String {
    String::from_utf8(c.episodes_csv().unwrap()).unwrap()
}

fn diag<const N: usize>(std: [f64; N]) -> nalgebra::SMatrix<f64, N, N> {
    nalgebra::SMatrix::from_diagonal(&nalgebra::SVector::from(std.map(|s| s * s)))
}

/// S5-CL (docs/spec.md §5) with `steps` steps: W, V, W_D, V_D of docs/spec.md §3.
fn world(steps: usize) -> WorldConfig {
    let model = CoupledModel::reference();
    WorldConfig {
        dt: 0.25,
        steps,
        plant: Plant::Coupled(model),
        noise: true,
        process_noise: GaussianNoise::from_std("w", params::ROBOT_W_STD).unwrap(),
        initial_robot: State::zeros(),
        robot_sensor: Sensor::every_step(
            GaussianNoise::from_std("v", params::ROBOT_V_STD).unwrap(),
        ),
        divers: vec![DiverConfig {
            motion: DiverMotion::Model(Diver::ConstantVelocity(
                ConstantVelocity::reference(0.25).unwrap(),
            )),
            initial: Vector4::new(2.0, -1.5, 0.25, 0.0),
            heading: 0.0,
            sensor: Sensor::every_step(
                GaussianNoise::from_std("v_d", params::DIVER_V_STD).unwrap(),
            ),
        }],
        seed: 0,
        current: None,
        walls: None,
        obstacles: Vec::new(),
        robot_radius: 0.5,
    }
}

fn tracker() -> BeliefTracker {
    let model = CoupledModel::reference();
    let w: Matrix6<f64> = diag(params::ROBOT_W_STD);
    let v: Matrix3<f64> = diag(params::ROBOT_V_STD);
    let config = EstimatorConfig {
        robot: RobotModel::new(model.with_process_noise(w).unwrap(), v).unwrap(),
        diver: ConstantVelocity::from_step_covariances(
            0.25,
            diag::<2>(params::DIVER_W_STD),
            diag::<2>(params::DIVER_V_STD) as Matrix2<f64>,
        )
        .unwrap(),
        filter: FilterSettings {
            gate_probability: Some(0.9999),
        },
        robot_velocity_std: [0.05, 0.05, 0.01],
        diver_velocity_std: 0.3,
        heading_speed_threshold: 0.1,
    };
    BeliefTracker::new(config, &[0.0]).unwrap()
}

fn factory(name: &str) -> Result<Box<dyn Controller>, SimError> {
    Ok(match name {
        "pcl" => Box::new(RhcController::new(
            name,
            Problem::s5(Propagation::PartiallyClosedLoop),
            ScpSettings::default(),
            tracker(),
        )?),
        "pf" => Box::new(PotentialFieldController::new(
            name,
            reactive::ReactiveSettings {
                goal_port_offset: -2.0,
                ..Default::default()
            },
            0,
            tracker(),
        )?),
        other => {
            return Err(thaus_core::InputError::Invalid {
                field: "controller".into(),
                value: other.into(),
                reason: "unknown".into(),
            }
            .into());
        }
    })
}

fn settings(runs: u64, threads: usize, shard: Shard) -> CampaignSettings {
    CampaignSettings {
        runs,
        seed: 42,
        shard,
        threads: Some(threads),
        collision_radius: params::ROBOT_RADIUS + params::DIVER_RADIUS,
        goal: GoalGeometry {
            port_offset: -2.0,
            lookahead: 1.0,
            reference: 0,
        },
    }
}

fn names(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

#[test]
fn rhc_controller_logs_a_planner_record_every_step() {
    let w = world(6);
    let mut c = factory("pcl").unwrap();
    let t = run(&w, c.as_mut()).unwrap();
    assert_eq!(t.planner.len(), 7);
    for (k, (rec, status)) in t.planner.iter().zip(&t.status).enumerate() {
        let rec = rec.unwrap_or_else(|| panic!("no record at row {k}"));
        // A fallback is flagged in both places, and only then.
        assert_eq!(
            rec.fallback.is_some(),
            *status == ControlStatus::Fallback,
            "{k}: {rec:?}"
        );
        assert_eq!(
            rec.fallback.is_some(),
            matches!(rec.outcome, PlanOutcome::Infeasible | PlanOutcome::Failed),
            "{k}: {rec:?}"
        );
        if rec.outcome != PlanOutcome::Failed {
            assert!(
                rec.iterations >= 1 && rec.solve_time.as_nanos() > 0,
                "{rec:?}"
            );
        }
    }
    // The beliefs are logged with the truth: one diver, every row.
    assert_eq!(t.diver_beliefs.len(), 1);
    assert!(t.diver_beliefs[0].iter().all(Option::is_some));
    assert!(t.robot_beliefs.iter().all(Option::is_some));
    // The first applied command is the first control of the first plan (not saturated:
    // the plan is within the input limits).
    assert!(t.commands[0].norm() > 0.0);
}

#[test]
fn campaign_is_bit_identical_for_one_and_two_threads() {
    let w = world(8);
    let ctl = names(&["pf", "pcl"]);
    let a = run_campaign(&w, &ctl, factory, &settings(3, 1, Shard::ALL), &|| {}).unwrap();
    let b = run_campaign(&w, &ctl, factory, &settings(3, 2, Shard::ALL), &|| {}).unwrap();
    assert_eq!(csv_text(&a), csv_text(&b));
    let csv = csv_text(&a);
    assert_eq!(csv.lines().next(), Some(EPISODES_CSV_HEADER));
    assert_eq!(csv.lines().count(), 1 + 3 * 2);
    let fields = EPISODES_CSV_HEADER.split(',').count();
    assert!(csv.lines().all(|l| l.split(',').count() == fields), "{csv}");
    // Every job ran; the episodes are in order and carry their derived seeds.
    for (j, e) in a.episodes.iter().enumerate() {
        assert_eq!(e.episode, j as u64 / 2);
        assert_eq!(e.controller, j % 2);
        assert_eq!(e.seed, episode_seed(42, e.episode));
        let o = e.metrics.as_ref().map(|m| m.outcomes).unwrap();
        // The planner's effort is counted for the receding-horizon controller only:
        // at least one SCP iteration, and one interior-point iteration, per planned step.
        let planned = o.converged + o.budget + o.infeasible + o.failed;
        if e.controller == 1 {
            assert!(planned > 0 && o.scp_iterations >= planned, "{o:?}");
            assert!(o.qp_iterations >= o.scp_iterations, "{o:?}");
        } else {
            assert_eq!((planned, o.scp_iterations, o.qp_iterations), (0, 0, 0));
        }
    }
    // Different seeds give different episodes.
    let m = |k: usize| a.episodes[k].metrics.as_ref().unwrap().min_separation;
    assert_ne!(m(0), m(2));
}

#[test]
fn union_of_shards_is_the_unsharded_campaign() {
    let w = world(4);
    let ctl = names(&["pf"]);
    let runs = 7;
    let whole = run_campaign(&w, &ctl, factory, &settings(runs, 2, Shard::ALL), &|| {}).unwrap();
    let mut rows: Vec<(u64, String)> = Vec::new();
    for index in 0..3 {
        let shard = Shard { index, count: 3 };
        let part = run_campaign(&w, &ctl, factory, &settings(runs, 1, shard), &|| {}).unwrap();
        assert_eq!(part.episodes.len() as u64, episode_count(runs, shard));
        assert!(part.episodes.iter().all(|e| e.episode % 3 == index));
        for line in csv_text(&part).lines().skip(1) {
            let k: u64 = line.split(',').next().unwrap().parse().unwrap();
            rows.push((k, line.to_owned()));
        }
    }
    rows.sort_by_key(|r| r.0);
    let merged: Vec<String> = rows.into_iter().map(|r| r.1).collect();
    let expected: Vec<String> = csv_text(&whole)
        .lines()
        .skip(1)
        .map(str::to_owned)
        .collect();
    assert_eq!(merged, expected);
}

#[test]
fn summary_is_consistent_with_the_episodes() {
    let w = world(8);
    let ctl = names(&["pf", "pcl"]);
    let c = run_campaign(&w, &ctl, factory, &settings(4, 2, Shard::ALL), &|| {}).unwrap();
    let s = summarize_campaign(&c);
    assert_eq!(s.len(), 2);
    for (i, x) in s.iter().enumerate() {
        let mine: Vec<&EpisodeMetrics> = c
            .episodes
            .iter()
            .filter(|e| e.controller == i)
            .map(|e| e.metrics.as_ref().unwrap())
            .collect();
        assert_eq!(x.episodes, 4);
        assert_eq!(x.steps, 4 * 8);
        let coll: usize = mine.iter().map(|m| m.collision_steps).sum();
        assert_eq!(x.collision_steps, coll as u64);
        assert!((0.0..=1.0).contains(&x.collision_step_rate));
        for (lo, hi) in [x.collision_step_rate_wilson, x.collision_step_rate_cluster] {
            assert!(
                lo <= x.collision_step_rate && x.collision_step_rate <= hi,
                "{x:?}"
            );
        }
        let with = mine.iter().filter(|m| m.collision_steps > 0).count() as u64;
        assert_eq!(x.episodes_with_collision, with);
        let [p1, p5, p50] = x.min_separation_percentiles;
        let lowest = mine
            .iter()
            .map(|m| m.min_separation)
            .fold(f64::INFINITY, f64::min);
        assert!(lowest <= p1 && p1 <= p5 && p5 <= p50, "{x:?}");
        assert!(x.tracking_median <= x.tracking_p95);
        let o = &x.outcomes;
        if x.name == "pcl" {
            // Rows 0..=8 of every episode were planned.
            assert_eq!(o.converged + o.budget + o.infeasible + o.failed, 4 * 9);
            assert_eq!(o.fallback, o.infeasible + o.failed);
            let [med, p99, max] = x.solve_time_us.unwrap();
            assert!(0.0 < med && med <= p99 && p99 <= max);
        } else {
            assert_eq!(o.converged + o.budget + o.infeasible + o.failed, 0);
            assert!(x.solve_time_us.is_none());
        }
    }
}

#[test]
fn bad_settings_and_unknown_controllers_are_refused_before_running() {
    let w = world(2);
    let ran = std::sync::atomic::AtomicUsize::new(0);
    let count = || {
        ran.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    };
    let e = run_campaign(
        &w,
        &names(&["pf"]),
        factory,
        &settings(0, 1, Shard::ALL),
        &count,
    );
    assert!(e.unwrap_err().to_string().contains("--runs"));
    let bad_shard = Shard { index: 2, count: 2 };
    let e = run_campaign(
        &w,
        &names(&["pf"]),
        factory,
        &settings(3, 1, bad_shard),
        &count,
    );
    assert!(e.unwrap_err().to_string().contains("--shard"));
    let e = run_campaign(
        &w,
        &names(&["pf", "nope"]),
        factory,
        &settings(3, 1, Shard::ALL),
        &count,
    );
    assert!(e.unwrap_err().to_string().contains("nope"));
    let e = run_campaign(
        &w,
        &names(&["pf"]),
        factory,
        &settings(3, 0, Shard::ALL),
        &count,
    );
    assert!(e.unwrap_err().to_string().contains("--threads"));
    assert_eq!(ran.load(std::sync::atomic::Ordering::Relaxed), 0);
}

#[test]
fn a_stopped_campaign_resumed_from_its_finished_jobs_is_the_whole_campaign() {
    let w = world(4);
    let ctl = names(&["pf", "pcl"]);
    let runs = 5;
    let s = settings(runs, 1, Shard::ALL);
    let whole = run_campaign(&w, &ctl, factory, &s, &|| {}).unwrap();
    assert!(whole.is_complete());
    // Stop after three jobs: the journal holds exactly the jobs that were handed over.
    let stop = AtomicBool::new(false);
    let seen = AtomicUsize::new(0);
    let journal = Mutex::new(Vec::new());
    let on_result = |e: &EpisodeResult| {
        journal.lock().unwrap().push(e.clone());
        if seen.fetch_add(1, Ordering::SeqCst) + 1 == 3 {
            stop.store(true, Ordering::SeqCst);
        }
    };
    let part = run_campaign_with(
        &w,
        &ctl,
        factory,
        &s,
        RunControl {
            done: Vec::new(),
            on_result: &on_result,
            stop: &stop,
        },
    )
    .unwrap();
    assert!(!part.is_complete());
    assert_eq!(part.episodes.len(), 3);
    let done = journal.into_inner().unwrap();
    assert_eq!(done, part.episodes);
    // Resumed: only the other jobs run, and the result is the uninterrupted campaign.
    let ran = AtomicUsize::new(0);
    let never = AtomicBool::new(false);
    let resumed = run_campaign_with(
        &w,
        &ctl,
        factory,
        &s,
        RunControl {
            done,
            on_result: &|_| {
                ran.fetch_add(1, Ordering::SeqCst);
            },
            stop: &never,
        },
    )
    .unwrap();
    assert_eq!(ran.load(Ordering::SeqCst), 2 * runs as usize - 3);
    assert!(resumed.is_complete());
    assert_eq!(csv_text(&resumed), csv_text(&whole));
    // Every statistic but the machine-dependent solve times.
    let stats = |c: &Campaign| {
        let mut s = summarize_campaign(c);
        s.iter_mut().for_each(|c| c.solve_time_us = None);
        s
    };
    assert_eq!(stats(&resumed), stats(&whole));
    // A job of another shard is refused.
    let mut foreign = whole.episodes[..1].to_vec();
    foreign[0].episode = 1;
    let e = run_campaign_with(
        &w,
        &ctl,
        factory,
        &settings(runs, 1, Shard { index: 0, count: 2 }),
        RunControl {
            done: foreign,
            on_result: &|_| {},
            stop: &never,
        },
    );
    assert!(e.unwrap_err().to_string().contains("journal"));
}
