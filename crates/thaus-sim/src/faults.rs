//! Fault injection (issue 7): measurement outliers, diver manoeuvres that break the
//! planner's constant-velocity model, and a wrapper that counts the χ² gate rejections
//! of a controller's filters.
//!
//! The other faults of issue 7 are plain configuration: sensor dropouts are
//! [`Sensor::dropouts`](crate::Sensor), a one-iteration planner budget is the planner's
//! `ScpSettings::max_iterations`, and a start inside the combined disc is
//! [`WorldConfig::initial_robot`](crate::WorldConfig).
//!
//! # Outliers
//!
//! A sensor with [`Outliers`] turns each of its measurements, with probability p, into
//! a spike: y = C x + γ + s·L·u, with γ the sensor's ordinary noise (drawn as without
//! outliers), L·Lᵀ = V the square-root factor of its noise covariance, u a direction
//! uniform on the unit sphere and s = [`Outliers::sigma`]. The spike has Mahalanobis
//! length s under V: a "10σ" outlier is 10 standard deviations off along a random
//! direction. The decisions and directions come from a stream of their own
//! ([`STREAM_ROBOT_OUTLIERS`], [`stream_diver_outliers`]), so switching outliers on
//! leaves every other noise source's numbers — and the golden hashes of scenarios
//! without outliers — unchanged. Spikes are injected whether or not the world's
//! Gaussian noise is on: they are a fault, not noise.
//!
//! # Diver manoeuvres
//!
//! A [`Manoeuvre`] changes a model diver's true velocity once, at the first row whose
//! time is at or after [`Manoeuvre::at`]: it stops (velocity zero, and it then holds
//! still), turns 90° to its left or right (the velocity rotated; docs/spec.md §1: left of θ is
//! (sin θ, −cos θ)), or sprints (the velocity set to `speed` along its direction, or
//! along its heading when it is still). Apart from a stop, the diver model then goes on
//! from the new velocity. The robot's filters and the planner keep their
//! constant-velocity model: the manoeuvre is a fault of that model.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use nalgebra::{SVector, Vector2};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use thaus_core::validate::{non_negative, out_of_range, positive};
use thaus_core::{Gaussian, InputError};
use thaus_diver::DiverState;

use crate::{BeliefTracker, ControlOutput, Controller, GaussianNoise, Observation, SimError};

/// First stream id of the fault streams: 2³², far above the ids of the vehicle, the
/// pose sensor and every diver (2 + 2i, 3 + 2i), so that no diver count can collide.
const STREAM_FAULTS: u64 = 1 << 32;

/// Stream id of the pose sensor's outliers (2³²).
pub const STREAM_ROBOT_OUTLIERS: u64 = STREAM_FAULTS;

/// Stream id of diver `i`'s position-sensor outliers: 2³² + 1 + i.
pub fn stream_diver_outliers(i: usize) -> u64 {
    STREAM_FAULTS + 1 + i as u64
}

/// Outlier measurements of a sensor: each measurement is, with probability
/// `probability`, displaced by a spike of Mahalanobis length `sigma` (see the module
/// docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outliers {
    /// Probability per measurement, in [0, 1].
    pub probability: f64,
    /// Length of a spike in standard deviations of the sensor noise (> 0).
    pub sigma: f64,
}

impl Outliers {
    /// Checks the probability (in [0, 1]) and the length (> 0), naming
    /// `field.outlier_probability` and `field.outlier_sigma`.
    ///
    /// # Errors
    ///
    /// `InputError` naming `field.outlier_probability` when the probability is not finite or not in
    /// [0, 1], or `field.outlier_sigma` when the length is not finite or ≤ 0.
    pub fn validate(&self, field: &str) -> Result<(), InputError> {
        let p = format!("{field}.outlier_probability");
        non_negative(&p, self.probability)?;
        if self.probability > 1.0 {
            return Err(out_of_range(&p, self.probability, "<= 1"));
        }
        positive(&format!("{field}.outlier_sigma"), self.sigma)?;
        Ok(())
    }

    /// Whether this measurement is an outlier and, if so, its spike, for a sensor of
    /// noise `noise`. Draws one uniform number, and P normal numbers only for a spike.
    pub fn draw<const P: usize, R: Rng + ?Sized>(
        &self,
        noise: &GaussianNoise<P>,
        rng: &mut R,
    ) -> Option<SVector<f64, P>> {
        let u: f64 = rng.random();
        if u >= self.probability {
            return None;
        }
        let z = SVector::<f64, P>::from_fn(|_, _| StandardNormal.sample(rng));
        let n = z.norm();
        // A zero normal vector has probability zero; take the first axis then.
        let dir = if n > 0.0 {
            z / n
        } else {
            SVector::from_fn(|i, _| if i == 0 { 1.0 } else { 0.0 })
        };
        Some(noise.factor() * dir * self.sigma)
    }
}

