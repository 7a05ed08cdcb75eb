//! The analyses the command line, the report and the Python package run on any model of the
//! catalogue ([`Catalogued`]), written once: exact sensitivities of any number of parameters on
//! the model's analysis window, their ranking and SVD/QR subset, the same for every scenario
//! with the paper's combination, and a global screening of the breath quantities over a box
//! (a fit is [`fitting`](super::fitting)'s).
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
use crate::gsa::{self, GsaError, Plan, Results};
use crate::ident::{self, Analysis, Combined, IdentError};
use crate::model::{MAX_DIRECTIONS, ModelError};
use crate::ode::Options;
use crate::sens::{Method, SensError, Sensitivities, banded};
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
#[non_exhaustive]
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
    Fit(#[from] crate::fit::FitError),
    /// A check of an identifiability verdict.
    #[error(transparent)]
    Verdict(Box<crate::fit::verdict::VerdictError>),
    /// The screening could not run.
    #[error(transparent)]
    Gsa(#[from] GsaError),
    /// The screening's quantities could not be set up.
    #[error(transparent)]
    Screening(#[from] ScreeningError),
    /// A fit's set-up was refused.
    #[error(transparent)]
    Setup(#[from] super::fitting::SetupError),
    /// A start could not be drawn.
    #[error("drawing a start: {0}")]
    Draw(#[from] rand::distr::uniform::Error),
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
/// let mut few_steps = Options::default();
/// few_steps.max_steps = 10;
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
/// let mut plan = Plan::default();
/// plan.morris = Some({ let mut o = morris::Options::default(); o.trajectories = 3; o });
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
/// let mut plan = Plan::default();
/// plan.morris = Some(morris::Options::default());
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
