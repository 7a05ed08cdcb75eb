//! EDF and EDF+ files (the European Data Format of Kemp et al. 1992, and its EDF+ extension of
//! 2003), as monitors and polysomnography systems write them.
//!
//! Written here against the specification (edfplus.info): of the crates.io readers, edf-reader
//! is unmaintained (futures 0.1) and edf-rs is pre-release and says it will break. Read: the
//! header, every ordinary signal (16-bit samples scaled to physical values by the header's
//! digital and physical extremes), each signal's own sample rate, EDF+C and EDF+D record
//! onsets, and EDF+ annotations (time-stamped annotation lists, TALs). Every refusal names the
//! field, record or channel. BDF (24-bit) files are refused by their version field.
//!
//! ```
//! use neolung::data::edf::{Edf, Variant};
//! let bytes = neolung::data::edf::write(&[("Flow", "L/s", 10, &[0.0, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.09])], 1.0);
//! let edf = Edf::parse(&bytes).unwrap();
//! assert_eq!((edf.variant, edf.channels[0].rate), (Variant::Edf, 10.0));
//! assert!((edf.channels[0].values[3] - 0.03).abs() <= edf.channels[0].resolution);
//! ```

use std::ops::Range;

/// How long the fixed part of the header is, and each signal's part of it.
const HEADER: usize = 256;

/// The label of EDF+'s annotation signal.
///
/// ```
/// assert_eq!(neolung::data::edf::ANNOTATIONS_LABEL.len(), 15);
/// ```
pub const ANNOTATIONS_LABEL: &str = "EDF Annotations";

/// Which EDF a file is.
///
/// ```
/// use neolung::data::edf::Variant;
/// assert_ne!(Variant::PlusContinuous, Variant::PlusDiscontinuous);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variant {
    /// EDF (1992): records back to back from the start time.
    Edf,
    /// EDF+C: continuous records, with annotations.
    PlusContinuous,
    /// EDF+D: records at the onsets their time-keeping annotations give (gaps allowed).
    PlusDiscontinuous,
}

/// One ordinary signal of an EDF file.
///
/// ```
/// use neolung::data::edf::Edf;
/// let bytes = neolung::data::edf::write(&[("Pes", "cmH2O", 2, &[-1.0, 1.0])], 0.5);
/// let c = &Edf::parse(&bytes).unwrap().channels[0];
/// assert_eq!((c.label.as_str(), c.unit.as_str(), c.rate, c.times.clone()), ("Pes", "cmH2O", 4.0, vec![0.0, 0.25]));
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Channel {
    /// Its label, trimmed.
    pub label: String,
    /// Its physical dimension as written (`L/s`, `cmH2O`, …), trimmed.
    pub unit: String,
    /// Samples per second.
    pub rate: f64,
    /// Each sample's time (s from the file's start).
    pub times: Vec<f64>,
    /// Each sample's physical value.
    pub values: Vec<f64>,
    /// One digital step in physical units: values are exact to half of it.
    pub resolution: f64,
}

/// One EDF+ annotation: its onset and duration (s from the file's start) and text.
///
/// ```
/// use neolung::data::edf::Annotation;
/// let a = Annotation { onset: 3.0, duration: Some(2.0), text: "artefact".into() };
/// assert_eq!(a.interval(), Some((3.0, 5.0)));
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Annotation {
    /// Onset (s from the file's start).
    pub onset: f64,
    /// Duration (s), where the file gives one.
    pub duration: Option<f64>,
    /// Its text.
    pub text: String,
}

impl Annotation {
    /// The stretch it covers, `[onset, onset + duration]`, where it has a duration.
    ///
    /// ```
    /// use neolung::data::edf::Annotation;
    /// let a = Annotation { onset: 3.0, duration: None, text: "sigh".into() };
    /// assert_eq!(a.interval(), None);
    /// ```
    pub fn interval(&self) -> Option<(f64, f64)> {
        self.duration.map(|d| (self.onset, self.onset + d))
    }
}

