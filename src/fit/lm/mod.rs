//! The bound-constrained Levenberg–Marquardt method with trust-region control of the paper (the
//! group's code after Kelley, in its LM mode), as ALGORITHMS.md pins it down:
//! cost `f = rᵀr`, variables scaled to z ∈ [0, 1] by the bounds, LM parameter ν starting at 0.2,
//! an ε-active set with scaled-gradient steps on active variables, projected trials and the ratio
//! test, stopping on ‖pg‖ ≤ tol, f ≤ tol², |ared| ≤ tol² or the iteration limit.
//!
//! The problem (residuals and Jacobian) is kept apart from the solver ([`Problem`]), and every
//! iteration is recorded ([`Iteration`]).
//!
//! ```
//! use nalgebra::{DMatrix, DVector};
//! use neolung::fit::lm::{minimize, LmOptions, Problem, Status};
//! // r(x) = x − 3 on [0, 2]: the optimum sits on the upper bound.
//! struct P;
//! impl Problem for P {
//!     type Error = String;
//!     fn residuals(&mut self, x: &[f64]) -> Result<DVector<f64>, String> {
//!         Ok(DVector::from_vec(vec![x[0] - 3.0]))
//!     }
//!     fn jacobian(&mut self, _x: &[f64]) -> Result<(DVector<f64>, DMatrix<f64>), String> {
//!         Ok((DVector::from_vec(vec![_x[0] - 3.0]), DMatrix::from_element(1, 1, 1.0)))
//!     }
//! }
//! let r = minimize(&mut P, &[1.0], &[0.0], &[2.0], &LmOptions::default()).unwrap();
//! assert!((r.x[0] - 2.0).abs() < 1e-12);
//! assert_eq!(r.status, Status::ConvergedGradient);
//! ```
// Indices run over the free/active split of the n fitted variables, and the SVD's n columns.
#![allow(clippy::indexing_slicing)]

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

mod jacobian;
mod loss;
mod scaled;
pub use jacobian::{Block, Blocks, Jacobian};
pub(crate) use loss::Robust;
pub use loss::{Loss, UnknownLoss};
pub use scaled::minimize_scaled;

/// A least-squares problem: residuals, and residuals with their Jacobian (m × n).
///
/// ```
/// use nalgebra::{DMatrix, DVector};
/// use neolung::fit::lm::{LmOptions, Problem, minimize};
/// // Fit y = a + b·t to three exact points of y = 1 + 2t.
/// struct Line;
/// impl Problem for Line {
///     type Error = String;
///     fn residuals(&mut self, x: &[f64]) -> Result<DVector<f64>, String> {
///         Ok(DVector::from_iterator(3, (0..3).map(|i| x[0] + x[1] * i as f64 - (1.0 + 2.0 * i as f64))))
///     }
///     fn jacobian(&mut self, x: &[f64]) -> Result<(DVector<f64>, DMatrix<f64>), String> {
///         let j = DMatrix::from_fn(3, 2, |i, c| if c == 0 { 1.0 } else { i as f64 });
///         Ok((self.residuals(x)?, j))
///     }
/// }
/// let r = minimize(&mut Line, &[0.5, 0.5], &[0.0, 0.0], &[5.0, 5.0], &LmOptions::default()).unwrap();
/// assert!((r.x[0] - 1.0).abs() < 1e-3 && (r.x[1] - 2.0).abs() < 1e-3); // f ≤ tol² = 1e-8
/// ```
pub trait Problem {
    /// Why a model evaluation failed (recorded in [`Status::ModelFailure`]).
    type Error: std::fmt::Display;
    /// Residuals at `x` (an error is a failed model evaluation: a rejected trial).
    ///
    /// ```
    /// # use neolung::doc_models::Line;
    /// # use neolung::fit::lm::Problem;
    /// let r = Line.residuals(&[1.0, 2.0]).unwrap();
    /// assert_eq!(r.norm(), 0.0);
    /// ```
    fn residuals(&mut self, x: &[f64]) -> Result<DVector<f64>, Self::Error>;
    /// Residuals and Jacobian ∂r/∂x at `x`.
    ///
    /// ```
    /// # use neolung::doc_models::Line;
    /// # use neolung::fit::lm::Problem;
    /// let (_, j) = Line.jacobian(&[0.0, 0.0]).unwrap();
    /// assert_eq!((j.nrows(), j.ncols(), j[(2, 1)]), (3, 2, 2.0));
    /// ```
    fn jacobian(&mut self, x: &[f64]) -> Result<(DVector<f64>, DMatrix<f64>), Self::Error>;

