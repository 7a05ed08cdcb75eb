//! Several conditions of one infant: joint fits of recordings made with a known truth, the
//! single-condition problem against today's fit, the PEtab table against the CSV files, the
//! design's predictions against a study of joint fits and against finite differences, and the
//! refusals of bad problems and candidates.

use super::cli::neolung;
use super::fitting::pseudo_recording;
use neolung::data::Recording;
use neolung::fit::{FitSpec, JacobianKind, fit};
use neolung::ident::design::{Block, Criterion, evaluate, scaled_rows};
use neolung::model::ParametricModel;
use neolung::models::design::{self, predict, predict_all, study};
use neolung::models::lung::LungModel;
use neolung::models::lung::params::ParamId;
use neolung::models::lung::params::SHARED;
use neolung::models::lung::scenario::Scenario;
use neolung::models::lung::simulation::InitialPel;
use neolung::models::problem::{self, ProblemOptions, fit_problem};
use neolung::sens::fd::{self, FdOptions};
use std::fmt::Write as _;
use std::path::Path;

fn write_csv(path: &Path, r: &Recording) {
    let mut s = String::from("t,flow,ppl\n");
    for ((t, f), p) in r.t.iter().zip(&r.vdot).zip(r.signal("ppl").unwrap()) {
        writeln!(s, "{t},{f},{p}").unwrap();
    }
    std::fs::write(path, s).unwrap();
}

/// Pseudo-data of the paper (2 % noise, t = 2.00 … 3.99 s) of `s`, written to `dir/name.csv`.
fn recording(dir: &Path, name: &str, s: Scenario, stream: u64) -> Recording {
    let r = pseudo_recording(s, 0.02, 31, stream);
    write_csv(&dir.join(format!("{name}.csv")), &r);
    r
}

const TWO: &str = r#"
params = ["gamma", "k", "Rum", "Rumult", "dw"]
per_condition = ["Amus"]

[[condition]]
id = "none"
scenario = "high-none"
data = "none.csv"

[[condition]]
id = "cpap"
scenario = "high-cpap"
data = "cpap.csv"
"#;

fn two_condition_dir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    recording(dir.path(), "none", Scenario::HighNone, 0);
    recording(dir.path(), "cpap", Scenario::HighCpap, 1);
    std::fs::write(dir.path().join("two.toml"), TWO).unwrap();
    dir
}

/// The single fit of a recording of `s` with the shared mechanics and A_mus.
fn single_se_gamma(s: Scenario, rec: &Recording) -> f64 {
    let model = LungModel::resolve(s, &s.params(), InitialPel::Published).unwrap();
    let mut fitted = SHARED.to_vec();
    fitted.push(ParamId::Amus);
    let mut spec = FitSpec::new(&model, &ParamId::indices(&fitted), JacobianKind::Ad);
    spec.truth_known = false;
    let r = fit(&model, &spec, &rec.observations()).unwrap();
    assert!(r.converged);
    r.params[0].std_error / r.params[0].estimate
}

