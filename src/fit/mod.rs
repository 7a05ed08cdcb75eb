//! Parameter estimation: the bounded Levenberg–Marquardt solver ([`lm`]), the model as a
//! least-squares problem with an exact (dual-number) or finite-difference Jacobian, pseudo-data,
//! and the paper's study ([`study`]).
//!
//! ```
//! use neolung::fit::{fit, pseudo_data, FitSpec, JacobianKind, Noise};
//! use neolung::lung::params::MU_EST;
//! use neolung::lung::scenario::Scenario;
//! let s = Scenario::LowNone;
//! let data = pseudo_data(s, &s.params(), 0.0, Noise::Additive, 1, 0).unwrap();
//! let mut spec = FitSpec::new(s, &MU_EST, JacobianKind::Ad);
//! spec.start = spec.truth.iter().map(|v| v * 1.1).collect();
//! spec.set_bounds_from_start();
//! let r = fit(&spec, &data).unwrap();
//! assert!(r.status.converged());
//! ```

pub mod lm;
pub mod study;

use crate::data::Recording;
use crate::lung::params::{ParamId, ParamSet};
use crate::lung::scenario::Scenario;
use crate::lung::simulation::{
    RecordedSimulation, SimConfig, Simulation, SimulationError, simulate, simulate_at,
    simulate_recorded,
};
use crate::sens::fd::FdOptions;
use crate::sens::{ANALYSIS_WINDOW, SensError, SensParam, Sensitivities, ad, fd};
use lm::{Iteration, LmOptions, Problem, Status};
use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Deserializer, Serialize};
use std::time::Instant;

/// How the Jacobian of the residuals is obtained.
///
/// ```
/// use neolung::fit::JacobianKind;
/// assert_eq!(serde_json::to_string(&JacobianKind::Fd).unwrap(), "\"fd\"");
/// assert_eq!(serde_json::from_str::<JacobianKind>("\"ad\"").unwrap(), JacobianKind::Ad);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JacobianKind {
    /// Exact, from forward sensitivities (dual numbers).
    Ad,
    /// The paper's forward differences.
    Fd,
}

impl JacobianKind {
    /// `ad` or `fd`.
    ///
    /// ```
    /// use neolung::fit::JacobianKind;
    /// assert_eq!(JacobianKind::Ad.name(), "ad");
    /// ```
    pub fn name(self) -> &'static str {
        match self {
            JacobianKind::Ad => "ad",
            JacobianKind::Fd => "fd",
        }
    }
}

/// How pseudo-data noise is scaled.
///
/// ```
/// use neolung::fit::{Noise, pseudo_data};
/// use neolung::lung::scenario::Scenario;
/// let s = Scenario::HighNone;
/// let clean = pseudo_data(s, &s.params(), 0.0, Noise::Additive, 1, 0).unwrap();
/// let add = pseudo_data(s, &s.params(), 0.05, Noise::Additive, 1, 0).unwrap();
/// let prop = pseudo_data(s, &s.params(), 0.05, Noise::Proportional, 1, 0).unwrap();
/// // Same draws, different scaling: proportional noise shrinks where the signal is small.
/// let dev = |r: &neolung::data::Recording, i: usize| (r.vdot[i] - clean.vdot[i]).abs();
/// let i = (0..clean.t.len()).min_by(|&a, &b| clean.vdot[a].abs().total_cmp(&clean.vdot[b].abs())).unwrap();
/// assert!(dev(&prop, i) < dev(&add, i));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Noise {
    /// σ = level × max |output| (default).
    Additive,
    /// σ_i = level × |y_i|.
    Proportional,
}

