//! The stop-and-keep-clear command: the planner's fallback plan when no feasible plan
//! is found, and a controller's command when it has no plan at all.

use nalgebra::{Vector2, Vector3};
use thaus_dynamics::coupled::{CoupledModel, Input, State};

/// The stop-and-keep-clear command at state `x`: brake every body velocity within about
/// a second (τ = −M·ν, M the effective masses of the model) and push, at half the force
/// limit, away from the nearest of the diver positions `divers` (world frame); then
/// saturate.
///
/// It needs no solver, so it is available when planning fails. Braking first makes the
/// next states predictable, and the push widens the separation from the diver the robot
/// is most likely to hit. A diver within 1e-9 m of the robot gives no direction; the push
/// is then along +y. Non-finite diver positions are skipped; with none left there is no
/// push.
pub fn stop_and_keep_clear(
    model: &CoupledModel,
    x: &State,
    divers: impl IntoIterator<Item = Vector2<f64>>,
) -> Input {
    let mass = model.params().mass_diagonal();
    let tau_max = model.tau_max();
    let p = Vector2::new(x[0], x[1]);
    let mut away = Vector2::zeros();
    let mut nearest = f64::INFINITY;
    for d in divers {
        let r = p - d;
        let n = r.norm();
        // A NaN or infinite distance never compares below `nearest`, which starts at ∞.
        if n < nearest {
            nearest = n;
            away = if n > 1e-9 {
                r / n
            } else {
                Vector2::new(0.0, 1.0)
            };
        }
    }
    let (c, s) = (x[2].cos(), x[2].sin());
    let f = away * 0.5;
    // World → body: X = c·Fx + s·Fy, Y = −s·Fx + c·Fy.
    let push = Vector3::new(
        (c * f[0] + s * f[1]) * tau_max[0],
        (-s * f[0] + c * f[1]) * tau_max[1],
        0.0,
    );
    let brake = Vector3::new(-mass[0] * x[3], -mass[1] * x[4], -mass[2] * x[5]);
    model.saturate(&(push + brake))
}

/// The stop-and-keep-clear plan from the robot mean `x0`: the command of
/// [`stop_and_keep_clear`] at every stage of the noise-free rollout, against the divers'
/// predicted means of that stage (`diver_means[d][i]`).
pub(crate) fn stop_and_keep_clear_plan<D: AsRef<[thaus_diver::DiverState]>>(
    model: &CoupledModel,
    x0: &State,
    diver_means: &[D],
    out: &mut [Input],
) {
    let mut x = *x0;
    for (i, u) in out.iter_mut().enumerate() {
        *u = stop_and_keep_clear(
            model,
            &x,
            diver_means.iter().map(|d| {
                let d = &d.as_ref()[i];
                Vector2::new(d[0], d[1])
            }),
        );
        x = model.step(&x, u);
    }
}

/// Natural frequency ω (rad/s) of the goal-seeking law: critically damped, it closes a
/// 2 m gap in about 5 s, the reference horizon, from rest.
const GOAL_OMEGA: f64 = 0.8;

/// The goal-seeking plan from the robot mean `x0`, a cold start of the planner: at stage
/// i the world-frame acceleration a = ω²(g_{i+1} − p) − 2ω·ṗ toward the next stage's goal
/// (critically damped, ω = [`GOAL_OMEGA`]), times the effective masses in the body frame,
/// the turn braked (N = −m_r·r), saturated, and rolled out on the noise-free model.
pub(crate) fn goal_seeking_plan(
    model: &CoupledModel,
    x0: &State,
    goals: &[Vector2<f64>],
    out: &mut [Input],
) {
    let mass = model.params().mass_diagonal();
    let mut x = *x0;
    for (i, u) in out.iter_mut().enumerate() {
        let g = goals[(i + 1).min(goals.len() - 1)];
        let (c, s) = (x[2].cos(), x[2].sin());
        // Body → world velocity: ẋ = c·u − s·v, ẏ = s·u + c·v.
        let v = Vector2::new(c * x[3] - s * x[4], s * x[3] + c * x[4]);
        let a = (g - Vector2::new(x[0], x[1])) * (GOAL_OMEGA * GOAL_OMEGA) - v * (2.0 * GOAL_OMEGA);
        let command = Vector3::new(
            mass[0] * (c * a[0] + s * a[1]),
            mass[1] * (-s * a[0] + c * a[1]),
            -mass[2] * x[5],
        );
        *u = model.saturate(&command);
        x = model.step(&x, u);
    }
}
