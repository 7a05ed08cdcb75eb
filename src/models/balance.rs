//! The static balance a model starts from, solved once for every model: the root of a mismatch
//! g(P_el) (the lung's pressures P_el + P_cw, the TAA model's volumes V_A − V_cw), increasing
//! in P_el, negative at the bracket's lower end. [`solve`] finds it in f64 by a bracketed,
//! safeguarded Newton iteration (bisection whenever Newton leaves the bracket) to the last bits;
//! [`lift`] carries it into any scalar by one Newton step there, whose derivative parts are
//! −(∂g/∂μ)/(∂g/∂P_el), the implicit function theorem's.
//!
//! ```
//! use neolung::models::balance::{lift, solve};
//! use num_dual::DualSVec64;
//! use neolung::scalar::Scalar;
//! // g(x) = x² − a at a = 2: the root √2 and its derivative 1/(2√2) with respect to a.
//! let root = solve(|x: f64| Some((x * x - 2.0, 2.0 * x)), 1e-9, 1.0, |_| 1e-15).unwrap();
//! assert!((root.x - 2f64.sqrt()).abs() < 1e-15);
//! let a = DualSVec64::<1>::from_parts(2.0, &[1.0]);
//! let x = lift(root.x, |x: DualSVec64<1>| Ok::<_, ()>((x * x - a, x * 2.0))).unwrap();
//! assert!((x.deriv(0) - 0.5 / 2f64.sqrt()).abs() < 1e-12);
//! ```

use crate::scalar::Scalar;

/// A root found by [`solve`].
///
/// ```
/// use neolung::models::balance::solve;
/// let r = solve(|x: f64| Some((x - 3.0, 1.0)), 0.0, 1.0, |_| 1e-14).unwrap();
/// assert_eq!((r.x, r.residual), (3.0, 0.0));
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Root {
    /// The root.
    pub x: f64,
    /// |g| there.
    pub residual: f64,
    /// Newton or bisection steps taken inside the bracket.
    pub iterations: usize,
}

/// Why [`solve`] found no root.
///
/// ```
/// use neolung::models::balance::{RootError, solve};
/// let e = solve(|x: f64| Some((x + 1.0, 1.0)), 0.0, 1.0, |_| 1e-14).unwrap_err();
/// assert_eq!(e, RootError::NotNegative { at: 0.0 });
/// ```
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RootError {
    /// g is not negative (or undefined) at the bracket's lower end.
    #[error("the mismatch is not negative at P_el = {at}")]
    NotNegative {
        /// The lower end.
        at: f64,
    },
    /// g is undefined (or not finite) while widening the bracket.
    #[error("undefined at P_el = {at} while widening the bracket")]
    UndefinedWidening {
        /// Where.
        at: f64,
    },
    /// g is undefined inside the bracket.
    #[error("undefined at P_el = {at}")]
    Undefined {
        /// Where.
        at: f64,
    },
    /// g stays negative up to `up_to`.
    #[error("no bracket found up to P_el = {up_to}")]
    NoBracket {
        /// The last upper end tried.
        up_to: f64,
    },
    /// 200 steps without meeting the tolerance.
    #[error("no convergence in {iterations} iterations")]
    NoConvergence {
        /// Steps taken.
        iterations: usize,
    },
}

/// Widenings of the bracket (doubling its upper end) before giving up.
const MAX_WIDENINGS: usize = 60;
/// Steps inside the bracket before giving up.
const MAX_ITERATIONS: usize = 200;

