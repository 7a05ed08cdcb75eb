//! Clinical recordings: airflow and the other recorded signals against time, read from CSV or
//! from EDF/EDF+ files ([`edf`], [`channels`]).
//!
//! Required columns `t` (s) and `flow` (ml/s), and at least one of the other signals
//! ([`SIGNALS`]): `ppl` (cmH2O), the rib-cage and abdominal volumes of respiratory inductance
//! plethysmography `vrc` and `vab` (ml), and `volume` (ml, the lung volume relative to FRC, as
//! inductance plethysmography records it). Columns are in any order, each optionally with a unit
//! in brackets: `flow[ml/s]`, `flow[L/s]` (converted to ml/s), `ppl[cmH2O]`, `t[s]`,
//! `volume[L]`, or in a units row below the header (`s,L/s,hPa`; see [`unit_factor`] for the
//! units understood). A model fits the signals it observes ([`Recording::observations_for`]). Extra
//! columns are ignored (and reported). Every refusal names the file, the line and the column.
//!
//! ```
//! use neolung::data::Recording;
//! let r = Recording::parse("in.csv", "t,flow[L/s],ppl\n2.0,0.01,-1.5\n2.01,0.012,-1.6\n").unwrap();
//! assert_eq!(r.vdot, vec![10.0, 12.0]);
//! assert_eq!(r.signal("ppl").unwrap(), [-1.5, -1.6]);
//! ```

use crate::fit::Observations;
use std::path::Path;

pub mod channels;
pub mod edf;
pub mod exclude;
pub(crate) mod table;
pub use edf::Annotation;
pub use table::DataError;

/// The signals a recording can hold besides `t` and `flow`, in the order a recording keeps
/// them, each with the units its column may name and their factors to the model's unit.
///
/// ```
/// use neolung::data::SIGNALS;
/// assert_eq!(SIGNALS.map(|(name, _)| name), ["ppl", "vrc", "vab", "volume"]);
/// ```
pub const SIGNALS: [(&str, &[(&str, f64)]); 4] = [
    ("ppl", PRESSURE_UNITS),
    ("vrc", VOLUME_UNITS),
    ("vab", VOLUME_UNITS),
    ("volume", VOLUME_UNITS),
];

/// 1 cmH2O in Pa (the conventional water column at 4 °C and standard gravity).
const CMH2O_PA: f64 = 98.0665;
const PRESSURE_UNITS: &[(&str, f64)] = &[
    ("cmh2o", 1.0),
    ("hpa", 100.0 / CMH2O_PA),
    ("mbar", 100.0 / CMH2O_PA),
    ("kpa", 1000.0 / CMH2O_PA),
    ("pa", 1.0 / CMH2O_PA),
    ("mmhg", 133.322_387_415 / CMH2O_PA),
];
const VOLUME_UNITS: &[(&str, f64)] = &[("ml", 1.0), ("l", 1000.0)];
const TIME_UNITS: &[(&str, f64)] = &[("s", 1.0), ("ms", 1e-3)];
const FLOW_UNITS: &[(&str, f64)] = &[
    ("ml/s", 1.0),
    ("l/s", 1000.0),
    ("l/min", 1000.0 / 60.0),
    ("ml/min", 1.0 / 60.0),
];

