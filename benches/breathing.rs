//! Fits of recordings breathing as infants do (linear-exponential waveform, periods of CV 15 %,
//! amplitudes of CV 10 %, a sigh a minute, a start mid-breath, 2 % noise): 10 and 30 s at
//! 100 Hz and 120 s at 200 Hz, every breath's onset and amplitude, φ and the five shared
//! mechanics fitted with the exact, banded Jacobian. Targets (the project's 2-core machine):
//! 30 s ≤ 3 s, 120 s ≤ 30 s in ≤ 1 GB. `cargo bench --bench breathing`.
//!
//! Then recordings as a NICU has them, at 200 Hz: periodic breathing (a 4–8-s pause every
//! 30 s), a drifting volume, 1 to 10 minutes. Their cost and memory must grow linearly with the
//! length, and 10 minutes must fit in ≤ 60 s and ≤ 1 GB. Before criterion times them, each is
//! fitted once with the process's peak resident memory reset (Linux), and its wall time and
//! peak memory are printed.

use criterion::{Criterion, SamplingMode, criterion_group, criterion_main};
use neolung::breathing::Waveform;
use neolung::breathing::generate::{Variability, variable};
use neolung::data::Recording;
use neolung::models::catalogue::Catalogued;
use neolung::models::lung::LungModel;
use neolung::models::lung::scenario::Scenario;
use neolung::models::recording::{BreathingOptions, Source, fit_recording, synthesize};
use std::hint::black_box;

/// A recording of `seconds` s sampled every `dt` s.
fn recording(seconds: f64, dt: f64) -> Recording {
    let v = Variability {
        sighs_at: (0..)
            .map(|k| 20.0 + 60.0 * k as f64)
            .take_while(|&t| t < seconds)
            .collect(),
        ..Variability::default()
    };
    let w = Waveform::LinearExponential;
    let pattern = variable(
        w,
        0.4,
        (-0.43, seconds + 1.0),
        &v,
        &mut neolung::fit::rng(7, 0),
    )
    .expect("pattern");
    let signals = ["flow", "ppl", "volume"];
    synthesize(&lung(), &pattern, (0.0, seconds), dt, 0.02, &signals, 11).expect("recording")
}

/// The lung of low-none, at its published P_el(0).
fn lung() -> LungModel {
    let s = Scenario::LowNone;
    LungModel::condition(s.name(), s.params().values().to_vec(), None).expect("scenario")
}

fn bench_breathing(c: &mut Criterion) {
    let shared =
        neolung::models::lung::params::ParamId::indices(&neolung::models::lung::params::SHARED);
    let opts = BreathingOptions::new(Source::detect(), Waveform::LinearExponential, shared);
    let mut group = c.benchmark_group("fit_recording");
    group.sampling_mode(SamplingMode::Flat);
    group.sample_size(10);
    for (seconds, dt) in [(10.0, 0.01), (30.0, 0.01), (120.0, 0.005)] {
        let rec = recording(seconds, dt);
        let name = format!("{seconds}s_{}Hz", (1.0 / dt).round());
        group.bench_function(name, |b| {
            b.iter(|| fit_recording(&lung(), black_box(&rec), &opts).expect("fit"))
        });
    }
    group.finish();
}

/// `seconds` of periodic breathing at 200 Hz: a pause of 4 to 8 s every 30 s, a sigh a
/// minute, 2 % noise, the volume drifting by 0.5 ml/min from an offset of 1 ml.
fn nicu_recording(seconds: f64) -> Recording {
    let v = Variability {
        sighs_at: (0..)
            .map(|k| 50.0 + 60.0 * k as f64)
            .take_while(|&t| t < seconds)
            .collect(),
        pauses: (0..)
            .map(|k| (20.0 + 30.0 * k as f64, 4.0 + (k % 5) as f64))
            .take_while(|&(t, _)| t < seconds - 10.0)
            .collect(),
        ..Variability::default()
    };
    let w = Waveform::Sine;
    let pattern = variable(
        w,
        0.4,
        (-0.43, seconds + 1.0),
        &v,
        &mut neolung::fit::rng(9, 0),
    )
    .expect("pattern");
    let signals = ["flow", "ppl", "volume"];
    let mut rec = synthesize(&lung(), &pattern, (0.0, seconds), 0.005, 0.02, &signals, 13)
        .expect("recording");
    let t = rec.t.clone();
    if let Some(volume) = rec.signals.iter_mut().find(|s| s.name == "volume") {
        for (v, t) in volume.values.iter_mut().zip(&t) {
            *v += 1.0 + 0.5 / 60.0 * t;
        }
    }
    rec
}

fn bench_nicu(c: &mut Criterion) {
    let shared =
        neolung::models::lung::params::ParamId::indices(&neolung::models::lung::params::SHARED);
    let opts = BreathingOptions::new(Source::detect(), Waveform::Sine, shared);
    let lengths = [60.0, 120.0, 240.0, 600.0];
    let recordings: Vec<Recording> = lengths.iter().map(|&s| nicu_recording(s)).collect();
    println!("length (s) | breaths | fitted columns | wall (s) | peak resident memory (MB)");
    for (seconds, rec) in lengths.iter().zip(&recordings) {
        let reset = neolung::memory::reset_peak();
        let start = std::time::Instant::now();
        let fit = fit_recording(&lung(), rec, &opts).expect("fit");
        let wall = start.elapsed().as_secs_f64();
        let peak = neolung::memory::peak_resident_bytes().filter(|_| reset);
        let peak = peak.map_or("?".to_string(), |b| format!("{:.0}", b as f64 / 1e6));
        let (breaths, columns) = (fit.breathing.breaths.len(), fit.result.params.len());
        println!("{seconds} | {breaths} | {columns} | {wall:.2} | {peak}");
    }
    let mut group = c.benchmark_group("fit_nicu_recording");
    group.sampling_mode(SamplingMode::Flat);
    group.sample_size(10);
    for (seconds, rec) in lengths.iter().zip(&recordings) {
        group.bench_function(format!("{seconds}s_200Hz"), |b| {
            b.iter(|| fit_recording(&lung(), black_box(rec), &opts).expect("fit"))
        });
    }
    group.finish();
}

criterion_group!(benches, bench_breathing, bench_nicu);
criterion_main!(benches);
