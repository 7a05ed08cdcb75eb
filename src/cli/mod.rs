//! The `neolung` command line.

mod breathing;
mod design;
mod files;
mod fit;
mod gsa;
mod merge;
mod models;
mod output;
mod problem;
mod reference;
mod sens;
mod sweep;

use anyhow::{Context, Result, bail};
use clap::parser::ValueSource;
use clap::{ArgMatches, CommandFactory, FromArgMatches, Parser, Subcommand};
use neolung::config::Config;
use neolung::fsutil::write_atomic;
use neolung::models::lung::model::STATE_NAMES;
use neolung::models::lung::params::ParamSet;
use neolung::models::lung::scenario::Scenario;
use neolung::models::lung::simulation::{InitialPel, SimConfig, Simulation, simulate};
use neolung::ode::Options;
use neolung::report::{ReproduceOptions, reproduce};
use serde_json::{Value, json};
use std::fmt::Write as _;
use std::path::PathBuf;

/// Exact sensitivities, identifiability and fitting for a preterm-infant respiratory model.
#[derive(Parser, Debug)]
#[command(name = "neolung", version, about)]
pub(crate) struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Simulate one scenario (or all) and summarise each breath.
    Simulate(SimulateArgs),
    /// Exact (or finite-difference) sensitivities, ranking and subset selection of scenarios.
    Sensitivity(sens::SensitivityArgs),
    /// The paper's Tables sens_rank and subset for all six scenarios, and μ_est.
    Identify(sens::IdentifyArgs),
    /// Fit parameters to pseudo-data or a recording (bounded Levenberg–Marquardt).
    Fit(fit::FitArgs),
    /// Profile likelihoods of the fitted parameters (takes `fit`'s options).
    Profile(fit::FitArgs),
    /// The paper's pseudo-data study: many seeded fits in parallel.
    Study(fit::StudyArgs),
    /// Which data to collect: candidate experiments ranked by their exact Fisher information.
    Design(design::DesignArgs),
    /// Global sensitivity (Morris, Sobol', DGSM) of breath-4 quantities over a parameter box.
    Gsa(gsa::GsaArgs),
    /// Combine the shards of a `gsa` or `study` run (`--shard i/N`) into the results of the whole.
    Merge(merge::MergeArgs),
    /// Regenerate the paper's tables and figures into a report.
    Reproduce(ReproduceArgs),
    /// List the built-in scenarios and the parameter table (symbols, units, nominal values, roles).
    Scenarios {
        /// The model: `lung` (default), `foster` or `taa`.
        #[arg(long, default_value = "lung")]
        model: String,
        /// Print JSON.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        config: ConfigArg,
    },
    /// Print this command line's reference as Markdown (what docs/cli-reference.md holds).
    Reference,
}

