//! The map from an unconstrained θ ∈ ℝ to a parameter x within its bounds, as a sampler
//! needs it: the identity on ℝ, `lo + e^θ` or `hi − e^θ` on a half-line, and a scaled logistic
//! on an interval; with `ln |dx/dθ|`, the term a density gains under the change of variables.
//!
//! ```
//! use neolung::posterior::transform::Transform;
//! let t = Transform::for_bounds(0.0, 2.0);
//! let theta = t.unconstrain(0.5);
//! assert!((t.constrain(theta) - 0.5).abs() < 1e-12);
//! ```

/// The map of one parameter, from its bounds.
///
/// ```
/// use neolung::posterior::transform::Transform;
/// assert_eq!(Transform::for_bounds(f64::NEG_INFINITY, f64::INFINITY), Transform::Identity);
/// assert_eq!(Transform::for_bounds(0.0, f64::INFINITY), Transform::Lower(0.0));
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Transform {
    /// x = θ.
    Identity,
    /// x = lo + e^θ.
    Lower(f64),
    /// x = hi − e^θ.
    Upper(f64),
    /// x = lo + (hi − lo)/(1 + e^−θ).
    Interval(f64, f64),
}

impl Transform {
    /// The map onto `(lo, hi)` (either may be infinite).
    ///
    /// ```
    /// use neolung::posterior::transform::Transform;
    /// assert_eq!(Transform::for_bounds(1.0, 3.0), Transform::Interval(1.0, 3.0));
    /// assert_eq!(Transform::for_bounds(f64::NEG_INFINITY, 3.0), Transform::Upper(3.0));
    /// ```
    pub fn for_bounds(lo: f64, hi: f64) -> Transform {
        match (lo.is_finite(), hi.is_finite()) {
            (true, true) => Transform::Interval(lo, hi),
            (true, false) => Transform::Lower(lo),
            (false, true) => Transform::Upper(hi),
            (false, false) => Transform::Identity,
        }
    }

    /// x at θ.
    ///
    /// ```
    /// use neolung::posterior::transform::Transform;
    /// assert_eq!(Transform::Interval(1.0, 3.0).constrain(0.0), 2.0);
    /// ```
    pub fn constrain(&self, theta: f64) -> f64 {
        match *self {
            Transform::Identity => theta,
            Transform::Lower(lo) => lo + theta.exp(),
            Transform::Upper(hi) => hi - theta.exp(),
            Transform::Interval(lo, hi) => lo + (hi - lo) * logistic(theta),
        }
    }

    /// θ at x (x strictly inside the bounds).
    ///
    /// ```
    /// use neolung::posterior::transform::Transform;
    /// assert_eq!(Transform::Lower(1.0).unconstrain(2.0), 0.0);
    /// ```
    pub fn unconstrain(&self, x: f64) -> f64 {
        match *self {
            Transform::Identity => x,
            Transform::Lower(lo) => (x - lo).ln(),
            Transform::Upper(hi) => (hi - x).ln(),
            Transform::Interval(lo, hi) => {
                let u = (x - lo) / (hi - lo);
                (u / (1.0 - u)).ln()
            }
        }
    }

    /// `dx/dθ` at θ.
    ///
    /// ```
    /// use neolung::posterior::transform::Transform;
    /// assert_eq!(Transform::Interval(1.0, 3.0).dx_dtheta(0.0), 0.5);
    /// ```
    pub fn dx_dtheta(&self, theta: f64) -> f64 {
        match *self {
            Transform::Identity => 1.0,
            Transform::Lower(_) => theta.exp(),
            Transform::Upper(_) => -theta.exp(),
            Transform::Interval(lo, hi) => {
                let s = logistic(theta);
                (hi - lo) * s * (1.0 - s)
            }
        }
    }

    /// `ln |dx/dθ|` at θ, and its derivative in θ.
    ///
    /// ```
    /// use neolung::posterior::transform::Transform;
    /// let (j, dj) = Transform::Lower(0.0).ln_jacobian(0.7);
    /// assert_eq!((j, dj), (0.7, 1.0));
    /// ```
    pub fn ln_jacobian(&self, theta: f64) -> (f64, f64) {
        match *self {
            Transform::Identity => (0.0, 0.0),
            Transform::Lower(_) | Transform::Upper(_) => (theta, 1.0),
            Transform::Interval(lo, hi) => {
                let s = logistic(theta);
                // ln σ(θ) + ln(1 − σ(θ)) = −ln(1 + e^−θ) − ln(1 + e^θ), stable at any θ.
                let j = (hi - lo).ln() - softplus(-theta) - softplus(theta);
                (j, 1.0 - 2.0 * s)
            }
        }
    }
}

/// 1/(1 + e^−θ), without overflow.
fn logistic(theta: f64) -> f64 {
    if theta >= 0.0 {
        1.0 / (1.0 + (-theta).exp())
    } else {
        let e = theta.exp();
        e / (1.0 + e)
    }
}

/// ln(1 + e^θ), without overflow.
fn softplus(theta: f64) -> f64 {
    theta.max(0.0) + (-theta.abs()).exp().ln_1p()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Round trips, dx/dθ and the log-Jacobian's derivative against central differences.
    #[test]
    fn maps_and_derivatives_agree_with_differences() {
        let maps = [
            Transform::Identity,
            Transform::Lower(0.5),
            Transform::Upper(2.0),
            Transform::Interval(0.1, 3.0),
        ];
        for t in maps {
            for theta in [-3.0, -0.4, 0.0, 1.1, 4.0] {
                let x = t.constrain(theta);
                assert!((t.unconstrain(x) - theta).abs() < 1e-9, "{t:?} at {theta}");
                let h = 1e-6;
                let dx = (t.constrain(theta + h) - t.constrain(theta - h)) / (2.0 * h);
                assert!(
                    (dx - t.dx_dtheta(theta)).abs() < 1e-7 * (1.0 + dx.abs()),
                    "{t:?}"
                );
                let (j, dj) = t.ln_jacobian(theta);
                assert!((j - t.dx_dtheta(theta).abs().ln()).abs() < 1e-12, "{t:?}");
                let c = (t.ln_jacobian(theta + h).0 - t.ln_jacobian(theta - h).0) / (2.0 * h);
                assert!((c - dj).abs() < 1e-7, "{t:?} at {theta}: {dj} vs {c}");
            }
        }
        // Far out, the interval's log-Jacobian stays finite.
        assert!(
            Transform::Interval(0.0, 1.0)
                .ln_jacobian(800.0)
                .0
                .is_finite()
        );
    }
}
