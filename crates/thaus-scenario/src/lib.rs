//! Scenario files: the data that the CLI, the tests, the benchmarks and `cargo xtask repro`
//! all read (spec §5).
//!
//! A scenario is a TOML file under `data/scenarios/`. It has a `name`, a `description`,
//! and one section per kind of experiment it configures; [`load`] parses it with serde
//! (`deny_unknown_fields` everywhere: an unknown key is an error, never ignored), then
//! validates every number, and returns a [`Scenario`] or the first problem found as a
//! [`ScenarioError`] that names the file, the key and the value.
//!
//! Loading never panics on any input, and builds nothing half way: a scenario is either
//! wholly valid or rejected. Beyond each key's own range, a few limits refuse numbers that
//! can only be typos — [`MAX_DT`], [`MAX_SUBSTEPS`], [`MIN_STD`]/[`MAX_STD`],
//! [`MAX_RADIUS`], [`MAX_DIVER_STEPS`], and the planner's `thaus_rhc::MAX_HORIZON` —
//! so that no valid file overflows a variance or asks for more memory or time than a run
//! can have (docs/fuzzing.md).

use std::path::{Path, PathBuf};

use serde::Deserialize;
use thaus_core::InputError;

pub mod channels;
pub use channels::{IdentificationSpec, StationKeepingSpec};
pub mod world;
pub use world::{ClosedLoop, ControllerSpec, DiverSpec, MetricsSpec, WorldSpec};
pub mod planning;
pub use planning::PlanningSpec;

/// The longest step accepted for `world.dt` and `planning.dt` (s). The vehicle's time
/// constants are 0.4–4.6 s (Tables I, II); a step of minutes is a unit slip (ms for s).
pub const MAX_DT: f64 = 60.0;
/// The most RK4 substeps per step (`world.substeps`, `planning.robot.substeps`).
pub const MAX_SUBSTEPS: usize = 1000;
/// The smallest positive standard deviation accepted (any unit); 0 stays allowed where
/// the key allows no noise. Smaller ones square below 1e-18 and make filters singular.
pub const MIN_STD: f64 = 1e-9;
/// The largest standard deviation accepted (any unit): its square stays far from
/// overflow after scaling with dt.
pub const MAX_STD: f64 = 1e9;
/// The largest robot or diver radius accepted (m): the bodies are a metre across; a
/// radius of kilometres is a unit slip, and far outside κ's table.
pub const MAX_RADIUS: f64 = 100.0;
/// The most steps × divers of a closed-loop run (`world.duration / world.dt` times the
/// number of `[[divers]]`, at least 1): a run keeps its whole log in memory, about
/// 1.2 kB per step with one diver, so 10⁶ (69 h at 0.25 s) is about 1.2 GB.
pub const MAX_DIVER_STEPS: f64 = 1e6;

/// A standard deviation: finite, `>= 0` (or `> 0` unless `zero_ok`), and if non-zero
/// between [`MIN_STD`] and [`MAX_STD`].
pub(crate) fn std_dev(field: &str, s: f64, zero_ok: bool) -> Result<f64, InputError> {
    if zero_ok {
        thaus_core::validate::non_negative(field, s)?;
    } else {
        thaus_core::validate::positive(field, s)?;
    }
    if s != 0.0 && !(MIN_STD..=MAX_STD).contains(&s) {
        let zero = if zero_ok { "0 or " } else { "" };
        return Err(thaus_core::validate::out_of_range(
            field,
            s,
            &format!("{zero}in [{MIN_STD:e}, {MAX_STD:e}] (a standard deviation)"),
        ));
    }
    Ok(s)
}

/// A problem with a scenario file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{path}: cannot read: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        error: std::io::Error,
    },
    /// The TOML is malformed, has an unknown key, a wrong type or a missing field.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message, which names the key (and the line).
        message: String,
    },
    /// A value is out of range or inconsistent.
    #[error("{path}: {error}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the key and the value.
        error: InputError,
    },
}

/// A validated scenario.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name, e.g. `S1`.
    pub name: String,
    /// One sentence saying what the scenario is for.
    pub description: String,
    /// S1: identification round trips of the decoupled channels.
    pub identification: Option<IdentificationSpec>,
    /// S2: PID station keeping on the decoupled channels.
    pub station_keeping: Option<StationKeepingSpec>,
    /// S3, S4: the true world of a closed-loop run (`[world]`).
    pub world: Option<WorldSpec>,
    /// S3, S4: the divers of the true world (`[[divers]]`).
    pub divers: Option<Vec<DiverSpec>>,
    /// S3, S4: the controllers to run (`[[controllers]]`).
    pub controllers: Option<Vec<ControllerSpec>>,
    /// S3, S4: how a run is judged (`[metrics]`).
    pub metrics: Option<MetricsSpec>,
    /// S5, B1: a receding-horizon planning problem (`[planning]`).
    pub planning: Option<PlanningSpec>,
}

impl Scenario {
    /// Checks every section; the first problem is returned, naming its key.
    pub fn validate(&self) -> Result<(), InputError> {
        if self.name.trim().is_empty() {
            return Err(InputError::Invalid {
                field: "name".into(),
                value: format!("{:?}", self.name),
                reason: "must not be empty".into(),
            });
        }
        if let Some(s) = &self.identification {
            s.validate("identification")?;
        }
        if let Some(s) = &self.station_keeping {
            s.validate("station_keeping")?;
        }
        // [planning] first: the closed loop's planning controllers are built from it.
        if let Some(s) = &self.planning {
            s.validate("planning")?;
        }
        world::validate_sections(self)?;
        Ok(())
    }
}

/// Parses and validates scenario text; `path` is used in messages only.
pub fn parse(path: &Path, text: &str) -> Result<Scenario, ScenarioError> {
    let scenario: Scenario = toml::from_str(text).map_err(|e| ScenarioError::Parse {
        path: path.to_owned(),
        // toml's messages span several lines (with a source excerpt); keep them on one.
        message: one_line(&e.to_string()),
    })?;
    scenario
        .validate()
        .map_err(|error| ScenarioError::Invalid {
            path: path.to_owned(),
            error,
        })?;
    Ok(scenario)
}

/// Reads, parses and validates a scenario file.
pub fn load(path: impl AsRef<Path>) -> Result<Scenario, ScenarioError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|error| ScenarioError::Io {
        path: path.to_owned(),
        error,
    })?;
    parse(path, &text)
}

fn one_line(s: &str) -> String {
    // A lone \r is a line break to a terminal too, and the parser quotes the file's own
    // bytes: any other control character there is shown escaped, not sent to the terminal.
    let joined = s
        .split(['\n', '\r'])
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join(" ");
    let mut out = String::with_capacity(joined.len());
    for c in joined.chars() {
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_key_is_an_error_naming_it() {
        let e = parse(
            Path::new("x.toml"),
            "name = \"a\"\ndescription = \"b\"\nbogus = 1\n",
        )
        .unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("x.toml") && msg.contains("bogus"), "{msg}");
        assert!(!msg.contains('\n'));
    }

    #[test]
    fn empty_name_is_invalid() {
        let e = parse(Path::new("x.toml"), "name = \" \"\ndescription = \"b\"\n").unwrap_err();
        assert!(matches!(e, ScenarioError::Invalid { .. }));
    }
}
