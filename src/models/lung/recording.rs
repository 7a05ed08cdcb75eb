//! Fitting breathing as it is recorded: breaths found in the flow (or marked by the user), one
//! amplitude and one onset per breath, the inspiratory fraction and the shared mechanics fitted
//! together with the exact Jacobian; and recordings with a known truth to test it on.
//!
//! **How a recording that starts mid-breath is handled.** Only the samples from the first
//! breath onset to the last are fitted (whole breaths; the partial breaths at either end are
//! reported as `samples_unfitted`). The model starts from the static balance (exact, in the dual
//! numbers too) [`BreathingOptions::warmup`] durations of the first breath before its onset,
//! breathing like the first breath: the start's transient has decayed by then (to ≤ 5e-6 ml in
//! 3 breaths on the paper's scenarios), and the first breath's amplitude and timing set it.
//!
//! **Timing.** The muscle pressure starts before the flow turns positive. From the flow's upward
//! zero crossings the onsets are first placed one *lead* earlier, the lead being the model's own
//! (at its start values, breathing regularly at the median period); every onset is then a fitted
//! parameter, within ±25 % of its neighbouring breaths.
//!
//! ```no_run
//! use neolung::breathing::Waveform;
//! use neolung::breathing::generate::{Variability, variable};
//! use neolung::models::lung::recording::{BreathingOptions, Source, fit_recording, synthesize};
//! use neolung::models::lung::scenario::Scenario;
//! let s = Scenario::LowNone;
//! let pattern = variable(Waveform::Sine, 0.4, (-0.4, 10.0), &Variability::default(), &mut neolung::fit::rng(1, 0)).unwrap();
//! let rec = synthesize(s, &s.params(), &pattern, (0.0, 10.0), 0.01, 0.02, true, 7).unwrap();
//! let opts = BreathingOptions::new(Source::detect(), Waveform::Sine);
//! let fit = fit_recording(s, &s.params(), &rec, &opts).unwrap();
//! assert!(fit.result.converged);
//! ```
// Indices run over vectors this module sizes together: the fitted parameters (shared, φ, n + 1
// onsets, n amplitudes, in that order), the n + 1 onsets and the n breaths.
#![allow(clippy::indexing_slicing)]

use super::LungModel;
use super::PHI_INDEX;
use super::fitting::indices;
use super::params::{ParamId, ParamSet};
use super::scenario::Scenario;
use super::simulation::InitialPel;
use crate::breathing::detect::{self, DetectOptions};
use crate::breathing::file::Marked;
use crate::breathing::{MAX_BREATH, MIN_BREATH, Pattern, Waveform};
use crate::data::Recording;
use crate::fit::{self, FitError, FitResult, FitSpec, JacobianKind, Noise, Observations, Solver};
use crate::model::{ParametricModel, solve};
use crate::models::lung::model::{self as circuit, Algebraic, N_STATES};
use crate::ode::{Options, Stats};
use serde::Serialize;

/// The shared mechanics fitted by default: μ_est without A_mus (the amplitudes are per breath).
pub const SHARED: [ParamId; 5] = [
    ParamId::gamma,
    ParamId::k,
    ParamId::Rum,
    ParamId::Rumult,
    ParamId::dw,
];

/// Where the breaths come from.
///
/// ```
/// use neolung::breathing::{Pattern, Waveform};
/// use neolung::models::lung::recording::{BreathingOptions, Source, fit_recording, synthesize};
/// use neolung::models::lung::scenario::Scenario;
/// let s = Scenario::HighNone;
/// let onsets = vec![-0.3, 0.7, 1.8, 2.7, 3.9, 4.9, 6.0];
/// let p = Pattern::new(Waveform::Sine, onsets, vec![3.5, 3.3, 3.8, 3.4, 3.6, 3.5], 0.4).unwrap();
/// let rec = synthesize(s, &s.params(), &p, (0.0, 6.0), 0.01, 0.02, false, 1).unwrap();
/// let opts = BreathingOptions::new(Source::detect(), Waveform::Sine);
/// let fit = fit_recording(s, &s.params(), &rec, &opts).unwrap();
/// assert_eq!(fit.breathing.source, "detect");
/// ```
#[derive(Clone, Debug, PartialEq)]
pub enum Source {
    /// Found in the flow ([`detect::detect`]).
    Detect(DetectOptions),
    /// Marked by the user ([`Marked`]): muscle-pressure onsets, and amplitudes where given.
    Marked(Marked),
}

impl Source {
    /// Detection with the default settings.
    ///
    /// ```
    /// use neolung::models::lung::recording::Source;
    /// assert!(matches!(Source::detect(), Source::Detect(_)));
    /// ```
    pub fn detect() -> Source {
        Source::Detect(DetectOptions::default())
    }
}

