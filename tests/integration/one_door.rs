//! `sensitivity`, `identify` and `fit` through the one door: every model takes the lung's options
//! (scenario lists, `--volume`, `--subset`, configuration files), checked against central
//! differences of simulations and against the analysis's own definitions.

use super::cli::neolung;
use super::models::{columns, json};
use serde_json::Value;

/// foster's volume above FRC, V_A − FRC, at TLC = `tlc`: the simulation's V_A series minus the
/// FRC its JSON reports (both from `simulate`, not from the sensitivities).
fn foster_volume(dir: &std::path::Path, tlc: f64) -> (Vec<f64>, Vec<f64>) {
    let csv = dir.join(format!("sim{tlc}.csv"));
    let v = json(&[
        "simulate",
        "--model",
        "foster",
        "--scenario",
        "treated-cpap6",
        "--set",
        &format!("TLC={tlc}"),
        "--rtol",
        "1e-12",
        "--atol",
        "1e-12",
        "--csv",
        csv.to_str().unwrap(),
        "--json",
    ]);
    let frc = v["frc_ml"].as_f64().unwrap();
    let c = columns(&std::fs::read_to_string(&csv).unwrap());
    let t = c["t"].iter().map(|x| x.parse().unwrap()).collect();
    let va = c["VA"]
        .iter()
        .map(|x| x.parse::<f64>().unwrap() - frc)
        .collect();
    (t, va)
}

#[test]
fn foster_takes_a_scenario_list_and_the_volume_whose_column_matches_central_differences() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s");
    let (code, stdout, stderr) = neolung(&[
        "sensitivity",
        "--model",
        "foster",
        "--scenario",
        "treated-cpap0,treated-cpap6",
        "--volume",
        "--params",
        "TLC,k",
        "--rtol",
        "1e-11",
        "--atol",
        "1e-11",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.starts_with("treated-cpap0 (ad): 2 parameters"),
        "{stdout}"
    );
    assert!(
        stdout.contains("\ntreated-cpap6 (ad): 2 parameters"),
        "{stdout}"
    );
    let cpap0 =
        columns(&std::fs::read_to_string(out.join("treated-cpap0/sensitivity.csv")).unwrap());
    let text = std::fs::read_to_string(out.join("treated-cpap6/sensitivity.csv")).unwrap();
    let s = columns(&text);
    for c in [&cpap0, &s] {
        let count = |o: &str| c["output"].iter().filter(|x| *x == o).count();
        assert_eq!(
            (count("Vdot"), count("Ppl"), count("volume")),
            (200, 200, 200)
        );
    }
    // The volume block's TLC column: TLC ∂(V_A − FRC)/∂TLC / max |V_A − FRC| on breaths 3–4.
    let rows: Vec<usize> = (0..s["output"].len())
        .filter(|&i| s["output"][i] == "volume")
        .collect();
    let h = 63.0 * 1e-5;
    let ((t, up), (_, down), (_, mid)) = (
        foster_volume(dir.path(), 63.0 + h),
        foster_volume(dir.path(), 63.0 - h),
        foster_volume(dir.path(), 63.0),
    );
    let at = |series: &[f64], time: f64| {
        series[t.iter().position(|&x| (x - time).abs() < 1e-9).unwrap()]
    };
    let times: Vec<f64> = rows.iter().map(|&i| s["t"][i].parse().unwrap()).collect();
    let scale = times.iter().map(|&x| at(&mid, x).abs()).fold(0.0, f64::max);
    let mut peak = 0.0f64;
    let pairs: Vec<(f64, f64)> = (rows.iter().zip(&times))
        .map(|(&i, &x)| {
            let fd = 63.0 * (at(&up, x) - at(&down, x)) / (2.0 * h) / scale;
            peak = peak.max(fd.abs());
            (s["TLC"][i].parse().unwrap(), fd)
        })
        .collect();
    assert!(peak > 0.1, "the volume depends on TLC: peak {peak}");
    for (ad, fd) in pairs {
        assert!((ad - fd).abs() < 1e-5 * peak, "{ad} vs {fd}");
    }
}

