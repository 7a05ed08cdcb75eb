//! Optimal-design criteria from the Fisher information of candidate experiments, before data
//! exist. An experiment's rows are its scaled relative sensitivities divided by the noise level:
//! with measurement SD = noise × max |y| of each output over its window and parameters in ln μ,
//! F = Σ_c S_cᵀ S_c / noise², S_c = μ ∂y/∂μ / max |y|. Several experiments (conditions) add
//! their information, each in the columns of its parameters; a prior Fisher matrix (experiments
//! already done) adds too.
//!
//! The criteria come from the singular values s_i and right singular vectors of the stacked
//! rows (F = V diag(s²) Vᵀ, without squaring the condition number by forming F): relative SEs
//! √diag F⁻¹, D (ln det F), A (tr F⁻¹), E (λ_min) and modified E (λ_max/λ_min). A design whose
//! information is singular (λ_min/λ_max below [`SINGULAR`]) is reported as not identifiable with
//! its null direction, never with infinite or NaN criteria.
//!
//! ```
//! use nalgebra::DMatrix;
//! use neolung::ident::design::{Block, evaluate};
//! // Two parameters, each measured once with unit information: F = I.
//! let b = Block { rows: DMatrix::identity(2, 2), columns: vec![0, 1] };
//! let c = evaluate(&[b], &["a".into(), "b".into()], None).unwrap();
//! assert!(c.identifiable && c.log_det.unwrap().abs() < 1e-12);
//! assert_eq!(c.relative_se, vec![Some(1.0), Some(1.0)]);
//! ```

// Indices: the blocks' columns are checked against the width; every matrix here is built with
// the width or the block's own sizes.
#![allow(clippy::indexing_slicing)]

use crate::sens::Sensitivities;
use nalgebra::DMatrix;
use serde::Serialize;

/// λ_min/λ_max below this is a singular design (κ(F) above 1e14: F⁻¹ is not meaningful).
///
/// ```
/// assert!(neolung::ident::design::SINGULAR < 1e-13);
/// ```
pub const SINGULAR: f64 = 1e-14;

/// One experiment's rows of information in the columns of its parameters.
///
/// ```
/// use nalgebra::DMatrix;
/// use neolung::ident::design::Block;
/// let b = Block { rows: DMatrix::zeros(10, 2), columns: vec![0, 3] };
/// assert_eq!(b.rows.ncols(), b.columns.len());
/// ```
#[derive(Clone, Debug)]
pub struct Block {
    /// Rows (scaled sensitivities / noise), one column per entry of `columns`.
    pub rows: DMatrix<f64>,
    /// The design's column of each.
    pub columns: Vec<usize>,
}

/// A design that cannot be evaluated.
///
/// ```
/// use nalgebra::DMatrix;
/// use neolung::ident::design::{Block, DesignError, evaluate};
/// let b = Block { rows: DMatrix::identity(2, 2), columns: vec![0, 5] };
/// assert!(matches!(evaluate(&[b], &["a".into(), "b".into()], None), Err(DesignError::Invalid(_))));
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DesignError {
    /// Inconsistent input.
    #[error("{0}")]
    Invalid(String),
    /// The singular value decomposition failed.
    #[error("the singular value decomposition of the design's information failed")]
    Svd,
}

/// The scaled relative sensitivities of `observables` (indices into the model's) divided by
/// `noise`: rows observable after observable, each sample's μ ∂y/∂μ / max |y| over the samples.
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::ident::design::scaled_rows;
/// use neolung::model::ParametricModel;
/// use neolung::sens::ad;
/// let t = [0.5, 1.0];
/// let s = ad::sensitivities_at(&Decay, &Decay.parameter_values(), &[0, 1], &t, &Default::default()).unwrap();
/// let rows = scaled_rows(&s, &[0], 0.1).unwrap();
/// // y = e^{−2t}: ∂ ln y/∂ ln y0 = 1, scaled by max y = e^{−1} and the noise.
/// assert!((rows[(1, 1)] - (-2.0f64).exp() / (-1.0f64).exp() / 0.1).abs() < 1e-6);
/// ```
pub fn scaled_rows(
    s: &Sensitivities,
    observables: &[usize],
    noise: f64,
) -> Result<DMatrix<f64>, DesignError> {
    if !(noise.is_finite() && noise > 0.0) {
        return Err(DesignError::Invalid(format!(
            "noise level {noise} must be > 0"
        )));
    }
    let n = s.t.len();
    let p = s.d.first().and_then(|d| d.first()).map_or(0, |r| r.len());
    let mut rows = DMatrix::zeros(n * observables.len(), p);
    for (b, &k) in observables.iter().enumerate() {
        let (Some(y), Some(d)) = (s.y.get(k), s.d.get(k)) else {
            return Err(DesignError::Invalid(format!(
                "observable {k} is not one of the {}",
                s.y.len()
            )));
        };
        let scale = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if scale <= 0.0 {
            return Err(DesignError::Invalid(format!(
                "observable {k} is zero on the whole window: its relative noise is undefined"
            )));
        }
        for (i, row) in d.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                rows[(b * n + i, j)] = v / (scale * noise);
            }
        }
    }
    Ok(rows)
}

