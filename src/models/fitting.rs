//! A fit of any model of the catalogue ([`Catalogued`]), written once for the command line, the
//! report and the Python package: pseudo-data or a recording on a window, a start (the model's
//! values, a perturbation of them, or values given), bounds 0.5–2 × the start unless given, the
//! exact (or finite-difference) Jacobian, and the profiles of the fitted parameters.
//!
//! ```
//! use neolung::fit::Noise;
//! use neolung::models::catalogue::Catalogued;
//! use neolung::models::fitting::{FitData, FitOptions, fit};
//! use neolung::models::lung::LungModel;
//! let m = LungModel::scenario("low-none").unwrap();
//! let p = neolung::models::fitting::fitted_list::<LungModel, 4>("gamma,Amus").unwrap();
//! let data = FitData::Pseudo { level: 0.0, noise: Noise::Additive };
//! let opts = FitOptions::default().perturbed(3);
//! let f = fit(&m, &p, &data, &opts).unwrap();
//! assert!((f.result.params[1].estimate / f.spec.truth[1] - 1.0).abs() < 1e-4); // noise-free data
//! ```

use super::catalogue::Catalogued;
use crate::data::{DataError, Needs, Observed, Recording};
use crate::fit::baseline::{Baseline, Term};
use crate::fit::lm::Loss;
use crate::fit::profile::{Profile, ProfileOptions};
use crate::fit::{
    self, FitError, FitResult, FitSpec, JacobianKind, LmVariant, Noise, Observations,
};
use crate::model::{Dispatch, ModelError, Observing, ParametricModel, StateCount};
use crate::models::analysis::AnalysisError;
use crate::ode::Options;
use rand_distr::{Distribution, Uniform};

/// Where a fit starts, before the values given ([`FitOptions::start_at`]).
///
/// ```
/// use neolung::models::fitting::Start;
/// assert_ne!(Start::Nominal, Start::Perturbed);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Start {
    /// At the model's values.
    Nominal,
    /// Each value × U(0.5, 1.5), drawn after the pseudo-data's noise from the fit's seed.
    Perturbed,
}

/// The data of a fit: pseudo-data (noise level and scaling) or observations.
///
/// ```
/// use neolung::fit::Noise;
/// use neolung::models::fitting::FitData;
/// let d = FitData::Pseudo { level: 0.01, noise: Noise::Additive };
/// assert!(matches!(d, FitData::Pseudo { level: 0.01, .. }));
/// ```
#[derive(Clone, Debug)]
pub enum FitData {
    /// The model's own outputs on its window with noise, solved at the integrator's default
    /// tolerances whatever the fit's, the noise drawn from stream 0 of the fit's seed.
    Pseudo {
        /// The noise level.
        level: f64,
        /// Its scaling.
        noise: Noise,
    },
    /// A recording's flow and the model's signals it holds ([`Recording::observed_by`]), on
    /// the fitted window: the model then observes those ([`Catalogued::observing`]).
    Recorded(Observed),
}

impl FitData {
    /// A recording as a fit of `model` takes it ([`FitData::Recorded`]): on `window` (default
    /// the model's, breaths 3 and 4), with at least `fitted` samples over one breath, the flow
    /// and the model's signals it holds; `file` names it in errors.
    ///
    /// ```
    /// use neolung::data::Recording;
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::fitting::FitData;
    /// use neolung::models::foster::Foster;
    /// let rows: String = (0..500).map(|i| format!("{},1,-2,3\n", i as f64 * 0.01)).collect();
    /// let rec = Recording::parse("r.csv", &format!("t,flow,ppl,vrc\n{rows}")).unwrap();
    /// let m = Foster::scenario("treated-cpap0").unwrap();
    /// let FitData::Recorded(o) = FitData::recorded(&m, &rec, "r.csv", 1, None).unwrap() else { panic!() };
    /// assert_eq!((o.keep.clone(), o.unused.clone(), o.observations.t.len()), (vec![0, 1], vec!["vrc"], 200));
    /// let FitData::Recorded(o) = FitData::recorded(&m, &rec, "r.csv", 1, Some((1.0, 3.0))).unwrap() else { panic!() };
    /// assert_eq!(o.observations.t[0], 1.0);
    /// ```
    pub fn recorded<M: Catalogued<N>, const N: usize>(
        model: &M,
        rec: &Recording,
        file: &str,
        fitted: usize,
        window: Option<(f64, f64)>,
    ) -> Result<FitData, DataError> {
        let needs = Needs {
            samples: fitted,
            span: model.period(),
        };
        let window = window.unwrap_or_else(|| model.window());
        let observed = (rec.window(file, window, needs)?).observed_by(file, M::RECORDABLE, &[])?;
        Ok(FitData::Recorded(observed))
    }
}

