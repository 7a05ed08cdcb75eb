//! A global screening of any model, as `neolung gsa` runs it: the box it varies
//! ([`screening_box`]) and the paper's local analysis repeated over that box
//! ([`LocalAnalysis`]). The estimators themselves are the engine's ([`crate::gsa`]), run on the
//! model's own quantities ([`Catalogued::screening`]).
//!
//! ```
//! use neolung::models::catalogue::Catalogued;
//! use neolung::models::foster::Foster;
//! use neolung::models::screening::{BoxChoice, LocalAnalysis, screening_box};
//! let m = Foster::scenario("treated-cpap0").unwrap();
//! let b = screening_box(&m, &BoxChoice::Own, Some(&["k".into(), "Amus".into()])).unwrap();
//! let la = LocalAnalysis::new("treated-cpap0", m, &b, Default::default()).unwrap();
//! let runs: Vec<_> = la.design(3, 1).iter().map(|u| la.point(u)).collect();
//! assert_eq!(la.collect(&runs).numerical_rank, [2, 2, 2]);
//! ```

use super::bounds::{self, Bounds, BoxError};
use super::catalogue::Catalogued;
use crate::gsa::{Failures, GsaError, Plan, PointFailure, Space};
use crate::ident::{self, Analysis};
use crate::model::{MAX_DIRECTIONS, ModelError};
use crate::ode::Options;
use crate::sens::{ad, banded};
use std::sync::atomic::{AtomicBool, Ordering};

/// Where a screening's box comes from.
///
/// ```
/// use neolung::models::screening::BoxChoice;
/// assert_ne!(BoxChoice::Own, BoxChoice::Range(0.5, 1.5));
/// ```
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum BoxChoice {
    /// The model's own box ([`Catalogued::default_box`]).
    Own,
    /// Each parameter on `[a, b]` × its value (linear).
    Range(f64, f64),
    /// Given bounds (a `--box` file's), checked by [`Catalogued::box_param`].
    Given(Bounds),
}

impl BoxChoice {
    /// `--box` if given, else a range if typed, else the model's default: its range where it has
    /// one (the lung's 0.5, 1.5), its own box otherwise.
    ///
    /// ```
    /// use neolung::models::screening::BoxChoice;
    /// use neolung::models::{foster::Foster, lung::LungModel};
    /// assert_eq!(BoxChoice::of::<LungModel, 4>(None, None), BoxChoice::Range(0.5, 1.5));
    /// assert_eq!(BoxChoice::of::<Foster, 4>(None, None), BoxChoice::Own);
    /// assert_eq!(BoxChoice::of::<Foster, 4>(None, Some((0.9, 1.1))), BoxChoice::Range(0.9, 1.1));
    /// ```
    pub fn of<M: Catalogued<N>, const N: usize>(
        given: Option<Bounds>,
        range: Option<(f64, f64)>,
    ) -> BoxChoice {
        match (given, range.or(M::DEFAULT_RANGE)) {
            (Some(b), _) => BoxChoice::Given(b),
            (None, Some((a, b))) => BoxChoice::Range(a, b),
            (None, None) => BoxChoice::Own,
        }
    }
}

/// The parameters of a list as [`Catalogued::box_param`] spells them: `None` for `all` (every
/// parameter of the box).
///
/// ```
/// use neolung::models::screening::varied;
/// use neolung::models::lung::LungModel;
/// assert_eq!(varied::<LungModel, 4>("amus, pel0").unwrap().unwrap(), ["Amus", "Pel0"]);
/// assert!(varied::<LungModel, 4>("all").unwrap().is_none());
/// assert!(varied::<LungModel, 4>("Amus,amus").is_err());
/// assert!(varied::<LungModel, 4>(" ").is_err());
/// ```
pub fn varied<M: Catalogued<N>, const N: usize>(
    list: &str,
) -> Result<Option<Vec<String>>, BoxError> {
    if list.trim().eq_ignore_ascii_case("all") {
        return Ok(None);
    }
    let at = || "--params".to_string();
    let mut out: Vec<String> = Vec::new();
    for name in list.split(',').map(str::trim).filter(|n| !n.is_empty()) {
        let (name, _) = M::box_param(name).map_err(|source| BoxError::Name { at: at(), source })?;
        if out.contains(&name) {
            return Err(BoxError::Twice { at: at(), name });
        }
        out.push(name);
    }
    if out.is_empty() {
        return Err(BoxError::Empty { at: at() });
    }
    Ok(Some(out))
}

