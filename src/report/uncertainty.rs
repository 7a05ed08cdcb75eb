//! Report section "Uncertainty": the Fisher-information SD at the truth against the study's
//! empirical SD and the paper's, the coverage of the Wald intervals over the study, the coverage
//! of profile intervals on a smaller set, and the γ–k correlation.

use super::markdown::table;
use super::{ReportError, median, paper};
use crate::fit::profile::{ProfileOptions, profile};
use crate::fit::uncertainty::Warning;
use crate::fit::{FitError, FitResult, FitSpec, JacobianKind, Noise, fit, rng};
use crate::models::catalogue::Catalogued;
use crate::models::fitting::pseudo_data;
use crate::models::lung::LungModel;
use crate::models::lung::params::{MU_EST, ParamId};
use crate::models::lung::scenario::Scenario;
use crate::models::study::StudyResult;
use rayon::prelude::*;
use std::fmt::Write as _;

/// The noise level of this section.
const LEVEL: f64 = 0.02;

/// Writes the section from the main study (additive noise) and its own profile runs.
pub(crate) fn write_section(
    body: &mut String,
    main: &StudyResult,
    quick: bool,
) -> Result<f64, ReportError> {
    let t = std::time::Instant::now();
    let _ = writeln!(
        body,
        "\n## Uncertainty\n\n\
         Every fit reports σ̂, standard errors, Wald 95 % intervals θ̂ ± t(0.975, n − p)·SE from the \
         exact Jacobian at the estimate, the correlations and the warnings (docs/fitting.md). This \
         section checks them against the study with the default (scaled) LM, whose fits all \
         converge, at {:.0} % additive noise.\n",
        LEVEL * 100.0
    );
    let fims = fims()?;
    write_sd_table(body, main, &fims);
    write_wald_coverage(body, main);
    write_correlation(body, main, &fims);
    write_profile_coverage(body, if quick { 2 } else { 20 })?;
    Ok(t.elapsed().as_secs_f64())
}

/// The fit at the truth with no iteration: its standard errors are the Fisher-information SDs
/// once σ̂ is replaced by the noise level.
fn at_truth(s: Scenario) -> Result<FitResult, ReportError> {
    let err = |e: FitError| super::failed(s, e);
    let m = LungModel::scenario(s.name()).map_err(|e| err(e.into()))?;
    let data = pseudo_data(&m, LEVEL, Noise::Additive, &mut rng(7, 0)).map_err(err)?;
    let mut spec = FitSpec::new(&m, &ParamId::indices(&MU_EST), JacobianKind::Ad);
    spec.lm.max_iter = 0;
    fit(&m, &spec, &data).map_err(err)
}

/// The fits at the truth of every scenario, in [`Scenario::ALL`] order.
pub(super) fn fims() -> Result<Vec<FitResult>, ReportError> {
    Scenario::ALL.par_iter().map(|&s| at_truth(s)).collect()
}

fn study_fits(main: &StudyResult, s: Scenario) -> Vec<&FitResult> {
    (main.fits.iter())
        .filter(|f| f.scenario == s.name() && f.noise == LEVEL && f.jacobian == JacobianKind::Ad)
        .filter_map(|f| f.result.as_ref().ok())
        .collect()
}

fn sd(v: &[f64]) -> f64 {
    let m = v.iter().sum::<f64>() / v.len().max(1) as f64;
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len().max(2) - 1) as f64).sqrt()
}

fn write_sd_table(body: &mut String, main: &StudyResult, fims: &[FitResult]) {
    let mut rows = Vec::new();
    for (si, (&s, f)) in Scenario::ALL.iter().zip(fims).enumerate() {
        let fits = study_fits(main, s);
        let mut row = vec![s.name().to_string()];
        for (k, p) in MU_EST.iter().enumerate() {
            let truth = s.params().get(*p);
            let fim = f.params[k].std_error * LEVEL / f.sigma;
            let est: Vec<f64> = fits.iter().map(|r| r.params[k].estimate).collect();
            let kp = paper::SIMULATIONS_PARAMS.iter().position(|q| q == p);
            let paper_sd = kp.map_or(f64::NAN, |kp| paper::SIMULATIONS[0][si][kp].1);
            let pct = |v: f64| format!("{:.1}", 100.0 * v / truth);
            row.push(format!(
                "{} / {} / {}",
                pct(fim),
                pct(sd(&est)),
                pct(paper_sd)
            ));
        }
        rows.push(row);
    }
    let _ = writeln!(
        body,
        "\n**SD of each estimate, % of the truth: Fisher information at the truth / the study's \
         empirical SD / the paper's SD.** The Fisher-information SD is σ·√((JᵀJ)⁻¹)ᵢᵢ with σ = {:.0} \
         % (the residuals' noise SD) and J the exact Jacobian at the true parameters.\n",
        LEVEL * 100.0
    );
    let mut headers = vec!["scenario"];
    headers.extend(MU_EST.iter().map(|p| p.info().symbol));
    body.push_str(&table(&headers, &rows));
}

