//! Several conditions of one infant fitted together, for any model: a problem file (TOML) names
//! the model, the shared parameters, the per-condition ones and the conditions (scenario,
//! overrides, data, window, breathing); [`fit_problem`] fits them jointly with [`fit_joint`].
//!
//! ```toml
//! # model = "foster"                              # lung (the default), foster or taa
//! params = ["gamma", "k", "Rum", "Rumult", "dw"]   # shared: one value for every condition
//! per_condition = ["Amus"]                         # one value per condition: Amus@none, Amus@cpap
//! # measurements = "measurements.tsv"             # a PEtab measurement table instead of `data`
//!
//! [[condition]]
//! id = "none"
//! scenario = "high-none"
//! data = "none.csv"            # relative to this file; columns t, flow and any of the model's
//!                              # signals (ppl, vrc, vab, volume)
//! window = [2, 4]              # default breaths 3 and 4 (the paper's [2, 4) s); the whole
//!                              # recording with `breathing` or a measurement table
//! # exclude = [[2.5, 2.8]]     # stretches left out of the residuals (artefacts)
//! # volume_baseline = "linear" # under a recorded volume: none, offset or linear (the default)
//! # data = "none.edf"          # an EDF/EDF+ file instead, with
//! # channels = "flow=Flow,ppl=Pes"      # its channels (default: labelled as the signals)
//! # exclude_annotations = ["artefact"]  # and the annotations whose stretches are left out
//!
//! [[condition]]
//! id = "cpap"
//! scenario = "high-cpap"
//! data = "cpap.csv"
//! set = { Pao = 6 }            # overrides of this condition's parameters
//! # breathing = "detect"       # or a breaths file; with waveform (or "auto": by BIC),
//! #                            # inspiratory_fraction, warmup
//!
//! [start]                      # optional start values: NAME (shared) or "NAME@ID"
//! [bounds]                     # optional bounds: NAME = [lo, hi] or "NAME@ID" = [lo, hi]
//! ```
//!
//! **The PEtab measurement table** (tab- or comma-separated, one measurement per row): columns
//! `observableId` (`flow` in ml/s and the model's signals: `ppl` in cmH2O, `vrc` and `vab` in
//! ml, `volume` in ml relative to FRC), `simulationConditionId` (a condition's `id`), `time`
//! (s) and `measurement`. Other PEtab columns (`noiseParameters`, `datasetId`, `replicateId`,
//! …) are read past and reported. Every observable of a condition must be measured at the same
//! times, none before t = 0. A condition without a `window` fits every one of its rows.
//!
//! Columns of the joint fit, in order: the shared parameters, then for each condition its
//! per-condition parameters, (with `breathing`) its φ, onsets and amplitudes, and (with a
//! recorded volume) its baseline's `volume_offset` and `volume_drift`, each named `NAME@ID`. One condition with no per-condition parameter is today's single fit, exactly.
//! Conditions breathing regularly and conditions breathing a recorded pattern mix freely.

// Indices: per-condition vectors are built together, one entry per condition.
#![allow(clippy::indexing_slicing)]

mod petab;
mod setup;

