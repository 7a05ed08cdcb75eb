//! The own-model example's exact sensitivities against its closed form, differentiated
//! independently (dual numbers through the formula, no ODE solve).

#[allow(dead_code)]
#[path = "../../examples/own_model.rs"]
mod example;

use example::{LinearLung, OMEGA};
use neolung::model::{ParametricModel, seeded};
use neolung::ode::Options;
use neolung::scalar::Scalar;
use neolung::sens::ad;
use num_dual::DualSVec64;

/// V(t) and V'(t) of the linear lung in closed form, for V(0) = 0.
fn closed_form<D: Scalar>(p: &[D], t: f64) -> [D; 2] {
    let (r, c, a, pao) = (p[0] + p[1], p[2], p[3], p[4]);
    let tau = r * c;
    let decay = (-(tau.recip() * t)).exp();
    let (sin, cos) = ((OMEGA * t).sin(), (OMEGA * t).cos());
    let forced = a / r * ((tau.recip() * sin) - cos * OMEGA + decay * OMEGA)
        / (tau.powi(2).recip() + OMEGA * OMEGA);
    let v = c * pao * (D::from(1.0) - decay) + forced;
    [(pao + a * sin - v / c) / r, v]
}

#[test]
fn own_model_sensitivities_match_the_closed_form() {
    let model = LinearLung;
    let p = model.parameter_values();
    let wrt = [0, 1, 2, 3, 4];
    let times: Vec<f64> = (0..=30).map(|i| 0.1 * i as f64).collect();
    let opts = Options::with_tolerances(1e-11, 1e-11);
    let sens = ad::sensitivities(&model, &wrt, &times, &opts).unwrap();
    let pd = seeded::<DualSVec64<5>>(&p, &wrt, 0);
    let mut worst = 0.0f64;
    for (i, &t) in times.iter().enumerate() {
        let exact = closed_form(&pd, t);
        for (k, e) in exact.iter().enumerate() {
            assert!(
                (sens.y[k][i] - e.re).abs() <= 1e-8 * e.re.abs().max(1.0),
                "t = {t}"
            );
            for j in 0..5 {
                let err = (sens.d[k][i][j] - e.deriv(j)).abs() / e.deriv(j).abs().max(1.0);
                worst = worst.max(err);
            }
        }
    }
    assert!(worst < 1e-7, "worst relative error {worst}");
}

#[test]
fn own_model_runs_its_analysis_and_fit() {
    // Flow and volume see three combinations (τ = RC, C·A, C·P_ao): rank 3, and a subset of
    // three parameters that the fit recovers from 1 % noise.
    let (sens, a, r) = example::run().unwrap();
    assert_eq!(a.numerical_rank, 3);
    let subset: Vec<&str> = a.subset.iter().map(|&j| sens.params[j].as_str()).collect();
    assert!(
        !(subset.contains(&"Raw") && subset.contains(&"Rt")),
        "{subset:?}"
    );
    assert!(r.converged, "{:?}", r.status);
    for p in &r.params {
        let truth = p.truth.unwrap();
        assert!(
            ((p.estimate - truth) / truth).abs() < 0.02,
            "{}: {}",
            p.name,
            p.estimate
        );
    }
}
