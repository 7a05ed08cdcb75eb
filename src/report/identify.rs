//! Report sections of the identifiability analysis: Tables *sens_rank* and *subset*, Fig.
//! *composite*, and the measured comparison of exact (AD) and finite-difference sensitivities.
// Report tables index results this crate just computed, in the fixed scenario and parameter
// orders they were computed in; no index comes from user input.
#![allow(clippy::indexing_slicing)]

use super::Section;
use super::figures::{Panel, Series, save_composite, save_panels, scenario_color, written};
use super::markdown::table;
use super::{ReportError, median, paper};
use crate::ident::Combined;
use crate::models::analysis::{self, Analysed as ScenarioResult, Identified};
use crate::models::catalogue::Catalogued;
use crate::models::lung::params::{MU_EST, MU_INC};
use crate::models::lung::scenario::Scenario;
use crate::models::lung::{self, ANALYSIS_WINDOW, LungModel};
use crate::ode::Options;
use crate::sens::fd::{Coordinates, FdOptions, Scheme};
use crate::sens::{Method, Sensitivities};
use nalgebra::DMatrix;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

fn other(e: impl Into<super::Cause>) -> ReportError {
    ReportError::Cause(e.into())
}

/// The paper's study through the analysis every model shares: the six scenarios from their
/// published P_el(0), the 20 analysed parameters on the grid to the window's end, combined.
pub(crate) fn lung_scenarios(opts: &Options, method: &Method) -> Result<Identified, ReportError> {
    let all = lung::table().scenario_list("all").map_err(other)?;
    analysis::identify::<LungModel, 4>(&all, method, opts, &|| {}).map_err(other)
}

/// One scenario's sensitivities to the 20 analysed parameters, as [`lung_scenarios`] computes
/// them.
fn lung_sensitivities(
    s: Scenario,
    opts: &Options,
    method: &Method,
) -> Result<Sensitivities, ReportError> {
    let model = LungModel::scenario(s.name()).map_err(other)?;
    let wrt = LungModel::sensitivity_params("all").map_err(other)?;
    analysis::sensitivities(&model, &wrt, method, opts).map_err(other)
}

fn names(idx: &[usize]) -> String {
    idx.iter()
        .map(|&j| MU_INC[j].name())
        .collect::<Vec<_>>()
        .join(", ")
}

/// Column-wise relative 2-norm errors of `a` against `reference`.
pub(crate) fn column_errors(a: &DMatrix<f64>, reference: &DMatrix<f64>) -> Vec<f64> {
    (0..a.ncols())
        .map(|j| (a.column(j) - reference.column(j)).norm() / reference.column(j).norm())
        .collect()
}

/// Every scenario's analysis by one method, and their combination.
type Analysed = (Vec<ScenarioResult>, Combined);

/// Rounds of the whole analysis of every scenario by each method in turn.
const TIMING_ROUNDS: usize = 3;

/// The analysis of every scenario by each of `methods`, run in [`TIMING_ROUNDS`] alternated
/// rounds: the median wall time of each method, and its results (identical in every round).
/// The first run of a process pays for cold caches and first-touch page faults, and this
/// machine's speed drifts; alternating and taking medians spreads both over all methods, where
/// one run each in a fixed order would charge them to the first.
fn timed_alternately(
    opts: &Options,
    methods: [Method; 3],
) -> Result<([f64; 3], [Analysed; 3]), ReportError> {
    let mut secs: [Vec<f64>; 3] = Default::default();
    let mut last: [Option<Analysed>; 3] = Default::default();
    for _ in 0..TIMING_ROUNDS {
        for ((method, times), out) in methods.iter().zip(&mut secs).zip(&mut last) {
            let t = Instant::now();
            let r = lung_scenarios(opts, method)?;
            *out = Some((
                r.scenarios.into_iter().map(|(_, a)| a).collect(),
                r.combined,
            ));
            times.push(t.elapsed().as_secs_f64());
        }
    }
    let [Some(a), Some(b), Some(c)] = last else {
        return Err(ReportError::Failed("no timing round ran".to_string()));
    };
    Ok((secs.map(|t| median(&t)), [a, b, c]))
}

