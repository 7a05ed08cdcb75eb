//! The integrator against closed-form solutions, tighter tolerances and its own f64 path.

use neolung::model::System;
use neolung::models::lung::model::{ModelParams, N_STATES};
use neolung::models::lung::params::{N_PARAMS, ParamId};
use neolung::models::lung::scenario::Scenario;
use neolung::models::lung::simulation::{SimConfig, initial_state, simulate};
use neolung::models::lung::{LungConstants, LungModel};
use neolung::ode::{self, FailureKind, OdeSystem, Options, RhsError, Side, TimeTerms};
use neolung::report::window_deviation;
use neolung::scalar::Scalar;
use num_dual::DualSVec64;

/// The lung model's system with the given constants (the initial state is passed separately).
fn lung_system<D: Scalar>(
    m: &LungModel,
    model: ModelParams<D>,
) -> System<'_, LungModel, D, N_STATES> {
    System::new(m, LungConstants::new(model, D::from(0.0)))
}

/// Prothero–Robinson: y' = λ (y − sin ωt) + ω cos ωt, y(0) = 0, exact y = sin ωt, so
/// ∂y/∂ω = t cos ωt and ∂y/∂λ = 0, for any stiffness λ < 0.
struct ProtheroRobinson<D> {
    lambda: D,
    omega: D,
}

impl<D: Scalar> OdeSystem<1> for ProtheroRobinson<D> {
    type Scalar = D;
    fn rhs(&self, t: f64, y: &[D; 1], _: Side) -> Result<[D; 1], RhsError> {
        let wt = self.omega * t;
        Ok([self.lambda * (y[0] - wt.sin()) + self.omega * wt.cos()])
    }
    fn rhs_re(&self, tt: &TimeTerms, y: &[f64; 1], _: Side) -> Result<[f64; 1], RhsError> {
        let t = tt.t();
        let (l, w) = (self.lambda.re(), self.omega.re());
        Ok([l * (y[0] - (w * t).sin()) + w * (w * t).cos()])
    }
    fn jacobian(&self, _t: f64, _y: &[f64; 1], _: Side) -> Result<[[f64; 1]; 1], RhsError> {
        Ok([[self.lambda.re()]])
    }
}

#[test]
fn stiff_sensitivities_match_the_closed_form_within_tolerance() {
    let sys = ProtheroRobinson {
        lambda: DualSVec64::<2>::from_parts(-1e4, &[1.0, 0.0]),
        omega: DualSVec64::<2>::from_parts(3.0, &[0.0, 1.0]),
    };
    let times: Vec<f64> = (1..=20).map(|i| i as f64 * 0.1).collect();
    let opts = Options::with_tolerances(1e-12, 1e-12);
    let sol = ode::solve(&sys, 0.0, [DualSVec64::from(0.0)], &times, &opts).unwrap();
    for (t, y) in sol.t.iter().zip(&sol.y) {
        assert!(
            (y[0].re - (3.0 * t).sin()).abs() < 1e-9,
            "y at {t}: {:e}",
            y[0].re - (3.0 * t).sin()
        );
        assert!(
            y[0].deriv(0).abs() < 1e-12,
            "dy/dlambda at {t}: {}",
            y[0].deriv(0)
        );
        let exact = t * (3.0 * t).cos();
        assert!(
            (y[0].deriv(1) - exact).abs() < 1e-9,
            "dy/domega at {t}: {} vs {exact}",
            y[0].deriv(1)
        );
    }
}

/// y' = −p y: y = e^{−pt}, ∂y/∂p = −t e^{−pt}.
struct Decay<D>(D);

impl<D: Scalar> OdeSystem<1> for Decay<D> {
    type Scalar = D;
    fn rhs(&self, _t: f64, y: &[D; 1], _: Side) -> Result<[D; 1], RhsError> {
        Ok([-(self.0 * y[0])])
    }
    fn rhs_re(&self, tt: &TimeTerms, y: &[f64; 1], _: Side) -> Result<[f64; 1], RhsError> {
        let _t = tt.t();
        Ok([-self.0.re() * y[0]])
    }
    fn jacobian(&self, _t: f64, _y: &[f64; 1], _: Side) -> Result<[[f64; 1]; 1], RhsError> {
        Ok([[-self.0.re()]])
    }
}

