//! The six simulation conditions of the paper (Table *vary*): each a named override of the nominal
//! parameter table plus its published initial P_el.
//!
//! ```
//! use neolung::models::lung::scenario::Scenario;
//! use neolung::models::lung::params::ParamId;
//! let s = Scenario::from_name("low-grunt").unwrap();
//! assert_eq!(s.params().get(ParamId::Rumult), 10.0);
//! assert_eq!(s.published_pel0(), 2.015);
//! ```

use crate::models::lung::params::{ParamId, ParamSet};
use crate::models::table::ScenarioDef;
use serde::{Deserialize, Serialize};

macro_rules! scenarios {
    ($($name:literal, $label:literal, $amus:literal, $dw:literal, $rumult:literal, $pao:literal);*) => {
        /// The six scenarios as the model's table has them: (A_mus, d_w, R_u,mult, P_ao) of each, in
        /// the order of [`Scenario::ALL`].
        ///
        /// ```
        /// use neolung::models::lung::scenario::{SCENARIOS, Scenario};
        /// assert_eq!(SCENARIOS[4].name, Scenario::LowGrunt.name());
        /// ```
        pub const SCENARIOS: [ScenarioDef; 6] = [$(ScenarioDef {
            name: $name,
            label: $label,
            overrides: &[("Amus", $amus), ("dw", $dw), ("Rumult", $rumult), ("Pao", $pao)],
        }),*];
    };
}

scenarios! {
    "high-none", "high C_w, none", 1.85, 0.48, 1.0, 0.0;
    "high-grunt", "high C_w, grunting", 3.20, 0.48, 10.0, 0.0;
    "high-cpap", "high C_w, CPAP", 2.21, 0.48, 1.0, 5.0;
    "low-none", "low C_w, none", 2.78, 2.4, 1.0, 0.0;
    "low-grunt", "low C_w, grunting", 3.80, 2.4, 10.0, 0.0;
    "low-cpap", "low C_w, CPAP", 2.76, 2.4, 1.0, 5.0
}
use std::fmt;

/// One of the paper's six simulation conditions.
///
/// ```
/// use neolung::models::lung::params::ParamId;
/// use neolung::models::lung::scenario::Scenario;
/// let s = Scenario::HighCpap;
/// assert_eq!(s.params().get(ParamId::Pao), 5.0); // cmH2O
/// assert_eq!(Scenario::ALL.len(), 6);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scenario {
    /// High chest-wall compliance, no intervention.
    HighNone,
    /// High chest-wall compliance, grunting (expiratory R_u × 10).
    HighGrunt,
    /// High chest-wall compliance, CPAP (P_ao = 5 cmH2O).
    HighCpap,
    /// Low chest-wall compliance, no intervention.
    LowNone,
    /// Low chest-wall compliance, grunting.
    LowGrunt,
    /// Low chest-wall compliance, CPAP.
    LowCpap,
}

/// An unknown scenario name.
///
/// ```
/// use neolung::models::lung::scenario::{Scenario, UnknownScenario};
/// let e: UnknownScenario = Scenario::from_name("medium-none").unwrap_err();
/// assert_eq!(e.0, "medium-none");
/// assert!(e.to_string().contains("known scenarios: high-none"));
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "unknown scenario '{0}'; known scenarios: high-none high-grunt high-cpap low-none low-grunt low-cpap (or 'all')"
)]
pub struct UnknownScenario(pub String);

impl Scenario {
    /// All six, in the paper's column order.
    pub const ALL: [Scenario; 6] = [
        Scenario::HighNone,
        Scenario::HighGrunt,
        Scenario::HighCpap,
        Scenario::LowNone,
        Scenario::LowGrunt,
        Scenario::LowCpap,
    ];