/// A fit that could not be set up.
///
/// ```
/// use neolung::fit::{FitError, FitSpec, JacobianKind, fit, pseudo_data, Noise};
/// use neolung::lung::params::ParamId;
/// use neolung::lung::scenario::Scenario;
/// let s = Scenario::LowNone;
/// let data = pseudo_data(s, &s.params(), 0.0, Noise::Additive, 1, 0).unwrap();
/// let mut spec = FitSpec::new(s, &[ParamId::Amus], JacobianKind::Ad);
/// spec.start.push(1.0); // two start values for one parameter
/// assert!(matches!(fit(&spec, &data), Err(FitError::Invalid(_))));
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// Bad specification.
    #[error("{0}")]
    Invalid(String),
    /// The nominal simulation failed.
    #[error(transparent)]
    Simulation(#[from] SimulationError),
    /// Sensitivities failed.
    #[error(transparent)]
    Sens(#[from] SensError),
}

/// What to fit and how.
///
/// ```
/// use neolung::fit::{FitSpec, JacobianKind, Noise, fit, pseudo_data};
/// use neolung::lung::params::ParamId;
/// use neolung::lung::scenario::Scenario;
/// let s = Scenario::HighNone;
/// let data = pseudo_data(s, &s.params(), 0.0, Noise::Additive, 1, 0).unwrap();
/// let mut spec = FitSpec::new(s, &[ParamId::Amus, ParamId::dw], JacobianKind::Ad);
/// spec.start = vec![2.0, 0.5]; // truth: A_mus 1.85, d_w 0.48
/// spec.lower = vec![1.0, 0.3];
/// spec.upper = vec![3.0, 0.9];
/// let r = fit(&spec, &data).unwrap();
/// assert!((r.params[0].estimate - 1.85).abs() < 1e-3);
/// assert!((r.params[1].estimate - 0.48).abs() < 1e-3);
/// ```
#[derive(Clone, Debug)]
pub struct FitSpec {
    /// The scenario (its conditions and published initial P_el).
    pub scenario: Scenario,
    /// Values of the parameters that are not fitted (and the truth for pseudo-data).
    pub base: ParamSet,
    /// The fitted parameters.
    pub fitted: Vec<ParamId>,
    /// Start values.
    pub start: Vec<f64>,
    /// Lower bounds.
    pub lower: Vec<f64>,
    /// Upper bounds.
    pub upper: Vec<f64>,
    /// True values when known (pseudo-data), else the base values.
    pub truth: Vec<f64>,
    /// Whether `truth` is known.
    pub truth_known: bool,
    /// Exact or finite-difference Jacobian.
    pub jacobian: JacobianKind,
    /// Solver settings.
    pub sim: SimConfig,
    /// LM settings.
    pub lm: LmOptions,
}

impl FitSpec {
    /// Fitting `fitted` of a scenario's nominal table, starting at nominal, bounds 0.5–2 × start.
    ///
    /// ```
    /// use neolung::fit::{FitSpec, JacobianKind};
    /// use neolung::lung::params::ParamId;
    /// use neolung::lung::scenario::Scenario;
    /// let spec = FitSpec::new(Scenario::HighGrunt, &[ParamId::Rumult], JacobianKind::Fd);
    /// assert_eq!(spec.start, vec![10.0]); // the scenario's nominal R_u,mult
    /// assert_eq!((spec.lower[0], spec.upper[0]), (5.0, 20.0));
    /// assert!(spec.truth_known);
    /// ```
    pub fn new(scenario: Scenario, fitted: &[ParamId], jacobian: JacobianKind) -> FitSpec {
        let base = scenario.params();
        let truth: Vec<f64> = fitted.iter().map(|&p| base.get(p)).collect();
        let mut spec = FitSpec {
            scenario,
            base,
            fitted: fitted.to_vec(),
            start: truth.clone(),
            lower: Vec::new(),
            upper: Vec::new(),
            truth,
            truth_known: true,
            jacobian,
            sim: SimConfig {
                // The LM Jacobian is the exact derivative of the computed residuals either way;
                // controlling the sensitivities' error would only add steps.
                solver: crate::ode::Options {
                    sens_error_control: false,
                    ..crate::ode::Options::default()
                },
                ..SimConfig::default()
            },
            lm: LmOptions::default(),
        };
        spec.set_bounds_from_start();
        spec
    }

    /// The paper's bounds: 0.5 μ0 and 2 μ0 (ordered, for negative parameters).
    ///
    /// ```
    /// use neolung::fit::{FitSpec, JacobianKind};
    /// use neolung::lung::params::MU_EST;
    /// use neolung::lung::scenario::Scenario;
    /// let mut spec = FitSpec::new(Scenario::LowNone, &MU_EST, JacobianKind::Ad);
    /// spec.start = spec.truth.iter().map(|v| v * 1.2).collect();
    /// spec.set_bounds_from_start();
    /// assert_eq!(spec.lower[0], 0.5 * spec.start[0]);
    /// assert_eq!(spec.upper[0], 2.0 * spec.start[0]);
    /// ```
    pub fn set_bounds_from_start(&mut self) {
        let (lo, hi): (Vec<f64>, Vec<f64>) = self
            .start
            .iter()
            .map(|&v| {
                if v >= 0.0 {
                    (0.5 * v, 2.0 * v)
                } else {
                    (2.0 * v, 0.5 * v)
                }
            })
            .unzip();
        self.lower = lo;
        self.upper = hi;
    }
}

/// One fitted parameter in a result.
///
/// ```
/// use neolung::fit::{FitSpec, JacobianKind, Noise, fit, pseudo_data};
/// use neolung::lung::params::ParamId;
/// use neolung::lung::scenario::Scenario;
/// let s = Scenario::HighNone;
/// let data = pseudo_data(s, &s.params(), 0.0, Noise::Additive, 1, 0).unwrap();
/// let mut spec = FitSpec::new(s, &[ParamId::Amus], JacobianKind::Ad);
/// spec.start = vec![2.2];
/// spec.set_bounds_from_start();
/// let p = &fit(&spec, &data).unwrap().params[0];
/// assert_eq!((p.name, p.start, p.truth), ("Amus", 2.2, Some(1.85)));
/// assert!(p.lower <= p.estimate && p.estimate <= p.upper);
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct FittedParam {
    /// Name.
    pub name: &'static str,
    /// Start value.
    pub start: f64,
    /// Estimate.
    pub estimate: f64,
    /// Lower bound.
    pub lower: f64,
    /// Upper bound.
    pub upper: f64,
    /// True value, when known.
    pub truth: Option<f64>,
}

/// [`FittedParam`] as read back from JSON: the name owned until checked against the table.
#[derive(Deserialize)]
struct FittedParamRecord {
    name: String,
    #[serde(deserialize_with = "f64_or_nan")]
    start: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    estimate: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    lower: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    upper: f64,
    truth: Option<f64>,
}

impl<'de> Deserialize<'de> for FittedParam {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let r = FittedParamRecord::deserialize(d)?;
        Ok(FittedParam {
            name: ParamId::from_name(&r.name)
                .map_err(serde::de::Error::custom)?
                .name(),
            start: r.start,
            estimate: r.estimate,
            lower: r.lower,
            upper: r.upper,
            truth: r.truth,
        })
    }
}

