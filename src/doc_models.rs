#![allow(clippy::indexing_slicing)]
//! Small models shared by the documentation examples (hidden from the API docs): one copy each
//! instead of one per example.

use crate::model::{ModelError, ParametricModel, fixed_length};
use crate::ode::{OdeSystem, RhsError, Side, TimeTerms, jacobian_from_duals};
use crate::scalar::Scalar;

/// y' = −k y, y(0) = y0, parameters (k, y0), observed: y.
pub struct Decay;

impl ParametricModel<1> for Decay {
    type Constants<D: Scalar> = [D; 2];
    fn parameter_names(&self) -> Vec<String> {
        vec!["k".into(), "y0".into()]
    }
    fn parameter_values(&self) -> Vec<f64> {
        vec![2.0, 1.0]
    }
    fn constants<D: Scalar>(&self, p: &[D]) -> Result<[D; 2], ModelError> {
        fixed_length(p)
    }
    fn map_constants<D: Scalar, E: Scalar>(c: &[D; 2], f: impl Fn(D) -> E) -> [E; 2] {
        c.map(f)
    }
    fn initial_state<D: Scalar>(&self, c: &[D; 2]) -> [D; 1] {
        [c[1]]
    }
    fn rhs<D: Scalar>(&self, c: &[D; 2], _t: f64, y: &[D; 1], _: Side) -> Result<[D; 1], RhsError> {
        Ok([-c[0] * y[0]])
    }
    fn observable_names(&self) -> Vec<String> {
        vec!["y".into()]
    }
    fn observables<D: Scalar>(&self, _: &[D; 2], _: f64, y: &[D; 1]) -> Result<Vec<D>, ModelError> {
        Ok(vec![y[0]])
    }
}

/// x'' = −x − c·x' with c = 0.5 when x' < 0 and 0.1 otherwise: f is continuous, its derivative
/// jumps at x' = 0 (like grunting's expiratory resistance).
pub struct Oscillator;

fn osc<D: Scalar>(y: &[D; 2], expiring: bool) -> [D; 2] {
    let c = if expiring { 0.5 } else { 0.1 };
    [y[1], -y[0] - y[1] * c]
}

fn expiring(side: Side, v: f64) -> bool {
    match side {
        Side::Negative => true,
        Side::Positive => false,
        Side::Auto => v < 0.0,
    }
}

impl OdeSystem<2> for Oscillator {
    type Scalar = f64;
    fn rhs(&self, _t: f64, y: &[f64; 2], side: Side) -> Result<[f64; 2], RhsError> {
        Ok(osc(y, expiring(side, y[1])))
    }
    fn rhs_re(&self, terms: &TimeTerms, y: &[f64; 2], side: Side) -> Result<[f64; 2], RhsError> {
        self.rhs(terms.t(), y, side)
    }
    fn jacobian(&self, _t: f64, y: &[f64; 2], side: Side) -> Result<[[f64; 2]; 2], RhsError> {
        jacobian_from_duals(y, |d| Ok(osc(d, expiring(side, y[1]))))
    }
    fn switch(&self, _t: f64, y: &[f64; 2]) -> Option<f64> {
        Some(y[1])
    }
}

/// r_i = a + b·t_i − y_i for y = 1 + 2t at t = 0, 1, 2: a least-squares problem for the LM.
pub struct Line;

impl crate::fit::lm::Problem for Line {
    type Error = String;
    fn residuals(&mut self, x: &[f64]) -> Result<nalgebra::DVector<f64>, String> {
        let r = (0..3).map(|i| x[0] + x[1] * i as f64 - (1.0 + 2.0 * i as f64));
        Ok(nalgebra::DVector::from_iterator(3, r))
    }
    fn jacobian(
        &mut self,
        x: &[f64],
    ) -> Result<(nalgebra::DVector<f64>, nalgebra::DMatrix<f64>), String> {
        let j = nalgebra::DMatrix::from_fn(3, 2, |i, c| if c == 0 { 1.0 } else { i as f64 });
        Ok((self.residuals(x)?, j))
    }
}