/// The factor from `unit` (compared without case or spaces) to the model's unit of `signal`
/// (`t` s, `flow` ml/s, `ppl` cmH2O, `vrc`/`vab`/`volume` ml); the refusal names the units
/// understood.
///
/// ```
/// use neolung::data::unit_factor;
/// assert_eq!(unit_factor("flow", "L/s"), Ok(1000.0));
/// assert!((unit_factor("ppl", "hPa").unwrap() - 1.019716).abs() < 1e-6);
/// assert!(unit_factor("ppl", "ml").unwrap_err().contains("use cmh2o, hpa, mbar"));
/// ```
pub fn unit_factor(signal: &str, unit: &str) -> Result<f64, String> {
    let units = match signal {
        "t" => TIME_UNITS,
        "flow" => FLOW_UNITS,
        _ => SIGNALS
            .iter()
            .find(|(n, _)| *n == signal)
            .map_or(&[][..], |(_, u)| u),
    };
    let u: String = unit
        .chars()
        .filter(|c| !c.is_whitespace())
        .collect::<String>()
        .to_ascii_lowercase();
    match units.iter().find(|(name, _)| *name == u) {
        Some((_, f)) => Ok(*f),
        None => {
            let known: Vec<&str> = units.iter().map(|(u, _)| *u).collect();
            let (last, rest) = known.split_last().map_or(("", &[][..]), |(l, r)| (*l, r));
            let list = match rest.is_empty() {
                true => last.to_string(),
                false => format!("{} or {last}", rest.join(", ")),
            };
            Err(format!("unit '{unit}' not understood; use {list}"))
        }
    }
}

/// One recorded signal besides the flow.
///
/// ```
/// use neolung::data::Recording;
/// let r = Recording::parse("r.csv", "t,flow,vrc[L]\n0,1,0.002\n").unwrap();
/// assert_eq!((r.signals[0].name, r.signals[0].values[0]), ("vrc", 2.0)); // in ml
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Signal {
    /// Its name, one of [`SIGNALS`]'.
    pub name: &'static str,
    /// Its values, one per time, in the model's unit.
    pub values: Vec<f64>,
}

/// A recording: strictly increasing times with airflow and other signals.
///
/// ```
/// use neolung::data::Recording;
/// let r = Recording::parse("r.csv", "ppl,t,flow,note\n-1.5,2.0,10,a\n-1.6,2.01,12,b\n").unwrap();
/// assert_eq!(r.t, vec![2.0, 2.01]);
/// assert_eq!(r.signal("ppl").unwrap(), [-1.5, -1.6]);
/// assert_eq!(r.ignored_columns, vec!["note".to_string()]);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Recording {
    /// Times (s), strictly increasing.
    pub t: Vec<f64>,
    /// Airflow (ml/s).
    pub vdot: Vec<f64>,
    /// The other signals recorded, in the order of [`SIGNALS`].
    pub signals: Vec<Signal>,
    /// Columns present but not used.
    pub ignored_columns: Vec<String>,
    /// The file's annotations (EDF+), with onsets on the recording's clock.
    pub annotations: Vec<Annotation>,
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

/// A column the reader takes: its signal name, position and unit factor.
#[derive(Clone, Copy, Debug)]
struct Column {
    name: &'static str,
    index: usize,
    factor: f64,
}

/// The signals of a recording that a model observes, as its observations.
///
/// ```
/// use neolung::data::Recording;
/// let r = Recording::parse("r.csv", "t,flow,vrc,ppl\n2,1,3,-2\n").unwrap();
/// let o = r.observations_for(&["flow", "ppl", "volume"]).unwrap();
/// assert_eq!((o.keep.clone(), o.unused.clone()), (vec![0, 1], vec!["vrc"]));
/// assert_eq!(o.observations.y, [[1.0], [-2.0]]);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Observed {
    /// Flow first, then the observed signals in the model's order.
    pub observations: Observations,
    /// Each observed series' position in the model's recordable signals.
    pub keep: Vec<usize>,
    /// The recorded signals the model does not observe.
    pub unused: Vec<&'static str>,
}

impl Recording {
    /// The recorded values of signal `name` (`ppl`, `vrc`, `vab` or `volume`), where recorded.
    ///
    /// ```
    /// use neolung::data::Recording;
    /// let r = Recording::parse("r.csv", "t,flow,ppl\n2,1,-2\n").unwrap();
    /// assert_eq!(r.signal("ppl"), Some(&[-2.0][..]));
    /// assert_eq!(r.signal("volume"), None);
    /// ```
    pub fn signal(&self, name: &str) -> Option<&[f64]> {
        (self.signals.iter())
            .find(|s| s.name == name)
            .map(|s| s.values.as_slice())
    }