#[derive(clap::Args, Debug)]
struct SimulateArgs {
    /// The model: `lung` (the seed paper's, default), `foster` (treated/deficient lung under
    /// CPAP) or `taa` (thoraco-abdominal asynchrony); see `neolung scenarios --model NAME`.
    #[arg(long, default_value = "lung")]
    model: String,
    /// Scenario name (high-none high-grunt high-cpap low-none low-grunt low-cpap) or `all`.
    #[arg(long)]
    scenario: Option<String>,
    /// Override a parameter, in the paper's units: NAME=VALUE (repeatable).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    set: Vec<String>,
    /// End time (s).
    #[arg(long, default_value_t = 5.0)]
    t_end: f64,
    /// Output interval (s).
    #[arg(long, default_value_t = 0.01)]
    dt_out: f64,
    #[command(flatten)]
    tol: Tolerances,
    /// Initial P_el: `published`, `frc` or a value in cmH2O (foster and taa: `frc`, their
    /// static balance and default, or a value).in cmH2O (foster and taa: `frc`, their
    /// static balance and default, or a value).
    #[arg(long, default_value = "published")]
    initial_pel: String,
    /// Write the time series to this CSV file.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Print JSON to stdout instead of a table.
    #[arg(long)]
    json: bool,
    /// Breathing: `regular` (breaths of 60/RR s and A_mus), `variable` (periods and
    /// amplitudes drawn around them, starting mid-breath) or a CSV file of breaths (`onset`,
    /// optional `amplitude`). Without it, the paper's sine from t = 0.
    #[arg(long)]
    breathing: Option<String>,
    /// The muscle-pressure waveform: sine, parabolic-exponential or linear-exponential.
    #[arg(long, default_value = "sine")]
    waveform: String,
    /// The inspiratory fraction φ of the non-sine waveforms.
    #[arg(long, default_value_t = 0.4)]
    inspiratory_fraction: f64,
    /// Seed of `--breathing variable` and of the recording's noise.
    #[arg(long, default_value_t = 2019)]
    seed: u64,
    /// Coefficient of variation of the breath period (`--breathing variable`).
    #[arg(long, default_value_t = 0.15)]
    period_cv: f64,
    /// Coefficient of variation of the amplitude (`--breathing variable`).
    #[arg(long, default_value_t = 0.10)]
    amplitude_cv: f64,
    /// Times (s, comma-separated) whose breath is a sigh (`--breathing variable`).
    #[arg(long, value_name = "LIST")]
    sighs: Option<String>,
    /// Write a recording (columns t, flow, ppl, volume relative to FRC) to this CSV file: the
    /// simulated series with `--noise` (one scenario).
    #[arg(long)]
    recording: Option<PathBuf>,
    /// The recording's additive noise, a fraction of each series' max |value|.
    #[arg(long, default_value_t = 0.0)]
    noise: f64,
    /// Write the breaths (onset, amplitude) to this CSV file (with --breathing).
    #[arg(long)]
    breaths_out: Option<PathBuf>,
    /// Overwrite existing `--csv`, `--recording` and `--breaths-out` files.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    config: ConfigArg,
}

#[derive(clap::Args, Debug)]
struct ReproduceArgs {
    /// Output directory.
    #[arg(long, default_value = "validation")]
    out: PathBuf,
    /// Few realizations in the long studies.
    #[arg(long)]
    quick: bool,
    #[command(flatten)]
    config: ConfigArg,
}

/// Runs the command line; returns the process exit code.
pub(crate) fn main() -> i32 {
    quiet_on_closed_stdout();
    let parsed = Cli::command()
        .try_get_matches()
        .and_then(|m| Cli::from_arg_matches(&m).map(|c| (c, m)));
    let (cli, matches) = match parsed {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() { 2 } else { 0 };
        }
    };
    match run(cli, matches.subcommand().map(|(_, m)| m)) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {}", chain_text(&e));
            1
        }
    }
}

/// The error and its causes, `: `-joined, leaving out a cause whose text the message already
/// holds (an error that prints its source as well as giving it).
fn chain_text(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if out.contains(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}

/// `neolung … | head` closes stdout early: stop quietly with the status of a process ended by
/// SIGPIPE (141), as other command-line tools do, instead of `println!`'s panic message.
fn quiet_on_closed_stdout() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let message = info.payload().downcast_ref::<String>();
        if message.is_some_and(|m| {
            m.starts_with("failed printing to stdout") && m.contains("os error 32")
        }) {
            std::process::exit(141);
        }
        default(info);
    }));
}

/// The records of a journal, one JSON per line (none if the file does not exist). A last line
/// without its newline was cut short by a hard kill: it is dropped with a note, and the journal
/// reopened for a resume drops it too ([`neolung::fsutil::open_journal`]). Any other
/// unreadable line is an error.
pub(crate) fn read_journal_lines<T: serde::de::DeserializeOwned>(
    path: &std::path::Path,
) -> Result<Vec<T>> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
    };
    let mut lines: Vec<&str> = text.split_inclusive('\n').collect();
    if lines.last().is_some_and(|l| !l.ends_with('\n')) {
        lines.pop();
        eprintln!("note: {}: dropping a last record cut short", path.display());
    }
    let mut out = Vec::with_capacity(lines.len());
    for (i, line) in lines
        .iter()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let r = serde_json::from_str(line)
            .with_context(|| format!("{}, line {}: unreadable record", path.display(), i + 1))?;
        out.push(r);
    }
    Ok(out)
}

