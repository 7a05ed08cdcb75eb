//! Any model with a muscle drive breathing a recorded pattern ([`Pattern`]): its own
//! parameters, then the pattern's (`phi`, `onset0` … `onsetN`, `A0` … `A{N−1}`, `T{i}`, the
//! active duration of each breath `i` a pause follows, and a spline's coefficients `rise1` …
//! `fall1` …), starting from
//! its static balance (exact in every scalar) some breaths before the first onset, breathing
//! like the first breath until then.
//!
//! A model gives its right-hand side and observables at a given muscle pressure ([`Driven`]);
//! [`Breathed`] puts the pattern's pressure there, in dual numbers too, so the onsets,
//! amplitudes and φ carry exact derivatives. [`Breathable`] is what the breath-by-breath
//! pipelines need of any model: the lung, whose own instance breathes a pattern, and every
//! [`Driven`] model through [`Breathed`].
//!
//! ```
//! use neolung::breathing::{Pattern, Waveform};
//! use neolung::model::{ParametricModel, solve};
//! use neolung::models::breathed::Breathable;
//! use neolung::models::catalogue::Catalogued;
//! use neolung::models::foster::Foster;
//! let p = Pattern::new(Waveform::Sine, vec![0.0, 1.1, 2.0], vec![1.7, 2.1], 0.4).unwrap();
//! let m = Foster::scenario("treated-cpap0").unwrap().breathe(p, 3.0);
//! assert_eq!(m.parameter_names().len(), 23 + 1 + 3 + 2);
//! let sol = solve(&m, &m.parameter_values(), &[0.3, 1.4], &Default::default()).unwrap();
//! assert!(sol.observables[0][0] > 0.0 && sol.observables[0][1] > 0.0); // inspiring
//! ```

use crate::breathing::{BreathingError, Drive, Pattern};
use crate::model::{Dispatch, ModelError, ParametricModel, StateCount};
use crate::models::catalogue::Catalogued;
use crate::ode::{RhsError, Side, TimeTerms};
use crate::scalar::Scalar;

/// A breathing pattern as part of a model: the pattern's values are parameters after the
/// model's own (`phi`, `onset0` … `onsetN`, `A0` … `A{N−1}`, then `T{i}` for each breath `i` a
/// pause follows: its active duration, then a spline's coefficients
/// ([`spline::names`](crate::breathing::spline::names))); the model starts from its static
/// balance at
/// [`start`](Self::start), breathing like the first breath until its onset.
///
/// An onset parameter is the onset's time after its *anchor*, one second before the pattern's
/// own onset (so its value is 1 s at the pattern, and positive): relative sensitivities and
/// fitted steps are then those of a time in seconds wherever the recording's clock starts.
///
/// ```
/// use neolung::breathing::{Pattern, Waveform};
/// use neolung::models::breathed::Breathing;
/// let b = Breathing::new(Pattern::regular(Waveform::Sine, 1.0, 3.5, 2, 0.4).unwrap(), 3.0);
/// assert_eq!((b.start(), b.onset_of(1, 1.25)), (-3.0, 1.25));
/// assert_eq!(b.names(), ["phi", "onset0", "onset1", "onset2", "A0", "A1"]);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Breathing {
    pattern: Pattern,
    anchors: Vec<f64>,
    /// The breaths a pause follows, whose active durations are parameters (in this order).
    paused: Vec<usize>,
    start: f64,
}

impl Breathing {
    /// `pattern`, starting `warmup` durations of its first breath before its first onset.
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::models::breathed::Breathing;
    /// let p = Pattern::new(Waveform::Sine, vec![10.0, 12.0], vec![3.5], 0.4).unwrap();
    /// assert_eq!(Breathing::new(p, 1.5).start(), 7.0);
    /// ```
    pub fn new(pattern: Pattern, warmup: f64) -> Self {
        let onsets = pattern.onsets();
        let first = onsets.first().copied().unwrap_or(0.0);
        let start = first - warmup.max(0.0) * pattern.duration(0).unwrap_or(1.0);
        let anchors = onsets.iter().map(|t| t - 1.0).collect();
        let paused = (pattern.active_durations().iter().enumerate())
            .filter_map(|(i, t)| t.map(|_| i))
            .collect();
        Breathing {
            pattern,
            anchors,
            paused,
            start,
        }
    }

