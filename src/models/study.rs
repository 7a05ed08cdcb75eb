//! The pseudo-data study of any model on the generic [`crate::fit::study`]: each scenario's
//! model (the lung with its published initial P_el, the others at their static balance),
//! pseudo-data of its observables on breaths 3 and 4 (the seed paper's t = 2.00 … 3.99 s), the
//! start each fitted parameter × U(0.5, 1.5), one fit per Jacobian kind on the same data and
//! start. A scenario's random streams follow its place in the model's table, so its data do not
//! change when other scenarios are left out, and results are identical for any thread count.

use super::analysis::ANALYSIS_STEP;
use super::catalogue::Catalogued;
use super::foster::Foster;
use super::lung::LungModel;
use super::taa::Taa;
use crate::fit::study::{self, Case, Design, StudyError};
use crate::fit::{JacobianKind, LmVariant, Noise};
use crate::model::{Dispatch, StateCount};
use crate::ode::Options;
use crate::shard::Shard;
use serde::{Deserialize, Serialize};
use std::sync::atomic::AtomicBool;

/// A scenario of a study, by its name in the model's table.
///
/// ```
/// let s: neolung::models::study::Label = "high-none";
/// assert_eq!(s, neolung::models::lung::scenario::Scenario::HighNone.name());
/// ```
pub type Label = &'static str;

/// One fit of the study.
///
/// ```
/// use neolung::fit::JacobianKind;
/// use neolung::models::study::{StudyConfig, run};
/// let mut cfg = StudyConfig::default();
/// cfg.scenarios = vec!["low-none".into()];
/// cfg.noise_levels = vec![0.05];
/// cfg.realizations = 1;
/// cfg.fitted = vec!["Amus".into()];
/// cfg.jacobians = vec![JacobianKind::Ad, JacobianKind::Fd];
/// let r = run(&cfg, &|| {}).unwrap();
/// let (ad, fd) = (&r.fits[0], &r.fits[1]);
/// assert_eq!((ad.scenario, ad.jacobian, fd.jacobian), ("low-none", JacobianKind::Ad, JacobianKind::Fd));
/// assert_eq!(ad.cost_true, fd.cost_true); // same data for both
/// ```
pub type FitRecord = study::FitRecord<Label>;

/// Mean and SD of the estimates and the fit statistics of one (scenario, noise, Jacobian) cell.
///
/// ```
/// use neolung::models::study::{StudyConfig, run};
/// let mut cfg = StudyConfig::default();
/// cfg.scenarios = vec!["high-none".into()];
/// cfg.noise_levels = vec![0.02];
/// cfg.realizations = 3;
/// cfg.fitted = vec!["Amus".into(), "dw".into()];
/// let row = &run(&cfg, &|| {}).unwrap().summary[0];
/// assert_eq!((row.fits, row.params.as_slice()), (3, &["Amus".to_string(), "dw".into()][..]));
/// assert!((row.mean[0] - row.truth[0]).abs() < 0.1 * row.truth[0]);
/// ```
pub type SummaryRow = study::SummaryRow<Label>;

/// The whole study.
///
/// ```
/// use neolung::models::study::{StudyConfig, run};
/// let mut cfg = StudyConfig::default();
/// cfg.model = "foster".into();
/// cfg.scenarios = vec!["treated-cpap6".into()];
/// cfg.noise_levels = vec![0.02, 0.05];
/// cfg.realizations = 1;
/// cfg.fitted = vec!["Amus".into()];
/// let r = run(&cfg, &|| {}).unwrap();
/// assert!(r.complete && r.wall_seconds > 0.0);
/// assert_eq!((r.fits.len(), r.summary.len()), (2, 2));
/// ```
pub type StudyResult = study::StudyResult<Label>;

