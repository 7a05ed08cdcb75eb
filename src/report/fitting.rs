//! Report sections of the pseudo-data study: Table *simulations*, Figs. *all_means*,
//! *costave_noise* and *means_7params*, Appendix A histories, and the AD-Jacobian versus
//! FD-Jacobian LM comparison on the same data and starts.
// Report tables index results this crate just computed, in the fixed scenario and parameter
// orders they were computed in; no index comes from user input.
#![allow(clippy::indexing_slicing)]

use super::Section;
use super::figures::{
    Group, HistPanel, MeansPanel, Panel, Series, save_hists, save_means, save_panels,
    scenario_color, written,
};
use super::markdown::table;
use super::{ReportError, io_err, median, paper};
use crate::fit::{JacobianKind, LmVariant, Noise};
use crate::models::lung::params::{MU_EST, ParamId};
use crate::models::lung::scenario::Scenario;
use crate::models::study::{self, FitRecord, StudyConfig, StudyResult, SummaryRow};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The paper's study as the paper ran it: with its LM (the default solver is compared in a
/// section of its own).
fn paper_config() -> StudyConfig {
    StudyConfig {
        lm_variant: LmVariant::Paper,
        ..StudyConfig::default()
    }
}

fn run(cfg: &StudyConfig) -> Result<StudyResult, ReportError> {
    Ok(study::run(cfg, &|| {})?)
}

fn cell(rows: &[SummaryRow], s: Scenario, noise: f64, jac: JacobianKind) -> Option<&SummaryRow> {
    rows.iter()
        .find(|r| r.scenario == s.name() && r.noise == noise && r.jacobian == jac)
}

fn fmt_ms(m: f64, s: f64) -> String {
    let digits = if m.abs() >= 5.0 {
        2
    } else if m.abs() >= 0.5 {
        3
    } else {
        4
    };
    format!("{m:.digits$} ({s:.digits$})")
}

/// Runs the study (and its FD and 7th-parameter variants) and writes the sections.
pub(crate) fn write_sections(
    body: &mut String,
    fig_dir: &Path,
    quick: bool,
) -> Result<Section, ReportError> {
    let mut stages = Vec::new();
    let mut figures = Vec::new();
    let realizations = if quick { 10 } else { 100 };
    let t = Instant::now();
    let main = run(&StudyConfig {
        realizations,
        ..paper_config()
    })?;
    let main_secs = t.elapsed().as_secs_f64();
    stages.push((
        format!("study: {} fits, AD Jacobian", main.fits.len()),
        main_secs,
    ));

    // The same study at 2 % with noise proportional to each output: the paper does not say how
    // it scaled its noise, and the SDs depend on it.
    let t = Instant::now();
    let proportional = run(&StudyConfig {
        noise_levels: vec![0.02],
        realizations,
        noise: Noise::Proportional,
        ..paper_config()
    })?;
    stages.push((
        format!(
            "noise-scaling experiment: {} fits, proportional noise",
            proportional.fits.len()
        ),
        t.elapsed().as_secs_f64(),
    ));

    write_simulations_table(body, &main, realizations, main_secs);
    write_noise_scaling(body, &main, &proportional, realizations);
    figures.extend(all_means_figure(body, fig_dir, &main)?);
    let (scaled, secs) = super::solvers::write_section(body, &main, main_secs, realizations)?;
    stages.push((
        format!("study with the default solver: {} fits", main.fits.len()),
        secs,
    ));
    let secs = super::uncertainty::write_section(body, &scaled, quick)?;
    stages.push((
        "uncertainty: FIM SDs, Wald and profile coverage".into(),
        secs,
    ));
    figures.extend(cost_figure(body, fig_dir, &main)?);
    figures.extend(history_figures(body, fig_dir, &main)?);
    figures.extend(histogram_figures(body, fig_dir, &main)?);

    let cmp = jacobian_study(quick, &mut stages)?;
    write_jacobian_comparison(body, &cmp.0, cmp.1);
    let (seventh, seventh_real) = seventh_studies(quick, &mut stages)?;
    figures.extend(seventh_section(
        body,
        fig_dir,
        &main,
        &seventh,
        seventh_real,
    )?);
    Ok(Section { stages, figures })
}