    /// The pattern at its own values.
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::models::breathed::Breathing;
    /// let b = Breathing::new(Pattern::regular(Waveform::Sine, 1.0, 3.5, 2, 0.4).unwrap(), 3.0);
    /// assert_eq!(b.pattern().breaths(), 2);
    /// ```
    pub fn pattern(&self) -> &Pattern {
        &self.pattern
    }

    /// Onset `i` (s) of an onset parameter's value.
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::models::breathed::Breathing;
    /// let b = Breathing::new(Pattern::regular(Waveform::Sine, 1.0, 3.5, 2, 0.4).unwrap(), 3.0);
    /// assert_eq!(b.onset_of(1, 1.0), 1.0); // the pattern's own onset
    /// ```
    pub fn onset_of(&self, i: usize, value: f64) -> f64 {
        self.anchors.get(i).map_or(f64::NAN, |a| a + value)
    }

    /// The model's start time (s).
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::models::breathed::Breathing;
    /// let b = Breathing::new(Pattern::regular(Waveform::Sine, 1.0, 3.5, 2, 0.4).unwrap(), 2.0);
    /// assert_eq!(b.start(), -2.0);
    /// ```
    pub fn start(&self) -> f64 {
        self.start
    }

    /// The same breathing starting no later than `t` (from the static balance there): for
    /// outputs before the warm-up would begin.
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::models::breathed::Breathing;
    /// let p = Pattern::new(Waveform::Sine, vec![10.0, 11.0], vec![3.5], 0.4).unwrap();
    /// assert_eq!(Breathing::new(p, 3.0).starting_by(0.0).start(), 0.0);
    /// ```
    pub fn starting_by(mut self, t: f64) -> Self {
        self.start = self.start.min(t);
        self
    }

    /// How many parameters the pattern adds: φ, the onsets, the amplitudes, the active
    /// durations of the breaths a pause follows and a spline's coefficients.
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::models::breathed::Breathing;
    /// let b = Breathing::new(Pattern::regular(Waveform::Sine, 1.0, 3.5, 4, 0.4).unwrap(), 3.0);
    /// assert_eq!(b.count(), 1 + 5 + 4);
    /// ```
    pub fn count(&self) -> usize {
        self.coefficient_offset(0) + self.pattern.waveform().coefficients()
    }

    /// The position of a spline's coefficient `k` among the pattern's parameters (φ is at 0):
    /// last, after the active durations.
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::models::breathed::Breathing;
    /// let b = Breathing::new(Pattern::regular(Waveform::Spline(4), 1.0, 3.5, 2, 0.4).unwrap(), 3.0);
    /// assert_eq!((b.coefficient_offset(1), b.count()), (1 + 3 + 2 + 1, 1 + 3 + 2 + 4));
    /// assert_eq!(b.names()[b.coefficient_offset(2)], "fall1");
    /// ```
    pub fn coefficient_offset(&self, k: usize) -> usize {
        1 + self.anchors.len() + self.pattern.breaths() + self.paused.len() + k
    }

    /// The breaths a pause follows, in the order of their active-duration parameters.
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::models::breathed::Breathing;
    /// let on = vec![0.0, 1.0, 6.0, 7.0];
    /// let p = Pattern::with_pauses(Waveform::Sine, on, vec![3.5; 3], 0.4, vec![None, Some(1.2), None]).unwrap();
    /// let b = Breathing::new(p, 3.0);
    /// assert_eq!((b.paused(), b.count()), (&[1][..], 1 + 4 + 3 + 1));
    /// ```
    pub fn paused(&self) -> &[usize] {
        &self.paused
    }

