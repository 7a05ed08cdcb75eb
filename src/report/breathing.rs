//! Report section *Breathing as it is*: recordings made by neolung with a known truth (each
//! waveform, periods of CV 15 %, amplitudes of CV 10 %, a sigh, a start mid-breath, 2 % noise),
//! fitted with `--breathing detect`: the recovery of the shared mechanics and φ, the fit drawn
//! over a recording with its sigh, and the fit time against the recording's length.
// Tables index results this module just computed, in the orders it computed them.
#![allow(clippy::indexing_slicing)]

use super::Section;
use super::figures::{Panel, Series, save_panels, scenario_color, written};
use super::markdown::table;
use super::{ReportError, io_err};
use crate::breathing::Waveform;
use crate::breathing::generate::{Variability, variable};
use crate::data::Recording;
use crate::model::{ParametricModel, solve};
use crate::models::lung::LungModel;
use crate::models::lung::params::{ParamId, ParamSet, SHARED};
use crate::models::lung::scenario::Scenario;
use crate::models::lung::simulation::InitialPel;
use crate::models::recording::{self, BreathingOptions, Source, fit_recording, synthesize};
use crate::ode::Options;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// The scenario and the truth: low-none with γ 10 % below and d_w 10 % above nominal.
pub(super) fn truth() -> (Scenario, ParamSet) {
    let s = Scenario::LowNone;
    let mut p = s.params();
    let _ = p.set(ParamId::gamma, 0.9 * p.get(ParamId::gamma));
    let _ = p.set(ParamId::dw, 1.1 * p.get(ParamId::dw));
    (s, p)
}

/// A recording's fit.
pub(super) type RecordingFit = recording::RecordingFit<recording::RecordingModel<LungModel, 4>>;

/// The lung of `s` at `p`.
pub(super) fn lung(s: Scenario, p: &ParamSet) -> Result<LungModel, ReportError> {
    LungModel::resolve(s, p, InitialPel::Published).map_err(|e| super::failed("breathing", e))
}

/// The inspiratory fraction of the recordings.
const PHI: f64 = 0.38;

/// A recording of `seconds` s every `dt` s, starting mid-breath, one sigh a minute from 0.4·length.
pub(super) fn recording(
    w: Waveform,
    seconds: f64,
    dt: f64,
    seed: u64,
) -> Result<Recording, ReportError> {
    let (s, p) = truth();
    let v = Variability {
        sighs_at: (0..)
            .map(|k| 0.4 * seconds.min(60.0) + 60.0 * k as f64)
            .take_while(|&t| t < seconds)
            .collect(),
        ..Variability::default()
    };
    let err = |e: super::Cause| super::failed("breathing recording", e);
    let pattern = variable(
        w,
        PHI,
        (-0.41, seconds + 1.0),
        &v,
        &mut crate::fit::rng(seed, 0),
    )
    .map_err(|e| err(e.into()))?;
    let signals = ["flow", "ppl", "volume"];
    synthesize(
        &lung(s, &p)?,
        &pattern,
        (0.0, seconds),
        dt,
        0.02,
        &signals,
        seed + 100,
    )
    .map_err(|e| err(e.into()))
}

/// The breath-by-breath fit of `rec` from the nominal values, and its wall time (s).
pub(super) fn fit(w: Waveform, rec: &Recording) -> Result<(RecordingFit, f64), ReportError> {
    let (s, _) = truth();
    let t = Instant::now();
    let opts = BreathingOptions::new(Source::detect(), w, ParamId::indices(&SHARED));
    let f = fit_recording(&lung(s, &s.params())?, rec, &opts)
        .map_err(|e| super::failed("breathing fit", e))?;
    Ok((f, t.elapsed().as_secs_f64()))
}

