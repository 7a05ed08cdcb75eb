//! Exact (dual-number) against finite-difference sensitivity of one parameter.
//!
//! `cargo run --release --example ad_vs_fd -- low-none k` prints the relative column error of
//! forward and central differences at several steps against the exact column.

use neolung::lung::scenario::Scenario;
use neolung::lung::simulation::SimConfig;
use neolung::sens::fd::{Coordinates, FdOptions, Scheme};
use neolung::sens::{SensParam, ad, fd};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let s = Scenario::from_name(&args.next().unwrap_or_else(|| "low-none".into()))?;
    let p = SensParam::parse(&args.next().unwrap_or_else(|| "k".into()))?;
    let cfg = SimConfig::default();
    let exact = ad::sensitivities(s, &s.params(), &[p], &cfg)?;
    let a = exact.scaled_matrix()?;
    println!("{s}, {p}: composite sensitivity {:.6}", a.column(0).norm());
    for scheme in [Scheme::Forward, Scheme::Central] {
        for e in 2..=8 {
            let h = 10f64.powi(-e);
            let o = FdOptions {
                scheme,
                coordinates: Coordinates::Log,
                step: Some(h),
            };
            let f = fd::sensitivities(s, &s.params(), &[p], &cfg, &o)?;
            let b = f.scaled_matrix_with(exact.output_scales())?;
            let err = (b.column(0) - a.column(0)).norm() / a.column(0).norm();
            println!("  {scheme:?} h = 1e-{e}: relative column error {err:.2e}");
        }
    }
    Ok(())
}
