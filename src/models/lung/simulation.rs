//! One forward solve of the model on an output grid, with per-breath summaries
//! (tidal volume, EELV, dynamic lung and chest-wall compliance).
//!
//! ```
//! use neolung::models::lung::simulation::{simulate, SimConfig};
//! use neolung::models::lung::scenario::Scenario;
//! let s = Scenario::HighNone;
//! let sim = simulate(s, &s.params(), &SimConfig::default()).unwrap();
//! let vt = sim.breaths[3].tidal_volume_ml;
//! assert!((vt - 6.0).abs() < 0.2, "V_T = {vt}");
//! ```

use super::{ANALYSIS_WINDOW, LungModel};
use crate::model::{ModelError, ParametricModel, System};
use crate::models::lung::model::{self, Algebraic, Frc, FrcError, ModelParams, N_STATES};
use crate::models::lung::params::{ParamError, ParamSet};
use crate::models::lung::scenario::Scenario;
use crate::ode::{self, IntegrationError, Options, Stats, Trajectory};
use serde::Serialize;
use std::time::Instant;

pub use crate::models::catalogue::InitialPelValue;

/// Where the initial elastic recoil pressure comes from.
///
/// ```
/// use neolung::models::lung::scenario::Scenario;
/// use neolung::models::lung::simulation::{InitialPel, SimConfig, simulate};
/// let s = Scenario::HighNone;
/// let mut cfg = SimConfig::default();
/// cfg.initial_pel = InitialPel::Frc;
/// cfg.t_end = 1.0;
/// let sim = simulate(s, &s.params(), &cfg).unwrap();
/// assert_eq!(sim.initial_pel, sim.frc.pel);
/// let mut cfg = SimConfig::default();
/// cfg.initial_pel = InitialPel::Value(1.2);
/// cfg.t_end = 1.0;
/// assert_eq!(simulate(s, &s.params(), &cfg).unwrap().states[0][2], 1.2);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum InitialPel {
    /// The paper's published value (0.954 high C_w, 2.015 low C_w).
    Published,
    /// The computed static balance (FRC).
    Frc,
    /// A given value (cmH2O).
    Value(f64),
}

impl InitialPel {
    /// Parses `published`, `frc` or a number.
    ///
    /// ```
    /// use neolung::models::lung::simulation::InitialPel;
    /// assert_eq!(InitialPel::parse("frc").unwrap(), InitialPel::Frc);
    /// assert_eq!(InitialPel::parse("1.5").unwrap(), InitialPel::Value(1.5));
    /// assert!(InitialPel::parse("lots").is_err());
    /// ```
    pub fn parse(s: &str) -> Result<InitialPel, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "published" => Ok(InitialPel::Published),
            "frc" => Ok(InitialPel::Frc),
            other => match other.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(InitialPel::Value(v)),
                _ => Err(format!(
                    "initial P_el '{s}' must be 'published', 'frc' or a number (cmH2O)"
                )),
            },
        }
    }
}

/// The simulation settings.
///
/// ```
/// use neolung::ode::Options;
/// use neolung::models::lung::scenario::Scenario;
/// use neolung::models::lung::simulation::{SimConfig, simulate};
/// let mut cfg = SimConfig::default();
/// cfg.t_end = 2.0;
/// cfg.dt_out = 0.1;
/// cfg.solver = Options::with_tolerances(1e-10, 1e-10);
/// let s = Scenario::LowCpap;
/// let sim = simulate(s, &s.params(), &cfg).unwrap();
/// assert_eq!(sim.t.len(), 21);
/// assert_eq!(sim.breaths.len(), 2);
/// ```
#[derive(Clone, Debug, Serialize)]
#[non_exhaustive]
pub struct SimConfig {
    /// End time (s).
    pub t_end: f64,
    /// Output interval (s).
    pub dt_out: f64,
    /// Initial P_el.
    pub initial_pel: InitialPel,
    /// Integrator settings.
    pub solver: Options,
    /// Whether sensitivity analyses observe the volume relative to FRC as well (a third block
    /// of rows after V̇'s and P_pl's).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub volume: bool,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            t_end: 5.0,
            dt_out: 0.01,
            initial_pel: InitialPel::Published,
            solver: Options::default(),
            volume: false,
        }
    }
}

