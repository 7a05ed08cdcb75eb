//! Breathing as it is recorded: the pattern against the paper's sine, exact sensitivities of
//! onsets, amplitudes and φ against central differences, banded against full replays, and
//! fits of recordings made with a known truth.

use neolung::breathing::generate::{Variability, variable};
use neolung::breathing::{Pattern, Waveform};
use neolung::model::{ParametricModel, solve, solve_recorded};
use neolung::models::breathed::Breathable;
use neolung::models::catalogue::Catalogued;
use neolung::models::foster::Foster;
use neolung::models::lung::LungModel;
use neolung::models::lung::params::ParamSet;
use neolung::models::lung::params::{ParamId, SHARED};
use neolung::models::lung::scenario::Scenario;
use neolung::models::lung::simulation::InitialPel;
use neolung::models::recording::{BreathingOptions, Source, fit_recording, synthesize};
use neolung::models::taa::Taa;
use neolung::ode::Options;
use neolung::sens::{ad, banded, fd};

fn tight() -> Options {
    Options::with_tolerances(1e-10, 1e-10)
}

fn grid(a: f64, b: f64, dt: f64) -> Vec<f64> {
    let n = ((b - a) / dt).round() as usize;
    (0..=n).map(|i| a + dt * i as f64).collect()
}

/// The regular sine at T = 60/RR with A_i = A_mus, from the balance at t = 0, is the paper's
/// model started from FRC.
#[test]
fn the_regular_sine_pattern_is_the_papers_model() {
    for s in [Scenario::HighGrunt, Scenario::LowNone] {
        let params = s.params();
        let paper = LungModel::resolve(s, &params, InitialPel::Frc).unwrap();
        let period = paper.breath_period();
        let amus = params.get(neolung::models::lung::params::ParamId::Amus);
        let pattern = Pattern::regular(Waveform::Sine, period, amus, 5, 0.4).unwrap();
        let breathing = paper.clone().with_breathing(pattern, 0.0);
        let t = grid(0.0, 5.0, 0.01);
        let a = solve(&paper, &paper.parameter_values(), &t, &tight()).unwrap();
        let b = solve(&breathing, &breathing.parameter_values(), &t, &tight()).unwrap();
        for k in 0..2 {
            let scale = a.observables[k].iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (x, y) in a.observables[k].iter().zip(&b.observables[k]) {
                assert!((x - y).abs() < 1e-8 * scale, "{s} output {k}: {x} vs {y}");
            }
        }
    }
}

fn variable_model(w: Waveform, seed: u64) -> LungModel {
    let s = Scenario::LowNone;
    let v = Variability::default();
    let pattern = variable(w, 0.4, (0.0, 5.0), &v, &mut neolung::fit::rng(seed, 0)).unwrap();
    LungModel::resolve(s, &s.params(), InitialPel::Published)
        .unwrap()
        .with_breathing(pattern, 3.0)
        .with_relative_volume()
}

/// Exact sensitivities with respect to every breathing parameter against central differences
/// at two steps, for every waveform.
#[test]
fn breathing_sensitivities_match_central_differences() {
    for (seed, w) in Waveform::ALL.into_iter().enumerate() {
        let m = variable_model(w, seed as u64 + 3);
        let names = m.parameter_names();
        let wrt: Vec<usize> = (neolung::models::lung::PEL0_INDEX + 1..names.len())
            .chain([neolung::models::lung::params::ParamId::k as usize])
            .collect();
        let t = grid(0.5, 5.0, 0.05);
        let exact = ad::sensitivities_at(
            &m,
            &m.parameter_values(),
            &wrt[..wrt.len().min(20)],
            &t,
            &tight(),
        )
        .unwrap();
        for step in [1e-5, 1e-6] {
            let mut opts = fd::FdOptions::central();
            opts.step = Some(step);
            let cols = &wrt[..wrt.len().min(20)];
            let num = fd::sensitivities(&m, cols, &t, &tight(), &opts).unwrap();
            for k in 0..3 {
                for (j, name) in exact.params.iter().enumerate() {
                    if name == "phi" && w == Waveform::Sine {
                        continue;
                    }
                    let scale = exact.d[k].iter().map(|r| r[j].abs()).fold(1e-9, f64::max);
                    for (i, (e, n)) in exact.d[k].iter().zip(&num.d[k]).enumerate() {
                        assert!(
                            (e[j] - n[j]).abs() < 2e-4 * scale,
                            "{w} {name} output {k} t={} step {step}: exact {} fd {}",
                            t[i],
                            e[j],
                            n[j]
                        );
                    }
                }
            }
        }
    }
}

