//! `thaus plan SCENARIO.toml [--mode ol|pcl] [--kappa table|small-object] [--horizon M]`:
//! one horizon solve of the scenario's `[planning]` problem, as JSON.
//!
//! The output format is stable; every array is in stage order:
//!
//! | key | content |
//! |---|---|
//! | `mode`, `kappa`, `dt`, `horizon` | the problem solved |
//! | `status` | `converged`, `budget_exceeded` (stopped before converging, with a feasible plan) or `infeasible` |
//! | `stop_reason` | `null`, or for `budget_exceeded` why the SCP stopped: `iteration_budget`, `time_budget`, `stalled`, or `not_stationary` (it stopped making progress at a feasible plan whose `nlp_kkt` is above the tolerance) |
//! | `fallback` | `null`, or for `infeasible` the fallback returned: `previous_tail`, `stop_and_keep_clear` or `last_iterate` |
//! | `initial_guess` | where the SCP started: `zero`, or with `[planning.solver] multi_start = true` the cold start whose plan was kept (`zero`, `goal_seeking` or `stop_and_keep_clear`) |
//! | `iterations`, `qp_iterations`, `solve_time_us`, `kkt_residual`, `penalty` | SCP iterations, interior-point iterations over all subproblems, wall time, KKT residual of the last convex subproblem, the final ℓ₁ penalty ρ |
//! | `nlp_kkt` | the first-order certificate of the planning problem itself (exact gradients with the covariance sensitivities, least-squares multipliers): the largest of the three measures of `nlp_kkt_parts` |
//! | `nlp_kkt_parts` | `stationarity` (‖∇J − Σλ∇c‖∞ / max(1, ‖∇J‖∞)), `feasibility` (largest chance-constraint violation), `complementarity` (max λ\|c\| / max(1, \|J\|)), `violation_stationarity` (for `infeasible`: how far the feasibility phase's end point is from a stationary point of the violation, 0 = none reduces it; `null` otherwise), `active` (constraints and input limits in the estimate), `binding` (those with λ > 0) |
//! | `cost`, `max_violation` | exact expected cost; largest constraint violation (0 when feasible) |
//! | `controls` | m rows of [X, Y, N] |
//! | `means` | m+1 rows of [x, y, psi, u, v, r] |
//! | `covariances` | m+1 rows of 36 numbers, row-major |
//! | `diver_means` | per diver, m+1 rows of [x, y, vx, vy] |
//! | `goals` | m+1 rows of [x, y] |
//! | `kappa_values` | per diver, m rows (stages 1..m) of κ |
//! | `collision_probability` | per diver, m rows of the exact P(collision) at the planned beliefs |
//! | `obstacles` | per structure of `[[planning.obstacles]]`, in the file's order (`[]` without): `kind` (`circle` or `polygon`), `margin` (m rows: a circle's √(rᵀS⁻¹r) − √κ in Mahalanobis units, a polygon's n_kᵀp̂ − c_k − R − z_β√(n_kᵀSn_k) in metres; ≥ 0 is safe); a circle's `kappa_values` and `collision_probability` (the exact P(the robot's disc touches it) on the chance covariance S, ≤ delta when safe), a polygon's `face` (the index of the face k held at each stage, in the polygon's counter-clockwise order) |

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use serde_json::{Value, json};
use thaus::rhc::{KappaSource, Plan, Planner, Propagation};

/// Arguments of `thaus plan`.
#[derive(Debug, Args)]
pub struct PlanArgs {
    /// The scenario file, with a `[planning]` section.
    pub file: PathBuf,
    /// Belief propagation: open loop or partially closed loop (default: the file's).
    #[arg(long, value_enum)]
    pub mode: Option<ModeArg>,
    /// κ source (default: the file's).
    #[arg(long, value_enum)]
    pub kappa: Option<KappaArg>,
    /// Horizon m (default: the file's).
    #[arg(long)]
    pub horizon: Option<usize>,
}

/// `--mode`.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum ModeArg {
    /// OLRHC.
    Ol,
    /// PCLRHC.
    Pcl,
}

