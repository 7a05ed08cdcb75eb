//! A small dense LU factorization with partial pivoting whose solve is generic over [`Scalar`]:
//! the factors are real, the right-hand side may carry derivative parts, so one substitution
//! solves the real system and every sensitivity direction at once.
// Indices run below the matrix dimension the factorization was built with.
#![allow(clippy::indexing_slicing)]
// Triangular substitutions read best with explicit indices.
#![allow(clippy::needless_range_loop)]

use crate::scalar::Scalar;
use nalgebra::{Complex, ComplexField};

/// The field of a [`SmallLu`]: real or complex, with a reciprocal for the pivots.
pub(crate) trait PivotField: ComplexField<RealField = f64> + Copy {
    /// 1/x.
    fn reciprocal(self) -> Self;
}

impl PivotField for f64 {
    fn reciprocal(self) -> Self {
        1.0 / self
    }
}

impl PivotField for Complex<f64> {
    /// conj(z)/|z|² with one real division, where the generic complex division takes two
    /// (the complex-pair factorization divides once per pivot).
    fn reciprocal(self) -> Self {
        let r = 1.0 / (self.re * self.re + self.im * self.im);
        Complex::new(self.re * r, -self.im * r)
    }
}

/// The factorization failed: the matrix is singular to working precision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Singular;

/// Row-major dense LU with partial pivoting, reusing its storage between factorizations.
#[derive(Debug, Clone)]
pub struct DenseLu {
    n: usize,
    a: Vec<f64>,
    piv: Vec<usize>,
}

impl DenseLu {
    /// Storage for an `n × n` matrix (all zeros).
    pub fn new(n: usize) -> Self {
        DenseLu {
            n,
            a: vec![0.0; n * n],
            piv: (0..n).collect(),
        }
    }

    /// Mutable access to the matrix entries (row-major) before [`factor`](Self::factor).
    pub fn matrix_mut(&mut self) -> &mut [f64] {
        &mut self.a
    }

    /// Factors the stored matrix in place.
    pub fn factor(&mut self) -> Result<(), Singular> {
        let n = self.n;
        for k in 0..n {
            // Row slices instead of computed indices: no bounds checks in the elimination.
            let (p, best) = self
                .a
                .chunks_exact(n)
                .enumerate()
                .skip(k)
                .map(|(i, row)| (i, row.get(k).map_or(0.0, |v| v.abs())))
                .fold(
                    (k, -1.0f64),
                    |acc, (i, v)| if v > acc.1 { (i, v) } else { acc },
                );
            if best <= 0.0 || !best.is_finite() {
                return Err(Singular);
            }
            if let Some(slot) = self.piv.get_mut(k) {
                *slot = p;
            }
            if p != k {
                let (upper, lower) = self.a.split_at_mut(p * n);
                upper[k * n..(k + 1) * n].swap_with_slice(&mut lower[..n]);
            }
            let (upper, lower) = self.a.split_at_mut((k + 1) * n);
            let pivot_row = &upper[k * n..];
            let inv = 1.0 / pivot_row[k];
            for row in lower.chunks_exact_mut(n) {
                let l = row[k] * inv;
                row[k] = l;
                if l != 0.0 {
                    for (x, &u) in row[k + 1..].iter_mut().zip(&pivot_row[k + 1..]) {
                        *x -= l * u;
                    }
                }
            }
        }
        Ok(())
    }

