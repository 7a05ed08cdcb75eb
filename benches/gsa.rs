//! Global sensitivity of the lung's breath-4 quantities, high-none, the 20 analysed parameters
//! on 0.5–1.5 × nominal: DGSM with N = 1024 (1024 dual solves; target ≤ 20 s) and Sobol' with
//! N = 1024 (22,528 forward solves; target ≤ 15 s), on the project's 2-core machine.

use criterion::{Criterion, criterion_group, criterion_main};
use neolung::gsa::{dgsm, sobol};
use neolung::models::lung::SensParam;
use neolung::models::lung::gsa::setup;
use neolung::models::lung::scenario::Scenario;
use neolung::models::lung::simulation::SimConfig;
use std::hint::black_box;

fn bench_gsa(c: &mut Criterion) {
    let wrt = SensParam::parse_list("all").expect("parameters");
    let (space, q) =
        setup(Scenario::HighNone, &wrt, (0.5, 1.5), &SimConfig::default()).expect("setup");
    let mut group = c.benchmark_group("gsa_high_none_20_params");
    group.sample_size(10);
    let d = dgsm::Options {
        samples: 1024,
        ..Default::default()
    };
    group.bench_function("dgsm_1024", |b| {
        b.iter(|| dgsm::analyse(&q, &space, black_box(&d), &|_| {}).expect("dgsm"))
    });
    let s = sobol::Options {
        samples: 1024,
        ..Default::default()
    };
    group.bench_function("sobol_1024", |b| {
        b.iter(|| sobol::analyse(&q, &space, black_box(&s), &|_| {}).expect("sobol"))
    });
    group.finish();
}

criterion_group!(benches, bench_gsa);
criterion_main!(benches);
