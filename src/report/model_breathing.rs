//! The report's breath-by-breath section of the other models: recordings made by neolung with
//! a known truth (variable breathing, 2 % noise), fitted with `fit --model M --breathing
//! detect` from the scenario's values: foster's treated lung at CPAP 0 and CPAP 6 from flow,
//! P_pl and the volume, and taa from what inductance plethysmography records (flow and the
//! rib-cage and abdominal bands, no P_pl). Every number is computed here.
// Tables index results this module just computed, in the orders it computed them.
#![allow(clippy::indexing_slicing)]

use super::ReportError;
use super::markdown::table;
use super::models::ModelsOutput;
use crate::breathing::Waveform;
use crate::breathing::generate::{Variability, variable};
use crate::model::{Dispatch, StateCount};
use crate::models::breathed::Breathable;
use crate::models::foster::Foster;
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
pub(super) fn write(
    body: &mut String,
    quick: bool,
    out: &mut ModelsOutput,
) -> Result<(), ReportError> {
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
    out.stages.push((
        "foster, taa: breath by breath".into(),
        t.elapsed().as_secs_f64(),
    ));
    Ok(())
}

/// The rows of one case: each shared parameter's recovery.
fn fit_case<M: Breathable<N>, const N: usize>(
    case: &Case<'_>,
    seconds: f64,
) -> Result<Vec<Vec<String>>, ReportError>
where
    StateCount<N>: Dispatch,
{
    let err = |e: &dyn std::fmt::Display| {
        ReportError::Other(format!("{} {}: {e}", M::NAME, case.scenario))
    };
    let table_ = M::table();
    let base = M::scenario(case.scenario).map_err(|e| err(&e))?;
    let mut values = base.parameter_values();
    for (name, f) in case.truth {
        values[table_.index(name).map_err(|e| err(&e))?] *= f;
    }
    let truth = M::at(values.clone()).map_err(|e| err(&e))?;
    let amplitude = values[table_.index("Amus").map_err(|e| err(&e))?];
    let v = Variability {
        amplitude,
        ..Variability::default()
    };
    let w = Waveform::Sine;
    let span = (-0.43, seconds + 0.5);
    let pattern = variable(w, 0.4, span, &v, &mut crate::fit::rng(21, 0)).map_err(|e| err(&e))?;
    let rec = synthesize(
        &truth,
        &pattern,
        (0.0, seconds),
        0.01,
        0.02,
        case.signals,
        22,
    )
    .map_err(|e| err(&e))?;
    let shared = (case.shared.iter())
        .map(|n| M::fittable(n))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| err(&e))?;
    let start = Instant::now();
    let opts = BreathingOptions::new(Source::detect(), w, shared.clone());
    let fit = fit_recording(&base, &rec, &opts).map_err(|e| err(&e))?;
    let secs = start.elapsed().as_secs_f64();
    let r = fit.shared_result();
    Ok((r.params.iter().zip(&shared))
        .map(|(p, &i)| {
            let t = values[i];
            vec![
                M::NAME.to_string(),
                case.scenario.to_string(),
                case.signals.join(", "),
                fit.breathing.breaths.len().to_string(),
                p.name.clone(),
                format!("{t:.4}"),
                format!("{:.4}", p.estimate),
                format!("{:.2}", 100.0 * p.std_error / p.estimate.abs()),
                format!("{:+.2}", (p.estimate - t) / p.std_error),
                format!("{:.3}", r.sigma / 0.02),
                format!("{secs:.2}"),
            ]
        })
        .collect())
}
