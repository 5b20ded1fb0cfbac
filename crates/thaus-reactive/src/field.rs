//! The diver-relative goal and the potentials of eqs. 11–15 with their analytic gradients.

use nalgebra::{Vector2, Vector3};
use thaus_core::angle::{diff, port_of, wrap};
use thaus_core::obstacle::Obstacle;

use crate::error::ReactiveError;
use crate::settings::ReactiveSettings;

/// Diver speed below which a diver keeps its last heading (docs/spec.md §1), in m/s.
pub const HEADING_SPEED_THRESHOLD: f64 = 1e-6;

/// Below this distance (m) the direction from a diver to the robot is numerical noise,
/// and the repulsion pushes along the diver's port direction instead.
const DIRECTION_EPS: f64 = 1e-12;

/// The heading of a diver from its velocity (docs/spec.md §1): the direction of (vx, vy), or
/// `previous` when the speed is below [`HEADING_SPEED_THRESHOLD`].
#[inline]
pub fn heading_from_velocity(vx: f64, vy: f64, previous: f64) -> f64 {
    if vx.hypot(vy) < HEADING_SPEED_THRESHOLD {
        wrap(previous)
    } else {
        vy.atan2(vx)
    }
}

/// The robot's pose and body velocity, in the state order (x, y, ψ, u, v, r) of the
/// coupled model and the robot EKF.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RobotState {
    /// World position x (north, m).
    pub x: f64,
    /// World position y (east, m).
    pub y: f64,
    /// Yaw ψ (rad, positive clockwise from +x).
    pub psi: f64,
    /// Surge velocity u (body x, m/s).
    pub u: f64,
    /// Sway velocity v (body y, to the right, m/s).
    pub v: f64,
    /// Yaw rate r (rad/s).
    pub r: f64,
}

impl RobotState {
    /// From the array (x, y, ψ, u, v, r).
    pub fn from_array(s: [f64; 6]) -> Self {
        Self {
            x: s[0],
            y: s[1],
            psi: s[2],
            u: s[3],
            v: s[4],
            r: s[5],
        }
    }

    /// The pose q = (x, y, ψ).
    pub fn pose(&self) -> Vector3<f64> {
        Vector3::new(self.x, self.y, self.psi)
    }

    /// The world-frame velocity (ẋ, ẏ) = (cos ψ·u − sin ψ·v, sin ψ·u + cos ψ·v) (docs/spec.md §1).
    pub fn world_velocity(&self) -> Vector2<f64> {
        let (s, c) = self.psi.sin_cos();
        Vector2::new(c * self.u - s * self.v, s * self.u + c * self.v)
    }
}

/// A diver: world position, world velocity and heading.
///
/// The heading is an input rather than derived here because docs/spec.md §1 makes it stateful
/// (a slow diver keeps its last heading); [`heading_from_velocity`] implements that rule.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DiverState {
    /// World position x (m).
    pub x: f64,
    /// World position y (m).
    pub y: f64,
    /// World velocity ẋ (m/s).
    pub vx: f64,
    /// World velocity ẏ (m/s).
    pub vy: f64,
    /// Heading (rad, positive clockwise from +x).
    pub heading: f64,
}

impl DiverState {
    /// A diver at rest at (x, y) with the given heading.
    pub fn at_rest(x: f64, y: f64, heading: f64) -> Self {
        Self {
            x,
            y,
            vx: 0.0,
            vy: 0.0,
            heading,
        }
    }

    /// The position (x, y).
    pub fn position(&self) -> Vector2<f64> {
        Vector2::new(self.x, self.y)
    }
}

/// The diver-relative goal q_goal = (x, y, ψ) and its velocity V_goal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Goal {
    /// Goal pose (x, y, ψ).
    pub pose: Vector3<f64>,
    /// Goal velocity (ẋ, ẏ, ψ̇) used by velocity matching (eq. 16).
    pub velocity: Vector3<f64>,
}

/// The potential field of eqs. 11–15 for validated [`ReactiveSettings`]: stateless, cheap
/// to copy, and usable on a grid (Fig. 11) as well as inside [`crate::ReactiveController`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PotentialField {
    settings: ReactiveSettings,
}

