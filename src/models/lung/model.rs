//! The respiratory-mechanics model: right-hand side and algebraic outputs, generic over the
//! scalar, and the static balance that defines FRC.
//!
//! Circuit, units and conventions as pinned down in MODEL.md: pressures in cmH2O relative to
//! atmosphere, volumes in ml, flows in ml/s, time in s. The four states are
//! `[V̇, V_c, P_el, P_ve]`.
//!
//! ```
//! use neolung::models::lung::model::{evaluate, ModelParams};
//! use neolung::models::lung::scenario::Scenario;
//! let p = ModelParams::<f64>::from_set(&Scenario::HighNone.params());
//! let (dy, out) = evaluate(&p, 0.0, &[0.0, 0.1, 0.954, 0.0]).unwrap();
//! assert!(dy.iter().all(|d| d.is_finite()));
//! assert!(out.va > 23.0); // above RV
//! ```

use crate::models::balance::{self, RootError};
use crate::models::lung::params::{N_PARAMS, ParamId, ParamSet};
use crate::models::physiology;
use crate::scalar::Scalar;
use serde::Serialize;

/// Number of states.
pub const N_STATES: usize = 4;

/// State names in order, as used in every output.
pub const STATE_NAMES: [&str; N_STATES] = ["Vdot", "Vc", "Pel", "Pve"];

/// The initial collapsible-airway volume (ml), as published.
pub const VC_INITIAL_ML: f64 = 0.1;

/// All model constants in model units (ml, s, cmH2O), including the derived ones.
///
/// ```
/// use neolung::models::lung::model::ModelParams;
/// use neolung::models::lung::params::ParamSet;
/// let p = ModelParams::from_set(&ParamSet::nominal());
/// assert_eq!(p.rum, 0.02); // 20 cmH2O·s/L = 0.02 cmH2O·s/ml
/// assert_eq!(p.vc, 40.0); // derived: TLC − RV
/// assert_eq!(p.freq, 1.0); // 60 breaths/min
/// ```
#[derive(Clone, Copy, Debug)]
#[allow(missing_docs)]
pub struct ModelParams<D> {
    pub tlc: D,
    pub rv: D,
    /// VC = TLC − RV.
    pub vc: D,
    /// Breathing frequency f = RR/60 (Hz).
    pub freq: D,
    pub nu: D,
    pub cw: D,
    pub beta: D,
    pub gamma: D,
    /// Derived: α = ((1 + e^{c_F/d_F})β − γ)/e^{c_F/d_F}.
    pub alpha: D,
    pub k: D,
    pub cf: D,
    pub df: D,
    pub cc: D,
    pub dc: D,
    pub kc: D,
    pub vcmax: D,
    pub rsm: D,
    pub rsd: D,
    pub ks: D,
    pub iu: D,
    pub cve: D,
    pub rve: D,
    pub rum: D,
    pub ku: D,
    pub amus: D,
    pub dw: D,
    pub rumult: D,
    pub pao: D,
    /// Derived chest-wall scale b_w = ν·VC / ln(1 + e^{−c_w/d_w}).
    pub bw: D,
    /// Precomputed for the right-hand side: 1/d_F, 1/b_w, d_w/b_w, K_s/VC, 1/I_u, 1/C_ve,
    /// 1/R_ve and ω = 2π f.
    pub inv_df: D,
    pub inv_bw: D,
    pub dw_over_bw: D,
    pub ks_over_vc: D,
    pub inv_iu: D,
    pub inv_cve: D,
    pub inv_rve: D,
    pub omega: D,
}