#[test]
fn identify_of_any_model_takes_scenarios_and_the_other_subset_methods() {
    let v = json(&[
        "identify",
        "--model",
        "taa",
        "--scenario",
        "baseline,preterm",
        "--subset",
        "all",
        "--json",
    ]);
    assert_eq!(v["model"], "taa");
    assert!(v.get("paper_mu_est").is_none());
    let (scenarios, subsets) = (
        v["scenarios"].as_array().unwrap(),
        v["subsets"].as_array().unwrap(),
    );
    assert_eq!((scenarios.len(), subsets.len()), (2, 2));
    for (s, sub) in scenarios.iter().zip(subsets) {
        // The numerical rank is the count of σ_i > 1e-3 σ_1.
        let sv: Vec<f64> = s["singular_values"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let rank = sv.iter().filter(|&&x| x > 1e-3 * sv[0]).count();
        assert_eq!(s["numerical_rank"].as_u64(), Some(rank as u64));
        assert_eq!(s["subset"].as_array().unwrap().len(), rank);
        assert_eq!(sub["subspace"]["subset"].as_array().unwrap().len(), rank);
        assert!(sub["correlation"]["max_correlation"].as_f64().unwrap() <= 0.95);
        assert_eq!(sub["scenario"], s["scenario"]);
    }
    // μ_est: of μ_sens, chosen in both scenarios (all, or all but one, of two).
    let chosen = &v["chosen_count"];
    for p in v["mu_est"].as_array().unwrap() {
        assert!(v["mu_sens"].as_array().unwrap().contains(p));
        assert!(chosen[p.as_str().unwrap()].as_u64().unwrap() >= 1);
    }
    let (code, stdout, stderr) = neolung(&[
        "identify",
        "--model",
        "foster",
        "--scenario",
        "treated-cpap4",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.starts_with("sens_rank of foster (ad) per scenario"),
        "{stdout}"
    );
    assert!(stdout.contains("mu_est (automated rule):"), "{stdout}");
}

#[test]
fn a_configuration_file_names_its_model() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("infant.toml");
    std::fs::write(
        &file,
        "model = \"foster\"\nscenario = \"treated-cpap0,treated-cpap6\"\n[params]\nk = 0.08\n\
         [solver]\nrtol = 1e-9\natol = 1e-9\n",
    )
    .unwrap();
    let f = file.to_str().unwrap();
    let strip = |mut v: Value| {
        for s in v.as_array_mut().unwrap() {
            s["solver"].as_object_mut().unwrap().remove("wall_seconds");
        }
        v
    };
    let from_file = strip(json(&["sensitivity", "--config", f, "--json"]));
    let typed = strip(json(&[
        "sensitivity",
        "--model",
        "foster",
        "--scenario",
        "treated-cpap0,treated-cpap6",
        "--set",
        "k=0.08",
        "--rtol",
        "1e-9",
        "--atol",
        "1e-9",
        "--json",
    ]));
    assert_eq!(from_file, typed);
    // k = 0.08 is not the scenario's 0.07: the file's value reached the model.
    let nominal = strip(json(&[
        "sensitivity",
        "--model",
        "foster",
        "--scenario",
        "treated-cpap0,treated-cpap6",
        "--rtol",
        "1e-9",
        "--atol",
        "1e-9",
        "--json",
    ]));
    assert_ne!(from_file, nominal);
    let refusals: [(&[&str], &str); 2] = [
        (
            &["sensitivity", "--model", "taa", "--config", f],
            "configuration of model foster",
        ),
        (
            &["simulate", "--model", "lung", "--config", f],
            "configuration of model foster",
        ),
    ];
    for (args, needle) in refusals {
        let (code, _, stderr) = neolung(args);
        assert_eq!(code, 1, "{args:?}");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
    }
    for (text, line, key) in [
        (
            "model = \"foster\"\n[params]\nk = 0.08\nAmuss = 1\n",
            4,
            "Amuss",
        ),
        (
            "model = \"foster\"\ninitial_pel = \"published\"\n",
            2,
            "initial_pel",
        ),
        (
            "model = \"foster\"\nscenario = \"low-none\"\n",
            2,
            "scenario",
        ),
        ("model = \"horse\"\n", 1, "model"),
        (
            "model = \"taa\"\n[fit]\nparams = [\"k\", \"k\"]\n",
            3,
            "params",
        ),
        (
            "model = \"lung\"\n[fit]\nparams = [\"k\", \"k\"]\n",
            3,
            "params",
        ),
    ] {
        std::fs::write(&file, text).unwrap();
        let (code, _, stderr) = neolung(&["identify", "--config", f]);
        assert_eq!(code, 1, "{text}");
        let at = format!("line {line}, key '{key}'");
        assert!(stderr.contains(&at), "{text}: {stderr}");
    }
}

/// The estimate, SE and truth of each fitted parameter of a `fit --json` object, by name.
fn estimates(v: &Value) -> Vec<(String, f64, f64, Option<f64>)> {
    (v["params"].as_array().unwrap().iter())
        .map(|p| {
            (
                p["name"].as_str().unwrap().to_string(),
                p["estimate"].as_f64().unwrap(),
                p["std_error"].as_f64().unwrap(),
                p["truth"].as_f64(),
            )
        })
        .collect()
}

/// `fit` through the one door: a foster configuration file's `[params]` and `[fit]` (its
/// parameters, start, bounds, noise and seed) act as the lung's do, the typed `--start` wins,
/// and bounds that exclude the start are refused naming the file.
#[test]
fn foster_fits_as_its_configuration_file_says() {
    let dir = tempfile::tempdir().unwrap();
    let file = |name: &str, bounds: &str| {
        let p = dir.path().join(name);
        let text = format!(
            "model = \"foster\"\nscenario = \"treated-cpap4\"\n[params]\nAmus = 2.0\n[fit]\n\
             params = [\"Amus\", \"k\"]\nstart = {{ Amus = 1.6 }}\nbounds = {{ {bounds} }}\n\
             noise = 0.01\nseed = 5\n"
        );
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let cfg = file("f.toml", "k = [0.03, 0.2]");
    let v = json(&["fit", "--config", &cfg, "--json"]);
    assert_eq!(
        (v["model"].as_str(), v["scenario"].as_str()),
        (Some("foster"), Some("treated-cpap4"))
    );
    let p = &v["params"];
    assert_eq!(
        (p[0]["name"].as_str(), p[0]["start"].as_f64()),
        (Some("Amus"), Some(1.6))
    );
    assert_eq!(
        (p[1]["lower"].as_f64(), p[1]["upper"].as_f64()),
        (Some(0.03), Some(0.2))
    );
    // The file's A_mus is the truth the pseudo-data come from, and the fit recovers it.
    assert_eq!(p[0]["truth"].as_f64(), Some(2.0));
    for (name, e, se, truth) in estimates(&v) {
        let truth = truth.unwrap();
        assert!(
            (e - truth).abs() < 3.0 * se,
            "{name}: {e} ± {se} vs {truth}"
        );
    }
    let typed = json(&["fit", "--config", &cfg, "--start", "Amus=2.4", "--json"]);
    assert_eq!(typed["params"][0]["start"].as_f64(), Some(2.4));
    let bad = file("g.toml", "Amus = [1.7, 2.5]");
    let (code, _, err) = neolung(&["fit", "--config", &bad]);
    assert_ne!(code, 0);
    assert!(
        err.contains("g.toml [fit]") && err.contains("do not contain its start 1.6"),
        "{err}"
    );
}

/// taa fits a recording on a typed window from a typed start, as the lung does: the samples are
/// the window's rows, the start the one given, the estimate within 3 SE of the truth.
#[test]
fn taa_fits_a_recording_on_a_window_from_a_typed_start() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec.csv");
    let rec = rec.to_str().unwrap();
    let (code, _, err) = neolung(&[
        "simulate",
        "--model",
        "taa",
        "--scenario",
        "baseline",
        "--t-end",
        "6",
        "--recording",
        rec,
        "--noise",
        "0.01",
    ]);
    assert_eq!(code, 0, "{err}");
    let text = std::fs::read_to_string(rec).unwrap();
    let rows = (text.lines().skip(1))
        .filter_map(|l| l.split(',').next()?.parse::<f64>().ok())
        .filter(|t| (1.5..5.5).contains(t))
        .count();
    let v = json(&[
        "fit",
        "--model",
        "taa",
        "--scenario",
        "baseline",
        "--data",
        rec,
        "--window",
        "1.5,5.5",
        "--params",
        "Amus,Pfrac",
        "--start",
        "Amus=4",
        "--json",
    ]);
    assert_eq!(v["samples"].as_u64(), Some(rows as u64));
    assert_eq!(v["start"][0].as_f64(), Some(4.0));
    assert_eq!(v["truth_known"], false);
    let truth = json(&["scenarios", "--model", "taa", "--json"]);
    let nominal = |name: &str| {
        (truth["params"].as_array().unwrap().iter())
            .find(|p| p["name"] == name)
            .and_then(|p| p["nominal"].as_f64())
            .unwrap()
    };
    // The recorded volume's baseline last: none in a neolung-made recording.
    let names: Vec<String> = estimates(&v).into_iter().map(|e| e.0).collect();
    assert_eq!(names, ["Amus", "Pfrac", "volume_offset", "volume_drift"]);
    for (name, e, se, _) in estimates(&v) {
        let t = if name.starts_with("volume_") {
            0.0
        } else {
            nominal(&name)
        };
        assert!((e - t).abs() < 3.0 * se, "{name}: {e} ± {se} vs {t}");
    }
}

/// The lung fits any of its signals a recording holds, as the other models do: flow with the
/// volume above FRC and no P_pl, noise-free, gives back the truth.
#[test]
fn the_lung_fits_flow_and_volume_without_pleural_pressure() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.csv");
    let (code, _, err) = neolung(&[
        "simulate",
        "--scenario",
        "low-none",
        "--recording",
        full.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let c = columns(&std::fs::read_to_string(&full).unwrap());
    let mut text = String::from("t,flow,volume\n");
    for ((t, flow), volume) in c["t"].iter().zip(&c["flow"]).zip(&c["volume"]) {
        text.push_str(&format!("{t},{flow},{volume}\n"));
    }
    let rec = dir.path().join("rec.csv");
    std::fs::write(&rec, text).unwrap();
    let v = json(&[
        "fit",
        "--scenario",
        "low-none",
        "--data",
        rec.to_str().unwrap(),
        "--params",
        "gamma,Amus",
        "--start",
        "gamma=0.9,Amus=2.5",
        "--json",
    ]);
    assert_eq!(v["converged"], true, "{v}");
    assert_eq!(v["samples"].as_u64(), Some(200));
    // The truth: gamma's nominal value and low-none's A_mus, from the scenario table.
    let table = json(&["scenarios", "--json"]);
    let gamma = (table["parameters"].as_array().unwrap().iter())
        .find(|p| p["name"] == "gamma")
        .and_then(|p| p["nominal"].as_f64())
        .unwrap();
    let amus = override_of(&table, "low-none", "Amus").as_f64().unwrap();
    let p = &v["params"];
    for (k, truth) in [(0, gamma), (1, amus)] {
        let e = p[k]["estimate"].as_f64().unwrap();
        assert!(
            (e / truth - 1.0).abs() < 1e-4,
            "{}: {e} vs {truth}",
            p[k]["name"]
        );
    }
}

/// The value of `name` in the overrides of `scenario` in a `scenarios --json` object.
fn override_of<'a>(table: &'a Value, scenario: &str, name: &str) -> &'a Value {
    let s = (table["scenarios"].as_array().unwrap().iter())
        .find(|s| s["name"] == scenario)
        .unwrap();
    let o = (s["overrides"].as_array().unwrap().iter())
        .find(|o| o["name"] == name)
        .unwrap();
    &o["value"]
}

