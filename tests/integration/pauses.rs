//! Breathing with pauses, as preterm infants breathe: the active duration's exact sensitivity
//! against central differences and banded replays, pauses found and fitted in recordings made
//! with a known truth (periodic breathing, an apnea), and their report.

use neolung::breathing::generate::{Variability, variable};
use neolung::breathing::{Pattern, Waveform};
use neolung::model::ParametricModel;
use neolung::models::breathed::Breathable;
use neolung::models::catalogue::Catalogued;
use neolung::models::foster::Foster;
use neolung::models::lung::LungModel;
use neolung::models::lung::params::{ParamId, SHARED};
use neolung::models::lung::scenario::Scenario;
use neolung::models::lung::simulation::InitialPel;
use neolung::models::recording::{BreathingOptions, Source, fit_recording, synthesize};
use neolung::ode::Options;
use neolung::sens::{ad, fd};

fn grid(a: f64, b: f64, dt: f64) -> Vec<f64> {
    let n = ((b - a) / dt).round() as usize;
    (0..=n).map(|i| a + dt * i as f64).collect()
}

/// Three breaths, the second followed by a 2.5-s pause, then two more.
fn paused_pattern(w: Waveform) -> Pattern {
    let onsets = vec![0.0, 0.95, 1.9, 5.3, 6.25, 7.2];
    let active = vec![None, Some(0.9), None, None, None];
    Pattern::with_pauses(w, onsets, vec![3.4, 3.7, 3.2, 3.6, 3.5], 0.4, active).unwrap()
}

/// The active duration's exact sensitivity (and the onsets' and amplitudes' around a pause)
/// against central differences at two steps, for every waveform and two models.
#[test]
fn active_duration_sensitivities_match_central_differences() {
    let tight = Options::with_tolerances(1e-10, 1e-10);
    // Off the onsets, where the non-sine waveforms' kinks make the derivative one-sided.
    let t = grid(0.513, 7.0, 0.05);
    for w in Waveform::ALL {
        let lung = LungModel::scenario("low-none")
            .unwrap()
            .breathe(paused_pattern(w), 3.0);
        let foster = Foster::scenario("treated-cpap0")
            .unwrap()
            .breathe(paused_pattern(w), 3.0);
        check_against_central(&lung, &t, &tight, &format!("lung {w}"));
        check_against_central(&foster, &t, &tight, &format!("foster {w}"));
    }
}

fn check_against_central<M: ParametricModel<N>, const N: usize>(
    m: &M,
    t: &[f64],
    tight: &Options,
    what: &str,
) where
    neolung::model::StateCount<N>: neolung::model::Dispatch,
{
    let names = m.parameter_names();
    let at = |n: &str| names.iter().position(|x| x == n).unwrap();
    let wrt = [at("T1"), at("onset2"), at("onset1"), at("A1"), at("A2")];
    let exact = ad::sensitivities_at(m, &m.parameter_values(), &wrt, t, tight).unwrap();
    for step in [1e-5, 1e-6] {
        let mut opts = fd::FdOptions::central();
        opts.step = Some(step);
        let num = fd::sensitivities(m, &wrt, t, tight, &opts).unwrap();
        for (k, (ek, nk)) in exact.d.iter().zip(&num.d).enumerate() {
            for (j, name) in exact.params.iter().enumerate() {
                let scale = ek.iter().map(|r| r[j].abs()).fold(1e-9, f64::max);
                for (i, (e, n)) in ek.iter().zip(nk).enumerate() {
                    assert!(
                        (e[j] - n[j]).abs() < 2e-4 * scale,
                        "{what} {name} output {k} t={} step {step}: exact {} fd {}",
                        t[i],
                        e[j],
                        n[j]
                    );
                }
            }
        }
    }
    assert!(
        exact.d[0].iter().any(|r| r[0].abs() > 1e-3),
        "{what}: T1 acts on the flow"
    );
}