    /// Solves `A x = b` in place (after a successful [`factor`](Self::factor)).
    #[cfg(test)]
    pub fn solve<D: Scalar>(&self, b: &mut [D]) {
        let n = self.n;
        for (k, &p) in self.piv.iter().enumerate() {
            if p != k {
                b.swap(k, p);
            }
        }
        for (i, row) in self.a.chunks_exact(n).enumerate().skip(1) {
            let (done, rest) = b.split_at_mut(i);
            let mut s = rest[0];
            for (&l, &bj) in row[..i].iter().zip(done.iter()) {
                if l != 0.0 {
                    s -= bj * l;
                }
            }
            rest[0] = s;
        }
        for (i, row) in self.a.chunks_exact(n).enumerate().rev() {
            let (head, tail) = b.split_at_mut(i + 1);
            let mut s = head[i];
            for (&u, &bj) in row[i + 1..].iter().zip(tail.iter()) {
                if u != 0.0 {
                    s -= bj * u;
                }
            }
            head[i] = s / row[i];
        }
    }

    /// Solves `A X = B` in place for an `n × m` block `B` (row-major): all right-hand sides at
    /// once, each elimination step one contiguous row update, the same arithmetic per column
    /// as [`solve`](Self::solve).
    pub fn solve_block(&self, b: &mut [f64], m: usize) {
        let n = self.n;
        if m == 0 || b.len() != n * m {
            return;
        }
        for (k, &p) in self.piv.iter().enumerate() {
            if p != k {
                let (upper, lower) = b.split_at_mut(p * m);
                upper[k * m..(k + 1) * m].swap_with_slice(&mut lower[..m]);
            }
        }
        for (i, row) in self.a.chunks_exact(n).enumerate().skip(1) {
            let (done, rest) = b.split_at_mut(i * m);
            let target = &mut rest[..m];
            for (&l, bj) in row[..i].iter().zip(done.chunks_exact(m)) {
                if l != 0.0 {
                    for (x, &y) in target.iter_mut().zip(bj) {
                        *x -= y * l;
                    }
                }
            }
        }
        for (i, row) in self.a.chunks_exact(n).enumerate().rev() {
            let (head, tail) = b.split_at_mut((i + 1) * m);
            let target = &mut head[i * m..];
            for (&u, bj) in row[i + 1..].iter().zip(tail.chunks_exact(m)) {
                if u != 0.0 {
                    for (x, &y) in target.iter_mut().zip(bj) {
                        *x -= y * u;
                    }
                }
            }
            let d = row[i];
            for x in target.iter_mut() {
                *x /= d;
            }
        }
    }
}

/// A stack-allocated `N × N` LU with partial pivoting over a real or complex field: the two
/// blocks (real and complex-pair) of Radau's transformed Newton matrix.
#[derive(Debug, Clone, Copy)]
pub struct SmallLu<T, const N: usize> {
    lu: [[T; N]; N],
    piv: [usize; N],
    /// 1/u_kk: the back substitution multiplies (a division is several times a multiplication,
    /// and every Newton iteration runs two solves).
    inv_diag: [T; N],
}

impl<T: PivotField, const N: usize> SmallLu<T, N> {
    /// Factors `a`.
    pub fn factor(mut a: [[T; N]; N]) -> Result<Self, Singular> {
        let mut piv = [0usize; N];
        let mut inv_diag = [T::one(); N];
        for k in 0..N {
            let mut p = k;
            // |re| + |im| (LAPACK's cabs1) ranks pivots as well as the modulus, without hypot.
            let mut best = a[k][k].norm1();
            for (i, row) in a.iter().enumerate().skip(k + 1) {
                let v = row[k].norm1();
                if v > best {
                    best = v;
                    p = i;
                }
            }
            if best == 0.0 || !crate::scalar::finite(best) {
                return Err(Singular);
            }
            piv[k] = p;
            if p != k {
                a.swap(k, p);
            }
            let pivot_row = a[k];
            let inv = pivot_row[k].reciprocal();
            inv_diag[k] = inv;
            for row in a.iter_mut().skip(k + 1) {
                let l = row[k] * inv;
                row[k] = l;
                for j in k + 1..N {
                    row[j] -= l * pivot_row[j];
                }
            }
        }
        Ok(SmallLu {
            lu: a,
            piv,
            inv_diag,
        })
    }

