//! Parameter tables and scenarios, the form every model's table takes: each parameter named
//! once with its symbol, unit, nominal value, role and domain ([`ParamInfo`]); a scenario is a
//! name and the values it overrides ([`ScenarioDef`]); [`Table`] checks names, domains and
//! `NAME=VALUE` assignments for any model built from such a table.
//!
//! ```
//! use neolung::models::table::{Domain, ParamInfo, Role, ScenarioDef, Table};
//! const ROWS: [ParamInfo; 2] = [
//!     ParamInfo { name: "R", symbol: "R", unit: "cmH2O·s/L", nominal: 20.0, role: Role::Analysed,
//!                 domain: Domain::Positive, to_model: 1e-3, description: "a resistance" },
//!     ParamInfo { name: "Pao", symbol: "P_ao", unit: "cmH2O", nominal: 0.0, role: Role::Condition,
//!                 domain: Domain::Any, to_model: 1.0, description: "CPAP" },
//! ];
//! const SCENARIOS: [ScenarioDef; 1] =
//!     [ScenarioDef { name: "cpap5", label: "CPAP 5", overrides: &[("Pao", 5.0)] }];
//! let table = Table::new(&ROWS, &SCENARIOS);
//! let mut v = table.scenario_values("cpap5").unwrap();
//! assert_eq!(v, [20.0, 5.0]);
//! table.assign(&mut v, "R=30").unwrap();
//! assert!(table.assign(&mut v, "R=-1").unwrap_err().to_string().contains("a value > 0"));
//! ```

use crate::model::ModelError;
use serde::Serialize;

/// What the analysis does with a parameter.
///
/// ```
/// use neolung::models::lung::params::{ParamId, Role};
/// assert_eq!(ParamId::Amus.info().role, Role::Analysed);
/// assert_eq!(ParamId::TLC.info().role, Role::Fixed);
/// assert_eq!(ParamId::Pao.info().role, Role::Condition);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// Part of μ_fix: never perturbed by the analysis (may still be set by the user).
    Fixed,
    /// Analysed by sensitivity and subset selection (the lung's μ_inc, a model's `all`).
    Analysed,
    /// A scenario condition (the airway-opening pressure), fixed per scenario.
    Condition,
}

/// The admissible values of a parameter.
///
/// ```
/// use neolung::models::lung::params::{Domain, ParamId};
/// assert_eq!(ParamId::Ks.info().domain, Domain::Negative);
/// assert!(Domain::Negative.contains(-15.0) && !Domain::Negative.contains(0.0));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Domain {
    /// Strictly positive.
    Positive,
    /// Zero or positive.
    NonNegative,
    /// Strictly negative.
    Negative,
    /// Strictly between 0 and 1.
    OpenUnit,
    /// Between 0 and 1, both included.
    UnitInterval,
    /// Any finite value.
    Any,
}

impl Domain {
    /// Whether `v` lies in the domain (always false for non-finite `v`).
    ///
    /// ```
    /// use neolung::models::lung::params::Domain;
    /// assert!(Domain::OpenUnit.contains(0.5) && !Domain::OpenUnit.contains(1.0));
    /// assert!(!Domain::Any.contains(f64::NAN));
    /// ```
    pub fn contains(self, v: f64) -> bool {
        v.is_finite()
            && match self {
                Domain::Positive => v > 0.0,
                Domain::NonNegative => v >= 0.0,
                Domain::Negative => v < 0.0,
                Domain::OpenUnit => v > 0.0 && v < 1.0,
                Domain::UnitInterval => (0.0..=1.0).contains(&v),
                Domain::Any => true,
            }
    }

    /// A human description, for error messages.
    ///
    /// ```
    /// use neolung::models::lung::params::Domain;
    /// assert_eq!(Domain::Positive.describe(), "a value > 0");
    /// ```
    pub fn describe(self) -> &'static str {
        match self {
            Domain::Positive => "a value > 0",
            Domain::NonNegative => "a value >= 0",
            Domain::Negative => "a value < 0",
            Domain::OpenUnit => "a value strictly between 0 and 1",
            Domain::UnitInterval => "a value in [0, 1]",
            Domain::Any => "any finite value",
        }
    }
}

