//! The identifiability verdict of a fit: each fitted parameter classified from its profile
//! likelihood (identifiable, one-sided, non-identifiable), beside its Wald interval, and for
//! each parameter that is not identifiable the power law along its profile path that the data
//! fix instead (`θ_i · θ_j^b`), with its Wald relative SE, and the direction of the Fisher
//! information's smallest eigenvalue.
//!
//! ```
//! # use neolung::doc_models::Decay;
//! use neolung::fit::profile::{ProfileOptions, profile};
//! use neolung::fit::verdict::{Class, VerdictOptions, verdict};
//! use neolung::fit::{FitSpec, JacobianKind, Noise, fit, pseudo_data, rng};
//! let times: Vec<f64> = (0..=20).map(|i| 0.1 * i as f64).collect();
//! let data = pseudo_data(&Decay, &times, (0.0, 3.0), 0.01, Noise::Additive, &Default::default(), &mut rng(1, 0)).unwrap();
//! let spec = FitSpec::new(&Decay, &[0, 1], JacobianKind::Ad);
//! let r = fit(&Decay, &spec, &data).unwrap();
//! let p = profile(&Decay, &spec, &data, &r, &[0, 1], &ProfileOptions::default()).unwrap();
//! let v = verdict(&r, &p, &VerdictOptions::default()).unwrap();
//! assert!(v.params.iter().all(|q| q.class == Class::Identifiable));
//! ```

// Indices: every parameter position is found among the fit's own parameters (`verdict`), and
// the eigen-decomposition's are those of its n × n matrix.
#![allow(clippy::indexing_slicing)]

use super::joint::{Condition, JointSpec, conditions_without};
use super::profile::{
    CHI2_1_95, Profile, ProfileOptions, SideEnd, as_joint, profile_joint, refit_conditions, without,
};
use super::{FitError, FitResult, FitSpec, Observations};
use crate::model::ParametricModel;
use nalgebra::{DMatrix, SymmetricEigen};
use rayon::prelude::*;
use serde::Serialize;

/// What a parameter's profile says of it.
///
/// ```
/// use neolung::fit::verdict::Class;
/// assert_eq!(Class::OneSided.name(), "one-sided");
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum Class {
    /// Both ends of the profile interval crossed the threshold inside the bounds, and the
    /// interval is within the stated relative width.
    Identifiable,
    /// One end crossed the threshold; the other reached a bound (or the profile's point limit).
    OneSided,
    /// Neither end crossed (the profile is flat within the threshold to both bounds), or the
    /// interval is wider than the stated relative width.
    NonIdentifiable,
}

impl Class {
    /// The class's name in tables and JSON.
    ///
    /// ```
    /// use neolung::fit::verdict::Class;
    /// assert_eq!(Class::NonIdentifiable.name(), "non-identifiable");
    /// ```
    pub fn name(self) -> &'static str {
        match self {
            Class::Identifiable => "identifiable",
            Class::OneSided => "one-sided",
            Class::NonIdentifiable => "non-identifiable",
        }
    }
}

/// How the verdict is reached.
///
/// ```
/// use neolung::fit::verdict::VerdictOptions;
/// assert_eq!(VerdictOptions::default().max_relative_width, 0.4);
/// ```
#[derive(Clone, Debug, PartialEq, Serialize)]
#[non_exhaustive]
pub struct VerdictOptions {
    /// The widest profile interval, relative to the estimate, `(high − low)/|estimate|`, that
    /// still counts as identifiable. Default 0.4 (±20 %): the 95 % interval of a relative SE
    /// of 10 %, the design's practical identifiability.
    pub max_relative_width: f64,
}

impl Default for VerdictOptions {
    fn default() -> Self {
        VerdictOptions {
            max_relative_width: 0.4,
        }
    }
}

/// A power law of the fitted parameters that the data fix: `Π θ_k^{exponent_k}`, the first
/// term's exponent 1.
///
/// ```
/// use neolung::fit::verdict::Combination;
/// let c = Combination { terms: vec![("gamma".into(), 1.0), ("k".into(), 0.8)], relative_se: Some(0.01), fit_r2: 0.999 };
/// assert_eq!(c.describe(), "gamma · k^0.80 (SE 1.0 %)");
/// ```
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Combination {
    /// (parameter, exponent).
    pub terms: Vec<(String, f64)>,
    /// The combination's relative SE from the fit's covariance (Wald, in log-parameters);
    /// `None` where the covariance is not finite (a singular fit).
    pub relative_se: Option<f64>,
    /// How well the power law follows the profile path: R² of log θ_j against log θ_i.
    pub fit_r2: f64,
}

