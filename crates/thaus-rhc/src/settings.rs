//! The planner's settings: the SCP's and the QP backend's, chosen together at
//! construction.

use thaus_core::InputError;

use crate::banded::BandedQp;
use crate::clarabel_qp::ClarabelSettings;
use crate::condensed::CondensedQp;
use crate::error::RhcError;
use crate::riccati::{RiccatiQp, RiccatiSettings};
use crate::scp::ScpSettings;
use crate::stage_qp::{QpSolver, StageQp};

/// Which solver solves the convex subproblem, with its settings. All three solve the same
/// [`StageQp`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum QpBackend {
    /// THAUS's own primal–dual interior-point method, whose Newton systems are solved
    /// stage by stage with a Riccati recursion: O(m) with dense 6×6 blocks and no general
    /// sparse factorisation, nothing allocated after set-up. The default.
    Riccati(RiccatiSettings),
    /// Clarabel with the states kept as variables and the dynamics as equality
    /// constraints: a banded KKT matrix, O(m) per factorisation.
    Banded(ClarabelSettings),
    /// Clarabel with the states eliminated through the sensitivities: 3m control
    /// variables, a dense Hessian and dense constraint rows, O(m³) per factorisation.
    Condensed(ClarabelSettings),
}

impl Default for QpBackend {
    fn default() -> Self {
        Self::Riccati(RiccatiSettings::default())
    }
}

impl QpBackend {
    /// The backend's name: `riccati`, `banded` or `condensed`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Riccati(_) => "riccati",
            Self::Banded(_) => "banded",
            Self::Condensed(_) => "condensed",
        }
    }

    /// Checks the backend's settings.
    ///
    /// # Errors
    ///
    /// [`InputError`] naming the first field out of its range.
    pub fn validate(&self) -> Result<(), InputError> {
        match self {
            Self::Riccati(s) => s.validate(),
            Self::Banded(s) | Self::Condensed(s) => s.validate(),
        }
    }

    /// Builds the solver for the layout of `qp`, allocating all its storage.
    ///
    /// # Errors
    ///
    /// [`RhcError::Input`] for invalid settings, [`RhcError::Solver`] if Clarabel refuses
    /// the set-up.
    pub fn build(&self, qp: &StageQp) -> Result<Box<dyn QpSolver + Send>, RhcError> {
        self.validate()?;
        Ok(match self {
            Self::Riccati(s) => Box::new(RiccatiQp::new(qp, *s)),
            Self::Banded(s) => Box::new(BandedQp::new(qp, s)?),
            Self::Condensed(s) => Box::new(CondensedQp::new(qp, s)?),
        })
    }
}

/// Everything a planner is configured with besides its problem.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlannerSettings {
    /// The sequential convex programming loop.
    pub scp: ScpSettings,
    /// The solver of its convex subproblems.
    pub qp: QpBackend,
}

impl From<ScpSettings> for PlannerSettings {
    /// These SCP settings with the default backend.
    fn from(scp: ScpSettings) -> Self {
        Self {
            scp,
            qp: QpBackend::default(),
        }
    }
}

impl PlannerSettings {
    /// Checks every field.
    ///
    /// # Errors
    ///
    /// [`InputError`] naming the first field out of its range (`scp.…`, `riccati.…` or
    /// `clarabel.…`).
    pub fn validate(&self) -> Result<(), InputError> {
        self.scp.validate()?;
        self.qp.validate()
    }
}
