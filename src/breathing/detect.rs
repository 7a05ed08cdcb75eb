//! Breaths found in a flow signal: onsets at upward zero crossings of the flow, with hysteresis
//! (a crossing counts once the flow has been below `−h` and then rises above `+h`, `h` a fraction
//! of max |flow|, so noise around zero makes no breaths) and a minimum breath duration; each
//! breath's tidal volume from the integrated flow, and sighs flagged where it exceeds twice the
//! median. A breath is followed by a pause where the flow stays inside the band `±h` for long
//! before the next onset: at least [`DetectOptions::min_pause`] s and half the median time from
//! a crossing to the quiet.
//!
//! ```
//! use neolung::breathing::detect::{DetectOptions, detect};
//! let t: Vec<f64> = (0..500).map(|i| i as f64 * 0.01).collect();
//! let flow: Vec<f64> = t.iter().map(|&t| (2.0 * std::f64::consts::PI * (t - 0.25)).sin()).collect();
//! let d = detect(&t, &flow, &DetectOptions::default()).unwrap();
//! assert_eq!(d.crossings.len(), 5); // t = 0.25, 1.25, …, 4.25
//! assert!((d.crossings[1] - 1.25).abs() < 1e-3);
//! ```

use serde::Serialize;

/// Detection settings.
///
/// ```
/// let o = neolung::breathing::detect::DetectOptions::default();
/// assert_eq!((o.hysteresis, o.min_breath, o.sigh_ratio, o.min_pause), (0.1, 0.25, 2.0, 0.5));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[non_exhaustive]
pub struct DetectOptions {
    /// The hysteresis band `h` as a fraction of max |flow|.
    pub hysteresis: f64,
    /// Crossings closer than this (s) to the previous one are not new breaths.
    pub min_breath: f64,
    /// A breath is a sigh where its tidal volume exceeds this multiple of the median.
    pub sigh_ratio: f64,
    /// The shortest quiet stretch (s) before an onset that counts as a pause.
    pub min_pause: f64,
}

impl Default for DetectOptions {
    fn default() -> Self {
        DetectOptions {
            hysteresis: 0.1,
            min_breath: 0.25,
            sigh_ratio: 2.0,
            min_pause: 0.5,
        }
    }
}

/// What detection found.
///
/// ```
/// use neolung::breathing::detect::{DetectOptions, detect};
/// let t: Vec<f64> = (0..300).map(|i| i as f64 * 0.01).collect();
/// let flow: Vec<f64> = t.iter().map(|&t| (2.0 * std::f64::consts::PI * t).sin()).collect();
/// let d = detect(&t, &flow, &DetectOptions::default()).unwrap();
/// assert_eq!(d.tidal_volumes.len(), d.crossings.len() - 1);
/// assert!(d.sighs.iter().all(|s| !s));
/// ```
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Detected {
    /// Upward zero crossings of the flow (s), interpolated between samples.
    pub crossings: Vec<f64>,
    /// The tidal volume of each breath between consecutive crossings (flow units × s).
    pub tidal_volumes: Vec<f64>,
    /// Whether each breath is a sigh.
    pub sighs: Vec<bool>,
    /// Where each breath's pause starts, if a pause follows it: the first sample of the quiet
    /// stretch (|flow| within the band) that lasts to the next crossing.
    pub quiet_from: Vec<Option<f64>>,
}

/// Why no breaths could be found.
///
/// ```
/// use neolung::breathing::detect::{DetectError, DetectOptions, detect};
/// let e = detect(&[0.0, 1.0], &[1.0, 2.0], &DetectOptions::default()).unwrap_err();
/// assert!(matches!(e, DetectError::NoCrossing { .. }));
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DetectError {
    /// The flow never rises through zero (after having been below the hysteresis band).
    #[error(
        "the flow never crosses zero upwards through the ±{band:.3} band (of max |flow| = \
         {max:.3}); is the column airflow, with inspiration positive?"
    )]
    NoCrossing {
        /// The band's half-width.
        band: f64,
        /// max |flow|.
        max: f64,
    },
    /// Only one crossing: no whole breath.
    #[error(
        "only one breath onset found (t = {0} s): a fit needs at least one whole breath, two onsets"
    )]
    OneCrossing(f64),
    /// Bad settings or signal.
    #[error("{0}")]
    Invalid(String),
}

