//! Practical identifiability from a scaled sensitivity matrix: composite sensitivities and their
//! ranking, and SVD/QR subset selection (Ipsen, Kelley & Pope 2011), then the paper's rule that
//! combines the six scenarios into μ_est.
//!
//! ```
//! use nalgebra::DMatrix;
//! use neolung::ident::analyse;
//! // Columns 0 and 1 are parallel: only one of them is identifiable.
//! let s = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 0.0, 1.0, 2.0, 1.0, 1.0, 2.0, -1.0]);
//! let a = analyse(&s, 1e-3).unwrap();
//! assert_eq!(a.numerical_rank, 2);
//! let mut chosen = a.subset.clone();
//! chosen.sort();
//! assert!(chosen == vec![0, 2] || chosen == vec![1, 2]); // one of the parallel pair, and column 2
//! ```
// Indices run over the columns of the sensitivity matrix being analysed (n parameters, with
// ranks, norms and pivots stored per column).
#![allow(clippy::indexing_slicing)]

pub mod design;
pub mod subsets;

use nalgebra::DMatrix;
use serde::Serialize;

/// The paper's rank cutoff η = 10·ε_FD = 1e-3.
pub const ETA: f64 = 1e-3;

/// The analysis of one scaled sensitivity matrix (m × n).
///
/// ```
/// use nalgebra::DMatrix;
/// use neolung::ident::analyse;
/// let s = DMatrix::from_row_slice(3, 2, &[3.0, 0.0, 4.0, 0.0, 0.0, 1.0]);
/// let a = analyse(&s, 1e-3).unwrap();
/// assert_eq!(a.composite, vec![5.0, 1.0]);
/// assert_eq!(a.rank, vec![1, 2]);
/// assert_eq!((a.numerical_rank, a.pivots.as_slice(), a.subset.as_slice()), (2, &[0, 1][..], &[0, 1][..]));
/// assert!((a.singular_values[0] - 5.0).abs() < 1e-12);
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct Analysis {
    /// Composite sensitivities `S_j = ‖Ŝ_:,j‖₂`.
    pub composite: Vec<f64>,
    /// Rank of each column by composite sensitivity (1 = most sensitive).
    pub rank: Vec<usize>,
    /// Singular values, descending.
    pub singular_values: Vec<f64>,
    /// ρ = #{i : σ_i/σ_1 > η}.
    pub numerical_rank: usize,
    /// Column indices in QR pivot order (all n).
    pub pivots: Vec<usize>,
    /// The first ρ pivots: the identifiable subset.
    pub subset: Vec<usize>,
}

/// Why an analysis could not be done.
///
/// ```
/// use nalgebra::DMatrix;
/// use neolung::ident::{IdentError, analyse};
/// let s = DMatrix::from_row_slice(2, 2, &[1.0, f64::NAN, 0.0, 1.0]);
/// assert!(matches!(analyse(&s, 1e-3), Err(IdentError::BadMatrix(_))));
/// assert!(analyse(&DMatrix::zeros(0, 0), 1e-3).is_err());
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum IdentError {
    /// The matrix is empty or not finite.
    #[error("sensitivity matrix is unusable: {0}")]
    BadMatrix(String),
    /// The SVD did not converge.
    #[error("SVD did not converge")]
    Svd,
}

/// Column 2-norms.
///
/// ```
/// use nalgebra::DMatrix;
/// let s = DMatrix::from_row_slice(2, 2, &[3.0, 0.0, 4.0, 1.0]);
/// // The 2-norm of each column.
/// let c = neolung::ident::composite(&s);
/// assert_eq!(c, vec![5.0, 1.0]);
/// ```
pub fn composite(s: &DMatrix<f64>) -> Vec<f64> {
    s.column_iter().map(|c| c.norm()).collect()
}

/// Ranks (1 = largest); ties keep the column order.
///
/// ```
/// assert_eq!(neolung::ident::ranks(&[0.5, 2.0, 0.5, 1.0]), vec![3, 1, 4, 2]);
/// ```
pub fn ranks(values: &[f64]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| values[b].total_cmp(&values[a]).then(a.cmp(&b)));
    let mut rank = vec![0; values.len()];
    for (r, &j) in order.iter().enumerate() {
        rank[j] = r + 1;
    }
    rank
}