/// How a fit is made: its Jacobian, Levenberg–Marquardt variant, start, bounds, seed and
/// integrator.
///
/// ```
/// use neolung::fit::{JacobianKind, LmVariant};
/// use neolung::models::fitting::{FitOptions, Start};
/// let o = FitOptions::default();
/// assert_eq!((o.jacobian, o.lm_variant, o.start, o.seed), (JacobianKind::Ad, LmVariant::Scaled, Start::Nominal, 2019));
/// ```
#[derive(Clone, Debug)]
#[non_exhaustive]
pub struct FitOptions {
    /// The Jacobian: exact (dual numbers) or the paper's forward differences.
    pub jacobian: JacobianKind,
    /// The Levenberg–Marquardt variant.
    pub lm_variant: LmVariant,
    /// Where the fit starts.
    pub start: Start,
    /// Start values by table position, over [`start`](Self::start) (each fitted).
    pub start_at: Vec<(usize, f64)>,
    /// Bounds `(position, lower, upper)` by table position, each containing its start, over
    /// the default 0.5–2 × the start.
    pub bounds: Vec<(usize, f64, f64)>,
    /// The seed of the pseudo-data's noise and of a perturbed start.
    pub seed: u64,
    /// The integrator of the fit's solves (its sensitivities outside the error control).
    pub integrator: Options,
    /// The loss of each residual: least squares, or a robust loss against artefacts.
    pub loss: Loss,
    /// A robust loss's scale in noise SDs ([`Estimation::loss_scale`](crate::fit::Estimation)).
    pub loss_scale: f64,
    /// The baseline fitted under a recorded `volume` ([`baseline`](crate::fit::baseline)):
    /// an offset and a drift unless told otherwise, as a volume integrated from flow needs.
    pub volume_baseline: Baseline,
}

impl FitOptions {
    /// These options starting at a perturbation of the model's values drawn from `seed` (which
    /// draws the pseudo-data's noise too).
    ///
    /// ```
    /// use neolung::models::fitting::{FitOptions, Start};
    /// let o = FitOptions::default().perturbed(7);
    /// assert_eq!((o.start, o.seed), (Start::Perturbed, 7));
    /// ```
    pub fn perturbed(mut self, seed: u64) -> Self {
        self.start = Start::Perturbed;
        self.seed = seed;
        self
    }
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            jacobian: JacobianKind::Ad,
            lm_variant: LmVariant::Scaled,
            start: Start::Nominal,
            start_at: Vec::new(),
            bounds: Vec::new(),
            seed: 2019,
            integrator: Options::default(),
            loss: Loss::Linear,
            loss_scale: crate::fit::DEFAULT_LOSS_SCALE,
            volume_baseline: Baseline::default(),
        }
    }
}

