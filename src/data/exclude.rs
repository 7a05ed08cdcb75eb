//! Stretches of a recording left out of a fit's residuals: artefacts of movement or crying,
//! a disconnection. The model still runs through them (its solve is continuous), so the
//! breaths after a stretch start from the state the model reached.
//!
//! ```
//! use neolung::data::exclude::Exclusions;
//! let ex = Exclusions::new(vec![(12.0, 14.5), (3.0, 4.0)], (0.0, 30.0)).unwrap();
//! assert_eq!(ex.intervals(), [(3.0, 4.0), (12.0, 14.5)]); // in time order
//! assert!(ex.contains(13.0) && !ex.contains(14.5));
//! assert!(Exclusions::new(vec![(5.0, 2.0)], (0.0, 30.0)).is_err()); // reversed
//! ```

use super::Recording;

/// Checked, non-overlapping stretches `[a, b)` inside a recording, in time order.
///
/// ```
/// use neolung::data::exclude::Exclusions;
/// assert!(Exclusions::none().intervals().is_empty());
/// ```
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Exclusions(Vec<(f64, f64)>);

/// Why stretches cannot be excluded.
///
/// ```
/// use neolung::data::exclude::{ExcludeError, Exclusions};
/// let e = Exclusions::new(vec![(1.0, 3.0), (2.0, 4.0)], (0.0, 10.0)).unwrap_err();
/// assert!(matches!(e, ExcludeError::Overlapping { .. }));
/// assert!(e.to_string().contains("overlaps"));
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ExcludeError {
    /// An interval whose end is not after its start, or not finite.
    #[error("exclude {0},{1}: the stretch must be two increasing times (s)")]
    Reversed(f64, f64),
    /// Two intervals that overlap.
    #[error("exclude {0:?} overlaps exclude {1:?}: join them into one stretch")]
    Overlapping((f64, f64), (f64, f64)),
    /// An interval reaching outside the recording.
    #[error("exclude {a},{b} reaches outside the recording (t = {first} … {last} s)")]
    Outside {
        /// Its start.
        a: f64,
        /// Its end.
        b: f64,
        /// The recording's first time.
        first: f64,
        /// Its last time.
        last: f64,
    },
    /// Every sample excluded.
    #[error("the excluded stretches cover the whole recording: nothing is left to fit")]
    Everything,
}

impl Exclusions {
    /// No stretch excluded.
    ///
    /// ```
    /// assert!(!neolung::data::exclude::Exclusions::none().contains(1.0));
    /// ```
    pub fn none() -> Exclusions {
        Exclusions(Vec::new())
    }

    /// `intervals` `(a, b)` checked against each other and against the recording's span
    /// `(first, last)`: each increasing, inside the span, none overlapping another.
    ///
    /// ```
    /// use neolung::data::exclude::Exclusions;
    /// assert!(Exclusions::new(vec![(25.0, 31.0)], (0.0, 30.0)).is_err()); // past the end
    /// assert!(Exclusions::new(vec![(0.0, 30.0)], (0.0, 30.0)).is_err()); // everything
    /// ```
    pub fn new(
        mut intervals: Vec<(f64, f64)>,
        (first, last): (f64, f64),
    ) -> Result<Exclusions, ExcludeError> {
        if let Some(&(a, b)) =
            (intervals.iter()).find(|(a, b)| !(a.is_finite() && b.is_finite() && a < b))
        {
            return Err(ExcludeError::Reversed(a, b));
        }
        if let Some(&(a, b)) = intervals.iter().find(|(a, b)| *a < first || *b > last) {
            return Err(ExcludeError::Outside { a, b, first, last });
        }
        intervals.sort_by(|x, y| x.0.total_cmp(&y.0));
        if let Some(&[x, y]) = intervals
            .windows(2)
            .find(|w| matches!(w, [x, y] if y.0 < x.1))
        {
            return Err(ExcludeError::Overlapping(x, y));
        }
        let ex = Exclusions(intervals);
        if ex.covered((first, last)) >= 1.0 - 1e-12 {
            return Err(ExcludeError::Everything);
        }
        Ok(ex)
    }

