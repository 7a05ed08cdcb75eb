//! Global sensitivity analysis of any vector of scalar quantities over a box of parameters:
//! Morris elementary effects ([`morris`]), Sobol' first-order and total indices ([`sobol`]) and
//! derivative-based measures from exact gradients ([`dgsm`]).
//!
//! The inputs are independent and uniform on a box ([`Space`], linear, not logarithmic). The
//! quantities are a black box ([`Quantities`]): values at a point, and for DGSM their exact
//! gradients. [`model::ModelQuantities`] makes them from any
//! [`ParametricModel`](crate::model::ParametricModel) and a functional of its observables, with
//! gradients from one dual solve.
//!
//! Every estimator is seeded, evaluates its points in parallel into fixed slots, and draws each
//! random number from a stream fixed by the sample's index, so results are identical at any
//! thread count. A point where the model fails is counted and reported, never silently dropped.
//!
//! ```
//! use neolung::gsa::{Space, doc::Ishigami, sobol};
//! let space = Space::uniform(&["x1", "x2", "x3"], &[-std::f64::consts::PI; 3], &[std::f64::consts::PI; 3]).unwrap();
//! let mut opts = sobol::Options::default();
//! opts.samples = 1024;
//! opts.bootstrap = 100;
//! let r = sobol::analyse(&Ishigami::default(), &space, &opts, &|_| {}).unwrap();
//! assert!((r.quantities[0].total[0].estimate - 0.5576).abs() < 0.05);
//! ```
// Indices run over the d inputs and q quantities of one analysis, sized together.
#![allow(clippy::indexing_slicing)]

pub mod dgsm;
pub mod doc;
pub mod model;
pub mod morris;
pub mod runs;
pub mod sequence;
pub mod sobol;
mod stats;

pub use stats::Interval;

use serde::{Deserialize, Serialize};
use std::sync::atomic::AtomicBool;

/// Independent uniform inputs on a box `lower ≤ x ≤ upper` (linear scale).
///
/// ```
/// use neolung::gsa::Space;
/// let s = Space::uniform(&["a", "b"], &[0.0, 1.0], &[2.0, 3.0]).unwrap();
/// assert_eq!(s.point(&[0.5, 0.0]), vec![1.0, 1.0]);
/// assert!(Space::uniform(&["a"], &[1.0], &[1.0]).is_err()); // empty range
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct Space {
    /// Input names.
    pub names: Vec<String>,
    /// Lower ends.
    pub lower: Vec<f64>,
    /// Upper ends.
    pub upper: Vec<f64>,
}

impl Space {
    /// The box, checked: as many ends as names, finite, lower < upper, names distinct.
    ///
    /// ```
    /// use neolung::gsa::Space;
    /// assert!(Space::uniform(&["a", "a"], &[0.0, 0.0], &[1.0, 1.0]).is_err());
    /// ```
    pub fn uniform<S: AsRef<str>>(
        names: &[S],
        lower: &[f64],
        upper: &[f64],
    ) -> Result<Space, GsaError> {
        let names: Vec<String> = names.iter().map(|s| s.as_ref().to_string()).collect();
        if names.is_empty() || lower.len() != names.len() || upper.len() != names.len() {
            return Err(GsaError::Invalid(format!(
                "{} names, {} lower and {} upper ends",
                names.len(),
                lower.len(),
                upper.len()
            )));
        }
        for (i, n) in names.iter().enumerate() {
            let (a, b) = (lower[i], upper[i]);
            if !(a.is_finite() && b.is_finite() && a < b) {
                return Err(GsaError::Invalid(format!(
                    "{n}: range [{a}, {b}] must be finite with lower < upper"
                )));
            }
            if names[..i].contains(n) {
                return Err(GsaError::Invalid(format!("{n} is listed twice")));
            }
        }
        Ok(Space {
            names,
            lower: lower.to_vec(),
            upper: upper.to_vec(),
        })
    }

    /// The box `[a, b] × nominal` around nominal values (all non-zero), ends ordered.
    ///
    /// ```
    /// use neolung::gsa::Space;
    /// let s = Space::around(&["k"], &[2.0], (0.5, 1.5)).unwrap();
    /// assert_eq!((s.lower[0], s.upper[0]), (1.0, 3.0));
    /// ```
    pub fn around<S: AsRef<str>>(
        names: &[S],
        nominal: &[f64],
        (a, b): (f64, f64),
    ) -> Result<Space, GsaError> {
        if !(a.is_finite() && b.is_finite() && a < b) {
            return Err(GsaError::Invalid(format!(
                "range factors {a},{b}: need finite a < b"
            )));
        }
        let ends = |f: f64| nominal.iter().map(|v| v * f).collect::<Vec<_>>();
        let (lo, hi) = (ends(a), ends(b));
        let lower = lo
            .iter()
            .zip(&hi)
            .map(|(x, y)| x.min(*y))
            .collect::<Vec<_>>();
        let upper = lo
            .iter()
            .zip(&hi)
            .map(|(x, y)| x.max(*y))
            .collect::<Vec<_>>();
        Space::uniform(names, &lower, &upper)
    }

