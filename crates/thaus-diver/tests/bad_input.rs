//! Every constructor rejects bad input with a typed error naming the field and value.

use nalgebra::{Matrix2, Vector2};
use thaus_core::InputError;
use thaus_diver::{ConstantVelocity, DiverError, DiverNoise, GoalDirected, GoalParams, Stationary};

fn input(e: DiverError) -> InputError {
    match e {
        DiverError::Input(i) => i,
        other => panic!("expected an input error, got {other:?}"),
    }
}

fn assert_out_of_range(e: DiverError, field: &str, value: f64) {
    let text = e.to_string();
    match input(e) {
        InputError::OutOfRange {
            field: f, value: v, ..
        } => {
            assert_eq!(f, field);
            assert_eq!(v.to_bits(), value.to_bits());
        }
        other => panic!("expected OutOfRange for {field}, got {other:?}"),
    }
    assert!(
        text.contains(field) && text.contains(&value.to_string()),
        "{text}"
    );
}

fn assert_not_finite(e: DiverError, field: &str) {
    let text = e.to_string();
    assert!(
        matches!(input(e), InputError::NotFinite { field: f, .. } if f == field),
        "{text}"
    );
    assert!(text.contains(field), "{text}");
}

fn assert_not_positive(e: DiverError, field: &str, kind: &str) {
    let text = e.to_string();
    assert!(
        matches!(input(e), InputError::NotPositive { field: f, kind: k, .. } if f == field && k == kind),
        "{text}"
    );
}

#[test]
fn dt_must_be_positive_and_finite() {
    for dt in [0.0, -0.25] {
        assert_out_of_range(ConstantVelocity::reference(dt).unwrap_err(), "diver.dt", dt);
        assert_out_of_range(Stationary::reference(dt).unwrap_err(), "diver.dt", dt);
        assert_out_of_range(
            GoalDirected::reference(dt, Vector2::zeros()).unwrap_err(),
            "diver.dt",
            dt,
        );
    }
    for dt in [f64::NAN, f64::INFINITY] {
        assert_not_finite(ConstantVelocity::reference(dt).unwrap_err(), "diver.dt");
        assert_not_finite(Stationary::still(dt).unwrap_err(), "diver.dt");
        assert_not_finite(
            GoalDirected::reference(dt, Vector2::zeros()).unwrap_err(),
            "diver.dt",
        );
    }
}

#[test]
fn w_d_must_be_symmetric_psd() {
    let v = DiverNoise::default().v_d;
    let indefinite = DiverNoise {
        w_d: Matrix2::new(0.01, 0.0, 0.0, -0.01),
        v_d: v,
    };
    assert_not_positive(
        ConstantVelocity::new(0.25, &indefinite).unwrap_err(),
        "diver.w_d",
        "semi-definite",
    );
    assert_not_positive(
        GoalDirected::new(0.25, &GoalParams::toward(Vector2::zeros()), &indefinite).unwrap_err(),
        "diver.w_d",
        "semi-definite",
    );
    assert_not_positive(
        ConstantVelocity::from_step_covariances(0.25, Matrix2::new(1.0, 2.0, 2.0, 1.0), v)
            .unwrap_err(),
        "diver.w_d",
        "semi-definite",
    );
    let asym = DiverNoise {
        w_d: Matrix2::new(0.01, 0.001, 0.0, 0.01),
        v_d: v,
    };
    let e = input(ConstantVelocity::new(0.25, &asym).unwrap_err());
    assert!(
        matches!(e, InputError::NotSymmetric { ref field, .. } if field == "diver.w_d"),
        "{e}"
    );
    let nan = DiverNoise {
        w_d: Matrix2::new(0.01, 0.0, 0.0, f64::NAN),
        v_d: v,
    };
    assert_not_finite(
        ConstantVelocity::new(0.25, &nan).unwrap_err(),
        "diver.w_d[1][1]",
    );
    // A singular W_D (a noise-free axis) is allowed.
    let singular = DiverNoise {
        w_d: Matrix2::new(0.01, 0.0, 0.0, 0.0),
        v_d: v,
    };
    assert!(ConstantVelocity::new(0.25, &singular).is_ok());
}

