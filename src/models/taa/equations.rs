//! The TAA model's constants and right-hand side, generic over the scalar.

use super::N_STATES;
use crate::model::ModelError;
use crate::models::physiology::{self, DomainError, require};
use crate::scalar::Scalar;
use serde::Serialize;

/// The rib-cage curve's reference volumes (ml) and its pressure span (cmH2O) between them: the
/// authors' 0.008 and 0.0001 L and 22.6974 cmH2O.
const RIB_CAGE: (f64, f64, f64) = (8.0, 0.1, 22.6974);
/// The abdominal curve's (the authors' 0.0048 and 0.00116 L, 5.6 cmH2O).
const ABDOMEN: (f64, f64, f64) = (4.8, 1.16, 5.6);

/// The constants in model units (ml, s, cmH2O; resistances per ml), derived ones included.
///
/// ```
/// use neolung::models::taa::{TaaParams, table};
/// let p = TaaParams::<f64>::from_values(&table().nominal()).unwrap();
/// assert_eq!(p.rrc, 1e-3); // 1 cmH2O·s/L
/// assert!(p.s_rc > 0.0 && p.s_ab > 0.0);
/// ```
#[derive(Clone, Copy, Debug)]
#[allow(missing_docs)]
pub struct TaaParams<D> {
    pub rv: D,
    /// VC = TLC − RV.
    pub vc: D,
    pub popn: D,
    pub inv_pran: D,
    pub gamma: D,
    /// α = ((1 + e^{p_opn/p_ran})β − γ)/e^{p_opn/p_ran}.
    pub alpha: D,
    pub k: D,
    pub vrc: D,
    pub vab: D,
    /// ω = 2π RR/60.
    pub omega: D,
    pub pfrac: D,
    pub apic: D,
    pub amus: D,
    pub rsm: D,
    pub rsd: D,
    /// K_s/VC.
    pub ks_over_vc: D,
    pub rum: D,
    pub ku: D,
    pub inv_i: D,
    pub pcmax: D,
    pub pcran: D,
    pub kc: D,
    pub vcmax: D,
    pub inv_cve: D,
    pub inv_rve: D,
    pub rrc: D,
    pub rab: D,
    pub pao: D,
    /// The rib-cage curve's slope and offset: P_rc = t_rc + s_rc ln(e^{V_rc/v_rc} − 1).
    pub s_rc: D,
    pub t_rc: D,
    /// The abdominal curve's: P_ab = t_ab + s_ab ln(e^{V_ab/v_ab} − 1).
    pub s_ab: D,
    pub t_ab: D,
}

/// The slope and offset of a curve P = t + s ln(e^{V/v} − 1) through P(low) = t + s ln(e^{low/v}
/// − 1) and spanning `span` from `low` to `high`: s = span/ln((e^{high/v} − 1)/(e^{low/v} − 1)),
/// with the offset at `at` (the authors put P = 0 at `high` for the rib cage, `low` for the
/// abdomen).
fn curve<D: Scalar>(v: D, (high, low, span): (f64, f64, f64), scale: D, at: f64) -> (D, D) {
    let em1 = |x: f64| (D::from(x) / v).exp_m1();
    let s = scale * span / (em1(high) / em1(low)).ln();
    (s, -s * em1(at).ln())
}

impl<D: Scalar> TaaParams<D> {
    /// The constants of a parameter vector in the table's order and units.
    ///
    /// ```
    /// use neolung::models::taa::{TaaParams, table};
    /// assert!(TaaParams::<f64>::from_values(&[1.0; 3]).is_err());
    /// ```
    pub fn from_values(p: &[D]) -> Result<Self, ModelError> {
        let rows = super::ROWS;
        let v: [D; 29] = crate::model::fixed_length(p)?;
        let g = |i: usize| {
            v.get(i).copied().unwrap_or(D::from(f64::NAN)) * rows.get(i).map_or(1.0, |r| r.to_model)
        };
        let (tlc, rv, popn, pran, beta, gamma) = (g(0), g(1), g(2), g(3), g(4), g(5));
        let (vrc, vab, mrc) = (g(7), g(8), g(9));
        let vc = tlc - rv;
        let (s_rc, t_rc) = curve(vrc, RIB_CAGE, mrc, RIB_CAGE.0);
        let (s_ab, t_ab) = curve(vab, ABDOMEN, D::from(1.0), ABDOMEN.1);
        let one = D::from(1.0);
        Ok(TaaParams {
            rv,
            vc,
            popn,
            inv_pran: one / pran,
            gamma,
            alpha: physiology::recruitment_floor(beta, gamma, popn, pran),
            k: g(6),
            vrc,
            vab,
            omega: g(10) * (2.0 * std::f64::consts::PI),
            pfrac: g(11),
            apic: g(12),
            amus: g(13),
            rsm: g(14),
            rsd: g(15),
            ks_over_vc: g(16) / vc,
            rum: g(17),
            ku: g(18),
            inv_i: one / g(19),
            pcmax: g(20),
            pcran: g(21),
            kc: g(22),
            vcmax: g(23),
            inv_cve: one / g(24),
            inv_rve: one / g(25),
            rrc: g(26),
            rab: g(27),
            pao: g(28),
            s_rc,
            t_rc,
            s_ab,
            t_ab,
        })
    }

