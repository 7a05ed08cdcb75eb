//! The paper's pseudo-data study: for each scenario, noise level and realization, noisy data and
//! a perturbed start (each fitted parameter × U(0.5, 1.5)), then one fit per Jacobian kind on the
//! same data and start. One random stream per (scenario, noise, realization), so results are
//! identical for any thread count.

use super::fitting::{indices, model, pseudo_data_with};
use super::params::{MU_EST, ParamId};
use super::scenario::Scenario;
use crate::fit::{FitResult, FitSpec, JacobianKind, Noise, cost_at, fit, rng};
use rand_distr::{Distribution, Uniform};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// What to run.
///
/// ```
/// use neolung::fit::JacobianKind;
/// use neolung::lung::study::StudyConfig;
/// use neolung::lung::params::MU_EST;
/// let cfg = StudyConfig::default(); // the paper's study
/// assert_eq!((cfg.scenarios.len(), cfg.noise_levels.len(), cfg.realizations), (6, 3, 100));
/// assert_eq!((cfg.seed, cfg.fitted.as_slice()), (2019, &MU_EST[..]));
/// let both = StudyConfig { jacobians: vec![JacobianKind::Ad, JacobianKind::Fd], ..cfg };
/// assert_eq!(both.jacobians.len(), 2);
/// ```
#[derive(Clone, Debug, Serialize)]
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
    pub threads: Option<usize>,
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
        }
    }
}

/// One fit of the study.
///
/// ```
/// use neolung::fit::JacobianKind;
/// use neolung::lung::study::{StudyConfig, run};
/// use neolung::lung::params::ParamId;
/// use neolung::lung::scenario::Scenario;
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
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FitRecord {
    /// Scenario.
    pub scenario: Scenario,
    /// Noise level.
    #[serde(deserialize_with = "crate::fit::f64_or_nan")]
    pub noise: f64,
    /// Realization index.
    pub realization: usize,
    /// Jacobian kind.
    pub jacobian: JacobianKind,
    /// Cost of the true parameters on this data set (the paper's "t.p.").
    pub cost_true: Option<f64>,
    /// The fit, or why it could not run.
    pub result: Result<FitResult, String>,
}

/// Mean and SD of the estimates and the fit statistics of one (scenario, noise, Jacobian) cell.
///
/// ```
/// use neolung::lung::study::{StudyConfig, run};
/// use neolung::lung::params::ParamId;
/// use neolung::lung::scenario::Scenario;
/// let cfg = StudyConfig {
///     scenarios: vec![Scenario::HighNone],
///     noise_levels: vec![0.02],
///     realizations: 3,
///     fitted: vec![ParamId::Amus, ParamId::dw],
///     ..StudyConfig::default()
/// };
/// let row = &run(&cfg, &|| {}).unwrap().summary[0];
/// assert_eq!((row.fits, row.params.as_slice()), (3, &["Amus", "dw"][..]));
/// assert!((row.mean[0] - row.truth[0]).abs() < 0.1 * row.truth[0]);
/// assert!(row.sd.iter().all(|s| s.is_finite() && *s >= 0.0));
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct SummaryRow {
    /// Scenario.
    pub scenario: Scenario,
    /// Noise level.
    pub noise: f64,
    /// Jacobian kind.
    pub jacobian: JacobianKind,
    /// Fits in the cell.
    pub fits: usize,
    /// Converged fits.
    pub converged: usize,
    /// Failed fits (errors).
    pub failures: usize,
    /// Parameter names.
    pub params: Vec<&'static str>,
    /// True values.
    pub truth: Vec<f64>,
    /// Mean estimate per parameter (over fits that ran).
    pub mean: Vec<f64>,
    /// Sample SD per parameter.
    pub sd: Vec<f64>,
    /// Mean relative error |estimate − truth|/|truth| per parameter.
    pub mean_rel_error: Vec<f64>,
    /// Mean iterations.
    pub mean_iterations: f64,
    /// Mean final cost.
    pub mean_cost: f64,
    /// Mean cost at the true parameters.
    pub mean_cost_true: f64,
    /// Mean wall time per fit (s).
    pub mean_wall_seconds: f64,
}

/// The whole study.
///
/// ```
/// use neolung::lung::study::{StudyConfig, run};
/// use neolung::lung::params::ParamId;
/// use neolung::lung::scenario::Scenario;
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
#[derive(Clone, Debug, Serialize)]
pub struct StudyResult {
    /// Every fit, in (scenario, noise, realization, Jacobian) order.
    pub fits: Vec<FitRecord>,
    /// One row per (scenario, noise, Jacobian).
    pub summary: Vec<SummaryRow>,
    /// Whether every fit ran (false after an interruption).
    pub complete: bool,
    /// Wall time (s).
    pub wall_seconds: f64,
}

