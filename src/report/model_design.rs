//! The report's design sections of the other models: which CPAP levels, alone and in pairs,
//! make foster's treated or deficient lung practically identifiable (relative SE ≤ 10 %), and
//! which recorded signals identify which of taa's parameters; every sentence computed from the
//! predictions of the two example candidates files.
// Tables index results this module just computed, in the orders it computed them.
#![allow(clippy::indexing_slicing)]

use super::ReportError;
use super::Section;
use super::markdown::table;
use crate::ident::design::Criterion;
use crate::models::design::{AnyCandidates, DesignReport, DesignResult};
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// The relative SE (fraction) below which a parameter counts as practically identifiable.
const PRACTICAL: f64 = 0.10;

const FOSTER: (&str, &str) = (
    "examples/design/foster-cpap.toml",
    include_str!("../../examples/design/foster-cpap.toml"),
);
const TAA: (&str, &str) = (
    "examples/design/taa-observables.toml",
    include_str!("../../examples/design/taa-observables.toml"),
);

fn predicted(file: &str, text: &str) -> Result<DesignReport, ReportError> {
    let err = |e: crate::models::design::CandidatesError| ReportError::Cause(e.into());
    let c = AnyCandidates::parse(file, text, Path::new(".")).map_err(err)?;
    c.predict_all(Criterion::A).map_err(err)
}

/// Writes both sections.
pub(super) fn write(body: &mut String, out: &mut Section) -> Result<(), ReportError> {
    let t = Instant::now();
    let foster = predicted(FOSTER.0, FOSTER.1)?;
    let taa = predicted(TAA.0, TAA.1)?;
    out.stages
        .push(("foster, taa: designs".into(), t.elapsed().as_secs_f64()));
    write_foster(body, &foster);
    write_taa(body, &taa);
    Ok(())
}

/// The relative SE of `param` in design `d` (`None`: unknown there or singular).
fn se(d: &DesignResult, param: &str) -> Option<f64> {
    let k = d.params.iter().position(|p| p == param)?;
    d.criteria.relative_se[k]
}

fn percent(v: Option<f64>) -> String {
    v.map_or("∞".into(), |v| format!("{:.1}", 100.0 * v))
}

/// The shared columns (no `@`) of the first design.
fn shared(report: &DesignReport) -> Vec<String> {
    (report.designs.first().map(|d| d.params.clone()))
        .unwrap_or_default()
        .into_iter()
        .filter(|p| !p.contains('@'))
        .collect()
}

/// One row per design in the file's order: its relative SEs (%) and the parameters it makes
/// practically identifiable.
fn se_table(report: &DesignReport, params: &[String]) -> String {
    let mut head = vec!["design".to_string()];
    head.extend(params.iter().cloned());
    head.push("≤ 10 %".into());
    let rows: Vec<Vec<String>> = (report.designs.iter())
        .map(|d| {
            let mut row = vec![d.name.clone()];
            row.extend(params.iter().map(|p| percent(se(d, p))));
            let ok: Vec<&str> = (params.iter())
                .filter(|p| se(d, p).is_some_and(|v| v <= PRACTICAL))
                .map(String::as_str)
                .collect();
            row.push(if ok.is_empty() {
                "—".into()
            } else {
                ok.join(" ")
            });
            row
        })
        .collect();
    let h: Vec<&str> = head.iter().map(String::as_str).collect();
    table(&h, &rows)
}

/// The design of `designs` with the smallest relative SE of `param`, and that SE.
fn best<'a>(designs: &[&'a DesignResult], param: &str) -> Option<(&'a DesignResult, f64)> {
    (designs.iter())
        .filter_map(|d| se(d, param).map(|v| (*d, v)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

fn cell(b: Option<(&DesignResult, f64)>) -> String {
    match b {
        Some((d, v)) => {
            let mark = if v <= PRACTICAL { "yes" } else { "no" };
            format!("{mark}: {} ({:.1} %)", d.name, 100.0 * v)
        }
        None => "no: singular everywhere".into(),
    }
}

fn write_foster(body: &mut String, report: &DesignReport) {
    let params = shared(report);
    let _ = writeln!(
        body,
        "\n### `foster`: which CPAP levels identify the mechanics\n\nThe follow-up paper's \
         question, from the exact Fisher information (`neolung design --candidates {}`): each \
         lung at CPAP 0, 2, 4, 6 and 8 cmH2O alone and in every pair of one infant, flow and \
         P_pl at 100 Hz over 5 breaths, 2 % noise; the mechanics shared, A_mus each condition's. \
         Relative SE (%), ∞ where the design is singular:\n",
        FOSTER.0
    );
    body.push_str(&se_table(report, &params));
    for lung in ["treated", "deficient"] {
        let of = |n: usize| -> Vec<&DesignResult> {
            (report.designs.iter())
                .filter(|d| d.conditions.len() == n)
                .filter(|d| d.conditions.iter().all(|c| c.starts_with(lung)))
                .collect()
        };
        let (single, pairs) = (of(1), of(2));
        let _ = writeln!(
            body,
            "\nThe {lung} lung: is each mechanic practically identifiable (SE ≤ 10 %), and \
             where best?\n"
        );
        let rows: Vec<Vec<String>> = (params.iter())
            .map(|p| vec![p.clone(), cell(best(&single, p)), cell(best(&pairs, p))])
            .collect();
        body.push_str(&table(
            &["mechanic", "one level", "a pair of levels"],
            &rows,
        ));
        let singular: Vec<String> = (single.iter().chain(&pairs))
            .filter(|d| !d.criteria.identifiable)
            .map(|d| d.name.clone())
            .collect();
        if !singular.is_empty() {
            let _ = writeln!(body, "\nSingular: {}.", singular.join(", "));
        }
    }
}

fn write_taa(body: &mut String, report: &DesignReport) {
    let params = shared(report);
    let _ = writeln!(
        body,
        "\n### `taa`: which signals identify which parameters\n\nThe baseline infant over 5 \
         breaths at 100 Hz, 2 % noise, {} of the inputs of largest μ* in the authors' saved \
         screening (`neolung design --candidates {}`), recorded as each design lists. Relative \
         SE (%):\n",
        params.len(),
        TAA.0
    );
    body.push_str(&se_table(report, &params));
    let never: Vec<&str> = (params.iter())
        .filter(|p| (report.designs.iter()).all(|d| se(d, p).is_none_or(|v| v > PRACTICAL)))
        .map(String::as_str)
        .collect();
    if !never.is_empty() {
        let _ = writeln!(
            body,
            "\nAbove 10 % whatever is recorded: {}.",
            never.join(", ")
        );
    }
    for d in report.designs.iter().filter(|d| !d.criteria.identifiable) {
        if let Some(null) = &d.criteria.null_direction {
            let parts: Vec<String> = (d.params.iter().zip(null))
                .filter(|(_, v)| v.abs() > 0.05)
                .map(|(n, v)| format!("{v:+.3}·ln {n}"))
                .collect();
            let _ = writeln!(
                body,
                "\n*{}* is singular: no information along {}.",
                d.name,
                parts.join(" ")
            );
        }
    }
}