#[test]
fn a_joint_fit_of_two_conditions_recovers_the_truth_and_pins_gamma_down() {
    let dir = two_condition_dir();
    let problem = problem::read::<LungModel, 4>(&dir.path().join("two.toml")).unwrap();
    let fit = fit_problem(&problem, &ProblemOptions::default()).unwrap();
    let r = &fit.result;
    assert!(r.converged, "{:?}", r.status);
    let names: Vec<&str> = r.params.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "gamma",
            "k",
            "Rum",
            "Rumult",
            "dw",
            "Amus@none",
            "Amus@cpap"
        ]
    );
    let truth = |name: &str| match name.split_once('@') {
        Some((_, "none")) => Scenario::HighNone.params().get(ParamId::Amus),
        Some(_) => Scenario::HighCpap.params().get(ParamId::Amus),
        None => Scenario::HighNone
            .params()
            .get(ParamId::from_name(name).unwrap()),
    };
    for p in &r.params {
        let z = (p.estimate - truth(&p.name)) / p.std_error;
        assert!(
            z.abs() < 3.0,
            "{}: {} ± {} (z = {z})",
            p.name,
            p.estimate,
            p.std_error
        );
    }
    // Each condition's residual SD is about the 2 % noise.
    for c in &fit.conditions {
        assert_eq!(c.fit.samples, 200);
        assert!(
            (c.fit.residual_sd - 0.02).abs() < 0.01,
            "{}: {}",
            c.id,
            c.fit.residual_sd
        );
    }
    let joint = r.params[0].std_error / r.params[0].estimate;
    let none = single_se_gamma(
        Scenario::HighNone,
        &Recording::read(&dir.path().join("none.csv")).unwrap(),
    );
    let cpap = single_se_gamma(
        Scenario::HighCpap,
        &Recording::read(&dir.path().join("cpap.csv")).unwrap(),
    );
    assert!(
        joint < none && joint < cpap,
        "joint {joint}, none {none}, cpap {cpap}"
    );
    assert!(
        joint < 0.5 * none.min(cpap),
        "joint {joint}, none {none}, cpap {cpap}"
    );
}

#[test]
fn one_condition_is_todays_fit_and_the_petab_table_is_its_csv() {
    let dir = two_condition_dir();
    let one = r#"
params = ["gamma", "k", "Rum", "Rumult", "Amus", "dw"]
[[condition]]
id = "none"
scenario = "high-none"
data = "none.csv"
"#;
    std::fs::write(dir.path().join("one.toml"), one).unwrap();
    let p = |f: &str| dir.path().join(f).to_str().unwrap().to_string();
    let (code, a, e) = neolung(&["fit", "--problem", &p("one.toml"), "--json"]);
    assert_eq!(code, 0, "{e}");
    let (code, b, e) = neolung(&[
        "fit",
        "--scenario",
        "high-none",
        "--data",
        &p("none.csv"),
        "--json",
    ]);
    assert_eq!(code, 0, "{e}");
    let (a, b): (serde_json::Value, serde_json::Value) = (
        serde_json::from_str(&a).unwrap(),
        serde_json::from_str(&b).unwrap(),
    );
    for key in ["params", "cost", "iterations", "correlation", "sigma"] {
        assert_eq!(a[key], b[key], "{key}");
    }
    assert_eq!(a["conditions"][0]["id"], "none");

    // The same two recordings as a PEtab measurement table (tab-separated, rows shuffled by
    // observable, an extra PEtab column): the same joint fit.
    let mut table =
        String::from("observableId\tsimulationConditionId\ttime\tmeasurement\tnoiseParameters\n");
    for (id, file) in [("cpap", "cpap.csv"), ("none", "none.csv")] {
        let r = Recording::read(&dir.path().join(file)).unwrap();
        for (obs, v) in [("ppl", r.signal("ppl").unwrap()), ("flow", &r.vdot[..])] {
            for (t, y) in r.t.iter().zip(v) {
                writeln!(table, "{obs}\t{id}\t{t}\t{y}\t0.02").unwrap();
            }
        }
    }
    std::fs::write(dir.path().join("m.tsv"), table).unwrap();
    let petab = TWO
        .replace("data = \"none.csv\"\n", "")
        .replace("data = \"cpap.csv\"\n", "")
        .replace(
            "per_condition = [\"Amus\"]\n",
            "per_condition = [\"Amus\"]\nmeasurements = \"m.tsv\"\n",
        );
    std::fs::write(dir.path().join("petab.toml"), petab).unwrap();
    let (code, x, e) = neolung(&["fit", "--problem", &p("two.toml"), "--json"]);
    assert_eq!(code, 0, "{e}");
    let (code, y, e) = neolung(&["fit", "--problem", &p("petab.toml"), "--json"]);
    assert_eq!(code, 0, "{e}");
    assert!(e.contains("ignoring columns noiseParameters"), "{e}");
    let (x, y): (serde_json::Value, serde_json::Value) = (
        serde_json::from_str(&x).unwrap(),
        serde_json::from_str(&y).unwrap(),
    );
    assert_eq!(x["params"], y["params"]);
    assert_eq!(x["conditions"][1]["cost"], y["conditions"][1]["cost"]);
}