/// The stream of one (scenario, noise level, realization).
fn stream_id(scenario: usize, noise: usize, realization: usize) -> u64 {
    ((scenario as u64) << 48) | ((noise as u64) << 32) | realization as u64
}

/// One (scenario, noise level, realization) of the study, with the indices its stream uses.
#[derive(Clone, Copy, Debug)]
struct Task {
    scenario_index: usize,
    scenario: Scenario,
    noise_index: usize,
    level: f64,
    realization: usize,
}

fn tasks(cfg: &StudyConfig) -> Vec<Task> {
    let mut out = Vec::new();
    for (scenario_index, &scenario) in cfg.scenarios.iter().enumerate() {
        for (noise_index, &level) in cfg.noise_levels.iter().enumerate() {
            for realization in 0..cfg.realizations {
                out.push(Task {
                    scenario_index,
                    scenario,
                    noise_index,
                    level,
                    realization,
                });
            }
        }
    }
    out
}

fn one(cfg: &StudyConfig, task: Task) -> Vec<FitRecord> {
    let Task {
        scenario_index: si,
        scenario: s,
        noise_index: ni,
        level,
        realization: r,
    } = task;
    let mut g = rng(
        cfg.seed,
        stream_id(
            Scenario::ALL.iter().position(|&x| x == s).unwrap_or(si),
            ni,
            r,
        ),
    );
    let truth = s.params();
    let data = pseudo_data_with(s, &truth, level, cfg.noise, &mut g);
    let factors: Vec<f64> = match Uniform::new(0.5f64, 1.5f64) {
        Ok(u) => cfg.fitted.iter().map(|_| u.sample(&mut g)).collect(),
        Err(_) => vec![1.0; cfg.fitted.len()],
    };
    cfg.jacobians
        .iter()
        .map(|&jac| {
            let m = match model(s, &truth) {
                Ok(m) => m,
                Err(e) => {
                    return FitRecord {
                        scenario: s,
                        noise: level,
                        realization: r,
                        jacobian: jac,
                        cost_true: None,
                        result: Err(e.to_string()),
                    };
                }
            };
            let mut spec = FitSpec::new(&m, &indices(&cfg.fitted), jac);
            spec.start = spec
                .truth
                .iter()
                .zip(&factors)
                .map(|(v, f)| v * f)
                .collect();
            spec.set_bounds_from_start();
            let (cost_true, result) = match &data {
                Ok(d) => {
                    let obs = d.observations();
                    (
                        cost_at(&m, &spec, &spec.truth, &obs).ok(),
                        fit(&m, &spec, &obs).map_err(|e| e.to_string()),
                    )
                }
                Err(e) => (None, Err(e.to_string())),
            };
            FitRecord {
                scenario: s,
                noise: level,
                realization: r,
                jacobian: jac,
                cost_true,
                result,
            }
        })
        .collect()
}

/// ```
/// use neolung::lung::study::{run, StudyConfig};
/// use neolung::lung::scenario::Scenario;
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
pub fn run(cfg: &StudyConfig, tick: &(dyn Fn() + Sync)) -> Result<StudyResult, String> {
    run_resumable(cfg, Vec::new(), &AtomicBool::new(false), &|_| tick())
}