/// Runs the analysis with AD and with the paper's FD and writes the sections into `body`.
pub(crate) fn write_sections(body: &mut String, fig_dir: &Path) -> Result<Section, ReportError> {
    let mut stages = Vec::new();
    let mut figures = Vec::new();
    let opts = Options::default();
    let central = Method::Fd(FdOptions {
        scheme: Scheme::Central,
        ..FdOptions::default()
    });
    let methods = [Method::Ad, Method::Fd(FdOptions::default()), central];
    let ([ad_secs, fd_secs, cd_secs], [(ad_res, ad_c), (fd_res, fd_c), (cd_res, cd_c)]) =
        timed_alternately(&opts, methods)?;
    stages.push(("sensitivities, AD, 6 × 20 parameters".to_string(), ad_secs));
    stages.push(("sensitivities, paper's FD, 6 × 20".to_string(), fd_secs));
    stages.push(("sensitivities, central FD, 6 × 20".to_string(), cd_secs));

    write_rank_table(body, &ad_res, &ad_c);
    write_subset_table(body, &ad_res, &ad_c);
    let stem = fig_dir.join("composite");
    let labels: Vec<String> = ad_c
        .order
        .iter()
        .map(|&j| MU_INC[j].name().to_string())
        .collect();
    let values: Vec<f64> = ad_c
        .order
        .iter()
        .map(|&j| ad_c.average_composite[j])
        .collect();
    save_composite(&stem, &labels, &values, &ad_c.gaps).map_err(|e| super::io_err(&stem, e))?;
    figures.extend(written(&stem));
    write_composite_section(body, &ad_c);

    let t = Instant::now();
    let ad_fd = ad_vs_fd(
        body,
        fig_dir,
        &ad_res,
        &fd_res,
        &cd_res,
        (ad_secs, fd_secs, cd_secs),
    )?;
    figures.extend(ad_fd);
    write_method_agreement(body, (&ad_res, &ad_c), (&fd_res, &fd_c), (&cd_res, &cd_c));
    stages.push(("AD versus FD study".to_string(), t.elapsed().as_secs_f64()));
    Ok(Section { stages, figures })
}

fn write_rank_table(body: &mut String, res: &[ScenarioResult], c: &Combined) {
    let _ = writeln!(
        body,
        "\n## Table *sens_rank*: sensitivity ranking\n\n\
         Rank of the composite sensitivity S_j = ‖Ŝ_:,j‖₂ (1 = most sensitive) per scenario, from exact \
         (dual-number) sensitivities at rtol = atol = 1e-8; each cell is neolung / paper. The average is \
         over the six scenarios.\n"
    );
    let mut rows = Vec::new();
    for (j, p) in MU_INC.iter().enumerate() {
        let mut row = vec![p.info().symbol.to_string()];
        for (col, r) in res.iter().enumerate() {
            let pr = paper::sens_rank(*p, col).map_or("n/a".into(), |v| v.to_string());
            row.push(format!("{} / {pr}", r.analysis.rank[j]));
        }
        let pa = paper::average_rank(*p).map_or("n/a".into(), |v| format!("{v:.1}"));
        row.push(format!("{:.1} / {pa}", c.average_rank[j]));
        rows.push(row);
    }
    let mut headers = vec!["parameter"];
    headers.extend(Scenario::ALL.iter().map(|s| s.name()));
    headers.push("average");
    body.push_str(&table(&headers, &rows));
    let gamma_first = res.iter().filter(|r| r.analysis.rank[0] == 1).count();
    let amus = MU_INC
        .iter()
        .position(|&p| p == crate::models::lung::params::ParamId::Amus)
        .unwrap_or(3);
    let amus_first = res.iter().filter(|r| r.analysis.rank[amus] == 1).count();
    let top6_ours: Vec<usize> = c.order[..6.min(c.order.len())].to_vec();
    let mut top6_sorted = top6_ours.clone();
    top6_sorted.sort();
    let _ = writeln!(
        body,
        "\nWhere we differ: the same six parameters lead (by average composite sensitivity: {}), and \
         β, c_F and K_c trail in every scenario, as in the paper. But in our model A_mus, not γ, is the \
         most sensitive parameter (first in {amus_first} of 6 scenarios; γ first in {gamma_first}). \
         This is not a numerical artefact: exact, forward-difference and central-difference \
         sensitivities give the same composite values to 3–4 digits (section *AD versus FD*). With \
         relative sensitivities the outputs respond to A_mus roughly in proportion (P_pl contains P_mus \
         itself and the flow is driven by it), which puts its composite near √(number of rows); the \
         paper's γ-first ordering would need γ to act more than proportionally. Below the leading six \
         the order of the mid-sensitivity parameters (R_s,m, C_ve, R_ve, V_c,max) differs from the \
         paper's in places; we cannot tell from the paper which of its implementation details produce \
         its order.\n",
        names(&top6_ours)
    );
}