/// Singular values (descending, sorted explicitly) and right singular vectors (columns, in the
/// same order) from nalgebra's thin SVD.
///
/// ```
/// use nalgebra::DMatrix;
/// use neolung::ident::svd;
/// let s = DMatrix::from_row_slice(3, 2, &[0.0, 2.0, 3.0, 0.0, 0.0, 0.0]);
/// let (sigma, v) = svd(&s).unwrap();
/// assert!((sigma[0] - 3.0).abs() < 1e-12 && (sigma[1] - 2.0).abs() < 1e-12);
/// assert!((v[(0, 0)].abs() - 1.0).abs() < 1e-12); // σ = 3 belongs to column 0
/// ```
pub fn svd(s: &DMatrix<f64>) -> Result<(Vec<f64>, DMatrix<f64>), IdentError> {
    let svd = crate::linalg::svd(s).ok_or(IdentError::Svd)?;
    Ok((svd.values, svd.v))
}

/// Numerical rank: the number of singular values with σ_i/σ_1 > η (strict).
///
/// ```
/// assert_eq!(neolung::ident::numerical_rank(&[2.0, 1.0, 1e-4], 1e-3), 2);
/// ```
pub fn numerical_rank(singular_values: &[f64], eta: f64) -> usize {
    match singular_values.first() {
        Some(&s1) if s1 > 0.0 => singular_values.iter().filter(|&&s| s / s1 > eta).count(),
        _ => 0,
    }
}

/// Householder QR with column pivoting on the largest *remaining column 2-norm* (LAPACK
/// xGEQP3's rule; ties go to the first index; norms recomputed, not downdated). Returns the
/// pivot order. nalgebra's `ColPivQR` pivots on the largest entry instead and is not used.
///
/// ```
/// use nalgebra::DMatrix;
/// use neolung::ident::pivoted_qr_order;
/// // Column 1 is the longest; after removing it, column 2 keeps more of its norm than column 0.
/// let w = DMatrix::from_row_slice(3, 3, &[1.0, 4.0, 0.0, 1.0, 0.0, 2.0, 0.0, 0.0, 0.5]);
/// assert_eq!(pivoted_qr_order(&w), vec![1, 2, 0]);
/// ```
pub fn pivoted_qr_order(w: &DMatrix<f64>) -> Vec<usize> {
    let (m, n) = w.shape();
    let mut a = w.clone();
    let mut perm: Vec<usize> = (0..n).collect();
    for k in 0..n.min(m) {
        let norm2 = |a: &DMatrix<f64>, j: usize| (k..m).map(|i| a[(i, j)] * a[(i, j)]).sum::<f64>();
        let mut best = k;
        let mut best_norm = norm2(&a, k);
        for j in k + 1..n {
            let nj = norm2(&a, j);
            if nj > best_norm {
                best = j;
                best_norm = nj;
            }
        }
        a.swap_columns(k, best);
        perm.swap(k, best);
        // Householder reflection zeroing a[k+1.., k].
        let alpha = best_norm.sqrt();
        if alpha == 0.0 {
            continue;
        }
        let x0 = a[(k, k)];
        let beta = if x0 >= 0.0 { -alpha } else { alpha };
        let mut v: Vec<f64> = (k..m).map(|i| a[(i, k)]).collect();
        v[0] -= beta;
        let vnorm2: f64 = v.iter().map(|x| x * x).sum();
        if vnorm2 == 0.0 {
            continue;
        }
        for j in k..n {
            let dot: f64 = (k..m).map(|i| v[i - k] * a[(i, j)]).sum();
            let f = 2.0 * dot / vnorm2;
            for i in k..m {
                a[(i, j)] -= f * v[i - k];
            }
        }
    }
    perm
}

/// The full analysis of a scaled sensitivity matrix with rank cutoff η.
///
/// ```
/// use nalgebra::DMatrix;
/// use neolung::ident::analyse;
/// // Column 2 is twice column 0: one of the two cannot be identified.
/// let s = DMatrix::from_row_slice(4, 3, &[
///     1.0, 0.0, 2.0,
///     0.0, 1.0, 0.0,
///     1.0, 1.0, 2.0,
///     2.0, 0.5, 4.0,
/// ]);
/// let a = analyse(&s, 1e-3).unwrap();
/// assert_eq!(a.numerical_rank, 2);
/// assert_eq!(a.subset.len(), 2);
/// assert!(a.subset.contains(&1));
/// ```
pub fn analyse(s: &DMatrix<f64>, eta: f64) -> Result<Analysis, IdentError> {
    if s.nrows() == 0 || s.ncols() == 0 {
        return Err(IdentError::BadMatrix("no rows or no columns".into()));
    }
    if s.iter().any(|x| !x.is_finite()) {
        return Err(IdentError::BadMatrix("non-finite entries".into()));
    }
    let composite = composite(s);
    let rank = ranks(&composite);
    let (singular_values, v) = svd(s)?;
    let rho = numerical_rank(&singular_values, eta);
    // W = V_ρᵀ (ρ × n); the subset depends only on span(V_ρ), not on sign conventions.
    let w = v.columns(0, rho).transpose();
    let pivots = pivoted_qr_order(&w);
    Ok(Analysis {
        composite,
        rank,
        singular_values,
        numerical_rank: rho,
        subset: pivots[..rho].to_vec(),
        pivots,
    })
}

