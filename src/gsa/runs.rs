//! The model runs of a [`Plan`], kept slot by slot so that they can be computed in pieces — in
//! shards on several machines, or resumed after an interruption — and analysed once all are in.
//! The estimates depend only on the runs in design order, so however the runs were split, the
//! results are identical bit for bit to those of one [`run`](super::run).
//!
//! ```
//! use neolung::gsa::{Plan, Quantities, Space, doc::Linear, runs::{Runs, analyse, evaluate}, sobol};
//! use neolung::shard::Shard;
//! let space = Space::uniform(&["a", "b"], &[0.0; 2], &[1.0, 2.0]).unwrap();
//! let mut plan = Plan::default();
//! plan.sobol = Some({ let mut o = sobol::Options::default(); o.samples = 16; o.bootstrap = 20; o });
//! let f = Linear { c: vec![1.0, 1.0] };
//! // Two shards, each evaluating its own slots; their records together make the whole.
//! let mut whole = Runs::new(&space, &plan).unwrap();
//! for i in 1..=2 {
//!     let mut part = Runs::new(&space, &plan).unwrap();
//!     evaluate(&f, &mut part, Shard::new(i, 2).unwrap(), &|_| {}).unwrap();
//!     for r in part.records() { whole.insert(r).unwrap(); }
//! }
//! let merged = analyse(&f.names(), &space, &plan, &whole).unwrap();
//! let direct = neolung::gsa::run(&f, &space, &plan, &|_| {}).unwrap();
//! assert_eq!(merged.sobol.unwrap().quantities[0].total[1].estimate,
//!            direct.sobol.unwrap().quantities[0].total[1].estimate);
//! ```
// Slots are indexed by positions checked against their design's length.
#![allow(clippy::indexing_slicing)]

use super::dgsm::{self, Gradient};
use super::{GsaError, Plan, PointFailure, Quantities, Results, Space, morris, sobol};
use crate::shard::Shard;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// The estimator a run belongs to.
///
/// ```
/// use neolung::gsa::runs::Method;
/// assert_eq!(serde_json::to_string(&Method::Dgsm).unwrap(), "\"dgsm\"");
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Morris trajectories, point after point.
    Morris,
    /// Sobol' rows, N(d + 2) points.
    Sobol,
    /// DGSM gradient points.
    Dgsm,
}

/// What one run produced: values (Morris, Sobol') or values with gradients (DGSM).
///
/// ```
/// use neolung::gsa::runs::Run;
/// assert_eq!(Run::Values(vec![1.0]).values(), &[1.0]);
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Run {
    /// The quantities.
    Values(Vec<f64>),
    /// The quantities and their `[quantity][input]` gradients.
    Gradient(Gradient),
}

impl Run {
    /// The quantities' values.
    ///
    /// ```
    /// use neolung::gsa::runs::Run;
    /// assert_eq!(Run::Gradient((vec![2.0], vec![vec![0.5]])).values(), &[2.0]);
    /// ```
    pub fn values(&self) -> &[f64] {
        match self {
            Run::Values(v) | Run::Gradient((v, _)) => v,
        }
    }
}

/// One run of the design: which estimator, its index in that estimator's design, and what it
/// gave. The unit that shards and journals store.
///
/// ```
/// use neolung::gsa::runs::{Method, Record, Run};
/// let r = Record { method: Method::Sobol, index: 3, run: Ok(Run::Values(vec![0.5])) };
/// let back: Record = serde_json::from_str(&serde_json::to_string(&r).unwrap()).unwrap();
/// assert_eq!(back, r);
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Record {
    /// The estimator.
    pub method: Method,
    /// Position in its design (for Morris, trajectory after trajectory).
    pub index: usize,
    /// The run, or why the model failed there.
    pub run: Result<Run, PointFailure>,
}

/// The designs of a plan with a slot per point, filled as runs come in.
///
/// ```
/// use neolung::gsa::{Plan, Space, dgsm, runs::Runs};
/// let space = Space::uniform(&["a"], &[0.0], &[1.0]).unwrap();
/// let mut plan = Plan::default();
/// plan.dgsm = Some({ let mut o = dgsm::Options::default(); o.samples = 8; o });
/// let runs = Runs::new(&space, &plan).unwrap();
/// assert_eq!((runs.len(), runs.missing()), (8, 8));
/// ```
#[derive(Clone, Debug)]
pub struct Runs {
    designs: Vec<Design>,
}

#[derive(Clone, Debug)]
struct Design {
    method: Method,
    points: Vec<Vec<f64>>,
    slots: Vec<Option<Result<Run, PointFailure>>>,
}

