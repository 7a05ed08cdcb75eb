//! Exact sensitivities against independent finite differences and tighter tolerances.

use neolung::lung::params::MU_INC;
use neolung::lung::scenario::Scenario;
use neolung::lung::simulation::SimConfig;
use neolung::ode::Options;
use neolung::sens::fd::{Coordinates, FdOptions, Scheme};
use neolung::sens::{SensParam, ad, fd};

fn tight() -> SimConfig {
    SimConfig {
        solver: Options::with_tolerances(1e-12, 1e-12),
        ..SimConfig::default()
    }
}

/// Column-wise relative 2-norm differences of two Ŝ matrices (same output scales).
fn column_errors(a: &nalgebra::DMatrix<f64>, b: &nalgebra::DMatrix<f64>) -> Vec<f64> {
    (0..a.ncols())
        .map(|j| (a.column(j) - b.column(j)).norm() / b.column(j).norm())
        .collect()
}

/// Central differences with a step per parameter: 1e-4 in ln μ where the column is large, 1e-3
/// where it is small (there solver noise ~ tol/h dominates truncation ~ h²). A sweep shows h²
/// convergence down to ~1e-8 on the large columns.
fn central_per_parameter(
    s: Scenario,
    wrt: &[SensParam],
    column_norms: &[f64],
    scales: (f64, f64),
) -> nalgebra::DMatrix<f64> {
    let cols: Vec<_> = wrt
        .iter()
        .zip(column_norms)
        .map(|(p, &norm)| {
            let opts = FdOptions {
                scheme: Scheme::Central,
                coordinates: Coordinates::Log,
                step: Some(if norm > 1e-2 { 1e-4 } else { 1e-3 }),
            };
            let c = fd::sensitivities(s, &s.params(), &[*p], &tight(), &opts).unwrap();
            c.scaled_matrix_with(scales).unwrap().column(0).into_owned()
        })
        .collect();
    nalgebra::DMatrix::from_columns(&cols)
}

#[test]
fn ad_matches_central_differences_at_tight_tolerance() {
    let wrt: Vec<SensParam> = MU_INC.map(SensParam::Param).to_vec();
    for s in [Scenario::HighNone, Scenario::LowGrunt] {
        let exact = ad::sensitivities(s, &s.params(), &wrt, &tight()).unwrap();
        let a = exact.scaled_matrix().unwrap();
        let norms: Vec<f64> = a.column_iter().map(|c| c.norm()).collect();
        let b = central_per_parameter(s, &wrt, &norms, exact.output_scales());
        for (j, e) in column_errors(&a, &b).iter().enumerate() {
            // A column far below the output scale (β: ‖Ŝ_β‖ ≈ 8e-5) is resolved by differences
            // only to ~1e-6 relative in double precision: with h = 5e-4 … 4e-3 and tolerances
            // 1e-12 … 1e-14 the difference quotients scatter by 1e-6 … 1e-5 around the exact
            // column (rounding of the outputs over thousands of steps, divided by h·‖Ŝ_β‖).
            let bound = if norms[j] > 1e-2 { 1e-6 } else { 5e-6 };
            assert!(*e < bound, "{s} {}: relative column error {e:e}", wrt[j]);
        }
    }
}

#[test]
fn ad_at_1e8_agrees_with_ad_at_1e12() {
    let wrt: Vec<SensParam> = MU_INC.map(SensParam::Param).to_vec();
    for s in Scenario::ALL {
        let loose = ad::sensitivities(s, &s.params(), &wrt, &SimConfig::default()).unwrap();
        let exact = ad::sensitivities(s, &s.params(), &wrt, &tight()).unwrap();
        let a = loose.scaled_matrix_with(exact.output_scales()).unwrap();
        let b = exact.scaled_matrix().unwrap();
        let errors = column_errors(&a, &b);
        for (j, e) in errors.iter().enumerate() {
            assert!(*e < 1e-5, "{s} {}: relative column error {e:e}", wrt[j]);
        }
        // At the tolerance's level also under grunting: the sensitivity equations' Jacobian
        // jumps at each kink, so this needs every kink on the computed solution's own crossing
        // (a kink placed from a long step's collocation polynomial left errors of 1e-6 to 1e-5).
        let mut sorted = errors.clone();
        sorted.sort_by(f64::total_cmp);
        let median = sorted[sorted.len() / 2];
        assert!(
            median < 2e-7,
            "{s}: median relative column error {median:e}"
        );
    }
}

#[test]
fn initial_pressure_sensitivity_matches_differences_and_decays() {
    let s = Scenario::HighGrunt;
    let wrt = [SensParam::InitialPel, SensParam::parse("k").unwrap()];
    let exact = ad::sensitivities(s, &s.params(), &wrt, &tight()).unwrap();
    let a = exact.scaled_matrix().unwrap();
    let norms: Vec<f64> = a.column_iter().map(|c| c.norm()).collect();
    let b = central_per_parameter(s, &wrt, &norms, exact.output_scales());
    let e = column_errors(&a, &b);
    assert!(e[0] < 1e-6 && e[1] < 1e-6, "{e:?}");
    // The start is forgotten: P_el(0) matters far less than k on the analysis window.
    assert!(norms[0] < 1e-2 * norms[1], "{norms:?}");
}

