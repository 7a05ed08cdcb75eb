//! The lung model's screening quantities
//! ([`Catalogued::screening`](crate::models::catalogue::Catalogued::screening)): scalars of breath 4 and
//! the scaled misfit against the nominal outputs, as functions of some of its parameters.
//!
//! ```
//! use neolung::gsa::Quantities;
//! use neolung::models::catalogue::Catalogued;
//! use neolung::models::lung::LungModel;
//! let m = LungModel::scenario("high-none").unwrap();
//! let q = m.screening(&["Amus"], &Default::default()).unwrap();
//! let v = q.values(&[1.85]).unwrap(); // the nominal A_mus: misfit 0, V_T near 6 ml
//! assert!(v[4] < 1e-20 && (v[0] - 6.0).abs() < 0.5, "{v:?}");
//! ```

use super::instance::{ANALYSIS_WINDOW, LungModel, SensParam};
use super::simulation::{SimConfig, SimulationError};
use crate::gsa::model::{Functional, ModelQuantities, extreme, window};
use crate::model::{ModelError, ParametricModel, solve};
use crate::models::bounds::ParamRefused;
use crate::models::catalogue::ScreeningError;
use crate::models::table::Domain;
use num_dual::DualNum;

/// The quantities, in order: tidal volume V_T = max V_A − min V_A (ml), end-expiratory lung
/// volume EELV = min V_A (ml), peak inspiratory flow max V̇ (ml/s) and the P_pl swing
/// max P_pl − min P_pl (cmH2O), all over breath 4; and the misfit rᵀr of V̇ and P_pl on the
/// analysis window against the scenario's nominal outputs, each scaled by its max |nominal|
/// (the paper's residuals).
pub const QUANTITIES: [&str; 5] = ["VT", "EELV", "peak_flow", "Ppl_swing", "misfit"];

/// The lung quantities as a functional of (V̇, P_pl, V_A).
///
/// ```
/// use neolung::gsa::model::Functional;
/// use neolung::models::lung::quantities::{BreathQuantities, QUANTITIES};
/// let b = BreathQuantities::new((0.0, 1.0), (0.0, 1.0), &[0.0, 1.0], &[vec![1.0, 2.0], vec![-1.0, -2.0]]);
/// let y = vec![vec![1.0, 3.0], vec![-1.0, -2.0], vec![10.0, 16.0]];
/// let v = b.evaluate(&[0.0, 1.0], &y);
/// assert_eq!(v[..4], [6.0, 10.0, 3.0, 1.0]);
/// assert_eq!(v[4], 0.25); // ((3 − 2)/2)² from V̇ alone
/// assert_eq!(b.names().len(), QUANTITIES.len());
/// ```
#[derive(Clone, Debug)]
pub struct BreathQuantities {
    breath: (f64, f64),
    fit_window: (f64, f64),
    /// Nominal V̇ and P_pl on the fit window, and their scales.
    nominal: [Vec<f64>; 2],
    scales: [f64; 2],
}

impl BreathQuantities {
    /// Quantities over `breath`, with the misfit on `fit_window` against `nominal` V̇ and P_pl
    /// at the output times `t`.
    ///
    /// ```
    /// use neolung::models::lung::quantities::BreathQuantities;
    /// let _ = BreathQuantities::new((3.0, 4.0), (2.0, 4.0), &[2.0, 3.0], &[vec![1.0, 1.0], vec![1.0, 1.0]]);
    /// ```
    pub fn new(
        breath: (f64, f64),
        fit_window: (f64, f64),
        t: &[f64],
        nominal: &[Vec<f64>],
    ) -> Self {
        let w = window(t, fit_window);
        let pick = |k: usize| -> Vec<f64> {
            nominal.get(k).map_or(Vec::new(), |y| {
                w.iter().filter_map(|&i| y.get(i).copied()).collect()
            })
        };
        let nominal = [pick(0), pick(1)];
        let scale = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let scales = [scale(&nominal[0]), scale(&nominal[1])];
        BreathQuantities {
            breath,
            fit_window,
            nominal,
            scales,
        }
    }
}

