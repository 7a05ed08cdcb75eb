//! Clinical recordings: airflow and pleural pressure against time, read from CSV.
//!
//! Required columns `t` (s), `flow` (ml/s) and `ppl` (cmH2O), in any order, each optionally with
//! a unit in brackets: `flow[ml/s]`, `flow[L/s]` (converted to ml/s), `ppl[cmH2O]`, `t[s]`.
//! An optional column `volume` (ml, or `volume[L]`) is the lung volume relative to FRC (as
//! inductance plethysmography records it). Extra columns are ignored (and reported). Every refusal names the file, the line and the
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
    /// Lung volume relative to FRC (ml), where the recording has it.
    pub volume: Option<Vec<f64>>,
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
    /// V̇, P_pl and (where recorded) the volume as the lung model's observations (in its order:
    /// `Vdot`, `Ppl`, `volume`).
    ///
    /// ```
    /// use neolung::data::Recording;
    /// let r = Recording { t: vec![2.0], vdot: vec![1.0], ppl: vec![-3.0], volume: None, ignored_columns: vec![] };
    /// assert_eq!(r.observations().y, [[1.0], [-3.0]]);
    /// ```
    pub fn observations(&self) -> Observations {
        let mut y = vec![self.vdot.clone(), self.ppl.clone()];
        y.extend(self.volume.clone());
        Observations {
            t: self.t.clone(),
            y,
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
            volume: series.next(),
            ignored_columns: Vec::new(),
        }
    }
    /// A recording from columns already in memory (s, ml/s, cmH2O, ml), held to what
    /// [`parse`](Self::parse) requires of a file: equal lengths, at least one sample, finite
    /// values, times non-negative and increasing. `source` names them in errors; a column's
    /// problem names the column and the sample (0-based).
    ///
    /// ```
    /// use neolung::data::Recording;
    /// let r = Recording::from_columns("arrays", vec![2.0, 2.01], vec![10.0, 12.0], vec![-1.5, -1.6], None).unwrap();
    /// assert_eq!(r.ppl, [-1.5, -1.6]);
    /// let e = Recording::from_columns("arrays", vec![2.0, 2.0], vec![1.0; 2], vec![1.0; 2], None).unwrap_err();
    /// assert_eq!(e.to_string(), "arrays, column 't': sample 1: time 2 does not increase (previous 2)");
    /// assert!(Recording::from_columns("arrays", vec![2.0], vec![f64::NAN], vec![1.0], None).is_err());
    /// ```
    pub fn from_columns(
        source: &str,
        t: Vec<f64>,
        vdot: Vec<f64>,
        ppl: Vec<f64>,
        volume: Option<Vec<f64>>,
    ) -> Result<Recording, DataError> {
        let err = |column: &str, message: String| DataError {
            file: source.to_string(),
            line: None,
            column: Some(column.to_string()),
            message,
        };
        if t.is_empty() {
            return Err(err("t", "no samples".into()));
        }
        let columns = [
            ("flow", Some(&vdot)),
            ("ppl", Some(&ppl)),
            ("volume", volume.as_ref()),
        ];
        for (name, column) in columns {
            let Some(c) = column else { continue };
            if c.len() != t.len() {
                let message = format!("{} values for {} times", c.len(), t.len());
                return Err(err(name, message));
            }
            if let Some(i) = c.iter().position(|v| !v.is_finite()) {
                return Err(err(name, format!("sample {i} is not a finite number")));
            }
        }
        for (i, &ti) in t.iter().enumerate() {
            if !(ti.is_finite() && ti >= 0.0) {
                let message = format!("sample {i}: time {ti} is not a finite time ≥ 0");
                return Err(err("t", message));
            }
            if let Some(&prev) = i.checked_sub(1).and_then(|j| t.get(j))
                && ti <= prev
            {
                let message = format!("sample {i}: time {ti} does not increase (previous {prev})");
                return Err(err("t", message));
            }
        }
        Ok(Recording {
            t,
            vdot,
            ppl,
            volume,
            ignored_columns: Vec::new(),
        })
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
        let volume_col = find("volume");
        let volume_factor = match volume_col.and_then(|i| cols.get(i)) {
            Some((_, Some(u))) if u == "l" => 1000.0,
            Some((_, Some(u))) if u != "ml" => {
                return Err(err(
                    Some(1),
                    Some("volume"),
                    format!("unit '{u}' not understood; use ml or l"),
                ));
            }
            _ => 1.0,
        };
        let ignored_columns: Vec<String> = headers
            .iter()
            .enumerate()
            .filter(|(i, _)| !idx.contains(i) && Some(*i) != volume_col)
            .map(|(_, h)| h.to_string())
            .collect();
        let mut out = Recording {
            t: Vec::new(),
            vdot: Vec::new(),
            ppl: Vec::new(),
            volume: volume_col.map(|_| Vec::new()),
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
            if let (Some(i), Some(series)) = (volume_col, out.volume.as_mut()) {
                let header = headers.get(i).unwrap_or("volume");
                let cell = rec.get(i).unwrap_or("");
                let v: f64 = cell.parse().map_err(|_| {
                    err(
                        Some(line),
                        Some(header),
                        format!("'{cell}' is not a number"),
                    )
                })?;
                if !v.is_finite() {
                    return Err(err(
                        Some(line),
                        Some(header),
                        format!(
                            "'{cell}' is not a finite number (a volume must be recorded at every sample)"
                        ),
                    ));
                }
                series.push(v * volume_factor);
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

    /// The samples with `a ≤ t < b`; refused if the window lies outside the recording, if they
    /// are fewer than `needs.samples` (the fitted parameters), or if they cover less than
    /// `needs.span` seconds (one breath period). A sample covers its own sampling interval, so
    /// t = 2.00 … 2.99 s at 100 Hz covers 1.00 s.
    ///
    /// ```
    /// use neolung::data::{Needs, Recording};
    /// let r = Recording::parse("r.csv", "t,flow,ppl\n0,1,-1\n1,2,-2\n2,3,-3\n").unwrap();
    /// let needs = |samples, span| Needs { samples, span };
    /// assert_eq!(r.window("r.csv", (1.0, 2.0), needs(1, 0.0)).unwrap().t, vec![1.0]); // a ≤ t < b
    /// assert!(r.window("r.csv", (5.0, 6.0), needs(1, 1.0)).is_err()); // outside the recording
    /// assert!(r.window("r.csv", (0.0, 2.0), needs(2, 2.0)).is_ok()); // 2 samples, 2 s
    /// assert!(r.window("r.csv", (0.0, 2.0), needs(3, 1.0)).is_err()); // fewer samples than parameters
    /// assert!(r.window("r.csv", (0.0, 2.0), needs(1, 2.5)).is_err()); // shorter than a breath
    /// ```
    pub fn window(
        &self,
        file: &str,
        (a, b): (f64, f64),
        needs: Needs,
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
        if keep.len() < needs.samples.max(1) {
            return Err(err(format!(
                "{} samples in the window [{a}, {b}), fewer than the {} fitted parameters",
                keep.len(),
                needs.samples
            )));
        }
        let times: Vec<f64> = keep
            .iter()
            .filter_map(|&i| self.t.get(i).copied())
            .collect();
        let covered = coverage(&times);
        if covered < needs.span * (1.0 - 1e-9) {
            let (t0, t1) = (times.first().unwrap_or(&a), times.last().unwrap_or(&b));
            return Err(err(format!(
                "the {} samples in the window [{a}, {b}) (t = {t0} … {t1} s) cover {covered:.3} s, \
                 less than one breath period ({:.3} s): a fit needs at least one whole breath",
                keep.len(),
                needs.span
            )));
        }
        let pick = |v: &[f64]| keep.iter().filter_map(|&i| v.get(i).copied()).collect();
        Ok(Recording {
            t: pick(&self.t),
            vdot: pick(&self.vdot),
            ppl: pick(&self.ppl),
            volume: self.volume.as_deref().map(pick),
            ignored_columns: self.ignored_columns.clone(),
        })
    }
}

/// What a fitted window of a recording must hold.
///
/// ```
/// use neolung::data::{Needs, Recording};
/// let r = Recording::parse("r.csv", "t,flow,ppl\n2,1,-1\n3,2,-2\n").unwrap();
/// let one_breath = Needs { samples: 2, span: 2.0 }; // two samples a second apart cover 2 s
/// assert!(r.window("r.csv", (0.0, 5.0), one_breath).is_ok());
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Needs {
    /// At least this many samples (the number of fitted parameters).
    pub samples: usize,
    /// Covering at least this many seconds (one breath period).
    pub span: f64,
}

/// The time that increasing samples cover: first to last, plus one (median) sampling interval.
fn coverage(t: &[f64]) -> f64 {
    let (Some(first), Some(last)) = (t.first(), t.last()) else {
        return 0.0;
    };
    let mut gaps: Vec<f64> = t.iter().zip(t.iter().skip(1)).map(|(a, b)| b - a).collect();
    gaps.sort_by(f64::total_cmp);
    last - first + gaps.get(gaps.len() / 2).copied().unwrap_or(0.0)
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
        let needs = |samples, span| Needs { samples, span };
        let w = r.window("rec.csv", (2.0, 2.015), needs(1, 0.02)).unwrap();
        assert_eq!(w.t.len(), 2);
        let refusal = |window, n: Needs| r.window("rec.csv", window, n).unwrap_err().to_string();
        assert!(refusal((5.0, 6.0), needs(1, 0.01)).contains("outside"));
        assert!(
            refusal((2.0, 4.0), needs(4, 0.01))
                .contains("3 samples in the window [2, 4), fewer than the 4 fitted")
        );
        // Three samples at 100 Hz cover 0.03 s, not a breath of 1 s.
        let e = refusal((2.0, 4.0), needs(1, 1.0));
        assert!(
            e.contains("cover 0.030 s, less than one breath period (1.000 s)"),
            "{e}"
        );
    }

    #[test]
    fn a_sample_covers_its_interval() {
        let t: Vec<f64> = (200..300).map(|i| f64::from(i) * 0.01).collect();
        assert!((coverage(&t) - 1.0).abs() < 1e-12);
        assert_eq!(coverage(&[2.0]), 0.0);
    }
}
