//! neolung: exact dual-number parameter sensitivities, identifiability analysis and fitting for a
//! stiff respiratory-mechanics model of the extremely preterm infant (Ellwein Fix et al.).
//!
//! Data flows one way: [`ode`] → [`sens`], [`ident`], [`fit`], [`gsa`] (the generic engine) → [`lung`] (the
//! infant lung model and its scenarios) → [`report`] and the command line. Every computation is generic over [`scalar::Scalar`] (`f64` or a num-dual number).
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
pub mod lung;
pub mod model;
pub mod ode;
pub mod report;
pub mod scalar;
pub mod sens;
pub mod shard;
