//! Two subset methods beside SVD/QR (Olufsen & Ottesen 2013): structured correlation, which
//! drops parameters until no pair of the rest is correlated beyond a threshold, and the Hessian
//! subspace method, which picks the ρ parameters whose coordinate subspace lies closest to the
//! dominant eigenspace of ŜᵀŜ.
//!
//! ```
//! use nalgebra::DMatrix;
//! use neolung::ident::subsets::{correlation, subspace};
//! // Columns 0 and 1 nearly parallel, column 2 independent.
//! let s = DMatrix::from_row_slice(4, 3, &[1.0, 1.01, 0.0, 1.0, 0.99, 0.2, 1.0, 1.0, 1.0, 0.0, 0.02, -0.5]);
//! let c = correlation(&s, 0.95, 1e-3).unwrap();
//! assert_eq!(c.subset.len(), 2);
//! let h = subspace(&s, 2, 200_000).unwrap();
//! assert_eq!(h.subset.len(), 2);
//! ```
// Indices run over the columns of the matrix analysed and of its SVD's V, sized together.
#![allow(clippy::indexing_slicing)]

use super::{IdentError, composite, svd};
use nalgebra::DMatrix;
use serde::Serialize;

/// Why the correlation method dropped a parameter.
///
/// ```
/// use neolung::ident::subsets::Dropped;
/// let d = Dropped::Correlated { param: 1, with: 0, correlation: -0.99 };
/// assert!(matches!(d, Dropped::Correlated { .. }));
/// ```
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "reason", rename_all = "kebab-case")]
pub enum Dropped {
    /// The candidates' Ŝ was rank deficient (σ_min/σ_1 ≤ η): the parameter with the largest
    /// share of the null direction went first, so that the correlations are defined.
    RankDeficient {
        /// The parameter dropped (column index).
        param: usize,
        /// σ_min/σ_1 of the candidates before.
        sigma_ratio: f64,
    },
    /// The less sensitive of the most correlated pair.
    Correlated {
        /// The parameter dropped.
        param: usize,
        /// The other of the pair, kept.
        with: usize,
        /// Their correlation.
        correlation: f64,
    },
}

/// The result of [`correlation`].
///
/// ```
/// use nalgebra::DMatrix;
/// use neolung::ident::subsets::correlation;
/// let s = DMatrix::<f64>::identity(3, 2);
/// let c = correlation(&s, 0.95, 1e-3).unwrap();
/// assert_eq!((c.subset.clone(), c.dropped.len()), (vec![0, 1], 0));
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct CorrelationSubset {
    /// The kept parameters, in column order.
    pub subset: Vec<usize>,
    /// The parameters dropped, in order, and why.
    pub dropped: Vec<Dropped>,
    /// The largest |correlation| among the kept parameters.
    pub max_correlation: f64,
}

/// Structured correlation: correlations from (ŜᵀŜ)⁻¹ of the candidates (at first all columns);
/// while a pair has |r| > `threshold`, drop the less sensitive (smaller composite sensitivity)
/// of the most correlated pair, and recompute. A rank-deficient candidate set (σ_min/σ_1 ≤ `eta`)
/// first loses the parameter with the largest share of the null direction.
///
/// ```
/// use nalgebra::DMatrix;
/// use neolung::ident::subsets::{Dropped, correlation};
/// // Column 1 = 2 × column 0 exactly: rank deficient; the rest is fine.
/// let s = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 0.0, 1.0, 2.0, 1.0, 0.5, 1.0, -1.0]);
/// let c = correlation(&s, 0.95, 1e-3).unwrap();
/// assert_eq!(c.subset.len(), 2);
/// assert!(matches!(c.dropped[0], Dropped::RankDeficient { .. }));
/// ```
pub fn correlation(
    s: &DMatrix<f64>,
    threshold: f64,
    eta: f64,
) -> Result<CorrelationSubset, IdentError> {
    check(s)?;
    if !(threshold > 0.0 && threshold < 1.0) {
        return Err(IdentError::BadMatrix(format!(
            "correlation threshold {threshold} must lie in (0, 1)"
        )));
    }
    let sens = composite(s);
    let mut kept: Vec<usize> = (0..s.ncols()).collect();
    let mut dropped = Vec::new();
    loop {
        let sub = columns(s, &kept);
        let (sigma, v) = svd(&sub)?;
        let (s1, smin) = (sigma[0], sigma[sigma.len() - 1]);
        if kept.len() > 1 && smin <= eta * s1 {
            let null = v.column(sigma.len() - 1);
            let k = (0..kept.len())
                .max_by(|&a, &b| null[a].abs().total_cmp(&null[b].abs()))
                .unwrap_or(0);
            dropped.push(Dropped::RankDeficient {
                param: kept[k],
                sigma_ratio: smin / s1,
            });
            kept.remove(k);
            continue;
        }
        let r = correlations(&sigma, &v);
        let (mut best, mut pair) = (0.0f64, None);
        for a in 0..kept.len() {
            for b in a + 1..kept.len() {
                if r[(a, b)].abs() > best {
                    best = r[(a, b)].abs();
                    pair = Some((a, b));
                }
            }
        }
        match pair {
            Some((a, b)) if best > threshold => {
                let (drop, keep) = if sens[kept[a]] < sens[kept[b]] {
                    (a, b)
                } else {
                    (b, a)
                };
                dropped.push(Dropped::Correlated {
                    param: kept[drop],
                    with: kept[keep],
                    correlation: r[(a, b)],
                });
                kept.remove(drop);
            }
            _ => {
                return Ok(CorrelationSubset {
                    subset: kept,
                    dropped,
                    max_correlation: best,
                });
            }
        }
    }
}

