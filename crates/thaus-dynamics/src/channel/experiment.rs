//! The S1 round trips: simulate a known model, add seeded measurement noise, identify,
//! recover.

use rand::Rng;
use rand_distr::StandardNormal;
use thaus_core::validate::{non_negative, positive};

use crate::error::DynamicsError;

use super::identify::{FirstOrderFit, identify_first_order};
use super::measure::{Peak, measure_peak};
use super::plant::FirstOrderPlant;
use super::record::{nonzero, sample_count};
use super::second_order::SecondOrder;

/// A sampled signal.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Sampled {
    /// Sample times (s).
    pub times: Vec<f64>,
    /// Values.
    pub values: Vec<f64>,
}

/// The S1 velocity experiment: a command step of K_j on a known plant, sampled at a
/// fixed rate with additive white Gaussian measurement noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityExperiment {
    /// The known ("true") plant.
    pub plant: FirstOrderPlant,
    /// Step magnitude K_j (joystick units, ≠ 0).
    pub k_j: f64,
    /// Sample rate (Hz, > 0).
    pub sample_rate: f64,
    /// Record length after the step (s, > 0).
    pub duration: f64,
    /// Standard deviation of the measurement noise (velocity units, ≥ 0).
    pub noise_std: f64,
}

/// The outcome of a [`VelocityExperiment`].
#[derive(Debug, Clone, PartialEq)]
pub struct VelocityRoundTrip {
    /// The noise-free response at the sample times.
    pub truth: Sampled,
    /// The noisy measurement the fit saw.
    pub measured: Sampled,
    /// The identified model.
    pub fit: FirstOrderFit,
}

impl VelocityExperiment {
    /// Checks every field.
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` naming the first bad field: `k_j` zero or not finite, `sample_rate`
    /// or `duration` not finite or ≤ 0, `noise_std` not finite or negative, or `duration`
    /// (`InputError::Invalid`) when the record would have fewer than 10 or more than `MAX_SAMPLES`
    /// samples.
    pub fn validate(&self) -> Result<(), DynamicsError> {
        nonzero("k_j", self.k_j)?;
        positive("sample_rate", self.sample_rate)?;
        positive("duration", self.duration)?;
        non_negative("noise_std", self.noise_std)?;
        sample_count(self.sample_rate, self.duration)?;
        Ok(())
    }

    /// Simulates, adds noise from `rng`, and identifies (v_f, t_c).
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` for a field that `VelocityExperiment::validate` rejects;
    /// `DynamicsError::Identification` when the fit fails, e.g. no step is visible above the noise
    /// or Levenberg–Marquardt does not converge (see `identify_first_order`).
    pub fn run(&self, rng: &mut impl Rng) -> Result<VelocityRoundTrip, DynamicsError> {
        self.validate()?;
        let dt = 1.0 / self.sample_rate;
        let n = sample_count(self.sample_rate, self.duration)?;
        let values = self.plant.simulate_step(self.k_j, dt, n)?;
        let truth = Sampled {
            times: (0..n).map(|k| k as f64 * dt).collect(),
            values,
        };
        let measured = add_noise(&truth, self.noise_std, rng);
        let fit = identify_first_order(&measured.times, &measured.values, self.k_j)?;
        Ok(VelocityRoundTrip {
            truth,
            measured,
            fit,
        })
    }
}

/// The S1 position experiment: the proportional position loop f = K_ej·(r − x) of Fig. 6
/// on a known plant, a step of the reference r, sampled with additive white Gaussian
/// measurement noise; then %OS and T_p are measured ([`measure_peak`]), (ζ, ω_n) follow
/// from eq. 5 and the plant from eq. 10 (E4).
///
/// The loop is continuous and linear, as eqs. 6–10 assume: no saturation, and the response
/// is simulated exactly ([`SecondOrder::simulate_step`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionExperiment {
    /// The known ("true") plant.
    pub plant: FirstOrderPlant,
    /// Position-error gain K_ej (joystick units per m, or per rad; > 0).
    pub k_ej: f64,
    /// Reference step (m, or rad; ≠ 0).
    pub step: f64,
    /// Sample rate (Hz, > 0).
    pub sample_rate: f64,
    /// Record length after the step (s, > 0).
    pub duration: f64,
    /// Standard deviation of the measurement noise (position units, ≥ 0).
    pub noise_std: f64,
}

