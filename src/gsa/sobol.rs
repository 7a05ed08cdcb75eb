//! Sobol' indices by the Saltelli (2010) scheme: first-order indices by Saltelli's estimator
//! and total indices by Jansen's, from N(d + 2) runs on a scrambled Sobol' sequence, with 95 %
//! bootstrap percentile intervals over the N rows and the estimates' convergence over N.
//!
//! Rows: A_j and B_j are the two halves of point j of a 2d-dimensional sequence, A_B⁽ⁱ⁾_j is A_j
//! with coordinate i from B_j. A row where any of its d + 2 runs failed is left out of every
//! estimate (so all indices use the same rows); the failures and the rows left out are counted.
//!
//! ```
//! use neolung::gsa::{Space, doc::Linear, sobol};
//! let space = Space::uniform(&["a", "b"], &[0.0, 0.0], &[1.0, 1.0]).unwrap();
//! let r = sobol::analyse(&Linear { c: vec![1.0, 2.0] }, &space, &sobol::Options::default(), &|_| {}).unwrap();
//! // S_i = c_i² / Σ c²: 0.2 and 0.8.
//! assert!((r.quantities[0].first[1].estimate - 0.8).abs() < 0.02);
//! ```

use super::sequence::scrambled_sobol;
use super::stats::{Interval, bootstrap, mean, variance};
use super::{Failures, GsaError, PointFailure, Quantities, Space};
use serde::Serialize;

/// The settings: N, the bootstrap replicates and the seed (shared with the other
/// sampling-based method).
pub use super::Sampling as Options;

/// The indices of one quantity.
///
/// ```
/// use neolung::gsa::{Space, doc::Linear, sobol};
/// let space = Space::uniform(&["a"], &[0.0], &[1.0]).unwrap();
/// let r = sobol::analyse(&Linear { c: vec![3.0] }, &space, &sobol::Options::default(), &|_| {}).unwrap();
/// let q = &r.quantities[0];
/// assert!((q.variance - 9.0 / 12.0).abs() < 0.01);
/// assert!((q.total[0].estimate - 1.0).abs() < 0.02); // one input: S_T = 1
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct Indices {
    /// The quantity.
    pub name: String,
    /// Var f over the A and B runs of the rows used.
    pub variance: f64,
    /// First-order indices S_i, per input.
    pub first: Vec<Interval>,
    /// Total indices S_T,i, per input.
    pub total: Vec<Interval>,
    /// The estimates on the first N/2^k rows, k = …, 1, 0 (N ≥ 16 each).
    pub convergence: Vec<Convergence>,
}

/// The estimates on the first `rows` rows of the sequence.
///
/// ```
/// use neolung::gsa::sobol::Convergence;
/// let c = Convergence { rows: 64, first: vec![0.3], total: vec![0.5] };
/// assert_eq!(c.rows, 64);
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct Convergence {
    /// Rows of the sequence taken (before failed rows are left out).
    pub rows: usize,
    /// S_i.
    pub first: Vec<f64>,
    /// S_T,i.
    pub total: Vec<f64>,
}

/// The result of [`analyse`].
///
/// ```
/// use neolung::gsa::{Space, doc::Ishigami, sobol};
/// let pi = std::f64::consts::PI;
/// let space = Space::uniform(&["x1", "x2", "x3"], &[-pi; 3], &[pi; 3]).unwrap();
/// let mut opts = sobol::Options::default();
/// opts.samples = 256;
/// opts.bootstrap = 50;
/// let r = sobol::analyse(&Ishigami::default(), &space, &opts, &|_| {}).unwrap();
/// assert_eq!((r.runs, r.rows_used, r.failures.points), (256 * 5, 256, 0));
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct SobolResult {
    /// Input names.
    pub inputs: Vec<String>,
    /// The settings.
    pub options: Options,
    /// Model runs, N(d + 2).
    pub runs: usize,
    /// Rows all of whose runs succeeded (those the estimates use).
    pub rows_used: usize,
    /// Failed runs.
    pub failures: Failures,
    /// Per quantity.
    pub quantities: Vec<Indices>,
}

