//! From a scenario to its identifiable subset: sensitivities (exact or finite-difference), the
//! scaled matrix Ŝ, and the [`analyse`] of it; and the six scenarios combined.

use super::{Analysis, Combined, IdentError, analyse, combine};
use crate::lung::params::MU_INC;
use crate::lung::scenario::Scenario;
use crate::lung::simulation::SimConfig;
use crate::sens::fd::FdOptions;
use crate::sens::{SensError, SensParam, Sensitivities, ad, fd};
use serde::Serialize;

/// The paper's rank cutoff η = 10·ε_FD = 1e-3.
pub const ETA: f64 = 1e-3;

/// How sensitivities are computed.
///
/// ```
/// use neolung::ident::pipeline::{Method, scenario};
/// use neolung::lung::scenario::Scenario;
/// use neolung::sens::SensParam;
/// use neolung::sens::fd::FdOptions;
/// use neolung::lung::simulation::SimConfig;
/// let s = Scenario::HighNone;
/// let wrt = SensParam::parse_list("Amus,dw").unwrap();
/// let ad = scenario(s, &s.params(), &wrt, &SimConfig::default(), Method::Ad).unwrap();
/// let fd = scenario(s, &s.params(), &wrt, &SimConfig::default(), Method::Fd(FdOptions::default())).unwrap();
/// // The same subset either way here; the matrices differ by the FD truncation error.
/// assert_eq!(ad.analysis.subset.len(), fd.analysis.subset.len());
/// assert!((&ad.matrix - &fd.matrix).norm() < 1e-2 * ad.matrix.norm());
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Exact, from dual numbers.
    Ad,
    /// Finite differences.
    Fd(FdOptions),
}

impl Method {
    /// `ad`, `fd` (forward) or `central`.
    ///
    /// ```
    /// use neolung::ident::pipeline::Method;
    /// use neolung::sens::fd::{FdOptions, Scheme};
    /// assert_eq!(Method::Ad.name(), "ad");
    /// assert_eq!(Method::Fd(FdOptions::default()).name(), "fd");
    /// let central = FdOptions { scheme: Scheme::Central, ..FdOptions::default() };
    /// assert_eq!(Method::Fd(central).name(), "central");
    /// ```
    pub fn name(&self) -> &'static str {
        match self {
            Method::Ad => "ad",
            Method::Fd(o) if o.scheme == fd::Scheme::Central => "central",
            Method::Fd(_) => "fd",
        }
    }
}

/// A pipeline failure.
///
/// ```
/// use neolung::ident::pipeline::{Method, PipelineError, scenario};
/// use neolung::ode::Options;
/// use neolung::lung::scenario::Scenario;
/// use neolung::sens::SensParam;
/// use neolung::lung::simulation::SimConfig;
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
/// use neolung::ident::pipeline::{Method, scenario};
/// use neolung::lung::scenario::Scenario;
/// use neolung::sens::SensParam;
/// use neolung::lung::simulation::SimConfig;
/// let s = Scenario::LowCpap;
/// let wrt = SensParam::parse_list("gamma,k,Amus").unwrap();
/// let r = scenario(s, &s.params(), &wrt, &SimConfig::default(), Method::Ad).unwrap();
/// assert_eq!((r.matrix.nrows(), r.matrix.ncols()), (400, 3));
/// assert_eq!(r.sens.params, wrt);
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

/// Computes the sensitivities of one scenario by `method` and analyses them.
///
/// ```
/// use neolung::ident::pipeline::{scenario, Method};
/// use neolung::lung::scenario::Scenario;
/// use neolung::sens::SensParam;
/// use neolung::lung::simulation::SimConfig;
/// let s = Scenario::LowGrunt;
/// let wrt = SensParam::parse_list("all").unwrap();
/// let r = scenario(s, &s.params(), &wrt, &SimConfig::default(), Method::Ad).unwrap();
/// assert!(r.analysis.numerical_rank <= 20 && !r.analysis.subset.is_empty());
/// ```
pub fn scenario(
    s: Scenario,
    params: &crate::lung::params::ParamSet,
    wrt: &[SensParam],
    cfg: &SimConfig,
    method: Method,
) -> Result<ScenarioResult, PipelineError> {
    let sens_err = |source| PipelineError::Sens {
        scenario: s,
        source,
    };
    let sens = match method {
        Method::Ad => ad::sensitivities(s, params, wrt, cfg),
        Method::Fd(o) => fd::sensitivities(s, params, wrt, cfg, &o),
    }
    .map_err(sens_err)?;
    let matrix = sens.scaled_matrix().map_err(sens_err)?;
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
/// use neolung::ident::pipeline::{all_scenarios, Method};
/// use neolung::lung::params::MU_INC;
/// use neolung::lung::simulation::SimConfig;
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
