//! Report section "Solvers": the paper's LM against the default (scaled) LM on the same data and
//! starts of the pseudo-data study.

use super::markdown::table;
use super::{ReportError, median};
use crate::fit::{FitResult, LmVariant};
use crate::models::lung::scenario::Scenario;
use crate::models::study::{self, StudyConfig, StudyResult};
use std::fmt::Write as _;

/// Runs the study with the default solver and compares it with `paper` (the same configuration
/// with the paper's LM). Returns the default solver's study and the seconds it took.
pub(crate) fn write_section(
    body: &mut String,
    paper: &StudyResult,
    paper_secs: f64,
    realizations: usize,
) -> Result<(StudyResult, f64), ReportError> {
    let t = std::time::Instant::now();
    let scaled = study::run(
        &StudyConfig {
            realizations,
            lm_variant: LmVariant::Scaled,
            ..StudyConfig::default()
        },
        &|| {},
    )?;
    let secs = t.elapsed().as_secs_f64();
    let ok = |r: &StudyResult| -> Vec<Option<FitResult>> {
        r.fits.iter().map(|f| f.result.clone().ok()).collect()
    };
    let (a, b) = (ok(paper), ok(&scaled));
    let rows: Vec<Vec<String>> = (Scenario::ALL.iter())
        .flat_map(|&s| solver_rows(s, (paper, &a), (&scaled, &b)))
        .collect();
    let converged = |r: &StudyResult| {
        (r.fits.iter())
            .filter(|f| f.result.as_ref().is_ok_and(|x| x.converged))
            .count()
    };
    let all_iterations = |v: &[Option<FitResult>]| -> Vec<f64> {
        v.iter().flatten().map(|r| r.iterations as f64).collect()
    };
    let _ = writeln!(
        body,
        "\n## Solvers: the paper's LM and the default\n\n\
         The same {} data sets and starts (the study above), fitted with the paper's LM \
         (`--solver paper`, ALGORITHMS.md step by step) and with the default `scaled` LM \
         (Moré's diag(JᵀJ) scaling of the damping, Nielsen's update of λ, and variables held on a \
         bound only while the gradient pushes outward, instead of the ε-active scaled-gradient \
         steps that crawl along a bound; one restart, kept only if it ends lower, when a descent \
         ends on bounds the start was not on). Converged: paper {}, scaled {} of {}. Median \
         iterations: paper {:.0}, scaled {:.0}. Wall time: paper {paper_secs:.1} s, scaled \
         {secs:.1} s. \"Ends higher\" counts fits whose final cost exceeds the other solver's on \
         the same data and start by more than 1e-6 relative (different local minima on the box's \
         faces).\n",
        paper.fits.len(),
        converged(paper),
        converged(&scaled),
        scaled.fits.len(),
        median(&all_iterations(&a)),
        median(&all_iterations(&b)),
    );
    body.push_str(&table(
        &[
            "scenario",
            "solver",
            "converged",
            "median iterations",
            "mean iterations",
            "mean final cost",
            "ends higher",
            "ms per fit",
        ],
        &rows,
    ));
    Ok((scaled, secs))
}

/// Scenario `s`'s two rows (the paper's LM, the default) from each study and its fits.
fn solver_rows(
    s: Scenario,
    (paper, a): (&StudyResult, &[Option<FitResult>]),
    (scaled, b): (&StudyResult, &[Option<FitResult>]),
) -> [Vec<String>; 2] {
    let pick = |v: &[Option<FitResult>], r: &StudyResult| -> Vec<FitResult> {
        (r.fits.iter().zip(v))
            .filter(|(f, _)| f.scenario == s.name())
            .filter_map(|(_, x)| x.clone())
            .collect()
    };
    let (pa, pb) = (pick(a, paper), pick(b, scaled));
    let higher = |x: &[FitResult], y: &[FitResult]| {
        // Above the other's cost by more than the stopping tolerance allows (1e-6 relative).
        (x.iter().zip(y))
            .filter(|(x, y)| x.cost > y.cost * (1.0 + 1e-6))
            .count()
    };
    [
        solver_row(s, "paper", &pa, higher(&pa, &pb)),
        solver_row(s, "scaled (default)", &pb, higher(&pb, &pa)),
    ]
}

fn solver_row(s: Scenario, name: &str, fits: &[FitResult], worse: usize) -> Vec<String> {
    let n = fits.len().max(1) as f64;
    let iterations: Vec<f64> = fits.iter().map(|r| r.iterations as f64).collect();
    vec![
        s.name().to_string(),
        name.to_string(),
        format!(
            "{}/{}",
            fits.iter().filter(|r| r.converged).count(),
            fits.len()
        ),
        format!("{:.0}", median(&iterations)),
        format!("{:.1}", iterations.iter().sum::<f64>() / n),
        format!("{:.5e}", fits.iter().map(|r| r.cost).sum::<f64>() / n),
        worse.to_string(),
        format!(
            "{:.0}",
            1e3 * fits.iter().map(|r| r.wall_seconds).sum::<f64>() / n
        ),
    ]
}
