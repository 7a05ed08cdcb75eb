//! Exact sensitivities of many parameters along a recorded real solve, each propagated only
//! while it matters: the cost grows with the recording's length, not with its square.
//!
//! A parameter whose [`support`](crate::model::ParametricModel::support) is `[a, b)` (a
//! breath's amplitude, its onset) does not enter the right-hand side before `a`, so its
//! sensitivities are exactly zero there; after `b` they obey the homogeneous sensitivity
//! equation and decay with the system's own modes. Such parameters are grouped (by `a`, up to
//! [`GROUP`] per dual solve) and each group is replayed ([`ode::replay_segment_to_end`]) from the
//! recorded step holding `a`, then on, stretch by stretch, until every state's sensitivity to
//! each of its parameters has fallen below [`DECAY`] of its largest value so far; later
//! outputs get zero. Parameters acting throughout are replayed over the whole solve, [`GROUP`]
//! at a time. The groups run in parallel.
//!
//! The numbers are those of [`ad::sensitivities_along`](super::ad::sensitivities_along) (one
//! replay of all directions) to within [`DECAY`] of each sensitivity's peak.
//!
//! ```
//! # use neolung::doc_models::Decay;
//! use neolung::model::solve_recorded;
//! use neolung::ode::Options;
//! use neolung::sens::{ad, banded};
//! let mut opts = Options::default();
//! opts.sens_error_control = false;
//! let p = [2.0, 1.0];
//! let (_, traj) = solve_recorded(&Decay, &p, &[0.5, 1.0], &opts).unwrap();
//! let b = banded::sensitivities_along(&Decay, &p, &traj, &[0, 1], &opts).unwrap();
//! let a = ad::sensitivities_along(&Decay, &p, &traj, &[0, 1], &opts).unwrap();
//! assert_eq!(a.d, b.d); // no local parameters: the same single replay
//! ```
// Indices run over the directions of one dual solve (j < n ≤ M) and the states (k < N).
#![allow(clippy::indexing_slicing)]

use super::{SensError, Sensitivities, wrt_names};
use crate::model::{
    DirectionVisitor, Dispatch, MAX_DIRECTIONS, ParametricModel, SolveError, System, Widths,
    observe,
};
use crate::ode::{self, Options, Stats, Trajectory};
use crate::scalar::{DenseDual, Scalar};
use nalgebra::DMatrix;
use rayon::prelude::*;
use std::time::Instant;

/// The most directions of one group's dual solve.
pub const GROUP: usize = 20;

/// The fraction of its largest value below which a state's sensitivity to a local parameter
/// is dropped.
pub const DECAY: f64 = 1e-10;

/// [`ad::sensitivities_along`](super::ad::sensitivities_along) for any number of parameters:
/// groups of at most [`GROUP`], local ones replayed only while they matter (see the module).
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::model::solve_recorded;
/// use neolung::ode::Options;
/// use neolung::sens::banded;
/// let mut opts = Options::default();
/// opts.sens_error_control = false;
/// let (_, traj) = solve_recorded(&Decay, &[2.0, 1.0], &[1.0], &opts).unwrap();
/// let s = banded::sensitivities_along(&Decay, &[2.0, 1.0], &traj, &[1], &opts).unwrap();
/// assert!((s.d[0][0][0] - s.y[0][0]).abs() < 1e-9); // y0 ∂y/∂y0 = y
/// ```
pub fn sensitivities_along<Mo: ParametricModel<N>, const N: usize>(
    model: &Mo,
    p: &[f64],
    trajectory: &Trajectory<N>,
    wrt: &[usize],
    opts: &Options,
) -> Result<Sensitivities, SensError> {
    let start = Instant::now();
    let c = model.constants(p)?;
    let local = wrt.iter().any(|&i| model.support(&c, i).is_some());
    if wrt.len() <= MAX_DIRECTIONS && !local {
        return super::ad::sensitivities_along(model, p, trajectory, wrt, opts);
    }
    let bands = bands_along(model, p, trajectory, wrt, opts)?;
    Ok(bands.into_sensitivities(start))
}

