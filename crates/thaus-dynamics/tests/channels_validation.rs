//! Bad input to the channel models and the PID is a typed error naming the field.

use thaus_core::InputError;
use thaus_dynamics::DynamicsError;
use thaus_dynamics::channel::{
    Channel, FirstOrderPlant, IntegratedChannel, OpenLoop, PositionExperiment, SecondOrder,
    VelocityExperiment,
};
use thaus_dynamics::pid::{AntiWindup, Pid, PidConfig, SetpointSchedule, simulate_station_keeping};

/// The field named by an input error, or a panic naming what came instead.
#[track_caller]
fn field(e: DynamicsError) -> String {
    match e {
        DynamicsError::Input(InputError::NotFinite { field, .. })
        | DynamicsError::Input(InputError::OutOfRange { field, .. })
        | DynamicsError::Input(InputError::Invalid { field, .. }) => field,
        other => panic!("not an input error: {other:?}"),
    }
}

#[test]
fn plants_reject_bad_parameters() {
    assert_eq!(field(FirstOrderPlant::new(-1e-3, 0.7).unwrap_err()), "gain");
    assert_eq!(
        field(FirstOrderPlant::new(1e-3, f64::NAN).unwrap_err()),
        "pole"
    );
    assert_eq!(field(FirstOrderPlant::new(1e-3, 0.0).unwrap_err()), "pole");
    // A negative time constant.
    let e = FirstOrderPlant::from_step(0.4, -1.3, 500.0).unwrap_err();
    assert!(e.to_string().contains("t_c = -1.3"), "{e}");
    assert_eq!(field(e), "t_c");
    assert_eq!(
        field(FirstOrderPlant::from_step(0.4, 1.3, 0.0).unwrap_err()),
        "k_j"
    );
    assert_eq!(
        field(FirstOrderPlant::from_step(-0.4, 1.3, 500.0).unwrap_err()),
        "v_f"
    );
    let p = FirstOrderPlant::table_i(Channel::Surge);
    assert_eq!(field(p.discretize(0.0).unwrap_err()), "dt");
    assert_eq!(field(p.simulate_step(1.0, -0.01, 10).unwrap_err()), "dt");
    assert_eq!(
        field(IntegratedChannel::new(p, f64::NAN).unwrap_err()),
        "dt"
    );
}

#[test]
fn second_order_relations_reject_bad_parameters() {
    assert_eq!(field(SecondOrder::new(f64::NAN, 1.0).unwrap_err()), "zeta");
    assert_eq!(field(SecondOrder::new(0.5, -1.0).unwrap_err()), "omega_n");
    assert_eq!(
        field(SecondOrder::from_overshoot(120.0, 1.0).unwrap_err()),
        "percent_overshoot"
    );
    let p = FirstOrderPlant::table_ii(Channel::Sway);
    assert_eq!(
        field(SecondOrder::closed_loop_of(&p, -5.0).unwrap_err()),
        "k_ej"
    );
    assert_eq!(
        field(OpenLoop::from_plant(&p, f64::INFINITY).unwrap_err()),
        "k_ej"
    );
    let s = SecondOrder::new(0.3, 1.0).unwrap();
    assert_eq!(field(s.plant(0.0).unwrap_err()), "k_ej");
    assert_eq!(field(s.simulate_step(0.0, 10).unwrap_err()), "dt");
    assert!(matches!(
        SecondOrder::new(1.5, 1.0).unwrap().peak_time(),
        Err(DynamicsError::Measurement { .. })
    ));
}

