//! The lung model's global-sensitivity quantities: exact gradients against central differences,
//! a nominal point against the paper's tidal volume, and a box given by its bounds (library and
//! `gsa --box`) against the same box given as a range.

use neolung::gsa::Quantities;
use neolung::gsa::Space;
use neolung::models::bounds;
use neolung::models::catalogue::Catalogued;
use neolung::models::lung::LungModel;
use neolung::models::lung::params::ParamId;
use neolung::models::lung::quantities::{LungQuantities, QUANTITIES};
use neolung::models::lung::scenario::Scenario;
use neolung::models::screening::{self, BoxChoice, screening_box};

/// The lung's screening quantities of `names` in scenario `s` and the box `choice` makes of
/// them (as `neolung gsa` builds them).
fn screened(s: Scenario, names: &[&str], choice: &BoxChoice) -> (Space, LungQuantities) {
    let m = LungModel::scenario(s.name()).unwrap();
    let list: Vec<String> = names.iter().map(|n| n.to_string()).collect();
    let b = screening_box(&m, choice, Some(&list)).unwrap();
    let q = m.screening(names, &Default::default()).unwrap();
    (screening::space(&b).unwrap(), q)
}

#[test]
fn exact_gradients_of_the_breath_quantities_match_central_differences() {
    let wrt = ["gamma", "Rum", "Amus", "dw"];
    let (space, q) = screened(Scenario::LowGrunt, &wrt, &BoxChoice::Range(0.5, 1.5));
    // A point away from the nominal one, so that the misfit has a non-zero gradient.
    let x = space.point(&[0.3, 0.6, 0.45, 0.7]);
    let (v, g) = q.gradients(&x).unwrap();
    // The dual solve steps under sensitivity error control too: its values agree with the real
    // solve's to the tolerance, not bit for bit.
    for (a, b) in v.iter().zip(q.values(&x).unwrap()) {
        assert!((a - b).abs() <= 1e-6 * b.abs(), "{a} vs {b}");
    }
    for (j, &xj) in x.iter().enumerate() {
        for h_rel in [1e-3, 1e-4] {
            let h = h_rel * xj;
            let at = |s: f64| {
                let mut p = x.clone();
                p[j] += s * h;
                q.values(&p).unwrap()
            };
            let (up, down) = (at(1.0), at(-1.0));
            for k in 0..QUANTITIES.len() {
                let fd = (up[k] - down[k]) / (2.0 * h);
                let scale = g[k][j].abs().max(1e-3 * v[k].abs() / xj);
                assert!(
                    (fd - g[k][j]).abs() <= 2e-3 * scale,
                    "∂{}/∂{} AD {} FD(h = {h_rel}) {fd}",
                    QUANTITIES[k],
                    wrt[j],
                    g[k][j]
                );
            }
        }
    }
}

#[test]
fn the_nominal_point_has_the_tuned_tidal_volume_and_no_misfit() {
    // Each scenario's A_mus was tuned for V_T = 6 ml (MODEL.md); high-none comes out slightly
    // under it with the tabulated d_F.
    for s in [Scenario::LowNone, Scenario::HighCpap] {
        let (_, q) = screened(s, &["Amus"], &BoxChoice::Range(0.5, 1.5));
        let v = q
            .values(&[s.params().get(neolung::models::lung::params::ParamId::Amus)])
            .unwrap();
        assert!((v[0] - 6.0).abs() < 0.3, "{s}: V_T {}", v[0]);
        assert!(v[1] > 20.0 && v[1] < 40.0, "{s}: EELV {}", v[1]);
        assert!(v[2] > 0.0 && v[3] > 0.0 && v[4] == 0.0, "{s}: {v:?}");
    }
}

/// The bounds `[a, b] × nominal` of `names` in `scenario`, as `--range a,b` makes them.
fn range_box(scenario: Scenario, names: &[ParamId], (a, b): (f64, f64)) -> bounds::Bounds {
    let p = scenario.params();
    (names.iter())
        .map(|&id| (id.name().to_string(), a * p.get(id), b * p.get(id)))
        .collect()
}

