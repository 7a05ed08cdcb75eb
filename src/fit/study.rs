//! A pseudo-data study for any [`ParametricModel`]: for each case (a model instance), noise
//! level and realization, noisy data from the model's own parameter values and a perturbed start
//! (each fitted parameter × U(a, b)), then one fit per Jacobian kind on the same data and start.
//!
//! Every (case, noise level, realization) draws from its own random stream, so results are
//! identical at any thread count, and a task journaled by an interrupted run is exactly what
//! running it again would give.
//!
//! ```
//! # use neolung::doc_models::Decay;
//! use neolung::fit::study::{Case, Design, run};
//! use neolung::ode::Options;
//! let case = Case {
//!     scenario: "decay",
//!     stream: 0,
//!     model: Decay,
//!     times: (0..=30).map(|i| 0.1 * i as f64).collect(),
//!     window: (0.0, 3.0),
//!     solver: Options::default(),
//! };
//! let mut design = Design::default();
//! design.fitted = vec![0, 1];
//! design.realizations = 3;
//! let r = run(&design, &[case], &|_| {}).unwrap();
//! assert_eq!(r.fits.len(), 3 * 3); // three noise levels, three realizations
//! let row = &r.summary[0];
//! assert_eq!((row.params.as_slice(), row.converged), (&["k".to_string(), "y0".into()][..], 3));
//! assert!((row.mean[0] - 2.0).abs() < 0.1);
//! ```

use super::{
    FitError, FitResult, FitSpec, JacobianKind, LmVariant, Noise, Observations, clean_data,
    cost_of_predictions, fit, rng, with_noise,
};
use crate::model::{ParametricModel, solve};
use crate::ode::Options;
use crate::shard::Shard;
use rand_distr::{Distribution, Uniform};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::hash::Hash;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// One model instance of a study, with how its pseudo-data are sampled.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::study::Case;
/// let case = Case { scenario: "decay", stream: 0, model: Decay, times: vec![0.0, 0.5, 1.0],
///     window: (0.5, 2.0), solver: Default::default() };
/// assert_eq!(case.times.len(), 3);
/// ```
#[derive(Clone, Debug)]
pub struct Case<S, M> {
    /// The case's label in the records (e.g. a scenario).
    pub scenario: S,
    /// The case's fixed index in the random streams: the same case keeps its data when other
    /// cases are added or left out.
    pub stream: u16,
    /// The model at its true parameter values.
    pub model: M,
    /// Solve times of the pseudo-data.
    pub times: Vec<f64>,
    /// The window `[start, end)` of `times` kept as data.
    pub window: (f64, f64),
    /// Integrator settings of the pseudo-data solve.
    pub solver: Options,
}

/// What to run on every case.
///
/// ```
/// use neolung::fit::study::Design;
/// let d = Design::default(); // the paper's design, with no parameters chosen yet
/// assert_eq!((d.noise_levels.as_slice(), d.realizations, d.start_factors), (&[0.02, 0.05, 0.10][..], 100, (0.5, 1.5)));
/// ```
#[derive(Clone, Debug)]
#[non_exhaustive]
pub struct Design {
    /// Positions of the fitted parameters in the model's parameter vector.
    pub fitted: Vec<usize>,
    /// Noise levels (fractions, e.g. 0.02).
    pub noise_levels: Vec<f64>,
    /// Realizations per case and level.
    pub realizations: usize,
    /// Seed of every random stream.
    pub seed: u64,
    /// Jacobian kinds, each fitted on the same data and start.
    pub jacobians: Vec<JacobianKind>,
    /// Noise scaling.
    pub noise: Noise,
    /// Start values are the truth times a factor drawn from U(a, b), per parameter.
    pub start_factors: (f64, f64),
    /// Worker threads (None: rayon's default).
    pub threads: Option<usize>,
    /// Which Levenberg–Marquardt variant.
    pub lm_variant: LmVariant,
    /// The part of the (case, noise, realization) tasks to run, in their order.
    pub shard: Shard,
}

