//! The `[current]` section (issue 17): a constant water current over ground, optionally
//! with a slow random walk, for the simulated truth and the controllers' models.
//!
//! ```toml
//! [current]
//! velocity = [0.2, 0.0]   # (north, east) over ground in the world frame, m/s
//! walk_std = 0.002        # optional: random-walk std per axis per 0.25 s step (m/s), 0 by default
//! ```
//!
//! The truth's current is v_c,0 = `velocity` and, with `[world] noise = true`,
//! v_c,k+1 = v_c,k + σ ξ_k, ξ_k ~ 𝒩(0, I₂), with σ = `walk_std`·√(dt/0.25 s) (the
//! docs/conventions.md §2 scaling of a per-step noise, so the walk's variance over a fixed
//! time does not depend on dt), drawn from its own noise stream (`thaus_sim::STREAM_CURRENT`):
//! a current changes no other source's numbers, and without `[current]` nothing changes.
//! Damping and added mass act on the velocity relative to the water (Fossen;
//! `thaus_dynamics::coupled`, "Water current").
//!
//! What the controllers' models believe is each controller's
//! `[controllers.estimator] current` (`"known"`: this velocity, the default;
//! `"ignored"`: still water; `"estimated"`: the augmented EKF); `thaus plan` plans with
//! the current given here.

use nalgebra::Vector2;
use serde::Deserialize;
use thaus_core::InputError;
use thaus_core::validate::{finite, non_negative, out_of_range};

/// The largest current speed accepted (m/s): tidal races reach 3–4 m/s, and no diver
/// works in them. Beyond, a number is a unit slip (knots, cm/s).
pub const MAX_CURRENT_SPEED: f64 = 5.0;

/// `[current]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurrentSpec {
    /// (north, east) over ground, m/s.
    #[serde(deserialize_with = "crate::de::exact")]
    pub velocity: [f64; 2],
    /// Random-walk standard deviation per axis per 0.25 s step (m/s); 0 when absent.
    pub walk_std: Option<f64>,
}

impl CurrentSpec {
    /// The current's velocity.
    pub fn velocity(&self) -> Vector2<f64> {
        Vector2::new(self.velocity[0], self.velocity[1])
    }

    /// Checks the keys.
    ///
    /// # Errors
    /// `InputError` naming `current.velocity[j]` when a component is not finite,
    /// `current.velocity` when the speed exceeds [`MAX_CURRENT_SPEED`], or
    /// `current.walk_std` when it is not finite, negative or above the same bound.
    pub fn validate(&self) -> Result<(), InputError> {
        for (j, v) in self.velocity.iter().enumerate() {
            finite(&format!("current.velocity[{j}]"), *v)?;
        }
        let speed = self.velocity().norm();
        if speed > MAX_CURRENT_SPEED {
            return Err(out_of_range(
                "current.velocity",
                speed,
                &format!("a speed <= {MAX_CURRENT_SPEED} m/s"),
            ));
        }
        if let Some(w) = self.walk_std {
            non_negative("current.walk_std", w)?;
            if w > MAX_CURRENT_SPEED {
                return Err(out_of_range(
                    "current.walk_std",
                    w,
                    &format!("<= {MAX_CURRENT_SPEED} m/s per step"),
                ));
            }
        }
        Ok(())
    }

    /// The truth's current at step `dt`, the walk scaled from 0.25 s to `dt`.
    pub fn water(&self, dt: f64) -> thaus_sim::WaterCurrent {
        thaus_sim::WaterCurrent {
            velocity: self.velocity(),
            walk_std: self.walk_std.unwrap_or(0.0) * (dt / thaus_core::params::DT_REF).sqrt(),
        }
    }
}
