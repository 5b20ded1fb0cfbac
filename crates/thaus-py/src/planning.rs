//! `thaus.Problem`, `thaus.Planner` and `thaus.Plan`: receding-horizon planning
//! (OLRHC and PCLRHC) on NumPy arrays.

use nalgebra::{Matrix4, Matrix6, Vector4, Vector6};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};
use thaus::diver::{ConstantVelocity, Diver};
use thaus::dynamics::coupled::{CoupledModel, VehicleParams};
use thaus::prelude::Gaussian;
use thaus::rhc::{
    CollisionSpec, DiverBelief, GoalSpec, HalfPlane, KappaSource, MAX_HORIZON, PlannerSettings,
    Propagation, ScpSettings,
};

use crate::arrays::{self, array, row_major};
use crate::errors::{self, guard};
use crate::scenario::{self, Scenario};

fn mode_from(name: &str) -> PyResult<Propagation> {
    match name {
        "ol" => Ok(Propagation::OpenLoop),
        "pcl" => Ok(Propagation::PartiallyClosedLoop),
        other => Err(errors::value_error(format!(
            "mode = {other:?}: expected \"ol\" (OLRHC) or \"pcl\" (PCLRHC)"
        ))),
    }
}

fn mode_name(m: Propagation) -> &'static str {
    match m {
        Propagation::OpenLoop => "ol",
        Propagation::PartiallyClosedLoop => "pcl",
    }
}

fn kappa_from(name: &str) -> PyResult<KappaSource> {
    match name {
        "table" => Ok(KappaSource::Table),
        "small-object" => Ok(KappaSource::SmallObject),
        other => Err(errors::value_error(format!(
            "kappa = {other:?}: expected \"table\" or \"small-object\""
        ))),
    }
}

fn kappa_name(k: KappaSource) -> &'static str {
    match k {
        KappaSource::Table => "table",
        KappaSource::SmallObject => "small-object",
    }
}

/// A receding-horizon planning problem: the robot model, the divers (constant
/// velocity), costs, the goal, walls and the collision chance constraint.
///
/// ``Problem(**kwargs)`` builds one from keyword arguments (every default is the S5
/// value); :meth:`Problem.from_scenario` takes a file's ``[planning]`` problem.
#[pyclass(module = "thaus._thaus", frozen)]
#[derive(Clone)]
pub struct Problem {
    pub problem: thaus::rhc::Problem,
    pub settings: ScpSettings,
}

