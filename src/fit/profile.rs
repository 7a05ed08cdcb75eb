//! Profile likelihoods: each fitted parameter fixed on a path outward from its estimate, on both
//! sides, with the others re-fitted by the same bounded LM and exact Jacobian, warm-started by
//! extrapolating the previous points.
//!
//! Convention: the 95 % profile interval is where Δ(rᵀr)/σ̂² = χ²₁,₀.₉₅ = 3.8415 (ΔNLL = 1.92
//! for Gaussian errors of SD σ̂), σ̂ from the fit. A side that reaches the parameter's bound
//! without crossing is open (`None`): the data do not bound the parameter there.
//!
//! ```
//! # use neolung::doc_models::Decay;
//! use neolung::fit::profile::{ProfileOptions, profile};
//! use neolung::fit::{FitSpec, JacobianKind, Noise, fit, pseudo_data, rng};
//! use neolung::ode::Options;
//! let times: Vec<f64> = (0..=40).map(|i| 0.05 * i as f64).collect();
//! let data = pseudo_data(&Decay, &times, (0.0, 3.0), 0.01, Noise::Additive, &Options::default(), &mut rng(3, 0)).unwrap();
//! let mut spec = FitSpec::new(&Decay, &[0, 1], JacobianKind::Ad);
//! spec.start = vec![2.5, 0.9];
//! spec.set_bounds_from_start();
//! let r = fit(&Decay, &spec, &data).unwrap();
//! let profiles = profile(&Decay, &spec, &data, &r, &[0, 1], &ProfileOptions::default()).unwrap();
//! let k = &profiles[0];
//! let (lo, hi) = (k.profile_low.unwrap(), k.profile_high.unwrap());
//! // Nearly linear here: the profile interval is the Wald interval.
//! assert!((lo - r.params[0].ci_low).abs() < 0.05 * (hi - lo));
//! assert!((hi - r.params[0].ci_high).abs() < 0.05 * (hi - lo));
//! ```

// Indices: `k` is checked against the fitted parameters in `profile`; the fit's parameters, the
// specification's and the estimate vector all have that length.
#![allow(clippy::indexing_slicing)]

use super::joint::{Condition, JointSpec, conditions_without, fit_joint, joint_cost};
use super::uncertainty::chi_squared_quantile;
use super::{FitError, FitResult, FitSpec, Observations, fit};
use crate::model::ParametricModel;
use rayon::prelude::*;
use serde::Serialize;

/// χ²₁ 0.95 quantile: the profile threshold on Δ(rᵀr)/σ̂².
///
/// ```
/// use neolung::fit::profile::CHI2_1_95;
/// assert!((CHI2_1_95.sqrt() - 1.959964).abs() < 1e-6); // the normal's 97.5 % point, squared
/// ```
pub const CHI2_1_95: f64 = 3.841_458_820_694_124;

/// How a profile is walked.
///
/// ```
/// use neolung::fit::profile::ProfileOptions;
/// let o = ProfileOptions::default();
/// assert_eq!((o.target_points, o.max_points), (15, 60));
/// ```
#[derive(Clone, Debug)]
#[non_exhaustive]
pub struct ProfileOptions {
    /// Threshold on Δ(rᵀr)/σ̂² (χ²₁,₀.₉₅): each interval at 95 % alone.
    pub threshold: f64,
    /// Simultaneous intervals instead: the threshold χ²_q,0.95 of the q parameters profiled
    /// together, in place of `threshold`, so that all q intervals hold at once (the
    /// projections of their joint likelihood-ratio region, the other parameters re-fitted).
    pub simultaneous: bool,
    /// Aimed-at points from the estimate to the threshold, per side.
    pub target_points: usize,
    /// At most this many points per side.
    pub max_points: usize,
}

impl Default for ProfileOptions {
    fn default() -> Self {
        ProfileOptions {
            threshold: CHI2_1_95,
            simultaneous: false,
            target_points: 15,
            max_points: 60,
        }
    }
}

