//! `CatalogModel`: a scenario of a model of the catalogue besides the lung (`foster`, `taa`),
//! with what the command line's `--model` gives: a solve, its sensitivities, each breath's
//! quantities, a fit, and (module functions) identify, gsa and the scenarios.

use crate::analysis::text;
use crate::errors;
use crate::fitting::{BreathingArgs, breathing_fit, profiled, profiles_json};
use crate::model::{
    BreathingArrays, Parts, Sensitivities, SolveArrays, breathing_arrays, method, pattern_source,
    solve_arrays, times, tolerances, values_dict,
};
use neolung::breathing::Waveform;
use neolung::breathing::generate::Variability;
use neolung::data::{Recording, SIGNALS, Signal};
use neolung::fit::LmVariant;
use neolung::fit::profile::ProfileOptions;
use neolung::fit::profile::profile;
use neolung::fit::{JacobianKind, Noise};
use neolung::model::{MAX_DIRECTIONS, ParametricModel};
use neolung::models::analysis::{self, FitData, Start};
use neolung::models::catalogue::{Catalogued, simulate};
use neolung::models::foster::Foster;
use neolung::models::recording::{self, RecordingFit, RecordingModel};
use neolung::models::taa::Taa;
use neolung::ode::Options;
use neolung::report::model_json;
use neolung::sens::{Method, Sensitivities as LibSensitivities, StateSensitivities};
use numpy::PyReadonlyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

/// The model instance.
#[derive(Clone)]
enum Instance {
    Foster(Foster),
    Taa(Taa),
}

macro_rules! with {
    ($inst:expr, $m:ident => $body:expr) => {
        match $inst {
            Instance::Foster($m) => $body,
            Instance::Taa($m) => $body,
        }
    };
}

macro_rules! with_type {
    ($name:expr, $f:ident($($arg:expr),*)) => {
        match $name {
            "foster" => $f::<Foster, 4>($($arg),*),
            "taa" => $f::<Taa, 5>($($arg),*),
            other => Err(errors::value(format!("unknown model '{other}' (the models: lung, foster, taa)"))),
        }
    };
}

/// A scenario of `foster` or `taa` with its parameter values.
#[pyclass(frozen, module = "neolung._neolung")]
pub struct CatalogModel {
    inst: Instance,
    scenario: &'static str,
    solver: Options,
}

fn build<M: Catalogued<N>, const N: usize>(
    scenario: &str,
    set: Option<&Bound<'_, PyDict>>,
    initial_pel: Option<f64>,
) -> PyResult<(M, &'static str)> {
    let table = M::table();
    let s = table.scenario(scenario).map_err(errors::value)?;
    let mut values = table.scenario_values(s.name).map_err(errors::value)?;
    for (key, value) in set.into_iter().flat_map(|d| d.iter()) {
        let name: String = key.extract()?;
        let v: f64 = value.extract()?;
        table
            .assign(&mut values, &format!("{name}={v}"))
            .map_err(errors::value)?;
    }
    let model = M::at(values).and_then(|m| m.with_initial_pel(initial_pel));
    Ok((model.map_err(errors::value)?, s.name))
}

