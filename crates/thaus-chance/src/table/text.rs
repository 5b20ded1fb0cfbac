//! The table's text format, and the committed table the crate embeds.

use std::sync::OnceLock;

use crate::error::ChanceError;

use super::grid::{Axis, Grid, KappaTable};

/// The committed table, `data/kappa_table.csv` of this crate (inside it, so that the
/// packaged crate carries it).
const BUILTIN: &str = include_str!("../../data/kappa_table.csv");

impl KappaTable {
    /// The committed table, parsed once.
    ///
    /// # Errors
    ///
    /// `ChanceError::Table` if the embedded `data/kappa_table.csv` does not parse (see
    /// `KappaTable::from_text`), which the crate's tests rule out. The first call's result is kept,
    /// so every call returns the same.
    pub fn builtin() -> Result<&'static KappaTable, ChanceError> {
        static TABLE: OnceLock<Result<KappaTable, ChanceError>> = OnceLock::new();
        TABLE
            .get_or_init(|| KappaTable::from_text(BUILTIN))
            .as_ref()
            .map_err(Clone::clone)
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
    ///
    /// # Errors
    ///
    /// `ChanceError::Table` with the 1-based line number (0 for the text as a whole) when an axis
    /// line is out of order, malformed, or has a count below 2 or a step that is not finite or ≤ 0;
    /// a node line does not have 7 fields, has a number that does not parse, a non-finite value, or
    /// a negative `r_star` or `margin`; a node lies outside the grid or is given twice; an axis
    /// line is missing or the node count is not the grid's; or the interpolated values are not
    /// monotone.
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
}
