//! Global sensitivity of the lung's breath-4 quantities, high-none, the 20 analysed parameters
//! on 0.5–1.5 × nominal: DGSM with N = 1024 (1024 dual solves; target ≤ 20 s) and Sobol' with
//! N = 1024 (22,528 forward solves; target ≤ 15 s), on the project's 2-core machine.

use criterion::{Criterion, criterion_group, criterion_main};
use neolung::gsa::{dgsm, sobol};
use neolung::models::catalogue::Catalogued;
use neolung::models::lung::LungModel;
use neolung::models::screening::{self, BoxChoice, screening_box};
use std::hint::black_box;

fn bench_gsa(c: &mut Criterion) {
    // The lung's own box: the 20 analysed parameters on 0.5–1.5 × their values.
    let m = LungModel::scenario("high-none").expect("scenario");
    let bounds = screening_box(&m, &BoxChoice::Own, None).expect("box");
    let space = screening::space(&bounds).expect("space");
    let names: Vec<&str> = bounds.iter().map(|b| b.0.as_str()).collect();
    let q = m
        .screening(&names, &Default::default())
        .expect("quantities");
    let mut group = c.benchmark_group("gsa_high_none_20_params");
    group.sample_size(10);
    let mut d = dgsm::Options::default();
    d.samples = 1024;
    group.bench_function("dgsm_1024", |b| {
        b.iter(|| dgsm::analyse(&q, &space, black_box(&d), &|_| {}).expect("dgsm"))
    });
    let mut s = sobol::Options::default();
    s.samples = 1024;
    group.bench_function("sobol_1024", |b| {
        b.iter(|| sobol::analyse(&q, &space, black_box(&s), &|_| {}).expect("sobol"))
    });
    group.finish();
}

criterion_group!(benches, bench_gsa);
criterion_main!(benches);
