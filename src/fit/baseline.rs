//! A baseline under an observable's data: what a recorded series carries beyond the model's
//! output, fitted with the mechanics as linear terms of the residuals, `y_data ≈ y_model + b₀ +
//! b₁ (t − t₀)`. A volume integrated from flow needs it: its integration constant is unknown
//! (an offset), and any offset of the flow integrates to a drift.
//!
//! A term's column of the Jacobian is its basis (1, or t − t₀) over the observable's scale,
//! exact, and its estimate and Wald SE are reported like every fitted parameter's. Its start is
//! 0 and its bounds are wide: ±2 max |data| for the offset, that over the window's span for the
//! drift.
//!
//! ```
//! use neolung::fit::baseline::{Baseline, Shape};
//! let t = [2.0, 2.5, 3.0];
//! let terms = Baseline::Linear.terms(1, "volume", &t);
//! assert_eq!(terms.iter().map(|b| b.name.as_str()).collect::<Vec<_>>(), ["volume_offset", "volume_drift"]);
//! assert_eq!((terms[1].shape, terms[1].at(3.0)), (Shape::Drift, 1.0)); // t₀ is the first sample
//! assert!(Baseline::None.terms(1, "volume", &t).is_empty());
//! ```

use serde::{Deserialize, Serialize};

/// How much of a baseline an observable's data are fitted with.
///
/// ```
/// use neolung::fit::baseline::Baseline;
/// assert_eq!(Baseline::from_name("offset").unwrap(), Baseline::Offset);
/// assert_eq!(Baseline::Linear.name(), "linear");
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Baseline {
    /// None: the data are the model's output plus noise.
    None,
    /// A constant offset b₀.
    Offset,
    /// An offset and a drift, b₀ + b₁ (t − t₀): what a volume integrated from flow needs.
    #[default]
    Linear,
}

/// An unknown baseline name.
///
/// ```
/// let e = neolung::fit::baseline::Baseline::from_name("quadratic").unwrap_err();
/// assert_eq!(e.to_string(), "unknown baseline 'quadratic' (none, offset, linear)");
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("unknown baseline '{0}' (none, offset, linear)")]
pub struct UnknownBaseline(pub String);

impl Baseline {
    /// Every baseline, none first.
    ///
    /// ```
    /// assert_eq!(neolung::fit::baseline::Baseline::ALL.len(), 3);
    /// ```
    pub const ALL: [Baseline; 3] = [Baseline::None, Baseline::Offset, Baseline::Linear];

    /// Its name (`none`, `offset`, `linear`).
    ///
    /// ```
    /// assert_eq!(neolung::fit::baseline::Baseline::None.name(), "none");
    /// ```
    pub fn name(self) -> &'static str {
        match self {
            Baseline::None => "none",
            Baseline::Offset => "offset",
            Baseline::Linear => "linear",
        }
    }

    /// The baseline named `name`.
    ///
    /// ```
    /// use neolung::fit::baseline::Baseline;
    /// assert_eq!(Baseline::from_name("none").unwrap(), Baseline::None);
    /// assert!(Baseline::from_name("drift").is_err());
    /// ```
    pub fn from_name(name: &str) -> Result<Baseline, UnknownBaseline> {
        (Baseline::ALL.into_iter())
            .find(|b| b.name() == name)
            .ok_or_else(|| UnknownBaseline(name.to_string()))
    }

    /// Its terms on observable `observable` (named `name`) of data sampled at `t`: the offset
    /// (`NAME_offset`), then the drift (`NAME_drift`, per second from the first sample).
    ///
    /// ```
    /// use neolung::fit::baseline::Baseline;
    /// let terms = Baseline::Offset.terms(0, "volume", &[1.0, 2.0]);
    /// assert_eq!((terms.len(), terms[0].at(7.0)), (1, 1.0));
    /// ```
    pub fn terms(self, observable: usize, name: &str, t: &[f64]) -> Vec<Term> {
        let origin = t.first().copied().unwrap_or(0.0);
        let term = |shape: Shape, suffix: &str| Term {
            observable,
            shape,
            origin,
            name: format!("{name}_{suffix}"),
        };
        match self {
            Baseline::None => Vec::new(),
            Baseline::Offset => vec![term(Shape::Offset, "offset")],
            Baseline::Linear => vec![term(Shape::Offset, "offset"), term(Shape::Drift, "drift")],
        }
    }
}

/// The shape of a baseline term.
///
/// ```
/// use neolung::fit::baseline::Shape;
/// assert_ne!(Shape::Offset, Shape::Drift);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Shape {
    /// 1: a constant, in the observable's units.
    Offset,
    /// t − t₀: a drift, in the observable's units per second.
    Drift,
}

/// One linear term of a baseline: its coefficient is a fitted column, its basis added to the
/// model's output of observable `observable`.
///
/// ```
/// use neolung::fit::baseline::{Shape, Term};
/// let drift = Term { observable: 2, shape: Shape::Drift, origin: 1.5, name: "volume_drift".into() };
/// assert_eq!(drift.at(4.0), 2.5);
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Term {
    /// The observable's position among the model's.
    pub observable: usize,
    /// Its shape.
    pub shape: Shape,
    /// t₀ (s), where a drift is zero.
    pub origin: f64,
    /// Its name as a fitted column.
    pub name: String,
}

impl Term {
    /// Its basis at time `t`.
    ///
    /// ```
    /// use neolung::fit::baseline::{Shape, Term};
    /// let offset = Term { observable: 0, shape: Shape::Offset, origin: 0.0, name: "v_offset".into() };
    /// assert_eq!(offset.at(9.0), 1.0);
    /// ```
    pub fn at(&self, t: f64) -> f64 {
        match self.shape {
            Shape::Offset => 1.0,
            Shape::Drift => t - self.origin,
        }
    }

    /// Its bounds for data `y` of its observable sampled at `t`: ±2 max |y| for an offset, that
    /// over the span of `t` for a drift (taken as 1 s for a single sample).
    ///
    /// ```
    /// use neolung::fit::baseline::Baseline;
    /// let t = [0.0, 1.0, 2.0];
    /// let terms = Baseline::Linear.terms(0, "volume", &t);
    /// assert_eq!(terms[0].bounds(&t, &[1.0, -3.0, 2.0]), (-6.0, 6.0));
    /// assert_eq!(terms[1].bounds(&t, &[1.0, -3.0, 2.0]), (-3.0, 3.0));
    /// ```
    pub fn bounds(&self, t: &[f64], y: &[f64]) -> (f64, f64) {
        let size = 2.0 * y.iter().map(|v| v.abs()).fold(0.0, f64::max);
        let span = match (t.first(), t.last()) {
            (Some(a), Some(b)) if b > a => b - a,
            _ => 1.0,
        };
        let half = match self.shape {
            Shape::Offset => size,
            Shape::Drift => size / span,
        };
        (-half, half)
    }
}
