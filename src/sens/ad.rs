//! Exact forward sensitivities: each parameter (and optionally P_el(0)) carries one dual
//! direction seeded with its own value, so the derivative parts are `μ_j ∂y/∂μ_j` directly and
//! well scaled for the integrator's error control. The integrator solves them exactly
//! (staggered direct); no finite differencing anywhere in this path.
//!
//! Derivative sizes are compile-time (`DualSVec64<M>`, stack, `Copy`): 6, 7 and 20 (μ_est,
//! μ_est + 1, μ_inc) and 21 (μ_inc + P_el(0)) exactly; any other set is padded with zero
//! directions to the next compiled size in [`SIZES`], which costs far less than a heap-allocated
//! `DualDVec64` would.
// Indices run over const-size arrays: N_PARAMS parameters, N_STATES states, M directions.
#![allow(clippy::indexing_slicing)]

use super::{SensError, SensParam, Sensitivities};
use crate::lung::model::{self, ModelParams, N_STATES};
use crate::lung::params::{N_PARAMS, ParamSet};
use crate::lung::scenario::Scenario;
use crate::lung::simulation::{
    LungSystem, RecordedSimulation, SimConfig, SimulationError, WideStage, initial_state,
    resolve_initial_pel,
};
use crate::ode;
use crate::ode::Trajectory;
use crate::scalar::Scalar;
use num_dual::DualSVec64;
use std::time::Instant;

/// Most directions in one solve: the 20 analysed parameters and P_el(0).
pub const MAX_PARAMS: usize = 21;

/// The compiled derivative sizes.
pub const SIZES: [usize; 10] = [1, 2, 4, 6, 7, 8, 12, 16, 20, 21];

/// Exact relative sensitivities of `params` (paper values of a scenario with any overrides) with
/// respect to `wrt`, on the grid of `cfg`, with the integrator's sensitivity error control as set
/// in `cfg.solver`.
///
/// ```
/// use neolung::lung::params::ParamId;
/// use neolung::lung::scenario::Scenario;
/// use neolung::sens::{ad, SensParam};
/// use neolung::lung::simulation::SimConfig;
/// let s = Scenario::LowNone;
/// let wrt = [SensParam::Param(ParamId::Amus), SensParam::Param(ParamId::dw)];
/// let sens = ad::sensitivities(s, &s.params(), &wrt, &SimConfig::default()).unwrap();
/// let m = sens.scaled_matrix().unwrap();
/// assert_eq!((m.nrows(), m.ncols()), (400, 2));
/// ```
pub fn sensitivities(
    scenario: Scenario,
    params: &ParamSet,
    wrt: &[SensParam],
    cfg: &SimConfig,
) -> Result<Sensitivities, SensError> {
    let grid = cfg.grid()?;
    sensitivities_at(scenario, params, wrt, &grid, cfg)
}

/// [`sensitivities`] at given output times (non-decreasing, from t = 0 on; `cfg`'s grid unused).
///
/// ```
/// use neolung::lung::params::ParamId;
/// use neolung::lung::scenario::Scenario;
/// use neolung::sens::{SensParam, ad};
/// use neolung::ode::Options;
/// use neolung::lung::simulation::{SimConfig, simulate_at};
/// let s = Scenario::HighNone;
/// // Tight tolerances, so that the difference quotient is not swamped by the solver's error.
/// let cfg = SimConfig { solver: Options::with_tolerances(1e-12, 1e-12), ..SimConfig::default() };
/// let times = [2.5];
/// let sens = ad::sensitivities_at(s, &s.params(), &[SensParam::Param(ParamId::Rum)], &times, &cfg).unwrap();
/// // Against a central difference of two independent solves (R_u,m ± 0.1 %).
/// let at = |rum: f64| {
///     let mut p = s.params();
///     p.set(ParamId::Rum, rum).unwrap();
///     simulate_at(s, &p, &times, &cfg).unwrap().states[0][0]
/// };
/// let (mu, h) = (20.0, 20.0 * 1e-3);
/// let central = mu * (at(mu + h) - at(mu - h)) / (2.0 * h);
/// assert!((sens.d_vdot[0][0] - central).abs() < 1e-5 * central.abs().max(1.0));
/// ```
pub fn sensitivities_at(
    scenario: Scenario,
    params: &ParamSet,
    wrt: &[SensParam],
    times: &[f64],
    cfg: &SimConfig,
) -> Result<Sensitivities, SensError> {
    dispatch(scenario, params, wrt, Path::Direct(times), cfg)
}

/// Exact sensitivities of a recorded real solve, along its own steps: the same numbers as
/// [`sensitivities_at`] with `cfg.solver.sens_error_control` off (bit for bit), without repeating
/// the Newton iterations. This is how a fit gets the Jacobian of a trial it has already solved.
///
/// ```
/// use neolung::lung::params::ParamId;
/// use neolung::lung::scenario::Scenario;
/// use neolung::sens::{ad, SensParam};
/// use neolung::lung::simulation::{simulate_recorded, SimConfig};
/// let s = Scenario::HighNone;
/// let mut cfg = SimConfig::default();
/// cfg.solver.sens_error_control = false;
/// let grid: Vec<f64> = (0..=200).map(|i| 0.01 * i as f64).collect();
/// let rec = simulate_recorded(s, &s.params(), &grid, &cfg).unwrap();
/// let wrt = [SensParam::Param(ParamId::Amus)];
/// let along = ad::sensitivities_along(&rec, &wrt, &cfg).unwrap();
/// let direct = ad::sensitivities_at(s, &s.params(), &wrt, &grid, &cfg).unwrap();
/// assert_eq!(along.d_vdot, direct.d_vdot);
/// ```
pub fn sensitivities_along(
    recorded: &RecordedSimulation,
    wrt: &[SensParam],
    cfg: &SimConfig,
) -> Result<Sensitivities, SensError> {
    let sim = &recorded.simulation;
    let path = Path::Replay(recorded.trajectory(), sim.initial_pel);
    dispatch(sim.scenario, &sim.params, wrt, path, cfg)
}

