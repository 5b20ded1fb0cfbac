//! The exact Jacobians of the coupled model agree with central finite differences, for
//! Table IV and for random valid hulls with linear damping.

mod support;

use nalgebra::{Matrix6, Matrix6x3};
use proptest::prelude::*;
use thaus_core::angle;
use thaus_core::testing::is_close;
use thaus_dynamics::VehicleParams;
use thaus_dynamics::coupled::{CoupledModel, Input, State};

/// Central-difference step. With |x| ≤ 5 the round-off of the quotient is about
/// ε·5/(2·1e-5) ≈ 6e-11 and the truncation h²/6·f‴ about 2e-11, far below the tolerance.
const FD_STEP: f64 = 1e-5;
/// Relative tolerance of the issue, and an absolute floor for entries near zero that is
/// ten times the finite-difference noise above.
const REL: f64 = 1e-6;
const ABS: f64 = 1e-9;

/// A velocity component bounded away from zero, so that the kink of |·|·(·) in the
/// damping (where the second derivative jumps) is never inside the stencil.
fn speed(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    (lo..hi, any::<bool>()).prop_map(|(s, neg)| if neg { -s } else { s })
}

fn state() -> impl Strategy<Value = State> {
    (
        -5.0..5.0f64,
        -5.0..5.0f64,
        -4.0..4.0f64, // also slightly outside [−π, π): inputs need not be wrapped
        speed(0.05, 1.5),
        speed(0.05, 2.5),
        speed(0.05, 3.0),
    )
        .prop_map(|(x, y, psi, u, v, r)| State::new(x, y, psi, u, v, r))
}

fn input() -> impl Strategy<Value = Input> {
    (-35.0..35.0f64, -35.0..35.0f64, -3.5..3.5f64).prop_map(|(a, b, c)| Input::new(a, b, c))
}

/// Difference of two states with the yaw difference wrapped.
fn state_diff(a: &State, b: &State) -> State {
    let mut d = a - b;
    d[2] = angle::diff(a[2], b[2]);
    d
}

fn fd_step_jacobians(
    model: &CoupledModel,
    x: &State,
    tau: &Input,
) -> (Matrix6<f64>, Matrix6x3<f64>) {
    let mut a = Matrix6::zeros();
    for j in 0..6 {
        let mut e = State::zeros();
        e[j] = FD_STEP;
        let d = state_diff(&model.step(&(x + e), tau), &model.step(&(x - e), tau));
        a.set_column(j, &(d / (2.0 * FD_STEP)));
    }
    let mut b = Matrix6x3::zeros();
    for j in 0..3 {
        let mut e = Input::zeros();
        e[j] = FD_STEP;
        let d = state_diff(&model.step(x, &(tau + e)), &model.step(x, &(tau - e)));
        b.set_column(j, &(d / (2.0 * FD_STEP)));
    }
    (a, b)
}

fn check<const C: usize>(
    name: &str,
    exact: &nalgebra::SMatrix<f64, 6, C>,
    fd: &nalgebra::SMatrix<f64, 6, C>,
) -> Result<(), TestCaseError> {
    for i in 0..6 {
        for j in 0..C {
            prop_assert!(
                is_close(fd[(i, j)], exact[(i, j)], REL, ABS),
                "{name}[({i}, {j})]: exact {:e}, finite difference {:e}",
                exact[(i, j)],
                fd[(i, j)]
            );
        }
    }
    Ok(())
}

proptest! {
    #[test]
    fn step_jacobians_match_central_differences(
        x in state(),
        tau in input(),
        dt in 0.05..0.5f64,
        substeps in 1usize..=4,
    ) {
        let model = CoupledModel::new(VehicleParams::table_iv(), dt, substeps).unwrap();
        let (next, a, b) = model.step_with_jacobians(&x, &tau);
        prop_assert_eq!(next, model.step(&x, &tau));
        let (a_fd, b_fd) = fd_step_jacobians(&model, &x, &tau);
        check("A", &a, &a_fd)?;
        check("B", &b, &b_fd)?;
    }

    /// The same over random valid hulls (linear damping included): nothing in the exact
    /// Jacobians is specific to Table IV.
    #[test]
    fn step_jacobians_match_central_differences_for_any_hull(
        p in support::hull(),
        x in state(),
        tau in input(),
        dt in 0.05..0.5f64,
        substeps in 1usize..=4,
    ) {
        let model = CoupledModel::new(p, dt, substeps).unwrap();
        let (next, a, b) = model.step_with_jacobians(&x, &tau);
        prop_assert_eq!(next, model.step(&x, &tau));
        let (a_fd, b_fd) = fd_step_jacobians(&model, &x, &tau);
        check("A", &a, &a_fd)?;
        check("B", &b, &b_fd)?;
    }

    #[test]
    fn continuous_jacobians_match_central_differences(
        p in support::hull(),
        x in state(),
        tau in input(),
    ) {
        let model = CoupledModel::new(p, 0.25, 1).unwrap();
        let (fx, fu) = model.derivative_jacobians(&x, &tau);
        let mut fx_fd = Matrix6::zeros();
        for j in 0..6 {
            let mut e = State::zeros();
            e[j] = FD_STEP;
            let d = model.derivative(&(x + e), &tau) - model.derivative(&(x - e), &tau);
            fx_fd.set_column(j, &(d / (2.0 * FD_STEP)));
        }
        let mut fu_fd = Matrix6x3::zeros();
        for j in 0..3 {
            let mut e = Input::zeros();
            e[j] = FD_STEP;
            let d = model.derivative(&x, &(tau + e)) - model.derivative(&x, &(tau - e));
            fu_fd.set_column(j, &(d / (2.0 * FD_STEP)));
        }
        check("F_x", &fx, &fx_fd)?;
        check("F_u", &fu, &fu_fd)?;
    }
}

