//! The follow-up paper's model (Foster & Ellwein Fix, "Practical parameter identifiability in
//! the extremely preterm infant"): the seed lung with the recruitment F_rec =
//! 1/(1 + e^{−(P_el − c_F)/d_F}) (no α, β or γ) and no expiratory multiplier of R_u, for a
//! surfactant-*treated* and a *deficient* lung under CPAP 0–8 cmH2O.
//!
//! The circuit is the seed's ([`lung::model`](crate::models::lung::model)), written once: this
//! module gives it its own table (22 analysed parameters and P_ao), its ten scenarios and its
//! initial state, P_el(0) at the exact static balance (in every scalar, so ∂P_el(0)/∂μ is
//! exact).
//!
//! ```
//! use neolung::model::{ParametricModel, solve};
//! use neolung::models::foster::Foster;
//! use neolung::ode::Options;
//! let m = Foster::scenario("deficient-cpap4").unwrap();
//! assert_eq!(m.parameter_names().len(), 23);
//! let sol = solve(&m, &m.parameter_values(), &[0.5, 1.0], &Options::default()).unwrap();
//! assert!(sol.observables[0][0] > 0.0); // inspiring at t = 0.5 s
//! ```

use crate::model::{ModelError, ParametricModel};
use crate::models::breathed::Driven;
use crate::models::lung::model::{self as circuit, FrcError, ModelParams, N_STATES, VC_INITIAL_ML};
use crate::models::lung::params::{N_PARAMS, PARAMS, ParamId};
use crate::models::table::{ParamInfo, Role, ScenarioDef, Table};
use crate::ode::{RhsError, Side, TimeTerms};
use crate::scalar::Scalar;

/// The table's parameters in order: the seed's rows (symbol, unit, domain, conversion), the
/// treated lung's values, all analysed but P_ao.
const IDS: [ParamId; 23] = [
    ParamId::cF,
    ParamId::dF,
    ParamId::k,
    ParamId::TLC,
    ParamId::RV,
    ParamId::RR,
    ParamId::nu,
    ParamId::cw,
    ParamId::dw,
    ParamId::Amus,
    ParamId::Rum,
    ParamId::Ku,
    ParamId::Kc,
    ParamId::Rsm,
    ParamId::Rsd,
    ParamId::Ks,
    ParamId::Iu,
    ParamId::cc,
    ParamId::dc,
    ParamId::Vcmax,
    ParamId::Cve,
    ParamId::Rve,
    ParamId::Pao,
];

/// The seed's row of `id`, analysed unless it is a condition.
// `id as usize` < N_PARAMS: ParamId indexes PARAMS.
#[allow(clippy::indexing_slicing)]
const fn row(id: ParamId) -> ParamInfo {
    let mut r = PARAMS[id as usize];
    if !matches!(r.role, Role::Condition) {
        r.role = Role::Analysed;
    }
    r
}

/// The parameter table (the treated lung's values are the nominal ones).
// Evaluated at compile time: an index out of range would not compile.
#[allow(clippy::indexing_slicing)]
pub const ROWS: [ParamInfo; 23] = {
    let mut rows = [row(ParamId::Pao); 23];
    let mut i = 0;
    while i < 23 {
        rows[i] = row(IDS[i]);
        i += 1;
    }
    rows
};

const TREATED: [(&str, f64); 4] = [("cF", 0.1), ("dF", 0.4), ("k", 0.07), ("TLC", 63.0)];
const DEFICIENT: [(&str, f64); 4] = [("cF", 8.0), ("dF", 3.0), ("k", 0.04), ("TLC", 53.0)];

macro_rules! scenarios {
    ($($name:literal, $label:literal, $lung:ident, $pao:literal);* $(;)?) => {
        /// The ten scenarios: each lung under CPAP 0, 2, 4, 6 and 8 cmH2O.
        pub const SCENARIOS: [ScenarioDef; 10] = [$(ScenarioDef {
            name: $name,
            label: $label,
            overrides: &[$lung[0], $lung[1], $lung[2], $lung[3], ("Pao", $pao)],
        }),*];
    };
}

scenarios! {
    "treated-cpap0", "treated lung, no CPAP", TREATED, 0.0;
    "treated-cpap2", "treated lung, CPAP 2", TREATED, 2.0;
    "treated-cpap4", "treated lung, CPAP 4", TREATED, 4.0;
    "treated-cpap6", "treated lung, CPAP 6", TREATED, 6.0;
    "treated-cpap8", "treated lung, CPAP 8", TREATED, 8.0;
    "deficient-cpap0", "surfactant-deficient lung, no CPAP", DEFICIENT, 0.0;
    "deficient-cpap2", "surfactant-deficient lung, CPAP 2", DEFICIENT, 2.0;
    "deficient-cpap4", "surfactant-deficient lung, CPAP 4", DEFICIENT, 4.0;
    "deficient-cpap6", "surfactant-deficient lung, CPAP 6", DEFICIENT, 6.0;
    "deficient-cpap8", "surfactant-deficient lung, CPAP 8", DEFICIENT, 8.0;
}

