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
//! **Pauses.** Where the flow stays quiet before an onset (see [`detect`](detect::detect)), or
//! a breathing file gives a breath a `duration`, the breath is followed by a pause: its muscle
//! pressure acts for its *active duration* `T{i}`, a fitted parameter with its exact
//! derivative, then is zero until the next onset. The report gives each breath's `pause`, the
//! `apneas` (pauses of at least [`BreathingOptions::min_apnea`] s) and `periodic_breathing`
//! ([`pauses::periodic_breathing`]). Without pauses, nothing changes.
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
// onsets, n amplitudes, the paused breaths' active durations, in that order), the n + 1 onsets
// and the n breaths.
#![allow(clippy::indexing_slicing)]

use crate::breathing::detect::{self, DetectOptions};
use crate::breathing::file::Marked;
use crate::breathing::pauses::{self, Apnea, PeriodicBreathing};
use crate::breathing::{MAX_BREATH, MIN_BREATH, Pattern, Waveform};
use crate::data::exclude::Exclusions;
use crate::data::{Needs, Recording};
use crate::fit::baseline::Baseline;
use crate::fit::lm::Loss;
use crate::fit::{
    self, FitError, FitResult, FitSpec, JacobianKind, LmVariant, Noise, Observations,
};
use crate::model::{Dispatch, ModelError, Observing, ParametricModel, StateCount, solve};
use crate::models::breathed::{Breathable, Breathing};
use crate::models::catalogue::Catalogued;
use crate::models::plausibility::{self, Implausible};
use crate::models::waveform_choice::WaveformTrial;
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
    /// The shortest pause (s) reported as an apnea.
    pub min_apnea: f64,
    /// Stretches `(a, b)` (s) left out of the residuals (artefacts); the model runs through
    /// them, breathing breaths filled in at the typical length, held.
    pub exclude: Vec<(f64, f64)>,
    /// The loss of each residual: least squares, or a robust loss against artefacts.
    pub loss: Loss,
    /// A robust loss's scale in noise SDs.
    pub loss_scale: f64,
    /// The baseline fitted under a recorded `volume` (an offset and a drift by default).
    pub volume_baseline: Baseline,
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
            min_apnea: 3.0,
            exclude: Vec::new(),
            loss: Loss::Linear,
            loss_scale: fit::DEFAULT_LOSS_SCALE,
            volume_baseline: Baseline::default(),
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
///     active_duration: 1.0, active_duration_se: None, pause: 0.0,
///     amplitude: 3.5, amplitude_se: 0.1, tidal_volume_ml: 6.0, sigh: false, excluded: false };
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
    /// How long its muscle pressure acts (s): its duration less its pause.
    pub active_duration: f64,
    /// The active duration's standard error (s; `null` where no pause follows: the onsets set it).
    pub active_duration_se: Option<f64>,
    /// The pause after it, at zero muscle pressure until the next onset (s; 0 for none).
    pub pause: f64,
    /// The amplitude A_i (cmH2O; P_mus reaches −2A_i).
    pub amplitude: f64,
    /// Its standard error (cmH2O).
    pub amplitude_se: f64,
    /// The recorded tidal volume (ml, from the integrated flow).
    pub tidal_volume_ml: f64,
    /// Whether its tidal volume exceeds twice the median.
    pub sigh: bool,
    /// Whether it lies wholly in an excluded stretch: its amplitude (and its onsets, where
    /// filled in) held at the starting value, not fitted (SE `null`).
    pub excluded: bool,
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
    /// The pauses of at least [`BreathingOptions::min_apnea`] s.
    pub apneas: Vec<Apnea>,
    /// Periodic breathing: its episodes and the share of the fitted window in them.
    pub periodic_breathing: PeriodicBreathing,
    /// What is implausible about the breathing found, for an infant
    /// ([`plausibility`]); empty where nothing is.
    pub warnings: Vec<Implausible>,
    /// With `--waveform auto`, each waveform's fit and the one kept
    /// ([`waveform_choice`](super::waveform_choice)); empty (and not in the JSON) otherwise.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub waveforms: Vec<WaveformTrial>,
    /// With `--waveform spline:K`, its fitted coefficients; empty (and not in the JSON)
    /// otherwise.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub spline: Vec<ShapeCoefficient>,
}

