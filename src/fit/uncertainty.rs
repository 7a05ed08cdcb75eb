//! How well a least-squares estimate is known (Wald): σ̂² = rᵀr/(n − p), the covariance
//! σ̂²(JᵀJ)⁻¹ from the Jacobian J of the residuals in the parameters' own units at the estimate,
//! standard errors, t-based 95 % intervals, correlations and the condition number of J·diag(θ̂).
//!
//! ```
//! use nalgebra::{DMatrix, DVector};
//! use neolung::fit::uncertainty::wald;
//! // y = a + b t at t = 0, 1, 2, 3 with residuals r: the textbook straight-line fit.
//! let j = DMatrix::from_fn(4, 2, |i, c| if c == 0 { 1.0 } else { i as f64 });
//! let r = DVector::from_vec(vec![0.1, -0.2, 0.15, -0.05]);
//! let names = ["a".to_string(), "b".to_string()];
//! let u = wald(&j, &r, &[1.0, 2.0], &names, &[0.0, 0.0], &[5.0, 5.0]);
//! assert_eq!(u.dof, 2);
//! let s2 = r.norm_squared() / 2.0;
//! assert!((u.std_error[1] - (s2 / 5.0).sqrt()).abs() < 1e-12); // Var b = σ²/Σ(t − t̄)²
//! assert!((u.correlation[0][1] + (9.0f64 / 14.0).sqrt()).abs() < 1e-12);
//! ```

// Indices run below the dimensions of J (n × p) and of the p × p covariance, and over the p
// scales and standard errors built here.
#![allow(clippy::indexing_slicing)]

use super::lm::{Blocks, Jacobian};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use std::fmt;

/// |correlation| above which a pair is reported.
///
/// ```
/// assert_eq!(neolung::fit::uncertainty::CORRELATION_WARNING, 0.95);
/// ```
pub const CORRELATION_WARNING: f64 = 0.95;

/// Which bound.
///
/// ```
/// use neolung::fit::uncertainty::Bound;
/// assert_eq!(serde_json::to_string(&Bound::Lower).unwrap(), "\"lower\"");
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Bound {
    /// The lower bound.
    Lower,
    /// The upper bound.
    Upper,
}

/// Something the user should know before trusting the intervals.
///
/// ```
/// use neolung::fit::uncertainty::Warning;
/// let w = Warning::Correlated { params: ["gamma".into(), "k".into()], correlation: -0.994 };
/// assert!(w.to_string().contains("gamma and k are correlated (r = -0.994)"));
/// let json = serde_json::to_value(&w).unwrap();
/// assert_eq!(json["kind"], "correlated");
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Warning {
    /// A pair with |correlation| > [`CORRELATION_WARNING`].
    Correlated {
        /// The two parameters.
        params: [String; 2],
        /// Their correlation.
        correlation: f64,
    },
    /// An estimate on a bound: the interval assumes an interior optimum.
    AtBound {
        /// The parameter.
        param: String,
        /// Which bound.
        bound: Bound,
        /// Its value.
        value: f64,
    },
    /// JᵀJ is singular: some combination of the parameters is not determined at all.
    Singular,
    /// As many residuals as parameters: σ̂ is undefined.
    NoDegreesOfFreedom,
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Warning::Correlated {
                params: [a, b],
                correlation,
            } => write!(
                f,
                "{a} and {b} are correlated (r = {correlation:.3}): the data determine a \
                 combination of them better than either"
            ),
            Warning::AtBound {
                param,
                bound,
                value,
            } => write!(
                f,
                "{param} is at its {} bound {value}: its interval assumes an interior optimum",
                match bound {
                    Bound::Lower => "lower",
                    Bound::Upper => "upper",
                }
            ),
            Warning::Singular => write!(
                f,
                "the Jacobian is singular at the estimate: some parameter combination is not \
                 determined, and the standard errors are infinite"
            ),
            Warning::NoDegreesOfFreedom => write!(
                f,
                "as many residuals as parameters: no degrees of freedom for σ̂"
            ),
        }
    }
}

