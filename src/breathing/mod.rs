//! Breathing as it is recorded: a respiratory muscle pressure made of breaths of their own
//! onset, duration and amplitude, in one of three waveforms, for any model with a muscle drive.
//!
//! Breath `i` starts at `t_i` and lasts `T_i = t_{i+1} − t_i`; with `s = (t − t_i)/T_i ∈ [0, 1)`,
//! amplitude `A_i > 0` and the shared inspiratory fraction `φ ∈ (0, 1)` ([`Waveform`]):
//! - `sine` (the paper's): `P_mus = A_i (cos 2πs − 1)`;
//! - `parabolic-exponential` (Albanese et al. 2016): `−2A_i s(1 − s)/(φ(1 − φ))` for `s ≤ φ`, then
//!   `−2A_i (e^{−5(s−φ)/(1−φ)} − e^{−5})/(1 − e^{−5})` (τ = (1 − φ)/5);
//! - `linear-exponential` (the neonatal *Explain* simulator's): `−2A_i s/φ`, then
//!   `−2A_i (e^{−4(s−φ)/(1−φ)} − e^{−4})/(1 − e^{−4})`.
//!
//! A breath followed by a pause has an *active duration* `T_i < t_{i+1} − t_i`
//! ([`Pattern::with_pauses`]): its waveform runs on `s = (t − t_i)/T_i` and the pressure is 0
//! from `t_i + T_i` to the next onset (pauses of any length; without one, `T_i` is the interval).
//!
//! All three are 0 at each onset and reach `−2A_i` at the peak. Before the first onset the
//! first breath repeats, after the last onset the last one (a warm-up, and the breath a
//! recording ends in). A [`Drive`] evaluates the pressure in any [`Scalar`], so onsets,
//! amplitudes, active durations and φ carry exact derivatives; its [`stops`](Drive::stops) are
//! the onsets, the ends of inspiration and the starts of pauses, where a solve must end a step.
//!
//! ```
//! use neolung::breathing::{Drive, Pattern, Waveform};
//! let p = Pattern::new(Waveform::LinearExponential, vec![0.0, 1.0, 2.2], vec![2.0, 2.5], 0.4).unwrap();
//! let d = Drive::from_pattern(&p);
//! assert_eq!(d.pressure(0.0), 0.0);
//! assert!((d.pressure(0.4) + 4.0).abs() < 1e-12); // −2A at the end of inspiration
//! assert!((d.pressure(1.0 + 0.4 * 1.2) + 5.0).abs() < 1e-12);
//! let stops = d.stops(0.0, 2.2); // the onsets and ends of inspiration
//! assert_eq!(stops.len(), 4);
//! assert!((stops[2] - 1.48).abs() < 1e-12);
//! ```

pub mod detect;
pub mod file;
pub mod generate;
pub mod pauses;
pub mod spline;

use crate::scalar::Scalar;
use serde::Serialize;
use std::fmt;

/// The shortest breath accepted (s).
pub const MIN_BREATH: f64 = 0.2;
/// The longest breath accepted (s).
pub const MAX_BREATH: f64 = 5.0;

/// The muscle-pressure waveform of every breath.
///
/// ```
/// use neolung::breathing::Waveform;
/// assert_eq!(Waveform::from_name("parabolic-exponential").unwrap(), Waveform::ParabolicExponential);
/// assert_eq!(Waveform::Sine.to_string(), "sine");
/// assert_eq!(Waveform::from_name("spline").unwrap(), Waveform::Spline(6));
/// assert_eq!(Waveform::from_name("spline:8").unwrap().to_string(), "spline:8");
/// assert!(Waveform::from_name("square").is_err());
/// assert!(Waveform::from_name("spline:1").is_err()); // the rise and the fall need one each
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Waveform {
    /// `A (cos 2πs − 1)`: the paper's.
    Sine,
    /// A parabola to the end of inspiration, then an exponential relaxation (τ = (1 − φ)/5).
    ParabolicExponential,
    /// A ramp to the end of inspiration, then an exponential relaxation (rate 4/(1 − φ)).
    LinearExponential,
    /// A quarter sine wave to the end of inspiration, then a straight fall: a shape none of the
    /// three above has, to test `Spline` on (not among [`Waveform::ALL`]).
    HalfSineLinear,
    /// A shape of `K` coefficients shared by every breath, fitted with the mechanics
    /// ([`spline`]): `spline:K` (`spline` is `spline:6`).
    Spline(usize),
}

impl Waveform {
    /// The fixed waveforms of the literature: those `--waveform auto` chooses among.
    pub const ALL: [Waveform; 3] = [
        Waveform::Sine,
        Waveform::ParabolicExponential,
        Waveform::LinearExponential,
    ];

    /// Every fixed waveform, by name.
    const FIXED: [Waveform; 4] = [
        Waveform::Sine,
        Waveform::ParabolicExponential,
        Waveform::LinearExponential,
        Waveform::HalfSineLinear,
    ];