/// Writes the section.
pub(crate) fn write_section(
    body: &mut String,
    fig_dir: &Path,
    quick: bool,
) -> Result<Section, ReportError> {
    let t = Instant::now();
    let (_, truth) = truth();
    let _ = writeln!(
        body,
        "\n## Breathing as it is\n\nRecordings made by `neolung simulate --breathing variable` \
         with a known truth (low-none with γ × 0.9 and d_w × 1.1; periods of CV 15 %, amplitudes \
         of CV 10 %, φ = {PHI}, one sigh a minute, a start mid-breath, 2 % noise on flow, P_pl and \
         the volume relative to FRC), fitted with `neolung fit --breathing detect` from the nominal \
         values: the five shared mechanics, φ (not for the sine), and every breath's onset and \
         amplitude, with the exact banded Jacobian. z = (estimate − truth)/SE.\n"
    );
    let lengths: &[(f64, f64)] = if quick {
        &[(10.0, 0.01)]
    } else {
        &[(10.0, 0.01), (30.0, 0.01)]
    };
    let mut rows = Vec::new();
    let mut figure_fit = None;
    for (k, w) in Waveform::ALL.into_iter().enumerate() {
        for &(seconds, dt) in lengths {
            let rec = recording(w, seconds, dt, 10 + k as u64)?;
            let (f, secs) = fit(w, &rec)?;
            rows.push(recovery_row(w, seconds, dt, &f, &truth, secs));
            if w == Waveform::LinearExponential && (seconds == 30.0 || quick) {
                figure_fit = Some((f, seconds));
            }
        }
    }
    let mut headers = vec!["waveform", "length", "breaths", "parameters"];
    headers.extend(["z γ", "z k", "z R_um", "z R_umult", "z d_w", "z φ"]);
    headers.extend(["σ̂ / noise", "sigh found", "converged", "fit (s)"]);
    body.push_str(&table(&headers, &rows));
    let mut figures = Vec::new();
    if let Some((f, seconds)) = &figure_fit {
        let _ = writeln!(body, "\n{}", estimates_table(f, &truth, *seconds));
        let stem = fig_dir.join("breathing_fit");
        save_panels(
            &stem,
            "A fitted recording with its sigh",
            &fit_panels(f)?,
            1,
            (1400, 1000),
        )
        .map_err(|e| io_err(&stem, e))?;
        figures.extend(written(&stem));
        let _ = writeln!(
            body,
            "\nThe linear-exponential recording: flow, P_pl and volume with the fitted model over \
             them, and the flow's residuals (the sigh is the tall breath).\n\n\
             ![breathing fit](figures/breathing_fit.svg)\n"
        );
    }
    let mut stages = vec![(
        "breathing: recovery fits".to_string(),
        t.elapsed().as_secs_f64(),
    )];
    let t = Instant::now();
    write_scaling(body, quick)?;
    stages.push((
        "breathing: fit time against length".into(),
        t.elapsed().as_secs_f64(),
    ));
    Ok(Section { stages, figures })
}

fn recovery_row(
    w: Waveform,
    seconds: f64,
    dt: f64,
    f: &RecordingFit,
    truth: &ParamSet,
    secs: f64,
) -> Vec<String> {
    let r = f.shared_result();
    let mut row = vec![
        w.name().to_string(),
        format!("{seconds} s at {} Hz", (1.0 / dt).round()),
        f.breathing.breaths.len().to_string(),
        f.result.params.len().to_string(),
    ];
    for p in &r.params {
        let value = ParamId::from_name(&p.name).map_or(f64::NAN, |id| truth.get(id));
        row.push(format!("{:+.2}", (p.estimate - value) / p.std_error));
    }
    row.push(match f.breathing.inspiratory_fraction_se {
        Some(se) => format!("{:+.2}", (f.breathing.inspiratory_fraction - PHI) / se),
        None => "-".into(),
    });
    let sighs = f.breathing.breaths.iter().filter(|b| b.sigh).count();
    row.push(format!("{:.3}", r.sigma / 0.02));
    row.push(format!("{sighs}"));
    row.push(if r.converged { "yes" } else { "no" }.into());
    row.push(format!("{secs:.2}"));
    row
}

fn estimates_table(f: &RecordingFit, truth: &ParamSet, seconds: f64) -> String {
    let r = f.shared_result();
    let mut rows: Vec<Vec<String>> = (r.params.iter())
        .map(|p| {
            let value = ParamId::from_name(&p.name).map_or(f64::NAN, |id| truth.get(id));
            vec![
                p.name.clone(),
                format!("{value:.5}"),
                format!("{:.5}", p.estimate),
                format!("{:.2e}", p.std_error),
                format!("{:+.2}", (p.estimate - value) / p.std_error),
            ]
        })
        .collect();
    if let Some(se) = f.breathing.inspiratory_fraction_se {
        let phi = f.breathing.inspiratory_fraction;
        rows.push(vec![
            "phi".into(),
            format!("{PHI:.5}"),
            format!("{phi:.5}"),
            format!("{se:.2e}"),
            format!("{:+.2}", (phi - PHI) / se),
        ]);
    }
    format!(
        "The {seconds}-s linear-exponential recording ({} breaths, {} parameters):\n\n{}",
        f.breathing.breaths.len(),
        f.result.params.len(),
        table(&["parameter", "truth", "estimate", "SE", "z"], &rows)
    )
}