/// The Wald uncertainty of an estimate.
///
/// ```
/// use nalgebra::{DMatrix, DVector};
/// use neolung::fit::uncertainty::{Warning, wald};
/// // Two parameters seen only through their sum: singular, infinite standard errors.
/// let j = DMatrix::from_fn(3, 2, |_, _| 1.0);
/// let r = DVector::from_vec(vec![0.1, -0.1, 0.05]);
/// let u = wald(&j, &r, &[1.0, 1.0], &["a".into(), "b".into()], &[0.0, 0.0], &[2.0, 2.0]);
/// assert!(u.std_error.iter().all(|s| s.is_infinite()));
/// assert_eq!(u.warnings, [Warning::Singular]);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Uncertainty {
    /// σ̂ = √(rᵀr/(n − p)), in the residuals' units.
    pub sigma: f64,
    /// Degrees of freedom n − p.
    pub dof: usize,
    /// Standard errors, in the parameters' units (∞ where undetermined).
    pub std_error: Vec<f64>,
    /// Lower ends of the 95 % intervals θ̂ − t(0.975, n − p)·SE.
    pub ci_low: Vec<f64>,
    /// Upper ends.
    pub ci_high: Vec<f64>,
    /// Correlations, p × p (NaN where undetermined).
    pub correlation: Vec<Vec<f64>>,
    /// Condition number of J·diag(θ̂).
    pub condition_number: f64,
    /// What to know before trusting the intervals.
    pub warnings: Vec<Warning>,
}

impl Uncertainty {
    /// Nothing known about `p` parameters (after a model failure): NaN everywhere.
    ///
    /// ```
    /// let u = neolung::fit::uncertainty::Uncertainty::unknown(2);
    /// assert!(u.sigma.is_nan() && u.correlation[1][0].is_nan() && u.warnings.is_empty());
    /// ```
    pub fn unknown(p: usize) -> Uncertainty {
        Uncertainty {
            sigma: f64::NAN,
            dof: 0,
            std_error: vec![f64::NAN; p],
            ci_low: vec![f64::NAN; p],
            ci_high: vec![f64::NAN; p],
            correlation: vec![vec![f64::NAN; p]; p],
            condition_number: f64::NAN,
            warnings: Vec::new(),
        }
    }
}

/// The Wald uncertainty from the Jacobian `j` (n × p, own units) and residuals `r` at
/// `estimate`, with the fitted `names` and their bounds (for the at-bound warnings).
///
/// The covariance is computed from the SVD of J·diag(θ̂) (θ̂ = 0 scaled by 1), whose columns
/// are comparable where J's own differ by orders of magnitude. A column free to cross zero
/// (lower < 0 < upper, as a [baseline](super::baseline) term's) has no scale of its own: its
/// bounds' larger magnitude scales it, so that an estimate near 0 does not make J·diag(θ̂)
/// look singular.
///
/// ```
/// use nalgebra::{DMatrix, DVector};
/// use neolung::fit::uncertainty::{Bound, Warning, wald};
/// // One parameter, estimated on its upper bound.
/// let j = DMatrix::from_element(4, 1, 2.0);
/// let r = DVector::from_vec(vec![0.1, -0.1, 0.2, 0.0]);
/// let u = wald(&j, &r, &[3.0], &["c".into()], &[1.0], &[3.0]);
/// assert!((u.sigma - (0.06f64 / 3.0).sqrt()).abs() < 1e-15);
/// assert!((u.std_error[0] - u.sigma / 4.0).abs() < 1e-15); // σ̂ (JᵀJ)^-½ = σ̂/√16
/// assert!(matches!(&u.warnings[0], Warning::AtBound { bound: Bound::Upper, .. }));
/// ```
pub fn wald(
    j: &DMatrix<f64>,
    r: &DVector<f64>,
    estimate: &[f64],
    names: &[String],
    lower: &[f64],
    upper: &[f64],
) -> Uncertainty {
    wald_of(
        &Jacobian::Dense(j.clone()),
        r,
        estimate,
        names,
        lower,
        upper,
    )
}