/// The banded replay (each breath's directions only while they matter) against one replay of
/// all of them.
#[test]
fn banded_sensitivities_equal_full_replays() {
    let m = variable_model(Waveform::LinearExponential, 11);
    banded_equals_full_replays(&m, &grid(0.0, 5.0, 0.01));
}

/// The banded replay of every breathing parameter of lung model `m` at its values, along a
/// solve at `t`, against one replay of all of them, to 1e-8 of each column's peak.
pub(crate) fn banded_equals_full_replays(m: &LungModel, t: &[f64]) {
    let mut opts = Options::default();
    opts.sens_error_control = false;
    let p = m.parameter_values();
    let (_, traj) = solve_recorded(m, &p, t, &opts).unwrap();
    let wrt: Vec<usize> = (neolung::models::lung::PEL0_INDEX + 1..p.len()).collect();
    let banded = banded::sensitivities_along(m, &p, &traj, &wrt, &opts).unwrap();
    for chunk in wrt.chunks(20) {
        let full = ad::sensitivities_along(m, &p, &traj, chunk, &opts).unwrap();
        for (jc, &w) in chunk.iter().enumerate() {
            let j = wrt.iter().position(|&x| x == w).unwrap();
            for k in 0..3 {
                let peak = full.d[k].iter().map(|r| r[jc].abs()).fold(0.0, f64::max);
                for (a, b) in full.d[k].iter().zip(&banded.d[k]) {
                    assert!(
                        (a[jc] - b[j]).abs() <= 1e-8 * peak,
                        "{}: {} vs {}",
                        full.params[jc],
                        a[jc],
                        b[j]
                    );
                }
            }
        }
    }
}

/// Recordings with a known truth: every waveform, periods of CV 15 %, amplitudes of CV 10 %,
/// one sigh, a start mid-breath, 2 % noise. The shared estimates lie within 3 SE of the truth
/// and the residual SD within 10 % of the noise.
#[test]
fn fits_recover_the_truth_of_variable_breathing() {
    let s = Scenario::LowNone;
    let mut truth = s.params();
    truth
        .set(
            neolung::models::lung::params::ParamId::gamma,
            0.9 * truth.get(neolung::models::lung::params::ParamId::gamma),
        )
        .unwrap();
    for (seed, w) in Waveform::ALL.into_iter().enumerate() {
        let v = Variability {
            sighs_at: vec![6.3],
            ..Variability::default()
        };
        let phi = 0.38;
        let pattern = variable(
            w,
            phi,
            (-0.37, 12.5),
            &v,
            &mut neolung::fit::rng(40 + seed as u64, 0),
        )
        .unwrap();
        let lung = |p| LungModel::resolve(s, p, InitialPel::Published).unwrap();
        let signals = ["flow", "ppl", "volume"];
        let rec = synthesize(
            &lung(&truth),
            &pattern,
            (0.0, 12.0),
            0.01,
            0.02,
            &signals,
            9 + seed as u64,
        )
        .unwrap();
        let opts = BreathingOptions::new(Source::detect(), w, ParamId::indices(&SHARED));
        let fit = fit_recording(&lung(&s.params()), &rec, &opts).unwrap();
        let r = fit.shared_result();
        assert!(r.converged, "{w}: {:?}", r.status);
        assert!((r.sigma - 0.02).abs() < 0.002, "{w}: sigma {}", r.sigma);
        for p in &r.params {
            let id = neolung::models::lung::params::ParamId::from_name(&p.name).unwrap();
            let z = (p.estimate - truth.get(id)) / p.std_error;
            assert!(
                z.abs() < 3.0,
                "{w} {}: {} vs {} (SE {})",
                p.name,
                p.estimate,
                truth.get(id),
                p.std_error
            );
        }
        assert!(
            fit.breathing.breaths.iter().filter(|b| b.sigh).count() == 1,
            "{w}: the sigh"
        );
        if w.uses_phi() {
            let f = fit.breathing.inspiratory_fraction;
            let se = fit.breathing.inspiratory_fraction_se.unwrap();
            assert!(((f - phi) / se).abs() < 3.0, "{w}: phi {f} ± {se}");
        }
        let _ = ParamSet::nominal();
    }
}