impl ProfileOptions {
    /// Simultaneous 95 % intervals ([`ProfileOptions::simultaneous`](Self#structfield.simultaneous)).
    ///
    /// ```
    /// use neolung::fit::profile::{CHI2_1_95, ProfileOptions};
    /// let o = ProfileOptions::simultaneous();
    /// assert_eq!(o.threshold_for(1), CHI2_1_95);
    /// assert!((o.threshold_for(6) - 12.5916).abs() < 1e-4);
    /// assert_eq!(ProfileOptions::default().threshold_for(6), CHI2_1_95);
    /// ```
    pub fn simultaneous() -> Self {
        ProfileOptions {
            simultaneous: true,
            ..ProfileOptions::default()
        }
    }

    /// The threshold of `profiled` parameters profiled together: `threshold`, or χ²_q,0.95
    /// with q = `profiled` where simultaneous.
    ///
    /// ```
    /// use neolung::fit::profile::ProfileOptions;
    /// // χ²₂,₀.₉₅ = −2 ln 0.05.
    /// assert!((ProfileOptions::simultaneous().threshold_for(2) + 2.0 * 0.05f64.ln()).abs() < 1e-12);
    /// ```
    pub fn threshold_for(&self, profiled: usize) -> f64 {
        match (self.simultaneous, profiled) {
            (true, q) if q > 1 => chi_squared_quantile(0.95, q as f64),
            (true, _) => CHI2_1_95,
            (false, _) => self.threshold,
        }
    }
}

/// The threshold as the outputs name it: `χ²₁,₀.₉₅ = 3.84`, `χ²₆,₀.₉₅ = 12.59` (a
/// simultaneous threshold of up to 99 parameters), else `Δ(rᵀr)/σ̂² = x`.
///
/// ```
/// use neolung::fit::profile::{CHI2_1_95, ProfileOptions, threshold_label};
/// assert_eq!(threshold_label(CHI2_1_95), "χ²₁,₀.₉₅ = 3.84");
/// assert_eq!(threshold_label(ProfileOptions::simultaneous().threshold_for(12)), "χ²₁₂,₀.₉₅ = 21.03");
/// assert_eq!(threshold_label(2.0), "Δ(rᵀr)/σ̂² = 2.00");
/// ```
pub fn threshold_label(threshold: f64) -> String {
    let dof = (1..100u32).find(|&p| {
        let q = chi_squared_quantile(0.95, f64::from(p));
        (q - threshold).abs() <= 1e-9 * q
    });
    let subscript = |n: u32| -> String {
        (n.to_string().chars())
            .map(|c| {
                let d = c.to_digit(10).unwrap_or(0);
                char::from_u32(0x2080 + d).unwrap_or(c)
            })
            .collect()
    };
    match dof {
        Some(p) => format!("χ²{},₀.₉₅ = {threshold:.2}", subscript(p)),
        None => format!("Δ(rᵀr)/σ̂² = {threshold:.2}"),
    }
}

/// One point of a profile.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::profile::{ProfileOptions, SideEnd, profile};
/// use neolung::fit::{FitSpec, JacobianKind, Noise, fit, pseudo_data, rng};
/// let times: Vec<f64> = (0..=20).map(|i| 0.1 * i as f64).collect();
/// let data = pseudo_data(&Decay, &times, (0.0, 3.0), 0.01, Noise::Additive, &Default::default(), &mut rng(1, 0)).unwrap();
/// let spec = FitSpec::new(&Decay, &[0, 1], JacobianKind::Ad);
/// let r = fit(&Decay, &spec, &data).unwrap();
/// let p = &profile(&Decay, &spec, &data, &r, &[1], &ProfileOptions::default()).unwrap()[0];
/// let centre = p.points.iter().find(|q| q.value == p.estimate).unwrap();
/// assert_eq!((centre.cost, centre.others.len()), (r.cost, 1)); // k, re-fitted
/// ```
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ProfilePoint {
    /// The profiled parameter's value.
    pub value: f64,
    /// The re-fitted cost rᵀr.
    pub cost: f64,
    /// The other fitted parameters' re-fitted values, in the fit's order without the profiled one.
    pub others: Vec<f64>,
}

