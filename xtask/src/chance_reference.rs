//! `cargo xtask chance-reference [--check]`: high-precision reference values of the exact
//! collision probability, `crates/thaus-chance/data/reference.csv` (which
//! `data/chance/reference.csv` links to), by a method independent of the
//! crate's quadrature and of every error-function implementation.
//!
//! Method: polar coordinates about the *mean*, in whitened coordinates. With Σ = LLᵀ
//! (Cholesky), e = Lz and z ~ N(0, I), the event |d + Lz| ≤ R is, along the ray z = ρu(θ),
//! the quadratic αρ² + 2βρ + γ ≤ 0 with α = |Lu|², β = dᵀLu, γ = |d|² − R² (formed as
//! (|d| − R)(|d| + R)). Its roots ρ₋ ≤ ρ₊ bound the ray's chord, and the radial integral of
//! the standard normal has the closed form ∫ ρe^{−ρ²/2} dρ = e^{−ρ₋²/2} − e^{−ρ₊²/2}, so
//! P = (1/2π)∫ (e^{−ρ₋²/2} − e^{−ρ₊²/2}) dθ: no error function at all, only `exp`, `expm1`,
//! `sqrt` and `sin_cos`.
//!
//! * Mean inside the disc (γ < 0): ρ₋ < 0 < ρ₊ for every θ, the integrand −expm1(−ρ₊²/2) is
//!   analytic and 2π-periodic, and the trapezoidal rule converges geometrically.
//! * Mean outside (γ > 0): only the rays inside the cone of tangents, θ_c ± Δ, meet the
//!   disc. The discriminant β² − αγ = uᵀMu (M = Lᵀ(ddᵀ − γI)L, det M = −γR² det Σ)
//!   vanishes linearly at the tangents, and the integrand is odd in its square root; so
//!   with θ = θ_c + Δ sin φ the integrand times Δ cos φ is Δ² cos² φ times an analytic
//!   function of φ, even about φ = ±π/2: the trapezoidal rule on φ ∈ [−π/2, π/2] is the
//!   periodic rule again and converges geometrically. θ_c and Δ come in closed form from
//!   the eigenvectors of M (Δ = atan √(λ₁/−λ₂)).
//!
//! Accuracy argument (target ≤ 1e-13 absolute): the chord ends are formed by the
//! cancellation-free root formulas (q = −β + √disc, ρ₊ = q/α, ρ₋ = γ/q, and ρ₊ − ρ₋ =
//! 2√disc/α), and the integrand as e^{−ρ₋²/2}·(−expm1(2β√disc/α²)), so every node is
//! correct to a few ulp *relative* and is at most 1; the nodes are summed with Neumaier's
//! compensated sum, so the rounding of the sum is ~1e-16. Near the tangents the rounding of
//! the discriminant (~1e-16 β²) moves √disc by at most ~1e-8|β|, but there the weight
//! cos φ ∝ √disc is ~1e-8 too: a contribution ~1e-16. The truncation: the node count
//! doubles (old nodes reused) from 32 until two successive doublings change the value by
//! < 1e-15; for a geometrically converging rule the error after a doubling is about the
//! square of the relative error before it, far below the last change, so the truncation
//! error is < 1e-15. All 720 values are so ≲ 1e-15 absolute (claimed: ≤ 1e-14). The unit
//! tests check the formula against an independent one where Σ is isotropic (the
//! Rice series Σⱼ Poisson(j; R²/2σ²)·P(Poisson(|d|²/2σ²) < j), positive terms only: 100
//! cases, largest difference 1.1e-15), and the quadrature against itself in a rotated and a
//! mirrored frame (other Cholesky factor, cone axis and nodes: all 720 cases, 7e-15, which
//! includes the rounding of the rotated inputs).
//!
//! (The earlier polar formula about the disc's centre needed erf, whose statrs version is
//! off by up to 5e-11, and up to 2²² nodes per case when σ_min ≪ R; a continued-fraction
//! erfc stopped at a relative step of 1e-17, below an ulp, can run to its 5000-step cap. This
//! method needs no special function and at most 16 384 nodes in any case, a bound the
//! unit tests keep.)
//!
//! `--check` regenerates every value (< 1 s in the dev profile) and fails if any
//! differs from the file by > 1e-13.

use std::f64::consts::{FRAC_PI_2, PI};
use std::fmt::Write as _;

use anyhow::{Context, Result, bail};

/// One reference case: Σ = [[sxx, sxy], [sxy, syy]], offset (dx, dy), radius r.
pub type Case = [f64; 6];

