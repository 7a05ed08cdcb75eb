//! The one dense linear-algebra library for SVDs (nalgebra's): the subset selection's and the
//! LM step's.
//!
//! faer's SVD was tried for both and not kept. Its AVX kernels return with the upper halves of
//! the vector registers dirty, and on this machine's Xeon every SSE instruction of the scalar
//! code after them then carries a false dependency: a fit calling it once per LM iteration ran
//! 4.5× slower in wall time at the same instruction count. With `vzeroupper` after each call it
//! was still 18 % slower per fit (same instructions), so nalgebra's stays.

use nalgebra::DMatrix;

pub(crate) mod envelope;
pub(crate) mod lanczos;

/// A thin SVD `A = U diag(σ) Vᵀ`, singular values in decreasing order.
pub(crate) struct Svd {
    /// σ, decreasing.
    pub values: Vec<f64>,
    /// U (m × k), columns in the order of `values`.
    pub u: DMatrix<f64>,
    /// V (n × k), columns in the order of `values`.
    pub v: DMatrix<f64>,
}

/// The thin SVD of `a`, or `None` if it is empty or the iteration does not converge.
pub(crate) fn svd(a: &DMatrix<f64>) -> Option<Svd> {
    if a.is_empty() {
        return None;
    }
    // nalgebra's `svd` defaults (5 ε, iterate until converged), without its panic.
    let d = a.clone().try_svd(true, true, 5.0 * f64::EPSILON, 0)?;
    let (u, v_t) = (d.u?, d.v_t?);
    Some(Svd {
        values: d.singular_values.iter().copied().collect(),
        u,
        v: v_t.transpose(),
    })
}

/// Matrices with at least this many entries, and 8 or more rows per column, are reduced to their
/// R factor first in [`values_and_v`]; smaller ones (every fit of the paper's windows) take the
/// direct SVD, unchanged.
const TALL: usize = 100_000;

/// Rows per block of the Gram sums.
const BLOCK: usize = 2048;

/// The singular values (decreasing) and V of `a`, without U: for a tall matrix (a long
/// recording's Jacobian) from the SVD of its R factor, by Cholesky-QR2 (Fukaya et al. 2014):
/// R₁ = chol(AᵀA), then R₂ = chol((AR₁⁻¹)ᵀ(AR₁⁻¹)) and R = R₂R₁, as accurate as a Householder QR
/// while κ(A) < 1e8, with the Gram sums formed block by block (matrix products, in a fixed order:
/// the result does not depend on the thread count). Where a Cholesky factor does not exist (κ
/// too large) the direct SVD is used. A = QR and R = U_r Σ Vᵀ give A's Σ and V.
pub(crate) fn values_and_v(a: &DMatrix<f64>) -> Option<(Vec<f64>, DMatrix<f64>)> {
    if !is_tall(a) {
        return svd(a).map(|d| (d.values, d.v));
    }
    let Some(r) = cholesky_qr2(a) else {
        return svd(a).map(|d| (d.values, d.v));
    };
    svd(&r).map(|d| (d.values, d.v))
}

/// Whether `a` is a long recording's Jacobian: [`TALL`] entries or more, 8 or more rows per
/// column.
pub(crate) fn is_tall(a: &DMatrix<f64>) -> bool {
    is_tall_shape(a.shape())
}

/// [`is_tall`] of a matrix of this shape.
pub(crate) fn is_tall_shape((m, n): (usize, usize)) -> bool {
    m * n >= TALL && m >= 8 * n && n > 0
}

/// R of A = QR by Cholesky-QR2, or `None` where a Gram matrix is not numerically positive
/// definite.
fn cholesky_qr2(a: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let r1 = upper_cholesky(gram(a, None))?;
    let r1_inv = r1.clone().try_inverse()?;
    let r2 = upper_cholesky(gram(a, Some(&r1_inv)))?;
    Some(r2 * r1)
}

/// The upper Cholesky factor R (G = RᵀR).
fn upper_cholesky(g: DMatrix<f64>) -> Option<DMatrix<f64>> {
    Some(g.cholesky()?.l().transpose())
}

/// AᵀA summed over row blocks, each block's product taken over only the columns that have a
/// nonzero in it (a long recording's Jacobian is banded: a breath's parameters act for a few
/// breaths), so the cost grows with the rows, not with rows × columns². In parallel, added in a
/// fixed order.
pub(crate) fn sparse_gram(a: &DMatrix<f64>) -> DMatrix<f64> {
    use rayon::prelude::*;
    let (m, n) = a.shape();
    let starts: Vec<usize> = (0..m).step_by(BLOCK).collect();
    let parts: Vec<(Vec<usize>, DMatrix<f64>)> = starts
        .par_iter()
        .map(|&i| {
            let rows = BLOCK.min(m - i);
            let block = a.rows(i, rows);
            let active: Vec<usize> = (0..n)
                .filter(|&j| block.column(j).iter().any(|v| *v != 0.0))
                .collect();
            let b = block.select_columns(active.iter());
            (active, b.transpose() * &b)
        })
        .collect();
    let mut g = DMatrix::zeros(n, n);
    for (active, part) in &parts {
        for (k, &p) in active.iter().enumerate() {
            for (l, &q) in active.iter().enumerate() {
                if let (Some(x), Some(v)) = (g.get_mut((p, q)), part.get((k, l))) {
                    *x += v;
                }
            }
        }
    }
    g
}

