//! Problem files of every model: foster's treated infant at CPAP 0 and 6 breathing variably,
//! taa from flow and the inductance bands in a PEtab table, regular and breathing conditions in
//! one problem, and one condition against the single fits it must equal.

use super::cli::neolung;
use neolung::breathing::Waveform;
use neolung::breathing::generate::Variability;
use neolung::data::Recording;
use neolung::fit::{self, Noise};
use neolung::models::catalogue::Catalogued;
use neolung::models::foster::Foster;
use neolung::models::problem::{AnyProblem, ProblemFit, ProblemOptions};
use neolung::models::recording::{
    BreathingOptions, PatternSource, Source, fit_recording, pattern, synthesize,
};
use neolung::models::taa::Taa;
use std::fmt::Write as _;
use std::path::Path;

/// `t`, `flow` and the recording's signals as a CSV file.
fn write_recording(path: &Path, r: &Recording) {
    let names: Vec<&str> = r.signals.iter().map(|s| s.name).collect();
    let mut s = format!("t,flow,{}\n", names.join(","));
    for (i, t) in r.t.iter().enumerate() {
        let cells: Vec<String> = (r.signals.iter())
            .map(|sig| sig.values[i].to_string())
            .collect();
        writeln!(s, "{t},{},{}", r.vdot[i], cells.join(",")).unwrap();
    }
    std::fs::write(path, s).unwrap();
}

/// A neolung-made recording of foster's `scenario` breathing variably for 12 s (2 % noise).
fn variable_recording(scenario: &str, signals: &[&str], seed: u64) -> Recording {
    let m = Foster::scenario(scenario).unwrap();
    let source = PatternSource::Variable(Variability::default());
    let p = pattern(&source, Waveform::Sine, 0.4, &m, (0.0, 12.0), seed).unwrap();
    synthesize(&m, &p, (0.0, 12.0), 0.01, 0.02, signals, seed).unwrap()
}

fn value<M: Catalogued<N>, const N: usize>(scenario: &str, name: &str) -> f64 {
    let values = M::table().scenario_values(scenario).unwrap();
    values[M::table().index(name).unwrap()]
}

/// Every mechanics estimate within 3 SE of `truth`, each SE under 20 %.
fn recovers(fit: &ProblemFit, truth: impl Fn(&str) -> f64) {
    let all: Vec<String> = (fit.mechanics_result().params.iter())
        .map(|p| {
            format!(
                "{} {} ± {} ({})",
                p.name,
                p.estimate,
                p.std_error,
                truth(&p.name)
            )
        })
        .chain(
            fit.conditions
                .iter()
                .map(|c| format!("{}: sd {}", c.id, c.fit.residual_sd)),
        )
        .collect();
    assert!(fit.result.converged, "{:?}: {all:?}", fit.result.status);
    for p in &fit.mechanics_result().params {
        let t = truth(&p.name);
        let z = (p.estimate - t) / p.std_error;
        assert!(
            z.abs() < 3.0 && p.std_error < 0.2 * t.abs(),
            "{}: {} ± {} against {t} (z = {z}); {all:?}",
            p.name,
            p.estimate,
            p.std_error
        );
    }
}

const FOSTER_TWO: &str = r#"
model = "foster"
params = ["k", "TLC", "nu", "Rum"]

[[condition]]
id = "cpap0"
scenario = "treated-cpap0"
data = "cpap0.csv"
breathing = "detect"

[[condition]]
id = "cpap6"
scenario = "treated-cpap6"
data = "cpap6.csv"
breathing = "detect"

[start]
k = 0.08
TLC = 55
nu = 0.3
Rum = 16
"#;

