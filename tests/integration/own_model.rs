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

#[test]
fn a_study_of_the_own_model_is_unbiased_and_thread_count_independent() {
    use neolung::fit::study::{Case, Design, run};
    let case = Case {
        scenario: "linear",
        stream: 0,
        model: LinearLung,
        times: (0..=300).map(|i| 0.01 * i as f64).collect(),
        window: (1.0, 3.0),
        solver: Options::default(),
    };
    // R_aw, C and A; R_t and P_ao fixed, which removes both symmetries.
    let design = |threads| {
        let mut o = Design::default();
        o.fitted = vec![0, 2, 3];
        o.noise_levels = vec![0.02];
        o.realizations = 24;
        o.threads = Some(threads);
        o
    };
    let cases = [case];
    let one = run(&design(1), &cases, &|_| {}).unwrap();
    let two = run(&design(2), &cases, &|_| {}).unwrap();
    let estimates = |r: &neolung::fit::study::StudyResult<&str>| -> Vec<f64> {
        (r.fits.iter())
            .flat_map(|f| f.result.as_ref().unwrap().params.iter().map(|p| p.estimate))
            .collect()
    };
    assert_eq!(estimates(&one), estimates(&two));
    // The cost at the truth is the noise alone: Σ (σ z / max|y|)² over 2 observables × 200
    // samples with σ = 0.02 max|y|, so 0.16 in expectation (χ² with 400 degrees of freedom,
    // 7 % SD per data set; the data's max|y|, which scales the residuals, carries noise too and
    // lowers it by a few %).
    let costs: Vec<f64> = one.fits.iter().map(|f| f.cost_true.unwrap()).collect();
    let mean = costs.iter().sum::<f64>() / costs.len() as f64;
    assert!(
        (mean / (400.0 * 0.02f64.powi(2)) - 1.0).abs() < 0.06,
        "mean cost at the truth {mean}"
    );
    for f in &one.fits {
        // Each fit ends at or below the cost of the truth, a point it could have stopped at.
        let fit = f.result.as_ref().unwrap();
        assert!(
            fit.cost <= f.cost_true.unwrap() * (1.0 + 1e-9),
            "{} > {:?}",
            fit.cost,
            f.cost_true
        );
    }
    let row = &one.summary[0];
    assert_eq!((row.fits, row.converged, row.failures), (24, 24, 0));
    assert_eq!(row.truth, [0.12, 1.5, 5.0]);
    for k in 0..3 {
        // The mean of 24 fits is within four standard errors of the truth.
        let se = row.sd[k] / 24f64.sqrt();
        assert!(
            (row.mean[k] - row.truth[k]).abs() < 4.0 * se && row.sd[k] > 0.0,
            "{}: mean {} sd {} truth {}",
            row.params[k],
            row.mean[k],
            row.sd[k],
            row.truth[k]
        );
    }
}