#[test]
fn v_d_must_be_positive_definite() {
    let w = DiverNoise::default().w_d;
    let singular = Matrix2::new(0.01, 0.0, 0.0, 0.0);
    let noise = DiverNoise {
        w_d: w,
        v_d: singular,
    };
    assert_not_positive(
        ConstantVelocity::new(0.25, &noise).unwrap_err(),
        "diver.v_d",
        "definite",
    );
    assert_not_positive(
        ConstantVelocity::from_step_covariances(0.25, w, singular).unwrap_err(),
        "diver.v_d",
        "definite",
    );
    assert_not_positive(
        Stationary::new(0.25, w, singular).unwrap_err(),
        "diver.v_d",
        "definite",
    );
    assert_not_positive(
        GoalDirected::new(0.25, &GoalParams::toward(Vector2::zeros()), &noise).unwrap_err(),
        "diver.v_d",
        "definite",
    );
    let nan = Matrix2::new(f64::NAN, 0.0, 0.0, 0.01);
    assert_not_finite(
        Stationary::new(0.25, w, nan).unwrap_err(),
        "diver.v_d[0][0]",
    );
}

#[test]
fn stationary_jitter_must_be_psd() {
    let e = Stationary::new(
        0.25,
        Matrix2::new(-1e-4, 0.0, 0.0, 1e-4),
        DiverNoise::default().v_d,
    )
    .unwrap_err();
    assert_not_positive(e, "diver.position_jitter", "semi-definite");
}

#[test]
fn goal_parameters_are_checked() {
    let noise = DiverNoise::default();
    let base = GoalParams::toward(Vector2::new(3.0, 4.0));
    let bad = |p: GoalParams| GoalDirected::new(0.25, &p, &noise).unwrap_err();
    assert_out_of_range(
        bad(GoalParams {
            nominal_speed: -0.1,
            ..base
        }),
        "diver.nominal_speed",
        -0.1,
    );
    assert_not_finite(
        bad(GoalParams {
            nominal_speed: f64::NAN,
            ..base
        }),
        "diver.nominal_speed",
    );
    assert_out_of_range(
        bad(GoalParams {
            relax_time: 0.0,
            ..base
        }),
        "diver.relax_time",
        0.0,
    );
    assert_out_of_range(
        bad(GoalParams {
            arrival_radius: -1.0,
            ..base
        }),
        "diver.arrival_radius",
        -1.0,
    );
    assert_not_finite(
        bad(GoalParams {
            arrival_radius: f64::INFINITY,
            ..base
        }),
        "diver.arrival_radius",
    );
    assert_not_finite(
        bad(GoalParams {
            goal: Vector2::new(1.0, f64::NEG_INFINITY),
            ..base
        }),
        "diver.goal[1]",
    );
    assert_not_finite(
        bad(GoalParams {
            goal: Vector2::new(f64::NAN, 0.0),
            ..base
        }),
        "diver.goal[0]",
    );
    // Zero speed is a valid request: the diver comes to rest.
    assert!(
        GoalDirected::new(
            0.25,
            &GoalParams {
                nominal_speed: 0.0,
                ..base
            },
            &noise
        )
        .is_ok()
    );

    let mut m = GoalDirected::new(0.25, &base, &noise).unwrap();
    assert_not_finite(
        m.set_goal(Vector2::new(f64::NAN, 1.0)).unwrap_err(),
        "diver.goal[0]",
    );
    assert_eq!(
        m.params().goal,
        base.goal,
        "a rejected goal must leave the old one in place"
    );
    m.set_goal(Vector2::new(-1.0, 2.0)).unwrap();
    assert_eq!(m.params().goal, Vector2::new(-1.0, 2.0));
}
