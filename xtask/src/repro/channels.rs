//! Paper Sec. III: the decoupled channel models (S1, Figs. 5 and 7, Tables I–II) and PID
//! station keeping (S2, Figs. 8–10, Table III).

use std::fmt::Write as _;

use anyhow::{Context, Result};
use thaus::dynamics::channel::{Channel, SecondOrder};
use thaus::scenario::channels::PlantModel;

use super::Repro;
use crate::plot::{Chart, Series};

const S1: &str = "s1_identification.toml";
const S2: &str = "s2_station_keeping.toml";

pub fn run(r: &mut Repro) -> Result<()> {
    let mut md =
        String::from("## Channel models and PID station keeping (paper Sec. III; S1, S2)\n\n");
    s1(r, &mut md)?;
    s2(r, &mut md)?;
    r.section(md);
    Ok(())
}

fn pct(truth: f64, got: f64) -> f64 {
    100.0 * (got - truth) / truth
}

/// Every `k`-th point, for noisy records drawn as dots.
fn every(times: &[f64], values: &[f64], k: usize, scale: f64) -> Vec<(f64, f64)> {
    times
        .iter()
        .zip(values)
        .step_by(k)
        .map(|(t, v)| (*t, v * scale))
        .collect()
}

fn s1(r: &mut Repro, md: &mut String) -> Result<()> {
    r.progress("S1: identification round trips");
    let path = r.scenario(S1);
    let scenario = thaus::scenario::load(&path)?;
    let id = scenario
        .identification
        .context("S1 has no [identification] section")?;
    let results = id.run()?;

    writeln!(
        md,
        "### S1 — identification round trips\n\n\
         `data/scenarios/{S1}` (seed {}): each channel's known model is simulated, white \
         Gaussian measurement noise is added, and the model is identified again. Velocity: \
         the Table I plant under a {}-unit joystick step, sampled at {} Hz for {} s; (v_f, t_c) \
         by Levenberg–Marquardt least squares (± its standard error). Position: the Table II \
         plant in the proportional loop of Fig. 6 with K_ej = the Table III P gain, sampled at \
         {} Hz for {} s; %OS and T_p measured by a local polynomial fit at the first peak, \
         (ζ, ω_n) by eq. 5, and the plant by eq. 10 with erratum E4.\n",
        id.seed,
        id.surge.k_j,
        id.velocity_sample_rate,
        id.velocity_duration,
        id.position_sample_rate,
        id.position_duration
    )?;
    md.push_str(
        "| channel | noise σ | v_f true | v_f identified | error | t_c true (s) | t_c identified (s) | error | plant true | plant identified |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    for res in &results {
        let ch = res.channel;
        let e = id.velocity_experiment(ch)?;
        let f = &res.velocity.fit;
        let (vf, tc) = (e.plant.final_velocity(e.k_j), e.plant.time_constant());
        writeln!(
            md,
            "| {} | {} {} | {:.4} | {:.4} ± {:.4} | {:+.2} % | {:.4} | {:.4} ± {:.4} | {:+.2} % | {:.6}/(s+{:.3}) | {:.6}/(s+{:.3}) |",
            ch.name(),
            e.noise_std,
            ch.velocity_unit(),
            vf,
            f.final_velocity,
            f.final_velocity_std,
            pct(vf, f.final_velocity),
            tc,
            f.time_constant,
            f.time_constant_std,
            pct(tc, f.time_constant),
            e.plant.gain(),
            e.plant.pole(),
            f.plant.gain(),
            f.plant.pole(),
        )?;

        let unit = ch.velocity_unit();
        let m = &res.velocity.measured;
        let model: Vec<(f64, f64)> = m
            .times
            .iter()
            .map(|&t| (t, f.plant.step_response(e.k_j, t)))
            .collect();
        let truth: Vec<(f64, f64)> = m
            .times
            .iter()
            .zip(&res.velocity.truth.values)
            .map(|(t, v)| (*t, *v))
            .collect();
        let chart = Chart {
            title: format!(
                "Fig. 5 ({}): velocity step response, K_j = {}",
                ch.name(),
                e.k_j
            ),
            x_label: "time since step (s)".into(),
            y_label: format!("{} velocity ({unit})", ch.name()),
            series: vec![
                Series::points(
                    "\"measured\" (known model + noise)",
                    7,
                    every(&m.times, &m.values, 4, 1.0),
                ),
                Series::dashed("known model (Table I)", 0, truth),
                Series::line(
                    &format!(
                        "identified: v_f = {:.4}, t_c = {:.3} s",
                        f.final_velocity, f.time_constant
                    ),
                    1,
                    model,
                ),
            ],
            // Head-room above the data keeps the legend off the record.
            y_range: Some((-0.05 * vf, 1.4 * vf)),
            ..Chart::default()
        };
        r.figure(&format!("fig5_velocity_step_{}", ch.name()), &chart)?;
    }

    md.push_str(
        "\n| channel | K_ej | %OS true | %OS measured | T_p true (s) | T_p measured (s) | ζ true | ζ identified | ω_n true | ω_n identified | plant true | plant identified (eq. 10) | gain error | pole error |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for res in &results {
        let ch = res.channel;
        let e = id.position_experiment(ch)?;
        let p = &res.position;
        writeln!(
            md,
            "| {} | {} | {:.2} | {:.2} | {:.3} | {:.3} | {:.4} | {:.4} | {:.4} | {:.4} | {:.6}/(s+{:.3}) | {:.6}/(s+{:.4}) | {:+.2} % | {:+.2} % |",
            ch.name(),
            e.k_ej,
            p.true_loop.overshoot_percent(),
            p.peak.overshoot_percent,
            p.true_loop.peak_time()?,
            p.peak.time,
            p.true_loop.zeta(),
            p.identified_loop.zeta(),
            p.true_loop.omega_n(),
            p.identified_loop.omega_n(),
            e.plant.gain(),
            e.plant.pole(),
            p.plant.gain(),
            p.plant.pole(),
            pct(e.plant.gain(), p.plant.gain()),
            pct(e.plant.pole(), p.plant.pole()),
        )?;

        // Fig. 7: the measured closed-loop position step against the loop of the
        // identified eq.-10 plant.
        let scale = if ch == Channel::Yaw {
            180.0 / std::f64::consts::PI
        } else {
            1.0
        };
        let unit = if ch == Channel::Yaw { "deg" } else { "m" };
        let model_loop = SecondOrder::closed_loop_of(&p.plant, e.k_ej)?;
        let m = &p.measured;
        let model: Vec<(f64, f64)> = m
            .times
            .iter()
            .map(|&t| (t, e.step * scale * model_loop.step_response(t)))
            .collect();
        let chart = Chart {
            title: format!(
                "Fig. 7 ({}): closed-loop position step, K_ej = {}",
                ch.name(),
                e.k_ej
            ),
            x_label: "time since step (s)".into(),
            y_label: format!("{} position ({unit})", ch.name()),
            series: vec![
                Series::points(
                    "\"measured\" (Table II loop + noise)",
                    7,
                    every(&m.times, &m.values, 10, scale),
                ),
                Series::line(
                    &format!(
                        "eq. 10 plant {:.6}/(s+{:.4}) in the loop",
                        p.plant.gain(),
                        p.plant.pole()
                    ),
                    1,
                    model,
                ),
                Series::points(
                    &format!(
                        "measured peak: %OS {:.1}, T_p {:.2} s",
                        p.peak.overshoot_percent, p.peak.time
                    ),
                    2,
                    vec![(p.peak.time, p.peak.value * scale)],
                ),
            ],
            ..Chart::default()
        };
        r.figure(&format!("fig7_position_step_{}", ch.name()), &chart)?;
    }
    md.push_str(
        "\nPaper (Fig. 5): the first-order model matches the measured velocity step; \
         here the identified model lies on the known one, its parameters within a few \
         standard errors. Paper (Fig. 7): the eq.-10 model follows the response up to the \
         overshoot and settles in about the same time — the real vehicle then diverges \
         through the joystick-force nonlinearity, which a linear simulated \"measurement\" \
         cannot have, so here model and measurement agree throughout.\n\n",
    );
    Ok(())
}

