//! The `thaus` command-line tool.
//!
//! Every command prints its result to standard output (JSON where the result is data).
//! Any failure — a bad argument, a bad scenario file, a numerical failure — prints one
//! line `error: …` to standard error and exits with status 2; nothing is written to an
//! output directory on error.

mod campaign;
mod chance;
mod journal;
mod out;
mod plan;
mod recording;
mod run;
mod serve;

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand};
pub use thaus::core::validate::compact;

/// THAUS: diver-relative navigation for a small hovering AUV.
#[derive(Debug, Parser)]
#[command(name = "thaus", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Scenario files.
    #[command(subcommand)]
    Scenario(ScenarioCommand),
    /// The collision κ for a combined covariance (table and small-object), as JSON.
    Kappa(chance::KappaArgs),
    /// The exact probability that the combined disc overlaps, as JSON.
    CollisionProbability(chance::CollisionArgs),
    /// Run a closed-loop scenario; write truth.csv, divers.csv, summary.json, paths.svg,
    /// measurements.csv and controls.csv (the replay of thaus serve); --mcap FILE records
    /// it for Foxglove.
    Run(run::RunArgs),
    /// One receding-horizon solve of a scenario's planning problem, as JSON.
    Plan(plan::PlanArgs),
    /// Run N closed-loop episodes per controller in parallel; write episodes.csv,
    /// timing.csv, summary.json, records.jsonl. `campaign merge` pools shards.
    Campaign(campaign::CampaignCommand),
    /// Serve one controller of a closed-loop scenario live: JSON Lines on standard input
    /// and output, or TCP with --listen (docs/serve.md).
    Serve(serve::ServeArgs),
}

#[derive(Debug, Subcommand)]
enum ScenarioCommand {
    /// Load and validate a scenario file; report its first problem.
    Check {
        /// The TOML file.
        file: PathBuf,
    },
}

/// Runs the command; `Some(status)` for a command that stopped early on a signal.
fn run(cli: Cli) -> Result<Option<u8>> {
    match cli.command {
        Command::Scenario(ScenarioCommand::Check { file }) => {
            let s = thaus::scenario::load(&file)?;
            println!("{}: ok ({}: {})", file.display(), s.name, s.description);
            Ok(None)
        }
        Command::Kappa(args) => chance::kappa(&args).map(|()| None),
        Command::CollisionProbability(args) => chance::collision_probability(&args).map(|()| None),
        Command::Run(args) => run::run(&args).map(|()| None),
        Command::Plan(args) => plan::plan(&args).map(|()| None),
        Command::Campaign(cmd) => campaign::command(&cmd),
        Command::Serve(args) => serve::serve(&args).map(|()| None),
    }
}

/// The closed loop of `scenario` (read from `path`), for the commands that run one.
fn closed_loop(
    scenario: &thaus::scenario::Scenario,
    path: &std::path::Path,
) -> Result<thaus::scenario::ClosedLoop> {
    scenario.closed_loop()?.ok_or_else(|| {
        anyhow::anyhow!(
            "{}: not a closed-loop scenario (no [world] section)",
            path.display()
        )
    })
}

/// The longest message printed: a scenario file's line can be megabytes long, and an
/// error that quotes it shows only its start and end.
const MAX_MESSAGE: usize = 600;

/// `s` cut to at most [`MAX_MESSAGE`] characters, keeping its start and end.
fn excerpt(s: &str) -> String {
    let n = s.chars().count();
    if n <= MAX_MESSAGE {
        return s.to_owned();
    }
    let head: String = s.chars().take(MAX_MESSAGE * 2 / 3).collect();
    let tail: String = s.chars().skip(n - MAX_MESSAGE / 3).collect();
    format!(
        "{head} … [{} characters left out] … {tail}",
        n - head.chars().count() - tail.chars().count()
    )
}

/// clap's error on one line: its message, the usage line it shows and its tip, without
/// the blank lines and the help pointer.
fn clap_line(text: &str) -> String {
    let mut out = String::new();
    for l in text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with("For more information"))
    {
        if !out.is_empty() {
            out.push_str(if out.ends_with(':') { " " } else { "; " });
        }
        out.push_str(l);
    }
    out
}

/// `s` with every long run of digits that reads as a number (a float's full decimal
/// expansion, as a lower crate's message prints it) in [`compact`] form.
fn compact_numbers(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut run = String::new();
    let flush = |run: &mut String, out: &mut String| {
        let digits = run.chars().filter(char::is_ascii_digit).count();
        match run.parse::<f64>() {
            Ok(x) if digits > 24 => out.push_str(&compact(x)),
            _ => out.push_str(run),
        }
        run.clear();
    };
    for c in s.chars() {
        if c.is_ascii_digit() || c == '.' || (c == '-' && run.is_empty()) {
            run.push(c);
        } else {
            flush(&mut run, &mut out);
            out.push(c);
        }
    }
    flush(&mut run, &mut out);
    out
}

/// `s` on one line: line breaks become spaces, other control characters are escaped.
fn one_line(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '\n' | '\r' => out.push(' '),
            c if c.is_control() => out.extend(c.escape_default()),
            c => out.push(c),
        }
    }
    out
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) {
                let _ = e.print();
                return ExitCode::SUCCESS;
            }
            let line = clap_line(&e.render().to_string());
            let line = if line.is_empty() {
                "error: bad arguments".to_owned()
            } else {
                line
            };
            eprintln!("{}", excerpt(&compact_numbers(&one_line(&line))));
            return ExitCode::from(2);
        }
    };
    match run(cli) {
        Ok(None) => ExitCode::SUCCESS,
        Ok(Some(status)) => ExitCode::from(status),
        Err(e) => {
            // `{:#}` joins the causes on one line; a file name or a value may still hold
            // a line break or a control character.
            eprintln!(
                "error: {}",
                excerpt(&compact_numbers(&one_line(&format!("{e:#}"))))
            );
            ExitCode::from(2)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_numbers_in_messages_become_compact() {
        assert_eq!(compact(1e-320), "1e-320");
        assert_eq!(compact(1e300), "1e300");
        assert_eq!(compact(0.25), "0.25");
        assert_eq!(compact(0.49999999999996775), "0.49999999999996775");
        let tiny = format!("dt = {}: must be > 0", 1e-320);
        assert!(tiny.len() > 300);
        assert_eq!(compact_numbers(&tiny), "dt = 1e-320: must be > 0");
        let huge = format!("radius = -{}, seed 18446744073709551615", 1e300);
        assert_eq!(
            compact_numbers(&huge),
            "radius = -1e300, seed 18446744073709551615"
        );
        assert_eq!(
            compact_numbers("line 12, column 3.5"),
            "line 12, column 3.5"
        );
    }

    #[test]
    fn long_messages_are_cut_to_an_excerpt() {
        let long = format!("start {} end", "x".repeat(50_000_000));
        let e = excerpt(&long);
        assert!(e.chars().count() < MAX_MESSAGE + 60, "{}", e.len());
        assert!(e.starts_with("start ") && e.ends_with(" end"));
        assert!(e.contains("characters left out"));
        assert_eq!(excerpt("short"), "short");
    }
}
