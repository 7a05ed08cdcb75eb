//! Our stiff integrator, generic over the scalar: the 3-stage Radau IIA method of order 5
//! (Hairer & Wanner's RADAU5 logic) with exact dual-number sensitivities.
//!
//! # Why Radau IIA
//! The model is small (4 states), violently stiff at the start (V_c = 0.1 ml) and is solved at
//! tight tolerances (1e-8 and tighter). Radau IIA is L-stable, stiffly accurate and of order 5,
//! so at these tolerances it takes far fewer steps than BDF (order ≤ 5, and only A(α)-stable from
//! order 3 on) or a 4th-order ESDIRK; its 3N × 3N stage system is only 12 × 12 here, so the cost
//! of one dense LU per step is negligible next to the saved steps. Measured on the six scenarios at
//! rtol = atol = 1e-8 it needs a few hundred steps per 5-breath solve (see docs/performance.md and
//! `neolung simulate --json`).
//!
//! # Sensitivities
//! With a dual-number scalar the real part is solved by the simplified Newton iteration on `f64`,
//! then the stage equations' derivative parts — linear in the sensitivities — are solved in one
//! linear solve with the exact stage Jacobians at the converged point (the *staggered direct*
//! scheme of CVODES): the derivative parts are the exact solution of the discrete sensitivity
//! equations, not an iterate. The error norm includes them by default
//! ([`Options::sens_error_control`]).
//!
//! ```
//! use neolung::ode::{solve, Options, OdeSystem, RhsError, Side, TimeTerms};
//! use neolung::scalar::Scalar;
//! // y' = -50 (y - cos t): stiff, y(0) = 0.
//! struct Stiff;
//! impl OdeSystem<1> for Stiff {
//!     type Scalar = f64;
//!     fn rhs(&self, t: f64, y: &[f64; 1], _: Side) -> Result<[f64; 1], RhsError> {
//!         Ok([-50.0 * (y[0] - t.cos())])
//!     }
//!     fn rhs_re(&self, tt: &TimeTerms, y: &[f64; 1], s: Side) -> Result<[f64; 1], RhsError> {
//!         self.rhs(tt.t(), y, s)
//!     }
//!     fn jacobian(&self, _t: f64, _y: &[f64; 1], _: Side) -> Result<[[f64; 1]; 1], RhsError> {
//!         Ok([[-50.0]])
//!     }
//! }
//! let sol = solve(&Stiff, 0.0, [0.0], &[1.0], &Options::default()).unwrap();
//! // Exact: y = 2500/2501 (cos t + sin t / 50) - 2500/2501 e^{-50 t}.
//! let exact = 2500.0 / 2501.0 * (1f64.cos() + 1f64.sin() / 50.0 - (-50f64).exp());
//! // A global error of a few tolerances after the stiff transient (here about 1e-7).
//! assert!((sol.y[0][0] - exact).abs() < 1e-6);
//! ```

mod lu;
mod radau;

pub(crate) use lu::{SmallLu, StageLu};
pub use radau::{
    replay, replay_segment, replay_segment_to_end, solve, solve_recorded, solve_recorded_stopping,
    solve_stopping,
};

use crate::scalar::{DenseDual, DualStruct, Scalar};
use serde::Serialize;

/// Why a right-hand side could not be evaluated (typically: the state left the model's domain).
///
/// ```
/// use neolung::ode::{OdeSystem, Options, RhsError, Side, TimeTerms, solve};
/// // A system that refuses negative states: the solve stops with the system's message.
/// struct Sqrt;
/// impl OdeSystem<1> for Sqrt {
///     type Scalar = f64;
///     fn rhs(&self, _t: f64, y: &[f64; 1], _: Side) -> Result<[f64; 1], RhsError> {
///         if y[0] < 0.0 { return Err(RhsError(format!("y = {} < 0", y[0]))); }
///         Ok([-y[0].sqrt() - 1.0])
///     }
///     fn rhs_re(&self, tt: &TimeTerms, y: &[f64; 1], s: Side) -> Result<[f64; 1], RhsError> {
///         self.rhs(tt.t(), y, s)
///     }
///     fn jacobian(&self, _t: f64, y: &[f64; 1], _: Side) -> Result<[[f64; 1]; 1], RhsError> {
///         Ok([[-0.5 / y[0].max(1e-12).sqrt()]])
///     }
/// }
/// let e = solve(&Sqrt, 0.0, [1.0], &[5.0], &Options::default()).unwrap_err();
/// assert!(e.t < 5.0);
/// assert!(e.to_string().contains("< 0"));
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct RhsError(pub String);