impl<D: Scalar> ModelParams<D> {
    /// Builds the model constants from values in the paper's units, table order (the one place
    /// where units are converted and derived quantities computed).
    ///
    /// ```
    /// use neolung::models::lung::model::ModelParams;
    /// use neolung::models::lung::params::ParamSet;
    /// let p = ModelParams::<f64>::from_values(ParamSet::nominal().values());
    /// assert!((p.cve - 5.0).abs() < 1e-12); // 0.005 L/cmH2O = 5 ml/cmH2O
    /// assert!((p.omega - 2.0 * std::f64::consts::PI).abs() < 1e-12);
    /// ```
    // `id as usize` < N_PARAMS (see `ParamId::info`).
    #[allow(clippy::indexing_slicing)]
    pub fn from_values(v: &[D; N_PARAMS]) -> Self {
        let g = |id: ParamId| v[id as usize] * id.to_model_units();
        let (beta, gamma, cf, df) = (
            g(ParamId::beta),
            g(ParamId::gamma),
            g(ParamId::cF),
            g(ParamId::dF),
        );
        let alpha = physiology::recruitment_floor(beta, gamma, cf, df);
        let (tlc, rv, nu, cw, dw) = (
            g(ParamId::TLC),
            g(ParamId::RV),
            g(ParamId::nu),
            g(ParamId::cw),
            g(ParamId::dw),
        );
        let vc = tlc - rv;
        let bw = nu * vc / (-cw / dw).exp().ln_1p();
        let one = D::from(1.0);
        let (freq, ks, iu, cve, rve) = (
            g(ParamId::RR),
            g(ParamId::Ks),
            g(ParamId::Iu),
            g(ParamId::Cve),
            g(ParamId::Rve),
        );
        ModelParams {
            inv_df: one / df,
            inv_bw: one / bw,
            dw_over_bw: dw / bw,
            ks_over_vc: ks / vc,
            inv_iu: one / iu,
            inv_cve: one / cve,
            inv_rve: one / rve,
            omega: freq * (2.0 * std::f64::consts::PI),
            tlc,
            rv,
            vc,
            freq,
            nu,
            cw,
            beta,
            gamma,
            alpha,
            k: g(ParamId::k),
            cf,
            df,
            cc: g(ParamId::cc),
            dc: g(ParamId::dc),
            kc: g(ParamId::Kc),
            vcmax: g(ParamId::Vcmax),
            rsm: g(ParamId::Rsm),
            rsd: g(ParamId::Rsd),
            ks,
            iu,
            cve,
            rve,
            rum: g(ParamId::Rum),
            ku: g(ParamId::Ku),
            amus: g(ParamId::Amus),
            dw,
            rumult: g(ParamId::Rumult),
            pao: g(ParamId::Pao),
            bw,
        }
    }
}

impl ModelParams<f64> {
    /// Model constants of a parameter set.
    ///
    /// ```
    /// use neolung::models::lung::model::ModelParams;
    /// use neolung::models::lung::scenario::Scenario;
    /// let p = ModelParams::from_set(&Scenario::HighGrunt.params());
    /// assert_eq!(p.rumult, 10.0);
    /// ```
    pub fn from_set(set: &ParamSet) -> Self {
        Self::from_values(set.values())
    }

    /// The same constants in another scalar (no derivative parts).
    ///
    /// ```
    /// use neolung::models::lung::model::ModelParams;
    /// use neolung::models::lung::params::ParamSet;
    /// use neolung::scalar::Scalar;
    /// use num_dual::DualSVec64;
    /// let p = ModelParams::from_set(&ParamSet::nominal());
    /// let d: ModelParams<DualSVec64<2>> = p.lift();
    /// assert_eq!(d.k.deriv(0), 0.0);
    /// assert_eq!(d.re().k, p.k);
    /// ```
    pub fn lift<D: Scalar>(&self) -> ModelParams<D> {
        self.map(D::from)
    }
}

impl<D: Scalar> ModelParams<D> {
    /// Real parts of every constant.
    ///
    /// ```
    /// use neolung::models::lung::model::ModelParams;
    /// use neolung::models::lung::params::{ParamId, ParamSet};
    /// use neolung::scalar::Scalar;
    /// use num_dual::DualSVec64;
    /// // Seed k with one derivative direction: every constant built from it carries ∂/∂k.
    /// let mut v = ParamSet::nominal().values().map(DualSVec64::<1>::from);
    /// v[ParamId::k as usize] = DualSVec64::from_parts(0.07, &[1.0]);
    /// let p = ModelParams::from_values(&v);
    /// assert_eq!(p.k.deriv(0), 1.0);
    /// assert_eq!(p.re().k, 0.07);
    /// ```
    pub fn re(&self) -> ModelParams<f64> {
        self.map(|d: D| d.re())
    }

