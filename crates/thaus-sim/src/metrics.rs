//! Measures of a run against the diver-relative goal, computed from the truth.

use nalgebra::Vector3;
use thaus_core::angle::{diff, port_of};
use thaus_core::validate::{finite, non_negative, positive};

use crate::{SimError, Trajectory};

/// The diver-relative goal of paper Sec. IV and docs/spec.md §5 S3: `port_offset` to the port side
/// of diver `reference`, heading at the point `lookahead` ahead of the diver. The same
/// geometry as [`thaus_reactive::PotentialField::goal`], evaluated on the true diver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoalGeometry {
    /// Distance to the diver's port side (m).
    pub port_offset: f64,
    /// Distance ahead of the diver of the point the goal heading looks at (m).
    pub lookahead: f64,
    /// Index of the reference diver.
    pub reference: usize,
}

impl GoalGeometry {
    /// The goal pose (x, y, ψ) for a diver at (x, y) with heading θ.
    pub fn goal(&self, x: f64, y: f64, heading: f64) -> Vector3<f64> {
        let [px, py] = port_of(heading);
        let (gx, gy) = (x + self.port_offset * px, y + self.port_offset * py);
        let (ax, ay) = (
            x + self.lookahead * heading.cos(),
            y + self.lookahead * heading.sin(),
        );
        Vector3::new(gx, gy, (ay - gy).atan2(ax - gx))
    }

    /// The true goal errors per row: (‖p − p_goal‖ in m, |ψ ⊖ ψ_goal| in rad).
    ///
    /// # Errors
    /// The reference diver is not in the log.
    pub fn errors(&self, traj: &Trajectory) -> Result<Vec<(f64, f64)>, SimError> {
        let d = traj.divers.get(self.reference).ok_or(
            thaus_reactive::ReactiveError::ReferenceOutOfRange {
                index: self.reference,
                count: traj.divers.len(),
            },
        )?;
        Ok(traj
            .robot
            .iter()
            .zip(d)
            .map(|(r, s)| {
                let g = self.goal(s.state[0], s.state[1], s.heading);
                ((r[0] - g.x).hypot(r[1] - g.y), diff(r[2], g.z).abs())
            })
            .collect())
    }
}

/// How the end of a run is judged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SummarySettings {
    /// Length of the window at the end of the run over which the final errors are
    /// averaged (s, ≥ 0; 0 takes the last row alone). Noise makes the last sample a
    /// random draw; the mean over a few seconds is what "ends within" means.
    pub final_window: f64,
    /// Position tolerance of "settled" (m).
    pub position_tolerance: f64,
    /// Heading tolerance of "settled" (rad).
    pub heading_tolerance: f64,
}

impl SummarySettings {
    /// Checks the numbers.
    ///
    /// # Errors
    ///
    /// `SimError::Input` naming `metrics.final_window` when it is not finite or negative, or
    /// `metrics.position_tolerance` or `metrics.heading_tolerance` when it is not finite or ≤ 0.
    pub fn validate(&self) -> Result<(), SimError> {
        non_negative("metrics.final_window", self.final_window)?;
        positive("metrics.position_tolerance", self.position_tolerance)?;
        positive("metrics.heading_tolerance", self.heading_tolerance)?;
        Ok(())
    }
}

/// The summary of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Smallest true centre distance robot–diver (m).
    pub min_separation: f64,
    /// Time of the smallest separation (s).
    pub min_separation_time: f64,
    /// Mean position error to the goal over the final window (m).
    pub final_goal_error: f64,
    /// Mean absolute heading error over the final window (rad).
    pub final_heading_error: f64,
    /// Position error at the last row (m).
    pub last_goal_error: f64,
    /// Heading error at the last row (rad).
    pub last_heading_error: f64,
    /// First time from which both errors stay within the tolerances to the end of the
    /// run (s); `None` if the last row is outside them.
    pub settling_time: Option<f64>,
    /// Steps of the run.
    pub steps: usize,
}

