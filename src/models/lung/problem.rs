//! Several conditions of one infant fitted together: a problem file (TOML) names the shared
//! parameters, the per-condition ones and the conditions (scenario, overrides, data, window,
//! breathing); [`fit_problem`] fits them jointly with [`fit_joint`].
//!
//! ```toml
//! params = ["gamma", "k", "Rum", "Rumult", "dw"]   # shared: one value for every condition
//! per_condition = ["Amus"]                         # one value per condition: Amus@none, Amus@cpap
//! # measurements = "measurements.tsv"             # a PEtab measurement table instead of `data`
//!
//! [[condition]]
//! id = "none"
//! scenario = "high-none"
//! data = "none.csv"            # relative to this file; columns t, flow, ppl (, volume)
//! window = [2, 4]              # default [2, 4] s; the whole recording with `breathing` or a
//!                              # measurement table
//!
//! [[condition]]
//! id = "cpap"
//! scenario = "high-cpap"
//! data = "cpap.csv"
//! set = { Pao = 6 }            # overrides of this condition's parameters
//! # breathing = "detect"       # or a breaths file; with waveform, inspiratory_fraction, warmup
//!
//! [start]                      # optional start values: NAME (shared) or NAME@ID
//! [bounds]                     # optional bounds: NAME = [lo, hi] or NAME@ID = [lo, hi]
//! ```
//!
//! **The PEtab measurement table** (tab- or comma-separated, one measurement per row): columns
//! `observableId` (`flow` in ml/s, `ppl` in cmH2O, `volume` in ml relative to FRC),
//! `simulationConditionId` (a condition's `id`), `time` (s) and `measurement`. Other PEtab
//! columns (`noiseParameters`, `datasetId`, `replicateId`, …) are read past and reported. Every
//! observable of a condition must be measured at the same times, none before t = 0. A condition
//! without a `window` fits every one of its rows.
//!
//! Columns of the joint fit, in order: the shared parameters, then for each condition its
//! per-condition parameters and (with `breathing`) its φ, onsets and amplitudes, each named
//! `NAME@ID`. One condition with no per-condition parameter is today's single fit, exactly.

// Indices: per-condition vectors are built together, one entry per condition.
#![allow(clippy::indexing_slicing)]

use super::LungModel;
use super::fitting::indices;
use super::params::{ParamId, ParamSet, fitted_list};
use crate::model::Observing;
use crate::models::recording::{self, BreathingOptions, BreathingReport, Prepared, Source};