#[pymethods]
impl Problem {
    /// Builds a problem from keyword arguments; the defaults are S5's (docs/spec.md §5).
    ///
    /// ``divers``: the number of constant-velocity divers (docs/spec.md §3 noise);
    /// ``mode``: ``"pcl"`` or ``"ol"``; ``kappa``: ``"table"`` or ``"small-object"``;
    /// ``walls``: ``(x_min, x_max, y_min, y_max)`` of a tank, or None; ``goal_diver``,
    /// ``goal_right``, ``goal_ahead``: the goal relative to a diver; ``dt``: the step (s);
    /// ``max_iterations``: the SCP iteration budget.
    ///
    /// Raises ValueError naming the argument and the value when one is out of range.
    #[new]
    #[pyo3(signature = (*, divers = None, mode = "pcl", horizon = None, kappa = "table", walls = None,
        delta = 0.01, robot_radius = 0.5, diver_radius = 0.5, goal_diver = None, goal_right = 2.0,
        goal_ahead = 0.0, beta = 0.99, dt = 0.25, max_iterations = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        divers: Option<&Bound<'_, PyAny>>,
        mode: &str,
        horizon: Option<&Bound<'_, PyAny>>,
        kappa: &str,
        walls: Option<(f64, f64, f64, f64)>,
        delta: f64,
        robot_radius: f64,
        diver_radius: f64,
        goal_diver: Option<&Bound<'_, PyAny>>,
        goal_right: f64,
        goal_ahead: f64,
        beta: f64,
        dt: f64,
        max_iterations: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Problem> {
        guard(|| {
            // Defaults (S5): one diver, m = 20, the goal relative to diver 0.
            let divers: usize = arrays::opt_uint("divers", divers)?.unwrap_or(1);
            let horizon: usize = arrays::opt_uint("horizon", horizon)?.unwrap_or(20);
            let goal_diver: usize = arrays::opt_uint("goal_diver", goal_diver)?.unwrap_or(0);
            let max_iterations: Option<usize> = arrays::opt_uint("max_iterations", max_iterations)?;
            if divers > thaus::scenario::MAX_DIVERS {
                return Err(errors::value_error(format!(
                    "divers = {divers}: at most {}",
                    thaus::scenario::MAX_DIVERS
                )));
            }
            let reference = CoupledModel::reference();
            let model = CoupledModel::new(VehicleParams::table_iv(), dt, reference.substeps())
                .map_err(|e| errors::other("dt", e))?;
            let diver = ConstantVelocity::reference(dt).map_err(|e| errors::other("dt", e))?;
            if horizon == 0 || horizon > MAX_HORIZON {
                return Err(errors::value_error(format!(
                    "horizon = {horizon}: must be an integer in [1, {MAX_HORIZON}]"
                )));
            }
            let mut problem =
                thaus::rhc::Problem::new(model, vec![Diver::ConstantVelocity(diver); divers])
                    .with_mode(mode_from(mode)?)
                    .with_horizon(horizon)
                    .with_beta(beta)
                    .with_goal(GoalSpec {
                        diver: goal_diver,
                        right: goal_right,
                        ahead: goal_ahead,
                        ..GoalSpec::default()
                    })
                    .with_collision(CollisionSpec {
                        delta,
                        robot_radius,
                        diver_radius,
                        kappa: kappa_from(kappa)?,
                    });
            if let Some((x0, x1, y0, y1)) = walls {
                problem = problem.with_linear(HalfPlane::tank((x0, x1), (y0, y1)));
            }
            problem.validate().map_err(errors::input)?;
            let mut settings = ScpSettings::default();
            if let Some(n) = max_iterations {
                settings.max_iterations = n;
            }
            settings
                .validate()
                .map_err(|e| errors::other("max_iterations", e))?;
            Ok(Problem { problem, settings })
        })
    }

    /// The ``[planning]`` problem of a scenario (a Scenario or a path), with its
    /// ``[planning.solver]`` settings; the site's structures (``[[world.obstacles]]``)
    /// unless ``[planning]`` has its own, as ``thaus plan``.
    #[staticmethod]
    fn from_scenario(scenario: &Bound<'_, PyAny>) -> PyResult<Problem> {
        guard(|| {
            let s = scenario::from_arg(scenario)?;
            let s = s.get();
            let spec = s.planning()?;
            // The controllers' hull of the file's [vehicle] (Table IV when absent).
            let hull = s.inner.hulls().map_err(errors::input)?.model;
            // The site's structures ([[world.obstacles]]) unless [planning] has its own.
            let site = s.inner.site_obstacles().map_err(errors::input)?;
            let problem = spec
                .problem_at_site("planning", &hull, &site)
                .map_err(errors::input)?;
            let settings = spec.settings("planning").map_err(errors::input)?;
            Ok(Problem { problem, settings })
        })
    }

    /// ``"ol"`` or ``"pcl"``.
    #[getter]
    fn mode(&self) -> &'static str {
        mode_name(self.problem.mode)
    }

    /// ``"table"`` or ``"small-object"``.
    #[getter]
    fn kappa(&self) -> &'static str {
        kappa_name(self.problem.collision.kappa)
    }

    /// The horizon m.
    #[getter]
    fn horizon(&self) -> usize {
        self.problem.horizon
    }

    /// The step (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.problem.model.dt()
    }

    /// The number of divers.
    #[getter]
    fn divers(&self) -> usize {
        self.problem.divers.len()
    }

    /// The combined collision radius R (m).
    #[getter]
    fn combined_radius(&self) -> f64 {
        self.problem.combined_radius()
    }

    fn __repr__(&self) -> String {
        format!(
            "Problem(mode={:?}, kappa={:?}, horizon={}, divers={}, dt={})",
            self.mode(),
            self.kappa(),
            self.problem.horizon,
            self.problem.divers.len(),
            self.problem.model.dt()
        )
    }
}

