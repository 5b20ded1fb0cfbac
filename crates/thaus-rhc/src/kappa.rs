//! The κ source of the collision constraint, fixed per planner.

use nalgebra::Matrix2;
use thaus_chance::{KappaLookup, KappaTable, small_object_kappa};

use crate::RhcError;
use crate::problem::KappaSource;

/// Evaluates κ(δ, R, Σ_C) from the chosen source.
#[derive(Debug, Clone)]
pub(crate) enum KappaEval {
    /// The exact table of `thaus-chance`, already sliced at δ.
    Table {
        lookup: KappaLookup<'static>,
        radius: f64,
    },
    /// The small-object closed form.
    SmallObject { delta: f64, radius: f64 },
}

impl KappaEval {
    pub fn new(source: KappaSource, delta: f64, radius: f64) -> Result<Self, RhcError> {
        Ok(match source {
            KappaSource::Table => {
                let lookup = KappaTable::builtin()?.at_delta(delta)?;
                Self::Table { lookup, radius }
            }
            KappaSource::SmallObject => Self::SmallObject { delta, radius },
        })
    }

    /// κ and whether it came from outside the table's grid (a conservative bound).
    pub fn kappa(&self, sc: &Matrix2<f64>) -> (f64, bool) {
        match self {
            Self::Table { lookup, radius } => {
                let k = lookup.kappa_unchecked(*radius, sc);
                (k.kappa, !k.in_grid)
            }
            // Σ_C is positive definite by construction (a sum of propagated
            // covariances with V ≻ 0); an error here can only mean a degenerate
            // covariance, for which "no usable κ" is the infinite threshold.
            Self::SmallObject { delta, radius } => match small_object_kappa(*delta, *radius, sc) {
                Ok(k) => (k.kappa, false),
                Err(_) => (f64::INFINITY, false),
            },
        }
    }
}
