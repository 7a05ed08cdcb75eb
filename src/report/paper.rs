//! The paper's published numbers, for side-by-side comparison (never used as results).

use crate::models::lung::scenario::Scenario;

/// Table *vary* of the paper for one scenario.
///
/// ```
/// use neolung::report::paper::vary;
/// use neolung::models::lung::scenario::Scenario;
/// let row = vary(Scenario::LowNone);
/// assert_eq!((row.frc_ml, row.pel_frc, row.tidal_volume_ml), (28.1, 2.015, 6.0));
/// ```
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
///
/// ```
/// use neolung::models::lung::model::{ModelParams, frc};
/// use neolung::report::paper::vary;
/// use neolung::models::lung::scenario::Scenario;
/// // Our FRC beside the paper's, as in the report's Table vary.
/// for s in Scenario::ALL {
///     let ours = frc(&ModelParams::from_set(&s.params())).unwrap().frc_ml;
///     assert!((ours - vary(s).frc_ml).abs() < 0.3, "{s}: {ours}");
/// }
/// ```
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

use crate::models::lung::params::ParamId;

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
///
/// ```
/// use neolung::models::lung::params::ParamId;
/// use neolung::report::paper::sens_rank;
/// assert_eq!(sens_rank(ParamId::gamma, 0), Some(1)); // γ ranks first in high-none
/// assert_eq!(sens_rank(ParamId::k, 1), Some(4));
/// assert_eq!(sens_rank(ParamId::TLC, 0), None); // not analysed
/// assert_eq!(sens_rank(ParamId::k, 6), None); // six columns
/// ```
pub fn sens_rank(p: ParamId, col: usize) -> Option<u8> {
    SENS_RANK
        .iter()
        .find(|(q, ..)| *q == p)
        .and_then(|(_, r, _)| r.get(col).copied())
}

/// The paper's average ranking of `p`.
///
/// ```
/// use neolung::models::lung::params::ParamId;
/// use neolung::report::paper::average_rank;
/// assert_eq!(average_rank(ParamId::Amus), Some(4.3));
/// ```
pub fn average_rank(p: ParamId) -> Option<f64> {
    SENS_RANK.iter().find(|(q, ..)| *q == p).map(|(.., a)| *a)
}

/// Whether the paper's subset selection chose `p` in scenario column `col`.
///
/// ```
/// use neolung::models::lung::params::ParamId;
/// use neolung::report::paper::chosen;
/// assert_eq!(chosen(ParamId::Rum, 0), Some(false)); // R_u,m not chosen in high-none
/// assert_eq!(chosen(ParamId::Rum, 1), Some(true));
/// ```
pub fn chosen(p: ParamId, col: usize) -> Option<bool> {
    SUBSET
        .iter()
        .find(|(q, _)| *q == p)
        .and_then(|(_, c)| c.get(col).copied())
}

/// The paper's Table *simulations*: per noise level (2, 5, 10 %) and scenario (paper column
/// order), mean (SD) of R_u,m, A_mus, d_w, k, γ, R_u,mult over 100 fits.
pub const SIMULATIONS_PARAMS: [ParamId; 6] = [
    ParamId::Rum,
    ParamId::Amus,
    ParamId::dw,
    ParamId::k,
    ParamId::gamma,
    ParamId::Rumult,
];

/// Noise levels of Table *simulations*.
pub const SIMULATIONS_NOISE: [f64; 3] = [0.02, 0.05, 0.10];

/// `SIMULATIONS[noise][scenario][param] = (mean, sd)` in the order of [`SIMULATIONS_PARAMS`].
pub const SIMULATIONS: [[[(f64, f64); 6]; 6]; 3] = [
    [
        [
            (19.6, 0.5),
            (1.850, 0.004),
            (0.479, 0.005),
            (0.067, 0.003),
            (1.04, 0.04),
            (1.02, 0.02),
        ],
        [
            (20.0, 0.5),
            (3.200, 0.009),
            (0.479, 0.019),
            (0.070, 0.005),
            (1.00, 0.06),
            (10.0, 0.2),
        ],
        [
            (19.9, 0.3),
            (2.210, 0.011),
            (0.480, 0.025),
            (0.070, 0.004),
            (1.00, 0.03),
            (1.00, 0.03),
        ],
        [
            (19.2, 0.7),
            (2.773, 0.015),
            (2.39, 0.04),
            (0.065, 0.005),
            (1.07, 0.07),
            (1.03, 0.03),
        ],
        [
            (19.9, 0.4),
            (3.800, 0.011),
            (2.40, 0.02),
            (0.069, 0.004),
            (1.02, 0.04),
            (10.1, 0.2),
        ],
        [
            (19.9, 0.3),
            (2.766, 0.010),
            (2.41, 0.02),
            (0.070, 0.001),
            (1.00, 0.01),
            (1.00, 0.02),
        ],
    ],
    [
        [
            (19.0, 1.6),
            (1.849, 0.009),
            (0.480, 0.013),
            (0.065, 0.010),
            (1.10, 0.18),
            (1.03, 0.05),
        ],
        [
            (20.0, 1.2),
            (3.200, 0.026),
            (0.477, 0.055),
            (0.071, 0.012),
            (1.01, 0.14),
            (10.1, 0.6),
        ],
        [
            (19.9, 0.8),
            (2.210, 0.022),
            (0.480, 0.056),
            (0.071, 0.011),
            (1.01, 0.08),
            (1.00, 0.07),
        ],
        [
            (18.9, 1.7),
            (2.768, 0.034),
            (2.36, 0.10),
            (0.064, 0.010),
            (1.10, 0.16),
            (1.04, 0.07),
        ],
        [
            (19.7, 1.0),
            (3.797, 0.023),
            (2.40, 0.06),
            (0.068, 0.008),
            (1.04, 0.11),
            (10.2, 0.5),
        ],
        [
            (19.9, 0.7),
            (2.762, 0.024),
            (2.40, 0.06),
            (0.070, 0.003),
            (1.00, 0.03),
            (1.00, 0.04),
        ],
    ],
    [
        [
            (18.9, 2.7),
            (1.847, 0.018),
            (0.484, 0.029),
            (0.067, 0.017),
            (1.11, 0.31),
            (1.03, 0.11),
        ],
        [
            (19.3, 2.2),
            (3.200, 0.043),
            (0.479, 0.096),
            (0.068, 0.021),
            (1.11, 0.31),
            (10.5, 1.1),
        ],
        [
            (20.1, 1.5),
            (2.210, 0.051),
            (0.478, 0.110),
            (0.075, 0.021),
            (1.02, 0.16),
            (0.98, 0.13),
        ],
        [
            (19.7, 3.5),
            (2.792, 0.076),
            (2.42, 0.21),
            (0.073, 0.025),
            (1.07, 0.32),
            (1.02, 0.13),
        ],
        [
            (19.5, 2.1),
            (3.799, 0.059),
            (2.39, 0.13),
            (0.070, 0.018),
            (1.06, 0.24),
            (10.3, 1.1),
        ],
        [
            (19.9, 1.4),
            (2.770, 0.046),
            (2.42, 0.12),
            (0.070, 0.006),
            (1.00, 0.063),
            (1.00, 0.08),
        ],
    ],
];
