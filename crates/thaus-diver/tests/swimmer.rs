//! The swimmer truth model (issue 17, "Divers who swim like divers"): its speed stays
//! within the bound, reverts to the cruise speed as the exact Ornstein–Uhlenbeck law
//! says (at any step), it never leaves the walls nor comes within its clearance of a
//! structure, its turn rate is bounded, and its paths are a function of the seed.

use nalgebra::Vector2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use thaus_core::angle;
use thaus_core::obstacle::Obstacle;
use thaus_diver::{DiverState, Site, Swimmer, SwimmerParams, SwimmerState, Walls};

/// Critical |z| of every statistical comparison below: a two-sided false alarm of
/// 5.7e-7 each, so a correct model fails none of the few dozen comparisons but with
/// probability below 1e-4 (and the seeds are fixed).
const Z: f64 = 5.0;

/// A diver who pushes the bound: cruise near it, a wide speed spread, a restless heading.
fn restless() -> SwimmerParams {
    SwimmerParams {
        cruise_speed: 0.8,
        speed_std: 0.3,
        speed_time: 2.0,
        turn_rate_std: 0.4,
        turn_rate_time: 1.0,
        max_turn_rate: 0.8,
        ..Default::default()
    }
}

/// A 12 m × 8 m tank with a piling and a hull section in it.
fn site_parts() -> (Walls, Vec<Obstacle>) {
    let walls = Walls::new("walls", 0.0, 12.0, 0.0, 8.0).unwrap();
    let obstacles = vec![
        Obstacle::circle("piling", [4.0, 4.0], 0.6).unwrap(),
        Obstacle::polygon("hull", &[[8.0, 2.0], [9.5, 2.0], [9.5, 3.5], [8.0, 3.5]]).unwrap(),
    ];
    (walls, obstacles)
}

/// A start drawn uniformly in the tank, clear of every boundary by at least 0.1 m.
fn start<R: Rng>(m: &Swimmer, site: &Site<'_>, rng: &mut R) -> SwimmerState {
    loop {
        let p = Vector2::new(rng.random_range(0.0..12.0), rng.random_range(0.0..8.0));
        if m.margin(&p, site) > 0.1 {
            let heading: f64 = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
            let speed = m.params().cruise_speed;
            return m.start(
                &DiverState::new(p.x, p.y, speed * heading.cos(), speed * heading.sin()),
                heading,
            );
        }
    }
}

#[test]
fn speed_and_turn_rate_stay_within_their_bounds_over_long_runs() {
    let (walls, obstacles) = site_parts();
    let site = Site {
        walls: Some(&walls),
        obstacles: &obstacles,
    };
    let p = restless();
    let m = Swimmer::new(0.25, &p).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let (mut top, mut at_bound) = (0.0f64, 0usize);
    for _ in 0..50 {
        let mut s = start(&m, &site, &mut rng);
        for _ in 0..4000 {
            let next = m.sample_step(&s, &site, &mut rng);
            assert!((0.0..=p.max_speed).contains(&next.speed), "{next:?}");
            // The ground speed (braking only slows) and the turn per step.
            let ground = (next.position - s.position).norm() / 0.25;
            assert!(ground <= p.max_speed * (1.0 + 1e-12), "{ground}");
            let turn = angle::diff(next.heading, s.heading).abs();
            assert!(turn <= p.max_turn_rate * 0.25 * (1.0 + 1e-12), "{turn}");
            top = top.max(next.speed);
            at_bound += usize::from(next.speed == p.max_speed);
            s = next;
        }
    }
    // The bound was reached (≈ 25 % of the steps are clamped at these parameters), so
    // the test would see a missing clamp.
    assert_eq!(top, p.max_speed);
    assert!(at_bound > 10_000, "{at_bound}");
}

/// The ensemble of `n` divers in open water started at speed `s0`, after `t` s at step
/// `dt`: the sample mean and variance of their speeds against the exact OU law.
fn check_reversion(dt: f64, s0: f64, t: f64, n: usize, seed: u64) {
    let p = SwimmerParams::default();
    let m = Swimmer::new(dt, &p).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let steps = (t / dt).round() as usize;
    let speeds: Vec<f64> = (0..n)
        .map(|_| {
            let mut s = m.start(&DiverState::new(0.0, 0.0, s0, 0.0), 0.0);
            for _ in 0..steps {
                s = m.sample_step(&s, &Site::default(), &mut rng);
            }
            s.speed
        })
        .collect();
    let decay = (-t / p.speed_time).exp();
    let mean = p.cruise_speed + (s0 - p.cruise_speed) * decay;
    let var = p.speed_std * p.speed_std * (1.0 - decay * decay);
    let nf = n as f64;
    let m_hat = speeds.iter().sum::<f64>() / nf;
    let v_hat = speeds.iter().map(|s| (s - m_hat).powi(2)).sum::<f64>() / (nf - 1.0);
    // The sample mean has standard error √(var/n); the sample variance of a normal
    // sample var·√(2/(n − 1)).
    let z_mean = (m_hat - mean) / (var / nf).sqrt();
    let z_var = (v_hat - var) / (var * (2.0 / (nf - 1.0)).sqrt());
    assert!(
        z_mean.abs() < Z && z_var.abs() < Z,
        "dt {dt}, t {t}: mean {m_hat} vs {mean} (z {z_mean}), variance {v_hat} vs {var} (z {z_var})"
    );
}