/// An EDF or EDF+ file read whole.
///
/// ```
/// use neolung::data::edf::Edf;
/// let bytes = neolung::data::edf::write(&[("Flow", "L/s", 1, &[0.5])], 1.0);
/// let edf = Edf::parse(&bytes).unwrap();
/// assert_eq!((edf.records, edf.record_duration), (1, 1.0));
/// assert!(edf.annotations.is_empty());
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Edf {
    /// EDF, EDF+C or EDF+D.
    pub variant: Variant,
    /// The number of data records.
    pub records: usize,
    /// Each data record's duration (s).
    pub record_duration: f64,
    /// The ordinary signals, in the file's order.
    pub channels: Vec<Channel>,
    /// The EDF+ annotations (none in plain EDF), time-keeping ones left out.
    pub annotations: Vec<Annotation>,
}

/// What is wrong with an EDF file.
///
/// ```
/// use neolung::data::edf::{Edf, EdfError};
/// assert!(matches!(Edf::parse(b"0       short"), Err(EdfError::Short { .. })));
/// ```
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum EdfError {
    /// Fewer bytes than the header needs.
    #[error("{len} bytes, fewer than the {needed} of an EDF header")]
    Short {
        /// The file's length.
        len: usize,
        /// The header's length.
        needed: usize,
    },
    /// A header field that is not what EDF allows.
    #[error("header field '{field}'{}: '{value}' {why}", signal.as_ref().map(|s| format!(" of signal {s}")).unwrap_or_default())]
    Header {
        /// The field, as the specification names it.
        field: &'static str,
        /// The signal (1-based number and label), for a signal's field.
        signal: Option<String>,
        /// What it holds.
        value: String,
        /// Why it is refused.
        why: String,
    },
    /// The data records end before the header says.
    #[error(
        "truncated: data record {record} of {records} needs bytes {start} … {end}, the file has {len}"
    )]
    Truncated {
        /// The first incomplete record (1-based).
        record: usize,
        /// The records the header announces.
        records: usize,
        /// Where it starts.
        start: usize,
        /// Where it ends.
        end: usize,
        /// The file's length.
        len: usize,
    },
    /// A time-stamped annotation list that does not follow EDF+.
    #[error("data record {record}: annotation list {tal}: {why}")]
    Annotation {
        /// The record (1-based).
        record: usize,
        /// The list's number in the record (1-based).
        tal: usize,
        /// What is wrong.
        why: String,
    },
}

/// A signal's header, before its samples are read.
struct SignalHeader {
    label: String,
    unit: String,
    physical: (f64, f64),
    digital: (f64, f64),
    samples: usize,
}

impl SignalHeader {
    fn is_annotations(&self) -> bool {
        self.label == ANNOTATIONS_LABEL
    }

    /// Physical per digital unit, and the offset: x = pmin + (d − dmin)·gain.
    fn gain(&self) -> f64 {
        (self.physical.1 - self.physical.0) / (self.digital.1 - self.digital.0)
    }
}

/// The ASCII text of `bytes[range]`, trimmed (refused where it is not printable ASCII).
fn text(bytes: &[u8], range: Range<usize>, field: &'static str) -> Result<String, EdfError> {
    let raw = bytes.get(range).unwrap_or_default();
    match raw.iter().all(|b| (0x20..0x7f).contains(b)) {
        true => Ok(String::from_utf8_lossy(raw).trim().to_string()),
        false => Err(header(
            field,
            None,
            String::from_utf8_lossy(raw).into(),
            "is not printable ASCII",
        )),
    }
}

fn header(field: &'static str, signal: Option<String>, value: String, why: &str) -> EdfError {
    EdfError::Header {
        field,
        signal,
        value,
        why: why.to_string(),
    }
}