    /// The name used on the command line and in JSON (without a spline's count).
    ///
    /// ```
    /// assert_eq!(neolung::breathing::Waveform::LinearExponential.name(), "linear-exponential");
    /// ```
    pub fn name(self) -> &'static str {
        match self {
            Waveform::Sine => "sine",
            Waveform::ParabolicExponential => "parabolic-exponential",
            Waveform::LinearExponential => "linear-exponential",
            Waveform::HalfSineLinear => "half-sine-linear",
            Waveform::Spline(_) => "spline",
        }
    }

    /// The waveform of a name: a fixed waveform's, `spline` or `spline:K` (`2 ≤ K ≤ 16`).
    ///
    /// ```
    /// use neolung::breathing::Waveform;
    /// assert!(Waveform::from_name("sine").is_ok());
    /// assert_eq!(Waveform::from_name(" Spline:3 ").unwrap(), Waveform::Spline(3));
    /// assert!(Waveform::from_name("spline:three").is_err());
    /// ```
    pub fn from_name(name: &str) -> Result<Waveform, BreathingError> {
        let n = name.trim().to_ascii_lowercase();
        if n == "spline" {
            return Ok(Waveform::Spline(spline::DEFAULT_COEFFICIENTS));
        }
        if let Some(k) = n.strip_prefix("spline:") {
            let count = (k.trim().parse::<usize>())
                .map_err(|_| BreathingError::SplineCoefficients(k.trim().to_string()))?;
            spline::check(count)?;
            return Ok(Waveform::Spline(count));
        }
        Waveform::FIXED
            .into_iter()
            .find(|w| w.name() == n)
            .ok_or_else(|| BreathingError::UnknownWaveform(name.to_string()))
    }

    /// Whether the inspiratory fraction φ enters the shape (not for `sine`).
    ///
    /// ```
    /// use neolung::breathing::Waveform;
    /// assert!(!Waveform::Sine.uses_phi() && Waveform::LinearExponential.uses_phi());
    /// ```
    pub fn uses_phi(self) -> bool {
        self != Waveform::Sine
    }

    /// How many shape coefficients it has (a spline's `K`; 0 for the fixed waveforms).
    ///
    /// ```
    /// use neolung::breathing::Waveform;
    /// assert_eq!((Waveform::Spline(5).coefficients(), Waveform::Sine.coefficients()), (5, 0));
    /// ```
    pub fn coefficients(self) -> usize {
        match self {
            Waveform::Spline(k) => k,
            _ => 0,
        }
    }

    /// The pressure at phase `s ∈ [0, 1]` of a breath of amplitude `a`; `inspiring` says on
    /// which side of `s = φ` the phase lies (decided from real parts by the caller, so that a
    /// time a rounding away from the end of inspiration keeps its step's branch); `shape`, a
    /// spline's coefficients (unused by the fixed waveforms).
    ///
    /// ```
    /// use neolung::breathing::Waveform;
    /// for w in Waveform::ALL.into_iter().chain([Waveform::HalfSineLinear]) {
    ///     assert!(w.shape(0.0, 1.5, 0.4, true, &[]).abs() < 1e-15);
    ///     assert!(w.shape(1.0, 1.5, 0.4, false, &[]).abs() < 1e-15);
    /// }
    /// assert!((Waveform::Sine.shape(0.5, 1.5, 0.4, false, &[]) + 3.0).abs() < 1e-15);
    /// let c = [0.5, 0.5]; // a straight rise and fall
    /// assert!((Waveform::Spline(2).shape(0.2, 1.5, 0.4, true, &c) + 1.5).abs() < 1e-15);
    /// ```
    #[inline]
    pub fn shape<D: Scalar>(self, s: D, a: D, phi: D, inspiring: bool, shape: &[D]) -> D {
        let two = D::from(2.0);
        let one = D::from(1.0);
        match self {
            Waveform::Sine => a * ((s * (2.0 * std::f64::consts::PI)).cos() - 1.0),
            Waveform::ParabolicExponential if inspiring => {
                -(two * a * s * (one - s)) / (phi * (one - phi))
            }
            Waveform::LinearExponential if inspiring => -(two * a * s) / phi,
            Waveform::HalfSineLinear if inspiring => {
                -(two * a) * (s / phi * std::f64::consts::FRAC_PI_2).sin()
            }
            Waveform::ParabolicExponential => -(two * a) * relaxation(s, phi, 5.0),
            Waveform::LinearExponential => -(two * a) * relaxation(s, phi, 4.0),
            Waveform::HalfSineLinear => -(two * a) * (one - s) / (one - phi),
            Waveform::Spline(_) => -(two * a) * spline::value(shape, s, phi, inspiring),
        }
    }
}

/// `(e^{−k(s−φ)/(1−φ)} − e^{−k})/(1 − e^{−k})`: 1 at the end of inspiration, 0 at the breath's end.
#[inline]
fn relaxation<D: Scalar>(s: D, phi: D, k: f64) -> D {
    let ek = (-k).exp();
    ((-(s - phi) * k / (D::from(1.0) - phi)).exp() - ek) / (1.0 - ek)
}

impl fmt::Display for Waveform {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Waveform::Spline(k) => write!(f, "spline:{k}"),
            w => f.write_str(w.name()),
        }
    }
}

/// As its name, with a spline's count (`"spline:6"`): what [`Waveform::from_name`] reads back.
impl Serialize for Waveform {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// Why a breathing pattern cannot be used.
///
/// ```
/// use neolung::breathing::{BreathingError, Pattern, Waveform};
/// let e = Pattern::new(Waveform::Sine, vec![0.0, 1.0, 0.9], vec![2.0, 2.0], 0.4).unwrap_err();
/// assert!(matches!(e, BreathingError::Onsets { .. }));
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BreathingError {
    /// A waveform name that is not one of the known ones.
    #[error(
        "unknown waveform '{0}' (sine, parabolic-exponential, linear-exponential, \
         half-sine-linear, spline or spline:K)"
    )]
    UnknownWaveform(String),
    /// A spline's coefficient count outside 2 … 16 (or not a count).
    #[error(
        "a spline needs 2 … {max} coefficients (spline:K, K ≥ 2 for one on the rise and one on \
         the fall), not '{0}'",
        max = spline::MAX_COEFFICIENTS
    )]
    SplineCoefficients(String),
    /// A spline coefficient that is not a number.
    #[error("spline coefficient {name} = {value} must be a finite number (a control value)")]
    SplineValue {
        /// Its name.
        name: String,
        /// Its value.
        value: f64,
    },
    /// φ outside (0, 1).
    #[error("inspiratory fraction {0} must lie strictly between 0 and 1")]
    InspiratoryFraction(f64),
    /// Onsets that do not increase, or a breath too short or too long.
    #[error("breath {index} (onset {onset} s): {reason}")]
    Onsets {
        /// The breath (0-based).
        index: usize,
        /// Its onset (s).
        onset: f64,
        /// What is wrong.
        reason: String,
    },
    /// An amplitude that is not positive and finite.
    #[error("breath {index}: amplitude {value} must be > 0 (cmH2O)")]
    Amplitude {
        /// The breath (0-based).
        index: usize,
        /// The value.
        value: f64,
    },
    /// Too few onsets, or amplitudes and onsets that do not match.
    #[error("{0}")]
    Shape(String),
}