impl Combination {
    /// The combination as text, `a · b^e (SE x %)`.
    ///
    /// ```
    /// use neolung::fit::verdict::Combination;
    /// let c = Combination { terms: vec![("a".into(), 1.0), ("b".into(), -2.0)], relative_se: Some(0.05), fit_r2: 1.0 };
    /// assert_eq!(c.describe(), "a · b^-2.00 (SE 5.0 %)");
    /// let singular = Combination { relative_se: None, ..c };
    /// assert_eq!(singular.describe(), "a · b^-2.00 (no Wald SE: the fit's covariance is singular)");
    /// ```
    pub fn describe(&self) -> String {
        let terms: Vec<String> = (self.terms.iter())
            .map(|(n, e)| {
                if (e - 1.0).abs() < 1e-12 {
                    n.clone()
                } else {
                    format!("{n}^{e:.2}")
                }
            })
            .collect();
        match self.relative_se {
            Some(se) => format!("{} (SE {:.1} %)", terms.join(" · "), 100.0 * se),
            None => format!(
                "{} (no Wald SE: the fit's covariance is singular)",
                terms.join(" · ")
            ),
        }
    }
}

/// One fitted parameter's verdict.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::profile::{ProfileOptions, profile};
/// use neolung::fit::verdict::{VerdictOptions, verdict};
/// use neolung::fit::{FitSpec, JacobianKind, Noise, fit, pseudo_data, rng};
/// let times: Vec<f64> = (0..=20).map(|i| 0.1 * i as f64).collect();
/// let data = pseudo_data(&Decay, &times, (0.0, 3.0), 0.01, Noise::Additive, &Default::default(), &mut rng(1, 0)).unwrap();
/// let spec = FitSpec::new(&Decay, &[0, 1], JacobianKind::Ad);
/// let r = fit(&Decay, &spec, &data).unwrap();
/// let p = profile(&Decay, &spec, &data, &r, &[1], &ProfileOptions::default()).unwrap();
/// let v = &verdict(&r, &p, &VerdictOptions::default()).unwrap().params[0];
/// assert!(v.profile_low.unwrap() < v.estimate && v.estimate < v.profile_high.unwrap());
/// assert!(v.combination.is_none());
/// ```
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ParamVerdict {
    /// The parameter.
    pub name: String,
    /// Its class.
    pub class: Class,
    /// Its estimate.
    pub estimate: f64,
    /// The profile interval's ends, `None` where open (a bound or the point limit reached).
    pub profile_low: Option<f64>,
    /// See `profile_low`.
    pub profile_high: Option<f64>,
    /// The Wald interval's ends, at the profile's level: the fit's 95 % interval, its
    /// half-widths times √(threshold / χ²₁,₀.₉₅) for a simultaneous threshold.
    pub wald_low: f64,
    /// See `wald_low`.
    pub wald_high: f64,
    /// The Wald interval's width over the profile interval's, where both are closed.
    pub wald_over_profile: Option<f64>,
    /// What is worth a sentence: the two intervals disagreeing (a factor of two), a re-fit that
    /// failed, a profile that found a lower cost than the fit.
    pub notes: Vec<String>,
    /// For a parameter that is not identifiable, the combination the data fix along its
    /// profile path.
    pub combination: Option<Combination>,
    /// The combination checked ([`check`], [`check_joint`]): this parameter held at its
    /// estimate, the others re-fitted and profiled.
    pub held: Option<HeldCheck>,
}

/// A fit re-made with one parameter held at its estimate: what becomes of the others.
///
/// Holding the parameter pins the direction its profile path follows (along which the data say
/// nothing); the combination the data fix is then carried by its partner alone, so the
/// others should all be identifiable and the combination's SE, `|b|` × the partner's relative
/// SE, close to the one claimed from the full fit.
///
/// ```
/// use neolung::fit::verdict::HeldCheck;
/// let h = HeldCheck { held: "gamma".into(), value: 1.0, params: vec![], identifiable: true, relative_se: None, failed: None };
/// assert!(h.identifiable && h.failed.is_none());
/// ```
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct HeldCheck {
    /// The parameter held.
    pub held: String,
    /// Its value there (its estimate).
    pub value: f64,
    /// The other parameters' classes in the re-fit, from their profiles.
    pub params: Vec<(String, Class)>,
    /// Whether every other parameter is identifiable there.
    pub identifiable: bool,
    /// The combination's relative SE in the re-fit: `|b|` × the partner's relative SE.
    pub relative_se: Option<f64>,
    /// Why the re-fit or its profiles failed, where they did.
    pub failed: Option<String>,
}

/// The verdict of a fit.
///
/// ```
/// use neolung::fit::verdict::Verdict;
/// use neolung::fit::profile::CHI2_1_95;
/// let v = Verdict { params: vec![], weakest: vec![], threshold: CHI2_1_95 };
/// assert!(v.params.is_empty());
/// ```
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Verdict {
    /// One per profiled parameter, in the profiles' order.
    pub params: Vec<ParamVerdict>,
    /// Among the profiled parameters, the direction of the smallest eigenvalue of their Fisher
    /// information in log-parameters (unit length, the largest component positive): what the
    /// data know least.
    pub weakest: Vec<(String, f64)>,
    /// The profiles' threshold on Δ(rᵀr)/σ̂²: χ²₁,₀.₉₅, or χ²_p,0.95 for simultaneous intervals
    /// ([`ProfileOptions::simultaneous`]).
    pub threshold: f64,
}

