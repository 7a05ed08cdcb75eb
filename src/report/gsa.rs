//! Report section "Global sensitivity": Sobol', Morris and DGSM of the breath-4 quantities and
//! the misfit in all six scenarios, over the paper's start box 0.5–1.5 × nominal.

use super::ReportError;
use super::Section;
use super::figures::{
    BarPanel, BarSeries, Panel, ScatterPanel, Series, save_bars, save_panels, save_scatter,
    scenario_color,
};
use super::markdown::table;
use crate::gsa::{self, Plan, Results, dgsm, morris, sobol};
use crate::models::analysis;
use crate::models::catalogue::Catalogued;
use crate::models::lung::LungModel;
use crate::models::lung::SensParam;
use crate::models::lung::params::MU_EST;
use crate::models::lung::quantities::QUANTITIES;
use crate::models::lung::scenario::Scenario;
use crate::models::screening::{BoxChoice, RepeatedLocal, repeated_local, screening_box};
use crate::ode::Options;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The misfit is the last quantity.
const MISFIT: usize = 4;

fn plan(quick: bool) -> Plan {
    let (n, r, b) = if quick { (32, 4, 50) } else { (512, 64, 500) };
    let seed = 2019;
    Plan {
        morris: Some(morris::Options {
            trajectories: r,
            bootstrap: b,
            seed,
            levels: 4,
        }),
        sobol: Some(sobol::Options {
            samples: n,
            bootstrap: b,
            seed,
        }),
        dgsm: Some(dgsm::Options {
            samples: n,
            bootstrap: b,
            seed,
        }),
    }
}

/// The paper's symbol of an input name.
fn symbol(name: &str) -> String {
    match SensParam::parse(name) {
        Ok(SensParam::Param(id)) => id.info().symbol.to_string(),
        _ => name.to_string(),
    }
}

/// Writes the section; returns its stage times and figures.
pub(crate) fn write_section(
    body: &mut String,
    fig_dir: &Path,
    quick: bool,
) -> Result<Section, ReportError> {
    let t = Instant::now();
    let plan = plan(quick);
    let mut all: Vec<(Scenario, Results)> = Vec::new();
    // The screening every model shares, over the lung's own box: the 20 analysed parameters
    // on 0.5–1.5 × their values.
    for &s in &Scenario::ALL {
        let err = |e: super::Cause| super::failed(s, e);
        let m = LungModel::scenario(s.name()).map_err(|e| err(e.into()))?;
        let bounds = screening_box(&m, &BoxChoice::Own, None).map_err(|e| err(e.into()))?;
        let r = analysis::screen(&m, &bounds, &plan, &Options::default(), &|_| {})
            .map_err(|e| err(e.into()))?;
        all.push((s, r));
    }
    let secs = t.elapsed().as_secs_f64();
    intro(body, &plan, secs);
    misfit_table(body, &all);
    top_table(body, &all);
    consistency(body, &all);
    failures(body, &all);
    mu_est(body, &all);
    let mut figures = write_figures(body, fig_dir, &all)?;
    let t = Instant::now();
    let points = if quick { 8 } else { 100 };
    let local = local_analyses(points)?;
    figures.extend(write_local(body, fig_dir, &local)?);
    Ok(Section {
        stages: vec![
            ("global sensitivity: Morris, Sobol', DGSM".into(), secs),
            ("repeated local analysis".into(), t.elapsed().as_secs_f64()),
        ],
        figures,
    })
}

/// The repeated local analysis of every scenario over the start box, at `points` points.
fn local_analyses(points: usize) -> Result<Vec<RepeatedLocal>, ReportError> {
    (Scenario::ALL.iter())
        .map(|&s| {
            let err = |e: super::Cause| super::failed(format!("repeated local analysis, {s}"), e);
            let m = LungModel::scenario(s.name()).map_err(|e| err(e.into()))?;
            let b =
                screening_box(&m, &BoxChoice::Range(0.5, 1.5), None).map_err(|e| err(e.into()))?;
            repeated_local(s.name(), m, &b, &Options::default(), points, 2019)
                .map_err(|e| err(e.into()))
        })
        .collect()
}

fn sobol_of(r: &Results) -> Option<&sobol::SobolResult> {
    r.sobol.as_ref()
}