/// The correlation matrix of (ŜᵀŜ)⁻¹ = V diag(σ⁻²) Vᵀ.
fn correlations(sigma: &[f64], v: &DMatrix<f64>) -> DMatrix<f64> {
    let n = v.nrows();
    let cov = DMatrix::from_fn(n, n, |i, j| {
        (0..sigma.len())
            .map(|k| v[(i, k)] * v[(j, k)] / (sigma[k] * sigma[k]))
            .sum::<f64>()
    });
    DMatrix::from_fn(n, n, |i, j| {
        cov[(i, j)] / (cov[(i, i)] * cov[(j, j)]).sqrt()
    })
}

fn columns(s: &DMatrix<f64>, idx: &[usize]) -> DMatrix<f64> {
    DMatrix::from_fn(s.nrows(), idx.len(), |i, k| s[(i, idx[k])])
}

fn check(s: &DMatrix<f64>) -> Result<(), IdentError> {
    if s.nrows() == 0 || s.ncols() == 0 {
        return Err(IdentError::BadMatrix("no rows or no columns".into()));
    }
    if s.iter().any(|x| !x.is_finite()) {
        return Err(IdentError::BadMatrix("non-finite entries".into()));
    }
    Ok(())
}

/// How [`subspace`] searched.
///
/// ```
/// use neolung::ident::subsets::Search;
/// assert_ne!(Search::Exhaustive, Search::Greedy);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Search {
    /// Every ρ-subset of the n parameters.
    Exhaustive,
    /// Forward selection, then single swaps until none improves.
    Greedy,
}

/// The result of [`subspace`].
///
/// ```
/// use nalgebra::DMatrix;
/// use neolung::ident::subsets::{Search, subspace};
/// let s = DMatrix::<f64>::identity(3, 3) * 2.0;
/// let h = subspace(&s, 3, 1000).unwrap();
/// assert_eq!((h.search, h.largest_angle_degrees.round()), (Search::Exhaustive, 0.0));
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct SubspaceSubset {
    /// The chosen parameters, in column order.
    pub subset: Vec<usize>,
    /// The largest principal angle between their coordinate subspace and the dominant
    /// ρ-dimensional eigenspace of ŜᵀŜ (degrees).
    pub largest_angle_degrees: f64,
    /// How the subsets were searched.
    pub search: Search,
    /// Subsets evaluated.
    pub evaluated: usize,
}