    /// Residuals and Jacobian at `x` as the problem holds it, dense or in [`Blocks`]: what the
    /// solvers call. The default is [`jacobian`](Problem::jacobian)'s dense matrix.
    ///
    /// ```
    /// # use neolung::doc_models::Line;
    /// use neolung::fit::lm::Problem;
    /// let (_, j) = Line.structured_jacobian(&[0.0, 0.0]).unwrap();
    /// assert_eq!(j.shape(), (3, 2));
    /// ```
    fn structured_jacobian(&mut self, x: &[f64]) -> Result<(DVector<f64>, Jacobian), Self::Error> {
        let (r, j) = self.jacobian(x)?;
        Ok((r, Jacobian::Dense(j)))
    }

    /// Each residual's scale `C` under a robust [`Loss`] ([`LmOptions::loss`]): `None` (the
    /// default) for 1 throughout, as scipy's `f_scale = 1`.
    ///
    /// ```
    /// # use neolung::doc_models::Line;
    /// # use neolung::fit::lm::Problem;
    /// assert!(Line.loss_scales().is_none());
    /// ```
    fn loss_scales(&self) -> Option<DVector<f64>> {
        None
    }
}

/// Solver settings.
///
/// ```
/// # use neolung::doc_models::Line;
/// # use neolung::fit::lm::Problem;
/// use neolung::fit::lm::{LmOptions, Status, minimize};
/// let mut opts = LmOptions::default();
/// opts.max_iter = 1;
/// assert_eq!(LmOptions::default().nu0, 0.2); // the paper's starting ν
/// let r = minimize(&mut Line, &[4.0, 0.1], &[0.0, 0.0], &[5.0, 5.0], &opts).unwrap();
/// assert!(r.iterations <= 1);
/// assert!(r.status == Status::IterationLimit || r.status.converged());
/// ```
#[derive(Clone, Debug, Serialize)]
#[non_exhaustive]
pub struct LmOptions {
    /// Initial LM parameter ν ("regularisation parameter", 0.2 in the paper).
    pub nu0: f64,
    /// Tolerance on ‖pg‖; f and |ared| are compared with tol².
    pub tol: f64,
    /// Maximum number of iterations (accepted steps).
    pub max_iter: usize,
    /// Maximum consecutive rejected trials before giving up.
    pub max_rejections: usize,
    /// The loss of each residual (least squares by default), at the problem's
    /// [`loss_scales`](Problem::loss_scales); the cost is then `Σ C² ρ((r/C)²)`.
    pub loss: Loss,
}

impl Default for LmOptions {
    fn default() -> Self {
        LmOptions {
            nu0: 0.2,
            tol: 1e-4,
            max_iter: 100,
            max_rejections: 40,
            loss: Loss::Linear,
        }
    }
}

/// Why the iteration stopped.
///
/// ```
/// # use neolung::doc_models::Line;
/// # use neolung::fit::lm::Problem;
/// use neolung::fit::lm::{LmOptions, Status, minimize};
/// let r = minimize(&mut Line, &[0.5, 0.5], &[0.0, 0.0], &[5.0, 5.0], &LmOptions::default()).unwrap();
/// assert!(r.status.converged());
/// assert!(!Status::Stalled.converged());
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Status {
    /// ‖pg‖ ≤ tol.
    ConvergedGradient,
    /// f ≤ tol².
    ConvergedCost,
    /// |ared| ≤ tol²: no further decrease.
    ConvergedStep,
    /// The iteration limit was reached.
    IterationLimit,
    /// Too many consecutive rejected trials.
    Stalled,
    /// The model could not be evaluated at the start or an accepted point.
    ModelFailure(String),
}

impl Status {
    /// The status as the JSON outputs name it (`converged-gradient`, …).
    ///
    /// ```
    /// use neolung::fit::lm::Status;
    /// assert_eq!(Status::ConvergedGradient.name(), "converged-gradient");
    /// assert_eq!(Status::ModelFailure("V_c left (0, V_c,max)".into()).name(), "model-failure");
    /// ```
    pub fn name(&self) -> &'static str {
        match self {
            Status::ConvergedGradient => "converged-gradient",
            Status::ConvergedCost => "converged-cost",
            Status::ConvergedStep => "converged-step",
            Status::IterationLimit => "iteration-limit",
            Status::Stalled => "stalled",
            Status::ModelFailure(_) => "model-failure",
        }
    }

    /// Whether one of the three convergence tests stopped it.
    ///
    /// ```
    /// use neolung::fit::lm::Status;
    /// assert!(Status::ConvergedStep.converged());
    /// assert!(!Status::IterationLimit.converged());
    /// ```
    pub fn converged(&self) -> bool {
        matches!(
            self,
            Status::ConvergedGradient | Status::ConvergedCost | Status::ConvergedStep
        )
    }
}