/// The sensitivities of [`sensitivities_along`] as their bands, without the zeros outside
/// them: what a long recording's Jacobian is stored as, so that its memory grows with the
/// recording's length, not with length × parameters.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::model::solve_recorded;
/// use neolung::ode::Options;
/// use neolung::sens::banded;
/// let mut opts = Options::default();
/// opts.sens_error_control = false;
/// let p = [2.0, 1.0];
/// let (_, traj) = solve_recorded(&Decay, &p, &[0.5, 1.0], &opts).unwrap();
/// let b = banded::bands_along(&Decay, &p, &traj, &[0, 1], &opts).unwrap();
/// assert!(b.is_whole()); // no local parameters: one band over everything
/// assert_eq!((b.bands[0].values[0].nrows(), b.bands[0].columns.clone()), (2, vec![0, 1]));
/// ```
pub fn bands_along<Mo: ParametricModel<N>, const N: usize>(
    model: &Mo,
    p: &[f64],
    trajectory: &Trajectory<N>,
    wrt: &[usize],
    opts: &Options,
) -> Result<Bands, SensError> {
    let names = wrt_names(wrt, &model.parameter_names())?;
    let c = model.constants(p)?;
    let supports: Vec<Option<(f64, f64)>> = wrt.iter().map(|&i| model.support(&c, i)).collect();
    if wrt.len() <= MAX_DIRECTIONS && supports.iter().all(Option::is_none) {
        let s = super::ad::sensitivities_along(model, p, trajectory, wrt, opts)?;
        return Ok(Bands::whole(s));
    }
    let sys = System::new(model, c);
    let y0 = model.initial_state(sys.constants());
    let real = ode::replay(&sys, y0, trajectory, opts).map_err(SolveError::from)?;
    let rows = observe(model, sys.constants(), &real.t, &real.y).map_err(SolveError::from)?;
    let outputs = model.observable_names();
    let mut y = vec![Vec::with_capacity(real.t.len()); outputs.len()];
    for row in &rows {
        for (yk, v) in y.iter_mut().zip(row) {
            yk.push(*v);
        }
    }
    let groups = plan(&supports);
    let shape = (real.t.len(), outputs.len());
    let results: Vec<Result<(Band, Stats), SensError>> = groups
        .into_par_iter()
        .map(|g| {
            let positions: Vec<usize> = g.columns.iter().map(|&c| wrt[c]).collect();
            let run = GroupRun {
                model,
                p,
                wrt: &positions,
                window: g.window,
                trajectory,
                opts,
            };
            let out = <<Mo as Widths<N>>::Count as Dispatch>::dispatch(positions.len(), run)
                .unwrap_or(Err(SensError::TooManyParameters(
                    positions.len(),
                    MAX_DIRECTIONS,
                )))?;
            let stats = out.stats;
            Ok((out.band(g.columns, shape), stats))
        })
        .collect();
    let mut stats = real.stats;
    let mut bands = Vec::with_capacity(results.len());
    for result in results {
        let (band, group_stats) = result?;
        stats += group_stats;
        bands.push(band);
    }
    let bands = Bands {
        param_values: wrt
            .iter()
            .map(|&i| p.get(i).copied().unwrap_or(0.0))
            .collect(),
        params: names,
        outputs,
        t: real.t,
        y,
        bands,
        stats,
    };
    bands.checked()
}

/// One group's relative sensitivities: every observable from output `first_output` on, to the
/// group's parameters; zero outside it.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::sens::banded::Band;
/// use nalgebra::DMatrix;
/// let b = Band { columns: vec![1], first_output: 3, values: vec![DMatrix::from_element(2, 1, 0.5)] };
/// assert_eq!(b.outputs(), 3..5);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Band {
    /// Its parameters, as positions in `wrt`.
    pub columns: Vec<usize>,
    /// The first output time it covers.
    pub first_output: usize,
    /// `values[k][(i, c)]`: observable `k` at output `first_output + i`, to `columns[c]`.
    pub values: Vec<DMatrix<f64>>,
}

impl Band {
    /// The output times it covers.
    ///
    /// ```
    /// use neolung::sens::banded::Band;
    /// let b = Band { columns: vec![0], first_output: 0, values: vec![] };
    /// assert!(b.outputs().is_empty()); // no observables: nothing covered
    /// ```
    pub fn outputs(&self) -> std::ops::Range<usize> {
        let rows = self.values.first().map_or(0, |v| v.nrows());
        self.first_output..self.first_output + rows
    }
}