/// The box of `model` by `choice`, over `params` (`None`: every parameter of the box; of a
/// range, every parameter of the model's own box except those of value 0, which have no range
/// a × 0 … b × 0).
///
/// ```
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::foster::Foster;
/// use neolung::models::screening::{BoxChoice, screening_box};
/// let m = Foster::scenario("treated-cpap0").unwrap();
/// let own = screening_box(&m, &BoxChoice::Own, None).unwrap();
/// let ranged = screening_box(&m, &BoxChoice::Range(0.75, 1.25), None).unwrap();
/// assert_eq!(own.len(), ranged.len() + 1); // c_w, of value 0, has no range
/// let k = screening_box(&m, &BoxChoice::Range(0.5, 1.5), Some(&["k".into()])).unwrap();
/// assert_eq!(k[0].1 * 3.0, k[0].2);
/// ```
pub fn screening_box<M: Catalogued<N>, const N: usize>(
    model: &M,
    choice: &BoxChoice,
    params: Option<&[String]>,
) -> Result<Bounds, BoxError> {
    let own = || -> Bounds {
        (model.default_box().into_iter())
            .map(|(n, lo, hi)| (n.to_string(), lo, hi))
            .collect()
    };
    let boxed = match choice {
        BoxChoice::Own => own(),
        BoxChoice::Given(b) => b.clone(),
        BoxChoice::Range(a, b) => {
            let names: Vec<String> = match params {
                Some(p) => p.to_vec(),
                None => own().into_iter().map(|r| r.0).collect(),
            };
            return ranged(model, &names, (*a, *b), params.is_none());
        }
    };
    match params {
        Some(keep) => bounds::select(boxed, keep),
        None => Ok(boxed),
    }
}

/// `[a, b]` × the values of `names`, leaving out those of value 0 if `skip_zero`.
fn ranged<M: Catalogued<N>, const N: usize>(
    model: &M,
    names: &[String],
    (a, b): (f64, f64),
    skip_zero: bool,
) -> Result<Bounds, BoxError> {
    let values = model.parameter_values();
    let mut rows = Vec::new();
    for name in names {
        let i = model.parameter_index(name).map_err(|e| BoxError::Name {
            at: "--params".into(),
            source: e.into(),
        })?;
        let v = values.get(i).copied().unwrap_or(f64::NAN);
        match (v == 0.0, skip_zero) {
            (true, true) => continue,
            (true, false) => return Err(BoxError::Zero { name: name.clone() }),
            _ => {}
        }
        let (x, y) = (v * a, v * b);
        rows.push((name.clone(), x.min(y), x.max(y)));
    }
    bounds::check(rows, &M::box_param)
}

/// Refuses a plan its box cannot have: DGSM over RR, which moves the breath whose quantities
/// are screened, so that they have no exact gradient in it.
///
/// ```
/// use neolung::gsa::{Plan, dgsm};
/// use neolung::models::screening::check_plan;
/// let mut plan = Plan::default();
/// plan.dgsm = Some(dgsm::Options::default());
/// assert!(check_plan(&["RR".to_string()], &plan).is_err());
/// assert!(check_plan(&["RR".to_string()], &Plan::default()).is_ok());
/// ```
pub fn check_plan(names: &[String], plan: &Plan) -> Result<(), GsaError> {
    if plan.dgsm.is_some() && names.iter().any(|n| n == "RR") {
        return Err(GsaError::Invalid(
            "DGSM: RR sets the breath whose quantities are screened, so they have no exact \
             gradient in it; leave RR out of the box (--params or --box)"
                .into(),
        ));
    }
    Ok(())
}