impl PotentialField {
    /// A field with `settings`, after [`ReactiveSettings::validate`].
    ///
    /// # Errors
    ///
    /// `ReactiveError::Input` naming the first bad setting and its value (see
    /// `ReactiveSettings::validate`).
    pub fn new(settings: ReactiveSettings) -> Result<Self, ReactiveError> {
        settings.validate()?;
        Ok(Self { settings })
    }

    /// The settings.
    pub fn settings(&self) -> &ReactiveSettings {
        &self.settings
    }

    /// The goal relative to `diver`: `goal_port_offset` to its port side,
    /// p_g = p_D + o·(sin θ, −cos θ), with the heading pointed at the look-ahead point
    /// a = p_D + L·(cos θ, sin θ): ψ_g = atan2(a_y − p_g,y, a_x − p_g,x).
    ///
    /// The goal moves with the diver, V_goal = (ẋ_D, ẏ_D, 0): the rotation of the
    /// offset with the diver's turn rate is left out because a diver's heading rate is
    /// not part of its state (eqs. 24–25).
    pub fn goal(&self, diver: &DiverState) -> Goal {
        let s = &self.settings;
        let (sin, cos) = diver.heading.sin_cos();
        let port = port_of(diver.heading);
        let gx = diver.x + s.goal_port_offset * port[0];
        let gy = diver.y + s.goal_port_offset * port[1];
        let ax = diver.x + s.goal_lookahead * cos;
        let ay = diver.y + s.goal_lookahead * sin;
        let psi = wrap((ay - gy).atan2(ax - gx));
        Goal {
            pose: Vector3::new(gx, gy, psi),
            velocity: Vector3::new(diver.vx, diver.vy, 0.0),
        }
    }

    /// Whether the attractive position potential is on at `p`: every diver at least
    /// `attractive_off_radius` away.
    pub fn attractive_active(&self, p: &Vector2<f64>, divers: &[DiverState]) -> bool {
        let r2 = self.settings.attractive_off_radius * self.settings.attractive_off_radius;
        divers
            .iter()
            .all(|d| (p - d.position()).norm_squared() >= r2)
    }

    /// The attractive potential of eq. 12 per channel, U_att = ½ Σ_k ζ_k e_k², with
    /// e = (x − x_g, y − y_g, diff(ψ, ψ_g)); the position channels are zero when
    /// `position_on` is false (within the switch-off radius of a diver).
    pub fn attractive_potential(&self, q: &Vector3<f64>, goal: &Goal, position_on: bool) -> f64 {
        let e = error(q, goal);
        let z = &self.settings.zeta;
        let pos = if position_on {
            z[0] * e[0] * e[0] + z[1] * e[1] * e[1]
        } else {
            0.0
        };
        0.5 * (pos + z[2] * e[2] * e[2])
    }

    /// The gradient of eq. 13, ∇U_att = ζ ⊙ (q − q_goal), with the same switch.
    pub fn attractive_gradient(
        &self,
        q: &Vector3<f64>,
        goal: &Goal,
        position_on: bool,
    ) -> Vector3<f64> {
        let e = error(q, goal);
        let z = &self.settings.zeta;
        if position_on {
            Vector3::new(z[0] * e[0], z[1] * e[1], z[2] * e[2])
        } else {
            Vector3::new(0.0, 0.0, z[2] * e[2])
        }
    }

    /// The repulsive potential of eq. 14 of one diver at position `p`:
    /// U_rep = ½η(1/D − 1/Q*)² for D ≤ Q*, 0 beyond; D is the centre-to-centre distance.
    /// Below `min_distance` it continues linearly in D with the slope it has there, so
    /// it stays finite (and C¹) down to D = 0.
    pub fn repulsive_potential(&self, p: &Vector2<f64>, diver: &DiverState) -> f64 {
        let s = &self.settings;
        let d = (p - diver.position()).norm();
        if d >= s.q_star {
            return 0.0;
        }
        let dm = d.max(s.min_distance);
        let a = 1.0 / dm - 1.0 / s.q_star;
        let u = 0.5 * s.eta * a * a;
        if d >= s.min_distance {
            u
        } else {
            u + self.repulsive_slope() * (s.min_distance - d)
        }
    }