/// Why a side of a profile ended.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::profile::{ProfileOptions, SideEnd, profile};
/// use neolung::fit::{FitSpec, JacobianKind, Noise, fit, pseudo_data, rng};
/// let times: Vec<f64> = (0..=20).map(|i| 0.1 * i as f64).collect();
/// let data = pseudo_data(&Decay, &times, (0.0, 3.0), 0.01, Noise::Additive, &Default::default(), &mut rng(1, 0)).unwrap();
/// let spec = FitSpec::new(&Decay, &[0, 1], JacobianKind::Ad);
/// let r = fit(&Decay, &spec, &data).unwrap();
/// let p = &profile(&Decay, &spec, &data, &r, &[1], &ProfileOptions::default()).unwrap()[0];
/// assert_eq!(p.ends, [SideEnd::Crossed, SideEnd::Crossed]);
/// ```
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case", tag = "end")]
pub enum SideEnd {
    /// The threshold was crossed: the interval's end is interpolated.
    Crossed,
    /// The parameter's bound was reached below the threshold: open.
    Bound,
    /// `max_points` were used below the threshold: open.
    PointLimit,
    /// A re-fit failed.
    Failed {
        /// Why.
        reason: String,
    },
}

/// The profile of one fitted parameter.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::profile::{ProfileOptions, SideEnd, profile};
/// use neolung::fit::{FitSpec, JacobianKind, Noise, fit, pseudo_data, rng};
/// let times: Vec<f64> = (0..=20).map(|i| 0.1 * i as f64).collect();
/// let data = pseudo_data(&Decay, &times, (0.0, 3.0), 0.01, Noise::Additive, &Default::default(), &mut rng(1, 0)).unwrap();
/// let spec = FitSpec::new(&Decay, &[0, 1], JacobianKind::Ad);
/// let r = fit(&Decay, &spec, &data).unwrap();
/// let p = &profile(&Decay, &spec, &data, &r, &[1], &ProfileOptions::default()).unwrap()[0];
/// assert!(p.profile_low.unwrap() < p.estimate && p.estimate < p.profile_high.unwrap());
/// assert_eq!((p.name.as_str(), p.others.as_slice()), ("y0", &["k".to_string()][..]));
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct Profile {
    /// The parameter's name.
    pub name: String,
    /// Its estimate.
    pub estimate: f64,
    /// The lower end of the 95 % profile interval, `None` if open.
    pub profile_low: Option<f64>,
    /// The upper end, `None` if open.
    pub profile_high: Option<f64>,
    /// Why each side ended (lower, upper).
    pub ends: [SideEnd; 2],
    /// The points, by increasing value, the estimate among them.
    pub points: Vec<ProfilePoint>,
    /// The names of `others`.
    pub others: Vec<String>,
    /// A point whose cost is below the fit's, if the profile found one: the fit had not found
    /// the minimum.
    pub better: Option<ProfilePoint>,
    /// The threshold on Δ(rᵀr)/σ̂² its interval ends at ([`ProfileOptions::threshold`]).
    pub threshold: f64,
}

