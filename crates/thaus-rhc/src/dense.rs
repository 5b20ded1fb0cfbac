//! The small dense kernels of the Riccati recursion: a 3×3 Cholesky factorisation, and
//! fixed-size matrix products written as plain loops, some of them specialised to the
//! pose structure of the coupled model's state Jacobian.

// Index loops over the column-major storage read closer to the products than zips.
#![allow(clippy::needless_range_loop)]

use nalgebra::{Matrix3, Matrix3x6, Matrix6, Matrix6x3, SMatrix, SVector, Vector3, Vector6};

/// The Cholesky factor L of a symmetric positive definite 3×3 matrix (H = LLᵀ), with the
/// reciprocals of its diagonal. Written out because nalgebra's generic factorisation and
/// triangular solves cost more than the rest of a stage's Riccati step at this size.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Chol3 {
    l10: f64,
    l20: f64,
    l21: f64,
    /// 1/l00, 1/l11, 1/l22.
    inv: [f64; 3],
}

impl Chol3 {
    /// The factor, or None if `h` is not (numerically) positive definite.
    #[inline]
    pub(crate) fn new(h: &Matrix3<f64>) -> Option<Self> {
        let d0 = h[(0, 0)];
        if d0.is_nan() || d0 <= 0.0 {
            return None;
        }
        let l00 = d0.sqrt();
        let l10 = h[(1, 0)] / l00;
        let l20 = h[(2, 0)] / l00;
        let d1 = h[(1, 1)] - l10 * l10;
        if d1.is_nan() || d1 <= 0.0 {
            return None;
        }
        let l11 = d1.sqrt();
        let l21 = (h[(2, 1)] - l20 * l10) / l11;
        let d2 = h[(2, 2)] - l20 * l20 - l21 * l21;
        if d2.is_nan() || d2 <= 0.0 {
            return None;
        }
        let l22 = d2.sqrt();
        Some(Self {
            l10,
            l20,
            l21,
            inv: [1.0 / l00, 1.0 / l11, 1.0 / l22],
        })
    }

    /// H⁻¹b by forward and back substitution.
    #[inline]
    pub(crate) fn solve(&self, b: &Vector3<f64>) -> Vector3<f64> {
        let [i0, i1, i2] = self.inv;
        let y0 = b[0] * i0;
        let y1 = (b[1] - self.l10 * y0) * i1;
        let y2 = (b[2] - self.l20 * y0 - self.l21 * y1) * i2;
        let x2 = y2 * i2;
        let x1 = (y1 - self.l21 * x2) * i1;
        let x0 = (y0 - self.l10 * x1 - self.l20 * x2) * i0;
        Vector3::new(x0, x1, x2)
    }

    /// out ← −H⁻¹B, column by column.
    #[inline(always)]
    pub(crate) fn neg_solve_into(&self, b: &Matrix3x6<f64>, out: &mut Matrix3x6<f64>) {
        for c in 0..6 {
            let col = self.solve(&Vector3::new(b[(0, c)], b[(1, c)], b[(2, c)]));
            out[(0, c)] = -col[0];
            out[(1, c)] = -col[1];
            out[(2, c)] = -col[2];
        }
    }

    /// H⁻¹B, column by column.
    #[inline]
    pub(crate) fn solve_mat(&self, b: &Matrix3x6<f64>) -> Matrix3x6<f64> {
        let mut x = Matrix3x6::zeros();
        for c in 0..6 {
            let col = self.solve(&Vector3::new(b[(0, c)], b[(1, c)], b[(2, c)]));
            x[(0, c)] = col[0];
            x[(1, c)] = col[1];
            x[(2, c)] = col[2];
        }
        x
    }
}

// The coupled model's state Jacobian A = ∂f_d/∂x in (x, y, ψ, u, v, r): the kinematics
// make x and y enter only their own rows, with coefficient 1, and ψ only the position
// rows and its own (coefficient 1), while the kinetics (u, v, r rows) do not depend on
// the pose at all:
//
//   A = [e₀ | e₁ | (p₀, p₁, 1, 0, 0, 0)ᵀ | three general columns].
//
// With A in that form the products of the Riccati recursion skip half of their work.
// Each structured product below sums its terms in the same order as the dense one, so
// it returns the same bits on such an A (the skipped terms are exact zeros and ones);
// the symmetric ones form one triangle and mirror it.

