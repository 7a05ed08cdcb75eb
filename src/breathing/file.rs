//! Breaths marked by the user: a CSV file with a column `onset` (s, increasing) and optionally
//! `amplitude` (cmH2O, > 0) and `duration` (s: the breath's active duration where a pause
//! follows it, to the next onset; empty for none), one row per breath onset. Every refusal
//! names the file and line.
//!
//! ```
//! use neolung::breathing::file::Marked;
//! let m = Marked::parse("b.csv", "onset,duration\n0.0,\n1.0,0.9\n6.5,\n7.5,\n").unwrap();
//! assert_eq!(m.durations.as_deref(), Some(&[None, Some(0.9), None][..])); // a 4.6-s pause
//! ```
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
    /// One active duration per breath (one fewer than the onsets; `None`: no pause follows),
    /// where the file has the column.
    pub durations: Option<Vec<Option<f64>>>,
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
        let text = std::fs::read_to_string(path).map_err(|e| {
            DataError::new(
                &file,
                None,
                None,
                format!("cannot read the breathing file: {e}"),
            )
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
        let duration_col = find("duration");
        let mut onsets: Vec<f64> = Vec::new();
        let mut amplitudes = Vec::new();
        let mut durations: Vec<Option<f64>> = Vec::new();
        for row in &table.rows {
            let number = |col: usize, name: &str| -> Result<f64, DataError> {
                let cell = row.cells.get(col).unwrap_or("");
                (cell.parse::<f64>().ok().filter(|v| v.is_finite())).ok_or_else(|| {
                    let message = format!("'{cell}' is not a finite number");
                    err(Some(row.line), Some(name), message)
                })
            };
            let onset = number(onset_col, "onset")?;
            let active = durations.last().copied().flatten();
            if let Some(message) = onsets
                .last()
                .and_then(|&prev| interval_problem(prev, onset, active))
            {
                return Err(err(Some(row.line), Some("onset"), message));
            }
            onsets.push(onset);
            if let Some(c) = duration_col {
                let blank = row.cells.get(c).is_none_or(|cell| cell.trim().is_empty());
                let d = if blank {
                    None
                } else {
                    Some(number(c, "duration")?)
                };
                if let Some(d) = d.filter(|d| !(MIN_BREATH..=MAX_BREATH).contains(d)) {
                    let message =
                        format!("duration {d} s must lie in {MIN_BREATH} … {MAX_BREATH} s");
                    return Err(err(Some(row.line), Some("duration"), message));
                }
                durations.push(d);
            }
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
        durations.truncate(onsets.len() - 1); // the last onset ends the last breath
        Ok(Marked {
            onsets,
            amplitudes: amp_col.map(|_| amplitudes),
            durations: duration_col.map(|_| durations),
        })
    }
}

/// What is wrong with an onset after `prev`: not later, a breath outside its length range, or
/// (where the breath is `active` for a while, then pauses) an onset within its active stretch.
fn interval_problem(prev: f64, onset: f64, active: Option<f64>) -> Option<String> {
    let d = onset - prev;
    if onset <= prev {
        Some(format!(
            "onset {onset} s does not increase (previous {prev} s)"
        ))
    } else if let Some(t) = active {
        (d < t).then(|| {
            format!(
                "the breath from {prev} s is active for {t} s, beyond this onset {d:.3} s later"
            )
        })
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A pause lets an interval exceed the longest breath; its active duration is checked
    /// against the accepted lengths and against the next onset.
    #[test]
    fn durations_are_checked() {
        let ok = Marked::parse("b.csv", "onset,duration\n0,\n1,0.8\n21,1.0\n").unwrap();
        assert_eq!(ok.durations, Some(vec![None, Some(0.8)]));
        let cases = [
            ("onset,duration\n0,1.2\n1,\n", "line 3", "active for 1.2 s"),
            ("onset,duration\n0,9\n10,\n", "line 2", "must lie in"),
            (
                "onset,duration\n0,x\n10,\n",
                "line 2",
                "not a finite number",
            ),
            ("onset,duration\n0,\n10,\n", "line 3", "longer than"),
        ];
        for (text, line, what) in cases {
            let e = Marked::parse("b.csv", text).unwrap_err().to_string();
            assert!(e.contains(line) && e.contains(what), "{e}");
        }
    }
}