/// One row of the iteration history (row 0: the start).
///
/// ```
/// # use neolung::doc_models::Line;
/// # use neolung::fit::lm::Problem;
/// use neolung::fit::lm::{LmOptions, minimize};
/// let r = minimize(&mut Line, &[0.5, 0.5], &[0.0, 0.0], &[5.0, 5.0], &LmOptions::default()).unwrap();
/// let (first, last) = (&r.history[0], r.history.last().unwrap());
/// assert_eq!(first.iteration, 0);
/// assert!(last.cost < first.cost);
/// assert_eq!(r.history.len(), r.iterations + 1);
/// ```
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Iteration {
    /// Iteration number.
    pub iteration: usize,
    /// ‖pg‖ in the scaled variables.
    #[serde(deserialize_with = "crate::fit::f64_or_nan")]
    pub gradient_norm: f64,
    /// Cost f = rᵀr.
    #[serde(deserialize_with = "crate::fit::f64_or_nan")]
    pub cost: f64,
    /// LM parameter after this iteration.
    #[serde(deserialize_with = "crate::fit::f64_or_nan")]
    pub nu: f64,
    /// Trials rejected in this iteration (model failures included).
    pub rejected_trials: usize,
    /// Condition number of the scaled Jacobian.
    #[serde(deserialize_with = "crate::fit::f64_or_nan")]
    pub cond_j: f64,
}

/// The outcome of a minimisation.
///
/// ```
/// # use neolung::doc_models::Line;
/// # use neolung::fit::lm::Problem;
/// use neolung::fit::lm::{LmOptions, minimize};
/// let r = minimize(&mut Line, &[0.5, 0.5], &[0.0, 0.0], &[5.0, 5.0], &LmOptions::default()).unwrap();
/// assert!(r.cost < 1e-8);
/// assert!(r.jacobian_evals >= 1 && r.jacobian_evals <= r.iterations + 1);
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct LmResult {
    /// The estimate.
    pub x: Vec<f64>,
    /// Final cost (`rᵀr`, or `Σ C² ρ((r/C)²)` under a robust loss).
    pub cost: f64,
    /// Final ‖pg‖.
    pub gradient_norm: f64,
    /// Why it stopped.
    pub status: Status,
    /// Accepted iterations.
    pub iterations: usize,
    /// Per-iteration history.
    pub history: Vec<Iteration>,
    /// Residual-only evaluations.
    pub residual_evals: usize,
    /// Residual-and-Jacobian evaluations.
    pub jacobian_evals: usize,
    /// The residuals at `x` (empty after a failure at the start).
    #[serde(skip)]
    pub residuals: DVector<f64>,
    /// The problem's Jacobian ∂r/∂x at `x`, always evaluated there (empty after a failure at
    /// the start).
    #[serde(skip)]
    pub jacobian: Jacobian,
}

/// Bad solver input.
///
/// ```
/// # use neolung::doc_models::Line;
/// # use neolung::fit::lm::Problem;
/// use neolung::fit::lm::{LmOptions, minimize};
/// // Bounds in the wrong order are refused before anything is evaluated.
/// let e = minimize(&mut Line, &[0.5, 0.5], &[1.0, 0.0], &[0.0, 5.0], &LmOptions::default()).unwrap_err();
/// assert!(e.to_string().starts_with("invalid least-squares problem"));
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LmError {
    /// Start values and bounds of different lengths, or none.
    #[error(
        "invalid least-squares problem: {start} start values, {lower} lower and {upper} upper bounds"
    )]
    Dimensions {
        /// Start values given.
        start: usize,
        /// Lower bounds given.
        lower: usize,
        /// Upper bounds given.
        upper: usize,
    },
    /// A variable whose bounds are not ordered or whose start is not finite.
    #[error(
        "invalid least-squares problem: variable {variable}: bounds [{lower}, {upper}] must satisfy lower < upper, start {start} finite"
    )]
    Bounds {
        /// Its position.
        variable: usize,
        /// Lower bound.
        lower: f64,
        /// Upper bound.
        upper: f64,
        /// Start.
        start: f64,
    },
}

struct State {
    z: DVector<f64>,
    /// The residuals of the Gauss–Newton model: the problem's, scaled under a robust loss.
    r: DVector<f64>,
    /// The problem's own residuals where the loss scaled them.
    raw: Option<DVector<f64>>,
    /// ∂r/∂x, the problem's own Jacobian.
    j: Jacobian,
    /// ∂r/∂z of the Gauss–Newton model: J·diag(d), scaled under a robust loss.
    jz: Jacobian,
    /// For a long recording's Jacobian, J_zᵀJ_z formed once per accepted point: the scaled
    /// LM's damped steps take its free rows and columns, trial after trial.
    gram: Option<DMatrix<f64>>,
    /// For a Jacobian in blocks, the order of its columns that keeps the Cholesky factors of
    /// the damped normal equations sparse ([`Blocks::envelope_order`]).
    order: Option<Vec<usize>>,
    f: f64,
    g: DVector<f64>,
    pg_norm: f64,
    cond: f64,
}