/// Per (scenario, parameter): coverage, the SD of (θ̂ − θ)/SE, and the fits with θ̂ on a bound.
struct WaldCell {
    coverage: f64,
    z_sd: f64,
    at_bound: usize,
}

fn wald_cell(fits: &[&FitResult], k: usize, truth: f64) -> WaldCell {
    let inside = (fits.iter())
        .filter(|r| r.params[k].ci_low <= truth && truth <= r.params[k].ci_high)
        .count();
    let z: Vec<f64> = (fits.iter())
        .map(|r| (r.params[k].estimate - truth) / r.params[k].std_error)
        .collect();
    let name = fits.first().map_or("", |r| r.params[k].name.as_str());
    let on_bound = |r: &&&FitResult| {
        (r.warnings.iter()).any(|w| matches!(w, Warning::AtBound { param, .. } if param == name))
    };
    WaldCell {
        coverage: inside as f64 / fits.len().max(1) as f64,
        z_sd: sd(&z),
        at_bound: fits.iter().filter(on_bound).count(),
    }
}

fn write_wald_coverage(body: &mut String, main: &StudyResult) {
    let (mut rows, mut z_rows) = (Vec::new(), Vec::new());
    let (mut low, mut high) = (Vec::new(), Vec::new());
    let mut smallest = usize::MAX;
    for &s in &Scenario::ALL {
        let fits = study_fits(main, s);
        smallest = smallest.min(fits.len());
        let (mut row, mut z_row) = (vec![s.name().to_string()], vec![s.name().to_string()]);
        for (k, p) in MU_EST.iter().enumerate() {
            let c = wald_cell(&fits, k, s.params().get(*p));
            let what = format!(
                "{} in {s} ({:.2}; z SD {:.2}, {} at a bound)",
                p.info().symbol,
                c.coverage,
                c.z_sd,
                c.at_bound
            );
            if c.coverage < 0.90 {
                low.push(what);
            } else if c.coverage > 0.99 {
                high.push(what);
            }
            row.push(format!("{:.2}", c.coverage));
            z_row.push(format!("{:.2} / {}", c.z_sd, c.at_bound));
        }
        row.push(fits.len().to_string());
        rows.push(row);
        z_rows.push(z_row);
    }
    let _ = writeln!(
        body,
        "\n**Coverage of the Wald 95 % intervals**: the fraction of the study's fits at {:.0} % whose \
         interval contains the truth.\n",
        LEVEL * 100.0
    );
    let mut headers = vec!["scenario"];
    headers.extend(MU_EST.iter().map(|p| p.info().symbol));
    let z_headers = headers.clone();
    headers.push("fits");
    body.push_str(&table(&headers, &rows));
    let _ = writeln!(
        body,
        "\n**SD of z = (θ̂ − θ)/SE / fits with this estimate on a bound.** With honest standard \
         errors z is close to N(0, 1); an SD well below 1 means intervals wider than the scatter.\n"
    );
    body.push_str(&table(&z_headers, &z_rows));
    write_wald_verdict(body, &low, &high, smallest, rows.len() * MU_EST.len());
}

fn write_wald_verdict(body: &mut String, low: &[String], high: &[String], n: usize, cells: usize) {
    let list = |v: &[String]| {
        if v.is_empty() {
            "none".to_string()
        } else {
            v.join(", ")
        }
    };
    // A coverage estimated from n fits has a binomial SD of √(0.95·0.05/n); n of n inside has
    // probability 0.95ⁿ in one cell, and at least one such cell among all of them 1 − (1 − 0.95ⁿ)^cells.
    let binomial = (0.95 * 0.05 / n.max(1) as f64).sqrt();
    let all_in = 0.95f64.powi(n as i32);
    let any_all_in = 1.0 - (1.0 - all_in).powi(cells as i32);
    let verdict = format!(
        "Cells below 0.90 (intervals too narrow): {}. Cells above 0.99 (too wide): {}. With {n} \
         fits per cell a coverage has a sampling SD of {binomial:.3} about 0.95; one cell shows all \
         {n} inside with probability {:.1} %, and at least one of the {cells} cells does with \
         probability {:.0} %, so a single such cell with z SD near 1 is chance. A cell with z SD \
         well below 1 and estimates on a bound is the box at work: the bounds (start × [0.5, 2]) \
         cut the γ–k valley, which pulls the estimates in, while the Wald SE, a local quantity, \
         does not know the box; the intervals are then conservative. Where γ and k are correlated \
         beyond −0.99 the cost is curved along their valley and the linear picture is least \
         trustworthy; the profile intervals below do not rely on linearity.",
        list(low),
        list(high),
        100.0 * all_in,
        100.0 * any_all_in,
    );
    let _ = writeln!(body, "\n{verdict}\n");
}

