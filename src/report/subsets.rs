//! Report section "Subset methods": the paper's SVD/QR subsets beside structured correlation and
//! the Hessian subspace method, per scenario, against μ_est.

use super::ReportError;
use super::markdown::table;
use crate::ident::subsets::{self, SUBSPACE_EXHAUSTIVE, Subsets};
use crate::models::analysis::Analysed;
use crate::models::lung::params::{MU_EST, MU_INC, ParamId};
use crate::models::table::ScenarioDef;
use crate::ode::Options;
use crate::sens::Method;
use rayon::prelude::*;
use std::fmt::Write as _;
use std::time::Instant;

/// The correlation threshold of the section.
const THRESHOLD: f64 = 0.95;

/// μ_est pairs correlated beyond this are listed.
const PAIR: f64 = 0.9;

/// The μ_est pairs of `corr` with |r| > [`PAIR`], strongest first, or the strongest pair.
fn correlated_pairs(corr: &[Vec<f64>]) -> String {
    let symbol = |j: usize| MU_EST.get(j).map_or("?", |p| p.info().symbol);
    let mut pairs: Vec<(usize, usize, f64)> = (0..corr.len())
        .flat_map(|i| ((i + 1)..corr.len()).map(move |j| (i, j)))
        .filter_map(|(i, j)| Some((i, j, *corr.get(i)?.get(j)?)))
        .collect();
    pairs.sort_by(|a, b| b.2.abs().total_cmp(&a.2.abs()));
    let strong: Vec<String> = (pairs.iter())
        .filter(|p| p.2.abs() > PAIR)
        .map(|&(i, j, r)| format!("{}–{} {r:.3}", symbol(i), symbol(j)))
        .collect();
    match (strong.is_empty(), pairs.first()) {
        (false, _) => strong.join(", "),
        (true, Some(&(i, j, r))) => format!("none; largest {}–{} {r:.3}", symbol(i), symbol(j)),
        (true, None) => "n/a".into(),
    }
}

/// One scenario's analysis and its three subsets.
type Scenario = (&'static ScenarioDef, Analysed, Subsets);

/// A list of μ_inc positions by their symbols.
fn list(v: &[usize]) -> String {
    let symbol = |j: usize| MU_INC.get(j).map_or("?", |p| p.info().symbol);
    v.iter().map(|&j| symbol(j)).collect::<Vec<_>>().join(", ")
}

/// The μ_inc positions of μ_est.
fn estimated() -> Vec<usize> {
    (0..MU_INC.len())
        .filter(|&j| MU_EST.contains(&MU_INC[j]))
        .collect()
}

/// Writes the section; returns its seconds.
pub(crate) fn write_section(body: &mut String, quick: bool) -> Result<f64, ReportError> {
    // --quick searches the subspace greedily, to stay fast.
    let exhaustive = if quick { 0 } else { SUBSPACE_EXHAUSTIVE };
    let t = Instant::now();
    let results = super::identify::lung_scenarios(&Options::default(), &Method::Ad)?.scenarios;
    let scenarios: Vec<Scenario> = results
        .into_par_iter()
        .map(|(s, r)| {
            (subsets::all(&r.matrix, &r.analysis, THRESHOLD, exhaustive))
                .map(|sub| (s, r, sub))
                .map_err(|e| super::failed(s.name, e))
        })
        .collect::<Result<_, _>>()?;
    write_table(body, &scenarios)?;
    write_summary(body, &scenarios);
    Ok(t.elapsed().as_secs_f64())
}

/// The table of the three subsets per scenario, with the μ_est correlations at the truth.
fn write_table(body: &mut String, scenarios: &[Scenario]) -> Result<(), ReportError> {
    let est = estimated();
    let missing = |v: &[usize]| {
        let m: Vec<usize> = est.iter().copied().filter(|j| !v.contains(j)).collect();
        if m.is_empty() {
            "—".to_string()
        } else {
            list(&m)
        }
    };
    let fims = super::uncertainty::fims()?;
    let rows: Vec<Vec<String>> = (scenarios.iter().zip(&fims))
        .map(|((scenario, r, s), f)| {
            vec![
                scenario.name.to_string(),
                r.analysis.numerical_rank.to_string(),
                format!("{} (μ_est missing: {})", list(&s.svdqr), missing(&s.svdqr)),
                format!(
                    "{} ({}; max |r| {:.3}; μ_est missing: {})",
                    list(&s.correlation.subset),
                    s.correlation.subset.len(),
                    s.correlation.max_correlation,
                    missing(&s.correlation.subset)
                ),
                format!(
                    "{} (angle {:.1}°; μ_est missing: {})",
                    list(&s.subspace.subset),
                    s.subspace.largest_angle_degrees,
                    missing(&s.subspace.subset)
                ),
                correlated_pairs(&f.correlation),
            ]
        })
        .collect();
    let search = scenarios.first().map_or("n/a".to_string(), |(_, _, s)| {
        format!("{:?}", s.subspace.search).to_lowercase()
    });
    let _ = writeln!(
        body,
        "\n## Subset methods beside SVD/QR\n\n\
         `neolung identify --subset all`: on each scenario's Ŝ (AD, 20 parameters), the paper's \
         SVD/QR subset; **structured correlation** (correlations from (ŜᵀŜ)⁻¹, dropping the less \
         sensitive parameter of the most correlated pair while |r| > {THRESHOLD}, after making the \
         candidates full rank at η = 1e-3); and the **Hessian subspace** method (the ρ coordinates \
         whose span has the smallest largest principal angle to the dominant ρ-dimensional \
         eigenspace of ŜᵀŜ; search {search}).\n"
    );
    body.push_str(&table(
        &[
            "scenario",
            "ρ",
            "SVD/QR",
            "correlation",
            "subspace",
            "μ_est correlations at the truth",
        ],
        &rows,
    ));
    let _ = writeln!(
        body,
        "\nThe last column is the correlation of the μ_est estimates from the Fisher information \
         at the truth (2 % noise, exact Jacobian; section Uncertainty): the pairs beyond ±{PAIR}, \
         or the largest pair if none is.\n"
    );
    Ok(())
}

/// What the methods chose in every scenario, and how the correlation method's subsets compare.
fn write_summary(body: &mut String, scenarios: &[Scenario]) {
    let est = estimated();
    let always = |f: &dyn Fn(&Subsets) -> &Vec<usize>| {
        let v: Vec<usize> = est
            .iter()
            .copied()
            .filter(|j| scenarios.iter().all(|(_, _, s)| f(s).contains(j)))
            .collect();
        list(&v)
    };
    let pos = |p| MU_INC.iter().position(|q| *q == p);
    let (g, k) = (pos(ParamId::gamma), pos(ParamId::k));
    let both = (scenarios.iter())
        .filter(|(_, _, s)| {
            g.is_some_and(|g| s.correlation.subset.contains(&g))
                && k.is_some_and(|k| s.correlation.subset.contains(&k))
        })
        .count();
    let smaller = (scenarios.iter())
        .filter(|(_, r, s)| s.correlation.subset.len() < r.analysis.numerical_rank)
        .count();
    let _ = writeln!(
        body,
        "\nμ_est members chosen in all six scenarios: SVD/QR {}; correlation {}; subspace {}. The \
         correlation method keeps fewer parameters than ρ in {smaller} of 6 scenarios (it stops \
         only when no pair exceeds {THRESHOLD}), and keeps both γ and k, the most correlated pair \
         of μ_est (last column), in {both} of 6.\n",
        always(&|s| &s.svdqr),
        always(&|s| &s.correlation.subset),
        always(&|s| &s.subspace.subset),
    );
}
