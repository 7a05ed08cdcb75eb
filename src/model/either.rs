//! One of two models of the same state count as one model type: what a joint fit needs when
//! some conditions breathe regularly and others a recorded pattern (two model types of one
//! system, one list of conditions).

use super::{Dispatch, ModelError, ParametricModel, StateCount};
use crate::ode::{RhsError, Side, TimeTerms};
use crate::scalar::Scalar;

/// Model `A` or model `B`; its constants are the chosen model's.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::model::{Either, Observing, ParametricModel, solve};
/// let a: Either<Decay, Observing<Decay>> = Either::A(Decay);
/// let b: Either<Decay, Observing<Decay>> = Either::B(Observing::new(Decay, &[0]).unwrap());
/// let p = a.parameter_values();
/// let (sa, sb) = (solve(&a, &p, &[0.5], &Default::default()), solve(&b, &p, &[0.5], &Default::default()));
/// assert_eq!(sa.unwrap().observables, sb.unwrap().observables);
/// ```
#[derive(Clone, Debug)]
pub enum Either<A, B> {
    /// The first model.
    A(A),
    /// The second model.
    B(B),
}

/// The constants of an [`Either`]: the chosen model's.
///
/// ```
/// use neolung::model::EitherConstants;
/// let c: EitherConstants<[f64; 2], [f64; 2]> = EitherConstants::A([1.0, 2.0]);
/// assert!(matches!(c, EitherConstants::A(_)));
/// ```
#[derive(Clone, Debug)]
pub enum EitherConstants<A, B> {
    /// The first model's.
    A(A),
    /// The second model's.
    B(B),
}

/// Constants of the other model than the one evaluated: only a caller mixing two models'
/// constants meets it.
fn mismatch() -> String {
    "the constants belong to the other model of an Either".to_string()
}

