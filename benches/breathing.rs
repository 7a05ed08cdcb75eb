//! Fits of recordings breathing as infants do (linear-exponential waveform, periods of CV 15 %,
//! amplitudes of CV 10 %, a sigh a minute, a start mid-breath, 2 % noise): 10 and 30 s at
//! 100 Hz and 120 s at 200 Hz, every breath's onset and amplitude, φ and the five shared
//! mechanics fitted with the exact, banded Jacobian. Targets (the project's 2-core machine):
//! 30 s ≤ 3 s, 120 s ≤ 30 s in ≤ 1 GB. `cargo bench --bench breathing`.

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

criterion_group!(benches, bench_breathing);
criterion_main!(benches);
