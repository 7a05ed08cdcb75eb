//! `design` for every model: foster's and taa's predicted standard errors against central
//! differences of the same solves (which checks the exact derivative of V_A − FRC too), foster's
//! against a study of joint fits, and the command line's choice of model.

use super::cli::neolung;
use neolung::ident::design::{Block, evaluate, scaled_rows};
use neolung::models::catalogue::Catalogued;
use neolung::models::design::{self, Candidates, predict, study};
use neolung::models::foster::Foster;
use neolung::models::taa::Taa;
use neolung::sens::fd::{self, FdOptions};
use std::path::Path;

/// The relative SEs of a one-condition design's `params` from central differences of the
/// model observing every recordable signal, over the design's own samples.
fn central_difference_se<M: Catalogued<N>, const N: usize>(
    c: &Candidates<M>,
    observed: &[usize],
) -> Vec<f64> {
    let d = &c.designs[0];
    let model = &d.conditions[0].model;
    let wrt: Vec<usize> = d.shared.iter().map(|p| p.0).collect();
    let times = d.sampling.times(model.period());
    let opts = neolung::ode::Options::with_tolerances(1e-11, 1e-11);
    let fd_opts = FdOptions::central();
    let p = model.parameter_values();
    let s = fd::sensitivities_at(model, &p, &wrt, &times, &opts, &fd_opts).unwrap();
    let rows = scaled_rows(&s, observed, d.noise).unwrap();
    let block = Block {
        rows,
        columns: (0..wrt.len()).collect(),
    };
    let r = evaluate(&[block], &d.columns(), None).unwrap();
    r.relative_se.into_iter().map(Option::unwrap).collect()
}

fn assert_close(names: &[String], exact: &[Option<f64>], reference: &[f64], tol: f64) {
    for ((n, a), b) in names.iter().zip(exact).zip(reference) {
        let a = a.unwrap();
        assert!(
            (a / b - 1.0).abs() < tol,
            "{n}: exact {a}, central differences {b}"
        );
    }
}

#[test]
fn foster_predictions_with_the_volume_match_central_differences() {
    let text = "model = \"foster\"\nper_condition = []\nobservables = [\"flow\", \"ppl\", \"volume\"]\n\
                [[design]]\nname = \"cpap4\"\nconditions = [\"deficient-cpap4\"]\n";
    let c = design::parse::<Foster, 4>("c.toml", text, Path::new(".")).unwrap();
    let exact = predict(&c.designs[0]).unwrap();
    assert_eq!(exact.params, ["cF", "dF", "k", "TLC", "nu", "Rum", "dw"]);
    let reference = central_difference_se(&c, &[0, 1, 2]);
    assert_close(&exact.params, &exact.criteria.relative_se, &reference, 0.01);
    // The volume adds information: no SE grows, k's shrinks.
    let without = text.replace(", \"volume\"", "");
    let c2 = design::parse::<Foster, 4>("c.toml", &without, Path::new(".")).unwrap();
    let flow_ppl = predict(&c2.designs[0]).unwrap().criteria.relative_se;
    for (a, b) in exact.criteria.relative_se.iter().zip(&flow_ppl) {
        assert!(a.unwrap() <= b.unwrap() * (1.0 + 1e-9));
    }
}

#[test]
fn taa_predictions_from_the_rip_bands_match_central_differences() {
    let text = "model = \"taa\"\nparams = [\"Amus\", \"Rum\", \"mrc\", \"k\", \"vrc\", \"vab\"]\n\
                observables = [\"flow\", \"vrc\", \"vab\", \"volume\"]\n\
                [[design]]\nname = \"rip\"\nconditions = [\"baseline\"]\nbreaths = 3\n";
    let c = design::parse::<Taa, 5>("c.toml", text, Path::new(".")).unwrap();
    assert_eq!(c.designs[0].observed, [0, 2, 3, 4]);
    let exact = predict(&c.designs[0]).unwrap();
    let reference = central_difference_se(&c, &[0, 2, 3, 4]);
    assert_close(&exact.params, &exact.criteria.relative_se, &reference, 0.01);
}

#[test]
fn foster_predicted_standard_errors_match_a_study_of_joint_fits() {
    // The deficient lung at CPAP 4 and 8: mechanics shared, A_mus each condition's.
    let text = "model = \"foster\"\nbreaths = 5\n[[design]]\nname = \"4 + 8\"\n\
                conditions = [\"deficient-cpap4\", \"deficient-cpap8\"]\n";
    let c = design::parse::<Foster, 4>("c.toml", text, Path::new(".")).unwrap();
    let check = study(&c.designs[0], 40, 7).unwrap();
    // Four of these 40 stop short of convergence today (not at the iteration cap; the cause is
    // open): the prediction is checked against the 36 that converge.
    assert!(check.converged >= 34, "{} of 40 converged", check.converged);
    for ((name, predicted), empirical) in (check.params.iter())
        .zip(&check.predicted)
        .zip(&check.empirical)
    {
        let predicted = predicted.unwrap();
        // 40 fits estimate an SD to about ±11 %: 3 of those.
        assert!(
            (empirical / predicted - 1.0).abs() < 0.35,
            "{name}: empirical {empirical}, predicted {predicted}"
        );
    }
}

#[test]
fn the_command_line_designs_for_the_files_model_and_refuses_a_mismatch() {
    let root = env!("CARGO_MANIFEST_DIR");
    let foster = format!("{root}/examples/design/foster-cpap.toml");
    let (code, stdout, stderr) = neolung(&["design", "--candidates", &foster, "--json"]);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let designs = v["designs"].as_array().unwrap();
    assert_eq!(designs.len(), 30);
    let pair = designs
        .iter()
        .find(|d| d["name"] == "deficient: CPAP 0 + 8")
        .unwrap();
    assert!(pair["relative_se"]["k"].as_f64().unwrap() > 0.0);
    assert_eq!(pair["params"][7], "Amus@deficient-cpap0");
    // The treated lung is fully recruited from CPAP 6 up: c_F leaves no trace there.
    let cpap6 = designs
        .iter()
        .find(|d| d["name"] == "treated: CPAP 6")
        .unwrap();
    assert_eq!(cpap6["identifiable"], false);

    let dir = tempfile::tempdir().unwrap();
    let lung = dir.path().join("lung.toml");
    let text = "model = \"lung\"\n[[design]]\nname = \"a\"\nconditions = [\"high-none\"]\n";
    std::fs::write(&lung, text).unwrap();
    let lung = lung.display().to_string();
    let (code, _, stderr) = neolung(&["design", "--candidates", &lung, "--model", "foster"]);
    assert_ne!(code, 0);
    assert!(stderr.contains("for model lung, not foster"), "{stderr}");
    let taa = format!("{root}/examples/design/taa-observables.toml");
    let (code, text, stderr) = neolung(&["design", "--candidates", &taa, "--model", "taa"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        text.contains("RIP bands alone") && text.contains("not identifiable"),
        "{text}"
    );
}