fn run(cli: Cli, given: Option<&ArgMatches>) -> Result<()> {
    match cli.command {
        Command::Simulate(a) => cmd_simulate(a, given),
        Command::Sensitivity(a) => sens::cmd_sensitivity(a, given),
        Command::Identify(a) => sens::cmd_identify(a, given),
        Command::Fit(a) => fit::cmd_fit(a, given, false),
        Command::Profile(a) => fit::cmd_fit(a, given, true),
        Command::Study(a) => fit::cmd_study(a, given),
        Command::Design(a) => design::cmd_design(a),
        Command::Gsa(a) => gsa::cmd_gsa(a, given),
        Command::Merge(a) => merge::cmd_merge(a),
        Command::Reproduce(a) => cmd_reproduce(a, given),
        Command::Scenarios {
            model,
            json,
            config,
        } => match models::named(&model)? {
            Some(m) => {
                models::lung_only(given, &["config"], &model)?;
                models::cmd_scenarios(m, json)
            }
            None => cmd_scenarios(json, &config, given),
        },
        Command::Reference => {
            print!("{}", reference::markdown(&Cli::command()));
            Ok(())
        }
    }
}

/// The integrator tolerances every solving subcommand takes.
#[derive(clap::Args, Debug)]
struct Tolerances {
    /// Relative tolerance.
    #[arg(long, default_value_t = 1e-8)]
    rtol: f64,
    /// Absolute tolerance.
    #[arg(long, default_value_t = 1e-8)]
    atol: f64,
}

/// The integrator options of typed tolerances alone (the models without configuration files).
fn tolerance_options(tol: &Tolerances) -> Result<Options> {
    let o = Options::with_tolerances(tol.rtol, tol.atol);
    o.validate()?;
    Ok(o)
}

/// `on` or `off`.
fn on_off(text: &str, option: &str) -> Result<bool> {
    match text.trim().to_ascii_lowercase().as_str() {
        "on" => Ok(true),
        "off" => Ok(false),
        other => bail!("{option} '{other}': on or off"),
    }
}

/// `--config FILE.toml`, on every subcommand.
#[derive(clap::Args, Debug)]
struct ConfigArg {
    /// A TOML file with a patient or scenario: parameter overrides, initial state, tolerances,
    /// time window, fitted parameters and bounds (options on the command line win).
    #[arg(long, value_name = "FILE.toml")]
    config: Option<PathBuf>,
}

/// What a subcommand was given: the command line (which options were typed) and the
/// configuration file, merged with the command line winning.
struct Ctx<'a> {
    given: Option<&'a ArgMatches>,
    cfg: Option<Config>,
}

impl<'a> Ctx<'a> {
    /// Reads `--config`, noting on stderr the sections `command` does not use.
    fn new(
        given: Option<&'a ArgMatches>,
        arg: &ConfigArg,
        command: &str,
        uses: &[&str],
    ) -> Result<Self> {
        let cfg = match &arg.config {
            Some(path) => {
                let c = Config::read(path)?;
                let unused = c.unused(uses);
                if !unused.is_empty() {
                    eprintln!(
                        "note: {}: {} not used by `neolung {command}`",
                        c.file,
                        unused.join(", ")
                    );
                }
                Some(c)
            }
            None => None,
        };
        Ok(Ctx { given, cfg })
    }

    /// Whether option `id` was typed on the command line (not defaulted).
    fn typed(&self, id: &str) -> bool {
        self.given
            .and_then(|m| m.try_contains_id(id).ok().filter(|&c| c).map(|_| m))
            .is_some_and(|m| m.value_source(id) == Some(ValueSource::CommandLine))
    }

    /// The command line's `value` if typed, else the file's, else `value` (the default).
    fn pick<T>(&self, id: &str, value: T, from_file: Option<T>) -> T {
        match from_file {
            Some(v) if !self.typed(id) => v,
            _ => value,
        }
    }

    /// The scenario from `--scenario` or the file.
    fn scenario(&self, cli: Option<&str>) -> Result<String> {
        cli.map(str::to_string)
            .or_else(|| self.cfg.as_ref().and_then(|c| c.scenario.clone()))
            .context("no scenario: give --scenario NAME or scenario = \"NAME\" in --config")
    }

