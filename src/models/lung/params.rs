//! The one parameter table: every parameter of the model, named once, with the paper's symbol,
//! unit, nominal value and role.
//!
//! Users give and read values in the paper's units (Table *SSparams*). The model works in ml, s
//! and cmH2O; the conversion factor of each parameter lives in this table and nowhere else
//! ([`ParamId::to_model_units`]).
//!
//! ```
//! use neolung::models::lung::params::{ParamId, ParamSet};
//! let mut p = ParamSet::nominal();
//! assert_eq!(p.get(ParamId::Rum), 20.0); // cmH2O·s/L, as printed in the paper
//! p.set_by_name("dw", "2.4").unwrap();
//! assert!(p.set_by_name("Vcmax", "0").is_err()); // outside the physical domain
//! ```

use serde::Serialize;
use std::fmt;

pub use crate::models::table::{Domain, ParamInfo, Role};

macro_rules! param_table {
    ($( $id:ident => ($sym:expr, $unit:expr, $nom:expr, $role:ident, $dom:ident, $conv:expr, $desc:expr) ),* $(,)?) => {
        /// Identifier of a settable parameter; the discriminant indexes [`PARAMS`] and [`ParamSet`].
        ///
        /// ```
        /// use neolung::models::lung::params::{PARAMS, ParamId};
        /// let id = ParamId::dw;
        /// assert_eq!(PARAMS[id as usize].name, "dw");
        /// assert_eq!(id.to_string(), "dw");
        /// ```
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        #[allow(missing_docs, non_camel_case_types)]
        pub enum ParamId { $($id),* }

        impl ParamId {
            /// All settable parameters, in table order.
            pub const ALL: [ParamId; N_PARAMS] = [$(ParamId::$id),*];
        }

        /// Number of settable parameters.
        pub const N_PARAMS: usize = [$(stringify!($id)),*].len();

        /// The parameter table, indexed by `ParamId as usize`.
        pub const PARAMS: [ParamInfo; N_PARAMS] = [$(ParamInfo {
            name: stringify!($id),
            symbol: $sym,
            unit: $unit,
            nominal: $nom,
            role: Role::$role,
            domain: Domain::$dom,
            to_model: $conv,
            description: $desc,
        }),*];
    };
}

// Resistances and the inertance are printed per litre, C_ve in L/cmH2O and K_u in
// cmH2O·s²/L² (the paper's "cmH2O s/L" is a misprint); the model works in ml.
param_table! {
    TLC    => ("TLC", "ml", 63.0, Fixed, Positive, 1.0, "total lung capacity"),
    RV     => ("RV", "ml", 23.0, Fixed, Positive, 1.0, "residual volume"),
    RR     => ("RR", "breaths/min", 60.0, Fixed, Positive, 1.0 / 60.0, "respiratory rate (model uses f = RR/60 in Hz)"),
    nu     => ("ν", "-", 0.25, Fixed, OpenUnit, 1.0, "fraction of VC at which the chest wall is relaxed"),
    cw     => ("c_w", "cmH2O", 0.0, Fixed, Any, 1.0, "chest-wall curve offset"),
    beta   => ("β", "-", 0.01, Analysed, NonNegative, 1.0, "fractional recruitment at P_el = 0"),
    gamma  => ("γ", "-", 1.0, Analysed, Positive, 1.0, "maximum fractional recruitment"),
    k      => ("k", "1/cmH2O", 0.07, Analysed, Positive, 1.0, "lung elasticity coefficient"),
    cF     => ("c_F", "cmH2O", 0.1, Analysed, Any, 1.0, "pressure at maximal recruitment rate"),
    dF     => ("d_F", "cmH2O", 0.4, Analysed, Positive, 1.0, "slope of the recruitment sigmoid"),
    cc     => ("c_c", "cmH2O", 4.4, Analysed, Any, 1.0, "collapsible-airway transmural pressure at half volume"),
    dc     => ("d_c", "cmH2O", 4.4, Analysed, Positive, 1.0, "collapsible-airway compliance slope"),
    Kc     => ("K_c", "cmH2O·s/L", 0.1, Analysed, Positive, 1e-3, "collapsible-airway resistance coefficient"),
    Vcmax  => ("V_c,max", "ml", 2.5, Analysed, Positive, 1.0, "maximal collapsible-airway volume"),
    Rsm    => ("R_s,m", "cmH2O·s/L", 12.0, Analysed, Positive, 1e-3, "minimum small-airway resistance"),
    Rsd    => ("R_s,d", "cmH2O·s/L", 20.0, Analysed, NonNegative, 1e-3, "volume-dependent small-airway resistance"),
    Ks     => ("K_s", "-", -15.0, Analysed, Negative, 1.0, "small-airway resistance volume coefficient"),
    Iu     => ("I_u", "cmH2O·s²/L", 0.33, Analysed, Positive, 1e-3, "upper-airway inertance"),
    Cve    => ("C_ve", "L/cmH2O", 0.005, Analysed, Positive, 1e3, "viscoelastic compliance"),
    Rve    => ("R_ve", "cmH2O·s/L", 20.0, Analysed, Positive, 1e-3, "viscoelastic resistance"),
    Rum    => ("R_u,m", "cmH2O·s/L", 20.0, Analysed, Positive, 1e-3, "laminar upper-airway resistance"),
    Ku     => ("K_u", "cmH2O·s²/L²", 60.0, Analysed, NonNegative, 1e-6, "turbulent upper-airway resistance coefficient"),
    Amus   => ("A_mus", "cmH2O", 1.85, Analysed, NonNegative, 1.0, "respiratory muscle pressure amplitude"),
    dw     => ("d_w", "cmH2O", 0.48, Analysed, Positive, 1.0, "chest-wall compliance slope"),
    Rumult => ("R_u,mult", "-", 1.0, Analysed, Positive, 1.0, "expiratory multiplier of R_u (grunting)"),
    Pao    => ("P_ao", "cmH2O", 0.0, Condition, Any, 1.0, "airway-opening pressure (CPAP)"),
}

