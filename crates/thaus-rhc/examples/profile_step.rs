//! Profiling driver: one cold S5 solve, then `N` (default 50) warm receding-horizon steps
//! from the beliefs each plan predicted for its stage 1. Run under a profiler, e.g.
//! `valgrind --tool=callgrind target/release/examples/profile_step 20 [m] [banded|condensed|riccati]`.

use nalgebra::{Matrix4, Matrix6, Vector4, Vector6};
use thaus_core::Gaussian;
use thaus_rhc::{
    ClarabelSettings, DiverBelief, Planner, PlannerSettings, Problem, Propagation, QpBackend,
    RiccatiSettings,
};

fn main() -> Result<(), thaus_rhc::RhcError> {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(50);
    let m: usize = std::env::args()
        .nth(2)
        .and_then(|a| a.parse().ok())
        .unwrap_or(20);
    let qp = match std::env::args().nth(3).as_deref() {
        Some("condensed") => QpBackend::Condensed(ClarabelSettings::default()),
        Some("riccati") => QpBackend::Riccati(RiccatiSettings::default()),
        _ => QpBackend::Banded(ClarabelSettings::default()),
    };
    let mut problem = Problem::s5(Propagation::PartiallyClosedLoop);
    problem.horizon = m;
    let settings = PlannerSettings {
        qp,
        ..PlannerSettings::default()
    };
    let mut planner = Planner::new(problem, settings)?;
    let mut robot = Gaussian {
        mean: Vector6::zeros(),
        cov: Matrix6::from_diagonal(&Vector6::new(0.01, 0.01, 0.0025, 0.0025, 0.0025, 0.0001)),
    };
    let mut diver = DiverBelief {
        belief: Gaussian {
            mean: Vector4::new(2.0, -1.5, 0.25, 0.0),
            cov: Matrix4::from_diagonal(&Vector4::new(0.01, 0.01, 0.0025, 0.0025)),
        },
        heading: 0.0,
    };
    let mut iterations = 0;
    let mut total = std::time::Duration::ZERO;
    for _ in 0..=n {
        let plan = planner.step(&robot, &[diver])?;
        iterations += plan.info.scp_iterations;
        total += plan.info.solve_time;
        robot = plan.trajectory.robot(1);
        diver.belief = plan.trajectory.diver(1, 0);
    }
    println!(
        "{} steps, {} SCP iterations, mean step {:?}",
        n + 1,
        iterations,
        total / (n as u32 + 1)
    );
    Ok(())
}
