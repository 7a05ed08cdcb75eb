//! `simulate` and `scenarios --model foster|taa` for a model of the catalogue ([`Catalogued`]),
//! with the same options as the lung's where they apply (the other commands have one pipeline
//! for every model).
// Positions index the model's own table (from its names and lists) and matrices within their
// own dimensions.
#![allow(clippy::indexing_slicing)]

use super::common::{refuse_config, tolerance_options, typed};
use super::files::refuse_existing;
use super::simulate::SimulateArgs;
use anyhow::{Context, Result, bail};
use clap::ArgMatches;
use neolung::fsutil::write_atomic;
use neolung::models::breathed::Breathable;
use neolung::models::breaths::UNITS;
use neolung::models::catalogue::{Catalogued, Simulation, simulate};
use neolung::models::foster::Foster;
use neolung::models::taa::Taa;
use neolung::models::table::{Role, ScenarioDef};
use neolung::ode::Options;
use neolung::report::model_json;
use serde_json::Value;
use std::fmt::Write as _;

/// A model of the catalogue besides the lung.
#[derive(Clone, Copy, Debug)]
pub(super) enum Named {
    Foster,
    Taa,
}

/// `--model`: `None` for the lung (the commands' own path), or an error naming the models.
pub(super) fn named(model: &str) -> Result<Option<Named>> {
    match model.trim().to_ascii_lowercase().as_str() {
        "lung" => Ok(None),
        "foster" => Ok(Some(Named::Foster)),
        "taa" => Ok(Some(Named::Taa)),
        other => bail!("unknown --model '{other}': lung, foster or taa"),
    }
}

macro_rules! with_model {
    ($named:expr, $f:ident($($arg:expr),*)) => {
        match $named {
            Named::Foster => $f::<Foster, 4>($($arg),*),
            Named::Taa => $f::<Taa, 5>($($arg),*),
        }
    };
}

/// `--initial-pel` of a model that starts at its static balance: `frc` (that balance, the
/// default) or a value in cmH2O; `None` unless typed.
pub(super) fn initial_pel(
    given: Option<&ArgMatches>,
    text: &str,
    model: &str,
) -> Result<Option<f64>> {
    match text.trim() {
        _ if !typed(given, "initial_pel") => Ok(None),
        "frc" => Ok(None),
        "published" => bail!(
            "--initial-pel published: model {model} has no published P_el(0); it starts at its \
             static balance (`frc`, the default) or at a value in cmH2O"
        ),
        v => match v.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(Some(x)),
            _ => bail!("--initial-pel {v}: `frc` or a finite value in cmH2O"),
        },
    }
}

/// A scenario with `--set` assignments applied, starting at `initial_pel` (`None`: the balance).
fn instance<M: Catalogued<N>, const N: usize>(
    s: &ScenarioDef,
    assignments: &[String],
    initial_pel: Option<f64>,
) -> Result<M> {
    let values = super::common::scenario_values::<M, N>(s, None, assignments)?;
    (M::at(values).and_then(|m| m.with_initial_pel(initial_pel)))
        .with_context(|| format!("scenario {}", s.name))
}

fn one_scenario<M: Catalogued<N>, const N: usize>(
    name: Option<&str>,
) -> Result<&'static ScenarioDef> {
    let name = name.with_context(|| {
        let known: Vec<&str> = M::table().scenarios().iter().map(|s| s.name).collect();
        format!("no scenario: give --scenario NAME ({})", known.join(" "))
    })?;
    Ok(M::table().scenario(name)?)
}

// ---- the entries: each command for the other models, the lung's own options refused by name ----