fn record(iteration: usize, s: &State, nu: f64, rejected_trials: usize) -> Iteration {
    Iteration {
        iteration,
        gradient_norm: s.pg_norm,
        cost: s.f,
        nu,
        rejected_trials,
        cond_j: s.cond,
    }
}

/// How the solver sees the problem: the box scaling x = lo + d ∘ z, z ∈ [0, 1], and the loss
/// that makes its cost and Gauss–Newton model from the residuals.
struct Scaling {
    lo: DVector<f64>,
    d: DVector<f64>,
    robust: Robust,
}

impl Scaling {
    /// The scaling of the box, after checking it, and the start projected into it; the loss
    /// at the problem's scales.
    fn new<P: Problem + ?Sized>(
        problem: &P,
        (x0, lower, upper): (&[f64], &[f64], &[f64]),
        loss: Loss,
    ) -> Result<(Scaling, DVector<f64>), LmError> {
        let n = x0.len();
        if n == 0 || lower.len() != n || upper.len() != n {
            return Err(LmError::Dimensions {
                start: n,
                lower: lower.len(),
                upper: upper.len(),
            });
        }
        let bad = |i: usize| {
            upper[i].is_nan() || lower[i].is_nan() || upper[i] <= lower[i] || !x0[i].is_finite()
        };
        if let Some(i) = (0..n).find(|&i| bad(i)) {
            return Err(LmError::Bounds {
                variable: i,
                lower: lower[i],
                upper: upper[i],
                start: x0[i],
            });
        }
        let lo = DVector::from_column_slice(lower);
        let d = DVector::from_fn(n, |i, _| upper[i] - lower[i]);
        let z0 = project(&DVector::from_fn(n, |i, _| (x0[i] - lower[i]) / d[i]));
        let robust = Robust::new(problem, loss);
        Ok((Scaling { lo, d, robust }, z0))
    }

    fn to_x(&self, z: &DVector<f64>) -> Vec<f64> {
        (0..z.len())
            .map(|i| self.lo[i] + self.d[i] * z[i])
            .collect()
    }
}

impl LmResult {
    /// A model failure before any iteration could be accepted.
    fn failure(
        x: Vec<f64>,
        msg: String,
        history: Vec<Iteration>,
        residual_evals: usize,
        jacobian_evals: usize,
    ) -> LmResult {
        LmResult {
            x,
            cost: f64::NAN,
            gradient_norm: f64::NAN,
            status: Status::ModelFailure(msg),
            iterations: 0,
            history,
            residual_evals,
            jacobian_evals,
            residuals: DVector::zeros(0),
            jacobian: Jacobian::Dense(DMatrix::zeros(0, 0)),
        }
    }
}

/// The first state, at `z0`, or the failed result if the model fails there.
fn start<P: Problem + ?Sized>(
    problem: &mut P,
    b: &Scaling,
    z0: DVector<f64>,
) -> Result<State, Box<LmResult>> {
    match problem.structured_jacobian(&b.to_x(&z0)) {
        Ok((r, j)) => Ok(state(z0, r, j, b)),
        Err(e) => Err(Box::new(LmResult::failure(
            b.to_x(&z0),
            e.to_string(),
            Vec::new(),
            0,
            1,
        ))),
    }
}

impl LmResult {
    /// The result at the final state `s`; the iterations are the history's accepted steps.
    fn at(
        s: State,
        b: &Scaling,
        status: Status,
        history: Vec<Iteration>,
        (residual_evals, jacobian_evals): (usize, usize),
    ) -> LmResult {
        LmResult {
            x: b.to_x(&s.z),
            cost: s.f,
            gradient_norm: s.pg_norm,
            status,
            iterations: history.len().saturating_sub(1),
            history,
            residual_evals,
            jacobian_evals,
            residuals: s.raw.unwrap_or(s.r),
            jacobian: s.j,
        }
    }
}

/// The tests both solvers make before a step: ‖pg‖ ≤ tol, f ≤ tol², the iteration limit.
fn stop_before_step(s: &State, it: usize, opts: &LmOptions) -> Option<Status> {
    if s.pg_norm <= opts.tol {
        Some(Status::ConvergedGradient)
    } else if s.f <= opts.tol * opts.tol {
        Some(Status::ConvergedCost)
    } else if it >= opts.max_iter {
        Some(Status::IterationLimit)
    } else {
        None
    }
}

fn project(z: &DVector<f64>) -> DVector<f64> {
    z.map(|v| v.clamp(0.0, 1.0))
}