fn s2(r: &mut Repro, md: &mut String) -> Result<()> {
    r.progress("S2: PID station keeping");
    let path = r.scenario(S2);
    let scenario = thaus::scenario::load(&path)?;
    let sk = scenario
        .station_keeping
        .context("S2 has no [station_keeping] section")?;
    writeln!(
        md,
        "### S2 — PID station keeping\n\n\
         `data/scenarios/{S2}`: simultaneous steps (surge and sway 0 → 1 m at 5 s → 0 at 65 s, \
         yaw 0 → 45° at 5 s → 0 at 65 s, {} s in all), one discrete PID per channel at dt = {} s \
         with the Table III gains (per m and per rad), derivative on measurement, `{:?}` \
         anti-windup, |u| ≤ {} joystick units, on each first-order plant integrated to position. \
         Metrics are measured on the simulated responses: overshoot relative to the step, \
         10–90 % rise time, 2 % settling time (\"> 60 s\": still outside the band when the \
         next command arrives).\n",
        sk.duration, sk.dt, sk.anti_windup, sk.surge.u_max
    )?;
    md.push_str(
        "| channel | plant | step | overshoot | rise time (s) | settling time (s) | peak command, whole run (joystick units) | time saturated, whole run |\n\
         |---|---|---|---|---|---|---|---|\n",
    );
    let figs = [
        (Channel::Surge, "fig8"),
        (Channel::Sway, "fig9"),
        (Channel::Yaw, "fig10"),
    ];
    // (channel, model, metrics of the first step), for the comparison below the table.
    let mut first_step = Vec::new();
    for (ch, fig) in figs {
        let schedule = sk.schedule(ch)?;
        let scale = if ch == Channel::Yaw {
            180.0 / std::f64::consts::PI
        } else {
            1.0
        };
        let unit = if ch == Channel::Yaw { "deg" } else { "m" };
        let mut series = Vec::new();
        for (model, color) in PlantModel::ALL.into_iter().zip([0usize, 1]) {
            let run = sk.run(ch, model)?;
            let metrics = run.step_metrics(&schedule)?;
            let peak_u = run.commands.iter().fold(0.0f64, |m, u| m.max(u.abs()));
            let u_max = sk.channel(ch).u_max;
            let saturated = run.commands.iter().filter(|u| u.abs() >= u_max).count() as f64 * sk.dt;
            let pts = schedule.points();
            first_step.push((ch, model, metrics[0]));
            for (k, m) in metrics.iter().enumerate() {
                let (from, to) = (pts[k].1 * scale, pts[k + 1].1 * scale);
                let fmt = |x: Option<f64>| x.map_or("> 60".to_owned(), |v| format!("{v:.2}"));
                writeln!(
                    md,
                    "| {} | {} | {from:.0} → {to:.0} {unit} at {} s | {:.2} % | {} | {} | {:.0} | {:.2} s |",
                    ch.name(),
                    model.name(),
                    pts[k + 1].0,
                    m.overshoot_percent,
                    fmt(m.rise_time),
                    fmt(m.settling_time),
                    peak_u,
                    saturated,
                )?;
            }
            series.push(Series::line(
                model.name(),
                color,
                run.times
                    .iter()
                    .zip(&run.positions)
                    .map(|(t, x)| (*t, x * scale))
                    .collect(),
            ));
            if model == PlantModel::Velocity {
                series.insert(
                    0,
                    Series::dashed(
                        "setpoint",
                        7,
                        run.times
                            .iter()
                            .zip(&run.setpoints)
                            .map(|(t, x)| (*t, x * scale))
                            .collect(),
                    ),
                );
            }
        }
        let chart = Chart {
            title: format!(
                "Fig. {}: step responses in {} (Table III PID)",
                &fig[3..],
                ch.name()
            ),
            x_label: "time (s)".into(),
            y_label: format!("{} position ({unit})", ch.name()),
            series,
            ..Chart::default()
        };
        r.figure(&format!("{fig}_station_keeping_{}", ch.name()), &chart)?;
    }
    let get = |ch: Channel, model: PlantModel| {
        first_step
            .iter()
            .find(|(c, m, _)| *c == ch && *m == model)
            .map(|x| x.2)
    };
    let mut faster = Vec::new();
    for ch in Channel::ALL {
        let (Some(v), Some(p)) = (get(ch, PlantModel::Velocity), get(ch, PlantModel::Position))
        else {
            continue;
        };
        faster.push(format!(
            "{}: rise {:.2} s (velocity model) vs {:.2} s (position model), overshoot {:.2} % vs {:.2} %",
            ch.name(),
            v.rise_time.unwrap_or(f64::NAN),
            p.rise_time.unwrap_or(f64::NAN),
            v.overshoot_percent,
            p.overshoot_percent
        ));
    }
    writeln!(
        md,
        "\nPaper (Figs. 8–10): the position model matches the vehicle; in surge it predicts a \
         higher overshoot than the vehicle had, and it is preferred over the velocity model \
         because its second-order behaviour (overshoot, settling) resembles the vehicle's. \
         There is no vehicle here, only the two models under the same controller, so the \
         comparison is model against model. First steps — {}. All six loops are stable; the \
         responses end in a slow integral tail (a closed-loop pole near −K_i/K_p, almost \
         cancelled by a PID zero), which is why the 2 % settling time of the first surge and \
         sway steps exceeds the 60 s hold.\n",
        faster.join("; ")
    )?;
    Ok(())
}