/// The model's table and scenarios.
///
/// ```
/// use neolung::models::foster;
/// assert_eq!(foster::table().analysed().len(), 22);
/// ```
pub fn table() -> Table {
    Table::new(&ROWS, &SCENARIOS)
}

/// The model at one parameter vector (the table's 23 values, the paper's units), observing
/// V̇ and P_pl (and V_A with [`with_volume`](Foster::with_volume)).
///
/// ```
/// use neolung::models::foster::Foster;
/// use neolung::model::ParametricModel;
/// let m = Foster::scenario("treated-cpap0").unwrap();
/// assert_eq!(m.observable_names(), ["Vdot", "Ppl"]);
/// assert!(Foster::new(vec![1.0; 3]).is_err()); // 3 values for 23 parameters
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Foster {
    values: Vec<f64>,
    volume: bool,
    /// Whether V_A − FRC is observed, as `volume`.
    relative_volume: bool,
    /// A fixed P_el(0) (cmH2O) in place of the static balance's.
    initial_pel: Option<f64>,
}

/// The constants: the seed circuit's (with α = 0, γ = 1 and no multiplier) and P_el(0).
///
/// ```
/// use neolung::model::ParametricModel;
/// use neolung::models::foster::Foster;
/// let m = Foster::scenario("treated-cpap0").unwrap();
/// let c = m.constants(&m.parameter_values()).unwrap();
/// assert_eq!((c.circuit.alpha, c.circuit.gamma), (0.0, 1.0)); // F_rec the plain sigmoid
/// assert!((c.pel0 - m.balance().unwrap().0).abs() < 1e-12);
/// ```
#[derive(Clone, Debug)]
pub struct FosterConstants<D> {
    /// The circuit's constants in model units.
    pub circuit: ModelParams<D>,
    /// The initial P_el, the static balance's (cmH2O).
    pub pel0: D,
    /// FRC, V_A at the static balance (ml), where V_A − FRC is observed (else 0).
    pub frc: D,
}

impl Foster {
    /// The model at `values` (checked against the table's domains and TLC > RV).
    ///
    /// ```
    /// use neolung::models::foster::{Foster, table};
    /// let mut v = table().nominal();
    /// v[3] = 20.0; // TLC below RV
    /// assert!(Foster::new(v).unwrap_err().to_string().contains("TLC"));
    /// ```
    pub fn new(values: Vec<f64>) -> Result<Foster, ModelError> {
        check(&values)?;
        Ok(Foster {
            values,
            volume: false,
            relative_volume: false,
            initial_pel: None,
        })
    }

    /// A named scenario at its own values.
    ///
    /// ```
    /// use neolung::models::foster::Foster;
    /// assert!(Foster::scenario("treated-cpap8").is_ok());
    /// assert!(Foster::scenario("treated-cpap3").is_err());
    /// ```
    pub fn scenario(name: &str) -> Result<Foster, ModelError> {
        Foster::new(table().scenario_values(name)?)
    }

    /// The same model observing V_A (ml) too, as `VA`.
    ///
    /// ```
    /// use neolung::models::foster::Foster;
    /// use neolung::model::ParametricModel;
    /// let m = Foster::scenario("treated-cpap0").unwrap().with_volume();
    /// assert_eq!(m.observable_names(), ["Vdot", "Ppl", "VA"]);
    /// ```
    pub fn with_volume(self) -> Foster {
        Foster {
            volume: true,
            ..self
        }
    }

    /// The same model starting at its static balance (the default).
    ///
    /// ```
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::foster::Foster;
    /// let m = Foster::scenario("treated-cpap0").unwrap().with_initial_pel(Some(2.0)).unwrap();
    /// assert_eq!(m.without_initial_pel().initial_pel(), None);
    /// ```
    pub fn without_initial_pel(self) -> Foster {
        Foster {
            initial_pel: None,
            ..self
        }
    }

    /// The table values.
    ///
    /// ```
    /// use neolung::models::foster::Foster;
    /// assert_eq!(Foster::scenario("deficient-cpap0").unwrap().values()[0], 8.0);
    /// ```
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// The static balance at this model's values: P_el and FRC = V_A there (ml).
    ///
    /// ```
    /// use neolung::models::foster::Foster;
    /// let (pel, frc) = Foster::scenario("treated-cpap0").unwrap().balance().unwrap();
    /// assert!(pel > 0.0 && frc > 23.0);
    /// ```
    pub fn balance(&self) -> Result<(f64, f64), ModelError> {
        let c = circuit_constants::<f64>(&self.values);
        let f = circuit::frc(&c).map_err(frc_error)?;
        Ok((f.pel, f.frc_ml))
    }
}

