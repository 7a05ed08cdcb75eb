//! Parameter sensitivities of a model's observables: exact ones from dual numbers pushed through
//! the integrator ([`ad`]), and the paper's finite differences as the comparison path ([`fd`]).
//!
//! Both work on any [`ParametricModel`](crate::model::ParametricModel) and give *relative*
//! sensitivities `μ_j ∂y/∂μ_j` (the derivative with respect to ln μ_j) of every observable at
//! every output time, and both build the paper's scaled matrix Ŝ on an analysis window with
//! [`Sensitivities::scaled_matrix`].
//!
//! ```
//! # use neolung::doc_models::Decay;
//! use neolung::ode::Options;
//! use neolung::sens::ad;
//! let times: Vec<f64> = (0..=10).map(|i| 0.1 * i as f64).collect();
//! let sens = ad::sensitivities(&Decay, &[0, 1], &times, &Options::default()).unwrap();
//! let m = sens.scaled_matrix((0.0, 2.0)).unwrap();
//! assert_eq!((m.nrows(), m.ncols()), (11, 2)); // one observable at 11 times, two parameters
//! ```
// Indices run over the window's sample indices, taken from the same `t` the rows align with.
#![allow(clippy::indexing_slicing)]

pub mod ad;
pub mod banded;
pub mod fd;

use crate::model::{ModelError, SolveError};
use crate::ode::Stats;
use nalgebra::DMatrix;

/// Why a sensitivity computation could not run.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::ode::Options;
/// use neolung::sens::{SensError, ad};
/// let e = ad::sensitivities(&Decay, &[], &[1.0], &Options::default()).unwrap_err();
/// assert_eq!(e, SensError::NoParameters);
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SensError {
    /// No parameters to differentiate.
    #[error("no parameters to differentiate")]
    NoParameters,
    /// More directions than one dual solve carries.
    #[error("{0} parameters; at most {1}")]
    TooManyParameters(usize, usize),
    /// A parameter index outside the model's parameter vector.
    #[error("parameter index {0} outside the model's {1} parameters")]
    BadIndex(usize, usize),
    /// A parameter listed twice.
    #[error("parameter {0} is listed twice")]
    Repeated(String),
    /// A finite-difference step outside (0, 1).
    #[error("finite-difference step {0} must lie in (0, 1)")]
    BadStep(f64),
    /// A relative or logarithmic step at a zero or non-finite value.
    #[error(
        "{0} = {1}: a relative or logarithmic finite-difference step is undefined at a zero \
         value; give the parameter a non-zero value"
    )]
    ZeroValue(String, f64),
    /// No output time inside the analysis window.
    #[error("no output times in the analysis window t = {0} … {1} s")]
    EmptyWindow(f64, f64),
    /// An observable identically zero on the window (it cannot be scaled).
    #[error("observable {0} is identically zero on the analysis window; it cannot be scaled")]
    ZeroOutput(String),
    /// A sensitivity came out NaN or infinite although the solve succeeded (with sensitivity
    /// error control off, or along a replayed trajectory, nothing else tests it).
    #[error(
        "the sensitivity of {output} to {param} is not finite at t = {t} s: the model's \
         derivative is undefined there"
    )]
    NotFinite {
        /// The observable.
        output: String,
        /// The parameter.
        param: String,
        /// The output time.
        t: f64,
    },
    /// The model refused a parameter vector.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A solve failed.
    #[error(transparent)]
    Solve(#[from] SolveError),
}

/// Relative sensitivities of a model's observables along a trajectory.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::ode::Options;
/// use neolung::sens::ad;
/// let sens = ad::sensitivities(&Decay, &[0], &[0.0, 1.0], &Options::default()).unwrap();
/// assert_eq!((sens.params.clone(), sens.outputs.clone()), (vec!["k".to_string()], vec!["y".to_string()]));
/// // y = e^{−k t}: k ∂y/∂k = −k t e^{−k t}, −2 e^{−2} at t = 1.
/// assert!((sens.d[0][1][0] + 2.0 * (-2.0f64).exp()).abs() < 1e-7);
/// assert_eq!(sens.d[0][0][0], 0.0); // y(0) does not depend on k
/// ```
#[derive(Clone, Debug)]
pub struct Sensitivities {
    /// The parameter names, one column each.
    pub params: Vec<String>,
    /// Their values.
    pub param_values: Vec<f64>,
    /// The observable names.
    pub outputs: Vec<String>,
    /// Output times.
    pub t: Vec<f64>,
    /// `y[k][i]`: observable `k` at `t[i]`.
    pub y: Vec<Vec<f64>>,
    /// `d[k][i][j] = μ_j ∂y_k(t_i)/∂μ_j`.
    pub d: Vec<Vec<Vec<f64>>>,
    /// Integrator work (summed over all solves for finite differences).
    pub stats: Stats,
    /// The states' values and relative sensitivities at the same times (exact and
    /// finite-difference computations fill them; the banded one leaves them out).
    pub states: Option<StateSensitivities>,
    /// Wall time (s).
    pub wall_seconds: f64,
}