    /// The gradient of eq. 15 of one diver, ∇U_rep = η(1/Q* − 1/D)(1/D²)∇D with
    /// ∇D = (p − p_D)/D; zero for D ≥ Q*. Below `min_distance` its magnitude is capped at
    /// the value there; when the robot sits on the diver's centre (D < 1e-12 m), where
    /// ∇D is undefined, −∇U_rep pushes along the diver's port direction (toward the
    /// reference goal).
    pub fn repulsive_gradient(&self, p: &Vector2<f64>, diver: &DiverState) -> Vector2<f64> {
        let s = &self.settings;
        let delta = p - diver.position();
        let d = delta.norm();
        if d >= s.q_star {
            return Vector2::zeros();
        }
        let grad_d = if d > DIRECTION_EPS {
            delta / d
        } else {
            let port = port_of(diver.heading);
            Vector2::new(port[0], port[1])
        };
        let slope = if d >= s.min_distance {
            s.eta * (1.0 / s.q_star - 1.0 / d) / (d * d)
        } else {
            -self.repulsive_slope()
        };
        grad_d * slope
    }

    /// |dU_rep/dD| at `min_distance`, the cap of the repulsive gradient's magnitude.
    pub fn repulsive_slope(&self) -> f64 {
        let s = &self.settings;
        let dm = s.min_distance;
        s.eta * (1.0 / dm - 1.0 / s.q_star) / (dm * dm)
    }

    /// The repulsive potential of a static structure at `p`: eq. 14's form on the
    /// distance D_s from `p` to the structure's boundary (negative inside),
    /// U_s = ½η_s(1/D_s − 1/Q*_s)² for D_s ≤ Q*_s, 0 beyond, continued linearly in D_s
    /// below `structure_min_distance` with the slope there (so it is finite and C¹
    /// everywhere, inside the structure too).
    pub fn structure_potential(&self, p: &Vector2<f64>, structure: &Obstacle) -> f64 {
        let s = &self.settings;
        let d = structure.signed_distance(p);
        if d >= s.structure_q_star {
            return 0.0;
        }
        let dm = d.max(s.structure_min_distance);
        let a = 1.0 / dm - 1.0 / s.structure_q_star;
        let u = 0.5 * s.structure_eta * a * a;
        if d >= s.structure_min_distance {
            u
        } else {
            u + self.structure_slope() * (s.structure_min_distance - d)
        }
    }

    /// The gradient of [`Self::structure_potential`]: η_s(1/Q*_s − 1/D_s)(1/D_s²)∇D_s,
    /// with ∇D_s the unit direction away from the structure
    /// ([`Obstacle::distance_and_direction`]); zero for D_s ≥ Q*_s, of magnitude
    /// [`Self::structure_slope`] below `structure_min_distance`.
    pub fn structure_gradient(&self, p: &Vector2<f64>, structure: &Obstacle) -> Vector2<f64> {
        let s = &self.settings;
        let (d, away) = structure.distance_and_direction(p);
        if d >= s.structure_q_star {
            return Vector2::zeros();
        }
        let slope = if d >= s.structure_min_distance {
            s.structure_eta * (1.0 / s.structure_q_star - 1.0 / d) / (d * d)
        } else {
            -self.structure_slope()
        };
        away * slope
    }

    /// |dU_s/dD_s| at `structure_min_distance`, the cap of a structure's repulsive force.
    pub fn structure_slope(&self) -> f64 {
        let s = &self.settings;
        let dm = s.structure_min_distance;
        s.structure_eta * (1.0 / dm - 1.0 / s.structure_q_star) / (dm * dm)
    }

    /// [`Self::potential`] plus the repulsion of every structure of `structures`.
    pub fn potential_with_structures(
        &self,
        q: &Vector3<f64>,
        divers: &[DiverState],
        structures: &[Obstacle],
        goal: &Goal,
    ) -> f64 {
        let p = q.xy();
        let u = self.potential(q, divers, goal);
        structures
            .iter()
            .fold(u, |acc, o| acc + self.structure_potential(&p, o))
    }

    /// The gradient of [`Self::potential_with_structures`] with respect to (x, y, ψ).
    pub fn gradient_with_structures(
        &self,
        q: &Vector3<f64>,
        divers: &[DiverState],
        structures: &[Obstacle],
        goal: &Goal,
    ) -> Vector3<f64> {
        let p = q.xy();
        let mut g = self.gradient(q, divers, goal);
        for o in structures {
            let r = self.structure_gradient(&p, o);
            g.x += r.x;
            g.y += r.y;
        }
        g
    }

