//! Parameter estimation for any [`ParametricModel`]: the bounded Levenberg–Marquardt solver
//! ([`lm`]), the model as a least-squares problem with an exact (dual-number) or
//! finite-difference Jacobian, and pseudo-data.
//!
//! ```
//! # use neolung::doc_models::Decay;
//! use neolung::fit::{FitSpec, JacobianKind, Noise, fit, pseudo_data, rng};
//! use neolung::ode::Options;
//! let times: Vec<f64> = (0..=20).map(|i| 0.1 * i as f64).collect();
//! let opts = Options::default();
//! let data = pseudo_data(&Decay, &times, (0.0, 3.0), 0.0, Noise::Additive, &opts, &mut rng(1, 0)).unwrap();
//! let mut spec = FitSpec::new(&Decay, &[0], JacobianKind::Ad);
//! spec.start = vec![3.0]; // truth: k = 2
//! spec.set_bounds_from_start();
//! let r = fit(&Decay, &spec, &data).unwrap();
//! assert!(r.status.converged() && (r.params[0].estimate - 2.0).abs() < 1e-6);
//! ```

pub mod baseline;
pub mod joint;
pub mod lm;
pub mod profile;
pub mod study;
pub mod uncertainty;
pub mod verdict;

use crate::model::{ModelError, ParametricModel, SolveError, solve, solve_recorded};
use crate::ode::{Options, Trajectory};
use crate::sens::banded::Bands;
use crate::sens::fd::FdOptions;
use crate::sens::{SensError, banded, fd};
use baseline::Term;
use lm::{Block, Blocks, Iteration, Jacobian, LmOptions, Problem, Status};
use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Deserializer, Serialize};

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

    /// The Jacobian of a name (`ad` or `fd`, any case).
    ///
    /// ```
    /// use neolung::fit::JacobianKind;
    /// assert_eq!(JacobianKind::from_name(" FD").unwrap(), JacobianKind::Fd);
    /// assert!(JacobianKind::from_name("exact").is_err());
    /// ```
    pub fn from_name(name: &str) -> Result<JacobianKind, FitError> {
        match name.trim().to_ascii_lowercase().as_str() {
            "ad" => Ok(JacobianKind::Ad),
            "fd" => Ok(JacobianKind::Fd),
            other => Err(FitError::Invalid(format!(
                "jacobian '{other}' must be 'ad' or 'fd'"
            ))),
        }
    }
}

/// Which bounded Levenberg–Marquardt runs a fit.
///
/// ```
/// use neolung::fit::LmVariant;
/// assert_eq!(serde_json::to_string(&LmVariant::Paper).unwrap(), "\"paper\"");
/// assert_eq!(LmVariant::from_name("scaled").unwrap(), LmVariant::Scaled);
/// assert!(LmVariant::from_name("magic").is_err());
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LmVariant {
    /// The paper's, as ALGORITHMS.md pins it down ([`lm::minimize`]).
    Paper,
    /// Moré-scaled damping, Nielsen's update and a projected active set
    /// ([`lm::minimize_scaled`]).
    Scaled,
}

impl LmVariant {
    /// `paper` or `scaled`.
    ///
    /// ```
    /// assert_eq!(neolung::fit::LmVariant::Scaled.name(), "scaled");
    /// ```
    pub fn name(self) -> &'static str {
        match self {
            LmVariant::Paper => "paper",
            LmVariant::Scaled => "scaled",
        }
    }

    /// The solver of a name.
    ///
    /// ```
    /// assert!(neolung::fit::LmVariant::from_name("paper").is_ok());
    /// ```
    pub fn from_name(name: &str) -> Result<LmVariant, FitError> {
        match name.trim() {
            "paper" => Ok(LmVariant::Paper),
            "scaled" => Ok(LmVariant::Scaled),
            other => Err(FitError::Invalid(format!(
                "solver '{other}' must be 'paper' or 'scaled'"
            ))),
        }
    }
}

/// How pseudo-data noise is scaled.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::{Noise, pseudo_data, rng};
/// use neolung::ode::Options;
/// let times: Vec<f64> = (0..=20).map(|i| 0.1 * i as f64).collect();
/// let data = |level, noise| {
///     pseudo_data(&Decay, &times, (0.0, 3.0), level, noise, &Options::default(), &mut rng(1, 0))
///         .unwrap()
/// };
/// let (clean, add) = (data(0.0, Noise::Additive), data(0.05, Noise::Additive));
/// let prop = data(0.05, Noise::Proportional);
/// // Same draws, different scaling: proportional noise shrinks where the signal is small.
/// let dev = |r: &neolung::fit::Observations| (r.y[0][20] - clean.y[0][20]).abs();
/// assert!(dev(&prop) < dev(&add));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Noise {
    /// σ = level × max |output| (default).
    Additive,
    /// σ_i = level × |y_i|.
    Proportional,
}

impl Noise {
    /// The noise scaling of a name (`additive` or `proportional`, any case).
    ///
    /// ```
    /// use neolung::fit::Noise;
    /// assert_eq!(Noise::from_name("proportional").unwrap(), Noise::Proportional);
    /// assert!(Noise::from_name("pink").is_err());
    /// ```
    pub fn from_name(name: &str) -> Result<Noise, FitError> {
        match name.trim().to_ascii_lowercase().as_str() {
            "additive" => Ok(Noise::Additive),
            "proportional" => Ok(Noise::Proportional),
            other => Err(FitError::Invalid(format!(
                "noise kind '{other}' must be 'additive' or 'proportional'"
            ))),
        }
    }
}

