//! `neolung fit --breathing detect|FILE` and `neolung simulate --breathing regular|variable|FILE`.

use super::common::progress;
use super::common::{verdict_of, with_verdict};
use super::print::{print_fit_table, print_profiles, print_verdict};
use anyhow::{Context, Result, bail};
use neolung::breathing::file::Marked;
use neolung::breathing::generate::Variability;
use neolung::breathing::{Pattern, Waveform};
use neolung::data::{Needs, Recording};
use neolung::fit::profile::Profile;
use neolung::fit::profile::ProfileOptions;
use neolung::fit::verdict::{Verdict, VerdictOptions};
use neolung::fit::{JacobianKind, LmVariant};
use neolung::fsutil::write_atomic;
use neolung::model::{Dispatch, ParametricModel, StateCount};
use neolung::models::breathed::Breathable;
use neolung::models::catalogue::Catalogued;
use neolung::models::recording::{
    self, BreathingOptions, BreathingReport, PatternSimulation, PatternSource, RecordingFit,
    Source, fit_recording,
};
use neolung::models::waveform_choice::fit_recording_auto;
use neolung::ode::Options;
use neolung::report::json::breathing_fit as breathing_fit_json;
use serde_json::{Value, json};
use std::fmt::Write as _;
use std::path::Path;

/// What `fit --breathing` was given.
pub(super) struct FitInput<'a> {
    /// The scenario's name.
    pub scenario: &'a str,
    pub source: &'a str,
    pub waveform: Waveform,
    /// `--waveform auto`: every waveform fitted, the one of least BIC kept.
    pub auto: bool,
    pub phi: Option<f64>,
    pub warmup: f64,
    /// The shortest pause reported as an apnea (s).
    pub min_apnea: f64,
    /// The loss and its scale in noise SDs.
    pub loss: (neolung::fit::lm::Loss, f64),
    /// The baseline under a recorded volume.
    pub volume_baseline: neolung::fit::baseline::Baseline,
    /// The stretches left out of the residuals.
    pub exclude: Vec<(f64, f64)>,
    /// An EDF recording's channels (`--channels`).
    pub channels: neolung::data::channels::ChannelMap,
    /// The annotations whose stretches are left out (`--exclude-annotations`).
    pub exclude_annotations: &'a [String],
    /// `--params` where typed.
    pub params: Option<&'a str>,
    pub data: Option<&'a Path>,
    /// `--window` where typed.
    pub window: Option<(f64, f64)>,
    pub jacobian: JacobianKind,
    pub solver: Options,
    pub method: LmVariant,
    pub json: bool,
    pub profile: bool,
    pub profile_params: Option<&'a str>,
    pub plot: Option<&'a Path>,
    /// `--identifiability`'s widest identifiable relative interval, if asked for.
    pub identifiability: Option<f64>,
    /// How the profiles are walked (`--simultaneous`).
    pub profile_options: ProfileOptions,
}

/// The shared parameters of a breathing fit: `--params` (else the model's defaults), without
/// the drive's A_mus and RR.
fn shared<M: Catalogued<N>, const N: usize>(list: Option<&str>) -> Result<Vec<usize>> {
    let names: Option<Vec<&str>> = list.map(|l| l.split(',').collect());
    neolung::models::recording::shared_params::<M, N>(names.as_deref()).with_context(
        || match list {
            Some(l) => format!("in --params {l}"),
            None => "no --params given".to_string(),
        },
    )
}

/// Parses a waveform and an inspiratory fraction.
pub(super) fn waveform(name: &str, phi: Option<f64>) -> Result<(Waveform, Option<f64>)> {
    let w = Waveform::from_name(name)?;
    if let Some(f) = phi {
        Pattern::regular(w, 1.0, 1.0, 1, f).context("--inspiratory-fraction")?;
    }
    Ok((w, phi))
}