/// Two substeps of dt/2 are the composition of two one-substep maps, so their
/// Jacobians must obey the chain rule A = A₂A₁, B = A₂B₁ + B₂ (to rounding).
#[test]
fn substep_jacobians_obey_the_chain_rule() {
    let p = VehicleParams::table_iv();
    let two = CoupledModel::new(p, 0.25, 2).unwrap();
    let half = CoupledModel::new(p, 0.125, 1).unwrap();
    let x = State::new(1.0, -2.0, 3.0, -0.6, 1.1, -2.2);
    let tau = Input::new(-12.0, 25.0, 1.7);
    let (x2, a, b) = two.step_with_jacobians(&x, &tau);
    let (x1, a1, b1) = half.step_with_jacobians(&x, &tau);
    let (x12, a2, b2) = half.step_with_jacobians(&x1, &tau);
    assert!(state_diff(&x2, &x12).amax() < 1e-12);
    assert!((a - a2 * a1).amax() < 1e-12);
    assert!((b - (a2 * b1 + b2)).amax() < 1e-12);
}

/// At rest with no input nothing moves, and the Jacobian is that of the linearised
/// model at rest: positions driven by velocities only.
#[test]
fn jacobian_at_rest_has_no_damping_or_coriolis() {
    let model = CoupledModel::reference();
    let (x1, a, b) = model.step_with_jacobians(&State::zeros(), &Input::zeros());
    assert_eq!(x1, State::zeros());
    // ∂u/∂u = 1 exactly: no damping at zero speed, no Coriolis coupling.
    for i in 3..6 {
        assert_eq!(a[(i, i)], 1.0);
    }
    let m11 = VehicleParams::table_iv().mass_diagonal()[0];
    assert!(is_close(0.25 / m11, b[(3, 0)], 1e-14, 0.0));
    assert!(is_close(0.25 * 0.25 / (2.0 * m11), b[(0, 0)], 1e-14, 0.0));
}

/// Linear damping enters the diagonal of ∂ν̇/∂ν as D/M at any speed, also at rest where
/// the quadratic terms vanish: there the one-step Jacobian of a linear hull is that of
/// the linear system ν̇ = (D/M)ν under RK4, (1 + z + z²/2 + z³/6 + z⁴/24), z = h·D/M.
#[test]
fn linear_damping_at_rest_gives_the_rk4_amplification() {
    let p = VehicleParams {
        x_u: -8.0,
        y_v: -3.0,
        n_r: -0.5,
        ..VehicleParams::table_iv()
    };
    let model = CoupledModel::new(p, 0.25, 1).unwrap();
    let (x1, a, _) = model.step_with_jacobians(&State::zeros(), &Input::zeros());
    assert_eq!(x1, State::zeros());
    let md = p.mass_diagonal();
    for (j, d) in [p.x_u, p.y_v, p.n_r].into_iter().enumerate() {
        let z = 0.25 * d / md[j];
        let rk4 = 1.0 + z + z * z / 2.0 + z.powi(3) / 6.0 + z.powi(4) / 24.0;
        assert!(is_close(rk4, a[(3 + j, 3 + j)], 1e-14, 0.0), "axis {j}");
    }
    // Table IV has none: the same entries are exactly 1 (jacobian_at_rest_… above).
    let (_, a_iv, _) =
        CoupledModel::reference().step_with_jacobians(&State::zeros(), &Input::zeros());
    assert_eq!(a_iv[(3, 3)], 1.0);
}

/// A water current of up to 0.6 m/s in any direction.
fn current() -> impl Strategy<Value = nalgebra::Vector2<f64>> {
    (0.0..0.6f64, -4.0..4.0f64).prop_map(|(s, d)| nalgebra::Vector2::new(s * d.cos(), s * d.sin()))
}

