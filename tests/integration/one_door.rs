//! `sensitivity` and `identify` through the one door: every model takes the lung's options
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
        (&["simulate", "--config", f], "reads the lung's only"),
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
    ] {
        std::fs::write(&file, text).unwrap();
        let (code, _, stderr) = neolung(&["identify", "--config", f]);
        assert_eq!(code, 1, "{text}");
        let at = format!("line {line}, key '{key}'");
        assert!(stderr.contains(&at), "{text}: {stderr}");
    }
}
