//! Lengths over every scale: P is invariant under scaling all lengths together, so the
//! quadrature rescales them by a power of two and forms the products and differences
//! whose plain forms would over- or underflow or cancel.

/// From R/σ_max above this, the chord's rounding (≈ 2.2e-16·R in absolute terms) would
/// exceed 2e-12·σ_max, so the integrand forms m₁ − chord from m₁ − R and the chord's
/// deficit x₂²/(R + chord) instead (no cancellation of two large numbers).
pub(super) const FAR_RATIO: f64 = 1e4;

/// √(a² + b²) for a, b ≥ 0 (or NaN): the plain formula where the squares can neither
/// overflow nor lose a subnormal, else `f64::hypot`.
#[inline(always)]
pub(super) fn hypot(a: f64, b: f64) -> f64 {
    let big = a.max(b);
    if (1e-140..=1e140).contains(&big) {
        (a * a + b * b).sqrt()
    } else {
        a.hypot(b)
    }
}

/// √(p·q), as √p·√q where the product could over- or underflow (`split`).
#[inline(always)]
pub(super) fn root_product(p: f64, q: f64, split: bool) -> f64 {
    if split {
        p.sqrt() * q.sqrt()
    } else {
        (p * q).sqrt()
    }
}

/// Lengths rescaled by a power of two (exact; P is scale invariant) so that σ_max is
/// near 1 where that keeps the largest length below 2⁹⁰⁰, else so that it is 2⁹⁰⁰.
pub(super) fn normalise(m1: f64, m2: f64, s1: f64, s2: f64, r: f64) -> (f64, f64, f64, f64, f64) {
    let big = r.max(m1).max(m2);
    let lim = 2f64.powi(400);
    if s1 >= 1.0 / lim && s1 <= lim && big <= lim * lim {
        return (m1, m2, s1, s2, r);
    }
    let exp = |x: f64| x.log2().floor() as i32;
    let k = (-exp(s1)).min(900 - exp(big));
    // Two half-steps, each a normal power of two.
    let (f, g) = (2f64.powi(k / 2), 2f64.powi(k - k / 2));
    let sc = |x: f64| x * f * g;
    (sc(m1), sc(m2), sc(s1), sc(s2), sc(r))
}

/// m₁ − chord for the chord √(R² − x₂²) at x₂: directly, or (far from the disc's scale)
/// as (m₁ − R) + x₂²/(R + chord) where the chord is long (≥ R/2) and the direct
/// difference would cancel.
#[inline(always)]
pub(super) fn chord_gap(m1: f64, r: f64, x2: f64, chord: f64, far: bool) -> f64 {
    if far && chord >= 0.5 * r {
        // x₂·(x₂/(R + chord)): no overflow of x₂² for lengths up to 2⁹⁰⁰.
        (m1 - r) + x2 * (x2 / (r + chord))
    } else {
        m1 - chord
    }
}