#[test]
fn the_speed_reverts_to_cruise_as_the_exact_ou_law_says_at_any_step() {
    // From 0.9 m/s (above cruise) and from 0.1 m/s (below), after one correlation time
    // and after five, at two steps: the discretisation is exact, so both steps give the
    // same law. (From rest the clamp at 0 would act in the first seconds, and the law
    // is the clamped one.)
    for (k, dt) in [0.25, 1.0].into_iter().enumerate() {
        for (j, s0) in [0.9, 0.1].into_iter().enumerate() {
            for (i, t) in [5.0, 25.0].into_iter().enumerate() {
                check_reversion(dt, s0, t, 4000, 100 + (k * 4 + j * 2 + i) as u64);
            }
        }
    }
}

#[test]
fn the_time_averaged_speed_is_the_cruise_speed() {
    // One diver for 10⁴ s in open water. The time mean of an OU process over a span
    // T ≫ T_s has variance ≈ 2σ²T_s/T (here sd 3.2 mm/s).
    let p = SwimmerParams::default();
    let m = Swimmer::new(0.25, &p).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut s = m.start(&DiverState::new(0.0, 0.0, 0.0, 0.0), 0.0);
    let steps = 40_000;
    let mut sum = 0.0;
    for _ in 0..steps {
        s = m.sample_step(&s, &Site::default(), &mut rng);
        sum += s.speed;
    }
    let span = steps as f64 * 0.25;
    let sd = (2.0 * p.speed_std.powi(2) * p.speed_time / span).sqrt();
    let mean = sum / steps as f64;
    assert!(
        ((mean - p.cruise_speed) / sd).abs() < Z,
        "{mean} vs {} (sd {sd})",
        p.cruise_speed
    );
}

#[test]
fn the_diver_never_leaves_the_walls_nor_touches_a_structure() {
    let (walls, obstacles) = site_parts();
    let site = Site {
        walls: Some(&walls),
        obstacles: &obstacles,
    };
    for (name, p, seed) in [
        ("default", SwimmerParams::default(), 1),
        ("restless", restless(), 2),
        (
            "slow to turn, quick to brake",
            SwimmerParams {
                max_turn_rate: 0.05,
                brake_time: 0.1,
                ..restless()
            },
            3,
        ),
    ] {
        for dt in [0.25, 1.0] {
            let m = Swimmer::new(dt, &p).unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut closest = [f64::INFINITY; 3];
            for _ in 0..200 {
                let mut s = start(&m, &site, &mut rng);
                for _ in 0..(300.0 / dt) as usize {
                    s = m.sample_step(&s, &site, &mut rng);
                    let margin = m.margin(&s.position, &site);
                    assert!(margin > 0.0, "{name}, dt {dt}: margin {margin} at {s:?}");
                    for (c, o) in closest.iter_mut().zip(&obstacles) {
                        *c = c.min(o.signed_distance(&s.position));
                    }
                    let wall = walls
                        .distances(&s.position)
                        .iter()
                        .fold(f64::INFINITY, |a, d| a.min(d.0));
                    closest[2] = closest[2].min(wall);
                }
            }
            // The divers did reach the piling, the hull and the walls, to within half the
            // turning distance of their bodies: the test saw them turn or brake.
            let near = p.clearance + 0.5 * p.turn_distance;
            assert!(
                closest.iter().all(|c| *c < near),
                "{name}, dt {dt}: {closest:?}"
            );
        }
    }
}

#[test]
fn paths_are_a_function_of_the_seed_with_two_draws_a_step() {
    let (walls, obstacles) = site_parts();
    let site = Site {
        walls: Some(&walls),
        obstacles: &obstacles,
    };
    let m = Swimmer::new(0.25, &restless()).unwrap();
    let s0 = m.start(&DiverState::new(2.0, 2.0, 0.3, 0.1), 0.0);
    let run = |seed: u64| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let path = m.sample_trajectory(&s0, &site, 500, &mut rng);
        (path, rng)
    };
    let (a, mut rng_a) = run(9);
    let (b, _) = run(9);
    let (c, _) = run(10);
    assert_eq!(a.len(), 501);
    assert_eq!(a, b);
    assert_ne!(a, c);
    let bits = |v: &[SwimmerState]| -> Vec<u64> {
        v.iter()
            .flat_map(|s| [s.position.x, s.position.y, s.speed, s.heading, s.turn_rate])
            .map(f64::to_bits)
            .collect()
    };
    assert_eq!(bits(&a), bits(&b));
    // Exactly two standard normals per step: the generator is where 1000 draws leave it.
    let mut fresh = ChaCha8Rng::seed_from_u64(9);
    for _ in 0..1000 {
        let _: f64 = StandardNormal.sample(&mut fresh);
    }
    assert_eq!(rng_a.random::<u64>(), fresh.random::<u64>());
}