/// What to run.
///
/// ```
/// use neolung::models::study::StudyConfig;
/// let cfg = StudyConfig::default(); // the paper's study
/// assert_eq!((cfg.model.as_str(), cfg.scenarios.len(), cfg.realizations), ("lung", 6, 100));
/// assert_eq!(cfg.fitted, ["gamma", "k", "Rum", "Rumult", "Amus", "dw"]);
/// ```
#[derive(Clone, Debug, Serialize, Deserialize)]
#[non_exhaustive]
pub struct StudyConfig {
    /// The model (`lung`, `foster` or `taa`).
    #[serde(default = "lung", skip_serializing_if = "is_lung")]
    pub model: String,
    /// Scenarios, by name.
    pub scenarios: Vec<String>,
    /// Noise levels (fractions, e.g. 0.02).
    pub noise_levels: Vec<f64>,
    /// Realizations per scenario and level.
    pub realizations: usize,
    /// Seed of every random stream.
    pub seed: u64,
    /// Jacobian kinds, each fitted on the same data and start.
    pub jacobians: Vec<JacobianKind>,
    /// The fitted parameters, by name (each one the model estimates).
    pub fitted: Vec<String>,
    /// Noise scaling.
    pub noise: Noise,
    /// Worker threads (None: rayon's default).
    #[serde(default)]
    pub threads: Option<usize>,
    /// Which Levenberg–Marquardt variant (`solver` in files and journals, as before).
    #[serde(rename = "solver")]
    pub lm_variant: LmVariant,
    /// The part of the study to run (`1/1`: all of it).
    #[serde(default = "whole")]
    pub shard: Shard,
}

fn lung() -> String {
    LungModel::NAME.to_string()
}

fn is_lung(model: &str) -> bool {
    model == LungModel::NAME
}

fn whole() -> Shard {
    Shard::WHOLE
}

impl Default for StudyConfig {
    /// The seed paper's study: the lung's six scenarios, μ_est, 2, 5 and 10 % noise, 100
    /// realizations.
    fn default() -> Self {
        let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect();
        StudyConfig {
            model: lung(),
            scenarios: (LungModel::table().scenarios().iter())
                .map(|s| s.name.to_string())
                .collect(),
            noise_levels: vec![0.02, 0.05, 0.10],
            realizations: 100,
            seed: 2019,
            jacobians: vec![JacobianKind::Ad],
            fitted: names(&["gamma", "k", "Rum", "Rumult", "Amus", "dw"]),
            noise: Noise::Additive,
            threads: None,
            lm_variant: LmVariant::Scaled,
            shard: Shard::WHOLE,
        }
    }
}

impl StudyConfig {
    /// The default study of `model`: every scenario, the parameters a design of it fits by
    /// default (the lung's μ_est), or `None` where the model has no default.
    ///
    /// ```
    /// use neolung::models::study::StudyConfig;
    /// let f = StudyConfig::of("foster").unwrap().unwrap();
    /// assert_eq!((f.scenarios.len(), f.fitted.len()), (10, 8));
    /// assert!(StudyConfig::of("taa").unwrap().is_none());
    /// assert!(StudyConfig::of("lungs").is_err());
    /// ```
    pub fn of(model: &str) -> Result<Option<StudyConfig>, StudyError> {
        Ok(match model.trim().to_ascii_lowercase().as_str() {
            "lung" => Some(StudyConfig::default()),
            "foster" => default_of::<Foster, 4>(),
            "taa" => default_of::<Taa, 5>(),
            other => return Err(unknown_model(other)),
        })
    }
}

fn unknown_model(name: &str) -> StudyError {
    StudyError::Invalid(format!("unknown model '{name}': lung, foster or taa"))
}

fn default_of<M: Catalogued<N>, const N: usize>() -> Option<StudyConfig> {
    let (shared, own) = M::DESIGN_PARAMS?;
    Some(StudyConfig {
        model: M::NAME.to_string(),
        scenarios: M::table()
            .scenarios()
            .iter()
            .map(|s| s.name.to_string())
            .collect(),
        fitted: shared.iter().chain(own).map(|s| s.to_string()).collect(),
        ..StudyConfig::default()
    })
}

/// The generic design of a study of model `M`: the fitted parameters' positions.
///
/// ```
/// use neolung::models::lung::LungModel;
/// use neolung::models::study::{StudyConfig, design};
/// let d = design::<LungModel, 4>(&StudyConfig::default()).unwrap();
/// assert_eq!((d.fitted.len(), d.realizations, d.start_factors), (6, 100, (0.5, 1.5)));
/// ```
pub fn design<M: Catalogued<N>, const N: usize>(cfg: &StudyConfig) -> Result<Design, StudyError> {
    let mut fitted = Vec::with_capacity(cfg.fitted.len());
    for name in &cfg.fitted {
        let i = M::fittable(name)?;
        if fitted.contains(&i) {
            return Err(StudyError::Invalid(format!("{name} is fitted twice")));
        }
        fitted.push(i);
    }
    Ok(Design {
        fitted,
        noise_levels: cfg.noise_levels.clone(),
        realizations: cfg.realizations,
        seed: cfg.seed,
        jacobians: cfg.jacobians.clone(),
        noise: cfg.noise,
        start_factors: (0.5, 1.5),
        threads: cfg.threads,
        lm_variant: cfg.lm_variant,
        shard: cfg.shard,
    })
}

