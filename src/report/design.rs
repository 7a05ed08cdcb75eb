//! Report section *Which data to collect*: the predicted relative SEs of the shared mechanics for
//! each scenario alone and in the natural pairs of one infant (none + CPAP, none + grunting),
//! with and without the volume, at 50/100/200 Hz over 2/5/20 breaths; two predictions against
//! 100-realization studies of joint fits; and the verdict on γ and k.
// Tables index results this module just computed, in the orders it computed them.
#![allow(clippy::indexing_slicing)]

use super::Section;
use super::figures::{LogSeries, save_log_categories, series_color, written};
use super::markdown::table;
use super::{ReportError, io_err};
use crate::ident::design::Criterion;
use crate::models::design::{DesignReport, DesignResult, StudyCheck, parse, predict_all, study};
use crate::models::lung::LungModel;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// The condition sets: each scenario alone, then the pairs of one infant.
const SETS: [(&str, &[&str]); 10] = [
    ("high-none", &["high-none"]),
    ("high-grunt", &["high-grunt"]),
    ("high-cpap", &["high-cpap"]),
    ("low-none", &["low-none"]),
    ("low-grunt", &["low-grunt"]),
    ("low-cpap", &["low-cpap"]),
    ("high: none + CPAP", &["high-none", "high-cpap"]),
    ("low: none + CPAP", &["low-none", "low-cpap"]),
    ("high: none + grunting", &["high-none", "high-grunt"]),
    ("low: none + grunting", &["low-none", "low-grunt"]),
];
const RATES: [f64; 3] = [50.0, 100.0, 200.0];
const BREATHS: [f64; 3] = [2.0, 5.0, 20.0];
const NOISE: f64 = 0.02;

/// The design's name of a set, observables, rate and length.
fn name(set: &str, volume: bool, rate: f64, breaths: f64) -> String {
    let v = if volume { " + volume" } else { "" };
    format!("{set}{v}, {rate} Hz, {breaths} breaths")
}

/// The candidates file of every combination. Grunting raises R_u,mult tenfold, so a pair with
/// grunting has R_u,mult of each condition; every other mechanic is shared.
fn candidates_text() -> String {
    let mut s = format!("noise = {NOISE}\nwindow = [2, 4]\n");
    for (set, conditions) in SETS {
        let grunt_pair = conditions.len() > 1 && conditions.iter().any(|c| c.ends_with("grunt"));
        for volume in [false, true] {
            for rate in RATES {
                for breaths in BREATHS {
                    let list: Vec<String> = conditions.iter().map(|c| format!("\"{c}\"")).collect();
                    let _ = writeln!(
                        s,
                        "\n[[design]]\nname = \"{}\"\nconditions = [{}]\nsample_interval = {}\nbreaths = {breaths}",
                        name(set, volume, rate, breaths),
                        list.join(", "),
                        1.0 / rate
                    );
                    if volume {
                        s.push_str("observables = [\"flow\", \"ppl\", \"volume\"]\n");
                    }
                    if grunt_pair {
                        s.push_str("params = [\"gamma\", \"k\", \"Rum\", \"dw\"]\n");
                        s.push_str("per_condition = [\"Amus\", \"Rumult\"]\n");
                    }
                }
            }
        }
    }
    s
}

/// The observables of a design with or without the volume.
fn observed(volume: bool) -> &'static str {
    if volume {
        "flow, ppl, volume"
    } else {
        "flow, ppl"
    }
}

fn find<'a>(r: &'a DesignReport, name: &str) -> Result<&'a DesignResult, ReportError> {
    (r.designs.iter().find(|d| d.name == name))
        .ok_or_else(|| ReportError::Failed(format!("design '{name}' missing")))
}

fn se(d: &DesignResult, param: &str) -> Option<f64> {
    let k = d.params.iter().position(|p| p == param)?;
    d.criteria.relative_se[k]
}

fn percent(v: Option<f64>) -> String {
    v.map_or("singular".into(), |x| format!("{:.3}", 100.0 * x))
}