    /// Every constant mapped by `f` into another scalar: the one mapping behind
    /// [`re`](Self::re) and [`lift`](ModelParams::lift).
    ///
    /// ```
    /// use neolung::models::lung::model::ModelParams;
    /// use neolung::models::lung::params::ParamSet;
    /// let p = ModelParams::from_set(&ParamSet::nominal());
    /// assert_eq!(p.map(|v| 2.0 * v).rum, 2.0 * p.rum);
    /// ```
    pub fn map<E: Scalar>(&self, f: impl Fn(D) -> E) -> ModelParams<E> {
        ModelParams {
            tlc: f(self.tlc),
            rv: f(self.rv),
            vc: f(self.vc),
            freq: f(self.freq),
            nu: f(self.nu),
            cw: f(self.cw),
            beta: f(self.beta),
            gamma: f(self.gamma),
            alpha: f(self.alpha),
            k: f(self.k),
            cf: f(self.cf),
            df: f(self.df),
            cc: f(self.cc),
            dc: f(self.dc),
            kc: f(self.kc),
            vcmax: f(self.vcmax),
            rsm: f(self.rsm),
            rsd: f(self.rsd),
            ks: f(self.ks),
            iu: f(self.iu),
            cve: f(self.cve),
            rve: f(self.rve),
            rum: f(self.rum),
            ku: f(self.ku),
            amus: f(self.amus),
            dw: f(self.dw),
            rumult: f(self.rumult),
            pao: f(self.pao),
            bw: f(self.bw),
            inv_df: f(self.inv_df),
            inv_bw: f(self.inv_bw),
            dw_over_bw: f(self.dw_over_bw),
            ks_over_vc: f(self.ks_over_vc),
            inv_iu: f(self.inv_iu),
            inv_cve: f(self.inv_cve),
            inv_rve: f(self.inv_rve),
            omega: f(self.omega),
        }
    }
}

pub use crate::models::physiology::DomainError;
use crate::models::physiology::require;

/// The algebraic quantities of the circuit at one instant.
///
/// ```
/// use neolung::models::lung::model::{ModelParams, evaluate};
/// use neolung::models::lung::params::ParamSet;
/// let p = ModelParams::from_set(&ParamSet::nominal());
/// let (_, alg) = evaluate(&p, 0.0, &[0.0, 1.0, 2.0, 0.5]).unwrap();
/// // The circuit's identities hold at every instant.
/// assert!((alg.pldyn - 2.5).abs() < 1e-12); // P_el + P_ve
/// assert!((alg.pa - (alg.pldyn + alg.ppl)).abs() < 1e-12);
/// assert_eq!(alg.pmus, 0.0); // at t = 0 the muscles are relaxed
/// ```
#[derive(Clone, Copy, Debug, Serialize)]
#[allow(missing_docs)]
pub struct Algebraic<D> {
    /// Pleural pressure P_pl = P_cw + P_mus.
    pub ppl: D,
    pub pmus: D,
    /// Alveolar volume V_A(P_el).
    pub va: D,
    /// Chest-wall volume V_A + V_c.
    pub vcw: D,
    /// Alveolar pressure P_l,dyn + P_pl.
    pub pa: D,
    /// Dynamic lung recoil P_el + P_ve.
    pub pldyn: D,
    pub pcw: D,
    pub pc: D,
    pub ptm: D,
    /// Alveolar flow (P_c − P_A)/R_s.
    pub vdot_a: D,
    /// Lung compliance dV_A/dP_el.
    pub ca: D,
    pub rc: D,
    pub rs: D,
    pub ru: D,
}

/// Lung volume curve: V_A(P_el) and its exact slope C_A = dV_A/dP_el.
///
/// ```
/// use neolung::models::lung::model::{lung_volume, ModelParams};
/// use neolung::models::lung::scenario::Scenario;
/// let p = ModelParams::from_set(&Scenario::LowNone.params());
/// let (va, ca) = lung_volume(&p, 2.0);
/// // C_A is the exact slope: compare a central difference.
/// let h = 1e-6;
/// let slope = (lung_volume(&p, 2.0 + h).0 - lung_volume(&p, 2.0 - h).0) / (2.0 * h);
/// assert!(va > 0.0 && ((ca - slope) / ca).abs() < 1e-7);
/// ```
// Inlined into the AVX2 copy of the wide stage evaluation (see `neolung::model::System`).
#[inline(always)]
pub fn lung_volume<D: Scalar>(p: &ModelParams<D>, pel: D) -> (D, D) {
    let frec = physiology::recruitment(p.alpha, p.gamma, p.cf, p.inv_df, pel);
    physiology::alveolar_volume(p.vc, p.rv, p.k, frec, pel)
}