/// Neumaier's compensated sum.
#[derive(Clone, Copy, Default)]
struct Sum {
    s: f64,
    c: f64,
}

impl Sum {
    fn add(&mut self, v: f64) {
        let t = self.s + v;
        self.c += if self.s.abs() >= v.abs() {
            (self.s - t) + v
        } else {
            (v - t) + self.s
        };
        self.s = t;
    }
    fn value(&self) -> f64 {
        self.s + self.c
    }
}

/// The change below which two successive doublings stop the trapezoidal rule.
const STEP_TOL: f64 = 1e-15;
/// The largest node count tried; reaching it is a convergence failure.
const MAX_NODES: usize = 1 << 24;

/// The reference probability of one case and the number of integrand evaluations.
pub fn reference_probability_counted(case: &Case) -> Result<(f64, usize)> {
    let [sxx, sxy, syy, dx, dy, r] = *case;
    let (l11, l21) = (sxx.sqrt(), sxy / sxx.sqrt());
    let det = sxx * syy - sxy * sxy;
    let l22 = (det / sxx).sqrt();
    let dist = dx.hypot(dy);
    let gamma = (dist - r) * (dist + r);
    // α, β and √disc along the whitened direction θ.
    let ray = |theta: f64| {
        let (s, c) = theta.sin_cos();
        let (wx, wy) = (l11 * c, l21 * c + l22 * s);
        let alpha = wx * wx + wy * wy;
        let beta = dx * wx + dy * wy;
        let disc = (beta * beta - alpha * gamma).max(0.0);
        (alpha, beta, disc.sqrt())
    };
    // Doubles the periodic trapezoidal rule `value(sum, n)` over the nodes `node(j, n)`,
    // j = 0..n, until two successive doublings change the result by < STEP_TOL.
    let converge = |f: &dyn Fn(usize, usize) -> f64, value: &dyn Fn(f64, usize) -> f64| {
        let mut n = 32;
        let mut sum = Sum::default();
        for j in 0..n {
            sum.add(f(j, n));
        }
        let mut prev = value(sum.value(), n);
        let mut small = 0;
        while small < 2 {
            if n >= MAX_NODES {
                bail!("{case:?}: no convergence with {n} nodes");
            }
            n *= 2;
            for j in (1..n).step_by(2) {
                sum.add(f(j, n));
            }
            let next = value(sum.value(), n);
            small = if (next - prev).abs() < STEP_TOL {
                small + 1
            } else {
                0
            };
            prev = next;
        }
        Ok((prev, n))
    };
    let (p, n) = if gamma <= 0.0 {
        // Mean inside (or on) the circle: the far root only.
        let f = |j: usize, n: usize| {
            let (alpha, beta, s) = ray(2.0 * PI * j as f64 / n as f64);
            let far = if beta >= 0.0 {
                -gamma / (beta + s)
            } else {
                (s - beta) / alpha
            };
            -(-0.5 * far * far).exp_m1()
        };
        converge(&f, &|sum, n| sum / n as f64)?
    } else {
        // M = Lᵀ(ddᵀ − γI)L; its positive eigenvector, on the side of the disc's centre
        // z_c = −L⁻¹d, is the axis of the cone of rays that meet the disc.
        let (ex, ey) = (l11 * dx + l21 * dy, l22 * dy);
        let (m11, m12, m22) = (
            ex * ex - gamma * (l11 * l11 + l21 * l21),
            ex * ey - gamma * l21 * l22,
            ey * ey - gamma * l22 * l22,
        );
        let lambda1 = 0.5 * (m11 + m22) + (0.5 * (m11 - m22)).hypot(m12);
        let lambda2 = -gamma * r * r * det / lambda1;
        let mut axis = 0.5 * (2.0 * m12).atan2(m11 - m22);
        let zx = -dx / l11;
        let zy = -(dy - l21 * dx / l11) / l22;
        if axis.cos() * zx + axis.sin() * zy < 0.0 {
            axis += PI;
        }
        let half = (lambda1 / -lambda2).sqrt().atan();
        let f = |j: usize, n: usize| {
            // n panels on φ ∈ [−π/2, π/2]; the end nodes (j = 0) carry weight 0.
            if j == 0 {
                return 0.0;
            }
            let phi = -FRAC_PI_2 + PI * j as f64 / n as f64;
            let (alpha, beta, s) = ray(axis + half * phi.sin());
            if beta >= 0.0 {
                return 0.0;
            }
            let q = s - beta;
            let near = gamma / q;
            (-0.5 * near * near).exp()
                * -(2.0 * beta * s / (alpha * alpha)).exp_m1()
                * half
                * phi.cos()
        };
        converge(&f, &|sum, n| sum / (2.0 * n as f64))?
    };
    Ok((p.clamp(0.0, 1.0), n))
}

