//! The diver heading rule of docs/spec.md §1.

use nalgebra::Vector2;
use thaus_core::angle::wrap;

use crate::model::DiverState;

/// Speed below which a diver keeps its previous heading (docs/spec.md §1), m/s.
pub const HEADING_MIN_SPEED: f64 = 1e-6;

/// A diver's heading: the direction of its (mean) velocity, wrapped to [−π, π), zero
/// along +x and positive toward +y (docs/spec.md §1). Below [`HEADING_MIN_SPEED`], or for a
/// non-finite velocity, the heading stays `previous` (wrapped).
#[inline]
pub fn heading(velocity: &Vector2<f64>, previous: f64) -> f64 {
    let speed = velocity.norm();
    if speed.is_finite() && speed >= HEADING_MIN_SPEED {
        wrap(velocity.y.atan2(velocity.x))
    } else {
        wrap(previous)
    }
}

/// [`heading`] of the velocity part (ẋ, ẏ) of a diver state.
#[inline]
pub fn state_heading(x: &DiverState, previous: f64) -> f64 {
    heading(&Vector2::new(x[2], x[3]), previous)
}

/// The heading along a trajectory: `headings[k]` belongs to `states[k]`, and a state
/// slower than [`HEADING_MIN_SPEED`] inherits the heading before it, starting from
/// `initial` (the heading a scenario gives).
pub fn headings(states: &[DiverState], initial: f64) -> Vec<f64> {
    let mut prev = initial;
    states
        .iter()
        .map(|x| {
            prev = state_heading(x, prev);
            prev
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};
    use thaus_core::testing::assert_close;

    #[test]
    fn heading_follows_velocity_in_the_spec_frame() {
        assert_close(0.0, heading(&Vector2::new(0.25, 0.0), 1.0), 0.0, 1e-15);
        // +y (east) is +90°, clockwise from north.
        assert_close(FRAC_PI_2, heading(&Vector2::new(0.0, 0.3), 0.0), 1e-15, 0.0);
        // Straight back along −x is wrapped to −π, never +π.
        assert_close(-PI, heading(&Vector2::new(-1.0, 0.0), 0.0), 1e-15, 0.0);
    }

    #[test]
    fn slow_diver_keeps_previous_heading() {
        assert_close(0.7, heading(&Vector2::new(5e-7, -5e-7), 0.7), 0.0, 0.0);
        assert_close(-PI, heading(&Vector2::zeros(), PI), 0.0, 0.0);
        assert_close(0.7, heading(&Vector2::new(f64::NAN, 0.0), 0.7), 0.0, 0.0);
        // Exactly at the threshold the velocity decides.
        assert_close(
            FRAC_PI_2,
            heading(&Vector2::new(0.0, HEADING_MIN_SPEED), 0.0),
            1e-15,
            0.0,
        );
        let hs = headings(
            &[
                DiverState::new(0.0, 0.0, 0.0, 1.0),
                DiverState::zeros(),
                DiverState::new(0.0, 0.0, 1.0, 0.0),
            ],
            0.3,
        );
        assert_eq!(hs.len(), 3);
        assert_close(FRAC_PI_2, hs[0], 1e-15, 0.0);
        assert_close(FRAC_PI_2, hs[1], 1e-15, 0.0);
        assert_close(0.0, hs[2], 0.0, 1e-15);
    }
}
