//! Simulate a scenario and plot airflow and pleural pressure of the steady breaths.
//!
//! `cargo run --release --example simulate_and_plot -- low-grunt out` writes
//! `out/low-grunt.svg` and `out/low-grunt.png`.

use neolung::models::lung::scenario::Scenario;
use neolung::models::lung::simulation::{SimConfig, simulate};
use neolung::report::figures::{Panel, Series, save_panels, scenario_color};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let scenario = Scenario::from_name(&args.next().unwrap_or_else(|| "high-none".into()))?;
    let dir = std::path::PathBuf::from(args.next().unwrap_or_else(|| ".".into()));
    std::fs::create_dir_all(&dir)?;
    let sim = simulate(scenario, &scenario.params(), &SimConfig::default())?;
    let window: Vec<usize> = (0..sim.t.len()).filter(|&i| sim.t[i] >= 2.0).collect();
    let series = |label: &str, get: &dyn Fn(usize) -> f64| Series {
        label: label.into(),
        color: scenario_color(1),
        points: window.iter().map(|&i| (sim.t[i], get(i))).collect(),
    };
    let panels = [
        Panel {
            title: "Airflow".into(),
            x_label: "t (s)".into(),
            y_label: "flow (ml/s)".into(),
            series: vec![series("V̇", &|i| sim.states[i][0])],
        },
        Panel {
            title: "Pleural pressure".into(),
            x_label: "t (s)".into(),
            y_label: "P_pl (cmH2O)".into(),
            series: vec![series("P_pl", &|i| sim.outputs[i].ppl)],
        },
    ];
    let stem = dir.join(scenario.name());
    save_panels(&stem, scenario.label(), &panels, 2, (1200, 450))?;
    println!(
        "{}: V_T {:.3} ml; wrote {}.svg and .png",
        scenario,
        sim.breaths[3].tidal_volume_ml,
        stem.display()
    );
    Ok(())
}