/// A first-order system `y' = f(t, y)` of dimension `N` over a scalar.
///
/// ```
/// # use neolung::doc_models::Oscillator;
/// # use neolung::ode::{OdeSystem, Side};
/// use neolung::ode::{Options, solve};
/// let sol = solve(&Oscillator, 0.0, [1.0, 0.0], &[2.0, 4.0], &Options::default()).unwrap();
/// assert_eq!(sol.t, vec![2.0, 4.0]);
/// assert!(sol.stats.kink_restarts > 0); // x' turned positive near t = π; a step ended there
/// assert!(sol.y[1][0].abs() < 1.0); // damped
/// ```
pub trait OdeSystem<const N: usize> {
    /// The scalar of the states (f64, or a dual number carrying sensitivities).
    type Scalar: Scalar;
    /// The right-hand side in the full scalar, on `side` of the [`switch`](Self::switch)
    /// ([`Side::Auto`]: the system decides from the state).
    ///
    /// ```
    /// # use neolung::doc_models::Oscillator;
    /// use neolung::ode::{OdeSystem, Side};
    /// assert_eq!(Oscillator.rhs(0.0, &[1.0, 2.0], Side::Auto).unwrap(), [2.0, -1.2]);
    /// // On a given side the branch is fixed, whatever the sign of x'.
    /// assert_eq!(Oscillator.rhs(0.0, &[0.0, 1.0], Side::Negative).unwrap(), [1.0, -0.5]);
    /// ```
    fn rhs(&self, t: f64, y: &[Self::Scalar; N], side: Side)
    -> Result<[Self::Scalar; N], RhsError>;
    /// The right-hand side of the real parts alone (the Newton iteration's), at `terms.t()`
    /// with the time-only terms [`time_terms`](Self::time_terms) computed there: the one real
    /// entry point. It must give the numbers [`rhs`](Self::rhs) gives in `f64`.
    ///
    /// ```
    /// # use neolung::doc_models::Oscillator;
    /// use neolung::ode::{OdeSystem, Side, TimeTerms};
    /// let f = Oscillator.rhs_re(&TimeTerms::new(0.0), &[1.0, -2.0], Side::Auto).unwrap();
    /// assert_eq!(f, [-2.0, 0.0]);
    /// ```
    fn rhs_re(&self, terms: &TimeTerms, y: &[f64; N], side: Side) -> Result<[f64; N], RhsError>;
    /// The real Jacobian ∂f/∂y at real states on `side`, row-major (`J[i][j] = ∂f_i/∂y_j`).
    ///
    /// ```
    /// # use neolung::doc_models::Oscillator;
    /// use neolung::ode::{OdeSystem, Side};
    /// let j = Oscillator.jacobian(0.0, &[1.0, 2.0], Side::Auto).unwrap();
    /// assert_eq!(j, [[0.0, 1.0], [-1.0, -0.1]]);
    /// ```
    fn jacobian(&self, t: f64, y: &[f64; N], side: Side) -> Result<[[f64; N]; N], RhsError>;
    /// A function of the state whose sign changes mark a kink of the right-hand side (f stays
    /// continuous, its derivative jumps). The integrator ends a step on each sign change, so no
    /// step straddles a kink, and evaluates every stage of a step on that step's [`Side`], so
    /// the sensitivity equations see one consistent branch. Default: none.
    ///
    /// ```
    /// # use neolung::doc_models::Oscillator;
    /// use neolung::ode::{OdeSystem, Side};
    /// assert_eq!(Oscillator.switch(0.0, &[1.0, -0.5]), Some(-0.5));
    /// assert_eq!(Side::of(-0.5), Side::Negative);
    /// ```
    fn switch(&self, _t: f64, _y: &[f64; N]) -> Option<f64> {
        None
    }
    /// A switch function for a kink of the derivative parts alone: f is smooth there, but its
    /// derivative with respect to a parameter jumps. With the sensitivity error control on,
    /// the integrator treats it as [`switch`](Self::switch) (a step that straddled it would be
    /// rejected until tiny); with it off, the dual path keeps the real path's steps exactly.
    /// Default: none.
    ///
    /// ```
    /// # use neolung::doc_models::Oscillator;
    /// use neolung::ode::OdeSystem;
    /// assert_eq!(Oscillator.derivative_switch(0.0, &[1.0, -0.5]), None);
    /// ```
    fn derivative_switch(&self, _t: f64, _y: &[f64; N]) -> Option<f64> {
        None
    }
    /// At a stage of a step, what the exact stage-sensitivity solve needs: the real Jacobian at
    /// the real parts of `y`, and f in the full scalar (derivative parts `J ẏ + ∂f/∂μ`). The
    /// default makes the two evaluations; a system can do both in one wider dual evaluation.
    ///
    /// ```
    /// # use neolung::doc_models::Oscillator;
    /// use neolung::ode::{OdeSystem, Side};
    /// let (j, f) = Oscillator.stage_derivatives(0.0, &[1.0, 2.0], Side::Auto).unwrap();
    /// assert_eq!((j, f), (Oscillator.jacobian(0.0, &[1.0, 2.0], Side::Auto).unwrap(), [2.0, -1.2]));
    /// ```
    fn stage_derivatives(
        &self,
        t: f64,
        y: &[Self::Scalar; N],
        side: Side,
    ) -> Result<StageDerivatives<Self::Scalar, N>, RhsError> {
        stage_derivatives_separately(self, t, y, side)
    }
    /// The terms of the real right-hand side that depend on time alone, at `t` (a periodic
    /// forcing, say). Stage times do not change between Newton iterations, so the integrator
    /// computes these once per stage and hands them to [`rhs_re`](Self::rhs_re).
    /// Default: none.
    ///
    /// ```
    /// use neolung::ode::{OdeSystem, RhsError, Side, TimeTerms};
    /// // y' = cos t − y: cos t is the time-only term.
    /// struct Forced;
    /// impl OdeSystem<1> for Forced {
    ///     type Scalar = f64;
    ///     fn rhs(&self, t: f64, y: &[f64; 1], _: Side) -> Result<[f64; 1], RhsError> {
    ///         Ok([t.cos() - y[0]])
    ///     }
    ///     fn rhs_re(&self, tt: &TimeTerms, y: &[f64; 1], _: Side) -> Result<[f64; 1], RhsError> {
    ///         Ok([tt.values()[0] - y[0]])
    ///     }
    ///     fn jacobian(&self, _t: f64, _y: &[f64; 1], _: Side) -> Result<[[f64; 1]; 1], RhsError> {
    ///         Ok([[-1.0]])
    ///     }
    ///     fn time_terms(&self, t: f64) -> TimeTerms { TimeTerms::with(t, [t.cos(), 0.0]) }
    /// }
    /// let tt = Forced.time_terms(0.5);
    /// assert_eq!(Forced.rhs_re(&tt, &[0.25], Side::Auto)?, Forced.rhs(0.5, &[0.25], Side::Auto)?);
    /// # Ok::<(), RhsError>(())
    /// ```
    fn time_terms(&self, t: f64) -> TimeTerms {
        TimeTerms::new(t)
    }
}

