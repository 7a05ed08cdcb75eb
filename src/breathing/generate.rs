//! Variable breathing drawn at random: periods and amplitudes around their means with given
//! coefficients of variation, sighs (a larger, longer breath) and pauses (apneas, periodic
//! breathing: [`Variability::pauses`], [`periodic_pauses`]). What recordings with a known
//! truth are made from (tests, benches, the report, `neolung simulate --breathing variable`).
//!
//! ```
//! use neolung::breathing::Waveform;
//! use neolung::breathing::generate::{Variability, variable};
//! let v = Variability::default();
//! let p = variable(Waveform::Sine, 0.4, (-3.0, 30.0), &v, &mut neolung::fit::rng(1, 0)).unwrap();
//! assert!(p.onsets()[0] <= -3.0 && *p.onsets().last().unwrap() >= 30.0);
//! let again = variable(Waveform::Sine, 0.4, (-3.0, 30.0), &v, &mut neolung::fit::rng(1, 0)).unwrap();
//! assert_eq!(p, again); // a seed fixes the draw
//! ```

use super::{BreathingError, MAX_BREATH, MIN_BREATH, Pattern, Waveform};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::Serialize;

/// How breaths vary.
///
/// ```
/// let v = neolung::breathing::generate::Variability::default();
/// assert_eq!((v.mean_period, v.period_cv, v.amplitude_cv), (1.0, 0.15, 0.10));
/// ```
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Variability {
    /// Mean breath period (s).
    pub mean_period: f64,
    /// Coefficient of variation of the period.
    pub period_cv: f64,
    /// Mean amplitude A (cmH2O).
    pub amplitude: f64,
    /// Coefficient of variation of the amplitude.
    pub amplitude_cv: f64,
    /// Times (s) whose breath is a sigh.
    pub sighs_at: Vec<f64>,
    /// A sigh's amplitude, as a multiple of the mean.
    pub sigh_amplitude: f64,
    /// A sigh's period, as a multiple of the mean.
    pub sigh_period: f64,
    /// Pauses `(at, length)` (s): the breath holding time `at` is followed by a pause of
    /// `length` s at zero muscle pressure before the next onset.
    pub pauses: Vec<(f64, f64)>,
}

impl Default for Variability {
    fn default() -> Self {
        Variability {
            mean_period: 1.0,
            period_cv: 0.15,
            amplitude: 3.5,
            amplitude_cv: 0.10,
            sighs_at: Vec::new(),
            sigh_amplitude: 2.6,
            sigh_period: 1.6,
            pauses: Vec::new(),
        }
    }
}

