//! Morris elementary effects: r trajectories on a p-level grid (p = 4 by default, step
//! Δ = p/(2(p − 1)) of each range: 2/3 for 4 levels, 60/118 for the 60 of a TAA screening),
//! one factor moved at a time, giving μ, μ* (with a bootstrap interval over trajectories) and σ.
//!
//! Effects are per unit of the normalised range: EE_i = (f(x + Δ eᵢ) − f(x))/Δ with x and Δ
//! in unit-cube coordinates, so μ*_i is the change of f over input i's whole range, and inputs
//! of different units compare. An effect whose two runs did not both succeed is not formed; each
//! input's statistics use the effects it has, and their number is reported.
//!
//! ```
//! use neolung::gsa::{Space, doc::Linear, morris};
//! let space = Space::uniform(&["a", "b"], &[0.0, 0.0], &[1.0, 2.0]).unwrap();
//! let r = morris::analyse(&Linear { c: vec![1.0, 3.0] }, &space, &morris::Options::default(), &|_| {}).unwrap();
//! // Linear: every effect is c_i·w_i, so μ* = (1, 6) and σ = 0.
//! assert!((r.quantities[0].mu_star[1].estimate - 6.0).abs() < 1e-9);
//! assert!(r.quantities[0].sigma[1] < 1e-9);
//! ```

use super::stats::{Interval, bootstrap, mean, variance};
use super::{Failures, GsaError, PointFailure, Quantities, Space};
use crate::fit::rng;
use rand::RngExt;
use serde::{Deserialize, Serialize};

/// The grid step Δ = p/(2(p − 1)) for the default p = 4 levels.
pub const DELTA: f64 = 2.0 / 3.0;

/// Settings.
///
/// ```
/// use neolung::gsa::morris::Options;
/// assert_eq!(Options::default().trajectories, 64);
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct Options {
    /// r, the trajectories: r(d + 1) runs.
    pub trajectories: usize,
    /// Bootstrap replicates for the interval on μ*.
    pub bootstrap: usize,
    /// Seed; trajectory t draws from stream t.
    pub seed: u64,
    /// p, the grid's levels (even, 2 to 200): Δ = p/(2(p − 1)).
    #[serde(default = "four_levels")]
    pub levels: usize,
}

fn four_levels() -> usize {
    4
}

impl Options {
    /// The step Δ = p/(2(p − 1)) in unit-cube coordinates.
    ///
    /// ```
    /// use neolung::gsa::morris::Options;
    /// assert_eq!(Options::default().delta(), 2.0 / 3.0);
    /// let mut sixty = Options::default();
    /// sixty.levels = 60;
    /// assert!((sixty.delta() - 60.0 / 118.0).abs() < 1e-15);
    /// ```
    pub fn delta(&self) -> f64 {
        let p = self.levels as f64;
        p / (2.0 * (p - 1.0))
    }
}

impl Default for Options {
    fn default() -> Self {
        Options {
            trajectories: 64,
            bootstrap: 1000,
            seed: 2019,
            levels: 4,
        }
    }
}

/// One trajectory: the order in which the inputs move and each one's direction.
///
/// ```
/// use neolung::gsa::{Space, morris};
/// let space = Space::uniform(&["a", "b", "c"], &[0.0; 3], &[1.0; 3]).unwrap();
/// let t = &morris::design(&space, &morris::Options::default()).unwrap()[0];
/// assert_eq!(t.points.len(), 4);
/// let mut o = t.order.clone(); o.sort();
/// assert_eq!(o, vec![0, 1, 2]);
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct Trajectory {
    /// Inputs in the order they move.
    pub order: Vec<usize>,
    /// +1 or −1 per input: the direction of its move.
    pub sign: Vec<f64>,
    /// The d + 1 points in the box.
    pub points: Vec<Vec<f64>>,
}

