//! The slow, adaptive cross-check of the fixed panels (tests only): the same integral in
//! the same coordinates by adaptive Gauss–Kronrod quadrature with fdlibm's rational
//! erfc instead of the table.

use crate::quad::{Quad, integrate};

use super::frame::{Frame, MAX_BREAKS, chord_breaks, sort, window};

/// Target of the summed Gauss–Kronrod error estimates (the adaptive cross-check).
pub(super) const QUADRATURE_TOL: f64 = 1e-10;

/// The slow, adaptive cross-check of [`probability_panels`] (same integral, same
/// coordinates, fdlibm's rational erfc instead of the table), with its diagnostics.
///
/// Within 16 s₂ of an edge x₂ = ±R the variable is u of the t-map (which removes the
/// chord's square-root branch point), elsewhere z; where both edge regions overlap
/// (R/s₂ < 16) they meet at x₂ = 0. Break points at z = ±2, ±4.5 and at G's rise.
pub(super) fn probability_quadrature(m1: f64, m2: f64, s1: f64, s2: f64, r: f64) -> Quad {
    probability_quadrature_tol(m1, m2, s1, s2, r, QUADRATURE_TOL)
}

pub(super) fn probability_quadrature_tol(
    m1: f64,
    m2: f64,
    s1: f64,
    s2: f64,
    r: f64,
    tol: f64,
) -> Quad {
    let mut out = Quad {
        value: 0.0,
        error: 0.0,
        evaluations: 0,
    };
    let fr = Frame::new(m1, m2, s1, s2, r);
    let Some((lo, hi)) = window(&fr, s1) else {
        return out;
    };
    let erfc = crate::erf::erfc;
    // Where the edge regions [z_bot, z_bot + E] and [z_top − E, z_top] begin and end.
    let e = CHECK_EDGE_SIGMAS;
    let (mut bot_end, mut top_start) = (lo, hi);
    if lo < fr.z_bot + e {
        bot_end = (fr.z_bot + e).min(hi);
    }
    if hi > fr.z_top - e {
        top_start = (fr.z_top - e).max(lo);
    }
    if bot_end > top_start {
        bot_end = (-fr.m2 * fr.inv_s2).clamp(lo, hi);
        top_start = bot_end;
    }
    // Region boundaries through the edge map, so that the regions meet exactly: z for
    // the middle region and u for the edge region, from one inversion.
    let (mut u_bot_end, mut u_top_start) = (0.0, 0.0);
    if bot_end > lo {
        (bot_end, _, u_bot_end) = fr.edge_point(bot_end);
    }
    if top_start < hi {
        (top_start, _, u_top_start) = fr.edge_point(top_start);
    }
    let mut all = [0.0f64; MAX_BREAKS];
    let mut n = 0;
    for p in [-4.5, -2.0, 2.0, 4.5] {
        if p > lo && p < hi {
            all[n] = p;
            n += 1;
        }
    }
    chord_breaks(&fr, s1, lo, hi, &mut all, &mut n);
    let inner = &all[..n];
    let mut add = |q: Quad| {
        out.value += q.value;
        out.error += q.error;
        out.evaluations += q.evaluations;
    };
    // The region [a, b] in z as break points in its variable; `ends` are the variable's
    // values at a and b.
    let region = |a: f64,
                  b: f64,
                  ends: (f64, f64),
                  map: &dyn Fn(f64) -> f64,
                  pts: &mut [f64; MAX_BREAKS + 2]| {
        let mut k = 0;
        pts[k] = ends.0;
        k += 1;
        pts[k] = ends.1;
        k += 1;
        for &p in inner {
            if p > a && p < b {
                pts[k] = map(p);
                k += 1;
            }
        }
        sort(&mut pts[..k]);
        k
    };
    let mut pts = [0.0f64; MAX_BREAKS + 2];
    let to_u = |z: f64| fr.edge_point(z).2;
    if bot_end > lo {
        let k = region(lo, bot_end, (to_u(lo), u_bot_end), &to_u, &mut pts);
        add(integrate(
            |u| fr.at_u(u, false, &erfc),
            &pts[..k],
            tol / 3.0,
        ));
    }
    if top_start > bot_end {
        let k = region(bot_end, top_start, (bot_end, top_start), &|z| z, &mut pts);
        add(integrate(|z| fr.at_z(z, &erfc), &pts[..k], tol / 3.0));
    }
    if hi > top_start {
        let k = region(top_start, hi, (u_top_start, to_u(hi)), &to_u, &mut pts);
        add(integrate(|u| fr.at_u(u, true, &erfc), &pts[..k], tol / 3.0));
    }
    out.value = out.value.clamp(0.0, 1.0);
    out
}

/// Half-width in z of the edge regions of the adaptive cross-check.
const CHECK_EDGE_SIGMAS: f64 = 16.0;
