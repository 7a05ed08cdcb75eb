//! Fitting breathing as it is recorded, for any model with a muscle drive ([`Breathable`]):
//! breaths found in the flow (or marked by the user), one amplitude and one onset per breath,
//! the inspiratory fraction and the shared mechanics fitted together with the exact Jacobian;
//! and recordings with a known truth to test it on. The model fits the recorded signals it
//! observes ([`Catalogued::RECORDABLE`]): the lung and foster flow, P_pl and the volume, taa
//! also the rib-cage and abdominal volumes of inductance plethysmography.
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
//! use neolung::models::catalogue::Catalogued;
//! use neolung::models::foster::Foster;
//! use neolung::models::recording::{BreathingOptions, Source, fit_recording, synthesize};
//! let m = Foster::scenario("treated-cpap6").unwrap();
//! let pattern = variable(Waveform::Sine, 0.4, (-0.4, 10.0), &Variability { amplitude: 1.85, ..Default::default() }, &mut neolung::fit::rng(1, 0)).unwrap();
//! let rec = synthesize(&m, &pattern, (0.0, 10.0), 0.01, 0.02, &["flow", "ppl", "volume"], 7).unwrap();
//! let opts = BreathingOptions::defaults::<Foster, 4>(Source::detect(), Waveform::Sine).unwrap();
//! let fit = fit_recording(&m, &rec, &opts).unwrap();
//! assert!(fit.result.converged);
//! ```
// Indices run over vectors this module sizes together: the fitted parameters (shared, φ, n + 1
// onsets, n amplitudes, in that order), the n + 1 onsets and the n breaths.
#![allow(clippy::indexing_slicing)]

use crate::breathing::detect::{self, DetectOptions};
use crate::breathing::file::Marked;
use crate::breathing::{MAX_BREATH, MIN_BREATH, Pattern, Waveform};
use crate::data::{Needs, Recording};
use crate::fit::{
    self, FitError, FitResult, FitSpec, JacobianKind, LmVariant, Noise, Observations,
};
use crate::model::{Dispatch, ModelError, Observing, ParametricModel, StateCount, solve};
use crate::models::breathed::{Breathable, Breathing};
use crate::models::catalogue::Catalogued;
use crate::ode::Options;
use serde::Serialize;

/// The model a recording is fitted with: `M` breathing the recording's breaths, observing the
/// signals recorded.
pub type RecordingModel<M, const N: usize> = Observing<<M as Breathable<N>>::Breathing>;

/// Where the breaths come from.
///
/// ```
/// use neolung::models::recording::Source;
/// assert!(matches!(Source::detect(), Source::Detect(_)));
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
    /// use neolung::models::recording::Source;
    /// assert!(matches!(Source::detect(), Source::Detect(_)));
    /// ```
    pub fn detect() -> Source {
        Source::Detect(DetectOptions::default())
    }
}

/// How a recording's breathing is modelled and fitted.
///
/// ```
/// use neolung::breathing::Waveform;
/// use neolung::models::recording::{BreathingOptions, Source};
/// let o = BreathingOptions::new(Source::detect(), Waveform::Sine, vec![2, 7]);
/// assert_eq!((o.shared.len(), o.warmup), (2, 3.0));
/// ```
#[derive(Clone, Debug)]
#[non_exhaustive]
pub struct BreathingOptions {
    /// Where the breaths come from.
    pub source: Source,
    /// The muscle-pressure waveform.
    pub waveform: Waveform,
    /// A fixed inspiratory fraction; `None`: fitted from 0.4 (for the waveforms that use it).
    pub inspiratory_fraction: Option<f64>,
    /// The shared parameters fitted: positions in the model's parameter vector (its table's).
    pub shared: Vec<usize>,
    /// Breath durations of warm-up before the first onset.
    pub warmup: f64,
    /// The Jacobian.
    pub jacobian: JacobianKind,
    /// Integrator settings.
    pub integrator: Options,
    /// The Levenberg–Marquardt variant.
    pub lm_variant: LmVariant,
}