/// A numeric header field.
fn number(
    bytes: &[u8],
    range: Range<usize>,
    field: &'static str,
    signal: Option<String>,
) -> Result<f64, EdfError> {
    let s = text(bytes, range, field)?;
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => Err(header(field, signal, s, "is not a number")),
    }
}

/// A whole-number header field, at least `min`.
fn count(
    bytes: &[u8],
    range: Range<usize>,
    field: &'static str,
    signal: Option<String>,
    min: i64,
) -> Result<i64, EdfError> {
    let s = text(bytes, range, field)?;
    match s.parse::<i64>() {
        Ok(n) if n >= min => Ok(n),
        Ok(_) => Err(header(field, signal, s, &format!("must be at least {min}"))),
        Err(_) => Err(header(field, signal, s, "is not a whole number")),
    }
}

/// The fixed header: the variant, the records (−1 where unknown), their duration, the signals.
fn fixed_header(bytes: &[u8]) -> Result<(Variant, i64, f64, usize), EdfError> {
    if bytes.len() < HEADER {
        return Err(EdfError::Short {
            len: bytes.len(),
            needed: HEADER,
        });
    }
    let version = text(bytes, 0..8, "version")?;
    if version != "0" {
        let why = "is not EDF's '0' (BDF files, 24-bit, are not read)";
        return Err(header("version", None, version, why));
    }
    let reserved = text(bytes, 192..236, "reserved")?;
    let variant = match reserved.get(..5) {
        Some("EDF+C") => Variant::PlusContinuous,
        Some("EDF+D") => Variant::PlusDiscontinuous,
        _ => Variant::Edf,
    };
    let records = count(bytes, 236..244, "number of data records", None, -1)?;
    let duration = number(bytes, 244..252, "duration of a data record", None)?;
    if duration <= 0.0 {
        let why = "must be positive (a file of annotations alone holds no recording)";
        return Err(header(
            "duration of a data record",
            None,
            duration.to_string(),
            why,
        ));
    }
    let signals = count(bytes, 252..256, "number of signals", None, 1)?;
    let header_bytes = count(bytes, 184..192, "number of bytes in header record", None, 0)?;
    let expected = HEADER as i64 * (signals + 1);
    if header_bytes != expected {
        let why = format!("differs from 256 × (1 + {signals} signals) = {expected}");
        return Err(header(
            "number of bytes in header record",
            None,
            header_bytes.to_string(),
            &why,
        ));
    }
    Ok((variant, records, duration, signals as usize))
}

/// Signal `i`'s header (of `ns`): each field is a block of `ns` entries of its width.
fn signal_header(bytes: &[u8], ns: usize, i: usize) -> Result<SignalHeader, EdfError> {
    let field = |offset: usize, width: usize| {
        let start = HEADER + ns * offset + i * width;
        start..start + width
    };
    let label = text(bytes, field(0, 16), "label")?;
    let name = Some(format!("{} ('{label}')", i + 1));
    let unit = text(bytes, field(16 + 80, 8), "physical dimension")?;
    let at = |o| field(o, 8);
    let pmin = number(bytes, at(104), "physical minimum", name.clone())?;
    let pmax = number(bytes, at(112), "physical maximum", name.clone())?;
    let dmin = number(bytes, at(120), "digital minimum", name.clone())?;
    let dmax = number(bytes, at(128), "digital maximum", name.clone())?;
    let samples = count(
        bytes,
        field(136 + 80, 8),
        "number of samples in each data record",
        name.clone(),
        1,
    )?;
    if !(dmin < dmax && (-32768.0..=32767.0).contains(&dmin) && dmax <= 32767.0) {
        let why = "digital minimum and maximum must be increasing 16-bit integers";
        return Err(header(
            "digital maximum",
            name,
            format!("{dmin} … {dmax}"),
            why,
        ));
    }
    if pmin == pmax {
        let why = "physical minimum and maximum must differ";
        return Err(header(
            "physical maximum",
            name,
            format!("{pmin} … {pmax}"),
            why,
        ));
    }
    Ok(SignalHeader {
        label,
        unit,
        physical: (pmin, pmax),
        digital: (dmin, dmax),
        samples: samples as usize,
    })
}

