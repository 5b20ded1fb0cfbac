//! Random valid hulls for the property tests of the coupled model.

use proptest::prelude::*;
use thaus_dynamics::VehicleParams;

/// A linear damping coefficient in [`lo`, 0]: zero in about a quarter of the cases (the
/// quadratic-only hull of the paper), otherwise uniform.
fn linear(lo: f64) -> impl Strategy<Value = f64> {
    prop_oneof![1 => Just(0.0), 3 => lo..0.0f64]
}

/// A valid hull: every Table IV coefficient scaled by a factor in [0.5, 1.5] (added mass
/// and quadratic damping in [0, 1.5], so that zero added mass and an undamped axis occur
/// too), with linear damping up to about one effective mass per second on each axis
/// (zero in some cases). Every hull drawn passes [`VehicleParams::validate`].
pub fn hull() -> impl Strategy<Value = VehicleParams> {
    let t = VehicleParams::table_iv();
    (
        (0.5..1.5f64, 0.5..1.5f64),
        (0.0..1.5f64, 0.0..1.5f64, 0.0..1.5f64),
        (0.0..1.5f64, 0.0..1.5f64, 0.0..1.5f64),
        (linear(-40.0), linear(-40.0), linear(-2.0)),
    )
        .prop_map(
            move |((m, iz), (xa, ya, na), (xq, yq, nq), (x_u, y_v, n_r))| {
                let p = VehicleParams {
                    m: t.m * m,
                    iz: t.iz * iz,
                    x_udot: t.x_udot * xa,
                    y_vdot: t.y_vdot * ya,
                    n_rdot: t.n_rdot * na,
                    x_uu: t.x_uu * xq,
                    y_vv: t.y_vv * yq,
                    n_rr: t.n_rr * nq,
                    x_u,
                    y_v,
                    n_r,
                };
                p.validate().expect("the strategy draws valid hulls");
                p
            },
        )
}

/// The largest damping rate |∂ν̇ⱼ/∂νⱼ| of `p` over velocities up to `speed` (m/s and
/// rad/s alike): the stiffness an explicit step must resolve.
#[allow(dead_code)] // used by coupled_physics only
pub fn damping_rate(p: &VehicleParams, speed: f64) -> f64 {
    let md = p.mass_diagonal();
    let quadratic = [p.x_uu, p.y_vv, p.n_rr];
    let linear = [p.x_u, p.y_v, p.n_r];
    (0..3)
        .map(|j| (2.0 * quadratic[j].abs() * speed + linear[j].abs()) / md[j])
        .fold(0.0, f64::max)
}