/// How a recording's breathing is modelled and fitted.
///
/// ```
/// use neolung::breathing::{Pattern, Waveform};
/// use neolung::models::lung::recording::{BreathingOptions, Source, fit_recording, synthesize};
/// use neolung::models::lung::scenario::Scenario;
/// let s = Scenario::HighNone;
/// let onsets = vec![-0.3, 0.7, 1.8, 2.7, 3.9, 4.9, 6.0];
/// let p = Pattern::new(Waveform::Sine, onsets, vec![3.5, 3.3, 3.8, 3.4, 3.6, 3.5], 0.4).unwrap();
/// let rec = synthesize(s, &s.params(), &p, (0.0, 6.0), 0.01, 0.02, false, 1).unwrap();
/// let opts = BreathingOptions::new(Source::detect(), Waveform::Sine);
/// let fit = fit_recording(s, &s.params(), &rec, &opts).unwrap();
/// assert_eq!(fit.shared, opts.shared.len());
/// ```
#[derive(Clone, Debug)]
pub struct BreathingOptions {
    /// Where the breaths come from.
    pub source: Source,
    /// The muscle-pressure waveform.
    pub waveform: Waveform,
    /// A fixed inspiratory fraction; `None`: fitted from 0.4 (for the waveforms that use it).
    pub inspiratory_fraction: Option<f64>,
    /// The shared parameters fitted (default [`SHARED`]).
    pub shared: Vec<ParamId>,
    /// Breath durations of warm-up before the first onset.
    pub warmup: f64,
    /// The Jacobian.
    pub jacobian: JacobianKind,
    /// Integrator settings.
    pub solver: Options,
    /// The LM.
    pub method: Solver,
}

impl BreathingOptions {
    /// The defaults for `source` and `waveform`.
    ///
    /// ```
    /// use neolung::breathing::Waveform;
    /// use neolung::models::lung::recording::{BreathingOptions, SHARED, Source};
    /// let o = BreathingOptions::new(Source::detect(), Waveform::Sine);
    /// assert_eq!((o.shared.len(), o.warmup), (SHARED.len(), 3.0));
    /// ```
    pub fn new(source: Source, waveform: Waveform) -> Self {
        BreathingOptions {
            source,
            waveform,
            inspiratory_fraction: None,
            shared: SHARED.to_vec(),
            warmup: 3.0,
            jacobian: JacobianKind::Ad,
            solver: Options {
                sens_error_control: false,
                ..Options::default()
            },
            method: Solver::Scaled,
        }
    }

    /// Whether φ is fitted.
    fn fits_phi(&self) -> bool {
        self.waveform.uses_phi() && self.inspiratory_fraction.is_none()
    }
}

/// One fitted breath.
///
/// ```
/// use neolung::breathing::{Pattern, Waveform};
/// use neolung::models::lung::recording::{BreathingOptions, Source, fit_recording, synthesize};
/// use neolung::models::lung::scenario::Scenario;
/// let s = Scenario::HighNone;
/// let onsets = vec![-0.3, 0.7, 1.8, 2.7, 3.9, 4.9, 6.0];
/// let p = Pattern::new(Waveform::Sine, onsets, vec![3.5, 3.3, 3.8, 3.4, 3.6, 3.5], 0.4).unwrap();
/// let rec = synthesize(s, &s.params(), &p, (0.0, 6.0), 0.01, 0.02, false, 1).unwrap();
/// let opts = BreathingOptions::new(Source::detect(), Waveform::Sine);
/// let fit = fit_recording(s, &s.params(), &rec, &opts).unwrap();
/// let b = &fit.breathing.breaths[0];
/// assert!((b.onset - 0.7).abs() < 0.01 && (b.amplitude - 3.3).abs() < 0.2);
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct FittedBreath {
    /// The fitted muscle-pressure onset (s).
    pub onset: f64,
    /// Its standard error (s).
    pub onset_se: f64,
    /// The flow's upward zero crossing it was found from (s; `null` for marked breaths).
    pub flow_crossing: Option<f64>,
    /// Its duration, to the next fitted onset (s).
    pub duration: f64,
    /// The amplitude A_i (cmH2O; P_mus reaches −2A_i).
    pub amplitude: f64,
    /// Its standard error (cmH2O).
    pub amplitude_se: f64,
    /// The recorded tidal volume (ml, from the integrated flow).
    pub tidal_volume_ml: f64,
    /// Whether its tidal volume exceeds twice the median.
    pub sigh: bool,
}

