//! The paper's finite-difference sensitivities, kept as a first-class comparison path.
//!
//! Default (the paper's, after the group's NCSU code): forward differences in log-parameters
//! θ = ln|μ| with increment `h = 1e-4 · max(|θ|, 1) · sign(θ)` (sign(0) taken as +1), so a column
//! is directly `μ ∂y/∂μ` and the step is multiplicative. Also: central differences, a plain
//! relative step `μ(1 + h)`, and a user step. The output scales stay those of the nominal solution.
// Indices run over the output samples and parameters of solves this module just made, which
// return one row per requested output time.
#![allow(clippy::indexing_slicing)]

use super::{SensError, Sensitivities, StateSensitivities, wrt_names};
use crate::model::{ModelSolution, ParametricModel, solve};
use crate::ode::{Options, Stats};
use serde::Serialize;
use std::time::Instant;

/// Forward or central differences.
///
/// ```
/// use neolung::sens::fd::{FdOptions, Scheme};
/// let central = FdOptions::central();
/// assert_eq!(FdOptions::default().scheme, Scheme::Forward); // the paper's
/// assert_ne!(central, FdOptions::default());
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Scheme {
    /// One perturbed solve per parameter (the paper's).
    Forward,
    /// Two perturbed solves per parameter.
    Central,
}

/// The coordinates in which the step is taken.
///
/// ```
/// use neolung::sens::fd::{Coordinates, FdOptions};
/// use neolung::sens::fd::Scheme;
/// let o = FdOptions::new(Scheme::Forward, Coordinates::Relative, Some(1e-3));
/// assert_eq!(o.increment("k", 0.07).unwrap(), 1e-3); // k is perturbed to 0.07·(1 + 1e-3)
/// assert_eq!(FdOptions::default().coordinates, Coordinates::Log);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Coordinates {
    /// θ = ln|μ| (the paper's).
    Log,
    /// μ(1 + h).
    Relative,
}

/// Finite-difference settings.
///
/// ```
/// use neolung::sens::fd::{Coordinates, FdOptions, Scheme};
/// let d = FdOptions::default();
/// assert_eq!((d.scheme, d.coordinates, d.step), (Scheme::Forward, Coordinates::Log, None));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[non_exhaustive]
pub struct FdOptions {
    /// Forward or central.
    pub scheme: Scheme,
    /// Step coordinates.
    pub coordinates: Coordinates,
    /// A fixed step in those coordinates instead of the paper's rule.
    pub step: Option<f64>,
}

impl Default for FdOptions {
    fn default() -> Self {
        FdOptions {
            scheme: Scheme::Forward,
            coordinates: Coordinates::Log,
            step: None,
        }
    }
}

impl FdOptions {
    /// The scheme, coordinates and step (`None`: the paper's rule) given.
    ///
    /// ```
    /// use neolung::sens::fd::{Coordinates, FdOptions, Scheme};
    /// let o = FdOptions::new(Scheme::Central, Coordinates::Log, Some(1e-4));
    /// assert_eq!((o.scheme, o.step), (Scheme::Central, Some(1e-4)));
    /// ```
    pub fn new(scheme: Scheme, coordinates: Coordinates, step: Option<f64>) -> Self {
        FdOptions {
            scheme,
            coordinates,
            step,
        }
    }

    /// Central differences in log coordinates with the paper's step rule.
    ///
    /// ```
    /// use neolung::sens::fd::{Coordinates, FdOptions, Scheme};
    /// assert_eq!(FdOptions::central(), FdOptions::new(Scheme::Central, Coordinates::Log, None));
    /// ```
    pub fn central() -> Self {
        Self::new(Scheme::Central, Coordinates::Log, None)
    }

    /// The increment for a parameter of value `mu` (checked: finite, non-zero).
    ///
    /// ```
    /// use neolung::sens::fd::FdOptions;
    /// let paper = FdOptions::default();
    /// // The paper's rule: 1e-4·max(|ln μ|, 1) in ln μ, with the sign of ln μ.
    /// let h = paper.increment("k", 0.07).unwrap();
    /// assert!((h + 1e-4 * 0.07f64.ln().abs()).abs() < 1e-15);
    /// assert!(paper.increment("Pao", 0.0).is_err()); // no relative step at zero
    /// ```
    pub fn increment(&self, name: &str, mu: f64) -> Result<f64, SensError> {
        if let Some(h) = self.step
            && !(h.is_finite() && h > 0.0 && h < 1.0)
        {
            return Err(SensError::BadStep(h));
        }
        if mu == 0.0 || !mu.is_finite() {
            return Err(SensError::ZeroValue(name.to_string(), mu));
        }
        Ok(match (self.step, self.coordinates) {
            (Some(h), _) => h,
            (None, Coordinates::Relative) => 1e-4,
            (None, Coordinates::Log) => {
                let theta = mu.abs().ln();
                let sign = if theta < 0.0 { -1.0 } else { 1.0 };
                1e-4 * theta.abs().max(1.0) * sign
            }
        })
    }

