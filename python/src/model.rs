//! `Model`: one scenario of any model (`lung`, `foster`, `taa`) with its parameter values, and
//! what it computes: a solve (with a breathing pattern too), its sensitivities, each breath's
//! quantities, and fits to pseudo-data or a recording (regular or breath by breath).

use crate::errors;
use crate::fitting::{BreathingArgs, Fit, breathing_fit, regular_fit};
use nalgebra::DMatrix;
use neolung::breathing::file::Marked;
use neolung::breathing::generate::Variability;
use neolung::breathing::{Pattern, Waveform};
use neolung::config::InitialPelValue;
use neolung::data::channels::ChannelMap;
use neolung::data::exclude::Exclusions;
use neolung::data::{Recording, SIGNALS, Signal};
use neolung::fit::baseline::Baseline;
use neolung::fit::lm::Loss;
use neolung::fit::{JacobianKind, LmVariant, Noise};
use neolung::model::{MAX_DIRECTIONS, ParametricModel, solve};
use neolung::models::breathed::Breathable;
use neolung::models::catalogue::{Catalogued, simulate};
use neolung::models::fitting::{FitData, FitOptions, Start};
use neolung::models::foster::Foster;
use neolung::models::lung::LungModel;
use neolung::models::recording::{self, PatternSource};
use neolung::models::taa::Taa;
use neolung::ode::Options;
use neolung::report::model_json;
use neolung::sens::fd::{Coordinates, FdOptions, Scheme};
use neolung::sens::{Method, Sensitivities as LibSensitivities, StateSensitivities};
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyFloat, PyInt, PyString};
use std::path::{Path, PathBuf};

/// A model instance, one variant per model of the catalogue.
#[derive(Clone)]
pub(crate) enum Instance {
    // Boxed: the lung's constants are far larger than the others'.
    Lung(Box<LungModel>),
    Foster(Foster),
    Taa(Taa),
}

/// `$body` with `$m` the instance's model (each variant's type in turn).
macro_rules! with {
    ($inst:expr, $m:ident => $body:expr) => {
        match $inst {
            Instance::Lung(boxed) => {
                let $m = boxed.as_ref();
                $body
            }
            Instance::Foster($m) => $body,
            Instance::Taa($m) => $body,
        }
    };
}

/// A scenario of a model, resolved: its parameter values, initial state and integrator
/// settings.
#[pyclass(frozen, module = "neolung._neolung")]
pub struct Model {
    pub(crate) inst: Instance,
    pub(crate) scenario: &'static str,
    pub(crate) solver: Options,
}

/// `published`, `frc` or a number (cmH2O); `None` for the model's own start.
fn initial_value(value: Option<&Bound<'_, PyAny>>) -> PyResult<Option<InitialPelValue>> {
    let Some(v) = value else {
        return Ok(None);
    };
    if v.is_instance_of::<PyFloat>() || v.is_instance_of::<PyInt>() {
        return Ok(Some(InitialPelValue::Value(v.extract()?)));
    }
    if v.is_instance_of::<PyString>() {
        let s: String = v.extract()?;
        return Ok(Some(InitialPelValue::Keyword(s.trim().to_string())));
    }
    Err(errors::value(
        "initial_pel must be 'published', 'frc' or a number (cmH2O)",
    ))
}

/// Scenario `scenario` of model `M` with the assignments of `set` (in table units), starting
/// at `initial` (`None`: the model's own start), observing every recordable signal if `volume`.
fn build<M: Catalogued<N>, const N: usize>(
    scenario: &str,
    set: Option<&Bound<'_, PyDict>>,
    initial: Option<&InitialPelValue>,
    volume: bool,
) -> PyResult<(M, &'static str)> {
    let table = M::table();
    let s = table.scenario(scenario).map_err(errors::value)?;
    let mut values = table.scenario_values(s.name).map_err(errors::value)?;
    for (key, value) in set.into_iter().flat_map(|d| d.iter()) {
        let name: String = key.extract()?;
        let v: f64 = value
            .extract()
            .map_err(|_| errors::value(format!("set: the value of {name} must be a number")))?;
        (table.set(&mut values, &name, v)).map_err(|e| errors::value(format!("set: {e}")))?;
    }
    let model = M::condition(s.name, values, initial).map_err(errors::value)?;
    Ok((if volume { model.recording() } else { model }, s.name))
}

/// The integrator's defaults with the tolerances given, checked.
pub(crate) fn tolerances(rtol: Option<f64>, atol: Option<f64>) -> PyResult<Options> {
    let d = Options::default();
    let o = Options::with_tolerances(rtol.unwrap_or(d.rtol), atol.unwrap_or(d.atol));
    o.validate().map_err(errors::value)?;
    Ok(o)
}

