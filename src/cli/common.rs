//! What every subcommand shares: the tolerances, the configuration file merged with the
//! command line ([`Ctx`]), journals of long runs, and JSON helpers. It imports nothing else of
//! the command line, so every command may use it.

use anyhow::{Context, Result, bail};
use clap::ArgMatches;
use clap::parser::ValueSource;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use neolung::config::Config;
use neolung::fit::profile::ProfileOptions;
use neolung::fit::verdict::{Class, Verdict, VerdictOptions};
use neolung::models::catalogue::{Catalogued, InitialPelValue};
use neolung::models::table::ScenarioDef;
use neolung::ode::Options;
use serde_json::Value;
use std::io::IsTerminal;
use std::path::PathBuf;

/// The records of a journal, one JSON per line (none if the file does not exist). A last line
/// without its newline was cut short by a hard kill: it is dropped with a note, and the journal
/// reopened for a resume drops it too ([`neolung::fsutil::open_journal`]). Any other
/// unreadable line is an error.
pub(super) fn read_journal_lines<T: serde::de::DeserializeOwned>(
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

/// The integrator tolerances every solving subcommand takes.
#[derive(clap::Args, Debug)]
pub(super) struct Tolerances {
    /// Relative tolerance.
    #[arg(long, default_value_t = 1e-8)]
    pub(super) rtol: f64,
    /// Absolute tolerance.
    #[arg(long, default_value_t = 1e-8)]
    pub(super) atol: f64,
}

/// `on` or `off`.
pub(super) fn on_off(text: &str, option: &str) -> Result<bool> {
    match text.trim().to_ascii_lowercase().as_str() {
        "on" => Ok(true),
        "off" => Ok(false),
        other => bail!("{option} '{other}': on or off"),
    }
}

/// `--config FILE.toml`, on every subcommand.
#[derive(clap::Args, Debug)]
pub(super) struct ConfigArg {
    /// A TOML file with a patient or scenario: parameter overrides, initial state, tolerances,
    /// time window, fitted parameters and bounds (options on the command line win).
    #[arg(long, value_name = "FILE.toml")]
    pub(super) config: Option<PathBuf>,
}

/// What a subcommand was given: the command line (which options were typed) and the
/// configuration file, merged with the command line winning.
pub(super) struct Ctx<'a> {
    pub(super) given: Option<&'a ArgMatches>,
    pub(super) cfg: Option<Config>,
}

impl<'a> Ctx<'a> {
    /// Reads `--config` of any model, noting on stderr the sections `command` does not use.
    pub(super) fn any(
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

    /// The model to run: `--model` if typed (it must agree with the file's), else the file's,
    /// else `cli` (the default, the lung).
    pub(super) fn model(&self, cli: &str) -> Result<String> {
        let cli = cli.trim().to_ascii_lowercase();
        match &self.cfg {
            Some(c) if self.typed("model") && c.model() != cli => bail!(
                "--model {cli}, but {} is a configuration of model {}",
                c.file,
                c.model()
            ),
            Some(c) => Ok(c.model().to_string()),
            None => Ok(cli),
        }
    }

    /// A scenario's values in model `M`'s table: the file's `[params]`, then the `--set`
    /// assignments (none twice).
    pub(super) fn values<M: Catalogued<N>, const N: usize>(
        &self,
        s: &ScenarioDef,
        assignments: &[String],
    ) -> Result<Vec<f64>> {
        scenario_values::<M, N>(s, self.cfg.as_ref(), assignments)
    }

    /// Scenario `s` of `M` with the file's `[params]` and the `--set` assignments, starting at
    /// `initial` (`None`: the model's own start).
    pub(super) fn condition<M: Catalogued<N>, const N: usize>(
        &self,
        s: &ScenarioDef,
        assignments: &[String],
        initial: Option<&InitialPelValue>,
    ) -> Result<M> {
        let values = self.values::<M, N>(s, assignments)?;
        M::condition(s.name, values, initial).with_context(|| format!("scenario {}", s.name))
    }

    /// `--initial-pel` if typed (`published`, `frc` or a value in cmH2O), else the file's,
    /// else `None` (the model's own start).
    pub(super) fn initial_value(&self, cli: &str) -> Result<Option<InitialPelValue>> {
        if !self.typed("initial_pel") {
            return Ok(self.cfg.as_ref().and_then(|c| c.initial_pel.clone()));
        }
        let text = cli.trim();
        Ok(Some(match text.parse::<f64>() {
            Ok(v) => InitialPelValue::Value(v),
            Err(_) => InitialPelValue::Keyword(text.to_string()),
        }))
    }

    /// Whether option `id` was typed on the command line (not defaulted).
    pub(super) fn typed(&self, id: &str) -> bool {
        typed(self.given, id)
    }

    /// The command line's `value` if typed, else the file's, else `value` (the default).
    pub(super) fn pick<T>(&self, id: &str, value: T, from_file: Option<T>) -> T {
        match from_file {
            Some(v) if !self.typed(id) => v,
            _ => value,
        }
    }

    /// The scenario from `--scenario` or the file.
    pub(super) fn scenario(&self, cli: Option<&str>) -> Result<String> {
        cli.map(str::to_string)
            .or_else(|| self.cfg.as_ref().and_then(|c| c.scenario.clone()))
            .context("no scenario: give --scenario NAME or scenario = \"NAME\" in --config")
    }

    /// Integrator options: defaults, then the file's `[solver]`, then typed tolerances.
    pub(super) fn solver(&self, tol: &Tolerances) -> Result<Options> {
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
}

/// A scenario's values in model `M`'s table: `cfg`'s `[params]`, then the `--set`
/// assignments (none twice).
pub(super) fn scenario_values<M: Catalogued<N>, const N: usize>(
    s: &ScenarioDef,
    cfg: Option<&Config>,
    assignments: &[String],
) -> Result<Vec<f64>> {
    let table = M::table();
    let mut values = table.scenario_values(s.name)?;
    if let Some(c) = cfg {
        for (name, &v) in &c.params {
            (table.set(&mut values, name, v))
                .map_err(|e| c.error(name, format!("for scenario {}: {e}", s.name)))?;
        }
    }
    let mut seen = Vec::new();
    for a in assignments {
        let i = table
            .assign(&mut values, a)
            .with_context(|| format!("in --set {a}"))?;
        if seen.contains(&i) {
            let name = a.split_once('=').map_or(a.as_str(), |(n, _)| n.trim());
            bail!("parameter {name} is set twice with --set");
        }
        seen.push(i);
    }
    Ok(values)
}

/// Whether option `id` was typed on the command line (not defaulted).
pub(super) fn typed(given: Option<&ArgMatches>, id: &str) -> bool {
    given.is_some_and(|m| {
        m.try_contains_id(id).unwrap_or(false)
            && m.value_source(id) == Some(ValueSource::CommandLine)
    })
}

/// Sets `key` of a JSON object (a no-op on any other value, where `v[key] = …` would panic).
pub(super) fn set(v: &mut Value, key: &str, value: Value) {
    if let Some(o) = v.as_object_mut() {
        o.insert(key.to_string(), value);
    }
}

/// The integrator statistics as a JSON object (without wall time).
pub(super) fn stats_json(st: &neolung::ode::Stats) -> Value {
    serde_json::to_value(st).unwrap_or(Value::Null)
}

/// A progress bar on a terminal, nothing when stderr is piped.
pub(super) fn progress(len: u64, what: &str) -> ProgressBar {
    if std::io::stderr().is_terminal() {
        let pb = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
        if let Ok(style) = ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} ({eta})") {
            pb.set_style(style);
        }
        pb.set_message(what.to_string());
        pb
    } else {
        ProgressBar::hidden()
    }
}