impl Runs {
    /// Empty slots for every point of the plan's designs, in the order Morris, Sobol', DGSM.
    ///
    /// ```
    /// use neolung::gsa::{Plan, Space, morris, runs::Runs};
    /// let space = Space::uniform(&["a", "b"], &[0.0; 2], &[1.0; 2]).unwrap();
    /// let mut plan = Plan::default();
    /// plan.morris = Some({ let mut o = morris::Options::default(); o.trajectories = 4; o });
    /// assert_eq!(Runs::new(&space, &plan).unwrap().len(), 4 * 3);
    /// ```
    pub fn new(space: &Space, plan: &Plan) -> Result<Runs, GsaError> {
        let mut designs = Vec::new();
        let mut add = |method, points: Vec<Vec<f64>>| {
            let slots = vec![None; points.len()];
            designs.push(Design {
                method,
                points,
                slots,
            });
        };
        if let Some(o) = &plan.morris {
            let points = morris::design(space, o)?.into_iter().flat_map(|t| t.points);
            add(Method::Morris, points.collect());
        }
        if let Some(o) = &plan.sobol {
            add(Method::Sobol, sobol::design(space, o)?);
        }
        if let Some(o) = &plan.dgsm {
            add(Method::Dgsm, dgsm::design(space, o)?);
        }
        Ok(Runs { designs })
    }

    /// All slots.
    ///
    /// ```
    /// use neolung::gsa::{Plan, Space, runs::Runs};
    /// let space = Space::uniform(&["a"], &[0.0], &[1.0]).unwrap();
    /// assert_eq!(Runs::new(&space, &Plan::default()).unwrap().len(), 0);
    /// ```
    pub fn len(&self) -> usize {
        self.designs.iter().map(|d| d.slots.len()).sum()
    }

    /// Whether the plan has no runs at all.
    ///
    /// ```
    /// use neolung::gsa::{Plan, Space, runs::Runs};
    /// let space = Space::uniform(&["a"], &[0.0], &[1.0]).unwrap();
    /// assert!(Runs::new(&space, &Plan::default()).unwrap().is_empty());
    /// ```
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Slots not filled yet.
    ///
    /// ```
    /// use neolung::gsa::{Plan, Space, dgsm, doc::Linear, runs::{Runs, evaluate}};
    /// use neolung::shard::Shard;
    /// let space = Space::uniform(&["a"], &[0.0], &[1.0]).unwrap();
    /// let mut plan = Plan::default();
    /// plan.dgsm = Some({ let mut o = dgsm::Options::default(); o.samples = 8; o });
    /// let mut runs = Runs::new(&space, &plan).unwrap();
    /// evaluate(&Linear { c: vec![1.0] }, &mut runs, Shard::new(1, 4).unwrap(), &|_| {}).unwrap();
    /// assert_eq!(runs.missing(), 6);
    /// ```
    pub fn missing(&self) -> usize {
        (self.designs.iter())
            .map(|d| d.slots.iter().filter(|s| s.is_none()).count())
            .sum()
    }

    /// Empty slots that `shard` owns: what [`evaluate`] would run.
    ///
    /// ```
    /// use neolung::gsa::{Plan, Space, dgsm, runs::Runs};
    /// use neolung::shard::Shard;
    /// let space = Space::uniform(&["a"], &[0.0], &[1.0]).unwrap();
    /// let mut plan = Plan::default();
    /// plan.dgsm = Some({ let mut o = dgsm::Options::default(); o.samples = 8; o });
    /// assert_eq!(Runs::new(&space, &plan).unwrap().todo(Shard::new(2, 3).unwrap()), 3);
    /// ```
    pub fn todo(&self, shard: Shard) -> usize {
        self.todo_slots(shard).len()
    }

    fn todo_slots(&self, shard: Shard) -> Vec<(usize, usize)> {
        (self.designs.iter().enumerate())
            .flat_map(|(m, d)| {
                (d.slots.iter().enumerate())
                    .filter(|&(k, s)| s.is_none() && shard.owns(k))
                    .map(move |(k, _)| (m, k))
            })
            .collect()
    }