/// AD versus FD Jacobian on the same data and starts, and its realizations.
fn jacobian_study(
    quick: bool,
    stages: &mut Vec<(String, f64)>,
) -> Result<(StudyResult, usize), ReportError> {
    let t = Instant::now();
    let cmp_real = if quick { 3 } else { 20 };
    let cmp = run(&StudyConfig {
        noise_levels: vec![0.02],
        realizations: cmp_real,
        jacobians: vec![JacobianKind::Ad, JacobianKind::Fd],
        ..paper_config()
    })?;
    stages.push((
        format!("AD versus FD Jacobian: {} fits", cmp.fits.len()),
        t.elapsed().as_secs_f64(),
    ));
    Ok((cmp, cmp_real))
}

/// The 7th-parameter experiment: μ_est and one more, per candidate, and its realizations.
fn seventh_studies(
    quick: bool,
    stages: &mut Vec<(String, f64)>,
) -> Result<(Vec<(ParamId, StudyResult)>, usize), ReportError> {
    let t = Instant::now();
    let extra = [
        ParamId::Rsm,
        ParamId::Cve,
        ParamId::Ks,
        ParamId::cc,
        ParamId::Ku,
        ParamId::Rsd,
    ];
    let seventh_real = if quick { 5 } else { 100 };
    let mut seventh = Vec::new();
    for p in extra {
        let mut fitted: Vec<String> = MU_EST.iter().map(|q| q.name().to_string()).collect();
        fitted.push(p.name().to_string());
        let r = run(&StudyConfig {
            scenarios: vec![Scenario::LowNone.name().to_string()],
            noise_levels: vec![0.02],
            realizations: seventh_real,
            fitted,
            ..paper_config()
        })?;
        seventh.push((p, r));
    }
    stages.push((
        format!("7th-parameter experiment: {} fits", 6 * seventh_real),
        t.elapsed().as_secs_f64(),
    ));
    Ok((seventh, seventh_real))
}

fn write_simulations_table(body: &mut String, res: &StudyResult, n: usize, secs: f64) {
    let failures = res.fits.iter().filter(|f| f.result.is_err()).count();
    let converged = res
        .fits
        .iter()
        .filter(|f| f.result.as_ref().is_ok_and(|r| r.converged))
        .count();
    let _ = writeln!(
        body,
        "\n## Table *simulations*: the pseudo-data study\n\n\
         {} fits ({n} realizations × 6 scenarios × 3 noise levels) of μ_est with the exact-Jacobian \
         bounded LM (ν₀ = 0.2, bounds 0.5–2 × start, tol 1e-4), in {secs:.1} s on this machine \
         ({} threads). Noise: additive Gaussian with σ = level × max|output| (the paper does not say \
         how it scaled its noise; `--noise-kind proportional` is the alternative). Starts: each \
         parameter × U(0.5, 1.5). {converged} fits converged, {failures} failed. Cells: neolung mean \
         (SD) / paper mean (SD).\n",
        res.fits.len(),
        rayon::current_num_threads()
    );
    for (ni, &noise) in paper::SIMULATIONS_NOISE.iter().enumerate() {
        let _ = writeln!(body, "\n**{:.0} % noise**\n", noise * 100.0);
        let mut rows = Vec::new();
        for (si, s) in Scenario::ALL.iter().enumerate() {
            let Some(row) = cell(&res.summary, *s, noise, JacobianKind::Ad) else {
                continue;
            };
            let mut r = vec![s.name().to_string()];
            for (k, p) in paper::SIMULATIONS_PARAMS.iter().enumerate() {
                let j = row.params.iter().position(|n| *n == p.name());
                let ours = j.map_or("n/a".into(), |j| fmt_ms(row.mean[j], row.sd[j]));
                let (pm, ps) = paper::SIMULATIONS[ni][si][k];
                r.push(format!("{ours} / {}", fmt_ms(pm, ps)));
            }
            r.push(format!("{}/{}", row.converged, row.fits));
            r.push(format!("{:.1}", row.mean_iterations));
            rows.push(r);
        }
        let mut headers = vec!["scenario"];
        headers.extend(paper::SIMULATIONS_PARAMS.iter().map(|p| p.info().symbol));
        headers.extend(["converged", "iterations"]);
        body.push_str(&table(&headers, &rows));
    }
    let _ = writeln!(
        body,
        "\nWhere we differ: our means sit close to the true values, like the paper's, but with the \
         additive noise above our SDs are mostly larger, above all for γ and k. The noise scaling, \
         which the paper does not state, accounts for much of it (next section). Our iteration \
         counts are also higher than the paper's \"majority under 10\"; the LM follows \
         ALGORITHMS.md step by step, including the ε-active set with scaled-gradient steps near \
         the bounds.\n"
    );
}