    /// The total potential of eq. 11 at pose q = (x, y, ψ), U = U_att + Σ_i U_rep,i, with
    /// the attractive position potential off within the switch radius of any diver.
    pub fn potential(&self, q: &Vector3<f64>, divers: &[DiverState], goal: &Goal) -> f64 {
        let p = q.xy();
        let on = self.attractive_active(&p, divers);
        let rep: f64 = divers.iter().map(|d| self.repulsive_potential(&p, d)).sum();
        self.attractive_potential(q, goal, on) + rep
    }

    /// The gradient ∇U of [`Self::potential`] with respect to (x, y, ψ).
    pub fn gradient(&self, q: &Vector3<f64>, divers: &[DiverState], goal: &Goal) -> Vector3<f64> {
        let p = q.xy();
        let on = self.attractive_active(&p, divers);
        let mut g = self.attractive_gradient(q, goal, on);
        for d in divers {
            let r = self.repulsive_gradient(&p, d);
            g.x += r.x;
            g.y += r.y;
        }
        g
    }

    /// The position part of U at (x, y), the robot heading taken equal to the goal's:
    /// the scalar field of Fig. 11 for a grid.
    pub fn potential_xy(&self, x: f64, y: f64, divers: &[DiverState], goal: &Goal) -> f64 {
        self.potential(&Vector3::new(x, y, goal.pose.z), divers, goal)
    }

    /// The position part of ∇U at (x, y) (the arrows of Fig. 11); the force on the
    /// robot is its negative.
    pub fn gradient_xy(&self, x: f64, y: f64, divers: &[DiverState], goal: &Goal) -> Vector2<f64> {
        self.gradient(&Vector3::new(x, y, goal.pose.z), divers, goal)
            .xy()
    }
}