fn intro(body: &mut String, plan: &Plan, secs: f64) {
    let n = plan.sobol.as_ref().map_or(0, |o| o.samples);
    let r = plan.morris.as_ref().map_or(0, |o| o.trajectories);
    let runs = plan.runs(20) * Scenario::ALL.len();
    let _ = writeln!(
        body,
        "\n## Global sensitivity\n\n\
         `neolung gsa` on all six scenarios: the 20 analysed parameters independent and uniform on \
         0.5–1.5 × their nominal values (the paper's start range, linear), the others fixed. \
         Quantities of breath 4: tidal volume V_T, end-expiratory lung volume EELV, peak \
         inspiratory flow, the P_pl swing; and the misfit, the paper's scaled rᵀr of V̇ and P_pl on \
         2–4 s against the nominal outputs (what a fit sees). Sobol' with N = {n} rows \
         (N·22 runs, Saltelli's S_i and Jansen's S_T, 95 % bootstrap intervals), DGSM with N = {n} \
         exact gradients, Morris with {r} trajectories: {runs} model evaluations in {secs:.1} s.\n"
    );
}

/// Inputs whose largest S_T of quantity `q` over the scenarios is at least `floor`, by that
/// largest value.
fn influential(all: &[(Scenario, Results)], q: usize, floor: f64) -> Vec<(usize, f64)> {
    let Some(names) = all.first().map(|(_, r)| &r.space.names) else {
        return Vec::new();
    };
    let mut v: Vec<(usize, f64)> = (0..names.len())
        .map(|i| {
            let m = (all.iter())
                .filter_map(|(_, r)| {
                    sobol_of(r)?
                        .quantities
                        .get(q)?
                        .total
                        .get(i)
                        .map(|t| t.estimate)
                })
                .fold(f64::NEG_INFINITY, f64::max);
            (i, m)
        })
        .filter(|&(_, m)| m >= floor)
        .collect();
    v.sort_by(|a, b| b.1.total_cmp(&a.1));
    v
}

fn misfit_table(body: &mut String, all: &[(Scenario, Results)]) {
    let Some(names) = all.first().map(|(_, r)| r.space.names.clone()) else {
        return;
    };
    let rows: Vec<Vec<String>> = influential(all, MISFIT, 0.01)
        .iter()
        .map(|&(i, _)| {
            let mut row = vec![symbol(&names[i])];
            row.extend(all.iter().map(|(_, r)| {
                sobol_of(r)
                    .and_then(|s| s.quantities.get(MISFIT))
                    .map_or("n/a".into(), |q| {
                        let t = q.total[i];
                        format!(
                            "{:.3} ({:.3}–{:.3}); S_i {:.3}",
                            t.estimate, t.low, t.high, q.first[i].estimate
                        )
                    })
            }));
            let member = MU_EST.iter().any(|p| p.name() == names[i]);
            row.push(if member { "yes" } else { "no" }.into());
            row
        })
        .collect();
    let _ = writeln!(
        body,
        "\n**Total Sobol' indices S_T of the misfit** (95 % interval; first-order S_i), for the inputs \
         with S_T ≥ 0.01 in some scenario:\n"
    );
    let mut headers = vec!["input"];
    headers.extend(Scenario::ALL.iter().map(|s| s.name()));
    headers.push("in μ_est");
    body.push_str(&table(&headers, &rows));
    let small = names.len() - rows.len();
    let _ = writeln!(
        body,
        "\nThe other {small} inputs have S_T < 0.01 in every scenario.\n"
    );
}

fn top_table(body: &mut String, all: &[(Scenario, Results)]) {
    let rows: Vec<Vec<String>> = all
        .iter()
        .map(|(s, r)| {
            let mut row = vec![s.name().to_string()];
            for q in 0..QUANTITIES.len() {
                let cell = sobol_of(r).and_then(|so| so.quantities.get(q)).map_or(
                    "n/a".to_string(),
                    |qi| {
                        let mut v: Vec<(usize, f64)> =
                            qi.total.iter().map(|t| t.estimate).enumerate().collect();
                        v.sort_by(|a, b| b.1.total_cmp(&a.1));
                        (v.iter().take(3))
                            .map(|&(i, t)| format!("{} {t:.2}", symbol(&r.space.names[i])))
                            .collect::<Vec<_>>()
                            .join(", ")
                    },
                );
                row.push(cell);
            }
            row
        })
        .collect();
    let _ = writeln!(body, "\n**The three largest S_T of each quantity:**\n");
    let mut headers = vec!["scenario"];
    headers.extend(QUANTITIES);
    body.push_str(&table(&headers, &rows));
}

