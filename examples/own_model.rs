//! A model of your own in one file: a one-compartment linear lung. The muscles' pressure
//! P_mus(t) = −A sin ωt and the airway opening's P_ao drive flow through two resistances in
//! series (airway R_aw, tissue R_t) into a compliance C:
//! V' = (P_ao − P_mus(t) − V/C) / (R_aw + R_t), V(0) = 0; observed: flow V' and volume V.
//! Flow and volume fix only τ = RC, C·A and C·P_ao (R_aw and R_t only their sum; R, A, P_ao
//! scaled by 1/k and C by k change nothing): the subset selection finds rank 3.
//! `cargo run --release --example own_model`
use neolung::fit::{FitResult, FitSpec, JacobianKind, Noise, fit, pseudo_data, rng};
use neolung::ident::{Analysis, ETA, analyse};
use neolung::model::{ModelError, ParametricModel, fixed_length, require_positive};
use neolung::ode::{Options, RhsError, Side};
use neolung::scalar::Scalar;
use neolung::sens::{Sensitivities, ad};

pub const OMEGA: f64 = std::f64::consts::TAU;

pub struct LinearLung;

impl ParametricModel<1> for LinearLung {
    /// R_aw, R_t (cmH2O·s/ml), C (ml/cmH2O), A, P_ao (cmH2O).
    type Constants<D: Scalar> = [D; 5];
    fn parameter_names(&self) -> Vec<String> {
        ["Raw", "Rt", "C", "A", "Pao"].map(String::from).to_vec()
    }
    fn parameter_values(&self) -> Vec<f64> {
        vec![0.12, 0.08, 1.5, 5.0, 2.0]
    }
    fn constants<D: Scalar>(&self, p: &[D]) -> Result<[D; 5], ModelError> {
        require_positive(&self.parameter_names(), p, &[0, 1, 2, 3])?;
        fixed_length(p)
    }
    fn map_constants<D: Scalar, E: Scalar>(c: &[D; 5], f: impl Fn(D) -> E) -> [E; 5] {
        c.map(f)
    }
    fn initial_state<D: Scalar>(&self, _: &[D; 5]) -> [D; 1] {
        [D::from(0.0)]
    }
    fn rhs<D: Scalar>(&self, p: &[D; 5], t: f64, y: &[D; 1], _: Side) -> Result<[D; 1], RhsError> {
        let [raw, rt, c, a, pao] = *p;
        Ok([(pao + a * (OMEGA * t).sin() - y[0] / c) / (raw + rt)])
    }
    fn observable_names(&self) -> Vec<String> {
        vec!["flow".into(), "volume".into()]
    }
    fn observables<D: Scalar>(&self, p: &[D; 5], t: f64, y: &[D; 1]) -> Result<Vec<D>, ModelError> {
        let flow = self
            .rhs(p, t, y, Side::Auto)
            .map_err(|e| ModelError::Domain(e.0))?;
        Ok(vec![flow[0], y[0]])
    }
}

/// Exact sensitivities, the identifiable subset, and a fit of it to 1 % noisy pseudo-data.
pub fn run() -> Result<(Sensitivities, Analysis, FitResult), Box<dyn std::error::Error>> {
    let (model, opts) = (LinearLung, Options::default());
    let times: Vec<f64> = (0..=300).map(|i| 0.01 * i as f64).collect();
    let window = (1.0, 3.0); // two breaths after the start-up transient
    let sens = ad::sensitivities(&model, &[0, 1, 2, 3, 4], &times, &opts)?;
    let analysis = analyse(&sens.scaled_matrix(window)?, ETA)?;
    let data = pseudo_data(
        &model,
        &times,
        window,
        0.01,
        Noise::Additive,
        &opts,
        &mut rng(1, 0),
    )?;
    let mut spec = FitSpec::new(&model, &analysis.subset, JacobianKind::Ad);
    spec.start = spec.truth.iter().map(|v| 1.3 * v).collect(); // 30 % off
    spec.set_bounds_from_start();
    let fitted = fit(&model, &spec, &data)?;
    Ok((sens, analysis, fitted))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (sens, a, r) = run()?;
    let names: Vec<&String> = a.subset.iter().map(|&j| &sens.params[j]).collect();
    println!(
        "composite: {:?}",
        sens.params.iter().zip(&a.composite).collect::<Vec<_>>()
    );
    println!("numerical rank {} of 5; subset {names:?}", a.numerical_rank);
    println!("fit: {} after {} iterations", r.status.name(), r.iterations);
    for p in &r.params {
        println!(
            "  {:<4} {:10.5} (truth {:.5})",
            p.name,
            p.estimate,
            p.truth.unwrap_or(f64::NAN)
        );
    }
    Ok(())
}
