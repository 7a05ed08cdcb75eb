//! Means, variances and bootstrap percentile intervals.

use crate::fit::rng;
use rand::RngExt;
use serde::Serialize;

/// An estimate with its 95 % bootstrap percentile interval.
///
/// ```
/// use neolung::gsa::Interval;
/// let i = Interval { estimate: 0.3, low: 0.25, high: 0.36 };
/// assert!(i.low <= i.estimate && i.estimate <= i.high);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Interval {
    /// The estimate from all samples.
    pub estimate: f64,
    /// 2.5 % percentile of the bootstrap replicates.
    pub low: f64,
    /// 97.5 % percentile of the bootstrap replicates.
    pub high: f64,
}

pub(crate) fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// Sample variance (n − 1).
pub(crate) fn variance(v: &[f64]) -> f64 {
    let m = mean(v);
    v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len().max(2) - 1) as f64
}

/// The `p` quantile of sorted values, linearly interpolated.
fn quantile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = p * (sorted.len() - 1) as f64;
    let (i, f) = (h.floor() as usize, h - h.floor());
    let next = sorted
        .get(i + 1)
        .copied()
        .unwrap_or(sorted[sorted.len() - 1]);
    sorted[i] + f * (next - sorted[i])
}

/// `statistic` on all `n` units and its 95 % percentile interval over `replicates` bootstrap
/// resamples of the units (each replicate's draws from its own stream of `seed`, so the result
/// does not depend on threads). `statistic` gets the unit indices of one resample; it returns
/// one value per quantity.
pub(crate) fn bootstrap(
    n: usize,
    replicates: usize,
    seed: u64,
    statistic: impl Fn(&[usize]) -> Vec<f64> + Sync,
) -> Vec<Interval> {
    use rayon::prelude::*;
    let all: Vec<usize> = (0..n).collect();
    let estimate = statistic(&all);
    let reps: Vec<Vec<f64>> = (0..replicates)
        .into_par_iter()
        .map(|b| {
            let mut g = rng(seed, b as u64);
            let idx: Vec<usize> = (0..n).map(|_| g.random_range(0..n.max(1))).collect();
            statistic(&idx)
        })
        .collect();
    (estimate.iter().enumerate())
        .map(|(k, &e)| {
            let mut v: Vec<f64> = reps
                .iter()
                .map(|r| r[k])
                .filter(|x| x.is_finite())
                .collect();
            v.sort_by(f64::total_cmp);
            Interval {
                estimate: e,
                low: quantile(&v, 0.025),
                high: quantile(&v, 0.975),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bootstrap_interval_of_a_mean_matches_its_standard_error() {
        // Units 0..400 with values i mod 20: mean 9.5, SD 5.77, SE 0.289; a 95 % interval is
        // about ±0.57 wide on each side.
        let x: Vec<f64> = (0..400).map(|i| (i % 20) as f64).collect();
        let r = bootstrap(400, 2000, 3, |idx| {
            vec![idx.iter().map(|&i| x[i]).sum::<f64>() / idx.len() as f64]
        });
        assert_eq!(r[0].estimate, 9.5);
        let half = (r[0].high - r[0].low) / 2.0;
        assert!((half - 1.96 * 5.77 / 20.0).abs() < 0.06, "{half}");
        assert_eq!(
            r,
            bootstrap(400, 2000, 3, |idx| vec![
                idx.iter().map(|&i| x[i]).sum::<f64>() / idx.len() as f64
            ])
        );
    }

    #[test]
    fn quantiles_interpolate() {
        assert_eq!(quantile(&[0.0, 1.0, 2.0], 0.25), 0.5);
        assert_eq!(variance(&[1.0, 3.0]), 2.0);
    }
}