    /// Number of inputs.
    ///
    /// ```
    /// use neolung::gsa::Space;
    /// assert_eq!(Space::uniform(&["a"], &[0.0], &[1.0]).unwrap().dim(), 1);
    /// ```
    pub fn dim(&self) -> usize {
        self.names.len()
    }

    /// The point of the box at unit-cube coordinates `u`.
    ///
    /// ```
    /// use neolung::gsa::Space;
    /// let s = Space::uniform(&["a"], &[2.0], &[4.0]).unwrap();
    /// assert_eq!(s.point(&[0.25]), vec![2.5]);
    /// ```
    pub fn point(&self, u: &[f64]) -> Vec<f64> {
        (u.iter().enumerate())
            .map(|(i, &ui)| self.lower[i] + ui * (self.upper[i] - self.lower[i]))
            .collect()
    }

    /// The width `b_i − a_i` of each range.
    ///
    /// ```
    /// use neolung::gsa::Space;
    /// assert_eq!(Space::uniform(&["a"], &[2.0], &[4.0]).unwrap().widths(), vec![2.0]);
    /// ```
    pub fn widths(&self) -> Vec<f64> {
        self.lower
            .iter()
            .zip(&self.upper)
            .map(|(a, b)| b - a)
            .collect()
    }
}

/// Why one point could not be evaluated (a model domain or integrator failure).
///
/// ```
/// use neolung::gsa::PointFailure;
/// let f = PointFailure::new("integrator: step size too small");
/// assert_eq!(f.to_string(), "integrator: step size too small");
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, thiserror::Error)]
#[error("{message}")]
pub struct PointFailure {
    /// What went wrong, as the model said it.
    pub message: String,
}

impl PointFailure {
    /// A failure with this message.
    ///
    /// ```
    /// use neolung::gsa::PointFailure;
    /// assert_eq!(PointFailure::new("x").message, "x");
    /// ```
    pub fn new(message: impl Into<String>) -> PointFailure {
        PointFailure {
            message: message.into(),
        }
    }
}

/// Scalar quantities of interest as functions of a point of the box.
///
/// ```
/// use neolung::gsa::{PointFailure, Quantities};
/// /// f(x) = x₀ + 2 x₁.
/// struct Sum;
/// impl Quantities for Sum {
///     fn names(&self) -> Vec<String> { vec!["f".into()] }
///     fn values(&self, x: &[f64]) -> Result<Vec<f64>, PointFailure> { Ok(vec![x[0] + 2.0 * x[1]]) }
///     fn gradients(&self, x: &[f64]) -> Result<(Vec<f64>, Vec<Vec<f64>>), PointFailure> {
///         Ok((self.values(x)?, vec![vec![1.0, 2.0]]))
///     }
/// }
/// assert_eq!(Sum.values(&[1.0, 1.0]).unwrap(), vec![3.0]);
/// ```
pub trait Quantities: Sync {
    /// The quantities' names, in the order of [`values`](Self::values).
    ///
    /// ```
    /// use neolung::gsa::{Quantities, doc::Ishigami};
    /// assert_eq!(Ishigami::default().names(), ["f"]);
    /// ```
    fn names(&self) -> Vec<String>;

    /// The quantities at `x`.
    ///
    /// ```
    /// use neolung::gsa::{Quantities, doc::Ishigami};
    /// assert_eq!(Ishigami::default().values(&[0.0, 0.0, 0.0]).unwrap(), vec![0.0]);
    /// ```
    fn values(&self, x: &[f64]) -> Result<Vec<f64>, PointFailure>;

    /// The quantities at `x` and their exact gradients, `[quantity][input]`.
    ///
    /// ```
    /// use neolung::gsa::{Quantities, doc::Ishigami};
    /// let (_, g) = Ishigami::default().gradients(&[0.0, 0.0, 0.0]).unwrap();
    /// assert_eq!(g[0][0], 1.0); // ∂f/∂x₁ = cos x₁ (1 + b x₃⁴) = 1 at 0
    /// ```
    fn gradients(&self, x: &[f64]) -> Result<(Vec<f64>, Vec<Vec<f64>>), PointFailure>;
}

