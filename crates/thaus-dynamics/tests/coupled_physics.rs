//! Physical properties of the coupled model: energy, frames (E1), damping (E2), the
//! steady surge speed, RK4 accuracy and yaw wrapping; the energy properties also for
//! random valid hulls with linear damping.

mod support;

use std::f64::consts::{FRAC_PI_2, PI};

use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use thaus_core::testing::{assert_close, is_close};
use thaus_dynamics::VehicleParams;
use thaus_dynamics::coupled::{CoupledModel, Input, State};

/// Velocities in the operating envelope and somewhat beyond: the input limits give
/// steady speeds of 0.85 m/s (surge), 2.0 m/s (sway) and 2.9 rad/s (yaw).
fn envelope_state() -> impl Strategy<Value = State> {
    (
        -10.0..10.0f64,
        -10.0..10.0f64,
        -PI..PI,
        -1.5..1.5f64,
        -2.5..2.5f64,
        -3.5..3.5f64,
    )
        .prop_map(|(x, y, psi, u, v, r)| State::new(x, y, psi, u, v, r))
}

fn input() -> impl Strategy<Value = Input> {
    (-30.0..30.0f64, -30.0..30.0f64, -3.0..3.0f64).prop_map(|(a, b, c)| Input::new(a, b, c))
}

/// The power balance of the module docs: νᵀMν̇ = damping power + νᵀτ, with the
/// Coriolis terms contributing nothing.
fn power_balance(model: &CoupledModel, x: &State, tau: &Input) -> (f64, f64) {
    let p = model.params();
    let md = p.mass_diagonal();
    let f = model.derivative(x, tau);
    let (u, v, r) = (x[3], x[4], x[5]);
    let de_dt = md[0] * u * f[3] + md[1] * v * f[4] + md[2] * r * f[5];
    let damping = p.x_uu * u.abs() * u * u
        + p.y_vv * v.abs() * v * v
        + p.n_rr * r.abs() * r * r
        + p.x_u * u * u
        + p.y_v * v * v
        + p.n_r * r * r;
    (de_dt, damping + u * tau[0] + v * tau[1] + r * tau[2])
}

proptest! {
    #[test]
    fn continuous_energy_rate_is_damping_plus_input_power(
        p in support::hull(),
        x in envelope_state(),
        tau in input(),
    ) {
        let model = CoupledModel::new(p, 0.25, 1).unwrap();
        let (de_dt, expected) = power_balance(&model, &x, &tau);
        // Scale of the individual terms, for a rounding tolerance on their cancellation.
        let md = model.params().mass_diagonal();
        let speed = x.fixed_rows::<3>(3).amax();
        let scale = md.amax() * (speed.powi(3) + speed.powi(2)) + 30.0 * 3.5;
        prop_assert!(is_close(expected, de_dt, 0.0, 1e-13 * scale), "{de_dt} vs {expected}");
        let (de_dt0, damping) = power_balance(&model, &x, &Input::zeros());
        prop_assert!(damping <= 0.0);
        prop_assert!(de_dt0 <= 1e-13 * scale, "dE/dt = {de_dt0} > 0 with zero input");
    }

    #[test]
    fn discrete_step_never_adds_kinetic_energy(x in envelope_state(), substeps in 1usize..=3) {
        let model = CoupledModel::new(VehicleParams::table_iv(), 0.25, substeps).unwrap();
        let e0 = model.kinetic_energy(&x);
        let e1 = model.kinetic_energy(&model.step(&x, &Input::zeros()));
        // Allow only floating-point rounding of the energy itself.
        prop_assert!(e1 <= e0 * (1.0 + 8.0 * f64::EPSILON), "E: {e0} -> {e1}");
    }

    /// With no thrust (and no current) the kinetic energy ½νᵀMν never increases along a
    /// coast of 40 steps, for any valid hull. The substeps resolve the hull's stiffest
    /// damping (h·rate ≤ 0.5, well inside RK4's stability interval [−2.78, 0]).
    #[test]
    fn kinetic_energy_never_increases_along_a_coast_for_any_hull(
        p in support::hull(),
        x0 in envelope_state(),
    ) {
        let dt = 0.25;
        let substeps = ((dt * support::damping_rate(&p, 3.5) / 0.5).ceil() as usize).max(1);
        let model = CoupledModel::new(p, dt, substeps).unwrap();
        let mut x = x0;
        let mut e = model.kinetic_energy(&x);
        for k in 0..40 {
            x = model.step(&x, &Input::zeros());
            let e1 = model.kinetic_energy(&x);
            prop_assert!(e1 <= e * (1.0 + 8.0 * f64::EPSILON), "step {k}: E {e} -> {e1}");
            e = e1;
        }
        // Any damping at all makes it strictly smaller after the coast.
        let damped = [p.x_uu, p.y_vv, p.n_rr, p.x_u, p.y_v, p.n_r].iter().all(|d| *d < 0.0);
        if damped && model.kinetic_energy(&x0) > 1e-6 {
            prop_assert!(e < model.kinetic_energy(&x0));
        }
    }

    #[test]
    fn yaw_stays_wrapped(
        psi0 in -50.0..50.0f64,
        r0 in -10.0..10.0f64,
        n in -3.0..3.0f64,
        u0 in -1.0..1.0f64,
        v0 in -2.0..2.0f64,
        seed in any::<u64>(),
    ) {
        let model = CoupledModel::reference();
        let tau = Input::new(5.0, -3.0, n);
        let mut x = State::new(0.0, 0.0, psi0, u0, v0, r0);
        let mut noisy = x;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for _ in 0..300 {
            x = model.step(&x, &tau);
            noisy = model.step_noisy(&noisy, &tau, &mut rng);
            prop_assert!((-PI..PI).contains(&x[2]), "ψ = {}", x[2]);
            prop_assert!((-PI..PI).contains(&noisy[2]), "noisy ψ = {}", noisy[2]);
        }
    }
}