#[test]
fn fosters_treated_infant_at_cpap_0_and_6_breathing_variably_is_fitted_jointly() {
    let dir = tempfile::tempdir().unwrap();
    let signals = ["flow", "ppl", "volume"];
    for (id, seed) in [("cpap0", 11), ("cpap6", 12)] {
        let scenario = format!("treated-{id}");
        let rec = variable_recording(&scenario, &signals, seed);
        write_recording(&dir.path().join(format!("{id}.csv")), &rec);
    }
    std::fs::write(dir.path().join("p.toml"), FOSTER_TWO).unwrap();
    let problem = AnyProblem::read(&dir.path().join("p.toml")).unwrap();
    assert_eq!(problem.model(), "foster");
    let fit = problem.fit(&ProblemOptions::default()).unwrap();
    assert_eq!(fit.model, "foster");
    recovers(&fit, |name| value::<Foster, 4>("treated-cpap0", name));
    for c in &fit.conditions {
        let b = c.breathing.as_ref().unwrap();
        assert!(
            b.breaths.len() >= 8,
            "{}: {} breaths",
            c.id,
            b.breaths.len()
        );
        assert!(
            (c.fit.residual_sd - 0.02).abs() < 0.005,
            "{}",
            c.fit.residual_sd
        );
    }
    // The columns: the shared mechanics, then each condition's φ, onsets and amplitudes.
    assert_eq!(fit.spec.names[..4], ["k", "TLC", "nu", "Rum"]);
    assert!(fit.spec.names[4..].iter().all(|n| n.contains('@')));
    // The joint fit pins the shared mechanics down better than either recording alone.
    let k_se = fit.result.params[0].std_error;
    for (id, seed) in [("cpap0", 11), ("cpap6", 12)] {
        let scenario = format!("treated-{id}");
        let m = Foster::scenario(&scenario).unwrap();
        let rec = Recording::read(&dir.path().join(format!("{id}.csv"))).unwrap();
        let shared = ["k", "TLC", "nu", "Rum"].map(|n| Foster::fittable(n).unwrap());
        let opts = BreathingOptions::new(Source::detect(), Waveform::Sine, shared.to_vec());
        let single = fit_recording(&m, &rec, &opts).unwrap();
        assert!(single.result.converged, "{id} (seed {seed})");
        assert!(k_se < single.result.params[0].std_error, "{id}");
    }
}

#[test]
fn one_breathing_condition_is_the_breath_by_breath_fit_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let rec = variable_recording("treated-cpap6", &["flow", "ppl"], 5);
    write_recording(&dir.path().join("r.csv"), &rec);
    let text = "model = \"foster\"\nparams = [\"k\", \"Rum\"]\n[[condition]]\nid = \"a\"\n\
                scenario = \"treated-cpap6\"\ndata = \"r.csv\"\nbreathing = \"detect\"\n";
    std::fs::write(dir.path().join("p.toml"), text).unwrap();
    let fit = (AnyProblem::read(&dir.path().join("p.toml")).unwrap())
        .fit(&ProblemOptions::default())
        .unwrap();
    let shared = ["k", "Rum"].map(|n| Foster::fittable(n).unwrap());
    let opts = BreathingOptions::new(Source::detect(), Waveform::Sine, shared.to_vec());
    let m = Foster::scenario("treated-cpap6").unwrap();
    let single = fit_recording(
        &m,
        &Recording::read(&dir.path().join("r.csv")).unwrap(),
        &opts,
    )
    .unwrap();
    assert_eq!(fit.result.params.len(), single.result.params.len());
    for (a, b) in fit.result.params.iter().zip(&single.result.params) {
        assert_eq!(a.estimate, b.estimate, "{}", b.name);
        assert_eq!(a.std_error, b.std_error, "{}", b.name);
    }
    assert_eq!(fit.result.cost, single.result.cost);
}

/// Regular-drive pseudo-data of `model` on breaths 3 to 2 + `breaths`, each of its recordable
/// signals.
fn regular_recording<M: Catalogued<N>, const N: usize>(
    model: &M,
    breaths: f64,
    seed: u64,
) -> Recording {
    let m = model.clone().recording();
    let period = m.period();
    let window = (2.0 * period, (2.0 + breaths) * period);
    let times = neolung::models::analysis::analysis_times(window);
    let obs = fit::pseudo_data(
        &m,
        &times,
        window,
        0.02,
        Noise::Additive,
        &Default::default(),
        &mut fit::rng(seed, 0),
    )
    .unwrap();
    Recording::from_observations(obs, M::RECORDABLE)
}