    /// Solves `A x = b` in place.
    pub fn solve(&self, b: &mut [T; N]) {
        for k in 0..N {
            let p = self.piv[k];
            if p != k {
                b.swap(k, p);
            }
        }
        for i in 1..N {
            let mut s = b[i];
            for j in 0..i {
                s -= self.lu[i][j] * b[j];
            }
            b[i] = s;
        }
        for i in (0..N).rev() {
            let mut s = b[i];
            for j in i + 1..N {
                s -= self.lu[i][j] * b[j];
            }
            b[i] = s * self.inv_diag[i];
        }
    }
}

impl<const N: usize> SmallLu<f64, N> {
    /// Solves `A x = b` in place for a right-hand side that may carry derivative parts.
    pub fn solve_scalar<D: Scalar>(&self, b: &mut [D]) {
        for k in 0..N {
            let p = self.piv[k];
            if p != k {
                b.swap(k, p);
            }
        }
        for i in 1..N {
            let mut s = b[i];
            for j in 0..i {
                s -= b[j] * self.lu[i][j];
            }
            b[i] = s;
        }
        for i in (0..N).rev() {
            let mut s = b[i];
            for j in i + 1..N {
                s -= b[j] * self.lu[i][j];
            }
            b[i] = s * self.inv_diag[i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_dual::DualSVec64;

    #[test]
    fn solves_a_permuted_system_with_derivatives() {
        // A = [[0, 2], [1, 1]] needs a row swap.
        let mut lu = DenseLu::new(2);
        lu.matrix_mut().copy_from_slice(&[0.0, 2.0, 1.0, 1.0]);
        lu.factor().unwrap();
        let mut b = [
            DualSVec64::<1>::from_parts(4.0, &[2.0]),
            DualSVec64::<1>::from_parts(3.0, &[0.0]),
        ];
        lu.solve(&mut b);
        // x = (1, 2); dx solves A dx = (2, 0): dx = (-1, 1).
        assert!((b[0].re - 1.0).abs() < 1e-15 && (b[1].re - 2.0).abs() < 1e-15);
        assert!((b[0].deriv(0) + 1.0).abs() < 1e-15 && (b[1].deriv(0) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn small_complex_lu_solves() {
        use nalgebra::Complex;
        let c = |re, im| Complex::new(re, im);
        let a = [[c(0.0, 1.0), c(2.0, 0.0)], [c(1.0, -1.0), c(1.0, 0.5)]];
        let x = [c(1.0, 2.0), c(-0.5, 0.25)];
        let mut b = [
            a[0][0] * x[0] + a[0][1] * x[1],
            a[1][0] * x[0] + a[1][1] * x[1],
        ];
        SmallLu::factor(a).unwrap().solve(&mut b);
        assert!((b[0] - x[0]).norm() < 1e-14 && (b[1] - x[1]).norm() < 1e-14);
    }

    #[test]
    fn a_block_solve_equals_column_solves() {
        let mut lu = DenseLu::new(3);
        lu.matrix_mut()
            .copy_from_slice(&[0.0, 2.0, 1.0, 1.0, 1.0, 0.0, 4.0, 0.5, 3.0]);
        lu.factor().unwrap();
        let cols = [[1.0, -2.0, 0.5], [0.0, 3.0, -1.0]];
        let mut block: Vec<f64> = (0..3).flat_map(|i| [cols[0][i], cols[1][i]]).collect();
        lu.solve_block(&mut block, 2);
        for (c, col) in cols.iter().enumerate() {
            let mut x = *col;
            lu.solve(&mut x);
            for i in 0..3 {
                assert_eq!(block[i * 2 + c], x[i]);
            }
        }
    }

    #[test]
    fn singular_is_reported() {
        let mut lu = DenseLu::new(2);
        lu.matrix_mut().copy_from_slice(&[1.0, 2.0, 2.0, 4.0]);
        assert_eq!(lu.factor(), Err(Singular));
    }
}