/// Time-only terms of a right-hand side at one time ([`OdeSystem::time_terms`]): the time and up
/// to two values the system chose to precompute there.
///
/// ```
/// use neolung::ode::TimeTerms;
/// let tt = TimeTerms::with(0.25, [1.0, 2.0]);
/// assert_eq!((tt.t(), tt.values()), (0.25, [1.0, 2.0]));
/// assert_eq!(TimeTerms::new(3.0).values(), [0.0, 0.0]);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeTerms {
    t: f64,
    values: [f64; 2],
}

impl TimeTerms {
    /// No precomputed terms at `t`.
    ///
    /// ```
    /// use neolung::ode::TimeTerms;
    /// assert_eq!(TimeTerms::new(1.5).t(), 1.5);
    /// ```
    pub fn new(t: f64) -> Self {
        TimeTerms {
            t,
            values: [0.0; 2],
        }
    }
    /// The terms `values` at `t`.
    ///
    /// ```
    /// use neolung::ode::TimeTerms;
    /// assert_eq!(TimeTerms::with(1.0, [0.5, 0.0]).values()[0], 0.5);
    /// ```
    pub fn with(t: f64, values: [f64; 2]) -> Self {
        TimeTerms { t, values }
    }
    /// The time they belong to.
    ///
    /// ```
    /// use neolung::ode::TimeTerms;
    /// assert_eq!(TimeTerms::with(2.0, [1.0, 1.0]).t(), 2.0);
    /// ```
    pub fn t(&self) -> f64 {
        self.t
    }
    /// The precomputed values.
    ///
    /// ```
    /// use neolung::ode::TimeTerms;
    /// assert_eq!(TimeTerms::with(2.0, [1.0, 3.0]).values(), [1.0, 3.0]);
    /// ```
    pub fn values(&self) -> [f64; 2] {
        self.values
    }
}

/// [`OdeSystem::stage_derivatives`] from its two separate evaluations: the Jacobian at the real
/// parts and the right-hand side in the full scalar (the default, and a system's fallback).
///
/// ```
/// # use neolung::doc_models::Oscillator;
/// # use neolung::ode::{OdeSystem, Side};
/// use neolung::ode::stage_derivatives_separately;
/// let (j, f) = stage_derivatives_separately(&Oscillator, 0.0, &[1.0, -2.0], Side::Negative).unwrap();
/// assert_eq!(j[1], [-1.0, -0.5]);
/// assert_eq!(f, [-2.0, 0.0]);
/// ```
pub fn stage_derivatives_separately<S: OdeSystem<N> + ?Sized, const N: usize>(
    sys: &S,
    t: f64,
    y: &[S::Scalar; N],
    side: Side,
) -> Result<StageDerivatives<S::Scalar, N>, RhsError> {
    let re: [f64; N] = y.map(|v| v.re());
    Ok((sys.jacobian(t, &re, side)?, sys.rhs(t, y, side)?))
}

