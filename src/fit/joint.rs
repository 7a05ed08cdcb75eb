//! Joint fits over several conditions: one parameter vector, some of its entries shared by every
//! condition and some belonging to one, fitted by the same bounded LM to all the conditions' data
//! at once with the exact Jacobian. Each condition is its own model (its own constants, its own
//! data and observables); the conditions are solved in parallel.
//!
//! The residuals are each condition's, one after the other, each observable of a condition
//! scaled by the max |data| of that observable in that condition (what a single fit does). The
//! joint Jacobian holds each condition's block in the columns its parameters map to and zeros
//! elsewhere. A joint fit of one condition whose columns are its fitted parameters in order is
//! [`fit`](super::fit) exactly: [`fit`](super::fit) is implemented as one.
//!
//! ```
//! # use neolung::doc_models::Decay;
//! use neolung::fit::joint::{Condition, JointSpec, fit_joint};
//! use neolung::fit::{FitSpec, JacobianKind, Observations};
//! // Two experiments on y = y0 e^{−k t}: k shared (2), y0 their own (1 and 3).
//! let t: Vec<f64> = vec![0.25, 0.5, 1.0, 1.5];
//! let data = |y0: f64| Observations { y: vec![t.iter().map(|t| y0 * (-2.0 * t).exp()).collect()], t: t.clone() };
//! let (a, b) = (data(1.0), data(3.0));
//! let conditions = vec![
//!     Condition::new("a", &Decay, &a, vec![(0, 0), (1, 1)]),
//!     Condition::new("b", &Decay, &b, vec![(0, 0), (1, 2)]),
//! ];
//! let base = FitSpec::new(&Decay, &[0], JacobianKind::Ad);
//! let names = vec!["k".to_string(), "y0@a".to_string(), "y0@b".to_string()];
//! let mut spec = JointSpec::new(names, vec![2.5, 1.2, 2.0], &base);
//! spec.upper = vec![4.0, 4.0, 4.0];
//! let r = fit_joint(&conditions, &spec).unwrap();
//! let est: Vec<f64> = r.result.params.iter().map(|p| p.estimate).collect();
//! assert!((est[0] - 2.0).abs() < 1e-3 && (est[1] - 1.0).abs() < 1e-3 && (est[2] - 3.0).abs() < 1e-3);
//! assert_eq!(r.conditions[1].residuals, 4);
//! ```

// Indices: every column index is checked against the joint width in `check`, every position
// against the condition's model in the single fit's check, and row offsets are sums of the
// blocks' own lengths.
#![allow(clippy::indexing_slicing)]

use super::baseline::Term;
use super::lm::{self, Block, Blocks, Jacobian, Problem};
use super::uncertainty::{self, Uncertainty};
use super::{Estimation, LmVariant, check};
use super::{FitError, FitResult, FitSpec, FittedParam, JacobianKind, ModelProblem, Observations};
use crate::model::ParametricModel;
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use serde::Serialize;
use std::time::Instant;

/// One condition of a joint fit.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::Observations;
/// use neolung::fit::joint::Condition;
/// let data = Observations { t: vec![0.5], y: vec![vec![0.4]] };
/// let c = Condition::new("rest", &Decay, &data, vec![(0, 0)]);
/// assert_eq!((c.id.as_str(), c.fixed.len()), ("rest", 0));
/// ```
#[derive(Debug)]
pub struct Condition<'a, Mo> {
    /// Its name in outputs (`NAME@ID` for its own parameters).
    pub id: String,
    /// Its model (its constants: scenario, overrides, breathing).
    pub model: &'a Mo,
    /// Its data, one series per observable of `model`.
    pub data: &'a Observations,
    /// Its fitted parameters: (position in the model's parameter vector, column of the joint
    /// parameter vector).
    pub fitted: Vec<(usize, usize)>,
    /// Parameters of this condition held at other values than its model's: (position, value).
    pub fixed: Vec<(usize, f64)>,
    /// Baseline terms of its data ([`baseline`](super::baseline)), each with its column of the
    /// joint parameter vector.
    pub baseline: Vec<(Term, usize)>,
    /// Baseline terms held at a value.
    pub held_baseline: Vec<(Term, f64)>,
}

