//! Fits: one scenario of any model (`Model.fit`: pseudo-data or a recording, regular or breath
//! by breath) and multi-condition problems (`fit_problem`), each kept with what its profiles
//! need.

use crate::errors;
use neolung::breathing::Waveform;
use neolung::breathing::file::Marked;
use neolung::data::{Needs, Recording};
use neolung::fit::profile::{Profile, ProfileOptions, profile};
use neolung::fit::verdict::{VerdictOptions, check, verdict};
use neolung::fit::{FitResult, JacobianKind, LmVariant};
use neolung::model::{Dispatch, StateCount};
use neolung::models::breathed::Breathable;
use neolung::models::fitting::{self, FitData, FitOptions, Fitted};
use neolung::models::foster::Foster;
use neolung::models::lung::LungModel;
use neolung::models::problem::{AnyProblem, ProblemFit as LibProblemFit, ProblemOptions};
use neolung::models::recording::{
    BreathingOptions, RecordingFit, RecordingModel, Source, fit_recording,
};
use neolung::models::taa::Taa;
use neolung::models::verdict::identifiability;
use neolung::models::waveform_choice::fit_recording_auto;
use neolung::ode::Options;
use neolung::report::json;
use pyo3::prelude::*;
use serde_json::Value;
use std::path::PathBuf;

/// A fit of one model: regular (the model kept for its profiles) or breath by breath.
pub(crate) enum Kind<M: Breathable<N>, const N: usize> {
    Regular(Box<M>, Box<Fitted>),
    Breathing(Box<RecordingFit<RecordingModel<M, N>>>),
}

/// A fit of one of the catalogue's models.
pub(crate) enum State {
    Lung(Kind<LungModel, 4>),
    Foster(Kind<Foster, 4>),
    Taa(Kind<Taa, 5>),
}

/// The [`State`] variant of a model's fit.
pub(crate) trait Held<const N: usize>: Breathable<N> {
    fn hold(k: Kind<Self, N>) -> State;
}

impl Held<4> for LungModel {
    fn hold(k: Kind<Self, 4>) -> State {
        State::Lung(k)
    }
}

impl Held<4> for Foster {
    fn hold(k: Kind<Self, 4>) -> State {
        State::Foster(k)
    }
}

impl Held<5> for Taa {
    fn hold(k: Kind<Self, 5>) -> State {
        State::Taa(k)
    }
}

/// One fitted scenario, with what its profiles re-fit.
#[pyclass(frozen, module = "neolung._neolung")]
pub struct Fit {
    state: State,
    /// The command line's `fit --json` object.
    json: Value,
}

fn sentences(r: &FitResult) -> Vec<String> {
    r.warnings.iter().map(ToString::to_string).collect()
}

/// A regular fit of `model` (scenario `scenario`), as `fit` makes it, with its JSON.
pub(crate) fn regular_fit<M: Held<N>, const N: usize>(
    py: Python<'_>,
    model: &M,
    scenario: &str,
    fitted: &[usize],
    data: &FitData,
    opts: &FitOptions,
) -> PyResult<Fit>
where
    StateCount<N>: Dispatch,
{
    let f = py
        .detach(|| fitting::fit(model, fitted, data, opts))
        .map_err(errors::analysis)?;
    let json = json::fitted(M::NAME, scenario, &f);
    let state = M::hold(Kind::Regular(Box::new(model.clone()), Box::new(f)));
    Ok(Fit { state, json })
}

/// What a breath-by-breath fit was given besides its data and numerics.
pub struct BreathingArgs<'a> {
    pub params: Option<&'a [String]>,
    pub window: Option<(f64, f64)>,
    pub breathing: &'a str,
    pub waveform: &'a str,
    pub inspiratory_fraction: Option<f64>,
    pub warmup: f64,
    pub min_apnea: f64,
    /// The loss and its scale in noise SDs.
    pub loss: (neolung::fit::lm::Loss, f64),
    /// Stretches left out of the residuals.
    pub exclude: Vec<(f64, f64)>,
    /// The baseline under a recorded volume.
    pub volume_baseline: neolung::fit::baseline::Baseline,
}

