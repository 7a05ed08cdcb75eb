//! The model against the paper's Table *vary* (independent published numbers).

use neolung::models::lung::scenario::Scenario;
use neolung::models::lung::simulation::{SimConfig, simulate};
use neolung::report::{paper, steady};

#[test]
fn every_scenario_reproduces_table_vary() {
    for s in Scenario::ALL {
        let sim = simulate(s, &s.params(), &SimConfig::default()).unwrap();
        let p = paper::vary(s);
        let st = steady(&sim);
        for b in sim.breaths.iter().filter(|b| b.index == 3 || b.index == 4) {
            assert!(
                (b.tidal_volume_ml - 6.0).abs() <= 0.2,
                "{s} breath {}: V_T = {}",
                b.index,
                b.tidal_volume_ml
            );
        }
        let rel = |a: f64, b: f64| (a - b).abs() / b;
        assert!(
            rel(st.lung_compliance, p.lung_compliance) <= 0.08,
            "{s}: C_L = {} vs {}",
            st.lung_compliance,
            p.lung_compliance
        );
        assert!(
            rel(st.chest_wall_compliance, p.chest_wall_compliance) <= 0.08,
            "{s}: C_w = {} vs {}",
            st.chest_wall_compliance,
            p.chest_wall_compliance
        );
        assert!(
            (sim.frc.frc_ml - p.frc_ml).abs() <= 0.3,
            "{s}: FRC = {}",
            sim.frc.frc_ml
        );
    }
}

#[test]
fn low_compliance_balance_is_at_the_published_pressure() {
    let sim = simulate(
        Scenario::LowNone,
        &Scenario::LowNone.params(),
        &SimConfig::default(),
    )
    .unwrap();
    assert!((sim.frc.pel - 2.015).abs() < 0.01, "{}", sim.frc.pel);
}