/// The statistics of one quantity, per input.
///
/// ```
/// use neolung::gsa::{Space, doc::Linear, morris};
/// let space = Space::uniform(&["a"], &[0.0], &[1.0]).unwrap();
/// let r = morris::analyse(&Linear { c: vec![-2.0] }, &space, &Default::default(), &|_| {}).unwrap();
/// let q = &r.quantities[0];
/// assert_eq!((q.mu[0], q.mu_star[0].estimate, q.effects[0]), (-2.0, 2.0, 64));
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct Effects {
    /// The quantity.
    pub name: String,
    /// μ, the mean effect.
    pub mu: Vec<f64>,
    /// μ*, the mean absolute effect, with its 95 % bootstrap interval over trajectories.
    pub mu_star: Vec<Interval>,
    /// σ, the SD of the effects (interactions and nonlinearity).
    pub sigma: Vec<f64>,
    /// Effects formed (at most r).
    pub effects: Vec<usize>,
}

/// The result of [`analyse`].
///
/// ```
/// use neolung::gsa::{Space, doc::Ishigami, morris};
/// let pi = std::f64::consts::PI;
/// let space = Space::uniform(&["x1", "x2", "x3"], &[-pi; 3], &[pi; 3]).unwrap();
/// let r = morris::analyse(&Ishigami::default(), &space, &Default::default(), &|_| {}).unwrap();
/// assert_eq!(r.runs, 64 * 4);
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct MorrisResult {
    /// Input names.
    pub inputs: Vec<String>,
    /// The settings.
    pub options: Options,
    /// Model runs, r(d + 1).
    pub runs: usize,
    /// Failed runs.
    pub failures: Failures,
    /// Per quantity.
    pub quantities: Vec<Effects>,
}

/// The r trajectories: a base point on the grid's lower levels {0, 1/(p − 1), …,
/// (p/2 − 1)/(p − 1)}, from which every input can move by Δ, a random order and random
/// directions, all drawn from the trajectory's own stream.
///
/// ```
/// use neolung::gsa::{Space, morris};
/// let space = Space::uniform(&["a", "b"], &[0.0; 2], &[1.0; 2]).unwrap();
/// let t = morris::design(&space, &Default::default()).unwrap();
/// // Each step moves one coordinate by exactly Δ.
/// let moved: Vec<f64> = (0..2).map(|i| (t[0].points[1][i] - t[0].points[0][i]).abs()).collect();
/// assert!(moved.iter().any(|&m| (m - morris::DELTA).abs() < 1e-12) && moved.iter().any(|&m| m == 0.0));
/// ```
pub fn design(space: &Space, opts: &Options) -> Result<Vec<Trajectory>, GsaError> {
    if opts.trajectories < 2 {
        return Err(GsaError::Invalid(format!(
            "{} Morris trajectories: at least 2 (σ needs two effects)",
            opts.trajectories
        )));
    }
    if !(2..=200).contains(&opts.levels) || opts.levels % 2 != 0 {
        return Err(GsaError::Invalid(format!(
            "{} Morris levels: an even number from 2 to 200",
            opts.levels
        )));
    }
    let d = space.dim();
    let (half, delta) = ((opts.levels / 2) as u8, opts.delta());
    let step = 1.0 / (opts.levels - 1) as f64;
    Ok((0..opts.trajectories)
        .map(|t| {
            let mut g = rng(opts.seed, t as u64);
            let base: Vec<f64> = (0..d)
                .map(|_| f64::from(g.random_range(0..half)) * step)
                .collect();
            let sign: Vec<f64> = (0..d)
                .map(|_| if g.random() { 1.0 } else { -1.0 })
                .collect();
            let mut order: Vec<usize> = (0..d).collect();
            for i in (1..d).rev() {
                order.swap(i, g.random_range(0..=i));
            }
            // Start where each input can move by Δ in its direction.
            let mut u: Vec<f64> = (0..d)
                .map(|i| {
                    if sign[i] > 0.0 {
                        base[i]
                    } else {
                        base[i] + delta
                    }
                })
                .collect();
            let mut points = vec![space.point(&u)];
            for &i in &order {
                u[i] += sign[i] * delta;
                points.push(space.point(&u));
            }
            Trajectory {
                order,
                sign,
                points,
            }
        })
        .collect())
}

