//! Validation of user input. Every check names the field and the offending value.

use nalgebra::SMatrix;

/// Bad input: which field, which value, and what is wrong with it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum InputError {
    /// A number that must be finite is NaN or infinite.
    #[error("{field} = {}: must be a finite number", compact(*.value))]
    NotFinite {
        /// The field, as a path such as `robot.mass`.
        field: String,
        /// The value given.
        value: f64,
    },
    /// A number outside its allowed range.
    #[error("{field} = {}: must be {expected}", compact(*.value))]
    OutOfRange {
        /// The field.
        field: String,
        /// The value given.
        value: f64,
        /// The allowed range, in words (e.g. `> 0`, `in (0, 0.5)`).
        expected: String,
    },
    /// A matrix that is not symmetric.
    #[error(
        "{field}: not symmetric (entry ({row}, {col}) = {} but ({col}, {row}) = {})",
        compact(*.a),
        compact(*.b)
    )]
    NotSymmetric {
        /// The field.
        field: String,
        /// Row of the offending entry.
        row: usize,
        /// Column of the offending entry.
        col: usize,
        /// Entry (row, col).
        a: f64,
        /// Entry (col, row).
        b: f64,
    },
    /// A matrix that is not positive (semi-)definite.
    #[error("{field}: not positive {kind} (smallest eigenvalue {min_eigenvalue:e})")]
    NotPositive {
        /// The field.
        field: String,
        /// `definite` or `semi-definite`.
        kind: &'static str,
        /// The smallest eigenvalue found.
        min_eigenvalue: f64,
    },
    /// Anything else wrong with a field, in words.
    #[error("{field} = {value}: {reason}")]
    Invalid {
        /// The field.
        field: String,
        /// The value given, as text.
        value: String,
        /// What is wrong.
        reason: String,
    },
}

impl InputError {
    /// The field this error names.
    pub fn field(&self) -> &str {
        match self {
            Self::NotFinite { field, .. }
            | Self::OutOfRange { field, .. }
            | Self::NotSymmetric { field, .. }
            | Self::NotPositive { field, .. }
            | Self::Invalid { field, .. } => field,
        }
    }

    /// The same error naming the field `f(field)` instead: for a loader that validates
    /// through a lower crate, whose messages name its own struct field, and reports the
    /// key of the file.
    pub fn map_field(mut self, f: impl FnOnce(&str) -> String) -> Self {
        let renamed = f(self.field());
        match &mut self {
            Self::NotFinite { field, .. }
            | Self::OutOfRange { field, .. }
            | Self::NotSymmetric { field, .. }
            | Self::NotPositive { field, .. }
            | Self::Invalid { field, .. } => *field = renamed,
        }
        self
    }
}

/// `value` as a message shows it: the shortest decimal that reads back as `value`, in
/// exponent form outside [1e-3, 1e6) so that a number stays short (`1e-320`, `1e300` and
/// `1e9`, not their digit expansions; `0.25`, not `2.5e-1`). Every message of THAUS, from
/// the library crates and the CLI, formats its numbers with it.
pub fn compact(value: f64) -> String {
    let magnitude = value.abs();
    if value == 0.0 || !value.is_finite() || (1e-3..1e6).contains(&magnitude) {
        format!("{value}")
    } else {
        format!("{value:e}")
    }
}

/// `value` if it is finite.
///
/// # Errors
///
/// `InputError::NotFinite` naming `field` when `value` is NaN or infinite.
pub fn finite(field: &str, value: f64) -> Result<f64, InputError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(InputError::NotFinite {
            field: field.to_owned(),
            value,
        })
    }
}

/// `value` if it is finite and > 0.
///
/// # Errors
///
/// `InputError::NotFinite` naming `field` when `value` is NaN or infinite, `InputError::OutOfRange`
/// (`> 0`) when it is ≤ 0.
pub fn positive(field: &str, value: f64) -> Result<f64, InputError> {
    finite(field, value)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(out_of_range(field, value, "> 0"))
    }
}

/// `value` if it is finite and ≥ 0.
///
/// # Errors
///
/// `InputError::NotFinite` naming `field` when `value` is NaN or infinite, `InputError::OutOfRange`
/// (`>= 0`) when it is negative.
pub fn non_negative(field: &str, value: f64) -> Result<f64, InputError> {
    finite(field, value)?;
    if value >= 0.0 {
        Ok(value)
    } else {
        Err(out_of_range(field, value, ">= 0"))
    }
}

/// `value` if it lies in the open interval (lo, hi).
///
/// # Errors
///
/// `InputError::NotFinite` naming `field` when `value` is NaN or infinite, `InputError::OutOfRange`
/// (`in (lo, hi)`) when it is ≤ `lo` or ≥ `hi`.
pub fn open_interval(field: &str, value: f64, lo: f64, hi: f64) -> Result<f64, InputError> {
    finite(field, value)?;
    if value > lo && value < hi {
        Ok(value)
    } else {
        Err(out_of_range(field, value, &format!("in ({lo}, {hi})")))
    }
}

/// An [`InputError::OutOfRange`].
pub fn out_of_range(field: &str, value: f64, expected: &str) -> InputError {
    InputError::OutOfRange {
        field: field.to_owned(),
        value,
        expected: expected.to_owned(),
    }
}

