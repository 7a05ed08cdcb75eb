//! The one interface a model implements to get everything the engine offers: exact forward
//! sensitivities ([`sens::ad`](crate::sens::ad)), the paper's finite differences
//! ([`sens::fd`](crate::sens::fd)), identifiability ([`ident`](crate::ident)) and bounded
//! least-squares fits ([`fit`](crate::fit)).
//!
//! A [`ParametricModel`] names its parameters and observables, builds its constants from a
//! parameter vector in any [`Scalar`] (so that dual numbers carry ∂/∂μ through them), and gives
//! the initial state, the right-hand side (with an optional kink switch) and the observables in
//! that scalar. [`System`] turns a model and a parameter vector into the integrator's
//! [`OdeSystem`](crate::ode::OdeSystem); [`solve`] runs it to output times.
//!
//! ```
//! use neolung::model::{ModelError, ParametricModel, solve};
//! use neolung::ode::{Options, RhsError, Side};
//! use neolung::scalar::Scalar;
//! /// y' = −k y, y(0) = y0; observed: y.
//! struct Decay;
//! impl ParametricModel<1> for Decay {
//!     type Constants<D: Scalar> = [D; 2];
//!     fn parameter_names(&self) -> Vec<String> { vec!["k".into(), "y0".into()] }
//!     fn parameter_values(&self) -> Vec<f64> { vec![2.0, 1.0] }
//!     fn constants<D: Scalar>(&self, p: &[D]) -> Result<[D; 2], ModelError> {
//!         neolung::model::fixed_length(p)
//!     }
//!     fn map_constants<D: Scalar, E: Scalar>(c: &[D; 2], f: impl Fn(D) -> E) -> [E; 2] {
//!         c.map(f)
//!     }
//!     fn initial_state<D: Scalar>(&self, c: &[D; 2]) -> [D; 1] { [c[1]] }
//!     fn rhs<D: Scalar>(&self, c: &[D; 2], _t: f64, y: &[D; 1], _: Side) -> Result<[D; 1], RhsError> {
//!         Ok([-c[0] * y[0]])
//!     }
//!     fn observable_names(&self) -> Vec<String> { vec!["y".into()] }
//!     fn observables<D: Scalar>(&self, _c: &[D; 2], _t: f64, y: &[D; 1]) -> Result<Vec<D>, ModelError> {
//!         Ok(vec![y[0]])
//!     }
//! }
//! let sol = solve(&Decay, &Decay.parameter_values(), &[0.5], &Options::default()).unwrap();
//! assert!((sol.observables[0][0] - (-1.0f64).exp()).abs() < 1e-7);
//! ```
// Indices run over const-size arrays: N states, M and K derivative directions.
#![allow(clippy::indexing_slicing)]

mod dispatch;
mod either;
mod observing;
mod system;

pub use dispatch::{DirectionVisitor, Dispatch, MAX_DIRECTIONS, StateCount, Widths};
pub use either::{Either, EitherConstants};
pub use observing::Observing;
pub use system::{System, seeded};

use crate::ode::{self, IntegrationError, Options, RhsError, Side, Stats, TimeTerms, Trajectory};
use crate::scalar::Scalar;

/// A model of `N` states with named parameters and observables, generic over the scalar.
///
/// Implement the required methods once; [`switch`](Self::switch),
/// [`time_terms`](Self::time_terms) and [`rhs_at`](Self::rhs_at) are optional refinements for
/// a right-hand side with a kink, and for time-only terms worth computing once per stage.
/// Models of 1 to 16 states are supported (see [`Widths`]).
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::model::ParametricModel;
/// assert_eq!(Decay.parameter_names(), ["k", "y0"]);
/// assert_eq!(Decay.observable_names(), ["y"]);
/// ```
pub trait ParametricModel<const N: usize>: Sync + Widths<N> {
    /// The model's constants in scalar `D`: the parameters and whatever is derived from them
    /// once rather than at every evaluation.
    type Constants<D: Scalar>: Send + Sync;

    /// The parameter names, in the order of the parameter vector.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::model::ParametricModel;
    /// assert_eq!(Decay.parameter_names().len(), Decay.parameter_values().len());
    /// ```
    fn parameter_names(&self) -> Vec<String>;

    /// The parameter vector of this model instance (its nominal values).
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::model::ParametricModel;
    /// assert_eq!(Decay.parameter_values(), [2.0, 1.0]);
    /// ```
    fn parameter_values(&self) -> Vec<f64>;

