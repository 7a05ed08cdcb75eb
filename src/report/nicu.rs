//! Report section *Recordings as a NICU has them*: a neolung-made recording with periodic
//! breathing, an apnea, a sigh followed by a pause, an unmarked artefact and a drifting volume,
//! fitted breath by breath: the fit drawn over it, the pauses found against the truth, the
//! artefact excluded against a robust loss against least squares, and the waveform chosen by
//! `auto` (and a spline's fit of a shape none of the three has).
// Tables index results this module just computed, in the orders it computed them.
#![allow(clippy::indexing_slicing)]

use super::Section;
use super::breathing::{RecordingFit, fit_panels, lung, truth};
use super::figures::{Series, save_panels, scenario_color, written};
use super::markdown::table;
use super::{ReportError, io_err};
use crate::breathing::Waveform;
use crate::breathing::generate::{Variability, variable};
use crate::breathing::pauses::{PERIODIC_PAUSE, periodic_breathing};
use crate::data::Recording;
use crate::fit::lm::Loss;
use crate::models::lung::params::{ParamId, ParamSet, SHARED};
use crate::models::recording::{BreathingOptions, Source, fit_recording, synthesize};
use crate::models::waveform_choice::fit_recording_auto;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// The recordings' inspiratory fraction and noise (× max |signal|).
const PHI: f64 = 0.38;
const NOISE: f64 = 0.02;
/// The volume's offset (ml at t = 0) and drift (ml/s): flow integrated with a small offset.
const OFFSET: f64 = 1.5;
const DRIFT: f64 = 0.05;

/// What happens in the recording.
struct Story {
    seconds: f64,
    /// `(at, length)`: the breath holding `at` is followed by a pause of `length` s.
    pauses: Vec<(f64, f64)>,
    /// The breath holding this time is a sigh (and is followed by a pause).
    sigh: f64,
    /// An unmarked artefact in P_pl (a swallow: +40 % of its range).
    artefact: (f64, f64),
}

/// 75 s (periodic breathing, a sigh and its pause, a 20-s apnea, the artefact), or 34 s.
fn story(quick: bool) -> Story {
    if quick {
        Story {
            seconds: 34.0,
            pauses: vec![(6.0, 4.0), (14.0, 5.0), (21.0, 3.5)],
            sigh: 21.0,
            artefact: (27.3, 28.8),
        }
    } else {
        Story {
            seconds: 75.0,
            pauses: vec![
                (6.0, 4.0),
                (14.0, 5.0),
                (22.0, 4.5),
                (31.0, 3.5),
                (45.0, 20.0),
            ],
            sigh: 31.0,
            artefact: (70.3, 71.8),
        }
    }
}

fn err(e: impl Into<super::Cause>) -> ReportError {
    super::failed("NICU recording", e)
}

/// The story's recording (linear-exponential, 100 Hz, 2 % noise, the volume drifting, the
/// artefact in P_pl) and its true pauses `(start, end)`.
fn recording(story: &Story, seed: u64) -> Result<(Recording, Vec<(f64, f64)>), ReportError> {
    let (s, p) = truth();
    let v = Variability {
        sighs_at: vec![story.sigh],
        pauses: story.pauses.clone(),
        ..Variability::default()
    };
    let rng = &mut crate::fit::rng(seed, 0);
    let w = Waveform::LinearExponential;
    let pattern = variable(w, PHI, (-0.41, story.seconds + 1.0), &v, rng).map_err(err)?;
    let signals = ["flow", "ppl", "volume"];
    let span = (0.0, story.seconds);
    let lung = lung(s, &p)?;
    let mut rec =
        synthesize(&lung, &pattern, span, 0.01, NOISE, &signals, seed + 1).map_err(err)?;
    let t = rec.t.clone();
    for s in &mut rec.signals {
        if s.name == "volume" {
            for (v, t) in s.values.iter_mut().zip(&t) {
                *v += OFFSET + DRIFT * t;
            }
        } else if s.name == "ppl" {
            let range = s.values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let (a, b) = story.artefact;
            for (v, t) in s.values.iter_mut().zip(&t) {
                if *t >= a && *t < b {
                    *v += 0.4 * range;
                }
            }
        }
    }
    let pauses = (0..pattern.breaths())
        .filter_map(|i| {
            let rest = pattern.pause(i).filter(|&l| l > 0.0)?;
            let end = *pattern.onsets().get(i + 1)?;
            Some((end - rest, end))
        })
        .collect();
    Ok((rec, pauses))
}