/// The beliefs of a call: the robot's and one per diver, each given as ``(mean, cov)``
/// or ``(mean, cov, heading)``.
fn beliefs(
    robot_mean: &Bound<'_, PyAny>,
    robot_cov: &Bound<'_, PyAny>,
    divers: &Bound<'_, PyAny>,
) -> PyResult<(Gaussian<6>, Vec<DiverBelief>)> {
    let mean: Vector6<f64> = arrays::vector("robot_mean", robot_mean)?;
    let cov: Matrix6<f64> = arrays::matrix("robot_cov", robot_cov)?;
    let robot = Gaussian::new("robot", mean, cov).map_err(errors::input)?;
    let mut out = Vec::new();
    let items: Vec<Bound<'_, PyAny>> = divers
        .try_iter()
        .map_err(|_| {
            PyTypeError::new_err(format!(
                "divers = {}: expected a list of (mean, cov) or (mean, cov, heading)",
                arrays::repr(divers)
            ))
        })?
        .collect::<PyResult<_>>()?;
    for (k, d) in items.iter().enumerate() {
        let name = format!("divers[{k}]");
        let parts: Vec<Bound<'_, PyAny>> = match d.cast::<PyTuple>() {
            Ok(t) => t.iter().collect(),
            Err(_) => match d.cast::<PyList>() {
                Ok(l) => l.iter().collect(),
                Err(_) => Vec::new(),
            },
        };
        if parts.len() != 2 && parts.len() != 3 {
            return Err(PyTypeError::new_err(format!(
                "{name} = {}: expected (mean, cov) or (mean, cov, heading)",
                arrays::repr(d)
            )));
        }
        let mean: Vector4<f64> = arrays::vector(&format!("{name} mean"), &parts[0])?;
        let cov: Matrix4<f64> = arrays::matrix(&format!("{name} cov"), &parts[1])?;
        let heading = match parts.get(2) {
            Some(h) => h.extract::<f64>().map_err(|_| {
                PyTypeError::new_err(format!(
                    "{name} heading = {}: expected a number (rad)",
                    arrays::repr(h)
                ))
            })?,
            None => 0.0,
        };
        if !heading.is_finite() {
            return Err(errors::value_error(format!(
                "{name} heading = {heading}: not a finite number"
            )));
        }
        let belief = Gaussian::new(&name, mean, cov).map_err(errors::input)?;
        out.push(DiverBelief {
            belief,
            heading: thaus::core::angle::wrap(heading),
        });
    }
    Ok((robot, out))
}

/// `ValueError` naming `divers` unless there is one belief per diver of the problem.
fn check_count(problem: &thaus::rhc::Problem, divers: &[DiverBelief]) -> PyResult<()> {
    let n = problem.divers.len();
    if divers.len() != n {
        return Err(errors::value_error(format!(
            "divers: expected {n} beliefs (one per diver of the problem), got {}",
            divers.len()
        )));
    }
    Ok(())
}

/// A receding-horizon planner (OLRHC or PCLRHC, solved by sequential convex programming).
///
/// ``Planner(scenario)`` takes the file's ``[planning]`` problem and solver settings
/// (``mode``, ``kappa`` and ``horizon`` override them, as ``thaus plan``'s flags do);
/// ``Planner(problem)`` takes a :class:`Problem`.
#[pyclass(module = "thaus._thaus")]
pub struct Planner {
    problem: thaus::rhc::Problem,
    settings: PlannerSettings,
    // A Mutex for `Sync` (the QP backend is `Send` only); `&mut self` never waits on it.
    planner: std::sync::Mutex<thaus::rhc::Planner>,
}

