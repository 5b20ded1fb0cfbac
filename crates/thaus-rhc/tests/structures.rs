//! Static structures as chance constraints (`Problem::obstacles`): safety on generated
//! sites, checked independently of the planner's own margins, the honesty of the labels
//! when a structure is in the way, and the validation of the structures.

mod common;

use std::f64::consts::PI;

use common::{s5_diver, s5_robot};
use nalgebra::Matrix2;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError, TestRunner};
use thaus_core::Gaussian;
use thaus_core::obstacle::Obstacle;
use thaus_rhc::{ChanceCovariance, Plan, PlanStatus, Planner, Problem, Propagation, ScpSettings};

/// The convex hull of `points`, counter-clockwise, without collinear vertices (Andrew's
/// monotone chain).
fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p = points.to_vec();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: &[f64; 2], a: &[f64; 2], b: &[f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for q in iter {
            while hull.len() >= start + 2
                && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], q) <= 1e-9
            {
                hull.pop();
            }
            hull.push(*q);
        }
        hull.pop();
    }
    hull
}

fn area(v: &[[f64; 2]]) -> f64 {
    let n = v.len();
    0.5 * (0..n)
        .map(|k| v[k][0] * v[(k + 1) % n][1] - v[(k + 1) % n][0] * v[k][1])
        .sum::<f64>()
}

/// The covariance every chance constraint of stage i reads, recomputed from the plan's
/// controls and reported beliefs alone (the beliefs themselves are checked against an
/// EKF in `planner.rs`): the prediction A_{i−1}Σ_{i−1}A_{i−1}ᵀ + W, or Σ_i, or the
/// open-loop chain of the first stages; its position block.
fn chance_pp(problem: &Problem, plan: &Plan) -> Vec<Matrix2<f64>> {
    let t = &plan.trajectory;
    let model = &problem.model;
    let w = model.process_noise();
    let mut out = vec![Matrix2::zeros(); problem.horizon + 1];
    let mut ol = t.covariances()[0];
    for (i, slot) in out.iter_mut().enumerate().skip(1) {
        let (_, a, _) = model.step_with_jacobians(&t.means()[i - 1], t.control(i - 1));
        let s = if i <= problem.open_loop_stages {
            ol = a * ol * a.transpose() + w;
            ol
        } else if problem.chance_covariance == ChanceCovariance::Predicted {
            a * t.covariances()[i - 1] * a.transpose() + w
        } else {
            t.covariances()[i]
        };
        *slot = s.fixed_view::<2, 2>(0, 0).into_owned();
    }
    out
}

/// Every structure's constraint at every stage of a plan labelled feasible, from the
/// definitions: a circle's exact probability of contact (the exact routine of
/// `thaus-chance`, not κ) is at most δ, and for a polygon some face's linear chance
/// constraint at level β holds (the largest margin over all faces is ≥ 0, within the
/// violation tolerance).
fn check_structures(problem: &Problem, plan: &Plan, tol: f64) -> Result<(), TestCaseError> {
    let t = &plan.trajectory;
    let s = chance_pp(problem, plan);
    let z = thaus_chance::LinearChance::new(problem.beta).unwrap().z();
    let delta = problem.collision.delta;
    let rr = problem.collision.robot_radius;
    for (i, si) in s.iter().enumerate().skip(1) {
        let reported = t.chance_position_covariance(i);
        prop_assert!(
            (reported - si).abs().max() <= 1e-9 * si.abs().max(),
            "stage {i}: chance covariance {reported} against {si}"
        );
        let p = t.means()[i].fixed_rows::<2>(0).into_owned();
        for (o, obstacle) in problem.obstacles.iter().enumerate() {
            match obstacle {
                Obstacle::Circle { centre, radius } => {
                    let prob = thaus_chance::collision_probability(&(p - centre), rr + radius, si)
                        .unwrap();
                    prop_assert!(
                        prob <= delta * (1.0 + 1e-6),
                        "stage {i}, circle {o}: P(contact) = {prob} > δ = {delta} ({:?})",
                        plan.status
                    );
                }
                Obstacle::Polygon { faces, .. } => {
                    let best = faces
                        .iter()
                        .map(|f| {
                            let var = (f.normal.transpose() * si * f.normal)[0];
                            f.margin(&p) - rr - z * var.sqrt()
                        })
                        .fold(f64::NEG_INFINITY, f64::max);
                    prop_assert!(
                        best >= -tol,
                        "stage {i}, polygon {o}: margin {best} at level β ({:?})",
                        plan.status
                    );
                }
            }
        }
    }
    Ok(())
}

