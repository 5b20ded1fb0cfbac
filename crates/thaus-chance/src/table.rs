//! The κ look-up table: its grid, its construction from the exact probability, its
//! text format, and the conservative, monotone run-time interpolation.
//!
//! See the crate documentation for the mathematics; in short, a node holds
//! r* = √κ(δ, ρ, a), the smallest Mahalanobis radius whose worst-bearing exact collision
//! probability is ≤ δ, for Σ_C normalised to diag(1, a²) and R to ρ = R/σ_max. The run
//! time interpolates v = y(r*) + margin, y(r) = √(1 + r²) − 1, trilinearly with weights
//! linear in (log₁₀ δ, ρ, 1/a).

use std::sync::OnceLock;
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::Matrix2;

use crate::error::{ChanceError, check_cov, check_delta, check_radius};
use crate::kappa::{exact_radius_normalised, probability_on_ellipse, upper_quantile};
use crate::range::{MAX_RADIUS_RATIO, MIN_AXIS_RATIO, out_of_range};

/// The committed table, `data/kappa_table.csv` of this crate (inside it, so that the
/// packaged crate carries it).
const BUILTIN: &str = include_str!("../data/kappa_table.csv");

/// Safety factor on the largest interpolation error found at a cell's check points.
pub const MARGIN_FACTOR: f64 = 1.25;
/// Added to every cell's margin (in units of y).
pub const MARGIN_FLOOR: f64 = 1e-6;

/// The interpolated function of r = √κ: y = √(1 + κ) − 1. Analytic in κ at κ = 0 (where
/// κ* is the positive part of a smooth function, see [`KappaTable::generate`]), and
/// y = r − 1 + O(1/r) for large r, where r* ≈ R/σ_min + const is reproduced exactly by
/// the interpolation weights. Increasing, so a margin that makes y conservative makes
/// κ conservative.
#[inline]
pub fn to_y(r: f64) -> f64 {
    // r²/(1 + √(1 + r²)) has no cancellation for small r.
    let k = r * r;
    k / (1.0 + (1.0 + k).sqrt())
}

