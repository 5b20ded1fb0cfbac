//! The general case: fixed Gauss–Legendre pieces, each rule chosen from a bound of the
//! piece's integral (see the crate documentation for the layout and the error bound).

use crate::erf::ErfcTable;

use super::frame::{Frame, MAX_BREAKS, UNIT_G, Var, chord_breaks, sort, window};
use super::lengths::{chord_gap, root_product};

/// Break points are placed every `SPACING` standard deviations of both factors.
pub(super) const SPACING: f64 = 3.0;
/// Longest panel in z that the merge of two panels may make (the `SPACING` of the
/// Gaussian factor's break points: no piece spans more than 3 of its deviations).
const MERGE_Z: f64 = 3.0;
/// A panel closer to the disc's edge than this many of its half-widths is integrated in
/// the edge map (u or t), whose branch points are then outside its pieces' ellipses.
const EDGE_HALF_WIDTHS: f64 = 3.0;
/// Longest piece in u: a longer edge panel is split in two.
const U_PANEL: f64 = 1.0;
/// Longest piece in t (across x₂ = 0, where R/s₂ < 8 and the map's distortion over a
/// piece is larger): a longer one is split in two.
const T_PANEL: f64 = 0.5;
/// A piece whose integral is bounded by this is skipped (at most 2·(MAX_BREAKS − 1) = 36
/// pieces: ≤ 3.6e-15).
const SKIP_BOUND: f64 = 1e-16;
/// The Gauss–Legendre rule of a piece: its number of points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Rule {
    G2,
    G4,
    G6,
    G8,
    G10,
    G12,
    G14,
    G16,
}

impl Rule {
    /// Integrand evaluations.
    pub(super) fn points(self) -> usize {
        match self {
            Rule::G2 => 2,
            Rule::G4 => 4,
            Rule::G6 => 6,
            Rule::G8 => 8,
            Rule::G10 => 10,
            Rule::G12 => 12,
            Rule::G14 => 14,
            Rule::G16 => 16,
        }
    }

    /// The first rule of `table` whose limit exceeds the piece's mass bound.
    #[inline]
    fn for_mass(table: &[(f64, Rule)], mass: f64) -> Rule {
        for &(limit, rule) in table {
            if mass < limit {
                return rule;
            }
        }
        Rule::G16
    }
}

/// Rules by the mass bound B of a piece, for pieces in z, in u (one side of an edge) and
/// in t: the rule of the first entry with B below its limit. The limits are those of
/// `bounds::rule_tables_stay_below_their_derived_limits` (the smallest B whose a-priori error bound exceeds
/// 1e-15 + 2e-14·B among the pieces of 8000 random cases), rounded down; the crate docs
/// give the argument and `bounds::slow_every_case_meets_the_quadrature_error_bound` the
/// check.
pub(super) const RULES_Z: [(f64, Rule); 7] = [
    (1.1e-14, Rule::G2),
    (9e-14, Rule::G4),
    (5.9e-12, Rule::G6),
    (2e-10, Rule::G8),
    (7.3e-8, Rule::G10),
    (2.3e-3, Rule::G12),
    (f64::INFINITY, Rule::G14),
];
pub(super) const RULES_U: [(f64, Rule); 8] = [
    (9.5e-15, Rule::G2),
    (6.4e-14, Rule::G4),
    (1.4e-12, Rule::G6),
    (2.4e-10, Rule::G8),
    (1e-8, Rule::G10),
    (6.9e-7, Rule::G12),
    (1.1e-4, Rule::G14),
    (f64::INFINITY, Rule::G16),
];
pub(super) const RULES_T: [(f64, Rule); 7] = [
    (1e-14, Rule::G2),
    (6.8e-13, Rule::G4),
    (1.1e-11, Rule::G6),
    (4.2e-9, Rule::G8),
    (1.9e-6, Rule::G10),
    (1e-3, Rule::G12),
    (f64::INFINITY, Rule::G14),
];

/// ∫ₐᵇ of the integrand in `var` by `rule`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Piece {
    pub(super) var: Var,
    pub(super) a: f64,
    pub(super) b: f64,
    pub(super) rule: Rule,
    /// The bound B of its integral that chose its rule (read by the tests' error bounds).
    #[cfg_attr(not(test), allow(dead_code))]
    pub(super) mass: f64,
}

/// At most two pieces per panel.
#[cfg(test)]
const MAX_PIECES: usize = 2 * MAX_BREAKS;

