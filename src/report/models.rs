//! The report's sections of the other models (`foster`, `taa`): per model a states figure, its
//! breath quantities per scenario, the local ranking and SVD/QR subsets with their
//! combination, and a Morris screening of breath 5 with the parameters that drive each quantity;
//! for `taa` the phase angle per scenario and what drives it; then each model's designs
//! ([`model_design`](super::model_design)).

use super::Section;
use super::figures::{Panel, Series, save_panels, scenario_color, written};
use super::markdown::table;
use super::{ReportError, io_err};
use crate::gsa::{Plan, morris};
use crate::models::analysis::{self, Identified};
use crate::models::breaths::UNITS;
use crate::models::catalogue::{Catalogued, simulate};
use crate::models::foster::Foster;
use crate::models::taa::{self, Taa};
use crate::ode::Options;
use crate::sens::Method;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

fn other(e: impl Into<super::Cause>) -> ReportError {
    ReportError::Cause(e.into())
}

/// Writes the `foster` and `taa` sections.
pub(crate) fn write_sections(
    body: &mut String,
    fig_dir: &Path,
    quick: bool,
) -> Result<Section, ReportError> {
    let mut out = Section {
        stages: Vec::new(),
        figures: Vec::new(),
    };
    let _ = writeln!(
        body,
        "\n## The other models\n\nThe follow-up paper's treated and deficient lungs (`--model foster`) and \
         the thoraco-abdominal asynchrony model (`--model taa`) through the same engine: each from its \
         exact static balance, at rtol = atol = 1e-8, quantities of breath 5 (the last of five) from a \
         grid of a thousandth of a breath. Both are checked against independent numpy/scipy \
         implementations in CI (`validation/independent/models_scipy.py`)."
    );
    let trajectories = if quick { 8 } else { 100 };
    let foster_states = [
        "treated-cpap0",
        "treated-cpap8",
        "deficient-cpap0",
        "deficient-cpap8",
    ];
    section::<Foster, 4>(
        body,
        fig_dir,
        &foster_states,
        &["treated-cpap0", "deficient-cpap0"],
        trajectories,
        4,
        &mut out,
    )?;
    section::<Taa, 5>(
        body,
        fig_dir,
        &["baseline", "preterm"],
        &["baseline", "nasal-cpap"],
        trajectories,
        60,
        &mut out,
    )?;
    write_saved_morris(
        body,
        if quick { 8 } else { 100 },
        (!quick).then_some(1000),
        &mut out,
    )?;
    super::model_breathing::write(body, quick, &mut out)?;
    super::model_design::write(body, &mut out)?;
    Ok(out)
}

#[allow(clippy::too_many_arguments)]
fn section<M: Catalogued<N>, const N: usize>(
    body: &mut String,
    fig_dir: &Path,
    drawn: &[&str],
    screened: &[&str],
    trajectories: usize,
    levels: usize,
    out: &mut Section,
) -> Result<(), ReportError> {
    let opts = Options::default();
    let table_ = M::table();
    let t = Instant::now();
    let mut rows = Vec::new();
    let mut sims = Vec::new();
    for s in table_.scenarios() {
        let m = M::scenario(s.name).map_err(other)?;
        let sim = simulate(&m, 5.0 * m.period(), 0.01, &opts).map_err(other)?;
        let last = sim.breaths.last().cloned().unwrap_or_default();
        let mut row = vec![
            s.name.to_string(),
            format!("{:.4}", sim.balance.0),
            format!("{:.3}", sim.balance.1),
        ];
        row.extend(last.iter().map(|v| format!("{v:.4}")));
        rows.push(row);
        sims.push((s.name, sim));
    }
    out.stages.push((
        format!("{}: simulate the {} scenarios", M::NAME, rows.len()),
        t.elapsed().as_secs_f64(),
    ));
    let names = sims
        .first()
        .map(|(_, s)| s.quantity_names.clone())
        .unwrap_or_default();
    let _ = writeln!(body, "\n### `{}`: breath 5 per scenario\n", M::NAME);
    let mut head = vec![
        "scenario".to_string(),
        "P_el(0) (cmH2O)".into(),
        "FRC (ml)".into(),
    ];
    head.extend(names.iter().zip(UNITS).map(|(n, u)| format!("{n} ({u})")));
    let head: Vec<&str> = head.iter().map(String::as_str).collect();
    body.push_str(&table(&head, &rows));

    write_states_figure::<M, N>(body, fig_dir, &sims, drawn, out)?;
    // Local ranking and subsets over every scenario.
    let t = Instant::now();
    let all = M::table().scenario_list("all").map_err(other)?;
    let ident = analysis::identify::<M, N>(&all, &Method::Ad, &opts, &|| {}).map_err(other)?;
    out.stages.push((
        format!("{}: exact Ŝ and subsets, every scenario", M::NAME),
        t.elapsed().as_secs_f64(),
    ));
    write_identify::<M, N>(body, &ident);

    write_morris::<M, N>(body, screened, trajectories, levels, out)?;
    Ok(())
}