/// The solver's state at `z` from the problem's residuals and Jacobian there: under a robust
/// loss, its cost and the scaled residuals and Jacobian of its Gauss–Newton model (the
/// problem's own kept for the result).
fn state(z: DVector<f64>, r: DVector<f64>, j: Jacobian, b: &Scaling) -> State {
    let f = b.robust.cost(&r);
    let (r, mut jz, raw) = if b.robust.loss == Loss::Linear {
        (r, j.clone(), None)
    } else {
        let (rs, js) = b.robust.scaled(r.clone(), j.clone());
        (rs, js, Some(r))
    };
    // J·diag(d): each column scaled (the same numbers as the product, without its n² work per row).
    jz.scale_columns(&b.d);
    let Curvature {
        g,
        gram,
        order,
        cond,
    } = match &jz {
        Jacobian::Dense(m) => dense_curvature(m, &r),
        Jacobian::Blocks(blocks) => blocks_curvature(blocks, &r),
    };
    let pg = &z - project(&(&z - &g));
    State {
        z,
        r,
        raw,
        f,
        pg_norm: pg.norm(),
        g,
        cond,
        j,
        jz,
        gram,
        order,
    }
}

/// What the steps take from J_z at a point: the gradient J_zᵀr, J_zᵀJ_z where it is formed,
/// the columns' order for its sparse factors, and J_z's condition number.
struct Curvature {
    g: DVector<f64>,
    gram: Option<DMatrix<f64>>,
    order: Option<Vec<usize>>,
    cond: f64,
}

fn dense_curvature(jz: &DMatrix<f64>, r: &DVector<f64>) -> Curvature {
    // A long recording's Jacobian is not copied into its transpose (nor summed at once).
    let tall = crate::linalg::is_tall(jz);
    let g = if tall {
        jz.tr_mul(r)
    } else {
        jz.transpose() * r
    };
    let gram = tall.then(|| crate::linalg::sparse_gram(jz));
    let sv = match &gram {
        // The condition number of the history, from the Gram matrix already formed.
        Some(g) => crate::linalg::singular_values_from_gram(g),
        None => jz.clone().singular_values().iter().copied().collect(),
    };
    let (smax, smin) = sv
        .iter()
        .fold((0.0f64, f64::INFINITY), |(a, b), &s| (a.max(s), b.min(s)));
    Curvature {
        g,
        gram,
        order: None,
        cond: if smin > 0.0 {
            smax / smin
        } else {
            f64::INFINITY
        },
    }
}

fn blocks_curvature(jz: &Blocks, r: &DVector<f64>) -> Curvature {
    let gram = jz.gram();
    let order = jz.envelope_order(&gram);
    let factor = crate::linalg::envelope::Envelope::factor(&gram, &order);
    Curvature {
        g: jz.tr_mul(r),
        cond: crate::linalg::condition_from_gram(&gram, factor.as_ref()),
        gram: Some(gram),
        order: Some(order),
    }
}

/// The LM step: on free variables `−V diag(σ/(ν+σ²)) Uᵀ r` from the SVD of the free columns of
/// J_z (σ ≤ 1e-12 σ₁ dropped); on active ones the scaled gradient step `−g/(1+ν)`.
fn step(s: &State, active: &[bool], nu: f64) -> DVector<f64> {
    let n = s.z.len();
    let mut d = DVector::zeros(n);
    let free: Vec<usize> = (0..n).filter(|&i| !active[i]).collect();
    if let (Some(gram), Some(order)) = (&s.gram, &s.order) {
        // A Jacobian in blocks: the damped normal equations (J_fᵀJ_f + ν I) d_f = −g_f, the
        // same step without the SVD's dropping of σ ≤ 1e-12 σ₁ (ν > 0 keeps them solvable).
        let df = damped_solve(gram, order, &free, |_| nu, &s.g);
        for (k, &i) in free.iter().enumerate() {
            d[i] = df.as_ref().map_or(0.0, |df| df[k]);
        }
    } else if let (false, Jacobian::Dense(jz)) = (free.is_empty(), &s.jz) {
        let jf = DMatrix::from_fn(jz.nrows(), free.len(), |i, k| jz[(i, free[k])]);
        if let Some(svd) = crate::linalg::svd(&jf) {
            let s1 = svd.values.iter().copied().fold(0.0, f64::max);
            let utr = svd.u.transpose() * &s.r;
            let mut w = DVector::zeros(svd.values.len());
            for (k, &sig) in svd.values.iter().enumerate() {
                if sig > 1e-12 * s1 {
                    w[k] = sig / (nu + sig * sig) * utr[k];
                }
            }
            let df = -(&svd.v * w);
            for (k, &i) in free.iter().enumerate() {
                d[i] = df[k];
            }
        }
    }
    for i in 0..n {
        if active[i] {
            d[i] = -s.g[i] / (1.0 + nu);
        }
    }
    d
}