#[test]
fn decay_sensitivity_is_exact() {
    let p = 2.5;
    let sys = Decay(DualSVec64::<1>::from_parts(p, &[1.0]));
    let opts = Options::with_tolerances(1e-13, 1e-13);
    let sol = ode::solve(&sys, 0.0, [DualSVec64::from(1.0)], &[0.5, 1.0, 2.0], &opts).unwrap();
    for (t, y) in sol.t.iter().zip(&sol.y) {
        let e = (-p * t).exp();
        assert!((y[0].re - e).abs() < 1e-12, "{t}: {:e}", y[0].re - e);
        assert!(
            (y[0].deriv(0) + t * e).abs() < 1e-12,
            "{t}: {:e}",
            y[0].deriv(0) + t * e
        );
    }
}

/// Harmonic oscillator y'' = −y, solved with fixed steps: the error must fall as h^5.
struct Oscillator;

impl OdeSystem<2> for Oscillator {
    type Scalar = f64;
    fn rhs(&self, _t: f64, y: &[f64; 2], _: Side) -> Result<[f64; 2], RhsError> {
        Ok([y[1], -y[0]])
    }
    fn rhs_re(&self, tt: &TimeTerms, y: &[f64; 2], s: Side) -> Result<[f64; 2], RhsError> {
        self.rhs(tt.t(), y, s)
    }
    fn jacobian(&self, _t: f64, _y: &[f64; 2], _: Side) -> Result<[[f64; 2]; 2], RhsError> {
        Ok([[0.0, 1.0], [-1.0, 0.0]])
    }
}

#[test]
fn radau_iia_has_order_five() {
    let t_end = 2.0;
    let err = |h: f64| {
        let mut opts = Options::with_tolerances(1e-14, 1e-14);
        opts.fixed_step = Some(h);
        let sol = ode::solve(&Oscillator, 0.0, [1.0, 0.0], &[t_end], &opts).unwrap();
        let y = sol.y[0];
        ((y[0] - t_end.cos()).powi(2) + (y[1] + t_end.sin()).powi(2)).sqrt()
    };
    let (e1, e2, e3) = (err(0.2), err(0.1), err(0.05));
    let p1 = (e1 / e2).log2();
    let p2 = (e2 / e3).log2();
    assert!(
        (p1 - 5.0).abs() < 0.3 && (p2 - 5.0).abs() < 0.3,
        "orders {p1} {p2} ({e1:e} {e2:e} {e3:e})"
    );
}

/// y' = cos t − k y with k = k₊ while y > 0 and k = 5 while y < 0: f is continuous, ∂f/∂y jumps
/// at y = 0. Each piece is linear with a closed form, so the solution through its kinks is known.
/// k₊ (1 here) may carry a derivative direction.
struct SwitchedDecay<D>(D);

const K_POS: f64 = 1.0;
const K_NEG: f64 = 5.0;

fn negative_branch(side: Side, y: f64) -> bool {
    match side {
        Side::Negative => true,
        Side::Positive => false,
        Side::Auto => y < 0.0,
    }
}

impl<D: Scalar> SwitchedDecay<D> {
    fn rate(&self, side: Side, y: f64) -> D {
        if negative_branch(side, y) {
            D::from(K_NEG)
        } else {
            self.0
        }
    }
}

impl<D: Scalar> OdeSystem<1> for SwitchedDecay<D> {
    type Scalar = D;
    fn rhs(&self, t: f64, y: &[D; 1], side: Side) -> Result<[D; 1], RhsError> {
        Ok([D::from(t.cos()) - self.rate(side, y[0].re()) * y[0]])
    }
    fn rhs_re(&self, tt: &TimeTerms, y: &[f64; 1], side: Side) -> Result<[f64; 1], RhsError> {
        Ok([tt.t().cos() - self.rate(side, y[0]).re() * y[0]])
    }
    fn jacobian(&self, _t: f64, y: &[f64; 1], side: Side) -> Result<[[f64; 1]; 1], RhsError> {
        Ok([[-self.rate(side, y[0]).re()]])
    }
    fn switch(&self, _t: f64, y: &[f64; 1]) -> Option<f64> {
        Some(y[0])
    }
}