/// The pieces of [`probability_panels`]: the quadrature's whole plan, for the tests'
/// inspection of every piece.
#[cfg(test)]
pub(super) struct Layout {
    pub(super) frame: Frame,
    pub(super) pieces: [Piece; MAX_PIECES],
    pub(super) len: usize,
}

#[cfg(test)]
impl Layout {
    /// The panel layout of the crate docs, collected; `None` where the window is empty
    /// (P < 4e-12).
    pub(super) fn new(m1: f64, m2: f64, s1: f64, s2: f64, r: f64) -> Option<Self> {
        let fr = Frame::new(m1, m2, s1, s2, r);
        let empty = Piece {
            var: Var::Z,
            a: 0.0,
            b: 0.0,
            rule: Rule::G2,
            mass: 0.0,
        };
        let mut out = Self {
            frame: fr,
            pieces: [empty; MAX_PIECES],
            len: 0,
        };
        plan(&fr, s1, &mut |p| {
            if out.len < MAX_PIECES {
                out.pieces[out.len] = p;
                out.len += 1;
            }
        })
        .then_some(out)
    }

    /// The pieces in use.
    pub(super) fn pieces(&self) -> &[Piece] {
        &self.pieces[..self.len]
    }

    /// ∫ of one piece with the error function `erfc`.
    pub(super) fn piece_value(&self, p: &Piece, erfc: &impl Fn(f64) -> f64) -> f64 {
        piece_value(&self.frame, p, erfc)
    }
}

/// ∫ of one piece with the error function `erfc`.
#[inline(always)]
pub(super) fn piece_value(fr: &Frame, p: &Piece, erfc: &impl Fn(f64) -> f64) -> f64 {
    match p.var {
        Var::Z => rule(p, |z| fr.at_z(z, erfc)),
        Var::UTop => rule(p, |u| fr.at_u(u, true, erfc)),
        Var::UBot => rule(p, |u| fr.at_u(u, false, erfc)),
        Var::T => rule(p, |t| fr.at_t(t, erfc)),
    }
}

/// The panel layout of the crate docs: emits every piece (variable, range, rule, mass
/// bound) to `emit`; false where the window is empty (P < 4e-12).
#[inline(always)]
pub(super) fn plan(fr: &Frame, s1: f64, emit: &mut impl FnMut(Piece)) -> bool {
    let Some((lo, hi)) = window(fr, s1) else {
        return false;
    };
    // Break points: the window's ends, every SPACING in z, and G's rise.
    let mut z = [0.0f64; MAX_BREAKS];
    z[0] = lo;
    z[1] = hi;
    let mut n = 2;
    for k in -2..=2 {
        let p = SPACING * f64::from(k);
        if p > lo && p < hi {
            z[n] = p;
            n += 1;
        }
    }
    chord_breaks(fr, s1, lo, hi, &mut z, &mut n);
    sort(&mut z[..n]);
    // Merge: drop an interior break point where the panels on both sides of it
    // together span at most MERGE_Z in z and SPACING·s₁ in chord length (G's rise
    // is then no steeper than the panels allow anyway). Chord spans from the gaps
    // m₁ − c (the deficit form far from the disc's scale).
    let z_centre = -fr.m2 * fr.inv_s2;
    let mut gap = [0.0f64; MAX_BREAKS];
    for i in 0..n {
        let x2 = fr.m2 + fr.s2 * z[i];
        let c = root_product(
            (fr.dm - fr.s2 * z[i]).max(0.0),
            (fr.dp + fr.s2 * z[i]).max(0.0),
            fr.roots,
        );
        gap[i] = chord_gap(fr.m1, fr.r, x2, c, fr.far);
    }
    let mut kept = 1;
    for i in 1..n - 1 {
        let (za, zb) = (z[kept - 1], z[i + 1]);
        let lowest = if za < z_centre && z_centre < zb {
            fr.m1 - fr.r
        } else {
            gap[kept - 1].min(gap[i + 1])
        };
        // gap = m₁ − c: the merged panel's chord span, or all of it where G = 1.
        let span = gap[kept - 1].max(gap[i + 1]) - lowest;
        let unit = gap[kept - 1].max(gap[i + 1]) <= -UNIT_G * s1;
        if zb - za <= MERGE_Z && (span <= SPACING * s1 || unit) {
            continue;
        }
        z[kept] = z[i];
        gap[kept] = gap[i];
        kept += 1;
    }
    z[kept] = z[n - 1];
    let n = kept + 1;
    // Panels near an edge (within EDGE_HALF_WIDTHS of their half-widths) go to the
    // edge map; their ends are re-derived from the map's coordinates.
    let mut edge = [false; MAX_BREAKS];
    let mut mapped = [false; MAX_BREAKS];
    for i in 1..n {
        let reach = EDGE_HALF_WIDTHS * 0.5 * (z[i] - z[i - 1]);
        if fr.z_top - z[i] < reach || z[i - 1] - fr.z_bot < reach {
            edge[i] = true;
            mapped[i - 1] = true;
            mapped[i] = true;
        }
    }
    let mut side = [0.0f64; MAX_BREAKS];
    let mut u = [0.0f64; MAX_BREAKS];
    for i in 0..n {
        if mapped[i] {
            (z[i], side[i], u[i]) = fr.edge_point(z[i]);
        }
    }
    let table = ErfcTable::get();
    for i in 1..n {
        let (za, zb) = (z[i - 1], z[i]);
        if zb <= za {
            continue;
        }
        if !edge[i] {
            add(fr, table, emit, Var::Z, za, zb, (za, zb), &RULES_Z);
            continue;
        }
        let (sa, sb) = (side[i - 1], side[i]);
        // u falls towards the top edge; a panel across x₂ = 0 is integrated in t.
        let (var, a, b, rules) = if sa != sb {
            (Var::T, u[i - 1] - 1.0, 1.0 - u[i], &RULES_T[..])
        } else if sa > 0.0 {
            (Var::UTop, u[i], u[i - 1], &RULES_U[..])
        } else {
            (Var::UBot, u[i - 1], u[i], &RULES_U[..])
        };
        if b - a > if var == Var::T { T_PANEL } else { U_PANEL } {
            let mid = 0.5 * (a + b);
            let zm = fr.z_of(var, mid);
            // z rises with t and with u on the bottom side, falls with u on the top.
            let (first, second) = if var == Var::UTop {
                ((zm, zb), (za, zm))
            } else {
                ((za, zm), (zm, zb))
            };
            add(fr, table, emit, var, a, mid, first, rules);
            add(fr, table, emit, var, mid, b, second, rules);
        } else {
            add(fr, table, emit, var, a, b, (za, zb), rules);
        }
    }
    true
}