/// Why a fit's set-up was refused.
///
/// ```
/// use neolung::models::fitting::SetupError;
/// let e = SetupError::NotFitted { name: "TLC".into(), what: "a start value", fitted: "k, dw".into() };
/// assert_eq!(e.to_string(), "TLC is not fitted, so it cannot have a start value (fitted: k, dw)");
/// ```
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SetupError {
    /// A fitted parameter the model does not estimate.
    #[error("{0} cannot be fitted: a fitted parameter must be one of the analysed")]
    NotAnalysed(String),
    /// A start value, bound or profile of a parameter that is not fitted.
    #[error("{name} is not fitted, so it cannot have {what} (fitted: {fitted})")]
    NotFitted {
        /// The parameter.
        name: String,
        /// What it is given: `a start value`, `bounds` or `a profile`.
        what: &'static str,
        /// The fitted parameters.
        fitted: String,
    },
    /// Bounds that do not contain the start.
    #[error("the bounds [{lower}, {upper}] of {name} do not contain its start {start}")]
    BoundsExcludeStart {
        /// The parameter.
        name: String,
        /// The lower bound.
        lower: f64,
        /// The upper bound.
        upper: f64,
        /// The start.
        start: f64,
    },
}

/// A fit's result with what it was fitted to.
///
/// ```
/// use neolung::fit::Noise;
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::fitting::{FitData, fit};
/// use neolung::models::taa::Taa;
/// let m = Taa::scenario("baseline").unwrap();
/// let data = FitData::Pseudo { level: 0.01, noise: Noise::Additive };
/// let p = Taa::table().parse_list("Amus").unwrap();
/// let f = fit(&m, &p, &data, &Default::default()).unwrap();
/// assert_eq!(f.data.y.len(), 4); // every observable fitted
/// assert!(f.spec.truth_known);
/// ```
#[derive(Clone, Debug)]
pub struct Fitted {
    /// The fit.
    pub result: FitResult,
    /// Its specification (start, bounds, truth, Jacobian, LM variant).
    pub spec: FitSpec,
    /// The data fitted.
    pub data: Observations,
    /// The recordable signals observed (positions in [`Catalogued::RECORDABLE`]), for a
    /// recording; `None`: the model's own observables (pseudo-data).
    pub observes: Option<Vec<usize>>,
}

/// The fitted parameters a list names: each one `M` estimates ([`Catalogued::fittable`]), none
/// twice, at least one; positions in the table.
///
/// ```
/// use neolung::models::fitting::fitted_list;
/// use neolung::models::lung::LungModel;
/// assert_eq!(fitted_list::<LungModel, 4>("k, dw").unwrap(), [7, 23]);
/// assert!(fitted_list::<LungModel, 4>("k,k").is_err());
/// assert!(fitted_list::<LungModel, 4>("TLC").is_err()); // fixed, not analysed
/// assert!(fitted_list::<LungModel, 4>(" ,").is_err());
/// ```
pub fn fitted_list<M: Catalogued<N>, const N: usize>(list: &str) -> Result<Vec<usize>, ModelError> {
    let mut out = Vec::new();
    for name in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let i = M::fittable(name)?;
        if out.contains(&i) {
            return Err(ModelError::Domain(format!(
                "parameter {name} is listed twice"
            )));
        }
        out.push(i);
    }
    if out.is_empty() {
        return Err(ModelError::Domain("the list names no parameters".into()));
    }
    Ok(out)
}