/// The result of one fit.
///
/// ```
/// use neolung::fit::{FitResult, FitSpec, JacobianKind, Noise, fit, pseudo_data};
/// use neolung::lung::params::ParamId;
/// use neolung::lung::scenario::Scenario;
/// let s = Scenario::LowNone;
/// let data = pseudo_data(s, &s.params(), 0.02, Noise::Additive, 2019, 0).unwrap();
/// let mut spec = FitSpec::new(s, &[ParamId::Amus], JacobianKind::Ad);
/// spec.start = vec![2.2];
/// spec.set_bounds_from_start();
/// let r = fit(&spec, &data).unwrap();
/// assert!(r.converged && r.cost > 0.0); // noisy data: a positive residual cost
/// assert_eq!(r.history.len(), r.iterations + 1);
/// // Results round-trip through the JSON the CLI writes.
/// let back: FitResult = serde_json::from_str(&serde_json::to_string(&r).unwrap()).unwrap();
/// assert_eq!(back.params[0].estimate, r.params[0].estimate);
/// ```
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FitResult {
    /// The fitted parameters.
    pub params: Vec<FittedParam>,
    /// Whether a convergence test stopped the iteration.
    pub converged: bool,
    /// The stop reason.
    pub status: Status,
    /// Accepted LM iterations.
    pub iterations: usize,
    /// Final cost rᵀr.
    #[serde(deserialize_with = "crate::fit::f64_or_nan")]
    pub cost: f64,
    /// Final ‖pg‖.
    #[serde(deserialize_with = "crate::fit::f64_or_nan")]
    pub gradient_norm: f64,
    /// Per-iteration history.
    pub history: Vec<Iteration>,
    /// Right-hand-side evaluations (real and dual) over all solves.
    pub rhs_evals: usize,
    /// Wall time (s).
    #[serde(deserialize_with = "crate::fit::f64_or_nan")]
    pub wall_seconds: f64,
}