/// The breathing part of a recording's fit.
///
/// ```
/// use neolung::breathing::{Pattern, Waveform};
/// use neolung::models::lung::recording::{BreathingOptions, Source, fit_recording, synthesize};
/// use neolung::models::lung::scenario::Scenario;
/// let s = Scenario::HighNone;
/// let onsets = vec![-0.3, 0.7, 1.8, 2.7, 3.9, 4.9, 6.0];
/// let p = Pattern::new(Waveform::Sine, onsets, vec![3.5, 3.3, 3.8, 3.4, 3.6, 3.5], 0.4).unwrap();
/// let rec = synthesize(s, &s.params(), &p, (0.0, 6.0), 0.01, 0.02, false, 1).unwrap();
/// let opts = BreathingOptions::new(Source::detect(), Waveform::Sine);
/// let fit = fit_recording(s, &s.params(), &rec, &opts).unwrap();
/// assert_eq!(fit.breathing.breaths.len(), 4); // the whole breaths in the recording
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct BreathingReport {
    /// `detect` or `file`.
    pub source: &'static str,
    /// The waveform.
    pub waveform: Waveform,
    /// φ (fixed or fitted).
    pub inspiratory_fraction: f64,
    /// Its standard error (`null` where fixed or unused).
    pub inspiratory_fraction_se: Option<f64>,
    /// How timing is refined.
    pub timing: &'static str,
    /// The initial lead of the onsets before the flow's crossings (s).
    pub initial_lead: f64,
    /// The fitted onsets' mean lead before the flow's crossings (s; `null` for marked breaths).
    pub mean_lead: Option<f64>,
    /// The fitted window (s): first onset to last.
    pub window: (f64, f64),
    /// Samples outside the fitted window.
    pub samples_unfitted: usize,
    /// The model's start (s).
    pub model_start: f64,
    /// The breaths.
    pub breaths: Vec<FittedBreath>,
}

/// A recording's fit: the LM result over every parameter, the breathing report, and what a
/// profile needs (model, specification, observations).
///
/// ```
/// use neolung::breathing::{Pattern, Waveform};
/// use neolung::models::lung::recording::{BreathingOptions, Source, fit_recording, synthesize};
/// use neolung::models::lung::scenario::Scenario;
/// let s = Scenario::HighNone;
/// let onsets = vec![-0.3, 0.7, 1.8, 2.7, 3.9, 4.9, 6.0];
/// let p = Pattern::new(Waveform::Sine, onsets, vec![3.5, 3.3, 3.8, 3.4, 3.6, 3.5], 0.4).unwrap();
/// let rec = synthesize(s, &s.params(), &p, (0.0, 6.0), 0.01, 0.02, false, 1).unwrap();
/// let opts = BreathingOptions::new(Source::detect(), Waveform::Sine);
/// let fit = fit_recording(s, &s.params(), &rec, &opts).unwrap();
/// assert_eq!(fit.result.params.len(), 5 + 5 + 4); // shared, onsets, amplitudes
/// ```
#[derive(Clone, Debug)]
pub struct RecordingFit {
    /// The fit of every parameter (shared first, then φ if fitted, onsets, amplitudes).
    pub result: FitResult,
    /// The breathing.
    pub breathing: BreathingReport,
    /// The model fitted.
    pub model: LungModel,
    /// Its specification.
    pub spec: FitSpec,
    /// The fitted samples.
    pub observations: Observations,
    /// How many leading entries of `result.params` are the shared parameters.
    pub shared: usize,
}

impl RecordingFit {
    /// The result restricted to the shared parameters: their estimates, correlations and
    /// warnings (the cost, σ and the rest over the whole fit).
    ///
    /// ```
    /// # use neolung::breathing::{Pattern, Waveform};
    /// # use neolung::models::lung::recording::{BreathingOptions, Source, fit_recording, synthesize};
    /// # use neolung::models::lung::scenario::Scenario;
    /// # let s = Scenario::HighNone;
    /// # let onsets = vec![-0.3, 0.7, 1.8, 2.7, 3.9, 4.9, 6.0];
    /// # let p = Pattern::new(Waveform::Sine, onsets, vec![3.5, 3.3, 3.8, 3.4, 3.6, 3.5], 0.4).unwrap();
    /// # let rec = synthesize(s, &s.params(), &p, (0.0, 6.0), 0.01, 0.02, false, 1).unwrap();
    /// # let opts = BreathingOptions::new(Source::detect(), Waveform::Sine);
    /// let fit = fit_recording(s, &s.params(), &rec, &opts).unwrap();
    /// let shared = fit.shared_result();
    /// assert_eq!(shared.params.len(), 5);
    /// assert_eq!(shared.correlation.len(), 5);
    /// ```
    pub fn shared_result(&self) -> FitResult {
        self.result.subset(&(0..self.shared).collect::<Vec<_>>())
    }
}

