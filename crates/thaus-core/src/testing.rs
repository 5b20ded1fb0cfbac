//! The one tolerance helper of the project's tests.

/// Panics unless `|expected − actual| ≤ abs + rel·|expected|`.
///
/// # Panics
/// When the values differ by more than the tolerance, or either is NaN; this is a test
/// helper, and the panic is the test failing.
#[track_caller]
pub fn assert_close(expected: f64, actual: f64, rel: f64, abs: f64) {
    let tol = abs + rel * expected.abs();
    let err = (expected - actual).abs();
    assert!(
        err <= tol,
        "expected {expected:e}, got {actual:e}: error {err:e} > tolerance {tol:e} (rel {rel:e}, abs {abs:e})"
    );
}

/// Whether `|expected − actual| ≤ abs + rel·|expected|` (for property tests that
/// return a boolean or need the message themselves).
#[inline]
pub fn is_close(expected: f64, actual: f64, rel: f64, abs: f64) -> bool {
    (expected - actual).abs() <= abs + rel * expected.abs()
}
