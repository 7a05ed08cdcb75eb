//! Breaths marked by the user: a CSV file with a column `onset` (s, increasing) and optionally
//! `amplitude` (cmH2O, > 0), one row per breath onset. Every refusal names the file and line.
//!
//! ```
//! use neolung::breathing::file::Marked;
//! let m = Marked::parse("b.csv", "onset,amplitude\n0.1,3.0\n1.05,3.2\n2.0,2.9\n").unwrap();
//! assert_eq!(m.onsets, [0.1, 1.05, 2.0]);
//! assert_eq!(m.amplitudes.as_deref(), Some(&[3.0, 3.2, 2.9][..]));
//! ```

use super::{MAX_BREATH, MIN_BREATH};
use crate::data::DataError;
use std::path::Path;

/// Marked breath onsets, and amplitudes where given.
///
/// ```
/// use neolung::breathing::file::Marked;
/// let m = Marked::parse("b.csv", "onset\n0.0\n1.0\n").unwrap();
/// assert!(m.amplitudes.is_none());
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Marked {
    /// Onsets (s), increasing.
    pub onsets: Vec<f64>,
    /// One amplitude per onset (the breath it starts), where the file has the column.
    pub amplitudes: Option<Vec<f64>>,
}

impl Marked {
    /// Reads a breathing file.
    ///
    /// ```
    /// use neolung::breathing::file::Marked;
    /// assert!(Marked::read(std::path::Path::new("no/such.csv")).is_err());
    /// ```
    pub fn read(path: &Path) -> Result<Marked, DataError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| DataError {
            file: file.clone(),
            line: None,
            column: None,
            message: format!("cannot read the breathing file: {e}"),
        })?;
        Marked::parse(&file, &text)
    }

    /// Parses a breathing file's text; `file` names it in errors.
    ///
    /// ```
    /// use neolung::breathing::file::Marked;
    /// let e = Marked::parse("b.csv", "onset,amplitude\n0,1\n1,0\n").unwrap_err();
    /// assert_eq!(e.to_string(), "b.csv, line 3, column 'amplitude': amplitude 0 must be > 0 (cmH2O)");
    /// let e = Marked::parse("b.csv", "onset\n0\n0.1\n").unwrap_err();
    /// assert!(e.to_string().contains("line 3") && e.to_string().contains("shorter than 0.2 s"));
    /// ```
    pub fn parse(file: &str, text: &str) -> Result<Marked, DataError> {
        let err = |line, column: Option<&str>, message| DataError::new(file, line, column, message);
        let table = crate::data::table::read(file, text, true)?;
        let headers = &table.headers;
        let find = |name: &str| headers.iter().position(|h| h.eq_ignore_ascii_case(name));
        let onset_col = find("onset").ok_or_else(|| {
            let listed = headers.iter().collect::<Vec<_>>().join(", ");
            let message = format!("required column 'onset' is missing (columns: {listed})");
            err(Some(1), Some("onset"), message)
        })?;
        let amp_col = find("amplitude");
        let mut onsets: Vec<f64> = Vec::new();
        let mut amplitudes = Vec::new();
        for row in &table.rows {
            let number = |col: usize, name: &str| -> Result<f64, DataError> {
                let cell = row.cells.get(col).unwrap_or("");
                (cell.parse::<f64>().ok().filter(|v| v.is_finite())).ok_or_else(|| {
                    let message = format!("'{cell}' is not a finite number");
                    err(Some(row.line), Some(name), message)
                })
            };
            let onset = number(onset_col, "onset")?;
            if let Some(message) = onsets
                .last()
                .and_then(|&prev| interval_problem(prev, onset))
            {
                return Err(err(Some(row.line), Some("onset"), message));
            }
            onsets.push(onset);
            if let Some(c) = amp_col {
                let a = number(c, "amplitude")?;
                if a <= 0.0 {
                    let message = format!("amplitude {a} must be > 0 (cmH2O)");
                    return Err(err(Some(row.line), Some("amplitude"), message));
                }
                amplitudes.push(a);
            }
        }
        if onsets.len() < 2 {
            let message = format!(
                "{} breath onset(s): at least two are needed (one whole breath)",
                onsets.len()
            );
            return Err(err(None, None, message));
        }
        Ok(Marked {
            onsets,
            amplitudes: amp_col.map(|_| amplitudes),
        })
    }
}

/// What is wrong with an onset after `prev`: not later, or a breath outside its length range.
fn interval_problem(prev: f64, onset: f64) -> Option<String> {
    let d = onset - prev;
    if onset <= prev {
        Some(format!(
            "onset {onset} s does not increase (previous {prev} s)"
        ))
    } else if d < MIN_BREATH {
        Some(format!(
            "the breath from {prev} s lasts {d:.3} s, shorter than {MIN_BREATH} s"
        ))
    } else if d > MAX_BREATH {
        Some(format!(
            "the breath from {prev} s lasts {d:.3} s, longer than {MAX_BREATH} s"
        ))
    } else {
        None
    }
}
