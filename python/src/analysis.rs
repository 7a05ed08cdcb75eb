//! Analyses across scenarios: the scenario table, identification, global sensitivity and the
//! design of experiments. Each returns the command line's JSON object as text; the Python side
//! turns it into its result classes.

use crate::errors;
use crate::interrupt::interruptible;
use neolung::gsa::{Plan, dgsm, morris, sobol};
use neolung::ident::design::Criterion;
use neolung::ident::subsets;
use neolung::models::analysis;
use neolung::models::bounds;
use neolung::models::catalogue::Catalogued;
use neolung::models::design::AnyCandidates;
use neolung::models::screening::{self, BoxChoice, LocalAnalysis, RepeatedLocal};
use neolung::ode::Options;
use neolung::report::json::{self, SubsetMethods};
use pyo3::prelude::*;
use serde_json::{Value, json};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

pub(crate) fn text(v: &Value) -> PyResult<String> {
    serde_json::to_string(v).map_err(errors::value)
}

/// `neolung identify --model M --json` over `scenarios` (`all` or a comma-separated list).
#[pyfunction]
#[pyo3(signature = (model = "lung", scenarios = "all", method = "ad", subsets = None, correlation_threshold = 0.95, rtol = None, atol = None))]
#[allow(clippy::too_many_arguments)]
pub fn identify(
    py: Python<'_>,
    model: &str,
    scenarios: &str,
    method: &str,
    subsets: Option<&str>,
    correlation_threshold: f64,
    rtol: Option<f64>,
    atol: Option<f64>,
) -> PyResult<String> {
    let method = crate::model::method(method, None)?;
    let methods = SubsetMethods::parse(subsets.unwrap_or(""))
        .map_err(|e| errors::value(format!("subsets {e}")))?;
    if !(correlation_threshold > 0.0 && correlation_threshold < 1.0) {
        return Err(errors::value(format!(
            "correlation_threshold {correlation_threshold} must lie in (0, 1)"
        )));
    }
    let opts = crate::model::tolerances(rtol, atol)?;
    let setting = Identification {
        scenarios,
        method: &method,
        methods,
        threshold: correlation_threshold,
        opts: &opts,
    };
    let v = neolung::for_model!(model, M, N => identify_of::<M, N>(py, &setting)?,
        other => return Err(errors::value(format!("unknown model '{other}': lung, foster or taa"))));
    text(&v)
}

/// What `identify` was asked.
struct Identification<'a> {
    scenarios: &'a str,
    method: &'a neolung::sens::Method,
    methods: SubsetMethods,
    threshold: f64,
    opts: &'a Options,
}

fn identify_of<M: Catalogued<N>, const N: usize>(
    py: Python<'_>,
    a: &Identification<'_>,
) -> PyResult<Value> {
    let list = M::table()
        .scenario_list(a.scenarios)
        .map_err(errors::value)?;
    let run = || -> Result<Value, String> {
        let r = analysis::identify::<M, N>(&list, a.method, a.opts, &|| {})
            .map_err(|e| e.to_string())?;
        let subsets = match a.methods.any() {
            true => (r.scenarios.iter())
                .map(|(s, x)| {
                    subsets::all(
                        &x.matrix,
                        &x.analysis,
                        a.threshold,
                        subsets::SUBSPACE_EXHAUSTIVE,
                    )
                    .map_err(|e| format!("{}: {e}", s.name))
                })
                .collect::<Result<Vec<_>, _>>()?,
            false => Vec::new(),
        };
        Ok(json::identify(M::NAME, a.method, &r, &subsets, a.methods))
    };
    py.detach(run).map_err(errors::value)
}

/// The methods of `gsa`: `morris`, `sobol`, `dgsm`, `local`, a list, or `all`; and whether
/// `local` (the repeated local analysis) is among them.
pub(crate) fn plan(
    method: &str,
    samples: usize,
    trajectories: usize,
    bootstrap: usize,
    seed: u64,
    levels: usize,
) -> PyResult<(Plan, bool)> {
    if bootstrap == 0 {
        return Err(errors::value("bootstrap must be at least 1"));
    }
    let mut plan = Plan::default();
    let mut local = false;
    for m in method.split(',').map(|m| m.trim().to_ascii_lowercase()) {
        let all = m == "all";
        if !matches!(m.as_str(), "morris" | "sobol" | "dgsm" | "local" | "all") {
            return Err(errors::value(format!(
                "unknown method '{m}': morris, sobol, dgsm, local or all"
            )));
        }
        local |= m == "local" || all;
        if m == "morris" || all {
            plan.morris = Some({
                let mut o = morris::Options::default();
                o.trajectories = trajectories;
                o.bootstrap = bootstrap;
                o.seed = seed;
                o.levels = levels;
                o
            });
        }
        if m == "sobol" || all {
            plan.sobol = Some({
                let mut o = sobol::Options::default();
                o.samples = samples;
                o.bootstrap = bootstrap;
                o.seed = seed;
                o
            });
        }
        if m == "dgsm" || all {
            plan.dgsm = Some({
                let mut o = dgsm::Options::default();
                o.samples = samples;
                o.bootstrap = bootstrap;
                o.seed = seed;
                o
            });
        }
    }
    Ok((plan, local))
}