/// Profiles of the fitted parameters at positions `which` (indices into `spec.fitted`) about the
/// fit `result`, one per parameter, computed in parallel (each deterministic on its own).
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::profile::{ProfileOptions, SideEnd, profile};
/// use neolung::fit::{FitSpec, JacobianKind, Noise, fit, pseudo_data, rng};
/// let times: Vec<f64> = (0..=20).map(|i| 0.1 * i as f64).collect();
/// let data = pseudo_data(&Decay, &times, (0.0, 3.0), 0.01, Noise::Additive, &Default::default(), &mut rng(1, 0)).unwrap();
/// let spec = FitSpec::new(&Decay, &[0, 1], JacobianKind::Ad);
/// let r = fit(&Decay, &spec, &data).unwrap();
/// let p = &profile(&Decay, &spec, &data, &r, &[1], &ProfileOptions::default()).unwrap()[0];
/// assert!(p.better.is_none()); // the fit found the minimum
/// // A position past the fitted parameters is refused.
/// assert!(profile(&Decay, &spec, &data, &r, &[2], &ProfileOptions::default()).is_err());
/// ```
pub fn profile<Mo: ParametricModel<N>, const N: usize>(
    model: &Mo,
    spec: &FitSpec,
    data: &Observations,
    result: &FitResult,
    which: &[usize],
    opts: &ProfileOptions,
) -> Result<Vec<Profile>, FitError> {
    if result.params.len() != spec.columns() {
        return Err(FitError::Invalid(
            "a profile needs the fit of this specification with a finite σ̂".into(),
        ));
    }
    let names: Vec<String> = result.params.iter().map(|p| p.name.clone()).collect();
    let (condition, joint) = as_joint(model, spec, data, names);
    profile_joint(&[condition], &joint, result, which, opts)
}

/// A single fit as a joint fit of one unnamed condition, its columns named `names`: what a
/// profile and a held re-fit work on.
pub(crate) fn as_joint<'a, Mo>(
    model: &'a Mo,
    spec: &FitSpec,
    data: &'a Observations,
    names: Vec<String>,
) -> (Condition<'a, Mo>, JointSpec) {
    let condition = Condition::of_single(model, spec, data);
    let mut joint = JointSpec::new(names, spec.start.clone(), spec);
    joint.lower = spec.lower.clone();
    joint.upper = spec.upper.clone();
    joint.truth = spec.truth.clone();
    joint.truth_known = spec.truth_known;
    (condition, joint)
}

/// [`profile`] of a joint fit ([`fit_joint`]): column `k` held on its
/// path in every condition that uses it, the other columns re-fitted jointly.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::joint::{Condition, JointSpec, fit_joint};
/// use neolung::fit::profile::{ProfileOptions, profile_joint};
/// use neolung::fit::{FitSpec, JacobianKind, Noise, pseudo_data, rng};
/// let times: Vec<f64> = (0..=20).map(|i| 0.1 * i as f64).collect();
/// let data = |s| pseudo_data(&Decay, &times, (0.0, 3.0), 0.01, Noise::Additive, &Default::default(), &mut rng(1, s)).unwrap();
/// let (a, b) = (data(0), data(1));
/// let c = vec![Condition::new("a", &Decay, &a, vec![(0, 0)]), Condition::new("b", &Decay, &b, vec![(0, 0)])];
/// let spec = JointSpec::new(vec!["k".into()], vec![2.2], &FitSpec::new(&Decay, &[0], JacobianKind::Ad));
/// let r = fit_joint(&c, &spec).unwrap();
/// let p = &profile_joint(&c, &spec, &r.result, &[0], &ProfileOptions::default()).unwrap()[0];
/// assert!(p.profile_low.unwrap() < p.estimate && p.estimate < p.profile_high.unwrap());
/// ```
pub fn profile_joint<Mo: ParametricModel<N>, const N: usize>(
    conditions: &[Condition<'_, Mo>],
    spec: &JointSpec,
    result: &FitResult,
    which: &[usize],
    opts: &ProfileOptions,
) -> Result<Vec<Profile>, FitError> {
    if let Some(&k) = which.iter().find(|&&k| k >= spec.names.len()) {
        return Err(FitError::Invalid(format!(
            "profile of fitted parameter {k}: only {} are fitted",
            spec.names.len()
        )));
    }
    if result.params.len() != spec.names.len() || !result.sigma.is_finite() {
        return Err(FitError::Invalid(
            "a profile needs the fit of this specification with a finite σ̂".into(),
        ));
    }
    if !(opts.threshold.is_finite() && opts.threshold > 0.0) {
        return Err(FitError::Invalid(format!(
            "the profile threshold {} must be a positive number",
            opts.threshold
        )));
    }
    let opts = &ProfileOptions {
        threshold: opts.threshold_for(which.len()),
        simultaneous: false,
        ..opts.clone()
    };
    let problem = Joint { conditions, spec };
    which
        .par_iter()
        // Each profile its own piece: they differ in cost, and rayon would otherwise run
        // neighbours sequentially on one thread.
        .with_max_len(1)
        .map(|&k| one(&problem, result, k, opts))
        .collect()
}

/// What a profile re-fits.
struct Joint<'j, 'a, Mo> {
    conditions: &'j [Condition<'a, Mo>],
    spec: &'j JointSpec,
}