/// One solve's arrays: `(t, x (n_t, n_x), y (n_t, n_y))`.
pub(crate) type SolveArrays<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
);

/// One solve of `model` at its values on `t`, the interpreter lock released, as arrays.
pub(crate) fn solve_arrays<'py, M: ParametricModel<N> + Sync, const N: usize>(
    py: Python<'py>,
    model: &M,
    t: &[f64],
    solver: &Options,
) -> PyResult<SolveArrays<'py>> {
    let p = model.parameter_values();
    let sol = py
        .detach(|| solve(model, &p, t, solver))
        .map_err(errors::model_solve)?;
    let (nt, ny) = (sol.t.len(), sol.observables.len());
    let x = Array2::from_shape_fn((nt, N), |(i, k)| sol.states[i][k]);
    let y = Array2::from_shape_fn((nt, ny), |(i, k)| sol.observables[k][i]);
    Ok((
        sol.t.into_pyarray(py),
        x.into_pyarray(py),
        y.into_pyarray(py),
    ))
}

/// `model`'s parameter values by name (all, or those of `names`), as a dict.
pub(crate) fn values_dict<'py, M: ParametricModel<N>, const N: usize>(
    py: Python<'py>,
    model: &M,
    names: Option<Vec<String>>,
) -> PyResult<Bound<'py, PyDict>> {
    let values = model.parameter_values();
    let d = PyDict::new(py);
    for n in names.unwrap_or_else(|| model.parameter_names()) {
        let i = model.parameter_index(&n).map_err(errors::value)?;
        d.set_item(&n, values.get(i).copied().unwrap_or(f64::NAN))?;
    }
    Ok(d)
}

/// Output times: finite, non-negative, non-decreasing, at least one.
pub(crate) fn times(t: &PyReadonlyArray1<'_, f64>) -> PyResult<Vec<f64>> {
    let t = t.as_slice().map_err(errors::value)?.to_vec();
    if t.is_empty() {
        return Err(errors::value("t: no output times"));
    }
    if let Some(i) = t.iter().position(|x| !(x.is_finite() && *x >= 0.0)) {
        return Err(errors::value(format!(
            "t[{i}] = {}: output times must be finite and ≥ 0 (the model starts at t = 0)",
            t[i]
        )));
    }
    if let Some(i) = t.windows(2).position(|w| w[1] < w[0]) {
        return Err(errors::value(format!(
            "t[{}] = {} < t[{i}] = {}: output times must not decrease",
            i + 1,
            t[i + 1],
            t[i]
        )));
    }
    Ok(t)
}

/// `ad`, `fd` (the paper's forward differences) or `central`, with an optional fixed step.
pub(crate) fn method(name: &str, fd_step: Option<f64>) -> PyResult<Method> {
    let fd = |scheme| Method::Fd(FdOptions::new(scheme, Coordinates::Log, fd_step));
    let m = match name.trim().to_ascii_lowercase().as_str() {
        "ad" if fd_step.is_some() => {
            return Err(errors::value(
                "fd_step applies to method 'fd' or 'central', not 'ad'",
            ));
        }
        "ad" => Method::Ad,
        "fd" | "forward" => fd(Scheme::Forward),
        "central" => fd(Scheme::Central),
        other => {
            return Err(errors::value(format!(
                "method '{other}' must be 'ad', 'fd' or 'central'"
            )));
        }
    };
    Ok(m)
}

/// A `(rows, columns)` matrix as a 2-D array.
pub(crate) fn matrix<'py>(py: Python<'py>, m: &DMatrix<f64>) -> Bound<'py, PyArray2<f64>> {
    let (r, c) = m.shape();
    Array2::from_shape_fn((r, c), |(i, j)| m[(i, j)]).into_pyarray(py)
}

/// The positions of the parameters a sensitivity analysis of `m` differentiates: `params`
/// (the lung's may include Pel0), else the analysed ones of non-zero value (a zero one, such as
/// A_pic of taa's preterm scenario, has no relative sensitivity to unscale); a zero value named
/// is refused.
fn sensitivity_params<M: Catalogued<N>, const N: usize>(
    m: &M,
    params: Option<Vec<String>>,
) -> PyResult<Vec<usize>> {
    let values = m.parameter_values();
    let zero = |i: usize| values.get(i).is_none_or(|v| *v == 0.0);
    let wrt = match params {
        Some(list) => M::sensitivity_params(&list.join(",")).map_err(errors::value)?,
        None => (M::sensitivity_params("all").map_err(errors::value)?)
            .into_iter()
            .filter(|&i| !zero(i))
            .collect(),
    };
    if let Some(&i) = wrt.iter().find(|&&i| zero(i)) {
        let names = m.parameter_names();
        return Err(errors::value(format!(
            "{} = 0: sensitivities are computed relative to the value (μ ∂y/∂μ) and cannot be \
             unscaled at 0; give it a non-zero value with set=",
            names.get(i).map_or("?", String::as_str)
        )));
    }
    Ok(wrt)
}

