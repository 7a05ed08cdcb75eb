//! The one reader of the tables every input file is (recordings, breathing files, PEtab
//! measurement tables, boxes): comma- or tab-separated (the first line says which), cells
//! trimmed, a UTF-8 byte-order mark dropped, blank rows and rows whose first cell starts with
//! `#` skipped, and every row kept with the line it starts on, for messages that say
//! `FILE, line N, column 'C'`.

/// A file that cannot be used, with where the problem is.
///
/// ```
/// use neolung::data::Recording;
/// let e = Recording::parse("r.csv", "t,flow,ppl\n2.0,10,-1.5\n2.01,ten,-1.6\n").unwrap_err();
/// assert_eq!((e.line, e.column.as_deref()), (Some(3), Some("flow")));
/// assert!(e.to_string().starts_with("r.csv, line 3, column 'flow'"));
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}{}{}: {message}", line.map(|l| format!(", line {l}")).unwrap_or_default(), column.as_ref().map(|c| format!(", column '{c}'")).unwrap_or_default())]
#[non_exhaustive]
pub struct DataError {
    /// The file.
    pub file: String,
    /// 1-based line, when the problem has one.
    pub line: Option<usize>,
    /// Column name, when the problem has one.
    pub column: Option<String>,
    /// What is wrong.
    pub message: String,
    /// The EDF reader's refusal, where the file is an EDF file.
    #[source]
    pub edf: Option<Box<super::edf::EdfError>>,
}

impl DataError {
    /// The error of `file` at `line` and `column`, where known.
    ///
    /// ```
    /// use neolung::data::DataError;
    /// let e = DataError::new("r.csv", Some(2), Some("t"), "no time".into());
    /// assert_eq!(e.to_string(), "r.csv, line 2, column 't': no time");
    /// ```
    pub fn new(file: &str, line: Option<usize>, column: Option<&str>, message: String) -> Self {
        DataError {
            file: file.to_string(),
            line,
            column: column.map(str::to_string),
            message,
            edf: None,
        }
    }

    /// The EDF reader's refusal `e` of `file`.
    ///
    /// ```
    /// use neolung::data::DataError;
    /// use neolung::data::edf::Edf;
    /// let e = DataError::edf("r.edf", Edf::parse(b"1").unwrap_err());
    /// assert_eq!(e.to_string(), "r.edf: 1 bytes, fewer than the 256 of an EDF header");
    /// assert!(std::error::Error::source(&e).is_some());
    /// ```
    pub fn edf(file: &str, e: super::edf::EdfError) -> Self {
        DataError {
            message: e.to_string(),
            edf: Some(Box::new(e)),
            ..DataError::new(file, None, None, String::new())
        }
    }
}

/// A table's header (empty when read without one) and its rows.
pub(crate) struct Table {
    pub(crate) headers: csv::StringRecord,
    pub(crate) rows: Vec<Row>,
}

/// One row and the line it starts on (1-based).
pub(crate) struct Row {
    pub(crate) line: usize,
    pub(crate) cells: csv::StringRecord,
}

/// Reads `text` (the file `file`) as a table; with `header`, its first row is the header.
pub(crate) fn read(file: &str, text: &str, header: bool) -> Result<Table, DataError> {
    let err = |line, message| DataError::new(file, line, None, message);
    if text.contains('\0') {
        let message = "binary data (NUL bytes), not a CSV file".into();
        return Err(err(None, message));
    }
    // Spreadsheets write a byte-order mark; it is not part of the first name.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let first = text.lines().find(|l| !l.trim().is_empty()).unwrap_or("");
    let delimiter = if first.contains('\t') { b'\t' } else { b',' };
    let mut reader = csv::ReaderBuilder::new()
        .delimiter(delimiter)
        .trim(csv::Trim::All)
        .flexible(true)
        .has_headers(false)
        .from_reader(text.as_bytes());
    let mut headers = None;
    let mut rows = Vec::new();
    // The line a record starts on, from its byte offset: the reader's own line count skips
    // blank lines, and a record's offset is that of the blank lines before it. Counted on
    // from the previous record, so the text is scanned once.
    let mut counted = (0usize, 1usize);
    let mut line_at = |byte: u64| {
        let (from, line) = counted;
        let mut to = usize::try_from(byte).unwrap_or(usize::MAX).min(text.len());
        while text
            .as_bytes()
            .get(to)
            .is_some_and(|b| matches!(b, b'\n' | b'\r'))
        {
            to += 1;
        }
        let line = line + text.get(from..to).map_or(0, |s| s.matches('\n').count());
        counted = (to.max(from), line);
        line
    };
    for record in reader.records() {
        let cells = record.map_err(|e| {
            let line = e.position().map(|p| line_at(p.byte()));
            let what = if headers.is_none() && header {
                "header"
            } else {
                "row"
            };
            err(line, format!("unreadable {what}: {e}"))
        })?;
        let line = cells.position().map_or(0, |p| line_at(p.byte()));
        let skipped =
            cells.iter().all(str::is_empty) || cells.get(0).is_some_and(|c| c.starts_with('#'));
        if skipped {
            continue;
        }
        if header && headers.is_none() {
            headers = Some(cells);
        } else {
            rows.push(Row { line, cells });
        }
    }
    Ok(Table {
        headers: headers.unwrap_or_default(),
        rows,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_keep_their_lines_across_blank_and_comment_lines() {
        let t = read("r.csv", "\u{feff}a, b\n\n# note\n1,2\n\n3 ,4\n", true).unwrap();
        assert_eq!(t.headers.iter().collect::<Vec<_>>(), ["a", "b"]);
        let lines: Vec<usize> = t.rows.iter().map(|r| r.line).collect();
        assert_eq!(lines, [4, 6]);
        assert_eq!(t.rows[1].cells.get(0), Some("3"));
    }

    #[test]
    fn tabs_separate_when_the_first_line_has_one() {
        let t = read("m.tsv", "x\ty\n1\t2\n", true).unwrap();
        assert_eq!(t.rows[0].cells.len(), 2);
        let t = read("b.csv", "k,1,2\n", false).unwrap();
        assert!(t.headers.is_empty() && t.rows[0].line == 1);
    }

    #[test]
    fn binary_data_is_refused() {
        let e = read("r.csv", "t,flow\n\0\0", true).err().unwrap();
        assert!(e.to_string().contains("binary data"), "{e}");
    }
}
