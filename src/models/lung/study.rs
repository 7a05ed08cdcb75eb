//! The paper's pseudo-data study on the generic [`crate::fit::study`]: each scenario resolved
//! into a [`LungModel`] (published initial P_el), pseudo-data of V̇ and P_pl at t = 2.00 … 3.99 s,
//! the start each fitted parameter × U(0.5, 1.5), one fit per Jacobian kind on the same data and
//! start. A scenario's random streams follow its place in [`Scenario::ALL`], so its data do not
//! change when other scenarios are left out, and results are identical for any thread count.

use super::fitting::{indices, model};
use super::params::{MU_EST, ParamId};
use super::scenario::Scenario;
use super::simulation::SimConfig;
use super::{ANALYSIS_WINDOW, LungModel};
use crate::fit::study::{self, Case, Design, StudyError};
use crate::fit::{JacobianKind, Noise, Solver};
use crate::shard::Shard;
use serde::{Deserialize, Serialize};
use std::sync::atomic::AtomicBool;

/// What to run.
///
/// ```
/// use neolung::fit::JacobianKind;
/// use neolung::models::lung::study::StudyConfig;
/// use neolung::models::lung::params::MU_EST;
/// let cfg = StudyConfig::default(); // the paper's study
/// assert_eq!((cfg.scenarios.len(), cfg.noise_levels.len(), cfg.realizations), (6, 3, 100));
/// assert_eq!((cfg.seed, cfg.fitted.as_slice()), (2019, &MU_EST[..]));
/// let both = StudyConfig { jacobians: vec![JacobianKind::Ad, JacobianKind::Fd], ..cfg };
/// assert_eq!(both.jacobians.len(), 2);
/// ```
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StudyConfig {
    /// Scenarios.
    pub scenarios: Vec<Scenario>,
    /// Noise levels (fractions, e.g. 0.02).
    pub noise_levels: Vec<f64>,
    /// Realizations per scenario and level.
    pub realizations: usize,
    /// Seed of every random stream.
    pub seed: u64,
    /// Jacobian kinds, each fitted on the same data and start.
    pub jacobians: Vec<JacobianKind>,
    /// The fitted parameters (μ_est, or μ_est plus a 7th).
    pub fitted: Vec<ParamId>,
    /// Noise scaling.
    pub noise: Noise,
    /// Worker threads (None: rayon's default).
    #[serde(default)]
    pub threads: Option<usize>,
    /// Which LM.
    pub solver: Solver,
    /// The part of the study to run (`1/1`: all of it).
    #[serde(default = "whole")]
    pub shard: Shard,
}

impl Default for StudyConfig {
    fn default() -> Self {
        StudyConfig {
            scenarios: Scenario::ALL.to_vec(),
            noise_levels: vec![0.02, 0.05, 0.10],
            realizations: 100,
            seed: 2019,
            jacobians: vec![JacobianKind::Ad],
            fitted: MU_EST.to_vec(),
            noise: Noise::Additive,
            threads: None,
            solver: Solver::Scaled,
            shard: Shard::WHOLE,
        }
    }
}

fn whole() -> Shard {
    Shard::WHOLE
}

/// One fit of the study.
///
/// ```
/// use neolung::fit::JacobianKind;
/// use neolung::models::lung::study::{StudyConfig, run};
/// use neolung::models::lung::params::ParamId;
/// use neolung::models::lung::scenario::Scenario;
/// let cfg = StudyConfig {
///     scenarios: vec![Scenario::LowNone],
///     noise_levels: vec![0.05],
///     realizations: 1,
///     fitted: vec![ParamId::Amus],
///     jacobians: vec![JacobianKind::Ad, JacobianKind::Fd],
///     ..StudyConfig::default()
/// };
/// let r = run(&cfg, &|| {}).unwrap();
/// let (ad, fd) = (&r.fits[0], &r.fits[1]);
/// assert_eq!((ad.jacobian, fd.jacobian), (JacobianKind::Ad, JacobianKind::Fd));
/// assert_eq!(ad.cost_true, fd.cost_true); // same data for both
/// assert_eq!(ad.result.as_ref().unwrap().params[0].start, fd.result.as_ref().unwrap().params[0].start);
/// ```
pub type FitRecord = study::FitRecord<Scenario>;

/// Mean and SD of the estimates and the fit statistics of one (scenario, noise, Jacobian) cell.
///
/// ```
/// use neolung::models::lung::study::{StudyConfig, run};
/// use neolung::models::lung::params::ParamId;
/// use neolung::models::lung::scenario::Scenario;
/// let cfg = StudyConfig {
///     scenarios: vec![Scenario::HighNone],
///     noise_levels: vec![0.02],
///     realizations: 3,
///     fitted: vec![ParamId::Amus, ParamId::dw],
///     ..StudyConfig::default()
/// };
/// let row = &run(&cfg, &|| {}).unwrap().summary[0];
/// assert_eq!((row.fits, row.params.as_slice()), (3, &["Amus".to_string(), "dw".into()][..]));
/// assert!((row.mean[0] - row.truth[0]).abs() < 0.1 * row.truth[0]);
/// assert!(row.sd.iter().all(|s| s.is_finite() && *s >= 0.0));
/// ```
pub type SummaryRow = study::SummaryRow<Scenario>;

