//! Clinical recordings: airflow and pleural pressure against time, read from CSV.
//!
//! Required columns `t` (s), `flow` (ml/s) and `ppl` (cmH2O), in any order, each optionally with
//! a unit in brackets: `flow[ml/s]`, `flow[L/s]` (converted to ml/s), `ppl[cmH2O]`, `t[s]`.
//! Extra columns are ignored (and reported). Every refusal names the file, the line and the
//! column.
//!
//! ```
//! use neolung::data::Recording;
//! let r = Recording::parse("in.csv", "t,flow[L/s],ppl\n2.0,0.01,-1.5\n2.01,0.012,-1.6\n").unwrap();
//! assert_eq!(r.vdot, vec![10.0, 12.0]);
//! ```

use crate::fit::Observations;
use std::path::Path;

/// A recording: strictly increasing times with airflow and pleural pressure.
///
/// ```
/// use neolung::data::Recording;
/// let r = Recording::parse("r.csv", "ppl,t,flow,note\n-1.5,2.0,10,a\n-1.6,2.01,12,b\n").unwrap();
/// assert_eq!(r.t, vec![2.0, 2.01]);
/// assert_eq!(r.ppl, vec![-1.5, -1.6]);
/// assert_eq!(r.ignored_columns, vec!["note".to_string()]);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Recording {
    /// Times (s), strictly increasing.
    pub t: Vec<f64>,
    /// Airflow (ml/s).
    pub vdot: Vec<f64>,
    /// Pleural pressure (cmH2O).
    pub ppl: Vec<f64>,
    /// Columns present but not used.
    pub ignored_columns: Vec<String>,
}

/// A recording that cannot be used, with where the problem is.
///
/// ```
/// use neolung::data::Recording;
/// let e = Recording::parse("r.csv", "t,flow,ppl\n2.0,10,-1.5\n2.01,ten,-1.6\n").unwrap_err();
/// assert_eq!((e.line, e.column.as_deref()), (Some(3), Some("flow")));
/// assert!(e.to_string().starts_with("r.csv, line 3, column 'flow'"));
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}{}{}: {message}", line.map(|l| format!(", line {l}")).unwrap_or_default(), column.as_ref().map(|c| format!(", column '{c}'")).unwrap_or_default())]
pub struct DataError {
    /// The file.
    pub file: String,
    /// 1-based line, when the problem has one.
    pub line: Option<usize>,
    /// Column name, when the problem has one.
    pub column: Option<String>,
    /// What is wrong.
    pub message: String,
}

fn split_unit(header: &str) -> (String, Option<String>) {
    let h = header.trim();
    match (h.find('['), h.rfind(']')) {
        (Some(a), Some(b)) if b > a => (
            h[..a].trim().to_ascii_lowercase(),
            Some(h[a + 1..b].trim().to_ascii_lowercase()),
        ),
        _ => (h.to_ascii_lowercase(), None),
    }
}

impl Recording {
    /// V̇ and P_pl as the lung model's observations (in its order: `Vdot`, `Ppl`).
    ///
    /// ```
    /// use neolung::data::Recording;
    /// let r = Recording { t: vec![2.0], vdot: vec![1.0], ppl: vec![-3.0], ignored_columns: vec![] };
    /// assert_eq!(r.observations().y, [[1.0], [-3.0]]);
    /// ```
    pub fn observations(&self) -> Observations {
        Observations {
            t: self.t.clone(),
            y: vec![self.vdot.clone(), self.ppl.clone()],
        }
    }