/// The space of `bounds`: each parameter uniform on its interval.
///
/// ```
/// use neolung::models::screening::space;
/// let s = space(&vec![("k".to_string(), 0.1, 0.2)]).unwrap();
/// assert_eq!((s.lower[0], s.upper[0]), (0.1, 0.2));
/// ```
pub fn space(bounds: &Bounds) -> Result<Space, GsaError> {
    let names: Vec<&str> = bounds.iter().map(|(n, ..)| n.as_str()).collect();
    let lower: Vec<f64> = bounds.iter().map(|b| b.1).collect();
    let upper: Vec<f64> = bounds.iter().map(|b| b.2).collect();
    Space::uniform(&names, &lower, &upper)
}

/// The paper's local analysis (ranking and SVD/QR subset of Ŝ) repeated at Latin-hypercube
/// points of a box: how often each parameter is chosen, and the spread of the numerical rank
/// and of each parameter's rank.
///
/// ```
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::screening::{BoxChoice, repeated_local, screening_box};
/// use neolung::models::taa::Taa;
/// let m = Taa::scenario("baseline").unwrap();
/// let b = screening_box(&m, &BoxChoice::Own, Some(&["Amus".into(), "mrc".into()])).unwrap();
/// let r = repeated_local("baseline", m, &b, &Default::default(), 3, 1).unwrap();
/// assert_eq!(r.numerical_rank.len() + r.failures.points, 3);
/// ```
#[derive(Clone, Debug, serde::Serialize)]
pub struct RepeatedLocal {
    /// The scenario.
    pub scenario: String,
    /// The parameters analysed (the box's inputs).
    pub params: Vec<String>,
    /// Points asked for.
    pub points: usize,
    /// Points where the sensitivities or the analysis failed.
    pub failures: Failures,
    /// Per parameter: at how many points it is in the SVD/QR subset.
    pub in_subset: Vec<usize>,
    /// The numerical rank ρ at each point analysed.
    pub numerical_rank: Vec<usize>,
    /// `ranks[j][m]`: parameter j's composite-sensitivity rank at point m (1 = most sensitive).
    pub ranks: Vec<Vec<usize>>,
}

/// The repeated local analysis of one scenario of a model, split so that its points can be
/// computed in pieces (shards, resumed runs): [`design`](Self::design), [`point`](Self::point)
/// at each, and [`collect`](Self::collect) of the points' analyses in design order. Ŝ is read
/// on the scenario's window ([`Catalogued::window`]) at every point.
///
/// ```
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::lung::LungModel;
/// use neolung::models::screening::{BoxChoice, LocalAnalysis, screening_box};
/// let m = LungModel::condition("high-none", neolung::models::lung::table().scenario_values("high-none").unwrap(), None).unwrap();
/// let b = screening_box(&m, &BoxChoice::Range(0.5, 1.5), Some(&["Amus".into(), "dw".into()])).unwrap();
/// let la = LocalAnalysis::new("high-none", m, &b, Default::default()).unwrap();
/// let runs: Vec<_> = la.design(3, 7).iter().map(|u| la.point(u)).collect();
/// assert_eq!(la.collect(&runs).numerical_rank.len(), 3);
/// ```
#[derive(Clone, Debug)]
pub struct LocalAnalysis<M, const N: usize> {
    scenario: String,
    model: M,
    times: Vec<f64>,
    window: (f64, f64),
    idx: Vec<usize>,
    space: Space,
    opts: Options,
}

