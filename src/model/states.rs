//! A model whose states are observed too: [`WithStates`] puts the states in front of a model's
//! own observables, so one sensitivity solve gives ∂x/∂μ (what AMICI calls `sx`) beside ∂y/∂μ.
//! The solve itself is the wrapped model's, unchanged: observables are read off the states after
//! each step and take no part in the integration or its error control.

use super::{Dispatch, ModelError, ParametricModel, StateCount};
use crate::ode::{RhsError, Side, TimeTerms};
use crate::scalar::Scalar;

/// `model` with its `N` states observed first, named `state_names`, then its own observables.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::model::{ParametricModel, WithStates};
/// use neolung::ode::Options;
/// use neolung::sens::ad;
/// let m = WithStates::new(&Decay, ["x"]);
/// assert_eq!(m.observable_names(), ["x", "y"]);
/// let s = ad::sensitivities(&m, &[0], &[1.0], &Options::default()).unwrap();
/// // Decay observes its one state: both rows carry the same k ∂x/∂k = −2 e^{−2}.
/// assert_eq!(s.d[0][0][0], s.d[1][0][0]);
/// assert!((s.d[0][0][0] + 2.0 * (-2.0f64).exp()).abs() < 1e-7);
/// ```
#[derive(Clone, Debug)]
pub struct WithStates<'m, Mo> {
    model: &'m Mo,
    state_names: Vec<String>,
}

impl<'m, Mo> WithStates<'m, Mo> {
    /// Wraps `model`, naming its states.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::model::{ParametricModel, WithStates};
    /// assert_eq!(WithStates::new(&Decay, ["x"]).observable_names().len(), 2);
    /// ```
    pub fn new<S: Into<String>, const N: usize>(model: &'m Mo, state_names: [S; N]) -> Self {
        WithStates {
            model,
            state_names: state_names.into_iter().map(Into::into).collect(),
        }
    }

    /// The wrapped model.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::model::WithStates;
    /// let m = WithStates::new(&Decay, ["x"]);
    /// assert!(std::ptr::eq(m.inner(), &Decay));
    /// ```
    pub fn inner(&self) -> &'m Mo {
        self.model
    }
}

impl<Mo: ParametricModel<N>, const N: usize> ParametricModel<N> for WithStates<'_, Mo>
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
        let mut names = self.state_names.clone();
        names.extend(self.model.observable_names());
        names
    }
    fn observables<D: Scalar>(
        &self,
        c: &Self::Constants<D>,
        t: f64,
        y: &[D; N],
    ) -> Result<Vec<D>, ModelError> {
        let mut out = y.to_vec();
        out.extend(self.model.observables(c, t, y)?);
        Ok(out)
    }
}