    /// The CLI name, e.g. `high-none`.
    ///
    /// ```
    /// use neolung::models::lung::scenario::Scenario;
    /// assert_eq!(Scenario::LowCpap.name(), "low-cpap");
    /// assert_eq!(Scenario::LowCpap.to_string(), "low-cpap");
    /// ```
    pub fn name(self) -> &'static str {
        self.def().name
    }

    /// A readable label, e.g. `high C_w, grunting`.
    ///
    /// ```
    /// use neolung::models::lung::scenario::Scenario;
    /// assert_eq!(Scenario::HighGrunt.label(), "high C_w, grunting");
    /// ```
    pub fn label(self) -> &'static str {
        self.def().label
    }

    /// Its row of [`SCENARIOS`].
    fn def(self) -> &'static ScenarioDef {
        // `ALL` and `SCENARIOS` list the same six in the same order.
        #[allow(clippy::indexing_slicing)]
        &SCENARIOS[self as usize]
    }

    /// Looks a scenario up by name.
    ///
    /// ```
    /// use neolung::models::lung::scenario::Scenario;
    /// assert_eq!(Scenario::from_name("low-grunt").unwrap(), Scenario::LowGrunt);
    /// assert!(Scenario::from_name("mid-none").is_err());
    /// ```
    pub fn from_name(name: &str) -> Result<Scenario, UnknownScenario> {
        Scenario::ALL
            .into_iter()
            .find(|s| s.name().eq_ignore_ascii_case(name.trim()))
            .ok_or_else(|| UnknownScenario(name.to_string()))
    }

    /// Parses `NAME` or `all` into a list of scenarios.
    ///
    /// ```
    /// use neolung::models::lung::scenario::Scenario;
    /// assert_eq!(Scenario::parse_list("all").unwrap().len(), 6);
    /// assert_eq!(Scenario::parse_list("high-none,low-cpap").unwrap().len(), 2);
    /// ```
    pub fn parse_list(name: &str) -> Result<Vec<Scenario>, UnknownScenario> {
        if name.trim().eq_ignore_ascii_case("all") {
            Ok(Scenario::ALL.to_vec())
        } else {
            name.split(',').map(Scenario::from_name).collect()
        }
    }

    /// Whether the chest wall is the compliant (high C_w) one.
    ///
    /// ```
    /// use neolung::models::lung::scenario::Scenario;
    /// assert!(Scenario::HighCpap.high_compliance() && !Scenario::LowCpap.high_compliance());
    /// ```
    pub fn high_compliance(self) -> bool {
        matches!(
            self,
            Scenario::HighNone | Scenario::HighGrunt | Scenario::HighCpap
        )
    }

    /// The scenario's overrides of the nominal table: (A_mus, d_w, R_u,mult, P_ao).
    ///
    /// ```
    /// use neolung::models::lung::scenario::Scenario;
    /// let s = Scenario::LowCpap;
    /// for (id, v) in s.overrides() {
    ///     assert_eq!(s.params().get(id), v);
    /// }
    /// ```
    pub fn overrides(self) -> [(ParamId, f64); 4] {
        let mut out = [(ParamId::Amus, 0.0); 4];
        for (slot, &(name, v)) in out.iter_mut().zip(self.def().overrides) {
            // The rows name table parameters (checked by a test).
            *slot = (ParamId::from_name(name).unwrap_or(ParamId::Amus), v);
        }
        out
    }

    /// The nominal table with this scenario's overrides applied.
    ///
    /// ```
    /// use neolung::models::lung::params::ParamId;
    /// use neolung::models::lung::scenario::Scenario;
    /// let p = Scenario::HighGrunt.params();
    /// assert!(p.get(ParamId::Rumult) > 1.0); // grunting: expiratory resistance multiplied
    /// ```
    pub fn params(self) -> ParamSet {
        let mut p = ParamSet::nominal();
        for (id, v) in self.overrides() {
            // The overrides are in-domain constants; a failure here would be a table bug.
            let set = p.set(id, v);
            debug_assert!(set.is_ok());
        }
        p
    }

    /// The published initial elastic recoil pressure P_el(0) (cmH2O).
    ///
    /// ```
    /// use neolung::models::lung::scenario::Scenario;
    /// assert!(Scenario::ALL.iter().all(|s| s.published_pel0() > 0.0));
    /// ```
    pub fn published_pel0(self) -> f64 {
        if self.high_compliance() { 0.954 } else { 2.015 }
    }
}

impl fmt::Display for Scenario {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for s in Scenario::ALL {
            assert_eq!(Scenario::from_name(s.name()).unwrap(), s);
        }
        assert!(Scenario::from_name("medium-none").is_err());
        for (s, def) in Scenario::ALL.iter().zip(&SCENARIOS) {
            assert_eq!(s.overrides().len(), def.overrides.len());
            for ((id, v), (name, w)) in s.overrides().iter().zip(def.overrides) {
                assert_eq!((id.name(), v), (*name, w));
            }
        }
        assert_eq!(Scenario::parse_list("all").unwrap().len(), 6);
        assert_eq!(
            Scenario::parse_list("high-none,low-cpap").unwrap(),
            vec![Scenario::HighNone, Scenario::LowCpap]
        );
    }
}