/// The banded replay through a long pause equals one replay of every direction.
#[test]
fn banded_sensitivities_through_a_pause_equal_full_replays() {
    let s = Scenario::LowNone;
    let v = Variability {
        pauses: vec![(2.2, 4.0), (8.1, 1.5)],
        ..Variability::default()
    };
    let pattern = variable(
        Waveform::LinearExponential,
        0.4,
        (0.0, 12.0),
        &v,
        &mut neolung::fit::rng(5, 0),
    )
    .unwrap();
    let m = LungModel::resolve(s, &s.params(), InitialPel::Published)
        .unwrap()
        .with_breathing(pattern, 3.0)
        .with_relative_volume();
    let actives = (m.parameter_names().iter())
        .filter(|n| {
            n.strip_prefix('T')
                .is_some_and(|k| k.parse::<usize>().is_ok())
        })
        .count();
    assert_eq!(actives, 2, "{:?}", m.parameter_names());
    crate::breathing::banded_equals_full_replays(&m, &grid(0.0, 12.0, 0.01));
}

/// Periodic breathing (pauses of 3.5 … 6 s between clusters of breaths) and a 12-s apnea, 2 %
/// noise, every waveform: the shared estimates within 3 SE of the truth, the residual SD within
/// 10 % of the noise, every pause of ≥ 3 s found within 50 ms at each end, the apneas and the
/// periodic breathing reported.
#[test]
fn fits_recover_the_truth_through_pauses() {
    let s = Scenario::LowNone;
    let mut truth = s.params();
    truth
        .set(ParamId::gamma, 0.9 * truth.get(ParamId::gamma))
        .unwrap();
    let nominal = s.params();
    let lung = |p| LungModel::resolve(s, p, InitialPel::Published).unwrap();
    for (seed, w) in Waveform::ALL.into_iter().enumerate() {
        let v = Variability {
            pauses: vec![(6.5, 3.5), (16.0, 4.8), (27.0, 6.0), (40.0, 12.0)],
            ..Variability::default()
        };
        let phi = 0.38;
        let rng = &mut neolung::fit::rng(60 + seed as u64, 0);
        let pattern = variable(w, phi, (-0.41, 58.5), &v, rng).unwrap();
        let rec = synthesize(
            &lung(&truth),
            &pattern,
            (0.0, 58.0),
            0.01,
            0.02,
            &["flow", "ppl", "volume"],
            20 + seed as u64,
        )
        .unwrap();
        let opts = BreathingOptions::new(Source::detect(), w, ParamId::indices(&SHARED));
        let fit = fit_recording(&lung(&nominal), &rec, &opts).unwrap();
        let r = fit.shared_result();
        assert!(r.converged, "{w}: {:?}", r.status);
        assert!((r.sigma - 0.02).abs() < 0.002, "{w}: sigma {}", r.sigma);
        for p in &r.params {
            let z = (p.estimate - truth.get(ParamId::from_name(&p.name).unwrap())) / p.std_error;
            assert!(z.abs() < 3.0, "{w} {}: z = {z}", p.name);
        }
        let truth_pauses: Vec<(f64, f64)> = (0..pattern.breaths())
            .filter(|&i| pattern.pause(i).unwrap() >= 3.0)
            .map(|i| {
                let on = pattern.onsets()[i];
                (
                    on + pattern.active_duration(i).unwrap(),
                    pattern.onsets()[i + 1],
                )
            })
            .filter(|&(a, b)| a > fit.breathing.window.0 && b < fit.breathing.window.1)
            .collect();
        assert_eq!(truth_pauses.len(), 4, "{w}: {truth_pauses:?}");
        let found: Vec<(f64, f64)> = (fit.breathing.apneas.iter())
            .map(|a| (a.start, a.end))
            .collect();
        assert_eq!(
            found.len(),
            truth_pauses.len(),
            "{w}: {found:?} vs {truth_pauses:?}"
        );
        for (f, t) in found.iter().zip(&truth_pauses) {
            assert!(
                (f.0 - t.0).abs() < 0.05 && (f.1 - t.1).abs() < 0.05,
                "{w}: pause {f:?} vs {t:?}"
            );
        }
        assert!(
            fit.breathing.apneas.iter().any(|a| a.duration > 11.0),
            "{w}: the apnea"
        );
        let pb = &fit.breathing.periodic_breathing;
        assert_eq!(pb.episodes.len(), 1, "{w}: {pb:?}");
        assert_eq!(pb.episodes[0].pauses, 4, "{w}: {pb:?}");
        if w.uses_phi() {
            let f = fit.breathing.inspiratory_fraction;
            let se = fit.breathing.inspiratory_fraction_se.unwrap();
            assert!(((f - phi) / se).abs() < 3.0, "{w}: phi {f} ± {se}");
        }
    }
}