/// A generated site: up to two circles and up to one convex polygon (the hull of random
/// points) near the S5 path, which runs from the origin to about (3.3, 0.5).
fn site() -> impl Strategy<Value = Vec<Obstacle>> {
    let circle = (0.3..4.0f64, -1.5..2.0f64, 0.1..0.5f64);
    let polygon = (
        0.5..4.0f64,
        -1.5..2.0f64,
        prop::collection::vec((-0.8..0.8f64, -0.8..0.8f64), 3..=7),
    );
    (
        prop::collection::vec(circle, 0..=2),
        prop::option::of(polygon),
    )
        .prop_map(|(circles, polygon)| {
            let mut out: Vec<Obstacle> = circles
                .into_iter()
                .map(|(x, y, r)| Obstacle::circle("c", [x, y], r).unwrap())
                .collect();
            if let Some((x, y, pts)) = polygon {
                let pts: Vec<[f64; 2]> = pts.iter().map(|(a, b)| [x + a, y + b]).collect();
                let hull = convex_hull(&pts);
                if hull.len() >= 3
                    && area(&hull) > 0.05
                    && let Ok(p) = Obstacle::polygon("p", &hull)
                {
                    out.push(p);
                }
            }
            out
        })
        .prop_filter("at least one structure", |o| !o.is_empty())
}

/// The settings of a case: an iteration budget of 1, 3 or 30 with the default
/// tolerances, or (half the cases) the tight tolerances under which S5 converges, with the
/// first-order-correct subproblems.
fn settings(budget: u8) -> ScpSettings {
    match budget {
        0 => ScpSettings {
            max_iterations: 1,
            ..ScpSettings::default()
        },
        1 => ScpSettings {
            max_iterations: 3,
            ..ScpSettings::default()
        },
        2 => ScpSettings::default(),
        _ => ScpSettings {
            max_iterations: 200,
            reduction_tolerance: 1e-10,
            step_tolerance: 1e-7,
            constraint_sensitivity: true,
            ..ScpSettings::default()
        },
    }
}

/// Safety on generated sites: random circles and convex polygons near the S5 path,
/// random starts (position and heading), OL and PCL, the three chance covariances, and
/// budgets from one SCP iteration to the tight tolerances. Every plan labelled feasible
/// (`converged`, or `budget_exceeded` with a feasible plan) satisfies every structure's
/// constraint by the definitions above; enough of them are feasible, and enough
/// converged, that the check checks something.
#[test]
fn plans_labelled_safe_keep_clear_of_generated_structures() {
    let mut runner = TestRunner::new(Config {
        cases: 96,
        ..Config::default()
    });
    use std::cell::Cell;
    let (feasible, converged, infeasible) = (Cell::new(0), Cell::new(0), Cell::new(0));
    // A start well clear of every structure (at least 0.7 m between the robot's disc and
    // it), so that most cases have feasible plans; OL in a quarter of the cases (its
    // open-loop covariances make most generated sites infeasible).
    let strategy = (
        site(),
        (-0.5..0.5f64, -0.5..0.5f64, -PI..PI),
        0u8..3,
        prop::bool::weighted(0.25),
        0u8..6,
    )
        .prop_filter(
            "a start clear of the structures",
            |(site, (x, y, _), ..)| {
                let p = nalgebra::Vector2::new(*x, *y);
                site.iter().all(|o| o.signed_distance(&p) >= 0.5 + 0.7)
            },
        );
    runner
        .run(&strategy, |(obstacles, (x, y, psi), cov, ol, budget)| {
            let mode = if ol {
                Propagation::OpenLoop
            } else {
                Propagation::PartiallyClosedLoop
            };
            let mut problem = Problem::s5(mode).with_obstacles(obstacles);
            match cov {
                0 => {}
                1 => problem.chance_covariance = ChanceCovariance::Predicted,
                _ => problem.open_loop_stages = 4,
            }
            let mut planner = Planner::new(problem.clone(), settings(budget)).unwrap();
            let mut robot: Gaussian<6> = s5_robot();
            robot.mean[0] = x;
            robot.mean[1] = y;
            robot.mean[2] = psi;
            let tol = planner.settings().scp.violation_tolerance;
            let plan = planner.step(&robot, &[s5_diver()]).unwrap().clone();
            if !plan.is_feasible() {
                infeasible.set(infeasible.get() + 1);
                prop_assert!(plan.status.fallback().is_some());
                return Ok(());
            }
            feasible.set(feasible.get() + 1);
            if plan.status == PlanStatus::Converged {
                converged.set(converged.get() + 1);
                prop_assert!(plan.info.nlp_kkt.residual <= planner.settings().scp.kkt_tolerance);
            }
            prop_assert!(plan.trajectory.max_violation() <= tol);
            prop_assert!(plan.trajectory.max_obstacle_violation() <= tol);
            check_structures(&problem, &plan, tol)
        })
        .unwrap();
    let (feasible, converged) = (feasible.get(), converged.get());
    eprintln!(
        "{feasible} feasible ({converged} converged), {} infeasible",
        infeasible.get()
    );
    assert!(feasible >= 48, "only {feasible} of 96 plans feasible");
    assert!(converged >= 8, "only {converged} of 96 plans converged");
}