impl Functional for BreathQuantities {
    fn names(&self) -> Vec<String> {
        QUANTITIES.map(String::from).to_vec()
    }

    fn evaluate<D: DualNum<Primitive = f64> + Copy>(&self, t: &[f64], y: &[Vec<D>]) -> Vec<D> {
        let nan = D::from(f64::NAN);
        let b = window(t, self.breath);
        let ext = |k: usize, max: bool| y.get(k).and_then(|v| extreme(v, &b, max)).unwrap_or(nan);
        let (va_max, va_min) = (ext(2, true), ext(2, false));
        let w = window(t, self.fit_window);
        let mut misfit = D::from(0.0);
        for (yk, (nom, &scale)) in y.iter().zip(self.nominal.iter().zip(&self.scales)) {
            for (&i, &n) in w.iter().zip(nom) {
                let r = yk.get(i).map_or(nan, |&v| (v - n) / scale);
                misfit += r * r;
            }
        }
        vec![
            va_max - va_min,
            va_min,
            ext(0, true),
            ext(1, true) - ext(1, false),
            misfit,
        ]
    }
}

/// A lung parameter a box may vary: one of the 20 analysed (with its domain) or `Pel0`.
///
/// ```
/// use neolung::models::lung::quantities::bound_param;
/// use neolung::models::table::Domain;
/// assert_eq!(bound_param("ks").unwrap(), ("Ks".to_string(), Domain::Negative));
/// assert!(bound_param("TLC").is_err()); // fixed, not analysed
/// ```
pub fn bound_param(name: &str) -> Result<(String, Domain), ParamRefused> {
    Ok(match SensParam::parse(name)? {
        SensParam::Param(id) => (id.name().to_string(), id.info().domain),
        p @ SensParam::InitialPel => (p.to_string(), Domain::Positive),
    })
}

/// The lung's breath quantities as a function of the parameters `wrt`.
pub type LungQuantities = ModelQuantities<LungModel, BreathQuantities, 4>;

/// `cfg`'s output grid up to the end of the analysis window or of breath 4, whichever is later,
/// and breath 4.
fn breath_times(
    model: &LungModel,
    cfg: &SimConfig,
) -> Result<(Vec<f64>, (f64, f64)), SimulationError> {
    let period = model.breath_period();
    let breath = (3.0 * period, 4.0 * period);
    let end = breath.1.max(ANALYSIS_WINDOW.1);
    Ok((cfg.grid_until(end)?, breath))
}

/// The quantities of `model` (observing V_A) in its parameters at `idx`, on `times`.
fn quantities_on(
    model: LungModel,
    idx: Vec<usize>,
    times: Vec<f64>,
    breath: (f64, f64),
    solver: &crate::ode::Options,
) -> Result<LungQuantities, ScreeningError> {
    let model = model.with_volume();
    let nominal = solve(&model, &model.parameter_values(), &times, solver)
        .map_err(ScreeningError::Nominal)?;
    let functional = BreathQuantities::new(breath, ANALYSIS_WINDOW, &times, &nominal.observables);
    Ok(ModelQuantities::new(
        model,
        idx,
        times,
        functional,
        solver.clone(),
    )?)
}

/// The lung's screening quantities ([`Catalogued::screening`](crate::models::catalogue::Catalogued::screening))
/// of `model` in `varied` (names of the 20 analysed or `Pel0`), on the default output grid.
pub(super) fn screening(
    model: &LungModel,
    varied: &[&str],
    solver: &crate::ode::Options,
) -> Result<LungQuantities, ScreeningError> {
    let idx = (varied.iter())
        .map(|n| SensParam::parse(n).map(|p| p.index()))
        .collect::<Result<Vec<_>, _>>()
        .map_err(ModelError::cause)?;
    let cfg = SimConfig::default();
    let (times, breath) = breath_times(model, &cfg).map_err(ModelError::cause)?;
    quantities_on(model.clone(), idx, times, breath, solver)
}
