//! The a-priori error bound of every quadrature piece (Gauss–Legendre remainder as a
//! contour integral), the random cases of the rule tables, and their tests.

use super::frame::*;
use super::lengths::*;
use super::panels::*;
use super::*;
use crate::erf::{ErfcTable, FRAC_1_SQRT_2PI, norm_cdf};

/// A complex number (only what the bounds need).
#[derive(Clone, Copy, Debug)]
pub(crate) struct C {
    pub re: f64,
    pub im: f64,
}

impl C {
    pub fn new(re: f64, im: f64) -> Self {
        Self { re, im }
    }
    pub fn r(re: f64) -> Self {
        Self { re, im: 0.0 }
    }
    pub fn add(self, o: C) -> C {
        C::new(self.re + o.re, self.im + o.im)
    }
    pub fn sub(self, o: C) -> C {
        C::new(self.re - o.re, self.im - o.im)
    }
    pub fn mul(self, o: C) -> C {
        C::new(
            self.re * o.re - self.im * o.im,
            self.re * o.im + self.im * o.re,
        )
    }
    pub fn div(self, o: C) -> C {
        let d = o.re * o.re + o.im * o.im;
        C::new(
            (self.re * o.re + self.im * o.im) / d,
            (self.im * o.re - self.re * o.im) / d,
        )
    }
    pub fn scale(self, k: f64) -> C {
        C::new(self.re * k, self.im * k)
    }
    pub fn abs(self) -> f64 {
        self.re.hypot(self.im)
    }
    pub fn ln(self) -> C {
        C::new(self.abs().ln(), self.im.atan2(self.re))
    }
    /// The principal square root.
    pub fn sqrt(self) -> C {
        let m = self.abs();
        let re = (0.5 * (m + self.re)).max(0.0).sqrt();
        let im = (0.5 * (m - self.re)).max(0.0).sqrt();
        C::new(re, if self.im < 0.0 { -im } else { im })
    }
}

/// |φ(z)| = φ(Re z)·e^{(Im z)²/2}.
fn phi_abs(z: C) -> f64 {
    FRAC_1_SQRT_2PI * (-0.5 * (z.re * z.re - z.im * z.im)).exp()
}

/// An upper bound of |G(c)| at complex c: with w = x + iy,
/// |Φ(w) − Φ(x)| = |∫₀^y φ(x + iη) dη| ≤ φ(x)|y|e^{y²/2}.
fn g_abs(fr: &Frame, c: C) -> f64 {
    let s1 = std::f64::consts::FRAC_1_SQRT_2 / fr.k1;
    let (x1, x2) = ((c.re - fr.m1) / s1, (-c.re - fr.m1) / s1);
    let y = (c.im / s1).abs();
    let real = norm_cdf(x1) - norm_cdf(x2);
    // φ(x)e^{y²/2} as one exponential: each factor alone may over- or underflow.
    let grow = |x: f64| FRAC_1_SQRT_2PI * (0.5 * (y * y - x * x)).exp();
    real.abs() + (grow(x1) + grow(x2)) * y
}

/// An upper bound of the integrand's modulus at the complex point v of `var`, with
/// G's continuation, or with G ≡ 1 (`unit`: the piece's chords are all above
/// m₁ + 8.5s₁, where the computed G is exactly 1).
pub(crate) fn f_abs(fr: &Frame, var: Var, v: C, unit: bool) -> f64 {
    let g_abs = |fr: &Frame, c: C| if unit { 1.0 } else { g_abs(fr, c) };
    let (one, three) = (C::r(1.0), C::r(3.0));
    match var {
        Var::Z => {
            let s2z = v.scale(fr.s2);
            let c = C::r(fr.dm).sub(s2z).mul(C::r(fr.dp).add(s2z)).sqrt();
            phi_abs(v) * g_abs(fr, c)
        }
        Var::UTop | Var::UBot => {
            let e = v.mul(v).mul(three.sub(v)).scale(0.5);
            let w = v.mul(C::r(2.0).sub(v));
            let z = if var == Var::UTop {
                C::r(fr.z_top).sub(e.scale(fr.r_s2))
            } else {
                C::r(fr.z_bot).add(e.scale(fr.r_s2))
            };
            let c = w.mul(one.add(v).mul(three.sub(v)).sqrt()).scale(0.5 * fr.r);
            w.scale(1.5 * fr.r_s2).abs() * phi_abs(z) * g_abs(fr, c)
        }
        Var::T => {
            let w = one.sub(v.mul(v));
            let x2 = v.mul(three.sub(v.mul(v))).scale(0.5 * fr.r);
            let z = x2.sub(C::r(fr.m2)).scale(fr.inv_s2);
            let c = w.mul(C::r(4.0).sub(v.mul(v)).sqrt()).scale(0.5 * fr.r);
            w.scale(1.5 * fr.r_s2).abs() * phi_abs(z) * g_abs(fr, c)
        }
    }
}

