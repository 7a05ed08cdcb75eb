//! The analyses the command line, the report and the Python package run on any model of the
//! catalogue ([`Catalogued`]), written once: exact sensitivities of any number of parameters on
//! the model's analysis window, their ranking and SVD/QR subset, the same for every scenario
//! with the paper's combination, fits to pseudo-data or a recording, and a global screening of
//! the breath quantities over a box.
//!
//! ```
//! use neolung::models::analysis::{analyse, identify};
//! use neolung::models::foster::Foster;
//! use neolung::models::catalogue::Catalogued;
//! use neolung::ode::Options;
//! use neolung::sens::Method;
//! let m = Foster::scenario("treated-cpap0").unwrap();
//! let wrt = Foster::table().parse_list("Amus,k,TLC").unwrap();
//! let a = analyse(&m, &wrt, &Method::Ad, &Options::default()).unwrap();
//! assert_eq!(a.analysis.numerical_rank, 3);
//! ```

use super::catalogue::{Catalogued, ScreeningError};
use super::table::ScenarioDef;
use crate::data::{DataError, Needs, Observed, Recording};
use crate::fit::profile::{Profile, ProfileOptions};
use crate::fit::{self, FitError, FitResult, FitSpec, JacobianKind, Noise, Observations};
use crate::gsa::{self, GsaError, Plan, Results};
use crate::ident::{self, Analysis, Combined, IdentError};
use crate::model::{Dispatch, MAX_DIRECTIONS, ModelError, Observing, StateCount};
use crate::ode::Options;
use crate::sens::{Method, SensError, Sensitivities, banded};
use rand_distr::{Distribution, Uniform};
use std::sync::atomic::AtomicBool;

/// A screening's box (see [`bounds`](super::bounds)).
pub use super::bounds::Bounds;