impl<M: Catalogued<N>, const N: usize> LocalAnalysis<M, N> {
    /// The analysis of `scenario`'s `model` over the box `bounds`.
    ///
    /// ```
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::screening::LocalAnalysis;
    /// use neolung::models::taa::Taa;
    /// let m = Taa::scenario("baseline").unwrap();
    /// let bad = vec![("Amus".to_string(), 5.0, 3.0)];
    /// assert!(LocalAnalysis::new("baseline", m, &bad, Default::default()).is_err());
    /// ```
    pub fn new(
        scenario: &str,
        model: M,
        bounds: &Bounds,
        opts: Options,
    ) -> Result<Self, LocalError> {
        let space = space(bounds)?;
        let idx = (space.names.iter())
            .map(|n| model.parameter_index(n))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(LocalAnalysis {
            scenario: scenario.to_string(),
            times: model.sensitivity_times(),
            window: model.window(),
            model,
            idx,
            space,
            opts,
        })
    }

    /// The paper's analysis of Ŝ at unit-cube point `u` of the box.
    ///
    /// ```
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::screening::LocalAnalysis;
    /// use neolung::models::taa::Taa;
    /// let b = vec![("Amus".to_string(), 3.0, 5.0), ("mrc".to_string(), 0.5, 1.0)];
    /// let la = LocalAnalysis::new("baseline", Taa::scenario("baseline").unwrap(), &b, Default::default()).unwrap();
    /// assert_eq!(la.point(&[0.5, 0.5]).unwrap().rank.len(), 2);
    /// ```
    pub fn point(&self, u: &[f64]) -> Result<Analysis, PointFailure> {
        let mut p = self.model.parameter_values();
        for (&i, v) in self.idx.iter().zip(self.space.point(u)) {
            if let Some(slot) = p.get_mut(i) {
                *slot = v;
            }
        }
        let fail = |e: &dyn std::fmt::Display| PointFailure::new(e.to_string());
        let (m, idx, t) = (&self.model, &self.idx, &self.times);
        let sens = match idx.len() > MAX_DIRECTIONS {
            true => banded::sensitivities_at(m, &p, idx, t, &self.opts),
            false => ad::sensitivities_at(m, &p, idx, t, &self.opts),
        }
        .map_err(|e| fail(&e))?;
        let matrix = sens.scaled_matrix(self.window).map_err(|e| fail(&e))?;
        ident::analyse(&matrix, ident::ETA).map_err(|e| fail(&e))
    }
}