/// Reads a number that JSON may hold as `null` (how serde_json writes a non-finite f64) as NaN.
pub(crate) fn f64_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// The model as a least-squares problem on a recording.
struct ModelProblem<'a> {
    spec: &'a FitSpec,
    data: &'a Recording,
    scales: (f64, f64),
    rhs_evals: usize,
    /// With the exact Jacobian a trial is one real solve that keeps its steps; if the trial is
    /// accepted, its Jacobian comes from replaying those steps in dual numbers (a rejected trial
    /// never pays for sensitivities).
    recorded: Option<(Vec<f64>, DVector<f64>, RecordedSimulation)>,
}

impl ModelProblem<'_> {
    fn params_at(&self, x: &[f64]) -> Result<ParamSet, String> {
        let mut p = self.spec.base.clone();
        for (id, v) in self.spec.fitted.iter().zip(x) {
            p.set(*id, *v).map_err(|e| e.to_string())?;
        }
        Ok(p)
    }

    fn residual_vector(&self, vdot: &[f64], ppl: &[f64]) -> DVector<f64> {
        let (sv, sp) = self.scales;
        let flow = vdot.iter().zip(&self.data.vdot).map(|(y, d)| (y - d) / sv);
        let pressure = ppl.iter().zip(&self.data.ppl).map(|(y, d)| (y - d) / sp);
        DVector::from_iterator(vdot.len() + ppl.len(), flow.chain(pressure))
    }
}

impl Problem for ModelProblem<'_> {
    fn residuals(&mut self, x: &[f64]) -> Result<DVector<f64>, String> {
        if self.spec.jacobian == JacobianKind::Ad {
            let p = self.params_at(x)?;
            let rec = simulate_recorded(self.spec.scenario, &p, &self.data.t, &self.spec.sim)
                .map_err(|e| e.to_string())?;
            let r = self.residuals_of(&rec.simulation);
            self.recorded = Some((x.to_vec(), r.clone(), rec));
            return Ok(r);
        }
        self.real_residuals(x)
    }

    fn jacobian(&mut self, x: &[f64]) -> Result<(DVector<f64>, DMatrix<f64>), String> {
        if let Some((xc, r, rec)) = self.recorded.take()
            && xc == x
        {
            let wrt = self.wrt();
            // A replay fails only where the direct dual solve would have had to reject a step
            // that the real solve accepted; that solve is then the fallback.
            if let Ok(sens) = ad::sensitivities_along(&rec, &wrt, &self.spec.sim) {
                self.count(&sens);
                return Ok((r, self.jacobian_of(x, &sens)));
            }
        }
        self.residuals_and_jacobian(x)
    }
}

