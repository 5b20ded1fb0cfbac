//! The measurement matrix C applied by its structure: most models measure a selection
//! of their states, and the products with C are most of an update's arithmetic.

use nalgebra::SMatrix;

/// The measurement matrix C of a model, applied by row/column selection when C only
/// selects states (every row a unit vector) and by a fixed-size block view when it
/// selects the leading P states, C = [I_P 0] (the robot's [I₃ 0] and the diver's
/// [I₂ 0]). Detecting that costs P·N comparisons per call, far less than the products
/// with C it replaces, which are most of an update's arithmetic.
#[derive(Debug, Clone, Copy)]
pub(crate) struct MeasurementMap<const N: usize, const P: usize> {
    c: SMatrix<f64, P, N>,
    structure: Structure<P>,
}

/// How C picks states.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Structure<const P: usize> {
    /// C = [I_P 0].
    Leading,
    /// Row r of C is the unit vector e_{idx[r]}.
    Select([usize; P]),
    /// Anything else.
    Dense,
}

impl<const N: usize, const P: usize> MeasurementMap<N, P> {
    /// The map of C, with its structure detected.
    #[inline]
    pub(crate) fn new(c: SMatrix<f64, P, N>) -> Self {
        let mut idx = [0; P];
        let mut selection = true;
        for (r, slot) in idx.iter_mut().enumerate() {
            let mut hit = None;
            for j in 0..N {
                let e = c[(r, j)];
                if e == 1.0 && hit.is_none() {
                    hit = Some(j);
                } else if e != 0.0 {
                    selection = false;
                }
            }
            match hit {
                Some(j) => *slot = j,
                None => selection = false,
            }
        }
        let structure = if !selection {
            Structure::Dense
        } else if idx.iter().enumerate().all(|(r, &j)| r == j) {
            Structure::Leading
        } else {
            Structure::Select(idx)
        };
        Self { c, structure }
    }

    /// C·X.
    #[inline(always)]
    pub(crate) fn left<const K: usize>(&self, x: &SMatrix<f64, N, K>) -> SMatrix<f64, P, K> {
        match self.structure {
            Structure::Leading => x.fixed_rows::<P>(0).into_owned(),
            Structure::Select(idx) => SMatrix::from_fn(|r, k| x[(idx[r], k)]),
            Structure::Dense => self.c * x,
        }
    }

    /// X·Cᵀ.
    #[inline(always)]
    pub(crate) fn right_t<const K: usize>(&self, x: &SMatrix<f64, K, N>) -> SMatrix<f64, K, P> {
        match self.structure {
            Structure::Leading => x.fixed_columns::<P>(0).into_owned(),
            Structure::Select(idx) => SMatrix::from_fn(|k, r| x[(k, idx[r])]),
            Structure::Dense => x * self.c.transpose(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2x4, Matrix4};

    #[test]
    fn measurement_map_selection_agrees_with_the_product() {
        let x = Matrix4::from_fn(|i, j| 1.0 + i as f64 * 0.7 - j as f64 * 1.3);
        let mut c_sel = Matrix2x4::zeros();
        c_sel[(0, 2)] = 1.0;
        c_sel[(1, 0)] = 1.0;
        let mut c_gen = c_sel;
        c_gen[(0, 1)] = 0.5;
        let mut c_two = c_sel;
        c_two[(1, 3)] = 1.0;
        let c_lead = Matrix2x4::identity();
        for (c, structure) in [
            (c_sel, Structure::Select([2, 0])),
            (c_gen, Structure::Dense),
            (c_two, Structure::Dense),
            (c_lead, Structure::Leading),
        ] {
            let map = MeasurementMap::new(c);
            assert_eq!(map.structure, structure);
            assert_eq!(map.left(&x), c * x);
            assert_eq!(map.right_t(&x), x * c.transpose());
        }
    }
}