/// DGSM's bound against Sobol' S_T, and Morris μ* against S_T (rank correlation).
fn consistency(body: &mut String, all: &[(Scenario, Results)]) {
    let (mut cells, mut below) = (0, Vec::new());
    let mut rhos = Vec::new();
    for (s, r) in all {
        let (Some(so), Some(dg), Some(mo)) = (&r.sobol, &r.dgsm, &r.morris) else {
            continue;
        };
        for (q, (sq, dq)) in so.quantities.iter().zip(&dg.quantities).enumerate() {
            for (i, (t, b)) in sq.total.iter().zip(&dq.bound).enumerate() {
                cells += 1;
                // Inconsistent only if the bound lies below S_T beyond both intervals.
                if b.high < t.low {
                    below.push(format!(
                        "{} of {} in {s}",
                        symbol(&r.space.names[i]),
                        QUANTITIES[q]
                    ));
                }
            }
            if let Some(mq) = mo.quantities.get(q) {
                let st: Vec<f64> = sq.total.iter().map(|t| t.estimate).collect();
                let ms: Vec<f64> = mq.mu_star.iter().map(|m| m.estimate).collect();
                rhos.push(spearman(&st, &ms));
            }
        }
    }
    rhos.sort_by(f64::total_cmp);
    let med = rhos.get(rhos.len() / 2).copied().unwrap_or(f64::NAN);
    let _ = writeln!(
        body,
        "\n**Three methods, one picture.** The DGSM bound ν_i(b_i − a_i)²/(π² V) lies at or above \
         Sobol' S_T (within the two intervals) in {} of {cells} (scenario, quantity, input) cells{}. \
         Morris μ* ranks the inputs as S_T does: Spearman correlation between μ* and S_T over the \
         20 inputs, median {med:.2} (range {:.2}–{:.2}) over the 30 (scenario, quantity) pairs.\n",
        cells - below.len(),
        if below.is_empty() {
            String::new()
        } else {
            format!("; below it: {}", below.join(", "))
        },
        rhos.first().copied().unwrap_or(f64::NAN),
        rhos.last().copied().unwrap_or(f64::NAN),
    );
}

/// Spearman's rank correlation (ties by order).
fn spearman(a: &[f64], b: &[f64]) -> f64 {
    let rank = |v: &[f64]| {
        let mut idx: Vec<usize> = (0..v.len()).collect();
        idx.sort_by(|&i, &j| v[i].total_cmp(&v[j]));
        let mut r = vec![0.0; v.len()];
        for (k, &i) in idx.iter().enumerate() {
            r[i] = k as f64;
        }
        r
    };
    let (ra, rb) = (rank(a), rank(b));
    let n = ra.len() as f64;
    let m = (n - 1.0) / 2.0;
    let cov: f64 = ra.iter().zip(&rb).map(|(x, y)| (x - m) * (y - m)).sum();
    let var: f64 = ra.iter().map(|x| (x - m).powi(2)).sum();
    cov / var
}

fn failures(body: &mut String, all: &[(Scenario, Results)]) {
    let rows: Vec<Vec<String>> = all
        .iter()
        .map(|(s, r)| {
            let f = |x: Option<(&gsa::Failures, usize)>| {
                x.map_or("n/a".into(), |(f, n)| format!("{} of {n}", f.points))
            };
            vec![
                s.name().to_string(),
                f(r.morris.as_ref().map(|m| (&m.failures, m.runs))),
                f(r.sobol.as_ref().map(|m| (&m.failures, m.runs))),
                r.sobol.as_ref().map_or("n/a".into(), |m| {
                    format!("{} of {}", m.rows_used, m.options.samples)
                }),
                f(r.dgsm.as_ref().map(|m| (&m.failures, m.options.samples))),
            ]
        })
        .collect();
    let _ = writeln!(
        body,
        "\n**Failed runs.** Where the box reaches parameter sets whose state leaves the model's \
         domain from the published P_el(0) (C_A ≤ 0 in the first milliseconds) or the integrator \
         cannot meet its tolerance, the run fails; Sobol' leaves those rows out, Morris the \
         effects, DGSM the points (docs/gsa.md).\n"
    );
    body.push_str(&table(
        &[
            "scenario",
            "Morris runs failed",
            "Sobol' runs failed",
            "Sobol' rows used",
            "DGSM points failed",
        ],
        &rows,
    ));
}