#[test]
fn experiments_reject_bad_settings() {
    let v = VelocityExperiment {
        plant: FirstOrderPlant::table_i(Channel::Yaw),
        k_j: 500.0,
        sample_rate: 100.0,
        duration: 10.0,
        noise_std: 0.01,
    };
    assert!(v.validate().is_ok());
    assert_eq!(
        field(
            VelocityExperiment {
                noise_std: -0.1,
                ..v
            }
            .validate()
            .unwrap_err()
        ),
        "noise_std"
    );
    assert_eq!(
        field(
            VelocityExperiment {
                sample_rate: 0.0,
                ..v
            }
            .validate()
            .unwrap_err()
        ),
        "sample_rate"
    );
    assert_eq!(
        field(
            VelocityExperiment {
                duration: 1e12,
                ..v
            }
            .validate()
            .unwrap_err()
        ),
        "duration"
    );
    let p = PositionExperiment {
        plant: FirstOrderPlant::table_ii(Channel::Yaw),
        k_ej: 315.0,
        step: 0.5,
        sample_rate: 100.0,
        duration: 30.0,
        noise_std: 0.0,
    };
    assert!(p.validate().is_ok());
    assert_eq!(
        field(
            PositionExperiment { step: 0.0, ..p }
                .validate()
                .unwrap_err()
        ),
        "step"
    );
    assert_eq!(
        field(
            PositionExperiment {
                k_ej: f64::NAN,
                ..p
            }
            .validate()
            .unwrap_err()
        ),
        "k_ej"
    );
}

#[test]
fn pid_rejects_bad_settings() {
    let good = PidConfig::table_iii(Channel::Surge, 0.01, 1000.0).unwrap();
    let bad = |f: fn(&mut PidConfig)| {
        let mut c = good;
        f(&mut c);
        let e = Pid::new(c).unwrap_err();
        field(e)
    };
    assert_eq!(bad(|c| c.gains.kp = f64::NAN), "kp");
    assert_eq!(bad(|c| c.gains.ki = -1.0), "ki");
    assert_eq!(bad(|c| c.gains.kd = f64::NAN), "kd");
    assert_eq!(bad(|c| c.dt = 0.0), "dt");
    assert_eq!(bad(|c| c.dt = -0.01), "dt");
    assert_eq!(bad(|c| c.u_max = f64::NAN), "u_max");
    assert_eq!(bad(|c| c.u_max = 0.0), "u_max");
    assert_eq!(bad(|c| c.derivative_filter = -1.0), "derivative_filter");
    assert_eq!(
        bad(|c| c.anti_windup = AntiWindup::BackCalculation { tracking_time: 0.0 }),
        "tracking_time"
    );
    assert_eq!(
        field(PidConfig::table_iii(Channel::Yaw, f64::NAN, 1.0).unwrap_err()),
        "dt"
    );
    // The message carries the value too.
    let mut c = good;
    c.gains.kd = f64::NAN;
    assert_eq!(
        Pid::new(c).unwrap_err().to_string(),
        "kd = NaN: must be a finite number"
    );
}

#[test]
fn schedules_and_runs_reject_bad_input() {
    assert_eq!(
        field(SetpointSchedule::new(vec![]).unwrap_err()),
        "schedule"
    );
    assert_eq!(
        field(SetpointSchedule::new(vec![(1.0, 0.0)]).unwrap_err()),
        "schedule[0].time"
    );
    assert_eq!(
        field(SetpointSchedule::new(vec![(0.0, 0.0), (5.0, 1.0), (5.0, 0.0)]).unwrap_err()),
        "schedule[2].time"
    );
    assert_eq!(
        field(SetpointSchedule::new(vec![(0.0, 0.0), (5.0, f64::NAN)]).unwrap_err()),
        "schedule[1].value"
    );
    let s = SetpointSchedule::new(vec![(0.0, 0.0)]).unwrap();
    let c = PidConfig::table_iii(Channel::Sway, 0.01, 1000.0).unwrap();
    let p = FirstOrderPlant::table_ii(Channel::Sway);
    assert_eq!(
        field(simulate_station_keeping(&p, &c, &s, -1.0).unwrap_err()),
        "duration"
    );
    assert_eq!(
        field(simulate_station_keeping(&p, &c, &s, 1e12).unwrap_err()),
        "duration"
    );
}
