//! Fitting: recovery of the true parameters, and the study's reproducibility.

use neolung::fit::{FitSpec, JacobianKind, Noise, fit};
use neolung::lung::fitting::{indices, model, pseudo_data};
use neolung::lung::params::MU_EST;
use neolung::lung::scenario::Scenario;
use neolung::lung::study::{StudyConfig, run};

#[test]
fn noise_free_data_from_a_perturbed_start_recovers_mu_est() {
    // Start factors in U(0.5, 1.5)-like spread, fixed here.
    let factors = [1.3, 0.7, 1.4, 0.6, 1.2, 0.8];
    for s in Scenario::ALL {
        let data = pseudo_data(s, &s.params(), 0.0, Noise::Additive, 1, 0).unwrap();
        let m = model(s, &s.params()).unwrap();
        let mut spec = FitSpec::new(&m, &indices(&MU_EST), JacobianKind::Ad);
        spec.lm.tol = 1e-10;
        spec.start = spec.truth.iter().zip(factors).map(|(v, f)| v * f).collect();
        spec.set_bounds_from_start();
        let r = fit(&m, &spec, &data.observations()).unwrap();
        for p in &r.params {
            let truth = p.truth.unwrap();
            let rel = ((p.estimate - truth) / truth).abs();
            assert!(
                rel < 1e-4,
                "{s} {}: {} vs {truth} (status {:?}, {} iterations)",
                p.name,
                p.estimate,
                r.status,
                r.iterations
            );
        }
    }
}

#[test]
fn a_small_study_converges_and_is_thread_count_independent() {
    let cfg = StudyConfig {
        scenarios: vec![Scenario::LowNone],
        noise_levels: vec![0.02],
        realizations: 10,
        seed: 7,
        ..StudyConfig::default()
    };
    let one = run(
        &StudyConfig {
            threads: Some(1),
            ..cfg.clone()
        },
        &|| {},
    )
    .unwrap();
    let two = run(
        &StudyConfig {
            threads: Some(2),
            ..cfg
        },
        &|| {},
    )
    .unwrap();
    assert_eq!(one.fits.len(), 10);
    for (a, b) in one.fits.iter().zip(&two.fits) {
        let (ra, rb) = (a.result.as_ref().unwrap(), b.result.as_ref().unwrap());
        assert!(
            ra.converged,
            "realization {} did not converge: {:?}",
            a.realization, ra.status
        );
        assert_eq!(ra.iterations, rb.iterations);
        for (pa, pb) in ra.params.iter().zip(&rb.params) {
            assert_eq!(pa.start.to_bits(), pb.start.to_bits());
            assert_eq!(pa.estimate.to_bits(), pb.estimate.to_bits());
        }
        assert_eq!(ra.cost.to_bits(), rb.cost.to_bits());
    }
    // The estimates scatter around the truth at 2 % noise.
    let row = &one.summary[0];
    for k in 0..row.params.len() {
        assert!(
            row.mean_rel_error[k] < 0.2,
            "{}: {}",
            row.params[k],
            row.mean_rel_error[k]
        );
    }
}
