//! Fits: one recording (`Model.fit`, regular or breath-by-breath breathing) and multi-condition
//! problems (`fit_problem`), each kept with what its profiles need.

use crate::errors;
use crate::model::Model;
use neolung::breathing::Waveform;
use neolung::breathing::file::Marked;
use neolung::data::{Needs, Recording, Signal};
use neolung::fit::profile::{Profile, ProfileOptions, profile};
use neolung::fit::{FitResult, FitSpec, JacobianKind, LmVariant, Observations, fit};
use neolung::model::Observing;
use neolung::model::{Dispatch, StateCount};
use neolung::models::breathed::Breathable;
use neolung::models::catalogue::Catalogued;
use neolung::models::lung::LungModel;
use neolung::models::lung::fitting::{indices, lung_observations};
use neolung::models::lung::params::{MU_EST, ParamId, fitted_list};
use neolung::models::lung::simulation::InitialPel;
use neolung::models::problem::{AnyProblem, ProblemFit as LibProblemFit, ProblemOptions};
use neolung::models::recording::{
    BreathingOptions, RecordingFit, RecordingModel, Source, fit_recording,
};
use neolung::ode::Options;
use neolung::report::json;
use pyo3::prelude::*;
use serde_json::Value;
use std::path::PathBuf;

/// The data of a fit: a CSV file, or columns (s, ml/s, cmH2O, ml).
pub enum Data {
    /// A recording's file.
    File(PathBuf),
    /// Columns `t`, `flow`, `ppl` and optionally `volume`.
    Columns(Vec<f64>, Vec<f64>, Vec<f64>, Option<Vec<f64>>),
}

/// What `Model.fit` was given.
pub struct FitArgs {
    pub data: Data,
    pub params: Option<Vec<String>>,
    pub window: Option<(f64, f64)>,
    pub jacobian: String,
    pub start: Vec<(String, f64)>,
    pub bounds: Vec<(String, (f64, f64))>,
    pub solver: String,
    pub breathing: String,
    pub waveform: String,
    pub inspiratory_fraction: Option<f64>,
    pub warmup: f64,
}

/// One fitted recording, with what its profiles re-fit.
#[pyclass(frozen, module = "neolung._neolung")]
pub struct Fit {
    model: Observing<LungModel>,
    spec: FitSpec,
    observations: Observations,
    result: FitResult,
    /// The parameters reported and profiled by default: the mechanics (a breathing fit's
    /// per-breath onsets and amplitudes follow them in `result`).
    shared: usize,
    /// The command line's `fit --json` object.
    json: Value,
    /// The reported parameters' warnings, as sentences.
    warnings: Vec<String>,
}

fn sentences(r: &FitResult) -> Vec<String> {
    r.warnings.iter().map(ToString::to_string).collect()
}

fn recording(data: &Data) -> PyResult<(String, Recording)> {
    match data {
        Data::File(path) => {
            let file = path.display().to_string();
            let rec = Recording::read(path).map_err(errors::value)?;
            Ok((file, rec))
        }
        Data::Columns(t, flow, ppl, volume) => {
            let (t, flow, ppl, volume) = (t.clone(), flow.clone(), ppl.clone(), volume.clone());
            let mut signals = vec![Signal {
                name: "ppl",
                values: ppl,
            }];
            signals.extend(volume.map(|values| Signal {
                name: "volume",
                values,
            }));
            let rec = Recording::from_columns("data", t, flow, signals).map_err(errors::value)?;
            Ok(("data".into(), rec))
        }
    }
}

fn fitted(params: Option<&[String]>, default: &[ParamId]) -> PyResult<Vec<ParamId>> {
    match params {
        Some(list) => fitted_list(list.iter().map(String::as_str)).map_err(errors::value),
        None => Ok(default.to_vec()),
    }
}

/// The start: the nominal values with `start`'s (each a fitted parameter); then the default
/// bounds about it, and `bounds`' (each containing its start).
fn start_and_bounds(spec: &mut FitSpec, fitted: &[ParamId], a: &FitArgs) -> PyResult<()> {
    let position = |name: &str, what: &str| -> PyResult<usize> {
        let id = ParamId::from_name(name).map_err(errors::value)?;
        fitted.iter().position(|&p| p == id).ok_or_else(|| {
            errors::value(format!(
                "{what} sets {id}, which is not among the fitted parameters"
            ))
        })
    };
    let mut start = spec.truth.clone();
    for (name, v) in &a.start {
        start[position(name, "start")?] = *v;
    }
    spec.start = start;
    spec.set_bounds_from_start();
    for (name, (lo, hi)) in &a.bounds {
        let k = position(name, "bounds")?;
        let s = spec.start[k];
        if !(*lo <= s && s <= *hi) {
            return Err(errors::value(format!(
                "bounds [{lo}, {hi}] of {name} do not contain its start {s}"
            )));
        }
        (spec.lower[k], spec.upper[k]) = (*lo, *hi);
    }
    Ok(())
}

