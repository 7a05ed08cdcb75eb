//! `Model`: one scenario of the lung model with its parameter values, and what it computes
//! directly: a solve and its sensitivities.

use crate::errors;
use crate::fitting::{Data, Fit, FitArgs, fit_model};
use nalgebra::DMatrix;
use neolung::breathing::file::Marked;
use neolung::breathing::generate::Variability;
use neolung::breathing::{Pattern, Waveform};
use neolung::model::{ParametricModel, solve};
use neolung::models::breathed::Breathable;
use neolung::models::lung::model::STATE_NAMES;
use neolung::models::lung::params::{MU_INC, ParamId, ParamSet};
use neolung::models::lung::scenario::Scenario;
use neolung::models::lung::simulation::InitialPel;
use neolung::models::lung::{LungModel, SensParam};
use neolung::models::recording::{self, PatternSource};
use neolung::ode::Options;
use neolung::sens::fd::{Coordinates, FdOptions, Scheme};
use neolung::sens::{Method, Sensitivities as LibSensitivities};
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyFloat, PyInt, PyString};
use std::path::Path;
use std::path::PathBuf;

/// A scenario of the lung model, resolved: its parameter table, initial P_el and integrator
/// settings.
#[pyclass(frozen, module = "neolung._neolung")]
pub struct Model {
    pub(crate) scenario: Scenario,
    pub(crate) params: ParamSet,
    pub(crate) initial: InitialPel,
    pub(crate) solver: Options,
    pub(crate) model: LungModel,
}

/// `published`, `frc`, or a number (cmH2O).
fn initial_pel(value: Option<&Bound<'_, PyAny>>) -> PyResult<InitialPel> {
    let Some(v) = value else {
        return Ok(InitialPel::Published);
    };
    if v.is_instance_of::<PyFloat>() || v.is_instance_of::<PyInt>() {
        let x: f64 = v.extract()?;
        return InitialPel::parse(&x.to_string()).map_err(errors::value);
    }
    if v.is_instance_of::<PyString>() {
        let s: String = v.extract()?;
        return InitialPel::parse(&s).map_err(errors::value);
    }
    Err(errors::value(
        "initial_pel must be 'published', 'frc' or a number (cmH2O)",
    ))
}

/// The parameter table of `scenario` with the assignments of `set` (in table units).
fn parameter_set(scenario: Scenario, set: Option<&Bound<'_, PyDict>>) -> PyResult<ParamSet> {
    let mut p = scenario.params();
    for (key, value) in set.into_iter().flat_map(|d| d.iter()) {
        let name: String = key.extract()?;
        let v: f64 = value
            .extract()
            .map_err(|_| errors::value(format!("set: the value of {name} must be a number")))?;
        let id = ParamId::from_name(&name).map_err(errors::value)?;
        p.set(id, v)
            .map_err(|e| errors::value(format!("set {name} = {v}: {e}")))?;
    }
    Ok(p)
}

/// The integrator's defaults with the tolerances given, checked.
pub(crate) fn tolerances(rtol: Option<f64>, atol: Option<f64>) -> PyResult<Options> {
    let d = Options::default();
    let o = Options::with_tolerances(rtol.unwrap_or(d.rtol), atol.unwrap_or(d.atol));
    o.validate().map_err(errors::value)?;
    Ok(o)
}