impl Planner {
    fn inner(&mut self) -> &mut thaus::rhc::Planner {
        self.planner.get_mut().unwrap_or_else(|e| e.into_inner())
    }
}

#[pymethods]
impl Planner {
    /// A planner for a Scenario, a path to one, or a Problem.
    #[new]
    #[pyo3(signature = (problem, *, mode = None, kappa = None, horizon = None))]
    fn new(
        problem: &Bound<'_, PyAny>,
        mode: Option<&str>,
        kappa: Option<&str>,
        horizon: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Planner> {
        guard(|| {
            let horizon: Option<usize> = arrays::opt_uint("horizon", horizon)?;
            let p = match problem.cast::<Problem>() {
                Ok(p) => p.get().clone(),
                Err(_) => {
                    if problem.cast::<Scenario>().is_err()
                        && problem.extract::<std::path::PathBuf>().is_err()
                    {
                        return Err(PyTypeError::new_err(format!(
                            "problem = {}: expected a thaus.Scenario, a path or a thaus.Problem",
                            arrays::repr(problem)
                        )));
                    }
                    Problem::from_scenario(problem)?
                }
            };
            let mut pr = p.problem;
            if let Some(m) = mode {
                pr.mode = mode_from(m)?;
            }
            if let Some(k) = kappa {
                pr.collision.kappa = kappa_from(k)?;
            }
            if let Some(m) = horizon {
                if m == 0 || m > MAX_HORIZON {
                    return Err(errors::value_error(format!(
                        "horizon = {m}: must be an integer in [1, {MAX_HORIZON}]"
                    )));
                }
                pr.horizon = m;
            }
            let settings = PlannerSettings::from(p.settings);
            let planner = thaus::rhc::Planner::new(pr.clone(), settings).map_err(errors::rhc)?;
            Ok(Planner {
                problem: pr,
                settings,
                planner: std::sync::Mutex::new(planner),
            })
        })
    }

    /// One solve from the given beliefs, cold (zero controls), as ``thaus plan`` does;
    /// the warm start of :meth:`step` is left as it is.
    ///
    /// ``robot_mean`` (6,) is [x, y, psi, u, v, r], ``robot_cov`` (6, 6); ``divers`` one
    /// ``(mean (4,), cov (4, 4))`` or ``(mean, cov, heading)`` per diver of the problem,
    /// mean [x, y, vx, vy]. Returns a :class:`Plan`. Raises ValueError naming the belief
    /// when one is not finite or not positive semi-definite, or the count is wrong.
    #[pyo3(signature = (robot_mean, robot_cov, divers = None))]
    fn plan(
        &self,
        py: Python<'_>,
        robot_mean: &Bound<'_, PyAny>,
        robot_cov: &Bound<'_, PyAny>,
        divers: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Plan> {
        guard(|| {
            let empty = PyList::empty(py);
            let (robot, ds) = beliefs(robot_mean, robot_cov, divers.unwrap_or(empty.as_any()))?;
            check_count(&self.problem, &ds)?;
            let (problem, settings) = (self.problem.clone(), self.settings);
            let plan = py.detach(move || -> Result<_, thaus::rhc::RhcError> {
                let mut p = thaus::rhc::Planner::new(problem, settings)?;
                p.step(&robot, &ds)?;
                Ok(p.plan().clone())
            });
            let plan = plan.map_err(errors::rhc)?;
            Ok(Plan::new(&self.problem, plan))
        })
    }

    /// One receding-horizon step: plans from the given beliefs warm-started from the
    /// previous step's plan shifted by one stage (cold on the first step, or after
    /// :meth:`reset`). Arguments and result as :meth:`plan`.
    #[pyo3(signature = (robot_mean, robot_cov, divers = None))]
    fn step(
        &mut self,
        py: Python<'_>,
        robot_mean: &Bound<'_, PyAny>,
        robot_cov: &Bound<'_, PyAny>,
        divers: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Plan> {
        guard(|| {
            let empty = PyList::empty(py);
            let (robot, ds) = beliefs(robot_mean, robot_cov, divers.unwrap_or(empty.as_any()))?;
            check_count(&self.problem, &ds)?;
            let problem = self.problem.clone();
            let planner = self.inner();
            let plan = py
                .detach(move || planner.step(&robot, &ds).cloned())
                .map_err(errors::rhc)?;
            Ok(Plan::new(&problem, plan))
        })
    }

    /// Forgets the previous plan: the next :meth:`step` starts cold.
    fn reset(&mut self) {
        self.inner().reset();
    }

    /// The problem solved (``mode``, ``kappa`` and ``horizon`` as overridden).
    #[getter]
    fn problem(&self) -> Problem {
        Problem {
            problem: self.problem.clone(),
            settings: self.settings.scp,
        }
    }
}

/// What a planning step returned: the status, the planned beliefs and the solver's effort.
///
/// Arrays are in stage order: ``controls`` (m, 3) of [X, Y, N]; ``means`` (m+1, 6) of
/// [x, y, psi, u, v, r]; ``covariances`` (m+1, 6, 6); ``diver_means`` (D, m+1, 4);
/// ``diver_covariances`` (D, m+1, 4, 4); ``goals`` (m+1, 2); ``kappa_values`` and
/// ``collision_probability`` (D, m), stages 1..m. :meth:`to_dict` gives every field under
/// the keys of ``thaus plan``'s JSON.
#[pyclass(module = "thaus._thaus", frozen)]
pub struct Plan {
    mode: &'static str,
    kappa: &'static str,
    dt: f64,
    radius: f64,
    plan: thaus::rhc::Plan,
}

impl Plan {
    fn new(problem: &thaus::rhc::Problem, plan: thaus::rhc::Plan) -> Plan {
        Plan {
            mode: mode_name(problem.mode),
            kappa: kappa_name(problem.collision.kappa),
            dt: problem.model.dt(),
            radius: problem.combined_radius(),
            plan,
        }
    }

    fn t(&self) -> &thaus::rhc::Trajectory {
        &self.plan.trajectory
    }

    fn per_diver(&self, f: impl Fn(usize, usize) -> f64) -> (Vec<usize>, Vec<f64>) {
        let (nd, m) = (self.t().diver_count(), self.t().horizon());
        let data = (0..nd)
            .flat_map(|d| (1..=m).map(move |i| (d, i)))
            .map(|(d, i)| f(i, d))
            .collect();
        (vec![nd, m], data)
    }
}

#[pymethods]
impl Plan {
    /// ``"converged"``, ``"budget_exceeded"`` (stopped before converging, with a
    /// feasible plan) or ``"infeasible"`` (the plan is a fallback, not safe).
    #[getter]
    fn status(&self) -> &'static str {
        self.plan.status.name()
    }

    /// Whether the plan satisfies every constraint.
    #[getter]
    fn feasible(&self) -> bool {
        self.plan.status.is_feasible()
    }

    /// For ``budget_exceeded``: ``"iteration_budget"``, ``"time_budget"``, ``"stalled"`` or
    /// ``"not_stationary"``.
    #[getter]
    fn stop_reason(&self) -> Option<&'static str> {
        self.plan.status.stop_reason().map(|r| r.name())
    }

    /// Where the SCP started: ``"zero"``, ``"warm"``, ``"given"``, ``"goal_seeking"`` or
    /// ``"stop_and_keep_clear"`` (with ``multi_start``, the start whose plan was kept).
    #[getter]
    fn initial_guess(&self) -> &'static str {
        self.plan.info.initial_guess.name()
    }

