//! The thoraco-abdominal asynchrony (TAA) model (the seed paper's group, public code
//! `Preterm-Infant-Asynchrony`): the seed lung and airways with the chest wall split into rib
//! cage and abdomen. A fifth state, the rib-cage volume V_rc, moves under the costal and crural
//! parts of the diaphragm and an intercostal drive; the abdomen takes the rest of the
//! chest-wall volume. Its clinical output is the phase angle between rib cage and abdomen
//! (0° synchronous, 180° paradoxical), per breath ([`crate::models::breaths`]).
//!
//! Units are the lung model's (ml, cmH2O, s; resistances in the table per litre): the
//! authors' code works in litres, and its constants 0.008, 0.0001, 0.0048 and 0.00116 L of the
//! rib-cage and abdominal curves are 8, 0.1, 4.8 and 1.16 ml here. States are
//! `[V̇, P_el, V_c, P_ve, V_rc]`, as in the authors' code.
//!
//! ```
//! use neolung::model::{ParametricModel, solve};
//! use neolung::models::taa::Taa;
//! use neolung::ode::Options;
//! let m = Taa::scenario("baseline").unwrap();
//! assert_eq!(m.observable_names(), ["Vdot", "Ppl", "Vrc", "Vab"]);
//! let sol = solve(&m, &m.parameter_values(), &[0.5], &Options::default()).unwrap();
//! assert!(sol.observables[0][0] > 0.0); // inspiring at t = 0.5 s
//! ```

mod balance;
mod equations;
mod saved;

use crate::models::physiology::{DomainError, require};
pub use balance::{Balance, balance, balance_in};
pub use equations::{Algebraic, TaaParams, evaluate};
pub use saved::{SAVED_MORRIS, SavedEffect, saved_box};

use crate::model::{ModelError, ParametricModel};
use crate::models::table::{Domain, ParamInfo, Role, ScenarioDef, Table};
use crate::ode::{RhsError, Side, TimeTerms};
use crate::scalar::Scalar;

/// Number of states.
pub const N_STATES: usize = 5;

/// State names, in order.
pub const STATE_NAMES: [&str; N_STATES] = ["Vdot", "Pel", "Vc", "Pve", "Vrc"];

/// The initial V_c and V_rc (ml), the authors' 0.0001 L.
pub const INITIAL_VOLUME_ML: f64 = 0.1;

