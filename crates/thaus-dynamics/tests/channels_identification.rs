//! S1 round trips: identification of (v_f, t_c) and of (ζ, ω_n) → plant (issue 2, item 1).

use nalgebra::{Matrix2, Vector2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use thaus_core::params::TABLE_III;
use thaus_core::testing::assert_close;
use thaus_dynamics::DynamicsError;
use thaus_dynamics::channel::{
    Channel, FirstOrderPlant, PositionExperiment, SecondOrder, StepMetrics, VelocityExperiment,
    identify_first_order, measure_peak,
};

/// Velocity noise (m/s, rad/s for yaw), sample rate (Hz), record (s) and step (joystick
/// units) of the velocity round trip: the values of `data/scenarios/s1_identification.toml`.
const VEL_NOISE: [f64; 3] = [0.01, 0.01, 0.02];
const RATE: f64 = 100.0;
const VEL_DURATION: f64 = 10.0;
const K_J: f64 = 500.0;

fn velocity_experiment(ch: Channel) -> VelocityExperiment {
    VelocityExperiment {
        plant: FirstOrderPlant::table_i(ch),
        k_j: K_J,
        sample_rate: RATE,
        duration: VEL_DURATION,
        noise_std: VEL_NOISE[ch.index()],
    }
}

/// Cramér–Rao bound on (v_f, t_c) for white noise σ on v(t) = v_f(1 − e^{−t/t_c}):
/// F = Σ JᵢᵀJᵢ/σ², computed here independently of the fit.
fn cramer_rao(e: &VelocityExperiment) -> (f64, f64) {
    let (vf, lambda) = (e.plant.final_velocity(e.k_j), e.plant.pole());
    let n = (e.sample_rate * e.duration) as usize + 1;
    let mut f = Matrix2::zeros();
    for k in 0..n {
        let t = k as f64 / e.sample_rate;
        let x = (-lambda * t).exp();
        let j = Vector2::new(1.0 - x, vf * t * x);
        f += j * j.transpose() / (e.noise_std * e.noise_std);
    }
    let c = f.try_inverse().unwrap();
    (c[(0, 0)].sqrt(), c[(1, 1)].sqrt() / (lambda * lambda))
}

#[test]
fn velocity_fit_is_exact_without_noise() {
    for ch in Channel::ALL {
        let mut e = velocity_experiment(ch);
        e.noise_std = 0.0;
        let r = e.run(&mut ChaCha8Rng::seed_from_u64(0)).unwrap();
        assert_close(e.plant.final_velocity(K_J), r.fit.final_velocity, 1e-9, 0.0);
        assert_close(e.plant.time_constant(), r.fit.time_constant, 1e-9, 0.0);
        assert_close(e.plant.gain(), r.fit.plant.gain(), 1e-9, 0.0);
        assert_close(e.plant.pole(), r.fit.plant.pole(), 1e-9, 0.0);
    }
}

/// S1 velocity round trip. Tolerance: 5 Cramér–Rao standard deviations for the stated
/// noise level (σ = 0.01 m/s in surge/sway, 0.02 rad/s in yaw — 2.5 %, 5 % and 2.2 % of
/// v_f — and 1001 samples), which the test also shows is below 6 % of each parameter; a
/// 5σ miss of an efficient estimator has probability ≈ 6e-7 per parameter.
#[test]
fn velocity_round_trip_recovers_v_f_and_t_c_within_5_sigma() {
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    for ch in Channel::ALL {
        let e = velocity_experiment(ch);
        let (sd_vf, sd_tc) = cramer_rao(&e);
        let (vf, tc) = (e.plant.final_velocity(K_J), e.plant.time_constant());
        assert!(
            5.0 * sd_vf < 0.06 * vf && 5.0 * sd_tc < 0.06 * tc,
            "{ch:?}: {sd_vf} {sd_tc}"
        );
        let mut err_vf = Vec::new();
        let mut err_tc = Vec::new();
        for _ in 0..40 {
            let r = e.run(&mut rng).unwrap();
            assert_close(vf, r.fit.final_velocity, 0.0, 5.0 * sd_vf);
            assert_close(tc, r.fit.time_constant, 0.0, 5.0 * sd_tc);
            // The fit's own standard errors and noise estimate are honest.
            assert_close(sd_vf, r.fit.final_velocity_std, 0.2, 0.0);
            assert_close(sd_tc, r.fit.time_constant_std, 0.2, 0.0);
            assert_close(e.noise_std, r.fit.rms_residual, 0.1, 0.0);
            err_vf.push(r.fit.final_velocity - vf);
            err_tc.push(r.fit.time_constant - tc);
        }
        // Efficiency: the spread over 40 seeds is that of the bound (sample std within
        // ±35 %, which 40 draws meet with probability > 0.99).
        let rms = |e: &[f64]| (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt();
        assert_close(sd_vf, rms(&err_vf), 0.35, 0.0);
        assert_close(sd_tc, rms(&err_tc), 0.35, 0.0);
    }
}

/// The position measurement of S1: σ = 5 mm (or 5 mrad) on the closed-loop position,
/// 100 Hz, 60 s, Table III P gain as K_ej.
fn position_experiment(ch: Channel) -> PositionExperiment {
    PositionExperiment {
        plant: FirstOrderPlant::table_ii(ch),
        k_ej: TABLE_III[ch.index()].0,
        step: if ch == Channel::Yaw {
            45f64.to_radians()
        } else {
            1.0
        },
        sample_rate: RATE,
        duration: 60.0,
        noise_std: 0.005,
    }
}

/// Without noise the only error left is the bias of the local polynomial fit, about
/// 3e-5 of T_p (so 6e-5 on the plant gain ∝ 1/T_p²): far below the noise of S1.
#[test]
fn peak_measurement_bias_without_noise_is_below_1e_4() {
    for ch in Channel::ALL {
        let mut e = position_experiment(ch);
        e.noise_std = 0.0;
        let r = e.run(&mut ChaCha8Rng::seed_from_u64(0)).unwrap();
        assert_close(
            r.true_loop.overshoot_percent(),
            r.peak.overshoot_percent,
            1e-4,
            0.0,
        );
        assert_close(r.true_loop.peak_time().unwrap(), r.peak.time, 1e-4, 0.0);
        assert_close(e.plant.gain(), r.plant.gain(), 1e-4, 0.0);
        assert_close(e.plant.pole(), r.plant.pole(), 1e-4, 0.0);
    }
}

/// S1 position round trip: simulate the closed loop of the known plant with gain K_ej,
/// add noise, measure %OS and T_p, compute (ζ, ω_n) by eq. 5, recover the plant by
/// eq. 10 (E4).
///
/// Tolerance 2.5 % on each recovered gain and pole. Justification from the noise level:
/// the plant gain is ω_n²/K_ej ∝ 1/T_p², so its error is twice that of T_p; T_p is the
/// maximum of a polynomial fitted over ±0.4·T_p, i.e. about 560 samples in surge and
/// sway (T_p ≈ 7 s) and 240 in yaw (T_p ≈ 3 s), with σ = 0.5 % (surge, sway) and 0.64 %
/// (yaw) of the step. Over 200 seeds during development this gave rms errors of
/// 0.18 % / 0.16 % (gain / pole) in surge and sway and 0.39 % / 0.30 % in yaw, so 2.5 % is
/// ≥ 6σ in every channel. Over the 30 seeds here the rms error must stay below 1 % and the mean below
/// 0.3 % (≥ 3.5 standard errors of the mean in yaw): the measurement is not biased.
#[test]
fn position_round_trip_recovers_the_plant_within_2_5_percent() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for ch in Channel::ALL {
        let e = position_experiment(ch);
        let seeds = 30;
        let mut err = Vec::new();
        for _ in 0..seeds {
            let r = e.run(&mut rng).unwrap();
            assert_close(e.plant.gain(), r.plant.gain(), 0.025, 0.0);
            assert_close(e.plant.pole(), r.plant.pole(), 0.025, 0.0);
            assert_close(r.true_loop.zeta(), r.identified_loop.zeta(), 0.025, 0.0);
            assert_close(
                r.true_loop.omega_n(),
                r.identified_loop.omega_n(),
                0.025,
                0.0,
            );
            err.push((
                r.plant.gain() / e.plant.gain() - 1.0,
                r.plant.pole() / e.plant.pole() - 1.0,
            ));
        }
        let n = seeds as f64;
        let mean = |f: fn(&(f64, f64)) -> f64| err.iter().map(f).sum::<f64>() / n;
        let (bias_gain, bias_pole) = (mean(|e| e.0), mean(|e| e.1));
        let (rms_gain, rms_pole) = (mean(|e| e.0 * e.0).sqrt(), mean(|e| e.1 * e.1).sqrt());
        assert!(
            rms_gain < 0.01 && rms_pole < 0.01,
            "{ch:?}: rms {rms_gain} {rms_pole}"
        );
        assert!(
            bias_gain.abs() < 3e-3 && bias_pole.abs() < 3e-3,
            "{ch:?}: {bias_gain} {bias_pole}"
        );
    }
}

#[test]
fn identification_rejects_bad_records() {
    let t: Vec<f64> = (0..100).map(|k| k as f64 * 0.1).collect();
    let flat = vec![0.0; 100];
    assert!(matches!(
        identify_first_order(&t, &flat, 500.0),
        Err(DynamicsError::Identification { .. })
    ));
    let mut nan = vec![0.1; 100];
    nan[3] = f64::NAN;
    let e = identify_first_order(&t, &nan, 500.0).unwrap_err();
    assert!(e.to_string().contains("values[3] = NaN"), "{e}");
    let e = identify_first_order(&t[..50], &flat, 500.0).unwrap_err();
    assert!(e.to_string().contains("values"), "{e}");
    let e = identify_first_order(&t, &vec![0.1; 100], 0.0).unwrap_err();
    assert!(e.to_string().contains("k_j = 0"), "{e}");
    let mut back = t.clone();
    back[10] = back[9];
    let e = identify_first_order(&back, &vec![0.1; 100], 1.0).unwrap_err();
    assert!(e.to_string().contains("times[10]"), "{e}");
}

#[test]
fn overshoot_measurement_needs_an_overshoot() {
    let s = SecondOrder::new(1.2, 1.0).unwrap();
    let t: Vec<f64> = (0..2000).map(|k| k as f64 * 0.01).collect();
    let y: Vec<f64> = t.iter().map(|&t| s.step_response(t)).collect();
    assert!(matches!(
        measure_peak(&t, &y, 0.0, 1.0),
        Err(DynamicsError::Measurement { .. })
    ));
    let e = SecondOrder::from_overshoot(0.0, 3.0).unwrap_err();
    assert!(e.to_string().contains("percent_overshoot = 0"), "{e}");
    let e = SecondOrder::from_overshoot(20.0, -1.0).unwrap_err();
    assert!(e.to_string().contains("peak_time = -1"), "{e}");
}

#[test]
fn step_metrics_of_a_known_second_order_response() {
    // ζ = 0.5, ω_n = 1: %OS = 16.30 %, T_p = 3.628 s; the 2 % settling time of this
    // response is 8.08 s (where the envelope-crossing oscillation last leaves the band),
    // the 10–90 % rise time 1.64 s — textbook values (Nise, Table 4.x / Fig. 4.16).
    let s = SecondOrder::new(0.5, 1.0).unwrap();
    let dt = 1e-3;
    let t: Vec<f64> = (0..30_000).map(|k| k as f64 * dt).collect();
    let y: Vec<f64> = t.iter().map(|&t| 2.0 + 3.0 * s.step_response(t)).collect();
    let m = StepMetrics::measure(&t, &y, 2.0, 5.0).unwrap();
    assert_close(16.303, m.overshoot_percent, 1e-3, 0.0);
    assert_close(3.628, m.peak_time, 0.0, 2e-3);
    assert_close(1.64, m.rise_time.unwrap(), 0.0, 0.01);
    assert_close(8.08, m.settling_time.unwrap(), 0.0, 0.02);
    // Cut before settling: no settling time.
    let m = StepMetrics::measure(&t[..5000], &y[..5000], 2.0, 5.0).unwrap();
    assert_eq!(m.settling_time, None);
}
