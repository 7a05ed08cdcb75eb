//! A bounded Levenberg–Marquardt beside the paper's, for valleys like γ–k: the same box scaling
//! z ∈ [0, 1], cost, Jacobian and stopping tests, but
//! - the damped normal equations (JᵀJ + λD) δ = −Jᵀr with Moré's scaling D = the running maximum of
//!   diag(JᵀJ), so a step is not shrunk in the directions the data barely see;
//! - Nielsen's update of λ from the gain ratio (λ·max(⅓, 1 − (2ρ − 1)³) on success, doubling
//!   factors on failure);
//! - variables on a bound with the gradient pushing outward held there for the step (a projected
//!   Newton-type active set), instead of the paper's ε-active scaled-gradient steps, which crawl
//!   along a bound;
//! - one restart when the descent ends with variables on bounds the start was not on: those
//!   variables back at their start values, the others where they ended. A restart that is not
//!   below the first end after two steps is dropped; otherwise it runs to convergence, and the
//!   lower of the two ends is kept. (A γ–k valley can end on one face of the box while a lower
//!   minimum lies on another.)
//!
//! ```
//! # use neolung::doc_models::Line;
//! use neolung::fit::lm::{LmOptions, minimize_scaled};
//! let r = minimize_scaled(&mut Line, &[0.5, 0.5], &[0.0, 0.0], &[5.0, 5.0], &LmOptions::default()).unwrap();
//! assert!(r.status.converged());
//! assert!((r.x[0] - 1.0).abs() < 1e-4 && (r.x[1] - 2.0).abs() < 1e-4);
//! ```

use super::{
    Jacobian, LmError, LmOptions, LmResult, Problem, Scaling, State, Status, damped_solve, project,
    record, start, state, stop_before_step,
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
    let (b, z0) = Scaling::new(problem, (x0, lower, upper), opts.loss)?;
    let (first, z_end) = descend(problem, &b, z0.clone(), opts, 0);
    let Some(z1) = restart_point(&first, &z_end, &z0) else {
        return Ok(first);
    };
    // A trial of a few steps: most restarts head back to the same face, and are dropped
    // unless they are already below the first end.
    let trial = LmOptions {
        max_iter: RESTART_TRIAL.min(opts.max_iter),
        ..opts.clone()
    };
    let (mut second, z2) = descend(problem, &b, z1, &trial, first.iterations);
    if second.status == Status::IterationLimit && second.cost < first.cost {
        let rest = LmOptions {
            max_iter: opts.max_iter - trial.max_iter,
            ..opts.clone()
        };
        let (third, _) = descend(problem, &b, z2, &rest, first.iterations + second.iterations);
        second = chain(second, third);
    }
    Ok(keep_better(first, second))
}

/// Where to start once more when the descent stopped with variables on bounds that the start
/// was not on: those variables back at their start values, the others where they ended. A
/// valley (γ–k) can end on one face while a lower minimum lies on another; from the far side of
/// the box the second descent can reach it, and the better end is kept (None: no restart).
fn restart_point(r: &LmResult, z: &DVector<f64>, z0: &DVector<f64>) -> Option<DVector<f64>> {
    if !r.status.converged() {
        return None;
    }
    let on_bound = |i: usize| (z[i] <= 0.0 || z[i] >= 1.0) && z0[i] > 0.0 && z0[i] < 1.0;
    let moved: Vec<usize> = (0..z.len()).filter(|&i| on_bound(i)).collect();
    if moved.is_empty() {
        return None;
    }
    let mut z1 = z.clone();
    for i in moved {
        z1[i] = z0[i];
    }
    Some(z1)
}

/// Steps a restart may take before it has to be below the first descent's end.
const RESTART_TRIAL: usize = 2;

/// A descent continued by another from where it stopped: the second's end, the work of both.
fn chain(a: LmResult, b: LmResult) -> LmResult {
    let mut history = a.history;
    history.extend(b.history.into_iter().skip(1));
    LmResult {
        iterations: a.iterations + b.iterations,
        residual_evals: a.residual_evals + b.residual_evals,
        jacobian_evals: a.jacobian_evals + b.jacobian_evals,
        history,
        ..b
    }
}