impl<'a> ModelProblem<'a> {
    /// The problem of `spec` on `data`, with each output scaled by its max |data|.
    fn new(spec: &'a FitSpec, data: &'a Recording) -> Result<Self, FitError> {
        let scale = |v: &[f64]| v.iter().map(|x| x.abs()).fold(0.0, f64::max);
        let scales = (scale(&data.vdot), scale(&data.ppl));
        if !(scales.0 > 0.0 && scales.1 > 0.0) {
            return Err(FitError::Invalid(
                "the recording's flow or pressure is all zero".into(),
            ));
        }
        Ok(ModelProblem {
            spec,
            data,
            scales,
            rhs_evals: 0,
            recorded: None,
        })
    }

    /// Residuals from one real solve (no sensitivities).
    fn real_residuals(&mut self, x: &[f64]) -> Result<DVector<f64>, String> {
        let p = self.params_at(x)?;
        let sim = simulate_at(self.spec.scenario, &p, &self.data.t, &self.spec.sim)
            .map_err(|e| e.to_string())?;
        Ok(self.residuals_of(&sim))
    }

    fn residuals_of(&mut self, sim: &Simulation) -> DVector<f64> {
        self.rhs_evals += sim.stats.rhs_evals + sim.stats.rhs_evals_dual;
        let vdot: Vec<f64> = sim.states.iter().map(|y| y[0]).collect();
        let ppl: Vec<f64> = sim.outputs.iter().map(|o| o.ppl).collect();
        self.residual_vector(&vdot, &ppl)
    }

    fn wrt(&self) -> Vec<SensParam> {
        self.spec
            .fitted
            .iter()
            .map(|&id| SensParam::Param(id))
            .collect()
    }

    fn count(&mut self, sens: &Sensitivities) {
        self.rhs_evals +=
            sens.stats.rhs_evals + sens.stats.rhs_evals_dual + sens.stats.jacobian_evals;
    }

    /// ∂r/∂μ from the relative sensitivities μ ∂y/∂μ.
    fn jacobian_of(&self, x: &[f64], sens: &Sensitivities) -> DMatrix<f64> {
        let (sv, sp) = self.scales;
        let rows = (sens.d_vdot.iter().map(|r| (r, sv))).chain(sens.d_ppl.iter().map(|r| (r, sp)));
        let mut j = DMatrix::zeros(sens.d_vdot.len() + sens.d_ppl.len(), x.len());
        for (mut out, (row, scale)) in j.row_iter_mut().zip(rows) {
            for ((o, d), xk) in out.iter_mut().zip(row).zip(x) {
                *o = d / (xk * scale);
            }
        }
        j
    }

    fn residuals_and_jacobian(
        &mut self,
        x: &[f64],
    ) -> Result<(DVector<f64>, DMatrix<f64>), String> {
        let p = self.params_at(x)?;
        let wrt = self.wrt();
        let (s, t, spec) = (self.spec.scenario, &self.data.t, self.spec);
        let sens = match spec.jacobian {
            JacobianKind::Ad => ad::sensitivities_at(s, &p, &wrt, t, &spec.sim),
            JacobianKind::Fd => {
                fd::sensitivities_at(s, &p, &wrt, t, &spec.sim, &FdOptions::default())
            }
        }
        .map_err(|e| e.to_string())?;
        self.count(&sens);
        let r = self.residual_vector(&sens.vdot, &sens.ppl);
        Ok((r, self.jacobian_of(x, &sens)))
    }
}