/// The sensitivities of many parameters as bands ([`bands_along`]): [`Sensitivities`] without
/// the exact zeros before a parameter acts and after its effect has decayed.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::ode::Options;
/// use neolung::sens::{ad, banded::Bands};
/// let s = ad::sensitivities(&Decay, &[0], &[0.0, 1.0], &Options::default()).unwrap();
/// let b = Bands::whole(s.clone());
/// assert_eq!(b.into_sensitivities(std::time::Instant::now()).d, s.d);
/// ```
#[derive(Clone, Debug)]
pub struct Bands {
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
    /// The bands; each parameter is in exactly one.
    pub bands: Vec<Band>,
    /// Integrator work.
    pub stats: Stats,
}

impl Bands {
    /// Dense sensitivities as one band over every output and parameter.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::ode::Options;
    /// use neolung::sens::{ad, banded::Bands};
    /// let s = ad::sensitivities(&Decay, &[0, 1], &[0.0, 1.0], &Options::default()).unwrap();
    /// let b = Bands::whole(s.clone());
    /// assert_eq!(b.bands[0].values[0][(1, 0)], s.d[0][1][0]);
    /// ```
    pub fn whole(s: Sensitivities) -> Bands {
        let n = s.params.len();
        let values = (s.d.iter())
            .map(|dk| DMatrix::from_fn(dk.len(), n, |i, j| dk[i][j]))
            .collect();
        Bands {
            bands: vec![Band {
                columns: (0..n).collect(),
                first_output: 0,
                values,
            }],
            params: s.params,
            param_values: s.param_values,
            outputs: s.outputs,
            t: s.t,
            y: s.y,
            stats: s.stats,
        }
    }

    /// Whether one band covers every output and parameter (the sensitivities are dense).
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::ode::Options;
    /// use neolung::sens::{ad, banded::Bands};
    /// let s = ad::sensitivities(&Decay, &[0], &[0.0, 1.0], &Options::default()).unwrap();
    /// assert!(Bands::whole(s).is_whole());
    /// ```
    pub fn is_whole(&self) -> bool {
        match self.bands.as_slice() {
            [b] => b.first_output == 0 && b.columns.len() == self.params.len(),
            _ => false,
        }
    }

    /// The dense [`Sensitivities`] (zeros outside the bands); `start` is when the computation
    /// began, for its wall time.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::ode::Options;
    /// use neolung::sens::{ad, banded::Bands};
    /// let s = ad::sensitivities(&Decay, &[1], &[0.0, 1.0], &Options::default()).unwrap();
    /// let d = Bands::whole(s.clone()).into_sensitivities(std::time::Instant::now());
    /// assert_eq!((d.y, d.d), (s.y, s.d));
    /// ```
    pub fn into_sensitivities(self, start: Instant) -> Sensitivities {
        let n = self.params.len();
        let mut d = vec![vec![vec![0.0; n]; self.t.len()]; self.outputs.len()];
        for band in &self.bands {
            for (dk, values) in d.iter_mut().zip(&band.values) {
                for (i, row) in values.row_iter().enumerate() {
                    let Some(slot) = dk.get_mut(band.first_output + i) else {
                        continue;
                    };
                    for (&c, &v) in band.columns.iter().zip(row.iter()) {
                        slot[c] = v;
                    }
                }
            }
        }
        Sensitivities {
            params: self.params,
            param_values: self.param_values,
            outputs: self.outputs,
            t: self.t,
            y: self.y,
            d,
            states: None,
            stats: self.stats,
            wall_seconds: start.elapsed().as_secs_f64(),
        }
    }

    /// The bands, or the first sensitivity that is not finite.
    fn checked(self) -> Result<Bands, SensError> {
        for band in &self.bands {
            for (k, values) in band.values.iter().enumerate() {
                let bad = (0..values.nrows()).find_map(|i| {
                    (0..values.ncols())
                        .find_map(|c| (!values[(i, c)].is_finite()).then_some((i, c)))
                });
                if let Some((i, c)) = bad {
                    let param = band.columns.get(c).and_then(|&j| self.params.get(j));
                    return Err(SensError::NotFinite {
                        output: self.outputs.get(k).cloned().unwrap_or_default(),
                        param: param.cloned().unwrap_or_default(),
                        t: self
                            .t
                            .get(band.first_output + i)
                            .copied()
                            .unwrap_or(f64::NAN),
                    });
                }
            }
        }
        Ok(self)
    }
}