fn frc_error(e: FrcError) -> ModelError {
    ModelError::cause(e)
}

/// The table's domains and TLC > RV.
fn check(values: &[f64]) -> Result<(), ModelError> {
    table().check(values)?;
    let at = |id| values.get(IDS.iter().position(|&i| i == id).unwrap_or(0));
    if let (Some(tlc), Some(rv)) = (at(ParamId::TLC), at(ParamId::RV))
        && tlc <= rv
    {
        return Err(ModelError::Domain(format!(
            "inconsistent parameters: TLC = {tlc} ml must exceed RV = {rv} ml"
        )));
    }
    Ok(())
}

/// The seed circuit's constants of a parameter vector: F_rec the plain sigmoid (α = 0, γ = 1,
/// exactly and without derivative parts), R_u without multiplier.
fn circuit_constants<D: Scalar>(p: &[D]) -> ModelParams<D> {
    let mut seed = [D::from(0.0); N_PARAMS];
    for (slot, id) in seed.iter_mut().zip(ParamId::ALL) {
        *slot = match IDS.iter().position(|&i| i == id) {
            Some(j) => p.get(j).copied().unwrap_or(D::from(f64::NAN)),
            None if id == ParamId::Rumult || id == ParamId::gamma => D::from(1.0),
            None => D::from(0.0),
        };
    }
    let mut c = ModelParams::from_values(&seed);
    c.alpha = D::from(0.0);
    c.gamma = D::from(1.0);
    c
}

/// The static balance (P_el, FRC) in any scalar, its real parts as the f64 path computes them
/// (so a replay starts on the recorded state).
fn balance_in<D: Scalar>(c: &ModelParams<D>, real: &[f64]) -> Result<(D, D), ModelError> {
    let (pel, frc) = circuit::frc_in(c).map_err(frc_error)?;
    if D::N_DERIV == 0 {
        return Ok((pel, frc));
    }
    let (pel_re, frc_re) = circuit::frc_in(&circuit_constants::<f64>(real)).map_err(frc_error)?;
    Ok((pel.with_re(pel_re), frc.with_re(frc_re)))
}

fn rhs_error(e: circuit::DomainError) -> RhsError {
    RhsError(e.to_string())
}

impl ParametricModel<N_STATES> for Foster {
    type Constants<D: Scalar> = FosterConstants<D>;

    fn parameter_names(&self) -> Vec<String> {
        table().names()
    }

    fn parameter_values(&self) -> Vec<f64> {
        self.values.clone()
    }

    fn constants<D: Scalar>(&self, p: &[D]) -> Result<FosterConstants<D>, ModelError> {
        let real: Vec<f64> = p.iter().map(|v| v.re()).collect();
        check(&real)?;
        let c = circuit_constants(p);
        let (pel, frc) = match self.initial_pel.is_none() || self.relative_volume {
            true => balance_in(&c, &real)?,
            false => (D::from(0.0), D::from(0.0)),
        };
        let pel0 = self.initial_pel.map_or(pel, D::from);
        Ok(FosterConstants {
            circuit: c,
            pel0,
            frc: if self.relative_volume {
                frc
            } else {
                D::from(0.0)
            },
        })
    }

    fn map_constants<D: Scalar, E: Scalar>(
        c: &FosterConstants<D>,
        f: impl Fn(D) -> E,
    ) -> FosterConstants<E> {
        FosterConstants {
            circuit: c.circuit.map(&f),
            pel0: f(c.pel0),
            frc: f(c.frc),
        }
    }

    fn initial_state<D: Scalar>(&self, c: &FosterConstants<D>) -> [D; N_STATES] {
        [D::from(0.0), D::from(VC_INITIAL_ML), c.pel0, D::from(0.0)]
    }

    #[inline(always)]
    fn rhs<D: Scalar>(
        &self,
        c: &FosterConstants<D>,
        t: f64,
        y: &[D; N_STATES],
        _side: Side,
    ) -> Result<[D; N_STATES], RhsError> {
        let pmus = circuit::muscle_pressure(&c.circuit, t);
        circuit::rhs_given_pmus(&c.circuit, pmus, y, Some(false)).map_err(rhs_error)
    }

    fn time_terms(&self, c: &FosterConstants<f64>, t: f64) -> TimeTerms {
        TimeTerms::with(t, [circuit::muscle_pressure(&c.circuit, t), 0.0])
    }

    fn rhs_at(
        &self,
        c: &FosterConstants<f64>,
        terms: &TimeTerms,
        y: &[f64; N_STATES],
        _side: Side,
    ) -> Result<[f64; N_STATES], RhsError> {
        let pmus = terms.values()[0];
        circuit::rhs_given_pmus(&c.circuit, pmus, y, Some(false)).map_err(rhs_error)
    }

