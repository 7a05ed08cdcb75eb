//! Quantities of interest of any [`ParametricModel`]: a [`Functional`] of its observables at
//! output times, with exact gradients from one dual solve (forward sensitivities) and the chain
//! rule through the functional in dual numbers.
//!
//! ```
//! # use neolung::doc_models::Decay;
//! use neolung::gsa::model::{Functional, ModelQuantities};
//! use neolung::gsa::Quantities;
//! use num_dual::DualNum;
//! /// The observable at the last output time.
//! struct Last;
//! impl Functional for Last {
//!     fn names(&self) -> Vec<String> { vec!["y_end".into()] }
//!     fn evaluate<D: DualNum<Primitive = f64> + Copy>(&self, _t: &[f64], y: &[Vec<D>]) -> Vec<D> {
//!         vec![*y[0].last().unwrap()]
//!     }
//! }
//! let q = ModelQuantities::new(Decay, vec![0], vec![0.0, 1.0], Last, Default::default()).unwrap();
//! let (v, g) = q.gradients(&[2.0]).unwrap();
//! // y(1) = e^{−k}: ∂/∂k = −e^{−k}.
//! assert!((v[0] - (-2.0f64).exp()).abs() < 1e-7 && (g[0][0] + (-2.0f64).exp()).abs() < 1e-7);
//! ```

use super::{GsaError, PointFailure, Quantities};
use crate::model::{ParametricModel, solve};
use crate::ode::Options;
use crate::sens::ad;
use num_dual::{Dual64, DualNum};
use std::marker::PhantomData;

/// Scalar quantities computed from a model's observables `y[k][i]` (observable k at `t[i]`),
/// generic over the scalar so that the same code gives values (`f64`) and exact derivatives
/// (dual numbers seeded with ∂y/∂x). Comparisons (max, min) go by the real part.
///
/// ```
/// use neolung::gsa::model::{Functional, Swing};
/// let s = Swing { observable: 0, from: 0.0, to: 1.0, name: "swing".into() };
/// assert_eq!(s.evaluate(&[0.0, 0.5, 1.0], &[vec![1.0, 3.0, 2.0]]), vec![2.0]);
/// ```
pub trait Functional: Sync {
    /// The quantities' names.
    ///
    /// ```
    /// use neolung::gsa::model::{Functional, Swing};
    /// let s = Swing { observable: 0, from: 0.0, to: 1.0, name: "swing".into() };
    /// assert_eq!(s.names(), ["swing"]);
    /// ```
    fn names(&self) -> Vec<String>;

    /// The quantities from the observables at the output times.
    ///
    /// ```
    /// use neolung::gsa::model::{Functional, Swing};
    /// use num_dual::{Dual64, DualNum};
    /// let s = Swing { observable: 0, from: 0.0, to: 1.0, name: "swing".into() };
    /// let y = vec![vec![Dual64::new(1.0, 0.0), Dual64::new(3.0, 1.0)]];
    /// assert_eq!(s.evaluate(&[0.0, 1.0], &y)[0].eps, 1.0); // the max moves, the min does not
    /// ```
    fn evaluate<D: DualNum<Primitive = f64> + Copy>(&self, t: &[f64], y: &[Vec<D>]) -> Vec<D>;
}

/// max − min of one observable over output times in `[from, to]`.
///
/// ```
/// use neolung::gsa::model::{Functional, Swing};
/// let s = Swing { observable: 0, from: 0.5, to: 1.0, name: "s".into() };
/// assert_eq!(s.evaluate(&[0.0, 0.5, 1.0], &[vec![9.0, 1.0, 2.0]]), vec![1.0]);
/// ```
#[derive(Clone, Debug)]
pub struct Swing {
    /// Observable index.
    pub observable: usize,
    /// Window start.
    pub from: f64,
    /// Window end.
    pub to: f64,
    /// The quantity's name.
    pub name: String,
}

impl Functional for Swing {
    fn names(&self) -> Vec<String> {
        vec![self.name.clone()]
    }
    fn evaluate<D: DualNum<Primitive = f64> + Copy>(&self, t: &[f64], y: &[Vec<D>]) -> Vec<D> {
        let w = window(t, (self.from, self.to));
        match (
            extreme(&y[self.observable], &w, true),
            extreme(&y[self.observable], &w, false),
        ) {
            (Some(hi), Some(lo)) => vec![hi - lo],
            _ => vec![D::from(f64::NAN)],
        }
    }
}

/// Indices of the output times inside `[a, b]`.
///
/// ```
/// use neolung::gsa::model::window;
/// assert_eq!(window(&[0.0, 1.0, 2.0, 3.0], (1.0, 2.0)), vec![1, 2]);
/// ```
pub fn window(t: &[f64], (a, b): (f64, f64)) -> Vec<usize> {
    (0..t.len()).filter(|&i| t[i] >= a && t[i] <= b).collect()
}