impl SimConfig {
    /// The output grid `0, dt, 2dt, …` up to `t_end` (multiples, not accumulated sums).
    ///
    /// ```
    /// use neolung::models::lung::simulation::SimConfig;
    /// let g = SimConfig::default().grid().unwrap();
    /// assert_eq!((g.len(), g[0], g[500]), (501, 0.0, 5.0));
    /// ```
    pub fn grid(&self) -> Result<Vec<f64>, SimulationError> {
        if !(self.t_end.is_finite() && self.t_end > 0.0) {
            return Err(SimulationError::Config(format!(
                "t-end = {} must be a positive time in seconds",
                self.t_end
            )));
        }
        if !(self.dt_out.is_finite() && self.dt_out > 0.0 && self.dt_out <= self.t_end) {
            return Err(SimulationError::Config(format!(
                "dt-out = {} must be positive and at most t-end = {}",
                self.dt_out, self.t_end
            )));
        }
        let n = (self.t_end / self.dt_out * (1.0 + 1e-12)).floor();
        if n > 1e7 {
            return Err(SimulationError::Config(format!(
                "{n} output points requested; at most 1e7 are allowed"
            )));
        }
        Ok((0..=n as usize).map(|i| i as f64 * self.dt_out).collect())
    }

    /// [`grid`](Self::grid) up to `end` (s) inclusive: what a computation that uses nothing after
    /// `end` solves on. The integrator steps onto each output time and never looks past the
    /// next, so its values at these times are the full grid's, bit for bit.
    ///
    /// ```
    /// use neolung::models::lung::simulation::SimConfig;
    /// let g = SimConfig::default().grid_until(4.0).unwrap();
    /// assert_eq!((g.len(), g[400]), (401, 4.0));
    /// assert_eq!(g, SimConfig::default().grid().unwrap()[..401]);
    /// ```
    pub fn grid_until(&self, end: f64) -> Result<Vec<f64>, SimulationError> {
        let mut grid = self.grid()?;
        grid.retain(|&t| t <= end + 1e-9);
        Ok(grid)
    }

    /// [`grid_until`](Self::grid_until) the end of [`ANALYSIS_WINDOW`]: what every computation
    /// that reads the window alone (Ŝ, pseudo-data) solves on.
    ///
    /// ```
    /// use neolung::models::lung::simulation::SimConfig;
    /// let cfg = SimConfig::default();
    /// assert_eq!(cfg.analysis_grid().unwrap(), cfg.grid_until(4.0).unwrap());
    /// ```
    pub fn analysis_grid(&self) -> Result<Vec<f64>, SimulationError> {
        self.grid_until(ANALYSIS_WINDOW.1)
    }
}