/// The production rules' point counts.
pub(crate) const NS: [usize; 8] = [2, 4, 6, 8, 10, 12, 14, 16];
const RULES: [Rule; 8] = [
    Rule::G2,
    Rule::G4,
    Rule::G6,
    Rule::G8,
    Rule::G10,
    Rule::G12,
    Rule::G14,
    Rule::G16,
];
const NMAX: usize = 16;

/// The n-point rule's nodes and weights on [−1, 1].
pub(crate) fn rule_nodes(n: usize) -> (Vec<f64>, Vec<f64>) {
    use gauss::*;
    let (x, w): (&[f64], &[f64]) = match n {
        2 => (&X2, &W2),
        4 => (&X4, &W4),
        6 => (&X6, &W6),
        8 => (&X8, &W8),
        10 => (&X10, &W10),
        12 => (&X12, &W12),
        14 => (&X14, &W14),
        16 => (&X16, &W16),
        _ => panic!("no {n}-point rule"),
    };
    let xs = x
        .iter()
        .rev()
        .map(|x| -x)
        .chain(x.iter().copied())
        .collect();
    let ws = w.iter().rev().chain(w.iter()).copied().collect();
    (xs, ws)
}

/// Kₙ(z) = 2Qₙ(z)/Pₙ(z) for n = 0..=NMAX at z ∉ [−1, 1], the kernel of the
/// Gauss–Legendre remainder Eₙ(f) = (1/2πi)∮ Kₙ(z)f(z)dz (Gautschi & Varga 1983): Pₙ by
/// its forward recurrence, Qₙ by Miller's backward recurrence normalised by
/// Q₀ = ½ln((z + 1)/(z − 1)).
pub(crate) fn kernels(z: C) -> [C; NMAX + 1] {
    let one = C::r(1.0);
    let mut p = [C::r(0.0); NMAX + 1];
    p[0] = one;
    p[1] = z;
    for k in 1..NMAX {
        p[k + 1] = z
            .mul(p[k])
            .scale((2 * k + 1) as f64)
            .sub(p[k - 1].scale(k as f64))
            .scale(1.0 / (k + 1) as f64);
    }
    // Qₙ falls like ζ^{−n}, |ζ| = |z + √(z² − 1)|: start far enough above NMAX.
    let zeta = z.add(z.mul(z).sub(one).sqrt());
    let rz = zeta.abs().max(1.0 / zeta.abs());
    let top = NMAX + ((40.0 / rz.ln().max(1e-3)) as usize).clamp(20, 40_000);
    let mut q = [C::r(0.0); NMAX + 1];
    let (mut above, mut here) = (C::r(0.0), C::r(1e-30));
    for k in (1..=top).rev() {
        let below = z
            .mul(here)
            .scale((2 * k + 1) as f64)
            .sub(above.scale((k + 1) as f64))
            .scale(1.0 / k as f64);
        above = here;
        here = below;
        if k - 1 <= NMAX {
            q[k - 1] = here;
        }
        if here.abs() > 1e100 {
            here = here.scale(1e-100);
            above = above.scale(1e-100);
            for v in q.iter_mut() {
                *v = v.scale(1e-100);
            }
        }
    }
    let norm = z.add(one).div(z.sub(one)).ln().scale(0.5).div(q[0]);
    let mut out = [C::r(0.0); NMAX + 1];
    for n in 0..=NMAX {
        out[n] = q[n].mul(norm).scale(2.0).div(p[n]);
    }
    out
}

/// Samples of the contours ∂E_ρ (ρ from 1.02 by factors 1.1 to 2000) and the weights
/// |Kₙ(s)||ds/dθ|/SAMPLES of the periodic trapezoidal rule on them.
const SAMPLES: usize = 192;
struct Contours {
    rho: Vec<f64>,
    pts: Vec<Vec<C>>,
    w: Vec<Vec<[f64; NS.len()]>>,
}