/// The singular values of a matrix A from its Gram matrix AᵀA (decreasing): the square roots of
/// its eigenvalues, negative rounding clipped to zero. For a condition estimate, where the
/// squared conditioning is harmless.
pub(crate) fn singular_values_from_gram(g: &DMatrix<f64>) -> Vec<f64> {
    let mut v: Vec<f64> = g
        .clone()
        .symmetric_eigenvalues()
        .iter()
        .map(|e| e.max(0.0).sqrt())
        .collect();
    v.sort_by(|a, b| b.total_cmp(a));
    v
}

/// The condition number of a matrix A from its Gram matrix G = AᵀA and G's Cholesky factor:
/// √(λ_max(G) · λ_max(G⁻¹)), each by Lanczos (G⁻¹ applied through the factor). Infinite where G
/// has no factor (A is numerically rank-deficient).
pub(crate) fn condition_from_gram(g: &DMatrix<f64>, factor: Option<&envelope::Envelope>) -> f64 {
    let Some(factor) = factor else {
        return f64::INFINITY;
    };
    let n = g.nrows();
    let top = lanczos::largest_eigenvalue(n, |v| g * v);
    let inverse_top = lanczos::largest_eigenvalue(n, |v| factor.solve(v));
    match (top, inverse_top) {
        (Some(a), Some(b)) if a > 0.0 && b > 0.0 => (a * b).sqrt(),
        _ => f64::INFINITY,
    }
}

/// (A·T)ᵀ(A·T), T = `right` or the identity, summed over row blocks (in parallel, added in a
/// fixed order).
pub(crate) fn gram(a: &DMatrix<f64>, right: Option<&DMatrix<f64>>) -> DMatrix<f64> {
    use rayon::prelude::*;
    let (m, n) = a.shape();
    let starts: Vec<usize> = (0..m).step_by(BLOCK).collect();
    let parts: Vec<DMatrix<f64>> = starts
        .par_iter()
        .map(|&i| {
            let mut b = a.rows(i, BLOCK.min(m - i)).clone_owned();
            if let Some(t) = right {
                b = &b * t;
            }
            b.transpose() * &b
        })
        .collect();
    parts.iter().fold(DMatrix::zeros(n, n), |acc, p| acc + p)
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_tall_path_gives_the_direct_svds_values_and_v() {
        let a = DMatrix::from_fn(20_000, 12, |i, j| {
            ((i * 7 + j * 13) as f64 * 0.37).sin() / (1.0 + j as f64) + 1e-3 * (i as f64).sqrt()
        });
        let direct = svd(&a).unwrap();
        let (values, v) = values_and_v(&a).unwrap();
        for (x, y) in values.iter().zip(&direct.values) {
            assert!((x - y).abs() < 1e-12 * direct.values[0], "{x} vs {y}");
        }
        // Columns of V up to sign.
        for (c, d) in v.column_iter().zip(direct.v.column_iter()) {
            let sign = c.dot(&d).signum();
            assert!((c * sign - d).norm() < 1e-9);
        }
        // The banded Gram equals the dense one; the Gram's singular values those of the SVD.
        let mut banded = a.clone();
        for i in 0..banded.nrows() {
            for j in 0..banded.ncols() {
                if j > 2 && (i / 3000) % 4 != j % 4 {
                    banded[(i, j)] = 0.0;
                }
            }
        }
        let dense = gram(&banded, None);
        assert!((sparse_gram(&banded) - &dense).norm() < 1e-12 * dense.norm());
        let from_gram = singular_values_from_gram(&dense);
        let exact = svd(&banded).unwrap().values;
        for (x, y) in from_gram.iter().zip(&exact) {
            assert!((x - y).abs() < 1e-6 * exact[0], "{x} vs {y}");
        }
        let small = DMatrix::from_fn(400, 6, |i, j| ((i + 3 * j) as f64).cos());
        assert_eq!(values_and_v(&small).unwrap().0, svd(&small).unwrap().values);
    }

    use super::*;

    #[test]
    fn svd_is_sorted_reconstructs_and_does_not_depend_on_the_thread_count() {
        let a = DMatrix::from_fn(400, 20, |i, j| {
            ((i * 7 + j * 13) as f64 * 0.37).sin() / (1.0 + j as f64)
        });
        let in_pool = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| svd(&a).unwrap())
        };
        let (one, two) = (in_pool(1), in_pool(2));
        assert_eq!(one.values, two.values);
        assert_eq!(one.v, two.v);
        assert_eq!(one.u, two.u);
        // And it is an SVD: A = U diag(σ) Vᵀ.
        let back = &one.u
            * DMatrix::from_diagonal(&nalgebra::DVector::from_vec(one.values.clone()))
            * one.v.transpose();
        assert!((back - &a).norm() < 1e-12 * a.norm());
        assert!(one.values.windows(2).all(|w| w[0] >= w[1]));
        let eye = DMatrix::<f64>::identity(20, 20);
        assert!((one.u.transpose() * &one.u - &eye).norm() < 1e-12);
        assert!((one.v.transpose() * &one.v - &eye).norm() < 1e-12);
    }
}