/// A breathing pattern in real numbers: onsets `t_0 < … < t_n` (breath `i` is `[t_i, t_{i+1})`),
/// one amplitude per breath, the inspiratory fraction and the waveform; checked on
/// construction (breaths of [`MIN_BREATH`] … [`MAX_BREATH`] s, amplitudes > 0, φ ∈ (0, 1)).
///
/// ```
/// use neolung::breathing::{Pattern, Waveform};
/// let p = Pattern::regular(Waveform::Sine, 1.0, 3.5, 5, 0.4).unwrap(); // the paper's
/// assert_eq!(p.onsets(), [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
/// assert_eq!(p.breaths(), 5);
/// assert!(Pattern::regular(Waveform::Sine, 0.1, 3.5, 5, 0.4).is_err()); // 0.1-s breaths
/// ```
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Pattern {
    waveform: Waveform,
    onsets: Vec<f64>,
    amplitudes: Vec<f64>,
    phi: f64,
    /// Each breath's active duration where a pause follows it (`None`: to the next onset).
    #[serde(skip_serializing_if = "no_pause")]
    active: Vec<Option<f64>>,
    /// A spline's coefficients (empty for the fixed waveforms).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    coefficients: Vec<f64>,
}

fn no_pause(active: &[Option<f64>]) -> bool {
    active.iter().all(Option::is_none)
}

impl Pattern {
    /// A checked pattern (`amplitudes.len() + 1 == onsets.len()`).
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// assert!(Pattern::new(Waveform::Sine, vec![0.0, 1.0], vec![-1.0], 0.4).is_err());
    /// assert!(Pattern::new(Waveform::Sine, vec![0.0, 1.0], vec![1.0], 1.0).is_err());
    /// ```
    pub fn new(
        waveform: Waveform,
        onsets: Vec<f64>,
        amplitudes: Vec<f64>,
        phi: f64,
    ) -> Result<Pattern, BreathingError> {
        let active = vec![None; amplitudes.len()];
        Pattern::with_pauses(waveform, onsets, amplitudes, phi, active)
    }

    /// A checked pattern whose breath `i` is active for `active[i]` s (`None`: until the next
    /// onset), then pauses at zero muscle pressure until the next onset. An active duration
    /// lies in [`MIN_BREATH`] … [`MAX_BREATH`] s and within its interval; the interval of a
    /// breath with a pause may be of any length.
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// let on = vec![0.0, 1.0, 9.0, 10.0];
    /// let p = Pattern::with_pauses(Waveform::Sine, on.clone(), vec![2.0; 3], 0.4, vec![None, Some(1.1), None]).unwrap();
    /// assert_eq!((p.active_duration(1), p.pause(1)), (Some(1.1), Some(6.9)));
    /// assert_eq!((p.active_duration(0), p.pause(0)), (Some(1.0), Some(0.0)));
    /// assert!(Pattern::new(Waveform::Sine, on.clone(), vec![2.0; 3], 0.4).is_err()); // an 8-s breath
    /// assert!(Pattern::with_pauses(Waveform::Sine, on, vec![2.0; 3], 0.4, vec![Some(1.5), None, None]).is_err());
    /// ```
    pub fn with_pauses(
        waveform: Waveform,
        onsets: Vec<f64>,
        amplitudes: Vec<f64>,
        phi: f64,
        active: Vec<Option<f64>>,
    ) -> Result<Pattern, BreathingError> {
        check_phi(phi)?;
        if onsets.len() < 2
            || amplitudes.len() + 1 != onsets.len()
            || active.len() != amplitudes.len()
        {
            return Err(BreathingError::Shape(format!(
                "{} onsets, {} amplitudes and {} active durations: a pattern needs n + 1 ≥ 2 \
                 onsets for n amplitudes and n durations",
                onsets.len(),
                amplitudes.len(),
                active.len()
            )));
        }
        check_onsets(&onsets, &active)?;
        if let Some((index, &value)) =
            (amplitudes.iter().enumerate()).find(|(_, a)| !(a.is_finite() && **a > 0.0))
        {
            return Err(BreathingError::Amplitude { index, value });
        }
        if let Waveform::Spline(k) = waveform {
            spline::check(k)?;
        }
        Ok(Pattern {
            waveform,
            onsets,
            amplitudes,
            phi,
            active,
            coefficients: spline::start_values(waveform.coefficients()),
        })
    }

    /// The same pattern with a spline's coefficients `c` (control values, kept in `[0, 1]` by a
    /// fit; a new pattern starts from a straight rise and fall); refused for the fixed
    /// waveforms, or where `c` is not K finite numbers.
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// let p = Pattern::regular(Waveform::Spline(2), 1.0, 3.5, 2, 0.4).unwrap();
    /// assert_eq!(p.coefficients(), [0.5, 0.5]);
    /// assert_eq!(p.clone().with_coefficients(vec![0.9, 0.2]).unwrap().coefficients(), [0.9, 0.2]);
    /// assert!(p.clone().with_coefficients(vec![0.9, f64::INFINITY]).is_err());
    /// assert!(p.with_coefficients(vec![0.9]).is_err());
    /// ```
    pub fn with_coefficients(mut self, c: Vec<f64>) -> Result<Pattern, BreathingError> {
        match self.waveform {
            Waveform::Spline(k) => spline::check_values(k, &c)?,
            w => {
                return Err(BreathingError::Shape(format!(
                    "the {w} waveform has no coefficients"
                )));
            }
        }
        self.coefficients = c;
        Ok(self)
    }

