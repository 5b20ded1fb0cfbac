//! The stateful controller: potential-field forces, velocity matching, the integral with
//! anti-windup, the rotation into the body frame and the saturation.

use nalgebra::{Vector2, Vector3};
use thaus_core::InputError;
use thaus_core::obstacle::Obstacle;
use thaus_core::validate::positive;

use crate::error::ReactiveError;
use crate::field::error;
use crate::field::{DiverState, Goal, PotentialField, RobotState};
use crate::settings::ReactiveSettings;

/// What the controller sees at one step: the robot's pose and body velocity, the divers
/// (position, velocity, heading), and which diver the goal is relative to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inputs<'a> {
    /// The robot (estimated or true, whatever the caller has).
    pub robot: RobotState,
    /// Every diver; each repels.
    pub divers: &'a [DiverState],
    /// Index into `divers` of the diver the goal is relative to.
    pub reference: usize,
}

/// A body-frame force and moment command (X, Y, N) of the coupled model.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Command {
    /// Surge force X (N, body x).
    pub surge_force: f64,
    /// Sway force Y (N, body y, to the right).
    pub sway_force: f64,
    /// Yaw moment N (N·m, positive clockwise).
    pub yaw_moment: f64,
}

impl Command {
    /// (X, Y, N) as an array.
    pub fn to_array(&self) -> [f64; 3] {
        [self.surge_force, self.sway_force, self.yaw_moment]
    }

    /// (X, Y, N) as a vector.
    pub fn to_vector(&self) -> Vector3<f64> {
        Vector3::new(self.surge_force, self.sway_force, self.yaw_moment)
    }
}

/// The world-frame wrench (F_x, F_y, N) of each term of the field; their sum, rotated
/// into the body frame, is the unsaturated command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Terms {
    /// −∇U_att (eqs. 12–13); the position part is zero inside the switch-off radius.
    pub attractive: Vector3<f64>,
    /// −Σ_i ∇U_rep,i (eqs. 14–15); no moment.
    pub repulsive: Vector3<f64>,
    /// −k_d ⊙ V, the damping of the plain field.
    pub damping: Vector3<f64>,
    /// −ζ_v ⊙ (V − V_goal), velocity matching (eq. 16).
    pub velocity_matching: Vector3<f64>,
    /// −ζ_int ⊙ ∫(q − q_goal) dt; the position part is zero within `integral_off_radius`
    /// of a diver.
    pub integral: Vector3<f64>,
    /// −Σ_s ∇U_s, the repulsion of the static structures; no moment, zero without any.
    pub structures: Vector3<f64>,
}

/// Everything one controller step computed, for logging and plots.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Report {
    /// The command, saturated to the input limits.
    pub command: Command,
    /// The command before saturation.
    pub unsaturated: Command,
    /// Which of (X, Y, N) hit its limit.
    pub saturated: [bool; 3],
    /// The goal of this step.
    pub goal: Goal,
    /// Whether the attractive position potential was on (no diver within the radius).
    pub attractive_active: bool,
    /// Whether the position integral's force was on (no diver within
    /// `integral_off_radius`).
    pub integral_active: bool,
    /// Whether the integral of (x, y) and of yaw advanced this step (anti-windup).
    pub integrated: [bool; 2],
    /// The world-frame terms.
    pub terms: Terms,
}

/// The reactive planner of paper Sec. IV as a controller with state: the integral
/// ∫(q − q_goal) dt of the three channels, and the static structures of the site that
/// repel the robot as the divers do ([`ReactiveController::with_structures`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ReactiveController {
    field: PotentialField,
    integral: Vector3<f64>,
    structures: Vec<Obstacle>,
}

impl ReactiveController {
    /// A controller with `settings` (validated) and a zero integral.
    ///
    /// # Errors
    ///
    /// `ReactiveError::Input` naming the first bad setting and its value (see
    /// `ReactiveSettings::validate`).
    pub fn new(settings: ReactiveSettings) -> Result<Self, ReactiveError> {
        Ok(Self {
            field: PotentialField::new(settings)?,
            integral: Vector3::zeros(),
            structures: Vec::new(),
        })
    }

