//! Repro section: chance constraints (paper eqs. 28–29, errata E6–E8).
//!
//! The E8 comparison of the small-object, exact-table and half-plane κ for isotropic
//! covariances, the measured tightness of the table, and a figure of κ against R/σ.

use anyhow::Result;
use thaus::chance::kappa::{
    exact_radius_normalised, probability_on_ellipse, worst_bearing_normalised,
};
use thaus::chance::nalgebra::Matrix2;
use thaus::chance::{KappaTable, half_plane_kappa, small_object_kappa};

use crate::plot::{Chart, Series};

/// Isotropic exact probability at Mahalanobis radius √κ (any bearing).
fn p_iso(kappa: f64, rho: f64) -> f64 {
    probability_on_ellipse(kappa.max(0.0).sqrt(), 0.0, rho, 1.0)
}

pub fn run(r: &mut super::Repro) -> Result<()> {
    let table = KappaTable::builtin()?;
    let i = Matrix2::identity();
    let mut md = String::from("## Chance constraints: collision κ (eq. 29, E6–E8)\n\n");
    md.push_str(
        "Isotropic Σ_C = σ²I. κ_small = −2 ln(δ·√det(2πΣ_C)/(πR²)) (Du Toit–Burdick, small objects), \
         κ_exact from the exact probability (root search), κ_table from `data/chance/kappa_table.csv` \
         with its conservative interpolation, κ_hp = (R/σ + Φ⁻¹(1−δ))² the half-plane bound. \
         P(κ) is the exact collision probability on the ellipse dᵀΣ_C⁻¹d = κ. \
         Spec E8: δ = 0.01, R/σ = 1 gives κ_small = 7.82, exact 9.19, P(κ_small) = 0.0175.\n\n",
    );
    md.push_str("| δ | R/σ | κ_small | P(κ_small) | κ_exact | P(κ_exact) | κ_table | P(κ_table) | κ_hp | P(κ_hp) |\n");
    md.push_str("|---|---|---|---|---|---|---|---|---|---|\n");
    let mut unsafe_rows = Vec::new();
    for delta in [0.001, 0.01, 0.05] {
        for rho in [0.25, 0.5, 1.0, 2.0, 3.0] {
            r.progress(&format!("E8 table δ = {delta}, R/σ = {rho}"));
            let ks = small_object_kappa(delta, rho, &i)?;
            let ke = exact_radius_normalised(delta, rho, 1.0).powi(2);
            let kt = table.kappa(delta, rho, &i)?.kappa;
            let kh = half_plane_kappa(delta, rho, &i)?;
            if p_iso(ks.kappa, rho) > delta * (1.0 + 1e-9) {
                unsafe_rows.push(format!("(δ {delta}, R/σ {rho})"));
            }
            assert!(
                kt >= ke && kh >= ke,
                "table or half-plane below the exact κ at δ {delta}, R/σ {rho}"
            );
            let small = if ks.clamped {
                "0 (clamped)".to_owned()
            } else {
                format!("{:.3}", ks.kappa)
            };
            md.push_str(&format!(
                "| {delta} | {rho} | {small} | {:.4} | {ke:.3} | {:.4} | {kt:.3} | {:.4} | {kh:.3} | {:.2e} |\n",
                p_iso(ks.kappa, rho),
                p_iso(ke, rho),
                p_iso(kt, rho),
                p_iso(kh, rho),
            ));
        }
    }
    md.push_str(&format!(
        "\nThe small-object κ is not conservative (P(κ_small) > δ) at {} of these 15 points: {}. \
         The table and the half-plane bound are never below the exact κ (checked).\n\n",
        unsafe_rows.len(),
        unsafe_rows.join(", ")
    ));

    // Tightness over a quasi-random sample of (δ, R/σ_max, σ_min/σ_max) in the table's range.
    r.progress("tightness sample");
    let n = 2000;
    let (mut ratios, mut zero, mut worst_conservative) = (Vec::new(), 0, 0.0f64);
    let frac = |x: f64| x - x.floor();
    for k in 1..=n {
        let k = k as f64;
        let ld = -4.0 + frac(k * 0.754_877_666_246_692_7) * (0.2f64.log10() + 4.0);
        let lrho = 0.05f64.log10() + frac(k * 0.569_840_290_998_053_3) * 3.0;
        let la = -2.0 + frac(k * 0.430_159_709_001_946_7) * 2.0;
        let (delta, rho, a) = (10f64.powf(ld), 10f64.powf(lrho), 10f64.powf(la));
        let kappa = table
            .at_delta(delta)?
            .kappa_normalised(rho, a, rho / a)
            .kappa;
        let w = worst_bearing_normalised(kappa.sqrt(), rho, a, 96);
        worst_conservative = worst_conservative.max(w.probability / delta);
        if probability_on_ellipse(0.0, 0.0, rho, a) <= delta {
            zero += 1; // exact κ = 0: no κ can reach δ
        } else {
            ratios.push(w.probability / delta);
        }
    }
    ratios.sort_by(f64::total_cmp);
    let q = |p: f64| ratios[((ratios.len() - 1) as f64 * p).round() as usize];
    let below = ratios.iter().filter(|&&x| x < 0.9).count();
    let g = table.grid();
    md.push_str(&format!(
        "### Tightness of the κ table\n\n\
         Ratio of the worst-bearing exact probability on the table's ellipse to δ, over {n} quasi-random \
         points (log-uniform δ ∈ [1e-4, 0.2], R/σ_max ∈ [0.05, 50], σ_min/σ_max ∈ [0.01, 1]). \
         {zero} points have exact κ = 0 (P at zero separation ≤ δ) and are left out; over the other {}:\n\n\
         | min | 1 % | 5 % | median | max | share < 0.9 |\n|---|---|---|---|---|---|\n\
         | {:.4} | {:.4} | {:.4} | {:.4} | {:.6} | {:.2} % |\n\n\
         Largest ratio over all {n} points (conservativeness; must be ≤ 1): {worst_conservative:.9}. \
         Table: {} × {} × {} nodes (δ × R/σ_max × σ_min/σ_max), `data/chance/kappa_table.csv`.\n",
        ratios.len(),
        q(0.0),
        q(0.01),
        q(0.05),
        q(0.5),
        q(1.0),
        100.0 * below as f64 / ratios.len() as f64,
        g.delta.count,
        g.rho.count,
        g.ratio.count,
    ));
    r.section(md);

    // Figure: κ against R/σ for δ = 0.01, isotropic.
    r.progress("figure");
    let xs: Vec<f64> = (0..=60).map(|k| 0.05 + k as f64 * 0.05).collect();
    let curve = |f: &dyn Fn(f64) -> f64| xs.iter().map(|&x| (x, f(x))).collect::<Vec<_>>();
    let delta = thaus::core::params::DELTA;
    let chart = Chart {
        title: format!("Collision κ, isotropic, δ = {delta}"),
        x_label: "R/σ".into(),
        y_label: "κ".into(),
        series: vec![
            Series::line(
                "small-object",
                0,
                curve(&|x| {
                    small_object_kappa(delta, x, &i)
                        .map(|k| k.kappa)
                        .unwrap_or(f64::NAN)
                }),
            ),
            Series::line(
                "exact",
                1,
                curve(&|x| exact_radius_normalised(delta, x, 1.0).powi(2)),
            ),
            Series::dashed(
                "table",
                2,
                curve(&|x| {
                    table
                        .kappa(delta, x, &i)
                        .map(|k| k.kappa)
                        .unwrap_or(f64::NAN)
                }),
            ),
            Series::dashed(
                "half-plane",
                3,
                curve(&|x| half_plane_kappa(delta, x, &i).unwrap_or(f64::NAN)),
            ),
        ],
        ..Chart::default()
    };
    r.figure("chance_kappa", &chart)?;
    Ok(())
}