#[test]
fn paper_forward_differences_are_close_but_not_exact() {
    let s = Scenario::LowNone;
    let wrt: Vec<SensParam> = MU_INC.map(SensParam::Param).to_vec();
    let exact = ad::sensitivities(s, &s.params(), &wrt, &tight()).unwrap();
    let f = fd::sensitivities(
        s,
        &s.params(),
        &wrt,
        &SimConfig::default(),
        &FdOptions::default(),
    )
    .unwrap();
    let e = column_errors(
        &f.scaled_matrix_with(exact.output_scales()).unwrap(),
        &exact.scaled_matrix().unwrap(),
    );
    let worst = e.iter().cloned().fold(0.0, f64::max);
    assert!(
        worst < 0.5,
        "forward differences should still resemble the exact matrix: {worst}"
    );
    assert!(
        worst > 1e-7,
        "forward differences at h = 1e-4 carry a visible error: {worst}"
    );
}

#[test]
fn replayed_steps_give_the_direct_dual_solve_bit_for_bit() {
    use neolung::lung::params::MU_EST;
    use neolung::lung::simulation::simulate_recorded;
    // Grunting: the steps include kink landings and branch flips.
    for s in [Scenario::LowGrunt, Scenario::HighCpap] {
        let mut cfg = SimConfig::default();
        cfg.solver.sens_error_control = false;
        let times: Vec<f64> = (0..500).map(|i| 0.01 * i as f64).collect();
        let wrt: Vec<SensParam> = MU_EST.iter().map(|&id| SensParam::Param(id)).collect();
        let rec = simulate_recorded(s, &s.params(), &times, &cfg).unwrap();
        let along = ad::sensitivities_along(&rec, &wrt, &cfg).unwrap();
        let direct = ad::sensitivities_at(s, &s.params(), &wrt, &times, &cfg).unwrap();
        assert_eq!(along.t, direct.t);
        assert_eq!(along.d_vdot, direct.d_vdot, "{s}");
        assert_eq!(along.d_ppl, direct.d_ppl, "{s}");
        assert_eq!(along.vdot, direct.vdot, "{s}");
        assert_eq!(along.stats.steps, direct.stats.steps);
        // The real parts of the replay are the recorded real solve's.
        let real: Vec<f64> = rec.simulation.states.iter().map(|y| y[0]).collect();
        assert_eq!(along.vdot, real);
    }
}

#[test]
fn stage_derivatives_in_one_wide_evaluation_match_the_two_separate_ones() {
    use neolung::lung::model::{ModelParams, N_STATES};
    use neolung::lung::params::{N_PARAMS, ParamId};
    use neolung::lung::simulation::{LungSystem, WideStage, initial_state};
    use neolung::ode::{self, Options};
    use neolung::scalar::Scalar;
    use num_dual::DualSVec64;
    let s = Scenario::HighGrunt;
    let p = s.params();
    // d/dA_mus and d/dk, seeded relatively; the wide constants put them after the 4 states.
    let seeded = |offset: usize| {
        std::array::from_fn::<_, N_PARAMS, _>(|i| {
            let id = ParamId::ALL[i];
            let v = p.values()[i];
            let mut d = [0.0; 6];
            match id {
                ParamId::Amus => d[offset] = v,
                ParamId::k => d[offset + 1] = v,
                _ => {}
            }
            (v, d)
        })
    };
    let narrow = seeded(0).map(|(v, d)| DualSVec64::<2>::from_parts(v, &d[..2]));
    let wide = seeded(4).map(|(v, d)| DualSVec64::<6>::from_parts(v, &d));
    let y0 = initial_state(s.published_pel0()).map(DualSVec64::<2>::from);
    let opts = Options {
        sens_error_control: false,
        ..Options::default()
    };
    let times = [1.0, 3.0, 5.0];
    let plain = LungSystem::new(ModelParams::from_values(&narrow));
    let stage = WideStage::<2, 6>::new(ModelParams::from_values(&wide)).unwrap();
    let one_pass =
        LungSystem::new(ModelParams::from_values(&narrow)).with_stage_derivatives(Box::new(stage));
    let a = ode::solve(&plain, 0.0, y0, &times, &opts).unwrap();
    let b = ode::solve(&one_pass, 0.0, y0, &times, &opts).unwrap();
    assert_eq!(a.stats.steps, b.stats.steps);
    for (ya, yb) in a.y.iter().zip(&b.y) {
        for i in 0..N_STATES {
            assert_eq!(ya[i].re, yb[i].re);
            for k in 0..2 {
                let (da, db) = (ya[i].deriv(k), yb[i].deriv(k));
                assert!(
                    (da - db).abs() <= 1e-12 * da.abs().max(1e-6),
                    "{da} vs {db}"
                );
            }
        }
    }
    // A width that does not add up is refused, not miscomputed.
    assert!(
        WideStage::<2, 7>::new(ModelParams::from_values(
            &[DualSVec64::<7>::from(1.0); N_PARAMS]
        ))
        .is_none()
    );
}
