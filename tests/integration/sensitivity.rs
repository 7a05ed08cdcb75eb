//! Exact sensitivities against independent finite differences and tighter tolerances.

use neolung::models::analysis;
use neolung::models::lung::params::{MU_INC, ParamSet};
use neolung::models::lung::scenario::Scenario;
use neolung::models::lung::simulation::{InitialPel, SimConfig};
use neolung::models::lung::{ANALYSIS_WINDOW, LungModel, SensParam};
use neolung::ode::Options;
use neolung::sens::fd::{Coordinates, FdOptions, Scheme};
use neolung::sens::{Method, Sensitivities};

/// Scenario `s` at `p`, from its published P_el(0): the sensitivities to `wrt` on the grid to
/// the end of the analysis window, through the analysis every model shares.
pub(crate) fn lung_sensitivities(
    s: Scenario,
    p: &ParamSet,
    wrt: &[SensParam],
    opts: &Options,
    method: Method,
) -> Result<Sensitivities, Box<dyn std::error::Error>> {
    let model = LungModel::resolve(s, p, InitialPel::Published)?;
    Ok(analysis::sensitivities(
        &model,
        &SensParam::indices(wrt),
        &method,
        opts,
    )?)
}

fn tight() -> SimConfig {
    let mut o = SimConfig::default();
    o.solver = Options::with_tolerances(1e-12, 1e-12);
    o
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
    scales: Vec<f64>,
) -> nalgebra::DMatrix<f64> {
    let cols: Vec<_> = wrt
        .iter()
        .zip(column_norms)
        .map(|(p, &norm)| {
            let opts = FdOptions::new(
                Scheme::Central,
                Coordinates::Log,
                Some(if norm > 1e-2 { 1e-4 } else { 1e-3 }),
            );
            let c = lung_sensitivities(s, &s.params(), &[*p], &tight().solver, Method::Fd(opts))
                .unwrap();
            c.scaled_matrix_with(ANALYSIS_WINDOW, &scales)
                .unwrap()
                .column(0)
                .into_owned()
        })
        .collect();
    nalgebra::DMatrix::from_columns(&cols)
}

