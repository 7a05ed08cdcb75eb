//! `--waveform auto`: recordings made with each of the three waveforms, each fitted with all
//! three; the BIC keeps the one that made it.

use neolung::breathing::Waveform;
use neolung::breathing::generate::{Variability, variable};
use neolung::models::catalogue::Catalogued;
use neolung::models::lung::LungModel;
use neolung::models::lung::params::{ParamId, SHARED};
use neolung::models::recording::{BreathingOptions, Source, synthesize};
use neolung::models::waveform_choice::fit_recording_auto;

#[test]
fn auto_keeps_the_waveform_that_made_each_recording() {
    let lung = LungModel::scenario("low-none").unwrap();
    for (k, w) in Waveform::ALL.into_iter().enumerate() {
        let seed = 30 + k as u64;
        let v = Variability::default();
        let pattern = variable(w, 0.4, (-0.37, 14.5), &v, &mut neolung::fit::rng(seed, 0));
        let signals = ["flow", "ppl"];
        let rec = synthesize(
            &lung,
            &pattern.unwrap(),
            (0.0, 14.0),
            0.01,
            0.02,
            &signals,
            seed,
        );
        // The fit starts from the sine whatever the options say.
        let opts =
            BreathingOptions::new(Source::detect(), Waveform::Sine, ParamId::indices(&SHARED));
        let f = fit_recording_auto(&lung, &rec.unwrap(), &opts).unwrap();
        let trials = &f.breathing.waveforms;
        assert_eq!(f.breathing.waveform, w, "{trials:?}");
        let names: Vec<Waveform> = trials.iter().map(|t| t.waveform).collect();
        assert_eq!(names, Waveform::ALL);
        let kept = trials.iter().find(|t| t.chosen).unwrap();
        assert_eq!(kept.waveform, w);
        assert!(
            trials
                .iter()
                .all(|t| t.bic >= kept.bic && t.error.is_none()),
            "{trials:?}"
        );
        // The right waveform fits to the noise; the sigma and BIC are the kept fit's own.
        assert!((kept.sigma - 0.02).abs() < 0.002, "{w}: {trials:?}");
        assert_eq!(
            (kept.sigma, kept.iterations),
            (f.result.sigma, f.result.iterations)
        );
        // φ is fitted for the waveforms that use it: one column more than the sine.
        let sine = &trials[0];
        for t in &trials[1..] {
            assert_eq!(t.parameters, sine.parameters + 1, "{trials:?}");
        }
    }
}

/// A 10-s parabolic-exponential recording of low-none (2 % noise) written to `path`.
fn parabolic_recording(path: &str) {
    let (code, _, err) = super::cli::neolung(&[
        "simulate",
        "--scenario",
        "low-none",
        "--breathing",
        "variable",
        "--waveform",
        "parabolic-exponential",
        "--t-end",
        "10",
        "--noise",
        "0.02",
        "--seed",
        "2",
        "--recording",
        path,
    ]);
    assert_eq!(code, 0, "{err}");
}

#[test]
fn the_command_line_prints_each_waveforms_fit() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec.csv");
    let rec = rec.to_str().unwrap();
    parabolic_recording(rec);
    let fit = [
        "fit",
        "--scenario",
        "low-none",
        "--data",
        rec,
        "--breathing",
        "detect",
    ];
    let (code, out, err) = super::cli::neolung(&[&fit[..], &["--waveform", "auto"]].concat());
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("waveform auto: parabolic-exponential kept, of least BIC"),
        "{out}"
    );
    for w in Waveform::ALL {
        assert!(
            out.lines().any(|l| l.trim_start().starts_with(w.name())),
            "{w}: {out}"
        );
    }
    let (code, out, _) =
        super::cli::neolung(&[&fit[..], &["--waveform", "sine", "--json"]].concat());
    assert_eq!(code, 0);
    assert!(
        !out.contains("\"waveforms\""),
        "only auto lists the waveforms"
    );
    let (code, _, err) = super::cli::neolung(&[&fit[..], &["--waveform", "spline2"]].concat());
    assert_ne!(code, 0);
    assert!(err.contains("spline2"), "{err}");
}

/// `waveform = "auto"` in a problem file: the condition's waveform chosen by BIC on the
/// condition alone, then fitted jointly; each waveform's fit in the JSON and printed.
#[test]
fn a_problem_condition_chooses_its_waveform() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec.csv");
    parabolic_recording(rec.to_str().unwrap());
    let problem = |waveform: &str| {
        let path = dir.path().join(format!("{waveform}.toml"));
        let text = format!(
            "params = [\"gamma\", \"k\", \"Rum\", \"Rumult\", \"dw\"]\n\n[[condition]]\nid = \"a\"\n\
             scenario = \"low-none\"\ndata = \"rec.csv\"\nbreathing = \"detect\"\n\
             waveform = \"{waveform}\"\n"
        );
        std::fs::write(&path, text).unwrap();
        path.to_str().unwrap().to_string()
    };
    let auto = problem("auto");
    let (code, out, err) = super::cli::neolung(&["fit", "--problem", &auto, "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let b = &v["conditions"][0]["breathing"];
    assert_eq!(b["waveform"], "parabolic-exponential", "{b}");
    let trials = b["waveforms"].as_array().unwrap();
    assert_eq!(trials.len(), 3);
    let kept: Vec<&serde_json::Value> = trials.iter().filter(|t| t["chosen"] == true).collect();
    assert_eq!(kept.len(), 1);
    assert_eq!(kept[0]["waveform"], "parabolic-exponential");
    // The joint fit is the kept waveform's: the same as naming it.
    let named = problem("parabolic-exponential");
    let (code, out2, _) = super::cli::neolung(&["fit", "--problem", &named, "--json"]);
    assert_eq!(code, 0);
    let w: serde_json::Value = serde_json::from_str(&out2).unwrap();
    assert_eq!(v["cost"], w["cost"]);
    assert!(w["conditions"][0]["breathing"].get("waveforms").is_none());
    let (code, text, _) = super::cli::neolung(&["fit", "--problem", &auto]);
    assert_eq!(code, 0);
    assert!(
        text.contains("waveform auto: parabolic-exponential kept, of least BIC"),
        "{text}"
    );
    let (code, _, err) = super::cli::neolung(&["fit", "--problem", &problem("autumn")]);
    assert_ne!(code, 0);
    assert!(err.contains("autumn"), "{err}");
}