impl Default for Design {
    fn default() -> Self {
        Design {
            fitted: Vec::new(),
            noise_levels: vec![0.02, 0.05, 0.10],
            realizations: 100,
            seed: 2019,
            jacobians: vec![JacobianKind::Ad],
            noise: Noise::Additive,
            start_factors: (0.5, 1.5),
            threads: None,
            lm_variant: LmVariant::Scaled,
            shard: Shard::WHOLE,
        }
    }
}

/// Where a study task failed.
///
/// ```
/// use neolung::fit::study::Stage;
/// assert_eq!(serde_json::to_string(&Stage::PseudoData).unwrap(), "\"pseudo-data\"");
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stage {
    /// Making the pseudo-data.
    PseudoData,
    /// The fit.
    Fit,
}

/// Which [`FitError`] a failure was.
///
/// ```
/// use neolung::fit::study::FailureKind;
/// assert_eq!(serde_json::to_string(&FailureKind::Solve).unwrap(), "\"solve\"");
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FailureKind {
    /// [`FitError::Invalid`].
    Invalid,
    /// [`FitError::Lm`].
    Lm,
    /// [`FitError::Model`].
    Model,
    /// [`FitError::Solve`].
    Solve,
    /// [`FitError::Sens`].
    Sens,
}

/// A failed fit as a record keeps it: where, which kind of error, and its message.
///
/// ```
/// use neolung::fit::FitError;
/// use neolung::fit::study::{Failure, FailureKind, Stage};
/// let f = Failure::new(Stage::Fit, &FitError::Invalid("no parameters to fit".into()));
/// assert_eq!((f.stage, f.kind), (Stage::Fit, FailureKind::Invalid));
/// assert_eq!(f.to_string(), "no parameters to fit");
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, thiserror::Error)]
#[error("{message}")]
pub struct Failure {
    /// Where it failed.
    pub stage: Stage,
    /// The kind of error.
    pub kind: FailureKind,
    /// The error's message.
    pub message: String,
}

impl Failure {
    /// The record of `error`, raised at `stage`.
    ///
    /// ```
    /// use neolung::fit::FitError;
    /// use neolung::fit::study::{Failure, FailureKind, Stage};
    /// let f = Failure::new(Stage::PseudoData, &FitError::Invalid("noise level -1 must be >= 0".into()));
    /// assert_eq!((f.stage, f.kind, f.message.as_str()), (Stage::PseudoData, FailureKind::Invalid, "noise level -1 must be >= 0"));
    /// ```
    pub fn new(stage: Stage, error: &FitError) -> Failure {
        Failure {
            stage,
            kind: Self::kind_of(error),
            message: error.to_string(),
        }
    }

    /// The kind of `error` (a joint fit's failure: the kind of what failed in its condition).
    fn kind_of(error: &FitError) -> FailureKind {
        match error {
            FitError::Invalid(_)
            | FitError::Data(_)
            | FitError::Detect(_)
            | FitError::Exclude(_)
            | FitError::Breathing(_)
            | FitError::BreathsFound(_)
            | FitError::Memory { .. } => FailureKind::Invalid,
            FitError::Lm(_) => FailureKind::Lm,
            FitError::Model(_) => FailureKind::Model,
            FitError::Solve(_) => FailureKind::Solve,
            FitError::Sens(_) => FailureKind::Sens,
            FitError::Condition { source, .. } => Self::kind_of(source),
        }
    }
}

/// One fit of a study.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::JacobianKind;
/// use neolung::fit::study::{Case, Design, run};
/// let case = Case { scenario: 'a', stream: 0, model: Decay, times: vec![0.0, 0.5, 1.0, 1.5],
///     window: (0.5, 2.0), solver: Default::default() };
/// let mut design = Design::default();
/// design.fitted = vec![0];
/// design.noise_levels = vec![0.05];
/// design.realizations = 1;
/// design.jacobians = vec![JacobianKind::Ad, JacobianKind::Fd];
/// let r = run(&design, &[case], &|_| {}).unwrap();
/// let (ad, fd) = (&r.fits[0], &r.fits[1]);
/// assert_eq!(ad.cost_true, fd.cost_true); // same data for both
/// assert_eq!(ad.result.as_ref().unwrap().params[0].start, fd.result.as_ref().unwrap().params[0].start);
/// ```
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FitRecord<S> {
    /// The case.
    pub scenario: S,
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
    pub result: Result<FitResult, Failure>,
}

