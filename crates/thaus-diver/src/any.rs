//! [`Diver`]: one type for the three models, so that a scenario holds divers of mixed
//! kinds as `Vec<Diver>` (the trait's generic sampling methods rule out trait objects).

use nalgebra::{Matrix2, Matrix2x4, Matrix4, Vector2};
use rand::Rng;

use crate::cv::ConstantVelocity;
use crate::goal::GoalDirected;
use crate::model::{DiverModel, DiverState};
use crate::stationary::Stationary;

/// Any of the diver models, so that a scenario can hold any number of divers of mixed
/// kinds as `Vec<Diver>`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Diver {
    /// The constant-velocity diver of eqs. 24–25.
    ConstantVelocity(ConstantVelocity),
    /// A diver working in place.
    Stationary(Stationary),
    /// A diver swimming toward a goal.
    GoalDirected(GoalDirected),
}

macro_rules! dispatch {
    ($self:ident, $m:ident => $e:expr) => {
        match $self {
            Diver::ConstantVelocity($m) => $e,
            Diver::Stationary($m) => $e,
            Diver::GoalDirected($m) => $e,
        }
    };
}

impl DiverModel for Diver {
    fn dt(&self) -> f64 {
        dispatch!(self, m => m.dt())
    }

    #[inline]
    fn step(&self, x: &DiverState) -> DiverState {
        dispatch!(self, m => m.step(x))
    }

    #[inline]
    fn jacobian(&self, x: &DiverState) -> Matrix4<f64> {
        dispatch!(self, m => m.jacobian(x))
    }

    fn process_cov(&self) -> Matrix4<f64> {
        dispatch!(self, m => m.process_cov())
    }

    fn measurement_matrix(&self) -> Matrix2x4<f64> {
        dispatch!(self, m => m.measurement_matrix())
    }

    fn measurement_cov(&self) -> Matrix2<f64> {
        dispatch!(self, m => m.measurement_cov())
    }

    #[inline]
    fn sample_step<R: Rng + ?Sized>(&self, x: &DiverState, rng: &mut R) -> DiverState {
        dispatch!(self, m => m.sample_step(x, rng))
    }

    #[inline]
    fn sample_measurement<R: Rng + ?Sized>(&self, x: &DiverState, rng: &mut R) -> Vector2<f64> {
        dispatch!(self, m => m.sample_measurement(x, rng))
    }
}

impl From<ConstantVelocity> for Diver {
    fn from(m: ConstantVelocity) -> Self {
        Diver::ConstantVelocity(m)
    }
}

impl From<Stationary> for Diver {
    fn from(m: Stationary) -> Self {
        Diver::Stationary(m)
    }
}

impl From<GoalDirected> for Diver {
    fn from(m: GoalDirected) -> Self {
        Diver::GoalDirected(m)
    }
}