/// SD ratios (ours / paper) at 2 % for the two noise scalings, per scenario and parameter.
fn write_noise_scaling(
    body: &mut String,
    additive: &StudyResult,
    proportional: &StudyResult,
    n: usize,
) {
    let _ = writeln!(
        body,
        "\n## Noise scaling and the SDs of Table *simulations*\n\n\
         The study at 2 % again ({n} realizations per scenario, same seeds and starts), with noise \
         proportional to each output (σ_i = 0.02·|y_i|) instead of additive (σ = 0.02·max|y|). \
         Cells: SD ratio neolung / paper, additive | proportional.\n"
    );
    let mut rows = Vec::new();
    let (mut ratios_add, mut ratios_prop) = (Vec::new(), Vec::new());
    for (si, &s) in Scenario::ALL.iter().enumerate() {
        let (Some(a), Some(p)) = (
            cell(&additive.summary, s, 0.02, JacobianKind::Ad),
            cell(&proportional.summary, s, 0.02, JacobianKind::Ad),
        ) else {
            continue;
        };
        let mut r = vec![s.name().to_string()];
        for (k, id) in paper::SIMULATIONS_PARAMS.iter().enumerate() {
            let paper_sd = paper::SIMULATIONS[0][si][k].1;
            let sd = |row: &SummaryRow| {
                row.params
                    .iter()
                    .position(|q| *q == id.name())
                    .and_then(|j| row.sd.get(j))
                    .map(|sd| sd / paper_sd)
            };
            match (sd(a), sd(p)) {
                (Some(ra), Some(rp)) if ra.is_finite() && rp.is_finite() => {
                    ratios_add.push(ra);
                    ratios_prop.push(rp);
                    r.push(format!("{ra:.2} | {rp:.2}"));
                }
                _ => r.push("n/a".into()),
            }
        }
        rows.push(r);
    }
    let mut headers = vec!["scenario"];
    headers.extend(paper::SIMULATIONS_PARAMS.iter().map(|p| p.info().symbol));
    body.push_str(&table(&headers, &rows));
    let (ma, mp) = (median(&ratios_add), median(&ratios_prop));
    let within = |v: &[f64]| v.iter().filter(|r| (0.67..=1.5).contains(*r)).count();
    let _ = writeln!(
        body,
        "\nMedian SD ratio over the {} cells: {ma:.2} with additive noise, {mp:.2} with proportional \
         noise; within a factor 1.5 of the paper: {} (additive) and {} (proportional) of {}. The \
         proportional scaling brings our SDs {} the paper's: evidence, not proof, that the paper's \
         noise shrank where the signal does (the flow's zero crossings).\n",
        ratios_add.len(),
        within(&ratios_add),
        within(&ratios_prop),
        ratios_add.len(),
        if (mp - 1.0).abs() < (ma - 1.0).abs() {
            "closer to"
        } else {
            "no closer to"
        },
    );
}

