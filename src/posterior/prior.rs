//! Priors of one parameter: `uniform` on its bounds, `lognormal(median, sd_log)`,
//! `normal(mean, sd)` (truncated to the bounds) and `halfnormal(scale)`, as written on the
//! command line (`--prior k=lognormal(0.07,0.3)`) and in `[priors]` tables.
//!
//! ```
//! use neolung::posterior::prior::Prior;
//! let p: Prior = "lognormal(0.07, 0.3)".parse().unwrap();
//! assert_eq!(p, Prior::LogNormal { median: 0.07, sd_log: 0.3 });
//! assert!(p.check("k", (0.0, 1.0)).is_ok());
//! ```

use std::fmt;
use std::str::FromStr;

/// A prior of one parameter (its log density up to a constant where it is truncated).
///
/// ```
/// use neolung::posterior::prior::Prior;
/// let p = Prior::Normal { mean: 1.0, sd: 0.5 };
/// assert!((p.ln_density(1.5) - p.ln_density(1.0) + 0.5).abs() < 1e-12);
/// assert_eq!(p.to_string(), "normal(1, 0.5)");
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Prior {
    /// Flat on the parameter's bounds (which must be finite).
    Uniform,
    /// `ln x ~ N(ln median, sd_log²)`, for x > 0.
    LogNormal {
        /// Its median.
        median: f64,
        /// The SD of `ln x`.
        sd_log: f64,
    },
    /// `x ~ N(mean, sd²)`, truncated to the bounds.
    Normal {
        /// Its mean.
        mean: f64,
        /// Its SD.
        sd: f64,
    },
    /// `|x| ~ N(0, scale²)`, for x ≥ 0: a noise SD's prior.
    HalfNormal {
        /// Its scale.
        scale: f64,
    },
}

/// A prior that cannot be: unknown, malformed, of a scale ≤ 0, or whose support misses the
/// parameter's bounds.
///
/// ```
/// use neolung::posterior::prior::{Prior, PriorError};
/// let e = "gamma(2, 1)".parse::<Prior>().unwrap_err();
/// assert!(matches!(e, PriorError::Unknown(_)));
/// assert!(e.to_string().contains("uniform, lognormal(median, sd_log)"));
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PriorError {
    /// Not one of the priors.
    #[error(
        "unknown prior '{0}' (uniform, lognormal(median, sd_log), normal(mean, sd), \
         halfnormal(scale))"
    )]
    Unknown(String),
    /// The right name with the wrong arguments.
    #[error("prior '{text}': {why}")]
    Malformed {
        /// What was written.
        text: String,
        /// What is wrong with it.
        why: String,
    },
    /// A scale or location outside its domain.
    #[error("prior {prior}: {why}")]
    Domain {
        /// The prior.
        prior: String,
        /// Which argument, and why.
        why: String,
    },
    /// The prior puts no mass inside the parameter's bounds, or needs bounds it lacks.
    #[error("the prior {prior} of {name} does not fit its bounds {lo} … {hi}: {why}")]
    Support {
        /// The parameter.
        name: String,
        /// The prior.
        prior: String,
        /// The lower bound.
        lo: f64,
        /// The upper bound.
        hi: f64,
        /// Why.
        why: String,
    },
    /// `NAME=PRIOR` without its `=`.
    #[error("'{0}' is not NAME=PRIOR (as in k=lognormal(0.07,0.3))")]
    Assignment(String),
}

impl Prior {
    /// The log density at `x` (up to a constant; `-inf` outside the support).
    ///
    /// ```
    /// use neolung::posterior::prior::Prior;
    /// let p = Prior::LogNormal { median: 2.0, sd_log: 0.5 };
    /// assert_eq!(p.ln_density(-1.0), f64::NEG_INFINITY);
    /// // The log-normal's density 1/(x s √2π) exp(−(ln x − ln m)²/2s²) at its median.
    /// let exact = -(2.0f64 * 0.5 * (2.0 * std::f64::consts::PI).sqrt()).ln();
    /// assert!((p.ln_density(2.0) - exact).abs() < 1e-12);
    /// ```
    pub fn ln_density(&self, x: f64) -> f64 {
        let ln_2pi = (2.0 * std::f64::consts::PI).ln();
        match *self {
            Prior::Uniform => 0.0,
            Prior::LogNormal { median, sd_log } if x > 0.0 => {
                let z = (x.ln() - median.ln()) / sd_log;
                -0.5 * z * z - x.ln() - sd_log.ln() - 0.5 * ln_2pi
            }
            Prior::Normal { mean, sd } => {
                let z = (x - mean) / sd;
                -0.5 * z * z - sd.ln() - 0.5 * ln_2pi
            }
            Prior::HalfNormal { scale } if x >= 0.0 => {
                let z = x / scale;
                -0.5 * z * z - scale.ln() + (2.0f64).ln() - 0.5 * ln_2pi
            }
            _ => f64::NEG_INFINITY,
        }
    }

