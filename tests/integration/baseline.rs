//! A drifting volume: a recorded volume with an offset and a drift (a volume integrated from a
//! flow with an offset), fitted with its baseline, regularly and breath by breath, for the
//! lung and foster. The baseline's estimates are checked against the truth and against the
//! least-squares condition they must meet (the offset and drift of the volume's misfit at the
//! fitted mechanics, by linear regression).

use neolung::breathing::Waveform;
use neolung::breathing::generate::{Variability, variable};
use neolung::data::Recording;
use neolung::fit::baseline::Baseline;
use neolung::fit::{FitResult, Noise, Observations};
use neolung::model::{ParametricModel, solve};
use neolung::models::catalogue::Catalogued;
use neolung::models::fitting::{FitData, FitOptions, fit, fitted_list};
use neolung::models::foster::Foster;
use neolung::models::lung::LungModel;
use neolung::models::lung::params::{ParamId, SHARED};
use neolung::models::recording::{BreathingOptions, Source, fit_recording, synthesize};
use neolung::ode::Options;

/// The volume's offset at the first fitted sample (ml) and its drift (ml/s).
const OFFSET: f64 = -2.5;
const DRIFT: f64 = 0.8;

/// `rec` with `offset + drift·t` added to its volume.
fn drifting(mut rec: Recording, offset: f64, drift: f64) -> Recording {
    let t = rec.t.clone();
    let volume = rec.signals.iter_mut().find(|s| s.name == "volume").unwrap();
    for (v, t) in volume.values.iter_mut().zip(&t) {
        *v += offset + drift * t;
    }
    rec
}

fn param<'a>(r: &'a FitResult, name: &str) -> &'a neolung::fit::FittedParam {
    r.params.iter().find(|p| p.name == name).unwrap()
}

/// The offset at `t0` and drift of a line fitted by least squares to `(t, e)`.
fn regression(t: &[f64], e: &[f64], t0: f64) -> (f64, f64) {
    let n = t.len() as f64;
    let tm = t.iter().sum::<f64>() / n;
    let em = e.iter().sum::<f64>() / n;
    let sxy: f64 = t.iter().zip(e).map(|(t, e)| (t - tm) * (e - em)).sum();
    let sxx: f64 = t.iter().map(|t| (t - tm) * (t - tm)).sum();
    let slope = sxy / sxx;
    (em + slope * (t0 - tm), slope)
}

/// The volume's misfit, data − model, at the fitted values `result` of `model`'s parameters
/// `fitted` (positions), `volume` its position among the observables.
fn misfit<Mo: ParametricModel<N>, const N: usize>(
    model: &Mo,
    fitted: &[usize],
    result: &FitResult,
    data: &Observations,
    volume: usize,
    integrator: &Options,
) -> Vec<f64> {
    let mut p = model.parameter_values();
    for (&i, q) in fitted.iter().zip(&result.params) {
        p[i] = q.estimate;
    }
    let sol = solve(model, &p, &data.t, integrator).unwrap();
    (data.y[volume].iter().zip(&sol.observables[volume]))
        .map(|(d, m)| d - m)
        .collect()
}

/// A regular lung recording (flow, P_pl, volume; 1 % noise), drifting.
fn lung_recording() -> Recording {
    let m = LungModel::scenario("low-none")
        .unwrap()
        .observing(&[0, 1, 2])
        .unwrap();
    let times: Vec<f64> = (0..=500).map(|i| 0.01 * i as f64).collect();
    let clean = neolung::fit::clean_data(&m, &times, (0.0, 5.0), &Options::default()).unwrap();
    let mut rng = neolung::fit::rng(5, 0);
    let noisy = neolung::fit::add_noise(&clean, 0.01, Noise::Additive, &mut rng).unwrap();
    let mut csv = String::from("t,flow,ppl,volume\n");
    for (i, t) in noisy.t.iter().enumerate() {
        let (f, p, v) = (noisy.y[0][i], noisy.y[1][i], noisy.y[2][i]);
        csv += &format!("{t},{f},{p},{}\n", v + OFFSET + DRIFT * (t - 2.0));
    }
    Recording::parse("lung.csv", &csv).unwrap()
}

/// A recording of t, flow, P_pl and volume as a CSV file holds it.
fn csv_of(rec: &Recording) -> String {
    let (ppl, volume) = (rec.signal("ppl").unwrap(), rec.signal("volume").unwrap());
    let mut csv = String::from("t,flow,ppl,volume\n");
    for (i, t) in rec.t.iter().enumerate() {
        csv += &format!("{t},{},{},{}\n", rec.vdot[i], ppl[i], volume[i]);
    }
    csv
}

fn regular_fit(baseline: Baseline) -> (neolung::models::fitting::Fitted, Vec<usize>) {
    let m = LungModel::scenario("low-none").unwrap();
    let fitted = fitted_list::<LungModel, 4>("gamma,k,Rum,Amus,dw").unwrap();
    let rec = lung_recording();
    let data = FitData::recorded(&m, &rec, "lung.csv", 1, None).unwrap();
    let mut opts = FitOptions::default().perturbed(3);
    opts.volume_baseline = baseline;
    (fit(&m, &fitted, &data, &opts).unwrap(), fitted)
}