/// [`wald`] from a Jacobian dense or in blocks ([`Jacobian`]). In blocks, the covariance is
/// the inverse of the Gram matrix of J·diag(θ̂) through its sparse Cholesky factor (a long
/// recording's, whose dense SVD would take minutes and gigabytes), and the condition number is
/// from Lanczos iterations on that Gram matrix and its inverse.
///
/// ```
/// use nalgebra::{DMatrix, DVector};
/// use neolung::fit::lm::{Block, Blocks, Jacobian};
/// use neolung::fit::uncertainty::{wald, wald_of};
/// let dense = DMatrix::from_fn(40, 2, |i, c| if c == 0 { 1.0 } else { (i as f64).sqrt() });
/// let blocks = Blocks::new(40, 2, vec![
///     Block { row: 0, columns: vec![0], values: dense.columns(0, 1).into() },
///     Block { row: 0, columns: vec![1], values: dense.columns(1, 1).into() },
/// ]).unwrap();
/// let r = DVector::from_fn(40, |i, _| (i as f64).cos());
/// let names = ["a".to_string(), "b".to_string()];
/// let a = wald(&dense, &r, &[1.0, 2.0], &names, &[0.0; 2], &[5.0; 2]);
/// let b = wald_of(&Jacobian::Blocks(blocks), &r, &[1.0, 2.0], &names, &[0.0; 2], &[5.0; 2]);
/// assert!((a.std_error[1] - b.std_error[1]).abs() < 1e-12 * a.std_error[1]);
/// assert!((a.condition_number - b.condition_number).abs() < 1e-9 * a.condition_number);
/// ```
pub fn wald_of(
    j: &Jacobian,
    r: &DVector<f64>,
    estimate: &[f64],
    names: &[String],
    lower: &[f64],
    upper: &[f64],
) -> Uncertainty {
    let (n, p) = j.shape();
    let dof = n.saturating_sub(p);
    let sigma = (r.norm_squared() / dof as f64).sqrt();
    let scale: Vec<f64> = (0..p)
        .map(|i| match (estimate.get(i), lower.get(i), upper.get(i)) {
            (_, Some(&lo), Some(&hi)) if lo < 0.0 && hi > 0.0 && (hi - lo).is_finite() => {
                lo.abs().max(hi)
            }
            (Some(&v), _, _) if v != 0.0 && v.is_finite() => v,
            _ => 1.0,
        })
        .collect();
    let mut js = j.clone();
    js.scale_columns(&DVector::from_column_slice(&scale));
    let (cov, condition_number) = match &js {
        Jacobian::Dense(js) => scaled_covariance(js),
        Jacobian::Blocks(js) => blocks_covariance(js),
    };
    let cov = cov.map(|c| DMatrix::from_fn(p, p, |a, b| c[(a, b)] * scale[a] * scale[b]));
    let variance = |i: usize| {
        cov.as_ref()
            .map_or(f64::INFINITY, |c| sigma * sigma * c[(i, i)])
    };
    let std_error: Vec<f64> = (0..p).map(|i| variance(i).sqrt()).collect();
    let t = if dof > 0 {
        student_t_quantile(0.975, dof as f64)
    } else {
        f64::NAN
    };
    let at = |i: usize| estimate.get(i).copied().unwrap_or(f64::NAN);
    let correlation: Vec<Vec<f64>> = (0..p)
        .map(|a| {
            (0..p)
                .map(|b| match &cov {
                    Some(c) => c[(a, b)] / (c[(a, a)] * c[(b, b)]).sqrt(),
                    None => f64::NAN,
                })
                .collect()
        })
        .collect();
    let warnings = warnings(
        &correlation,
        estimate,
        names,
        lower,
        upper,
        cov.is_none(),
        dof,
    );
    Uncertainty {
        sigma,
        dof,
        ci_low: (0..p).map(|i| at(i) - t * std_error[i]).collect(),
        ci_high: (0..p).map(|i| at(i) + t * std_error[i]).collect(),
        std_error,
        correlation,
        condition_number,
        warnings,
    }
}