#[test]
fn energy_stays_finite_and_decays_over_a_long_coast() {
    let model = CoupledModel::reference();
    let mut x = State::new(0.0, 0.0, 0.3, 1.2, -2.0, 3.0);
    let mut e = model.kinetic_energy(&x);
    for _ in 0..400 {
        x = model.step(&x, &Input::zeros());
        let e1 = model.kinetic_energy(&x);
        assert!(e1 <= e, "{e} -> {e1}");
        e = e1;
    }
    assert!(e < 1e-2 * model.kinetic_energy(&State::new(0.0, 0.0, 0.0, 1.2, -2.0, 3.0)));
}

/// Erratum E1: with ψ = +90° (east), forward surge moves the vehicle toward +y.
#[test]
fn pure_surge_at_plus_90_degrees_moves_toward_plus_y() {
    let model = CoupledModel::reference();
    let mut x = State::new(0.0, 0.0, FRAC_PI_2, 0.5, 0.0, 0.0);
    let mut last_y = 0.0;
    for _ in 0..20 {
        x = model.step(&x, &Input::new(10.0, 0.0, 0.0));
        assert!(x[1] > last_y, "y = {} did not increase", x[1]);
        last_y = x[1];
        assert!(x[0].abs() < 1e-12, "x drifted to {}", x[0]);
        assert_eq!(x[2], FRAC_PI_2);
    }
    // Mirror cases of the same frame: −90° goes to −y, heading 0 to +x, and
    // starboard sway (v > 0) at heading 0 goes to +y (east).
    let west = model.step(
        &State::new(0.0, 0.0, -FRAC_PI_2, 0.5, 0.0, 0.0),
        &Input::zeros(),
    );
    assert!(west[1] < -0.05 && west[0].abs() < 1e-12);
    let north = model.step(&State::new(0.0, 0.0, 0.0, 0.5, 0.0, 0.0), &Input::zeros());
    assert!(north[0] > 0.05 && north[1] == 0.0);
    let sway = model.step(&State::new(0.0, 0.0, 0.0, 0.0, 0.5, 0.0), &Input::zeros());
    assert!(sway[1] > 0.05 && sway[0] == 0.0);
}

/// Erratum E2: under constant thrust the surge speed settles where
/// X_{u|u|}|u|u + X = 0, i.e. |u| = √(|X|/−X_{u|u|}), with the sign of X.
#[test]
fn steady_surge_speed_is_sqrt_of_thrust_over_damping() {
    let model = CoupledModel::reference();
    let x_uu = model.params().x_uu;
    for thrust in [5.0, 20.0, 30.0, -20.0] {
        let mut x = State::zeros();
        // 100 s: over 50 time constants of the linearised surge dynamics at these speeds.
        for _ in 0..400 {
            x = model.step(&x, &Input::new(thrust, 0.0, 0.0));
        }
        let expected = thrust.signum() * (thrust.abs() / -x_uu).sqrt();
        assert_close(expected, x[3], 1e-6, 0.0);
        assert_eq!((x[1], x[2], x[4], x[5]), (0.0, 0.0, 0.0, 0.0));
    }
}

/// With linear and quadratic damping the steady surge speed solves
/// X_{u|u|}|u|u + X_u u + X = 0: for X > 0, u = (−X_u − √(X_u² − 4X_{u|u|}X))/(2X_{u|u|});
/// and a purely linear hull settles at −X/X_u.
#[test]
fn steady_surge_speed_with_linear_damping_solves_the_quadratic() {
    let base = VehicleParams::table_iv();
    for (x_uu, x_u) in [(base.x_uu, -12.0), (0.0, -12.0), (base.x_uu * 0.8, -30.0)] {
        let p = VehicleParams { x_uu, x_u, ..base };
        let model = CoupledModel::new(p, 0.25, 2).unwrap();
        for thrust in [5.0, 30.0, -20.0] {
            let mut x = State::zeros();
            for _ in 0..800 {
                x = model.step(&x, &Input::new(thrust, 0.0, 0.0));
            }
            let f = thrust.abs();
            let speed = if x_uu == 0.0 {
                -f / x_u
            } else {
                (-x_u - (x_u * x_u - 4.0 * x_uu * f).sqrt()) / (2.0 * x_uu)
            };
            assert_close(thrust.signum() * speed, x[3], 1e-6, 0.0);
        }
    }
}

