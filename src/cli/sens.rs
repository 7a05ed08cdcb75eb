//! `neolung sensitivity` and `neolung identify`.
// Printing indexes per-parameter vectors of one analysis by the parameter positions of that
// same analysis; no index comes from user input.
#![allow(clippy::indexing_slicing)]

use super::common::{ConfigArg, Ctx, Tolerances, stats_json};
use anyhow::{Context, Result, bail};
use clap::ArgMatches;
use neolung::fsutil::write_atomic;
use neolung::models::lung::identify::{self as pipeline, ScenarioResult};
use neolung::models::lung::params::MU_INC;
use neolung::models::lung::scenario::Scenario;
use neolung::models::lung::simulation::SimConfig;
use neolung::models::lung::{ANALYSIS_WINDOW, SensParam};
use neolung::report::json::{SubsetMethods, by_name, names};
use neolung::report::paper;
use neolung::sens::Method;
use neolung::sens::fd::{Coordinates, FdOptions, Scheme};
use serde_json::{Value, json};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub(super) struct SensitivityArgs {
    /// The model: `lung` (the seed paper's, default), `foster` (treated/deficient lung under
    /// CPAP) or `taa` (thoraco-abdominal asynchrony); see `neolung scenarios --model NAME`.
    #[arg(long, default_value = "lung")]
    pub(super) model: String,
    /// Scenario name or `all`.
    #[arg(long)]
    pub(super) scenario: Option<String>,
    /// Observe the volume relative to FRC too: Ŝ gains its 200 rows (output `volume`).
    #[arg(long)]
    pub(super) volume: bool,
    /// `ad` (exact, dual numbers), `fd` (the paper's forward differences) or `central`.
    #[arg(long, default_value = "ad")]
    pub(super) method: String,
    /// `all` (the 20 analysed parameters) or a comma-separated list (may include Pel0).
    #[arg(long, default_value = "all")]
    pub(super) params: String,
    /// A fixed finite-difference step (in the step coordinates) instead of the paper's rule.
    #[arg(long)]
    pub(super) fd_step: Option<f64>,
    /// Finite-difference step coordinates: `log` (the paper's) or `relative`.
    #[arg(long, default_value = "log")]
    pub(super) fd_coordinates: String,
    /// Override a parameter: NAME=VALUE (repeatable).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub(super) set: Vec<String>,
    #[command(flatten)]
    pub(super) tol: Tolerances,
    /// Sensitivities in the integrator's error norm: `on` (default) or `off`.
    #[arg(long, default_value = "on")]
    pub(super) sens_error_control: String,
    /// Initial P_el: `published`, `frc` or a value in cmH2O (foster and taa: `frc`, their
    /// static balance and default, or a value).
    #[arg(long, default_value = "published")]
    pub(super) initial_pel: String,
    /// Write DIR/<scenario>/sensitivity.csv (Ŝ, 400 rows).
    #[arg(long)]
    pub(super) out: Option<PathBuf>,
    /// Overwrite existing output files.
    #[arg(long)]
    pub(super) force: bool,
    /// Print JSON.
    #[arg(long)]
    pub(super) json: bool,
    #[command(flatten)]
    pub(super) config: ConfigArg,
}

#[derive(clap::Args, Debug)]
pub(super) struct IdentifyArgs {
    /// The model: `lung` (the seed paper's, default), `foster` (treated/deficient lung under
    /// CPAP) or `taa` (thoraco-abdominal asynchrony); see `neolung scenarios --model NAME`.
    #[arg(long, default_value = "lung")]
    pub(super) model: String,
    /// `ad` or `fd` (the paper's forward differences) or `central`.
    #[arg(long, default_value = "ad")]
    pub(super) method: String,
    /// Subset methods beside the paper's SVD/QR: `correlation`, `subspace`, a list, or `all`.
    #[arg(long)]
    pub(super) subset: Option<String>,
    /// |r| above which the correlation method breaks a pair.
    #[arg(long, default_value_t = 0.95)]
    pub(super) correlation_threshold: f64,
    #[command(flatten)]
    pub(super) tol: Tolerances,
    /// Print JSON.
    #[arg(long)]
    pub(super) json: bool,
    #[command(flatten)]
    pub(super) config: ConfigArg,
}