#[test]
fn regular_and_breathing_conditions_mix_in_one_problem() {
    let dir = tempfile::tempdir().unwrap();
    let breathing = variable_recording("treated-cpap0", &["flow", "ppl"], 3);
    write_recording(&dir.path().join("b.csv"), &breathing);
    let regular = regular_recording(&Foster::scenario("treated-cpap6").unwrap(), 2.0, 4);
    write_recording(&dir.path().join("r.csv"), &regular);
    let text = "model = \"foster\"\nparams = [\"k\", \"TLC\", \"Rum\"]\n\
                [[condition]]\nid = \"b\"\nscenario = \"treated-cpap0\"\ndata = \"b.csv\"\nbreathing = \"detect\"\n\
                [[condition]]\nid = \"r\"\nscenario = \"treated-cpap6\"\ndata = \"r.csv\"\n";
    std::fs::write(dir.path().join("p.toml"), text).unwrap();
    let fit = (AnyProblem::read(&dir.path().join("p.toml")).unwrap())
        .fit(&ProblemOptions::default())
        .unwrap();
    recovers(&fit, |name| value::<Foster, 4>("treated-cpap0", name));
    let [b, r] = fit.conditions.as_slice() else {
        panic!("two conditions")
    };
    assert!(b.breathing.is_some() && r.breathing.is_none());
    // The regular condition fits breaths 3 and 4 of its own period.
    let period = Foster::scenario("treated-cpap6").unwrap().period();
    assert!((r.window.0 - 2.0 * period).abs() < 0.011, "{:?}", r.window);
    assert_eq!(r.fit.samples, regular.t.len());
}

#[test]
fn taa_is_fitted_jointly_from_flow_and_the_bands_in_a_petab_table() {
    let dir = tempfile::tempdir().unwrap();
    let mut table = String::from("observableId\tsimulationConditionId\ttime\tmeasurement\n");
    for (id, scenario, seed) in [("rest", "baseline", 1), ("fast", "high-rr", 2)] {
        let rec = regular_recording(&Taa::scenario(scenario).unwrap(), 8.0, seed);
        for name in ["flow", "vrc", "vab"] {
            let values = match name {
                "flow" => &rec.vdot[..],
                other => rec.signal(other).unwrap(),
            };
            for (t, v) in rec.t.iter().zip(values) {
                writeln!(table, "{name}\t{id}\t{t}\t{v}").unwrap();
            }
        }
    }
    std::fs::write(dir.path().join("m.tsv"), table).unwrap();
    let text = "model = \"taa\"\nparams = [\"Apic\", \"Rum\", \"mrc\"]\nper_condition = [\"Amus\"]\n\
                measurements = \"m.tsv\"\n\
                [[condition]]\nid = \"rest\"\nscenario = \"baseline\"\n\
                [[condition]]\nid = \"fast\"\nscenario = \"high-rr\"\n";
    std::fs::write(dir.path().join("p.toml"), text).unwrap();
    let problem = AnyProblem::read(&dir.path().join("p.toml")).unwrap();
    let fit = problem.fit(&ProblemOptions::default()).unwrap();
    assert_eq!(
        fit.spec.names,
        ["Apic", "Rum", "mrc", "Amus@rest", "Amus@fast"]
    );
    recovers(&fit, |name| match name.split_once('@') {
        Some((n, "fast")) => value::<Taa, 5>("high-rr", n),
        Some((n, _)) => value::<Taa, 5>("baseline", n),
        None => value::<Taa, 5>("baseline", name),
    });
    for c in &fit.conditions {
        let observed: Vec<&str> = c
            .fit
            .residual_sd_by_observable
            .keys()
            .map(|s| s.as_str())
            .collect();
        assert_eq!(observed, ["Vab", "Vdot", "Vrc"], "{}", c.id);
    }
    // A P_pl row is taa's; an observable taa does not have is refused, naming the known ones.
    let bad = std::fs::read_to_string(dir.path().join("m.tsv")).unwrap() + "VA\trest\t9\t1\n";
    std::fs::write(dir.path().join("m.tsv"), bad).unwrap();
    let e = AnyProblem::read(&dir.path().join("p.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("unknown observable 'VA' (known: flow, ppl, vrc, vab, volume)"),
        "{e}"
    );
}

#[test]
fn the_command_line_fits_and_profiles_any_models_problem() {
    let example = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/problem/foster-two-cpap.toml"
    );
    let (code, stdout, stderr) = neolung(&["fit", "--problem", example, "--json"]);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["model"], "foster");
    assert_eq!(v["conditions"][1]["scenario"], "treated-cpap6");
    let lib = (AnyProblem::read(Path::new(example)).unwrap())
        .fit(&ProblemOptions::default())
        .unwrap();
    let est = |k: usize| v["params"][k]["estimate"].as_f64().unwrap();
    assert_eq!(est(0), lib.result.params[0].estimate);
    let args = [
        "profile",
        "--problem",
        example,
        "--profile-params",
        "Rum",
        "--json",
    ];
    let (code, stdout, stderr) = neolung(&args);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let p = &v["profiles"][0];
    assert_eq!(p["name"], "Rum");
    let (lo, hi) = (
        p["profile_low"].as_f64().unwrap(),
        p["profile_high"].as_f64().unwrap(),
    );
    assert!(lo < est(3) && est(3) < hi, "{lo} {} {hi}", est(3));
    // The file's model and --model must agree.
    let (code, _, stderr) = neolung(&["fit", "--model", "taa", "--problem", example]);
    assert_ne!(code, 0);
    assert!(stderr.contains("for model foster, not taa"), "{stderr}");
    let (code, _, stderr) = neolung(&["fit", "--model", "foster", "--problem", example]);
    assert_eq!(code, 0, "{stderr}");
}