mod cli {
    use crate::cli::neolung;

    fn json(stdout: &str) -> serde_json::Value {
        serde_json::from_str(stdout).unwrap()
    }

    /// `simulate --breathing variable` writes a recording and its breaths; `fit --breathing
    /// detect` and `fit --breathing FILE` fit it.
    #[test]
    fn a_simulated_recording_is_fitted_from_the_command_line() {
        let dir = tempfile::tempdir().unwrap();
        let (rec, truth) = (dir.path().join("rec.csv"), dir.path().join("truth.csv"));
        let (code, out, err) = neolung(&[
            "simulate",
            "--scenario",
            "high-none",
            "--breathing",
            "variable",
            "--waveform",
            "parabolic-exponential",
            "--inspiratory-fraction",
            "0.42",
            "--t-end",
            "10",
            "--sighs",
            "5",
            "--noise",
            "0.02",
            "--seed",
            "4",
            "--recording",
            rec.to_str().unwrap(),
            "--breaths-out",
            truth.to_str().unwrap(),
            "--json",
        ]);
        assert_eq!(code, 0, "{err}");
        let sim = json(&out);
        assert!(sim["breaths"].as_array().unwrap().len() >= 8);
        let text = std::fs::read_to_string(&rec).unwrap();
        assert_eq!(text.lines().next().unwrap(), "t,flow,ppl,volume");
        assert_eq!(text.lines().count(), 1002); // the header and t = 0, 0.01, …, 10
        for source in ["detect", truth.to_str().unwrap()] {
            let (code, out, err) = neolung(&[
                "fit",
                "--scenario",
                "high-none",
                "--data",
                rec.to_str().unwrap(),
                "--breathing",
                source,
                "--waveform",
                "parabolic-exponential",
                "--json",
            ]);
            assert_eq!(code, 0, "{source}: {err}");
            let v = json(&out);
            assert_eq!(v["converged"], true);
            let names: Vec<&str> = v["params"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| p["name"].as_str().unwrap())
                .collect();
            // The shared mechanics, then the recorded volume's baseline (a neolung-made
            // recording: none, within its SE).
            let shared = ["gamma", "k", "Rum", "Rumult", "dw"];
            assert_eq!(
                names,
                [&shared[..], &["volume_offset", "volume_drift"]].concat()
            );
            for p in &v["params"].as_array().unwrap()[5..] {
                let (e, se) = (
                    p["estimate"].as_f64().unwrap(),
                    p["std_error"].as_f64().unwrap(),
                );
                assert!(e.abs() < 3.0 * se, "{source}: {p}");
            }
            let b = &v["breathing"];
            assert_eq!(b["waveform"], "parabolic-exponential");
            let phi = b["inspiratory_fraction"].as_f64().unwrap();
            let se = b["inspiratory_fraction_se"].as_f64().unwrap();
            assert!(((phi - 0.42) / se).abs() < 4.0, "{source}: φ {phi} ± {se}");
            let breaths = b["breaths"].as_array().unwrap();
            assert!(
                breaths.iter().filter(|b| b["sigh"] == true).count() == 1,
                "{source}"
            );
            for key in ["onset", "duration", "amplitude", "amplitude_se", "sigh"] {
                assert!(breaths[0].get(key).is_some(), "{key}");
            }
            assert_eq!(
                v["observables"],
                serde_json::json!(["Vdot", "Ppl", "volume"])
            );
        }
        // The profile of a shared parameter, every other parameter re-fitted along it.
        let (code, out, err) = neolung(&[
            "profile",
            "--scenario",
            "high-none",
            "--data",
            rec.to_str().unwrap(),
            "--breathing",
            "detect",
            "--waveform",
            "parabolic-exponential",
            "--window",
            "0,6",
            "--profile-params",
            "gamma",
            "--json",
        ]);
        assert_eq!(code, 0, "{err}");
        let v = json(&out);
        let p = &v["profiles"][0];
        assert_eq!(p["name"], "gamma");
        let (lo, hi) = (
            p["profile_low"].as_f64().unwrap(),
            p["profile_high"].as_f64().unwrap(),
        );
        let est = p["estimate"].as_f64().unwrap();
        assert!(lo < est && est < hi, "{lo} {est} {hi}");
    }