/// (J_sᵀJ_s)⁻¹ from the SVD of J_s (None if singular), and J_s's condition number.
fn scaled_covariance(js: &DMatrix<f64>) -> (Option<DMatrix<f64>>, f64) {
    let (n, p) = js.shape();
    let Some((values, v)) = (n >= p && p > 0)
        .then(|| crate::linalg::values_and_v(js))
        .flatten()
    else {
        return (None, f64::INFINITY);
    };
    let (smax, smin) = (values.first(), values.last());
    let (Some(&smax), Some(&smin)) = (smax, smin) else {
        return (None, f64::INFINITY);
    };
    let cond = if smin > 0.0 {
        smax / smin
    } else {
        f64::INFINITY
    };
    if smin.is_nan() || smin <= smax * f64::EPSILON * n as f64 {
        return (None, cond);
    }
    let mut vs = v.clone();
    for (mut col, s) in vs.column_iter_mut().zip(&values) {
        col /= s * s;
    }
    (Some(vs * v.transpose()), cond)
}

/// [`scaled_covariance`] for J_s in blocks: (J_sᵀJ_s)⁻¹ through the sparse Cholesky factor of
/// J_sᵀJ_s, None where it has none or J_s is as singular as the dense test finds it.
fn blocks_covariance(js: &Blocks) -> (Option<DMatrix<f64>>, f64) {
    let (n, p) = js.shape();
    if n < p || p == 0 {
        return (None, f64::INFINITY);
    }
    let gram = js.gram();
    let order = js.envelope_order(&gram);
    let factor = crate::linalg::envelope::Envelope::factor(&gram, &order);
    let cond = crate::linalg::condition_from_gram(&gram, factor.as_ref());
    match factor {
        Some(f) if cond.is_finite() && cond * f64::EPSILON * (n as f64) < 1.0 => {
            let inverse = f.inverse();
            (Some((&inverse + inverse.transpose()) * 0.5), cond)
        }
        _ => (None, cond),
    }
}

fn warnings(
    correlation: &[Vec<f64>],
    estimate: &[f64],
    names: &[String],
    lower: &[f64],
    upper: &[f64],
    singular: bool,
    dof: usize,
) -> Vec<Warning> {
    let name = |i: usize| names.get(i).cloned().unwrap_or_default();
    let mut out = Vec::new();
    if singular {
        out.push(Warning::Singular);
    }
    if dof == 0 {
        out.push(Warning::NoDegreesOfFreedom);
    }
    for (a, row) in correlation.iter().enumerate() {
        for (b, &c) in row.iter().enumerate().skip(a + 1) {
            if c.abs() > CORRELATION_WARNING {
                out.push(Warning::Correlated {
                    params: [name(a), name(b)],
                    correlation: c,
                });
            }
        }
    }
    for (i, ((&x, &lo), &hi)) in estimate.iter().zip(lower).zip(upper).enumerate() {
        // The LM projects onto the box, so an estimate on a bound sits on it to rounding.
        let near = |b: f64| (x - b).abs() <= 1e-6 * (hi - lo).abs();
        let bound = if near(lo) {
            Some((Bound::Lower, lo))
        } else if near(hi) {
            Some((Bound::Upper, hi))
        } else {
            None
        };
        if let Some((bound, value)) = bound {
            out.push(Warning::AtBound {
                param: name(i),
                bound,
                value,
            });
        }
    }
    out
}

