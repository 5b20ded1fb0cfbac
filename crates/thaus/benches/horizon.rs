//! Benchmark B1 (spec §5) in criterion: S5 receding-horizon solves across horizons, cold
//! (zero initial plan) and warm (a receding-horizon step right after a cold solve, at
//! the beliefs it predicted for stage 1, so the planner starts from its plan shifted).
//! Inputs come from `data/scenarios/s5_rendezvous.toml`, the file the tests and `cargo
//! xtask bench` read. The default solver (Riccati interior point) at every horizon, and
//! Clarabel on the banded layout at m = 20 as the baseline of the same run
//! (`b1/pcl_warm_banded/20` against `b1/pcl_warm/20`, likewise cold).

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use thaus::rhc::{ClarabelSettings, Mode, Planner, PlannerSettings, QpBackend};

fn b1(c: &mut Criterion) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../data/scenarios/s5_rendezvous.toml"
    );
    let scenario = thaus::scenario::load(path).expect("S5 loads");
    let spec = scenario.planning.as_ref().expect("S5 has [planning]");
    let (robot0, divers0) = spec.beliefs("planning").expect("S5 beliefs");
    let settings = PlannerSettings::from(spec.settings("planning").expect("S5 settings"));
    let mut group = c.benchmark_group("b1");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(3));
    let banded = PlannerSettings {
        qp: QpBackend::Banded(ClarabelSettings::default()),
        ..settings
    };
    let cases = [
        ("pcl", Mode::PartiallyClosedLoop, 10, settings),
        ("pcl", Mode::PartiallyClosedLoop, 20, settings),
        ("pcl", Mode::PartiallyClosedLoop, 40, settings),
        ("pcl", Mode::PartiallyClosedLoop, 80, settings),
        ("pcl", Mode::PartiallyClosedLoop, 160, settings),
        ("ol", Mode::OpenLoop, 10, settings),
        ("ol", Mode::OpenLoop, 20, settings),
        ("pcl", Mode::PartiallyClosedLoop, 20, banded),
    ];
    for (name, mode, m, settings) in cases {
        let mut problem = spec.problem("planning").expect("S5 problem");
        problem.mode = mode;
        problem.horizon = m;
        let suffix = if matches!(settings.qp, QpBackend::Banded(_)) {
            "_banded"
        } else {
            ""
        };
        let mut planner = Planner::new(problem, settings).expect("planner");
        let zeros = vec![Vector3::zeros(); m];
        let first = planner
            .solve_from(&robot0, &divers0, &zeros)
            .expect("cold solve")
            .clone();
        let (robot1, divers1, _) = first.predicted_start(&divers0);
        group.bench_function(BenchmarkId::new(format!("{name}_cold{suffix}"), m), |b| {
            b.iter(|| {
                black_box(
                    planner
                        .solve_from(&robot0, &divers0, &zeros)
                        .map(|p| p.cost),
                )
            })
        });
        // Warm: each timed receding-horizon step follows an untimed cold solve, so it
        // starts from that plan shifted, as in a closed loop.
        group.bench_function(BenchmarkId::new(format!("{name}_warm{suffix}"), m), |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    let _ = planner.solve_from(&robot0, &divers0, &zeros);
                    let t = std::time::Instant::now();
                    black_box(planner.step(&robot1, &divers1).map(|p| p.cost)).ok();
                    total += t.elapsed();
                }
                total
            })
        });
    }
    group.finish();
}

criterion_group!(benches, b1);
criterion_main!(benches);