/// The pair of parameters most correlated in F⁻¹.
///
/// ```
/// use neolung::ident::design::Correlation;
/// let c = Correlation { pair: ["a".into(), "b".into()], value: -0.9 };
/// assert_eq!(c.pair[1], "b");
/// ```
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Correlation {
    /// The two parameters.
    pub pair: [String; 2],
    /// Their correlation.
    pub value: f64,
}

/// A design's criteria.
///
/// ```
/// use nalgebra::DMatrix;
/// use neolung::ident::design::{Block, evaluate};
/// // Two parameters only ever seen together: singular.
/// let rows = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 2.0, 2.0]);
/// let c = evaluate(&[Block { rows, columns: vec![0, 1] }], &["a".into(), "b".into()], None).unwrap();
/// assert!(!c.identifiable && c.log_det.is_none() && c.relative_se == vec![None, None]);
/// let d = c.null_direction.unwrap();
/// assert!((d[0] + d[1]).abs() < 1e-12); // a − b is what the design cannot see
/// ```
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Criteria {
    /// Whether F is nonsingular (λ_min/λ_max ≥ [`SINGULAR`]).
    pub identifiable: bool,
    /// √diag F⁻¹ per column (relative SE, a fraction); `None` where singular.
    pub relative_se: Vec<Option<f64>>,
    /// ln det F (D-criterion); `None` where singular.
    pub log_det: Option<f64>,
    /// tr F⁻¹ (A-criterion: Σ relative variances); `None` where singular.
    pub a_criterion: Option<f64>,
    /// λ_min(F) (E-criterion).
    pub e_criterion: f64,
    /// λ_max/λ_min (modified E); `None` where singular.
    pub condition_number: Option<f64>,
    /// The most correlated pair; `None` where singular or with one parameter.
    pub max_correlation: Option<Correlation>,
    /// Where singular: the unit direction (in ln μ) of least information, by column.
    pub null_direction: Option<Vec<f64>>,
    /// F itself, columns × columns.
    pub fisher: Vec<Vec<f64>>,
}

/// The criteria of the information in `blocks` (plus `prior`, a Fisher matrix in the same
/// columns) over columns `names`.
///
/// ```
/// use nalgebra::DMatrix;
/// use neolung::ident::design::{Block, evaluate};
/// let rows = DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 0.0, 0.5]);
/// let c = evaluate(&[Block { rows, columns: vec![0, 1] }], &["a".into(), "b".into()], None).unwrap();
/// assert!((c.relative_se[0].unwrap() - 0.5).abs() < 1e-12 && (c.relative_se[1].unwrap() - 2.0).abs() < 1e-12);
/// assert!((c.e_criterion - 0.25).abs() < 1e-12 && (c.condition_number.unwrap() - 16.0).abs() < 1e-9);
/// // A prior adds its information.
/// let prior = DMatrix::from_diagonal_element(2, 2, 0.75);
/// let b = Block { rows: DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 0.0, 0.5]), columns: vec![0, 1] };
/// let p = evaluate(&[b], &["a".into(), "b".into()], Some(&prior)).unwrap();
/// assert!((p.relative_se[1].unwrap() - 1.0).abs() < 1e-12); // 0.25 + 0.75 = 1
/// ```
pub fn evaluate(
    blocks: &[Block],
    names: &[String],
    prior: Option<&DMatrix<f64>>,
) -> Result<Criteria, DesignError> {
    let width = names.len();
    if width == 0 {
        return Err(DesignError::Invalid("a design needs a parameter".into()));
    }
    let a = stacked(blocks, width, prior)?;
    let (values, v) = crate::linalg::values_and_v(&a).ok_or(DesignError::Svd)?;
    let smax = values.first().copied().unwrap_or(0.0);
    let smin = values.get(width - 1).copied().unwrap_or(0.0);
    let fisher = a.transpose() * &a;
    let fisher_rows = (0..width)
        .map(|i| (0..width).map(|j| fisher[(i, j)]).collect())
        .collect();
    let identifiable = values.len() >= width && smax > 0.0 && (smin / smax).powi(2) >= SINGULAR;
    if !identifiable {
        // V may hold fewer columns than parameters (fewer rows than parameters): the null
        // direction from F's own eigenvectors.
        let eig = fisher.clone().symmetric_eigen();
        let k = (0..width)
            .min_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]))
            .unwrap_or(0);
        let null: Vec<f64> = (0..width).map(|i| eig.eigenvectors[(i, k)]).collect();
        return Ok(Criteria {
            identifiable,
            relative_se: vec![None; width],
            log_det: None,
            a_criterion: None,
            e_criterion: smin * smin,
            condition_number: None,
            max_correlation: None,
            null_direction: Some(oriented(null)),
            fisher: fisher_rows,
        });
    }
    // F⁻¹ = V diag(1/s²) Vᵀ.
    let inverse = DMatrix::from_fn(width, width, |i, j| {
        (0..width)
            .map(|k| v[(i, k)] * v[(j, k)] / (values[k] * values[k]))
            .sum::<f64>()
    });
    let se: Vec<f64> = (0..width).map(|i| inverse[(i, i)].sqrt()).collect();
    let mut best: Option<Correlation> = None;
    for i in 0..width {
        for j in i + 1..width {
            let r = inverse[(i, j)] / (se[i] * se[j]);
            if best.as_ref().is_none_or(|b| r.abs() > b.value.abs()) {
                best = Some(Correlation {
                    pair: [names[i].clone(), names[j].clone()],
                    value: r,
                });
            }
        }
    }
    Ok(Criteria {
        identifiable,
        relative_se: se.iter().map(|&s| Some(s)).collect(),
        log_det: Some(values.iter().take(width).map(|s| 2.0 * s.ln()).sum()),
        a_criterion: Some(se.iter().map(|s| s * s).sum()),
        e_criterion: smin * smin,
        condition_number: Some((smax / smin).powi(2)),
        max_correlation: best,
        null_direction: None,
        fisher: fisher_rows,
    })
}