/// Static description of one parameter (a row of the table).
///
/// ```
/// use neolung::models::lung::params::ParamId;
/// let row = ParamId::Rum.info();
/// assert_eq!((row.name, row.symbol, row.unit), ("Rum", "R_u,m", "cmH2O·s/L"));
/// assert_eq!(row.nominal * row.to_model, 0.02); // cmH2O·s/ml in the model
/// ```
#[derive(Clone, Copy, Debug)]
pub struct ParamInfo {
    /// ASCII name used by the CLI and every output.
    pub name: &'static str,
    /// The paper's symbol (LaTeX-free, Unicode).
    pub symbol: &'static str,
    /// Unit as the paper prints it (the lung's K_u corrected, see MODEL.md).
    pub unit: &'static str,
    /// Nominal value in the paper's units (scenario-specific ones: the first scenario's).
    pub nominal: f64,
    /// Role in the analysis.
    pub role: Role,
    /// Admissible values.
    pub domain: Domain,
    /// Factor from the paper's unit to the model's (ml, s, cmH2O).
    pub to_model: f64,
    /// What the parameter means.
    pub description: &'static str,
}

/// A named scenario: the values it overrides in the table's nominal ones.
///
/// ```
/// use neolung::models::table::ScenarioDef;
/// let s = ScenarioDef { name: "cpap8", label: "CPAP 8", overrides: &[("Pao", 8.0)] };
/// assert_eq!(s.overrides[0], ("Pao", 8.0));
/// ```
#[derive(Clone, Copy, Debug)]
pub struct ScenarioDef {
    /// The name the command line takes.
    pub name: &'static str,
    /// A short description.
    pub label: &'static str,
    /// `(parameter, value)` in the paper's units, applied to the nominal table in order.
    pub overrides: &'static [(&'static str, f64)],
}

/// A model's parameter table and scenarios, with the checks every model needs: names, domains,
/// assignments and lists.
///
/// ```
/// use neolung::models::foster;
/// let t = foster::table();
/// assert_eq!(t.index("dF").unwrap(), 1);
/// assert!(t.index("beta").unwrap_err().to_string().contains("no parameter named 'beta'"));
/// ```
#[derive(Clone, Copy, Debug)]
pub struct Table {
    rows: &'static [ParamInfo],
    scenarios: &'static [ScenarioDef],
    derived: &'static [Derived],
}

/// A quantity a model derives from its table and that cannot be set: name, symbol, unit and
/// formula (the lung's VC, f, T, V_0, α).
///
/// ```
/// let (name, _, unit, formula) = neolung::models::lung::table().derived()[0];
/// assert_eq!((name, unit, formula), ("VC", "ml", "TLC − RV"));
/// ```
pub type Derived = (&'static str, &'static str, &'static str, &'static str);

impl Table {
    /// The table of `rows` with its `scenarios`.
    ///
    /// ```
    /// use neolung::models::taa;
    /// assert_eq!(taa::table().rows().len(), 29);
    /// ```
    pub const fn new(rows: &'static [ParamInfo], scenarios: &'static [ScenarioDef]) -> Table {
        Table {
            rows,
            scenarios,
            derived: &[],
        }
    }

    /// The same table with the quantities its model derives (named when one is given as a
    /// parameter).
    ///
    /// ```
    /// let t = neolung::models::lung::table();
    /// assert_eq!(t.derived()[0].0, "VC");
    /// assert!(t.index("V0").unwrap_err().to_string().contains("is derived"));
    /// ```
    pub const fn with_derived(self, derived: &'static [Derived]) -> Table {
        Table { derived, ..self }
    }