/// Output times: finite, non-negative, non-decreasing, at least one.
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
    let fd = |scheme| {
        Method::Fd(FdOptions {
            scheme,
            coordinates: Coordinates::Log,
            step: fd_step,
        })
    };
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
        if model.trim() != "lung" {
            return Err(errors::value(format!(
                "unknown model '{model}' (the models: lung)"
            )));
        }
        let scenario = Scenario::from_name(scenario).map_err(errors::value)?;
        let params = parameter_set(scenario, set)?;
        let initial = self::initial_pel(initial_pel)?;
        let solver = tolerances(rtol, atol)?;
        let mut m = LungModel::resolve(scenario, &params, initial).map_err(errors::simulation)?;
        if volume {
            m = m.with_relative_volume();
        }
        Ok(Model {
            scenario,
            params,
            initial,
            solver,
            model: m,
        })
    }

    /// The scenario's name.
    #[getter]
    fn scenario(&self) -> &'static str {
        self.scenario.name()
    }

    /// The parameter vector's names (the table, then Pel0).
    #[getter]
    fn parameter_names(&self) -> Vec<String> {
        self.model.parameter_names()
    }

    /// The observables' names.
    #[getter]
    fn observable_names(&self) -> Vec<String> {
        self.model.observable_names()
    }

    /// The states' names.
    #[getter]
    fn state_names(&self) -> Vec<&'static str> {
        STATE_NAMES.to_vec()
    }

    /// The initial P_el (cmH2O) this model starts from.
    #[getter]
    fn initial_pel(&self) -> f64 {
        self.model.pel0()
    }

    /// The parameter values by name (all, or those of `names`), as a dict.
    #[pyo3(signature = (names = None))]
    fn parameter_values<'py>(
        &self,
        py: Python<'py>,
        names: Option<Vec<String>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        values_dict(py, &self.model, names)
    }

    /// One solve at the output times `t`: `(t, x (n_t, n_x), y (n_t, n_y))`.
    fn simulate<'py>(
        &self,
        py: Python<'py>,
        t: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<SolveArrays<'py>> {
        solve_arrays(py, &self.model, &times(&t)?, &self.solver)
    }

    /// One solve breathing a pattern (`simulate --breathing`): `regular`, `variable` (with
    /// `period_cv`, `amplitude_cv` and sighs at `sighs`, drawn from `seed`) or a CSV file of
    /// marked breaths. `(t, x, y, onsets, amplitudes)`.
    #[pyo3(signature = (t, breathing, waveform = "sine", inspiratory_fraction = 0.4, seed = 2019, period_cv = 0.15, amplitude_cv = 0.10, sighs = None))]
    #[allow(clippy::too_many_arguments, clippy::type_complexity)]
    fn simulate_breathing<'py>(
        &self,
        py: Python<'py>,
        t: PyReadonlyArray1<'py, f64>,
        breathing: &str,
        waveform: &str,
        inspiratory_fraction: f64,
        seed: u64,
        period_cv: f64,
        amplitude_cv: f64,
        sighs: Option<Vec<f64>>,
    ) -> PyResult<BreathingArrays<'py>> {
        let t = times(&t)?;
        let waveform = Waveform::from_name(waveform).map_err(errors::value)?;
        let variability = Variability {
            period_cv,
            amplitude_cv,
            sighs_at: sighs.unwrap_or_default(),
            ..Variability::default()
        };
        let source = pattern_source(breathing, variability)?;
        let span = (
            t.first().copied().unwrap_or(0.0),
            t.last().copied().unwrap_or(0.0),
        );
        let base = LungModel::resolve(self.scenario, &self.params, InitialPel::Published)
            .map_err(errors::simulation)?;
        let p = recording::pattern(&source, waveform, inspiratory_fraction, &base, span, seed)
            .map_err(errors::fit)?;
        let observed = self.model.observable_names().len();
        breathing_arrays(py, &base, observed, &t, &p, &self.solver)
    }

    /// Sensitivities of the states and observables at `t` with respect to `params` (default:
    /// the 20 analysed), by `method`.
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
        let wrt: Vec<SensParam> = match params {
            Some(list) => (list.iter())
                .map(|n| SensParam::parse(n))
                .collect::<Result<_, _>>()
                .map_err(errors::value)?,
            None => MU_INC.map(SensParam::Param).to_vec(),
        };
        let method = self::method(method, fd_step)?;
        let idx = SensParam::indices(&wrt);
        let values = self.model.parameter_values();
        for (&i, p) in idx.iter().zip(&wrt) {
            if values.get(i).is_none_or(|v| *v == 0.0) {
                return Err(errors::value(format!(
                    "{p} = 0: sensitivities are computed relative to the value (μ ∂y/∂μ) and \
                     cannot be unscaled at 0; give it a non-zero value with set="
                )));
            }
        }
        let solver = Options {
            sens_error_control: error_control,
            ..self.solver.clone()
        };
        let parts = py
            .detach(|| {
                let s = method.sensitivities(&self.model, &idx, &t, &solver)?;
                Ok(Parts::new(s))
            })
            .map_err(errors::sens)?;
        Ok(Sensitivities::new(
            py,
            parts,
            method.name(),
            STATE_NAMES.to_vec(),
        ))
    }

    /// Fits a recording: a CSV file (`data`) or columns `t`, `flow`, `ppl` (and `volume`).
    #[pyo3(signature = (data = None, t = None, flow = None, ppl = None, volume = None, params = None, window = None, jacobian = "ad", start = None, bounds = None, solver = "scaled", breathing = "regular", waveform = "sine", inspiratory_fraction = None, warmup = 3.0))]
    #[allow(clippy::too_many_arguments)]
    fn fit(
        &self,
        py: Python<'_>,
        data: Option<PathBuf>,
        t: Option<PyReadonlyArray1<'_, f64>>,
        flow: Option<PyReadonlyArray1<'_, f64>>,
        ppl: Option<PyReadonlyArray1<'_, f64>>,
        volume: Option<PyReadonlyArray1<'_, f64>>,
        params: Option<Vec<String>>,
        window: Option<(f64, f64)>,
        jacobian: &str,
        start: Option<Vec<(String, f64)>>,
        bounds: Option<Vec<(String, (f64, f64))>>,
        solver: &str,
        breathing: &str,
        waveform: &str,
        inspiratory_fraction: Option<f64>,
        warmup: f64,
    ) -> PyResult<Fit> {
        let column = |a: &PyReadonlyArray1<'_, f64>| -> PyResult<Vec<f64>> {
            Ok(a.as_slice().map_err(errors::value)?.to_vec())
        };
        let data = match (data, t, flow, ppl) {
            (Some(path), None, None, None) if volume.is_none() => Data::File(path),
            (None, Some(t), Some(f), Some(p)) => Data::Columns(
                column(&t)?,
                column(&f)?,
                column(&p)?,
                volume.as_ref().map(column).transpose()?,
            ),
            _ => {
                return Err(errors::value(
                    "give the data as a CSV file, or as the columns t, flow and ppl (and volume)",
                ));
            }
        };
        let args = FitArgs {
            data,
            params,
            window,
            jacobian: jacobian.into(),
            start: start.unwrap_or_default(),
            bounds: bounds.unwrap_or_default(),
            solver: solver.into(),
            breathing: breathing.into(),
            waveform: waveform.into(),
            inspiratory_fraction,
            warmup,
        };
        fit_model(self, py, args)
    }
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
