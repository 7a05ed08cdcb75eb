//! The paper's published numbers, for side-by-side comparison (never used as results).

use crate::scenario::Scenario;

/// Table *vary* of the paper for one scenario.
#[derive(Clone, Copy, Debug)]
pub struct VaryRow {
    /// FRC (ml).
    pub frc_ml: f64,
    /// Published initial P_el, "the pressure at which FRC was established" (cmH2O).
    pub pel_frc: f64,
    /// Target tidal volume (ml): minute ventilation 360 ml/min at 60 breaths/min.
    pub tidal_volume_ml: f64,
    /// Dynamic lung compliance (ml/cmH2O).
    pub lung_compliance: f64,
    /// Dynamic chest-wall compliance (ml/cmH2O).
    pub chest_wall_compliance: f64,
}

/// The paper's Table *vary* row of a scenario.
pub fn vary(s: Scenario) -> VaryRow {
    let (frc_ml, pel_frc, lung_compliance, chest_wall_compliance) = match s {
        Scenario::HighNone => (24.9, 0.954, 2.7, 9.9),
        Scenario::HighGrunt => (24.9, 0.954, 2.1, 16.0),
        Scenario::HighCpap => (24.9, 0.954, 1.7, 20.4),
        Scenario::LowNone => (28.1, 2.015, 2.3, 2.7),
        Scenario::LowGrunt => (28.1, 2.015, 2.1, 3.3),
        Scenario::LowCpap => (28.1, 2.015, 1.8, 3.9),
    };
    VaryRow {
        frc_ml,
        pel_frc,
        tidal_volume_ml: 6.0,
        lung_compliance,
        chest_wall_compliance,
    }
}

use crate::params::ParamId;

/// The paper's Table *sens_rank*: per parameter (μ_inc order), the rank in each scenario (paper
/// column order) and the published average ranking.
pub const SENS_RANK: [(ParamId, [u8; 6], f64); 20] = [
    (ParamId::gamma, [1, 1, 1, 1, 1, 1], 1.0),
    (ParamId::k, [2, 4, 2, 3, 4, 2], 2.8),
    (ParamId::Rum, [4, 2, 3, 5, 2, 5], 3.5),
    (ParamId::Amus, [3, 5, 6, 2, 6, 4], 4.3),
    (ParamId::Rumult, [6, 3, 4, 6, 3, 6], 4.7),
    (ParamId::dw, [5, 6, 8, 4, 5, 3], 5.2),
    (ParamId::Rsm, [7, 7, 5, 7, 7, 8], 6.8),
    (ParamId::Cve, [8, 8, 7, 8, 8, 9], 8.0),
    (ParamId::Vcmax, [13, 11, 9, 12, 9, 7], 10.2),
    (ParamId::Rve, [12, 9, 10, 10, 10, 11], 10.3),
    (ParamId::dF, [9, 12, 18, 9, 14, 17], 13.2),
    (ParamId::Iu, [15, 10, 13, 17, 11, 14], 13.3),
    (ParamId::cc, [16, 16, 11, 14, 13, 10], 13.3),
    (ParamId::Ks, [10, 15, 15, 11, 15, 15], 13.5),
    (ParamId::dc, [14, 13, 14, 13, 16, 12], 13.7),
    (ParamId::Ku, [17, 14, 12, 16, 12, 13], 14.0),
    (ParamId::Rsd, [11, 17, 16, 15, 17, 18], 15.7),
    (ParamId::Kc, [18, 18, 17, 18, 18, 16], 17.5),
    (ParamId::cF, [19, 19, 20, 19, 19, 19], 19.2),
    (ParamId::beta, [20, 20, 19, 20, 20, 20], 19.8),
];

/// The paper's Table *subset*: whether each parameter was chosen in each scenario.
pub const SUBSET: [(ParamId, [bool; 6]); 20] = {
    const X: bool = true;
    const O: bool = false;
    [
        (ParamId::gamma, [X, X, X, X, X, X]),
        (ParamId::k, [X, X, X, X, X, X]),
        (ParamId::Rum, [O, X, X, X, X, X]),
        (ParamId::Rumult, [X, X, X, X, X, X]),
        (ParamId::Amus, [X, X, X, X, X, X]),
        (ParamId::dw, [X, X, X, X, X, X]),
        (ParamId::Rsm, [O, X, X, O, X, O]),
        (ParamId::Cve, [O, X, O, O, X, O]),
        (ParamId::Vcmax, [X, O, O, O, O, O]),
        (ParamId::Rve, [X, X, O, X, X, O]),
        (ParamId::dF, [X, X, O, X, X, O]),
        (ParamId::Ks, [X, X, O, X, X, X]),
        (ParamId::Iu, [O, X, O, O, X, O]),
        (ParamId::cc, [O, X, X, X, X, X]),
        (ParamId::dc, [O, X, X, O, X, X]),
        (ParamId::Ku, [X, X, X, X, X, X]),
        (ParamId::Rsd, [X, X, X, X, X, O]),
        (ParamId::Kc, [O, O, O, O, O, O]),
        (ParamId::cF, [O, O, O, O, O, O]),
        (ParamId::beta, [O, O, O, O, O, O]),
    ]
};

/// The paper's rank of `p` in scenario column `col` of Table *sens_rank*.
pub fn sens_rank(p: ParamId, col: usize) -> Option<u8> {
    SENS_RANK
        .iter()
        .find(|(q, ..)| *q == p)
        .map(|(_, r, _)| r[col])
}

/// The paper's average ranking of `p`.
pub fn average_rank(p: ParamId) -> Option<f64> {
    SENS_RANK.iter().find(|(q, ..)| *q == p).map(|(.., a)| *a)
}

/// Whether the paper's subset selection chose `p` in scenario column `col`.
pub fn chosen(p: ParamId, col: usize) -> Option<bool> {
    SUBSET.iter().find(|(q, _)| *q == p).map(|(_, c)| c[col])
}
