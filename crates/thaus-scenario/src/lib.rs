//! Scenario files: the data that the CLI, the tests, the benchmarks and `cargo xtask repro`
//! all read (docs/spec.md §5).
//!
//! A scenario is a TOML file under `data/scenarios/`. It has a `name`, a `description`,
//! optionally the hull of its vehicle (`[vehicle]`, module [`vehicle`]; Table IV when
//! absent), and one section per kind of experiment it configures; [`load`] parses it with serde
//! (`deny_unknown_fields` everywhere: an unknown key is an error, never ignored), then
//! validates every number, and returns a [`Scenario`] or the first problem found as a
//! [`ScenarioError`] that names the file, the key and the value.
//!
//! Loading never panics on any input, and builds nothing half way: a scenario is either
//! wholly valid or rejected. A fixed-length array must have exactly its length
//! (`q = [1.0, 1.0, nan]` for the two weights of `q` is an error, not `[1, 1]`), and a
//! section or inline table must be written with named keys (`walls = [-2, 8, -4, 4]` is an
//! error). Beyond each key's own range, a few limits refuse numbers that can only be typos
//! or that bound the work — [`MAX_FILE_BYTES`], [`MAX_DT`], [`MAX_SUBSTEPS`],
//! [`MIN_STD`]/[`MAX_STD`], [`MAX_PRIOR_RATIO`], [`MAX_RADIUS`], [`MAX_DIVERS`],
//! [`MAX_SWIMMER_SPEED`], [`MAX_SWIMMER_TURN_RATE`], [`obstacles::MAX_OBSTACLES`],
//! [`MAX_DIVER_STEPS`], [`vehicle::MAX_HULL_COEFFICIENT`], and the planner's `thaus_rhc::MAX_HORIZON` — so that no valid file
//! overflows a variance, fails in a filter, or asks for more memory or time than a run can
//! have (docs/fuzzing.md). Every message names the file, the key and the value.
//!
//! ```
//! let text = r#"
//! name = "S2-mini"
//! description = "PID station keeping on the surge channel alone"
//! "#;
//! let s = thaus_scenario::parse(std::path::Path::new("mini.toml"), text)?;
//! assert_eq!(s.name, "S2-mini");
//! assert!(s.world.is_none() && s.planning.is_none());
//!
//! let bad = text.replace("name = \"S2-mini\"", "name = \"\"");
//! let e = thaus_scenario::parse(std::path::Path::new("mini.toml"), &bad).unwrap_err();
//! assert!(e.to_string().starts_with("mini.toml: name = \"\": "));
//! # Ok::<(), thaus_scenario::ScenarioError>(())
//! ```

use std::io::Read;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use thaus_core::InputError;

pub mod channels;
pub mod current;
pub use channels::{IdentificationSpec, StationKeepingSpec};
pub use current::CurrentSpec;
mod de;
mod fields;
pub mod obstacles;
pub mod world;
pub use world::{ClosedLoop, ControllerSpec, DiverSpec, MetricsSpec, WorldSpec};
pub mod planning;
pub use planning::{PlanningSpec, time_budget};
pub mod vehicle;
pub use vehicle::{Hulls, VehicleSpec};

/// The largest scenario file read (bytes): the shipped files are under 10 kB, and a file
/// of [`MAX_DIVERS`] divers in each list stays far below it. [`load`] reads at most this
/// many bytes (and one more, to tell), so that a device such as `/dev/zero` is refused
/// instead of read without end.
pub const MAX_FILE_BYTES: u64 = 1 << 20;
/// The most divers of a list, `[[divers]]` of a closed loop or `[[planning.divers]]`:
/// every diver adds a chance constraint at every stage of a plan and a filter to every
/// step of a run, so that thousands of divers make `thaus plan` run for minutes.
pub const MAX_DIVERS: usize = 16;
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
/// The widest initial belief of `[planning]` accepted, relative to its measurement: the
/// initial standard deviation of each measured component (the robot's x, y and ψ, a
/// diver's x and y) at most this many times the measurement's. A Kalman update of a prior
/// of standard deviation σ₀ by a measurement of σ_m computes the updated variance as a
/// difference of terms σ₀²/σ_m² times larger, so with ratios of 1e9 and more the
/// partially closed-loop propagation failed on "innovation covariance is not positive
/// definite" (a diver of std 1e9 measured at 0.1 m; a robot of 1e3 measured at 1e-7).
pub const MAX_PRIOR_RATIO: f64 = 1e6;
/// The largest robot or diver radius accepted (m): the bodies are a metre across; a
/// radius of kilometres is a unit slip, and far outside κ's table.
pub const MAX_RADIUS: f64 = 100.0;
/// The largest `max_speed` of a swimmer diver accepted (m/s): ten times a diver's sprint;
/// beyond, a unit slip.
pub const MAX_SWIMMER_SPEED: f64 = 10.0;
/// The largest `max_turn_rate` of a swimmer diver accepted (rad/s): a full turn in half
/// a second.
pub const MAX_SWIMMER_TURN_RATE: f64 = 4.0 * std::f64::consts::PI;
/// The most steps × divers of a closed-loop run (`world.duration / world.dt` times the
/// number of `[[divers]]`, at least 1): a run keeps its whole log in memory, about
/// 1.2 kB per step with one diver, so 10⁶ (69 h at 0.25 s) is about 1.2 GB.
pub const MAX_DIVER_STEPS: f64 = 1e6;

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
    /// The file is larger than [`MAX_FILE_BYTES`].
    #[error("{path}: larger than {limit} bytes (the most a scenario file may have)")]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// [`MAX_FILE_BYTES`].
        limit: u64,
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
    /// The hull of every model in the file (`[vehicle]`); Table IV when absent.
    #[serde(default, deserialize_with = "crate::de::table_opt")]
    pub vehicle: Option<VehicleSpec>,
    /// The water current of the site (`[current]`, module [`current`]); still water when
    /// absent.
    #[serde(default, deserialize_with = "crate::de::table_opt")]
    pub current: Option<CurrentSpec>,
    /// S1: identification round trips of the decoupled channels.
    #[serde(default, deserialize_with = "crate::de::table_opt")]
    pub identification: Option<IdentificationSpec>,
    /// S2: PID station keeping on the decoupled channels.
    #[serde(default, deserialize_with = "crate::de::table_opt")]
    pub station_keeping: Option<StationKeepingSpec>,
    /// S3, S4: the true world of a closed-loop run (`[world]`).
    #[serde(default, deserialize_with = "crate::de::table_opt")]
    pub world: Option<WorldSpec>,
    /// S3, S4: the divers of the true world (`[[divers]]`).
    #[serde(default, deserialize_with = "crate::de::table_vec_opt")]
    pub divers: Option<Vec<DiverSpec>>,
    /// S3, S4: the controllers to run (`[[controllers]]`).
    #[serde(default, deserialize_with = "crate::de::table_vec_opt")]
    pub controllers: Option<Vec<ControllerSpec>>,
    /// S3, S4: how a run is judged (`[metrics]`).
    #[serde(default, deserialize_with = "crate::de::table_opt")]
    pub metrics: Option<MetricsSpec>,
    /// S5, B1: a receding-horizon planning problem (`[planning]`).
    #[serde(default, deserialize_with = "crate::de::table_opt")]
    pub planning: Option<PlanningSpec>,
}