/// What a diver does at a [`Manoeuvre`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum ManoeuvreKind {
    /// Stops at once and holds still.
    Stop,
    /// Turns 90° to its left (port).
    TurnLeft,
    /// Turns 90° to its right (starboard).
    TurnRight,
    /// Swims at `speed` (m/s) along its direction.
    Sprint {
        /// The new speed (m/s, > 0).
        speed: f64,
    },
}

impl ManoeuvreKind {
    /// `stop`, `turn_left`, `turn_right` or `sprint`.
    pub fn name(&self) -> &'static str {
        match self {
            ManoeuvreKind::Stop => "stop",
            ManoeuvreKind::TurnLeft => "turn_left",
            ManoeuvreKind::TurnRight => "turn_right",
            ManoeuvreKind::Sprint { .. } => "sprint",
        }
    }
}

/// A sudden change of a diver's true velocity at time `at` (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Manoeuvre {
    /// What the diver does.
    pub kind: ManoeuvreKind,
    /// When (s, ≥ 0): at the first row with t ≥ `at`.
    pub at: f64,
}

impl Manoeuvre {
    /// Checks the time (finite, ≥ 0) and a sprint's speed (> 0), naming `field.at` and
    /// `field.speed`.
    ///
    /// # Errors
    ///
    /// `InputError` naming `field.at` when the time is not finite or negative, or `field.speed`
    /// when a sprint's speed is not finite or ≤ 0.
    pub fn validate(&self, field: &str) -> Result<(), InputError> {
        non_negative(&format!("{field}.at"), self.at)?;
        if let ManoeuvreKind::Sprint { speed } = self.kind {
            positive(&format!("{field}.speed"), speed)?;
        }
        Ok(())
    }

    /// The state after the manoeuvre of a diver in state `x` with heading `heading`:
    /// the position is kept, the velocity changed.
    pub fn apply(&self, x: &DiverState, heading: f64) -> DiverState {
        let v = Vector2::new(x[2], x[3]);
        let v = match self.kind {
            ManoeuvreKind::Stop => Vector2::zeros(),
            // Spec §1: left of θ is (sin θ, −cos θ), so (cos θ, sin θ) maps to it.
            ManoeuvreKind::TurnLeft => Vector2::new(v.y, -v.x),
            ManoeuvreKind::TurnRight => Vector2::new(-v.y, v.x),
            ManoeuvreKind::Sprint { speed } => {
                let n = v.norm();
                let dir = if n >= thaus_diver::HEADING_MIN_SPEED {
                    v / n
                } else {
                    Vector2::new(heading.cos(), heading.sin())
                };
                dir * speed
            }
        };
        DiverState::new(x[0], x[1], v.x, v.y)
    }
}

/// A controller run together with a second copy of its [`BeliefTracker`] (same
/// filters, same gates) fed the same observations, which therefore holds the same
/// beliefs and refuses the same measurements: it counts the χ² gate rejections of a
/// controller that does not report them. The count of every run is added to a shared
/// counter ([`RejectionCounter::counter`]), so that the controllers a campaign builds
/// and drops can still be audited.
///
/// Everything else is the wrapped controller's: name, commands, beliefs, planner
/// records.
pub struct RejectionCounter {
    inner: Box<dyn Controller>,
    shadow: BeliefTracker,
    total: Arc<AtomicU64>,
    counted: usize,
}

impl RejectionCounter {
    /// Wraps `inner`, whose belief tracker `shadow` copies (built from the same
    /// settings), adding its rejections to `total`.
    pub fn new(inner: Box<dyn Controller>, shadow: BeliefTracker, total: Arc<AtomicU64>) -> Self {
        Self {
            inner,
            shadow,
            total,
            counted: 0,
        }
    }

    /// Rejections since the last reset (this run).
    pub fn rejected(&self) -> usize {
        self.shadow.rejected()
    }

    /// The shared counter of every run.
    pub fn counter(&self) -> &Arc<AtomicU64> {
        &self.total
    }
}

impl std::fmt::Debug for RejectionCounter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RejectionCounter")
            .field("controller", &self.inner.name())
            .field("rejected", &self.shadow.rejected())
            .finish_non_exhaustive()
    }
}

impl Controller for RejectionCounter {
    fn name(&self) -> &str {
        self.inner.name()
    }

    fn reset(&mut self) {
        self.inner.reset();
        self.shadow.reset();
        self.counted = 0;
    }

    fn control(&mut self, obs: &Observation<'_>) -> Result<ControlOutput, SimError> {
        self.shadow.update(obs)?;
        let n = self.shadow.rejected();
        self.total
            .fetch_add((n - self.counted) as u64, Ordering::Relaxed);
        self.counted = n;
        self.inner.control(obs)
    }

    fn robot_belief(&self) -> Option<&Gaussian<6>> {
        self.inner.robot_belief()
    }

    fn diver_beliefs(&self) -> &[Option<Gaussian<4>>] {
        self.inner.diver_beliefs()
    }