/// `--kappa`.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum KappaArg {
    /// The exact table.
    Table,
    /// The small-object formula.
    SmallObject,
}

pub fn plan(args: &PlanArgs) -> Result<()> {
    let scenario = thaus::scenario::load(&args.file)?;
    let Some(spec) = &scenario.planning else {
        bail!("{}: no [planning] section", args.file.display());
    };
    // The site's structures ([[world.obstacles]]) unless [planning] has its own.
    let mut problem = spec.problem_at_site(
        "planning",
        &scenario.hulls()?.model,
        &scenario.site_obstacles()?,
    )?;
    // The planner's model drifts with the file's [current] (still water without).
    problem.model = problem.model.with_current(scenario.current_velocity())?;
    if let Some(m) = args.mode {
        problem.mode = match m {
            ModeArg::Ol => Propagation::OpenLoop,
            ModeArg::Pcl => Propagation::PartiallyClosedLoop,
        };
    }
    if let Some(k) = args.kappa {
        problem.collision.kappa = match k {
            KappaArg::Table => KappaSource::Table,
            KappaArg::SmallObject => KappaSource::SmallObject,
        };
    }
    if let Some(m) = args.horizon {
        if m == 0 || m > thaus::rhc::MAX_HORIZON {
            bail!(
                "--horizon {m}: must be an integer in [1, {}]",
                thaus::rhc::MAX_HORIZON
            );
        }
        problem.horizon = m;
    }
    let (robot, divers) = spec.beliefs("planning")?;
    let settings = spec.settings("planning")?;
    let file = || args.file.display().to_string();
    let mut planner = Planner::new(problem, settings).with_context(file)?;
    planner.step(&robot, &divers).with_context(file)?;
    let out = plan_json(&planner, planner.plan()).with_context(|| {
        format!(
            "{}: the [planning] beliefs give a plan that cannot be evaluated",
            file()
        )
    })?;
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}

/// Every number of `xs`, checked finite: `name[k]` names the first that is not.
fn all_finite<'a>(name: &str, xs: impl IntoIterator<Item = &'a f64>) -> Result<()> {
    for (k, x) in xs.into_iter().enumerate() {
        if !x.is_finite() {
            bail!("{name}[{k}] = {}: not a finite number", crate::compact(*x));
        }
    }
    Ok(())
}