/// Fits `spec` to `data` (times within the model's time span, from t = 0 on).
///
/// ```
/// use neolung::fit::{fit, pseudo_data, FitSpec, JacobianKind, Noise};
/// use neolung::lung::params::ParamId;
/// use neolung::lung::scenario::Scenario;
/// let s = Scenario::HighNone;
/// let data = pseudo_data(s, &s.params(), 0.0, Noise::Additive, 1, 0).unwrap();
/// let mut spec = FitSpec::new(s, &[ParamId::Amus, ParamId::dw], JacobianKind::Ad);
/// spec.start = vec![spec.truth[0] * 1.2, spec.truth[1] * 0.8];
/// spec.set_bounds_from_start();
/// let r = fit(&spec, &data).unwrap();
/// assert!(r.converged);
/// for p in &r.params {
///     let truth = p.truth.unwrap();
///     assert!(((p.estimate - truth) / truth).abs() < 1e-4, "{}: {}", p.name, p.estimate);
/// }
/// ```
pub fn fit(spec: &FitSpec, data: &Recording) -> Result<FitResult, FitError> {
    let start = Instant::now();
    if spec.fitted.is_empty() {
        return Err(FitError::Invalid("no parameters to fit".into()));
    }
    let n = spec.fitted.len();
    for (what, len) in [
        ("start", spec.start.len()),
        ("lower", spec.lower.len()),
        ("upper", spec.upper.len()),
        ("truth", spec.truth.len()),
    ] {
        if len != n {
            return Err(FitError::Invalid(format!(
                "{len} {what} values for {n} fitted parameters"
            )));
        }
    }
    if let Some(p) = spec.fitted.iter().find(|p| !p.is_analysed()) {
        return Err(FitError::Invalid(format!(
            "{p} cannot be fitted: a fitted parameter must be one of the 20 analysed"
        )));
    }
    let m = data.t.len();
    if 2 * m < spec.fitted.len() {
        return Err(FitError::Invalid(format!(
            "{m} samples give {} residuals, fewer than {} fitted parameters",
            2 * m,
            spec.fitted.len()
        )));
    }
    let mut problem = ModelProblem::new(spec, data)?;
    let r = lm::minimize(
        &mut problem,
        &spec.start,
        &spec.lower,
        &spec.upper,
        &spec.lm,
    )
    .map_err(|e| FitError::Invalid(e.to_string()))?;
    Ok(FitResult {
        params: (spec.fitted.iter().zip(&spec.start).zip(r.x.iter()))
            .zip(spec.lower.iter().zip(&spec.upper).zip(&spec.truth))
            .map(
                |(((p, &start), &estimate), ((&lower, &upper), &truth))| FittedParam {
                    name: p.name(),
                    start,
                    estimate,
                    lower,
                    upper,
                    truth: spec.truth_known.then_some(truth),
                },
            )
            .collect(),
        converged: r.status.converged(),
        status: r.status,
        iterations: r.iterations,
        cost: r.cost,
        gradient_norm: r.gradient_norm,
        history: r.history,
        rhs_evals: problem.rhs_evals,
        wall_seconds: start.elapsed().as_secs_f64(),
    })
}

/// The cost `rᵀr` of the parameters `params` on `data` (the paper's "t.p." point when `params`
/// are the true ones).
///
/// ```
/// use neolung::fit::{cost_at, pseudo_data, FitSpec, JacobianKind, Noise};
/// use neolung::lung::params::MU_EST;
/// use neolung::lung::scenario::Scenario;
/// let s = Scenario::LowCpap;
/// let clean = pseudo_data(s, &s.params(), 0.0, Noise::Additive, 1, 0).unwrap();
/// let spec = FitSpec::new(s, &MU_EST, JacobianKind::Ad);
/// // Noise-free data: the truth's cost is the solver's error, squared and summed.
/// assert!(cost_at(&spec, &spec.truth, &clean).unwrap() < 1e-10);
/// ```
pub fn cost_at(spec: &FitSpec, params: &[f64], data: &Recording) -> Result<f64, FitError> {
    ModelProblem::new(spec, data)?
        .real_residuals(params)
        .map(|r| r.norm_squared())
        .map_err(FitError::Invalid)
}

