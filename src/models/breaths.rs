//! Per-breath quantities any breathing model shares, from its observables on a fine grid: tidal
//! volume V_T = max − min V_A, minute ventilation V_T·RR, peak inspiratory flow, the P_pl swing,
//! the end-expiratory lung volume min V_A (as the lung model's), and (for a model that observes rib-cage and abdominal volumes) the
//! phase angle |t_peak(V_ab) − t_peak(V_rc)|·360/T, from the last local maximum of each inside
//! the breath, as the TAA model's authors take it (the peak time refined by the parabola through
//! the grid's three points around it, so the angle is not quantised to the grid).
//!
//! Generic over the scalar, so the same code gives values and, in dual numbers, derivatives.
//!
//! ```
//! use neolung::models::breaths::BreathQuantities;
//! let q = BreathQuantities::new(&["Vdot", "Ppl", "VA"], 60.0).unwrap();
//! let t: Vec<f64> = (0..=100).map(|i| i as f64 * 0.01).collect();
//! let va: Vec<f64> = t.iter().map(|t| 30.0 + 2.0 * (1.0 - (2.0 * std::f64::consts::PI * t).cos())).collect();
//! let zeros = vec![0.0; t.len()];
//! let v = q.breath(&t, &[zeros.clone(), zeros, va], (0.0, 1.0));
//! assert!((v[0] - 4.0).abs() < 1e-12); // V_T
//! assert!((v[1] - 240.0).abs() < 1e-9); // V_E = V_T · 60/min
//! ```

// Indices come from `window(t, …)` and the observables' positions, checked on entry to
// `breath` against every series' length: none is out of range.
#![allow(clippy::indexing_slicing)]

use crate::gsa::model::{Functional, extreme, window};
use num_dual::DualNum;

/// The quantities' names, in order (`phase` only where the model observes `Vrc` and `Vab`).
pub const NAMES: [&str; 6] = ["VT", "VE", "PIF", "Ppl_swing", "EELV", "phase"];

/// The quantities' units, in the order of [`NAMES`].
pub const UNITS: [&str; 6] = ["ml", "ml/min", "ml/s", "cmH2O", "ml", "degrees"];

/// Where the quantities' observables are, and the breathing rate.
///
/// ```
/// use neolung::models::breaths::BreathQuantities;
/// let q = BreathQuantities::new(&["Vdot", "Ppl", "Vrc", "Vab", "VA"], 60.0).unwrap();
/// assert_eq!(q.names().len(), 6);
/// assert!(BreathQuantities::new(&["Vdot", "Ppl"], 60.0).is_none()); // no V_A
/// ```
#[derive(Clone, Debug)]
pub struct BreathQuantities {
    vdot: usize,
    ppl: usize,
    va: usize,
    phase: Option<(usize, usize)>,
    rr: f64,
    /// The window of [`Functional::evaluate`].
    pub analysed: (f64, f64),
}

impl BreathQuantities {
    /// From the observable names (`Vdot`, `Ppl`, `VA`; `Vrc` and `Vab` for the phase angle) and
    /// the rate RR (breaths/min); `None` if one of the first three is missing.
    ///
    /// ```
    /// use neolung::models::breaths::BreathQuantities;
    /// assert!(BreathQuantities::new(&["Ppl", "Vdot", "VA"], 40.0).is_some());
    /// ```
    pub fn new<S: AsRef<str>>(observables: &[S], rr: f64) -> Option<BreathQuantities> {
        let at = |n: &str| observables.iter().position(|o| o.as_ref() == n);
        let period = 60.0 / rr;
        Some(BreathQuantities {
            vdot: at("Vdot")?,
            ppl: at("Ppl")?,
            va: at("VA")?,
            phase: at("Vrc").zip(at("Vab")),
            rr,
            analysed: (0.0, period),
        })
    }

    /// The same quantities over the breath `window` when used as a [`Functional`].
    ///
    /// ```
    /// use neolung::models::breaths::BreathQuantities;
    /// let q = BreathQuantities::new(&["Vdot", "Ppl", "VA"], 60.0).unwrap().over((4.0, 5.0));
    /// assert_eq!(q.analysed, (4.0, 5.0));
    /// ```
    pub fn over(self, window: (f64, f64)) -> BreathQuantities {
        BreathQuantities {
            analysed: window,
            ..self
        }
    }

    /// The names of the quantities these observables give.
    ///
    /// ```
    /// use neolung::models::breaths::BreathQuantities;
    /// let q = BreathQuantities::new(&["Vdot", "Ppl", "VA"], 60.0).unwrap();
    /// assert_eq!(q.names(), ["VT", "VE", "PIF", "Ppl_swing", "EELV"]);
    /// ```
    pub fn names(&self) -> Vec<String> {
        let n = if self.phase.is_some() { 6 } else { 5 };
        NAMES.iter().take(n).map(|s| s.to_string()).collect()
    }