/// The [`Summary`] of `traj` against the goal `goal`.
///
/// # Errors
/// Bad settings, or a reference diver that is not in the log.
pub fn summarize(
    traj: &Trajectory,
    goal: &GoalGeometry,
    settings: &SummarySettings,
) -> Result<Summary, SimError> {
    settings.validate()?;
    let e = goal.errors(traj)?;
    let (min_separation, at) = traj.min_separation().unwrap_or((f64::INFINITY, 0));
    let t_end = traj.times.last().copied().unwrap_or(0.0);
    let window: Vec<&(f64, f64)> = e
        .iter()
        .zip(&traj.times)
        .filter(|(_, t)| **t >= t_end - settings.final_window - 1e-9)
        .map(|(e, _)| e)
        .collect();
    let n = window.len().max(1) as f64;
    let inside =
        |(p, h): &(f64, f64)| *p <= settings.position_tolerance && *h <= settings.heading_tolerance;
    let settling_time = match e.iter().rposition(|x| !inside(x)) {
        None => Some(0.0),
        Some(k) if k + 1 < e.len() => Some(traj.times[k + 1]),
        Some(_) => None,
    };
    let last = e.last().copied().unwrap_or((f64::NAN, f64::NAN));
    Ok(Summary {
        min_separation,
        min_separation_time: traj.times.get(at).copied().unwrap_or(0.0),
        final_goal_error: window.iter().map(|x| x.0).sum::<f64>() / n,
        final_heading_error: window.iter().map(|x| x.1).sum::<f64>() / n,
        last_goal_error: last.0,
        last_heading_error: last.1,
        settling_time,
        steps: traj.steps(),
    })
}

/// The three measures of paper Fig. 13 for a diver that swims during [start, stop).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackingMetrics {
    /// Largest position error to the goal from `start` on (m).
    pub peak_error: f64,
    /// Time of the peak (s).
    pub peak_time: f64,
    /// Time from `start` to the first row after the peak with the error back within
    /// `band` (s); `None` if it never returns; 0 if it never left.
    pub return_time: Option<f64>,
    /// Mean position error over the last `window` s of swimming, [stop − window, stop) (m).
    pub swim_mean_error: f64,
}

/// [`TrackingMetrics`] of `traj` for a swim during [start, stop).
///
/// # Errors
/// Non-finite times, a non-positive band or window, or a reference diver not in the log.
pub fn tracking_metrics(
    traj: &Trajectory,
    goal: &GoalGeometry,
    start: f64,
    stop: f64,
    band: f64,
    window: f64,
) -> Result<TrackingMetrics, SimError> {
    finite("swim.start", start)?;
    finite("swim.stop", stop)?;
    positive("metrics.return_band", band)?;
    positive("metrics.swim_window", window)?;
    let e = goal.errors(traj)?;
    let rows: Vec<(f64, f64)> = traj
        .times
        .iter()
        .copied()
        .zip(e.iter().map(|x| x.0))
        .collect();
    let after: Vec<&(f64, f64)> = rows.iter().filter(|(t, _)| *t >= start).collect();
    let (peak_time, peak_error) =
        after.iter().fold(
            (start, 0.0f64),
            |acc, (t, x)| if *x > acc.1 { (*t, *x) } else { acc },
        );
    let return_time = if peak_error <= band {
        Some(0.0)
    } else {
        after
            .iter()
            .find(|(t, x)| *t > peak_time && *x <= band)
            .map(|(t, _)| t - start)
    };
    let swim: Vec<f64> = rows
        .iter()
        .filter(|(t, _)| *t >= stop - window && *t < stop)
        .map(|(_, x)| *x)
        .collect();
    let swim_mean_error = swim.iter().sum::<f64>() / swim.len().max(1) as f64;
    Ok(TrackingMetrics {
        peak_error,
        peak_time,
        return_time,
        swim_mean_error,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_4;
    use thaus_core::testing::assert_close;
    use thaus_reactive::{DiverState, PotentialField, ReactiveSettings};

    #[test]
    fn goal_matches_the_potential_fields_goal() {
        let g = GoalGeometry {
            port_offset: 1.0,
            lookahead: 1.0,
            reference: 0,
        };
        let s3 = g.goal(0.0, 0.0, 0.0);
        assert_close(0.0, s3.x, 0.0, 1e-12);
        assert_close(-1.0, s3.y, 0.0, 1e-12);
        assert_close(FRAC_PI_4, s3.z, 1e-12, 0.0);
        let f = PotentialField::new(ReactiveSettings {
            goal_port_offset: 0.7,
            goal_lookahead: 1.3,
            ..Default::default()
        })
        .unwrap();
        let g = GoalGeometry {
            port_offset: 0.7,
            lookahead: 1.3,
            reference: 0,
        };
        for h in [-2.5, -0.3, 0.0, 1.1, 3.0] {
            let d = DiverState {
                x: 1.5,
                y: -0.4,
                vx: 0.0,
                vy: 0.0,
                heading: h,
            };
            let a = f.goal(&d).pose;
            let b = g.goal(1.5, -0.4, h);
            for j in 0..3 {
                assert_close(a[j], b[j], 1e-12, 1e-12);
            }
        }
    }
}
