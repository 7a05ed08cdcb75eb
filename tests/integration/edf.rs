//! EDF/EDF+ recordings written by independent writers (pyedflib and edfio, from PyPI; the
//! files and the functions they hold are in validation/independent/edf_fixtures.py): every
//! sample against those functions to the digital resolution, differing rates, units,
//! annotations, the refusals of broken files, and a fit from an EDF file against the same fit
//! from its CSV.

use crate::cli::neolung;
use neolung::data::Recording;
use neolung::data::channels::ChannelMap;
use neolung::data::edf::{Edf, EdfError, Variant};
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/edf")
        .join(name)
}

fn bytes(name: &str) -> Vec<u8> {
    std::fs::read(fixture(name)).unwrap()
}

const HPA_CMH2O: f64 = 100.0 / 98.0665;

/// A signal's value at a time.
type Function = fn(f64) -> f64;

#[test]
fn every_sample_of_pyedflib_matches_its_function_to_the_resolution() {
    let edf = Edf::parse(&bytes("pyedflib_mixed_rates.edf")).unwrap();
    assert_eq!(
        (edf.variant, edf.records, edf.record_duration),
        (Variant::PlusContinuous, 10, 1.0)
    );
    let labels: Vec<&str> = edf.channels.iter().map(|c| c.label.as_str()).collect();
    assert_eq!(labels, ["Flow", "Pes", "Vol"]); // the annotation signal is not a channel
    let functions: [(&str, f64, Function); 3] = [
        ("Flow", 200.0, |t| 0.03 * (2.0 * PI * t / 0.8).sin()),
        ("Pes", 50.0, |t| -2.0 + 1.5 * (2.0 * PI * t / 0.8).cos()),
        ("Vol", 200.0, |t| 5.0 * (1.0 - (2.0 * PI * t / 0.8).cos())),
    ];
    for (label, rate, f) in functions {
        let c = edf.channel(label).unwrap();
        assert_eq!(
            (c.rate, c.values.len()),
            (rate, (10.0 * rate) as usize),
            "{label}"
        );
        for (k, (&t, &v)) in c.times.iter().zip(&c.values).enumerate() {
            assert!(
                (t - k as f64 / rate).abs() < 1e-12,
                "{label} sample {k} at {t}"
            );
            // Within one digital step (EDFlib truncates towards a step, not to the nearest).
            let bound = c.resolution * (1.0 + 1e-6);
            assert!((v - f(t)).abs() <= bound, "{label} at {t}: {v} vs {}", f(t));
        }
    }
}

#[test]
fn pyedflib_annotations_are_read_with_their_onsets_and_durations() {
    let edf = Edf::parse(&bytes("pyedflib_mixed_rates.edf")).unwrap();
    let mut found: Vec<(f64, Option<f64>, &str)> = (edf.annotations.iter())
        .map(|a| (a.onset, a.duration, a.text.as_str()))
        .collect();
    found.sort_by(|a, b| a.0.total_cmp(&b.0));
    assert_eq!(
        found,
        [
            (2.5, None, "sigh"),
            (4.0, Some(1.5), "Movement artefact"),
            (7.0, Some(2.0), "Central apnea"),
        ]
    );
}