/// What [`OdeSystem::stage_derivatives`] returns: the real Jacobian and f with derivative parts.
pub type StageDerivatives<D, const N: usize> = ([[f64; N]; N], [D; N]);

/// The branch of a switched right-hand side that a step uses ([`OdeSystem::switch`]).
///
/// ```
/// # use neolung::doc_models::Oscillator;
/// # use neolung::ode::{OdeSystem, Side};
/// use neolung::ode::{Options, solve};
/// // The step that starts with x' < 0 is integrated on the negative side throughout.
/// assert_eq!(Side::of(Oscillator.switch(0.0, &[0.0, -1.0]).unwrap()), Side::Negative);
/// assert!(solve(&Oscillator, 0.0, [0.0, -1.0], &[3.0], &Options::default()).is_ok());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// No switch, or let the system decide from the state.
    Auto,
    /// The switch function is positive on this step.
    Positive,
    /// The switch function is negative on this step.
    Negative,
}

impl Side {
    /// The other side (Auto stays Auto).
    ///
    /// ```
    /// use neolung::ode::Side;
    /// assert_eq!(Side::Positive.flipped(), Side::Negative);
    /// assert_eq!(Side::Auto.flipped(), Side::Auto);
    /// ```
    pub fn flipped(self) -> Side {
        match self {
            Side::Auto => Side::Auto,
            Side::Positive => Side::Negative,
            Side::Negative => Side::Positive,
        }
    }

    /// The side of a switch value (Auto for zero).
    ///
    /// ```
    /// use neolung::ode::Side;
    /// assert_eq!(Side::of(2.0), Side::Positive);
    /// assert_eq!(Side::of(-1e-300), Side::Negative);
    /// assert_eq!(Side::of(0.0), Side::Auto);
    /// ```
    pub fn of(g: f64) -> Side {
        if g > 0.0 {
            Side::Positive
        } else if g < 0.0 {
            Side::Negative
        } else {
            Side::Auto
        }
    }
}

/// The Jacobian of `f` at `y` from one evaluation in `N`-direction dual numbers (no differencing;
/// [`DenseDual`], as every value carries all `N` directions).
///
/// ```
/// let j = neolung::ode::jacobian_from_duals(&[2.0, 3.0], |y| Ok([y[0] * y[1], y[0]])).unwrap();
/// assert_eq!(j, [[3.0, 2.0], [1.0, 0.0]]);
/// ```
// `from_fn` indices run below the array length N.
#[allow(clippy::indexing_slicing)]
pub fn jacobian_from_duals<const N: usize>(
    y: &[f64; N],
    f: impl FnOnce(&[DenseDual<N>; N]) -> Result<[DenseDual<N>; N], RhsError>,
) -> Result<[[f64; N]; N], RhsError> {
    let yd: [DenseDual<N>; N] = std::array::from_fn(|i| DenseDual::variable(y[i], i));
    let fd = f(&yd)?;
    Ok(std::array::from_fn(|i| fd[i].eps))
}

/// Integrator settings.
///
/// ```
/// use neolung::ode::Options;
/// let o = Options::default();
/// assert_eq!((o.rtol, o.atol, o.sens_error_control), (1e-8, 1e-8, true));
/// let mut fixed = o;
/// fixed.fixed_step = Some(0.01);
/// assert!(fixed.validate().is_ok());
/// ```
#[derive(Debug, Clone, Serialize)]
#[non_exhaustive]
pub struct Options {
    /// Relative tolerance (as given by the user; Radau's embedded estimate is of lower order,
    /// so internally it is mapped to `0.1·rtol^(2/3)` as in RADAU5).
    pub rtol: f64,
    /// Absolute tolerance (scaled with `rtol` in the same way).
    pub atol: f64,
    /// Absolute tolerances per state component instead of `atol` (one per state; the
    /// sensitivities of a component use its tolerance too).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub atol_components: Option<Vec<f64>>,
    /// First step size (default 1e-6, RADAU5's).
    pub h0: Option<f64>,
    /// Largest step size.
    pub h_max: f64,
    /// Maximum number of step attempts (accepted, rejected, and redone to end on a kink) before
    /// giving up, beyond one for each output time and stop (each ends a step: a 30-minute
    /// recording at 200 Hz has 360,000).
    pub max_steps: usize,
    /// Include the derivative parts of dual-number states in the error norm.
    pub sens_error_control: bool,
    /// Maximum Newton iterations per step.
    pub newton_max_iter: usize,
    /// Take fixed steps of this size instead of adapting (for convergence-order studies; the
    /// output grid is still hit exactly).
    pub fixed_step: Option<f64>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            rtol: 1e-8,
            atol: 1e-8,
            atol_components: None,
            h0: None,
            h_max: f64::INFINITY,
            max_steps: 200_000,
            sens_error_control: true,
            newton_max_iter: 7,
            fixed_step: None,
        }
    }
}