/// Chest-wall recoil P_cw(V_cw) (the inverted chest-wall curve) and its slope dP_cw/dV_cw.
///
/// ```
/// use neolung::models::lung::model::{chest_wall_pressure, ModelParams};
/// use neolung::models::lung::scenario::Scenario;
/// let p = ModelParams::from_set(&Scenario::HighNone.params());
/// let (pcw, slope) = chest_wall_pressure(&p, 30.0).unwrap();
/// assert!(pcw.is_finite() && slope > 0.0);
/// assert!(chest_wall_pressure(&p, p.rv - 1.0).is_err()); // V_cw ≤ RV is outside the domain
/// ```
// Inlined into the AVX2 copy of the wide stage evaluation (see `neolung::model::System`).
#[inline(always)]
pub fn chest_wall_pressure<D: Scalar>(p: &ModelParams<D>, vcw: D) -> Result<(D, D), DomainError> {
    let x = (vcw - p.rv) * p.inv_bw;
    require(
        x.re() > 0.0,
        "V_cw − RV (ml)",
        (vcw - p.rv).re(),
        "V_cw > RV",
    )?;
    // e^x − 1 from exp where it is exact to a few ulps relative (x > 1e-3 loses at most
    // log10(1/x) < 3 digits of 16): glibc's expm1 costs several times exp, and this is on every
    // right-hand-side evaluation. Near x = 0 (V_cw → RV) expm1 keeps full precision.
    let (ex, em1) = if x.re() > 1e-3 {
        let ex = x.exp();
        (ex, ex - 1.0)
    } else {
        let em1 = x.exp_m1();
        (em1 + 1.0, em1)
    };
    let pcw = p.cw + p.dw * em1.ln();
    let slope = p.dw_over_bw * ex / em1;
    Ok((pcw, slope))
}

/// Right-hand side and algebraic outputs at time `t` (s) and state `y = [V̇, V_c, P_el, P_ve]`.
///
/// ```
/// use neolung::models::lung::model::{evaluate, ModelParams};
/// use neolung::models::lung::scenario::Scenario;
/// let p = ModelParams::from_set(&Scenario::LowGrunt.params());
/// let (dy, alg) = evaluate(&p, 0.25, &[5.0, 1.0, 1.5, 0.1]).unwrap();
/// assert_eq!(alg.ppl, alg.pcw + alg.pmus); // P_pl = P_cw + P_mus
/// assert!(dy.iter().all(|v| v.is_finite()));
/// assert!(evaluate(&p, 0.25, &[5.0, 0.0, 1.5, 0.1]).is_err()); // V_c = 0 is outside
/// ```
pub fn evaluate<D: Scalar>(
    p: &ModelParams<D>,
    t: f64,
    y: &[D; N_STATES],
) -> Result<([D; N_STATES], Algebraic<D>), DomainError> {
    evaluate_on(p, t, y, None)
}

/// [`evaluate`] with the grunting branch given: `Some(true)` applies R_u,mult (expiration) and
/// `Some(false)` does not, whatever the sign of V̇; `None` decides from V̇ < 0. The integrator
/// fixes the branch per step so the sensitivity equations see one consistent side of the kink.
///
/// ```
/// use neolung::models::lung::model::{ModelParams, evaluate_on};
/// use neolung::models::lung::scenario::Scenario;
/// let p = ModelParams::from_set(&Scenario::HighGrunt.params());
/// let y = [5.0, 1.0, 2.0, 0.0]; // inspiring: V̇ > 0
/// let (auto, _) = evaluate_on(&p, 0.3, &y, None).unwrap();
/// let (insp, _) = evaluate_on(&p, 0.3, &y, Some(false)).unwrap();
/// let (exp, alg) = evaluate_on(&p, 0.3, &y, Some(true)).unwrap();
/// assert_eq!(auto, insp); // V̇ > 0 picks the inspiratory side
/// assert!((alg.ru - 10.0 * (p.rum + p.ku * 5.0)).abs() < 1e-15); // R_u × R_u,mult
/// assert!(exp[0] < insp[0]); // more resistance, less acceleration
/// ```
pub fn evaluate_on<D: Scalar>(
    p: &ModelParams<D>,
    t: f64,
    y: &[D; N_STATES],
    expiratory: Option<bool>,
) -> Result<([D; N_STATES], Algebraic<D>), DomainError> {
    circuit(p, muscle_pressure(p, t), y, expiratory)
}