/// The inverse of [`to_y`] as κ = y(y + 2) (0 for y ≤ 0).
#[inline]
pub fn kappa_from_y(y: f64) -> f64 {
    if y <= 0.0 { 0.0 } else { y * (y + 2.0) }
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
    /// ρ = R/σ_max from 10^−1.375 ≈ 0.042 to 10^1.75 ≈ 56, sixteen nodes a decade.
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
                step: 0.0625,
                count: 51,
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

/// An axis in the linear coordinate the interpolation weights use (ρ, or 1/a), with the
/// node values ascending and the reciprocal gaps, so that a look-up needs neither a
/// logarithm nor a division.
#[derive(Clone, Debug, PartialEq)]
struct LinearAxis {
    /// Node values, ascending.
    nodes: Vec<f64>,
    /// 1/(nodes[j + 1] − nodes[j]).
    inv_gap: Vec<f64>,
    /// log₂ of the first node and nodes per unit of log₂ (for the first guess of the cell).
    log2_start: f64,
    per_log2: f64,
}

impl LinearAxis {
    fn new(nodes: Vec<f64>) -> Self {
        let inv_gap = nodes.windows(2).map(|w| 1.0 / (w[1] - w[0])).collect();
        let n = nodes.len();
        let log2_start = nodes[0].log2();
        let per_log2 = (n - 1) as f64 / (nodes[n - 1].log2() - log2_start);
        Self {
            nodes,
            inv_gap,
            log2_start,
            per_log2,
        }
    }

    /// The cell [nodes[j], nodes[j + 1]] holding x (which must lie in the axis' range)
    /// and the linear weight u of its upper node.
    #[inline]
    fn locate(&self, x: f64) -> (usize, f64) {
        // log₂ x from the exponent and a quadratic in the mantissa (error < 0.01), then at
        // most a step or two to the exact cell: no logarithm call.
        let bits = x.to_bits();
        let e = ((bits >> 52) & 0x7ff) as f64 - 1023.0;
        let m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000) - 1.0;
        let l2 = e + m * (1.346_607 - 0.346_607 * m);
        let last = self.nodes.len() - 2;
        let mut j = ((l2 - self.log2_start) * self.per_log2).clamp(0.0, last as f64) as usize;
        while j > 0 && x < self.nodes[j] {
            j -= 1;
        }
        while j < last && x >= self.nodes[j + 1] {
            j += 1;
        }
        (j, (x - self.nodes[j]) * self.inv_gap[j])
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

/// The κ table.
#[derive(Clone, Debug, PartialEq)]
pub struct KappaTable {
    grid: Grid,
    /// r* at each node, index `grid.index(i, j, k)` (0 where the exact κ is 0).
    r_star: Vec<f64>,
    /// y(r*) at each node, or where the exact κ is 0 the reflection −y(r*(P₀²/δ)).
    y: Vec<f64>,
    /// The certified margin of each node (units of y).
    margin: Vec<f64>,
    /// What is interpolated: y + margin, made monotone (see [`Self::generate`]).
    v: Vec<f64>,
    rho: LinearAxis,
    /// The 1/a axis, ascending (node q of it is a-node `ratio.count − 1 − q`).
    inv_a: LinearAxis,
}

/// Trilinear interpolation of `v` at δ-cell (i, t), ρ-cell (j, u), a-cell (k, w): k and
/// k + 1 are a-node indices, w the weight of node k + 1.
#[inline]
fn trilinear(
    v: &[f64],
    g: &Grid,
    (i, t): (usize, f64),
    (j, u): (usize, f64),
    (k, w): (usize, f64),
) -> f64 {
    let n = g.index(i, j, k);
    let (sj, si) = (g.ratio.count, g.rho.count * g.ratio.count);
    let lerp = |a: f64, b: f64, s: f64| a + (b - a) * s;
    let c00 = lerp(v[n], v[n + 1], w);
    let c01 = lerp(v[n + sj], v[n + sj + 1], w);
    let c10 = lerp(v[n + si], v[n + si + 1], w);
    let c11 = lerp(v[n + si + sj], v[n + si + sj + 1], w);
    lerp(lerp(c00, c01, u), lerp(c10, c11, u), t)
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

    /// r* = √κ at node (i, j, k) and its margin (units of y).
    pub fn node(&self, i: usize, j: usize, k: usize) -> (f64, f64) {
        let n = self.grid.index(i, j, k);
        (self.r_star[n], self.margin[n])
    }

    /// The interpolated node value v = y + margin (monotone envelope) at node (i, j, k).
    pub fn node_value(&self, i: usize, j: usize, k: usize) -> f64 {
        self.v[self.grid.index(i, j, k)]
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

    /// The cells and weights of ρ and 1/a (both inside the grid).
    #[inline]
    fn cells(&self, rho: f64, inv_a: f64) -> ((usize, f64), (usize, f64)) {
        let (j, u) = self.rho.locate(rho);
        let (q, w) = self.inv_a.locate(inv_a);
        // 1/a-node q is a-node count − 1 − q; the cell [q, q + 1] is the a-cell
        // [count − 2 − q, count − 1 − q], and weight w goes to the smaller a.
        let k = self.grid.ratio.count - 2 - q;
        ((j, u), (k, 1.0 - w))
    }

    /// The interpolated y without margin (negative: κ = 0), for certification and tests.
    /// δ, ρ and a must lie in the grid.
    pub fn interpolate_y_raw(&self, delta: f64, rho: f64, a: f64) -> f64 {
        let dt = self.grid.delta.locate(delta.log10());
        let (ju, kw) = self.cells(rho, 1.0 / a);
        trilinear(&self.y, &self.grid, dt, ju, kw)
    }

    /// The table's r = √κ in normalised form without margin (for certification and tests).
    pub fn interpolate_raw(&self, delta: f64, rho: f64, a: f64) -> f64 {
        kappa_from_y(self.interpolate_y_raw(delta, rho, a)).sqrt()
    }

    /// Serialises the table (the format of this crate's `data/kappa_table.csv`).
    pub fn to_text(&self) -> String {
        let g = &self.grid;
        let mut s = String::new();
        s.push_str(
            "# THAUS collision kappa table (paper eq. 29 with errata E6-E8), written by `cargo xtask kappa-table`.\n\
             # Normalised: Sigma_C = diag(1, a^2), R = rho = R/sigma_max. r_star = sqrt(kappa): the smallest\n\
             # Mahalanobis radius whose worst-bearing exact collision probability is <= delta (rounded up; 0 if kappa = 0).\n\
             # y = sqrt(1 + r_star^2) - 1, or where kappa = 0 the reflection -y(r_star(P0^2/delta)), P0 = P at zero offset.\n\
             # margin: certified interpolation margin (units of y) of the node; v: the interpolated value,\n\
             # the monotone envelope of y + margin. Interpolation: trilinear in (log10 delta, rho, 1/a).\n\
             # axis,name,log10_start,log10_step,count\n",
        );
        for (name, a) in [("delta", g.delta), ("rho", g.rho), ("a", g.ratio)] {
            s.push_str(&format!("axis,{name},{},{},{}\n", a.start, a.step, a.count));
        }
        s.push_str("i_delta,i_rho,i_a,r_star,y,margin,v\n");
        for i in 0..g.delta.count {
            for j in 0..g.rho.count {
                for k in 0..g.ratio.count {
                    let n = g.index(i, j, k);
                    s.push_str(&format!(
                        "{i},{j},{k},{:.9},{:.9},{:.9},{:.9}\n",
                        self.r_star[n], self.y[n], self.margin[n], self.v[n]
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
        let mut rows: Vec<(usize, [usize; 3], [f64; 4])> = Vec::new();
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
            if f.len() != 7 {
                return Err(bad(ln, format!("expected 7 fields, found {}", f.len())));
            }
            let mut idx = [0usize; 3];
            for (d, s) in idx.iter_mut().zip(&f[..3]) {
                *d = s.parse().map_err(|e| bad(ln, format!("`{s}`: {e}")))?;
            }
            let mut val = [0.0f64; 4];
            for (d, s) in val.iter_mut().zip(&f[3..]) {
                *d = s.parse().map_err(|e| bad(ln, format!("`{s}`: {e}")))?;
            }
            let [r, y, m, v] = val;
            if !(r >= 0.0
                && r.is_finite()
                && y.is_finite()
                && m >= 0.0
                && m.is_finite()
                && v.is_finite())
            {
                return Err(bad(
                    ln,
                    format!(
                        "r_star {r}, y {y}, margin {m}, v {v}: need finite values, r_star and margin ≥ 0"
                    ),
                ));
            }
            rows.push((ln, idx, val));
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
        let mut y = vec![0.0; grid.nodes()];
        let mut margin = vec![0.0; grid.nodes()];
        let mut v = vec![0.0; grid.nodes()];
        for (ln, [i, j, k], [r, yy, m, vv]) in rows {
            if i >= grid.delta.count || j >= grid.rho.count || k >= grid.ratio.count {
                return Err(bad(ln, format!("node ({i}, {j}, {k}) outside the grid")));
            }
            let n = grid.index(i, j, k);
            if !r_star[n].is_nan() {
                return Err(bad(ln, format!("node ({i}, {j}, {k}) given twice")));
            }
            r_star[n] = r;
            y[n] = yy;
            margin[n] = m;
            v[n] = vv;
        }
        let table = Self::from_parts(grid, r_star, y, margin, v);
        if let Some(n) = table.first_non_monotone() {
            return Err(bad(
                0,
                format!("the interpolated values are not monotone at node {n}"),
            ));
        }
        Ok(table)
    }

    fn from_parts(
        grid: Grid,
        r_star: Vec<f64>,
        y: Vec<f64>,
        margin: Vec<f64>,
        v: Vec<f64>,
    ) -> Self {
        let rho = LinearAxis::new((0..grid.rho.count).map(|j| grid.rho.node(j)).collect());
        let na = grid.ratio.count;
        let inv_a = LinearAxis::new((0..na).map(|q| 1.0 / grid.ratio.node(na - 1 - q)).collect());
        Self {
            grid,
            r_star,
            y,
            margin,
            v,
            rho,
            inv_a,
        }
    }

    /// The first node (flat index) where v increases with δ, decreases with ρ or
    /// increases with a, if any: the property that makes the interpolant monotone.
    fn first_non_monotone(&self) -> Option<usize> {
        let g = &self.grid;
        for i in 0..g.delta.count {
            for j in 0..g.rho.count {
                for k in 0..g.ratio.count {
                    let n = g.index(i, j, k);
                    let bad = (i + 1 < g.delta.count && self.v[g.index(i + 1, j, k)] > self.v[n])
                        || (j + 1 < g.rho.count && self.v[g.index(i, j + 1, k)] < self.v[n])
                        || (k + 1 < g.ratio.count && self.v[g.index(i, j, k + 1)] > self.v[n]);
                    if bad {
                        return Some(n);
                    }
                }
            }
        }
        None
    }

    /// Builds the table from the exact probability on `threads` threads, calling
    /// `progress(done, total)` now and then. Takes some ten seconds in release mode.
    ///
    /// 1. r* at every node by [`exact_radius_normalised`], rounded up to 1e-9, and
    ///    y = y(r*). Where the exact κ is 0 (P₀ ≤ δ, P₀ the probability at zero offset)
    ///    y is the reflection −y(r*(P₀²/δ)) in log δ about the κ = 0 surface: κ* is the
    ///    positive part of a function that is smooth across that surface, and the
    ///    reflection continues it to first order, so that the interpolant does not round
    ///    off the kink.
    /// 2. At every check point of every cell — its centre, the centres of its 6 faces
    ///    and the midpoints of its 12 edges (in log coordinates) — the exact y is
    ///    computed again and compared with the clamped trilinear interpolant of y; the
    ///    cell's margin is [`MARGIN_FACTOR`]·max(0, largest shortfall) + [`MARGIN_FLOOR`].
    ///    A node's margin is the largest margin of the (up to 8) cells it is a corner of,
    ///    so that the interpolated margin is at least the cell's margin everywhere in it.
    /// 3. v = y + margin, replaced by its monotone envelope (running maxima towards
    ///    smaller δ, larger ρ and smaller a), which only raises it.
    pub fn generate(grid: Grid, threads: usize, progress: &(dyn Fn(usize, usize) + Sync)) -> Self {
        let nd = [grid.delta.count, grid.rho.count, grid.ratio.count];
        // Jobs: points on the doubled grid (index 2i = node i, 2i + 1 = midpoint).
        let dims = [2 * nd[0] - 1, 2 * nd[1] - 1, 2 * nd[2] - 1];
        let half = |ax: &Axis, h: usize| 10f64.powf(ax.start + ax.step * 0.5 * h as f64);
        let point = |p: [usize; 3]| {
            (
                half(&grid.delta, p[0]),
                half(&grid.rho, p[1]),
                half(&grid.ratio, p[2]),
            )
        };
        let mut jobs = Vec::new();
        for a in 0..dims[0] {
            for b in 0..dims[1] {
                for c in 0..dims[2] {
                    jobs.push([a, b, c]);
                }
            }
        }
        // Returns (y of the exact r*, r*); at nodes with κ* = 0 the reflected y.
        let solve = |p: [usize; 3]| {
            let (delta, rho, a) = point(p);
            let node = p.iter().all(|h| h % 2 == 0);
            let p0 = probability_on_ellipse(0.0, 0.0, rho, a);
            if p0 <= delta {
                if !node {
                    return (0.0, 0.0);
                }
                let mirror = exact_radius_normalised(p0 * p0 / delta, rho, a);
                return (-to_y(mirror), 0.0);
            }
            let r = exact_radius_normalised(delta, rho, a);
            // Round up, so that the stored value is never below the computed one.
            let r = (r * 1e9).ceil() / 1e9;
            (to_y(r), r)
        };
        let total = jobs.len();
        let next = AtomicUsize::new(0);
        let done = AtomicUsize::new(0);
        let slots: Vec<std::sync::Mutex<Vec<Solved>>> = (0..threads.max(1))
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
        let mut results = vec![(0.0, 0.0); total];
        for slot in slots {
            for (n, r) in slot.into_inner().expect("threads joined") {
                results[n] = r;
            }
        }
        let at = |a: usize, b: usize, c: usize| results[(a * dims[1] + b) * dims[2] + c];
        let mut r_star = vec![0.0; grid.nodes()];
        let mut y = vec![0.0; grid.nodes()];
        for i in 0..nd[0] {
            for j in 0..nd[1] {
                for k in 0..nd[2] {
                    let (yy, r) = at(2 * i, 2 * j, 2 * k);
                    r_star[grid.index(i, j, k)] = r;
                    y[grid.index(i, j, k)] = yy;
                }
            }
        }
        let zeros = vec![0.0; grid.nodes()];
        let table = Self::from_parts(grid, r_star, y, zeros.clone(), zeros);
        // Cell margins from the check points.
        let mut cell_margin = vec![0.0; grid.nodes()];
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
                                let exact = at(a, b, c).0.max(0.0);
                                let (delta, rho, ratio) = point([a, b, c]);
                                let interp = table.interpolate_y_raw(delta, rho, ratio).max(0.0);
                                short = short.max(exact - interp);
                            }
                        }
                    }
                    cell_margin[grid.index(i, j, k)] =
                        MARGIN_FACTOR * short.max(0.0) + MARGIN_FLOOR;
                }
            }
        }
        let mut table = table;
        let mut margin = vec![0.0f64; grid.nodes()];
        for i in 0..nd[0] {
            for j in 0..nd[1] {
                for k in 0..nd[2] {
                    let mut m: f64 = 0.0;
                    for ci in i.saturating_sub(1)..=i.min(nd[0] - 2) {
                        for cj in j.saturating_sub(1)..=j.min(nd[1] - 2) {
                            for ck in k.saturating_sub(1)..=k.min(nd[2] - 2) {
                                m = m.max(cell_margin[grid.index(ci, cj, ck)]);
                            }
                        }
                    }
                    margin[grid.index(i, j, k)] = (m * 1e9).ceil() / 1e9;
                }
            }
        }
        let mut v: Vec<f64> = table.y.iter().zip(&margin).map(|(y, m)| y + m).collect();
        // Monotone envelope: non-increasing in δ, non-decreasing in ρ, non-increasing in a.
        for j in 0..nd[1] {
            for k in 0..nd[2] {
                for i in (0..nd[0] - 1).rev() {
                    let up = v[grid.index(i + 1, j, k)];
                    let n = grid.index(i, j, k);
                    v[n] = v[n].max(up);
                }
            }
        }
        for i in 0..nd[0] {
            for k in 0..nd[2] {
                for j in 1..nd[1] {
                    let down = v[grid.index(i, j - 1, k)];
                    let n = grid.index(i, j, k);
                    v[n] = v[n].max(down);
                }
            }
        }
        for i in 0..nd[0] {
            for j in 0..nd[1] {
                for k in (0..nd[2] - 1).rev() {
                    let up = v[grid.index(i, j, k + 1)];
                    let n = grid.index(i, j, k);
                    v[n] = v[n].max(up);
                }
            }
        }
        // Round to the file's 9 decimals upwards, so that parsing cannot lower a value.
        for x in &mut v {
            *x = (*x * 1e9).ceil() / 1e9;
        }
        table.margin = margin;
        table.v = v;
        table
    }

    /// Largest difference between two tables' node values (r*, y, margin, v), or `None`
    /// when their grids differ (for `cargo xtask kappa-table --check`).
    pub fn max_difference(&self, other: &Self) -> Option<(f64, f64)> {
        if self.grid != other.grid {
            return None;
        }
        let diff = |a: &[f64], b: &[f64]| {
            a.iter()
                .zip(b)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        };
        let dr = diff(&self.r_star, &other.r_star).max(diff(&self.y, &other.y));
        let dm = diff(&self.margin, &other.margin).max(diff(&self.v, &other.v));
        Some((dr, dm))
    }
}

/// A solved point of the doubled grid: (job index, (y, r*)).
type Solved = (usize, (f64, f64));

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