/// q − q_goal with the heading error wrapped.
#[inline]
pub(crate) fn error(q: &Vector3<f64>, goal: &Goal) -> Vector3<f64> {
    Vector3::new(q.x - goal.pose.x, q.y - goal.pose.y, diff(q.z, goal.pose.z))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};
    use thaus_core::testing::{assert_close, is_close};

    fn field() -> PotentialField {
        PotentialField::new(ReactiveSettings::default()).unwrap()
    }

    #[test]
    fn s3_goal_is_one_metre_to_port_heading_45_degrees() {
        // Spec S3: diver static at (0, 0), heading 0; goal (0, −1), ψ_goal = 45°.
        let g = field().goal(&DiverState::at_rest(0.0, 0.0, 0.0));
        assert_close(0.0, g.pose.x, 0.0, 1e-12);
        assert_close(-1.0, g.pose.y, 0.0, 1e-12);
        assert_close(45f64.to_radians(), g.pose.z, 0.0, 1e-12);
        assert_eq!(g.velocity, Vector3::zeros());
    }

    #[test]
    fn goal_turns_with_the_diver_and_follows_the_offsets() {
        // Heading +90° (toward +y): port is +x, the look-ahead point is +y of the diver.
        let s = ReactiveSettings {
            goal_port_offset: 2.0,
            goal_lookahead: 2.0,
            ..Default::default()
        };
        let f = PotentialField::new(s).unwrap();
        let d = DiverState {
            x: 1.0,
            y: 1.0,
            vx: 0.0,
            vy: 0.25,
            heading: FRAC_PI_2,
        };
        let g = f.goal(&d);
        assert_close(3.0, g.pose.x, 0.0, 1e-12);
        assert_close(1.0, g.pose.y, 0.0, 1e-12);
        assert_close(3.0 * FRAC_PI_4, g.pose.z, 0.0, 1e-12);
        assert_eq!(g.velocity, Vector3::new(0.0, 0.25, 0.0));
    }

    #[test]
    fn heading_from_velocity_keeps_last_heading_when_slow() {
        assert_close(FRAC_PI_2, heading_from_velocity(0.0, 0.3, 0.0), 0.0, 1e-15);
        assert_eq!(heading_from_velocity(1e-7, 0.0, 1.0), 1.0);
        assert_close(-PI, heading_from_velocity(0.0, 0.0, PI), 0.0, 1e-15);
    }

    #[test]
    fn repulsion_is_zero_beyond_q_star() {
        let f = field();
        let d = DiverState::at_rest(0.2, -0.3, 0.4);
        for k in 0..64 {
            let a = k as f64 * 0.1;
            for r in [0.800_000_1, 0.8001, 1.0, 3.0] {
                let p = Vector2::new(0.2 + r * a.cos(), -0.3 + r * a.sin());
                assert_eq!(f.repulsive_potential(&p, &d), 0.0);
                assert_eq!(f.repulsive_gradient(&p, &d), Vector2::zeros());
            }
        }
    }

    #[test]
    fn repulsion_at_the_diver_centre_is_finite_capped_and_to_port() {
        let f = field();
        let d = DiverState::at_rest(1.0, 2.0, 0.3);
        let p = d.position();
        let g = f.repulsive_gradient(&p, &d);
        let u = f.repulsive_potential(&p, &d);
        assert!(g.iter().all(|v| v.is_finite()) && u.is_finite());
        assert_close(f.repulsive_slope(), g.norm(), 1e-12, 0.0);
        let port = port_of(0.3);
        // The force −∇U pushes to port.
        assert_close(
            1.0,
            (-g / g.norm()).dot(&Vector2::new(port[0], port[1])),
            0.0,
            1e-12,
        );
        // Capped: no larger anywhere inside min_distance, and continuous at it.
        let dm = f.settings().min_distance;
        let just_outside = Vector2::new(1.0 + dm * 1.000001, 2.0);
        assert_close(
            f.repulsive_slope(),
            f.repulsive_gradient(&just_outside, &d).norm(),
            1e-4,
            0.0,
        );
    }

    #[test]
    fn attractive_switches_off_within_radius_but_yaw_stays() {
        let f = field();
        let divers = [DiverState::at_rest(0.0, 0.0, 0.0)];
        let goal = f.goal(&divers[0]);
        let q_in = Vector3::new(0.0, 0.49, 0.0);
        let q_out = Vector3::new(0.0, 0.51, 0.0);
        assert!(!f.attractive_active(&q_in.xy(), &divers));
        assert!(f.attractive_active(&q_out.xy(), &divers));
        let g_in = f.attractive_gradient(&q_in, &goal, false);
        assert_eq!((g_in.x, g_in.y), (0.0, 0.0));
        assert_close(-4.0 * FRAC_PI_4, g_in.z, 1e-12, 0.0);
        let g_out = f.attractive_gradient(&q_out, &goal, true);
        assert_close(10.0 * 1.51, g_out.y, 1e-12, 0.0);
    }

    fn all_distances(p: &Vector2<f64>, divers: &[DiverState]) -> impl Iterator<Item = f64> {
        divers.iter().map(move |d| (p - d.position()).norm())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(400))]

        #[test]
        fn gradient_matches_central_finite_differences(
            x in -2.0..2.0f64, y in -2.0..2.0f64, psi in -3.0..3.0f64,
            d1 in (-1.5..1.5f64, -1.5..1.5f64, -3.0..3.0f64),
            d2 in (-1.5..1.5f64, -1.5..1.5f64, -3.0..3.0f64),
            two in any::<bool>(),
        ) {
            let f = field();
            let s = *f.settings();
            let mut divers = vec![DiverState::at_rest(d1.0, d1.1, d1.2)];
            if two {
                divers.push(DiverState::at_rest(d2.0, d2.1, d2.2));
            }
            let goal = f.goal(&divers[0]);
            let q = Vector3::new(x, y, psi);
            let h = 1e-6;
            // Stay away from the kinks: D = Q*, the 0.5 m switch, the cone tip at D = 0
            // and the heading wrap at ±π from the goal heading.
            let margin = 10.0 * h;
            for dist in all_distances(&q.xy(), &divers) {
                prop_assume!((dist - s.q_star).abs() > margin);
                prop_assume!((dist - s.attractive_off_radius).abs() > margin);
                prop_assume!(dist > 1e-2);
            }
            prop_assume!(diff(psi, goal.pose.z).abs() < PI - 1e-3);
            let g = f.gradient(&q, &divers, &goal);
            for k in 0..3 {
                let mut qp = q;
                let mut qm = q;
                qp[k] += h;
                qm[k] -= h;
                let fd = (f.potential(&qp, &divers, &goal) - f.potential(&qm, &divers, &goal)) / (2.0 * h);
                prop_assert!(is_close(g[k], fd, 1e-5, 1e-5), "channel {k}: analytic {} fd {fd}", g[k]);
            }
        }

        #[test]
        fn structure_gradient_matches_central_finite_differences(
            x in -3.0..3.0f64, y in -3.0..3.0f64, psi in -3.0..3.0f64,
            cx in -1.0..1.0f64, cy in -1.0..1.0f64, r in 0.1..1.0f64, circle in any::<bool>(),
        ) {
            let f = field();
            let s = *f.settings();
            let o = if circle {
                Obstacle::circle("o", [cx, cy], r).unwrap()
            } else {
                Obstacle::polygon("o", &[[cx, cy], [cx + r, cy], [cx + 0.5 * r, cy + r]]).unwrap()
            };
            let divers = [DiverState::at_rest(10.0, 10.0, 0.0)];
            let goal = f.goal(&divers[0]);
            let q = Vector3::new(x, y, psi);
            let h = 1e-6;
            let d = o.signed_distance(&q.xy());
            // Away from the kinks: D = Q*_s, the cap and a polygon's medial axis inside.
            prop_assume!((d - s.structure_q_star).abs() > 10.0 * h);
            prop_assume!((d - s.structure_min_distance).abs() > 10.0 * h);
            prop_assume!(d > 1e-3);
            prop_assume!(diff(psi, goal.pose.z).abs() < PI - 1e-3);
            let g = f.gradient_with_structures(&q, &divers, std::slice::from_ref(&o), &goal);
            for k in 0..2 {
                let mut qp = q;
                let mut qm = q;
                qp[k] += h;
                qm[k] -= h;
                let u = |q: &Vector3<f64>| f.potential_with_structures(q, &divers, std::slice::from_ref(&o), &goal);
                let fd = (u(&qp) - u(&qm)) / (2.0 * h);
                prop_assert!(is_close(g[k], fd, 1e-5, 1e-5), "channel {k}: analytic {} fd {fd}", g[k]);
            }
            // Without structures the field is the diver field, bit for bit.
            prop_assert_eq!(f.gradient_with_structures(&q, &divers, &[], &goal), f.gradient(&q, &divers, &goal));
        }

        #[test]
        fn structure_force_points_away_and_is_capped(
            x in -3.0..3.0f64, y in -3.0..3.0f64,
        ) {
            let f = field();
            let o = Obstacle::polygon("pier", &[[0.0, 0.0], [1.0, 0.0], [1.0, 2.0], [0.0, 2.0]]).unwrap();
            let p = Vector2::new(x, y);
            let (d, away) = o.distance_and_direction(&p);
            let force = -f.structure_gradient(&p, &o);
            prop_assert!(force.iter().all(|v| v.is_finite()));
            prop_assert!(force.norm() <= f.structure_slope() * (1.0 + 1e-12));
            if d < f.settings().structure_q_star - 1e-9 {
                prop_assert!(force.norm() > 0.0);
                prop_assert!(is_close(1.0, force.dot(&away) / force.norm(), 0.0, 1e-9));
            } else {
                prop_assert_eq!(force, Vector2::zeros());
            }
        }

        #[test]
        fn repulsive_force_points_away_from_the_diver(
            r in 0.0..0.799f64, a in -PI..PI, dx in -3.0..3.0f64, dy in -3.0..3.0f64, h in -PI..PI,
        ) {
            let f = field();
            let d = DiverState::at_rest(dx, dy, h);
            let p = Vector2::new(dx + r * a.cos(), dy + r * a.sin());
            let force = -f.repulsive_gradient(&p, &d);
            prop_assert!(force.iter().all(|v| v.is_finite()));
            prop_assert!(force.norm() > 0.0);
            prop_assert!(force.norm() <= f.repulsive_slope() * (1.0 + 1e-12));
            if r > 1e-9 {
                let away = (p - d.position()) / r;
                prop_assert!(is_close(1.0, force.dot(&away) / force.norm(), 0.0, 1e-9));
            }
        }
    }
}