/// `Model.fit`: the command line's `fit --data` (or `--breathing detect|FILE`).
pub fn fit_model(m: &Model, py: Python<'_>, a: FitArgs) -> PyResult<Fit> {
    let jac = JacobianKind::from_name(&a.jacobian).map_err(errors::value)?;
    let method = LmVariant::from_name(&a.solver).map_err(errors::fit)?;
    let solver = Options {
        sens_error_control: false,
        ..m.solver.clone()
    };
    let breathing = a.breathing.trim().to_string();
    if breathing != "regular" {
        return fit_breathing(m, py, a, jac, method, solver);
    }
    if a.waveform.trim() != "sine" || a.inspiratory_fraction.is_some() {
        return Err(errors::value(
            "waveform and inspiratory_fraction need breathing='detect' or a file of marked breaths",
        ));
    }
    let fitted = fitted(a.params.as_deref(), &MU_EST)?;
    let model = LungModel::resolve(m.scenario, &m.params, m.initial).map_err(errors::simulation)?;
    let mut spec = FitSpec::new(&model, &indices(&fitted), jac);
    spec.lm_variant = method;
    spec.integrator = solver;
    spec.truth_known = false;
    let (source, rec) = recording(&a.data)?;
    let needs = Needs {
        samples: fitted.len(),
        span: model.breath_period(),
    };
    let data = rec
        .window(&source, a.window.unwrap_or((2.0, 4.0)), needs)
        .map_err(errors::value)?;
    let (model, observed) = lung_observations(model, &data, &source).map_err(errors::value)?;
    let every: Vec<usize> = (0..observed.observations.y.len()).collect();
    let model = Observing::new(model, &every).map_err(errors::value)?;
    start_and_bounds(&mut spec, &fitted, &a)?;
    let observations = observed.observations;
    let result = py
        .detach(|| fit(&model, &spec, &observations))
        .map_err(errors::fit)?;
    let mut v = json::fit(&result);
    let warnings = sentences(&result);
    insert(&mut v, "scenario", m.scenario.name().into());
    insert(&mut v, "jacobian", jac.name().into());
    insert(&mut v, "solver", method.name().into());
    insert(&mut v, "samples", data.t.len().into());
    Ok(Fit {
        shared: result.params.len(),
        model,
        spec,
        observations,
        result,
        json: v,
        warnings,
    })
}

fn insert(v: &mut Value, key: &str, value: Value) {
    if let Some(o) = v.as_object_mut() {
        o.insert(key.to_string(), value);
    }
}

/// A breath-by-breath fit of the lung: each breath's onset and amplitude fitted beside the
/// mechanics.
fn fit_breathing(
    m: &Model,
    py: Python<'_>,
    a: FitArgs,
    jac: JacobianKind,
    method: LmVariant,
    solver: Options,
) -> PyResult<Fit> {
    let base = LungModel::resolve(m.scenario, &m.params, InitialPel::Published)
        .map_err(errors::simulation)?;
    let rec = recording(&a.data)?;
    let b = BreathingArgs {
        params: a.params.as_deref(),
        window: a.window,
        breathing: &a.breathing,
        waveform: &a.waveform,
        inspiratory_fraction: a.inspiratory_fraction,
        warmup: a.warmup,
    };
    let (f, json) = breathing_fit(py, &base, m.scenario.name(), &b, rec, (jac, method, solver))?;
    Ok(Fit {
        shared: f.shared,
        warnings: sentences(&f.shared_result()),
        model: f.model,
        spec: f.spec,
        observations: f.observations,
        result: f.result,
        json,
    })
}

