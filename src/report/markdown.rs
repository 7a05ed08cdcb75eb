//! Markdown table helpers.

/// A GitHub-flavoured Markdown table.
///
/// ```
/// let t = neolung::report::markdown::table(&["a", "b"], &[vec!["1".into(), "2".into()]]);
/// assert_eq!(t, "| a | b |\n|---|---|\n| 1 | 2 |\n");
/// ```
pub fn table(headers: &[&str], rows: &[Vec<String>]) -> String {
    let mut s = format!("| {} |\n", headers.join(" | "));
    s.push_str(&format!("|{}\n", "---|".repeat(headers.len())));
    for r in rows {
        s.push_str(&format!("| {} |\n", r.join(" | ")));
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
