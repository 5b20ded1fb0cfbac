//! The goal-directed diver: the paper's planned extension of Sec. V-B.

use nalgebra::{Matrix2, Matrix2x4, Matrix4, Vector2};
use rand::Rng;
use thaus_core::validate;

use crate::error::DiverError;
use crate::model::{DiverModel, DiverState, c_d, f_d};
use crate::noise::{DiverNoise, NoiseFactors, check_dt};

/// Default nominal swimming speed v_nom (m/s): the speed of the moving diver of S4.
pub const DEFAULT_NOMINAL_SPEED: f64 = 0.25;
/// Default relaxation time T of the velocity toward the desired velocity (s): a diver
/// reaches cruise speed within a couple of kicks.
pub const DEFAULT_RELAX_TIME: f64 = 0.5;
/// Default arrival radius r (m). Linearised about the goal, the arrival obeys
/// T·p̈ + ṗ + (2v_nom/r)·p = 0, with damping ratio ζ = 1/(2√(2·v_nom·T/r)); the defaults
/// give ζ = 1.22, overdamped with margin so that the discrete map (whose start-of-step
/// hold on v_des costs some damping) still has real eigenvalues for every dt ≤ 0.5 s:
/// the diver stops at the goal without overshooting it, and its heading does not flip
/// back on arrival.
pub const DEFAULT_ARRIVAL_RADIUS: f64 = 1.5;

/// Where a goal-directed diver swims and how.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoalParams {
    /// The goal point g (m, world frame).
    pub goal: Vector2<f64>,
    /// Nominal speed v_nom ≥ 0 (m/s), the desired speed outside the arrival radius.
    pub nominal_speed: f64,
    /// Relaxation time T > 0 (s) of the velocity toward the desired velocity.
    pub relax_time: f64,
    /// Arrival radius r > 0 (m) inside which the desired speed falls to zero at g.
    pub arrival_radius: f64,
}

impl GoalParams {
    /// Swim toward `goal` with the default speed, relaxation time and arrival radius.
    pub fn toward(goal: Vector2<f64>) -> Self {
        Self {
            goal,
            nominal_speed: DEFAULT_NOMINAL_SPEED,
            relax_time: DEFAULT_RELAX_TIME,
            arrival_radius: DEFAULT_ARRIVAL_RADIUS,
        }
    }

    /// Checks every field (`diver.goal[0]`, `diver.goal[1]`, `diver.nominal_speed`,
    /// `diver.relax_time`, `diver.arrival_radius`).
    ///
    /// # Errors
    ///
    /// `DiverError::Input` naming the first bad field: `diver.goal[0]` or `diver.goal[1]` not
    /// finite, `diver.nominal_speed` not finite or negative, `diver.relax_time` or
    /// `diver.arrival_radius` not finite or ≤ 0.
    pub fn validate(&self) -> Result<(), DiverError> {
        validate::finite("diver.goal[0]", self.goal.x)?;
        validate::finite("diver.goal[1]", self.goal.y)?;
        validate::non_negative("diver.nominal_speed", self.nominal_speed)?;
        validate::positive("diver.relax_time", self.relax_time)?;
        validate::positive("diver.arrival_radius", self.arrival_radius)?;
        Ok(())
    }
}

/// A diver whose velocity relaxes toward a nominal speed aimed at a goal point.
///
/// Continuous model: ṗ = v, v̇ = (v_des(p) − v)/T + noise, with
/// v_des(p) = v_nom·σ(d/r)·(g − p)/d, d = ‖g − p‖, σ(u) = u(2 − u) for u < 1 and 1
/// beyond. Discrete map over dt (v_des held at its value at the start of the step, the
/// relaxation solved exactly, so it is stable for every dt > 0), α = e^(−dt/T):
///
/// v_i = v_des + α(v_{i−1} − v_des),  p_i = p_{i−1} + dt·v_des + T(1 − α)(v_{i−1} − v_des),
///
/// plus F_D ω^D with the same W_D as the constant-velocity model. As T → ∞ this is
/// A_D of eq. 25 exactly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoalDirected {
    dt: f64,
    params: GoalParams,
    alpha: f64,
    /// T(1 − α), the distance factor of the velocity error over one step.
    lag: f64,
    noise: NoiseFactors,
}