/// Breaths as a pattern's starting point: onsets, amplitudes, the flow crossings they came from.
#[derive(Clone, Debug)]
struct Initial {
    onsets: Vec<f64>,
    amplitudes: Vec<f64>,
    crossings: Option<Vec<f64>>,
    lead: f64,
}

/// Fits the breathing and shared mechanics of `scenario` (with `params`) to `rec`.
///
/// ```
/// use neolung::breathing::{Pattern, Waveform};
/// use neolung::models::lung::recording::{BreathingOptions, Source, fit_recording, synthesize};
/// use neolung::models::lung::scenario::Scenario;
/// let s = Scenario::HighNone;
/// let onsets = vec![-0.3, 0.7, 1.8, 2.7, 3.9, 4.9, 6.0];
/// let p = Pattern::new(Waveform::Sine, onsets, vec![3.5, 3.3, 3.8, 3.4, 3.6, 3.5], 0.4).unwrap();
/// let rec = synthesize(s, &s.params(), &p, (0.0, 6.0), 0.01, 0.02, false, 1).unwrap();
/// let opts = BreathingOptions::new(Source::detect(), Waveform::Sine);
/// let fit = fit_recording(s, &s.params(), &rec, &opts).unwrap();
/// assert!(fit.result.converged && (fit.shared_result().sigma - 0.02).abs() < 0.004);
/// ```
pub fn fit_recording(
    scenario: Scenario,
    params: &ParamSet,
    rec: &Recording,
    opts: &BreathingOptions,
) -> Result<RecordingFit, FitError> {
    let prepared = prepare(scenario, params, rec, opts)?;
    let result = fit::fit(&prepared.model, &prepared.spec, &prepared.observations)?;
    let breathing = prepared.report(&result, rec);
    Ok(RecordingFit {
        breathing,
        shared: opts.shared.len(),
        result,
        model: prepared.model,
        spec: prepared.spec,
        observations: prepared.observations,
    })
}

/// A recording set up for a fit: the breathing model, what is fitted (`spec`: the shared
/// parameters first, then φ if fitted, the onsets and the amplitudes) and the fitted samples.
/// What [`fit_recording`] fits, and what a joint fit of several recordings fits together.
///
/// ```
/// use neolung::breathing::{Pattern, Waveform};
/// use neolung::models::lung::recording::{BreathingOptions, Source, prepare, synthesize};
/// use neolung::models::lung::scenario::Scenario;
/// let s = Scenario::HighNone;
/// let onsets = vec![-0.3, 0.7, 1.8, 2.7, 3.9, 4.9, 6.0];
/// let p = Pattern::new(Waveform::Sine, onsets, vec![3.5, 3.3, 3.8, 3.4, 3.6, 3.5], 0.4).unwrap();
/// let rec = synthesize(s, &s.params(), &p, (0.0, 6.0), 0.01, 0.02, false, 1).unwrap();
/// let prepared = prepare(s, &s.params(), &rec, &BreathingOptions::new(Source::detect(), Waveform::Sine)).unwrap();
/// assert_eq!(prepared.spec.fitted.len(), 5 + 5 + 4); // shared, onsets, amplitudes
/// ```
#[derive(Clone, Debug)]
pub struct Prepared {
    /// The model breathing the breaths found.
    pub model: LungModel,
    /// What is fitted, from where, within which bounds.
    pub spec: FitSpec,
    /// The fitted samples (first onset to last).
    pub observations: Observations,
    options: BreathingOptions,
    init: Initial,
    window: (f64, f64),
}

impl Prepared {
    /// The breathing report of `result`, a fit of [`Prepared::spec`] (its parameters in that
    /// order), on `rec`.
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::models::lung::recording::{BreathingOptions, Source, prepare, synthesize};
    /// use neolung::models::lung::scenario::Scenario;
    /// let s = Scenario::HighNone;
    /// let onsets = vec![-0.3, 0.7, 1.8, 2.7, 3.9, 4.9, 6.0];
    /// let p = Pattern::new(Waveform::Sine, onsets, vec![3.5, 3.3, 3.8, 3.4, 3.6, 3.5], 0.4).unwrap();
    /// let rec = synthesize(s, &s.params(), &p, (0.0, 6.0), 0.01, 0.02, false, 1).unwrap();
    /// let prepared = prepare(s, &s.params(), &rec, &BreathingOptions::new(Source::detect(), Waveform::Sine)).unwrap();
    /// let r = neolung::fit::fit(&prepared.model, &prepared.spec, &prepared.observations).unwrap();
    /// assert_eq!(prepared.report(&r, &rec).breaths.len(), 4);
    /// ```
    pub fn report(&self, result: &FitResult, rec: &Recording) -> BreathingReport {
        report(
            &self.model,
            &self.options,
            &self.init,
            result,
            rec,
            self.window,
            self.observations.t.len(),
        )
    }
}

