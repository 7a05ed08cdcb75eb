//! Exact forward sensitivities: each parameter carries one dual direction seeded with its own
//! value, so the derivative parts are `μ_j ∂y/∂μ_j` directly and well scaled for the
//! integrator's error control. The integrator solves them exactly (staggered direct); no finite
//! differencing anywhere in this path.
//!
//! Derivative sizes are compile-time ([`DenseDual<M>`](crate::scalar::DenseDual), stack, `Copy`), chosen by
//! [`Dispatch`]: any number of directions is padded with zero directions to the next compiled
//! size, which costs far less than a heap-allocated `DualDVec64` would.
// Indices run over the directions of the solve (j < n ≤ M).
#![allow(clippy::indexing_slicing)]

use super::{SensError, Sensitivities, StateSensitivities, wrt_names};
use crate::model::{
    DirectionVisitor, Dispatch, MAX_DIRECTIONS, ParametricModel, SolveError, System, Widths,
    model_stops, observe, seeded,
};
use crate::ode::{self, Options, Trajectory};
use crate::scalar::{DenseDual, DualStruct, Scalar};
use std::time::Instant;

/// Exact relative sensitivities with respect to the parameters at positions `wrt`, at the
/// model's own parameter values, at the output times (non-decreasing, from t = 0), with the
/// integrator's sensitivity error control as set in `opts`.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::ode::Options;
/// use neolung::sens::ad;
/// // y = y0 e^{−k t}: y0 ∂y/∂y0 = y.
/// let s = ad::sensitivities(&Decay, &[1], &[0.5], &Options::default()).unwrap();
/// assert!((s.d[0][0][0] - s.y[0][0]).abs() < 1e-9);
/// ```
pub fn sensitivities<Mo: ParametricModel<N>, const N: usize>(
    model: &Mo,
    wrt: &[usize],
    times: &[f64],
    opts: &Options,
) -> Result<Sensitivities, SensError> {
    sensitivities_at(model, &model.parameter_values(), wrt, times, opts)
}

/// [`sensitivities`] at another parameter vector `p`.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::ode::Options;
/// use neolung::sens::ad;
/// let s = ad::sensitivities_at(&Decay, &[1.0, 1.0], &[0], &[1.0], &Options::default()).unwrap();
/// assert!((s.d[0][0][0] + (-1.0f64).exp()).abs() < 1e-8); // −k t e^{−k t} at k = t = 1
/// ```
pub fn sensitivities_at<Mo: ParametricModel<N>, const N: usize>(
    model: &Mo,
    p: &[f64],
    wrt: &[usize],
    times: &[f64],
    opts: &Options,
) -> Result<Sensitivities, SensError> {
    dispatch(model, p, wrt, Path::Direct(times), opts)
}

/// Exact sensitivities of a recorded real solve ([`model::solve_recorded`]), along its own
/// steps: the same numbers as [`sensitivities_at`] with `opts.sens_error_control` off (bit for
/// bit), without repeating the Newton iterations. This is how a fit gets the Jacobian of a
/// trial it has already solved.
///
/// [`model::solve_recorded`]: crate::model::solve_recorded
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::model::solve_recorded;
/// use neolung::ode::Options;
/// use neolung::sens::ad;
/// let mut opts = Options::default();
/// opts.sens_error_control = false;
/// let p = [2.0, 1.0];
/// let (_, traj) = solve_recorded(&Decay, &p, &[0.5, 1.0], &opts).unwrap();
/// let along = ad::sensitivities_along(&Decay, &p, &traj, &[0, 1], &opts).unwrap();
/// let direct = ad::sensitivities_at(&Decay, &p, &[0, 1], &[0.5, 1.0], &opts).unwrap();
/// assert_eq!(along.d, direct.d);
/// ```
pub fn sensitivities_along<Mo: ParametricModel<N>, const N: usize>(
    model: &Mo,
    p: &[f64],
    trajectory: &Trajectory<N>,
    wrt: &[usize],
    opts: &Options,
) -> Result<Sensitivities, SensError> {
    dispatch(model, p, wrt, Path::Replay(trajectory), opts)
}

/// How the dual solve runs: stepping on its own to output times, or along recorded steps.
#[derive(Clone, Copy)]
enum Path<'a, const N: usize> {
    Direct(&'a [f64]),
    Replay(&'a Trajectory<N>),
}

/// One dual solve, run at the compiled size [`Dispatch`] picks.
struct Run<'a, Mo, const N: usize> {
    model: &'a Mo,
    p: &'a [f64],
    wrt: &'a [usize],
    /// The names of `wrt`.
    names: Vec<String>,
    path: Path<'a, N>,
    opts: &'a Options,
}

fn dispatch<Mo: ParametricModel<N>, const N: usize>(
    model: &Mo,
    p: &[f64],
    wrt: &[usize],
    path: Path<'_, N>,
    opts: &Options,
) -> Result<Sensitivities, SensError> {
    let names = wrt_names(wrt, &model.parameter_names())?;
    let run = Run {
        model,
        p,
        wrt,
        names,
        path,
        opts,
    };
    <<Mo as Widths<N>>::Count as Dispatch>::dispatch(wrt.len(), run)
        .unwrap_or(Err(SensError::TooManyParameters(wrt.len(), MAX_DIRECTIONS)))
}