/// Mean and SD of the estimates and the fit statistics of one (case, noise, Jacobian) cell.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::study::{Case, Design, run};
/// let cases = [Case { scenario: 1u8, stream: 0, model: Decay, times: vec![0.0, 0.5, 1.0, 1.5],
///     window: (0.5, 2.0), solver: Default::default() }];
/// let mut design = Design::default();
/// design.fitted = vec![0];
/// design.noise_levels = vec![0.02];
/// design.realizations = 3;
/// let row = &run(&design, &cases, &|_| {}).unwrap().summary[0];
/// assert_eq!((row.scenario, row.fits, row.truth.as_slice()), (1, 3, &[2.0][..]));
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct SummaryRow<S> {
    /// The case.
    pub scenario: S,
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
    pub params: Vec<String>,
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
/// # use neolung::doc_models::Decay;
/// use neolung::fit::study::{Case, Design, run};
/// let cases = [Case { scenario: (), stream: 0, model: Decay, times: vec![0.0, 0.5, 1.0, 1.5],
///     window: (0.5, 2.0), solver: Default::default() }];
/// let mut design = Design::default();
/// design.fitted = vec![0];
/// design.noise_levels = vec![0.02, 0.05];
/// design.realizations = 2;
/// let r = run(&design, &cases, &|_| {}).unwrap();
/// assert!(r.complete);
/// assert_eq!((r.fits.len(), r.summary.len()), (4, 2));
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct StudyResult<S> {
    /// Every fit, in (case, noise, realization, Jacobian) order.
    pub fits: Vec<FitRecord<S>>,
    /// One row per (case, noise, Jacobian).
    pub summary: Vec<SummaryRow<S>>,
    /// Whether every fit ran (false after an interruption).
    pub complete: bool,
    /// Wall time (s).
    pub wall_seconds: f64,
}

/// A study that could not start.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::study::{Case, Design, StudyError, run};
/// let cases = [Case { scenario: (), stream: 0, model: Decay, times: vec![0.0, 1.0],
///     window: (0.0, 2.0), solver: Default::default() }];
/// let mut design = Design::default();
/// design.fitted = vec![0];
/// design.start_factors = (1.5, 0.5);
/// assert!(matches!(run(&design, &cases, &|_| {}), Err(StudyError::Invalid(_))));
/// ```
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StudyError {
    /// The worker threads could not be started.
    #[error("cannot start {threads} threads: {source}")]
    Threads {
        /// Threads asked for.
        threads: usize,
        /// Why.
        source: rayon::ThreadPoolBuildError,
    },
    /// The design cannot be run.
    #[error("{0}")]
    Invalid(String),
    /// The model refused a name or a value of the design.
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
}

/// The stream of one (case, noise level, realization).
fn stream_id(case: u16, noise: usize, realization: usize) -> u64 {
    (u64::from(case) << 48) | ((noise as u64) << 32) | realization as u64
}

/// One (case, noise level, realization) of the study.
struct Task<'a, S, M> {
    case: &'a Case<S, M>,
    /// The case's noise-free solves, shared by all its tasks.
    truth: &'a OnceLock<Truth>,
    noise_index: usize,
    level: f64,
    realization: usize,
}

/// What every data set of one case shares: the model at its true values, solved once for the
/// pseudo-data and once on the data's times for the cost at the truth (the fit's solver).
struct Truth {
    clean: Result<Observations, FitError>,
    predicted: Result<Vec<Vec<f64>>, FitError>,
}

