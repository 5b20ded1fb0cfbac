//! The geometry of the integral in the eigenframe: the standardised coordinate z of the
//! minor axis, the edge maps in u and t, the integrand in each, the window outside which
//! the integrand is negligible, and the break points of G's rise.

use crate::erf::norm_pdf;
use crate::erf::{ErfcTable, TABLE_END};

use super::lengths::{FAR_RATIO, chord_gap, root_product};

/// Half-width of the integration windows in standard deviations. The mass of a standard
/// normal beyond it is Φ(−8) = 6.2e-16, so truncating three such tails costs < 2e-15
/// (at 7.5 it cost 6.4e-14 where P ≈ 1, the largest error against the reference values).
pub(super) const WINDOW_SIGMAS: f64 = 8.0;

/// The most break points of a panel layout: the window's two ends, five of the Gaussian
/// factor and two for each chord length of [`CHORD_STEPS`].
pub(super) const MAX_BREAKS: usize = 7 + 2 * CHORD_STEPS.len();

/// The geometry of the integral in the standardised coordinate z = (x₂ − m₂)/s₂ of the
/// minor axis, and its integrand in z and in the edge maps (see the crate docs).
///
/// Every quadrature node is a z, a u or a t, never an absolute x₂: z carries the
/// Gaussian factor without loss however large m₂/s₂ is, and R ∓ x₂ = (R ∓ m₂) ∓ s₂z
/// keeps the digits of s₂z.
#[derive(Clone, Copy)]
pub(super) struct Frame {
    pub(super) m1: f64,
    pub(super) m2: f64,
    pub(super) s2: f64,
    pub(super) inv_s2: f64,
    pub(super) k1: f64,
    pub(super) r: f64,
    /// R − m₂ (exact where m₂ ∈ [R/2, 2R], by Sterbenz's lemma) and R + m₂.
    pub(super) dm: f64,
    pub(super) dp: f64,
    /// z of the disc's edges x₂ = R and x₂ = −R.
    pub(super) z_top: f64,
    pub(super) z_bot: f64,
    /// R/s₂ (finite wherever an edge map is used: see [`Frame::edge_point`]).
    pub(super) r_s2: f64,
    /// R > `FAR_RATIO`·s₁: m₁ − chord through [`chord_gap`]'s deficit form.
    pub(super) far: bool,
    /// √(pq) as √p·√q: lengths whose squares could over- or underflow.
    pub(super) roots: bool,
}

impl Frame {
    pub(super) fn new(m1: f64, m2: f64, s1: f64, s2: f64, r: f64) -> Self {
        let far = r > FAR_RATIO * s1;
        // Squares of lengths over R ≈ 1e140 or under 1e-140 would over- or underflow.
        let roots = far || !(1e-140..=1e140).contains(&r);
        let inv_s2 = 1.0 / s2;
        let (dm, dp) = (r - m2, r + m2);
        Self {
            m1,
            m2,
            s2,
            inv_s2,
            k1: std::f64::consts::FRAC_1_SQRT_2 / s1,
            r,
            dm,
            dp,
            z_top: dm * inv_s2,
            z_bot: -dp * inv_s2,
            r_s2: r * inv_s2,
            far,
            roots,
        }
    }

    /// G(c) = ½[erfc((m₁ − c)k₁) − erfc((m₁ + c)k₁)] for the chord half-length c at x₂
    /// (x₂ for the deficit form of m₁ − c only). A term whose argument is ≥ 6 is below
    /// erfc(6)/2 = 1.1e-17 and is not evaluated (≤ 2.2e-17 on G, so on P: the Gaussian
    /// factor integrates to ≤ 1).
    #[inline(always)]
    pub(super) fn g(&self, chord: f64, x2: f64, erfc: &impl Fn(f64) -> f64) -> f64 {
        let a = chord_gap(self.m1, self.r, x2, chord, self.far) * self.k1;
        if a >= TABLE_END {
            return 0.0;
        }
        let b = (self.m1 + chord) * self.k1;
        let far_term = if b >= TABLE_END { 0.0 } else { erfc(b) };
        0.5 * (erfc(a) - far_term)
    }

    /// φ(z)·G(c(z)): the integrand in z.
    #[inline(always)]
    pub(super) fn at_z(&self, z: f64, erfc: &impl Fn(f64) -> f64) -> f64 {
        let x2 = self.m2 + self.s2 * z;
        // R − x₂ and R + x₂ from the mean's distances to the edges (≥ 0 but for rounding).
        let (rm, rp) = (self.dm - self.s2 * z, self.dp + self.s2 * z);
        let chord = root_product(rm.max(0.0), rp.max(0.0), self.roots);
        norm_pdf(z) * self.g(chord, x2, erfc)
    }