/// Sensitivities of any number of parameters with the states': AD in dual solves of at most
/// 21 directions, merged (each chunk is its own adaptive solve at the same output times).
fn chunked<M: ParametricModel<N>, const N: usize>(
    model: &M,
    wrt: &[usize],
    t: &[f64],
    method: &Method,
    opts: &Options,
) -> Result<LibSensitivities, neolung::sens::SensError> {
    let mut chunks = wrt.chunks(MAX_DIRECTIONS);
    let first = chunks.next().unwrap_or(&[]);
    let mut s = method.sensitivities(model, first, t, opts)?;
    for chunk in chunks {
        let more = method.sensitivities(model, chunk, t, opts)?;
        s = merge(s, more);
    }
    Ok(s)
}

/// The columns of `b` after those of `a` (same outputs and times).
fn merge(mut a: LibSensitivities, b: LibSensitivities) -> LibSensitivities {
    for (dk, ek) in a.d.iter_mut().zip(&b.d) {
        for (row, more) in dk.iter_mut().zip(ek) {
            row.extend_from_slice(more);
        }
    }
    a.states = match (a.states.take(), b.states) {
        (Some(x), Some(y)) if x.n == y.n => {
            let (n, pa, pb) = (x.n, x.params, y.params);
            let mut d = Vec::with_capacity(x.d.len() + y.d.len());
            for (ra, rb) in
                x.d.chunks_exact((n * pa).max(1))
                    .zip(y.d.chunks_exact((n * pb).max(1)))
            {
                d.extend_from_slice(ra);
                d.extend_from_slice(rb);
            }
            Some(StateSensitivities {
                n,
                params: pa + pb,
                x: x.x,
                d,
            })
        }
        _ => None,
    };
    a.params.extend(b.params);
    a.param_values.extend(b.param_values);
    a.wall_seconds += b.wall_seconds;
    a.stats += b.stats;
    a
}

/// Stretches of a recording, (t0, t1) in s.
pub(crate) type Stretches = Vec<(f64, f64)>;

/// A recording from a CSV or EDF file (its channels as `channels` names them, `SIGNAL=LABEL`
/// pairs) or from columns: `t`, `flow` and any of the signals a recording holds (`ppl`, `vrc`,
/// `vab`, `volume`), in the model's units; with the stretches of the file's annotations that
/// contain any of `annotations`.
pub(crate) fn recording_of(
    data: Option<PathBuf>,
    columns: Option<&Bound<'_, PyDict>>,
    channels: Option<Vec<(String, String)>>,
    annotations: &[String],
) -> PyResult<(String, Recording, Stretches)> {
    if data.is_none() && (channels.is_some() || !annotations.is_empty()) {
        return Err(errors::value(
            "channels and exclude_annotations apply to a recording file (data)",
        ));
    }
    match (data, columns) {
        (Some(path), None) => {
            let file = path.display().to_string();
            let pairs: Vec<String> = (channels.unwrap_or_default().iter())
                .map(|(s, l)| format!("{s}={l}"))
                .collect();
            let map = ChannelMap::parse(&pairs.join(",")).map_err(errors::value)?;
            let rec = Recording::read_with(&path, &map).map_err(errors::value)?;
            let mut stretches = Vec::new();
            for p in annotations {
                stretches.extend(rec.annotated(&file, p).map_err(errors::value)?);
            }
            Ok((file, rec, stretches))
        }
        (None, Some(cols)) => {
            let get = |name: &str| -> PyResult<Option<Vec<f64>>> {
                cols.get_item(name)?
                    .map(|v| v.extract::<Vec<f64>>())
                    .transpose()
            };
            let need = |name: &str| -> PyResult<Vec<f64>> {
                get(name)?.ok_or_else(|| errors::value(format!("data: no column '{name}'")))
            };
            let mut signals = Vec::new();
            for (name, _) in SIGNALS {
                if let Some(values) = get(name)? {
                    signals.push(Signal { name, values });
                }
            }
            let rec = Recording::from_columns("data", need("t")?, need("flow")?, signals)
                .map_err(errors::value)?;
            Ok(("data".into(), rec, Vec::new()))
        }
        _ => Err(errors::value(
            "give the recording as a CSV file or as columns, one of them",
        )),
    }
}