fn mu_est(body: &mut String, all: &[(Scenario, Results)]) {
    let Some(names) = all.first().map(|(_, r)| r.space.names.clone()) else {
        return;
    };
    let strong: Vec<usize> = influential(all, MISFIT, 0.05)
        .iter()
        .map(|&(i, _)| i)
        .collect();
    let member = |i: usize| MU_EST.iter().any(|p| p.name() == names[i]);
    let list = |v: Vec<String>| {
        if v.is_empty() {
            "none".to_string()
        } else {
            v.join(", ")
        }
    };
    let both = list(
        strong
            .iter()
            .filter(|&&i| member(i))
            .map(|&i| symbol(&names[i]))
            .collect(),
    );
    let outside = list(
        strong
            .iter()
            .filter(|&&i| !member(i))
            .map(|&i| symbol(&names[i]))
            .collect(),
    );
    let weak = list(
        (0..names.len())
            .filter(|&i| member(i) && !strong.contains(&i))
            .map(|i| symbol(&names[i]))
            .collect(),
    );
    let gap = |i: usize| {
        (all.iter()).any(|(_, r)| {
            sobol_of(r)
                .and_then(|s| s.quantities.get(MISFIT))
                .is_some_and(|q| q.total[i].estimate - q.first[i].estimate > 0.2)
        })
    };
    let interacting = list(
        (0..names.len())
            .filter(|&i| gap(i))
            .map(|i| symbol(&names[i]))
            .collect(),
    );
    let _ = writeln!(
        body,
        "\n**What it says about μ_est.** Globally over the box, the misfit has S_T ≥ 0.05 in some \
         scenario for: {both} (in μ_est); {outside} (outside μ_est). Members of μ_est below 0.05 \
         everywhere: {weak}. The paper chose μ_est from local sensitivities at the nominal values; \
         the total indices say which parameters move the fit's cost over the whole start box, \
         interactions included. S_T above S_i by more than 0.2 in some scenario (interaction: the \
         input's effect depends on the others): {interacting}.\n"
    );
}

/// Per scenario, the misfit's S_i and S_T of its 8 largest S_T.
fn sobol_panels(all: &[(Scenario, Results)]) -> Vec<BarPanel> {
    (all.iter())
        .filter_map(|(s, r)| {
            let q = sobol_of(r)?.quantities.get(MISFIT)?;
            let mut order: Vec<usize> = (0..q.total.len()).collect();
            order.sort_by(|&a, &b| q.total[b].estimate.total_cmp(&q.total[a].estimate));
            order.truncate(8);
            let series = |label: &str, c: usize, v: &[gsa::Interval]| BarSeries {
                label: label.into(),
                color: scenario_color(c),
                values: order
                    .iter()
                    .map(|&i| (v[i].estimate, v[i].low, v[i].high))
                    .collect(),
            };
            Some(BarPanel {
                title: s.name().into(),
                labels: order.iter().map(|&i| symbol(&r.space.names[i])).collect(),
                y_label: "index".into(),
                series: vec![series("S_i", 4, &q.first), series("S_T", 1, &q.total)],
            })
        })
        .collect()
}

/// Per scenario, the misfit's Morris μ*–σ plane.
fn morris_panels(all: &[(Scenario, Results)]) -> Vec<ScatterPanel> {
    (all.iter())
        .filter_map(|(s, r)| {
            let q = r.morris.as_ref()?.quantities.get(MISFIT)?;
            Some(ScatterPanel {
                title: s.name().into(),
                x_label: "μ*".into(),
                y_label: "σ".into(),
                points: (0..q.mu.len())
                    .map(|i| (q.mu_star[i].estimate, q.sigma[i], symbol(&r.space.names[i])))
                    .collect(),
            })
        })
        .collect()
}

