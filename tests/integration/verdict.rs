//! `fit --identifiability`: the paper's windows classified from their profiles (low-cpap: every
//! parameter of μ_est identifiable; high-none: γ and k not, their power law identified), the
//! combination's predicted SE against a study of many fits, and another model's fit.

use super::models::json;
use serde_json::Value;

/// A verdict's row: the parameter, its class, and its combination's partner, exponent and SE.
type Row = (String, String, Option<(String, f64, f64)>);

/// The verdict's rows, in order.
fn classes(v: &Value) -> Vec<Row> {
    let rows = v["identifiability"]["params"].as_array().unwrap();
    (rows.iter())
        .map(|p| {
            let c = &p["combination"];
            let combination = c["terms"].as_array().map(|t| {
                let partner = t[1][0].as_str().unwrap().to_string();
                let exponent = t[1][1].as_f64().unwrap();
                (partner, exponent, c["relative_se"].as_f64().unwrap())
            });
            let name = p["name"].as_str().unwrap().to_string();
            (name, p["class"].as_str().unwrap().to_string(), combination)
        })
        .collect()
}

#[test]
fn low_cpap_identifies_every_parameter_of_mu_est() {
    // From the nominal start: its bounds 0.5–2 × the truth hold every profile.
    let v = json(&[
        "fit",
        "--scenario",
        "low-cpap",
        "--start",
        "nominal",
        "--identifiability",
        "--json",
    ]);
    let rows = classes(&v);
    assert_eq!(rows.len(), 6);
    for (name, class, combination) in &rows {
        assert_eq!(class, "identifiable", "{name}: {v}");
        assert!(combination.is_none(), "{name}");
    }
    // The class agrees with the profile intervals it is read from.
    for p in v["profiles"].as_array().unwrap() {
        assert!(
            p["profile_low"].is_number() && p["profile_high"].is_number(),
            "{p}"
        );
    }
    assert_eq!(v["identifiability"]["weakest"].as_array().unwrap().len(), 6);
}