    /// Fills a slot from a record (of a shard or a journal). A record for an estimator not in
    /// the plan, past its design, of the wrong kind, or contradicting a run already there is
    /// refused: it belongs to another analysis.
    ///
    /// ```
    /// use neolung::gsa::{Plan, Space, dgsm, runs::{Method, Record, Run, Runs}};
    /// let space = Space::uniform(&["a"], &[0.0], &[1.0]).unwrap();
    /// let mut plan = Plan::default();
    /// plan.dgsm = Some({ let mut o = dgsm::Options::default(); o.samples = 8; o });
    /// let mut runs = Runs::new(&space, &plan).unwrap();
    /// let values = Record { method: Method::Dgsm, index: 0, run: Ok(Run::Values(vec![1.0])) };
    /// assert!(runs.insert(values).is_err()); // DGSM runs carry gradients
    /// let sobol = Record { method: Method::Sobol, index: 0, run: Ok(Run::Values(vec![1.0])) };
    /// assert!(runs.insert(sobol).is_err()); // not planned
    /// ```
    pub fn insert(&mut self, r: Record) -> Result<(), GsaError> {
        let bad = |why: &str| GsaError::Record(format!("{:?} run {}: {why}", r.method, r.index));
        let Some(d) = self.designs.iter_mut().find(|d| d.method == r.method) else {
            return Err(bad("this estimator is not in the plan"));
        };
        let Some(slot) = d.slots.get_mut(r.index) else {
            return Err(bad(&format!("past the design's {} points", d.points.len())));
        };
        let gradient = matches!(r.run, Ok(Run::Gradient(_)));
        if r.run.is_ok() && gradient != (r.method == Method::Dgsm) {
            return Err(bad("of the wrong kind (values and gradients mixed up)"));
        }
        match slot {
            Some(old) if *old != r.run => Err(bad("differs from the run already there")),
            _ => {
                *slot = Some(r.run);
                Ok(())
            }
        }
    }

    /// Every filled slot as a record, in design order.
    ///
    /// ```
    /// use neolung::gsa::{Plan, Space, dgsm, runs::Runs};
    /// let space = Space::uniform(&["a"], &[0.0], &[1.0]).unwrap();
    /// let mut plan = Plan::default();
    /// plan.dgsm = Some({ let mut o = dgsm::Options::default(); o.samples = 8; o });
    /// assert_eq!(Runs::new(&space, &plan).unwrap().records().count(), 0);
    /// ```
    pub fn records(&self) -> impl Iterator<Item = Record> + '_ {
        self.designs.iter().flat_map(|d| {
            (d.slots.iter().enumerate()).filter_map(move |(index, s)| {
                s.clone().map(|run| Record {
                    method: d.method,
                    index,
                    run,
                })
            })
        })
    }

    /// The filled runs of one estimator in design order, all of them or an error.
    fn complete(&self, method: Method) -> Result<Vec<&Result<Run, PointFailure>>, GsaError> {
        let d = (self.designs.iter().find(|d| d.method == method))
            .ok_or(GsaError::Incomplete { method, missing: 0 })?;
        let runs: Vec<_> = d.slots.iter().flatten().collect();
        match d.slots.len() - runs.len() {
            0 => Ok(runs),
            missing => Err(GsaError::Incomplete { method, missing }),
        }
    }
}

/// Evaluates the empty slots that `shard` owns (each estimator's design split by its own
/// index), in parallel; `on_run` gets every record as it is made, e.g. to journal it.
/// Returns how many runs were made.
///
/// ```
/// use neolung::gsa::{Plan, Space, doc::Linear, morris, runs::{Runs, evaluate}};
/// use neolung::shard::Shard;
/// let space = Space::uniform(&["a"], &[0.0], &[1.0]).unwrap();
/// let mut plan = Plan::default();
/// plan.morris = Some({ let mut o = morris::Options::default(); o.trajectories = 3; o });
/// let mut runs = Runs::new(&space, &plan).unwrap();
/// assert_eq!(evaluate(&Linear { c: vec![1.0] }, &mut runs, Shard::WHOLE, &|_| {}).unwrap(), 6);
/// // Resuming evaluates nothing twice.
/// assert_eq!(evaluate(&Linear { c: vec![1.0] }, &mut runs, Shard::WHOLE, &|_| {}).unwrap(), 0);
/// ```
pub fn evaluate<Q: Quantities + ?Sized>(
    f: &Q,
    runs: &mut Runs,
    shard: Shard,
    on_run: &(dyn Fn(&Record) + Sync),
) -> Result<usize, GsaError> {
    evaluate_until(f, runs, shard, on_run, &AtomicBool::new(false))
}

