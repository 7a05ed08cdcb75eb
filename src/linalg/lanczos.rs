//! The largest eigenvalue of a symmetric positive semi-definite operator by Lanczos with full
//! reorthogonalisation: for the condition number of a Jacobian too large for a dense
//! eigen-decomposition of its Gram matrix (the smallest eigenvalue as the inverse of the
//! inverse's largest).

// Positions run over the Krylov basis built here.
#![allow(clippy::indexing_slicing)]

use nalgebra::{DMatrix, DVector};

/// Relative accuracy at which a Ritz value is taken: its residual bound |β_k s_k| below this
/// share of it.
const TOLERANCE: f64 = 1e-12;

/// The largest eigenvalue of the symmetric positive semi-definite `n × n` operator `apply`,
/// from a fixed start vector (the result does not depend on anything else), or `None` if the
/// iteration does not converge in `n` steps or meets a non-finite value.
pub(crate) fn largest_eigenvalue(
    n: usize,
    apply: impl Fn(&DVector<f64>) -> DVector<f64>,
) -> Option<f64> {
    if n == 0 {
        return None;
    }
    // A fixed start with no special direction: a scrambled sequence.
    let mut q = DVector::from_fn(n, |i, _| {
        let h = (i as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        0.5 + (h >> 11) as f64 / (1u64 << 53) as f64
    });
    q /= q.norm();
    let mut basis: Vec<DVector<f64>> = Vec::new();
    let (mut alpha, mut beta) = (Vec::new(), Vec::new());
    for k in 0..n {
        let mut w = apply(&q);
        alpha.push(q.dot(&w));
        basis.push(q.clone());
        // Twice is enough (Kahan–Parlett).
        for _ in 0..2 {
            for b in &basis {
                let c = b.dot(&w);
                w.axpy(-c, b, 1.0);
            }
        }
        let b = w.norm();
        if !b.is_finite() || alpha.iter().any(|a: &f64| !a.is_finite()) {
            return None;
        }
        let done =
            k + 1 == n || b <= f64::EPSILON * alpha.iter().fold(0.0f64, |m, a| m.max(a.abs()));
        if done || (k + 1) % 8 == 0 {
            let (theta, last) = top_ritz(&alpha, &beta);
            if done || (b * last).abs() <= TOLERANCE * theta.abs() {
                return Some(theta);
            }
        }
        beta.push(b);
        q = w / b;
    }
    None
}

/// The largest eigenvalue of the tridiagonal (α, β) and the last component of its eigenvector.
fn top_ritz(alpha: &[f64], beta: &[f64]) -> (f64, f64) {
    let k = alpha.len();
    let t = DMatrix::from_fn(k, k, |i, j| {
        if i == j {
            alpha[i]
        } else if i + 1 == j {
            beta[i]
        } else if j + 1 == i {
            beta[j]
        } else {
            0.0
        }
    });
    let e = t.symmetric_eigen();
    let top = (0..k)
        .max_by(|&a, &b| e.eigenvalues[a].total_cmp(&e.eigenvalues[b]))
        .unwrap_or(0);
    (e.eigenvalues[top], e.eigenvectors[(k - 1, top)])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanczos_finds_the_largest_eigenvalue_of_a_dense_matrix() {
        let n = 120;
        let b = DMatrix::from_fn(n, n, |i, j| ((i * 7 + j * 3) as f64 * 0.31).sin());
        let a = b.transpose() * &b + DMatrix::identity(n, n) * 1e-3;
        let exact = a.clone().symmetric_eigenvalues().max();
        let found = largest_eigenvalue(n, |v| &a * v).unwrap();
        assert!((found - exact).abs() <= 1e-10 * exact, "{found} vs {exact}");
        // A diagonal operator with clustered top eigenvalues, and one of size 1.
        let d = DVector::from_fn(50, |i, _| 1.0 + i as f64 * 1e-3);
        let top = largest_eigenvalue(50, |v| v.component_mul(&d)).unwrap();
        assert!((top - d.max()).abs() < 1e-9, "{top}");
        assert_eq!(largest_eigenvalue(1, |v| v * 4.0), Some(4.0));
        assert_eq!(largest_eigenvalue(0, |v| v.clone()), None);
    }
}
