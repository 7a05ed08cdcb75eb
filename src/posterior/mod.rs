//! The posterior of a fitted problem's parameters, beyond its Gaussian approximation: priors
//! ([`prior`]), the maps onto each parameter's bounds ([`transform`]) and the log posterior
//! with its exact gradient ([`density`]), which a gradient-based sampler draws from, and the
//! convergence diagnostics of its chains ([`diagnostics`]).
//!
//! ```
//! use neolung::doc_models::Line;
//! use neolung::posterior::density::{LogPosterior, Parameter};
//! use neolung::posterior::prior::assignment;
//! let (name, prior) = assignment("b=lognormal(2, 0.3)").unwrap();
//! let params = vec![
//!     Parameter::new("a", (-5.0, 5.0), "uniform".parse().unwrap()),
//!     Parameter::new(&name, (0.0, f64::INFINITY), prior),
//! ];
//! let mut post = LogPosterior::new(Line, params, 0.1).unwrap();
//! let theta = post.unconstrain(&[1.0, 2.0]).unwrap();
//! assert!(post.value_and_gradient(&theta).unwrap().0.is_finite());
//! ```

pub mod density;
pub mod diagnostics;
pub mod prior;
pub mod transform;