    /// A spline's coefficients (empty for the fixed waveforms).
    ///
    /// ```
    /// # use neolung::breathing::{Pattern, Waveform};
    /// assert!(Pattern::regular(Waveform::Sine, 1.0, 3.5, 1, 0.4).unwrap().coefficients().is_empty());
    /// ```
    pub fn coefficients(&self) -> &[f64] {
        &self.coefficients
    }

    /// `breaths` equal breaths of `period` s and amplitude `amplitude` from t = 0.
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// let p = Pattern::regular(Waveform::LinearExponential, 0.8, 3.0, 2, 0.35).unwrap();
    /// assert_eq!(p.amplitudes(), [3.0, 3.0]);
    /// ```
    pub fn regular(
        waveform: Waveform,
        period: f64,
        amplitude: f64,
        breaths: usize,
        phi: f64,
    ) -> Result<Pattern, BreathingError> {
        let onsets = (0..=breaths).map(|i| i as f64 * period).collect();
        Pattern::new(waveform, onsets, vec![amplitude; breaths], phi)
    }

    /// The waveform.
    ///
    /// ```
    /// # use neolung::breathing::{Pattern, Waveform};
    /// assert_eq!(Pattern::regular(Waveform::Sine, 1.0, 3.5, 1, 0.4).unwrap().waveform(), Waveform::Sine);
    /// ```
    pub fn waveform(&self) -> Waveform {
        self.waveform
    }

    /// The onsets `t_0 … t_n` (s).
    ///
    /// ```
    /// # use neolung::breathing::{Pattern, Waveform};
    /// assert_eq!(Pattern::regular(Waveform::Sine, 1.0, 3.5, 1, 0.4).unwrap().onsets(), [0.0, 1.0]);
    /// ```
    pub fn onsets(&self) -> &[f64] {
        &self.onsets
    }

    /// The amplitudes `A_0 … A_{n−1}` (cmH2O).
    ///
    /// ```
    /// # use neolung::breathing::{Pattern, Waveform};
    /// assert_eq!(Pattern::regular(Waveform::Sine, 1.0, 3.5, 1, 0.4).unwrap().amplitudes(), [3.5]);
    /// ```
    pub fn amplitudes(&self) -> &[f64] {
        &self.amplitudes
    }

    /// The inspiratory fraction φ.
    ///
    /// ```
    /// # use neolung::breathing::{Pattern, Waveform};
    /// assert_eq!(Pattern::regular(Waveform::Sine, 1.0, 3.5, 1, 0.4).unwrap().phi(), 0.4);
    /// ```
    pub fn phi(&self) -> f64 {
        self.phi
    }

    /// The number of breaths `n`.
    ///
    /// ```
    /// # use neolung::breathing::{Pattern, Waveform};
    /// assert_eq!(Pattern::regular(Waveform::Sine, 1.0, 3.5, 3, 0.4).unwrap().breaths(), 3);
    /// ```
    pub fn breaths(&self) -> usize {
        self.amplitudes.len()
    }

    /// Breath `i`'s duration `t_{i+1} − t_i` (s).
    ///
    /// ```
    /// # use neolung::breathing::{Pattern, Waveform};
    /// let p = Pattern::new(Waveform::Sine, vec![0.0, 1.0, 2.5], vec![1.0, 1.0], 0.4).unwrap();
    /// assert_eq!(p.duration(1), Some(1.5));
    /// assert_eq!(p.duration(2), None);
    /// ```
    pub fn duration(&self, i: usize) -> Option<f64> {
        Some(self.onsets.get(i + 1)? - self.onsets.get(i)?)
    }

    /// Breath `i`'s active duration `T_i` (s): its own where a pause follows, else its
    /// [`duration`](Self::duration).
    ///
    /// ```
    /// # use neolung::breathing::{Pattern, Waveform};
    /// let p = Pattern::regular(Waveform::Sine, 1.0, 3.5, 2, 0.4).unwrap();
    /// assert_eq!(p.active_duration(1), Some(1.0));
    /// ```
    pub fn active_duration(&self, i: usize) -> Option<f64> {
        match self.active.get(i)? {
            Some(t) => Some(*t),
            None => self.duration(i),
        }
    }

    /// The pause after breath `i` (s): its interval less its active duration (0 without one).
    ///
    /// ```
    /// # use neolung::breathing::{Pattern, Waveform};
    /// let p = Pattern::regular(Waveform::Sine, 1.0, 3.5, 2, 0.4).unwrap();
    /// assert_eq!(p.pause(0), Some(0.0));
    /// ```
    pub fn pause(&self, i: usize) -> Option<f64> {
        Some(self.duration(i)? - self.active_duration(i)?)
    }

    /// Each breath's own active duration where a pause follows it (`None`: to the next onset).
    ///
    /// ```
    /// # use neolung::breathing::{Pattern, Waveform};
    /// let p = Pattern::regular(Waveform::Sine, 1.0, 3.5, 2, 0.4).unwrap();
    /// assert_eq!(p.active_durations(), [None, None]);
    /// ```
    pub fn active_durations(&self) -> &[Option<f64>] {
        &self.active
    }
}

fn check_phi(phi: f64) -> Result<(), BreathingError> {
    if phi.is_finite() && phi > 0.0 && phi < 1.0 {
        Ok(())
    } else {
        Err(BreathingError::InspiratoryFraction(phi))
    }
}

