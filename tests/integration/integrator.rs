//! The integrator against closed-form solutions, tighter tolerances and its own f64 path.

use neolung::model::{ModelParams, N_STATES};
use neolung::ode::{self, FailureKind, OdeSystem, Options, RhsError};
use neolung::params::{N_PARAMS, ParamId};
use neolung::report::window_deviation;
use neolung::scalar::Scalar;
use neolung::scenario::Scenario;
use neolung::simulation::{LungSystem, SimConfig, initial_state, simulate};
use num_dual::DualSVec64;

/// Prothero–Robinson: y' = λ (y − sin ωt) + ω cos ωt, y(0) = 0, exact y = sin ωt, so
/// ∂y/∂ω = t cos ωt and ∂y/∂λ = 0, for any stiffness λ < 0.
struct ProtheroRobinson<D> {
    lambda: D,
    omega: D,
}

impl<D: Scalar> OdeSystem<1> for ProtheroRobinson<D> {
    type Scalar = D;
    fn rhs(&self, t: f64, y: &[D; 1]) -> Result<[D; 1], RhsError> {
        let wt = self.omega * t;
        Ok([self.lambda * (y[0] - wt.sin()) + self.omega * wt.cos()])
    }
    fn rhs_re(&self, t: f64, y: &[f64; 1]) -> Result<[f64; 1], RhsError> {
        let (l, w) = (self.lambda.re(), self.omega.re());
        Ok([l * (y[0] - (w * t).sin()) + w * (w * t).cos()])
    }
    fn jacobian(&self, _t: f64, _y: &[f64; 1]) -> Result<[[f64; 1]; 1], RhsError> {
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
    fn rhs(&self, _t: f64, y: &[D; 1]) -> Result<[D; 1], RhsError> {
        Ok([-(self.0 * y[0])])
    }
    fn rhs_re(&self, _t: f64, y: &[f64; 1]) -> Result<[f64; 1], RhsError> {
        Ok([-self.0.re() * y[0]])
    }
    fn jacobian(&self, _t: f64, _y: &[f64; 1]) -> Result<[[f64; 1]; 1], RhsError> {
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
    fn rhs(&self, _t: f64, y: &[f64; 2]) -> Result<[f64; 2], RhsError> {
        Ok([y[1], -y[0]])
    }
    fn rhs_re(&self, t: f64, y: &[f64; 2]) -> Result<[f64; 2], RhsError> {
        self.rhs(t, y)
    }
    fn jacobian(&self, _t: f64, _y: &[f64; 2]) -> Result<[[f64; 2]; 2], RhsError> {
        Ok([[0.0, 1.0], [-1.0, 0.0]])
    }
}

#[test]
fn radau_iia_has_order_five() {
    let t_end = 2.0;
    let err = |h: f64| {
        let opts = Options {
            fixed_step: Some(h),
            ..Options::with_tolerances(1e-14, 1e-14)
        };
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

#[test]
fn tolerance_1e8_agrees_with_1e12_on_the_analysis_outputs() {
    for s in Scenario::ALL {
        let a = simulate(s, &s.params(), &SimConfig::default()).unwrap();
        let tight = SimConfig {
            solver: Options::with_tolerances(1e-12, 1e-12),
            ..SimConfig::default()
        };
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
        let opts = Options {
            sens_error_control: false,
            ..Options::default()
        };
        let f = LungSystem::new(ModelParams::from_set(&set));
        let yf = ode::solve(&f, 0.0, initial_state(s.published_pel0()), &grid, &opts).unwrap();
        let vals: [DualSVec64<2>; N_PARAMS] = std::array::from_fn(|i| {
            let v = set.values()[i];
            match i {
                i if i == ParamId::gamma as usize => DualSVec64::from_parts(v, &[v, 0.0]),
                i if i == ParamId::Rumult as usize => DualSVec64::from_parts(v, &[0.0, v]),
                _ => DualSVec64::from(v),
            }
        });
        let d = LungSystem::new(ModelParams::from_values(&vals));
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
    let sys = LungSystem::new(ModelParams::from_set(&set));
    let y = [7.0, 1.2, 1.5, 0.2];
    let j = sys.jacobian(0.3, &y).unwrap();
    for c in 0..N_STATES {
        let h = 1e-6 * y[c].abs().max(1.0);
        let mut yp = y;
        let mut ym = y;
        yp[c] += h;
        ym[c] -= h;
        let fp = sys.rhs_re(0.3, &yp).unwrap();
        let fm = sys.rhs_re(0.3, &ym).unwrap();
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
    fn rhs(&self, _t: f64, y: &[f64; 1]) -> Result<[f64; 1], RhsError> {
        if y[0].abs() > 1e12 {
            return Err(RhsError(format!("y = {} too large", y[0])));
        }
        Ok([y[0] * y[0]])
    }
    fn rhs_re(&self, t: f64, y: &[f64; 1]) -> Result<[f64; 1], RhsError> {
        self.rhs(t, y)
    }
    fn jacobian(&self, _t: f64, y: &[f64; 1]) -> Result<[[f64; 1]; 1], RhsError> {
        Ok([[2.0 * y[0]]])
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
    let sys = LungSystem::new(ModelParams::from_set(&s.params()));
    let y0 = initial_state(s.published_pel0());
    let (_, steps) = solve_recorded(&sys, 0.0, y0, &[0.5], &Options::default()).unwrap();
    let dual = LungSystem::new(ModelParams::from_set(&s.params()).lift::<DualSVec64<1>>());
    let moved = initial_state(s.published_pel0() + 0.1).map(DualSVec64::<1>::from);
    let err = replay(&dual, moved, &steps, &Options::default()).unwrap_err();
    assert!(matches!(err.kind, FailureKind::Replay(_)), "{err}");
}