/// Relative tolerance of the symmetry check: |a_ij − a_ji| ≤ tol·(1 + max|a|).
const SYMMETRY_TOL: f64 = 1e-9;
/// Eigenvalue slack of the semi-definite check, relative to the largest |eigenvalue|.
const PSD_TOL: f64 = 1e-12;

fn symmetric<const N: usize>(field: &str, m: &SMatrix<f64, N, N>) -> Result<(), InputError> {
    for (i, v) in m.iter().enumerate() {
        finite(&format!("{field}[{}][{}]", i % N, i / N), *v)?;
    }
    let scale = 1.0 + m.amax();
    for r in 0..N {
        for c in (r + 1)..N {
            if (m[(r, c)] - m[(c, r)]).abs() > SYMMETRY_TOL * scale {
                return Err(InputError::NotSymmetric {
                    field: field.to_owned(),
                    row: r,
                    col: c,
                    a: m[(r, c)],
                    b: m[(c, r)],
                });
            }
        }
    }
    Ok(())
}

/// The smallest eigenvalue of the symmetric part of `m`.
fn min_eigenvalue<const N: usize>(m: &SMatrix<f64, N, N>) -> f64 {
    // Validation is not a hot path: a dynamic copy keeps this generic over N.
    let sym = nalgebra::DMatrix::from_iterator(N, N, ((m + m.transpose()) * 0.5).iter().copied());
    sym.symmetric_eigenvalues().min()
}

/// Checks that `m` is finite, symmetric and positive semi-definite.
///
/// # Errors
///
/// `InputError::NotFinite` naming the entry, as `field[r][c]`, when an entry is NaN or infinite;
/// `InputError::NotSymmetric` naming `field` when m_rc and m_cr differ by more than
/// 1e-9·(1 + max|m_ij|); `InputError::NotPositive` (`semi-definite`) when the smallest eigenvalue
/// of the symmetric part is below −1e-12·max|m_ij|.
pub fn psd<const N: usize>(field: &str, m: &SMatrix<f64, N, N>) -> Result<(), InputError> {
    symmetric(field, m)?;
    let lmin = min_eigenvalue(m);
    if lmin < -PSD_TOL * m.amax().max(f64::MIN_POSITIVE) {
        return Err(InputError::NotPositive {
            field: field.to_owned(),
            kind: "semi-definite",
            min_eigenvalue: lmin,
        });
    }
    Ok(())
}

/// Checks that `m` is finite, symmetric and positive definite.
///
/// # Errors
///
/// `InputError::NotFinite` naming the entry, as `field[r][c]`, when an entry is NaN or infinite;
/// `InputError::NotSymmetric` naming `field` when m_rc and m_cr differ by more than
/// 1e-9·(1 + max|m_ij|); `InputError::NotPositive` (`definite`, with the smallest eigenvalue) when
/// the Cholesky factorisation of the symmetric part fails.
pub fn pd<const N: usize>(field: &str, m: &SMatrix<f64, N, N>) -> Result<(), InputError> {
    symmetric(field, m)?;
    let sym = nalgebra::DMatrix::from_iterator(N, N, ((m + m.transpose()) * 0.5).iter().copied());
    if sym.cholesky().is_none() {
        return Err(InputError::NotPositive {
            field: field.to_owned(),
            kind: "definite",
            min_eigenvalue: min_eigenvalue(m),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix2;

    #[test]
    fn errors_name_field_and_value() {
        let e = positive("robot.mass", -1.0).unwrap_err();
        assert_eq!(e.to_string(), "robot.mass = -1: must be > 0");
        let e = finite("dt", f64::NAN).unwrap_err();
        assert!(e.to_string().contains("dt = NaN"));
        assert!(open_interval("delta", 0.5, 0.0, 0.5).is_err());
        assert!(open_interval("delta", 0.01, 0.0, 0.5).is_ok());
    }

    #[test]
    fn map_field_renames_every_variant() {
        let e = positive("mass", -1.0)
            .unwrap_err()
            .map_field(|f| format!("robot.{f}"));
        assert_eq!(e.field(), "robot.mass");
        assert_eq!(e.to_string(), "robot.mass = -1: must be > 0");
        let e = psd("w", &Matrix2::new(1.0, 2.0, 2.0, 1.0))
            .unwrap_err()
            .map_field(|_| "x".into());
        assert_eq!(e.field(), "x");
    }

    #[test]
    fn matrix_checks() {
        let good = Matrix2::new(1.0, 0.2, 0.2, 1.0);
        assert!(pd("s", &good).is_ok());
        let asym = Matrix2::new(1.0, 0.2, 0.3, 1.0);
        assert!(matches!(
            psd("s", &asym),
            Err(InputError::NotSymmetric { .. })
        ));
        let indefinite = Matrix2::new(1.0, 2.0, 2.0, 1.0);
        assert!(matches!(
            psd("s", &indefinite),
            Err(InputError::NotPositive { .. })
        ));
        let singular = Matrix2::new(1.0, 1.0, 1.0, 1.0);
        assert!(psd("s", &singular).is_ok());
        assert!(pd("s", &singular).is_err());
        let nan = Matrix2::new(1.0, f64::NAN, f64::NAN, 1.0);
        assert!(matches!(psd("s", &nan), Err(InputError::NotFinite { .. })));
    }
}