fn contours() -> &'static Contours {
    static T: std::sync::OnceLock<Contours> = std::sync::OnceLock::new();
    T.get_or_init(|| {
        let mut t = Contours {
            rho: vec![],
            pts: vec![],
            w: vec![],
        };
        let mut rho: f64 = 1.02;
        while rho < 2e3 {
            let (ax, bx) = (0.5 * (rho + 1.0 / rho), 0.5 * (rho - 1.0 / rho));
            let (mut pts, mut w) = (vec![], vec![]);
            for k in 0..SAMPLES {
                let th = 2.0 * std::f64::consts::PI * (k as f64 + 0.5) / SAMPLES as f64;
                let s = C::new(ax * th.cos(), bx * th.sin());
                let ds = C::new(-ax * th.sin(), bx * th.cos()).abs();
                let kn = kernels(s);
                let mut row = [0.0; NS.len()];
                for (r, &n) in row.iter_mut().zip(&NS) {
                    *r = kn[n].abs() * ds / SAMPLES as f64;
                }
                pts.push(s);
                w.push(row);
            }
            t.rho.push(rho);
            t.pts.push(pts);
            t.w.push(w);
            rho *= 1.1;
        }
        t
    })
}

/// |Eₙ| ≤ (h/2π)∮_{∂E_ρ}|Kₙ(s)|·|f(c + hs)|·|ds| for every ellipse E_ρ (foci ±1) whose
/// image avoids the integrand's singular points, minimised over the ρ grid, for each
/// rule of [`NS`].
pub(crate) fn piece_bounds(fr: &Frame, p: &Piece) -> [f64; NS.len()] {
    let t = contours();
    let (c, h) = (0.5 * (p.a + p.b), 0.5 * (p.b - p.a));
    // The chord's square-root branch points: x₂ = ±R in z, u = −1, 3 and t = ±2.
    let singular = match p.var {
        Var::Z => [fr.z_top, fr.z_bot],
        Var::UTop | Var::UBot => [-1.0, 3.0],
        Var::T => [-2.0, 2.0],
    };
    let mut rho_max = f64::INFINITY;
    for s in singular {
        if s.is_finite() {
            let q = ((s - c) / h).abs();
            if q <= 1.0 {
                return [f64::INFINITY; NS.len()];
            }
            rho_max = rho_max.min(q + (q * q - 1.0).sqrt());
        }
    }
    let unit = unit_g(fr, p);
    let mut best = [f64::INFINITY; NS.len()];
    for j in 0..t.rho.len() {
        if t.rho[j] >= rho_max {
            break;
        }
        let mut acc = [0.0; NS.len()];
        for (s, w) in t.pts[j].iter().zip(&t.w[j]) {
            let fa = f_abs(fr, p.var, C::new(c + h * s.re, h * s.im), unit);
            for (a, w) in acc.iter_mut().zip(w) {
                *a += w * fa;
            }
        }
        for (b, a) in best.iter_mut().zip(&acc) {
            if (h * a).is_finite() {
                *b = b.min(h * a);
            }
        }
    }
    best
}

/// Whether the computed G is 1 on the whole piece: its shortest chord (at one of its
/// ends: the chord is unimodal in x₂) is above m₁ + 8.5s₁.
pub(crate) fn unit_g(fr: &Frame, p: &Piece) -> bool {
    let s1 = std::f64::consts::FRAC_1_SQRT_2 / fr.k1;
    [p.a, p.b].iter().all(|&v| {
        let z = fr.z_of(p.var, v);
        let x2 = fr.m2 + fr.s2 * z;
        let c = root_product(
            (fr.dm - fr.s2 * z).max(0.0),
            (fr.dp + fr.s2 * z).max(0.0),
            fr.roots,
        );
        chord_gap(fr.m1, fr.r, x2, c, fr.far) <= -UNIT_G * s1
    })
}

/// The bound of the rule a piece uses.
pub(crate) fn piece_bound(fr: &Frame, p: &Piece) -> f64 {
    let k = RULES
        .iter()
        .position(|&r| r == p.rule)
        .expect("a production rule");
    piece_bounds(fr, p)[k]
}

