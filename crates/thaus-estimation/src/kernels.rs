//! The covariance kernels shared by the filter and the propagator: AΣAᵀ + W with one
//! triangle computed (the prediction of eq. 31 with erratum E5), the PCL posterior of
//! eq. 33, the factored innovation covariance S = CΣCᵀ + V and the Joseph-form update.
//!
//! Every covariance they return is exactly symmetric, so no caller symmetrises again.

use nalgebra::{SMatrix, SVector};

use crate::measurement::MeasurementMap;

/// (M + Mᵀ)/2: removes the rounding asymmetry that products of matrices accumulate.
#[inline]
fn symmetrise<const N: usize>(m: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    (m + m.transpose()) * 0.5
}

/// AΣAᵀ + W for symmetric Σ and W: the lower triangle is computed and mirrored, so the
/// result is exactly symmetric and the second product costs about half.
#[inline]
pub(crate) fn congruence<const N: usize>(
    a: &SMatrix<f64, N, N>,
    cov: &SMatrix<f64, N, N>,
    w: &SMatrix<f64, N, N>,
) -> SMatrix<f64, N, N> {
    // Column-major storage: the columns of (AΣ)ᵀ and Aᵀ are the rows of AΣ and A, so
    // each entry is a dot product of contiguous columns.
    let at = a.transpose();
    // Σ symmetric: (AΣ)ᵀ = ΣAᵀ, so no transpose of the product is needed.
    let tt = cov * at;
    let mut out = SMatrix::<f64, N, N>::zeros();
    for j in 0..N {
        for i in j..N {
            let v = tt.column(i).dot(&at.column(j)) + 0.5 * (w[(i, j)] + w[(j, i)]);
            out[(i, j)] = v;
            out[(j, i)] = v;
        }
    }
    out
}

/// The PCL posterior covariance of eq. 33, Σ − ΣCᵀS⁻¹CΣ with S = CΣCᵀ + V (which is
/// (I − KC)Σ at the optimal gain), one triangle computed and mirrored. For P ≤ 3, S⁻¹ is
/// the adjugate over the determinant, Σ − (CΣ)ᵀ adj(S) (CΣ) / det S: one division, off
/// the critical path (the products need only adj S), and no square root, where the
/// Cholesky factor puts P of each in a dependent chain. Larger P use
/// [`InnovationFactor`]. `None` if S is not numerically positive definite.
#[inline(always)]
pub(crate) fn pcl_posterior<const N: usize, const P: usize>(
    cov: &SMatrix<f64, N, N>,
    c: &MeasurementMap<N, P>,
    v: &SMatrix<f64, P, P>,
) -> Option<SMatrix<f64, N, N>> {
    if P > 3 {
        return InnovationFactor::new(cov, c, v).map(|f| f.posterior_cov(cov));
    }
    let cs = c.left(cov);
    let (adj, det) = spd_adjugate(&(c.right_t(&cs) + v))?;
    let r = 1.0 / det;
    let h = adj * cs;
    let mut out = *cov;
    for j in 0..N {
        for i in j..N {
            let e = out[(i, j)] - cs.column(i).dot(&h.column(j)) * r;
            out[(i, j)] = e;
            out[(j, i)] = e;
        }
    }
    Some(out)
}

/// The adjugate (transposed cofactor matrix) and the determinant of a symmetric
/// positive definite S with P ≤ 3, from its lower triangle, so that S⁻¹ = adj S / det S;
/// `None` if a leading minor is not positive (or not finite), i.e. S is not numerically
/// positive definite (Sylvester's criterion).
///
/// # Panics
/// If P > 3 (a programming error: callers check P).
#[inline(always)]
pub(crate) fn spd_adjugate<const P: usize>(
    s: &SMatrix<f64, P, P>,
) -> Option<(SMatrix<f64, P, P>, f64)> {
    // `!(x > 0)` also refuses NaN.
    let positive = |x: f64| x > 0.0 && x.is_finite();
    let mut adj = SMatrix::<f64, P, P>::zeros();
    let det = match P {
        1 => {
            adj[(0, 0)] = 1.0;
            s[(0, 0)]
        }
        2 => {
            let (a, b, d) = (s[(0, 0)], s[(1, 0)], s[(1, 1)]);
            if !positive(a) {
                return None;
            }
            adj[(0, 0)] = d;
            adj[(1, 1)] = a;
            adj[(0, 1)] = -b;
            adj[(1, 0)] = -b;
            a * d - b * b
        }
        3 => {
            let (a, b, c) = (s[(0, 0)], s[(1, 0)], s[(2, 0)]);
            let (d, e, f) = (s[(1, 1)], s[(2, 1)], s[(2, 2)]);
            let c00 = d * f - e * e;
            let c10 = c * e - b * f;
            let c20 = b * e - c * d;
            let c21 = b * c - a * e;
            let minor = a * d - b * b;
            if !(positive(a) && positive(minor)) {
                return None;
            }
            let cof = [
                [c00, c10, c20],
                [c10, a * f - c * c, c21],
                [c20, c21, minor],
            ];
            for (i, row) in cof.iter().enumerate() {
                for (j, x) in row.iter().enumerate() {
                    adj[(i, j)] = *x;
                }
            }
            a * c00 + b * c10 + c * c20
        }
        _ => panic!("spd_adjugate: P = {P} > 3"),
    };
    positive(det).then_some((adj, det))
}

