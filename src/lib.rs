//! neolung: exact dual-number parameter sensitivities, identifiability analysis and fitting for a
//! stiff respiratory-mechanics model of the extremely preterm infant (Ellwein Fix et al.).
//!
//! Data flows one way: [`params`] and [`scenario`] → [`model`] → [`ode`] → [`simulation`] →
//! [`report`]. Every computation is generic over [`scalar::Scalar`] (`f64` or a num-dual number).
#![warn(missing_docs)]

pub mod cli;
pub mod data;
pub mod fit;
pub mod fsutil;
pub mod ident;
pub mod model;
pub mod ode;
pub mod params;
pub mod report;
pub mod scalar;
pub mod scenario;
pub mod sens;
pub mod simulation;