    /// The perturbed value for increment `h` (times `dir` = ±1).
    fn perturb(&self, mu: f64, h: f64, dir: f64) -> f64 {
        match self.coordinates {
            Coordinates::Log => mu.signum() * (mu.abs().ln() + dir * h).exp(),
            Coordinates::Relative => mu * (1.0 + dir * h),
        }
    }
}

fn run<Mo: ParametricModel<N>, const N: usize>(
    model: &Mo,
    p: &[f64],
    times: &[f64],
    opts: &Options,
    stats: &mut Stats,
) -> Result<ModelSolution<N>, SensError> {
    let sol = solve(model, p, times, opts)?;
    *stats += sol.stats;
    Ok(sol)
}

/// Finite-difference relative sensitivities of a model's observables with respect to the
/// parameters at positions `wrt`, at the model's own parameter values.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::ode::Options;
/// use neolung::sens::fd::{self, FdOptions};
/// use neolung::sens::ad;
/// let (times, opts) = ([0.5, 1.0], Options::with_tolerances(1e-12, 1e-12));
/// let exact = ad::sensitivities(&Decay, &[0], &times, &opts).unwrap();
/// let paper = fd::sensitivities(&Decay, &[0], &times, &opts, &FdOptions::default()).unwrap();
/// let (e, f) = (exact.d[0][1][0], paper.d[0][1][0]);
/// assert!((e - f).abs() < 1e-3 * e.abs(), "forward differences are close, not exact");
/// ```
pub fn sensitivities<Mo: ParametricModel<N>, const N: usize>(
    model: &Mo,
    wrt: &[usize],
    times: &[f64],
    opts: &Options,
    fd: &FdOptions,
) -> Result<Sensitivities, SensError> {
    sensitivities_at(model, &model.parameter_values(), wrt, times, opts, fd)
}

/// [`sensitivities`] at another parameter vector `p`.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::ode::Options;
/// use neolung::sens::fd::{self, Coordinates, FdOptions, Scheme};
/// let central = FdOptions::new(Scheme::Central, Coordinates::Log, Some(1e-4));
/// let opts = Options::with_tolerances(1e-12, 1e-12);
/// let s = fd::sensitivities_at(&Decay, &[1.0, 1.0], &[0], &[1.0], &opts, &central).unwrap();
/// assert!((s.d[0][0][0] + (-1.0f64).exp()).abs() < 1e-7); // −k t e^{−k t} at k = t = 1
/// ```
pub fn sensitivities_at<Mo: ParametricModel<N>, const N: usize>(
    model: &Mo,
    p: &[f64],
    wrt: &[usize],
    times: &[f64],
    opts: &Options,
    fd: &FdOptions,
) -> Result<Sensitivities, SensError> {
    let start = Instant::now();
    let names = model.parameter_names();
    let params = wrt_names(wrt, &names)?;
    let mut stats = Stats::default();
    let nominal = run(model, p, times, opts, &mut stats)?;
    let n_t = nominal.t.len();
    let np = wrt.len();
    let mut d = vec![vec![vec![0.0; np]; n_t]; nominal.observables.len()];
    let mut dx = vec![0.0; n_t * np * N];
    for (j, &i) in wrt.iter().enumerate() {
        let mu = p.get(i).copied().unwrap_or(f64::NAN);
        let h = fd.increment(&names[i], mu)?;
        let perturbed = |dir: f64, stats: &mut Stats| -> Result<ModelSolution<N>, SensError> {
            let mut q = p.to_vec();
            q[i] = fd.perturb(mu, h, dir);
            run(model, &q, times, opts, stats)
        };
        // A relative step μh in μ is a step h in ln μ to first order; both give μ ∂y/∂μ.
        let plus = perturbed(1.0, &mut stats)?;
        let (minus, denom) = match fd.scheme {
            Scheme::Forward => (None, h),
            Scheme::Central => (Some(perturbed(-1.0, &mut stats)?), 2.0 * h),
        };
        let minus = minus.as_ref().unwrap_or(&nominal);
        for (k, dk) in d.iter_mut().enumerate() {
            for (t, dkt) in dk.iter_mut().enumerate() {
                dkt[j] = (plus.observables[k][t] - minus.observables[k][t]) / denom;
            }
        }
        for (t, (a, b)) in plus.states.iter().zip(&minus.states).enumerate() {
            for k in 0..N {
                dx[(t * np + j) * N + k] = (a[k] - b[k]) / denom;
            }
        }
    }
    let states = StateSensitivities {
        n: N,
        params: np,
        x: nominal.states.iter().flatten().copied().collect(),
        d: dx,
    };
    Ok(Sensitivities {
        params,
        param_values: wrt
            .iter()
            .map(|&i| p.get(i).copied().unwrap_or(0.0))
            .collect(),
        outputs: model.observable_names(),
        t: nominal.t,
        y: nominal.observables,
        d,
        states: Some(states),
        stats,
        wall_seconds: start.elapsed().as_secs_f64(),
    })
}