fn all_means_figure(
    body: &mut String,
    fig_dir: &Path,
    res: &StudyResult,
) -> Result<Vec<PathBuf>, ReportError> {
    let ticks: Vec<String> = Scenario::ALL.iter().map(|s| s.name().to_string()).collect();
    let panels: Vec<MeansPanel> = MU_EST
        .iter()
        .map(|p| MeansPanel {
            title: format!("{} ({})", p.info().symbol, p.info().unit),
            x_ticks: ticks.clone(),
            y_label: format!("{} estimate", p.name()),
            truth: Scenario::ALL.iter().map(|s| s.params().get(*p)).collect(),
            groups: paper::SIMULATIONS_NOISE
                .iter()
                .enumerate()
                .map(|(ni, &noise)| Group {
                    label: format!("{:.0} % noise", noise * 100.0),
                    color: scenario_color([0, 1, 2][ni]),
                    points: Scenario::ALL
                        .iter()
                        .enumerate()
                        .filter_map(|(si, s)| {
                            let row = cell(&res.summary, *s, noise, JacobianKind::Ad)?;
                            let j = row.params.iter().position(|n| *n == p.name())?;
                            Some((si as f64 + (ni as f64 - 1.0) * 0.2, row.mean[j], row.sd[j]))
                        })
                        .collect(),
                })
                .collect(),
        })
        .collect();
    let stem = fig_dir.join("all_means");
    save_means(
        &stem,
        "Fig. all_means: mean ± SD of the estimates (AD-Jacobian LM)",
        &panels,
        2,
        (1500, 1400),
    )
    .map_err(|e| io_err(&stem, e))?;
    let _ = writeln!(
        body,
        "\n## Fig. *all_means*: mean ± SD of every estimate\n\n\
         The estimates of Table *simulations*, per parameter, scenario and noise level, against the \
         truth (black). {}\n\n![all_means](figures/all_means.svg)\n",
        largest_bias(res)
    );
    Ok(written(&stem).to_vec())
}

/// The largest |mean − truth|/truth of the AD cells, in words.
fn largest_bias(res: &StudyResult) -> String {
    let worst = (res
        .summary
        .iter()
        .filter(|r| r.jacobian == JacobianKind::Ad))
    .flat_map(|r| {
        (r.params.iter().zip(r.mean.iter().zip(&r.truth)))
            .map(move |(p, (m, t))| (((m - t) / t).abs(), p, r.scenario, r.noise))
    })
    .filter(|(b, ..)| b.is_finite())
    .max_by(|a, b| a.0.total_cmp(&b.0));
    match worst {
        Some((b, p, s, noise)) => format!(
            "The largest bias of a mean is {:.1} % ({p}, {s}, {:.0} % noise).",
            100.0 * b,
            100.0 * noise
        ),
        None => "No cell has a finite mean.".into(),
    }
}

/// The ticks of the paper's noise levels.
fn noise_ticks() -> Vec<String> {
    (paper::SIMULATIONS_NOISE.iter())
        .map(|n| format!("{:.0} %", n * 100.0))
        .collect()
}