/// Drops every `wall_seconds` of a JSON value (in place).
fn without_wall_times(v: &mut Value) {
    match v {
        Value::Object(o) => {
            o.remove("wall_seconds");
            o.values_mut().for_each(without_wall_times);
        }
        Value::Array(a) => a.iter_mut().for_each(without_wall_times),
        _ => {}
    }
}

#[test]
fn simulate_scenarios_and_study_of_another_model_read_its_configuration_file() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("infant.toml");
    std::fs::write(
        &file,
        "model = \"foster\"\nscenario = \"deficient-cpap4\"\n[params]\nk = 0.08\n\
         [solver]\nrtol = 1e-9\natol = 1e-9\n[time]\nt_end = 3.0\ndt_out = 0.02\n\
         [fit]\nparams = [\"k\", \"Amus\"]\nnoise = 0.01\nseed = 4\n",
    )
    .unwrap();
    let f = file.to_str().unwrap();
    let sim = |args: &[&str]| {
        let mut v = json(args);
        without_wall_times(&mut v);
        v
    };
    let from_file = sim(&["simulate", "--config", f, "--json"]);
    let typed = sim(&[
        "simulate",
        "--model",
        "foster",
        "--scenario",
        "deficient-cpap4",
        "--set",
        "k=0.08",
        "--rtol",
        "1e-9",
        "--atol",
        "1e-9",
        "--t-end",
        "3",
        "--dt-out",
        "0.02",
        "--json",
    ]);
    assert_eq!(from_file, typed);
    assert_eq!(from_file["breaths"].as_array().unwrap().len(), 3);
    // The file's k moved the balance: not the scenario's table.
    let nominal = sim(&[
        "simulate",
        "--model",
        "foster",
        "--scenario",
        "deficient-cpap4",
        "--json",
    ]);
    assert_ne!(from_file["frc_ml"], nominal["frc_ml"]);

    let v = json(&["scenarios", "--config", f, "--json"]);
    let conf = &v["configured"];
    assert_eq!(
        (v["model"].as_str(), conf["scenario"].as_str()),
        (Some("foster"), Some("deficient-cpap4"))
    );
    let k = (conf["params"].as_array().unwrap().iter())
        .find(|p| p["name"] == "k")
        .unwrap();
    // The scenario's own k is its override in the same table's scenario list.
    let own = override_of(&v, "deficient-cpap4", "k");
    assert_eq!(
        (k["value"].as_f64(), &k["scenario_value"]),
        (Some(0.08), own)
    );
    assert_ne!(k["scenario_value"].as_f64(), Some(0.08));

    // The study fits the file's parameters of its scenario at its noise.
    let v = json(&["study", "--config", f, "--realizations", "2", "--json"]);
    let row = &v["summary"][0];
    assert_eq!(row["params"], serde_json::json!(["k", "Amus"]), "{v}");
    assert_eq!(
        (row["noise"].as_f64(), row["scenario"].as_str()),
        (Some(0.01), Some("deficient-cpap4"))
    );
    assert_eq!(row["converged"], 2, "{v}");
}