/// The breath-by-breath fit of `rec` from the nominal values, with `exclude` and `loss`.
fn fit(
    w: Waveform,
    rec: &Recording,
    exclude: &[(f64, f64)],
    loss: Loss,
) -> Result<RecordingFit, ReportError> {
    let (s, _) = truth();
    let mut opts = BreathingOptions::new(Source::detect(), w, ParamId::indices(&SHARED));
    opts.exclude = exclude.to_vec();
    opts.loss = loss;
    fit_recording(&lung(s, &s.params())?, rec, &opts).map_err(err)
}

/// Writes the section.
pub(crate) fn write_section(
    body: &mut String,
    fig_dir: &Path,
    quick: bool,
) -> Result<Section, ReportError> {
    let t = Instant::now();
    let story = story(quick);
    let (rec, pauses) = recording(&story, 7)?;
    let w = Waveform::LinearExponential;
    let excluded = fit(w, &rec, &[story.artefact], Loss::Linear)?;
    let _ = writeln!(
        body,
        "\n## Recordings as a NICU has them\n\nA {}-s recording made by neolung with a known truth \
         (low-none with γ × 0.9 and d_w × 1.1, linear-exponential, φ = {PHI}, periods of CV 15 %, \
         100 Hz, 2 % noise): periodic breathing, a sigh followed by a pause,{} an unmarked \
         artefact in P_pl at {:.1} … {:.1} s (a swallow: +40 % of its range) and a volume \
         drifting by {DRIFT} ml/s from an offset of {OFFSET} ml (flow integrated with an offset). \
         Fitted with `neolung fit --breathing detect --exclude {},{}` from the nominal values: the \
         five shared mechanics, φ, every breath's onset and amplitude, every paused breath's \
         active duration and the volume's offset and drift (`--volume-baseline linear`, the \
         default).\n",
        story.seconds,
        if quick { "" } else { " a 20-s apnea," },
        story.artefact.0,
        story.artefact.1,
        story.artefact.0,
        story.artefact.1,
    );
    let (_, truth) = truth();
    body.push_str(&estimates(&[("excluded", &excluded)], &truth, DRIFT));
    let figures = draw(&excluded, &rec, &story, fig_dir)?;
    let _ = writeln!(
        body,
        "\nσ̂ is relative to each signal's largest |value|, which the drift raises for the \
         volume: so σ̂ / noise falls a little below 1 when the fit is to the noise.\n\n\
         The recording (the excluded stretch of P_pl in red) with the fitted model over it, \
         its fitted volume baseline included, and the flow's residuals.\n\n\
         ![NICU recording fit](figures/nicu_fit.svg)"
    );
    write_pauses(body, &excluded, &pauses);
    let mut stages = vec![(
        "NICU: the recording's fit".into(),
        t.elapsed().as_secs_f64(),
    )];
    if quick {
        let _ = writeln!(
            body,
            "\n(`--quick`: the 34-s recording, fitted with its artefact excluded only; the full \
             run adds a 20-s apnea, the robust loss and least squares on the artefact, and the \
             waveform's choice.)"
        );
        return Ok(Section { stages, figures });
    }
    let t = Instant::now();
    write_losses(body, &rec, &excluded, &story, &truth)?;
    stages.push((
        "NICU: exclusion and losses".into(),
        t.elapsed().as_secs_f64(),
    ));
    let t = Instant::now();
    write_waveforms(body)?;
    stages.push(("NICU: the waveform".into(), t.elapsed().as_secs_f64()));
    Ok(Section { stages, figures })
}

/// Each shared estimate and the volume's drift, with its z against the truth (`drift` the
/// true drift), per fit.
fn estimates(fits: &[(&str, &RecordingFit)], truth: &ParamSet, drift: f64) -> String {
    let mut headers = vec!["parameter".to_string(), "truth".to_string()];
    headers.extend(fits.iter().map(|(name, _)| format!("{name}: estimate (z)")));
    let results: Vec<_> = fits.iter().map(|(_, f)| f.reported_result()).collect();
    let truths = (SHARED
        .iter()
        .map(|&id| (id.name().to_string(), truth.get(id))))
    .chain([("volume_drift".to_string(), drift)]);
    let mut rows: Vec<Vec<String>> = truths
        .map(|(name, value)| {
            let mut row = vec![name.clone(), format!("{value:.5}")];
            for r in &results {
                row.push(match r.params.iter().find(|p| p.name == name) {
                    Some(p) => format!(
                        "{:.5} ({:+.2})",
                        p.estimate,
                        (p.estimate - value) / p.std_error
                    ),
                    None => "-".into(),
                });
            }
            row
        })
        .collect();
    let mut phi = vec!["phi".to_string(), format!("{PHI:.5}")];
    let mut sigma = vec!["σ̂ / noise".to_string(), "1".to_string()];
    for ((_, f), r) in fits.iter().zip(&results) {
        let b = &f.breathing;
        phi.push(match b.inspiratory_fraction_se {
            Some(se) => format!(
                "{:.5} ({:+.2})",
                b.inspiratory_fraction,
                (b.inspiratory_fraction - PHI) / se
            ),
            None => "-".into(),
        });
        sigma.push(format!("{:.3}", r.sigma / NOISE));
    }
    rows.extend([phi, sigma]);
    let headers: Vec<&str> = headers.iter().map(String::as_str).collect();
    table(&headers, &rows)
}