/// The six scenarios combined, as in the paper's Tables *sens_rank* and *subset*.
///
/// ```
/// use nalgebra::DMatrix;
/// use neolung::ident::{analyse, combine};
/// let s = DMatrix::from_row_slice(3, 3, &[5.0, 0.0, 1e-3, 0.0, 4.0, 0.0, 1.0, 1.0, 0.0]);
/// let a = analyse(&s, 1e-3).unwrap();
/// let c = combine(&[a.clone(), a]);
/// assert_eq!(c.average_rank, vec![1.0, 2.0, 3.0]);
/// assert_eq!(c.order, vec![0, 1, 2]);
/// assert_eq!(c.gap_ratios.len(), 2);
/// assert!(c.estimated.iter().all(|j| c.sensitive.contains(j)));
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct Combined {
    /// Mean rank of each parameter over the scenarios.
    pub average_rank: Vec<f64>,
    /// Mean composite sensitivity of each parameter over the scenarios.
    pub average_composite: Vec<f64>,
    /// In how many scenarios each parameter was chosen by subset selection.
    pub chosen_count: Vec<usize>,
    /// Parameter indices by decreasing average composite sensitivity.
    pub order: Vec<usize>,
    /// Ratios S_(k)/S_(k+1) of consecutive average composites in that order (k = 1 … n−1).
    pub gap_ratios: Vec<f64>,
    /// Positions (number of parameters before the gap) of the largest and second-largest gaps
    /// after the first two parameters (above [`GAP_FLOOR`]).
    pub gaps: Vec<usize>,
    /// μ_sens: the parameters before the largest gap.
    pub sensitive: Vec<usize>,
    /// μ_est: those of μ_sens chosen in at least `n_scenarios − 1` scenarios.
    pub estimated: Vec<usize>,
}

/// Gaps are looked for among parameters with at least this fraction of the largest average
/// composite sensitivity.
pub const GAP_FLOOR: f64 = 0.01;