    /// The constants of parameter vector `p` (any values, not only this instance's), checked
    /// against the model's domain: a value outside it is an error naming the parameter.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::model::ParametricModel;
    /// assert_eq!(Decay.constants(&[3.0, 1.0]).unwrap(), [3.0, 1.0]);
    /// assert!(Decay.constants(&[3.0]).is_err()); // one value for two parameters
    /// ```
    fn constants<D: Scalar>(&self, p: &[D]) -> Result<Self::Constants<D>, ModelError>;

    /// The same constants in another scalar, every value mapped by `f` (used to take real parts
    /// and to lift real constants into the Jacobian's dual numbers).
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::model::ParametricModel;
    /// let c = Decay::map_constants(&[2.0, 1.0], |v: f64| 10.0 * v);
    /// assert_eq!(c, [20.0, 10.0]);
    /// ```
    fn map_constants<D: Scalar, E: Scalar>(
        c: &Self::Constants<D>,
        f: impl Fn(D) -> E,
    ) -> Self::Constants<E>;

    /// The initial state, a function of the constants (so of the parameters).
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::model::ParametricModel;
    /// assert_eq!(Decay.initial_state(&[2.0, 0.5]), [0.5]);
    /// ```
    fn initial_state<D: Scalar>(&self, c: &Self::Constants<D>) -> [D; N];

    /// The right-hand side y' = f(t, y) on `side` of the [`switch`](Self::switch)
    /// ([`Side::Auto`]: decide from the state). An `Err` says the state left the domain.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::model::ParametricModel;
    /// use neolung::ode::Side;
    /// assert_eq!(Decay.rhs(&[2.0, 1.0], 0.0, &[3.0], Side::Auto).unwrap(), [-6.0]);
    /// ```
    fn rhs<D: Scalar>(
        &self,
        c: &Self::Constants<D>,
        t: f64,
        y: &[D; N],
        side: Side,
    ) -> Result<[D; N], RhsError>;

    /// A function of the state whose sign changes mark a kink of the right-hand side
    /// ([`OdeSystem::switch`](crate::ode::OdeSystem::switch)). Default: none.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::model::ParametricModel;
    /// assert_eq!(Decay.switch(&[2.0, 1.0], 0.0, &[1.0]), None);
    /// ```
    fn switch(&self, _c: &Self::Constants<f64>, _t: f64, _y: &[f64; N]) -> Option<f64> {
        None
    }

    /// A kink of the derivative parts alone
    /// ([`OdeSystem::derivative_switch`](crate::ode::OdeSystem::derivative_switch)), from the
    /// real parts of constants that remember which derivatives they carry. Default: none.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::model::ParametricModel;
    /// assert_eq!(Decay.derivative_switch(&[2.0, 1.0], 0.0, &[1.0]), None);
    /// ```
    fn derivative_switch(&self, _c: &Self::Constants<f64>, _t: f64, _y: &[f64; N]) -> Option<f64> {
        None
    }

    /// The terms of the real right-hand side that depend on time alone
    /// ([`OdeSystem::time_terms`](crate::ode::OdeSystem::time_terms)). Default: none.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::model::ParametricModel;
    /// assert_eq!(Decay.time_terms(&[2.0, 1.0], 0.5).t(), 0.5);
    /// ```
    fn time_terms(&self, _c: &Self::Constants<f64>, t: f64) -> TimeTerms {
        TimeTerms::new(t)
    }

    /// The real right-hand side at `terms.t()` given the [`time_terms`](Self::time_terms) there;
    /// it must equal [`rhs`](Self::rhs). Default: [`rhs`](Self::rhs).
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::model::ParametricModel;
    /// use neolung::ode::{Side, TimeTerms};
    /// let c = [2.0, 1.0];
    /// let at = Decay.rhs_at(&c, &TimeTerms::new(0.0), &[3.0], Side::Auto).unwrap();
    /// assert_eq!(at, Decay.rhs(&c, 0.0, &[3.0], Side::Auto).unwrap());
    /// ```
    fn rhs_at(
        &self,
        c: &Self::Constants<f64>,
        terms: &TimeTerms,
        y: &[f64; N],
        side: Side,
    ) -> Result<[f64; N], RhsError> {
        self.rhs(c, terms.t(), y, side)
    }