/// Runs the trajectories on `f` in parallel and computes the statistics.
///
/// ```
/// use neolung::gsa::{Space, doc::Linear, morris};
/// let space = Space::uniform(&["a", "b"], &[0.0; 2], &[1.0; 2]).unwrap();
/// let r = morris::analyse(&Linear { c: vec![0.0, 1.0] }, &space, &Default::default(), &|_| {}).unwrap();
/// assert_eq!(r.quantities[0].mu_star[0].estimate, 0.0);
/// ```
pub fn analyse<Q: Quantities + ?Sized>(
    f: &Q,
    space: &Space,
    opts: &Options,
    tick: &(dyn Fn(usize) + Sync),
) -> Result<MorrisResult, GsaError> {
    let plan = super::Plan {
        morris: Some(opts.clone()),
        ..super::Plan::default()
    };
    (super::run(f, space, &plan, tick)?.morris)
        .ok_or_else(|| GsaError::Invalid("Morris was planned but not run".into()))
}

/// The statistics from the runs of [`design`]'s points, trajectory after trajectory.
///
/// ```
/// use neolung::gsa::{Quantities, Space, doc::Linear, morris};
/// let space = Space::uniform(&["a"], &[0.0], &[1.0]).unwrap();
/// let opts = morris::Options::default();
/// let f = Linear { c: vec![1.0] };
/// let runs: Vec<_> = morris::design(&space, &opts).unwrap().iter()
///     .flat_map(|t| t.points.iter().map(|x| f.values(x)).collect::<Vec<_>>()).collect();
/// assert_eq!(morris::from_runs(&space, &opts, &f.names(), &runs).unwrap().quantities[0].mu[0], 1.0);
/// ```
pub fn from_runs(
    space: &Space,
    opts: &Options,
    names: &[String],
    runs: &[Result<Vec<f64>, PointFailure>],
) -> Result<MorrisResult, GsaError> {
    let trajectories = design(space, opts)?;
    let d = space.dim();
    if runs.len() != trajectories.len() * (d + 1) {
        return Err(GsaError::Invalid(format!(
            "{} runs for r(d + 1) = {}",
            runs.len(),
            trajectories.len() * (d + 1)
        )));
    }
    // ee[q][i][t]: the effect of input i on quantity q in trajectory t, if formed.
    let mut ee = vec![vec![vec![None; trajectories.len()]; d]; names.len()];
    for (t, (traj, y)) in trajectories.iter().zip(runs.chunks(d + 1)).enumerate() {
        for (k, &i) in traj.order.iter().enumerate() {
            if let (Ok(a), Ok(b)) = (&y[k], &y[k + 1]) {
                for q in 0..names.len() {
                    ee[q][i][t] = Some((b[q] - a[q]) / (traj.sign[i] * opts.delta()));
                }
            }
        }
    }
    let quantities = (names.iter().zip(&ee))
        .map(|(name, e)| effects(name, e, opts))
        .collect();
    Ok(MorrisResult {
        inputs: space.names.clone(),
        options: opts.clone(),
        runs: runs.len(),
        failures: Failures::count(runs),
        quantities,
    })
}

