//! The `thaus` command-line tool.
//!
//! Every command prints its result to standard output (JSON where the result is data).
//! Any failure — a bad argument, a bad scenario file, a numerical failure — prints one
//! line `error: …` to standard error and exits with status 2; nothing is written to an
//! output directory on error.

mod campaign;
mod chance;
mod plan;
mod run;

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand};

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
    /// Run a closed-loop scenario; write truth.csv, divers.csv, summary.json, paths.svg.
    Run(run::RunArgs),
    /// One receding-horizon solve of a scenario's planning problem, as JSON.
    Plan(plan::PlanArgs),
    /// Run N closed-loop episodes per controller in parallel; write episodes.csv,
    /// timing.csv, summary.json.
    Campaign(campaign::CampaignArgs),
}

#[derive(Debug, Subcommand)]
enum ScenarioCommand {
    /// Load and validate a scenario file; report its first problem.
    Check {
        /// The TOML file.
        file: PathBuf,
    },
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Scenario(ScenarioCommand::Check { file }) => {
            let s = thaus::scenario::load(&file)?;
            println!("{}: ok ({}: {})", file.display(), s.name, s.description);
            Ok(())
        }
        Command::Kappa(args) => chance::kappa(&args),
        Command::CollisionProbability(args) => chance::collision_probability(&args),
        Command::Run(args) => run::run(&args),
        Command::Plan(args) => plan::plan(&args),
        Command::Campaign(args) => campaign::campaign(&args),
    }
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
            let text = e.to_string();
            let first = text
                .lines()
                .find(|l| !l.trim().is_empty())
                .unwrap_or("bad arguments");
            eprintln!("{}", one_line(first.trim()));
            return ExitCode::from(2);
        }
    };
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // `{:#}` joins the causes on one line; a file name or a value may still hold
            // a line break or a control character.
            eprintln!("error: {}", one_line(&format!("{e:#}")));
            ExitCode::from(2)
        }
    }
}
