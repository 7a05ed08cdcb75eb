//! The one dense linear-algebra library for SVDs (nalgebra's): the subset selection's and the
//! LM step's.
//!
//! faer's SVD was tried for both and not kept. Its AVX kernels return with the upper halves of
//! the vector registers dirty, and on this machine's Xeon every SSE instruction of the scalar
//! code after them then carries a false dependency: a fit calling it once per LM iteration ran
//! 4.5× slower in wall time at the same instruction count. With `vzeroupper` after each call it
//! was still 18 % slower per fit (same instructions), so nalgebra's stays.

use nalgebra::DMatrix;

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

#[cfg(test)]
mod tests {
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
