//! The `neolung` command line.

mod breathing;
mod common;
mod design;
mod files;
mod fit;
mod gsa;
mod merge;
mod output;
mod print;
mod problem;
mod reference;
mod scenarios;
mod sens;
mod simulate;
mod study;
mod sweep;

use anyhow::Result;
use clap::{ArgMatches, CommandFactory, FromArgMatches, Parser, Subcommand};
use common::{ConfigArg, Ctx};
use neolung::report::{ReproduceOptions, reproduce};
use simulate::SimulateArgs;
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
    Study(study::StudyArgs),
    /// Which data to collect: candidate experiments ranked by their exact Fisher information.
    Design(design::DesignArgs),
    /// Global sensitivity (Morris, Sobol', DGSM, repeated local) of one breath's quantities
    /// (the lung's 4th, the others' 5th) over a parameter box.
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

fn run(cli: Cli, given: Option<&ArgMatches>) -> Result<()> {
    match cli.command {
        Command::Simulate(a) => simulate::cmd_simulate(a, given),
        Command::Sensitivity(a) => sens::cmd_sensitivity(a, given),
        Command::Identify(a) => sens::cmd_identify(a, given),
        Command::Fit(a) => fit_any(a, given, false),
        Command::Profile(a) => fit_any(a, given, true),
        Command::Study(a) => study::cmd_study(a, given),
        Command::Design(a) => design::cmd_design(a),
        Command::Gsa(a) => gsa::cmd_gsa(a, given),
        Command::Merge(a) => merge::cmd_merge(a),
        Command::Reproduce(a) => cmd_reproduce(a, given),
        Command::Scenarios {
            model,
            json,
            config,
        } => scenarios::cmd_scenarios(&model, json, &config, given),
        Command::Reference => {
            print!("{}", reference::markdown(&Cli::command()));
            Ok(())
        }
    }
}

/// `fit` or `profile` (`profile`) of any model.
fn fit_any(a: fit::FitArgs, given: Option<&ArgMatches>, profile: bool) -> Result<()> {
    a.check_verdict()?;
    if let Some(path) = a.problem.clone() {
        return fit::cmd_fit_problem(a, &path, given, profile);
    }
    fit::cmd_fit(a, given, profile)
}

fn cmd_reproduce(a: ReproduceArgs, given: Option<&ArgMatches>) -> Result<()> {
    // The reproduction runs the paper's scenarios and settings; a file only says where and how
    // much.
    let ctx = Ctx::any(given, &a.config, "reproduce", &["[reproduce]"])?;
    let section = ctx
        .cfg
        .as_ref()
        .and_then(|c| c.reproduce.clone())
        .unwrap_or_default();
    let summary = reproduce(&ReproduceOptions::new(
        ctx.pick("out", a.out.clone(), section.out.map(PathBuf::from)),
        a.quick || (!ctx.typed("quick") && section.quick == Some(true)),
    ))?;
    eprintln!("wrote {}", summary.report_path.display());
    for f in &summary.figures {
        eprintln!("wrote {}", f.display());
    }
    for (stage, secs) in &summary.stages {
        eprintln!("  {stage}: {secs:.3} s");
    }
    Ok(())
}