/// The 20 analysed parameters μ_inc in the paper's table order (Table *sens_rank*).
pub const MU_INC: [ParamId; 20] = [
    ParamId::gamma,
    ParamId::k,
    ParamId::Rum,
    ParamId::Amus,
    ParamId::Rumult,
    ParamId::dw,
    ParamId::Rsm,
    ParamId::Cve,
    ParamId::Vcmax,
    ParamId::Rve,
    ParamId::dF,
    ParamId::Iu,
    ParamId::cc,
    ParamId::Ks,
    ParamId::dc,
    ParamId::Ku,
    ParamId::Rsd,
    ParamId::Kc,
    ParamId::cF,
    ParamId::beta,
];

/// The paper's estimated subset μ_est, in the paper's order.
pub const MU_EST: [ParamId; 6] = [
    ParamId::gamma,
    ParamId::k,
    ParamId::Rum,
    ParamId::Rumult,
    ParamId::Amus,
    ParamId::dw,
];

/// Quantities derived from the table, never stored (listed so `neolung scenarios` can show them).
pub const DERIVED: [(&str, &str, &str, &str); 5] = [
    ("VC", "VC", "ml", "TLC − RV"),
    ("f", "f", "Hz", "RR/60"),
    ("T", "T", "s", "1/f"),
    (
        "V0",
        "V_0",
        "ml",
        "ν·VC + RV (33 ml nominal; the paper's table prints 35)",
    ),
    ("alpha", "α", "-", "((1 + e^{c_F/d_F})·β − γ)/e^{c_F/d_F}"),
];

