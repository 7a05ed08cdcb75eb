//! A screening's box: the varied parameters, each with its lower and upper bound, checked once
//! for every model and every front (a `--box` file, Python's `box=` mapping): each name resolved
//! to its canonical spelling and domain, lower < upper, both bounds in the domain, no name twice.
//!
//! ```
//! use neolung::models::bounds;
//! use neolung::models::taa;
//! let t = taa::table();
//! let b = bounds::parse("name,lower,upper\namus,3,5\nPfrac,0.3,0.7\n", "box.csv", &|n| t.bound_param(n)).unwrap();
//! assert_eq!(b[0], ("Amus".to_string(), 3.0, 5.0)); // the table's spelling
//! let e = bounds::parse("Amus,5,3\n", "box.csv", &|n| t.bound_param(n)).unwrap_err();
//! assert_eq!(e.to_string(), "box.csv, line 1: Amus needs lower < upper, both a value >= 0");
//! ```

use super::table::Domain;

/// `(name, lower, upper)` per varied parameter, names as the model spells them.
pub type Bounds = Vec<(String, f64, f64)>;

/// What resolves a name of a box: its canonical spelling and its domain, or why it is refused.
pub type Resolve<'a> = dyn Fn(&str) -> Result<(String, Domain), ParamRefused> + 'a;

/// Why a name cannot be varied (unknown, or not among the parameters analysed).
pub type ParamRefused = Box<dyn std::error::Error + Send + Sync>;

/// A box that was refused; `at` says where (`FILE, line N`, or `box` for a mapping).
///
/// ```
/// use neolung::models::bounds::{self, BoxError};
/// use neolung::models::foster;
/// let t = foster::table();
/// let e = bounds::check([("k".to_string(), 0.1, 0.2), ("K".to_string(), 0.1, 0.3)], &|n| t.bound_param(n));
/// assert!(matches!(e, Err(BoxError::Twice { .. })));
/// ```
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BoxError {
    /// A row is not `name,lower,upper`.
    #[error("{at}: expected name,lower,upper")]
    Shape {
        /// Where.
        at: String,
    },
    /// A name the model cannot vary.
    #[error("{at}: {source}")]
    Name {
        /// Where.
        at: String,
        /// Why.
        source: ParamRefused,
    },
    /// A bound that is not a finite number.
    #[error("{at}: '{text}' is not a finite number")]
    Number {
        /// Where.
        at: String,
        /// The text given.
        text: String,
    },
    /// Bounds in the wrong order or outside the parameter's domain.
    #[error("{at}: {name} needs lower < upper, both {domain}")]
    Order {
        /// Where.
        at: String,
        /// The parameter.
        name: String,
        /// Its domain, described.
        domain: &'static str,
    },
    /// A parameter given twice.
    #[error("{at}: {name} is listed twice")]
    Twice {
        /// Where.
        at: String,
        /// The parameter.
        name: String,
    },
    /// No parameter at all.
    #[error("{at}: no parameter rows")]
    Empty {
        /// Where.
        at: String,
    },
    /// A parameter of value 0 given a range `[a, b]` × its value, which is empty.
    #[error(
        "{name} has the value 0 here, so a range a × 0 … b × 0 is empty: give its bounds in a box file"
    )]
    Zero {
        /// The parameter.
        name: String,
    },
    /// A parameter selected that the box does not vary.
    #[error("{name} is not in the box ({held})")]
    NotInBox {
        /// The parameter.
        name: String,
        /// The box's parameters.
        held: String,
    },
    /// The file is not a table.
    #[error(transparent)]
    Table(#[from] crate::data::DataError),
}

/// Checks `entries` (`(name, lower, upper)`, from a mapping): every name resolved by `resolve`,
/// lower < upper within its domain, none twice, at least one. Errors say `box: …`.
///
/// ```
/// use neolung::models::bounds;
/// use neolung::models::taa;
/// let t = taa::table();
/// let b = bounds::check([("k".to_string(), 0.1, 0.2)], &|n| t.bound_param(n)).unwrap();
/// assert_eq!(b.len(), 1);
/// let e = bounds::check([("nope".to_string(), 0.1, 0.2)], &|n| t.bound_param(n)).unwrap_err();
/// assert!(e.to_string().starts_with("box: no parameter named 'nope'"), "{e}");
/// ```
pub fn check(
    entries: impl IntoIterator<Item = (String, f64, f64)>,
    resolve: &Resolve<'_>,
) -> Result<Bounds, BoxError> {
    let mut out = Bounds::new();
    for (name, lo, hi) in entries {
        push(&mut out, "box", &name, lo, hi, resolve)?;
    }
    nonempty(out, "box")
}

