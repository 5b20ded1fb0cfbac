//! `thaus kappa` and `thaus collision-probability`: the chance-constraint geometry of
//! `thaus::chance` on the command line, printing JSON.

use anyhow::{Context, Result, bail};
use clap::Args;
use thaus::chance::nalgebra::{Matrix2, Vector2};
use thaus::chance::{self, KappaSource, KappaTable};

/// Arguments of `thaus kappa`.
#[derive(Debug, Args)]
pub struct KappaArgs {
    /// Collision probability bound δ, in (0, 0.5).
    #[arg(long, allow_hyphen_values = true)]
    pub delta: f64,
    /// Combined radius R > 0 (m).
    #[arg(long, allow_hyphen_values = true)]
    pub radius: f64,
    /// Combined covariance as SXX,SXY,SYY.
    #[arg(long, allow_hyphen_values = true)]
    pub cov: String,
}

/// Arguments of `thaus collision-probability`.
#[derive(Debug, Args)]
pub struct CollisionArgs {
    /// Offset between the means as DX,DY (m).
    #[arg(long, allow_hyphen_values = true)]
    pub offset: String,
    /// Combined radius R > 0 (m).
    #[arg(long, allow_hyphen_values = true)]
    pub radius: f64,
    /// Combined covariance as SXX,SXY,SYY.
    #[arg(long, allow_hyphen_values = true)]
    pub cov: String,
}

/// `n` comma-separated numbers of argument `name`.
fn numbers<const N: usize>(name: &str, text: &str, what: &str) -> Result<[f64; N]> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != N {
        bail!("--{name} {text}: expected {N} comma-separated numbers {what}");
    }
    let mut out = [0.0_f64; N];
    for (o, p) in out.iter_mut().zip(&parts) {
        *o = p
            .parse()
            .with_context(|| format!("--{name} {text}: `{p}` is not a number"))?;
    }
    Ok(out)
}

/// `x` of argument `name` if finite and inside `range` (in words), else one line naming
/// the argument and its value.
fn checked(name: &str, x: f64, ok: bool, range: &str) -> Result<f64> {
    if !x.is_finite() || !ok {
        bail!("--{name} = {}: must be {range}", crate::compact(x));
    }
    Ok(x)
}

/// `--radius`, the combined radius R of both commands.
fn radius(r: f64) -> Result<f64> {
    checked("radius", r, r > 0.0, "a finite number > 0")
}

/// Every number of a command's JSON result, checked finite: a result the formulas cannot
/// give for these arguments is refused, naming the arguments, rather than printed as
/// `inf` or `null`.
fn all_finite(args: &str, results: &[(&str, f64)]) -> Result<()> {
    for (k, x) in results {
        if !x.is_finite() {
            bail!(
                "{args}: {k} would be {}: --radius is outside the range that can be \
                 computed for this --cov (the ratio of R to the standard deviations)",
                crate::compact(*x)
            );
        }
    }
    Ok(())
}

fn cov(text: &str) -> Result<Matrix2<f64>> {
    let [sxx, sxy, syy] = numbers::<3>("cov", text, "SXX,SXY,SYY")?;
    Ok(Matrix2::new(sxx, sxy, sxy, syy))
}

fn source_name(s: KappaSource) -> &'static str {
    match s {
        KappaSource::Table => "table",
        KappaSource::TableEdge => "table_edge",
        KappaSource::HalfPlane => "half_plane",
        KappaSource::Uncertified => "uncertified",
    }
}

/// `thaus kappa`: the table κ, the small-object κ, the half-plane κ, and the worst-bearing
/// exact collision probability on each ellipse.
pub fn kappa(args: &KappaArgs) -> Result<()> {
    checked(
        "delta",
        args.delta,
        args.delta > 0.0 && args.delta < 0.5,
        "in (0, 0.5)",
    )?;
    radius(args.radius)?;
    let c = cov(&args.cov)?;
    let ctx = || {
        format!(
            "--delta {} --radius {} --cov {}",
            crate::compact(args.delta),
            crate::compact(args.radius),
            args.cov
        )
    };
    let table = KappaTable::builtin()?;
    let k = table.kappa(args.delta, args.radius, &c).with_context(ctx)?;
    let small = chance::small_object_kappa(args.delta, args.radius, &c).with_context(ctx)?;
    let hp = chance::half_plane_kappa(args.delta, args.radius, &c).with_context(ctx)?;
    all_finite(
        &ctx(),
        &[
            ("kappa_table", k.kappa),
            ("kappa_small_object", small.kappa),
            ("kappa_half_plane", hp),
        ],
    )?;
    let (p_table, d_table) = chance::worst_bearing(k.kappa, args.radius, &c).with_context(ctx)?;
    let (p_small, _) = chance::worst_bearing(small.kappa, args.radius, &c).with_context(ctx)?;
    // The table's κ must be conservative: a worst-bearing probability above δ (beyond
    // the round-off of the exact probability) means the arguments are outside the range
    // the table is certified on, and the value is refused rather than printed unflagged.
    if p_table > args.delta * (1.0 + 1e-6) {
        bail!(
            "{}: kappa_table = {} gives a worst-case collision probability of {} > --delta {}: \
             these arguments are outside the range on which the table is certified",
            ctx(),
            crate::compact(k.kappa),
            crate::compact(p_table),
            crate::compact(args.delta)
        );
    }
    all_finite(
        &ctx(),
        &[
            ("p_exact_worst_at_kappa", p_table),
            ("worst_offset_at_kappa", d_table.x),
            ("worst_offset_at_kappa", d_table.y),
            ("p_exact_worst_at_small_object", p_small),
        ],
    )?;
    let out = serde_json::json!({
        "delta": args.delta,
        "radius": args.radius,
        "cov": [c[(0, 0)], c[(0, 1)], c[(1, 1)]],
        "kappa_table": k.kappa,
        "kappa_source": source_name(k.source),
        "in_grid": k.in_grid,
        "kappa_small_object": small.kappa,
        "small_object_clamped": small.clamped,
        "kappa_half_plane": hp,
        "p_exact_worst_at_kappa": p_table,
        "worst_offset_at_kappa": [d_table.x, d_table.y],
        "p_exact_worst_at_small_object": p_small,
    });
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}

/// `thaus collision-probability`: P(‖d + e‖ ≤ R), e ~ 𝒩(0, Σ_C).
pub fn collision_probability(args: &CollisionArgs) -> Result<()> {
    let [dx, dy] = numbers::<2>("offset", &args.offset, "DX,DY")?;
    radius(args.radius)?;
    let c = cov(&args.cov)?;
    let p = chance::collision_probability(&Vector2::new(dx, dy), args.radius, &c).with_context(
        || {
            format!(
                "--offset {} --radius {} --cov {}",
                args.offset, args.radius, args.cov
            )
        },
    )?;
    all_finite(
        &format!(
            "--offset {} --radius {} --cov {}",
            args.offset,
            crate::compact(args.radius),
            args.cov
        ),
        &[("p_exact", p)],
    )?;
    let out = serde_json::json!({
        "offset": [dx, dy],
        "radius": args.radius,
        "cov": [c[(0, 0)], c[(0, 1)], c[(1, 1)]],
        "p_exact": p,
    });
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}