/// An error in naming or valuing a parameter.
///
/// ```
/// use neolung::models::lung::params::{ParamError, ParamSet};
/// let mut p = ParamSet::nominal();
/// let e = p.set_by_name("Vcmax", "0").unwrap_err();
/// assert!(matches!(e, ParamError::OutOfDomain { name: "Vcmax", .. }));
/// assert_eq!(e.to_string(), "Vcmax = 0 is outside its physical domain: Vcmax needs a value > 0");
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ParamError {
    /// The name is not in the table.
    #[error("unknown parameter '{given}'; known parameters: {known}")]
    Unknown {
        /// What the user wrote.
        given: String,
        /// The table's names.
        known: String,
    },
    /// The name is a derived quantity that cannot be set.
    #[error(
        "'{given}' is derived ({formula}) and cannot be set; set the parameters it is derived from"
    )]
    Derived {
        /// What the user wrote.
        given: String,
        /// How it is derived.
        formula: &'static str,
    },
    /// The value text is not a number.
    #[error("value '{value}' for parameter {name} is not a number")]
    NotANumber {
        /// Parameter name.
        name: &'static str,
        /// The text given.
        value: String,
    },
    /// The value lies outside the parameter's physical domain.
    #[error("{name} = {value} is outside its physical domain: {name} needs {allowed}")]
    OutOfDomain {
        /// Parameter name.
        name: &'static str,
        /// The value given.
        value: f64,
        /// The admissible set.
        allowed: &'static str,
    },
    /// A combination of values is inconsistent.
    #[error("inconsistent parameters: {0}")]
    Inconsistent(String),
    /// A `NAME=VALUE` assignment without `=`.
    #[error("expected NAME=VALUE, got '{0}'")]
    BadAssignment(String),
    /// A fitted parameter that is not one of the 20 analysed.
    #[error("{0} cannot be fitted: a fitted parameter must be one of the 20 analysed")]
    NotFittable(&'static str),
    /// A parameter named twice in one list.
    #[error("parameter {0} is listed twice")]
    Repeated(&'static str),
    /// A list that names no parameter.
    #[error("the list names no parameters")]
    EmptyList,
    /// A fixed parameter where one of the analysed (or Pel0) is needed.
    #[error(
        "{0} is not one of the 20 analysed parameters (μ_inc: {1}); sensitivities are taken with respect to those or Pel0"
    )]
    NotAnalysed(&'static str, String),
    /// More parameters than one dual solve carries.
    #[error("{0} parameters given; at most {1} (the 20 analysed and Pel0)")]
    TooMany(usize, usize),
}

/// The fitted parameters a list names: each in the table, one of the 20 analysed, none twice,
/// and at least one. The one check behind `--params`, `[fit] params` and a fit's own spec.
///
/// ```
/// use neolung::models::lung::params::{fitted_list, ParamId};
/// assert_eq!(fitted_list(["k", "dw"]).unwrap(), vec![ParamId::k, ParamId::dw]);
/// assert!(fitted_list(["k", "k"]).is_err());
/// assert!(fitted_list(["TLC"]).is_err()); // fixed, not analysed
/// ```
pub fn fitted_list<'a>(
    names: impl IntoIterator<Item = &'a str>,
) -> Result<Vec<ParamId>, ParamError> {
    let mut out: Vec<ParamId> = Vec::new();
    for name in names {
        let id = ParamId::fittable(name)?;
        if out.contains(&id) {
            return Err(ParamError::Repeated(id.name()));
        }
        out.push(id);
    }
    if out.is_empty() {
        return Err(ParamError::EmptyList);
    }
    Ok(out)
}

/// The shared mechanics a breath-by-breath or joint fit of the lung fits by default: μ_est
/// without A_mus (the amplitudes are per breath).
///
/// ```
/// use neolung::models::lung::params::SHARED;
/// assert_eq!(SHARED.map(|p| p.name()), ["gamma", "k", "Rum", "Rumult", "dw"]);
/// ```
pub const SHARED: [ParamId; 5] = [
    ParamId::gamma,
    ParamId::k,
    ParamId::Rum,
    ParamId::Rumult,
    ParamId::dw,
];

impl ParamId {
    /// The positions of `ids` in the lung model's parameter vector.
    ///
    /// ```
    /// use neolung::models::lung::params::{MU_EST, ParamId};
    /// assert_eq!(ParamId::indices(&[ParamId::TLC, ParamId::RV]), [0, 1]);
    /// assert_eq!(ParamId::indices(&MU_EST).len(), 6);
    /// ```
    pub fn indices(ids: &[ParamId]) -> Vec<usize> {
        ids.iter().map(|&id| id as usize).collect()
    }