/// Why a local analysis could not be set up.
///
/// ```
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::screening::{LocalAnalysis, LocalError};
/// use neolung::models::taa::Taa;
/// let b = vec![("nope".to_string(), 0.0, 1.0)];
/// let e = LocalAnalysis::new("baseline", Taa::scenario("baseline").unwrap(), &b, Default::default());
/// assert!(matches!(e, Err(LocalError::Model(_))));
/// ```
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LocalError {
    /// The box was refused.
    #[error(transparent)]
    Gsa(#[from] GsaError),
    /// A parameter the model does not have.
    #[error(transparent)]
    Model(#[from] ModelError),
}

/// [`RepeatedLocal`] of `scenario`'s `model` at `points` Latin-hypercube points of `bounds`,
/// seeded, the points in parallel (the same at any thread count).
///
/// ```
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::foster::Foster;
/// use neolung::models::screening::repeated_local;
/// let b = vec![("Amus".to_string(), 1.5, 2.5)];
/// let r = repeated_local("treated-cpap0", Foster::scenario("treated-cpap0").unwrap(), &b, &Default::default(), 2, 3).unwrap();
/// assert_eq!(r.in_subset, vec![2]); // one parameter is always its own subset
/// ```
pub fn repeated_local<M: Catalogued<N> + Sync, const N: usize>(
    scenario: &str,
    model: M,
    bounds: &Bounds,
    opts: &Options,
    points: usize,
    seed: u64,
) -> Result<RepeatedLocal, LocalError> {
    let la = LocalAnalysis::new(scenario, model, bounds, opts.clone())?;
    let never = AtomicBool::new(false);
    Ok(la
        .until(points, seed, &never)
        .unwrap_or_else(|| la.collect(&[])))
}

impl<M: Catalogued<N> + Sync, const N: usize> LocalAnalysis<M, N> {
    /// The summary at `points` seeded points of the design, computed in parallel; `None` if
    /// `stop` was set before every point was done (no point starts after it is).
    ///
    /// ```
    /// use std::sync::atomic::AtomicBool;
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::screening::LocalAnalysis;
    /// use neolung::models::taa::Taa;
    /// let b = vec![("Amus".to_string(), 3.0, 5.0)];
    /// let la = LocalAnalysis::new("baseline", Taa::scenario("baseline").unwrap(), &b, Default::default()).unwrap();
    /// assert_eq!(la.until(2, 1, &AtomicBool::new(false)).unwrap().points, 2);
    /// assert!(la.until(2, 1, &AtomicBool::new(true)).is_none());
    /// ```
    pub fn until(&self, points: usize, seed: u64, stop: &AtomicBool) -> Option<RepeatedLocal> {
        use rayon::prelude::*;
        let stopped = || stop.load(Ordering::Relaxed);
        let runs: Vec<_> = (self.design(points, seed).par_iter())
            .map(|u| (!stopped()).then(|| self.point(u)))
            .collect::<Option<_>>()?;
        (!stopped()).then(|| self.collect(&runs))
    }
}

impl<M, const N: usize> LocalAnalysis<M, N> {
    /// The parameters analysed.
    ///
    /// ```
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::screening::LocalAnalysis;
    /// use neolung::models::taa::Taa;
    /// let b = vec![("Amus".to_string(), 3.0, 5.0)];
    /// let la = LocalAnalysis::new("baseline", Taa::scenario("baseline").unwrap(), &b, Default::default()).unwrap();
    /// assert_eq!(la.params(), ["Amus"]);
    /// ```
    pub fn params(&self) -> &[String] {
        &self.space.names
    }

    /// `points` Latin-hypercube points of the unit cube, seeded.
    ///
    /// ```
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::screening::LocalAnalysis;
    /// use neolung::models::taa::Taa;
    /// let b = vec![("Amus".to_string(), 3.0, 5.0), ("mrc".to_string(), 0.5, 1.0)];
    /// let la = LocalAnalysis::new("baseline", Taa::scenario("baseline").unwrap(), &b, Default::default()).unwrap();
    /// assert_eq!(la.design(5, 1).len(), 5);
    /// ```
    pub fn design(&self, points: usize, seed: u64) -> Vec<Vec<f64>> {
        crate::gsa::sequence::latin_hypercube(points, self.idx.len(), seed)
    }

    /// The summary of the analyses at every point of the design, in its order.
    ///
    /// ```
    /// use neolung::gsa::PointFailure;
    /// use neolung::models::catalogue::Catalogued;
    /// use neolung::models::screening::LocalAnalysis;
    /// use neolung::models::taa::Taa;
    /// let b = vec![("Amus".to_string(), 3.0, 5.0)];
    /// let la = LocalAnalysis::new("baseline", Taa::scenario("baseline").unwrap(), &b, Default::default()).unwrap();
    /// let r = la.collect(&[Err(PointFailure::new("step size underflow"))]);
    /// assert_eq!((r.points, r.failures.points, r.in_subset[0]), (1, 1, 0));
    /// ```
    pub fn collect(&self, runs: &[Result<Analysis, PointFailure>]) -> RepeatedLocal {
        let ok: Vec<&Analysis> = runs.iter().flatten().collect();
        let d = self.idx.len();
        RepeatedLocal {
            scenario: self.scenario.clone(),
            params: self.space.names.clone(),
            points: runs.len(),
            failures: Failures::count(runs),
            in_subset: (0..d)
                .map(|j| ok.iter().filter(|a| a.subset.contains(&j)).count())
                .collect(),
            numerical_rank: ok.iter().map(|a| a.numerical_rank).collect(),
            ranks: (0..d)
                .map(|j| ok.iter().filter_map(|a| a.rank.get(j).copied()).collect())
                .collect(),
        }
    }
}