/// Combines per-scenario analyses of the same parameter list with the paper's rule, automated:
/// μ_sens = parameters before the largest gap (ratio of consecutive average composite
/// sensitivities, looked for after the first two parameters and above [`GAP_FLOOR`]); μ_est =
/// μ_sens ∩ {chosen in all or all but one scenario}, in the order of decreasing average
/// composite sensitivity.
///
/// ```
/// use nalgebra::DMatrix;
/// use neolung::ident::{analyse, combine};
/// // Two "scenarios" over three parameters; the third is barely sensitive in both.
/// let s1 = DMatrix::from_row_slice(3, 3, &[5.0, 0.0, 1e-3, 0.0, 4.0, 0.0, 1.0, 1.0, 0.0]);
/// let s2 = DMatrix::from_row_slice(3, 3, &[4.0, 1.0, 0.0, 0.0, 5.0, 1e-3, 1.0, 0.0, 0.0]);
/// let c = combine(&[analyse(&s1, 1e-3).unwrap(), analyse(&s2, 1e-3).unwrap()]);
/// assert_eq!(c.order[2], 2); // the least sensitive, on average
/// assert_eq!(c.chosen_count.len(), 3);
/// ```
pub fn combine(analyses: &[Analysis]) -> Combined {
    let n = analyses.first().map_or(0, |a| a.composite.len());
    let k = analyses.len().max(1) as f64;
    let average_rank: Vec<f64> = (0..n)
        .map(|j| analyses.iter().map(|a| a.rank[j] as f64).sum::<f64>() / k)
        .collect();
    let average_composite: Vec<f64> = (0..n)
        .map(|j| analyses.iter().map(|a| a.composite[j]).sum::<f64>() / k)
        .collect();
    let chosen_count: Vec<usize> = (0..n)
        .map(|j| analyses.iter().filter(|a| a.subset.contains(&j)).count())
        .collect();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| {
        average_composite[b]
            .total_cmp(&average_composite[a])
            .then(a.cmp(&b))
    });
    let gap_ratios: Vec<f64> = order
        .windows(2)
        .map(|w| average_composite[w[0]] / average_composite[w[1]].max(f64::MIN_POSITIVE))
        .collect();
    // Gap after position p (p parameters before it) has ratio gap_ratios[p − 1]. Looked for from
    // p = 3 (after the first two parameters, as the paper does) among parameters whose average
    // composite is at least GAP_FLOOR of the largest: a gap inside the insensitive tail separates
    // nothing of interest.
    let top = order.first().map_or(0.0, |&j| average_composite[j]);
    let mut candidates: Vec<usize> = (3..n)
        .filter(|&p| average_composite[order[p]] >= GAP_FLOOR * top)
        .collect();
    candidates.sort_by(|&a, &b| {
        gap_ratios[b - 1]
            .total_cmp(&gap_ratios[a - 1])
            .then(a.cmp(&b))
    });
    let gaps: Vec<usize> = candidates.into_iter().take(2).collect();
    let cut = gaps.first().copied().unwrap_or(n);
    let sensitive: Vec<usize> = order[..cut].to_vec();
    let need = analyses.len().saturating_sub(1).max(1);
    let estimated = sensitive
        .iter()
        .copied()
        .filter(|&j| chosen_count[j] >= need)
        .collect();
    Combined {
        average_rank,
        average_composite,
        chosen_count,
        order,
        gap_ratios,
        gaps,
        sensitive,
        estimated,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rank_of_a_known_low_rank_matrix() {
        // 5 × 4 with column 3 = column 0 + column 1: rank 3.
        let mut s = DMatrix::from_fn(5, 4, |i, j| ((i * 7 + j * 3) % 5) as f64 + 0.5 * j as f64);
        for i in 0..5 {
            s[(i, 3)] = s[(i, 0)] + s[(i, 1)];
        }
        let a = analyse(&s, 1e-3).unwrap();
        assert_eq!(a.numerical_rank, 3);
        assert!(a.singular_values.windows(2).all(|w| w[0] >= w[1]));
        assert!(a.singular_values[3] / a.singular_values[0] < 1e-12);
    }

    #[test]
    fn largest_norm_pivoting_differs_from_largest_entry_pivoting() {
        // Column 0 has the largest entry (3), column 1 the largest norm (sqrt(8) ≈ 2.83 < 3,
        // but with the rest: col0 = (3, 0, 0) has norm 3, col1 = (2, 2, 2) norm 3.46).
        let w = DMatrix::from_row_slice(3, 3, &[3.0, 2.0, 0.1, 0.0, 2.0, 0.1, 0.0, 2.0, 0.1]);
        let order = pivoted_qr_order(&w);
        assert_eq!(order[0], 1, "largest column norm first");
        // Largest-entry pivoting would pick column 0 first.
        let (imax, _) =
            w.iter().enumerate().fold(
                (0, 0.0),
                |acc, (i, v)| {
                    if v.abs() > acc.1 { (i, v.abs()) } else { acc }
                },
            );
        assert_eq!(imax / 3, 0);
        // After removing column 1's direction, column 0 has the larger remaining norm.
        assert_eq!(order[1], 0);
    }

    #[test]
    fn pivots_match_faer_column_pivoted_qr() {
        let w = DMatrix::from_fn(4, 9, |i, j| {
            ((i as f64 + 1.3) * (j as f64 * 0.7 + 0.2)).sin()
        });
        let ours = pivoted_qr_order(&w);
        let f = faer::Mat::<f64>::from_fn(4, 9, |i, j| w[(i, j)]);
        let qr = f.col_piv_qr();
        let (fwd, _) = qr.P().arrays();
        let theirs: Vec<usize> = fwd.to_vec();
        assert_eq!(ours[..4], theirs[..4]);
    }

    #[test]
    fn ties_go_to_the_first_index() {
        let w = DMatrix::from_row_slice(2, 3, &[1.0, 0.0, 1.0, 0.0, 1.0, 0.0]);
        assert_eq!(pivoted_qr_order(&w)[0], 0);
    }

    #[test]
    fn combine_finds_the_gap() {
        let mk = |c: Vec<f64>, subset: Vec<usize>| Analysis {
            rank: ranks(&c),
            composite: c,
            singular_values: vec![],
            numerical_rank: subset.len(),
            pivots: subset.clone(),
            subset,
        };
        let a = vec![
            mk(vec![10.0, 8.0, 7.0, 6.5, 0.5, 0.4, 1e-4], vec![0, 1, 2, 4]),
            mk(vec![11.0, 7.0, 7.5, 6.0, 0.6, 0.3, 1e-4], vec![0, 1, 3, 4]),
        ];
        let c = combine(&a);
        assert_eq!(c.gaps[0], 4);
        assert_eq!(c.sensitive, vec![0, 1, 2, 3]);
        assert_eq!(c.chosen_count, vec![2, 2, 1, 1, 2, 0, 0]);
        // The tail drop 0.35 → 1e-4 is the largest ratio but lies below the floor.
        assert!(!c.gaps.contains(&6));
        // need = max(2 - 1, 1) = 1: all of μ_sens chosen at least once.
        assert_eq!(c.estimated, vec![0, 1, 2, 3]);
    }
}
