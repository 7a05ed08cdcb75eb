//! One fit of μ_est to 2 % pseudo-data (low-none, a fixed seed and start), with the exact and
//! with the finite-difference Jacobian; and the profile likelihoods of all six parameters of that
//! fit, both sides (the target: ≤ 2 s on the project's 2-core machine).

use criterion::{Criterion, criterion_group, criterion_main};
use neolung::fit::{FitSpec, JacobianKind, Noise, fit, rng};
use neolung::models::catalogue::Catalogued;
use neolung::models::fitting::pseudo_data;
use neolung::models::lung::LungModel;
use neolung::models::lung::params::{MU_EST, ParamId};
use neolung::models::lung::scenario::Scenario;
use std::hint::black_box;

fn bench_fit(c: &mut Criterion) {
    let s = Scenario::LowNone;
    let m = LungModel::scenario(s.name()).expect("model");
    let data = pseudo_data(&m, 0.02, Noise::Additive, &mut rng(2019, 0)).expect("pseudo-data");
    let factors = [1.3, 0.7, 1.4, 0.6, 1.2, 0.8];
    let mut group = c.benchmark_group("fit_low_none_2pct");
    group.sample_size(20);
    for kind in [JacobianKind::Ad, JacobianKind::Fd] {
        let mut spec = FitSpec::new(&m, &ParamId::indices(&MU_EST), kind);
        spec.start = spec.truth.iter().zip(factors).map(|(v, f)| v * f).collect();
        spec.set_bounds_from_start();
        group.bench_function(kind.name(), |b| {
            b.iter(|| fit(&m, black_box(&spec), &data).expect("fit"))
        });
    }
    group.finish();
}

fn bench_profile(c: &mut Criterion) {
    use neolung::fit::profile::{ProfileOptions, profile};
    let s = Scenario::LowNone;
    let m = LungModel::scenario(s.name()).expect("model");
    let data = pseudo_data(&m, 0.02, Noise::Additive, &mut rng(2019, 0)).expect("pseudo-data");
    let spec = FitSpec::new(&m, &ParamId::indices(&MU_EST), JacobianKind::Ad);
    let r = fit(&m, &spec, &data).expect("fit");
    let all: Vec<usize> = (0..MU_EST.len()).collect();
    let mut group = c.benchmark_group("profile_low_none_2pct");
    group.sample_size(10);
    group.bench_function("six_parameters", |b| {
        b.iter(|| {
            profile(
                &m,
                &spec,
                &data,
                black_box(&r),
                &all,
                &ProfileOptions::default(),
            )
        })
    });
    group.finish();
}

criterion_group!(benches, bench_fit, bench_profile);
criterion_main!(benches);