/// [`evaluate`] with P_mus given (a breathing pattern's, [`crate::breathing::Drive`]).
///
/// ```
/// use neolung::models::lung::model::{ModelParams, evaluate, evaluate_given_pmus, muscle_pressure};
/// use neolung::models::lung::scenario::Scenario;
/// let p = ModelParams::from_set(&Scenario::LowNone.params());
/// let y = [3.0, 1.0, 1.5, 0.1];
/// let given = evaluate_given_pmus(&p, muscle_pressure(&p, 0.3), &y).unwrap();
/// assert_eq!(given.1.ppl, evaluate(&p, 0.3, &y).unwrap().1.ppl);
/// ```
pub fn evaluate_given_pmus<D: Scalar>(
    p: &ModelParams<D>,
    pmus: D,
    y: &[D; N_STATES],
) -> Result<([D; N_STATES], Algebraic<D>), DomainError> {
    circuit(p, pmus, y, None)
}

/// The series a simulation reports of the circuit at muscle pressure `pmus` (what the lung and
/// foster name `Ppl, Pmus, VA, Vcw, PA, Pldyn, Pcw, Pc`).
///
/// ```
/// use neolung::models::lung::model::{ModelParams, series_given_pmus};
/// use neolung::models::lung::params::ParamSet;
/// let p = ModelParams::from_set(&ParamSet::nominal());
/// let s = series_given_pmus(&p, -1.0, &[0.0, 1.0, 1.0, 0.0]).unwrap();
/// assert_eq!((s.len(), s[1]), (8, -1.0));
/// ```
pub fn series_given_pmus(
    p: &ModelParams<f64>,
    pmus: f64,
    y: &[f64; N_STATES],
) -> Result<Vec<f64>, DomainError> {
    let (_, a) = evaluate_given_pmus(p, pmus, y)?;
    Ok(vec![a.ppl, a.pmus, a.va, a.vcw, a.pa, a.pldyn, a.pcw, a.pc])
}

/// The right-hand side alone, [`evaluate_on`] without the algebraic outputs: what the integrator
/// calls several times per step (the shared code is inlined, so nothing unused is stored).
///
/// ```
/// use neolung::models::lung::model::{ModelParams, evaluate_on, rhs_on};
/// use neolung::models::lung::scenario::Scenario;
/// let p = ModelParams::from_set(&Scenario::HighGrunt.params());
/// let y = [-4.0, 1.0, 1.5, 0.1];
/// assert_eq!(rhs_on(&p, 0.7, &y, None).unwrap(), evaluate_on(&p, 0.7, &y, None).unwrap().0);
/// ```
// Inlined into the AVX2 copy of the wide stage evaluation (see `neolung::model::System`).
#[inline(always)]
pub fn rhs_on<D: Scalar>(
    p: &ModelParams<D>,
    t: f64,
    y: &[D; N_STATES],
    expiratory: Option<bool>,
) -> Result<[D; N_STATES], DomainError> {
    rhs_given_pmus(p, muscle_pressure(p, t), y, expiratory)
}

/// The respiratory muscle pressure P_mus(t) = A_mus (cos ωt − 1), the model's only dependence on
/// time.
///
/// ```
/// use neolung::models::lung::model::{ModelParams, muscle_pressure};
/// use neolung::models::lung::scenario::Scenario;
/// let p = ModelParams::from_set(&Scenario::HighNone.params());
/// assert_eq!(muscle_pressure(&p, 0.0), 0.0); // relaxed at t = 0
/// assert!(muscle_pressure(&p, 0.5) < 0.0); // inspiratory effort lowers P_pl
/// ```
pub fn muscle_pressure<D: Scalar>(p: &ModelParams<D>, t: f64) -> D {
    p.amus * (p.omega * t).cos() - p.amus
}

