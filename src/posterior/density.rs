//! The log posterior of a least-squares [`Problem`] in an unconstrained space, with its exact
//! gradient: for residuals `r(x)` of known noise SD σ, priors `p_i` and maps `x_i = T_i(θ_i)`
//! onto the bounds,
//!
//! `ln π(θ) = −½ |r(x)|²/σ² − n ln σ + Σ ln p_i(x_i) + Σ ln |T_i′(θ_i)|`,
//!
//! `∇_θ ln π = (−Jᵀ r/σ² + ∇ ln p) ⊙ T′(θ) + ∇ ln |T′|`, with `J` the problem's exact
//! Jacobian (dense or in blocks).
//!
//! ```
//! use neolung::doc_models::Line;
//! use neolung::posterior::density::{LogPosterior, Parameter};
//! use neolung::posterior::prior::Prior;
//! let open = (f64::NEG_INFINITY, f64::INFINITY);
//! let params = vec![
//!     Parameter::new("a", open, Prior::Normal { mean: 1.0, sd: 1.0 }),
//!     Parameter::new("b", open, Prior::Normal { mean: 2.0, sd: 1.0 }),
//! ];
//! let mut post = LogPosterior::new(Line, params, 0.1).unwrap();
//! let theta = post.unconstrain(&[1.0, 2.0]).unwrap();
//! let (lp, grad) = post.value_and_gradient(&theta).unwrap();
//! // The line's exact fit at the priors' means: the mode, where the gradient vanishes.
//! assert!(lp.is_finite() && grad.iter().all(|g| g.abs() < 1e-9));
//! ```

use super::prior::{Prior, PriorError};
use super::transform::Transform;
use crate::fit::lm::Problem;
use nalgebra::DVector;

/// One sampled parameter: its name, bounds and prior.
///
/// ```
/// use neolung::posterior::density::Parameter;
/// use neolung::posterior::prior::Prior;
/// let p = Parameter::new("k", (0.0, 1.0), Prior::Uniform);
/// assert_eq!((p.name.as_str(), p.bounds), ("k", (0.0, 1.0)));
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Parameter {
    /// Its name.
    pub name: String,
    /// Its bounds (either may be infinite).
    pub bounds: (f64, f64),
    /// Its prior.
    pub prior: Prior,
}

impl Parameter {
    /// `name` within `bounds` under `prior`.
    ///
    /// ```
    /// use neolung::posterior::density::Parameter;
    /// use neolung::posterior::prior::Prior;
    /// assert_eq!(Parameter::new("k", (0.0, 1.0), Prior::Uniform).prior, Prior::Uniform);
    /// ```
    pub fn new(name: &str, bounds: (f64, f64), prior: Prior) -> Parameter {
        Parameter {
            name: name.to_string(),
            bounds,
            prior,
        }
    }
}

