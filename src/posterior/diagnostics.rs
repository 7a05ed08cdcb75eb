//! Convergence diagnostics of MCMC chains, computed as ArviZ and Stan compute them (Vehtari,
//! Gelman, Simpson, Carpenter and Bürkner 2021): rank-normalised split R̂ (the larger of the
//! bulk's and the folded tail's), bulk and tail effective sample sizes from Geyer's initial
//! monotone sequence, and the Monte-Carlo standard error of the mean.
//!
//! Each function takes the chains of one parameter, all of one length; a chain of fewer than
//! four draws, or chains of different lengths, give NaN (no number can be said).
//!
//! ```
//! use neolung::posterior::diagnostics::{ess_bulk, rhat};
//! use rand_distr::{Distribution, StandardNormal};
//! let mut rng = neolung::fit::rng(1, 0);
//! let chains: Vec<Vec<f64>> = (0..4)
//!     .map(|_| (0..500).map(|_| StandardNormal.sample(&mut rng)).collect())
//!     .collect();
//! assert!(rhat(&chains) < 1.01);
//! assert!(ess_bulk(&chains) > 1500.0); // 2000 independent draws
//! ```
// Indices below stay within the lengths they loop over (split_chains checks them).
#![allow(clippy::indexing_slicing)]

/// Rank-normalised split R̂: the larger of the bulk R̂ (of the rank-normalised split chains)
/// and the tail R̂ (of the same of the draws folded about their median). Above 1.01: the
/// chains have not mixed.
///
/// ```
/// use neolung::posterior::diagnostics::rhat;
/// // Two chains apart: far from 1.
/// let chains = vec![vec![0.0, 0.1, 0.2, 0.3, 0.4], vec![5.0, 5.1, 5.2, 5.3, 5.4]];
/// assert!(rhat(&chains) > 1.5);
/// ```
pub fn rhat(chains: &[Vec<f64>]) -> f64 {
    let Some(split) = split_chains(chains) else {
        return f64::NAN;
    };
    let bulk = basic_rhat(&z_scale(&split));
    let med = median(chains.iter().flatten().copied().collect());
    let folded: Vec<Vec<f64>> = (chains.iter())
        .map(|c| c.iter().map(|x| (x - med).abs()).collect())
        .collect();
    let tail = split_chains(&folded).map_or(f64::NAN, |s| basic_rhat(&z_scale(&s)));
    bulk.max(tail)
}

/// The bulk effective sample size: the ESS of the rank-normalised split chains.
///
/// ```
/// use neolung::posterior::diagnostics::ess_bulk;
/// assert!(ess_bulk(&[vec![1.0, 2.0, 3.0]]).is_nan()); // too short
/// ```
pub fn ess_bulk(chains: &[Vec<f64>]) -> f64 {
    split_chains(chains).map_or(f64::NAN, |s| ess(&z_scale(&s)))
}

/// The tail effective sample size: the smaller of the ESS of the indicators of the draws
/// below the 5 % and the 95 % quantiles (split chains).
///
/// ```
/// use neolung::posterior::diagnostics::ess_tail;
/// let c: Vec<f64> = (0..400).map(|i| ((i * 7919) % 400) as f64).collect();
/// assert!(ess_tail(&[c.clone(), c]) > 100.0);
/// ```
pub fn ess_tail(chains: &[Vec<f64>]) -> f64 {
    let all: Vec<f64> = chains.iter().flatten().copied().collect();
    let mut sorted = all.clone();
    sorted.sort_by(f64::total_cmp);
    let below = |q: f64| -> f64 {
        let cut = quantile(&sorted, q);
        let ind: Vec<Vec<f64>> = (chains.iter())
            .map(|c| c.iter().map(|&x| f64::from(u8::from(x <= cut))).collect())
            .collect();
        split_chains(&ind).map_or(f64::NAN, |s| ess(&s))
    };
    below(0.05).min(below(0.95))
}