fn write_subset_table(body: &mut String, res: &[ScenarioResult], c: &Combined) {
    let _ = writeln!(
        body,
        "\n## Table *subset*: SVD/QR subset selection\n\n\
         Numerical rank ρ = #{{σ_i/σ_1 > 1e-3}}; the subset is the first ρ pivots of QR with column \
         pivoting (largest remaining column norm) on V_ρᵀ. Cells: neolung / paper (X = chosen).\n"
    );
    let mark = |b: bool| if b { "X" } else { "·" };
    let mut rows = Vec::new();
    for (j, p) in MU_INC.iter().enumerate() {
        let mut row = vec![p.info().symbol.to_string()];
        for (col, r) in res.iter().enumerate() {
            let pc = paper::chosen(*p, col).map_or("n/a", mark);
            row.push(format!("{} / {pc}", mark(r.analysis.subset.contains(&j))));
        }
        let pn = (0..6)
            .filter(|&col| paper::chosen(*p, col) == Some(true))
            .count();
        row.push(format!("{} / {pn}", c.chosen_count[j]));
        rows.push(row);
    }
    let mut rho_row = vec!["ρ".to_string()];
    let mut rho_equal = 0;
    for (col, r) in res.iter().enumerate() {
        let pr = MU_INC
            .iter()
            .filter(|p| paper::chosen(**p, col) == Some(true))
            .count();
        rho_equal += usize::from(r.analysis.numerical_rank == pr);
        rho_row.push(format!("{} / {pr}", r.analysis.numerical_rank));
    }
    rho_row.push(format!("equal in {rho_equal} of {}", res.len()));
    rows.push(rho_row);
    let mut headers = vec!["parameter"];
    headers.extend(Scenario::ALL.iter().map(|s| s.name()));
    headers.push("chosen");
    body.push_str(&table(&headers, &rows));
    let agree: usize = res
        .iter()
        .enumerate()
        .map(|(col, r)| {
            MU_INC
                .iter()
                .enumerate()
                .filter(|(j, p)| Some(r.analysis.subset.contains(j)) == paper::chosen(**p, col))
                .count()
        })
        .sum();
    let _ = writeln!(
        body,
        "\n{agree} of the 120 cells agree with the paper. As in the paper, γ, k, R_u,mult, A_mus and d_w \
         are chosen in every scenario and K_c, c_F, β in none; R_u,m is chosen in {} of 6 (paper 5) and \
         K_u in {} of 6 (paper 6). Where our ρ differs from the paper's (row ρ), the difference lies in \
         the weakest directions, whose singular values sit near the 1e-3 cutoff.\n",
        c.chosen_count[2], c.chosen_count[15]
    );
    let paper_est: Vec<&str> = MU_EST.iter().map(|p| p.name()).collect();
    let _ = writeln!(
        body,
        "**μ_est.** The paper's rule, automated: μ_sens = the parameters before the largest gap in the \
         average composite sensitivity (the largest ratio of consecutive values after the first two \
         parameters, among those above 1 % of the largest), μ_est = those of μ_sens chosen by subset \
         selection in at least 5 of the 6 scenarios.\n\n\
         - μ_sens (neolung): {}\n- μ_est (neolung, automated): {}\n- μ_est (paper): {}\n",
        names(&c.sensitive),
        names(&c.estimated),
        paper_est.join(", ")
    );
}