/// The exact integral of a piece (adaptive Gauss–Kronrod at 1e-18, fdlibm's erfc).
pub(crate) fn piece_exact(fr: &Frame, p: &Piece) -> f64 {
    let erfc = crate::erf::erfc;
    let f = |v: f64| match p.var {
        Var::Z => fr.at_z(v, &erfc),
        Var::UTop => fr.at_u(v, true, &erfc),
        Var::UBot => fr.at_u(v, false, &erfc),
        Var::T => fr.at_t(v, &erfc),
    };
    crate::quad::integrate(f, &[p.a, p.b], 1e-18).value
}

/// A random eigenframe case (m₁, m₂, s₂, R) with s₁ = 1: axis ratios 1 to 1e-9, R
/// from 0.02 to 200 with offsets near the disc, a tenth of them on each axis, and one
/// case in eight far from the disc's scale (R to 1e8, ‖d‖ within 8 of R).
pub(crate) fn random_case(rng: &mut rand_chacha::ChaCha8Rng, i: usize) -> (f64, f64, f64, f64) {
    use rand::Rng;
    let s2 = match i % 4 {
        0 => 10f64.powf(-3.0 * rng.random::<f64>()),
        1 => 10f64.powf(-0.5 * rng.random::<f64>()),
        2 => 10f64.powf(-9.0 * rng.random::<f64>()),
        _ => 0.5 + 0.5 * rng.random::<f64>(),
    };
    if i % 8 == 7 {
        let r = 10f64.powf(2.0 + 6.0 * rng.random::<f64>());
        let dist = r + 16.0 * (rng.random::<f64>() - 0.5);
        let psi = std::f64::consts::FRAC_PI_2 * rng.random::<f64>();
        return (dist * psi.cos(), dist * psi.sin(), s2, r);
    }
    let r = 10f64.powf(-1.7 + 4.0 * rng.random::<f64>());
    let near = |rng: &mut rand_chacha::ChaCha8Rng| {
        if rng.random::<f64>() < 0.3 { 0.1 } else { 1.0 }
    };
    let m1 = rng.random::<f64>() * 1.2 * (r + 8.0) * near(rng);
    let m2 = rng.random::<f64>() * 1.2 * (r + 8.0 * s2) * near(rng);
    match (i / 4) % 10 {
        0 => (m1, 0.0, s2, r),
        1 => (0.0, m2, s2, r),
        _ => (m1, m2, s2, r),
    }
}

/// The per-piece budget the rule tables were derived for: 1e-15 + 2e-14·B (until
/// 2026-12 it was 2.5e-13 + 5e-12·B, which left errors of 1.6e-13 against the reference
/// values).
fn budget(mass: f64) -> f64 {
    1e-15 + 2e-14 * mass
}

/// The rule tables (`RULES_Z`, `RULES_U`, `RULES_T`) against their derivation: for each
/// class and rule, the smallest mass bound B among the pieces of random cases (seed 11)
/// whose error bound with that rule exceeds [`budget`]; every table threshold must lie
/// below it. The tables were derived from 8000 cases and rounded down; the test runs the
/// first 1500 of the same sequence (a smaller sample can only raise the limits), and
/// `THAUS_DERIVE_RULES=1 cargo test -p thaus-chance --lib rule_tables -- --nocapture`
/// runs all 8000 and prints the limits, to regenerate the tables (≈ 1 min).
#[test]
fn rule_tables_stay_below_their_derived_limits() {
    use rand::SeedableRng;
    let derive = std::env::var_os("THAUS_DERIVE_RULES").is_some();
    let cases = if derive { 8000 } else { 1500 };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut limit = [[f64::INFINITY; NS.len()]; 3];
    for i in 0..cases {
        let (m1, m2, s2, r) = random_case(&mut rng, i);
        let Some(l) = Layout::new(m1, m2, 1.0, s2, r) else {
            continue;
        };
        for p in l.pieces() {
            let b = piece_bounds(&l.frame, p);
            let class = match p.var {
                Var::Z => 0,
                Var::UTop | Var::UBot => 1,
                Var::T => 2,
            };
            for (k, &bk) in b.iter().enumerate() {
                if bk > budget(p.mass) {
                    limit[class][k] = limit[class][k].min(p.mass);
                }
            }
        }
    }
    if derive {
        eprintln!("rule:  {}", NS.map(|n| format!("{n:>9}")).join(" "));
        for (class, name) in ["Z", "U", "T"].iter().enumerate() {
            eprintln!(
                "{name}:     {}",
                limit[class].map(|l| format!("{l:9.2e}")).join(" ")
            );
        }
    }
    let tables: [&[(f64, Rule)]; 3] = [&RULES_Z, &RULES_U, &RULES_T];
    let mut checked = 0;
    for (class, table) in tables.iter().enumerate() {
        for &(threshold, rule) in table.iter() {
            let Some(k) = NS.iter().position(|&n| n == rule.points()) else {
                continue;
            };
            assert!(
                threshold <= limit[class][k],
                "class {class}, {} points: threshold {threshold:e} above the derived limit {:e}",
                rule.points(),
                limit[class][k]
            );
            checked += 1;
        }
    }
    assert!(checked >= 15, "only {checked} table entries checked");
}