/// `simulate --model foster|taa`.
pub(super) fn run_simulate(m: Named, a: &SimulateArgs, given: Option<&ArgMatches>) -> Result<()> {
    let outputs = [&a.csv, &a.recording, &a.breaths_out];
    refuse_existing(outputs.into_iter().flatten().map(|p| p.as_path()), a.force)?;
    refuse_config(given, "simulate", &a.model)?;
    let pel = initial_pel(given, &a.initial_pel, &a.model)?;
    if let Some(source) = a.breathing.as_deref() {
        if pel.is_some() {
            bail!("--initial-pel: a breathing pattern starts at the static balance");
        }
        return with_model!(
            m,
            simulate_breathing_with(a, source, &tolerance_options(&a.tol)?)
        );
    }
    let breathing = [
        "waveform",
        "inspiratory_fraction",
        "period_cv",
        "amplitude_cv",
        "sighs",
        "breaths_out",
    ];
    if let Some(id) = breathing.iter().find(|id| typed(given, id)) {
        bail!(
            "--{} applies to --breathing regular|variable|FILE (or to --model lung), not to the \
             regular drive of {}",
            id.replace('_', "-"),
            a.model
        );
    }
    if a.recording.is_none()
        && let Some(id) = ["noise", "seed"].iter().find(|id| typed(given, id))
    {
        bail!(
            "--{id} applies to --recording FILE or --breathing regular|variable|FILE of {}",
            a.model
        );
    }
    if !(a.noise.is_finite() && (0.0..1.0).contains(&a.noise)) {
        bail!("--noise {} must lie in [0, 1)", a.noise);
    }
    cmd_simulate(m, a, &tolerance_options(&a.tol)?, pel)
}

// ---- simulate ----

pub(super) fn cmd_simulate(
    m: Named,
    a: &SimulateArgs,
    opts: &Options,
    pel: Option<f64>,
) -> Result<()> {
    with_model!(m, simulate_with(a, opts, pel))
}