#[test]
fn a_study_of_another_model_recovers_its_truth_at_any_thread_count_and_from_the_command_line() {
    use neolung::models::study::{StudyConfig, run};
    let mut cfg = StudyConfig::default();
    cfg.model = "foster".into();
    cfg.scenarios = vec!["treated-cpap6".into()];
    cfg.noise_levels = vec![0.02];
    cfg.realizations = 4;
    cfg.fitted = vec!["Amus".into(), "k".into()];
    cfg.seed = 5;
    let one = run(
        &{
            let mut o = cfg.clone();
            o.threads = Some(1);
            o
        },
        &|| {},
    )
    .unwrap();
    let two = run(
        &{
            let mut o = cfg.clone();
            o.threads = Some(2);
            o
        },
        &|| {},
    )
    .unwrap();
    let row = &one.summary[0];
    assert_eq!((row.scenario, row.converged), ("treated-cpap6", 4));
    for k in 0..2 {
        assert!(
            row.mean_rel_error[k] < 0.05,
            "{}: {}",
            row.params[k],
            row.mean_rel_error[k]
        );
    }
    let estimates = |r: &neolung::models::study::StudyResult| -> Vec<f64> {
        (r.fits.iter())
            .flat_map(|f| f.result.as_ref().unwrap().params.iter().map(|p| p.estimate))
            .collect()
    };
    assert_eq!(estimates(&one), estimates(&two));
    let args = [
        "study",
        "--model",
        "foster",
        "--scenario",
        "treated-cpap6",
        "--params",
        "Amus,k",
        "--noise",
        "0.02",
        "--realizations",
        "4",
        "--seed",
        "5",
        "--json",
    ];
    let (code, stdout, stderr) = neolung(&args);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let cli: Vec<f64> = (v["fits"].as_array().unwrap().iter())
        .flat_map(|f| {
            f["params"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| p["estimate"].as_f64().unwrap())
        })
        .collect();
    assert_eq!(cli, estimates(&one));
    assert_eq!(v["summary"][0]["scenario"], "treated-cpap6");
    // taa has no default parameters; a lung scenario is not foster's.
    let (code, _, stderr) = neolung(&["study", "--model", "taa", "--realizations", "1"]);
    assert_ne!(code, 0);
    assert!(stderr.contains("name them with --params"), "{stderr}");
    let (code, _, stderr) = neolung(&["study", "--model", "foster", "--scenario", "high-none"]);
    assert_ne!(code, 0);
    assert!(stderr.contains("unknown scenario 'high-none'"), "{stderr}");
}