    /// The integrand in u = 1 − |t| of the map x₂ = R·t(3 − t²)/2 on the side x₂ ≥ 0
    /// (`top`) or x₂ ≤ 0: R ∓ x₂ = R·u²(3 − u)/2, the chord R·u(2 − u)√((1 + u)(3 − u))/2
    /// and |dz/du| = (R/s₂)·3u(2 − u)/2, all without cancellation next to the edge u = 0.
    #[inline(always)]
    pub(super) fn at_u(&self, u: f64, top: bool, erfc: &impl Fn(f64) -> f64) -> f64 {
        let e = 0.5 * u * u * (3.0 - u);
        let w = u * (2.0 - u);
        let z = if top {
            self.z_top - self.r_s2 * e
        } else {
            self.z_bot + self.r_s2 * e
        };
        let chord = 0.5 * self.r * w * ((1.0 + u) * (3.0 - u)).sqrt();
        let x2 = self.r - self.r * e;
        1.5 * self.r_s2 * w * norm_pdf(z) * self.g(chord, x2, erfc)
    }

    /// The integrand in t itself, for a piece that crosses x₂ = 0 (there R/s₂ < 8, so
    /// z = (x₂(t) − m₂)/s₂ loses nothing): chord R(1 − t²)√(4 − t²)/2,
    /// dz/dt = (R/s₂)·3(1 − t²)/2.
    #[inline(always)]
    pub(super) fn at_t(&self, t: f64, erfc: &impl Fn(f64) -> f64) -> f64 {
        let w = 1.0 - t * t;
        let x2 = 0.5 * self.r * t * (3.0 - t * t);
        let z = (x2 - self.m2) * self.inv_s2;
        let chord = 0.5 * self.r * w * (4.0 - t * t).sqrt();
        1.5 * self.r_s2 * w * norm_pdf(z) * self.g(chord, x2, erfc)
    }

    /// A bound of ∫ φ(z)·G(c(z)) over [za, zb]: the largest Gaussian density on it times
    /// its width, times the largest G (G grows with the chord, largest nearest x₂ = 0).
    #[inline(always)]
    pub(super) fn mass(&self, table: &ErfcTable, za: f64, zb: f64) -> f64 {
        let dist = if za > 0.0 {
            za
        } else if zb < 0.0 {
            -zb
        } else {
            0.0
        };
        let (xa, xb) = (self.m2 + self.s2 * za, self.m2 + self.s2 * zb);
        let (x_in, rm, rp) = if xa > 0.0 {
            (xa, self.dm - self.s2 * za, self.dp + self.s2 * za)
        } else if xb < 0.0 {
            (-xb, self.dp + self.s2 * zb, self.dm - self.s2 * zb)
        } else {
            (0.0, self.r, self.r)
        };
        let c_max = root_product(rm.max(0.0), rp.max(0.0), self.roots);
        let gap = chord_gap(self.m1, self.r, x_in, c_max, self.far);
        norm_pdf(dist) * (zb - za) * 0.5 * table.erfc(gap * self.k1)
    }

    /// z at the point `v` of an edge piece's variable.
    #[inline]
    pub(super) fn z_of(&self, var: Var, v: f64) -> f64 {
        let e = 0.5 * v * v * (3.0 - v);
        match var {
            Var::Z => v,
            Var::UTop => self.z_top - self.r_s2 * e,
            Var::UBot => self.z_bot + self.r_s2 * e,
            Var::T => (0.5 * self.r * v * (3.0 - v * v) - self.m2) * self.inv_s2,
        }
    }

    /// The edge map's coordinates (side ±1, u) of the point z, and z re-derived from
    /// them, so that the panels on both sides of a break point meet exactly.
    ///
    /// Only points within 8 of an edge in z, or with R/s₂ < 8, are mapped by the
    /// panels (at most 3 wide, and an edge panel is within 1.5 widths of its edge), so
    /// R/s₂ is finite there and z = z_edge ∓ (R/s₂)·u²(3 − u)/2 is a difference of terms
    /// below 8 + 8 in size: its rounding is ~1e-15 in z.
    #[inline]
    pub(super) fn edge_point(&self, z: f64) -> (f64, f64, f64) {
        let x2 = self.m2 + self.s2 * z;
        let (side, rest) = if x2 >= 0.0 {
            (1.0, self.dm - self.s2 * z)
        } else {
            (-1.0, self.dp + self.s2 * z)
        };
        let u = invert_edge_map((rest / self.r).clamp(0.0, 1.0));
        let e = 0.5 * u * u * (3.0 - u);
        let z = if side > 0.0 {
            self.z_top - self.r_s2 * e
        } else {
            self.z_bot + self.r_s2 * e
        };
        (z, side, u)
    }
}

