//! The cost of static structures: S5 (m = 20) solved with none, and with two circles
//! and a polygon beside the path (the site of `tests/structures.rs`), cold (from zero
//! controls at the S5 beliefs) and warm (a receding-horizon step from the beliefs the cold
//! plan predicted for stage 1, right after an untimed cold solve), OL and PCL.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use thaus_core::Gaussian;
use thaus_core::obstacle::Obstacle;
use thaus_dynamics::coupled::Input;
use thaus_rhc::{DiverBelief, Planner, Problem, Propagation, ScpSettings};

#[path = "../tests/common/mod.rs"]
mod common;

/// Two circles (one the path passes, one clear of it) and a polygon the goal is close to.
fn site() -> Vec<Obstacle> {
    vec![
        Obstacle::circle("c", [1.6, 0.4], 0.3).expect("valid"),
        Obstacle::circle("c", [3.8, 1.6], 0.3).expect("valid"),
        Obstacle::polygon("p", &[[2.4, -0.9], [3.4, -0.6], [3.2, 0.1], [2.3, -0.2]])
            .expect("valid"),
    ]
}

fn structures(c: &mut Criterion) {
    let mut group = c.benchmark_group("structures");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(3));
    let robot0: Gaussian<6> = common::s5_robot();
    let divers0: Vec<DiverBelief> = vec![common::s5_diver()];
    for (mode, name) in [
        (Propagation::PartiallyClosedLoop, "pcl"),
        (Propagation::OpenLoop, "ol"),
    ] {
        for (site_name, obstacles) in [("none", Vec::new()), ("2c1p", site())] {
            let problem = Problem::s5(mode).with_obstacles(obstacles);
            let m = problem.horizon;
            let mut planner = Planner::new(problem, ScpSettings::default()).expect("S5");
            let zeros = vec![Input::zeros(); m];
            let first = planner
                .solve_from(&robot0, &divers0, &zeros)
                .expect("solve");
            let (robot1, divers1, _) = first.trajectory.predicted_start(&divers0);
            group.bench_function(BenchmarkId::new(format!("{name}_cold"), site_name), |b| {
                b.iter(|| {
                    black_box(
                        planner
                            .solve_from(&robot0, &divers0, &zeros)
                            .map(|p| p.trajectory.cost()),
                    )
                })
            });
            group.bench_function(BenchmarkId::new(format!("{name}_warm"), site_name), |b| {
                b.iter_custom(|iters| {
                    let mut total = Duration::ZERO;
                    for _ in 0..iters {
                        let _ = planner.solve_from(&robot0, &divers0, &zeros);
                        let t = Instant::now();
                        black_box(planner.step(&robot1, &divers1).map(|p| p.trajectory.cost()))
                            .ok();
                        total += t.elapsed();
                    }
                    total
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, structures);
criterion_main!(benches);