/// Why an analysis could not run.
///
/// ```
/// use neolung::gsa::{GsaError, Space};
/// let e = Space::uniform(&["a"], &[f64::NAN], &[1.0]).unwrap_err();
/// assert!(matches!(e, GsaError::Invalid(_)));
/// ```
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GsaError {
    /// Bad options or a bad box.
    #[error("invalid global sensitivity analysis: {0}")]
    Invalid(String),
    /// The quantities returned a different number of values than they have names.
    #[error("the quantities returned {got} values for {names} names")]
    Shape {
        /// Values returned.
        got: usize,
        /// Names declared.
        names: usize,
    },
    /// Runs are missing: the analysis needs every run of its design (all shards merged).
    #[error(
        "{missing} runs of the {method:?} design are missing (a shard not merged, or not finished)"
    )]
    Incomplete {
        /// The estimator.
        method: runs::Method,
        /// Runs missing.
        missing: usize,
    },
    /// A stored run that does not belong to this analysis.
    #[error("stored run refused: {0}")]
    Record(String),
    /// Stopped on request before every run was made ([`run_until`]); nothing was kept.
    #[error("stopped on request after {done} of {total} runs")]
    Stopped {
        /// Runs made.
        done: usize,
        /// Runs of the design.
        total: usize,
    },
}

/// Failed points of one analysis: how many, and why, grouped by the message with its numbers
/// left out (the same failure at different points is one reason).
///
/// ```
/// use neolung::gsa::{Failures, PointFailure};
/// let f = Failures::count(&[
///     Err(PointFailure::new("C_A = -0.002 left the domain")),
///     Ok(()),
///     Err(PointFailure::new("C_A = -1.5e-7 left the domain")),
/// ]);
/// assert_eq!((f.points, f.reasons.len(), f.reasons[0].count), (2, 1, 2));
/// assert_eq!(f.reasons[0].pattern, "C_A = # left the domain");
/// // Names with digits and a lone minus stay as they are.
/// let g = Failures::count::<()>(&[Err(PointFailure::new("x1 - 2.5e-3 at [1, -2]"))]);
/// assert_eq!(g.reasons[0].pattern, "x1 - # at [#, #]");
/// ```
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Failures {
    /// Points that failed.
    pub points: usize,
    /// Each distinct reason, in order of first appearance.
    pub reasons: Vec<Reason>,
}

/// One reason for failed points.
///
/// ```
/// use neolung::gsa::{Failures, PointFailure};
/// let f = Failures::count::<()>(&[Err(PointFailure::new("t = 0.5: step size underflow"))]);
/// assert_eq!(f.reasons[0].example, "t = 0.5: step size underflow");
/// ```
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Reason {
    /// The message with every number replaced by `#`.
    pub pattern: String,
    /// The first message of this pattern, in full.
    pub example: String,
    /// Points that failed so.
    pub count: usize,
}

impl Failures {
    /// Counts the failures among evaluation results.
    ///
    /// ```
    /// use neolung::gsa::Failures;
    /// assert_eq!(Failures::count::<()>(&[Ok(())]).points, 0);
    /// ```
    pub fn count<T>(results: &[Result<T, PointFailure>]) -> Failures {
        let mut f = Failures::default();
        for e in results.iter().filter_map(|r| r.as_ref().err()) {
            f.points += 1;
            let pattern = without_numbers(&e.message);
            match f.reasons.iter_mut().find(|r| r.pattern == pattern) {
                Some(r) => r.count += 1,
                None => f.reasons.push(Reason {
                    pattern,
                    example: e.message.clone(),
                    count: 1,
                }),
            }
        }
        f
    }
}