/// The recording of `fit --breathing` (its window where typed), and the stretches its
/// annotations exclude.
fn read_recording(input: &FitInput<'_>, path: &Path) -> Result<(Recording, Vec<(f64, f64)>)> {
    let file = path.display().to_string();
    let (mut rec, annotated) =
        super::fit::read_data(path, &input.channels, input.exclude_annotations)?;
    if let Some(w) = input.window {
        let needs = Needs {
            samples: 1,
            span: 0.0,
        };
        rec = rec.window(&file, w, needs)?;
    }
    Ok((rec, annotated))
}

/// `fit --breathing detect|FILE` of `base`, a scenario of model `M` with its values set.
pub(super) fn fit_breathing<M: Breathable<N>, const N: usize>(
    input: FitInput<'_>,
    base: &M,
) -> Result<()>
where
    StateCount<N>: Dispatch,
{
    let Some(path) = input.data else {
        bail!(
            "--breathing {} fits a recording: give it with --data (pseudo-data breathe regularly)",
            input.source
        );
    };
    let file = path.display().to_string();
    let (rec, annotated) = read_recording(&input, path)?;
    let source = match input.source.trim() {
        "detect" => Source::detect(),
        other => Source::Marked(Marked::read(Path::new(other))?),
    };
    let mut opts = BreathingOptions::new(source, input.waveform, shared::<M, N>(input.params)?);
    opts.inspiratory_fraction = input.phi;
    opts.warmup = input.warmup;
    opts.min_apnea = input.min_apnea;
    (opts.loss, opts.loss_scale) = input.loss;
    opts.volume_baseline = input.volume_baseline;
    opts.exclude = [input.exclude.clone(), annotated].concat();
    opts.jacobian = input.jacobian;
    opts.integrator = input.solver.clone();
    opts.lm_variant = input.method;
    let fit = match input.auto {
        true => fit_recording_auto(base, &rec, &opts),
        false => fit_recording(base, &rec, &opts),
    };
    let fit = fit.with_context(|| format!("fitting {file}"))?;
    let unused: Vec<&str> = (rec.signals.iter().map(|s| s.name))
        .filter(|n| !fit.signals.contains(n))
        .collect();
    super::fit::note_unused(&file, &unused);
    let profiles = profiles(&input, &fit)?;
    let shared = fit.reported_result();
    let check = |v: &mut Verdict, po: &ProfileOptions, vo: &VerdictOptions| {
        let (model, spec, data) = (&fit.model, &fit.spec, &fit.observations);
        Ok(neolung::fit::verdict::check(
            v,
            model,
            spec,
            data,
            &fit.result,
            po,
            vo,
        )?)
    };
    let verdict = verdict_of(
        input.identifiability,
        &fit.result,
        profiles.as_deref(),
        Box::new(check),
        input.plot,
    )?;
    if input.json {
        let (jacobian, method) = (input.jacobian, input.method);
        let mut v = breathing_fit_json(&fit, M::NAME, input.scenario, jacobian, method);
        if let Some(p) = &profiles {
            v = neolung::report::json::with_profiles(v, p);
        }
        if let Some(verdict) = &verdict {
            v = with_verdict(v, verdict)?;
        }
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!("{}", summary(&fit, input.scenario, &file));
        print!("{}", waveform_table(&fit.breathing));
        print!("{}", super::print::loss_line(&fit.spec));
        print_fit_table(&shared);
        print!("{}", breath_table(&fit.breathing));
        if let Some(p) = &profiles {
            print_profiles(p);
        }
        if let Some(v) = &verdict {
            print_verdict(v);
        }
    }
    if !shared.converged {
        bail!("the fit did not converge: {}", shared.status.name());
    }
    Ok(())
}

/// The profiles `--profile` asks for, saved where `--plot` says.
fn profiles<Mo: ParametricModel<N>, const N: usize>(
    input: &FitInput<'_>,
    fit: &RecordingFit<Mo>,
) -> Result<Option<Vec<Profile>>>
where
    StateCount<N>: Dispatch,
{
    if !input.profile {
        return Ok(None);
    }
    let which = profiled(input.profile_params, fit)?;
    let pb = progress(1, "profiles");
    let out = neolung::fit::profile::profile(
        &fit.model,
        &fit.spec,
        &fit.observations,
        &fit.result,
        &which,
        &input.profile_options,
    )?;
    pb.finish_and_clear();
    Ok(Some(out))
}