/// Whether `a` has the pose structure above (exactly: the Jacobians are formed so).
#[inline]
pub(crate) fn pose_structured(a: &Matrix6<f64>) -> bool {
    const HEAD: [f64; 12] = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0];
    let s = a.as_slice();
    s[..12] == HEAD && s[14..18] == [1.0, 0.0, 0.0, 0.0]
}

/// PA for a pose-structured A.
#[inline(always)]
pub(crate) fn pose_mm(p: &Matrix6<f64>, a: &Matrix6<f64>) -> Matrix6<f64> {
    let (sp, sa) = (p.as_slice(), a.as_slice());
    let (p0, p1) = (sa[12], sa[13]);
    let mut c = [[0.0; 6]; 6];
    for i in 0..6 {
        c[0][i] = sp[i];
        c[1][i] = sp[6 + i];
        c[2][i] = sp[i] * p0 + sp[6 + i] * p1 + sp[12 + i];
    }
    for j in 3..6 {
        for k in 0..6 {
            let akj = sa[6 * j + k];
            for i in 0..6 {
                c[j][i] += sp[6 * k + i] * akj;
            }
        }
    }
    Matrix6::from(c)
}

/// XᵀA for a pose-structured A.
#[inline(always)]
pub(crate) fn pose_mtm(x: &Matrix6x3<f64>, a: &Matrix6<f64>) -> Matrix3x6<f64> {
    let (sx, sa) = (x.as_slice(), a.as_slice());
    let (p0, p1) = (sa[12], sa[13]);
    let mut c = [[0.0; 3]; 6];
    for r in 0..3 {
        let xr = &sx[6 * r..6 * r + 6];
        c[0][r] = xr[0];
        c[1][r] = xr[1];
        c[2][r] = xr[0] * p0 + xr[1] * p1 + xr[2];
        for j in 3..6 {
            let aj = &sa[6 * j..6 * j + 6];
            let mut acc = 0.0;
            for k in 0..6 {
                acc += xr[k] * aj[k];
            }
            c[j][r] = acc;
        }
    }
    Matrix3x6::from(c)
}

/// Aᵀy for a pose-structured A.
#[inline(always)]
pub(crate) fn pose_mtv(a: &Matrix6<f64>, y: &Vector6<f64>) -> Vector6<f64> {
    let sa = a.as_slice();
    let mut z = [
        y[0],
        y[1],
        sa[12] * y[0] + sa[13] * y[1] + y[2],
        0.0,
        0.0,
        0.0,
    ];
    for j in 3..6 {
        let mut acc = 0.0;
        for k in 0..6 {
            acc += sa[6 * j + k] * y[k];
        }
        z[j] = acc;
    }
    Vector6::from(z)
}

/// Ax for a pose-structured A.
#[inline(always)]
pub(crate) fn pose_mv(a: &Matrix6<f64>, x: &Vector6<f64>) -> Vector6<f64> {
    let sa = a.as_slice();
    let mut y = [
        x[0] + sa[12] * x[2],
        x[1] + sa[13] * x[2],
        x[2],
        0.0,
        0.0,
        0.0,
    ];
    for j in 3..6 {
        let xj = x[j];
        for i in 0..6 {
            y[i] += sa[6 * j + i] * xj;
        }
    }
    Vector6::from(y)
}

/// AᵀB for a product known to be symmetric (BᵀPB with `b` = PB).
#[inline(always)]
pub(crate) fn sym_mtm<const K: usize, const C: usize>(
    a: &SMatrix<f64, K, C>,
    b: &SMatrix<f64, K, C>,
) -> SMatrix<f64, C, C> {
    let (sa, sb) = (a.as_slice(), b.as_slice());
    let mut c = [[0.0; C]; C];
    for j in 0..C {
        for i in 0..=j {
            let mut acc = 0.0;
            for k in 0..K {
                acc += sa[i * K + k] * sb[j * K + k];
            }
            c[j][i] = acc;
            c[i][j] = acc;
        }
    }
    SMatrix::from(c)
}

