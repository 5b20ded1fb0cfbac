//! Bad input to the coupled model returns typed errors naming the field and the value.

use nalgebra::Matrix6;
use thaus_core::InputError;
use thaus_dynamics::DynamicsError;
use thaus_dynamics::coupled::{CoupledModel, Input, VehicleParams};

fn input_error(r: Result<CoupledModel, DynamicsError>) -> InputError {
    match r {
        Err(DynamicsError::Input(e)) => e,
        other => panic!("expected an input error, got {other:?}"),
    }
}

fn new(p: VehicleParams) -> InputError {
    input_error(CoupledModel::new(p, 0.25, 1))
}

#[test]
fn table_iv_is_valid() {
    assert_eq!(VehicleParams::default(), VehicleParams::table_iv());
    VehicleParams::table_iv().validate().unwrap();
}

#[test]
fn nan_or_negative_mass_is_rejected() {
    let e = new(VehicleParams {
        m: f64::NAN,
        ..Default::default()
    });
    assert!(matches!(&e, InputError::NotFinite { field, value } if field == "m" && value.is_nan()));
    let e = new(VehicleParams {
        m: -1.0,
        ..Default::default()
    });
    assert!(
        matches!(&e, InputError::OutOfRange { field, value, .. } if field == "m" && *value == -1.0)
    );
    assert!(e.to_string().contains("m = -1"), "{e}");
    let e = new(VehicleParams {
        iz: 0.0,
        ..Default::default()
    });
    assert!(matches!(&e, InputError::OutOfRange { field, .. } if field == "iz"));
}

#[test]
fn non_positive_definite_mass_matrix_is_rejected() {
    // X_u̇ ≥ m makes M₁₁ = m − X_u̇ ≤ 0.
    let e = new(VehicleParams {
        x_udot: 20.9,
        ..Default::default()
    });
    assert!(
        matches!(&e, InputError::OutOfRange { field, value, .. } if field == "x_udot" && *value == 20.9)
    );
    assert!(e.to_string().contains("x_udot = 20.9"), "{e}");
    let e = new(VehicleParams {
        y_vdot: 25.0,
        ..Default::default()
    });
    assert!(matches!(&e, InputError::OutOfRange { field, .. } if field == "y_vdot"));
    let e = new(VehicleParams {
        n_rdot: 1.0,
        ..Default::default()
    });
    assert!(
        matches!(&e, InputError::OutOfRange { field, value, .. } if field == "n_rdot" && *value == 1.0)
    );
    let e = new(VehicleParams {
        x_udot: f64::INFINITY,
        ..Default::default()
    });
    assert!(matches!(&e, InputError::NotFinite { field, .. } if field == "x_udot"));
}

#[test]
fn damping_that_adds_energy_is_rejected() {
    let e = new(VehicleParams {
        x_uu: 41.34,
        ..Default::default()
    });
    assert!(
        matches!(&e, InputError::OutOfRange { field, value, .. } if field == "x_uu" && *value == 41.34)
    );
    let e = new(VehicleParams {
        n_rr: f64::NAN,
        ..Default::default()
    });
    assert!(matches!(&e, InputError::NotFinite { field, .. } if field == "n_rr"));
    // Linear damping of the wrong sign too, each named with its value.
    for (field, p) in [
        (
            "x_u",
            VehicleParams {
                x_u: 2.5,
                ..Default::default()
            },
        ),
        (
            "y_v",
            VehicleParams {
                y_v: 2.5,
                ..Default::default()
            },
        ),
        (
            "n_r",
            VehicleParams {
                n_r: 2.5,
                ..Default::default()
            },
        ),
    ] {
        let e = new(p);
        assert!(
            matches!(&e, InputError::OutOfRange { field: f, value, .. } if f == field && *value == 2.5),
            "{e}"
        );
        assert!(e.to_string().contains(&format!("{field} = 2.5")), "{e}");
        assert!(e.to_string().contains("oppose motion"), "{e}");
    }
    let e = new(VehicleParams {
        y_v: f64::NEG_INFINITY,
        ..Default::default()
    });
    assert!(matches!(&e, InputError::NotFinite { field, .. } if field == "y_v"));
    // Zero damping is allowed (an ideal fluid).
    assert!(
        CoupledModel::new(
            VehicleParams {
                y_vv: 0.0,
                ..Default::default()
            },
            0.25,
            1
        )
        .is_ok()
    );
}

#[test]
fn bad_step_or_substeps_is_rejected() {
    let p = VehicleParams::table_iv();
    for dt in [0.0, -0.25, f64::NAN, f64::INFINITY] {
        let e = input_error(CoupledModel::new(p, dt, 1));
        match &e {
            InputError::OutOfRange { field, .. } | InputError::NotFinite { field, .. } => {
                assert_eq!(field, "dt")
            }
            other => panic!("dt = {dt}: {other:?}"),
        }
        assert!(e.to_string().starts_with("dt = "), "{e}");
    }
    let e = input_error(CoupledModel::new(p, 0.25, 0));
    assert!(
        matches!(&e, InputError::OutOfRange { field, value, .. } if field == "substeps" && *value == 0.0)
    );
}

#[test]
fn bad_process_noise_is_rejected() {
    let model = CoupledModel::reference();
    let mut w = Matrix6::identity() * 0.01;
    w[(4, 4)] = -1e-3;
    let e = input_error(model.with_process_noise(w));
    assert!(
        matches!(&e, InputError::NotPositive { field, .. } if field == "process_noise"),
        "{e:?}"
    );
    let mut asym = Matrix6::identity();
    asym[(0, 1)] = 0.5;
    let e = input_error(model.with_process_noise(asym));
    assert!(
        matches!(&e, InputError::NotSymmetric { field, row: 0, col: 1, .. } if field == "process_noise")
    );
    let mut nan = Matrix6::identity();
    nan[(2, 2)] = f64::NAN;
    assert!(matches!(
        input_error(model.with_process_noise(nan)),
        InputError::NotFinite { .. }
    ));
}

#[test]
fn bad_input_limits_are_rejected() {
    let model = CoupledModel::reference();
    let e = input_error(model.with_tau_max(Input::new(30.0, -1.0, 3.0)));
    assert!(
        matches!(&e, InputError::OutOfRange { field, value, .. } if field == "tau_max[1]" && *value == -1.0)
    );
    let e = input_error(model.with_tau_max(Input::new(30.0, 30.0, f64::NAN)));
    assert!(matches!(&e, InputError::NotFinite { field, .. } if field == "tau_max[2]"));
}