/// A direction's sign fixed: its largest entry positive.
fn oriented(d: Vec<f64>) -> Vec<f64> {
    let largest = d
        .iter()
        .copied()
        .fold(0.0f64, |m, x| if x.abs() > m.abs() { x } else { m });
    match largest < 0.0 {
        true => d.into_iter().map(|x| -x).collect(),
        false => d,
    }
}

/// Every block's rows in its columns, then the prior's square root (its eigenvectors scaled by
/// √λ), so that AᵀA = F.
fn stacked(
    blocks: &[Block],
    width: usize,
    prior: Option<&DMatrix<f64>>,
) -> Result<DMatrix<f64>, DesignError> {
    let root = prior.map(|p| prior_root(p, width)).transpose()?;
    let n: usize = blocks.iter().map(|b| b.rows.nrows()).sum::<usize>()
        + root.as_ref().map_or(0, |r| r.nrows());
    let mut a = DMatrix::zeros(n, width);
    let mut row = 0;
    for b in blocks {
        if b.rows.ncols() != b.columns.len() {
            return Err(DesignError::Invalid(format!(
                "a block of {} columns maps {} parameters",
                b.rows.ncols(),
                b.columns.len()
            )));
        }
        for (local, &column) in b.columns.iter().enumerate() {
            if column >= width {
                return Err(DesignError::Invalid(format!(
                    "a block maps a parameter to column {column} of {width}"
                )));
            }
            for i in 0..b.rows.nrows() {
                a[(row + i, column)] += b.rows[(i, local)];
            }
        }
        row += b.rows.nrows();
    }
    if let Some(r) = root {
        a.view_mut((row, 0), (r.nrows(), width)).copy_from(&r);
    }
    Ok(a)
}

/// R with RᵀR = `prior`: rows √λ_i v_iᵀ of its eigen-decomposition; refused unless symmetric and
/// positive semi-definite.
fn prior_root(prior: &DMatrix<f64>, width: usize) -> Result<DMatrix<f64>, DesignError> {
    if prior.shape() != (width, width) {
        return Err(DesignError::Invalid(format!(
            "the prior Fisher matrix is {}×{}, the design has {width} parameters",
            prior.nrows(),
            prior.ncols()
        )));
    }
    let eig = check_prior(prior)?;
    Ok(DMatrix::from_fn(width, width, |i, j| {
        eig.eigenvalues[i].max(0.0).sqrt() * eig.eigenvectors[(j, i)]
    }))
}