/// The root of `g` (value and slope, `None` where undefined) above `lo`, where g < 0: the
/// upper end `hi` doubled until g > 0 there, then Newton steps kept inside the bracket
/// (bisection otherwise) until |g| ≤ `tol(x)` or the bracket is a few ulps wide.
///
/// ```
/// use neolung::models::balance::{RootError, solve};
/// // ln x − 5 = 0: the bracket widens from [1, 2] to [128, 256].
/// let r = solve(|x: f64| Some((x.ln() - 5.0, 1.0 / x)), 1.0, 2.0, |_| 1e-14).unwrap();
/// assert!((r.x - 5f64.exp()).abs() < 1e-11);
/// let e = solve(|x: f64| (x < 4.0).then_some((x - 10.0, 1.0)), 1.0, 2.0, |_| 1e-14).unwrap_err();
/// assert_eq!(e, RootError::UndefinedWidening { at: 4.0 });
/// ```
pub fn solve(
    g: impl Fn(f64) -> Option<(f64, f64)>,
    lo: f64,
    hi: f64,
    tol: impl Fn(f64) -> f64,
) -> Result<Root, RootError> {
    let finite = |x: f64| g(x).filter(|(v, _)| v.is_finite());
    if !finite(lo).is_some_and(|(v, _)| v < 0.0) {
        return Err(RootError::NotNegative { at: lo });
    }
    let (mut lo, mut hi) = (lo, hi);
    let mut widenings = 0;
    loop {
        match finite(hi) {
            Some((v, _)) if v > 0.0 => break,
            Some(_) => {
                lo = hi;
                hi *= 2.0;
            }
            None => return Err(RootError::UndefinedWidening { at: hi }),
        }
        widenings += 1;
        if widenings > MAX_WIDENINGS {
            return Err(RootError::NoBracket { up_to: hi });
        }
    }
    let mut x = 0.5 * (lo + hi);
    for it in 1..=MAX_ITERATIONS {
        let (v, dv) = g(x).ok_or(RootError::Undefined { at: x })?;
        if v.abs() <= tol(x) || (hi - lo) <= 4.0 * f64::EPSILON * x.abs() {
            return Ok(Root {
                x,
                residual: v.abs(),
                iterations: it,
            });
        }
        if v < 0.0 {
            lo = x;
        } else {
            hi = x;
        }
        let newton = x - v / dv;
        x = if dv > 0.0 && newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
    }
    Err(RootError::NoConvergence {
        iterations: MAX_ITERATIONS,
    })
}

/// The real root `x` of g carried into scalar `D`: one Newton step x − g(x)/g′(x) with g
/// evaluated in `D` and its slope's real part, so the step's real part is (nearly) zero and its
/// derivative parts are −(∂g/∂μ)/(∂g/∂x). An error of `g` (a value outside its domain) is
/// passed on.
///
/// ```
/// use neolung::models::balance::lift;
/// // At a real root nothing moves: f64 in, the same f64 out.
/// assert_eq!(lift(3.0, |x: f64| Ok::<_, ()>((x - 3.0, 1.0))), Ok(3.0));
/// ```
pub fn lift<D: Scalar, E>(x: f64, g: impl Fn(D) -> Result<(D, D), E>) -> Result<D, E> {
    let x = D::from(x);
    let (v, dv) = g(x)?;
    Ok(x - v / dv.re())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn newton_steps_that_leave_the_bracket_fall_back_to_bisection() {
        // atan's Newton steps overshoot wildly away from its root; the bracket keeps them in.
        let g = |x: f64| Some(((x - 5.3).atan(), 1.0 / (1.0 + (x - 5.3).powi(2))));
        let r = solve(g, 0.0, 1.0, |_| 1e-15).unwrap();
        assert!((r.x - 5.3).abs() < 1e-14, "{r:?}");
        // A flat stretch (slope 0) is bisected too.
        let step = |x: f64| {
            Some((
                if x < 2.0 { -1.0 } else { x - 2.5 },
                if x < 2.0 { 0.0 } else { 1.0 },
            ))
        };
        assert!((solve(step, 0.0, 1.0, |_| 1e-15).unwrap().x - 2.5).abs() < 1e-14);
    }

    #[test]
    fn a_mismatch_negative_everywhere_finds_no_bracket() {
        let e = solve(|_| Some((-1.0, 0.0)), 0.0, 1.0, |_| 1e-14).unwrap_err();
        assert!(matches!(e, RootError::NoBracket { .. }), "{e}");
        let e = solve(
            |x: f64| (x < 0.5).then_some((x - 1.0, 1.0)),
            0.0,
            1.0,
            |_| 1e-14,
        );
        assert_eq!(e.unwrap_err(), RootError::UndefinedWidening { at: 1.0 });
    }
}