pub(super) fn parse_method(method: &str, step: Option<f64>, coordinates: &str) -> Result<Method> {
    let coordinates = match coordinates.trim().to_ascii_lowercase().as_str() {
        "log" => Coordinates::Log,
        "relative" => Coordinates::Relative,
        other => bail!("--fd-coordinates '{other}' must be 'log' or 'relative'"),
    };
    if let Some(h) = step
        && !(h.is_finite() && h > 0.0 && h < 1.0)
    {
        bail!("--fd-step {h} must lie in (0, 1)");
    }
    let fd = |scheme| {
        Method::Fd(FdOptions {
            scheme,
            coordinates,
            step,
        })
    };
    Ok(match method.trim().to_ascii_lowercase().as_str() {
        "ad" => {
            if step.is_some() {
                bail!("--fd-step applies to --method fd or central, not ad");
            }
            Method::Ad
        }
        "fd" | "forward" => fd(Scheme::Forward),
        "central" => fd(Scheme::Central),
        other => bail!("--method '{other}' must be 'ad', 'fd' or 'central'"),
    })
}

/// The CSV of Ŝ: `t,output,<param>...`, 200 V̇ rows then 200 P_pl rows (then 200 volume rows
/// with `--volume`).
fn matrix_csv(r: &ScenarioResult, dt: f64) -> String {
    let w = r.sens.window(ANALYSIS_WINDOW);
    let t: Vec<f64> = w.iter().map(|&i| r.sens.t[i]).collect();
    let params: Vec<String> = r.sens.params.iter().map(|p| p.to_string()).collect();
    super::output::sensitivity_csv(&t, dt, &r.sens.outputs, &params, &r.matrix)
}

pub(super) fn cmd_sensitivity(a: SensitivityArgs, given: Option<&ArgMatches>) -> Result<()> {
    let uses = ["scenario", "initial_pel", "[params]", "[solver]"];
    let ctx = Ctx::new(given, &a.config, "sensitivity", &uses)?;
    let scenario = ctx.scenario(a.scenario.as_deref())?;
    let scenarios = Scenario::parse_list(&scenario)?;
    let method = parse_method(&a.method, a.fd_step, &a.fd_coordinates)?;
    let wrt = SensParam::parse_list(&a.params)?;
    let mut solver = ctx.solver(&a.tol)?;
    solver.sens_error_control = match a.sens_error_control.trim().to_ascii_lowercase().as_str() {
        "on" => true,
        "off" => false,
        other => bail!("--sens-error-control '{other}' must be 'on' or 'off'"),
    };
    let cfg = SimConfig {
        initial_pel: ctx.initial_pel(&a.initial_pel)?,
        solver,
        volume: a.volume,
        ..SimConfig::default()
    };
    if let Some(dir) = &a.out {
        let paths: Vec<_> = (scenarios.iter())
            .map(|s| dir.join(s.name()).join("sensitivity.csv"))
            .collect();
        super::files::refuse_existing(paths.iter().map(|p| p.as_path()), a.force)?;
    }
    let mut out = Vec::new();
    for &s in &scenarios {
        let params = ctx.params(s, &a.set)?;
        let r = pipeline::scenario(s, &params, &wrt, &cfg, method)?;
        if let Some(dir) = &a.out {
            let d = dir.join(s.name());
            std::fs::create_dir_all(&d)
                .with_context(|| format!("cannot create {}", d.display()))?;
            let p = d.join("sensitivity.csv");
            write_atomic(&p, matrix_csv(&r, cfg.dt_out).as_bytes())
                .with_context(|| format!("cannot write {}", p.display()))?;
        }
        out.push(r);
    }
    if a.json {
        let v: Vec<Value> = out
            .iter()
            .map(|r| {
                let an = &r.analysis;
                let mut solver = stats_json(&r.sens.stats);
                super::common::set(&mut solver, "wall_seconds", json!(r.sens.wall_seconds));
                json!({
                    "scenario": r.scenario.name(),
                    "method": method.name(),
                    "params": names(&r.sens.params, &(0..r.sens.params.len()).collect::<Vec<_>>()),
                    "composite": by_name(&r.sens.params, |j| json!(an.composite[j])),
                    "rank": by_name(&r.sens.params, |j| json!(an.rank[j])),
                    "singular_values": an.singular_values,
                    "numerical_rank": an.numerical_rank,
                    "subset": names(&r.sens.params, &an.subset),
                    "solver": solver,
                })
            })
            .collect();
        let v = if scenario.trim().eq_ignore_ascii_case("all") {
            Value::Array(v)
        } else {
            v.into_iter().next().unwrap_or(Value::Null)
        };
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        for r in &out {
            let an = &r.analysis;
            println!(
                "{} ({}): {} parameters, numerical rank {}, {:.3} s, {} steps",
                r.scenario.name(),
                method.name(),
                r.sens.params.len(),
                an.numerical_rank,
                r.sens.wall_seconds,
                r.sens.stats.steps
            );
            println!(
                "  {:<8} {:>12} {:>5} {:>7}",
                "param", "composite", "rank", "subset"
            );
            let mut order: Vec<usize> = (0..r.sens.params.len()).collect();
            order.sort_by_key(|&j| an.rank[j]);
            for j in order {
                println!(
                    "  {:<8} {:>12.4e} {:>5} {:>7}",
                    r.sens.params[j].to_string(),
                    an.composite[j],
                    an.rank[j],
                    if an.subset.contains(&j) { "X" } else { "" }
                );
            }
        }
    }
    Ok(())
}