fn simulate_with<M: Catalogued<N>, const N: usize>(
    a: &SimulateArgs,
    opts: &Options,
    pel: Option<f64>,
) -> Result<()> {
    let list = a.scenario.as_deref().unwrap_or("all");
    let scenarios = M::table().scenario_list(list)?;
    if !(a.t_end.is_finite() && a.t_end > 0.0 && a.dt_out.is_finite() && a.dt_out > 0.0) {
        bail!("--t-end and --dt-out must be positive");
    }
    if a.recording.is_some() && scenarios.len() != 1 {
        bail!("--recording writes one scenario's recording: name one with --scenario");
    }
    let mut sims = Vec::new();
    for s in &scenarios {
        let model: M = instance(s, &a.set, pel)?;
        let sim = simulate(&model, a.t_end, a.dt_out, opts)
            .with_context(|| format!("scenario {}", s.name))?;
        sims.push((*s, sim));
    }
    if let Some(path) = &a.csv {
        write_atomic(path, series_csv::<M, N>(&sims, a.dt_out).as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    if let (Some(path), [(_, sim)]) = (&a.recording, sims.as_slice()) {
        let signals =
            neolung::models::catalogue::recorded::<M, N>(&sim.states, &sim.series, sim.balance.1)?;
        let text = super::breathing::recording_text(&sim.t, &signals, a.noise, a.seed)?;
        write_atomic(path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    if a.json {
        let objs: Vec<Value> = sims
            .iter()
            .map(|(s, sim)| model_json::simulation::<M, N>(s, sim))
            .collect();
        let v = match (scenarios.len(), list.trim()) {
            (1, l) if l != "all" => objs.into_iter().next().unwrap_or(Value::Null),
            _ => Value::Array(objs),
        };
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        for (s, sim) in &sims {
            print!("{}", simulation_table::<N>(M::NAME, s, sim));
        }
    }
    Ok(())
}

/// `simulate --model NAME --breathing SOURCE`: one scenario breathing a pattern.
fn simulate_breathing_with<M: Breathable<N>, const N: usize>(
    a: &SimulateArgs,
    source: &str,
    opts: &Options,
) -> Result<()> {
    let s = one_scenario::<M, N>(a.scenario.as_deref())?;
    let model: M = instance(s, &a.set, None)?;
    if !(a.noise.is_finite() && (0.0..1.0).contains(&a.noise)) {
        bail!("--noise {} must lie in [0, 1)", a.noise);
    }
    let grid = output_grid(a.t_end, a.dt_out)?;
    let input = super::simulate::breathing_input(a, s.name, source, grid, opts.clone())?;
    super::breathing::simulate_breathing(input, &model)
}

/// 0, dt, 2 dt, … up to `end`, as the lung's simulation grids them.
fn output_grid(end: f64, dt: f64) -> Result<Vec<f64>> {
    let cfg = neolung::models::lung::simulation::SimConfig {
        t_end: end,
        dt_out: dt,
        ..Default::default()
    };
    Ok(cfg.grid()?)
}

fn series_csv<M: Catalogued<N>, const N: usize>(
    sims: &[(&ScenarioDef, Simulation<N>)],
    dt: f64,
) -> String {
    let mut s = format!(
        "scenario,t,{},{}\n",
        M::STATE_NAMES.join(","),
        M::SERIES.join(",")
    );
    for (sc, sim) in sims {
        for ((t, y), o) in sim.t.iter().zip(&sim.states).zip(&sim.series) {
            let cells: Vec<String> = y.iter().chain(o).map(|v| v.to_string()).collect();
            let t = super::output::grid_time(*t, dt);
            let _ = writeln!(s, "{},{t},{}", sc.name, cells.join(","));
        }
    }
    s
}

fn simulation_table<const N: usize>(model: &str, s: &ScenarioDef, sim: &Simulation<N>) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{model} {} ({}): FRC {:.3} ml at P_el {:.4} cmH2O ({})",
        s.name,
        s.label,
        sim.balance.1,
        sim.balance.0,
        if sim.initial_pel == sim.balance.0 {
            "the initial P_el".to_string()
        } else {
            format!("starting at P_el {:.4} cmH2O", sim.initial_pel)
        }
    );
    let _ = writeln!(
        out,
        "  solver: {} steps ({} rejected), {} RHS + {} dual RHS evals, {:.2} ms",
        sim.stats.steps,
        sim.stats.rejected_steps,
        sim.stats.rhs_evals,
        sim.stats.rhs_evals_dual,
        sim.wall_seconds * 1e3
    );
    let head: Vec<String> = (sim.quantity_names.iter().zip(UNITS))
        .map(|(n, u)| format!("{:>14}", format!("{n} ({u})")))
        .collect();
    let _ = writeln!(out, "  {:>6} {}", "breath", head.join(" "));
    for (i, q) in sim.breaths.iter().enumerate() {
        let cells: Vec<String> = q.iter().map(|v| format!("{v:>14.4}")).collect();
        let _ = writeln!(out, "  {:>6} {}", i + 1, cells.join(" "));
    }
    out
}

// ---- scenarios ----

pub(super) fn cmd_scenarios(m: Named, as_json: bool) -> Result<()> {
    with_model!(m, scenarios_with(as_json))
}

fn scenarios_with<M: Catalogued<N>, const N: usize>(as_json: bool) -> Result<()> {
    let table = M::table();
    if as_json {
        let v = model_json::scenarios::<M, N>();
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!("Scenarios of model {}:", M::NAME);
    for s in table.scenarios() {
        let o: Vec<String> = s
            .overrides
            .iter()
            .map(|(p, v)| format!("{p}={v}"))
            .collect();
        println!("  {:<32} {:<62} {}", s.name, s.label, o.join(" "));
    }
    println!("\nParameters (the paper's units; nominal = the first scenario's):");
    println!(
        "  {:<7} {:<9} {:<13} {:>9}  {:<10} description",
        "name", "symbol", "unit", "nominal", "role"
    );
    for r in table.rows() {
        let role = match r.role {
            Role::Fixed => "fixed",
            Role::Analysed => "analysed",
            Role::Condition => "condition",
        };
        println!(
            "  {:<7} {:<9} {:<13} {:>9}  {:<10} {} ({})",
            r.name,
            r.symbol,
            r.unit,
            r.nominal,
            role,
            r.description,
            r.domain.describe()
        );
    }
    Ok(())
}