impl<Mo> Clone for Condition<'_, Mo> {
    fn clone(&self) -> Self {
        Condition {
            id: self.id.clone(),
            model: self.model,
            data: self.data,
            fitted: self.fitted.clone(),
            fixed: self.fixed.clone(),
            baseline: self.baseline.clone(),
            held_baseline: self.held_baseline.clone(),
        }
    }
}

impl<'a, Mo> Condition<'a, Mo> {
    /// A condition fitting `fitted` (position, column) of `model` to `data`.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::fit::Observations;
    /// use neolung::fit::joint::Condition;
    /// let data = Observations { t: vec![0.5], y: vec![vec![0.4]] };
    /// assert_eq!(Condition::new("c", &Decay, &data, vec![(1, 0)]).fitted, [(1, 0)]);
    /// ```
    pub fn new(
        id: &str,
        model: &'a Mo,
        data: &'a Observations,
        fitted: Vec<(usize, usize)>,
    ) -> Self {
        Condition {
            id: id.to_string(),
            model,
            data,
            fitted,
            fixed: Vec::new(),
            baseline: Vec::new(),
            held_baseline: Vec::new(),
        }
    }

    /// The unnamed condition of a single fit: its columns `spec`'s, in order.
    pub(crate) fn of_single(model: &'a Mo, spec: &FitSpec, data: &'a Observations) -> Self {
        let first = spec.fitted.len();
        Condition {
            fixed: spec.fixed.clone(),
            baseline: spec.baseline.iter().cloned().zip(first..).collect(),
            held_baseline: spec.held_baseline.clone(),
            ..Condition::new(
                "",
                model,
                data,
                spec.fitted.iter().copied().zip(0..).collect(),
            )
        }
    }

    /// Every column this condition uses: its parameters', then its baseline terms'.
    fn columns(&self) -> impl Iterator<Item = usize> + '_ {
        let baseline = self.baseline.iter().map(|(_, c)| *c);
        self.fitted.iter().map(|&(_, c)| c).chain(baseline)
    }
}

/// The joint parameter vector and how it is fitted.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::joint::JointSpec;
/// use neolung::fit::{FitSpec, JacobianKind};
/// let base = FitSpec::new(&Decay, &[0], JacobianKind::Fd);
/// let s = JointSpec::new(vec!["k".into(), "y0@a".into()], vec![2.0, 1.0], &base);
/// assert_eq!((s.lower.clone(), s.upper.clone()), (vec![1.0, 0.5], vec![4.0, 2.0]));
/// assert_eq!(s.jacobian, JacobianKind::Fd);
/// ```
#[derive(Clone, Debug)]
pub struct JointSpec {
    /// Each column's name.
    pub names: Vec<String>,
    /// How the columns are estimated (as a single fit's).
    pub estimation: Estimation,
}

// As a single fit's specification, read through to the estimation (`spec.start`).
impl std::ops::Deref for JointSpec {
    type Target = Estimation;

    fn deref(&self) -> &Estimation {
        &self.estimation
    }
}

impl std::ops::DerefMut for JointSpec {
    fn deref_mut(&mut self) -> &mut Estimation {
        &mut self.estimation
    }
}

impl JointSpec {
    /// Columns `names` starting at `start` (the paper's bounds 0.5× … 2×, truth = start, unknown),
    /// with the Jacobian, integrator and LM settings of `like`.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::fit::joint::JointSpec;
    /// use neolung::fit::{FitSpec, JacobianKind};
    /// let base = FitSpec::new(&Decay, &[0], JacobianKind::Ad);
    /// let s = JointSpec::new(vec!["k".into()], vec![-1.0], &base);
    /// assert_eq!((s.lower[0], s.upper[0], s.truth_known), (-2.0, -0.5, false));
    /// ```
    pub fn new(names: Vec<String>, start: Vec<f64>, like: &FitSpec) -> JointSpec {
        let mut estimation = Estimation {
            truth: start.clone(),
            start,
            truth_known: false,
            ..like.estimation.clone()
        };
        estimation.set_bounds_from_start();
        JointSpec { names, estimation }
    }

