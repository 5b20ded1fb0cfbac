//! PID station keeping (issue 2, item 2): derivative on measurement, anti-windup,
//! convergence on both plants with the Table III gains.

use thaus_core::testing::assert_close;
use thaus_dynamics::channel::{Channel, FirstOrderPlant, StepMetrics};
use thaus_dynamics::pid::{
    AntiWindup, Coordinate, Pid, PidConfig, PidGains, SetpointSchedule, simulate_station_keeping,
};

const DT: f64 = 0.01;
/// The S2 command limit (joystick units), as in `data/scenarios/s2_station_keeping.toml`.
const U_MAX: f64 = 1000.0;

fn step_size(ch: Channel) -> f64 {
    if ch == Channel::Yaw {
        45f64.to_radians()
    } else {
        1.0
    }
}

#[test]
fn derivative_on_measurement_gives_no_kick_at_a_setpoint_step() {
    for ch in Channel::ALL {
        let config = PidConfig::table_iii(ch, DT, f64::INFINITY).unwrap();
        let r = step_size(ch);
        let schedule = SetpointSchedule::new(vec![(0.0, 0.0), (5.0, r)]).unwrap();
        let run =
            simulate_station_keeping(&FirstOrderPlant::table_ii(ch), &config, &schedule, 10.0)
                .unwrap();
        let k = run.times.iter().position(|&t| t >= 5.0 - 1e-9).unwrap();
        // At rest before the step the command is 0; at the step it moves by K_p·Δr only.
        assert_eq!(run.commands[k - 1], 0.0);
        assert_close(config.gains.kp * r, run.commands[k], 1e-12, 0.0);
        // A derivative on the error would have added K_d·Δr/dt (3·10⁵ joystick units in
        // surge); on the measurement the derivative only ever brakes: the command never
        // exceeds its value at the step.
        let peak = run.commands.iter().fold(0.0f64, |m, u| m.max(u.abs()));
        assert!(peak <= config.gains.kp * r + 1e-9, "{ch:?}: {peak}");
        assert!(config.gains.kd * r / DT > 100.0 * peak);
    }
}

fn windup_run(anti_windup: AntiWindup) -> StepMetrics {
    // A slow plant, a strong integrator and a tight limit: the command saturates for
    // seconds while the error is large, the situation anti-windup exists for.
    let plant = FirstOrderPlant::table_i(Channel::Surge);
    let config = PidConfig {
        gains: PidGains {
            kp: 885.0,
            ki: 300.0,
            kd: 3175.0,
        },
        dt: DT,
        u_max: 200.0,
        anti_windup,
        derivative_filter: 0.0,
        coordinate: Coordinate::Linear,
    };
    let schedule = SetpointSchedule::new(vec![(0.0, 0.0), (1.0, 1.0)]).unwrap();
    let run = simulate_station_keeping(&plant, &config, &schedule, 120.0).unwrap();
    assert!(
        run.commands.iter().any(|u| u.abs() >= 200.0),
        "the limit must be reached"
    );
    assert!(run.commands.iter().all(|u| u.abs() <= 200.0));
    run.step_metrics(&schedule).unwrap()[0]
}

#[test]
fn anti_windup_limits_overshoot_under_saturation() {
    let none = windup_run(AntiWindup::None);
    let clamp = windup_run(AntiWindup::Clamping);
    let back = windup_run(AntiWindup::BackCalculation { tracking_time: 1.0 });
    // The wound-up integrator carries the vehicle far past the setpoint; either scheme
    // keeps the overshoot to a fraction of that.
    assert!(none.overshoot_percent > 20.0, "{none:?}");
    assert!(
        clamp.overshoot_percent < 0.5 * none.overshoot_percent,
        "{clamp:?} vs {none:?}"
    );
    assert!(
        back.overshoot_percent < 0.5 * none.overshoot_percent,
        "{back:?} vs {none:?}"
    );
    // And it settles sooner.
    let settle = |m: &StepMetrics| m.settling_time.unwrap_or(f64::INFINITY);
    assert!(settle(&clamp) < settle(&none) && settle(&back) < settle(&none));
}

#[test]
fn table_iii_pid_reaches_the_setpoint_on_both_plants() {
    for ch in Channel::ALL {
        for plant in [FirstOrderPlant::table_i(ch), FirstOrderPlant::table_ii(ch)] {
            let config = PidConfig::table_iii(ch, DT, U_MAX).unwrap();
            let r = step_size(ch);
            let schedule = SetpointSchedule::new(vec![(0.0, 0.0), (1.0, r)]).unwrap();
            let run = simulate_station_keeping(&plant, &config, &schedule, 400.0).unwrap();
            // The slowest closed-loop pole (≈ K_i/K_p, a time constant near 90 s in surge)
            // is nearly cancelled by a zero; after 400 s the error is well inside 0.5 %.
            assert_close(r, *run.positions.last().unwrap(), 5e-3, 0.0);
            assert!(run.velocities.last().unwrap().abs() < 1e-4 * r);
            let m = run.step_metrics(&schedule).unwrap()[0];
            assert!(m.settling_time.is_some(), "{ch:?}: {m:?}");
        }
    }
}

#[test]
fn yaw_is_wrapped_and_takes_the_short_way_round() {
    let config = PidConfig::table_iii(Channel::Yaw, DT, U_MAX).unwrap();
    let from = 170f64.to_radians();
    let to = -170f64.to_radians();
    let schedule = SetpointSchedule::new(vec![(0.0, from), (1.0, to)]).unwrap();
    let run = simulate_station_keeping(
        &FirstOrderPlant::table_ii(Channel::Yaw),
        &config,
        &schedule,
        200.0,
    )
    .unwrap();
    let pi = std::f64::consts::PI;
    assert!(run.positions.iter().all(|p| (-pi..pi).contains(p)));
    // A 20° turn clockwise through ±180°, not 340° the long way: the command is positive
    // at the step.
    let k = run.times.iter().position(|&t| t >= 1.0 - 1e-9).unwrap();
    assert!(run.commands[k] > 0.0);
    assert_close(
        0.0,
        thaus_core::angle::diff(to, *run.positions.last().unwrap()),
        0.0,
        1e-3,
    );
}

#[test]
fn derivative_filter_tracks_a_ramp() {
    let mut config = PidConfig::table_iii(Channel::Surge, DT, f64::INFINITY).unwrap();
    config.gains = PidGains {
        kp: 0.0,
        ki: 0.0,
        kd: 1.0,
    };
    config.derivative_filter = 0.2;
    let mut pid = Pid::new(config).unwrap();
    let mut u = 0.0;
    for k in 0..1000 {
        u = pid.update(0.0, 0.3 * k as f64 * DT);
    }
    // −K_d·ẏ with ẏ = 0.3 after many filter time constants.
    assert_close(-0.3, u, 1e-9, 0.0);
}