/// The profiled positions among the fitted parameters: the shared ones (all by default).
fn profiled<Mo>(list: Option<&str>, fit: &RecordingFit<Mo>) -> Result<Vec<usize>> {
    let names: Vec<&str> = (fit.result.params.iter().take(fit.shared))
        .map(|p| p.name.as_str())
        .collect();
    let Some(list) = list else {
        return Ok((0..fit.shared).collect());
    };
    let mut out = Vec::new();
    for name in list.split(',').map(str::trim).filter(|n| !n.is_empty()) {
        let Some(k) = names.iter().position(|n| *n == name) else {
            bail!(
                "--profile-params: {name} is not a shared fitted parameter (shared: {})",
                names.join(", ")
            );
        };
        if !out.contains(&k) {
            out.push(k);
        }
    }
    Ok(out)
}

fn summary<Mo>(fit: &RecordingFit<Mo>, scenario: &str, file: &str) -> String {
    let r = &fit.result;
    let b = &fit.breathing;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} fit of {file} ({}, {} waveform, breaths by {}): {} breaths, {} parameters, {} samples \
         ({} outside {:.3} … {:.3} s not fitted); {} after {} iterations, cost {:.6e}, {:.3} s",
        if r.converged {
            "converged"
        } else {
            "unconverged"
        },
        scenario,
        b.waveform,
        b.source,
        b.breaths.len(),
        r.params.len(),
        fit.observations.t.len(),
        b.samples_unfitted,
        b.window.0,
        b.window.1,
        r.status.name(),
        r.iterations,
        r.cost,
        r.wall_seconds
    );
    let se = b
        .inspiratory_fraction_se
        .map_or("fixed".into(), |e| format!("SE {e:.2e}"));
    let _ = writeln!(
        s,
        "  inspiratory fraction {:.4} ({se}); onsets {}: initial lead {:.4} s{}",
        b.inspiratory_fraction,
        b.timing,
        b.initial_lead,
        b.mean_lead
            .map_or(String::new(), |l| format!(", fitted mean lead {l:.4} s"))
    );
    s.push_str(&spline_line(b));
    s
}

/// With `--waveform spline:K`, its fitted control values with their SEs (nothing otherwise).
pub(super) fn spline_line(b: &BreathingReport) -> String {
    if b.spline.is_empty() {
        return String::new();
    }
    let values: Vec<String> = (b.spline.iter())
        .map(|c| format!("{} {:.3} ± {:.1e}", c.name, c.value, c.se))
        .collect();
    format!(
        "  spline shape (control values, 0 … 1): {}\n",
        values.join(", ")
    )
}

/// With `--waveform auto` (or `waveform = "auto"` in a problem), each waveform's fit: σ̂, BIC,
/// iterations, the one kept.
pub(super) fn waveform_table(b: &BreathingReport) -> String {
    if b.waveforms.is_empty() {
        return String::new();
    }
    let mut s = format!(
        // σ̂ is two chars (σ and a combining circumflex) that show as one.
        "  waveform auto: {} kept, of least BIC\n    {:<22} {:>11} {:>14} {:>10}  converged\n",
        b.waveform, "waveform", "σ̂", "BIC", "iterations"
    );
    for w in &b.waveforms {
        let mark = if w.chosen { "  (kept)" } else { "" };
        let _ = match &w.error {
            Some(e) => writeln!(s, "    {:<22} failed: {e}", w.waveform.name()),
            None => writeln!(
                s,
                "    {:<22} {:>10.4e} {:>14.2} {:>10}  {}{mark}",
                w.waveform.name(),
                w.sigma,
                w.bic,
                w.iterations,
                if w.converged { "yes" } else { "no" }
            ),
        };
    }
    s
}