    /// The position of the `k`-th paused breath's active duration among the pattern's
    /// parameters (φ is at 0): after the amplitudes.
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::models::breathed::Breathing;
    /// let on = vec![0.0, 1.0, 6.0, 7.0];
    /// let p = Pattern::with_pauses(Waveform::Sine, on, vec![3.5; 3], 0.4, vec![None, Some(1.2), None]).unwrap();
    /// let b = Breathing::new(p, 3.0);
    /// assert_eq!(b.names()[b.active_offset(0)], "T1");
    /// ```
    pub fn active_offset(&self, k: usize) -> usize {
        1 + self.anchors.len() + self.pattern.breaths() + k
    }

    /// The position of onset `i` among the pattern's parameters (φ is at 0).
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::models::breathed::Breathing;
    /// let b = Breathing::new(Pattern::regular(Waveform::Sine, 1.0, 3.5, 4, 0.4).unwrap(), 3.0);
    /// assert_eq!((b.onset_offset(0), b.amplitude_offset(0)), (1, 6));
    /// ```
    pub fn onset_offset(&self, i: usize) -> usize {
        1 + i
    }

    /// The position of amplitude `i` among the pattern's parameters (φ is at 0).
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::models::breathed::Breathing;
    /// let b = Breathing::new(Pattern::regular(Waveform::Sine, 1.0, 3.5, 2, 0.4).unwrap(), 3.0);
    /// assert_eq!(b.amplitude_offset(1), 1 + 3 + 1);
    /// ```
    pub fn amplitude_offset(&self, i: usize) -> usize {
        1 + self.anchors.len() + i
    }

    /// The pattern's parameter names.
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::models::breathed::Breathing;
    /// let b = Breathing::new(Pattern::regular(Waveform::Sine, 1.0, 3.5, 1, 0.4).unwrap(), 3.0);
    /// assert_eq!(b.names(), ["phi", "onset0", "onset1", "A0"]);
    /// ```
    pub fn names(&self) -> Vec<String> {
        let mut names = vec!["phi".to_string()];
        names.extend((0..self.anchors.len()).map(|i| format!("onset{i}")));
        names.extend((0..self.pattern.breaths()).map(|i| format!("A{i}")));
        names.extend(self.paused.iter().map(|i| format!("T{i}")));
        names.extend(crate::breathing::spline::names(
            self.pattern.waveform().coefficients(),
        ));
        names
    }

    /// The pattern's parameter values.
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::models::breathed::Breathing;
    /// let b = Breathing::new(Pattern::regular(Waveform::Sine, 1.0, 3.5, 1, 0.4).unwrap(), 3.0);
    /// assert_eq!(b.values(), [0.4, 1.0, 1.0, 3.5]);
    /// ```
    pub fn values(&self) -> Vec<f64> {
        let mut v = vec![self.pattern.phi()];
        v.extend((self.pattern.onsets().iter().zip(&self.anchors)).map(|(t, a)| t - a));
        v.extend_from_slice(self.pattern.amplitudes());
        let active = self.pattern.active_durations();
        v.extend(
            (self.paused.iter()).map(|&i| active.get(i).copied().flatten().unwrap_or(f64::NAN)),
        );
        v.extend_from_slice(self.pattern.coefficients());
        v
    }