#[test]
fn a_regular_fit_recovers_the_offset_and_drift_and_meets_the_normal_equations() {
    let (f, fitted) = regular_fit(Baseline::Linear);
    let r = &f.result;
    assert!(r.converged, "{:?}", r.status);
    let names: Vec<&str> = r.params.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names[5..], ["volume_offset", "volume_drift"]);
    let values = LungModel::scenario("low-none").unwrap().parameter_values();
    for (p, &i) in r.params.iter().zip(&fitted) {
        let z = (p.estimate - values[i]) / p.std_error;
        assert!(z.abs() < 3.0, "{}: z = {z}", p.name);
    }
    let (offset, drift) = (param(r, "volume_offset"), param(r, "volume_drift"));
    assert!(
        ((offset.estimate - OFFSET) / offset.std_error).abs() < 3.0,
        "{offset:?}"
    );
    assert!(
        ((drift.estimate - DRIFT) / drift.std_error).abs() < 3.0,
        "{drift:?}"
    );
    assert!(drift.std_error < 0.05 * DRIFT && offset.std_error < 0.05 * OFFSET.abs());
    // At the optimum the baseline is the least-squares line through the volume's misfit.
    let model = LungModel::scenario("low-none")
        .unwrap()
        .observing(&[0, 1, 2])
        .unwrap();
    let e = misfit(&model, &fitted, r, &f.data, 2, &f.spec.integrator);
    let (b0, b1) = regression(&f.data.t, &e, f.data.t[0]);
    assert!(
        (b0 - offset.estimate).abs() < 0.01 * offset.std_error,
        "{b0} vs {offset:?}"
    );
    assert!(
        (b1 - drift.estimate).abs() < 0.01 * drift.std_error,
        "{b1} vs {drift:?}"
    );
}

#[test]
fn without_its_baseline_a_drifting_volume_pulls_the_fit() {
    let (with, _) = regular_fit(Baseline::Linear);
    let (without, _) = regular_fit(Baseline::None);
    assert_eq!(without.result.params.len(), 5); // the mechanics alone
    assert!(
        without.result.sigma > 3.0 * with.result.sigma,
        "{} vs {}",
        without.result.sigma,
        with.result.sigma
    );
    // An offset alone leaves the drift in the residuals.
    let (offset, _) = regular_fit(Baseline::Offset);
    assert_eq!(offset.result.params.len(), 6);
    assert!(offset.result.sigma > 1.5 * with.result.sigma);
}

#[test]
fn a_profile_of_a_mechanics_parameter_refits_the_baseline() {
    let (f, _) = regular_fit(Baseline::Linear);
    let m = LungModel::scenario("low-none").unwrap();
    let which = [LungModel::fittable("gamma").unwrap()];
    let opts = neolung::fit::profile::ProfileOptions::default();
    let p = &neolung::models::fitting::profile(&m, &f, &which, &opts).unwrap()[0];
    let (lo, hi) = (p.profile_low.unwrap(), p.profile_high.unwrap());
    assert!(
        lo < p.estimate && p.estimate < hi,
        "{lo} {} {hi}",
        p.estimate
    );
    // Near-Gaussian here: the profile interval is the Wald interval within 20 %.
    let se = f.result.params[0].std_error;
    assert!(
        ((hi - lo) / (2.0 * 1.96 * se) - 1.0).abs() < 0.2,
        "{lo} {hi} {se}"
    );
}

#[test]
fn a_breath_by_breath_fit_of_a_drifting_volume_recovers_the_mechanics() {
    let lung = LungModel::scenario("low-none").unwrap();
    let v = Variability::default();
    let pattern = variable(
        Waveform::Sine,
        0.4,
        (-0.37, 16.5),
        &v,
        &mut neolung::fit::rng(8, 0),
    );
    let signals = ["flow", "ppl", "volume"];
    let rec = synthesize(
        &lung,
        &pattern.unwrap(),
        (0.0, 16.0),
        0.01,
        0.02,
        &signals,
        8,
    )
    .unwrap();
    let rec = drifting(rec, 1.5, -0.3);
    let opts = BreathingOptions::new(Source::detect(), Waveform::Sine, ParamId::indices(&SHARED));
    let f = fit_recording(&lung, &rec, &opts).unwrap();
    let r = f.reported_result();
    assert!(r.converged, "{:?}", r.status);
    assert!((r.sigma - 0.02).abs() < 0.002, "sigma {}", r.sigma);
    let values = lung.parameter_values();
    for p in &r.params[..SHARED.len()] {
        let truth = values[LungModel::fittable(&p.name).unwrap()];
        assert!(((p.estimate - truth) / p.std_error).abs() < 3.0, "{p:?}");
    }
    let t0 = f.observations.t[0];
    let (offset, drift) = (param(&r, "volume_offset"), param(&r, "volume_drift"));
    assert!(
        ((offset.estimate - (1.5 - 0.3 * t0)) / offset.std_error).abs() < 3.0,
        "{offset:?}"
    );
    assert!(
        ((drift.estimate + 0.3) / drift.std_error).abs() < 3.0,
        "{drift:?}"
    );
    assert_eq!(r.params.len(), SHARED.len() + 2);
}

