//! The seed lung through the one model door ([`Catalogued`]): its table and scenarios, its
//! conditions starting at the published P_el(0) (the default), the static balance or a value.

use super::model::{self, ModelParams, STATE_NAMES};
use super::params::{MU_INC, PARAMS, ParamId, ParamSet, SHARED};
use super::scenario::{SCENARIOS, Scenario};
use super::simulation::{InitialPel, SimConfig};
use super::{LungConstants, LungModel};
use crate::model::{ModelError, Observing};
use crate::models::bounds::ParamRefused;
use crate::models::catalogue::{Catalogued, InitialPelValue, ScreeningError, checked_initial_pel};
use crate::models::table::{Domain, Table};
use crate::ode::Options;

/// The lung's table (its 20 analysed, fixed and condition parameters) and its six scenarios.
///
/// ```
/// let t = neolung::models::lung::table();
/// assert_eq!((t.analysed().len(), t.scenarios().len()), (20, 6));
/// ```
pub fn table() -> Table {
    Table::new(&PARAMS, &SCENARIOS).with_derived(&super::params::DERIVED)
}

/// The names of the mechanics a breath-by-breath or joint fit shares ([`SHARED`]).
// Evaluated at compile time: an index out of range would not compile.
#[allow(clippy::indexing_slicing)]
const SHARED_NAMES: [&str; 5] = {
    let mut names = [""; 5];
    let mut i = 0;
    while i < 5 {
        names[i] = PARAMS[SHARED[i] as usize].name;
        i += 1;
    }
    names
};

/// The table values as a checked parameter set.
fn param_set(values: &[f64]) -> Result<ParamSet, ModelError> {
    let values: [f64; super::params::N_PARAMS] = crate::model::fixed_length(values)?;
    ParamSet::from_values(&values).map_err(domain)
}

/// `published`, `frc` or a value, as the lung's simulation starts.
fn initial_pel(initial: &InitialPelValue) -> Result<InitialPel, ModelError> {
    match initial {
        InitialPelValue::Keyword(k) => InitialPel::parse(k).map_err(domain),
        InitialPelValue::Value(v) => InitialPel::parse(&v.to_string()).map_err(domain),
    }
}

fn domain(e: impl std::fmt::Display) -> ModelError {
    ModelError::Domain(e.to_string())
}