/// Exact sensitivities at the output times for any number of parameters: one dual solve
/// ([`ad::sensitivities_at`](super::ad::sensitivities_at)) where that carries them all and none
/// is local, else a real solve replayed by [`sensitivities_along`] (its steps then the real
/// solve's: the sensitivities do not enter the error control).
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::ode::Options;
/// use neolung::sens::{ad, banded};
/// let opts = Options::default();
/// let a = banded::sensitivities_at(&Decay, &[2.0, 1.0], &[0], &[1.0], &opts).unwrap();
/// let b = ad::sensitivities_at(&Decay, &[2.0, 1.0], &[0], &[1.0], &opts).unwrap();
/// assert_eq!(a.d, b.d);
/// ```
pub fn sensitivities_at<Mo: ParametricModel<N>, const N: usize>(
    model: &Mo,
    p: &[f64],
    wrt: &[usize],
    times: &[f64],
    opts: &Options,
) -> Result<Sensitivities, SensError> {
    let c = model.constants(p)?;
    let local = wrt.iter().any(|&i| model.support(&c, i).is_some());
    if wrt.len() <= MAX_DIRECTIONS && !local {
        return super::ad::sensitivities_at(model, p, wrt, times, opts);
    }
    let (_, trajectory) = crate::model::solve_recorded(model, p, times, opts)?;
    sensitivities_along(model, p, &trajectory, wrt, opts)
}

/// [`sensitivities_at`] as [`Bands`]: one band of the direct dual solve where that carries
/// every parameter and none is local.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::ode::Options;
/// use neolung::sens::{ad, banded};
/// let opts = Options::default();
/// let b = banded::bands_at(&Decay, &[2.0, 1.0], &[0], &[1.0], &opts).unwrap();
/// let a = ad::sensitivities_at(&Decay, &[2.0, 1.0], &[0], &[1.0], &opts).unwrap();
/// assert_eq!(b.bands[0].values[0][(0, 0)], a.d[0][0][0]);
/// ```
pub fn bands_at<Mo: ParametricModel<N>, const N: usize>(
    model: &Mo,
    p: &[f64],
    wrt: &[usize],
    times: &[f64],
    opts: &Options,
) -> Result<Bands, SensError> {
    let c = model.constants(p)?;
    let local = wrt.iter().any(|&i| model.support(&c, i).is_some());
    if wrt.len() <= MAX_DIRECTIONS && !local {
        return super::ad::sensitivities_at(model, p, wrt, times, opts).map(Bands::whole);
    }
    let (_, trajectory) = crate::model::solve_recorded(model, p, times, opts)?;
    bands_along(model, p, &trajectory, wrt, opts)
}

/// The columns (positions in `wrt`) of one dual solve, and the support they share (`None`:
/// the whole solve).
#[derive(Debug, PartialEq)]
struct Group {
    columns: Vec<usize>,
    window: Option<(f64, f64)>,
}

/// Parameters acting throughout in groups of [`GROUP`]; local ones sorted by where they start
/// acting, in groups of [`GROUP`] with the union of their supports.
fn plan(supports: &[Option<(f64, f64)>]) -> Vec<Group> {
    let global: Vec<usize> = (0..supports.len())
        .filter(|&j| supports[j].is_none())
        .collect();
    let mut local: Vec<(usize, (f64, f64))> = (supports.iter().enumerate())
        .filter_map(|(j, s)| s.map(|s| (j, s)))
        .collect();
    local.sort_by(|a, b| a.1.0.total_cmp(&b.1.0).then(a.1.1.total_cmp(&b.1.1)));
    let mut groups: Vec<Group> = global
        .chunks(GROUP)
        .map(|c| Group {
            columns: c.to_vec(),
            window: None,
        })
        .collect();
    for chunk in local.chunks(GROUP) {
        let a = chunk.iter().map(|(_, s)| s.0).fold(f64::INFINITY, f64::min);
        let b = chunk
            .iter()
            .map(|(_, s)| s.1)
            .fold(f64::NEG_INFINITY, f64::max);
        groups.push(Group {
            columns: chunk.iter().map(|(j, _)| *j).collect(),
            window: Some((a, b)),
        });
    }
    groups
}

/// One group's dual replay: its outputs' sensitivities from `first_output` on.
struct GroupOut {
    first_output: usize,
    /// `rows[i][k][j]`: observable `k` at the group's output `i`, direction `j`.
    rows: Vec<Vec<Vec<f64>>>,
    stats: Stats,
}

