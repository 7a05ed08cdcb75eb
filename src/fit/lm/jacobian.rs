//! A least-squares Jacobian as the solvers take it: dense, or as dense blocks of rows and
//! columns with zeros elsewhere ([`Blocks`]). A long recording's Jacobian is the second: each
//! breath's parameters act on a few seconds of it, so its memory and the work on it grow with
//! the recording's length, not with length × parameters.
//!
//! ```
//! use nalgebra::{DMatrix, DVector};
//! use neolung::fit::lm::{Block, Blocks, Jacobian};
//! // Rows 0–2 see column 0; rows 2–3 column 1; all four rows column 2.
//! let j = Blocks::new(4, 3, vec![
//!     Block { row: 0, columns: vec![0], values: DMatrix::from_element(3, 1, 1.0) },
//!     Block { row: 2, columns: vec![1], values: DMatrix::from_element(2, 1, 2.0) },
//!     Block { row: 0, columns: vec![2], values: DMatrix::from_element(4, 1, 0.5) },
//! ]).unwrap();
//! let dense = j.to_dense();
//! assert_eq!((dense[(1, 0)], dense[(1, 1)], dense[(3, 1)]), (1.0, 0.0, 2.0));
//! assert_eq!(j.gram(), dense.transpose() * &dense);
//! let j = Jacobian::Blocks(j);
//! assert_eq!(j.shape(), (4, 3));
//! ```

// Block rows and columns are checked against the shape when a `Blocks` is made.
#![allow(clippy::indexing_slicing)]

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

/// The rows `row .. row + values.nrows()` of a Jacobian at `columns` (zero elsewhere in those
/// rows, as far as this block is concerned). Blocks add: a column may appear in several.
///
/// ```
/// use nalgebra::DMatrix;
/// use neolung::fit::lm::Block;
/// let b = Block { row: 5, columns: vec![0, 3], values: DMatrix::zeros(10, 2) };
/// assert_eq!(b.rows(), 5..15);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Block {
    /// Its first row.
    pub row: usize,
    /// The Jacobian's column of each of its columns.
    pub columns: Vec<usize>,
    /// Its entries.
    pub values: DMatrix<f64>,
}

impl Block {
    /// The Jacobian's rows it covers.
    ///
    /// ```
    /// use nalgebra::DMatrix;
    /// use neolung::fit::lm::Block;
    /// assert!(Block { row: 2, columns: vec![0], values: DMatrix::zeros(0, 1) }.rows().is_empty());
    /// ```
    pub fn rows(&self) -> std::ops::Range<usize> {
        self.row..self.row + self.values.nrows()
    }
}

/// An `nrows × ncols` Jacobian as the sum of its [`Block`]s.
///
/// ```
/// use nalgebra::DMatrix;
/// use neolung::fit::lm::{Block, Blocks};
/// let b = Block { row: 3, columns: vec![0], values: DMatrix::zeros(2, 1) };
/// assert!(Blocks::new(4, 1, vec![b.clone()]).is_none()); // rows 3–4 of 4
/// assert!(Blocks::new(5, 1, vec![b]).is_some());
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Blocks {
    nrows: usize,
    ncols: usize,
    blocks: Vec<Block>,
}

impl Blocks {
    /// The Jacobian of these blocks, or `None` if one lies outside `nrows × ncols` or its
    /// columns do not match its values.
    ///
    /// ```
    /// use nalgebra::DMatrix;
    /// use neolung::fit::lm::{Block, Blocks};
    /// let b = Block { row: 0, columns: vec![0, 1], values: DMatrix::zeros(2, 1) };
    /// assert!(Blocks::new(2, 2, vec![b]).is_none()); // two columns named, one given
    /// ```
    pub fn new(nrows: usize, ncols: usize, blocks: Vec<Block>) -> Option<Blocks> {
        let fits = |b: &Block| {
            b.rows().end <= nrows
                && b.columns.len() == b.values.ncols()
                && b.columns.iter().all(|&c| c < ncols)
        };
        blocks.iter().all(fits).then_some(Blocks {
            nrows,
            ncols,
            blocks,
        })
    }