#[test]
fn ad_matches_central_differences_at_tight_tolerance() {
    let wrt: Vec<SensParam> = MU_INC.map(SensParam::Param).to_vec();
    for s in [Scenario::HighNone, Scenario::LowGrunt] {
        let exact = lung_sensitivities(s, &s.params(), &wrt, &tight().solver, Method::Ad).unwrap();
        let a = exact.scaled_matrix(ANALYSIS_WINDOW).unwrap();
        let norms: Vec<f64> = a.column_iter().map(|c| c.norm()).collect();
        let b = central_per_parameter(s, &wrt, &norms, exact.output_scales(ANALYSIS_WINDOW));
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

/// Column errors of Ŝ by AD at the default tolerance against AD at 1e-12.
fn errors_at_default_tolerance(s: Scenario, wrt: &[SensParam]) -> Vec<f64> {
    let loose = lung_sensitivities(
        s,
        &s.params(),
        wrt,
        &SimConfig::default().solver,
        Method::Ad,
    )
    .unwrap();
    let exact = lung_sensitivities(s, &s.params(), wrt, &tight().solver, Method::Ad).unwrap();
    let a = loose
        .scaled_matrix_with(ANALYSIS_WINDOW, &exact.output_scales(ANALYSIS_WINDOW))
        .unwrap();
    let b = exact.scaled_matrix(ANALYSIS_WINDOW).unwrap();
    column_errors(&a, &b)
}

#[test]
fn ad_at_1e8_agrees_with_ad_at_1e12() {
    let wrt: Vec<SensParam> = MU_INC.map(SensParam::Param).to_vec();
    for s in Scenario::ALL {
        let errors = errors_at_default_tolerance(s, &wrt);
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
    let exact = lung_sensitivities(s, &s.params(), &wrt, &tight().solver, Method::Ad).unwrap();
    let a = exact.scaled_matrix(ANALYSIS_WINDOW).unwrap();
    let norms: Vec<f64> = a.column_iter().map(|c| c.norm()).collect();
    let b = central_per_parameter(s, &wrt, &norms, exact.output_scales(ANALYSIS_WINDOW));
    let e = column_errors(&a, &b);
    assert!(e[0] < 1e-6 && e[1] < 1e-6, "{e:?}");
    // The start is forgotten: P_el(0) matters far less than k on the analysis window.
    assert!(norms[0] < 1e-2 * norms[1], "{norms:?}");
}

#[test]
fn paper_forward_differences_are_close_but_not_exact() {
    let s = Scenario::LowNone;
    let wrt: Vec<SensParam> = MU_INC.map(SensParam::Param).to_vec();
    let exact = lung_sensitivities(s, &s.params(), &wrt, &tight().solver, Method::Ad).unwrap();
    let f = lung_sensitivities(
        s,
        &s.params(),
        &wrt,
        &SimConfig::default().solver,
        Method::Fd(FdOptions::default()),
    )
    .unwrap();
    let e = column_errors(
        &f.scaled_matrix_with(ANALYSIS_WINDOW, &exact.output_scales(ANALYSIS_WINDOW))
            .unwrap(),
        &exact.scaled_matrix(ANALYSIS_WINDOW).unwrap(),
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
    use neolung::model::{ParametricModel, solve_recorded};
    use neolung::models::catalogue::Catalogued;
    use neolung::models::lung::params::{MU_EST, ParamId};
    use neolung::sens::ad;
    // Grunting: the steps include kink landings and branch flips.
    for s in [Scenario::LowGrunt, Scenario::HighCpap] {
        let mut opts = Options::default();
        opts.sens_error_control = false;
        let times: Vec<f64> = (0..500).map(|i| 0.01 * i as f64).collect();
        let m = LungModel::scenario(s.name()).unwrap();
        let p = m.parameter_values();
        let wrt = ParamId::indices(&MU_EST);
        let (real, traj) = solve_recorded(&m, &p, &times, &opts).unwrap();
        let along = ad::sensitivities_along(&m, &p, &traj, &wrt, &opts).unwrap();
        let direct = ad::sensitivities_at(&m, &p, &wrt, &times, &opts).unwrap();
        assert_eq!(along.t, direct.t);
        assert_eq!(along.d, direct.d, "{s}");
        assert_eq!(along.y, direct.y, "{s}");
        assert_eq!(along.stats.steps, direct.stats.steps);
        // The real parts of the replay are the recorded real solve's.
        assert_eq!(along.y, real.observables);
    }
}

#[test]
fn stage_derivatives_in_one_wide_evaluation_match_the_two_separate_ones() {
    use neolung::model::{ParametricModel, System, seeded};
    use neolung::models::catalogue::Catalogued;
    use neolung::models::lung::model::N_STATES;
    use neolung::models::lung::params::ParamId;
    use neolung::ode;
    use neolung::scalar::{DenseDual, Scalar};
    use num_dual::DualSVec64;
    let s = Scenario::HighGrunt;
    let m = LungModel::scenario(s.name()).unwrap();
    let p = m.parameter_values();
    // d/dA_mus and d/dk, seeded relatively; the wide constants put them after the 4 states.
    let wrt = ParamId::indices(&[ParamId::Amus, ParamId::k]);
    let narrow = || m.constants(&seeded::<DualSVec64<2>>(&p, &wrt, 0)).unwrap();
    let wide = m
        .constants(&seeded::<DenseDual<6>>(&p, &wrt, N_STATES))
        .unwrap();
    let mut opts = Options::default();
    opts.sens_error_control = false;
    let times = [1.0, 3.0, 5.0];
    let plain = System::new(&m, narrow());
    let one_pass = System::new(&m, narrow()).with_wide_constants::<6>(wide);
    let y0 = m.initial_state(plain.constants());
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
}

/// Without grunting f is smooth at V̇ = 0, but ∂f/∂R_u,mult jumps there: the dual solve must end
/// its steps on those crossings too. Straddling them left the R_u,mult column 9.9× the median
/// column error in high-none (1.1× now).
#[test]
fn the_rumult_column_is_as_accurate_as_the_others_without_grunting() {
    let wrt: Vec<SensParam> = MU_INC.map(SensParam::Param).to_vec();
    let j = wrt.iter().position(|p| p.to_string() == "Rumult").unwrap();
    for s in [Scenario::HighNone, Scenario::LowNone, Scenario::LowCpap] {
        let errors = errors_at_default_tolerance(s, &wrt);
        let mut sorted = errors.clone();
        sorted.sort_by(f64::total_cmp);
        let median = sorted[sorted.len() / 2];
        assert!(
            errors[j] < 3.0 * median,
            "{s}: R_u,mult column error {:e} against the median {median:e}",
            errors[j]
        );
    }
}

/// The pipeline solves only up to the analysis window's end. The integrator steps onto every
/// output and never looks past the next, so the window's values must be those of the whole
/// 5-breath grid's solve, bit for bit, exact and differenced, under grunting (kinks) too.
#[test]
fn the_window_is_the_whole_grids_solve_bit_for_bit() {
    use neolung::models::lung::LungModel;
    let cfg = SimConfig::default();
    let full_grid = cfg.grid().unwrap();
    let wrt = SensParam::parse_list("all").unwrap();
    for s in [Scenario::LowGrunt, Scenario::HighCpap] {
        let model = LungModel::resolve(s, &s.params(), cfg.initial_pel).unwrap();
        for method in [Method::Ad, Method::Fd(FdOptions::default())] {
            let part = lung_sensitivities(s, &s.params(), &wrt, &cfg.solver, method).unwrap();
            let idx = SensParam::indices(&wrt);
            let whole = (method.sensitivities(&model, &idx, &full_grid, &cfg.solver)).unwrap();
            assert_eq!(part.t.last(), Some(&ANALYSIS_WINDOW.1));
            assert!(part.stats.steps < whole.stats.steps, "{s}: no work saved");
            let n = part.t.len();
            assert_eq!(part.t[..], whole.t[..n]);
            for (k, (dp, dw)) in part.d.iter().zip(&whole.d).enumerate() {
                assert_eq!(part.y[k][..], whole.y[k][..n], "{s}, {}", method.name());
                assert_eq!(dp[..], dw[..n], "{s}, {}", method.name());
            }
            let w = ANALYSIS_WINDOW;
            assert_eq!(
                part.scaled_matrix(w).unwrap(),
                whole.scaled_matrix(w).unwrap()
            );
        }
    }
}

/// y' = −k y + g(c, t) with g = 0 and ∂g/∂c undefined (NaN) after t = 0.5, the Jacobian in y
/// left finite: a model whose derivative in one parameter breaks down (as √ at 0 would, were
/// it not to break the state directions too).
struct UndefinedInC;

impl neolung::model::ParametricModel<1> for UndefinedInC {
    type Constants<D: neolung::scalar::Scalar> = [D; 2];
    fn parameter_names(&self) -> Vec<String> {
        vec!["k".into(), "c".into()]
    }
    fn parameter_values(&self) -> Vec<f64> {
        vec![2.0, 1.0]
    }
    fn constants<D: neolung::scalar::Scalar>(
        &self,
        p: &[D],
    ) -> Result<[D; 2], neolung::model::ModelError> {
        neolung::model::fixed_length(p)
    }
    fn map_constants<D: neolung::scalar::Scalar, E: neolung::scalar::Scalar>(
        c: &[D; 2],
        f: impl Fn(D) -> E,
    ) -> [E; 2] {
        c.map(f)
    }
    fn initial_state<D: neolung::scalar::Scalar>(&self, _: &[D; 2]) -> [D; 1] {
        [D::from(1.0)]
    }
    fn rhs<D: neolung::scalar::Scalar>(
        &self,
        c: &[D; 2],
        t: f64,
        y: &[D; 1],
        _: neolung::ode::Side,
    ) -> Result<[D; 1], neolung::ode::RhsError> {
        let decay = -c[0] * y[0];
        if t <= 0.5 {
            return Ok([decay]);
        }
        // NaN where c is seeded, zero elsewhere.
        let dg: Vec<f64> = c[1].parts_ref().map_or(vec![], |d| {
            let nan_if_seeded = |&v: &f64| if v != 0.0 { f64::NAN } else { 0.0 };
            d.as_ref().iter().map(nan_if_seeded).collect()
        });
        Ok([decay + D::from_parts(0.0, &dg)])
    }
    fn observable_names(&self) -> Vec<String> {
        vec!["y".into()]
    }
    fn observables<D: neolung::scalar::Scalar>(
        &self,
        _: &[D; 2],
        _: f64,
        y: &[D; 1],
    ) -> Result<Vec<D>, neolung::model::ModelError> {
        Ok(vec![y[0]])
    }
}

#[test]
fn a_non_finite_sensitivity_is_an_error_not_a_number() {
    use neolung::sens::{SensError, ad};
    let times = [0.25, 1.0];
    let mut off = Options::default();
    off.sens_error_control = false;
    match ad::sensitivities(&UndefinedInC, &[0, 1], &times, &off) {
        Err(SensError::NotFinite { output, param, t }) => {
            assert_eq!((output.as_str(), param.as_str(), t), ("y", "c", 1.0));
        }
        other => panic!("expected NotFinite, got {other:?}"),
    }
    // With error control on, no step past t = 0.5 passes the error test.
    let on = ad::sensitivities(&UndefinedInC, &[0, 1], &times, &Options::default());
    assert!(matches!(on, Err(SensError::Solve(_))), "{on:?}");
    // With k alone there is no c direction to go bad.
    let k_only = ad::sensitivities(&UndefinedInC, &[0], &times, &off).unwrap();
    assert!(k_only.d[0].iter().flatten().all(|v| v.is_finite()));
}