/// The Hessian subspace method: U = the right singular vectors of Ŝ for its ρ largest singular
/// values (the dominant eigenspace of ŜᵀŜ); choose the ρ coordinates J whose span has the
/// smallest largest principal angle to span(U), i.e. the largest σ_min(U[J, :]). Exhaustive when
/// C(n, ρ) ≤ `max_exhaustive`, greedy otherwise.
///
/// ```
/// use nalgebra::DMatrix;
/// use neolung::ident::subsets::subspace;
/// // The data see column 0 and column 2; column 1 barely.
/// let s = DMatrix::from_row_slice(3, 3, &[3.0, 0.0, 0.0, 0.0, 1e-4, 0.0, 0.0, 0.0, 2.0]);
/// let h = subspace(&s, 2, 1000).unwrap();
/// assert_eq!(h.subset, vec![0, 2]);
/// ```
pub fn subspace(
    s: &DMatrix<f64>,
    rho: usize,
    max_exhaustive: usize,
) -> Result<SubspaceSubset, IdentError> {
    check(s)?;
    let n = s.ncols();
    if rho == 0 || rho > n.min(s.nrows()) {
        return Err(IdentError::BadMatrix(format!(
            "subspace dimension ρ = {rho} for {n} parameters and {} rows",
            s.nrows()
        )));
    }
    let (_, v) = svd(s)?;
    let u = v.columns(0, rho).into_owned();
    let score = |j: &[usize]| -> f64 {
        let m = DMatrix::from_fn(j.len(), rho, |a, b| u[(j[a], b)]);
        let sv = m.singular_values();
        sv.iter().copied().fold(f64::INFINITY, f64::min)
    };
    let (subset, best, search, evaluated) = if binomial(n, rho) <= max_exhaustive {
        let (j, b, e) = exhaustive(n, rho, &score);
        (j, b, Search::Exhaustive, e)
    } else {
        let (j, b, e) = greedy(n, rho, &score);
        (j, b, Search::Greedy, e)
    };
    Ok(SubspaceSubset {
        subset,
        largest_angle_degrees: best.clamp(-1.0, 1.0).acos().to_degrees(),
        search,
        evaluated,
    })
}

/// C(n, k), saturating.
fn binomial(n: usize, k: usize) -> usize {
    (0..k).fold(1usize, |c, i| c.saturating_mul(n - i) / (i + 1))
}

fn exhaustive(n: usize, k: usize, score: &dyn Fn(&[usize]) -> f64) -> (Vec<usize>, f64, usize) {
    let mut j: Vec<usize> = (0..k).collect();
    let (mut best, mut best_j, mut count) = (f64::NEG_INFINITY, j.clone(), 0);
    loop {
        count += 1;
        let sc = score(&j);
        if sc > best {
            best = sc;
            best_j.clone_from(&j);
        }
        // Next combination in lexicographic order.
        let Some(i) = (0..k).rev().find(|&i| j[i] < n - k + i) else {
            return (best_j, best, count);
        };
        j[i] += 1;
        for m in i + 1..k {
            j[m] = j[m - 1] + 1;
        }
    }
}