/// Detects breaths in `flow` sampled at increasing times `t`.
///
/// ```
/// use neolung::breathing::detect::{DetectOptions, detect};
/// let t: Vec<f64> = (0..400).map(|i| i as f64 * 0.01).collect();
/// // Noise around zero between breaths does not make breaths.
/// let flow: Vec<f64> = t.iter().map(|&t| (2.0 * std::f64::consts::PI * t).sin() + 0.02 * (90.0 * t).sin()).collect();
/// assert_eq!(detect(&t, &flow, &DetectOptions::default()).unwrap().crossings.len(), 3);
/// ```
pub fn detect(t: &[f64], flow: &[f64], opts: &DetectOptions) -> Result<Detected, DetectError> {
    if t.len() != flow.len() || t.len() < 2 {
        return Err(DetectError::Invalid(format!(
            "{} times and {} flow samples: need two or more of each",
            t.len(),
            flow.len()
        )));
    }
    if !(opts.hysteresis > 0.0
        && opts.hysteresis < 1.0
        && opts.min_breath >= 0.0
        && opts.min_pause > 0.0)
    {
        return Err(DetectError::Invalid(format!(
            "hysteresis {} must lie in (0, 1), the minimum breath {} s be ≥ 0 and the minimum \
             pause {} s > 0",
            opts.hysteresis, opts.min_breath, opts.min_pause
        )));
    }
    let max = flow.iter().fold(0.0f64, |m, f| m.max(f.abs()));
    let band = opts.hysteresis * max;
    let crossings = crossings(t, flow, band, opts.min_breath);
    match crossings.as_slice() {
        [] => return Err(DetectError::NoCrossing { band, max }),
        [one] => return Err(DetectError::OneCrossing(*one)),
        _ => {}
    }
    let tidal_volumes = tidal_volumes(t, flow, &crossings);
    let mut sorted = tidal_volumes.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
    let sighs = (tidal_volumes.iter())
        .map(|&v| v > opts.sigh_ratio * median)
        .collect();
    let quiet_from = pauses(t, flow, band, &crossings, opts.min_pause);
    Ok(Detected {
        crossings,
        tidal_volumes,
        sighs,
        quiet_from,
    })
}

/// The start of the quiet stretch before each next crossing where it is a pause: at least
/// `min_pause` s and half the median of the breaths' times from crossing to quiet.
fn pauses(
    t: &[f64],
    flow: &[f64],
    band: f64,
    crossings: &[f64],
    min_pause: f64,
) -> Vec<Option<f64>> {
    let quiet: Vec<f64> = (crossings.windows(2))
        .map(|w| match w {
            &[a, b] => quiet_start(t, flow, band, (a, b)),
            _ => f64::NAN,
        })
        .collect();
    let mut busy: Vec<f64> = (quiet.iter().zip(crossings)).map(|(q, c)| q - c).collect();
    busy.sort_by(f64::total_cmp);
    let median = busy.get(busy.len() / 2).copied().unwrap_or(0.0);
    let shortest = min_pause.max(0.5 * median);
    (quiet.iter().zip(crossings.iter().skip(1)))
        .map(|(&q, &next)| (next - q >= shortest).then_some(q))
        .collect()
}

/// The first sample of the run of samples within `±band` that lasts to `b` (after `a`).
fn quiet_start(t: &[f64], flow: &[f64], band: f64, (a, b): (f64, f64)) -> f64 {
    let end = t.partition_point(|&ti| ti < b);
    let mut start = b;
    for (&ti, &fi) in t.iter().zip(flow).take(end).rev() {
        if ti <= a || fi.abs() > band {
            break;
        }
        start = ti;
    }
    start
}

/// The Schmitt-trigger crossings: armed below `−band`, fired above `+band` at the last upward
/// zero crossing before.
fn crossings(t: &[f64], flow: &[f64], band: f64, min_breath: f64) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::new();
    let (mut armed, mut candidate) = (false, None);
    for ((t0, t1), (f0, f1)) in
        (t.iter().zip(t.iter().skip(1))).zip(flow.iter().zip(flow.iter().skip(1)))
    {
        if *f0 <= 0.0 && *f1 > 0.0 {
            candidate = Some(t0 + (t1 - t0) * (-f0) / (f1 - f0));
        }
        if *f1 < -band {
            armed = true;
        } else if armed
            && *f1 > band
            && let Some(c) = candidate.take()
        {
            armed = false;
            if out.last().is_none_or(|&last| c - last >= min_breath) {
                out.push(c);
            }
        }
    }
    out
}