/// The states figure: the drawn scenarios over breaths 4 and 5.
fn write_states_figure<M: Catalogued<N>, const N: usize>(
    body: &mut String,
    fig_dir: &Path,
    sims: &[(&str, crate::models::catalogue::Simulation<N>)],
    drawn: &[&str],
    out: &mut Section,
) -> Result<(), ReportError> {
    let stem = fig_dir.join(format!("{}_states", M::NAME));
    let panels = states_panels::<M, N>(sims, drawn);
    save_panels(
        &stem,
        &format!("{}: breaths 4-5", M::NAME),
        &panels,
        2,
        (1400, 1000),
    )
    .map_err(|e| io_err(&stem, e))?;
    out.figures.extend(written(&stem));
    let _ = writeln!(
        body,
        "\n![{} states](figures/{}_states.svg)\n",
        M::NAME,
        M::NAME
    );

    Ok(())
}

/// Scenario `name`'s rows of the Morris table: per quantity the failed runs and the inputs
/// with μ* above 5 % of the largest, by μ* (σ/μ*).
fn morris_rows<M: Catalogued<N>, const N: usize>(
    name: &str,
    plan: &Plan,
    opts: &Options,
) -> Result<Vec<Vec<String>>, ReportError> {
    let m = M::scenario(name).map_err(other)?;
    let bounds: Vec<(String, f64, f64)> = (m.default_box().into_iter())
        .map(|(n, a, b)| (n.to_string(), a, b))
        .collect();
    let r = analysis::screen(&m, &bounds, plan, opts, &|_| {}).map_err(other)?;
    let Some(mo) = r.morris else {
        return Ok(Vec::new());
    };
    let row = |q: &crate::gsa::morris::Effects| {
        let top = q.mu_star.iter().map(|i| i.estimate).fold(0.0, f64::max);
        let mut order: Vec<usize> = (0..mo.inputs.len())
            .filter(|&i| q.mu_star[i].estimate > 0.05 * top)
            .collect();
        order.sort_by(|&a, &b| q.mu_star[b].estimate.total_cmp(&q.mu_star[a].estimate));
        let list: Vec<String> = (order.iter())
            .map(|&i| {
                let ratio = q.sigma[i] / q.mu_star[i].estimate.max(f64::MIN_POSITIVE);
                format!("{} ({ratio:.2})", mo.inputs[i])
            })
            .collect();
        vec![
            name.to_string(),
            q.name.clone(),
            format!("{}", mo.failures.points),
            list.join(", "),
        ]
    };
    Ok(mo.quantities.iter().map(row).collect())
}

