//! Measuring sampled responses: %OS and T_p by a local polynomial fit, and the
//! overshoot, rise time and settling time of a step.

use nalgebra::{SMatrix, SVector};
use thaus_core::validate::finite;

use crate::error::DynamicsError;

use super::record::{check_record, nonzero};

/// The first peak of a sampled step response, measured by [`measure_peak`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    /// Peak time T_p since the step (s).
    pub time: f64,
    /// Peak value, in the units of the response.
    pub value: f64,
    /// Percent overshoot 100·(peak − final)/(final − initial).
    pub overshoot_percent: f64,
}

/// Measures %OS and T_p (the inputs of eq. 5) from a sampled, possibly noisy step
/// response that moves from `initial` to `final_value`; `times` are seconds since the
/// step.
///
/// Method: the coarse peak is the maximum of a moving average (half-width n/400 samples,
/// at least 1) of the response normalised to a unit step; a degree-6 polynomial is then
/// fitted by least squares to the samples within ±0.4·T of it (T the coarse peak time),
/// and the peak is that polynomial's maximum (Newton on its derivative); the window is
/// re-centred on the maximum and the fit repeated twice. Near its first peak a
/// second-order response is smooth enough that the polynomial's bias is about 3e-5 of
/// T_p and 1e-6 of the step, far below the noise of a real record, while the fit
/// averages hundreds of samples instead of trusting the single largest (noise-biased)
/// one.
///
/// # Errors
///
/// `DynamicsError::Input` when `times` and `values` differ in length (naming `values`), there are
/// fewer than 7 samples (`times`), a sample is NaN or infinite (`times[i]`, `values[i]`), the times
/// do not increase (`times[i]`), `initial` or `final_value` is not finite, or
/// `final_value - initial` is zero or not finite. `DynamicsError::Measurement` (`peak`) when the
/// response never exceeds its final value (eq. 5 then has no solution), the peak is not after
/// t = 0, fewer than 7 samples lie in the fit window or the peak is too close to an end of the
/// record, the fit is singular or not concave at its peak, or the fitted peak leaves the window or
/// does not exceed the final value.
pub fn measure_peak(
    times: &[f64],
    values: &[f64],
    initial: f64,
    final_value: f64,
) -> Result<Peak, DynamicsError> {
    check_record(times, values, 7)?;
    finite("initial", initial)?;
    finite("final_value", final_value)?;
    let step = final_value - initial;
    nonzero("final_value - initial", step)?;
    let fail = |reason: String| DynamicsError::Measurement {
        quantity: "peak",
        reason,
    };
    let n = values.len();
    let y: Vec<f64> = values.iter().map(|v| (v - initial) / step).collect();
    let half = (n / 400).max(1);
    let mut best = (0usize, f64::NEG_INFINITY);
    let mut sum: f64 = y[..(2 * half + 1).min(n)].iter().sum();
    for k in half..n.saturating_sub(half) {
        if k > half {
            sum += y[k + half] - y[k - half - 1];
        }
        let m = sum / (2 * half + 1) as f64;
        if m > best.1 {
            best = (k, m);
        }
    }
    if best.1 <= 1.0 {
        return Err(fail(format!(
            "the response never exceeds its final value (smoothed maximum {:.4} of the step)",
            best.1
        )));
    }
    let mut centre = times[best.0];
    if centre <= 0.0 {
        return Err(fail(format!(
            "the peak at {centre} s is not after the step at t = 0"
        )));
    }
    let width = PEAK_WINDOW * centre;
    let mut peak = (centre, best.1);
    for _ in 0..3 {
        let idx: Vec<usize> = (0..n)
            .filter(|&i| (times[i] - centre).abs() <= width)
            .collect();
        if idx.len() < 7 {
            return Err(fail(format!(
                "only {} samples within ±{width:.3} s of the peak at {centre:.3} s",
                idx.len()
            )));
        }
        let (first, last) = (times[idx[0]] - centre, times[idx[idx.len() - 1]] - centre);
        if first > -0.9 * width || last < 0.9 * width {
            return Err(fail(format!(
                "the peak at {centre:.3} s is too close to an end of the record"
            )));
        }
        let mut ata = SMatrix::<f64, PEAK_FIT_TERMS, PEAK_FIT_TERMS>::zeros();
        let mut atb = SVector::<f64, PEAK_FIT_TERMS>::zeros();
        for &i in &idx {
            let s = (times[i] - centre) / width;
            let mut row = SVector::<f64, PEAK_FIT_TERMS>::zeros();
            let mut x = 1.0;
            for r in row.iter_mut() {
                *r = x;
                x *= s;
            }
            ata += row * row.transpose();
            atb += row * y[i];
        }
        let c = ata
            .cholesky()
            .ok_or_else(|| fail("singular fit near the peak".into()))?
            .solve(&atb);
        // Horner evaluation of the polynomial and its first two derivatives.
        let p = |s: f64| c.iter().rev().fold(0.0, |acc, ci| acc * s + ci);
        let dp = |s: f64| {
            (1..PEAK_FIT_TERMS)
                .rev()
                .fold(0.0, |acc, k| acc * s + k as f64 * c[k])
        };
        let ddp = |s: f64| {
            (2..PEAK_FIT_TERMS)
                .rev()
                .fold(0.0, |acc, k| acc * s + (k * (k - 1)) as f64 * c[k])
        };
        let mut s = 0.0;
        for _ in 0..50 {
            let curv = ddp(s);
            if curv >= 0.0 {
                return Err(fail(
                    "the fitted response is not concave at its peak".into(),
                ));
            }
            let ds = -dp(s) / curv;
            s = (s + ds).clamp(-1.0, 1.0);
            if ds.abs() < 1e-13 {
                break;
            }
        }
        if s.abs() >= 1.0 {
            return Err(fail("the fitted peak lies outside the fit window".into()));
        }
        peak = (centre + s * width, p(s));
        centre = peak.0;
    }
    let (time, yp) = peak;
    if yp <= 1.0 {
        return Err(fail(format!(
            "the fitted peak {yp:.4} does not exceed the final value"
        )));
    }
    Ok(Peak {
        time,
        value: initial + yp * step,
        overshoot_percent: 100.0 * (yp - 1.0),
    })
}