/// Refuses a prior Fisher matrix that is not square, finite, symmetric and positive
/// semi-definite (to 1e-9 of its largest entry); gives its eigen-decomposition.
///
/// ```
/// use nalgebra::DMatrix;
/// use neolung::ident::design::check_prior;
/// assert!(check_prior(&DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, 2.0])).is_ok());
/// let e = check_prior(&DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 0.0, 1.0])).unwrap_err();
/// assert_eq!(e.to_string(), "the prior Fisher matrix must be finite and symmetric");
/// assert!(check_prior(&DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0])).is_err());
/// ```
pub fn check_prior(
    prior: &DMatrix<f64>,
) -> Result<nalgebra::SymmetricEigen<f64, nalgebra::Dyn>, DesignError> {
    let width = prior.nrows();
    let scale = prior.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if !prior.is_square()
        || prior.iter().any(|x| !x.is_finite())
        || (0..width).any(|i| (0..i).any(|j| (prior[(i, j)] - prior[(j, i)]).abs() > 1e-9 * scale))
    {
        return Err(DesignError::Invalid(
            "the prior Fisher matrix must be finite and symmetric".into(),
        ));
    }
    let eig = prior.clone().symmetric_eigen();
    if eig.eigenvalues.iter().any(|&l| l < -1e-9 * scale) {
        return Err(DesignError::Invalid(
            "the prior Fisher matrix must be positive semi-definite".into(),
        ));
    }
    Ok(eig)
}

/// Which criterion ranks designs.
///
/// ```
/// use neolung::ident::design::Criterion;
/// assert_eq!(Criterion::from_name("me").unwrap(), Criterion::ModifiedE);
/// assert!(Criterion::from_name("z").is_err());
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Criterion {
    /// Largest ln det F.
    D,
    /// Smallest tr F⁻¹.
    A,
    /// Largest λ_min.
    E,
    /// Smallest λ_max/λ_min.
    #[serde(rename = "me")]
    ModifiedE,
}

impl Criterion {
    /// `d`, `a`, `e` or `me`.
    ///
    /// ```
    /// assert!(neolung::ident::design::Criterion::from_name("D").is_ok());
    /// ```
    pub fn from_name(name: &str) -> Result<Criterion, DesignError> {
        match name.trim().to_ascii_lowercase().as_str() {
            "d" => Ok(Criterion::D),
            "a" => Ok(Criterion::A),
            "e" => Ok(Criterion::E),
            "me" => Ok(Criterion::ModifiedE),
            other => Err(DesignError::Invalid(format!(
                "criterion '{other}' must be d, a, e or me"
            ))),
        }
    }

    /// The name.
    ///
    /// ```
    /// assert_eq!(neolung::ident::design::Criterion::ModifiedE.name(), "me");
    /// ```
    pub fn name(self) -> &'static str {
        match self {
            Criterion::D => "d",
            Criterion::A => "a",
            Criterion::E => "e",
            Criterion::ModifiedE => "me",
        }
    }

    /// The criterion's value of `c` oriented so that larger is better; `None` where singular
    /// (ranked last).
    fn score(self, c: &Criteria) -> Option<f64> {
        if !c.identifiable {
            return None;
        }
        match self {
            Criterion::D => c.log_det,
            Criterion::A => c.a_criterion.map(|a| -a),
            Criterion::E => Some(c.e_criterion),
            Criterion::ModifiedE => c.condition_number.map(|k| -k),
        }
    }

    /// The criterion's value of `c` as reported.
    ///
    /// ```
    /// use nalgebra::DMatrix;
    /// use neolung::ident::design::{Block, Criterion, evaluate};
    /// let c = evaluate(&[Block { rows: DMatrix::identity(1, 1) * 2.0, columns: vec![0] }], &["a".into()], None).unwrap();
    /// assert!((Criterion::A.value(&c).unwrap() - 0.25).abs() < 1e-12);
    /// ```
    pub fn value(self, c: &Criteria) -> Option<f64> {
        match self {
            Criterion::D => c.log_det,
            Criterion::A => c.a_criterion,
            Criterion::E => Some(c.e_criterion),
            Criterion::ModifiedE => c.condition_number,
        }
    }

    /// The order of `designs`, best first (singular designs last, in their given order).
    ///
    /// ```
    /// use nalgebra::DMatrix;
    /// use neolung::ident::design::{Block, Criterion, evaluate};
    /// let one = |s: f64| evaluate(&[Block { rows: DMatrix::identity(1, 1) * s, columns: vec![0] }], &["a".into()], None).unwrap();
    /// assert_eq!(Criterion::D.rank(&[one(1.0), one(3.0), one(2.0)]), [1, 2, 0]);
    /// ```
    pub fn rank(self, designs: &[Criteria]) -> Vec<usize> {
        let mut order: Vec<usize> = (0..designs.len()).collect();
        order.sort_by(|&a, &b| {
            let (sa, sb) = (self.score(&designs[a]), self.score(&designs[b]));
            match (sa, sb) {
                (Some(x), Some(y)) => y.total_cmp(&x),
                (Some(_), None) => std::cmp::Ordering::Less,
                (None, Some(_)) => std::cmp::Ordering::Greater,
                (None, None) => a.cmp(&b),
            }
        });
        order
    }
}