/// Sets up the fit of the breathing and shared mechanics of `scenario` (with `params`) to `rec`
/// (see [`Prepared`]).
///
/// ```
/// use neolung::breathing::{Pattern, Waveform};
/// use neolung::models::lung::recording::{BreathingOptions, Source, prepare, synthesize};
/// use neolung::models::lung::scenario::Scenario;
/// let s = Scenario::HighNone;
/// let p = Pattern::regular(Waveform::Sine, 1.0, 3.5, 7, 0.4).unwrap();
/// let rec = synthesize(s, &s.params(), &p, (0.5, 6.0), 0.01, 0.0, false, 1).unwrap();
/// let prepared = prepare(s, &s.params(), &rec, &BreathingOptions::new(Source::detect(), Waveform::Sine)).unwrap();
/// assert_eq!(prepared.observations.y.len(), 2); // flow and P_pl: no volume recorded
/// ```
pub fn prepare(
    scenario: Scenario,
    params: &ParamSet,
    rec: &Recording,
    opts: &BreathingOptions,
) -> Result<Prepared, FitError> {
    let invalid = |e: String| FitError::Invalid(e);
    if let Some(phi) = opts.inspiratory_fraction {
        Pattern::regular(opts.waveform, 1.0, 1.0, 1, phi).map_err(|e| invalid(e.to_string()))?;
    }
    let phi0 = opts.inspiratory_fraction.unwrap_or(0.4);
    let base = LungModel::resolve(scenario, params, InitialPel::Published)
        .map_err(|e| invalid(e.to_string()))?;
    let init = initial_breaths(&base, rec, opts, phi0)?;
    let pattern = Pattern::new(
        opts.waveform,
        init.onsets.clone(),
        init.amplitudes.clone(),
        phi0,
    )
    .map_err(|e| invalid(format!("the breaths found: {e}")))?;
    let mut model = base.with_breathing(pattern, opts.warmup);
    if rec.volume.is_some() {
        model = model.with_relative_volume();
    }
    let (first, last) = (init.onsets[0], init.onsets[init.onsets.len() - 1]);
    let data = rec
        .window(
            "recording",
            (first, last),
            crate::data::Needs {
                samples: 1,
                span: 0.0,
            },
        )
        .map_err(|e| invalid(e.to_string()))?;
    let spec = specification(&model, opts, &init)?;
    Ok(Prepared {
        model,
        spec,
        observations: data.observations(),
        options: opts.clone(),
        init,
        window: (first, last),
    })
}

/// The breaths' starting values: onsets one lead before the detected crossings (or as marked),
/// amplitudes scaled from A_mus by each breath's tidal volume over the model's.
fn initial_breaths(
    base: &LungModel,
    rec: &Recording,
    opts: &BreathingOptions,
    phi: f64,
) -> Result<Initial, FitError> {
    let invalid = |e: String| FitError::Invalid(e);
    let (marks, crossings) = match &opts.source {
        Source::Detect(d) => {
            let found = detect::detect(&rec.t, &rec.vdot, d).map_err(|e| invalid(e.to_string()))?;
            (None, Some(found.crossings))
        }
        Source::Marked(m) => (Some(m), None),
    };
    let times = crossings
        .as_deref()
        .or(marks.map(|m| m.onsets.as_slice()))
        .unwrap_or(&[]);
    let periods: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    if let Some((i, d)) = periods
        .iter()
        .enumerate()
        .find(|(_, d)| !(MIN_BREATH..=MAX_BREATH).contains(*d))
    {
        return Err(invalid(format!(
            "the breath found at t = {:.3} s lasts {d:.3} s, outside {MIN_BREATH} … {MAX_BREATH} s",
            times[i]
        )));
    }
    let mut sorted = periods.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(1.0);
    let (lead, model_tv) = model_lead(base, opts, phi, median)?;
    let onsets: Vec<f64> = match &crossings {
        Some(c) => c.iter().map(|t| t - lead).collect(),
        None => times.to_vec(),
    };
    let amus = base.params().get(ParamId::Amus);
    let volumes = detect::tidal_volumes(&rec.t, &rec.vdot, times);
    let amplitudes = match marks.and_then(|m| m.amplitudes.as_ref()) {
        Some(a) => a.iter().take(onsets.len() - 1).copied().collect(),
        None => (volumes.iter())
            .map(|v| (amus * v / model_tv).clamp(0.2 * amus, 5.0 * amus))
            .collect(),
    };
    Ok(Initial {
        onsets,
        amplitudes,
        crossings,
        lead,
    })
}