    /// The one-condition joint specification of a single fit: columns = `spec.fitted` in order.
    fn of_single(names: Vec<String>, spec: &FitSpec) -> JointSpec {
        JointSpec {
            names,
            estimation: spec.estimation.clone(),
        }
    }

    /// The single fit's specification of `condition`: its fitted positions at the columns' start
    /// values and bounds.
    pub(crate) fn local<Mo>(&self, condition: &Condition<'_, Mo>) -> FitSpec {
        let pick = |v: &[f64]| -> Vec<f64> {
            (condition.columns())
                .map(|c| v.get(c).copied().unwrap_or(f64::NAN))
                .collect()
        };
        FitSpec {
            fitted: condition.fitted.iter().map(|&(p, _)| p).collect(),
            fixed: condition.fixed.clone(),
            baseline: condition.baseline.iter().map(|(t, _)| t.clone()).collect(),
            held_baseline: condition.held_baseline.clone(),
            estimation: Estimation {
                start: pick(&self.start),
                lower: pick(&self.lower),
                upper: pick(&self.upper),
                truth: pick(&self.truth),
                ..self.estimation.clone()
            },
        }
    }

    /// The specification without column `k` (what a profile re-fits).
    pub(crate) fn without(&self, k: usize) -> JointSpec {
        let drop = |v: &[f64]| super::profile::without(v, k);
        JointSpec {
            names: super::profile::without(&self.names, k),
            estimation: Estimation {
                start: drop(&self.start),
                lower: drop(&self.lower),
                upper: drop(&self.upper),
                truth: drop(&self.truth),
                ..self.estimation.clone()
            },
        }
    }
}

/// The conditions with column `k` held at `value` and the later columns moved one down.
pub(crate) fn conditions_without<'a, Mo>(
    conditions: &[Condition<'a, Mo>],
    k: usize,
    value: f64,
) -> Vec<Condition<'a, Mo>> {
    (conditions.iter())
        .map(|c| {
            let mut fixed = c.fixed.clone();
            let mut fitted = Vec::with_capacity(c.fitted.len());
            for &(position, column) in &c.fitted {
                match column.cmp(&k) {
                    std::cmp::Ordering::Less => fitted.push((position, column)),
                    std::cmp::Ordering::Greater => fitted.push((position, column - 1)),
                    std::cmp::Ordering::Equal => {
                        fixed.retain(|&(i, _)| i != position);
                        fixed.push((position, value));
                    }
                }
            }
            let (baseline, held_baseline) = baseline_without(c, k, value);
            Condition {
                id: c.id.clone(),
                model: c.model,
                data: c.data,
                fitted,
                fixed,
                baseline,
                held_baseline,
            }
        })
        .collect()
}

/// A condition's baseline terms: those fitted with their columns, and those held at a value.
type Baselines = (Vec<(Term, usize)>, Vec<(Term, f64)>);

/// A condition's baseline terms with column `k` held at `value` and the later columns moved
/// one down.
fn baseline_without<Mo>(c: &Condition<'_, Mo>, k: usize, value: f64) -> Baselines {
    let mut held = c.held_baseline.clone();
    let mut fitted = Vec::with_capacity(c.baseline.len());
    for (term, column) in &c.baseline {
        match column.cmp(&k) {
            std::cmp::Ordering::Less => fitted.push((term.clone(), *column)),
            std::cmp::Ordering::Greater => fitted.push((term.clone(), column - 1)),
            std::cmp::Ordering::Equal => held.push((term.clone(), value)),
        }
    }
    (fitted, held)
}

