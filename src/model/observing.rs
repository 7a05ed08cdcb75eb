//! A model observing a subset of its observables: the same equations, constants and solve, with
//! only the chosen outputs, in the model's order (what a design that records fewer signals fits).

use super::{Dispatch, ModelError, ParametricModel, StateCount};
use crate::ode::{RhsError, Side, TimeTerms};
use crate::scalar::Scalar;

/// `model` with only the observables at `keep` (increasing positions of its own list).
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::model::{Observing, ParametricModel, solve};
/// let m = Observing::new(Decay, &[0]).unwrap();
/// assert_eq!(m.observable_names(), ["y"]);
/// let sol = solve(&m, &m.parameter_values(), &[0.5], &Default::default()).unwrap();
/// assert_eq!(sol.observables[0].len(), 1);
/// assert!(Observing::new(Decay, &[1]).is_err()); // Decay has one observable
/// ```
#[derive(Clone, Debug)]
pub struct Observing<Mo> {
    model: Mo,
    keep: Vec<usize>,
}

impl<Mo> Observing<Mo> {
    /// The model keeping the observables at `keep`: increasing positions, each of them one of
    /// `names`' (the model's observable names).
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::model::Observing;
    /// assert!(Observing::new(Decay, &[]).is_err()); // nothing observed
    /// ```
    pub fn new<const N: usize>(model: Mo, keep: &[usize]) -> Result<Self, ModelError>
    where
        Mo: ParametricModel<N>,
    {
        let count = model.observable_names().len();
        let increasing = keep.windows(2).all(|w| w.first() < w.get(1));
        if keep.is_empty() || !increasing || keep.iter().any(|&k| k >= count) {
            return Err(ModelError::Domain(format!(
                "observables {keep:?}: increasing positions among the model's {count}"
            )));
        }
        Ok(Observing {
            model,
            keep: keep.to_vec(),
        })
    }

    /// The model observed.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::model::Observing;
    /// let m = Observing::new(Decay, &[0]).unwrap();
    /// let _inner: &Decay = m.inner();
    /// ```
    pub fn inner(&self) -> &Mo {
        &self.model
    }

    fn pick<T: Clone>(&self, all: &[T]) -> Vec<T> {
        self.keep
            .iter()
            .filter_map(|&k| all.get(k).cloned())
            .collect()
    }
}

impl<Mo: ParametricModel<N>, const N: usize> ParametricModel<N> for Observing<Mo>
where
    StateCount<N>: Dispatch,
{
    type Constants<D: Scalar> = Mo::Constants<D>;

    fn parameter_names(&self) -> Vec<String> {
        self.model.parameter_names()
    }
    fn parameter_values(&self) -> Vec<f64> {
        self.model.parameter_values()
    }
    fn constants<D: Scalar>(&self, p: &[D]) -> Result<Self::Constants<D>, ModelError> {
        self.model.constants(p)
    }
    fn map_constants<D: Scalar, E: Scalar>(
        c: &Self::Constants<D>,
        f: impl Fn(D) -> E,
    ) -> Self::Constants<E> {
        Mo::map_constants(c, f)
    }
    fn initial_state<D: Scalar>(&self, c: &Self::Constants<D>) -> [D; N] {
        self.model.initial_state(c)
    }
    #[inline(always)]
    fn rhs<D: Scalar>(
        &self,
        c: &Self::Constants<D>,
        t: f64,
        y: &[D; N],
        side: Side,
    ) -> Result<[D; N], RhsError> {
        self.model.rhs(c, t, y, side)
    }
    fn switch(&self, c: &Self::Constants<f64>, t: f64, y: &[f64; N]) -> Option<f64> {
        self.model.switch(c, t, y)
    }
    fn derivative_switch(&self, c: &Self::Constants<f64>, t: f64, y: &[f64; N]) -> Option<f64> {
        self.model.derivative_switch(c, t, y)
    }
    fn time_terms(&self, c: &Self::Constants<f64>, t: f64) -> TimeTerms {
        self.model.time_terms(c, t)
    }
    fn rhs_at(
        &self,
        c: &Self::Constants<f64>,
        terms: &TimeTerms,
        y: &[f64; N],
        side: Side,
    ) -> Result<[f64; N], RhsError> {
        self.model.rhs_at(c, terms, y, side)
    }
    fn start_time(&self) -> f64 {
        self.model.start_time()
    }
    fn stops(&self, c: &Self::Constants<f64>, from: f64, to: f64) -> Vec<f64> {
        self.model.stops(c, from, to)
    }
    fn support(&self, c: &Self::Constants<f64>, index: usize) -> Option<(f64, f64)> {
        self.model.support(c, index)
    }
    fn observable_names(&self) -> Vec<String> {
        self.pick(&self.model.observable_names())
    }
    fn observables<D: Scalar>(
        &self,
        c: &Self::Constants<D>,
        t: f64,
        y: &[D; N],
    ) -> Result<Vec<D>, ModelError> {
        Ok(self.pick(&self.model.observables(c, t, y)?))
    }
    fn parameter_index(&self, name: &str) -> Result<usize, ModelError> {
        self.model.parameter_index(name)
    }
}