/// The `p` quantile of Student's t distribution with `dof` degrees of freedom (`dof` > 0,
/// 0 < p < 1): bisection on the CDF 1 − I_{ν/(ν+t²)}(ν/2, ½)/2, to rounding.
///
/// ```
/// use neolung::fit::uncertainty::student_t_quantile;
/// // ν = 1 is the Cauchy distribution: tan(π(p − ½)).
/// let cauchy = (std::f64::consts::PI * 0.475).tan();
/// assert!((student_t_quantile(0.975, 1.0) - cauchy).abs() < 1e-9 * cauchy);
/// assert!((student_t_quantile(0.975, 1e7) - 1.959964).abs() < 1e-5); // → the normal's
/// assert!(student_t_quantile(0.5, 4.0).abs() < 1e-12);
/// ```
pub fn student_t_quantile(p: f64, dof: f64) -> f64 {
    if !(p > 0.0 && p < 1.0 && dof > 0.0) {
        return f64::NAN;
    }
    if p < 0.5 {
        return -student_t_quantile(1.0 - p, dof);
    }
    let cdf = |t: f64| 1.0 - 0.5 * regularized_beta(dof / (dof + t * t), 0.5 * dof, 0.5);
    increasing_root(cdf, p, 1.0)
}

/// The `p` quantile of the χ² distribution with `dof` degrees of freedom (`dof` > 0,
/// 0 < p < 1): bisection on the CDF P(ν/2, x/2), the regularized lower incomplete gamma, to
/// rounding. The simultaneous profile threshold of `p` parameters is its 0.95 quantile.
///
/// ```
/// use neolung::fit::uncertainty::chi_squared_quantile;
/// // ν = 2 is the exponential of mean 2: x = −2 ln(1 − p).
/// assert!((chi_squared_quantile(0.95, 2.0) + 2.0 * 0.05f64.ln()).abs() < 1e-12);
/// assert!((chi_squared_quantile(0.95, 1.0) - 1.959964f64.powi(2)).abs() < 1e-5); // the normal's
/// assert!(chi_squared_quantile(1.5, 3.0).is_nan());
/// ```
pub fn chi_squared_quantile(p: f64, dof: f64) -> f64 {
    if !(p > 0.0 && p < 1.0 && dof > 0.0) {
        return f64::NAN;
    }
    increasing_root(|x| regularized_gamma(0.5 * dof, 0.5 * x), p, dof.max(1.0))
}