/// The profile of fitted parameter `k`.
fn one<Mo: ParametricModel<N>, const N: usize>(
    problem: &Joint<'_, '_, Mo>,
    result: &FitResult,
    k: usize,
    opts: &ProfileOptions,
) -> Result<Profile, FitError> {
    let estimate: Vec<f64> = result.params.iter().map(|p| p.estimate).collect();
    let centre = ProfilePoint {
        value: estimate[k],
        cost: result.cost,
        others: without(&estimate, k),
    };
    let walk = |dir: f64| side(problem, result, k, dir, opts);
    let (low, high) = (walk(-1.0)?, walk(1.0)?);
    let mut points: Vec<ProfilePoint> = low.points.iter().rev().cloned().collect();
    points.push(centre);
    points.extend(high.points.iter().cloned());
    let better = (points.iter())
        .filter(|p| p.cost < result.cost * (1.0 - 1e-9))
        .min_by(|a, b| a.cost.total_cmp(&b.cost))
        .cloned();
    let names: Vec<String> = result.params.iter().map(|p| p.name.clone()).collect();
    Ok(Profile {
        name: names[k].clone(),
        estimate: estimate[k],
        profile_low: low.crossing,
        profile_high: high.crossing,
        ends: [low.end, high.end],
        points,
        others: without(&names, k),
        better,
        threshold: opts.threshold,
    })
}

pub(crate) fn without<T: Clone>(v: &[T], k: usize) -> Vec<T> {
    (v.iter().enumerate())
        .filter(|&(i, _)| i != k)
        .map(|(_, x)| x.clone())
        .collect()
}

/// One side of a profile.
struct Side {
    points: Vec<ProfilePoint>,
    crossing: Option<f64>,
    end: SideEnd,
}

/// q = √(Δcost/σ̂²): linear in the distance from the estimate where the problem is.
fn q_of(cost: f64, result: &FitResult) -> f64 {
    ((cost - result.cost).max(0.0) / (result.sigma * result.sigma)).sqrt()
}