impl Edf {
    /// Reads the bytes of an EDF or EDF+ file.
    ///
    /// ```
    /// use neolung::data::edf::{Edf, EdfError};
    /// let mut bytes = neolung::data::edf::write(&[("Flow", "L/s", 4, &[0.0, 0.1, 0.2, 0.3])], 1.0);
    /// bytes.truncate(bytes.len() - 1);
    /// assert!(matches!(Edf::parse(&bytes), Err(EdfError::Truncated { record: 1, .. })));
    /// ```
    pub fn parse(bytes: &[u8]) -> Result<Edf, EdfError> {
        let (variant, records, duration, ns) = fixed_header(bytes)?;
        if bytes.len() < HEADER * (ns + 1) {
            return Err(EdfError::Short {
                len: bytes.len(),
                needed: HEADER * (ns + 1),
            });
        }
        let signals = (0..ns)
            .map(|i| signal_header(bytes, ns, i))
            .collect::<Result<Vec<_>, _>>()?;
        let record_bytes: usize = signals.iter().map(|s| 2 * s.samples).sum();
        let data = HEADER * (ns + 1);
        let available = bytes.len() - data;
        let records = match records {
            -1 => available.div_ceil(record_bytes),
            n => n as usize,
        };
        let end = data + records * record_bytes;
        if bytes.len() < end {
            let record = available / record_bytes + 1;
            let start = data + (record - 1) * record_bytes;
            let (len, end) = (bytes.len(), start + record_bytes);
            return Err(EdfError::Truncated {
                record,
                records,
                start,
                end,
                len,
            });
        }
        let mut reader = Records::new(variant, &signals, duration);
        for r in 0..records {
            let start = data + r * record_bytes;
            reader.record(
                r,
                bytes.get(start..start + record_bytes).unwrap_or_default(),
            )?;
        }
        Ok(Edf {
            variant,
            records,
            record_duration: duration,
            channels: reader.channels,
            annotations: reader.annotations,
        })
    }

    /// The ordinary signal labelled `label` (compared without case), if any.
    ///
    /// ```
    /// use neolung::data::edf::Edf;
    /// let edf = Edf::parse(&neolung::data::edf::write(&[("Flow", "L/s", 1, &[0.5])], 1.0)).unwrap();
    /// assert!(edf.channel("flow").is_some() && edf.channel("Pes").is_none());
    /// ```
    pub fn channel(&self, label: &str) -> Option<&Channel> {
        self.channels
            .iter()
            .find(|c| c.label.eq_ignore_ascii_case(label.trim()))
    }
}

/// The records' samples and annotations, gathered record by record.
struct Records<'h> {
    variant: Variant,
    signals: &'h [SignalHeader],
    duration: f64,
    channels: Vec<Channel>,
    annotations: Vec<Annotation>,
}

impl<'h> Records<'h> {
    fn new(variant: Variant, signals: &'h [SignalHeader], duration: f64) -> Self {
        let channels = (signals.iter().filter(|s| !s.is_annotations()))
            .map(|s| Channel {
                label: s.label.clone(),
                unit: s.unit.clone(),
                rate: s.samples as f64 / duration,
                times: Vec::new(),
                values: Vec::new(),
                resolution: s.gain().abs(),
            })
            .collect();
        Records {
            variant,
            signals,
            duration,
            channels,
            annotations: Vec::new(),
        }
    }