/// A breath-by-breath fit of `base` (scenario `scenario` of model `M`) to the recording `rec`
/// (its source's name and its samples), as `fit --breathing` fits it, with its JSON.
pub(crate) fn breathing_fit<M: Held<N>, const N: usize>(
    py: Python<'_>,
    base: &M,
    scenario: &str,
    a: &BreathingArgs<'_>,
    (file, mut rec): (String, Recording),
    (jac, method, solver): (JacobianKind, LmVariant, Options),
) -> PyResult<Fit>
where
    StateCount<N>: Dispatch,
{
    if !(a.warmup.is_finite() && (0.0..=20.0).contains(&a.warmup)) {
        return Err(errors::value(format!(
            "warmup {} must lie in 0 … 20 breaths",
            a.warmup
        )));
    }
    let auto = a.waveform.trim() == "auto";
    let name = if auto { "sine" } else { a.waveform };
    let waveform = Waveform::from_name(name).map_err(errors::value)?;
    let names: Option<Vec<&str>> = a.params.map(|p| p.iter().map(String::as_str).collect());
    let shared = neolung::models::recording::shared_params::<M, N>(names.as_deref())
        .map_err(|e| errors::value(format!("params: {e}")))?;
    if let Some(w) = a.window {
        let any = Needs {
            samples: 1,
            span: 0.0,
        };
        rec = rec.window(&file, w, any).map_err(errors::value)?;
    }
    let source = match a.breathing.trim() {
        "detect" => Source::detect(),
        path => Source::Marked(Marked::read(std::path::Path::new(path)).map_err(errors::value)?),
    };
    let mut opts = BreathingOptions::new(source, waveform, shared);
    opts.inspiratory_fraction = a.inspiratory_fraction;
    opts.warmup = a.warmup;
    opts.min_apnea = a.min_apnea;
    (opts.loss, opts.loss_scale) = a.loss;
    opts.exclude = a.exclude.clone();
    opts.volume_baseline = a.volume_baseline;
    opts.jacobian = jac;
    opts.integrator = solver;
    opts.lm_variant = method;
    let f = match auto {
        true => py.detach(|| fit_recording_auto(base, &rec, &opts)),
        false => py.detach(|| fit_recording(base, &rec, &opts)),
    }
    .map_err(errors::fit)?;
    let json = json::breathing_fit(&f, M::NAME, scenario, jac, method);
    Ok(Fit {
        state: M::hold(Kind::Breathing(Box::new(f))),
        json,
    })
}

/// The positions of `names` among the first `among` fitted parameters (all of those if `None`).
pub(crate) fn profiled(
    result: &FitResult,
    among: usize,
    names: Option<Vec<String>>,
) -> PyResult<Vec<usize>> {
    let known: Vec<&str> = (result.params.iter().take(among))
        .map(|p| p.name.as_str())
        .collect();
    let Some(names) = names else {
        return Ok((0..known.len()).collect());
    };
    let mut out = Vec::new();
    for n in &names {
        let k = known.iter().position(|k| k == n).ok_or_else(|| {
            errors::value(format!(
                "{n} is not a fitted parameter that can be profiled (these can: {})",
                known.join(", ")
            ))
        })?;
        if !out.contains(&k) {
            out.push(k);
        }
    }
    Ok(out)
}

pub(crate) fn profiles_json(profiles: &[Profile]) -> PyResult<String> {
    let mut v = json::with_profiles(Value::Null, profiles);
    if let Some(o) = v.as_object_mut() {
        o.remove("fit");
    }
    serde_json::to_string(&v).map_err(errors::value)
}

/// `$body` with `$k` the fit's [`Kind`], whatever its model.
macro_rules! with_kind {
    ($state:expr, $k:ident => $body:expr) => {
        match $state {
            State::Lung($k) => $body,
            State::Foster($k) => $body,
            State::Taa($k) => $body,
        }
    };
}