    /// The drive of the pattern's parameter values `p` (φ first), checked as a pattern.
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::models::breathed::Breathing;
    /// let b = Breathing::new(Pattern::regular(Waveform::Sine, 1.0, 3.5, 1, 0.4).unwrap(), 3.0);
    /// assert!((b.drive(&b.values()).unwrap().pressure(0.5) + 7.0).abs() < 1e-12);
    /// assert!(b.drive(&[0.4, 1.0, -0.5, 3.5]).is_err()); // onset 1 before onset 0
    /// ```
    pub fn drive<D: Scalar>(&self, p: &[D]) -> Result<Drive<D>, ModelError> {
        let count = self.count();
        if p.len() != count {
            return Err(ModelError::ParameterCount {
                expected: count,
                got: p.len(),
            });
        }
        let at = |i: usize| p.get(i).copied().unwrap_or(D::from(f64::NAN));
        let phi = at(0);
        let onsets: Vec<D> = (self.anchors.iter().enumerate())
            .map(|(i, &anchor)| at(self.onset_offset(i)) + anchor)
            .collect();
        let n = self.pattern.breaths();
        let amps: Vec<D> = (0..n).map(|i| at(self.amplitude_offset(i))).collect();
        let mut active: Vec<Option<D>> = vec![None; n];
        for (k, &i) in self.paused.iter().enumerate() {
            if let Some(slot) = active.get_mut(i) {
                *slot = Some(at(self.active_offset(k)));
            }
        }
        let waveform = self.pattern.waveform();
        let shape: Vec<D> = (0..waveform.coefficients())
            .map(|k| at(self.coefficient_offset(k)))
            .collect();
        let checked = Pattern::with_pauses(
            waveform,
            onsets.iter().map(|v| v.re()).collect(),
            amps.iter().map(|v| v.re()).collect(),
            phi.re(),
            active.iter().map(|t| t.map(|t| t.re())).collect(),
        );
        let checked = match shape.is_empty() {
            true => checked,
            false => {
                checked.and_then(|p| p.with_coefficients(shape.iter().map(|c| c.re()).collect()))
            }
        };
        checked.map_err(|e| ModelError::cause(PatternRefused(e)))?;
        let drive = Drive::new(waveform, onsets, amps, phi).with_pauses(active);
        Ok(drive.with_coefficients(shape))
    }

    /// Where the pattern's parameter at `offset` (φ at 0) acts, if not everywhere: an onset
    /// on the breaths it ends and starts, an amplitude or an active duration on its breath
    /// (with its pause); φ and a spline's coefficients act on every breath.
    ///
    /// ```
    /// use neolung::breathing::{Drive, Pattern, Waveform};
    /// use neolung::models::breathed::Breathing;
    /// let p = Pattern::regular(Waveform::Sine, 1.0, 3.5, 4, 0.4).unwrap();
    /// let (b, d) = (Breathing::new(p.clone(), 3.0), Drive::from_pattern(&p));
    /// assert_eq!(b.support(&d, b.amplitude_offset(1)), Some((1.0, 2.0)));
    /// assert_eq!(b.support(&d, 0), None); // φ acts on every breath
    /// ```
    pub fn support(&self, drive: &Drive<f64>, offset: usize) -> Option<(f64, f64)> {
        let onsets = self.anchors.len();
        match offset.checked_sub(1)? {
            i if i < onsets => Some(drive.onset_support(i)),
            i if i < onsets + self.pattern.breaths() => Some(drive.amplitude_support(i - onsets)),
            i if i + 1 < self.coefficient_offset(0) => {
                let k = i - onsets - self.pattern.breaths();
                Some(drive.amplitude_support(*self.paused.get(k)?))
            }
            _ => None,
        }
    }
}

/// The parameters a breathing pattern sets in place of the model's regular drive (the
/// amplitude A_mus and the rate RR): a breath-by-breath fit does not estimate them.
///
/// ```
/// assert_eq!(neolung::models::breathed::PATTERN_SETS, ["Amus", "RR"]);
/// ```
pub const PATTERN_SETS: [&str; 2] = ["Amus", "RR"];