#[test]
fn high_none_names_the_gamma_k_power_law_that_a_study_confirms() {
    let v = json(&[
        "fit",
        "--scenario",
        "high-none",
        "--identifiability",
        "--json",
    ]);
    let rows = classes(&v);
    let row = |n: &str| rows.iter().find(|r| r.0 == n).unwrap().clone();
    let (_, gamma_class, gamma_comb) = row("gamma");
    let (_, k_class, _) = row("k");
    assert_ne!(gamma_class, "identifiable", "{v}");
    assert_ne!(k_class, "identifiable", "{v}");
    let (partner, b, se) = gamma_comb.expect("a combination for gamma");
    assert_eq!(partner, "k");
    assert!(se < 0.1, "gamma · k^{b}: ±{se}");
    // Checked: γ held at its estimate, every other parameter is identifiable, and the
    // combination's SE, now carried by k alone, is the one claimed.
    let gamma = (v["identifiability"]["params"].as_array().unwrap().iter())
        .find(|p| p["name"] == "gamma")
        .unwrap();
    let held = &gamma["held"];
    assert_eq!(held["held"], "gamma");
    assert_eq!(held["identifiable"], true, "{held}");
    assert!(held["failed"].is_null(), "{held}");
    let classes_held: Vec<&str> = (held["params"].as_array().unwrap().iter())
        .map(|p| p[1].as_str().unwrap())
        .collect();
    assert_eq!(classes_held, ["identifiable"; 5]);
    let held_se = held["relative_se"].as_f64().unwrap();
    assert!(
        held_se > se / 1.5 && held_se < se * 1.5,
        "held {held_se} against {se}"
    );
    // What would fix it: the fit's own window cannot, a CPAP condition of the same infant can.
    let remedies = &v["identifiability"]["remedies"];
    assert_eq!(remedies["current"]["fixes"], false, "{remedies}");
    let additions = remedies["additions"].as_array().unwrap();
    let named = |n: &str| additions.iter().find(|a| a["name"] == n).unwrap();
    assert_eq!(named("+ high-cpap")["fixes"], true, "{remedies}");
    assert_eq!(named("+ high-cpap")["addition"], "condition");
    // Twice the samples of the same noise: every SE over √2.
    let rate = (additions.iter())
        .find(|a| a["addition"] == "rate")
        .unwrap();
    for (now, faster) in (remedies["current"]["relative_se"]
        .as_array()
        .unwrap()
        .iter())
    .zip(rate["relative_se"].as_array().unwrap())
    {
        let ratio = now[1].as_f64().unwrap() / faster[1].as_f64().unwrap();
        assert!((ratio - 2f64.sqrt()).abs() < 0.05, "{now} {faster}");
    }
    // The weakest direction is γ and k's.
    let weakest: Vec<(String, f64)> = (v["identifiability"]["weakest"].as_array().unwrap().iter())
        .map(|w| (w[0].as_str().unwrap().to_string(), w[1].as_f64().unwrap()))
        .collect();
    let top2: f64 = (weakest.iter())
        .filter(|(n, _)| n == "gamma" || n == "k")
        .map(|(_, c)| c * c)
        .sum();
    assert!(top2 > 0.5, "{weakest:?}");
    // A study of 40 data sets: the spread of log(γ · k^b) over the fits is the SE predicted.
    let study = json(&[
        "study",
        "--scenario",
        "high-none",
        "--noise",
        "0.02",
        "--realizations",
        "40",
        "--json",
    ]);
    let logs: Vec<f64> = (study["fits"].as_array().unwrap().iter())
        .filter(|f| f["converged"].as_bool() == Some(true))
        .map(|f| {
            let est = |n: &str| {
                (f["params"].as_array().unwrap().iter())
                    .find(|p| p["name"] == n)
                    .and_then(|p| p["estimate"].as_f64())
                    .unwrap()
            };
            est("gamma").ln() + b * est("k").ln()
        })
        .collect();
    assert!(logs.len() >= 30, "{} converged", logs.len());
    let n = logs.len() as f64;
    let mean = logs.iter().sum::<f64>() / n;
    let sd = (logs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    assert!(
        sd > se / 2.0 && sd < se * 2.0,
        "study SD {sd} against the predicted {se}"
    );
}

#[test]
fn another_models_fit_and_a_profile_get_a_verdict() {
    let v = json(&[
        "fit",
        "--model",
        "foster",
        "--scenario",
        "treated-cpap0",
        "--params",
        "Amus,k",
        "--identifiability",
        "--json",
    ]);
    let rows = classes(&v);
    assert_eq!(
        rows.iter().map(|r| r.0.as_str()).collect::<Vec<_>>(),
        ["Amus", "k"]
    );
    for (name, class, _) in &rows {
        assert!(
            ["identifiable", "one-sided", "non-identifiable"].contains(&class.as_str()),
            "{name}: {class}"
        );
    }
    // `neolung profile` takes the flag too, and `--profile-params` narrows the verdict.
    let p = json(&[
        "profile",
        "--scenario",
        "low-cpap",
        "--params",
        "gamma,Amus",
        "--profile-params",
        "Amus",
        "--identifiability",
        "--json",
    ]);
    let rows = classes(&p);
    assert_eq!((rows.len(), rows[0].0.as_str()), (1, "Amus"));
    let (code, _, stderr) = super::cli::neolung(&[
        "fit",
        "--scenario",
        "low-cpap",
        "--identifiability",
        "--max-relative-width",
        "0",
    ]);
    assert_eq!(code, 1);
    assert!(stderr.contains("must be > 0"), "{stderr}");
}

#[test]
fn a_problem_fit_and_a_breath_by_breath_fit_get_a_verdict() {
    // Two conditions of one infant: γ and k, not identifiable from high-none alone, are.
    let v = json(&[
        "fit",
        "--problem",
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/examples/problem/two-conditions.toml"
        ),
        "--identifiability",
        "--json",
    ]);
    let rows = classes(&v);
    assert!(rows.len() >= 2, "{v}");
    for (name, class, _) in &rows {
        assert_eq!(class, "identifiable", "{name}");
    }
    let b = json(&[
        "fit",
        "--scenario",
        "low-none",
        "--data",
        concat!(env!("CARGO_MANIFEST_DIR"), "/examples/data/recording.csv"),
        "--breathing",
        "detect",
        "--params",
        "k,Rum",
        "--identifiability",
        "--json",
    ]);
    let rows = classes(&b);
    let names: Vec<&str> = rows.iter().map(|r| r.0.as_str()).collect();
    assert_eq!(names, ["k", "Rum"]);
    // Only the shared mechanics are profiled, and the weakest direction is theirs.
    assert_eq!(b["identifiability"]["weakest"].as_array().unwrap().len(), 2);
}

#[test]
fn simultaneous_intervals_widen_by_the_chi_squared_ratio() {
    let args = |extra: &[&'static str]| {
        let mut a = vec![
            "profile",
            "--scenario",
            "low-cpap",
            "--params",
            "gamma,Amus",
            "--identifiability",
            "--json",
        ];
        a.extend(extra);
        json(&a)
    };
    let (one, both) = (args(&[]), args(&["--simultaneous"]));
    // χ²₂,₀.₉₅ = −2 ln 0.05, the q = 2 profiled; the pointwise threshold χ²₁,₀.₉₅ = 1.96².
    let chi2_2 = -2.0 * 0.05f64.ln();
    assert!((both["threshold"].as_f64().unwrap() - chi2_2).abs() < 1e-9);
    assert!((one["threshold"].as_f64().unwrap() - 3.841_458_820_694_124).abs() < 1e-12);
    assert!(
        both["convention"]
            .as_str()
            .unwrap()
            .contains("simultaneous")
    );
    let id = &both["identifiability"];
    assert!((id["threshold"].as_f64().unwrap() - chi2_2).abs() < 1e-9);
    let widen = (chi2_2 / 3.841_458_820_694_124).sqrt();
    let width = |v: &Value, k: usize| {
        let p = &v["profiles"][k];
        p["profile_high"].as_f64().unwrap() - p["profile_low"].as_f64().unwrap()
    };
    for k in 0..2 {
        let ratio = width(&both, k) / width(&one, k);
        // Near-quadratic profiles: the ratio of the square roots of the thresholds.
        assert!(
            (ratio / widen - 1.0).abs() < 0.05,
            "{k}: {ratio} against {widen}"
        );
    }
    let (code, _, stderr) =
        super::cli::neolung(&["fit", "--scenario", "low-cpap", "--simultaneous"]);
    assert_eq!(code, 1);
    assert!(stderr.contains("--simultaneous need --profile"), "{stderr}");
}