/// The u ∈ [0, 1] with u²(3 − u)/2 ≈ e for e ∈ [0, 1]: the series u ≈ y + y²/6 + 5y³/72,
/// y = √(2e/3) (relative error < 4 % at e = 1), then two Newton steps (the function is
/// convex on [0, 1]: < 1e-5 relative, test
/// `the_edge_map_inverse_is_accurate_enough_to_only_move_break_points`). The callers
/// re-derive z from u, so this only moves break points: a window end at |z| = 8 by
/// < 2e-5·15 = 3e-4, where the density is 2.4e-13: < 1e-16 of mass.
#[inline]
pub(super) fn invert_edge_map(e: f64) -> f64 {
    let y = (e * (2.0 / 3.0)).sqrt();
    if y == 0.0 {
        return 0.0;
    }
    let mut u = y * (1.0 + y * (1.0 / 6.0 + y * (5.0 / 72.0)));
    for _ in 0..2 {
        u -= (0.5 * u * u * (3.0 - u) - e) / (1.5 * u * (2.0 - u));
    }
    u.clamp(0.0, 1.0)
}

/// The window of the integral in z: the Gaussian factor's |z| ≤ 8 and the chords
/// √(R² − x₂²) ≥ m₁ − 8s₁ (G is below Φ(−8) elsewhere); `None` if it is empty.
#[inline]
pub(super) fn window(fr: &Frame, s1: f64) -> Option<(f64, f64)> {
    let (l, m1, r) = (WINDOW_SIGMAS, fr.m1, fr.r);
    let t0 = m1 - l * s1;
    // Far from the disc's scale, R − t₀ = L s₁ − (m₁ − R) keeps the digits that
    // m₁ − L s₁ rounds away.
    let r_minus_t0 = if fr.far { l * s1 - (m1 - r) } else { r - t0 };
    if r_minus_t0 <= 0.0 {
        return None;
    }
    let (lo, hi) = if t0 <= 0.0 {
        (fr.z_bot.max(-l), fr.z_top.min(l))
    } else {
        let xmax = root_product(r_minus_t0, r + t0, fr.roots);
        (
            (-(xmax + fr.m2) * fr.inv_s2).max(-l),
            ((xmax - fr.m2) * fr.inv_s2).min(l),
        )
    };
    (lo < hi).then_some((lo, hi))
}

/// The chord lengths at which G's rise is broken up, in units of s₁ above m₁: every
/// `SPACING` from −6 to 9 (G from Φ(−6) to 1 − Φ(−9)). Beyond m₁ + [`UNIT_G`]·s₁ the
/// computed G is exactly 1, so the integrand is the Gaussian factor alone there,
/// whatever G's continuation off the real line does.
pub(super) const CHORD_STEPS: [f64; 6] = [-6.0, -3.0, 0.0, 3.0, 6.0, 9.0];

/// Chords above m₁ + `UNIT_G`·s₁ have G = 1 exactly: both erfc arguments are then past
/// ±8.5/√2 = ±6.01, where the table returns 0 and 2 (the break point at 9 leaves room
/// for rounding).
pub(super) const UNIT_G: f64 = 8.5;

/// Appends to `pts` the z in (lo, hi) where the chord is m₁ + k·s₁ for k in
/// [`CHORD_STEPS`], on both sides of the centre.
pub(super) fn chord_breaks(
    fr: &Frame,
    s1: f64,
    lo: f64,
    hi: f64,
    pts: &mut [f64; MAX_BREAKS],
    n: &mut usize,
) {
    for k in CHORD_STEPS {
        let step = k * s1;
        let c = fr.m1 + step;
        let r_minus_c = if fr.far {
            (fr.r - fr.m1) - step
        } else {
            fr.r - c
        };
        if c > 0.0 && r_minus_c > 0.0 {
            let x = root_product(r_minus_c, fr.r + c, fr.roots);
            for p in [(x - fr.m2) * fr.inv_s2, -(x + fr.m2) * fr.inv_s2] {
                if p > lo && p < hi && *n < MAX_BREAKS {
                    pts[*n] = p;
                    *n += 1;
                }
            }
        }
    }
}

/// Insertion sort (at most [`MAX_BREAKS`] points).
pub(super) fn sort(pts: &mut [f64]) {
    for i in 1..pts.len() {
        let mut j = i;
        while j > 0 && pts[j - 1] > pts[j] {
            pts.swap(j - 1, j);
            j -= 1;
        }
    }
}

/// The variable of a piece of the integral.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Var {
    /// z = (x₂ − m₂)/s₂.
    Z,
    /// u = 1 − t of the t-map on the side x₂ ≥ 0.
    UTop,
    /// u = 1 + t on the side x₂ ≤ 0.
    UBot,
    /// t itself (a piece across x₂ = 0).
    T,
}
