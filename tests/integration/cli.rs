//! The command line as a user meets it: outputs and refusals.

use std::process::Command;

pub(crate) fn neolung(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_neolung"))
        .args(args)
        .output()
        .expect("binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn simulate_writes_the_documented_csv_and_json() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("out.csv");
    let (code, stdout, stderr) = neolung(&[
        "simulate",
        "--scenario",
        "low-grunt",
        "--csv",
        csv.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "scenario,t,Vdot,Vc,Pel,Pve,Ppl,Pmus,VA,Vcw,PA,Pldyn,Pcw,Pc,volume"
    );
    let rows: Vec<Vec<f64>> =
        (lines.map(|l| l.split(',').skip(1).map(|x| x.parse().unwrap()).collect())).collect();
    assert_eq!(rows.len(), 501);
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    // The volume relative to FRC is V_A − FRC.
    let frc = v["frc_ml"].as_f64().unwrap();
    assert!(rows.iter().all(|r| (r[13] - (r[7] - frc)).abs() < 1e-12));
    for key in [
        "scenario",
        "frc_ml",
        "pel_at_frc",
        "initial_pel",
        "breaths",
        "solver",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    for key in [
        "steps",
        "rejected_steps",
        "rhs_evals",
        "jacobian_evals",
        "factorizations",
        "wall_seconds",
    ] {
        assert!(v["solver"].get(key).is_some(), "missing solver.{key}");
    }
    let b = &v["breaths"][3];
    for key in [
        "index",
        "tidal_volume_ml",
        "eelv_ml",
        "lung_compliance",
        "chest_wall_compliance",
    ] {
        assert!(b.get(key).is_some(), "missing breaths.{key}");
    }
    assert!((b["tidal_volume_ml"].as_f64().unwrap() - 6.0).abs() < 0.2);
}

#[test]
fn simulate_all_gives_an_array_and_a_table() {
    let (code, stdout, _) = neolung(&["simulate", "--scenario", "all", "--json", "--t-end", "2"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v.as_array().unwrap().len(), 6);
    let (code, stdout, _) = neolung(&[
        "simulate",
        "--scenario",
        "high-cpap",
        "--initial-pel",
        "frc",
    ]);
    assert_eq!(code, 0);
    assert!(
        stdout.contains("high-cpap") && stdout.contains("V_T"),
        "{stdout}"
    );
}

#[test]
fn bad_input_is_refused_clearly() {
    let cases: &[(&[&str], &str)] = &[
        (
            &["simulate", "--scenario", "mid-none"],
            "unknown scenario 'mid-none'",
        ),
        (
            &["simulate", "--scenario", "low-none", "--set", "Foo=1"],
            "no parameter named 'Foo'",
        ),
        (
            &["simulate", "--scenario", "low-none", "--set", "k=abc"],
            "not a number",
        ),
        (
            &["simulate", "--scenario", "low-none", "--set", "Vcmax=0"],
            "parameter Vcmax = 0: needs a value > 0",
        ),
        (
            &["simulate", "--scenario", "low-none", "--set", "dw=-1"],
            "parameter dw = -1: needs a value > 0",
        ),
        (
            &[
                "simulate",
                "--scenario",
                "low-none",
                "--set",
                "k=0.1",
                "--set",
                "k=0.2",
            ],
            "set twice",
        ),
        (
            &["simulate", "--scenario", "low-none", "--set", "Vcmax=0.05"],
            "V_c",
        ),
        (
            &["simulate", "--scenario", "low-none", "--rtol", "1e-30"],
            "rtol = 0.000000000000000000000000000001 cannot be met",
        ),
        (&["simulate", "--scenario", "low-none", "--atol=-1"], "atol"),
        (
            &["simulate", "--scenario", "low-none", "--dt-out", "0"],
            "dt-out",
        ),
        (
            &[
                "simulate",
                "--scenario",
                "low-none",
                "--initial-pel",
                "high",
            ],
            "initial P_el",
        ),
        (
            &["simulate", "--scenario", "low-none", "--set", "V0=35"],
            "'V0' is derived",
        ),
    ];
    for (args, needle) in cases {
        let (code, _, stderr) = neolung(args);
        assert_ne!(code, 0, "{args:?} should fail");
        assert!(stderr.contains(needle), "{args:?}: stderr was {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?} panicked: {stderr}");
    }
}

#[test]
fn reproduce_writes_a_complete_report() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("v");
    let (code, _, stderr) = neolung(&["reproduce", "--quick", "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    let report = std::fs::read_to_string(out.join("REPORT.md")).unwrap();
    assert!(report.contains("## Table *vary*"));
    for section in [
        "## Table *sens_rank*",
        "## Table *subset*",
        "## Fig. *composite*",
        "## AD versus FD",
        "## Identifiability of a fit",
    ] {
        assert!(report.contains(section), "missing {section}");
    }
    let (local, global) = report
        .split_once("## Global sensitivity")
        .expect("the report has the section Global sensitivity");
    assert!(global.contains("**Total Sobol' indices S_T of the misfit**"));
    assert!(global.contains("What it says about μ_est"));
    for row in global.lines().filter(|l| l.starts_with("| ")) {
        assert!(
            !row.contains("n/a") && !row.contains("NaN") && !row.contains("|  |"),
            "{row}"
        );
    }
    for sym in ["γ", "k", "R_u,m", "A_mus", "R_u,mult", "d_w", "β"] {
        let rows: Vec<&str> = local
            .lines()
            .filter(|l| l.starts_with(&format!("| {sym} |")))
            .collect();
        assert_eq!(
            rows.len(),
            2,
            "{sym}: one row in each of sens_rank and subset"
        );
        for row in rows {
            assert!(!row.contains("n/a") && !row.contains("|  |"), "{row}");
        }
    }
    assert!(report.contains("## Noise scaling and the SDs of Table *simulations*"));
    // The NICU recording: every true pause of >= 3 s found, each end within 50 ms.
    let (_, nicu) = report
        .split_once("## Recordings as a NICU has them")
        .expect("the report has the section on NICU recordings");
    let pauses: Vec<&str> = (nicu.lines())
        .skip_while(|l| !l.starts_with("| true start"))
        .skip(2)
        .take_while(|l| l.starts_with("| "))
        .collect();
    assert_eq!(pauses.len(), 3, "{nicu}");
    for row in pauses {
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        for err in &cells[6..8] {
            let ms: f64 = err.parse().unwrap_or(f64::INFINITY);
            assert!(ms.abs() <= 50.0, "{row}");
        }
    }
    // Per scenario: its Table vary row, its Table simulations rows (3 noise levels) and its
    // noise-scaling row, all complete.
    for s in [
        "high-none",
        "high-grunt",
        "high-cpap",
        "low-none",
        "low-grunt",
        "low-cpap",
    ] {
        let vary = report
            .lines()
            .find(|l| l.starts_with(&format!("| {s} | 2")))
            .unwrap_or_else(|| panic!("no vary row for {s}"));
        assert!(!vary.contains("n/a") && !vary.contains("|  |"), "{vary}");
        let rows: Vec<&str> = report
            .lines()
            .filter(|l| l.starts_with(&format!("| {s} | ")) && l.matches(" / ").count() >= 6)
            .collect();
        assert!(
            rows.len() >= 3,
            "{s}: Table simulations rows for 3 noise levels"
        );
        for row in rows {
            assert!(!row.contains("n/a") && !row.contains("NaN"), "{row}");
        }
        let row = report
            .lines()
            .find(|l| l.starts_with(&format!("| {s} | ")) && l.matches(r" \| ").count() == 6)
            .unwrap_or_else(|| panic!("{s}: no noise-scaling row"));
        assert!(!row.contains("n/a") && !row.contains("NaN"), "{row}");
    }
    for fig in [
        "states",
        "composite",
        "fd_step_sweep",
        "all_means",
        "costave_noise",
        "gradnorm_G2",
        "cost_G10",
        "means_7params",
        "gsa_sobol_misfit",
        "gsa_morris_misfit",
        "gsa_sobol_convergence",
        "local_subsets",
        "local_ranks",
    ] {
        assert!(out.join(format!("figures/{fig}.svg")).exists(), "{fig}.svg");
        assert!(out.join(format!("figures/{fig}.png")).exists(), "{fig}.png");
    }
    // Every figure written is shown, and no table has an empty cell.
    for entry in std::fs::read_dir(out.join("figures")).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        if let Some(stem) = name.strip_suffix(".svg") {
            assert!(
                report.contains(&format!("](figures/{stem}.svg)")),
                "{stem} is written but not shown"
            );
        }
    }
    // Every row of a table has its header's cells (an unescaped | in a cell would add one).
    let mut header_cells = None;
    for line in report.lines() {
        if !line.starts_with('|') {
            header_cells = None;
            continue;
        }
        let unescaped = line.replace("\\|", "");
        let cells: Vec<&str> = unescaped.trim_matches('|').split('|').collect();
        assert!(
            cells.iter().all(|c| !c.trim().is_empty()),
            "empty cell: {line}"
        );
        let n = *header_cells.get_or_insert(cells.len());
        assert_eq!(
            cells.len(),
            n,
            "a row with other cells than its header: {line}"
        );
    }
}

#[test]
fn sensitivity_writes_the_scaled_matrix_and_refuses_to_overwrite() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s");
    let args = [
        "sensitivity",
        "--scenario",
        "high-grunt",
        "--params",
        "gamma,k,Pel0",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ];
    let (code, stdout, stderr) = neolung(&args);
    assert_eq!(code, 0, "{stderr}");
    let csv = std::fs::read_to_string(out.join("high-grunt/sensitivity.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next().unwrap(), "t,output,gamma,k,Pel0");
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 400);
    assert!(rows[0].starts_with("2.00,Vdot,") && rows[399].starts_with("3.99,Ppl,"));
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    for key in [
        "scenario",
        "method",
        "params",
        "composite",
        "rank",
        "singular_values",
        "numerical_rank",
        "subset",
        "solver",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert!(v["solver"].get("wall_seconds").is_some());
    let (code, _, stderr) = neolung(&args);
    assert_ne!(code, 0);
    assert!(stderr.contains("--force"), "{stderr}");
    let mut forced = args.to_vec();
    forced.push("--force");
    assert_eq!(neolung(&forced).0, 0);
}

/// `neolung` run with `NEOLUNG_PORTABLE=1` (the baseline SSE2 kernels only) or without it (the
/// AVX2 copies where the CPU has them).
fn neolung_kernels(portable: bool, args: &[&str]) -> String {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_neolung"));
    if portable {
        cmd.env("NEOLUNG_PORTABLE", "1");
    } else {
        cmd.env_remove("NEOLUNG_PORTABLE");
    }
    let out = cmd.args(args).output().expect("binary runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// The AVX2 copies of the wide kernels must compute the baseline's numbers bit for bit: the 20
/// exact sensitivities of a grunting scenario (every digit written, kinks and error control
/// included), and a whole fit (its replayed sensitivities). On a CPU without AVX2 both runs take
/// the baseline path and agree trivially.
#[test]
fn wide_vector_kernels_agree_with_the_portable_ones_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let csv = |portable: bool| {
        let out = dir.path().join(if portable { "portable" } else { "wide" });
        let args = ["sensitivity", "--scenario", "low-grunt", "--params", "all"];
        let mut args = args.to_vec();
        args.extend(["--out", out.to_str().unwrap()]);
        neolung_kernels(portable, &args);
        std::fs::read_to_string(out.join("low-grunt/sensitivity.csv")).unwrap()
    };
    let (wide, portable) = (csv(false), csv(true));
    assert_eq!(wide.lines().count(), 401);
    assert!(wide == portable, "the sensitivity matrices differ");
    let fit = |portable: bool| {
        let args = [
            "fit",
            "--scenario",
            "low-none",
            "--noise",
            "0.02",
            "--seed",
            "3",
            "--json",
        ];
        let mut v: serde_json::Value =
            serde_json::from_str(&neolung_kernels(portable, &args)).unwrap();
        v.as_object_mut().unwrap().remove("wall_seconds");
        v
    };
    let (wide, portable) = (fit(false), fit(true));
    assert!(wide["iterations"].as_u64().unwrap() > 0);
    assert_eq!(wide, portable);
}

#[test]
fn identify_finds_the_papers_estimated_subset() {
    let (code, stdout, stderr) = neolung(&["identify", "--json"]);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    for key in [
        "scenarios",
        "average_rank",
        "average_composite",
        "chosen_count",
        "mu_est",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["scenarios"].as_array().unwrap().len(), 6);
    let mut ours: Vec<String> = v["mu_est"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap().to_string())
        .collect();
    ours.sort();
    let mut paper = vec!["gamma", "k", "Rum", "Rumult", "Amus", "dw"];
    paper.sort();
    assert_eq!(ours, paper);
}

#[test]
fn bad_sensitivity_input_is_refused_clearly() {
    let cases: &[(&[&str], &str)] = &[
        (
            &[
                "sensitivity",
                "--scenario",
                "low-none",
                "--params",
                "gamma,foo",
            ],
            "unknown parameter 'foo'",
        ),
        (
            &[
                "sensitivity",
                "--scenario",
                "low-none",
                "--params",
                "gamma,k,gamma",
            ],
            "listed twice",
        ),
        (
            &["sensitivity", "--scenario", "low-none", "--params", "TLC"],
            "not one of the 20 analysed",
        ),
        (
            &[
                "sensitivity",
                "--scenario",
                "low-none",
                "--method",
                "fd",
                "--fd-step",
                "0",
            ],
            "--fd-step 0 must lie in (0, 1)",
        ),
        (
            &[
                "sensitivity",
                "--scenario",
                "low-none",
                "--method",
                "ad",
                "--fd-step",
                "1e-3",
            ],
            "--fd-step applies",
        ),
        (
            &["sensitivity", "--scenario", "low-none", "--method", "magic"],
            "--method 'magic'",
        ),
        (
            &[
                "sensitivity",
                "--scenario",
                "low-none",
                "--method",
                "fd",
                "--fd-coordinates",
                "relative",
                "--params",
                "cF",
                "--set",
                "cF=0",
            ],
            "undefined at a zero value",
        ),
        (
            &[
                "sensitivity",
                "--scenario",
                "low-none",
                "--sens-error-control",
                "maybe",
            ],
            "--sens-error-control",
        ),
    ];
    for (args, needle) in cases {
        let (code, _, stderr) = neolung(args);
        assert_ne!(code, 0, "{args:?} should fail");
        assert!(stderr.contains(needle), "{args:?}: stderr was {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?} panicked: {stderr}");
    }
}

#[test]
fn fit_runs_on_pseudo_data_and_on_a_recording() {
    let (code, stdout, stderr) =
        neolung(&["fit", "--scenario", "low-none", "--noise", "0", "--json"]);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    for key in [
        "params",
        "converged",
        "status",
        "iterations",
        "cost",
        "gradient_norm",
        "history",
        "rhs_evals",
        "wall_seconds",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    for p in v["params"].as_array().unwrap() {
        for key in ["name", "start", "estimate", "lower", "upper", "truth"] {
            assert!(p.get(key).is_some(), "missing params.{key}");
        }
        let (e, t) = (
            p["estimate"].as_f64().unwrap(),
            p["truth"].as_f64().unwrap(),
        );
        assert!(((e - t) / t).abs() < 1e-3, "{p}");
    }
    // A recording made from the model's own simulation, fitted from nominal after a change.
    let dir = tempfile::tempdir().unwrap();
    let sim_csv = dir.path().join("sim.csv");
    let (code, _, stderr) = neolung(&[
        "simulate",
        "--scenario",
        "low-none",
        "--set",
        "k=0.08",
        "--csv",
        sim_csv.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let text = std::fs::read_to_string(&sim_csv).unwrap();
    let mut rec = String::from("t,flow[ml/s],ppl[cmH2O],scenario\n");
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        rec.push_str(&format!("{},{},{},x\n", f[1], f[2], f[6]));
    }
    let rec_path = dir.path().join("rec.csv");
    std::fs::write(&rec_path, rec).unwrap();
    let (code, stdout, stderr) = neolung(&[
        "fit",
        "--scenario",
        "low-none",
        "--params",
        "k",
        "--data",
        rec_path.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stderr.contains("ignoring columns scenario"), "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let k = v["params"][0]["estimate"].as_f64().unwrap();
    assert!((k - 0.08).abs() < 1e-5, "{k}");
    assert!(v["params"][0]["truth"].is_null());
}

#[test]
fn bad_recordings_and_fit_options_are_refused_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let good_rows: String = (0..200)
        .map(|i| format!("{},{},{}\n", 2.0 + 0.01 * i as f64, 10.0, -2.0))
        .collect();
    let cases: Vec<(Vec<String>, String)> = vec![
        (
            vec![write("a.csv", "t,flow\n2,1\n")],
            "required column missing: a recording holds t, flow and at least one of".into(),
        ),
        (
            vec![write("b.csv", "t,flow,ppl\n2,1,abc\n")],
            "line 2, column 'ppl': 'abc' is not a number".into(),
        ),
        (
            vec![write("c.csv", "t,flow,ppl\n2,NaN,1\n")],
            "line 2, column 'flow'".into(),
        ),
        (
            // A monitor's comment and a blank row: the row's own line is named.
            vec![write(
                "c2.csv",
                "# exported 2026-12-24\nt,flow,ppl\n\n2,1,1\n2.01,x,1\n",
            )],
            "line 5, column 'flow': 'x' is not a number".into(),
        ),
        (
            // Tab-separated, as the first line says.
            vec![write(
                "c3-tabs.csv",
                "t\tflow\tppl\n2\t1\t1\n2.01\tten\t1\n",
            )],
            "line 3, column 'flow': 'ten' is not a number".into(),
        ),
        (
            vec![write("d.csv", "t,flow,ppl\n2,1,1\n1.5,1,1\n")],
            "line 3, column 't': time 1.5 does not increase".into(),
        ),
        (
            vec![write("e.csv", "t,flow,ppl\n2,1,1\n2.01,1,1\n")],
            "fewer than the 6 fitted parameters".into(),
        ),
        (
            vec![
                write("f.csv", &format!("t,flow,ppl\n{good_rows}")),
                "--window".into(),
                "7,8".into(),
            ],
            "outside the recording".into(),
        ),
        (
            // Three samples, 0.03 s of the 2–4 s window, for one parameter: not a breath.
            vec![
                write("g.csv", "t,flow,ppl\n2,1,1\n2.01,1,1\n2.02,1,1\n"),
                "--params".into(),
                "Amus".into(),
            ],
            "cover 0.030 s, less than one breath period (1.000 s)".into(),
        ),
        (
            // A whole recording, but a window of half a breath.
            vec![
                write("h.csv", &format!("t,flow,ppl\n{good_rows}")),
                "--window".into(),
                "2,2.5".into(),
            ],
            "less than one breath period".into(),
        ),
    ];
    for (extra, needle) in cases {
        let mut args = vec![
            "fit".to_string(),
            "--scenario".into(),
            "low-none".into(),
            "--data".into(),
        ];
        args.extend(extra);
        let argv: Vec<&str> = args.iter().map(String::as_str).collect();
        let (code, _, stderr) = neolung(&argv);
        assert_ne!(code, 0, "{args:?} should fail");
        assert!(stderr.contains(&needle), "{args:?}: stderr was {stderr}");
        assert!(stderr.contains(".csv"), "names the file: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
    let opts: &[(&[&str], &str)] = &[
        (
            &["fit", "--scenario", "low-none", "--params", "TLC"],
            "must be one of the 20 analysed",
        ),
        (
            &["fit", "--scenario", "low-none", "--params", "k,k"],
            "listed twice",
        ),
        (
            &["fit", "--scenario", "low-none", "--noise=-0.1"],
            "noise level",
        ),
        (
            &["fit", "--scenario", "low-none", "--jacobian", "magic"],
            "--jacobian 'magic'",
        ),
        (&["study", "--realizations", "0"], "--realizations"),
        (&["study", "--extra-param", "gamma"], "already fitted"),
    ];
    for (args, needle) in opts {
        let (code, _, stderr) = neolung(args);
        assert_ne!(code, 0, "{args:?} should fail");
        assert!(stderr.contains(needle), "{args:?}: stderr was {stderr}");
    }
}

#[test]
fn study_writes_its_records_and_refuses_to_overwrite() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("st");
    let args = [
        "study",
        "--scenario",
        "high-cpap",
        "--noise",
        "0.02",
        "--realizations",
        "3",
        "--jacobian",
        "both",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ];
    let (code, stdout, stderr) = neolung(&args);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["fits"].as_array().unwrap().len(), 6);
    for key in [
        "scenario",
        "noise",
        "realization",
        "jacobian",
        "params",
        "converged",
        "status",
    ] {
        assert!(v["fits"][0].get(key).is_some(), "missing fits.{key}");
    }
    for f in ["fits.csv", "fits.json", "summary.csv", "summary.json"] {
        assert!(out.join(f).exists(), "{f}");
    }
    let (code, _, stderr) = neolung(&args);
    assert_ne!(code, 0);
    assert!(stderr.contains("--force"), "{stderr}");
}

#[test]
fn scenarios_lists_the_table() {
    let (code, stdout, _) = neolung(&["scenarios", "--json"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["scenarios"].as_array().unwrap().len(), 6);
    let params = v["parameters"].as_array().unwrap();
    assert_eq!(params.len(), 26);
    let k = params.iter().find(|p| p["name"] == "Ku").unwrap();
    assert_eq!(k["unit"], "cmH2O·s²/L²");
    assert_eq!(v["derived"].as_array().unwrap().len(), 5);
}

#[test]
fn a_config_file_gives_what_the_equivalent_options_give_and_options_win() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("patient.toml");
    std::fs::write(
        &cfg,
        "scenario = \"low-cpap\"\ninitial_pel = \"frc\"\n[params]\nAmus = 5.5\n\
         [solver]\nrtol = 1e-9\natol = 1e-9\n[time]\nt_end = 2.0\ndt_out = 0.02\n",
    )
    .unwrap();
    let c = cfg.to_str().unwrap();
    let (code, from_file, stderr) = neolung(&["simulate", "--config", c, "--json"]);
    assert_eq!(code, 0, "{stderr}");
    // The same run spelled out in options, with A_mus given.
    let flags = |amus: &str| -> Vec<String> {
        let set = format!("Amus={amus}");
        [
            "simulate",
            "--scenario",
            "low-cpap",
            "--initial-pel",
            "frc",
            "--set",
            &set,
            "--rtol",
            "1e-9",
            "--atol",
            "1e-9",
            "--t-end",
            "2",
            "--dt-out",
            "0.02",
            "--json",
        ]
        .map(String::from)
        .to_vec()
    };
    let run = |args: Vec<String>| neolung(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let (code, from_flags, _) = run(flags("5.5"));
    assert_eq!(code, 0);
    let strip = |s: &str| {
        let mut v: serde_json::Value = serde_json::from_str(s).unwrap();
        v["solver"]["wall_seconds"] = serde_json::Value::Null;
        v
    };
    assert_eq!(strip(&from_file), strip(&from_flags));
    // The command line wins over the file.
    let (code, out, _) = neolung(&["simulate", "--config", c, "--set", "Amus=6", "--json"]);
    assert_eq!(code, 0);
    let (code2, want, _) = run(flags("6"));
    assert_eq!((code, code2), (0, 0));
    assert_eq!(strip(&out), strip(&want));
}

#[test]
fn config_schema_errors_name_file_line_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("[solver]\nrtol = 1e-8\nrtoll = 1e-8\n", "line 3", "rtoll"),
        (
            "scenario = \"low-none\"\n[params]\nVcmax = -1\n",
            "line 3",
            "Vcmax",
        ),
        (
            "[fit]\nparams = [\"gamma\", \"nonsense\"]\n",
            "line 2",
            "params",
        ),
        ("[time]\nt_end = \"long\"\n", "line 2", "t_end"),
    ];
    for (i, (text, line, key)) in cases.iter().enumerate() {
        let path = dir.path().join(format!("c{i}.toml"));
        std::fs::write(&path, text).unwrap();
        for sub in [
            "simulate",
            "fit",
            "sensitivity",
            "study",
            "identify",
            "scenarios",
        ] {
            let (code, _, stderr) = neolung(&[sub, "--config", path.to_str().unwrap()]);
            assert_eq!(code, 1, "{sub} {text}: {stderr}");
            assert!(
                stderr.contains(&format!("c{i}.toml, {line}, key '{key}'")),
                "{sub} {text}: {stderr}"
            );
            assert!(!stderr.contains("panicked"), "{stderr}");
        }
    }
}

#[test]
fn fit_takes_fitted_parameters_and_bounds_from_a_config() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("fit.toml");
    std::fs::write(
        &cfg,
        "scenario = \"high-none\"\n[fit]\nparams = [\"gamma\", \"Amus\"]\n\
         bounds = { Amus = [1.0, 20.0] }\nnoise = 0.0\nseed = 3\n",
    )
    .unwrap();
    let (code, out, stderr) = neolung(&["fit", "--config", cfg.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let params = v["params"].as_array().unwrap();
    assert_eq!(params.len(), 2);
    assert_eq!(params[1]["name"], "Amus");
    assert_eq!(
        (params[1]["lower"].as_f64(), params[1]["upper"].as_f64()),
        (Some(1.0), Some(20.0))
    );
    // Noise-free data: the estimate recovers the truth.
    let (est, truth) = (
        params[1]["estimate"].as_f64().unwrap(),
        params[1]["truth"].as_f64().unwrap(),
    );
    assert!(((est - truth) / truth).abs() < 1e-4, "{est} vs {truth}");
}

/// `fits.json` of a study directory without the wall times (which differ between runs).
fn fits_without_timing(dir: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("fits.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    for f in v.as_array_mut().unwrap() {
        f["wall_seconds"] = serde_json::Value::Null;
    }
    v
}

#[test]
fn an_interrupted_study_keeps_its_fits_and_resumes_to_the_same_results() {
    let dir = tempfile::tempdir().unwrap();
    let (whole, parted) = (dir.path().join("whole"), dir.path().join("parted"));
    let args = |out: &std::path::Path| -> Vec<String> {
        [
            "study",
            "--scenario",
            "low-none",
            "--noise",
            "0.02",
            "--realizations",
            "24",
            "--threads",
            "1",
            "--out",
            out.to_str().unwrap(),
        ]
        .map(String::from)
        .to_vec()
    };
    let a: Vec<String> = args(&whole);
    let (code, _, stderr) = neolung(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(code, 0, "{stderr}");

    // Interrupt with SIGINT once the first fits are in the journal.
    let child = Command::new(env!("CARGO_BIN_EXE_neolung"))
        .args(args(&parted))
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let journal = parted.join("journal.jsonl");
    let t0 = std::time::Instant::now();
    while std::fs::read_to_string(&journal).map_or(0, |t| t.lines().count()) < 2 {
        assert!(t0.elapsed().as_secs() < 60, "no fits journaled");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let pid = child.id().to_string();
    assert!(
        Command::new("kill")
            .args(["-INT", &pid])
            .status()
            .unwrap()
            .success()
    );
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("interrupted") && stderr.contains("--resume"),
        "{stderr}"
    );
    assert!(!parted.join("fits.json").exists());
    let kept = std::fs::read_to_string(&journal).unwrap().lines().count();
    assert!((2..24).contains(&kept), "{kept} fits kept");

    // Without --resume the directory is refused; with other settings the resume is refused.
    let b = args(&parted);
    let b: Vec<&str> = b.iter().map(String::as_str).collect();
    let (code, _, stderr) = neolung(&b);
    assert_eq!(code, 1);
    assert!(stderr.contains("refusing to overwrite"), "{stderr}");
    let mut other = b.clone();
    other[6] = "23";
    other.push("--resume");
    let (code, _, stderr) = neolung(&other);
    assert_eq!(code, 1);
    assert!(stderr.contains("realizations"), "{stderr}");

    let mut resume = b.clone();
    resume.push("--resume");
    let (code, _, stderr) = neolung(&resume);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(fits_without_timing(&whole), fits_without_timing(&parted));
}

#[test]
fn a_journal_cut_short_by_a_hard_kill_loses_only_its_last_record() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s");
    let o = out.to_str().unwrap();
    let base = [
        "study",
        "--scenario",
        "high-cpap",
        "--noise",
        "0.05",
        "--realizations",
        "3",
        "--out",
        o,
    ];
    let (code, _, stderr) = neolung(&base);
    assert_eq!(code, 0, "{stderr}");
    let before = fits_without_timing(&out);
    // Cut the journal in the middle of its last record, as a kill -9 during a write would.
    let journal = out.join("journal.jsonl");
    let text = std::fs::read_to_string(&journal).unwrap();
    let cut = text.trim_end().rfind('\n').unwrap() + 40;
    std::fs::write(&journal, &text[..cut]).unwrap();
    let mut resume = base.to_vec();
    resume.push("--resume");
    let (code, _, stderr) = neolung(&resume);
    assert_eq!(code, 0, "{stderr}");
    assert!(stderr.contains("cut short"), "{stderr}");
    assert_eq!(before, fits_without_timing(&out));
}

#[test]
fn the_readme_tour_runs() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let tour = readme
        .split("## A ten-line tour")
        .nth(1)
        .and_then(|t| t.split("```sh").nth(1))
        .and_then(|t| t.split("```").next())
        .expect("README has the tour");
    let commands: Vec<&str> = tour
        .lines()
        .filter_map(|l| l.trim().strip_prefix("cargo run --release -- "))
        .collect();
    assert!(commands.len() >= 4, "{tour}");
    // Run where a fresh clone's files are, without writing into the repository.
    let dir = tempfile::tempdir().unwrap();
    for folder in ["examples/data", "examples/problem", "examples/design"] {
        std::fs::create_dir_all(dir.path().join(folder)).unwrap();
        for entry in std::fs::read_dir(root.join(folder)).unwrap() {
            let path = entry.unwrap().path();
            std::fs::copy(
                &path,
                dir.path().join(folder).join(path.file_name().unwrap()),
            )
            .unwrap();
        }
    }
    for c in commands {
        let out = Command::new(env!("CARGO_BIN_EXE_neolung"))
            .args(c.split_whitespace())
            .current_dir(dir.path())
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "`neolung {c}` failed: {stderr}");
        assert!(!out.stdout.is_empty(), "`neolung {c}` printed nothing");
    }
}

#[test]
fn fit_gives_the_same_estimates_on_every_accepted_variant_of_a_recording() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let clean = std::fs::read_to_string(root.join("examples/data/recording.csv")).unwrap();
    let rows: Vec<Vec<&str>> = clean
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    let build = |header: &str, row: &dyn Fn(&[&str]) -> String, eol: &str, bom: bool| {
        let mut s = String::from(if bom { "\u{feff}" } else { "" });
        s.push_str(header);
        s.push_str(eol);
        for r in &rows {
            s.push_str(&row(r));
            s.push_str(eol);
        }
        s
    };
    let litres = |v: &str| format!("{:e}", v.parse::<f64>().unwrap() / 1000.0);
    let variants = [
        (
            "bom-crlf",
            build("t,flow,ppl", &|r| r.join(","), "\r\n", true),
        ),
        (
            "spaces",
            build("t, flow, ppl", &|r| r.join(", "), "\n", false),
        ),
        (
            "reordered",
            build(
                "ppl,t,flow",
                &|r| format!("{},{},{}", r[2], r[0], r[1]),
                "\n",
                false,
            ),
        ),
        (
            "extra-column",
            build(
                "t,spo2,flow,ppl",
                &|r| format!("{},93,{},{}", r[0], r[1], r[2]),
                "\n",
                false,
            ),
        ),
        (
            "units",
            build(
                "t[s],flow[L/s],ppl[cmH2O]",
                &|r| format!("{},{},{}", r[0], litres(r[1]), r[2]),
                "\n",
                false,
            ),
        ),
    ];
    let dir = tempfile::tempdir().unwrap();
    let estimates = |path: &std::path::Path| -> Vec<f64> {
        let (code, out, stderr) = neolung(&[
            "fit",
            "--scenario",
            "low-none",
            "--data",
            path.to_str().unwrap(),
            "--json",
        ]);
        assert_eq!(code, 0, "{}: {stderr}", path.display());
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        v["params"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| p["estimate"].as_f64().unwrap())
            .collect()
    };
    let want = estimates(&root.join("examples/data/recording.csv"));
    for (name, text) in variants {
        let path = dir.path().join(format!("{name}.csv"));
        std::fs::write(&path, text).unwrap();
        let got = estimates(&path);
        for (g, w) in got.iter().zip(&want) {
            // Bit-identical data give identical fits; litres round-trip to within an ulp.
            assert!(((g - w) / w).abs() < 1e-9, "{name}: {got:?} vs {want:?}");
        }
    }
}

#[test]
fn a_closed_stdout_ends_quietly_without_a_panic() {
    use std::process::Stdio;
    let mut child = Command::new(env!("CARGO_BIN_EXE_neolung"))
        .args(["study", "--scenario", "low-none", "--realizations", "2"])
        .args(["--noise", "0.02"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The reader goes away before the study prints anything (as `| head` does).
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(141), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn profile_prints_intervals_json_and_figures_and_refuses_unfitted_names() {
    let dir = tempfile::tempdir().unwrap();
    let stem = dir.path().join("prof");
    let (code, stdout, stderr) = neolung(&[
        "profile",
        "--scenario",
        "low-cpap",
        "--params",
        "Amus,dw",
        "--seed",
        "3",
        "--json",
        "--plot",
        stem.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert!(v["convention"].as_str().unwrap().contains("3.84"));
    let profiles = v["profiles"].as_array().unwrap();
    assert_eq!(profiles.len(), 2);
    for (p, fitted) in profiles.iter().zip(v["fit"]["params"].as_array().unwrap()) {
        let (lo, hi) = (
            p["profile_low"].as_f64().unwrap(),
            p["profile_high"].as_f64().unwrap(),
        );
        let est = p["estimate"].as_f64().unwrap();
        assert!(lo < est && est < hi, "{p}");
        // Near the Wald interval on this well-determined pair.
        let (wl, wh) = (
            fitted["ci_low"].as_f64().unwrap(),
            fitted["ci_high"].as_f64().unwrap(),
        );
        assert!(
            (lo - wl).abs() < 0.2 * (wh - wl) && (hi - wh).abs() < 0.2 * (wh - wl),
            "{p}"
        );
        let point = &p["points"][0];
        assert!(point["value"].is_f64() && point["cost"].is_f64());
        assert_eq!(point["others"].as_object().unwrap().len(), 1);
    }
    assert!(dir.path().join("prof.svg").exists() && dir.path().join("prof.png").exists());
    // On a recording too.
    let rec = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/data/recording.csv");
    let (code, stdout, stderr) = neolung(&[
        "profile",
        "--scenario",
        "low-none",
        "--data",
        rec,
        "--params",
        "Amus,dw",
        "--json",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    for p in v["profiles"].as_array().unwrap() {
        assert!(
            p["profile_low"].is_f64() && p["profile_high"].is_f64(),
            "{p}"
        );
    }
    // fit --profile prints the same profile table.
    let (code, stdout, _) = neolung(&[
        "fit",
        "--scenario",
        "low-cpap",
        "--params",
        "Amus",
        "--profile",
    ]);
    assert_eq!(code, 0);
    assert!(
        stdout.contains("profile likelihood") && stdout.contains("Amus"),
        "{stdout}"
    );
    for (args, needle) in [
        (
            &[
                "profile",
                "--scenario",
                "low-cpap",
                "--params",
                "Amus",
                "--profile-params",
                "dw",
            ][..],
            "dw is not fitted",
        ),
        (
            &[
                "profile",
                "--scenario",
                "low-cpap",
                "--profile-params",
                "nope",
            ][..],
            "nope",
        ),
        (
            &["fit", "--scenario", "low-cpap", "--plot", "x"][..],
            "need --profile",
        ),
    ] {
        let (code, _, stderr) = neolung(args);
        assert_ne!(code, 0, "{args:?}");
        assert!(
            stderr.contains(needle) && !stderr.contains("panicked"),
            "{args:?}: {stderr}"
        );
    }
}

const GSA_SMALL: [&str; 12] = [
    "gsa",
    "--scenario",
    "low-cpap",
    "--samples",
    "16",
    "--trajectories",
    "4",
    "--bootstrap",
    "20",
    "--params",
    "Amus,dw,gamma",
    "--json",
];

fn without_wall(mut v: serde_json::Value) -> serde_json::Value {
    if let Some(o) = v.as_object_mut() {
        o.remove("wall_seconds");
    }
    v
}

#[test]
fn gsa_writes_tidy_outputs_identical_at_any_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("g");
    let mut args = GSA_SMALL.to_vec();
    args.extend(["--threads", "1", "--out", out.to_str().unwrap()]);
    let (code, one, stderr) = neolung(&args);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&one).unwrap();
    let s = &v["scenarios"][0];
    assert_eq!(s["scenario"], "low-cpap");
    assert_eq!(s["sobol"]["runs"], 16 * 5);
    assert_eq!(s["morris"]["runs"], 4 * 4);
    assert_eq!(s["dgsm"]["quantities"].as_array().unwrap().len(), 5);
    for (file, header) in [
        (
            "morris.csv",
            "scenario,quantity,input,mu,mu_star,mu_star_low,mu_star_high,sigma,effects",
        ),
        (
            "sobol.csv",
            "scenario,quantity,input,S1,S1_low,S1_high,ST,ST_low,ST_high,variance",
        ),
        (
            "dgsm.csv",
            "scenario,quantity,input,nu,nu_low,nu_high,ST_bound,ST_bound_low,ST_bound_high,sobol_ST",
        ),
    ] {
        let text = std::fs::read_to_string(out.join(file)).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next().unwrap(), header);
        assert_eq!(
            lines.count(),
            5 * 3,
            "{file}: five quantities × three inputs"
        );
    }
    let mut two = GSA_SMALL.to_vec();
    two.extend(["--threads", "2"]);
    let (code, other, stderr) = neolung(&two);
    assert_eq!(code, 0, "{stderr}");
    let w: serde_json::Value = serde_json::from_str(&other).unwrap();
    assert_eq!(without_wall(v), without_wall(w));
    // The output directory is not overwritten without --force.
    let (code, _, stderr) = neolung(&args);
    assert_ne!(code, 0);
    assert!(stderr.contains("refusing to overwrite"), "{stderr}");
}

#[test]
fn gsa_refuses_bad_input_by_name() {
    for (extra, needle) in [
        (vec!["--method", "fast"], "unknown --method 'fast'"),
        (vec!["--range", "1.5,0.5"], "--range '1.5,0.5'"),
        (vec!["--params", "Amus,nope"], "nope"),
        (vec!["--samples", "100"], "power of two"),
        (vec!["--scenario", "mid-none"], "mid-none"),
    ] {
        let mut args = GSA_SMALL.to_vec();
        match args.iter().position(|a| *a == extra[0]) {
            Some(i) => args[i + 1] = extra[1],
            None => args.extend(extra.iter().copied()),
        }
        let (code, _, stderr) = neolung(&args);
        assert_eq!(code, 1, "{extra:?}: {stderr}");
        assert!(stderr.contains(needle), "{extra:?}: {stderr}");
    }
}

#[test]
fn identify_runs_the_three_subset_methods() {
    let (code, stdout, stderr) = neolung(&["identify", "--subset", "all", "--json"]);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let subsets = v["subsets"].as_array().unwrap();
    assert_eq!(subsets.len(), 6);
    for (s, sc) in subsets.iter().zip(v["scenarios"].as_array().unwrap()) {
        assert_eq!(s["svdqr"], sc["subset"]);
        let rho = sc["numerical_rank"].as_u64().unwrap() as usize;
        assert_eq!(s["subspace"]["subset"].as_array().unwrap().len(), rho);
        assert_eq!(s["subspace"]["search"], "exhaustive");
        assert!(s["correlation"]["max_correlation"].as_f64().unwrap() <= 0.95);
        let kept = s["correlation"]["subset"].as_array().unwrap().len();
        assert_eq!(
            kept + s["correlation"]["dropped"].as_array().unwrap().len(),
            20
        );
    }
    let (code, _, stderr) = neolung(&["identify", "--subset", "pca"]);
    assert_eq!(code, 1);
    assert!(stderr.contains("--subset 'pca'"), "{stderr}");
}

/// `base` (a gsa command without `--json`) with the repeated local analysis too, into `out`,
/// plus `extra`.
fn gsa_into(base: &[&str], out: &std::path::Path, extra: &[&str]) -> (i32, String, String) {
    let mut args = base.to_vec();
    args.extend(["--points", "4", "--out", out.to_str().unwrap()]);
    args.extend(extra);
    neolung(&args)
}

/// Every output of a gsa run, its JSON without the wall time.
fn gsa_outputs(dir: &std::path::Path) -> Vec<(String, String)> {
    let mut out = Vec::new();
    for f in [
        "local.csv",
        "morris.csv",
        "sobol.csv",
        "sobol_convergence.csv",
        "dgsm.csv",
    ] {
        out.push((f.to_string(), std::fs::read_to_string(dir.join(f)).unwrap()));
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("gsa.json")).unwrap()).unwrap();
    out.push(("gsa.json".into(), without_wall(json).to_string()));
    out
}

/// The gsa command `base` (every method, the local analysis included) run whole, in three
/// shards on one thread each merged in another order, and killed midway then resumed: the
/// same outputs every way.
pub(super) fn gsa_shards_merge_and_resume_to_the_whole(base: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name);
    let (code, _, stderr) = gsa_into(base, &p("whole"), &["--method", "all"]);
    assert_eq!(code, 0, "{stderr}");
    let whole = gsa_outputs(&p("whole"));
    assert!(whole[0].1.lines().count() > 1, "the local analysis ran");
    for i in 1..=3 {
        let shard = format!("{i}/3");
        let (code, stdout, stderr) = gsa_into(
            base,
            &p(&format!("s{i}")),
            &["--shard", &shard, "--threads", "1"],
        );
        assert_eq!(code, 0, "{stderr}");
        assert!(stdout.contains(&format!("shard {i}/3")), "{stdout}");
        assert!(!p(&format!("s{i}")).join("sobol.csv").exists());
    }
    let dirs: Vec<String> = [3, 1, 2]
        .iter()
        .map(|i| p(&format!("s{i}")).to_str().unwrap().to_string())
        .collect();
    let mut merge = vec!["merge"];
    merge.extend(dirs.iter().map(String::as_str));
    let merged = p("merged");
    merge.extend(["--out", merged.to_str().unwrap()]);
    let (code, _, stderr) = neolung(&merge);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(gsa_outputs(&merged), whole);
    // A run killed midway: half its journal, the last line torn, resumed to the same results.
    let cut = p("cut");
    std::fs::create_dir_all(&cut).unwrap();
    let runs = std::fs::read_to_string(p("whole").join("runs.jsonl")).unwrap();
    std::fs::write(cut.join("runs.jsonl"), &runs[..runs.len() / 2]).unwrap();
    std::fs::copy(
        p("whole").join("runs-config.json"),
        cut.join("runs-config.json"),
    )
    .unwrap();
    let (code, _, stderr) = gsa_into(base, &cut, &["--resume"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stderr.contains("cut short"), "{stderr}");
    assert_eq!(gsa_outputs(&cut), whole);
    let lines = std::fs::read_to_string(cut.join("runs.jsonl")).unwrap();
    assert_eq!(
        lines.lines().count(),
        runs.lines().count(),
        "every run once"
    );
}

/// GSA_SMALL without `--json`.
fn gsa_small() -> Vec<&'static str> {
    GSA_SMALL
        .iter()
        .copied()
        .filter(|a| *a != "--json")
        .collect()
}

#[test]
fn gsa_shards_merge_and_resume_to_the_unsharded_results_bit_for_bit() {
    gsa_shards_merge_and_resume_to_the_whole(&gsa_small());
}

#[test]
fn merge_refuses_missing_repeated_or_foreign_shards() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    for (name, extra) in [
        ("a1", vec!["--shard", "1/2"]),
        ("a2", vec!["--shard", "2/2"]),
        ("b2", vec!["--shard", "2/2", "--seed", "7"]),
    ] {
        let (code, _, stderr) = gsa_into(&gsa_small(), dir.path().join(name).as_path(), &extra);
        assert_eq!(code, 0, "{stderr}");
    }
    let out = p("m");
    for (dirs, needle) in [
        (vec![p("a1")], "missing shard 2/2"),
        (vec![p("a1"), p("a2"), p("a2")], "shard 2/2 is given twice"),
        (vec![p("a1"), p("b2")], "shards of different runs"),
        (vec![p("a1"), p("nowhere")], "not a shard"),
    ] {
        let mut args = vec!["merge"];
        args.extend(dirs.iter().map(String::as_str));
        args.extend(["--out", &out]);
        let (code, _, stderr) = neolung(&args);
        assert_eq!(code, 1, "{dirs:?}: {stderr}");
        assert!(stderr.contains(needle), "{dirs:?}: {stderr}");
    }
    let (code, _, stderr) = gsa_into(
        &gsa_small(),
        dir.path().join("a3").as_path(),
        &["--shard", "3/2"],
    );
    assert_eq!(code, 1);
    assert!(stderr.contains("need 1 ≤ i ≤ N"), "{stderr}");
}

#[test]
fn study_shards_merge_to_the_unsharded_study() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name);
    let study = |out: &std::path::Path, extra: &[&str]| {
        let mut args = vec![
            "study",
            "--scenario",
            "high-none,low-cpap",
            "--noise",
            "0.02,0.1",
            "--realizations",
            "3",
            "--jacobian",
            "both",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend(extra);
        neolung(&args)
    };
    let (code, _, stderr) = study(&p("whole"), &[]);
    assert_eq!(code, 0, "{stderr}");
    for i in 1..=2 {
        let shard = format!("{i}/2");
        let (code, _, stderr) = study(&p(&format!("s{i}")), &["--shard", &shard]);
        assert_eq!(code, 0, "{stderr}");
    }
    let merged = p("merged");
    let (code, stdout, stderr) = neolung(&[
        "merge",
        p("s2").to_str().unwrap(),
        p("s1").to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("24 fits"), "{stdout}");
    assert_eq!(
        fits_without_timing(&merged),
        fits_without_timing(&p("whole"))
    );
    let summary = |d: &std::path::Path| -> serde_json::Value {
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap())
                .unwrap();
        for row in v.as_array_mut().unwrap() {
            row["mean_wall_seconds"] = serde_json::Value::Null;
        }
        v
    };
    assert_eq!(summary(&merged), summary(&p("whole")));
    // One shard alone is not the study.
    let (code, _, stderr) = neolung(&[
        "merge",
        p("s1").to_str().unwrap(),
        "--out",
        p("m1").to_str().unwrap(),
    ]);
    assert_eq!(code, 1);
    assert!(stderr.contains("missing shard 2/2"), "{stderr}");
}
