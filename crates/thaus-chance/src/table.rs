//! The κ look-up table: its grid, its construction from the exact probability, its
//! text format, and the conservative run-time interpolation.
//!
//! See the crate documentation for the mathematics; in short, a node holds
//! r* = √κ(δ, ρ, a), the smallest Mahalanobis radius whose worst-bearing exact collision
//! probability is ≤ δ, for Σ_C normalised to diag(1, a²) and R to ρ = R/σ_max. The run
//! time interpolates w = r* − ρ/a trilinearly in (log₁₀ δ, log₁₀ ρ, log₁₀ a) and adds the
//! cell's certified margin.

use std::sync::OnceLock;
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::Matrix2;

use crate::kappa::{exact_radius_normalised, upper_quantile};
use crate::{ChanceError, check_cov, check_delta, check_radius};

/// The committed table, `data/chance/kappa_table.csv`.
const BUILTIN: &str = include_str!("../../../data/chance/kappa_table.csv");

/// Safety factor on the largest interpolation error found at a cell's check points.
pub const MARGIN_FACTOR: f64 = 1.25;
/// Added to every cell's margin (in units of r = √κ).
pub const MARGIN_FLOOR: f64 = 1e-6;

/// The interpolated function of r = √κ: y = r²/(1 + r). Near κ = 0, where r* grows like
/// the square root of the excess P(0) − δ, y is smooth; for large r, y = r − 1 + O(1/r)
/// follows the half-plane behaviour r* ≈ R/σ_min + const. Increasing, so a margin that
/// makes y conservative makes r conservative.
#[inline]
pub fn to_y(r: f64) -> f64 {
    r * r / (1.0 + r)
}

/// The inverse of [`to_y`] (0 for y ≤ 0).
#[inline]
pub fn from_y(y: f64) -> f64 {
    if y <= 0.0 {
        0.0
    } else {
        0.5 * (y + (y * (y + 4.0)).sqrt())
    }
}

/// One log-uniform axis: nodes 10^(start + i·step), i = 0..count.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Axis {
    /// log₁₀ of the first node.
    pub start: f64,
    /// Step in log₁₀.
    pub step: f64,
    /// Number of nodes (≥ 2).
    pub count: usize,
}

impl Axis {
    /// log₁₀ of node `i`.
    #[inline]
    pub fn log_node(&self, i: usize) -> f64 {
        self.start + self.step * i as f64
    }

    /// Node `i`.
    #[inline]
    pub fn node(&self, i: usize) -> f64 {
        10f64.powf(self.log_node(i))
    }

    /// log₁₀ of the last node.
    #[inline]
    pub fn log_end(&self) -> f64 {
        self.log_node(self.count - 1)
    }

    /// The cell holding log₁₀ x = `lx` (clamped to the grid) and the position in it.
    #[inline]
    fn locate(&self, lx: f64) -> (usize, f64) {
        let f = ((lx - self.start) * (1.0 / self.step)).clamp(0.0, (self.count - 1) as f64);
        let i = (f as usize).min(self.count - 2);
        (i, f - i as f64)
    }
}

/// The grid of the committed table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    /// δ from 10⁻⁴ to 10^−0.5 ≈ 0.316, eight nodes a decade.
    pub delta: Axis,
    /// ρ = R/σ_max from 10^−1.375 ≈ 0.042 to 10^1.75 ≈ 56.
    pub rho: Axis,
    /// a = σ_min/σ_max from 0.01 to 1.
    pub ratio: Axis,
}

impl Default for Grid {
    fn default() -> Self {
        Self {
            delta: Axis {
                start: -4.0,
                step: 0.125,
                count: 29,
            },
            rho: Axis {
                start: -1.375,
                step: 0.125,
                count: 26,
            },
            ratio: Axis {
                start: -2.0,
                step: 0.125,
                count: 17,
            },
        }
    }
}

impl Grid {
    /// Number of nodes.
    pub fn nodes(&self) -> usize {
        self.delta.count * self.rho.count * self.ratio.count
    }

