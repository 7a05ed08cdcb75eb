//! Which channels of an EDF file are the recording's signals, and the recording they make.
//!
//! ```
//! use neolung::data::Recording;
//! use neolung::data::channels::ChannelMap;
//! use neolung::data::edf::{self, Edf};
//! let flow: Vec<f64> = (0..20).map(|i| 0.01 * i as f64).collect();
//! let pes: Vec<f64> = (0..10).map(|i| -(i as f64)).collect();
//! let bytes = edf::write(&[("Flow", "L/s", 20, &flow), ("Pes", "hPa", 10, &pes)], 1.0);
//! let map = ChannelMap::parse("flow=Flow,ppl=Pes").unwrap();
//! let r = Recording::from_edf("rec.edf", &Edf::parse(&bytes).unwrap(), &map).unwrap();
//! assert_eq!(r.t.len(), 19); // 20 Hz flow, 10 Hz pressure: the last flow sample follows the last pressure sample
//! assert!((r.vdot[2] - 20.0).abs() < 0.01); // L/s → ml/s
//! assert!((r.signal("ppl").unwrap()[1] - -0.5 * 1.0197).abs() < 1e-3); // hPa → cmH2O, halfway between samples
//! ```

use super::edf::{Channel, Edf};
use super::{DataError, Recording, SIGNALS, Signal, unit_factor};

/// The signal each channel label stands for, with a unit where the file's is missing or wrong:
/// `flow=Flow,ppl=Pes[hPa],volume=Vol`. A signal not listed is taken from a channel labelled
/// with its own name (`flow`, `ppl`, `vrc`, `vab`, `volume`, compared without case), if any.
///
/// ```
/// use neolung::data::channels::ChannelMap;
/// let m = ChannelMap::parse("flow=Flow, ppl=Pes [hPa]").unwrap();
/// assert_eq!(m.entries[1], ("ppl".to_string(), "Pes".to_string(), Some("hPa".to_string())));
/// assert!(ChannelMap::parse("pressure=Pes").is_err()); // not a signal
/// assert!(ChannelMap::parse("flow").is_err());
/// ```
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ChannelMap {
    /// (signal, channel label, unit that overrides the file's).
    pub entries: Vec<(String, String, Option<String>)>,
}

/// The signal names a channel may stand for: `flow`, then [`SIGNALS`]'.
fn signal_names() -> impl Iterator<Item = &'static str> {
    std::iter::once("flow").chain(SIGNALS.iter().map(|(n, _)| *n))
}

impl ChannelMap {
    /// Parses `SIGNAL=LABEL[UNIT],...` (`--channels`).
    ///
    /// ```
    /// use neolung::data::channels::ChannelMap;
    /// assert_eq!(ChannelMap::parse("").unwrap(), ChannelMap::default());
    /// assert!(ChannelMap::parse("flow=A,flow=B").is_err()); // one channel per signal
    /// ```
    pub fn parse(text: &str) -> Result<ChannelMap, DataError> {
        let err = |m: String| DataError::new("--channels", None, None, m);
        let mut entries: Vec<(String, String, Option<String>)> = Vec::new();
        for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let Some((signal, label)) = item.split_once('=') else {
                return Err(err(format!("'{item}' must be SIGNAL=LABEL")));
            };
            let signal = signal.trim().to_ascii_lowercase();
            let Some(name) = signal_names().find(|n| *n == signal) else {
                let known: Vec<&str> = signal_names().collect();
                return Err(err(format!(
                    "'{signal}' is not a signal; use {}",
                    known.join(", ")
                )));
            };
            if entries.iter().any(|(s, _, _)| s == name) {
                return Err(err(format!("'{name}' is given twice")));
            }
            let (label, unit) = match (label.find('['), label.rfind(']')) {
                (Some(a), Some(b)) if b > a => (
                    label.get(..a).unwrap_or_default(),
                    label.get(a + 1..b).map(|u| u.trim().to_string()),
                ),
                _ => (label, None),
            };
            if label.trim().is_empty() {
                return Err(err(format!("'{item}' names no channel label")));
            }
            entries.push((name.to_string(), label.trim().to_string(), unit));
        }
        Ok(ChannelMap { entries })
    }

    /// The channel of `edf` that is `signal`, with its unit: the listed label (refused where the
    /// file has no such channel), else a channel labelled `signal`, else none.
    fn pick<'e>(
        &self,
        file: &str,
        edf: &'e Edf,
        signal: &str,
    ) -> Result<Option<(&'e Channel, String)>, DataError> {
        let listed = self.entries.iter().find(|(s, _, _)| s == signal);
        let label = listed.map_or(signal, |(_, l, _)| l.as_str());
        let Some(c) = edf.channel(label) else {
            if listed.is_none() {
                return Ok(None);
            }
            let labels: Vec<&str> = edf.channels.iter().map(|c| c.label.as_str()).collect();
            let message = format!(
                "no channel labelled '{label}' (for {signal}); the file's channels: {}",
                labels.join(", ")
            );
            return Err(DataError::new(file, None, Some(label), message));
        };
        let unit = listed
            .and_then(|(_, _, u)| u.clone())
            .unwrap_or_else(|| c.unit.clone());
        Ok(Some((c, unit)))
    }
}

