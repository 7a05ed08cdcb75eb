//! `neolung simulate` of any model: one solve per scenario (or one breathing pattern), its
//! breaths, and the series as CSV.

use super::common::{ConfigArg, Ctx, Tolerances, set, stats_json};
use super::{breathing, files, output};
use anyhow::{Context, Result, bail};
use clap::ArgMatches;
use neolung::fsutil::write_atomic;
use neolung::models::breathed::Breathable;
use neolung::models::breaths::UNITS;
use neolung::models::catalogue::{self, Catalogued};
use neolung::models::foster::Foster;
use neolung::models::lung::LungModel;
use neolung::models::lung::model::STATE_NAMES;
use neolung::models::lung::scenario::Scenario;
use neolung::models::lung::simulation::{InitialPel, SimConfig, Simulation, simulate};
use neolung::models::taa::Taa;
use neolung::models::table::ScenarioDef;
use neolung::ode::Options;
use neolung::report::model_json;
use serde_json::{Value, json};
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub(super) struct SimulateArgs {
    /// The model: `lung` (the seed paper's, default), `foster` (treated/deficient lung under
    /// CPAP) or `taa` (thoraco-abdominal asynchrony); see `neolung scenarios --model NAME`.
    #[arg(long, default_value = "lung")]
    pub(super) model: String,
    /// Scenario name (high-none high-grunt high-cpap low-none low-grunt low-cpap) or `all`.
    #[arg(long)]
    pub(super) scenario: Option<String>,
    /// Override a parameter, in the paper's units: NAME=VALUE (repeatable).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub(super) set: Vec<String>,
    /// End time (s).
    #[arg(long, default_value_t = 5.0)]
    pub(super) t_end: f64,
    /// Output interval (s).
    #[arg(long, default_value_t = 0.01)]
    pub(super) dt_out: f64,
    #[command(flatten)]
    pub(super) tol: Tolerances,
    /// Initial P_el: `published` (the lung's published P_el(0), its default), `frc` (the
    /// static balance, the default of foster and taa) or a value in cmH2O.
    #[arg(long, default_value = "published")]
    pub(super) initial_pel: String,
    /// Write the time series to this CSV file.
    #[arg(long)]
    pub(super) csv: Option<PathBuf>,
    /// Print JSON to stdout instead of a table.
    #[arg(long)]
    pub(super) json: bool,
    /// Breathing: `regular` (breaths of 60/RR s and A_mus), `variable` (periods and
    /// amplitudes drawn around them, starting mid-breath) or a CSV file of breaths (`onset`,
    /// optional `amplitude`). Without it, the paper's sine from t = 0.
    #[arg(long)]
    pub(super) breathing: Option<String>,
    /// The muscle-pressure waveform: sine, parabolic-exponential, linear-exponential,
    /// half-sine-linear or spline[:K] (from its straight start).
    #[arg(long, default_value = "sine")]
    pub(super) waveform: String,
    /// The inspiratory fraction φ of the non-sine waveforms.
    #[arg(long, default_value_t = 0.4)]
    pub(super) inspiratory_fraction: f64,
    /// Seed of `--breathing variable` and of the recording's noise.
    #[arg(long, default_value_t = 2019)]
    pub(super) seed: u64,
    /// Coefficient of variation of the breath period (`--breathing variable`).
    #[arg(long, default_value_t = 0.15)]
    pub(super) period_cv: f64,
    /// Coefficient of variation of the amplitude (`--breathing variable`).
    #[arg(long, default_value_t = 0.10)]
    pub(super) amplitude_cv: f64,
    /// Times (s, comma-separated) whose breath is a sigh (`--breathing variable`).
    #[arg(long, value_name = "LIST")]
    pub(super) sighs: Option<String>,
    /// Pauses `AT:LENGTH` (s, comma-separated): the breath holding time AT is followed by a
    /// pause of LENGTH s at zero muscle pressure (`--breathing variable`).
    #[arg(long, value_name = "LIST")]
    pub(super) pauses: Option<String>,
    /// Write a recording to this CSV file: `t` and the signals the model records (the lung and
    /// foster: flow, ppl and the volume relative to FRC; taa also vrc and vab), with `--noise`
    /// (one scenario; other models with `--breathing`).
    #[arg(long)]
    pub(super) recording: Option<PathBuf>,
    /// The recording's additive noise, a fraction of each series' max |value|.
    #[arg(long, default_value_t = 0.0)]
    pub(super) noise: f64,
    /// Write the breaths (onset, amplitude, and duration where pauses follow) to this CSV file
    /// (with --breathing).
    #[arg(long)]
    pub(super) breaths_out: Option<PathBuf>,
    /// Overwrite existing `--csv`, `--recording` and `--breaths-out` files.
    #[arg(long)]
    pub(super) force: bool,
    #[command(flatten)]
    pub(super) config: ConfigArg,
}