    /// The time the model starts from (its [`initial_state`](Self::initial_state) holds
    /// there). Default: 0.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::model::ParametricModel;
    /// assert_eq!(Decay.start_time(), 0.0);
    /// ```
    fn start_time(&self) -> f64 {
        0.0
    }

    /// Known times in `(from, to]` where the right-hand side changes formula in time (a
    /// piecewise forcing): every solve ends a step on each, so no step straddles one. Increasing.
    /// Default: none.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::model::ParametricModel;
    /// assert!(Decay.stops(&[2.0, 1.0], 0.0, 5.0).is_empty());
    /// ```
    fn stops(&self, _c: &Self::Constants<f64>, _from: f64, _to: f64) -> Vec<f64> {
        Vec::new()
    }

    /// The time interval `[a, b)` outside of which parameter `index` does not enter the
    /// right-hand side (and not the initial state unless `a` is the start): before `a` the
    /// sensitivities with respect to it are exactly zero, after `b` they only decay. Exact
    /// sensitivities of many such parameters are then propagated only while they matter
    /// ([`sens::ad::sensitivities_along`](crate::sens::ad::sensitivities_along)). Default:
    /// `None`, the parameter acts throughout.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::model::ParametricModel;
    /// assert_eq!(Decay.support(&[2.0, 1.0], 0), None);
    /// ```
    fn support(&self, _c: &Self::Constants<f64>, _index: usize) -> Option<(f64, f64)> {
        None
    }

    /// The observable names, in the order of [`observables`](Self::observables).
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::model::ParametricModel;
    /// assert_eq!(Decay.observable_names(), ["y"]);
    /// ```
    fn observable_names(&self) -> Vec<String>;

    /// The observables at a state.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::model::ParametricModel;
    /// assert_eq!(Decay.observables(&[2.0, 1.0], 0.0, &[0.25]).unwrap(), [0.25]);
    /// ```
    fn observables<D: Scalar>(
        &self,
        c: &Self::Constants<D>,
        t: f64,
        y: &[D; N],
    ) -> Result<Vec<D>, ModelError>;

    /// The position of parameter `name` in the parameter vector.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::model::ParametricModel;
    /// assert_eq!(Decay.parameter_index("y0").unwrap(), 1);
    /// assert!(Decay.parameter_index("q").is_err());
    /// ```
    fn parameter_index(&self, name: &str) -> Result<usize, ModelError> {
        let names = self.parameter_names();
        names
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| ModelError::UnknownParameter {
                name: name.to_string(),
                known: names.join(" "),
            })
    }
}

/// Why a model could not be built or evaluated.
///
/// ```
/// use neolung::model::ModelError;
/// let e = ModelError::Parameter { name: "k".into(), value: -1.0, reason: "must be > 0".into() };
/// assert_eq!(e.to_string(), "parameter k = -1: must be > 0");
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// A parameter value outside the model's domain.
    #[error("parameter {name} = {value}: {reason}")]
    Parameter {
        /// The parameter's name.
        name: String,
        /// The value refused.
        value: f64,
        /// What the domain requires.
        reason: String,
    },
    /// A parameter vector of the wrong length.
    #[error("{got} parameter values for a model of {expected} parameters")]
    ParameterCount {
        /// The model's number of parameters.
        expected: usize,
        /// The number given.
        got: usize,
    },
    /// A name that is not one of the model's parameters.
    #[error("no parameter named '{name}' (the model's parameters: {known})")]
    UnknownParameter {
        /// The name asked for.
        name: String,
        /// The model's parameter names.
        known: String,
    },
    /// A combination of parameters the model refuses, or an observable outside its domain.
    #[error("{0}")]
    Domain(String),
    /// An output the model cannot give at time `t`.
    #[error("output at t = {t} outside the domain: {source}")]
    Output {
        /// The output time (s).
        t: f64,
        /// Why.
        source: Box<ModelError>,
    },
    /// A typed error of the model's own equations (a constant outside its domain, a static
    /// balance without a root), kept whole: [`ModelCause::get`] downcasts it, and
    /// [`std::error::Error::source`] walks to it.
    #[error(transparent)]
    Cause(ModelCause),
}

impl ModelError {
    /// Wraps a typed error of a model's equations, keeping it as the source.
    ///
    /// ```
    /// use neolung::model::ModelError;
    /// let io = std::io::Error::other("no root in [0, 5] cmH2O");
    /// let e = ModelError::cause(io);
    /// assert_eq!(e.to_string(), "no root in [0, 5] cmH2O");
    /// assert!(std::error::Error::source(&e).is_some());
    /// ```
    pub fn cause<E: std::error::Error + Send + Sync + 'static>(e: E) -> Self {
        Self::Cause(ModelCause(std::sync::Arc::new(e)))
    }
}

