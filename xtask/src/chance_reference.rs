//! `cargo xtask chance-reference [--check]`: high-precision reference values of the exact
//! collision probability, `data/chance/reference.csv`, by a method independent of the
//! crate's quadrature.
//!
//! Method: polar coordinates about the disc's centre. For the unit direction u(t),
//! A = uᵀΣ⁻¹u, B = uᵀΣ⁻¹d, c = dᵀΣ⁻¹d, the radial integral
//! ∫₀ᴿ r·exp(−½(Ar² − 2Br + c)) dr has the closed form
//! (e^{−c/2} − e^{−Q(R)/2})/A + r₀·e^{−c′/2}·√(π/2A)·[erf(k(R − r₀)) + erf(k r₀)],
//! r₀ = B/A, c′ = c − B²/A, k = √(A/2), Q(R) = AR² − 2BR + c; and
//! P = ∫₀^{2π} (that)/(2π√det Σ) dt is the integral of a smooth 2π-periodic function, for
//! which the trapezoidal rule converges geometrically. The mass lies within an angle of about
//! σ_min/(|d| + R) seen from the centre; the rule starts with 64 nodes in such an angle
//! (so that it cannot miss the peak and stop early) and the node count doubles (with
//! compensated summation) until two successive doublings change the sum by < 1e-13 (the
//! rounding of the closed form near P = 1 is ~1e-13, a thousandth of the tested 1e-10); it
//! shares nothing with the crate's eigenframe Gauss–Kronrod quadrature but `erfc`.
//! `--check` regenerates the values and fails if any differs from the file by > 1e-12.

use std::fmt::Write as _;

use anyhow::{Context, Result, bail};
use statrs::function::erf::erfc;

/// One reference case: Σ = [[sxx, sxy], [sxy, syy]], offset (dx, dy), radius r.
pub type Case = [f64; 6];

/// erf(x) + erf(y) without cancellation.
fn erf_sum(x: f64, y: f64) -> f64 {
    let erf = |v: f64| {
        if v >= 0.0 {
            1.0 - erfc(v)
        } else {
            erfc(-v) - 1.0
        }
    };
    if x >= 0.0 && y >= 0.0 || x <= 0.0 && y <= 0.0 {
        erf(x) + erf(y)
    } else if x > 0.0 {
        erfc(-y) - erfc(x)
    } else {
        erfc(-x) - erfc(y)
    }
}

/// The reference probability of one case.
pub fn reference_probability(case: &Case) -> f64 {
    let [sxx, sxy, syy, dx, dy, r] = *case;
    let det = sxx * syy - sxy * sxy;
    let (ixx, ixy, iyy) = (syy / det, -sxy / det, sxx / det);
    let c = dx * (ixx * dx + ixy * dy) + dy * (ixy * dx + iyy * dy);
    let radial = |t: f64| {
        let (s, co) = t.sin_cos();
        let a = co * (ixx * co + ixy * s) + s * (ixy * co + iyy * s);
        let b = co * (ixx * dx + ixy * dy) + s * (ixy * dx + iyy * dy);
        let r0 = b / a;
        let cp = (c - b * r0).max(0.0);
        let q = a * r * r - 2.0 * b * r + c;
        let k = (0.5 * a).sqrt();
        let first = ((-0.5 * c).exp() - (-0.5 * q).exp()) / a;
        let second = r0
            * (-0.5 * cp).exp()
            * (std::f64::consts::PI / (2.0 * a)).sqrt()
            * erf_sum(k * (r - r0), k * r0);
        first + second
    };
    let norm = 1.0 / (2.0 * std::f64::consts::PI * det.sqrt());
    let trapezoid = |n: usize| {
        // Neumaier summation.
        let (mut sum, mut comp) = (0.0f64, 0.0f64);
        let h = 2.0 * std::f64::consts::PI / n as f64;
        for i in 0..n {
            let v = radial(h * i as f64);
            let t = sum + v;
            comp += if sum.abs() >= v.abs() {
                (sum - t) + v
            } else {
                (v - t) + sum
            };
            sum = t;
        }
        (sum + comp) * h * norm
    };
    // Seen from the disc's centre, the mass is concentrated in an angle of about
    // σ_min/(|d| + R): start with ≥ 64 nodes in it, so that no doubling can miss the peak.
    let s_min = (0.5 * (sxx + syy) - (0.25 * (sxx - syy).powi(2) + sxy * sxy).sqrt())
        .max(det / (sxx + syy))
        .sqrt();
    let width = s_min / (dx.hypot(dy) + r);
    let mut n = ((64.0 * 2.0 * std::f64::consts::PI / width).ceil() as usize)
        .next_power_of_two()
        .clamp(64, 1 << 21);
    let mut prev = trapezoid(n);
    let mut small = 0;
    while n < 1 << 22 {
        n *= 2;
        let next = trapezoid(n);
        small = if (next - prev).abs() < 1e-13 {
            small + 1
        } else {
            0
        };
        prev = next;
        if small == 2 {
            break;
        }
    }
    prev.clamp(0.0, 1.0)
}

/// The cases: a structured sweep over axis ratio, radius, bearing and distance, each
/// covariance rotated by a fixed irrational-step angle so the eigen-decomposition is
/// exercised, plus near-isotropic and far-tail cases.
pub fn cases() -> Vec<Case> {
    let mut out = Vec::new();
    let mut k = 0u32;
    let frac = |x: f64| x - x.floor();
    for &a in &[1.0, 0.9, 0.5, 0.1, 0.01] {
        for &r in &[0.05, 0.5, 1.0, 3.0, 20.0] {
            for &bearing in &[0.0, 0.4, 1.2, std::f64::consts::FRAC_PI_2] {
                for &dist in &[0.0, 0.5, 1.0, 1.5, 3.0] {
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
                    let scale = dist * (r * s1 + 2.0 * s1);
                    let (e1, e2) = (bc * scale, bs * scale * a.max(0.2));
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
         # P(|d + e| <= r), e ~ N(0, [[sxx, sxy], [sxy, syy]]), by the polar trapezoidal method\n\
         # (see xtask/src/chance_reference.rs); accurate to ~1e-13 absolute.\n\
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

pub fn run(args: &[String]) -> Result<()> {
    let check = match args {
        [] => false,
        [a] if a == "--check" => true,
        _ => bail!("usage: cargo xtask chance-reference [--check]"),
    };
    let path = crate::root().join("data/chance/reference.csv");
    let cases = cases();
    let values: Vec<f64> = cases.iter().map(reference_probability).collect();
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
            if (old - p).abs() > 1e-12 {
                bail!(
                    "{}: row {i} has p = {old:e}, regenerated {p:e}",
                    path.display()
                );
            }
        }
        println!("chance-reference --check: ok ({} cases)", cases.len());
    } else {
        std::fs::write(&path, write_csv(&cases, &values))?;
        println!("wrote {} ({} cases)", path.display(), cases.len());
    }
    Ok(())
}
