//! What the command line and the Python package need of a model beyond the engine's
//! [`ParametricModel`]: its table and scenarios, its construction from table values, its
//! states' and series' names, its static balance and its default screening box. With it the
//! simulate, sensitivity, identify, fit and gsa commands run on any such model
//! ([`Catalogued`]); [`simulate`] and [`Screen`] are the two model-level computations they share.
//!
//! ```
//! use neolung::models::catalogue::{Catalogued, simulate};
//! use neolung::models::taa::Taa;
//! use neolung::ode::Options;
//! let m = Taa::scenario("baseline").unwrap();
//! let sim = simulate(&m, 4.0, 0.01, &Options::default()).unwrap();
//! assert_eq!(sim.breaths.len(), 4);
//! assert!(sim.breaths[3][0] > 0.0); // V_T of breath 4 (ml)
//! ```

// The indices of `simulate` are positions found in one solve's times; its states and
// observables have the same length.
#![allow(clippy::indexing_slicing)]

use super::bounds::ParamRefused;
use super::breaths::BreathQuantities;
use super::table::{Domain, Table};
use crate::gsa::model::ModelQuantities;
use crate::gsa::{PointFailure, Quantities};
use crate::model::{ModelError, Observing, ParametricModel, SolveError, solve};
use crate::ode::{Options, Stats};
use std::time::Instant;

/// A model the command line can run by name.
///
/// ```
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::foster::Foster;
/// let m = Foster::scenario("deficient-cpap8").unwrap();
/// assert_eq!((Foster::NAME, m.period()), ("foster", 1.0));
/// ```
pub trait Catalogued<const N: usize>: ParametricModel<N> + Clone + Sized {
    /// The name `--model` takes.
    ///
    /// ```
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::taa::Taa;
    /// assert_eq!(Taa::NAME, "taa");
    /// ```
    const NAME: &'static str;
    /// The state names, in state order.
    ///
    /// ```
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::taa::Taa;
    /// assert_eq!(Taa::STATE_NAMES[4], "Vrc");
    /// ```
    const STATE_NAMES: [&'static str; N];
    /// The names of [`series`](Self::series).
    ///
    /// ```
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::taa::Taa;
    /// assert!(Taa::SERIES.contains(&"Prc"));
    /// ```
    const SERIES: &'static [&'static str];