    /// The table row of this parameter.
    ///
    /// ```
    /// use neolung::models::lung::params::ParamId;
    /// assert_eq!(ParamId::TLC.info().nominal, 63.0);
    /// ```
    // `self as usize` < N_PARAMS: the enum and the table come from the same macro invocation.
    #[allow(clippy::indexing_slicing)]
    pub fn info(self) -> &'static ParamInfo {
        &PARAMS[self as usize]
    }

    /// ASCII name.
    ///
    /// ```
    /// use neolung::models::lung::params::ParamId;
    /// assert_eq!(ParamId::Rumult.name(), "Rumult");
    /// ```
    pub fn name(self) -> &'static str {
        self.info().name
    }

    /// Factor converting a value in the paper's unit to the model's unit.
    ///
    /// ```
    /// use neolung::models::lung::params::ParamId;
    /// assert_eq!(ParamId::Cve.to_model_units(), 1e3); // L/cmH2O → ml/cmH2O
    /// assert_eq!(ParamId::RR.to_model_units(), 1.0 / 60.0); // breaths/min → Hz
    /// ```
    pub fn to_model_units(self) -> f64 {
        self.info().to_model
    }

    /// Looks a parameter up by its ASCII name (case-insensitive: the 26 names stay distinct).
    ///
    /// ```
    /// use neolung::models::lung::params::ParamId;
    /// assert_eq!(ParamId::from_name("rumult").unwrap(), ParamId::Rumult);
    /// assert!(ParamId::from_name("V0").is_err()); // derived, not settable
    /// ```
    ///
    /// ```
    /// use neolung::models::lung::params::ParamId;
    /// assert_eq!(ParamId::from_name("Amus").unwrap(), ParamId::Amus);
    /// assert!(ParamId::from_name("Amuss").unwrap_err().to_string().contains("unknown"));
    /// ```
    pub fn from_name(name: &str) -> Result<ParamId, ParamError> {
        let trimmed = name.trim();
        if let Some(id) = ParamId::ALL
            .iter()
            .find(|id| id.name().eq_ignore_ascii_case(trimmed))
        {
            return Ok(*id);
        }
        if let Some((_, _, _, formula)) = DERIVED
            .iter()
            .find(|(n, ..)| n.eq_ignore_ascii_case(trimmed))
        {
            return Err(ParamError::Derived {
                given: trimmed.to_string(),
                formula,
            });
        }
        Err(ParamError::Unknown {
            given: trimmed.to_string(),
            known: ParamId::ALL.map(|p| p.name()).join(" "),
        })
    }

    /// Looks up a parameter that can be fitted: in the table and one of the 20 analysed.
    ///
    /// ```
    /// use neolung::models::lung::params::{ParamError, ParamId};
    /// assert_eq!(ParamId::fittable("Rum").unwrap(), ParamId::Rum);
    /// assert_eq!(ParamId::fittable("RV"), Err(ParamError::NotFittable("RV")));
    /// assert!(matches!(ParamId::fittable("Rumm"), Err(ParamError::Unknown { .. })));
    /// ```
    pub fn fittable(name: &str) -> Result<ParamId, ParamError> {
        let id = ParamId::from_name(name)?;
        if !id.is_analysed() {
            return Err(ParamError::NotFittable(id.name()));
        }
        Ok(id)
    }

    /// [`ParamError::OutOfDomain`] unless `value` lies in this parameter's domain.
    fn check(self, value: f64) -> Result<(), ParamError> {
        let info = self.info();
        if info.domain.contains(value) {
            return Ok(());
        }
        Err(ParamError::OutOfDomain {
            name: info.name,
            value,
            allowed: info.domain.describe(),
        })
    }

    /// Whether the parameter is one of the 20 analysed (μ_inc).
    ///
    /// ```
    /// use neolung::models::lung::params::ParamId;
    /// assert!(ParamId::Amus.is_analysed());
    /// assert!(!ParamId::TLC.is_analysed());
    /// ```
    pub fn is_analysed(self) -> bool {
        self.info().role == Role::Analysed
    }
}

impl Serialize for ParamId {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> serde::Deserialize<'de> for ParamId {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        ParamId::from_name(&name).map_err(serde::de::Error::custom)
    }
}

impl fmt::Display for ParamId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A full set of parameter values in the paper's units.
///
/// ```
/// use neolung::models::lung::params::{ParamId, ParamSet};
/// let mut p = ParamSet::nominal();
/// p.set(ParamId::Amus, 2.0).unwrap();
/// assert_eq!(p.get(ParamId::Amus), 2.0);
/// assert_ne!(p, ParamSet::nominal());
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct ParamSet {
    values: [f64; N_PARAMS],
}