/// The whole study.
///
/// ```
/// use neolung::models::lung::study::{StudyConfig, run};
/// use neolung::models::lung::params::ParamId;
/// use neolung::models::lung::scenario::Scenario;
/// let cfg = StudyConfig {
///     scenarios: vec![Scenario::LowCpap],
///     noise_levels: vec![0.02, 0.05],
///     realizations: 1,
///     fitted: vec![ParamId::Amus],
///     ..StudyConfig::default()
/// };
/// let r = run(&cfg, &|| {}).unwrap();
/// assert!(r.complete && r.wall_seconds > 0.0);
/// assert_eq!((r.fits.len(), r.summary.len()), (2, 2));
/// assert_eq!((r.fits[0].noise, r.fits[1].noise), (0.02, 0.05));
/// ```
pub type StudyResult = study::StudyResult<Scenario>;

impl StudyConfig {
    /// The generic design of this study.
    ///
    /// ```
    /// use neolung::models::lung::study::StudyConfig;
    /// let d = StudyConfig::default().design();
    /// assert_eq!((d.fitted.len(), d.realizations, d.start_factors), (6, 100, (0.5, 1.5)));
    /// ```
    pub fn design(&self) -> Design {
        Design {
            fitted: indices(&self.fitted),
            noise_levels: self.noise_levels.clone(),
            realizations: self.realizations,
            seed: self.seed,
            jacobians: self.jacobians.clone(),
            noise: self.noise,
            start_factors: (0.5, 1.5),
            threads: self.threads,
            solver: self.solver,
            shard: self.shard,
        }
    }

    /// The scenarios as study cases: the model at the scenario's table values, pseudo-data on
    /// the default simulation grid up to the analysis window's end, kept on the window.
    ///
    /// ```
    /// use neolung::models::lung::study::StudyConfig;
    /// let cases = StudyConfig::default().cases().unwrap();
    /// assert_eq!((cases.len(), cases[5].stream, cases[0].window), (6, 5, (2.0, 4.0)));
    /// ```
    pub fn cases(&self) -> Result<Vec<Case<Scenario, LungModel>>, StudyError> {
        let sim = SimConfig::default();
        let times = sim
            .analysis_grid()
            .map_err(|e| StudyError::Invalid(e.to_string()))?;
        (self.scenarios.iter())
            .map(|&s| {
                let stream = Scenario::ALL.iter().position(|&x| x == s).unwrap_or(0) as u16;
                Ok(Case {
                    scenario: s,
                    stream,
                    model: model(s, &s.params())
                        .map_err(|e| StudyError::Invalid(format!("{s}: {e}")))?,
                    times: times.clone(),
                    window: ANALYSIS_WINDOW,
                    solver: sim.solver.clone(),
                })
            })
            .collect()
    }
}

/// ```
/// use neolung::models::lung::study::{run, StudyConfig};
/// use neolung::models::lung::scenario::Scenario;
/// let cfg = StudyConfig {
///     scenarios: vec![Scenario::LowCpap],
///     noise_levels: vec![0.02],
///     realizations: 2,
///     ..StudyConfig::default()
/// };
/// let r = run(&cfg, &|| {}).unwrap();
/// assert_eq!(r.fits.len(), 2);
/// assert_eq!(r.summary.len(), 1);
/// ```
///
/// Runs the study; `tick` is called once per finished (scenario, noise, realization).
pub fn run(cfg: &StudyConfig, tick: &(dyn Fn() + Sync)) -> Result<StudyResult, StudyError> {
    run_resumable(cfg, Vec::new(), &AtomicBool::new(false), &|_| tick())
}

/// [`run`], reusing the records of `done` (from an interrupted run of the same configuration:
/// each (scenario, noise, realization) has its own random stream, so a reused record is exactly
/// what running it again would give), starting no new fit once `stop` is set, and handing each
/// finished (scenario, noise, realization)'s records to `finished` (to journal them).
///
/// ```
/// use neolung::models::lung::study::{StudyConfig, run_resumable};
/// use neolung::models::lung::scenario::Scenario;
/// use std::sync::atomic::AtomicBool;
/// let cfg = StudyConfig {
///     scenarios: vec![Scenario::HighNone],
///     noise_levels: vec![0.02],
///     realizations: 2,
///     ..StudyConfig::default()
/// };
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
    study::run_resumable(&cfg.design(), &cfg.cases()?, done, stop, finished)
}

/// Table *simulations*: mean and SD of each estimate per (scenario, noise, Jacobian).
///
/// ```
/// use neolung::models::lung::study::{StudyConfig, run, summarize};
/// use neolung::models::lung::params::ParamId;
/// use neolung::models::lung::scenario::Scenario;
/// let cfg = StudyConfig {
///     scenarios: vec![Scenario::LowNone],
///     noise_levels: vec![0.02],
///     realizations: 2,
///     fitted: vec![ParamId::Amus],
///     ..StudyConfig::default()
/// };
/// let r = run(&cfg, &|| {}).unwrap();
/// // The summary of a subset of the records (e.g. read back from a journal).
/// let one = summarize(&cfg, &r.fits[..1]).unwrap();
/// assert_eq!(one[0].fits, 1);
/// let est = r.fits[0].result.as_ref().unwrap().params[0].estimate;
/// assert_eq!(one[0].mean[0], est);
/// ```
pub fn summarize(cfg: &StudyConfig, fits: &[FitRecord]) -> Result<Vec<SummaryRow>, StudyError> {
    Ok(study::summarize(&cfg.design(), &cfg.cases()?, fits))
}