/// The N(d + 2) points of the design in the box, row by row: A_j, B_j, A_B⁽¹⁾_j … A_B⁽ᵈ⁾_j.
///
/// ```
/// use neolung::gsa::{Space, sobol};
/// let space = Space::uniform(&["a", "b"], &[0.0, 0.0], &[1.0, 1.0]).unwrap();
/// let p = sobol::design(&space, &{ let mut o = sobol::Options::default(); o.samples = 16; o }).unwrap();
/// assert_eq!(p.len(), 16 * 4);
/// assert_eq!((p[2][0], p[2][1]), (p[1][0], p[0][1])); // A_B⁽¹⁾: a from B, b from A
/// ```
pub fn design(space: &Space, opts: &Options) -> Result<Vec<Vec<f64>>, GsaError> {
    let (n, d) = (opts.samples, space.dim());
    if n < 16 || !n.is_power_of_two() {
        return Err(GsaError::Invalid(format!(
            "Sobol' samples N = {n}: a power of two, at least 16 (the sequence's nets)"
        )));
    }
    let base = scrambled_sobol(n, 2 * d, opts.seed).map_err(GsaError::Invalid)?;
    let mut out = Vec::with_capacity(n * (d + 2));
    for u in base {
        let (a, b) = u.split_at(d);
        out.push(space.point(a));
        out.push(space.point(b));
        for i in 0..d {
            let mut ab = a.to_vec();
            ab[i] = b[i];
            out.push(space.point(&ab));
        }
    }
    Ok(out)
}

/// Runs the design on `f` in parallel and estimates the indices; `tick` gets the runs done.
///
/// ```
/// use neolung::gsa::{Space, doc::Linear, sobol};
/// let space = Space::uniform(&["a", "b"], &[0.0, 0.0], &[1.0, 2.0]).unwrap();
/// let r = sobol::analyse(&Linear { c: vec![1.0, 1.0] }, &space, &Default::default(), &|_| {}).unwrap();
/// // Widths 1 and 2: S = (1, 4)/5.
/// assert!((r.quantities[0].total[0].estimate - 0.2).abs() < 0.01);
/// ```
pub fn analyse<Q: Quantities + ?Sized>(
    f: &Q,
    space: &Space,
    opts: &Options,
    tick: &(dyn Fn(usize) + Sync),
) -> Result<SobolResult, GsaError> {
    let plan = super::Plan {
        sobol: Some(opts.clone()),
        ..super::Plan::default()
    };
    (super::run(f, space, &plan, tick)?.sobol)
        .ok_or_else(|| GsaError::Invalid("Sobol was planned but not run".into()))
}

/// The indices from the runs of [`design`]'s points, in its order (however they were computed:
/// at once, or in shards and merged).
///
/// ```
/// use neolung::gsa::{Quantities, Space, doc::Linear, sobol};
/// let space = Space::uniform(&["a"], &[0.0], &[1.0]).unwrap();
/// let mut opts = sobol::Options::default();
/// opts.samples = 16;
/// opts.bootstrap = 10;
/// let f = Linear { c: vec![1.0] };
/// let runs: Vec<_> = sobol::design(&space, &opts).unwrap().iter().map(|x| f.values(x)).collect();
/// let r = sobol::from_runs(&space, &opts, &f.names(), &runs).unwrap();
/// assert_eq!(r.rows_used, 16);
/// ```
pub fn from_runs(
    space: &Space,
    opts: &Options,
    names: &[String],
    runs: &[Result<Vec<f64>, PointFailure>],
) -> Result<SobolResult, GsaError> {
    let (n, d) = (opts.samples, space.dim());
    if runs.len() != n * (d + 2) {
        return Err(GsaError::Invalid(format!(
            "{} runs for N(d + 2) = {}",
            runs.len(),
            n * (d + 2)
        )));
    }
    let rows: Vec<Option<Vec<&Vec<f64>>>> = runs
        .chunks(d + 2)
        .map(|c| c.iter().map(|r| r.as_ref().ok()).collect())
        .collect();
    let used: Vec<usize> = (0..n).filter(|&j| rows[j].is_some()).collect();
    let quantities = (names.iter().enumerate())
        .map(|(q, name)| {
            // y[j] = (f(A_j), f(B_j), f(A_B⁽ⁱ⁾_j)…) of quantity q, for the rows used.
            let y: Vec<Vec<f64>> = (used.iter())
                .filter_map(|&j| rows[j].as_ref())
                .map(|r| r.iter().map(|v| v[q]).collect())
                .collect();
            indices(name, &y, &used, d, opts)
        })
        .collect();
    Ok(SobolResult {
        inputs: space.names.clone(),
        options: opts.clone(),
        runs: runs.len(),
        rows_used: used.len(),
        failures: Failures::count(runs),
        quantities,
    })
}