/// The model's own lead of the muscle onset before the flow's upward crossing, and its tidal
/// volume, breathing regularly at `period` with A_mus (breath 4 after a 3-breath warm-up).
fn model_lead(
    base: &LungModel,
    opts: &BreathingOptions,
    phi: f64,
    period: f64,
) -> Result<(f64, f64), FitError> {
    let invalid = |e: String| FitError::Invalid(e);
    let amus = base.params().get(ParamId::Amus);
    let pattern = Pattern::regular(opts.waveform, period, amus, 6, phi)
        .map_err(|e| invalid(e.to_string()))?;
    let m = base
        .clone()
        .with_breathing(pattern, 3.0)
        .with_relative_volume();
    let dt = period / 400.0;
    let times: Vec<f64> = (0..=400).map(|i| 4.0 * period + dt * i as f64).collect();
    let sol = solve(&m, &m.parameter_values(), &times, &opts.solver)?;
    let (flow, volume) = (&sol.observables[0], &sol.observables[2]);
    let crossing = (times.windows(2).zip(flow.windows(2)))
        .find(|(_, f)| f[0] <= 0.0 && f[1] > 0.0)
        .map(|(t, f)| t[0] + (t[1] - t[0]) * (-f[0]) / (f[1] - f[0]))
        .unwrap_or(4.0 * period);
    let (lo, hi) = volume
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(*v), b.max(*v))
        });
    Ok((crossing - 4.0 * period, (hi - lo).max(1e-6)))
}

/// What is fitted, from where, within which bounds.
fn specification(
    model: &LungModel,
    opts: &BreathingOptions,
    init: &Initial,
) -> Result<FitSpec, FitError> {
    let n = init.amplitudes.len();
    let mut fitted = indices(&opts.shared);
    if opts.fits_phi() {
        fitted.push(PHI_INDEX);
    }
    fitted.extend((0..=n).map(|i| model.onset_index(i)));
    fitted.extend((0..n).map(|i| model.amplitude_index(i)));
    let mut spec = FitSpec::new(model, &fitted, opts.jacobian);
    spec.truth_known = false;
    spec.solver = opts.solver.clone();
    spec.method = opts.method;
    spec.set_bounds_from_start();
    let shared = opts.shared.len();
    let durations: Vec<f64> = init.onsets.windows(2).map(|w| w[1] - w[0]).collect();
    for (k, &position) in fitted.iter().enumerate().skip(shared) {
        let start = spec.start[k];
        let (lo, hi) = if position == PHI_INDEX {
            (0.15, 0.85)
        } else if position < model.amplitude_index(0) {
            let i = position - model.onset_index(0);
            let near = [
                i.checked_sub(1).and_then(|j| durations.get(j)),
                durations.get(i),
            ];
            let shortest = near
                .into_iter()
                .flatten()
                .fold(f64::INFINITY, |a, &b| a.min(b));
            (start - 0.25 * shortest, start + 0.25 * shortest)
        } else {
            (0.25 * start, 4.0 * start)
        };
        spec.lower[k] = lo;
        spec.upper[k] = hi;
    }
    Ok(spec)
}

/// The breathing report of a fit.
fn report(
    model: &LungModel,
    opts: &BreathingOptions,
    init: &Initial,
    r: &FitResult,
    rec: &Recording,
    window: (f64, f64),
    fitted_samples: usize,
) -> BreathingReport {
    let n = init.amplitudes.len();
    let shared = opts.shared.len();
    let phi_slot = opts.fits_phi().then_some(shared);
    let first_onset = shared + usize::from(opts.fits_phi());
    let b = model.breathing();
    let onset = |i: usize| {
        let p = &r.params[first_onset + i];
        (
            b.map_or(f64::NAN, |b| b.onset_of(i, p.estimate)),
            p.std_error,
        )
    };
    let onsets: Vec<(f64, f64)> = (0..=n).map(onset).collect();
    let times: Vec<f64> = onsets.iter().map(|o| o.0).collect();
    let volumes = detect::tidal_volumes(&rec.t, &rec.vdot, &times);
    let mut sorted = volumes.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
    let breaths = (0..n)
        .map(|i| {
            let a = &r.params[first_onset + n + 1 + i];
            FittedBreath {
                onset: onsets[i].0,
                onset_se: onsets[i].1,
                flow_crossing: init.crossings.as_ref().map(|c| c[i]),
                duration: onsets[i + 1].0 - onsets[i].0,
                amplitude: a.estimate,
                amplitude_se: a.std_error,
                tidal_volume_ml: volumes[i],
                sigh: volumes[i] > 2.0 * median,
            }
        })
        .collect();
    let mean_lead = init
        .crossings
        .as_ref()
        .map(|c| (c.iter().zip(&times)).map(|(c, t)| c - t).sum::<f64>() / c.len().max(1) as f64);
    BreathingReport {
        source: match opts.source {
            Source::Detect(_) => "detect",
            Source::Marked(_) => "file",
        },
        waveform: opts.waveform,
        inspiratory_fraction: phi_slot.map_or(opts.inspiratory_fraction.unwrap_or(0.4), |k| {
            r.params[k].estimate
        }),
        inspiratory_fraction_se: phi_slot.map(|k| r.params[k].std_error),
        timing: "per-breath onsets",
        initial_lead: init.lead,
        mean_lead,
        window,
        samples_unfitted: rec.t.len() - fitted_samples,
        model_start: b.map_or(0.0, |b| b.start()),
        breaths,
    }
}