    /// Integrator options: defaults, then the file's `[solver]`, then typed tolerances.
    fn solver(&self, tol: &Tolerances) -> Result<Options> {
        let mut o = Options::with_tolerances(tol.rtol, tol.atol);
        if let Some(c) = &self.cfg {
            o = c.solver_options(o)?;
            if self.typed("rtol") {
                o.rtol = tol.rtol;
            }
            if self.typed("atol") {
                o.atol = tol.atol;
            }
        }
        o.validate()?;
        Ok(o)
    }

    /// The initial P_el: typed, else the file's, else the default.
    fn initial_pel(&self, cli: &str) -> Result<InitialPel> {
        let typed = InitialPel::parse(cli).map_err(anyhow::Error::msg)?;
        let file = match &self.cfg {
            Some(c) => c.initial()?,
            None => None,
        };
        Ok(self.pick("initial_pel", typed, file))
    }

    /// A scenario's table with the file's `[params]` and then the `--set` assignments applied.
    fn params(&self, s: Scenario, assignments: &[String]) -> Result<ParamSet> {
        let mut p = s.params();
        if let Some(c) = &self.cfg {
            for (id, v) in c.overrides()? {
                p.set(id, v)
                    .map_err(|e| c.error(id.name(), format!("for scenario {s}: {e}")))?;
            }
        }
        apply_assignments(&mut p, assignments)?;
        Ok(p)
    }
}

fn apply_assignments(p: &mut ParamSet, assignments: &[String]) -> Result<()> {
    let mut seen = Vec::new();
    for a in assignments {
        let id = p
            .apply_assignment(a)
            .with_context(|| format!("in --set {a}"))?;
        if seen.contains(&id) {
            bail!("parameter {id} is set twice with --set");
        }
        seen.push(id);
    }
    Ok(())
}

