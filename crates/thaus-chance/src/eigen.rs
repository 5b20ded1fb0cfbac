//! The closed-form eigen-decomposition of a symmetric 2×2 matrix, at every magnitude.

use nalgebra::{Matrix2, Vector2};

/// Largest entry magnitude that [`Eigen2::new`] decomposes without scaling: its square
/// and its square's reciprocal stay far from over- and underflow.
const SCALE_LIMIT: f64 = 3.2e144; // ≈ 2^480

/// The eigen-decomposition of a symmetric 2×2 matrix: λ₁ ≥ λ₂ and the unit eigenvector
/// of λ₁ (that of λ₂ is its rotation by +90°).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Eigen2 {
    /// The larger eigenvalue.
    pub(crate) l1: f64,
    /// The smaller eigenvalue.
    pub(crate) l2: f64,
    /// Unit eigenvector of `l1` (the major axis).
    pub(crate) v1: Vector2<f64>,
}

impl Eigen2 {
    /// Closed-form decomposition of the symmetric part of `m`.
    ///
    /// Entries whose squares would over- or underflow (largest magnitude outside
    /// [2⁻⁴⁸⁰, 2⁴⁸⁰]) are first scaled by a power of 4, exactly, and a determinant near
    /// underflow is replaced by the Schur complement, so that e.g. Σ = 1e-300·I or
    /// 1e300·I decompose like I.
    #[inline]
    pub(crate) fn new(m: &Matrix2<f64>) -> Self {
        let (a, b, c) = (m[(0, 0)], 0.5 * (m[(0, 1)] + m[(1, 0)]), m[(1, 1)]);
        let big = a.abs().max(b.abs()).max(c.abs());
        if !(1.0 / SCALE_LIMIT..=SCALE_LIMIT).contains(&big) {
            return Self::scaled(a, b, c, big);
        }
        Self::unscaled(a, b, c)
    }

    /// [`Self::new`] for extreme magnitudes: a, b, c scaled by 4⁻ᵏ ≈ 1/`big` (exact),
    /// decomposed, and the eigenvalues scaled back.
    #[cold]
    fn scaled(a: f64, b: f64, c: f64, big: f64) -> Self {
        if !big.is_finite() || big == 0.0 {
            // Non-finite (garbage) or zero: the unscaled formulas give NaN or zeros.
            return Self::unscaled(a, b, c);
        }
        let k = (big.log2() * 0.5).round() as i32;
        // 2^{−k} twice: each factor stays a normal number for |k| ≤ 512.
        let f = 2f64.powi(-k);
        let (a, b, c) = (a * f * f, b * f * f, c * f * f);
        let mut e = Self::unscaled(a, b, c);
        let g = 2f64.powi(k);
        e.l1 = e.l1 * g * g;
        e.l2 = e.l2 * g * g;
        e
    }

    /// The closed-form decomposition without range checks.
    #[inline]
    fn unscaled(a: f64, b: f64, c: f64) -> Self {
        let mean = 0.5 * (a + c);
        // sqrt rather than hypot: the entries are scaled away from overflow.
        let h = (0.25 * (a - c) * (a - c) + b * b).sqrt();
        let l1 = mean + h;
        // λ₂ = det/λ₁ avoids the cancellation of mean − h for thin ellipses.
        let det = a * c - b * b;
        let l2 = if l1.is_nan() || l1 <= 0.0 {
            mean - h
        } else if det.abs() >= 1e-290 {
            det / l1
        } else {
            // det near underflow: λ₂ = (a/λ₁)(c − b·(b/a)) for a ≥ c, the Schur complement
            // (|b/a| ≤ √(c/a) ≤ 1 for a positive semi-definite matrix: no underflow
            // beyond λ₂'s own).
            let (hi, lo) = if a >= c { (a, c) } else { (c, a) };
            if hi > 0.0 {
                (hi / l1) * (lo - b * (b / hi))
            } else {
                det / l1
            }
        };
        // Of the two candidate eigenvectors (λ₁ − c, b) and (b, λ₁ − a), take the longer.
        let (p, q) = ((l1 - c, b), (b, l1 - a));
        let (x, y) = if p.0 * p.0 + p.1 * p.1 >= q.0 * q.0 + q.1 * q.1 {
            p
        } else {
            q
        };
        let n = (x * x + y * y).sqrt();
        let v1 = if n > 0.0 {
            Vector2::new(x / n, y / n)
        } else {
            Vector2::new(1.0, 0.0)
        };
        Self { l1, l2, v1 }
    }

    /// The unit eigenvector of the smaller eigenvalue.
    #[inline]
    pub(crate) fn v2(&self) -> Vector2<f64> {
        Vector2::new(-self.v1.y, self.v1.x)
    }
}
