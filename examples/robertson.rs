//! SUNDIALS' Robertson kinetics sensitivity example (`cvsRoberts_FSA_dns`) through the generic
//! model interface: p = (0.04, 1e4, 3e7), y(0) = (1, 0, 0), outputs at t = 0.4·10^k for
//! k = 0…11, unscaled sensitivities ∂y/∂p_j.
//!
//! ```sh
//! cargo run --release --example robertson -- [--rtol R] [--json]
//! ```
//!
//! Absolute tolerances are the example's (1e-8, 1e-14, 1e-6), scaled by R/1e-4.

use neolung::model::{ModelError, ParametricModel, fixed_length};
use neolung::ode::{Options, RhsError, Side};
use neolung::scalar::Scalar;
use neolung::sens::ad;
use serde_json::json;
use std::io::Write;
use std::time::Instant;

/// y1' = −p1 y1 + p2 y2 y3, y2' = p1 y1 − p2 y2 y3 − p3 y2², y3' = p3 y2².
struct Robertson;

impl ParametricModel<3> for Robertson {
    type Constants<D: Scalar> = [D; 3];
    fn parameter_names(&self) -> Vec<String> {
        vec!["p1".into(), "p2".into(), "p3".into()]
    }
    fn parameter_values(&self) -> Vec<f64> {
        vec![0.04, 1e4, 3e7]
    }
    fn constants<D: Scalar>(&self, p: &[D]) -> Result<[D; 3], ModelError> {
        fixed_length(p)
    }
    fn map_constants<D: Scalar, E: Scalar>(c: &[D; 3], f: impl Fn(D) -> E) -> [E; 3] {
        c.map(f)
    }
    fn initial_state<D: Scalar>(&self, _: &[D; 3]) -> [D; 3] {
        [D::from(1.0), D::from(0.0), D::from(0.0)]
    }
    fn rhs<D: Scalar>(&self, p: &[D; 3], _: f64, y: &[D; 3], _: Side) -> Result<[D; 3], RhsError> {
        let [p1, p2, p3] = *p;
        let (a, b, c) = (p1 * y[0], p2 * y[1] * y[2], p3 * y[1] * y[1]);
        Ok([b - a, a - b - c, c])
    }
    fn observable_names(&self) -> Vec<String> {
        vec!["y1".into(), "y2".into(), "y3".into()]
    }
    fn observables<D: Scalar>(&self, _: &[D; 3], _: f64, y: &[D; 3]) -> Result<Vec<D>, ModelError> {
        Ok(y.to_vec())
    }
}

/// The example's tolerances at relative tolerance `rtol`.
pub fn options(rtol: f64) -> Options {
    let scale = rtol / 1e-4;
    let mut o = Options::default();
    o.rtol = rtol;
    o.atol_components = Some(vec![1e-8 * scale, 1e-14 * scale, 1e-6 * scale]);
    o
}

/// The output times t = 0.4·10^k, k = 0…11.
pub fn times() -> Vec<f64> {
    (0..12).map(|k| 0.4 * 10f64.powi(k)).collect()
}

/// At each output time: y and the unscaled sensitivities `s[j][k] = ∂y_k/∂p_j`.
pub struct Point {
    pub t: f64,
    pub y: [f64; 3],
    pub s: [[f64; 3]; 3],
}

/// Solves with exact sensitivities at `rtol`; the points, the accepted steps and the wall time.
pub fn run(rtol: f64) -> Result<(Vec<Point>, usize, f64), neolung::sens::SensError> {
    let start = Instant::now();
    let sens = ad::sensitivities(&Robertson, &[0, 1, 2], &times(), &options(rtol))?;
    let wall = start.elapsed().as_secs_f64();
    let p = Robertson.parameter_values();
    // The engine's columns are μ ∂y/∂μ; the example reports ∂y/∂p.
    let points = (0..sens.t.len())
        .map(|i| Point {
            t: sens.t[i],
            y: std::array::from_fn(|k| sens.y[k][i]),
            s: std::array::from_fn(|j| std::array::from_fn(|k| sens.d[k][i][j] / p[j])),
        })
        .collect();
    Ok((points, sens.stats.steps, wall))
}

#[allow(dead_code)] // the test includes this file for `run`, not for `main`
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (mut rtol, mut as_json) = (1e-4, false);
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--rtol" => rtol = args.next().ok_or("--rtol needs a value")?.parse()?,
            "--json" => as_json = true,
            other => return Err(format!("unknown argument '{other}' (--rtol R, --json)").into()),
        }
    }
    let (points, steps, wall) = run(rtol)?;
    let out = if as_json {
        let points: Vec<_> = (points.iter())
            .map(|p| json!({"t": p.t, "y": p.y, "s": p.s}))
            .collect();
        let v = json!({"rtol": rtol, "points": points, "steps": steps, "wall_seconds": wall});
        serde_json::to_string_pretty(&v)? + "\n"
    } else {
        let mut out = format!("Robertson kinetics, rtol = {rtol:e}: {steps} steps, {wall:.4} s\n");
        let f = |v: &[f64; 3]| v.iter().map(|x| format!("{x:13.4e}")).collect::<String>();
        for p in &points {
            out += &format!("t = {:8.2e}  y  {}\n", p.t, f(&p.y));
            for (j, s) in p.s.iter().enumerate() {
                out += &format!("             s{} {}\n", j + 1, f(s));
            }
        }
        out
    };
    // A closed pipe (`| head`) ends the output quietly; any other write error is reported.
    match std::io::stdout().write_all(out.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
        _ => Ok(()),
    }
}