/// [`rhs_on`] with P_mus given (from [`muscle_pressure`] at the time of evaluation): the
/// integrator computes it once per stage time instead of once per Newton iteration.
///
/// ```
/// use neolung::models::lung::model::{ModelParams, muscle_pressure, rhs_given_pmus, rhs_on};
/// use neolung::models::lung::scenario::Scenario;
/// let p = ModelParams::from_set(&Scenario::LowGrunt.params());
/// let y = [-3.0, 1.0, 1.5, 0.1];
/// let pmus = muscle_pressure(&p, 0.7);
/// assert_eq!(rhs_given_pmus(&p, pmus, &y, None).unwrap(), rhs_on(&p, 0.7, &y, None).unwrap());
/// ```
// Inlined into the AVX2 copy of the wide stage evaluation (see `neolung::model::System`).
#[inline(always)]
pub fn rhs_given_pmus<D: Scalar>(
    p: &ModelParams<D>,
    pmus: D,
    y: &[D; N_STATES],
    expiratory: Option<bool>,
) -> Result<[D; N_STATES], DomainError> {
    circuit(p, pmus, y, expiratory).map(|(dy, _)| dy)
}

#[inline(always)]
fn circuit<D: Scalar>(
    p: &ModelParams<D>,
    pmus: D,
    y: &[D; N_STATES],
    expiratory: Option<bool>,
) -> Result<([D; N_STATES], Algebraic<D>), DomainError> {
    let [vdot, vc, pel, pve] = *y;
    require(
        vc.re() > 0.0 && vc.re() < p.vcmax.re(),
        "V_c (ml)",
        vc.re(),
        "0 < V_c < V_c,max",
    )?;
    let (va, ca) = lung_volume(p, pel);
    require(
        ca.re() > 0.0,
        "C_A (ml/cmH2O)",
        ca.re(),
        "a positive lung compliance",
    )?;
    let vcw = va + vc;
    let (pcw, _) = chest_wall_pressure(p, vcw)?;
    let (ptm, rc) = physiology::collapsible_airway(p.cc, p.dc, p.kc, p.vcmax, vc);
    let ppl = pcw + pmus;
    let pldyn = pel + pve;
    let pa = pldyn + ppl;
    let pc = ptm + ppl;
    let rs = physiology::small_airway_resistance(p.rsd, p.rsm, p.ks_over_vc, va - p.rv);
    require(
        rs.re() > 0.0,
        "R_s (cmH2O·s/ml)",
        rs.re(),
        "a positive resistance",
    )?;
    let mut ru = physiology::upper_airway_resistance(p.rum, p.ku, vdot);
    if expiratory.unwrap_or(vdot.re() < 0.0) {
        ru *= p.rumult;
    }
    let vdot_a = (pc - pa) / rs;
    let pu = pc + rc * vdot;
    let dy = [
        (p.pao - pu - ru * vdot) * p.inv_iu,
        vdot - vdot_a,
        vdot_a / ca,
        (vdot_a - pve * p.inv_rve) * p.inv_cve,
    ];
    let alg = Algebraic {
        ppl,
        pmus,
        va,
        vcw,
        pa,
        pldyn,
        pcw,
        pc,
        ptm,
        vdot_a,
        ca,
        rc,
        rs,
        ru,
    };
    Ok((dy, alg))
}

/// The static balance defining FRC.
///
/// ```
/// use neolung::models::lung::model::{ModelParams, frc};
/// use neolung::models::lung::scenario::Scenario;
/// let f = frc(&ModelParams::from_set(&Scenario::HighNone.params())).unwrap();
/// assert!((f.frc_ml - 24.9).abs() < 0.3);
/// assert!(f.pel > 0.0 && f.residual < 1e-12);
/// ```
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Frc {
    /// FRC = V_A at the balance (ml; V_c not included, as in the authors' code).
    pub frc_ml: f64,
    /// P_el at the balance (cmH2O).
    pub pel: f64,
    /// |P_el + P_cw| at the solution (cmH2O).
    pub residual: f64,
    /// Iterations used.
    pub iterations: usize,
}

/// The static balance could not be solved.
///
/// ```
/// use neolung::models::lung::model::{ModelParams, frc};
/// use neolung::models::lung::params::ParamSet;
/// // Constants edited by hand (the fields are public) bypass the table's checks: with a
/// // negative recruitment the lung volume falls below RV and no balance exists.
/// let mut p = ModelParams::from_set(&ParamSet::nominal());
/// p.gamma = -1.0;
/// let e = frc(&p).unwrap_err();
/// assert!(e.to_string().contains("no negative balance"));
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("FRC static balance P_el + P_cw = 0 has no solution: {0}")]
pub struct FrcError(pub String);