/// What [`Model::fit`] was given, resolved against model `M`'s table.
struct RegularArgs<'a> {
    params: Option<&'a [String]>,
    window: Option<(f64, f64)>,
    start: Option<&'a str>,
    start_values: &'a [(String, f64)],
    bounds: &'a [(String, (f64, f64))],
    pseudo: (f64, &'a str, u64),
    exclude: &'a [(f64, f64)],
}

/// The fitted parameters, the data and the options of a regular fit of `m`, as `fit` (the
/// command line) resolves them.
fn regular_setup<M: Catalogued<N>, const N: usize>(
    m: &M,
    a: &RegularArgs<'_>,
    recorded: Option<(String, Recording)>,
    mut opts: FitOptions,
) -> PyResult<(Vec<usize>, FitData, FitOptions)> {
    let table = M::table();
    let list = a.params.map(|names| names.join(","));
    let fitted = neolung::models::fitting::fitted_or_default::<M, N>(list.as_deref())
        .map_err(|e| errors::value(format!("params: {e}")))?;
    let (level, noise_kind, seed) = a.pseudo;
    let data = match recorded {
        Some((file, rec)) => {
            let ex = Exclusions::of(a.exclude.to_vec(), &rec).map_err(errors::value)?;
            FitData::recorded(m, &rec.without(&ex), &file, fitted.len(), a.window)
                .map_err(errors::value)?
        }
        None if !a.exclude.is_empty() => {
            return Err(errors::value(
                "exclude applies to a recording (data or columns)",
            ));
        }
        None if a.window.is_some() => {
            return Err(errors::value(
                "window applies to a recording: pseudo-data lie on the model's window",
            ));
        }
        None => FitData::Pseudo {
            level,
            noise: Noise::from_name(noise_kind).map_err(errors::value)?,
        },
    };
    let default = if matches!(data, FitData::Recorded(_)) {
        "nominal"
    } else {
        "perturbed"
    };
    opts.start = match a.start.unwrap_or(default).trim() {
        "nominal" => Start::Nominal,
        "perturbed" => Start::Perturbed,
        other => {
            return Err(errors::value(format!(
                "start '{other}': nominal, perturbed or a mapping of values"
            )));
        }
    };
    opts.seed = seed;
    for (name, v) in a.start_values {
        opts.start_at
            .push((table.index(name).map_err(errors::value)?, *v));
    }
    for (name, (lo, hi)) in a.bounds {
        opts.bounds
            .push((table.index(name).map_err(errors::value)?, *lo, *hi));
    }
    Ok((fitted, data, opts))
}

#[pymethods]
impl Model {
    #[new]
    #[pyo3(signature = (scenario, model = "lung", set = None, initial_pel = None, rtol = None, atol = None, volume = false))]
    fn new(
        scenario: &str,
        model: &str,
        set: Option<&Bound<'_, PyDict>>,
        initial_pel: Option<&Bound<'_, PyAny>>,
        rtol: Option<f64>,
        atol: Option<f64>,
        volume: bool,
    ) -> PyResult<Self> {
        let initial = initial_value(initial_pel)?;
        let i = initial.as_ref();
        let (inst, scenario) = match model.trim().to_ascii_lowercase().as_str() {
            "lung" => {
                build(scenario, set, i, volume).map(|(m, s)| (Instance::Lung(Box::new(m)), s))?
            }
            "foster" => build(scenario, set, i, volume).map(|(m, s)| (Instance::Foster(m), s))?,
            "taa" => build(scenario, set, i, volume).map(|(m, s)| (Instance::Taa(m), s))?,
            other => {
                return Err(errors::value(format!(
                    "unknown model '{other}' (the models: lung, foster, taa)"
                )));
            }
        };
        Ok(Model {
            inst,
            scenario,
            solver: tolerances(rtol, atol)?,
        })
    }