/// How well one condition is fitted.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::joint::{Condition, JointSpec, fit_joint};
/// use neolung::fit::{FitSpec, JacobianKind, Observations};
/// let t: Vec<f64> = vec![0.25, 0.5, 1.0];
/// let data = Observations { y: vec![t.iter().map(|t| (-2.0 * t).exp()).collect()], t };
/// let c = vec![Condition::new("only", &Decay, &data, vec![(0, 0)])];
/// let spec = JointSpec::new(vec!["k".into()], vec![2.5], &FitSpec::new(&Decay, &[0], JacobianKind::Ad));
/// let fit = &fit_joint(&c, &spec).unwrap().conditions[0];
/// assert!(fit.cost < 1e-10 && fit.residual_sd < 1e-5); // exact data, up to the integrator's error
/// assert_eq!((fit.id.as_str(), fit.samples, fit.residuals), ("only", 3, 3));
/// ```
#[derive(Clone, Debug, Serialize)]
pub struct ConditionFit {
    /// The condition.
    pub id: String,
    /// Its part of the cost, Σ r² over its residuals.
    pub cost: f64,
    /// Its samples.
    pub samples: usize,
    /// Its residuals (samples × observables).
    pub residuals: usize,
    /// √(cost / residuals): the SD of its scaled misfit (relative to each observable's max |data|).
    pub residual_sd: f64,
    /// The same for each of its observables, by name.
    pub residual_sd_by_observable: std::collections::BTreeMap<String, f64>,
}

/// A joint fit: the result over the joint parameter vector, and each condition's part.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::joint::{Condition, JointSpec, fit_joint};
/// use neolung::fit::{FitSpec, JacobianKind, Observations};
/// let t: Vec<f64> = vec![0.25, 0.5, 1.0];
/// let data = Observations { y: vec![t.iter().map(|t| (-2.0 * t).exp()).collect()], t };
/// let c = vec![Condition::new("a", &Decay, &data, vec![(0, 0)])];
/// let spec = JointSpec::new(vec!["k".into()], vec![2.5], &FitSpec::new(&Decay, &[0], JacobianKind::Ad));
/// let fit = fit_joint(&c, &spec).unwrap();
/// assert_eq!((fit.result.params.len(), fit.conditions.len()), (1, 1));
/// ```
#[derive(Clone, Debug)]
pub struct JointFit {
    /// Estimates, uncertainty, convergence, over all conditions.
    pub result: FitResult,
    /// Each condition's cost and residual SD, in the order given.
    pub conditions: Vec<ConditionFit>,
}

/// One condition as part of the joint least-squares problem.
struct Part<'a, Mo, const N: usize> {
    problem: ModelProblem<'a, Mo, N>,
    columns: Vec<usize>,
    id: String,
}

impl<Mo, const N: usize> Part<'_, Mo, N> {
    fn local(&self, x: &[f64]) -> Vec<f64> {
        (self.columns.iter())
            .map(|&c| x.get(c).copied().unwrap_or(f64::NAN))
            .collect()
    }

    /// Whether this part's columns are the joint vector itself, in order.
    fn is_whole(&self, width: usize) -> bool {
        self.columns.len() == width && self.columns.iter().enumerate().all(|(i, &c)| i == c)
    }

    fn named(&self, e: FitError) -> FitError {
        match self.id.is_empty() {
            true => e,
            false => FitError::Condition {
                id: self.id.clone(),
                source: Box::new(e),
            },
        }
    }
}

struct JointProblem<'a, Mo, const N: usize> {
    parts: Vec<Part<'a, Mo, N>>,
    width: usize,
}