    #[inline]
    fn index(&self, i: usize, j: usize, k: usize) -> usize {
        (i * self.rho.count + j) * self.ratio.count + k
    }
}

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

/// The κ table.
#[derive(Clone, Debug, PartialEq)]
pub struct KappaTable {
    grid: Grid,
    /// r* at each node, index `grid.index(i, j, k)`.
    r_star: Vec<f64>,
    /// w = y(r*) − ρ/a at each node (what is interpolated), y from [`to_y`].
    w: Vec<f64>,
    /// Certified margin (units of y) of the cell whose lowest corner is the node (0 on the upper faces).
    margin: Vec<f64>,
}

impl KappaTable {
    /// The committed table, parsed once.
    pub fn builtin() -> Result<&'static KappaTable, ChanceError> {
        static TABLE: OnceLock<Result<KappaTable, ChanceError>> = OnceLock::new();
        TABLE
            .get_or_init(|| KappaTable::from_text(BUILTIN))
            .as_ref()
            .map_err(Clone::clone)
    }

    /// The grid.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// r* = √κ at node (i, j, k) and the margin of the cell whose lowest corner it is.
    pub fn node(&self, i: usize, j: usize, k: usize) -> (f64, f64) {
        let n = self.grid.index(i, j, k);
        (self.r_star[n], self.margin[n])
    }

    /// Fixes δ (validated, δ ∈ (0, 0.5)) for repeated look-ups.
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
    pub fn kappa(&self, delta: f64, radius: f64, cov: &Matrix2<f64>) -> Result<Kappa, ChanceError> {
        self.at_delta(delta)?.kappa(radius, cov)
    }

    /// The raw trilinear interpolant of r* (without margin), at δ-cell (i, t).
    #[inline]
    fn interp_w(&self, i: usize, t: f64, lrho: f64, la: f64) -> (f64, usize) {
        let g = &self.grid;
        let (j, u) = g.rho.locate(lrho);
        let (k, v) = g.ratio.locate(la);
        let n = g.index(i, j, k);
        let (sj, si) = (g.ratio.count, g.rho.count * g.ratio.count);
        let w = &self.w;
        let lerp = |a: f64, b: f64, s: f64| a + (b - a) * s;
        let c00 = lerp(w[n], w[n + 1], v);
        let c01 = lerp(w[n + sj], w[n + sj + 1], v);
        let c10 = lerp(w[n + si], w[n + si + 1], v);
        let c11 = lerp(w[n + si + sj], w[n + si + sj + 1], v);
        (lerp(lerp(c00, c01, u), lerp(c10, c11, u), t), n)
    }

    /// The table's r = √κ in normalised form without margin (for certification and tests).
    pub fn interpolate_raw(&self, delta: f64, rho: f64, a: f64) -> f64 {
        let (i, t) = self.grid.delta.locate(delta.log10());
        let (w, _) = self.interp_w(i, t, rho.log10(), a.log10());
        from_y(w + rho / a)
    }

    /// Serialises the table (the format of `data/chance/kappa_table.csv`).
    pub fn to_text(&self) -> String {
        let g = &self.grid;
        let mut s = String::new();
        s.push_str(
            "# THAUS collision kappa table (paper eq. 29 with errata E6-E8), written by `cargo xtask kappa-table`.\n\
             # Normalised: Sigma_C = diag(1, a^2), R = rho = R/sigma_max. r_star = sqrt(kappa): the smallest\n\
             # Mahalanobis radius whose worst-bearing exact collision probability is <= delta (rounded up).\n\
             # margin: certified interpolation margin (units of y = r^2/(1+r)) of the cell whose lowest corner is the node.\n\
             # axis,name,log10_start,log10_step,count\n",
        );
        for (name, a) in [("delta", g.delta), ("rho", g.rho), ("a", g.ratio)] {
            s.push_str(&format!("axis,{name},{},{},{}\n", a.start, a.step, a.count));
        }
        s.push_str("i_delta,i_rho,i_a,r_star,margin\n");
        for i in 0..g.delta.count {
            for j in 0..g.rho.count {
                for k in 0..g.ratio.count {
                    let n = g.index(i, j, k);
                    s.push_str(&format!(
                        "{i},{j},{k},{:.9},{:.9}\n",
                        self.r_star[n], self.margin[n]
                    ));
                }
            }
        }
        s
    }

    /// Parses [`Self::to_text`]'s format.
    pub fn from_text(text: &str) -> Result<Self, ChanceError> {
        let bad = |line: usize, reason: String| ChanceError::Table { line, reason };
        let mut axes: Vec<Axis> = Vec::new();
        let mut rows: Vec<(usize, [usize; 3], f64, f64)> = Vec::new();
        for (ln, line) in text.lines().enumerate() {
            let ln = ln + 1;
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') || line.starts_with("i_delta") {
                continue;
            }
            let f: Vec<&str> = line.split(',').collect();
            if f[0] == "axis" {
                let expect = ["delta", "rho", "a"];
                if f.len() != 5 || axes.len() >= 3 || f[1] != expect[axes.len()] {
                    return Err(bad(ln, format!("unexpected axis line `{line}`")));
                }
                let num = |s: &str| s.parse::<f64>().map_err(|e| bad(ln, format!("`{s}`: {e}")));
                let count = f[4]
                    .parse::<usize>()
                    .map_err(|e| bad(ln, format!("`{}`: {e}", f[4])))?;
                let step = num(f[3])?;
                if count < 2 || step <= 0.0 || !step.is_finite() {
                    return Err(bad(
                        ln,
                        format!("axis {} needs count ≥ 2 and step > 0", f[1]),
                    ));
                }
                axes.push(Axis {
                    start: num(f[2])?,
                    step,
                    count,
                });
                continue;
            }
            if f.len() != 5 {
                return Err(bad(ln, format!("expected 5 fields, found {}", f.len())));
            }
            let mut idx = [0usize; 3];
            for (d, s) in idx.iter_mut().zip(&f[..3]) {
                *d = s.parse().map_err(|e| bad(ln, format!("`{s}`: {e}")))?;
            }
            let r = f[3]
                .parse::<f64>()
                .map_err(|e| bad(ln, format!("`{}`: {e}", f[3])))?;
            let m = f[4]
                .parse::<f64>()
                .map_err(|e| bad(ln, format!("`{}`: {e}", f[4])))?;
            if !(r >= 0.0 && r.is_finite() && m >= 0.0 && m.is_finite()) {
                return Err(bad(
                    ln,
                    format!("r_star {r} and margin {m} must be finite and ≥ 0"),
                ));
            }
            rows.push((ln, idx, r, m));
        }
        if axes.len() != 3 {
            return Err(bad(0, "needs the three axis lines delta, rho, a".into()));
        }
        let grid = Grid {
            delta: axes[0],
            rho: axes[1],
            ratio: axes[2],
        };
        if rows.len() != grid.nodes() {
            return Err(bad(
                0,
                format!("expected {} nodes, found {}", grid.nodes(), rows.len()),
            ));
        }
        let mut r_star = vec![f64::NAN; grid.nodes()];
        let mut margin = vec![0.0; grid.nodes()];
        for (ln, [i, j, k], r, m) in rows {
            if i >= grid.delta.count || j >= grid.rho.count || k >= grid.ratio.count {
                return Err(bad(ln, format!("node ({i}, {j}, {k}) outside the grid")));
            }
            let n = grid.index(i, j, k);
            if !r_star[n].is_nan() {
                return Err(bad(ln, format!("node ({i}, {j}, {k}) given twice")));
            }
            r_star[n] = r;
            margin[n] = m;
        }
        Ok(Self::from_nodes(grid, r_star, margin))
    }

    fn from_nodes(grid: Grid, r_star: Vec<f64>, margin: Vec<f64>) -> Self {
        let mut w: Vec<f64> = r_star.iter().map(|&r| to_y(r)).collect();
        for j in 0..grid.rho.count {
            for k in 0..grid.ratio.count {
                let q = grid.rho.node(j) / grid.ratio.node(k);
                for i in 0..grid.delta.count {
                    w[grid.index(i, j, k)] -= q;
                }
            }
        }
        Self {
            grid,
            r_star,
            w,
            margin,
        }
    }

    /// Builds the table from the exact probability on `threads` threads, calling
    /// `progress(done, total)` now and then. Takes tens of seconds in release mode.
    ///
    /// 1. r* at every node by [`exact_radius_normalised`], rounded up to 1e-9.
    /// 2. At every check point of every cell — its centre, the centres of its 6 faces
    ///    and the midpoints of its 12 edges — the exact r* is computed again and compared
    ///    with the raw trilinear interpolant; the cell's margin is
    ///    [`MARGIN_FACTOR`]·max(0, largest shortfall) + [`MARGIN_FLOOR`], rounded up.
    pub fn generate(grid: Grid, threads: usize, progress: &(dyn Fn(usize, usize) + Sync)) -> Self {
        let nd = [grid.delta.count, grid.rho.count, grid.ratio.count];
        // Jobs: points on the doubled grid (index 2i = node i, 2i + 1 = midpoint).
        let dims = [2 * nd[0] - 1, 2 * nd[1] - 1, 2 * nd[2] - 1];
        let mut jobs = Vec::new();
        for a in 0..dims[0] {
            for b in 0..dims[1] {
                for c in 0..dims[2] {
                    jobs.push([a, b, c]);
                }
            }
        }
        let total = jobs.len();
        let half = |ax: &Axis, h: usize| 10f64.powf(ax.start + ax.step * 0.5 * h as f64);
        let solve = |p: [usize; 3]| {
            let r = exact_radius_normalised(
                half(&grid.delta, p[0]),
                half(&grid.rho, p[1]),
                half(&grid.ratio, p[2]),
            );
            // Round the nodes up so that the stored value is never below the computed one.
            (r * 1e9).ceil() / 1e9
        };
        let results: Vec<f64> = vec![0.0; total];
        let next = AtomicUsize::new(0);
        let done = AtomicUsize::new(0);
        let slots: Vec<std::sync::Mutex<Vec<(usize, f64)>>> = (0..threads.max(1))
            .map(|_| std::sync::Mutex::new(Vec::new()))
            .collect();
        std::thread::scope(|s| {
            for slot in &slots {
                let (jobs, next, done, solve) = (&jobs, &next, &done, &solve);
                s.spawn(move || {
                    let mut out = Vec::new();
                    loop {
                        let n = next.fetch_add(1, Ordering::Relaxed);
                        if n >= jobs.len() {
                            break;
                        }
                        out.push((n, solve(jobs[n])));
                        let d = done.fetch_add(1, Ordering::Relaxed) + 1;
                        if d % 256 == 0 || d == jobs.len() {
                            progress(d, jobs.len());
                        }
                    }
                    *slot.lock().expect("no panics while holding the lock") = out;
                });
            }
        });
        let mut results = results;
        for slot in slots {
            for (n, r) in slot.into_inner().expect("threads joined") {
                results[n] = r;
            }
        }
        let at = |a: usize, b: usize, c: usize| results[(a * dims[1] + b) * dims[2] + c];
        let mut r_star = vec![0.0; grid.nodes()];
        for i in 0..nd[0] {
            for j in 0..nd[1] {
                for k in 0..nd[2] {
                    r_star[grid.index(i, j, k)] = at(2 * i, 2 * j, 2 * k);
                }
            }
        }
        let mut table = Self::from_nodes(grid, r_star, vec![0.0; grid.nodes()]);
        for i in 0..nd[0] - 1 {
            for j in 0..nd[1] - 1 {
                for k in 0..nd[2] - 1 {
                    let mut short: f64 = 0.0;
                    for da in 0..3 {
                        for db in 0..3 {
                            for dc in 0..3 {
                                if da != 1 && db != 1 && dc != 1 {
                                    continue; // a node: exact by construction
                                }
                                let (a, b, c) = (2 * i + da, 2 * j + db, 2 * k + dc);
                                let interp = table.interpolate_raw(
                                    half(&grid.delta, a),
                                    half(&grid.rho, b),
                                    half(&grid.ratio, c),
                                );
                                short = short.max(to_y(at(a, b, c)) - to_y(interp));
                            }
                        }
                    }
                    let m = MARGIN_FACTOR * short.max(0.0) + MARGIN_FLOOR;
                    table.margin[grid.index(i, j, k)] = (m * 1e9).ceil() / 1e9;
                }
            }
        }
        table
    }

    /// Largest difference between two tables' node values and margins, or `None` when
    /// their grids differ (for `cargo xtask kappa-table --check`).
    pub fn max_difference(&self, other: &Self) -> Option<(f64, f64)> {
        if self.grid != other.grid {
            return None;
        }
        let dr = self
            .r_star
            .iter()
            .zip(&other.r_star)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let dm = self
            .margin
            .iter()
            .zip(&other.margin)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        Some((dr, dm))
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
    pub fn kappa(&self, radius: f64, cov: &Matrix2<f64>) -> Result<Kappa, ChanceError> {
        check_radius(radius)?;
        check_cov(cov)?;
        Ok(self.kappa_unchecked(radius, cov))
    }

    /// [`Self::kappa`] without validation (R > 0 and Σ_C symmetric positive definite are
    /// the caller's promise).
    #[inline]
    pub fn kappa_unchecked(&self, radius: f64, cov: &Matrix2<f64>) -> Kappa {
        // Only the eigenvalues are needed, and only through R²/λ₁, λ₂/λ₁ and R²/λ₂: one
        // division and no square root before the logarithms (λ₂ = det/λ₁ avoids the
        // cancellation of mean − h for thin ellipses).
        let (a, b, c) = (cov[(0, 0)], 0.5 * (cov[(0, 1)] + cov[(1, 0)]), cov[(1, 1)]);
        let l1 = 0.5 * (a + c) + (0.25 * (a - c) * (a - c) + b * b).sqrt();
        let inv_l1 = 1.0 / l1;
        let r2 = radius * radius;
        let rho2 = r2 * inv_l1;
        let a2 = ((a * c - b * b) * inv_l1 * inv_l1).min(1.0);
        self.kappa_squared(rho2, a2)
    }

    /// [`Self::kappa_normalised`] from ρ² and a² (one logarithm each, halved).
    #[inline]
    fn kappa_squared(&self, rho2: f64, a2: f64) -> Kappa {
        let (lrho, la) = (0.5 * rho2.log10(), 0.5 * a2.log10());
        self.kappa_logs(lrho, la, (rho2 / a2).sqrt())
    }

    /// κ for ρ = R/σ_max, a = σ_min/σ_max and q = R/σ_min (= ρ/a, passed to save a division).
    #[inline]
    pub fn kappa_normalised(&self, rho: f64, a: f64, q: f64) -> Kappa {
        self.kappa_logs(rho.log10(), a.log10(), q)
    }

    /// κ from log₁₀ ρ, log₁₀ a and q = ρ/a.
    #[inline]
    fn kappa_logs(&self, lrho: f64, la: f64, q: f64) -> Kappa {
        let g = &self.table.grid;
        let r_hp = q + self.z;
        let rho_below = lrho < g.rho.start;
        let outside = self.below || lrho > g.rho.log_end() || la < g.ratio.start;
        let in_grid = !(outside || rho_below || self.above);
        if outside {
            return Kappa {
                kappa: r_hp * r_hp,
                source: KappaSource::HalfPlane,
                in_grid,
            };
        }
        // Below the grid in ρ, the edge ρ₀ ≥ ρ is conservative; likewise δ above the grid
        // (the δ cell position is already clamped to the last node).
        let (lrho, q) = if rho_below {
            (g.rho.start, 10f64.powf(g.rho.start - la))
        } else {
            (lrho, q)
        };
        let (w, n) = self.table.interp_w(self.i, self.t, lrho, la);
        let r_tab = from_y(w + q + self.table.margin[n]);
        if r_hp < r_tab {
            return Kappa {
                kappa: r_hp * r_hp,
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
            kappa: r_tab * r_tab,
            source,
            in_grid,
        }
    }
}