    /// Its rows and columns.
    ///
    /// ```
    /// use neolung::fit::lm::Blocks;
    /// assert_eq!(Blocks::new(7, 2, vec![]).unwrap().shape(), (7, 2));
    /// ```
    pub fn shape(&self) -> (usize, usize) {
        (self.nrows, self.ncols)
    }

    /// The blocks.
    ///
    /// ```
    /// use neolung::fit::lm::Blocks;
    /// assert!(Blocks::new(7, 2, vec![]).unwrap().blocks().is_empty());
    /// ```
    pub fn blocks(&self) -> &[Block] {
        &self.blocks
    }

    /// The blocks, taken.
    ///
    /// ```
    /// use neolung::fit::lm::Blocks;
    /// assert!(Blocks::new(7, 2, vec![]).unwrap().into_blocks().is_empty());
    /// ```
    pub fn into_blocks(self) -> Vec<Block> {
        self.blocks
    }

    /// The entries stored (what its memory grows with).
    ///
    /// ```
    /// use nalgebra::DMatrix;
    /// use neolung::fit::lm::{Block, Blocks};
    /// let b = Block { row: 0, columns: vec![1], values: DMatrix::zeros(3, 1) };
    /// assert_eq!(Blocks::new(100, 5, vec![b]).unwrap().stored(), 3);
    /// ```
    pub fn stored(&self) -> usize {
        self.blocks.iter().map(|b| b.values.len()).sum()
    }

    /// The dense matrix.
    ///
    /// ```
    /// use nalgebra::DMatrix;
    /// use neolung::fit::lm::{Block, Blocks};
    /// // Two blocks on one entry add.
    /// let b = Block { row: 0, columns: vec![0], values: DMatrix::from_element(1, 1, 2.0) };
    /// assert_eq!(Blocks::new(1, 1, vec![b.clone(), b]).unwrap().to_dense()[(0, 0)], 4.0);
    /// ```
    pub fn to_dense(&self) -> DMatrix<f64> {
        let mut j = DMatrix::zeros(self.nrows, self.ncols);
        for b in &self.blocks {
            for (k, &c) in b.columns.iter().enumerate() {
                let mut target = j.view_mut((b.row, c), (b.values.nrows(), 1));
                target += b.values.column(k);
            }
        }
        j
    }

    /// Jᵀ r.
    ///
    /// ```
    /// use nalgebra::{DMatrix, DVector};
    /// use neolung::fit::lm::{Block, Blocks};
    /// let b = Block { row: 1, columns: vec![0], values: DMatrix::from_element(2, 1, 1.0) };
    /// let j = Blocks::new(3, 1, vec![b]).unwrap();
    /// assert_eq!(j.tr_mul(&DVector::from_vec(vec![5.0, 1.0, 2.0]))[0], 3.0);
    /// ```
    pub fn tr_mul(&self, r: &DVector<f64>) -> DVector<f64> {
        let mut g = DVector::zeros(self.ncols);
        for b in &self.blocks {
            let part = b.values.tr_mul(&r.rows(b.row, b.values.nrows()));
            for (&c, v) in b.columns.iter().zip(part.iter()) {
                g[c] += v;
            }
        }
        g
    }

    /// J x.
    ///
    /// ```
    /// use nalgebra::{DMatrix, DVector};
    /// use neolung::fit::lm::{Block, Blocks};
    /// let b = Block { row: 1, columns: vec![1], values: DMatrix::from_element(2, 1, 3.0) };
    /// let j = Blocks::new(3, 2, vec![b]).unwrap();
    /// assert_eq!(j.mul(&DVector::from_vec(vec![7.0, 2.0])).as_slice(), &[0.0, 6.0, 6.0]);
    /// ```
    pub fn mul(&self, x: &DVector<f64>) -> DVector<f64> {
        let mut y = DVector::zeros(self.nrows);
        for b in &self.blocks {
            let xs = DVector::from_iterator(b.columns.len(), b.columns.iter().map(|&c| x[c]));
            let mut target = y.rows_mut(b.row, b.values.nrows());
            target += &b.values * xs;
        }
        y
    }

