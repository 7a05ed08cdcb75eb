//! Fixed-size LU factorizations with partial pivoting: the N × N blocks of Radau's transformed
//! Newton matrix (real or complex, with a solve generic over [`Scalar`]), and the exact 3N × 3N
//! stage matrix of the sensitivities, solved for all directions at once.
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

/// One row of a [`StageLu`]: its entries in the three stage blocks of N.
type StageRow<const N: usize> = [[f64; N]; 3];

/// The 3N × 3N stage matrix of a Radau step, `I − h (A⊗I) diag(J_1, J_2, J_3)`, LU-factored in
/// place with partial pivoting. Its size is fixed by N, and the right-hand sides of its solve are
/// fixed-size arrays, so every loop has a length the compiler knows.
#[derive(Debug, Clone, Copy)]
pub struct StageLu<const N: usize> {
    /// The rows by (stage, component).
    rows: [[StageRow<N>; N]; 3],
    piv: [[usize; N]; 3],
    /// 1/u_kk: the back substitution multiplies.
    inv_diag: [[f64; N]; 3],
}

impl<const N: usize> StageLu<N> {
    /// The zero matrix.
    pub fn new() -> Self {
        StageLu {
            rows: [[[[0.0; N]; 3]; N]; 3],
            piv: std::array::from_fn(|s| std::array::from_fn(|i| s * N + i)),
            inv_diag: [[0.0; N]; 3],
        }
    }

    /// Sets block column `sj` from stage `sj`'s Jacobian: block (si, sj) is
    /// `δ_{si,sj} I − h a[si][sj] J`.
    // Inlined into each copy of the stage solve (see `crate::cpu`).
    #[inline(always)]
    pub fn set_stage_column(&mut self, sj: usize, h: f64, a: &[[f64; 3]; 3], jac: &[[f64; N]; N]) {
        for (si, block) in self.rows.iter_mut().enumerate() {
            let c = h * a[si][sj];
            for (i, row) in block.iter_mut().enumerate() {
                for (j, x) in row[sj].iter_mut().enumerate() {
                    let delta = if si == sj && i == j { 1.0 } else { 0.0 };
                    *x = delta - c * jac[i][j];
                }
            }
        }
    }

    /// Factors the stored matrix in place.
    // Inlined into each copy of the stage solve (see `crate::cpu`).
    #[inline(always)]
    pub fn factor(&mut self) -> Result<(), Singular> {
        let rows = self.rows.as_flattened_mut();
        let piv = self.piv.as_flattened_mut();
        let inv_diag = self.inv_diag.as_flattened_mut();
        // The pivot of column k: the first row from k on with the largest |entry|. Column 0's
        // is searched here; each later column's as the elimination updates its entries.
        let first = rows
            .iter()
            .map(|row| row.as_flattened()[0].abs())
            .enumerate();
        let (mut p, mut best) = first.fold((0, -1.0f64), largest_first);
        for k in 0..rows.len() {
            // Zero or infinite (two comparisons; `is_finite` is integer bit work).
            if !(best > 0.0 && best < f64::INFINITY) {
                return Err(Singular);
            }
            piv[k] = p;
            // Divided before the swap, whose moves then overlap the division's latency.
            let inv = 1.0 / rows[p].as_flattened()[k];
            inv_diag[k] = inv;
            rows.swap(k, p);
            let (upper, lower) = rows.split_at_mut(k + 1);
            // U's part of the pivot row right of the pivot, zero elsewhere: the updates below run
            // over whole rows, whose length the compiler knows (vectorized, unrolled), and leave
            // the entries left of the pivot as they are (x − l·0 = x). Zeroed by a select over
            // the whole row, not a fill of its first k + 1 entries (a `memset` call).
            let mut pivot_row = upper[k];
            for (j, x) in pivot_row.as_flattened_mut().iter_mut().enumerate() {
                *x = if j > k { *x } else { 0.0 };
            }
            let mut next = (k + 1, -1.0f64);
            for (i, row) in lower.iter_mut().enumerate() {
                let l = row.as_flattened()[k] * inv;
                if l != 0.0 {
                    for (xs, us) in row.iter_mut().zip(&pivot_row) {
                        for (x, &u) in xs.iter_mut().zip(us) {
                            *x -= l * u;
                        }
                    }
                }
                row.as_flattened_mut()[k] = l;
                if let Some(&x) = row.as_flattened().get(k + 1) {
                    next = largest_first(next, (k + 1 + i, x.abs()));
                }
            }
            (p, best) = next;
        }
        Ok(())
    }