/// A fit that could not be set up.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::{FitError, FitSpec, JacobianKind, Observations, fit};
/// let data = Observations { t: vec![0.5, 1.0], y: vec![vec![0.4, 0.1]] };
/// let mut spec = FitSpec::new(&Decay, &[0], JacobianKind::Ad);
/// spec.start.push(1.0); // two start values for one parameter
/// assert!(matches!(fit(&Decay, &spec, &data), Err(FitError::Invalid(_))));
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FitError {
    /// Bad specification.
    #[error("{0}")]
    Invalid(String),
    /// The start values or bounds cannot be used.
    #[error(transparent)]
    Lm(#[from] lm::LmError),
    /// The model refused a parameter vector.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A solve failed.
    #[error(transparent)]
    Solve(#[from] SolveError),
    /// Sensitivities failed.
    #[error(transparent)]
    Sens(#[from] SensError),
    /// A recording cannot be fitted as it is.
    #[error(transparent)]
    Data(#[from] crate::data::DataError),
    /// No breaths could be found in a recording's flow.
    #[error(transparent)]
    Detect(#[from] crate::breathing::detect::DetectError),
    /// Stretches of a recording that cannot be excluded.
    #[error(transparent)]
    Exclude(#[from] crate::data::exclude::ExcludeError),
    /// A breathing pattern's settings are not valid.
    #[error(transparent)]
    Breathing(#[from] crate::breathing::BreathingError),
    /// A fit that would need more memory than the machine has available.
    #[error(
        "this fit would need about {needed_gb:.1} GB of memory, more than the {available_gb:.1} GB \
         available: fit a shorter stretch of the recording (--window) or free memory"
    )]
    Memory {
        /// The estimate (GB).
        needed_gb: f64,
        /// What the machine has available (GB).
        available_gb: f64,
    },
    /// The breaths found in a recording do not make a pattern.
    #[error("the breaths found: {0}")]
    BreathsFound(#[source] crate::breathing::BreathingError),
    /// One condition of a joint fit failed.
    #[error("condition {id}: {source}")]
    Condition {
        /// The condition's id.
        id: String,
        /// What failed.
        source: Box<FitError>,
    },
}

/// The default scale of a robust loss, in noise SDs: residuals within 3 SDs count as in least
/// squares (for the Huber loss exactly).
///
/// ```
/// assert_eq!(neolung::fit::DEFAULT_LOSS_SCALE, 3.0);
/// ```
pub const DEFAULT_LOSS_SCALE: f64 = 3.0;

/// The noise SD of a densely sampled smooth series, from its second differences: their
/// median absolute value × 1.4826 / √6 (a Gaussian's SD from its MAD; a second difference of
/// white noise has variance 6σ²), so that the signal's curvature and a few artefacts do not
/// count. NaN for fewer than 3 samples.
///
/// ```
/// use neolung::fit::noise_sd;
/// // A slow sine with alternating ±0.01 noise: the second differences are ±0.04.
/// let y: Vec<f64> = (0..1000).map(|i| (i as f64 * 0.01).sin() + if i % 2 == 0 { 0.01 } else { -0.01 }).collect();
/// assert!((noise_sd(&y) - 0.04 * 1.4826 / 6f64.sqrt()).abs() < 1e-4);
/// assert!(noise_sd(&[1.0, 2.0]).is_nan());
/// ```
pub fn noise_sd(y: &[f64]) -> f64 {
    let mut d: Vec<f64> = (y.windows(3))
        .filter_map(|w| match w {
            &[a, b, c] => Some((a - 2.0 * b + c).abs()),
            _ => None,
        })
        .collect();
    if d.is_empty() {
        return f64::NAN;
    }
    d.sort_by(f64::total_cmp);
    let median = d.get(d.len() / 2).copied().unwrap_or(f64::NAN);
    1.4826 * median / 6f64.sqrt()
}

/// Observed values of a model's observables: `y[k][i]`, observable `k` at `t[i]`.
///
/// ```
/// use neolung::fit::Observations;
/// let o = Observations { t: vec![0.0, 1.0], y: vec![vec![1.0, 0.5]] };
/// assert_eq!(o.y[0].len(), o.t.len());
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Observations {
    /// Sample times.
    pub t: Vec<f64>,
    /// One series per observable of the model, in the model's order.
    pub y: Vec<Vec<f64>>,
}

/// How a fit's columns are estimated, the half a single fit ([`FitSpec`]) and a joint one
/// ([`JointSpec`](joint::JointSpec)) share: each column's start, bounds and truth, and the
/// Jacobian, integrator and LM of every solve. Both specifications read through to it
/// (`spec.start`, `spec.lm`).
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::{FitSpec, JacobianKind};
/// let spec = FitSpec::new(&Decay, &[0], JacobianKind::Fd);
/// let shared = &spec.estimation;
/// assert_eq!((shared.start.clone(), shared.jacobian), (vec![2.0], JacobianKind::Fd));
/// ```
#[derive(Clone, Debug)]
pub struct Estimation {
    /// Start values (model units of each parameter).
    pub start: Vec<f64>,
    /// Lower bounds.
    pub lower: Vec<f64>,
    /// Upper bounds.
    pub upper: Vec<f64>,
    /// The model's values of the fitted parameters (the truth, for pseudo-data).
    pub truth: Vec<f64>,
    /// Whether `truth` is known (pseudo-data) and reported.
    pub truth_known: bool,
    /// How the Jacobian is obtained.
    pub jacobian: JacobianKind,
    /// Integrator settings of every solve.
    pub integrator: Options,
    /// LM settings, its robust loss ([`LmOptions::loss`]) among them.
    pub lm: LmOptions,
    /// Which LM.
    pub lm_variant: LmVariant,
    /// The robust loss's scale, in noise SDs: each observable's residuals have scale
    /// `loss_scale` × its noise SD as [`noise_sd`] estimates it from the data.
    pub loss_scale: f64,
}

impl Estimation {
    /// The paper's bounds: 0.5·start … 2·start (mirrored for negative values).
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::fit::{FitSpec, JacobianKind};
    /// let mut spec = FitSpec::new(&Decay, &[0], JacobianKind::Ad);
    /// spec.start = vec![-1.0];
    /// spec.set_bounds_from_start();
    /// assert_eq!((spec.lower[0], spec.upper[0]), (-2.0, -0.5));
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

/// What to fit and how.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::{FitSpec, JacobianKind};
/// let spec = FitSpec::new(&Decay, &[0, 1], JacobianKind::Ad);
/// assert_eq!((spec.start.clone(), spec.truth.clone()), (vec![2.0, 1.0], vec![2.0, 1.0]));
/// assert_eq!((spec.lower[0], spec.upper[0]), (1.0, 4.0)); // 0.5× … 2× the start
/// ```
#[derive(Clone, Debug)]
pub struct FitSpec {
    /// The positions of the fitted parameters in the model's parameter vector.
    pub fitted: Vec<usize>,
    /// Parameters held at other values than the model's, as (position, value): how a profile
    /// fixes the profiled parameter while the others are re-fitted.
    pub fixed: Vec<(usize, f64)>,
    /// Baseline terms fitted with the parameters ([`baseline`]): their columns follow the
    /// fitted parameters' (see [`FitSpec::add_baseline`]).
    pub baseline: Vec<baseline::Term>,
    /// Baseline terms held at a value (what a profile of one does).
    pub held_baseline: Vec<(baseline::Term, f64)>,
    /// How the fitted columns are estimated.
    pub estimation: Estimation,
}

// The specification is its positions plus the estimation it shares with a joint fit; reading
// through keeps one name per setting (`spec.start`, not `spec.estimation.start`).
impl std::ops::Deref for FitSpec {
    type Target = Estimation;

    fn deref(&self) -> &Estimation {
        &self.estimation
    }
}

impl std::ops::DerefMut for FitSpec {
    fn deref_mut(&mut self) -> &mut Estimation {
        &mut self.estimation
    }
}

impl FitSpec {
    /// Fitting `fitted` of `model`, starting from the model's values, bounds 0.5× … 2× the start;
    /// the integrator without sensitivity error control (the LM Jacobian is the exact derivative
    /// of the computed residuals either way; controlling the sensitivities' error would only add
    /// steps).
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::fit::{FitSpec, JacobianKind};
    /// let spec = FitSpec::new(&Decay, &[1], JacobianKind::Fd);
    /// assert!(!spec.integrator.sens_error_control);
    /// ```
    pub fn new<Mo: ParametricModel<N>, const N: usize>(
        model: &Mo,
        fitted: &[usize],
        jacobian: JacobianKind,
    ) -> FitSpec {
        let values = model.parameter_values();
        let truth: Vec<f64> = (fitted.iter())
            .map(|&i| values.get(i).copied().unwrap_or(f64::NAN))
            .collect();
        let mut estimation = Estimation {
            start: truth.clone(),
            lower: Vec::new(),
            upper: Vec::new(),
            truth,
            truth_known: true,
            jacobian,
            integrator: Options {
                sens_error_control: false,
                ..Options::default()
            },
            lm: LmOptions::default(),
            lm_variant: LmVariant::Scaled,
            loss_scale: DEFAULT_LOSS_SCALE,
        };
        estimation.set_bounds_from_start();
        FitSpec {
            fitted: fitted.to_vec(),
            fixed: Vec::new(),
            baseline: Vec::new(),
            held_baseline: Vec::new(),
            estimation,
        }
    }

    /// Fits `terms` too, as columns after the others: each starting at 0 (its truth), within
    /// [`Term::bounds`](baseline::Term::bounds) of its observable's series in `data`.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::fit::baseline::Baseline;
    /// use neolung::fit::{FitSpec, JacobianKind, Observations, fit};
    /// // y = e^{−2t} + 0.3 recorded: k and the offset fitted together.
    /// let t: Vec<f64> = (0..20).map(|i| 0.1 * i as f64).collect();
    /// let data = Observations { y: vec![t.iter().map(|t| (-2.0 * t).exp() + 0.3).collect()], t };
    /// let mut spec = FitSpec::new(&Decay, &[0], JacobianKind::Ad);
    /// spec.add_baseline(Baseline::Offset.terms(0, "y", &data.t), &data);
    /// assert_eq!((spec.start.clone(), spec.upper[1]), (vec![2.0, 0.0], 2.6));
    /// let r = fit(&Decay, &spec, &data).unwrap();
    /// assert_eq!(r.params[1].name, "y_offset");
    /// assert!((r.params[0].estimate - 2.0).abs() < 1e-4 && (r.params[1].estimate - 0.3).abs() < 1e-4);
    /// ```
    pub fn add_baseline(&mut self, terms: Vec<baseline::Term>, data: &Observations) {
        for term in terms {
            let y = data
                .y
                .get(term.observable)
                .map_or(&[][..], |y| y.as_slice());
            let (lo, hi) = term.bounds(&data.t, y);
            self.estimation.start.push(0.0);
            self.estimation.truth.push(0.0);
            self.estimation.lower.push(lo);
            self.estimation.upper.push(hi);
            self.baseline.push(term);
        }
    }

    /// The number of fitted columns: the parameters and the baseline's terms.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::fit::{FitSpec, JacobianKind};
    /// assert_eq!(FitSpec::new(&Decay, &[0, 1], JacobianKind::Ad).columns(), 2);
    /// ```
    pub fn columns(&self) -> usize {
        self.fitted.len() + self.baseline.len()
    }
}

/// One fitted parameter in a result.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::{FitSpec, JacobianKind, Observations, fit};
/// let data = Observations { t: vec![0.5, 1.0], y: vec![vec![(-1.0f64).exp(), (-2.0f64).exp()]] };
/// let mut spec = FitSpec::new(&Decay, &[0], JacobianKind::Ad);
/// spec.start = vec![2.5];
/// let p = &fit(&Decay, &spec, &data).unwrap().params[0];
/// assert_eq!((p.name.as_str(), p.start, p.truth), ("k", 2.5, Some(2.0)));
/// ```
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FittedParam {
    /// The parameter's name.
    pub name: String,
    /// Start value.
    #[serde(deserialize_with = "f64_or_nan")]
    pub start: f64,
    /// Estimate.
    #[serde(deserialize_with = "f64_or_nan")]
    pub estimate: f64,
    /// Lower bound.
    #[serde(deserialize_with = "f64_or_nan")]
    pub lower: f64,
    /// Upper bound.
    #[serde(deserialize_with = "f64_or_nan")]
    pub upper: f64,
    /// The true value, where known.
    pub truth: Option<f64>,
    /// Standard error (Wald), in the parameter's units; ∞ (JSON null) where undetermined.
    #[serde(default = "nan", deserialize_with = "f64_or_nan")]
    pub std_error: f64,
    /// Lower end of the Wald 95 % interval θ̂ − t(0.975, n − p)·SE.
    #[serde(default = "nan", deserialize_with = "f64_or_nan")]
    pub ci_low: f64,
    /// Upper end of the Wald 95 % interval.
    #[serde(default = "nan", deserialize_with = "f64_or_nan")]
    pub ci_high: f64,
}

fn nan() -> f64 {
    f64::NAN
}
/// The result of one fit.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::{FitResult, FitSpec, JacobianKind, Noise, fit, pseudo_data, rng};
/// use neolung::ode::Options;
/// let times: Vec<f64> = (0..=20).map(|i| 0.1 * i as f64).collect();
/// let data = pseudo_data(&Decay, &times, (0.0, 3.0), 0.02, Noise::Additive, &Options::default(), &mut rng(2019, 0)).unwrap();
/// let mut spec = FitSpec::new(&Decay, &[0], JacobianKind::Ad);
/// spec.start = vec![2.2];
/// spec.set_bounds_from_start();
/// let r = fit(&Decay, &spec, &data).unwrap();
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
    /// σ̂ = √(rᵀr/(n − p)), n residuals and p fitted parameters.
    #[serde(default = "nan", deserialize_with = "crate::fit::f64_or_nan")]
    pub sigma: f64,
    /// Degrees of freedom n − p.
    #[serde(default)]
    pub dof: usize,
    /// Correlations of the estimates, p × p in the order of `params` (Wald).
    #[serde(default, deserialize_with = "crate::fit::matrix_or_nan")]
    pub correlation: Vec<Vec<f64>>,
    /// Condition number of J·diag(θ̂), J the exact Jacobian of the residuals at the estimate.
    #[serde(default = "nan", deserialize_with = "crate::fit::f64_or_nan")]
    pub condition_number: f64,
    /// Pairs with |correlation| > 0.95, estimates on a bound, a singular Jacobian.
    #[serde(default)]
    pub warnings: Vec<uncertainty::Warning>,
    /// Right-hand-side evaluations (real and dual) over all solves.
    pub rhs_evals: usize,
    /// Wall time (s).
    #[serde(deserialize_with = "crate::fit::f64_or_nan")]
    pub wall_seconds: f64,
}

impl FitResult {
    /// The result restricted to the parameters at `keep` (in that order): their estimates,
    /// correlations and the warnings about them; the cost, σ̂ and the rest stay those of the
    /// whole fit.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::fit::{FitSpec, JacobianKind, Observations, fit};
    /// let t: Vec<f64> = vec![0.25, 0.5, 1.0, 1.5];
    /// let data = Observations { y: vec![t.iter().map(|t| 1.1 * (-2.0 * t).exp()).collect()], t };
    /// let r = fit(&Decay, &FitSpec::new(&Decay, &[0, 1], JacobianKind::Ad), &data).unwrap();
    /// let y0 = r.subset(&[1]);
    /// assert_eq!((y0.params[0].name.as_str(), y0.correlation.clone()), ("y0", vec![vec![1.0]]));
    /// assert_eq!(y0.cost, r.cost);
    /// ```
    pub fn subset(&self, keep: &[usize]) -> FitResult {
        let mut r = self.clone();
        r.params = keep
            .iter()
            .filter_map(|&k| self.params.get(k).cloned())
            .collect();
        r.correlation = (keep.iter())
            .filter_map(|&a| {
                let row = self.correlation.get(a)?;
                Some(
                    keep.iter()
                        .map(|&b| row.get(b).copied().unwrap_or(f64::NAN))
                        .collect(),
                )
            })
            .collect();
        let names: Vec<&str> = r.params.iter().map(|p| p.name.as_str()).collect();
        r.warnings.retain(|w| match w {
            uncertainty::Warning::Correlated { params, .. } => {
                params.iter().any(|p| names.contains(&p.as_str()))
            }
            uncertainty::Warning::AtBound { param, .. } => names.contains(&param.as_str()),
            _ => true,
        });
        r
    }
}

/// Reads a number that JSON may hold as `null` (how serde_json writes a non-finite f64) as NaN.
pub(crate) fn f64_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// [`f64_or_nan`] for a matrix.
pub(crate) fn matrix_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Vec<f64>>, D::Error> {
    let m = Vec::<Vec<Option<f64>>>::deserialize(d)?;
    Ok(m.into_iter()
        .map(|row| row.into_iter().map(|v| v.unwrap_or(f64::NAN)).collect())
        .collect())
}

struct ModelProblem<'a, Mo, const N: usize> {
    model: &'a Mo,
    spec: &'a FitSpec,
    data: &'a Observations,
    base: Vec<f64>,
    scales: Vec<f64>,
    rhs_evals: usize,
    recorded: Option<(Vec<f64>, DVector<f64>, Trajectory<N>)>,
}

impl<'a, Mo: ParametricModel<N>, const N: usize> ModelProblem<'a, Mo, N> {
    fn new(model: &'a Mo, spec: &'a FitSpec, data: &'a Observations) -> Result<Self, FitError> {
        let names = model.observable_names();
        if data.y.len() != names.len() || data.y.iter().any(|y| y.len() != data.t.len()) {
            return Err(FitError::Invalid(format!(
                "the data must hold one series of {} samples for each of the model's {} \
                 observables ({})",
                data.t.len(),
                names.len(),
                names.join(", ")
            )));
        }
        let scale = |v: &[f64]| v.iter().map(|x| x.abs()).fold(0.0, f64::max);
        let scales: Vec<f64> = data.y.iter().map(|y| scale(y)).collect();
        if let Some((name, _)) = names
            .iter()
            .zip(&scales)
            .find(|(_, s)| s.partial_cmp(&&0.0) != Some(std::cmp::Ordering::Greater))
        {
            return Err(FitError::Invalid(format!("the data's {name} is all zero")));
        }
        let mut base = model.parameter_values();
        for &(i, v) in &spec.fixed {
            if let Some(slot) = base.get_mut(i) {
                *slot = v;
            }
        }
        Ok(ModelProblem {
            model,
            spec,
            data,
            base,
            scales,
            rhs_evals: 0,
            recorded: None,
        })
    }

    /// The full parameter vector with the fitted entries at `x`.
    fn params_at(&self, x: &[f64]) -> Vec<f64> {
        let mut p = self.base.clone();
        for (&i, &v) in self.spec.fitted.iter().zip(x) {
            if let Some(slot) = p.get_mut(i) {
                *slot = v;
            }
        }
        p
    }

    /// Each observable's misfit over the max |data| of that observable, one after the other,
    /// the baseline's terms at `x` added to the model's outputs.
    fn residual_vector(&self, y: &[Vec<f64>], x: &[f64]) -> DVector<f64> {
        let rows = (y.iter().zip(&self.data.y).zip(&self.scales))
            .flat_map(|((m, d), s)| m.iter().zip(d).map(move |(m, d)| (m - d) / s));
        let n = self.data.t.len();
        let mut r = DVector::from_iterator(n * self.scales.len(), rows);
        for (term, value) in self.baseline_at(x) {
            let block = r.iter_mut().skip(term.observable * n).take(n);
            for (ri, b) in block.zip(self.scaled_basis(term)) {
                *ri += value * b;
            }
        }
        r
    }

    /// A baseline term's basis at the data's times over its observable's scale: its column of
    /// the Jacobian, in its observable's rows.
    fn scaled_basis<'s>(&'s self, term: &'s Term) -> impl Iterator<Item = f64> + 's {
        let scale = (self.scales.get(term.observable).copied()).unwrap_or(f64::NAN);
        self.data.t.iter().map(move |t| term.at(*t) / scale)
    }

    /// The baseline's terms and their values: the fitted at `x` (after the parameters), then
    /// the held.
    fn baseline_at<'s>(&'s self, x: &'s [f64]) -> impl Iterator<Item = (&'s Term, f64)> + 's {
        let values = x.get(self.spec.fitted.len()..).unwrap_or(&[]);
        let fitted = self.spec.baseline.iter().zip(values.iter().copied());
        fitted.chain(self.spec.held_baseline.iter().map(|(t, v)| (t, *v)))
    }

    fn real_residuals(&mut self, x: &[f64]) -> Result<DVector<f64>, FitError> {
        let p = self.params_at(x);
        let sol = solve(self.model, &p, &self.data.t, &self.spec.integrator)?;
        self.rhs_evals += sol.stats.rhs_evals + sol.stats.rhs_evals_dual;
        Ok(self.residual_vector(&sol.observables, x))
    }

    fn count(&mut self, stats: &crate::ode::Stats) {
        self.rhs_evals += stats.rhs_evals + stats.rhs_evals_dual + stats.jacobian_evals;
    }

    /// ∂r/∂θ in the parameters' own units from the relative sensitivities μ ∂y/∂μ (each band's,
    /// observable by observable, over θ and the observable's scale), then the baseline terms'
    /// columns: each its basis over its observable's scale. Dense where the sensitivities are
    /// (one band over everything), else in blocks.
    fn jacobian_of(&self, x: &[f64], bands: &Bands) -> Result<Jacobian, FitError> {
        let n = self.data.t.len();
        let mut blocks = Vec::new();
        for band in &bands.bands {
            let theta: Vec<f64> = (band.columns.iter())
                .map(|&c| x.get(c).copied().unwrap_or(f64::NAN))
                .collect();
            for (k, (values, scale)) in band.values.iter().zip(&self.scales).enumerate() {
                let mut v = values.clone();
                for (mut col, xk) in v.column_iter_mut().zip(&theta) {
                    col.apply(|d| *d /= xk * scale);
                }
                blocks.push(Block {
                    row: k * n + band.first_output,
                    columns: band.columns.clone(),
                    values: v,
                });
            }
        }
        let first = self.spec.fitted.len();
        for (c, term) in (first..x.len()).zip(&self.spec.baseline) {
            blocks.push(Block {
                row: term.observable * n,
                columns: vec![c],
                values: DMatrix::from_iterator(n, 1, self.scaled_basis(term)),
            });
        }
        let blocks = Blocks::new(n * self.scales.len(), x.len(), blocks).ok_or_else(|| {
            FitError::Invalid("the sensitivities do not match the data's shape".into())
        })?;
        Ok(match bands.is_whole() {
            true => Jacobian::Dense(blocks.to_dense()),
            false => Jacobian::Blocks(blocks),
        })
    }

    fn residuals_and_jacobian(
        &mut self,
        x: &[f64],
        kind: JacobianKind,
    ) -> Result<(DVector<f64>, Jacobian), FitError> {
        let p = self.params_at(x);
        let (model, t, spec) = (self.model, &self.data.t, self.spec);
        let bands = match kind {
            JacobianKind::Ad => banded::bands_at(model, &p, &spec.fitted, t, &spec.integrator),
            JacobianKind::Fd => {
                let fd = FdOptions::default();
                fd::sensitivities_at(model, &p, &spec.fitted, t, &spec.integrator, &fd)
                    .map(Bands::whole)
            }
        }?;
        self.count(&bands.stats);
        let r = self.residual_vector(&bands.y, x);
        Ok((r, self.jacobian_of(x, &bands)?))
    }
}

impl<Mo: ParametricModel<N>, const N: usize> Problem for ModelProblem<'_, Mo, N> {
    type Error = FitError;

    /// Each observable's residuals at `loss_scale` × its noise SD (in the residuals' units,
    /// relative to its max |data|), floored so that noise-free data keep a scale.
    fn loss_scales(&self) -> Option<DVector<f64>> {
        let n = self.data.t.len();
        let scales = (self.data.y.iter().zip(&self.scales)).flat_map(|(y, s)| {
            let sd = (noise_sd(y) / s).max(1e-9);
            std::iter::repeat_n(self.spec.loss_scale * sd, n)
        });
        Some(DVector::from_iterator(n * self.scales.len(), scales))
    }

    fn residuals(&mut self, x: &[f64]) -> Result<DVector<f64>, FitError> {
        if self.spec.jacobian == JacobianKind::Ad {
            let p = self.params_at(x);
            let (sol, traj) = solve_recorded(self.model, &p, &self.data.t, &self.spec.integrator)?;
            self.rhs_evals += sol.stats.rhs_evals + sol.stats.rhs_evals_dual;
            let r = self.residual_vector(&sol.observables, x);
            self.recorded = Some((x.to_vec(), r.clone(), traj));
            return Ok(r);
        }
        self.real_residuals(x)
    }

    fn jacobian(&mut self, x: &[f64]) -> Result<(DVector<f64>, DMatrix<f64>), FitError> {
        let (r, j) = self.structured_jacobian(x)?;
        Ok((r, j.into_dense()))
    }

    fn structured_jacobian(&mut self, x: &[f64]) -> Result<(DVector<f64>, Jacobian), FitError> {
        if let Some((xc, r, traj)) = self.recorded.take()
            && xc == x
        {
            let p = self.params_at(x);
            let (model, spec) = (self.model, self.spec);
            // A replay fails only where the direct dual solve would have had to reject a step
            // that the real solve accepted; that solve is then the fallback.
            if let Ok(bands) = banded::bands_along(model, &p, &traj, &spec.fitted, &spec.integrator)
            {
                self.count(&bands.stats);
                return Ok((r, self.jacobian_of(x, &bands)?));
            }
        }
        self.residuals_and_jacobian(x, self.spec.jacobian)
    }
}

/// A robust loss needs a scale > 0 (in noise SDs).
fn check_loss(e: &Estimation) -> Result<(), FitError> {
    if e.lm.loss != lm::Loss::Linear && !(e.loss_scale.is_finite() && e.loss_scale > 0.0) {
        return Err(FitError::Invalid(format!(
            "the {} loss's scale {} must be > 0 (noise SDs)",
            e.lm.loss.name(),
            e.loss_scale
        )));
    }
    Ok(())
}

/// Checks a specification against the model and the data.
fn check<Mo: ParametricModel<N>, const N: usize>(
    model: &Mo,
    spec: &FitSpec,
    data: &Observations,
) -> Result<(), FitError> {
    if spec.fitted.is_empty() {
        return Err(FitError::Invalid("no parameters to fit".into()));
    }
    check_loss(spec)?;
    let n = spec.columns();
    let observables = model.observable_names();
    let terms = spec
        .baseline
        .iter()
        .chain(spec.held_baseline.iter().map(|(t, _)| t));
    if let Some(term) = terms
        .into_iter()
        .find(|t| t.observable >= observables.len())
    {
        return Err(FitError::Invalid(format!(
            "baseline {} is on observable {}, not one of the model's {} ({})",
            term.name,
            term.observable,
            observables.len(),
            observables.join(", ")
        )));
    }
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
    let names = model.parameter_names();
    crate::sens::wrt_names(&spec.fitted, &names)?;
    for &(i, v) in &spec.fixed {
        match names.get(i) {
            None => {
                return Err(FitError::Invalid(format!(
                    "fixed parameter position {i} is not one of the model's {}",
                    names.len()
                )));
            }
            Some(name) if spec.fitted.contains(&i) => {
                return Err(FitError::Invalid(format!(
                    "{name} is both fitted and fixed (at {v})"
                )));
            }
            Some(_) => {}
        }
    }
    let residuals = data.t.len() * data.y.len();
    if residuals < n {
        return Err(FitError::Invalid(format!(
            "{} samples give {residuals} residuals, fewer than {n} fitted parameters",
            data.t.len()
        )));
    }
    Ok(())
}

/// Fits `spec.fitted` of `model` to `data` with the paper's bounded LM.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::{FitSpec, JacobianKind, Observations, fit};
/// // y = y0 e^{−k t} observed exactly at k = 2, y0 = 1; start from k = 3, y0 = 0.8.
/// let t: Vec<f64> = vec![0.25, 0.5, 1.0, 1.5];
/// let data = Observations { y: vec![t.iter().map(|t| (-2.0 * t).exp()).collect()], t };
/// let mut spec = FitSpec::new(&Decay, &[0, 1], JacobianKind::Ad);
/// spec.start = vec![3.0, 0.8];
/// let r = fit(&Decay, &spec, &data).unwrap();
/// assert!((r.params[0].estimate - 2.0).abs() < 1e-3 && (r.params[1].estimate - 1.0).abs() < 1e-3);
/// ```
pub fn fit<Mo: ParametricModel<N>, const N: usize>(
    model: &Mo,
    spec: &FitSpec,
    data: &Observations,
) -> Result<FitResult, FitError> {
    joint::fit_single(model, spec, data)
}

/// The cost rᵀr of the fitted parameters at `params` (the others at the model's values).
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::{FitSpec, JacobianKind, Observations, cost_at};
/// let t: Vec<f64> = vec![0.5, 1.0];
/// let data = Observations { y: vec![t.iter().map(|t| (-2.0 * t).exp()).collect()], t };
/// let spec = FitSpec::new(&Decay, &[0], JacobianKind::Ad);
/// assert!(cost_at(&Decay, &spec, &[2.0], &data).unwrap() < 1e-12);
/// assert!(cost_at(&Decay, &spec, &[3.0], &data).unwrap() > 1e-3);
/// ```
pub fn cost_at<Mo: ParametricModel<N>, const N: usize>(
    model: &Mo,
    spec: &FitSpec,
    params: &[f64],
    data: &Observations,
) -> Result<f64, FitError> {
    ModelProblem::new(model, spec, data)?
        .real_residuals(params)
        .map(|r| r.norm_squared())
}

/// [`cost_at`] with the model's observables at `data.t` already solved (`predicted`, one series
/// per observable, as [`solve`] returns them): what a study reuses for all the data sets of one
/// model at its true values.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::{FitSpec, JacobianKind, Observations, cost_at, cost_of_predictions};
/// use neolung::model::{ParametricModel, solve};
/// let t: Vec<f64> = vec![0.5, 1.0];
/// let data = Observations { y: vec![vec![0.4, 0.1]], t };
/// let spec = FitSpec::new(&Decay, &[0], JacobianKind::Ad);
/// let at_truth = solve(&Decay, &Decay.parameter_values(), &data.t, &spec.integrator).unwrap();
/// let cost = cost_of_predictions(&Decay, &spec, &data, &at_truth.observables).unwrap();
/// assert_eq!(cost, cost_at(&Decay, &spec, &spec.truth, &data).unwrap());
/// assert!(cost_of_predictions(&Decay, &spec, &data, &[vec![0.4]]).is_err()); // one sample short
/// ```
pub fn cost_of_predictions<Mo: ParametricModel<N>, const N: usize>(
    model: &Mo,
    spec: &FitSpec,
    data: &Observations,
    predicted: &[Vec<f64>],
) -> Result<f64, FitError> {
    let problem = ModelProblem::new(model, spec, data)?;
    if predicted.len() != data.y.len() || predicted.iter().any(|y| y.len() != data.t.len()) {
        return Err(FitError::Invalid(format!(
            "the predictions must hold one series of {} samples for each of the {} observables",
            data.t.len(),
            data.y.len()
        )));
    }
    Ok(problem
        .residual_vector(predicted, &spec.truth)
        .norm_squared())
}

/// The random stream `stream` of seed `seed` (ChaCha8): one stream per independent task, so
/// results do not depend on the thread count.
///
/// ```
/// use rand::RngExt;
/// let (mut a, mut b) = (neolung::fit::rng(7, 1), neolung::fit::rng(7, 1));
/// assert_eq!(a.random::<u64>(), b.random::<u64>());
/// ```
pub fn rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

/// Pseudo-data: the model's observables at its own parameter values, solved at `times`, kept
/// on `window` `[start, end)`, plus Gaussian noise (`Additive`: σ = level·max|observable| on the
/// window; `Proportional`: σ_i = level·|y_i|), drawn observable after observable: [`add_noise`]
/// on [`clean_data`].
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::{Noise, pseudo_data, rng};
/// use neolung::ode::Options;
/// let times = [0.0, 0.5, 1.0, 1.5];
/// let d = pseudo_data(&Decay, &times, (0.5, 1.5), 0.0, Noise::Additive, &Options::default(), &mut rng(1, 0)).unwrap();
/// assert_eq!(d.t, [0.5, 1.0]);
/// assert!((d.y[0][1] - (-2.0f64).exp()).abs() < 1e-7);
/// ```
pub fn pseudo_data<Mo: ParametricModel<N>, const N: usize>(
    model: &Mo,
    times: &[f64],
    window: (f64, f64),
    level: f64,
    noise: Noise,
    opts: &Options,
    rng: &mut ChaCha8Rng,
) -> Result<Observations, FitError> {
    with_noise(&clean_data(model, times, window, opts), level, noise, rng)
}

/// [`add_noise`] on the result of [`clean_data`]: a bad noise level is reported before a failed
/// solve.
pub(crate) fn with_noise(
    clean: &Result<Observations, FitError>,
    level: f64,
    noise: Noise,
    rng: &mut ChaCha8Rng,
) -> Result<Observations, FitError> {
    match clean {
        Ok(clean) => add_noise(clean, level, noise, rng),
        Err(e) => check_noise_level(level).and(Err(e.clone())),
    }
}

/// The noise-free pseudo-data: the model's observables at its own parameter values, solved at
/// `times` and kept on `window` `[start, end)`.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::clean_data;
/// use neolung::ode::Options;
/// let d = clean_data(&Decay, &[0.0, 0.5, 1.0, 1.5], (0.5, 1.5), &Options::default()).unwrap();
/// assert_eq!(d.t, [0.5, 1.0]);
/// assert!((d.y[0][1] - (-2.0f64).exp()).abs() < 1e-7);
/// ```
pub fn clean_data<Mo: ParametricModel<N>, const N: usize>(
    model: &Mo,
    times: &[f64],
    (a, b): (f64, f64),
    opts: &Options,
) -> Result<Observations, FitError> {
    let sol = solve(model, &model.parameter_values(), times, opts)?;
    let keep: Vec<usize> = (0..sol.t.len())
        .filter(|&i| sol.t.get(i).is_some_and(|&t| t >= a - 1e-9 && t < b - 1e-9))
        .collect();
    let pick = |v: &[f64]| -> Vec<f64> { keep.iter().filter_map(|&i| v.get(i).copied()).collect() };
    Ok(Observations {
        t: pick(&sol.t),
        y: sol.observables.iter().map(|v| pick(v)).collect(),
    })
}

/// `clean` plus Gaussian noise of `level` (see [`pseudo_data`]), drawn observable after
/// observable.
///
/// ```
/// use neolung::fit::{Noise, Observations, add_noise, rng};
/// let clean = Observations { t: vec![0.0, 1.0], y: vec![vec![1.0, -2.0]] };
/// let noisy = add_noise(&clean, 0.1, Noise::Additive, &mut rng(1, 0)).unwrap();
/// assert_eq!(noisy.t, clean.t);
/// assert!(noisy.y[0].iter().zip(&clean.y[0]).all(|(n, c)| n != c));
/// assert!(add_noise(&clean, -0.1, Noise::Additive, &mut rng(1, 0)).is_err());
/// ```
pub fn add_noise(
    clean: &Observations,
    level: f64,
    noise: Noise,
    rng: &mut ChaCha8Rng,
) -> Result<Observations, FitError> {
    check_noise_level(level)?;
    let y = (clean.y.iter())
        .map(|v| {
            let max = v.iter().map(|x| x.abs()).fold(0.0, f64::max);
            v.iter()
                .map(|&y| {
                    let z: f64 = StandardNormal.sample(rng);
                    let sigma = match noise {
                        Noise::Additive => level * max,
                        Noise::Proportional => level * y.abs(),
                    };
                    y + sigma * z
                })
                .collect()
        })
        .collect();
    Ok(Observations {
        t: clean.t.clone(),
        y,
    })
}

/// A noise level is a fraction ≥ 0.
fn check_noise_level(level: f64) -> Result<(), FitError> {
    if level.is_finite() && level >= 0.0 {
        Ok(())
    } else {
        Err(FitError::Invalid(format!(
            "noise level {level} must be >= 0"
        )))
    }
}