/// A recording made by the model with a known truth: `scenario` with `params` breathing
/// `pattern`, sampled every `dt` on `[from, to)`, with additive Gaussian noise of `level` ×
/// max |series| on each series, flow, P_pl and (if `volume`) the volume relative to FRC.
///
/// ```
/// use neolung::breathing::{Pattern, Waveform};
/// use neolung::models::lung::recording::synthesize;
/// use neolung::models::lung::scenario::Scenario;
/// let s = Scenario::HighNone;
/// let p = Pattern::regular(Waveform::Sine, 1.0, 3.5, 4, 0.4).unwrap();
/// let r = synthesize(s, &s.params(), &p, (0.5, 3.5), 0.01, 0.0, true, 1).unwrap();
/// assert_eq!((r.t.len(), r.volume.as_ref().unwrap().len()), (300, 300));
/// ```
#[allow(clippy::too_many_arguments)]
pub fn synthesize(
    scenario: Scenario,
    params: &ParamSet,
    pattern: &Pattern,
    (from, to): (f64, f64),
    dt: f64,
    level: f64,
    volume: bool,
    seed: u64,
) -> Result<Recording, FitError> {
    if !(dt.is_finite() && dt > 0.0 && from.is_finite() && to > from) {
        return Err(FitError::Invalid(format!(
            "sampling every {dt} s on [{from}, {to}) is not a grid"
        )));
    }
    let mut model = LungModel::resolve(scenario, params, InitialPel::Published)
        .map_err(|e| FitError::Invalid(e.to_string()))?
        .with_breathing(pattern.clone(), 3.0);
    if volume {
        model = model.with_relative_volume();
    }
    let count = ((to - from) / dt - 1e-9).ceil() as usize;
    let times: Vec<f64> = (0..count).map(|i| from + dt * i as f64).collect();
    let clean = fit::clean_data(&model, &times, (from - 1.0, to), &Options::default())?;
    let noisy = fit::add_noise(&clean, level, Noise::Additive, &mut fit::rng(seed, 0))?;
    Ok(Recording::from_observations(noisy))
}

/// A simulation of a breathing pattern: states and algebraic outputs at the output times.
///
/// ```
/// use neolung::breathing::{Pattern, Waveform};
/// use neolung::models::lung::recording::simulate_pattern;
/// use neolung::models::lung::scenario::Scenario;
/// let s = Scenario::HighNone;
/// let p = Pattern::regular(Waveform::Sine, 1.0, 3.5, 3, 0.4).unwrap();
/// let sim = simulate_pattern(s, &s.params(), &p, &[1.0, 2.0], &Default::default()).unwrap();
/// assert_eq!((sim.t.len(), sim.states.len(), sim.outputs.len()), (2, 2, 2));
/// ```
#[derive(Clone, Debug)]
pub struct PatternSimulation {
    /// Output times (s).
    pub t: Vec<f64>,
    /// States `[V̇, V_c, P_el, P_ve]`.
    pub states: Vec<[f64; N_STATES]>,
    /// Algebraic outputs.
    pub outputs: Vec<Algebraic<f64>>,
    /// FRC (ml): V_A at the static balance.
    pub frc_ml: f64,
    /// Where the model started (s): the static balance there.
    pub start: f64,
    /// Integrator work.
    pub stats: Stats,
}

