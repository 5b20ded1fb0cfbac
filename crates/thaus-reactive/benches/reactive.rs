//! One command evaluation of the reactive planner, with one and with three divers.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use thaus_reactive::{DiverState, Inputs, ReactiveController, ReactiveSettings, RobotState};

fn bench(c: &mut Criterion) {
    // The S3 start (robot at (0.3, 2.5) beside a static diver) plus two divers that
    // repel: the robot sits within Q* of the second one, so every branch is exercised.
    let robot = RobotState {
        x: 0.3,
        y: 2.5,
        psi: 0.1,
        u: 0.2,
        v: -0.1,
        r: 0.05,
    };
    let divers = [
        DiverState {
            x: 0.0,
            y: 0.0,
            vx: 0.25,
            vy: 0.0,
            heading: 0.0,
        },
        DiverState::at_rest(0.9, 2.2, 1.0),
        DiverState::at_rest(-1.5, 3.0, -2.0),
    ];
    let mut group = c.benchmark_group("reactive_command");
    for n in [1usize, 3] {
        let mut ctl = ReactiveController::new(ReactiveSettings::default()).unwrap();
        let ds = &divers[..n];
        group.bench_function(format!("{n}_diver{}", if n == 1 { "" } else { "s" }), |b| {
            b.iter(|| {
                let inputs = Inputs {
                    robot: black_box(robot),
                    divers: black_box(ds),
                    reference: 0,
                };
                black_box(ctl.command(&inputs, black_box(0.25)).unwrap())
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