/// The Monte-Carlo standard error of the mean: SD / √ESS, with the ESS of the split chains
/// (not rank-normalised).
///
/// ```
/// use neolung::posterior::diagnostics::mcse_mean;
/// let c: Vec<f64> = (0..200).map(|i| ((i * 37) % 200) as f64 / 200.0).collect();
/// let m = mcse_mean(&[c.clone(), c]);
/// assert!(m > 0.0 && m < 0.05);
/// ```
pub fn mcse_mean(chains: &[Vec<f64>]) -> f64 {
    let all: Vec<f64> = chains.iter().flatten().copied().collect();
    let n = all.len() as f64;
    let mean = all.iter().sum::<f64>() / n;
    let sd = (all.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    sd / split_chains(chains).map_or(f64::NAN, |s| ess(&s)).sqrt()
}

/// Each chain cut in two halves (the middle draw of an odd length left out, as ArviZ does);
/// `None` for chains of different lengths or of fewer than 4 draws.
fn split_chains(chains: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let n = chains.first()?.len();
    if n < 4 || chains.iter().any(|c| c.len() != n) {
        return None;
    }
    let half = n / 2;
    let halves = (chains.iter())
        .flat_map(|c| [c.get(..half), c.get(n - half..)])
        .map(|h| h.map(<[f64]>::to_vec))
        .collect::<Option<Vec<_>>>()?;
    Some(halves)
}

/// R̂ of chains as they are: `√((B/W + n − 1)/n)`, B the between-chain variance (n × the
/// variance of the chain means), W the mean within-chain variance (both with n − 1 and m − 1).
fn basic_rhat(chains: &[Vec<f64>]) -> f64 {
    let n = chains.first().map_or(0, Vec::len) as f64;
    let means: Vec<f64> = chains.iter().map(|c| c.iter().sum::<f64>() / n).collect();
    let within = (chains.iter().zip(&means))
        .map(|(c, m)| c.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0))
        .sum::<f64>()
        / chains.len() as f64;
    let between = n * variance(&means);
    ((between / within + n - 1.0) / n).sqrt()
}

/// The draws replaced by the normal quantiles of their pooled ranks (average ranks for ties):
/// `Φ⁻¹((r − 3/8)/(S + 1/4))` over S draws.
fn z_scale(chains: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let mut order: Vec<(f64, usize)> = (chains.iter().flatten().copied())
        .enumerate()
        .map(|(i, x)| (x, i))
        .collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0));
    let s = order.len();
    let mut rank = vec![0.0; s];
    let mut i = 0;
    while i < s {
        let mut j = i;
        while order.get(j + 1).is_some_and(|o| o.0 == order[i].0) {
            j += 1;
        }
        // Positions i … j (0-based) tie: each gets the mean of the 1-based ranks i+1 … j+1.
        let r = 0.5 * (i + j) as f64 + 1.0;
        for o in &order[i..=j] {
            rank[o.1] = r;
        }
        i = j + 1;
    }
    let z: Vec<f64> = (rank.iter())
        .map(|r| normal_quantile((r - 0.375) / (s as f64 + 0.25)))
        .collect();
    let n = chains.first().map_or(0, Vec::len);
    z.chunks(n.max(1)).map(<[f64]>::to_vec).collect()
}