    /// JᵀJ (dense, `ncols × ncols`), from the products of the blocks whose rows meet, formed
    /// in parallel and added in a fixed order (the result does not depend on the thread count).
    ///
    /// ```
    /// use nalgebra::DMatrix;
    /// use neolung::fit::lm::{Block, Blocks};
    /// let a = Block { row: 0, columns: vec![0], values: DMatrix::from_element(2, 1, 1.0) };
    /// let b = Block { row: 1, columns: vec![1], values: DMatrix::from_element(2, 1, 2.0) };
    /// let g = Blocks::new(3, 2, vec![a, b]).unwrap().gram();
    /// assert_eq!((g[(0, 0)], g[(0, 1)], g[(1, 1)]), (2.0, 2.0, 8.0)); // they meet in row 1
    /// ```
    pub fn gram(&self) -> DMatrix<f64> {
        let pairs = self.meeting_pairs();
        let products: Vec<DMatrix<f64>> = pairs
            .par_iter()
            .map(|&(a, b, lo, hi)| {
                let (ba, bb) = (&self.blocks[a], &self.blocks[b]);
                let va = ba.values.rows(lo - ba.row, hi - lo);
                let vb = bb.values.rows(lo - bb.row, hi - lo);
                va.tr_mul(&vb)
            })
            .collect();
        let mut g = DMatrix::zeros(self.ncols, self.ncols);
        for (&(a, b, _, _), p) in pairs.iter().zip(&products) {
            let (ca, cb) = (&self.blocks[a].columns, &self.blocks[b].columns);
            for (k, &x) in ca.iter().enumerate() {
                for (l, &y) in cb.iter().enumerate() {
                    g[(x, y)] += p[(k, l)];
                    if a != b {
                        g[(y, x)] += p[(k, l)];
                    }
                }
            }
        }
        g
    }

    /// Every pair of blocks `(a, b)`, `a ≤ b` in row order, whose rows meet, with the rows
    /// `lo .. hi` they share.
    fn meeting_pairs(&self) -> Vec<(usize, usize, usize, usize)> {
        let mut order: Vec<usize> = (0..self.blocks.len()).collect();
        order.sort_by_key(|&i| (self.blocks[i].row, i));
        let mut pairs = Vec::new();
        for (k, &a) in order.iter().enumerate() {
            let ra = self.blocks[a].rows();
            for &b in &order[k..] {
                let rb = self.blocks[b].rows();
                if rb.start >= ra.end && b != a {
                    break;
                }
                let (lo, hi) = (ra.start.max(rb.start), ra.end.min(rb.end));
                if lo < hi {
                    pairs.push((a, b, lo, hi));
                }
            }
        }
        pairs
    }

    /// Each column scaled by `d` (J diag(d)).
    ///
    /// ```
    /// use nalgebra::{DMatrix, DVector};
    /// use neolung::fit::lm::{Block, Blocks};
    /// let b = Block { row: 0, columns: vec![1], values: DMatrix::from_element(1, 1, 3.0) };
    /// let mut j = Blocks::new(1, 2, vec![b]).unwrap();
    /// j.scale_columns(&DVector::from_vec(vec![5.0, 2.0]));
    /// assert_eq!(j.to_dense()[(0, 1)], 6.0);
    /// ```
    pub fn scale_columns(&mut self, d: &DVector<f64>) {
        for b in &mut self.blocks {
            for (mut col, &c) in b.values.column_iter_mut().zip(&b.columns) {
                col *= d[c];
            }
        }
    }

    /// Each row scaled by `w` (diag(w) J).
    ///
    /// ```
    /// use nalgebra::{DMatrix, DVector};
    /// use neolung::fit::lm::{Block, Blocks};
    /// let b = Block { row: 1, columns: vec![0], values: DMatrix::from_element(1, 1, 3.0) };
    /// let mut j = Blocks::new(2, 1, vec![b]).unwrap();
    /// j.scale_rows(&DVector::from_vec(vec![5.0, 2.0]));
    /// assert_eq!(j.to_dense()[(1, 0)], 6.0);
    /// ```
    pub fn scale_rows(&mut self, w: &DVector<f64>) {
        for b in &mut self.blocks {
            for (i, mut row) in b.values.row_iter_mut().enumerate() {
                row *= w[b.row + i];
            }
        }
    }