/// The JSON of one plan (the format of the module docs). Every number is checked finite
/// first: JSON has no NaN or ∞, and a `null` in their place would read as a result.
pub fn plan_json(planner: &Planner, plan: &Plan) -> Result<Value> {
    let p = planner.problem();
    let nd = p.divers.len();
    let m = p.horizon;
    let r = p.combined_radius();
    let rows = |v: &[f64]| Value::from(v.to_vec());
    let t = &plan.trajectory;
    let mut probability = vec![Vec::with_capacity(m); nd];
    let mut kappa = vec![Vec::with_capacity(m); nd];
    for i in 1..=m {
        for d in 0..nd {
            probability[d].push(t.collision_probability(i, d, r));
            kappa[d].push(t.kappa(i, d));
        }
    }
    let obstacles = obstacles_json(t)?;
    let info = &plan.info;
    let scalars = [
        ("cost", t.cost()),
        ("max_violation", t.max_violation()),
        ("kkt_residual", info.kkt_residual),
        ("nlp_kkt", info.nlp_kkt.residual),
        ("penalty", info.penalty),
    ];
    for (k, x) in scalars {
        if !x.is_finite() {
            bail!("{k} = {}: not a finite number", crate::compact(x));
        }
    }
    all_finite("controls", t.controls().iter().flat_map(|c| c.iter()))?;
    all_finite("means", t.means().iter().flat_map(|x| x.iter()))?;
    all_finite("covariances", t.covariances().iter().flat_map(|c| c.iter()))?;
    all_finite("goals", t.goals().iter().flat_map(|g| g.iter()))?;
    for d in 0..nd {
        let means = t.diver_means(d).iter().flat_map(|x| x.iter());
        all_finite(&format!("diver_means[{d}]"), means)?;
        all_finite(&format!("kappa_values[{d}]"), &kappa[d])?;
        all_finite(&format!("collision_probability[{d}]"), &probability[d])?;
    }
    Ok(json!({
        "mode": match p.mode { Propagation::OpenLoop => "ol", Propagation::PartiallyClosedLoop => "pcl" },
        "kappa": match p.collision.kappa { KappaSource::Table => "table", KappaSource::SmallObject => "small-object" },
        "dt": p.model.dt(),
        "horizon": m,
        "status": plan.status.name(),
        "stop_reason": plan.status.stop_reason().map(|r| r.name()),
        "fallback": plan.status.fallback().map(|f| f.name()),
        "initial_guess": plan.info.initial_guess.name(),
        "iterations": plan.info.scp_iterations,
        "qp_iterations": plan.info.qp_iterations,
        "solve_time_us": plan.info.solve_time.as_secs_f64() * 1e6,
        "kkt_residual": plan.info.kkt_residual,
        "nlp_kkt": plan.info.nlp_kkt.residual,
        "nlp_kkt_parts": {
            "stationarity": plan.info.nlp_kkt.stationarity,
            "feasibility": plan.info.nlp_kkt.feasibility,
            "complementarity": plan.info.nlp_kkt.complementarity,
            // The evidence of an `infeasible` status (null otherwise).
            "violation_stationarity": Some(plan.info.nlp_kkt.violation_stationarity).filter(|v| v.is_finite()),
            "active": plan.info.nlp_kkt.active,
            "binding": plan.info.nlp_kkt.binding,
        },
        "penalty": plan.info.penalty,
        "cost": t.cost(),
        "max_violation": t.max_violation(),
        "controls": t.controls().iter().map(|c| rows(c.as_slice())).collect::<Vec<_>>(),
        "means": t.means().iter().map(|x| rows(x.as_slice())).collect::<Vec<_>>(),
        "covariances": t.covariances().iter().map(|c| {
            // nalgebra stores column-major; the format is row-major.
            rows(c.transpose().as_slice())
        }).collect::<Vec<_>>(),
        "diver_means": (0..nd).map(|d| t.diver_means(d).iter().map(|x| rows(x.as_slice())).collect::<Vec<_>>()).collect::<Vec<_>>(),
        "goals": t.goals().iter().map(|g| rows(g.as_slice())).collect::<Vec<_>>(),
        "kappa_values": kappa,
        "collision_probability": probability,
        "obstacles": obstacles,
    }))
}

/// The `obstacles` entries of the JSON: each structure's margins, κ and probabilities
/// (circles) or faces (polygons), stages 1..m, checked finite.
fn obstacles_json(t: &thaus::rhc::Trajectory) -> Result<Vec<Value>> {
    use thaus::core::obstacle::Obstacle;
    let m = t.horizon();
    let mut out = Vec::with_capacity(t.obstacle_count());
    for (o, obstacle) in t.obstacles().iter().enumerate() {
        let margin: Vec<f64> = (1..=m).map(|i| t.obstacle_margin(i, o)).collect();
        all_finite(&format!("obstacles[{o}].margin"), &margin)?;
        out.push(match obstacle {
            Obstacle::Circle { .. } => {
                let kappa: Vec<f64> = (1..=m).map(|i| t.obstacle_kappa(i, o)).collect();
                let probability: Vec<f64> = (1..=m)
                    .map(|i| t.obstacle_collision_probability(i, o).unwrap_or(f64::NAN))
                    .collect();
                all_finite(&format!("obstacles[{o}].kappa_values"), &kappa)?;
                all_finite(
                    &format!("obstacles[{o}].collision_probability"),
                    &probability,
                )?;
                json!({
                    "kind": "circle",
                    "margin": margin,
                    "kappa_values": kappa,
                    "collision_probability": probability,
                })
            }
            Obstacle::Polygon { .. } => {
                let face: Vec<usize> = (1..=m)
                    .map(|i| t.obstacle_face(i, o).unwrap_or_default())
                    .collect();
                json!({ "kind": "polygon", "margin": margin, "face": face })
            }
        });
    }
    Ok(out)
}
