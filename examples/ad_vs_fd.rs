//! Exact (dual-number) against finite-difference sensitivity of one parameter.
//!
//! `cargo run --release --example ad_vs_fd -- low-none k` prints the relative column error of
//! forward and central differences at several steps against the exact column.

use neolung::models::analysis::sensitivities;
use neolung::models::catalogue::Catalogued;
use neolung::models::lung::{ANALYSIS_WINDOW, LungModel, SensParam};
use neolung::ode::Options;
use neolung::sens::Method;
use neolung::sens::fd::{Coordinates, FdOptions, Scheme};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let s = args.next().unwrap_or_else(|| "low-none".into());
    let p = SensParam::parse(&args.next().unwrap_or_else(|| "k".into()))?;
    // The scenario from its published P_el(0), differentiated on the grid to the window's end.
    let model = LungModel::scenario(&s)?;
    let (wrt, opts) = (SensParam::indices(&[p]), Options::default());
    let exact = sensitivities(&model, &wrt, &Method::Ad, &opts)?;
    let a = exact.scaled_matrix(ANALYSIS_WINDOW)?;
    println!("{s}, {p}: composite sensitivity {:.6}", a.column(0).norm());
    for scheme in [Scheme::Forward, Scheme::Central] {
        for e in 2..=8 {
            let h = 10f64.powi(-e);
            let o = FdOptions::new(scheme, Coordinates::Log, Some(h));
            let f = sensitivities(&model, &wrt, &Method::Fd(o), &opts)?;
            let b = f.scaled_matrix_with(ANALYSIS_WINDOW, &exact.output_scales(ANALYSIS_WINDOW))?;
            let err = (b.column(0) - a.column(0)).norm() / a.column(0).norm();
            println!("  {scheme:?} h = 1e-{e}: relative column error {err:.2e}");
        }
    }
    Ok(())
}
