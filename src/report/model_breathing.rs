//! The report's breath-by-breath section of the other models: recordings made by neolung with
//! a known truth (variable breathing, 2 % noise), fitted with `fit --model M --breathing
//! detect` from the scenario's values: foster's treated lung at CPAP 0 and CPAP 6 from flow,
//! P_pl and the volume, and taa from what inductance plethysmography records (flow and the
//! rib-cage and abdominal bands, no P_pl). Every number is computed here.
// Tables index results this module just computed, in the orders it computed them.
#![allow(clippy::indexing_slicing)]

use super::Section;
use super::markdown::table;
use super::{Cause, ReportError, failed};
use crate::breathing::Waveform;
use crate::breathing::generate::{Variability, variable};
use crate::data::Recording;
use crate::model::{Dispatch, StateCount};
use crate::models::breathed::Breathable;
use crate::models::catalogue::Catalogued;
use crate::models::foster::Foster;
use crate::models::problem::{Problem, ProblemCondition, ProblemOptions, fit_problem};
use crate::models::recording::{BreathingOptions, Source, fit_recording, synthesize};
use crate::models::taa::Taa;
use std::fmt::Write as _;
use std::time::Instant;

/// One recording to fit: the model's scenario, the truth's factors, the fitted mechanics and
/// the recorded signals.
struct Case<'a> {
    scenario: &'a str,
    truth: &'a [(&'a str, f64)],
    shared: &'a [&'a str],
    signals: &'a [&'a str],
}

const FOSTER_CASES: [Case<'static>; 2] = [
    Case {
        scenario: "treated-cpap0",
        truth: &[("k", 1.1), ("Rum", 0.9), ("nu", 1.1)],
        shared: &["k", "TLC", "nu", "Rum", "dw"],
        signals: &["flow", "ppl", "volume"],
    },
    Case {
        scenario: "treated-cpap6",
        truth: &[("k", 1.1), ("Rum", 0.9), ("nu", 1.1)],
        shared: &["k", "TLC", "nu", "Rum", "dw"],
        signals: &["flow", "ppl", "volume"],
    },
];

const TAA_CASE: Case<'static> = Case {
    scenario: "baseline",
    truth: &[("Apic", 1.2), ("Rum", 1.1), ("mrc", 0.9)],
    shared: &["Apic", "Rum", "mrc", "k"],
    signals: &["flow", "vrc", "vab"],
};

/// Writes the section.
pub(super) fn write(body: &mut String, quick: bool, out: &mut Section) -> Result<(), ReportError> {
    let t = Instant::now();
    let seconds = if quick { 10.0 } else { 30.0 };
    let _ = writeln!(
        body,
        "\n## Breath by breath, every model\n\nRecordings made by neolung with a known truth \
         (the scenario with three parameters moved 10–20 %; {seconds} s of variable breathing \
         at 100 Hz, periods of CV 15 %, amplitudes of CV 10 %, a start mid-breath, 2 % noise), \
         fitted with `neolung fit --model M --breathing detect` from the scenario's values: the \
         shared mechanics and every breath's onset and amplitude, with the exact Jacobian. \
         foster's treated lung is recorded as the lung is (flow, P_pl, volume), taa as \
         inductance plethysmography records it (flow, V_rc, V_ab; no P_pl). z = (estimate − \
         truth)/SE.\n"
    );
    let mut rows = Vec::new();
    for case in &FOSTER_CASES {
        rows.extend(fit_case::<Foster, 4>(case, seconds)?);
    }
    rows.extend(fit_case::<Taa, 5>(&TAA_CASE, seconds)?);
    let headers = [
        "model",
        "scenario",
        "signals",
        "breaths",
        "parameter",
        "truth",
        "estimate",
        "SE (%)",
        "z",
        "σ̂ / noise",
        "fit (s)",
    ];
    body.push_str(&table(&headers, &rows));
    let _ = writeln!(
        body,
        "\nfoster's c_F and d_F are left out: the treated lung is recruited from CPAP 6 up, so c_F \
         leaves no trace there (see the design section below). taa's P_frac is left out too: \
         beside per-breath amplitudes the fit is singular along it.\n"
    );
    joint_foster(body, seconds)?;
    out.stages.push((
        "foster, taa: breath by breath".into(),
        t.elapsed().as_secs_f64(),
    ));
    Ok(())
}