/// A model whose muscle pressure can be given: its right-hand side and observables at a
/// muscle pressure P_mus (cmH2O) in place of its own regular drive.
///
/// ```
/// use neolung::model::ParametricModel;
/// use neolung::models::breathed::Driven;
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::foster::Foster;
/// use neolung::ode::Side;
/// let m = Foster::scenario("treated-cpap0").unwrap();
/// let c = m.constants(&m.parameter_values()).unwrap();
/// let y = m.initial_state(&c);
/// // At t = 0 the regular drive is 0: the same right-hand side.
/// assert_eq!(m.rhs_with(&c, 0.0, 0.0, &y, Side::Auto).unwrap(), m.rhs(&c, 0.0, &y, Side::Auto).unwrap());
/// ```
pub trait Driven<const N: usize>: Catalogued<N> {
    /// The right-hand side at time `t` with muscle pressure `pmus`.
    ///
    /// ```
    /// use neolung::model::ParametricModel;
    /// use neolung::models::breathed::Driven;
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::taa::Taa;
    /// use neolung::ode::Side;
    /// let m = Taa::scenario("baseline").unwrap();
    /// let c = m.constants(&m.parameter_values()).unwrap();
    /// let y = m.initial_state(&c);
    /// assert!(m.rhs_with(&c, -2.0, 0.0, &y, Side::Auto).unwrap()[0] > 0.0); // inspiring
    /// ```
    fn rhs_with<D: Scalar>(
        &self,
        c: &Self::Constants<D>,
        pmus: D,
        t: f64,
        y: &[D; N],
        side: Side,
    ) -> Result<[D; N], RhsError>;

    /// The observables at time `t` with muscle pressure `pmus`, as
    /// [`observables`](ParametricModel::observables) names them.
    ///
    /// ```
    /// use neolung::model::ParametricModel;
    /// use neolung::models::breathed::Driven;
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::taa::Taa;
    /// let m = Taa::scenario("baseline").unwrap();
    /// let c = m.constants(&m.parameter_values()).unwrap();
    /// let y = m.initial_state(&c);
    /// assert_eq!(m.observables_with(&c, 0.0, 0.0, &y).unwrap(), m.observables(&c, 0.0, &y).unwrap());
    /// ```
    fn observables_with<D: Scalar>(
        &self,
        c: &Self::Constants<D>,
        pmus: D,
        t: f64,
        y: &[D; N],
    ) -> Result<Vec<D>, ModelError>;

    /// The same algebraic quantities as [`series`](Catalogued::series), with muscle pressure
    /// `pmus`.
    ///
    /// ```
    /// use neolung::model::ParametricModel;
    /// use neolung::models::breathed::Driven;
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::foster::Foster;
    /// let m = Foster::scenario("treated-cpap0").unwrap();
    /// let c = m.constants(&m.parameter_values()).unwrap();
    /// let y = m.initial_state(&c);
    /// assert_eq!(m.series_with(&c, -1.0, 0.0, &y).unwrap()[1], -1.0); // P_mus
    /// ```
    fn series_with(
        &self,
        c: &Self::Constants<f64>,
        pmus: f64,
        t: f64,
        y: &[f64; N],
    ) -> Result<Vec<f64>, ModelError>;
}

/// A [`Driven`] model breathing a [`Breathing`] pattern, from its static balance.
///
/// ```
/// use neolung::breathing::{Pattern, Waveform};
/// use neolung::model::ParametricModel;
/// use neolung::models::breathed::{Breathed, Breathing};
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::taa::Taa;
/// let p = Pattern::regular(Waveform::Sine, 1.0, 4.4, 3, 0.4).unwrap();
/// let m = Breathed::new(Taa::scenario("baseline").unwrap(), Breathing::new(p, 3.0)).unwrap();
/// assert_eq!(m.start_time(), -3.0);
/// assert_eq!(m.parameter_names()[29], "phi");
/// ```
#[derive(Clone, Debug)]
pub struct Breathed<M> {
    model: M,
    breathing: Breathing,
}

