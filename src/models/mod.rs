//! The models built on the engine, each in its own module with its parameter table, scenarios,
//! equations, initial state and quantities of interest, and the physiology they share written
//! once ([`physiology`]):
//!
//! | model | module | states | what it is |
//! | --- | --- | --- | --- |
//! | `lung` | [`lung`] | 4 | the seed paper's infant lung (Ellwein Fix et al.), six scenarios |
//! | `foster` | [`foster`] | 4 | the follow-up paper's treated/deficient lung under CPAP 0–8 |
//! | `taa` | [`taa`] | 5 | thoraco-abdominal asynchrony: rib cage, abdomen, phase angle |
//!
//! [`table`] gives every model's parameter table and scenarios one form, [`breaths`] the
//! per-breath quantities, [`balance`] the static balance every solve starts from, [`bounds`] a
//! screening's box checked once for every model and front,
//! [`catalogue`] what the command line needs to run a model by name.
//!
//! ```
//! use neolung::models::lung::scenario::Scenario;
//! assert_eq!(Scenario::ALL.len(), 6);
//! ```

pub mod analysis;
pub mod balance;
pub mod bounds;
pub mod breathed;
pub mod breaths;
pub mod catalogue;
pub mod conditions;
pub mod design;
pub mod foster;
pub mod lung;
pub mod physiology;
pub mod problem;
pub mod recording;
pub mod study;
pub mod taa;
pub mod table;
#[cfg(test)]
mod test_support;