impl BreathingOptions {
    /// The defaults for `source` and `waveform`, fitting the parameters at `shared`.
    ///
    /// ```
    /// use neolung::breathing::Waveform;
    /// use neolung::models::recording::{BreathingOptions, Source};
    /// let o = BreathingOptions::new(Source::detect(), Waveform::Sine, vec![1]);
    /// assert!(!o.integrator.sens_error_control);
    /// ```
    pub fn new(source: Source, waveform: Waveform, shared: Vec<usize>) -> Self {
        BreathingOptions {
            source,
            waveform,
            inspiratory_fraction: None,
            shared,
            warmup: 3.0,
            jacobian: JacobianKind::Ad,
            integrator: Options {
                sens_error_control: false,
                ..Options::default()
            },
            lm_variant: LmVariant::Scaled,
        }
    }

    /// The defaults for model `M`: its shared mechanics ([`Catalogued::DESIGN_PARAMS`]);
    /// refused for a model without defaults, whose parameters are named.
    ///
    /// ```
    /// use neolung::breathing::Waveform;
    /// use neolung::models::foster::Foster;
    /// use neolung::models::recording::{BreathingOptions, Source};
    /// use neolung::models::taa::Taa;
    /// let o = BreathingOptions::defaults::<Foster, 4>(Source::detect(), Waveform::Sine).unwrap();
    /// assert_eq!(o.shared.len(), 7);
    /// assert!(BreathingOptions::defaults::<Taa, 5>(Source::detect(), Waveform::Sine).is_err());
    /// ```
    pub fn defaults<M: Catalogued<N>, const N: usize>(
        source: Source,
        waveform: Waveform,
    ) -> Result<Self, ModelError> {
        let Some((shared, _)) = M::DESIGN_PARAMS else {
            return Err(ModelError::Domain(format!(
                "model {} has no default parameters to fit breath by breath",
                M::NAME
            )));
        };
        let shared = (shared.iter())
            .map(|n| M::fittable(n))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(BreathingOptions::new(source, waveform, shared))
    }

    /// Whether φ is fitted.
    fn fits_phi(&self) -> bool {
        self.waveform.uses_phi() && self.inspiratory_fraction.is_none()
    }
}

/// One fitted breath.
///
/// ```
/// use neolung::models::recording::FittedBreath;
/// let b = FittedBreath { onset: 1.0, onset_se: 0.01, flow_crossing: None, duration: 1.0,
///     amplitude: 3.5, amplitude_se: 0.1, tidal_volume_ml: 6.0, sigh: false };
/// assert_eq!(serde_json::to_value(&b).unwrap()["amplitude"], 3.5);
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
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::lung::LungModel;
/// use neolung::models::recording::{BreathingOptions, Source, fit_recording, synthesize};
/// let m = LungModel::scenario("high-none").unwrap();
/// let onsets = vec![-0.3, 0.7, 1.8, 2.7, 3.9, 4.9, 6.0];
/// let p = Pattern::new(Waveform::Sine, onsets, vec![3.5, 3.3, 3.8, 3.4, 3.6, 3.5], 0.4).unwrap();
/// let rec = synthesize(&m, &p, (0.0, 6.0), 0.01, 0.02, &["flow", "ppl"], 1).unwrap();
/// let opts = BreathingOptions::defaults::<LungModel, 4>(Source::detect(), Waveform::Sine).unwrap();
/// let fit = fit_recording(&m, &rec, &opts).unwrap();
/// assert_eq!(fit.breathing.breaths.len(), 4); // the whole breaths in the recording
/// let b = &fit.breathing.breaths[0];
/// assert!((b.onset - 0.7).abs() < 0.01 && (b.amplitude - 3.3).abs() < 0.2);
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
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::lung::LungModel;
/// use neolung::models::recording::{BreathingOptions, Source, fit_recording, synthesize};
/// let m = LungModel::scenario("high-none").unwrap();
/// let onsets = vec![-0.3, 0.7, 1.8, 2.7, 3.9, 4.9, 6.0];
/// let p = Pattern::new(Waveform::Sine, onsets, vec![3.5, 3.3, 3.8, 3.4, 3.6, 3.5], 0.4).unwrap();
/// let rec = synthesize(&m, &p, (0.0, 6.0), 0.01, 0.02, &["flow", "ppl"], 1).unwrap();
/// let opts = BreathingOptions::defaults::<LungModel, 4>(Source::detect(), Waveform::Sine).unwrap();
/// let fit = fit_recording(&m, &rec, &opts).unwrap();
/// assert_eq!(fit.result.params.len(), 5 + 5 + 4); // shared, onsets, amplitudes
/// assert!(fit.result.converged && (fit.shared_result().sigma - 0.02).abs() < 0.004);
/// ```
#[derive(Clone, Debug)]
pub struct RecordingFit<Mo> {
    /// The fit of every parameter (shared first, then φ if fitted, onsets, amplitudes).
    pub result: FitResult,
    /// The breathing.
    pub breathing: BreathingReport,
    /// The model fitted.
    pub model: Mo,
    /// Its specification.
    pub spec: FitSpec,
    /// The fitted samples.
    pub observations: Observations,
    /// How many leading entries of `result.params` are the shared parameters.
    pub shared: usize,
    /// The recorded signals fitted (`flow` first), as files name them.
    pub signals: Vec<&'static str>,
}

