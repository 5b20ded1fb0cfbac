//! Benchmark B1 (`docs/spec.md §5 B1`): receding-horizon solves of S5 across horizons,
//! defined once for `cargo xtask bench` (the table and `target/bench/horizon.json`) and
//! for the criterion bench `crates/thaus/benches/horizon.rs`.
//!
//! Each [`Case`] is a mode, a horizon m and a QP solver, on the `[planning]` problem and
//! beliefs of `data/scenarios/s5_rendezvous.toml` (the diver keeps swimming, the walls
//! are S5's). It is measured two ways:
//!
//! * **cold**: a solve from zero controls at the S5 beliefs ([`Run::cold`]);
//! * **warm**: a receding-horizon [`Planner::step`] from the beliefs the cold plan
//!   predicted for stage 1, right after a cold solve ([`Run::warm`]): the planner starts
//!   from that plan shifted by one stage, with its trust radius, as in a closed loop.

use std::path::Path;

use thaus_core::Gaussian;
use thaus_dynamics::coupled::Input;
use thaus_rhc::{
    ClarabelSettings, DiverBelief, Plan, Planner, PlannerSettings, Propagation, QpBackend,
    RhcError, RiccatiSettings,
};

/// One case of B1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Case {
    /// OL or PCL.
    pub mode: Propagation,
    /// The horizon m.
    pub horizon: usize,
    /// The QP solver, with its default settings.
    pub qp: QpBackend,
}

impl Case {
    /// `pcl` or `ol`.
    pub fn mode_name(&self) -> &'static str {
        match self.mode {
            Propagation::OpenLoop => "ol",
            Propagation::PartiallyClosedLoop => "pcl",
        }
    }

    /// `riccati`, `banded` or `condensed`.
    pub fn solver_name(&self) -> &'static str {
        self.qp.name()
    }
}

/// The cases, in the order of the table: B1 proper (PCL for m ∈ {10, 20, 40, 80, 160}
/// and OL for m ∈ {10, 20}, with the default solver), then the two Clarabel layouts on
/// the horizons where they compete, for the comparison of the solvers.
pub fn cases() -> [Case; 13] {
    use Propagation::{OpenLoop as Ol, PartiallyClosedLoop as Pcl};
    let riccati = QpBackend::Riccati(RiccatiSettings::default());
    let banded = QpBackend::Banded(ClarabelSettings::default());
    let condensed = QpBackend::Condensed(ClarabelSettings::default());
    let case = |mode, horizon, qp| Case { mode, horizon, qp };
    [
        case(Pcl, 10, riccati),
        case(Pcl, 20, riccati),
        case(Pcl, 40, riccati),
        case(Pcl, 80, riccati),
        case(Pcl, 160, riccati),
        case(Ol, 10, riccati),
        case(Ol, 20, riccati),
        case(Pcl, 10, banded),
        case(Pcl, 20, banded),
        case(Pcl, 40, banded),
        case(Pcl, 80, banded),
        case(Pcl, 10, condensed),
        case(Pcl, 20, condensed),
    ]
}

/// A case set up for measurement: its planner, the S5 beliefs, and the stage-1 beliefs
/// of the first cold plan.
pub struct Run {
    planner: Planner,
    robot0: Gaussian<6>,
    divers0: Vec<DiverBelief>,
    robot1: Gaussian<6>,
    divers1: Vec<DiverBelief>,
    zeros: Vec<Input>,
}

impl Run {
    /// Builds the planner of `case` from the S5 scenario file `scenario` and solves it
    /// cold once, for the beliefs of the warm step.
    ///
    /// # Errors
    /// The file cannot be read or has no valid `[planning]` section, or the first solve
    /// fails.
    pub fn new(
        scenario: &Path,
        case: &Case,
    ) -> Result<Self, Box<dyn std::error::Error + Send + Sync>> {
        let scenario = thaus_scenario::load(scenario)?;
        let spec = scenario
            .planning
            .as_ref()
            .ok_or("the B1 scenario has no [planning] section")?;
        let (robot0, divers0) = spec.beliefs("planning")?;
        let settings = spec.settings("planning")?;
        let mut problem = spec.problem("planning", &scenario.hulls()?.model)?;
        problem.mode = case.mode;
        problem.horizon = case.horizon;
        let settings = PlannerSettings {
            scp: settings,
            qp: case.qp,
        };
        let mut planner = Planner::new(problem, settings)?;
        let zeros = vec![Input::zeros(); case.horizon];
        let first = planner.solve_from(&robot0, &divers0, &zeros)?;
        let (robot1, divers1, _) = first.trajectory.predicted_start(&divers0);
        Ok(Self {
            planner,
            robot0,
            divers0,
            robot1,
            divers1,
            zeros,
        })
    }

    /// The cold solve: from zero controls at the S5 beliefs.
    ///
    /// # Errors
    /// As [`Planner::solve_from`].
    pub fn cold(&mut self) -> Result<&Plan, RhcError> {
        self.planner
            .solve_from(&self.robot0, &self.divers0, &self.zeros)
    }

    /// The warm step: a receding-horizon step from the stage-1 beliefs of the cold plan.
    /// Call it right after [`Run::cold`], whose plan it starts from.
    ///
    /// # Errors
    /// As [`Planner::step`].
    pub fn warm(&mut self) -> Result<&Plan, RhcError> {
        self.planner.step(&self.robot1, &self.divers1)
    }
}