/// The ESS of chains as they are, from Geyer's initial monotone sequence of the combined
/// autocorrelations (ArviZ's `_ess`).
fn ess(chains: &[Vec<f64>]) -> f64 {
    let m = chains.len() as f64;
    let n = chains.first().map_or(0, Vec::len);
    let nf = n as f64;
    let means: Vec<f64> = chains.iter().map(|c| c.iter().sum::<f64>() / nf).collect();
    // The mean over chains of each chain's biased autocovariance at lag t.
    let acov = |t: usize| -> f64 {
        (chains.iter().zip(&means))
            .map(|(c, mu)| {
                (c.iter().zip(c.iter().skip(t)))
                    .map(|(a, b)| (a - mu) * (b - mu))
                    .sum::<f64>()
                    / nf
            })
            .sum::<f64>()
            / m
    };
    let mean_var = acov(0) * nf / (nf - 1.0);
    let mut var_plus = mean_var * (nf - 1.0) / nf;
    if chains.len() > 1 {
        var_plus += variance(&means);
    }
    if var_plus.is_nan() || var_plus <= 0.0 {
        return f64::NAN;
    }
    let rho = |t: usize| 1.0 - (mean_var - acov(t)) / var_plus;
    let mut rho_hat = vec![0.0; n];
    let (mut even, mut odd) = (1.0, rho(1));
    rho_hat[0] = even;
    rho_hat[1] = odd;
    // Geyer's initial positive sequence.
    let mut t = 1;
    while t + 3 < n && even + odd > 0.0 {
        even = rho(t + 1);
        odd = rho(t + 2);
        if even + odd >= 0.0 {
            rho_hat[t + 1] = even;
            rho_hat[t + 2] = odd;
        }
        t += 2;
    }
    // ArviZ's max_t = t − 2, which is −1 when the sequence stops at once: `kept` = max_t + 1
    // is how many leading terms the truncated sum holds.
    let kept = t - 1;
    if even > 0.0 {
        rho_hat[kept] = even;
    }
    // Geyer's initial monotone sequence.
    let mut t = 1;
    while t + 3 <= kept {
        if rho_hat[t + 1] + rho_hat[t + 2] > rho_hat[t - 1] + rho_hat[t] {
            rho_hat[t + 1] = 0.5 * (rho_hat[t - 1] + rho_hat[t]);
            rho_hat[t + 2] = rho_hat[t + 1];
        }
        t += 2;
    }
    let total = m * nf;
    let tau = -1.0 + 2.0 * rho_hat[..kept].iter().sum::<f64>() + rho_hat[kept];
    total / tau.max(1.0 / total.log10())
}

/// Sample variance (n − 1).
fn variance(v: &[f64]) -> f64 {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    quantile(&v, 0.5)
}

/// The `p` quantile of sorted values, linearly interpolated (numpy's default).
fn quantile(sorted: &[f64], p: f64) -> f64 {
    let Some(&last) = sorted.last() else {
        return f64::NAN;
    };
    let h = p * (sorted.len() - 1) as f64;
    let i = h.floor() as usize;
    let lo = sorted.get(i).copied().unwrap_or(last);
    let hi = sorted.get(i + 1).copied().unwrap_or(last);
    lo + (h - h.floor()) * (hi - lo)
}