    fn observable_names(&self) -> Vec<String> {
        let mut names = vec!["Vdot".to_string(), "Ppl".to_string()];
        if self.volume {
            names.push("VA".into());
        }
        if self.relative_volume {
            names.push("volume".into());
        }
        names
    }

    fn observables<D: Scalar>(
        &self,
        c: &FosterConstants<D>,
        t: f64,
        y: &[D; N_STATES],
    ) -> Result<Vec<D>, ModelError> {
        let pmus = circuit::muscle_pressure(&c.circuit, t);
        self.observables_with(c, pmus, t, y)
    }
}

impl crate::models::breathed::Driven<N_STATES> for Foster {
    #[inline(always)]
    fn rhs_with<D: Scalar>(
        &self,
        c: &FosterConstants<D>,
        pmus: D,
        _t: f64,
        y: &[D; N_STATES],
        _side: Side,
    ) -> Result<[D; N_STATES], RhsError> {
        circuit::rhs_given_pmus(&c.circuit, pmus, y, Some(false)).map_err(rhs_error)
    }

    fn observables_with<D: Scalar>(
        &self,
        c: &FosterConstants<D>,
        pmus: D,
        _t: f64,
        y: &[D; N_STATES],
    ) -> Result<Vec<D>, ModelError> {
        let (_, alg) =
            circuit::evaluate_given_pmus(&c.circuit, pmus, y).map_err(ModelError::cause)?;
        let mut out = vec![y[0], alg.ppl];
        if self.volume {
            out.push(alg.va);
        }
        if self.relative_volume {
            out.push(alg.va - c.frc);
        }
        Ok(out)
    }

    fn series_with(
        &self,
        c: &FosterConstants<f64>,
        pmus: f64,
        _t: f64,
        y: &[f64; N_STATES],
    ) -> Result<Vec<f64>, ModelError> {
        circuit::series_given_pmus(&c.circuit, pmus, y).map_err(ModelError::cause)
    }
}

#[cfg(test)]
mod tests;

impl crate::models::catalogue::Catalogued<N_STATES> for Foster {
    type Screening = crate::models::catalogue::Screen<Self, N_STATES>;

    fn screening(
        &self,
        varied: &[&str],
        opts: &crate::ode::Options,
    ) -> Result<Self::Screening, crate::models::catalogue::ScreeningError> {
        crate::models::catalogue::Screen::on_screened_breath(self, varied, opts)
    }

    const NAME: &'static str = "foster";
    const STATE_NAMES: [&'static str; N_STATES] = circuit::STATE_NAMES;
    const SERIES: &'static [&'static str] =
        &["Ppl", "Pmus", "VA", "Vcw", "PA", "Pldyn", "Pcw", "Pc"];

    fn table() -> Table {
        table()
    }

    fn at(values: Vec<f64>) -> Result<Self, ModelError> {
        Foster::new(values)
    }

    fn observing_volume(self) -> Self {
        self.with_volume()
    }

    const RECORDABLE: &'static [&'static str] = &["flow", "ppl", "volume"];
    /// The lung's mechanics `identify --model foster` chooses in some scenario, shared; A_mus
    /// per condition (RR is counted, not estimated).
    const DESIGN_PARAMS: Option<(&'static [&'static str], &'static [&'static str])> =
        Some((&["cF", "dF", "k", "TLC", "nu", "Rum", "dw"], &["Amus"]));

    fn recording(self) -> Self {
        Self {
            volume: false,
            relative_volume: true,
            ..self
        }
    }

    fn with_initial_pel(self, pel: Option<f64>) -> Result<Self, ModelError> {
        Ok(Self {
            initial_pel: crate::models::catalogue::checked_initial_pel(pel)?,
            ..self
        })
    }

    fn initial_pel(&self) -> Option<f64> {
        self.initial_pel
    }

    fn series(
        &self,
        c: &FosterConstants<f64>,
        t: f64,
        y: &[f64; N_STATES],
    ) -> Result<Vec<f64>, ModelError> {
        let pmus = circuit::muscle_pressure(&c.circuit, t);
        self.series_with(c, pmus, t, y)
    }

    fn balance(&self) -> Result<(f64, f64), ModelError> {
        Foster::balance(self)
    }

    /// 0.75–1.25 × each analysed parameter's value (c_w, 0 nominal: ±0.25 cmH2O).
    fn default_box(&self) -> Vec<(&'static str, f64, f64)> {
        (ROWS.iter().zip(&self.values))
            .filter(|(r, _)| r.role == Role::Analysed)
            .map(|(r, &v)| {
                if v == 0.0 {
                    (r.name, -0.25, 0.25)
                } else {
                    let (a, b) = (0.75 * v, 1.25 * v);
                    (r.name, a.min(b), a.max(b))
                }
            })
            .collect()
    }
}