    /// The model's name.
    #[getter]
    fn model(&self) -> &'static str {
        with!(&self.inst, m => name_of(m))
    }

    /// The scenario's name.
    #[getter]
    fn scenario(&self) -> &'static str {
        self.scenario
    }

    /// The parameter vector's names (the table; the lung's then Pel0).
    #[getter]
    fn parameter_names(&self) -> Vec<String> {
        with!(&self.inst, m => m.parameter_names())
    }

    /// The observables' names.
    #[getter]
    fn observable_names(&self) -> Vec<String> {
        with!(&self.inst, m => m.observable_names())
    }

    /// The states' names.
    #[getter]
    fn state_names(&self) -> Vec<&'static str> {
        with!(&self.inst, m => states_of(m))
    }

    /// P_el where every solve starts (cmH2O): the published, the static balance's or the value.
    #[getter]
    fn initial_pel(&self) -> PyResult<f64> {
        with!(&self.inst, m => match m.initial_pel() {
            Some(v) => Ok(v),
            None => m.balance().map(|b| b.0).map_err(errors::value),
        })
    }

    /// The parameter values by name (all, or those of `names`), as a dict.
    #[pyo3(signature = (names = None))]
    fn parameter_values<'py>(
        &self,
        py: Python<'py>,
        names: Option<Vec<String>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        with!(&self.inst, m => values_dict(py, m, names))
    }

    /// One solve at the output times `t`: `(t, x (n_t, n_x), y (n_t, n_y))`.
    fn simulate<'py>(
        &self,
        py: Python<'py>,
        t: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<SolveArrays<'py>> {
        let t = times(&t)?;
        with!(&self.inst, m => solve_arrays(py, m, &t, &self.solver))
    }

    /// One solve breathing a pattern (`simulate --breathing`): `regular`, `variable` (with
    /// `period_cv`, `amplitude_cv`, sighs at `sighs` and `pauses` `(at, length)`, drawn from
    /// `seed`) or a CSV file of marked breaths. `(t, x, y, onsets, amplitudes)`.
    #[pyo3(signature = (t, breathing, waveform = "sine", inspiratory_fraction = 0.4, seed = 2019, period_cv = 0.15, amplitude_cv = 0.10, sighs = None, pauses = None))]
    #[allow(clippy::too_many_arguments)]
    fn simulate_breathing<'py>(
        &self,
        py: Python<'py>,
        t: PyReadonlyArray1<'_, f64>,
        breathing: &str,
        waveform: &str,
        inspiratory_fraction: f64,
        seed: u64,
        period_cv: f64,
        amplitude_cv: f64,
        sighs: Option<Vec<f64>>,
        pauses: Option<Vec<(f64, f64)>>,
    ) -> PyResult<BreathingArrays<'py>> {
        let t = times(&t)?;
        let waveform = Waveform::from_name(waveform).map_err(errors::value)?;
        let variability = Variability {
            period_cv,
            amplitude_cv,
            sighs_at: sighs.unwrap_or_default(),
            pauses: pauses.unwrap_or_default(),
            ..Variability::default()
        };
        let source = pattern_source(breathing, variability)?;
        let span = (
            t.first().copied().unwrap_or(0.0),
            t.last().copied().unwrap_or(0.0),
        );
        with!(&self.inst, m => {
            let p = recording::pattern(&source, waveform, inspiratory_fraction, m, span, seed)
                .map_err(errors::fit)?;
            breathing_arrays(py, m, m.observable_names().len(), &t, &p, &self.solver)
        })
    }

    /// Sensitivities of the states and observables at `t` with respect to `params` (default:
    /// the analysed ones of non-zero value, the lung's 20 in the paper's order), by `method`.
    #[pyo3(signature = (t, params = None, method = "ad", fd_step = None, error_control = true))]
    fn sensitivities(
        &self,
        py: Python<'_>,
        t: PyReadonlyArray1<'_, f64>,
        params: Option<Vec<String>>,
        method: &str,
        fd_step: Option<f64>,
        error_control: bool,
    ) -> PyResult<Sensitivities> {
        let t = times(&t)?;
        let method = self::method(method, fd_step)?;
        let mut solver = self.solver.clone();
        solver.sens_error_control = error_control;
        let parts = with!(&self.inst, m => {
            let wrt = sensitivity_params(m, params)?;
            py.detach(|| chunked(m, &wrt, &t, &method, &solver).map(Parts::new))
                .map_err(errors::sens)?
        });
        Ok(Sensitivities::new(
            py,
            parts,
            method.name(),
            self.state_names(),
        ))
    }

    /// Each whole breath's quantities over `t_end` s (as `simulate --model M --json`), JSON.
    #[pyo3(signature = (t_end = 5.0))]
    fn breaths(&self, py: Python<'_>, t_end: f64) -> PyResult<String> {
        if !(t_end.is_finite() && t_end > 0.0) {
            return Err(errors::value("t_end must be positive"));
        }
        let v = with!(&self.inst, m => {
            let s = table_of(m).scenario(self.scenario).map_err(errors::value)?;
            let sim = py.detach(|| simulate(m, t_end, 0.01, &self.solver)).map_err(errors::model_solve)?;
            simulation_json(m, s, &sim)
        });
        crate::analysis::text(&v)
    }

    /// Fits `params` (default: the model's, the lung's μ_est) to a CSV file (`data`), columns
    /// (`columns`: `t`, `flow` and any of the model's signals) on `window`, or (neither)
    /// pseudo-data with `noise`, `noise_kind` and `seed`; from `start` (`nominal`, `perturbed`)
    /// with `start_values` over it, within `bounds` (default 0.5–2 × the start), as `fit`; a
    /// recorded volume with `volume_baseline` (`linear`, `offset` or `none`).
    #[pyo3(signature = (params = None, data = None, columns = None, window = None, jacobian = "ad", start = None, start_values = None, bounds = None, solver = "scaled", noise = 0.01, noise_kind = "additive", seed = 2019, loss = "linear", loss_scale = 3.0, exclude = None, channels = None, exclude_annotations = None, volume_baseline = "linear"))]
    #[allow(clippy::too_many_arguments)]
    fn fit(
        &self,
        py: Python<'_>,
        params: Option<Vec<String>>,
        data: Option<PathBuf>,
        columns: Option<&Bound<'_, PyDict>>,
        window: Option<(f64, f64)>,
        jacobian: &str,
        start: Option<&str>,
        start_values: Option<Vec<(String, f64)>>,
        bounds: Option<Vec<(String, (f64, f64))>>,
        solver: &str,
        noise: f64,
        noise_kind: &str,
        seed: u64,
        loss: &str,
        loss_scale: f64,
        exclude: Option<Vec<(f64, f64)>>,
        channels: Option<Vec<(String, String)>>,
        exclude_annotations: Option<Vec<String>>,
        volume_baseline: &str,
    ) -> PyResult<Fit> {
        let mut exclude = exclude.unwrap_or_default();
        let mut opts = FitOptions::default();
        opts.volume_baseline = Baseline::from_name(volume_baseline).map_err(errors::value)?;
        opts.jacobian = JacobianKind::from_name(jacobian).map_err(errors::value)?;
        opts.lm_variant = LmVariant::from_name(solver).map_err(errors::fit)?;
        opts.loss = Loss::from_name(loss).map_err(errors::value)?;
        opts.loss_scale = loss_scale;
        opts.integrator = self.solver.clone();
        let annotations = exclude_annotations.unwrap_or_default();
        let recorded = match (&data, columns) {
            (None, None) if channels.is_none() && annotations.is_empty() => None,
            _ => {
                let (file, rec, annotated) = recording_of(data, columns, channels, &annotations)?;
                exclude.extend(annotated);
                Some((file, rec))
            }
        };
        let (start_values, bounds) = (start_values.unwrap_or_default(), bounds.unwrap_or_default());
        let a = RegularArgs {
            params: params.as_deref(),
            window,
            start,
            start_values: &start_values,
            bounds: &bounds,
            pseudo: (noise, noise_kind, seed),
            exclude: &exclude,
        };
        with!(&self.inst, m => {
            let (fitted, data, opts) = regular_setup(m, &a, recorded, opts)?;
            regular_fit(py, m, self.scenario, &fitted, &data, &opts)
        })
    }

    /// Fits a recording breath by breath (as `fit --breathing`): `data` a CSV file or
    /// `columns` (`t`, `flow` and any of `ppl`, `vrc`, `vab`, `volume`); `breathing` `detect` or a
    /// file of marked breaths; `params` the shared mechanics (default: the model's).
    #[pyo3(signature = (breathing, data = None, columns = None, params = None, window = None, waveform = "sine", inspiratory_fraction = None, warmup = 3.0, jacobian = "ad", solver = "scaled", min_apnea = 3.0, loss = "linear", loss_scale = 3.0, exclude = None, channels = None, exclude_annotations = None, volume_baseline = "linear"))]
    #[allow(clippy::too_many_arguments)]
    fn fit_breathing(
        &self,
        py: Python<'_>,
        breathing: &str,
        data: Option<PathBuf>,
        columns: Option<&Bound<'_, PyDict>>,
        params: Option<Vec<String>>,
        window: Option<(f64, f64)>,
        waveform: &str,
        inspiratory_fraction: Option<f64>,
        warmup: f64,
        jacobian: &str,
        solver: &str,
        min_apnea: f64,
        loss: &str,
        loss_scale: f64,
        exclude: Option<Vec<(f64, f64)>>,
        channels: Option<Vec<(String, String)>>,
        exclude_annotations: Option<Vec<String>>,
        volume_baseline: &str,
    ) -> PyResult<Fit> {
        let jac = JacobianKind::from_name(jacobian).map_err(errors::value)?;
        let method = LmVariant::from_name(solver).map_err(errors::fit)?;
        let mut numerics = self.solver.clone();
        numerics.sens_error_control = false;
        let annotations = exclude_annotations.unwrap_or_default();
        let (file, rec, annotated) = recording_of(data, columns, channels, &annotations)?;
        let rec = (file, rec);
        let a = BreathingArgs {
            params: params.as_deref(),
            window,
            breathing,
            waveform,
            inspiratory_fraction,
            warmup,
            min_apnea,
            loss: (Loss::from_name(loss).map_err(errors::value)?, loss_scale),
            exclude: [exclude.unwrap_or_default(), annotated].concat(),
            volume_baseline: Baseline::from_name(volume_baseline).map_err(errors::value)?,
        };
        let how = (jac, method, numerics);
        with!(&self.inst, m => breathing_fit(py, m, self.scenario, &a, rec, how))
    }
}