/// Onsets that increase, with every breath [`MIN_BREATH`] … [`MAX_BREATH`] s long: its
/// interval, or its active duration (within the interval) where a pause follows.
fn check_onsets(onsets: &[f64], active: &[Option<f64>]) -> Result<(), BreathingError> {
    let bad = |index: usize, onset: f64, reason: String| BreathingError::Onsets {
        index,
        onset,
        reason,
    };
    if let Some((i, &t)) = onsets.iter().enumerate().find(|(_, t)| !t.is_finite()) {
        return Err(bad(i, t, "not a finite time".into()));
    }
    for (i, w) in onsets.windows(2).enumerate() {
        let &[a, b] = w else { continue };
        if b <= a {
            return Err(bad(
                i + 1,
                b,
                format!("onsets must increase (previous {a} s)"),
            ));
        }
        let interval = b - a;
        let d = match active.get(i).copied().flatten() {
            Some(t) if !(t.is_finite() && t <= interval) => {
                return Err(bad(
                    i,
                    a,
                    format!("active for {t} s, beyond the next onset {interval:.3} s later"),
                ));
            }
            Some(t) => t,
            None => interval,
        };
        if d < MIN_BREATH {
            return Err(bad(
                i,
                a,
                format!("lasts {d:.3} s, shorter than {MIN_BREATH} s"),
            ));
        }
        if d > MAX_BREATH {
            return Err(bad(
                i,
                a,
                format!("lasts {d:.3} s, longer than {MAX_BREATH} s"),
            ));
        }
    }
    Ok(())
}

/// A breathing pattern in scalar `D`: what a model's constants hold to evaluate its muscle
/// pressure with derivatives with respect to onsets, amplitudes, active durations and φ.
///
/// ```
/// use neolung::breathing::{Drive, Pattern, Waveform};
/// use neolung::scalar::Scalar;
/// use num_dual::DualSVec64;
/// let p = Pattern::regular(Waveform::Sine, 1.0, 2.0, 3, 0.4).unwrap();
/// // ∂P_mus/∂A_1 in breath 1 is P_mus/A_1, zero in the other breaths.
/// let mut amps: Vec<DualSVec64<1>> = p.amplitudes().iter().map(|&a| a.into()).collect();
/// amps[1] = DualSVec64::from_parts(2.0, &[1.0]);
/// let onsets = p.onsets().iter().map(|&t| t.into()).collect();
/// let d = Drive::new(Waveform::Sine, onsets, amps, 0.4.into());
/// assert!((d.pressure(1.5).deriv(0) - d.pressure(1.5).re / 2.0).abs() < 1e-15);
/// assert_eq!(d.pressure(0.5).deriv(0), 0.0);
/// ```
#[derive(Clone, Debug)]
pub struct Drive<D> {
    waveform: Waveform,
    onsets: Vec<D>,
    amplitudes: Vec<D>,
    phi: D,
    /// Active durations of the breaths a pause follows (`None`: to the next onset).
    active: Vec<Option<D>>,
    /// A spline's coefficients (empty for the fixed waveforms).
    coefficients: Vec<D>,
    /// Real parts of the onsets.
    onsets_re: Vec<f64>,
}

impl<D: Scalar> Drive<D> {
    /// A drive from onsets (n + 1, increasing in their real parts), amplitudes (n) and φ,
    /// unchecked: [`Pattern::new`] checks real values. A spline starts from a straight rise
    /// and fall ([`with_coefficients`](Self::with_coefficients)).
    ///
    /// ```
    /// use neolung::breathing::{Drive, Waveform};
    /// let d = Drive::new(Waveform::Sine, vec![0.0, 1.0], vec![1.0], 0.4);
    /// assert!((d.pressure(0.5) + 2.0).abs() < 1e-15);
    /// ```
    pub fn new(waveform: Waveform, onsets: Vec<D>, amplitudes: Vec<D>, phi: D) -> Self {
        let onsets_re = onsets.iter().map(|t| t.re()).collect();
        let active = vec![None; amplitudes.len()];
        let coefficients = spline::start_values(waveform.coefficients());
        Drive {
            waveform,
            onsets,
            amplitudes,
            phi,
            active,
            coefficients: coefficients.into_iter().map(D::from).collect(),
            onsets_re,
        }
    }

    /// The same drive with a spline's coefficients, unchecked: [`Pattern::with_coefficients`]
    /// checks real values.
    ///
    /// ```
    /// use neolung::breathing::{Drive, Waveform};
    /// let d = Drive::new(Waveform::Spline(2), vec![0.0, 1.0], vec![1.0], 0.4);
    /// assert!((d.pressure(0.2) + 1.0).abs() < 1e-15); // halfway up the straight rise
    /// let d = d.with_coefficients(vec![1.0, 0.5]);
    /// assert!((d.pressure(0.2) + 1.5).abs() < 1e-15); // 2u − u² at u = 1/2
    /// ```
    pub fn with_coefficients(mut self, coefficients: Vec<D>) -> Self {
        self.coefficients = coefficients;
        self
    }

    /// The same drive with breath `i` active for `active[i]` s, then pausing until the next
    /// onset (`None`: no pause), unchecked: [`Pattern::with_pauses`] checks real values.
    ///
    /// ```
    /// use neolung::breathing::{Drive, Waveform};
    /// let d = Drive::new(Waveform::Sine, vec![0.0, 3.0], vec![1.0], 0.4).with_pauses(vec![Some(1.0)]);
    /// assert!((d.pressure(0.5) + 2.0).abs() < 1e-15);
    /// assert_eq!(d.pressure(2.0), 0.0); // the pause
    /// ```
    pub fn with_pauses(mut self, active: Vec<Option<D>>) -> Self {
        self.active = active;
        self
    }