    /// Record `r` (0-based): its onset, its annotations, then each signal's samples.
    fn record(&mut self, r: usize, bytes: &[u8]) -> Result<(), EdfError> {
        let mut kept = None;
        for (s, block) in blocks(self.signals, bytes) {
            if s.is_annotations() && self.variant != Variant::Edf {
                let (keeping, mut found) = tals(r, block)?;
                kept = kept.or(keeping);
                self.annotations.append(&mut found);
            }
        }
        // EDF+ dates each record by its first annotation list, which also carries a start
        // later than the header's by a fraction of a second.
        let onset = kept.unwrap_or(r as f64 * self.duration);
        self.samples(r, bytes, onset)
    }

    fn samples(&mut self, r: usize, bytes: &[u8], onset: f64) -> Result<(), EdfError> {
        let ordinary = blocks(self.signals, bytes).filter(|(s, _)| !s.is_annotations());
        for ((s, block), c) in ordinary.zip(self.channels.iter_mut()) {
            if let Some(prev) = c.times.last()
                && onset <= *prev
            {
                let why = format!(
                    "its onset {onset} s does not follow the previous record's samples (to {prev} s)"
                );
                return Err(EdfError::Annotation {
                    record: r + 1,
                    tal: 1,
                    why,
                });
            }
            let gain = s.gain();
            for (k, pair) in block.chunks_exact(2).enumerate() {
                let &[lo, hi] = pair else { continue };
                let d = f64::from(i16::from_le_bytes([lo, hi]));
                c.times.push(onset + k as f64 / c.rate);
                c.values.push(s.physical.0 + (d - s.digital.0) * gain);
            }
        }
        Ok(())
    }
}

/// Each signal of a data record with its block of samples (2 bytes each), in the file's order.
fn blocks<'a>(
    signals: &'a [SignalHeader],
    record: &'a [u8],
) -> impl Iterator<Item = (&'a SignalHeader, &'a [u8])> {
    signals.iter().scan(0, move |offset, s| {
        let start = *offset;
        *offset += 2 * s.samples;
        Some((s, record.get(start..*offset).unwrap_or_default()))
    })
}

/// The annotations of one record's annotation signal: its time-keeping onset (the first list's,
/// where that list has no text) and the annotations.
fn tals(r: usize, block: &[u8]) -> Result<(Option<f64>, Vec<Annotation>), EdfError> {
    let mut keeping = None;
    let mut out = Vec::new();
    let lists = block.split(|&b| b == 0).filter(|l| !l.is_empty());
    for (i, list) in lists.enumerate() {
        let err = |why: String| EdfError::Annotation {
            record: r + 1,
            tal: i + 1,
            why,
        };
        let mut parts = list.split(|&b| b == 20);
        let stamp = String::from_utf8_lossy(parts.next().unwrap_or_default()).to_string();
        let (onset, duration) = match stamp.split_once('\u{15}') {
            Some((o, d)) => (o, Some(d)),
            None => (stamp.as_str(), None),
        };
        if !(onset.starts_with('+') || onset.starts_with('-')) {
            return Err(err(format!("onset '{onset}' must start with + or −")));
        }
        let onset: f64 = onset
            .parse()
            .map_err(|_| err(format!("onset '{onset}' is not a number")))?;
        let duration = match duration {
            Some(d) => Some(
                d.parse::<f64>()
                    .ok()
                    .filter(|d| *d >= 0.0)
                    .ok_or_else(|| err(format!("duration '{d}' is not a number ≥ 0")))?,
            ),
            None => None,
        };
        let texts: Vec<String> = parts
            .map(|p| String::from_utf8_lossy(p).trim().to_string())
            .filter(|t| !t.is_empty())
            .collect();
        if i == 0 && texts.is_empty() {
            keeping = Some(onset);
        }
        out.extend(texts.into_iter().map(|text| Annotation {
            onset,
            duration,
            text,
        }));
    }
    Ok((keeping, out))
}

