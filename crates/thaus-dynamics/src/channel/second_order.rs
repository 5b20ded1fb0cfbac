//! The second-order relations of eqs. 4–10 (erratum E3 and E4): (ζ, ω_n) from %OS and
//! T_p, and the conversions between the closed loop, the open loop and the plant.

use std::f64::consts::PI;

use nalgebra::{Matrix3, Vector2};
use thaus_core::validate::{finite, out_of_range, positive};

use crate::error::DynamicsError;

use super::plant::FirstOrderPlant;

/// The standard second-order closed loop G_e(s) = ω_n²/(s² + 2ζω_n·s + ω_n²) (eq. 4 with
/// erratum E3), unit DC gain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SecondOrder {
    zeta: f64,
    omega_n: f64,
}

impl SecondOrder {
    /// ζ > 0 and ω_n > 0 (rad/s), both finite.
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` naming `zeta` or `omega_n` when it is not finite or ≤ 0.
    pub fn new(zeta: f64, omega_n: f64) -> Result<Self, DynamicsError> {
        positive("zeta", zeta)?;
        positive("omega_n", omega_n)?;
        Ok(Self { zeta, omega_n })
    }

    /// Eq. 5: ζ = −ln(OS)/√(π² + ln² OS), ω_n = π/(T_p·√(1 − ζ²)), with OS the fractional
    /// overshoot `percent_overshoot`/100 ∈ (0, 1) and T_p > 0 the peak time (s).
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` naming `percent_overshoot` when it is not finite or not in (0, 100),
    /// `peak_time` when it is not finite or ≤ 0, or `zeta` or `omega_n` when the result rounds to 0
    /// or overflows (an overshoot within rounding of 100 %, a tiny T_p).
    pub fn from_overshoot(percent_overshoot: f64, peak_time: f64) -> Result<Self, DynamicsError> {
        finite("percent_overshoot", percent_overshoot)?;
        if !(percent_overshoot > 0.0 && percent_overshoot < 100.0) {
            return Err(out_of_range("percent_overshoot", percent_overshoot, "in (0, 100)").into());
        }
        positive("peak_time", peak_time)?;
        let l = (percent_overshoot / 100.0).ln();
        let zeta = -l / (PI * PI + l * l).sqrt();
        let omega_n = PI / (peak_time * (1.0 - zeta * zeta).sqrt());
        Self::new(zeta, omega_n)
    }

    /// Eqs. 6 and 8: the closed loop of `plant` under the proportional position loop
    /// f = K_ej·(r − x) (Fig. 6): ω_n² = K_ej·b, 2ζω_n = a.
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` naming `k_ej` when it is not finite or ≤ 0, or `gain`, `zeta` or
    /// `omega_n` when K_ej·b or the loop derived from it overflows or underflows.
    pub fn closed_loop_of(plant: &FirstOrderPlant, k_ej: f64) -> Result<Self, DynamicsError> {
        OpenLoop::from_plant(plant, k_ej)?.closed_loop()
    }

    /// Damping ratio ζ.
    pub fn zeta(&self) -> f64 {
        self.zeta
    }

    /// Natural frequency ω_n (rad/s).
    pub fn omega_n(&self) -> f64 {
        self.omega_n
    }

    /// Percent overshoot 100·e^{−ζπ/√(1−ζ²)} of the unit step (0 when ζ ≥ 1): the inverse
    /// of eq. 5.
    pub fn overshoot_percent(&self) -> f64 {
        if self.zeta >= 1.0 {
            return 0.0;
        }
        100.0 * (-self.zeta * PI / (1.0 - self.zeta * self.zeta).sqrt()).exp()
    }

    /// Peak time T_p = π/(ω_n·√(1−ζ²)); an error when ζ ≥ 1 (no peak).
    ///
    /// # Errors
    ///
    /// `DynamicsError::Measurement` (`peak time`) when ζ ≥ 1: the step response has no peak.
    pub fn peak_time(&self) -> Result<f64, DynamicsError> {
        if self.zeta >= 1.0 {
            return Err(DynamicsError::Measurement {
                quantity: "peak time",
                reason: format!("zeta = {} >= 1: the step response has no peak", self.zeta),
            });
        }
        Ok(PI / (self.omega_n * (1.0 - self.zeta * self.zeta).sqrt()))
    }

    /// Eq. 7: the open loop G = G_e/(1 − G_e) = ω_n²/(s·(s + 2ζω_n)).
    pub fn open_loop(&self) -> OpenLoop {
        OpenLoop {
            gain: self.omega_n * self.omega_n,
            pole: 2.0 * self.zeta * self.omega_n,
        }
    }

    /// Eq. 10 with erratum E4: the plant P(s) = (ω_n²/K_ej)/(s + 2ζω_n) whose
    /// proportional position loop with gain K_ej is this closed loop.
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` naming `k_ej` when it is not finite or ≤ 0, or `gain` when ω_n²/K_ej
    /// overflows or underflows to 0.
    pub fn plant(&self, k_ej: f64) -> Result<FirstOrderPlant, DynamicsError> {
        self.open_loop().plant(k_ej)
    }