/// The outcome of a [`PositionExperiment`].
#[derive(Debug, Clone, PartialEq)]
pub struct PositionRoundTrip {
    /// The closed loop of the known plant.
    pub true_loop: SecondOrder,
    /// The noise-free response at the sample times.
    pub truth: Sampled,
    /// The noisy measurement.
    pub measured: Sampled,
    /// %OS and T_p as measured.
    pub peak: Peak,
    /// (ζ, ω_n) from the measured %OS and T_p (eq. 5).
    pub identified_loop: SecondOrder,
    /// The plant from eq. 10 (E4).
    pub plant: FirstOrderPlant,
}

impl PositionExperiment {
    /// Checks every field.
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` naming the first bad field: `k_ej` not finite or ≤ 0, `step` zero or
    /// not finite, `sample_rate` or `duration` not finite or ≤ 0, `noise_std` not finite or
    /// negative, or `duration` (`InputError::Invalid`) when the record would have fewer than 10 or
    /// more than `MAX_SAMPLES` samples.
    pub fn validate(&self) -> Result<(), DynamicsError> {
        positive("k_ej", self.k_ej)?;
        nonzero("step", self.step)?;
        positive("sample_rate", self.sample_rate)?;
        positive("duration", self.duration)?;
        non_negative("noise_std", self.noise_std)?;
        sample_count(self.sample_rate, self.duration)?;
        Ok(())
    }

    /// Simulates, adds noise from `rng`, measures %OS and T_p, and recovers the plant.
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` for a field that `PositionExperiment::validate` rejects;
    /// `DynamicsError::Measurement` when %OS and T_p cannot be measured from the noisy record, e.g.
    /// no overshoot or a peak too close to an end of the record (see `measure_peak`);
    /// `DynamicsError::Input` naming `percent_overshoot` when the measured overshoot is 100 % or
    /// more, or naming `gain`, `zeta` or `omega_n` when a loop or plant of eqs. 5–10 overflows.
    pub fn run(&self, rng: &mut impl Rng) -> Result<PositionRoundTrip, DynamicsError> {
        self.validate()?;
        let true_loop = SecondOrder::closed_loop_of(&self.plant, self.k_ej)?;
        let dt = 1.0 / self.sample_rate;
        let n = sample_count(self.sample_rate, self.duration)?;
        let values = true_loop
            .simulate_step(dt, n)?
            .into_iter()
            .map(|y| y * self.step)
            .collect();
        let truth = Sampled {
            times: (0..n).map(|k| k as f64 * dt).collect(),
            values,
        };
        let measured = add_noise(&truth, self.noise_std, rng);
        // A type-1 loop (the plant is integrated) has no steady-state error: the final
        // value is the reference itself.
        let peak = measure_peak(&measured.times, &measured.values, 0.0, self.step)?;
        let identified_loop = SecondOrder::from_overshoot(peak.overshoot_percent, peak.time)?;
        let plant = identified_loop.plant(self.k_ej)?;
        Ok(PositionRoundTrip {
            true_loop,
            truth,
            measured,
            peak,
            identified_loop,
            plant,
        })
    }
}

/// `signal` plus independent 𝒩(0, σ²) noise on every sample, drawn from `rng`.
pub fn add_noise(signal: &Sampled, std: f64, rng: &mut impl Rng) -> Sampled {
    Sampled {
        times: signal.times.clone(),
        values: signal
            .values
            .iter()
            .map(|v| v + std * rng.sample::<f64, _>(StandardNormal))
            .collect(),
    }
}