/// The lower-cost end of two descents (the first on ties or failures), with the work of both
/// counted and both histories kept, in order.
fn keep_better(first: LmResult, second: LmResult) -> LmResult {
    let better = second.status.converged() && second.cost < first.cost;
    let (residual_evals, jacobian_evals) = (
        first.residual_evals + second.residual_evals,
        first.jacobian_evals + second.jacobian_evals,
    );
    let iterations = first.iterations + second.iterations;
    let mut history = first.history.clone();
    history.extend(second.history.iter().cloned());
    let kept = if better { second } else { first };
    LmResult {
        iterations,
        history,
        residual_evals,
        jacobian_evals,
        ..kept
    }
}

/// One descent from `z0`, and where it ended in z; iterations are numbered from `it0`.
fn descend<P: Problem + ?Sized>(
    problem: &mut P,
    b: &Scaling,
    z0: DVector<f64>,
    opts: &LmOptions,
    it0: usize,
) -> (LmResult, DVector<f64>) {
    let (mut residual_evals, mut jacobian_evals) = (0, 1);
    let mut s = match start(problem, b, z0.clone()) {
        Ok(s) => s,
        Err(failed) => return (*failed, z0),
    };
    let mut scale = more_scale(&s, None);
    let (mut lambda, mut nu) = (1e-3, 2.0);
    let mut history = vec![record(it0, &s, lambda, 0)];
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
            let pred = -2.0 * s.g.dot(&st) - s.jz.mul(&st).norm_squared();
            residual_evals += 1;
            let ft = match problem.residuals(&b.to_x(&zt)) {
                Ok(rt) if rt.iter().all(|v| v.is_finite()) => b.robust.cost(&rt),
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
            match problem.structured_jacobian(&b.to_x(&zt)) {
                Ok((r, j)) => s = state(zt, r, j, b),
                Err(e) => break 'outer Status::ModelFailure(e.to_string()),
            }
            scale = more_scale(&s, Some(&scale));
            lambda *= (1.0 - (2.0 * rho - 1.0).powi(3)).max(1.0 / 3.0);
            nu = 2.0;
            it += 1;
            history.push(record(it0 + it, &s, lambda, rejected));
            small_in_a_row = if small { small_in_a_row + 1 } else { 0 };
            if small_in_a_row >= 2 {
                break 'outer Status::ConvergedStep;
            }
            break;
        }
    };
    let z = s.z.clone();
    let result = LmResult::at(s, b, status, history, (residual_evals, jacobian_evals));
    (result, z)
}

