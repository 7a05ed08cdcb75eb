//! Fit parameters to a recording (CSV with columns t [s], flow [ml/s] and any of ppl [cmH2O],
//! volume [ml above FRC]) through the one fit every model has.
//!
//! `cargo run --release --example fit_recording -- recording.csv low-none gamma,k,Amus`
//! fits within the model's window (t = 2 … 4 s for the lung), starting from the scenario's
//! values.

use neolung::data::Recording;
use neolung::models::catalogue::Catalogued;
use neolung::models::fitting::{FitData, fit, fitted_list};
use neolung::models::lung::LungModel;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .ok_or("usage: fit_recording FILE.csv [SCENARIO] [PARAMS]")?;
    let m = LungModel::scenario(&args.next().unwrap_or_else(|| "low-none".into()))?;
    let list = args
        .next()
        .unwrap_or_else(|| LungModel::default_fitted().join(","));
    let fitted = fitted_list::<LungModel, 4>(&list)?;
    let rec = Recording::read(std::path::Path::new(&path))?;
    let data = FitData::recorded(&m, &rec, &path, fitted.len(), None)?;
    let r = fit(&m, &fitted, &data, &Default::default())?.result;
    println!(
        "{} after {} iterations, cost {:.4e}",
        r.status.name(),
        r.iterations,
        r.cost
    );
    for p in &r.params {
        println!(
            "  {:<7} {:>10.5} (start {:.5}, bounds {:.5} … {:.5})",
            p.name, p.estimate, p.start, p.lower, p.upper
        );
    }
    Ok(())
}
