//! `thaus.run`: one closed-loop run, its logs as dicts of NumPy arrays with the columns of
//! `thaus run`'s CSV files.

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use thaus::scenario::world::VehicleKind;
use thaus::sim::{Trajectory, run as simulate, step_status_name, summarize};

use crate::arrays::array;
use crate::errors::{self, guard};
use crate::scenario;

/// A table being built: columns in order, each a float array or a list of strings.
struct Table<'py> {
    dict: Bound<'py, PyDict>,
}

impl<'py> Table<'py> {
    fn new(py: Python<'py>) -> Self {
        Table {
            dict: PyDict::new(py),
        }
    }

    fn floats(&self, name: &str, v: Vec<f64>) -> PyResult<()> {
        let n = v.len();
        self.dict.set_item(name, array(self.dict.py(), &[n], v))
    }

    fn strings(&self, name: &str, v: Vec<&str>) -> PyResult<()> {
        self.dict.set_item(name, PyList::new(self.dict.py(), v)?)
    }
}

fn opt(x: Option<f64>) -> f64 {
    x.unwrap_or(f64::NAN)
}

/// Runs a closed-loop scenario (S3, S4, S5-CL) once and returns its logs: a dict of
/// tables ``truth``, ``divers``, ``measurements``, ``controls`` and, where the controller
/// keeps them, ``beliefs`` and ``planner``, each a dict of columns named as in the CSV
/// files of ``thaus run`` (numbers as float64 arrays, NaN for an empty cell; names as
/// lists, made arrays by python/thaus/__init__.py); and ``summary``, a dict of numbers.
#[pyfunction]
#[pyo3(name = "_run", signature = (scenario, controller = None, seed = None, vehicle = None))]
pub fn run<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    controller: Option<String>,
    seed: Option<&Bound<'py, PyAny>>,
    vehicle: Option<String>,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let seed: Option<u64> = crate::arrays::opt_uint("seed", seed)?;
        let s = scenario::from_arg(scenario)?;
        let s = s.get();
        let mut cl = s.closed_loop()?;
        if let Some(v) = vehicle {
            let kind = match v.as_str() {
                "coupled" => VehicleKind::Coupled,
                "decoupled" => VehicleKind::Decoupled,
                other => {
                    return Err(errors::value_error(format!(
                        "vehicle = {other:?}: expected \"coupled\" or \"decoupled\""
                    )));
                }
            };
            cl = cl.with_vehicle(kind).map_err(errors::sim)?;
        }
        if let Some(seed) = seed {
            cl.world.seed = seed;
        }
        if let Some(c) = &controller
            && !cl.controller_names().contains(&c.as_str())
        {
            return Err(errors::value_error(format!(
                "controller = {c:?}: no such controller in {}; it has {:?}",
                s.path.display(),
                cl.controller_names()
            )));
        }
        let file = s.path.display().to_string();
        let cl_ref = &cl;
        let out = py.detach(move || {
            let mut ctl = cl_ref.controller(controller.as_deref())?;
            let traj = simulate(&cl_ref.world, ctl.as_mut())?;
            let summary = summarize(&traj, &cl_ref.goal, &cl_ref.summary)?;
            Ok::<_, thaus::sim::SimError>((traj, summary, ctl.name().to_owned()))
        });
        let (traj, summary, name) = out.map_err(|e| errors::sim_in(&file, e))?;
        let d = PyDict::new(py);
        d.set_item("truth", truth(py, &traj)?)?;
        d.set_item("divers", divers(py, &traj)?)?;
        d.set_item("measurements", measurements(py, &traj)?)?;
        d.set_item("controls", controls(py, &traj)?)?;
        if traj.robot_beliefs.iter().any(Option::is_some) {
            d.set_item("beliefs", beliefs(py, &traj)?)?;
        }
        if traj.planner.iter().any(Option::is_some) {
            d.set_item("planner", planner(py, &traj)?)?;
        }
        let sm = PyDict::new(py);
        sm.set_item("scenario", &s.inner.name)?;
        sm.set_item("controller", name)?;
        sm.set_item("vehicle", cl.world.plant.name())?;
        sm.set_item("seed", cl.world.seed)?;
        sm.set_item("steps", summary.steps)?;
        sm.set_item("dt", cl.world.dt)?;
        sm.set_item("min_separation", summary.min_separation)?;
        sm.set_item("min_separation_time", summary.min_separation_time)?;
        sm.set_item("final_goal_error", summary.final_goal_error)?;
        sm.set_item("final_heading_error", summary.final_heading_error)?;
        sm.set_item("last_goal_error", summary.last_goal_error)?;
        sm.set_item("last_heading_error", summary.last_heading_error)?;
        sm.set_item("settling_time", summary.settling_time)?;
        sm.set_item("collision_radius", cl.collision_radius())?;
        d.set_item("summary", sm)?;
        Ok(d)
    })
}

fn truth<'py>(py: Python<'py>, t: &Trajectory) -> PyResult<Bound<'py, PyDict>> {
    let tab = Table::new(py);
    tab.floats("t", t.times.clone())?;
    for (j, c) in ["x", "y", "psi", "u", "v", "r"].iter().enumerate() {
        tab.floats(c, t.robot.iter().map(|r| r[j]).collect())?;
    }
    for (j, c) in ["X", "Y", "N"].iter().enumerate() {
        tab.floats(c, t.commands.iter().map(|u| u[j]).collect())?;
    }
    Ok(tab.dict)
}