impl GoalDirected {
    /// A goal-directed diver at step `dt`, its noise given at the reference step 0.25 s
    /// and scaled to `dt` (docs/spec.md §3).
    ///
    /// # Errors
    ///
    /// `DiverError::Input` naming `diver.dt` when `dt` is not finite or ≤ 0, or the field that
    /// `GoalParams::validate` or `DiverNoise::validate` rejects.
    pub fn new(dt: f64, params: &GoalParams, noise: &DiverNoise) -> Result<Self, DiverError> {
        let dt = check_dt(dt)?;
        params.validate()?;
        noise.validate()?;
        let w_d = noise.w_d_at(dt);
        let f = f_d();
        let t = params.relax_time;
        // expm1 keeps T(1 − α) accurate (→ dt) for long relaxation times.
        let one_minus_alpha = -(-dt / t).exp_m1();
        Ok(Self {
            dt,
            params: *params,
            alpha: 1.0 - one_minus_alpha,
            lag: t * one_minus_alpha,
            noise: NoiseFactors::new(f, &w_d, noise.v_d),
        })
    }

    /// Toward `goal` with the default [`GoalParams::toward`] and docs/spec.md §3 noise.
    ///
    /// # Errors
    ///
    /// `DiverError::Input` naming `diver.dt` when `dt` is not finite or ≤ 0, or `diver.goal[0]` or
    /// `diver.goal[1]` when `goal` is not finite.
    pub fn reference(dt: f64, goal: Vector2<f64>) -> Result<Self, DiverError> {
        Self::new(dt, &GoalParams::toward(goal), &DiverNoise::default())
    }

    /// The parameters.
    pub fn params(&self) -> &GoalParams {
        &self.params
    }

    /// Moves the goal (a diver's task changes); the goal must be finite.
    ///
    /// # Errors
    ///
    /// `DiverError::Input` naming `diver.goal[0]` or `diver.goal[1]` when that coordinate is NaN or
    /// infinite; the goal is then unchanged.
    pub fn set_goal(&mut self, goal: Vector2<f64>) -> Result<(), DiverError> {
        validate::finite("diver.goal[0]", goal.x)?;
        validate::finite("diver.goal[1]", goal.y)?;
        self.params.goal = goal;
        Ok(())
    }

    /// The desired velocity v_des(p).
    #[inline]
    pub fn desired_velocity(&self, p: &Vector2<f64>) -> Vector2<f64> {
        let q = self.params.goal - p;
        let d = q.norm();
        let (v, r) = (self.params.nominal_speed, self.params.arrival_radius);
        if d >= r {
            q * (v / d)
        } else {
            // v·σ(d/r)/d = v·(2/r − d/r²): no division by d, so the goal itself is regular.
            q * (v * (2.0 / r - d / (r * r)))
        }
    }

    /// ∂v_des/∂p: −v_nom(I − eeᵀ)/d outside the arrival radius, with e = (g − p)/d, and
    /// v_nom(−2I/r + (d·I + (g − p)eᵀ)/r²) inside; continuous at d = r and equal to
    /// −(2v_nom/r)·I at the goal.
    #[inline]
    pub fn desired_velocity_jacobian(&self, p: &Vector2<f64>) -> Matrix2<f64> {
        let q = self.params.goal - p;
        let d = q.norm();
        let (v, r) = (self.params.nominal_speed, self.params.arrival_radius);
        let i = Matrix2::identity();
        if d >= r {
            (i - q * q.transpose() / (d * d)) * (-v / d)
        } else {
            let outer = if d > 0.0 {
                q * q.transpose() / d
            } else {
                Matrix2::zeros()
            };
            (i * (-2.0 / r) + (i * d + outer) / (r * r)) * v
        }
    }
}

