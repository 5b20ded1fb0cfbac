//! The run-time look-up: δ fixed once, then κ for each (R, Σ_C), conservative and
//! monotone, and flagged where it left the grid or the certified range.

use nalgebra::Matrix2;

use crate::error::{ChanceError, check_cov, check_delta, check_radius};
use crate::kappa::upper_quantile;
use crate::range::{MAX_RADIUS_RATIO, MIN_AXIS_RATIO, out_of_range};

use super::grid::{KappaTable, kappa_from_y, trilinear};

/// Where a κ came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KappaSource {
    /// Interpolated in the table, query inside the grid.
    Table,
    /// The query is outside the grid on a side where the grid's edge is conservative —
    /// δ above the grid (κ is non-increasing in δ) or R/σ_max below it (κ is
    /// non-decreasing in R/σ_max) — and the edge value was returned.
    TableEdge,
    /// The half-plane bound (R/σ_min + Φ⁻¹(1 − δ))². Used when the query is outside the
    /// grid on a side where no edge is conservative (δ below 10⁻⁴, R/σ_max above the grid,
    /// axis ratio below 0.01), and whenever it is smaller than the table's value (both are
    /// upper bounds of the exact κ).
    HalfPlane,
    /// The query is outside the certified range: R/σ_min above [`MAX_RADIUS_RATIO`] or
    /// σ_min/σ_max below [`MIN_AXIS_RATIO`] (or not finite). κ = ∞, the threshold no offset
    /// meets, which is conservative. Only the unchecked look-ups return it;
    /// [`KappaLookup::kappa`] refuses such a query with [`ChanceError::OutOfRange`].
    Uncertified,
}

/// A κ and where it came from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kappa {
    /// κ: every offset with (μ̂₁−μ̂₂)ᵀΣ_C⁻¹(μ̂₁−μ̂₂) ≥ κ has exact collision probability ≤ δ.
    pub kappa: f64,
    /// How it was obtained.
    pub source: KappaSource,
    /// Whether (δ, R/σ_max, σ_min/σ_max) lay inside the table's grid.
    pub in_grid: bool,
}

impl KappaTable {
    /// Fixes δ (validated, δ ∈ (0, 0.5)) for repeated look-ups.
    ///
    /// # Errors
    ///
    /// `ChanceError::Input` naming `delta` when δ is not finite or not in (0, 0.5).
    pub fn at_delta(&self, delta: f64) -> Result<KappaLookup<'_>, ChanceError> {
        check_delta(delta)?;
        Ok(self.at_delta_unchecked(delta))
    }

    /// [`Self::at_delta`] without validation.
    pub fn at_delta_unchecked(&self, delta: f64) -> KappaLookup<'_> {
        let ld = delta.log10();
        let (i, t) = self.grid.delta.locate(ld);
        let below = ld < self.grid.delta.start;
        let above = ld > self.grid.delta.log_end();
        KappaLookup {
            table: self,
            i,
            t,
            z: upper_quantile(delta),
            below,
            above,
        }
    }

    /// κ(δ, R, Σ_C) with validation; see [`KappaLookup::kappa`].
    ///
    /// # Errors
    ///
    /// `ChanceError::Input` naming `delta`, `radius` or `cov` when δ is not in (0, 0.5), R is not
    /// finite or ≤ 0, or Σ_C is not finite, symmetric and positive definite;
    /// `ChanceError::OutOfRange` naming `radius` or `cov` for a query outside the certified range
    /// (as `KappaLookup::kappa`).
    pub fn kappa(&self, delta: f64, radius: f64, cov: &Matrix2<f64>) -> Result<Kappa, ChanceError> {
        self.at_delta(delta)?.kappa(radius, cov)
    }
}

/// A table with δ fixed: the planner's hot-loop look-up. Allocates nothing.
#[derive(Clone, Copy, Debug)]
pub struct KappaLookup<'a> {
    table: &'a KappaTable,
    i: usize,
    t: f64,
    z: f64,
    below: bool,
    above: bool,
}