    fn planner_record(&self) -> Option<crate::PlannerRecord> {
        self.inner.planner_record()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise_stream;
    use nalgebra::Matrix3;
    use thaus_core::testing::assert_close;

    #[test]
    fn a_spike_has_the_mahalanobis_length_sigma() {
        let v = Matrix3::new(0.04, 0.01, 0.0, 0.01, 0.04, 0.0, 0.0, 0.0, 0.0025);
        let noise = GaussianNoise::new("v", v).unwrap();
        let o = Outliers {
            probability: 1.0,
            sigma: 10.0,
        };
        let mut rng = noise_stream(1, STREAM_ROBOT_OUTLIERS);
        let inv = v.try_inverse().unwrap();
        for _ in 0..50 {
            let s = o.draw(&noise, &mut rng).expect("p = 1 always spikes");
            assert_close(100.0, (s.transpose() * inv * s)[0], 1e-9, 0.0);
        }
    }

    #[test]
    fn spikes_come_at_the_given_rate() {
        let noise = GaussianNoise::from_std("v", [0.1, 0.1]).unwrap();
        let o = Outliers {
            probability: 0.01,
            sigma: 10.0,
        };
        let mut rng = noise_stream(3, stream_diver_outliers(0));
        let n = 100_000;
        let hits = (0..n)
            .filter(|_| o.draw(&noise, &mut rng).is_some())
            .count();
        // Binomial(1e5, 0.01): sd ≈ 31.5, so ±5 sd is ±160.
        assert!((hits as i64 - 1000).abs() < 160, "{hits}");
        let never = Outliers {
            probability: 0.0,
            ..o
        };
        assert!((0..1000).all(|_| never.draw(&noise, &mut rng).is_none()));
    }

    #[test]
    fn bad_outliers_and_manoeuvres_name_the_key() {
        let o = |probability, sigma| Outliers { probability, sigma }.validate("s");
        assert!(
            o(1.5, 10.0)
                .unwrap_err()
                .to_string()
                .contains("s.outlier_probability")
        );
        assert!(
            o(-0.1, 10.0)
                .unwrap_err()
                .to_string()
                .contains("s.outlier_probability")
        );
        assert!(o(f64::NAN, 10.0).is_err());
        assert!(
            o(0.01, 0.0)
                .unwrap_err()
                .to_string()
                .contains("s.outlier_sigma")
        );
        let m = |kind, at| Manoeuvre { kind, at }.validate("m");
        assert!(
            m(ManoeuvreKind::Stop, -1.0)
                .unwrap_err()
                .to_string()
                .contains("m.at")
        );
        assert!(m(ManoeuvreKind::Stop, f64::INFINITY).is_err());
        let sprint = ManoeuvreKind::Sprint { speed: -0.8 };
        assert!(m(sprint, 5.0).unwrap_err().to_string().contains("m.speed"));
        assert!(m(ManoeuvreKind::TurnLeft, 0.0).is_ok());
    }

    #[test]
    fn manoeuvres_change_the_velocity_in_the_spec_frame() {
        let x = DiverState::new(2.0, -1.5, 0.25, 0.0);
        let at = |kind| Manoeuvre { kind, at: 5.0 }.apply(&x, 0.0);
        assert_eq!(
            at(ManoeuvreKind::Stop),
            DiverState::new(2.0, -1.5, 0.0, 0.0)
        );
        // Heading 0 is +x (north); its left is −y (west), its right +y (east).
        assert_eq!(
            at(ManoeuvreKind::TurnLeft),
            DiverState::new(2.0, -1.5, 0.0, -0.25)
        );
        assert_eq!(
            at(ManoeuvreKind::TurnRight),
            DiverState::new(2.0, -1.5, 0.0, 0.25)
        );
        // At any heading the turned velocity is the speed along docs/spec.md §1's port/right.
        let h: f64 = 0.7;
        let swim = DiverState::new(0.0, 0.0, 0.3 * h.cos(), 0.3 * h.sin());
        for (kind, side) in [
            (ManoeuvreKind::TurnLeft, thaus_core::angle::port_of(h)),
            (ManoeuvreKind::TurnRight, thaus_core::angle::right_of(h)),
        ] {
            let v = Manoeuvre { kind, at: 1.0 }.apply(&swim, h);
            assert_close(0.3 * side[0], v[2], 1e-12, 0.0);
            assert_close(0.3 * side[1], v[3], 1e-12, 0.0);
        }
        let s = at(ManoeuvreKind::Sprint { speed: 0.8 });
        assert_close(0.8, s[2], 1e-15, 0.0);
        assert_eq!(s[3], 0.0);
        // A still diver sprints along its heading.
        let still = DiverState::new(0.0, 0.0, 0.0, 0.0);
        let h = std::f64::consts::FRAC_PI_2;
        let s = Manoeuvre {
            kind: ManoeuvreKind::Sprint { speed: 0.8 },
            at: 0.0,
        }
        .apply(&still, h);
        assert_close(0.8, s[3], 1e-15, 0.0);
        assert_close(0.0, s[2], 0.0, 1e-15);
    }
}