/// Breaths marked with their active durations fit as detected ones do, and a breathing file
/// with a pause's interval but no duration is refused.
#[test]
fn marked_durations_give_the_pauses() {
    let s = Scenario::LowNone;
    let m = LungModel::resolve(s, &s.params(), InitialPel::Published).unwrap();
    let v = Variability {
        pauses: vec![(3.3, 4.5)],
        ..Variability::default()
    };
    let pattern = variable(
        Waveform::Sine,
        0.4,
        (-0.3, 12.5),
        &v,
        &mut neolung::fit::rng(8, 0),
    )
    .unwrap();
    let rec = synthesize(&m, &pattern, (0.0, 12.0), 0.01, 0.01, &["flow", "ppl"], 3).unwrap();
    let mut text = String::from("onset,duration\n");
    for (i, t) in pattern.onsets().iter().enumerate() {
        let d = pattern.active_durations().get(i).copied().flatten();
        text.push_str(&format!(
            "{t},{}\n",
            d.map_or(String::new(), |d| d.to_string())
        ));
    }
    let marked = neolung::breathing::file::Marked::parse("b.csv", &text).unwrap();
    let opts = BreathingOptions::new(
        Source::Marked(marked),
        Waveform::Sine,
        ParamId::indices(&SHARED),
    );
    let fit = fit_recording(&m, &rec, &opts).unwrap();
    assert!(fit.result.converged);
    let paused: Vec<_> = fit
        .breathing
        .breaths
        .iter()
        .filter(|b| b.pause > 0.0)
        .collect();
    assert_eq!(paused.len(), 1);
    assert!((paused[0].pause - 4.5).abs() < 0.05, "{}", paused[0].pause);
    let plain = text.replace(",\n", "\n").replace("onset,duration", "onset");
    let plain: String = plain
        .lines()
        .map(|l| l.split(',').next().unwrap().to_string() + "\n")
        .collect();
    let e = neolung::breathing::file::Marked::parse("b.csv", &plain)
        .unwrap_err()
        .to_string();
    assert!(e.contains("longer than"), "{e}");
}

/// At rest in a long pause the flow sits at 0, where R_u,mult switches the resistance: the
/// solve goes through (it used to flip branches there until the step limit).
#[test]
fn a_long_pause_at_rest_solves_with_a_switched_resistance() {
    let s = Scenario::LowNone;
    let mut p = s.params();
    p.set(ParamId::from_name("Rumult").unwrap(), 1.6).unwrap();
    let onsets = vec![0.0, 1.0, 31.0, 32.0];
    let active = vec![None, Some(1.0), None];
    let pattern = Pattern::with_pauses(Waveform::Sine, onsets, vec![3.5; 3], 0.4, active).unwrap();
    let m = LungModel::resolve(s, &p, InitialPel::Published)
        .unwrap()
        .with_breathing(pattern, 3.0);
    let t = grid(0.0, 32.0, 0.01);
    let sol = neolung::model::solve(&m, &m.parameter_values(), &t, &Options::default()).unwrap();
    assert!(sol.stats.steps < 20_000, "{} steps", sol.stats.steps);
    assert!(sol.observables[0][2500].abs() < 1e-3, "the flow at rest");
}