/// How the dual solve runs: stepping on its own to output times, or along recorded steps (with
/// the initial P_el the recording used).
#[derive(Clone, Copy)]
enum Path<'a> {
    Direct(&'a [f64]),
    Replay(&'a Trajectory<N_STATES>, f64),
}

fn dispatch(
    scenario: Scenario,
    params: &ParamSet,
    wrt: &[SensParam],
    path: Path<'_>,
    cfg: &SimConfig,
) -> Result<Sensitivities, SensError> {
    let n = wrt.len();
    let args = (scenario, params, wrt, path, cfg);
    match n {
        0 => Err(SensError::Invalid("no parameters to differentiate".into())),
        1 => solve::<1, 5>(args),
        2 => solve::<2, 6>(args),
        3..=4 => solve::<4, 8>(args),
        5..=6 => solve::<6, 10>(args),
        7 => solve::<7, 11>(args),
        8 => solve::<8, 12>(args),
        9..=12 => solve::<12, 16>(args),
        13..=16 => solve::<16, 20>(args),
        17..=20 => solve::<20, 24>(args),
        21 => solve::<21, 25>(args),
        _ => Err(SensError::Invalid(format!(
            "{n} parameters; at most {MAX_PARAMS}"
        ))),
    }
}

type SolveArgs<'a> = (
    Scenario,
    &'a ParamSet,
    &'a [SensParam],
    Path<'a>,
    &'a SimConfig,
);

/// The parameter values, each one of `wrt` seeded in direction `offset` + its position there.
fn seeded<const M: usize>(
    params: &ParamSet,
    wrt: &[SensParam],
    offset: usize,
) -> [DualSVec64<M>; N_PARAMS] {
    std::array::from_fn(|i| {
        let id = crate::lung::params::ParamId::ALL[i];
        let direction = wrt.iter().position(|&q| q == SensParam::Param(id));
        seed::<M>(params.values()[i], direction.map(|j| offset + j))
    })
}

fn seed<const M: usize>(value: f64, direction: Option<usize>) -> DualSVec64<M> {
    match direction {
        Some(j) => {
            let mut d = [0.0; M];
            d[j] = value;
            DualSVec64::<M>::from_parts(value, &d)
        }
        None => DualSVec64::<M>::from(value),
    }
}

/// A solve in `DualSVec64<M>`, its stage derivatives in one `DualSVec64<K>` evaluation
/// (`K = M + N_STATES`).
fn solve<const M: usize, const K: usize>(
    (scenario, params, wrt, path, cfg): SolveArgs<'_>,
) -> Result<Sensitivities, SensError> {
    let start = Instant::now();
    params.check_consistency().map_err(SimulationError::from)?;
    let pel0 = match path {
        Path::Direct(_) => {
            let frc = model::frc(&ModelParams::from_set(params)).map_err(SimulationError::from)?;
            resolve_initial_pel(scenario, &frc, cfg.initial_pel)
        }
        Path::Replay(_, pel0) => pel0,
    };
    let dir = |p: SensParam| wrt.iter().position(|&q| q == p);
    let mp = ModelParams::from_values(&seeded::<M>(params, wrt, 0));
    // The same constants with the parameter directions after the N_STATES state directions.
    let wide = seeded::<K>(params, wrt, N_STATES);
    let y0_re = initial_state(pel0);
    let y0: [DualSVec64<M>; N_STATES] = std::array::from_fn(|i| {
        if i == 2 {
            seed::<M>(pel0, dir(SensParam::InitialPel))
        } else {
            DualSVec64::<M>::from(y0_re[i])
        }
    });
    let mut sys = LungSystem::new(mp);
    if let Some(w) = WideStage::<M, K>::new(ModelParams::from_values(&wide)) {
        sys = sys.with_stage_derivatives(Box::new(w));
    }
    let sol = match path {
        Path::Direct(grid) => ode::solve(&sys, 0.0, y0, grid, &cfg.solver),
        Path::Replay(trajectory, _) => ode::replay(&sys, y0, trajectory, &cfg.solver),
    }
    .map_err(SimulationError::from)?;
    let n = wrt.len();
    let mut out = Sensitivities {
        params: wrt.to_vec(),
        t: sol.t.clone(),
        vdot: Vec::with_capacity(sol.t.len()),
        ppl: Vec::with_capacity(sol.t.len()),
        d_vdot: Vec::with_capacity(sol.t.len()),
        d_ppl: Vec::with_capacity(sol.t.len()),
        stats: sol.stats,
        wall_seconds: 0.0,
    };
    for (t, y) in sol.t.iter().zip(&sol.y) {
        let (_, alg) = model::evaluate(sys.params(), *t, y).map_err(|e| {
            SimulationError::Config(format!("output at t = {t} outside the domain: {e}"))
        })?;
        out.vdot.push(y[0].re);
        out.ppl.push(alg.ppl.re);
        out.d_vdot.push((0..n).map(|j| y[0].deriv(j)).collect());
        out.d_ppl.push((0..n).map(|j| alg.ppl.deriv(j)).collect());
    }
    out.wall_seconds = start.elapsed().as_secs_f64();
    Ok(out)
}