/// An invalid integrator setting.
///
/// ```
/// use neolung::ode::{Options, OptionsError};
/// let e: OptionsError = { let mut o = Options::default(); o.h_max = 0.0; o }.validate().unwrap_err();
/// assert_eq!(e.0, "h_max = 0 must be > 0");
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid solver option: {0}")]
pub struct OptionsError(pub String);

impl Options {
    /// Options with the given tolerances.
    ///
    /// ```
    /// let o = neolung::ode::Options::with_tolerances(1e-10, 1e-12);
    /// assert_eq!((o.rtol, o.atol, o.sens_error_control), (1e-10, 1e-12, true));
    /// ```
    pub fn with_tolerances(rtol: f64, atol: f64) -> Self {
        Options {
            rtol,
            atol,
            ..Options::default()
        }
    }

    /// Checks that the tolerances and limits can be met in double precision.
    ///
    /// ```
    /// use neolung::ode::Options;
    /// assert!(Options::with_tolerances(1e-8, 1e-8).validate().is_ok());
    /// assert!(Options::with_tolerances(1e-17, 1e-8).validate().is_err()); // below double precision
    /// ```
    pub fn validate(&self) -> Result<(), OptionsError> {
        let eps = f64::EPSILON;
        if !(self.rtol.is_finite() && self.rtol > 10.0 * eps && self.rtol < 1.0) {
            return Err(OptionsError(format!(
                "rtol = {} cannot be met: it must lie in ({:e}, 1)",
                self.rtol,
                10.0 * eps
            )));
        }
        if !(self.atol.is_finite() && self.atol > 0.0 && self.atol < 1.0) {
            return Err(OptionsError(format!(
                "atol = {} must lie in (0, 1)",
                self.atol
            )));
        }
        if let Some(a) = self
            .atol_components
            .iter()
            .flatten()
            .find(|a| !(a.is_finite() && **a > 0.0 && **a < 1.0))
        {
            return Err(OptionsError(format!(
                "a component's atol = {a} must lie in (0, 1)"
            )));
        }
        if let Some(h) = self.h0
            && !(h.is_finite() && h > 0.0)
        {
            return Err(OptionsError(format!("h0 = {h} must be > 0")));
        }
        if let Some(h) = self.fixed_step
            && !(h.is_finite() && h > 0.0)
        {
            return Err(OptionsError(format!("fixed step = {h} must be > 0")));
        }
        if self.h_max.is_nan() || self.h_max <= 0.0 {
            return Err(OptionsError(format!("h_max = {} must be > 0", self.h_max)));
        }
        if self.max_steps == 0 || self.newton_max_iter == 0 {
            return Err(OptionsError(
                "max_steps and newton_max_iter must be at least 1".into(),
            ));
        }
        Ok(())
    }
}

/// Work done by one solve.
///
/// ```
/// # use neolung::doc_models::Oscillator;
/// # use neolung::ode::{OdeSystem, Side};
/// use neolung::ode::{Options, solve};
/// let s = solve(&Oscillator, 0.0, [1.0, 0.0], &[2.0], &Options::default()).unwrap().stats;
/// assert!(s.steps > 0 && s.factorizations >= 1 && s.jacobian_evals >= 1);
/// assert!(s.rhs_evals >= s.newton_iterations); // one evaluation per stage per Newton iteration
/// let mut total = s;
/// total += s;
/// assert_eq!(total.steps, 2 * s.steps);
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Stats {
    /// Accepted steps.
    pub steps: usize,
    /// Rejected steps (error test failures and Newton failures).
    pub rejected_steps: usize,
    /// Of the rejected steps, those whose Newton iteration failed.
    pub newton_failures: usize,
    /// Real right-hand-side evaluations.
    pub rhs_evals: usize,
    /// Right-hand-side evaluations in the dual scalar (sensitivity solves and error estimates).
    pub rhs_evals_dual: usize,
    /// Jacobian evaluations (each one dual-number evaluation of the right-hand side).
    pub jacobian_evals: usize,
    /// LU factorizations.
    pub factorizations: usize,
    /// Newton iterations.
    pub newton_iterations: usize,
    /// Steps redone to end on a kink of the right-hand side ([`OdeSystem::switch`]).
    pub kink_restarts: usize,
}

impl std::ops::AddAssign for Stats {
    fn add_assign(&mut self, o: Stats) {
        self.steps += o.steps;
        self.rejected_steps += o.rejected_steps;
        self.newton_failures += o.newton_failures;
        self.rhs_evals += o.rhs_evals;
        self.rhs_evals_dual += o.rhs_evals_dual;
        self.jacobian_evals += o.jacobian_evals;
        self.factorizations += o.factorizations;
        self.newton_iterations += o.newton_iterations;
        self.kink_restarts += o.kink_restarts;
    }
}