fn indices(name: &str, y: &[Vec<f64>], used: &[usize], d: usize, opts: &Options) -> Indices {
    let all = bootstrap(y.len(), opts.bootstrap, opts.seed ^ 0x5eed, |idx| {
        let (s, t) = estimate(y, idx, d);
        s.into_iter().chain(t).collect()
    });
    let (first, total) = all.split_at(d.min(all.len()));
    let mut convergence = Vec::new();
    let mut rows = opts.samples;
    while rows >= 16 {
        let idx: Vec<usize> = (0..used.len()).filter(|&k| used[k] < rows).collect();
        let (s, t) = estimate(y, &idx, d);
        convergence.push(Convergence {
            rows,
            first: s,
            total: t,
        });
        rows /= 2;
    }
    convergence.reverse();
    let ab: Vec<f64> = y.iter().flat_map(|r| [r[0], r[1]]).collect();
    Indices {
        name: name.to_string(),
        variance: variance(&ab),
        first: first.to_vec(),
        total: total.to_vec(),
        convergence,
    }
}

/// Saltelli's S_i and Jansen's S_T,i on the rows `idx` of `y`.
fn estimate(y: &[Vec<f64>], idx: &[usize], d: usize) -> (Vec<f64>, Vec<f64>) {
    let ab: Vec<f64> = idx.iter().flat_map(|&j| [y[j][0], y[j][1]]).collect();
    let v = variance(&ab);
    let first = (0..d)
        .map(|i| {
            let t: Vec<f64> = (idx.iter())
                .map(|&j| y[j][1] * (y[j][2 + i] - y[j][0]))
                .collect();
            mean(&t) / v
        })
        .collect();
    let total = (0..d)
        .map(|i| {
            let t: Vec<f64> = idx
                .iter()
                .map(|&j| (y[j][0] - y[j][2 + i]).powi(2))
                .collect();
            0.5 * mean(&t) / v
        })
        .collect();
    (first, total)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::needless_range_loop)]
    use super::*;
    use crate::gsa::doc::{Ishigami, Linear};

    fn ishigami_space() -> Space {
        let pi = std::f64::consts::PI;
        Space::uniform(&["x1", "x2", "x3"], &[-pi; 3], &[pi; 3]).unwrap()
    }

    #[test]
    fn ishigami_indices_match_the_closed_form() {
        let f = Ishigami::default();
        let (v, s, st) = f.indices();
        let opts = Options {
            samples: 8192,
            bootstrap: 200,
            seed: 1,
        };
        let r = analyse(&f, &ishigami_space(), &opts, &|_| {}).unwrap();
        let q = &r.quantities[0];
        assert!((q.variance - v).abs() < 0.02 * v, "{}", q.variance);
        for i in 0..3 {
            assert!(
                (q.first[i].estimate - s[i]).abs() < 0.02,
                "S{i} {:?}",
                q.first[i]
            );
            assert!(
                (q.total[i].estimate - st[i]).abs() < 0.02,
                "ST{i} {:?}",
                q.total[i]
            );
            // The 95 % intervals cover the truth (they are ±0.01–0.03 wide at this N).
            assert!(q.first[i].low - 0.005 <= s[i] && s[i] <= q.first[i].high + 0.005);
            assert!(q.total[i].low - 0.005 <= st[i] && st[i] <= q.total[i].high + 0.005);
        }
        let last = q.convergence.last().unwrap();
        assert_eq!(last.rows, 8192);
        assert_eq!(last.total[0], q.total[0].estimate);
    }

    #[test]
    fn linear_indices_are_exact_shares_of_the_variance() {
        let c = vec![1.0, -2.0, 0.5, 0.0];
        let space = Space::uniform(
            &["a", "b", "c", "d"],
            &[0.0, 1.0, -1.0, 0.0],
            &[1.0, 2.0, 3.0, 5.0],
        )
        .unwrap();
        let w = space.widths();
        let parts: Vec<f64> = (0..4).map(|i| c[i] * c[i] * w[i] * w[i] / 12.0).collect();
        let v: f64 = parts.iter().sum();
        let r = analyse(
            &Linear { c: c.clone() },
            &space,
            &Options {
                bootstrap: 50,
                ..Options::default()
            },
            &|_| {},
        )
        .unwrap();
        let q = &r.quantities[0];
        for i in 0..4 {
            assert!(
                (q.first[i].estimate - parts[i] / v).abs() < 0.01,
                "{i}: {:?}",
                q.first[i]
            );
            assert!(
                (q.total[i].estimate - parts[i] / v).abs() < 0.01,
                "{i}: {:?}",
                q.total[i]
            );
        }
        assert_eq!(q.total[3].estimate, 0.0); // an input that does nothing: exactly 0
    }

    #[test]
    fn failed_rows_are_left_out_and_counted() {
        struct Fails;
        impl Quantities for Fails {
            fn names(&self) -> Vec<String> {
                vec!["f".into()]
            }
            fn values(&self, x: &[f64]) -> Result<Vec<f64>, PointFailure> {
                if x[0] > 0.9 {
                    Err(PointFailure::new("x0 > 0.9"))
                } else {
                    Ok(vec![x[0] + x[1]])
                }
            }
            fn gradients(&self, _: &[f64]) -> Result<(Vec<f64>, Vec<Vec<f64>>), PointFailure> {
                Err(PointFailure::new("none"))
            }
        }
        let space = Space::uniform(&["a", "b"], &[0.0, 0.0], &[1.0, 1.0]).unwrap();
        let opts = Options {
            samples: 64,
            bootstrap: 10,
            seed: 3,
        };
        let r = analyse(&Fails, &space, &opts, &|_| {}).unwrap();
        assert!(r.failures.points > 0 && r.rows_used < 64);
        assert_eq!(r.failures.reasons[0].pattern, "x0 > #");
        assert!(r.quantities[0].first.iter().all(|i| i.estimate.is_finite()));
    }

    #[test]
    fn same_result_at_any_thread_count() {
        let run = |t| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .unwrap();
            let opts = Options {
                samples: 64,
                bootstrap: 100,
                seed: 9,
            };
            pool.install(|| {
                analyse(&Ishigami::default(), &ishigami_space(), &opts, &|_| {}).unwrap()
            })
        };
        let (a, b) = (run(1), run(2));
        assert_eq!(
            serde_json::to_string(&a).unwrap(),
            serde_json::to_string(&b).unwrap()
        );
    }

    #[test]
    fn a_sample_size_that_is_not_a_power_of_two_is_refused() {
        let opts = Options {
            samples: 100,
            ..Options::default()
        };
        assert!(matches!(
            design(&ishigami_space(), &opts),
            Err(GsaError::Invalid(_))
        ));
    }
}