/// The fit drawn over the recording, the excluded stretch of P_pl in red.
fn draw(
    f: &RecordingFit,
    rec: &Recording,
    story: &Story,
    fig_dir: &Path,
) -> Result<Vec<std::path::PathBuf>, ReportError> {
    let mut panels = fit_panels(f)?;
    let (a, b) = story.artefact;
    // The fit's observations leave the stretch out: its samples come from the recording.
    if let (Some(ppl), Some(data)) = (panels.get_mut(1), rec.signal("ppl")) {
        let points = (rec.t.iter().zip(data))
            .filter(|(t, _)| **t >= a && **t < b)
            .map(|(t, y)| (*t, *y))
            .collect();
        ppl.series.push(Series {
            label: "excluded".into(),
            color: scenario_color(5),
            points,
        });
    }
    let stem = fig_dir.join("nicu_fit");
    let title = "A NICU recording: periodic breathing, a sigh and its pause, an artefact";
    save_panels(&stem, title, &panels, 1, (1400, 1000)).map_err(|e| io_err(&stem, e))?;
    Ok(written(&stem).to_vec())
}

/// The pauses of ≥ 3 s found against the truth, and the periodic breathing.
fn write_pauses(body: &mut String, f: &RecordingFit, truth: &[(f64, f64)]) {
    let b = &f.breathing;
    let inside: Vec<(f64, f64)> = (truth.iter().copied())
        .filter(|&(s, e)| e - s >= PERIODIC_PAUSE && s > b.window.0 && e < b.window.1)
        .collect();
    let rows: Vec<Vec<String>> = inside
        .iter()
        .map(|&(s, e)| {
            let found = (b.apneas.iter())
                .min_by(|x, y| (x.start - s).abs().total_cmp(&(y.start - s).abs()));
            let mut row = vec![
                format!("{s:.3}"),
                format!("{e:.3}"),
                format!("{:.2}", e - s),
            ];
            row.extend(match found.filter(|a| (a.start - s).abs() < 1.0) {
                Some(a) => [
                    format!("{:.3}", a.start),
                    format!("{:.3}", a.end),
                    format!("{:+.0}", 1e3 * (a.start - s)),
                    format!("{:+.0}", 1e3 * (a.end - e)),
                ],
                None => ["not found".into(), "-".into(), "-".into(), "-".into()],
            });
            row
        })
        .collect();
    let _ = writeln!(
        body,
        "\nThe pauses of ≥ {PERIODIC_PAUSE} s: the truth (the end of the breath's active \
         duration to the next onset) against the apneas found ({} found in all; the target: \
         each end within 50 ms).\n",
        b.apneas.len()
    );
    body.push_str(&table(
        &[
            "true start (s)",
            "true end (s)",
            "length (s)",
            "found start (s)",
            "found end (s)",
            "start error (ms)",
            "end error (ms)",
        ],
        &rows,
    ));
    let episodes = |pb: &crate::breathing::pauses::PeriodicBreathing| {
        let list: Vec<String> = (pb.episodes.iter())
            .map(|e| format!("{:.1} … {:.1} s ({} pauses)", e.start, e.end, e.pauses))
            .collect();
        format!(
            "{} ({:.0} % of the recording)",
            list.join(", "),
            100.0 * pb.share
        )
    };
    let true_pb = periodic_breathing(&inside, b.window);
    let _ = writeln!(
        body,
        "\nPeriodic breathing (≥ 3 pauses of ≥ 3 s, at most 20 s of breathing between them): \
         found {}; in the truth {}.",
        episodes(&b.periodic_breathing),
        episodes(&true_pb)
    );
}

