//! Fit parameters to a recording (CSV with columns t [s], flow [ml/s], ppl [cmH2O]).
//!
//! `cargo run --release --example fit_recording -- recording.csv low-none gamma,k,Amus`
//! fits within t = 2 … 4 s, starting from the scenario's nominal values.

use neolung::data::{Needs, Recording};
use neolung::fit::{FitSpec, JacobianKind, fit};
use neolung::models::lung::fitting::{indices, lung_observations, model};
use neolung::models::lung::params::ParamId;
use neolung::models::lung::scenario::Scenario;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .ok_or("usage: fit_recording FILE.csv [SCENARIO] [PARAMS]")?;
    let s = Scenario::from_name(&args.next().unwrap_or_else(|| "low-none".into()))?;
    let fitted = args
        .next()
        .unwrap_or_else(|| "gamma,k,Rum,Rumult,Amus,dw".into())
        .split(',')
        .map(ParamId::from_name)
        .collect::<Result<Vec<_>, _>>()?;
    let m = model(s, &s.params())?;
    let needs = Needs {
        samples: fitted.len(),
        span: m.breath_period(),
    };
    let rec = Recording::read(std::path::Path::new(&path))?.window(&path, (2.0, 4.0), needs)?;
    let (m, observed) = lung_observations(m, &rec, &path)?;
    let mut spec = FitSpec::new(&m, &indices(&fitted), JacobianKind::Ad);
    spec.truth_known = false;
    let r = fit(&m, &spec, &observed.observations)?;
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