    /// `d ln p / dx` at `x` (0 outside the support).
    ///
    /// ```
    /// use neolung::posterior::prior::Prior;
    /// let p = Prior::LogNormal { median: 2.0, sd_log: 0.5 };
    /// let h = 1e-6;
    /// let central = (p.ln_density(3.0 + h) - p.ln_density(3.0 - h)) / (2.0 * h);
    /// assert!((p.d_ln_density(3.0) - central).abs() < 1e-8);
    /// ```
    pub fn d_ln_density(&self, x: f64) -> f64 {
        match *self {
            Prior::Uniform => 0.0,
            Prior::LogNormal { median, sd_log } if x > 0.0 => {
                -((x.ln() - median.ln()) / (sd_log * sd_log) + 1.0) / x
            }
            Prior::Normal { mean, sd } => -(x - mean) / (sd * sd),
            Prior::HalfNormal { scale } if x >= 0.0 => -x / (scale * scale),
            _ => 0.0,
        }
    }

    /// Refused where the prior does not fit the bounds `(lo, hi)` of parameter `name`: a
    /// uniform needs finite bounds; a log-normal or half-normal needs some of `(0, ∞)`; a
    /// normal's mass inside them must not vanish (its mean within 8 SDs of them).
    ///
    /// ```
    /// use neolung::posterior::prior::Prior;
    /// assert!(Prior::Uniform.check("k", (0.0, 1.0)).is_ok());
    /// assert!(Prior::Uniform.check("k", (0.0, f64::INFINITY)).is_err());
    /// let far = Prior::Normal { mean: 10.0, sd: 0.1 };
    /// assert!(far.check("gamma", (0.0, 2.0)).unwrap_err().to_string().contains("gamma"));
    /// ```
    pub fn check(&self, name: &str, (lo, hi): (f64, f64)) -> Result<(), PriorError> {
        let why = match *self {
            Prior::Uniform if !(lo.is_finite() && hi.is_finite()) => {
                Some("a uniform prior needs finite bounds".to_string())
            }
            Prior::LogNormal { .. } | Prior::HalfNormal { .. } if hi <= 0.0 => {
                Some("its support is x > 0".to_string())
            }
            Prior::Normal { mean, sd } if mean < lo - 8.0 * sd || mean > hi + 8.0 * sd => {
                Some("its mean lies more than 8 SDs outside them".to_string())
            }
            _ => None,
        };
        match why {
            Some(why) => Err(PriorError::Support {
                name: name.to_string(),
                prior: self.to_string(),
                lo,
                hi,
                why,
            }),
            None => Ok(()),
        }
    }
}

impl fmt::Display for Prior {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Prior::Uniform => write!(f, "uniform"),
            Prior::LogNormal { median, sd_log } => write!(f, "lognormal({median}, {sd_log})"),
            Prior::Normal { mean, sd } => write!(f, "normal({mean}, {sd})"),
            Prior::HalfNormal { scale } => write!(f, "halfnormal({scale})"),
        }
    }
}

impl FromStr for Prior {
    type Err = PriorError;

    fn from_str(text: &str) -> Result<Prior, PriorError> {
        let t = text.trim();
        let (name, args) = match t.split_once('(') {
            Some((name, rest)) => {
                let inner = rest
                    .strip_suffix(')')
                    .ok_or_else(|| PriorError::Malformed {
                        text: t.to_string(),
                        why: "its arguments need a closing ')'".into(),
                    })?;
                (name.trim().to_ascii_lowercase(), Some(inner))
            }
            None => (t.to_ascii_lowercase(), None),
        };
        let numbers = arguments(t, args)?;
        let prior = match (name.as_str(), numbers.as_slice()) {
            ("uniform", []) => Prior::Uniform,
            ("lognormal", &[median, sd_log]) => Prior::LogNormal { median, sd_log },
            ("normal", &[mean, sd]) => Prior::Normal { mean, sd },
            ("halfnormal", &[scale]) => Prior::HalfNormal { scale },
            ("uniform" | "lognormal" | "normal" | "halfnormal", _) => {
                return Err(PriorError::Malformed {
                    text: t.to_string(),
                    why: format!("{name} takes {}", arity(&name)),
                });
            }
            _ => return Err(PriorError::Unknown(t.to_string())),
        };
        prior.check_domain()?;
        Ok(prior)
    }
}

