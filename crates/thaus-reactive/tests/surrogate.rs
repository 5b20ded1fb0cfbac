//! S3 and S4 on a test-only surrogate of the vehicle.
//!
//! The surrogate is the planar rigid body with added mass of Table IV (effective masses
//! m − X_u̇ = 40.42 kg, m − Y_v̇ = 37.96 kg, I_z − N_ṙ = 1.806 kg·m²), its Coriolis terms and
//! the quadratic damping, with no linear damping (Table IV has none), integrated by RK4 at
//! the controller step with the command held. It is written here because this crate may
//! not depend on `thaus-dynamics`; the check on the real coupled model, with noise and
//! estimation, belongs to `thaus-sim`.

use std::f64::consts::FRAC_PI_4;
use thaus_core::params::table_iv as t4;
use thaus_reactive::{DiverState, Inputs, ReactiveController, ReactiveSettings, RobotState};

const DT: f64 = 0.25;

/// State derivative of (x, y, ψ, u, v, r) under the body-frame command τ.
fn deriv(s: [f64; 6], tau: [f64; 3]) -> [f64; 6] {
    let [_, _, psi, u, v, r] = s;
    let m11 = t4::M - t4::X_UDOT;
    let m22 = t4::M - t4::Y_VDOT;
    let m33 = t4::IZ - t4::N_RDOT;
    let (sn, cs) = psi.sin_cos();
    // M ν̇ = τ − C(ν)ν + D(ν)ν, D's coefficients negative (erratum E2).
    let du = (tau[0] + m22 * v * r + t4::X_UU * u.abs() * u) / m11;
    let dv = (tau[1] - m11 * u * r + t4::Y_VV * v.abs() * v) / m22;
    let dr = (tau[2] - (m22 - m11) * u * v + t4::N_RR * r.abs() * r) / m33;
    [cs * u - sn * v, sn * u + cs * v, r, du, dv, dr]
}