type Built = PyResult<(Instance, &'static str)>;

fn foster(scenario: &str, set: Option<&Bound<'_, PyDict>>, pel: Option<f64>) -> Built {
    build::<Foster, 4>(scenario, set, pel).map(|(m, s)| (Instance::Foster(m), s))
}

fn taa(scenario: &str, set: Option<&Bound<'_, PyDict>>, pel: Option<f64>) -> Built {
    build::<Taa, 5>(scenario, set, pel).map(|(m, s)| (Instance::Taa(m), s))
}

/// Sensitivities of any number of parameters with the states': AD in dual solves of at most
/// 21 directions, merged (each chunk is its own adaptive solve at the same output times).
fn sensitivities<M: ParametricModel<N>, const N: usize>(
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

/// A fit's recording (a CSV file or columns, as [`recording_of`]) on the model's window, as the
/// model observes it; `None` without either (pseudo-data).
fn fit_data<M: Catalogued<N>, const N: usize>(
    model: &M,
    fitted: usize,
    data: Option<PathBuf>,
    columns: Option<&Bound<'_, PyDict>>,
) -> PyResult<Option<FitData>> {
    if data.is_none() && columns.is_none() {
        return Ok(None);
    }
    let (file, rec) = recording_of(data, columns)?;
    let data = FitData::recorded(model, &rec, &file, fitted).map_err(errors::value)?;
    Ok(Some(data))
}

#[pymethods]
impl CatalogModel {
    #[new]
    #[pyo3(signature = (model, scenario, set = None, rtol = None, atol = None, initial_pel = None))]
    fn new(
        model: &str,
        scenario: &str,
        set: Option<&Bound<'_, PyDict>>,
        rtol: Option<f64>,
        atol: Option<f64>,
        initial_pel: Option<f64>,
    ) -> PyResult<Self> {
        let (inst, scenario) = match model.trim() {
            "foster" => foster(scenario, set, initial_pel)?,
            "taa" => taa(scenario, set, initial_pel)?,
            other => {
                return Err(errors::value(format!(
                    "unknown model '{other}' (the models: lung, foster, taa)"
                )));
            }
        };
        Ok(CatalogModel {
            inst,
            scenario,
            solver: tolerances(rtol, atol)?,
        })
    }

    /// The scenario's name.
    #[getter]
    fn scenario(&self) -> &'static str {
        self.scenario
    }

    /// The parameter names (the model's table).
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
        match &self.inst {
            Instance::Foster(_) => Foster::STATE_NAMES.to_vec(),
            Instance::Taa(_) => Taa::STATE_NAMES.to_vec(),
        }
    }

    /// P_el where every solve starts (cmH2O): the static balance's, or the fixed start.
    #[getter]
    fn initial_pel(&self) -> PyResult<f64> {
        with!(&self.inst, m => match m.initial_pel() {
            Some(v) => Ok(v),
            None => m.balance().map(|b| b.0).map_err(errors::value),
        })
    }

    /// The parameter values by name (all, or those of `names`).
    #[pyo3(signature = (names = None))]
    fn parameter_values<'py>(
        &self,
        py: Python<'py>,
        names: Option<Vec<String>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        with!(&self.inst, m => values_dict(py, m, names))
    }

    /// One solve at `t`: `(t, x (n_t, n_x), y (n_t, n_y))`.
    fn simulate<'py>(
        &self,
        py: Python<'py>,
        t: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<SolveArrays<'py>> {
        let t = times(&t)?;
        with!(&self.inst, m => solve_arrays(py, m, &t, &self.solver))
    }

    /// Sensitivities at `t` with respect to `params` (default: all analysed) by `method`.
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
        let solver = Options {
            sens_error_control: error_control,
            ..self.solver.clone()
        };
        let table = with!(&self.inst, m => table_of(m));
        let values = with!(&self.inst, m => m.parameter_values());
        // By default the analysed parameters of non-zero value (a zero one, such as A_pic of the
        // preterm scenario, has no relative sensitivity to unscale).
        let wrt = match params {
            Some(list) => table.parse_list(&list.join(",")).map_err(errors::value)?,
            None => (table.analysed().into_iter())
                .filter(|&i| values.get(i).is_some_and(|v| *v != 0.0))
                .collect(),
        };
        if let Some(&i) = wrt
            .iter()
            .find(|&&i| values.get(i).is_none_or(|v| *v == 0.0))
        {
            return Err(errors::value(format!(
                "{} = 0: sensitivities are computed relative to the value (μ ∂y/∂μ) and cannot \
                 be unscaled at 0; give it a non-zero value with set=",
                table.names()[i]
            )));
        }
        let parts = with!(&self.inst, m => py
            .detach(|| sensitivities(m, &wrt, &t, &method, &solver).map(Parts::new))
            .map_err(errors::sens)?);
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
            let table = table_of(m);
            let s = table.scenario(self.scenario).map_err(errors::value)?;
            let sim = py.detach(|| simulate(m, t_end, 0.01, &self.solver)).map_err(errors::model_solve)?;
            simulation_json(m, s, &sim)
        });
        text(&v)
    }

    /// Fits `params` to a CSV file (`data`), columns (`columns`: `t`, `flow` and any of the model's signals), or
    /// (neither) pseudo-data with `noise` and `seed`; the fit, whose JSON is `fit --model M --json`.
    #[pyo3(signature = (params, data = None, columns = None, jacobian = "ad", start = None, noise = 0.01, noise_kind = "additive", seed = 2019))]
    #[allow(clippy::too_many_arguments)]
    fn fit(
        &self,
        py: Python<'_>,
        params: Vec<String>,
        data: Option<PathBuf>,
        columns: Option<&Bound<'_, PyDict>>,
        jacobian: &str,
        start: Option<&str>,
        noise: f64,
        noise_kind: &str,
        seed: u64,
    ) -> PyResult<CatalogFit> {
        let jacobian = JacobianKind::from_name(jacobian).map_err(errors::value)?;
        let noise_kind = Noise::from_name(noise_kind).map_err(errors::value)?;
        let v = with!(&self.inst, m => {
            let table = table_of(m);
            let fitted = table.parse_list(&params.join(",")).map_err(errors::value)?;
            let recorded = fit_data(m, fitted.len(), data.clone(), columns)?;
            let default_start = if recorded.is_some() { "nominal" } else { "perturbed" };
            let start = match start.unwrap_or(default_start) {
                "nominal" => Start::Nominal,
                "perturbed" => Start::Perturbed(seed),
                other => return Err(errors::value(format!("start '{other}': nominal or perturbed"))),
            };
            let data = recorded.unwrap_or(FitData::Pseudo { level: noise, noise: noise_kind, seed });
            let s = table.scenario(self.scenario).map_err(errors::value)?;
            let f = py
                .detach(|| analysis::fit(m, &fitted, &data, jacobian, start, &self.solver))
                .map_err(|e| errors::value(e.to_string()))?;
            (model_json::fit(table_name(m), s, &f), f)
        });
        Ok(CatalogFit {
            inst: self.inst.clone(),
            json: v.0,
            fitted: v.1,
        })
    }

    /// Fits a recording breath by breath (as `fit --model M --breathing`): `data` a CSV file or
    /// `columns` (`t`, `flow` and any of `ppl`, `vrc`, `vab`, `volume`); `breathing` `detect` or a
    /// file of marked breaths; `params` the shared mechanics (default: the model's).
    #[pyo3(signature = (breathing, data = None, columns = None, params = None, window = None, waveform = "sine", inspiratory_fraction = None, warmup = 3.0, jacobian = "ad", solver = "scaled"))]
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
    ) -> PyResult<CatalogBreathFit> {
        let jac = JacobianKind::from_name(jacobian).map_err(errors::value)?;
        let method = LmVariant::from_name(solver).map_err(errors::fit)?;
        let numerics = Options {
            sens_error_control: false,
            ..self.solver.clone()
        };
        let rec = recording_of(data, columns)?;
        let a = BreathingArgs {
            params: params.as_deref(),
            window,
            breathing,
            waveform,
            inspiratory_fraction,
            warmup,
        };
        let how = (jac, method, numerics);
        let (fitted, json) = match &self.inst {
            Instance::Foster(m) => {
                let (f, v) = breathing_fit(py, m, self.scenario, &a, rec, how)?;
                (BreathFitted::Foster(f), v)
            }
            Instance::Taa(m) => {
                let (f, v) = breathing_fit(py, m, self.scenario, &a, rec, how)?;
                (BreathFitted::Taa(f), v)
            }
        };
        Ok(CatalogBreathFit { fitted, json })
    }

    /// Solves breathing a pattern (as `simulate --model M --breathing`): the times, states,
    /// observables, and the pattern's onsets and amplitudes.
    #[pyo3(signature = (t, breathing, waveform = "sine", inspiratory_fraction = 0.4, seed = 2019, period_cv = 0.15, amplitude_cv = 0.10, sighs = None))]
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
        with!(&self.inst, m => {
            let p = recording::pattern(&source, waveform, inspiratory_fraction, m, span, seed)
                .map_err(errors::fit)?;
            breathing_arrays(py, m, m.observable_names().len(), &t, &p, &self.solver)
        })
    }
}

