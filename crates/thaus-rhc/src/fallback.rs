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