/// Why an analysis of a catalogued model failed.
///
/// ```
/// use neolung::models::analysis::{AnalysisError, analyse};
/// use neolung::models::foster::Foster;
/// use neolung::sens::Method;
/// let m = Foster::scenario("treated-cpap0").unwrap();
/// let e = analyse(&m, &[], &Method::Ad, &Default::default()).unwrap_err();
/// assert!(matches!(e, AnalysisError::Sens(_))); // no parameters to differentiate
/// ```
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    /// The model refused a value or a name.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The sensitivities could not be computed.
    #[error(transparent)]
    Sens(#[from] SensError),
    /// Ŝ could not be analysed.
    #[error(transparent)]
    Ident(#[from] IdentError),
    /// The fit could not run.
    #[error(transparent)]
    Fit(#[from] FitError),
    /// The screening could not run.
    #[error(transparent)]
    Gsa(#[from] GsaError),
    /// The screening's quantities could not be set up.
    #[error(transparent)]
    Screening(#[from] ScreeningError),
}

pub use super::catalogue::{ANALYSIS_STEP, SCREENED_BREATH, analysis_times};

/// Sensitivities at the model's [`sensitivity_times`](Catalogued::sensitivity_times) (every
/// [`ANALYSIS_STEP`] to its window's end) by `method`: exact beyond one dual solve's directions
/// too, replayed along the real solve 20 at a time.
///
/// ```
/// use neolung::models::analysis::sensitivities;
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::taa::Taa;
/// use neolung::sens::Method;
/// let m = Taa::scenario("baseline").unwrap();
/// let all = Taa::table().analysed(); // 28: more than one dual solve carries
/// let s = sensitivities(&m, &all, &Method::Ad, &Default::default()).unwrap();
/// assert_eq!((s.params.len(), s.outputs.len()), (28, 4));
/// ```
pub fn sensitivities<M: Catalogued<N>, const N: usize>(
    model: &M,
    wrt: &[usize],
    method: &Method,
    opts: &Options,
) -> Result<Sensitivities, SensError> {
    let times = model.sensitivity_times();
    match method {
        Method::Ad if wrt.len() > MAX_DIRECTIONS => {
            banded::sensitivities_at(model, &model.parameter_values(), wrt, &times, opts)
        }
        m => m.sensitivities(model, wrt, &times, opts),
    }
}

/// The sensitivities and the analysis of their Ŝ on the model's window.
///
/// ```
/// use neolung::models::analysis::analyse;
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::foster::Foster;
/// use neolung::sens::Method;
/// let m = Foster::scenario("deficient-cpap4").unwrap();
/// let a = analyse(&m, &Foster::table().parse_list("cF,dF").unwrap(), &Method::Ad, &Default::default()).unwrap();
/// assert_eq!((a.sens.params.len(), a.analysis.composite.len()), (2, 2));
/// ```
#[derive(Clone, Debug)]
pub struct Analysed {
    /// The sensitivities.
    pub sens: Sensitivities,
    /// Ŝ: the scaled sensitivities on the model's window, a block of rows per output.
    pub matrix: nalgebra::DMatrix<f64>,
    /// Ranking and SVD/QR subset of Ŝ.
    pub analysis: Analysis,
}

/// Ranking and subset selection of `wrt` (positions) for one model instance.
///
/// ```
/// use neolung::models::analysis::analyse;
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::taa::Taa;
/// use neolung::sens::Method;
/// let m = Taa::scenario("preterm").unwrap();
/// let a = analyse(&m, &Taa::table().parse_list("Amus,Pfrac,mrc").unwrap(), &Method::Ad, &Default::default()).unwrap();
/// assert_eq!(a.analysis.numerical_rank, 3);
/// ```
pub fn analyse<M: Catalogued<N>, const N: usize>(
    model: &M,
    wrt: &[usize],
    method: &Method,
    opts: &Options,
) -> Result<Analysed, AnalysisError> {
    let sens = sensitivities(model, wrt, method, opts)?;
    let matrix = sens.scaled_matrix(model.window())?;
    let analysis = ident::analyse(&matrix, ident::ETA)?;
    Ok(Analysed {
        sens,
        matrix,
        analysis,
    })
}

/// Every scenario's analysis of all analysed parameters, and their combination.
///
/// ```
/// use neolung::models::analysis::identify;
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::foster::Foster;
/// use neolung::sens::Method;
/// let all = Foster::table().scenario_list("all").unwrap();
/// let r = identify::<Foster, 4>(&all, &Method::Ad, &Default::default(), &|| {}).unwrap();
/// assert!(r.combined.estimated.iter().all(|j| r.combined.sensitive.contains(j)));
/// ```
#[derive(Clone, Debug)]
pub struct Identified {
    /// The analysed parameters' names, the columns of every analysis.
    pub params: Vec<String>,
    /// Per scenario.
    pub scenarios: Vec<(&'static ScenarioDef, Analysed)>,
    /// The paper's combination: μ_sens before the largest gap, the subset chosen in all
    /// scenarios or all but one.
    pub combined: Combined,
}

/// Why a scenario's analysis failed, naming the scenario.
///
/// ```
/// use neolung::models::analysis::{ScenarioFailed, identify};
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::foster::Foster;
/// use neolung::ode::Options;
/// use neolung::sens::Method;
/// let one = Foster::table().scenario_list("treated-cpap0").unwrap();
/// let few_steps = Options { max_steps: 10, ..Options::default() };
/// let e: ScenarioFailed = identify::<Foster, 4>(&one, &Method::Ad, &few_steps, &|| {}).unwrap_err();
/// assert!(e.to_string().starts_with("treated-cpap0: "));
/// ```
#[derive(Debug, thiserror::Error)]
#[error("{scenario}: {source}")]
pub struct ScenarioFailed {
    /// The scenario.
    pub scenario: String,
    /// Why.
    #[source]
    pub source: AnalysisError,
}

/// [`analyse`] of the model's analysed parameters
/// ([`sensitivity_params`](Catalogued::sensitivity_params) `all`) for each of `scenarios` at its
/// own values and start, and the paper's combination. `tick` is called after each scenario.
///
/// ```
/// use neolung::models::analysis::identify;
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::foster::Foster;
/// use neolung::ode::Options;
/// use neolung::sens::Method;
/// let all = Foster::table().scenario_list("all").unwrap();
/// let r = identify::<Foster, 4>(&all, &Method::Ad, &Options::default(), &|| {}).unwrap();
/// assert_eq!((r.scenarios.len(), r.params.len()), (10, 22));
/// ```
pub fn identify<M: Catalogued<N>, const N: usize>(
    scenarios: &[&'static ScenarioDef],
    method: &Method,
    opts: &Options,
    tick: &dyn Fn(),
) -> Result<Identified, ScenarioFailed> {
    let failed = |s: &'static ScenarioDef| {
        move |e: AnalysisError| ScenarioFailed {
            scenario: s.name.to_string(),
            source: e,
        }
    };
    let mut per = Vec::new();
    let mut params = Vec::new();
    for &s in scenarios {
        let run = || -> Result<Analysed, AnalysisError> {
            let wrt = M::sensitivity_params("all")?;
            analyse(&M::scenario(s.name)?, &wrt, method, opts)
        };
        let a = run().map_err(failed(s))?;
        params.clone_from(&a.sens.params);
        per.push((s, a));
        tick();
    }
    let analyses: Vec<Analysis> = per.iter().map(|(_, a)| a.analysis.clone()).collect();
    Ok(Identified {
        params,
        combined: ident::combine(&analyses),
        scenarios: per,
    })
}

/// Where a fit starts.
///
/// ```
/// use neolung::models::analysis::Start;
/// assert_ne!(Start::Nominal, Start::Perturbed(1));
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Start {
    /// At the model's values.
    Nominal,
    /// Each value × U(0.5, 1.5), drawn from the seed's stream 1.
    Perturbed(u64),
}

/// The data of a fit: pseudo-data (noise level, scaling and seed) or observations.
///
/// ```
/// use neolung::fit::Noise;
/// use neolung::models::analysis::FitData;
/// let d = FitData::Pseudo { level: 0.01, noise: Noise::Additive, seed: 7 };
/// assert!(matches!(d, FitData::Pseudo { seed: 7, .. }));
/// ```
#[derive(Clone, Debug)]
pub enum FitData {
    /// The model's own outputs on its window with noise (the seed's stream 0).
    Pseudo {
        /// The noise level.
        level: f64,
        /// Its scaling.
        noise: Noise,
        /// The seed.
        seed: u64,
    },
    /// A recording's flow and the model's signals it holds ([`Recording::observed_by`]), on
    /// the fitted window: the model then observes those ([`Catalogued::observing`]).
    ///
    /// [`Recording::observed_by`]: crate::data::Recording::observed_by
    Recorded(Observed),
}

impl FitData {
    /// A recording as a fit of `model` takes it ([`FitData::Recorded`]): on the model's window
    /// (breaths 3 and 4), with at least `fitted` samples over one breath, the flow and the
    /// model's signals it holds; `file` names it in errors.
    ///
    /// ```
    /// use neolung::data::Recording;
    /// use neolung::models::analysis::FitData;
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::foster::Foster;
    /// let rows: String = (0..500).map(|i| format!("{},1,-2,3\n", i as f64 * 0.01)).collect();
    /// let rec = Recording::parse("r.csv", &format!("t,flow,ppl,vrc\n{rows}")).unwrap();
    /// let m = Foster::scenario("treated-cpap0").unwrap();
    /// let FitData::Recorded(o) = FitData::recorded(&m, &rec, "r.csv", 1).unwrap() else { panic!() };
    /// assert_eq!((o.keep.clone(), o.unused.clone(), o.observations.t.len()), (vec![0, 1], vec!["vrc"], 200));
    /// ```
    pub fn recorded<M: Catalogued<N>, const N: usize>(
        model: &M,
        rec: &Recording,
        file: &str,
        fitted: usize,
    ) -> Result<FitData, DataError> {
        let needs = Needs {
            samples: fitted,
            span: model.period(),
        };
        let observed =
            (rec.window(file, model.window(), needs)?).observed_by(file, M::RECORDABLE, &[])?;
        Ok(FitData::Recorded(observed))
    }
}

/// A fit's result with what it was fitted to.
///
/// ```
/// use neolung::fit::{JacobianKind, Noise};
/// use neolung::models::analysis::{FitData, Start, fit};
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::taa::Taa;
/// let m = Taa::scenario("baseline").unwrap();
/// let data = FitData::Pseudo { level: 0.01, noise: Noise::Additive, seed: 1 };
/// let p = Taa::table().parse_list("Amus").unwrap();
/// let f = fit(&m, &p, &data, JacobianKind::Ad, Start::Nominal, &Default::default()).unwrap();
/// assert_eq!(f.data.y.len(), 4); // every observable fitted
/// assert!(f.spec.truth_known);
/// ```
#[derive(Clone, Debug)]
pub struct Fitted {
    /// The fit.
    pub result: FitResult,
    /// Its specification (start, bounds, truth).
    pub spec: FitSpec,
    /// The data fitted.
    pub data: Observations,
    /// The recordable signals observed (positions in [`Catalogued::RECORDABLE`]), for a
    /// recording; `None`: the model's own observables (pseudo-data).
    pub observes: Option<Vec<usize>>,
}

/// The model a fit of `observes` works on ([`Fitted::observes`]).
fn fitted_model<M: Catalogued<N>, const N: usize>(
    model: &M,
    observes: Option<&[usize]>,
) -> Result<Observing<M>, ModelError> {
    match observes {
        Some(keep) => model.clone().observing(keep),
        None => {
            let every: Vec<usize> = (0..model.observable_names().len()).collect();
            Observing::new(model.clone(), &every)
        }
    }
}

/// Fits `fitted` (positions, each analysed) of `model` to `data` with the `jacobian`,
/// bounded to 0.5–2 × the model's values.
///
/// ```
/// use neolung::fit::{JacobianKind, Noise};
/// use neolung::models::analysis::{FitData, Start, fit};
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::foster::Foster;
/// use neolung::ode::Options;
/// let m = Foster::scenario("treated-cpap0").unwrap();
/// let p = Foster::table().parse_list("Amus").unwrap();
/// let data = FitData::Pseudo { level: 0.0, noise: Noise::Additive, seed: 1 };
/// let r = fit(&m, &p, &data, JacobianKind::Ad, Start::Perturbed(1), &Options::default()).unwrap();
/// assert!((r.result.params[0].estimate - 1.85).abs() < 1e-3); // from 0.5–1.5 × 1.85
/// ```
pub fn fit<M: Catalogued<N>, const N: usize>(
    model: &M,
    fitted: &[usize],
    data: &FitData,
    jacobian: JacobianKind,
    start: Start,
    opts: &Options,
) -> Result<Fitted, AnalysisError>
where
    StateCount<N>: Dispatch,
{
    let rows = M::table().rows();
    if let Some(r) = (fitted.iter())
        .filter_map(|&i| rows.get(i))
        .find(|r| r.role != super::table::Role::Analysed)
    {
        return Err(FitError::Invalid(format!(
            "{} cannot be fitted: a fitted parameter must be one of the analysed",
            r.name
        ))
        .into());
    }
    let window = model.window();
    let truth_known = matches!(data, FitData::Pseudo { .. });
    let observes = match data {
        FitData::Recorded(o) => Some(o.keep.clone()),
        FitData::Pseudo { .. } => None,
    };
    let fitted_model = fitted_model(model, observes.as_deref())?;
    let data = match data {
        FitData::Pseudo { level, noise, seed } => {
            let times = analysis_times(window);
            let mut g = fit::rng(*seed, 0);
            fit::pseudo_data(model, &times, window, *level, *noise, opts, &mut g)?
        }
        FitData::Recorded(o) => o.observations.clone(),
    };
    let mut spec = FitSpec::new(&fitted_model, fitted, jacobian);
    spec.integrator = Options {
        sens_error_control: false,
        ..opts.clone()
    };
    if let Start::Perturbed(seed) = start {
        let u = Uniform::new(0.5f64, 1.5f64).map_err(|e| FitError::Invalid(e.to_string()))?;
        let mut g = fit::rng(seed, 1);
        spec.start = spec.truth.iter().map(|v| v * u.sample(&mut g)).collect();
    }
    spec.truth_known = truth_known;
    let result = fit::fit(&fitted_model, &spec, &data)?;
    Ok(Fitted {
        result,
        spec,
        data,
        observes,
    })
}

/// Profile likelihoods of a fit of `model` ([`fit()`]), one per parameter at the table positions
/// `which` (each fitted; every fitted parameter if `which` is empty): the profiled parameter
/// held on its path, the others re-fitted ([`fit::profile::profile`]).
///
/// ```
/// use neolung::fit::{JacobianKind, Noise};
/// use neolung::fit::profile::ProfileOptions;
/// use neolung::models::analysis::{FitData, Start, fit, profile};
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::foster::Foster;
/// let m = Foster::scenario("treated-cpap0").unwrap();
/// let p = Foster::table().parse_list("Amus,k").unwrap();
/// let data = FitData::Pseudo { level: 0.01, noise: Noise::Additive, seed: 2 };
/// let f = fit(&m, &p, &data, JacobianKind::Ad, Start::Nominal, &Default::default()).unwrap();
/// let opts = ProfileOptions { target_points: 5, max_points: 20, ..Default::default() };
/// let amus = profile(&m, &f, &p[..1], &opts).unwrap();
/// let (lo, hi) = (amus[0].profile_low.unwrap(), amus[0].profile_high.unwrap());
/// assert!(lo < f.result.params[0].estimate && f.result.params[0].estimate < hi);
/// assert!(profile(&m, &f, &Foster::table().parse_list("RR").unwrap(), &opts).is_err()); // not fitted
/// ```
pub fn profile<M: Catalogued<N>, const N: usize>(
    model: &M,
    fitted: &Fitted,
    which: &[usize],
    opts: &ProfileOptions,
) -> Result<Vec<Profile>, AnalysisError>
where
    StateCount<N>: Dispatch,
{
    let among = &fitted.spec.fitted;
    let positions = if which.is_empty() {
        (0..among.len()).collect()
    } else {
        let rows = M::table().rows();
        let name = |i: usize| rows.get(i).map_or("?", |r| r.name);
        (which.iter())
            .map(|&i| {
                among.iter().position(|&k| k == i).ok_or_else(|| {
                    let names: Vec<&str> = among.iter().map(|&k| name(k)).collect();
                    FitError::Invalid(format!(
                        "{} is not fitted, so it has no profile (fitted: {})",
                        name(i),
                        names.join(", ")
                    ))
                })
            })
            .collect::<Result<Vec<usize>, FitError>>()?
    };
    let (spec, data, result) = (&fitted.spec, &fitted.data, &fitted.result);
    let model = fitted_model(model, fitted.observes.as_deref())?;
    Ok(fit::profile::profile(
        &model, spec, data, result, &positions, opts,
    )?)
}

/// Screens the breath quantities of breath 5 of `model` over `bounds` by `plan` (Morris and
/// Sobol': values only). `tick` counts the runs.
///
/// ```
/// use neolung::gsa::{Plan, morris};
/// use neolung::models::analysis::screen;
/// use neolung::models::taa::Taa;
/// use neolung::ode::Options;
/// let m = Taa::scenario("baseline").unwrap();
/// let bounds = vec![("Amus".to_string(), 3.0, 5.0), ("Pfrac".to_string(), 0.3, 0.7)];
/// let plan = Plan { morris: Some(morris::Options { trajectories: 3, ..Default::default() }), ..Plan::default() };
/// let r = screen(&m, &bounds, &plan, &Options::default(), &|_| {}).unwrap();
/// assert_eq!(r.morris.unwrap().runs, 9);
/// ```
pub fn screen<M: Catalogued<N>, const N: usize>(
    model: &M,
    bounds: &Bounds,
    plan: &Plan,
    opts: &Options,
    tick: &(dyn Fn(usize) + Sync),
) -> Result<Results, AnalysisError> {
    screen_until(model, bounds, plan, opts, tick, &AtomicBool::new(false))
}

/// [`screen`], stopped soon after `stop` is set (an interrupt, from another thread) with
/// [`GsaError::Stopped`].
///
/// ```
/// use neolung::gsa::{Plan, morris};
/// use neolung::models::analysis::screen_until;
/// use neolung::models::taa::Taa;
/// use std::sync::atomic::AtomicBool;
/// let m = Taa::scenario("baseline").unwrap();
/// let bounds = vec![("Amus".to_string(), 3.0, 5.0)];
/// let plan = Plan { morris: Some(morris::Options::default()), ..Plan::default() };
/// let stop = AtomicBool::new(true);
/// let e = screen_until(&m, &bounds, &plan, &Default::default(), &|_| {}, &stop).unwrap_err();
/// assert!(e.to_string().contains("stopped on request"), "{e}");
/// ```
pub fn screen_until<M: Catalogued<N>, const N: usize>(
    model: &M,
    bounds: &Bounds,
    plan: &Plan,
    opts: &Options,
    tick: &(dyn Fn(usize) + Sync),
    stop: &AtomicBool,
) -> Result<Results, AnalysisError> {
    let names: Vec<String> = bounds.iter().map(|(n, ..)| n.clone()).collect();
    super::screening::check_plan(&names, plan)?;
    let space = super::screening::space(bounds)?;
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    let quantities = model.screening(&names, opts)?;
    Ok(gsa::run_until(&quantities, &space, plan, tick, stop)?)
}