fn breath_table(b: &BreathingReport) -> String {
    let mut s = String::from(
        "  breath    onset (s)   ± SE (s)   duration   pause (s)   amplitude   ± SE     V_T (ml)  \
         sigh\n",
    );
    for (i, b) in b.breaths.iter().enumerate() {
        let pause = if b.pause > 0.0 {
            format!("{:.4}", b.pause)
        } else {
            String::new()
        };
        let _ = writeln!(
            s,
            "  {i:>6} {:>12.4} {:>10.2e} {:>10.4} {pause:>11} {:>11.4} {:>9.2e} {:>10.3}  {}",
            b.onset,
            b.onset_se,
            b.duration,
            b.amplitude,
            b.amplitude_se,
            b.tidal_volume_ml,
            if b.sigh { "sigh" } else { "" }
        );
    }
    s.push_str(&pauses_text(b));
    for w in &b.warnings {
        let _ = writeln!(s, "  warning: {w}");
    }
    s
}

/// The apneas and the periodic breathing found, one line each (nothing without pauses).
fn pauses_text(b: &BreathingReport) -> String {
    let mut s = String::new();
    if b.breaths.iter().all(|b| b.pause <= 0.0) {
        return s;
    }
    let listed: Vec<String> = (b.apneas.iter())
        .map(|a| format!("{:.2} … {:.2} s ({:.2} s)", a.start, a.end, a.duration))
        .collect();
    let _ = writeln!(
        s,
        "  apneas: {}",
        if listed.is_empty() {
            "none".into()
        } else {
            listed.join(", ")
        }
    );
    let pb = &b.periodic_breathing;
    let episodes: Vec<String> = (pb.episodes.iter())
        .map(|e| format!("{:.2} … {:.2} s ({} pauses)", e.start, e.end, e.pauses))
        .collect();
    let _ = writeln!(
        s,
        "  periodic breathing: {:.1} % of the window{}",
        100.0 * pb.share,
        if episodes.is_empty() {
            String::new()
        } else {
            format!(", {}", episodes.join(", "))
        }
    );
    s
}

/// What `simulate --breathing` was given.
pub(super) struct SimulateInput<'a> {
    /// The scenario's name.
    pub scenario: &'a str,
    pub source: &'a str,
    pub waveform: Waveform,
    pub phi: f64,
    pub seed: u64,
    pub variability: Variability,
    pub grid: Vec<f64>,
    pub solver: Options,
    pub csv: Option<&'a Path>,
    pub recording: Option<&'a Path>,
    pub noise: f64,
    pub breaths_out: Option<&'a Path>,
    pub json: bool,
}

/// The pattern `simulate --breathing` asks for of `base`, covering the output grid.
fn pattern<M: Catalogued<N>, const N: usize>(
    input: &SimulateInput<'_>,
    base: &M,
) -> Result<Pattern> {
    let span = (
        input.grid.first().copied().unwrap_or(0.0),
        input.grid.last().copied().unwrap_or(0.0),
    );
    let source = match input.source.trim() {
        "regular" => PatternSource::Regular,
        "variable" => PatternSource::Variable(input.variability.clone()),
        file => PatternSource::Marked(Marked::read(Path::new(file))?),
    };
    let (w, phi) = (input.waveform, input.phi);
    let p = recording::pattern(&source, w, phi, base, span, input.seed);
    p.with_context(|| format!("breathing {}", input.source))
}