/// Why no verdict can be given.
///
/// ```
/// use neolung::fit::verdict::VerdictError;
/// let e = VerdictError::Unknown("k".into());
/// assert!(e.to_string().contains("'k'"));
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum VerdictError {
    /// A profile of a parameter the fit did not fit.
    #[error("profile of '{0}', which the fit did not fit")]
    Unknown(String),
    /// The widest identifiable interval is not a positive number.
    #[error("the widest identifiable relative interval {0} must be > 0")]
    Width(f64),
    /// A fit the check needs could not be set up.
    #[error(transparent)]
    Fit(#[from] FitError),
}

/// The verdict of `fit` from `profiles` of some of its parameters (all of them for the
/// combinations to name every partner).
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::profile::{ProfileOptions, profile};
/// use neolung::fit::verdict::{VerdictOptions, verdict};
/// use neolung::fit::{FitSpec, JacobianKind, Noise, fit, pseudo_data, rng};
/// let times: Vec<f64> = (0..=20).map(|i| 0.1 * i as f64).collect();
/// let data = pseudo_data(&Decay, &times, (0.0, 3.0), 0.01, Noise::Additive, &Default::default(), &mut rng(1, 0)).unwrap();
/// let spec = FitSpec::new(&Decay, &[0, 1], JacobianKind::Ad);
/// let r = fit(&Decay, &spec, &data).unwrap();
/// let p = profile(&Decay, &spec, &data, &r, &[0, 1], &ProfileOptions::default()).unwrap();
/// let v = verdict(&r, &p, &VerdictOptions::default()).unwrap();
/// assert_eq!(v.weakest.len(), 2);
/// let mut wide = VerdictOptions::default();
/// wide.max_relative_width = 0.0;
/// assert!(verdict(&r, &p, &wide).is_err());
/// ```
pub fn verdict(
    fit: &FitResult,
    profiles: &[Profile],
    opts: &VerdictOptions,
) -> Result<Verdict, VerdictError> {
    let w = opts.max_relative_width;
    if !(w.is_finite() && w > 0.0) {
        return Err(VerdictError::Width(opts.max_relative_width));
    }
    let at = (profiles.iter())
        .map(|p| {
            (fit.params.iter().position(|q| q.name == p.name))
                .ok_or_else(|| VerdictError::Unknown(p.name.clone()))
        })
        .collect::<Result<Vec<usize>, _>>()?;
    let params = (at.iter().zip(profiles))
        .map(|(&i, p)| param_verdict(fit, i, p, opts))
        .collect();
    Ok(Verdict {
        params,
        weakest: weakest_direction(fit, &at),
        threshold: profiles.first().map_or(CHI2_1_95, |p| p.threshold),
    })
}

/// The class of `p` and the verdict's other columns.
fn param_verdict(fit: &FitResult, i: usize, p: &Profile, opts: &VerdictOptions) -> ParamVerdict {
    let q = &fit.params[i];
    let closed = [p.profile_low, p.profile_high];
    let width = match closed {
        [Some(lo), Some(hi)] => Some(hi - lo),
        _ => None,
    };
    let class = match (closed, width) {
        ([Some(_), Some(_)], Some(w)) if w <= opts.max_relative_width * q.estimate.abs() => {
            Class::Identifiable
        }
        ([Some(_), None], _) | ([None, Some(_)], _) => Class::OneSided,
        _ => Class::NonIdentifiable,
    };
    // The Wald interval at the profile's level: a simultaneous threshold widens both alike.
    let scale = (p.threshold / CHI2_1_95).sqrt();
    let (wald_low, wald_high) = (
        q.estimate - scale * (q.estimate - q.ci_low),
        q.estimate + scale * (q.ci_high - q.estimate),
    );
    let ratio = width
        .filter(|w| *w > 0.0)
        .map(|w| (wald_high - wald_low) / w);
    ParamVerdict {
        name: q.name.clone(),
        class,
        estimate: q.estimate,
        profile_low: p.profile_low,
        profile_high: p.profile_high,
        wald_low,
        wald_high,
        wald_over_profile: ratio,
        notes: notes(p, ratio, width, q.estimate, opts),
        combination: (class != Class::Identifiable)
            .then(|| combination(fit, i, p))
            .flatten(),
        held: None,
    }
}

/// The sentences worth saying of one parameter's profile.
fn notes(
    p: &Profile,
    ratio: Option<f64>,
    width: Option<f64>,
    estimate: f64,
    opts: &VerdictOptions,
) -> Vec<String> {
    let mut out = Vec::new();
    if let Some(r) = ratio
        && !(0.5..=2.0).contains(&r)
    {
        out.push(format!(
            "the Wald interval is {r:.2} × the profile's: the cost is far from quadratic in {}",
            p.name
        ));
    }
    if let Some(w) = width
        && w > opts.max_relative_width * estimate.abs()
    {
        out.push(format!(
            "the profile interval is {:.0} % of the estimate wide, more than the {:.0} % allowed",
            100.0 * w / estimate.abs(),
            100.0 * opts.max_relative_width
        ));
    }
    let ends = [p.points.first(), p.points.last()].map(|q| q.map_or(f64::NAN, |q| q.value));
    for ((side, end), at) in ["lower", "upper"].iter().zip(&p.ends).zip(ends) {
        match end {
            SideEnd::Bound => out.push(format!(
                "the {side} side reached the bound {at:.5} below the threshold: the bound, not the \
                 data, ends the interval there"
            )),
            SideEnd::Failed { reason } => {
                out.push(format!("the {side} side's re-fit failed: {reason}"))
            }
            SideEnd::PointLimit => out.push(format!(
                "the {side} side used every point below the threshold (flat, not at a bound)"
            )),
            _ => {}
        }
    }
    if let Some(b) = &p.better {
        out.push(format!(
            "the profile found a lower cost ({:.6e}) at {} = {}: the fit had not converged to the minimum",
            b.cost, p.name, b.value
        ));
    }
    out
}

/// The fit's covariance of the log-parameters at positions `at`, `C_ij / (θ_i θ_j)`, from its
/// SEs and correlations.
fn log_covariance(fit: &FitResult, at: &[usize]) -> DMatrix<f64> {
    let n = at.len();
    DMatrix::from_fn(n, n, |a, b| log_cov(fit, at[a], at[b]))
}

/// One entry of the log-parameters' covariance.
fn log_cov(fit: &FitResult, i: usize, j: usize) -> f64 {
    let rel = |k: usize| fit.params[k].std_error / fit.params[k].estimate.abs();
    let r = fit.correlation.get(i).and_then(|row| row.get(j)).copied();
    r.unwrap_or(if i == j { 1.0 } else { 0.0 }) * rel(i) * rel(j)
}

/// The power law `θ_i · θ_j^b` that `p`'s path keeps constant, with the partner `j` that makes
/// it best known (the smallest relative SE) among those whose log follows log θ_i closely;
/// `None` without a path to fit.
fn combination(fit: &FitResult, i: usize, p: &Profile) -> Option<Combination> {
    let xs: Vec<f64> = p.points.iter().map(|pt| pt.value.ln()).collect();
    let candidates: Vec<Combination> = (p.others.iter().enumerate())
        .filter_map(|(k, partner)| {
            let ys: Vec<f64> = (p.points.iter())
                .map(|pt| pt.others.get(k).map_or(f64::NAN, |v| v.ln()))
                .collect();
            let (slope, r2) = log_slope(&xs, &ys)?;
            let j = fit.params.iter().position(|q| &q.name == partner)?;
            // Along the path log θ_j = c + a·log θ_i, so θ_i · θ_j^(−1/a) stays constant.
            let exponent = -1.0 / slope;
            let var = log_cov(fit, i, i)
                + exponent * exponent * log_cov(fit, j, j)
                + 2.0 * exponent * log_cov(fit, i, j);
            exponent.is_finite().then(|| Combination {
                terms: vec![(p.name.clone(), 1.0), (partner.clone(), exponent)],
                relative_se: var.is_finite().then(|| var.max(0.0).sqrt()),
                fit_r2: r2,
            })
        })
        .collect();
    // The best-known of the power laws the path follows closely (R² ≥ 0.9), else of all.
    let followed = candidates.iter().filter(|c| c.fit_r2 >= 0.9);
    // A singular covariance (no SE) ranks after every finite SE.
    let se = |c: &Combination| c.relative_se.unwrap_or(f64::INFINITY);
    let pick = |it: &mut dyn Iterator<Item = &Combination>| {
        it.min_by(|a, b| se(a).total_cmp(&se(b))).cloned()
    };
    pick(&mut followed.clone()).or_else(|| pick(&mut candidates.iter()))
}

/// The least-squares slope of `ys` on `xs` and its R², over the finite pairs (at least three,
/// with `xs` spread).
fn log_slope(xs: &[f64], ys: &[f64]) -> Option<(f64, f64)> {
    let pairs: Vec<(f64, f64)> = (xs.iter().zip(ys))
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .map(|(&x, &y)| (x, y))
        .collect();
    if pairs.len() < 3 {
        return None;
    }
    let n = pairs.len() as f64;
    let (mx, my) = pairs
        .iter()
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x / n, b + y / n));
    let (sxx, sxy, syy) = pairs.iter().fold((0.0, 0.0, 0.0), |(a, b, c), (x, y)| {
        let (dx, dy) = (x - mx, y - my);
        (a + dx * dx, b + dx * dy, c + dy * dy)
    });
    if !(sxx.is_finite() && sxx > 0.0) {
        return None;
    }
    let slope = sxy / sxx;
    let r2 = if syy > 0.0 {
        sxy * sxy / (sxx * syy)
    } else {
        1.0
    };
    Some((slope, r2))
}