    /// A recording from the lung model's observations (`Vdot`, `Ppl`).
    ///
    /// ```
    /// use neolung::data::Recording;
    /// use neolung::fit::Observations;
    /// let o = Observations { t: vec![2.0], y: vec![vec![1.0], vec![-3.0]] };
    /// assert_eq!(Recording::from_observations(o).ppl, [-3.0]);
    /// ```
    pub fn from_observations(o: Observations) -> Recording {
        let mut series = o.y.into_iter();
        Recording {
            t: o.t,
            vdot: series.next().unwrap_or_default(),
            ppl: series.next().unwrap_or_default(),
            ignored_columns: Vec::new(),
        }
    }
    /// Reads a recording from a CSV file.
    ///
    /// ```
    /// use neolung::data::Recording;
    /// use std::path::Path;
    /// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/data/recording.csv");
    /// let r = Recording::read(Path::new(path)).unwrap();
    /// assert_eq!(r.t.len(), 200); // t = 2.00 … 3.99
    /// assert!(Recording::read(Path::new("no/such/file.csv")).is_err());
    /// ```
    pub fn read(path: &Path) -> Result<Recording, DataError> {
        let file = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|e| DataError {
            file: file.clone(),
            line: None,
            column: None,
            message: format!("cannot read: {e}"),
        })?;
        Recording::from_bytes(&file, &bytes)
    }

    /// Parses the bytes of a CSV file (refusing anything that is not UTF-8 text); `file` names
    /// the source in errors.
    ///
    /// ```
    /// use neolung::data::Recording;
    /// let r = Recording::from_bytes("r.csv", b"t,flow,ppl\n2.00,1.5,-2.0\n2.01,1.7,-2.1\n").unwrap();
    /// assert_eq!(r.t, vec![2.0, 2.01]);
    /// let e = Recording::from_bytes("r.csv", &[0x74, 0xff, 0x00]).unwrap_err();
    /// assert!(e.to_string().contains("not a UTF-8 text file"));
    /// ```
    pub fn from_bytes(file: &str, bytes: &[u8]) -> Result<Recording, DataError> {
        let text = std::str::from_utf8(bytes).map_err(|e| DataError {
            file: file.to_string(),
            line: None,
            column: None,
            message: format!("not a UTF-8 text file (byte {})", e.valid_up_to()),
        })?;
        Recording::parse(file, text)
    }

    /// Parses CSV text; `file` names the source in errors.
    ///
    /// ```
    /// use neolung::data::Recording;
    /// let r = Recording::parse("r.csv", "t[s],flow[L/s],ppl[cmH2O]\n2.0,0.01,-1.5\n").unwrap();
    /// assert_eq!(r.vdot, vec![10.0]); // converted to ml/s
    /// let e = Recording::parse("r.csv", "t,flow,ppl\n2.0,x,-1.5\n").unwrap_err();
    /// assert_eq!(e.to_string(), "r.csv, line 2, column 'flow': 'x' is not a number");
    /// ```
    pub fn parse(file: &str, text: &str) -> Result<Recording, DataError> {
        let err = |line: Option<usize>, column: Option<&str>, message: String| DataError {
            file: file.to_string(),
            line,
            column: column.map(str::to_string),
            message,
        };
        if text.contains('\0') {
            return Err(err(
                None,
                None,
                "binary data (NUL bytes), not a CSV file".into(),
            ));
        }
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut reader = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .flexible(true)
            .from_reader(text.as_bytes());
        let headers = reader
            .headers()
            .map_err(|e| err(Some(1), None, format!("unreadable header: {e}")))?
            .clone();
        if headers.iter().all(|h| h.trim().is_empty()) {
            return Err(err(Some(1), None, "empty file: no header".into()));
        }
        let cols: Vec<(String, Option<String>)> = headers.iter().map(split_unit).collect();
        let find = |name: &str| cols.iter().position(|(n, _)| n == name);
        let mut idx = [0usize; 3];
        let mut factors = [1.0f64; 3];
        for (k, (name, units)) in [
            ("t", &[("s", 1.0)][..]),
            ("flow", &[("ml/s", 1.0), ("l/s", 1000.0)][..]),
            ("ppl", &[("cmh2o", 1.0)][..]),
        ]
        .iter()
        .enumerate()
        {
            let i = find(name).ok_or_else(|| {
                err(
                    Some(1),
                    Some(name),
                    format!(
                        "required column '{name}' is missing (columns: {})",
                        headers.iter().collect::<Vec<_>>().join(", ")
                    ),
                )
            })?;
            let header = headers.get(i).unwrap_or(name);
            if let Some((_, Some(u))) = cols.get(i) {
                let factor = units
                    .iter()
                    .find(|(un, _)| un == u)
                    .map(|(_, f)| *f)
                    .ok_or_else(|| {
                        err(
                            Some(1),
                            Some(header),
                            format!(
                                "unit '{u}' not understood; use {}",
                                units
                                    .iter()
                                    .map(|(u, _)| *u)
                                    .collect::<Vec<_>>()
                                    .join(" or ")
                            ),
                        )
                    })?;
                if let Some(f) = factors.get_mut(k) {
                    *f = factor;
                }
            }
            if let Some(slot) = idx.get_mut(k) {
                *slot = i;
            }
        }
        let ignored_columns: Vec<String> = headers
            .iter()
            .enumerate()
            .filter(|(i, _)| !idx.contains(i))
            .map(|(_, h)| h.to_string())
            .collect();
        let mut out = Recording {
            t: Vec::new(),
            vdot: Vec::new(),
            ppl: Vec::new(),
            ignored_columns,
        };
        for (row, rec) in reader.records().enumerate() {
            let line = row + 2;
            let rec = rec.map_err(|e| err(Some(line), None, format!("unreadable row: {e}")))?;
            if rec.iter().all(|c| c.is_empty()) {
                continue;
            }
            if rec.len() != headers.len() {
                return Err(err(
                    Some(line),
                    None,
                    format!(
                        "{} fields where the header has {}",
                        rec.len(),
                        headers.len()
                    ),
                ));
            }
            let mut v = [0.0f64; 3];
            for ((slot, &i), &factor) in v.iter_mut().zip(&idx).zip(&factors) {
                let header = headers.get(i).unwrap_or("?");
                let cell = rec.get(i).unwrap_or("");
                let x: f64 = cell.parse().map_err(|_| {
                    err(
                        Some(line),
                        Some(header),
                        format!("'{cell}' is not a number"),
                    )
                })?;
                if !x.is_finite() {
                    return Err(err(
                        Some(line),
                        Some(header),
                        format!("'{cell}' is not a finite number"),
                    ));
                }
                *slot = x * factor;
            }
            let [t, vdot, ppl] = v;
            let time_header = idx.first().and_then(|&i| headers.get(i)).unwrap_or("t");
            if let Some(&prev) = out.t.last()
                && t <= prev
            {
                return Err(err(
                    Some(line),
                    Some(time_header),
                    format!("time {t} does not increase (previous {prev})"),
                ));
            }
            if t < 0.0 {
                return Err(err(
                    Some(line),
                    Some(time_header),
                    format!("time {t} is negative; the model starts at t = 0"),
                ));
            }
            out.t.push(t);
            out.vdot.push(vdot);
            out.ppl.push(ppl);
        }
        if out.t.is_empty() {
            return Err(err(None, None, "no data rows (only a header)".into()));
        }
        Ok(out)
    }

    /// The samples with `a ≤ t < b`; refused if the window lies outside the recording or its
    /// residuals (two per sample: V̇ and P_pl) are fewer than `min_points` fitted parameters.
    ///
    /// ```
    /// use neolung::data::Recording;
    /// let r = Recording::parse("r.csv", "t,flow,ppl\n0,1,-1\n1,2,-2\n2,3,-3\n").unwrap();
    /// let w = r.window("r.csv", (1.0, 2.0), 1).unwrap();
    /// assert_eq!(w.t, vec![1.0]); // a ≤ t < b
    /// assert!(r.window("r.csv", (5.0, 6.0), 1).is_err()); // outside the recording
    /// assert!(r.window("r.csv", (0.0, 2.0), 4).is_ok()); // 2 samples, 4 residuals
    /// assert!(r.window("r.csv", (0.0, 2.0), 5).is_err()); // fewer residuals than parameters
    /// ```
    pub fn window(
        &self,
        file: &str,
        (a, b): (f64, f64),
        min_points: usize,
    ) -> Result<Recording, DataError> {
        let err = |message: String| DataError {
            file: file.to_string(),
            line: None,
            column: Some("t".into()),
            message,
        };
        if !(a.is_finite() && b.is_finite() && a < b) {
            return Err(err(format!("window {a},{b} must be two increasing times")));
        }
        let (Some(&first), Some(&last)) = (self.t.first(), self.t.last()) else {
            return Err(err("the recording has no samples".into()));
        };
        if a > last || b <= first {
            return Err(err(format!(
                "window [{a}, {b}) lies outside the recording (t = {first} … {last} s)"
            )));
        }
        if self.vdot.len() != self.t.len() || self.ppl.len() != self.t.len() {
            return Err(err(format!(
                "the recording's columns differ in length (t {}, flow {}, ppl {})",
                self.t.len(),
                self.vdot.len(),
                self.ppl.len()
            )));
        }
        let keep: Vec<usize> = (0..self.t.len())
            .filter(|&i| self.t.get(i).is_some_and(|&t| t >= a && t < b))
            .collect();
        // Two outputs per sample: 2·samples residuals for `min_points` parameters.
        if 2 * keep.len() < min_points.max(1) || keep.is_empty() {
            return Err(err(format!(
                "{} samples in the window [{a}, {b}) give {} residuals, fewer than the {min_points} fitted parameters",
                keep.len(),
                2 * keep.len()
            )));
        }
        let pick = |v: &[f64]| keep.iter().filter_map(|&i| v.get(i).copied()).collect();
        Ok(Recording {
            t: pick(&self.t),
            vdot: pick(&self.vdot),
            ppl: pick(&self.ppl),
            ignored_columns: self.ignored_columns.clone(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Recording, DataError> {
        Recording::parse("rec.csv", text)
    }

    #[test]
    fn refusals_name_file_line_and_column() {
        let cases: &[(&str, &str)] = &[
            ("t,flow\n0,1\n", "required column 'ppl' is missing"),
            (
                "t,flow,ppl\n0,1,x\n",
                "line 2, column 'ppl': 'x' is not a number",
            ),
            (
                "t,flow,ppl\n0,NaN,1\n",
                "line 2, column 'flow': 'NaN' is not a finite number",
            ),
            (
                "t,flow,ppl\n0,1,1\n0,1,1\n",
                "line 3, column 't': time 0 does not increase",
            ),
            ("t,flow,ppl\n", "no data rows"),
            ("", "empty file"),
            (
                "t,flow,ppl\n0,1\n",
                "line 2: 2 fields where the header has 3",
            ),
            (
                "t,flow[gal/min],ppl\n0,1,1\n",
                "unit 'gal/min' not understood",
            ),
            ("t,flow,ppl\n\0\0\0", "binary data"),
        ];
        for (text, needle) in cases {
            let e = parse(text).unwrap_err().to_string();
            assert!(e.starts_with("rec.csv"), "{e}");
            assert!(e.contains(needle), "{text:?}: {e}");
        }
    }

    #[test]
    fn accepted_variants_give_the_same_recording() {
        let clean = parse("t,flow,ppl\n2.0,10,-1.5\n2.01,12,-1.6\n").unwrap();
        for text in [
            "\u{feff}t,flow,ppl\r\n2.0,10,-1.5\r\n2.01,12,-1.6\r\n",
            "t, flow, ppl\n2.0, 10, -1.5\n2.01, 12, -1.6\n",
            "ppl,t,flow\n-1.5,2.0,10\n-1.6,2.01,12\n",
            "t[s],flow[L/s],ppl[cmH2O]\n2.0,0.010,-1.5\n2.01,0.012,-1.6\n",
        ] {
            let r = parse(text).unwrap();
            assert_eq!(r.t, clean.t, "{text:?}");
            for (a, b) in r.vdot.iter().zip(&clean.vdot) {
                assert!((a - b).abs() < 1e-12, "{text:?}");
            }
            assert_eq!(r.ppl, clean.ppl, "{text:?}");
        }
        let extra = parse("t,flow,ppl,spo2\n2.0,10,-1.5,95\n").unwrap();
        assert_eq!(extra.ignored_columns, vec!["spo2".to_string()]);
    }

    #[test]
    fn windows_are_checked() {
        let r = parse("t,flow,ppl\n2.0,10,-1.5\n2.01,12,-1.6\n2.02,13,-1.7\n").unwrap();
        assert_eq!(r.window("rec.csv", (2.0, 2.015), 1).unwrap().t.len(), 2);
        assert!(
            r.window("rec.csv", (5.0, 6.0), 1)
                .unwrap_err()
                .to_string()
                .contains("outside")
        );
        assert!(
            r.window("rec.csv", (2.0, 4.0), 7)
                .unwrap_err()
                .to_string()
                .contains("fewer than")
        );
    }
}