impl<Mo: ParametricModel<N>, const N: usize> DirectionVisitor for Run<'_, Mo, N> {
    type Output = Result<Sensitivities, SensError>;

    /// A solve in `DenseDual<M>`, its stage derivatives in one `DenseDual<K>` evaluation.
    fn visit<const M: usize, const K: usize>(self) -> Self::Output {
        let Run {
            model,
            p,
            wrt,
            names,
            path,
            opts,
        } = self;
        let start = Instant::now();
        let sys = dual_system::<Mo, N, M, K>(model, p, wrt)?;
        let y0 = model.initial_state(sys.constants());
        let sol = match path {
            Path::Direct(grid) => {
                let stops = model_stops(model, sys.real_constants(), grid);
                ode::solve_stopping(&sys, model.start_time(), y0, grid, &stops, opts)
            }
            Path::Replay(trajectory) => ode::replay(&sys, y0, trajectory, opts),
        }
        .map_err(SolveError::from)?;
        let rows = observe(model, sys.constants(), &sol.t, &sol.y).map_err(SolveError::from)?;
        let outputs = model.observable_names();
        let n = wrt.len();
        let mut y = vec![Vec::with_capacity(sol.t.len()); outputs.len()];
        let mut d = vec![Vec::with_capacity(sol.t.len()); outputs.len()];
        for row in &rows {
            for ((yk, dk), v) in y.iter_mut().zip(d.iter_mut()).zip(row) {
                yk.push(v.re());
                dk.push((0..n).map(|j| v.deriv(j)).collect());
            }
        }
        let states = StateSensitivities {
            n: N,
            params: n,
            x: sol
                .y
                .iter()
                .flat_map(|yi| yi.iter().map(|v| v.re()))
                .collect(),
            d: (sol.y.iter())
                .flat_map(|yi| (0..n).flat_map(move |j| yi.iter().map(move |v| v.deriv(j))))
                .collect(),
        };
        let solved = Solved {
            names,
            outputs,
            t: sol.t,
            y,
            d,
            states: Some(states),
            stats: sol.stats,
        };
        solved.checked(p, wrt, start)
    }
}

/// The system of `model` at `p` in `DenseDual<M>`, parameter `wrt[j]` carrying direction `j`,
/// its stage derivatives from one `DenseDual<K>` evaluation.
pub(super) fn dual_system<
    'm,
    Mo: ParametricModel<N>,
    const N: usize,
    const M: usize,
    const K: usize,
>(
    model: &'m Mo,
    p: &[f64],
    wrt: &[usize],
) -> Result<System<'m, Mo, DenseDual<M>, N>, SensError> {
    let c = model.constants(&seeded::<DenseDual<M>>(p, wrt, 0))?;
    let wide = model.constants(&seeded::<DenseDual<K>>(p, wrt, N))?;
    Ok(System::new(model, c).with_wide_constants::<K>(wide))
}

/// The parts of a dual solve's sensitivities, before the finiteness check.
pub(super) struct Solved {
    /// The parameter names, one column each.
    pub names: Vec<String>,
    /// The observable names.
    pub outputs: Vec<String>,
    /// Output times.
    pub t: Vec<f64>,
    /// `y[k][i]`.
    pub y: Vec<Vec<f64>>,
    /// `d[k][i][j]`.
    pub d: Vec<Vec<Vec<f64>>>,
    /// The states and their sensitivities, where the solve has them.
    pub states: Option<StateSensitivities>,
    /// Integrator work.
    pub stats: crate::ode::Stats,
}

impl Solved {
    /// The sensitivities of the parameters at positions `wrt` of `p`; a NaN or infinite one is
    /// [`SensError::NotFinite`], naming its observable, parameter and time.
    pub(super) fn checked(
        self,
        p: &[f64],
        wrt: &[usize],
        start: Instant,
    ) -> Result<Sensitivities, SensError> {
        if let Some((k, i, j)) = first_non_finite(&self.d) {
            return Err(SensError::NotFinite {
                output: self.outputs.get(k).cloned().unwrap_or_default(),
                param: self.names.get(j).cloned().unwrap_or_default(),
                t: self.t.get(i).copied().unwrap_or(f64::NAN),
            });
        }
        Ok(Sensitivities {
            params: self.names,
            param_values: wrt
                .iter()
                .map(|&i| p.get(i).copied().unwrap_or(0.0))
                .collect(),
            outputs: self.outputs,
            t: self.t,
            y: self.y,
            d: self.d,
            states: self.states,
            stats: self.stats,
            wall_seconds: start.elapsed().as_secs_f64(),
        })
    }
}

/// The (observable, time, parameter) of the first sensitivity in `d[k][i][j]` that is NaN or
/// infinite.
fn first_non_finite(d: &[Vec<Vec<f64>>]) -> Option<(usize, usize, usize)> {
    d.iter().enumerate().find_map(|(k, dk)| {
        dk.iter()
            .enumerate()
            .find_map(|(i, row)| row.iter().position(|v| !v.is_finite()).map(|j| (k, i, j)))
    })
}