impl Prior {
    /// Refused where a scale is ≤ 0 or a location is not finite.
    fn check_domain(&self) -> Result<(), PriorError> {
        let bad = |why: &str| {
            Err(PriorError::Domain {
                prior: self.to_string(),
                why: why.to_string(),
            })
        };
        match *self {
            Prior::LogNormal { median, .. } if !(median > 0.0 && median.is_finite()) => {
                bad("the median must be > 0")
            }
            Prior::LogNormal { sd_log: s, .. }
            | Prior::Normal { sd: s, .. }
            | Prior::HalfNormal { scale: s }
                if !(s > 0.0 && s.is_finite()) =>
            {
                bad("the scale must be > 0")
            }
            Prior::Normal { mean, .. } if !mean.is_finite() => bad("the mean must be finite"),
            _ => Ok(()),
        }
    }
}

/// What a prior's name takes.
fn arity(name: &str) -> &'static str {
    match name {
        "uniform" => "no arguments (its bounds are the parameter's)",
        "lognormal" => "two numbers: (median, sd_log)",
        "normal" => "two numbers: (mean, sd)",
        _ => "one number: (scale)",
    }
}

/// The numbers between the parentheses (none without them).
fn arguments(text: &str, args: Option<&str>) -> Result<Vec<f64>, PriorError> {
    let Some(args) = args else {
        return Ok(Vec::new());
    };
    (args.split(','))
        .map(|a| {
            a.trim().parse::<f64>().map_err(|_| PriorError::Malformed {
                text: text.to_string(),
                why: format!("'{}' is not a number", a.trim()),
            })
        })
        .collect()
}

/// `NAME=PRIOR`, as `--prior` takes it.
///
/// ```
/// use neolung::posterior::prior::{Prior, assignment};
/// let (name, p) = assignment("k=lognormal(0.07,0.3)").unwrap();
/// assert_eq!((name.as_str(), p), ("k", Prior::LogNormal { median: 0.07, sd_log: 0.3 }));
/// assert!(assignment("k").is_err());
/// assert!(assignment("k=normal(1, 0)").unwrap_err().to_string().contains("> 0"));
/// ```
pub fn assignment(text: &str) -> Result<(String, Prior), PriorError> {
    let (name, prior) =
        (text.split_once('=')).ok_or_else(|| PriorError::Assignment(text.into()))?;
    Ok((name.trim().to_string(), prior.parse()?))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every prior's derivative against central differences, inside its support.
    #[test]
    fn derivatives_match_central_differences() {
        let priors = [
            Prior::LogNormal {
                median: 0.07,
                sd_log: 0.3,
            },
            Prior::Normal { mean: 1.0, sd: 0.2 },
            Prior::HalfNormal { scale: 0.05 },
            Prior::Uniform,
        ];
        for p in priors {
            for x in [0.03, 0.07, 0.5, 1.3] {
                for h in [1e-5, 1e-6] {
                    let c = (p.ln_density(x + h) - p.ln_density(x - h)) / (2.0 * h);
                    let d = p.d_ln_density(x);
                    assert!(
                        (c - d).abs() < 1e-5 * (1.0 + d.abs()),
                        "{p} at {x}: {d} vs {c}"
                    );
                }
            }
        }
    }

    /// The densities integrate to 1 over their supports (a half-normal and a log-normal by
    /// the trapezoid rule on a fine grid).
    #[test]
    fn densities_are_normalised() {
        let integral = |p: Prior, hi: f64| {
            let n = 200_000;
            let h = hi / n as f64;
            (1..n)
                .map(|i| p.ln_density(i as f64 * h).exp() * h)
                .sum::<f64>()
        };
        let half = integral(Prior::HalfNormal { scale: 0.5 }, 10.0);
        let log = integral(
            Prior::LogNormal {
                median: 1.0,
                sd_log: 0.3,
            },
            20.0,
        );
        assert!(
            (half - 1.0).abs() < 1e-4 && (log - 1.0).abs() < 1e-4,
            "{half} {log}"
        );
    }

    #[test]
    fn malformed_priors_are_named() {
        for (text, needle) in [
            ("lognormal(0.07)", "takes two numbers"),
            ("normal(1, x)", "'x' is not a number"),
            ("normal(1, 0.2", "closing"),
            ("lognormal(-1, 0.3)", "median must be > 0"),
            ("halfnormal(0)", "scale must be > 0"),
            ("beta(1, 2)", "unknown prior"),
        ] {
            let e = text.parse::<Prior>().unwrap_err().to_string();
            assert!(e.contains(needle), "{text}: {e}");
        }
        assert_eq!("Uniform".parse::<Prior>().unwrap(), Prior::Uniform);
    }
}