impl Truth {
    fn of<S, M: ParametricModel<N>, const N: usize>(design: &Design, case: &Case<S, M>) -> Self {
        let m = &case.model;
        let clean = clean_data(m, &case.times, case.window, &case.solver);
        let solver = task_spec(design, m, JacobianKind::Ad).estimation.integrator;
        let predicted = clean.as_ref().map_err(Clone::clone).and_then(|c| {
            let sol = solve(m, &m.parameter_values(), &c.t, &solver)?;
            Ok(sol.observables)
        });
        Truth { clean, predicted }
    }
}

/// The fit of a task before its start and bounds are set: the same for every task but the
/// Jacobian kind.
fn task_spec<M: ParametricModel<N>, const N: usize>(
    design: &Design,
    m: &M,
    jacobian: JacobianKind,
) -> FitSpec {
    let mut spec = FitSpec::new(m, &design.fitted, jacobian);
    spec.lm_variant = design.lm_variant;
    spec
}

fn tasks<'a, S, M>(
    design: &Design,
    cases: &'a [Case<S, M>],
    truths: &'a [OnceLock<Truth>],
) -> Vec<Task<'a, S, M>> {
    let mut out = Vec::new();
    for (case, truth) in cases.iter().zip(truths) {
        for (noise_index, &level) in design.noise_levels.iter().enumerate() {
            for realization in 0..design.realizations {
                out.push(Task {
                    case,
                    truth,
                    noise_index,
                    level,
                    realization,
                });
            }
        }
    }
    out
}

/// The fits of one task, one per Jacobian kind, on the same data and start.
fn one<S: Copy, M: ParametricModel<N>, const N: usize>(
    design: &Design,
    task: &Task<S, M>,
    factors: &Uniform<f64>,
) -> Vec<FitRecord<S>> {
    let (case, level) = (task.case, task.level);
    let stream = stream_id(case.stream, task.noise_index, task.realization);
    let mut g = rng(design.seed, stream);
    let m = &case.model;
    let truth = task.truth.get_or_init(|| Truth::of(design, case));
    let data = with_noise(&truth.clean, level, design.noise, &mut g);
    let factors: Vec<f64> = design
        .fitted
        .iter()
        .map(|_| factors.sample(&mut g))
        .collect();
    let record = |jacobian, cost_true, result| FitRecord {
        scenario: case.scenario,
        noise: level,
        realization: task.realization,
        jacobian,
        cost_true,
        result,
    };
    (design.jacobians.iter())
        .map(|&jac| {
            let mut spec = task_spec(design, m, jac);
            spec.start = (spec.truth.iter().zip(&factors))
                .map(|(v, f)| v * f)
                .collect();
            spec.set_bounds_from_start();
            match &data {
                Ok(obs) => record(
                    jac,
                    (truth.predicted.as_ref().ok())
                        .and_then(|p| cost_of_predictions(m, &spec, obs, p).ok()),
                    fit(m, &spec, obs).map_err(|e| Failure::new(Stage::Fit, &e)),
                ),
                Err(e) => record(jac, None, Err(Failure::new(Stage::PseudoData, e))),
            }
        })
        .collect()
}

/// Runs the study on `cases`; `finished` gets each task's records as it finishes.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::study::{Case, Design, run};
/// use std::sync::atomic::{AtomicUsize, Ordering};
/// let cases = [Case { scenario: (), stream: 0, model: Decay, times: vec![0.0, 0.5, 1.0, 1.5],
///     window: (0.5, 2.0), solver: Default::default() }];
/// let mut design = Design::default();
/// design.fitted = vec![0];
/// design.noise_levels = vec![0.02];
/// design.realizations = 4;
/// let done = AtomicUsize::new(0);
/// let r = run(&design, &cases, &|records| { done.fetch_add(records.len(), Ordering::Relaxed); }).unwrap();
/// assert_eq!((done.into_inner(), r.fits.len()), (4, 4));
/// ```
pub fn run<S, M, const N: usize>(
    design: &Design,
    cases: &[Case<S, M>],
    finished: &(dyn Fn(&[FitRecord<S>]) + Sync),
) -> Result<StudyResult<S>, StudyError>
where
    S: Copy + Eq + Hash + Send + Sync,
    M: ParametricModel<N>,
{
    run_resumable(design, cases, Vec::new(), &AtomicBool::new(false), finished)
}

