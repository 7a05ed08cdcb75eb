//! The physiology the models share, written once and generic over the scalar: the recruitment
//! sigmoid and the alveolar pressure–volume curve, the collapsible airway, and the small- and
//! upper-airway resistances (Ellwein Fix et al.; the follow-up and asynchrony models use the
//! same forms). Units are the models': ml, s, cmH2O, resistances per ml.
//!
//! ```
//! use neolung::models::physiology::{alveolar_volume, recruitment};
//! // A fully recruitable lung (α = 0, γ = 1) at its half-recruitment pressure: F_rec = ½.
//! let (f, df) = recruitment(0.0, 1.0, 0.1, 1.0 / 0.4, 0.1);
//! assert_eq!(f, 0.5);
//! let (va, ca) = alveolar_volume(40.0, 23.0, 0.07, (f, df), 0.1);
//! assert!(va > 23.0 && ca > 0.0);
//! ```

use crate::scalar::Scalar;

/// The recruitment floor α = ((1 + e^{c/d})β − γ)/e^{c/d}, so that F_rec(0) = β.
///
/// ```
/// use neolung::models::physiology::{recruitment, recruitment_floor};
/// let alpha = recruitment_floor(0.01, 1.0, 0.1, 0.4);
/// let (f0, _) = recruitment(alpha, 1.0, 0.1, 1.0 / 0.4, 0.0);
/// assert!((f0 - 0.01).abs() < 1e-15);
/// ```
pub fn recruitment_floor<D: Scalar>(beta: D, gamma: D, c: D, d: D) -> D {
    let e = (c / d).exp();
    ((e + 1.0) * beta - gamma) / e
}

/// The fraction of recruited alveoli F_rec = α + (γ − α)/(1 + e^{−(P_el − c)/d}) and its slope
/// dF_rec/dP_el, from `inv_d` = 1/d.
///
/// ```
/// use neolung::models::physiology::recruitment;
/// let (f, slope) = recruitment(0.0, 1.0, 8.0, 1.0 / 3.0, 8.0 + 1e-6);
/// let (g, _) = recruitment(0.0, 1.0, 8.0, 1.0 / 3.0, 8.0 - 1e-6);
/// assert!(((f - g) / 2e-6 - slope).abs() < 1e-8);
/// ```
// Inlined into the AVX2 copy of the wide stage evaluation (see `neolung::model::System`).
#[inline(always)]
pub fn recruitment<D: Scalar>(alpha: D, gamma: D, c: D, inv_d: D, pel: D) -> (D, D) {
    let s = D::from(1.0) / ((-(pel - c) * inv_d).exp() + 1.0);
    let frec = alpha + (gamma - alpha) * s;
    let dfrec = (gamma - alpha) * s * (D::from(1.0) - s) * inv_d;
    (frec, dfrec)
}

/// The alveolar volume V_A = F_rec·VC(1 − e^{−k P_el}) + RV and its exact slope C_A = dV_A/dP_el,
/// given F_rec and its slope ([`recruitment`]).
///
/// ```
/// use neolung::models::physiology::alveolar_volume;
/// assert_eq!(alveolar_volume(40.0, 23.0, 0.07, (1.0, 0.0), 0.0).0, 23.0); // RV at P_el = 0
/// ```
#[inline(always)]
pub fn alveolar_volume<D: Scalar>(vc: D, rv: D, k: D, (frec, dfrec): (D, D), pel: D) -> (D, D) {
    let ekp = (-(k * pel)).exp();
    let vel = vc * (D::from(1.0) - ekp);
    let va = vel * frec + rv;
    let ca = vc * k * ekp * frec + vel * dfrec;
    (va, ca)
}

/// The collapsible airway at volume V_c: its transmural pressure
/// P_tm = c_c − d_c ln(V_c,max/V_c − 1) and its resistance R_c = K_c (V_c,max/V_c)².
///
/// ```
/// use neolung::models::physiology::collapsible_airway;
/// let (ptm, rc) = collapsible_airway(4.4, 4.4, 1e-4, 2.5, 1.25); // half full
/// assert_eq!(ptm, 4.4);
/// assert!((rc - 4e-4).abs() < 1e-18);
/// ```
#[inline(always)]
pub fn collapsible_airway<D: Scalar>(cc: D, dc: D, kc: D, vcmax: D, vc: D) -> (D, D) {
    let ratio = vcmax / vc;
    let ptm = cc - dc * (ratio - 1.0).ln();
    (ptm, kc * ratio * ratio)
}

/// The small-airway resistance R_s = R_s,d e^{(K_s/VC)(V_A − RV)} + R_s,m, from `ks_over_vc` and
/// the recruited volume V_A − RV.
///
/// ```
/// use neolung::models::physiology::small_airway_resistance;
/// assert_eq!(small_airway_resistance(0.02, 0.012, -15.0 / 40.0, 0.0), 0.032); // at RV
/// ```
#[inline(always)]
pub fn small_airway_resistance<D: Scalar>(rsd: D, rsm: D, ks_over_vc: D, above_rv: D) -> D {
    rsd * (ks_over_vc * above_rv).exp() + rsm
}

/// The upper-airway resistance R_u = R_u,m + K_u|V̇|.
///
/// ```
/// use neolung::models::physiology::upper_airway_resistance;
/// assert!((upper_airway_resistance(0.02, 6e-5, -100.0) - 0.026).abs() < 1e-15);
/// ```
#[inline(always)]
pub fn upper_airway_resistance<D: Scalar>(rum: D, ku: D, vdot: D) -> D {
    rum + ku * vdot.abs()
}

/// The state (or a constant) left the region where the model is defined.
///
/// ```
/// use neolung::models::lung::model::{ModelParams, evaluate};
/// use neolung::models::lung::params::ParamSet;
/// let p = ModelParams::from_set(&ParamSet::nominal());
/// let e = evaluate(&p, 0.0, &[0.0, 3.0, 1.0, 0.0]).unwrap_err(); // V_c above V_c,max = 2.5 ml
/// assert_eq!(e.quantity, "V_c (ml)");
/// assert_eq!(e.value, 3.0);
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{quantity} = {value} left the model's domain (needs {requirement})")]
pub struct DomainError {
    /// Which quantity.
    pub quantity: &'static str,
    /// Its value.
    pub value: f64,
    /// What it must satisfy.
    pub requirement: &'static str,
}

/// [`DomainError`] unless `ok` holds and `value` is finite.
#[inline(always)]
pub(crate) fn require(
    ok: bool,
    quantity: &'static str,
    value: f64,
    requirement: &'static str,
) -> Result<(), DomainError> {
    if ok && crate::scalar::finite(value) {
        Ok(())
    } else {
        Err(DomainError {
            quantity,
            value,
            requirement,
        })
    }
}