/// The shared parameters of a breath-by-breath fit of model `M`: `params` (else the model's
/// defaults), without the drive's A_mus and RR.
fn breathing_shared<M: Catalogued<N>, const N: usize>(
    params: Option<&[String]>,
) -> PyResult<Vec<usize>> {
    let Some(list) = params else {
        let (names, _) = M::DESIGN_PARAMS.ok_or_else(|| {
            errors::value(format!(
                "model {} has no default parameters to fit breath by breath: name them with \
                 params=",
                M::NAME
            ))
        })?;
        return (names.iter())
            .map(|n| M::fittable(n).map_err(errors::value))
            .collect();
    };
    let mut out = Vec::new();
    for name in list.iter().map(|n| n.trim()) {
        if matches!(name, "Amus" | "RR") {
            return Err(errors::value(format!(
                "params: {name} does not enter a breathing pattern (each breath has its own \
                 amplitude and onset, fitted); leave it out"
            )));
        }
        let i = M::fittable(name).map_err(|e| errors::value(format!("params: {e}")))?;
        if out.contains(&i) {
            return Err(errors::value(format!(
                "params: parameter {name} is listed twice"
            )));
        }
        out.push(i);
    }
    if out.is_empty() {
        return Err(errors::value("params: the list names no parameters"));
    }
    Ok(out)
}

/// What a breath-by-breath fit was given besides its data and numerics.
pub struct BreathingArgs<'a> {
    pub params: Option<&'a [String]>,
    pub window: Option<(f64, f64)>,
    pub breathing: &'a str,
    pub waveform: &'a str,
    pub inspiratory_fraction: Option<f64>,
    pub warmup: f64,
}

/// A breath-by-breath fit of `base` (scenario `scenario` of model `M`) to the recording `rec`
/// (its source's name and its samples), as `fit --breathing` fits it, with its JSON.
pub fn breathing_fit<M: Breathable<N>, const N: usize>(
    py: Python<'_>,
    base: &M,
    scenario: &str,
    a: &BreathingArgs<'_>,
    (file, mut rec): (String, Recording),
    (jac, method, solver): (JacobianKind, LmVariant, Options),
) -> PyResult<(RecordingFit<RecordingModel<M, N>>, Value)>
where
    StateCount<N>: Dispatch,
{
    if !(a.warmup.is_finite() && (0.0..=20.0).contains(&a.warmup)) {
        return Err(errors::value(format!(
            "warmup {} must lie in 0 … 20 breaths",
            a.warmup
        )));
    }
    let waveform = Waveform::from_name(a.waveform).map_err(errors::value)?;
    let shared = breathing_shared::<M, N>(a.params)?;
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
    opts.jacobian = jac;
    opts.solver = solver;
    opts.method = method;
    let f = py
        .detach(|| fit_recording(base, &rec, &opts))
        .map_err(errors::fit)?;
    let v = json::breathing_fit(&f, M::NAME, scenario, jac, method);
    Ok((f, v))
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

#[pymethods]
impl Fit {
    /// The command line's `fit --json` object, as JSON text.
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.json).map_err(errors::value)
    }

    /// The fit's warnings as sentences (correlated pairs, estimates on a bound, a singular JᵀJ).
    fn warnings(&self) -> Vec<String> {
        self.warnings.clone()
    }

    /// Profile likelihoods of `params` (default: every reported fitted parameter), as the
    /// command line's `profile --json` (`{convention, threshold, profiles}`) JSON text.
    #[pyo3(signature = (params = None))]
    fn profile(&self, py: Python<'_>, params: Option<Vec<String>>) -> PyResult<String> {
        let which = profiled(&self.result, self.shared, params)?;
        let opts = ProfileOptions::default();
        let out = py
            .detach(|| {
                profile(
                    &self.model,
                    &self.spec,
                    &self.observations,
                    &self.result,
                    &which,
                    &opts,
                )
            })
            .map_err(errors::fit)?;
        profiles_json(&out)
    }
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
    let solver = Options {
        sens_error_control: false,
        ..crate::model::tolerances(rtol, atol)?
    };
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
        sentences(&self.fit.mechanics_result())
    }

    /// Profiles of `params` (names as fitted: shared ones, or `NAME@ID`; default the shared
    /// mechanics), as `profile --problem FILE --json`'s JSON text.
    #[pyo3(signature = (params = None))]
    fn profile(&self, py: Python<'_>, params: Option<Vec<String>>) -> PyResult<String> {
        let opts = ProfileOptions::default();
        let out = py
            .detach(|| self.fit.profile(params.as_deref(), &opts))
            .map_err(errors::problem)?;
        profiles_json(&out)
    }
}