/// The solution δ_f of (G_ff + diag(damping)) δ_f = −g_f on the `free` variables, with G's
/// sparse Cholesky factor in `order` (restricted to them); `None` if it is not positive
/// definite.
fn damped_solve(
    gram: &DMatrix<f64>,
    order: &[usize],
    free: &[usize],
    damping: impl Fn(usize) -> f64,
    g: &DVector<f64>,
) -> Option<DVector<f64>> {
    let mut a = DMatrix::from_fn(free.len(), free.len(), |k, l| gram[(free[k], free[l])]);
    for k in 0..free.len() {
        a[(k, k)] += damping(free[k]);
    }
    let mut position = vec![usize::MAX; gram.nrows()];
    for (k, &i) in free.iter().enumerate() {
        position[i] = k;
    }
    let local: Vec<usize> = (order.iter())
        .filter_map(|&i| position.get(i).copied().filter(|&k| k != usize::MAX))
        .collect();
    let factor = crate::linalg::envelope::Envelope::factor(&a, &local)?;
    Some(factor.solve(&DVector::from_fn(free.len(), |k, _| -g[free[k]])))
}

/// ```
/// use nalgebra::{DMatrix, DVector};
/// use neolung::fit::lm::{minimize, LmOptions, Problem};
/// // r(x) = (x0 - 3, 2 (x1 + 1)), with x1 bounded below by 0: the optimum sits on the bound.
/// struct Shifted;
/// impl Problem for Shifted {
///     type Error = String;
///     fn residuals(&mut self, x: &[f64]) -> Result<DVector<f64>, String> {
///         Ok(DVector::from_vec(vec![x[0] - 3.0, 2.0 * (x[1] + 1.0)]))
///     }
///     fn jacobian(&mut self, x: &[f64]) -> Result<(DVector<f64>, DMatrix<f64>), String> {
///         let j = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 2.0]);
///         Ok((self.residuals(x)?, j))
///     }
/// }
/// let r = minimize(&mut Shifted, &[1.0, 1.0], &[0.0, 0.0], &[10.0, 10.0], &LmOptions::default())
///     .unwrap();
/// assert!((r.x[0] - 3.0).abs() < 1e-3 && r.x[1].abs() < 1e-3, "{:?}", r.x);
/// ```
///
/// Minimises `rᵀr` over `lower ≤ x ≤ upper` from `x0` (projected into the bounds if outside).
pub fn minimize<P: Problem + ?Sized>(
    problem: &mut P,
    x0: &[f64],
    lower: &[f64],
    upper: &[f64],
    opts: &LmOptions,
) -> Result<LmResult, LmError> {
    let (b, z0) = Scaling::new(problem, (x0, lower, upper), opts.loss)?;
    let s = match start(problem, &b, z0) {
        Ok(s) => s,
        Err(failed) => return Ok(*failed),
    };
    let mut run = Descent {
        history: vec![record(0, &s, opts.nu0, 0)],
        s,
        nu: opts.nu0,
        it: 0,
        residual_evals: 0,
        jacobian_evals: 1,
    };
    let status = loop {
        if let Some(status) = stop_before_step(&run.s, run.it, opts) {
            break status;
        }
        if let Some(status) = run.iterate(problem, &b, opts) {
            break status;
        }
    };
    let Descent { s, history, .. } = run;
    Ok(LmResult::at(
        s,
        &b,
        status,
        history,
        (run.residual_evals, run.jacobian_evals),
    ))
}

/// The paper's descent as it goes: the current state, ν, the iterations and the evaluations.
struct Descent {
    s: State,
    nu: f64,
    it: usize,
    history: Vec<Iteration>,
    residual_evals: usize,
    jacobian_evals: usize,
}

impl Descent {
    /// One iteration: trial steps from the current state until one is accepted (`None`) or the
    /// descent stops (its status).
    fn iterate<P: Problem + ?Sized>(
        &mut self,
        problem: &mut P,
        b: &Scaling,
        opts: &LmOptions,
    ) -> Option<Status> {
        let tol2 = opts.tol * opts.tol;
        let mut rejected = 0;
        loop {
            if rejected >= opts.max_rejections {
                return Some(Status::Stalled);
            }
            let s = &self.s;
            let eps = 0.01f64.min(s.pg_norm.sqrt());
            let active: Vec<bool> = s.z.iter().map(|&zi| zi <= eps || zi >= 1.0 - eps).collect();
            let dz = step(s, &active, self.nu);
            let zt = project(&(&s.z + &dz));
            let st = &zt - &s.z;
            let pred = -s.g.dot(&st) - 0.5 * s.jz.mul(&st).norm_squared();
            self.residual_evals += 1;
            let ft = match problem.residuals(&b.to_x(&zt)) {
                Ok(rt) if rt.iter().all(|v| v.is_finite()) => b.robust.cost(&rt),
                _ => {
                    // A model failure at the trial point is a rejected trial.
                    rejected += 1;
                    self.nu *= 2.0;
                    continue;
                }
            };
            let ared = s.f - ft;
            if ared.abs() <= tol2 {
                if ared > 0.0 {
                    self.jacobian_evals += 1;
                    if let Ok((r, j)) = problem.structured_jacobian(&b.to_x(&zt)) {
                        self.accept(state(zt, r, j, b), rejected);
                    }
                }
                return Some(Status::ConvergedStep);
            }
            if ared < 0.0 {
                rejected += 1;
                self.nu *= 2.0;
                continue;
            }
            let rho = if pred > 0.0 { ared / pred } else { 1.0 };
            if rho < 0.25 {
                self.nu *= 2.0;
            } else if rho > 0.75 {
                self.nu /= 2.0;
            }
            self.jacobian_evals += 1;
            match problem.structured_jacobian(&b.to_x(&zt)) {
                Ok((r, j)) => self.accept(state(zt, r, j, b), rejected),
                Err(e) => return Some(Status::ModelFailure(e.to_string())),
            }
            return None;
        }
    }

