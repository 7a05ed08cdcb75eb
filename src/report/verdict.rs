//! Report section *Identifiability of a fit*: the verdict of `fit --identifiability` on the
//! paper's windows (high-none: γ not identifiable, its power law with k identified and checked
//! by holding γ; low-cpap: all identifiable) and on a foster fit, each class beside the
//! design's predicted SE at the fit; what would fix high-none; and the combination's claimed SE
//! against a study of 100 fits (full mode).
// Tables index results this module just computed, in the orders it computed them.
#![allow(clippy::indexing_slicing)]

use super::Section;
use super::figures::{save_profiles, written};
use super::markdown::table;
use super::{ReportError, failed};
use crate::breathing::Waveform;
use crate::fit::profile::{Profile, ProfileOptions, profile};
use crate::fit::verdict::{Class, ParamVerdict, VerdictOptions, check, verdict};
use crate::fit::{FitResult, Noise};
use crate::model::{Dispatch, StateCount};
use crate::models::catalogue::Catalogued;
use crate::models::fitting::{self, FitData, FitOptions, Start};
use crate::models::foster::Foster;
use crate::models::lung::LungModel;
use crate::models::study::{self, StudyConfig};
use crate::models::verdict::{Identifiability, Remedies, identifiability, remedies};
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// The pseudo-data's noise: the paper's 2 %.
const NOISE: f64 = 0.02;

/// One fit of the section, with its verdict and the design's prediction at it (none for a
/// breath-by-breath fit).
struct Case {
    title: String,
    /// The fit's wall time (s) and sample times.
    seconds: f64,
    samples: usize,
    result: FitResult,
    profiles: Vec<Profile>,
    verdict: Identifiability,
    predicted: Option<Remedies>,
}

impl Case {
    /// The predicted relative SE of `name` before any profile: the design's at the fit, or
    /// without a design (breath by breath: no scenario holds its variable breaths) the fit's
    /// own Fisher information's, its Wald SE.
    fn predicted_se(&self, name: &str) -> Option<f64> {
        match &self.predicted {
            Some(r) => (r.current.relative_se.iter())
                .find(|(m, _)| m == name)
                .and_then(|(_, s)| *s),
            None => (self.result.params.iter())
                .find(|p| p.name == name)
                .map(|p| p.std_error / p.estimate.abs())
                .filter(|s| s.is_finite()),
        }
    }
}

/// Fits `params` of `scenario` of `M` to 2 % pseudo-data (seed 2019, from `start`), profiles
/// every one and gives the verdict, with the design's prediction of the fit's own experiment.
fn case<M: Catalogued<N>, const N: usize>(
    scenario: &str,
    params: &str,
    start: Start,
) -> Result<Case, ReportError>
where
    StateCount<N>: Dispatch,
{
    let stage = format!("identifiability of a fit: {} {scenario}", M::NAME);
    let model = M::scenario(scenario).map_err(|e| failed(&stage, e))?;
    let fitted_params = M::table()
        .parse_list(params)
        .map_err(|e| failed(&stage, e))?;
    let data = FitData::Pseudo {
        level: NOISE,
        noise: Noise::Additive,
    };
    let mut opts = FitOptions::default().perturbed(2019);
    opts.start = start;
    let f = fitting::fit(&model, &fitted_params, &data, &opts).map_err(|e| failed(&stage, e))?;
    let profiles =
        fitting::profile(&model, &f, &[], &Default::default()).map_err(|e| failed(&stage, e))?;
    let verdict = identifiability(&model, scenario, &f, &profiles, &VerdictOptions::default())
        .map_err(|e| failed(&stage, e))?;
    let predicted = remedies(&model, scenario, &f, &[]).map_err(|e| failed(&stage, e))?;
    Ok(Case {
        title: format!("{} {scenario}", M::NAME),
        seconds: f.result.wall_seconds,
        samples: f.data.t.len(),
        result: f.result,
        profiles,
        verdict,
        predicted: Some(predicted),
    })
}

/// The breathing section's 10 s sine recording (low-none, γ × 0.9, d_w × 1.1, variable
/// breaths, flow, P_pl and volume at 2 %) fitted breath by breath, its five shared mechanics
/// profiled and checked (every breath's onset and amplitude re-fitted at each point).
fn breath_case() -> Result<Case, ReportError> {
    let stage = "identifiability of a fit: breath by breath";
    let rec = super::breathing::recording(Waveform::Sine, 10.0, 0.01, 10)?;
    let (f, seconds) = super::breathing::fit(Waveform::Sine, &rec)?;
    let (model, spec, data) = (&f.model, &f.spec, &f.observations);
    let which: Vec<usize> = (0..f.shared).collect();
    let po = ProfileOptions::default();
    let profiles =
        profile(model, spec, data, &f.result, &which, &po).map_err(|e| failed(stage, e))?;
    let opts = VerdictOptions::default();
    let mut v = verdict(&f.result, &profiles, &opts).map_err(|e| failed(stage, e))?;
    check(&mut v, model, spec, data, &f.result, &po, &opts).map_err(|e| failed(stage, e))?;
    Ok(Case {
        title: format!(
            "lung low-none, breath by breath ({} breaths, {} parameters)",
            f.breathing.breaths.len(),
            f.result.params.len()
        ),
        seconds,
        samples: data.t.len(),
        result: f.shared_result(),
        profiles,
        verdict: Identifiability {
            verdict: v,
            remedies: None,
        },
        predicted: None,
    })
}