/// The closed form of [`SwitchedDecay`] with k₊ = `k_pos` from y(0) = 1 at the times `ts`
/// (increasing): on each piece y = (y0 − p(t0)) e^{−k (t − t0)} + p(t),
/// p = (k cos t + sin t)/(k² + 1), with the crossings of zero located by bisection on that
/// expression.
fn switched_decay_exact(k_pos: f64, ts: &[f64]) -> (Vec<f64>, usize) {
    let p = |k: f64, t: f64| (k * t.cos() + t.sin()) / (k * k + 1.0);
    let piece =
        |k: f64, t0: f64, y0: f64, t: f64| (y0 - p(k, t0)) * (-k * (t - t0)).exp() + p(k, t);
    let (mut t0, mut y0, mut k) = (0.0f64, 1.0f64, k_pos);
    let mut crossings = 0;
    let mut out = Vec::new();
    for &t in ts {
        loop {
            // The next crossing of zero before t, if any (scanning past the start point).
            let mut a = t0 + 1e-9;
            let mut crossing = None;
            while a < t {
                let b = (a + 1e-3).min(t);
                if piece(k, t0, y0, a).signum() != piece(k, t0, y0, b).signum() {
                    let (mut lo, mut hi) = (a, b);
                    for _ in 0..200 {
                        let mid = 0.5 * (lo + hi);
                        if piece(k, t0, y0, mid).signum() == piece(k, t0, y0, lo).signum() {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                    crossing = Some(0.5 * (lo + hi));
                    break;
                }
                a = b;
            }
            match crossing {
                Some(tc) => {
                    (t0, y0) = (tc, 0.0);
                    k = if k == k_pos { K_NEG } else { k_pos };
                    crossings += 1;
                }
                None => break,
            }
        }
        out.push(piece(k, t0, y0, t));
    }
    (out, crossings)
}

#[test]
fn kinks_are_located_and_crossed_as_the_closed_form_says() {
    let ts: Vec<f64> = (1..=40).map(|i| 0.5 * i as f64).collect();
    let (exact, crossings) = switched_decay_exact(K_POS, &ts);
    assert!(crossings >= 5, "{crossings} crossings");
    for tol in [1e-8, 1e-10] {
        let opts = Options::with_tolerances(tol, tol);
        let sol = ode::solve(&SwitchedDecay(K_POS), 0.0, [1.0], &ts, &opts).unwrap();
        assert!(sol.stats.kink_restarts >= crossings, "{:?}", sol.stats);
        let worst = sol
            .y
            .iter()
            .zip(&exact)
            .map(|(y, e)| (y[0] - e).abs())
            .fold(0.0, f64::max);
        assert!(worst < 20.0 * tol, "rtol {tol:e}: worst error {worst:e}");
    }
}

/// Van der Pol in Hairer's scaling, ε = 10⁻⁶: y1' = y2, y2' = ((1 − y1²) y2 − y1)/ε, the
/// standard stiff nonlinear test (relaxation oscillations with fast jumps).
struct VanDerPol;

const VDP_EPS: f64 = 1e-6;

impl OdeSystem<2> for VanDerPol {
    type Scalar = f64;
    fn rhs(&self, _t: f64, y: &[f64; 2], _: Side) -> Result<[f64; 2], RhsError> {
        Ok([y[1], ((1.0 - y[0] * y[0]) * y[1] - y[0]) / VDP_EPS])
    }
    fn rhs_re(&self, tt: &TimeTerms, y: &[f64; 2], s: Side) -> Result<[f64; 2], RhsError> {
        self.rhs(tt.t(), y, s)
    }
    fn jacobian(&self, _t: f64, y: &[f64; 2], _: Side) -> Result<[[f64; 2]; 2], RhsError> {
        Ok([
            [0.0, 1.0],
            [
                (-2.0 * y[0] * y[1] - 1.0) / VDP_EPS,
                (1.0 - y[0] * y[0]) / VDP_EPS,
            ],
        ])
    }
}

#[test]
fn error_control_holds_on_stiff_van_der_pol() {
    let ts: Vec<f64> = (1..=10).map(|i| 0.2 * i as f64).collect();
    let y0 = [2.0, -0.66];
    let solve = |tol: f64| {
        let mut opts = Options::with_tolerances(tol, tol);
        opts.max_steps = 1_000_000;
        ode::solve(&VanDerPol, 0.0, y0, &ts, &opts).unwrap()
    };
    let reference = solve(1e-13);
    for tol in [1e-6, 1e-8, 1e-10] {
        let sol = solve(tol);
        // y1 is O(1); y2 jumps to O(1/ε) inside the fast transitions, so compare y1.
        let worst = sol
            .y
            .iter()
            .zip(&reference.y)
            .map(|(a, b)| (a[0] - b[0]).abs())
            .fold(0.0, f64::max);
        assert!(
            worst < 20.0 * tol,
            "rtol {tol:e}: worst error in y1 {worst:e}"
        );
    }
}

#[test]
fn sensitivities_through_kinks_match_the_closed_form() {
    // ∂y/∂k₊ of the closed form by central differences (its crossings move with k₊), against
    // the dual-number solve. The sensitivity equation's Jacobian jumps at each kink, so this
    // fails unless each step ends on the solution's own crossing.
    let ts: Vec<f64> = (1..=40).map(|i| 0.5 * i as f64).collect();
    let dk = 1e-6;
    let (up, _) = switched_decay_exact(K_POS + dk, &ts);
    let (down, _) = switched_decay_exact(K_POS - dk, &ts);
    let exact: Vec<f64> = up
        .iter()
        .zip(&down)
        .map(|(u, d)| (u - d) / (2.0 * dk))
        .collect();
    let scale = exact.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let k = DualSVec64::<1>::from_parts(K_POS, &[1.0]);
    let y0 = [DualSVec64::<1>::from(1.0)];
    for tol in [1e-8, 1e-10] {
        let sol = ode::solve(
            &SwitchedDecay(k),
            0.0,
            y0,
            &ts,
            &Options::with_tolerances(tol, tol),
        )
        .unwrap();
        let worst = sol
            .y
            .iter()
            .zip(&exact)
            .map(|(y, e)| (y[0].deriv(0) - e).abs())
            .fold(0.0, f64::max);
        assert!(
            worst < 20.0 * tol * scale,
            "rtol {tol:e}: worst error {worst:e} of {scale:e}"
        );
    }
}

#[test]
fn tolerance_1e8_agrees_with_1e12_on_the_analysis_outputs() {
    for s in Scenario::ALL {
        let a = simulate(s, &s.params(), &SimConfig::default()).unwrap();
        let mut tight = SimConfig::default();
        tight.solver = Options::with_tolerances(1e-12, 1e-12);
        let b = simulate(s, &s.params(), &tight).unwrap();
        let (dv, dp) = window_deviation(&a, &b);
        assert!(dv < 1e-6 && dp < 1e-6, "{s}: {dv:e} {dp:e}");
    }
}

#[test]
fn dual_path_has_the_real_parts_of_the_f64_path() {
    for s in [Scenario::HighNone, Scenario::LowGrunt] {
        let set = s.params();
        let grid = SimConfig::default().grid().unwrap();
        let mut opts = Options::default();
        opts.sens_error_control = false;
        let lm = LungModel::new(&set, 0.0);
        let f = lung_system(&lm, ModelParams::from_set(&set));
        let yf = ode::solve(&f, 0.0, initial_state(s.published_pel0()), &grid, &opts).unwrap();
        let vals: [DualSVec64<2>; N_PARAMS] = std::array::from_fn(|i| {
            let v = set.values()[i];
            match i {
                i if i == ParamId::gamma as usize => DualSVec64::from_parts(v, &[v, 0.0]),
                i if i == ParamId::Rumult as usize => DualSVec64::from_parts(v, &[0.0, v]),
                _ => DualSVec64::from(v),
            }
        });
        let d = lung_system(&lm, ModelParams::from_values(&vals));
        let y0: [DualSVec64<2>; N_STATES] = initial_state(s.published_pel0()).map(DualSVec64::from);
        let yd = ode::solve(&d, 0.0, y0, &grid, &opts).unwrap();
        assert_eq!(yf.stats.steps, yd.stats.steps);
        for (a, b) in yf.y.iter().zip(&yd.y) {
            for i in 0..N_STATES {
                let diff = (a[i] - b[i].re).abs();
                assert!(
                    diff <= 1e-14 * a[i].abs().max(1e-300),
                    "{s}: {} vs {}",
                    a[i],
                    b[i].re
                );
            }
        }
    }
}

#[test]
fn model_jacobian_from_duals_matches_central_differences() {
    let set = Scenario::HighGrunt.params();
    let lm = LungModel::new(&set, 0.0);
    let sys = lung_system(&lm, ModelParams::from_set(&set));
    let y = [7.0, 1.2, 1.5, 0.2];
    let j = sys.jacobian(0.3, &y, Side::Auto).unwrap();
    for c in 0..N_STATES {
        let h = 1e-6 * y[c].abs().max(1.0);
        let mut yp = y;
        let mut ym = y;
        yp[c] += h;
        ym[c] -= h;
        let fp = sys.rhs_re(&sys.time_terms(0.3), &yp, Side::Auto).unwrap();
        let fm = sys.rhs_re(&sys.time_terms(0.3), &ym, Side::Auto).unwrap();
        for r in 0..N_STATES {
            let fd = (fp[r] - fm[r]) / (2.0 * h);
            assert!(
                (fd - j[r][c]).abs() <= 1e-5 * j[r][c].abs().max(1.0),
                "J[{r}][{c}] {fd} vs {}",
                j[r][c]
            );
        }
    }
}

/// y' = y²: blows up at t = 1.
struct BlowUp;

impl OdeSystem<1> for BlowUp {
    type Scalar = f64;
    fn rhs(&self, _t: f64, y: &[f64; 1], _: Side) -> Result<[f64; 1], RhsError> {
        if y[0].abs() > 1e12 {
            return Err(RhsError(format!("y = {} too large", y[0])));
        }
        Ok([y[0] * y[0]])
    }
    fn rhs_re(&self, tt: &TimeTerms, y: &[f64; 1], s: Side) -> Result<[f64; 1], RhsError> {
        self.rhs(tt.t(), y, s)
    }
    fn jacobian(&self, _t: f64, y: &[f64; 1], _: Side) -> Result<[[f64; 1]; 1], RhsError> {
        Ok([[2.0 * y[0]]])
    }
}

/// y' = −p y whose derivative part in direction 1 turns NaN after t = 0.5 (the real part and
/// direction 0 stay finite): a sensitivity going bad in one direction only.
struct NanDirection;

impl OdeSystem<1> for NanDirection {
    type Scalar = DualSVec64<2>;
    fn rhs(&self, t: f64, y: &[DualSVec64<2>; 1], _: Side) -> Result<[DualSVec64<2>; 1], RhsError> {
        let p = DualSVec64::<2>::from_parts(2.0, &[1.0, 0.0]);
        let bad = if t > 0.5 { f64::NAN } else { 0.0 };
        Ok([-(p * y[0]) + DualSVec64::from_parts(0.0, &[0.0, bad])])
    }
    fn rhs_re(&self, _: &TimeTerms, y: &[f64; 1], _: Side) -> Result<[f64; 1], RhsError> {
        Ok([-2.0 * y[0]])
    }
    fn jacobian(&self, _t: f64, _y: &[f64; 1], _: Side) -> Result<[[f64; 1]; 1], RhsError> {
        Ok([[-2.0]])
    }
}

#[test]
fn a_nan_sensitivity_in_one_direction_fails_the_error_test() {
    let opts = Options::default();
    match ode::solve(
        &NanDirection,
        0.0,
        [DualSVec64::from(1.0)],
        &[0.4, 1.0],
        &opts,
    ) {
        Err(e) => assert!(e.t > 0.4 && e.t < 0.51, "{e}"),
        Ok(sol) => panic!("NaN sensitivities were accepted: {:?}", sol.y),
    }
}

#[test]
fn failures_carry_time_step_and_state() {
    let e = ode::solve(&BlowUp, 0.0, [1.0], &[2.0], &Options::default()).unwrap_err();
    assert!(
        matches!(e.kind, FailureKind::StepSizeUnderflow { .. }),
        "{e}"
    );
    assert!(e.t > 0.9 && e.t < 1.01, "{e}");
    assert!(e.h > 0.0 && e.state.len() == 1 && e.state[0] > 1e3, "{e}");
    let bad = Options::with_tolerances(1e-20, 1e-8);
    let e = ode::solve(&BlowUp, 0.0, [1.0], &[0.5], &bad).unwrap_err();
    assert!(matches!(e.kind, FailureKind::Options(_)), "{e}");
}

#[test]
fn replay_refuses_a_trajectory_that_starts_elsewhere() {
    use neolung::ode::{replay, solve_recorded};
    let s = Scenario::LowNone;
    let lm = LungModel::new(&s.params(), 0.0);
    let sys = lung_system(&lm, ModelParams::from_set(&s.params()));
    let y0 = initial_state(s.published_pel0());
    let (_, steps) = solve_recorded(&sys, 0.0, y0, &[0.5], &Options::default()).unwrap();
    let dual = lung_system(
        &lm,
        ModelParams::from_set(&s.params()).lift::<DualSVec64<1>>(),
    );
    let moved = initial_state(s.published_pel0() + 0.1).map(DualSVec64::<1>::from);
    let err = replay(&dual, moved, &steps, &Options::default()).unwrap_err();
    assert!(matches!(err.kind, FailureKind::Replay(_)), "{err}");
}