/// A random stream per (seed, stream id): identical across runs and thread counts.
///
/// ```
/// use rand::RngExt;
/// let (mut a, mut b) = (neolung::fit::rng(1, 5), neolung::fit::rng(1, 5));
/// assert_eq!(a.random::<u64>(), b.random::<u64>());
/// ```
pub fn rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

/// Pseudo-data: the model outputs at the 400 analysis points (t = 2.00 … 3.99) plus Gaussian
/// noise at `level` (σ = level·max|output|, or level·|y_i| when proportional), from the random
/// stream (`seed`, `stream`).
///
/// ```
/// use neolung::fit::{pseudo_data, Noise};
/// use neolung::lung::scenario::Scenario;
/// let s = Scenario::LowNone;
/// let a = pseudo_data(s, &s.params(), 0.02, Noise::Additive, 2019, 7).unwrap();
/// let b = pseudo_data(s, &s.params(), 0.02, Noise::Additive, 2019, 7).unwrap();
/// assert_eq!(a.t.len(), 200); // t = 2.00 … 3.99: 400 outputs
/// assert_eq!(a.vdot, b.vdot); // seeded
/// ```
pub fn pseudo_data(
    scenario: Scenario,
    params: &ParamSet,
    level: f64,
    noise: Noise,
    seed: u64,
    stream: u64,
) -> Result<Recording, FitError> {
    let mut r = rng(seed, stream);
    pseudo_data_with(scenario, params, level, noise, &mut r)
}

/// [`pseudo_data`] drawing from a given generator.
///
/// ```
/// use neolung::fit::{Noise, pseudo_data, pseudo_data_with, rng};
/// use neolung::lung::scenario::Scenario;
/// let s = Scenario::LowNone;
/// let mut g = rng(2019, 3);
/// let a = pseudo_data_with(s, &s.params(), 0.02, Noise::Additive, &mut g).unwrap();
/// let b = pseudo_data_with(s, &s.params(), 0.02, Noise::Additive, &mut g).unwrap();
/// assert_eq!(a, pseudo_data(s, &s.params(), 0.02, Noise::Additive, 2019, 3).unwrap());
/// assert_ne!(a.vdot, b.vdot); // the generator moved on
/// ```
pub fn pseudo_data_with(
    scenario: Scenario,
    params: &ParamSet,
    level: f64,
    noise: Noise,
    rng: &mut ChaCha8Rng,
) -> Result<Recording, FitError> {
    if !(level.is_finite() && level >= 0.0) {
        return Err(FitError::Invalid(format!(
            "noise level {level} must be >= 0"
        )));
    }
    let sim = simulate(scenario, params, &SimConfig::default())?;
    let (a, b) = ANALYSIS_WINDOW;
    let samples: Vec<(f64, f64, f64)> = (sim.t.iter().zip(&sim.states).zip(&sim.outputs))
        .filter(|((t, _), _)| **t >= a - 1e-9 && **t < b - 1e-9)
        .map(|((&t, y), o)| (t, y[0], o.ppl))
        .collect();
    let vdot: Vec<f64> = samples.iter().map(|s| s.1).collect();
    let ppl: Vec<f64> = samples.iter().map(|s| s.2).collect();
    let max = |v: &[f64]| v.iter().map(|x| x.abs()).fold(0.0, f64::max);
    let (mv, mp) = (max(&vdot), max(&ppl));
    let mut noisy = |v: &[f64], m: f64| -> Vec<f64> {
        v.iter()
            .map(|&y| {
                let z: f64 = StandardNormal.sample(rng);
                let sigma = match noise {
                    Noise::Additive => level * m,
                    Noise::Proportional => level * y.abs(),
                };
                y + sigma * z
            })
            .collect()
    };
    let vdot_n = noisy(&vdot, mv);
    let ppl_n = noisy(&ppl, mp);
    Ok(Recording {
        t: samples.iter().map(|s| s.0).collect(),
        vdot: vdot_n,
        ppl: ppl_n,
        ignored_columns: Vec::new(),
    })
}