/// The scenarios of a study of model `M` as its cases: the model at the scenario's table
/// values, pseudo-data every 0.01 s from 0 to the end of breath 4, kept on breaths 3 and 4.
///
/// ```
/// use neolung::models::lung::LungModel;
/// use neolung::models::study::{StudyConfig, cases};
/// let c = cases::<LungModel, 4>(&StudyConfig::default()).unwrap();
/// assert_eq!((c.len(), c[5].stream, c[0].window, c[0].times.len()), (6, 5, (2.0, 4.0), 401));
/// ```
pub fn cases<M: Catalogued<N>, const N: usize>(
    cfg: &StudyConfig,
) -> Result<Vec<Case<Label, M>>, StudyError> {
    let table = M::table();
    let invalid = |e: &dyn std::fmt::Display| StudyError::Invalid(e.to_string());
    (cfg.scenarios.iter())
        .map(|name| {
            let s = table.scenario(name).map_err(|e| invalid(&e))?;
            let stream = (table.scenarios().iter())
                .position(|x| x.name == s.name)
                .unwrap_or(0) as u16;
            let values = table.scenario_values(s.name).map_err(|e| invalid(&e))?;
            let model = M::condition(s.name, values, None)
                .map_err(|e| invalid(&format!("{}: {e}", s.name)))?;
            let window = model.window();
            let n = (window.1 / ANALYSIS_STEP * (1.0 + 1e-12)).floor() as usize;
            Ok(Case {
                scenario: s.name,
                stream,
                model,
                times: (0..=n).map(|i| i as f64 * ANALYSIS_STEP).collect(),
                window,
                solver: Options::default(),
            })
        })
        .collect()
}

/// `$body` with `$M, $N` the model type and state count of `$model` (a name).
macro_rules! with_model {
    ($model:expr, $M:ident, $N:ident => $body:expr) => {
        $crate::for_model!($model, $M, $N => $body, other => Err(unknown_model(other)))
    };
}

/// Runs the study; `tick` is called once per finished (scenario, noise, realization).
///
/// ```
/// use neolung::models::study::{StudyConfig, run};
/// let mut cfg = StudyConfig::default();
/// cfg.scenarios = vec!["low-cpap".into()];
/// cfg.noise_levels = vec![0.02];
/// cfg.realizations = 2;
/// let r = run(&cfg, &|| {}).unwrap();
/// assert_eq!((r.fits.len(), r.summary.len()), (2, 1));
/// ```
pub fn run(cfg: &StudyConfig, tick: &(dyn Fn() + Sync)) -> Result<StudyResult, StudyError> {
    run_resumable(cfg, Vec::new(), &AtomicBool::new(false), &|_| tick())
}

/// [`run`], reusing the records of `done` (from an interrupted run of the same configuration:
/// each (scenario, noise, realization) has its own random stream, so a reused record is exactly
/// what running it again would give), starting no new fit once `stop` is set, and handing each
/// finished (scenario, noise, realization)'s records to `finished` (to journal them).
///
/// ```
/// use neolung::models::study::{StudyConfig, run_resumable};
/// use std::sync::atomic::AtomicBool;
/// let mut cfg = StudyConfig::default();
/// cfg.scenarios = vec!["high-none".into()];
/// cfg.noise_levels = vec![0.02];
/// cfg.realizations = 2;
/// let first = run_resumable(&cfg, vec![], &AtomicBool::new(false), &|_| {}).unwrap();
/// // Resuming from the first realization's records runs only the second.
/// let kept = first.fits[..1].to_vec();
/// let resumed = run_resumable(&cfg, kept, &AtomicBool::new(false), &|_| {}).unwrap();
/// assert!(resumed.complete);
/// assert_eq!(resumed.fits[1].cost_true, first.fits[1].cost_true);
/// ```
pub fn run_resumable(
    cfg: &StudyConfig,
    done: Vec<FitRecord>,
    stop: &AtomicBool,
    finished: &(dyn Fn(&[FitRecord]) + Sync),
) -> Result<StudyResult, StudyError> {
    with_model!(cfg.model, M, N => run_of::<M, N>(cfg, done, stop, finished))
}