#[test]
fn gauss_rules_are_exact_to_degree_2n_minus_1() {
    for n in NS {
        let (x, w) = rule_nodes(n);
        for d in 0..2 * n as i32 {
            let got: f64 = x.iter().zip(&w).map(|(x, w)| w * x.powi(d)).sum();
            let want = if d % 2 == 0 {
                2.0 / f64::from(d + 1)
            } else {
                0.0
            };
            assert!(
                (got - want).abs() < 1e-15,
                "{n} points, x^{d}: {got} vs {want}"
            );
        }
    }
}

#[test]
fn kernel_is_the_gauss_error_of_a_pole() {
    // f(t) = 1/(w − t): I = ln((w + 1)/(w − 1)) and Eₙ(f) = Kₙ(w) exactly.
    let one = C::r(1.0);
    for n in NS {
        let (x, wt) = rule_nodes(n);
        for w in [
            C::new(1.5, 0.3),
            C::new(0.2, 0.8),
            C::new(-3.0, 0.0),
            C::new(1.05, 0.0),
        ] {
            let mut q = C::r(0.0);
            for (x, wt) in x.iter().zip(&wt) {
                q = q.add(one.div(w.sub(C::r(*x))).scale(*wt));
            }
            let e = w.add(one).div(w.sub(one)).ln().sub(q);
            let k = kernels(w)[n];
            assert!(
                e.sub(k).abs() <= 1e-13 * (1.0 + k.abs()),
                "{n} points at {w:?}: {e:?} vs {k:?}"
            );
        }
    }
}

/// The quadrature's error budget on 1500 random cases independent of the ones the
/// rule tables come from (seed 12): every piece's mass bound B bounds its integral,
/// every piece's measured error is within its a-priori bound, and each case's bounds
/// sum to ≤ 2e-14.
#[test]
fn slow_every_case_meets_the_quadrature_error_bound() {
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
    let table = ErfcTable::get();
    let erfc = |x: f64| table.erfc(x);
    let (mut worst_sum, mut worst_ratio, mut pieces): (f64, f64, usize) = (0.0, 0.0, 0);
    for i in 0..1500 {
        let (m1, m2, s2, r) = random_case(&mut rng, i);
        let Some(l) = Layout::new(m1, m2, 1.0, s2, r) else {
            continue;
        };
        let mut sum = 0.0;
        for p in l.pieces() {
            let bound = piece_bound(&l.frame, p);
            sum += bound;
            pieces += 1;
            // The measured error on every fourth case (the adaptive reference is slow).
            if i % 4 == 0 {
                let exact = piece_exact(&l.frame, p);
                let err = (l.piece_value(p, &erfc) - exact).abs();
                assert!(
                    p.mass >= exact * (1.0 - 1e-12),
                    "B {:e} < {exact:e}",
                    p.mass
                );
                // Rounding (and the table's 2e-15 on G) floors the measured error.
                assert!(
                    err <= bound + 4e-15 * exact + 1e-17,
                    "case {i} ({m1}, {m2}, {s2}, {r}) {p:?}: error {err:e} > bound {bound:e}"
                );
                if err > 1e-15 {
                    worst_ratio = worst_ratio.max(err / bound);
                }
            }
        }
        assert!(
            sum <= 2e-14,
            "case {i} (m = ({m1}, {m2}), s₂ = {s2}, R = {r}): bounds sum to {sum:e}"
        );
        worst_sum = worst_sum.max(sum);
    }
    eprintln!(
        "{pieces} pieces: largest per-case bound {worst_sum:e}, largest error/bound {worst_ratio:.2}"
    );
}