/// [`Breathed`]'s constants: the model's and the pattern's drive.
///
/// ```
/// use neolung::breathing::{Pattern, Waveform};
/// use neolung::model::ParametricModel;
/// use neolung::models::breathed::{Breathable, BreathedConstants};
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::foster::Foster;
/// let p = Pattern::regular(Waveform::Sine, 1.0, 1.85, 2, 0.4).unwrap();
/// let m = Foster::scenario("treated-cpap0").unwrap().breathe(p, 3.0);
/// let c: BreathedConstants<_, f64> = m.constants(&m.parameter_values()).unwrap();
/// assert!((c.drive.pressure(0.5) + 3.7).abs() < 1e-12);
/// ```
#[derive(Clone, Debug)]
pub struct BreathedConstants<C, D> {
    /// The model's constants.
    pub model: C,
    /// The pattern's muscle drive.
    pub drive: Drive<D>,
}

impl<M> Breathed<M> {
    /// `model` breathing `breathing`, starting at its static balance (any fixed initial P_el
    /// is let go: the pattern's warm-up starts at rest).
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::models::breathed::{Breathed, Breathing};
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::foster::Foster;
    /// let p = Pattern::regular(Waveform::Sine, 1.0, 1.85, 2, 0.4).unwrap();
    /// let m = Foster::scenario("treated-cpap0").unwrap().with_initial_pel(Some(3.0)).unwrap();
    /// let b = Breathed::new(m, Breathing::new(p, 3.0)).unwrap();
    /// assert_eq!(b.inner().initial_pel(), None);
    /// ```
    pub fn new<const N: usize>(model: M, breathing: Breathing) -> Result<Self, ModelError>
    where
        M: Driven<N>,
    {
        Ok(Breathed {
            model: model.with_initial_pel(None)?,
            breathing,
        })
    }

    /// The model that breathes.
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::models::breathed::Breathable;
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::foster::Foster;
    /// let p = Pattern::regular(Waveform::Sine, 1.0, 1.85, 2, 0.4).unwrap();
    /// let m = Foster::scenario("treated-cpap0").unwrap().breathe(p, 3.0);
    /// assert_eq!(m.inner().values().len(), 23);
    /// ```
    pub fn inner(&self) -> &M {
        &self.model
    }

    /// The pattern it breathes.
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::models::breathed::Breathable;
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::foster::Foster;
    /// let p = Pattern::regular(Waveform::Sine, 1.0, 1.85, 2, 0.4).unwrap();
    /// let m = Foster::scenario("treated-cpap0").unwrap().breathe(p, 3.0);
    /// assert_eq!(m.breathing().pattern().breaths(), 2);
    /// ```
    pub fn breathing(&self) -> &Breathing {
        &self.breathing
    }

    /// The position of φ in the parameter vector: after the model's own.
    fn phi_index<const N: usize>(&self) -> usize
    where
        M: ParametricModel<N>,
    {
        self.model.parameter_values().len()
    }
}