/// Writes the section.
/// Writes the section; `quick` runs 30 realizations of each study instead of 100.
pub(crate) fn write_section(
    body: &mut String,
    fig_dir: &Path,
    quick: bool,
) -> Result<Section, ReportError> {
    let t = Instant::now();
    let err = |e: super::Cause| super::failed("design", e);
    let candidates = parse::<LungModel, 4>("report", &candidates_text(), Path::new("."))
        .map_err(|e| err(e.into()))?;
    let report = predict_all(&candidates, Criterion::D).map_err(|e| err(e.into()))?;
    let _ = writeln!(
        body,
        "\n## Which data to collect\n\nPredicted from the exact Fisher information before any data \
         exist (`neolung design`): measurement SD = {NOISE} × max |y| of each output of each \
         condition over its window (from t = 2 s), parameters in ln μ, so the entries are relative \
         standard errors (%) √diag F⁻¹. Shared: γ, k, R_um, R_u,mult, d_w; A_mus is each \
         condition's own (and in a pair with grunting, R_u,mult too: grunting raises it tenfold). \
         The paper's window is 100 Hz over 2 breaths.\n"
    );
    for param in ["gamma", "k"] {
        let _ = writeln!(body, "\nRelative SE of {param} (%):\n");
        body.push_str(&grid_table(&report, param)?);
    }
    let _ = writeln!(
        body,
        "\nAt the paper's window (100 Hz, 2 breaths, flow and P_pl), every criterion:\n"
    );
    body.push_str(&criteria_table(&report)?);
    let stem = fig_dir.join("design");
    save_figure(&stem, &report)?;
    let _ = writeln!(
        body,
        "\n![design](figures/design.svg)\n\nRelative SE per parameter, log scale, at the paper's window.\n"
    );
    let mut stages = vec![("design: predictions".to_string(), t.elapsed().as_secs_f64())];
    let t = Instant::now();
    let checks = [
        name("high: none + CPAP", false, 100.0, 2.0),
        name("low: none + CPAP", true, 100.0, 5.0),
    ];
    let realizations = if quick { 30 } else { 100 };
    let _ = writeln!(
        body,
        "\n**Prediction against a study.** For two designs, {realizations} pseudo-data sets each (noise as \
         the design assumes), fitted jointly from starts within ±10 % of the truth with the exact \
         Jacobian; the SD of estimate/truth over the converged fits against the predicted relative \
         SE:\n"
    );
    for (k, n) in checks.iter().enumerate() {
        let design = (candidates.designs.iter().find(|d| &d.name == n))
            .ok_or_else(|| err(format!("design '{n}' missing").into()))?;
        let check = study(design, realizations, 2019 + k as u64).map_err(|e| err(e.into()))?;
        let _ = writeln!(
            body,
            "\n*{n}* ({} of {} converged):\n",
            check.converged, check.realizations
        );
        body.push_str(&check_table(&check));
    }
    stages.push(("design: studies".into(), t.elapsed().as_secs_f64()));
    verdict(body, &report)?;
    Ok(Section {
        stages,
        figures: written(&stem).to_vec(),
    })
}

/// Rows: condition set × observables; columns: rate × breaths.
fn grid_table(report: &DesignReport, param: &str) -> Result<String, ReportError> {
    let mut headers: Vec<String> = vec!["conditions".into(), "observables".into()];
    for rate in RATES {
        for b in BREATHS {
            headers.push(format!("{rate} Hz, {b} br"));
        }
    }
    let mut rows = Vec::new();
    for (set, _) in SETS {
        for volume in [false, true] {
            let mut row = vec![set.to_string(), observed(volume).to_string()];
            for rate in RATES {
                for b in BREATHS {
                    row.push(percent(se(
                        find(report, &name(set, volume, rate, b))?,
                        param,
                    )));
                }
            }
            rows.push(row);
        }
    }
    let h: Vec<&str> = headers.iter().map(String::as_str).collect();
    Ok(table(&h, &rows))
}

fn criteria_table(report: &DesignReport) -> Result<String, ReportError> {
    let params = ["gamma", "k", "Rum", "Rumult", "dw"];
    let mut rows = Vec::new();
    for (set, _) in SETS {
        for volume in [false, true] {
            let d = find(report, &name(set, volume, 100.0, 2.0))?;
            let mut row = vec![set.to_string(), observed(volume).to_string()];
            row.extend(
                params
                    .iter()
                    .map(|p| match d.params.iter().any(|q| q == p) {
                        true => percent(se(d, p)),
                        false => "per condition".into(),
                    }),
            );
            let c = &d.criteria;
            row.push(c.max_correlation.as_ref().map_or("-".into(), |m| {
                format!("{}–{} {:.4}", m.pair[0], m.pair[1], m.value)
            }));
            row.push(c.log_det.map_or("singular".into(), |v| format!("{v:.2}")));
            row.push(
                c.condition_number
                    .map_or("singular".into(), |v| format!("{v:.3e}")),
            );
            rows.push(row);
        }
    }
    let mut headers = vec!["conditions", "observables"];
    headers.extend(["γ", "k", "R_um", "R_u,mult", "d_w"]);
    headers.extend(["max correlation", "ln det F", "κ(F)"]);
    Ok(table(&headers, &rows))
}

