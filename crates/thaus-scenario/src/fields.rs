//! The checks and conversions every section shares: standard deviations against
//! [`MIN_STD`](crate::MIN_STD)/[`MAX_STD`](crate::MAX_STD), steps, counts, the presence of
//! kind-specific keys, diagonal covariances, and the renaming of a lower crate's error to
//! the file's key path. One home for them, so that a key is checked and named the same way
//! in `[world]`, `[planning]` and the channel sections.

use nalgebra::{SMatrix, SVector};
use thaus_core::InputError;
use thaus_core::validate::{self, compact, out_of_range};

/// A standard deviation: finite, `>= 0` (or `> 0` unless `zero_ok`), and if non-zero
/// between [`MIN_STD`](crate::MIN_STD) and [`MAX_STD`](crate::MAX_STD).
pub(crate) fn std_dev(field: &str, s: f64, zero_ok: bool) -> Result<f64, InputError> {
    if zero_ok {
        validate::non_negative(field, s)?;
    } else {
        validate::positive(field, s)?;
    }
    if s != 0.0 && !(crate::MIN_STD..=crate::MAX_STD).contains(&s) {
        let zero = if zero_ok { "0 or " } else { "" };
        return Err(out_of_range(
            field,
            s,
            &format!(
                "{zero}in [{}, {}] (a standard deviation)",
                compact(crate::MIN_STD),
                compact(crate::MAX_STD)
            ),
        ));
    }
    Ok(s)
}

/// Standard deviations `field[i]`, each checked by [`std_dev`].
pub(crate) fn std_devs(field: &str, v: &[f64], zero_ok: bool) -> Result<(), InputError> {
    for (i, s) in v.iter().enumerate() {
        std_dev(&format!("{field}[{i}]"), *s, zero_ok)?;
    }
    Ok(())
}

/// Numbers `field[i]`, each finite.
pub(crate) fn finite_all(field: &str, v: &[f64]) -> Result<(), InputError> {
    for (i, x) in v.iter().enumerate() {
        validate::finite(&format!("{field}[{i}]"), *x)?;
    }
    Ok(())
}

/// A step (s): finite, > 0 and at most [`MAX_DT`](crate::MAX_DT).
pub(crate) fn step(field: &str, dt: f64) -> Result<f64, InputError> {
    validate::positive(field, dt)?;
    if dt > crate::MAX_DT {
        return Err(out_of_range(
            field,
            dt,
            &format!("<= {} s", compact(crate::MAX_DT)),
        ));
    }
    Ok(dt)
}

/// A count in `[1, max]` (substeps, stages, divers).
pub(crate) fn count(field: &str, n: usize, max: usize) -> Result<usize, InputError> {
    if n == 0 || n > max {
        return Err(out_of_range(
            field,
            n as f64,
            &format!("an integer in [1, {max}]"),
        ));
    }
    Ok(n)
}

/// At most [`MAX_DIVERS`](crate::MAX_DIVERS) divers in the list `field`.
pub(crate) fn divers_count(field: &str, n: usize) -> Result<usize, InputError> {
    if n > crate::MAX_DIVERS {
        return Err(InputError::Invalid {
            field: field.to_owned(),
            value: format!("{n} divers"),
            reason: format!(
                "at most {} divers (every diver adds chance constraints at every stage of the plan \
                 and a filter to every step of a run)",
                crate::MAX_DIVERS
            ),
        });
    }
    Ok(n)
}

/// The error of a key that is required but absent.
pub(crate) fn missing(field: &str, reason: impl Into<String>) -> InputError {
    InputError::Invalid {
        field: field.to_owned(),
        value: "missing".into(),
        reason: reason.into(),
    }
}

/// `field` must be given for a `kind = "kind"` entry.
pub(crate) fn must<T>(field: &str, kind: &str, v: &Option<T>) -> Result<(), InputError> {
    match v {
        Some(_) => Ok(()),
        None => Err(missing(field, format!("required for kind = \"{kind}\""))),
    }
}

/// `field` must not be given for a `kind = "kind"` entry.
pub(crate) fn must_not<T>(field: &str, kind: &str, v: &Option<T>) -> Result<(), InputError> {
    match v {
        None => Ok(()),
        Some(_) => Err(InputError::Invalid {
            field: field.into(),
            value: "given".into(),
            reason: format!("does not apply to kind = \"{kind}\""),
        }),
    }
}

/// `diag(σ²)`: the covariance of independent components of standard deviations `std`.
pub(crate) fn diag<const N: usize>(std: &[f64; N]) -> SMatrix<f64, N, N> {
    SMatrix::from_diagonal(&SVector::from_iterator(std.iter().map(|s| s * s)))
}

/// An error of a lower crate: its [`InputError`], which names the lower crate's own field,
/// or any other failure, which names none.
pub(crate) trait LowerError: std::fmt::Display + Sized {
    /// The input error inside, or `self` back.
    fn into_input(self) -> Result<InputError, Self>;
}

impl LowerError for InputError {
    fn into_input(self) -> Result<InputError, Self> {
        Ok(self)
    }
}

impl LowerError for thaus_dynamics::DynamicsError {
    fn into_input(self) -> Result<InputError, Self> {
        match self {
            Self::Input(e) => Ok(e),
            e => Err(e),
        }
    }
}

impl LowerError for thaus_diver::DiverError {
    fn into_input(self) -> Result<InputError, Self> {
        match self {
            Self::Input(e) => Ok(e),
            e => Err(e),
        }
    }
}

impl LowerError for thaus_sim::SimError {
    fn into_input(self) -> Result<InputError, Self> {
        use thaus_sim::SimError as S;
        match self {
            S::Input(e)
            | S::Dynamics(thaus_dynamics::DynamicsError::Input(e))
            | S::Diver(thaus_diver::DiverError::Input(e))
            | S::Estimation(thaus_sim::estimation::EstimationError::Input(e))
            | S::Reactive(thaus_sim::reactive::ReactiveError::Input(e))
            | S::Rhc(thaus_rhc::RhcError::Input(e)) => Ok(e),
            e => Err(e),
        }
    }
}

/// A lower crate's error raised while converting the section at `path`, with its field
/// renamed to the full key path `path.field` (unless it already is one); any other
/// failure is reported under `path` itself.
pub(crate) fn prefixed(path: &str, e: impl LowerError) -> InputError {
    match e.into_input() {
        Ok(e) => e.map_field(|f| {
            if f == path || f.starts_with(&format!("{path}.")) {
                f.to_owned()
            } else {
                format!("{path}.{f}")
            }
        }),
        Err(other) => InputError::Invalid {
            field: path.to_owned(),
            value: String::new(),
            reason: other.to_string(),
        },
    }
}

/// `e` with its field renamed to `field` (for an error of a lower crate about a value
/// the file gave under another key).
pub(crate) fn rename(field: &str, e: InputError) -> InputError {
    e.map_field(|_| field.to_owned())
}