/// [`evaluate`], refusing with [`GsaError::Stopped`] (and storing nothing) once `stop` is set:
/// no run starts after it.
///
/// ```
/// use neolung::gsa::{GsaError, Plan, Space, doc::Linear, morris, runs::{Runs, evaluate_until}};
/// use neolung::shard::Shard;
/// use std::sync::atomic::AtomicBool;
/// let space = Space::uniform(&["a"], &[0.0], &[1.0]).unwrap();
/// let mut plan = Plan::default();
/// plan.morris = Some(morris::Options::default());
/// let mut runs = Runs::new(&space, &plan).unwrap();
/// let f = Linear { c: vec![1.0] };
/// assert!(evaluate_until(&f, &mut runs, Shard::WHOLE, &|_| {}, &AtomicBool::new(true)).is_err());
/// assert_eq!(evaluate_until(&f, &mut runs, Shard::WHOLE, &|_| {}, &AtomicBool::new(false)).unwrap(), 128);
/// ```
pub fn evaluate_until<Q: Quantities + ?Sized>(
    f: &Q,
    runs: &mut Runs,
    shard: Shard,
    on_run: &(dyn Fn(&Record) + Sync),
    stop: &AtomicBool,
) -> Result<usize, GsaError> {
    let q = f.names().len();
    let todo = runs.todo_slots(shard);
    let designs = &runs.designs;
    let counted = AtomicUsize::new(0);
    let made: Option<Vec<(usize, Record)>> = todo
        .par_iter()
        // One run per piece, so that no thread idles while another ends a long sequential
        // stretch of the list (rayon's default pieces are quarters unless stolen).
        .with_max_len(1)
        .map(|&(m, k)| {
            if stop.load(Ordering::Relaxed) {
                return None;
            }
            let (method, x) = (designs[m].method, &designs[m].points[k]);
            let run = match method {
                Method::Dgsm => f.gradients(x).map(Run::Gradient),
                _ => f.values(x).map(Run::Values),
            };
            let r = Record {
                method,
                index: k,
                run,
            };
            on_run(&r);
            counted.fetch_add(1, Ordering::Relaxed);
            Some((m, r))
        })
        .collect();
    let Some(made) = made else {
        let (done, total) = (counted.into_inner(), todo.len());
        return Err(GsaError::Stopped { done, total });
    };
    let wrong = |r: &&Record| r.run.as_ref().is_ok_and(|run| run.values().len() != q);
    if let Some(r) = made.iter().map(|(_, r)| r).find(wrong) {
        let got = r.run.as_ref().map_or(0, |run| run.values().len());
        return Err(GsaError::Shape { got, names: q });
    }
    let n = made.len();
    for (m, r) in made {
        runs.designs[m].slots[r.index] = Some(r.run);
    }
    Ok(n)
}

/// The estimates from complete runs: exactly what [`run`](super::run) gives for the same plan.
///
/// ```
/// use neolung::gsa::{Plan, Space, dgsm, runs::{Runs, analyse}, GsaError};
/// let space = Space::uniform(&["a"], &[0.0], &[1.0]).unwrap();
/// let mut plan = Plan::default();
/// plan.dgsm = Some({ let mut o = dgsm::Options::default(); o.samples = 8; o });
/// let runs = Runs::new(&space, &plan).unwrap();
/// assert!(matches!(analyse(&["f".into()], &space, &plan, &runs), Err(GsaError::Incomplete { missing: 8, .. })));
/// ```
pub fn analyse(
    names: &[String],
    space: &Space,
    plan: &Plan,
    runs: &Runs,
) -> Result<Results, GsaError> {
    let values = |method| -> Result<Vec<Result<Vec<f64>, PointFailure>>, GsaError> {
        let out: Vec<_> = (runs.complete(method)?.into_iter())
            .map(|r| {
                r.as_ref()
                    .map(|run| run.values().to_vec())
                    .map_err(Clone::clone)
            })
            .collect();
        match out.iter().flatten().find(|v| v.len() != names.len()) {
            Some(v) => Err(GsaError::Shape {
                got: v.len(),
                names: names.len(),
            }),
            None => Ok(out),
        }
    };
    let gradients = || -> Result<Vec<Result<Gradient, PointFailure>>, GsaError> {
        (runs.complete(Method::Dgsm)?.into_iter())
            .map(|r| match r {
                Ok(Run::Gradient(g)) => Ok(Ok(g.clone())),
                Ok(Run::Values(_)) => Err(GsaError::Record("a DGSM run without gradients".into())),
                Err(e) => Ok(Err(e.clone())),
            })
            .collect()
    };
    Ok(Results {
        space: space.clone(),
        morris: (plan.morris.as_ref())
            .map(|o| morris::from_runs(space, o, names, &values(Method::Morris)?))
            .transpose()?,
        sobol: (plan.sobol.as_ref())
            .map(|o| sobol::from_runs(space, o, names, &values(Method::Sobol)?))
            .transpose()?,
        dgsm: (plan.dgsm.as_ref())
            .map(|o| dgsm::from_runs(space, o, names, &gradients()?))
            .transpose()?,
    })
}
