//! Fuzz target: the scenario loader on arbitrary UTF-8 (docs/fuzzing.md).
//!
//! The same checks as the property test `crates/thaus-scenario/tests/bad_input.rs`,
//! whose support module this includes: `thaus_scenario::parse` never panics; a rejection
//! is one line starting with the file's name; a scenario that passes builds the closed
//! loop on both plants, every controller, the planning problem and its planner, the S1
//! experiments and the S2 loops, and survives a step of simulation and of planning.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;

#[path = "../../crates/thaus-scenario/tests/bad_input_support/mod.rs"]
mod bad_input_support;

use bad_input_support::{Depth, exercise};

/// One simulated step per controller, and a planner step for horizons up to 20: deep
/// enough to reach the filters and the solver, short enough for a high execution rate.
const DEPTH: Depth = Depth {
    sim_steps: 1,
    plan_horizon: 20,
};

fuzz_target!(|data: &[u8]| {
    // A scenario file is text: `thaus_scenario::load` refuses non-UTF-8 before parsing.
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Err(broken) = exercise(Path::new("fuzz.toml"), text, DEPTH) {
        panic!("{broken}");
    }
});
