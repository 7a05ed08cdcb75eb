//! Artefacts in a recording: a stretch excluded from the residuals (the model runs through it,
//! breathing filled-in breaths), and a robust loss that keeps an unmarked artefact from pulling
//! the fit. Recordings made with a known truth, 2 % noise.

use neolung::breathing::Waveform;
use neolung::breathing::generate::{Variability, variable};
use neolung::data::Recording;
use neolung::fit::lm::Loss;
use neolung::model::{ParametricModel, solve};
use neolung::models::lung::LungModel;
use neolung::models::lung::params::{ParamId, ParamSet, SHARED};
use neolung::models::lung::scenario::Scenario;
use neolung::models::lung::simulation::InitialPel;
use neolung::models::recording::{
    BreathingOptions, RecordingFit, Source, fit_recording, synthesize,
};
use neolung::ode::Options;

const NOISE: f64 = 0.02;

fn lung(p: &ParamSet) -> LungModel {
    LungModel::resolve(Scenario::LowNone, p, InitialPel::Published).unwrap()
}

fn truth() -> ParamSet {
    let mut p = Scenario::LowNone.params();
    p.set(ParamId::gamma, 0.9 * p.get(ParamId::gamma)).unwrap();
    p
}

/// A 24-s recording of variable breathing, the truth's.
fn recording(seed: u64) -> Recording {
    let v = Variability::default();
    let pattern = variable(
        Waveform::Sine,
        0.4,
        (-0.37, 24.5),
        &v,
        &mut neolung::fit::rng(seed, 0),
    )
    .unwrap();
    synthesize(
        &lung(&truth()),
        &pattern,
        (0.0, 24.0),
        0.01,
        NOISE,
        &["flow", "ppl", "volume"],
        seed,
    )
    .unwrap()
}

/// Each shared estimate's z-score against the truth.
fn z_scores<Mo>(fit: &RecordingFit<Mo>) -> Vec<(String, f64)> {
    let truth = truth();
    (fit.shared_result().params.iter())
        .map(|p| {
            let t = truth.get(ParamId::from_name(&p.name).unwrap());
            (p.name.clone(), (p.estimate - t) / p.std_error)
        })
        .collect()
}

/// The residual SD (relative to each signal's max |data|, as the fit's σ̂) of the samples
/// outside `(a, b)`, at the fit's estimate.
fn residual_sd_outside<Mo: ParametricModel<N>, const N: usize>(
    fit: &RecordingFit<Mo>,
    (a, b): (f64, f64),
) -> f64 {
    let mut p = fit.model.parameter_values();
    for (&i, e) in fit.spec.fitted.iter().zip(&fit.result.params) {
        p[i] = e.estimate;
    }
    let mut opts = Options::default();
    opts.sens_error_control = false;
    let t = &fit.observations.t;
    let sol = solve(&fit.model, &p, t, &opts).unwrap();
    let (mut sum, mut n) = (0.0, 0usize);
    for (model, data) in sol.observables.iter().zip(&fit.observations.y) {
        let scale = data.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for ((ti, m), d) in t.iter().zip(model).zip(data) {
            if *ti < a || *ti >= b {
                sum += ((m - d) / scale).powi(2);
                n += 1;
            }
        }
    }
    (sum / n as f64).sqrt()
}

/// A movement artefact over every signal (a 6-Hz oscillation of half the flow's range and a
/// shift of P_pl and the volume), excluded: the shared estimates within 3 SE of the truth, the
/// residual SD outside it within 10 % of the noise, the breaths wholly inside it held.
#[test]
fn an_excluded_artefact_leaves_the_fit_true() {
    let mut rec = recording(31);
    let stretch = (9.2, 11.1);
    let flow_max = rec.vdot.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for (i, &t) in rec.t.clone().iter().enumerate() {
        if t >= stretch.0 && t < stretch.1 {
            rec.vdot[i] += 0.5 * flow_max * (2.0 * std::f64::consts::PI * 6.0 * t).sin();
            for s in &mut rec.signals {
                s.values[i] += 2.0;
            }
        }
    }
    let mut opts =
        BreathingOptions::new(Source::detect(), Waveform::Sine, ParamId::indices(&SHARED));
    opts.exclude = vec![stretch];
    let fit = fit_recording(&lung(&Scenario::LowNone.params()), &rec, &opts).unwrap();
    assert!(fit.result.converged, "{:?}", fit.result.status);
    for (name, z) in z_scores(&fit) {
        assert!(z.abs() < 3.0, "{name}: z = {z}");
    }
    let sd = residual_sd_outside(&fit, stretch);
    assert!((sd - NOISE).abs() < 0.1 * NOISE, "residual SD {sd}");
    let held: Vec<_> = fit
        .breathing
        .breaths
        .iter()
        .filter(|b| b.excluded)
        .collect();
    assert!(held.iter().all(|b| b.amplitude_se.is_nan()));
    assert!(
        held.iter()
            .all(|b| b.onset + 0.5 * b.duration > stretch.0
                && b.onset + 0.5 * b.duration < stretch.1)
    );
    // Not excluded, the artefact's crossings are breaths and pull the fit away.
    let mut plain = opts.clone();
    plain.exclude.clear();
    let pulled = fit_recording(&lung(&Scenario::LowNone.params()), &rec, &plain).unwrap();
    assert!(
        residual_sd_outside(&pulled, stretch) > 1.1 * NOISE
            || z_scores(&pulled).iter().any(|(_, z)| z.abs() > 3.0)
    );
}

