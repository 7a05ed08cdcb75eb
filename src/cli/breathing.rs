//! `neolung fit --breathing detect|FILE` and `neolung simulate --breathing regular|variable|FILE`.

use super::common::progress;
use super::print::{print_fit_table, print_profiles, save_profiles};
use anyhow::{Context, Result, bail};
use neolung::breathing::file::Marked;
use neolung::breathing::generate::Variability;
use neolung::breathing::{Pattern, Waveform};
use neolung::data::{Needs, Recording};
use neolung::fit::profile::ProfileOptions;
use neolung::fit::{JacobianKind, Solver};
use neolung::fsutil::write_atomic;
use neolung::models::lung::params::{ParamId, ParamSet};
use neolung::models::lung::recording::{
    self, BreathingOptions, PatternSimulation, PatternSource, RecordingFit, SHARED, Source,
    fit_recording, simulate_pattern,
};
use neolung::models::lung::scenario::Scenario;
use neolung::ode::Options;
use neolung::report::json::fit as fit_json;
use serde_json::{Value, json};
use std::fmt::Write as _;
use std::path::Path;

/// What `fit --breathing` was given.
pub(super) struct FitInput<'a> {
    pub scenario: Scenario,
    pub base: ParamSet,
    pub source: &'a str,
    pub waveform: Waveform,
    pub phi: Option<f64>,
    pub warmup: f64,
    /// `--params` where typed.
    pub params: Option<&'a str>,
    pub data: Option<&'a Path>,
    /// `--window` where typed.
    pub window: Option<(f64, f64)>,
    pub jacobian: JacobianKind,
    pub solver: Options,
    pub method: Solver,
    pub json: bool,
    pub profile: bool,
    pub profile_params: Option<&'a str>,
    pub plot: Option<&'a Path>,
}

/// The shared parameters of a breathing fit: `--params`, without the drive's A_mus and RR.
fn shared(list: Option<&str>) -> Result<Vec<ParamId>> {
    let Some(list) = list else {
        return Ok(SHARED.to_vec());
    };
    let ids = neolung::models::lung::params::fitted_list(
        list.split(',').filter(|s| !s.trim().is_empty()),
    )
    .with_context(|| format!("in --params {list}"))?;
    if let Some(id) = ids
        .iter()
        .find(|id| matches!(id, ParamId::Amus | ParamId::RR))
    {
        bail!(
            "--params {list}: {id} does not enter a breathing pattern (each breath has its own \
             amplitude and onset, fitted); leave it out"
        );
    }
    Ok(ids)
}

/// Parses a waveform and an inspiratory fraction.
pub(super) fn waveform(name: &str, phi: Option<f64>) -> Result<(Waveform, Option<f64>)> {
    let w = Waveform::from_name(name)?;
    if let Some(f) = phi {
        Pattern::regular(w, 1.0, 1.0, 1, f).context("--inspiratory-fraction")?;
    }
    Ok((w, phi))
}