/// The `x ≥ 0` where the increasing `cdf` reaches `p`: doubling from `hi` to bracket it, then
/// bisection to rounding.
fn increasing_root(cdf: impl Fn(f64) -> f64, p: f64, mut hi: f64) -> f64 {
    while cdf(hi) < p && hi < 1e300 {
        hi *= 2.0;
    }
    let mut lo = 0.0;
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if cdf(mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 4.0 * f64::EPSILON * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// The regularized lower incomplete gamma function P(a, x): its series below x = a + 1, the
/// continued fraction of 1 − P (Lentz) above, where each converges fast.
fn regularized_gamma(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let front = (a * x.ln() - x - libm::lgamma(a)).exp();
    if x < a + 1.0 {
        let (mut term, mut sum, mut ap) = (1.0 / a, 1.0 / a, a);
        for _ in 0..1000 {
            ap += 1.0;
            term *= x / ap;
            sum += term;
            if term.abs() < sum.abs() * 1e-17 {
                break;
            }
        }
        return front * sum;
    }
    const TINY: f64 = 1e-300;
    let guard = |v: f64| if v.abs() < TINY { TINY } else { v };
    let mut b = x + 1.0 - a;
    let (mut c, mut d) = (1.0 / TINY, 1.0 / b);
    let mut h = d;
    for i in 1..=1000 {
        let i = f64::from(i);
        let an = -i * (i - a);
        b += 2.0;
        d = 1.0 / guard(an * d + b);
        c = guard(b + an / c);
        let delta = d * c;
        h *= delta;
        if (delta - 1.0).abs() < 1e-16 {
            break;
        }
    }
    1.0 - front * h
}

/// The regularized incomplete beta function I_x(a, b), by its continued fraction (Lentz).
fn regularized_beta(x: f64, a: f64, b: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front =
        libm::lgamma(a + b) - libm::lgamma(a) - libm::lgamma(b) + a * x.ln() + b * (1.0 - x).ln();
    // The fraction converges fast for x < (a + 1)/(a + b + 2); otherwise use the symmetry.
    if x < (a + 1.0) / (a + b + 2.0) {
        ln_front.exp() * beta_fraction(x, a, b) / a
    } else {
        1.0 - ln_front.exp() * beta_fraction(1.0 - x, b, a) / b
    }
}

fn beta_fraction(x: f64, a: f64, b: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let guard = |v: f64| if v.abs() < TINY { TINY } else { v };
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 / guard(1.0 - qab * x / qap);
    let mut h = d;
    for m in 1..=500 {
        let m = f64::from(m);
        let m2 = 2.0 * m;
        let aa = m * (b - m) * x / ((qam + m2) * (a + m2));
        d = 1.0 / guard(1.0 + aa * d);
        c = guard(1.0 + aa / c);
        h *= d * c;
        let aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        d = 1.0 / guard(1.0 + aa * d);
        c = guard(1.0 + aa / c);
        let delta = d * c;
        h *= delta;
        if (delta - 1.0).abs() < 1e-16 {
            break;
        }
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn t_quantiles_match_closed_forms_and_tables() {
        // ν = 2: t = (2p − 1)/√(2p(1 − p)).
        for p in [0.6f64, 0.9, 0.975, 0.999] {
            let exact = (2.0 * p - 1.0) / (2.0 * p * (1.0 - p)).sqrt();
            assert!(
                (student_t_quantile(p, 2.0) - exact).abs() < 1e-10 * exact,
                "{p}"
            );
        }
        // ν = 4: t = sign·√(4/√α · cos(⅓ arccos √α) − 4), α = 4p(1 − p).
        for p in [0.8, 0.975] {
            let alpha: f64 = 4.0 * p * (1.0 - p);
            let q = alpha.sqrt();
            let exact = (4.0 / q * ((q.acos()) / 3.0).cos() - 4.0).sqrt();
            assert!(
                (student_t_quantile(p, 4.0) - exact).abs() < 1e-9 * exact,
                "{p}"
            );
        }
        // Published table values of t(0.975, ν).
        for (nu, t) in [
            (10.0, 2.228138852),
            (30.0, 2.042272456),
            (120.0, 1.979930405),
        ] {
            assert!((student_t_quantile(0.975, nu) - t).abs() < 1e-8, "{nu}");
        }
    }

    #[test]
    fn chi_squared_quantiles_match_closed_forms() {
        // Even ν = 2m: the survival function is e^(−x/2) Σ_{k<m} (x/2)^k / k!.
        let survival_even = |x: f64, m: u32| {
            let mut term = 1.0;
            let mut sum = 1.0;
            for k in 1..m {
                term *= 0.5 * x / f64::from(k);
                sum += term;
            }
            (-0.5 * x).exp() * sum
        };
        for m in [1u32, 2, 3, 5, 10, 25] {
            for p in [0.05, 0.5, 0.95, 0.999] {
                let x = chi_squared_quantile(p, 2.0 * f64::from(m));
                assert!(
                    (survival_even(x, m) - (1.0 - p)).abs() < 1e-12,
                    "ν {} p {p}",
                    2 * m
                );
            }
        }
        // ν = 1: P = erf(√(x/2)); ν = 3: Q = erfc(√(x/2)) + √(2x/π) e^(−x/2).
        for p in [0.05, 0.5, 0.95, 0.999] {
            let x = chi_squared_quantile(p, 1.0);
            assert!((libm::erf((0.5 * x).sqrt()) - p).abs() < 1e-12, "ν 1 p {p}");
            let x = chi_squared_quantile(p, 3.0);
            let q = libm::erfc((0.5 * x).sqrt())
                + (2.0 * x / std::f64::consts::PI).sqrt() * (-0.5 * x).exp();
            assert!((q - (1.0 - p)).abs() < 1e-12, "ν 3 p {p}");
        }
        // Published 0.95 points.
        for (nu, x) in [(4.0, 9.487729037), (6.0, 12.59158724), (7.0, 14.06714045)] {
            assert!((chi_squared_quantile(0.95, nu) - x).abs() < 1e-7, "{nu}");
        }
    }
}
