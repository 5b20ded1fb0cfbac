//! Fuzz target: structured closed-loop scenarios (docs/fuzzing.md).
//!
//! Where `scenario_parse` feeds the loader arbitrary text, most of which the TOML parser
//! refuses, this target builds a well-formed S5-CL-shaped file from structured input —
//! a world, up to four divers, one to three controllers, the metrics and a `[planning]`
//! section, every number drawn from a mix of ordinary values, powers of ten and the
//! edge cases (0, ±inf, NaN, ±1e300, 1e-320) — so that nearly every input reaches the
//! validation, the builders, a planner solve and a short closed-loop run. The checks are
//! `scenario_parse`'s: no panic; a rejection is one line naming the file; a scenario that
//! passes builds and runs.
#![no_main]

use std::fmt::Write as _;
use std::path::Path;

use libfuzzer_sys::arbitrary::{self, Arbitrary};
use libfuzzer_sys::fuzz_target;

#[path = "../../crates/thaus-scenario/tests/bad_input_support/mod.rs"]
mod bad_input_support;

use bad_input_support::{Depth, exercise};

/// Three simulated steps per controller and a planner solve for horizons up to 20.
const DEPTH: Depth = Depth {
    sim_steps: 3,
    plan_horizon: 20,
};

/// A number: its kind (ordinary, a power of ten, an edge case, an integer) and digits.
#[derive(Arbitrary, Debug, Clone, Copy)]
struct Num(u8, i16);

impl Num {
    fn value(self) -> f64 {
        const EDGE: [f64; 7] = [0.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300, -1e300, 1e-320];
        let d = self.1;
        match self.0 % 8 {
            0..=3 => f64::from(d) / 100.0,
            4 => 10f64.powi(i32::from(d % 40)),
            5 => -(10f64.powi(i32::from(d % 40))),
            6 => EDGE[usize::from(d.unsigned_abs()) % EDGE.len()],
            _ => f64::from(d),
        }
    }
}

/// `x` as a TOML float.
fn toml(x: f64) -> String {
    if x.is_nan() {
        "nan".into()
    } else if x.is_infinite() {
        if x > 0.0 { "inf".into() } else { "-inf".into() }
    } else {
        format!("{x:?}")
    }
}

fn list(xs: &[Num]) -> String {
    let v: Vec<String> = xs.iter().map(|n| toml(n.value())).collect();
    format!("[{}]", v.join(", "))
}

#[derive(Arbitrary, Debug)]
struct DiverIn {
    initial: [Num; 4],
    heading: Num,
    process_std: [Num; 2],
    period: u8,
    std: [Num; 2],
}

#[derive(Arbitrary, Debug)]
enum Kind {
    PotentialField,
    OpenLoop,
    PartiallyClosedLoop,
}

#[derive(Arbitrary, Debug)]
struct ControllerIn {
    kind: Kind,
    diver_velocity_std: Num,
    gate_probability: Num,
    q_star: Num,
    tau_max: [Num; 3],
}

#[derive(Arbitrary, Debug)]
struct PlanningIn {
    dt: Num,
    horizon: u8,
    delta: Num,
    beta: Num,
    robot_radius: Num,
    diver_radius: Num,
    right: Num,
    q: [Num; 2],
    r: [Num; 3],
    robot_std: [Num; 6],
    max_iterations: u8,
}

#[derive(Arbitrary, Debug)]
struct Input {
    seed: u64,
    dt: Num,
    duration: Num,
    coupled: bool,
    substeps: u8,
    noise: bool,
    process_std: [Num; 6],
    initial_robot: [Num; 6],
    period: u8,
    sensor_std: [Num; 3],
    divers: Vec<DiverIn>,
    controllers: Vec<ControllerIn>,
    goal_port_offset: Num,
    goal_lookahead: Num,
    final_window: Num,
    planning: Option<PlanningIn>,
}