/// The keys whose values differ between two configurations.
pub(super) fn differing(a: &Value, b: &Value) -> Vec<String> {
    let keys = (a.as_object().into_iter().flatten()).chain(b.as_object().into_iter().flatten());
    let mut out: Vec<String> = Vec::new();
    for (k, _) in keys {
        if a.get(k.as_str()) != b.get(k.as_str()) && !out.contains(k) {
            out.push(k.clone());
        }
    }
    out
}

/// How a fit's verdict checks its combinations (each one's parameter held, the rest re-fitted
/// and profiled): the fit's own `check`.
pub(super) type Checker<'a> =
    dyn FnOnce(&mut Verdict, &ProfileOptions, &VerdictOptions) -> Result<()> + 'a;

/// The identifiability verdict of a fit from its profiles, its combinations checked by `check`,
/// when asked for (`--identifiability` with its widest identifiable relative interval `width`);
/// the profiles' figure written to `plot` (classified where there is a verdict).
pub(super) fn verdict_of(
    width: Option<f64>,
    r: &neolung::fit::FitResult,
    profiles: Option<&[neolung::fit::profile::Profile]>,
    check: Box<Checker<'_>>,
    plot: Option<&std::path::Path>,
) -> Result<Option<Verdict>> {
    let verdict = match (width, profiles) {
        (Some(width), Some(p)) => {
            let opts = verdict_options(width);
            let mut v = neolung::fit::verdict::verdict(r, p, &opts).context("--identifiability")?;
            let pb = progress(1, "checking the combinations");
            let mut at = ProfileOptions::default();
            at.threshold = v.threshold; // the checks at the verdict's own threshold
            check(&mut v, &at, &opts).context("--identifiability")?;
            pb.finish_and_clear();
            if v.params.iter().any(|p| p.class != Class::Identifiable) {
                eprintln!(
                    "note: what would fix it is predicted for a fit of one scenario's regular \
                     breathing; for this fit, compare candidate experiments with `neolung design`"
                );
            }
            Some(v)
        }
        _ => None,
    };
    super::print::save_profiles(plot, profiles, r, verdict.as_ref())?;
    Ok(verdict)
}

/// The verdict's options: `--max-relative-width`.
pub(super) fn verdict_options(width: f64) -> VerdictOptions {
    let mut opts = VerdictOptions::default();
    opts.max_relative_width = width;
    opts
}

/// A fit's JSON with its verdict (a [`Verdict`] or more) as `identifiability`.
pub(super) fn with_verdict(mut v: Value, verdict: &impl serde::Serialize) -> Result<Value> {
    if let Some(o) = v.as_object_mut() {
        o.insert("identifiability".into(), serde_json::to_value(verdict)?);
    }
    Ok(v)
}