fn write_correlation(body: &mut String, main: &StudyResult, fims: &[FitResult]) {
    let (g, k) = (0, 1); // γ and k are the first two of μ_est
    debug_assert!(MU_EST[g] == ParamId::gamma && MU_EST[k] == ParamId::k);
    let mut rows = Vec::new();
    let mut worst: f64 = 0.0;
    for (&s, f) in Scenario::ALL.iter().zip(fims) {
        let fits = study_fits(main, s);
        let corr: Vec<f64> = fits.iter().map(|r| r.correlation[g][k]).collect();
        let at_truth = f.correlation[g][k];
        worst = worst.max(at_truth.abs());
        let pair = |w: &Warning| matches!(w, Warning::Correlated { params, .. } if params[0] == "gamma" && params[1] == "k");
        let warned = (fits.iter())
            .filter(|r| r.warnings.iter().any(pair))
            .count();
        rows.push(vec![
            s.name().to_string(),
            format!("{at_truth:.3}"),
            format!("{:.3}", median(&corr)),
            format!("{warned}/{}", fits.len()),
        ]);
    }
    let _ = writeln!(
        body,
        "\n**The γ–k correlation.** The paper calls γ and k \"loosely correlated\"; with the exact \
         Jacobian the correlation of their estimates is, per scenario:\n"
    );
    body.push_str(&table(
        &[
            "scenario",
            "at the truth",
            "median over the study's fits",
            "fits with a γ–k warning (r beyond ±0.95)",
        ],
        &rows,
    ));
    let _ = writeln!(
        body,
        "\nUp to |r| = {worst:.3} at the truth: the data determine one combination of γ and k well \
         and the other poorly. μ_est stays identifiable in the paper's sense (full numerical rank, \
         each estimate's mean near the truth), but an individual fit's γ and k should be read \
         together: their errors cancel in the combination the data see.\n"
    );
}

/// Profile coverage on `n` realizations of two scenarios (fresh data, seed 11).
fn write_profile_coverage(body: &mut String, n: usize) -> Result<(), ReportError> {
    let scenarios = [Scenario::LowCpap, Scenario::HighNone];
    let tasks: Vec<(Scenario, usize)> = (scenarios.iter())
        .flat_map(|&s| (0..n).map(move |r| (s, r)))
        .collect();
    let covered: Vec<(Scenario, Vec<bool>, usize)> = tasks
        .par_iter()
        .with_max_len(1) // the profiles differ in cost: one per piece
        .map(|&(s, r)| profile_one(s, r))
        .collect::<Result<_, _>>()?;
    let mut rows = Vec::new();
    for &s in &scenarios {
        let mine: Vec<&(Scenario, Vec<bool>, usize)> =
            covered.iter().filter(|c| c.0 == s).collect();
        let mut row = vec![s.name().to_string()];
        for k in 0..MU_EST.len() {
            let inside = mine.iter().filter(|c| c.1[k]).count();
            row.push(format!("{:.2}", inside as f64 / mine.len().max(1) as f64));
        }
        let open: usize = mine.iter().map(|c| c.2).sum();
        row.push(format!("{}", mine.len()));
        row.push(format!("{open}"));
        rows.push(row);
    }
    let _ = writeln!(
        body,
        "\n**Coverage of the 95 % profile intervals** (Δ(rᵀr)/σ̂² = 3.84), {n} fresh data sets per \
         scenario at {:.0} %, each fitted from the truth and profiled on both sides of all six \
         parameters. An open side (bound reached below the threshold) extends to the bound.\n",
        LEVEL * 100.0
    );
    let mut headers = vec!["scenario"];
    headers.extend(MU_EST.iter().map(|p| p.info().symbol));
    headers.extend(["data sets", "open sides"]);
    body.push_str(&table(&headers, &rows));
    Ok(())
}

/// One data set: whether each parameter's profile interval covers the truth, and the open sides.
fn profile_one(s: Scenario, r: usize) -> Result<(Scenario, Vec<bool>, usize), ReportError> {
    let err = |e: FitError| super::failed(s, e);
    let m = LungModel::scenario(s.name()).map_err(|e| err(e.into()))?;
    let obs = pseudo_data(&m, LEVEL, Noise::Additive, &mut rng(11, r as u64)).map_err(err)?;
    let spec = FitSpec::new(&m, &ParamId::indices(&MU_EST), JacobianKind::Ad);
    let fitted = fit(&m, &spec, &obs).map_err(err)?;
    let all: Vec<usize> = (0..MU_EST.len()).collect();
    let profiles =
        profile(&m, &spec, &obs, &fitted, &all, &ProfileOptions::default()).map_err(err)?;
    let mut open = 0;
    let covers = (profiles
        .iter()
        .zip(&spec.truth)
        .zip(spec.lower.iter().zip(&spec.upper)))
    .map(|((p, &truth), (&lo, &hi))| {
        open += usize::from(p.profile_low.is_none()) + usize::from(p.profile_high.is_none());
        p.profile_low.unwrap_or(lo) <= truth && truth <= p.profile_high.unwrap_or(hi)
    })
    .collect();
    Ok((s, covers, open))
}