impl<Mo: ParametricModel<N>, const N: usize> JointProblem<'_, Mo, N> {
    /// Runs `f` on every part, in parallel when there are several.
    fn each<T: Send>(
        &mut self,
        f: impl Fn(&mut Part<'_, Mo, N>) -> Result<T, FitError> + Sync + Send,
    ) -> Result<Vec<T>, FitError> {
        match self.parts.len() {
            1 => self.parts.iter_mut().map(f).collect(),
            _ => self.parts.par_iter_mut().with_max_len(1).map(f).collect(),
        }
    }

    fn rhs_evals(&self) -> usize {
        self.parts.iter().map(|p| p.problem.rhs_evals).sum()
    }

    /// The parts' row counts.
    fn rows(&self) -> Vec<usize> {
        (self.parts.iter())
            .map(|p| p.problem.data.t.len() * p.problem.scales.len())
            .collect()
    }

    fn stack(mut blocks: Vec<DVector<f64>>) -> DVector<f64> {
        if blocks.len() == 1
            && let Some(only) = blocks.pop()
        {
            return only;
        }
        let all: Vec<f64> = blocks.iter().flat_map(|b| b.iter().copied()).collect();
        DVector::from_vec(all)
    }

    /// The joint Jacobian from the parts': dense where every part's is (and one part's own
    /// where it is the whole), else in blocks; blocks too small to gain from them made dense.
    fn jacobian_of(&self, parts: Vec<Jacobian>) -> Jacobian {
        let whole = self.parts.len() == 1 && self.parts.iter().all(|p| p.is_whole(self.width));
        let mut parts = parts;
        if whole && let Some(only) = parts.pop() {
            return only.dense_unless_tall();
        }
        if parts.iter().all(|j| matches!(j, Jacobian::Dense(_))) {
            let dense = parts.into_iter().map(Jacobian::into_dense).collect();
            return Jacobian::Dense(self.dense_of(dense));
        }
        let (mut blocks, mut row) = (Vec::new(), 0);
        for (part, j) in self.parts.iter().zip(parts) {
            let nrows = j.shape().0;
            let global = |c: usize| part.columns.get(c).copied().unwrap_or(usize::MAX);
            let local = match j {
                Jacobian::Dense(m) => {
                    let columns = (0..m.ncols()).collect();
                    vec![Block {
                        row: 0,
                        columns,
                        values: m,
                    }]
                }
                Jacobian::Blocks(b) => b.into_blocks(),
            };
            blocks.extend(local.into_iter().map(|b| Block {
                row: b.row + row,
                columns: b.columns.iter().map(|&c| global(c)).collect(),
                values: b.values,
            }));
            row += nrows;
        }
        // Every block lies in its part's rows and maps to the joint columns (checked when the
        // problem was made), so this is always some.
        match Blocks::new(row, self.width, blocks) {
            Some(b) => Jacobian::Blocks(b).dense_unless_tall(),
            None => Jacobian::Dense(DMatrix::from_element(row, self.width, f64::NAN)),
        }
    }

    fn dense_of(&self, blocks: Vec<DMatrix<f64>>) -> DMatrix<f64> {
        let n: usize = blocks.iter().map(|b| b.nrows()).sum();
        let mut j = DMatrix::zeros(n, self.width);
        let mut row = 0;
        for (part, b) in self.parts.iter().zip(&blocks) {
            for (local, &column) in part.columns.iter().enumerate() {
                // Added, not copied: two parameters of one condition tied to one column
                // contribute both (the chain rule).
                let mut target = j.view_mut((row, column), (b.nrows(), 1));
                target += b.column(local);
            }
            row += b.nrows();
        }
        j
    }
}

impl<Mo: ParametricModel<N>, const N: usize> Problem for JointProblem<'_, Mo, N> {
    type Error = FitError;

    fn residuals(&mut self, x: &[f64]) -> Result<DVector<f64>, FitError> {
        let blocks = self.each(|p| {
            let local = p.local(x);
            p.problem.residuals(&local).map_err(|e| p.named(e))
        })?;
        Ok(Self::stack(blocks))
    }

    fn jacobian(&mut self, x: &[f64]) -> Result<(DVector<f64>, DMatrix<f64>), FitError> {
        let (r, j) = self.structured_jacobian(x)?;
        Ok((r, j.into_dense()))
    }

    fn structured_jacobian(&mut self, x: &[f64]) -> Result<(DVector<f64>, Jacobian), FitError> {
        let blocks = self.each(|p| {
            let local = p.local(x);
            p.problem
                .structured_jacobian(&local)
                .map_err(|e| p.named(e))
        })?;
        let (r, j): (Vec<_>, Vec<_>) = blocks.into_iter().unzip();
        Ok((Self::stack(r), self.jacobian_of(j)))
    }

    fn loss_scales(&self) -> Option<DVector<f64>> {
        let blocks = (self.parts.iter())
            .map(|p| p.problem.loss_scales())
            .collect::<Option<Vec<_>>>()?;
        Some(Self::stack(blocks))
    }
}