/// Steady yaw rate under the moment limit, the analogue for the yaw axis.
#[test]
fn steady_yaw_rate_is_sqrt_of_moment_over_damping() {
    let model = CoupledModel::reference();
    let mut x = State::zeros();
    for _ in 0..400 {
        x = model.step(&x, &Input::new(0.0, 0.0, 3.0));
    }
    assert_close((3.0 / -model.params().n_rr).sqrt(), x[5], 1e-6, 0.0);
}

/// RK4 is fourth order: halving h cuts the error of a fixed step about 16-fold. The
/// trajectory keeps u, v, r away from zero: f is only C¹ where a velocity crosses zero
/// (|u|u), and there the observed order drops.
#[test]
fn rk4_substeps_converge_at_fourth_order() {
    let p = VehicleParams::table_iv();
    let x = State::new(0.0, 0.0, 0.4, 0.6, 0.5, 0.8);
    let tau = Input::new(20.0, 10.0, 1.0);
    let reference = CoupledModel::new(p, 0.5, 512).unwrap().step(&x, &tau);
    let err = |n: usize| (CoupledModel::new(p, 0.5, n).unwrap().step(&x, &tau) - reference).amax();
    // At 64 substeps the error (about 3e-11) is still far above rounding.
    for n in [4, 8, 16, 32] {
        let ratio = err(n) / err(2 * n);
        assert!(
            (14.0..18.0).contains(&ratio),
            "error ratio {ratio} at {n} substeps"
        );
    }
}

/// Yaw enters only through sin and cos, so a step from ψ and from ψ + 2πk agree.
#[test]
fn step_is_periodic_in_yaw() {
    let model = CoupledModel::reference();
    let tau = Input::new(3.0, 4.0, -1.0);
    let x = State::new(1.0, 2.0, -3.1, 0.3, 0.2, -1.0);
    let base = model.step(&x, &tau);
    for k in [-3.0, 1.0, 7.0] {
        let mut shifted = x;
        shifted[2] += 2.0 * PI * k;
        let s = model.step(&shifted, &tau);
        assert!((s - base).amax() < 1e-12, "k = {k}: {s} vs {base}");
    }
}

#[test]
fn saturation_clamps_each_component() {
    let model = CoupledModel::reference();
    let sat = model.saturate(&Input::new(100.0, -31.0, 2.0));
    assert_eq!(sat, Input::new(30.0, -30.0, 2.0));
    let tight = model.with_tau_max(Input::new(1.0, 2.0, 0.5)).unwrap();
    assert_eq!(
        tight.saturate(&Input::new(-5.0, 1.5, 9.0)),
        Input::new(-1.0, 1.5, 0.5)
    );
    // step_noisy applies the limits, step does not.
    let quiet = model
        .with_process_noise(nalgebra::Matrix6::zeros())
        .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let big = Input::new(300.0, 0.0, 0.0);
    assert_eq!(
        quiet.step_noisy(&State::zeros(), &big, &mut rng),
        quiet.step(&State::zeros(), &model.saturate(&big))
    );
    assert!(
        quiet.step(&State::zeros(), &big)[3]
            > quiet.step(&State::zeros(), &model.saturate(&big))[3]
    );
}

/// With zero thrust in a current the vehicle drifts to the current's velocity over
/// ground: ν_r → 0 (linear damping: exponentially; Table IV, quadratic only: as 1/t).
#[test]
fn with_zero_thrust_the_vehicle_drifts_to_the_current() {
    let vc = nalgebra::Vector2::new(0.2, -0.15);
    let linear = thaus_dynamics::VehicleParams {
        x_u: -10.0,
        y_v: -10.0,
        n_r: -1.0,
        ..thaus_dynamics::VehicleParams::table_iv()
    };
    for (p, seconds, tol) in [
        (linear, 60.0, 1e-6),
        (thaus_dynamics::VehicleParams::table_iv(), 600.0, 5e-3),
    ] {
        let m = CoupledModel::new(p, 0.25, 1)
            .unwrap()
            .with_current(vc)
            .unwrap();
        // From rest over ground, heading 40°.
        let mut x = State::new(0.0, 0.0, 0.7, 0.0, 0.0, 0.0);
        let mut e = m.relative_kinetic_energy(&x);
        for _ in 0..(seconds / 0.25) as usize {
            x = m.step_over_ground(&x, &Input::zeros());
            let e1 = m.relative_kinetic_energy(&x);
            assert!(e1 <= e * (1.0 + 1e-12) + 1e-15, "energy rose {e} → {e1}");
            e = e1;
        }
        let (s, c) = x[2].sin_cos();
        let ground = nalgebra::Vector2::new(c * x[3] - s * x[4], s * x[3] + c * x[4]);
        assert!((ground - vc).amax() < tol, "{ground} vs {vc}");
    }
}