/// An unmarked artefact in P_pl alone (a 1.5-s swallow, +40 % of its range): least squares is
/// pulled, each robust loss is not (shared estimates within 3 SE, the residual SD outside it
/// within 10 % of the noise).
#[test]
fn a_robust_loss_is_not_pulled_by_an_artefact() {
    let mut rec = recording(32);
    let stretch = (12.3, 13.8);
    let ppl = rec.signals.iter_mut().find(|s| s.name == "ppl").unwrap();
    let range = ppl.values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for (v, &t) in ppl.values.iter_mut().zip(&rec.t) {
        if t >= stretch.0 && t < stretch.1 {
            *v += 0.4 * range;
        }
    }
    let lung0 = lung(&Scenario::LowNone.params());
    let mut opts =
        BreathingOptions::new(Source::detect(), Waveform::Sine, ParamId::indices(&SHARED));
    let plain = fit_recording(&lung0, &rec, &opts).unwrap();
    let worst = |f: &RecordingFit<_>| z_scores(f).iter().map(|(_, z)| z.abs()).fold(0.0, f64::max);
    assert!(
        worst(&plain) > 3.0,
        "least squares is pulled: {:?}",
        z_scores(&plain)
    );
    for loss in [Loss::Huber, Loss::SoftL1, Loss::Cauchy] {
        opts.loss = loss;
        let fit = fit_recording(&lung0, &rec, &opts).unwrap();
        assert!(fit.result.converged, "{loss:?}: {:?}", fit.result.status);
        for (name, z) in z_scores(&fit) {
            assert!(z.abs() < 3.0, "{loss:?} {name}: z = {z}");
        }
        let sd = residual_sd_outside(&fit, stretch);
        assert!(
            (sd - NOISE).abs() < 0.1 * NOISE,
            "{loss:?}: residual SD {sd}"
        );
    }
}

/// Exclusions that cannot be: reversed, overlapping, outside the recording, everything.
#[test]
fn bad_exclusions_are_refused() {
    let rec = recording(33);
    let lung0 = lung(&Scenario::LowNone.params());
    let cases: [(Vec<(f64, f64)>, &str); 4] = [
        (vec![(5.0, 4.0)], "two increasing times"),
        (vec![(4.0, 6.0), (5.0, 7.0)], "overlaps"),
        (vec![(20.0, 30.0)], "outside the recording"),
        (vec![(0.0, 12.0), (12.0, 23.99)], "whole recording"),
    ];
    for (exclude, what) in cases {
        let mut opts =
            BreathingOptions::new(Source::detect(), Waveform::Sine, ParamId::indices(&SHARED));
        opts.exclude = exclude;
        let e = fit_recording(&lung0, &rec, &opts).unwrap_err().to_string();
        assert!(e.contains(what), "{e}");
    }
}

/// A problem file's `exclude` leaves its stretch out of that condition's residuals, as
/// `fit --exclude` does: the joint fit of the example's two conditions with a stretch of one
/// excluded has that many fewer samples; entries of other than two numbers are refused.
#[test]
fn a_problem_files_exclude_leaves_the_stretch_out() {
    use neolung::models::problem::{AnyProblem, ProblemOptions};
    let dir = tempfile::tempdir().unwrap();
    let examples = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/problem");
    for f in ["none.csv", "cpap.csv"] {
        std::fs::copy(examples.join(f), dir.path().join(f)).unwrap();
    }
    let text = std::fs::read_to_string(examples.join("two-conditions.toml")).unwrap();
    let write = |extra: &str| {
        let path = dir.path().join("p.toml");
        let body = text.replacen("window = [2, 4]", &format!("window = [2, 4]\n{extra}"), 1);
        std::fs::write(&path, body).unwrap();
        AnyProblem::read(&path)
    };
    let whole = write("").unwrap().fit(&ProblemOptions::default()).unwrap();
    let cut = write("exclude = [[2.5, 2.8]]")
        .unwrap()
        .fit(&ProblemOptions::default())
        .unwrap();
    let samples = |f: &neolung::models::problem::ProblemFit| f.conditions[0].fit.samples;
    assert_eq!(samples(&whole) - samples(&cut), 30);
    assert!(cut.result.converged);
    let e = write("exclude = [[2.5, 2.8, 3.0]]")
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(e.contains("two numbers"), "{e}");
}