    /// The derived quantities (none for most models).
    ///
    /// ```
    /// use neolung::models::foster;
    /// assert!(foster::table().derived().is_empty());
    /// ```
    pub fn derived(&self) -> &'static [Derived] {
        self.derived
    }

    /// The rows, in parameter-vector order.
    ///
    /// ```
    /// use neolung::models::foster;
    /// assert_eq!(foster::table().rows()[0].name, "cF");
    /// ```
    pub fn rows(&self) -> &'static [ParamInfo] {
        self.rows
    }

    /// The scenarios.
    ///
    /// ```
    /// use neolung::models::foster;
    /// assert_eq!(foster::table().scenarios().len(), 10);
    /// ```
    pub fn scenarios(&self) -> &'static [ScenarioDef] {
        self.scenarios
    }

    /// The parameter names.
    ///
    /// ```
    /// use neolung::models::foster;
    /// assert_eq!(foster::table().names().len(), 23);
    /// ```
    pub fn names(&self) -> Vec<String> {
        self.rows.iter().map(|r| r.name.to_string()).collect()
    }

    /// The position of parameter `name` (case-insensitive).
    ///
    /// ```
    /// use neolung::models::taa;
    /// assert_eq!(taa::table().index("popn").unwrap(), 2);
    /// ```
    pub fn index(&self, name: &str) -> Result<usize, ModelError> {
        let name = name.trim();
        self.rows
            .iter()
            .position(|r| r.name.eq_ignore_ascii_case(name))
            .ok_or_else(|| self.unknown(name))
    }

    /// Why `name` is not a parameter: derived from others, or unknown.
    fn unknown(&self, name: &str) -> ModelError {
        match self.derived.iter().find(|d| d.0.eq_ignore_ascii_case(name)) {
            Some((n, _, _, formula)) => ModelError::Domain(format!(
                "'{n}' is derived ({formula}) and cannot be set; set the parameters it is \
                 derived from"
            )),
            None => ModelError::UnknownParameter {
                name: name.to_string(),
                known: self.names().join(" "),
            },
        }
    }

    /// Parameter `name` as a box may vary it: its table spelling and its domain
    /// (a resolver for [`bounds`](super::bounds)).
    ///
    /// ```
    /// use neolung::models::table::Domain;
    /// use neolung::models::taa;
    /// assert_eq!(taa::table().bound_param("amus").unwrap(), ("Amus".to_string(), Domain::NonNegative));
    /// ```
    pub fn bound_param(&self, name: &str) -> Result<(String, Domain), super::bounds::ParamRefused> {
        let i = self.index(name)?;
        let row = self.rows.get(i).ok_or_else(|| self.unknown(name))?;
        Ok((row.name.to_string(), row.domain))
    }

    /// The positions of the analysed parameters, in table order.
    ///
    /// ```
    /// use neolung::models::foster;
    /// assert_eq!(foster::table().analysed().len(), 22);
    /// ```
    pub fn analysed(&self) -> Vec<usize> {
        (self.rows.iter().enumerate())
            .filter(|(_, r)| r.role == Role::Analysed)
            .map(|(i, _)| i)
            .collect()
    }

    /// The nominal values.
    ///
    /// ```
    /// use neolung::models::foster;
    /// assert_eq!(foster::table().nominal()[2], 0.07); // k of the treated lung
    /// ```
    pub fn nominal(&self) -> Vec<f64> {
        self.rows.iter().map(|r| r.nominal).collect()
    }

    /// A scenario by name (case-insensitive), or an error listing the known ones.
    ///
    /// ```
    /// use neolung::models::taa;
    /// assert_eq!(taa::table().scenario("preterm").unwrap().name, "preterm");
    /// assert!(taa::table().scenario("x").unwrap_err().to_string().contains("baseline"));
    /// ```
    pub fn scenario(&self, name: &str) -> Result<&'static ScenarioDef, ModelError> {
        let name = name.trim();
        self.scenarios
            .iter()
            .find(|s| s.name.eq_ignore_ascii_case(name))
            .ok_or_else(|| {
                let known: Vec<&str> = self.scenarios.iter().map(|s| s.name).collect();
                ModelError::Domain(format!(
                    "unknown scenario '{name}'; known scenarios: {}",
                    known.join(" ")
                ))
            })
    }

    /// `all` or a comma-separated list of scenarios.
    ///
    /// ```
    /// use neolung::models::foster;
    /// assert_eq!(foster::table().scenario_list("all").unwrap().len(), 10);
    /// assert_eq!(foster::table().scenario_list("treated-cpap0,deficient-cpap8").unwrap().len(), 2);
    /// let e = foster::table().scenario_list("treated-cpap9").unwrap_err().to_string();
    /// assert!(e.starts_with("unknown scenario 'treated-cpap9'") && e.ends_with("(or 'all')"));
    /// ```
    pub fn scenario_list(&self, list: &str) -> Result<Vec<&'static ScenarioDef>, ModelError> {
        if list.trim().eq_ignore_ascii_case("all") {
            return Ok(self.scenarios.iter().collect());
        }
        let out = (list.split(',').filter(|s| !s.trim().is_empty()))
            .map(|s| self.scenario(s))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| ModelError::Domain(format!("{e} (or 'all')")))?;
        if out.is_empty() {
            return Err(ModelError::Domain("no scenario named".into()));
        }
        Ok(out)
    }

    /// A scenario's parameter values: the nominal table with its overrides.
    ///
    /// ```
    /// use neolung::models::foster;
    /// let t = foster::table();
    /// let v = t.scenario_values("deficient-cpap4").unwrap();
    /// assert_eq!((v[t.index("cF").unwrap()], v[t.index("Pao").unwrap()]), (8.0, 4.0));
    /// ```
    pub fn scenario_values(&self, name: &str) -> Result<Vec<f64>, ModelError> {
        let s = self.scenario(name)?;
        let mut v = self.nominal();
        for &(param, value) in s.overrides {
            let i = self.index(param)?;
            if let Some(slot) = v.get_mut(i) {
                *slot = value;
            }
        }
        Ok(v)
    }

    /// Checks every value against its parameter's domain, naming the first outside it.
    ///
    /// ```
    /// use neolung::models::foster;
    /// let t = foster::table();
    /// let mut v = t.nominal();
    /// assert!(t.check(&v).is_ok());
    /// v[1] = 0.0; // d_F must be > 0
    /// assert_eq!(t.check(&v).unwrap_err().to_string(), "parameter dF = 0: needs a value > 0");
    /// ```
    pub fn check(&self, values: &[f64]) -> Result<(), ModelError> {
        if values.len() != self.rows.len() {
            return Err(ModelError::ParameterCount {
                expected: self.rows.len(),
                got: values.len(),
            });
        }
        for (r, &v) in self.rows.iter().zip(values) {
            if !r.domain.contains(v) {
                return Err(ModelError::Parameter {
                    name: r.name.to_string(),
                    value: v,
                    reason: format!("needs {}", r.domain.describe()),
                });
            }
        }
        Ok(())
    }

    /// Applies `NAME=VALUE` to `values` after checking the name and the value's domain;
    /// returns the position set.
    ///
    /// ```
    /// use neolung::models::taa;
    /// let t = taa::table();
    /// let mut v = t.nominal();
    /// assert_eq!(t.assign(&mut v, "Pfrac=0.3").unwrap(), t.index("Pfrac").unwrap());
    /// assert!(t.assign(&mut v, "Pfrac=1.5").unwrap_err().to_string().contains("[0, 1]"));
    /// assert!(t.assign(&mut v, "Pfrac").is_err()); // no value
    /// ```
    pub fn assign(&self, values: &mut [f64], assignment: &str) -> Result<usize, ModelError> {
        let (name, text) = assignment.split_once('=').ok_or_else(|| {
            ModelError::Domain(format!("expected NAME=VALUE, got '{assignment}'"))
        })?;
        let value: f64 = text.trim().parse().map_err(|_| {
            ModelError::Domain(format!(
                "value '{}' for {} is not a number",
                text.trim(),
                name.trim()
            ))
        })?;
        self.set(values, name, value)
    }

    /// Sets parameter `name` of `values` to `value` after checking the name and the value's
    /// domain; returns the position set.
    ///
    /// ```
    /// use neolung::models::foster;
    /// let t = foster::table();
    /// let mut v = t.nominal();
    /// let i = t.set(&mut v, "k", 0.08).unwrap();
    /// assert_eq!(v[i], 0.08);
    /// assert!(t.set(&mut v, "TLC", -1.0).is_err());
    /// ```
    pub fn set(&self, values: &mut [f64], name: &str, value: f64) -> Result<usize, ModelError> {
        let i = self.index(name)?;
        let row = self.rows.get(i).ok_or(ModelError::ParameterCount {
            expected: self.rows.len(),
            got: i,
        })?;
        if !row.domain.contains(value) {
            return Err(ModelError::Parameter {
                name: row.name.to_string(),
                value,
                reason: format!("needs {}", row.domain.describe()),
            });
        }
        let got = values.len();
        let slot = values.get_mut(i).ok_or(ModelError::ParameterCount {
            expected: self.rows.len(),
            got,
        })?;
        *slot = value;
        Ok(i)
    }

    /// `all` (the analysed parameters) or a comma-separated list of parameter names, none
    /// twice; positions in the table.
    ///
    /// ```
    /// use neolung::models::taa;
    /// let t = taa::table();
    /// assert_eq!(t.parse_list("all").unwrap().len(), 28);
    /// assert_eq!(t.parse_list("k,Rrc").unwrap().len(), 2);
    /// assert!(t.parse_list("k,k").is_err());
    /// ```
    pub fn parse_list(&self, list: &str) -> Result<Vec<usize>, ModelError> {
        if list.trim().eq_ignore_ascii_case("all") {
            return Ok(self.analysed());
        }
        let mut out = Vec::new();
        for name in list.split(',').filter(|s| !s.trim().is_empty()) {
            let i = self.index(name)?;
            if out.contains(&i) {
                return Err(ModelError::Domain(format!(
                    "parameter {} is listed twice",
                    name.trim()
                )));
            }
            out.push(i);
        }
        if out.is_empty() {
            return Err(ModelError::Domain("the list names no parameters".into()));
        }
        Ok(out)
    }
}