    /// The parameter table and scenarios.
    ///
    /// ```
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::taa::Taa;
    /// assert_eq!(Taa::table().scenarios().len(), 16);
    /// ```
    fn table() -> Table;
    /// The model at table values (the paper's units), checked.
    ///
    /// ```
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::taa::Taa;
    /// assert!(Taa::at(Taa::table().nominal()).is_ok());
    /// assert!(Taa::at(vec![1.0]).is_err());
    /// ```
    fn at(values: Vec<f64>) -> Result<Self, ModelError>;
    /// The same model observing V_A too (observable `VA`, for the breath quantities).
    ///
    /// ```
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::taa::Taa;
    /// use neolung::model::ParametricModel;
    /// let m = Taa::scenario("baseline").unwrap().observing_volume();
    /// assert_eq!(m.observable_names().last().unwrap(), "VA");
    /// ```
    fn observing_volume(self) -> Self;
    /// Algebraic quantities at a state, from the model's real constants, in the order of
    /// [`SERIES`](Self::SERIES).
    ///
    /// ```
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::taa::Taa;
    /// use neolung::model::ParametricModel;
    /// let m = Taa::scenario("baseline").unwrap();
    /// let c = m.constants(&m.parameter_values()).unwrap();
    /// let v = m.series(&c, 0.3, &[5.0, 2.5, 0.5, 0.0, 2.0]).unwrap();
    /// assert_eq!(v.len(), Taa::SERIES.len());
    /// ```
    fn series(
        &self,
        c: &Self::Constants<f64>,
        t: f64,
        y: &[f64; N],
    ) -> Result<Vec<f64>, ModelError>;
    /// The static balance: P_el (cmH2O) and FRC = V_A there (ml).
    ///
    /// ```
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::taa::Taa;
    /// let (pel, frc) = Taa::scenario("baseline").unwrap().balance().unwrap();
    /// assert!(pel > 0.0 && frc > 23.0);
    /// ```
    fn balance(&self) -> Result<(f64, f64), ModelError>;
    /// The model starting at P_el(0) = `pel` (cmH2O) instead of its static balance; `None`
    /// starts it at the balance again (the default).
    ///
    /// ```
    /// use neolung::model::{ParametricModel, solve};
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::foster::Foster;
    /// let m = Foster::scenario("treated-cpap0").unwrap().with_initial_pel(Some(3.0)).unwrap();
    /// let sol = solve(&m, &m.parameter_values(), &[0.0], &Default::default()).unwrap();
    /// assert_eq!(sol.states[0][2], 3.0); // P_el, the third state
    /// assert_eq!(m.initial_pel(), Some(3.0));
    /// assert!(Foster::scenario("treated-cpap0").unwrap().with_initial_pel(Some(f64::NAN)).is_err());
    /// ```
    fn with_initial_pel(self, pel: Option<f64>) -> Result<Self, ModelError>;
    /// The fixed P_el(0) (cmH2O), or `None` where the model starts at its static balance.
    ///
    /// ```
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::taa::Taa;
    /// assert_eq!(Taa::scenario("baseline").unwrap().initial_pel(), None);
    /// ```
    fn initial_pel(&self) -> Option<f64>;
    /// The signals a recording or a design can hold, by the names files give them, in the
    /// order [`recording`](Self::recording) observes them; `volume` is V_A − FRC (ml).
    ///
    /// ```
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::taa::Taa;
    /// assert_eq!(Taa::RECORDABLE, ["flow", "ppl", "vrc", "vab", "volume"]);
    /// ```
    const RECORDABLE: &'static [&'static str];
    /// The model observing exactly the [`RECORDABLE`](Self::RECORDABLE) signals, in order.
    ///
    /// ```
    /// use neolung::model::ParametricModel;
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::foster::Foster;
    /// let m = Foster::scenario("treated-cpap6").unwrap().recording();
    /// assert_eq!(m.observable_names(), ["Vdot", "Ppl", "volume"]);
    /// ```
    fn recording(self) -> Self;
    /// The model observing the recordable signals at `keep` (increasing positions in
    /// [`RECORDABLE`](Self::RECORDABLE), flow first), as a fit of a recording holding them
    /// does. Default: [`recording`](Self::recording), narrowed.
    ///
    /// ```
    /// use neolung::model::ParametricModel;
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::taa::Taa;
    /// let m = Taa::scenario("baseline").unwrap().observing(&[0, 2, 3]).unwrap();
    /// assert_eq!(m.observable_names(), ["Vdot", "Vrc", "Vab"]);
    /// assert!(Taa::scenario("baseline").unwrap().observing(&[9]).is_err());
    /// ```
    fn observing(self, keep: &[usize]) -> Result<Observing<Self>, ModelError> {
        Observing::new(self.recording(), keep)
    }
    /// The model of a condition: scenario `scenario` at `values` (its table values with any
    /// overrides), starting as `initial` says (`None`: the model's default start). Default:
    /// the static balance (`frc`) or a value in cmH2O.
    ///
    /// ```
    /// use neolung::models::catalogue::{Catalogued, InitialPelValue};
    /// use neolung::models::foster::Foster;
    /// let v = Foster::table().scenario_values("treated-cpap0").unwrap();
    /// let m = Foster::condition("treated-cpap0", v.clone(), Some(&InitialPelValue::Value(2.0)));
    /// assert_eq!(m.unwrap().initial_pel(), Some(2.0));
    /// let published = InitialPelValue::Keyword("published".into());
    /// assert!(Foster::condition("treated-cpap0", v, Some(&published)).is_err());
    /// ```
    fn condition(
        scenario: &str,
        values: Vec<f64>,
        initial: Option<&InitialPelValue>,
    ) -> Result<Self, ModelError> {
        let _ = scenario;
        let pel = initial.map(balance_or_value::<Self, N>).transpose()?;
        Self::at(values)?.with_initial_pel(pel.flatten())
    }
    /// Whether `initial` is a start this model knows (a configuration file's `initial_pel` is
    /// checked with it before any model is built). Default: `frc` (the static balance) or a
    /// finite value in cmH2O.
    ///
    /// ```
    /// use neolung::models::catalogue::{Catalogued, InitialPelValue};
    /// use neolung::models::foster::Foster;
    /// use neolung::models::lung::LungModel;
    /// let published = InitialPelValue::Keyword("published".into());
    /// assert!(<Foster as Catalogued<4>>::check_initial(&published).is_err());
    /// assert!(<LungModel as Catalogued<4>>::check_initial(&published).is_ok());
    /// ```
    fn check_initial(initial: &InitialPelValue) -> Result<(), ModelError> {
        balance_or_value::<Self, N>(initial).map(|_| ())
    }
    /// Parameter `name` as a fit or a design estimates it: its position in the table, refused
    /// unless the model analyses it. Default: any analysed row of the table.
    ///
    /// ```
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::foster::Foster;
    /// assert_eq!(Foster::fittable("k").unwrap(), 2);
    /// assert!(Foster::fittable("Pao").unwrap_err().to_string().contains("not estimated"));
    /// ```
    fn fittable(name: &str) -> Result<usize, ModelError> {
        let table = Self::table();
        let i = table.index(name)?;
        match table.analysed().contains(&i) {
            true => Ok(i),
            false => Err(ModelError::Domain(format!(
                "parameter {} is not estimated by model {}: it is a condition or held fixed",
                name.trim(),
                Self::NAME
            ))),
        }
    }
    /// The shared and per-condition parameters a design fits unless told otherwise, where the
    /// model has a default (a design of a model without one names its parameters).
    ///
    /// ```
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::taa::Taa;
    /// assert!(Taa::DESIGN_PARAMS.is_none());
    /// ```
    const DESIGN_PARAMS: Option<(&'static [&'static str], &'static [&'static str])> = None;
    /// The parameters a fit estimates unless told otherwise: by default the design's shared
    /// and per-condition parameters ([`DESIGN_PARAMS`](Self::DESIGN_PARAMS)); empty where the
    /// model has no default (a fit then names its parameters).
    ///
    /// ```
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::foster::Foster;
    /// use neolung::models::taa::Taa;
    /// assert_eq!(Foster::default_fitted().last(), Some(&"Amus"));
    /// assert!(Taa::default_fitted().is_empty());
    /// ```
    fn default_fitted() -> Vec<&'static str> {
        (Self::DESIGN_PARAMS.iter())
            .flat_map(|(shared, own)| shared.iter().chain(own.iter()).copied())
            .collect()
    }
    /// The default box of a screening: `(name, lower, upper)` per varied parameter.
    ///
    /// ```
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::taa::Taa;
    /// assert_eq!(Taa::scenario("baseline").unwrap().default_box().len(), 28);
    /// ```
    fn default_box(&self) -> Vec<(&'static str, f64, f64)>;

    /// The factors `a, b` of the default box `[a, b] × value`, where the default box is one
    /// (the lung's 0.5, 1.5); `None` where the box is the model's own ranges.
    ///
    /// ```
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::{foster::Foster, lung::LungModel};
    /// assert_eq!((LungModel::DEFAULT_RANGE, Foster::DEFAULT_RANGE), (Some((0.5, 1.5)), None));
    /// ```
    const DEFAULT_RANGE: Option<(f64, f64)> = None;

    /// A parameter a screening box may vary, by name: its name as the model spells it and its
    /// domain. Default: a row of the table (the lung adds its initial P_el, `Pel0`).
    ///
    /// ```
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::taa::Taa;
    /// assert_eq!(Taa::box_param("amus").unwrap().0, "Amus");
    /// assert!(Taa::box_param("nope").is_err());
    /// ```
    fn box_param(name: &str) -> Result<(String, Domain), ParamRefused> {
        Self::table().bound_param(name)
    }

    /// The quantities a global screening of this model takes.
    type Screening: Quantities + Clone + Send + Sync;

    /// The screening's quantities as functions of the parameters `varied` (by name, as
    /// [`box_param`](Catalogued::box_param) spells them), the other parameters at this
    /// model's values.
    ///
    /// ```
    /// use neolung::gsa::Quantities;
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::taa::Taa;
    /// let q = Taa::scenario("baseline").unwrap().screening(&["Amus"], &Default::default()).unwrap();
    /// assert_eq!(q.names()[0], "VT");
    /// ```
    fn screening(&self, varied: &[&str], opts: &Options)
    -> Result<Self::Screening, ScreeningError>;

    /// The parameters of a sensitivity analysis: `all` (the analysed ones, in the order the
    /// model's paper ranks them) or a comma-separated list, as positions in the model's
    /// parameter vector. Default: [`Table::parse_list`] (the lung's parser also takes its
    /// initial P_el, `Pel0`, and refuses its fixed parameters).
    ///
    /// ```
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::lung::LungModel;
    /// use neolung::models::taa::Taa;
    /// assert_eq!(Taa::sensitivity_params("all").unwrap().len(), 28);
    /// assert_eq!(LungModel::sensitivity_params("Amus,Pel0").unwrap(), [22, 26]);
    /// assert!(Taa::sensitivity_params("nope").is_err());
    /// ```
    fn sensitivity_params(list: &str) -> Result<Vec<usize>, ModelError> {
        Self::table().parse_list(list)
    }

    /// The output times of the sensitivities that [`window`](Catalogued::window) is read from.
    /// Default: every [`ANALYSIS_STEP`] up to the window's end ([`analysis_times`]).
    ///
    /// ```
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::taa::Taa;
    /// let t = Taa::scenario("baseline").unwrap().sensitivity_times();
    /// assert_eq!((t[0], *t.last().unwrap()), (0.01, 3.99));
    /// ```
    fn sensitivity_times(&self) -> Vec<f64> {
        analysis_times(self.window())
    }

    /// A named scenario.
    ///
    /// ```
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::taa::Taa;
    /// assert!(Taa::scenario("preterm").is_ok());
    /// ```
    fn scenario(name: &str) -> Result<Self, ModelError> {
        Self::at(Self::table().scenario_values(name)?)
    }

    /// The breath period 60/RR (s).
    ///
    /// ```
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::taa::Taa;
    /// assert_eq!(Taa::scenario("high-rr").unwrap().period(), 0.6);
    /// ```
    fn period(&self) -> f64 {
        let values = self.parameter_values();
        let rr = (Self::table().index("RR").ok())
            .and_then(|i| values.get(i).copied())
            .unwrap_or(60.0);
        60.0 / rr
    }

    /// The analysis window of the sensitivities: breaths 3 and 4, as the seed paper's.
    ///
    /// ```
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::taa::Taa;
    /// assert_eq!(Taa::scenario("baseline").unwrap().window(), (2.0, 4.0));
    /// ```
    fn window(&self) -> (f64, f64) {
        (2.0 * self.period(), 4.0 * self.period())
    }
}