fn effects(name: &str, e: &[Vec<Option<f64>>], opts: &Options) -> Effects {
    let formed =
        |i: usize, idx: &[usize]| -> Vec<f64> { idx.iter().filter_map(|&t| e[i][t]).collect() };
    let r = e.first().map_or(0, Vec::len);
    let all: Vec<usize> = (0..r).collect();
    let mu_star = bootstrap(r, opts.bootstrap, opts.seed ^ 0xee, |idx| {
        (0..e.len())
            .map(|i| mean(&formed(i, idx).iter().map(|v| v.abs()).collect::<Vec<_>>()))
            .collect()
    });
    Effects {
        name: name.to_string(),
        mu: (0..e.len()).map(|i| mean(&formed(i, &all))).collect(),
        mu_star,
        sigma: (0..e.len())
            .map(|i| variance(&formed(i, &all)).sqrt())
            .collect(),
        effects: (0..e.len()).map(|i| formed(i, &all).len()).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gsa::doc::{Ishigami, Linear};

    #[test]
    fn more_levels_keep_points_on_the_grid_and_linear_effects_exact() {
        let space = Space::uniform(&["a", "b"], &[0.0, 0.0], &[1.0, 2.0]).unwrap();
        let opts = Options {
            levels: 60,
            ..Options::default()
        };
        for t in design(&space, &opts).unwrap() {
            for x in &t.points {
                for (i, &w) in [1.0, 2.0].iter().enumerate() {
                    let level = x[i] / w * 59.0;
                    assert!((level - level.round()).abs() < 1e-9, "{level}");
                }
            }
        }
        let r = analyse(&Linear { c: vec![1.0, 3.0] }, &space, &opts, &|_| {}).unwrap();
        assert!((r.quantities[0].mu_star[1].estimate - 6.0).abs() < 1e-9);
        for bad in [3, 0, 202] {
            let o = Options {
                levels: bad,
                ..Options::default()
            };
            assert!(design(&space, &o).is_err(), "{bad}");
        }
    }

    #[test]
    fn ishigami_effects_rank_as_published() {
        // On Ishigami x₃ acts only through its interaction with x₁: μ ≈ 0 but σ > 0, and x₂'s
        // large effects cancel in μ (sin² is even) while μ* is the largest.
        let pi = std::f64::consts::PI;
        let space = Space::uniform(&["x1", "x2", "x3"], &[-pi; 3], &[pi; 3]).unwrap();
        let opts = Options {
            trajectories: 400,
            bootstrap: 200,
            seed: 4,
            ..Options::default()
        };
        let r = analyse(&Ishigami::default(), &space, &opts, &|_| {}).unwrap();
        let q = &r.quantities[0];
        assert!(q.mu[1].abs() < 0.5 * q.mu_star[1].estimate, "{:?}", q.mu);
        assert!(q.mu[2].abs() < 0.3 * q.mu_star[2].estimate, "{:?}", q.mu);
        assert!(q.sigma[2] > 1.0);
        for i in 0..3 {
            let m = &q.mu_star[i];
            assert!(m.low <= m.estimate && m.estimate <= m.high);
        }
    }

    #[test]
    fn exact_effects_of_a_quadratic() {
        // f = x² on [0, 1]: an effect from u to u ± Δ is (2u ± Δ) in unit coordinates; the start
        // levels 0 and 1/3 give effects 2/3 and 4/3, so μ* lies between them.
        struct Square;
        impl Quantities for Square {
            fn names(&self) -> Vec<String> {
                vec!["f".into()]
            }
            fn values(&self, x: &[f64]) -> Result<Vec<f64>, PointFailure> {
                Ok(vec![x[0] * x[0]])
            }
            fn gradients(&self, x: &[f64]) -> Result<(Vec<f64>, Vec<Vec<f64>>), PointFailure> {
                Ok((self.values(x)?, vec![vec![2.0 * x[0]]]))
            }
        }
        let space = Space::uniform(&["x"], &[0.0], &[1.0]).unwrap();
        let r = analyse(&Square, &space, &Options::default(), &|_| {}).unwrap();
        let q = &r.quantities[0];
        assert!(
            q.mu[0] > 2.0 / 3.0 - 1e-12 && q.mu[0] < 4.0 / 3.0 + 1e-12,
            "{}",
            q.mu[0]
        );
    }

    #[test]
    fn a_failed_run_loses_only_its_two_effects() {
        struct Hole;
        impl Quantities for Hole {
            fn names(&self) -> Vec<String> {
                vec!["f".into()]
            }
            fn values(&self, x: &[f64]) -> Result<Vec<f64>, PointFailure> {
                if x[0] > 0.9 && x[1] > 0.9 {
                    Err(PointFailure::new("corner"))
                } else {
                    Ok(vec![x[0]])
                }
            }
            fn gradients(&self, _: &[f64]) -> Result<(Vec<f64>, Vec<Vec<f64>>), PointFailure> {
                Err(PointFailure::new("none"))
            }
        }
        let space = Space::uniform(&["a", "b"], &[0.0; 2], &[1.0; 2]).unwrap();
        let r = analyse(&Hole, &space, &Options::default(), &|_| {}).unwrap();
        let failed = r.failures.points;
        assert!(failed > 0);
        let formed: usize = r.quantities[0].effects.iter().sum();
        assert!(formed < 2 * 64 && formed >= 2 * 64 - 2 * failed);
        assert_eq!(r.quantities[0].mu[0], 1.0); // the effects formed are still exact
    }
}