/// `channel`'s values at `times` in the model's unit of `signal`, linearly interpolated; `None`
/// at a time outside its samples or across a gap between its records.
fn resampled(
    file: &str,
    signal: &str,
    (channel, unit): (&Channel, String),
    times: &[f64],
) -> Result<Vec<Option<f64>>, DataError> {
    let factor = unit_factor(signal, &unit).map_err(|m| {
        let message = format!("channel '{}' ({signal}): {m}", channel.label);
        DataError::new(file, None, Some(&channel.label), message)
    })?;
    let (ts, vs) = (&channel.times, &channel.values);
    let gap = 1.5 / channel.rate;
    let mut j = 0;
    let out = times.iter().map(|&t| {
        while ts.get(j + 1).is_some_and(|&next| next <= t) {
            j += 1;
        }
        let (t0, v0) = (*ts.get(j)?, *vs.get(j)?);
        if t == t0 {
            return Some(v0 * factor);
        }
        let (t1, v1) = (*ts.get(j + 1)?, *vs.get(j + 1)?);
        (t > t0 && t1 - t0 <= gap).then(|| (v0 + (v1 - v0) * (t - t0) / (t1 - t0)) * factor)
    });
    Ok(out.collect())
}

impl Recording {
    /// The recording an EDF file holds: the flow channel's samples, with every other signal
    /// found (by `map`, else by its name) interpolated linearly to the flow's times where its
    /// rate differs. Flow samples that another signal does not reach (past its last sample, or
    /// across a gap of EDF+D) are left out. Units are converted to the model's (L/s, l/min,
    /// ml/s; cmH2O, hPa, mbar, kPa, mmHg; ml, L); the annotations are kept.
    ///
    /// ```
    /// use neolung::data::Recording;
    /// use neolung::data::channels::ChannelMap;
    /// use neolung::data::edf::{self, Edf};
    /// let (flow, pes) = (("Flow", "m3/h", 2, &[0.0, 1.0][..]), ("Pes", "cmH2O", 2, &[-1.0, -2.0][..]));
    /// let edf = Edf::parse(&edf::write(&[flow, pes, ("ECG", "mV", 2, &[0.0, 1.0])], 1.0)).unwrap();
    /// let e = Recording::from_edf("r.edf", &edf, &ChannelMap::parse("ppl=Pes").unwrap()).unwrap_err();
    /// assert!(e.to_string().contains("unit 'm3/h' not understood"));
    /// let ok = ChannelMap::parse("flow=Flow[L/s],ppl=Pes").unwrap(); // the unit where the file's is wrong
    /// let r = Recording::from_edf("r.edf", &edf, &ok).unwrap();
    /// assert_eq!((r.vdot[1], r.ignored_columns.clone()), (1000.0, vec!["ECG".to_string()]));
    /// let e = Recording::from_edf("r.edf", &edf, &ChannelMap::parse("flow=Flow[L/s]").unwrap()).unwrap_err();
    /// assert!(e.to_string().contains("no channel besides the flow"));
    /// ```
    pub fn from_edf(file: &str, edf: &Edf, map: &ChannelMap) -> Result<Recording, DataError> {
        let Some(flow) = map.pick(file, edf, "flow")? else {
            let labels: Vec<&str> = edf.channels.iter().map(|c| c.label.as_str()).collect();
            let message = format!(
                "no flow channel: name it with --channels flow=LABEL (the file's channels: {})",
                labels.join(", ")
            );
            return Err(DataError::new(file, None, None, message));
        };
        let times = flow.0.times.clone();
        let mut used = vec![flow.0.label.as_str()];
        let vdot = resampled(file, "flow", flow, &times)?;
        let mut columns = Vec::new();
        for (name, _) in SIGNALS {
            if let Some(c) = map.pick(file, edf, name)? {
                used.push(c.0.label.as_str());
                columns.push((name, resampled(file, name, c, &times)?));
            }
        }
        let ignored: Vec<String> = (edf.channels.iter())
            .filter(|c| !used.contains(&c.label.as_str()))
            .map(|c| c.label.clone())
            .collect();
        if columns.is_empty() {
            let message = format!(
                "no channel besides the flow: name ppl, vrc, vab or volume with --channels \
                 SIGNAL=LABEL (the file's other channels: {})",
                ignored.join(", ")
            );
            return Err(DataError::new(file, None, None, message));
        }
        let keep: Vec<usize> = (0..times.len())
            .filter(|&i| {
                std::iter::once(&vdot)
                    .chain(columns.iter().map(|(_, c)| c))
                    .all(|c| c.get(i).copied().flatten().is_some())
            })
            .collect();
        let pick = |c: &[Option<f64>]| {
            keep.iter()
                .filter_map(|&i| c.get(i).copied().flatten())
                .collect()
        };
        let t = keep.iter().filter_map(|&i| times.get(i).copied()).collect();
        let signals = (columns.iter())
            .map(|(name, c)| Signal {
                name,
                values: pick(c),
            })
            .collect();
        let mut r = Recording::from_columns(file, t, pick(&vdot), signals)?;
        r.annotations = edf.annotations.clone();
        r.ignored_columns = ignored;
        Ok(r)
    }
}
