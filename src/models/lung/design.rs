//! Which data to collect: candidate experiments on the lung model, each a set of conditions and
//! observables with its sampling, length and noise, ranked by the exact Fisher information of
//! their shared and per-condition parameters before any infant is recorded
//! ([`crate::ident::design`]); and the check of a prediction against a study of joint fits.
//!
//! ```toml
//! noise = 0.02                                   # SD = noise × max |y| of each output
//! params = ["gamma", "k", "Rum", "Rumult", "dw"] # shared (the default)
//! per_condition = ["Amus"]                       # one per condition (the default)
//! observables = ["flow", "ppl"]                  # flow, ppl, volume (relative to FRC)
//! sample_interval = 0.01                         # s (default)
//! window = [2, 4]                                # s (default); or `breaths = N` from its start
//!
//! [[condition]]                                  # optional: conditions with overrides
//! id = "cpap6"
//! scenario = "high-cpap"
//! set = { Pao = 6 }
//!
//! [[design]]
//! name = "none alone"
//! conditions = ["high-none"]                     # scenario names or condition ids
//!
//! [[design]]
//! name = "none + CPAP 6, with volume"
//! conditions = ["high-none", "cpap6"]
//! observables = ["flow", "ppl", "volume"]
//! breaths = 5                                    # also: sample_interval, window, noise,
//!                                                # params, per_condition, prior
//! ```
//!
//! A `prior` (top level or per design) is a JSON file `{"params": [...], "matrix": [[...]]}`
//! holding the Fisher information of experiments already done, in ln μ, over parameters named as
//! the design's columns (`design --json` writes each design's as its `fisher`).

// Indices: per-design vectors are built together, one entry per column or condition.
#![allow(clippy::indexing_slicing)]