/// The artefact excluded, under a robust loss, and under least squares.
fn write_losses(
    body: &mut String,
    rec: &Recording,
    excluded: &RecordingFit,
    story: &Story,
    truth: &ParamSet,
) -> Result<(), ReportError> {
    let w = Waveform::LinearExponential;
    let robust = fit(w, rec, &[], Loss::SoftL1)?;
    let plain = fit(w, rec, &[], Loss::Linear)?;
    let _ = writeln!(
        body,
        "\nThe artefact at {:.1} … {:.1} s excluded (`--exclude`), left in under a robust loss \
         (`--loss soft-l1`, scale 3 noise SDs), and left in under least squares: estimate (z \
         against the truth). Under the robust loss the SEs are the Wald SEs of the reweighted \
         problem (docs/breathing.md).\n",
        story.artefact.0, story.artefact.1
    );
    body.push_str(&estimates(
        &[
            ("excluded", excluded),
            ("soft-l1", &robust),
            ("least squares", &plain),
        ],
        truth,
        DRIFT,
    ));
    Ok(())
}

/// `auto` on a 14-s recording of each waveform (and of a fourth shape), and `spline:6` on it.
fn write_waveforms(body: &mut String) -> Result<(), ReportError> {
    let (s, _) = truth();
    let nominal = lung(s, &s.params())?;
    let mut rows = Vec::new();
    let mut fourth = None;
    let shapes = Waveform::ALL.into_iter().chain([Waveform::HalfSineLinear]);
    for (k, w) in shapes.enumerate() {
        let rec = shaped(w, 40 + k as u64)?;
        let opts = BreathingOptions::new(Source::detect(), w, ParamId::indices(&SHARED));
        let f = fit_recording_auto(&nominal, &rec, &opts).map_err(err)?;
        let trials: Vec<String> = (f.breathing.waveforms.iter())
            .map(|t| format!("{:.2}", t.sigma / NOISE))
            .collect();
        let worst = worst_z(&f);
        rows.push(vec![
            w.name().to_string(),
            trials.join(" / "),
            f.breathing.waveform.name().to_string(),
            format!("{worst:.2}"),
        ]);
        if w == Waveform::HalfSineLinear {
            fourth = Some((rec, f));
        }
    }
    let _ = writeln!(
        body,
        "\n`--waveform auto` on a 14-s recording (a 3.5-s pause, 2 % noise, no artefact) made \
         with each waveform, and with a fourth shape none of them has (half-sine-linear: a \
         quarter sine to the end of inspiration, then a straight fall): σ̂ / noise of each trial \
         (sine / parabolic-exponential / linear-exponential), the waveform kept (least BIC), and \
         the kept fit's largest |z| over the shared mechanics. On the fourth shape no waveform \
         reaches the noise: its σ̂ says so.\n"
    );
    body.push_str(&table(
        &["made with", "σ̂ / noise per trial", "kept", "largest |z|"],
        &rows,
    ));
    let Some((rec, auto)) = fourth else {
        return Ok(());
    };
    let spline = fit(Waveform::Spline(6), &rec, &[], Loss::Linear)?;
    let (_, truth) = truth();
    let _ = writeln!(
        body,
        "\nOn the fourth shape, `--waveform spline` (6 coefficients, one shape shared by every \
         breath, fitted with the mechanics) against the waveform `auto` kept ({}): estimate (z).\n",
        auto.breathing.waveform
    );
    body.push_str(&estimates(
        &[("auto", &auto), ("spline:6", &spline)],
        &truth,
        0.0,
    ));
    Ok(())
}

/// A 14-s recording made with waveform `w`, a 3.5-s pause at 5 s (no artefact, no drift).
fn shaped(w: Waveform, seed: u64) -> Result<Recording, ReportError> {
    let (s, p) = truth();
    let v = Variability {
        pauses: vec![(5.0, 3.5)],
        ..Variability::default()
    };
    let rng = &mut crate::fit::rng(seed, 0);
    let pattern = variable(w, PHI, (-0.41, 15.0), &v, rng).map_err(err)?;
    let signals = ["flow", "ppl", "volume"];
    let span = (0.0, 14.0);
    synthesize(
        &lung(s, &p)?,
        &pattern,
        span,
        0.01,
        NOISE,
        &signals,
        seed + 1,
    )
    .map_err(err)
}

/// The largest |z| of a fit's shared estimates against the truth.
fn worst_z(f: &RecordingFit) -> f64 {
    let (_, truth) = truth();
    (f.shared_result().params.iter())
        .filter_map(|p| {
            let id = ParamId::from_name(&p.name).ok()?;
            Some(((p.estimate - truth.get(id)) / p.std_error).abs())
        })
        .fold(0.0, f64::max)
}
