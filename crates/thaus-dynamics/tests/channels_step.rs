//! Closed-form and simulated step responses of the channel models agree (issue 2, item 1).

use proptest::prelude::*;
use thaus_core::testing::{assert_close, is_close};
use thaus_dynamics::channel::{
    Channel, ChannelState, FirstOrderPlant, IntegratedChannel, OpenLoop, SecondOrder,
};

/// The agreement the issue asks for between closed form and simulation.
const AGREE: f64 = 1e-9;

#[test]
fn table_plants_velocity_step_closed_form_matches_simulation() {
    for ch in Channel::ALL {
        for plant in [FirstOrderPlant::table_i(ch), FirstOrderPlant::table_ii(ch)] {
            let (k_j, dt, n) = (500.0, 0.01, 6000);
            let sim = plant.simulate_step(k_j, dt, n).unwrap();
            let vf = plant.final_velocity(k_j);
            for (k, v) in sim.iter().enumerate() {
                assert_close(
                    plant.step_response(k_j, k as f64 * dt),
                    *v,
                    AGREE,
                    AGREE * vf,
                );
            }
            // The record ends at v_f (60 s is ≥ 14 time constants in every channel).
            assert_close(vf, *sim.last().unwrap(), 1e-5, 0.0);
        }
    }
}

#[test]
fn integrated_channel_matches_closed_form_position() {
    for ch in Channel::ALL {
        let plant = FirstOrderPlant::table_ii(ch);
        let (k_j, dt) = (300.0, 0.01);
        let model = IntegratedChannel::new(plant, dt).unwrap();
        let mut s = ChannelState::default();
        for k in 1..=6000 {
            s = model.step(s, k_j);
            let t = k as f64 * dt;
            let x = plant.position_step_response(k_j, t);
            assert_close(x, s.position, AGREE, AGREE);
            assert_close(plant.step_response(k_j, t), s.velocity, AGREE, AGREE);
        }
    }
}

#[test]
fn second_order_closed_form_matches_simulation_for_all_damping() {
    for zeta in [0.1, 0.255, 0.7, 1.0, 1.6] {
        let s = SecondOrder::new(zeta, 0.47).unwrap();
        let dt = 0.01;
        let sim = s.simulate_step(dt, 6000).unwrap();
        for (k, y) in sim.iter().enumerate() {
            assert_close(s.step_response(k as f64 * dt), *y, AGREE, AGREE);
        }
    }
}

#[test]
fn second_order_peak_is_where_eq5_says() {
    // Independent check of the closed form: its maximum over a fine grid sits at
    // T_p = π/(ω_n√(1−ζ²)) with height 1 + %OS/100.
    let s = SecondOrder::closed_loop_of(&FirstOrderPlant::table_ii(Channel::Surge), 885.0).unwrap();
    let tp = s.peak_time().unwrap();
    let dt = 1e-4;
    let (tmax, ymax) = (1..200_000)
        .map(|k| (k as f64 * dt, s.step_response(k as f64 * dt)))
        .fold(
            (0.0, f64::NEG_INFINITY),
            |b, p| if p.1 > b.1 { p } else { b },
        );
    assert_close(tp, tmax, 0.0, dt);
    assert_close(1.0 + s.overshoot_percent() / 100.0, ymax, 1e-9, 0.0);
}

#[test]
fn eqs_6_to_10_are_consistent_with_the_block_diagram() {
    // G_e = G/(1+G) with G = K_ej·P/s evaluated at complex frequencies, against the
    // second-order form of eq. 4 (E3) — an independent check of ω_n² = K_ej·b, 2ζω_n = a.
    let plant = FirstOrderPlant::table_ii(Channel::Sway);
    let k_ej = 1500.0;
    let ge = SecondOrder::closed_loop_of(&plant, k_ej).unwrap();
    for w in [0.01, 0.1, 0.5, 2.0, 10.0] {
        let s = nalgebra::Complex::new(0.0, w);
        let p = plant.gain() / (s + plant.pole());
        let g = p * k_ej / s;
        let closed = g / (g + 1.0);
        let (z, wn) = (ge.zeta(), ge.omega_n());
        let eq4 = nalgebra::Complex::new(wn * wn, 0.0) / (s * s + s * (2.0 * z * wn) + wn * wn);
        assert!((closed - eq4).norm() <= 1e-12 * eq4.norm(), "w = {w}");
        // Eq. 7 recovers G, eq. 10 (E4) recovers P.
        let ol = ge.open_loop();
        let g7 = nalgebra::Complex::new(ol.gain, 0.0) / (s * (s + ol.pole));
        assert!((g7 - g).norm() <= 1e-12 * g.norm());
    }
    let back = ge.plant(k_ej).unwrap();
    assert_close(plant.gain(), back.gain(), 1e-13, 0.0);
    assert_close(plant.pole(), back.pole(), 1e-13, 0.0);
    let ol = OpenLoop::from_plant(&plant, k_ej).unwrap();
    assert_eq!(ol.closed_loop().unwrap(), ge);
}

#[test]
fn printed_eq10_would_not_recover_the_plant() {
    // Erratum E4: the printed pole 2ζω_n/K_ej differs from the true pole a by the factor
    // K_ej, so the printed form cannot be right for K_ej ≠ 1.
    let plant = FirstOrderPlant::table_ii(Channel::Yaw);
    let k_ej = 315.0;
    let ge = SecondOrder::closed_loop_of(&plant, k_ej).unwrap();
    let printed_pole = 2.0 * ge.zeta() * ge.omega_n() / k_ej;
    assert!(!is_close(plant.pole(), printed_pole, 0.1, 0.0));
    assert_close(plant.pole(), 2.0 * ge.zeta() * ge.omega_n(), 1e-13, 0.0);
}

proptest! {
    #[test]
    fn any_plant_closed_form_matches_simulation(
        gain in 1e-5f64..1e-1, pole in 0.05f64..5.0, k_j in -1000.0f64..1000.0, dt in 1e-3f64..0.5,
    ) {
        let plant = FirstOrderPlant::new(gain, pole).unwrap();
        let model = IntegratedChannel::new(plant, dt).unwrap();
        let sim = plant.simulate_step(k_j, dt, 400).unwrap();
        let mut s = ChannelState::default();
        let scale = plant.final_velocity(k_j).abs().max(1e-300);
        for (k, v) in sim.iter().enumerate() {
            let t = k as f64 * dt;
            prop_assert!(is_close(plant.step_response(k_j, t), *v, AGREE, AGREE * scale));
            let x = plant.position_step_response(k_j, t);
            prop_assert!(is_close(x, s.position, AGREE, AGREE * scale * (1.0 + t)));
            s = model.step(s, k_j);
        }
    }

    #[test]
    fn eq5_round_trip(zeta in 0.02f64..0.98, omega_n in 0.01f64..20.0) {
        let s = SecondOrder::new(zeta, omega_n).unwrap();
        let back = SecondOrder::from_overshoot(s.overshoot_percent(), s.peak_time().unwrap()).unwrap();
        prop_assert!(is_close(zeta, back.zeta(), 1e-10, 0.0));
        prop_assert!(is_close(omega_n, back.omega_n(), 1e-10, 0.0));
    }
}
