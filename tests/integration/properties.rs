//! Properties over random parameter sets: within [0.5, 2] × nominal for the 20 analysed
//! parameters, a solve either succeeds or returns a typed error (never a panic, never a
//! non-finite number), and where it succeeds the exact sensitivities agree with central
//! differences of independent real solves.

use neolung::models::lung::params::{MU_INC, ParamSet};
use neolung::models::lung::scenario::Scenario;
use neolung::models::lung::simulation::{SimConfig, simulate};
use neolung::models::lung::{ANALYSIS_WINDOW, SensParam};
use neolung::ode::Options;
use neolung::sens::Method;
use neolung::sens::fd::{Coordinates, FdOptions, Scheme};
use proptest::prelude::*;

/// A scenario's table with each analysed parameter scaled by its factor; `None` where a factor
/// leaves a parameter's domain or breaks a cross-parameter constraint (a typed refusal too).
fn scaled(s: Scenario, factors: &[f64]) -> Option<ParamSet> {
    let mut p = s.params();
    for (&id, &f) in MU_INC.iter().zip(factors) {
        let v = p.get(id) * f;
        p.set(id, v).ok()?;
    }
    Some(p)
}

fn scenario() -> impl Strategy<Value = Scenario> {
    prop::sample::select(Scenario::ALL.to_vec())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn random_parameters_simulate_or_fail_with_a_typed_error(
        s in scenario(),
        factors in prop::collection::vec(0.5f64..2.0, 20),
    ) {
        let Some(p) = scaled(s, &factors) else { return Ok(()); };
        match simulate(s, &p, &SimConfig::default()) {
            Ok(sim) => {
                for (y, o) in sim.states.iter().zip(&sim.outputs) {
                    prop_assert!(y.iter().all(|v| v.is_finite()));
                    prop_assert!(o.ppl.is_finite() && o.va.is_finite());
                }
            }
            // Every failure is a typed error with a message naming what went wrong.
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 6, ..ProptestConfig::default() })]

    #[test]
    fn exact_sensitivities_agree_with_central_differences_at_random_parameters(
        s in scenario(),
        factors in prop::collection::vec(0.5f64..2.0, 20),
        column in 0usize..20,
    ) {
        let Some(p) = scaled(s, &factors) else { return Ok(()); };
        let mut cfg = SimConfig::default();
        cfg.solver = Options::with_tolerances(1e-11, 1e-11);
        let wrt = [SensParam::Param(MU_INC[column])];
        let Ok(exact) = super::sensitivity::lung_sensitivities(s, &p, &wrt, &cfg.solver, Method::Ad) else { return Ok(()); };
        let central = FdOptions::new(Scheme::Central, Coordinates::Log, Some(1e-3));
        let Ok(diff) = super::sensitivity::lung_sensitivities(s, &p, &wrt, &cfg.solver, Method::Fd(central)) else { return Ok(()); };
        let scales = exact.output_scales(ANALYSIS_WINDOW);
        let (a, b) = (exact.scaled_matrix_with(ANALYSIS_WINDOW, &scales)?, diff.scaled_matrix_with(ANALYSIS_WINDOW, &scales)?);
        // Relative to the column, with a floor: a column far below the others' size (~0.1–10)
        // is an insensitive parameter, where differences measure only the solver's noise.
        let norm = a.column(0).norm().max(1e-2);
        let err = (a.column(0) - b.column(0)).norm() / norm;
        prop_assert!(err < 1e-4, "{s} {}: relative difference {err:e}", MU_INC[column]);
    }
}

// The stable-toolchain counterpart of the fuzz targets in `fuzz/`: arbitrary input to the two
// parsers of user files gives a value or an error, never a panic.
proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn any_bytes_parse_as_a_recording_or_an_error(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        if let Ok(r) = neolung::data::Recording::from_bytes("p.csv", &bytes) {
            prop_assert!(r.t.windows(2).all(|w| w[0] < w[1]));
            let _ = r.window("p.csv", (2.0, 4.0), neolung::data::Needs { samples: 6, span: 1.0 });
        }
    }

    #[test]
    fn csv_like_text_parses_as_a_recording_or_an_error(
        text in "(t|flow|ppl|x|flow\\[L/s\\]|\\u{feff}t)(,(t|flow|ppl|x| ppl|flow\\[ml/s\\])){0,4}(\r?\n[-0-9.eE,na ]{0,30}){0,8}"
    ) {
        let _ = neolung::data::Recording::parse("p.csv", &text);
    }

    #[test]
    fn toml_like_text_parses_as_a_config_or_an_error(
        text in "(scenario = \"[a-z-]{0,10}\"\n)?(\\[(params|solver|time|fit|reproduce|x)\\]\n)?([A-Za-z_]{1,8} = ([-0-9.e]{1,8}|\"[a-z]{0,6}\"|\\[[0-9., ]{0,10}\\]|\\{ [a-z]{1,5} = [0-9.]{1,4} \\})\n){0,5}"
    ) {
        if let Ok(c) = neolung::config::Config::parse("p.toml", &text) {
            type Lung = neolung::models::lung::LungModel;
            prop_assert!(c.overrides::<Lung, 4>().is_ok() && c.fitted::<Lung, 4>().is_ok());
        }
    }
}