/// Morris screening of breath 5 in each of `screened`: per quantity its influential inputs.
fn write_morris<M: Catalogued<N>, const N: usize>(
    body: &mut String,
    screened: &[&str],
    trajectories: usize,
    levels: usize,
    out: &mut Section,
) -> Result<(), ReportError> {
    let opts = Options::default();
    let t = Instant::now();
    let _ = writeln!(
        body,
        "\n### `{}`: Morris screening of breath 5\n\n{trajectories} trajectories on {levels} levels over {}; \
         per quantity the inputs with μ* above 5 % of the largest, by μ* (σ/μ* in brackets: large for \
         interactions or non-linearity).\n",
        M::NAME,
        if M::NAME == "taa" {
            "the authors' box (`get_bounds_AJP.m`)"
        } else {
            "0.75–1.25 × each value (c_w ±0.25 cmH2O)"
        }
    );
    let plan = Plan {
        morris: Some(morris::Options {
            trajectories,
            levels,
            ..morris::Options::default()
        }),
        ..Plan::default()
    };
    let mut rows = Vec::new();
    for name in screened {
        rows.extend(morris_rows::<M, N>(name, &plan, &opts)?);
    }
    body.push_str(&table(
        &[
            "scenario",
            "quantity",
            "failed runs",
            "influential inputs by μ* (σ/μ*)",
        ],
        &rows,
    ));
    if M::NAME == "foster" {
        let _ = writeln!(
            body,
            "\nThe deficient lung's failed runs are the model's own start-up: V_c starts at the \
             authors' 0.1 ml, the collapsible airway fills from the alveoli within a millisecond, and \
             where the box makes the lung stiff enough P_el falls below 0 to where C_A ≤ 0, outside \
             the model's domain. Those runs are left out of the effects (each input's count of \
             effects is in the JSON of `gsa --model foster`)."
        );
    } else {
        let _ = writeln!(
            body,
            "\nThe authors' box is absolute: the two screenings differ in P_ao (0 and 8 cmH2O) and in \
             the ±25 % of TLC, RV and RR around each scenario's values."
        );
    }
    out.stages.push((
        format!("{}: Morris, {} scenarios", M::NAME, screened.len()),
        t.elapsed().as_secs_f64(),
    ));
    Ok(())
}

/// The authors' μ* (σ) of one input of their saved screening beside neolung's in `columns`.
fn saved_row(saved: &taa::SavedEffect, columns: &[Vec<(String, f64, f64)>]) -> Vec<String> {
    let mut row = vec![
        format!("`{}`", saved.name),
        format!("{:.2} ({:.2})", saved.mu_star, saved.sigma),
    ];
    for col in columns {
        let (mu_star, sigma) =
            (col.iter().find(|c| c.0 == saved.name)).map_or((f64::NAN, f64::NAN), |c| (c.1, c.2));
        row.push(format!("{mu_star:.2} ({sigma:.2})"));
    }
    row
}

/// How one run's (input, μ*, σ) agrees with the authors': their ten largest, and the top six's
/// largest relative difference of μ*.
fn saved_agreement(col: &[(String, f64, f64)]) -> String {
    let theirs: Vec<&str> = taa::SAVED_MORRIS[..10].iter().map(|r| r.name).collect();
    let mut order: Vec<&(String, f64, f64)> = col.iter().collect();
    order.sort_by(|a, b| b.1.total_cmp(&a.1));
    let missing: Vec<&str> = (order[..10.min(order.len())].iter())
        .map(|c| c.0.as_str())
        .filter(|n| !theirs.contains(n))
        .collect();
    let worst = (taa::SAVED_MORRIS[..6].iter())
        .filter_map(|s| {
            (col.iter().find(|c| c.0 == s.name)).map(|c| (c.1 - s.mu_star).abs() / s.mu_star)
        })
        .fold(0.0, f64::max);
    let ten = if missing.is_empty() {
        "the ten largest μ* are the authors' ten".to_string()
    } else {
        format!(
            "the ten largest μ* hold {} in place of the authors'",
            missing.join(", ")
        )
    };
    format!(
        "{ten}; the top six within {:.0} % of the authors' μ*",
        100.0 * worst
    )
}

