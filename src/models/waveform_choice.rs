//! `--waveform auto`: a recording fitted breath by breath with each waveform, the one of least
//! BIC kept. The muscle pressure of a real infant follows none of the three exactly; the BIC
//! says which of them the data prefer, each one's σ̂ how well it does, and the fit of a
//! waveform that matches none shows as a σ̂ well above the noise
//! ([`plausibility`](super::plausibility)).
//!
//! The BIC of a fit of n residuals (samples × signals, each over its signal's max |data|) with
//! p fitted columns and cost rᵀr is `n ln(rᵀr / n) + p ln n`: the Gaussian log-likelihood at
//! σ̂² = rᵀr / n, up to a constant. The three fits differ in n only by the few samples their
//! first and last onsets move, and in p by φ (fitted for the two waveforms that use it).
//!
//! ```
//! use neolung::breathing::{Pattern, Waveform};
//! use neolung::models::catalogue::Catalogued;
//! use neolung::models::foster::Foster;
//! use neolung::models::recording::{BreathingOptions, Source, synthesize};
//! use neolung::models::waveform_choice::fit_recording_auto;
//! let m = Foster::scenario("treated-cpap0").unwrap();
//! let p = Pattern::regular(Waveform::LinearExponential, 1.0, 1.85, 7, 0.4).unwrap();
//! let rec = synthesize(&m, &p, (0.5, 6.0), 0.01, 0.01, &["flow", "ppl"], 1).unwrap();
//! let k = |n| Foster::fittable(n).unwrap();
//! let opts = BreathingOptions::new(Source::detect(), Waveform::Sine, vec![k("Rum"), k("k")]);
//! let fit = fit_recording_auto(&m, &rec, &opts).unwrap();
//! assert_eq!(fit.breathing.waveform, Waveform::LinearExponential);
//! assert_eq!(fit.breathing.waveforms.len(), 3);
//! ```

use super::breathed::Breathable;
use super::recording::{BreathingOptions, RecordingFit, RecordingModel, fit_recording};
use crate::breathing::Waveform;
use crate::data::Recording;
use crate::fit::{FitError, FitResult};
use crate::model::{Dispatch, StateCount};
use serde::Serialize;

/// One waveform's breath-by-breath fit, as `--waveform auto` compares them.
///
/// ```
/// use neolung::breathing::Waveform;
/// use neolung::models::waveform_choice::WaveformTrial;
/// let t = WaveformTrial { waveform: Waveform::Sine, sigma: 0.02, bic: -1e4, iterations: 9,
///     converged: true, parameters: 14, chosen: true, error: None };
/// assert_eq!(serde_json::to_value(&t).unwrap()["waveform"], "sine");
/// ```
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct WaveformTrial {
    /// The waveform.
    pub waveform: Waveform,
    /// Its fit's σ̂ (NaN where it failed).
    pub sigma: f64,
    /// Its BIC ([`bic`]; NaN where it failed).
    pub bic: f64,
    /// Its LM iterations.
    pub iterations: usize,
    /// Whether its fit converged.
    pub converged: bool,
    /// Its fitted columns.
    pub parameters: usize,
    /// Whether it is the one kept.
    pub chosen: bool,
    /// Why its fit failed, where it did.
    pub error: Option<String>,
}

/// The BIC of a fit: `n ln(rᵀr / n) + p ln n` over its n residuals and p fitted columns.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::{FitSpec, JacobianKind, Observations, fit};
/// use neolung::models::waveform_choice::bic;
/// let t: Vec<f64> = (1..=10).map(|i| 0.1 * i as f64).collect();
/// let noise = |i: usize| if i % 2 == 0 { 0.01 } else { -0.01 };
/// let y = t.iter().enumerate().map(|(i, t)| (-2.0 * t).exp() + noise(i)).collect();
/// let data = Observations { y: vec![y], t };
/// let r = fit(&Decay, &FitSpec::new(&Decay, &[0], JacobianKind::Ad), &data).unwrap();
/// let (n, p) = (10.0f64, 1.0f64);
/// assert!((bic(&r) - (n * (r.cost / n).ln() + p * n.ln())).abs() < 1e-9);
/// ```
pub fn bic(r: &FitResult) -> f64 {
    let p = r.params.len() as f64;
    let n = (r.dof + r.params.len()) as f64;
    n * (r.cost / n).ln() + p * n.ln()
}