/// A case's truth: the scenario's values with the case's factors, the model at them, and its
/// fitted mechanics' positions.
struct Truth<M> {
    base: M,
    values: Vec<f64>,
    model: M,
    shared: Vec<usize>,
}

fn truth<M: Breathable<N>, const N: usize>(
    case: &Case<'_>,
    err: &dyn Fn(Cause) -> ReportError,
) -> Result<Truth<M>, ReportError> {
    let table_ = M::table();
    let base = M::scenario(case.scenario).map_err(|e| err(e.into()))?;
    let mut values = base.parameter_values();
    for (name, f) in case.truth {
        values[table_.index(name).map_err(|e| err(e.into()))?] *= f;
    }
    let model = M::at(values.clone()).map_err(|e| err(e.into()))?;
    let shared = (case.shared.iter())
        .map(|n| M::fittable(n))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| err(e.into()))?;
    Ok(Truth {
        base,
        values,
        model,
        shared,
    })
}

/// `seconds` of variable breathing of `truth` (pattern from stream 0 of `seed`, noise from
/// `seed + 1`), recorded as `signals`.
fn recording<M: Breathable<N>, const N: usize>(
    truth: &Truth<M>,
    signals: &[&str],
    seconds: f64,
    seed: u64,
    err: &dyn Fn(Cause) -> ReportError,
) -> Result<Recording, ReportError>
where
    StateCount<N>: Dispatch,
{
    let amplitude = truth.values[M::table().index("Amus").map_err(|e| err(e.into()))?];
    let v = Variability {
        amplitude,
        ..Variability::default()
    };
    let span = (-0.43, seconds + 0.5);
    let pattern = variable(WAVEFORM, 0.4, span, &v, &mut crate::fit::rng(seed, 0))
        .map_err(|e| err(e.into()))?;
    synthesize(
        &truth.model,
        &pattern,
        (0.0, seconds),
        0.01,
        0.02,
        signals,
        seed + 1,
    )
    .map_err(|e| err(e.into()))
}

/// The waveform of every recording and fit here.
const WAVEFORM: Waveform = Waveform::Sine;

/// The rows of one case: each shared parameter's recovery.
fn fit_case<M: Breathable<N>, const N: usize>(
    case: &Case<'_>,
    seconds: f64,
) -> Result<Vec<Vec<String>>, ReportError>
where
    StateCount<N>: Dispatch,
{
    let err = |e: Cause| failed(format!("{} {}", M::NAME, case.scenario), e);
    let t = truth::<M, N>(case, &err)?;
    let rec = recording(&t, case.signals, seconds, 21, &err)?;
    let start = Instant::now();
    let opts = BreathingOptions::new(Source::detect(), WAVEFORM, t.shared.clone());
    let fit = fit_recording(&t.base, &rec, &opts).map_err(|e| err(e.into()))?;
    let secs = start.elapsed().as_secs_f64();
    let r = fit.shared_result();
    Ok((r.params.iter().zip(&t.shared))
        .map(|(p, &i)| {
            let truth = t.values[i];
            vec![
                M::NAME.to_string(),
                case.scenario.to_string(),
                case.signals.join(", "),
                fit.breathing.breaths.len().to_string(),
                p.name.clone(),
                format!("{truth:.4}"),
                format!("{:.4}", p.estimate),
                format!("{:.2}", 100.0 * p.std_error / p.estimate.abs()),
                format!("{:+.2}", (p.estimate - truth) / p.std_error),
                format!("{:.3}", r.sigma / 0.02),
                format!("{secs:.2}"),
            ]
        })
        .collect())
}

