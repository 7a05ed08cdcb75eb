//! The static balance of the TAA model: at rest (no flow, relaxed muscles) the rib cage and the
//! abdomen share the pleural pressure P = −P_el, so the lung's V_A(P_el) meets the relaxed chest
//! wall V_cw(P) = RV + v_rc ln(1 + e^{(P − t_rc)/s_rc}) + v_ab ln(1 + e^{(P − t_ab)/s_ab}).

use super::TaaParams;
use crate::models::balance::{RootError, lift, solve};
use crate::scalar::Scalar;

/// The balance: P_el and V_A there (FRC, ml).
///
/// ```
/// use neolung::models::taa::{TaaParams, balance, table};
/// let b = balance(&TaaParams::from_values(&table().nominal()).unwrap()).unwrap();
/// assert!(b.pel > 0.0 && b.residual < 1e-12);
/// ```
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Balance {
    /// P_el at the balance (cmH2O).
    pub pel: f64,
    /// V_A there (ml).
    pub frc_ml: f64,
    /// |V_A − V_cw| at the solution (ml).
    pub residual: f64,
}

/// The balance could not be solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("static balance V_A(P_el) = V_cw(−P_el) has no solution: {0}")]
pub struct BalanceError(pub String);

/// The relaxed chest wall's volume at pleural pressure `pressure`, and its slope.
fn chest_wall<D: Scalar>(p: &TaaParams<D>, pressure: D) -> (D, D) {
    let part = |s: D, t: D, v: D| {
        let e = ((pressure - t) / s).exp();
        (v * e.ln_1p(), v * e / (e + 1.0) / s)
    };
    let (rc, drc) = part(p.s_rc, p.t_rc, p.vrc);
    let (ab, dab) = part(p.s_ab, p.t_ab, p.vab);
    (p.rv + rc + ab, drc + dab)
}

/// g(P_el) = V_A(P_el) − V_cw(−P_el) and its slope (C_A plus the chest wall's).
fn mismatch<D: Scalar>(p: &TaaParams<D>, pel: D) -> (D, D) {
    let (va, ca) = p.lung(pel);
    let (vcw, slope) = chest_wall(p, -pel);
    (va - vcw, ca + slope)
}

/// Solves the balance by the bracketed, safeguarded Newton iteration of
/// [`models::balance`](crate::models::balance) to the last bits.
///
/// ```
/// use neolung::models::taa::{TaaParams, balance, table};
/// let t = table();
/// let b = balance(&TaaParams::from_values(&t.scenario_values("injured-low-cw").unwrap()).unwrap());
/// assert!(b.unwrap().pel > 0.0);
/// ```
pub fn balance(p: &TaaParams<f64>) -> Result<Balance, BalanceError> {
    let g = |x: f64| Some(mismatch(p, x));
    let root = solve(g, 0.0, 1.0, |_| 1e-14 * (1.0 + p.rv.abs())).map_err(|e| {
        BalanceError(match e {
            RootError::NotNegative { .. } => {
                "the relaxed chest wall holds no more than RV at P_el = 0".to_string()
            }
            RootError::UndefinedWidening { at } => format!("no bracket found up to P_el = {at}"),
            other => other.to_string(),
        })
    })?;
    Ok(Balance {
        pel: root.x,
        frc_ml: p.lung(root.x).0,
        residual: root.residual,
    })
}

/// The balance's P_el in scalar `D`: the real root, then one Newton step in `D`, whose
/// derivative parts are −(∂g/∂μ)/(∂g/∂P_el) (the implicit function theorem's).
///
/// ```
/// use neolung::models::taa::{TaaParams, balance, balance_in, table};
/// use neolung::scalar::Scalar;
/// use num_dual::DualSVec64;
/// let v = table().nominal();
/// let h = 1e-6;
/// let at = |mrc: f64| {
///     let mut w = v.clone();
///     w[9] = mrc;
///     balance(&TaaParams::from_values(&w).unwrap()).unwrap().pel
/// };
/// let mut d: Vec<DualSVec64<1>> = v.iter().map(|&x| DualSVec64::from(x)).collect();
/// d[9] = DualSVec64::from_parts(v[9], &[1.0]);
/// let pel = balance_in(&TaaParams::from_values(&d).unwrap()).unwrap();
/// let fd = (at(v[9] + h) - at(v[9] - h)) / (2.0 * h);
/// assert!((pel.deriv(0) - fd).abs() < 1e-6 * fd.abs());
/// ```
pub fn balance_in<D: Scalar>(p: &TaaParams<D>) -> Result<D, BalanceError> {
    let root = balance(&p.map(|v| v.re()))?;
    lift(root.pel, |pel: D| Ok(mismatch(p, pel)))
}