/// `s` with each number (digits, with sign, point and exponent) replaced by `#`.
fn without_numbers(s: &str) -> String {
    let chars: Vec<char> = s.chars().collect();
    let digit_at = |i: usize| chars.get(i).is_some_and(char::is_ascii_digit);
    let mut out = String::with_capacity(s.len());
    let mut i = 0;
    while let Some(&c) = chars.get(i) {
        let after_word = i > 0
            && chars
                .get(i - 1)
                .is_some_and(|p| p.is_alphanumeric() || *p == '_');
        let sign = c == '-' && digit_at(i + 1) && !after_word;
        if (c.is_ascii_digit() && !after_word) || sign {
            i += 1;
            while let Some(&n) = chars.get(i) {
                let exp_sign = (n == '-' || n == '+') && chars.get(i - 1) == Some(&'e');
                if n.is_ascii_digit()
                    || n == '.'
                    || (n == 'e'
                        && (digit_at(i + 1)
                            || chars.get(i + 1).is_some_and(|x| *x == '-' || *x == '+')))
                    || exp_sign
                {
                    i += 1;
                } else {
                    break;
                }
            }
            out.push('#');
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

/// The settings of Sobol' and DGSM: N sample points, bootstrap replicates and the seed.
///
/// ```
/// use neolung::gsa::{Sampling, dgsm, sobol};
/// let o = Sampling::default();
/// assert_eq!((o.samples, o.bootstrap, o.seed), (1024, 1000, 2019));
/// let _: sobol::Options = o.clone();
/// let _: dgsm::Options = o;
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct Sampling {
    /// N: Sobol' rows (a power of two, at least 16; N(d + 2) runs) or DGSM points (N gradient
    /// evaluations).
    pub samples: usize,
    /// Bootstrap replicates for the intervals.
    pub bootstrap: usize,
    /// Seed of the scrambling and the bootstrap.
    pub seed: u64,
}

impl Default for Sampling {
    fn default() -> Self {
        Sampling {
            samples: 1024,
            bootstrap: 1000,
            seed: 2019,
        }
    }
}

/// Which methods to run, with their settings (None: not run).
///
/// ```
/// use neolung::gsa::{Plan, sobol};
/// let mut plan = Plan::default();
/// plan.sobol = Some(sobol::Options::default());
/// assert!(plan.morris.is_none() && plan.runs(20) == 1024 * 22);
/// ```
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct Plan {
    /// Morris elementary effects.
    pub morris: Option<morris::Options>,
    /// Sobol' indices.
    pub sobol: Option<sobol::Options>,
    /// Derivative-based measures.
    pub dgsm: Option<dgsm::Options>,
}

impl Plan {
    /// Model evaluations for `d` inputs (a DGSM point is one gradient evaluation).
    ///
    /// ```
    /// use neolung::gsa::{Plan, morris};
    /// let mut plan = Plan::default();
    /// plan.morris = Some({ let mut o = morris::Options::default(); o.trajectories = 10; o });
    /// assert_eq!(plan.runs(3), 40);
    /// ```
    pub fn runs(&self, d: usize) -> usize {
        self.morris.as_ref().map_or(0, |o| o.trajectories * (d + 1))
            + self.sobol.as_ref().map_or(0, |o| o.samples * (d + 2))
            + self.dgsm.as_ref().map_or(0, |o| o.samples)
    }
}

/// The results of a [`Plan`] on one set of quantities.
///
/// ```
/// use neolung::gsa::{Plan, Space, dgsm, doc::Linear, run};
/// let space = Space::uniform(&["a"], &[0.0], &[1.0]).unwrap();
/// let mut plan = Plan::default();
/// plan.dgsm = Some(dgsm::Options::default());
/// let r = run(&Linear { c: vec![2.0] }, &space, &plan, &|_| {}).unwrap();
/// assert!(r.morris.is_none() && r.dgsm.is_some());
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct Results {
    /// The box.
    pub space: Space,
    /// Morris, if planned.
    pub morris: Option<morris::MorrisResult>,
    /// Sobol', if planned.
    pub sobol: Option<sobol::SobolResult>,
    /// DGSM, if planned.
    pub dgsm: Option<dgsm::DgsmResult>,
}

/// Runs the planned methods' designs together in parallel; `tick` gets the runs done. The same
/// as [`runs::evaluate`] of the whole design followed by [`runs::analyse`].
///
/// ```
/// use neolung::gsa::{Plan, Space, doc::Linear, morris, run};
/// let space = Space::uniform(&["a", "b"], &[0.0; 2], &[1.0; 2]).unwrap();
/// let mut plan = Plan::default();
/// plan.morris = Some(morris::Options::default());
/// let r = run(&Linear { c: vec![1.0, 0.0] }, &space, &plan, &|_| {}).unwrap();
/// assert_eq!(r.morris.unwrap().quantities[0].mu_star[1].estimate, 0.0);
/// ```
pub fn run<Q: Quantities + ?Sized>(
    f: &Q,
    space: &Space,
    plan: &Plan,
    tick: &(dyn Fn(usize) + Sync),
) -> Result<Results, GsaError> {
    run_until(f, space, plan, tick, &AtomicBool::new(false))
}

/// [`run`], stopping with [`GsaError::Stopped`] soon after `stop` is set (from another thread:
/// an interrupt): no run starts after it, those under way end.
///
/// ```
/// use neolung::gsa::{GsaError, Plan, Space, doc::Linear, morris, run_until};
/// use std::sync::atomic::AtomicBool;
/// let space = Space::uniform(&["a"], &[0.0], &[1.0]).unwrap();
/// let mut plan = Plan::default();
/// plan.morris = Some(morris::Options::default());
/// let e = run_until(&Linear { c: vec![1.0] }, &space, &plan, &|_| {}, &AtomicBool::new(true));
/// assert!(matches!(e, Err(GsaError::Stopped { done: 0, .. })));
/// ```
pub fn run_until<Q: Quantities + ?Sized>(
    f: &Q,
    space: &Space,
    plan: &Plan,
    tick: &(dyn Fn(usize) + Sync),
    stop: &AtomicBool,
) -> Result<Results, GsaError> {
    let mut all = runs::Runs::new(space, plan)?;
    runs::evaluate_until(f, &mut all, crate::shard::Shard::WHOLE, &|_| tick(1), stop)?;
    runs::analyse(&f.names(), space, plan, &all)
}
