//! The one dense linear-algebra library for SVDs (faer), behind nalgebra matrices.
//!
//! Always sequential: faer's default parallelism is the current rayon pool, whose size would
//! change the rounding, and so the results' bits, with the thread count. And on a thread of its
//! own: run on the caller's thread, faer's SIMD kernels left the caller's later (scalar) work
//! measurably slower at the same instruction count (`reproduce --quick` 9 s → 12 s).

use nalgebra::DMatrix;

/// A thin SVD `A = U diag(σ) Vᵀ`, singular values in decreasing order.
pub(crate) struct Svd {
    /// σ, decreasing.
    pub values: Vec<f64>,
    /// U (m × k), columns in the order of `values`.
    #[cfg_attr(not(test), allow(dead_code))]
    pub u: DMatrix<f64>,
    /// V (n × k), columns in the order of `values`.
    pub v: DMatrix<f64>,
}

/// The thin SVD of `a`, or `None` if faer's iteration does not converge.
// Indices run below the dimensions of the matrices being converted.
#[allow(clippy::indexing_slicing)]
pub(crate) fn svd(a: &DMatrix<f64>) -> Option<Svd> {
    std::thread::scope(|scope| scope.spawn(|| svd_here(a)).join().ok().flatten())
}

/// [`svd`] on the calling thread.
// Indices run below the dimensions of the matrices being converted.
#[allow(clippy::indexing_slicing)]
fn svd_here(a: &DMatrix<f64>) -> Option<Svd> {
    let (m, n) = a.shape();
    use faer::linalg::svd::{self as fsvd, ComputeSvdVectors};
    let f = faer::Mat::<f64>::from_fn(m, n, |i, j| a[(i, j)]);
    let k = m.min(n);
    let (mut u, mut v) = (faer::Mat::<f64>::zeros(m, k), faer::Mat::<f64>::zeros(n, k));
    let mut s = faer::diag::Diag::<f64>::zeros(k);
    let par = faer::Par::Seq;
    let thin = ComputeSvdVectors::Thin;
    let scratch = fsvd::svd_scratch::<f64>(m, n, thin, thin, par, Default::default());
    let mut buffer = faer::dyn_stack::MemBuffer::new(scratch);
    let stack = faer::dyn_stack::MemStack::new(&mut buffer);
    let params = Default::default();
    fsvd::svd(
        f.as_ref(),
        s.as_mut(),
        Some(u.as_mut()),
        Some(v.as_mut()),
        par,
        stack,
        params,
    )
    .ok()?;
    let s = s.column_vector();
    let mut order: Vec<usize> = (0..k).collect();
    order.sort_by(|&a, &b| s[b].total_cmp(&s[a]));
    Some(Svd {
        values: order.iter().map(|&i| s[i]).collect(),
        u: DMatrix::from_fn(m, k, |i, c| u[(i, order[c])]),
        v: DMatrix::from_fn(n, k, |i, c| v[(i, order[c])]),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn svd_bits_do_not_depend_on_the_thread_count() {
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
    }
}
