//! `--model foster|taa` from the command line: outputs against independent relations and
//! central differences, and refusals.

use super::cli::neolung;
use serde_json::Value;

pub(super) fn json(args: &[&str]) -> Value {
    let (code, stdout, stderr) = neolung(args);
    assert_eq!(code, 0, "{args:?}: {stderr}");
    serde_json::from_str(&stdout).unwrap()
}

/// The columns of a CSV by header name.
pub(super) fn columns(text: &str) -> std::collections::HashMap<String, Vec<String>> {
    let mut lines = text.lines();
    let head: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let mut out: std::collections::HashMap<String, Vec<String>> =
        head.iter().map(|h| (h.clone(), Vec::new())).collect();
    for line in lines {
        for (h, v) in head.iter().zip(line.split(',')) {
            out.get_mut(h).unwrap().push(v.to_string());
        }
    }
    out
}

fn numbers(c: &std::collections::HashMap<String, Vec<String>>, name: &str) -> Vec<f64> {
    c[name].iter().map(|v| v.parse().unwrap()).collect()
}

#[test]
fn taa_simulation_reports_the_phase_angle_and_its_csv_obeys_the_circuit() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("taa.csv");
    let v = json(&[
        "simulate",
        "--model",
        "taa",
        "--scenario",
        "preterm",
        "--json",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(v["model"], "taa");
    // RR 100: 0.6 s breaths, eight whole ones in 5 s.
    let breaths = v["breaths"].as_array().unwrap();
    assert_eq!(breaths.len(), 8);
    let last = &breaths[7];
    let phase = last["phase"].as_f64().unwrap();
    assert!((90.0..=180.0).contains(&phase), "preterm phase {phase}");
    let (vt, ve) = (last["VT"].as_f64().unwrap(), last["VE"].as_f64().unwrap());
    assert!((ve - 100.0 * vt).abs() < 1e-9 * ve);
    let c = columns(&std::fs::read_to_string(&csv).unwrap());
    for col in ["Vrc", "Vab", "Prc", "Pab", "VA", "Vc"] {
        assert!(c.contains_key(col), "{col}");
    }
    // V_ab = V_A + V_c − V_rc − RV (RV 23 ml), and P_rc from its curve with m_rc = 0.08,
    // v_rc = 4.25 ml: s = 22.6974·m/ln((e^{8/v} − 1)/(e^{0.1/v} − 1)), t = −s ln(e^{8/v} − 1).
    let (va, vc, vrc, vab, prc) = (
        numbers(&c, "VA"),
        numbers(&c, "Vc"),
        numbers(&c, "Vrc"),
        numbers(&c, "Vab"),
        numbers(&c, "Prc"),
    );
    let v_rc = 4.25f64;
    let s = 22.6974 * 0.08 / (((8.0 / v_rc).exp() - 1.0) / ((0.1 / v_rc).exp() - 1.0)).ln();
    let t = -s * ((8.0 / v_rc).exp() - 1.0).ln();
    for i in (0..va.len()).step_by(37) {
        assert!((vab[i] - (va[i] + vc[i] - vrc[i] - 23.0)).abs() < 1e-9);
        let p = t + s * ((vrc[i] / v_rc).exp() - 1.0).ln();
        assert!(
            (prc[i] - p).abs() < 1e-9 * (1.0 + p.abs()),
            "{} vs {p}",
            prc[i]
        );
    }
}

#[test]
fn foster_sensitivity_column_matches_central_differences_of_simulations() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s");
    let (code, _, stderr) = neolung(&[
        "sensitivity",
        "--model",
        "foster",
        "--scenario",
        "deficient-cpap4",
        "--params",
        "cF,Amus",
        "--rtol",
        "1e-11",
        "--atol",
        "1e-11",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    // The lung's layout: DIR/<scenario>/sensitivity.csv, times as the 0.01-s grid has them.
    let text = std::fs::read_to_string(out.join("deficient-cpap4/sensitivity.csv")).unwrap();
    let s = columns(&text);
    assert!(s["t"].iter().all(|t| t.len() == 4), "{:?}", &s["t"][..5]);
    assert_eq!(s["t"][0], "2.00");
    let rows: Vec<usize> = (0..s["output"].len())
        .filter(|&i| s["output"][i] == "Vdot")
        .collect();
    let t: Vec<f64> = rows.iter().map(|&i| s["t"][i].parse().unwrap()).collect();
    let ad: Vec<f64> = rows.iter().map(|&i| s["cF"][i].parse().unwrap()).collect();
    // Ŝ = (μ/σ_y) ∂y/∂μ with σ_y = max |V̇| on the window: undo the scale from the simulations.
    let sim = |cf: f64| {
        let p = dir.path().join(format!("sim{cf}.csv"));
        let (code, _, stderr) = neolung(&[
            "simulate",
            "--model",
            "foster",
            "--scenario",
            "deficient-cpap4",
            "--set",
            &format!("cF={cf}"),
            "--rtol",
            "1e-12",
            "--atol",
            "1e-12",
            "--csv",
            p.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{stderr}");
        let c = columns(&std::fs::read_to_string(&p).unwrap());
        (numbers(&c, "t"), numbers(&c, "Vdot"))
    };
    let h = 8.0 * 1e-4;
    let ((tt, up), (_, down), (_, mid)) = (sim(8.0 + h), sim(8.0 - h), sim(8.0));
    let at = |series: &[f64], time: f64| {
        series[tt.iter().position(|&x| (x - time).abs() < 1e-9).unwrap()]
    };
    let scale = t.iter().map(|&x| at(&mid, x).abs()).fold(0.0, f64::max);
    let fd: Vec<f64> = t
        .iter()
        .map(|&x| 8.0 * (at(&up, x) - at(&down, x)) / (2.0 * h) / scale)
        .collect();
    let peak = fd.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for (a, f) in ad.iter().zip(&fd) {
        assert!((a - f).abs() < 1e-4 * peak, "{a} vs {f}");
    }
}

#[test]
fn foster_identify_covers_ten_scenarios_and_names_its_subsets() {
    let v = json(&["identify", "--model", "foster", "--json"]);
    let scenarios = v["scenarios"].as_array().unwrap();
    assert_eq!(scenarios.len(), 10);
    let params: Vec<&str> = v["params"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p.as_str().unwrap())
        .collect();
    assert_eq!(params.len(), 22);
    for s in scenarios {
        let subset = s["subset"].as_array().unwrap();
        assert_eq!(subset.len(), s["numerical_rank"].as_u64().unwrap() as usize);
        assert!(subset.iter().all(|p| params.contains(&p.as_str().unwrap())));
    }
    assert!(!v["mu_est"].as_array().unwrap().is_empty());
    assert_eq!(v["model"], "foster");
    assert!(
        v["mu_est"]
            .as_array()
            .unwrap()
            .iter()
            .all(|p| v["mu_sens"].as_array().unwrap().contains(p))
    );
}

#[test]
fn taa_fit_recovers_the_truth_within_its_uncertainty() {
    let v = json(&[
        "fit",
        "--model",
        "taa",
        "--scenario",
        "baseline",
        "--params",
        "Amus,mrc,Pfrac",
        "--noise",
        "0.01",
        "--seed",
        "3",
        "--json",
    ]);
    assert_eq!(v["converged"], true);
    let truth = [("Amus", 4.4), ("mrc", 0.4), ("Pfrac", 0.52)];
    for (p, (name, value)) in v["params"].as_array().unwrap().iter().zip(truth) {
        assert_eq!(p["name"], name);
        let (est, se) = (
            p["estimate"].as_f64().unwrap(),
            p["std_error"].as_f64().unwrap(),
        );
        assert!(
            (est - value).abs() < 4.0 * se + 1e-9,
            "{name}: {est} ± {se} vs {value}"
        );
    }
}

#[test]
fn a_start_where_the_rib_cage_empties_is_a_reported_model_failure() {
    // A soft rib cage (m_rc 0.045) under a strong drive (A_mus 5.8), the start seed 10 draws, draws V_rc towards 0, where
    // P_rc → −∞: the integrator gives up, and the fit says so instead of returning numbers,
    // printing its JSON and exiting non-zero.
    let (code, out, err) = neolung(&[
        "fit",
        "--model",
        "taa",
        "--scenario",
        "preterm",
        "--params",
        "Amus,mrc,Pfrac",
        "--noise",
        "0.01",
        "--seed",
        "10",
        "--json",
    ]);
    assert_ne!(code, 0);
    assert!(
        err.contains("the fit did not converge: integration failed"),
        "{err}"
    );
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["converged"], false);
    assert_eq!(v["status"], "model-failure");
    let status = v["status_detail"].as_str().unwrap();
    assert!(status.contains("integration failed"), "{status}");
}

/// A foster recording of treated-cpap2 at A_mus 2.2: its simulated V̇ and P_pl, with
/// `ripple` × a deterministic ripple (a residual that is not the model's), in `dir/rec.csv`.
fn foster_recording(dir: &std::path::Path, ripple: f64) -> std::path::PathBuf {
    let sim = dir.join("sim.csv");
    let (code, _, stderr) = neolung(&[
        "simulate",
        "--model",
        "foster",
        "--scenario",
        "treated-cpap2",
        "--set",
        "Amus=2.2",
        "--csv",
        sim.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let c = columns(&std::fs::read_to_string(&sim).unwrap());
    let (t, q, p) = (numbers(&c, "t"), numbers(&c, "Vdot"), numbers(&c, "Ppl"));
    let mut rec = String::from("t,flow,ppl\n");
    for i in 0..t.len() {
        let (dq, dp) = (0.4 * (37.0 * t[i]).sin(), 0.03 * (53.0 * t[i]).cos());
        let (dq, dp) = (ripple * dq, ripple * dp);
        rec.push_str(&format!("{},{},{}\n", t[i], q[i] + dq, p[i] + dp));
    }
    let data = dir.join("rec.csv");
    std::fs::write(&data, rec).unwrap();
    data
}

#[test]
fn foster_profile_points_are_fits_with_the_profiled_parameter_held() {
    let dir = tempfile::tempdir().unwrap();
    let data = foster_recording(dir.path(), 1.0);
    let data = data.to_str().unwrap();
    let base = [
        "--model",
        "foster",
        "--scenario",
        "treated-cpap2",
        "--data",
        data,
        "--json",
    ];
    let with = |extra: &[&str]| json(&[&["fit"][..], &base, extra].concat());
    let v = with(&[
        "--params",
        "Amus,k",
        "--profile",
        "--profile-params",
        "amus",
    ]);
    let profiles = v["profiles"].as_array().unwrap();
    assert_eq!(profiles.len(), 1);
    let p = &profiles[0];
    assert_eq!(p["name"], "Amus");
    let est = v["fit"]["params"][0]["estimate"].as_f64().unwrap();
    let (lo, hi) = (
        p["profile_low"].as_f64().unwrap(),
        p["profile_high"].as_f64().unwrap(),
    );
    assert!(lo < est && est < hi, "{lo} < {est} < {hi}");
    // Each side's outermost point, re-fitted independently: k alone, with A_mus set to the
    // point's value, reaches the profile's cost and k.
    let points = p["points"].as_array().unwrap();
    let value = |q: &Value| q["value"].as_f64().unwrap();
    let lowest = points
        .iter()
        .min_by(|a, b| value(a).total_cmp(&value(b)))
        .unwrap();
    let highest = points
        .iter()
        .max_by(|a, b| value(a).total_cmp(&value(b)))
        .unwrap();
    for q in [lowest, highest] {
        let set = format!("Amus={:?}", value(q));
        let r = with(&["--params", "k", "--set", &set]);
        let (cost, k) = (
            r["cost"].as_f64().unwrap(),
            r["params"][0]["estimate"].as_f64().unwrap(),
        );
        let (pc, pk) = (
            q["cost"].as_f64().unwrap(),
            q["others"]["k"].as_f64().unwrap(),
        );
        assert!(
            (cost - pc).abs() <= 1e-6 * pc,
            "A_mus {set}: cost {cost} vs profile {pc}"
        );
        assert!(
            (k - pk).abs() <= 1e-4 * pk,
            "A_mus {set}: k {k} vs profile {pk}"
        );
    }
    // `neolung profile` is the same; a parameter not fitted has no profile.
    let (code, _, err) = neolung(
        &[
            &["profile"][..],
            &base,
            &["--params", "Amus", "--profile-params", "k"],
        ]
        .concat(),
    );
    assert!(code != 0 && err.contains("k is not fitted"), "{err}");
}

#[test]
fn foster_fits_a_recording_of_its_observables() {
    let dir = tempfile::tempdir().unwrap();
    let data = foster_recording(dir.path(), 0.0);
    let v = json(&[
        "fit",
        "--model",
        "foster",
        "--scenario",
        "treated-cpap2",
        "--params",
        "Amus",
        "--data",
        data.to_str().unwrap(),
        "--json",
    ]);
    let est = v["params"][0]["estimate"].as_f64().unwrap();
    assert!((est - 2.2).abs() < 1e-5, "{est}");
    // A recording without P_pl is refused with the column named.
    let rows: String = (200..400)
        .map(|i| format!("{},1,3\n", i as f64 * 0.01))
        .collect();
    std::fs::write(&data, format!("t,flow,vrc\n{rows}")).unwrap();
    let (code, _, stderr) = neolung(&[
        "fit",
        "--model",
        "foster",
        "--scenario",
        "treated-cpap2",
        "--params",
        "Amus",
        "--data",
        data.to_str().unwrap(),
    ]);
    assert_ne!(code, 0);
    assert!(stderr.contains("observes none of vrc"), "{stderr}");
}

#[test]
fn taa_morris_screening_runs_on_a_box_file_with_sixty_levels() {
    let dir = tempfile::tempdir().unwrap();
    let boxed = dir.path().join("box.csv");
    std::fs::write(
        &boxed,
        "name,lower,upper\nAmus,1,5\nPfrac,0.2,0.8\nmrc,0.04,0.8\n",
    )
    .unwrap();
    let v = json(&[
        "gsa",
        "--model",
        "taa",
        "--scenario",
        "baseline",
        "--method",
        "morris",
        "--box",
        boxed.to_str().unwrap(),
        "--levels",
        "60",
        "--trajectories",
        "6",
        "--json",
    ]);
    let s = &v["scenarios"][0];
    assert_eq!(s["space"]["names"].as_array().unwrap().len(), 3);
    let m = &s["morris"];
    assert_eq!(m["options"]["levels"], 60);
    assert_eq!(m["runs"], 6 * 4);
    let names: Vec<&str> = m["quantities"]
        .as_array()
        .unwrap()
        .iter()
        .map(|q| q["name"].as_str().unwrap())
        .collect();
    assert!(
        names.contains(&"phase") && names.contains(&"VT"),
        "{names:?}"
    );
}

/// The TAA authors' saved Morris screening (`Morris_results_TAA.mat` in their repository
/// `Preterm-Infant-Asynchrony`; its μ* in `neolung::models::taa::SAVED_MORRIS`), run again on
/// its own box (`examples/gsa/taa-saved-box.csv`) with its 100 trajectories on 60 levels: the
/// phase angle's ten most influential inputs are the authors' ten, and each of the top six has
/// μ* within 15 % of theirs. At 100 trajectories the estimates still scatter by seed: ranks
/// 10–12 (k, K_c, v_ab) lie within 1 degree of each other (5.35, 5.09 and 4.40 at 1000
/// trajectories), so some seeds swap k and K_c, and β's μ* (σ 21°) ranges 11.8–18.4 over
/// seeds 1–8. Seed 1 is fixed here; at 1000 trajectories (seeds 1–3) the top ten are the
/// authors' and the top six within 8 % of theirs at each seed.
#[test]
fn taa_morris_on_the_authors_saved_box_matches_their_saved_mu_star() {
    use neolung::models::taa::SAVED_MORRIS;
    let boxed = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/gsa/taa-saved-box.csv"
    );
    let v = json(&[
        "gsa",
        "--model",
        "taa",
        "--scenario",
        "baseline",
        "--method",
        "morris",
        "--box",
        boxed,
        "--levels",
        "60",
        "--trajectories",
        "100",
        "--seed",
        "1",
        "--json",
    ]);
    let m = &v["scenarios"][0]["morris"];
    assert_eq!(m["failures"]["points"], 0, "{}", m["failures"]);
    let inputs: Vec<&str> = m["inputs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| i.as_str().unwrap())
        .collect();
    assert_eq!(inputs.len(), 25);
    let phase = m["quantities"]
        .as_array()
        .unwrap()
        .iter()
        .find(|q| q["name"] == "phase")
        .unwrap();
    let mu_star: Vec<f64> = (phase["mu_star"].as_array().unwrap().iter())
        .map(|e| e["estimate"].as_f64().unwrap())
        .collect();
    let mut ours: Vec<(&str, f64)> = inputs.iter().copied().zip(mu_star).collect();
    ours.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut top: Vec<&str> = ours[..10].iter().map(|r| r.0).collect();
    let mut theirs: Vec<&str> = SAVED_MORRIS[..10].iter().map(|r| r.name).collect();
    top.sort_unstable();
    theirs.sort_unstable();
    assert_eq!(top, theirs, "ours by μ*: {ours:?}");
    for saved in &SAVED_MORRIS[..6] {
        let mine = ours.iter().find(|r| r.0 == saved.name).unwrap().1;
        let rel = (mine - saved.mu_star).abs() / saved.mu_star;
        assert!(
            rel <= 0.15,
            "{}: μ* {mine} against the authors' {}",
            saved.name,
            saved.mu_star
        );
    }
}

#[test]
fn a_typed_range_scales_every_analysed_value_and_keeps_a_zero_one_at_zero() {
    let args = [
        "gsa",
        "--model",
        "foster",
        "--scenario",
        "treated-cpap0",
        "--method",
        "morris",
        "--trajectories",
        "2",
        "--range",
        "0.5,1.5",
    ];
    let v = json(&[&args[..], &["--json"]].concat());
    let b = &v["scenarios"][0]["space"];
    let names = b["names"].as_array().unwrap();
    assert_eq!(names.len(), 21, "{b:?}"); // the 22 analysed but c_w = 0: no range × 0
    let amus = names.iter().position(|n| n == "Amus").unwrap();
    assert_eq!(
        (b["lower"][amus].as_f64(), b["upper"][amus].as_f64()),
        (Some(0.5 * 1.85), Some(1.5 * 1.85))
    );
    let (code, _, err) = neolung(&[&args[..], &["--params", "Amus,cw"]].concat());
    assert!(code != 0 && err.contains("cw has the value 0"), "{err}");
}

#[test]
fn scenarios_list_each_models_table() {
    let v = json(&["scenarios", "--model", "taa", "--json"]);
    assert_eq!(v["scenarios"].as_array().unwrap().len(), 16);
    assert_eq!(v["params"].as_array().unwrap().len(), 29);
    let v = json(&["scenarios", "--model", "foster", "--json"]);
    assert_eq!(v["scenarios"].as_array().unwrap().len(), 10);
    assert_eq!(v["params"].as_array().unwrap().len(), 23);
}

#[test]
fn bad_models_values_and_options_are_refused_by_name() {
    for (args, expect) in [
        (
            &["simulate", "--model", "pig", "--scenario", "x"][..],
            "unknown --model 'pig'",
        ),
        (
            &[
                "simulate",
                "--model",
                "taa",
                "--scenario",
                "baseline",
                "--set",
                "Pfrac=1.5",
            ][..],
            "Pfrac",
        ),
        (
            &["simulate", "--model", "taa", "--scenario", "obstructed"][..],
            "unknown scenario 'obstructed'",
        ),
        (
            &[
                "simulate",
                "--model",
                "foster",
                "--scenario",
                "treated-cpap0",
                "--set",
                "beta=0.1",
            ][..],
            "no parameter named 'beta'",
        ),
        (
            &[
                "simulate",
                "--model",
                "taa",
                "--scenario",
                "baseline",
                "--noise",
                "0.02",
            ][..],
            "--noise applies to --recording FILE or --breathing",
        ),
        (
            &["fit", "--model", "taa", "--scenario", "baseline"][..],
            "--params",
        ),
        (
            &[
                "gsa",
                "--model",
                "taa",
                "--scenario",
                "baseline",
                "--method",
                "dgsm",
            ][..],
            "leave RR out of the box",
        ),
        (
            &[
                "sensitivity",
                "--model",
                "foster",
                "--scenario",
                "treated-cpap0",
                "--params",
                "Pao,k,k",
            ][..],
            "listed twice",
        ),
    ] {
        let (code, _, stderr) = neolung(args);
        assert_eq!(code, 1, "{args:?}");
        assert!(stderr.contains(expect), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
}

/// Probed defects of the box and output files: a box file with a UTF-8 byte-order mark is read
/// (spreadsheets write one), an unknown name is refused saying so once, and `simulate` keeps an
/// existing `--csv` or `--recording` unless `--force` is given, for every model.
#[test]
fn box_files_with_a_bom_and_existing_outputs_are_handled() {
    let dir = tempfile::tempdir().unwrap();
    let bom = dir.path().join("bom.csv");
    std::fs::write(&bom, "\u{feff}name,lower,upper\nAmus,1,5\n").unwrap();
    let b = bom.to_str().unwrap();
    let args = [
        "gsa",
        "--model",
        "taa",
        "--scenario",
        "baseline",
        "--method",
        "morris",
    ];
    let v = json(&[&args[..], &["--box", b, "--trajectories", "2", "--json"]].concat());
    assert_eq!(v["scenarios"][0]["space"]["names"][0], "Amus");
    std::fs::write(&bom, "name,lower,upper\nbogus,1,2\n").unwrap();
    let (code, _, e) = neolung(&[&args[..], &["--box", b]].concat());
    assert_ne!(code, 0);
    assert_eq!(e.matches("no parameter named 'bogus'").count(), 1, "{e}");
    for (model, scenario) in [("lung", "high-none"), ("foster", "treated-cpap0")] {
        let csv = dir.path().join(format!("{model}.csv"));
        std::fs::write(&csv, "mine").unwrap();
        let c = csv.to_str().unwrap();
        let run = [
            "simulate",
            "--model",
            model,
            "--scenario",
            scenario,
            "--t-end",
            "1",
            "--csv",
            c,
        ];
        let (code, _, e) = neolung(&run);
        assert_ne!(code, 0);
        assert!(e.contains("exists; refusing to overwrite"), "{e}");
        assert_eq!(std::fs::read_to_string(&csv).unwrap(), "mine");
        let (code, _, e) = neolung(&[&run[..], &["--force"]].concat());
        assert_eq!(code, 0, "{e}");
        assert!(
            std::fs::read_to_string(&csv)
                .unwrap()
                .starts_with("scenario,")
        );
    }
    let rec = dir.path().join("rec.csv");
    std::fs::write(&rec, "mine").unwrap();
    let (code, _, e) = neolung(&[
        "simulate",
        "--scenario",
        "high-none",
        "--recording",
        rec.to_str().unwrap(),
    ]);
    assert_ne!(code, 0);
    assert!(e.contains("exists; refusing to overwrite"), "{e}");
}

/// `--initial-pel` on the models: `frc` is the default balance; a value starts the solve there
/// (the first row's P_el is it, exactly) and the tidal volume then differs in the first breath
/// only a little; `published` is refused, naming why.
#[test]
fn foster_and_taa_take_an_initial_pel() {
    let dir = tempfile::tempdir().unwrap();
    for (model, scenario, state) in [
        ("foster", "treated-cpap0", "Pel"),
        ("taa", "baseline", "Pel"),
    ] {
        let base = [
            "simulate",
            "--model",
            model,
            "--scenario",
            scenario,
            "--t-end",
            "2",
            "--json",
        ];
        let frc = json(&[&base[..], &["--initial-pel", "frc"]].concat());
        let default = json(&base);
        assert_eq!(frc["breaths"], default["breaths"]);
        assert_eq!(frc["initial_pel"], frc["pel_at_frc"]);
        let csv = dir.path().join(format!("{model}.csv"));
        let args = [
            &base[..7],
            &["--initial-pel", "2.5", "--csv", csv.to_str().unwrap()],
        ]
        .concat();
        let (code, _, e) = neolung(&args);
        assert_eq!(code, 0, "{e}");
        let c = columns(&std::fs::read_to_string(&csv).unwrap());
        assert_eq!(numbers(&c, state)[0], 2.5);
        assert_ne!(numbers(&c, state)[0], frc["pel_at_frc"].as_f64().unwrap());
        let (code, _, e) = neolung(&[&base[..7], &["--initial-pel", "published"]].concat());
        assert_ne!(code, 0);
        assert!(e.contains("has no published P_el(0)"), "{e}");
    }
}

/// A fit of another model that does not converge says why and exits non-zero, as the lung's
/// does, its output still printed.
#[test]
fn an_unconverged_fit_of_another_model_says_why() {
    // Seed 4 draws a start (0.5–1.5 × the truth) where the deficient lung cannot be integrated.
    let (code, out, err) = neolung(&[
        "fit",
        "--model",
        "foster",
        "--scenario",
        "deficient-cpap0",
        "--params",
        "cF,dF,k,TLC,nu,Rum,dw,Amus",
        "--noise",
        "0.02",
        "--seed",
        "4",
    ]);
    assert_ne!(code, 0, "{out}");
    assert!(
        err.contains("the fit did not converge: integration failed"),
        "{err}"
    );
    let first = out.lines().next().unwrap();
    assert!(
        first.starts_with("unconverged fit of foster deficient-cpap0 (ad Jacobian")
            && first.contains("model-failure"),
        "{first}"
    );
}

/// DGSM of the other models: the screen's exact gradients of the breath quantities against
/// central differences of its values at two steps, and the command line's DGSM.
#[test]
fn the_screens_exact_gradients_match_central_differences() {
    use neolung::gsa::Quantities;
    use neolung::models::catalogue::{Catalogued, Screen};
    use neolung::models::foster::Foster;
    use neolung::models::taa::Taa;
    fn check<M: Catalogued<N>, const N: usize>(scenario: &str, names: &[&str])
    where
        neolung::model::StateCount<N>: neolung::model::Dispatch,
    {
        let m = M::scenario(scenario).unwrap();
        let opts = neolung::ode::Options::with_tolerances(1e-10, 1e-10);
        let s = Screen::new(m.clone(), names, 5, opts).unwrap();
        let table = M::table();
        let x: Vec<f64> = (names.iter())
            .map(|n| 1.05 * m.parameter_values()[table.index(n).unwrap()])
            .collect();
        let (values, grads) = s.gradients(&x).unwrap();
        let v = s.values(&x).unwrap();
        for (a, b) in values.iter().zip(&v) {
            assert!((a - b).abs() <= 1e-6 * b.abs().max(1.0), "{a} {b}");
        }
        for j in 0..x.len() {
            let fd = |h: f64| -> Vec<f64> {
                let (mut up, mut down) = (x.clone(), x.clone());
                up[j] += h * x[j];
                down[j] -= h * x[j];
                let (a, b) = (s.values(&up).unwrap(), s.values(&down).unwrap());
                a.iter()
                    .zip(&b)
                    .map(|(a, b)| (a - b) / (2.0 * h * x[j]))
                    .collect()
            };
            let (f1, f2) = (fd(1e-4), fd(2e-4));
            for (k, name) in s.names().iter().enumerate() {
                let g = grads[k][j];
                let scale = g.abs().max(1e-3 * values[k].abs() / x[j].abs());
                assert!(
                    (g - f1[k]).abs() < 1e-3 * scale && (f1[k] - f2[k]).abs() < 1e-2 * scale,
                    "{}: ∂{name}/∂{}: exact {g}, central {} and {}",
                    M::NAME,
                    names[j],
                    f1[k],
                    f2[k]
                );
            }
        }
    }
    check::<Foster, 4>("treated-cpap4", &["k", "Rum", "Amus"]);
    check::<Taa, 5>("baseline", &["Amus", "mrc", "Apic"]);
    let args = [
        "gsa",
        "--model",
        "taa",
        "--scenario",
        "baseline",
        "--method",
        "dgsm",
        "--params",
        "Amus,mrc",
        "--samples",
        "8",
        "--json",
    ];
    let (code, stdout, stderr) = neolung(&args);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let d = &v["scenarios"][0]["dgsm"];
    let mut inputs: Vec<&str> = (d["inputs"].as_array().unwrap().iter())
        .map(|v| v.as_str().unwrap())
        .collect();
    inputs.sort_unstable();
    assert_eq!(inputs, ["Amus", "mrc"]); // in the box's order
    assert!(d["quantities"][0]["nu"][0]["estimate"].as_f64().unwrap() > 0.0);
}

/// The repeated local analysis at a point of the box is the analysis of the model built at
/// that point, its sensitivities by central differences (foster and taa).
#[test]
fn the_local_analysis_at_a_point_is_the_analysis_of_the_model_built_there() {
    use neolung::models::analysis::analyse;
    use neolung::models::catalogue::Catalogued;
    use neolung::models::foster::Foster;
    use neolung::models::screening::{self, BoxChoice, LocalAnalysis};
    use neolung::models::taa::Taa;
    use neolung::ode::Options;
    use neolung::sens::Method;
    use neolung::sens::fd::FdOptions;

    fn check<M: Catalogued<N>, const N: usize>(scenario: &str, names: &[&str], u: &[f64]) {
        let m = M::scenario(scenario).unwrap();
        let names: Vec<String> = names.iter().map(|s| s.to_string()).collect();
        let b = screening::screening_box(&m, &BoxChoice::Own, Some(&names)).unwrap();
        let la = LocalAnalysis::new(scenario, m.clone(), &b, Options::default()).unwrap();
        let at = la.point(u).unwrap();
        let mut values = m.parameter_values();
        // In the box's order, which is the model's own, not the list's.
        let idx: Vec<usize> = (b.iter())
            .map(|(n, ..)| m.parameter_index(n).unwrap())
            .collect();
        for (&i, v) in idx.iter().zip(screening::space(&b).unwrap().point(u)) {
            values[i] = v;
        }
        let there = M::at(values)
            .unwrap()
            .with_initial_pel(m.initial_pel())
            .unwrap();
        let central = Method::Fd(FdOptions::central());
        let fd = analyse(
            &there,
            &idx,
            &central,
            &Options::with_tolerances(1e-11, 1e-11),
        )
        .unwrap();
        for (j, (a, f)) in at.composite.iter().zip(&fd.analysis.composite).enumerate() {
            assert!(
                (a - f).abs() <= 1e-4 * f.abs(),
                "{} {scenario}: composite of {}: local {a}, central differences {f}",
                M::NAME,
                b[j].0
            );
        }
        assert_eq!(at.rank, fd.analysis.rank, "{}", M::NAME);
        assert_eq!(at.numerical_rank, fd.analysis.numerical_rank, "{}", M::NAME);
    }
    check::<Foster, 4>(
        "deficient-cpap4",
        &["k", "Rum", "Amus", "TLC"],
        &[0.2, 0.7, 0.9, 0.4],
    );
    check::<Taa, 5>("baseline", &["Amus", "mrc", "Pfrac"], &[0.8, 0.3, 0.6]);
}

/// `gsa --method local` (and every other method) for foster and taa, split into shards and
/// merged, or killed and resumed, gives the whole run's outputs.
#[test]
fn foster_and_taa_gsa_shards_merge_and_resume_to_the_whole() {
    let small = [
        "--samples",
        "16",
        "--trajectories",
        "3",
        "--bootstrap",
        "20",
    ];
    for (model, scenario, params) in [
        ("foster", "deficient-cpap4", "k,Amus,Rum"),
        ("taa", "baseline", "Amus,mrc,Pfrac"),
    ] {
        let mut base = vec![
            "gsa",
            "--model",
            model,
            "--scenario",
            scenario,
            "--params",
            params,
        ];
        base.extend(small);
        super::cli::gsa_shards_merge_and_resume_to_the_whole(&base);
    }
}

/// The local analysis of foster, from the command line: its JSON, CSV and text.
#[test]
fn foster_gsa_local_reports_each_parameters_subset_count() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("g");
    let args = [
        "gsa",
        "--model",
        "foster",
        "--scenario",
        "treated-cpap0,deficient-cpap8",
        "--method",
        "local",
        "--points",
        "5",
        "--params",
        "k,TLC,Amus",
        "--out",
        out.to_str().unwrap(),
    ];
    let (code, text, err) = neolung(&args);
    assert_eq!(code, 0, "{err}");
    // The deficient lung at CPAP 8 leaves its domain (C_A ≤ 0) at some corners of the box:
    // such points are counted and named, not fatal.
    assert!(
        text.contains("treated-cpap0 — repeated local analysis at 5 of 5")
            && text.contains("deficient-cpap8 — repeated local analysis at "),
        "{text}"
    );
    let v: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("gsa.json")).unwrap()).unwrap();
    assert_eq!(
        (v["model"].as_str(), v["breath"].as_u64()),
        (Some("foster"), Some(5))
    );
    for s in v["scenarios"].as_array().unwrap() {
        let l = &s["local"];
        assert_eq!(l["params"], serde_json::json!(["k", "TLC", "Amus"]));
        let ranks = l["numerical_rank"].as_array().unwrap();
        assert_eq!(
            ranks.len() + l["failures"]["points"].as_u64().unwrap() as usize,
            5
        );
        let used = ranks.len() as u64;
        assert!((l["in_subset"].as_array().unwrap().iter()).all(|n| n.as_u64().unwrap() <= used));
    }
    let csv = std::fs::read_to_string(out.join("local.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 * 3, "{csv}");
    assert!(
        csv.lines().nth(1).unwrap().starts_with("treated-cpap0,k,"),
        "{csv}"
    );
}
