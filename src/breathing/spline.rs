//! The flexible waveform, `spline:K`: a shape shared by every breath, given by K coefficients
//! fitted with the mechanics, for muscle pressures that follow none of the fixed waveforms.
//!
//! The shape `g(s)` rises from 0 at the onset to 1 at the end of inspiration `s = φ` and falls
//! back to 0 at the end of the active duration `s = 1`; `P_mus = −2A_i g(s)` as for every
//! waveform. The rise is a Bézier curve in `u = s/φ` with control values `0, r_1 … r_R, 1`,
//! the fall one in `v = (s − φ)/(1 − φ)` with `1, f_1 … f_F, 0` (`R = ⌈K/2⌉`, `F = K − R`).
//! Each coefficient is a control value in `[0, 1]`: a Bézier curve lies in the hull of its
//! control values, so `0 ≤ g ≤ 1` and the peak is at φ, where `A_i` alone sets its height
//! (the amplitudes and the shape do not trade off). The coefficients start from a straight rise
//! and fall (`r_j = j/(R + 1)`, `f_j = 1 − j/(F + 1)`).
//!
//! ```
//! use neolung::breathing::spline;
//! assert_eq!(spline::names(5), ["rise1", "rise2", "rise3", "fall1", "fall2"]);
//! let c = spline::start_values(4); // a straight rise and fall
//! assert!((spline::value(&c, 0.2, 0.4, true) - 0.5).abs() < 1e-15);
//! assert!((spline::value(&c, 0.7, 0.4, false) - 0.5).abs() < 1e-15);
//! assert!(spline::check(1).is_err()); // K < 2: no coefficient on one side
//! ```

use super::BreathingError;
use crate::scalar::Scalar;

/// The number of coefficients of `spline` without a count.
pub const DEFAULT_COEFFICIENTS: usize = 6;
/// The most coefficients accepted (Bézier curves of degree 9 on each side).
pub const MAX_COEFFICIENTS: usize = 16;

/// `k` refused unless `2 ≤ k ≤ MAX_COEFFICIENTS`: the rise and the fall need one each.
///
/// ```
/// use neolung::breathing::spline;
/// assert!(spline::check(2).is_ok() && spline::check(0).is_err() && spline::check(17).is_err());
/// ```
pub fn check(k: usize) -> Result<(), BreathingError> {
    if (2..=MAX_COEFFICIENTS).contains(&k) {
        Ok(())
    } else {
        Err(BreathingError::SplineCoefficients(k.to_string()))
    }
}

/// How many of `k` coefficients shape the rise and how many the fall.
///
/// ```
/// assert_eq!(neolung::breathing::spline::split(7), (4, 3));
/// ```
pub fn split(k: usize) -> (usize, usize) {
    let rise = k.div_ceil(2);
    (rise, k - rise)
}

/// The coefficients' names: `rise1` … then `fall1` ….
///
/// ```
/// assert_eq!(neolung::breathing::spline::names(2), ["rise1", "fall1"]);
/// ```
pub fn names(k: usize) -> Vec<String> {
    let (rise, fall) = split(k);
    let r = (1..=rise).map(|j| format!("rise{j}"));
    r.chain((1..=fall).map(|j| format!("fall{j}"))).collect()
}

/// The starting coefficients: a straight rise and a straight fall.
///
/// ```
/// assert_eq!(neolung::breathing::spline::start_values(2), [0.5, 0.5]);
/// ```
pub fn start_values(k: usize) -> Vec<f64> {
    let (rise, fall) = split(k);
    let r = (1..=rise).map(|j| j as f64 / (rise + 1) as f64);
    r.chain((1..=fall).map(|j| 1.0 - j as f64 / (fall + 1) as f64))
        .collect()
}

/// Coefficients refused unless there are `k` of them, each finite. A fit keeps each control
/// value in `[0, 1]`, where the shape stays within 0 … 1; values beyond are accepted, since a
/// finite-difference step from a coefficient on its bound crosses it.
///
/// ```
/// use neolung::breathing::spline;
/// assert!(spline::check_values(2, &[0.3, 0.9]).is_ok());
/// assert!(spline::check_values(2, &[0.3, 1.00001]).is_ok());
/// assert!(spline::check_values(2, &[0.3, f64::NAN]).is_err());
/// assert!(spline::check_values(3, &[0.3, 0.9]).is_err());
/// ```
pub fn check_values(k: usize, c: &[f64]) -> Result<(), BreathingError> {
    check(k)?;
    if c.len() != k {
        return Err(BreathingError::Shape(format!(
            "a spline of {k} coefficients given {}",
            c.len()
        )));
    }
    let names = names(k);
    match (c.iter().zip(&names)).find(|(v, _)| !v.is_finite()) {
        Some((&value, name)) => Err(BreathingError::SplineValue {
            name: name.clone(),
            value,
        }),
        None => Ok(()),
    }
}