    /// The columns in an order that keeps the nonzeros of JᵀJ's Cholesky factor near its
    /// diagonal: those meeting at most half of the others by where their rows begin, then the
    /// rest (the shared ones).
    pub(crate) fn envelope_order(&self, gram: &DMatrix<f64>) -> Vec<usize> {
        let n = self.ncols;
        let mut first = vec![usize::MAX; n];
        for b in &self.blocks {
            for &c in &b.columns {
                first[c] = first[c].min(b.row);
            }
        }
        let meets = |c: usize| gram.row(c).iter().filter(|v| **v != 0.0).count();
        let shared: Vec<bool> = (0..n).map(|c| 2 * meets(c) > n).collect();
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by_key(|&c| (shared[c], if shared[c] { 0 } else { first[c] }, c));
        order
    }
}

/// A Jacobian, dense or in blocks ([`Blocks`]).
///
/// ```
/// use nalgebra::{DMatrix, DVector};
/// use neolung::fit::lm::Jacobian;
/// let j = Jacobian::Dense(DMatrix::from_element(3, 2, 1.0));
/// assert_eq!(j.tr_mul(&DVector::from_element(3, 2.0)).as_slice(), &[6.0, 6.0]);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub enum Jacobian {
    /// A dense matrix.
    Dense(DMatrix<f64>),
    /// Blocks of rows and columns, zeros elsewhere.
    Blocks(Blocks),
}

impl Jacobian {
    /// Its rows and columns.
    ///
    /// ```
    /// use nalgebra::DMatrix;
    /// use neolung::fit::lm::Jacobian;
    /// assert_eq!(Jacobian::Dense(DMatrix::zeros(4, 1)).shape(), (4, 1));
    /// ```
    pub fn shape(&self) -> (usize, usize) {
        match self {
            Jacobian::Dense(m) => m.shape(),
            Jacobian::Blocks(b) => b.shape(),
        }
    }

    /// Whether it has no entries.
    ///
    /// ```
    /// use nalgebra::DMatrix;
    /// use neolung::fit::lm::Jacobian;
    /// assert!(Jacobian::Dense(DMatrix::zeros(0, 0)).is_empty());
    /// ```
    pub fn is_empty(&self) -> bool {
        let (m, n) = self.shape();
        m == 0 || n == 0
    }

    /// The dense matrix.
    ///
    /// ```
    /// use nalgebra::DMatrix;
    /// use neolung::fit::lm::Jacobian;
    /// let m = DMatrix::from_element(2, 2, 1.5);
    /// assert_eq!(Jacobian::Dense(m.clone()).into_dense(), m);
    /// ```
    pub fn into_dense(self) -> DMatrix<f64> {
        match self {
            Jacobian::Dense(m) => m,
            Jacobian::Blocks(b) => b.to_dense(),
        }
    }

    /// Blocks made dense where the matrix is small enough for the dense solvers (fewer than
    /// 100,000 entries or 8 rows per column); anything else unchanged.
    ///
    /// ```
    /// use nalgebra::DMatrix;
    /// use neolung::fit::lm::{Block, Blocks, Jacobian};
    /// let b = Block { row: 0, columns: vec![0], values: DMatrix::from_element(3, 1, 1.0) };
    /// let j = Jacobian::Blocks(Blocks::new(3, 1, vec![b]).unwrap());
    /// assert!(matches!(j.dense_unless_tall(), Jacobian::Dense(_)));
    /// ```
    pub fn dense_unless_tall(self) -> Jacobian {
        match self {
            Jacobian::Blocks(b) if !crate::linalg::is_tall_shape(b.shape()) => {
                Jacobian::Dense(b.to_dense())
            }
            j => j,
        }
    }

    /// Jᵀ r.
    ///
    /// ```
    /// use nalgebra::{DMatrix, DVector};
    /// use neolung::fit::lm::Jacobian;
    /// let j = Jacobian::Dense(DMatrix::identity(2, 2));
    /// assert_eq!(j.tr_mul(&DVector::from_vec(vec![1.0, 2.0])).as_slice(), &[1.0, 2.0]);
    /// ```
    pub fn tr_mul(&self, r: &DVector<f64>) -> DVector<f64> {
        match self {
            Jacobian::Dense(m) => m.tr_mul(r),
            Jacobian::Blocks(b) => b.tr_mul(r),
        }
    }

