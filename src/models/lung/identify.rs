//! From a scenario to its identifiable subset: the scenario resolved into a [`LungModel`], its
//! sensitivities (exact or finite-difference), the scaled matrix Ŝ on the paper's analysis
//! window, and the [`analyse`] of it; and the six scenarios combined.

use super::params::MU_INC;
use super::scenario::Scenario;
use super::simulation::{SimConfig, SimulationError};
use super::{ANALYSIS_WINDOW, LungModel, SensParam};
use crate::ident::{Analysis, Combined, ETA, IdentError, analyse, combine};
use crate::sens::{Method, SensError, Sensitivities};

/// A pipeline failure.
///
/// ```
/// use neolung::models::lung::identify::{PipelineError, scenario};
/// use neolung::sens::Method;
/// use neolung::ode::Options;
/// use neolung::models::lung::scenario::Scenario;
/// use neolung::models::lung::SensParam;
/// use neolung::models::lung::simulation::SimConfig;
/// let s = Scenario::LowNone;
/// let wrt = SensParam::parse_list("k").unwrap();
/// // Ten steps cannot cover five breaths: the solve, and so the pipeline, fails.
/// let cfg = SimConfig { solver: Options { max_steps: 10, ..Options::default() }, ..SimConfig::default() };
/// let e = scenario(s, &s.params(), &wrt, &cfg, Method::Ad).unwrap_err();
/// assert!(matches!(e, PipelineError::Sens { scenario: Scenario::LowNone, .. }));
/// assert!(e.to_string().starts_with("low-none: "));
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PipelineError {
    /// Sensitivities failed.
    #[error("{scenario}: {source}")]
    Sens {
        /// Which scenario.
        scenario: Scenario,
        /// Why.
        source: SensError,
    },
    /// The scenario could not be resolved into a model (its parameters or FRC balance).
    #[error("{scenario}: {source}")]
    Model {
        /// Which scenario.
        scenario: Scenario,
        /// Why.
        source: SimulationError,
    },
    /// The analysis failed.
    #[error("{scenario}: {source}")]
    Ident {
        /// Which scenario.
        scenario: Scenario,
        /// Why.
        source: IdentError,
    },
}

/// One scenario analysed.
///
/// ```
/// use neolung::models::lung::identify::scenario;
/// use neolung::sens::Method;
/// use neolung::models::lung::scenario::Scenario;
/// use neolung::models::lung::SensParam;
/// use neolung::models::lung::simulation::SimConfig;
/// let s = Scenario::LowCpap;
/// let wrt = SensParam::parse_list("gamma,k,Amus").unwrap();
/// let r = scenario(s, &s.params(), &wrt, &SimConfig::default(), Method::Ad).unwrap();
/// assert_eq!((r.matrix.nrows(), r.matrix.ncols()), (400, 3));
/// assert_eq!(r.sens.params, ["gamma", "k", "Amus"]);
/// assert_eq!(r.analysis.composite.len(), 3);
/// ```
#[derive(Clone, Debug)]
pub struct ScenarioResult {
    /// The scenario.
    pub scenario: Scenario,
    /// The sensitivities.
    pub sens: Sensitivities,
    /// Ŝ (400 × n).
    pub matrix: nalgebra::DMatrix<f64>,
    /// Its analysis.
    pub analysis: Analysis,
}

/// The sensitivities of one scenario (its parameters `params`, initial P_el as `cfg` says) with
/// respect to `wrt` by `method`, on `cfg`'s grid up to the end of the analysis window
/// ([`ANALYSIS_WINDOW`], 2–4 s), which is all the analysis reads: the values at those times are
/// the full grid's, bit for bit, for about four fifths of the default grid's work (see
/// [`SimConfig::analysis_grid`]). For the whole grid, call [`Method::sensitivities`] on the model.
///
/// ```
/// use neolung::models::lung::identify::sensitivities;
/// use neolung::models::lung::scenario::Scenario;
/// use neolung::models::lung::simulation::SimConfig;
/// use neolung::models::lung::SensParam;
/// use neolung::sens::Method;
/// let s = Scenario::HighNone;
/// let wrt = SensParam::parse_list("Amus").unwrap();
/// let sens = sensitivities(s, &s.params(), &wrt, &SimConfig::default(), Method::Ad).unwrap();
/// assert_eq!((sens.t.len(), sens.outputs.clone()), (401, vec!["Vdot".to_string(), "Ppl".to_string()]));
/// // At t = 0 the state is given and P_mus(0) = 0: nothing depends on A_mus yet.
/// assert!(sens.d[1][0][0].abs() < 1e-12);
/// ```
pub fn sensitivities(
    s: Scenario,
    params: &super::params::ParamSet,
    wrt: &[SensParam],
    cfg: &SimConfig,
    method: Method,
) -> Result<Sensitivities, PipelineError> {
    let model_err = |source| PipelineError::Model {
        scenario: s,
        source,
    };
    let mut model = LungModel::resolve(s, params, cfg.initial_pel).map_err(model_err)?;
    if cfg.volume {
        model = model.with_relative_volume();
    }
    let grid = cfg.analysis_grid().map_err(model_err)?;
    method
        .sensitivities(&model, &SensParam::indices(wrt), &grid, &cfg.solver)
        .map_err(|source| PipelineError::Sens {
            scenario: s,
            source,
        })
}