pub(super) fn cmd_simulate(a: SimulateArgs, given: Option<&ArgMatches>) -> Result<()> {
    let outputs = [&a.csv, &a.recording, &a.breaths_out];
    files::refuse_existing(outputs.into_iter().flatten().map(PathBuf::as_path), a.force)?;
    let uses = ["scenario", "initial_pel", "[params]", "[solver]", "[time]"];
    let ctx = Ctx::any(given, &a.config, "simulate", &uses)?;
    neolung::for_model!(ctx.model(&a.model)?, M, N => simulate_with::<M, N>(&a, &ctx),
        other => bail!("unknown --model '{other}': lung, foster or taa"))
}

/// What `simulate` shows of one scenario's solve: its JSON, its table, its CSV rows and the
/// signals a recording holds.
pub(super) struct Shown {
    t: Vec<f64>,
    json: Value,
    table: String,
    csv_rows: String,
    recorded: Vec<(&'static str, Vec<f64>)>,
}

/// A model `simulate` runs on the regular drive: every model solves and shows through
/// [`catalogue_shown`], the seed lung keeps its own breath summary (compliances from the output
/// grid) and its series' layout.
pub(super) trait Simulates<const N: usize>: Breathable<N> {
    /// The header of [`Shown::csv_rows`].
    fn csv_header() -> String;
    /// One solve from 0 to `end` s, outputs every `dt` s.
    fn shown(&self, s: &ScenarioDef, end: f64, dt: f64, opts: &Options) -> Result<Shown>;
}

impl Simulates<4> for LungModel {
    fn csv_header() -> String {
        output::SERIES_HEADER.to_string()
    }