/// out ← Q + AᵀX + HᵀK for a pose-structured A, X = PA and the symmetric
/// HᵀK = −HᵀH_uu⁻¹H: the upper triangle, mirrored.
#[inline(always)]
pub(crate) fn pose_riccati_into(
    out: &mut Matrix6<f64>,
    q: &Matrix6<f64>,
    a: &Matrix6<f64>,
    x: &Matrix6<f64>,
    h: &Matrix3x6<f64>,
    k: &Matrix3x6<f64>,
) {
    // One column at a time with the column index a constant, so that the triangle's
    // row loop and the choice of the structured row are resolved at compile time.
    #[inline(always)]
    fn column<const J: usize>(
        out: &mut [f64],
        q: &[f64],
        sa: &[f64],
        sx: &[f64],
        sh: &[f64],
        sk: &[f64],
    ) {
        let xj: &[f64; 6] = sx[6 * J..6 * J + 6].try_into().unwrap();
        let kj: &[f64; 3] = sk[3 * J..3 * J + 3].try_into().unwrap();
        for i in 0..=J {
            let atx = match i {
                0 => xj[0],
                1 => xj[1],
                2 => sa[12] * xj[0] + sa[13] * xj[1] + xj[2],
                _ => {
                    let mut acc = 0.0;
                    for r in 0..6 {
                        acc += sa[6 * i + r] * xj[r];
                    }
                    acc
                }
            };
            let hk = sh[3 * i] * kj[0] + sh[3 * i + 1] * kj[1] + sh[3 * i + 2] * kj[2];
            let v = q[6 * J + i] + atx + hk;
            out[6 * J + i] = v;
            out[6 * i + J] = v;
        }
    }
    let (sa, sx, sh, sk) = (a.as_slice(), x.as_slice(), h.as_slice(), k.as_slice());
    let (o, q) = (out.as_mut_slice(), q.as_slice());
    column::<0>(o, q, sa, sx, sh, sk);
    column::<1>(o, q, sa, sx, sh, sk);
    column::<2>(o, q, sa, sx, sh, sk);
    column::<3>(o, q, sa, sx, sh, sk);
    column::<4>(o, q, sa, sx, sh, sk);
    column::<5>(o, q, sa, sx, sh, sk);
}

// Fixed-size products written as plain loops over the column-major storage: nalgebra's
// generic operators compile to out-of-line calls at these sizes, which measured
// (callgrind) as the larger part of a Newton solve.

/// Ax.
#[inline(always)]
pub(crate) fn mv<const R: usize, const C: usize>(
    a: &SMatrix<f64, R, C>,
    x: &SVector<f64, C>,
) -> SVector<f64, R> {
    let s = a.as_slice();
    let mut y = [0.0; R];
    for j in 0..C {
        let xj = x[j];
        for i in 0..R {
            y[i] += s[j * R + i] * xj;
        }
    }
    SVector::from(y)
}

/// Aᵀx.
#[inline(always)]
pub(crate) fn mtv<const R: usize, const C: usize>(
    a: &SMatrix<f64, R, C>,
    x: &SVector<f64, R>,
) -> SVector<f64, C> {
    let s = a.as_slice();
    let mut y = [0.0; C];
    for j in 0..C {
        let mut acc = 0.0;
        for i in 0..R {
            acc += s[j * R + i] * x[i];
        }
        y[j] = acc;
    }
    SVector::from(y)
}

/// AB.
#[inline(always)]
pub(crate) fn mm<const R: usize, const K: usize, const C: usize>(
    a: &SMatrix<f64, R, K>,
    b: &SMatrix<f64, K, C>,
) -> SMatrix<f64, R, C> {
    let (sa, sb) = (a.as_slice(), b.as_slice());
    let mut c = [[0.0; R]; C];
    for j in 0..C {
        for k in 0..K {
            let bkj = sb[j * K + k];
            for i in 0..R {
                c[j][i] += sa[k * R + i] * bkj;
            }
        }
    }
    SMatrix::from(c)
}

