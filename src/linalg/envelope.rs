//! The Cholesky factor of a symmetric positive definite matrix whose nonzeros lie near the
//! diagonal once its rows are put in a good order (a long recording's Gram matrix: each breath's
//! parameters meet only their neighbours', and the shared ones, put last, meet everyone): its
//! envelope (from each row's first nonzero to the diagonal) holds every nonzero of the factor,
//! so the work is Σ_i (i − first_i)², not n³/3.

// Positions run within a row's envelope, from `first` to the diagonal, by construction.
#![allow(clippy::indexing_slicing)]

use nalgebra::{DMatrix, DVector};

/// The dot product of two slices of one length.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// L of P A Pᵀ = L Lᵀ, stored row by row over each row's envelope.
pub(crate) struct Envelope {
    /// `order[i]`: the row of A at position i.
    order: Vec<usize>,
    /// Each row's first column (in the permuted order).
    first: Vec<usize>,
    /// Where each row starts in `values`.
    start: Vec<usize>,
    values: Vec<f64>,
}

impl Envelope {
    /// The factor of `a` in the row order `order` (a permutation of its rows), or `None` if `a`
    /// is not numerically positive definite or `order` is not a permutation.
    pub(crate) fn factor(a: &DMatrix<f64>, order: &[usize]) -> Option<Envelope> {
        let n = a.nrows();
        if a.ncols() != n || !is_permutation(order, n) {
            return None;
        }
        let at = |i: usize, j: usize| a.get((*order.get(i)?, *order.get(j)?)).copied();
        let first: Vec<usize> = (0..n)
            .map(|i| {
                (0..i)
                    .find(|&j| at(i, j).is_some_and(|v| v != 0.0))
                    .unwrap_or(i)
            })
            .collect();
        let mut start = Vec::with_capacity(n + 1);
        let mut len = 0;
        for (i, f) in first.iter().enumerate() {
            start.push(len);
            len += i + 1 - f;
        }
        start.push(len);
        let mut e = Envelope {
            order: order.to_vec(),
            first,
            start,
            values: vec![0.0; len],
        };
        // Row i's entries of A are read in the permuted order.
        for i in 0..n {
            e.factor_row(i, &at)?;
        }
        Some(e)
    }

    /// Row `i` of L from A's and the rows above.
    fn factor_row(&mut self, i: usize, a: &impl Fn(usize, usize) -> Option<f64>) -> Option<()> {
        let (fi, si) = (self.first[i], self.start[i]);
        let (done, rest) = self.values.split_at_mut(si);
        let row = &mut rest[..i + 1 - fi];
        for j in fi..i {
            let (fj, sj) = (self.first[j], self.start[j]);
            let above = &done[sj..sj + j + 1 - fj];
            let k0 = fi.max(fj);
            let dot = dot(&row[k0 - fi..j - fi], &above[k0 - fj..j - fj]);
            row[j - fi] = (a(i, j)? - dot) / above[j - fj];
        }
        let d = a(i, i)? - dot(&row[..i - fi], &row[..i - fi]);
        if !(d > 0.0 && d.is_finite()) {
            return None;
        }
        row[i - fi] = d.sqrt();
        Some(())
    }

    /// Row `i` of L over its envelope, and where it starts.
    fn row(&self, i: usize) -> (usize, &[f64]) {
        (
            self.first[i],
            &self.values[self.start[i]..self.start[i + 1]],
        )
    }

    /// The order's size.
    pub(crate) fn len(&self) -> usize {
        self.order.len()
    }

    /// x with A x = b.
    pub(crate) fn solve(&self, b: &DVector<f64>) -> DVector<f64> {
        let n = self.len();
        // Forward, L y = P b; then backward, Lᵀ z = y; x = Pᵀ z.
        let mut y: Vec<f64> = self.order.iter().map(|&r| b[r]).collect();
        for i in 0..n {
            let (f, row) = self.row(i);
            let d = dot(&row[..i - f], &y[f..i]);
            y[i] = (y[i] - d) / row[i - f];
        }
        for i in (0..n).rev() {
            let (f, row) = self.row(i);
            let xi = y[i] / row[i - f];
            y[i] = xi;
            for (yk, l) in y[f..i].iter_mut().zip(row) {
                *yk -= l * xi;
            }
        }
        let mut x = DVector::zeros(n);
        for (&r, v) in self.order.iter().zip(y) {
            x[r] = v;
        }
        x
    }

    /// A⁻¹, column by column (in parallel; each column is independent of the thread count).
    pub(crate) fn inverse(&self) -> DMatrix<f64> {
        use rayon::prelude::*;
        let n = self.len();
        let columns: Vec<DVector<f64>> = (0..n)
            .into_par_iter()
            .map(|c| {
                let mut e = DVector::zeros(n);
                if let Some(slot) = e.get_mut(c) {
                    *slot = 1.0;
                }
                self.solve(&e)
            })
            .collect();
        DMatrix::from_columns(&columns)
    }
}

fn is_permutation(order: &[usize], n: usize) -> bool {
    let mut seen = vec![false; n];
    order.len() == n
        && order.iter().all(|&i| match seen.get_mut(i) {
            Some(s) if !*s => {
                *s = true;
                true
            }
            _ => false,
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An arrow matrix: a band of half-width 3 and two dense rows and columns, given with the
    /// dense ones first (the order puts them last).
    fn arrow(n: usize) -> DMatrix<f64> {
        DMatrix::from_fn(n, n, |i, j| {
            let (a, b) = (i.min(j), i.max(j));
            if a == b {
                10.0 + (a % 5) as f64
            } else if a < 2 || b - a <= 3 {
                1.0 / (1.0 + (a + 2 * b) as f64 % 7.0)
            } else {
                0.0
            }
        })
    }

    #[test]
    fn the_envelope_factor_solves_and_inverts_as_the_dense_cholesky() {
        let a = arrow(40);
        let order: Vec<usize> = (2..40).chain(0..2).collect();
        let e = Envelope::factor(&a, &order).unwrap();
        // The envelope holds the band and the two last rows: far fewer than n²/2 entries.
        assert!(e.values.len() < 40 * 4 + 2 * 40, "{}", e.values.len());
        let b = DVector::from_fn(40, |i, _| (i as f64).sin());
        let dense = a.clone().cholesky().unwrap();
        assert!((e.solve(&b) - dense.solve(&b)).norm() < 1e-13 * b.norm());
        let inverse = dense.inverse();
        assert!((e.inverse() - &inverse).norm() < 1e-13 * inverse.norm());
        // Any order gives the same solution.
        let natural: Vec<usize> = (0..40).collect();
        let f = Envelope::factor(&a, &natural).unwrap();
        assert!((f.solve(&b) - dense.solve(&b)).norm() < 1e-13 * b.norm());
    }

    #[test]
    fn indefinite_matrices_and_bad_orders_are_refused() {
        let mut a = arrow(10);
        assert!(Envelope::factor(&a, &[0, 1, 2]).is_none());
        assert!(Envelope::factor(&a, &[0, 0, 2, 3, 4, 5, 6, 7, 8, 9]).is_none());
        a[(4, 4)] = -1.0;
        assert!(Envelope::factor(&a, &(0..10).collect::<Vec<_>>()).is_none());
    }
}