/// Computes the sensitivities of one scenario by `method` and analyses them.
///
/// ```
/// use neolung::models::lung::identify::scenario;
/// use neolung::sens::Method;
/// use neolung::models::lung::scenario::Scenario;
/// use neolung::models::lung::SensParam;
/// use neolung::models::lung::simulation::SimConfig;
/// let s = Scenario::LowGrunt;
/// let wrt = SensParam::parse_list("all").unwrap();
/// let r = scenario(s, &s.params(), &wrt, &SimConfig::default(), Method::Ad).unwrap();
/// assert!(r.analysis.numerical_rank <= 20 && !r.analysis.subset.is_empty());
/// ```
pub fn scenario(
    s: Scenario,
    params: &super::params::ParamSet,
    wrt: &[SensParam],
    cfg: &SimConfig,
    method: Method,
) -> Result<ScenarioResult, PipelineError> {
    let sens_err = |source| PipelineError::Sens {
        scenario: s,
        source,
    };
    let sens = sensitivities(s, params, wrt, cfg, method)?;
    let matrix = sens.scaled_matrix(ANALYSIS_WINDOW).map_err(sens_err)?;
    let analysis = analyse(&matrix, ETA).map_err(|source| PipelineError::Ident {
        scenario: s,
        source,
    })?;
    Ok(ScenarioResult {
        scenario: s,
        sens,
        matrix,
        analysis,
    })
}

/// The paper's study: all six scenarios, the 20 analysed parameters, combined.
///
/// ```
/// use neolung::models::lung::identify::all_scenarios;
/// use neolung::sens::Method;
/// use neolung::models::lung::params::MU_INC;
/// use neolung::models::lung::simulation::SimConfig;
/// let (results, combined) = all_scenarios(&SimConfig::default(), Method::Ad).unwrap();
/// assert_eq!(results.len(), 6);
/// let mu_est: Vec<&str> = combined.estimated.iter().map(|&j| MU_INC[j].name()).collect();
/// assert_eq!(mu_est.len(), 6); // the paper's γ, k, R_u,m, R_u,mult, A_mus, d_w
/// ```
pub fn all_scenarios(
    cfg: &SimConfig,
    method: Method,
) -> Result<(Vec<ScenarioResult>, Combined), PipelineError> {
    let wrt: Vec<SensParam> = MU_INC.map(SensParam::Param).to_vec();
    let results = Scenario::ALL
        .iter()
        .map(|&s| scenario(s, &s.params(), &wrt, cfg, method))
        .collect::<Result<Vec<_>, _>>()?;
    let analyses: Vec<Analysis> = results.iter().map(|r| r.analysis.clone()).collect();
    let combined = combine(&analyses);
    Ok((results, combined))
}

/// The three subset methods on one scenario's Ŝ: the paper's SVD/QR, structured correlation
/// (pairs above `threshold` broken), and the Hessian subspace at the scenario's numerical rank
/// (searched exhaustively up to `max_exhaustive` subsets, greedily beyond).
///
/// ```
/// use neolung::models::lung::identify::{SUBSPACE_EXHAUSTIVE, scenario, subsets};
/// use neolung::models::lung::scenario::Scenario;
/// use neolung::models::lung::simulation::SimConfig;
/// use neolung::models::lung::SensParam;
/// use neolung::sens::Method;
/// let wrt = SensParam::parse_list("gamma,k,Rum,Rumult,Amus,dw").unwrap();
/// let r = scenario(Scenario::LowCpap, &Scenario::LowCpap.params(), &wrt, &SimConfig::default(), Method::Ad).unwrap();
/// let s = subsets(&r, 0.95, SUBSPACE_EXHAUSTIVE).unwrap();
/// assert_eq!(s.subspace.subset.len(), r.analysis.numerical_rank);
/// assert!(s.correlation.max_correlation <= 0.95);
/// ```
pub fn subsets(
    r: &ScenarioResult,
    threshold: f64,
    max_exhaustive: usize,
) -> Result<Subsets, PipelineError> {
    let err = |source| PipelineError::Ident {
        scenario: r.scenario,
        source,
    };
    crate::ident::subsets::all(&r.matrix, &r.analysis, threshold, max_exhaustive).map_err(err)
}

pub use crate::ident::subsets::{SUBSPACE_EXHAUSTIVE, Subsets};