impl DiverModel for GoalDirected {
    fn dt(&self) -> f64 {
        self.dt
    }

    #[inline]
    fn step(&self, x: &DiverState) -> DiverState {
        let p = Vector2::new(x[0], x[1]);
        let v = Vector2::new(x[2], x[3]);
        let vd = self.desired_velocity(&p);
        let err = v - vd;
        let p1 = p + vd * self.dt + err * self.lag;
        let v1 = vd + err * self.alpha;
        DiverState::new(p1.x, p1.y, v1.x, v1.y)
    }

    /// ∂p_i/∂p = I + (dt − T(1−α))·J, ∂p_i/∂v = T(1−α)·I, ∂v_i/∂p = (1−α)·J,
    /// ∂v_i/∂v = α·I, with J = ∂v_des/∂p ([`GoalDirected::desired_velocity_jacobian`]).
    #[inline]
    fn jacobian(&self, x: &DiverState) -> Matrix4<f64> {
        let jg = self.desired_velocity_jacobian(&Vector2::new(x[0], x[1]));
        let i = Matrix2::identity();
        let mut a = Matrix4::zeros();
        a.fixed_view_mut::<2, 2>(0, 0)
            .copy_from(&(i + jg * (self.dt - self.lag)));
        a.fixed_view_mut::<2, 2>(0, 2).copy_from(&(i * self.lag));
        a.fixed_view_mut::<2, 2>(2, 0)
            .copy_from(&(jg * (1.0 - self.alpha)));
        a.fixed_view_mut::<2, 2>(2, 2).copy_from(&(i * self.alpha));
        a
    }

    fn process_cov(&self) -> Matrix4<f64> {
        self.noise.q
    }

    fn measurement_matrix(&self) -> Matrix2x4<f64> {
        c_d()
    }

    fn measurement_cov(&self) -> Matrix2<f64> {
        self.noise.v_d
    }

    #[inline]
    fn sample_step<R: Rng + ?Sized>(&self, x: &DiverState, rng: &mut R) -> DiverState {
        self.step(x) + self.noise.sample_process(rng)
    }