/// Fits `rec` breath by breath with each waveform ([`Waveform::ALL`], `opts.waveform`
/// ignored) and returns the fit of least BIC among those that converged (among all, if none
/// did), its report's [`waveforms`](super::recording::BreathingReport::waveforms) listing each.
/// Refused only where every waveform's fit fails (the first one's error).
///
/// ```
/// use neolung::breathing::{Pattern, Waveform};
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::foster::Foster;
/// use neolung::models::recording::{BreathingOptions, Source, synthesize};
/// use neolung::models::waveform_choice::fit_recording_auto;
/// let m = Foster::scenario("treated-cpap0").unwrap();
/// let p = Pattern::regular(Waveform::Sine, 1.0, 1.85, 7, 0.4).unwrap();
/// let rec = synthesize(&m, &p, (0.5, 6.0), 0.01, 0.01, &["flow", "volume"], 2).unwrap();
/// let opts = BreathingOptions::new(Source::detect(), Waveform::LinearExponential, vec![Foster::fittable("Rum").unwrap()]);
/// let fit = fit_recording_auto(&m, &rec, &opts).unwrap();
/// let kept: Vec<bool> = fit.breathing.waveforms.iter().map(|t| t.chosen).collect();
/// assert_eq!((fit.breathing.waveform, kept), (Waveform::Sine, vec![true, false, false]));
/// ```
pub fn fit_recording_auto<M: Breathable<N>, const N: usize>(
    base: &M,
    rec: &Recording,
    opts: &BreathingOptions,
) -> Result<RecordingFit<RecordingModel<M, N>>, FitError>
where
    StateCount<N>: Dispatch,
{
    let fits: Vec<(Waveform, Result<RecordingFit<_>, FitError>)> = (Waveform::ALL.iter())
        .map(|&w| {
            let mut o = opts.clone();
            o.waveform = w;
            (w, fit_recording(base, rec, &o))
        })
        .collect();
    let best = (fits.iter().enumerate())
        .filter_map(|(k, (_, f))| Some((k, f.as_ref().ok()?)))
        .min_by(|(_, a), (_, b)| {
            (b.result.converged.cmp(&a.result.converged))
                .then(bic(&a.result).total_cmp(&bic(&b.result)))
        })
        .map(|(k, _)| k);
    let trials: Vec<WaveformTrial> = (fits.iter().enumerate())
        .map(|(k, (w, f))| trial(*w, f, best == Some(k)))
        .collect();
    let mut fits = fits.into_iter().map(|(_, f)| f);
    match best {
        Some(k) => fits.nth(k).map_or_else(
            || Err(FitError::Invalid("no waveform to fit".into())),
            |f| {
                let mut f = f?;
                f.breathing.waveforms = trials;
                Ok(f)
            },
        ),
        // Every fit failed: the first one's error.
        None => fits
            .find_map(Result::err)
            .map_or_else(|| Err(FitError::Invalid("no waveform to fit".into())), Err),
    }
}

fn trial<Mo>(
    waveform: Waveform,
    f: &Result<RecordingFit<Mo>, FitError>,
    chosen: bool,
) -> WaveformTrial {
    match f {
        Ok(f) => WaveformTrial {
            waveform,
            sigma: f.result.sigma,
            bic: bic(&f.result),
            iterations: f.result.iterations,
            converged: f.result.converged,
            parameters: f.result.params.len(),
            chosen,
            error: None,
        },
        Err(e) => WaveformTrial {
            waveform,
            sigma: f64::NAN,
            bic: f64::NAN,
            iterations: 0,
            converged: false,
            parameters: 0,
            chosen,
            error: Some(e.to_string()),
        },
    }
}