fn greedy(n: usize, k: usize, score: &dyn Fn(&[usize]) -> f64) -> (Vec<usize>, f64, usize) {
    let mut j: Vec<usize> = Vec::new();
    let mut count = 0;
    // Forward: the coordinate that keeps σ_min of U[J, :] (its k-th singular value) largest.
    let partial = |j: &[usize]| -> f64 { score(j) };
    while j.len() < k {
        let (mut best, mut pick) = (f64::NEG_INFINITY, 0);
        for c in (0..n).filter(|c| !j.contains(c)) {
            let mut t = j.clone();
            t.push(c);
            count += 1;
            let sc = partial(&t);
            if sc > best {
                best = sc;
                pick = c;
            }
        }
        j.push(pick);
    }
    let mut best = score(&j);
    // Swaps: replace one chosen coordinate by one not chosen while that helps.
    'improve: loop {
        for a in 0..k {
            for c in (0..n).filter(|c| !j.contains(c)) {
                let mut t = j.clone();
                t[a] = c;
                count += 1;
                let sc = score(&t);
                if sc > best + 1e-12 {
                    best = sc;
                    j = t;
                    continue 'improve;
                }
            }
        }
        break;
    }
    j.sort_unstable();
    (j, best, count)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn correlation_drops_the_less_sensitive_of_a_correlated_pair() {
        // Columns 0 and 1 almost parallel, column 1 the longer: column 0 goes.
        let s = DMatrix::from_row_slice(
            4,
            3,
            &[
                1.0, 2.0, 0.0, 1.0, 2.02, 0.3, 1.0, 1.98, 1.0, 0.0, 0.0, -0.5,
            ],
        );
        let c = correlation(&s, 0.95, 1e-6).unwrap();
        assert_eq!(c.subset, vec![1, 2]);
        match &c.dropped[..] {
            [
                Dropped::Correlated {
                    param: 0,
                    with: 1,
                    correlation,
                },
            ] => {
                assert!(correlation.abs() > 0.95)
            }
            d => panic!("{d:?}"),
        }
        assert!(c.max_correlation <= 0.95);
    }

    #[test]
    fn correlations_match_an_explicit_inverse() {
        let s = DMatrix::from_row_slice(3, 2, &[1.0, 0.5, 0.0, 1.0, 1.0, 1.0]);
        let (sigma, v) = svd(&s).unwrap();
        let r = correlations(&sigma, &v);
        let cov = (s.transpose() * &s).try_inverse().unwrap();
        let expect = cov[(0, 1)] / (cov[(0, 0)] * cov[(1, 1)]).sqrt();
        assert!(
            (r[(0, 1)] - expect).abs() < 1e-12,
            "{} vs {expect}",
            r[(0, 1)]
        );
    }

    #[test]
    fn greedy_and_exhaustive_agree_on_a_small_case() {
        // A random-looking 8 × 6 matrix with a weak column.
        let s = DMatrix::from_fn(8, 6, |i, j| {
            let x = ((i * 7 + j * 13) % 11) as f64 - 5.0;
            if j == 4 { 1e-3 * x } else { x + 0.3 * j as f64 }
        });
        let ex = subspace(&s, 4, usize::MAX).unwrap();
        let gr = subspace(&s, 4, 0).unwrap();
        assert_eq!((ex.search, gr.search), (Search::Exhaustive, Search::Greedy));
        assert_eq!(ex.evaluated, 15);
        assert!(!ex.subset.contains(&4));
        assert!((gr.largest_angle_degrees - ex.largest_angle_degrees).abs() < 1e-9);
    }

    #[test]
    fn bad_dimensions_and_thresholds_are_refused() {
        let s = DMatrix::<f64>::identity(3, 3);
        assert!(subspace(&s, 4, 10).is_err());
        assert!(correlation(&s, 1.5, 1e-3).is_err());
        assert_eq!(binomial(20, 10), 184_756);
    }
}

/// The largest C(n, ρ) [`all`] searches exhaustively (C(20, 10) = 184,756, all of the seed
/// lung's 20 parameters).
///
/// ```
/// assert!(neolung::ident::subsets::SUBSPACE_EXHAUSTIVE >= 184_756);
/// ```
pub const SUBSPACE_EXHAUSTIVE: usize = 200_000;

/// The three subset methods on one Ŝ, as column indices of it.
///
/// ```
/// use nalgebra::DMatrix;
/// use neolung::ident::{ETA, analyse, subsets};
/// let s = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 1.0, 1.0, 1.0]);
/// let a = analyse(&s, ETA).unwrap();
/// let r = subsets::all(&s, &a, 0.95, subsets::SUBSPACE_EXHAUSTIVE).unwrap();
/// assert_eq!(r.svdqr.len(), 2);
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct Subsets {
    /// The paper's SVD/QR subset.
    pub svdqr: Vec<usize>,
    /// Structured correlation.
    pub correlation: CorrelationSubset,
    /// The Hessian subspace method.
    pub subspace: SubspaceSubset,
}

/// The paper's SVD/QR subset of `analysis` (of `s`), structured correlation (pairs above
/// `threshold` broken), and the Hessian subspace at the numerical rank (searched exhaustively
/// up to `max_exhaustive` subsets, greedily beyond).
///
/// ```
/// use nalgebra::DMatrix;
/// use neolung::ident::{ETA, analyse, subsets};
/// // Columns 0 and 1 nearly equal: the correlation method keeps one of them.
/// let s = DMatrix::from_row_slice(3, 3, &[1.0, 1.0, 0.0, 1.0, 1.001, 0.0, 0.0, 0.0, 1.0]);
/// let r = subsets::all(&s, &analyse(&s, ETA).unwrap(), 0.95, 1000).unwrap();
/// assert_eq!(r.correlation.subset.len(), 2);
/// ```
pub fn all(
    s: &DMatrix<f64>,
    analysis: &super::Analysis,
    threshold: f64,
    max_exhaustive: usize,
) -> Result<Subsets, IdentError> {
    Ok(Subsets {
        svdqr: analysis.subset.clone(),
        correlation: correlation(s, threshold, super::ETA)?,
        subspace: subspace(s, analysis.numerical_rank.max(1), max_exhaustive)?,
    })
}