    /// Every constant mapped by `f` into another scalar.
    ///
    /// ```
    /// use neolung::models::taa::{TaaParams, table};
    /// let p = TaaParams::<f64>::from_values(&table().nominal()).unwrap();
    /// assert_eq!(p.map(|v| 2.0 * v).rum, 2.0 * p.rum);
    /// ```
    pub fn map<E: Scalar>(&self, f: impl Fn(D) -> E) -> TaaParams<E> {
        TaaParams {
            rv: f(self.rv),
            vc: f(self.vc),
            popn: f(self.popn),
            inv_pran: f(self.inv_pran),
            gamma: f(self.gamma),
            alpha: f(self.alpha),
            k: f(self.k),
            vrc: f(self.vrc),
            vab: f(self.vab),
            omega: f(self.omega),
            pfrac: f(self.pfrac),
            apic: f(self.apic),
            amus: f(self.amus),
            rsm: f(self.rsm),
            rsd: f(self.rsd),
            ks_over_vc: f(self.ks_over_vc),
            rum: f(self.rum),
            ku: f(self.ku),
            inv_i: f(self.inv_i),
            pcmax: f(self.pcmax),
            pcran: f(self.pcran),
            kc: f(self.kc),
            vcmax: f(self.vcmax),
            inv_cve: f(self.inv_cve),
            inv_rve: f(self.inv_rve),
            rrc: f(self.rrc),
            rab: f(self.rab),
            pao: f(self.pao),
            s_rc: f(self.s_rc),
            t_rc: f(self.t_rc),
            s_ab: f(self.s_ab),
            t_ab: f(self.t_ab),
        }
    }

    /// The muscle drives at `t`: the diaphragm's P_mus = A_mus(cos ωt − 1) and the intercostal
    /// P_ic = A_pic(cos ωt − 1).
    ///
    /// ```
    /// use neolung::models::taa::{TaaParams, table};
    /// let p = TaaParams::<f64>::from_values(&table().nominal()).unwrap();
    /// assert_eq!(p.drive(0.0), (0.0, 0.0));
    /// assert!((p.drive(0.5).0 + 8.8).abs() < 1e-12); // −2 A_mus at mid-breath
    /// ```
    pub fn drive(&self, t: f64) -> (D, D) {
        let c = (self.omega * t).cos() - 1.0;
        (self.amus * c, self.apic * c)
    }

    /// V_A(P_el) and C_A = dV_A/dP_el.
    #[inline(always)]
    pub(crate) fn lung(&self, pel: D) -> (D, D) {
        let frec = physiology::recruitment(self.alpha, self.gamma, self.popn, self.inv_pran, pel);
        physiology::alveolar_volume(self.vc, self.rv, self.k, frec, pel)
    }
}

/// P = t + s ln(e^{V/v} − 1), defined for V > 0.
#[inline(always)]
fn compartment<D: Scalar>(
    s: D,
    t: D,
    v: D,
    volume: D,
    quantity: &'static str,
) -> Result<D, DomainError> {
    require(
        volume.re() > 0.0,
        quantity,
        volume.re(),
        "a positive volume",
    )?;
    Ok(t + s * (volume / v).exp_m1().ln())
}