/// Solves the static balance `P_el + P_cw(V_A(P_el)) = 0` for P_el by the bracketed, safeguarded
/// Newton iteration of [`models::balance`](crate::models::balance).
///
/// ```
/// use neolung::models::lung::model::{frc, ModelParams};
/// use neolung::models::lung::scenario::Scenario;
/// let f = frc(&ModelParams::from_set(&Scenario::LowNone.params())).unwrap();
/// assert!((f.frc_ml - 28.1).abs() < 0.3);
/// ```
pub fn frc(p: &ModelParams<f64>) -> Result<Frc, FrcError> {
    let g = |pel: f64| -> Option<(f64, f64)> {
        let (va, ca) = lung_volume(p, pel);
        let (pcw, slope) = chest_wall_pressure(p, va).ok()?;
        Some((pel + pcw, 1.0 + slope * ca))
    };
    // Lower end: just above the pressure where V_A reaches RV (P_cw → −∞ there).
    let root = balance::solve(g, 1e-9, 1.0, |x| 1e-14 * (1.0 + x.abs())).map_err(|e| {
        FrcError(match e {
            RootError::NotNegative { .. } => {
                "no negative balance near P_el = 0 (V_A(0+) must exceed RV); check beta, gamma, k"
                    .to_string()
            }
            RootError::UndefinedWidening { at } => {
                format!("chest-wall curve undefined at P_el = {at}")
            }
            other => other.to_string(),
        })
    })?;
    Ok(Frc {
        frc_ml: lung_volume(p, root.x).0,
        pel: root.x,
        residual: root.residual,
        iterations: root.iterations,
    })
}