fn run_of<M: Catalogued<N>, const N: usize>(
    cfg: &StudyConfig,
    done: Vec<FitRecord>,
    stop: &AtomicBool,
    finished: &(dyn Fn(&[FitRecord]) + Sync),
) -> Result<StudyResult, StudyError>
where
    StateCount<N>: Dispatch,
{
    study::run_resumable(
        &design::<M, N>(cfg)?,
        &cases::<M, N>(cfg)?,
        done,
        stop,
        finished,
    )
}

/// The seed paper's table *simulations*: mean and SD of each estimate per (scenario, noise,
/// Jacobian), of any set of the study's records (e.g. read back from a journal).
///
/// ```
/// use neolung::models::study::{StudyConfig, run, summarize};
/// let mut cfg = StudyConfig::default();
/// cfg.scenarios = vec!["low-none".into()];
/// cfg.noise_levels = vec![0.02];
/// cfg.realizations = 2;
/// cfg.fitted = vec!["Amus".into()];
/// let r = run(&cfg, &|| {}).unwrap();
/// let one = summarize(&cfg, &r.fits[..1]).unwrap();
/// assert_eq!(one[0].mean[0], r.fits[0].result.as_ref().unwrap().params[0].estimate);
/// ```
pub fn summarize(cfg: &StudyConfig, fits: &[FitRecord]) -> Result<Vec<SummaryRow>, StudyError> {
    with_model!(cfg.model, M, N => Ok(study::summarize(
        &design::<M, N>(cfg)?,
        &cases::<M, N>(cfg)?,
        fits
    )))
}

/// A record read back as text (from a journal) with its scenario named by the study's model.
///
/// ```
/// use neolung::models::study::{StudyConfig, run, label};
/// let cfg = StudyConfig::default();
/// assert_eq!(label(&cfg, "High-None").unwrap(), "high-none");
/// assert!(label(&cfg, "treated-cpap0").is_err()); // foster's, not the lung's
/// ```
pub fn label(cfg: &StudyConfig, scenario: &str) -> Result<Label, StudyError> {
    let s = table_of(&cfg.model)?.scenario(scenario).map_err(invalid)?;
    Ok(s.name)
}

/// A record read back with its scenario as text (from a journal), named by the study's model.
///
/// ```
/// use neolung::models::study::{StudyConfig, relabel, run};
/// let mut cfg = StudyConfig::default();
/// cfg.scenarios = vec!["low-none".into()];
/// cfg.noise_levels = vec![0.02];
/// cfg.realizations = 1;
/// cfg.fitted = vec!["Amus".into()];
/// let r = run(&cfg, &|| {}).unwrap();
/// let text = serde_json::to_string(&r.fits[0]).unwrap();
/// let back: neolung::fit::study::FitRecord<String> = serde_json::from_str(&text).unwrap();
/// assert_eq!(relabel(&cfg, back).unwrap().scenario, "low-none");
/// ```
pub fn relabel(
    cfg: &StudyConfig,
    record: study::FitRecord<String>,
) -> Result<FitRecord, StudyError> {
    let scenario = label(cfg, &record.scenario)?;
    Ok(study::FitRecord {
        scenario,
        noise: record.noise,
        realization: record.realization,
        jacobian: record.jacobian,
        cost_true: record.cost_true,
        result: record.result,
    })
}

/// The scenarios of `model` that `list` names (comma-separated, or `all`), by their names.
///
/// ```
/// use neolung::models::study::scenarios;
/// assert_eq!(scenarios("lung", "all").unwrap().len(), 6);
/// assert_eq!(scenarios("foster", "treated-cpap0,Treated-CPAP6").unwrap(), ["treated-cpap0", "treated-cpap6"]);
/// assert!(scenarios("taa", "high-none").is_err());
/// ```
pub fn scenarios(model: &str, list: &str) -> Result<Vec<String>, StudyError> {
    let defs = table_of(model)?.scenario_list(list).map_err(invalid)?;
    Ok(defs.iter().map(|s| s.name.to_string()).collect())
}

/// The parameter table and scenarios of `model` (a name).
fn table_of(model: &str) -> Result<crate::models::table::Table, StudyError> {
    with_model!(model, M, N => Ok(<M as Catalogued<N>>::table()))
}

fn invalid(e: crate::model::ModelError) -> StudyError {
    StudyError::Invalid(e.to_string())
}