/// The bytes of a plain EDF file (no annotations) holding `signals` (label, unit, samples per
/// record, values over all records) in records of `duration` s, each signal scaled to its own
/// extremes (as the header's 8 characters write them) over the 16-bit range. Records are whole:
/// the values of an incomplete last record are left out; labels beyond 16 characters and units
/// beyond 8 are cut, as the header's fields are. The reader's tests also read files of
/// independent writers (pyedflib and edfio).
///
/// ```
/// use neolung::data::edf::Edf;
/// let bytes = neolung::data::edf::write(&[("Flow", "L/s", 2, &[0.0, 1.0, 2.0, 3.0])], 1.0);
/// assert_eq!(Edf::parse(&bytes).unwrap().records, 2);
/// ```
pub fn write(signals: &[(&str, &str, usize, &[f64])], duration: f64) -> Vec<u8> {
    let field = |s: &str, width: usize| format!("{s:<width$.width$}").into_bytes();
    let records = signals
        .first()
        .map_or(0, |(_, _, n, v)| v.len() / n.max(&1));
    let mut out = Vec::new();
    let fixed = [
        ("0", 8),
        ("neolung", 80),
        ("test", 80),
        ("01.01.26", 8),
        ("00.00.00", 8),
    ];
    for (s, w) in fixed {
        out.extend(field(s, w));
    }
    out.extend(field(&(HEADER * (signals.len() + 1)).to_string(), 8));
    out.extend(field("", 44));
    out.extend(field(&records.to_string(), 8));
    out.extend(field(&duration.to_string(), 8));
    out.extend(field(&signals.len().to_string(), 4));
    let extremes: Vec<(f64, f64)> = (signals.iter())
        .map(|(_, _, _, v)| {
            let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let (lo, hi) = if hi > lo {
                (lo, hi)
            } else {
                (lo - 1.0, lo + 1.0)
            };
            (eight(lo, -1.0), eight(hi, 1.0))
        })
        .collect();
    let column = |f: &dyn Fn(usize) -> String, w: usize| -> Vec<u8> {
        (0..signals.len()).flat_map(|i| field(&f(i), w)).collect()
    };
    let get = |i: usize| signals.get(i).copied().unwrap_or(("", "", 1, &[]));
    let ext = |i: usize| extremes.get(i).copied().unwrap_or((0.0, 1.0));
    out.extend(column(&|i| get(i).0.to_string(), 16));
    out.extend(column(&|_| String::new(), 80));
    out.extend(column(&|i| get(i).1.to_string(), 8));
    out.extend(column(&|i| ext(i).0.to_string(), 8));
    out.extend(column(&|i| ext(i).1.to_string(), 8));
    out.extend(column(&|_| "-32768".into(), 8));
    out.extend(column(&|_| "32767".into(), 8));
    out.extend(column(&|_| String::new(), 80));
    out.extend(column(&|i| get(i).2.to_string(), 8));
    out.extend(column(&|_| String::new(), 32));
    for r in 0..records {
        for (i, (_, _, n, values)) in signals.iter().enumerate() {
            let (lo, hi) = ext(i);
            for v in values.iter().skip(r * n).take(*n) {
                let d = (-32768.0 + (v - lo) / (hi - lo) * 65535.0).round() as i16;
                out.extend(d.to_le_bytes());
            }
        }
    }
    out
}

/// `x` as a number of at most 8 characters, moved outward (`towards` −1 or +1) where rounding
/// would bring it inside.
fn eight(x: f64, towards: f64) -> f64 {
    for decimals in (0..=7).rev() {
        let s = format!("{x:.decimals$}");
        let Ok(y) = s.parse::<f64>() else { continue };
        if s.len() > 8 {
            continue;
        }
        let step = 10f64.powi(-(decimals as i32));
        let y = if (y - x) * towards < 0.0 {
            y + towards * step
        } else {
            y
        };
        let out = format!("{y:.decimals$}");
        if out.len() <= 8 {
            return out.parse().unwrap_or(y);
        }
    }
    x
}