fn write_figures(
    body: &mut String,
    fig_dir: &Path,
    all: &[(Scenario, Results)],
) -> Result<Vec<PathBuf>, ReportError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |e: String| super::io_err(&path, e)
    };
    let bars = sobol_panels(all);
    let planes = morris_panels(all);
    let stem = fig_dir.join("gsa_sobol_misfit");
    save_bars(
        &stem,
        "Sobol' indices of the misfit (8 largest S_T)",
        &bars,
        2,
        (1200, 1100),
    )
    .map_err(io(&stem))?;
    let stem2 = fig_dir.join("gsa_morris_misfit");
    save_scatter(
        &stem2,
        "Morris μ*–σ of the misfit",
        &planes,
        2,
        (1100, 1100),
    )
    .map_err(io(&stem2))?;
    let stem3 = fig_dir.join("gsa_sobol_convergence");
    save_panels(
        &stem3,
        "Convergence of S_T of the misfit over N (members of μ_est)",
        &convergence_panels(all),
        2,
        (1200, 1100),
    )
    .map_err(io(&stem3))?;
    let _ = writeln!(
        body,
        "\n![Sobol' indices of the misfit](figures/gsa_sobol_misfit.svg)\n\n\
         ![Morris μ*–σ plane of the misfit](figures/gsa_morris_misfit.svg)\n\n\
         The estimates on the first N/2ᵏ rows of the same sequence show how far N = {} has \
         converged:\n\n\
         ![Convergence of the Sobol' indices](figures/gsa_sobol_convergence.svg)\n",
        all.first()
            .and_then(|(_, r)| sobol_of(r))
            .map_or(0, |so| so.options.samples)
    );
    let mut out = super::figures::written(&stem).to_vec();
    out.extend(super::figures::written(&stem2));
    out.extend(super::figures::written(&stem3));
    Ok(out)
}

/// Per scenario, S_T of the misfit against log₂ of the rows used, for the members of μ_est.
fn convergence_panels(all: &[(Scenario, Results)]) -> Vec<Panel> {
    (all.iter())
        .filter_map(|(s, r)| {
            let q = sobol_of(r)?.quantities.get(MISFIT)?;
            let series = (r.space.names.iter().enumerate())
                .filter(|(_, n)| MU_EST.iter().any(|p| p.name() == n.as_str()))
                .enumerate()
                .map(|(c, (i, n))| Series {
                    label: symbol(n),
                    color: scenario_color(c),
                    points: (q.convergence.iter())
                        .map(|k| ((k.rows as f64).log2(), k.total[i]))
                        .collect(),
                })
                .collect();
            Some(Panel {
                title: s.name().into(),
                x_label: "log₂ N (rows used)".into(),
                y_label: "S_T".into(),
                series,
            })
        })
        .collect()
}

/// The repeated local analysis: how often μ_est's members are chosen, and ρ's spread.
fn write_local(
    body: &mut String,
    fig_dir: &Path,
    local: &[RepeatedLocal],
) -> Result<Vec<PathBuf>, ReportError> {
    let Some(first) = local.first() else {
        return Ok(Vec::new());
    };
    local_table(body, first, local);
    let stem = fig_dir.join("local_subsets");
    save_bars(
        &stem,
        "Repeated local analysis: how often each parameter is chosen",
        &subset_panels(local),
        2,
        (1500, 1100),
    )
    .map_err(|e| super::io_err(&stem, e))?;
    let stem2 = fig_dir.join("local_ranks");
    save_bars(
        &stem2,
        "Repeated local analysis: each parameter's rank (median, 10–90 %) and ρ",
        &rank_panels(local),
        2,
        (1500, 1500),
    )
    .map_err(|e| super::io_err(&stem2, e))?;
    let _ = writeln!(
        body,
        "\n![Repeated local analysis](figures/local_subsets.svg)\n\n\
         The distributions over the points: each parameter's composite-sensitivity rank (bar: \
         median; whiskers: 10th to 90th percentile; 1 = most sensitive), and in the last panel \
         the numerical rank ρ per scenario.\n\n\
         ![Rank distributions of the repeated local analysis](figures/local_ranks.svg)\n"
    );
    let mut out = super::figures::written(&stem).to_vec();
    out.extend(super::figures::written(&stem2));
    Ok(out)
}

/// The table of the repeated local analysis: per scenario the points analysed, ρ's range, how
/// often each member of μ_est is chosen and the most chosen parameter outside it.
fn local_table(body: &mut String, first: &RepeatedLocal, local: &[RepeatedLocal]) {
    let est: Vec<usize> = (0..first.params.len())
        .filter(|&j| MU_EST.iter().any(|p| p.name() == first.params[j]))
        .collect();
    let rows: Vec<Vec<String>> = local.iter().map(|l| local_row(l, &est)).collect();
    let _ = writeln!(
        body,
        "\n**Repeated local analysis.** The paper's ranking and SVD/QR subset of Ŝ at {} \
         Latin-hypercube points of the same box, per scenario: the numerical rank ρ, the fraction \
         of points at which each member of μ_est is in the subset, and the parameter outside μ_est \
         chosen most often.\n",
        first.points
    );
    let mut headers = vec!["scenario", "points analysed", "ρ"];
    let syms: Vec<String> = est.iter().map(|&j| symbol(&first.params[j])).collect();
    headers.extend(syms.iter().map(String::as_str));
    headers.push("most chosen outside μ_est");
    body.push_str(&table(&headers, &rows));
}

