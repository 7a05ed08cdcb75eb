//! Parameter sensitivities of the model outputs: exact ones from dual numbers pushed through the
//! integrator ([`ad`]), and the paper's finite differences as the comparison path ([`fd`]).
//!
//! Both give *relative* sensitivities `μ_j ∂y/∂μ_j` (the derivative with respect to ln μ_j) of the
//! airflow V̇ and the pleural pressure P_pl at every output time, and both build the paper's scaled
//! matrix Ŝ on the analysis window with [`Sensitivities::scaled_matrix`].
//!
//! ```
//! use neolung::sens::{ad, SensParam};
//! use neolung::lung::scenario::Scenario;
//! use neolung::lung::simulation::SimConfig;
//! let s = Scenario::LowNone;
//! let sens = ad::sensitivities(s, &s.params(), &[SensParam::parse("gamma").unwrap()],
//!     &SimConfig::default()).unwrap();
//! let m = sens.scaled_matrix().unwrap();
//! assert_eq!((m.nrows(), m.ncols()), (400, 1));
//! ```
// Indices run over the window's sample indices, taken from the same `t` the rows align with.
#![allow(clippy::indexing_slicing)]

pub mod ad;
pub mod fd;

use crate::lung::params::{MU_INC, ParamError, ParamId, ParamSet};
use crate::lung::simulation::SimulationError;
use crate::ode::Stats;
use nalgebra::DMatrix;
use std::fmt;

/// A quantity sensitivities are taken with respect to.
///
/// ```
/// use neolung::lung::params::ParamId;
/// use neolung::sens::SensParam;
/// assert_eq!(SensParam::Param(ParamId::Ku).to_string(), "Ku");
/// assert_eq!(SensParam::InitialPel.to_string(), "Pel0");
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SensParam {
    /// One of the 20 analysed parameters.
    Param(ParamId),
    /// The initial elastic recoil pressure P_el(0) (name `Pel0`).
    InitialPel,
}

impl fmt::Display for SensParam {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SensParam::Param(p) => f.write_str(p.name()),
            SensParam::InitialPel => f.write_str("Pel0"),
        }
    }
}