/// `[a, b]` with open ends.
fn interval(lo: Option<f64>, hi: Option<f64>) -> String {
    let end = |v: Option<f64>| v.map_or("open".to_string(), |x| format!("{x:.4}"));
    format!("[{}, {}]", end(lo), end(hi))
}

/// A parameter's row: class, estimate, intervals, predicted SE, combination and its check.
fn row(p: &ParamVerdict, predicted: Option<f64>) -> Vec<String> {
    let pct = |v: Option<f64>| v.map_or("∞".into(), |s| format!("{:.1}", 100.0 * s));
    let combination = p.combination.as_ref().map_or("–".into(), |c| c.describe());
    let held = p.held.as_ref().map_or("–".into(), |h| {
        let se = h
            .relative_se
            .map_or(String::new(), |s| format!(", SE {:.1} %", 100.0 * s));
        let verdict = if h.identifiable {
            "all identifiable"
        } else {
            "not all identifiable"
        };
        format!("{verdict}{se}")
    });
    vec![
        p.name.clone(),
        p.class.name().into(),
        format!("{:.4}", p.estimate),
        interval(p.profile_low, p.profile_high),
        format!("[{:.4}, {:.4}]", p.wald_low, p.wald_high),
        pct(predicted),
        combination,
        held,
    ]
}

/// The verdict's table of one fit.
fn case_table(c: &Case) -> String {
    let rows: Vec<Vec<String>> = (c.verdict.verdict.params.iter())
        .map(|p| row(p, c.predicted_se(&p.name)))
        .collect();
    let headers = [
        "parameter",
        "class",
        "estimate",
        "profile 95 %",
        "Wald 95 %",
        "design SE (%)",
        "combination the data fix",
        "held check",
    ];
    table(&headers, &rows)
}

/// Whether each class agrees with the design's prediction: identifiable ⇔ predicted SE ≤ 10 %.
fn agreement(c: &Case) -> (usize, usize) {
    let agree = (c.verdict.verdict.params.iter())
        .filter(|p| {
            let se = c.predicted_se(&p.name);
            let practical = se.is_some_and(|s| s <= crate::models::verdict::PRACTICAL);
            practical == (p.class == Class::Identifiable)
        })
        .count();
    (agree, c.verdict.verdict.params.len())
}

/// The remedies' table.
fn remedies_table(r: &Remedies) -> String {
    let names: Vec<&str> = (r.current.relative_se.iter())
        .map(|(n, _)| n.as_str())
        .collect();
    let mut headers = vec!["experiment"];
    headers.extend(&names);
    headers.push("targets ≤ 10 %");
    let rows: Vec<Vec<String>> = (std::iter::once(&r.current).chain(&r.additions))
        .map(|e| {
            let mut cells = vec![e.name.clone()];
            cells.extend(
                (e.relative_se.iter())
                    .map(|(_, s)| s.map_or("∞".into(), |v| format!("{:.2}", 100.0 * v))),
            );
            cells.push(if e.fixes { "yes" } else { "no" }.into());
            cells
        })
        .collect();
    table(&headers, &rows)
}

/// The SD over 100 fits of high-none of log(γ · k^b), against the claimed SE.
fn study_check(b: f64) -> Result<(f64, usize), ReportError> {
    let cfg = StudyConfig {
        scenarios: vec!["high-none".into()],
        noise_levels: vec![NOISE],
        realizations: 100,
        ..StudyConfig::default()
    };
    let r = study::run(&cfg, &|| {}).map_err(|e| failed("identifiability of a fit: study", e))?;
    let logs: Vec<f64> = (r.fits.iter())
        .filter_map(|f| f.result.as_ref().ok().filter(|r| r.converged))
        .filter_map(|r| {
            let est = |n: &str| r.params.iter().find(|p| p.name == n).map(|p| p.estimate);
            Some(est("gamma")?.ln() + b * est("k")?.ln())
        })
        .collect();
    let n = logs.len() as f64;
    let mean = logs.iter().sum::<f64>() / n;
    let var = logs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    Ok((var.sqrt(), logs.len()))
}