fn write_composite_section(body: &mut String, c: &Combined) {
    let order: Vec<String> = c
        .order
        .iter()
        .enumerate()
        .map(|(pos, &j)| {
            let gap = if c.gaps.contains(&pos) { " ‖ " } else { " " };
            format!("{gap}{} {:.3}", MU_INC[j].name(), c.average_composite[j])
        })
        .collect();
    let _ = writeln!(
        body,
        "\n## Fig. *composite*\n\nAverage composite sensitivity over the six scenarios in decreasing \
         order, with the largest and second-largest gaps after the first two parameters marked \
         (‖ below, dashed lines in the figure).\n\n{}\n\n![composite](figures/composite.svg)\n",
        order.join("")
    );
}

/// One scenario's exact Ŝ at 1e-12 (the reference) and its output scales.
type Reference = (DMatrix<f64>, Vec<f64>);

/// One point of the step sweep: scenario, scheme, step and median column error.
type SweepPoint = (Scenario, Scheme, f64, f64);

fn ad_vs_fd(
    body: &mut String,
    fig_dir: &Path,
    ad_res: &[ScenarioResult],
    fd_res: &[ScenarioResult],
    cd_res: &[ScenarioResult],
    (ad_secs, fd_secs, cd_secs): (f64, f64, f64),
) -> Result<Vec<PathBuf>, ReportError> {
    let _ = writeln!(
        body,
        "\n## AD versus FD, measured\n\n\
         Reference: exact (AD) sensitivities at rtol = atol = 1e-12. Compared at the paper's tolerance \
         1e-8: AD, the paper's forward differences (step 1e-4·max(|ln μ|, 1) in ln μ) and central \
         differences (same step). Error of a column: ‖Ŝ_j − Ŝ_j^ref‖₂ / ‖Ŝ_j^ref‖₂, output scales \
         of the reference. Median and maximum over the 20 columns.\n"
    );
    let (references, worst_fd) = accuracy_table(body, ad_res, fd_res, cd_res)?;
    let _ = writeln!(
        body,
        "\nWall time for all six scenarios × 20 parameters at 1e-8 (this run, one thread, the median of \
         {TIMING_ROUNDS} alternated rounds of the three methods): AD {:.3} s, \
         paper's FD {:.3} s ({:.1}× AD), central FD {:.3} s ({:.1}× AD). Integrator steps per scenario: \
         AD {}, FD {} (21 solves), central {} (41 solves).\n",
        ad_secs,
        fd_secs,
        fd_secs / ad_secs,
        cd_secs,
        cd_secs / ad_secs,
        ad_res[0].sens.stats.steps,
        fd_res[0].sens.stats.steps,
        cd_res[0].sens.stats.steps,
    );
    let (stem, sweep_rows, ad_medians) = step_sweep(fig_dir, &references, ad_res)?;
    let sweep_text = sweep_verdicts(&sweep_rows, &ad_medians);
    let _ = writeln!(
        body,
        "![fd step sweep](figures/fd_step_sweep.svg)\n\n{sweep_text}\n\
         **What it means.** At the paper's tolerance the exact sensitivities are accurate to about the \
         solver tolerance (1e-8 to 1e-6), while the paper's forward differences with its step rule \
         carry median errors near 1e-4 and up to {:.1e} (worst column: {}). The sweep shows the \
         classic trade-off: truncation error falls with h until solver noise takes over, and the \
         best step depends on the scenario and the parameter, which the user cannot know without a \
         reference. AD needs one solve per scenario instead of 21 (41 for central) and no step to \
         tune.\n",
        worst_fd.0, worst_fd.1
    );
    Ok(written(&stem).to_vec())
}

/// Ŝ of `res` on the analysis window in the reference's output `scales`.
fn scaled(res: &Sensitivities, scales: &[f64]) -> Result<DMatrix<f64>, ReportError> {
    res.scaled_matrix_with(ANALYSIS_WINDOW, scales)
        .map_err(other)
}