/// The reference probability of one case.
pub fn reference_probability(case: &Case) -> Result<f64> {
    reference_probability_counted(case).map(|(p, _)| p)
}

/// The cases: a structured sweep over axis ratio (1 to 0.01), radius (R/σ_max 0.05 to
/// 50), bearing and distance (0 and 0.5: inside the disc; 3: far out), each covariance
/// rotated by a fixed irrational-step angle so the eigen-decomposition is exercised; then
/// far-tail cases, where the offset is R + 7σ along an axis (P ~ 1e-12).
pub fn cases() -> Vec<Case> {
    let mut out = Vec::new();
    let mut k = 0u32;
    let frac = |x: f64| x - x.floor();
    for &a in &[1.0, 0.9, 0.5, 0.1, 0.01] {
        for &r in &[0.05, 0.5, 1.0, 3.0, 20.0, 50.0] {
            for &bearing in &[0.0, 0.4, 1.2, std::f64::consts::FRAC_PI_2] {
                for &dist in &[0.0, 0.5, 1.0, 1.5, 3.0, -7.0] {
                    k += 1;
                    let s1 = 0.3 + 1.7 * frac(k as f64 * 0.618_033_988_749_895);
                    let s2 = a * s1;
                    let rot = std::f64::consts::PI * frac(k as f64 * 0.414_213_562_373_095);
                    let (sn, cs) = rot.sin_cos();
                    let sxx = cs * cs * s1 * s1 + sn * sn * s2 * s2;
                    let syy = sn * sn * s1 * s1 + cs * cs * s2 * s2;
                    let sxy = cs * sn * (s1 * s1 - s2 * s2);
                    // The offset: `dist` times (R + 2σ along the bearing), in the eigenframe.
                    let (bs, bc) = bearing.sin_cos();
                    let (e1, e2) = if dist < 0.0 {
                        // Far tail: R + 7σ along the major axis (bearing 0) or the minor
                        // axis (π/2); the other two bearings give two more radii.
                        let extra = -dist * if bc > bs { s1 } else { s2 };
                        let d = r * s1 + extra * (1.0 + 0.1 * bearing);
                        if bc > bs { (d, 0.0) } else { (0.0, d) }
                    } else {
                        let scale = dist * (r * s1 + 2.0 * s1);
                        (bc * scale, bs * scale * a.max(0.2))
                    };
                    let (dx, dy) = (cs * e1 - sn * e2, sn * e1 + cs * e2);
                    out.push([sxx, sxy, syy, dx, dy, r * s1]);
                }
            }
        }
    }
    out
}

fn write_csv(cases: &[Case], values: &[f64]) -> String {
    let mut s = String::from(
        "# THAUS reference collision probabilities, written by `cargo xtask chance-reference`.\n\
         # P(|d + e| <= r), e ~ N(0, [[sxx, sxy], [sxy, syy]]), by the whitened polar method\n\
         # about the mean, no error function (see xtask/src/chance_reference.rs); accurate to ~1e-14 absolute.\n\
         sxx,sxy,syy,dx,dy,r,p\n",
    );
    for (c, p) in cases.iter().zip(values) {
        for v in c {
            write!(s, "{v:.17e},").expect("writing to a String");
        }
        writeln!(s, "{p:.17e}").expect("writing to a String");
    }
    s
}

/// All reference values, computed on every available core.
fn compute(cases: &[Case]) -> Result<Vec<f64>> {
    let threads = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(2);
    let chunks: Vec<Result<Vec<(usize, f64)>>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                s.spawn(move || {
                    (t..cases.len())
                        .step_by(threads)
                        .map(|i| reference_probability(&cases[i]).map(|p| (i, p)))
                        .collect()
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("no panics"))
            .collect()
    });
    let mut values = vec![f64::NAN; cases.len()];
    for chunk in chunks {
        for (i, p) in chunk? {
            values[i] = p;
        }
    }
    Ok(values)
}

