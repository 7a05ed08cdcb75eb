//! `spline:K`, the flexible waveform: exact sensitivities of its coefficients against central
//! differences, and a fit of a recording made with a shape none of the fixed waveforms has (a
//! half-sine rise with a linear fall), where the sine cannot follow it.

use neolung::breathing::generate::{Variability, variable};
use neolung::breathing::{Pattern, Waveform};
use neolung::fit::FitResult;
use neolung::model::ParametricModel;
use neolung::models::catalogue::Catalogued;
use neolung::models::lung::LungModel;
use neolung::models::lung::params::{ParamId, SHARED};
use neolung::models::recording::{BreathingOptions, Source, fit_recording, synthesize};
use neolung::ode::Options;
use neolung::sens::{ad, fd};

fn grid(a: f64, b: f64, dt: f64) -> Vec<f64> {
    let n = ((b - a) / dt).round() as usize;
    (0..=n).map(|i| a + dt * i as f64).collect()
}

/// A variable pattern of `w` over (−0.37, `to`) s, φ = 0.38.
fn pattern(w: Waveform, to: f64, seed: u64) -> Pattern {
    let v = Variability::default();
    variable(w, 0.38, (-0.37, to), &v, &mut neolung::fit::rng(seed, 0)).unwrap()
}

/// The exact sensitivities of φ and of every coefficient of a 6-coefficient spline (away from
/// its straight start) against central differences at two steps.
#[test]
fn spline_sensitivities_match_central_differences() {
    let p = pattern(Waveform::Spline(6), 5.0, 8);
    let p = p
        .with_coefficients(vec![0.55, 0.9, 1.0, 0.7, 0.35, 0.1])
        .unwrap();
    let lung = LungModel::scenario("low-none").unwrap();
    let m = lung.with_breathing(p, 3.0).with_relative_volume();
    let names = m.parameter_names();
    let wrt: Vec<usize> = (names.iter().enumerate())
        .filter(|(_, n)| *n == "phi" || n.starts_with("rise") || n.starts_with("fall"))
        .map(|(i, _)| i)
        .collect();
    assert_eq!(wrt.len(), 7);
    let t = grid(0.5, 5.0, 0.05);
    let tight = Options::with_tolerances(1e-10, 1e-10);
    let exact = ad::sensitivities_at(&m, &m.parameter_values(), &wrt, &t, &tight).unwrap();
    for step in [1e-5, 1e-6] {
        let mut opts = fd::FdOptions::central();
        opts.step = Some(step);
        let num = fd::sensitivities(&m, &wrt, &t, &tight, &opts).unwrap();
        for k in 0..3 {
            for (j, name) in exact.params.iter().enumerate() {
                let scale = exact.d[k].iter().map(|r| r[j].abs()).fold(1e-9, f64::max);
                for (i, (e, n)) in exact.d[k].iter().zip(&num.d[k]).enumerate() {
                    assert!(
                        (e[j] - n[j]).abs() < 2e-4 * scale,
                        "{name} output {k} t={} step {step}: exact {} fd {}",
                        t[i],
                        e[j],
                        n[j]
                    );
                }
            }
        }
    }
}

/// The shared estimates' largest |z| against the truth.
fn largest_z(r: &FitResult, lung: &LungModel) -> f64 {
    let truth = lung.parameter_values();
    let names = lung.parameter_names();
    (r.params.iter())
        .map(|p| {
            let i = names.iter().position(|n| *n == p.name).unwrap();
            ((p.estimate - truth[i]) / p.std_error).abs()
        })
        .fold(0.0, f64::max)
}

/// A 14-s recording made with a half-sine rise and a linear fall (2 % noise): the sine leaves
/// residuals well above the noise; `spline:6` fits it to the noise with every shared estimate
/// within 3 SE of the truth, and its shape where the truth's is.
#[test]
fn a_spline_fits_a_shape_no_fixed_waveform_has() {
    let lung = LungModel::scenario("low-none").unwrap();
    let truth = pattern(Waveform::HalfSineLinear, 14.5, 61);
    let rec = synthesize(&lung, &truth, (0.0, 14.0), 0.01, 0.02, &["flow", "ppl"], 61).unwrap();
    let shared = ParamId::indices(&SHARED);
    let fit_with = |w| {
        let opts = BreathingOptions::new(Source::detect(), w, shared.clone());
        fit_recording(&lung, &rec, &opts).unwrap()
    };
    let sine = fit_with(Waveform::Sine);
    assert!(
        sine.result.sigma > 0.03,
        "sine: sigma {}",
        sine.result.sigma
    );
    let spline = fit_with(Waveform::Spline(6));
    let r = spline.shared_result();
    assert!(spline.result.converged, "{:?}", spline.result.status);
    assert!((r.sigma - 0.02).abs() < 0.002, "spline: sigma {}", r.sigma);
    let z = largest_z(&r, &lung);
    assert!(z < 3.0, "largest |z| {z}: {:?}", r.params);
    let b = &spline.breathing;
    assert!(
        (b.inspiratory_fraction - 0.38).abs() < 0.03,
        "phi {}",
        b.inspiratory_fraction
    );
    assert_eq!(b.spline.len(), 6);
    // The fall is straight: its control values on the line from 1 to 0 (fall_j = 1 − j/4).
    for (j, c) in b.spline.iter().skip(3).enumerate() {
        let line = 1.0 - (j + 1) as f64 / 4.0;
        assert!(
            (c.value - line).abs() < 0.12,
            "{}: {} vs {line}",
            c.name,
            c.value
        );
    }
}

mod cli {
    use crate::cli::neolung;

    /// `--waveform spline:K` fits and reports its coefficients; K < 2 is refused, naming it.
    #[test]
    fn the_spline_from_the_command_line() {
        let dir = tempfile::tempdir().unwrap();
        let rec = dir.path().join("rec.csv");
        let (code, _, err) = neolung(&[
            "simulate",
            "--scenario",
            "low-none",
            "--breathing",
            "variable",
            "--waveform",
            "half-sine-linear",
            "--t-end",
            "8",
            "--noise",
            "0.02",
            "--recording",
            rec.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{err}");
        let fit = |w: &str| {
            let args = [
                "fit",
                "--scenario",
                "low-none",
                "--data",
                rec.to_str().unwrap(),
            ];
            let more = ["--breathing", "detect", "--waveform", w, "--json"];
            neolung(&[&args[..], &more[..]].concat())
        };
        for bad in ["spline:1", "spline:0", "spline:x"] {
            let (code, out, err) = fit(bad);
            assert_ne!(code, 0, "{bad}: {out}");
            assert!(err.contains("spline"), "{bad}: {err}");
        }
        let (code, out, err) = fit("spline:4");
        assert_eq!(code, 0, "{err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        let b = &v["breathing"];
        assert_eq!(b["waveform"], "spline:4");
        let names: Vec<&str> = (b["spline"].as_array().unwrap().iter())
            .map(|c| c["name"].as_str().unwrap())
            .collect();
        assert_eq!(names, ["rise1", "rise2", "fall1", "fall2"]);
    }
}