/// The output interval of an analysis (s), the seed paper's.
///
/// ```
/// assert_eq!(neolung::models::catalogue::ANALYSIS_STEP, 0.01);
/// ```
pub const ANALYSIS_STEP: f64 = 0.01;

/// Output times of an analysis: every [`ANALYSIS_STEP`] up to the window's end.
///
/// ```
/// use neolung::models::catalogue::analysis_times;
/// let t = analysis_times((2.0, 4.0));
/// assert_eq!((t.len(), t[0], *t.last().unwrap()), (399, 0.01, 3.99));
/// ```
pub fn analysis_times(window: (f64, f64)) -> Vec<f64> {
    let n = (window.1 / ANALYSIS_STEP + 1e-9).floor() as usize;
    (1..=n)
        .map(|i| i as f64 * ANALYSIS_STEP)
        .filter(|&t| t < window.1)
        .collect()
}

/// The breath whose quantities a screening of a model takes (the last of five), unless the
/// model screens its own (the lung: breath 4).
///
/// ```
/// assert_eq!(neolung::models::catalogue::SCREENED_BREATH, 5);
/// ```
pub const SCREENED_BREATH: usize = 5;

/// Why a model's screening quantities could not be set up.
///
/// ```
/// use neolung::models::catalogue::{Catalogued, ScreeningError};
/// use neolung::models::taa::Taa;
/// let m = Taa::scenario("baseline").unwrap();
/// let e = m.screening(&["beta2"], &Default::default()).unwrap_err();
/// assert!(matches!(e, ScreeningError::Model(_)));
/// ```
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ScreeningError {
    /// A varied parameter or the model was refused.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The nominal solve, which quantities such as a misfit are read against, failed.
    #[error("the nominal solve failed")]
    Nominal(#[source] SolveError),
    /// The quantities were refused.
    #[error(transparent)]
    Gsa(#[from] crate::gsa::GsaError),
}

/// `initial_pel` as a file writes it (a configuration, a problem or candidates file): a keyword
/// or a number; the lung's `InitialPel::parse` reads it.
///
/// ```
/// use neolung::models::catalogue::InitialPelValue;
/// let v: InitialPelValue = serde_json::from_str("2.5").unwrap();
/// assert!(matches!(v, InitialPelValue::Value(x) if x == 2.5));
/// let k: InitialPelValue = serde_json::from_str("\"frc\"").unwrap();
/// assert!(matches!(k, InitialPelValue::Keyword(w) if w == "frc"));
/// ```
#[derive(Clone, Debug, serde::Deserialize)]
#[serde(untagged)]
pub enum InitialPelValue {
    /// `published` or `frc`.
    Keyword(String),
    /// A value in cmH2O.
    Value(f64),
}

/// The start of a model without a published P_el(0): `frc` (`None`, its static balance) or a
/// finite value.
fn balance_or_value<M: Catalogued<N>, const N: usize>(
    initial: &InitialPelValue,
) -> Result<Option<f64>, ModelError> {
    match initial {
        InitialPelValue::Value(v) => checked_initial_pel(Some(*v)),
        InitialPelValue::Keyword(k) if k.trim() == "frc" => Ok(None),
        InitialPelValue::Keyword(k) => Err(ModelError::Domain(format!(
            "initial_pel '{k}': model {} has no published P_el(0); it starts at its static \
             balance (`frc`, the default) or at a value in cmH2O",
            M::NAME
        ))),
    }
}

/// A fixed P_el(0) checked for [`Catalogued::with_initial_pel`]: finite, or `None`.
///
/// ```
/// use neolung::models::catalogue::checked_initial_pel;
/// assert_eq!(checked_initial_pel(Some(2.5)).unwrap(), Some(2.5));
/// assert!(checked_initial_pel(Some(f64::INFINITY)).is_err());
/// ```
pub fn checked_initial_pel(pel: Option<f64>) -> Result<Option<f64>, ModelError> {
    match pel {
        Some(v) if !v.is_finite() => Err(ModelError::Domain(format!(
            "the initial P_el {v} must be a finite pressure (cmH2O)"
        ))),
        _ => Ok(pel),
    }
}

/// One simulation: the states and series at the output times and each breath's quantities.
///
/// ```
/// use neolung::models::catalogue::{Catalogued, simulate};
/// use neolung::models::foster::Foster;
/// let sim = simulate(&Foster::scenario("treated-cpap0").unwrap(), 3.0, 0.01, &Default::default()).unwrap();
/// assert_eq!((sim.t.len(), sim.breaths.len()), (301, 3));
/// assert_eq!(sim.quantity_names[0], "VT");
/// ```
#[derive(Clone, Debug)]
pub struct Simulation<const N: usize> {
    /// Output times.
    pub t: Vec<f64>,
    /// States.
    pub states: Vec<[f64; N]>,
    /// The series, `[time][series]`.
    pub series: Vec<Vec<f64>>,
    /// The quantities' names ([`BreathQuantities::names`]).
    pub quantity_names: Vec<String>,
    /// Per breath, the quantities (from a 1 ms grid).
    pub breaths: Vec<Vec<f64>>,
    /// P_el and FRC of the static balance.
    pub balance: (f64, f64),
    /// P_el at t = 0 (cmH2O): the balance's, or the model's fixed start.
    pub initial_pel: f64,
    /// Integrator work.
    pub stats: Stats,
    /// Wall time of the solve (s).
    pub wall_seconds: f64,
}

/// Simulates from 0 to `end` s, outputs every `dt_out` s, and the quantities of each whole
/// breath from a grid of a thousandth of a breath of the same solve.
///
/// ```
/// use neolung::models::catalogue::{Catalogued, simulate};
/// use neolung::models::taa::Taa;
/// let m = Taa::scenario("high-rr").unwrap(); // 0.6 s breaths
/// let sim = simulate(&m, 3.0, 0.05, &Default::default()).unwrap();
/// assert_eq!(sim.breaths.len(), 5);
/// ```
pub fn simulate<M: Catalogued<N>, const N: usize>(
    model: &M,
    end: f64,
    dt_out: f64,
    opts: &Options,
) -> Result<Simulation<N>, SolveError> {
    let start = Instant::now();
    let period = model.period();
    let out: Vec<f64> = grid(end, dt_out);
    let fine = grid(end, period / 1000.0);
    let m = model.clone().observing_volume();
    // One solve for both grids; times a rounding apart (0.27 and 270 × 0.001) are one.
    let mut times: Vec<f64> = out.iter().chain(&fine).copied().collect();
    times.sort_by(f64::total_cmp);
    times.dedup_by(|b, a| (*b - *a).abs() <= SAME);
    let sol = solve(&m, &m.parameter_values(), &times, opts)?;
    let wall_seconds = start.elapsed().as_secs_f64();
    let names = m.observable_names();
    let rr = 60.0 / period;
    let q = BreathQuantities::new(&names, rr)
        .ok_or_else(|| ModelError::Domain("the model observes no V_A".into()))?;
    // Both sorted: each kept time's solve index by bisection.
    let pick = |keep: &[f64]| -> Vec<usize> {
        (keep.iter())
            .filter_map(|&k| {
                let i = sol.t.partition_point(|&x| x < k - SAME);
                (sol.t.get(i).is_some_and(|&x| (x - k).abs() <= SAME)).then_some(i)
            })
            .collect()
    };
    let (at_out, at_fine) = (pick(&out), pick(&fine));
    let fine_t: Vec<f64> = at_fine.iter().map(|&i| sol.t[i]).collect();
    let fine_y: Vec<Vec<f64>> = (sol.observables.iter())
        .map(|o| at_fine.iter().map(|&i| o[i]).collect())
        .collect();
    // The constants once, not at every output.
    let c = model.constants(&model.parameter_values())?;
    let balance = model.balance()?;
    let series = (at_out.iter())
        .map(|&i| model.series(&c, sol.t[i], &sol.states[i]))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Simulation {
        t: at_out.iter().map(|&i| sol.t[i]).collect(),
        states: at_out.iter().map(|&i| sol.states[i]).collect(),
        series,
        quantity_names: q.names(),
        breaths: q.breaths(&fine_t, &fine_y, 0.0),
        balance,
        initial_pel: model.initial_pel().unwrap_or(balance.0),
        stats: sol.stats,
        wall_seconds,
    })
}

/// The signals model `M` can record ([`Catalogued::RECORDABLE`]) from its `states` and
/// `series` (in [`Catalogued::SERIES`]' order) at each output time: the flow (state `Vdot`),
/// P_pl, the rib-cage and abdominal volumes (state `Vrc`, series `Vab`) and the volume relative
/// to FRC (V_A − `frc_ml`).
///
/// ```
/// use neolung::models::catalogue::{Catalogued, recorded, simulate};
/// use neolung::models::foster::Foster;
/// let sim = simulate(&Foster::scenario("treated-cpap0").unwrap(), 1.0, 0.5, &Default::default()).unwrap();
/// let signals = recorded::<Foster, 4>(&sim.states, &sim.series, sim.balance.1).unwrap();
/// let names: Vec<&str> = signals.iter().map(|(n, _)| *n).collect();
/// assert_eq!(names, Foster::RECORDABLE);
/// assert_eq!(signals[0].1.len(), 3); // t = 0, 0.5, 1
/// ```
pub fn recorded<M: Catalogued<N>, const N: usize>(
    states: &[[f64; N]],
    series: &[Vec<f64>],
    frc_ml: f64,
) -> Result<Vec<(&'static str, Vec<f64>)>, ModelError> {
    let state = |name: &str| {
        let k = M::STATE_NAMES.iter().position(|s| *s == name)?;
        states
            .iter()
            .map(|y| y.get(k).copied())
            .collect::<Option<Vec<f64>>>()
    };
    let column = |name: &str| {
        let k = M::SERIES.iter().position(|s| *s == name)?;
        series
            .iter()
            .map(|row| row.get(k).copied())
            .collect::<Option<Vec<f64>>>()
    };
    (M::RECORDABLE.iter())
        .map(|&name| {
            let values = match name {
                "flow" => state("Vdot"),
                "ppl" => column("Ppl"),
                "vrc" => state("Vrc"),
                "vab" => column("Vab"),
                "volume" => column("VA").map(|va| va.iter().map(|v| v - frc_ml).collect()),
                _ => None,
            };
            let missing = || ModelError::Domain(format!("model {} has no signal {name}", M::NAME));
            Ok((name, values.ok_or_else(missing)?))
        })
        .collect()
}

/// Output times closer than this (s) are the same time.
const SAME: f64 = 1e-9;

/// 0, dt, 2 dt, … up to `end` (included, to a rounding).
fn grid(end: f64, dt: f64) -> Vec<f64> {
    let n = (end / dt + 1e-9).floor() as usize;
    (0..=n).map(|i| (i as f64 * dt).min(end)).collect()
}

/// A model's breath quantities (of its last simulated breath) as functions of some of its
/// parameters, for a global screening: the breath period follows RR where RR is varied.
///
/// ```
/// use neolung::gsa::Quantities;
/// use neolung::models::catalogue::Screen;
/// use neolung::models::foster::Foster;
/// let m = Foster::scenario("treated-cpap0").unwrap();
/// let s = Screen::new(m, &["Amus"], 5, Default::default()).unwrap();
/// let v = s.values(&[1.85]).unwrap();
/// assert!(v[0] > 5.0); // V_T (ml)
/// ```
#[derive(Clone, Debug)]
pub struct Screen<M, const N: usize> {
    model: M,
    varied: Vec<usize>,
    breaths: usize,
    opts: Options,
    names: Vec<String>,
}

impl<M: Catalogued<N>, const N: usize> Screen<M, N> {
    /// Screens `model`'s parameters `varied` (names) on breath `breaths` (the last simulated).
    ///
    /// ```
    /// use neolung::models::catalogue::{Catalogued, Screen};
    /// use neolung::models::taa::Taa;
    /// let m = Taa::scenario("baseline").unwrap();
    /// assert!(Screen::new(m.clone(), &["Amus", "Pfrac"], 5, Default::default()).is_ok());
    /// assert!(Screen::new(m, &["beta2"], 5, Default::default()).is_err());
    /// ```
    pub fn new(
        model: M,
        varied: &[&str],
        breaths: usize,
        opts: Options,
    ) -> Result<Self, ModelError> {
        let table = M::table();
        let varied = (varied.iter())
            .map(|n| table.index(n))
            .collect::<Result<Vec<_>, _>>()?;
        let observed = model.clone().observing_volume().observable_names();
        let names = BreathQuantities::new(&observed, 60.0)
            .ok_or_else(|| ModelError::Domain("the model observes no V_A".into()))?
            .names();
        Ok(Screen {
            model,
            varied,
            breaths: breaths.max(1),
            opts,
            names,
        })
    }
}

impl<M: Catalogued<N>, const N: usize> Screen<M, N> {
    /// The screen of `model` on breath [`SCREENED_BREATH`]: the [`Catalogued::screening`] of a
    /// model with no quantities of its own.
    ///
    /// ```
    /// use neolung::gsa::Quantities;
    /// use neolung::models::catalogue::{Catalogued, Screen};
    /// use neolung::models::foster::Foster;
    /// let m = Foster::scenario("treated-cpap0").unwrap();
    /// let s = Screen::on_screened_breath(&m, &["k"], &Default::default()).unwrap();
    /// assert_eq!(s.names(), m.screening(&["k"], &Default::default()).unwrap().names());
    /// ```
    pub fn on_screened_breath(
        model: &M,
        varied: &[&str],
        opts: &Options,
    ) -> Result<Self, ScreeningError> {
        Ok(Screen::new(
            model.clone(),
            varied,
            SCREENED_BREATH,
            opts.clone(),
        )?)
    }
}

impl<M: Catalogued<N>, const N: usize> Quantities for Screen<M, N> {
    fn names(&self) -> Vec<String> {
        self.names.clone()
    }

    fn values(&self, x: &[f64]) -> Result<Vec<f64>, PointFailure> {
        let point = self.point(x)?;
        let sol = solve(
            &point.model,
            &point.model.parameter_values(),
            &point.times,
            &self.opts,
        )
        .map_err(|e| PointFailure::new(e.to_string()))?;
        self.defined(
            point
                .quantities
                .breath(&sol.t, &sol.observables, point.breath),
        )
    }

    /// The breath quantities' exact gradients (DGSM): the model's sensitivities on the breath,
    /// through the quantities in dual numbers. RR is refused: it moves the breath itself.
    fn gradients(&self, x: &[f64]) -> Result<(Vec<f64>, Vec<Vec<f64>>), PointFailure> {
        let rows = M::table().rows();
        if (self.varied.iter()).any(|&k| rows.get(k).is_some_and(|r| r.name == "RR")) {
            return Err(PointFailure::new(
                "RR sets the breath whose quantities are screened, so they have no exact \
                 gradient in it: leave RR out of a DGSM box (--params or --box)",
            ));
        }
        let point = self.point(x)?;
        let q = ModelQuantities::new(
            point.model,
            self.varied.clone(),
            point.times,
            point.quantities.over(point.breath),
            self.opts.clone(),
        )
        .map_err(|e| PointFailure::new(e.to_string()))?;
        let (values, gradients) = q.gradients(x)?;
        Ok((self.defined(values)?, gradients))
    }
}

/// A point of a screen: the model there, the output times of its screened breath, the breath
/// and its quantities.
struct Point<M> {
    model: M,
    times: Vec<f64>,
    breath: (f64, f64),
    quantities: BreathQuantities,
}

impl<M: Catalogued<N>, const N: usize> Screen<M, N> {
    /// The model at `x` (the varied parameters), its breath to screen on 1000 output times.
    fn point(&self, x: &[f64]) -> Result<Point<M>, PointFailure> {
        let mut p = self.model.parameter_values();
        for (&i, &v) in self.varied.iter().zip(x) {
            if let Some(slot) = p.get_mut(i) {
                *slot = v;
            }
        }
        let fail = |e: String| PointFailure::new(e);
        let m = (M::at(p).and_then(|m| m.with_initial_pel(self.model.initial_pel())))
            .map_err(|e| fail(e.to_string()))?
            .observing_volume();
        let period = m.period();
        let a = (self.breaths - 1) as f64 * period;
        let times: Vec<f64> = (0..=1000).map(|k| a + k as f64 * period / 1000.0).collect();
        let quantities = BreathQuantities::new(&m.observable_names(), 60.0 / period)
            .ok_or_else(|| fail("the model observes no V_A".into()))?;
        Ok(Point {
            model: m,
            times,
            breath: (a, a + period),
            quantities,
        })
    }

    /// `v`, refused where a quantity is undefined (naming it).
    fn defined(&self, v: Vec<f64>) -> Result<Vec<f64>, PointFailure> {
        if v.iter().any(|x| !x.is_finite()) {
            return Err(PointFailure::new(format!(
                "a breath quantity is undefined ({})",
                (self.names.iter().zip(&v))
                    .filter(|(_, x)| !x.is_finite())
                    .map(|(n, _)| n.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        Ok(v)
    }
}
