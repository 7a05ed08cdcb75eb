//! The plausibility warnings of a breath-by-breath fit, on recordings whose fault is known: pure
//! noise, a pause taken into one breath, a waveform the fit does not have, a flow in the wrong
//! unit; and none on a recording the model could have made.

use neolung::breathing::Waveform;
use neolung::breathing::detect::DetectOptions;
use neolung::breathing::generate::{Variability, variable};
use neolung::data::{Recording, Signal};
use neolung::models::lung::LungModel;
use neolung::models::lung::params::{ParamId, SHARED};
use neolung::models::lung::scenario::Scenario;
use neolung::models::lung::simulation::InitialPel;
use neolung::models::plausibility::Implausible;
use neolung::models::recording::{BreathingOptions, Source, fit_recording, synthesize};
use rand_distr::{Distribution, StandardNormal};

fn lung() -> LungModel {
    let p = Scenario::LowNone.params();
    LungModel::resolve(Scenario::LowNone, &p, InitialPel::Published).unwrap()
}

/// A 24-s recording of the lung breathing `waveform` with variability `v`, 2 % noise.
fn recording(waveform: Waveform, v: &Variability, seed: u64) -> Recording {
    let mut rng = neolung::fit::rng(seed, 0);
    let pattern = variable(waveform, 0.4, (-0.37, 24.5), v, &mut rng).unwrap();
    let signals = ["flow", "ppl", "volume"];
    synthesize(&lung(), &pattern, (0.0, 24.0), 0.01, 0.02, &signals, seed).unwrap()
}

fn options(source: Source, waveform: Waveform) -> BreathingOptions {
    BreathingOptions::new(source, waveform, ParamId::indices(&SHARED))
}

fn warnings(rec: &Recording, opts: &BreathingOptions) -> Vec<Implausible> {
    fit_recording(&lung(), rec, opts)
        .unwrap()
        .breathing
        .warnings
}

#[test]
fn a_recording_the_model_could_make_warns_of_nothing() {
    let rec = recording(Waveform::Sine, &Variability::default(), 3);
    let w = warnings(&rec, &options(Source::detect(), Waveform::Sine));
    assert!(w.is_empty(), "{w:?}");
}

#[test]
fn pure_noise_is_no_infants_breathing() {
    let mut rng = neolung::fit::rng(11, 0);
    let mut noise = |scale: f64| -> Vec<f64> {
        (0..3000)
            .map(|_| scale * Distribution::<f64>::sample(&StandardNormal, &mut rng))
            .collect()
    };
    let t: Vec<f64> = (0..3000).map(|i| 0.01 * i as f64).collect();
    let (flow, ppl, volume) = (noise(10.0), noise(0.5), noise(1.0));
    let signals = vec![
        Signal {
            name: "ppl",
            values: ppl,
        },
        Signal {
            name: "volume",
            values: volume,
        },
    ];
    let rec = Recording::from_columns("noise", t, flow, signals).unwrap();
    let fit = fit_recording(&lung(), &rec, &options(Source::detect(), Waveform::Sine));
    // Detection may refuse noise outright; where it fits, it must say the breathing is not.
    if let Ok(fit) = fit {
        let w = &fit.breathing.warnings;
        assert!(
            w.iter()
                .any(|w| matches!(w, Implausible::Rate { per_minute, .. } if *per_minute > 120.0)),
            "{w:?}"
        );
        assert!(
            w.iter()
                .any(|w| matches!(w, Implausible::TidalVolume { .. })),
            "{w:?}"
        );
    }
}

#[test]
fn a_pause_taken_into_one_breath_is_named() {
    let v = Variability {
        pauses: vec![(11.0, 3.0)],
        ..Variability::default()
    };
    let rec = recording(Waveform::Sine, &v, 5);
    // Pause detection off: the pause becomes part of the breath before it.
    let mut detect = DetectOptions::default();
    detect.min_pause = 1e3;
    let w = warnings(&rec, &options(Source::Detect(detect), Waveform::Sine));
    let long: Vec<_> = w
        .iter()
        .filter(|w| matches!(w, Implausible::LongBreath { .. }))
        .collect();
    assert_eq!(long.len(), 1, "{w:?}");
    let Implausible::LongBreath {
        onset,
        active_duration,
        ..
    } = long[0]
    else {
        unreachable!()
    };
    assert!(
        *onset < 11.0 && onset + active_duration > 14.0,
        "{onset} + {active_duration}"
    );
    // With pauses detected, the same recording is plausible.
    let w = warnings(&rec, &options(Source::detect(), Waveform::Sine));
    assert!(w.is_empty(), "{w:?}");
}

#[test]
fn a_waveform_the_fit_does_not_have_leaves_residuals_above_the_noise() {
    let rec = recording(Waveform::ParabolicExponential, &Variability::default(), 7);
    let w = warnings(&rec, &options(Source::detect(), Waveform::Sine));
    assert!(
        w.iter().any(|w| matches!(w, Implausible::Residual { .. })),
        "{w:?}"
    );
    let right = options(Source::detect(), Waveform::ParabolicExponential);
    let w = warnings(&rec, &right);
    assert!(
        !w.iter().any(|w| matches!(w, Implausible::Residual { .. })),
        "{w:?}"
    );
}

#[test]
fn a_flow_in_litres_read_as_millilitres_gives_tiny_breaths() {
    let mut rec = recording(Waveform::Sine, &Variability::default(), 9);
    for f in &mut rec.vdot {
        *f /= 1000.0;
    }
    let w = warnings(&rec, &options(Source::detect(), Waveform::Sine));
    let found = w.iter().find_map(|w| match w {
        Implausible::TidalVolume {
            median_ml,
            model_ml,
        } => Some((*median_ml, *model_ml)),
        _ => None,
    });
    let (median, model) = found.unwrap_or_else(|| panic!("{w:?}"));
    assert!(
        median < 0.01 && (4.0..8.0).contains(&model),
        "{median} vs {model}"
    );
}