fn s5_planner(obstacles: Vec<Obstacle>) -> Planner {
    let problem = Problem::s5(Propagation::PartiallyClosedLoop).with_obstacles(obstacles);
    Planner::new(problem, ScpSettings::default()).unwrap()
}

/// A plan through a structure is never labelled safe: a start inside a circle or a
/// polygon is `infeasible` with a flagged fallback; the S5 plan, judged with a piling
/// placed on its path, violates the piling's constraint; and a pier across the whole tank
/// between the robot and its goal is not crossed by any plan labelled feasible.
#[test]
fn a_plan_through_a_structure_is_not_labelled_safe() {
    let inside = [
        Obstacle::circle("c", [0.1, -0.1], 0.4).unwrap(),
        Obstacle::polygon("p", &[[-0.5, -0.5], [0.6, -0.4], [0.5, 0.7], [-0.4, 0.5]]).unwrap(),
    ];
    for o in inside {
        let mut planner = s5_planner(vec![o.clone()]);
        let plan = planner.step(&s5_robot(), &[s5_diver()]).unwrap();
        assert!(
            matches!(plan.status, PlanStatus::Infeasible(_)),
            "{o:?}: {:?}",
            plan.status
        );
        assert!(!plan.is_feasible() && plan.status.fallback().is_some());
        assert!(plan.trajectory.max_obstacle_violation() > 0.0);
        assert!(plan.trajectory.obstacle_margin(1, 0) < 0.0);
        assert!(plan.info.nlp_kkt.feasibility > 0.0);
    }

    // The S5 plan without structures, then a piling where it passes at stage 8.
    let mut free = s5_planner(Vec::new());
    let path = free.step(&s5_robot(), &[s5_diver()]).unwrap().clone();
    assert!(path.is_feasible());
    let p8 = path.trajectory.means()[8];
    let piling = Obstacle::circle("c", [p8[0], p8[1]], 0.2).unwrap();
    let mut planner = s5_planner(vec![piling]);
    let (_, violation) = planner
        .evaluate(&s5_robot(), &[s5_diver()], path.trajectory.controls())
        .unwrap();
    assert!(
        violation > 1.0,
        "the S5 path through the piling: violation {violation}"
    );
    let plan = planner.step(&s5_robot(), &[s5_diver()]).unwrap();
    if plan.is_feasible() {
        assert!(plan.trajectory.max_obstacle_violation() <= 1e-6);
        let t = &plan.trajectory;
        for i in 1..=t.horizon() {
            let p = t.obstacle_collision_probability(i, 0).unwrap();
            assert!(p <= 0.01 * (1.0 + 1e-6), "stage {i}: P = {p}");
        }
    }

    // A pier from wall to wall, x ∈ [1.5, 2.5]: the goal (beyond it) is unreachable, and
    // a plan labelled feasible stays on the robot's side, its disc clear of x = 1.5.
    let pier = Obstacle::polygon("p", &[[1.5, -5.0], [2.5, -5.0], [2.5, 5.0], [1.5, 5.0]]).unwrap();
    let mut held = 0;
    for mode in [Propagation::PartiallyClosedLoop, Propagation::OpenLoop] {
        let problem = Problem::s5(mode).with_obstacles(vec![pier.clone()]);
        let mut planner = Planner::new(problem, ScpSettings::default()).unwrap();
        let plan = planner.step(&s5_robot(), &[s5_diver()]).unwrap();
        let t = &plan.trajectory;
        if !plan.is_feasible() {
            assert!(plan.status.fallback().is_some());
            continue;
        }
        for i in 1..=t.horizon() {
            let x = t.means()[i][0];
            assert!(x <= 1.5 - 0.5, "{mode:?} stage {i}: x = {x}");
            // The face held is the pier's western face, x = 1.5 (outward normal −x).
            let k = t.obstacle_face(i, 0).unwrap();
            assert_eq!(
                t.obstacles()[0].faces()[k].normal,
                nalgebra::Vector2::new(-1.0, 0.0)
            );
        }
        held += 1;
    }
    // PCL (measured: `budget_exceeded`, stopped at x = 0.61 m) plans on its side.
    assert!(
        held >= 1,
        "no plan labelled feasible: the check checked nothing"
    );
}