impl GroupOut {
    /// The band of the group's `columns`, its outputs cut at the solve's `outputs`, one matrix
    /// per observable.
    fn band(self, columns: Vec<usize>, (outputs, observables): (usize, usize)) -> Band {
        let rows = self
            .rows
            .len()
            .min(outputs.saturating_sub(self.first_output));
        let values = (0..observables)
            .map(|k| DMatrix::from_fn(rows, columns.len(), |i, c| self.rows[i][k][c]))
            .collect();
        Band {
            columns,
            first_output: self.first_output,
            values,
        }
    }
}

struct GroupRun<'a, Mo, const N: usize> {
    model: &'a Mo,
    p: &'a [f64],
    wrt: &'a [usize],
    window: Option<(f64, f64)>,
    trajectory: &'a Trajectory<N>,
    opts: &'a Options,
}

impl<Mo: ParametricModel<N>, const N: usize> DirectionVisitor for GroupRun<'_, Mo, N> {
    type Output = Result<GroupOut, SensError>;

    fn visit<const M: usize, const K: usize>(self) -> Self::Output {
        let GroupRun {
            model,
            p,
            wrt,
            window,
            trajectory,
            opts,
        } = self;
        let sys = super::ad::dual_system::<Mo, N, M, K>(model, p, wrt)?;
        let whole = trajectory.whole();
        let (a, b) = window.unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
        let mut segment = trajectory.segment(a, b);
        // From the start the state carries whatever the initial state's derivatives are;
        // later the directions have not acted yet: zero derivative parts.
        let mut y = if segment.first_output() == 0 && segment.t0() == whole.t0() {
            model.initial_state(sys.constants())
        } else {
            segment.y0().map(DenseDual::<M>::from)
        };
        let first_output = segment.first_output();
        let span = (b - a.max(whole.t0())).max(1e-3);
        let mut peaks = [[0.0f64; M]; N];
        let mut rows = Vec::new();
        let mut stats = Stats::default();
        loop {
            let (sol, end) =
                ode::replay_segment_to_end(&sys, y, &segment, opts).map_err(SolveError::from)?;
            stats += sol.stats;
            let observed =
                observe(model, sys.constants(), &sol.t, &sol.y).map_err(SolveError::from)?;
            for row in &observed {
                rows.push(
                    row.iter()
                        .map(|v| (0..wrt.len()).map(|j| v.deriv(j)).collect())
                        .collect(),
                );
            }
            for state in sol.y.iter().chain(std::iter::once(&end)) {
                for (peak, v) in peaks.iter_mut().zip(state) {
                    for (j, pj) in peak.iter_mut().enumerate().take(wrt.len()) {
                        *pj = pj.max(v.deriv(j).abs());
                    }
                }
            }
            let done = segment.end() >= whole.end()
                || segment.end() >= b && decayed(&end, &peaks, wrt.len());
            if done {
                break;
            }
            let from = segment.end();
            segment = trajectory.segment(from, from + span);
            if segment.outputs() == 0 && segment.end() <= from {
                break;
            }
            y = end;
        }
        Ok(GroupOut {
            first_output,
            rows,
            stats,
        })
    }
}

/// Whether every state's sensitivity to each of the first `n` directions is below [`DECAY`]
/// of its peak.
fn decayed<const M: usize, const N: usize>(
    y: &[DenseDual<M>; N],
    peaks: &[[f64; M]; N],
    n: usize,
) -> bool {
    y.iter()
        .zip(peaks)
        .all(|(v, peak)| (0..n).all(|j| v.deriv(j).abs() <= DECAY * peak[j]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn groups_keep_global_parameters_whole_and_local_ones_by_start() {
        let s = [None, Some((2.0, 3.0)), Some((0.0, 1.0)), None];
        let g = plan(&s);
        assert_eq!(
            g[0],
            Group {
                columns: vec![0, 3],
                window: None
            }
        );
        assert_eq!(
            g[1],
            Group {
                columns: vec![2, 1],
                window: Some((0.0, 3.0))
            }
        );
        let many: Vec<Option<(f64, f64)>> =
            (0..45).map(|i| Some((i as f64, i as f64 + 1.0))).collect();
        let g = plan(&many);
        assert_eq!(
            g.iter().map(|g| g.columns.len()).collect::<Vec<_>>(),
            [20, 20, 5]
        );
        assert_eq!(g[1].window, Some((20.0, 40.0)));
    }
}
