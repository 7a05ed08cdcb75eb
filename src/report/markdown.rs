//! Markdown table helpers.

/// A GitHub-flavoured Markdown table; a `|` inside a cell is escaped, so it stays one cell.
///
/// ```
/// let t = neolung::report::markdown::table(&["a", "b"], &[vec!["1".into(), "max |r| 2".into()]]);
/// assert_eq!(t, "| a | b |\n|---|---|\n| 1 | max \\|r\\| 2 |\n");
/// ```
pub fn table(headers: &[&str], rows: &[Vec<String>]) -> String {
    let row = |cells: Vec<String>| {
        let cells: Vec<String> = cells.iter().map(|c| c.replace('|', "\\|")).collect();
        format!("| {} |\n", cells.join(" | "))
    };
    let mut s = row(headers.iter().map(ToString::to_string).collect());
    s.push_str(&format!("|{}\n", "---|".repeat(headers.len())));
    for r in rows {
        s.push_str(&row(r.clone()));
    }
    s
}

/// `(ours − paper)/paper` as a signed percentage.
///
/// ```
/// assert_eq!(neolung::report::markdown::rel_diff(10.5, 10.0), "+5.0 %");
/// ```
pub fn rel_diff(ours: f64, paper: f64) -> String {
    if ours.is_finite() && paper != 0.0 {
        format!("{:+.1} %", (ours - paper) / paper * 100.0)
    } else {
        "n/a".into()
    }
}