use super::breathed::Breathable;
use super::catalogue::{Catalogued, InitialPelValue};
use super::conditions::{
    Named, check_ids, chosen_model, column_name, condition_values, parameter_lists, read_toml,
};
use super::foster::Foster;
use super::lung::LungModel;
use super::recording::{BreathingOptions, BreathingReport, Source};
use super::taa::Taa;
use crate::breathing::Waveform;
use crate::breathing::file::Marked;
use crate::data::channels::ChannelMap;
use crate::data::{DataError, Recording};
use crate::fit::baseline::{Baseline, Term};
use crate::fit::joint::{Condition, ConditionFit, JointFit, JointSpec, fit_joint};
use crate::fit::profile::{Profile, ProfileOptions, profile_joint};
use crate::fit::verdict::{Verdict, VerdictError, VerdictOptions, check_joint};
use crate::fit::{FitError, FitResult, JacobianKind, LmVariant, Observations};
use crate::model::{Dispatch, ParametricModel, StateCount};
use crate::ode::Options;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A problem that cannot be used, naming the file and what is wrong.
///
/// ```
/// use neolung::models::problem::AnyProblem;
/// let e = AnyProblem::parse("p.toml", "params = [\"k\"]\n", std::path::Path::new(".")).unwrap_err();
/// assert!(e.to_string().contains("no [[condition]]"));
/// ```
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ProblemError {
    /// The problem file is malformed or inconsistent.
    #[error("{file}: {message}")]
    Invalid {
        /// The problem file.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// A condition cannot be used, for a cause of its own.
    #[error("{file}: condition {id}: {source}")]
    Condition {
        /// The problem file.
        file: String,
        /// The condition's id.
        id: String,
        /// Why.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The file is not TOML of a problem.
    #[error("{file}: {source}")]
    Toml {
        /// The problem file.
        file: String,
        /// Why.
        source: toml::de::Error,
    },
    /// A data file cannot be used.
    #[error(transparent)]
    Data(#[from] DataError),
    /// The fit could not be set up or failed.
    #[error(transparent)]
    Fit(#[from] FitError),
    /// A check of the identifiability verdict failed ([`ProblemFit::check`]).
    #[error(transparent)]
    Verdict(#[from] VerdictError),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ProblemFile {
    #[serde(default)]
    model: Option<String>,
    params: Vec<String>,
    #[serde(default)]
    per_condition: Vec<String>,
    #[serde(default)]
    measurements: Option<PathBuf>,
    #[serde(default)]
    jacobian: Option<JacobianKind>,
    #[serde(default)]
    solver: Option<LmVariant>,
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
struct ConditionEntry {
    id: String,
    scenario: String,
    #[serde(default)]
    data: Option<PathBuf>,
    #[serde(default, deserialize_with = "crate::pair::option")]
    window: Option<[f64; 2]>,
    #[serde(default, deserialize_with = "crate::pair::list")]
    exclude: Vec<[f64; 2]>,
    #[serde(default)]
    channels: Option<String>,
    #[serde(default)]
    exclude_annotations: Vec<String>,
    #[serde(default)]
    volume_baseline: Option<String>,
    #[serde(default)]
    set: BTreeMap<String, f64>,
    #[serde(default)]
    initial_pel: Option<InitialPelValue>,
    #[serde(default)]
    breathing: Option<String>,
    #[serde(default)]
    waveform: Option<String>,
    #[serde(default)]
    inspiratory_fraction: Option<f64>,
    #[serde(default)]
    warmup: Option<f64>,
}

/// One condition of a problem, resolved: its model, its recording, how it breathes.
///
/// ```
/// use neolung::models::lung::LungModel;
/// use neolung::models::problem;
/// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/problem/two-conditions.toml");
/// let p = problem::read::<LungModel, 4>(std::path::Path::new(path)).unwrap();
/// let c = &p.conditions[1];
/// assert_eq!((c.id.as_str(), c.window, c.breathing.is_none()), ("cpap", Some((2.0, 4.0)), true));
/// ```
#[derive(Clone, Debug)]
pub struct ProblemCondition<M> {
    /// Its id.
    pub id: String,
    /// Its scenario.
    pub scenario: String,
    /// Its model: the scenario with the condition's overrides and start.
    pub model: M,
    /// Its recording (whole).
    pub recording: Recording,
    /// Where the recording came from (for messages).
    pub source: String,
    /// The fitted window; `None`: the default (breaths 3 and 4, or with breathing the whole
    /// recording).
    pub window: Option<(f64, f64)>,
    /// Stretches `(a, b)` left out of its residuals (artefacts); the model runs through them.
    pub exclude: Vec<(f64, f64)>,
    /// How it breathes: `None`, the model's regular drive; else the breathing fit's options.
    pub breathing: Option<BreathingOptions>,
    /// The baseline fitted under its recorded `volume` (an offset and a drift by default).
    pub volume_baseline: Baseline,
    /// Whether its waveform is chosen by BIC (`waveform = "auto"`): each of the three fitted to
    /// it alone, the one kept then fitted jointly (`breathing.waveform` is then unused).
    pub waveform_auto: bool,
}

/// A multi-condition estimation problem of model `M`.
///
/// ```
/// use neolung::models::lung::LungModel;
/// use neolung::models::problem;
/// let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/problem");
/// let p = problem::read::<LungModel, 4>(std::path::Path::new(&format!("{dir}/two-conditions.toml"))).unwrap();
/// assert_eq!(p.conditions.len(), 2);
/// assert_eq!(p.column_names()[5], "Amus@none");
/// ```
#[derive(Clone, Debug)]
pub struct Problem<M> {
    /// The problem file (for messages).
    pub file: String,
    /// Shared parameters (table position, name).
    pub shared: Vec<Named>,
    /// Per-condition parameters (table position, name).
    pub per_condition: Vec<Named>,
    /// The conditions, in the file's order.
    pub conditions: Vec<ProblemCondition<M>>,
    /// The Jacobian (default `ad`).
    pub jacobian: JacobianKind,
    /// The least-squares method (default `scaled`).
    pub method: LmVariant,
    /// Start values by column name.
    pub start: BTreeMap<String, f64>,
    /// Bounds by column name.
    pub bounds: BTreeMap<String, [f64; 2]>,
}

impl<M> Problem<M> {
    /// The names of the joint fit's columns before breathing parameters: the shared, then
    /// each condition's own (`NAME@ID`).
    ///
    /// ```
    /// use neolung::models::lung::LungModel;
    /// use neolung::models::problem;
    /// let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/problem");
    /// let p = problem::read::<LungModel, 4>(std::path::Path::new(&format!("{dir}/two-conditions.toml"))).unwrap();
    /// assert_eq!(p.column_names().len(), 5 + 2);
    /// ```
    pub fn column_names(&self) -> Vec<String> {
        let mut names: Vec<String> = self.shared.iter().map(|p| p.1.clone()).collect();
        for c in &self.conditions {
            names.extend(self.per_condition.iter().map(|p| column_name(&p.1, &c.id)));
        }
        names
    }

    /// A note for each condition whose recording has columns the fit reads past.
    ///
    /// ```
    /// use neolung::models::lung::LungModel;
    /// use neolung::models::problem;
    /// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/problem/two-conditions-petab.toml");
    /// let p = problem::read::<LungModel, 4>(std::path::Path::new(path)).unwrap();
    /// assert!(p.notes().iter().all(|n| n.contains("ignoring columns")));
    /// ```
    pub fn notes(&self) -> Vec<String> {
        (self.conditions.iter())
            .filter(|c| !c.recording.ignored_columns.is_empty())
            .map(|c| {
                format!(
                    "{} (condition {}): ignoring columns {}",
                    c.source,
                    c.id,
                    c.recording.ignored_columns.join(", ")
                )
            })
            .collect()
    }
}

/// Reads a problem file of model `M`; data paths are relative to its folder.
///
/// ```
/// use neolung::models::lung::LungModel;
/// use neolung::models::problem;
/// assert!(problem::read::<LungModel, 4>(std::path::Path::new("no/such/problem.toml")).is_err());
/// ```
pub fn read<M: Catalogued<N>, const N: usize>(path: &Path) -> Result<Problem<M>, ProblemError> {
    let (file, text, dir) = read_toml(path, "problem")
        .map_err(|(file, message)| ProblemError::Invalid { file, message })?;
    parse::<M, N>(&file, &text, dir)
}

/// Parses a problem file's text for model `M`; `file` names it in messages, data paths are
/// relative to `dir`. A file naming another model is refused.
///
/// ```
/// use neolung::models::lung::LungModel;
/// use neolung::models::problem;
/// let text = "params = [\"k\"]\nper_condition = [\"k\"]\n[[condition]]\nid = \"a\"\nscenario = \"high-none\"\ndata = \"x.csv\"\n";
/// let e = problem::parse::<LungModel, 4>("p.toml", text, std::path::Path::new(".")).unwrap_err();
/// assert!(e.to_string().contains("both shared and per-condition"));
/// ```
pub fn parse<M: Catalogued<N>, const N: usize>(
    file: &str,
    text: &str,
    dir: &Path,
) -> Result<Problem<M>, ProblemError> {
    let raw = raw_file(file, text)?;
    chosen_model(raw.model.as_deref(), Some(M::NAME)).map_err(|m| invalid(file, m))?;
    resolve(file, &raw, dir)
}

fn invalid(file: &str, message: String) -> ProblemError {
    ProblemError::Invalid {
        file: file.to_string(),
        message,
    }
}

fn raw_file(file: &str, text: &str) -> Result<ProblemFile, ProblemError> {
    toml::from_str(text).map_err(|source| ProblemError::Toml {
        file: file.to_string(),
        source,
    })
}

fn resolve<M: Catalogued<N>, const N: usize>(
    file: &str,
    raw: &ProblemFile,
    dir: &Path,
) -> Result<Problem<M>, ProblemError> {
    let invalid = |message: String| invalid(file, message);
    let (shared, per_condition) =
        parameter_lists::<M, N>(&raw.params, &raw.per_condition).map_err(invalid)?;
    if raw.conditions.is_empty() {
        return Err(invalid("no [[condition]] entries".into()));
    }
    check_ids(raw.conditions.iter().map(|c| c.id.as_str())).map_err(invalid)?;
    let table = match &raw.measurements {
        Some(m) => Some(petab::read(&dir.join(m), &raw.conditions, M::RECORDABLE)?),
        None => None,
    };
    let conditions = (raw.conditions.iter())
        .map(|c| resolve_condition::<M, N>(file, dir, c, table.as_ref()))
        .collect::<Result<Vec<_>, _>>()?;
    let breathing = conditions.iter().any(|c| c.breathing.is_some());
    if breathing
        && let Some(p) = (shared.iter().chain(&per_condition))
            .find(|p| super::breathed::PATTERN_SETS.contains(&p.1.as_str()))
    {
        return Err(invalid(format!(
            "{} does not enter a breathing pattern (each breath has its own amplitude and \
             onset, fitted); leave it out of params and per_condition",
            p.1
        )));
    }
    let problem = Problem {
        file: file.to_string(),
        shared,
        per_condition,
        conditions,
        jacobian: raw.jacobian.unwrap_or(JacobianKind::Ad),
        method: raw.solver.unwrap_or(LmVariant::Scaled),
        start: raw.start.clone(),
        bounds: raw.bounds.clone(),
    };
    let names = problem.column_names();
    if let Some(key) =
        (problem.start.keys().chain(problem.bounds.keys())).find(|k| !names.contains(k))
    {
        return Err(invalid(format!(
            "start or bounds for '{key}', which is not fitted (fitted: {})",
            names.join(", ")
        )));
    }
    Ok(problem)
}

/// A condition's `exclude` stretches and those of the annotations `exclude_annotations` names.
fn exclusions(
    c: &ConditionEntry,
    rec: &Recording,
    source: &str,
) -> Result<Vec<(f64, f64)>, ProblemError> {
    let mut out: Vec<(f64, f64)> = c.exclude.iter().map(|&[a, b]| (a, b)).collect();
    for p in &c.exclude_annotations {
        out.extend(rec.annotated(source, p)?);
    }
    Ok(out)
}

fn resolve_condition<M: Catalogued<N>, const N: usize>(
    file: &str,
    dir: &Path,
    c: &ConditionEntry,
    table: Option<&BTreeMap<String, Recording>>,
) -> Result<ProblemCondition<M>, ProblemError> {
    let failed = |source: Box<dyn std::error::Error + Send + Sync>| ProblemError::Condition {
        file: file.to_string(),
        id: c.id.clone(),
        source,
    };
    let invalid = |message: String| failed(message.into());
    let scenario = (M::table().scenario(&c.scenario))
        .map_err(|e| failed(e.into()))?
        .name;
    let values = condition_values::<M, N>(scenario, &c.set).map_err(&invalid)?;
    let model =
        M::condition(scenario, values, c.initial_pel.as_ref()).map_err(|e| failed(e.into()))?;
    let (recording, source) = match (&c.data, table) {
        (Some(_), Some(_)) => {
            return Err(invalid(
                "has `data` and the problem a measurement table: give one or the other".into(),
            ));
        }
        (Some(path), None) => {
            let path = dir.join(path);
            let map = ChannelMap::parse(c.channels.as_deref().unwrap_or(""))?;
            (
                Recording::read_with(&path, &map)?,
                path.display().to_string(),
            )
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
    let (breathing, waveform_auto) = breathing_options(dir, c).map_err(failed)?;
    let exclude = exclusions(c, &recording, &source)?;
    let volume_baseline = Baseline::from_name(c.volume_baseline.as_deref().unwrap_or("linear"))
        .map_err(|e| failed(e.into()))?;
    Ok(ProblemCondition {
        id: c.id.clone(),
        scenario: scenario.to_string(),
        model,
        recording,
        source,
        window,
        exclude,
        breathing,
        volume_baseline,
        waveform_auto,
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

/// A condition's breathing options (`None` for `regular` or none given), and whether its
/// waveform is `auto`. The fitted mechanics are the problem's, set when the condition is fitted.
fn breathing_options(
    dir: &Path,
    c: &ConditionEntry,
) -> Result<(Option<BreathingOptions>, bool), Box<dyn std::error::Error + Send + Sync>> {
    let source = match c.breathing.as_deref().map(str::trim) {
        None | Some("regular") => {
            if c.waveform.is_some() || c.inspiratory_fraction.is_some() || c.warmup.is_some() {
                return Err(
                    "waveform, inspiratory_fraction and warmup need breathing = \"detect\" or a \
                     breaths file"
                        .into(),
                );
            }
            return Ok((None, false));
        }
        Some("detect") => Source::detect(),
        Some(path) => Source::Marked(Marked::read(&dir.join(path))?),
    };
    let name = c.waveform.as_deref().unwrap_or("sine");
    let auto = name.trim().eq_ignore_ascii_case("auto");
    let waveform = match auto {
        true => Waveform::Sine,
        false => Waveform::from_name(name)?,
    };
    let mut opts = BreathingOptions::new(source, waveform, Vec::new());
    opts.inspiratory_fraction = c.inspiratory_fraction;
    if let Some(w) = c.warmup {
        if !(w.is_finite() && (0.0..=20.0).contains(&w)) {
            return Err(format!("warmup {w} must lie in 0 … 20 breaths").into());
        }
        opts.warmup = w;
    }
    Ok((Some(opts), auto))
}

/// How a problem is fitted beyond what its file says.
///
/// ```
/// let o = neolung::models::problem::ProblemOptions::default();
/// assert!(!o.solver.sens_error_control);
/// ```
#[derive(Clone, Debug)]
#[non_exhaustive]
pub struct ProblemOptions {
    /// Integrator settings of every solve.
    pub solver: Options,
}

impl ProblemOptions {
    /// Every solve with `solver`'s settings.
    ///
    /// ```
    /// use neolung::models::problem::ProblemOptions;
    /// let o = ProblemOptions::new({ let mut o = neolung::ode::Options::default(); o.rtol = 1e-8; o });
    /// assert_eq!(o.solver.rtol, 1e-8);
    /// ```
    pub fn new(solver: Options) -> Self {
        ProblemOptions { solver }
    }
}

impl Default for ProblemOptions {
    fn default() -> Self {
        ProblemOptions::new(Options {
            sens_error_control: false,
            ..Options::default()
        })
    }
}

/// One condition's part of a problem's fit.
///
/// ```
/// use neolung::models::problem::{AnyProblem, ProblemOptions};
/// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/problem/two-conditions.toml");
/// let p = AnyProblem::read(std::path::Path::new(path)).unwrap();
/// let fit = p.fit(&ProblemOptions::default()).unwrap();
/// assert_eq!((fit.conditions[0].id.as_str(), fit.conditions[0].fit.samples), ("none", 200));
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct ConditionReport {
    /// The condition's id.
    pub id: String,
    /// Its scenario.
    pub scenario: String,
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
/// use neolung::models::problem::{AnyProblem, ProblemOptions};
/// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/problem/two-conditions.toml");
/// let fit = AnyProblem::read(std::path::Path::new(path)).unwrap().fit(&ProblemOptions::default()).unwrap();
/// assert!(fit.result.converged && fit.mechanics.len() == 7);
/// assert_eq!(fit.baseline.len(), 4); // each recorded volume's offset and drift
/// assert_eq!((fit.model, fit.jacobian.name()), ("lung", "ad"));
/// ```
#[derive(Clone, Debug)]
pub struct ProblemFit {
    /// The model's name.
    pub model: &'static str,
    /// The fit over every column.
    pub result: FitResult,
    /// Each condition's part.
    pub conditions: Vec<ConditionReport>,
    /// The columns that are mechanics (shared and per-condition): the rest are breathing
    /// parameters and the baselines.
    pub mechanics: Vec<usize>,
    /// The columns of the recorded volumes' baselines (`volume_offset@ID`, `volume_drift@ID`).
    pub baseline: Vec<usize>,
    /// The joint specification.
    pub spec: JointSpec,
    /// The Jacobian used.
    pub jacobian: JacobianKind,
    /// The least-squares method used.
    pub method: LmVariant,
    joint: Arc<dyn Profiles>,
}

impl ProblemFit {
    /// The result restricted to the mechanics (shared and per-condition parameters).
    ///
    /// ```
    /// # use neolung::models::problem::{AnyProblem, ProblemOptions};
    /// # let p = AnyProblem::read(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/problem/two-conditions.toml"))).unwrap();
    /// let fit = p.fit(&ProblemOptions::default()).unwrap();
    /// assert_eq!(fit.mechanics_result().params.len(), fit.mechanics.len());
    /// ```
    pub fn mechanics_result(&self) -> FitResult {
        self.result.subset(&self.mechanics)
    }

    /// The result restricted to the mechanics and then the recorded volumes' baselines: what
    /// the command line, its JSON and the Python package report.
    ///
    /// ```
    /// # use neolung::models::problem::{AnyProblem, ProblemOptions};
    /// # let p = AnyProblem::read(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/problem/two-conditions.toml"))).unwrap();
    /// let fit = p.fit(&ProblemOptions::default()).unwrap();
    /// let names: Vec<String> = fit.reported_result().params.into_iter().map(|p| p.name).collect();
    /// assert_eq!(names[7..], ["volume_offset@none", "volume_drift@none", "volume_offset@cpap", "volume_drift@cpap"]);
    /// ```
    pub fn reported_result(&self) -> FitResult {
        let keep: Vec<usize> = self
            .mechanics
            .iter()
            .chain(&self.baseline)
            .copied()
            .collect();
        self.result.subset(&keep)
    }

    /// Profiles of the columns named `which` (default: the shared parameters, else every
    /// mechanics column).
    ///
    /// ```
    /// # use neolung::models::problem::{AnyProblem, ProblemOptions};
    /// # use neolung::fit::profile::ProfileOptions;
    /// # let p = AnyProblem::read(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/problem/two-conditions.toml"))).unwrap();
    /// let fit = p.fit(&ProblemOptions::default()).unwrap();
    /// let profiles = fit.profile(Some(&["gamma".to_string()]), &ProfileOptions::default()).unwrap();
    /// assert_eq!(profiles[0].name, "gamma");
    /// assert!(fit.profile(Some(&["q".to_string()]), &ProfileOptions::default()).is_err());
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
        Ok(self
            .joint
            .profile(&self.spec, &self.result, &columns, opts)?)
    }

    /// Checks the combinations `verdict` (of this fit) names: each one's parameter held at its
    /// estimate, the other columns re-fitted jointly and profiled
    /// ([`check_joint`]).
    ///
    /// ```
    /// use neolung::fit::profile::ProfileOptions;
    /// use neolung::fit::verdict::{VerdictOptions, verdict};
    /// use neolung::models::problem::{AnyProblem, ProblemOptions};
    /// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/problem/two-conditions.toml");
    /// let fit = AnyProblem::read(std::path::Path::new(path)).unwrap().fit(&ProblemOptions::default()).unwrap();
    /// let mut po = ProfileOptions::default();
    /// (po.target_points, po.max_points) = (4, 12);
    /// let (names, vo) = (vec!["k".to_string()], VerdictOptions::default());
    /// let mut v = verdict(&fit.result, &fit.profile(Some(&names), &po).unwrap(), &vo).unwrap();
    /// fit.check(&mut v, &po, &vo).unwrap();
    /// assert!(v.params[0].held.is_none() || v.params[0].combination.is_some());
    /// ```
    pub fn check(
        &self,
        verdict: &mut Verdict,
        profile: &ProfileOptions,
        opts: &VerdictOptions,
    ) -> Result<(), ProblemError> {
        Ok((self.joint).check(verdict, &self.spec, &self.result, profile, opts)?)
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

/// The conditions of a fitted problem, kept for its profiles whatever the model.
trait Profiles: std::fmt::Debug + Send + Sync {
    fn profile(
        &self,
        spec: &JointSpec,
        result: &FitResult,
        columns: &[usize],
        opts: &ProfileOptions,
    ) -> Result<Vec<Profile>, FitError>;

    fn check(
        &self,
        verdict: &mut Verdict,
        spec: &JointSpec,
        result: &FitResult,
        profile: &ProfileOptions,
        opts: &VerdictOptions,
    ) -> Result<(), VerdictError>;
}

/// The conditions' models, data and column maps.
#[derive(Debug)]
struct Joint<Mo> {
    ids: Vec<String>,
    models: Vec<Mo>,
    observations: Vec<Observations>,
    maps: Vec<Vec<(usize, usize)>>,
    baselines: Vec<Vec<(Term, usize)>>,
}

impl<Mo> Joint<Mo> {
    fn conditions(&self) -> Vec<Condition<'_, Mo>> {
        (self.ids.iter().zip(&self.models).zip(&self.observations))
            .zip(self.maps.iter().zip(&self.baselines))
            .map(|(((id, m), o), (map, baseline))| Condition {
                baseline: baseline.clone(),
                ..Condition::new(id, m, o, map.clone())
            })
            .collect()
    }
}

/// [`Joint`] of `N` states.
#[derive(Debug)]
struct Kept<Mo, const N: usize>(Joint<Mo>);

impl<Mo, const N: usize> Profiles for Kept<Mo, N>
where
    Mo: ParametricModel<N> + std::fmt::Debug + Send,
    StateCount<N>: Dispatch,
{
    fn profile(
        &self,
        spec: &JointSpec,
        result: &FitResult,
        columns: &[usize],
        opts: &ProfileOptions,
    ) -> Result<Vec<Profile>, FitError> {
        profile_joint(&self.0.conditions(), spec, result, columns, opts)
    }

    fn check(
        &self,
        verdict: &mut Verdict,
        spec: &JointSpec,
        result: &FitResult,
        profile: &ProfileOptions,
        opts: &VerdictOptions,
    ) -> Result<(), VerdictError> {
        check_joint(verdict, &self.0.conditions(), spec, result, profile, opts)
    }
}

/// Fits a problem's conditions jointly.
///
/// ```
/// use neolung::models::lung::LungModel;
/// use neolung::models::problem::{self, ProblemOptions, fit_problem};
/// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/problem/two-conditions.toml");
/// let p = problem::read::<LungModel, 4>(std::path::Path::new(path)).unwrap();
/// let fit = fit_problem(&p, &ProblemOptions::default()).unwrap();
/// assert!(fit.result.converged);
/// assert_eq!(fit.conditions.len(), 2);
/// ```
pub fn fit_problem<M, const N: usize>(
    problem: &Problem<M>,
    options: &ProblemOptions,
) -> Result<ProblemFit, ProblemError>
where
    M: Breathable<N> + std::fmt::Debug + Send + 'static,
    StateCount<N>: Dispatch,
{
    let setups = (problem.conditions.iter())
        .map(|c| setup::setup(problem, c, options))
        .collect::<Result<Vec<_>, _>>()?;
    let (names, maps, baselines) = setup::columns(problem, &setups);
    let spec = setup::joint_spec(problem, &setups, names, &maps, &baselines)?;
    let joint = Joint {
        ids: problem.conditions.iter().map(|c| c.id.clone()).collect(),
        models: setups.iter().map(|s| s.model.clone()).collect(),
        observations: setups.iter().map(|s| s.observations.clone()).collect(),
        maps,
        baselines,
    };
    let JointFit {
        result,
        conditions: parts,
    } = fit_joint(&joint.conditions(), &spec)?;
    let reports = (problem
        .conditions
        .iter()
        .zip(&setups)
        .zip(parts)
        .zip(&joint.maps))
    .map(|(((c, s), part), map)| {
        let columns: Vec<usize> = map.iter().map(|&(_, col)| col).collect();
        let breathing = (s.prepared.as_ref()).map(|p| {
            let mut b = p.report(&result.subset(&columns), &c.recording);
            b.waveforms = s.waveforms.clone();
            b
        });
        let t = &s.observations.t;
        let at = |v: Option<&f64>| v.copied().unwrap_or(f64::NAN);
        ConditionReport {
            id: c.id.clone(),
            scenario: c.scenario.clone(),
            window: (at(t.first()), at(t.last())),
            fit: part,
            breathing,
        }
    })
    .collect();
    let mechanics = (0..spec.names.len())
        .filter(|&k| is_mechanics(&spec.names[k], problem))
        .collect();
    let baseline = joint.baselines.iter().flatten().map(|b| b.1).collect();
    Ok(ProblemFit {
        model: M::NAME,
        result,
        conditions: reports,
        mechanics,
        baseline,
        spec,
        jacobian: problem.jacobian,
        method: problem.method,
        joint: Arc::new(Kept::<_, N>(joint)),
    })
}

/// Whether a column is a shared or per-condition parameter (not a breathing one).
fn is_mechanics<M>(column: &str, problem: &Problem<M>) -> bool {
    let name = column.split('@').next().unwrap_or(column);
    (problem.shared.iter().chain(&problem.per_condition)).any(|p| p.1 == name)
}

/// A problem file of any model, the model named by its `model` key (default `lung`).
///
/// ```
/// use neolung::models::problem::AnyProblem;
/// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/problem/foster-two-cpap.toml");
/// let p = AnyProblem::read(std::path::Path::new(path)).unwrap();
/// assert_eq!(p.model(), "foster");
/// ```
#[derive(Clone, Debug)]
#[non_exhaustive]
pub enum AnyProblem {
    /// The seed lung's.
    Lung(Problem<LungModel>),
    /// foster's.
    Foster(Problem<Foster>),
    /// taa's.
    Taa(Problem<Taa>),
}

/// `$body` with `$p` bound to the problem of whichever model.
macro_rules! each {
    ($any:expr, $p:ident => $body:expr) => {
        match $any {
            AnyProblem::Lung($p) => $body,
            AnyProblem::Foster($p) => $body,
            AnyProblem::Taa($p) => $body,
        }
    };
}

impl AnyProblem {
    /// Reads a problem file; data paths are relative to its folder.
    ///
    /// ```
    /// use neolung::models::problem::AnyProblem;
    /// assert!(AnyProblem::read(std::path::Path::new("no/such.toml")).is_err());
    /// ```
    pub fn read(path: &Path) -> Result<AnyProblem, ProblemError> {
        AnyProblem::read_for(path, None)
    }

    /// Reads a problem file for `model` (`None`: the file's `model`, default `lung`); a file
    /// naming another model is refused.
    ///
    /// ```
    /// use neolung::models::problem::AnyProblem;
    /// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/problem/foster-two-cpap.toml");
    /// let e = AnyProblem::read_for(std::path::Path::new(path), Some("taa")).unwrap_err();
    /// assert!(e.to_string().contains("for model foster, not taa"));
    /// ```
    pub fn read_for(path: &Path, model: Option<&str>) -> Result<AnyProblem, ProblemError> {
        let (file, text, dir) = read_toml(path, "problem")
            .map_err(|(file, message)| ProblemError::Invalid { file, message })?;
        AnyProblem::parse_for(&file, &text, dir, model)
    }

    /// Parses a problem file's text.
    ///
    /// ```
    /// use neolung::models::problem::AnyProblem;
    /// let text = "model = \"lungs\"\nparams = [\"k\"]\n";
    /// let e = AnyProblem::parse("p.toml", text, std::path::Path::new(".")).unwrap_err();
    /// assert!(e.to_string().contains("unknown model 'lungs'"));
    /// ```
    pub fn parse(file: &str, text: &str, dir: &Path) -> Result<AnyProblem, ProblemError> {
        AnyProblem::parse_for(file, text, dir, None)
    }

    /// Parses a problem file's text for `model`, as [`read_for`](Self::read_for) does.
    ///
    /// ```
    /// use neolung::models::problem::AnyProblem;
    /// let text = "model = \"foster\"\nparams = [\"k\"]\n[[condition]]\nid = \"a\"\nscenario = \"treated-cpap0\"\n";
    /// let e = AnyProblem::parse_for("p.toml", text, std::path::Path::new("."), Some("lung")).unwrap_err();
    /// assert!(e.to_string().contains("for model foster, not lung"));
    /// ```
    pub fn parse_for(
        file: &str,
        text: &str,
        dir: &Path,
        model: Option<&str>,
    ) -> Result<AnyProblem, ProblemError> {
        let raw = raw_file(file, text)?;
        let chosen = chosen_model(raw.model.as_deref(), model).map_err(|m| invalid(file, m))?;
        Ok(match chosen.as_str() {
            "lung" => AnyProblem::Lung(resolve(file, &raw, dir)?),
            "foster" => AnyProblem::Foster(resolve(file, &raw, dir)?),
            "taa" => AnyProblem::Taa(resolve(file, &raw, dir)?),
            other => {
                return Err(invalid(
                    file,
                    format!("unknown model '{other}': lung, foster or taa"),
                ));
            }
        })
    }

    /// The model's name.
    ///
    /// ```
    /// use neolung::models::problem::AnyProblem;
    /// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/problem/two-conditions.toml");
    /// assert_eq!(AnyProblem::read(std::path::Path::new(path)).unwrap().model(), "lung");
    /// ```
    pub fn model(&self) -> &'static str {
        match self {
            AnyProblem::Lung(_) => LungModel::NAME,
            AnyProblem::Foster(_) => Foster::NAME,
            AnyProblem::Taa(_) => Taa::NAME,
        }
    }

    /// The notes of [`Problem::notes`].
    ///
    /// ```
    /// use neolung::models::problem::AnyProblem;
    /// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/problem/two-conditions.toml");
    /// assert!(AnyProblem::read(std::path::Path::new(path)).unwrap().notes().is_empty());
    /// ```
    pub fn notes(&self) -> Vec<String> {
        each!(self, p => p.notes())
    }

    /// The joint fit ([`fit_problem`]).
    ///
    /// ```
    /// use neolung::models::problem::{AnyProblem, ProblemOptions};
    /// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/problem/foster-two-cpap.toml");
    /// let fit = AnyProblem::read(std::path::Path::new(path)).unwrap().fit(&ProblemOptions::default()).unwrap();
    /// assert!(fit.result.converged);
    /// assert_eq!(fit.spec.names[..2], ["k", "TLC"]);
    /// ```
    pub fn fit(&self, options: &ProblemOptions) -> Result<ProblemFit, ProblemError> {
        each!(self, p => fit_problem(p, options))
    }
}