/// `simulate --breathing regular|variable|FILE` of `base`, a scenario of model `M` with its
/// values set.
pub(super) fn simulate_breathing<M: Breathable<N>, const N: usize>(
    input: SimulateInput<'_>,
    base: &M,
) -> Result<()> {
    let p = pattern(&input, base)?;
    let sim = recording::simulate_pattern(base, &p, &input.grid, &input.solver)
        .with_context(|| format!("scenario {}", input.scenario))?;
    let dt = match input.grid[..] {
        [a, b, ..] => b - a,
        _ => 1.0,
    };
    if let Some(path) = input.csv {
        write_atomic(
            path,
            series_csv::<M, N>(input.scenario, &sim, dt).as_bytes(),
        )
        .with_context(|| format!("cannot write {}", path.display()))?;
    }
    if let Some(path) = input.recording {
        let text = recording_text(&sim.t, &sim.recorded::<M>()?, input.noise, input.seed)?;
        write_atomic(path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    if let Some(path) = input.breaths_out {
        let s = breaths_file(&p);
        write_atomic(path, s.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    let breaths = breath_summaries(&p, &sim.t, &sim.column::<M>("VA").unwrap_or_default());
    if input.json {
        print_simulation_json::<M, N>(&input, &p, &sim, &breaths)
    } else {
        print_simulation::<M, N>(&input, &p, &sim, &breaths);
        Ok(())
    }
}

fn print_simulation_json<M: Catalogued<N>, const N: usize>(
    input: &SimulateInput<'_>,
    p: &Pattern,
    sim: &PatternSimulation<N>,
    breaths: &[Value],
) -> Result<()> {
    let mut solver = super::common::stats_json(&sim.stats);
    super::common::set(&mut solver, "model_start", json!(sim.start));
    let mut v = json!({
        "scenario": input.scenario,
        "frc_ml": sim.frc_ml,
        "waveform": p.waveform(),
        "inspiratory_fraction": p.phi(),
        "breaths": breaths,
        "solver": solver,
    });
    if M::NAME != "lung" {
        super::common::set(&mut v, "model", json!(M::NAME));
    }
    println!("{}", serde_json::to_string_pretty(&v)?);
    Ok(())
}

fn print_simulation<M: Catalogued<N>, const N: usize>(
    input: &SimulateInput<'_>,
    p: &Pattern,
    sim: &PatternSimulation<N>,
    breaths: &[Value],
) {
    let model = match M::NAME {
        "lung" => String::new(),
        name => format!("{name} "),
    };
    println!(
        "{model}{} breathing {} ({} waveform, φ = {}): FRC {:.3} ml; {} breaths; {} steps",
        input.scenario,
        input.source,
        p.waveform(),
        p.phi(),
        sim.frc_ml,
        p.breaths(),
        sim.stats.steps
    );
    println!("  breath   onset (s)  duration  pause (s)  amplitude   V_T (ml)  EELV (ml)");
    for b in breaths {
        let pause = b["pause"].as_f64().filter(|p| *p > 0.0);
        println!(
            "  {:>6} {:>11.4} {:>9.4} {:>10} {:>10.4} {:>10.4} {:>10.4}",
            b["index"],
            b["onset"].as_f64().unwrap_or(f64::NAN),
            b["duration"].as_f64().unwrap_or(f64::NAN),
            pause.map_or(String::new(), |p| format!("{p:.4}")),
            b["amplitude"].as_f64().unwrap_or(f64::NAN),
            b["tidal_volume_ml"].as_f64().unwrap_or(f64::NAN),
            b["eelv_ml"].as_f64().unwrap_or(f64::NAN)
        );
    }
}

/// A breathing file of `p` (as `--breathing FILE` reads it), a breath a row: its onset and
/// amplitude, and its active duration where a pause follows (the column only where one does).
fn breaths_file(p: &Pattern) -> String {
    let active = p.active_durations();
    let paused = active.iter().any(Option::is_some);
    let mut s = String::from(if paused {
        "onset,amplitude,duration\n"
    } else {
        "onset,amplitude\n"
    });
    for ((t, a), d) in p.onsets().iter().zip(p.amplitudes()).zip(active) {
        let _ = match d {
            Some(d) => writeln!(s, "{t},{a},{d}"),
            None if paused => writeln!(s, "{t},{a},"),
            None => writeln!(s, "{t},{a}"),
        };
    }
    s
}

/// Per breath of the pattern inside the output times `t`: onset, duration, amplitude, V_T and
/// EELV from the alveolar volume `va`.
fn breath_summaries(p: &Pattern, t: &[f64], va: &[f64]) -> Vec<Value> {
    let mut out = Vec::new();
    for (i, (w, a)) in p.onsets().windows(2).zip(p.amplitudes()).enumerate() {
        let &[w0, w1] = w else { continue };
        let inside: Vec<f64> = (t.iter().zip(va))
            .filter(|(t, _)| **t >= w0 && **t < w1)
            .map(|(_, v)| *v)
            .collect();
        if inside.len() < 3 || w0 < t.first().copied().unwrap_or(0.0) {
            continue;
        }
        let (lo, hi) = inside
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                (l.min(*v), h.max(*v))
            });
        out.push(json!({
            "index": i, "onset": w0, "duration": w1 - w0, "amplitude": a,
            "pause": p.pause(i).unwrap_or(0.0),
            "tidal_volume_ml": hi - lo, "eelv_ml": lo,
        }));
    }
    out
}

/// The full series, as `simulate --csv` writes them: the states, the model's series and the
/// volume relative to FRC.
fn series_csv<M: Catalogued<N>, const N: usize>(
    scenario: &str,
    sim: &PatternSimulation<N>,
    dt: f64,
) -> String {
    let mut s = format!(
        "scenario,t,{},{},volume\n",
        M::STATE_NAMES.join(","),
        M::SERIES.join(",")
    );
    let at_va = M::SERIES.iter().position(|n| *n == "VA");
    for ((t, y), o) in sim.t.iter().zip(&sim.states).zip(&sim.series) {
        let t = super::output::grid_time(*t, dt);
        let volume = at_va
            .and_then(|k| o.get(k))
            .map_or(f64::NAN, |va| va - sim.frc_ml);
        let cells: Vec<String> = (y.iter().chain(o).chain([&volume]))
            .map(f64::to_string)
            .collect();
        let _ = writeln!(s, "{scenario},{t},{}", cells.join(","));
    }
    s
}

/// A recording's CSV (`t` and the recorded signals, named as files name them) with additive
/// noise of `level` × each signal's max |value| from stream 2 of `seed`.
pub(super) fn recording_text(
    t: &[f64],
    signals: &[(&str, Vec<f64>)],
    level: f64,
    seed: u64,
) -> Result<String> {
    let clean = neolung::fit::Observations {
        t: t.to_vec(),
        y: signals.iter().map(|(_, v)| v.clone()).collect(),
    };
    let noisy = neolung::fit::add_noise(
        &clean,
        level,
        neolung::fit::Noise::Additive,
        &mut neolung::fit::rng(seed, 2),
    )?;
    let names: Vec<&str> = signals.iter().map(|(n, _)| *n).collect();
    let mut s = format!("t,{}\n", names.join(","));
    for (i, t) in noisy.t.iter().enumerate() {
        let cells: Vec<String> = (noisy.y.iter())
            .map(|v| v.get(i).copied().unwrap_or(f64::NAN).to_string())
            .collect();
        let _ = writeln!(s, "{t},{}", cells.join(","));
    }
    Ok(s)
}

/// `--sighs T1,T2`: times whose breath is a sigh.
/// `--pauses AT:LENGTH,…`: each pause's time and length (s).
pub(super) fn pause_list(list: Option<&str>) -> Result<Vec<(f64, f64)>> {
    let Some(list) = list else {
        return Ok(Vec::new());
    };
    (list.split(',').filter(|s| !s.trim().is_empty()))
        .map(|s| {
            let pair = s.split_once(':').and_then(|(at, length)| {
                let at = at.trim().parse::<f64>().ok().filter(|v| v.is_finite())?;
                let length = length.trim().parse::<f64>().ok();
                Some((at, length.filter(|v| v.is_finite() && *v > 0.0)?))
            });
            pair.with_context(|| {
                format!("--pauses: '{s}' is not AT:LENGTH, a time and a length > 0 in seconds")
            })
        })
        .collect()
}

pub(super) fn sigh_times(list: Option<&str>) -> Result<Vec<f64>> {
    let Some(list) = list else {
        return Ok(Vec::new());
    };
    list.split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|s| {
            s.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .with_context(|| format!("--sighs: '{s}' is not a time in seconds"))
        })
        .collect()
}
