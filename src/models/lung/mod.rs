//! The infant lung model of Ellwein Fix et al., the engine's first user: the parameter table
//! ([`params`]), the six scenarios of Table *vary* ([`scenario`]), the right-hand side, algebraic
//! outputs and FRC balance ([`model`]), one forward solve with per-breath summaries
//! ([`simulation`]) and the breath quantities a screening varies ([`quantities`]).
//!
//! ```
//! use neolung::models::lung::scenario::Scenario;
//! assert_eq!(Scenario::ALL.len(), 6);
//! ```

mod catalogued;
mod instance;
pub mod model;
pub mod params;
pub mod quantities;
pub mod scenario;
pub mod simulation;

pub use crate::models::breathed::Breathing;
pub use catalogued::table;
pub use instance::{
    ANALYSIS_WINDOW, LungConstants, LungModel, OBSERVABLES, PEL0_INDEX, PHI_INDEX, SensParam,
};