macro_rules! rows {
    ($($name:literal => ($sym:literal, $unit:literal, $nom:expr, $role:ident, $dom:ident, $conv:expr, $desc:literal)),* $(,)?) => {
        /// The parameter table, in parameter-vector order (the paper's units; the model's are
        /// ml, s and cmH2O).
        pub const ROWS: [ParamInfo; 29] = [$(ParamInfo {
            name: $name,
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

rows! {
    "TLC"   => ("TLC", "ml", 63.0, Analysed, Positive, 1.0, "total lung capacity"),
    "RV"    => ("RV", "ml", 23.0, Analysed, Positive, 1.0, "residual volume"),
    "popn"  => ("p_l,opn", "cmH2O", 0.1, Analysed, Any, 1.0, "pressure at the maximal recruitment rate"),
    "pran"  => ("p_l,ran", "cmH2O", 0.5, Analysed, Positive, 1.0, "slope of the recruitment sigmoid"),
    "beta"  => ("β", "-", 0.01, Analysed, NonNegative, 1.0, "fractional recruitment at P_el = 0"),
    "gamma" => ("γ", "-", 1.0, Analysed, Positive, 1.0, "maximum fractional recruitment"),
    "k"     => ("k", "1/cmH2O", 0.05, Analysed, Positive, 1.0, "lung elasticity coefficient"),
    "vrc"   => ("v_rc", "ml", 4.25, Analysed, Positive, 1.0, "rib-cage volume scale"),
    "vab"   => ("v_ab", "ml", 4.0, Analysed, Positive, 1.0, "abdominal volume scale"),
    "mrc"   => ("m_rc", "-", 0.4, Analysed, Positive, 1.0, "rib-cage stiffness multiplier (prcMult)"),
    "RR"    => ("RR", "breaths/min", 60.0, Analysed, Positive, 1.0 / 60.0, "respiratory rate (f = RR/60 Hz)"),
    "Pfrac" => ("P_frac", "-", 0.52, Analysed, UnitInterval, 1.0, "fraction of P_mus on the costal diaphragm"),
    "Apic"  => ("A_pic", "cmH2O", 1.0, Analysed, NonNegative, 1.0, "intercostal pressure amplitude"),
    "Amus"  => ("A_mus", "cmH2O", 4.4, Analysed, NonNegative, 1.0, "diaphragm pressure amplitude"),
    "Rsm"   => ("R_s,m", "cmH2O·s/L", 12.0, Analysed, Positive, 1e-3, "minimum small-airway resistance"),
    "Rsd"   => ("R_s,d", "cmH2O·s/L", 20.0, Analysed, NonNegative, 1e-3, "volume-dependent small-airway resistance"),
    "Ks"    => ("K_s", "-", -15.0, Analysed, Negative, 1.0, "small-airway resistance volume coefficient"),
    "Rum"   => ("R_u,m", "cmH2O·s/L", 20.0, Analysed, Positive, 1e-3, "laminar upper-airway resistance"),
    "Ku"    => ("K_u", "cmH2O·s²/L²", 60.0, Analysed, NonNegative, 1e-6, "turbulent upper-airway resistance coefficient"),
    "Iu"    => ("I", "cmH2O·s²/L", 0.33, Analysed, Positive, 1e-3, "upper-airway inertance"),
    "pcmax" => ("p_c,max", "cmH2O", 4.4, Analysed, Any, 1.0, "collapsible-airway transmural pressure at half volume"),
    "pcran" => ("p_c,ran", "cmH2O", 4.4, Analysed, Positive, 1.0, "collapsible-airway compliance slope"),
    "Kc"    => ("K_c", "cmH2O·s/L", 0.1, Analysed, Positive, 1e-3, "collapsible-airway resistance coefficient"),
    "Vcmax" => ("V_c,max", "ml", 2.5, Analysed, Positive, 1.0, "maximal collapsible-airway volume"),
    "Cve"   => ("C_ve", "L/cmH2O", 0.005, Analysed, Positive, 1e3, "viscoelastic compliance"),
    "Rve"   => ("R_ve", "cmH2O·s/L", 20.0, Analysed, Positive, 1e-3, "viscoelastic resistance"),
    "Rrc"   => ("R_rc", "cmH2O·s/L", 1.0, Analysed, Positive, 1e-3, "rib-cage resistance"),
    "Rab"   => ("R_ab", "cmH2O·s/L", 1.0, Analysed, Positive, 1e-3, "abdominal resistance"),
    "Pao"   => ("P_ao", "cmH2O", 0.0, Condition, Any, 1.0, "airway-opening pressure (CPAP)"),
}

const INJURED: [(&str, f64); 3] = [("popn", 15.0), ("pran", 3.0), ("beta", 0.1)];
const COMBINED: [(&str, f64); 6] = [
    INJURED[0],
    INJURED[1],
    INJURED[2],
    ("mrc", 0.08),
    ("Rsm", 120.0),
    ("Apic", 0.0),
];

/// The scenarios of the authors' `load_pars.m` (their numbers 0–9 and 11–16; 10, which
/// changes parameters breath by breath, is left out), named.
pub const SCENARIOS: [ScenarioDef; 16] = [
    ScenarioDef {
        name: "baseline",
        label: "term-like baseline",
        overrides: &[],
    },
    ScenarioDef {
        name: "high-cw",
        label: "compliant chest wall",
        overrides: &[("mrc", 0.08)],
    },
    ScenarioDef {
        name: "high-rum",
        label: "high upper-airway resistance",
        overrides: &[("Rum", 230.0)],
    },
    ScenarioDef {
        name: "high-rsm",
        label: "high small-airway resistance",
        overrides: &[("Rsm", 120.0)],
    },
    ScenarioDef {
        name: "no-apic",
        label: "no intercostal drive",
        overrides: &[("Apic", 0.0)],
    },
    ScenarioDef {
        name: "low-pfrac",
        label: "weak costal diaphragm",
        overrides: &[("Pfrac", 0.28)],
    },
    ScenarioDef {
        name: "high-rr",
        label: "fast breathing",
        overrides: &[("RR", 100.0)],
    },
    ScenarioDef {
        name: "preterm",
        label: "all of high-cw … high-rr",
        overrides: &[
            ("mrc", 0.08),
            ("Rum", 230.0),
            ("Rsm", 120.0),
            ("Apic", 0.0),
            ("Pfrac", 0.28),
            ("RR", 100.0),
        ],
    },
    ScenarioDef {
        name: "injured-low-cw",
        label: "injured lung, stiff chest wall",
        overrides: &INJURED,
    },
    ScenarioDef {
        name: "injured-high-cw",
        label: "injured lung, compliant chest wall",
        overrides: &[INJURED[0], INJURED[1], INJURED[2], ("mrc", 0.08)],
    },
    ScenarioDef {
        name: "injured-combined",
        label: "injured lung, compliant chest wall, preterm drive and airways",
        overrides: &[
            COMBINED[0],
            COMBINED[1],
            COMBINED[2],
            COMBINED[3],
            COMBINED[4],
            COMBINED[5],
            ("Pfrac", 0.28),
        ],
    },
    ScenarioDef {
        name: "ett-cpap",
        label: "injured-combined, endotracheal tube and CPAP 8",
        overrides: &[
            COMBINED[0],
            COMBINED[1],
            COMBINED[2],
            COMBINED[3],
            COMBINED[4],
            COMBINED[5],
            ("Pfrac", 0.28),
            ("Rum", 100.0),
            ("Pao", 8.0),
        ],
    },
    ScenarioDef {
        name: "nasal-cpap",
        label: "injured-combined, nasal CPAP 8",
        overrides: &[
            COMBINED[0],
            COMBINED[1],
            COMBINED[2],
            COMBINED[3],
            COMBINED[4],
            COMBINED[5],
            ("Pfrac", 0.28),
            ("Pao", 8.0),
        ],
    },
    ScenarioDef {
        name: "nasal-cpap-stiff-cw",
        label: "nasal CPAP 8, stiff chest wall",
        overrides: &[
            COMBINED[0],
            COMBINED[1],
            COMBINED[2],
            COMBINED[3],
            COMBINED[4],
            COMBINED[5],
            ("Pfrac", 0.28),
            ("Pao", 8.0),
            ("mrc", 0.4),
        ],
    },
    ScenarioDef {
        name: "nasal-cpap-stiff-cw-ia",
        label: "nasal CPAP 8, stiff chest wall, intercostal drive",
        overrides: &[
            COMBINED[0],
            COMBINED[1],
            COMBINED[2],
            COMBINED[3],
            COMBINED[4],
            COMBINED[5],
            ("Pfrac", 0.28),
            ("Pao", 8.0),
            ("mrc", 0.4),
            ("Apic", 1.0),
        ],
    },
    ScenarioDef {
        name: "nasal-cpap-stiff-cw-ia-costals",
        label: "nasal CPAP 8, stiff chest wall, intercostal drive, costal diaphragm",
        overrides: &[
            COMBINED[0],
            COMBINED[1],
            COMBINED[2],
            COMBINED[3],
            COMBINED[4],
            COMBINED[5],
            ("Pfrac", 0.28),
            ("Pao", 8.0),
            ("mrc", 0.4),
            ("Apic", 1.0),
            ("Pfrac", 0.52),
        ],
    },
];

/// The model's table and scenarios.
///
/// ```
/// use neolung::models::taa;
/// assert_eq!(taa::table().scenarios().len(), 16);
/// ```
pub fn table() -> Table {
    Table::new(&ROWS, &SCENARIOS)
}

/// The authors' Morris box (`get_bounds_AJP.m`): per parameter `(name, lower, upper)` in the
/// table's units, 0.75–1.25 × the value where none is listed.
///
/// ```
/// use neolung::models::taa;
/// let b = taa::morris_box(&taa::table().nominal());
/// assert_eq!(b.len(), 28);
/// assert_eq!(b[0], ("TLC", 0.75 * 63.0, 1.25 * 63.0));
/// assert_eq!(b[2], ("popn", 0.1, 0.5));
/// ```
pub fn morris_box(values: &[f64]) -> Vec<(&'static str, f64, f64)> {
    const LISTED: [(&str, f64, f64); 25] = [
        ("popn", 0.1, 0.5),
        ("pran", 0.5, 5.0),
        ("beta", 0.1, 1.0),
        ("gamma", 0.6, 1.0),
        ("k", 0.04, 0.1),
        ("vrc", 1.0, 10.0),
        ("vab", 1.0, 10.0),
        ("mrc", 0.04, 0.8),
        ("Pfrac", 0.2, 0.8),
        ("Apic", 0.001, 1.0),
        ("Amus", 1.0, 5.0),
        ("Rsm", 10.0, 20.0),
        ("Rsd", 10.0, 30.0),
        ("Ks", -20.0, -5.0),
        ("Rum", 10.0, 30.0),
        ("Ku", 40.0, 70.0),
        ("Iu", 0.1, 0.5),
        ("pcmax", 3.0, 5.0),
        ("pcran", 3.0, 5.0),
        ("Kc", 0.1, 0.5),
        ("Vcmax", 1.0, 4.0),
        ("Cve", 0.001, 0.01),
        ("Rve", 10.0, 40.0),
        ("Rrc", 0.1, 10.0),
        ("Rab", 0.1, 10.0),
    ];
    (ROWS.iter().zip(values))
        .filter(|(r, _)| r.role == Role::Analysed)
        .map(|(r, &v)| match LISTED.iter().find(|(n, ..)| *n == r.name) {
            Some(&(n, lo, hi)) => (n, lo, hi),
            None => {
                let (a, b) = (0.75 * v, 1.25 * v);
                (r.name, a.min(b), a.max(b))
            }
        })
        .collect()
}

/// The TAA model at one parameter vector (the table's 29 values), observing V̇, P_pl, V_rc and
/// V_ab (what a pneumotachograph, an oesophageal catheter and inductance plethysmography
/// record), and V_A with [`with_volume`](Taa::with_volume).
///
/// ```
/// use neolung::models::taa::Taa;
/// let m = Taa::scenario("preterm").unwrap();
/// assert_eq!(m.values()[10], 100.0); // RR
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Taa {
    values: Vec<f64>,
    volume: bool,
    /// Whether V_A − FRC is observed, as `volume`.
    relative_volume: bool,
    /// A fixed P_el(0) (cmH2O) in place of the static balance's.
    initial_pel: Option<f64>,
}

/// The constants: the model's in model units and the initial P_el (the static balance's).
///
/// ```
/// use neolung::model::ParametricModel;
/// use neolung::models::taa::Taa;
/// let m = Taa::scenario("baseline").unwrap();
/// let c = m.constants(&m.parameter_values()).unwrap();
/// assert_eq!(m.initial_state(&c)[1], c.pel0);
/// assert_eq!(c.model.rrc, 1e-3); // R_rc per ml
/// ```
#[derive(Clone, Debug)]
pub struct TaaConstants<D> {
    /// The constants in model units.
    pub model: TaaParams<D>,
    /// P_el(0) (cmH2O).
    pub pel0: D,
    /// FRC, V_A at the static balance (ml), where V_A − FRC is observed (else 0).
    pub frc: D,
}

impl Taa {
    /// The model at `values`, checked against the table's domains and TLC > RV.
    ///
    /// ```
    /// use neolung::models::taa::{Taa, table};
    /// let mut v = table().nominal();
    /// v[11] = 1.2; // P_frac outside [0, 1]
    /// assert!(Taa::new(v).unwrap_err().to_string().contains("Pfrac"));
    /// ```
    pub fn new(values: Vec<f64>) -> Result<Taa, ModelError> {
        check(&values)?;
        Ok(Taa {
            values,
            volume: false,
            relative_volume: false,
            initial_pel: None,
        })
    }

    /// A named scenario.
    ///
    /// ```
    /// use neolung::models::taa::Taa;
    /// assert!(Taa::scenario("nasal-cpap").is_ok());
    /// assert!(Taa::scenario("obstructed").is_err());
    /// ```
    pub fn scenario(name: &str) -> Result<Taa, ModelError> {
        Taa::new(table().scenario_values(name)?)
    }

    /// The same model observing V_A (ml) too, as `VA`.
    ///
    /// ```
    /// use neolung::models::taa::Taa;
    /// use neolung::model::ParametricModel;
    /// let m = Taa::scenario("baseline").unwrap().with_volume();
    /// assert_eq!(m.observable_names().last().unwrap(), "VA");
    /// ```
    pub fn with_volume(self) -> Taa {
        Taa {
            volume: true,
            ..self
        }
    }

    /// The same model starting at its static balance (the default).
    ///
    /// ```
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::taa::Taa;
    /// let m = Taa::scenario("baseline").unwrap().with_initial_pel(Some(2.0)).unwrap();
    /// assert_eq!(m.without_initial_pel().initial_pel(), None);
    /// ```
    pub fn without_initial_pel(self) -> Taa {
        Taa {
            initial_pel: None,
            ..self
        }
    }

    /// The table values.
    ///
    /// ```
    /// use neolung::models::taa::Taa;
    /// assert_eq!(Taa::scenario("baseline").unwrap().values().len(), 29);
    /// ```
    pub fn values(&self) -> &[f64] {
        &self.values
    }
}

/// The table's domains and TLC > RV.
fn check(values: &[f64]) -> Result<(), ModelError> {
    table().check(values)?;
    if let (Some(&tlc), Some(&rv)) = (values.first(), values.get(1))
        && tlc <= rv
    {
        return Err(ModelError::Domain(format!(
            "inconsistent parameters: TLC = {tlc} ml must exceed RV = {rv} ml"
        )));
    }
    Ok(())
}

/// P_el at the static balance in any scalar, its real part as the f64 path computes it (so a
/// replay starts on the recorded state).
fn balance_pel<D: Scalar>(model: &TaaParams<D>, real: &[f64]) -> Result<D, ModelError> {
    let domain = ModelError::cause::<balance::BalanceError>;
    let pel = balance_in(model).map_err(domain)?;
    if D::N_DERIV == 0 {
        return Ok(pel);
    }
    let re = TaaParams::<f64>::from_values(real)?;
    Ok(pel.with_re(balance_in(&re).map_err(domain)?))
}

fn rhs_error(e: crate::models::physiology::DomainError) -> RhsError {
    RhsError(e.to_string())
}

impl ParametricModel<N_STATES> for Taa {
    type Constants<D: Scalar> = TaaConstants<D>;

    fn parameter_names(&self) -> Vec<String> {
        table().names()
    }

    fn parameter_values(&self) -> Vec<f64> {
        self.values.clone()
    }

    fn constants<D: Scalar>(&self, p: &[D]) -> Result<TaaConstants<D>, ModelError> {
        let real: Vec<f64> = p.iter().map(|v| v.re()).collect();
        check(&real)?;
        let model = TaaParams::from_values(p)?;
        let pel = match (self.initial_pel, self.relative_volume) {
            (Some(v), false) => {
                let (pel0, frc) = (D::from(v), D::from(0.0));
                return Ok(TaaConstants { model, pel0, frc });
            }
            _ => balance_pel(&model, &real)?,
        };
        let frc = match self.relative_volume {
            true => model.lung(pel).0,
            false => D::from(0.0),
        };
        let pel0 = self.initial_pel.map_or(pel, D::from);
        Ok(TaaConstants { model, pel0, frc })
    }

    fn map_constants<D: Scalar, E: Scalar>(
        c: &TaaConstants<D>,
        f: impl Fn(D) -> E,
    ) -> TaaConstants<E> {
        TaaConstants {
            model: c.model.map(&f),
            pel0: f(c.pel0),
            frc: f(c.frc),
        }
    }

    fn initial_state<D: Scalar>(&self, c: &TaaConstants<D>) -> [D; N_STATES] {
        let v = D::from(INITIAL_VOLUME_ML);
        [D::from(0.0), c.pel0, v, D::from(0.0), v]
    }

    fn rhs<D: Scalar>(
        &self,
        c: &TaaConstants<D>,
        t: f64,
        y: &[D; N_STATES],
        _side: Side,
    ) -> Result<[D; N_STATES], RhsError> {
        equations::rhs(&c.model, c.model.drive(t), y).map_err(rhs_error)
    }

    fn time_terms(&self, _c: &TaaConstants<f64>, t: f64) -> TimeTerms {
        TimeTerms::new(t)
    }

    fn observable_names(&self) -> Vec<String> {
        let mut names: Vec<String> = ["Vdot", "Ppl", "Vrc", "Vab"].map(String::from).to_vec();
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
        c: &TaaConstants<D>,
        t: f64,
        y: &[D; N_STATES],
    ) -> Result<Vec<D>, ModelError> {
        let (_, a) = evaluate(&c.model, t, y).map_err(ModelError::cause)?;
        Ok(self.observed(c, y, &a))
    }
}

impl Taa {
    /// The observables of state `y` with algebraic quantities `a`.
    fn observed<D: Scalar>(
        &self,
        c: &TaaConstants<D>,
        y: &[D; N_STATES],
        a: &Algebraic<D>,
    ) -> Vec<D> {
        let mut out = vec![y[0], a.ppl, y[4], a.vab];
        if self.volume {
            out.push(a.va);
        }
        if self.relative_volume {
            out.push(a.va - c.frc);
        }
        out
    }
}

#[cfg(test)]
mod tests;

impl crate::models::catalogue::Catalogued<N_STATES> for Taa {
    type Screening = crate::models::catalogue::Screen<Self, N_STATES>;

    fn screening(
        &self,
        varied: &[&str],
        opts: &crate::ode::Options,
    ) -> Result<Self::Screening, crate::models::catalogue::ScreeningError> {
        crate::models::catalogue::Screen::on_screened_breath(self, varied, opts)
    }

    const NAME: &'static str = "taa";
    const STATE_NAMES: [&'static str; N_STATES] = STATE_NAMES;
    const SERIES: &'static [&'static str] = &[
        "Ppl", "Pmus", "Pic", "VA", "Vab", "Prc", "Pab", "Vdot_rc", "PA", "Pc",
    ];

    fn table() -> Table {
        table()
    }

    fn at(values: Vec<f64>) -> Result<Self, ModelError> {
        Taa::new(values)
    }

    fn observing_volume(self) -> Self {
        self.with_volume()
    }

    const RECORDABLE: &'static [&'static str] = &["flow", "ppl", "vrc", "vab", "volume"];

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
        c: &TaaConstants<f64>,
        t: f64,
        y: &[f64; N_STATES],
    ) -> Result<Vec<f64>, ModelError> {
        let (_, a) = evaluate(&c.model, t, y).map_err(ModelError::cause)?;
        Ok(series_of(&a))
    }

    fn balance(&self) -> Result<(f64, f64), ModelError> {
        let p = TaaParams::<f64>::from_values(&self.values)?;
        let b = balance(&p).map_err(ModelError::cause)?;
        Ok((b.pel, b.frc_ml))
    }

    /// The authors' Morris box ([`morris_box`]).
    fn default_box(&self) -> Vec<(&'static str, f64, f64)> {
        morris_box(&self.values)
    }
}

/// The [`series`](crate::models::catalogue::Catalogued::series) of algebraic quantities `a`.
fn series_of(a: &Algebraic<f64>) -> Vec<f64> {
    vec![
        a.ppl, a.pmus, a.pic, a.va, a.vab, a.prc, a.pab, a.vdot_rc, a.pa, a.pc,
    ]
}

/// The drives with the diaphragm's P_mus given: the intercostal P_ic follows it at
/// A_pic/A_mus, as the regular drive has it (both muscles answer one central drive).
fn given_drive<D: Scalar>(p: &TaaParams<D>, pmus: D) -> Result<(D, D), DomainError> {
    require(
        p.amus.re() > 0.0,
        "A_mus (cmH2O)",
        p.amus.re(),
        "A_mus > 0 to drive the intercostals at A_pic/A_mus of a breathing pattern's P_mus",
    )?;
    Ok((pmus, pmus * p.apic / p.amus))
}

/// The algebraic quantities with the diaphragm's P_mus given ([`given_drive`]).
fn algebraic_given<D: Scalar>(
    p: &TaaParams<D>,
    pmus: D,
    y: &[D; N_STATES],
) -> Result<Algebraic<D>, ModelError> {
    let domain = ModelError::cause::<DomainError>;
    let drive = given_drive(p, pmus).map_err(domain)?;
    let (_, a) = equations::evaluate_with(p, drive, y).map_err(domain)?;
    Ok(a)
}

impl crate::models::breathed::Driven<N_STATES> for Taa {
    fn rhs_with<D: Scalar>(
        &self,
        c: &TaaConstants<D>,
        pmus: D,
        _t: f64,
        y: &[D; N_STATES],
        _side: Side,
    ) -> Result<[D; N_STATES], RhsError> {
        let drive = given_drive(&c.model, pmus).map_err(rhs_error)?;
        equations::rhs(&c.model, drive, y).map_err(rhs_error)
    }

    fn observables_with<D: Scalar>(
        &self,
        c: &TaaConstants<D>,
        pmus: D,
        _t: f64,
        y: &[D; N_STATES],
    ) -> Result<Vec<D>, ModelError> {
        Ok(self.observed(c, y, &algebraic_given(&c.model, pmus, y)?))
    }

    fn series_with(
        &self,
        c: &TaaConstants<f64>,
        pmus: f64,
        _t: f64,
        y: &[f64; N_STATES],
    ) -> Result<Vec<f64>, ModelError> {
        Ok(series_of(&algebraic_given(&c.model, pmus, y)?))
    }
}
