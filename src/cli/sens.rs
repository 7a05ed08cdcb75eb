//! `neolung sensitivity` and `neolung identify`, one pipeline for every model.
// Printing indexes per-parameter vectors of one analysis by the parameter positions of that
// same analysis; no index comes from user input.
#![allow(clippy::indexing_slicing)]

use super::common::{ConfigArg, Ctx, Tolerances, on_off};
use anyhow::{Context, Result, bail};
use clap::ArgMatches;
use neolung::fsutil::write_atomic;
use neolung::ident::subsets::{self, SUBSPACE_EXHAUSTIVE, Subsets};
use neolung::models::analysis::{self, ANALYSIS_STEP, Analysed, Identified};
use neolung::models::catalogue::Catalogued;
use neolung::models::table::ScenarioDef;
use neolung::report::json::{SubsetMethods, names};
use neolung::sens::Method;
use neolung::sens::fd::{Coordinates, FdOptions, Scheme};
use serde_json::Value;
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub(super) struct SensitivityArgs {
    /// The model: `lung` (the seed paper's, default), `foster` (treated/deficient lung under
    /// CPAP) or `taa` (thoraco-abdominal asynchrony); see `neolung scenarios --model NAME`.
    #[arg(long, default_value = "lung")]
    pub(super) model: String,
    /// Scenario name, a comma-separated list or `all`.
    #[arg(long)]
    pub(super) scenario: Option<String>,
    /// Observe every recordable signal, the volume relative to FRC among them: Ŝ gains its
    /// rows (output `volume`; taa's `Vrc` and `Vab` are observed already).
    #[arg(long)]
    pub(super) volume: bool,
    /// `ad` (exact, dual numbers), `fd` (the paper's forward differences) or `central`.
    #[arg(long, default_value = "ad")]
    pub(super) method: String,
    /// `all` (the analysed parameters: the lung's 20 in the paper's order) or a comma-separated
    /// list (the lung's may include Pel0).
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
    /// Write DIR/<scenario>/sensitivity.csv (Ŝ: a row per output and time of the window).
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
    /// The scenarios: `all` (the default) or a comma-separated list.
    #[arg(long, default_value = "all")]
    pub(super) scenario: String,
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
    let fd = |scheme| Method::Fd(FdOptions::new(scheme, coordinates, step));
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

/// Ŝ as CSV: `t,output,<param>...`, a block of rows per output (the lung's 200 V̇ rows, then
/// 200 P_pl rows, then 200 volume rows with `--volume`).
fn matrix_csv(r: &Analysed, window: (f64, f64)) -> String {
    let t: Vec<f64> = r.sens.window(window).iter().map(|&i| r.sens.t[i]).collect();
    super::output::sensitivity_csv(
        &t,
        ANALYSIS_STEP,
        &r.sens.outputs,
        &r.sens.params,
        &r.matrix,
    )
}

pub(super) fn cmd_sensitivity(a: SensitivityArgs, given: Option<&ArgMatches>) -> Result<()> {
    let uses = ["scenario", "initial_pel", "[params]", "[solver]"];
    let ctx = Ctx::any(given, &a.config, "sensitivity", &uses)?;
    neolung::for_model!(ctx.model(&a.model)?, M, N => sensitivity_with::<M, N>(&a, &ctx),
        other => bail!("unknown --model '{other}': lung, foster or taa"))
}

/// One scenario's model as the command line and the configuration file give it.
fn model_of<M: Catalogued<N>, const N: usize>(
    ctx: &Ctx<'_>,
    s: &ScenarioDef,
    a: &SensitivityArgs,
) -> Result<M> {
    let initial = ctx.initial_value(&a.initial_pel)?;
    let model: M = ctx.condition::<M, N>(s, &a.set, initial.as_ref())?;
    Ok(if a.volume { model.recording() } else { model })
}

fn sensitivity_with<M: Catalogued<N>, const N: usize>(
    a: &SensitivityArgs,
    ctx: &Ctx<'_>,
) -> Result<()> {
    let list = ctx.scenario(a.scenario.as_deref())?;
    let scenarios = M::table().scenario_list(&list)?;
    let method = parse_method(&a.method, a.fd_step, &a.fd_coordinates)?;
    let wrt = M::sensitivity_params(&a.params)?;
    let mut opts = ctx.solver(&a.tol)?;
    opts.sens_error_control = on_off(&a.sens_error_control, "--sens-error-control")?;
    if let Some(dir) = &a.out {
        let paths: Vec<_> = (scenarios.iter())
            .map(|s| dir.join(s.name).join("sensitivity.csv"))
            .collect();
        super::files::refuse_existing(paths.iter().map(|p| p.as_path()), a.force)?;
    }
    let mut out = Vec::new();
    for &s in &scenarios {
        let model: M = model_of(ctx, s, a)?;
        let r = analysis::analyse(&model, &wrt, &method, &opts).context(s.name)?;
        if let Some(dir) = &a.out {
            let d = dir.join(s.name);
            std::fs::create_dir_all(&d)
                .with_context(|| format!("cannot create {}", d.display()))?;
            let p = d.join("sensitivity.csv");
            write_atomic(&p, matrix_csv(&r, model.window()).as_bytes())
                .with_context(|| format!("cannot write {}", p.display()))?;
        }
        out.push((s, model.window(), r));
    }
    if a.json {
        let v: Vec<Value> = (out.iter())
            .map(|(s, w, r)| neolung::report::json::sensitivity(M::NAME, s.name, &method, r, *w))
            .collect();
        // One object for one named scenario, an array for `all` or a list.
        let v = match (v.len(), list.trim().eq_ignore_ascii_case("all")) {
            (1, false) => v.into_iter().next().unwrap_or(Value::Null),
            _ => Value::Array(v),
        };
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        for (s, _, r) in &out {
            print!("{}", ranking_text(s.name, &method, r));
        }
    }
    Ok(())
}

/// One scenario's ranking: composite sensitivity, rank and membership of the SVD/QR subset.
fn ranking_text(scenario: &str, method: &Method, r: &Analysed) -> String {
    let (an, params) = (&r.analysis, &r.sens.params);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{scenario} ({}): {} parameters, numerical rank {}, {:.3} s, {} steps",
        method.name(),
        params.len(),
        an.numerical_rank,
        r.sens.wall_seconds,
        r.sens.stats.steps
    );
    let w = params.iter().map(String::len).max().unwrap_or(0).max(8);
    let _ = writeln!(
        s,
        "  {:<w$} {:>12} {:>5} {:>7}",
        "param", "composite", "rank", "subset"
    );
    let mut order: Vec<usize> = (0..params.len()).collect();
    order.sort_by_key(|&j| an.rank[j]);
    for j in order {
        let chosen = if an.subset.contains(&j) { "X" } else { "" };
        let _ = writeln!(
            s,
            "  {:<w$} {:>12.4e} {:>5} {:>7}",
            params[j], an.composite[j], an.rank[j], chosen
        );
    }
    s
}

