//! `thaus.campaign` and `thaus.campaign_merge`: seeded closed-loop campaigns, sharded,
//! run with the GIL released, and their shards pooled exactly as `thaus campaign merge`
//! pools them (`thaus_sim::merge`).

use std::time::Duration;

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList, PyTuple};
use thaus::sim::campaign::{
    Campaign, CampaignSettings, EpisodeMetrics, EpisodeResult, MAX_EPISODES, MAX_THREADS,
    OutcomeCounts, Shard, episode_count, run_campaign,
};
use thaus::sim::merge::{CampaignId, ShardRecords, merge_shards};
use thaus::sim::summarize_campaign;

use crate::arrays::{self, array};
use crate::errors::{self, guard};
use crate::scenario;

/// The results of a campaign, or of one shard of it: every (episode, controller) job's
/// measures. Pickles, so that it can come back from a worker process (Dask, multiprocessing).
#[pyclass(module = "thaus._thaus", frozen)]
pub struct CampaignResult {
    id: CampaignId,
    campaign: Campaign,
}

fn shard_arg(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Shard> {
    let Some(obj) = obj else {
        return Ok(Shard::ALL);
    };
    if let Ok(text) = obj.extract::<String>() {
        return Shard::parse(&text).map_err(errors::input);
    }
    if let Ok((i, k)) = obj.extract::<(i64, i64)>() {
        return Shard::parse(&format!("{i}/{k}")).map_err(errors::input);
    }
    Err(PyTypeError::new_err(format!(
        "shard = {}: expected \"I/K\" or (I, K), 1 <= I <= K",
        arrays::repr(obj)
    )))
}

/// Runs ``runs`` closed-loop episodes of a scenario per controller, in parallel on
/// ``threads`` threads (default: one per core), with the GIL released. ``shard``
/// (``"I/K"`` or ``(I, K)``) runs only the episodes k with k mod K = I - 1;
/// ``controllers`` the named ``[[controllers]]`` (default: all, file order). Episode k
/// runs the world seed derived from (seed, k) alone, so the result does not depend on
/// the thread count, and the shards pooled by :func:`campaign_merge` are the unsharded
/// campaign bit for bit.
#[pyfunction]
#[pyo3(signature = (scenario, runs, seed, threads = None, shard = None, controllers = None))]
pub fn campaign(
    py: Python<'_>,
    scenario: &Bound<'_, PyAny>,
    runs: &Bound<'_, PyAny>,
    seed: &Bound<'_, PyAny>,
    threads: Option<&Bound<'_, PyAny>>,
    shard: Option<&Bound<'_, PyAny>>,
    controllers: Option<Vec<String>>,
) -> PyResult<CampaignResult> {
    guard(|| {
        let runs: u64 = arrays::uint("runs", runs)?;
        let seed: u64 = arrays::uint("seed", seed)?;
        let threads: Option<usize> = arrays::opt_uint("threads", threads)?;
        let s = scenario::from_arg(scenario)?;
        let s = s.get();
        let cl = s.closed_loop()?;
        let names: Vec<String> = match controllers {
            Some(n) if !n.is_empty() => n,
            _ => cl
                .controller_names()
                .iter()
                .map(|n| n.to_string())
                .collect(),
        };
        for (i, n) in names.iter().enumerate() {
            if !cl.controller_names().contains(&n.as_str()) {
                return Err(errors::value_error(format!(
                    "controllers: {n:?}: no such controller in {}; it has {:?}",
                    s.path.display(),
                    cl.controller_names()
                )));
            }
            if names[..i].contains(n) {
                return Err(errors::value_error(format!(
                    "controllers: {n:?}: given twice"
                )));
            }
        }
        let settings = CampaignSettings {
            runs,
            seed,
            shard: shard_arg(shard)?,
            threads,
            collision_radius: cl.collision_radius(),
            goal: cl.goal,
        };
        settings.validate().map_err(|e| {
            // The settings name the CLI's flags; here they are keyword arguments.
            errors::value_error(e.to_string().replace("--", ""))
        })?;
        let episodes = episode_count(settings.runs, settings.shard);
        if episodes > MAX_EPISODES {
            return Err(errors::value_error(format!(
                "runs = {runs}: gives {episodes} episodes in this call; at most {MAX_EPISODES} \
                 (split the campaign into shards)"
            )));
        }
        if let Some(t) = threads
            && t > MAX_THREADS
        {
            return Err(errors::value_error(format!(
                "threads = {t}: at most {MAX_THREADS}"
            )));
        }
        let id = CampaignId {
            scenario_sha256: s.sha256(),
            scenario: s.inner.name.clone(),
            file: s.path.display().to_string(),
            runs,
            seed,
            shard: settings.shard,
            controllers: names.clone(),
            steps_per_episode: cl.world.steps,
            dt: cl.world.dt,
            collision_radius: settings.collision_radius,
        };
        let (cl, names) = (&cl, &names);
        let c = py
            .detach(move || {
                run_campaign(
                    &cl.world,
                    names,
                    |n| cl.controller(Some(n)),
                    &settings,
                    &|| {},
                )
            })
            .map_err(|e| errors::sim_in(&s.path.display().to_string(), e))?;
        Ok(CampaignResult { id, campaign: c })
    })
}

/// Pools the shards of one campaign (a list of :class:`CampaignResult`) into the result
/// of the whole, exactly as ``thaus campaign merge``: they must be of the same scenario
/// file (by content hash), seed, runs and controllers, disjoint and complete (ValueError
/// naming the shard otherwise); the episodes are sorted by (episode, controller), and
/// every statistic is recomputed from them.
#[pyfunction]
pub fn campaign_merge(results: &Bound<'_, PyAny>) -> PyResult<CampaignResult> {
    guard(|| {
        let items: Vec<Bound<'_, PyAny>> = results
            .try_iter()
            .map_err(|_| {
                PyTypeError::new_err(format!(
                    "results = {}: expected a list of thaus.CampaignResult",
                    arrays::repr(results)
                ))
            })?
            .collect::<PyResult<_>>()?;
        let mut parts = Vec::with_capacity(items.len());
        let mut wall = Duration::ZERO;
        for (k, r) in items.iter().enumerate() {
            let r = r.cast::<CampaignResult>().map_err(|_| {
                PyTypeError::new_err(format!(
                    "results[{k}] = {}: expected a thaus.CampaignResult",
                    arrays::repr(r)
                ))
            })?;
            let r = r.get();
            if !r.campaign.is_complete() {
                return Err(errors::value_error(format!(
                    "results[{k}]: an incomplete shard"
                )));
            }
            wall += r.campaign.wall_time;
            parts.push(ShardRecords {
                label: format!("results[{k}] (shard {})", r.id.shard),
                id: r.id.clone(),
                episodes: r.campaign.episodes.clone(),
            });
        }
        let (id, mut campaign) =
            merge_shards(parts).map_err(|e| errors::value_error(e.to_string()))?;
        campaign.wall_time = wall;
        Ok(CampaignResult { id, campaign })
    })
}

type MetricsState = (
    usize,
    usize,
    usize,
    f64,
    f64,
    f64,
    [u64; 8],
    Vec<f64>,
    Vec<f64>,
);
type EpisodeState = (u64, u64, usize, u64, Option<MetricsState>, Option<String>);

/// Rebuilds a CampaignResult from its pickled state (not part of the API).
#[pyfunction]
#[pyo3(name = "_campaign_from_state")]
pub fn campaign_from_state(state: &Bound<'_, PyTuple>) -> PyResult<CampaignResult> {
    guard(|| {
        #[allow(clippy::type_complexity)]
        let (sha, name, file, runs, seed, shard, controllers, steps, dt, radius, wall_ns, eps): (
            String,
            String,
            String,
            u64,
            u64,
            String,
            Vec<String>,
            usize,
            f64,
            f64,
            u64,
            Vec<EpisodeState>,
        ) = state.extract()?;
        let shard = Shard::parse(&shard).map_err(errors::input)?;
        let episodes = eps
            .into_iter()
            .map(|(episode, seed, controller, wall, m, err)| {
                let metrics = match (m, err) {
                    (Some((steps, cs, scs, ms, tm, tp, o, te, st)), _) => Ok(EpisodeMetrics {
                        steps,
                        collision_steps: cs,
                        structure_collision_steps: scs,
                        min_separation: ms,
                        tracking_errors: te,
                        tracking_median: tm,
                        tracking_p95: tp,
                        outcomes: OutcomeCounts {
                            converged: o[0],
                            budget: o[1],
                            infeasible: o[2],
                            failed: o[3],
                            fallback: o[4],
                            no_estimate: o[5],
                            scp_iterations: o[6],
                            qp_iterations: o[7],
                        },
                        solve_times_us: st,
                    }),
                    (None, e) => Err(e.unwrap_or_default()),
                };
                EpisodeResult {
                    episode,
                    seed,
                    controller,
                    metrics,
                    wall_time: Duration::from_nanos(wall),
                }
            })
            .collect();
        let id = CampaignId {
            scenario_sha256: sha,
            scenario: name,
            file,
            runs,
            seed,
            shard,
            controllers: controllers.clone(),
            steps_per_episode: steps,
            dt,
            collision_radius: radius,
        };
        let campaign = Campaign {
            settings: CampaignSettings {
                runs,
                seed,
                shard,
                threads: None,
                collision_radius: radius,
                goal: thaus::sim::GoalGeometry {
                    port_offset: 0.0,
                    lookahead: 0.0,
                    reference: 0,
                },
            },
            controllers,
            episodes,
            wall_time: Duration::from_nanos(wall_ns),
        };
        Ok(CampaignResult { id, campaign })
    })
}

fn nanos(d: Duration) -> u64 {
    u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)
}