/// The eigenvector of the covariance of the log-parameters at `at` with the largest eigenvalue
/// (the Fisher information's smallest), unit length, its largest component positive.
fn weakest_direction(fit: &FitResult, at: &[usize]) -> Vec<(String, f64)> {
    let log_cov = log_covariance(fit, at);
    let n = log_cov.nrows();
    if n == 0 || log_cov.iter().any(|v| !v.is_finite()) {
        return Vec::new();
    }
    let eig = SymmetricEigen::new(log_cov.clone());
    let Some(top) = (0..n).max_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]))
    else {
        return Vec::new();
    };
    let v = eig.eigenvectors.column(top);
    let lead = (0..n)
        .max_by(|&a, &b| v[a].abs().total_cmp(&v[b].abs()))
        .unwrap_or(0);
    let sign = if v[lead] < 0.0 { -1.0 } else { 1.0 };
    (at.iter().zip(v.iter()))
        .map(|(&k, c)| (fit.params[k].name.clone(), sign * c))
        .collect()
}

/// [`check_joint`] of a single fit of `model` (its `spec`, `data` and `result`).
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::profile::{ProfileOptions, profile};
/// use neolung::fit::verdict::{VerdictOptions, check, verdict};
/// use neolung::fit::{FitSpec, JacobianKind, Noise, fit, pseudo_data, rng};
/// let times: Vec<f64> = (0..=20).map(|i| 0.1 * i as f64).collect();
/// let data = pseudo_data(&Decay, &times, (0.0, 3.0), 0.01, Noise::Additive, &Default::default(), &mut rng(1, 0)).unwrap();
/// let spec = FitSpec::new(&Decay, &[0, 1], JacobianKind::Ad);
/// let r = fit(&Decay, &spec, &data).unwrap();
/// let (po, vo) = (ProfileOptions::default(), VerdictOptions::default());
/// let p = profile(&Decay, &spec, &data, &r, &[0, 1], &po).unwrap();
/// let mut v = verdict(&r, &p, &vo).unwrap();
/// check(&mut v, &Decay, &spec, &data, &r, &po, &vo).unwrap();
/// assert!(v.params.iter().all(|q| q.held.is_none())); // both identifiable: nothing to check
/// ```
pub fn check<Mo: ParametricModel<N>, const N: usize>(
    verdict: &mut Verdict,
    model: &Mo,
    spec: &FitSpec,
    data: &Observations,
    result: &FitResult,
    profile: &ProfileOptions,
    opts: &VerdictOptions,
) -> Result<(), VerdictError> {
    let names: Vec<String> = result.params.iter().map(|p| p.name.clone()).collect();
    let (condition, joint) = as_joint(model, spec, data, names);
    check_joint(verdict, &[condition], &joint, result, profile, opts)
}

