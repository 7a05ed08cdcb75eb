//! Which data to collect, for every model: candidate experiments, each a set of conditions and
//! observables with its sampling, length and noise, ranked by the exact Fisher information of
//! their shared and per-condition parameters before any infant is recorded
//! ([`crate::ident::design`]); and the check of a prediction against a study of joint fits.
//!
//! ```toml
//! model = "lung"                                 # lung (the default), foster or taa
//! noise = 0.02                                   # SD = noise × max |y| of each output
//! params = ["gamma", "k", "Rum", "Rumult", "dw"] # shared (the lung's default; foster and
//! per_condition = ["Amus"]                       # taa name theirs); one per condition
//! observables = ["flow", "ppl"]                  # the model's recordable signals: flow, ppl,
//!                                                # volume (V_A − FRC); taa also vrc, vab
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

use super::catalogue::{Catalogued, InitialPelValue};
use super::conditions::{
    Named, check_ids, check_unique, chosen_model, column_name, condition_values, parameter_lists,
    read_toml,
};
use super::foster::Foster;
use super::lung::LungModel;
use super::taa::Taa;
use crate::fit::joint::{Condition, JointSpec, fit_joint};
use crate::fit::{self, FitError, FitSpec, JacobianKind, Noise, Observations};
use crate::ident::design::{Block, Criteria, Criterion, DesignError, evaluate, scaled_rows};
use crate::model::{Dispatch, Observing, ParametricModel, StateCount};
use crate::ode::Options;
use crate::sens::{SensError, ad};
use nalgebra::DMatrix;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A candidates file that cannot be used, or a design that cannot be evaluated.
///
/// ```
/// use neolung::models::design::AnyCandidates;
/// let e = AnyCandidates::parse("c.toml", "noise = 0.02\n", std::path::Path::new(".")).unwrap_err();
/// assert!(e.to_string().contains("no [[design]]"));
/// ```
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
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
    /// A condition's model could not be built.
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
}

/// A candidates file as written.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CandidatesFile {
    #[serde(default)]
    model: Option<String>,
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

/// A `[[condition]]` of a candidates file: a scenario with overrides and its start.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ConditionEntry {
    id: String,
    scenario: String,
    #[serde(default)]
    set: BTreeMap<String, f64>,
    #[serde(default)]
    initial_pel: Option<InitialPelValue>,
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

/// One condition a design records.
///
/// ```
/// use neolung::models::design;
/// use neolung::models::lung::LungModel;
/// let text = "[[design]]\nname = \"pair\"\nconditions = [\"high-none\", \"high-cpap\"]\nbreaths = 5\n";
/// let d = &design::parse::<LungModel, 4>("c.toml", text, std::path::Path::new(".")).unwrap().designs[0];
/// assert_eq!((d.conditions[1].id.as_str(), d.conditions[1].scenario.as_str()), ("high-cpap", "high-cpap"));
/// ```
#[derive(Clone, Debug)]
pub struct DesignCondition<M> {
    /// Its id (the scenario's name for a bare scenario).
    pub id: String,
    /// Its scenario.
    pub scenario: String,
    /// Its model, observing every recordable signal ([`Catalogued::recording`]).
    pub model: M,
}

/// How a design samples each condition.
///
/// ```
/// use neolung::models::design;
/// use neolung::models::lung::LungModel;
/// let text = "[[design]]\nname = \"pair\"\nconditions = [\"high-none\", \"high-cpap\"]\nbreaths = 5\n";
/// let d = &design::parse::<LungModel, 4>("c.toml", text, std::path::Path::new(".")).unwrap().designs[0];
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
    /// use neolung::models::design::Sampling;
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
/// use neolung::models::design;
/// use neolung::models::lung::LungModel;
/// let text = "[[design]]\nname = \"pair\"\nconditions = [\"high-none\", \"high-cpap\"]\nbreaths = 5\n";
/// let d = &design::parse::<LungModel, 4>("c.toml", text, std::path::Path::new(".")).unwrap().designs[0];
/// assert_eq!((d.name.as_str(), d.noise, d.observables.len()), ("pair", 0.02, 2));
/// ```
#[derive(Clone, Debug)]
pub struct Design<M> {
    /// Its name.
    pub name: String,
    /// Its conditions.
    pub conditions: Vec<DesignCondition<M>>,
    /// Its observables, by name.
    pub observables: Vec<String>,
    /// Their positions among the model's recordable signals, increasing.
    pub observed: Vec<usize>,
    /// Its sampling.
    pub sampling: Sampling,
    /// The measurement noise (fraction of each output's max |y|).
    pub noise: f64,
    /// Shared parameters: (position in the model's table, name).
    pub shared: Vec<(usize, String)>,
    /// Per-condition parameters: (position, name).
    pub per_condition: Vec<(usize, String)>,
    /// Fisher information of experiments already done: column names and matrix.
    pub prior: Option<(Vec<String>, DMatrix<f64>)>,
}