    /// The quantities of the breath in `(a, b]` (the samples after its start, to its end).
    /// A quantity without samples (or the phase angle without a local maximum) is NaN.
    ///
    /// ```
    /// use neolung::models::breaths::BreathQuantities;
    /// let q = BreathQuantities::new(&["Vdot", "Ppl", "VA"], 60.0).unwrap();
    /// let v = q.breath(&[0.0, 1.0], &[vec![0.0f64; 2], vec![0.0; 2], vec![1.0; 2]], (5.0, 6.0));
    /// assert!(v[0].is_nan()); // no sample in the window
    /// ```
    pub fn breath<D: DualNum<Primitive = f64> + Copy>(
        &self,
        t: &[f64],
        y: &[Vec<D>],
        (a, b): (f64, f64),
    ) -> Vec<D> {
        let nan = D::from(f64::NAN);
        let count = if self.phase.is_some() { 6 } else { 5 };
        let phase = self.phase.map_or([None, None], |(r, a)| [Some(r), Some(a)]);
        let used = [
            Some(self.vdot),
            Some(self.ppl),
            Some(self.va),
            phase[0],
            phase[1],
        ];
        if (used.into_iter().flatten()).any(|k| y.get(k).is_none_or(|s| s.len() != t.len())) {
            return vec![nan; count];
        }
        let w: Vec<usize> = window(t, (a, b))
            .into_iter()
            .filter(|&i| t[i] > a)
            .collect();
        let swing = |k: usize| match (extreme(&y[k], &w, true), extreme(&y[k], &w, false)) {
            (Some(hi), Some(lo)) => hi - lo,
            _ => nan,
        };
        let vt = swing(self.va);
        let mut out = vec![
            vt,
            vt * self.rr,
            extreme(&y[self.vdot], &w, true).unwrap_or(nan),
            swing(self.ppl),
            extreme(&y[self.va], &w, false).unwrap_or(nan),
        ];
        if let Some((rc, ab)) = self.phase {
            let angle = match (last_peak(t, &y[ab], &w), last_peak(t, &y[rc], &w)) {
                (Some(tab), Some(trc)) => {
                    let d = tab - trc;
                    let d = if d.re() < 0.0 { -d } else { d };
                    d * (360.0 / (b - a))
                }
                _ => nan,
            };
            out.push(angle);
        }
        out
    }

    /// The quantities of every whole breath of period T = 60/RR from `start`.
    ///
    /// ```
    /// use neolung::models::breaths::BreathQuantities;
    /// let q = BreathQuantities::new(&["Vdot", "Ppl", "VA"], 60.0).unwrap();
    /// let t: Vec<f64> = (0..=300).map(|i| i as f64 * 0.01).collect();
    /// let y = vec![vec![0.0; 301], vec![0.0; 301], t.clone()];
    /// assert_eq!(q.breaths(&t, &y, 0.0).len(), 3);
    /// ```
    pub fn breaths(&self, t: &[f64], y: &[Vec<f64>], start: f64) -> Vec<Vec<f64>> {
        let period = 60.0 / self.rr;
        let end = t.last().copied().unwrap_or(start);
        let n = ((end - start) / period + 1e-9).floor().max(0.0) as usize;
        (0..n)
            .map(|i| {
                let a = start + i as f64 * period;
                self.breath(t, y, (a, a + period))
            })
            .collect()
    }
}

/// The time of the last strict local maximum of `y` at the indices `w` (consecutive samples),
/// refined by the parabola through it and its neighbours.
fn last_peak<D: DualNum<Primitive = f64> + Copy>(t: &[f64], y: &[D], w: &[usize]) -> Option<D> {
    let peak = w
        .windows(3)
        .rev()
        .find(|s| y[s[1]].re() > y[s[0]].re() && y[s[1]].re() >= y[s[2]].re())?;
    let (l, m, r) = (y[peak[0]], y[peak[1]], y[peak[2]]);
    let h = t[peak[1]] - t[peak[0]];
    let curvature = l - m * 2.0 + r;
    if curvature.re() >= 0.0 {
        return Some(D::from(t[peak[1]]));
    }
    Some((l - r) * (0.5 * h) / curvature + t[peak[1]])
}

impl Functional for BreathQuantities {
    fn names(&self) -> Vec<String> {
        BreathQuantities::names(self)
    }
    fn evaluate<D: DualNum<Primitive = f64> + Copy>(&self, t: &[f64], y: &[Vec<D>]) -> Vec<D> {
        self.breath(t, y, self.analysed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phase_angle_of_two_shifted_sines_is_their_shift() {
        let q = BreathQuantities::new(&["Vdot", "Ppl", "VA", "Vrc", "Vab"], 60.0).unwrap();
        let t: Vec<f64> = (0..=1000).map(|i| i as f64 * 1e-3).collect();
        for shift_deg in [0.0, 17.3, 90.0, 151.7] {
            let s = shift_deg / 360.0;
            let wave = |lag: f64| -> Vec<f64> {
                t.iter()
                    .map(|&t| (2.0 * std::f64::consts::PI * (t - 0.3 - lag)).sin())
                    .collect()
            };
            let y = vec![wave(0.0), wave(0.0), wave(0.0), wave(0.0), wave(s)];
            let v = q.breath(&t, &y, (0.0, 1.0));
            // The parabola's error is O(h²) of the period: far below a degree.
            assert!((v[5] - shift_deg).abs() < 1e-3, "{shift_deg}: {}", v[5]);
        }
    }

    #[test]
    fn no_local_maximum_gives_nan() {
        let q = BreathQuantities::new(&["Vdot", "Ppl", "VA", "Vrc", "Vab"], 60.0).unwrap();
        let t: Vec<f64> = (0..=10).map(|i| i as f64 * 0.1).collect();
        let up = t.clone();
        let y = vec![up.clone(), up.clone(), up.clone(), up.clone(), up];
        assert!(q.breath(&t, &y, (0.0, 1.0))[5].is_nan());
    }
}