    /// The controller with the site's static structures (world frame), each of which
    /// repels the robot ([`PotentialField::structure_gradient`]). Without any the
    /// command is the diver field's, bit for bit.
    #[must_use]
    pub fn with_structures(mut self, structures: Vec<Obstacle>) -> Self {
        self.structures = structures;
        self
    }

    /// The static structures.
    pub fn structures(&self) -> &[Obstacle] {
        &self.structures
    }

    /// The potential field (goal, potentials, gradients).
    pub fn field(&self) -> &PotentialField {
        &self.field
    }

    /// The settings.
    pub fn settings(&self) -> &ReactiveSettings {
        self.field.settings()
    }

    /// The integral state ∫(q − q_goal) dt of (x, y, yaw), in m·s and rad·s.
    pub fn integral(&self) -> Vector3<f64> {
        self.integral
    }

    /// Clears the integral, as at the start of a run.
    pub fn reset(&mut self) {
        self.integral = Vector3::zeros();
    }

    /// The saturated body-frame command for `inputs`, advancing the integral by `dt` (s).
    ///
    /// # Errors
    ///
    /// `ReactiveError::Input` naming `dt` when it is not finite or ≤ 0, or the input that is NaN or
    /// infinite (`robot.x`, …, `divers[i].heading`); `ReactiveError::NoDivers` when `inputs.divers`
    /// is empty; `ReactiveError::ReferenceOutOfRange` when `inputs.reference` is not an index of
    /// it. The integral is then unchanged.
    pub fn command(&mut self, inputs: &Inputs<'_>, dt: f64) -> Result<Command, ReactiveError> {
        self.step(inputs, dt).map(|r| r.command)
    }

    /// One step, with every intermediate quantity: [`Self::command`] is this step's
    /// [`Report::command`].
    ///
    /// The command uses the integral as it was before the step; the integral then
    /// advances by (q − q_goal)·dt unless anti-windup holds it (see the crate docs), and
    /// is clamped to `integral_limit`.
    ///
    /// # Errors
    ///
    /// `ReactiveError::Input` naming `dt` when it is not finite or ≤ 0, or the input that is NaN or
    /// infinite (`robot.x`, …, `divers[i].heading`); `ReactiveError::NoDivers` when `inputs.divers`
    /// is empty; `ReactiveError::ReferenceOutOfRange` when `inputs.reference` is not an index of
    /// it. The integral is then unchanged.
    pub fn step(&mut self, inputs: &Inputs<'_>, dt: f64) -> Result<Report, ReactiveError> {
        positive("dt", dt)?;
        check_inputs(inputs)?;
        let f = &self.field;
        let s = f.settings();
        let robot = &inputs.robot;
        let goal = f.goal(&inputs.divers[inputs.reference]);
        let q = robot.pose();
        let p = q.xy();
        let on = f.attractive_active(&p, inputs.divers);
        let r_int = s.integral_off_radius.max(s.attractive_off_radius);
        let int_on = inputs
            .divers
            .iter()
            .all(|d| (p - d.position()).norm_squared() >= r_int * r_int);
        let e = error(&q, &goal);

        let attractive = -f.attractive_gradient(&q, &goal, on);
        let mut rep = Vector2::zeros();
        for d in inputs.divers {
            rep -= f.repulsive_gradient(&p, d);
        }
        let repulsive = Vector3::new(rep.x, rep.y, 0.0);
        let vw = robot.world_velocity();
        let vel = Vector3::new(vw.x, vw.y, robot.r);
        let damping = -Vector3::from(s.damping).component_mul(&vel);
        let velocity_matching = -Vector3::from(s.zeta_v).component_mul(&(vel - goal.velocity));
        let zeta_int = Vector3::from(s.zeta_int);
        let mut integral = -zeta_int.component_mul(&self.integral);
        if !int_on {
            integral.x = 0.0;
            integral.y = 0.0;
        }
        let mut structures = Vector3::zeros();
        for o in &self.structures {
            let g = f.structure_gradient(&p, o);
            structures.x -= g.x;
            structures.y -= g.y;
        }
        let mut world = attractive + repulsive + damping + velocity_matching + integral;
        // Added only when there are structures, so that without any not even the sign
        // of a zero changes.
        if !self.structures.is_empty() {
            world += structures;
        }

        let (sin, cos) = robot.psi.sin_cos();
        let to_body = |fx: f64, fy: f64| (cos * fx + sin * fy, -sin * fx + cos * fy);
        let (bx, by) = to_body(world.x, world.y);
        let unsat = [bx, by, world.z];
        let mut out = [0.0; 3];
        let mut saturated = [false; 3];
        for k in 0..3 {
            out[k] = unsat[k].clamp(-s.tau_max[k], s.tau_max[k]);
            saturated[k] = unsat[k].abs() > s.tau_max[k];
        }

        // Conditional integration: a step is taken only if its effect on the output does
        // not push an axis that is already saturated further into saturation.
        let deepens = |k: usize, delta: f64| saturated[k] && delta * unsat[k] > 0.0;
        let (dx, dy) = to_body(-zeta_int.x * e.x * dt, -zeta_int.y * e.y * dt);
        let step_xy = int_on && !deepens(0, dx) && !deepens(1, dy);
        let step_yaw = !deepens(2, -zeta_int.z * e.z * dt);
        let lim = &s.integral_limit;
        if step_xy {
            self.integral.x = (self.integral.x + e.x * dt).clamp(-lim[0], lim[0]);
            self.integral.y = (self.integral.y + e.y * dt).clamp(-lim[1], lim[1]);
        }
        if step_yaw {
            self.integral.z = (self.integral.z + e.z * dt).clamp(-lim[2], lim[2]);
        }

        let cmd = |v: [f64; 3]| Command {
            surge_force: v[0],
            sway_force: v[1],
            yaw_moment: v[2],
        };
        Ok(Report {
            command: cmd(out),
            unsaturated: cmd(unsat),
            saturated,
            goal,
            attractive_active: on,
            integral_active: int_on,
            integrated: [step_xy, step_yaw],
            terms: Terms {
                attractive,
                repulsive,
                damping,
                velocity_matching,
                integral,
                structures,
            },
        })
    }
}