/// Number of coefficients of the polynomial that [`measure_peak`] fits near the peak.
const PEAK_FIT_TERMS: usize = 7;
/// Half-width of the fit window of [`measure_peak`], as a fraction of the peak time.
const PEAK_WINDOW: f64 = 0.4;

/// Overshoot, rise and settling time of one step of a sampled response.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepMetrics {
    /// Percent overshoot beyond the final value, relative to the step size (≥ 0).
    pub overshoot_percent: f64,
    /// Time of the extreme sample since the step (s).
    pub peak_time: f64,
    /// 10–90 % rise time (s), linearly interpolated between samples; `None` if the
    /// response never reaches 90 % within the record.
    pub rise_time: Option<f64>,
    /// 2 % settling time since the step (s): after it the response stays within ±2 % of
    /// the step size about the final value until the end of the record; `None` if the last
    /// sample is outside that band.
    pub settling_time: Option<f64>,
}

/// Band of the settling time: ±2 % of the step size.
pub const SETTLING_BAND: f64 = 0.02;

impl StepMetrics {
    /// Measures the step from `initial` to `final_value` applied at `times[0]`, over the
    /// samples given (pass the segment up to the next command change).
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` when `times` and `values` differ in length (naming `values`), there
    /// are fewer than 2 samples (`times`), a sample is NaN or infinite (`times[i]`, `values[i]`),
    /// the times do not increase (`times[i]`), `initial` or `final_value` is not finite, or
    /// `final_value - initial` is zero or not finite.
    pub fn measure(
        times: &[f64],
        values: &[f64],
        initial: f64,
        final_value: f64,
    ) -> Result<Self, DynamicsError> {
        check_record(times, values, 2)?;
        finite("initial", initial)?;
        finite("final_value", final_value)?;
        let step = final_value - initial;
        nonzero("final_value - initial", step)?;
        let t0 = times[0];
        let y: Vec<f64> = values.iter().map(|v| (v - initial) / step).collect();
        let (imax, ymax) =
            y.iter()
                .copied()
                .enumerate()
                .fold(
                    (0, f64::NEG_INFINITY),
                    |b, (i, v)| if v > b.1 { (i, v) } else { b },
                );
        let crossing = |level: f64| -> Option<f64> {
            if y[0] >= level {
                return Some(times[0]);
            }
            y.windows(2)
                .zip(times.windows(2))
                .find(|(w, _)| w[1] >= level)
                .map(|(w, t)| t[0] + (t[1] - t[0]) * (level - w[0]) / (w[1] - w[0]))
        };
        let rise_time = match (crossing(0.1), crossing(0.9)) {
            (Some(a), Some(b)) => Some(b - a),
            _ => None,
        };
        let outside = |v: f64| (v - 1.0).abs() > SETTLING_BAND;
        let settling_time = match y.iter().rposition(|&v| outside(v)) {
            None => Some(0.0),
            Some(last) if last + 1 == y.len() => None,
            Some(last) => {
                // Interpolate where the response enters the band for the last time.
                let (a, b) = (y[last], y[last + 1]);
                let edge = if a > 1.0 {
                    1.0 + SETTLING_BAND
                } else {
                    1.0 - SETTLING_BAND
                };
                let frac = if (b - a).abs() > 0.0 {
                    ((edge - a) / (b - a)).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                Some(times[last] + frac * (times[last + 1] - times[last]) - t0)
            }
        };
        Ok(Self {
            overshoot_percent: 100.0 * (ymax - 1.0).max(0.0),
            peak_time: times[imax] - t0,
            rise_time,
            settling_time,
        })
    }
}