/// The TAA authors' saved Morris screening (`Morris_results_TAA.mat`) run again on its own box:
/// neolung's μ* of the baseline's phase angle beside theirs, at their 100 trajectories (the
/// quick report: `trajectories`) and, in the full report, at 1000.
fn write_saved_morris(
    body: &mut String,
    trajectories: usize,
    converged: Option<usize>,
    out: &mut Section,
) -> Result<(), ReportError> {
    let t = Instant::now();
    let m = Taa::scenario("baseline").map_err(other)?;
    let bounds: Vec<(String, f64, f64)> = (taa::saved_box().into_iter())
        .map(|(n, a, b)| (n.to_string(), a, b))
        .collect();
    let runs: Vec<usize> = std::iter::once(trajectories).chain(converged).collect();
    let mut columns = Vec::new();
    for &r in &runs {
        columns.push(saved_phase_mu_star(&m, &bounds, r)?);
    }
    let _ = writeln!(
        body,
        "\n### `taa`: the authors' saved screening, again\n\nThe TAA authors saved one Morris \
         screening (`Morris_results_TAA.mat` in their repository): the baseline's phase angle over \
         25 parameters, 100 trajectories on 60 levels, on a box of its own \
         (`examples/gsa/taa-saved-box.csv`; volumes converted from litres to ml). neolung on that \
         box and grid (seed 1), μ* in degrees per whole range, by the authors' μ*:\n"
    );
    let mut head = vec!["input".to_string(), "the authors' μ* (σ)".to_string()];
    head.extend(
        runs.iter()
            .map(|r| format!("neolung, {r} trajectories: μ* (σ)")),
    );
    let rows: Vec<Vec<String>> = (taa::SAVED_MORRIS.iter())
        .map(|saved| saved_row(saved, &columns))
        .collect();
    let head: Vec<&str> = head.iter().map(String::as_str).collect();
    body.push_str(&table(&head, &rows));
    for (r, col) in runs.iter().zip(&columns) {
        let _ = writeln!(body, "\nAt {r} trajectories: {}.", saved_agreement(col));
    }
    let _ = writeln!(
        body,
        "\nRanks 10–12 (k, K_c, v_ab) lie within about 1° of each other, so at 100 trajectories the \
         seed can swap them; the rest of the order is the authors'."
    );
    if let Some(col) = columns.last() {
        let mut ratios: Vec<f64> = (taa::SAVED_MORRIS.iter())
            .filter_map(|s| col.iter().find(|c| c.0 == s.name).map(|c| c.2 / s.sigma))
            .collect();
        ratios.sort_by(f64::total_cmp);
        let median = ratios.get(ratios.len() / 2).copied().unwrap_or(f64::NAN);
        let _ = writeln!(
            body,
            "\nThe spread σ does not agree as μ* does: neolung's is {median:.2} × the authors' (the \
             median over the 25 inputs, {} trajectories), and the smallest effects differ most (I, \
             K_u). The cause is not known here; the authors' σ may be computed otherwise.",
            runs.last().copied().unwrap_or(trajectories)
        );
    }
    out.stages.push((
        "taa: the authors' saved Morris screening".to_string(),
        t.elapsed().as_secs_f64(),
    ));
    Ok(())
}

/// (input, μ*, σ) of the phase angle in a 60-level Morris screening of `model` on `bounds`.
fn saved_phase_mu_star(
    model: &Taa,
    bounds: &crate::models::bounds::Bounds,
    trajectories: usize,
) -> Result<Vec<(String, f64, f64)>, ReportError> {
    let plan = Plan {
        morris: Some(morris::Options {
            trajectories,
            levels: 60,
            seed: 1,
            ..morris::Options::default()
        }),
        ..Plan::default()
    };
    let r = analysis::screen(model, bounds, &plan, &Options::default(), &|_| {}).map_err(other)?;
    let mo = r
        .morris
        .ok_or_else(|| other("the screening returned no Morris results"))?;
    let phase = (mo.quantities.iter())
        .find(|q| q.name == "phase")
        .ok_or_else(|| other("the screening has no phase angle"))?;
    Ok((mo.inputs.iter().enumerate())
        .map(|(i, n)| (n.clone(), phase.mu_star[i].estimate, phase.sigma[i]))
        .collect())
}