/// The scenario file of `input`.
fn scenario(input: &Input) -> String {
    let mut s = String::from("name = \"fuzz\"\ndescription = \"structured\"\n\n[world]\n");
    let _ = writeln!(s, "seed = {}", input.seed);
    let _ = writeln!(s, "dt = {}", toml(input.dt.value()));
    let _ = writeln!(s, "duration = {}", toml(input.duration.value()));
    let _ = writeln!(s, "vehicle = \"{}\"", if input.coupled { "coupled" } else { "decoupled" });
    let _ = writeln!(s, "substeps = {}", input.substeps % 5);
    let _ = writeln!(s, "noise = {}", input.noise);
    let _ = writeln!(s, "process_std = {}", list(&input.process_std));
    let _ = writeln!(s, "initial_robot = {}", list(&input.initial_robot));
    let _ = writeln!(s, "\n[world.robot_sensor]\nperiod = {}", input.period % 5);
    let _ = writeln!(s, "std = {}\ndropouts = []", list(&input.sensor_std));
    let divers: Vec<&DiverIn> = input.divers.iter().take(4).collect();
    for d in &divers {
        let _ = writeln!(s, "\n[[divers]]\nkind = \"cv\"\ninitial = {}", list(&d.initial));
        let _ = writeln!(s, "heading = {}", toml(d.heading.value()));
        let _ = writeln!(s, "process_std = {}", list(&d.process_std));
        let _ = writeln!(s, "\n[divers.sensor]\nperiod = {}", d.period % 5);
        let _ = writeln!(s, "std = {}\ndropouts = []", list(&d.std));
    }
    for (i, c) in input.controllers.iter().take(3).enumerate() {
        let kind = match c.kind {
            Kind::PotentialField => "potential_field",
            _ => "rhc",
        };
        let _ = writeln!(s, "\n[[controllers]]\nname = \"c{i}\"\nkind = \"{kind}\"");
        let _ = writeln!(
            s,
            "\n[controllers.estimator]\nrobot_process_std = [0.2, 0.2, 0.01, 0.1, 0.1, 0.01]\n\
             diver_process_std = [0.1, 0.1]\nrobot_velocity_std = [0.05, 0.05, 0.01]\n\
             diver_velocity_std = {}\nheading_speed_threshold = 0.1\ngate_probability = {}",
            toml(c.diver_velocity_std.value()),
            toml(c.gate_probability.value())
        );
        match c.kind {
            Kind::PotentialField => {
                let _ = writeln!(
                    s,
                    "\n[controllers.potential_field]\nreference_diver = 0\nq_star = {}\n\
                     goal_port_offset = {}\ngoal_lookahead = {}\ntau_max = {}",
                    toml(c.q_star.value()),
                    toml(input.goal_port_offset.value()),
                    toml(input.goal_lookahead.value()),
                    list(&c.tau_max)
                );
            }
            Kind::OpenLoop => s.push_str("\n[controllers.rhc]\nmode = \"ol\"\n"),
            Kind::PartiallyClosedLoop => s.push_str("\n[controllers.rhc]\nmode = \"pcl\"\n"),
        }
    }
    let _ = writeln!(
        s,
        "\n[metrics]\nreference_diver = 0\ngoal_port_offset = {}\ngoal_lookahead = {}\n\
         final_window = {}\nposition_tolerance = 0.5\nheading_tolerance_deg = 180.0\n\
         settle_by = 15.0\nreturn_band = 0.5\nswim_window = 5.0",
        toml(input.goal_port_offset.value()),
        toml(input.goal_lookahead.value()),
        toml(input.final_window.value())
    );
    if let Some(p) = &input.planning {
        let _ = writeln!(
            s,
            "\n[planning]\ndt = {}\nhorizon = {}\nmode = \"pcl\"\nkappa = \"table\"\n\
             chance_covariance = \"predicted\"\nopen_loop_stages = 4\nbeta = {}\ndelta = {}\n\
             robot_radius = {}\ndiver_radius = {}\n\
             walls = {{ x_min = -2.0, x_max = 8.0, y_min = -4.0, y_max = 4.0 }}",
            toml(p.dt.value()),
            p.horizon % 40,
            toml(p.beta.value()),
            toml(p.delta.value()),
            toml(p.robot_radius.value()),
            toml(p.diver_radius.value())
        );
        let _ = writeln!(
            s,
            "\n[planning.cost]\nq = {}\nq_terminal = [10.0, 10.0]\nr = {}",
            list(&p.q),
            list(&p.r)
        );
        let _ = writeln!(s, "\n[planning.goal]\ndiver = 0\nright = {}\nahead = 0.0", toml(p.right.value()));
        let _ = writeln!(
            s,
            "\n[planning.robot]\nmean = {}\nstd = {}\n\
             process_std = [0.2, 0.2, 0.01, 0.1, 0.1, 0.01]\nmeasurement_std = [0.2, 0.2, 0.05]\n\
             tau_max = [30.0, 30.0, 3.0]\nsubsteps = 1",
            list(&input.initial_robot),
            list(&p.robot_std)
        );
        for d in &divers {
            let _ = writeln!(
                s,
                "\n[[planning.divers]]\nkind = \"constant_velocity\"\nmean = {}\n\
                 std = [0.1, 0.1, 0.05, 0.05]\nheading = {}\nprocess_std = {}\nmeasurement_std = {}",
                list(&d.initial),
                toml(d.heading.value()),
                list(&d.process_std),
                list(&d.std)
            );
        }
        let _ = writeln!(
            s,
            "\n[planning.solver]\nmax_iterations = {}\nreduction_tolerance = 1e-2",
            p.max_iterations % 40
        );
    }
    s
}

fuzz_target!(|input: Input| {
    let text = scenario(&input);
    if let Err(broken) = exercise(Path::new("fuzz.toml"), &text, DEPTH) {
        panic!("{broken}\n--- the scenario ---\n{text}");
    }
});
