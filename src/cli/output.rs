//! Output layouts every model shares: the scaled sensitivity matrix as CSV, times printed as
//! their grid has them, and the lung's series rows (`simulate --csv`, with or without breathing).

use nalgebra::DMatrix;
use neolung::models::lung::model::Algebraic;
use neolung::models::lung::scenario::Scenario;
use std::fmt::Write as _;

/// `t` with the decimals of the grid step `dt` (0.01 s: two), so a time computed as 201 × 0.01
/// prints `2.01`, not `2.0100000000000002`. A step of no short decimal form (1/3 s) gets 12.
pub(crate) fn grid_time(t: f64, dt: f64) -> String {
    let decimals = (0..=12usize)
        .find(|&d| {
            let scaled = dt * 10f64.powi(d as i32);
            scaled >= 0.5 && (scaled - scaled.round()).abs() <= 1e-6
        })
        .unwrap_or(12);
    format!("{t:.decimals$}")
}

/// The scaled sensitivity matrix Ŝ as CSV: `t,output,<params…>`, one row per (output, time),
/// the rows of each output together, values in shortest round-trip scientific notation.
pub(super) fn sensitivity_csv(
    t: &[f64],
    dt: f64,
    outputs: &[String],
    params: &[String],
    matrix: &DMatrix<f64>,
) -> String {
    let mut s = format!("t,output,{}\n", params.join(","));
    let m = t.len().max(1);
    for row in 0..matrix.nrows() {
        let name = outputs.get(row / m).map_or("?", String::as_str);
        let time = t.get(row % m).map_or("NaN".into(), |&t| grid_time(t, dt));
        let vals: Vec<String> = (0..matrix.ncols())
            .map(|j| format!("{:e}", matrix[(row, j)]))
            .collect();
        let _ = writeln!(s, "{time},{name},{}", vals.join(","));
    }
    s
}

/// The header of [`series_row`]'s rows.
pub(super) const SERIES_HEADER: &str =
    "scenario,t,Vdot,Vc,Pel,Pve,Ppl,Pmus,VA,Vcw,PA,Pldyn,Pcw,Pc,volume\n";

/// One row of a simulation's CSV: states, algebraic outputs and the volume relative to `frc`.
pub(super) fn series_row(
    s: &mut String,
    scenario: Scenario,
    t: &str,
    y: &[f64; 4],
    o: &Algebraic<f64>,
    frc: f64,
) {
    let [vdot, vc, pel, pve] = *y;
    let _ = writeln!(
        s,
        "{scenario},{t},{vdot},{vc},{pel},{pve},{},{},{},{},{},{},{},{},{}",
        o.ppl,
        o.pmus,
        o.va,
        o.vcw,
        o.pa,
        o.pldyn,
        o.pcw,
        o.pc,
        o.va - frc
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_times_print_with_the_steps_decimals() {
        assert_eq!(grid_time(201.0 * 0.01, 0.01), "2.01");
        assert_eq!(grid_time(2.0, 0.01), "2.00");
        assert_eq!(grid_time(0.3 * 3.0, 0.1), "0.9");
        assert_eq!(grid_time(5.0, 1.0), "5");
        assert_eq!(grid_time(0.0125, 0.0025), "0.0125");
        assert_eq!(grid_time(2.0, 0.009_999_999_8), "2.00");
        assert_eq!(grid_time(1.0 / 3.0, 1.0 / 3.0), "0.333333333333");
    }
}