/// The typed source of [`ModelError::Cause`]: shared, so that [`ModelError`] stays `Clone`, and
/// compared by its message, so that it stays `PartialEq`.
///
/// ```
/// use neolung::model::{ModelCause, ModelError};
/// let e = ModelError::cause(std::fmt::Error);
/// let ModelError::Cause(c) = &e else { unreachable!() };
/// assert!(c.get::<std::fmt::Error>().is_some());
/// assert_eq!(e, ModelError::cause(std::fmt::Error));
/// ```
#[derive(Debug, Clone)]
pub struct ModelCause(std::sync::Arc<dyn std::error::Error + Send + Sync>);

impl ModelCause {
    /// The cause as its own type, if it is one.
    ///
    /// ```
    /// use neolung::model::{ModelCause, ModelError};
    /// let ModelError::Cause(c) = ModelError::cause(std::fmt::Error) else { unreachable!() };
    /// assert!(c.get::<std::io::Error>().is_none());
    /// ```
    pub fn get<E: std::error::Error + 'static>(&self) -> Option<&E> {
        self.0.downcast_ref::<E>()
    }
}

impl std::fmt::Display for ModelCause {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

impl std::error::Error for ModelCause {
    // The wrapper shows the cause's message; the cause itself is next in the chain, so that a
    // caller's downcast along `source()` finds it.
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&*self.0)
    }
}

impl PartialEq for ModelCause {
    fn eq(&self, other: &Self) -> bool {
        self.0.to_string() == other.0.to_string()
    }
}

/// A parameter slice as a fixed-size array, or [`ModelError::ParameterCount`]: the usual first
/// line of [`ParametricModel::constants`].
///
/// ```
/// let a: [f64; 2] = neolung::model::fixed_length(&[1.0, 2.0]).unwrap();
/// assert_eq!(a, [1.0, 2.0]);
/// assert!(neolung::model::fixed_length::<f64, 3>(&[1.0]).is_err());
/// ```
pub fn fixed_length<D: Copy, const P: usize>(p: &[D]) -> Result<[D; P], ModelError> {
    p.try_into().map_err(|_| ModelError::ParameterCount {
        expected: P,
        got: p.len(),
    })
}

/// Checks that the parameters of `p` at `positions` are positive (and finite), or
/// [`ModelError::Parameter`] naming the first that is not.
///
/// ```
/// use neolung::model::require_positive;
/// let names = ["R".to_string(), "C".to_string()];
/// assert!(require_positive(&names, &[1.0, 2.0], &[0, 1]).is_ok());
/// let e = require_positive(&names, &[1.0, -2.0], &[0, 1]).unwrap_err();
/// assert_eq!(e.to_string(), "parameter C = -2: must be > 0");
/// ```
pub fn require_positive<D: Scalar>(
    names: &[String],
    p: &[D],
    positions: &[usize],
) -> Result<(), ModelError> {
    for &i in positions {
        let value = p.get(i).map_or(f64::NAN, |v| v.re());
        if !(value.is_finite() && value > 0.0) {
            return Err(ModelError::Parameter {
                name: names.get(i).cloned().unwrap_or_else(|| format!("#{i}")),
                value,
                reason: "must be > 0".into(),
            });
        }
    }
    Ok(())
}