/// The standard normal's quantile Φ⁻¹(p) (0 < p < 1; NaN outside): Acklam's rational
/// approximation refined by one Halley step on `erfc`, to about 1e-15.
///
/// ```
/// use neolung::posterior::diagnostics::normal_quantile;
/// assert!((normal_quantile(0.975) - 1.959963984540054).abs() < 1e-14);
/// assert!(normal_quantile(0.5).abs() < 1e-15);
/// assert!(normal_quantile(1.0).is_nan());
/// ```
pub fn normal_quantile(p: f64) -> f64 {
    if !(p > 0.0 && p < 1.0) {
        return f64::NAN;
    }
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.38357751867269e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let poly = |c: &[f64], x: f64| c.iter().fold(0.0, |acc, k| acc * x + k);
    let tail = |q: f64| {
        let u = (-2.0 * q.ln()).sqrt();
        poly(&C, u) / (poly(&D, u) * u + 1.0)
    };
    let x = if p < 0.02425 {
        tail(p)
    } else if p > 1.0 - 0.02425 {
        -tail(1.0 - p)
    } else {
        let q = p - 0.5;
        let r = q * q;
        poly(&A, r) * q / (poly(&B, r) * r + 1.0)
    };
    // One Halley step on Φ(x) − p, Φ(x) = erfc(−x/√2)/2.
    let e = 0.5 * libm::erfc(-x / std::f64::consts::SQRT_2) - p;
    let u = e * (2.0 * std::f64::consts::PI).sqrt() * (0.5 * x * x).exp();
    x - u / (1.0 + 0.5 * x * u)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_distr::{Distribution, StandardNormal};

    fn normal_chains(seed: u64, m: usize, n: usize) -> Vec<Vec<f64>> {
        let mut rng = crate::fit::rng(seed, 0);
        (0..m)
            .map(|_| (0..n).map(|_| StandardNormal.sample(&mut rng)).collect())
            .collect()
    }

    /// R̂ of a hand-worked case: chains [1, 2, 3, 4] and [2, 3, 4, 5] split into [1, 2], [3, 4],
    /// [2, 3], [4, 5]: W = 0.5, B = 2 × 5/3, R̂ = √((B/W + 1)/2) = √(23/6).
    #[test]
    fn basic_rhat_is_the_hand_worked_value() {
        let split = split_chains(&[vec![1.0, 2.0, 3.0, 4.0], vec![2.0, 3.0, 4.0, 5.0]]).unwrap();
        assert_eq!(split[1], [3.0, 4.0]);
        assert!((basic_rhat(&split) - (23.0f64 / 6.0).sqrt()).abs() < 1e-14);
    }

    /// Independent draws: R̂ near 1 and ESS near the draws' count; an AR(1) chain of
    /// coefficient ρ: ESS near its asymptotic N (1 − ρ)/(1 + ρ).
    #[test]
    fn ess_matches_independent_and_autoregressive_draws() {
        let iid = normal_chains(3, 4, 1000);
        assert!(rhat(&iid) < 1.01, "{}", rhat(&iid));
        let bulk = ess_bulk(&iid);
        assert!((bulk - 4000.0).abs() < 500.0, "iid bulk ESS {bulk}");
        let tail = ess_tail(&iid);
        assert!((tail - 4000.0).abs() < 800.0, "iid tail ESS {tail}");
        let rho = 0.8;
        let ar: Vec<Vec<f64>> = (normal_chains(4, 4, 5000).into_iter())
            .map(|e| {
                let mut x = 0.0;
                e.iter()
                    .map(|z| {
                        x = rho * x + (1.0f64 - rho * rho).sqrt() * z;
                        x
                    })
                    .collect()
            })
            .collect();
        let expected = 20_000.0 * (1.0 - rho) / (1.0 + rho);
        let got = ess_bulk(&ar);
        assert!(
            (got / expected - 1.0).abs() < 0.2,
            "AR(1) ESS {got} vs {expected}"
        );
        // The MCSE of the mean: the SD (1) over √ESS.
        let mcse = mcse_mean(&ar);
        assert!((mcse * expected.sqrt() - 1.0).abs() < 0.15, "MCSE {mcse}");
    }

    /// A chain shifted by one SD fails the bulk R̂; a chain of three times the scale (same
    /// centre) fails the tail R̂ that the bulk misses.
    #[test]
    fn rhat_sees_shifts_and_scales() {
        let mut shifted = normal_chains(5, 4, 1000);
        shifted[0].iter_mut().for_each(|x| *x += 1.0);
        assert!(rhat(&shifted) > 1.05, "{}", rhat(&shifted));
        let mut wide = normal_chains(6, 4, 1000);
        wide[0].iter_mut().for_each(|x| *x *= 3.0);
        let split = split_chains(&wide).unwrap();
        assert!(basic_rhat(&z_scale(&split)) < 1.02);
        assert!(rhat(&wide) > 1.05, "{}", rhat(&wide));
    }

    /// Ties share the mean of their ranks.
    #[test]
    fn tied_draws_share_their_rank() {
        let z = z_scale(&[vec![1.0, 2.0, 2.0, 3.0]]);
        assert_eq!(z[0][1], z[0][2]);
        let expected = normal_quantile((2.5 - 0.375) / 4.25);
        assert!((z[0][1] - expected).abs() < 1e-15);
    }

    /// Φ⁻¹ against Φ over its whole range, and against tabulated values.
    #[test]
    fn normal_quantile_inverts_the_cdf() {
        for p in [1e-300, 1e-10, 0.001, 0.02, 0.3, 0.5, 0.77, 0.98, 0.999999] {
            let x = normal_quantile(p);
            let back = 0.5 * libm::erfc(-x / std::f64::consts::SQRT_2);
            assert!(
                (back - p).abs() < 1e-13 * p.max(1e-3),
                "{p}: {x} gives {back}"
            );
        }
        assert!((normal_quantile(1e-10) + 6.361340902404056).abs() < 1e-12);
        assert!((normal_quantile(0.8413447460685429) - 1.0).abs() < 1e-13);
    }
}
