//! The identifiability verdict of a fit of a catalogued model ([`identifiability`]): each
//! parameter classified from its profile, each named combination checked
//! ([`fit::verdict`](crate::fit::verdict)), and what would make the rest identifiable
//! ([`remedies`]): the design criteria ([`super::design`]) of the fit's own experiment and of
//! that experiment with one addition each (the volume recorded, a second condition, five times
//! the breaths, twice the sampling rate), at the fit's estimates and with its residual SD as
//! the noise.
//!
//! ```
//! use neolung::fit::Noise;
//! use neolung::models::catalogue::Catalogued;
//! use neolung::models::fitting::{FitData, fit};
//! use neolung::models::lung::LungModel;
//! use neolung::models::verdict::remedies;
//! let m = LungModel::scenario("high-none").unwrap();
//! let p = LungModel::table().parse_list("gamma,k,Rum,Rumult,Amus,dw").unwrap();
//! let data = FitData::Pseudo { level: 0.02, noise: Noise::Additive };
//! let f = fit(&m, &p, &data, &Default::default()).unwrap();
//! let r = remedies(&m, "high-none", &f, &["gamma".into(), "k".into()]).unwrap();
//! assert!(!r.current.fixes); // the fit's own window leaves γ and k apart
//! assert!(r.additions.iter().any(|a| a.name == "+ high-cpap" && a.fixes));
//! ```

use super::analysis::AnalysisError;
use super::catalogue::Catalogued;
use super::conditions::column_name;
use super::design::{CandidatesError, Design, DesignCondition, DesignResult, Sampling, predict};
use super::fitting::{self, Fitted};
use crate::fit::profile::{Profile, ProfileOptions};
use crate::fit::verdict::{Class, Verdict, VerdictError, VerdictOptions, verdict};
use crate::model::{Dispatch, StateCount};
use rayon::prelude::*;
use serde::Serialize;

/// A fit's verdict and, where a parameter is not identifiable, what would fix it.
///
/// ```
/// use neolung::fit::verdict::Verdict;
/// use neolung::models::verdict::Identifiability;
/// let v = Verdict { params: vec![], weakest: vec![], threshold: 3.84 };
/// let i = Identifiability { verdict: v, remedies: None };
/// assert_eq!(serde_json::to_value(&i).unwrap()["params"], serde_json::json!([]));
/// ```
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Identifiability {
    /// The classes, combinations, checks and weakest direction.
    #[serde(flatten)]
    pub verdict: Verdict,
    /// The design criteria of the fit's experiment and its additions; `None` where every
    /// parameter is identifiable.
    pub remedies: Option<Remedies>,
}

