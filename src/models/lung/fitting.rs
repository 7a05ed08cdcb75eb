//! The paper's fitting set-up on the generic [`fit`]: a scenario resolved into a
//! [`LungModel`] with the published initial P_el, pseudo-data of V̇ and P_pl on the analysis
//! window, and the fitted parameters' positions.

use super::params::{ParamId, ParamSet};
use super::scenario::Scenario;
use super::simulation::{InitialPel, SimConfig};
use super::{ANALYSIS_WINDOW, LungModel};
use crate::data::Recording;
use crate::fit::{self, FitError, Noise};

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
    let m = model(scenario, params)?;
    let cfg = SimConfig::default();
    let grid = cfg
        .analysis_grid()
        .map_err(|e| FitError::Invalid(e.to_string()))?;
    let mut rng = fit::rng(seed, stream);
    let obs = fit::pseudo_data(
        &m,
        &grid,
        ANALYSIS_WINDOW,
        level,
        noise,
        &cfg.solver,
        &mut rng,
    )?;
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
