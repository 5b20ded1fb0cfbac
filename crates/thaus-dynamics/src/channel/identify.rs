//! Identification of (v_f, t_c) from a sampled, noisy velocity step response by
//! nonlinear least squares (Levenberg–Marquardt), with standard errors.

use nalgebra::{Matrix2, Vector2};

use crate::error::DynamicsError;

use super::plant::FirstOrderPlant;
use super::record::{check_record, mean, nonzero, std_dev};

/// The result of [`identify_first_order`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstOrderFit {
    /// Identified steady velocity v_f.
    pub final_velocity: f64,
    /// Identified time constant t_c (s).
    pub time_constant: f64,
    /// The plant of eq. 3 for the step magnitude K_j given.
    pub plant: FirstOrderPlant,
    /// Standard error of v_f from the residuals (σ̂²·(JᵀJ)⁻¹ at the optimum).
    pub final_velocity_std: f64,
    /// Standard error of t_c (delta method through t_c = 1/λ).
    pub time_constant_std: f64,
    /// Root-mean-square residual: an estimate of the measurement noise level.
    pub rms_residual: f64,
    /// Levenberg–Marquardt iterations used.
    pub iterations: usize,
}

/// Identifies (v_f, t_c) of eq. 3 from a sampled velocity step response.
///
/// `times` are seconds since the step (a command of `k_j` joystick units applied at
/// t = 0, the vehicle at rest before it), `values` the measured velocities. The method
/// is nonlinear least squares on v(t) = v_f·(1 − e^{−λt}), λ = 1/t_c, by
/// Levenberg–Marquardt (Marquardt's diagonal scaling) started from v_f⁰ = the mean of the
/// last fifth of the record and t_c⁰ = the first time the record reaches 63.2 % of v_f⁰.
/// Least squares on the full record is the maximum-likelihood estimate under white
/// Gaussian noise, so it stays unbiased where a log-linear fit of ln(1 − v/v_f) would
/// not. Standard errors come from σ̂²·(JᵀJ)⁻¹.
///
/// # Errors
///
/// `DynamicsError::Input` when `times` and `values` differ in length (naming `values`), there are
/// fewer than 10 samples (`times`), a sample is NaN or infinite (`times[i]`, `values[i]`), the
/// times do not increase (`times[i]`), or `k_j` is zero or not finite.
/// `DynamicsError::Identification` (signal `velocity step response`) when no step is visible (the
/// mean of the last fifth of the record lies within 3 of its standard deviations of 0),
/// Levenberg–Marquardt does not converge in 200 iterations or ends at a non-finite or non-positive
/// 1/t_c, the normal matrix at the optimum is singular, or the fitted v_f and t_c give no valid
/// plant for `k_j`.
pub fn identify_first_order(
    times: &[f64],
    values: &[f64],
    k_j: f64,
) -> Result<FirstOrderFit, DynamicsError> {
    check_record(times, values, 10)?;
    nonzero("k_j", k_j)?;
    let fail = |reason: String| DynamicsError::Identification {
        signal: "velocity step response".into(),
        reason,
    };
    let n = values.len();
    let tail = &values[n - n / 5..];
    let v0 = mean(tail);
    let tail_std = std_dev(tail, v0);
    if !(v0.abs() > 3.0 * tail_std && v0 != 0.0) {
        return Err(fail(format!(
            "no step visible: final level {v0:e} is within 3 standard deviations ({tail_std:e}) of 0"
        )));
    }
    let span = times[n - 1] - times[0];
    let t63 = times
        .iter()
        .zip(values)
        .find(|(_, v)| **v / v0 >= 1.0 - (-1.0f64).exp())
        .map(|(t, _)| *t)
        .unwrap_or(span / 5.0);
    let mut p = Vector2::new(v0, 1.0 / t63.max(span / n as f64).max(1e-9 * span));

    let sse = |p: &Vector2<f64>| -> f64 {
        times
            .iter()
            .zip(values)
            .map(|(t, y)| {
                let r = y - p[0] * (-(-p[1] * t).exp_m1());
                r * r
            })
            .sum()
    };
    let normal = |p: &Vector2<f64>| -> (Matrix2<f64>, Vector2<f64>) {
        let mut h = Matrix2::zeros();
        let mut g = Vector2::zeros();
        for (t, y) in times.iter().zip(values) {
            let e = (-p[1] * t).exp();
            let j = Vector2::new(1.0 - e, p[0] * t * e);
            let r = y - p[0] * (1.0 - e);
            h += j * j.transpose();
            g += j * r;
        }
        (h, g)
    };

    let mut cost = sse(&p);
    let mut mu = 1e-3;
    let mut converged = false;
    let mut iterations = 0;
    const MAX_ITER: usize = 200;
    while iterations < MAX_ITER {
        iterations += 1;
        let (h, g) = normal(&p);
        let mut accepted = false;
        for _ in 0..60 {
            let mut a = h;
            a[(0, 0)] += mu * h[(0, 0)];
            a[(1, 1)] += mu * h[(1, 1)];
            let Some(delta) = a.cholesky().map(|c| c.solve(&g)) else {
                mu *= 10.0;
                continue;
            };
            let trial = p + delta;
            let trial_cost = if trial[1] > 0.0 {
                sse(&trial)
            } else {
                f64::INFINITY
            };
            if trial_cost <= cost {
                let small = delta[0].abs() <= 1e-12 * p[0].abs() && delta[1].abs() <= 1e-12 * p[1];
                p = trial;
                let flat = cost - trial_cost <= 1e-15 * cost;
                cost = trial_cost;
                mu = (mu / 3.0).max(1e-12);
                accepted = true;
                converged = small || flat;
                break;
            }
            mu *= 4.0;
        }
        if !accepted {
            // No step in any direction lowers the cost: p is a minimum to rounding.
            converged = true;
        }
        if converged {
            break;
        }
    }
    if !converged || !p.iter().all(|x| x.is_finite()) || p[1] <= 0.0 {
        return Err(fail(format!(
            "Levenberg–Marquardt did not converge in {MAX_ITER} iterations (v_f = {:e}, 1/t_c = {:e})",
            p[0], p[1]
        )));
    }
    let (h, _) = normal(&p);
    let sigma2 = cost / (n as f64 - 2.0);
    let cov = h
        .try_inverse()
        .ok_or_else(|| fail("singular normal matrix at the optimum".into()))?
        * sigma2;
    let (v_f, lambda) = (p[0], p[1]);
    let t_c = 1.0 / lambda;
    let plant = FirstOrderPlant::from_step(v_f, t_c, k_j).map_err(|e| fail(e.to_string()))?;
    Ok(FirstOrderFit {
        final_velocity: v_f,
        time_constant: t_c,
        plant,
        final_velocity_std: cov[(0, 0)].sqrt(),
        time_constant_std: cov[(1, 1)].sqrt() / (lambda * lambda),
        rms_residual: (cost / n as f64).sqrt(),
        iterations,
    })
}