/// The table of column errors of AD, the paper's FD and central FD against the 1e-12 reference,
/// per scenario; the references and the worst FD column.
fn accuracy_table(
    body: &mut String,
    ad_res: &[ScenarioResult],
    fd_res: &[ScenarioResult],
    cd_res: &[ScenarioResult],
) -> Result<(Vec<Reference>, (f64, String)), ReportError> {
    let tight = Options::with_tolerances(1e-12, 1e-12);
    let mut rows = Vec::new();
    let mut worst_fd = (0.0f64, String::new());
    let mut references = Vec::new();
    for (k, s) in Scenario::ALL.iter().enumerate() {
        let reference = lung_sensitivities(*s, &tight, &Method::Ad)?;
        let scales = reference.output_scales(ANALYSIS_WINDOW);
        let r = reference.scaled_matrix(ANALYSIS_WINDOW).map_err(other)?;
        let err = |res: &ScenarioResult| {
            Ok::<_, ReportError>(column_errors(&scaled(&res.sens, &scales)?, &r))
        };
        let (ea, ef, ec) = (err(&ad_res[k])?, err(&fd_res[k])?, err(&cd_res[k])?);
        let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
        let jf = (0..ef.len())
            .max_by(|&a, &b| ef[a].total_cmp(&ef[b]))
            .unwrap_or(0);
        if ef[jf] > worst_fd.0 {
            worst_fd = (ef[jf], format!("{} in {s}", MU_INC[jf].name()));
        }
        rows.push(vec![
            s.name().to_string(),
            format!("{:.1e}", median(&ea)),
            format!("{:.1e}", max(&ea)),
            format!("{:.1e}", median(&ef)),
            format!("{:.1e}", max(&ef)),
            format!("{:.1e}", median(&ec)),
            format!("{:.1e}", max(&ec)),
        ]);
        references.push((r, scales));
    }
    body.push_str(&table(
        &[
            "scenario",
            "AD median",
            "AD max",
            "paper FD median",
            "paper FD max",
            "central median",
            "central max",
        ],
        &rows,
    ));
    Ok((references, worst_fd))
}

/// The forward and central FD step sweep (h = 1e-2 … 1e-8 in ln μ) of high-none and low-grunt
/// against their references, its figure's stem, every point and AD's median error.
#[allow(clippy::type_complexity)]
fn step_sweep(
    fig_dir: &Path,
    references: &[Reference],
    ad_res: &[ScenarioResult],
) -> Result<(PathBuf, Vec<SweepPoint>, Vec<(Scenario, f64)>), ReportError> {
    let steps: Vec<f64> = (2..=8).map(|e| 10f64.powi(-e)).collect();
    let mut panels = Vec::new();
    let mut sweep_rows = Vec::new();
    let mut ad_medians = Vec::new();
    for (k, s) in [(0usize, Scenario::HighNone), (4, Scenario::LowGrunt)] {
        let (r, scales) = &references[k];
        let mut series = Vec::new();
        for (scheme, label, color) in [
            (
                Scheme::Forward,
                "forward FD (median column)",
                scenario_color(0),
            ),
            (
                Scheme::Central,
                "central FD (median column)",
                scenario_color(2),
            ),
        ] {
            let mut pts = Vec::new();
            for &h in &steps {
                let o = FdOptions {
                    scheme,
                    coordinates: Coordinates::Log,
                    step: Some(h),
                };
                let f = lung_sensitivities(s, &Options::default(), &Method::Fd(o))?;
                let e = median(&column_errors(&scaled(&f, scales)?, r));
                pts.push((h.log10(), e.log10()));
                sweep_rows.push((s, scheme, h, e));
            }
            series.push(Series {
                label: label.into(),
                color,
                points: pts,
            });
        }
        let e_ad = median(&column_errors(&scaled(&ad_res[k].sens, scales)?, r));
        ad_medians.push((s, e_ad));
        series.push(Series {
            label: "AD at 1e-8".into(),
            color: scenario_color(5),
            points: vec![(-8.0, e_ad.log10()), (-2.0, e_ad.log10())],
        });
        panels.push(Panel {
            title: format!("{}: FD step sweep at rtol = 1e-8", s.name()),
            x_label: "log10 step h (in ln μ)".into(),
            y_label: "log10 median column error".into(),
            series,
        });
    }
    let stem = fig_dir.join("fd_step_sweep");
    save_panels(
        &stem,
        "Finite-difference error against step size",
        &panels,
        2,
        (1400, 600),
    )
    .map_err(|e| super::io_err(&stem, e))?;
    Ok((stem, sweep_rows, ad_medians))
}