fn name_of<M: Catalogued<N>, const N: usize>(_: &M) -> &'static str {
    M::NAME
}

fn states_of<M: Catalogued<N>, const N: usize>(_: &M) -> Vec<&'static str> {
    M::STATE_NAMES.to_vec()
}

fn table_of<M: Catalogued<N>, const N: usize>(_: &M) -> neolung::models::table::Table {
    M::table()
}

fn simulation_json<M: Catalogued<N>, const N: usize>(
    _: &M,
    s: &neolung::models::table::ScenarioDef,
    sim: &neolung::models::catalogue::Simulation<N>,
) -> serde_json::Value {
    model_json::simulation::<M, N>(s, sim)
}

fn scenarios_of<M: Catalogued<N>, const N: usize>() -> PyResult<String> {
    crate::analysis::text(&model_json::scenarios::<M, N>())
}

/// `neolung scenarios --model M --json` of any model.
#[pyfunction]
#[pyo3(signature = (model = "lung"))]
pub fn scenarios(model: &str) -> PyResult<String> {
    neolung::for_model!(model, M, N => scenarios_of::<M, N>(),
    other => Err(errors::value(format!(
        "unknown model '{other}' (the models: lung, foster, taa)"
    ))))
}

/// Sensitivities of one solve: the states' and the observables', and the paper's Ŝ.
#[pyclass(frozen, module = "neolung._neolung")]
pub struct Sensitivities {
    /// The observables' part (what Ŝ is made of).
    observed: LibSensitivities,
    t: Py<PyArray1<f64>>,
    x: Py<PyArray2<f64>>,
    y: Py<PyArray2<f64>>,
    sx: Py<PyArray3<f64>>,
    sy: Py<PyArray3<f64>>,
    method: &'static str,
    states: Vec<&'static str>,
}