/// Walks from the estimate in direction `dir` until the threshold, the bound or the point limit.
fn side<Mo: ParametricModel<N>, const N: usize>(
    problem: &Joint<'_, '_, Mo>,
    result: &FitResult,
    k: usize,
    dir: f64,
    opts: &ProfileOptions,
) -> Result<Side, FitError> {
    let p = &result.params[k];
    let bound = if dir < 0.0 { p.lower } else { p.upper };
    let q_target = opts.threshold.sqrt();
    let dq = q_target / opts.target_points.max(1) as f64;
    // First step from the Wald SE (q grows by 1 per SE there); else 1 % of the range.
    let mut h = if p.std_error.is_finite() && p.std_error > 0.0 {
        dq * p.std_error
    } else {
        0.01 * (p.upper - p.lower)
    };
    let estimate: Vec<f64> = result.params.iter().map(|p| p.estimate).collect();
    let mut path: Vec<(f64, Vec<f64>, f64)> = vec![(p.estimate, without(&estimate, k), 0.0)];
    let mut points = Vec::new();
    let sub = problem.spec.without(k);
    while points.len() < opts.max_points {
        let Some((v0, q0)) = path.last().map(|(v, _, q)| (*v, *q)) else {
            break;
        };
        if (v0 - bound).abs() <= 1e-12 * (p.upper - p.lower) {
            return Ok(Side {
                points,
                crossing: None,
                end: SideEnd::Bound,
            });
        }
        let value = if dir < 0.0 {
            (v0 - h).max(bound)
        } else {
            (v0 + h).min(bound)
        };
        let start = extrapolate(&path, value, &sub);
        let (cost, others) = match refit(problem, &sub, k, value, start) {
            Ok(r) => r,
            Err(reason) => {
                let end = SideEnd::Failed { reason };
                return Ok(Side {
                    points,
                    crossing: None,
                    end,
                });
            }
        };
        let q = q_of(cost, result);
        points.push(ProfilePoint {
            value,
            cost,
            others: others.clone(),
        });
        if q >= q_target {
            // Linear in q between the last two points.
            let crossing = v0 + (q_target - q0) / (q - q0) * (value - v0);
            return Ok(Side {
                points,
                crossing: Some(crossing),
                end: SideEnd::Crossed,
            });
        }
        // Aim the next step at an increase of dq in q.
        let grow = if q > q0 { dq / (q - q0) } else { 2.0 };
        h *= grow.clamp(0.5, 2.0);
        path.push((value, others, q));
    }
    Ok(Side {
        points,
        crossing: None,
        end: SideEnd::PointLimit,
    })
}

/// The start of the next re-fit: the others extrapolated linearly in the profiled value from the
/// last two points (the last point alone at first), kept inside the bounds.
fn extrapolate(path: &[(f64, Vec<f64>, f64)], value: f64, sub: &JointSpec) -> Vec<f64> {
    let n = path.len();
    let guess: Vec<f64> = match (path.get(n.wrapping_sub(2)), path.last()) {
        (Some((va, a, _)), Some((vb, b, _))) if vb != va => {
            let s = (value - vb) / (vb - va);
            a.iter().zip(b).map(|(a, b)| b + s * (b - a)).collect()
        }
        (_, Some((_, b, _))) => b.clone(),
        _ => sub.start.clone(),
    };
    (guess.iter().zip(sub.lower.iter().zip(&sub.upper)))
        .map(|(g, (lo, hi))| g.clamp(*lo, *hi))
        .collect()
}

/// The cost and the re-fitted others with column `k` held at `value` (with nothing else
/// fitted, the cost there); why not, if the re-fit failed.
fn refit<Mo: ParametricModel<N>, const N: usize>(
    problem: &Joint<'_, '_, Mo>,
    sub: &JointSpec,
    k: usize,
    value: f64,
    start: Vec<f64>,
) -> Result<(f64, Vec<f64>), String> {
    let conditions = conditions_without(problem.conditions, k, value);
    let mut spec = sub.clone();
    spec.start = start;
    let (cost, others) = if spec.names.is_empty() {
        let cost = joint_cost(&conditions, &spec, &[]).map_err(|e| e.to_string())?;
        (cost, Vec::new())
    } else {
        let r = refit_conditions(&conditions, &spec).map_err(|e| e.to_string())?;
        (r.cost, r.params.iter().map(|p| p.estimate).collect())
    };
    if !cost.is_finite() {
        return Err(format!("the re-fit at {value} failed (cost {cost})"));
    }
    Ok((cost, others))
}

/// The fit of `conditions` (at least one column): a single unnamed condition, a single fit's
/// profile or held re-fit, as a single fit (the same checks and messages), else jointly.
pub(crate) fn refit_conditions<Mo: ParametricModel<N>, const N: usize>(
    conditions: &[Condition<'_, Mo>],
    spec: &JointSpec,
) -> Result<FitResult, FitError> {
    if let [single] = conditions
        && single.id.is_empty()
    {
        let local = spec.local(single);
        fit(single.model, &local, single.data)
    } else {
        Ok(fit_joint(conditions, spec)?.result)
    }
}
