use super::*;
use crate::model::solve;
use crate::models::lung::LungModel;
use crate::models::lung::params::ParamSet;
use crate::models::test_support::against_central_differences;
use crate::ode::Options;
use crate::sens::{ad, banded};

fn opts(tol: f64) -> Options {
    Options::with_tolerances(tol, tol)
}

#[test]
fn at_nominal_values_it_is_the_seed_model_with_gamma_one_and_alpha_zero() {
    // The seed lung with γ = 1 and β = 1/(1 + e^{c_F/d_F}) has α = 0: the same model, at these
    // values only.
    for name in ["treated-cpap4", "deficient-cpap0"] {
        let f = Foster::scenario(name).unwrap();
        let v = f.values().to_vec();
        let mut set = ParamSet::nominal();
        for (i, id) in IDS.iter().enumerate() {
            set.set(*id, v[i]).unwrap();
        }
        let (cf, df) = (v[0], v[1]);
        set.set(ParamId::gamma, 1.0).unwrap();
        set.set(ParamId::beta, 1.0 / (1.0 + (cf / df).exp()))
            .unwrap();
        let (pel0, _) = f.balance().unwrap();
        let seed = LungModel::new(&set, pel0);
        let times: Vec<f64> = (1..=300).map(|i| i as f64 * 0.01).collect();
        let a = solve(&f, &f.parameter_values(), &times, &opts(1e-10)).unwrap();
        let b = solve(&seed, &seed.parameter_values(), &times, &opts(1e-10)).unwrap();
        for k in 0..2 {
            let scale = b.observables[k].iter().fold(0.0f64, |m, x| m.max(x.abs()));
            for (x, y) in a.observables[k].iter().zip(&b.observables[k]) {
                assert!((x - y).abs() < 1e-7 * scale, "{name} {k}: {x} vs {y}");
            }
        }
    }
}

#[test]
fn exact_sensitivities_match_central_differences_at_two_steps() {
    let m = Foster::scenario("deficient-cpap4").unwrap();
    let times: Vec<f64> = (1..=200).map(|i| 1.0 + i as f64 * 0.01).collect();
    // c_F and d_F (where β no longer keeps α = 0 in the seed's form), k, TLC, A_mus, P_ao's
    // neighbour c_c: every one moves the static balance too.
    let names = ["cF", "dF", "k", "TLC", "Amus", "cc", "Vcmax"];
    let wrt: Vec<usize> = names.iter().map(|n| table().index(n).unwrap()).collect();
    let s = ad::sensitivities(&m, &wrt, &times, &opts(1e-11)).unwrap();
    let cols = against_central_differences(&m, &s, &wrt, &times, &[1e-4, 1e-5], &opts(1e-12));
    assert_eq!(cols.len(), names.len() * 2 * 2);
    for c in cols {
        let (name, k, h) = (names[c.param], c.output, c.h);
        assert!(
            c.err < 2e-4 * c.scale,
            "{name} {k} h {h}: {} of {}",
            c.err,
            c.scale
        );
    }
}

#[test]
fn all_22_parameters_at_once() {
    let m = Foster::scenario("treated-cpap0").unwrap();
    let times: Vec<f64> = (1..=50).map(|i| i as f64 * 0.04).collect();
    let all = table().analysed();
    assert_eq!(all.len(), 22);
    let s = banded::sensitivities_at(&m, &m.parameter_values(), &all, &times, &opts(1e-9)).unwrap();
    assert_eq!(s.params.len(), 22);
    // The same columns as a single dual solve of a part of them.
    let part = ad::sensitivities_at(&m, &m.parameter_values(), &all[..5], &times, &opts(1e-9));
    let part = part.unwrap();
    for k in 0..2 {
        for t in 0..times.len() {
            for j in 0..5 {
                let (a, b) = (s.d[k][t][j], part.d[k][t][j]);
                assert!((a - b).abs() < 1e-5 * (1.0 + b.abs()), "{a} vs {b}");
            }
        }
    }
}

#[test]
fn bad_values_are_refused_with_the_parameter_named() {
    let t = table();
    let mut v = t.nominal();
    for (name, bad) in [
        ("dF", 0.0),
        ("Vcmax", -1.0),
        ("nu", 1.0),
        ("Ks", 3.0),
        ("Rum", f64::NAN),
    ] {
        let mut w = v.clone();
        let e = t
            .assign(&mut w, &format!("{name}={bad}"))
            .unwrap_err()
            .to_string();
        assert!(e.contains(name), "{e}");
    }
    assert!(
        t.assign(&mut v, "beta=0.1")
            .unwrap_err()
            .to_string()
            .contains("no parameter")
    );
    assert!(t.assign(&mut v, "Rumult=2").is_err()); // no multiplier in this model
}