impl Scenario {
    /// Checks every section; the first problem is returned, naming its key.
    ///
    /// # Errors
    ///
    /// `InputError` naming `name` when the name is blank, or the first bad key of a section, as
    /// `VehicleSpec::hulls`, `IdentificationSpec::validate`, `StationKeepingSpec::validate` and
    /// `PlanningSpec::validate` name it, or as the closed-loop sections (`[world]`, `[[divers]]`,
    /// `[[controllers]]`, `[metrics]`, all four or none) do.
    pub fn validate(&self) -> Result<(), InputError> {
        if self.name.trim().is_empty() {
            return Err(InputError::Invalid {
                field: "name".into(),
                value: format!("{:?}", self.name),
                reason: "must not be empty".into(),
            });
        }
        // [vehicle] first: every model below is built on its hulls.
        let hulls = self.hulls()?;
        if let Some(c) = &self.current {
            c.validate()?;
        }
        if let Some(s) = &self.identification {
            s.validate("identification")?;
        }
        if let Some(s) = &self.station_keeping {
            s.validate("station_keeping")?;
        }
        // [planning] first: the closed loop's planning controllers are built from it.
        if let Some(s) = &self.planning {
            s.validate("planning", &hulls.model)?;
        }
        world::validate_sections(self)?;
        Ok(())
    }

    /// The water current's velocity (north, east; m/s), zero without `[current]`.
    pub fn current_velocity(&self) -> nalgebra::Vector2<f64> {
        self.current
            .as_ref()
            .map_or_else(nalgebra::Vector2::zeros, CurrentSpec::velocity)
    }

    /// The site's structures, `[[world.obstacles]]` (none without `[world]` or the key).
    ///
    /// # Errors
    ///
    /// `InputError` naming the first bad entry, as [`obstacles::obstacles`] names it (only
    /// for a `Scenario` that did not come through [`load`] or [`parse`]).
    pub fn site_obstacles(&self) -> Result<Vec<thaus_core::obstacle::Obstacle>, InputError> {
        let specs = self.world.as_ref().and_then(|w| w.obstacles.as_deref());
        obstacles::obstacles("world.obstacles", specs.unwrap_or_default())
    }

    /// The hulls of the file: `[vehicle]` for the truth, `[vehicle.model]` (else the same)
    /// for the controllers' models, Table IV for both without `[vehicle]`.
    ///
    /// # Errors
    ///
    /// `InputError` naming the first bad key of `[vehicle]`, as `VehicleSpec::hulls` names it
    /// (only for a `Scenario` that did not come through [`load`] or [`parse`]).
    pub fn hulls(&self) -> Result<Hulls, InputError> {
        self.vehicle
            .as_ref()
            .map_or(Ok(Hulls::default()), |v| v.hulls("vehicle"))
    }
}

/// Parses and validates scenario text; `path` is used in messages only.
///
/// # Errors
/// The text is not TOML, has an unknown key, a missing key or a value of the wrong type
/// or length ([`ScenarioError::Parse`]), or a value is out of range or inconsistent
/// ([`ScenarioError::Invalid`]).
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

/// Reads, parses and validates a scenario file of at most [`MAX_FILE_BYTES`] bytes.
///
/// # Errors
/// The file cannot be read or is not UTF-8 ([`ScenarioError::Io`]), is too large
/// ([`ScenarioError::TooLarge`]), or does not parse or validate (as [`parse`]).
pub fn load(path: impl AsRef<Path>) -> Result<Scenario, ScenarioError> {
    let path = path.as_ref();
    let io = |error| ScenarioError::Io {
        path: path.to_owned(),
        error,
    };
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(MAX_FILE_BYTES + 1).read_to_end(&mut bytes))
        .map_err(io)?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(ScenarioError::TooLarge {
            path: path.to_owned(),
            limit: MAX_FILE_BYTES,
        });
    }
    let text = String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        io(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("not UTF-8 text (an invalid byte at offset {at})"),
        ))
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