/// [`run`], reusing the records of `done` (from an interrupted run of the same design and
/// cases) and starting no new task once `stop` is set.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::study::{Case, Design, run_resumable};
/// use std::sync::atomic::AtomicBool;
/// let case = Case { scenario: 0u8, stream: 0, model: Decay, times: vec![0.0, 0.5, 1.0, 1.5],
///     window: (0.5, 2.0), solver: Default::default() };
/// let mut design = Design::default();
/// design.fitted = vec![0];
/// design.noise_levels = vec![0.02];
/// design.realizations = 2;
/// let cases = [case];
/// let no = AtomicBool::new(false);
/// let first = run_resumable(&design, &cases, vec![], &no, &|_| {}).unwrap();
/// // Resuming from the first realization's records runs only the second.
/// let resumed = run_resumable(&design, &cases, first.fits[..1].to_vec(), &no, &|_| {}).unwrap();
/// assert!(resumed.complete);
/// assert_eq!(resumed.fits[1].cost_true, first.fits[1].cost_true);
/// ```
pub fn run_resumable<S, M, const N: usize>(
    design: &Design,
    cases: &[Case<S, M>],
    done: Vec<FitRecord<S>>,
    stop: &AtomicBool,
    finished: &(dyn Fn(&[FitRecord<S>]) + Sync),
) -> Result<StudyResult<S>, StudyError>
where
    S: Copy + Eq + Hash + Send + Sync,
    M: ParametricModel<N>,
{
    let start = Instant::now();
    let (a, b) = design.start_factors;
    let factors = Uniform::new(a, b).map_err(|_| {
        StudyError::Invalid(format!("start factors U({a}, {b}): need finite a < b"))
    })?;
    let key = |s: S, level: f64, r: usize| (s, level.to_bits(), r);
    let mut reuse: HashMap<(S, u64, usize), Vec<FitRecord<S>>> = HashMap::new();
    for f in done {
        let k = key(f.scenario, f.noise, f.realization);
        reuse.entry(k).or_default().push(f);
    }
    let truths: Vec<OnceLock<Truth>> = cases.iter().map(|_| OnceLock::new()).collect();
    let tasks: Vec<Task<S, M>> = (tasks(design, cases, &truths).into_iter().enumerate())
        .filter(|(k, _)| design.shard.owns(*k))
        .map(|(_, t)| t)
        .collect();
    let work = || -> Vec<Option<Vec<FitRecord<S>>>> {
        tasks
            .par_iter()
            // One task per piece: rayon otherwise runs quarters of the list sequentially
            // unless stolen, and a thread ends up idle while the other finishes its quarter
            // (fits differ in cost by 14×).
            .with_max_len(1)
            .map(|t| {
                let (case, level) = (t.case, t.level);
                // Reused only when every Jacobian kind of this data set was journaled.
                let kept: Option<Vec<FitRecord<S>>> =
                    (reuse.get(&key(case.scenario, level, t.realization))).and_then(|records| {
                        (design.jacobians.iter())
                            .map(|j| records.iter().find(|f| f.jacobian == *j).cloned())
                            .collect()
                    });
                if kept.is_some() {
                    return kept;
                }
                if stop.load(Ordering::Relaxed) {
                    return None;
                }
                let out = one(design, t, &factors);
                finished(&out);
                Some(out)
            })
            .collect()
    };
    let per_task = match design.threads {
        Some(threads) => rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|source| StudyError::Threads { threads, source })?
            .install(work),
        None => work(),
    };
    let complete = per_task.iter().all(Option::is_some);
    let fits: Vec<FitRecord<S>> = per_task.into_iter().flatten().flatten().collect();
    let summary = summarize(design, cases, &fits);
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