/// Data against the fitted model (with the fitted baseline under its data), and the flow's
/// residuals.
pub(super) fn fit_panels(f: &RecordingFit) -> Result<Vec<Panel>, ReportError> {
    let mut p = f.model.parameter_values();
    for (&i, q) in f.spec.fitted.iter().zip(&f.result.params) {
        p[i] = q.estimate;
    }
    let t = &f.observations.t;
    let mut sol = solve(&f.model, &p, t, &Options::default())
        .map_err(|e| super::failed("breathing figure", e))?;
    let estimates = f.result.params.iter().skip(f.spec.fitted.len());
    for (term, b) in f.spec.baseline.iter().zip(estimates) {
        if let Some(y) = sol.observables.get_mut(term.observable) {
            for (y, &t) in y.iter_mut().zip(t) {
                *y += b.estimate * term.at(t);
            }
        }
    }
    let names = [
        ("flow (ml/s)", 0usize),
        ("P_pl (cmH2O)", 1),
        ("volume − FRC (ml)", 2),
    ];
    let mut panels: Vec<Panel> = names
        .iter()
        .map(|&(label, k)| Panel {
            title: label.to_string(),
            x_label: "t (s)".into(),
            y_label: label.into(),
            series: vec![
                Series {
                    label: "recording".into(),
                    color: scenario_color(1),
                    points: t
                        .iter()
                        .zip(&f.observations.y[k])
                        .map(|(a, b)| (*a, *b))
                        .collect(),
                },
                Series {
                    label: "fit".into(),
                    color: scenario_color(0),
                    points: t
                        .iter()
                        .zip(&sol.observables[k])
                        .map(|(a, b)| (*a, *b))
                        .collect(),
                },
            ],
        })
        .collect();
    panels.push(Panel {
        title: "flow residual (ml/s)".into(),
        x_label: "t (s)".into(),
        y_label: "data − fit".into(),
        series: vec![Series {
            label: "residual".into(),
            color: scenario_color(3),
            points: (t.iter().zip(&f.observations.y[0]).zip(&sol.observables[0]))
                .map(|((a, d), m)| (*a, d - m))
                .collect(),
        }],
    });
    Ok(panels)
}

/// Fit time against the recording's length (linear-exponential, 2 % noise).
fn write_scaling(body: &mut String, quick: bool) -> Result<(), ReportError> {
    let lengths: &[(f64, f64)] = if quick {
        &[(10.0, 0.01), (20.0, 0.01)]
    } else {
        &[(10.0, 0.01), (30.0, 0.01), (60.0, 0.01), (120.0, 0.005)]
    };
    let mut rows = Vec::new();
    for &(seconds, dt) in lengths {
        let w = Waveform::LinearExponential;
        let rec = recording(w, seconds, dt, 3)?;
        let (f, secs) = fit(w, &rec)?;
        let residuals = f.observations.t.len() * f.observations.y.len();
        rows.push(vec![
            format!("{seconds} s at {} Hz", (1.0 / dt).round()),
            f.breathing.breaths.len().to_string(),
            f.result.params.len().to_string(),
            residuals.to_string(),
            f.result.iterations.to_string(),
            format!("{secs:.2}"),
            format!("{:.1}", 1e3 * secs / seconds),
            if f.result.converged { "yes" } else { "no" }.into(),
        ]);
    }
    let _ = writeln!(
        body,
        "\nFit time against the recording's length (linear-exponential; this run's machine; the \
         targets: 30 s at 100 Hz in ≤ 3 s, 120 s at 200 Hz in ≤ 30 s). Each breath's directions \
         are propagated only while they matter (`sens::banded`), so the Jacobian's cost grows \
         linearly with the length; the LM's normal equations grow with the square of the number \
         of breaths.\n"
    );
    body.push_str(&table(
        &[
            "recording",
            "breaths",
            "parameters",
            "residuals",
            "iterations",
            "fit (s)",
            "ms per recorded s",
            "converged",
        ],
        &rows,
    ));
    Ok(())
}