/// A fitted coefficient of the `spline` waveform: a control value of its rise or fall
/// ([`spline`](crate::breathing::spline)).
///
/// ```
/// use neolung::models::recording::ShapeCoefficient;
/// let c = ShapeCoefficient { name: "rise1".into(), value: 0.4, se: 0.02 };
/// assert_eq!(serde_json::to_value(&c).unwrap()["name"], "rise1");
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct ShapeCoefficient {
    /// `rise1` … then `fall1` ….
    pub name: String,
    /// Its estimate, in `[0, 1]`.
    pub value: f64,
    /// Its standard error.
    pub se: f64,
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
    /// The fit of every parameter (shared first, then φ if fitted, onsets, amplitudes, the
    /// paused breaths' active durations).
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

    /// The result restricted to the shared parameters and then the baseline's terms under a
    /// recorded volume ([`BreathingOptions::volume_baseline`]): what the command line, its JSON
    /// and the Python package report, in a regular fit's layout.
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::foster::Foster;
    /// use neolung::models::recording::{BreathingOptions, Source, fit_recording, synthesize};
    /// let m = Foster::scenario("treated-cpap0").unwrap();
    /// let p = Pattern::regular(Waveform::Sine, 1.0, 1.85, 7, 0.4).unwrap();
    /// let rec = synthesize(&m, &p, (0.5, 6.0), 0.01, 0.01, &["flow", "volume"], 1).unwrap();
    /// let k = |n| Foster::fittable(n).unwrap();
    /// let opts = BreathingOptions::new(Source::detect(), Waveform::Sine, vec![k("Rum"), k("dw")]);
    /// let fit = fit_recording(&m, &rec, &opts).unwrap();
    /// let names: Vec<String> = fit.reported_result().params.into_iter().map(|p| p.name).collect();
    /// assert_eq!(names, ["Rum", "dw", "volume_offset", "volume_drift"]);
    /// ```
    pub fn reported_result(&self) -> FitResult {
        let all = self.result.params.len();
        let baseline = all - self.spec.baseline.len().min(all)..all;
        let keep: Vec<usize> = (0..self.shared).chain(baseline).collect();
        self.result.subset(&keep)
    }
}

/// Breaths as a pattern's starting point: onsets, amplitudes, the flow crossings they came from.
#[derive(Clone, Debug)]
struct Initial {
    onsets: Vec<f64>,
    amplitudes: Vec<f64>,
    /// Each breath's active duration where a pause follows it.
    active: Vec<Option<f64>>,
    crossings: Option<Vec<f64>>,
    /// Whether each onset was filled in across an excluded stretch (not found in the flow).
    filler: Vec<bool>,
    /// Whether each onset is held (not fitted): filled in, or inside an excluded stretch.
    held_onsets: Vec<bool>,
    /// Whether each breath lies wholly in an excluded stretch (its amplitude held).
    held: Vec<bool>,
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
    let mut breathing = prepared.report(&result, rec);
    let volumes: Vec<(f64, bool)> = (breathing.breaths.iter())
        .map(|b| (b.tidal_volume_ml, b.excluded))
        .collect();
    if let (Some(median), Some(model)) = (
        plausibility::median_tidal_volume(&volumes),
        model_tidal_volume(base, &opts.integrator),
    ) {
        breathing
            .warnings
            .extend(plausibility::tidal_volume_warning(median, model));
    }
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

/// The model's tidal volume at its scenario: the median V_T of its 2nd to 5th breaths, breathing
/// regularly from its balance (none where the solve fails).
fn model_tidal_volume<M: Catalogued<N>, const N: usize>(base: &M, opts: &Options) -> Option<f64> {
    let sim = crate::models::catalogue::simulate(base, 5.0 * base.period(), 0.01, opts).ok()?;
    let vt = sim.quantity_names.iter().position(|n| n == "VT")?;
    let mut v: Vec<f64> = sim
        .breaths
        .iter()
        .skip(1)
        .filter_map(|b| b.get(vt).copied())
        .collect();
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().filter(|x| x.is_finite())
}

/// A recording set up for a fit: the breathing model, what is fitted (`spec`: the shared
/// parameters first, then φ if fitted, the onsets, the amplitudes and the paused breaths'
/// active durations) and the fitted samples.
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
    /// The position of φ in the model's parameters, and the model's starting values.
    phi: usize,
    values: Vec<f64>,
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