    #[inline]
    fn sample_measurement<R: Rng + ?Sized>(&self, x: &DiverState, rng: &mut R) -> Vector2<f64> {
        self.noise.sample_measurement(x, rng)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cv::a_d;
    use crate::heading::state_heading;
    use proptest::prelude::*;
    use thaus_core::testing::{assert_close, is_close};

    fn model(goal: (f64, f64), v: f64, t: f64, r: f64, dt: f64) -> GoalDirected {
        let p = GoalParams {
            goal: Vector2::new(goal.0, goal.1),
            nominal_speed: v,
            relax_time: t,
            arrival_radius: r,
        };
        GoalDirected::new(dt, &p, &DiverNoise::default()).unwrap()
    }

    #[test]
    fn reaches_goal_and_stops_without_noise() {
        let m = GoalDirected::reference(0.25, Vector2::new(6.0, -3.0)).unwrap();
        let mut x = DiverState::new(0.0, 0.0, 0.0, 0.0);
        let mut heading = 0.0;
        let mut max_speed: f64 = 0.0;
        // 120 s: about 23 s of cruise at 0.25 m/s, then the overdamped arrival.
        for _ in 0..480 {
            x = m.step(&x);
            heading = state_heading(&x, heading);
            max_speed = max_speed.max(x.fixed_rows::<2>(2).norm());
            // Never past the goal along the line of approach (overdamped arrival).
            assert!(x[0] <= 6.0 + 1e-12, "overshoot: {x}");
        }
        assert_close(6.0, x[0], 0.0, 1e-6);
        assert_close(-3.0, x[1], 0.0, 1e-6);
        assert!(x.fixed_rows::<2>(2).norm() < 1e-6, "still moving: {x}");
        // It cruised at the nominal speed on the way.
        assert_close(0.25, max_speed, 1e-3, 0.0);
        // The heading it arrives with points from start to goal.
        assert_close((-3.0f64).atan2(6.0), heading, 0.0, 1e-3);
        // Once there it stays.
        let y = m.step(&x);
        assert_close(0.0, (y - x).norm(), 0.0, 1e-6);
    }

    #[test]
    fn zero_nominal_speed_brings_the_diver_to_rest() {
        let m = model((5.0, 5.0), 0.0, 1.0, 1.0, 0.25);
        let mut x = DiverState::new(0.0, 0.0, 0.3, 0.0);
        for _ in 0..200 {
            x = m.step(&x);
        }
        // Coasting distance of a first-order stop: v₀·T.
        assert_close(0.3, x[0], 1e-9, 0.0);
        assert!(x[2].abs() < 1e-15);
    }

    #[test]
    fn long_relaxation_time_recovers_constant_velocity() {
        let m = model((10.0, 3.0), 0.25, 1e12, 1.0, 0.25);
        let x = DiverState::new(1.0, 2.0, 0.3, -0.2);
        let cv = a_d(0.25) * x;
        assert_close(0.0, (m.step(&x) - cv).norm(), 0.0, 1e-12);
        assert_close(0.0, (m.jacobian(&x) - a_d(0.25)).norm(), 0.0, 1e-12);
    }

    #[test]
    fn desired_velocity_is_continuous_at_the_arrival_radius() {
        let m = model((0.0, 0.0), 0.4, 1.0, 1.5, 0.25);
        let inside = Vector2::new(1.5 - 1e-12, 0.0);
        let outside = Vector2::new(1.5 + 1e-12, 0.0);
        assert_close(
            0.0,
            (m.desired_velocity(&inside) - m.desired_velocity(&outside)).norm(),
            0.0,
            1e-11,
        );
        let dj = m.desired_velocity_jacobian(&inside) - m.desired_velocity_jacobian(&outside);
        assert_close(0.0, dj.norm(), 0.0, 1e-10);
        let j0 = m.desired_velocity_jacobian(&Vector2::zeros());
        assert_close(-2.0 * 0.4 / 1.5, j0[(0, 0)], 1e-15, 0.0);
        assert_close(0.0, j0[(0, 1)], 0.0, 0.0);
        assert_close(0.0, m.desired_velocity(&Vector2::zeros()).norm(), 0.0, 0.0);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]

        /// The analytic Jacobian of the discrete map matches central finite differences
        /// (h = 1e-6; the map is C¹ with a second-derivative jump at d = r and d = 0,
        /// which costs central differences O(h), far below the tolerance).
        #[test]
        fn jacobian_matches_central_differences(
            px in -10.0f64..10.0, py in -10.0f64..10.0,
            vx in -1.0f64..1.0, vy in -1.0f64..1.0,
            gx in -10.0f64..10.0, gy in -10.0f64..10.0,
            speed in 0.0f64..1.5, t in 0.05f64..20.0, r in 0.05f64..5.0,
            dt in 0.01f64..2.0,
        ) {
            let m = model((gx, gy), speed, t, r, dt);
            let x = DiverState::new(px, py, vx, vy);
            let j = m.jacobian(&x);
            let h = 1e-6;
            for c in 0..4 {
                let mut e = DiverState::zeros();
                e[c] = h;
                let fd = (m.step(&(x + e)) - m.step(&(x - e))) / (2.0 * h);
                for rr in 0..4 {
                    prop_assert!(
                        is_close(fd[rr], j[(rr, c)], 1e-6, 1e-6),
                        "d step[{rr}]/d x[{c}]: fd {} vs analytic {}", fd[rr], j[(rr, c)]
                    );
                }
            }
        }
    }
}