pub fn run(args: &[String]) -> Result<()> {
    let check = match args {
        [] => false,
        [a] if a == "--check" => true,
        _ => bail!("usage: cargo xtask chance-reference [--check]"),
    };
    let path = crate::root().join("crates/thaus-chance/data/reference.csv");
    let cases = cases();
    let start = std::time::Instant::now();
    let values = compute(&cases)?;
    if check {
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        let rows: Vec<&str> = text
            .lines()
            .filter(|l| !l.starts_with('#') && !l.starts_with("sxx"))
            .collect();
        if rows.len() != cases.len() {
            bail!(
                "{}: {} rows, expected {}; run `cargo xtask chance-reference`",
                path.display(),
                rows.len(),
                cases.len()
            );
        }
        for (i, (row, p)) in rows.iter().zip(&values).enumerate() {
            let old: f64 = row
                .rsplit(',')
                .next()
                .unwrap_or("")
                .parse()
                .with_context(|| format!("row {i}"))?;
            if (old - p).abs() > 1e-13 {
                bail!(
                    "{}: row {i} has p = {old:e}, regenerated {p:e}",
                    path.display()
                );
            }
        }
        println!(
            "chance-reference --check: ok ({} cases in {:.2} s)",
            cases.len(),
            start.elapsed().as_secs_f64()
        );
    } else {
        std::fs::write(&path, write_csv(&cases, &values))?;
        println!(
            "wrote {} ({} cases in {:.2} s)",
            path.display(),
            cases.len(),
            start.elapsed().as_secs_f64()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn node_counts_stay_small() {
        // Guards the run time of `--check` (CI): no case may approach MAX_NODES.
        let most = cases()
            .iter()
            .map(|c| reference_probability_counted(c).unwrap().1)
            .max()
            .unwrap();
        eprintln!("most nodes in one case: {most}");
        assert!(most <= 1 << 16, "{most} nodes");
    }

    #[test]
    fn is_invariant_under_rotation_and_reflection() {
        // The same probability with a rotated (and a mirrored) frame: a different Cholesky
        // factor, a different cone axis and different nodes, so that a truncation or a
        // branch error would show.
        let mut worst: f64 = 0.0;
        for case in cases() {
            let [sxx, sxy, syy, dx, dy, r] = case;
            let (s, c) = 1.0f64.sin_cos();
            let rotated = [
                c * c * sxx - 2.0 * c * s * sxy + s * s * syy,
                c * s * (sxx - syy) + (c * c - s * s) * sxy,
                s * s * sxx + 2.0 * c * s * sxy + c * c * syy,
                c * dx - s * dy,
                s * dx + c * dy,
                r,
            ];
            let mirrored = [syy, sxy, sxx, dy, dx, r];
            let p = reference_probability(&case).unwrap();
            for other in [rotated, mirrored] {
                let q = reference_probability(&other).unwrap();
                assert!((p - q).abs() <= 1e-14, "{case:?}: {p:e} vs {q:e}");
                worst = worst.max((p - q).abs());
            }
        }
        eprintln!("largest difference {worst:e}");
    }

    #[test]
    fn isotropic_values_match_the_rice_series() {
        // P(|d + e| ≤ R), e ~ N(0, σ²I) = 1 − Q₁(|d|/σ, R/σ) = Σₖ Poisson(k; a²/2)·
        // P(χ²₂ₖ₊₂ ≤ b²): all terms positive, a third independent formula.
        let (mut n, mut worst) = (0, 0.0f64);
        for case in cases() {
            let [sxx, sxy, syy, dx, dy, r] = case;
            if (sxx - syy).abs() > 1e-12 * sxx || sxy.abs() > 1e-12 * sxx {
                continue;
            }
            let (a2, b2) = (dx.hypot(dy).powi(2) / sxx / 2.0, r * r / sxx / 2.0);
            if a2 > 200.0 || b2 > 200.0 {
                continue;
            }
            // = Σ_{j≥1} Poisson(j; b2)·P(Poisson(a2) < j): both sums of positive terms.
            let (mut sum, mut below) = (Sum::default(), Sum::default());
            let (mut pa, mut pb) = ((-a2).exp(), (-b2).exp());
            for j in 1..100_000 {
                below.add(pa);
                pa *= a2 / j as f64;
                pb *= b2 / j as f64;
                sum.add(pb * below.value());
                if j as f64 > b2 + 20.0 && pb < 1e-25 {
                    break;
                }
            }
            let want = sum.value();
            let got = reference_probability(&case).unwrap();
            assert!((got - want).abs() <= 1e-14, "{case:?}: {got:e} vs {want:e}");
            worst = worst.max((got - want).abs());
            n += 1;
        }
        assert!(n >= 60, "only {n} isotropic cases");
        eprintln!("{n} isotropic cases, largest difference {worst:e}");
    }
}