fn rk4(s: [f64; 6], tau: [f64; 3], h: f64) -> [f64; 6] {
    let add = |a: [f64; 6], k: [f64; 6], c: f64| std::array::from_fn(|i| a[i] + c * k[i]);
    let k1 = deriv(s, tau);
    let k2 = deriv(add(s, k1, h / 2.0), tau);
    let k3 = deriv(add(s, k2, h / 2.0), tau);
    let k4 = deriv(add(s, k3, h), tau);
    std::array::from_fn(|i| s[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}

struct Run {
    /// (t, robot, diver, goal position error, goal heading error) per step.
    log: Vec<(f64, [f64; 6], DiverState, f64, f64)>,
}

/// Closed loop for `duration` s; `diver_at(t)` gives the (true) diver.
fn simulate(
    settings: ReactiveSettings,
    start: [f64; 6],
    duration: f64,
    diver_at: impl Fn(f64) -> DiverState,
) -> Run {
    let mut ctl = ReactiveController::new(settings).unwrap();
    let mut s = start;
    let mut log = Vec::new();
    let steps = (duration / DT).round() as usize;
    for k in 0..=steps {
        let t = k as f64 * DT;
        let divers = [diver_at(t)];
        let robot = RobotState::from_array(s);
        let report = ctl
            .step(
                &Inputs {
                    robot,
                    divers: &divers,
                    reference: 0,
                },
                DT,
            )
            .unwrap();
        let g = report.goal.pose;
        let pos_err = (s[0] - g.x).hypot(s[1] - g.y);
        let yaw_err = thaus_core::angle::diff(s[2], g.z);
        log.push((t, s, divers[0], pos_err, yaw_err));
        s = rk4(s, report.command.to_array(), DT);
        s[2] = thaus_core::angle::wrap(s[2]);
    }
    Run { log }
}

fn min_separation(run: &Run) -> f64 {
    run.log
        .iter()
        .map(|(_, s, d, _, _)| (s[0] - d.x).hypot(s[1] - d.y))
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn s3_robot_goes_around_the_static_diver_and_settles_at_the_goal() {
    let diver = DiverState::at_rest(0.0, 0.0, 0.0);
    for (name, settings) in [
        ("plain", ReactiveSettings::plain()),
        ("improved", ReactiveSettings::default()),
    ] {
        let run = simulate(settings, [0.3, 2.5, 0.0, 0.0, 0.0, 0.0], 60.0, |_| diver);
        let sep = min_separation(&run);
        let (_, end, _, pos_err, yaw_err) = *run.log.last().unwrap();
        // When the error last exceeded the tolerance of docs/spec.md §5 S3.
        let settled = run
            .log
            .iter()
            .rev()
            .find(|l| l.3 > 0.1 || l.4.abs() > 10f64.to_radians())
            .map_or(0.0, |l| l.0 + DT);
        // It went around: from the +y side of the diver through the +x side to −y.
        let widest_x = run.log.iter().map(|l| l.1[0]).fold(f64::MIN, f64::max);
        eprintln!(
            "S3 {name}: min separation {sep:.3} m, final error {pos_err:.4} m {:.2}°, settled {settled:.2} s, end {:?}, widest x {widest_x:.3}",
            yaw_err.to_degrees(),
            &end[..3]
        );
        assert!(sep > 0.5, "{name}: came within {sep} m of the diver");
        assert!(
            pos_err < 0.1 && yaw_err.abs() < 10f64.to_radians(),
            "{name}"
        );
        assert!(settled < 60.0, "{name}: not settled");
        assert!(widest_x > 0.5, "{name}: did not go around the +x side");
        assert!((end[2] - FRAC_PI_4).abs() < 10f64.to_radians());
    }
}

/// S4 measures: peak position error, time after the diver starts until the error stays
/// within 0.2 m, mean error over the last 10 s of swimming.
fn s4_measures(settings: ReactiveSettings) -> (f64, f64, f64, f64) {
    let diver_at = |t: f64| {
        let swim = (t - 5.0).clamp(0.0, 30.0);
        let moving = (5.0..35.0).contains(&t);
        DiverState {
            x: 0.25 * swim,
            y: 0.0,
            vx: if moving { 0.25 } else { 0.0 },
            vy: 0.0,
            heading: 0.0,
        }
    };
    let start = [0.0, -1.0, FRAC_PI_4, 0.0, 0.0, 0.0];
    let run = simulate(settings, start, 60.0, diver_at);
    let peak = run.log.iter().map(|l| l.3).fold(0.0, f64::max);
    let back = run
        .log
        .iter()
        .rev()
        .find(|l| l.0 >= 5.0 && l.3 > 0.2)
        .map_or(0.0, |l| l.0 + DT - 5.0);
    let tail: Vec<f64> = run
        .log
        .iter()
        .filter(|l| (25.0..35.0).contains(&l.0))
        .map(|l| l.3)
        .collect();
    let mean = tail.iter().sum::<f64>() / tail.len() as f64;
    (peak, back, mean, min_separation(&run))
}

#[test]
fn s4_velocity_matching_and_integral_beat_the_plain_field_on_all_three_measures() {
    let (p0, b0, m0, s0) = s4_measures(ReactiveSettings::plain());
    let (p1, b1, m1, s1) = s4_measures(ReactiveSettings::default());
    eprintln!(
        "S4 plain:    peak {p0:.3} m, within 0.2 m after {b0:.2} s, mean last 10 s {m0:.3} m, min sep {s0:.3}"
    );
    eprintln!(
        "S4 improved: peak {p1:.3} m, within 0.2 m after {b1:.2} s, mean last 10 s {m1:.3} m, min sep {s1:.3}"
    );
    assert!(p1 < p0 && b1 < b0 && m1 < m0);
    assert!(s0 > 0.5 && s1 > 0.5);
}
