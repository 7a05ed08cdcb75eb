//! The paper's fitting set-up on the generic [`fit`]: a scenario resolved into a
//! [`LungModel`] with the published initial P_el, pseudo-data of V̇ and P_pl on the analysis
//! window, and the fitted parameters' positions.

use super::params::{ParamId, ParamSet};
use super::scenario::Scenario;
use super::simulation::{InitialPel, SimConfig};
use super::{ANALYSIS_WINDOW, LungModel};
use crate::data::{DataError, Observed, Recording};
use crate::fit::{self, FitError, Noise};
use crate::models::catalogue::Catalogued;
use rand_chacha::ChaCha8Rng;

/// The positions of table parameters in the lung model's parameter vector.
///
/// ```
/// use neolung::models::lung::fitting::indices;
/// use neolung::models::lung::params::{MU_EST, ParamId};
/// assert_eq!(indices(&[ParamId::TLC, ParamId::RV]), [0, 1]);
/// assert_eq!(indices(&MU_EST).len(), 6);
/// ```
pub fn indices(ids: &[ParamId]) -> Vec<usize> {
    ids.iter().map(|&id| id as usize).collect()
}

/// A scenario's parameters as the model a fit works on (published initial P_el).
///
/// ```
/// use neolung::models::lung::fitting::model;
/// use neolung::models::lung::scenario::Scenario;
/// let s = Scenario::LowNone;
/// assert_eq!(model(s, &s.params()).unwrap().pel0(), s.published_pel0());
/// ```
pub fn model(scenario: Scenario, params: &ParamSet) -> Result<LungModel, FitError> {
    LungModel::resolve(scenario, params, InitialPel::Published)
        .map_err(|e| FitError::Invalid(e.to_string()))
}

/// The paper's pseudo-data of a scenario: V̇ and P_pl at t = 2.00 … 3.99 s with Gaussian noise,
/// from random stream `stream` of `seed`.
///
/// ```
/// use neolung::fit::Noise;
/// use neolung::models::lung::fitting::pseudo_data;
/// use neolung::models::lung::scenario::Scenario;
/// let s = Scenario::HighNone;
/// let clean = pseudo_data(s, &s.params(), 0.0, Noise::Additive, 1, 0).unwrap();
/// assert_eq!((clean.t.len(), clean.t[0], clean.t[199]), (200, 2.0, 3.99));
/// ```
pub fn pseudo_data(
    scenario: Scenario,
    params: &ParamSet,
    level: f64,
    noise: Noise,
    seed: u64,
    stream: u64,
) -> Result<Recording, FitError> {
    pseudo_data_with(scenario, params, level, noise, &mut fit::rng(seed, stream))
}

/// [`pseudo_data`] drawing from a given generator.
///
/// ```
/// use neolung::fit::{Noise, rng};
/// use neolung::models::lung::fitting::{pseudo_data, pseudo_data_with};
/// use neolung::models::lung::scenario::Scenario;
/// let s = Scenario::LowCpap;
/// let a = pseudo_data_with(s, &s.params(), 0.02, Noise::Additive, &mut rng(3, 1)).unwrap();
/// assert_eq!(a, pseudo_data(s, &s.params(), 0.02, Noise::Additive, 3, 1).unwrap());
/// ```
pub fn pseudo_data_with(
    scenario: Scenario,
    params: &ParamSet,
    level: f64,
    noise: Noise,
    rng: &mut ChaCha8Rng,
) -> Result<Recording, FitError> {
    let m = model(scenario, params)?;
    let cfg = SimConfig::default();
    let grid = cfg
        .analysis_grid()
        .map_err(|e| FitError::Invalid(e.to_string()))?;
    let obs = fit::pseudo_data(&m, &grid, ANALYSIS_WINDOW, level, noise, &cfg.solver, rng)?;
    Ok(Recording::from_observations(obs, &["flow", "ppl"]))
}

/// The shared mechanics a breath-by-breath or joint fit of the lung fits by default: μ_est
/// without A_mus (the amplitudes are per breath).
///
/// ```
/// use neolung::models::lung::fitting::SHARED;
/// assert_eq!(SHARED.map(|p| p.name()), ["gamma", "k", "Rum", "Rumult", "dw"]);
/// ```
pub const SHARED: [ParamId; 5] = [
    ParamId::gamma,
    ParamId::k,
    ParamId::Rum,
    ParamId::Rumult,
    ParamId::dw,
];

/// A recording's signals as the lung fits them: flow and P_pl (required) and, where recorded,
/// the volume relative to FRC, which `model` then observes too. The signals the lung does not
/// observe are in [`Observed::unused`], for the caller to report; `file` names the recording.
///
/// ```
/// use neolung::data::Recording;
/// use neolung::model::ParametricModel;
/// use neolung::models::lung::LungModel;
/// use neolung::models::lung::fitting::lung_observations;
/// use neolung::models::lung::params::ParamSet;
/// let r = Recording::parse("r.csv", "t,flow,ppl,volume,vrc\n2,1,-3,4,5\n").unwrap();
/// let (m, o) = lung_observations(LungModel::new(&ParamSet::nominal(), 1.0), &r, "r.csv").unwrap();
/// assert_eq!((m.observable_names().len(), o.unused.clone()), (3, vec!["vrc"]));
/// let flow_only = Recording::parse("r.csv", "t,flow,vab\n2,1,4\n").unwrap();
/// assert!(lung_observations(m, &flow_only, "r.csv").is_err()); // no P_pl
/// ```
pub fn lung_observations(
    model: LungModel,
    rec: &Recording,
    file: &str,
) -> Result<(LungModel, Observed), DataError> {
    let observed = rec.observed_by(file, LungModel::RECORDABLE, &["ppl"])?;
    // A recorded volume is fitted as the model's volume relative to FRC.
    let model = match observed.keep.len() {
        3 => model.with_relative_volume(),
        _ => model,
    };
    Ok((model, observed))
}