impl Default for ParamSet {
    fn default() -> Self {
        Self::nominal()
    }
}

impl ParamSet {
    /// The nominal table (Table *SSparams*; scenario-specific values of the high-none case).
    ///
    /// ```
    /// use neolung::models::lung::params::{ParamId, ParamSet};
    /// let p = ParamSet::nominal();
    /// assert_eq!(p.get(ParamId::Amus), ParamId::Amus.info().nominal);
    /// assert!(p.check_consistency().is_ok());
    /// ```
    pub fn nominal() -> Self {
        ParamSet {
            values: PARAMS.map(|p| p.nominal),
        }
    }

    /// Value of one parameter, paper units.
    ///
    /// ```
    /// use neolung::models::lung::params::{ParamId, ParamSet};
    /// assert_eq!(ParamSet::nominal().get(ParamId::k), 0.07); // 1/cmH2O
    /// ```
    // `id as usize` < N_PARAMS (see `ParamId::info`).
    #[allow(clippy::indexing_slicing)]
    pub fn get(&self, id: ParamId) -> f64 {
        self.values[id as usize]
    }

    /// All values in table order, paper units.
    ///
    /// ```
    /// use neolung::models::lung::params::{N_PARAMS, ParamId, ParamSet};
    /// let p = ParamSet::nominal();
    /// assert_eq!(p.values().len(), N_PARAMS);
    /// assert_eq!(p.values()[ParamId::RV as usize], 23.0);
    /// ```
    pub fn values(&self) -> &[f64; N_PARAMS] {
        &self.values
    }

    /// Sets one parameter after checking its domain and the cross-parameter constraints.
    ///
    /// ```
    /// use neolung::models::lung::params::{ParamError, ParamId, ParamSet};
    /// let mut p = ParamSet::nominal();
    /// p.set(ParamId::Rum, 25.0).unwrap();
    /// // TLC must exceed RV: refused, and the set keeps its previous value.
    /// assert!(matches!(p.set(ParamId::RV, 70.0), Err(ParamError::Inconsistent(_))));
    /// assert_eq!(p.get(ParamId::RV), 23.0);
    /// ```
    // `id as usize` < N_PARAMS (see `ParamId::info`).
    #[allow(clippy::indexing_slicing)]
    pub fn set(&mut self, id: ParamId, value: f64) -> Result<(), ParamError> {
        id.check(value)?;
        let old = self.values[id as usize];
        self.values[id as usize] = value;
        if let Err(e) = self.check_consistency() {
            self.values[id as usize] = old;
            return Err(e);
        }
        Ok(())
    }

    /// Sets a parameter from text, as given on a command line.
    ///
    /// ```
    /// use neolung::models::lung::params::{ParamId, ParamSet};
    /// let mut p = ParamSet::nominal();
    /// p.set_by_name("dw", "1.5").unwrap();
    /// assert_eq!(p.get(ParamId::dw), 1.5);
    /// assert!(p.set_by_name("dw", "-1").is_err()); // outside its domain
    /// assert!(p.set_by_name("dw", "lots").is_err());
    /// ```
    pub fn set_by_name(&mut self, name: &str, value: &str) -> Result<ParamId, ParamError> {
        let id = ParamId::from_name(name)?;
        let v: f64 = value.trim().parse().map_err(|_| ParamError::NotANumber {
            name: id.name(),
            value: value.to_string(),
        })?;
        self.set(id, v)?;
        Ok(id)
    }

    /// Applies a `NAME=VALUE` assignment.
    ///
    /// ```
    /// use neolung::models::lung::params::{ParamId, ParamSet};
    /// let mut p = ParamSet::nominal();
    /// assert_eq!(p.apply_assignment("Amus=4").unwrap(), ParamId::Amus);
    /// assert!(p.apply_assignment("Amus").is_err());
    /// ```
    pub fn apply_assignment(&mut self, assignment: &str) -> Result<ParamId, ParamError> {
        let (name, value) = assignment
            .split_once('=')
            .ok_or_else(|| ParamError::BadAssignment(assignment.to_string()))?;
        self.set_by_name(name, value)
    }