/// Structures of bad geometry, and circles outside κ's certified range, are refused with
/// the field named; the floor on the robot's position spread that the range check relies
/// on holds along plans in every covariance setting.
#[test]
fn structures_are_validated_and_the_sigma_floor_holds() {
    use nalgebra::Vector2;
    let field = |obstacles: Vec<Obstacle>, problem: Problem| {
        let e = Planner::new(problem.with_obstacles(obstacles), ScpSettings::default())
            .err()
            .expect("refused");
        match e {
            thaus_rhc::RhcError::Input(e) => e.field().to_owned(),
            e => panic!("{e}"),
        }
    };
    let s5 = || Problem::s5(Propagation::PartiallyClosedLoop);
    let bad_circle = Obstacle::Circle {
        centre: Vector2::new(1.0, 1.0),
        radius: -0.2,
    };
    let ok = Obstacle::circle("c", [3.0, 3.0], 0.3).unwrap();
    assert_eq!(
        field(vec![ok.clone(), bad_circle], s5()),
        "obstacles[1].radius"
    );
    let Obstacle::Polygon {
        vertices,
        mut faces,
    } = Obstacle::polygon("p", &[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]).unwrap()
    else {
        unreachable!()
    };
    faces[1].offset += 0.1;
    let tampered = Obstacle::Polygon { vertices, faces };
    assert_eq!(field(vec![tampered], s5()), "obstacles[0].faces");
    let nan = Obstacle::Circle {
        centre: Vector2::new(f64::NAN, 1.0),
        radius: 0.2,
    };
    assert_eq!(field(vec![nan], s5()), "obstacles[0].centre[0]");

    // A robot whose position can be known to 1e-7 m: R/σ_min can reach 8e6, beyond the
    // range on which κ is certified; so can a robot without process noise on its pose.
    let mut precise = s5();
    precise.model = precise
        .model
        .with_process_noise(nalgebra::Matrix6::identity() * 1e-14)
        .unwrap();
    precise.v = nalgebra::Matrix3::identity() * 1e-14;
    assert!(precise.sigma_floor() < 1e-7);
    let err = Planner::new(
        precise.clone().with_obstacles(vec![ok.clone()]),
        ScpSettings::default(),
    )
    .err()
    .unwrap();
    assert!(err.to_string().starts_with("obstacles[0].radius"), "{err}");
    assert!(
        err.to_string().contains("1e6") || err.to_string().contains("1000000"),
        "{err}"
    );
    let mut noiseless = s5();
    noiseless.model = noiseless
        .model
        .with_process_noise(nalgebra::Matrix6::zeros())
        .unwrap();
    assert_eq!(noiseless.sigma_floor(), 0.0);
    assert_eq!(
        field(vec![ok.clone()], noiseless.clone()),
        "obstacles[0].radius"
    );
    // A polygon needs no κ: both are accepted with a polygon.
    let square = Obstacle::polygon("p", &[[3.0, 3.0], [4.0, 3.0], [4.0, 4.0], [3.0, 4.0]]).unwrap();
    for p in [precise, noiseless] {
        assert!(
            Planner::new(
                p.with_obstacles(vec![square.clone()]),
                ScpSettings::default()
            )
            .is_ok()
        );
    }

    // The floor: λ_min of every chance covariance's position block is at least floor².
    let mut checked = 0;
    for mode in [Propagation::PartiallyClosedLoop, Propagation::OpenLoop] {
        for (cc, ol) in [
            (ChanceCovariance::Updated, 0),
            (ChanceCovariance::Predicted, 0),
            (ChanceCovariance::Predicted, 4),
        ] {
            let mut problem = Problem::s5(mode).with_obstacles(vec![ok.clone()]);
            problem.chance_covariance = cc;
            problem.open_loop_stages = ol;
            // W_pp = V_pp = 0.04 I: the update of W by V is 0.02 I.
            let floor = problem.sigma_floor();
            assert!((floor - 0.02f64.sqrt()).abs() < 1e-12, "{floor}");
            let mut planner = Planner::new(problem, ScpSettings::default()).unwrap();
            let plan = planner.step(&s5_robot(), &[s5_diver()]).unwrap();
            let t = &plan.trajectory;
            for i in 1..=t.horizon() {
                let l = t
                    .chance_position_covariance(i)
                    .symmetric_eigenvalues()
                    .min();
                assert!(
                    l >= floor * floor * (1.0 - 1e-12),
                    "{mode:?} {cc:?} stage {i}: {l}"
                );
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 6 * 20);
}

/// What the trajectory reports of each structure, indexed by stage and structure after
/// the divers: faces for polygons only, κ and the exact probability for circles only,
/// margins consistent with κ.
#[test]
fn trajectory_reports_each_structure() {
    let circle = Obstacle::circle("c", [1.6, 0.4], 0.3).unwrap();
    let polygon =
        Obstacle::polygon("p", &[[2.4, -0.9], [3.4, -0.6], [3.2, 0.1], [2.3, -0.2]]).unwrap();
    let mut planner = s5_planner(vec![polygon.clone(), circle.clone()]);
    let plan = planner.step(&s5_robot(), &[s5_diver()]).unwrap();
    let t = &plan.trajectory;
    assert_eq!((t.obstacle_count(), t.diver_count()), (2, 1));
    assert_eq!(t.obstacles(), &[polygon.clone(), circle.clone()]);
    let (mut positive, mut distinct) = (0, 0);
    for i in 1..=t.horizon() {
        let k = t.obstacle_face(i, 0).unwrap();
        assert!(k < polygon.faces().len());
        assert!(t.obstacle_kappa(i, 0).is_nan());
        assert!(t.obstacle_collision_probability(i, 0).is_none());
        assert_eq!(t.obstacle_face(i, 1), None);
        let kappa = t.obstacle_kappa(i, 1);
        assert!(kappa > 0.0 && kappa.is_finite());
        // The circle's margin from its definition, on the reported chance covariance.
        let Obstacle::Circle { centre, .. } = &circle else {
            unreachable!()
        };
        let r = t.means()[i].fixed_rows::<2>(0) - centre;
        let s = t.chance_position_covariance(i);
        let md = (r.transpose() * s.try_inverse().unwrap() * r)[0].sqrt();
        let margin = md - kappa.sqrt();
        assert!((margin - t.obstacle_margin(i, 1)).abs() <= 1e-9 * (1.0 + margin.abs()));
        let p = t.obstacle_collision_probability(i, 1).unwrap();
        if margin >= 0.0 {
            positive += 1;
            assert!(
                p <= 0.01 * (1.0 + 1e-6),
                "stage {i}: P = {p}, margin {margin}"
            );
        }
        distinct += usize::from(t.obstacle_margin(i, 0) != t.obstacle_margin(i, 1));
    }
    assert_eq!(positive, t.horizon());
    assert_eq!(distinct, t.horizon());
    assert!(t.max_collision_violation() <= 1e-9 && t.max_obstacle_violation() <= 1e-6);
}

#[test]
#[should_panic(expected = "structure (1, 1) outside")]
fn a_structure_index_past_the_structures_panics() {
    let mut planner = s5_planner(vec![Obstacle::circle("c", [3.0, 3.0], 0.3).unwrap()]);
    let plan = planner.step(&s5_robot(), &[s5_diver()]).unwrap();
    plan.trajectory.obstacle_margin(1, 1);
}