    /// For ``infeasible``: ``"previous_tail"``, ``"stop_and_keep_clear"`` or
    /// ``"last_iterate"``.
    #[getter]
    fn fallback(&self) -> Option<&'static str> {
        self.plan.status.fallback().map(|f| f.name())
    }

    /// ``"ol"`` or ``"pcl"``.
    #[getter]
    fn mode(&self) -> &'static str {
        self.mode
    }

    /// ``"table"`` or ``"small-object"``.
    #[getter]
    fn kappa(&self) -> &'static str {
        self.kappa
    }

    /// The step (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.dt
    }

    /// The horizon m.
    #[getter]
    fn horizon(&self) -> usize {
        self.t().horizon()
    }

    /// SCP iterations.
    #[getter]
    fn iterations(&self) -> usize {
        self.plan.info.scp_iterations
    }

    /// Interior-point iterations over all the convex subproblems.
    #[getter]
    fn qp_iterations(&self) -> u32 {
        self.plan.info.qp_iterations
    }

    /// Wall time of the solve (µs).
    #[getter]
    fn solve_time_us(&self) -> f64 {
        self.plan.info.solve_time.as_secs_f64() * 1e6
    }

    /// KKT residual of the last convex subproblem.
    #[getter]
    fn kkt_residual(&self) -> f64 {
        self.plan.info.kkt_residual
    }

    /// The first-order certificate of the planning problem at the plan (the largest of
    /// `nlp_kkt_parts`' stationarity, feasibility and complementarity; docs/optimality.md).
    #[getter]
    fn nlp_kkt(&self) -> f64 {
        self.plan.info.nlp_kkt.residual
    }

    /// The certificate's parts: `stationarity`, `feasibility`, `complementarity`,
    /// `violation_stationarity` (None unless infeasible), `active`, `binding`.
    #[getter]
    fn nlp_kkt_parts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c = self.plan.info.nlp_kkt;
        let d = PyDict::new(py);
        d.set_item("stationarity", c.stationarity)?;
        d.set_item("feasibility", c.feasibility)?;
        d.set_item("complementarity", c.complementarity)?;
        d.set_item(
            "violation_stationarity",
            Some(c.violation_stationarity).filter(|v| v.is_finite()),
        )?;
        d.set_item("active", c.active)?;
        d.set_item("binding", c.binding)?;
        Ok(d)
    }

    /// The final ℓ₁ penalty ρ.
    #[getter]
    fn penalty(&self) -> f64 {
        self.plan.info.penalty
    }

    /// Exact expected cost of the plan.
    #[getter]
    fn cost(&self) -> f64 {
        self.t().cost()
    }

    /// Largest constraint violation (0 when feasible).
    #[getter]
    fn max_violation(&self) -> f64 {
        self.t().max_violation()
    }

    /// (m, 3): the controls [X, Y, N] of stages 0..m-1.
    #[getter]
    fn controls<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let c = self.t().controls();
        array(
            py,
            &[c.len(), 3],
            c.iter().flat_map(|c| c.iter().copied()).collect(),
        )
        .into_any()
    }

    /// (m+1, 6): the planned robot means [x, y, psi, u, v, r].
    #[getter]
    fn means<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let x = self.t().means();
        array(
            py,
            &[x.len(), 6],
            x.iter().flat_map(|x| x.iter().copied()).collect(),
        )
        .into_any()
    }

    /// (m+1, 6, 6): the planned robot covariances.
    #[getter]
    fn covariances<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let c = self.t().covariances();
        array(py, &[c.len(), 6, 6], c.iter().flat_map(row_major).collect()).into_any()
    }

    /// (D, m+1, 4): the predicted diver means [x, y, vx, vy].
    #[getter]
    fn diver_means<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let t = self.t();
        let (nd, m) = (t.diver_count(), t.horizon());
        let data = (0..nd)
            .flat_map(|d| t.diver_means(d).iter().flat_map(|x| x.iter().copied()))
            .collect();
        array(py, &[nd, m + 1, 4], data).into_any()
    }

    /// (D, m+1, 4, 4): the predicted diver covariances.
    #[getter]
    fn diver_covariances<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let t = self.t();
        let (nd, m) = (t.diver_count(), t.horizon());
        let data = (0..nd)
            .flat_map(|d| t.diver_covariances(d).iter().flat_map(row_major))
            .collect();
        array(py, &[nd, m + 1, 4, 4], data).into_any()
    }

    /// (m+1, 2): the goal positions.
    #[getter]
    fn goals<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let g = self.t().goals();
        array(
            py,
            &[g.len(), 2],
            g.iter().flat_map(|g| g.iter().copied()).collect(),
        )
        .into_any()
    }

    /// (D, m): κ of each diver's collision constraint at stages 1..m.
    #[getter]
    fn kappa_values<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let (s, d) = self.per_diver(|i, d| self.t().kappa(i, d));
        array(py, &s, d).into_any()
    }

    /// (D, m): the exact collision probability at the planned beliefs, stages 1..m.
    #[getter]
    fn collision_probability<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let (s, d) = self.per_diver(|i, d| self.t().collision_probability(i, d, self.radius));
        array(py, &s, d).into_any()
    }

    /// The start of the next receding-horizon step if everything goes as planned:
    /// ``(robot_mean, robot_cov, divers)``, the beliefs predicted for stage 1 (each
    /// diver's heading updated from its predicted velocity, else kept from ``headings``,
    /// the headings the plan was made from, default 0) — the arguments of the next
    /// :meth:`Planner.step` in a simulation or benchmark.
    #[pyo3(signature = (headings = None))]
    fn predicted_start<'py>(
        &self,
        py: Python<'py>,
        headings: Option<Vec<f64>>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        guard(|| {
            let t = self.t();
            let nd = t.diver_count();
            let headings = headings.unwrap_or_else(|| vec![0.0; nd]);
            if headings.len() != nd {
                return Err(errors::value_error(format!(
                    "headings: expected {nd}, got {}",
                    headings.len()
                )));
            }
            let now: Vec<DiverBelief> = (0..nd)
                .map(|d| DiverBelief {
                    belief: t.diver(0, d),
                    heading: headings[d],
                })
                .collect();
            let (robot, divers, _) = t.predicted_start(&now);
            let rm = array(py, &[6], robot.mean.iter().copied().collect());
            let rc = array(py, &[6, 6], row_major(&robot.cov).collect());
            let mut ds = Vec::new();
            for d in &divers {
                let m = array(py, &[4], d.belief.mean.iter().copied().collect());
                let c = array(py, &[4, 4], row_major(&d.belief.cov).collect());
                ds.push((m, c, d.heading).into_pyobject(py)?.into_any());
            }
            (rm, rc, ds).into_pyobject(py)
        })
    }

    /// Every field under the keys of ``thaus plan``'s JSON (``covariances`` as
    /// (m+1, 6, 6) arrays rather than rows of 36).
    fn to_dict<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(slf.py());
        for k in [
            "mode",
            "kappa",
            "dt",
            "horizon",
            "status",
            "stop_reason",
            "fallback",
            "initial_guess",
            "iterations",
            "qp_iterations",
            "solve_time_us",
            "kkt_residual",
            "nlp_kkt",
            "nlp_kkt_parts",
            "penalty",
            "cost",
            "max_violation",
            "controls",
            "means",
            "covariances",
            "diver_means",
            "goals",
            "kappa_values",
            "collision_probability",
        ] {
            d.set_item(k, slf.getattr(k)?)?;
        }
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "Plan(status={:?}, mode={:?}, horizon={}, cost={}, iterations={})",
            self.status(),
            self.mode,
            self.t().horizon(),
            self.t().cost(),
            self.plan.info.scp_iterations
        )
    }
}