/// Why a fit's verdict could not be given.
///
/// ```
/// use neolung::fit::verdict::VerdictError;
/// use neolung::models::verdict::IdentifiabilityError;
/// let e = IdentifiabilityError::from(VerdictError::Width(0.0));
/// assert!(e.to_string().contains("must be > 0"));
/// ```
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum IdentifiabilityError {
    /// The verdict itself.
    #[error(transparent)]
    Verdict(#[from] VerdictError),
    /// A check's re-fit could not be set up.
    #[error(transparent)]
    Analysis(#[from] AnalysisError),
    /// What would fix it could not be predicted.
    #[error("what would fix it: {0}")]
    Remedies(#[from] CandidatesError),
}

/// The verdict of the fit `fitted` of `model` (scenario `scenario`) from `profiles` of its
/// parameters: the classes ([`verdict`]), each combination checked
/// ([`fitting::check`]), and for the parameters not identifiable the [`remedies`].
///
/// ```
/// use neolung::fit::Noise;
/// use neolung::fit::profile::ProfileOptions;
/// use neolung::fit::verdict::VerdictOptions;
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::fitting::{FitData, fit, profile};
/// use neolung::models::foster::Foster;
/// use neolung::models::verdict::identifiability;
/// let m = Foster::scenario("treated-cpap0").unwrap();
/// let p = Foster::table().parse_list("Amus,k").unwrap();
/// let data = FitData::Pseudo { level: 0.01, noise: Noise::Additive };
/// let f = fit(&m, &p, &data, &Default::default()).unwrap();
/// let profiles = profile(&m, &f, &[], &ProfileOptions::default()).unwrap();
/// let v = identifiability(&m, "treated-cpap0", &f, &profiles, &VerdictOptions::default()).unwrap();
/// assert_eq!(v.verdict.params.len(), 2);
/// ```
pub fn identifiability<M: Catalogued<N>, const N: usize>(
    model: &M,
    scenario: &str,
    fitted: &Fitted,
    profiles: &[Profile],
    opts: &VerdictOptions,
) -> Result<Identifiability, IdentifiabilityError>
where
    StateCount<N>: Dispatch,
{
    let mut v = verdict(&fitted.result, profiles, opts)?;
    // The checks profile at the verdict's own threshold (pointwise or simultaneous).
    let at = ProfileOptions {
        threshold: v.threshold,
        ..ProfileOptions::default()
    };
    fitting::check(model, fitted, &mut v, &at, opts)?;
    let targets: Vec<String> = (v.params.iter())
        .filter(|p| p.class != Class::Identifiable)
        .map(|p| p.name.clone())
        .collect();
    let remedies = match targets.is_empty() {
        true => None,
        false => Some(remedies(model, scenario, fitted, &targets)?),
    };
    Ok(Identifiability {
        verdict: v,
        remedies,
    })
}

/// The relative SE at or below which a parameter counts as practically identifiable: 10 %, as
/// in the report's design section.
///
/// ```
/// assert_eq!(neolung::models::verdict::PRACTICAL, 0.1);
/// ```
pub const PRACTICAL: f64 = 0.1;

/// What an addition adds to the fit's experiment.
///
/// ```
/// use neolung::models::verdict::Addition;
/// assert_ne!(Addition::Volume, Addition::Rate);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum Addition {
    /// None: the fit's own experiment.
    None,
    /// The volume recorded beside the signals fitted.
    Volume,
    /// A second condition (another scenario of the same infant: the fit's shared estimates).
    Condition,
    /// Five times the breaths.
    Breaths,
    /// Twice the sampling rate.
    Rate,
}

/// One experiment's predicted precision of the fit's parameters.
///
/// ```
/// use neolung::models::verdict::{Addition, Remedy};
/// let r = Remedy { name: "volume recorded".into(), addition: Addition::Volume, relative_se: vec![("k".into(), Some(0.05))], fixes: true };
/// assert!(r.fixes);
/// ```
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Remedy {
    /// What it is, in words.
    pub name: String,
    /// Its kind.
    pub addition: Addition,
    /// The fit's parameters' predicted relative SEs (√diag F⁻¹), in the fit's order; `None`
    /// where the information is singular.
    pub relative_se: Vec<(String, Option<f64>)>,
    /// Whether every target's predicted relative SE is at most [`PRACTICAL`].
    pub fixes: bool,
}

/// The fit's experiment and its additions.
///
/// ```
/// use neolung::models::verdict::{Addition, Remedies, Remedy};
/// let none = Remedy { name: "as fitted".into(), addition: Addition::None, relative_se: vec![], fixes: true };
/// let r = Remedies { targets: vec![], noise: 0.02, current: none, additions: vec![] };
/// assert!(r.additions.is_empty());
/// ```
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Remedies {
    /// The parameters to make identifiable.
    pub targets: Vec<String>,
    /// The noise level assumed: the fit's residual SD, a fraction of each output's max |y|.
    pub noise: f64,
    /// The fit's own experiment.
    pub current: Remedy,
    /// Each addition, in the order volume, conditions, breaths, rate.
    pub additions: Vec<Remedy>,
}

/// The design criteria of the fit `fitted` of `model` (scenario `scenario`, the fit's
/// observables, window, sampling and residual SD) and of it with each addition, predicting
/// whether `targets` (fitted parameters) reach [`PRACTICAL`]. The second conditions are the
/// model's other scenarios with the fit's shared estimates (the same infant there); the model's
/// per-condition parameters ([`Catalogued::DESIGN_PARAMS`]) get their own column in each.
/// The designs are predicted in parallel.
///
/// ```
/// use neolung::fit::Noise;
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::fitting::{FitData, fit};
/// use neolung::models::foster::Foster;
/// use neolung::models::verdict::{Addition, remedies};
/// let m = Foster::scenario("treated-cpap0").unwrap();
/// let p = Foster::table().parse_list("Amus,k").unwrap();
/// let data = FitData::Pseudo { level: 0.01, noise: Noise::Additive };
/// let f = fit(&m, &p, &data, &Default::default()).unwrap();
/// let r = remedies(&m, "treated-cpap0", &f, &["k".into()]).unwrap();
/// let rate = r.additions.iter().find(|a| a.addition == Addition::Rate).unwrap();
/// // Twice the samples of white noise: the SE over √2.
/// let (a, b) = (r.current.relative_se[1].1.unwrap(), rate.relative_se[1].1.unwrap());
/// assert!((a / b - 2f64.sqrt()).abs() < 0.05);
/// ```
pub fn remedies<M: Catalogued<N>, const N: usize>(
    model: &M,
    scenario: &str,
    fitted: &Fitted,
    targets: &[String],
) -> Result<Remedies, CandidatesError> {
    let base = Base::<M, N>::of(model, scenario, fitted)?;
    let mut designs = vec![(Addition::None, base.design("as fitted", vec![]))];
    if let Some(v) = M::RECORDABLE.iter().position(|r| *r == "volume")
        && !base.observed.contains(&v)
    {
        let mut d = base.design("volume recorded", vec![]);
        (d.observed, d.observables) = with_observable::<M, N>(&base.observed, v);
        designs.push((Addition::Volume, d));
    }
    for s in M::table().scenarios().iter().filter(|s| s.name != scenario) {
        let (second, own) = base.second(scenario, s.name)?;
        let mut d = base.design(&format!("+ {}", s.name), vec![second]);
        d.shared.retain(|p| !own.contains(p));
        d.per_condition.extend(own);
        designs.push((Addition::Condition, d));
    }
    let breaths = base.breaths();
    let mut more = base.design(&format!("5 × the breaths ({:.0})", 5.0 * breaths), vec![]);
    (more.sampling.breaths, more.sampling.end) = (Some(5.0 * breaths), None);
    designs.push((Addition::Breaths, more));
    let rate = 2.0 / base.sampling.sample_interval;
    let mut faster = base.design(&format!("2 × the sampling rate ({rate:.0} Hz)"), vec![]);
    faster.sampling.sample_interval /= 2.0;
    designs.push((Addition::Rate, faster));
    let mut predicted = (designs.par_iter())
        .with_max_len(1)
        .map(|(addition, d)| Ok(base.remedy(*addition, &predict(d)?, targets)))
        .collect::<Result<Vec<Remedy>, CandidatesError>>()?
        .into_iter();
    let current = predicted.next().ok_or_else(|| CandidatesError::Invalid {
        file: "the fit".into(),
        message: "no design to predict".into(),
    })?;
    Ok(Remedies {
        targets: targets.to_vec(),
        noise: base.noise,
        current,
        additions: predicted.collect(),
    })
}

/// The observables with recordable signal `v` added, in the model's order.
fn with_observable<M: Catalogued<N>, const N: usize>(
    observed: &[usize],
    v: usize,
) -> (Vec<usize>, Vec<String>) {
    let mut at = observed.to_vec();
    at.push(v);
    at.sort_unstable();
    let names = recordable_names::<M, N>(&at);
    (at, names)
}

/// The names of recordable signals at positions `at`.
fn recordable_names<M: Catalogued<N>, const N: usize>(at: &[usize]) -> Vec<String> {
    (at.iter())
        .filter_map(|&i| M::RECORDABLE.get(i).map(|n| n.to_string()))
        .collect()
}

/// A second condition and the shared parameters it sets apart (position, name).
type Second<M> = (DesignCondition<M>, Vec<(usize, String)>);

/// The fit's experiment as a design.
struct Base<M, const N: usize> {
    condition: DesignCondition<M>,
    fitted: Vec<(usize, String)>,
    per_condition: Vec<(usize, String)>,
    shared: Vec<(usize, String)>,
    estimates: Vec<f64>,
    observed: Vec<usize>,
    sampling: Sampling,
    noise: f64,
}

impl<M: Catalogued<N>, const N: usize> Base<M, N> {
    /// The fit's condition at its estimates, observing what it fitted, sampled as its data.
    fn of(model: &M, scenario: &str, fitted: &Fitted) -> Result<Base<M, N>, CandidatesError> {
        let invalid = |message: String| CandidatesError::Invalid {
            file: "the fit".into(),
            message,
        };
        let t = &fitted.data.t;
        let (Some(&first), Some(&second), Some(&last)) = (t.first(), t.get(1), t.last()) else {
            return Err(invalid(
                "fewer than two samples: no sampling to predict".into(),
            ));
        };
        let noise = fitted.result.sigma;
        if !(noise.is_finite() && noise > 0.0 && noise < 1.0) {
            return Err(invalid(format!(
                "the fit's residual SD {noise} is no noise level in (0, 1) to predict with"
            )));
        }
        let names = M::table().names();
        let estimates: Vec<f64> = fitted.result.params.iter().map(|p| p.estimate).collect();
        // The table's values lead the model's parameter vector (the lung's P_el(0) and
        // breathing come after them).
        let mut values = model.parameter_values();
        values.truncate(names.len());
        for (&i, v) in fitted.spec.fitted.iter().zip(&estimates) {
            if let Some(slot) = values.get_mut(i) {
                *slot = *v;
            }
        }
        let at_estimates =
            M::condition(scenario, values, None)?.with_initial_pel(model.initial_pel())?;
        let own = M::DESIGN_PARAMS.map_or(&[][..], |(_, o)| o);
        let named: Vec<(usize, String)> = (fitted.spec.fitted.iter())
            .map(|&i| (i, names.get(i).cloned().unwrap_or_default()))
            .collect();
        let (per_condition, shared) = named
            .iter()
            .cloned()
            .partition(|(_, n)| own.contains(&n.as_str()));
        let dt = second - first;
        Ok(Base {
            condition: DesignCondition {
                id: scenario.to_string(),
                scenario: scenario.to_string(),
                model: at_estimates.recording(),
            },
            fitted: named,
            per_condition,
            shared,
            estimates,
            observed: (fitted.observes.clone())
                .unwrap_or_else(|| (0..fitted.data.y.len()).collect()),
            sampling: Sampling {
                sample_interval: dt,
                start: first,
                end: Some(last + dt),
                breaths: None,
            },
            noise,
        })
    }

    /// The breaths the fit's window holds.
    fn breaths(&self) -> f64 {
        let end = self.sampling.end.unwrap_or(self.sampling.start);
        (end - self.sampling.start) / self.condition.model.period()
    }

    /// Scenario `name` of the same infant as the fit's `scenario`: its values with the fit's
    /// shared estimates, and the shared parameters the two scenarios set apart (grunting's
    /// tenfold R_u,mult) at the estimate times the scenarios' ratio, each its own column then.
    fn second(&self, scenario: &str, name: &str) -> Result<Second<M>, CandidatesError> {
        let table = M::table();
        let (from, mut values) = (
            table.scenario_values(scenario)?,
            table.scenario_values(name)?,
        );
        let mut own = Vec::new();
        for ((i, n), v) in self.fitted.iter().zip(&self.estimates) {
            let (Some(a), Some(slot)) = (from.get(*i), values.get_mut(*i)) else {
                continue;
            };
            if !self.shared.iter().any(|(k, _)| k == i) {
                continue;
            }
            if (*slot - a).abs() > 1e-12 * a.abs() && *a != 0.0 {
                *slot *= v / a;
                own.push((*i, n.clone()));
            } else {
                *slot = *v;
            }
        }
        let condition = DesignCondition {
            id: name.to_string(),
            scenario: name.to_string(),
            model: M::condition(name, values, None)?.recording(),
        };
        Ok((condition, own))
    }

    /// The fit's experiment, named `name`, with the conditions `more` after its own.
    fn design(&self, name: &str, more: Vec<DesignCondition<M>>) -> Design<M> {
        let mut conditions = vec![self.condition.clone()];
        conditions.extend(more);
        let (observed, observables) = (
            self.observed.clone(),
            recordable_names::<M, N>(&self.observed),
        );
        Design {
            name: name.to_string(),
            conditions,
            observables,
            observed,
            sampling: self.sampling.clone(),
            noise: self.noise,
            shared: self.shared.clone(),
            per_condition: self.per_condition.clone(),
            prior: None,
        }
    }

    /// A design's prediction for the fit's parameters (the fit's own condition's columns).
    fn remedy(&self, addition: Addition, d: &DesignResult, targets: &[String]) -> Remedy {
        let se_of = |name: &str| {
            let own = column_name(name, &self.condition.id);
            let k = (d.params.iter()).position(|c| c == name || *c == own)?;
            d.criteria.relative_se.get(k).copied().flatten()
        };
        let relative_se: Vec<(String, Option<f64>)> = (self.fitted.iter())
            .map(|(_, n)| (n.clone(), se_of(n)))
            .collect();
        let fixes = targets.iter().all(|t| {
            (relative_se.iter()).any(|(n, se)| n == t && se.is_some_and(|s| s <= PRACTICAL))
        });
        Remedy {
            name: d.name.clone(),
            addition,
            relative_se,
            fixes,
        }
    }
}
