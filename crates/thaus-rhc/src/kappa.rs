//! The κ source of the collision constraints, fixed per planner: one for every collision
//! body (the divers, and the circular structures), each with its own combined radius.

use nalgebra::Matrix2;
use thaus_chance::{KappaLookup, KappaTable, small_object_kappa};

use crate::RhcError;
use crate::problem::KappaSource;

/// Evaluates κ(δ, R, Σ_C) from the chosen source, δ fixed.
#[derive(Debug, Clone)]
pub(crate) enum KappaEval {
    /// The exact table of `thaus-chance`, already sliced at δ.
    Table { lookup: KappaLookup<'static> },
    /// The small-object closed form.
    SmallObject { delta: f64 },
}

impl KappaEval {
    pub fn new(source: KappaSource, delta: f64) -> Result<Self, RhcError> {
        Ok(match source {
            KappaSource::Table => {
                let lookup = KappaTable::builtin()?.at_delta(delta)?;
                Self::Table { lookup }
            }
            KappaSource::SmallObject => Self::SmallObject { delta },
        })
    }

    /// κ for the combined radius `radius` and whether it came from outside the table's
    /// grid (a conservative bound). Outside the table's certified range κ is ∞, the
    /// threshold no offset meets.
    pub fn kappa(&self, radius: f64, sc: &Matrix2<f64>) -> (f64, bool) {
        match self {
            Self::Table { lookup } => {
                let k = lookup.kappa_unchecked(radius, sc);
                (k.kappa, !k.in_grid)
            }
            // Σ_C is positive definite by construction (a sum of propagated
            // covariances with V ≻ 0); an error here can only mean a degenerate
            // covariance, for which "no usable κ" is the infinite threshold.
            Self::SmallObject { delta } => match small_object_kappa(*delta, radius, sc) {
                Ok(k) => (k.kappa, false),
                Err(_) => (f64::INFINITY, false),
            },
        }
    }
}