    /// J x.
    ///
    /// ```
    /// use nalgebra::{DMatrix, DVector};
    /// use neolung::fit::lm::Jacobian;
    /// let j = Jacobian::Dense(DMatrix::from_element(1, 2, 1.0));
    /// assert_eq!(j.mul(&DVector::from_vec(vec![1.0, 2.0]))[0], 3.0);
    /// ```
    pub fn mul(&self, x: &DVector<f64>) -> DVector<f64> {
        match self {
            Jacobian::Dense(m) => m * x,
            Jacobian::Blocks(b) => b.mul(x),
        }
    }

    /// Each column scaled by `d`.
    ///
    /// ```
    /// use nalgebra::{DMatrix, DVector};
    /// use neolung::fit::lm::Jacobian;
    /// let mut j = Jacobian::Dense(DMatrix::from_element(1, 2, 1.0));
    /// j.scale_columns(&DVector::from_vec(vec![2.0, 3.0]));
    /// assert_eq!(j.into_dense()[(0, 1)], 3.0);
    /// ```
    pub fn scale_columns(&mut self, d: &DVector<f64>) {
        match self {
            Jacobian::Dense(m) => {
                for (mut col, dk) in m.column_iter_mut().zip(d.iter()) {
                    col *= *dk;
                }
            }
            Jacobian::Blocks(b) => b.scale_columns(d),
        }
    }

    /// Each row scaled by `w`.
    ///
    /// ```
    /// use nalgebra::{DMatrix, DVector};
    /// use neolung::fit::lm::Jacobian;
    /// let mut j = Jacobian::Dense(DMatrix::from_element(2, 1, 1.0));
    /// j.scale_rows(&DVector::from_vec(vec![2.0, 3.0]));
    /// assert_eq!(j.into_dense()[(1, 0)], 3.0);
    /// ```
    pub fn scale_rows(&mut self, w: &DVector<f64>) {
        match self {
            Jacobian::Dense(m) => {
                for (mut row, wk) in m.row_iter_mut().zip(w.iter()) {
                    row *= *wk;
                }
            }
            Jacobian::Blocks(b) => b.scale_rows(w),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Overlapping blocks with a shared column, a repeated one and a global one.
    fn sample() -> Blocks {
        let m = |r: usize, c: usize, s: f64| {
            DMatrix::from_fn(r, c, |i, j| ((i * 3 + j * 7) as f64 * s).sin())
        };
        let blocks = vec![
            Block {
                row: 0,
                columns: vec![0, 1],
                values: m(30, 2, 0.3),
            },
            Block {
                row: 20,
                columns: vec![2, 3],
                values: m(40, 2, 0.7),
            },
            Block {
                row: 50,
                columns: vec![4, 2],
                values: m(30, 2, 1.1),
            },
            Block {
                row: 0,
                columns: vec![5],
                values: m(80, 1, 0.05),
            },
            Block {
                row: 70,
                columns: vec![1],
                values: m(5, 1, 0.9),
            },
        ];
        Blocks::new(80, 6, blocks).unwrap()
    }

    #[test]
    fn block_products_are_the_dense_ones() {
        let j = sample();
        let d = j.to_dense();
        let r = DVector::from_fn(80, |i, _| (i as f64 * 0.13).cos());
        let x = DVector::from_fn(6, |i, _| 1.0 + i as f64);
        assert!((j.tr_mul(&r) - d.tr_mul(&r)).norm() < 1e-12);
        assert!((j.mul(&x) - &d * &x).norm() < 1e-12);
        assert!((j.gram() - d.tr_mul(&d)).norm() < 1e-12);
        let mut scaled = j.clone();
        scaled.scale_columns(&x);
        scaled.scale_rows(&r);
        let expected = DMatrix::from_diagonal(&r) * &d * DMatrix::from_diagonal(&x);
        assert!((scaled.to_dense() - expected).norm() < 1e-12);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        assert_eq!(one.install(|| j.gram()), j.gram());
    }

    #[test]
    fn the_envelope_order_puts_shared_columns_last() {
        let j = sample();
        let order = j.envelope_order(&j.gram());
        assert_eq!(order.last(), Some(&5));
        let mut sorted = order.clone();
        sorted.sort();
        assert_eq!(sorted, (0..6).collect::<Vec<_>>());
    }
}