    /// Checks the constraints that involve more than one parameter.
    ///
    /// ```
    /// use neolung::models::lung::params::ParamSet;
    /// assert!(ParamSet::nominal().check_consistency().is_ok());
    /// ```
    pub fn check_consistency(&self) -> Result<(), ParamError> {
        let tlc = self.get(ParamId::TLC);
        let rv = self.get(ParamId::RV);
        if tlc <= rv {
            return Err(ParamError::Inconsistent(format!(
                "TLC = {tlc} ml must exceed RV = {rv} ml"
            )));
        }
        Ok(())
    }

    /// A set from values in table order, each checked against its domain, then for consistency.
    ///
    /// ```
    /// use neolung::models::lung::params::{ParamId, ParamSet};
    /// let mut v = *ParamSet::nominal().values();
    /// assert_eq!(ParamSet::from_values(&v).unwrap(), ParamSet::nominal());
    /// v[ParamId::dw as usize] = -1.0;
    /// assert!(ParamSet::from_values(&v).is_err());
    /// ```
    // `id as usize` < N_PARAMS (see `ParamId::info`).
    #[allow(clippy::indexing_slicing)]
    pub fn from_values(values: &[f64; N_PARAMS]) -> Result<ParamSet, ParamError> {
        for id in ParamId::ALL {
            id.check(values[id as usize])?;
        }
        let set = ParamSet { values: *values };
        set.check_consistency()?;
        Ok(set)
    }

    /// Vital capacity VC = TLC − RV (ml), derived.
    ///
    /// ```
    /// use neolung::models::lung::params::ParamSet;
    /// assert_eq!(ParamSet::nominal().vc(), 40.0); // 63 − 23 ml
    /// ```
    pub fn vc(&self) -> f64 {
        self.get(ParamId::TLC) - self.get(ParamId::RV)
    }

    /// Relaxation volume of the chest wall V_0 = ν·VC + RV (ml), derived.
    ///
    /// ```
    /// use neolung::models::lung::params::ParamSet;
    /// assert_eq!(ParamSet::nominal().v0(), 33.0); // 0.25 · 40 + 23 ml
    /// ```
    pub fn v0(&self) -> f64 {
        self.get(ParamId::nu) * self.vc() + self.get(ParamId::RV)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_is_consistent() {
        for (i, id) in ParamId::ALL.iter().enumerate() {
            assert_eq!(*id as usize, i);
            assert!(id.info().domain.contains(id.info().nominal), "{id}");
        }
        let analysed: Vec<_> = ParamId::ALL.iter().filter(|p| p.is_analysed()).collect();
        assert_eq!(analysed.len(), 20);
        for p in MU_INC {
            assert!(p.is_analysed());
        }
        let mut sorted = MU_INC.to_vec();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted.len(), 20);
    }

    #[test]
    fn v0_is_derived_as_33_ml() {
        assert!((ParamSet::nominal().v0() - 33.0).abs() < 1e-12);
    }

    #[test]
    fn names_are_case_insensitively_distinct() {
        let mut lower: Vec<_> = PARAMS.iter().map(|p| p.name.to_lowercase()).collect();
        lower.sort();
        lower.dedup();
        assert_eq!(lower.len(), N_PARAMS);
    }

    #[test]
    fn bad_values_are_refused() {
        let mut p = ParamSet::nominal();
        assert!(matches!(
            p.set_by_name("Vcmax", "0"),
            Err(ParamError::OutOfDomain { .. })
        ));
        assert!(matches!(
            p.set_by_name("dw", "-1"),
            Err(ParamError::OutOfDomain { .. })
        ));
        assert!(matches!(
            p.set_by_name("dw", "abc"),
            Err(ParamError::NotANumber { .. })
        ));
        assert!(matches!(
            p.set_by_name("foo", "1"),
            Err(ParamError::Unknown { .. })
        ));
        assert!(matches!(
            p.set_by_name("alpha", "1"),
            Err(ParamError::Derived { .. })
        ));
        assert!(matches!(
            p.set_by_name("RV", "70"),
            Err(ParamError::Inconsistent(_))
        ));
        assert!(p.set_by_name("k", "nan").is_err());
        assert_eq!(
            p,
            ParamSet::nominal(),
            "failed sets leave the set unchanged"
        );
    }
}