    /// Closed-form unit step response from rest (t < 0 gives 0), for every ζ > 0.
    pub fn step_response(&self, t: f64) -> f64 {
        if t <= 0.0 {
            return 0.0;
        }
        let (z, w) = (self.zeta, self.omega_n);
        if (z - 1.0).abs() < 1e-9 {
            return 1.0 - (-w * t).exp() * (1.0 + w * t);
        }
        if z < 1.0 {
            let r = (1.0 - z * z).sqrt();
            let wd = w * r;
            1.0 - (-z * w * t).exp() * ((wd * t).cos() + z / r * (wd * t).sin())
        } else {
            let r = (z * z - 1.0).sqrt();
            let (s1, s2) = (-w * (z - r), -w * (z + r));
            1.0 + (s2 * (s1 * t).exp() - s1 * (s2 * t).exp()) / (s1 - s2)
        }
    }

    /// Simulated unit step response: `n` samples y(k·dt), k = 0..n, from rest, by the
    /// exact ZOH map of the state (y, ẏ) (matrix exponential of the augmented system), so
    /// it matches [`step_response`](Self::step_response) to rounding.
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` naming `dt` when it is not finite or ≤ 0.
    pub fn simulate_step(&self, dt: f64, n: usize) -> Result<Vec<f64>, DynamicsError> {
        positive("dt", dt)?;
        let (z, w) = (self.zeta, self.omega_n);
        // exp([[A, B], [0, 0]]·dt) = [[Φ, Γ], [0, 1]] for ẋ = A x + B r with r held.
        #[rustfmt::skip]
        let aug = Matrix3::new(
            0.0, 1.0, 0.0,
            -w * w, -2.0 * z * w, w * w,
            0.0, 0.0, 0.0,
        ) * dt;
        let e = aug.exp();
        let phi = e.fixed_view::<2, 2>(0, 0).into_owned();
        let gamma = e.fixed_view::<2, 1>(0, 2).into_owned();
        let mut x = Vector2::zeros();
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            out.push(x[0]);
            x = phi * x + gamma;
        }
        Ok(out)
    }
}

/// The open loop G(s) = gain/(s·(s + pole)) of Fig. 6, eqs. 7–8.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OpenLoop {
    /// Numerator: ω_n², or K_ej·b.
    pub gain: f64,
    /// Pole: 2ζω_n, or the plant pole a.
    pub pole: f64,
}

impl OpenLoop {
    /// Eq. 8: G(s) = K_ej·P(s)/s for K_ej > 0 (joystick units per m, or per rad).
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` naming `k_ej` when it is not finite or ≤ 0.
    pub fn from_plant(plant: &FirstOrderPlant, k_ej: f64) -> Result<Self, DynamicsError> {
        positive("k_ej", k_ej)?;
        Ok(Self {
            gain: k_ej * plant.gain(),
            pole: plant.pole(),
        })
    }

    /// Eq. 6: G_e = G/(1 + G) = gain/(s² + pole·s + gain).
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` naming `gain` or `pole` when that (public) field is not finite or
    /// ≤ 0, or `zeta` when pole/(2√gain) overflows or underflows to 0.
    pub fn closed_loop(&self) -> Result<SecondOrder, DynamicsError> {
        positive("gain", self.gain)?;
        positive("pole", self.pole)?;
        let omega_n = self.gain.sqrt();
        SecondOrder::new(self.pole / (2.0 * omega_n), omega_n)
    }

    /// Eq. 9: P(s) = G(s)·s/K_ej = (gain/K_ej)/(s + pole).
    ///
    /// # Errors
    ///
    /// `DynamicsError::Input` naming `k_ej` when it is not finite or ≤ 0, or `gain` or `pole` when
    /// gain/K_ej or the pole is not finite or ≤ 0.
    pub fn plant(&self, k_ej: f64) -> Result<FirstOrderPlant, DynamicsError> {
        positive("k_ej", k_ej)?;
        FirstOrderPlant::new(self.gain / k_ej, self.pole)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use thaus_core::testing::assert_close;

    #[test]
    fn open_and_closed_loop_are_inverse() {
        let g = OpenLoop {
            gain: 0.3,
            pole: 0.4,
        };
        let ge = g.closed_loop().unwrap();
        let g2 = ge.open_loop();
        assert_close(g.gain, g2.gain, 1e-14, 0.0);
        assert_close(g.pole, g2.pole, 1e-14, 0.0);
    }

    #[test]
    fn eq5_inverts_overshoot_and_peak_time() {
        let s = SecondOrder::new(0.3, 1.7).unwrap();
        let back =
            SecondOrder::from_overshoot(s.overshoot_percent(), s.peak_time().unwrap()).unwrap();
        assert_close(0.3, back.zeta(), 1e-12, 0.0);
        assert_close(1.7, back.omega_n(), 1e-12, 0.0);
    }
}