#[test]
fn foster_breath_by_breath_with_an_offset_only() {
    let m = Foster::scenario("treated-cpap0").unwrap();
    let v = Variability {
        amplitude: 1.85,
        ..Default::default()
    };
    let pattern = variable(
        Waveform::Sine,
        0.4,
        (-0.4, 12.5),
        &v,
        &mut neolung::fit::rng(4, 0),
    );
    let signals = ["flow", "volume"];
    let rec = synthesize(&m, &pattern.unwrap(), (0.0, 12.0), 0.01, 0.02, &signals, 4).unwrap();
    let rec = drifting(rec, 3.0, 0.0);
    let k = |n| Foster::fittable(n).unwrap();
    let mut opts = BreathingOptions::new(Source::detect(), Waveform::Sine, vec![k("Rum"), k("k")]);
    opts.volume_baseline = Baseline::Offset;
    let f = fit_recording(&m, &rec, &opts).unwrap();
    let r = f.reported_result();
    let names: Vec<&str> = r.params.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["Rum", "k", "volume_offset"]);
    let offset = param(&r, "volume_offset");
    assert!(
        ((offset.estimate - 3.0) / offset.std_error).abs() < 3.0,
        "{offset:?}"
    );
    assert!((r.sigma - 0.02).abs() < 0.003, "sigma {}", r.sigma);
}

#[test]
fn a_recording_without_a_volume_has_no_baseline() {
    let m = LungModel::scenario("low-none").unwrap();
    let rows: String = (0..500)
        .map(|i| format!("{},{},{}\n", i as f64 * 0.01, (i as f64 * 0.03).sin(), -3.0))
        .collect();
    let rec = Recording::parse("r.csv", &format!("t,flow,ppl\n{rows}")).unwrap();
    let FitData::Recorded(o) = FitData::recorded(&m, &rec, "r.csv", 1, None).unwrap() else {
        panic!()
    };
    let observing = m.clone().observing(&o.keep).unwrap();
    let t = &o.observations.t;
    assert!(neolung::models::fitting::volume_baseline(&observing, Baseline::Linear, t).is_empty());
}

#[test]
fn the_command_line_fits_and_refuses_a_baseline() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lung.csv");
    std::fs::write(&path, csv_of(&lung_recording())).unwrap();
    let file = path.to_str().unwrap();
    let args = [
        "fit",
        "--data",
        file,
        "--scenario",
        "low-none",
        "--params",
        "gamma,Amus",
    ];
    let (code, out, err) = super::cli::neolung(&[&args[..], &["--json"]].concat());
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let names: Vec<&str> = (v["params"].as_array().unwrap().iter())
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["gamma", "Amus", "volume_offset", "volume_drift"]);
    let drift = v["params"][3]["estimate"].as_f64().unwrap();
    assert!((drift - DRIFT).abs() < 0.1, "{drift}");
    let (code, _, err) =
        super::cli::neolung(&[&args[..], &["--volume-baseline", "quadratic"]].concat());
    assert_ne!(code, 0);
    assert!(
        err.contains("unknown baseline 'quadratic' (none, offset, linear)"),
        "{err}"
    );
}

#[test]
fn a_problem_condition_fits_its_own_baseline_and_refuses_an_unknown_one() {
    use neolung::models::problem::{self, ProblemOptions, fit_problem};
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("a.csv"), csv_of(&lung_recording())).unwrap();
    let toml = |baseline: &str| {
        format!(
            "params = [\"gamma\", \"Amus\"]\n[[condition]]\nid = \"a\"\nscenario = \"low-none\"\n\
             data = \"a.csv\"\nvolume_baseline = \"{baseline}\"\n"
        )
    };
    let path = dir.path().join("p.toml");
    std::fs::write(&path, toml("offset")).unwrap();
    let p = problem::read::<LungModel, 4>(&path).unwrap();
    let fit = fit_problem(&p, &ProblemOptions::default()).unwrap();
    let names: Vec<&str> = fit.result.params.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["gamma", "Amus", "volume_offset@a"]);
    // The offset alone, over the window's drift: the window's mean offset, OFFSET + DRIFT·(3 − 2).
    let offset = fit.result.params[2].estimate;
    assert!((offset - (OFFSET + DRIFT)).abs() < 0.3, "{offset}");
    std::fs::write(&path, toml("quadratic")).unwrap();
    let e = problem::read::<LungModel, 4>(&path)
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown baseline 'quadratic'"), "{e}");
}