/// What went wrong in a solve.
///
/// ```
/// # use neolung::doc_models::Oscillator;
/// use neolung::ode::{FailureKind, Options, solve};
/// let mut opts = Options::default();
/// opts.max_steps = 10;
/// let e = solve(&Oscillator, 0.0, [1.0, 0.0], &[20.0], &opts).unwrap_err();
/// assert_eq!(e.kind, FailureKind::TooManySteps(10));
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FailureKind {
    /// The options cannot be used.
    #[error(transparent)]
    Options(#[from] OptionsError),
    /// The initial state is outside the right-hand side's domain.
    #[error("the initial state is invalid: {0}")]
    InitialState(RhsError),
    /// The Jacobian cannot be evaluated at an accepted state after the start.
    #[error("the Jacobian cannot be evaluated at an accepted state: {0}")]
    Jacobian(RhsError),
    /// The step size fell below what double precision resolves; `reason` is the last failure.
    #[error("step size underflow (the tolerance cannot be met); last failure: {reason}")]
    StepSizeUnderflow {
        /// The failure that forced the last reduction.
        reason: StepFailure,
    },
    /// A fixed-step solve's Newton iteration did not converge.
    #[error("Newton iteration failed at a fixed step: {reason}")]
    FixedStepFailed {
        /// Why.
        reason: StepFailure,
    },
    /// The step limit was reached.
    #[error("more than {0} steps needed (beyond one per output time)")]
    TooManySteps(usize),
    /// A replayed trajectory does not start where the replay does, or a step of it cannot be
    /// differentiated.
    #[error("cannot replay the trajectory: {0}")]
    Replay(ReplayFailure),
    /// The output times are not increasing from the start time.
    #[error("output times must be finite, non-decreasing and not before t0: {0}")]
    BadOutputTimes(String),
}

/// Why one step attempt failed (and the step was retried smaller).
///
/// ```
/// use neolung::ode::StepFailure;
/// assert_eq!(StepFailure::NewtonDiverging(1.5).to_string(), "Newton iteration diverging (rate 1.50)");
/// assert_eq!(StepFailure::None.to_string(), "none");
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepFailure {
    /// No step has failed yet.
    #[error("none")]
    None,
    /// The Newton matrix is singular.
    #[error("singular Newton matrix")]
    SingularNewtonMatrix,
    /// The Newton iteration used its iterations without converging.
    #[error("Newton iteration did not converge in {0} iterations")]
    NewtonNotConverged(usize),
    /// A Newton increment is not finite.
    #[error("non-finite Newton increment")]
    NonFiniteIncrement,
    /// The Newton iteration converges too slowly to finish within its iterations.
    #[error("Newton iteration converging too slowly")]
    NewtonTooSlow,
    /// The Newton iteration diverges (contraction rate ≥ 1).
    #[error("Newton iteration diverging (rate {0:.2})")]
    NewtonDiverging(f64),
    /// A stage or end point left the right-hand side's domain.
    #[error("{0}")]
    Rhs(RhsError),
    /// The exact stage-sensitivity system is singular.
    #[error("singular stage-sensitivity matrix")]
    SingularSensitivityMatrix,
    /// The error test failed.
    #[error("error test failed (scaled error {0:.3e})")]
    ErrorTest(f64),
}

/// Why a recorded trajectory cannot be replayed.
///
/// ```
/// use neolung::ode::{ReplayFailure, StepFailure};
/// let e = ReplayFailure::Step(StepFailure::SingularSensitivityMatrix);
/// assert_eq!(e.to_string(), "singular stage-sensitivity matrix");
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReplayFailure {
    /// The replay starts from another state than the recording.
    #[error("the initial state {given:?} is not the recorded {recorded:?}")]
    StartsElsewhere {
        /// The replay's initial state (real parts).
        given: Vec<f64>,
        /// The recording's.
        recorded: Vec<f64>,
    },
    /// A recorded step cannot be differentiated.
    #[error(transparent)]
    Step(StepFailure),
}

/// A failed solve, with where it failed.
///
/// ```
/// # use neolung::doc_models::Oscillator;
/// use neolung::ode::{Options, solve};
/// let mut opts = Options::default();
/// opts.max_steps = 10;
/// let e = solve(&Oscillator, 0.0, [1.0, 0.0], &[20.0], &opts).unwrap_err();
/// // Where it stopped: the time, the last step size tried and the two states there.
/// assert!(e.t > 0.0 && e.t < 20.0 && e.h > 0.0);
/// assert_eq!(e.state.len(), 2);
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("integration failed at t = {t}, h = {h:e}: {kind}; state = {state:?}")]
pub struct IntegrationError {
    /// What failed.
    pub kind: FailureKind,
    /// Time reached.
    pub t: f64,
    /// Step size last tried.
    pub h: f64,
    /// Real parts of the state at `t`.
    pub state: Vec<f64>,
}

