//! What the commands do with a scenario text, as one function for the loader's property
//! test (`tests/bad_input.rs`) and its fuzz target (`fuzz/fuzz_targets/scenario_parse.rs`,
//! which includes this file by path), so both guard the same thing.
//!
//! [`exercise`] parses a text as `thaus scenario check` does; for a valid scenario it then
//! builds everything `thaus run`, `thaus campaign` and `thaus plan` build before they run
//! (the closed loop on both plants, every controller, the planning problem, its beliefs,
//! settings and planner, the S1 experiments and the S2 loops), and optionally runs a few
//! steps of each. A panic anywhere propagates; a broken promise is returned as `Err`.

use std::path::Path;

use thaus_dynamics::channel::Channel;
use thaus_scenario::channels::PlantModel;
use thaus_scenario::world::VehicleKind;

/// How far past validation to go.
#[derive(Debug, Clone, Copy)]
pub struct Depth {
    /// Steps of closed-loop simulation per controller (0: build only).
    pub sim_steps: usize,
    /// Whether to make one planner step (`thaus plan`'s solve) for a `[planning]` section
    /// whose horizon is at most this (0: never).
    pub plan_horizon: usize,
}

/// Parses `text` (named `path` in messages) and builds what the commands build.
///
/// # Errors
/// A broken promise of the loader: a rejection whose message does not start with the
/// file's name or spans several lines, or a validated scenario that then fails to build.
pub fn exercise(path: &Path, text: &str, depth: Depth) -> Result<(), String> {
    let name = path.display().to_string();
    let s = match thaus_scenario::parse(path, text) {
        Err(e) => {
            let msg = e.to_string();
            if !msg.starts_with(&format!("{name}: ")) {
                return Err(format!("the message does not start with the file: {msg}"));
            }
            if msg.contains('\n') || msg.contains('\r') {
                return Err(format!("the message spans lines: {msg:?}"));
            }
            return Ok(());
        }
        Ok(s) => s,
    };
    // From here on the scenario passed validation: every conversion must succeed.
    let after =
        |what: &str, e: &dyn std::fmt::Display| format!("{what} failed after validation: {e}");
    if let Some(p) = &s.planning {
        let hull = s.hulls().map_err(|e| after("hulls", &e))?.model;
        let problem = p
            .problem("planning", &hull)
            .map_err(|e| after("problem", &e))?;
        let (robot, divers) = p.beliefs("planning").map_err(|e| after("beliefs", &e))?;
        let settings = p.settings("planning").map_err(|e| after("settings", &e))?;
        let horizon = problem.horizon;
        let mut planner =
            thaus_rhc::Planner::new(problem, settings).map_err(|e| after("Planner::new", &e))?;
        if horizon <= depth.plan_horizon {
            // Infeasible or over budget is an answer, not a bug; only a panic is.
            let _ = planner.step(&robot, &divers);
        }
    }
    if let Some(cl) = s.closed_loop().map_err(|e| after("closed_loop", &e))? {
        for vehicle in [VehicleKind::Coupled, VehicleKind::Decoupled] {
            let other = cl
                .with_vehicle(vehicle)
                .map_err(|e| after("with_vehicle", &e))?;
            for n in other.controller_names() {
                other
                    .controller(Some(n))
                    .map_err(|e| after(&format!("controller {n:?}"), &e))?;
            }
        }
        if depth.sim_steps > 0 {
            let mut world = cl.world.clone();
            world.steps = world.steps.min(depth.sim_steps);
            for n in cl.controller_names() {
                let mut c = cl
                    .controller(Some(n))
                    .map_err(|e| after(&format!("controller {n:?}"), &e))?;
                // A run may stop with a typed error (a state that became non-finite).
                let _ = thaus_sim::run(&world, c.as_mut());
            }
        }
    }
    if let Some(id) = &s.identification {
        for ch in Channel::ALL {
            id.velocity_experiment(ch)
                .and_then(|e| e.validate())
                .map_err(|e| after("velocity_experiment", &e))?;
            id.position_experiment(ch)
                .and_then(|e| e.validate())
                .map_err(|e| after("position_experiment", &e))?;
        }
    }
    if let Some(sk) = &s.station_keeping {
        for ch in Channel::ALL {
            sk.pid_config(ch).map_err(|e| after("pid_config", &e))?;
            sk.schedule(ch).map_err(|e| after("schedule", &e))?;
            for m in PlantModel::ALL {
                sk.plant(ch, m).map_err(|e| after("plant", &e))?;
            }
        }
    }
    Ok(())
}