/// The shape `g(s)` of coefficients `c` at phase `s` with inspiratory fraction `phi`;
/// `inspiring` says on which side of φ the phase lies (as [`Waveform::shape`](super::Waveform::shape)).
///
/// ```
/// use neolung::breathing::spline;
/// let c = [0.9, 1.0, 0.2, 0.0];
/// assert_eq!(spline::value(&c, 0.0, 0.4, true), 0.0);
/// assert!((spline::value(&c, 0.4, 0.4, true) - 1.0).abs() < 1e-15);
/// assert!(spline::value(&c, 1.0, 0.4, false).abs() < 1e-15);
/// ```
#[inline]
pub fn value<D: Scalar>(c: &[D], s: D, phi: D, inspiring: bool) -> D {
    let (rise, _) = split(c.len());
    let (zero, one) = (D::from(0.0), D::from(1.0));
    let mut points: [D; MAX_COEFFICIENTS + 2] = [zero; MAX_COEFFICIENTS + 2];
    let (inner, u, ends) = match inspiring {
        true => (c.get(..rise).unwrap_or(&[]), s / phi, (zero, one)),
        false => (
            c.get(rise..).unwrap_or(&[]),
            (s - phi) / (one - phi),
            (one, zero),
        ),
    };
    let m = inner.len().min(MAX_COEFFICIENTS);
    let points = points.get_mut(..m + 2).unwrap_or_default();
    for (slot, v) in (points.iter_mut()).zip(std::iter::once(&ends.0).chain(inner)) {
        *slot = *v;
    }
    if let Some(last) = points.last_mut() {
        *last = ends.1;
    }
    de_casteljau(points, u)
}

/// The Bézier curve of control values `p` at `u` (overwrites `p`): stable, and in every scalar.
#[inline]
fn de_casteljau<D: Scalar>(p: &mut [D], u: D) -> D {
    let w = D::from(1.0) - u;
    for len in (1..p.len()).rev() {
        for i in 0..len {
            let (Some(&a), Some(&b)) = (p.get(i), p.get(i + 1)) else {
                continue;
            };
            if let Some(slot) = p.get_mut(i) {
                *slot = a * w + b * u;
            }
        }
    }
    p.first().copied().unwrap_or(D::from(0.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_dual::DualSVec64;

    /// A Bézier curve against its Bernstein sum, written out independently.
    #[test]
    fn the_curve_is_its_bernstein_sum() {
        let c = [0.3, 0.8, 1.0, 0.6, 0.1];
        let (phi, s) = (0.37, 0.21);
        let u: f64 = s / phi;
        let p = [0.0, 0.3, 0.8, 1.0, 1.0];
        let binom = [1.0, 4.0, 6.0, 4.0, 1.0];
        let sum: f64 = (0..5)
            .map(|j| binom[j] * p[j] * u.powi(j as i32) * (1.0 - u).powi(4 - j as i32))
            .sum();
        assert!((value(&c, s, phi, true) - sum).abs() < 1e-14);
        let v: f64 = (0.8 - phi) / (1.0 - phi);
        let q = [1.0, 0.6, 0.1, 0.0];
        let fall: f64 = (0..4)
            .map(|j| {
                [1.0, 3.0, 3.0, 1.0][j] * q[j] * v.powi(j as i32) * (1.0 - v).powi(3 - j as i32)
            })
            .sum();
        assert!((value(&c, 0.8, phi, false) - fall).abs() < 1e-14);
    }

    /// Exact derivatives in every coefficient, φ and s against central differences.
    #[test]
    fn derivatives_match_central_differences() {
        let c = [0.3, 0.8, 0.9, 0.6, 0.1, 0.05];
        for (s, inspiring) in [(0.15, true), (0.33, true), (0.5, false), (0.93, false)] {
            let x: Vec<f64> = c.iter().copied().chain([0.37, s]).collect();
            let f = |x: &[f64]| value(&x[..6], x[7], x[6], inspiring);
            let duals: Vec<DualSVec64<8>> = (x.iter().enumerate())
                .map(|(i, &v)| {
                    let mut d = [0.0; 8];
                    d[i] = 1.0;
                    DualSVec64::<8>::from_parts(v, &d)
                })
                .collect();
            let g = value(&duals[..6], duals[7], duals[6], inspiring);
            for i in 0..8 {
                let h = 1e-6;
                let (mut up, mut down) = (x.clone(), x.clone());
                up[i] += h;
                down[i] -= h;
                let fd = (f(&up) - f(&down)) / (2.0 * h);
                assert!(
                    (g.deriv(i) - fd).abs() < 1e-7,
                    "{i} at {s}: {} vs {fd}",
                    g.deriv(i)
                );
            }
        }
    }

    #[test]
    fn the_shape_lies_between_zero_and_its_peak() {
        let c = [0.0, 1.0, 1.0, 0.0, 1.0, 0.0];
        for i in 0..=100 {
            let s = i as f64 / 100.0;
            let g = value(&c, s, 0.4, s < 0.4);
            assert!((-1e-15..=1.0 + 1e-15).contains(&g), "{s}: {g}");
        }
        assert!((value(&c, 0.4, 0.4, false) - 1.0).abs() < 1e-15); // continuous at φ
    }
}