/// Scenario `s`'s panel of the final cost (mean ± SD) and the cost at the truth against the
/// noise level; its table rows are pushed to `rows`.
fn cost_panel(res: &StudyResult, s: Scenario, rows: &mut Vec<Vec<String>>) -> MeansPanel {
    let ticks = noise_ticks();
    let mut fitted = Vec::new();
    let mut truth = Vec::new();
    for (ni, &noise) in paper::SIMULATIONS_NOISE.iter().enumerate() {
        let costs: Vec<f64> = (res.fits.iter())
            .filter(|f| f.scenario == s.name() && f.noise == noise)
            .filter_map(|f| f.result.as_ref().ok().map(|r| r.cost))
            .collect();
        let m = costs.iter().sum::<f64>() / costs.len().max(1) as f64;
        let sd = (costs.iter().map(|c| (c - m).powi(2)).sum::<f64>()
            / (costs.len().max(2) - 1) as f64)
            .sqrt();
        let tp =
            cell(&res.summary, s, noise, JacobianKind::Ad).map_or(f64::NAN, |r| r.mean_cost_true);
        fitted.push((ni as f64, m, sd));
        truth.push(tp);
        rows.push(vec![
            s.name().to_string(),
            ticks[ni].clone(),
            format!("{m:.4e}"),
            format!("{tp:.4e}"),
        ]);
    }
    MeansPanel {
        title: s.label().to_string(),
        x_ticks: ticks,
        y_label: "final cost rᵀr".into(),
        truth,
        groups: vec![Group {
            label: "fitted (mean ± SD)".into(),
            color: scenario_color(1),
            points: fitted,
        }],
    }
}

fn cost_figure(
    body: &mut String,
    fig_dir: &Path,
    res: &StudyResult,
) -> Result<Vec<PathBuf>, ReportError> {
    let mut rows = Vec::new();
    let panels: Vec<MeansPanel> = (Scenario::ALL.iter())
        .map(|&s| cost_panel(res, s, &mut rows))
        .collect();
    let stem = fig_dir.join("costave_noise");
    save_means(
        &stem,
        "Fig. costave_noise: final cost against noise (black: cost at the true parameters)",
        &panels,
        3,
        (1500, 900),
    )
    .map_err(|e| io_err(&stem, e))?;
    let (below, total) = res
        .fits
        .iter()
        .fold((0, 0), |(b, n), f| match (&f.result, f.cost_true) {
            (Ok(r), Some(tp)) => (b + usize::from(r.cost <= tp * (1.0 + 1e-9)), n + 1),
            _ => (b, n),
        });
    let _ = writeln!(
        body,
        "\n## Fig. *costave_noise*: final cost and the cost at the true parameters\n\n\
         In {below} of {total} fits the final cost is at or below the cost of the true parameters on \
         the same noisy data (the paper's \"t.p.\" point): the least-squares minimum of noisy data \
         lies below the truth's cost, and a fit that stops above it has stopped early.\n"
    );
    body.push_str(&table(
        &[
            "scenario",
            "noise",
            "mean final cost",
            "mean cost at true parameters",
        ],
        &rows,
    ));
    let _ = writeln!(body, "\n![costave_noise](figures/costave_noise.svg)\n");
    Ok(written(&stem).to_vec())
}

fn history_figures(
    body: &mut String,
    fig_dir: &Path,
    res: &StudyResult,
) -> Result<Vec<PathBuf>, ReportError> {
    let mut out = Vec::new();
    let _ = writeln!(
        body,
        "\n## Appendix A: gradient-norm and cost histories\n\n\
         ‖pg‖ (scaled variables) and cost per LM iteration, every fit, per scenario and noise level.\n"
    );
    for &noise in &paper::SIMULATIONS_NOISE {
        for (what, get) in [
            (
                "gradnorm",
                (|i: &crate::fit::lm::Iteration| i.gradient_norm)
                    as fn(&crate::fit::lm::Iteration) -> f64,
            ),
            ("cost", |i: &crate::fit::lm::Iteration| i.cost),
        ] {
            let panels: Vec<Panel> = Scenario::ALL
                .iter()
                .map(|s| Panel {
                    title: s.label().to_string(),
                    x_label: "iteration".into(),
                    y_label: format!("log10 {}", if what == "cost" { "cost" } else { "‖pg‖" }),
                    series: res
                        .fits
                        .iter()
                        .filter(|f| f.scenario == s.name() && f.noise == noise)
                        .filter_map(|f: &FitRecord| f.result.as_ref().ok())
                        .map(|r| Series {
                            label: String::new(),
                            color: scenario_color(1),
                            points: r
                                .history
                                .iter()
                                .map(|i| (i.iteration as f64, get(i).max(1e-300).log10()))
                                .collect(),
                        })
                        .collect(),
                })
                .collect();
            let name = format!("{what}_G{:.0}", noise * 100.0);
            let stem = fig_dir.join(&name);
            save_panels(
                &stem,
                &format!(
                    "Appendix A: {what} per iteration, {:.0} % noise",
                    noise * 100.0
                ),
                &panels,
                3,
                (1500, 900),
            )
            .map_err(|e| io_err(&stem, e))?;
            let _ = writeln!(body, "![{name}](figures/{name}.svg)\n");
            out.extend(written(&stem));
        }
    }
    Ok(out)
}