/// Each breath's max − min of the integrated flow (trapezoids) between consecutive `onsets`.
///
/// ```
/// use neolung::breathing::detect::tidal_volumes;
/// let t: Vec<f64> = (0..=200).map(|i| i as f64 * 0.01).collect();
/// let flow: Vec<f64> = t.iter().map(|&t| (2.0 * std::f64::consts::PI * t).sin()).collect();
/// let v = tidal_volumes(&t, &flow, &[0.0, 1.0, 2.0]);
/// assert!((v[0] - 1.0 / std::f64::consts::PI).abs() < 1e-3); // ∫₀^½ sin 2πt dt
/// ```
pub fn tidal_volumes(t: &[f64], flow: &[f64], crossings: &[f64]) -> Vec<f64> {
    let mut volume = vec![0.0; t.len()];
    for i in 1..t.len() {
        let (Some(&ta), Some(&tb), Some(&fa), Some(&fb), Some(&va)) = (
            t.get(i - 1),
            t.get(i),
            flow.get(i - 1),
            flow.get(i),
            volume.get(i - 1),
        ) else {
            continue;
        };
        if let Some(v) = volume.get_mut(i) {
            *v = va + 0.5 * (fa + fb) * (tb - ta);
        }
    }
    crossings
        .windows(2)
        .map(|w| {
            let &[a, b] = w else { return 0.0 };
            let inside = (t.iter().zip(&volume)).filter(|(ti, _)| **ti >= a && **ti < b);
            let (lo, hi) = inside.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (_, v)| {
                (lo.min(*v), hi.max(*v))
            });
            if hi >= lo { hi - lo } else { 0.0 }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sigh_is_flagged() {
        let t: Vec<f64> = (0..800).map(|i| i as f64 * 0.01).collect();
        let flow: Vec<f64> = (t.iter())
            .map(|&t| {
                let a = if (4.0..5.0).contains(&t) { 3.0 } else { 1.0 };
                a * (2.0 * std::f64::consts::PI * t).sin()
            })
            .collect();
        let d = detect(&t, &flow, &DetectOptions::default()).unwrap();
        assert_eq!(d.sighs.iter().filter(|s| **s).count(), 1);
        assert!(
            d.sighs[d
                .crossings
                .iter()
                .position(|&c| (c - 4.0).abs() < 0.02)
                .unwrap()]
        );
    }

    /// Breaths of 1 s, one followed by a 4-s pause with low noise in it: the pause is found
    /// where the flow falls into the band, and nowhere else.
    #[test]
    fn a_pause_is_found_where_the_flow_goes_quiet() {
        let t: Vec<f64> = (0..1200).map(|i| i as f64 * 0.01).collect();
        let flow: Vec<f64> = (t.iter())
            .map(|&t| {
                let breath = (2.0 * std::f64::consts::PI * t).sin();
                let noise = 0.02 * (37.0 * t).sin();
                if (4.0..8.0).contains(&t) {
                    noise
                } else {
                    breath + noise
                }
            })
            .collect();
        let d = detect(&t, &flow, &DetectOptions::default()).unwrap();
        let paused: Vec<(usize, f64)> = (d.quiet_from.iter().enumerate())
            .filter_map(|(i, q)| q.map(|q| (i, q)))
            .collect();
        assert_eq!(paused.len(), 1, "{:?}", d.quiet_from);
        let (i, q) = paused[0];
        assert!((d.crossings[i] - 3.0).abs() < 0.02 && (d.crossings[i + 1] - 8.0).abs() < 0.02);
        // sin 2πt leaves the band ±0.1 about 0.016 s before t = 4.
        assert!((q - 3.985).abs() < 0.02, "{q}");
    }

    #[test]
    fn crossings_closer_than_the_minimum_are_one_breath() {
        let t: Vec<f64> = (0..400).map(|i| i as f64 * 0.01).collect();
        let flow: Vec<f64> = t
            .iter()
            .map(|&t| (2.0 * std::f64::consts::PI * 5.0 * t).sin())
            .collect();
        let opts = DetectOptions {
            min_breath: 0.5,
            ..DetectOptions::default()
        };
        let d = detect(&t, &flow, &opts).unwrap();
        assert!(d.crossings.windows(2).all(|w| w[1] - w[0] >= 0.5));
        assert!(matches!(
            detect(&t, &vec![0.5; 400], &opts),
            Err(DetectError::NoCrossing { .. })
        ));
    }
}