    /// Every value mapped into another scalar.
    ///
    /// ```
    /// use neolung::breathing::{Drive, Waveform};
    /// let d = Drive::new(Waveform::Sine, vec![0.0, 1.0], vec![1.0], 0.4);
    /// assert_eq!(d.map(|v| v).pressure(0.25), d.pressure(0.25));
    /// ```
    pub fn map<E: Scalar>(&self, f: impl Fn(D) -> E) -> Drive<E> {
        Drive {
            waveform: self.waveform,
            onsets: self.onsets.iter().map(|&v| f(v)).collect(),
            amplitudes: self.amplitudes.iter().map(|&v| f(v)).collect(),
            phi: f(self.phi),
            active: (self.active.iter()).map(|t| t.map(&f)).collect(),
            coefficients: self.coefficients.iter().map(|&v| f(v)).collect(),
            onsets_re: self.onsets_re.clone(),
        }
    }

    /// The breath in force at `t` and its onset and duration: `(i, t_i, T_i, k)` with `k` the
    /// number of whole periods by which breath 0 (before the first onset) or breath n − 1
    /// (after the last) is repeated. A time within a rounding after an onset or an end of
    /// inspiration belongs to the side before it: a step ending there evaluates its last stage
    /// on its own branch.
    fn locate(&self, t: f64) -> Option<(usize, f64)> {
        let n = self.amplitudes.len();
        let (first, last) = (*self.onsets_re.first()?, *self.onsets_re.get(n)?);
        let tol = 64.0 * f64::EPSILON * t.abs().max(1.0);
        let tt = t - tol;
        if tt < first {
            let period = self.onsets_re.get(1)? - first;
            return Some((0, ((tt - first) / period).floor()));
        }
        if tt >= last {
            let period = last - self.onsets_re.get(n - 1)?;
            return Some((n - 1, ((tt - last) / period).floor() + 1.0));
        }
        let i = self
            .onsets_re
            .partition_point(|&o| o <= tt)
            .saturating_sub(1);
        Some((i.min(n - 1), 0.0))
    }

    /// The muscle pressure at `t` (cmH2O, ≤ 0).
    ///
    /// ```
    /// use neolung::breathing::{Drive, Waveform};
    /// let d = Drive::new(Waveform::ParabolicExponential, vec![1.0, 2.0], vec![1.0], 0.5);
    /// assert!((d.pressure(1.5) + 2.0).abs() < 1e-15);
    /// assert!((d.pressure(0.5) + 2.0).abs() < 1e-12); // before t_0 breath 0 repeats
    /// ```
    #[inline]
    pub fn pressure(&self, t: f64) -> D {
        let Some((i, k)) = self.locate(t) else {
            return D::from(0.0);
        };
        let (Some(&a), Some(&t0), Some(&t1), Some(&t0_re), Some(&t1_re)) = (
            self.amplitudes.get(i),
            self.onsets.get(i),
            self.onsets.get(i + 1),
            self.onsets_re.get(i),
            self.onsets_re.get(i + 1),
        ) else {
            return D::from(0.0);
        };
        let period = t1 - t0;
        let tol = 64.0 * f64::EPSILON * t.abs().max(1.0);
        if let Some(active) = self.active.get(i).copied().flatten() {
            let start_re = t0_re + k * (t1_re - t0_re);
            if t - tol >= start_re + active.re() {
                return D::from(0.0); // the pause
            }
            let s = (D::from(t) - (t0 + period * k)) / active;
            let inspiring = t - tol < start_re + self.phi.re() * active.re();
            return (self.waveform).shape(s, a, self.phi, inspiring, &self.coefficients);
        }
        let s = (D::from(t) - t0) / period - k;
        let end_of_inspiration = t0_re + k * (t1_re - t0_re) + self.phi.re() * (t1_re - t0_re);
        let inspiring = t - tol < end_of_inspiration;
        (self.waveform).shape(s, a, self.phi, inspiring, &self.coefficients)
    }
}

impl Drive<f64> {
    /// A drive of real values.
    ///
    /// ```
    /// use neolung::breathing::{Drive, Pattern, Waveform};
    /// let p = Pattern::regular(Waveform::Sine, 1.0, 2.0, 2, 0.4).unwrap();
    /// assert!((Drive::from_pattern(&p).pressure(1.5) + 4.0).abs() < 1e-15);
    /// ```
    pub fn from_pattern(p: &Pattern) -> Drive<f64> {
        Drive::new(p.waveform, p.onsets.clone(), p.amplitudes.clone(), p.phi)
            .with_pauses(p.active.clone())
            .with_coefficients(p.coefficients.clone())
    }

    /// The onsets, ends of inspiration and starts of pauses in `(from, to]` (increasing), the
    /// repeated breaths' before the first onset and after the last included: where the pressure
    /// changes formula.
    /// The sine has no end-of-inspiration kink; its onsets are listed still (its second
    /// derivative jumps there when breaths differ).
    ///
    /// ```
    /// use neolung::breathing::{Drive, Pattern, Waveform};
    /// let p = Pattern::regular(Waveform::Sine, 1.0, 2.0, 2, 0.4).unwrap();
    /// assert_eq!(Drive::from_pattern(&p).stops(-2.0, 3.0), [-1.0, 0.0, 1.0, 2.0, 3.0]);
    /// ```
    pub fn stops(&self, from: f64, to: f64) -> Vec<f64> {
        let mut out = Vec::new();
        let n = self.amplitudes.len();
        let (Some(&first), Some(&last)) = (self.onsets_re.first(), self.onsets_re.get(n)) else {
            return out;
        };
        let phi = if self.waveform.uses_phi() {
            Some(self.phi)
        } else {
            None
        };
        let active = |i: usize| self.active.get(i).copied().flatten();
        let mut push = |onset: f64, period: f64, active: Option<f64>| {
            let length = active.unwrap_or(period);
            let pause = active.map(|a| onset + a);
            for t in [Some(onset), phi.map(|f| onset + f * length), pause]
                .into_iter()
                .flatten()
            {
                if t > from && t <= to {
                    out.push(t);
                }
            }
        };
        // Repeats of breath 0 before the first onset.
        let (p0, pl) = (
            self.onsets_re.get(1).map_or(1.0, |t1| t1 - first),
            self.onsets_re
                .get(n.saturating_sub(1))
                .map_or(1.0, |t| last - t),
        );
        let k0 = ((from - first) / p0).floor().min(0.0);
        let mut k = k0;
        while k < 0.0 {
            push(first + k * p0, p0, active(0));
            k += 1.0;
        }
        for (i, w) in self.onsets_re.windows(2).enumerate() {
            if let &[a, b] = w {
                push(a, b - a, active(i));
            }
        }
        let mut k = 0.0;
        let final_active = active(n.saturating_sub(1));
        while last + k * pl <= to {
            push(last + k * pl, pl, final_active);
            k += 1.0;
        }
        out.sort_by(f64::total_cmp);
        out.dedup();
        out
    }