fn histogram_figures(
    body: &mut String,
    fig_dir: &Path,
    res: &StudyResult,
) -> Result<Vec<PathBuf>, ReportError> {
    let mut out = Vec::new();
    let _ = writeln!(
        body,
        "\n## Appendix B: histograms of the estimates\n\n\
         Every fit's estimates, per scenario (rows) and parameter (columns); black: the true value.\n"
    );
    for &noise in &paper::SIMULATIONS_NOISE {
        let mut panels = Vec::new();
        for s in Scenario::ALL {
            for (k, p) in MU_EST.iter().enumerate() {
                panels.push(HistPanel {
                    title: format!("{} {}", s.name(), p.name()),
                    values: res
                        .fits
                        .iter()
                        .filter(|f| f.scenario == s.name() && f.noise == noise)
                        .filter_map(|f| f.result.as_ref().ok().map(|r| r.params[k].estimate))
                        .collect(),
                    truth: s.params().get(*p),
                });
            }
        }
        let name = format!("hist_G{:.0}", noise * 100.0);
        let stem = fig_dir.join(&name);
        save_hists(
            &stem,
            &format!("Appendix B: estimates at {:.0} % noise", noise * 100.0),
            &panels,
            MU_EST.len(),
            (1600, 1300),
        )
        .map_err(|e| io_err(&stem, e))?;
        let _ = writeln!(body, "![{name}](figures/{name}.svg)\n");
        out.extend(written(&stem));
    }
    Ok(out)
}

fn write_jacobian_comparison(body: &mut String, res: &StudyResult, n: usize) {
    let _ = writeln!(
        body,
        "\n## AD-Jacobian LM versus FD-Jacobian LM\n\n\
         The same data and starts ({n} realizations per scenario, 2 % noise), fitted once with the \
         exact Jacobian and once with the paper's forward-difference Jacobian. Parameter error: mean \
         over parameters and fits of |estimate − truth|/truth.\n"
    );
    let mut rows = Vec::new();
    for s in Scenario::ALL {
        let mut r = vec![s.name().to_string()];
        for jac in [JacobianKind::Ad, JacobianKind::Fd] {
            if let Some(c) = cell(&res.summary, s, 0.02, jac) {
                let err =
                    c.mean_rel_error.iter().sum::<f64>() / c.mean_rel_error.len().max(1) as f64;
                r.push(format!(
                    "{}/{} conv., {:.1} it., cost {:.5e}, error {:.4}, {:.0} ms",
                    c.converged,
                    c.fits,
                    c.mean_iterations,
                    c.mean_cost,
                    err,
                    c.mean_wall_seconds * 1e3
                ));
            }
        }
        rows.push(r);
    }
    body.push_str(&table(&["scenario", "AD Jacobian", "FD Jacobian"], &rows));
    let totals = |jac: JacobianKind| {
        let cs: Vec<&SummaryRow> = res.summary.iter().filter(|c| c.jacobian == jac).collect();
        let w = cs.iter().map(|c| c.mean_wall_seconds).sum::<f64>() / cs.len().max(1) as f64;
        let it = cs.iter().map(|c| c.mean_iterations).sum::<f64>() / cs.len().max(1) as f64;
        let e = cs
            .iter()
            .map(|c| c.mean_rel_error.iter().sum::<f64>() / c.mean_rel_error.len().max(1) as f64)
            .sum::<f64>()
            / cs.len().max(1) as f64;
        let fails: usize = cs
            .iter()
            .map(|c| c.failures + (c.fits - c.failures - c.converged))
            .sum();
        (w, it, e, fails)
    };
    let (wa, ia, ea, fa) = totals(JacobianKind::Ad);
    let (wf, iff, ef, ff) = totals(JacobianKind::Fd);
    let _ = writeln!(
        body,
        "\nOver all scenarios: AD {:.0} ms per fit, {ia:.1} iterations, parameter error {ea:.4}, {fa} \
         unconverged or failed; FD {:.0} ms per fit ({:.2}× AD), {iff:.1} iterations, error {ef:.4}, \
         {ff} unconverged or failed.\n",
        wa * 1e3,
        wf * 1e3,
        wf / wa.max(1e-12)
    );
}