    /// The estimate and SE of the pattern's parameter at `offset` (φ at 0) where fitted,
    /// else its held value (SE NaN).
    fn pattern_value(&self, r: &FitResult, offset: usize) -> (f64, f64) {
        let position = self.phi + offset;
        match self.spec.fitted.iter().position(|&q| q == position) {
            Some(k) => (r.params[k].estimate, r.params[k].std_error),
            None => (
                self.values.get(position).copied().unwrap_or(f64::NAN),
                f64::NAN,
            ),
        }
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
    if let Waveform::Spline(k) = opts.waveform {
        crate::breathing::spline::check(k)?;
    }
    if let Some(phi) = opts.inspiratory_fraction {
        Pattern::regular(opts.waveform, 1.0, 1.0, 1, phi)?;
    }
    if !(opts.min_apnea.is_finite() && opts.min_apnea > 0.0) {
        return Err(FitError::Invalid(format!(
            "the shortest apnea {} s must be > 0",
            opts.min_apnea
        )));
    }
    let phi0 = opts.inspiratory_fraction.unwrap_or(0.4);
    let ex = Exclusions::of(opts.exclude.clone(), rec)?;
    let init = initial_breaths(base, rec, opts, (phi0, &ex))?;
    let (first, last) = (init.onsets[0], init.onsets[init.onsets.len() - 1]);
    let needs = Needs {
        samples: 1,
        span: 0.0,
    };
    let observed = rec
        .window("recording", (first, last), needs)?
        .without(&ex)
        .observations_for(M::RECORDABLE)?;
    let pattern = Pattern::with_pauses(
        opts.waveform,
        init.onsets.clone(),
        init.amplitudes.clone(),
        phi0,
        init.active.clone(),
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
    let mut spec = specification(&model, opts, &init, &pattern, phi);
    let t = &observed.observations.t;
    let terms = super::fitting::volume_baseline(&model, opts.volume_baseline, t);
    spec.add_baseline(terms, &observed.observations);
    check_memory(&observed.observations, spec.columns())?;
    let values = model.parameter_values();
    Ok(Prepared {
        phi,
        values,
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

/// Bytes a breath-by-breath fit holds per residual (its Jacobian's bands, scaled copies and
/// sensitivities; measured at 2.2 kB on recordings of 2 to 30 minutes) and per pair of fitted
/// columns (the Gram matrix, its factors and the covariance), with a margin.
const BYTES_PER_ROW: f64 = 2500.0;
const BYTES_PER_COLUMN_PAIR: f64 = 64.0;

/// The memory a breath-by-breath fit of `data` with `columns` fitted columns needs, refused
/// where it exceeds what the machine has available.
fn check_memory(data: &fit::Observations, columns: usize) -> Result<(), FitError> {
    let needed = needed_bytes(data.t.len() * data.y.len(), columns);
    fits_in_memory(needed, crate::memory::available_bytes())
}

/// The bytes a breath-by-breath fit of `rows` residuals and `columns` fitted columns needs.
fn needed_bytes(rows: usize, columns: usize) -> f64 {
    rows as f64 * BYTES_PER_ROW + (columns as f64).powi(2) * BYTES_PER_COLUMN_PAIR
}

/// `needed` bytes against `available` (unknown: accepted).
fn fits_in_memory(needed: f64, available: Option<u64>) -> Result<(), FitError> {
    match available {
        Some(available) if needed > available as f64 => Err(FitError::Memory {
            needed_gb: needed / 1e9,
            available_gb: available as f64 / 1e9,
        }),
        _ => Ok(()),
    }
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
/// amplitudes scaled from A_mus by each breath's tidal volume over the model's, and the active
/// durations of the breaths a pause follows (as marked, or the typical unpaused breath's, cut
/// where the flow goes quiet).
fn initial_breaths<M: Breathable<N>, const N: usize>(
    base: &M,
    rec: &Recording,
    opts: &BreathingOptions,
    (phi, ex): (f64, &Exclusions),
) -> Result<Initial, FitError> {
    let mut found = match &opts.source {
        Source::Detect(d) => Found::detected(detect::detect(&rec.t, &rec.vdot, d)?, ex),
        Source::Marked(m) => Found::marked(m),
    };
    let median = found.typical_breath(ex)?;
    found.fill(ex, median);
    let (lead, model_tv) = model_lead(base, opts, phi, median)?;
    let onsets: Vec<f64> = match &found.crossings {
        Some(c) => c.iter().map(|t| t - lead).collect(),
        None => found.times.clone(),
    };
    // A breath wholly inside an excluded stretch has no data; one across its edge has, and
    // fitting it lets the model reach the state the recording resumes from.
    let held: Vec<bool> = (onsets.windows(2))
        .map(|w| ex.covered((w[0], w[1])) >= 1.0 - 1e-9)
        .collect();
    if held.iter().all(|h| *h) {
        return Err(FitError::Invalid(
            "every breath lies mostly in an excluded stretch: nothing is left to fit".into(),
        ));
    }
    let amus = value_of(base, "Amus")?;
    let volumes = detect::tidal_volumes(&rec.t, &rec.vdot, &found.times);
    let amplitudes = match found.amplitudes {
        Some(a) => a.iter().take(onsets.len() - 1).copied().collect(),
        None => {
            let scaled: Vec<f64> = (volumes.iter())
                .map(|v| (amus * v / model_tv).clamp(0.2 * amus, 5.0 * amus))
                .collect();
            // A volume over an excluded stretch is the artefact's: the others' median instead.
            let touched: Vec<bool> = (onsets.windows(2))
                .map(|w| ex.covered((w[0], w[1])) > 0.0)
                .collect();
            let mut kept: Vec<f64> = (scaled.iter().zip(&touched))
                .filter(|(_, h)| !**h)
                .map(|(a, _)| *a)
                .collect();
            kept.sort_by(f64::total_cmp);
            let typical = kept.get(kept.len() / 2).copied().unwrap_or(amus);
            (scaled.iter().zip(&touched))
                .map(|(a, h)| if *h { typical } else { *a })
                .collect()
        }
    };
    let active = found.active_durations(&onsets, median);
    // An onset filled in, or marked inside an excluded stretch, is held where both its
    // breaths are: no data fit it.
    let held_onsets = (found.filler.iter().zip(&found.times).enumerate())
        .map(|(i, (f, t))| {
            let before = i.checked_sub(1).is_none_or(|j| held[j]);
            let after = held.get(i).copied().unwrap_or(true);
            (*f || ex.contains(*t)) && before && after
        })
        .collect();
    Ok(Initial {
        onsets,
        amplitudes,
        active,
        crossings: found.crossings,
        filler: found.filler,
        held_onsets,
        held,
        lead,
    })
}

impl Initial {
    /// The flow crossing onset `i` was found from (`None` where marked or filled in).
    fn crossing(&self, i: usize) -> Option<f64> {
        let real = !self.filler.get(i).copied().unwrap_or(false);
        (self.crossings.as_ref())
            .and_then(|c| c.get(i).copied())
            .filter(|_| real)
    }
}

/// Breaths as found in the flow or marked: their times (crossings or onsets), and for each
/// breath where a pause follows it, where the quiet starts (found) or its active duration
/// (marked). Crossings found inside an excluded stretch are the artefact's, dropped; the
/// breaths across it are filled in ([`Found::fill`]).
struct Found<'a> {
    times: Vec<f64>,
    crossings: Option<Vec<f64>>,
    amplitudes: Option<&'a [f64]>,
    quiet_from: Vec<Option<f64>>,
    marked_active: Vec<Option<f64>>,
    /// Whether each time was filled in across an excluded stretch (not found).
    filler: Vec<bool>,
}

impl<'a> Found<'a> {
    fn detected(d: detect::Detected, ex: &Exclusions) -> Found<'a> {
        let kept: Vec<usize> = (0..d.crossings.len())
            .filter(|&i| !ex.contains(d.crossings[i]))
            .collect();
        let times: Vec<f64> = kept.iter().map(|&i| d.crossings[i]).collect();
        // A breath keeps its pause only where it ran to the next crossing found.
        let quiet_from = (kept.windows(2))
            .map(|w| {
                if w[1] == w[0] + 1 {
                    d.quiet_from.get(w[0]).copied().flatten()
                } else {
                    None
                }
            })
            .collect();
        let n = times.len().saturating_sub(1);
        Found {
            filler: vec![false; times.len()],
            crossings: Some(times.clone()),
            times,
            amplitudes: None,
            quiet_from,
            marked_active: vec![None; n],
        }
    }

    fn marked(m: &'a Marked) -> Found<'a> {
        let n = m.onsets.len().saturating_sub(1);
        Found {
            times: m.onsets.clone(),
            crossings: None,
            amplitudes: m.amplitudes.as_deref(),
            quiet_from: vec![None; n],
            marked_active: m.durations.clone().unwrap_or_else(|| vec![None; n]),
            filler: vec![false; m.onsets.len()],
        }
    }

    /// Whether breath `i` is followed by a pause.
    fn paused(&self, i: usize) -> bool {
        matches!(self.quiet_from.get(i), Some(Some(_)))
            || matches!(self.marked_active.get(i), Some(Some(_)))
    }

    /// The median length of the breaths no pause follows (of the active stretches if every
    /// breath pauses), every breath outside the excluded stretches checked against the
    /// accepted lengths.
    fn typical_breath(&self, ex: &Exclusions) -> Result<f64, FitError> {
        let mut lengths = Vec::new();
        let mut active = Vec::new();
        for (i, w) in self.times.windows(2).enumerate() {
            let (a, b) = (w[0], w[1]);
            if self.crossings.is_some() && ex.covered((a, b)) > 0.0 {
                continue; // filled in across the stretch
            }
            let length = match (self.quiet_from.get(i), self.marked_active.get(i)) {
                (_, Some(Some(t))) => *t,
                (Some(Some(q)), _) => q - a,
                _ => b - a,
            };
            if !self.paused(i) && !(MIN_BREATH..=MAX_BREATH).contains(&length) {
                return Err(FitError::Invalid(format!(
                    "the breath found at t = {a:.3} s lasts {length:.3} s, outside {MIN_BREATH} … \
                     {MAX_BREATH} s"
                )));
            }
            if self.paused(i) {
                active.push(length);
            } else {
                lengths.push(length);
            }
        }
        let pool = if lengths.is_empty() {
            &mut active
        } else {
            &mut lengths
        };
        pool.sort_by(f64::total_cmp);
        Ok(pool.get(pool.len() / 2).copied().unwrap_or(1.0))
    }

    /// Breaths found across an excluded stretch: each split into breaths of about the
    /// `median` length, their onsets filled in (held at these values in the fit: no data
    /// constrains them).
    fn fill(&mut self, ex: &Exclusions, median: f64) {
        if self.crossings.is_none() || ex.intervals().is_empty() {
            return;
        }
        let (mut times, mut filler, mut quiet) = (Vec::new(), Vec::new(), Vec::new());
        for (i, w) in self.times.windows(2).enumerate() {
            let (a, b) = (w[0], w[1]);
            times.push(a);
            filler.push(self.filler.get(i).copied().unwrap_or(false));
            if ex.covered((a, b)) <= 0.0 {
                quiet.push(self.quiet_from.get(i).copied().flatten());
                continue;
            }
            let parts = ((b - a) / median).round().max(1.0) as usize;
            for k in 1..parts {
                times.push(a + (b - a) * k as f64 / parts as f64);
                filler.push(true);
            }
            quiet.extend(std::iter::repeat_n(None, parts));
        }
        if let Some(&last) = self.times.last() {
            times.push(last);
            filler.push(self.filler.last().copied().unwrap_or(false));
        }
        self.marked_active = vec![None; times.len().saturating_sub(1)];
        self.crossings = Some(times.clone());
        (self.times, self.filler, self.quiet_from) = (times, filler, quiet);
    }

    /// Each breath's starting active duration where a pause follows it: as marked, else the
    /// typical breath's `median`, no longer than from its onset to the quiet, within the
    /// accepted lengths and its interval.
    fn active_durations(&self, onsets: &[f64], median: f64) -> Vec<Option<f64>> {
        (onsets.windows(2).enumerate())
            .map(|(i, w)| {
                let interval = w[1] - w[0];
                if let Some(Some(t)) = self.marked_active.get(i) {
                    return Some(*t);
                }
                let q = self.quiet_from.get(i).copied().flatten()?;
                let guess = median.min(q - w[0]).clamp(MIN_BREATH, MAX_BREATH);
                Some(guess.min(interval))
            })
            .collect()
    }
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
    let free = |held: &[bool], i: usize| !held.get(i).copied().unwrap_or(false);
    fitted.extend(
        (0..=n)
            .filter(|&i| free(&init.held_onsets, i))
            .map(|i| phi + b.onset_offset(i)),
    );
    fitted.extend(
        (0..n)
            .filter(|&i| free(&init.held, i))
            .map(|i| phi + b.amplitude_offset(i)),
    );
    fitted.extend((0..b.paused().len()).map(|k| phi + b.active_offset(k)));
    let shape = opts.waveform.coefficients();
    fitted.extend((0..shape).map(|k| phi + b.coefficient_offset(k)));
    let mut spec = FitSpec::new(model, &fitted, opts.jacobian);
    spec.truth_known = false;
    spec.integrator = opts.integrator.clone();
    spec.lm_variant = opts.lm_variant;
    spec.lm.loss = opts.loss;
    spec.loss_scale = opts.loss_scale;
    spec.set_bounds_from_start();
    let shared = opts.shared.len();
    let intervals: Vec<f64> = init.onsets.windows(2).map(|w| w[1] - w[0]).collect();
    // A paused breath's onset moves by a share of its active duration, not of its pause.
    let durations: Vec<f64> = (intervals.iter().zip(&init.active))
        .map(|(d, t)| t.unwrap_or(*d))
        .collect();
    let first_amplitude = phi + b.amplitude_offset(0);
    let first_active = phi + b.active_offset(0);
    let first_coefficient = phi + b.coefficient_offset(0);
    for (k, &position) in fitted.iter().enumerate().skip(shared) {
        let start = spec.start[k];
        let (lo, hi) = if position == phi {
            (0.15, 0.85)
        } else if position >= first_coefficient {
            (0.0, 1.0) // a control value: the shape stays within 0 … its peak
        } else if position >= first_active {
            let i = b.paused()[position - first_active];
            let most = intervals[i].min(MAX_BREATH).max(start);
            ((0.5 * start).max(MIN_BREATH).min(start), most)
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
    let b = &p.breathing;
    let phi_slot = opts.fits_phi().then(|| p.pattern_value(r, 0));
    let onsets: Vec<(f64, f64)> = (0..=n)
        .map(|i| {
            let (value, se) = p.pattern_value(r, b.onset_offset(i));
            (b.onset_of(i, value), se)
        })
        .collect();
    let times: Vec<f64> = onsets.iter().map(|o| o.0).collect();
    let volumes = detect::tidal_volumes(&rec.t, &rec.vdot, &times);
    let breaths = fitted_breaths(p, r, &onsets, &volumes);
    let gaps: Vec<(f64, f64)> = (breaths.iter())
        .filter(|b| b.pause > 0.0)
        .map(|b| (b.onset + b.active_duration, b.onset + b.duration))
        .collect();
    let mean_lead = init.crossings.as_ref().map(|_| {
        let leads: Vec<f64> = (0..=n)
            .filter_map(|i| Some(init.crossing(i)? - times[i]))
            .collect();
        leads.iter().sum::<f64>() / leads.len().max(1) as f64
    });
    BreathingReport {
        source: match opts.source {
            Source::Detect(_) => "detect",
            Source::Marked(_) => "file",
        },
        waveform: opts.waveform,
        inspiratory_fraction: phi_slot.map_or(opts.inspiratory_fraction.unwrap_or(0.4), |e| e.0),
        inspiratory_fraction_se: phi_slot.map(|e| e.1),
        timing: "per-breath onsets",
        initial_lead: init.lead,
        mean_lead,
        window: p.window,
        samples_unfitted: rec.t.len() - p.observations.t.len(),
        model_start: p.start,
        apneas: pauses::apneas(&gaps, opts.min_apnea),
        periodic_breathing: pauses::periodic_breathing(&gaps, p.window),
        warnings: implausible(&breaths, r.sigma, &p.observations),
        breaths,
        waveforms: Vec::new(),
        spline: shape_coefficients(p, r),
    }
}

/// The fitted coefficients of a spline waveform (none for the fixed ones).
fn shape_coefficients<Mo>(p: &Prepared<Mo>, r: &FitResult) -> Vec<ShapeCoefficient> {
    let b = &p.breathing;
    let k = p.options.waveform.coefficients();
    (crate::breathing::spline::names(k).into_iter().enumerate())
        .map(|(j, name)| {
            let (value, se) = p.pattern_value(r, b.coefficient_offset(j));
            ShapeCoefficient { name, value, se }
        })
        .collect()
}

/// What the data alone show implausible: the rate, a breath far longer than its neighbours, a
/// residual SD far above the noise.
fn implausible(breaths: &[FittedBreath], sigma: f64, data: &Observations) -> Vec<Implausible> {
    let active: Vec<(f64, bool)> = breaths
        .iter()
        .map(|b| (b.active_duration, b.excluded))
        .collect();
    let timed: Vec<(f64, f64, bool)> = (breaths.iter())
        .map(|b| (b.onset, b.active_duration, b.excluded))
        .collect();
    let mut out: Vec<Implausible> = plausibility::rate_warning(&active).into_iter().collect();
    out.extend(plausibility::long_breaths(&timed));
    out.extend(plausibility::residual_warning(
        sigma,
        plausibility::scaled_noise_sd(data),
    ));
    out
}

/// Each breath of a fit: its onset, duration, pause and amplitude (estimates, or held values),
/// and its recorded tidal volume.
fn fitted_breaths<Mo>(
    p: &Prepared<Mo>,
    r: &FitResult,
    onsets: &[(f64, f64)],
    volumes: &[f64],
) -> Vec<FittedBreath> {
    let (init, b) = (&p.init, &p.breathing);
    let mut sorted = volumes.to_vec();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
    (0..init.amplitudes.len())
        .map(|i| {
            let (amplitude, amplitude_se) = p.pattern_value(r, b.amplitude_offset(i));
            let duration = onsets[i + 1].0 - onsets[i].0;
            let active = (b.paused().iter().position(|&j| j == i))
                .map(|k| p.pattern_value(r, b.active_offset(k)));
            let active_duration = active.map_or(duration, |e| e.0);
            let excluded = init.held.get(i).copied().unwrap_or(false);
            FittedBreath {
                onset: onsets[i].0,
                onset_se: onsets[i].1,
                flow_crossing: init.crossing(i),
                duration,
                active_duration,
                active_duration_se: active.map(|e| e.1),
                pause: duration - active_duration,
                amplitude,
                amplitude_se,
                tidal_volume_ml: volumes[i],
                sigh: !excluded && volumes[i] > 2.0 * median,
                excluded,
            }
        })
        .collect()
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
            let active = m.durations.clone().unwrap_or_else(|| vec![None; n]);
            Pattern::with_pauses(waveform, m.onsets.clone(), amps, phi, active)
        }
    };
    Ok(pattern?)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The estimate covers what was measured (600 s at 200 Hz, three signals: 359,000
    /// residuals, 1066 columns, 799 MB peak), and a fit larger than what is available is
    /// refused with both figures.
    #[test]
    fn a_fit_larger_than_the_memory_available_is_refused() {
        let needed = needed_bytes(358_920, 1066);
        assert!(needed > 799e6 && needed < 1.25 * 799e6, "{needed}");
        assert!(fits_in_memory(needed, Some(2_000_000_000)).is_ok());
        assert!(fits_in_memory(needed, None).is_ok());
        let e = fits_in_memory(needed, Some(500_000_000)).unwrap_err();
        assert!(matches!(e, FitError::Memory { .. }));
        let text = e.to_string();
        assert!(text.contains("1.0 GB") && text.contains("0.5 GB"), "{text}");
    }
}
