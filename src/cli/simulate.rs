//! `neolung simulate`: one solve per scenario, its breaths, and the series as CSV.

use super::common::{ConfigArg, Ctx, Tolerances, set, stats_json};
use super::{breathing, files, output};
use anyhow::{Context, Result, bail};
use clap::ArgMatches;
use neolung::fsutil::write_atomic;
use neolung::models::lung::LungModel;
use neolung::models::lung::model::STATE_NAMES;
use neolung::models::lung::scenario::Scenario;
use neolung::models::lung::simulation::{SimConfig, Simulation, simulate};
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
    /// Initial P_el: `published`, `frc` or a value in cmH2O (foster and taa: `frc`, their
    /// static balance and default, or a value).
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
    /// The muscle-pressure waveform: sine, parabolic-exponential or linear-exponential.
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
    /// Write a recording to this CSV file: `t` and the signals the model records (the lung and
    /// foster: flow, ppl and the volume relative to FRC; taa also vrc and vab), with `--noise`
    /// (one scenario; other models with `--breathing`).
    #[arg(long)]
    pub(super) recording: Option<PathBuf>,
    /// The recording's additive noise, a fraction of each series' max |value|.
    #[arg(long, default_value_t = 0.0)]
    pub(super) noise: f64,
    /// Write the breaths (onset, amplitude) to this CSV file (with --breathing).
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
    let ctx = Ctx::new(given, &a.config, "simulate", &uses)?;
    let scenario = ctx.scenario(a.scenario.as_deref())?;
    let scenarios = Scenario::parse_list(&scenario)?;
    let time = ctx
        .cfg
        .as_ref()
        .and_then(|c| c.time.clone())
        .unwrap_or_default();
    let cfg = SimConfig {
        t_end: ctx.pick("t_end", a.t_end, time.t_end),
        dt_out: ctx.pick("dt_out", a.dt_out, time.dt_out),
        initial_pel: ctx.initial_pel(&a.initial_pel)?,
        solver: ctx.solver(&a.tol)?,
        volume: false,
    };
    cfg.grid()?;
    if !(a.noise.is_finite() && (0.0..1.0).contains(&a.noise)) {
        bail!("--noise {} must lie in [0, 1)", a.noise);
    }
    if let Some(source) = a.breathing.as_deref() {
        let [s] = scenarios.as_slice() else {
            bail!("--breathing simulates one scenario, not {scenario}");
        };
        let published = neolung::models::lung::simulation::InitialPel::Published;
        let lung = LungModel::resolve(*s, &ctx.params(*s, &a.set)?, published)?;
        let input = breathing_input(&a, s.name(), source, cfg.grid()?, cfg.solver.clone())?;
        return breathing::simulate_breathing(input, &lung);
    }
    if a.recording.is_some() && scenarios.len() != 1 {
        bail!("--recording writes one scenario's recording: name one with --scenario");
    }
    for (given, flag) in [
        (a.breaths_out.is_some(), "--breaths-out"),
        (a.sighs.is_some(), "--sighs"),
    ] {
        if given {
            bail!("{flag} needs --breathing regular|variable|FILE");
        }
    }
    let mut sims = Vec::new();
    for s in &scenarios {
        let p = ctx.params(*s, &a.set)?;
        let sim = simulate(*s, &p, &cfg).with_context(|| format!("scenario {s}"))?;
        sims.push(sim);
    }
    if let Some(path) = &a.csv {
        write_atomic(path, simulation_csv(&sims, cfg.dt_out).as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    if let (Some(path), [sim]) = (&a.recording, sims.as_slice()) {
        let (t, frc) = (&sim.t, sim.frc.frc_ml);
        let signals = [
            ("flow", sim.states.iter().map(|y| y[0]).collect()),
            ("ppl", sim.outputs.iter().map(|o| o.ppl).collect()),
            ("volume", sim.outputs.iter().map(|o| o.va - frc).collect()),
        ];
        let text = breathing::recording_text(t, &signals, a.noise, a.seed)?;
        write_atomic(path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    if a.json {
        let objs: Vec<Value> = sims.iter().map(simulation_json).collect();
        let v = if scenarios.len() == 1 && scenario.trim() != "all" {
            objs.into_iter().next().unwrap_or(Value::Null)
        } else {
            Value::Array(objs)
        };
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        for sim in &sims {
            print!("{}", simulation_table(sim));
        }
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

/// The CSV of `neolung simulate --csv`: one row per scenario and output time.
pub(super) fn simulation_csv(sims: &[Simulation], dt: f64) -> String {
    let mut s = String::from(output::SERIES_HEADER);
    for sim in sims {
        for ((t, y), o) in sim.t.iter().zip(&sim.states).zip(&sim.outputs) {
            output::series_row(
                &mut s,
                sim.scenario,
                &output::grid_time(*t, dt),
                y,
                o,
                sim.frc.frc_ml,
            );
        }
    }
    s
}

/// The JSON object of one simulation (`neolung simulate --json`).
pub(super) fn simulation_json(sim: &Simulation) -> Value {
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

pub(super) fn opt(v: Option<f64>) -> String {
    v.map_or("n/a".into(), |x| format!("{x:.3}"))
}

pub(super) fn simulation_table(sim: &Simulation) -> String {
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
