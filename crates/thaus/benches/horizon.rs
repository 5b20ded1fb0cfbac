//! Benchmark B1 (docs/spec.md §5) in criterion: the cases of [`thaus::b1::cases`] with the
//! default solver (Riccati interior point) at every horizon, and Clarabel on the banded
//! layout at m = 20 as the baseline of the same run (`b1/pcl_warm_banded/20` against
//! `b1/pcl_warm/20`, likewise cold). Cold and warm are as [`thaus::b1`] defines them;
//! only the warm step is timed in a warm sample, after an untimed cold solve.

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use thaus::b1::{Run, cases};
use thaus::rhc::QpBackend;

fn b1(c: &mut Criterion) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../data/scenarios/s5_rendezvous.toml"
    );
    let mut group = c.benchmark_group("b1");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(3));
    let measured = cases().into_iter().filter(|c| match c.qp {
        QpBackend::Riccati(_) => true,
        QpBackend::Banded(_) => c.horizon == 20,
        QpBackend::Condensed(_) => false,
    });
    for case in measured {
        let suffix = if matches!(case.qp, QpBackend::Banded(_)) {
            "_banded"
        } else {
            ""
        };
        let name = case.mode_name();
        let m = case.horizon;
        let mut run = Run::new(path.as_ref(), &case).expect("B1 case");
        group.bench_function(BenchmarkId::new(format!("{name}_cold{suffix}"), m), |b| {
            b.iter(|| black_box(run.cold().map(|p| p.trajectory.cost())))
        });
        group.bench_function(BenchmarkId::new(format!("{name}_warm{suffix}"), m), |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    let _ = run.cold();
                    let t = std::time::Instant::now();
                    black_box(run.warm().map(|p| p.trajectory.cost())).ok();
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
