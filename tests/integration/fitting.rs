//! Fitting: recovery of the true parameters, and the study's reproducibility.

use neolung::data::Recording;
use neolung::fit::{FitSpec, JacobianKind, Noise, fit, rng};
use neolung::models::catalogue::Catalogued;
use neolung::models::fitting::pseudo_data;
use neolung::models::lung::LungModel;
use neolung::models::lung::params::{MU_EST, ParamId};
use neolung::models::lung::scenario::Scenario;
use neolung::models::study::{StudyConfig, run};

/// The seed paper's pseudo-data of `s` (V̇ and P_pl at t = 2.00 … 3.99 s, additive noise of
/// `level`, stream `stream` of `seed`) as a recording of flow and P_pl.
pub(crate) fn pseudo_recording(s: Scenario, level: f64, seed: u64, stream: u64) -> Recording {
    let m = LungModel::scenario(s.name()).unwrap();
    let obs = pseudo_data(&m, level, Noise::Additive, &mut rng(seed, stream)).unwrap();
    Recording::from_observations(obs, &["flow", "ppl"])
}

#[test]
fn noise_free_data_from_a_perturbed_start_recovers_mu_est() {
    // Start factors in U(0.5, 1.5)-like spread, fixed here.
    let factors = [1.3, 0.7, 1.4, 0.6, 1.2, 0.8];
    for s in Scenario::ALL {
        let data = pseudo_recording(s, 0.0, 1, 0);
        let m = LungModel::scenario(s.name()).unwrap();
        let mut spec = FitSpec::new(&m, &ParamId::indices(&MU_EST), JacobianKind::Ad);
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
    let mut cfg = StudyConfig::default();
    cfg.scenarios = vec![Scenario::LowNone.name().into()];
    cfg.noise_levels = vec![0.02];
    cfg.realizations = 10;
    cfg.seed = 7;
    let one = run(
        &{
            let mut o = cfg.clone();
            o.threads = Some(1);
            o
        },
        &|| {},
    )
    .unwrap();
    let two = run(
        &{
            let mut o = cfg;
            o.threads = Some(2);
            o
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

/// σ̂²·(H/2)⁻¹, H the central finite-difference Hessian of the cost at `theta` (relative steps
/// `h`): at a least-squares minimum with small residuals this is the Wald covariance, computed
/// without the Jacobian.
fn fd_covariance(cost: &dyn Fn(&[f64]) -> f64, theta: &[f64], h: f64, sigma2: f64) -> Vec<f64> {
    let p = theta.len();
    let at = |steps: &[(usize, f64)]| {
        let mut x = theta.to_vec();
        for &(i, s) in steps {
            x[i] += s * h * theta[i];
        }
        cost(&x)
    };
    let c0 = at(&[]);
    let mut hess = nalgebra::DMatrix::<f64>::zeros(p, p);
    for i in 0..p {
        let hi = h * theta[i];
        hess[(i, i)] = (at(&[(i, 1.0)]) - 2.0 * c0 + at(&[(i, -1.0)])) / (hi * hi);
        for j in 0..i {
            let hj = h * theta[j];
            let v = (at(&[(i, 1.0), (j, 1.0)])
                - at(&[(i, 1.0), (j, -1.0)])
                - at(&[(i, -1.0), (j, 1.0)])
                + at(&[(i, -1.0), (j, -1.0)]))
                / (4.0 * hi * hj);
            hess[(i, j)] = v;
            hess[(j, i)] = v;
        }
    }
    let cov = (hess * 0.5).try_inverse().unwrap() * sigma2;
    cov.iter().copied().collect()
}

/// The fit's Wald covariance, SE_i SE_j corr_ij, column-major like nalgebra's.
fn wald_covariance(r: &neolung::fit::FitResult) -> Vec<f64> {
    let p = r.params.len();
    let mut out = Vec::new();
    for j in 0..p {
        for i in 0..p {
            out.push(r.params[i].std_error * r.params[j].std_error * r.correlation[i][j]);
        }
    }
    out
}

fn assert_covariances_agree(wald: &[f64], fd: &[f64], p: usize, tol: f64) {
    for i in 0..p {
        for j in 0..p {
            let scale = (wald[i * p + i] * wald[j * p + j]).sqrt();
            let err = (wald[j * p + i] - fd[j * p + i]).abs() / scale;
            assert!(
                err < tol,
                "entry ({i}, {j}): Wald {} vs FD Hessian {} ({err:.2e})",
                wald[j * p + i],
                fd[j * p + i]
            );
        }
    }
}

#[test]
fn the_wald_covariance_is_the_inverse_finite_difference_hessian_of_the_cost() {
    use neolung::doc_models::Decay;
    use neolung::fit::{cost_at, pseudo_data, rng};
    use neolung::ode::Options;
    let times: Vec<f64> = (0..=40).map(|i| 0.05 * i as f64).collect();
    let opts = Options::with_tolerances(1e-12, 1e-12);
    let data = pseudo_data(
        &Decay,
        &times,
        (0.0, 3.0),
        0.005,
        Noise::Additive,
        &opts,
        &mut rng(5, 0),
    )
    .unwrap();
    for jacobian in [JacobianKind::Ad, JacobianKind::Fd] {
        let mut spec = FitSpec::new(&Decay, &[0, 1], jacobian);
        spec.integrator = opts.clone();
        spec.lm.tol = 1e-12;
        spec.start = vec![2.6, 0.8];
        spec.set_bounds_from_start();
        let r = fit(&Decay, &spec, &data).unwrap();
        assert!(
            r.converged && r.warnings.is_empty(),
            "{:?} {:?}",
            r.status,
            r.warnings
        );
        let theta: Vec<f64> = r.params.iter().map(|p| p.estimate).collect();
        let cost = |x: &[f64]| cost_at(&Decay, &spec, x, &data).unwrap();
        let fd = fd_covariance(&cost, &theta, 1e-3, r.sigma * r.sigma);
        assert_covariances_agree(&wald_covariance(&r), &fd, 2, 1e-2);
        assert_eq!(r.dof, 41 - 2);
        assert!((r.sigma * r.sigma - r.cost / 39.0).abs() < 1e-15);
    }
}

#[test]
fn the_lung_fits_wald_covariance_is_the_inverse_finite_difference_hessian() {
    use neolung::fit::cost_at;
    let s = Scenario::LowCpap;
    let data = pseudo_recording(s, 0.005, 11, 0);
    let m = LungModel::scenario(s.name()).unwrap();
    let mut spec = FitSpec::new(&m, &ParamId::indices(&MU_EST), JacobianKind::Ad);
    spec.integrator = {
        let mut o = neolung::ode::Options::with_tolerances(1e-11, 1e-11);
        o.sens_error_control = false;
        o
    };
    spec.lm.tol = 1e-9;
    let obs = data.observations();
    let r = fit(&m, &spec, &obs).unwrap();
    assert!(r.converged, "{:?}", r.status);
    let theta: Vec<f64> = r.params.iter().map(|p| p.estimate).collect();
    let cost = |x: &[f64]| cost_at(&m, &spec, x, &obs).unwrap();
    let fd = fd_covariance(&cost, &theta, 1e-3, r.sigma * r.sigma);
    assert_covariances_agree(&wald_covariance(&r), &fd, 6, 1e-2);
}

#[test]
fn profile_intervals_are_the_wald_intervals_on_a_nearly_linear_problem() {
    use neolung::doc_models::Decay;
    use neolung::fit::profile::{ProfileOptions, SideEnd, profile};
    use neolung::fit::{pseudo_data, rng};
    use neolung::ode::Options;
    let times: Vec<f64> = (0..=40).map(|i| 0.05 * i as f64).collect();
    let opts = Options::with_tolerances(1e-10, 1e-10);
    let data = pseudo_data(
        &Decay,
        &times,
        (0.0, 3.0),
        0.002,
        Noise::Additive,
        &opts,
        &mut rng(8, 0),
    )
    .unwrap();
    let mut spec = FitSpec::new(&Decay, &[0, 1], JacobianKind::Ad);
    spec.integrator = opts;
    spec.lm.tol = 1e-10;
    spec.start = vec![2.4, 0.9];
    spec.set_bounds_from_start();
    let r = fit(&Decay, &spec, &data).unwrap();
    let profiles = profile(
        &Decay,
        &spec,
        &data,
        &r,
        &[0, 1],
        &ProfileOptions::default(),
    )
    .unwrap();
    for (p, w) in profiles.iter().zip(&r.params) {
        assert_eq!(p.ends, [SideEnd::Crossed, SideEnd::Crossed]);
        let width = w.ci_high - w.ci_low;
        // The Wald interval uses t(0.975, 39) = 2.023, the profile χ²₁: √3.84 = 1.960.
        let z = 1.959964 / neolung::fit::uncertainty::student_t_quantile(0.975, 39.0);
        let (lo, hi) = (
            w.estimate - z * (w.estimate - w.ci_low),
            w.estimate + z * (w.ci_high - w.estimate),
        );
        for (got, want) in [(p.profile_low.unwrap(), lo), (p.profile_high.unwrap(), hi)] {
            assert!(
                (got - want).abs() < 0.01 * width,
                "{}: profile {got} vs Wald {want}",
                p.name
            );
        }
        assert!(
            (5..=40).contains(&p.points.len()),
            "{}: {} points",
            p.name,
            p.points.len()
        );
        assert!(p.better.is_none());
        // Points increase in value and the estimate is the lowest cost.
        assert!(p.points.windows(2).all(|w| w[0].value < w[1].value));
    }
}

#[test]
fn a_profile_reaching_a_bound_is_open_and_a_lower_cost_is_reported() {
    use neolung::doc_models::Decay;
    use neolung::fit::profile::{ProfileOptions, SideEnd, profile};
    use neolung::fit::{pseudo_data, rng};
    use neolung::ode::Options;
    let times: Vec<f64> = (0..=40).map(|i| 0.05 * i as f64).collect();
    let data = pseudo_data(
        &Decay,
        &times,
        (0.0, 3.0),
        0.05,
        Noise::Additive,
        &Options::default(),
        &mut rng(9, 0),
    )
    .unwrap();
    let mut spec = FitSpec::new(&Decay, &[0, 1], JacobianKind::Ad);
    spec.start = vec![2.0, 1.0];
    // y0's upper bound just above the truth: its upper side cannot reach the threshold.
    spec.lower = vec![1.0, 0.5];
    spec.upper = vec![4.0, 1.002];
    let r = fit(&Decay, &spec, &data).unwrap();
    let y0 = &profile(&Decay, &spec, &data, &r, &[1], &ProfileOptions::default()).unwrap()[0];
    assert_eq!(y0.ends[1], SideEnd::Bound);
    assert!(y0.profile_high.is_none() && y0.profile_low.is_some());
    // A fit stopped after one iteration is not at the minimum: the profile says so.
    spec.upper = vec![4.0, 2.0];
    spec.start = vec![3.0, 0.7];
    spec.lm.max_iter = 1;
    let early = fit(&Decay, &spec, &data).unwrap();
    let k = &profile(
        &Decay,
        &spec,
        &data,
        &early,
        &[0],
        &ProfileOptions::default(),
    )
    .unwrap()[0];
    let better = k
        .better
        .as_ref()
        .expect("a lower cost than the early stop's");
    assert!(better.cost < early.cost);
}

#[test]
fn the_default_solver_converges_where_the_papers_crawls_and_never_ends_higher() {
    use neolung::fit::LmVariant;
    let cfg = |solver| {
        let mut o = StudyConfig::default();
        o.scenarios = vec![
            Scenario::LowNone.name().into(),
            Scenario::HighGrunt.name().into(),
        ];
        o.noise_levels = vec![0.02];
        o.realizations = 10;
        o.lm_variant = solver;
        o
    };
    let (paper, scaled) = (
        run(&cfg(LmVariant::Paper), &|| {}).unwrap(),
        run(&cfg(LmVariant::Scaled), &|| {}).unwrap(),
    );
    let results = |r: &neolung::models::study::StudyResult| -> Vec<neolung::fit::FitResult> {
        r.fits.iter().map(|f| f.result.clone().unwrap()).collect()
    };
    let (p, s) = (results(&paper), results(&scaled));
    assert!(
        s.iter().all(|r| r.converged),
        "{:?}",
        s.iter().map(|r| r.status.name()).collect::<Vec<_>>()
    );
    for (a, b) in p.iter().zip(&s) {
        assert!(
            b.cost <= a.cost * (1.0 + 1e-6),
            "scaled {} above paper {}",
            b.cost,
            a.cost
        );
        assert_eq!(a.params[0].start, b.params[0].start); // same data and start
    }
    let median = |v: &[neolung::fit::FitResult]| {
        let mut it: Vec<usize> = v.iter().map(|r| r.iterations).collect();
        it.sort();
        it[it.len() / 2]
    };
    assert!(
        median(&s) <= 10 && median(&s) <= median(&p),
        "{} vs {}",
        median(&s),
        median(&p)
    );
}
