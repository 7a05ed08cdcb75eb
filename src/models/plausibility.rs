//! Whether a breath-by-breath fit found breathing an infant could breathe. A fit of pure noise
//! converges too (as a hundred "breaths" in 30 s), and a pause absorbed into one long breath
//! biases the mechanics: these warnings say so beside the estimates, which are kept.
//!
//! ```
//! use neolung::models::plausibility::{Implausible, rate_warning};
//! let w = rate_warning(&[(0.29, false); 100]).unwrap(); // 100 breaths of 0.29 s
//! assert!(matches!(w, Implausible::Rate { per_minute, .. } if (per_minute - 206.9).abs() < 0.1));
//! assert!(rate_warning(&[(1.0, false); 20]).is_none()); // 60/min
//! ```

use crate::fit::{Observations, noise_sd};
use serde::Serialize;
use std::fmt;

/// Breathing rates (breaths per minute of breathing: pauses left out) of a preterm or term
/// infant; outside them the breaths found are more likely noise, artefacts or a wrong flow.
///
/// ```
/// assert_eq!(neolung::models::plausibility::PLAUSIBLE_RATE, (15.0, 120.0));
/// ```
pub const PLAUSIBLE_RATE: (f64, f64) = (15.0, 120.0);

/// How far (a factor either way) the recording's median tidal volume may lie from the model's
/// at its scenario before it warns.
///
/// ```
/// use neolung::models::plausibility::{TIDAL_VOLUME_FACTOR, tidal_volume_warning};
/// assert!(tidal_volume_warning(5.0 * TIDAL_VOLUME_FACTOR * 1.01, 5.0).is_some());
/// ```
pub const TIDAL_VOLUME_FACTOR: f64 = 3.0;

/// The residual SD, over the noise SD estimated from the data, beyond which it warns.
///
/// ```
/// use neolung::models::plausibility::{RESIDUAL_FACTOR, residual_warning};
/// assert!(residual_warning(0.99 * RESIDUAL_FACTOR, 1.0).is_none());
/// ```
pub const RESIDUAL_FACTOR: f64 = 2.0;

/// A breath's active duration, over the median of its four neighbours', beyond which it warns.
///
/// ```
/// use neolung::models::plausibility::{LONG_BREATH_FACTOR, long_breaths};
/// let b = [(0.0, 1.0, false), (1.0, 1.0, false), (2.0, 1.01 * LONG_BREATH_FACTOR, false)];
/// assert_eq!(long_breaths(&b).len(), 1);
/// ```
pub const LONG_BREATH_FACTOR: f64 = 2.0;

/// What is implausible about a fit's breathing.
///
/// ```
/// use neolung::models::plausibility::Implausible;
/// let w = Implausible::Residual { residual_sd: 0.066, noise_sd: 0.01 };
/// assert!(w.to_string().contains("6.6× the noise SD"));
/// assert_eq!(serde_json::to_value(&w).unwrap()["kind"], "residual");
/// ```
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Implausible {
    /// The breathing rate outside [`PLAUSIBLE_RATE`].
    Rate {
        /// Breaths per minute of breathing.
        per_minute: f64,
        /// The plausible rates.
        plausible: (f64, f64),
    },
    /// The median tidal volume more than [`TIDAL_VOLUME_FACTOR`] from the model's.
    TidalVolume {
        /// The recording's median V_T (ml, the integrated flow).
        median_ml: f64,
        /// The model's V_T at its scenario (ml).
        model_ml: f64,
    },
    /// The residual SD more than [`RESIDUAL_FACTOR`] × the noise SD, both in the fit's scaled
    /// units (each signal over its max |data|).
    Residual {
        /// σ̂ of the fit.
        residual_sd: f64,
        /// The noise SD the data show (second differences).
        noise_sd: f64,
    },
    /// A breath active more than [`LONG_BREATH_FACTOR`] × as long as its neighbours.
    LongBreath {
        /// Its number in the fit (0-based).
        breath: usize,
        /// Its onset (s).
        onset: f64,
        /// Its active duration (s).
        active_duration: f64,
        /// The median of its neighbours' (s).
        neighbours: f64,
    },
}

impl fmt::Display for Implausible {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Implausible::Rate {
                per_minute,
                plausible: (lo, hi),
            } => write!(
                f,
                "the breathing rate is {per_minute:.0}/min (breaths over their active time), \
                 outside an infant's {lo:.0}–{hi:.0}/min: are these breaths, or noise and artefacts?"
            ),
            Implausible::TidalVolume {
                median_ml,
                model_ml,
            } => write!(
                f,
                "the median tidal volume {median_ml:.2} ml is {:.1}× the model's {model_ml:.2} ml \
                 at this scenario: check the flow's unit, the scenario and the breaths found",
                median_ml / model_ml
            ),
            Implausible::Residual {
                residual_sd,
                noise_sd,
            } => write!(
                f,
                "the residual SD is {:.1}× the noise SD the data show: the model does not follow \
                 the recording (another waveform, an artefact or an unmarked pause?)",
                residual_sd / noise_sd
            ),
            Implausible::LongBreath {
                breath,
                onset,
                active_duration,
                neighbours,
            } => write!(
                f,
                "breath {breath} at {onset:.2} s is active for {active_duration:.2} s, {:.1}× its \
                 neighbours' {neighbours:.2} s: a pause or an artefact taken into one breath?",
                active_duration / neighbours
            ),
        }
    }
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => v.get(n / 2).copied(),
        _ => Some(0.5 * (v.get(n / 2 - 1)? + v.get(n / 2)?)),
    }
}