/// Why a model solve failed: the model refused its constants or an output, or the integrator
/// failed.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::model::{SolveError, solve};
/// use neolung::ode::Options;
/// let e = solve(&Decay, &[1.0], &[1.0], &Options::default()).unwrap_err();
/// assert!(matches!(e, SolveError::Model(_)));
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SolveError {
    /// The model refused the parameters or an output.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The integrator failed.
    #[error(transparent)]
    Integration(#[from] IntegrationError),
}

/// A real solve of a model: states and observables at the output times.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::model::solve;
/// use neolung::ode::Options;
/// let sol = solve(&Decay, &[1.0, 2.0], &[0.0, 1.0], &Options::default()).unwrap();
/// assert_eq!(sol.t, [0.0, 1.0]);
/// assert_eq!(sol.states[0], [2.0]);
/// assert_eq!(sol.observables.len(), 1); // one observable, at both times
/// assert_eq!(sol.observables[0].len(), 2);
/// ```
#[derive(Clone, Debug)]
pub struct ModelSolution<const N: usize> {
    /// Output times.
    pub t: Vec<f64>,
    /// States at the output times.
    pub states: Vec<[f64; N]>,
    /// `observables[k][i]`: observable `k` at `t[i]`.
    pub observables: Vec<Vec<f64>>,
    /// Integrator work.
    pub stats: Stats,
}

/// Solves `model` at parameters `p` to the output times (non-decreasing, from t = 0).
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::model::solve;
/// use neolung::ode::Options;
/// let sol = solve(&Decay, &[2.0, 1.0], &[1.0], &Options::default()).unwrap();
/// assert!((sol.states[0][0] - (-2.0f64).exp()).abs() < 1e-7);
/// ```
pub fn solve<Mo: ParametricModel<N>, const N: usize>(
    model: &Mo,
    p: &[f64],
    times: &[f64],
    opts: &Options,
) -> Result<ModelSolution<N>, SolveError> {
    let sys = System::new(model, model.constants(p)?);
    let y0 = model.initial_state(sys.constants());
    let stops = model_stops(model, sys.constants(), times);
    let sol = ode::solve_stopping(&sys, model.start_time(), y0, times, &stops, opts)?;
    with_observables(model, sys.constants(), sol)
}

/// [`solve`], keeping the accepted steps for an exact sensitivity replay
/// ([`sens::ad::sensitivities_along`](crate::sens::ad::sensitivities_along)).
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::model::solve_recorded;
/// use neolung::ode::Options;
/// let (sol, traj) = solve_recorded(&Decay, &[2.0, 1.0], &[1.0], &Options::default()).unwrap();
/// assert_eq!(traj.steps(), sol.stats.steps);
/// ```
pub fn solve_recorded<Mo: ParametricModel<N>, const N: usize>(
    model: &Mo,
    p: &[f64],
    times: &[f64],
    opts: &Options,
) -> Result<(ModelSolution<N>, Trajectory<N>), SolveError> {
    let sys = System::new(model, model.constants(p)?);
    let y0 = model.initial_state(sys.constants());
    let stops = model_stops(model, sys.constants(), times);
    let start = model.start_time();
    let (sol, trajectory) = ode::solve_recorded_stopping(&sys, start, y0, times, &stops, opts)?;
    Ok((with_observables(model, sys.constants(), sol)?, trajectory))
}

/// The model's stops between its start and the last output time, from real constants.
pub(crate) fn model_stops<Mo: ParametricModel<N>, const N: usize>(
    model: &Mo,
    c: &Mo::Constants<f64>,
    times: &[f64],
) -> Vec<f64> {
    match times.last() {
        Some(&end) => model.stops(c, model.start_time(), end),
        None => Vec::new(),
    }
}

/// A real solve with the observables at its output times.
fn with_observables<Mo: ParametricModel<N>, const N: usize>(
    model: &Mo,
    c: &Mo::Constants<f64>,
    sol: ode::Solution<f64, N>,
) -> Result<ModelSolution<N>, SolveError> {
    let rows = observe(model, c, &sol.t, &sol.y)?;
    Ok(ModelSolution {
        observables: transpose(rows.iter().map(|o| o.as_slice()), model),
        t: sol.t,
        states: sol.y,
        stats: sol.stats,
    })
}

/// The observables at every output, `out[i][k]` (time-major, as computed).
pub(crate) fn observe<Mo: ParametricModel<N>, D: Scalar, const N: usize>(
    model: &Mo,
    c: &Mo::Constants<D>,
    t: &[f64],
    y: &[[D; N]],
) -> Result<Vec<Vec<D>>, ModelError> {
    t.iter()
        .zip(y)
        .map(|(&ti, yi)| {
            (model.observables(c, ti, yi)).map_err(|e| ModelError::Output {
                t: ti,
                source: Box::new(e),
            })
        })
        .collect()
}

fn transpose<'a, Mo: ParametricModel<N>, const N: usize>(
    rows: impl Iterator<Item = &'a [f64]>,
    model: &Mo,
) -> Vec<Vec<f64>> {
    let mut out = vec![Vec::new(); model.observable_names().len()];
    for row in rows {
        for (col, v) in out.iter_mut().zip(row) {
            col.push(*v);
        }
    }
    out
}