fn check_table(check: &StudyCheck) -> String {
    let rows: Vec<Vec<String>> = (check
        .params
        .iter()
        .zip(&check.predicted)
        .zip(&check.empirical))
    .map(|((n, p), e)| {
        vec![
            n.clone(),
            percent(*p),
            format!("{:.3}", 100.0 * e),
            p.map_or("-".into(), |p| format!("{:.3}", e / p)),
        ]
    })
    .collect();
    table(
        &[
            "parameter",
            "predicted SE (%)",
            "study SD (%)",
            "study / predicted",
        ],
        &rows,
    )
}

fn save_figure(stem: &Path, report: &DesignReport) -> Result<(), ReportError> {
    let params: Vec<String> = ["gamma", "k", "Rum", "Rumult", "dw"]
        .map(String::from)
        .to_vec();
    let mut series = Vec::new();
    for (i, (set, _)) in SETS.iter().enumerate() {
        let d = find(report, &name(set, false, 100.0, 2.0))?;
        series.push(LogSeries {
            label: set.to_string(),
            color: series_color(i),
            dashed: i >= 6,
            values: params.iter().map(|p| se(d, p)).collect(),
        });
    }
    save_log_categories(
        stem,
        "Predicted relative SE at the paper's window (2 % noise)",
        &params,
        "relative SE",
        &series,
        (1000, 600),
    )
    .map_err(|e| io_err(stem, e))
}

/// The larger of SE(γ) and SE(k).
fn worst(d: &DesignResult) -> f64 {
    let at = |p| se(d, p).unwrap_or(f64::INFINITY);
    at("gamma").max(at("k"))
}

/// The plain-language verdict, from the numbers above: practically identifiable where the
/// relative SEs of γ and k are both at most 10 %.
fn verdict(body: &mut String, report: &DesignReport) -> Result<(), ReportError> {
    let paper = |set: &str| find(report, &name(set, false, 100.0, 2.0));
    let describe = |set: &str, d: &DesignResult| {
        format!(
            "{set} ({:.1} %, {:.1} %)",
            100.0 * se(d, "gamma").unwrap_or(f64::NAN),
            100.0 * se(d, "k").unwrap_or(f64::NAN)
        )
    };
    let (mut yes, mut no) = (Vec::new(), Vec::new());
    for (set, _) in SETS {
        let d = paper(set)?;
        match worst(d) <= 0.10 {
            true => yes.push(describe(set, d)),
            false => no.push(describe(set, d)),
        }
    }
    let _ = writeln!(
        body,
        "\n**Verdict** (γ and k practically identifiable: both relative SEs at most 10 %). At the \
         paper's window (100 Hz, 2 breaths, flow and P_pl) and 2 % noise, SE(γ), SE(k) are: not \
         identifiable from {}; identifiable from {}.",
        no.join(", "),
        yes.join(", ")
    );
    let mut best: Vec<(f64, &str)> = Vec::new();
    for (set, _) in SETS {
        best.push((worst(paper(set)?), set));
    }
    best.sort_by(|a, b| a.0.total_cmp(&b.0));
    if let Some((w, set)) = best.first() {
        let d = paper(set)?;
        let _ = writeln!(
            body,
            "The most precise is **{set}**: SE(γ) {:.2} %, SE(k) {:.2} %, |corr(γ, k)| {:.3}; its γ \
             and k stay within 10 % up to a noise of {:.0} % of each signal's maximum (the SEs grow \
             in proportion to the noise).",
            100.0 * se(d, "gamma").unwrap_or(f64::NAN),
            100.0 * se(d, "k").unwrap_or(f64::NAN),
            d.criteria
                .max_correlation
                .as_ref()
                .map_or(f64::NAN, |m| m.value.abs()),
            100.0 * NOISE * 0.10 / w
        );
    }
    for set in ["high-none", "low-none"] {
        let mut cheapest: Option<(usize, String)> = None;
        for volume in [false, true] {
            for rate in RATES {
                for b in BREATHS {
                    let d = find(report, &name(set, volume, rate, b))?;
                    if worst(d) <= 0.10 && cheapest.as_ref().is_none_or(|c| d.samples < c.0) {
                        let v = if volume { " with the volume" } else { "" };
                        cheapest = Some((d.samples, format!("{rate} Hz over {b} breaths{v}")));
                    }
                }
            }
        }
        let _ = writeln!(
            body,
            "A recording of {set} alone reaches 10 % {}.",
            cheapest.map_or("in none of the samplings above".to_string(), |c| format!(
                "with {} at the least ({} samples)",
                c.1, c.0
            ))
        );
    }
    Ok(())
}