use super::LungModel;
use super::fitting::indices;
use super::params::ParamId;
use super::problem::{
    ConditionEntry, check_ids, check_unique, column_name, condition_params, initial_pel,
    parameter_lists, read_toml,
};
use super::scenario::Scenario;
use crate::fit::joint::{Condition, JointSpec, fit_joint};
use crate::fit::{self, FitError, FitSpec, JacobianKind, Noise, Observations};
use crate::ident::design::{Block, Criteria, Criterion, DesignError, evaluate, scaled_rows};
use crate::model::ParametricModel;
use crate::ode::Options;
use crate::sens::{SensError, ad};
use nalgebra::DMatrix;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A candidates file that cannot be used, or a design that cannot be evaluated.
///
/// ```
/// use neolung::models::lung::design::Candidates;
/// let e = Candidates::parse("c.toml", "noise = 0.02\n", std::path::Path::new(".")).unwrap_err();
/// assert!(e.to_string().contains("no [[design]]"));
/// ```
#[derive(Debug, thiserror::Error)]
pub enum CandidatesError {
    /// The file is malformed or inconsistent.
    #[error("{file}: {message}")]
    Invalid {
        /// The candidates file.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// A design's criteria could not be computed.
    #[error("design {design}: {source}")]
    Design {
        /// The design's name.
        design: String,
        /// Why.
        source: DesignError,
    },
    /// A sensitivity solve failed.
    #[error("design {design}, condition {condition}: {source}")]
    Sens {
        /// The design.
        design: String,
        /// The condition.
        condition: String,
        /// Why.
        source: Box<SensError>,
    },
    /// A study's fit could not be set up.
    #[error(transparent)]
    Fit(#[from] FitError),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CandidatesFile {
    #[serde(default)]
    noise: Option<f64>,
    #[serde(default)]
    params: Option<Vec<String>>,
    #[serde(default)]
    per_condition: Option<Vec<String>>,
    #[serde(default)]
    observables: Option<Vec<String>>,
    #[serde(default)]
    sample_interval: Option<f64>,
    #[serde(default, deserialize_with = "crate::pair::option")]
    window: Option<[f64; 2]>,
    #[serde(default)]
    breaths: Option<f64>,
    #[serde(default)]
    prior: Option<PathBuf>,
    #[serde(default, rename = "condition")]
    conditions: Vec<ConditionEntry>,
    #[serde(default, rename = "design")]
    designs: Vec<DesignEntry>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DesignEntry {
    name: String,
    conditions: Vec<String>,
    #[serde(default)]
    observables: Option<Vec<String>>,
    #[serde(default)]
    sample_interval: Option<f64>,
    #[serde(default, deserialize_with = "crate::pair::option")]
    window: Option<[f64; 2]>,
    #[serde(default)]
    breaths: Option<f64>,
    #[serde(default)]
    noise: Option<f64>,
    #[serde(default)]
    params: Option<Vec<String>>,
    #[serde(default)]
    per_condition: Option<Vec<String>>,
    #[serde(default)]
    prior: Option<PathBuf>,
}

/// An observable a design can record.
///
/// ```
/// use neolung::models::lung::design::Observable;
/// assert_eq!(Observable::from_name("volume").unwrap(), Observable::Volume);
/// assert!(Observable::from_name("Pao").is_err());
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Observable {
    /// Airflow V̇ (ml/s).
    Flow,
    /// Pleural pressure (cmH2O).
    Ppl,
    /// Lung volume relative to FRC (ml).
    Volume,
}

impl Observable {
    /// `flow`, `ppl` or `volume`.
    ///
    /// ```
    /// assert!(neolung::models::lung::design::Observable::from_name("flow").is_ok());
    /// ```
    pub fn from_name(name: &str) -> Result<Observable, String> {
        match name.trim() {
            "flow" => Ok(Observable::Flow),
            "ppl" => Ok(Observable::Ppl),
            "volume" => Ok(Observable::Volume),
            other => Err(format!(
                "unknown observable '{other}' (known: flow, ppl, volume)"
            )),
        }
    }

    /// The name.
    ///
    /// ```
    /// assert_eq!(neolung::models::lung::design::Observable::Ppl.name(), "ppl");
    /// ```
    pub fn name(self) -> &'static str {
        match self {
            Observable::Flow => "flow",
            Observable::Ppl => "ppl",
            Observable::Volume => "volume",
        }
    }

    /// Its index among the lung model's observables (with the relative volume observed).
    fn index(self) -> usize {
        match self {
            Observable::Flow => 0,
            Observable::Ppl => 1,
            Observable::Volume => 2,
        }
    }
}

/// One condition a design records.
///
/// ```
/// use neolung::models::lung::design::Candidates;
/// let text = "[[design]]\nname = \"pair\"\nconditions = [\"high-none\", \"high-cpap\"]\nbreaths = 5\n";
/// let d = &Candidates::parse("c.toml", text, std::path::Path::new(".")).unwrap().designs[0];
/// assert_eq!((d.conditions[1].id.as_str(), d.conditions[1].scenario.name()), ("high-cpap", "high-cpap"));
/// ```
#[derive(Clone, Debug)]
pub struct DesignCondition {
    /// Its id (the scenario's name for a bare scenario).
    pub id: String,
    /// Its scenario.
    pub scenario: Scenario,
    /// Its model (with the relative volume observed).
    pub model: LungModel,
}

/// How a design samples each condition.
///
/// ```
/// use neolung::models::lung::design::Candidates;
/// let text = "[[design]]\nname = \"pair\"\nconditions = [\"high-none\", \"high-cpap\"]\nbreaths = 5\n";
/// let d = &Candidates::parse("c.toml", text, std::path::Path::new(".")).unwrap().designs[0];
/// assert_eq!((d.sampling.breaths, d.sampling.end), (Some(5.0), None));
/// ```
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Sampling {
    /// The sampling interval (s).
    pub sample_interval: f64,
    /// Start of the recorded window (s).
    pub start: f64,
    /// Its end (s), or `None` where given in breaths.
    pub end: Option<f64>,
    /// Its length in breaths of each condition, where given so.
    pub breaths: Option<f64>,
}

impl Sampling {
    /// The sample times of a condition breathing with `period`: start, start + dt, … before the
    /// end.
    ///
    /// ```
    /// use neolung::models::lung::design::Sampling;
    /// let s = Sampling { sample_interval: 0.01, start: 2.0, end: Some(4.0), breaths: None };
    /// let t = s.times(1.0);
    /// assert_eq!((t.len(), t[0], t[199]), (200, 2.0, 3.99));
    /// let b = Sampling { breaths: Some(5.0), end: None, ..s };
    /// assert_eq!(b.times(0.5).len(), 250);
    /// ```
    pub fn times(&self, period: f64) -> Vec<f64> {
        let end = match (self.end, self.breaths) {
            (_, Some(n)) => self.start + n * period,
            (Some(e), None) => e,
            (None, None) => self.start,
        };
        let dt = self.sample_interval;
        let n = ((end - self.start) / dt - 1e-9).ceil().max(0.0) as usize;
        // Each time from its index: no drift of repeated additions.
        (0..n)
            .map(|i| ((self.start + i as f64 * dt) * 1e9).round() / 1e9)
            .collect()
    }
}

/// One candidate experiment, resolved.
///
/// ```
/// use neolung::models::lung::design::Candidates;
/// let text = "[[design]]\nname = \"pair\"\nconditions = [\"high-none\", \"high-cpap\"]\nbreaths = 5\n";
/// let d = &Candidates::parse("c.toml", text, std::path::Path::new(".")).unwrap().designs[0];
/// assert_eq!((d.name.as_str(), d.noise, d.observables.len()), ("pair", 0.02, 2));
/// ```
#[derive(Clone, Debug)]
pub struct Design {
    /// Its name.
    pub name: String,
    /// Its conditions.
    pub conditions: Vec<DesignCondition>,
    /// Its observables.
    pub observables: Vec<Observable>,
    /// Its sampling.
    pub sampling: Sampling,
    /// The measurement noise (fraction of each output's max |y|).
    pub noise: f64,
    /// Shared parameters.
    pub shared: Vec<ParamId>,
    /// Per-condition parameters.
    pub per_condition: Vec<ParamId>,
    /// Fisher information of experiments already done: column names and matrix.
    pub prior: Option<(Vec<String>, DMatrix<f64>)>,
}

impl Design {
    /// The design's columns: shared, then each condition's own (`NAME@ID`).
    ///
    /// ```
    /// use neolung::models::lung::design::Candidates;
    /// let text = "[[design]]\nname = \"pair\"\nconditions = [\"high-none\", \"high-cpap\"]\n";
    /// let c = Candidates::parse("c.toml", text, std::path::Path::new(".")).unwrap();
    /// assert_eq!(c.designs[0].columns()[5..], ["Amus@high-none", "Amus@high-cpap"]);
    /// ```
    pub fn columns(&self) -> Vec<String> {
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

    /// [`Design::columns`] and after them the prior's parameters that the design does not have
    /// (the per-condition parameters of experiments already done): the columns of F.
    ///
    /// ```
    /// use neolung::models::lung::design::Candidates;
    /// let text = "[[design]]\nname = \"a\"\nconditions = [\"high-none\"]\n";
    /// let c = Candidates::parse("c.toml", text, std::path::Path::new(".")).unwrap();
    /// assert_eq!(c.designs[0].all_columns(), c.designs[0].columns()); // no prior
    /// ```
    pub fn all_columns(&self) -> Vec<String> {
        let mut names = self.columns();
        if let Some((prior, _)) = &self.prior {
            for n in prior {
                if !names.contains(n) {
                    names.push(n.clone());
                }
            }
        }
        names
    }

    /// Each condition's (position in its model, design column) of the fitted parameters.
    fn maps(&self) -> Vec<Vec<(usize, usize)>> {
        let shared = self.shared.len();
        let own = self.per_condition.len();
        (0..self.conditions.len())
            .map(|c| {
                let positions = indices(&self.mechanics());
                (positions.into_iter().enumerate())
                    .map(|(k, p)| match k < shared {
                        true => (p, k),
                        false => (p, shared + c * own + (k - shared)),
                    })
                    .collect()
            })
            .collect()
    }

    fn mechanics(&self) -> Vec<ParamId> {
        self.shared
            .iter()
            .chain(&self.per_condition)
            .copied()
            .collect()
    }

    /// The sample times of a condition.
    fn times(&self, c: &DesignCondition) -> Vec<f64> {
        self.sampling.times(c.model.breath_period())
    }

    /// The prior in the design's columns (zeros for columns the prior does not know).
    fn prior_matrix(&self) -> Result<Option<DMatrix<f64>>, DesignError> {
        let Some((names, m)) = &self.prior else {
            return Ok(None);
        };
        let columns = self.all_columns();
        let at: Vec<usize> = (names.iter())
            .filter_map(|n| columns.iter().position(|c| c == n))
            .collect();
        if m.shape() != (names.len(), names.len()) {
            return Err(DesignError::Invalid(format!(
                "the prior names {} parameters but its matrix is {}×{}",
                names.len(),
                m.nrows(),
                m.ncols()
            )));
        }
        let mut full = DMatrix::zeros(columns.len(), columns.len());
        for (i, &a) in at.iter().enumerate() {
            for (j, &b) in at.iter().enumerate() {
                full[(a, b)] = m[(i, j)];
            }
        }
        Ok(Some(full))
    }
}

/// Candidate experiments.
///
/// ```
/// use neolung::models::lung::design::Candidates;
/// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/design/candidates.toml");
/// let c = Candidates::read(std::path::Path::new(path)).unwrap();
/// assert_eq!(c.designs.len(), 5);
/// ```
#[derive(Clone, Debug)]
pub struct Candidates {
    /// The file (for messages).
    pub file: String,
    /// The designs, in the file's order.
    pub designs: Vec<Design>,
}

/// The prior file's content.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PriorFile {
    params: Vec<String>,
    matrix: Vec<Vec<f64>>,
}

fn read_prior(dir: &Path, path: &Path) -> Result<(Vec<String>, DMatrix<f64>), String> {
    let full = dir.join(path);
    let text = std::fs::read_to_string(&full)
        .map_err(|e| format!("cannot read the prior {}: {e}", full.display()))?;
    let p: PriorFile = serde_json::from_str(&text)
        .map_err(|e| format!("the prior {} is not valid: {e}", full.display()))?;
    let n = p.params.len();
    if p.matrix.len() != n || p.matrix.iter().any(|r| r.len() != n) {
        return Err(format!(
            "the prior {} names {n} parameters but its matrix is not {n}×{n}",
            full.display()
        ));
    }
    let m = DMatrix::from_fn(n, n, |i, j| p.matrix[i][j]);
    crate::ident::design::check_prior(&m)
        .map_err(|e| format!("the prior {}: {e}", full.display()))?;
    Ok((p.params, m))
}

impl Candidates {
    /// Reads a candidates file; prior paths are relative to its folder.
    ///
    /// ```
    /// use neolung::models::lung::design::Candidates;
    /// assert!(Candidates::read(std::path::Path::new("no/such.toml")).is_err());
    /// ```
    pub fn read(path: &Path) -> Result<Candidates, CandidatesError> {
        let (file, text, dir) = read_toml(path, "candidates")
            .map_err(|(file, message)| CandidatesError::Invalid { file, message })?;
        Candidates::parse(&file, &text, dir)
    }

    /// Parses a candidates file's text.
    ///
    /// ```
    /// use neolung::models::lung::design::Candidates;
    /// let text = "[[design]]\nname = \"a\"\nconditions = [\"high-none\"]\nobservables = [\"Pao\"]\n";
    /// let e = Candidates::parse("c.toml", text, std::path::Path::new(".")).unwrap_err();
    /// assert!(e.to_string().contains("unknown observable 'Pao'"));
    /// ```
    pub fn parse(file: &str, text: &str, dir: &Path) -> Result<Candidates, CandidatesError> {
        let invalid = |message: String| CandidatesError::Invalid {
            file: file.to_string(),
            message,
        };
        let raw: CandidatesFile = toml::from_str(text).map_err(|e| invalid(e.to_string()))?;
        if raw.designs.is_empty() {
            return Err(invalid("no [[design]] entries: nothing to evaluate".into()));
        }
        check_ids(raw.conditions.iter().map(|c| c.id.as_str())).map_err(&invalid)?;
        let mut designs = Vec::with_capacity(raw.designs.len());
        for (i, d) in raw.designs.iter().enumerate() {
            if raw.designs.iter().take(i).any(|e| e.name == d.name) {
                return Err(invalid(format!("design name '{}' is used twice", d.name)));
            }
            let design = resolve_design(&raw, d, dir)
                .map_err(|m| invalid(format!("design {}: {m}", d.name)))?;
            designs.push(design);
        }
        Ok(Candidates {
            file: file.to_string(),
            designs,
        })
    }
}

const DEFAULT_OBSERVABLES: [&str; 2] = ["flow", "ppl"];

fn resolve_design(raw: &CandidatesFile, d: &DesignEntry, dir: &Path) -> Result<Design, String> {
    let default_shared: Vec<String> = (super::recording::SHARED.iter())
        .map(|p| p.name().to_string())
        .collect();
    let shared = d
        .params
        .as_ref()
        .or(raw.params.as_ref())
        .unwrap_or(&default_shared);
    let default_own = vec!["Amus".to_string()];
    let own = (d.per_condition.as_ref())
        .or(raw.per_condition.as_ref())
        .unwrap_or(&default_own);
    let (shared, per_condition) = parameter_lists(shared, own)?;
    let names: Vec<String> = (d.observables.as_ref().or(raw.observables.as_ref()))
        .cloned()
        .unwrap_or_else(|| DEFAULT_OBSERVABLES.map(String::from).to_vec());
    let mut observables = Vec::new();
    for n in &names {
        let o = Observable::from_name(n)?;
        if observables.contains(&o) {
            return Err(format!("observable {n} is listed twice"));
        }
        observables.push(o);
    }
    if observables.is_empty() {
        return Err("no observables".into());
    }
    let noise = d.noise.or(raw.noise).unwrap_or(0.02);
    if !(noise.is_finite() && noise > 0.0 && noise < 1.0) {
        return Err(format!("noise {noise} must lie in (0, 1)"));
    }
    let sampling = sampling(raw, d)?;
    if d.conditions.is_empty() {
        return Err("names no conditions".into());
    }
    let conditions = (d.conditions.iter())
        .map(|name| design_condition(raw, name))
        .collect::<Result<Vec<_>, _>>()?;
    // Scenario names (`high-none`) are condition names here too: unique, not PEtab ids.
    check_unique(conditions.iter().map(|c| c.id.as_str()))?;
    check_shared_values(&conditions, &shared)?;
    let prior = match d.prior.as_ref().or(raw.prior.as_ref()) {
        Some(p) => Some(read_prior(dir, p)?),
        None => None,
    };
    if let Some((names, _)) = &prior {
        check_prior_names(names)?;
    }
    Ok(Design {
        name: d.name.clone(),
        conditions,
        observables,
        sampling,
        noise,
        shared,
        per_condition,
        prior,
    })
}

/// A prior's parameters are fittable parameters, shared (`NAME`) or of a condition (`NAME@ID`).
fn check_prior_names(names: &[String]) -> Result<(), String> {
    for (i, n) in names.iter().enumerate() {
        let base = n.split_once('@').map_or(n.as_str(), |(b, _)| b);
        ParamId::fittable(base).map_err(|e| format!("the prior's parameter {n}: {e}"))?;
        if names.iter().take(i).any(|m| m == n) {
            return Err(format!("the prior names {n} twice"));
        }
    }
    Ok(())
}

/// A shared parameter must have one value: the same in every condition's table.
fn check_shared_values(conditions: &[DesignCondition], shared: &[ParamId]) -> Result<(), String> {
    for &id in shared {
        let values: Vec<(&str, f64)> = (conditions.iter())
            .map(|c| (c.id.as_str(), c.model.params().get(id)))
            .collect();
        if let Some(((a, x), (b, y))) = values
            .first()
            .and_then(|f| values.iter().find(|v| v.1 != f.1).map(|v| (*f, *v)))
        {
            return Err(format!(
                "shared parameter {id} is {x} in {a} but {y} in {b}: make it per_condition, or \
                 set it equal"
            ));
        }
    }
    Ok(())
}

fn sampling(raw: &CandidatesFile, d: &DesignEntry) -> Result<Sampling, String> {
    let dt = d.sample_interval.or(raw.sample_interval).unwrap_or(0.01);
    if !(dt.is_finite() && dt > 0.0 && dt <= 1.0) {
        return Err(format!("sample_interval {dt} must lie in (0, 1] s"));
    }
    let [start, end] = d
        .window
        .or(raw.window)
        .unwrap_or([super::ANALYSIS_WINDOW.0, super::ANALYSIS_WINDOW.1]);
    if !(start.is_finite() && end.is_finite() && 0.0 <= start && start < end) {
        return Err(format!(
            "window [{start}, {end}] must be two increasing times ≥ 0"
        ));
    }
    let breaths = d.breaths.or(raw.breaths);
    if let Some(n) = breaths
        && !(n.is_finite() && n > 0.0 && n <= 1000.0)
    {
        return Err(format!("breaths {n} must lie in (0, 1000]"));
    }
    Ok(Sampling {
        sample_interval: dt,
        start,
        end: breaths.is_none().then_some(end),
        breaths,
    })
}

fn design_condition(raw: &CandidatesFile, name: &str) -> Result<DesignCondition, String> {
    let (id, scenario, params, initial) = match raw.conditions.iter().find(|c| c.id == name) {
        Some(c) => {
            let s = Scenario::from_name(&c.scenario).map_err(|e| e.to_string())?;
            let p = condition_params(s, &c.set).map_err(|e| format!("condition {name}: {e}"))?;
            let i = initial_pel(c.initial_pel.as_ref())
                .map_err(|e| format!("condition {name}: {e}"))?;
            (c.id.clone(), s, p, i)
        }
        None => {
            let s = Scenario::from_name(name).map_err(|e| {
                format!("'{name}' is neither a [[condition]] id nor a scenario ({e})")
            })?;
            (
                name.to_string(),
                s,
                s.params(),
                super::simulation::InitialPel::Published,
            )
        }
    };
    let model = LungModel::resolve(scenario, &params, initial)
        .map_err(|e| format!("condition {id}: {e}"))?
        .with_relative_volume();
    Ok(DesignCondition {
        id,
        scenario,
        model,
    })
}

/// One design's prediction.
///
/// ```
/// use neolung::models::lung::design::Candidates;
/// let text = "[[design]]\nname = \"pair\"\nconditions = [\"high-none\", \"high-cpap\"]\nbreaths = 5\n";
/// let d = &Candidates::parse("c.toml", text, std::path::Path::new(".")).unwrap().designs[0];
/// let r = neolung::models::lung::design::predict(d).unwrap();
/// assert_eq!((r.samples, r.params.len()), (500 + 500, 7)); // 5 breaths of 1 s at 100 Hz each
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct DesignResult {
    /// Its name.
    pub name: String,
    /// Its conditions' ids.
    pub conditions: Vec<String>,
    /// Its observables.
    pub observables: Vec<Observable>,
    /// Its sampling.
    pub sampling: Sampling,
    /// Its noise level.
    pub noise: f64,
    /// Samples over all conditions.
    pub samples: usize,
    /// The columns.
    pub params: Vec<String>,
    /// The criteria.
    #[serde(flatten)]
    pub criteria: Criteria,
}

/// Every design's prediction and their ranking.
///
/// ```
/// use neolung::models::lung::design::Candidates;
/// let text = "[[design]]\nname = \"pair\"\nconditions = [\"high-none\", \"high-cpap\"]\nbreaths = 5\n";
/// let d = &Candidates::parse("c.toml", text, std::path::Path::new(".")).unwrap().designs[0];
/// let r = neolung::models::lung::design::predict_all(&Candidates::parse("c.toml", text, std::path::Path::new(".")).unwrap(), neolung::ident::design::Criterion::E).unwrap();
/// assert_eq!((r.ranking.clone(), r.designs.len()), (vec![0], 1));
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct DesignReport {
    /// The designs, in the file's order.
    pub designs: Vec<DesignResult>,
    /// The ranking criterion.
    pub criterion: Criterion,
    /// The designs' indices, best first.
    pub ranking: Vec<usize>,
}

/// The integrator settings of a design's sensitivities: error-controlled (the prediction is
/// only as good as its sensitivities).
fn design_solver() -> Options {
    Options::default()
}

/// A design's Fisher blocks, one per condition.
fn blocks(design: &Design) -> Result<Vec<Block>, CandidatesError> {
    let wrt = indices(&design.mechanics());
    let observables: Vec<usize> = design.observables.iter().map(|o| o.index()).collect();
    let maps = design.maps();
    (design.conditions.iter().zip(maps))
        .map(|(c, map)| {
            let times = design.times(c);
            let sens_err = |source: SensError| CandidatesError::Sens {
                design: design.name.clone(),
                condition: c.id.clone(),
                source: Box::new(source),
            };
            let p = c.model.parameter_values();
            let s = ad::sensitivities_at(&c.model, &p, &wrt, &times, &design_solver())
                .map_err(sens_err)?;
            let rows = scaled_rows(&s, &observables, design.noise).map_err(|source| {
                CandidatesError::Design {
                    design: design.name.clone(),
                    source,
                }
            })?;
            Ok(Block {
                rows,
                columns: map.iter().map(|&(_, col)| col).collect(),
            })
        })
        .collect()
}

/// Predicts one design.
///
/// ```
/// use neolung::models::lung::design::{Candidates, predict};
/// let text = "[[design]]\nname = \"pair\"\nconditions = [\"high-none\", \"high-cpap\"]\n";
/// let c = Candidates::parse("c.toml", text, std::path::Path::new(".")).unwrap();
/// let r = predict(&c.designs[0]).unwrap();
/// assert!(r.criteria.identifiable && r.criteria.relative_se.len() == 7);
/// ```
pub fn predict(design: &Design) -> Result<DesignResult, CandidatesError> {
    let named = |source: DesignError| CandidatesError::Design {
        design: design.name.clone(),
        source,
    };
    let blocks = blocks(design)?;
    let columns = design.all_columns();
    let prior = design.prior_matrix().map_err(named)?;
    let criteria = evaluate(&blocks, &columns, prior.as_ref()).map_err(named)?;
    Ok(DesignResult {
        name: design.name.clone(),
        conditions: design.conditions.iter().map(|c| c.id.clone()).collect(),
        observables: design.observables.clone(),
        sampling: design.sampling.clone(),
        noise: design.noise,
        samples: blocks
            .iter()
            .map(|b| b.rows.nrows() / design.observables.len().max(1))
            .sum(),
        params: columns,
        criteria,
    })
}

/// Predicts every design (in parallel; the result does not depend on the thread count) and ranks
/// them by `criterion`.
///
/// ```
/// use neolung::ident::design::Criterion;
/// use neolung::models::lung::design::{Candidates, predict_all};
/// let text = "[[design]]\nname = \"alone\"\nconditions = [\"high-none\"]\n\n[[design]]\nname = \"pair\"\nconditions = [\"high-none\", \"high-cpap\"]\n";
/// let c = Candidates::parse("c.toml", text, std::path::Path::new(".")).unwrap();
/// let r = predict_all(&c, Criterion::A).unwrap();
/// assert_eq!(r.designs[r.ranking[0]].name, "pair"); // two conditions pin γ and k down
/// ```
pub fn predict_all(
    candidates: &Candidates,
    criterion: Criterion,
) -> Result<DesignReport, CandidatesError> {
    let designs = (candidates.designs.par_iter())
        .with_max_len(1)
        .map(predict)
        .collect::<Result<Vec<_>, _>>()?;
    let criteria: Vec<Criteria> = designs.iter().map(|d| d.criteria.clone()).collect();
    Ok(DesignReport {
        ranking: criterion.rank(&criteria),
        designs,
        criterion,
    })
}

/// A design's prediction against joint fits of pseudo-data made as the design records it.
///
/// ```
/// use neolung::models::lung::design::Candidates;
/// let text = "[[design]]\nname = \"pair\"\nconditions = [\"high-none\", \"high-cpap\"]\nbreaths = 5\n";
/// let d = &Candidates::parse("c.toml", text, std::path::Path::new(".")).unwrap().designs[0];
/// let check = neolung::models::lung::design::study(d, 4, 1).unwrap();
/// assert_eq!((check.realizations, check.params.len()), (4, 7));
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct StudyCheck {
    /// The columns.
    pub params: Vec<String>,
    /// The predicted relative SEs.
    pub predicted: Vec<Option<f64>>,
    /// The SD of the estimates over their true values, over the converged fits.
    pub empirical: Vec<f64>,
    /// The fits that converged.
    pub converged: usize,
    /// The realizations.
    pub realizations: usize,
}

/// Fits `realizations` pseudo-data sets of `design` jointly (noise as the design assumes: SD =
/// noise × max |y| of each clean output over its samples), from starts drawn in ±10 % of the
/// truth, and compares the estimates' SD with the prediction. Realization `r`, condition `c`
/// draws from stream `r·(conditions + 1) + c` of `seed`.
///
/// ```
/// use neolung::models::lung::design::{Candidates, study};
/// let text = "[[design]]\nname = \"pair\"\nconditions = [\"high-none\", \"high-cpap\"]\n";
/// let c = Candidates::parse("c.toml", text, std::path::Path::new(".")).unwrap();
/// let check = study(&c.designs[0], 20, 2019).unwrap();
/// assert!(check.converged >= 18);
/// ```
pub fn study(
    design: &Design,
    realizations: usize,
    seed: u64,
) -> Result<StudyCheck, CandidatesError> {
    let predicted = predict(design)?.criteria.relative_se;
    let columns = design.columns();
    let maps = design.maps();
    let opts = design_solver();
    let models: Vec<LungModel> = design.conditions.iter().map(|c| c.model.clone()).collect();
    let clean = (models.iter().zip(&design.conditions))
        .map(|(m, c)| {
            let t = design.times(c);
            let (a, b) = (
                t.first().copied().unwrap_or(0.0),
                t.last().copied().unwrap_or(0.0) + 1.0,
            );
            fit::clean_data(m, &t, (a, b), &opts).map(|o| pick(&o, &design.observables))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let models: Vec<LungModel> = models
        .into_iter()
        .map(|m| observing(m, &design.observables))
        .collect();
    let truth: Vec<f64> = {
        let mut t = vec![f64::NAN; columns.len()];
        for (m, map) in models.iter().zip(&maps) {
            let values = m.parameter_values();
            for &(p, col) in map {
                t[col] = values[p];
            }
        }
        t
    };
    let Some(first) = models.first() else {
        return Err(CandidatesError::Design {
            design: design.name.clone(),
            source: DesignError::Invalid("no conditions".into()),
        });
    };
    let base = FitSpec::new(first, &[0], JacobianKind::Ad);
    let fits: Vec<Option<Vec<f64>>> = (0..realizations)
        .into_par_iter()
        .with_max_len(1)
        .map(|r| {
            let stride = (design.conditions.len() + 1) as u64;
            let data: Vec<Observations> = (clean.iter().enumerate())
                .map(|(c, o)| {
                    let mut g = fit::rng(seed, r as u64 * stride + c as u64);
                    fit::add_noise(o, design.noise, Noise::Additive, &mut g)
                })
                .collect::<Result<_, _>>()
                .ok()?;
            let mut g = fit::rng(seed, r as u64 * stride + stride - 1);
            let start: Vec<f64> = (truth.iter())
                .map(|v| v * rand::RngExt::random_range(&mut g, 0.9..1.1))
                .collect();
            let mut spec = JointSpec::new(columns.clone(), start, &base);
            spec.truth = truth.clone();
            let conditions: Vec<Condition<'_, LungModel>> = (models.iter().zip(&data).zip(&maps))
                .zip(&design.conditions)
                .map(|(((m, d), map), c)| Condition::new(&c.id, m, d, map.clone()))
                .collect();
            let f = fit_joint(&conditions, &spec).ok()?;
            f.result.converged.then(|| {
                (f.result.params.iter().zip(&truth))
                    .map(|(p, t)| p.estimate / t)
                    .collect()
            })
        })
        .collect();
    let ok: Vec<&Vec<f64>> = fits.iter().flatten().collect();
    let empirical = (0..columns.len())
        .map(|k| {
            let n = ok.len() as f64;
            let mean = ok.iter().map(|e| e[k]).sum::<f64>() / n;
            (ok.iter().map(|e| (e[k] - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
        })
        .collect();
    Ok(StudyCheck {
        params: columns,
        predicted,
        empirical,
        converged: ok.len(),
        realizations,
    })
}

/// The model observing exactly flow, P_pl and (where recorded) the volume.
fn observing(m: LungModel, observables: &[Observable]) -> LungModel {
    let plain = LungModel::new(m.params(), m.pel0());
    match observables.contains(&Observable::Volume) {
        true => plain.with_relative_volume(),
        false => plain,
    }
}

/// The design's observables of a full observation (flow, P_pl, volume), in the model's order.
fn pick(o: &Observations, observables: &[Observable]) -> Observations {
    let keep = [Observable::Flow, Observable::Ppl, Observable::Volume];
    Observations {
        t: o.t.clone(),
        y: (keep.iter())
            .filter(|k| observables.contains(k))
            .filter_map(|k| o.y.get(k.index()).cloned())
            .collect(),
    }
}

/// The criteria of several designs as rows of a table, with every design's columns.
///
/// ```
/// use neolung::ident::design::Criterion;
/// use neolung::models::lung::design::{Candidates, predict_all, table};
/// let text = "[[design]]\nname = \"alone\"\nconditions = [\"high-none\"]\n";
/// let c = Candidates::parse("c.toml", text, std::path::Path::new(".")).unwrap();
/// let t = table(&predict_all(&c, Criterion::D).unwrap());
/// assert!(t.contains("alone") && t.contains("gamma"));
/// ```
pub fn table(report: &DesignReport) -> String {
    use std::fmt::Write as _;
    let mut names: Vec<String> = Vec::new();
    for d in &report.designs {
        for p in &d.params {
            if !names.contains(p) {
                names.push(p.clone());
            }
        }
    }
    let mut s = format!(
        "relative standard errors (%, √diag F⁻¹) and criteria, ranked by {}:\n",
        report.criterion.name()
    );
    let _ = write!(s, "  {:>4} {:<28}", "rank", "design");
    for n in &names {
        let _ = write!(s, " {n:>12}");
    }
    let _ = writeln!(
        s,
        " {:>10} {:>10} {:>28}",
        "ln det F", "κ(F)", "max |correlation|"
    );
    for (rank, &i) in report.ranking.iter().enumerate() {
        let d = &report.designs[i];
        let _ = write!(s, "  {:>4} {:<28}", rank + 1, d.name);
        for n in &names {
            let cell = match d.params.iter().position(|p| p == n) {
                None => "-".to_string(),
                Some(k) => {
                    d.criteria.relative_se[k].map_or("∞".into(), |v| format!("{:.3}", 100.0 * v))
                }
            };
            let _ = write!(s, " {cell:>12}");
        }
        let c = &d.criteria;
        let opt = |v: Option<f64>, f: &dyn Fn(f64) -> String| v.map_or("singular".into(), f);
        let corr = c.max_correlation.as_ref().map_or("-".into(), |m| {
            format!("{} {}: {:.4}", m.pair[0], m.pair[1], m.value)
        });
        let _ = writeln!(
            s,
            " {:>10} {:>10} {:>28}",
            opt(c.log_det, &|v| format!("{v:.3}")),
            opt(c.condition_number, &|v| format!("{v:.3e}")),
            corr
        );
        if let Some(null) = &c.null_direction {
            let parts: Vec<String> = (d.params.iter().zip(null))
                .filter(|(_, v)| v.abs() > 1e-3)
                .map(|(n, v)| format!("{v:+.3}·ln {n}"))
                .collect();
            let _ = writeln!(
                s,
                "       not identifiable: no information along {}",
                parts.join(" ")
            );
        }
    }
    s
}