/// The largest (`max`) or smallest value of `y` at the indices `w`, compared by real part (the
/// first one on ties), or None if `w` is empty.
///
/// ```
/// use neolung::gsa::model::extreme;
/// assert_eq!(extreme(&[3.0, 1.0, 2.0], &[1, 2], true), Some(2.0));
/// assert_eq!(extreme(&[3.0, 1.0, 2.0], &[], false), None);
/// ```
pub fn extreme<D: DualNum<Primitive = f64> + Copy>(y: &[D], w: &[usize], max: bool) -> Option<D> {
    let better = |a: &D, b: &D| {
        if max {
            a.re() > b.re()
        } else {
            a.re() < b.re()
        }
    };
    w.iter()
        .map(|&i| y[i])
        .reduce(|a, b| if better(&b, &a) { b } else { a })
}

/// A model's quantities over a box of some of its parameters (the others at the model's own
/// values), solved to fixed output times.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::gsa::model::{ModelQuantities, Swing};
/// use neolung::gsa::Quantities;
/// let s = Swing { observable: 0, from: 0.0, to: 1.0, name: "drop".into() };
/// let q = ModelQuantities::new(Decay, vec![0], vec![0.0, 1.0], s, Default::default()).unwrap();
/// let v = q.values(&[1.0]).unwrap();
/// assert!((v[0] - (1.0 - (-1.0f64).exp())).abs() < 1e-7);
/// ```
#[derive(Clone, Debug)]
pub struct ModelQuantities<Mo, F, const N: usize> {
    model: Mo,
    varied: Vec<usize>,
    base: Vec<f64>,
    times: Vec<f64>,
    functional: F,
    opts: Options,
    states: PhantomData<[(); N]>,
}

impl<Mo: ParametricModel<N>, F, const N: usize> ModelQuantities<Mo, F, N> {
    /// Quantities of `model` as functions of its parameters at positions `varied`.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::gsa::model::{ModelQuantities, Swing};
    /// let s = Swing { observable: 0, from: 0.0, to: 1.0, name: "drop".into() };
    /// assert!(ModelQuantities::new(Decay, vec![5], vec![1.0], s, Default::default()).is_err());
    /// ```
    pub fn new(
        model: Mo,
        varied: Vec<usize>,
        times: Vec<f64>,
        functional: F,
        opts: Options,
    ) -> Result<Self, GsaError> {
        let base = model.parameter_values();
        if let Some(&bad) = varied.iter().find(|&&i| i >= base.len()) {
            return Err(GsaError::Invalid(format!(
                "parameter index {bad} outside the model's {} parameters",
                base.len()
            )));
        }
        Ok(ModelQuantities {
            model,
            varied,
            base,
            times,
            functional,
            opts,
            states: PhantomData,
        })
    }

    /// The parameter vector at a point of the box.
    fn parameters(&self, x: &[f64]) -> Vec<f64> {
        let mut p = self.base.clone();
        for (&i, &v) in self.varied.iter().zip(x) {
            p[i] = v;
        }
        p
    }

    /// The model.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::gsa::model::{ModelQuantities, Swing};
    /// let s = Swing { observable: 0, from: 0.0, to: 1.0, name: "d".into() };
    /// let q = ModelQuantities::new(Decay, vec![0], vec![1.0], s, Default::default()).unwrap();
    /// let _: &Decay = q.model();
    /// ```
    pub fn model(&self) -> &Mo {
        &self.model
    }
}

impl<Mo, F, const N: usize> Quantities for ModelQuantities<Mo, F, N>
where
    Mo: ParametricModel<N>,
    F: Functional,
{
    fn names(&self) -> Vec<String> {
        self.functional.names()
    }

    fn values(&self, x: &[f64]) -> Result<Vec<f64>, PointFailure> {
        let sol = solve(&self.model, &self.parameters(x), &self.times, &self.opts)
            .map_err(|e| PointFailure::new(e.to_string()))?;
        finite(self.functional.evaluate(&sol.t, &sol.observables))
    }

    fn gradients(&self, x: &[f64]) -> Result<(Vec<f64>, Vec<Vec<f64>>), PointFailure> {
        let p = self.parameters(x);
        let s = ad::sensitivities_at(&self.model, &p, &self.varied, &self.times, &self.opts)
            .map_err(|e| PointFailure::new(e.to_string()))?;
        let values = finite(self.functional.evaluate(&s.t, &s.y))?;
        let mut grads = vec![vec![0.0; x.len()]; values.len()];
        for (j, &xj) in x.iter().enumerate() {
            if xj == 0.0 {
                // The sensitivities are relative (x ∂y/∂x): no ∂/∂x at x = 0.
                return Err(PointFailure::new(format!(
                    "{} = 0: exact gradients come as x ∂y/∂x, undefined at 0",
                    s.params[j]
                )));
            }
            let y: Vec<Vec<Dual64>> = (s.y.iter().zip(&s.d))
                .map(|(yk, dk)| {
                    (yk.iter().zip(dk))
                        .map(|(&v, d)| Dual64::new(v, d[j] / xj))
                        .collect()
                })
                .collect();
            for (g, v) in grads.iter_mut().zip(self.functional.evaluate(&s.t, &y)) {
                g[j] = v.eps;
            }
        }
        Ok((values, grads))
    }
}

fn finite(v: Vec<f64>) -> Result<Vec<f64>, PointFailure> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(v)
    } else {
        Err(PointFailure::new(
            "a quantity is not finite (empty window?)",
        ))
    }
}