impl<A, B, const N: usize> ParametricModel<N> for Either<A, B>
where
    A: ParametricModel<N>,
    B: ParametricModel<N>,
    StateCount<N>: Dispatch,
{
    type Constants<D: Scalar> = EitherConstants<A::Constants<D>, B::Constants<D>>;

    fn parameter_names(&self) -> Vec<String> {
        match self {
            Either::A(m) => m.parameter_names(),
            Either::B(m) => m.parameter_names(),
        }
    }
    fn parameter_values(&self) -> Vec<f64> {
        match self {
            Either::A(m) => m.parameter_values(),
            Either::B(m) => m.parameter_values(),
        }
    }
    fn constants<D: Scalar>(&self, p: &[D]) -> Result<Self::Constants<D>, ModelError> {
        Ok(match self {
            Either::A(m) => EitherConstants::A(m.constants(p)?),
            Either::B(m) => EitherConstants::B(m.constants(p)?),
        })
    }
    fn map_constants<D: Scalar, E: Scalar>(
        c: &Self::Constants<D>,
        f: impl Fn(D) -> E,
    ) -> Self::Constants<E> {
        match c {
            EitherConstants::A(c) => EitherConstants::A(A::map_constants(c, f)),
            EitherConstants::B(c) => EitherConstants::B(B::map_constants(c, f)),
        }
    }
    fn initial_state<D: Scalar>(&self, c: &Self::Constants<D>) -> [D; N] {
        match (self, c) {
            (Either::A(m), EitherConstants::A(c)) => m.initial_state(c),
            (Either::B(m), EitherConstants::B(c)) => m.initial_state(c),
            // Not a number: the solve refuses the state rather than integrating a wrong one.
            _ => [D::from(f64::NAN); N],
        }
    }
    #[inline(always)]
    fn rhs<D: Scalar>(
        &self,
        c: &Self::Constants<D>,
        t: f64,
        y: &[D; N],
        side: Side,
    ) -> Result<[D; N], RhsError> {
        match (self, c) {
            (Either::A(m), EitherConstants::A(c)) => m.rhs(c, t, y, side),
            (Either::B(m), EitherConstants::B(c)) => m.rhs(c, t, y, side),
            _ => Err(RhsError(mismatch())),
        }
    }
    fn switch(&self, c: &Self::Constants<f64>, t: f64, y: &[f64; N]) -> Option<f64> {
        match (self, c) {
            (Either::A(m), EitherConstants::A(c)) => m.switch(c, t, y),
            (Either::B(m), EitherConstants::B(c)) => m.switch(c, t, y),
            _ => None,
        }
    }
    fn derivative_switch(&self, c: &Self::Constants<f64>, t: f64, y: &[f64; N]) -> Option<f64> {
        match (self, c) {
            (Either::A(m), EitherConstants::A(c)) => m.derivative_switch(c, t, y),
            (Either::B(m), EitherConstants::B(c)) => m.derivative_switch(c, t, y),
            _ => None,
        }
    }
    fn time_terms(&self, c: &Self::Constants<f64>, t: f64) -> TimeTerms {
        match (self, c) {
            (Either::A(m), EitherConstants::A(c)) => m.time_terms(c, t),
            (Either::B(m), EitherConstants::B(c)) => m.time_terms(c, t),
            _ => TimeTerms::new(t),
        }
    }
    fn rhs_at(
        &self,
        c: &Self::Constants<f64>,
        terms: &TimeTerms,
        y: &[f64; N],
        side: Side,
    ) -> Result<[f64; N], RhsError> {
        match (self, c) {
            (Either::A(m), EitherConstants::A(c)) => m.rhs_at(c, terms, y, side),
            (Either::B(m), EitherConstants::B(c)) => m.rhs_at(c, terms, y, side),
            _ => Err(RhsError(mismatch())),
        }
    }
    fn start_time(&self) -> f64 {
        match self {
            Either::A(m) => m.start_time(),
            Either::B(m) => m.start_time(),
        }
    }
    fn stops(&self, c: &Self::Constants<f64>, from: f64, to: f64) -> Vec<f64> {
        match (self, c) {
            (Either::A(m), EitherConstants::A(c)) => m.stops(c, from, to),
            (Either::B(m), EitherConstants::B(c)) => m.stops(c, from, to),
            _ => Vec::new(),
        }
    }
    fn support(&self, c: &Self::Constants<f64>, index: usize) -> Option<(f64, f64)> {
        match (self, c) {
            (Either::A(m), EitherConstants::A(c)) => m.support(c, index),
            (Either::B(m), EitherConstants::B(c)) => m.support(c, index),
            _ => None,
        }
    }
    fn observable_names(&self) -> Vec<String> {
        match self {
            Either::A(m) => m.observable_names(),
            Either::B(m) => m.observable_names(),
        }
    }
    fn observables<D: Scalar>(
        &self,
        c: &Self::Constants<D>,
        t: f64,
        y: &[D; N],
    ) -> Result<Vec<D>, ModelError> {
        match (self, c) {
            (Either::A(m), EitherConstants::A(c)) => m.observables(c, t, y),
            (Either::B(m), EitherConstants::B(c)) => m.observables(c, t, y),
            _ => Err(ModelError::Domain(mismatch())),
        }
    }
    fn parameter_index(&self, name: &str) -> Result<usize, ModelError> {
        match self {
            Either::A(m) => m.parameter_index(name),
            Either::B(m) => m.parameter_index(name),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doc_models::Decay;

    #[test]
    fn mixed_constants_are_refused_not_integrated() {
        let a: Either<Decay, Decay> = Either::A(Decay);
        let b: Either<Decay, Decay> = Either::B(Decay);
        let cb = b.constants(&[2.0, 1.0]).unwrap();
        assert!(a.rhs(&cb, 0.0, &[1.0], Side::Auto).is_err());
        assert!(a.observables(&cb, 0.0, &[1.0]).is_err());
        assert!(a.initial_state(&cb)[0].is_nan());
        let ca = a.constants(&[2.0, 1.0]).unwrap();
        assert_eq!(a.rhs(&ca, 0.0, &[1.0], Side::Auto).unwrap(), [-2.0]);
    }
}