/// A pattern covering `[from, to]` (its first onset at `from`, its last at or after `to`):
/// period `mean·(1 + cv·z)` and amplitude likewise (z standard normal, each clipped to
/// 0.5 … 1.5 × the mean and to the accepted breath lengths), sighs and pauses where asked (a
/// paused breath is active for its drawn period, then rests for the pause).
///
/// ```
/// use neolung::breathing::Waveform;
/// use neolung::breathing::generate::{Variability, variable};
/// let v = Variability { pauses: vec![(4.2, 6.0)], ..Variability::default() };
/// let p = variable(Waveform::Sine, 0.4, (0.0, 20.0), &v, &mut neolung::fit::rng(3, 0)).unwrap();
/// let i = p.onsets().iter().rposition(|&t| t <= 4.2).unwrap();
/// assert!((p.pause(i).unwrap() - 6.0).abs() < 1e-12);
/// assert_eq!((0..p.breaths()).filter(|&k| p.pause(k).unwrap() > 0.0).count(), 1);
/// ```
///
/// ```
/// use neolung::breathing::Waveform;
/// use neolung::breathing::generate::{Variability, variable};
/// let v = Variability { sighs_at: vec![5.5], ..Variability::default() };
/// let p = variable(Waveform::LinearExponential, 0.4, (0.0, 10.0), &v, &mut neolung::fit::rng(2, 0)).unwrap();
/// let sigh = p.onsets().iter().rposition(|&t| t <= 5.5).unwrap();
/// assert!(p.amplitudes()[sigh] > 1.7 * v.amplitude);
/// ```
pub fn variable(
    waveform: Waveform,
    phi: f64,
    (from, to): (f64, f64),
    v: &Variability,
    rng: &mut ChaCha8Rng,
) -> Result<Pattern, BreathingError> {
    if !(from.is_finite() && to.is_finite() && from < to) {
        return Err(BreathingError::Shape(format!(
            "the span {from} … {to} s must be two increasing times"
        )));
    }
    if let Some((at, length)) =
        (v.pauses.iter()).find(|(a, l)| !(a.is_finite() && *l > 0.0 && l.is_finite()))
    {
        return Err(BreathingError::Shape(format!(
            "the pause of {length} s at {at} s: a pause needs a finite time and a length > 0"
        )));
    }
    let positive = [v.mean_period, v.amplitude, v.sigh_amplitude, v.sigh_period];
    let cvs = [v.period_cv, v.amplitude_cv];
    if positive.iter().any(|x| !(x.is_finite() && *x > 0.0))
        || cvs.iter().any(|x| !(x.is_finite() && *x >= 0.0))
    {
        return Err(BreathingError::Shape(
            "periods, amplitudes and sigh factors must be > 0, CVs ≥ 0".into(),
        ));
    }
    let mut draw = |mean: f64, cv: f64| {
        let z: f64 = StandardNormal.sample(rng);
        mean * (1.0 + cv * z).clamp(0.5, 1.5)
    };
    let (mut onsets, mut amplitudes, mut active) = (vec![from], Vec::new(), Vec::new());
    let mut t = from;
    while t < to {
        let (mut period, mut amp) = (
            draw(v.mean_period, v.period_cv),
            draw(v.amplitude, v.amplitude_cv),
        );
        if v.sighs_at.iter().any(|&s| s >= t && s < t + period) {
            period = v.mean_period * v.sigh_period;
            amp = v.amplitude * v.sigh_amplitude;
        }
        let period = period.clamp(MIN_BREATH, MAX_BREATH);
        let pause: f64 = (v.pauses.iter())
            .filter(|(at, _)| *at >= t && *at < t + period)
            .map(|(_, length)| length)
            .sum();
        active.push((pause > 0.0).then_some(period));
        t += period + pause;
        onsets.push(t);
        amplitudes.push(amp);
    }
    Pattern::with_pauses(waveform, onsets, amplitudes, phi, active)
}

/// Periodic breathing's pauses on `[from, to]`: clusters of `breaths` breaths of `period` s
/// (the mean), each cluster followed by a pause of `pause.0` … `pause.1` s (cycling through
/// the lengths evenly), as [`Variability::pauses`] takes them.
///
/// ```
/// use neolung::breathing::generate::periodic_pauses;
/// let p = periodic_pauses((0.0, 60.0), 8, 1.0, (4.0, 8.0));
/// assert_eq!(p[0], (7.5, 4.0)); // in the 8th breath
/// assert!(p.iter().all(|&(_, l)| (4.0..=8.0).contains(&l)));
/// assert!(p.windows(2).all(|w| w[1].0 - w[0].0 >= 8.0 + 4.0 - 1e-9));
/// ```
pub fn periodic_pauses(
    (from, to): (f64, f64),
    breaths: usize,
    period: f64,
    pause: (f64, f64),
) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    // Spread over the range without a draw, so that the pauses are the same for every seed.
    let lengths = [0.0, 0.5, 1.0, 0.25, 0.75];
    let mut t = from;
    let cluster = breaths.max(1) as f64 * period;
    if !(cluster > 0.0 && cluster.is_finite() && pause.0 > 0.0 && pause.1 >= pause.0) {
        return out;
    }
    for k in 0.. {
        let at = t + cluster - 0.5 * period;
        if at >= to {
            break;
        }
        let length =
            pause.0 + (pause.1 - pause.0) * lengths.get(k % lengths.len()).copied().unwrap_or(0.0);
        out.push((at, length));
        t += cluster + length;
    }
    out
}