/// The static balance in scalar `D`: P_el and V_A (FRC) there, with exact derivatives with
/// respect to whatever the constants carry. The real root from [`frc`], then one Newton step in
/// `D` from it: its derivative parts are −(∂g/∂μ)/(∂g/∂P_el), g = P_el + P_cw(V_A(P_el)), the
/// implicit function theorem's.
///
/// ```
/// use neolung::models::lung::model::{ModelParams, frc, frc_in};
/// use neolung::models::lung::params::{ParamId, ParamSet};
/// use neolung::scalar::Scalar;
/// use num_dual::DualSVec64;
/// let set = ParamSet::nominal();
/// let real = frc(&ModelParams::from_set(&set)).unwrap();
/// let mut v = set.values().map(DualSVec64::<1>::from);
/// v[ParamId::dw as usize] = DualSVec64::from_parts(set.get(ParamId::dw), &[1.0]);
/// let (pel, va) = frc_in(&ModelParams::from_values(&v)).unwrap();
/// assert!((va.re - real.frc_ml).abs() < 1e-12 && (pel.re - real.pel).abs() < 1e-12);
/// // ∂FRC/∂d_w against a central difference of the real balance.
/// let at = |dw: f64| {
///     let mut s = set.clone();
///     s.set(ParamId::dw, dw).unwrap();
///     frc(&ModelParams::from_set(&s)).unwrap().frc_ml
/// };
/// let h = 1e-6;
/// let fd = (at(set.get(ParamId::dw) + h) - at(set.get(ParamId::dw) - h)) / (2.0 * h);
/// assert!((va.deriv(0) - fd).abs() < 1e-6 * fd.abs());
/// ```
pub fn frc_in<D: Scalar>(p: &ModelParams<D>) -> Result<(D, D), FrcError> {
    let root = frc(&p.re())?;
    let pel = balance::lift(root.pel, |pel: D| {
        let (va, ca) = lung_volume(p, pel);
        let (pcw, slope) = chest_wall_pressure(p, va)?;
        Ok((pel + pcw, slope * ca + 1.0))
    })
    .map_err(|e: DomainError| FrcError(format!("at the balance: {e}")))?;
    Ok((pel, lung_volume(p, pel).0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::lung::scenario::Scenario;
    use num_dual::DualSVec64;

    #[test]
    fn domain_checks_refuse_every_non_finite_value() {
        for v in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN] {
            assert!(require(true, "q", v, "finite").is_err(), "{v}");
        }
        for v in [0.0, -0.0, 1e-310, -3.5, f64::MAX, f64::MIN] {
            assert!(require(true, "q", v, "finite").is_ok(), "{v}");
        }
        assert!(require(false, "q", 1.0, "ok").is_err());
        // An overflowing lung curve (e^{k·10^5}) is refused, not integrated.
        let p = ModelParams::from_set(&Scenario::HighNone.params());
        let e = evaluate(&p, 0.0, &[0.0, 1.0, -1e5, 0.0]).unwrap_err();
        assert_eq!(e.quantity, "C_A (ml/cmH2O)");
    }

    #[test]
    fn chest_wall_curve_matches_the_papers_form_for_cw_zero() {
        let p = ModelParams::from_set(&Scenario::HighNone.params());
        let v0 = ParamSet::nominal().v0();
        for pcw in [-2.0, -0.5, 0.0, 0.7, 3.0] {
            // Paper: V_cw = RV + (V_0 − RV) ln(1 + e^{P_cw/d_w}) / ln 2.
            let vcw = p.rv + (v0 - p.rv) * (pcw / p.dw).exp().ln_1p() / 2f64.ln();
            let (back, _) = chest_wall_pressure(&p, vcw).unwrap();
            assert!((back - pcw).abs() < 1e-12, "{pcw} -> {back}");
        }
    }

    #[test]
    fn lung_compliance_is_the_exact_slope() {
        let p = ModelParams::from_set(&Scenario::LowNone.params());
        for pel in [0.3, 1.0, 2.0, 5.0] {
            let h = 1e-6;
            let fd = (lung_volume(&p, pel + h).0 - lung_volume(&p, pel - h).0) / (2.0 * h);
            let (_, ca) = lung_volume(&p, pel);
            assert!((fd - ca).abs() < 1e-7 * ca.abs(), "{pel}: {fd} vs {ca}");
        }
    }

    #[test]
    fn beta_is_the_recruitment_at_zero_pressure() {
        let p = ModelParams::from_set(&ParamSet::nominal());
        let s0 = 1.0 / ((p.cf / p.df).exp() + 1.0);
        let f0 = p.alpha + (p.gamma - p.alpha) * s0;
        assert!((f0 - p.beta).abs() < 1e-15);
        assert!((p.alpha - (-0.76)).abs() < 0.01, "alpha = {}", p.alpha);
    }

    #[test]
    fn dual_and_real_evaluations_agree() {
        let p = ModelParams::from_set(&Scenario::HighGrunt.params());
        let pd = p.lift::<DualSVec64<3>>();
        for y in [[12.0, 0.8, 1.2, 0.1], [-9.0, 1.1, 0.9, -0.05]] {
            let (f, _) = evaluate(&p, 0.37, &y).unwrap();
            let yd = y.map(DualSVec64::<3>::from);
            let (fd, _) = evaluate(&pd, 0.37, &yd).unwrap();
            for i in 0..4 {
                // num-dual divides through the reciprocal: equal to within an ulp or two.
                assert!(
                    (f[i] - fd[i].re).abs() <= 1e-15 * f[i].abs(),
                    "{} vs {}",
                    f[i],
                    fd[i].re
                );
            }
        }
    }

    #[test]
    fn leaving_the_domain_is_an_error() {
        let p = ModelParams::from_set(&ParamSet::nominal());
        assert!(evaluate(&p, 0.0, &[0.0, -0.1, 1.0, 0.0]).is_err());
        assert!(evaluate(&p, 0.0, &[0.0, 2.6, 1.0, 0.0]).is_err());
        let e = evaluate(&p, 0.0, &[0.0, 0.1, -5.0, 0.0]).unwrap_err();
        assert!(e.to_string().contains("domain"), "{e}");
    }

    #[test]
    fn frc_is_a_root_and_matches_the_paper() {
        for (s, frc_paper) in [(Scenario::HighNone, 24.9), (Scenario::LowNone, 28.1)] {
            let p = ModelParams::from_set(&s.params());
            let f = frc(&p).unwrap();
            let (va, _) = lung_volume(&p, f.pel);
            let (pcw, _) = chest_wall_pressure(&p, va).unwrap();
            assert!((f.pel + pcw).abs() < 1e-10);
            assert!((f.frc_ml - frc_paper).abs() < 0.3, "{s}: {}", f.frc_ml);
        }
    }
}