pub(super) fn fit_breathing(input: FitInput<'_>) -> Result<()> {
    let Some(path) = input.data else {
        bail!(
            "--breathing {} fits a recording: give it with --data (pseudo-data breathe regularly)",
            input.source
        );
    };
    let file = path.display().to_string();
    let mut rec = Recording::read(path)?;
    if !rec.ignored_columns.is_empty() {
        eprintln!(
            "note: {file}: ignoring columns {}",
            rec.ignored_columns.join(", ")
        );
    }
    if let Some(w) = input.window {
        rec = rec.window(
            &file,
            w,
            Needs {
                samples: 1,
                span: 0.0,
            },
        )?;
    }
    let source = match input.source.trim() {
        "detect" => Source::detect(),
        other => Source::Marked(Marked::read(Path::new(other))?),
    };
    let mut opts = BreathingOptions::new(source, input.waveform);
    opts.inspiratory_fraction = input.phi;
    opts.shared = shared(input.params)?;
    opts.warmup = input.warmup;
    opts.jacobian = input.jacobian;
    opts.solver = input.solver;
    opts.method = input.method;
    let fit = fit_recording(input.scenario, &input.base, &rec, &opts)
        .with_context(|| format!("fitting {file}"))?;
    let profiles = match input.profile {
        true => {
            let which = profiled(input.profile_params, &fit)?;
            let pb = progress(1, "profiles");
            let out = neolung::fit::profile::profile(
                &fit.model,
                &fit.spec,
                &fit.observations,
                &fit.result,
                &which,
                &ProfileOptions::default(),
            )?;
            pb.finish_and_clear();
            if let Some(stem) = input.plot {
                save_profiles(stem, &out, &fit.result)?;
            }
            Some(out)
        }
        false => None,
    };
    let shared = fit.shared_result();
    if input.json {
        let mut v = fit_json(&shared);
        super::common::set(&mut v, "scenario", json!(input.scenario.name()));
        super::common::set(&mut v, "jacobian", json!(input.jacobian.name()));
        super::common::set(&mut v, "solver", json!(input.method.name()));
        super::common::set(&mut v, "samples", json!(fit.observations.t.len()));
        super::common::set(&mut v, "fitted_parameters", json!(fit.result.params.len()));
        super::common::set(&mut v, "observables", json!(observable_names(&rec)));
        super::common::set(&mut v, "breathing", serde_json::to_value(&fit.breathing)?);
        if let Some(p) = &profiles {
            v = neolung::report::json::with_profiles(v, p);
        }
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!("{}", summary(&fit, input.scenario, &file));
        print_fit_table(&shared);
        print!("{}", breath_table(&fit));
        if let Some(p) = &profiles {
            print_profiles(p);
        }
    }
    if !shared.converged {
        bail!("the fit did not converge: {}", shared.status.name());
    }
    Ok(())
}

fn observable_names(rec: &Recording) -> Vec<&'static str> {
    let mut names = vec!["Vdot", "Ppl"];
    if rec.volume.is_some() {
        names.push("volume");
    }
    names
}