    /// The flow and every recorded signal, in the order of [`SIGNALS`] (a model observing
    /// exactly these fits them as they are; others take [`observations_for`](Self::observations_for)).
    ///
    /// ```
    /// use neolung::data::Recording;
    /// let r = Recording::parse("r.csv", "t,ppl,flow\n2,-3,1\n").unwrap();
    /// assert_eq!(r.observations().y, [[1.0], [-3.0]]);
    /// ```
    pub fn observations(&self) -> Observations {
        let mut y = vec![self.vdot.clone()];
        y.extend(self.signals.iter().map(|s| s.values.clone()));
        Observations {
            t: self.t.clone(),
            y,
        }
    }

    /// [`observations_for`](Self::observations_for) a model's `recordable` signals, refused
    /// unless each of `required` is recorded; `file` names the recording in errors.
    ///
    /// ```
    /// use neolung::data::Recording;
    /// let r = Recording::parse("r.csv", "t,flow,ppl,volume\n2,1,-3,4\n").unwrap();
    /// let o = r.observed_by("r.csv", &["flow", "ppl", "volume"], &["ppl"]).unwrap();
    /// assert_eq!(o.keep, [0, 1, 2]);
    /// assert!(r.observed_by("r.csv", &["flow", "vrc"], &["vrc"]).is_err());
    /// ```
    pub fn observed_by(
        &self,
        file: &str,
        recordable: &[&str],
        required: &[&str],
    ) -> Result<Observed, DataError> {
        self.require(file, required)?;
        self.observations_for(recordable).map_err(|e| DataError {
            file: file.to_string(),
            ..e
        })
    }

    /// Refuses a recording without each of the signals `names`, as a fit that needs them does.
    ///
    /// ```
    /// use neolung::data::Recording;
    /// let r = Recording::parse("r.csv", "t,flow,volume\n2,1,3\n").unwrap();
    /// assert!(r.require("r.csv", &["volume"]).is_ok());
    /// let e = r.require("r.csv", &["ppl"]).unwrap_err();
    /// assert_eq!(e.to_string(), "r.csv, column 'ppl': required column 'ppl' is missing (recorded: t, flow, volume)");
    /// ```
    pub fn require(&self, file: &str, names: &[&str]) -> Result<(), DataError> {
        match names.iter().find(|n| self.signal(n).is_none()) {
            None => Ok(()),
            Some(name) => {
                let recorded: Vec<&str> = ["t", "flow"]
                    .into_iter()
                    .chain(self.signals.iter().map(|s| s.name))
                    .collect();
                let message = format!(
                    "required column '{name}' is missing (recorded: {})",
                    recorded.join(", ")
                );
                Err(DataError::new(file, None, Some(name), message))
            }
        }
    }