/// Checks the joint specification against its conditions.
fn check_joint<Mo: ParametricModel<N>, const N: usize>(
    conditions: &[Condition<'_, Mo>],
    spec: &JointSpec,
) -> Result<(), FitError> {
    let p = spec.names.len();
    if p == 0 {
        return Err(FitError::Invalid("no parameters to fit".into()));
    }
    super::check_loss(spec)?;
    if conditions.is_empty() {
        return Err(FitError::Invalid("a joint fit needs a condition".into()));
    }
    for (what, len) in [
        ("start", spec.start.len()),
        ("lower", spec.lower.len()),
        ("upper", spec.upper.len()),
        ("truth", spec.truth.len()),
    ] {
        if len != p {
            return Err(FitError::Invalid(format!(
                "{len} {what} values for {p} fitted parameters"
            )));
        }
    }
    for (i, c) in conditions.iter().enumerate() {
        if conditions.iter().skip(i + 1).any(|d| d.id == c.id) {
            return Err(FitError::Invalid(format!(
                "condition id '{}' is used twice",
                c.id
            )));
        }
        if let Some(col) = c.columns().find(|&col| col >= p) {
            return Err(FitError::Invalid(format!(
                "condition {} maps a parameter to column {col} of {p}",
                c.id
            )));
        }
        let local = spec.local(c);
        check(c.model, &local, c.data).map_err(|e| match local.fitted.is_empty() {
            true => e,
            false => FitError::Condition {
                id: c.id.clone(),
                source: Box::new(e),
            },
        })?;
    }
    if let Some(unused) =
        (0..p).find(|&k| !conditions.iter().any(|c| c.columns().any(|col| col == k)))
    {
        return Err(FitError::Invalid(format!(
            "{} is fitted by no condition",
            spec.names[unused]
        )));
    }
    Ok(())
}

/// Fits the joint parameter vector of `spec` to every condition's data with the bounded LM.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::joint::{Condition, JointSpec, fit_joint};
/// use neolung::fit::{FitError, FitSpec, JacobianKind, Observations};
/// let t: Vec<f64> = vec![0.25, 0.5];
/// let data = Observations { y: vec![t.iter().map(|t| (-2.0 * t).exp()).collect()], t };
/// let base = FitSpec::new(&Decay, &[0], JacobianKind::Ad);
/// let spec = JointSpec::new(vec!["k".into()], vec![2.5], &base);
/// // The same id twice is refused.
/// let twice = vec![Condition::new("a", &Decay, &data, vec![(0, 0)]); 2];
/// assert!(matches!(fit_joint(&twice, &spec), Err(FitError::Invalid(_))));
/// // Two parameters tied to one column: y = θ e^{−θ t}, observed at θ = 2.
/// let t: Vec<f64> = vec![0.25, 0.5, 1.0];
/// let tied = Observations { y: vec![t.iter().map(|t| 2.0 * (-2.0 * t).exp()).collect()], t };
/// let c = vec![Condition::new("tied", &Decay, &tied, vec![(0, 0), (1, 0)])];
/// let spec = JointSpec::new(vec!["theta".into()], vec![2.5], &base);
/// assert!((fit_joint(&c, &spec).unwrap().result.params[0].estimate - 2.0).abs() < 1e-3);
/// ```
pub fn fit_joint<Mo: ParametricModel<N>, const N: usize>(
    conditions: &[Condition<'_, Mo>],
    spec: &JointSpec,
) -> Result<JointFit, FitError> {
    let start = Instant::now();
    check_joint(conditions, spec)?;
    let locals: Vec<FitSpec> = conditions.iter().map(|c| spec.local(c)).collect();
    let mut problem = joint_problem(conditions, &locals, spec.names.len())?;
    let r = minimize(&mut problem, spec)?;
    let wald =
        wald_at(&mut problem, spec, &r)?.unwrap_or_else(|| Uncertainty::unknown(spec.names.len()));
    let condition_fits = condition_fits(&problem, &r.residuals);
    let result = assemble(spec, r, wald, problem.rhs_evals(), start);
    Ok(JointFit {
        result,
        conditions: condition_fits,
    })
}

/// The single fit of [`fit`](super::fit): one condition, columns = `spec.fitted`.
pub(super) fn fit_single<Mo: ParametricModel<N>, const N: usize>(
    model: &Mo,
    spec: &FitSpec,
    data: &Observations,
) -> Result<FitResult, FitError> {
    let start = Instant::now();
    check(model, spec, data)?;
    let names = model.parameter_names();
    let names: Vec<String> = (spec.fitted.iter())
        .map(|&i| names.get(i).cloned().unwrap_or_default())
        .chain(spec.baseline.iter().map(|t| t.name.clone()))
        .collect();
    let joint = JointSpec::of_single(names, spec);
    let condition = Condition::of_single(model, spec, data);
    let locals = [spec.clone()];
    let mut problem = joint_problem(std::slice::from_ref(&condition), &locals, spec.columns())?;
    let r = minimize(&mut problem, &joint)?;
    let wald = wald_at(&mut problem, &joint, &r)?
        .unwrap_or_else(|| Uncertainty::unknown(joint.names.len()));
    Ok(assemble(&joint, r, wald, problem.rhs_evals(), start))
}

fn joint_problem<'a, Mo: ParametricModel<N>, const N: usize>(
    conditions: &[Condition<'a, Mo>],
    locals: &'a [FitSpec],
    width: usize,
) -> Result<JointProblem<'a, Mo, N>, FitError> {
    let parts = (conditions.iter().zip(locals))
        .map(|(c, local)| {
            Ok(Part {
                problem: ModelProblem::new(c.model, local, c.data)?,
                columns: c.columns().collect(),
                id: c.id.clone(),
            })
        })
        .collect::<Result<Vec<_>, FitError>>()?;
    Ok(JointProblem { parts, width })
}

fn minimize<Mo: ParametricModel<N>, const N: usize>(
    problem: &mut JointProblem<'_, Mo, N>,
    spec: &JointSpec,
) -> Result<lm::LmResult, FitError> {
    let minimize = match spec.lm_variant {
        LmVariant::Paper => lm::minimize::<JointProblem<'_, Mo, N>>,
        LmVariant::Scaled => lm::minimize_scaled::<JointProblem<'_, Mo, N>>,
    };
    Ok(minimize(
        problem,
        &spec.start,
        &spec.lower,
        &spec.upper,
        &spec.lm,
    )?)
}

/// The Wald uncertainty at the LM's estimate, from the exact Jacobian there: the LM's own for an
/// AD fit, one dual solve per condition for an FD fit; none after a model failure.
fn wald_at<Mo: ParametricModel<N>, const N: usize>(
    problem: &mut JointProblem<'_, Mo, N>,
    spec: &JointSpec,
    r: &lm::LmResult,
) -> Result<Option<Uncertainty>, FitError> {
    if matches!(r.status, lm::Status::ModelFailure(_)) || r.jacobian.is_empty() {
        return Ok(None);
    }
    let exact;
    let (res, j) = match spec.jacobian {
        JacobianKind::Ad => (&r.residuals, &r.jacobian),
        JacobianKind::Fd => {
            let blocks = problem.each(|p| {
                let local = p.local(&r.x);
                (p.problem)
                    .residuals_and_jacobian(&local, JacobianKind::Ad)
                    .map_err(|e| p.named(e))
            })?;
            let (rs, js): (Vec<_>, Vec<_>) = blocks.into_iter().unzip();
            exact = (JointProblem::<Mo, N>::stack(rs), problem.jacobian_of(js));
            (&exact.0, &exact.1)
        }
    };
    // Under a robust loss, the covariance of the scaled problem (see `Robust::for_wald`).
    let robust = lm::Robust::new(problem, spec.lm.loss).for_wald(res, j);
    let (res, j) = robust.as_ref().map_or((res, j), |(r, j)| (r, j));
    let u = uncertainty::wald_of(j, res, &r.x, &spec.names, &spec.lower, &spec.upper);
    Ok(Some(u))
}

/// Each condition's part of the final residuals.
fn condition_fits<Mo: ParametricModel<N>, const N: usize>(
    problem: &JointProblem<'_, Mo, N>,
    residuals: &DVector<f64>,
) -> Vec<ConditionFit> {
    let mut row = 0;
    let rows = problem.rows();
    (problem.parts.iter().zip(rows))
        .map(|(part, n)| {
            let block = (row + n <= residuals.len()).then(|| residuals.rows(row, n));
            row += n;
            let samples = part.problem.data.t.len();
            let sd =
                |v: &[f64]| (v.iter().map(|r| r * r).sum::<f64>() / v.len().max(1) as f64).sqrt();
            let all: Vec<f64> = block
                .map(|b| b.iter().copied().collect())
                .unwrap_or_default();
            let names = part.problem.model.observable_names();
            let by_observable = (names.into_iter().enumerate())
                .map(|(k, name)| {
                    let s = all.get(k * samples..(k + 1) * samples).map_or(f64::NAN, sd);
                    (name, s)
                })
                .collect();
            let cost = all.iter().map(|r| r * r).sum::<f64>();
            ConditionFit {
                id: part.id.clone(),
                cost: if all.is_empty() { f64::NAN } else { cost },
                samples,
                residuals: n,
                residual_sd: if all.is_empty() { f64::NAN } else { sd(&all) },
                residual_sd_by_observable: by_observable,
            }
        })
        .collect()
}

/// The fit's result from the LM's and the uncertainty.
fn assemble(
    spec: &JointSpec,
    r: lm::LmResult,
    wald: Uncertainty,
    rhs_evals: usize,
    start: Instant,
) -> FitResult {
    let at = |v: &[f64], k: usize| v.get(k).copied().unwrap_or(f64::NAN);
    let params = (spec.names.iter().enumerate())
        .map(|(k, name)| FittedParam {
            name: name.clone(),
            start: at(&spec.start, k),
            estimate: at(&r.x, k),
            lower: at(&spec.lower, k),
            upper: at(&spec.upper, k),
            truth: spec.truth_known.then(|| at(&spec.truth, k)),
            std_error: at(&wald.std_error, k),
            ci_low: at(&wald.ci_low, k),
            ci_high: at(&wald.ci_high, k),
        })
        .collect();
    FitResult {
        params,
        converged: r.status.converged(),
        status: r.status,
        iterations: r.iterations,
        cost: r.cost,
        gradient_norm: r.gradient_norm,
        history: r.history,
        sigma: wald.sigma,
        dof: wald.dof,
        correlation: wald.correlation,
        condition_number: wald.condition_number,
        warnings: wald.warnings,
        rhs_evals,
        wall_seconds: start.elapsed().as_secs_f64(),
    }
}

/// The cost rᵀr over all conditions with the columns at `x` (none: every condition at its
/// model's values and fixed parameters).
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::joint::{Condition, JointSpec, joint_cost};
/// use neolung::fit::{FitSpec, JacobianKind, Observations};
/// let t: Vec<f64> = vec![0.5, 1.0];
/// let data = Observations { y: vec![t.iter().map(|t| (-2.0 * t).exp()).collect()], t };
/// let c = vec![Condition::new("a", &Decay, &data, vec![(0, 0)])];
/// let spec = JointSpec::new(vec!["k".into()], vec![2.0], &FitSpec::new(&Decay, &[0], JacobianKind::Ad));
/// assert!(joint_cost(&c, &spec, &[2.0]).unwrap() < 1e-12);
/// assert!(joint_cost(&c, &spec, &[3.0]).unwrap() > 1e-3);
/// ```
pub fn joint_cost<Mo: ParametricModel<N>, const N: usize>(
    conditions: &[Condition<'_, Mo>],
    spec: &JointSpec,
    x: &[f64],
) -> Result<f64, FitError> {
    let locals: Vec<FitSpec> = conditions.iter().map(|c| spec.local(c)).collect();
    let mut problem = joint_problem(conditions, &locals, spec.names.len())?;
    let costs = problem.each(|p| {
        let local = p.local(x);
        (p.problem.real_residuals(&local))
            .map(|r| r.norm_squared())
            .map_err(|e| p.named(e))
    })?;
    Ok(costs.iter().sum())
}
