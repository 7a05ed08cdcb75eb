//! The other models (`foster`, `taa`) through the engine, at the default tolerances: a 5-breath
//! simulation of one scenario each (its static balance, solve and breath quantities), exact Ŝ of
//! every analysed parameter of non-zero value on the analysis window (more than 21: banded dual
//! solves), a pseudo-data fit with its profiles, and a Morris screening over the authors' box.

use criterion::{Criterion, criterion_group, criterion_main};
use neolung::fit::Noise;
use neolung::fit::profile::ProfileOptions;
use neolung::gsa::{Plan, morris};
use neolung::models::analysis;
use neolung::models::catalogue::{Catalogued, simulate};
use neolung::models::fitting::{self, FitData, FitOptions};
use neolung::models::foster::Foster;
use neolung::models::taa::Taa;
use neolung::ode::Options;
use neolung::sens::Method;
use std::hint::black_box;

fn bench_simulate(c: &mut Criterion) {
    let opts = Options::default();
    let mut group = c.benchmark_group("models_simulate_5_breaths");
    let foster = Foster::scenario("deficient-cpap4").expect("foster");
    group.bench_function("foster_deficient-cpap4", |b| {
        b.iter(|| simulate(black_box(&foster), 5.0, 0.01, &opts).expect("solve"))
    });
    let taa = Taa::scenario("preterm").expect("taa");
    group.bench_function("taa_preterm", |b| {
        b.iter(|| simulate(black_box(&taa), 5.0, 0.01, &opts).expect("solve"))
    });
    group.finish();
}

/// The analysed parameters of non-zero value (Ŝ scales by the value: a zero one has none).
fn nonzero<M: Catalogued<N>, const N: usize>(model: &M) -> Vec<usize> {
    let values = model.parameter_values();
    (M::table().analysed().into_iter())
        .filter(|&i| values.get(i).is_some_and(|&v| v != 0.0))
        .collect()
}

fn bench_sensitivities(c: &mut Criterion) {
    let opts = Options::default();
    let mut group = c.benchmark_group("models_sensitivities_all_nonzero");
    group.sample_size(20);
    let foster = Foster::scenario("deficient-cpap4").expect("foster");
    let fp = nonzero(&foster);
    group.bench_function(format!("foster_{}", fp.len()), |b| {
        b.iter(|| analysis::sensitivities(black_box(&foster), &fp, &Method::Ad, &opts).expect("Ŝ"))
    });
    let taa = Taa::scenario("preterm").expect("taa");
    let tp = nonzero(&taa);
    group.bench_function(format!("taa_{}", tp.len()), |b| {
        b.iter(|| analysis::sensitivities(black_box(&taa), &tp, &Method::Ad, &opts).expect("Ŝ"))
    });
    group.finish();
}

fn bench_fit(c: &mut Criterion) {
    let mut group = c.benchmark_group("models_fit");
    group.sample_size(10);
    let taa = Taa::scenario("baseline").expect("taa");
    let p = Taa::table()
        .parse_list("Amus,mrc,Pfrac")
        .expect("parameters");
    let data = FitData::Pseudo {
        level: 0.01,
        noise: Noise::Additive,
    };
    let opts = FitOptions::default().perturbed(3);
    let fit = || fitting::fit(&taa, &p, &data, &opts);
    group.bench_function("taa_baseline_3_params", |b| b.iter(|| fit().expect("fit")));
    let fitted = fit().expect("fit");
    let popts = ProfileOptions::default();
    group.bench_function("taa_baseline_3_profiles", |b| {
        b.iter(|| fitting::profile(&taa, black_box(&fitted), &[], &popts).expect("profiles"))
    });
    group.finish();
}

fn bench_screen(c: &mut Criterion) {
    let taa = Taa::scenario("baseline").expect("taa");
    let bounds: Vec<(String, f64, f64)> = (taa.default_box().into_iter())
        .map(|(n, lo, hi)| (n.to_string(), lo, hi))
        .collect();
    let mut plan = Plan::default();
    plan.morris = Some({
        let mut o = morris::Options::default();
        o.trajectories = 10;
        o.levels = 60;
        o
    });
    let mut group = c.benchmark_group("models_screen");
    group.sample_size(10);
    group.bench_function("taa_baseline_morris_290_runs", |b| {
        b.iter(|| {
            analysis::screen(&taa, &bounds, &plan, &Options::default(), &|_| {}).expect("screen")
        })
    });
    group.finish();
}

criterion_group!(
    benches,
    bench_simulate,
    bench_sensitivities,
    bench_fit,
    bench_screen
);
criterion_main!(benches);