/// `neolung gsa --model M --scenario S --json` for one scenario of any model:
/// `{scenario, space, morris, sobol, dgsm, local}`, over `bounds` (`(name, lower, upper)`;
/// `params` then selects from them), `range` × the values of `params`, or the model's default
/// box; `local` the repeated local analysis at `points` Latin-hypercube points.
#[pyfunction]
#[pyo3(signature = (model, scenario, method = "sobol", samples = 256, trajectories = 64, bootstrap = 1000, params = "all", range = None, seed = 2019, levels = 4, bounds = None, points = 64))]
#[allow(clippy::too_many_arguments)]
pub fn gsa(
    py: Python<'_>,
    model: &str,
    scenario: &str,
    method: &str,
    samples: usize,
    trajectories: usize,
    bootstrap: usize,
    params: &str,
    range: Option<(f64, f64)>,
    seed: u64,
    levels: usize,
    bounds: Option<Vec<(String, f64, f64)>>,
    points: usize,
) -> PyResult<String> {
    if let Some((a, b)) = range
        && !(a.is_finite() && b.is_finite() && a < b)
    {
        return Err(errors::value(format!(
            "range ({a}, {b}): two finite numbers a < b, as in (0.5, 1.5)"
        )));
    }
    let (plan, local) = plan(method, samples, trajectories, bootstrap, seed, levels)?;
    if local && points == 0 {
        return Err(errors::value("points must be at least 1"));
    }
    let run = Gsa {
        scenario,
        params,
        range,
        bounds,
        plan: &plan,
        local: local.then_some((points, seed)),
    };
    neolung::for_model!(model, M, N => run.of::<M, N>(py),
        other => Err(errors::value(format!("unknown model '{other}': lung, foster or taa"))))
}

/// One scenario's screening, as [`gsa`] asks for it.
struct Gsa<'a> {
    scenario: &'a str,
    params: &'a str,
    range: Option<(f64, f64)>,
    bounds: Option<Vec<(String, f64, f64)>>,
    plan: &'a Plan,
    /// The repeated local analysis' points and seed, if asked for.
    local: Option<(usize, u64)>,
}

impl Gsa<'_> {
    fn of<M: Catalogued<N> + Send + Sync, const N: usize>(
        self,
        py: Python<'_>,
    ) -> PyResult<String> {
        let model = M::scenario(self.scenario).map_err(errors::value)?;
        let keep = screening::varied::<M, N>(self.params).map_err(errors::value)?;
        let given = (self.bounds.clone())
            .map(|b| bounds::check(b, &M::box_param))
            .transpose()
            .map_err(errors::value)?;
        let choice = BoxChoice::of::<M, N>(given, self.range);
        let boxed =
            screening::screening_box(&model, &choice, keep.as_deref()).map_err(errors::value)?;
        let run = |stop: &AtomicBool| -> PyResult<Value> {
            let r = analysis::screen_until(
                &model,
                &boxed,
                self.plan,
                &Options::default(),
                &|_| {},
                stop,
            )
            .map_err(errors::value)?;
            let local = match self.local {
                Some((points, seed)) => Some(self.local(&model, &boxed, points, seed, stop)?),
                None => None,
            };
            let mut v = serde_json::to_value(&r).map_err(errors::value)?;
            if let Some(o) = v.as_object_mut() {
                o.insert("scenario".into(), json!(self.scenario));
                o.insert(
                    "local".into(),
                    serde_json::to_value(local).map_err(errors::value)?,
                );
            }
            Ok(v)
        };
        text(&interruptible(py, run)?)
    }

    /// The repeated local analysis, as the command line's (`None` once `stop` is set).
    fn local<M: Catalogued<N> + Sync, const N: usize>(
        &self,
        model: &M,
        boxed: &bounds::Bounds,
        points: usize,
        seed: u64,
        stop: &AtomicBool,
    ) -> PyResult<RepeatedLocal> {
        let la = LocalAnalysis::new(self.scenario, model.clone(), boxed, Options::default())
            .map_err(errors::value)?;
        la.until(points, seed, stop)
            .ok_or_else(|| errors::value("interrupted"))
    }
}

/// `neolung design --candidates FILE --json [--model NAME]`: every candidate design's predicted
/// precision, ranked by `criterion` (`d`, `a`, `e` or `me`), for any model.
#[pyfunction]
#[pyo3(signature = (candidates, criterion = "d", model = None))]
pub fn design(
    py: Python<'_>,
    candidates: PathBuf,
    criterion: &str,
    model: Option<String>,
) -> PyResult<String> {
    let criterion = Criterion::from_name(criterion).map_err(errors::value)?;
    let c = AnyCandidates::read_for(&candidates, model.as_deref()).map_err(errors::value)?;
    let report = py
        .detach(|| c.predict_all(criterion))
        .map_err(errors::value)?;
    text(&json::design(&report))
}

/// The library's own time for what `Model(scenario).sensitivities(t)` computes (the 20
/// analysed parameters, exact, on the paper's grid to 4 s): `repetitions` calls of
/// `neolung::models::analysis::sensitivities` of the scenario from Rust, each timed whole (its
/// model's resolution and its result dropped included), in seconds. For
/// `python/benchmarks/overhead.py`.
#[pyfunction]
pub fn _library_seconds(py: Python<'_>, scenario: &str, repetitions: usize) -> PyResult<Vec<f64>> {
    use neolung::models::lung::LungModel;
    let wrt = LungModel::sensitivity_params("all").map_err(errors::value)?;
    let opts = Options::default();
    py.detach(|| {
        (0..repetitions)
            .map(|_| {
                let start = std::time::Instant::now();
                let model = LungModel::scenario(scenario).map_err(errors::value)?;
                let r = analysis::sensitivities(&model, &wrt, &neolung::sens::Method::Ad, &opts);
                drop(r.map_err(errors::sens)?);
                Ok(start.elapsed().as_secs_f64())
            })
            .collect()
    })
}