    fn refused(args: &[&str], needle: &str) {
        let (code, out, err) = neolung(args);
        assert_ne!(code, 0, "{args:?} was accepted");
        assert!(out.is_empty(), "{args:?} printed {out}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }

    #[test]
    fn bad_breathing_input_is_refused_with_where_and_what() {
        let dir = tempfile::tempdir().unwrap();
        let write = |name: &str, text: &str| {
            let p = dir.path().join(name);
            std::fs::write(&p, text).unwrap();
            p.to_str().unwrap().to_string()
        };
        let tp = std::f64::consts::TAU;
        let sine = |f: &dyn Fn(f64) -> f64, n: usize| {
            let mut s = String::from("t,flow,ppl\n");
            for i in 0..n {
                let t = i as f64 * 0.01;
                s.push_str(&format!("{t},{},{}\n", f(t), -1.0 - (tp * t).cos()));
            }
            s
        };
        let short = write("short.csv", &sine(&|t| 10.0 * (tp * t).sin(), 150));
        let positive = write("positive.csv", &sine(&|t| 10.0 + (tp * t).sin(), 500));
        let good = write("good.csv", &sine(&|t| 10.0 * (tp * (t - 0.2)).sin(), 500));
        let fit = |data: &str, extra: &[&str]| {
            let mut a = vec!["fit", "--scenario", "high-none", "--data", data];
            a.extend_from_slice(extra);
            a.into_iter().map(String::from).collect::<Vec<_>>()
        };
        let run = |args: Vec<String>, needle: &str| {
            let a: Vec<&str> = args.iter().map(String::as_str).collect();
            refused(&a, needle);
        };
        run(
            fit(&short, &["--breathing", "detect"]),
            "only one breath onset",
        );
        run(
            fit(&positive, &["--breathing", "detect"]),
            "never crosses zero",
        );
        let not_increasing = write("b1.csv", "onset\n0.2\n1.2\n1.1\n");
        run(
            fit(&good, &["--breathing", &not_increasing]),
            "line 4, column 'onset': onset 1.1 s does not increase",
        );
        let zero_amp = write("b2.csv", "onset,amplitude\n0.2,3\n1.2,0\n2.2,3\n");
        run(
            fit(&good, &["--breathing", &zero_amp]),
            "line 3, column 'amplitude': amplitude 0 must be > 0",
        );
        let too_short = write("b3.csv", "onset\n0.2\n0.3\n");
        run(
            fit(&good, &["--breathing", &too_short]),
            "shorter than 0.2 s",
        );
        let too_long = write("b4.csv", "onset\n0.2\n5.5\n");
        run(fit(&good, &["--breathing", &too_long]), "longer than 5 s");
        let nan_volume = write("nan.csv", "t,flow,ppl,volume\n0,1,-1,0\n0.01,2,-1,NaN\n");
        run(
            fit(&nan_volume, &["--breathing", "detect"]),
            "line 3, column 'volume': 'NaN' is not a finite number",
        );
        run(
            fit(&good, &["--breathing", "detect", "--waveform", "square"]),
            "unknown waveform 'square'",
        );
        run(
            fit(
                &good,
                &[
                    "--breathing",
                    "detect",
                    "--waveform",
                    "linear-exponential",
                    "--inspiratory-fraction",
                    "1.2",
                ],
            ),
            "inspiratory fraction 1.2 must lie strictly between 0 and 1",
        );
        run(
            fit(&good, &["--waveform", "linear-exponential"]),
            "need --breathing",
        );
        run(
            fit(&good, &["--breathing", "detect", "--params", "gamma,Amus"]),
            "Amus does not enter",
        );
        refused(
            &["simulate", "--scenario", "all", "--recording", "x.csv"],
            "writes one scenario's recording",
        );
        refused(
            &[
                "simulate",
                "--scenario",
                "low-none",
                "--breaths-out",
                "x.csv",
            ],
            "needs --breathing",
        );
        refused(
            &["simulate", "--scenario", "all", "--breathing", "regular"],
            "one scenario",
        );
        assert!(!dir.path().join("x.csv").exists());
    }

    /// taa from the command line: a simulated recording of every signal, cut to what
    /// inductance plethysmography records (flow and the bands), fitted breath by breath.
    #[test]
    fn another_model_is_simulated_and_fitted_breath_by_breath() {
        let dir = tempfile::tempdir().unwrap();
        let full = dir.path().join("full.csv");
        let (code, _, err) = neolung(&[
            "simulate",
            "--model",
            "taa",
            "--scenario",
            "baseline",
            "--breathing",
            "variable",
            "--t-end",
            "8",
            "--noise",
            "0.01",
            "--seed",
            "2",
            "--recording",
            full.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{err}");
        let text = std::fs::read_to_string(&full).unwrap();
        assert!(
            text.starts_with("t,flow,ppl,vrc,vab,volume\n"),
            "{}",
            &text[..40]
        );
        let bands: String = (text.lines())
            .map(|l| {
                let c: Vec<&str> = l.split(',').collect();
                format!("{},{},{},{}\n", c[0], c[1], c[3], c[4])
            })
            .collect();
        let rec = dir.path().join("bands.csv");
        std::fs::write(&rec, bands).unwrap();
        let fit = |extra: &[&str]| {
            let mut args = vec![
                "fit",
                "--model",
                "taa",
                "--scenario",
                "baseline",
                "--breathing",
                "detect",
                "--data",
                rec.to_str().unwrap(),
            ];
            args.extend_from_slice(extra);
            neolung(&args)
        };
        let (code, out, err) = fit(&["--params", "Apic,Rum,mrc,k", "--json"]);
        assert_eq!(code, 0, "{err}");
        let v = json(&out);
        assert_eq!(
            (v["model"].as_str(), v["scenario"].as_str()),
            (Some("taa"), Some("baseline"))
        );
        assert_eq!(v["observables"], serde_json::json!(["Vdot", "Vrc", "Vab"]));
        assert_eq!(v["params"].as_array().unwrap().len(), 4);
        assert!(v["breathing"]["breaths"].as_array().unwrap().len() >= 5);
        let (code, _, err) = fit(&[]);
        assert_ne!(code, 0);
        assert!(err.contains("model taa has no default parameters"), "{err}");
        let (code, _, err) = fit(&["--params", "Apic,Amus"]);
        assert_ne!(code, 0);
        assert!(
            err.contains("Amus does not enter a breathing pattern"),
            "{err}"
        );
        let (code, _, err) = neolung(&[
            "fit",
            "--model",
            "foster",
            "--scenario",
            "treated-cpap0",
            "--params",
            "k",
            "--waveform",
            "sine",
        ]);
        assert_ne!(code, 0);
        assert!(err.contains("--waveform applies to --breathing"), "{err}");
    }
}

/// Model `M`'s scenario with some values scaled: a truth to recover.
fn scaled<M: Catalogued<N>, const N: usize>(scenario: &str, factors: &[(&str, f64)]) -> M {
    let table = M::table();
    let mut v = table.scenario_values(scenario).unwrap();
    for (name, f) in factors {
        v[table.index(name).unwrap()] *= f;
    }
    M::at(v).unwrap()
}

/// foster and taa breathing a variable pattern (through the generic drive): exact sensitivities
/// with respect to the onsets, amplitudes, φ and two mechanics against central differences at
/// two steps.
#[test]
fn other_models_breathing_sensitivities_match_central_differences() {
    fn check<M: Breathable<N>, const N: usize>(base: M, mechanics: &[&str], amplitude: f64)
    where
        neolung::model::StateCount<N>: neolung::model::Dispatch,
    {
        let v = Variability {
            amplitude,
            ..Variability::default()
        };
        let w = Waveform::ParabolicExponential;
        let pattern = variable(w, 0.4, (0.0, 4.0), &v, &mut neolung::fit::rng(5, 0)).unwrap();
        let m = base.recording().breathe(pattern, 3.0);
        let (_, phi) = M::pattern_of(&m).unwrap();
        let count = m.parameter_values().len();
        let mut wrt: Vec<usize> = (phi..count).take(17).collect();
        wrt.extend(mechanics.iter().map(|n| M::table().index(n).unwrap()));
        let t = grid(0.5, 4.0, 0.05);
        let p = m.parameter_values();
        let exact = ad::sensitivities_at(&m, &p, &wrt, &t, &tight()).unwrap();
        for step in [1e-5, 1e-6] {
            let mut opts = fd::FdOptions::central();
            opts.step = Some(step);
            let num = fd::sensitivities(&m, &wrt, &t, &tight(), &opts).unwrap();
            for k in 0..exact.d.len() {
                for (j, name) in exact.params.iter().enumerate() {
                    let scale = exact.d[k].iter().map(|r| r[j].abs()).fold(1e-9, f64::max);
                    for (i, (e, n)) in exact.d[k].iter().zip(&num.d[k]).enumerate() {
                        assert!(
                            (e[j] - n[j]).abs() < 2e-4 * scale,
                            "{} {name} output {k} t={} step {step}: exact {} fd {}",
                            M::NAME,
                            t[i],
                            e[j],
                            n[j]
                        );
                    }
                }
            }
        }
    }
    check(
        Foster::scenario("deficient-cpap4").unwrap(),
        &["k", "cF"],
        1.85,
    );
    check(Taa::scenario("baseline").unwrap(), &["Apic", "mrc"], 4.4);
}

/// A fit of a recording `M` made of the truth `truth` breathing a variable pattern (periods of
/// CV 15 %, amplitudes of CV 10 %, a start mid-breath, 2 % noise on `signals`), from the
/// scenario's values: the shared estimates within 3 SE of the truth, σ̂ within 10 % of the noise.
fn recovers<M: Breathable<N>, const N: usize>(
    scenario: &str,
    truth: &[(&str, f64)],
    shared: &[&str],
    signals: &[&str],
) where
    neolung::model::StateCount<N>: neolung::model::Dispatch,
{
    let true_model: M = scaled(scenario, truth);
    let table = M::table();
    let amus = true_model.parameter_values()[table.index("Amus").unwrap()];
    let v = Variability {
        amplitude: amus,
        ..Variability::default()
    };
    let w = Waveform::Sine;
    let pattern = variable(w, 0.4, (-0.43, 12.5), &v, &mut neolung::fit::rng(21, 0)).unwrap();
    let rec = synthesize(&true_model, &pattern, (0.0, 12.0), 0.01, 0.02, signals, 22).unwrap();
    let positions: Vec<usize> = shared.iter().map(|n| M::fittable(n).unwrap()).collect();
    let opts = BreathingOptions::new(Source::detect(), w, positions);
    let base: M = scaled(scenario, &[]);
    let fit = fit_recording(&base, &rec, &opts).unwrap();
    assert_eq!(fit.signals, signals);
    let r = fit.shared_result();
    assert!(r.converged, "{}: {:?}", M::NAME, r.status);
    assert!(
        (r.sigma - 0.02).abs() < 0.002,
        "{}: sigma {}",
        M::NAME,
        r.sigma
    );
    let values = true_model.parameter_values();
    for p in &r.params {
        let truth = values[table.index(&p.name).unwrap()];
        let z = (p.estimate - truth) / p.std_error;
        assert!(
            z.abs() < 3.0 && p.std_error < 0.2 * truth.abs(),
            "{} {}: {} vs {truth} (SE {})",
            M::NAME,
            p.name,
            p.estimate,
            p.std_error
        );
    }
}

/// foster's treated lung under CPAP 6, breath by breath from flow, P_pl and volume: its airway
/// and compliance mechanics recovered (c_F leaves no trace at CPAP 6, as `design` finds).
#[test]
fn foster_fits_recover_the_truth_of_variable_breathing() {
    recovers::<Foster, 4>(
        "treated-cpap6",
        &[("k", 1.1), ("Rum", 0.9), ("nu", 1.1)],
        &["k", "TLC", "nu", "Rum"],
        &["flow", "ppl", "volume"],
    );
}

/// taa from what respiratory inductance plethysmography records: flow and the rib-cage and
/// abdominal volumes, no pleural pressure.
#[test]
fn taa_fits_recover_the_truth_of_inductance_bands() {
    recovers::<Taa, 5>(
        "baseline",
        &[("Apic", 1.2), ("Rum", 1.1), ("mrc", 0.9)],
        &["Apic", "Rum", "mrc", "k"],
        &["flow", "vrc", "vab"],
    );
}