fn seventh_section(
    body: &mut String,
    fig_dir: &Path,
    main: &StudyResult,
    seventh: &[(ParamId, StudyResult)],
    n: usize,
) -> Result<Vec<PathBuf>, ReportError> {
    let _ = writeln!(
        body,
        "\n## Fig. *means_7params*: adding a 7th parameter\n\n\
         low-none, 2 % noise, {n} realizations: μ_est plus one of R_s,m, C_ve, K_s, c_c, K_u, R_s,d. \
         Mean (SD) of the original six and of the added one.\n"
    );
    let base = cell(&main.summary, Scenario::LowNone, 0.02, JacobianKind::Ad);
    let mut rows = Vec::new();
    let mut ticks = vec!["6 only".to_string()];
    let mut cols: Vec<&SummaryRow> = base.into_iter().collect();
    for (p, r) in seventh {
        ticks.push(format!("+{}", p.name()));
        if let Some(c) = r.summary.first() {
            cols.push(c);
        }
    }
    for (label, c) in ticks.iter().zip(&cols) {
        let mut r = vec![label.clone()];
        for k in 0..7 {
            r.push(if k < c.params.len() {
                format!("{} {}", c.params[k], fmt_ms(c.mean[k], c.sd[k]))
            } else {
                "–".into()
            });
        }
        r.push(format!("{}/{}", c.converged, c.fits));
        rows.push(r);
    }
    let mut headers = vec!["fitted"];
    headers.extend(MU_EST.iter().map(|p| p.info().symbol));
    headers.extend(["7th", "converged"]);
    body.push_str(&table(&headers, &rows));
    let panels: Vec<MeansPanel> = MU_EST
        .iter()
        .map(|p| MeansPanel {
            title: format!("{} ({})", p.info().symbol, p.info().unit),
            x_ticks: ticks.clone(),
            y_label: format!("{} estimate", p.name()),
            truth: vec![Scenario::LowNone.params().get(*p); ticks.len()],
            groups: vec![Group {
                label: "mean ± SD".into(),
                color: scenario_color(1),
                points: cols
                    .iter()
                    .enumerate()
                    .filter_map(|(x, c)| {
                        let j = c.params.iter().position(|n| *n == p.name())?;
                        Some((x as f64, c.mean[j], c.sd[j]))
                    })
                    .collect(),
            }],
        })
        .collect();
    let stem = fig_dir.join("means_7params");
    save_means(
        &stem,
        "Fig. means_7params: the six of μ_est when a 7th parameter is fitted (low-none, 2 %)",
        &panels,
        2,
        (1500, 1300),
    )
    .map_err(|e| io_err(&stem, e))?;
    let _ = writeln!(body, "\n![means_7params](figures/means_7params.svg)\n");
    Ok(written(&stem).to_vec())
}