/// A log posterior that cannot be set up or evaluated.
///
/// ```
/// use neolung::doc_models::Line;
/// use neolung::posterior::density::{DensityError, LogPosterior, Parameter};
/// use neolung::posterior::prior::Prior;
/// let params = vec![Parameter::new("a", (0.0, 1.0), Prior::Uniform); 2];
/// let e = LogPosterior::new(Line, params, 0.0).map(|_| ()).unwrap_err();
/// assert!(matches!(e, DensityError::Noise(_)));
/// ```
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DensityError {
    /// A prior that does not fit its parameter.
    #[error(transparent)]
    Prior(#[from] PriorError),
    /// The noise SD is not > 0.
    #[error("the noise SD {0} must be > 0")]
    Noise(f64),
    /// Parameters and position of different lengths.
    #[error("{given} values for {expected} parameters")]
    Length {
        /// The parameters' count.
        expected: usize,
        /// The values given.
        given: usize,
    },
    /// A value on or outside its parameter's bounds.
    #[error("{name} = {value} lies outside its bounds {lo} … {hi} (a start must be inside them)")]
    Outside {
        /// The parameter.
        name: String,
        /// Its value.
        value: f64,
        /// The lower bound.
        lo: f64,
        /// The upper bound.
        hi: f64,
    },
    /// The model failed at a point.
    #[error("the model failed: {0}")]
    Model(String),
    /// The log density is not finite at a point, and why.
    #[error("the log density is not finite: {0}")]
    NotFinite(String),
}

/// The log posterior of `P` ([module docs](self)).
///
/// ```
/// use neolung::doc_models::Line;
/// use neolung::posterior::density::{LogPosterior, Parameter};
/// use neolung::posterior::prior::Prior;
/// let params = vec![Parameter::new("a", (0.0, 5.0), Prior::Uniform); 2];
/// let post = LogPosterior::new(Line, params, 0.1).unwrap();
/// assert_eq!(post.dim(), 2);
/// ```
#[derive(Debug)]
pub struct LogPosterior<P> {
    problem: P,
    params: Vec<Parameter>,
    maps: Vec<Transform>,
    sigma: f64,
}

impl<P: Problem> LogPosterior<P> {
    /// The posterior of `problem`'s parameters `params` (in its order) under residual noise of
    /// SD `sigma`; refused where a prior does not fit its bounds or σ ≤ 0.
    ///
    /// ```
    /// use neolung::doc_models::Line;
    /// use neolung::posterior::density::{LogPosterior, Parameter};
    /// use neolung::posterior::prior::Prior;
    /// let open = (f64::NEG_INFINITY, f64::INFINITY);
    /// let params = vec![Parameter::new("a", open, Prior::Uniform); 2];
    /// let e = LogPosterior::new(Line, params, 0.1).map(|_| ()).unwrap_err();
    /// assert!(e.to_string().contains("needs finite bounds"));
    /// ```
    pub fn new(problem: P, params: Vec<Parameter>, sigma: f64) -> Result<Self, DensityError> {
        if !(sigma > 0.0 && sigma.is_finite()) {
            return Err(DensityError::Noise(sigma));
        }
        for p in &params {
            p.prior.check(&p.name, p.bounds)?;
        }
        let maps = (params.iter())
            .map(|p| Transform::for_bounds(p.bounds.0, p.bounds.1))
            .collect();
        Ok(LogPosterior {
            problem,
            params,
            maps,
            sigma,
        })
    }

    /// The number of parameters.
    ///
    /// ```
    /// # use neolung::doc_models::Line;
    /// # use neolung::posterior::density::{LogPosterior, Parameter};
    /// # use neolung::posterior::prior::Prior;
    /// let params = vec![Parameter::new("a", (0.0, 5.0), Prior::Uniform); 2];
    /// assert_eq!(LogPosterior::new(Line, params, 0.1).unwrap().dim(), 2);
    /// ```
    pub fn dim(&self) -> usize {
        self.params.len()
    }

    /// The parameters' values at θ.
    ///
    /// ```
    /// # use neolung::doc_models::Line;
    /// # use neolung::posterior::density::{LogPosterior, Parameter};
    /// # use neolung::posterior::prior::Prior;
    /// let params = vec![Parameter::new("a", (0.0, 4.0), Prior::Uniform); 2];
    /// let post = LogPosterior::new(Line, params, 0.1).unwrap();
    /// assert_eq!(post.constrain(&[0.0, 0.0]), [2.0, 2.0]);
    /// ```
    pub fn constrain(&self, theta: &[f64]) -> Vec<f64> {
        (self.maps.iter().zip(theta))
            .map(|(m, &t)| m.constrain(t))
            .collect()
    }

    /// θ at the parameters' values `x`, refused unless each lies strictly inside its bounds.
    ///
    /// ```
    /// # use neolung::doc_models::Line;
    /// # use neolung::posterior::density::{LogPosterior, Parameter};
    /// # use neolung::posterior::prior::Prior;
    /// let params = vec![Parameter::new("a", (0.0, 4.0), Prior::Uniform); 2];
    /// let post = LogPosterior::new(Line, params, 0.1).unwrap();
    /// assert_eq!(post.unconstrain(&[2.0, 2.0]).unwrap(), [0.0, 0.0]);
    /// assert!(post.unconstrain(&[4.0, 2.0]).unwrap_err().to_string().contains("outside"));
    /// ```
    pub fn unconstrain(&self, x: &[f64]) -> Result<Vec<f64>, DensityError> {
        self.check_length(x.len())?;
        (self.params.iter().zip(&self.maps).zip(x))
            .map(|((p, m), &v)| {
                let (lo, hi) = p.bounds;
                if v > lo && v < hi {
                    Ok(m.unconstrain(v))
                } else {
                    Err(DensityError::Outside {
                        name: p.name.clone(),
                        value: v,
                        lo,
                        hi,
                    })
                }
            })
            .collect()
    }

    fn check_length(&self, given: usize) -> Result<(), DensityError> {
        if given == self.params.len() {
            Ok(())
        } else {
            Err(DensityError::Length {
                expected: self.params.len(),
                given,
            })
        }
    }

    /// `ln π(θ)` and its gradient in θ; refused where the model fails or the density is not
    /// finite (naming the prior or the residual that made it so).
    ///
    /// ```
    /// # use neolung::doc_models::Line;
    /// # use neolung::posterior::density::{LogPosterior, Parameter};
    /// # use neolung::posterior::prior::Prior;
    /// let params = vec![Parameter::new("a", (-5.0, 5.0), Prior::Uniform); 2];
    /// let mut post = LogPosterior::new(Line, params, 0.5).unwrap();
    /// let (lp, g) = post.value_and_gradient(&[0.3, -0.2]).unwrap();
    /// let h = 1e-6;
    /// let lp_h = post.value_and_gradient(&[0.3 + h, -0.2]).unwrap().0;
    /// assert!(((lp_h - lp) / h - g[0]).abs() < 1e-4);
    /// ```
    pub fn value_and_gradient(&mut self, theta: &[f64]) -> Result<(f64, Vec<f64>), DensityError> {
        self.check_length(theta.len())?;
        let x = self.constrain(theta);
        let (r, j) = (self.problem.structured_jacobian(&x))
            .map_err(|e| DensityError::Model(e.to_string()))?;
        if let Some((i, v)) = r.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(DensityError::NotFinite(format!("residual {i} is {v}")));
        }
        let s2 = self.sigma * self.sigma;
        let n = r.len() as f64;
        let mut lp = -0.5 * r.norm_squared() / s2 - n * self.sigma.ln();
        let grad_x: DVector<f64> = j.tr_mul(&r) * (-1.0 / s2);
        let mut grad = Vec::with_capacity(theta.len());
        for (((p, m), (&t, &v)), gx) in (self.params.iter().zip(&self.maps))
            .zip(theta.iter().zip(&x))
            .zip(grad_x.iter())
        {
            let prior = p.prior.ln_density(v);
            if !prior.is_finite() {
                return Err(DensityError::NotFinite(format!(
                    "the prior {} of {} at {v}",
                    p.prior, p.name
                )));
            }
            let (lj, dlj) = m.ln_jacobian(t);
            lp += prior + lj;
            grad.push((gx + p.prior.d_ln_density(v)) * m.dx_dtheta(t) + dlj);
        }
        Ok((lp, grad))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doc_models::Line;
    use nalgebra::{DMatrix, Matrix2, Vector2};

    const OPEN: (f64, f64) = (f64::NEG_INFINITY, f64::INFINITY);

    /// A line with normal priors is a Gaussian posterior in closed form: precision
    /// `A = JᵀJ/σ² + diag(1/s²)`, mean `A⁻¹(Jᵀy/σ² + μ/s²)`; the gradient vanishes at the mean
    /// and the log density falls by the quadratic form away from it.
    #[test]
    fn a_linear_gaussian_posterior_is_the_closed_form() {
        let (mu, s, sigma) = ([0.5, 1.0], [2.0, 0.5], 0.3);
        let params = vec![
            Parameter::new(
                "a",
                OPEN,
                Prior::Normal {
                    mean: mu[0],
                    sd: s[0],
                },
            ),
            Parameter::new(
                "b",
                OPEN,
                Prior::Normal {
                    mean: mu[1],
                    sd: s[1],
                },
            ),
        ];
        let mut post = LogPosterior::new(Line, params, sigma).unwrap();
        let j = DMatrix::from_fn(3, 2, |i, c| if c == 0 { 1.0 } else { i as f64 });
        let y = nalgebra::DVector::from_fn(3, |i, _| 1.0 + 2.0 * i as f64);
        let jtj = j.transpose() * &j / (sigma * sigma);
        let a = Matrix2::new(
            jtj[(0, 0)] + 1.0 / (s[0] * s[0]),
            jtj[(0, 1)],
            jtj[(1, 0)],
            jtj[(1, 1)] + 1.0 / (s[1] * s[1]),
        );
        let jty = j.transpose() * y / (sigma * sigma);
        let b = Vector2::new(
            jty[0] + mu[0] / (s[0] * s[0]),
            jty[1] + mu[1] / (s[1] * s[1]),
        );
        let mean = a.try_inverse().unwrap() * b;
        let (lp0, g) = post.value_and_gradient(&[mean[0], mean[1]]).unwrap();
        assert!(g.iter().all(|v| v.abs() < 1e-9), "{g:?}");
        let d = Vector2::new(0.13, -0.07);
        let (lp1, _) = post
            .value_and_gradient(&[mean[0] + d[0], mean[1] + d[1]])
            .unwrap();
        let quad = 0.5 * (d.transpose() * a * d)[0];
        assert!((lp0 - lp1 - quad).abs() < 1e-10, "{} vs {quad}", lp0 - lp1);
    }

    /// The gradient under interval and half-line maps and log-normal priors, against central
    /// differences of the log density at two steps.
    #[test]
    fn the_gradient_matches_central_differences() {
        let params = vec![
            Parameter::new("a", (-1.0, 4.0), Prior::Normal { mean: 1.0, sd: 0.7 }),
            Parameter::new(
                "b",
                (0.0, f64::INFINITY),
                Prior::LogNormal {
                    median: 2.0,
                    sd_log: 0.4,
                },
            ),
        ];
        let mut post = LogPosterior::new(Line, params, 0.4).unwrap();
        for theta in [[0.2, 0.6], [-1.3, 0.1], [2.0, -0.5]] {
            let (_, g) = post.value_and_gradient(&theta).unwrap();
            for h in [1e-5, 1e-6] {
                for k in 0..2 {
                    let mut up = theta;
                    let mut down = theta;
                    up[k] += h;
                    down[k] -= h;
                    let c = (post.value_and_gradient(&up).unwrap().0
                        - post.value_and_gradient(&down).unwrap().0)
                        / (2.0 * h);
                    assert!(
                        (c - g[k]).abs() < 1e-5 * (1.0 + c.abs()),
                        "{theta:?} {k}: {c} vs {}",
                        g[k]
                    );
                }
            }
        }
    }

    #[test]
    fn bad_positions_are_refused() {
        let params = vec![Parameter::new("a", (0.0, 4.0), Prior::Uniform); 2];
        let mut post = LogPosterior::new(Line, params, 0.1).unwrap();
        assert!(matches!(
            post.value_and_gradient(&[0.0]),
            Err(DensityError::Length {
                expected: 2,
                given: 1
            })
        ));
        let e = post.unconstrain(&[1.0, f64::NAN]).unwrap_err().to_string();
        assert!(e.contains("a = NaN"), "{e}");
    }
}