fn write_identify<M: Catalogued<N>, const N: usize>(body: &mut String, r: &Identified) {
    let pick = |idx: &[usize]| -> String {
        idx.iter()
            .filter_map(|&j| r.params.get(j).map(String::as_str))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let _ = writeln!(
        body,
        "\n### `{}`: exact local sensitivities and SVD/QR subsets\n\nŜ of {} on breaths 3–4 of every \
         scenario, all {} analysed parameters (η = 1e-3):\n",
        M::NAME,
        M::scenario(M::table().scenarios().first().map_or("", |s| s.name))
            .map(|m| m.observable_names().join(", "))
            .unwrap_or_default(),
        r.params.len()
    );
    let rows: Vec<Vec<String>> = (r.scenarios.iter())
        .map(|(s, a)| {
            vec![
                s.name.to_string(),
                a.analysis.numerical_rank.to_string(),
                pick(&a.analysis.subset),
            ]
        })
        .collect();
    body.push_str(&table(&["scenario", "ρ", "subset"], &rows));
    let c = &r.combined;
    let first: Vec<usize> = c.order.iter().copied().take(12).collect();
    let _ = writeln!(
        body,
        "\nBy average composite sensitivity: {}. Before the largest gap (μ_sens): {}. Identifiable \
         (μ_sens and chosen in all scenarios or all but one): **{}**.",
        pick(&first),
        pick(&c.sensitive),
        pick(&c.estimated)
    );
}

/// Observables over breaths 4–5 of the drawn scenarios, one panel per observable.
fn states_panels<M: Catalogued<N>, const N: usize>(
    sims: &[(&str, crate::models::catalogue::Simulation<N>)],
    drawn: &[&str],
) -> Vec<Panel> {
    let series_index = |name: &str| M::SERIES.iter().position(|s| *s == name);
    let state_index = |name: &str| M::STATE_NAMES.iter().position(|s| *s == name);
    let mut wanted: Vec<(&str, &str)> = vec![
        // "V̇": the combining dot does not render in the figures' font.
        ("Vdot", "flow (ml/s)"),
        ("Ppl", "P_pl (cmH2O)"),
        ("VA", "V_A (ml)"),
    ];
    if M::NAME == "taa" {
        wanted.push(("Vrc", "V_rc and V_ab (ml)"));
    } else {
        wanted.push(("Pel", "P_el (cmH2O)"));
    }
    wanted
        .iter()
        .map(|(name, label)| {
            let mut series = Vec::new();
            for (k, scenario) in drawn.iter().enumerate() {
                let Some((_, sim)) = sims.iter().find(|(n, _)| n == scenario) else {
                    continue;
                };
                let period = sim.t.last().copied().unwrap_or(5.0) / 5.0;
                let pick = |f: &dyn Fn(usize) -> f64| -> Vec<(f64, f64)> {
                    (0..sim.t.len())
                        .filter(|&i| sim.t[i] >= 3.0 * period)
                        .map(|i| (sim.t[i] / period, f(i)))
                        .collect()
                };
                let value = |n: &str, i: usize| -> f64 {
                    match (state_index(n), series_index(n)) {
                        (Some(j), _) => sim.states[i][j],
                        (None, Some(j)) => sim.series[i][j],
                        _ => f64::NAN,
                    }
                };
                // taa draws two lines per scenario: a colour pair each.
                let color = scenario_color(if M::NAME == "taa" { 2 * k } else { k });
                series.push(Series {
                    label: format!("{scenario} {}", if *name == "Vrc" { "V_rc" } else { "" })
                        .trim()
                        .to_string(),
                    color,
                    points: pick(&|i| value(name, i)),
                });
                if *name == "Vrc" {
                    series.push(Series {
                        label: format!("{scenario} V_ab"),
                        color: scenario_color(2 * k + 1),
                        points: pick(&|i| value("Vab", i)),
                    });
                }
            }
            Panel {
                title: label.to_string(),
                x_label: "t / T (breaths; T = 60/RR)".into(),
                y_label: label.to_string(),
                series,
            }
        })
        .collect()
}