/// The fitted parameters `list` names ([`fitted_list`]), else the model's default
/// ([`Catalogued::default_fitted`]); a model without one asks for them.
///
/// ```
/// use neolung::models::fitting::fitted_or_default;
/// use neolung::models::lung::LungModel;
/// use neolung::models::taa::Taa;
/// assert_eq!(fitted_or_default::<LungModel, 4>(None).unwrap().len(), 6); // μ_est
/// assert_eq!(fitted_or_default::<LungModel, 4>(Some("k")).unwrap(), [7]);
/// assert!(fitted_or_default::<Taa, 5>(None).unwrap_err().to_string().contains("no default"));
/// ```
pub fn fitted_or_default<M: Catalogued<N>, const N: usize>(
    list: Option<&str>,
) -> Result<Vec<usize>, ModelError> {
    let default = M::default_fitted().join(",");
    match list {
        Some(list) => fitted_list::<M, N>(list),
        None if default.is_empty() => Err(ModelError::Domain(format!(
            "model {} has no default parameters to fit: name them",
            M::NAME
        ))),
        None => fitted_list::<M, N>(&default),
    }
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

/// Fits `fitted` (table positions, each analysed) of `model` to `data` as `opts` say: from the
/// start, within 0.5–2 × the start unless bounded otherwise.
///
/// Pseudo-data of `model`'s own observables: its solve at the default tolerances on its
/// [`sensitivity_times`](Catalogued::sensitivity_times), kept on its
/// [`window`](Catalogued::window), with Gaussian noise of `level` drawn from `rng` (the seed
/// paper's: V̇ and P_pl at t = 2.00 … 3.99 s).
///
/// ```
/// use neolung::fit::{Noise, rng};
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::fitting::pseudo_data;
/// use neolung::models::lung::LungModel;
/// let m = LungModel::scenario("high-none").unwrap();
/// let clean = pseudo_data(&m, 0.0, Noise::Additive, &mut rng(1, 0)).unwrap();
/// assert_eq!((clean.t.len(), clean.t[0], clean.t[199]), (200, 2.0, 3.99));
/// ```
pub fn pseudo_data<M: Catalogued<N>, const N: usize>(
    model: &M,
    level: f64,
    noise: fit::Noise,
    rng: &mut rand_chacha::ChaCha8Rng,
) -> Result<fit::Observations, FitError> {
    let (times, window) = (model.sensitivity_times(), model.window());
    fit::pseudo_data(
        model,
        &times,
        window,
        level,
        noise,
        &Options::default(),
        rng,
    )
}

/// One generator, stream 0 of `opts.seed`, draws the pseudo-data's noise and then a perturbed
/// start, so that one seed fixes the whole fit.
///
/// ```
/// use neolung::fit::Noise;
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::fitting::{FitData, FitOptions, fit};
/// use neolung::models::foster::Foster;
/// let m = Foster::scenario("treated-cpap0").unwrap();
/// let p = Foster::table().parse_list("Amus").unwrap();
/// let data = FitData::Pseudo { level: 0.0, noise: Noise::Additive };
/// let opts = FitOptions::default().perturbed(1);
/// let r = fit(&m, &p, &data, &opts).unwrap();
/// assert!((r.result.params[0].estimate - 1.85).abs() < 1e-3); // from 0.5–1.5 × 1.85
/// let mut given = FitOptions::default();
/// (given.start_at, given.bounds) = (vec![(p[0], 1.5)], vec![(p[0], 1.0, 3.0)]);
/// let r = fit(&m, &p, &data, &given).unwrap();
/// assert_eq!((r.spec.start[0], r.spec.lower[0], r.spec.upper[0]), (1.5, 1.0, 3.0));
/// ```
pub fn fit<M: Catalogued<N>, const N: usize>(
    model: &M,
    fitted: &[usize],
    data: &FitData,
    opts: &FitOptions,
) -> Result<Fitted, AnalysisError>
where
    StateCount<N>: Dispatch,
{
    let rows = M::table().rows();
    if let Some(r) = (fitted.iter())
        .filter_map(|&i| rows.get(i))
        .find(|r| r.role != super::table::Role::Analysed)
    {
        return Err(SetupError::NotAnalysed(r.name.to_string()).into());
    }
    let observes = match data {
        FitData::Recorded(o) => Some(o.keep.clone()),
        FitData::Pseudo { .. } => None,
    };
    let fitted_model = fitted_model(model, observes.as_deref())?;
    let mut g = fit::rng(opts.seed, 0);
    let observations = match data {
        FitData::Pseudo { level, noise } => pseudo_data(model, *level, *noise, &mut g)?,
        FitData::Recorded(o) => o.observations.clone(),
    };
    let mut spec = FitSpec::new(&fitted_model, fitted, opts.jacobian);
    spec.lm_variant = opts.lm_variant;
    spec.lm.loss = opts.loss;
    spec.loss_scale = opts.loss_scale;
    spec.integrator = Options {
        sens_error_control: false,
        ..opts.integrator.clone()
    };
    spec.truth_known = observes.is_none();
    spec.start = start::<M, N>(fitted, &spec.truth, opts, &mut g)?;
    spec.set_bounds_from_start();
    bound::<M, N>(fitted, &mut spec, &opts.bounds)?;
    if observes.is_some() {
        let terms = volume_baseline(&fitted_model, opts.volume_baseline, &observations.t);
        spec.add_baseline(terms, &observations);
    }
    let result = fit::fit(&fitted_model, &spec, &observations)?;
    Ok(Fitted {
        result,
        spec,
        data: observations,
        observes,
    })
}

/// The names of `fitted`, for messages.
/// The terms of `baseline` under the `volume` that `model` observes (none where it observes
/// no volume), on data sampled at `t`.
///
/// ```
/// use neolung::fit::baseline::Baseline;
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::fitting::volume_baseline;
/// use neolung::models::foster::Foster;
/// let m = Foster::scenario("treated-cpap0").unwrap().observing(&[0, 2]).unwrap();
/// let terms = volume_baseline(&m, Baseline::Linear, &[0.0, 1.0]);
/// assert_eq!((terms.len(), terms[0].observable), (2, 1)); // volume is m's second observable
/// let flow_only = Foster::scenario("treated-cpap0").unwrap().observing(&[0]).unwrap();
/// assert!(volume_baseline(&flow_only, Baseline::Linear, &[0.0, 1.0]).is_empty());
/// ```
pub fn volume_baseline<Mo: ParametricModel<N>, const N: usize>(
    model: &Mo,
    baseline: Baseline,
    t: &[f64],
) -> Vec<Term> {
    let names = model.observable_names();
    match names.iter().position(|n| n == "volume") {
        Some(k) => baseline.terms(k, "volume", t),
        None => Vec::new(),
    }
}

fn names<M: Catalogued<N>, const N: usize>(fitted: &[usize]) -> String {
    let rows = M::table().rows();
    let names: Vec<&str> = (fitted.iter())
        .map(|&i| rows.get(i).map_or("?", |r| r.name))
        .collect();
    names.join(", ")
}

/// The position in `fitted` of table position `i`, or [`SetupError::NotFitted`].
fn position<M: Catalogued<N>, const N: usize>(
    fitted: &[usize],
    i: usize,
    what: &'static str,
) -> Result<usize, SetupError> {
    fitted.iter().position(|&k| k == i).ok_or_else(|| {
        let name = M::table().rows().get(i).map_or("?", |r| r.name);
        SetupError::NotFitted {
            name: name.to_string(),
            what,
            fitted: names::<M, N>(fitted),
        }
    })
}

/// The start values: the truth, perturbed if asked (from `g`), then the values given.
fn start<M: Catalogued<N>, const N: usize>(
    fitted: &[usize],
    truth: &[f64],
    opts: &FitOptions,
    g: &mut rand_chacha::ChaCha8Rng,
) -> Result<Vec<f64>, AnalysisError> {
    let mut start = truth.to_vec();
    if opts.start == Start::Perturbed {
        let u = Uniform::new(0.5f64, 1.5f64)?;
        start = truth.iter().map(|v| v * u.sample(g)).collect();
    }
    for &(i, v) in &opts.start_at {
        let k = position::<M, N>(fitted, i, "a start value")?;
        if let Some(slot) = start.get_mut(k) {
            *slot = v;
        }
    }
    Ok(start)
}

/// The bounds given, over the default ones, each containing its start.
fn bound<M: Catalogued<N>, const N: usize>(
    fitted: &[usize],
    spec: &mut FitSpec,
    bounds: &[(usize, f64, f64)],
) -> Result<(), SetupError> {
    for &(i, lower, upper) in bounds {
        let k = position::<M, N>(fitted, i, "bounds")?;
        let start = spec.start.get(k).copied().unwrap_or(f64::NAN);
        if !(lower <= start && start <= upper) {
            let name = M::table().rows().get(i).map_or("?", |r| r.name).to_string();
            return Err(SetupError::BoundsExcludeStart {
                name,
                lower,
                upper,
                start,
            });
        }
        if let (Some(l), Some(u)) = (
            spec.estimation.lower.get_mut(k),
            spec.estimation.upper.get_mut(k),
        ) {
            (*l, *u) = (lower, upper);
        }
    }
    Ok(())
}

/// Checks the combinations a verdict of a fit of `model` ([`fit()`]) names: each one's
/// parameter held at its estimate, the others re-fitted and profiled
/// ([`fit::verdict::check`]).
///
/// ```
/// use neolung::fit::Noise;
/// use neolung::fit::profile::ProfileOptions;
/// use neolung::fit::verdict::{VerdictOptions, verdict};
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::fitting::{FitData, check, fit, profile};
/// use neolung::models::foster::Foster;
/// let m = Foster::scenario("treated-cpap0").unwrap();
/// let p = Foster::table().parse_list("Amus,k").unwrap();
/// let data = FitData::Pseudo { level: 0.01, noise: Noise::Additive };
/// let f = fit(&m, &p, &data, &Default::default()).unwrap();
/// let mut po = ProfileOptions::default();
/// (po.target_points, po.max_points) = (5, 20);
/// let vo = VerdictOptions::default();
/// let mut v = verdict(&f.result, &profile(&m, &f, &[], &po).unwrap(), &vo).unwrap();
/// check(&m, &f, &mut v, &po, &vo).unwrap();
/// assert_eq!(v.params.len(), 2);
/// ```
pub fn check<M: Catalogued<N>, const N: usize>(
    model: &M,
    fitted: &Fitted,
    verdict: &mut fit::verdict::Verdict,
    profile: &ProfileOptions,
    opts: &fit::verdict::VerdictOptions,
) -> Result<(), AnalysisError>
where
    StateCount<N>: Dispatch,
{
    let (spec, data, result) = (&fitted.spec, &fitted.data, &fitted.result);
    let model = fitted_model(model, fitted.observes.as_deref())?;
    fit::verdict::check(verdict, &model, spec, data, result, profile, opts)
        .map_err(|e| AnalysisError::Verdict(Box::new(e)))
}

/// Profile likelihoods of a fit of `model` ([`fit()`]), one per parameter at the table positions
/// `which` (each fitted; every fitted parameter if `which` is empty): the profiled parameter
/// held on its path, the others re-fitted ([`fit::profile::profile`]).
///
/// ```
/// use neolung::fit::Noise;
/// use neolung::fit::profile::ProfileOptions;
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::fitting::{FitData, fit, profile};
/// use neolung::models::foster::Foster;
/// let m = Foster::scenario("treated-cpap0").unwrap();
/// let p = Foster::table().parse_list("Amus,k").unwrap();
/// let data = FitData::Pseudo { level: 0.01, noise: Noise::Additive };
/// let f = fit(&m, &p, &data, &Default::default()).unwrap();
/// let mut opts = ProfileOptions::default();
/// (opts.target_points, opts.max_points) = (5, 20);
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
    let positions = match which.is_empty() {
        true => (0..among.len()).collect(),
        false => (which.iter())
            .map(|&i| position::<M, N>(among, i, "a profile"))
            .collect::<Result<Vec<usize>, SetupError>>()?,
    };
    let (spec, data, result) = (&fitted.spec, &fitted.data, &fitted.result);
    let model = fitted_model(model, fitted.observes.as_deref())?;
    Ok(fit::profile::profile(
        &model, spec, data, result, &positions, opts,
    )?)
}
