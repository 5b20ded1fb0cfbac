//! Sampled records: the bound on their length, the checks of their samples and their
//! statistics.

use thaus_core::InputError;
use thaus_core::validate::{finite, out_of_range};

use crate::error::DynamicsError;

/// Largest record the experiments build (samples), so that a typo in a data file cannot
/// exhaust memory.
pub const MAX_SAMPLES: usize = 10_000_000;

pub(super) fn sample_count(rate: f64, duration: f64) -> Result<usize, DynamicsError> {
    let n = (rate * duration).floor() + 1.0;
    if !(n >= 10.0 && n <= MAX_SAMPLES as f64) {
        return Err(InputError::Invalid {
            field: "duration".into(),
            value: duration.to_string(),
            reason: format!(
                "with sample_rate {rate} Hz gives {n} samples; need 10 to {MAX_SAMPLES}"
            ),
        }
        .into());
    }
    Ok(n as usize)
}

pub(super) fn nonzero(field: &str, value: f64) -> Result<f64, InputError> {
    finite(field, value)?;
    if value == 0.0 {
        return Err(out_of_range(field, value, "!= 0"));
    }
    Ok(value)
}

pub(super) fn check_record(times: &[f64], values: &[f64], min: usize) -> Result<(), InputError> {
    if times.len() != values.len() {
        return Err(InputError::Invalid {
            field: "values".into(),
            value: format!("{} samples", values.len()),
            reason: format!("must have as many samples as times ({})", times.len()),
        });
    }
    if times.len() < min {
        return Err(InputError::Invalid {
            field: "times".into(),
            value: format!("{} samples", times.len()),
            reason: format!("need at least {min}"),
        });
    }
    for (i, (t, v)) in times.iter().zip(values).enumerate() {
        finite(&format!("times[{i}]"), *t)?;
        finite(&format!("values[{i}]"), *v)?;
        if i > 0 && *t <= times[i - 1] {
            return Err(out_of_range(
                &format!("times[{i}]"),
                *t,
                &format!("> times[{}]", i - 1),
            ));
        }
    }
    Ok(())
}

pub(super) fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

pub(super) fn std_dev(x: &[f64], m: f64) -> f64 {
    if x.len() < 2 {
        return 0.0;
    }
    (x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (x.len() - 1) as f64).sqrt()
}
