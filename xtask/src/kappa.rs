//! `cargo xtask kappa-table [--check]`: regenerates `crates/thaus-chance/data/kappa_table.csv`
//! (the table the crate embeds, inside it so that the packaged crate carries it;
//! `data/chance/kappa_table.csv` links to it) from the exact collision probability (see
//! `thaus_chance::table`), or with `--check` regenerates it in memory and fails if the
//! committed file differs by more than [`TOLERANCE`] in any node value r* = √κ or cell
//! margin.

use std::time::Instant;

use anyhow::{Context, Result, bail};
use thaus::chance::KappaTable;
use thaus::chance::table::Grid;

/// Largest accepted |difference| of a node's r* or a cell's margin in `--check`. The file
/// stores 9 decimals and the root finder stops at a relative bracket of 1e-10, so a
/// regeneration on another machine (libm rounding) agrees far below this.
pub const TOLERANCE: f64 = 1e-7;

pub fn run(args: &[String]) -> Result<()> {
    let check = match args {
        [] => false,
        [a] if a == "--check" => true,
        _ => bail!("usage: cargo xtask kappa-table [--check]"),
    };
    let path = crate::root().join("crates/thaus-chance/data/kappa_table.csv");
    let threads = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(2);
    let start = Instant::now();
    let grid = Grid::default();
    eprintln!("kappa-table: {} nodes on {threads} threads", grid.nodes());
    // A live counter on a terminal; in a log (CI), one line per tenth of the work.
    let live = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let printed = std::sync::atomic::AtomicUsize::new(0);
    let table = KappaTable::generate(grid, threads, &|done, total| {
        let secs = start.elapsed().as_secs_f64();
        let decile = (done * 10).checked_div(total).unwrap_or(10);
        if live {
            eprint!("\r  {done}/{total} exact solves ({secs:.0} s)");
        } else if printed.fetch_max(decile, std::sync::atomic::Ordering::Relaxed) < decile {
            eprintln!("  {done}/{total} exact solves ({secs:.0} s)");
        }
    });
    eprintln!();
    if check {
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        let committed =
            KappaTable::from_text(&text).with_context(|| format!("parsing {}", path.display()))?;
        let Some((dr, dm)) = table.max_difference(&committed) else {
            bail!(
                "{}: the grid differs from thaus_chance::table::Grid::default()",
                path.display()
            );
        };
        if dr > TOLERANCE || dm > TOLERANCE {
            bail!(
                "{} is stale: max |Δr*| = {dr:e}, max |Δmargin| = {dm:e} (tolerance {TOLERANCE:e}); \
                 run `cargo xtask kappa-table`",
                path.display()
            );
        }
        println!(
            "kappa-table --check: ok ({} nodes, max |Δr*| = {dr:e}, max |Δmargin| = {dm:e}) in {:.1} s",
            grid.nodes(),
            start.elapsed().as_secs_f64()
        );
    } else {
        std::fs::write(&path, table.to_text())
            .with_context(|| format!("writing {}", path.display()))?;
        println!(
            "wrote {} in {:.1} s",
            path.display(),
            start.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