impl Catalogued<{ model::N_STATES }> for LungModel {
    const NAME: &'static str = "lung";
    const STATE_NAMES: [&'static str; model::N_STATES] = STATE_NAMES;
    const SERIES: &'static [&'static str] =
        &["Ppl", "Pmus", "VA", "Vcw", "PA", "Pldyn", "Pcw", "Pc"];
    const RECORDABLE: &'static [&'static str] = &["flow", "ppl", "volume"];
    const DESIGN_PARAMS: Option<(&'static [&'static str], &'static [&'static str])> =
        Some((&SHARED_NAMES, &["Amus"]));

    fn table() -> Table {
        table()
    }

    /// The paper's μ_est, in its order.
    fn default_fitted() -> Vec<&'static str> {
        super::params::MU_EST.map(ParamId::name).to_vec()
    }

    /// The model at table values, starting at the static balance (a scenario's published
    /// P_el(0) comes with [`condition`](Catalogued::condition)).
    fn at(values: Vec<f64>) -> Result<Self, ModelError> {
        LungModel::resolve(Scenario::HighNone, &param_set(&values)?, InitialPel::Frc)
            .map_err(domain)
    }

    fn condition(
        scenario: &str,
        values: Vec<f64>,
        initial: Option<&InitialPelValue>,
    ) -> Result<Self, ModelError> {
        let s = Scenario::from_name(scenario).map_err(domain)?;
        let set = param_set(&values)?;
        let initial = initial.map_or(Ok(InitialPel::Published), initial_pel)?;
        LungModel::resolve(s, &set, initial).map_err(domain)
    }

    fn check_initial(initial: &InitialPelValue) -> Result<(), ModelError> {
        initial_pel(initial).map(|_| ())
    }

    /// A scenario starting, as the paper's do, at its published P_el(0).
    fn scenario(name: &str) -> Result<Self, ModelError> {
        Self::condition(name, table().scenario_values(name)?, None)
    }

    fn fittable(name: &str) -> Result<usize, ModelError> {
        ParamId::fittable(name)
            .map(|id| id as usize)
            .map_err(domain)
    }

    fn observing_volume(self) -> Self {
        self.with_volume()
    }

    fn recording(self) -> Self {
        LungModel::new(self.params(), self.pel0()).with_relative_volume()
    }

    /// Without a recorded volume, no FRC is solved for in each evaluation.
    fn observing(self, keep: &[usize]) -> Result<Observing<Self>, ModelError> {
        let model = LungModel::new(self.params(), self.pel0());
        match keep.contains(&2) {
            true => Observing::new(model.with_relative_volume(), keep),
            false => Observing::new(model, keep),
        }
    }

    fn series(
        &self,
        c: &LungConstants<f64>,
        t: f64,
        y: &[f64; model::N_STATES],
    ) -> Result<Vec<f64>, ModelError> {
        series_given(c, c.pmus(t), y)
    }

    fn balance(&self) -> Result<(f64, f64), ModelError> {
        let f = model::frc(&ModelParams::from_set(self.params())).map_err(domain)?;
        Ok((f.pel, f.frc_ml))
    }

    fn with_initial_pel(self, pel: Option<f64>) -> Result<Self, ModelError> {
        let pel0 = match checked_initial_pel(pel)? {
            Some(v) => v,
            None => Catalogued::balance(&self)?.0,
        };
        Ok(LungModel::new(self.params(), pel0))
    }

    fn initial_pel(&self) -> Option<f64> {
        Some(self.pel0())
    }

    /// The 20 analysed parameters, in the paper's order, over 0.5–1.5 × their values.
    fn default_box(&self) -> Vec<(&'static str, f64, f64)> {
        (MU_INC.iter())
            .map(|&id| {
                let v = self.params().get(id);
                let (a, b) = (v * 0.5, v * 1.5);
                (id.name(), a.min(b), a.max(b))
            })
            .collect()
    }

    const DEFAULT_RANGE: Option<(f64, f64)> = Some((0.5, 1.5));

    fn box_param(name: &str) -> Result<(String, Domain), ParamRefused> {
        super::quantities::bound_param(name)
    }

    type Screening = super::quantities::LungQuantities;

    /// Breath 4's quantities and the misfit on the analysis window against this model's own
    /// outputs, on the default output grid.
    fn screening(
        &self,
        varied: &[&str],
        opts: &Options,
    ) -> Result<Self::Screening, ScreeningError> {
        super::quantities::screening(self, varied, opts)
    }

    /// The 20 analysed parameters in the paper's order (μ_inc), or a list of them and `Pel0`.
    fn sensitivity_params(list: &str) -> Result<Vec<usize>, ModelError> {
        let list = super::SensParam::parse_list(list).map_err(domain)?;
        Ok(super::SensParam::indices(&list))
    }

    /// The default output grid from t = 0 to the end of the analysis window, inclusive.
    fn sensitivity_times(&self) -> Vec<f64> {
        // The default grid is valid; an empty one would be refused by the sensitivities.
        SimConfig::default().analysis_grid().unwrap_or_default()
    }
}

impl crate::models::breathed::Breathable<{ model::N_STATES }> for LungModel {
    type Breathing = LungModel;

    fn breathe(self, pattern: crate::breathing::Pattern, warmup: f64) -> LungModel {
        self.with_breathing(pattern, warmup)
    }

    fn pattern_of(m: &LungModel) -> Option<(&crate::models::breathed::Breathing, usize)> {
        m.breathing().map(|b| (b, super::PHI_INDEX))
    }

    fn starting_by(m: LungModel, t: f64) -> LungModel {
        m.starting_by(t)
    }

    fn breathing_series(
        _m: &LungModel,
        c: &LungConstants<f64>,
        pmus: f64,
        _t: f64,
        y: &[f64; model::N_STATES],
    ) -> Result<Vec<f64>, ModelError> {
        series_given(c, pmus, y)
    }
}

/// The series at muscle pressure `pmus`.
fn series_given(
    c: &LungConstants<f64>,
    pmus: f64,
    y: &[f64; model::N_STATES],
) -> Result<Vec<f64>, ModelError> {
    model::series_given_pmus(&c.model, pmus, y).map_err(domain)
}