    /// The flow and the signals a model observes, `recordable` naming its observables in its
    /// order (flow first, as [`Catalogued::RECORDABLE`]); refused where the model observes
    /// none of the recorded signals besides the flow.
    ///
    /// [`Catalogued::RECORDABLE`]: crate::models::catalogue::Catalogued::RECORDABLE
    ///
    /// ```
    /// use neolung::data::Recording;
    /// let r = Recording::parse("r.csv", "t,flow,vrc,vab\n2,1,3,4\n").unwrap();
    /// let taa = r.observations_for(&["flow", "ppl", "vrc", "vab", "volume"]).unwrap();
    /// assert_eq!(taa.keep, [0, 2, 3]);
    /// let e = r.observations_for(&["flow", "ppl", "volume"]).unwrap_err();
    /// assert!(e.to_string().contains("observes none of vrc, vab"));
    /// ```
    pub fn observations_for(&self, recordable: &[&str]) -> Result<Observed, DataError> {
        let mut y = vec![self.vdot.clone()];
        let mut keep = vec![0];
        for (k, name) in recordable.iter().enumerate().skip(1) {
            if let Some(values) = self.signal(name) {
                y.push(values.to_vec());
                keep.push(k);
            }
        }
        let unused: Vec<&'static str> = (self.signals.iter())
            .map(|s| s.name)
            .filter(|n| !recordable.contains(n))
            .collect();
        if keep.len() == 1 {
            let recorded: Vec<&str> = self.signals.iter().map(|s| s.name).collect();
            return Err(DataError::new(
                "the recording",
                None,
                None,
                format!(
                    "the model observes none of {} (besides flow, it observes {})",
                    recorded.join(", "),
                    recordable.get(1..).unwrap_or(&[]).join(", ")
                ),
            ));
        }
        let observations = Observations {
            t: self.t.clone(),
            y,
        };
        Ok(Observed {
            observations,
            keep,
            unused,
        })
    }

    /// A recording of a model's observations `o`, named by the signals they are (`names`, one
    /// per series, flow first).
    ///
    /// ```
    /// use neolung::data::Recording;
    /// use neolung::fit::Observations;
    /// let o = Observations { t: vec![2.0], y: vec![vec![1.0], vec![-3.0]] };
    /// assert_eq!(Recording::from_observations(o, &["flow", "ppl"]).signal("ppl").unwrap(), [-3.0]);
    /// ```
    pub fn from_observations(o: Observations, names: &[&str]) -> Recording {
        let mut series = o.y.into_iter();
        let vdot = series.next().unwrap_or_default();
        let signals = (names.iter().skip(1).zip(series))
            .filter_map(|(name, values)| {
                let name = SIGNALS.iter().find(|(n, _)| n == name)?.0;
                Some(Signal { name, values })
            })
            .collect();
        Recording {
            t: o.t,
            vdot,
            signals,
            ignored_columns: Vec::new(),
            annotations: Vec::new(),
        }
    }