    /// Moves to `s`, an accepted step after `rejected` rejected trials.
    fn accept(&mut self, s: State, rejected: usize) {
        self.s = s;
        self.it += 1;
        self.history
            .push(record(self.it, &self.s, self.nu, rejected));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Residuals and Jacobian from closures.
    struct Closure<R, J>(R, J);

    impl<R, J> Problem for Closure<R, J>
    where
        R: FnMut(&[f64]) -> DVector<f64>,
        J: FnMut(&[f64]) -> DMatrix<f64>,
    {
        type Error = String;
        fn residuals(&mut self, x: &[f64]) -> Result<DVector<f64>, String> {
            Ok((self.0)(x))
        }
        fn jacobian(&mut self, x: &[f64]) -> Result<(DVector<f64>, DMatrix<f64>), String> {
            Ok(((self.0)(x), (self.1)(x)))
        }
    }

    #[test]
    fn linear_least_squares_in_one_step_as_nu_vanishes() {
        // r = A x − b, 4 × 2, exact minimiser from the normal equations.
        let a = DMatrix::from_row_slice(4, 2, &[1.0, 0.5, 2.0, -1.0, 0.3, 1.5, -1.0, 2.0]);
        let b = DVector::from_vec(vec![1.0, 2.0, -0.5, 0.7]);
        let xs = (a.transpose() * &a)
            .lu()
            .solve(&(a.transpose() * &b))
            .unwrap();
        let (a1, b1, a2) = (a.clone(), b.clone(), a.clone());
        let mut p = Closure(
            move |x: &[f64]| &a1 * DVector::from_column_slice(x) - &b1,
            move |_x: &[f64]| a2.clone(),
        );
        let opts = LmOptions {
            nu0: 1e-14,
            max_iter: 1,
            ..LmOptions::default()
        };
        let r = minimize(&mut p, &[3.0, -4.0], &[-10.0, -10.0], &[10.0, 10.0], &opts).unwrap();
        assert_eq!(r.iterations, 1);
        assert!(
            (r.x[0] - xs[0]).abs() < 1e-10 && (r.x[1] - xs[1]).abs() < 1e-10,
            "{:?} vs {xs}",
            r.x
        );
    }

    /// A line through 12 points with two gross outliers, under every robust loss and with
    /// both solvers: the estimate is the M-estimator's, as iteratively reweighted least squares
    /// (weights ρ'(z), an independent computation) finds it, and far closer to the true line
    /// than least squares.
    #[test]
    fn robust_losses_give_the_m_estimate() {
        let t: Vec<f64> = (0..12).map(|i| i as f64 * 0.5).collect();
        let noise = [
            0.02, -0.01, 0.015, -0.02, 0.0, 0.01, -0.015, 0.02, -0.005, 0.01, 0.0, -0.01,
        ];
        let mut y: Vec<f64> = (t.iter().zip(noise))
            .map(|(t, e)| 1.0 + 0.5 * t + e)
            .collect();
        y[3] += 3.0;
        y[9] -= 2.0;
        let a = DMatrix::from_fn(12, 2, |i, c| if c == 0 { 1.0 } else { t[i] });
        let b = DVector::from_vec(y);
        struct Scaled(DMatrix<f64>, DVector<f64>, f64);
        impl Problem for Scaled {
            type Error = String;
            fn residuals(&mut self, x: &[f64]) -> Result<DVector<f64>, String> {
                Ok(&self.0 * DVector::from_column_slice(x) - &self.1)
            }
            fn jacobian(&mut self, x: &[f64]) -> Result<(DVector<f64>, DMatrix<f64>), String> {
                Ok((self.residuals(x)?, self.0.clone()))
            }
            fn loss_scales(&self) -> Option<DVector<f64>> {
                Some(DVector::from_element(self.1.len(), self.2))
            }
        }
        let c = 0.05;
        for loss in [Loss::Huber, Loss::SoftL1, Loss::Cauchy] {
            // IRLS: weighted least squares with w = ρ'((r/C)²) until the estimate settles.
            let mut x = DVector::from_vec(vec![0.9, 0.4]);
            for _ in 0..500 {
                let r = &a * &x - &b;
                let w = DVector::from_fn(12, |i, _| loss.rho((r[i] / c).powi(2))[1]);
                let aw = DMatrix::from_fn(12, 2, |i, k| w[i] * a[(i, k)]);
                x = (a.transpose() * &aw)
                    .lu()
                    .solve(&(aw.transpose() * &b))
                    .unwrap();
            }
            let opts = LmOptions {
                loss,
                tol: 1e-12,
                max_iter: 500,
                ..LmOptions::default()
            };
            for solver in [minimize::<Scaled>, super::minimize_scaled::<Scaled>] {
                let mut p = Scaled(a.clone(), b.clone(), c);
                let r = solver(&mut p, &[0.9, 0.4], &[-5.0, -5.0], &[5.0, 5.0], &opts).unwrap();
                assert!(
                    (r.x[0] - x[0]).abs() < 1e-6 && (r.x[1] - x[1]).abs() < 1e-6,
                    "{loss:?}: {:?} vs IRLS {x}",
                    r.x
                );
                assert!(
                    (r.x[0] - 1.0).abs() < 0.03 && (r.x[1] - 0.5).abs() < 0.01,
                    "{loss:?}"
                );
            }
        }
        let ls = (a.transpose() * &a)
            .lu()
            .solve(&(a.transpose() * &b))
            .unwrap();
        assert!((ls[0] - 1.0).abs() > 0.1, "least squares is pulled: {ls}");
    }

    #[test]
    fn rosenbrock_residuals_converge_to_one_one() {
        let mut p = Closure(
            |x: &[f64]| DVector::from_vec(vec![10.0 * (x[1] - x[0] * x[0]), 1.0 - x[0]]),
            |x: &[f64]| DMatrix::from_row_slice(2, 2, &[-20.0 * x[0], 10.0, -1.0, 0.0]),
        );
        let opts = LmOptions {
            tol: 1e-10,
            max_iter: 200,
            ..LmOptions::default()
        };
        let r = minimize(&mut p, &[-1.2, 1.0], &[-2.0, -2.0], &[2.0, 3.0], &opts).unwrap();
        assert!(r.status.converged(), "{:?}", r.status);
        assert!(
            (r.x[0] - 1.0).abs() < 1e-6 && (r.x[1] - 1.0).abs() < 1e-6,
            "{:?}",
            r.x
        );
        assert!(
            r.history.windows(2).all(|w| w[1].cost <= w[0].cost),
            "cost never increases"
        );
    }

    #[test]
    fn optimum_on_a_bound_and_start_outside_the_bounds() {
        let mut p = Closure(
            |x: &[f64]| DVector::from_vec(vec![x[0] - 3.0, x[1] - 0.5]),
            |_x: &[f64]| DMatrix::identity(2, 2),
        );
        // x0 lies outside the box for the second variable: projected in.
        let r = minimize(
            &mut p,
            &[1.0, 5.0],
            &[0.0, 0.0],
            &[2.0, 2.0],
            &LmOptions::default(),
        )
        .unwrap();
        assert!(r.status.converged(), "{:?}", r.status);
        assert!(
            (r.x[0] - 2.0).abs() < 1e-10,
            "on the upper bound: {:?}",
            r.x
        );
        assert!((r.x[1] - 0.5).abs() < 1e-4, "{:?}", r.x);
    }

    #[test]
    fn failed_trials_are_rejected_not_fatal() {
        // The model fails for x > 1.5: the solver must back off and still converge to 1.
        struct P;
        impl Problem for P {
            type Error = String;
            fn residuals(&mut self, x: &[f64]) -> Result<DVector<f64>, String> {
                if x[0] > 1.5 {
                    Err("domain".into())
                } else {
                    Ok(DVector::from_vec(vec![x[0] - 1.0]))
                }
            }
            fn jacobian(&mut self, x: &[f64]) -> Result<(DVector<f64>, DMatrix<f64>), String> {
                Ok((self.residuals(x)?, DMatrix::identity(1, 1)))
            }
        }
        let r = minimize(&mut P, &[0.0], &[0.0], &[10.0], &LmOptions::default()).unwrap();
        assert!(r.status.converged(), "{:?}", r.status);
        assert!((r.x[0] - 1.0).abs() < 1e-3, "{:?}", r.x);
    }

    #[test]
    fn bad_bounds_are_refused() {
        let mut p = Closure(
            |x: &[f64]| DVector::from_column_slice(x),
            |_x: &[f64]| DMatrix::identity(1, 1),
        );
        assert!(minimize(&mut p, &[1.0], &[2.0], &[1.0], &LmOptions::default()).is_err());
    }
}
