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
//! [`catalogue`] what the command line needs to run a model by name, [`screening`] a global
//! screening's box and repeated local analysis for every model.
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
pub mod fitting;
pub mod foster;
pub mod lung;
pub mod physiology;
pub mod plausibility;
pub mod problem;
pub mod recording;
pub mod screening;
pub mod study;
pub mod taa;
pub mod table;
#[cfg(test)]
mod test_support;
pub mod verdict;
pub mod waveform_choice;

/// `$body` with `$M` and `$N` the type and state count of the model named `$model` (`lung`,
/// `foster` or `taa`, any case); `$other => $unknown` for any other name.
///
/// ```
/// use neolung::models::catalogue::Catalogued;
/// fn states(name: &str) -> Result<usize, String> {
///     neolung::for_model!(name, M, N => Ok(M::STATE_NAMES.len() + N - N), other => Err(other.to_string()))
/// }
/// assert_eq!((states("lung"), states("TAA")), (Ok(4), Ok(5)));
/// assert_eq!(states("dog"), Err("dog".to_string()));
/// ```
#[macro_export]
macro_rules! for_model {
    ($model:expr, $M:ident, $N:ident => $body:expr, $other:ident => $unknown:expr) => {
        match $model.trim().to_ascii_lowercase().as_str() {
            "lung" => {
                type $M = $crate::models::lung::LungModel;
                const $N: usize = 4;
                $body
            }
            "foster" => {
                type $M = $crate::models::foster::Foster;
                const $N: usize = 4;
                $body
            }
            "taa" => {
                type $M = $crate::models::taa::Taa;
                const $N: usize = 5;
                $body
            }
            $other => $unknown,
        }
    };
}
