//! neolung: exact dual-number parameter sensitivities, identifiability analysis and fitting for a
//! stiff respiratory-mechanics model of the extremely preterm infant (Ellwein Fix et al.), on an
//! engine that works for any model implementing one trait.
//!
//! A model names its parameters and observables and writes its right-hand side once, generic
//! over the scalar; the engine then gives its exact sensitivities (dual numbers through the
//! stiff Radau IIA integrator), the paper's finite differences, ranking and subset selection,
//! and bounded least-squares fits with the exact Jacobian. Here y' = −k y, y(0) = y₀:
//!
//! ```
//! use neolung::fit::{FitSpec, JacobianKind, Observations, fit};
//! use neolung::model::{ModelError, ParametricModel, fixed_length};
//! use neolung::ode::{Options, RhsError, Side};
//! use neolung::scalar::Scalar;
//! use neolung::sens::ad;
//!
//! struct Decay;
//! impl ParametricModel<1> for Decay {
//!     type Constants<D: Scalar> = [D; 2];
//!     fn parameter_names(&self) -> Vec<String> { vec!["k".into(), "y0".into()] }
//!     fn parameter_values(&self) -> Vec<f64> { vec![2.0, 1.0] }
//!     fn constants<D: Scalar>(&self, p: &[D]) -> Result<[D; 2], ModelError> { fixed_length(p) }
//!     fn map_constants<D: Scalar, E: Scalar>(c: &[D; 2], f: impl Fn(D) -> E) -> [E; 2] { c.map(f) }
//!     fn initial_state<D: Scalar>(&self, c: &[D; 2]) -> [D; 1] { [c[1]] }
//!     fn rhs<D: Scalar>(&self, c: &[D; 2], _t: f64, y: &[D; 1], _: Side) -> Result<[D; 1], RhsError> {
//!         Ok([-c[0] * y[0]])
//!     }
//!     fn observable_names(&self) -> Vec<String> { vec!["y".into()] }
//!     fn observables<D: Scalar>(&self, _: &[D; 2], _t: f64, y: &[D; 1]) -> Result<Vec<D>, ModelError> {
//!         Ok(vec![y[0]])
//!     }
//! }
//!
//! // Exact relative sensitivities k ∂y/∂k = −k t e^{−k t} at t = 1.
//! let s = ad::sensitivities(&Decay, &[0, 1], &[1.0], &Options::default()).unwrap();
//! assert!((s.d[0][0][0] + 2.0 * (-2.0f64).exp()).abs() < 1e-7);
//! // Fit k and y0 to data made with k = 1.5, y0 = 1.2, from the model's own values.
//! let t: Vec<f64> = (1..=20).map(|i| 0.1 * i as f64).collect();
//! let data = Observations { y: vec![t.iter().map(|t| 1.2 * (-1.5 * t).exp()).collect()], t };
//! let r = fit(&Decay, &FitSpec::new(&Decay, &[0, 1], JacobianKind::Ad), &data).unwrap();
//! assert!((r.params[0].estimate - 1.5).abs() < 1e-6 && (r.params[1].estimate - 1.2).abs() < 1e-6);
//! ```
//!
//! Modules, lowest first; data flows one way, and the generic engine knows nothing of lungs:
//!
//! | module | what it holds |
//! | --- | --- |
//! | [`scalar`] | the one bound `Scalar` (f64 and num-dual numbers) every computation is generic over |
//! | [`ode`] | the stiff, adaptive Radau IIA integrator with kink handling |
//! | [`model`] | the [`ParametricModel`](model::ParametricModel) interface and its solves |
//! | [`sens`] | exact (dual-number) and finite-difference sensitivities of any model, Ŝ |
//! | [`ident`] | ranking, SVD/QR subset selection, design criteria from the Fisher information |
//! | [`fit`] | bounded Levenberg–Marquardt, joint fits, Wald uncertainty, profiles, studies |
//! | [`gsa`] | Morris, Sobol' and DGSM global sensitivity of any model's quantities |
//! | [`shard`] | splitting long sweeps into shards |
//! | [`breathing`] | breathing patterns: waveforms, variable breaths, breath detection |
//! | [`models`] | the models, one module each (the seed paper's [`lung`](models::lung), `foster`, `taa`), and the physiology they share |
//! | [`data`], [`config`], [`fsutil`] | recordings, configuration files, atomic writes |
//! | [`report`] | the paper's tables and figures (`neolung reproduce`), the outputs' JSON |
//!
//! The command line and the Python package sit on top of this API. The guide (`docs/` in the
//! repository) has a page per task.
#![warn(missing_docs)]
// No panics reachable from input: library code may not unwrap, expect, panic or index without a
// check. The numerical kernels that index const-size arrays allow it per module, each with the
// invariant that makes it safe written next to the allow.
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing
    )
)]

pub mod breathing;
pub mod config;
mod cpu;
pub mod data;
#[doc(hidden)]
pub mod doc_models;
pub mod fit;
pub mod fsutil;
pub mod gsa;
pub mod ident;
mod linalg;
pub mod memory;
pub mod model;
pub mod models;
pub mod ode;
mod pair;
pub mod posterior;
pub mod report;
pub mod scalar;
pub mod sens;
pub mod shard;