#[test]
fn every_models_scenarios_json_has_the_same_keys_and_its_published_start() {
    let keys = [
        "model",
        "scenarios",
        "params",
        "derived",
        "states",
        "observables",
        "configured",
    ];
    for model in ["lung", "foster", "taa"] {
        let v = json(&["scenarios", "--model", model, "--json"]);
        for k in keys {
            assert!(v.get(k).is_some(), "{model}: no {k}");
        }
        assert_eq!(v["model"], model);
        // The lung's scenarios start at a published P_el(0), the others' at their balance.
        let published = v["scenarios"][0].get("published_initial_pel").is_some();
        assert_eq!(published, model == "lung", "{model}");
    }
    let lung = json(&["scenarios", "--json"]);
    assert_eq!(
        lung["parameters"].as_array().unwrap().len(),
        lung["params"].as_array().unwrap().len()
    );
    assert_eq!(lung["scenarios"][2]["published_initial_pel"], 0.954);
}

#[test]
fn a_breathing_pattern_refuses_an_initial_pel_and_the_regular_drive_its_options() {
    for (args, needle) in [
        (
            &[
                "simulate",
                "--scenario",
                "low-none",
                "--breathing",
                "regular",
                "--initial-pel",
                "frc",
            ][..],
            "--initial-pel applies to the regular drive",
        ),
        (
            &[
                "simulate",
                "--scenario",
                "low-none",
                "--waveform",
                "parabolic-exponential",
            ][..],
            "--waveform needs --breathing",
        ),
        (
            &["simulate", "--scenario", "low-none", "--seed", "3"][..],
            "--seed applies to --recording",
        ),
    ] {
        let (code, _, stderr) = neolung(args);
        assert_eq!(code, 1, "{args:?}");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
    }
}
