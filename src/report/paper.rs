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