fn cmd_simulate(a: SimulateArgs, given: Option<&ArgMatches>) -> Result<()> {
    let outputs = [&a.csv, &a.recording, &a.breaths_out];
    files::refuse_existing(outputs.into_iter().flatten().map(PathBuf::as_path), a.force)?;
    if let Some(m) = models::named(&a.model)? {
        let lung = [
            "breathing",
            "waveform",
            "inspiratory_fraction",
            "period_cv",
            "amplitude_cv",
            "sighs",
            "recording",
            "noise",
            "breaths_out",
            "seed",
            "config",
        ];
        models::lung_only(given, &lung, &a.model)?;
        let pel = models::initial_pel(given, &a.initial_pel, &a.model)?;
        return models::cmd_simulate(m, &a, &tolerance_options(&a.tol)?, pel);
    }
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
        let (waveform, phi) = breathing::waveform(&a.waveform, Some(a.inspiratory_fraction))?;
        return breathing::simulate_breathing(breathing::SimulateInput {
            scenario: *s,
            params: ctx.params(*s, &a.set)?,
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
            grid: cfg.grid()?,
            solver: cfg.solver.clone(),
            csv: a.csv.as_deref(),
            recording: a.recording.as_deref(),
            noise: a.noise,
            breaths_out: a.breaths_out.as_deref(),
            json: a.json,
        });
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
        let text = breathing::recording_text(t, &sim.states, &sim.outputs, frc, a.noise, a.seed)?;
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

/// Sets `key` of a JSON object (a no-op on any other value, where `v[key] = …` would panic).
pub(crate) fn set(v: &mut Value, key: &str, value: Value) {
    if let Some(o) = v.as_object_mut() {
        o.insert(key.to_string(), value);
    }
}

/// The CSV of `neolung simulate --csv`: one row per scenario and output time.
pub(crate) fn simulation_csv(sims: &[Simulation], dt: f64) -> String {
    let mut s = String::from(SERIES_HEADER);
    for sim in sims {
        for ((t, y), o) in sim.t.iter().zip(&sim.states).zip(&sim.outputs) {
            series_row(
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

/// The header of [`series_row`]'s rows.
pub(crate) const SERIES_HEADER: &str =
    "scenario,t,Vdot,Vc,Pel,Pve,Ppl,Pmus,VA,Vcw,PA,Pldyn,Pcw,Pc,volume\n";

/// One row of a simulation's CSV: states, algebraic outputs and the volume relative to `frc`.
pub(crate) fn series_row(
    s: &mut String,
    scenario: Scenario,
    t: &str,
    y: &[f64; 4],
    o: &neolung::models::lung::model::Algebraic<f64>,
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

/// The JSON object of one simulation (`neolung simulate --json`).
pub(crate) fn simulation_json(sim: &Simulation) -> Value {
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

/// The integrator statistics as a JSON object (without wall time).
pub(crate) fn stats_json(st: &neolung::ode::Stats) -> Value {
    serde_json::to_value(st).unwrap_or(Value::Null)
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

fn cmd_reproduce(a: ReproduceArgs, given: Option<&ArgMatches>) -> Result<()> {
    // The reproduction runs the paper's scenarios and settings; a file only says where and how
    // much.
    let ctx = Ctx::new(given, &a.config, "reproduce", &["[reproduce]"])?;
    let section = ctx
        .cfg
        .as_ref()
        .and_then(|c| c.reproduce.clone())
        .unwrap_or_default();
    let summary = reproduce(&ReproduceOptions {
        out: ctx.pick("out", a.out.clone(), section.out.map(PathBuf::from)),
        quick: a.quick || (!ctx.typed("quick") && section.quick == Some(true)),
    })?;
    eprintln!("wrote {}", summary.report_path.display());
    for f in &summary.figures {
        eprintln!("wrote {}", f.display());
    }
    for (stage, secs) in &summary.stages {
        eprintln!("  {stage}: {secs:.3} s");
    }
    Ok(())
}

fn cmd_scenarios(as_json: bool, config: &ConfigArg, given: Option<&ArgMatches>) -> Result<()> {
    use neolung::models::lung::params::{DERIVED, PARAMS};
    let ctx = Ctx::new(given, config, "scenarios", &["scenario", "[params]"])?;
    // With a configuration: the table it gives, for checking a patient file.
    let configured = match &ctx.cfg {
        Some(c) => {
            let name = ctx.scenario(None)?;
            let s = Scenario::from_name(&name)?;
            Some((s, ctx.params(s, &[])?, c.file.clone()))
        }
        None => None,
    };
    if as_json {
        let mut v = neolung::report::json::scenarios();
        let configured = configured.as_ref().map(|(s, p, file)| {
            json!({
                "file": file,
                "scenario": s.name(),
                "params": neolung::models::lung::params::ParamId::ALL.iter().map(|&id| json!({
                    "name": id.name(), "value": p.get(id), "scenario_value": s.params().get(id),
                })).collect::<Vec<_>>(),
            })
        });
        set(&mut v, "configured", json!(configured));
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!("Scenarios (Table vary):");
    for s in Scenario::ALL {
        let o: Vec<String> = s
            .overrides()
            .iter()
            .map(|(p, v)| format!("{p}={v}"))
            .collect();
        println!(
            "  {:<11} {:<20} {}  initial P_el {}",
            s.name(),
            s.label(),
            o.join(" "),
            s.published_pel0()
        );
    }
    println!("\nParameters (paper units; nominal = Table SSparams, scenario values of high-none):");
    println!(
        "  {:<7} {:<9} {:<13} {:>9}  {:<10} description",
        "name", "symbol", "unit", "nominal", "role"
    );
    for p in PARAMS.iter() {
        let role = match p.role {
            neolung::models::lung::params::Role::Fixed => "fixed",
            neolung::models::lung::params::Role::Analysed => "analysed",
            neolung::models::lung::params::Role::Condition => "condition",
        };
        println!(
            "  {:<7} {:<9} {:<13} {:>9}  {:<10} {}",
            p.name, p.symbol, p.unit, p.nominal, role, p.description
        );
    }
    println!("\nDerived (not settable):");
    for (n, sym, unit, formula) in DERIVED {
        println!("  {n:<7} {sym:<9} {unit:<13} {formula}");
    }
    if let Some((s, p, file)) = &configured {
        println!("\n{file}: scenario {s} with its overrides (paper units):");
        for id in neolung::models::lung::params::ParamId::ALL {
            let (v, base) = (p.get(id), s.params().get(id));
            let mark = if v == base { "" } else { "  (changed)" };
            println!("  {:<7} {v:>10}{mark}", id.name());
        }
    }
    Ok(())
}