/// The parts of [`Sensitivities`], built without the interpreter: the arrays in C order.
pub(crate) struct Parts {
    observed: LibSensitivities,
    x: Array2<f64>,
    y: Array2<f64>,
    sx: Array3<f64>,
    sy: Array3<f64>,
}

impl Parts {
    pub(crate) fn new(mut s: LibSensitivities) -> Parts {
        let (nt, np) = (s.t.len(), s.params.len());
        let states = s.states.take().unwrap_or_default();
        let nx = states.n;
        let mu = &s.param_values;
        // Unscaled: the relative μ_j ∂x/∂μ_j over μ_j (no μ_j is zero: refused before).
        let mut sx = Vec::with_capacity(states.d.len());
        for row in states.d.chunks_exact((nx * np).max(1)) {
            for (part, &m) in row.chunks_exact(nx.max(1)).zip(mu) {
                sx.extend(part.iter().map(|v| v / m));
            }
        }
        let ny = s.y.len();
        let mut y = Vec::with_capacity(nt * ny);
        let mut sy = Vec::with_capacity(nt * np * ny);
        for i in 0..nt {
            y.extend(s.y.iter().map(|yk| yk[i]));
            for (j, &m) in mu.iter().enumerate() {
                sy.extend(s.d.iter().map(|dk| dk[i][j] / m));
            }
        }
        Parts {
            x: Array2::from_shape_vec((nt, nx), states.x).unwrap_or_default(),
            y: Array2::from_shape_vec((nt, ny), y).unwrap_or_default(),
            sx: Array3::from_shape_vec((nt, np, nx), sx).unwrap_or_default(),
            sy: Array3::from_shape_vec((nt, np, ny), sy).unwrap_or_default(),
            observed: s,
        }
    }
}