    /// Solves `A Ẋ = Ḃ` in place (after a successful [`factor`](Self::factor)) for the
    /// derivative parts of `b`, one row per (stage, component): every direction at once, each
    /// elimination step one row update. The real parts are left as they are.
    // Inlined into each copy of the stage solve (see `crate::cpu`).
    #[inline(always)]
    pub fn solve_parts<D: Scalar>(&self, b: &mut [[D; N]; 3]) {
        let rows = self.rows.as_flattened();
        substitute_parts(
            b.as_flattened_mut(),
            self.piv.as_flattened(),
            self.inv_diag.as_flattened(),
            |i| rows[i].as_flattened(),
        );
    }
}

/// The pivot search's step: `(i, v)` replaces the best so far only if strictly larger, so the
/// first of equal entries wins (and a NaN never does).
#[inline(always)]
fn largest_first(best: (usize, f64), (i, v): (usize, f64)) -> (usize, f64) {
    if v > best.1 { (i, v) } else { best }
}

/// Forward and back substitution on the derivative parts of `b` alone (the real parts are left
/// as they are), for an LU with row interchanges `piv`, `row(i)` the factored row i (L's
/// multipliers left of the diagonal, U from it on) and `inv_diag` the 1/u_ii: every direction
/// at once, each elimination step one row update, zero multipliers skipped.
// Inlined into each copy of the stage solve (see `crate::cpu`).
#[inline(always)]
fn substitute_parts<'r, D: Scalar>(
    b: &mut [D],
    piv: &[usize],
    inv_diag: &[f64],
    row: impl Fn(usize) -> &'r [f64],
) {
    for (k, &p) in piv.iter().enumerate() {
        if p > k {
            let (upper, lower) = b.split_at_mut(p);
            std::mem::swap(upper[k].parts_mut(), lower[0].parts_mut());
        }
    }
    let axpy = |target: &mut [f64], c: f64, src: &D| {
        if c != 0.0
            && let Some(src) = src.parts_ref()
        {
            for (x, &y) in target.iter_mut().zip(src.as_ref()) {
                *x -= y * c;
            }
        }
    };
    // Each target row is updated in a local copy, which the compiler keeps in registers across
    // its updates, and stored once.
    for i in 1..b.len() {
        let (done, rest) = b.split_at_mut(i);
        let target = rest[0].parts_mut();
        let mut acc = *target;
        for (&l, bj) in row(i)[..i].iter().zip(done.iter()) {
            axpy(acc.as_mut(), l, bj);
        }
        *target = acc;
    }
    for (i, &d) in inv_diag.iter().enumerate().rev() {
        let (head, tail) = b.split_at_mut(i + 1);
        let target = head[i].parts_mut();
        let mut acc = *target;
        for (&u, bj) in row(i)[i + 1..].iter().zip(tail.iter()) {
            axpy(acc.as_mut(), u, bj);
        }
        for x in acc.as_mut().iter_mut() {
            *x *= d;
        }
        *target = acc;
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
    /// Solves `A ẋ = ḃ` in place for the derivative parts of `b` alone (the real parts are
    /// left as they are): each elimination step one row update of every direction.
    pub fn solve_parts<D: Scalar>(&self, b: &mut [D; N]) {
        substitute_parts(b, &self.piv, self.inv_diag.as_slice(), |i| &self.lu[i]);
    }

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

    /// The stage matrix of N = 2 with h = 1, entries of A chosen so that the first pivot is
    /// exactly zero (1 − 0.5·2): the factorization must pivot.
    fn pivoting_stage_matrix() -> StageLu<2> {
        let a = [[0.5, -0.25, 0.125], [1.0, 0.75, -0.5], [0.25, 2.0, 1.5]];
        let jacs = [
            [[2.0, 5.0], [-3.0, 0.5]],
            [[-1.0, 4.0], [2.5, -7.0]],
            [[0.75, -2.0], [1.0, 3.0]],
        ];
        let mut lu = StageLu::new();
        for (sj, jac) in jacs.iter().enumerate() {
            lu.set_stage_column(sj, 1.0, &a, jac);
        }
        lu
    }

    #[test]
    fn a_stage_block_solve_inverts_the_matrix() {
        use num_dual::DualSVec64;
        let matrix = pivoting_stage_matrix();
        assert_eq!(matrix.rows[0][0][0][0], 0.0);
        // Ẋ: two directions per row; Ḃ = A Ẋ by the unfactored rows.
        let x: [[[f64; 2]; 2]; 3] = [
            [[1.0, -2.0], [0.5, 3.0]],
            [[-1.5, 0.25], [2.0, -0.75]],
            [[4.0, 1.0], [-3.0, 0.125]],
        ];
        let flat_x = x.as_flattened();
        let mut b: [[DualSVec64<2>; 2]; 3] =
            std::array::from_fn(|s| std::array::from_fn(|i| DualSVec64::from((s * 2 + i) as f64)));
        for (row, bi) in matrix.rows.as_flattened().iter().zip(b.as_flattened_mut()) {
            for (&aij, xj) in row.as_flattened().iter().zip(flat_x) {
                for c in 0..2 {
                    bi.parts_mut()[c] += aij * xj[c];
                }
            }
        }
        let mut lu = matrix;
        lu.factor().unwrap();
        assert_ne!(lu.piv[0][0], 0, "the zero pivot was not swapped");
        lu.solve_parts(&mut b);
        for (k, (got, want)) in b.as_flattened().iter().zip(flat_x).enumerate() {
            assert_eq!(got.re, k as f64, "a real part moved");
            for c in 0..2 {
                let d = got.deriv(c);
                assert!((d - want[c]).abs() < 1e-13, "{d} against {}", want[c]);
            }
        }
    }

    #[test]
    fn a_parts_solve_equals_the_dual_solve() {
        use num_dual::DualSVec64;
        // Needs a row swap: the first pivot is zero.
        let lu = SmallLu::factor([[0.0, 2.0, 1.0], [1.0, 1.0, 0.0], [4.0, 0.5, 3.0]]).unwrap();
        let parts = [[1.0, -2.0], [0.5, 3.0], [-1.0, 0.25]];
        let b: [DualSVec64<2>; 3] =
            std::array::from_fn(|i| DualSVec64::from_parts(i as f64, &parts[i]));
        let mut duals = b;
        lu.solve_scalar(&mut duals);
        let mut in_place = b;
        lu.solve_parts(&mut in_place);
        for (i, (x, d)) in in_place.iter().zip(&duals).enumerate() {
            assert_eq!(x.re, i as f64, "a real part moved");
            for k in 0..2 {
                assert!((x.deriv(k) - d.deriv(k)).abs() <= 1e-15 * d.deriv(k).abs().max(1.0));
            }
        }
    }

    #[test]
    fn singular_is_reported() {
        // I − h (A⊗I) diag(J): with A = I/2 and J = 2I every block is zero.
        let a = [[0.5, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 0.5]];
        let mut lu = StageLu::<2>::new();
        for sj in 0..3 {
            lu.set_stage_column(sj, 1.0, &a, &[[2.0, 0.0], [0.0, 2.0]]);
        }
        assert_eq!(lu.factor(), Err(Singular));
    }
}