/// The accepted steps of a real solve, in order, with its output times between them: all that is
/// needed to compute the derivative parts of the same solve afterwards ([`replay`]) without
/// repeating its Newton iterations or error tests. Recorded by [`solve_recorded`].
///
/// With [`Options::sens_error_control`] off, a dual solve takes exactly the steps of the real
/// solve, so replaying them gives the same numbers as [`solve`] in the dual scalar, bit for bit.
///
/// ```
/// # use neolung::doc_models::Oscillator;
/// # use neolung::ode::{OdeSystem, Side};
/// use neolung::ode::{Options, replay, solve, solve_recorded};
/// let mut opts = Options::default();
/// opts.sens_error_control = false;
/// let (real, traj) = solve_recorded(&Oscillator, 0.0, [1.0, 0.0], &[2.0], &opts).unwrap();
/// assert_eq!(traj.steps(), real.stats.steps);
/// // Replaying in f64 reproduces the real solve exactly.
/// let again = replay(&Oscillator, [1.0, 0.0], &traj, &opts).unwrap();
/// assert_eq!(again.y, real.y);
/// ```
#[derive(Debug, Clone)]
pub struct Trajectory<const N: usize> {
    t0: f64,
    y0: [f64; N],
    events: Vec<Event<N>>,
}

impl<const N: usize> Trajectory<N> {
    /// Accepted steps.
    ///
    /// ```
    /// # use neolung::doc_models::Oscillator;
    /// # use neolung::ode::{OdeSystem, Side};
    /// use neolung::ode::{Options, solve_recorded};
    /// let (sol, traj) = solve_recorded(&Oscillator, 0.0, [1.0, 0.0], &[1.0], &Options::default()).unwrap();
    /// assert_eq!(traj.steps(), sol.stats.steps);
    /// ```
    pub fn steps(&self) -> usize {
        self.events
            .iter()
            .filter(|e| matches!(e, Event::Step { .. }))
            .count()
    }

    /// The whole trajectory as a [`Segment`].
    ///
    /// ```
    /// # use neolung::doc_models::Oscillator;
    /// use neolung::ode::{Options, solve_recorded};
    /// let (_, traj) = solve_recorded(&Oscillator, 0.0, [1.0, 0.0], &[1.0, 2.0], &Options::default()).unwrap();
    /// assert_eq!((traj.whole().outputs(), traj.whole().first_output()), (2, 0));
    /// ```
    pub fn whole(&self) -> Segment<'_, N> {
        Segment {
            t0: self.t0,
            y0: self.y0,
            events: &self.events,
            first_output: 0,
        }
    }

    /// The accepted steps that cover `[from, to]`: from the start of the step holding `from`
    /// (or the trajectory's start) to the end of the step holding `to`, with the outputs in
    /// between; its start state is the recorded real state there, bit for bit.
    ///
    /// ```
    /// # use neolung::doc_models::Oscillator;
    /// use neolung::ode::{Options, solve_recorded};
    /// let times: Vec<f64> = (1..=40).map(|i| 0.1 * i as f64).collect();
    /// let (sol, traj) = solve_recorded(&Oscillator, 0.0, [1.0, 0.0], &times, &Options::default()).unwrap();
    /// let seg = traj.segment(1.05, 2.0);
    /// assert!(seg.t0() <= 1.05 && seg.first_output() == 10); // t = 1.1 is output 10
    /// assert_eq!(seg.y0(), sol.y[9]); // the state at t = 1.0, where a step ended
    /// ```
    pub fn segment(&self, from: f64, to: f64) -> Segment<'_, N> {
        let (mut y, mut t0, mut y0) = (self.y0, self.t0, self.y0);
        let (mut begin, mut end, mut outputs_before) = (0, self.events.len(), 0);
        let mut started = false;
        for (k, event) in self.events.iter().enumerate() {
            match *event {
                Event::Output(_) if !started => outputs_before += 1,
                Event::Output(_) => {}
                Event::Step { t, h, ref z, .. } => {
                    if !started && t + h > from {
                        (started, begin, t0, y0) = (true, k, t, y);
                    }
                    if started && t >= to {
                        end = k;
                        break;
                    }
                    for (yi, zi) in y.iter_mut().zip(&z[2]) {
                        *yi += zi;
                    }
                }
            }
        }
        if !started {
            // Every step ends before `from`: an empty stretch at the end.
            (begin, t0, y0) = (self.events.len(), self.events_end(), y);
        }
        Segment {
            t0,
            y0,
            events: self.events.get(begin..end).unwrap_or(&[]),
            first_output: outputs_before,
        }
    }

    /// The time of the last step's end.
    fn events_end(&self) -> f64 {
        self.whole().end()
    }
}