/// Every input number finite, at least one diver, the reference in range.
fn check_inputs(inputs: &Inputs<'_>) -> Result<(), ReactiveError> {
    let not_finite = |field: String, value: f64| InputError::NotFinite { field, value };
    let r = &inputs.robot;
    for (name, v) in [
        ("x", r.x),
        ("y", r.y),
        ("psi", r.psi),
        ("u", r.u),
        ("v", r.v),
        ("r", r.r),
    ] {
        if !v.is_finite() {
            return Err(not_finite(format!("robot.{name}"), v).into());
        }
    }
    for (i, d) in inputs.divers.iter().enumerate() {
        for (name, v) in [
            ("x", d.x),
            ("y", d.y),
            ("vx", d.vx),
            ("vy", d.vy),
            ("heading", d.heading),
        ] {
            if !v.is_finite() {
                return Err(not_finite(format!("divers[{i}].{name}"), v).into());
            }
        }
    }
    if inputs.divers.is_empty() {
        return Err(ReactiveError::NoDivers);
    }
    if inputs.reference >= inputs.divers.len() {
        return Err(ReactiveError::ReferenceOutOfRange {
            index: inputs.reference,
            count: inputs.divers.len(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};
    use thaus_core::testing::assert_close;

    fn ctl(s: ReactiveSettings) -> ReactiveController {
        ReactiveController::new(s).unwrap()
    }

    fn at(x: f64, y: f64, psi: f64) -> RobotState {
        RobotState {
            x,
            y,
            psi,
            ..Default::default()
        }
    }

    const ORIGIN: [DiverState; 1] = [DiverState {
        x: 0.0,
        y: 0.0,
        vx: 0.0,
        vy: 0.0,
        heading: 0.0,
    }];

    #[test]
    fn command_at_goal_at_rest_is_zero() {
        let mut c = ctl(ReactiveSettings::default());
        let robot = at(0.0, -1.0, FRAC_PI_4);
        let cmd = c
            .command(
                &Inputs {
                    robot,
                    divers: &ORIGIN,
                    reference: 0,
                },
                0.25,
            )
            .unwrap();
        for v in cmd.to_array() {
            assert_close(0.0, v, 0.0, 1e-12);
        }
    }

    #[test]
    fn world_force_is_rotated_into_the_body_frame() {
        // A goal 1 m to the robot's +y (east) with ψ = 90° (robot facing east) and no
        // heading error: the pull is pure surge, X = ζ_y·1, Y = 0.
        let s = ReactiveSettings::plain();
        let mut c = ctl(s);
        let diver = [DiverState::at_rest(5.0, 5.0, 0.0)];
        let goal = c.field().goal(&diver[0]);
        let robot = at(goal.pose.x, goal.pose.y - 1.0, goal.pose.z);
        let r = c
            .step(
                &Inputs {
                    robot,
                    divers: &diver,
                    reference: 0,
                },
                0.25,
            )
            .unwrap();
        let (sn, cs) = robot.psi.sin_cos();
        let world = r.terms.attractive;
        assert_close(s.zeta[1], world.y, 1e-12, 0.0);
        assert_close(
            cs * world.x + sn * world.y,
            r.command.surge_force,
            1e-12,
            1e-12,
        );
        assert_close(
            -sn * world.x + cs * world.y,
            r.command.sway_force,
            1e-12,
            1e-12,
        );

        let facing_east = at(0.0, -2.0, FRAC_PI_2);
        let mut c = ctl(ReactiveSettings {
            zeta: [10.0, 10.0, 0.0],
            ..s
        });
        let r = c
            .step(
                &Inputs {
                    robot: facing_east,
                    divers: &ORIGIN,
                    reference: 0,
                },
                0.25,
            )
            .unwrap();
        assert_close(10.0, r.command.surge_force, 1e-12, 1e-12);
        assert_close(0.0, r.command.sway_force, 0.0, 1e-12);
    }

    #[test]
    fn command_is_saturated_to_input_limits() {
        let mut c = ctl(ReactiveSettings::default());
        let robot = RobotState {
            x: 30.0,
            y: -40.0,
            psi: 0.3 + FRAC_PI_4 + 2.0,
            u: 0.0,
            v: 0.0,
            r: 0.0,
        };
        let r = c
            .step(
                &Inputs {
                    robot,
                    divers: &ORIGIN,
                    reference: 0,
                },
                0.25,
            )
            .unwrap();
        let lim = c.settings().tau_max;
        for (v, l) in r.command.to_array().iter().zip(lim) {
            assert!(v.abs() <= l);
        }
        assert!(r.saturated.iter().all(|&b| b), "{:?}", r.unsaturated);
        assert_close(lim[2], r.command.yaw_moment.abs(), 1e-12, 0.0);
        assert!(r.unsaturated.surge_force.abs() > lim[0]);
    }

    #[test]
    fn integral_does_not_wind_up_under_saturation() {
        let s = ReactiveSettings::default();
        let mut c = ctl(s);
        // Far from the goal and held there: every axis saturates for 250 s.
        let far = at(-20.0, 25.0, FRAC_PI_4 + 2.5);
        for _ in 0..1000 {
            let r = c
                .step(
                    &Inputs {
                        robot: far,
                        divers: &ORIGIN,
                        reference: 0,
                    },
                    0.25,
                )
                .unwrap();
            assert!(r.saturated.iter().all(|&b| b));
        }
        assert_eq!(c.integral(), Vector3::zeros());

        // A small unsaturated error integrates, and stops at the clamp.
        let near = at(0.1, -1.1, FRAC_PI_4 + 0.05);
        let mut moved = false;
        for _ in 0..4000 {
            let r = c
                .step(
                    &Inputs {
                        robot: near,
                        divers: &ORIGIN,
                        reference: 0,
                    },
                    0.25,
                )
                .unwrap();
            moved |= r.integrated[0] && r.integrated[1];
        }
        assert!(moved);
        let i = c.integral();
        assert_close(s.integral_limit[0], i.x, 1e-12, 0.0);
        assert_close(-s.integral_limit[1], i.y, 1e-12, 0.0);
        assert_close(s.integral_limit[2], i.z, 1e-12, 0.0);
        c.reset();
        assert_eq!(c.integral(), Vector3::zeros());
    }

    #[test]
    fn integral_keeps_unwinding_when_saturated_the_other_way() {
        // An integral charged positive in x, then a saturation in the direction the
        // integral force opposes: integration that shrinks the output is allowed.
        let s = ReactiveSettings {
            integral_limit: [100.0; 3],
            ..Default::default()
        };
        let mut c = ctl(s);
        let behind = at(-0.5, -1.0, FRAC_PI_4);
        for _ in 0..200 {
            c.step(
                &Inputs {
                    robot: behind,
                    divers: &ORIGIN,
                    reference: 0,
                },
                0.25,
            )
            .unwrap();
        }
        let charged = c.integral().x;
        assert!(charged < -10.0);
        // Now far ahead: the attractive pull toward −x saturates, the integral force
        // pushes +x (it is −ζ_int·I with I < 0); integrating +e reduces I's magnitude.
        let ahead = at(3.0, -1.0, FRAC_PI_4);
        let r = c
            .step(
                &Inputs {
                    robot: ahead,
                    divers: &ORIGIN,
                    reference: 0,
                },
                0.25,
            )
            .unwrap();
        assert!(r.integrated[0]);
        assert!(c.integral().x > charged);
    }

    #[test]
    fn position_integral_is_frozen_and_off_near_a_diver() {
        let s = ReactiveSettings::default();
        let mut c = ctl(s);
        // Outside Q*: charge the integral a little.
        let off_goal = at(0.3, -1.2, FRAC_PI_4);
        for _ in 0..4 {
            c.step(
                &Inputs {
                    robot: off_goal,
                    divers: &ORIGIN,
                    reference: 0,
                },
                0.25,
            )
            .unwrap();
        }
        let charged = c.integral();
        assert!(charged.x > 0.0 && charged.y < 0.0);
        // Between the attractive switch (0.5 m) and Q* (0.8 m): attraction on, integral
        // frozen and its force off.
        let near = at(0.0, 0.7, FRAC_PI_4);
        let r = c
            .step(
                &Inputs {
                    robot: near,
                    divers: &ORIGIN,
                    reference: 0,
                },
                0.25,
            )
            .unwrap();
        assert!(r.attractive_active && !r.integral_active && !r.integrated[0]);
        assert_eq!((r.terms.integral.x, r.terms.integral.y), (0.0, 0.0));
        assert_eq!(c.integral().xy(), charged.xy());
        // Back outside it pulls again.
        let r = c
            .step(
                &Inputs {
                    robot: off_goal,
                    divers: &ORIGIN,
                    reference: 0,
                },
                0.25,
            )
            .unwrap();
        assert!(r.integral_active);
        assert_close(-s.zeta_int[0] * charged.x, r.terms.integral.x, 1e-12, 0.0);
    }

    #[test]
    fn velocity_matching_cancels_goal_velocity_and_plain_damping_does_not() {
        let diver = [DiverState {
            x: 0.0,
            y: 0.0,
            vx: 0.25,
            vy: 0.0,
            heading: 0.0,
        }];
        // At the goal, heading 45°, moving with the diver at 0.25 m/s along +x.
        let psi = FRAC_PI_4;
        let (sn, cs) = psi.sin_cos();
        let robot = RobotState {
            x: 0.0,
            y: -1.0,
            psi,
            u: 0.25 * cs,
            v: -0.25 * sn,
            r: 0.0,
        };
        assert_close(0.25, robot.world_velocity().x, 0.0, 1e-15);
        assert_close(0.0, robot.world_velocity().y, 0.0, 1e-15);
        let inputs = Inputs {
            robot,
            divers: &diver,
            reference: 0,
        };
        let cmd = ctl(ReactiveSettings::default())
            .command(&inputs, 0.25)
            .unwrap();
        for v in cmd.to_array() {
            assert_close(0.0, v, 0.0, 1e-12);
        }
        let plain = ReactiveSettings::plain();
        let r = ctl(plain).step(&inputs, 0.25).unwrap();
        assert_close(-plain.damping[0] * 0.25, r.terms.damping.x, 1e-12, 0.0);
        assert_eq!(r.terms.velocity_matching, Vector3::zeros());
    }

    #[test]
    fn each_of_several_divers_repels() {
        let s = ReactiveSettings::default();
        let divers = [
            DiverState::at_rest(0.0, 0.0, 0.0),
            DiverState::at_rest(1.0, 0.0, 0.0),
            DiverState::at_rest(5.0, 5.0, 0.0),
        ];
        let robot = at(0.5, 0.3, 0.0);
        let run = |ds: &[DiverState]| {
            ctl(s)
                .step(
                    &Inputs {
                        robot,
                        divers: ds,
                        reference: 0,
                    },
                    0.25,
                )
                .unwrap()
                .terms
                .repulsive
        };
        let both = run(&divers);
        let first = run(&divers[..1]);
        let field = PotentialField::new(s).unwrap();
        let p = robot.pose().xy();
        let second = -field.repulsive_gradient(&p, &divers[1]);
        // Superposition (eq. 11), and each diver pushes the robot away from itself.
        assert_close(first.x + second.x, both.x, 1e-12, 1e-12);
        assert_close(first.y + second.y, both.y, 1e-12, 1e-12);
        assert!(first.xy().dot(&(p - divers[0].position())) > 0.0);
        assert!(second.dot(&(p - divers[1].position())) > 0.0);
        // Symmetric placement: the x pushes cancel and both push +y.
        assert_close(0.0, both.x, 0.0, 1e-9);
        assert!(both.y > first.y);
        // The goal follows the reference diver.
        let r = ctl(s)
            .step(
                &Inputs {
                    robot,
                    divers: &divers,
                    reference: 2,
                },
                0.25,
            )
            .unwrap();
        assert_close(4.0, r.goal.pose.y, 0.0, 1e-12);
        // Within 0.5 m of a non-reference diver the attraction is off as well.
        let near_second = at(1.2, 0.3, 0.0);
        let r = ctl(s).step(
            &Inputs {
                robot: near_second,
                divers: &divers,
                reference: 0,
            },
            0.25,
        );
        assert!(!r.unwrap().attractive_active);
    }

    #[test]
    fn coincident_robot_and_diver_give_finite_command() {
        let mut c = ctl(ReactiveSettings::default());
        let divers = [
            DiverState::at_rest(0.0, 0.0, 0.0),
            DiverState::at_rest(0.0, 0.0, 1.0),
        ];
        let robot = at(0.0, 0.0, 0.0);
        let r = c
            .step(
                &Inputs {
                    robot,
                    divers: &divers,
                    reference: 0,
                },
                0.25,
            )
            .unwrap();
        assert!(r.command.to_array().iter().all(|v| v.is_finite()));
        assert!(r.unsaturated.to_array().iter().all(|v| v.is_finite()));
        assert!(c.integral().iter().all(|v| v.is_finite()));
        // Both divers push toward their port sides: −y and (sin 1, −cos 1); ψ = 0 so body = world.
        assert_close(-30.0, r.command.sway_force, 0.0, 1e-12);
        assert!(r.command.surge_force > 0.0);
        assert!(!r.attractive_active);
    }

    #[test]
    fn bad_inputs_give_typed_errors() {
        let mut c = ctl(ReactiveSettings::default());
        let robot = at(1.0, 1.0, 0.0);
        let ok = Inputs {
            robot,
            divers: &ORIGIN,
            reference: 0,
        };
        assert!(matches!(
            c.command(&ok, 0.0),
            Err(ReactiveError::Input(InputError::OutOfRange { ref field, .. })) if field == "dt"
        ));
        assert!(matches!(
            c.command(&Inputs { divers: &[], ..ok }, 0.25),
            Err(ReactiveError::NoDivers)
        ));
        assert_eq!(
            c.command(&Inputs { reference: 1, ..ok }, 0.25),
            Err(ReactiveError::ReferenceOutOfRange { index: 1, count: 1 })
        );
        let nan_robot = RobotState {
            v: f64::NAN,
            ..robot
        };
        let e = c
            .command(
                &Inputs {
                    robot: nan_robot,
                    ..ok
                },
                0.25,
            )
            .unwrap_err();
        assert!(e.to_string().contains("robot.v = NaN"), "{e}");
        let bad_diver = [DiverState {
            vy: f64::INFINITY,
            ..ORIGIN[0]
        }];
        let e = c
            .command(
                &Inputs {
                    divers: &bad_diver,
                    ..ok
                },
                0.25,
            )
            .unwrap_err();
        assert!(e.to_string().contains("divers[0].vy = inf"), "{e}");
        assert_eq!(c.integral(), Vector3::zeros());
        let bad = ReactiveSettings {
            eta: f64::NAN,
            ..Default::default()
        };
        assert!(ReactiveController::new(bad).is_err());
    }
}
