//! The table's construction from the exact probability: exact roots at the nodes, the
//! certified margins of the cells, and the monotone envelope.

use std::sync::atomic::{AtomicUsize, Ordering};

use crate::kappa::{exact_radius_normalised, probability_on_ellipse};

use super::grid::{Axis, Grid, KappaTable, to_y};

/// Safety factor on the largest interpolation error found at a cell's check points.
pub const MARGIN_FACTOR: f64 = 1.25;
/// Added to every cell's margin (in units of y).
pub const MARGIN_FLOOR: f64 = 1e-6;

impl KappaTable {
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
}

/// A solved point of the doubled grid: (job index, (y, r*)).
type Solved = (usize, (f64, f64));