#[test]
fn channels_at_differing_rates_become_one_recording_in_the_models_units() {
    let path = fixture("pyedflib_mixed_rates.edf");
    let map = ChannelMap::parse("flow=Flow,ppl=Pes,volume=Vol").unwrap();
    let r = Recording::read_with(&path, &map).unwrap();
    // The flow's 200 Hz times up to the last 50-Hz pressure sample (9.98 s).
    assert_eq!(r.t.len(), 1997);
    assert!((r.t.last().unwrap() - 9.98).abs() < 1e-12);
    let ppl = r.signal("ppl").unwrap();
    let volume = r.signal("volume").unwrap();
    for (i, &t) in r.t.iter().enumerate() {
        let w = 2.0 * PI * t / 0.8;
        assert!(
            (r.vdot[i] - 30.0 * w.sin()).abs() < 2e-3,
            "flow in ml/s at {t}"
        );
        assert!(
            (volume[i] - 5.0 * (1.0 - w.cos())).abs() < 1e-3,
            "volume at {t}"
        );
        // Linear interpolation of the 50-Hz pressure: within h²/8·max|f''| (4.6e-3 hPa).
        let exact = (-2.0 + 1.5 * w.cos()) * HPA_CMH2O;
        assert!(
            (ppl[i] - exact).abs() < 5e-3,
            "ppl in cmH2O at {t}: {} vs {exact}",
            ppl[i]
        );
    }
    // Where the pressure was sampled, it is its sample exactly (no interpolation).
    let at = r.t.iter().position(|&t| (t - 0.4).abs() < 1e-12).unwrap();
    let exact = (-2.0 + 1.5 * (PI).cos()) * HPA_CMH2O;
    assert!((ppl[at] - exact).abs() < 1e-3);
    assert_eq!(r.annotated("f", "artefact").unwrap(), [(4.0, 5.5)]);
    assert_eq!(r.annotated("f", "APNEA").unwrap(), [(7.0, 9.0)]);
    let e = r.annotated("f", "sigh").unwrap_err().to_string();
    assert!(e.contains("'sigh' at 2.5 s has no duration"), "{e}");
}

#[test]
fn an_edfio_file_with_the_signals_names_needs_no_channel_map() {
    let r = Recording::read(&fixture("edfio_plain.edf")).unwrap();
    assert_eq!(r.t.len(), 600);
    let ppl = r.signal("ppl").unwrap();
    for (i, &t) in r.t.iter().enumerate() {
        assert!((t - i as f64 / 100.0).abs() < 1e-12);
        let w = 2.0 * PI * t / 0.6;
        assert!((r.vdot[i] - 20.0 * w.sin()).abs() <= 0.5 * 50.0 / 65535.0 * 1.001);
        assert!((ppl[i] - (-3.0 + w.cos())).abs() <= 0.5 * 5.0 / 65535.0 * 1.001);
    }
    assert!(r.annotations.is_empty());
}

/// The refusal of `bytes` as an error message.
fn refusal(bytes: &[u8]) -> String {
    Edf::parse(bytes).unwrap_err().to_string()
}

#[test]
fn broken_files_are_refused_naming_the_problem() {
    let good = bytes("edfio_plain.edf");
    // A truncated data record.
    let cut = &good[..good.len() - 10];
    assert!(matches!(
        Edf::parse(cut),
        Err(EdfError::Truncated {
            record: 12,
            records: 12,
            ..
        })
    ));
    assert!(refusal(cut).contains("truncated: data record 12 of 12"));
    // Corrupt header fields.
    let mut bad = good.clone();
    bad[252..256].copy_from_slice(b"x   ");
    assert!(refusal(&bad).contains("'number of signals': 'x' is not a whole number"));
    let mut bad = good.clone();
    bad[0..8].copy_from_slice(b"\xffBIOSEMI");
    assert!(refusal(&bad).contains("'version'"));
    let mut bad = good.clone();
    bad[184..192].copy_from_slice(b"1000    ");
    assert!(refusal(&bad).contains("differs from 256 × (1 + 2 signals) = 768"));
    assert!(refusal(&good[..100]).contains("fewer than the 256 of an EDF header"));
    // A missing channel and an unknown unit, through the recording.
    let path = fixture("pyedflib_mixed_rates.edf");
    let e = Recording::read_with(&path, &ChannelMap::parse("flow=Airflow").unwrap()).unwrap_err();
    assert!(
        e.to_string().contains(
            "no channel labelled 'Airflow' (for flow); the file's channels: Flow, Pes, Vol"
        ),
        "{e}"
    );
    let e = Recording::read_with(
        &path,
        &ChannelMap::parse("flow=Flow,ppl=Pes[furlong]").unwrap(),
    )
    .unwrap_err();
    assert!(
        e.to_string()
            .contains("unit 'furlong' not understood; use cmh2o, hpa"),
        "{e}"
    );
    // By name alone, `Flow` is the flow, and nothing else is a signal.
    let e = Recording::read(&path).unwrap_err().to_string();
    let expected = "no channel besides the flow: name ppl, vrc, vab or volume with --channels \
                    SIGNAL=LABEL (the file's other channels: Pes, Vol)";
    assert!(e.contains(expected), "{e}");
    let r = Recording::read_with(&path, &ChannelMap::parse("ppl=Pes").unwrap()).unwrap();
    assert_eq!(r.ignored_columns, ["Vol"]);
}