/// `scenario` with `params` breathing `pattern` from the static balance `warmup` first-breath
/// durations before its first onset (or at the first output time, if earlier), at `times`.
///
/// ```
/// use neolung::breathing::{Pattern, Waveform};
/// use neolung::models::lung::recording::simulate_pattern;
/// use neolung::models::lung::scenario::Scenario;
/// use neolung::ode::Options;
/// let s = Scenario::LowNone;
/// let p = Pattern::regular(Waveform::ParabolicExponential, 0.9, 3.5, 4, 0.35).unwrap();
/// let sim = simulate_pattern(s, &s.params(), &p, &[0.0, 0.5, 1.0], &Options::default()).unwrap();
/// assert!(sim.outputs[1].pmus < 0.0 && sim.start < 0.0);
/// ```
pub fn simulate_pattern(
    scenario: Scenario,
    params: &ParamSet,
    pattern: &Pattern,
    times: &[f64],
    opts: &Options,
) -> Result<PatternSimulation, FitError> {
    let model = LungModel::resolve(scenario, params, InitialPel::Published)
        .map_err(|e| FitError::Invalid(e.to_string()))?
        .with_breathing(pattern.clone(), 3.0)
        .starting_by(times.first().copied().unwrap_or(0.0));
    let values = model.parameter_values();
    let sol = solve(&model, &values, times, opts)?;
    let c = model.constants(&values)?;
    let frc = circuit::frc(&c.model).map_err(|e| FitError::Invalid(e.to_string()))?;
    let drive = crate::breathing::Drive::from_pattern(pattern);
    let outputs = (sol.t.iter().zip(&sol.states))
        .map(|(&t, y)| {
            circuit::evaluate_given_pmus(&c.model, drive.pressure(t), y)
                .map(|(_, alg)| alg)
                .map_err(|e| FitError::Invalid(format!("output at t = {t}: {e}")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(PatternSimulation {
        start: model.start_time(),
        t: sol.t,
        states: sol.states,
        outputs,
        frc_ml: frc.frc_ml,
        stats: sol.stats,
    })
}

/// Where a simulated breathing pattern comes from (`simulate --breathing`).
///
/// ```
/// use neolung::models::lung::recording::PatternSource;
/// assert_eq!(PatternSource::Regular, PatternSource::Regular);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub enum PatternSource {
    /// The paper's: every breath of period 60/RR and amplitude A_mus.
    Regular,
    /// Breath-to-breath variability and sighs ([`generate::variable`]), starting anywhere in a
    /// breath.
    ///
    /// [`generate::variable`]: crate::breathing::generate::variable
    Variable(crate::breathing::generate::Variability),
    /// Marked breaths: onsets, and amplitudes where given (else A_mus).
    Marked(Marked),
}

/// The breathing pattern of `source` over the output times `span` (s) for a scenario's `params`
/// (its RR and A_mus set the mean period and amplitude), with `waveform` and inspiratory
/// fraction `phi`; `seed` fixes a variable pattern's draws (and its starting phase).
///
/// ```
/// use neolung::breathing::Waveform;
/// use neolung::breathing::generate::Variability;
/// use neolung::models::lung::recording::{PatternSource, pattern};
/// use neolung::models::lung::scenario::Scenario;
/// let p = Scenario::LowNone.params();
/// let regular = pattern(&PatternSource::Regular, Waveform::Sine, 0.4, &p, (0.0, 5.0), 1).unwrap();
/// assert_eq!(regular.breaths(), 6); // ⌈5 s / 1 s⌉ + 1
/// let v = PatternSource::Variable(Variability::default());
/// let a = pattern(&v, Waveform::Sine, 0.4, &p, (0.0, 30.0), 7).unwrap();
/// assert_eq!(a.onsets(), pattern(&v, Waveform::Sine, 0.4, &p, (0.0, 30.0), 7).unwrap().onsets());
/// assert!(a.onsets()[0] <= 0.0);
/// ```
pub fn pattern(
    source: &PatternSource,
    waveform: Waveform,
    phi: f64,
    params: &ParamSet,
    (t0, t1): (f64, f64),
    seed: u64,
) -> Result<Pattern, crate::breathing::BreathingError> {
    use rand::RngExt as _;
    let period = 60.0 / params.get(ParamId::RR);
    let amus = params.get(ParamId::Amus);
    match source {
        PatternSource::Regular => {
            let n = ((t1 - t0) / period).ceil() as usize + 1;
            Pattern::regular(waveform, period, amus, n, phi)
        }
        PatternSource::Variable(variability) => {
            // A recording starts anywhere in a breath.
            let phase: f64 = fit::rng(seed, 1).random();
            let v = crate::breathing::generate::Variability {
                mean_period: period,
                amplitude: amus,
                ..variability.clone()
            };
            let span = (t0 - phase * period, t1);
            crate::breathing::generate::variable(waveform, phi, span, &v, &mut fit::rng(seed, 0))
        }
        PatternSource::Marked(m) => {
            let n = m.onsets.len().saturating_sub(1);
            let amps =
                (m.amplitudes.clone()).map_or(vec![amus; n], |a| a.into_iter().take(n).collect());
            Pattern::new(waveform, m.onsets.clone(), amps, phi)
        }
    }
}