pub(super) fn cmd_identify(a: IdentifyArgs, given: Option<&ArgMatches>) -> Result<()> {
    // The paper's six scenarios at their table values: only the tolerances of a file apply.
    let ctx = Ctx::new(given, &a.config, "identify", &["[solver]"])?;
    let method = parse_method(&a.method, None, "log")?;
    let cfg = SimConfig {
        solver: ctx.solver(&a.tol)?,
        ..SimConfig::default()
    };
    let methods = SubsetMethods::parse(a.subset.as_deref().unwrap_or(""))
        .map_err(|e| anyhow::anyhow!("--subset {e}"))?;
    let SubsetMethods {
        correlation,
        subspace,
    } = methods;
    let (results, c) = pipeline::all_scenarios(&cfg, method)?;
    let params: Vec<SensParam> = MU_INC.map(SensParam::Param).to_vec();
    let mu_est = names(&params, &c.estimated);
    let subsets = if correlation || subspace {
        use rayon::prelude::*;
        results
            .par_iter()
            .map(|r| pipeline::subsets(r, a.correlation_threshold, pipeline::SUBSPACE_EXHAUSTIVE))
            .collect::<Result<Vec<_>, _>>()?
    } else {
        Vec::new()
    };
    if a.json {
        let v = neolung::report::json::identify(method, &results, &c, &subsets, methods);
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!(
        "Table sens_rank ({}; neolung/paper per scenario)",
        method.name()
    );
    print!("{:<8}", "param");
    for s in Scenario::ALL {
        print!(" {:>11}", s.name());
    }
    println!(" {:>11} {:>8}", "avg rank", "chosen");
    for (j, p) in MU_INC.iter().enumerate() {
        print!("{:<8}", p.name());
        for (col, r) in results.iter().enumerate() {
            let pr = paper::sens_rank(*p, col).map_or("-".into(), |v| v.to_string());
            let mark = if r.analysis.subset.contains(&j) {
                "*"
            } else {
                " "
            };
            print!(" {:>10}{mark}", format!("{}/{pr}", r.analysis.rank[j]));
        }
        let pa = paper::average_rank(*p).map_or("-".into(), |v| format!("{v:.1}"));
        let pc = (0..6)
            .filter(|&col| paper::chosen(*p, col) == Some(true))
            .count();
        println!(
            " {:>11} {:>8}",
            format!("{:.1}/{pa}", c.average_rank[j]),
            format!("{}/{pc}", c.chosen_count[j])
        );
    }
    println!("(* = chosen by subset selection in that scenario)");
    print!("numerical rank:");
    for r in &results {
        print!(" {}={}", r.scenario.name(), r.analysis.numerical_rank);
    }
    println!();
    print!("average composite sensitivity, decreasing:");
    for (pos, &j) in c.order.iter().enumerate() {
        if c.gaps.contains(&pos) {
            print!(" |");
        }
        print!(" {} {:.3}", params[j], c.average_composite[j]);
    }
    println!();
    for (s, r) in subsets.iter().zip(&results) {
        println!("{}:", r.scenario.name());
        println!("  svdqr:       {}", names(&params, &s.svdqr).join(" "));
        if correlation {
            println!(
                "  correlation: {} (max |r| {:.3}; dropped {})",
                names(&params, &s.correlation.subset).join(" "),
                s.correlation.max_correlation,
                s.correlation.dropped.len()
            );
        }
        if subspace {
            println!(
                "  subspace:    {} (largest angle {:.1}°, {:?}, {} subsets)",
                names(&params, &s.subspace.subset).join(" "),
                s.subspace.largest_angle_degrees,
                s.subspace.search,
                s.subspace.evaluated
            );
        }
    }
    println!("mu_est (automated rule): {}", mu_est.join(" "));
    println!(
        "mu_est (paper):          {}",
        neolung::models::lung::params::MU_EST
            .map(|p| p.name())
            .join(" ")
    );
    Ok(())
}