/// One scenario's row of [`local_table`]; `est` holds μ_est's columns.
fn local_row(l: &RepeatedLocal, est: &[usize]) -> Vec<String> {
    let used = l.numerical_rank.len();
    let share = |j: usize| l.in_subset[j] as f64 / used.max(1) as f64;
    let mut rho = l.numerical_rank.clone();
    rho.sort_unstable();
    let mut row = vec![
        l.scenario.clone(),
        format!("{used} of {}", l.points),
        format!(
            "{}–{} (median {})",
            rho.first().copied().unwrap_or(0),
            rho.last().copied().unwrap_or(0),
            rho.get(used / 2).copied().unwrap_or(0)
        ),
    ];
    row.extend(est.iter().map(|&j| format!("{:.2}", share(j))));
    let others = (0..l.params.len())
        .filter(|j| !est.contains(j))
        .max_by_key(|&j| l.in_subset[j])
        .map_or("n/a".into(), |j| {
            format!("{} {:.2}", symbol(&l.params[j]), share(j))
        });
    row.push(others);
    row
}

/// One panel per scenario: the share of points at which each parameter is in the subset.
fn subset_panels(local: &[RepeatedLocal]) -> Vec<BarPanel> {
    (local.iter())
        .map(|l| {
            let used = l.numerical_rank.len().max(1) as f64;
            let mut order: Vec<usize> = (0..l.params.len()).collect();
            order.sort_by(|&a, &b| l.in_subset[b].cmp(&l.in_subset[a]));
            let share = |&j: &usize| {
                let f = l.in_subset[j] as f64 / used;
                (f, f, f)
            };
            BarPanel {
                title: l.scenario.clone(),
                labels: order.iter().map(|&j| symbol(&l.params[j])).collect(),
                y_label: "fraction in subset".into(),
                series: vec![BarSeries {
                    label: "in the SVD/QR subset".into(),
                    color: scenario_color(1),
                    values: order.iter().map(share).collect(),
                }],
            }
        })
        .collect()
}

/// The q-quantile of sorted values (nearest rank).
fn quantile(sorted: &[usize], q: f64) -> f64 {
    let k = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len().max(1));
    sorted.get(k - 1).map_or(f64::NAN, |&v| v as f64)
}

/// One panel of rank distributions per scenario, then one of ρ's distribution.
fn rank_panels(local: &[RepeatedLocal]) -> Vec<BarPanel> {
    let mut panels: Vec<BarPanel> = (local.iter())
        .map(|l| {
            let sorted: Vec<Vec<usize>> = (l.ranks.iter())
                .map(|r| {
                    let mut r = r.clone();
                    r.sort_unstable();
                    r
                })
                .collect();
            let mut order: Vec<usize> = (0..l.params.len()).collect();
            order.sort_by(|&a, &b| quantile(&sorted[a], 0.5).total_cmp(&quantile(&sorted[b], 0.5)));
            BarPanel {
                title: l.scenario.clone(),
                labels: order.iter().map(|&j| symbol(&l.params[j])).collect(),
                y_label: "rank".into(),
                series: vec![BarSeries {
                    label: "rank".into(),
                    color: scenario_color(2),
                    values: (order.iter())
                        .map(|&j| {
                            let r = &sorted[j];
                            (quantile(r, 0.5), quantile(r, 0.1), quantile(r, 0.9))
                        })
                        .collect(),
                }],
            }
        })
        .collect();
    let (lo, hi) = (local.iter().flat_map(|l| l.numerical_rank.iter().copied()))
        .fold((usize::MAX, 0), |(a, b), r| (a.min(r), b.max(r)));
    let rhos: Vec<usize> = (lo..=hi).collect();
    panels.push(BarPanel {
        title: "numerical rank ρ".into(),
        labels: rhos.iter().map(ToString::to_string).collect(),
        y_label: "fraction of points".into(),
        series: (local.iter().enumerate())
            .map(|(c, l)| BarSeries {
                label: l.scenario.clone(),
                color: scenario_color(c),
                values: (rhos.iter())
                    .map(|&r| {
                        let n = l.numerical_rank.iter().filter(|&&x| x == r).count();
                        let f = n as f64 / l.numerical_rank.len().max(1) as f64;
                        (f, f, f)
                    })
                    .collect(),
            })
            .collect(),
    });
    panels
}