    fn shown(&self, s: &ScenarioDef, end: f64, dt: f64, opts: &Options) -> Result<Shown> {
        let mut cfg = SimConfig::default();
        cfg.t_end = end;
        cfg.dt_out = dt;
        cfg.initial_pel = InitialPel::Value(self.pel0());
        cfg.solver = opts.clone();
        cfg.volume = false;
        let sim = simulate(Scenario::from_name(s.name)?, self.params(), &cfg)?;
        let frc = sim.frc.frc_ml;
        let recorded = vec![
            ("flow", sim.states.iter().map(|y| y[0]).collect()),
            ("ppl", sim.outputs.iter().map(|o| o.ppl).collect()),
            ("volume", sim.outputs.iter().map(|o| o.va - frc).collect()),
        ];
        Ok(Shown {
            json: simulation_json(&sim),
            table: simulation_table(&sim),
            csv_rows: simulation_csv_rows(&sim, dt),
            recorded,
            t: sim.t,
        })
    }
}

macro_rules! catalogue_simulates {
    ($($model:ty, $n:literal);*) => {$(
        impl Simulates<$n> for $model {
            fn csv_header() -> String {
                catalogue_header::<$model, $n>()
            }

            fn shown(&self, s: &ScenarioDef, end: f64, dt: f64, opts: &Options) -> Result<Shown> {
                catalogue_shown(self, s, end, dt, opts)
            }
        }
    )*};
}

catalogue_simulates!(Foster, 4; Taa, 5);

fn simulate_with<M: Simulates<N>, const N: usize>(a: &SimulateArgs, ctx: &Ctx<'_>) -> Result<()> {
    let list = ctx.scenario(a.scenario.as_deref())?;
    let scenarios = M::table().scenario_list(&list)?;
    let time = (ctx.cfg.as_ref())
        .and_then(|c| c.time.clone())
        .unwrap_or_default();
    let (end, dt) = (
        ctx.pick("t_end", a.t_end, time.t_end),
        ctx.pick("dt_out", a.dt_out, time.dt_out),
    );
    let grid = {
        let mut o = SimConfig::default();
        o.t_end = end;
        o.dt_out = dt;
        o
    }
    .grid()?;
    if !(a.noise.is_finite() && (0.0..1.0).contains(&a.noise)) {
        bail!("--noise {} must lie in [0, 1)", a.noise);
    }
    let opts = ctx.solver(&a.tol)?;
    if let Some(source) = a.breathing.as_deref() {
        let [s] = scenarios.as_slice() else {
            bail!("--breathing simulates one scenario, not {list}");
        };
        if ctx.typed("initial_pel") {
            bail!(
                "--initial-pel applies to the regular drive; a breathing pattern starts as the \
                 model does (the lung at its published P_el(0), foster and taa at their static \
                 balance) and breathes 3 s of warm-up first"
            );
        }
        let model: M = ctx.condition::<M, N>(s, &a.set, None)?;
        let input = breathing_input(a, s.name, source, grid, opts)?;
        return breathing::simulate_breathing(input, &model);
    }
    refuse_breathing_options(a, ctx)?;
    if a.recording.is_some() && scenarios.len() != 1 {
        bail!("--recording writes one scenario's recording: name one with --scenario");
    }
    let initial = ctx.initial_value(&a.initial_pel)?;
    let mut shown = Vec::new();
    for s in &scenarios {
        let model: M = ctx.condition::<M, N>(s, &a.set, initial.as_ref())?;
        let one =
            (model.shown(s, end, dt, &opts)).with_context(|| format!("scenario {}", s.name))?;
        shown.push(one);
    }
    write_outputs::<M, N>(a, &shown)?;
    if a.json {
        let mut objs: Vec<Value> = shown.into_iter().map(|s| s.json).collect();
        let v = match (objs.len(), list.trim()) {
            (1, l) if l != "all" => objs.pop().unwrap_or(Value::Null),
            _ => Value::Array(objs),
        };
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        for one in &shown {
            print!("{}", one.table);
        }
    }
    Ok(())
}

/// The options of a breathing pattern refused on the regular drive, and the recording's noise
/// without a recording.
fn refuse_breathing_options(a: &SimulateArgs, ctx: &Ctx<'_>) -> Result<()> {
    let breathing = [
        "waveform",
        "inspiratory_fraction",
        "period_cv",
        "amplitude_cv",
        "sighs",
        "pauses",
        "breaths_out",
    ];
    if let Some(id) = breathing.iter().find(|id| ctx.typed(id)) {
        bail!(
            "--{} needs --breathing regular|variable|FILE (the regular drive is the model's \
             own)",
            id.replace('_', "-"),
        );
    }
    if a.recording.is_none()
        && let Some(id) = ["noise", "seed"].iter().find(|id| ctx.typed(id))
    {
        bail!("--{id} applies to --recording FILE or --breathing regular|variable|FILE");
    }
    Ok(())
}

/// `--csv` and `--recording` of the solves `shown`.
fn write_outputs<M: Simulates<N>, const N: usize>(a: &SimulateArgs, shown: &[Shown]) -> Result<()> {
    if let Some(path) = &a.csv {
        let mut text = M::csv_header();
        text.extend(shown.iter().map(|s| s.csv_rows.as_str()));
        write_atomic(path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    if let (Some(path), [one]) = (&a.recording, shown) {
        let text = breathing::recording_text(&one.t, &one.recorded, a.noise, a.seed)?;
        write_atomic(path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

/// What `simulate --breathing SOURCE` of `scenario` was given, on the output grid `grid`.
pub(super) fn breathing_input<'a>(
    a: &'a SimulateArgs,
    scenario: &'a str,
    source: &'a str,
    grid: Vec<f64>,
    solver: neolung::ode::Options,
) -> Result<breathing::SimulateInput<'a>> {
    let (waveform, phi) = breathing::waveform(&a.waveform, Some(a.inspiratory_fraction))?;
    Ok(breathing::SimulateInput {
        scenario,
        source,
        waveform,
        phi: phi.unwrap_or(0.4),
        seed: a.seed,
        variability: neolung::breathing::generate::Variability {
            period_cv: a.period_cv,
            amplitude_cv: a.amplitude_cv,
            sighs_at: breathing::sigh_times(a.sighs.as_deref())?,
            pauses: breathing::pause_list(a.pauses.as_deref())?,
            ..Default::default()
        },
        grid,
        solver,
        csv: a.csv.as_deref(),
        recording: a.recording.as_deref(),
        noise: a.noise,
        breaths_out: a.breaths_out.as_deref(),
        json: a.json,
    })
}

/// The CSV rows of one lung simulation (`neolung simulate --csv`), after
/// [`output::SERIES_HEADER`].
fn simulation_csv_rows(sim: &Simulation, dt: f64) -> String {
    let mut s = String::new();
    for ((t, y), o) in sim.t.iter().zip(&sim.states).zip(&sim.outputs) {
        let t = output::grid_time(*t, dt);
        output::series_row(&mut s, sim.scenario, &t, y, o, sim.frc.frc_ml);
    }
    s
}

/// The JSON object of one lung simulation (`neolung simulate --json`).
fn simulation_json(sim: &Simulation) -> Value {
    let mut solver = stats_json(&sim.stats);
    set(&mut solver, "wall_seconds", json!(sim.wall_seconds));
    json!({
        "scenario": sim.scenario.name(),
        "frc_ml": sim.frc.frc_ml,
        "pel_at_frc": sim.frc.pel,
        "initial_pel": sim.initial_pel,
        "state_names": STATE_NAMES,
        "breaths": sim.breaths,
        "solver": solver,
    })
}

fn opt(v: Option<f64>) -> String {
    v.map_or("n/a".into(), |x| format!("{x:.3}"))
}

fn simulation_table(sim: &Simulation) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} ({}): FRC {:.3} ml at P_el {:.4} cmH2O; initial P_el {:.4} cmH2O",
        sim.scenario.name(),
        sim.scenario.label(),
        sim.frc.frc_ml,
        sim.frc.pel,
        sim.initial_pel
    );
    let _ = writeln!(
        s,
        "  solver: {} steps ({} rejected), {} RHS + {} dual RHS evals, {} Jacobians, {} LUs, {:.2} ms",
        sim.stats.steps,
        sim.stats.rejected_steps,
        sim.stats.rhs_evals,
        sim.stats.rhs_evals_dual,
        sim.stats.jacobian_evals,
        sim.stats.factorizations,
        sim.wall_seconds * 1e3
    );
    let _ = writeln!(
        s,
        "  {:>6} {:>12} {:>10} {:>14} {:>14}",
        "breath", "V_T (ml)", "EELV (ml)", "C_L (ml/cmH2O)", "C_w (ml/cmH2O)"
    );
    for b in &sim.breaths {
        let _ = writeln!(
            s,
            "  {:>6} {:>12.4} {:>10.3} {:>14} {:>14}",
            b.index,
            b.tidal_volume_ml,
            b.eelv_ml,
            opt(b.lung_compliance),
            opt(b.chest_wall_compliance)
        );
    }
    s
}

// ---- the models of the catalogue ----

/// One solve of a model of the catalogue, its breaths' quantities from a fine grid of the same
/// solve.
fn catalogue_shown<M: Catalogued<N>, const N: usize>(
    model: &M,
    s: &ScenarioDef,
    end: f64,
    dt: f64,
    opts: &Options,
) -> Result<Shown> {
    let sim = catalogue::simulate(model, end, dt, opts)?;
    let recorded = catalogue::recorded::<M, N>(&sim.states, &sim.series, sim.balance.1)?;
    let mut csv_rows = String::new();
    for ((t, y), o) in sim.t.iter().zip(&sim.states).zip(&sim.series) {
        let cells: Vec<String> = y.iter().chain(o).map(|v| v.to_string()).collect();
        let t = output::grid_time(*t, dt);
        let _ = writeln!(csv_rows, "{},{t},{}", s.name, cells.join(","));
    }
    Ok(Shown {
        json: model_json::simulation::<M, N>(s, &sim),
        table: catalogue_table::<N>(M::NAME, s, &sim),
        csv_rows,
        recorded,
        t: sim.t,
    })
}

fn catalogue_header<M: Catalogued<N>, const N: usize>() -> String {
    format!(
        "scenario,t,{},{}\n",
        M::STATE_NAMES.join(","),
        M::SERIES.join(",")
    )
}

fn catalogue_table<const N: usize>(
    model: &str,
    s: &ScenarioDef,
    sim: &catalogue::Simulation<N>,
) -> String {
    let mut out = String::new();
    let start = if sim.initial_pel == sim.balance.0 {
        "the initial P_el".to_string()
    } else {
        format!("starting at P_el {:.4} cmH2O", sim.initial_pel)
    };
    let _ = writeln!(
        out,
        "{model} {} ({}): FRC {:.3} ml at P_el {:.4} cmH2O ({start})",
        s.name, s.label, sim.balance.1, sim.balance.0,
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
