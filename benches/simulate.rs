//! One 5-breath solve at rtol = atol = 1e-8 for every scenario (the integrator alone: the FRC
//! solve and the output evaluation are outside the timed region).

use criterion::{Criterion, criterion_group, criterion_main};
use neolung::model::{ParametricModel, System, solve_recorded};
use neolung::models::analysis;
use neolung::models::lung::model::ModelParams;
use neolung::models::lung::params::{MU_EST, ParamId};
use neolung::models::lung::scenario::Scenario;
use neolung::models::lung::simulation::{InitialPel, SimConfig};
use neolung::models::lung::{LungModel, SensParam};
use neolung::ode::{self, Options};
use neolung::scalar::{DenseDual, Scalar};
use neolung::sens::Method;
use neolung::sens::ad;
use neolung::sens::fd::FdOptions;
use num_dual::DualSVec64;
use std::hint::black_box;

fn bench_simulate(c: &mut Criterion) {
    let grid = SimConfig::default().grid().expect("default grid");
    let opts = Options::default();
    let mut group = c.benchmark_group("simulate_5_breaths_1e-8");
    for s in Scenario::ALL {
        let m = LungModel::resolve(s, &s.params(), InitialPel::Published).expect("model");
        let sys = System::new(&m, m.constants(&m.parameter_values()).expect("constants"));
        let y0 = m.initial_state(sys.constants());
        group.bench_function(s.name(), |b| {
            b.iter(|| ode::solve(black_box(&sys), 0.0, black_box(y0), &grid, &opts).expect("solve"))
        });
    }
    group.finish();
}

fn bench_rhs(c: &mut Criterion) {
    let s = Scenario::HighGrunt;
    let p = ModelParams::from_set(&s.params());
    let y = [7.0, 1.2, 1.5, 0.2];
    let mut group = c.benchmark_group("rhs");
    group.bench_function("f64", |b| {
        b.iter(|| {
            neolung::models::lung::model::evaluate(black_box(&p), 0.3, black_box(&y)).expect("rhs")
        })
    });
    let m = LungModel::resolve(s, &s.params(), InitialPel::Published).expect("model");
    let sys = System::new(&m, m.constants(&m.parameter_values()).expect("constants"));
    group.bench_function("jacobian_dual4", |b| {
        b.iter(|| {
            neolung::ode::OdeSystem::jacobian(black_box(&sys), 0.3, black_box(&y), ode::Side::Auto)
                .expect("jac")
        })
    });
    let pd = p.lift::<DualSVec64<20>>();
    let yd = y.map(|v| DualSVec64::<20>::from_parts(v, &[0.5; 20]));
    group.bench_function("dual20", |b| {
        b.iter(|| {
            neolung::models::lung::model::evaluate(black_box(&pd), 0.3, black_box(&yd))
                .expect("rhs")
        })
    });
    // The same in neolung's dense dual number (derivative parts always stored, inlined).
    let pd = p.lift::<DenseDual<20>>();
    let yd = y.map(|v| DenseDual::<20>::from_parts(v, &[0.5; 20]));
    group.bench_function("dense20", |b| {
        b.iter(|| {
            neolung::models::lung::model::evaluate(black_box(&pd), 0.3, black_box(&yd))
                .expect("rhs")
        })
    });
    // What a stage of the 20-direction sensitivity solve evaluates: 4 state + 20 parameter
    // directions, the right-hand side alone.
    let pw = p.lift::<DenseDual<24>>();
    let yw: [DenseDual<24>; 4] = std::array::from_fn(|i| {
        let mut v = DenseDual::<24>::from_parts(y[i], &[0.5; 24]);
        v.eps[i] = 1.0;
        v
    });
    group.bench_function("wide24", |b| {
        b.iter(|| {
            neolung::models::lung::model::rhs_on(black_box(&pw), 0.3, black_box(&yw), None)
                .expect("rhs")
        })
    });
    group.finish();
}

/// The exact Jacobian of μ_est on the 400 analysis points (low-grunt, the slowest scenario): a
/// direct dual solve, against a recorded real solve plus the replay of its steps in dual numbers
/// (what a fit does).
fn bench_sensitivities(c: &mut Criterion) {
    let s = Scenario::LowGrunt;
    let m = LungModel::resolve(s, &s.params(), InitialPel::Published).expect("model");
    let p = m.parameter_values();
    let mut opts = Options::default();
    opts.sens_error_control = false;
    let times: Vec<f64> = (200..400).map(|i| 0.01 * i as f64).collect();
    let wrt = ParamId::indices(&MU_EST);
    let mut group = c.benchmark_group("sensitivities_mu_est_low_grunt");
    group.bench_function("direct_dual6", |b| {
        b.iter(|| ad::sensitivities_at(&m, black_box(&p), &wrt, &times, &opts).expect("sens"))
    });
    group.bench_function("real_recorded", |b| {
        b.iter(|| solve_recorded(&m, black_box(&p), &times, &opts).expect("solve"))
    });
    let (_, traj) = solve_recorded(&m, &p, &times, &opts).expect("solve");
    group.bench_function("replay_dual6", |b| {
        b.iter(|| ad::sensitivities_along(&m, black_box(&p), &traj, &wrt, &opts).expect("replay"))
    });
    group.finish();
}

/// Issue #15's case: the 20 analysed parameters of every scenario, exact (one dual solve,
/// sensitivity error control on) against the paper's forward differences (21 real solves), as
/// `neolung sensitivity --scenario S --params all` computes them: on the grid up to the end of
/// the analysis window (4 s). `sensitivities_20_params_5_breaths` solves the whole 5-breath grid
/// (the window's values are the same, bit for bit).
fn bench_sensitivities_20(c: &mut Criterion) {
    let cfg = SimConfig::default();
    let wrt = SensParam::parse_list("all").expect("params");
    let idx = SensParam::indices(&wrt);
    let mut group = c.benchmark_group("sensitivities_20_params");
    for s in Scenario::ALL {
        for method in [Method::Ad, Method::Fd(FdOptions::default())] {
            group.bench_function(format!("{}/{}", s.name(), method.name()), |b| {
                b.iter(|| {
                    let m = LungModel::resolve(s, black_box(&s.params()), InitialPel::Published)
                        .expect("model");
                    analysis::sensitivities(&m, &idx, &method, &cfg.solver).expect("sensitivities")
                })
            });
        }
    }
    group.finish();
    let grid = cfg.grid().expect("default grid");
    let mut group = c.benchmark_group("sensitivities_20_params_5_breaths");
    for s in Scenario::ALL {
        let m = LungModel::resolve(s, &s.params(), cfg.initial_pel).expect("model");
        group.bench_function(format!("{}/ad", s.name()), |b| {
            b.iter(|| {
                Method::Ad
                    .sensitivities(&m, &idx, black_box(&grid), &cfg.solver)
                    .expect("sensitivities")
            })
        });
    }
    group.finish();
}

criterion_group!(
    benches,
    bench_simulate,
    bench_rhs,
    bench_sensitivities,
    bench_sensitivities_20
);
criterion_main!(benches);