/// The profiled positions among the fitted parameters: the shared ones (all by default).
fn profiled(list: Option<&str>, fit: &RecordingFit) -> Result<Vec<usize>> {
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

fn summary(fit: &RecordingFit, scenario: Scenario, file: &str) -> String {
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
        scenario.name(),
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
    s
}

fn breath_table(fit: &RecordingFit) -> String {
    let mut s = String::from(
        "  breath    onset (s)   ± SE (s)   duration   amplitude   ± SE     V_T (ml)  sigh\n",
    );
    for (i, b) in fit.breathing.breaths.iter().enumerate() {
        let _ = writeln!(
            s,
            "  {i:>6} {:>12.4} {:>10.2e} {:>10.4} {:>11.4} {:>9.2e} {:>10.3}  {}",
            b.onset,
            b.onset_se,
            b.duration,
            b.amplitude,
            b.amplitude_se,
            b.tidal_volume_ml,
            if b.sigh { "sigh" } else { "" }
        );
    }
    s
}

/// What `simulate --breathing` was given.
pub(super) struct SimulateInput<'a> {
    pub scenario: Scenario,
    pub params: ParamSet,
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

/// The pattern `simulate --breathing` asks for, covering the output grid.
fn pattern(input: &SimulateInput<'_>) -> Result<Pattern> {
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
    let p = recording::pattern(&source, w, phi, &input.params, span, input.seed);
    p.with_context(|| format!("breathing {}", input.source))
}

pub(super) fn simulate_breathing(input: SimulateInput<'_>) -> Result<()> {
    let p = pattern(&input)?;
    let sim = simulate_pattern(
        input.scenario,
        &input.params,
        &p,
        &input.grid,
        &input.solver,
    )
    .with_context(|| format!("scenario {}", input.scenario))?;
    if let Some(path) = input.csv {
        let dt = match input.grid[..] {
            [a, b, ..] => b - a,
            _ => 1.0,
        };
        write_atomic(path, series_csv(input.scenario, &sim, dt).as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    if let Some(path) = input.recording {
        let text = recording_csv(&sim, input.noise, input.seed)?;
        write_atomic(path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    if let Some(path) = input.breaths_out {
        let mut s = String::from("onset,amplitude\n");
        for (t, a) in p.onsets().iter().zip(p.amplitudes()) {
            let _ = writeln!(s, "{t},{a}");
        }
        write_atomic(path, s.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    let breaths = breath_summaries(&p, &sim);
    if input.json {
        let mut solver = super::common::stats_json(&sim.stats);
        super::common::set(&mut solver, "model_start", json!(sim.start));
        let v = json!({
            "scenario": input.scenario.name(),
            "frc_ml": sim.frc_ml,
            "waveform": p.waveform(),
            "inspiratory_fraction": p.phi(),
            "breaths": breaths,
            "solver": solver,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{} breathing {} ({} waveform, φ = {}): FRC {:.3} ml; {} breaths; {} steps",
            input.scenario.name(),
            input.source,
            p.waveform(),
            p.phi(),
            sim.frc_ml,
            p.breaths(),
            sim.stats.steps
        );
        println!("  breath   onset (s)  duration  amplitude   V_T (ml)  EELV (ml)");
        for b in &breaths {
            println!(
                "  {:>6} {:>11.4} {:>9.4} {:>10.4} {:>10.4} {:>10.4}",
                b["index"],
                b["onset"].as_f64().unwrap_or(f64::NAN),
                b["duration"].as_f64().unwrap_or(f64::NAN),
                b["amplitude"].as_f64().unwrap_or(f64::NAN),
                b["tidal_volume_ml"].as_f64().unwrap_or(f64::NAN),
                b["eelv_ml"].as_f64().unwrap_or(f64::NAN)
            );
        }
    }
    Ok(())
}

/// Per breath of the pattern inside the output grid: onset, duration, amplitude, V_T, EELV.
fn breath_summaries(p: &Pattern, sim: &PatternSimulation) -> Vec<Value> {
    let mut out = Vec::new();
    for (i, (w, a)) in p.onsets().windows(2).zip(p.amplitudes()).enumerate() {
        let &[w0, w1] = w else { continue };
        let va: Vec<f64> = (sim.t.iter().zip(&sim.outputs))
            .filter(|(t, _)| **t >= w0 && **t < w1)
            .map(|(_, o)| o.va)
            .collect();
        if va.len() < 3 || w0 < sim.t.first().copied().unwrap_or(0.0) {
            continue;
        }
        let (lo, hi) = va
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                (l.min(*v), h.max(*v))
            });
        out.push(json!({
            "index": i, "onset": w0, "duration": w1 - w0, "amplitude": a,
            "tidal_volume_ml": hi - lo, "eelv_ml": lo,
        }));
    }
    out
}

/// The full series, as `simulate --csv` writes it, with the volume relative to FRC.
fn series_csv(scenario: Scenario, sim: &PatternSimulation, dt: f64) -> String {
    let mut s = String::from(super::output::SERIES_HEADER);
    for ((t, y), o) in sim.t.iter().zip(&sim.states).zip(&sim.outputs) {
        let t = super::output::grid_time(*t, dt);
        super::output::series_row(&mut s, scenario, &t, y, o, sim.frc_ml);
    }
    s
}

/// A recording (`t,flow,ppl,volume`) with additive noise of `level` × max |series|.
fn recording_csv(sim: &PatternSimulation, level: f64, seed: u64) -> Result<String> {
    recording_text(&sim.t, &sim.states, &sim.outputs, sim.frc_ml, level, seed)
}

/// A recording's CSV (t, flow, ppl, volume relative to `frc`) of simulated states and outputs,
/// with additive noise of `level` × each series' max |value| from stream 2 of `seed`.
pub(super) fn recording_text(
    t: &[f64],
    states: &[[f64; 4]],
    outputs: &[neolung::models::lung::model::Algebraic<f64>],
    frc: f64,
    level: f64,
    seed: u64,
) -> Result<String> {
    let clean = neolung::fit::Observations {
        t: t.to_vec(),
        y: vec![
            states.iter().map(|y| y[0]).collect(),
            outputs.iter().map(|o| o.ppl).collect(),
            outputs.iter().map(|o| o.va - frc).collect(),
        ],
    };
    let noisy = neolung::fit::add_noise(
        &clean,
        level,
        neolung::fit::Noise::Additive,
        &mut neolung::fit::rng(seed, 2),
    )?;
    let mut s = String::from("t,flow,ppl,volume\n");
    for (i, t) in noisy.t.iter().enumerate() {
        let at = |k: usize| {
            noisy
                .y
                .get(k)
                .and_then(|v| v.get(i))
                .copied()
                .unwrap_or(f64::NAN)
        };
        let _ = writeln!(s, "{t},{},{},{}", at(0), at(1), at(2));
    }
    Ok(s)
}

/// `--sighs T1,T2`: times whose breath is a sigh.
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