/// A breath-by-breath fit of `foster` or `taa`.
enum BreathFitted {
    Foster(RecordingFit<RecordingModel<Foster, 4>>),
    Taa(RecordingFit<RecordingModel<Taa, 5>>),
}

/// A recording from a CSV file or from columns: `t`, `flow` and any of the signals a recording
/// holds (`ppl`, `vrc`, `vab`, `volume`), in the model's units.
fn recording_of(
    data: Option<PathBuf>,
    columns: Option<&Bound<'_, PyDict>>,
) -> PyResult<(String, Recording)> {
    match (data, columns) {
        (Some(path), None) => {
            let file = path.display().to_string();
            Ok((file, Recording::read(&path).map_err(errors::value)?))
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
            Ok(("data".into(), rec))
        }
        _ => Err(errors::value(
            "give the recording as a CSV file or as columns, one of them",
        )),
    }
}

/// A fit of `foster` or `taa`, kept with what its profiles re-fit.
#[pyclass(frozen, module = "neolung._neolung")]
pub struct CatalogFit {
    inst: Instance,
    fitted: analysis::Fitted,
    json: serde_json::Value,
}

/// A breath-by-breath fit of `foster` or `taa`, kept with what its profiles re-fit.
#[pyclass(frozen, module = "neolung._neolung")]
pub struct CatalogBreathFit {
    fitted: BreathFitted,
    json: serde_json::Value,
}