/// One row per (step, diver), by step then diver, as divers.csv.
fn divers<'py>(py: Python<'py>, t: &Trajectory) -> PyResult<Bound<'py, PyDict>> {
    let tab = Table::new(py);
    let rows: Vec<(usize, usize)> = (0..t.times.len())
        .flat_map(|k| (0..t.divers.len()).map(move |i| (k, i)))
        .collect();
    tab.floats("t", rows.iter().map(|&(k, _)| t.times[k]).collect())?;
    tab.dict.set_item(
        "diver",
        numpy::PyArray1::from_vec(py, rows.iter().map(|&(_, i)| i as i64).collect()),
    )?;
    for (j, c) in ["x", "y", "vx", "vy"].iter().enumerate() {
        tab.floats(
            c,
            rows.iter().map(|&(k, i)| t.divers[i][k].state[j]).collect(),
        )?;
    }
    Ok(tab.dict)
}

fn beliefs<'py>(py: Python<'py>, t: &Trajectory) -> PyResult<Bound<'py, PyDict>> {
    let tab = Table::new(py);
    tab.floats("t", t.times.clone())?;
    let robot = |k: usize| t.robot_beliefs.get(k).copied().flatten();
    let n = t.times.len();
    for (j, c) in ["x", "y", "psi"].iter().enumerate() {
        tab.floats(
            c,
            (0..n).map(|k| opt(robot(k).map(|b| b.mean[j]))).collect(),
        )?;
    }
    for (j, c) in ["std_x", "std_y"].iter().enumerate() {
        tab.floats(
            c,
            (0..n)
                .map(|k| opt(robot(k).map(|b| b.cov[(j, j)].sqrt())))
                .collect(),
        )?;
    }
    for (i, d) in t.diver_beliefs.iter().enumerate() {
        let b = |k: usize| d.get(k).copied().flatten();
        for (j, c) in ["x", "y", "vx", "vy"].iter().enumerate() {
            tab.floats(
                &format!("d{i}_{c}"),
                (0..n).map(|k| opt(b(k).map(|b| b.mean[j]))).collect(),
            )?;
        }
        for (j, c) in ["std_x", "std_y"].iter().enumerate() {
            tab.floats(
                &format!("d{i}_{c}"),
                (0..n)
                    .map(|k| opt(b(k).map(|b| b.cov[(j, j)].sqrt())))
                    .collect(),
            )?;
        }
    }
    Ok(tab.dict)
}

fn measurements<'py>(py: Python<'py>, t: &Trajectory) -> PyResult<Bound<'py, PyDict>> {
    let tab = Table::new(py);
    let n = t.times.len();
    tab.dict.set_item(
        "step",
        numpy::PyArray1::from_vec(py, (0..n as i64).collect()),
    )?;
    tab.floats("t", t.times.clone())?;
    for (j, c) in ["pose_x", "pose_y", "pose_psi"].iter().enumerate() {
        tab.floats(
            c,
            t.robot_measurements
                .iter()
                .map(|y| opt(y.map(|y| y[j])))
                .collect(),
        )?;
    }
    for (i, d) in t.diver_measurements.iter().enumerate() {
        for (j, c) in ["x", "y"].iter().enumerate() {
            tab.floats(
                &format!("diver{i}_{c}"),
                d.iter().map(|y| opt(y.map(|y| y[j]))).collect(),
            )?;
        }
    }
    Ok(tab.dict)
}

fn controls<'py>(py: Python<'py>, t: &Trajectory) -> PyResult<Bound<'py, PyDict>> {
    let tab = Table::new(py);
    let n = t.times.len();
    tab.dict.set_item(
        "step",
        numpy::PyArray1::from_vec(py, (0..n as i64).collect()),
    )?;
    tab.floats("t", t.times.clone())?;
    for (j, c) in ["X", "Y", "N"].iter().enumerate() {
        tab.floats(c, t.commands.iter().map(|u| u[j]).collect())?;
    }
    let status = (0..n)
        .map(|k| step_status_name(t.planner.get(k).and_then(Option::as_ref), t.status[k]))
        .collect();
    tab.strings("status", status)?;
    Ok(tab.dict)
}

fn planner<'py>(py: Python<'py>, t: &Trajectory) -> PyResult<Bound<'py, PyDict>> {
    let tab = Table::new(py);
    let n = t.times.len();
    let rec = |k: usize| t.planner.get(k).copied().flatten();
    tab.floats("t", t.times.clone())?;
    tab.strings(
        "status",
        (0..n)
            .map(|k| rec(k).map_or("none", |p| p.outcome.name()))
            .collect(),
    )?;
    tab.strings(
        "fallback",
        (0..n)
            .map(|k| rec(k).and_then(|p| p.fallback).map_or("", |f| f.name()))
            .collect(),
    )?;
    tab.floats(
        "iterations",
        (0..n)
            .map(|k| opt(rec(k).map(|p| p.iterations as f64)))
            .collect(),
    )?;
    tab.floats(
        "solve_time_us",
        (0..n)
            .map(|k| opt(rec(k).map(|p| p.solve_time.as_secs_f64() * 1e6)))
            .collect(),
    )?;
    tab.floats(
        "cost",
        (0..n).map(|k| opt(rec(k).map(|p| p.cost))).collect(),
    )?;
    tab.floats(
        "max_violation",
        (0..n)
            .map(|k| opt(rec(k).map(|p| p.max_violation)))
            .collect(),
    )?;
    tab.floats(
        "collision_violation",
        (0..n)
            .map(|k| opt(rec(k).map(|p| p.collision_violation)))
            .collect(),
    )?;
    tab.floats(
        "linear_violation",
        (0..n)
            .map(|k| opt(rec(k).map(|p| p.linear_violation)))
            .collect(),
    )?;
    Ok(tab.dict)
}