/// The shared estimates of `fit --json` on `args`.
fn estimates(args: &[&str]) -> Vec<(String, f64, f64)> {
    let (code, out, err) = neolung(args);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    (v["params"].as_array().unwrap().iter())
        .map(|p| {
            let (name, est, se) = (&p["name"], &p["estimate"], &p["std_error"]);
            (
                name.as_str().unwrap().to_string(),
                est.as_f64().unwrap(),
                se.as_f64().unwrap(),
            )
        })
        .collect()
}

#[test]
fn a_fit_from_the_edf_file_is_the_fit_from_its_csv() {
    let (edf, csv) = (fixture("lung_variable.edf"), fixture("lung_variable.csv"));
    let (edf, csv) = (edf.to_str().unwrap(), csv.to_str().unwrap());
    let channels = "flow=Flow,ppl=Paw-Pes,volume=Volume";
    let base = [
        "fit",
        "--scenario",
        "low-none",
        "--breathing",
        "detect",
        "--json",
    ];
    let from_csv = estimates(&[&base[..], &["--data", csv, "--exclude", "12,13"]].concat());
    let from_edf = estimates(
        &[
            &base[..],
            &[
                "--data",
                edf,
                "--channels",
                channels,
                "--exclude-annotations",
                "artefact",
            ],
        ]
        .concat(),
    );
    assert_eq!(from_csv.len(), from_edf.len());
    for ((name, a, se), (_, b, _)) in from_csv.iter().zip(&from_edf) {
        // 16-bit samples quantize the flow by 2e-3 ml/s against a noise of about 1 ml/s.
        assert!(
            (a - b).abs() < 0.05 * se,
            "{name}: {a} (csv) vs {b} (edf), SE {se}"
        );
    }
    // Without --channels, `Flow` and `Volume` are found by their names; `Paw-Pes` is not.
    let (code, _, err) = neolung(&[&base[..], &["--data", edf]].concat());
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("ignoring columns Paw-Pes"), "{err}");
    let wrong = ["--data", edf, "--channels", "flow=Airflow"];
    let (code, _, err) = neolung(&[&base[..], &wrong].concat());
    assert_ne!(code, 0);
    assert!(
        err.contains("no channel labelled 'Airflow' (for flow)"),
        "{err}"
    );
    let (code, _, err) = neolung(&[&base[..], &["--data", csv, "--channels", channels]].concat());
    assert_ne!(code, 0);
    assert!(
        err.contains("--channels names the channels of an EDF file"),
        "{err}"
    );
}

#[test]
fn a_problem_condition_reads_an_edf_file_as_fit_does() {
    let edf = fixture("lung_variable.edf");
    let dir = tempfile::tempdir().unwrap();
    let problem = dir.path().join("p.toml");
    let text = format!(
        "params = [\"gamma\", \"k\", \"Rum\", \"Rumult\", \"Amus\", \"dw\"]\n\n[[condition]]\n\
         id = \"one\"\nscenario = \"low-none\"\ndata = {:?}\n\
         channels = \"flow=Flow,ppl=Paw-Pes,volume=Volume\"\nexclude_annotations = [\"artefact\"]\n",
        edf.to_str().unwrap()
    );
    std::fs::write(&problem, text).unwrap();
    let (code, out, err) = neolung(&["fit", "--problem", problem.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{err}");
    let joint: serde_json::Value = serde_json::from_str(&out).unwrap();
    let single = estimates(&[
        "fit",
        "--scenario",
        "low-none",
        "--data",
        edf.to_str().unwrap(),
        "--channels",
        "flow=Flow,ppl=Paw-Pes,volume=Volume",
        "--exclude-annotations",
        "artefact",
        "--json",
    ]);
    let params = joint["fit"]["params"]
        .as_array()
        .or(joint["params"].as_array())
        .unwrap();
    for ((name, e, _), p) in single.iter().zip(params) {
        let j = p["estimate"].as_f64().unwrap();
        assert!((e - j).abs() <= 1e-8 * e.abs(), "{name}: {e} vs {j}");
    }
}
