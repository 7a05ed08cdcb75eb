//! What the models' unit tests share: exact sensitivities held against central differences of
//! the model's own real solves.

use crate::model::{ParametricModel, solve};
use crate::ode::Options;
use crate::sens::Sensitivities;

/// One column of Ŝ against its central difference.
pub(crate) struct ColumnError {
    /// The parameter's position in `wrt`.
    pub param: usize,
    /// The observable.
    pub output: usize,
    /// The relative step.
    pub h: f64,
    /// The largest |exact − central difference| over the times.
    pub err: f64,
    /// The largest |central difference| (at least 1e-12).
    pub scale: f64,
}

/// Every column of `s` (∂y/∂ln μ of the parameters `wrt`, on `times`) against central
/// differences of `model`'s real solves at `opts`, one per relative step of `steps`.
pub(crate) fn against_central_differences<M: ParametricModel<N>, const N: usize>(
    model: &M,
    s: &Sensitivities,
    wrt: &[usize],
    times: &[f64],
    steps: &[f64],
    opts: &Options,
) -> Vec<ColumnError> {
    let p0 = model.parameter_values();
    let mut out = Vec::new();
    for (j, &i) in wrt.iter().enumerate() {
        for &h in steps {
            let step = h * p0[i].abs();
            let at = |d: f64| {
                let mut p = p0.clone();
                p[i] += d;
                solve(model, &p, times, opts).unwrap().observables
            };
            let (up, down) = (at(step), at(-step));
            for k in 0..s.d.len() {
                let fd: Vec<f64> = (0..times.len())
                    .map(|t| p0[i] * (up[k][t] - down[k][t]) / (2.0 * step))
                    .collect();
                let scale = fd.iter().fold(0.0f64, |a, x| a.max(x.abs())).max(1e-12);
                let err = (0..times.len())
                    .map(|t| (s.d[k][t][j] - fd[t]).abs())
                    .fold(0.0, f64::max);
                out.push(ColumnError {
                    param: j,
                    output: k,
                    h,
                    err,
                    scale,
                });
            }
        }
    }
    out
}