/// The states along the solve of a [`Sensitivities`] and their relative sensitivities, flat in
/// C order (time, then parameter, then state): what AMICI calls `x` and, unscaled, `sx`.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::ode::Options;
/// use neolung::sens::ad;
/// let s = ad::sensitivities(&Decay, &[0, 1], &[0.0, 1.0], &Options::default()).unwrap();
/// let x = s.states.unwrap();
/// assert_eq!((x.n, x.x.len(), x.d.len()), (1, 2, 4));
/// // Decay observes its state: the state's sensitivities are the observable's.
/// assert_eq!((x.value(1, 0), x.sensitivity(1, 0, 0)), (s.y[0][1], s.d[0][1][0]));
/// ```
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StateSensitivities {
    /// The number of states.
    pub n: usize,
    /// The number of parameters.
    pub params: usize,
    /// `x[i·n + k]`: state k at the i-th output time.
    pub x: Vec<f64>,
    /// `d[(i·params + j)·n + k] = μ_j ∂x_k(t_i)/∂μ_j`.
    pub d: Vec<f64>,
}

impl StateSensitivities {
    /// State `k` at output `i`.
    ///
    /// ```
    /// use neolung::sens::StateSensitivities;
    /// let s = StateSensitivities { n: 2, params: 1, x: vec![1.0, 2.0], d: vec![0.5, 0.25] };
    /// assert_eq!(s.value(0, 1), 2.0);
    /// ```
    pub fn value(&self, i: usize, k: usize) -> f64 {
        self.x.get(i * self.n + k).copied().unwrap_or(f64::NAN)
    }

    /// μ_j ∂x_k/∂μ_j at output `i`.
    ///
    /// ```
    /// use neolung::sens::StateSensitivities;
    /// let s = StateSensitivities { n: 2, params: 1, x: vec![1.0, 2.0], d: vec![0.5, 0.25] };
    /// assert_eq!(s.sensitivity(0, 0, 1), 0.25);
    /// ```
    pub fn sensitivity(&self, i: usize, j: usize, k: usize) -> f64 {
        (self.d.get((i * self.params + j) * self.n + k).copied()).unwrap_or(f64::NAN)
    }
}

impl Sensitivities {
    /// Indices of the output times in the window `[start, end)`.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::ode::Options;
    /// use neolung::sens::ad;
    /// let sens = ad::sensitivities(&Decay, &[0], &[0.0, 0.5, 1.0], &Options::default()).unwrap();
    /// assert_eq!(sens.window((0.5, 1.0)), [1]);
    /// ```
    pub fn window(&self, (a, b): (f64, f64)) -> Vec<usize> {
        (0..self.t.len())
            .filter(|&i| self.t[i] >= a - 1e-9 && self.t[i] < b - 1e-9)
            .collect()
    }

    /// Max |y_k| over the window, per observable (the fixed output scales).
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::ode::Options;
    /// use neolung::sens::ad;
    /// let sens = ad::sensitivities(&Decay, &[0], &[0.0, 1.0], &Options::default()).unwrap();
    /// assert_eq!(sens.output_scales((0.0, 2.0)), [1.0]); // y(0) = 1 is the largest
    /// ```
    pub fn output_scales(&self, window: (f64, f64)) -> Vec<f64> {
        let w = self.window(window);
        let m = |v: &[f64]| w.iter().map(|&i| v[i].abs()).fold(0.0, f64::max);
        self.y.iter().map(|v| m(v)).collect()
    }

    /// The paper's scaled relative sensitivity matrix Ŝ: the rows of each observable on the
    /// window in turn, each divided by the observable's max |value| there, columns
    /// `μ_j ∂ŷ/∂μ_j`.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::ode::Options;
    /// use neolung::sens::ad;
    /// let sens = ad::sensitivities(&Decay, &[0, 1], &[0.0, 1.0], &Options::default()).unwrap();
    /// let m = sens.scaled_matrix((0.0, 2.0)).unwrap();
    /// assert_eq!(m[(1, 0)], sens.d[0][1][0] / 1.0);
    /// assert!(sens.scaled_matrix((5.0, 6.0)).is_err()); // no output times there
    /// ```
    pub fn scaled_matrix(&self, window: (f64, f64)) -> Result<DMatrix<f64>, SensError> {
        self.scaled_matrix_with(window, &self.output_scales(window))
    }