macro_rules! with_breath {
    ($fitted:expr, $f:ident => $body:expr) => {
        match $fitted {
            BreathFitted::Foster($f) => $body,
            BreathFitted::Taa($f) => $body,
        }
    };
}

#[pymethods]
impl CatalogBreathFit {
    /// The command line's `fit --model M --breathing … --json` object, as JSON text.
    fn to_json(&self) -> PyResult<String> {
        text(&self.json)
    }

    /// The shared parameters' warnings as sentences.
    fn warnings(&self) -> Vec<String> {
        with_breath!(&self.fitted, f => (f.shared_result().warnings.iter())
            .map(ToString::to_string)
            .collect())
    }

    /// Profile likelihoods of the shared `params` (default: all of them), as JSON text.
    #[pyo3(signature = (params = None))]
    fn profile(&self, py: Python<'_>, params: Option<Vec<String>>) -> PyResult<String> {
        let out = with_breath!(&self.fitted, f => {
            let which = profiled(&f.result, f.shared, params)?;
            let opts = ProfileOptions::default();
            py.detach(|| profile(&f.model, &f.spec, &f.observations, &f.result, &which, &opts))
                .map_err(errors::fit)?
        });
        profiles_json(&out)
    }
}

#[pymethods]
impl CatalogFit {
    /// The command line's `fit --model M --json` object, as JSON text.
    fn to_json(&self) -> PyResult<String> {
        text(&self.json)
    }

    /// The fit's warnings as sentences (correlated pairs, estimates on a bound, a singular JᵀJ).
    fn warnings(&self) -> Vec<String> {
        (self.fitted.result.warnings.iter())
            .map(ToString::to_string)
            .collect()
    }

    /// Profile likelihoods of `params` (default: every fitted parameter), as
    /// `profile --model M --json` (`{convention, threshold, profiles}`) JSON text.
    #[pyo3(signature = (params = None))]
    fn profile(&self, py: Python<'_>, params: Option<Vec<String>>) -> PyResult<String> {
        let out = with!(&self.inst, m => {
            let which = match &params {
                Some(p) => table_of(m).parse_list(&p.join(",")).map_err(errors::value)?,
                None => Vec::new(),
            };
            py.detach(|| analysis::profile(m, &self.fitted, &which, &ProfileOptions::default()))
                .map_err(|e| errors::value(e.to_string()))?
        });
        profiles_json(&out)
    }
}

fn table_name<M: Catalogued<N>, const N: usize>(_: &M) -> &'static str {
    M::NAME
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
    text(&model_json::scenarios::<M, N>())
}

/// `neolung scenarios --model M --json`.
#[pyfunction]
pub fn model_scenarios(model: &str) -> PyResult<String> {
    with_type!(model.trim(), scenarios_of())
}