/// ∂f/∂v_c by central differences of `f` at `c`.
fn fd_current(
    c: &nalgebra::Vector2<f64>,
    f: impl Fn(&nalgebra::Vector2<f64>) -> State,
) -> nalgebra::Matrix6x2<f64> {
    let mut out = nalgebra::Matrix6x2::zeros();
    for j in 0..2 {
        let mut e = nalgebra::Vector2::zeros();
        e[j] = FD_STEP;
        let d = state_diff(&f(&(c + e)), &f(&(c - e)));
        out.set_column(j, &(d / (2.0 * FD_STEP)));
    }
    out
}

proptest! {
    /// In a current, with water-relative velocities: the step is the still-water step
    /// plus the drift v_c·dt, A and B are the still-water ones, and A, B and
    /// ∂f_d/∂v_c = (dt·I; 0) agree with central differences, for any valid hull.
    #[test]
    fn water_relative_jacobians_with_a_current_match_central_differences(
        p in support::hull(),
        x in state(),
        tau in input(),
        c in current(),
        dt in 0.05..0.5f64,
        substeps in 1usize..=3,
    ) {
        let still = CoupledModel::new(p, dt, substeps).unwrap();
        let model = still.with_current(c).unwrap();
        let (next, a, b) = model.step_with_jacobians(&x, &tau);
        prop_assert_eq!(next, model.step(&x, &tau));
        let (s_next, s_a, s_b) = still.step_with_jacobians(&x, &tau);
        prop_assert_eq!((a, b), (s_a, s_b));
        prop_assert!((next[0] - s_next[0] - c.x * dt).abs() < 1e-12);
        prop_assert!((next[1] - s_next[1] - c.y * dt).abs() < 1e-12);
        let (a_fd, b_fd) = fd_step_jacobians(&model, &x, &tau);
        check("A", &a, &a_fd)?;
        check("B", &b, &b_fd)?;
        let c_fd = fd_current(&c, |v| still.with_current(*v).unwrap().step(&x, &tau));
        check("C", &model.current_jacobian(), &c_fd)?;
    }

    /// The truth's form, velocities over ground: its exact A, B and C = ∂/∂v_c agree
    /// with central differences, with and without a current, for any valid hull. The
    /// state is drawn water-relative (its speeds away from the kink of |·|·(·)).
    #[test]
    fn over_ground_jacobians_match_central_differences(
        p in support::hull(),
        xr in state(),
        tau in input(),
        c in prop_oneof![1 => Just(nalgebra::Vector2::zeros()), 3 => current()],
        dt in 0.05..0.5f64,
        substeps in 1usize..=3,
    ) {
        let still = CoupledModel::new(p, dt, substeps).unwrap();
        let model = still.with_current(c).unwrap();
        let x = model.over_ground(&xr);
        let (next, a, b, cj) = model.step_over_ground_with_jacobians(&x, &tau);
        prop_assert!(state_diff(&next, &model.step_over_ground(&x, &tau)).amax() < 1e-12);
        let mut a_fd = Matrix6::zeros();
        for j in 0..6 {
            let mut e = State::zeros();
            e[j] = FD_STEP;
            let d = state_diff(
                &model.step_over_ground(&(x + e), &tau),
                &model.step_over_ground(&(x - e), &tau),
            );
            a_fd.set_column(j, &(d / (2.0 * FD_STEP)));
        }
        let mut b_fd = Matrix6x3::zeros();
        for j in 0..3 {
            let mut e = Input::zeros();
            e[j] = FD_STEP;
            let d = state_diff(
                &model.step_over_ground(&x, &(tau + e)),
                &model.step_over_ground(&x, &(tau - e)),
            );
            b_fd.set_column(j, &(d / (2.0 * FD_STEP)));
        }
        check("A", &a, &a_fd)?;
        check("B", &b, &b_fd)?;
        let c_fd = fd_current(&c, |v| still.with_current(*v).unwrap().step_over_ground(&x, &tau));
        check("C", &cj, &c_fd)?;
    }
}

/// Still water is bit for bit the model without a current.
#[test]
fn a_zero_current_changes_nothing() {
    let m = CoupledModel::reference();
    let z = m.with_current(nalgebra::Vector2::zeros()).unwrap();
    let x = State::new(0.3, -0.2, 2.1, 0.4, -0.7, 1.3);
    let tau = Input::new(13.0, -20.0, 1.5);
    assert_eq!(
        m.step_with_jacobians(&x, &tau),
        z.step_with_jacobians(&x, &tau)
    );
    assert_eq!(m.step(&x, &tau), z.step_over_ground(&x, &tau));
    assert!(
        m.with_current(nalgebra::Vector2::new(f64::NAN, 0.0))
            .unwrap_err()
            .to_string()
            .contains("current[0]")
    );
}