    /// Ŝ with given output scales (to hold the nominal scales fixed across computations).
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::ode::Options;
    /// use neolung::sens::ad;
    /// let sens = ad::sensitivities(&Decay, &[0], &[0.0, 1.0], &Options::default()).unwrap();
    /// let w = (0.0, 2.0);
    /// let doubled = sens.scaled_matrix_with(w, &[2.0]).unwrap();
    /// assert!((doubled * 2.0 - sens.scaled_matrix(w).unwrap()).norm() < 1e-15);
    /// ```
    pub fn scaled_matrix_with(
        &self,
        window: (f64, f64),
        scales: &[f64],
    ) -> Result<DMatrix<f64>, SensError> {
        let w = self.window(window);
        if w.is_empty() {
            return Err(SensError::EmptyWindow(window.0, window.1));
        }
        if let Some((name, _)) = (self.outputs.iter().zip(scales))
            .find(|(_, s)| s.partial_cmp(&&0.0) != Some(std::cmp::Ordering::Greater))
        {
            return Err(SensError::ZeroOutput(name.clone()));
        }
        let m = w.len();
        let n = self.params.len();
        let outputs = self.d.len().min(scales.len());
        Ok(DMatrix::from_fn(outputs * m, n, |r, j| {
            let (k, i) = (r / m, w[r % m]);
            self.d[k][i][j] / scales[k]
        }))
    }

    /// The observable named `name`, if the model has it.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::ode::Options;
    /// use neolung::sens::ad;
    /// let sens = ad::sensitivities(&Decay, &[0], &[1.0], &Options::default()).unwrap();
    /// assert_eq!(sens.output("y"), Some(0));
    /// assert_eq!(sens.output("z"), None);
    /// ```
    pub fn output(&self, name: &str) -> Option<usize> {
        self.outputs.iter().position(|o| o == name)
    }
}

/// The names of the parameters at positions `wrt`, after checking the list: not empty, within
/// the model, not repeated.
pub(crate) fn wrt_names(wrt: &[usize], names: &[String]) -> Result<Vec<String>, SensError> {
    if wrt.is_empty() {
        return Err(SensError::NoParameters);
    }
    let mut out = Vec::with_capacity(wrt.len());
    for (k, &i) in wrt.iter().enumerate() {
        let name = names.get(i).ok_or(SensError::BadIndex(i, names.len()))?;
        if wrt[..k].contains(&i) {
            return Err(SensError::Repeated(name.clone()));
        }
        out.push(name.clone());
    }
    Ok(out)
}

/// How sensitivities are computed.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::ode::Options;
/// use neolung::sens::Method;
/// use neolung::sens::fd::FdOptions;
/// let opts = Options::default();
/// let ad = Method::Ad.sensitivities(&Decay, &[0], &[1.0], &opts).unwrap();
/// let fd = Method::Fd(FdOptions::default()).sensitivities(&Decay, &[0], &[1.0], &opts).unwrap();
/// assert!((ad.d[0][0][0] - fd.d[0][0][0]).abs() < 1e-3);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Exact, from dual numbers.
    Ad,
    /// Finite differences.
    Fd(fd::FdOptions),
}

impl Method {
    /// `ad`, `fd` (forward) or `central`.
    ///
    /// ```
    /// use neolung::sens::Method;
    /// use neolung::sens::fd::{FdOptions, Scheme};
    /// assert_eq!(Method::Ad.name(), "ad");
    /// assert_eq!(Method::Fd(FdOptions::default()).name(), "fd");
    /// let central = FdOptions::central();
    /// assert_eq!(Method::Fd(central).name(), "central");
    /// ```
    pub fn name(&self) -> &'static str {
        match self {
            Method::Ad => "ad",
            Method::Fd(o) if o.scheme == fd::Scheme::Central => "central",
            Method::Fd(_) => "fd",
        }
    }

    /// The sensitivities of `model` at its own parameter values by this method.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::ode::Options;
    /// use neolung::sens::Method;
    /// let s = Method::Ad.sensitivities(&Decay, &[0, 1], &[0.5], &Options::default()).unwrap();
    /// assert_eq!(s.params, ["k", "y0"]);
    /// ```
    pub fn sensitivities<Mo: crate::model::ParametricModel<N>, const N: usize>(
        &self,
        model: &Mo,
        wrt: &[usize],
        times: &[f64],
        opts: &crate::ode::Options,
    ) -> Result<Sensitivities, SensError> {
        match self {
            Method::Ad => ad::sensitivities(model, wrt, times, opts),
            Method::Fd(o) => fd::sensitivities(model, wrt, times, opts, o),
        }
    }
}