impl<M: Breathable<N>, const N: usize> Kind<M, N>
where
    StateCount<N>: Dispatch,
{
    /// The warnings of the parameters reported (a breathing fit's mechanics).
    fn warnings(&self) -> Vec<String> {
        match self {
            Kind::Regular(_, f) => sentences(&f.result),
            Kind::Breathing(f) => sentences(&f.reported_result()),
        }
    }

    /// The identifiability verdict (`fit --identifiability`'s `identifiability` object) of
    /// every reported fitted parameter, a regular fit's (scenario `scenario`) with what would
    /// fix it.
    fn identifiability(
        &self,
        scenario: &str,
        po: &ProfileOptions,
        opts: &VerdictOptions,
    ) -> PyResult<Value> {
        let profiles = self.profile(None, po)?;
        let out = match self {
            Kind::Regular(m, f) => {
                let v = identifiability(m.as_ref(), scenario, f, &profiles, opts);
                serde_json::to_value(v.map_err(errors::identifiability)?)
            }
            Kind::Breathing(f) => {
                let mut v = verdict(&f.result, &profiles, opts).map_err(errors::verdict)?;
                let (model, spec, data) = (&f.model, &f.spec, &f.observations);
                let po = at_threshold(v.threshold);
                check(&mut v, model, spec, data, &f.result, &po, opts).map_err(errors::verdict)?;
                serde_json::to_value(v)
            }
        };
        out.map_err(errors::value)
    }

    /// Profiles of `params` (default: every reported fitted parameter).
    fn profile(
        &self,
        params: Option<Vec<String>>,
        opts: &ProfileOptions,
    ) -> PyResult<Vec<Profile>> {
        match self {
            Kind::Regular(m, f) => {
                let which = match &params {
                    Some(p) => M::table().parse_list(&p.join(",")).map_err(errors::value)?,
                    None => Vec::new(),
                };
                fitting::profile(m.as_ref(), f, &which, opts).map_err(errors::analysis)
            }
            Kind::Breathing(f) => {
                let which = profiled(&f.result, f.shared, params)?;
                profile(&f.model, &f.spec, &f.observations, &f.result, &which, opts)
                    .map_err(errors::fit)
            }
        }
    }
}

#[pymethods]
impl Fit {
    /// The command line's `fit --json` object, as JSON text.
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.json).map_err(errors::value)
    }

    /// The fit's warnings as sentences (correlated pairs, estimates on a bound, a singular JᵀJ).
    fn warnings(&self) -> Vec<String> {
        with_kind!(&self.state, k => k.warnings())
    }

    /// Profile likelihoods of `params` (default: every reported fitted parameter), as the
    /// command line's `profile --json` (`{convention, threshold, profiles}`) JSON text;
    /// `simultaneous`: the threshold χ²_q,0.95 of the q profiled.
    #[pyo3(signature = (params = None, simultaneous = false))]
    fn profile(
        &self,
        py: Python<'_>,
        params: Option<Vec<String>>,
        simultaneous: bool,
    ) -> PyResult<String> {
        let po = profile_options(simultaneous);
        let out = py.detach(|| with_kind!(&self.state, k => k.profile(params, &po)))?;
        profiles_json(&out)
    }

    /// The identifiability verdict of every reported fitted parameter, as `fit
    /// --identifiability --json`'s `identifiability` JSON text.
    #[pyo3(signature = (max_relative_width = 0.4, simultaneous = false))]
    fn identifiability(
        &self,
        py: Python<'_>,
        max_relative_width: f64,
        simultaneous: bool,
    ) -> PyResult<String> {
        let opts = verdict_options(max_relative_width)?;
        let po = profile_options(simultaneous);
        let scenario = self.json["scenario"]
            .as_str()
            .unwrap_or_default()
            .to_string();
        let out =
            py.detach(|| with_kind!(&self.state, k => k.identifiability(&scenario, &po, &opts)))?;
        serde_json::to_string(&out).map_err(errors::value)
    }
}