/// The innovation covariance S = CΣCᵀ + V of a belief, factored: S = LLᵀ.
pub(crate) struct InnovationFactor<const N: usize, const P: usize> {
    /// CΣ.
    pub(crate) cs: SMatrix<f64, P, N>,
    /// G = L⁻¹CΣ.
    pub(crate) g: SMatrix<f64, P, N>,
    /// The lower Cholesky factor L of S.
    l: SMatrix<f64, P, P>,
    /// 1/L_rr, so that the solves multiply instead of divide.
    inv_diag: SVector<f64, P>,
}

impl<const N: usize, const P: usize> InnovationFactor<N, P> {
    /// The factor, or `None` if S is not numerically positive definite (or not finite).
    #[inline]
    pub(crate) fn new(
        cov: &SMatrix<f64, N, N>,
        c: &MeasurementMap<N, P>,
        v: &SMatrix<f64, P, P>,
    ) -> Option<Self> {
        let cs = c.left(cov);
        let s = c.right_t(&cs) + v;
        // A P×P Cholesky by hand (P ≤ 3 here): nalgebra's general routine costs more
        // than the rest of the update at these sizes. Only the lower triangle of S is
        // read, so S need not be symmetrised.
        let mut l = SMatrix::<f64, P, P>::zeros();
        let mut inv_diag = SVector::<f64, P>::zeros();
        for j in 0..P {
            let mut d = s[(j, j)];
            for k in 0..j {
                d -= l[(j, k)] * l[(j, k)];
            }
            // `!(d > 0)` also refuses NaN.
            if !(d > 0.0 && d.is_finite()) {
                return None;
            }
            let ljj = d.sqrt();
            l[(j, j)] = ljj;
            inv_diag[j] = 1.0 / ljj;
            for i in (j + 1)..P {
                let mut e = s[(i, j)];
                for k in 0..j {
                    e -= l[(i, k)] * l[(j, k)];
                }
                l[(i, j)] = e * inv_diag[j];
            }
        }
        let mut g = cs;
        for col in 0..N {
            for i in 0..P {
                let mut e = g[(i, col)];
                for k in 0..i {
                    e -= l[(i, k)] * g[(k, col)];
                }
                g[(i, col)] = e * inv_diag[i];
            }
        }
        Some(Self { cs, g, l, inv_diag })
    }

    /// L⁻¹x.
    #[inline]
    pub(crate) fn whiten(&self, mut x: SVector<f64, P>) -> SVector<f64, P> {
        for i in 0..P {
            let mut e = x[i];
            for k in 0..i {
                e -= self.l[(i, k)] * x[k];
            }
            x[i] = e * self.inv_diag[i];
        }
        x
    }

    /// The Kalman gain K = ΣCᵀS⁻¹ = (L⁻ᵀG)ᵀ (Σ is symmetric).
    #[inline]
    pub(crate) fn gain(&self) -> SMatrix<f64, N, P> {
        let mut h = self.g;
        for col in 0..N {
            for i in (0..P).rev() {
                let mut e = h[(i, col)];
                for k in (i + 1)..P {
                    e -= self.l[(k, i)] * h[(k, col)];
                }
                h[(i, col)] = e * self.inv_diag[i];
            }
        }
        h.transpose()
    }

    /// The covariance after the update with the optimal gain, in the symmetric form
    /// Σ − KSKᵀ = Σ − GᵀG, one triangle computed and mirrored (Σ is symmetric).
    #[inline]
    pub(crate) fn posterior_cov(&self, cov: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
        let mut out = *cov;
        for j in 0..N {
            for i in j..N {
                let v = out[(i, j)] - self.g.column(i).dot(&self.g.column(j));
                out[(i, j)] = v;
                out[(j, i)] = v;
            }
        }
        out
    }
}