pub(super) fn cmd_identify(a: IdentifyArgs, given: Option<&ArgMatches>) -> Result<()> {
    // The scenarios at their table values: only the model and the tolerances of a file apply.
    let ctx = Ctx::any(given, &a.config, "identify", &["[solver]"])?;
    neolung::for_model!(ctx.model(&a.model)?, M, N => identify_with::<M, N>(&a, &ctx),
        other => bail!("unknown --model '{other}': lung, foster or taa"))
}

fn identify_with<M: Catalogued<N>, const N: usize>(a: &IdentifyArgs, ctx: &Ctx<'_>) -> Result<()> {
    let method = parse_method(&a.method, None, "log")?;
    let opts = ctx.solver(&a.tol)?;
    let methods = SubsetMethods::parse(a.subset.as_deref().unwrap_or(""))
        .map_err(|e| anyhow::anyhow!("--subset {e}"))?;
    let scenarios = M::table().scenario_list(&a.scenario)?;
    let pb = super::common::progress(scenarios.len() as u64, "scenarios");
    let r = analysis::identify::<M, N>(&scenarios, &method, &opts, &|| pb.inc(1))?;
    pb.finish_and_clear();
    let subsets = match methods.any() {
        true => every_subset(&r, a.correlation_threshold)?,
        false => Vec::new(),
    };
    if a.json {
        let v = neolung::report::json::identify(M::NAME, &method, &r, &subsets, methods);
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    // The seed lung's ranks beside the paper's (its Table sens_rank and subsets).
    let paper = M::NAME == "lung";
    print!("{}", ranks_table(M::NAME, &method, &r, paper));
    print!("{}", summary_text(&r, &subsets, methods));
    if paper {
        let published = neolung::models::lung::params::MU_EST.map(|p| p.name());
        println!("mu_est (paper):          {}", published.join(" "));
    }
    Ok(())
}

/// The correlation and subspace subsets of every scenario, in parallel.
fn every_subset(r: &Identified, threshold: f64) -> Result<Vec<Subsets>> {
    use rayon::prelude::*;
    (r.scenarios.par_iter())
        .map(|(s, a)| {
            subsets::all(&a.matrix, &a.analysis, threshold, SUBSPACE_EXHAUSTIVE).context(s.name)
        })
        .collect()
}

/// The numerical ranks, the average composite sensitivities with their gaps, each scenario's
/// subsets by the methods asked for, and μ_est.
fn summary_text(r: &Identified, subsets: &[Subsets], methods: SubsetMethods) -> String {
    let (params, c) = (&r.params, &r.combined);
    let mut out = String::from("numerical rank:");
    for (s, a) in &r.scenarios {
        let _ = write!(out, " {}={}", s.name, a.analysis.numerical_rank);
    }
    out.push_str("\naverage composite sensitivity, decreasing:");
    for (pos, &j) in c.order.iter().enumerate() {
        if c.gaps.contains(&pos) {
            out.push_str(" |");
        }
        let _ = write!(out, " {} {:.3}", params[j], c.average_composite[j]);
    }
    out.push('\n');
    for (s, (def, _)) in subsets.iter().zip(&r.scenarios) {
        let _ = writeln!(out, "{}:", def.name);
        let _ = writeln!(out, "  svdqr:       {}", names(params, &s.svdqr).join(" "));
        if methods.correlation {
            let _ = writeln!(
                out,
                "  correlation: {} (max |r| {:.3}; dropped {})",
                names(params, &s.correlation.subset).join(" "),
                s.correlation.max_correlation,
                s.correlation.dropped.len()
            );
        }
        if methods.subspace {
            let _ = writeln!(
                out,
                "  subspace:    {} (largest angle {:.1}°, {:?}, {} subsets)",
                names(params, &s.subspace.subset).join(" "),
                s.subspace.largest_angle_degrees,
                s.subspace.search,
                s.subspace.evaluated
            );
        }
    }
    let _ = writeln!(
        out,
        "mu_est (automated rule): {}",
        names(params, &c.estimated).join(" ")
    );
    out
}

/// The paper's rank of `param` in `scenario` (the lung's), `-` where it has none.
fn paper_rank(param: &str, scenario: &str) -> String {
    use neolung::models::lung::{params::ParamId, scenario::Scenario};
    let p = ParamId::from_name(param).ok();
    let col = (Scenario::from_name(scenario).ok())
        .and_then(|s| Scenario::ALL.iter().position(|&t| t == s));
    (p.zip(col))
        .and_then(|(p, col)| neolung::report::paper::sens_rank(p, col))
        .map_or("-".into(), |v| v.to_string())
}

/// The paper's average rank of `param` and the number of its scenarios that chose it.
fn paper_average(param: &str) -> (String, usize) {
    use neolung::report::paper;
    let Ok(p) = neolung::models::lung::params::ParamId::from_name(param) else {
        return ("-".into(), 0);
    };
    let average = paper::average_rank(p).map_or("-".into(), |v| format!("{v:.1}"));
    let chosen = (0..6)
        .filter(|&c| paper::chosen(p, c) == Some(true))
        .count();
    (average, chosen)
}

/// Each parameter's rank per scenario (`*`: chosen by SVD/QR there), average rank and times
/// chosen; with `paper`, each beside the seed paper's (`neolung/paper`).
fn ranks_table(model: &str, method: &Method, r: &Identified, paper: bool) -> String {
    let (params, c) = (&r.params, &r.combined);
    let pw = params.iter().map(|p| p.len() + 1).max().unwrap_or(0).max(8);
    let sw = (r.scenarios.iter())
        .map(|(s, _)| s.name.len())
        .max()
        .unwrap_or(0)
        .max(11);
    let mut out = match paper {
        true => format!(
            "Table sens_rank ({}; neolung/paper per scenario)\n",
            method.name()
        ),
        false => format!("sens_rank of {model} ({}) per scenario\n", method.name()),
    };
    let _ = write!(out, "{:<pw$}", "param");
    for (s, _) in &r.scenarios {
        let _ = write!(out, " {:>sw$}", s.name);
    }
    let _ = writeln!(out, " {:>11} {:>8}", "avg rank", "chosen");
    for (j, p) in params.iter().enumerate() {
        let _ = write!(out, "{p:<pw$}");
        for (s, a) in &r.scenarios {
            let mark = if a.analysis.subset.contains(&j) {
                "*"
            } else {
                " "
            };
            let rank = a.analysis.rank[j];
            let cell = match paper {
                true => format!("{rank}/{}", paper_rank(p, s.name)),
                false => rank.to_string(),
            };
            let _ = write!(out, " {cell:>w$}{mark}", w = sw - 1);
        }
        let (average, chosen) = (c.average_rank[j], c.chosen_count[j]);
        let (average, chosen) = match paper {
            true => {
                let (pa, pc) = paper_average(p);
                (format!("{average:.1}/{pa}"), format!("{chosen}/{pc}"))
            }
            false => (format!("{average:.1}"), chosen.to_string()),
        };
        let _ = writeln!(out, " {average:>11} {chosen:>8}");
    }
    out.push_str("(* = chosen by subset selection in that scenario)\n");
    out
}