    /// The time span in which breath `i`'s amplitude acts (`[t_i, t_{i+1})`, open-ended for
    /// the first and the last breaths, which repeat).
    ///
    /// ```
    /// use neolung::breathing::{Drive, Pattern, Waveform};
    /// let p = Pattern::regular(Waveform::Sine, 1.0, 2.0, 3, 0.4).unwrap();
    /// let d = Drive::from_pattern(&p);
    /// assert_eq!(d.amplitude_support(1), (1.0, 2.0));
    /// assert_eq!(d.amplitude_support(0), (f64::NEG_INFINITY, 1.0));
    /// assert_eq!(d.amplitude_support(2).1, f64::INFINITY);
    /// ```
    pub fn amplitude_support(&self, i: usize) -> (f64, f64) {
        let n = self.amplitudes.len();
        let at = |k: usize| self.onsets_re.get(k).copied().unwrap_or(f64::NAN);
        let a = if i == 0 { f64::NEG_INFINITY } else { at(i) };
        let b = if i + 1 >= n { f64::INFINITY } else { at(i + 1) };
        (a, b)
    }

    /// The time span in which onset `i` acts: the breaths it ends and starts.
    ///
    /// ```
    /// use neolung::breathing::{Drive, Pattern, Waveform};
    /// let p = Pattern::regular(Waveform::Sine, 1.0, 2.0, 4, 0.4).unwrap();
    /// let d = Drive::from_pattern(&p);
    /// assert_eq!(d.onset_support(2), (1.0, 3.0));
    /// assert_eq!(d.onset_support(1).0, f64::NEG_INFINITY); // it sets breath 0's period
    /// ```
    pub fn onset_support(&self, i: usize) -> (f64, f64) {
        let n = self.amplitudes.len();
        let (a, _) = self.amplitude_support(i.saturating_sub(1));
        let (_, b) = self.amplitude_support(i.min(n.saturating_sub(1)));
        (a, b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_dual::DualSVec64;

    fn central<F: Fn(f64) -> f64>(f: F, x: f64, h: f64) -> f64 {
        (f(x + h) - f(x - h)) / (2.0 * h)
    }

    #[test]
    fn every_waveform_is_continuous_and_reaches_minus_two_a() {
        for w in Waveform::ALL {
            let d = Drive::new(w, vec![0.0, 1.3, 2.2], vec![1.7, 2.1], 0.37);
            let peak = if w.uses_phi() { 0.37 * 1.3 } else { 0.65 };
            assert!((d.pressure(peak) + 3.4).abs() < 1e-12, "{w}");
            for kink in [0.37 * 1.3, 1.3, 1.3 + 0.37 * 0.9] {
                let (a, b) = (d.pressure(kink - 1e-9), d.pressure(kink + 1e-9));
                assert!((a - b).abs() < 1e-7, "{w} at {kink}: {a} vs {b}");
            }
            for t in [0.1, 0.9, 1.5, 2.1] {
                assert!(d.pressure(t) < 0.0, "{w}");
            }
        }
    }

    #[test]
    fn the_regular_sine_is_the_papers_muscle_pressure() {
        let d = Drive::from_pattern(&Pattern::regular(Waveform::Sine, 1.0, 3.5, 5, 0.4).unwrap());
        for t in [0.013, 0.5, 1.77, 3.2, 4.999, 6.5, -0.3] {
            let paper = 3.5 * ((2.0 * std::f64::consts::PI * t).cos() - 1.0);
            assert!((d.pressure(t) - paper).abs() < 1e-12, "{t}");
        }
    }

    /// Dual derivatives against central differences of the real pressure, for every parameter.
    #[test]
    fn derivatives_match_central_differences() {
        let onsets = [0.1, 1.2, 2.05, 3.4];
        let amps = [1.5, 2.2, 1.8];
        let phi = 0.42;
        for w in Waveform::ALL {
            let real = |on: &[f64], am: &[f64], f: f64, t: f64| {
                Drive::new(w, on.to_vec(), am.to_vec(), f).pressure(t)
            };
            for t in [0.3, 0.9, 1.5, 2.0, 2.5, 3.3, 4.0, -0.2] {
                for j in 0..8 {
                    type D = DualSVec64<1>;
                    let seed =
                        |k: usize, v: f64| D::from_parts(v, &[if k == j { 1.0 } else { 0.0 }]);
                    let on: Vec<D> = onsets
                        .iter()
                        .enumerate()
                        .map(|(k, &v)| seed(k, v))
                        .collect();
                    let am: Vec<D> = amps
                        .iter()
                        .enumerate()
                        .map(|(k, &v)| seed(4 + k, v))
                        .collect();
                    let dual = Drive::new(w, on, am, seed(7, phi)).pressure(t).deriv(0);
                    let fd = central(
                        |x| {
                            let (mut on, mut am, mut f) = (onsets, amps, phi);
                            match j {
                                0..=3 => on[j] = x,
                                4..=6 => am[j - 4] = x,
                                _ => f = x,
                            }
                            real(&on, &am, f, t)
                        },
                        match j {
                            0..=3 => onsets[j],
                            4..=6 => amps[j - 4],
                            _ => phi,
                        },
                        1e-6,
                    );
                    assert!(
                        (dual - fd).abs() < 1e-6 * (1.0 + fd.abs()),
                        "{w} t={t} j={j}: {dual} vs {fd}"
                    );
                }
            }
        }
    }

    /// A breath with a pause runs its waveform over its active duration, as a breath of that
    /// length would, and is 0 after it until the next onset, however long the pause.
    #[test]
    fn a_paused_breath_is_a_short_breath_then_zero() {
        for w in Waveform::ALL {
            let on = vec![0.0, 1.1, 61.1, 62.0];
            let active = vec![None, Some(0.9), None];
            let p = Pattern::with_pauses(w, on, vec![1.5, 2.0, 1.8], 0.4, active).unwrap();
            let d = Drive::from_pattern(&p);
            let alone = Drive::new(w, vec![1.1, 2.0], vec![2.0], 0.4);
            for t in [1.2, 1.4, 1.5, 1.8, 1.99] {
                assert!((d.pressure(t) - alone.pressure(t)).abs() < 1e-14, "{w} {t}");
            }
            for t in [2.0 + 1e-9, 2.5, 30.0, 61.0] {
                assert_eq!(d.pressure(t), 0.0, "{w} {t}");
            }
            assert!(
                d.pressure(2.0 - 1e-6).abs() < 1e-4,
                "{w}: continuous into the pause"
            );
            assert!(d.pressure(61.3) < 0.0, "{w}: the next breath");
            let stops = d.stops(0.0, 62.0);
            let inspiration = w.uses_phi().then_some(1.1 + 0.4 * 0.9); // the sine has no kink
            for s in [Some(1.1), inspiration, Some(2.0), Some(61.1)]
                .into_iter()
                .flatten()
            {
                assert!(
                    stops.iter().any(|&x| (x - s).abs() < 1e-12),
                    "{w}: {s} in {stops:?}"
                );
            }
        }
    }

    /// The active duration's dual derivative against central differences, in the breath, in
    /// its pause and in the repeats of a paused first breath before its onset.
    #[test]
    fn active_duration_derivatives_match_central_differences() {
        type D = DualSVec64<1>;
        let on = [0.0, 2.5, 3.4];
        let amps = [1.5, 2.2];
        for w in Waveform::ALL {
            let real = |ta: f64, t: f64| {
                Drive::new(w, on.to_vec(), amps.to_vec(), 0.42)
                    .with_pauses(vec![Some(ta), None])
                    .pressure(t)
            };
            for t in [0.2, 0.5, 0.8, 1.1, 2.0, -2.3, -1.6, 2.7] {
                let dual = Drive::new(
                    w,
                    on.map(D::from).to_vec(),
                    amps.map(D::from).to_vec(),
                    D::from(0.42),
                )
                .with_pauses(vec![Some(D::from_parts(1.2, &[1.0])), None])
                .pressure(t)
                .deriv(0);
                let fd = central(|x| real(x, t), 1.2, 1e-6);
                assert!(
                    (dual - fd).abs() < 1e-6 * (1.0 + fd.abs()),
                    "{w} t={t}: {dual} vs {fd}"
                );
            }
        }
    }

    #[test]
    fn bad_pauses_are_refused() {
        let p = |active: Vec<Option<f64>>| {
            Pattern::with_pauses(
                Waveform::Sine,
                vec![0.0, 1.0, 8.0],
                vec![1.0; 2],
                0.4,
                active,
            )
        };
        let too_long = p(vec![Some(1.5), Some(1.0)]).unwrap_err().to_string();
        assert!(too_long.contains("beyond the next onset"), "{too_long}");
        assert!(
            p(vec![None, None])
                .unwrap_err()
                .to_string()
                .contains("longer")
        );
        assert!(
            p(vec![None, Some(0.1)])
                .unwrap_err()
                .to_string()
                .contains("shorter")
        );
        assert!(p(vec![None, Some(f64::NAN)]).is_err());
        assert!(p(vec![None]).is_err());
        assert!(p(vec![None, Some(1.0)]).is_ok());
    }

    #[test]
    fn stops_cover_the_kinks_and_the_repeats() {
        let d = Drive::new(
            Waveform::LinearExponential,
            vec![1.0, 2.0, 3.5],
            vec![1.0, 1.0],
            0.5,
        );
        assert_eq!(
            d.stops(-0.5, 6.0),
            [0.0, 0.5, 1.0, 1.5, 2.0, 2.75, 3.5, 4.25, 5.0, 5.75]
        );
        assert!(d.stops(10.0, 11.0).iter().all(|&t| t > 10.0 && t <= 11.0));
    }

    #[test]
    fn bad_patterns_are_refused() {
        let p = |on: Vec<f64>, am: Vec<f64>, phi| Pattern::new(Waveform::Sine, on, am, phi);
        assert!(
            p(vec![0.0, 0.1], vec![1.0], 0.4)
                .unwrap_err()
                .to_string()
                .contains("shorter")
        );
        assert!(
            p(vec![0.0, 6.0], vec![1.0], 0.4)
                .unwrap_err()
                .to_string()
                .contains("longer")
        );
        assert!(
            p(vec![0.0, 1.0], vec![0.0], 0.4)
                .unwrap_err()
                .to_string()
                .contains("> 0")
        );
        assert!(p(vec![0.0, 1.0], vec![1.0], 0.0).is_err());
        assert!(p(vec![0.0], vec![], 0.4).is_err());
        assert!(
            p(vec![1.0, 0.5], vec![1.0], 0.4)
                .unwrap_err()
                .to_string()
                .contains("increase")
        );
    }
}
