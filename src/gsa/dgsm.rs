//! Derivative-based global sensitivity measures (Sobol' & Kucherenko 2009):
//! ν_i = E[(∂f/∂x_i)²] from exact gradients at N points of a scrambled Sobol' sequence, and the
//! bound S_T,i ≤ ν_i (b_i − a_i)²/(π² Var f) for uniform inputs, with bootstrap intervals.
//!
//! A point whose evaluation failed is left out of ν and of Var f alike (both are means over the
//! points that succeeded), and counted.
//!
//! ```
//! use neolung::gsa::{Space, dgsm, doc::Linear};
//! let space = Space::uniform(&["a", "b"], &[0.0, 0.0], &[1.0, 1.0]).unwrap();
//! let r = dgsm::analyse(&Linear { c: vec![1.0, 2.0] }, &space, &dgsm::Options::default(), &|_| {}).unwrap();
//! assert_eq!(r.quantities[0].nu[1].estimate, 4.0); // ν_i = c_i² exactly
//! ```

use super::sequence::scrambled_sobol;
use super::stats::{Interval, bootstrap, mean, variance};
use super::{Failures, GsaError, PointFailure, Quantities, Space};
use serde::Serialize;

/// The settings: N, the bootstrap replicates and the seed (shared with the other
/// sampling-based method).
pub use super::Sampling as Options;

/// The measures of one quantity, per input.
///
/// ```
/// use neolung::gsa::{Space, dgsm, doc::Linear};
/// let space = Space::uniform(&["a"], &[0.0], &[2.0]).unwrap();
/// let r = dgsm::analyse(&Linear { c: vec![1.0] }, &space, &Default::default(), &|_| {}).unwrap();
/// // One linear input: S_T = 1 and the bound is 12/π² ≈ 1.216 (Var f = 4/12).
/// assert!((r.quantities[0].bound[0].estimate - 12.0 / std::f64::consts::PI.powi(2)).abs() < 1e-2);
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct Measures {
    /// The quantity.
    pub name: String,
    /// Var f over the points.
    pub variance: f64,
    /// ν_i = E[(∂f/∂x_i)²], in the quantity's units squared per input unit squared.
    pub nu: Vec<Interval>,
    /// The upper bound ν_i (b_i − a_i)²/(π² Var f) on S_T,i.
    pub bound: Vec<Interval>,
}

/// The result of [`analyse`].
///
/// ```
/// use neolung::gsa::{Space, dgsm, doc::Linear};
/// let space = Space::uniform(&["a"], &[0.0], &[1.0]).unwrap();
/// let r = dgsm::analyse(&Linear { c: vec![1.0] }, &space, &Default::default(), &|_| {}).unwrap();
/// assert_eq!((r.points_used, r.failures.points), (1024, 0));
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct DgsmResult {
    /// Input names.
    pub inputs: Vec<String>,
    /// The settings.
    pub options: Options,
    /// Points that succeeded.
    pub points_used: usize,
    /// Failed points.
    pub failures: Failures,
    /// Per quantity.
    pub quantities: Vec<Measures>,
}

/// The N points in the box (a scrambled Sobol' sequence of its own seed stream).
///
/// ```
/// use neolung::gsa::{Space, dgsm};
/// let space = Space::uniform(&["a"], &[0.0], &[1.0]).unwrap();
/// assert_eq!(dgsm::design(&space, &Default::default()).unwrap().len(), 1024);
/// ```
pub fn design(space: &Space, opts: &Options) -> Result<Vec<Vec<f64>>, GsaError> {
    if opts.samples < 2 {
        return Err(GsaError::Invalid(format!(
            "DGSM samples N = {}: at least 2",
            opts.samples
        )));
    }
    let u =
        scrambled_sobol(opts.samples, space.dim(), opts.seed ^ 0xd65).map_err(GsaError::Invalid)?;
    Ok(u.iter().map(|p| space.point(p)).collect())
}

/// One gradient evaluation: values and `[quantity][input]` gradients.
pub type Gradient = (Vec<f64>, Vec<Vec<f64>>);

/// Evaluates the gradients at [`design`]'s points in parallel and computes the measures.
///
/// ```
/// use neolung::gsa::{Space, dgsm, doc::Ishigami};
/// let pi = std::f64::consts::PI;
/// let space = Space::uniform(&["x1", "x2", "x3"], &[-pi; 3], &[pi; 3]).unwrap();
/// let r = dgsm::analyse(&Ishigami::default(), &space, &Default::default(), &|_| {}).unwrap();
/// let (_, _, st) = Ishigami::default().indices();
/// assert!((0..3).all(|i| r.quantities[0].bound[i].estimate >= st[i])); // it is a bound
/// ```
pub fn analyse<Q: Quantities + ?Sized>(
    f: &Q,
    space: &Space,
    opts: &Options,
    tick: &(dyn Fn(usize) + Sync),
) -> Result<DgsmResult, GsaError> {
    let plan = super::Plan {
        dgsm: Some(opts.clone()),
        ..super::Plan::default()
    };
    (super::run(f, space, &plan, tick)?.dgsm)
        .ok_or_else(|| GsaError::Invalid("DGSM was planned but not run".into()))
}