/// The combination of γ against the spread of 100 fits (full mode).
fn write_study(
    body: &mut String,
    high: &Case,
    quick: bool,
    done: &mut Section,
) -> Result<(), ReportError> {
    let gamma = (high.verdict.verdict.params.iter()).find(|p| p.name == "gamma");
    let Some(c) = gamma.and_then(|p| p.combination.as_ref()) else {
        body.push_str(
            "
γ is identifiable on this draw: no combination to check.
",
        );
        return Ok(());
    };
    let b = c.terms.get(1).map_or(f64::NAN, |t| t.1);
    let claimed = c.relative_se.unwrap_or(f64::NAN);
    if quick {
        let _ = writeln!(
            body,
            "
The claimed SE of {} is checked against a study of 100 fits in the full report (left out of --quick).",
            c.describe()
        );
        return Ok(());
    }
    let t = Instant::now();
    let (sd, n) = study_check(b)?;
    done.stage("identifiability of a fit: 100-fit study", t);
    let _ = writeln!(
        body,
        "
The combination checked against data: over {n} converged fits of 100 pseudo-data sets of high-none (2 %, the paper's study's seeds), the SD of ln(γ · k^{b:.2}) is {:.2} %, against the {:.2} % this one fit claims from its covariance (ratio {:.2}).",
        100.0 * sd,
        100.0 * claimed,
        sd / claimed
    );
    Ok(())
}

/// Writes the section; `quick` leaves out low-cpap, foster and the 100-fit study.
pub(crate) fn write_section(
    body: &mut String,
    fig_dir: &Path,
    quick: bool,
) -> Result<Section, ReportError> {
    let mut done = Section::default();
    let t = Instant::now();
    // --quick gives high-none's verdict alone (the others: every parameter identifiable).
    let mu_est = "gamma,k,Rum,Rumult,Amus,dw";
    let mut cases = vec![case::<LungModel, 4>("high-none", mu_est, Start::Perturbed)?];
    if !quick {
        cases.push(case::<LungModel, 4>("low-cpap", mu_est, Start::Nominal)?);
    }
    if !quick {
        cases.push(case::<Foster, 4>(
            "treated-cpap0",
            "Amus,k",
            Start::Perturbed,
        )?);
        cases.push(breath_case()?);
    }
    done.stage(
        &format!("identifiability of a fit: {} verdicts", cases.len()),
        t,
    );
    let _ = writeln!(
        body,
        "\n## Identifiability of a fit\n\n`neolung fit --identifiability` on 2 % pseudo-data \
         (seed 2019): each fitted parameter profiled and classified (identifiable: the 95 % \
         profile interval closed and at most 40 % of the estimate wide; one-sided: one end at \
         a bound; non-identifiable: neither end, or wider), beside its Wald interval, the \
         design's predicted relative SE at the fit's estimates and residual SD (`neolung \
         design`'s exact Fisher information, before any profile), the power law the data fix \
         where a parameter is not identifiable, and that law checked: the parameter held at its \
         estimate, the others re-fitted and profiled. high-none and foster start perturbed \
         within their 0.5–2 × bounds; low-cpap from its nominal values. The breath-by-breath \
         fit is the *Breathing as it is* section's 10 s sine recording (flow, P_pl and volume), \
         its five shared mechanics profiled with every breath's onset and amplitude re-fitted \
         at each point; no scenario's design holds its variable breaths, so its predicted SE \
         is the fit's own Fisher information's (Wald).\n"
    );
    for c in &cases {
        let (agree, of) = agreement(c);
        let against = match c.predicted {
            Some(_) => "the design's prediction",
            None => "its Fisher information's prediction",
        };
        let _ = writeln!(
            body,
            "\n**{}** ({:.2} s for the fit, {} samples): the class agrees with {against} \
             (identifiable ⇔ predicted SE ≤ 10 %) for {agree} of {of} parameters.\n",
            c.title, c.seconds, c.samples
        );
        body.push_str(&case_table(c));
    }
    let high = &cases[0];
    if let Some(r) = &high.verdict.remedies {
        let _ = writeln!(
            body,
            "\nWhat would fix high-none (predicted relative SE, %, at the fit's estimates, noise \
             {:.2} % of each output's max; a second condition is another scenario of the same \
             infant):\n",
            100.0 * r.noise
        );
        body.push_str(&remedies_table(r));
    }
    write_study(body, high, quick, &mut done)?;
    let stem = fig_dir.join("identifiability-of-a-fit");
    let classes = Some(&high.verdict.verdict);
    save_profiles(&stem, &high.profiles, &high.result, classes)
        .map_err(|e| failed("identifiability of a fit: figure", e))?;
    done.figures.extend(written(&stem));
    let _ = writeln!(
        body,
        "
![identifiability of a fit](figures/identifiability-of-a-fit.svg)

high-none's profiles, each titled and coloured by its class (identifiable blue, one-sided orange, non-identifiable red), the threshold χ²₁,₀.₉₅ = 3.84 and the closed ends of each interval.
"
    );
    Ok(done)
}