/// Moré's D: the running maximum of diag(JᵀJ), floored so that no direction goes undamped.
fn more_scale(s: &State, previous: Option<&DVector<f64>>) -> DVector<f64> {
    let diag = match (&s.jz, &s.gram) {
        (Jacobian::Dense(jz), _) => {
            DVector::from_iterator(jz.ncols(), jz.column_iter().map(|c| c.norm_squared()))
        }
        (Jacobian::Blocks(_), Some(g)) => g.diagonal(),
        (Jacobian::Blocks(b), None) => b.gram().diagonal(),
    };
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
    if let (Some(g), Some(order)) = (&s.gram, &s.order) {
        // A Jacobian in blocks: the free part's sparse factor.
        if let Some(df) = damped_solve(g, order, &free, |i| lambda * scale[i], &s.g) {
            for (k, &i) in free.iter().enumerate() {
                d[i] = df[k];
            }
        }
        return d;
    }
    // A long recording's J_zᵀJ_z is formed once per point and its free part taken here.
    let mut a = match (&s.gram, &s.jz) {
        (Some(g), _) => DMatrix::from_fn(free.len(), free.len(), |k, l| g[(free[k], free[l])]),
        (None, Jacobian::Dense(jz)) => {
            let jf = DMatrix::from_fn(jz.nrows(), free.len(), |i, k| jz[(i, free[k])]);
            jf.transpose() * &jf
        }
        // Blocks always come with their Gram matrix (and were solved above).
        (None, Jacobian::Blocks(b)) => {
            let g = b.gram();
            DMatrix::from_fn(free.len(), free.len(), |k, l| g[(free[k], free[l])])
        }
    };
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

#[cfg(test)]
mod tests {
    use super::*;

    /// r = (10 (x − 3), 1 + u − 3u²) with u = y − 0.1 (3 − x), on [0, 4] × [0, 1]. At x = 3 the
    /// face y = 0 is a local minimum (cost 1) and y = (1 + √13)/6 a global one (cost 0). From
    /// (0, 0.4) the first step lands on the face; from (3, 0.4) the descent reaches the interior.
    struct TwoFaces;

    impl TwoFaces {
        fn u(x: &[f64]) -> f64 {
            x[1] - 0.1 * (3.0 - x[0])
        }
    }

    impl Problem for TwoFaces {
        type Error = String;
        fn residuals(&mut self, x: &[f64]) -> Result<DVector<f64>, String> {
            let u = Self::u(x);
            Ok(DVector::from_vec(vec![
                10.0 * (x[0] - 3.0),
                1.0 + u - 3.0 * u * u,
            ]))
        }
        fn jacobian(&mut self, x: &[f64]) -> Result<(DVector<f64>, DMatrix<f64>), String> {
            let du = 1.0 - 6.0 * Self::u(x);
            let j = DMatrix::from_row_slice(2, 2, &[10.0, 0.0, 0.1 * du, du]);
            Ok((self.residuals(x)?, j))
        }
    }

    #[test]
    fn a_descent_ending_on_a_face_is_restarted_and_the_lower_end_kept() {
        let (lo, hi, x0) = ([0.0, 0.0], [4.0, 1.0], [0.0, 0.4]);
        let opts = LmOptions::default();
        let (b, z0) =
            Scaling::new(&TwoFaces, (&x0, &lo, &hi), crate::fit::lm::Loss::Linear).unwrap();
        let (first, z_end) = descend(&mut TwoFaces, &b, z0.clone(), &opts, 0);
        assert!(first.status.converged(), "{:?}", first.status);
        assert_eq!(z_end[1], 0.0, "the first descent ends on the face y = 0");
        assert!((first.cost - 1.0).abs() < 1e-3, "{}", first.cost);
        assert!(restart_point(&first, &z_end, &z0).is_some());

        let r = minimize_scaled(&mut TwoFaces, &x0, &lo, &hi, &opts).unwrap();
        assert!(r.status.converged(), "{:?}", r.status);
        let y_star = (1.0 + 13f64.sqrt()) / 6.0;
        assert!(
            (r.x[0] - 3.0).abs() < 1e-4 && (r.x[1] - y_star).abs() < 1e-4,
            "{:?}",
            r.x
        );
        assert!(r.cost < 1e-8, "{}", r.cost);
        assert_eq!(
            r.iterations,
            first.iterations + r.history.len() - first.history.len() - 1
        );
        assert!(r.jacobian_evals > first.jacobian_evals);
    }

    #[test]
    fn no_restart_for_an_interior_end_or_a_bound_the_start_was_on() {
        let z0 = DVector::from_vec(vec![0.5, 0.0]);
        let mut r = LmResult::failure(vec![], String::new(), vec![], 0, 0);
        r.status = Status::ConvergedGradient;
        assert!(restart_point(&r, &DVector::from_vec(vec![0.3, 0.7]), &z0).is_none());
        assert!(restart_point(&r, &DVector::from_vec(vec![0.3, 0.0]), &z0).is_none());
        let z1 = restart_point(&r, &DVector::from_vec(vec![1.0, 0.0]), &z0).unwrap();
        assert_eq!(z1.as_slice(), &[0.5, 0.0]);
    }
}
