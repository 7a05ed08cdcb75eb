//! The PEtab measurement table: one recording per condition.

use super::{ConditionEntry, ProblemError};
use crate::data::{DataError, Recording, Signal};
use std::collections::BTreeMap;
use std::path::Path;

const REQUIRED: [&str; 4] = [
    "observableId",
    "simulationConditionId",
    "time",
    "measurement",
];

/// Reads the table into one recording per condition.
pub(super) fn read(
    path: &Path,
    conditions: &[ConditionEntry],
    recordable: &[&'static str],
) -> Result<BTreeMap<String, Recording>, ProblemError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| {
        DataError::new(
            &file,
            None,
            None,
            format!("cannot read the measurement table: {e}"),
        )
    })?;
    Ok(parse(&file, &text, conditions, recordable)?)
}

/// A measurement: time, value and the line it is on.
type Measured = (f64, f64, usize);

type Rows = BTreeMap<String, BTreeMap<String, Vec<Measured>>>;

/// Parses the table: every row's condition defined, its observable one of `recordable` (the
/// model's signals, flow first), times and values numbers.
pub(super) fn parse(
    file: &str,
    text: &str,
    conditions: &[ConditionEntry],
    recordable: &[&'static str],
) -> Result<BTreeMap<String, Recording>, DataError> {
    let table = crate::data::table::read(file, text, true)?;
    let headers = &table.headers;
    let at = required_columns(file, headers)?;
    let checks = Checks {
        file,
        width: headers.len(),
        conditions,
        recordable,
        at,
    };
    let mut rows: Rows = BTreeMap::new();
    for row in &table.rows {
        let (condition, observable, measured) = checks.row(&row.cells, row.line)?;
        (rows.entry(condition.to_string()).or_default())
            .entry(observable.to_string())
            .or_default()
            .push(measured);
    }
    let ignored: Vec<String> = (headers.iter())
        .filter(|h| !REQUIRED.contains(h))
        .map(str::to_string)
        .collect();
    rows.into_iter()
        .map(|(id, series)| {
            let mut rec = recording(file, &id, series, recordable)?;
            rec.ignored_columns = ignored.clone();
            Ok((id, rec))
        })
        .collect()
}

/// The positions of the [`REQUIRED`] columns in the header.
fn required_columns(file: &str, headers: &csv::StringRecord) -> Result<[usize; 4], DataError> {
    let mut at = [0usize; 4];
    for (slot, name) in at.iter_mut().zip(REQUIRED) {
        *slot = headers.iter().position(|h| h == name).ok_or_else(|| {
            let message = format!(
                "required column '{name}' is missing (a PEtab measurement table has {})",
                REQUIRED.join(", ")
            );
            DataError::new(file, Some(1), Some(name), message)
        })?;
    }
    Ok(at)
}

/// What a row is checked against.
struct Checks<'a> {
    file: &'a str,
    /// The header's number of columns.
    width: usize,
    conditions: &'a [ConditionEntry],
    recordable: &'a [&'static str],
    /// The positions of the [`REQUIRED`] columns.
    at: [usize; 4],
}

impl Checks<'_> {
    /// A row's condition, observable and (time, measurement, line), each checked.
    fn row<'r>(
        &self,
        record: &'r csv::StringRecord,
        line: usize,
    ) -> Result<(&'r str, &'r str, Measured), DataError> {
        let err = |column: &str, message: String| {
            DataError::new(self.file, Some(line), Some(column), message)
        };
        if record.len() != self.width {
            let message = format!(
                "{} fields where the header has {}",
                record.len(),
                self.width
            );
            return Err(DataError::new(self.file, Some(line), None, message));
        }
        let field = |k: usize| record.get(self.at[k]).unwrap_or("");
        let (observable, condition) = (field(0), field(1));
        if !self.recordable.contains(&observable) {
            let known = self.recordable.join(", ");
            let message = format!("unknown observable '{observable}' (known: {known})");
            return Err(err("observableId", message));
        }
        if !self.conditions.iter().any(|c| c.id == condition) {
            let ids: Vec<&str> = self.conditions.iter().map(|c| c.id.as_str()).collect();
            return Err(err(
                "simulationConditionId",
                format!(
                    "condition '{condition}' is not defined by the problem (its conditions: {})",
                    ids.join(", ")
                ),
            ));
        }
        let number = |k: usize, name: &str| {
            let v = field(k);
            (v.parse::<f64>().ok().filter(|x| x.is_finite()))
                .ok_or_else(|| err(name, format!("'{v}' is not a finite number")))
        };
        let (t, y) = (number(2, "time")?, number(3, "measurement")?);
        if t < 0.0 {
            let message = format!("time {t} is before t = 0, where every condition's solve starts");
            return Err(err("time", message));
        }
        Ok((condition, observable, (t, y, line)))
    }
}

/// One condition's rows as a recording: flow required, every observable at the same times,
/// the signals in the model's order.
fn recording(
    file: &str,
    id: &str,
    mut series: BTreeMap<String, Vec<Measured>>,
    recordable: &[&'static str],
) -> Result<Recording, DataError> {
    let err = |line: Option<usize>, message: String| {
        DataError::new(
            file,
            line,
            Some("time"),
            format!("condition {id}: {message}"),
        )
    };
    for rows in series.values_mut() {
        rows.sort_by(|a, b| a.0.total_cmp(&b.0));
        if let Some(w) = rows.windows(2).find(|w| w[0].0 == w[1].0) {
            return Err(err(
                Some(w[1].2),
                format!(
                    "two measurements at t = {} (lines {} and {})",
                    w[0].0, w[0].2, w[1].2
                ),
            ));
        }
    }
    let Some(flow) = series.remove("flow") else {
        return Err(err(None, "has no 'flow' rows".into()));
    };
    let t: Vec<f64> = flow.iter().map(|r| r.0).collect();
    let values = |rows: &[Measured]| rows.iter().map(|r| r.1).collect();
    let mut signals = Vec::new();
    for &name in recordable {
        let Some(rows) = series.get(name) else {
            continue;
        };
        if rows.len() != t.len() || rows.iter().zip(&t).any(|(r, t)| r.0 != *t) {
            return Err(err(
                None,
                format!(
                    "its {name} is measured at other times than its flow ({} against {} rows): \
                     every observable of a condition must share the times",
                    rows.len(),
                    t.len()
                ),
            ));
        }
        signals.push(Signal {
            name,
            values: values(rows),
        });
    }
    if signals.is_empty() {
        return Err(err(
            None,
            format!(
                "has only 'flow' rows: a recording holds flow and at least one of {}",
                recordable.get(1..).unwrap_or(&[]).join(", ")
            ),
        ));
    }
    Ok(Recording {
        vdot: values(&flow),
        signals,
        t,
        ignored_columns: Vec::new(),
        annotations: Vec::new(),
    })
}