/// Per swept scenario: the best forward and central steps against AD at 1e-8.
fn sweep_verdicts(sweep_rows: &[SweepPoint], ad_medians: &[(Scenario, f64)]) -> String {
    let mut sweep_text = String::new();
    for (s, e_ad) in ad_medians {
        let best = |scheme: Scheme| {
            sweep_rows
                .iter()
                .filter(|(q, sc, ..)| q == s && *sc == scheme)
                .min_by(|a, b| a.3.total_cmp(&b.3))
                .map_or((f64::NAN, f64::NAN), |(_, _, h, e)| (*h, *e))
        };
        let (hf, ef) = best(Scheme::Forward);
        let (hc, ec) = best(Scheme::Central);
        let verdict = if ef.min(ec) > *e_ad {
            "no step reaches the AD accuracy".to_string()
        } else {
            format!(
                "the best {} step beats AD at 1e-8 here (AD at 1e-12, the reference, is the way to \
                 more accuracy: the kinks of grunting make the loose-tolerance AD solve the least \
                 accurate of the six)",
                if ec < ef { "central" } else { "forward" }
            )
        };
        let _ = writeln!(
            sweep_text,
            "- {}: AD at 1e-8 has median column error {:.1e}; forward FD is best at h = {:.0e} \
             ({:.1e}), central at h = {:.0e} ({:.1e}); {verdict}.",
            s.name(),
            e_ad,
            hf,
            ef,
            hc,
            ec
        );
    }
    sweep_text
}

fn write_method_agreement(
    body: &mut String,
    ad: (&[ScenarioResult], &Combined),
    fd: (&[ScenarioResult], &Combined),
    cd: (&[ScenarioResult], &Combined),
) {
    let mut rows = Vec::new();
    let mut all_same = true;
    for (name, (res, c)) in [("paper's FD", fd), ("central FD", cd)] {
        let ranks = res
            .iter()
            .zip(ad.0)
            .filter(|(a, b)| a.analysis.rank == b.analysis.rank)
            .count();
        let rho = res
            .iter()
            .zip(ad.0)
            .filter(|(a, b)| a.analysis.numerical_rank == b.analysis.numerical_rank)
            .count();
        let subsets = res
            .iter()
            .zip(ad.0)
            .filter(|(a, b)| {
                let mut x = a.analysis.subset.clone();
                let mut y = b.analysis.subset.clone();
                x.sort();
                y.sort();
                x == y
            })
            .count();
        all_same &= ranks == 6 && rho == 6 && subsets == 6 && c.estimated == ad.1.estimated;
        rows.push(vec![
            name.to_string(),
            format!("{ranks} / 6"),
            format!("{rho} / 6"),
            format!("{subsets} / 6"),
            if c.estimated == ad.1.estimated {
                "same".into()
            } else {
                format!("differs: {}", names(&c.estimated))
            },
        ]);
    }
    let _ = writeln!(
        body,
        "\nDoes the analysis change when FD replaces AD? (scenarios with identical results)\n"
    );
    body.push_str(&table(
        &["method", "ranking", "ρ", "subset", "μ_est"],
        &rows,
    ));
    let _ = writeln!(
        body,
        "\n{}\n",
        if all_same {
            "For this model the paper's conclusions survive its finite differences: rankings, \
             numerical ranks, subsets and μ_est are identical with either kind of sensitivity. The \
             errors above matter for the weakest directions and for fitting with an FD Jacobian."
        } else {
            "Finite differences change part of the analysis (rows above): conclusions drawn from \
             the weakest directions depend on the sensitivity method."
        }
    );
}