impl KappaLookup<'_> {
    /// κ for combined radius R and combined covariance Σ_C, validated.
    ///
    /// ```
    /// use nalgebra::Matrix2;
    /// let table = thaus_chance::KappaTable::builtin().unwrap();
    /// let k = table.at_delta(0.01).unwrap().kappa(1.0, &Matrix2::identity()).unwrap();
    /// // E8: isotropic, δ = 0.01, R/σ = 1 needs κ ≈ 9.19 (the small-object κ is 7.82).
    /// assert!(k.kappa >= 9.19 && k.kappa < 9.3);
    /// ```
    ///
    /// # Errors
    /// [`ChanceError::Input`] for a radius that is not finite and positive or a covariance
    /// that is not symmetric positive definite; [`ChanceError::OutOfRange`] for a query
    /// outside the certified range (R/σ_min above [`MAX_RADIUS_RATIO`], σ_min/σ_max below
    /// [`MIN_AXIS_RATIO`]), naming `radius` or `cov`.
    pub fn kappa(&self, radius: f64, cov: &Matrix2<f64>) -> Result<Kappa, ChanceError> {
        check_radius(radius)?;
        check_cov(cov)?;
        let k = self.kappa_unchecked(radius, cov);
        if k.source == KappaSource::Uncertified {
            return Err(out_of_range(radius, cov));
        }
        Ok(k)
    }

    /// [`Self::kappa`] without validation (R > 0 and Σ_C symmetric positive definite are
    /// the caller's promise). Outside the certified range it returns κ = ∞, flagged
    /// [`KappaSource::Uncertified`].
    #[inline]
    pub fn kappa_unchecked(&self, radius: f64, cov: &Matrix2<f64>) -> Kappa {
        // Only ρ = R/σ_max, 1/a = σ_max/σ_min and q = R/σ_min are needed:
        // ρ² = R²/λ₁ and 1/a² = λ₁²/det (λ₂ = det/λ₁ avoids the cancellation of mean − h).
        let (a, b, c) = (cov[(0, 0)], 0.5 * (cov[(0, 1)] + cov[(1, 0)]), cov[(1, 1)]);
        let l1 = 0.5 * (a + c) + (0.25 * (a - c) * (a - c) + b * b).sqrt();
        let det = a * c - b * b;
        let rho = (radius * radius / l1).sqrt();
        let inv_a = (l1 * l1 / det).sqrt().max(1.0);
        let q = rho * inv_a;
        if !(q.is_finite() && rho > 0.0 && rho.is_finite()) {
            return self.kappa_scaled(radius, cov);
        }
        self.kappa_inv(rho, inv_a, q)
    }

    /// [`Self::kappa_unchecked`] where the squares of R or of Σ_C's entries over- or
    /// underflow: ρ, 1/a and q from the scaled eigen-decomposition. q = R/σ_min may still
    /// be infinite, which is outside the certified range.
    #[cold]
    fn kappa_scaled(&self, radius: f64, cov: &Matrix2<f64>) -> Kappa {
        let e = crate::eigen::Eigen2::new(cov);
        let (s1, s2) = (e.l1.sqrt(), e.l2.max(0.0).sqrt());
        self.kappa_inv(radius / s1, (s1 / s2).max(1.0), radius / s2)
    }

    /// κ for ρ = R/σ_max, a = σ_min/σ_max and q = R/σ_min (= ρ/a), unchecked like
    /// [`Self::kappa_unchecked`].
    #[inline]
    pub fn kappa_normalised(&self, rho: f64, a: f64, q: f64) -> Kappa {
        self.kappa_inv(rho, 1.0 / a, q)
    }

    /// κ from ρ, 1/a and q = ρ/a.
    #[inline]
    fn kappa_inv(&self, rho: f64, inv_a: f64, q: f64) -> Kappa {
        // Also catches q = ∞ and NaN. The grid and its conservative edges lie inside
        // (q ≤ 10^1.75/0.01, a ≥ 0.01), so only the half-plane region is cut.
        if !(q <= MAX_RADIUS_RATIO && inv_a <= 1.0 / MIN_AXIS_RATIO) {
            return Kappa {
                kappa: f64::INFINITY,
                source: KappaSource::Uncertified,
                in_grid: false,
            };
        }
        let table = self.table;
        let r_hp = q + self.z;
        let k_hp = r_hp * r_hp;
        let rho_axis = &table.rho.nodes;
        let rho_below = rho < rho_axis[0];
        let outside = self.below
            || rho > rho_axis[rho_axis.len() - 1]
            || inv_a > table.inv_a.nodes[table.inv_a.nodes.len() - 1];
        let in_grid = !(outside || rho_below || self.above);
        if outside {
            return Kappa {
                kappa: k_hp,
                source: KappaSource::HalfPlane,
                in_grid,
            };
        }
        // Below the grid in ρ, the edge ρ₀ ≥ ρ is conservative; likewise δ above the grid
        // (the δ cell position is already clamped to the last node).
        let rho = rho.max(rho_axis[0]);
        let (ju, kw) = table.cells(rho, inv_a);
        let k_tab = kappa_from_y(trilinear(&table.v, &table.grid, (self.i, self.t), ju, kw));
        if k_hp < k_tab {
            return Kappa {
                kappa: k_hp,
                source: KappaSource::HalfPlane,
                in_grid,
            };
        }
        let source = if in_grid {
            KappaSource::Table
        } else {
            KappaSource::TableEdge
        };
        Kappa {
            kappa: k_tab,
            source,
            in_grid,
        }
    }
}
