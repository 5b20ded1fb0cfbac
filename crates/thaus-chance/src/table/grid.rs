//! The grid, the table's stored node values, and their trilinear interpolation.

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
    pub(super) fn locate(&self, lx: f64) -> (usize, f64) {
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
    pub(super) fn index(&self, i: usize, j: usize, k: usize) -> usize {
        (i * self.rho.count + j) * self.ratio.count + k
    }
}

/// An axis in the linear coordinate the interpolation weights use (ρ, or 1/a), with the
/// node values ascending and the reciprocal gaps, so that a look-up needs neither a
/// logarithm nor a division.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct LinearAxis {
    /// Node values, ascending.
    pub(super) nodes: Vec<f64>,
    /// 1/(nodes[j + 1] − nodes[j]).
    pub(super) inv_gap: Vec<f64>,
    /// log₂ of the first node and nodes per unit of log₂ (for the first guess of the cell).
    pub(super) log2_start: f64,
    pub(super) per_log2: f64,
}

impl LinearAxis {
    pub(super) fn new(nodes: Vec<f64>) -> Self {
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
    pub(super) fn locate(&self, x: f64) -> (usize, f64) {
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

/// The κ table.
#[derive(Clone, Debug, PartialEq)]
pub struct KappaTable {
    pub(super) grid: Grid,
    /// r* at each node, index `grid.index(i, j, k)` (0 where the exact κ is 0).
    pub(super) r_star: Vec<f64>,
    /// y(r*) at each node, or where the exact κ is 0 the reflection −y(r*(P₀²/δ)).
    pub(super) y: Vec<f64>,
    /// The certified margin of each node (units of y).
    pub(super) margin: Vec<f64>,
    /// What is interpolated: y + margin, made monotone (see [`Self::generate`]).
    pub(super) v: Vec<f64>,
    pub(super) rho: LinearAxis,
    /// The 1/a axis, ascending (node q of it is a-node `ratio.count − 1 − q`).
    pub(super) inv_a: LinearAxis,
}

/// Trilinear interpolation of `v` at δ-cell (i, t), ρ-cell (j, u), a-cell (k, w): k and
/// k + 1 are a-node indices, w the weight of node k + 1.
#[inline]
pub(super) fn trilinear(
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

    /// The cells and weights of ρ and 1/a (both inside the grid).
    #[inline]
    pub(super) fn cells(&self, rho: f64, inv_a: f64) -> ((usize, f64), (usize, f64)) {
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

    pub(super) fn from_parts(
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
    pub(super) fn first_non_monotone(&self) -> Option<usize> {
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