/// A condition's model: the lung observing the signals its recording holds.
type Observed = Observing<LungModel>;
use super::scenario::Scenario;
use super::simulation::{InitialPel, InitialPelValue};
use crate::breathing::Waveform;
use crate::breathing::file::Marked;
use crate::data::{DataError, Needs, Recording};
use crate::fit::joint::{Condition, ConditionFit, JointFit, JointSpec, fit_joint};
use crate::fit::profile::{Profile, ProfileOptions, profile_joint};
use crate::fit::{FitError, FitResult, FitSpec, JacobianKind, Observations, Solver};
pub use crate::models::conditions::column_name;
use crate::models::conditions::{check_ids, read_toml};
use crate::ode::Options;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A problem that cannot be used, naming the file and what is wrong.
///
/// ```
/// use neolung::models::lung::problem::Problem;
/// let e = Problem::parse("p.toml", "params = [\"k\"]\n", std::path::Path::new(".")).unwrap_err();
/// assert!(e.to_string().contains("no [[condition]]"));
/// ```
#[derive(Debug, thiserror::Error)]
pub enum ProblemError {
    /// The problem file is malformed or inconsistent.
    #[error("{file}: {message}")]
    Invalid {
        /// The problem file.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// A data file cannot be used.
    #[error(transparent)]
    Data(#[from] DataError),
    /// The fit could not be set up or failed.
    #[error(transparent)]
    Fit(#[from] FitError),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ProblemFile {
    params: Vec<String>,
    #[serde(default)]
    per_condition: Vec<String>,
    #[serde(default)]
    measurements: Option<PathBuf>,
    #[serde(default)]
    jacobian: Option<JacobianKind>,
    #[serde(default)]
    solver: Option<Solver>,
    #[serde(default)]
    start: BTreeMap<String, f64>,
    #[serde(default, deserialize_with = "crate::pair::map")]
    bounds: BTreeMap<String, [f64; 2]>,
    #[serde(default, rename = "condition")]
    conditions: Vec<ConditionEntry>,
}

/// A `[[condition]]` entry as written.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ConditionEntry {
    pub(crate) id: String,
    pub(crate) scenario: String,
    #[serde(default)]
    data: Option<PathBuf>,
    #[serde(default, deserialize_with = "crate::pair::option")]
    window: Option<[f64; 2]>,
    #[serde(default)]
    pub(crate) set: BTreeMap<String, f64>,
    #[serde(default)]
    pub(crate) initial_pel: Option<InitialPelValue>,
    #[serde(default)]
    breathing: Option<String>,
    #[serde(default)]
    waveform: Option<String>,
    #[serde(default)]
    inspiratory_fraction: Option<f64>,
    #[serde(default)]
    warmup: Option<f64>,
}

/// One condition of a problem, resolved: its model's parameters, its recording, how it breathes.
///
/// ```
/// use neolung::models::lung::problem::{Problem, ProblemOptions, fit_problem};
/// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/problem/two-conditions.toml");
/// let p = Problem::read(std::path::Path::new(path)).unwrap();
/// let c = &p.conditions[1];
/// assert_eq!((c.id.as_str(), c.window, c.breathing.is_none()), ("cpap", Some((2.0, 4.0)), true));
/// ```
#[derive(Clone, Debug)]
pub struct ProblemCondition {
    /// Its id.
    pub id: String,
    /// Its scenario.
    pub scenario: Scenario,
    /// The scenario's table with the condition's overrides.
    pub params: ParamSet,
    /// Its initial P_el.
    pub initial_pel: InitialPel,
    /// Its recording (whole).
    pub recording: Recording,
    /// Where the recording came from (for messages).
    pub source: String,
    /// The fitted window; `None`: the default (the paper's [2, 4) s, or with breathing the
    /// whole recording).
    pub window: Option<(f64, f64)>,
    /// How it breathes: `None`, the paper's regular sine; else the breathing fit's options.
    pub breathing: Option<BreathingOptions>,
}

/// A multi-condition estimation problem.
///
/// ```
/// use neolung::models::lung::problem::Problem;
/// let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/problem");
/// let p = Problem::read(std::path::Path::new(&format!("{dir}/two-conditions.toml"))).unwrap();
/// assert_eq!(p.conditions.len(), 2);
/// assert_eq!(p.column_names()[5], "Amus@none");
/// ```
#[derive(Clone, Debug)]
pub struct Problem {
    /// The problem file (for messages).
    pub file: String,
    /// Shared parameters.
    pub shared: Vec<ParamId>,
    /// Per-condition parameters.
    pub per_condition: Vec<ParamId>,
    /// The conditions, in the file's order.
    pub conditions: Vec<ProblemCondition>,
    /// The Jacobian (default `ad`).
    pub jacobian: JacobianKind,
    /// The LM (default `scaled`).
    pub method: Solver,
    /// Start values by column name.
    pub start: BTreeMap<String, f64>,
    /// Bounds by column name.
    pub bounds: BTreeMap<String, [f64; 2]>,
}

impl Problem {
    /// Reads a problem file; data paths are relative to its folder.
    ///
    /// ```
    /// use neolung::models::lung::problem::Problem;
    /// assert!(Problem::read(std::path::Path::new("no/such/problem.toml")).is_err());
    /// ```
    pub fn read(path: &Path) -> Result<Problem, ProblemError> {
        let (file, text, dir) = read_toml(path, "problem")
            .map_err(|(file, message)| ProblemError::Invalid { file, message })?;
        Problem::parse(&file, &text, dir)
    }

    /// Parses a problem file's text; `file` names it in messages, data paths are relative to
    /// `dir`.
    ///
    /// ```
    /// use neolung::models::lung::problem::Problem;
    /// let text = "params = [\"k\"]\nper_condition = [\"k\"]\n[[condition]]\nid = \"a\"\nscenario = \"high-none\"\ndata = \"x.csv\"\n";
    /// let e = Problem::parse("p.toml", text, std::path::Path::new(".")).unwrap_err();
    /// assert!(e.to_string().contains("both shared and per-condition"));
    /// ```
    pub fn parse(file: &str, text: &str, dir: &Path) -> Result<Problem, ProblemError> {
        let invalid = |message: String| ProblemError::Invalid {
            file: file.to_string(),
            message,
        };
        let raw: ProblemFile = toml::from_str(text).map_err(|e| invalid(e.to_string()))?;
        let (shared, per_condition) =
            parameter_lists(&raw.params, &raw.per_condition).map_err(invalid)?;
        if raw.conditions.is_empty() {
            return Err(invalid("no [[condition]] entries".into()));
        }
        check_ids(raw.conditions.iter().map(|c| c.id.as_str())).map_err(invalid)?;
        let table = match &raw.measurements {
            Some(m) => Some(petab::read(&dir.join(m), &raw.conditions)?),
            None => None,
        };
        let conditions = (raw.conditions.iter())
            .map(|c| resolve_condition(file, dir, c, table.as_ref()))
            .collect::<Result<Vec<_>, _>>()?;
        let breathing = conditions.iter().any(|c| c.breathing.is_some());
        if breathing
            && let Some(id) = (shared.iter().chain(&per_condition))
                .find(|id| matches!(id, ParamId::Amus | ParamId::RR))
        {
            return Err(invalid(format!(
                "{id} does not enter a breathing pattern (each breath has its own amplitude and \
                 onset, fitted); leave it out of params and per_condition"
            )));
        }
        let problem = Problem {
            file: file.to_string(),
            shared,
            per_condition,
            conditions,
            jacobian: raw.jacobian.unwrap_or(JacobianKind::Ad),
            method: raw.solver.unwrap_or(Solver::Scaled),
            start: raw.start,
            bounds: raw.bounds,
        };
        let names = problem.column_names();
        for key in problem.start.keys().chain(problem.bounds.keys()) {
            if !names.contains(key) {
                return Err(invalid(format!(
                    "start or bounds for '{key}', which is not fitted (fitted: {})",
                    names.join(", ")
                )));
            }
        }
        Ok(problem)
    }

    /// The names of the joint fit's columns before breathing parameters: the shared, then
    /// each condition's own (`NAME@ID`).
    ///
    /// ```
    /// use neolung::models::lung::problem::Problem;
    /// let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/problem");
    /// let p = Problem::read(std::path::Path::new(&format!("{dir}/two-conditions.toml"))).unwrap();
    /// assert_eq!(p.column_names().len(), 5 + 2);
    /// ```
    pub fn column_names(&self) -> Vec<String> {
        let mut names: Vec<String> = self.shared.iter().map(|p| p.name().to_string()).collect();
        for c in &self.conditions {
            names.extend(
                self.per_condition
                    .iter()
                    .map(|p| column_name(p.name(), &c.id)),
            );
        }
        names
    }
}

/// A TOML file's name, text and folder (what its relative paths are relative to); the name and
/// why not where it cannot be read.
/// The shared and per-condition lists: each fittable, neither repeated nor in both.
pub(crate) fn parameter_lists(
    shared: &[String],
    per_condition: &[String],
) -> Result<(Vec<ParamId>, Vec<ParamId>), String> {
    let shared_ids = match shared.is_empty() {
        true => Vec::new(),
        false => {
            fitted_list(shared.iter().map(String::as_str)).map_err(|e| format!("params: {e}"))?
        }
    };
    let own = match per_condition.is_empty() {
        true => Vec::new(),
        false => fitted_list(per_condition.iter().map(String::as_str))
            .map_err(|e| format!("per_condition: {e}"))?,
    };
    if let Some(both) = shared_ids.iter().find(|id| own.contains(id)) {
        return Err(format!(
            "{both} is both shared and per-condition (in params and per_condition)"
        ));
    }
    if shared_ids.is_empty() && own.is_empty() {
        return Err("params and per_condition name no parameter to fit".into());
    }
    Ok((shared_ids, own))
}

/// A scenario's table with a condition's `set` overrides.
pub(crate) fn condition_params(
    scenario: Scenario,
    set: &BTreeMap<String, f64>,
) -> Result<ParamSet, String> {
    let mut values = *scenario.params().values();
    for (name, v) in set {
        let id = ParamId::from_name(name).map_err(|e| format!("set: {e}"))?;
        if let Some(slot) = values.get_mut(id as usize) {
            *slot = *v;
        }
    }
    ParamSet::from_values(&values).map_err(|e| format!("set: {e}"))
}

/// A condition's initial P_el as written (default `published`).
pub(crate) fn initial_pel(value: Option<&InitialPelValue>) -> Result<InitialPel, String> {
    match value {
        None => Ok(InitialPel::Published),
        Some(InitialPelValue::Keyword(k)) => InitialPel::parse(k),
        Some(InitialPelValue::Value(v)) => InitialPel::parse(&v.to_string()),
    }
}

fn resolve_condition(
    file: &str,
    dir: &Path,
    c: &ConditionEntry,
    table: Option<&BTreeMap<String, Recording>>,
) -> Result<ProblemCondition, ProblemError> {
    let invalid = |message: String| ProblemError::Invalid {
        file: file.to_string(),
        message: format!("condition {}: {message}", c.id),
    };
    let scenario = Scenario::from_name(&c.scenario).map_err(|e| invalid(e.to_string()))?;
    let params = condition_params(scenario, &c.set).map_err(invalid)?;
    let initial = initial_pel(c.initial_pel.as_ref()).map_err(invalid)?;
    let (recording, source) = match (&c.data, table) {
        (Some(_), Some(_)) => {
            return Err(invalid(
                "has `data` and the problem a measurement table: give one or the other".into(),
            ));
        }
        (Some(path), None) => {
            let path = dir.join(path);
            (Recording::read(&path)?, path.display().to_string())
        }
        (None, Some(t)) => match t.get(&c.id) {
            Some(rec) => (rec.clone(), format!("the measurement table ({})", c.id)),
            None => return Err(invalid("has no rows in the measurement table".into())),
        },
        (None, None) => {
            return Err(invalid(
                "names no `data` file (and the problem has no `measurements` table)".into(),
            ));
        }
    };
    // A table's rows are all meant to be fitted: without a window, its own times are the window.
    let window =
        (c.window.map(|[a, b]| (a, b))).or_else(|| table.and_then(|_| own_window(&recording.t)));
    let breathing = breathing_options(dir, c).map_err(invalid)?;
    Ok(ProblemCondition {
        id: c.id.clone(),
        scenario,
        params,
        initial_pel: initial,
        recording,
        source,
        window,
        breathing,
    })
}

/// The window [first, last + one sampling interval) that holds every one of the times `t`
/// (sorted).
fn own_window(t: &[f64]) -> Option<(f64, f64)> {
    let (&first, &last) = (t.first()?, t.last()?);
    let step = match t {
        [.., a, b] => b - a,
        _ => 1.0,
    };
    Some((first, last + step))
}

/// A condition's breathing options: `None` for `regular` (or none given).
fn breathing_options(dir: &Path, c: &ConditionEntry) -> Result<Option<BreathingOptions>, String> {
    let source = match c.breathing.as_deref().map(str::trim) {
        None | Some("regular") => {
            if c.waveform.is_some() || c.inspiratory_fraction.is_some() || c.warmup.is_some() {
                return Err(
                    "waveform, inspiratory_fraction and warmup need breathing = \"detect\" or a \
                     breaths file"
                        .into(),
                );
            }
            return Ok(None);
        }
        Some("detect") => Source::detect(),
        Some(path) => Source::Marked(Marked::read(&dir.join(path)).map_err(|e| e.to_string())?),
    };
    let waveform =
        Waveform::from_name(c.waveform.as_deref().unwrap_or("sine")).map_err(|e| e.to_string())?;
    let mut opts = BreathingOptions::new(source, waveform, indices(&super::fitting::SHARED));
    opts.inspiratory_fraction = c.inspiratory_fraction;
    if let Some(w) = c.warmup {
        if !(w.is_finite() && (0.0..=20.0).contains(&w)) {
            return Err(format!("warmup {w} must lie in 0 … 20 breaths"));
        }
        opts.warmup = w;
    }
    Ok(Some(opts))
}

/// How a problem is fitted beyond what its file says.
///
/// ```
/// let o = neolung::models::lung::problem::ProblemOptions::default();
/// assert!(!o.solver.sens_error_control);
/// ```
#[derive(Clone, Debug)]
pub struct ProblemOptions {
    /// Integrator settings of every solve.
    pub solver: Options,
}

impl Default for ProblemOptions {
    fn default() -> Self {
        ProblemOptions {
            solver: Options {
                sens_error_control: false,
                ..Options::default()
            },
        }
    }
}

/// One condition set up for the joint fit.
struct Setup {
    model: Observed,
    observations: Observations,
    /// The condition's own fit specification (start values, bounds, positions).
    local: FitSpec,
    /// Which of the local parameters are its own (per-condition or breathing): their names.
    own: Vec<Option<String>>,
    prepared: Option<Prepared<Observed>>,
}

fn setup(
    problem: &Problem,
    c: &ProblemCondition,
    options: &ProblemOptions,
) -> Result<Setup, ProblemError> {
    let named = |e: FitError| FitError::Condition {
        id: c.id.clone(),
        source: Box::new(e),
    };
    let mechanics: Vec<ParamId> = problem
        .shared
        .iter()
        .chain(&problem.per_condition)
        .copied()
        .collect();
    let own_of = |id: &ParamId| {
        problem
            .per_condition
            .contains(id)
            .then(|| column_name(id.name(), &c.id))
    };
    if let Some(opts) = &c.breathing {
        let mut opts = opts.clone();
        opts.shared = indices(&mechanics);
        opts.jacobian = problem.jacobian;
        opts.method = problem.method;
        opts.solver = options.solver.clone();
        let rec = match c.window {
            Some(w) => c.recording.window(
                &c.source,
                w,
                Needs {
                    samples: 1,
                    span: 0.0,
                },
            )?,
            None => c.recording.clone(),
        };
        let base = LungModel::resolve(c.scenario, &c.params, c.initial_pel)
            .map_err(|e| named(FitError::Invalid(e.to_string())))?;
        let prepared = recording::prepare(&base, &rec, &opts).map_err(named)?;
        let names = crate::model::ParametricModel::parameter_names(&prepared.model);
        let own = (prepared.spec.fitted.iter().enumerate())
            .map(|(k, &pos)| match mechanics.get(k) {
                Some(id) => own_of(id),
                None => Some(column_name(&names[pos], &c.id)),
            })
            .collect();
        return Ok(Setup {
            model: prepared.model.clone(),
            observations: prepared.observations.clone(),
            local: prepared.spec.clone(),
            own,
            prepared: Some(prepared),
        });
    }
    let model = LungModel::resolve(c.scenario, &c.params, c.initial_pel)
        .map_err(|e| named(FitError::Invalid(e.to_string())))?;
    let window = c.window.unwrap_or(super::ANALYSIS_WINDOW);
    let needs = Needs {
        samples: 1,
        span: model.breath_period(),
    };
    let data = c.recording.window(&c.source, window, needs)?;
    let (model, observed) = super::fitting::lung_observations(model, &data, &c.source)?;
    let every: Vec<usize> = (0..observed.observations.y.len()).collect();
    let model = Observing::new(model, &every).map_err(|e| named(e.into()))?;
    let observations = observed.observations;
    let mut local = FitSpec::new(&model, &indices(&mechanics), problem.jacobian);
    local.truth_known = false;
    local.method = problem.method;
    local.solver = options.solver.clone();
    Ok(Setup {
        model,
        observations,
        own: mechanics.iter().map(own_of).collect(),
        local,
        prepared: None,
    })
}

/// The columns of the joint fit and each condition's map into them.
fn columns(problem: &Problem, setups: &[Setup]) -> (Vec<String>, Vec<Vec<(usize, usize)>>) {
    let mut names: Vec<String> = problem
        .shared
        .iter()
        .map(|p| p.name().to_string())
        .collect();
    let mut maps = Vec::with_capacity(setups.len());
    for s in setups {
        let mut map = Vec::with_capacity(s.local.fitted.len());
        for (k, &position) in s.local.fitted.iter().enumerate() {
            let column = match &s.own[k] {
                None => k, // a shared parameter: the setups list the shared ones first, in order
                Some(name) => {
                    names.push(name.clone());
                    names.len() - 1
                }
            };
            map.push((position, column));
        }
        maps.push(map);
    }
    (names, maps)
}

/// The joint specification: each column's start and bounds from the first condition that fits
/// it, then the file's `[start]` and `[bounds]`.
fn joint_spec(
    problem: &Problem,
    setups: &[Setup],
    names: Vec<String>,
    maps: &[Vec<(usize, usize)>],
) -> Result<JointSpec, ProblemError> {
    let invalid = |message: String| ProblemError::Invalid {
        file: problem.file.clone(),
        message,
    };
    let like = &setups[0].local;
    let width = names.len();
    let mut spec = JointSpec::new(names, vec![f64::NAN; width], like);
    let mut seen = vec![false; width];
    for (s, map) in setups.iter().zip(maps) {
        for (k, &(_, column)) in map.iter().enumerate() {
            if !seen[column] {
                seen[column] = true;
                spec.start[column] = s.local.start[k];
                spec.lower[column] = s.local.lower[k];
                spec.upper[column] = s.local.upper[k];
            }
        }
    }
    for (name, &v) in &problem.start {
        if let Some(k) = spec.names.iter().position(|n| n == name) {
            spec.start[k] = v;
            let [lo, hi] = if v >= 0.0 {
                [0.5 * v, 2.0 * v]
            } else {
                [2.0 * v, 0.5 * v]
            };
            (spec.lower[k], spec.upper[k]) = (lo, hi);
        }
    }
    for (name, &[lo, hi]) in &problem.bounds {
        if let Some(k) = spec.names.iter().position(|n| n == name) {
            let start = spec.start[k];
            if !(lo <= start && start <= hi) {
                return Err(invalid(format!(
                    "bounds [{lo}, {hi}] of {name} do not contain its start {start}"
                )));
            }
            (spec.lower[k], spec.upper[k]) = (lo, hi);
        }
    }
    spec.truth = spec.start.clone();
    Ok(spec)
}

/// One condition's part of a problem's fit.
///
/// ```
/// use neolung::models::lung::problem::{Problem, ProblemOptions, fit_problem};
/// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/problem/two-conditions.toml");
/// let p = Problem::read(std::path::Path::new(path)).unwrap();
/// let fit = fit_problem(&p, &ProblemOptions::default()).unwrap();
/// assert_eq!((fit.conditions[0].id.as_str(), fit.conditions[0].fit.samples), ("none", 200));
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct ConditionReport {
    /// The condition's id.
    pub id: String,
    /// Its scenario.
    pub scenario: &'static str,
    /// Its first and last fitted sample times (s).
    pub window: (f64, f64),
    /// Its cost and residual SD.
    #[serde(flatten)]
    pub fit: ConditionFit,
    /// Its breathing (with `breathing`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub breathing: Option<BreathingReport>,
}

/// A problem's joint fit, with what a profile needs.
///
/// ```
/// use neolung::models::lung::problem::{Problem, ProblemOptions, fit_problem};
/// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/problem/two-conditions.toml");
/// let p = Problem::read(std::path::Path::new(path)).unwrap();
/// let fit = fit_problem(&p, &ProblemOptions::default()).unwrap();
/// assert!(fit.result.converged && fit.mechanics.len() == 7);
/// ```
#[derive(Clone, Debug)]
pub struct ProblemFit {
    /// The fit over every column.
    pub result: FitResult,
    /// Each condition's part.
    pub conditions: Vec<ConditionReport>,
    /// How many leading columns are the mechanics (shared and per-condition): the rest are
    /// breathing parameters.
    pub mechanics: Vec<usize>,
    /// The joint specification.
    pub spec: JointSpec,
    models: Vec<Observed>,
    observations: Vec<Observations>,
    maps: Vec<Vec<(usize, usize)>>,
    ids: Vec<String>,
}

impl ProblemFit {
    /// The result restricted to the mechanics (shared and per-condition parameters).
    ///
    /// ```
    /// # use neolung::models::lung::problem::{Problem, ProblemOptions, fit_problem};
    /// # let p = Problem::read(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/problem/two-conditions.toml"))).unwrap();
    /// let fit = fit_problem(&p, &ProblemOptions::default()).unwrap();
    /// assert_eq!(fit.mechanics_result().params.len(), fit.mechanics.len());
    /// ```
    pub fn mechanics_result(&self) -> FitResult {
        self.result.subset(&self.mechanics)
    }

    fn conditions_of(&self) -> Vec<Condition<'_, Observed>> {
        (self
            .ids
            .iter()
            .zip(&self.models)
            .zip(&self.observations)
            .zip(&self.maps))
        .map(|(((id, m), o), map)| Condition::new(id, m, o, map.clone()))
        .collect()
    }

    /// Profiles of the columns named `which` (default: the shared parameters, else every
    /// mechanics column).
    ///
    /// ```
    /// # use neolung::models::lung::problem::{Problem, ProblemOptions, fit_problem};
    /// # use neolung::fit::profile::ProfileOptions;
    /// # let p = Problem::read(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/problem/two-conditions.toml"))).unwrap();
    /// let fit = fit_problem(&p, &ProblemOptions::default()).unwrap();
    /// let profiles = fit.profile(Some(&["gamma".to_string()]), &ProfileOptions::default()).unwrap();
    /// assert_eq!(profiles[0].name, "gamma");
    /// ```
    pub fn profile(
        &self,
        which: Option<&[String]>,
        opts: &ProfileOptions,
    ) -> Result<Vec<Profile>, ProblemError> {
        let columns: Vec<usize> = match which {
            Some(names) => names
                .iter()
                .map(|n| {
                    self.spec.names.iter().position(|c| c == n).ok_or_else(|| {
                        FitError::Invalid(format!(
                            "{n} is not fitted (fitted: {})",
                            self.spec.names.join(", ")
                        ))
                    })
                })
                .collect::<Result<_, _>>()?,
            None => self.default_profiled(),
        };
        let conditions = self.conditions_of();
        Ok(profile_joint(
            &conditions,
            &self.spec,
            &self.result,
            &columns,
            opts,
        )?)
    }

    /// The shared columns, or every mechanics column when none is shared.
    fn default_profiled(&self) -> Vec<usize> {
        let shared: Vec<usize> = (self.mechanics.iter().copied())
            .filter(|&k| !self.spec.names[k].contains('@'))
            .collect();
        if shared.is_empty() {
            self.mechanics.clone()
        } else {
            shared
        }
    }
}

/// Fits a problem's conditions jointly.
///
/// ```
/// use neolung::models::lung::problem::{Problem, ProblemOptions, fit_problem};
/// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/problem/two-conditions.toml");
/// let p = Problem::read(std::path::Path::new(path)).unwrap();
/// let fit = fit_problem(&p, &ProblemOptions::default()).unwrap();
/// assert!(fit.result.converged);
/// assert_eq!(fit.conditions.len(), 2);
/// ```
pub fn fit_problem(
    problem: &Problem,
    options: &ProblemOptions,
) -> Result<ProblemFit, ProblemError> {
    let setups = (problem.conditions.iter())
        .map(|c| setup(problem, c, options))
        .collect::<Result<Vec<_>, _>>()?;
    let (names, maps) = columns(problem, &setups);
    let spec = joint_spec(problem, &setups, names, &maps)?;
    let ids: Vec<String> = problem.conditions.iter().map(|c| c.id.clone()).collect();
    let models: Vec<Observed> = setups.iter().map(|s| s.model.clone()).collect();
    let observations: Vec<Observations> = setups.iter().map(|s| s.observations.clone()).collect();
    let conditions: Vec<Condition<'_, Observed>> = (ids.iter().zip(&models).zip(&observations))
        .zip(&maps)
        .map(|(((id, m), o), map)| Condition::new(id, m, o, map.clone()))
        .collect();
    let JointFit {
        result,
        conditions: parts,
    } = fit_joint(&conditions, &spec)?;
    drop(conditions);
    let reports = (problem.conditions.iter().zip(&setups).zip(parts).zip(&maps))
        .map(|(((c, s), part), map)| {
            let columns: Vec<usize> = map.iter().map(|&(_, col)| col).collect();
            let breathing =
                (s.prepared.as_ref()).map(|p| p.report(&result.subset(&columns), &c.recording));
            let t = &s.observations.t;
            let at = |v: Option<&f64>| v.copied().unwrap_or(f64::NAN);
            ConditionReport {
                id: c.id.clone(),
                scenario: c.scenario.name(),
                window: (at(t.first()), at(t.last())),
                fit: part,
                breathing,
            }
        })
        .collect();
    let mechanics = (0..spec.names.len())
        .filter(|&k| is_mechanics(&spec.names[k], problem))
        .collect();
    Ok(ProblemFit {
        result,
        conditions: reports,
        mechanics,
        spec,
        models,
        observations,
        maps,
        ids,
    })
}

/// Whether a column is a shared or per-condition parameter (not a breathing one).
fn is_mechanics(column: &str, problem: &Problem) -> bool {
    let name = column.split('@').next().unwrap_or(column);
    (problem.shared.iter().chain(&problem.per_condition)).any(|p| p.name() == name)
}

/// The PEtab measurement table.
mod petab {
    use super::{ConditionEntry, ProblemError};
    use crate::data::{DataError, Recording, Signal};
    use std::collections::BTreeMap;
    use std::path::Path;