impl<M: Driven<N>, const N: usize> ParametricModel<N> for Breathed<M>
where
    StateCount<N>: Dispatch,
{
    type Constants<D: Scalar> = BreathedConstants<M::Constants<D>, D>;

    fn parameter_names(&self) -> Vec<String> {
        let mut names = self.model.parameter_names();
        names.extend(self.breathing.names());
        names
    }

    fn parameter_values(&self) -> Vec<f64> {
        let mut values = self.model.parameter_values();
        values.extend(self.breathing.values());
        values
    }

    fn constants<D: Scalar>(&self, p: &[D]) -> Result<Self::Constants<D>, ModelError> {
        let k = self.phi_index();
        let (Some(own), Some(pattern)) = (p.get(..k), p.get(k..)) else {
            return Err(ModelError::ParameterCount {
                expected: k + self.breathing.count(),
                got: p.len(),
            });
        };
        Ok(BreathedConstants {
            drive: self.breathing.drive(pattern)?,
            model: self.model.constants(own)?,
        })
    }

    fn map_constants<D: Scalar, E: Scalar>(
        c: &Self::Constants<D>,
        f: impl Fn(D) -> E,
    ) -> Self::Constants<E> {
        BreathedConstants {
            model: M::map_constants(&c.model, &f),
            drive: c.drive.map(&f),
        }
    }

    fn initial_state<D: Scalar>(&self, c: &Self::Constants<D>) -> [D; N] {
        self.model.initial_state(&c.model)
    }

    #[inline(always)]
    fn rhs<D: Scalar>(
        &self,
        c: &Self::Constants<D>,
        t: f64,
        y: &[D; N],
        side: Side,
    ) -> Result<[D; N], RhsError> {
        self.model
            .rhs_with(&c.model, c.drive.pressure(t), t, y, side)
    }

    fn switch(&self, c: &Self::Constants<f64>, t: f64, y: &[f64; N]) -> Option<f64> {
        self.model.switch(&c.model, t, y)
    }

    fn derivative_switch(&self, c: &Self::Constants<f64>, t: f64, y: &[f64; N]) -> Option<f64> {
        self.model.derivative_switch(&c.model, t, y)
    }

    fn time_terms(&self, c: &Self::Constants<f64>, t: f64) -> TimeTerms {
        TimeTerms::with(t, [c.drive.pressure(t), 0.0])
    }

    fn rhs_at(
        &self,
        c: &Self::Constants<f64>,
        terms: &TimeTerms,
        y: &[f64; N],
        side: Side,
    ) -> Result<[f64; N], RhsError> {
        let pmus = terms.values().first().copied().unwrap_or(f64::NAN);
        self.model.rhs_with(&c.model, pmus, terms.t(), y, side)
    }

    fn start_time(&self) -> f64 {
        self.breathing.start
    }

    fn stops(&self, c: &Self::Constants<f64>, from: f64, to: f64) -> Vec<f64> {
        let mut stops = c.drive.stops(from, to);
        stops.extend(self.model.stops(&c.model, from, to));
        stops.sort_by(f64::total_cmp);
        stops.dedup();
        stops
    }

    fn support(&self, c: &Self::Constants<f64>, index: usize) -> Option<(f64, f64)> {
        let offset = index.checked_sub(self.phi_index())?;
        self.breathing.support(&c.drive, offset)
    }

    fn observable_names(&self) -> Vec<String> {
        self.model.observable_names()
    }

    fn observables<D: Scalar>(
        &self,
        c: &Self::Constants<D>,
        t: f64,
        y: &[D; N],
    ) -> Result<Vec<D>, ModelError> {
        self.model
            .observables_with(&c.model, c.drive.pressure(t), t, y)
    }
}

/// What the breath-by-breath pipelines need of a model: the same model breathing a pattern
/// (its own parameters, then φ, the onsets and the amplitudes), and that pattern's place in it.
///
/// ```
/// use neolung::breathing::{Pattern, Waveform};
/// use neolung::models::breathed::Breathable;
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::lung::LungModel;
/// let p = Pattern::regular(Waveform::Sine, 1.0, 3.5, 3, 0.4).unwrap();
/// let m = LungModel::scenario("high-none").unwrap().breathe(p, 3.0);
/// let (b, phi) = LungModel::pattern_of(&m).unwrap();
/// assert_eq!((b.pattern().breaths(), phi), (3, 27));
/// ```
pub trait Breathable<const N: usize>: Catalogued<N> {
    /// The model breathing a pattern.
    type Breathing: ParametricModel<N> + Clone + std::fmt::Debug + Send + Sync;

    /// The same model breathing `pattern` from its static balance, `warmup` durations of the
    /// first breath before its first onset; A_mus and RR no longer set the drive.
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::model::ParametricModel;
    /// use neolung::models::breathed::Breathable;
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::taa::Taa;
    /// let p = Pattern::regular(Waveform::Sine, 1.0, 4.4, 3, 0.4).unwrap();
    /// let m = Taa::scenario("baseline").unwrap().breathe(p, 2.0);
    /// assert_eq!(m.start_time(), -2.0);
    /// ```
    fn breathe(self, pattern: Pattern, warmup: f64) -> Self::Breathing;