/// AᵀB.
#[inline(always)]
pub(crate) fn mtm<const K: usize, const R: usize, const C: usize>(
    a: &SMatrix<f64, K, R>,
    b: &SMatrix<f64, K, C>,
) -> SMatrix<f64, R, C> {
    let (sa, sb) = (a.as_slice(), b.as_slice());
    let mut c = [[0.0; R]; C];
    for j in 0..C {
        for i in 0..R {
            let mut acc = 0.0;
            for k in 0..K {
                acc += sa[i * K + k] * sb[j * K + k];
            }
            c[j][i] = acc;
        }
    }
    SMatrix::from(c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Propagation;
    use crate::problem::Problem;

    #[test]
    fn hand_written_products_match_nalgebra() {
        let a = Matrix6::from_fn(|i, j| (i as f64 + 1.0) * 0.3 - (j as f64).sin());
        let b = Matrix6x3::from_fn(|i, j| (i * 3 + j) as f64 * 0.1 - 0.7);
        let x = Vector6::from_fn(|i, _| (i as f64).cos());
        let k = Matrix3x6::from_fn(|i, j| (i as f64) - 0.5 * j as f64);
        let close = |p: &[f64], q: &[f64]| {
            assert_eq!(p.len(), q.len());
            for (u, v) in p.iter().zip(q) {
                assert!((u - v).abs() <= 1e-12 * (1.0 + v.abs()), "{u} vs {v}");
            }
        };
        close(mv(&a, &x).as_slice(), (a * x).as_slice());
        close(mv(&k, &x).as_slice(), (k * x).as_slice());
        close(mtv(&a, &x).as_slice(), (a.transpose() * x).as_slice());
        close(mtv(&b, &x).as_slice(), (b.transpose() * x).as_slice());
        close(mm(&a, &b).as_slice(), (a * b).as_slice());
        close(mm(&a, &a).as_slice(), (a * a).as_slice());
        close(mtm(&b, &a).as_slice(), (b.transpose() * a).as_slice());
        close(mtm(&a, &a).as_slice(), (a.transpose() * a).as_slice());
        close(mtm(&k, &k).as_slice(), (k.transpose() * k).as_slice());
    }

    /// A pose-structured A with general entries where the structure allows them.
    fn structured_a() -> Matrix6<f64> {
        Matrix6::from_fn(|i, j| match j {
            0 | 1 => f64::from(u8::from(i == j)),
            2 => [0.3, -0.7, 1.0, 0.0, 0.0, 0.0][i],
            _ => ((i * 6 + j) as f64 * 0.37).sin(),
        })
    }

    #[test]
    fn structured_products_give_the_dense_products_bits() {
        let a = structured_a();
        assert!(pose_structured(&a));
        let m = Matrix6::from_fn(|i, j| ((i + 2 * j) as f64).cos());
        let p = m * m.transpose();
        let b = Matrix6x3::from_fn(|i, j| (i * 3 + j) as f64 * 0.1 - 0.7);
        let x = Vector6::from_fn(|i, _| (i as f64).cos() - 0.2);
        let pb = mm(&p, &b);
        let same = |u: &[f64], v: &[f64]| assert_eq!(u, v);
        same(pose_mm(&p, &a).as_slice(), mm(&p, &a).as_slice());
        same(pose_mtm(&pb, &a).as_slice(), mtm(&pb, &a).as_slice());
        same(pose_mtv(&a, &x).as_slice(), mtv(&a, &x).as_slice());
        same(pose_mv(&a, &x).as_slice(), mv(&a, &x).as_slice());
        // The symmetric ones: the dense upper triangle, mirrored.
        let upper = |s: &[f64], d: &[f64], n: usize| {
            for j in 0..n {
                for i in 0..=j {
                    assert_eq!(s[j * n + i], d[j * n + i], "({i}, {j})");
                    assert_eq!(s[i * n + j], d[j * n + i], "({j}, {i})");
                }
            }
        };
        upper(sym_mtm(&b, &pb).as_slice(), mtm(&b, &pb).as_slice(), 3);
        let huu = Matrix3::identity() + mtm(&b, &pb);
        let ch = Chol3::new(&huu).unwrap();
        let hux = mtm(&pb, &a);
        let mut k = Matrix3x6::zeros();
        ch.neg_solve_into(&hux, &mut k);
        same(k.as_slice(), (-ch.solve_mat(&hux)).as_slice());
        let q = Matrix6::from_diagonal(&Vector6::new(2.0, 3.0, 0.5, 0.0, 0.0, 0.0));
        let pa = mm(&p, &a);
        let mut out = Matrix6::zeros();
        pose_riccati_into(&mut out, &q, &a, &pa, &hux, &k);
        let dense = q + mtm(&a, &pa) + mtm(&hux, &k);
        upper(out.as_slice(), dense.as_slice(), 6);
    }

    #[test]
    fn coupled_model_jacobians_have_the_pose_structure() {
        let problem = Problem::s5(Propagation::PartiallyClosedLoop);
        let mut x = Vector6::new(0.5, -0.2, 0.8, 0.3, -0.1, 0.05);
        for j in 0..8 {
            let tau = Vector3::new(3.0, -2.0 + j as f64, 0.5);
            let (next, a, _) = problem.model.step_with_jacobians(&x, &tau);
            assert!(pose_structured(&a), "{a}");
            // Not structured: any coupling of the kinetics to the pose.
            let mut c = a;
            c[(3 + j % 3, j % 3)] = 1e-12;
            assert!(!pose_structured(&c));
            x = next;
        }
        assert!(!pose_structured(&(Matrix6::<f64>::identity() * 0.5)));
    }
}
