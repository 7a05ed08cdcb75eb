//! Variable breathing drawn at random: periods and amplitudes around their means with given
//! coefficients of variation, and sighs (a larger, longer breath). What recordings with a known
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
        }
    }
}

/// A pattern covering `[from, to]` (its first onset at `from`, its last at or after `to`):
/// period `mean·(1 + cv·z)` and amplitude likewise (z standard normal, each clipped to
/// 0.5 … 1.5 × the mean and to the accepted breath lengths), sighs where asked.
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
    let (mut onsets, mut amplitudes) = (vec![from], Vec::new());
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
        t += period.clamp(MIN_BREATH, MAX_BREATH);
        onsets.push(t);
        amplitudes.push(amp);
    }
    Pattern::new(waveform, onsets, amplitudes, phi)
}