/// Parses `name,lower,upper` rows of the file `source` (a first row `name,lower,upper` is a
/// header; blank lines and lines starting with `#` are skipped) and checks them as [`check`]
/// does. Errors say `SOURCE, line N: …`.
///
/// ```
/// use neolung::models::bounds;
/// use neolung::models::foster;
/// let t = foster::table();
/// let text = "# the drive only\nAmus, 1.5, 2.5\n";
/// assert_eq!(bounds::parse(text, "b.csv", &|n| t.bound_param(n)).unwrap().len(), 1);
/// let e = bounds::parse("Amus,1,x\n", "b.csv", &|n| t.bound_param(n)).unwrap_err();
/// assert_eq!(e.to_string(), "b.csv, line 1: 'x' is not a finite number");
/// ```
pub fn parse(text: &str, source: &str, resolve: &Resolve<'_>) -> Result<Bounds, BoxError> {
    let mut out = Bounds::new();
    let table = crate::data::table::read(source, text, false)?;
    for (k, row) in table.rows.iter().enumerate() {
        let cells: Vec<&str> = row.cells.iter().collect();
        let header = cells
            .first()
            .is_some_and(|c| c.eq_ignore_ascii_case("name"));
        if k == 0 && header {
            continue;
        }
        let at = format!("{source}, line {}", row.line);
        let [name, lo, hi] = cells[..] else {
            return Err(BoxError::Shape { at });
        };
        let number = |s: &str| {
            (s.parse::<f64>().ok().filter(|v| v.is_finite())).ok_or_else(|| BoxError::Number {
                at: at.clone(),
                text: s.to_string(),
            })
        };
        let (lo, hi) = (number(lo)?, number(hi)?);
        push(&mut out, &at, name, lo, hi, resolve)?;
    }
    nonempty(out, source)
}

/// The rows of `bounds` whose names are in `keep` (canonical names, in the box's order); a name
/// of `keep` that the box does not vary is refused.
///
/// ```
/// use neolung::models::bounds;
/// let b = vec![("Amus".to_string(), 3.0, 5.0), ("k".to_string(), 0.1, 0.2)];
/// assert_eq!(bounds::select(b.clone(), &["k".to_string()]).unwrap(), [("k".to_string(), 0.1, 0.2)]);
/// assert!(bounds::select(b, &["Rrc".to_string()]).is_err());
/// ```
pub fn select(bounds: Bounds, keep: &[String]) -> Result<Bounds, BoxError> {
    if let Some(name) = keep.iter().find(|k| !bounds.iter().any(|(n, ..)| n == *k)) {
        let held: Vec<&str> = bounds.iter().map(|(n, ..)| n.as_str()).collect();
        return Err(BoxError::NotInBox {
            name: name.clone(),
            held: held.join(" "),
        });
    }
    Ok(bounds
        .into_iter()
        .filter(|(n, ..)| keep.contains(n))
        .collect())
}

fn push(
    out: &mut Bounds,
    at: &str,
    name: &str,
    lo: f64,
    hi: f64,
    resolve: &Resolve<'_>,
) -> Result<(), BoxError> {
    let (name, domain) = resolve(name).map_err(|source| BoxError::Name {
        at: at.to_string(),
        source,
    })?;
    if !(lo < hi && domain.contains(lo) && domain.contains(hi)) {
        return Err(BoxError::Order {
            at: at.to_string(),
            name,
            domain: domain.describe(),
        });
    }
    if out.iter().any(|(m, ..)| *m == name) {
        return Err(BoxError::Twice {
            at: at.to_string(),
            name,
        });
    }
    out.push((name, lo, hi));
    Ok(())
}

fn nonempty(out: Bounds, at: &str) -> Result<Bounds, BoxError> {
    if out.is_empty() {
        return Err(BoxError::Empty { at: at.to_string() });
    }
    Ok(out)
}