/// The measures from gradient evaluations at [`design`]'s points, in its order.
///
/// ```
/// use neolung::gsa::{Quantities, Space, dgsm, doc::Linear};
/// let space = Space::uniform(&["a"], &[0.0], &[1.0]).unwrap();
/// let mut opts = dgsm::Options::default();
/// opts.samples = 8;
/// opts.bootstrap = 10;
/// let f = Linear { c: vec![3.0] };
/// let runs: Vec<_> = dgsm::design(&space, &opts).unwrap().iter().map(|x| f.gradients(x)).collect();
/// assert_eq!(dgsm::from_runs(&space, &opts, &f.names(), &runs).unwrap().quantities[0].nu[0].estimate, 9.0);
/// ```
pub fn from_runs(
    space: &Space,
    opts: &Options,
    names: &[String],
    runs: &[Result<Gradient, PointFailure>],
) -> Result<DgsmResult, GsaError> {
    let d = space.dim();
    if runs.len() != opts.samples {
        return Err(GsaError::Invalid(format!(
            "{} runs for N = {}",
            runs.len(),
            opts.samples
        )));
    }
    if let Some(bad) = runs
        .iter()
        .flatten()
        .find(|g| g.1.len() != names.len() || g.1.iter().any(|r| r.len() != d))
    {
        return Err(GsaError::Shape {
            got: bad.1.len(),
            names: names.len(),
        });
    }
    let ok: Vec<&Gradient> = runs.iter().flatten().collect();
    let widths = space.widths();
    let pi2 = std::f64::consts::PI.powi(2);
    let quantities = (names.iter().enumerate())
        .map(|(q, name)| {
            let stats = bootstrap(
                ok.len(),
                opts.bootstrap,
                opts.seed ^ 0xd65 ^ q as u64,
                |idx| {
                    let v = variance(&idx.iter().map(|&k| ok[k].0[q]).collect::<Vec<_>>());
                    let nu: Vec<f64> = (0..d)
                        .map(|i| {
                            mean(
                                &idx.iter()
                                    .map(|&k| ok[k].1[q][i].powi(2))
                                    .collect::<Vec<_>>(),
                            )
                        })
                        .collect();
                    let bound = (0..d).map(|i| nu[i] * widths[i].powi(2) / (pi2 * v));
                    nu.iter().copied().chain(bound).collect()
                },
            );
            let (nu, bound) = stats.split_at(d);
            Measures {
                name: name.clone(),
                variance: variance(&ok.iter().map(|g| g.0[q]).collect::<Vec<_>>()),
                nu: nu.to_vec(),
                bound: bound.to_vec(),
            }
        })
        .collect();
    Ok(DgsmResult {
        inputs: space.names.clone(),
        options: opts.clone(),
        points_used: ok.len(),
        failures: Failures::count(runs),
        quantities,
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::needless_range_loop)]
    use super::*;
    use crate::gsa::doc::Ishigami;

    #[test]
    fn ishigami_nu_matches_the_closed_form() {
        // ν₁ = E[cos² x₁ (1 + b x₃⁴)²] = ½ (1 + 2bπ⁴/5 + b²π⁸/9); ν₂ = E[(a sin 2x₂)²] = a²/2;
        // ν₃ = E[16 b² x₃⁶ sin² x₁] = 8 b² π⁶/7.
        let f = Ishigami::default();
        let (a, b, pi) = (f.a, f.b, std::f64::consts::PI);
        let exact = [
            0.5 * (1.0 + 2.0 * b * pi.powi(4) / 5.0 + b * b * pi.powi(8) / 9.0),
            a * a / 2.0,
            8.0 * b * b * pi.powi(6) / 7.0,
        ];
        let space = Space::uniform(&["x1", "x2", "x3"], &[-pi; 3], &[pi; 3]).unwrap();
        let opts = Options {
            samples: 4096,
            bootstrap: 200,
            seed: 8,
        };
        let r = analyse(&f, &space, &opts, &|_| {}).unwrap();
        for i in 0..3 {
            let nu = &r.quantities[0].nu[i];
            assert!(
                (nu.estimate - exact[i]).abs() < 0.02 * exact[i],
                "ν{i} {nu:?} vs {}",
                exact[i]
            );
            assert!(
                nu.low <= exact[i] * 1.01 && exact[i] <= nu.high * 1.01,
                "{nu:?}"
            );
        }
    }
}