#[test]
fn a_box_by_its_bounds_is_the_same_space_and_quantities_as_by_its_range() {
    let s = Scenario::LowCpap;
    let ids = [ParamId::Amus, ParamId::dw];
    let names = ["Amus", "dw"];
    let (around, q) = screened(s, &names, &BoxChoice::Range(0.6, 1.3));
    let table = neolung::models::lung::table();
    let b = bounds::check(range_box(s, &ids, (0.6, 1.3)), &|n| table.bound_param(n)).unwrap();
    let (uniform, qb) = screened(s, &names, &BoxChoice::Given(b));
    assert_eq!(around.names, uniform.names);
    for (x, y) in around
        .lower
        .iter()
        .chain(&around.upper)
        .zip(uniform.lower.iter().chain(&uniform.upper))
    {
        assert!((x - y).abs() <= 1e-15 * x.abs(), "{x} vs {y}");
    }
    let x = around.point(&[0.2, 0.9]);
    assert_eq!(q.values(&x).unwrap(), qb.values(&x).unwrap());
}

fn neolung_json(args: &[&str]) -> serde_json::Value {
    let (code, stdout, stderr) = super::cli::neolung(args);
    assert_eq!(code, 0, "{args:?}: {stderr}");
    serde_json::from_str(&stdout).unwrap()
}

#[test]
fn lung_gsa_box_file_equals_its_range_selects_by_params_and_refuses_bad_rows() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("box.csv");
    let rows = range_box(Scenario::LowCpap, &[ParamId::Amus, ParamId::dw], (0.5, 1.5));
    let text: String = (rows.iter())
        .map(|(n, a, b)| format!("{n},{a:?},{b:?}\n"))
        .collect();
    std::fs::write(
        &file,
        format!("name,lower,upper\n# the drive and the wall\n{text}"),
    )
    .unwrap();
    let common = [
        "gsa",
        "--scenario",
        "low-cpap",
        "--method",
        "morris",
        "--trajectories",
        "4",
    ];
    let by = |extra: &[&str]| {
        let args: Vec<&str> = common
            .iter()
            .copied()
            .chain(extra.iter().copied())
            .collect();
        neolung_json(&[&args[..], &["--bootstrap", "10", "--json"]].concat())
    };
    let boxed = by(&["--box", file.to_str().unwrap()]);
    let ranged = by(&["--params", "Amus,dw", "--range", "0.5,1.5"]);
    let mu = |v: &serde_json::Value| v["scenarios"][0]["morris"]["quantities"].clone();
    assert_eq!(mu(&boxed), mu(&ranged));
    // --params picks from the box; a parameter the box does not vary is refused by name.
    let one = by(&["--box", file.to_str().unwrap(), "--params", "dw"]);
    assert_eq!(
        one["scenarios"][0]["space"]["names"],
        serde_json::json!(["dw"])
    );
    let (code, _, err) = super::cli::neolung(
        &[
            &common[..],
            &["--box", file.to_str().unwrap(), "--params", "k"],
        ]
        .concat(),
    );
    assert!(code != 0 && err.contains("k is not in the box"), "{err}");
    for (bad, expect) in [
        ("Amus,1,2\nTLC,30,40\n", "line 2"),
        ("Amus,1,2\namus,1,3\n", "Amus is listed twice"),
        ("Ks,-10,-20\n", "Ks needs lower < upper, both a value < 0"),
        ("Amus,1\n", "expected name,lower,upper"),
        ("# nothing\n", "no parameter rows"),
    ] {
        std::fs::write(&file, bad).unwrap();
        let (code, _, err) =
            super::cli::neolung(&[&common[..], &["--box", file.to_str().unwrap()]].concat());
        assert!(
            code != 0 && err.contains(expect) && !err.contains("panicked"),
            "{bad}: {err}"
        );
    }
}