/// The Joseph form (I − KC)Σ(I − KC)ᵀ + KVKᵀ, symmetrised. It is right for any gain K
/// and first-order insensitive to errors in K; it is evaluated as M − (MCᵀ)Kᵀ + KVKᵀ
/// with M = (I − KC)Σ = Σ − K(CΣ), the same product reassociated to save flops.
#[inline]
pub(crate) fn joseph<const N: usize, const P: usize>(
    cov: &SMatrix<f64, N, N>,
    cs: &SMatrix<f64, P, N>,
    k: &SMatrix<f64, N, P>,
    c: &MeasurementMap<N, P>,
    v: &SMatrix<f64, P, P>,
) -> SMatrix<f64, N, N> {
    let m = cov - k * cs;
    let kt = k.transpose();
    symmetrise(&(m - c.right_t(&m) * kt + k * v * kt))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix2;
    use thaus_core::testing::assert_close;

    /// The closed-form S⁻¹ of the PCL update against the Cholesky path, for every P it
    /// serves and the fallback above it, on a full covariance and a C that selects,
    /// leads, or mixes states.
    #[test]
    fn closed_form_pcl_posterior_agrees_with_the_cholesky_path() {
        fn check<const P: usize>(c: SMatrix<f64, P, 5>, v: SMatrix<f64, P, P>) {
            let l = SMatrix::<f64, 5, 5>::from_fn(|i, j| {
                if j <= i {
                    0.3 + 0.1 * ((3 * i + j) % 4) as f64
                } else {
                    0.0
                }
            });
            let cov = l * l.transpose();
            let map = MeasurementMap::new(c);
            let want = InnovationFactor::new(&cov, &map, &v)
                .unwrap()
                .posterior_cov(&cov);
            let got = pcl_posterior(&cov, &map, &v).unwrap();
            assert_eq!(got, got.transpose());
            for (w, g) in want.iter().zip(got.iter()) {
                assert_close(*w, *g, 1e-12, 1e-12 * want.amax());
            }
            // A belief that is not finite is refused, not absorbed.
            let mut bad = cov;
            bad.fill_diagonal(f64::NAN);
            assert!(pcl_posterior(&bad, &map, &v).is_none());
        }
        let v1 = SMatrix::<f64, 1, 1>::new(0.04);
        check(SMatrix::<f64, 1, 5>::new(0.0, 0.0, 1.0, 0.0, 0.0), v1);
        let mut c2 = SMatrix::<f64, 2, 5>::identity();
        check(c2, Matrix2::new(0.04, 0.01, 0.01, 0.09));
        c2[(1, 4)] = 0.7;
        check(c2, Matrix2::new(0.04, 0.01, 0.01, 0.09));
        let v3 = nalgebra::Matrix3::new(0.04, 0.0, 0.01, 0.0, 0.04, 0.0, 0.01, 0.0, 0.0025 + 0.01);
        check(SMatrix::<f64, 3, 5>::identity(), v3);
        let mut c3 = SMatrix::<f64, 3, 5>::identity();
        c3[(2, 3)] = -0.4;
        check(c3, v3);
        check(
            SMatrix::<f64, 4, 5>::identity(),
            nalgebra::Matrix4::identity() * 0.05,
        );
    }

    #[test]
    fn spd_adjugate_refuses_matrices_that_are_not_positive_definite() {
        assert!(spd_adjugate(&SMatrix::<f64, 1, 1>::new(0.0)).is_none());
        assert!(spd_adjugate(&SMatrix::<f64, 1, 1>::new(f64::NAN)).is_none());
        assert!(spd_adjugate(&Matrix2::new(1.0, 2.0, 2.0, 1.0)).is_none());
        assert!(spd_adjugate(&Matrix2::new(-1.0, 0.0, 0.0, -1.0)).is_none());
        // A positive determinant but a negative leading 2×2 minor.
        let s = nalgebra::Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
        assert!(spd_adjugate(&s).is_none());
        let s = nalgebra::Matrix3::new(2.0, 0.5, 0.1, 0.5, 1.0, 0.2, 0.1, 0.2, 0.5);
        let (adj, det) = spd_adjugate(&s).unwrap();
        let id = s * adj / det;
        for (e, g) in nalgebra::Matrix3::<f64>::identity().iter().zip(id.iter()) {
            assert_close(*e, *g, 1e-14, 1e-14);
        }
    }
}