/// Emits ∫ₐᵇ in `var` over the z-range `zr`, with the rule that `rules` gives its mass
/// bound, unless that bound is below [`SKIP_BOUND`].
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn add(
    fr: &Frame,
    table: &ErfcTable,
    emit: &mut impl FnMut(Piece),
    var: Var,
    a: f64,
    b: f64,
    zr: (f64, f64),
    rules: &[(f64, Rule)],
) {
    let mass = fr.mass(table, zr.0, zr.1);
    if mass > SKIP_BOUND {
        emit(Piece {
            var,
            a,
            b,
            rule: Rule::for_mass(rules, mass),
            mass,
        });
    }
}

/// The piece's rule applied to `f`.
#[inline(always)]
fn rule(p: &Piece, f: impl Fn(f64) -> f64) -> f64 {
    use super::gauss::*;
    match p.rule {
        Rule::G2 => gauss(&f, p.a, p.b, &X2, &W2),
        Rule::G4 => gauss(&f, p.a, p.b, &X4, &W4),
        Rule::G6 => gauss(&f, p.a, p.b, &X6, &W6),
        Rule::G8 => gauss(&f, p.a, p.b, &X8, &W8),
        Rule::G10 => gauss(&f, p.a, p.b, &X10, &W10),
        Rule::G12 => gauss(&f, p.a, p.b, &X12, &W12),
        Rule::G14 => gauss(&f, p.a, p.b, &X14, &W14),
        Rule::G16 => gauss(&f, p.a, p.b, &X16, &W16),
    }
}

/// The general-case quadrature with fixed Gauss–Legendre panels (see the crate docs for
/// the layout and the error bound): (probability, integrand evaluations).
pub(super) fn probability_panels(m1: f64, m2: f64, s1: f64, s2: f64, r: f64) -> (f64, usize) {
    let fr = Frame::new(m1, m2, s1, s2, r);
    let table = ErfcTable::get();
    let erfc = |x: f64| table.erfc(x);
    let (mut sum, mut evaluations) = (0.0, 0);
    plan(&fr, s1, &mut |p| {
        sum += piece_value(&fr, &p, &erfc);
        evaluations += p.rule.points();
    });
    (sum.clamp(0.0, 1.0), evaluations)
}