/// The algebraic quantities at one instant.
///
/// ```
/// use neolung::models::taa::{TaaParams, evaluate, table};
/// let p = TaaParams::<f64>::from_values(&table().nominal()).unwrap();
/// let (_, a) = evaluate(&p, 0.3, &[5.0, 2.5, 0.5, 0.0, 2.0]).unwrap();
/// assert!((a.vab - (a.va + 0.5 - 2.0 - 23.0)).abs() < 1e-12); // V_ab = V_cw − V_rc − RV
/// ```
#[derive(Clone, Copy, Debug, Serialize)]
#[allow(missing_docs)]
pub struct Algebraic<D> {
    pub ppl: D,
    pub pmus: D,
    pub pic: D,
    pub va: D,
    pub vab: D,
    pub prc: D,
    pub pab: D,
    pub vdot_rc: D,
    pub pa: D,
    pub pc: D,
}

/// The right-hand side and algebraic quantities at `t` and state `[V̇, P_el, V_c, P_ve, V_rc]`.
///
/// ```
/// use neolung::models::taa::{TaaParams, evaluate, table};
/// let p = TaaParams::<f64>::from_values(&table().nominal()).unwrap();
/// assert!(evaluate(&p, 0.0, &[0.0, 1.0, 3.0, 0.0, 1.0]).is_err()); // V_c above V_c,max
/// ```
pub fn evaluate<D: Scalar>(
    p: &TaaParams<D>,
    t: f64,
    y: &[D; N_STATES],
) -> Result<([D; N_STATES], Algebraic<D>), DomainError> {
    circuit(p, p.drive(t), y)
}

/// The right-hand side and algebraic quantities with the drives `(P_mus, P_ic)` given.
pub(crate) fn evaluate_with<D: Scalar>(
    p: &TaaParams<D>,
    drive: (D, D),
    y: &[D; N_STATES],
) -> Result<([D; N_STATES], Algebraic<D>), DomainError> {
    circuit(p, drive, y)
}

/// The right-hand side alone.
#[inline(always)]
pub(crate) fn rhs<D: Scalar>(
    p: &TaaParams<D>,
    drive: (D, D),
    y: &[D; N_STATES],
) -> Result<[D; N_STATES], DomainError> {
    circuit(p, drive, y).map(|(dy, _)| dy)
}

#[inline(always)]
fn circuit<D: Scalar>(
    p: &TaaParams<D>,
    (pmus, pic): (D, D),
    y: &[D; N_STATES],
) -> Result<([D; N_STATES], Algebraic<D>), DomainError> {
    let [vdot, pel, vc, pve, vrc] = *y;
    require(
        vc.re() > 0.0 && vc.re() < p.vcmax.re(),
        "V_c (ml)",
        vc.re(),
        "0 < V_c < V_c,max",
    )?;
    let (va, ca) = p.lung(pel);
    require(
        ca.re() > 0.0,
        "C_A (ml/cmH2O)",
        ca.re(),
        "a positive lung compliance",
    )?;
    let vab = va + vc - vrc - p.rv;
    let prc = compartment(p.s_rc, p.t_rc, p.vrc, vrc, "V_rc (ml)")?;
    let pab = compartment(p.s_ab, p.t_ab, p.vab, vab, "V_ab (ml)")?;
    let pco = p.pfrac * pmus;
    let pcr = pmus - pco;
    let vdot_rc = ((pcr + vdot * p.rab + pab - pic - prc) / p.rrc) / (p.rab / p.rrc + 1.0);
    let ppl = vdot_rc * p.rrc + prc + pco + pic;
    let pa = pel + pve + ppl;
    let (ptm, rc) = physiology::collapsible_airway(p.pcmax, p.pcran, p.kc, p.vcmax, vc);
    let pc = ptm + ppl;
    let pu = vdot * rc + pc;
    let ru = physiology::upper_airway_resistance(p.rum, p.ku, vdot);
    let rs = physiology::small_airway_resistance(p.rsd, p.rsm, p.ks_over_vc, va - p.rv);
    require(
        rs.re() > 0.0,
        "R_s (cmH2O·s/ml)",
        rs.re(),
        "a positive resistance",
    )?;
    let vdot_a = (pc - pa) / rs;
    let dy = [
        (p.pao - pu - ru * vdot) * p.inv_i,
        vdot_a / ca,
        vdot - vdot_a,
        (vdot_a - pve * p.inv_rve) * p.inv_cve,
        vdot_rc,
    ];
    let alg = Algebraic {
        ppl,
        pmus,
        pic,
        va,
        vab,
        prc,
        pab,
        vdot_rc,
        pa,
        pc,
    };
    Ok((dy, alg))
}
