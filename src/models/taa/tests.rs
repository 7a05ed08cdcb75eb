use super::*;
use crate::models::catalogue::{Catalogued, simulate};
use crate::models::test_support::against_central_differences;
use crate::ode::Options;
use crate::sens::ad;

fn opts(tol: f64) -> Options {
    Options::with_tolerances(tol, tol)
}

#[test]
fn every_scenario_breathes_and_starts_at_its_balance() {
    for s in SCENARIOS {
        let m = Taa::scenario(s.name).unwrap();
        let p = TaaParams::<f64>::from_values(m.values()).unwrap();
        let b = balance(&p).unwrap();
        // The balance: lung volume equals the relaxed chest wall's at P = −P_el.
        let (va, _) = p.lung(b.pel);
        assert!(
            b.residual < 1e-10 && (va - b.frc_ml).abs() < 1e-12,
            "{}",
            s.name
        );
        let sim = simulate(&m, 5.0 * m.period(), 0.01, &opts(1e-8)).unwrap();
        let last = sim.breaths.last().unwrap();
        assert!(
            last[0] > 0.5 && last[0] < 40.0,
            "{}: V_T {}",
            s.name,
            last[0]
        );
        assert!(
            (0.0..=180.0).contains(&last[5]),
            "{}: phase {}",
            s.name,
            last[5]
        );
    }
}

#[test]
fn a_stiffer_rib_cage_and_less_drive_make_the_breathing_paradoxical() {
    // The preterm scenario (compliant chest wall, weak costal diaphragm, no intercostal drive)
    // against the baseline: the rib cage lags the abdomen far more.
    let phase = |name: &str| {
        let m = Taa::scenario(name).unwrap();
        let sim = simulate(&m, 6.0 * m.period(), 0.01, &opts(1e-8)).unwrap();
        sim.breaths.last().unwrap()[5]
    };
    let (base, pre) = (phase("baseline"), phase("preterm"));
    assert!(pre > base + 20.0, "baseline {base}°, preterm {pre}°");
}

#[test]
fn exact_sensitivities_match_central_differences_at_two_steps() {
    let m = Taa::scenario("baseline").unwrap();
    let times: Vec<f64> = (1..=100).map(|i| 1.0 + i as f64 * 0.02).collect();
    // Rib-cage and abdominal curve parameters and the drives move the balance and all four
    // observables.
    let names = [
        "vrc", "vab", "mrc", "Pfrac", "Apic", "Rrc", "Rab", "popn", "TLC",
    ];
    let wrt: Vec<usize> = names.iter().map(|n| table().index(n).unwrap()).collect();
    let s = ad::sensitivities(&m, &wrt, &times, &opts(1e-11)).unwrap();
    // The rib cage's 10 ms start-up transient limits the 1e-12 solves' accuracy: steps of 1e-3
    // and 1e-4 keep the differences' rounding below their truncation.
    let cols = against_central_differences(&m, &s, &wrt, &times, &[1e-3, 1e-4], &opts(1e-12));
    assert_eq!(cols.len(), names.len() * 2 * 4);
    for c in cols {
        let (name, k, h) = (names[c.param], c.output, c.h);
        // A column below a millionth of its observable is at the differences' noise.
        let size = s.y[k].iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let bound = 2e-4 * c.scale + 1e-6 * size;
        assert!(c.err < bound, "{name} {k} h {h}: {} of {}", c.err, c.scale);
    }
}

#[test]
fn bad_values_are_refused_with_the_parameter_named() {
    let t = table();
    for (name, bad) in [
        ("Pfrac", 1.2),
        ("vrc", 0.0),
        ("Rrc", -1.0),
        ("Ks", 1.0),
        ("pran", 0.0),
    ] {
        let mut v = t.nominal();
        let e = t
            .assign(&mut v, &format!("{name}={bad}"))
            .unwrap_err()
            .to_string();
        assert!(e.contains(name), "{e}");
    }
    let mut v = t.nominal();
    v[1] = 70.0; // RV above TLC
    assert!(Taa::new(v).unwrap_err().to_string().contains("TLC"));
}

#[test]
fn the_default_box_is_the_authors() {
    let m = Taa::scenario("baseline").unwrap();
    let b = m.default_box();
    assert_eq!(b.len(), 28);
    let rrc = b.iter().find(|(n, ..)| *n == "Rrc").unwrap();
    assert_eq!((rrc.1, rrc.2), (0.1, 10.0));
}