/// The joint fit's rows: per shared parameter its truth, estimate, SE, z and the SEs of each
/// recording fitted alone.
fn joint_rows(
    params: &[crate::fit::FittedParam],
    shared: &[(usize, String)],
    truth: &[f64],
    alone: &[crate::fit::FitResult],
) -> Vec<Vec<String>> {
    let se = |q: &crate::fit::FittedParam| 100.0 * q.std_error / q.estimate.abs();
    (params.iter().zip(shared).enumerate())
        .map(|(k, (p, (i, _)))| {
            let truth = truth[*i];
            vec![
                p.name.clone(),
                format!("{truth:.4}"),
                format!("{:.4}", p.estimate),
                format!("{:.2}", se(p)),
                format!("{:+.2}", (p.estimate - truth) / p.std_error),
                format!("{:.2}", se(&alone[0].params[k])),
                format!("{:.2}", se(&alone[1].params[k])),
            ]
        })
        .collect()
}

/// foster's treated infant at CPAP 0 and CPAP 6 fitted jointly (the mechanics shared, each
/// recording's breaths its own), beside each recording fitted alone.
fn joint_foster(body: &mut String, seconds: f64) -> Result<(), ReportError> {
    let err = |e: Cause| failed("foster, joint", e);
    let mut conditions = Vec::new();
    let mut alone = Vec::new();
    let mut truths = Vec::new();
    for (case, seed) in FOSTER_CASES.iter().zip([31, 41]) {
        let t = truth::<Foster, 4>(case, &err)?;
        let rec = recording(&t, case.signals, seconds, seed, &err)?;
        let opts = BreathingOptions::new(Source::detect(), WAVEFORM, t.shared.clone());
        let single = fit_recording(&t.base, &rec, &opts).map_err(|e| err(e.into()))?;
        alone.push(single.shared_result());
        conditions.push(ProblemCondition {
            id: case.scenario.replace('-', "_"),
            scenario: case.scenario.to_string(),
            model: t.base.clone(),
            recording: rec,
            source: format!("neolung-made {}", case.scenario),
            window: None,
            exclude: Vec::new(),
            breathing: Some(opts),
            volume_baseline: Default::default(),
            waveform_auto: false,
        });
        truths.push(t);
    }
    let names = (FOSTER_CASES[0].shared.iter()).map(|n| (Foster::fittable(n), n.to_string()));
    let shared = names
        .map(|(i, n)| i.map(|i| (i, n)))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| err(e.into()))?;
    let problem = Problem {
        file: "the report".into(),
        shared,
        per_condition: Vec::new(),
        conditions,
        jacobian: crate::fit::JacobianKind::Ad,
        method: crate::fit::LmVariant::Scaled,
        start: Default::default(),
        bounds: Default::default(),
    };
    let start = Instant::now();
    let fit = fit_problem(&problem, &ProblemOptions::default()).map_err(|e| err(e.into()))?;
    let secs = start.elapsed().as_secs_f64();
    let r = fit.mechanics_result();
    let rows = joint_rows(&r.params, &problem.shared, &truths[0].values, &alone);
    let _ = writeln!(
        body,
        "\n**One treated infant at CPAP 0 and CPAP 6, jointly** (`neolung fit --problem`, as \
         `examples/problem/foster-two-cpap.toml`): the same truth recorded at both levels \
         (other breaths and noise than above), the mechanics shared and each recording's \
         onsets and amplitudes its own; {} fitted columns, {} breaths in all, {secs:.2} s. SE \
         alone: each recording fitted by itself.\n",
        fit.result.params.len(),
        (fit.conditions.iter())
            .filter_map(|c| c.breathing.as_ref())
            .map(|b| b.breaths.len())
            .sum::<usize>()
    );
    let headers = [
        "parameter",
        "truth",
        "joint estimate",
        "SE (%)",
        "z",
        "SE alone, CPAP 0 (%)",
        "SE alone, CPAP 6 (%)",
    ];
    body.push_str(&table(&headers, &rows));
    Ok(())
}