#[pymethods]
impl CampaignResult {
    /// The rows of ``episodes.csv``, one per (episode, controller), as a dict of columns:
    /// ``episode``, ``seed`` (uint64), ``controller``, ``steps``, ``collision_steps``,
    /// ``structure_collision_steps``,
    /// ``min_separation``, ``tracking_median``, ``tracking_p95``, the outcome counts
    /// ``converged`` … ``qp_iterations`` and ``error`` ("" for a job that ran). A failed
    /// job's measures are NaN (floats) and -1 (counts).
    #[getter]
    fn episodes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let e = &self.campaign.episodes;
        let d = PyDict::new(py);
        d.set_item(
            "episode",
            numpy::PyArray1::from_vec(py, e.iter().map(|r| r.episode as i64).collect::<Vec<_>>()),
        )?;
        d.set_item(
            "seed",
            numpy::PyArray1::from_vec(py, e.iter().map(|r| r.seed).collect::<Vec<u64>>()),
        )?;
        d.set_item(
            "controller",
            PyList::new(
                py,
                e.iter()
                    .map(|r| self.campaign.controllers[r.controller].as_str()),
            )?,
        )?;
        fn m(r: &EpisodeResult) -> Option<&EpisodeMetrics> {
            r.metrics.as_ref().ok()
        }
        let count = |name: &str, f: &dyn Fn(&EpisodeMetrics) -> u64| -> PyResult<()> {
            d.set_item(
                name,
                numpy::PyArray1::from_vec(
                    py,
                    e.iter()
                        .map(|r| m(r).map_or(-1, |x| f(x) as i64))
                        .collect::<Vec<i64>>(),
                ),
            )
        };
        let float = |name: &str, f: &dyn Fn(&EpisodeMetrics) -> f64| -> PyResult<()> {
            d.set_item(
                name,
                array(
                    py,
                    &[e.len()],
                    e.iter().map(|r| m(r).map_or(f64::NAN, f)).collect(),
                ),
            )
        };
        count("steps", &|x| x.steps as u64)?;
        count("collision_steps", &|x| x.collision_steps as u64)?;
        count("structure_collision_steps", &|x| {
            x.structure_collision_steps as u64
        })?;
        float("min_separation", &|x| x.min_separation)?;
        float("tracking_median", &|x| x.tracking_median)?;
        float("tracking_p95", &|x| x.tracking_p95)?;
        count("converged", &|x| x.outcomes.converged)?;
        count("budget", &|x| x.outcomes.budget)?;
        count("infeasible", &|x| x.outcomes.infeasible)?;
        count("failed", &|x| x.outcomes.failed)?;
        count("fallback_steps", &|x| x.outcomes.fallback)?;
        count("no_estimate_steps", &|x| x.outcomes.no_estimate)?;
        count("scp_iterations", &|x| x.outcomes.scp_iterations)?;
        count("qp_iterations", &|x| x.outcomes.qp_iterations)?;
        d.set_item(
            "error",
            PyList::new(
                py,
                e.iter()
                    .map(|r| r.metrics.as_ref().err().map_or("", String::as_str)),
            )?,
        )?;
        Ok(d)
    }

    /// ``episodes.csv`` as ``thaus campaign`` writes it (bytes).
    fn episodes_csv<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        guard(|| {
            let b = self
                .campaign
                .episodes_csv()
                .map_err(|e| errors::value_error(e.to_string()))?;
            Ok(PyBytes::new(py, &b))
        })
    }

    /// ``timing.csv`` as ``thaus campaign`` writes it (bytes; machine dependent).
    fn timing_csv<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.campaign.timing_csv())
    }

    /// The statistics per controller (the ``controllers`` of ``summary.json``): a dict
    /// name → dict with ``episodes``, ``episodes_failed``, ``steps``, ``collision_steps``,
    /// ``collision_step_rate`` with ``collision_step_rate_ci95`` (Wilson) and
    /// ``collision_step_rate_ci95_episode`` (cluster-robust), ``episodes_with_collision``
    /// with ``episodes_with_collision_ci95`` (Clopper–Pearson), the same for the
    /// structures (``structure_collision_steps``, ``structure_collision_step_rate`` with
    /// its two intervals, ``episodes_with_structure_collision`` with its), ``min_separation``
    /// (p1, p5, p50), ``tracking_error`` (median, p95), ``fallback_steps`` and
    /// ``solve_time_us`` (median, p99, max; None for a controller that does not plan).
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        guard(|| {
            let out = PyDict::new(py);
            for s in summarize_campaign(&self.campaign) {
                let d = PyDict::new(py);
                d.set_item("episodes", s.episodes)?;
                d.set_item("episodes_failed", s.episodes_failed)?;
                d.set_item("steps", s.steps)?;
                d.set_item("collision_steps", s.collision_steps)?;
                d.set_item("collision_step_rate", s.collision_step_rate)?;
                d.set_item("collision_step_rate_ci95", s.collision_step_rate_wilson)?;
                d.set_item(
                    "collision_step_rate_ci95_episode",
                    s.collision_step_rate_cluster,
                )?;
                d.set_item("episodes_with_collision", s.episodes_with_collision)?;
                d.set_item("episodes_with_collision_ci95", s.episodes_with_collision_ci)?;
                d.set_item("structure_collision_steps", s.structure_collision_steps)?;
                d.set_item(
                    "structure_collision_step_rate",
                    s.structure_collision_step_rate,
                )?;
                d.set_item(
                    "structure_collision_step_rate_ci95",
                    s.structure_collision_step_rate_wilson,
                )?;
                d.set_item(
                    "structure_collision_step_rate_ci95_episode",
                    s.structure_collision_step_rate_cluster,
                )?;
                d.set_item(
                    "episodes_with_structure_collision",
                    s.episodes_with_structure_collision,
                )?;
                d.set_item(
                    "episodes_with_structure_collision_ci95",
                    s.episodes_with_structure_collision_ci,
                )?;
                let [p1, p5, p50] = s.min_separation_percentiles;
                let ms = PyDict::new(py);
                ms.set_item("p1", p1)?;
                ms.set_item("p5", p5)?;
                ms.set_item("p50", p50)?;
                d.set_item("min_separation", ms)?;
                let te = PyDict::new(py);
                te.set_item("median", s.tracking_median)?;
                te.set_item("p95", s.tracking_p95)?;
                d.set_item("tracking_error", te)?;
                d.set_item("fallback_steps", s.outcomes.fallback)?;
                d.set_item("solve_time_us", s.solve_time_us.map(|[m, p, x]| (m, p, x)))?;
                out.set_item(&s.name, d)?;
            }
            Ok(out)
        })
    }

    /// Episodes N of the whole campaign.
    #[getter]
    fn runs(&self) -> u64 {
        self.id.runs
    }

    /// The campaign seed.
    #[getter]
    fn seed(&self) -> u64 {
        self.id.seed
    }

    /// The shard, ``"I/K"`` (``"1/1"`` for a whole campaign).
    #[getter]
    fn shard(&self) -> String {
        self.id.shard.to_string()
    }

    /// The controllers, in campaign order.
    #[getter]
    fn controllers(&self) -> Vec<String> {
        self.id.controllers.clone()
    }

    /// The scenario's name.
    #[getter]
    fn scenario(&self) -> String {
        self.id.scenario.clone()
    }

    /// SHA-256 of the scenario file.
    #[getter]
    fn scenario_sha256(&self) -> String {
        self.id.scenario_sha256.clone()
    }

    /// Wall time (s): of the run, or summed over the pooled shards.
    #[getter]
    fn wall_time_s(&self) -> f64 {
        self.campaign.wall_time.as_secs_f64()
    }

    fn __len__(&self) -> usize {
        self.campaign.episodes.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "CampaignResult(scenario={:?}, runs={}, seed={}, shard={:?}, jobs={})",
            self.id.scenario,
            self.id.runs,
            self.id.seed,
            self.id.shard.to_string(),
            self.campaign.episodes.len()
        )
    }

    /// Pickles as its records (every measure exactly).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let r = slf.get();
        let eps: Vec<EpisodeState> = r
            .campaign
            .episodes
            .iter()
            .map(|e| {
                let (m, err) = match &e.metrics {
                    Ok(m) => {
                        let o = &m.outcomes;
                        (
                            Some((
                                m.steps,
                                m.collision_steps,
                                m.structure_collision_steps,
                                m.min_separation,
                                m.tracking_median,
                                m.tracking_p95,
                                [
                                    o.converged,
                                    o.budget,
                                    o.infeasible,
                                    o.failed,
                                    o.fallback,
                                    o.no_estimate,
                                    o.scp_iterations,
                                    o.qp_iterations,
                                ],
                                m.tracking_errors.clone(),
                                m.solve_times_us.clone(),
                            )),
                            None,
                        )
                    }
                    Err(s) => (None, Some(s.clone())),
                };
                (e.episode, e.seed, e.controller, nanos(e.wall_time), m, err)
            })
            .collect();
        let id = &r.id;
        let state = (
            id.scenario_sha256.clone(),
            id.scenario.clone(),
            id.file.clone(),
            id.runs,
            id.seed,
            id.shard.to_string(),
            id.controllers.clone(),
            id.steps_per_episode,
            id.dt,
            id.collision_radius,
            nanos(r.campaign.wall_time),
            eps,
        );
        let f = py.import("thaus._thaus")?.getattr("_campaign_from_state")?;
        (f, (state,)).into_pyobject(py)
    }
}