#[test]
fn profile_problem_profiles_the_shared_parameters() {
    let dir = two_condition_dir();
    let path = dir.path().join("two.toml");
    let (code, out, e) = neolung(&[
        "profile",
        "--problem",
        path.to_str().unwrap(),
        "--profile-params",
        "gamma,Amus@cpap",
        "--json",
    ]);
    assert_eq!(code, 0, "{e}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let profiles = v["profiles"].as_array().unwrap();
    assert_eq!(profiles.len(), 2);
    for p in profiles {
        let (lo, hi, est) = (
            p["profile_low"].as_f64().unwrap(),
            p["profile_high"].as_f64().unwrap(),
            p["estimate"].as_f64().unwrap(),
        );
        assert!(lo < est && est < hi, "{p}");
    }
    // Nearly linear here: the profile interval of γ is close to its Wald interval.
    let gamma = v["fit"]["params"][0].clone();
    let wald = gamma["ci_high"].as_f64().unwrap() - gamma["ci_low"].as_f64().unwrap();
    let prof = profiles[0]["profile_high"].as_f64().unwrap()
        - profiles[0]["profile_low"].as_f64().unwrap();
    assert!(
        (prof / wald - 1.0).abs() < 0.25,
        "profile {prof}, Wald {wald}"
    );
}

const PAIR: &str = r#"
[[design]]
name = "pair"
conditions = ["high-none", "high-cpap"]
"#;

#[test]
fn the_predicted_standard_errors_match_a_study_of_joint_fits() {
    let c = design::parse::<LungModel, 4>("pair.toml", PAIR, Path::new(".")).unwrap();
    let check = study(&c.designs[0], 100, 2019).unwrap();
    assert!(
        check.converged >= 95,
        "{} of 100 converged",
        check.converged
    );
    for ((name, predicted), empirical) in check
        .params
        .iter()
        .zip(&check.predicted)
        .zip(&check.empirical)
    {
        let predicted = predicted.unwrap();
        let ratio = empirical / predicted;
        assert!(
            (ratio - 1.0).abs() < 0.2,
            "{name}: empirical {empirical}, predicted {predicted}"
        );
    }
}

#[test]
fn the_fisher_matrix_agrees_with_central_differences_and_a_prior_adds_up() {
    // The design's relative SEs from exact sensitivities against those from central
    // differences of the same solves.
    let text = "[[design]]\nname = \"none\"\nconditions = [\"high-none\"]\nobservables = [\"flow\", \"ppl\", \"volume\"]\n";
    let c = design::parse::<LungModel, 4>("c.toml", text, Path::new(".")).unwrap();
    let exact = predict(&c.designs[0]).unwrap();
    let s = Scenario::HighNone;
    let model = LungModel::resolve(s, &s.params(), InitialPel::Published)
        .unwrap()
        .with_relative_volume();
    let fitted: Vec<ParamId> = SHARED.iter().copied().chain([ParamId::Amus]).collect();
    let times: Vec<f64> = (0..200).map(|i| 2.0 + 0.01 * i as f64).collect();
    let opts = neolung::ode::Options::with_tolerances(1e-11, 1e-11);
    let fd_opts = FdOptions::central();
    let sens = fd::sensitivities_at(
        &model,
        &model.parameter_values(),
        &ParamId::indices(&fitted),
        &times,
        &opts,
        &fd_opts,
    )
    .unwrap();
    let rows = scaled_rows(&sens, &[0, 1, 2], 0.02).unwrap();
    let names: Vec<String> = exact.params.clone();
    let reference = evaluate(
        &[Block {
            rows,
            columns: (0..6).collect(),
        }],
        &names,
        None,
    )
    .unwrap();
    for ((n, a), b) in names
        .iter()
        .zip(&exact.criteria.relative_se)
        .zip(&reference.relative_se)
    {
        let (a, b) = (a.unwrap(), b.unwrap());
        assert!(
            (a / b - 1.0).abs() < 0.01,
            "{n}: exact {a}, central differences {b}"
        );
    }

    // none + cpap at once = cpap with none's Fisher matrix as a prior.
    let joint = predict(
        &design::parse::<LungModel, 4>("c.toml", PAIR, Path::new("."))
            .unwrap()
            .designs[0],
    )
    .unwrap();
    let none = predict(
        &design::parse::<LungModel, 4>(
            "c.toml",
            "[[design]]\nname = \"n\"\nconditions = [\"high-none\"]\n",
            Path::new("."),
        )
        .unwrap()
        .designs[0],
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let prior = serde_json::json!({"params": none.params, "matrix": none.criteria.fisher});
    std::fs::write(dir.path().join("prior.json"), prior.to_string()).unwrap();
    let text = "prior = \"prior.json\"\n[[design]]\nname = \"cpap after none\"\nconditions = [\"high-cpap\"]\n";
    let after = predict(
        &design::parse::<LungModel, 4>("c.toml", text, dir.path())
            .unwrap()
            .designs[0],
    )
    .unwrap();
    for (n, se) in joint.params.iter().zip(&joint.criteria.relative_se) {
        let k = after
            .params
            .iter()
            .position(|p| p == n)
            .unwrap_or_else(|| panic!("{n} missing"));
        let (a, b) = (se.unwrap(), after.criteria.relative_se[k].unwrap());
        assert!(
            (a / b - 1.0).abs() < 1e-6,
            "{n}: joint {a}, with the prior {b}"
        );
    }
}

#[test]
fn design_ranks_reports_singular_designs_and_writes_its_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let text = r#"
[[design]]
name = "alone"
conditions = ["high-none"]

[[design]]
name = "one sample"
conditions = ["high-none"]
sample_interval = 1.0
window = [2, 3]

[[design]]
name = "pair"
conditions = ["high-none", "high-cpap"]
"#;
    let file = dir.path().join("c.toml");
    std::fs::write(&file, text).unwrap();
    let out = dir.path().join("out");
    let (code, stdout, e) = neolung(&[
        "design",
        "--candidates",
        file.to_str().unwrap(),
        "--criterion",
        "a",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{e}");
    assert!(!stdout.contains("NaN") && !stdout.contains("inf"));
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let ranking: Vec<&str> = (v["ranking"].as_array().unwrap().iter())
        .map(|r| r["name"].as_str().unwrap())
        .collect();
    assert_eq!(ranking, ["pair", "alone", "one sample"]);
    let single = &v["designs"][1];
    assert_eq!(single["identifiable"], false);
    assert!(single["relative_se"]["gamma"].is_null() && single["log_det"].is_null());
    let null = single["null_direction"].as_object().unwrap();
    let norm: f64 = null.values().map(|x| x.as_f64().unwrap().powi(2)).sum();
    assert!((norm - 1.0).abs() < 1e-9);
    let pair = &v["designs"][2];
    assert_eq!(
        pair["max_correlation"]["pair"],
        serde_json::json!(["gamma", "k"])
    );
    for f in ["design.json", "design.txt", "design.svg", "design.png"] {
        assert!(out.join(f).exists(), "{f}");
    }
    // The library's ranking agrees.
    let c = design::read::<LungModel, 4>(&file).unwrap();
    let r = predict_all(&c, Criterion::A).unwrap();
    assert_eq!(r.ranking, [2, 0, 1]);
    // A second run does not overwrite unasked.
    let (code, _, e) = neolung(&[
        "design",
        "--candidates",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_ne!(code, 0);
    assert!(e.contains("refusing to overwrite"), "{e}");
}

/// Writes `text` to `dir/name`; its path.
fn write_in(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

/// Runs neolung and expects a refusal naming `what`, with nothing written to `out`.
fn refused(args: &[&str], what: &str, out: &Path) {
    let (code, _, e) = neolung(args);
    assert_ne!(code, 0, "{args:?} should fail");
    assert!(e.contains(what), "{args:?}: {e}");
    assert!(!e.contains("panicked"), "{e}");
    assert!(!out.exists(), "{args:?} wrote {}", out.display());
}

#[test]
fn bad_problems_and_candidates_are_refused_with_nothing_written() {
    let dir = two_condition_dir();
    let d = dir.path();
    let write = |name: &str, text: &str| write_in(d, name, text);
    let out = d.join("never");
    let twice = write("twice.toml", &TWO.replace("id = \"cpap\"", "id = \"none\""));
    refused(
        &["fit", "--problem", &twice],
        "condition id 'none' is used twice",
        &out,
    );
    let both = write(
        "both.toml",
        &TWO.replace("per_condition = [\"Amus\"]", "per_condition = [\"k\"]"),
    );
    refused(
        &["fit", "--problem", &both],
        "k is both shared and per-condition",
        &out,
    );
    let missing = write("missing.toml", &TWO.replace("cpap.csv", "absent.csv"));
    refused(&["fit", "--problem", &missing], "absent.csv", &out);
    let unknown = write("unknown.toml", &TWO.replace("\"dw\"]", "\"dww\"]"));
    refused(
        &["fit", "--problem", &unknown],
        "unknown parameter 'dww'",
        &out,
    );
    let table = "observableId,simulationConditionId,time,measurement\nflow,none,2.0,1.0\nflow,elsewhere,2.0,1.0\n";
    write("m.csv", table);
    let petab = write(
        "petab.toml",
        "params = [\"k\"]\nmeasurements = \"m.csv\"\n[[condition]]\nid = \"none\"\nscenario = \"high-none\"\n",
    );
    refused(
        &["fit", "--problem", &petab],
        "condition 'elsewhere' is not defined by the problem",
        &out,
    );
    write(
        "obs.csv",
        "observableId,simulationConditionId,time,measurement\nPao,none,2.0,1.0\n",
    );
    let petab_obs = write(
        "petab2.toml",
        &std::fs::read_to_string(&petab)
            .unwrap()
            .replace("m.csv", "obs.csv"),
    );
    refused(
        &["fit", "--problem", &petab_obs],
        "unknown observable 'Pao'",
        &out,
    );
    write(
        "short.csv",
        "observableId,simulationConditionId,time,measurement\n# a comment row\nflow,none,2.0\n",
    );
    let petab_short = write(
        "petab3.toml",
        &std::fs::read_to_string(&petab)
            .unwrap()
            .replace("m.csv", "short.csv"),
    );
    refused(
        &["fit", "--problem", &petab_short],
        "short.csv, line 3: 3 fields where the header has 4",
        &out,
    );
    let o = out.to_str().unwrap();
    let empty = write("empty.toml", "noise = 0.02\n");
    refused(
        &["design", "--candidates", &empty, "--out", o],
        "no [[design]] entries",
        &out,
    );
    let obs = write(
        "dobs.toml",
        "[[design]]\nname = \"a\"\nconditions = [\"high-none\"]\nobservables = [\"Pao\"]\n",
    );
    refused(
        &["design", "--candidates", &obs, "--out", o],
        "unknown observable 'Pao'",
        &out,
    );
    let param = write(
        "dparam.toml",
        "params = [\"gama\"]\n[[design]]\nname = \"a\"\nconditions = [\"high-none\"]\n",
    );
    refused(
        &["design", "--candidates", &param, "--out", o],
        "unknown parameter 'gama'",
        &out,
    );
    let shared = write(
        "dshared.toml",
        "[[design]]\nname = \"a\"\nconditions = [\"high-none\", \"high-grunt\"]\n",
    );
    refused(
        &["design", "--candidates", &shared, "--out", o],
        "shared parameter Rumult is 1 in high-none but 10 in high-grunt",
        &out,
    );
    let dup = write(
        "ddup.toml",
        "[[design]]\nname = \"a\"\nconditions = [\"high-none\", \"high-none\"]\n",
    );
    refused(
        &["design", "--candidates", &dup, "--out", o],
        "used twice",
        &out,
    );
    refused(
        &["design", "--candidates", &dup, "--criterion", "z"],
        "criterion 'z'",
        &out,
    );
}

#[test]
fn a_problem_of_two_breathing_recordings_fits_each_ones_breaths_and_the_shared_mechanics() {
    use neolung::breathing::{Pattern, Waveform};
    use neolung::models::catalogue::Catalogued;
    use neolung::models::lung::LungModel;
    use neolung::models::recording::synthesize;
    let dir = tempfile::tempdir().unwrap();
    let onsets = vec![-0.35, 0.7, 1.75, 2.8, 3.9, 4.95, 6.05];
    for (name, s, seed) in [
        ("none", Scenario::HighNone, 3),
        ("cpap", Scenario::HighCpap, 4),
    ] {
        let amus = s.params().get(ParamId::Amus);
        let amps: Vec<f64> = [1.0, 0.95, 1.1, 1.0, 0.9, 1.05]
            .iter()
            .map(|f| f * amus)
            .collect();
        let p = Pattern::new(Waveform::Sine, onsets.clone(), amps, 0.4).unwrap();
        let lung = LungModel::condition(s.name(), s.params().values().to_vec(), None).unwrap();
        let rec = synthesize(&lung, &p, (0.0, 6.0), 0.01, 0.02, &["flow", "ppl"], seed).unwrap();
        write_csv(&dir.path().join(format!("{name}.csv")), &rec);
    }
    let text = r#"
params = ["gamma", "k", "Rum", "Rumult", "dw"]

[[condition]]
id = "none"
scenario = "high-none"
data = "none.csv"
breathing = "detect"

[[condition]]
id = "cpap"
scenario = "high-cpap"
data = "cpap.csv"
breathing = "detect"
"#;
    std::fs::write(dir.path().join("b.toml"), text).unwrap();
    let problem = problem::read::<LungModel, 4>(&dir.path().join("b.toml")).unwrap();
    let fit = fit_problem(&problem, &ProblemOptions::default()).unwrap();
    assert!(fit.result.converged, "{:?}", fit.result.status);
    let names: Vec<&str> = fit.result.params.iter().map(|p| p.name.as_str()).collect();
    assert!(
        names.contains(&"onset0@none") && names.contains(&"A0@cpap"),
        "{names:?}"
    );
    assert_eq!(fit.mechanics, [0, 1, 2, 3, 4]);
    let truth = Scenario::HighNone.params();
    for p in fit.mechanics_result().params {
        let t = truth.get(ParamId::from_name(&p.name).unwrap());
        let z = (p.estimate - t) / p.std_error;
        assert!(
            z.abs() < 3.0,
            "{}: {} ± {} (z = {z})",
            p.name,
            p.estimate,
            p.std_error
        );
    }
    for c in &fit.conditions {
        let b = c.breathing.as_ref().unwrap();
        assert_eq!(b.breaths.len(), 4, "{}", c.id); // the whole breaths in 0 … 6 s
        for (breath, onset) in b.breaths.iter().zip(&onsets[1..]) {
            assert!(
                (breath.onset - onset).abs() < 0.02,
                "{}: {} vs {onset}",
                c.id,
                breath.onset
            );
        }
    }
}

/// The defects found by probing the problem and candidate files: extra array elements, ids that
/// break tables, a prior that is not a Fisher matrix, a table's rows outside the default window.
#[test]
fn arrays_ids_priors_and_table_times_are_checked() {
    let dir = two_condition_dir();
    let d = dir.path();
    let write = |name: &str, text: &str| write_in(d, name, text);
    let out = d.join("never");
    let window = write(
        "w.toml",
        &TWO.replace(
            "data = \"none.csv\"",
            "data = \"none.csv\"\nwindow = [2, 4, 6]",
        ),
    );
    refused(&["fit", "--problem", &window], "invalid length 3", &out);
    let bounds = write(
        "b.toml",
        &format!("{TWO}\n[bounds]\ngamma = [0.9, 1.1, 0.0001]\n"),
    );
    refused(
        &["fit", "--problem", &bounds],
        "gamma: invalid length 3",
        &out,
    );
    let design = write(
        "dw.toml",
        "window = [2, 4, 100]\n[[design]]\nname = \"a\"\nconditions = [\"high-none\"]\n",
    );
    refused(
        &["design", "--candidates", &design],
        "invalid length 3",
        &out,
    );
    for bad in ["no\\nne", "no\\\"ne", "no\\tne", "1none", "no-ne", ""] {
        let p = write(
            "id.toml",
            &TWO.replace("id = \"none\"", &format!("id = \"{bad}\"")),
        );
        refused(
            &["fit", "--problem", &p],
            "must be a PEtab identifier",
            &out,
        );
    }
    // A prior that is not positive semi-definite: named by its file, the clause said once.
    write(
        "p.json",
        r#"{"params": ["k", "gamma"], "matrix": [[1, 0], [0, -1]]}"#,
    );
    let prior = write(
        "dp.toml",
        "params = [\"gamma\", \"k\"]\nprior = \"p.json\"\n[[design]]\nname = \"a\"\nconditions = [\"high-none\"]\n",
    );
    let (code, _, e) = neolung(&["design", "--candidates", &prior]);
    assert_ne!(code, 0);
    assert!(
        e.contains("p.json: the prior Fisher matrix must be positive semi-definite"),
        "{e}"
    );
    assert_eq!(e.matches("semi-definite").count(), 1, "{e}");
    // A measurement table on t = 0 … 4 s: without a window every row is fitted, not [2, 4).
    let mut table = String::from("observableId\tsimulationConditionId\ttime\tmeasurement\n");
    let whole = neolung::models::lung::simulation::simulate(
        Scenario::HighNone,
        &Scenario::HighNone.params(),
        &Default::default(),
    )
    .unwrap();
    let rows: Vec<usize> = (0..whole.t.len())
        .filter(|&i| whole.t[i] < 4.0 - 1e-9)
        .collect();
    for &i in &rows {
        let t = whole.t[i];
        writeln!(table, "flow\tnone\t{t}\t{}", whole.states[i][0]).unwrap();
        writeln!(table, "ppl\tnone\t{t}\t{}", whole.outputs[i].ppl).unwrap();
    }
    assert_eq!(rows.len(), 400); // twice the default window's 200
    write("whole.tsv", &table);
    let one = write(
        "whole.toml",
        "params = [\"k\"]\nmeasurements = \"whole.tsv\"\n[[condition]]\nid = \"none\"\nscenario = \"high-none\"\n",
    );
    let (code, stdout, e) = neolung(&["fit", "--problem", &one, "--json"]);
    assert_eq!(code, 0, "{e}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let c = &v["conditions"][0];
    assert_eq!(c["samples"], rows.len(), "{c}");
    assert_eq!(c["window"][0], 0.0, "{c}");
    write(
        "neg.tsv",
        &format!("{table}flow\tnone\t-1\t0\nppl\tnone\t-1\t0\n"),
    );
    let neg = write(
        "neg.toml",
        &std::fs::read_to_string(&one)
            .unwrap()
            .replace("whole.tsv", "neg.tsv"),
    );
    refused(&["fit", "--problem", &neg], "time -1 is before t = 0", &out);
    // Nothing to profile is refused before the fit.
    let two = d.join("two.toml");
    refused(
        &[
            "profile",
            "--problem",
            two.to_str().unwrap(),
            "--profile-params",
            "",
        ],
        "--profile-params: no parameter named",
        &out,
    );
    // The correlation table's header keeps long names apart.
    let (code, stdout, e) = neolung(&["fit", "--problem", two.to_str().unwrap()]);
    assert_eq!(code, 0, "{e}");
    let head = stdout
        .lines()
        .skip_while(|l| !l.contains("correlation:"))
        .nth(1)
        .unwrap();
    assert!(head.contains(" Amus@none Amus@cpap"), "{head}");
}
