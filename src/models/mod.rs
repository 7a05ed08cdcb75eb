//! The models built on the engine, each in its own module with its parameter table, scenarios,
//! equations, initial state and quantities of interest, and the physiology they share written
//! once ([`physiology`]):
//!
//! | model | module | states | what it is |
//! | --- | --- | --- | --- |
//! | `lung` | [`lung`] | 4 | the seed paper's infant lung (Ellwein Fix et al.), six scenarios |
//!
//! ```
//! use neolung::models::lung::scenario::Scenario;
//! assert_eq!(Scenario::ALL.len(), 6);
//! ```

pub mod breaths;
pub mod catalogue;
pub mod foster;
pub mod lung;
pub mod physiology;
pub mod taa;
pub mod table;