impl<M> Design<M> {
    /// The design's columns: shared, then each condition's own (`NAME@ID`).
    ///
    /// ```
    /// use neolung::models::design;
    /// use neolung::models::lung::LungModel;
    /// let text = "[[design]]\nname = \"pair\"\nconditions = [\"high-none\", \"high-cpap\"]\n";
    /// let c = design::parse::<LungModel, 4>("c.toml", text, std::path::Path::new(".")).unwrap();
    /// assert_eq!(c.designs[0].columns()[5..], ["Amus@high-none", "Amus@high-cpap"]);
    /// ```
    pub fn columns(&self) -> Vec<String> {
        let mut names: Vec<String> = self.shared.iter().map(|p| p.1.clone()).collect();
        for c in &self.conditions {
            names.extend(self.per_condition.iter().map(|p| column_name(&p.1, &c.id)));
        }
        names
    }

    /// [`Design::columns`] and after them the prior's parameters that the design does not have
    /// (the per-condition parameters of experiments already done): the columns of F.
    ///
    /// ```
    /// use neolung::models::design;
    /// use neolung::models::lung::LungModel;
    /// let text = "[[design]]\nname = \"a\"\nconditions = [\"high-none\"]\n";
    /// let c = design::parse::<LungModel, 4>("c.toml", text, std::path::Path::new(".")).unwrap();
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
                let positions = self.mechanics();
                (positions.into_iter().enumerate())
                    .map(|(k, p)| match k < shared {
                        true => (p, k),
                        false => (p, shared + c * own + (k - shared)),
                    })
                    .collect()
            })
            .collect()
    }

    /// The positions of the shared, then the per-condition parameters.
    fn mechanics(&self) -> Vec<usize> {
        (self.shared.iter().chain(&self.per_condition))
            .map(|p| p.0)
            .collect()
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

/// The sample times of a condition.
fn times<M: Catalogued<N>, const N: usize>(d: &Design<M>, c: &DesignCondition<M>) -> Vec<f64> {
    d.sampling.times(c.model.period())
}

/// Candidate experiments on one model.
///
/// ```
/// use neolung::models::design;
/// use neolung::models::lung::LungModel;
/// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/design/candidates.toml");
/// let c = design::read::<LungModel, 4>(std::path::Path::new(path)).unwrap();
/// assert_eq!(c.designs.len(), 5);
/// ```
#[derive(Clone, Debug)]
pub struct Candidates<M> {
    /// The file (for messages).
    pub file: String,
    /// The designs, in the file's order.
    pub designs: Vec<Design<M>>,
}

/// A candidates file of any model, the model named by its `model` key (default `lung`).
///
/// ```
/// use neolung::models::design::AnyCandidates;
/// let text = "model = \"foster\"\nparams = [\"k\", \"dw\"]\nper_condition = []\n\n[[design]]\nname = \"cpap6\"\nconditions = [\"treated-cpap6\"]\n";
/// let c = AnyCandidates::parse("c.toml", text, std::path::Path::new(".")).unwrap();
/// assert_eq!(c.model(), "foster");
/// let r = c.predict_all(neolung::ident::design::Criterion::D).unwrap();
/// assert_eq!(r.designs[0].params, ["k", "dw"]);
/// ```
#[derive(Clone, Debug)]
pub enum AnyCandidates {
    /// The seed lung's.
    Lung(Candidates<LungModel>),
    /// foster's.
    Foster(Candidates<Foster>),
    /// taa's.
    Taa(Candidates<Taa>),
}

impl AnyCandidates {
    /// Reads a candidates file; prior paths are relative to its folder.
    ///
    /// ```
    /// use neolung::models::design::AnyCandidates;
    /// assert!(AnyCandidates::read(std::path::Path::new("no/such.toml")).is_err());
    /// ```
    pub fn read(path: &Path) -> Result<AnyCandidates, CandidatesError> {
        AnyCandidates::read_for(path, None)
    }

    /// Reads a candidates file for `model` (`None`: the file's `model`, default `lung`); a file
    /// naming another model is refused.
    ///
    /// ```
    /// use neolung::models::design::AnyCandidates;
    /// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/design/foster-cpap.toml");
    /// let path = std::path::Path::new(path);
    /// assert_eq!(AnyCandidates::read_for(path, None).unwrap().model(), "foster");
    /// let e = AnyCandidates::read_for(path, Some("taa")).unwrap_err();
    /// assert!(e.to_string().contains("for model foster, not taa"));
    /// ```
    pub fn read_for(path: &Path, model: Option<&str>) -> Result<AnyCandidates, CandidatesError> {
        let (file, text, dir) = read_toml(path, "candidates")
            .map_err(|(file, message)| CandidatesError::Invalid { file, message })?;
        AnyCandidates::parse_for(&file, &text, dir, model)
    }

    /// Parses a candidates file's text.
    ///
    /// ```
    /// use neolung::models::design::AnyCandidates;
    /// let text = "model = \"lungs\"\n[[design]]\nname = \"a\"\nconditions = [\"high-none\"]\n";
    /// let e = AnyCandidates::parse("c.toml", text, std::path::Path::new(".")).unwrap_err();
    /// assert!(e.to_string().contains("unknown model 'lungs'"));
    /// ```
    pub fn parse(file: &str, text: &str, dir: &Path) -> Result<AnyCandidates, CandidatesError> {
        AnyCandidates::parse_for(file, text, dir, None)
    }

    /// Parses a candidates file's text for `model`, as [`read_for`](Self::read_for) does.
    ///
    /// ```
    /// use neolung::models::design::AnyCandidates;
    /// let text = "params = [\"k\"]\n[[design]]\nname = \"a\"\nconditions = [\"baseline\"]\n";
    /// let c = AnyCandidates::parse_for("c.toml", text, std::path::Path::new("."), Some("taa"));
    /// assert_eq!(c.unwrap().model(), "taa");
    /// ```
    pub fn parse_for(
        file: &str,
        text: &str,
        dir: &Path,
        model: Option<&str>,
    ) -> Result<AnyCandidates, CandidatesError> {
        let raw = raw_file(file, text)?;
        let invalid = |message: String| CandidatesError::Invalid {
            file: file.to_string(),
            message,
        };
        let chosen = chosen_model(raw.model.as_deref(), model).map_err(&invalid)?;
        Ok(match chosen.as_str() {
            "lung" => AnyCandidates::Lung(resolve(file, &raw, dir)?),
            "foster" => AnyCandidates::Foster(resolve(file, &raw, dir)?),
            "taa" => AnyCandidates::Taa(resolve(file, &raw, dir)?),
            other => {
                return Err(invalid(format!(
                    "unknown model '{other}': lung, foster or taa"
                )));
            }
        })
    }

    /// The model's name.
    ///
    /// ```
    /// use neolung::models::design::AnyCandidates;
    /// let text = "[[design]]\nname = \"a\"\nconditions = [\"high-none\"]\n";
    /// assert_eq!(AnyCandidates::parse("c.toml", text, std::path::Path::new(".")).unwrap().model(), "lung");
    /// ```
    pub fn model(&self) -> &'static str {
        match self {
            AnyCandidates::Lung(_) => LungModel::NAME,
            AnyCandidates::Foster(_) => Foster::NAME,
            AnyCandidates::Taa(_) => Taa::NAME,
        }
    }

    /// Every design's prediction, ranked by `criterion` ([`predict_all`]).
    ///
    /// ```
    /// use neolung::models::design::AnyCandidates;
    /// let text = "[[design]]\nname = \"a\"\nconditions = [\"high-none\"]\n";
    /// let c = AnyCandidates::parse("c.toml", text, std::path::Path::new(".")).unwrap();
    /// assert_eq!(c.predict_all(neolung::ident::design::Criterion::A).unwrap().ranking, [0]);
    /// ```
    pub fn predict_all(&self, criterion: Criterion) -> Result<DesignReport, CandidatesError> {
        match self {
            AnyCandidates::Lung(c) => predict_all(c, criterion),
            AnyCandidates::Foster(c) => predict_all(c, criterion),
            AnyCandidates::Taa(c) => predict_all(c, criterion),
        }
    }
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

/// Reads a candidates file of model `M`; prior paths are relative to its folder.
///
/// ```
/// use neolung::models::design;
/// use neolung::models::lung::LungModel;
/// assert!(design::read::<LungModel, 4>(std::path::Path::new("no/such.toml")).is_err());
/// ```
pub fn read<M: Catalogued<N>, const N: usize>(
    path: &Path,
) -> Result<Candidates<M>, CandidatesError> {
    let (file, text, dir) = read_toml(path, "candidates")
        .map_err(|(file, message)| CandidatesError::Invalid { file, message })?;
    parse(&file, &text, dir)
}

/// Parses a candidates file's text for model `M`.
///
/// ```
/// use neolung::models::design;
/// use neolung::models::lung::LungModel;
/// let text = "[[design]]\nname = \"a\"\nconditions = [\"high-none\"]\nobservables = [\"Pao\"]\n";
/// let e = design::parse::<LungModel, 4>("c.toml", text, std::path::Path::new(".")).unwrap_err();
/// assert!(e.to_string().contains("unknown observable 'Pao'"));
/// ```
pub fn parse<M: Catalogued<N>, const N: usize>(
    file: &str,
    text: &str,
    dir: &Path,
) -> Result<Candidates<M>, CandidatesError> {
    let raw = raw_file(file, text)?;
    chosen_model(raw.model.as_deref(), Some(M::NAME)).map_err(|message| {
        CandidatesError::Invalid {
            file: file.to_string(),
            message,
        }
    })?;
    resolve(file, &raw, dir)
}

fn raw_file(file: &str, text: &str) -> Result<CandidatesFile, CandidatesError> {
    toml::from_str(text).map_err(|e| CandidatesError::Invalid {
        file: file.to_string(),
        message: e.to_string(),
    })
}

fn resolve<M: Catalogued<N>, const N: usize>(
    file: &str,
    raw: &CandidatesFile,
    dir: &Path,
) -> Result<Candidates<M>, CandidatesError> {
    let invalid = |message: String| CandidatesError::Invalid {
        file: file.to_string(),
        message,
    };
    if raw.designs.is_empty() {
        return Err(invalid("no [[design]] entries: nothing to evaluate".into()));
    }
    check_ids(raw.conditions.iter().map(|c| c.id.as_str())).map_err(&invalid)?;
    let mut designs = Vec::with_capacity(raw.designs.len());
    for (i, d) in raw.designs.iter().enumerate() {
        if raw.designs.iter().take(i).any(|e| e.name == d.name) {
            return Err(invalid(format!("design name '{}' is used twice", d.name)));
        }
        let design = resolve_design::<M, N>(raw, d, dir)
            .map_err(|m| invalid(format!("design {}: {m}", d.name)))?;
        designs.push(design);
    }
    Ok(Candidates {
        file: file.to_string(),
        designs,
    })
}

const DEFAULT_OBSERVABLES: [&str; 2] = ["flow", "ppl"];

/// The shared and per-condition parameters of a design: its own lists, the file's, or the
/// model's default; each fittable, neither repeated nor in both.
fn design_params<M: Catalogued<N>, const N: usize>(
    raw: &CandidatesFile,
    d: &DesignEntry,
) -> Result<(Vec<Named>, Vec<Named>), String> {
    let defaults = M::DESIGN_PARAMS.map(|(s, o)| {
        let owned = |v: &[&str]| v.iter().map(|n| n.to_string()).collect::<Vec<_>>();
        (owned(s), owned(o))
    });
    let no_default = || {
        format!(
            "model {} has no default parameters: name them with params (shared) and \
             per_condition",
            M::NAME
        )
    };
    let shared = match (d.params.as_ref().or(raw.params.as_ref()), &defaults) {
        (Some(p), _) => p.clone(),
        (None, Some((s, _))) => s.clone(),
        (None, None) => return Err(no_default()),
    };
    let own = match (
        d.per_condition.as_ref().or(raw.per_condition.as_ref()),
        &defaults,
    ) {
        (Some(p), _) => p.clone(),
        (None, Some((_, o))) => o.clone(),
        (None, None) => Vec::new(),
    };
    parameter_lists::<M, N>(&shared, &own)
}

/// The observables a design records: names among the model's recordable signals, none twice.
fn observables<M: Catalogued<N>, const N: usize>(
    raw: &CandidatesFile,
    d: &DesignEntry,
) -> Result<(Vec<String>, Vec<usize>), String> {
    let names: Vec<String> = (d.observables.as_ref().or(raw.observables.as_ref()))
        .cloned()
        .unwrap_or_else(|| DEFAULT_OBSERVABLES.map(String::from).to_vec());
    let mut at: Vec<usize> = Vec::new();
    for n in &names {
        let i = (M::RECORDABLE.iter().position(|r| *r == n.trim())).ok_or_else(|| {
            format!(
                "unknown observable '{}' (known: {})",
                n.trim(),
                M::RECORDABLE.join(", ")
            )
        })?;
        if at.contains(&i) {
            return Err(format!("observable {n} is listed twice"));
        }
        at.push(i);
    }
    if at.is_empty() {
        return Err("no observables".into());
    }
    // In the model's order, as its observables come.
    let mut order: Vec<(usize, String)> = at.into_iter().zip(names).collect();
    order.sort_by_key(|p| p.0);
    Ok(order
        .into_iter()
        .map(|(i, n)| (n.trim().to_string(), i))
        .unzip())
}

fn resolve_design<M: Catalogued<N>, const N: usize>(
    raw: &CandidatesFile,
    d: &DesignEntry,
    dir: &Path,
) -> Result<Design<M>, String> {
    let (shared, per_condition) = design_params::<M, N>(raw, d)?;
    let (observables, observed) = observables::<M, N>(raw, d)?;
    let noise = d.noise.or(raw.noise).unwrap_or(0.02);
    if !(noise.is_finite() && noise > 0.0 && noise < 1.0) {
        return Err(format!("noise {noise} must lie in (0, 1)"));
    }
    let sampling = sampling(raw, d)?;
    if d.conditions.is_empty() {
        return Err("names no conditions".into());
    }
    let conditions = (d.conditions.iter())
        .map(|name| design_condition::<M, N>(raw, name))
        .collect::<Result<Vec<_>, _>>()?;
    // Scenario names (`high-none`) are condition names here too: unique, not PEtab ids.
    check_unique(conditions.iter().map(|c| c.id.as_str()))?;
    check_shared_values(&conditions, &shared)?;
    let prior = match d.prior.as_ref().or(raw.prior.as_ref()) {
        Some(p) => Some(read_prior(dir, p)?),
        None => None,
    };
    if let Some((names, _)) = &prior {
        check_prior_names::<M, N>(names)?;
    }
    Ok(Design {
        name: d.name.clone(),
        conditions,
        observables,
        observed,
        sampling,
        noise,
        shared,
        per_condition,
        prior,
    })
}

/// A prior's parameters are fittable parameters, shared (`NAME`) or of a condition (`NAME@ID`).
fn check_prior_names<M: Catalogued<N>, const N: usize>(names: &[String]) -> Result<(), String> {
    for (i, n) in names.iter().enumerate() {
        let base = n.split_once('@').map_or(n.as_str(), |(b, _)| b);
        M::fittable(base).map_err(|e| format!("the prior's parameter {n}: {e}"))?;
        if names.iter().take(i).any(|m| m == n) {
            return Err(format!("the prior names {n} twice"));
        }
    }
    Ok(())
}

/// A shared parameter must have one value: the same in every condition's table.
fn check_shared_values<M: Catalogued<N>, const N: usize>(
    conditions: &[DesignCondition<M>],
    shared: &[(usize, String)],
) -> Result<(), String> {
    for (i, name) in shared {
        let values: Vec<(&str, f64)> = (conditions.iter())
            .map(|c| (c.id.as_str(), c.model.parameter_values()[*i]))
            .collect();
        if let Some(((a, x), (b, y))) = values
            .first()
            .and_then(|f| values.iter().find(|v| v.1 != f.1).map(|v| (*f, *v)))
        {
            return Err(format!(
                "shared parameter {name} is {x} in {a} but {y} in {b}: make it per_condition, \
                 or set it equal"
            ));
        }
    }
    Ok(())
}

/// The default recorded window (s): breaths 3 and 4 of the seed paper at 60 breaths/min.
const DEFAULT_WINDOW: [f64; 2] = [2.0, 4.0];

fn sampling(raw: &CandidatesFile, d: &DesignEntry) -> Result<Sampling, String> {
    let dt = d.sample_interval.or(raw.sample_interval).unwrap_or(0.01);
    if !(dt.is_finite() && dt > 0.0 && dt <= 1.0) {
        return Err(format!("sample_interval {dt} must lie in (0, 1] s"));
    }
    let [start, end] = d.window.or(raw.window).unwrap_or(DEFAULT_WINDOW);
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

fn design_condition<M: Catalogued<N>, const N: usize>(
    raw: &CandidatesFile,
    name: &str,
) -> Result<DesignCondition<M>, String> {
    let none = BTreeMap::new();
    let (id, scenario, set, initial) = match raw.conditions.iter().find(|c| c.id == name) {
        Some(c) => (
            c.id.as_str(),
            c.scenario.as_str(),
            &c.set,
            c.initial_pel.as_ref(),
        ),
        None => {
            M::table().scenario(name).map_err(|e| {
                format!("'{name}' is neither a [[condition]] id nor a scenario ({e})")
            })?;
            (name, name, &none, None)
        }
    };
    let values =
        condition_values::<M, N>(scenario, set).map_err(|e| format!("condition {id}: {e}"))?;
    let model = M::condition(scenario, values, initial)
        .map_err(|e| format!("condition {id}: {e}"))?
        .recording();
    Ok(DesignCondition {
        id: id.to_string(),
        scenario: scenario.to_string(),
        model,
    })
}

/// One design's prediction.
///
/// ```
/// use neolung::models::design;
/// use neolung::models::lung::LungModel;
/// let text = "[[design]]\nname = \"pair\"\nconditions = [\"high-none\", \"high-cpap\"]\nbreaths = 5\n";
/// let d = &design::parse::<LungModel, 4>("c.toml", text, std::path::Path::new(".")).unwrap().designs[0];
/// let r = design::predict(d).unwrap();
/// assert_eq!((r.samples, r.params.len()), (500 + 500, 7)); // 5 breaths of 1 s at 100 Hz each
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct DesignResult {
    /// Its name.
    pub name: String,
    /// Its conditions' ids.
    pub conditions: Vec<String>,
    /// Its observables.
    pub observables: Vec<String>,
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
/// use neolung::models::design;
/// use neolung::models::lung::LungModel;
/// let text = "[[design]]\nname = \"pair\"\nconditions = [\"high-none\", \"high-cpap\"]\nbreaths = 5\n";
/// let d = &design::parse::<LungModel, 4>("c.toml", text, std::path::Path::new(".")).unwrap().designs[0];
/// let r = design::predict_all(&design::parse::<LungModel, 4>("c.toml", text, std::path::Path::new(".")).unwrap(), neolung::ident::design::Criterion::E).unwrap();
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
fn blocks<M: Catalogued<N>, const N: usize>(
    design: &Design<M>,
) -> Result<Vec<Block>, CandidatesError> {
    let wrt = design.mechanics();
    let observables = &design.observed;
    let maps = design.maps();
    (design.conditions.iter().zip(maps))
        .map(|(c, map)| {
            let times = times(design, c);
            let sens_err = |source: SensError| CandidatesError::Sens {
                design: design.name.clone(),
                condition: c.id.clone(),
                source: Box::new(source),
            };
            let p = c.model.parameter_values();
            let s = ad::sensitivities_at(&c.model, &p, &wrt, &times, &design_solver())
                .map_err(sens_err)?;
            let rows = scaled_rows(&s, observables, design.noise).map_err(|source| {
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
/// use neolung::models::design::{parse, predict};
/// use neolung::models::lung::LungModel;
/// let text = "[[design]]\nname = \"pair\"\nconditions = [\"high-none\", \"high-cpap\"]\n";
/// let c = parse::<LungModel, 4>("c.toml", text, std::path::Path::new(".")).unwrap();
/// let r = predict(&c.designs[0]).unwrap();
/// assert!(r.criteria.identifiable && r.criteria.relative_se.len() == 7);
/// ```
pub fn predict<M: Catalogued<N>, const N: usize>(
    design: &Design<M>,
) -> Result<DesignResult, CandidatesError> {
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
/// use neolung::models::design::{parse, predict_all};
/// use neolung::models::lung::LungModel;
/// let text = "[[design]]\nname = \"alone\"\nconditions = [\"high-none\"]\n\n[[design]]\nname = \"pair\"\nconditions = [\"high-none\", \"high-cpap\"]\n";
/// let c = parse::<LungModel, 4>("c.toml", text, std::path::Path::new(".")).unwrap();
/// let r = predict_all(&c, Criterion::A).unwrap();
/// assert_eq!(r.designs[r.ranking[0]].name, "pair"); // two conditions pin γ and k down
/// ```
pub fn predict_all<M: Catalogued<N>, const N: usize>(
    candidates: &Candidates<M>,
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
/// use neolung::models::design;
/// use neolung::models::lung::LungModel;
/// let text = "[[design]]\nname = \"pair\"\nconditions = [\"high-none\", \"high-cpap\"]\nbreaths = 5\n";
/// let d = &design::parse::<LungModel, 4>("c.toml", text, std::path::Path::new(".")).unwrap().designs[0];
/// let check = design::study(d, 4, 1).unwrap();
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
/// use neolung::models::design::{parse, study};
/// use neolung::models::lung::LungModel;
/// let text = "[[design]]\nname = \"pair\"\nconditions = [\"high-none\", \"high-cpap\"]\n";
/// let c = parse::<LungModel, 4>("c.toml", text, std::path::Path::new(".")).unwrap();
/// let check = study(&c.designs[0], 20, 2019).unwrap();
/// assert!(check.converged >= 18);
/// ```
pub fn study<M: Catalogued<N>, const N: usize>(
    design: &Design<M>,
    realizations: usize,
    seed: u64,
) -> Result<StudyCheck, CandidatesError>
where
    StateCount<N>: Dispatch,
{
    let predicted = predict(design)?.criteria.relative_se;
    let columns = design.columns();
    let maps = design.maps();
    let opts = design_solver();
    // Each condition's model observing exactly the design's signals.
    let models: Vec<Observing<M>> = (design.conditions.iter())
        .map(|c| Observing::new(c.model.clone(), &design.observed))
        .collect::<Result<_, _>>()
        .map_err(FitError::from)?;
    let clean = (models.iter().zip(&design.conditions))
        .map(|(m, c)| {
            let t = times(design, c);
            let (a, b) = (
                t.first().copied().unwrap_or(0.0),
                t.last().copied().unwrap_or(0.0) + 1.0,
            );
            fit::clean_data(m, &t, (a, b), &opts)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let truth = design_truth(&models, &maps, columns.len());
    let Some(first) = models.first() else {
        return Err(CandidatesError::Design {
            design: design.name.clone(),
            source: DesignError::Invalid("no conditions".into()),
        });
    };
    let base = FitSpec::new(first, &[0], JacobianKind::Ad);
    let run = StudyRun {
        design,
        models: &models,
        maps: &maps,
        clean: &clean,
        truth: &truth,
        columns: &columns,
        base: &base,
        seed,
    };
    let fits: Vec<Option<Vec<f64>>> = (0..realizations)
        .into_par_iter()
        .with_max_len(1)
        .map(|r| run.realization(r))
        .collect();
    let ok: Vec<&Vec<f64>> = fits.iter().flatten().collect();
    Ok(StudyCheck {
        empirical: spread(&ok, columns.len()),
        params: columns,
        predicted,
        converged: ok.len(),
        realizations,
    })
}

/// Each column's true value, from the condition models' values through `maps`.
fn design_truth<M: Catalogued<N>, const N: usize>(
    models: &[Observing<M>],
    maps: &[Vec<(usize, usize)>],
    columns: usize,
) -> Vec<f64>
where
    StateCount<N>: Dispatch,
{
    let mut t = vec![f64::NAN; columns];
    for (m, map) in models.iter().zip(maps) {
        let values = m.parameter_values();
        for &(p, col) in map {
            t[col] = values[p];
        }
    }
    t
}

/// The sample SD of each of `columns` columns over the estimates `ok`.
fn spread(ok: &[&Vec<f64>], columns: usize) -> Vec<f64> {
    (0..columns)
        .map(|k| {
            let n = ok.len() as f64;
            let mean = ok.iter().map(|e| e[k]).sum::<f64>() / n;
            (ok.iter().map(|e| (e[k] - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
        })
        .collect()
}

/// What every realization of a design's study shares.
struct StudyRun<'a, M: Catalogued<N>, const N: usize> {
    design: &'a Design<M>,
    models: &'a [Observing<M>],
    maps: &'a [Vec<(usize, usize)>],
    clean: &'a [Observations],
    truth: &'a [f64],
    columns: &'a [String],
    base: &'a FitSpec,
    seed: u64,
}

impl<M: Catalogued<N>, const N: usize> StudyRun<'_, M, N>
where
    StateCount<N>: Dispatch,
{
    /// Realization `r`: the estimates over the truth, if its joint fit converged.
    fn realization(&self, r: usize) -> Option<Vec<f64>> {
        let design = self.design;
        let stride = (design.conditions.len() + 1) as u64;
        let data: Vec<Observations> = (self.clean.iter().enumerate())
            .map(|(c, o)| {
                let mut g = fit::rng(self.seed, r as u64 * stride + c as u64);
                fit::add_noise(o, design.noise, Noise::Additive, &mut g)
            })
            .collect::<Result<_, _>>()
            .ok()?;
        let mut g = fit::rng(self.seed, r as u64 * stride + stride - 1);
        let start: Vec<f64> = (self.truth.iter())
            .map(|v| v * rand::RngExt::random_range(&mut g, 0.9..1.1))
            .collect();
        let mut spec = JointSpec::new(self.columns.to_vec(), start, self.base);
        spec.truth = self.truth.to_vec();
        let conditions: Vec<Condition<'_, Observing<M>>> =
            (self.models.iter().zip(&data).zip(self.maps))
                .zip(&design.conditions)
                .map(|(((m, d), map), c)| Condition::new(&c.id, m, d, map.clone()))
                .collect();
        let f = fit_joint(&conditions, &spec).ok()?;
        f.result.converged.then(|| {
            (f.result.params.iter().zip(self.truth))
                .map(|(p, t)| p.estimate / t)
                .collect()
        })
    }
}

/// The criteria of several designs as rows of a table, with every design's columns.
///
/// ```
/// use neolung::ident::design::Criterion;
/// use neolung::models::design::{parse, predict_all, table};
/// use neolung::models::lung::LungModel;
/// let text = "[[design]]\nname = \"alone\"\nconditions = [\"high-none\"]\n";
/// let c = parse::<LungModel, 4>("c.toml", text, std::path::Path::new(".")).unwrap();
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