/// Sample SD, NaN below two values.
fn sd(v: &[f64]) -> f64 {
    if v.len() < 2 {
        return f64::NAN;
    }
    let m = mean(v);
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

/// Mean and SD of each estimate per (case, noise, Jacobian), over the records given (e.g. a
/// subset read back from a journal).
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::study::{Case, Design, run, summarize};
/// let cases = [Case { scenario: (), stream: 0, model: Decay, times: vec![0.0, 0.5, 1.0, 1.5],
///     window: (0.5, 2.0), solver: Default::default() }];
/// let mut design = Design::default();
/// design.fitted = vec![0];
/// design.noise_levels = vec![0.02];
/// design.realizations = 2;
/// let r = run(&design, &cases, &|_| {}).unwrap();
/// let one = summarize(&design, &cases, &r.fits[..1]);
/// assert_eq!(one[0].fits, 1);
/// assert_eq!(one[0].mean[0], r.fits[0].result.as_ref().unwrap().params[0].estimate);
/// ```
pub fn summarize<S, M, const N: usize>(
    design: &Design,
    cases: &[Case<S, M>],
    fits: &[FitRecord<S>],
) -> Vec<SummaryRow<S>>
where
    S: Copy + Eq,
    M: ParametricModel<N>,
{
    let mut rows = Vec::new();
    for case in cases {
        let (names, values) = (case.model.parameter_names(), case.model.parameter_values());
        let (params, truth) = (pick(&design.fitted, &names), pick(&design.fitted, &values));
        for &level in &design.noise_levels {
            for &jac in &design.jacobians {
                let cell: Vec<&FitRecord<S>> = (fits.iter())
                    .filter(|f| f.scenario == case.scenario && f.noise == level)
                    .filter(|f| f.jacobian == jac)
                    .collect();
                rows.push(summary_row(
                    cell,
                    &params,
                    &truth,
                    (case.scenario, level, jac),
                ));
            }
        }
    }
    rows
}

/// The entries of `v` at `positions`.
fn pick<T: Clone>(positions: &[usize], v: &[T]) -> Vec<T> {
    positions
        .iter()
        .filter_map(|&i| v.get(i).cloned())
        .collect()
}

fn summary_row<S>(
    cell: Vec<&FitRecord<S>>,
    params: &[String],
    truth: &[f64],
    (scenario, noise, jacobian): (S, f64, JacobianKind),
) -> SummaryRow<S> {
    let ok: Vec<&FitResult> = cell.iter().filter_map(|f| f.result.as_ref().ok()).collect();
    let est = |k: usize| -> Vec<f64> {
        (ok.iter())
            .filter_map(|r| r.params.get(k).map(|p| p.estimate))
            .collect()
    };
    let of = |f: &dyn Fn(&FitResult) -> f64| mean(&ok.iter().map(|r| f(r)).collect::<Vec<_>>());
    let rel = |k: usize, t: f64| {
        mean(
            &est(k)
                .iter()
                .map(|x| ((x - t) / t).abs())
                .collect::<Vec<_>>(),
        )
    };
    SummaryRow {
        scenario,
        noise,
        jacobian,
        fits: cell.len(),
        converged: ok.iter().filter(|r| r.converged).count(),
        failures: cell.len() - ok.len(),
        params: params.to_vec(),
        truth: truth.to_vec(),
        mean: (0..params.len()).map(|k| mean(&est(k))).collect(),
        sd: (0..params.len()).map(|k| sd(&est(k))).collect(),
        mean_rel_error: truth.iter().enumerate().map(|(k, &t)| rel(k, t)).collect(),
        mean_iterations: of(&|r| r.iterations as f64),
        mean_cost: of(&|r| r.cost),
        mean_cost_true: mean(&cell.iter().filter_map(|f| f.cost_true).collect::<Vec<_>>()),
        mean_wall_seconds: of(&|r| r.wall_seconds),
    }
}