/// Checks each combination `verdict` names (a verdict of `result`, the joint fit of
/// `conditions` under `spec`): its parameter held at its estimate, the others re-fitted from
/// theirs, every one of them profiled and classified ([`ParamVerdict::held`]). The checks run
/// in parallel, each deterministic on its own.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::joint::{Condition, JointSpec, fit_joint};
/// use neolung::fit::profile::{ProfileOptions, profile_joint};
/// use neolung::fit::verdict::{VerdictOptions, check_joint, verdict};
/// use neolung::fit::{FitSpec, JacobianKind, Noise, pseudo_data, rng};
/// let times: Vec<f64> = (0..=20).map(|i| 0.1 * i as f64).collect();
/// let a = pseudo_data(&Decay, &times, (0.0, 3.0), 0.01, Noise::Additive, &Default::default(), &mut rng(1, 0)).unwrap();
/// let c = vec![Condition::new("a", &Decay, &a, vec![(0, 0), (1, 1)])];
/// let like = FitSpec::new(&Decay, &[0, 1], JacobianKind::Ad);
/// let spec = JointSpec::new(vec!["k".into(), "y0".into()], vec![2.2, 1.1], &like);
/// let r = fit_joint(&c, &spec).unwrap().result;
/// let (po, vo) = (ProfileOptions::default(), VerdictOptions::default());
/// let mut v = verdict(&r, &profile_joint(&c, &spec, &r, &[0, 1], &po).unwrap(), &vo).unwrap();
/// check_joint(&mut v, &c, &spec, &r, &po, &vo).unwrap();
/// assert!(v.params.iter().all(|q| q.held.is_none()));
/// ```
pub fn check_joint<Mo: ParametricModel<N>, const N: usize>(
    verdict: &mut Verdict,
    conditions: &[Condition<'_, Mo>],
    spec: &JointSpec,
    result: &FitResult,
    profile: &ProfileOptions,
    opts: &VerdictOptions,
) -> Result<(), VerdictError> {
    if result.params.len() != spec.names.len() {
        let why = "a check needs the fit of this specification";
        return Err(FitError::Invalid(why.into()).into());
    }
    let wanted: Vec<(usize, &ParamVerdict, &Combination)> = (verdict.params.iter().enumerate())
        .filter_map(|(at, q)| Some((at, q, q.combination.as_ref()?)))
        .collect();
    let checks = (wanted.par_iter())
        .with_max_len(1)
        .map(|&(at, q, c)| {
            let k = (result.params.iter().position(|p| p.name == q.name))
                .ok_or_else(|| VerdictError::Unknown(q.name.clone()))?;
            Ok((at, held(conditions, spec, result, k, c, profile, opts)?))
        })
        .collect::<Result<Vec<(usize, HeldCheck)>, VerdictError>>()?;
    for (at, h) in checks {
        if let Some(q) = verdict.params.get_mut(at) {
            q.held = Some(h);
        }
    }
    Ok(())
}

/// The re-fit with column `k` held at its estimate, its profiles and the others' classes; a
/// re-fit or profile that fails is said in [`HeldCheck::failed`].
fn held<Mo: ParametricModel<N>, const N: usize>(
    conditions: &[Condition<'_, Mo>],
    spec: &JointSpec,
    result: &FitResult,
    k: usize,
    combination: &Combination,
    profile: &ProfileOptions,
    opts: &VerdictOptions,
) -> Result<HeldCheck, VerdictError> {
    let value = result.params[k].estimate;
    let mut out = HeldCheck {
        held: result.params[k].name.clone(),
        value,
        params: Vec::new(),
        identifiable: true,
        relative_se: None,
        failed: None,
    };
    let reduced = conditions_without(conditions, k, value);
    let mut sub = spec.without(k);
    if sub.names.is_empty() {
        return Ok(out);
    }
    let estimates: Vec<f64> = result.params.iter().map(|p| p.estimate).collect();
    sub.start = without(&estimates, k);
    let all: Vec<usize> = (0..sub.names.len()).collect();
    let refit = refit_conditions(&reduced, &sub)
        .and_then(|r| Ok((profile_joint(&reduced, &sub, &r, &all, profile)?, r)));
    let (profiles, r) = match refit {
        Ok(done) => done,
        Err(e) => {
            (out.identifiable, out.failed) = (false, Some(e.to_string()));
            return Ok(out);
        }
    };
    let v = verdict(&r, &profiles, opts)?;
    out.params = (v.params.iter())
        .map(|q| (q.name.clone(), q.class))
        .collect();
    out.identifiable = r.converged && v.params.iter().all(|q| q.class == Class::Identifiable);
    out.relative_se = (combination.terms.get(1)).and_then(|(partner, b)| {
        let q = r.params.iter().find(|p| &p.name == partner)?;
        let rel = b.abs() * q.std_error / q.estimate.abs();
        rel.is_finite().then_some(rel)
    });
    if !r.converged {
        out.failed = Some(format!("the re-fit did not converge: {}", r.status.name()));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doc_models::Decay;
    use crate::fit::profile::ProfilePoint;
    use crate::fit::{FitSpec, JacobianKind, Noise, fit, pseudo_data, rng};

    /// A real fit of the decay (k, y0), whose profiles the tests replace.
    fn decay_fit() -> FitResult {
        let times: Vec<f64> = (0..=20).map(|i| 0.1 * i as f64).collect();
        let opts = Default::default();
        let data = pseudo_data(
            &Decay,
            &times,
            (0.0, 3.0),
            0.01,
            Noise::Additive,
            &opts,
            &mut rng(1, 0),
        );
        let spec = FitSpec::new(&Decay, &[0, 1], JacobianKind::Ad);
        fit(&Decay, &spec, &data.unwrap()).unwrap()
    }

    /// A profile of `k` whose path keeps k · y0^b constant, open or closed at each end.
    fn path(b: f64, ends: [Option<f64>; 2]) -> Profile {
        let points = (0..9)
            .map(|i| {
                let k = 1.5 + 0.125 * f64::from(i);
                ProfilePoint {
                    value: k,
                    cost: 0.0,
                    others: vec![(4.0 / k).powf(1.0 / b)],
                }
            })
            .collect();
        let end = |e: Option<f64>| {
            if e.is_some() {
                SideEnd::Crossed
            } else {
                SideEnd::Bound
            }
        };
        Profile {
            name: "k".into(),
            estimate: 2.0,
            profile_low: ends[0],
            profile_high: ends[1],
            ends: [end(ends[0]), end(ends[1])],
            points,
            others: vec!["y0".into()],
            better: None,
            threshold: CHI2_1_95,
        }
    }

    #[test]
    fn a_simultaneous_threshold_widens_profile_and_wald_alike() {
        let times: Vec<f64> = (0..=40).map(|i| 0.05 * i as f64).collect();
        let data = pseudo_data(
            &Decay,
            &times,
            (0.0, 3.0),
            0.005,
            Noise::Additive,
            &Default::default(),
            &mut rng(3, 0),
        )
        .unwrap();
        let spec = FitSpec::new(&Decay, &[0, 1], JacobianKind::Ad);
        let r = fit(&Decay, &spec, &data).unwrap();
        let opts = VerdictOptions::default();
        let at = |po: &ProfileOptions| {
            let p = crate::fit::profile::profile(&Decay, &spec, &data, &r, &[0, 1], po).unwrap();
            verdict(&r, &p, &opts).unwrap()
        };
        let (one, both) = (
            at(&ProfileOptions::default()),
            at(&ProfileOptions::simultaneous()),
        );
        // χ²₂,₀.₉₅ = −2 ln 0.05: a nearly quadratic cost widens every interval by √(5.99/3.84).
        let widen = (-2.0 * 0.05f64.ln() / CHI2_1_95).sqrt();
        for (a, b) in one.params.iter().zip(&both.params) {
            let width = |v: &ParamVerdict| v.profile_high.unwrap() - v.profile_low.unwrap();
            assert!(
                (width(b) / width(a) / widen - 1.0).abs() < 0.02,
                "{}",
                a.name
            );
            let wald = |v: &ParamVerdict| v.wald_high - v.wald_low;
            assert!(
                (wald(b) / wald(a) / widen - 1.0).abs() < 1e-12,
                "{}",
                a.name
            );
            // Both at one level, the two agree as closely as before.
            let (ra, rb) = (a.wald_over_profile.unwrap(), b.wald_over_profile.unwrap());
            assert!((rb / ra - 1.0).abs() < 0.02, "{}: {ra} {rb}", a.name);
        }
    }

    #[test]
    fn the_class_follows_the_profile_intervals_ends_and_width() {
        let f = decay_fit();
        let opts = VerdictOptions::default();
        let class = |ends| verdict(&f, &[path(0.5, ends)], &opts).unwrap().params[0].class;
        assert_eq!(class([Some(1.9), Some(2.1)]), Class::Identifiable);
        assert_eq!(class([Some(1.9), None]), Class::OneSided);
        assert_eq!(class([None, Some(2.1)]), Class::OneSided);
        assert_eq!(class([None, None]), Class::NonIdentifiable);
        // Closed, but wider than ±20 % of the estimate 2: not identifiable, and said why.
        assert_eq!(class([Some(0.5), Some(3.0)]), Class::NonIdentifiable);
        let v = verdict(&f, &[path(0.5, [Some(0.5), Some(3.0)])], &opts).unwrap();
        assert!(
            v.params[0]
                .notes
                .iter()
                .any(|n| n.contains("% of the estimate wide, more than the 40 % allowed"))
        );
    }

    #[test]
    fn the_combination_is_the_power_law_the_path_keeps_constant() {
        let f = decay_fit();
        for b in [0.5, -2.0, 3.0] {
            let v = verdict(&f, &[path(b, [None, None])], &VerdictOptions::default()).unwrap();
            let c = v.params[0].combination.as_ref().unwrap();
            assert_eq!(c.terms[0], ("k".to_string(), 1.0));
            assert_eq!(c.terms[1].0, "y0");
            assert!((c.terms[1].1 - b).abs() < 1e-9, "{b}: {:?}", c.terms);
            assert!((c.fit_r2 - 1.0).abs() < 1e-12);
            // Its Wald relative SE from the fit's covariance of log k and log y0.
            let rel = |i: usize| f.params[i].std_error / f.params[i].estimate.abs();
            let (sk, sy, r) = (rel(0), rel(1), f.correlation[0][1]);
            let expected = (sk * sk + b * b * sy * sy + 2.0 * b * r * sk * sy).sqrt();
            let got = c.relative_se.unwrap();
            assert!((got - expected).abs() < 1e-12 * expected.max(1.0));
        }
    }

    #[test]
    fn the_weakest_direction_is_the_covariances_largest_axis() {
        let f = decay_fit();
        let mut y0 = path(1.0, [None, None]);
        (y0.name, y0.others) = ("y0".into(), vec!["k".into()]);
        let v = verdict(
            &f,
            &[path(1.0, [None, None]), y0],
            &VerdictOptions::default(),
        )
        .unwrap();
        let w = &v.weakest;
        assert_eq!((w.len(), w[0].0.as_str()), (2, "k"));
        assert!((w[0].1.hypot(w[1].1) - 1.0).abs() < 1e-12);
        // The largest eigenvalue of the 2 × 2 log-covariance, checked in closed form.
        let c = log_covariance(&f, &[0, 1]);
        let (a, b, d) = (c[(0, 0)], c[(0, 1)], c[(1, 1)]);
        let top = 0.5 * (a + d) + (0.25 * (a - d).powi(2) + b * b).sqrt();
        let (x, y) = (w[0].1, w[1].1);
        let rayleigh = a * x * x + 2.0 * b * x * y + d * y * y;
        assert!((rayleigh - top).abs() < 1e-10 * top);
    }

    #[test]
    fn a_profile_of_a_parameter_not_fitted_is_refused() {
        let f = decay_fit();
        let mut p = path(1.0, [None, None]);
        p.name = "z".into();
        assert_eq!(
            verdict(&f, &[p], &VerdictOptions::default()),
            Err(VerdictError::Unknown("z".into()))
        );
    }
}

/// A decay whose rate is a product the data fix while its factors stay unknown.
#[cfg(test)]
mod held_tests {
    use super::*;
    use crate::fit::profile::profile;
    use crate::fit::{FitSpec, JacobianKind, Noise, fit, pseudo_data, rng};
    use crate::model::{ModelError, fixed_length};
    use crate::ode::{RhsError, Side};
    use crate::scalar::Scalar;

    /// y' = −(a·b²)·y, y(0) = y0 (a, b, y0): only a·b² and y0 are identifiable.
    struct Product;

    impl ParametricModel<1> for Product {
        type Constants<D: Scalar> = [D; 3];
        fn parameter_names(&self) -> Vec<String> {
            vec!["a".into(), "b".into(), "y0".into()]
        }
        fn parameter_values(&self) -> Vec<f64> {
            vec![0.5, 2.0, 1.0]
        }
        fn constants<D: Scalar>(&self, p: &[D]) -> Result<[D; 3], ModelError> {
            fixed_length(p)
        }
        fn map_constants<D: Scalar, E: Scalar>(c: &[D; 3], f: impl Fn(D) -> E) -> [E; 3] {
            c.map(f)
        }
        fn initial_state<D: Scalar>(&self, c: &[D; 3]) -> [D; 1] {
            [c[2]]
        }
        fn rhs<D: Scalar>(
            &self,
            c: &[D; 3],
            _: f64,
            y: &[D; 1],
            _: Side,
        ) -> Result<[D; 1], RhsError> {
            Ok([-(c[0] * c[1] * c[1]) * y[0]])
        }
        fn observable_names(&self) -> Vec<String> {
            vec!["y".into()]
        }
        fn observables<D: Scalar>(
            &self,
            _: &[D; 3],
            _: f64,
            y: &[D; 1],
        ) -> Result<Vec<D>, ModelError> {
            Ok(vec![y[0]])
        }
    }

    #[test]
    fn holding_a_factor_of_the_product_leaves_the_rest_identifiable() {
        let times: Vec<f64> = (0..=40).map(|i| 0.05 * f64::from(i)).collect();
        let data = pseudo_data(
            &Product,
            &times,
            (0.0, 3.0),
            0.01,
            Noise::Additive,
            &Default::default(),
            &mut rng(3, 0),
        )
        .unwrap();
        let mut spec = FitSpec::new(&Product, &[0, 1, 2], JacobianKind::Ad);
        spec.start = vec![0.6, 1.8, 1.05];
        spec.set_bounds_from_start();
        let r = fit(&Product, &spec, &data).unwrap();
        let (po, vo) = (ProfileOptions::default(), VerdictOptions::default());
        let p = profile(&Product, &spec, &data, &r, &[0, 1, 2], &po).unwrap();
        let mut v = verdict(&r, &p, &vo).unwrap();
        let a = &v.params[0];
        assert_eq!(a.class, Class::NonIdentifiable, "{a:?}");
        // Along a's path a·b² stays put: the power law a · b^2.
        let c = a.combination.as_ref().unwrap();
        assert_eq!(c.terms[1].0, "b");
        assert!((c.terms[1].1 - 2.0).abs() < 0.02, "{:?}", c.terms);
        assert_eq!(v.params[2].class, Class::Identifiable);
        check(&mut v, &Product, &spec, &data, &r, &po, &vo).unwrap();
        let h = v.params[0].held.as_ref().unwrap();
        assert_eq!(h.held, "a");
        assert!(h.identifiable && h.failed.is_none(), "{h:?}");
        // Independently: the rate fitted as one parameter, y' = −c·y with b held at 1 (c = a),
        // has the relative SE the held re-fit claims for a·b².
        let mut one = FitSpec::new(&Product, &[0, 2], JacobianKind::Ad);
        one.fixed = vec![(1, 1.0)];
        one.start = vec![2.2, 1.05];
        one.set_bounds_from_start();
        let rate = fit(&Product, &one, &data).unwrap();
        let expected = rate.params[0].std_error / rate.params[0].estimate;
        let got = h.relative_se.unwrap();
        assert!(
            (got - expected).abs() < 0.02 * expected,
            "{got} vs {expected}"
        );
    }
}