/// [`run`], reusing the records of `done` (from an interrupted run of the same configuration:
/// each (scenario, noise, realization) has its own random stream, so a reused record is exactly
/// what running it again would give), starting no new fit once `stop` is set, and handing each
/// finished (scenario, noise, realization)'s records to `finished` (to journal them).
///
/// ```
/// use neolung::lung::study::{StudyConfig, run_resumable};
/// use neolung::lung::scenario::Scenario;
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
) -> Result<StudyResult, String> {
    let start = Instant::now();
    let key = |s: Scenario, level: f64, r: usize| (s, level.to_bits(), r);
    let mut reuse: HashMap<(Scenario, u64, usize), Vec<FitRecord>> = HashMap::new();
    for f in done {
        reuse
            .entry(key(f.scenario, f.noise, f.realization))
            .or_default()
            .push(f);
    }
    let tasks = tasks(cfg);
    let work = || -> Vec<Option<Vec<FitRecord>>> {
        tasks
            .par_iter()
            .map(|&t| {
                // Reused only when every Jacobian kind of this data set was journaled.
                let kept: Option<Vec<FitRecord>> = reuse
                    .get(&key(t.scenario, t.level, t.realization))
                    .and_then(|records| {
                        (cfg.jacobians.iter())
                            .map(|j| records.iter().find(|f| f.jacobian == *j).cloned())
                            .collect()
                    });
                if kept.is_some() {
                    return kept;
                }
                if stop.load(Ordering::Relaxed) {
                    return None;
                }
                let out = one(cfg, t);
                finished(&out);
                Some(out)
            })
            .collect()
    };
    let per_task = match cfg.threads {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| format!("cannot start {n} threads: {e}"))?
            .install(work),
        None => work(),
    };
    let complete = per_task.iter().all(Option::is_some);
    let fits: Vec<FitRecord> = per_task.into_iter().flatten().flatten().collect();
    let summary = summarize(cfg, &fits);
    Ok(StudyResult {
        fits,
        summary,
        complete,
        wall_seconds: start.elapsed().as_secs_f64(),
    })
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// Table *simulations*: mean and SD of each estimate per (scenario, noise, Jacobian).
///
/// ```
/// use neolung::lung::study::{StudyConfig, run, summarize};
/// use neolung::lung::params::ParamId;
/// use neolung::lung::scenario::Scenario;
/// let cfg = StudyConfig {
///     scenarios: vec![Scenario::LowNone],
///     noise_levels: vec![0.02],
///     realizations: 2,
///     fitted: vec![ParamId::Amus],
///     ..StudyConfig::default()
/// };
/// let r = run(&cfg, &|| {}).unwrap();
/// // The summary of a subset of the records (e.g. read back from a journal).
/// let one = summarize(&cfg, &r.fits[..1]);
/// assert_eq!(one[0].fits, 1);
/// let est = r.fits[0].result.as_ref().unwrap().params[0].estimate;
/// assert_eq!(one[0].mean[0], est);
/// ```
pub fn summarize(cfg: &StudyConfig, fits: &[FitRecord]) -> Vec<SummaryRow> {
    let mut rows = Vec::new();
    for &s in &cfg.scenarios {
        for &level in &cfg.noise_levels {
            for &jac in &cfg.jacobians {
                let cell: Vec<&FitRecord> = fits
                    .iter()
                    .filter(|f| f.scenario == s && f.noise == level && f.jacobian == jac)
                    .collect();
                let ok: Vec<&FitResult> =
                    cell.iter().filter_map(|f| f.result.as_ref().ok()).collect();
                let n = cfg.fitted.len();
                let truth: Vec<f64> = cfg.fitted.iter().map(|&p| s.params().get(p)).collect();
                let est = |k: usize| -> Vec<f64> {
                    ok.iter()
                        .filter_map(|r| r.params.get(k).map(|p| p.estimate))
                        .collect()
                };
                let means: Vec<f64> = (0..n).map(|k| mean(&est(k))).collect();
                let sds: Vec<f64> = (0..n)
                    .map(|k| {
                        let e = est(k);
                        if e.len() < 2 {
                            return f64::NAN;
                        }
                        let m = mean(&e);
                        (e.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (e.len() - 1) as f64)
                            .sqrt()
                    })
                    .collect();
                let rel: Vec<f64> = (truth.iter().enumerate())
                    .map(|(k, &tk)| {
                        let e: Vec<f64> = est(k).iter().map(|x| ((x - tk) / tk).abs()).collect();
                        mean(&e)
                    })
                    .collect();
                rows.push(SummaryRow {
                    scenario: s,
                    noise: level,
                    jacobian: jac,
                    fits: cell.len(),
                    converged: ok.iter().filter(|r| r.converged).count(),
                    failures: cell.len() - ok.len(),
                    params: cfg.fitted.iter().map(|p| p.name()).collect(),
                    truth,
                    mean: means,
                    sd: sds,
                    mean_rel_error: rel,
                    mean_iterations: mean(
                        &ok.iter().map(|r| r.iterations as f64).collect::<Vec<_>>(),
                    ),
                    mean_cost: mean(&ok.iter().map(|r| r.cost).collect::<Vec<_>>()),
                    mean_cost_true: mean(
                        &cell.iter().filter_map(|f| f.cost_true).collect::<Vec<_>>(),
                    ),
                    mean_wall_seconds: mean(&ok.iter().map(|r| r.wall_seconds).collect::<Vec<_>>()),
                });
            }
        }
    }
    rows
}