/// The rate of breaths `(active duration, excluded)`, the excluded left out, outside
/// [`PLAUSIBLE_RATE`] (none with fewer than 3 breaths).
///
/// ```
/// use neolung::models::plausibility::rate_warning;
/// assert!(rate_warning(&[(5.0, false); 10]).is_some()); // 12/min
/// assert!(rate_warning(&[(0.1, false); 2]).is_none()); // too few to say
/// ```
pub fn rate_warning(breaths: &[(f64, bool)]) -> Option<Implausible> {
    let active: Vec<f64> = breaths.iter().filter(|b| !b.1).map(|b| b.0).collect();
    let time: f64 = active.iter().sum();
    if active.len() < 3 || time <= 0.0 {
        return None;
    }
    let per_minute = 60.0 * active.len() as f64 / time;
    let (lo, hi) = PLAUSIBLE_RATE;
    (!(lo..=hi).contains(&per_minute)).then_some(Implausible::Rate {
        per_minute,
        plausible: PLAUSIBLE_RATE,
    })
}

/// The breaths `(onset, active duration, excluded)` active more than [`LONG_BREATH_FACTOR`] ×
/// the median of their (up to) two neighbours on each side that are not excluded.
///
/// ```
/// use neolung::models::plausibility::long_breaths;
/// let mut b: Vec<(f64, f64, bool)> = (0..8).map(|i| (i as f64, 1.0, false)).collect();
/// b[4].1 = 4.0; // a 3-s pause taken into breath 4
/// assert_eq!(long_breaths(&b).len(), 1);
/// b[4].2 = true; // excluded: not judged
/// assert!(long_breaths(&b).is_empty());
/// ```
pub fn long_breaths(breaths: &[(f64, f64, bool)]) -> Vec<Implausible> {
    (breaths.iter().enumerate())
        .filter(|(_, b)| !b.2)
        .filter_map(|(i, &(onset, active_duration, _))| {
            let near = (i.saturating_sub(2)..(i + 3).min(breaths.len()))
                .filter(|&j| j != i)
                .filter_map(|j| breaths.get(j).filter(|b| !b.2).map(|b| b.1));
            let neighbours = median(near.collect())?;
            (active_duration > LONG_BREATH_FACTOR * neighbours).then_some(Implausible::LongBreath {
                breath: i,
                onset,
                active_duration,
                neighbours,
            })
        })
        .collect()
}

/// The noise SD of `data` in a fit's scaled units (each signal over its max |data|), pooled
/// over the signals.
///
/// ```
/// use neolung::fit::Observations;
/// use neolung::models::plausibility::scaled_noise_sd;
/// let y: Vec<f64> = (0..400).map(|i| (0.05 * i as f64).sin() + if i % 2 == 0 { 0.01 } else { -0.01 }).collect();
/// let o = Observations { t: (0..400).map(|i| i as f64).collect(), y: vec![y.clone(), y] };
/// assert!((scaled_noise_sd(&o) - 0.04 * 1.4826 / 6f64.sqrt() / 1.01).abs() < 1e-3);
/// ```
pub fn scaled_noise_sd(data: &Observations) -> f64 {
    let scaled: Vec<f64> = (data.y.iter())
        .map(|y| noise_sd(y) / y.iter().fold(0.0, |m, v| f64::max(m, v.abs())))
        .filter(|s| s.is_finite())
        .collect();
    (scaled.iter().map(|s| s * s).sum::<f64>() / scaled.len().max(1) as f64).sqrt()
}

/// A residual SD `sigma` more than [`RESIDUAL_FACTOR`] × `noise` (both scaled).
///
/// ```
/// use neolung::models::plausibility::residual_warning;
/// assert!(residual_warning(0.066, 0.01).is_some());
/// assert!(residual_warning(0.0105, 0.01).is_none());
/// ```
pub fn residual_warning(sigma: f64, noise: f64) -> Option<Implausible> {
    (noise > 0.0 && sigma > RESIDUAL_FACTOR * noise).then_some(Implausible::Residual {
        residual_sd: sigma,
        noise_sd: noise,
    })
}

/// A median tidal volume `median` (ml) more than [`TIDAL_VOLUME_FACTOR`] from the model's.
///
/// ```
/// use neolung::models::plausibility::tidal_volume_warning;
/// assert!(tidal_volume_warning(0.4, 5.0).is_some());
/// assert!(tidal_volume_warning(6.0, 5.0).is_none());
/// ```
pub fn tidal_volume_warning(median: f64, model: f64) -> Option<Implausible> {
    let ratio = median / model;
    (model > 0.0 && !(1.0 / TIDAL_VOLUME_FACTOR..=TIDAL_VOLUME_FACTOR).contains(&ratio)).then_some(
        Implausible::TidalVolume {
            median_ml: median,
            model_ml: model,
        },
    )
}

/// The median of the tidal volumes of the breaths not excluded.
pub(crate) fn median_tidal_volume(volumes: &[(f64, bool)]) -> Option<f64> {
    median(volumes.iter().filter(|v| !v.1).map(|v| v.0).collect())
}