    /// A recording from columns already in memory (s, ml/s, and each signal in its model unit),
    /// held to what [`parse`](Self::parse) requires of a file: equal lengths, at least one
    /// sample, finite values, times non-negative and increasing. `source` names them in errors;
    /// a column's problem names the column and the sample (0-based).
    ///
    /// ```
    /// use neolung::data::{Recording, Signal};
    /// let ppl = |values| vec![Signal { name: "ppl", values }];
    /// let r = Recording::from_columns("arrays", vec![2.0, 2.01], vec![10.0, 12.0], ppl(vec![-1.5, -1.6])).unwrap();
    /// assert_eq!(r.signal("ppl").unwrap(), [-1.5, -1.6]);
    /// let e = Recording::from_columns("arrays", vec![2.0, 2.0], vec![1.0; 2], ppl(vec![1.0; 2])).unwrap_err();
    /// assert_eq!(e.to_string(), "arrays, column 't': sample 1: time 2 does not increase (previous 2)");
    /// assert!(Recording::from_columns("arrays", vec![2.0], vec![f64::NAN], ppl(vec![1.0])).is_err());
    /// ```
    pub fn from_columns(
        source: &str,
        t: Vec<f64>,
        vdot: Vec<f64>,
        mut signals: Vec<Signal>,
    ) -> Result<Recording, DataError> {
        let err =
            |column: &str, message: String| DataError::new(source, None, Some(column), message);
        if t.is_empty() {
            return Err(err("t", "no samples".into()));
        }
        signals.sort_by_key(|s| SIGNALS.iter().position(|(n, _)| *n == s.name));
        let columns =
            std::iter::once(("flow", &vdot)).chain(signals.iter().map(|s| (s.name, &s.values)));
        for (name, c) in columns {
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
            signals,
            ignored_columns: Vec::new(),
            annotations: Vec::new(),
        })
    }

    /// Reads a recording from a CSV file, or from an EDF/EDF+ file (by its `.edf` extension or
    /// its header), whose channels are found by their names ([`Recording::read_with`] names
    /// them otherwise).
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
        Recording::read_with(path, &channels::ChannelMap::default())
    }

    /// [`Recording::read`], an EDF file's signals taken from the channels `map` names.
    ///
    /// ```
    /// use neolung::data::{Recording, channels::ChannelMap, edf};
    /// let dir = tempfile::tempdir().unwrap();
    /// let path = dir.path().join("rec.edf");
    /// let flow: Vec<f64> = (0..10).map(|i| 0.01 * i as f64).collect();
    /// std::fs::write(&path, edf::write(&[("Airflow", "L/s", 10, &flow), ("Pes", "cmH2O", 10, &flow)], 1.0)).unwrap();
    /// let map = ChannelMap::parse("flow=Airflow,ppl=Pes").unwrap();
    /// assert_eq!(Recording::read_with(&path, &map).unwrap().t.len(), 10);
    /// let e = Recording::read(&path).unwrap_err(); // no channel is labelled flow
    /// assert!(e.to_string().contains("no flow channel"));
    /// ```
    pub fn read_with(path: &Path, map: &channels::ChannelMap) -> Result<Recording, DataError> {
        let file = path.display().to_string();
        let bytes = std::fs::read(path)
            .map_err(|e| DataError::new(&file, None, None, format!("cannot read: {e}")))?;
        let is_edf = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("edf"))
            || bytes.starts_with(b"0       ");
        if !is_edf {
            if !map.entries.is_empty() {
                let names: Vec<&str> = SIGNALS.iter().map(|(n, _)| *n).collect();
                let message = format!(
                    "--channels names the channels of an EDF file; a CSV's columns are named t, \
                     flow, {}",
                    names.join(", ")
                );
                return Err(DataError::new(&file, None, None, message));
            }
            return Recording::from_bytes(&file, &bytes);
        }
        let edf = edf::Edf::parse(&bytes).map_err(|e| DataError::edf(&file, e))?;
        Recording::from_edf(&file, &edf, map)
    }

    /// The stretches of the annotations whose text contains `pattern` (without case), for
    /// [`Recording::without`]; refused where such an annotation has no duration.
    ///
    /// ```
    /// use neolung::data::{Annotation, Recording};
    /// let mut r = Recording::parse("r.csv", "t,flow,ppl\n0,1,-1\n1,2,-2\n").unwrap();
    /// r.annotations = vec![Annotation { onset: 0.5, duration: Some(0.2), text: "Movement artefact".into() }];
    /// assert_eq!(r.annotated("r.csv", "ARTEFACT").unwrap(), vec![(0.5, 0.7)]);
    /// assert!(r.annotated("r.csv", "apnea").unwrap().is_empty());
    /// ```
    pub fn annotated(&self, file: &str, pattern: &str) -> Result<Vec<(f64, f64)>, DataError> {
        let pattern = pattern.to_lowercase();
        (self.annotations.iter())
            .filter(|a| a.text.to_lowercase().contains(&pattern))
            .map(|a| {
                a.interval().ok_or_else(|| {
                    let message = format!(
                        "annotation '{}' at {} s has no duration: it marks no stretch to exclude",
                        a.text, a.onset
                    );
                    DataError::new(file, None, None, message)
                })
            })
            .collect()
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
        let text = std::str::from_utf8(bytes).map_err(|e| {
            let message = format!("not a UTF-8 text file (byte {})", e.valid_up_to());
            DataError::new(file, None, None, message)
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
    /// let r = Recording::parse("r.csv", "t,flow,ppl\ns,L/min,hPa\n2.0,0.6,-1.5\n").unwrap(); // a units row
    /// assert_eq!(r.vdot, vec![10.0]);
    /// assert!((r.signal("ppl").unwrap()[0] - -1.5 * 1.019716).abs() < 1e-6);
    /// ```
    pub fn parse(file: &str, text: &str) -> Result<Recording, DataError> {
        let err = |line, column, message| DataError::new(file, line, column, message);
        let table = table::read(file, text, true)?;
        let headers = &table.headers;
        if headers.iter().all(|h| h.trim().is_empty()) {
            return Err(err(Some(1), None, "empty file: no header".into()));
        }
        let units_row = (table.rows.first()).filter(|r| is_units_row(&r.cells));
        let columns = columns(file, headers, units_row.map(|r| &r.cells))?;
        let used: Vec<usize> = columns.iter().map(|c| c.index).collect();
        let ignored_columns: Vec<String> = (headers.iter().enumerate())
            .filter(|(i, _)| !used.contains(i))
            .map(|(_, h)| h.to_string())
            .collect();
        let mut series: Vec<Vec<f64>> = vec![Vec::new(); columns.len()];
        for row in table.rows.iter().skip(usize::from(units_row.is_some())) {
            let values = row_values(file, row, headers, &columns)?;
            let previous = series.first().and_then(|t| t.last()).copied();
            let t = values.first().copied();
            check_time(file, row.line, headers, &columns, t, previous)?;
            for (s, v) in series.iter_mut().zip(values) {
                s.push(v);
            }
        }
        let mut series = series.into_iter();
        let (t, vdot) = (
            series.next().unwrap_or_default(),
            series.next().unwrap_or_default(),
        );
        if t.is_empty() {
            return Err(err(None, None, "no data rows (only a header)".into()));
        }
        let signals = (columns.iter().skip(2).zip(series))
            .map(|(c, values)| Signal {
                name: c.name,
                values,
            })
            .collect();
        Ok(Recording {
            t,
            vdot,
            signals,
            ignored_columns,
            annotations: Vec::new(),
        })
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
        let err = |message: String| DataError::new(file, None, Some("t"), message);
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
        let lengths = std::iter::once(("flow", self.vdot.len()))
            .chain(self.signals.iter().map(|s| (s.name, s.values.len())));
        if let Some((name, n)) = lengths.clone().find(|(_, n)| *n != self.t.len()) {
            return Err(err(format!(
                "the recording's columns differ in length (t {}, {name} {n})",
                self.t.len()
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
        let pick =
            |v: &[f64]| -> Vec<f64> { keep.iter().filter_map(|&i| v.get(i).copied()).collect() };
        let times = pick(&self.t);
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
        let signals = (self.signals.iter())
            .map(|s| Signal {
                name: s.name,
                values: pick(&s.values),
            })
            .collect();
        Ok(Recording {
            t: times,
            vdot: pick(&self.vdot),
            signals,
            ignored_columns: self.ignored_columns.clone(),
            annotations: self.annotations.clone(),
        })
    }
}

/// A row of units under the header: no cell a number, some cell not empty.
fn is_units_row(cells: &csv::StringRecord) -> bool {
    let cells = || cells.iter().map(str::trim);
    cells().any(|c| !c.is_empty()) && cells().all(|c| c.parse::<f64>().is_err())
}

/// The columns read: `t` and `flow` (required) and every recorded signal, with their units
/// (in brackets in the header, or in the units row, not both unless they agree).
fn columns(
    file: &str,
    headers: &csv::StringRecord,
    units_row: Option<&csv::StringRecord>,
) -> Result<Vec<Column>, DataError> {
    let split: Vec<(String, Option<String>)> = headers.iter().map(split_unit).collect();
    let listed = || headers.iter().collect::<Vec<_>>().join(", ");
    let column = |name: &'static str| -> Result<Option<Column>, DataError> {
        let Some(index) = split.iter().position(|(n, _)| n == name) else {
            return Ok(None);
        };
        let header = headers.get(index).unwrap_or(name);
        let err = |line, message| DataError::new(file, Some(line), Some(header), message);
        let bracket = split.get(index).and_then(|(_, u)| u.clone());
        let row = (units_row.and_then(|r| r.get(index)))
            .map(str::trim)
            .filter(|u| !u.is_empty());
        let unit = match (bracket, row) {
            (Some(b), Some(r)) if !b.eq_ignore_ascii_case(r) => {
                let message = format!("unit [{b}] in the header but '{r}' in the units row");
                return Err(err(2, message));
            }
            (Some(b), _) => Some((1, b)),
            (None, Some(r)) => Some((2, r.to_string())),
            (None, None) => None,
        };
        let factor = match unit {
            None => 1.0,
            Some((line, u)) => unit_factor(name, &u).map_err(|m| err(line, m))?,
        };
        Ok(Some(Column {
            name,
            index,
            factor,
        }))
    };
    let mut out = Vec::new();
    for name in ["t", "flow"] {
        let c = column(name)?.ok_or_else(|| {
            let message = format!(
                "required column '{name}' is missing (columns: {})",
                listed()
            );
            DataError::new(file, Some(1), Some(name), message)
        })?;
        out.push(c);
    }
    for (name, _) in SIGNALS {
        out.extend(column(name)?);
    }
    if out.len() == 2 {
        let names: Vec<&str> = SIGNALS.iter().map(|(n, _)| *n).collect();
        let message = format!(
            "required column missing: a recording holds t, flow and at least one of {} \
             (columns: {})",
            names.join(", "),
            listed()
        );
        return Err(DataError::new(file, Some(1), None, message));
    }
    Ok(out)
}

/// The values of one data row, in the columns' order and units.
fn row_values(
    file: &str,
    row: &table::Row,
    headers: &csv::StringRecord,
    columns: &[Column],
) -> Result<Vec<f64>, DataError> {
    let (line, rec) = (row.line, &row.cells);
    let err = |column: Option<&str>, message| DataError::new(file, Some(line), column, message);
    if rec.len() != headers.len() {
        let message = format!(
            "{} fields where the header has {}",
            rec.len(),
            headers.len()
        );
        return Err(err(None, message));
    }
    (columns.iter())
        .map(|c| {
            let header = headers.get(c.index).unwrap_or(c.name);
            let cell = rec.get(c.index).unwrap_or("");
            let x: f64 = (cell.parse())
                .map_err(|_| err(Some(header), format!("'{cell}' is not a number")))?;
            if !x.is_finite() {
                let every = if matches!(c.name, "t" | "flow") {
                    ""
                } else {
                    " (a signal must be recorded at every sample)"
                };
                return Err(err(
                    Some(header),
                    format!("'{cell}' is not a finite number{every}"),
                ));
            }
            Ok(x * c.factor)
        })
        .collect()
}

/// A row's time: non-negative and after the previous row's.
fn check_time(
    file: &str,
    line: usize,
    headers: &csv::StringRecord,
    columns: &[Column],
    t: Option<f64>,
    previous: Option<f64>,
) -> Result<(), DataError> {
    let header = (columns.first())
        .and_then(|c| headers.get(c.index))
        .unwrap_or("t");
    let err = |message| Err(DataError::new(file, Some(line), Some(header), message));
    let t = t.unwrap_or(f64::NAN);
    if let Some(prev) = previous
        && t <= prev
    {
        return err(format!("time {t} does not increase (previous {prev})"));
    }
    if t < 0.0 {
        return err(format!("time {t} is negative; the model starts at t = 0"));
    }
    Ok(())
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
            (
                "t,flow\n0,1\n",
                "required column missing: a recording holds t, flow and at least one of ppl, vrc, vab, volume",
            ),
            ("t,ppl\n0,1\n", "required column 'flow' is missing"),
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
            assert_eq!(r.signals, clean.signals, "{text:?}");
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