/// Why a sensitivity computation could not run.
///
/// ```
/// use neolung::sens::{SensError, SensParam};
/// assert!(matches!(SensParam::parse("TLC"), Err(SensError::Invalid(_)))); // fixed, not analysed
/// assert!(matches!(SensParam::parse("TLCC"), Err(SensError::Param(_)))); // not in the table
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SensError {
    /// A bad parameter name or list.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// A parameter that cannot be analysed.
    #[error("{0}")]
    Invalid(String),
    /// The simulation failed.
    #[error(transparent)]
    Simulation(#[from] SimulationError),
}

impl SensParam {
    /// Parses a name: one of the 20 analysed parameters, or `Pel0`.
    ///
    /// ```
    /// use neolung::lung::params::ParamId;
    /// use neolung::sens::SensParam;
    /// assert_eq!(SensParam::parse("Pel0").unwrap(), SensParam::InitialPel);
    /// assert_eq!(SensParam::parse("gamma").unwrap(), SensParam::Param(ParamId::gamma));
    /// ```
    pub fn parse(name: &str) -> Result<SensParam, SensError> {
        if name.trim().eq_ignore_ascii_case("pel0") {
            return Ok(SensParam::InitialPel);
        }
        let id = ParamId::from_name(name)?;
        if !id.is_analysed() {
            return Err(SensError::Invalid(format!(
                "{id} is not one of the 20 analysed parameters (μ_inc: {}); sensitivities are \
                 taken with respect to those or Pel0",
                MU_INC.map(|p| p.name()).join(" ")
            )));
        }
        Ok(SensParam::Param(id))
    }

    /// Parses `all` (the 20 of μ_inc in the paper's order) or a comma-separated list without
    /// repetitions.
    ///
    /// ```
    /// use neolung::sens::SensParam;
    /// assert_eq!(SensParam::parse_list("all").unwrap().len(), 20);
    /// assert_eq!(SensParam::parse_list("Amus,Pel0").unwrap().len(), 2);
    /// assert!(SensParam::parse_list("Amus,TLC").is_err()); // TLC is fixed, not analysed
    /// ```
    pub fn parse_list(list: &str) -> Result<Vec<SensParam>, SensError> {
        if list.trim().eq_ignore_ascii_case("all") {
            return Ok(MU_INC.map(SensParam::Param).to_vec());
        }
        let mut out: Vec<SensParam> = Vec::new();
        for name in list.split(',').filter(|s| !s.trim().is_empty()) {
            let p = SensParam::parse(name)?;
            if out.contains(&p) {
                return Err(SensError::Invalid(format!("parameter {p} is listed twice")));
            }
            out.push(p);
        }
        if out.is_empty() {
            return Err(SensError::Invalid(format!("no parameters in '{list}'")));
        }
        if out.len() > ad::MAX_PARAMS {
            return Err(SensError::Invalid(format!(
                "{} parameters given; at most {} (the 20 analysed and Pel0)",
                out.len(),
                ad::MAX_PARAMS
            )));
        }
        Ok(out)
    }

    /// The current value (paper units; cmH2O for `Pel0`).
    ///
    /// ```
    /// use neolung::lung::params::{ParamId, ParamSet};
    /// use neolung::sens::SensParam;
    /// let p = ParamSet::nominal();
    /// assert_eq!(SensParam::Param(ParamId::k).value(&p, 1.5), p.get(ParamId::k));
    /// assert_eq!(SensParam::InitialPel.value(&p, 1.5), 1.5);
    /// ```
    pub fn value(self, params: &ParamSet, pel0: f64) -> f64 {
        match self {
            SensParam::Param(p) => params.get(p),
            SensParam::InitialPel => pel0,
        }
    }
}

/// Start and end (exclusive) of the analysis window: breaths 3 and 4, t = 2.00 … 3.99 s.
pub const ANALYSIS_WINDOW: (f64, f64) = (2.0, 4.0);

/// Relative sensitivities of V̇ and P_pl along a trajectory.
///
/// ```
/// use neolung::sens::{SensParam, ad};
/// use neolung::lung::scenario::Scenario;
/// use neolung::lung::simulation::SimConfig;
/// let s = Scenario::HighNone;
/// let wrt = SensParam::parse_list("Amus").unwrap();
/// let sens = ad::sensitivities(s, &s.params(), &wrt, &SimConfig::default()).unwrap();
/// assert_eq!(sens.t.len(), 501); // t = 0, 0.01, …, 5
/// assert_eq!((sens.d_vdot[250].len(), sens.d_ppl.len()), (1, 501));
/// // At t = 0 the state is given and P_mus(0) = 0: nothing depends on A_mus yet.
/// assert!(sens.d_ppl[0][0].abs() < 1e-12);
/// ```
#[derive(Clone, Debug)]
pub struct Sensitivities {
    /// The parameters, one column each.
    pub params: Vec<SensParam>,
    /// Output times (s).
    pub t: Vec<f64>,
    /// Airflow V̇ (ml/s) at the output times.
    pub vdot: Vec<f64>,
    /// Pleural pressure P_pl (cmH2O) at the output times.
    pub ppl: Vec<f64>,
    /// `d_vdot[i][j] = μ_j ∂V̇(t_i)/∂μ_j`.
    pub d_vdot: Vec<Vec<f64>>,
    /// `d_ppl[i][j] = μ_j ∂P_pl(t_i)/∂μ_j`.
    pub d_ppl: Vec<Vec<f64>>,
    /// Integrator work (summed over all solves for finite differences).
    pub stats: Stats,
    /// Wall time (s).
    pub wall_seconds: f64,
}

impl Sensitivities {
    /// Indices of the output times in the analysis window.
    ///
    /// ```
    /// use neolung::sens::{SensParam, ad};
    /// use neolung::lung::scenario::Scenario;
    /// use neolung::lung::simulation::SimConfig;
    /// let s = Scenario::HighNone;
    /// let sens = ad::sensitivities(s, &s.params(), &SensParam::parse_list("k").unwrap(), &SimConfig::default()).unwrap();
    /// let w = sens.window();
    /// assert_eq!(w.len(), 200);
    /// assert_eq!((sens.t[w[0]], sens.t[w[199]]), (2.0, 3.99));
    /// ```
    pub fn window(&self) -> Vec<usize> {
        let (a, b) = ANALYSIS_WINDOW;
        (0..self.t.len())
            .filter(|&i| self.t[i] >= a - 1e-9 && self.t[i] < b - 1e-9)
            .collect()
    }

    /// Max |V̇| and max |P_pl| over the analysis window (the fixed output scales).
    ///
    /// ```
    /// use neolung::sens::{SensParam, ad};
    /// use neolung::lung::scenario::Scenario;
    /// use neolung::lung::simulation::SimConfig;
    /// let s = Scenario::HighNone;
    /// let sens = ad::sensitivities(s, &s.params(), &SensParam::parse_list("k").unwrap(), &SimConfig::default()).unwrap();
    /// let (sv, sp) = sens.output_scales();
    /// let w = sens.window();
    /// assert_eq!(sv, w.iter().map(|&i| sens.vdot[i].abs()).fold(0.0, f64::max));
    /// assert!(sv > 0.0 && sp > 0.0);
    /// ```
    pub fn output_scales(&self) -> (f64, f64) {
        let w = self.window();
        let m = |v: &[f64]| w.iter().map(|&i| v[i].abs()).fold(0.0, f64::max);
        (m(&self.vdot), m(&self.ppl))
    }

    /// The paper's scaled relative sensitivity matrix Ŝ: rows V̇(t_1…t_2N) then P_pl(t_1…t_2N)
    /// on the analysis window, each output divided by its max |value|, columns `μ_j ∂ŷ/∂μ_j`.
    ///
    /// ```
    /// use neolung::sens::{SensParam, ad};
    /// use neolung::lung::scenario::Scenario;
    /// use neolung::lung::simulation::SimConfig;
    /// let s = Scenario::LowGrunt;
    /// let sens = ad::sensitivities(s, &s.params(), &SensParam::parse_list("Rum,Iu").unwrap(), &SimConfig::default()).unwrap();
    /// let m = sens.scaled_matrix().unwrap();
    /// let (sv, _) = sens.output_scales();
    /// let w = sens.window();
    /// assert_eq!(m[(0, 1)], sens.d_vdot[w[0]][1] / sv); // row 0: V̇(2.00), column 1: I_u
    /// assert_eq!(m.nrows(), 2 * w.len());
    /// ```
    pub fn scaled_matrix(&self) -> Result<DMatrix<f64>, SensError> {
        self.scaled_matrix_with(self.output_scales())
    }

    /// Ŝ with given output scales (to hold the nominal scales fixed across computations).
    ///
    /// ```
    /// use neolung::sens::{SensParam, ad};
    /// use neolung::lung::scenario::Scenario;
    /// use neolung::lung::simulation::SimConfig;
    /// let s = Scenario::HighNone;
    /// let sens = ad::sensitivities(s, &s.params(), &SensParam::parse_list("dw").unwrap(), &SimConfig::default()).unwrap();
    /// let (sv, sp) = sens.output_scales();
    /// let doubled = sens.scaled_matrix_with((2.0 * sv, 2.0 * sp)).unwrap();
    /// assert!((doubled * 2.0 - sens.scaled_matrix().unwrap()).norm() < 1e-14);
    /// ```
    pub fn scaled_matrix_with(&self, (sv, sp): (f64, f64)) -> Result<DMatrix<f64>, SensError> {
        let w = self.window();
        if w.is_empty() {
            return Err(SensError::Invalid(format!(
                "no output times in the analysis window t = {} … {} s (simulate at least to 4 s)",
                ANALYSIS_WINDOW.0, ANALYSIS_WINDOW.1
            )));
        }
        if !(sv > 0.0 && sp > 0.0) {
            return Err(SensError::Invalid(
                "an output is identically zero on the analysis window; it cannot be scaled".into(),
            ));
        }
        let m = w.len();
        let n = self.params.len();
        Ok(DMatrix::from_fn(2 * m, n, |r, j| {
            if r < m {
                self.d_vdot[w[r]][j] / sv
            } else {
                self.d_ppl[w[r - m]][j] / sp
            }
        }))
    }
}