    /// The pattern a breathing model breathes, and the position of φ in its parameters (the
    /// onsets and amplitudes follow, as [`Breathing::onset_offset`] and
    /// [`Breathing::amplitude_offset`] place them).
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::models::breathed::Breathable;
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::foster::Foster;
    /// let p = Pattern::regular(Waveform::Sine, 1.0, 1.85, 3, 0.4).unwrap();
    /// let m = Foster::scenario("treated-cpap0").unwrap().breathe(p, 3.0);
    /// assert_eq!(Foster::pattern_of(&m).unwrap().1, 23);
    /// ```
    fn pattern_of(m: &Self::Breathing) -> Option<(&Breathing, usize)>;

    /// The same breathing model starting no later than `t`.
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::model::ParametricModel;
    /// use neolung::models::breathed::Breathable;
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::foster::Foster;
    /// let p = Pattern::new(Waveform::Sine, vec![10.0, 11.0], vec![1.85], 0.4).unwrap();
    /// let m = Foster::scenario("treated-cpap0").unwrap().breathe(p, 3.0);
    /// assert_eq!(Foster::starting_by(m, 0.0).start_time(), 0.0);
    /// ```
    fn starting_by(m: Self::Breathing, t: f64) -> Self::Breathing;

    /// The algebraic quantities of [`series`](Catalogued::series) of a breathing model, at
    /// muscle pressure `pmus` (the pattern's own, as [`Drive::from_pattern`] gives it).
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::model::ParametricModel;
    /// use neolung::models::breathed::Breathable;
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::foster::Foster;
    /// let p = Pattern::regular(Waveform::Sine, 1.0, 1.85, 3, 0.4).unwrap();
    /// let m = Foster::scenario("treated-cpap0").unwrap().breathe(p, 3.0);
    /// let c = m.constants(&m.parameter_values()).unwrap();
    /// let s = Foster::breathing_series(&m, &c, -3.7, 0.5, &m.initial_state(&c)).unwrap();
    /// assert_eq!(s[1], -3.7); // P_mus
    /// ```
    fn breathing_series(
        m: &Self::Breathing,
        c: &<Self::Breathing as ParametricModel<N>>::Constants<f64>,
        pmus: f64,
        t: f64,
        y: &[f64; N],
    ) -> Result<Vec<f64>, ModelError>;
}

macro_rules! breathable_through_drive {
    ($model:ty, $n:expr) => {
        impl Breathable<{ $n }> for $model {
            type Breathing = Breathed<$model>;

            fn breathe(self, pattern: Pattern, warmup: f64) -> Breathed<$model> {
                Breathed {
                    model: self.without_initial_pel(),
                    breathing: Breathing::new(pattern, warmup),
                }
            }

            fn pattern_of(m: &Breathed<$model>) -> Option<(&Breathing, usize)> {
                Some((&m.breathing, m.phi_index()))
            }

            fn starting_by(mut m: Breathed<$model>, t: f64) -> Breathed<$model> {
                m.breathing = m.breathing.starting_by(t);
                m
            }

            fn breathing_series(
                m: &Breathed<$model>,
                c: &BreathedConstants<<$model as ParametricModel<{ $n }>>::Constants<f64>, f64>,
                pmus: f64,
                t: f64,
                y: &[f64; $n],
            ) -> Result<Vec<f64>, ModelError> {
                m.model.series_with(&c.model, pmus, t, y)
            }
        }
    };
}

breathable_through_drive!(crate::models::foster::Foster, 4);
breathable_through_drive!(crate::models::taa::Taa, 5);

/// A pattern the fitted onsets, amplitudes, active durations or φ make invalid, named as such.
#[derive(Debug, thiserror::Error)]
#[error("breathing pattern: {0}")]
struct PatternRefused(#[source] BreathingError);