/// The profiles' options: simultaneous (χ²_q) or pointwise (χ²₁).
fn profile_options(simultaneous: bool) -> ProfileOptions {
    let mut po = ProfileOptions::default();
    po.simultaneous = simultaneous;
    po
}

/// The options of a check's profiles: the verdict's own threshold.
fn at_threshold(threshold: f64) -> ProfileOptions {
    let mut po = ProfileOptions::default();
    po.threshold = threshold;
    po
}

/// The verdict's options, the widest identifiable interval checked.
fn verdict_options(max_relative_width: f64) -> PyResult<VerdictOptions> {
    let w = max_relative_width;
    if !(w.is_finite() && w > 0.0) {
        return Err(errors::value(format!(
            "max_relative_width {w}: the widest identifiable interval must be > 0"
        )));
    }
    let mut opts = VerdictOptions::default();
    opts.max_relative_width = w;
    Ok(opts)
}

/// A multi-condition problem fitted jointly.
#[pyclass(frozen, module = "neolung._neolung")]
pub struct ProblemFit {
    fit: LibProblemFit,
    json: Value,
}

/// `fit --problem FILE`: the problem file's conditions fitted jointly, with the file's model
/// (or `model`, which the file must then name or leave out).
#[pyfunction]
#[pyo3(signature = (path, model = None, rtol = None, atol = None))]
pub fn fit_problem(
    py: Python<'_>,
    path: PathBuf,
    model: Option<String>,
    rtol: Option<f64>,
    atol: Option<f64>,
) -> PyResult<ProblemFit> {
    let problem = AnyProblem::read_for(&path, model.as_deref()).map_err(errors::value)?;
    let mut solver = crate::model::tolerances(rtol, atol)?;
    solver.sens_error_control = false;
    let fit = py
        .detach(|| problem.fit(&ProblemOptions::new(solver)))
        .map_err(errors::problem)?;
    let json = json::problem_fit(&fit, &path);
    Ok(ProblemFit { fit, json })
}

#[pymethods]
impl ProblemFit {
    /// The command line's `fit --problem FILE --json` object, as JSON text.
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.json).map_err(errors::value)
    }

    /// The mechanics' warnings as sentences.
    fn warnings(&self) -> Vec<String> {
        sentences(&self.fit.reported_result())
    }

    /// Profiles of `params` (names as fitted: shared ones, or `NAME@ID`; default the shared
    /// mechanics), as `profile --problem FILE --json`'s JSON text.
    #[pyo3(signature = (params = None, simultaneous = false))]
    fn profile(
        &self,
        py: Python<'_>,
        params: Option<Vec<String>>,
        simultaneous: bool,
    ) -> PyResult<String> {
        let opts = profile_options(simultaneous);
        let out = py
            .detach(|| self.fit.profile(params.as_deref(), &opts))
            .map_err(errors::problem)?;
        profiles_json(&out)
    }

    /// The identifiability verdict of the shared mechanics, as `fit --problem FILE
    /// --identifiability --json`'s `identifiability` JSON text.
    #[pyo3(signature = (max_relative_width = 0.4, simultaneous = false))]
    fn identifiability(
        &self,
        py: Python<'_>,
        max_relative_width: f64,
        simultaneous: bool,
    ) -> PyResult<String> {
        let opts = verdict_options(max_relative_width)?;
        let po = profile_options(simultaneous);
        let v = py.detach(|| {
            let profiles = self.fit.profile(None, &po).map_err(errors::problem)?;
            let mut v = verdict(&self.fit.result, &profiles, &opts).map_err(errors::verdict)?;
            let at = at_threshold(v.threshold);
            self.fit
                .check(&mut v, &at, &opts)
                .map_err(errors::problem)?;
            Ok::<_, PyErr>(v)
        })?;
        serde_json::to_string(&v).map_err(errors::value)
    }
}
