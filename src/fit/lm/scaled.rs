//! A bounded Levenberg–Marquardt beside the paper's, for valleys like γ–k: the same box scaling
//! z ∈ [0, 1], cost, Jacobian and stopping tests, but
//! - the damped normal equations (JᵀJ + λD) δ = −Jᵀr with Moré's scaling D = the running maximum of
//!   diag(JᵀJ), so a step is not shrunk in the directions the data barely see;
//! - Nielsen's update of λ from the gain ratio (λ·max(⅓, 1 − (2ρ − 1)³) on success, doubling
//!   factors on failure);
//! - variables on a bound with the gradient pushing outward held there for the step (a projected
//!   Newton-type active set), instead of the paper's ε-active scaled-gradient steps, which crawl
//!   along a bound.
//!
//! ```
//! # use neolung::doc_models::Line;
//! use neolung::fit::lm::{LmOptions, minimize_scaled};
//! let r = minimize_scaled(&mut Line, &[0.5, 0.5], &[0.0, 0.0], &[5.0, 5.0], &LmOptions::default()).unwrap();
//! assert!(r.status.converged());
//! assert!((r.x[0] - 1.0).abs() < 1e-4 && (r.x[1] - 2.0).abs() < 1e-4);
//! ```

use super::{
    LmError, LmOptions, LmResult, Problem, Scaling, State, Status, project, record, state,
    stop_before_step,
};
use nalgebra::{DMatrix, DVector};

/// Minimises `rᵀr` over `lower ≤ x ≤ upper` from `x0`, as [`super::minimize`] does, with the
/// scaled damping and active set above. `opts.nu0` is not used (λ starts at 1e-3).
///
/// ```
/// # use neolung::doc_models::Line;
/// use neolung::fit::lm::{LmOptions, minimize_scaled};
/// // The optimum of the line fit lies outside [0, 0.5] for the slope: it stops on the bound.
/// let r = minimize_scaled(&mut Line, &[0.5, 0.1], &[0.0, 0.0], &[5.0, 0.5], &LmOptions::default()).unwrap();
/// assert!(r.status.converged() && r.x[1] == 0.5);
/// ```
pub fn minimize_scaled<P: Problem + ?Sized>(
    problem: &mut P,
    x0: &[f64],
    lower: &[f64],
    upper: &[f64],
    opts: &LmOptions,
) -> Result<LmResult, LmError> {
    let (b, z0) = Scaling::new(x0, lower, upper)?;
    let (mut residual_evals, mut jacobian_evals) = (0, 1);
    let (r0, j0) = match problem.jacobian(&b.to_x(&z0)) {
        Ok(v) => v,
        Err(e) => {
            return Ok(LmResult::failure(
                b.to_x(&z0),
                e.to_string(),
                Vec::new(),
                0,
                1,
            ));
        }
    };
    let mut s = state(z0, r0, j0, &b.d);
    let mut scale = more_scale(&s, None);
    let (mut lambda, mut nu) = (1e-3, 2.0);
    let mut history = vec![record(0, &s, lambda, 0)];
    let tol2 = opts.tol * opts.tol;
    let mut it = 0;
    // Accepted steps in a row whose decrease was below tol²: two end the iteration (one may
    // only be a strongly damped step in a flat valley).
    let mut small_in_a_row = 0;
    let status = 'outer: loop {
        if let Some(status) = stop_before_step(&s, it, opts) {
            break status;
        }
        let mut rejected = 0;
        loop {
            if rejected >= opts.max_rejections {
                break 'outer Status::Stalled;
            }
            let zt = project(&(&s.z + step(&s, &scale, lambda)));
            let st = &zt - &s.z;
            let pred = -2.0 * s.g.dot(&st) - (&s.jz * &st).norm_squared();
            residual_evals += 1;
            let ft = match problem.residuals(&b.to_x(&zt)) {
                Ok(rt) if rt.iter().all(|v| v.is_finite()) => rt.norm_squared(),
                _ => f64::INFINITY, // a model failure at the trial: rejected
            };
            let ared = s.f - ft;
            let rho = if pred > 0.0 { ared / pred } else { -1.0 };
            let small = ared.abs() <= tol2;
            if !(ared > 0.0 && (rho > 1e-4 || small)) {
                if small {
                    break 'outer Status::ConvergedStep;
                }
                rejected += 1;
                lambda *= nu;
                nu *= 2.0;
                continue;
            }
            jacobian_evals += 1;
            match problem.jacobian(&b.to_x(&zt)) {
                Ok((r, j)) => s = state(zt, r, j, &b.d),
                Err(e) => break 'outer Status::ModelFailure(e.to_string()),
            }
            scale = more_scale(&s, Some(&scale));
            lambda *= (1.0 - (2.0 * rho - 1.0).powi(3)).max(1.0 / 3.0);
            nu = 2.0;
            it += 1;
            history.push(record(it, &s, lambda, rejected));
            small_in_a_row = if small { small_in_a_row + 1 } else { 0 };
            if small_in_a_row >= 2 {
                break 'outer Status::ConvergedStep;
            }
            break;
        }
    };
    Ok(LmResult {
        x: b.to_x(&s.z),
        cost: s.f,
        gradient_norm: s.pg_norm,
        status,
        iterations: it,
        history,
        residual_evals,
        jacobian_evals,
        residuals: s.r,
        jacobian: s.j,
    })
}

/// Moré's D: the running maximum of diag(JᵀJ), floored so that no direction goes undamped.
fn more_scale(s: &State, previous: Option<&DVector<f64>>) -> DVector<f64> {
    let diag = DVector::from_iterator(s.jz.ncols(), s.jz.column_iter().map(|c| c.norm_squared()));
    let floor = 1e-12 * diag.max().max(f64::MIN_POSITIVE);
    DVector::from_fn(diag.len(), |i, _| {
        let prev = previous.map_or(0.0, |p| p[i]);
        diag[i].max(prev).max(floor)
    })
}

/// The damped Gauss–Newton step on the free variables: those not on a bound with the gradient
/// pushing outward (z_i = 0 with g_i > 0, z_i = 1 with g_i < 0), which stay put.
fn step(s: &State, scale: &DVector<f64>, lambda: f64) -> DVector<f64> {
    let n = s.z.len();
    let held = |i: usize| (s.z[i] <= 0.0 && s.g[i] > 0.0) || (s.z[i] >= 1.0 && s.g[i] < 0.0);
    let free: Vec<usize> = (0..n).filter(|&i| !held(i)).collect();
    let mut d = DVector::zeros(n);
    if free.is_empty() {
        return d;
    }
    let jf = DMatrix::from_fn(s.jz.nrows(), free.len(), |i, k| s.jz[(i, free[k])]);
    let mut a = jf.transpose() * &jf;
    for (k, &i) in free.iter().enumerate() {
        a[(k, k)] += lambda * scale[i];
    }
    let rhs = DVector::from_fn(free.len(), |k, _| -s.g[free[k]]);
    if let Some(chol) = a.cholesky() {
        let df = chol.solve(&rhs);
        for (k, &i) in free.iter().enumerate() {
            d[i] = df[k];
        }
    }
    d
}