    const REQUIRED: [&str; 4] = [
        "observableId",
        "simulationConditionId",
        "time",
        "measurement",
    ];

    /// Reads the table into one recording per condition.
    pub(super) fn read(
        path: &Path,
        conditions: &[ConditionEntry],
    ) -> Result<BTreeMap<String, Recording>, ProblemError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| DataError {
            file: file.clone(),
            line: None,
            column: None,
            message: format!("cannot read the measurement table: {e}"),
        })?;
        Ok(parse(&file, &text, conditions)?)
    }

    type Rows = BTreeMap<String, BTreeMap<String, Vec<(f64, f64, usize)>>>;

    /// Parses the table: every row's condition defined, its observable known, times and values
    /// numbers.
    pub(super) fn parse(
        file: &str,
        text: &str,
        conditions: &[ConditionEntry],
    ) -> Result<BTreeMap<String, Recording>, DataError> {
        let err = |line: Option<usize>, column: Option<&str>, message: String| DataError {
            file: file.to_string(),
            line,
            column: column.map(str::to_string),
            message,
        };
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let header = text.lines().next().unwrap_or("");
        let delimiter = if header.contains('\t') { b'\t' } else { b',' };
        let mut reader = csv::ReaderBuilder::new()
            .delimiter(delimiter)
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let headers = reader
            .headers()
            .map_err(|e| err(Some(1), None, e.to_string()))?
            .clone();
        let position = |name: &str| headers.iter().position(|h| h == name);
        let mut at = [0usize; 4];
        for (slot, name) in at.iter_mut().zip(REQUIRED) {
            *slot = position(name).ok_or_else(|| {
                err(
                    Some(1),
                    Some(name),
                    format!(
                        "required column '{name}' is missing (a PEtab measurement table has {})",
                        REQUIRED.join(", ")
                    ),
                )
            })?;
        }
        let mut rows: Rows = BTreeMap::new();
        for (i, record) in reader.records().enumerate() {
            let line = i + 2;
            let record = record.map_err(|e| err(Some(line), None, e.to_string()))?;
            let field = |k: usize| record.get(at[k]).unwrap_or("");
            let (observable, condition) = (field(0), field(1));
            if !matches!(observable, "flow" | "ppl" | "volume") {
                return Err(err(
                    Some(line),
                    Some("observableId"),
                    format!("unknown observable '{observable}' (known: flow, ppl, volume)"),
                ));
            }
            if !conditions.iter().any(|c| c.id == condition) {
                let ids: Vec<&str> = conditions.iter().map(|c| c.id.as_str()).collect();
                return Err(err(
                    Some(line),
                    Some("simulationConditionId"),
                    format!(
                        "condition '{condition}' is not defined by the problem (its conditions: {})",
                        ids.join(", ")
                    ),
                ));
            }
            let number = |k: usize, name: &str| {
                let v = field(k);
                v.parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| {
                        err(
                            Some(line),
                            Some(name),
                            format!("'{v}' is not a finite number"),
                        )
                    })
            };
            let (t, y) = (number(2, "time")?, number(3, "measurement")?);
            if t < 0.0 {
                return Err(err(
                    Some(line),
                    Some("time"),
                    format!("time {t} is before t = 0, where every condition's solve starts"),
                ));
            }
            (rows.entry(condition.to_string()).or_default())
                .entry(observable.to_string())
                .or_default()
                .push((t, y, line));
        }
        let ignored: Vec<String> = (headers.iter())
            .filter(|h| !REQUIRED.contains(h))
            .map(str::to_string)
            .collect();
        rows.into_iter()
            .map(|(id, series)| {
                let mut rec = recording(file, &id, series)?;
                rec.ignored_columns = ignored.clone();
                Ok((id, rec))
            })
            .collect()
    }

    /// One condition's rows as a recording: flow and ppl required, every observable at the same
    /// times.
    fn recording(
        file: &str,
        id: &str,
        mut series: BTreeMap<String, Vec<(f64, f64, usize)>>,
    ) -> Result<Recording, DataError> {
        let err = |line: Option<usize>, message: String| DataError {
            file: file.to_string(),
            line,
            column: Some("time".into()),
            message: format!("condition {id}: {message}"),
        };
        for rows in series.values_mut() {
            rows.sort_by(|a, b| a.0.total_cmp(&b.0));
            if let Some(w) = rows.windows(2).find(|w| w[0].0 == w[1].0) {
                return Err(err(
                    Some(w[1].2),
                    format!(
                        "two measurements at t = {} (lines {} and {})",
                        w[0].0, w[0].2, w[1].2
                    ),
                ));
            }
        }
        let take =
            |name: &str, series: &mut BTreeMap<String, Vec<(f64, f64, usize)>>| series.remove(name);
        let Some(flow) = take("flow", &mut series) else {
            return Err(err(None, "has no 'flow' rows".into()));
        };
        let Some(ppl) = take("ppl", &mut series) else {
            return Err(err(None, "has no 'ppl' rows".into()));
        };
        let volume = take("volume", &mut series);
        let t: Vec<f64> = flow.iter().map(|r| r.0).collect();
        for (name, rows) in [("ppl", Some(&ppl)), ("volume", volume.as_ref())] {
            let Some(rows) = rows else { continue };
            if rows.len() != t.len() || rows.iter().zip(&t).any(|(r, t)| r.0 != *t) {
                return Err(err(
                    None,
                    format!(
                        "its {name} is measured at other times than its flow ({} against {} \
                         rows): every observable of a condition must share the times",
                        rows.len(),
                        t.len()
                    ),
                ));
            }
        }
        let values = |rows: &[(f64, f64, usize)]| rows.iter().map(|r| r.1).collect();
        let mut signals = vec![Signal {
            name: "ppl",
            values: values(&ppl),
        }];
        signals.extend(volume.map(|v| Signal {
            name: "volume",
            values: values(&v),
        }));
        Ok(Recording {
            vdot: values(&flow),
            signals,
            t,
            ignored_columns: Vec::new(),
        })
    }
}