impl<Mo> RecordingFit<Mo> {
    /// The result restricted to the shared parameters: their estimates, correlations and
    /// warnings (the cost, σ and the rest over the whole fit).
    ///
    /// ```
    /// # use neolung::breathing::{Pattern, Waveform};
    /// # use neolung::models::catalogue::Catalogued;
    /// # use neolung::models::lung::LungModel;
    /// # use neolung::models::recording::{BreathingOptions, Source, fit_recording, synthesize};
    /// # let m = LungModel::scenario("high-none").unwrap();
    /// # let onsets = vec![-0.3, 0.7, 1.8, 2.7, 3.9, 4.9, 6.0];
    /// # let p = Pattern::new(Waveform::Sine, onsets, vec![3.5, 3.3, 3.8, 3.4, 3.6, 3.5], 0.4).unwrap();
    /// # let rec = synthesize(&m, &p, (0.0, 6.0), 0.01, 0.02, &["flow", "ppl"], 1).unwrap();
    /// # let opts = BreathingOptions::defaults::<LungModel, 4>(Source::detect(), Waveform::Sine).unwrap();
    /// let fit = fit_recording(&m, &rec, &opts).unwrap();
    /// let shared = fit.shared_result();
    /// assert_eq!((shared.params.len(), shared.correlation.len()), (5, 5));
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

/// The shared parameters of a breath-by-breath fit of `M` (positions in its table): those of
/// `list`, else the model's design defaults. The drive's `Amus` and `RR` are refused: each
/// breath has its own amplitude and onset, fitted.
///
/// ```
/// use neolung::models::lung::LungModel;
/// use neolung::models::recording::shared_params;
/// use neolung::models::taa::Taa;
/// assert_eq!(shared_params::<LungModel, 4>(Some(&["k", "dw"])).unwrap(), [7, 23]);
/// assert!(shared_params::<LungModel, 4>(Some(&["Amus"])).is_err());
/// assert!(shared_params::<LungModel, 4>(Some(&["k", "k"])).is_err());
/// assert!(shared_params::<LungModel, 4>(Some(&[])).is_err());
/// assert!(!shared_params::<LungModel, 4>(None).unwrap().is_empty());
/// assert!(shared_params::<Taa, 5>(None).is_err()); // no defaults: name them
/// ```
pub fn shared_params<M: Catalogued<N>, const N: usize>(
    list: Option<&[&str]>,
) -> Result<Vec<usize>, ModelError> {
    let Some(list) = list else {
        let (names, _) = M::DESIGN_PARAMS.ok_or_else(|| {
            ModelError::Domain(format!(
                "model {} has no default parameters to fit breath by breath",
                M::NAME
            ))
        })?;
        return names.iter().map(|n| M::fittable(n)).collect();
    };
    if let Some(name) = list
        .iter()
        .map(|n| n.trim())
        .find(|n| matches!(*n, "Amus" | "RR"))
    {
        return Err(ModelError::Domain(format!(
            "{name} does not enter a breathing pattern (each breath has its own amplitude and \
             onset, fitted); leave it out"
        )));
    }
    super::fitting::fitted_list::<M, N>(&list.join(","))
}

/// Fits the breathing and the shared mechanics of `base` (a scenario with any values set) to
/// `rec` (see [`Prepared`]).
///
/// ```
/// use neolung::breathing::{Pattern, Waveform};
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::taa::Taa;
/// use neolung::models::recording::{BreathingOptions, Source, fit_recording, synthesize};
/// let m = Taa::scenario("baseline").unwrap();
/// let onsets = vec![-0.3, 0.7, 1.8, 2.7, 3.9, 4.9];
/// let p = Pattern::new(Waveform::Sine, onsets, vec![4.4, 4.0, 4.8, 4.2, 4.5], 0.4).unwrap();
/// let rec = synthesize(&m, &p, (0.0, 5.0), 0.01, 0.01, &["flow", "vrc", "vab"], 1).unwrap();
/// let k = |n| Taa::fittable(n).unwrap();
/// let opts = BreathingOptions::new(Source::detect(), Waveform::Sine, vec![k("Rum"), k("Apic")]);
/// let fit = fit_recording(&m, &rec, &opts).unwrap();
/// assert_eq!((fit.signals.clone(), fit.breathing.breaths.len()), (vec!["flow", "vrc", "vab"], 4));
/// ```
pub fn fit_recording<M: Breathable<N>, const N: usize>(
    base: &M,
    rec: &Recording,
    opts: &BreathingOptions,
) -> Result<RecordingFit<RecordingModel<M, N>>, FitError>
where
    StateCount<N>: Dispatch,
{
    let prepared = prepare(base, rec, opts)?;
    let result = fit::fit(&prepared.model, &prepared.spec, &prepared.observations)?;
    let breathing = prepared.report(&result, rec);
    Ok(RecordingFit {
        breathing,
        shared: opts.shared.len(),
        result,
        signals: prepared.signals,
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
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::lung::LungModel;
/// use neolung::models::recording::{BreathingOptions, Source, prepare, synthesize};
/// let m = LungModel::scenario("high-none").unwrap();
/// let p = Pattern::regular(Waveform::Sine, 1.0, 3.5, 7, 0.4).unwrap();
/// let rec = synthesize(&m, &p, (0.5, 6.0), 0.01, 0.0, &["flow", "ppl"], 1).unwrap();
/// let opts = BreathingOptions::defaults::<LungModel, 4>(Source::detect(), Waveform::Sine).unwrap();
/// let prepared = prepare(&m, &rec, &opts).unwrap();
/// assert_eq!(prepared.observations.y.len(), 2); // flow and P_pl: no volume recorded
/// assert_eq!(prepared.spec.fitted.len(), 5 + 5 + 4); // shared, onsets, amplitudes
/// ```
#[derive(Clone, Debug)]
pub struct Prepared<Mo> {
    /// The model breathing the breaths found.
    pub model: Mo,
    /// What is fitted, from where, within which bounds.
    pub spec: FitSpec,
    /// The fitted samples (first onset to last).
    pub observations: Observations,
    /// The recorded signals fitted (`flow` first).
    pub signals: Vec<&'static str>,
    options: BreathingOptions,
    init: Initial,
    window: (f64, f64),
    start: f64,
    breathing: Breathing,
}

impl<Mo> Prepared<Mo> {
    /// The breathing report of `result`, a fit of [`Prepared::spec`] (its parameters in that
    /// order), on `rec`.
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::lung::LungModel;
    /// use neolung::models::recording::{BreathingOptions, Source, prepare, synthesize};
    /// let m = LungModel::scenario("high-none").unwrap();
    /// let onsets = vec![-0.3, 0.7, 1.8, 2.7, 3.9, 4.9, 6.0];
    /// let p = Pattern::new(Waveform::Sine, onsets, vec![3.5, 3.3, 3.8, 3.4, 3.6, 3.5], 0.4).unwrap();
    /// let rec = synthesize(&m, &p, (0.0, 6.0), 0.01, 0.02, &["flow", "ppl"], 1).unwrap();
    /// let opts = BreathingOptions::defaults::<LungModel, 4>(Source::detect(), Waveform::Sine).unwrap();
    /// let prepared = prepare(&m, &rec, &opts).unwrap();
    /// let r = neolung::fit::fit(&prepared.model, &prepared.spec, &prepared.observations).unwrap();
    /// assert_eq!(prepared.report(&r, &rec).breaths.len(), 4);
    /// ```
    pub fn report(&self, result: &FitResult, rec: &Recording) -> BreathingReport {
        report(self, result, rec)
    }
}

/// Sets up the fit of the breathing and the shared mechanics of `base` to `rec` (see
/// [`Prepared`]).
///
/// ```
/// use neolung::breathing::{Pattern, Waveform};
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::foster::Foster;
/// use neolung::models::recording::{BreathingOptions, Source, prepare, synthesize};
/// let m = Foster::scenario("treated-cpap0").unwrap();
/// let p = Pattern::regular(Waveform::Sine, 1.0, 1.85, 7, 0.4).unwrap();
/// let rec = synthesize(&m, &p, (0.5, 6.0), 0.01, 0.0, &["flow", "volume"], 1).unwrap();
/// let opts = BreathingOptions::defaults::<Foster, 4>(Source::detect(), Waveform::Sine).unwrap();
/// let prepared = prepare(&m, &rec, &opts).unwrap();
/// assert_eq!(prepared.signals, ["flow", "volume"]);
/// ```
pub fn prepare<M: Breathable<N>, const N: usize>(
    base: &M,
    rec: &Recording,
    opts: &BreathingOptions,
) -> Result<Prepared<RecordingModel<M, N>>, FitError>
where
    StateCount<N>: Dispatch,
{
    if let Some(phi) = opts.inspiratory_fraction {
        Pattern::regular(opts.waveform, 1.0, 1.0, 1, phi)?;
    }
    let phi0 = opts.inspiratory_fraction.unwrap_or(0.4);
    let init = initial_breaths(base, rec, opts, phi0)?;
    let (first, last) = (init.onsets[0], init.onsets[init.onsets.len() - 1]);
    let needs = Needs {
        samples: 1,
        span: 0.0,
    };
    let observed = rec
        .window("recording", (first, last), needs)?
        .observations_for(M::RECORDABLE)?;
    let pattern = Pattern::new(
        opts.waveform,
        init.onsets.clone(),
        init.amplitudes.clone(),
        phi0,
    )
    .map_err(FitError::BreathsFound)?;
    let breathing = base.clone().recording().breathe(pattern, opts.warmup);
    let (pattern, phi) = M::pattern_of(&breathing)
        .map(|(b, phi)| (b.clone(), phi))
        .ok_or_else(|| FitError::Invalid(format!("model {} breathes no pattern", M::NAME)))?;
    let start = breathing.start_time();
    let model = Observing::new(breathing, &observed.keep)?;
    let signals = observed
        .keep
        .iter()
        .map(|&k| recordable::<M, N>(k))
        .collect();
    let spec = specification(&model, opts, &init, &pattern, phi);
    Ok(Prepared {
        model,
        spec,
        observations: observed.observations,
        signals,
        options: opts.clone(),
        init,
        window: (first, last),
        start,
        breathing: pattern,
    })
}

/// The name of the model's recordable signal `k`.
fn recordable<M: Catalogued<N>, const N: usize>(k: usize) -> &'static str {
    M::RECORDABLE.get(k).copied().unwrap_or("?")
}

/// The value of the model's parameter `name` (A_mus, the amplitude its breaths scale).
fn value_of<M: Catalogued<N>, const N: usize>(base: &M, name: &str) -> Result<f64, FitError> {
    let i = M::table().index(name)?;
    (base.parameter_values().get(i).copied())
        .ok_or_else(|| FitError::Invalid(format!("model {} has no value of {name}", M::NAME)))
}

/// The breaths' starting values: onsets one lead before the detected crossings (or as marked),
/// amplitudes scaled from A_mus by each breath's tidal volume over the model's.
fn initial_breaths<M: Breathable<N>, const N: usize>(
    base: &M,
    rec: &Recording,
    opts: &BreathingOptions,
    phi: f64,
) -> Result<Initial, FitError> {
    let (marks, crossings) = match &opts.source {
        Source::Detect(d) => (None, Some(detect::detect(&rec.t, &rec.vdot, d)?.crossings)),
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
        return Err(FitError::Invalid(format!(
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
    let amus = value_of(base, "Amus")?;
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
fn model_lead<M: Breathable<N>, const N: usize>(
    base: &M,
    opts: &BreathingOptions,
    phi: f64,
    period: f64,
) -> Result<(f64, f64), FitError> {
    let amus = value_of(base, "Amus")?;
    let pattern = Pattern::regular(opts.waveform, period, amus, 6, phi)?;
    let m = base.clone().recording().breathe(pattern, 3.0);
    let dt = period / 400.0;
    let times: Vec<f64> = (0..=400).map(|i| 4.0 * period + dt * i as f64).collect();
    let sol = solve(&m, &m.parameter_values(), &times, &opts.integrator)?;
    let at_volume = M::RECORDABLE.iter().position(|&s| s == "volume");
    let (Some(flow), Some(volume)) = (
        sol.observables.first(),
        at_volume.and_then(|k| sol.observables.get(k)),
    ) else {
        return Err(FitError::Invalid(format!(
            "model {} records no flow and volume",
            M::NAME
        )));
    };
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

/// What is fitted, from where, within which bounds; `phi` is the position of φ.
fn specification<Mo: ParametricModel<N>, const N: usize>(
    model: &Mo,
    opts: &BreathingOptions,
    init: &Initial,
    b: &Breathing,
    phi: usize,
) -> FitSpec
where
    StateCount<N>: Dispatch,
{
    let n = init.amplitudes.len();
    let mut fitted = opts.shared.clone();
    if opts.fits_phi() {
        fitted.push(phi);
    }
    fitted.extend((0..=n).map(|i| phi + b.onset_offset(i)));
    fitted.extend((0..n).map(|i| phi + b.amplitude_offset(i)));
    let mut spec = FitSpec::new(model, &fitted, opts.jacobian);
    spec.truth_known = false;
    spec.integrator = opts.integrator.clone();
    spec.lm_variant = opts.lm_variant;
    spec.set_bounds_from_start();
    let shared = opts.shared.len();
    let durations: Vec<f64> = init.onsets.windows(2).map(|w| w[1] - w[0]).collect();
    let first_amplitude = phi + b.amplitude_offset(0);
    for (k, &position) in fitted.iter().enumerate().skip(shared) {
        let start = spec.start[k];
        let (lo, hi) = if position == phi {
            (0.15, 0.85)
        } else if position < first_amplitude {
            let i = position - phi - b.onset_offset(0);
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
    spec
}

/// The breathing report of a fit.
fn report<Mo>(p: &Prepared<Mo>, r: &FitResult, rec: &Recording) -> BreathingReport {
    let (opts, init) = (&p.options, &p.init);
    let n = init.amplitudes.len();
    let shared = opts.shared.len();
    let phi_slot = opts.fits_phi().then_some(shared);
    let first_onset = shared + usize::from(opts.fits_phi());
    let onset = |i: usize| {
        let e = &r.params[first_onset + i];
        (p.breathing.onset_of(i, e.estimate), e.std_error)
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
        window: p.window,
        samples_unfitted: rec.t.len() - p.observations.t.len(),
        model_start: p.start,
        breaths,
    }
}

/// A recording made by the model with a known truth: `base` breathing `pattern`, sampled every
/// `dt` on `[from, to)`, with additive Gaussian noise of `level` × max |series| on each of the
/// `signals` (the model's recordable signals, flow first; `volume` relative to FRC).
///
/// ```
/// use neolung::breathing::{Pattern, Waveform};
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::taa::Taa;
/// use neolung::models::recording::synthesize;
/// let p = Pattern::regular(Waveform::Sine, 1.0, 4.4, 4, 0.4).unwrap();
/// let m = Taa::scenario("baseline").unwrap();
/// let r = synthesize(&m, &p, (0.5, 3.5), 0.01, 0.0, &["flow", "vrc", "vab"], 1).unwrap();
/// assert_eq!((r.t.len(), r.signal("vab").unwrap().len()), (300, 300));
/// assert!(synthesize(&m, &p, (0.5, 3.5), 0.01, 0.0, &["vrc"], 1).is_err()); // no flow
/// ```
pub fn synthesize<M: Breathable<N>, const N: usize>(
    base: &M,
    pattern: &Pattern,
    (from, to): (f64, f64),
    dt: f64,
    level: f64,
    signals: &[&str],
    seed: u64,
) -> Result<Recording, FitError>
where
    StateCount<N>: Dispatch,
{
    if !(dt.is_finite() && dt > 0.0 && from.is_finite() && to > from) {
        return Err(FitError::Invalid(format!(
            "sampling every {dt} s on [{from}, {to}) is not a grid"
        )));
    }
    let keep = (signals.iter())
        .map(|s| M::RECORDABLE.iter().position(|r| r == s))
        .collect::<Option<Vec<usize>>>()
        .filter(|k| k.first() == Some(&0))
        .ok_or_else(|| {
            FitError::Invalid(format!(
                "signals {}: flow, then any of model {}'s {}",
                signals.join(", "),
                M::NAME,
                M::RECORDABLE.join(", ")
            ))
        })?;
    let model = Observing::new(
        base.clone().recording().breathe(pattern.clone(), 3.0),
        &keep,
    )?;
    let count = ((to - from) / dt - 1e-9).ceil() as usize;
    let times: Vec<f64> = (0..count).map(|i| from + dt * i as f64).collect();
    let clean = fit::clean_data(&model, &times, (from - 1.0, to), &Options::default())?;
    let noisy = fit::add_noise(&clean, level, Noise::Additive, &mut fit::rng(seed, 0))?;
    Ok(Recording::from_observations(noisy, signals))
}

/// A simulation of a model breathing a pattern: states and [`Catalogued::SERIES`] at the
/// output times.
///
/// ```
/// use neolung::breathing::{Pattern, Waveform};
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::foster::Foster;
/// use neolung::models::recording::simulate_pattern;
/// let p = Pattern::regular(Waveform::Sine, 1.0, 1.85, 3, 0.4).unwrap();
/// let m = Foster::scenario("treated-cpap0").unwrap();
/// let sim = simulate_pattern(&m, &p, &[1.0, 2.0], &Default::default()).unwrap();
/// assert_eq!((sim.t.len(), sim.states.len(), sim.series.len()), (2, 2, 2));
/// ```
#[derive(Clone, Debug)]
pub struct PatternSimulation<const N: usize> {
    /// Output times (s).
    pub t: Vec<f64>,
    /// States, in [`Catalogued::STATE_NAMES`]' order.
    pub states: Vec<[f64; N]>,
    /// The series, `[time][series]` in [`Catalogued::SERIES`]' order.
    pub series: Vec<Vec<f64>>,
    /// FRC (ml): V_A at the static balance.
    pub frc_ml: f64,
    /// Where the model started (s): the static balance there.
    pub start: f64,
    /// Integrator work.
    pub stats: crate::ode::Stats,
}

impl<const N: usize> PatternSimulation<N> {
    /// Series `name` at every output time, where the model has it.
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::taa::Taa;
    /// use neolung::models::recording::simulate_pattern;
    /// let p = Pattern::regular(Waveform::Sine, 1.0, 4.4, 3, 0.4).unwrap();
    /// let sim = simulate_pattern(&Taa::scenario("baseline").unwrap(), &p, &[0.5], &Default::default()).unwrap();
    /// assert!(sim.column::<neolung::models::taa::Taa>("Pmus").unwrap()[0] < 0.0);
    /// ```
    pub fn column<M: Catalogued<N>>(&self, name: &str) -> Option<Vec<f64>> {
        let k = M::SERIES.iter().position(|s| *s == name)?;
        self.series.iter().map(|row| row.get(k).copied()).collect()
    }

    /// The signals model `M` can record ([`Catalogued::RECORDABLE`]), as a recording holds
    /// them: the flow (state `Vdot`), P_pl, the rib-cage and abdominal volumes (state `Vrc`,
    /// series `Vab`) and the volume relative to FRC (V_A − FRC), those of them the model has.
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::taa::Taa;
    /// use neolung::models::recording::simulate_pattern;
    /// let p = Pattern::regular(Waveform::Sine, 1.0, 4.4, 3, 0.4).unwrap();
    /// let sim = simulate_pattern(&Taa::scenario("baseline").unwrap(), &p, &[0.5, 1.0], &Default::default()).unwrap();
    /// let names: Vec<&str> = sim.recorded::<Taa>().unwrap().iter().map(|(n, _)| *n).collect();
    /// assert_eq!(names, Taa::RECORDABLE);
    /// ```
    pub fn recorded<M: Catalogued<N>>(&self) -> Result<Vec<(&'static str, Vec<f64>)>, FitError> {
        Ok(crate::models::catalogue::recorded::<M, N>(
            &self.states,
            &self.series,
            self.frc_ml,
        )?)
    }
}

/// `base` breathing `pattern` from its static balance three first-breath durations before the
/// first onset (or at the first output time, if earlier), at `times`.
///
/// ```
/// use neolung::breathing::{Pattern, Waveform};
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::lung::LungModel;
/// use neolung::models::recording::simulate_pattern;
/// let p = Pattern::regular(Waveform::ParabolicExponential, 0.9, 3.5, 4, 0.35).unwrap();
/// let m = LungModel::scenario("low-none").unwrap();
/// let sim = simulate_pattern(&m, &p, &[0.0, 0.5, 1.0], &Default::default()).unwrap();
/// assert!(sim.column::<LungModel>("Pmus").unwrap()[1] < 0.0 && sim.start < 0.0);
/// ```
pub fn simulate_pattern<M: Breathable<N>, const N: usize>(
    base: &M,
    pattern: &Pattern,
    times: &[f64],
    opts: &Options,
) -> Result<PatternSimulation<N>, FitError> {
    let breathing = base.clone().breathe(pattern.clone(), 3.0);
    let model = M::starting_by(breathing, times.first().copied().unwrap_or(0.0));
    let values = model.parameter_values();
    let sol = solve(&model, &values, times, opts)?;
    let c = model.constants(&values)?;
    let (_, frc_ml) = base.balance()?;
    // The series at the pattern's own values, as the recording's breaths are reported.
    let drive = crate::breathing::Drive::from_pattern(pattern);
    let series = (sol.t.iter().zip(&sol.states))
        .map(|(&t, y)| {
            M::breathing_series(&model, &c, drive.pressure(t), t, y).map_err(|e| {
                ModelError::Output {
                    t,
                    source: Box::new(e),
                }
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(PatternSimulation {
        start: model.start_time(),
        t: sol.t,
        states: sol.states,
        series,
        frc_ml,
        stats: sol.stats,
    })
}

/// Where a simulated breathing pattern comes from (`simulate --breathing`).
///
/// ```
/// use neolung::models::recording::PatternSource;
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

/// The breathing pattern of `source` over the output times `span` (s) for `base` (its RR and
/// A_mus set the mean period and amplitude), with `waveform` and inspiratory fraction `phi`;
/// `seed` fixes a variable pattern's draws (and its starting phase).
///
/// ```
/// use neolung::breathing::Waveform;
/// use neolung::breathing::generate::Variability;
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::lung::LungModel;
/// use neolung::models::recording::{PatternSource, pattern};
/// let m = LungModel::scenario("low-none").unwrap();
/// let regular = pattern(&PatternSource::Regular, Waveform::Sine, 0.4, &m, (0.0, 5.0), 1).unwrap();
/// assert_eq!(regular.breaths(), 6); // ⌈5 s / 1 s⌉ + 1
/// let v = PatternSource::Variable(Variability::default());
/// let a = pattern(&v, Waveform::Sine, 0.4, &m, (0.0, 30.0), 7).unwrap();
/// assert_eq!(a.onsets(), pattern(&v, Waveform::Sine, 0.4, &m, (0.0, 30.0), 7).unwrap().onsets());
/// assert!(a.onsets()[0] <= 0.0);
/// ```
pub fn pattern<M: Catalogued<N>, const N: usize>(
    source: &PatternSource,
    waveform: Waveform,
    phi: f64,
    base: &M,
    (t0, t1): (f64, f64),
    seed: u64,
) -> Result<Pattern, FitError> {
    use rand::RngExt as _;
    let period = base.period();
    let amus = value_of(base, "Amus")?;
    let pattern = match source {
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
    };
    Ok(pattern?)
}