impl Sensitivities {
    pub(crate) fn new(
        py: Python<'_>,
        p: Parts,
        method: &'static str,
        states: Vec<&'static str>,
    ) -> Self {
        Sensitivities {
            states,
            t: p.observed.t.clone().into_pyarray(py).unbind(),
            x: p.x.into_pyarray(py).unbind(),
            y: p.y.into_pyarray(py).unbind(),
            sx: p.sx.into_pyarray(py).unbind(),
            sy: p.sy.into_pyarray(py).unbind(),
            observed: p.observed,
            method,
        }
    }
}

#[pymethods]
impl Sensitivities {
    /// Output times (n_t,).
    #[getter]
    fn t(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        self.t.clone_ref(py)
    }
    /// States (n_t, n_x).
    #[getter]
    fn x(&self, py: Python<'_>) -> Py<PyArray2<f64>> {
        self.x.clone_ref(py)
    }
    /// Observables (n_t, n_y).
    #[getter]
    fn y(&self, py: Python<'_>) -> Py<PyArray2<f64>> {
        self.y.clone_ref(py)
    }
    /// ∂x/∂μ (n_t, n_p, n_x), unscaled.
    #[getter]
    fn sx(&self, py: Python<'_>) -> Py<PyArray3<f64>> {
        self.sx.clone_ref(py)
    }
    /// ∂y/∂μ (n_t, n_p, n_y), unscaled.
    #[getter]
    fn sy(&self, py: Python<'_>) -> Py<PyArray3<f64>> {
        self.sy.clone_ref(py)
    }
    /// The parameters, in the order of the middle axis.
    #[getter]
    fn parameter_names(&self) -> Vec<String> {
        self.observed.params.clone()
    }
    /// Their values.
    #[getter]
    fn parameter_values(&self) -> Vec<f64> {
        self.observed.param_values.clone()
    }
    /// The states' names.
    #[getter]
    fn state_names(&self) -> Vec<&'static str> {
        self.states.clone()
    }
    /// The observables' names.
    #[getter]
    fn observable_names(&self) -> Vec<String> {
        self.observed.outputs.clone()
    }
    /// `ad`, `fd` or `central`.
    #[getter]
    fn method(&self) -> &'static str {
        self.method
    }
    /// Integrator steps taken (summed over the solves of finite differences).
    #[getter]
    fn steps(&self) -> usize {
        self.observed.stats.steps
    }
    /// The library's own wall time for the computation (s).
    #[getter]
    fn wall_seconds(&self) -> f64 {
        self.observed.wall_seconds
    }

    /// The paper's relative scaled matrix Ŝ on `window` (s): rows observable by observable (each
    /// scaled by its max |y| on the window) over the window's times, a column per parameter.
    #[pyo3(signature = (window = (2.0, 4.0)))]
    fn scaled<'py>(
        &self,
        py: Python<'py>,
        window: (f64, f64),
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let m = self.observed.scaled_matrix(window).map_err(errors::sens)?;
        Ok(matrix(py, &m))
    }
}

/// The pattern of `simulate_breathing`: regular, variable or a file of marked breaths.
pub(crate) fn pattern_source(breathing: &str, variability: Variability) -> PyResult<PatternSource> {
    Ok(match breathing.trim() {
        "regular" => PatternSource::Regular,
        "variable" => PatternSource::Variable(variability),
        file => PatternSource::Marked(Marked::read(Path::new(file)).map_err(errors::value)?),
    })
}

/// `simulate_breathing` of one model: the times, states, the first `observed` of its recorded
/// signals (its observables) and the pattern.
pub(crate) fn breathing_arrays<'py, M: Breathable<N>, const N: usize>(
    py: Python<'py>,
    m: &M,
    observed: usize,
    t: &[f64],
    p: &Pattern,
    solver: &Options,
) -> PyResult<BreathingArrays<'py>> {
    let sim = py
        .detach(|| recording::simulate_pattern(m, p, t, solver))
        .map_err(errors::fit)?;
    let recorded = sim.recorded::<M>().map_err(errors::fit)?;
    let ny = observed;
    let (nt, nx) = (sim.t.len(), N);
    let x = Array2::from_shape_fn((nt, nx), |(i, k)| sim.states[i][k]);
    let y = Array2::from_shape_fn((nt, ny), |(i, k)| recorded[k].1[i]);
    Ok((
        sim.t.into_pyarray(py),
        x.into_pyarray(py),
        y.into_pyarray(py),
        p.onsets().to_vec(),
        p.amplitudes().to_vec(),
    ))
}

pub(crate) type BreathingArrays<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Vec<f64>,
    Vec<f64>,
);
