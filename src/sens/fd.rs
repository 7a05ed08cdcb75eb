//! The paper's finite-difference sensitivities, kept as a first-class comparison path.
//!
//! Default (the paper's, after the group's NCSU code): forward differences in log-parameters
//! θ = ln|μ| with increment `h = 1e-4 · max(|θ|, 1) · sign(θ)` (sign(0) taken as +1), so a column
//! is directly `μ ∂y/∂μ` and the step is multiplicative. Also: central differences, a plain
//! relative step `μ(1 + h)`, and a user step. The output scales stay those of the nominal solution.
// Indices run over the output samples and parameters of solves this module just made, which
// return one row per requested output time.
#![allow(clippy::indexing_slicing)]

use super::{SensError, SensParam, Sensitivities};
use crate::lung::params::ParamSet;
use crate::lung::scenario::Scenario;
use crate::lung::simulation::{InitialPel, SimConfig, Simulation, simulate_at};
use crate::ode::Stats;
use serde::Serialize;
use std::time::Instant;

/// Forward or central differences.
///
/// ```
/// use neolung::sens::fd::{FdOptions, Scheme};
/// let central = FdOptions { scheme: Scheme::Central, ..FdOptions::default() };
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
/// let o = FdOptions { coordinates: Coordinates::Relative, step: Some(1e-3), ..FdOptions::default() };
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
            return Err(SensError::Invalid(format!(
                "finite-difference step {h} must lie in (0, 1)"
            )));
        }
        if mu == 0.0 || !mu.is_finite() {
            return Err(SensError::Invalid(format!(
                "{name} = {mu}: a relative or logarithmic finite-difference step is undefined at a \
                 zero value; give the parameter a non-zero value"
            )));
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

fn run(
    scenario: Scenario,
    params: &ParamSet,
    times: &[f64],
    cfg: &SimConfig,
    stats: &mut Stats,
) -> Result<Simulation, SensError> {
    let sim = simulate_at(scenario, params, times, cfg)?;
    *stats += sim.stats;
    Ok(sim)
}

/// Finite-difference relative sensitivities of V̇ and P_pl with respect to `wrt`.
///
/// ```
/// use neolung::lung::params::ParamId;
/// use neolung::lung::scenario::Scenario;
/// use neolung::sens::fd::{self, FdOptions};
/// use neolung::sens::{ad, SensParam};
/// use neolung::lung::simulation::SimConfig;
/// let (s, cfg) = (Scenario::HighCpap, SimConfig::default());
/// let wrt = [SensParam::Param(ParamId::Amus)];
/// let exact = ad::sensitivities(s, &s.params(), &wrt, &cfg).unwrap().scaled_matrix().unwrap();
/// let paper = fd::sensitivities(s, &s.params(), &wrt, &cfg, &FdOptions::default()).unwrap();
/// let diff = (paper.scaled_matrix().unwrap() - &exact).norm() / exact.norm();
/// assert!(diff < 1e-2, "the paper's forward differences are close, not exact: {diff:e}");
/// ```
pub fn sensitivities(
    scenario: Scenario,
    params: &ParamSet,
    wrt: &[SensParam],
    cfg: &SimConfig,
    fd: &FdOptions,
) -> Result<Sensitivities, SensError> {
    let grid = cfg.grid()?;
    sensitivities_at(scenario, params, wrt, &grid, cfg, fd)
}

/// [`sensitivities`] at given output times (non-decreasing, from t = 0 on).
///
/// ```
/// use neolung::lung::params::ParamId;
/// use neolung::lung::scenario::Scenario;
/// use neolung::sens::fd::{FdOptions, Scheme};
/// use neolung::sens::{SensParam, ad, fd};
/// use neolung::lung::simulation::SimConfig;
/// let (s, cfg) = (Scenario::LowNone, SimConfig::default());
/// let wrt = [SensParam::Param(ParamId::gamma)];
/// let times = [2.0, 2.5, 3.0];
/// let central = FdOptions { scheme: Scheme::Central, step: Some(1e-4), ..FdOptions::default() };
/// let f = fd::sensitivities_at(s, &s.params(), &wrt, &times, &cfg, &central).unwrap();
/// let a = ad::sensitivities_at(s, &s.params(), &wrt, &times, &cfg).unwrap();
/// for i in 0..3 {
///     assert!((f.d_ppl[i][0] - a.d_ppl[i][0]).abs() < 1e-4 * a.d_ppl[i][0].abs().max(1.0));
/// }
/// ```
pub fn sensitivities_at(
    scenario: Scenario,
    params: &ParamSet,
    wrt: &[SensParam],
    times: &[f64],
    cfg: &SimConfig,
    fd: &FdOptions,
) -> Result<Sensitivities, SensError> {
    let start = Instant::now();
    let mut stats = Stats::default();
    let nominal = run(scenario, params, times, cfg, &mut stats)?;
    let pel0 = nominal.initial_pel;
    let outputs = |s: &Simulation| -> (Vec<f64>, Vec<f64>) {
        (
            s.states.iter().map(|y| y[0]).collect(),
            s.outputs.iter().map(|o| o.ppl).collect(),
        )
    };
    let (vdot, ppl) = outputs(&nominal);
    let n_t = nominal.t.len();
    let mut d_vdot = vec![vec![0.0; wrt.len()]; n_t];
    let mut d_ppl = vec![vec![0.0; wrt.len()]; n_t];
    for (j, p) in wrt.iter().enumerate() {
        let mu = p.value(params, pel0);
        let h = fd.increment(&p.to_string(), mu)?;
        let perturbed = |dir: f64, stats: &mut Stats| -> Result<(Vec<f64>, Vec<f64>), SensError> {
            let value = fd.perturb(mu, h, dir);
            let sim = match p {
                SensParam::Param(id) => {
                    let mut q = params.clone();
                    q.set(*id, value)?;
                    run(scenario, &q, times, cfg, stats)?
                }
                SensParam::InitialPel => {
                    let c = SimConfig {
                        initial_pel: InitialPel::Value(value),
                        ..cfg.clone()
                    };
                    run(scenario, params, times, &c, stats)?
                }
            };
            Ok(outputs(&sim))
        };
        // A relative step μh in μ is a step h in ln μ to first order; both give μ ∂y/∂μ.
        let (plus, minus, denom) = match fd.scheme {
            Scheme::Forward => (perturbed(1.0, &mut stats)?, (vdot.clone(), ppl.clone()), h),
            Scheme::Central => (
                perturbed(1.0, &mut stats)?,
                perturbed(-1.0, &mut stats)?,
                2.0 * h,
            ),
        };
        for i in 0..n_t {
            d_vdot[i][j] = (plus.0[i] - minus.0[i]) / denom;
            d_ppl[i][j] = (plus.1[i] - minus.1[i]) / denom;
        }
    }
    Ok(Sensitivities {
        params: wrt.to_vec(),
        t: nominal.t,
        vdot,
        ppl,
        d_vdot,
        d_ppl,
        stats,
        wall_seconds: start.elapsed().as_secs_f64(),
    })
}