/// A stretch of a [`Trajectory`] ([`Trajectory::segment`]), replayed by [`replay_segment`]:
/// what a derivative direction that acts only for a while needs, instead of the whole solve.
///
/// ```
/// # use neolung::doc_models::Oscillator;
/// use neolung::ode::{Options, solve_recorded};
/// let (_, traj) = solve_recorded(&Oscillator, 0.0, [1.0, 0.0], &[1.0, 2.0], &Options::default()).unwrap();
/// assert_eq!(traj.segment(0.0, 10.0).outputs(), 2);
/// ```
#[derive(Debug, Clone, Copy)]
pub struct Segment<'a, const N: usize> {
    t0: f64,
    y0: [f64; N],
    events: &'a [Event<N>],
    first_output: usize,
}

impl<const N: usize> Segment<'_, N> {
    /// The start time.
    ///
    /// ```
    /// # use neolung::doc_models::Oscillator;
    /// use neolung::ode::{Options, solve_recorded};
    /// let (_, traj) = solve_recorded(&Oscillator, 0.0, [1.0, 0.0], &[1.0], &Options::default()).unwrap();
    /// assert_eq!(traj.whole().t0(), 0.0);
    /// ```
    pub fn t0(&self) -> f64 {
        self.t0
    }

    /// The real state at the start.
    ///
    /// ```
    /// # use neolung::doc_models::Oscillator;
    /// use neolung::ode::{Options, solve_recorded};
    /// let (_, traj) = solve_recorded(&Oscillator, 0.0, [1.0, 0.0], &[1.0], &Options::default()).unwrap();
    /// assert_eq!(traj.whole().y0(), [1.0, 0.0]);
    /// ```
    pub fn y0(&self) -> [f64; N] {
        self.y0
    }

    /// The index, among the trajectory's outputs, of the segment's first output.
    ///
    /// ```
    /// # use neolung::doc_models::Oscillator;
    /// use neolung::ode::{Options, solve_recorded};
    /// let (_, traj) = solve_recorded(&Oscillator, 0.0, [1.0, 0.0], &[1.0, 3.0], &Options::default()).unwrap();
    /// assert_eq!(traj.segment(2.0, 3.0).first_output(), 1);
    /// ```
    pub fn first_output(&self) -> usize {
        self.first_output
    }

    /// The number of outputs in the segment.
    ///
    /// ```
    /// # use neolung::doc_models::Oscillator;
    /// use neolung::ode::{Options, solve_recorded};
    /// let (_, traj) = solve_recorded(&Oscillator, 0.0, [1.0, 0.0], &[1.0, 3.0], &Options::default()).unwrap();
    /// assert_eq!(traj.segment(2.0, 3.0).outputs(), 1);
    /// ```
    pub fn outputs(&self) -> usize {
        (self.events.iter())
            .filter(|e| matches!(e, Event::Output(_)))
            .count()
    }

    /// The time of the segment's end (its last step's end; its start if it has none).
    ///
    /// ```
    /// # use neolung::doc_models::Oscillator;
    /// use neolung::ode::{Options, solve_recorded};
    /// let (_, traj) = solve_recorded(&Oscillator, 0.0, [1.0, 0.0], &[1.0, 3.0], &Options::default()).unwrap();
    /// assert_eq!(traj.whole().end(), 3.0);
    /// ```
    pub fn end(&self) -> f64 {
        (self.events.iter().rev())
            .find_map(|e| match *e {
                Event::Step { t, h, .. } => Some(t + h),
                Event::Output(_) => None,
            })
            .unwrap_or(self.t0)
    }
}

/// One entry of a [`Trajectory`].
#[derive(Debug, Clone, Copy)]
enum Event<const N: usize> {
    /// An accepted step from `t` of size `h` with converged real stage increments `z`.
    Step {
        t: f64,
        h: f64,
        z: [[f64; N]; 3],
        side: Side,
    },
    /// The state after the previous step is the output at this time.
    Output(f64),
}

/// The solution at the requested output times.
///
/// ```
/// # use neolung::doc_models::Oscillator;
/// # use neolung::ode::{OdeSystem, Side};
/// use neolung::ode::{Options, solve};
/// let out = [0.5, 1.0, 1.5];
/// let sol = solve(&Oscillator, 0.0, [1.0, 0.0], &out, &Options::default()).unwrap();
/// assert_eq!(sol.t, out); // the grid is hit exactly
/// assert_eq!(sol.y.len(), 3);
/// ```
#[derive(Debug, Clone)]
pub struct Solution<D, const N: usize> {
    /// Output times (as requested).
    pub t: Vec<f64>,
    /// States at the output times.
    pub y: Vec<[D; N]>,
    /// Work done.
    pub stats: Stats,
}