    /// `intervals` checked against `rec`'s span (as [`new`](Self::new) checks them).
    ///
    /// ```
    /// use neolung::data::Recording;
    /// use neolung::data::exclude::Exclusions;
    /// let r = Recording::parse("r.csv", "t,flow,ppl\n0,1,2\n1,2,3\n2,3,4\n").unwrap();
    /// assert!(Exclusions::of(vec![(0.5, 1.5)], &r).is_ok());
    /// assert!(Exclusions::of(vec![(1.5, 2.5)], &r).is_err()); // past the last sample
    /// ```
    pub fn of(intervals: Vec<(f64, f64)>, rec: &Recording) -> Result<Exclusions, ExcludeError> {
        let at = |t: Option<&f64>| t.copied().unwrap_or(0.0);
        Exclusions::new(intervals, (at(rec.t.first()), at(rec.t.last())))
    }

    /// The stretches, in time order.
    ///
    /// ```
    /// use neolung::data::exclude::Exclusions;
    /// assert_eq!(Exclusions::new(vec![(1.0, 2.0)], (0.0, 5.0)).unwrap().intervals(), [(1.0, 2.0)]);
    /// ```
    pub fn intervals(&self) -> &[(f64, f64)] {
        &self.0
    }

    /// Whether time `t` lies in a stretch (`a ≤ t < b`).
    ///
    /// ```
    /// use neolung::data::exclude::Exclusions;
    /// let ex = Exclusions::new(vec![(1.0, 2.0)], (0.0, 5.0)).unwrap();
    /// assert!(ex.contains(1.0) && !ex.contains(2.0));
    /// ```
    pub fn contains(&self, t: f64) -> bool {
        self.0.iter().any(|&(a, b)| t >= a && t < b)
    }

    /// The share of `[from, to)` the stretches cover.
    ///
    /// ```
    /// use neolung::data::exclude::Exclusions;
    /// let ex = Exclusions::new(vec![(1.0, 2.0)], (0.0, 5.0)).unwrap();
    /// assert_eq!(ex.covered((1.5, 3.5)), 0.25);
    /// ```
    pub fn covered(&self, (from, to): (f64, f64)) -> f64 {
        if to <= from {
            return 0.0;
        }
        let inside: f64 = (self.0.iter())
            .map(|&(a, b)| (b.min(to) - a.max(from)).max(0.0))
            .sum();
        inside / (to - from)
    }
}

impl Recording {
    /// The recording without the samples in the excluded stretches.
    ///
    /// ```
    /// use neolung::data::Recording;
    /// use neolung::data::exclude::Exclusions;
    /// let r = Recording::parse("r.csv", "t,flow,ppl\n0,1,2\n1,2,3\n2,3,4\n3,4,5\n").unwrap();
    /// let kept = r.without(&Exclusions::new(vec![(0.5, 2.5)], (0.0, 3.0)).unwrap());
    /// assert_eq!(kept.t, [0.0, 3.0]);
    /// assert_eq!(kept.signal("ppl").unwrap(), [2.0, 5.0]);
    /// ```
    pub fn without(&self, ex: &Exclusions) -> Recording {
        let keep: Vec<bool> = self.t.iter().map(|&t| !ex.contains(t)).collect();
        let pick = |v: &[f64]| -> Vec<f64> {
            (v.iter().zip(&keep))
                .filter(|(_, k)| **k)
                .map(|(x, _)| *x)
                .collect()
        };
        let mut out = self.clone();
        out.t = pick(&self.t);
        out.vdot = pick(&self.vdot);
        for (s, o) in self.signals.iter().zip(out.signals.iter_mut()) {
            o.values = pick(&s.values);
        }
        out
    }
}