/// Why a simulation failed.
///
/// ```
/// use neolung::models::lung::scenario::Scenario;
/// use neolung::models::lung::simulation::{SimConfig, SimulationError, simulate};
/// let s = Scenario::HighNone;
/// let mut cfg = SimConfig::default();
/// cfg.dt_out = -1.0;
/// let e = simulate(s, &s.params(), &cfg).unwrap_err();
/// assert!(matches!(e, SimulationError::Config(_)));
/// assert!(e.to_string().contains("dt-out = -1"));
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimulationError {
    /// A parameter problem.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// A settings problem.
    #[error("{0}")]
    Config(String),
    /// The static balance failed.
    #[error(transparent)]
    Frc(#[from] FrcError),
    /// The integrator failed.
    #[error(transparent)]
    Integration(#[from] IntegrationError),
    /// The model refused its parameters.
    #[error(transparent)]
    Model(#[from] ModelError),
}

/// Summary of one breath.
///
/// ```
/// use neolung::models::lung::scenario::Scenario;
/// use neolung::models::lung::simulation::{SimConfig, simulate};
/// let s = Scenario::LowNone;
/// let b = simulate(s, &s.params(), &SimConfig::default()).unwrap().breaths[3];
/// assert_eq!((b.index, b.t_start, b.t_end), (4, 3.0, 4.0));
/// assert!((b.tidal_volume_ml - 6.0).abs() < 0.2);
/// assert!(b.lung_compliance.unwrap() > 0.0 && b.eelv_ml > 23.0); // above RV
/// ```
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Breath {
    /// Breath number, 1-based.
    pub index: usize,
    /// Start and end time (s).
    pub t_start: f64,
    /// End time (s).
    pub t_end: f64,
    /// V_T = max V_A − min V_A (ml).
    pub tidal_volume_ml: f64,
    /// End-expiratory lung volume, min V_A (ml).
    pub eelv_ml: f64,
    /// Dynamic lung compliance ΔV_A/ΔP_el between the V_A extremes (ml/cmH2O).
    pub lung_compliance: Option<f64>,
    /// Dynamic chest-wall compliance ΔV_cw/ΔP_cw between the V_cw extremes (ml/cmH2O).
    pub chest_wall_compliance: Option<f64>,
}

/// A finished forward solve.
///
/// ```
/// use neolung::models::lung::params::ParamId;
/// use neolung::models::lung::scenario::Scenario;
/// use neolung::models::lung::simulation::{SimConfig, simulate};
/// let s = Scenario::HighGrunt;
/// let sim = simulate(s, &s.params(), &SimConfig::default()).unwrap();
/// assert_eq!((sim.scenario, sim.params.get(ParamId::Rumult)), (s, 10.0));
/// assert_eq!((sim.states.len(), sim.outputs.len()), (501, 501));
/// assert_eq!(sim.states[0], [0.0, 0.1, 0.954, 0.0]); // the published initial state
/// assert!(sim.stats.kink_restarts > 0); // grunting switches R_u at every V̇ = 0
/// ```
#[derive(Clone, Debug)]
pub struct Simulation {
    /// The scenario solved.
    pub scenario: Scenario,
    /// The parameters used (paper units).
    pub params: ParamSet,
    /// The static balance.
    pub frc: Frc,
    /// The initial P_el used (cmH2O).
    pub initial_pel: f64,
    /// Output times (s).
    pub t: Vec<f64>,
    /// States `[V̇, V_c, P_el, P_ve]` at the output times.
    pub states: Vec<[f64; N_STATES]>,
    /// Algebraic outputs at the output times.
    pub outputs: Vec<Algebraic<f64>>,
    /// Complete breaths within the time span.
    pub breaths: Vec<Breath>,
    /// Integrator work.
    pub stats: Stats,
    /// Wall time of the solve (s).
    pub wall_seconds: f64,
}

/// The initial state `[V̇, V_c, P_el, P_ve] = [0, 0.1 ml, P_el0, 0]`.
///
/// ```
/// assert_eq!(neolung::models::lung::simulation::initial_state(1.5), [0.0, 0.1, 1.5, 0.0]);
/// ```
pub fn initial_state(pel0: f64) -> [f64; N_STATES] {
    [0.0, model::VC_INITIAL_ML, pel0, 0.0]
}

/// Resolves the initial P_el of a configuration.
///
/// ```
/// use neolung::models::lung::model::{frc, ModelParams};
/// use neolung::models::lung::scenario::Scenario;
/// use neolung::models::lung::simulation::{resolve_initial_pel, InitialPel};
/// let s = Scenario::LowNone;
/// let f = frc(&ModelParams::from_set(&s.params())).unwrap();
/// assert_eq!(resolve_initial_pel(s, &f, InitialPel::Frc), f.pel);
/// assert_eq!(resolve_initial_pel(s, &f, InitialPel::Published), s.published_pel0());
/// ```
pub fn resolve_initial_pel(scenario: Scenario, frc: &Frc, initial: InitialPel) -> f64 {
    match initial {
        InitialPel::Published => scenario.published_pel0(),
        InitialPel::Frc => frc.pel,
        InitialPel::Value(v) => v,
    }
}

/// Simulates `params` (a scenario's table with any user overrides) on the configured grid.
///
/// ```
/// use neolung::models::lung::scenario::Scenario;
/// use neolung::models::lung::simulation::{simulate, SimConfig};
/// let s = Scenario::HighNone;
/// let sim = simulate(s, &s.params(), &SimConfig::default()).unwrap();
/// assert_eq!(sim.t.len(), 501);
/// let vt = sim.breaths.last().unwrap().tidal_volume_ml;
/// assert!((vt - 6.0).abs() < 0.2, "V_T = {vt}");
/// ```
pub fn simulate(
    scenario: Scenario,
    params: &ParamSet,
    cfg: &SimConfig,
) -> Result<Simulation, SimulationError> {
    let grid = cfg.grid()?;
    simulate_at(scenario, params, &grid, cfg)
}

/// [`simulate`] at given output times (non-decreasing, from t = 0 on; `cfg`'s grid unused).
///
/// ```
/// use neolung::models::lung::scenario::Scenario;
/// use neolung::models::lung::simulation::{simulate_at, SimConfig};
/// let s = Scenario::LowCpap;
/// let sim = simulate_at(s, &s.params(), &[0.0, 2.5, 4.0], &SimConfig::default()).unwrap();
/// assert_eq!(sim.t, vec![0.0, 2.5, 4.0]);
/// ```
pub fn simulate_at(
    scenario: Scenario,
    params: &ParamSet,
    grid: &[f64],
    cfg: &SimConfig,
) -> Result<Simulation, SimulationError> {
    simulate_inner(scenario, params, grid, cfg, false).map(|(sim, _)| sim)
}

/// A real solve with its accepted steps kept, so that exact sensitivities of this very solve can
/// be computed afterwards for a fraction of a dual solve's work
/// ([`sens::ad::sensitivities_along`](crate::sens::ad::sensitivities_along)).
///
/// ```
/// use neolung::models::lung::scenario::Scenario;
/// use neolung::models::lung::simulation::{SimConfig, simulate, simulate_recorded};
/// let s = Scenario::LowGrunt;
/// let cfg = SimConfig::default();
/// let grid = cfg.grid().unwrap();
/// let rec = simulate_recorded(s, &s.params(), &grid, &cfg).unwrap();
/// // Recording does not change the solve.
/// assert_eq!(rec.simulation.states, simulate(s, &s.params(), &cfg).unwrap().states);
/// ```
#[derive(Clone, Debug)]
pub struct RecordedSimulation {
    /// The solve.
    pub simulation: Simulation,
    trajectory: Trajectory<N_STATES>,
}

impl RecordedSimulation {
    /// The accepted steps of the solve.
    ///
    /// ```
    /// use neolung::models::lung::scenario::Scenario;
    /// use neolung::models::lung::simulation::{SimConfig, simulate_recorded};
    /// let s = Scenario::HighCpap;
    /// let rec = simulate_recorded(s, &s.params(), &[0.0, 1.0], &SimConfig::default()).unwrap();
    /// assert!(rec.trajectory().steps() > 10);
    /// ```
    pub fn trajectory(&self) -> &Trajectory<N_STATES> {
        &self.trajectory
    }
}

/// [`simulate_at`], keeping the accepted steps.
///
/// ```
/// use neolung::models::lung::params::ParamSet;
/// use neolung::models::lung::scenario::Scenario;
/// use neolung::models::lung::simulation::{simulate_recorded, SimConfig};
/// let s = Scenario::LowNone;
/// let grid: Vec<f64> = (0..=100).map(|i| 0.01 * i as f64).collect();
/// let rec = simulate_recorded(s, &s.params(), &grid, &SimConfig::default()).unwrap();
/// assert_eq!(rec.trajectory().steps(), rec.simulation.stats.steps);
/// ```
pub fn simulate_recorded(
    scenario: Scenario,
    params: &ParamSet,
    grid: &[f64],
    cfg: &SimConfig,
) -> Result<RecordedSimulation, SimulationError> {
    let (simulation, trajectory) = simulate_inner(scenario, params, grid, cfg, true)?;
    let trajectory = trajectory
        .ok_or_else(|| SimulationError::Config("the solve kept no record of its steps".into()))?;
    Ok(RecordedSimulation {
        simulation,
        trajectory,
    })
}

fn simulate_inner(
    scenario: Scenario,
    params: &ParamSet,
    grid: &[f64],
    cfg: &SimConfig,
    record: bool,
) -> Result<(Simulation, Option<Trajectory<N_STATES>>), SimulationError> {
    let start = Instant::now();
    params.check_consistency()?;
    let mp = ModelParams::from_set(params);
    let frc = model::frc(&mp)?;
    let pel0 = resolve_initial_pel(scenario, &frc, cfg.initial_pel);
    let lung = LungModel::new(params, pel0);
    let sys = System::new(&lung, lung.constants(&lung.parameter_values())?);
    let y0 = lung.initial_state(sys.constants());
    let (sol, trajectory) = if record {
        let (sol, tr) = ode::solve_recorded(&sys, 0.0, y0, grid, &cfg.solver)?;
        (sol, Some(tr))
    } else {
        (ode::solve(&sys, 0.0, y0, grid, &cfg.solver)?, None)
    };
    let mut outputs = Vec::with_capacity(sol.y.len());
    for (t, y) in sol.t.iter().zip(&sol.y) {
        let (_, alg) = model::evaluate(&mp, *t, y).map_err(|e| {
            SimulationError::Config(format!("output at t = {t} outside the domain: {e}"))
        })?;
        outputs.push(alg);
    }
    let period = 60.0 / params.get(crate::models::lung::params::ParamId::RR);
    let breaths = breath_summaries(&sol.t, &sol.y, &outputs, period);
    let sim = Simulation {
        scenario,
        params: params.clone(),
        frc,
        initial_pel: pel0,
        t: sol.t,
        states: sol.y,
        outputs,
        breaths,
        stats: sol.stats,
        wall_seconds: start.elapsed().as_secs_f64(),
    };
    Ok((sim, trajectory))
}

/// Per-breath summaries of every complete breath `[(b−1)T, bT]` on the grid.
///
/// ```
/// use neolung::models::lung::scenario::Scenario;
/// use neolung::models::lung::simulation::{SimConfig, breath_summaries, simulate};
/// let s = Scenario::HighNone;
/// let sim = simulate(s, &s.params(), &SimConfig::default()).unwrap();
/// // Breaths of 0.5 s: twice as many summaries over the same grid.
/// let halves = breath_summaries(&sim.t, &sim.states, &sim.outputs, 0.5);
/// assert_eq!((sim.breaths.len(), halves.len()), (5, 10));
/// assert!(breath_summaries(&[], &[], &[], 1.0).is_empty());
/// ```
pub fn breath_summaries(
    t: &[f64],
    y: &[[f64; N_STATES]],
    out: &[Algebraic<f64>],
    period: f64,
) -> Vec<Breath> {
    let mut breaths = Vec::new();
    let Some(&t_last) = t.last() else {
        return breaths;
    };
    let tol = 1e-9 * period;
    let mut b = 1;
    while b as f64 * period <= t_last + tol {
        let (ts, te) = ((b - 1) as f64 * period, b as f64 * period);
        // The samples of this breath, zipped so that unequal lengths cannot index out of range.
        let samples: Vec<(&[f64; N_STATES], &Algebraic<f64>)> = t
            .iter()
            .zip(y.iter().zip(out))
            .filter(|(ti, _)| **ti >= ts - tol && **ti <= te + tol)
            .map(|(_, s)| s)
            .collect();
        let extremes = |f: &dyn Fn(&Algebraic<f64>) -> f64| {
            let by = |a: &&(&[f64; N_STATES], &Algebraic<f64>),
                      b: &&(&[f64; N_STATES], &Algebraic<f64>)| {
                f(a.1).total_cmp(&f(b.1))
            };
            Some((*samples.iter().min_by(by)?, *samples.iter().max_by(by)?))
        };
        if samples.len() >= 3
            && let (Some((amin, amax)), Some((wmin, wmax))) =
                (extremes(&|o| o.va), extremes(&|o| o.vcw))
        {
            let ratio = |dv: f64, dp: f64| (dp.abs() > 1e-12).then(|| dv / dp);
            breaths.push(Breath {
                index: b,
                t_start: ts,
                t_end: te,
                tidal_volume_ml: amax.1.va - amin.1.va,
                eelv_ml: amin.1.va,
                lung_compliance: ratio(amax.1.va - amin.1.va, amax.0[2] - amin.0[2]),
                chest_wall_compliance: ratio(wmax.1.vcw - wmin.1.vcw, wmax.1.pcw - wmin.1.pcw),
            });
        }
        b += 1;
    }
    breaths
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_is_exact_multiples() {
        let g = SimConfig::default().grid().unwrap();
        assert_eq!(g.len(), 501);
        assert_eq!(g[200], 2.0);
        assert_eq!(g[500], 5.0);
        let bad = SimConfig {
            dt_out: 0.0,
            ..SimConfig::default()
        };
        assert!(bad.grid().is_err());
    }

    #[test]
    fn initial_pel_parses() {
        assert_eq!(InitialPel::parse("frc").unwrap(), InitialPel::Frc);
        assert_eq!(InitialPel::parse("1.5").unwrap(), InitialPel::Value(1.5));
        assert!(InitialPel::parse("abc").is_err());
    }
}
