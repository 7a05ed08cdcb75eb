//! `neolung fit` and `neolung profile` of any model.
// Printing indexes per-parameter vectors of one summary row by its own parameter positions.
#![allow(clippy::indexing_slicing)]

use super::common::{ConfigArg, Ctx, Tolerances, progress, verdict_options, with_verdict};
use super::print::{print_fit_table, print_profiles, print_remedies, print_verdict, save_profiles};
use anyhow::{Context, Result, bail};
use clap::ArgMatches;
use neolung::data::Recording;
use neolung::data::channels::ChannelMap;
use neolung::data::exclude::Exclusions;
use neolung::fit::baseline::Baseline;
use neolung::fit::lm::{Loss, Status};
use neolung::fit::profile::{Profile, ProfileOptions};
use neolung::fit::{JacobianKind, LmVariant, Noise};
use neolung::model::{Dispatch, StateCount};
use neolung::models::analysis::AnalysisError;
use neolung::models::breathed::Breathable;
use neolung::models::catalogue::Catalogued;
use neolung::models::fitting::{self, FitData, FitOptions, Fitted, Start};
use neolung::models::verdict::{Identifiability, identifiability};
use neolung::ode::Options;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub(super) struct FitArgs {
    /// The model: `lung` (the seed paper's, default), `foster` (treated/deficient lung under
    /// CPAP) or `taa` (thoraco-abdominal asynchrony); see `neolung scenarios --model NAME`.
    #[arg(long, default_value = "lung")]
    pub(super) model: String,
    /// A problem file (TOML): several conditions fitted jointly, shared and per-condition
    /// parameters (see docs/problems.md).
    #[arg(long, value_name = "FILE.toml", conflicts_with_all = [
        "scenario", "params", "noise", "noise_kind", "seed", "start", "jacobian", "data",
        "window", "set", "initial_pel", "solver", "breathing", "waveform", "loss", "loss_scale", "exclude",
        "volume_baseline", "channels", "exclude_annotations", "inspiratory_fraction", "warmup", "min_apnea",
    ])]
    pub(super) problem: Option<PathBuf>,
    /// Scenario (its conditions, nominal values and initial P_el).
    #[arg(long)]
    pub(super) scenario: Option<String>,
    /// Fitted parameters (comma-separated; each one the model analyses). Default: the lung's
    /// μ_est (gamma,k,Rum,Rumult,Amus,dw), foster's mechanics with A_mus; taa's are named.
    #[arg(long)]
    pub(super) params: Option<String>,
    /// Pseudo-data noise level (fraction), when no --data is given.
    #[arg(long, default_value_t = 0.02)]
    pub(super) noise: f64,
    /// Noise scaling: `additive` (σ = level·max|y|) or `proportional` (σ = level·|y|).
    #[arg(long, default_value = "additive")]
    pub(super) noise_kind: String,
    /// Seed of the pseudo-data noise and of the perturbed start.
    #[arg(long, default_value_t = 2019)]
    pub(super) seed: u64,
    /// Start: `nominal`, `perturbed` (each × U(0.5, 1.5)) or NAME=VALUE,... (others nominal).
    /// Default: perturbed for pseudo-data, nominal for --data.
    #[arg(long)]
    pub(super) start: Option<String>,
    /// Jacobian: `ad` (exact) or `fd` (the paper's forward differences).
    #[arg(long, default_value = "ad")]
    pub(super) jacobian: String,
    /// Fit a recording: a CSV file (columns t [s], flow [ml/s] and any of ppl [cmH2O], vrc,
    /// vab, volume [ml]) or an EDF/EDF+ file (see --channels).
    #[arg(long)]
    pub(super) data: Option<PathBuf>,
    /// The fitted time window of a recording, `A,B` (s): samples with A ≤ t < B. Default: the
    /// model's, breaths 3 and 4 (the lung's 2,4); a breath-by-breath fit takes the whole
    /// recording.
    #[arg(long)]
    pub(super) window: Option<String>,
    /// A stretch `T0,T1` (s) left out of the residuals (an artefact), repeatable; the model
    /// still runs through it.
    #[arg(long, value_name = "T0,T1")]
    pub(super) exclude: Vec<String>,
    /// The channels of an EDF/EDF+ recording that are its signals: SIGNAL=LABEL[UNIT],...
    /// (flow, ppl, vrc, vab, volume; a unit in brackets overrides the file's). Default: the
    /// channels labelled with the signals' names.
    #[arg(long, value_name = "SIGNAL=LABEL,...")]
    pub(super) channels: Option<String>,
    /// Leave out, as --exclude does, the stretch of every EDF+ annotation whose text contains
    /// TEXT (without case).
    #[arg(long, value_name = "TEXT")]
    pub(super) exclude_annotations: Vec<String>,
    /// Override a fixed parameter: NAME=VALUE (repeatable).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub(super) set: Vec<String>,
    #[command(flatten)]
    pub(super) tol: Tolerances,
    /// Initial P_el: `published`, `frc` or a value in cmH2O (foster and taa: `frc`, their
    /// static balance and default, or a value).
    #[arg(long, default_value = "published")]
    pub(super) initial_pel: String,
    /// Print JSON.
    #[arg(long)]
    pub(super) json: bool,
    /// The LM: `scaled` (Moré-scaled, projected active set) or `paper` (ALGORITHMS.md's).
    #[arg(long, default_value = "scaled")]
    pub(super) solver: String,
    /// The loss of each residual: `linear` (least squares), or `huber`, `soft-l1` or `cauchy`
    /// (robust, as scipy's least_squares applies them), so that an artefact does not pull the fit.
    #[arg(long, default_value = "linear")]
    pub(super) loss: String,
    /// A robust loss's scale, in noise SDs (each signal's estimated from its second differences).
    #[arg(long, default_value_t = neolung::fit::DEFAULT_LOSS_SCALE)]
    pub(super) loss_scale: f64,
    /// The baseline fitted under a recorded volume, with its SEs: `linear` (an offset and a
    /// drift, what a volume integrated from flow needs), `offset` or `none`.
    #[arg(long, default_value = "linear")]
    pub(super) volume_baseline: String,
    /// Also compute the profile likelihood of each fitted parameter (what `neolung profile` does).
    #[arg(long)]
    pub(super) profile: bool,
    /// Profile only these fitted parameters (comma-separated; default all fitted).
    #[arg(long, value_name = "LIST")]
    pub(super) profile_params: Option<String>,
    /// Profile the fitted parameters and classify each (identifiable, one-sided,
    /// non-identifiable), naming the combination the data fix where one is not identifiable.
    #[arg(long)]
    pub(super) identifiability: bool,
    /// Simultaneous 95 % profile intervals: the threshold χ²_q,0.95 of the q parameters
    /// profiled (all q intervals hold at once), in place of χ²₁,₀.₉₅ (each alone).
    #[arg(long)]
    pub(super) simultaneous: bool,
    /// The widest profile interval, relative to the estimate, that counts as identifiable
    /// (with --identifiability; 0.4: ±20 %, the 95 % interval of a relative SE of 10 %).
    #[arg(long, default_value_t = 0.4, value_name = "W")]
    pub(super) max_relative_width: f64,
    /// Write the profiles' figure to STEM.svg and STEM.png.
    #[arg(long, value_name = "STEM")]
    pub(super) plot: Option<PathBuf>,
    /// Breathing of a recording: `regular` (the paper's sine, default), `detect` (breaths found
    /// in the flow) or a CSV file of marked breaths (`onset`, optional `amplitude`).
    #[arg(long, default_value = "regular")]
    pub(super) breathing: String,
    /// The muscle-pressure waveform of `--breathing detect|FILE`: sine, parabolic-exponential,
    /// linear-exponential, half-sine-linear, auto (the first three fitted, the one of least BIC
    /// kept), or spline[:K] (a shape of K control values shared by every breath, fitted with the
    /// mechanics; K = 6 by default, 2 … 16).
    #[arg(long, default_value = "sine")]
    pub(super) waveform: String,
    /// Fix the inspiratory fraction φ (default: fitted, from 0.4, for the non-sine waveforms).
    #[arg(long)]
    pub(super) inspiratory_fraction: Option<f64>,
    /// Breath durations of warm-up from the static balance before the first onset.
    #[arg(long, default_value_t = 3.0)]
    pub(super) warmup: f64,
    /// The shortest pause (s) that `--breathing detect|FILE` reports as an apnea.
    #[arg(long, default_value_t = 3.0)]
    pub(super) min_apnea: f64,
    #[command(flatten)]
    pub(super) config: ConfigArg,
}

impl FitArgs {
    /// `--identifiability`'s widest identifiable relative interval, if asked for.
    pub(super) fn verdict_width(&self) -> Option<f64> {
        self.identifiability.then_some(self.max_relative_width)
    }

    /// How the profiles are walked: `--simultaneous` or pointwise.
    pub(super) fn profile_options(&self) -> ProfileOptions {
        let mut o = ProfileOptions::default();
        o.simultaneous = self.simultaneous;
        o
    }

    /// `--max-relative-width`, checked before anything is fitted.
    pub(super) fn check_verdict(&self) -> Result<()> {
        let w = self.max_relative_width;
        if !(w.is_finite() && w > 0.0) {
            bail!("--max-relative-width {w}: the widest identifiable interval must be > 0");
        }
        Ok(())
    }
}

/// `--jacobian`, its name in the message.
pub(super) fn parse_jacobian(s: &str) -> Result<JacobianKind> {
    JacobianKind::from_name(s)
        .map_err(|_| anyhow::anyhow!("--jacobian '{}' must be 'ad' or 'fd'", s.trim()))
}

/// `--noise-kind`, its name in the message.
pub(super) fn parse_noise_kind(s: &str) -> Result<Noise> {
    Noise::from_name(s).map_err(|_| {
        anyhow::anyhow!(
            "--noise-kind '{}' must be 'additive' or 'proportional'",
            s.trim()
        )
    })
}

pub(super) fn check_level(level: f64) -> Result<()> {
    if !(level.is_finite() && (0.0..1.0).contains(&level)) {
        bail!("noise level {level} must lie in [0, 1)");
    }
    Ok(())
}

/// `fit` and `profile` (`profile`) of any model: the configuration file's `model`, else
/// `--model`.
pub(super) fn cmd_fit(a: FitArgs, given: Option<&ArgMatches>, profile: bool) -> Result<()> {
    let uses = [
        "scenario",
        "initial_pel",
        "[params]",
        "[solver]",
        "[time]",
        "[fit]",
    ];
    let ctx = Ctx::any(given, &a.config, "fit", &uses)?;
    neolung::for_model!(ctx.model(&a.model)?, M, N => fit_with::<M, N>(&a, &ctx, profile),
        other => bail!("unknown --model '{other}': lung, foster or taa"))
}

/// `fit --problem FILE` of any model: the file's `model`, or `--model` where typed.
pub(super) fn cmd_fit_problem(
    a: FitArgs,
    path: &Path,
    given: Option<&ArgMatches>,
    profile: bool,
) -> Result<()> {
    let ctx = Ctx::any(given, &a.config, "fit", &["[solver]"])?;
    super::problem::fit(super::problem::ProblemInput {
        path,
        model: ctx.typed("model").then_some(a.model.as_str()),
        solver: {
            let mut o = ctx.solver(&a.tol)?;
            o.sens_error_control = false;
            o
        },
        json: a.json,
        profile: profile || a.profile || a.identifiability,
        profile_params: a.profile_params.as_deref(),
        plot: a.plot.as_deref(),
        identifiability: a.verdict_width(),
        profile_options: a.profile_options(),
    })
}

/// One scenario of `M` fitted as the command line and the configuration file say: regular
/// (pseudo-data or a recording on a window) or breath by breath (`--breathing`).
fn fit_with<M: Breathable<N>, const N: usize>(
    a: &FitArgs,
    ctx: &Ctx<'_>,
    profile: bool,
) -> Result<()>
where
    StateCount<N>: Dispatch,
{
    let file_fit = (ctx.cfg.as_ref())
        .and_then(|c| c.fit.clone())
        .unwrap_or_default();
    let s = M::table().scenario(&ctx.scenario(a.scenario.as_deref())?)?;
    let initial = ctx.initial_value(&a.initial_pel)?;
    let model: M = ctx.condition::<M, N>(s, &a.set, initial.as_ref())?;
    let mut opts = FitOptions::default();
    opts.jacobian =
        parse_jacobian(&ctx.pick("jacobian", a.jacobian.clone(), file_fit.jacobian.clone()))?;
    opts.lm_variant = LmVariant::from_name(&a.solver)?;
    (opts.loss, opts.loss_scale) = loss_of(a)?;
    opts.volume_baseline = volume_baseline_of(a)?;
    opts.integrator = {
        let mut o = ctx.solver(&a.tol)?;
        o.sens_error_control = false;
        o
    };
    if a.breathing.trim() != "regular" {
        let how = (opts.jacobian, opts.integrator.clone(), opts.lm_variant);
        let input = breathing_input(a, s.name, how, profile)?;
        return super::breathing::fit_breathing(input, &model);
    }
    let breathing = ["waveform", "inspiratory_fraction", "warmup", "min_apnea"];
    if let Some(id) = breathing.iter().find(|id| ctx.typed(id)) {
        bail!(
            "--{} applies to --breathing detect|FILE (a breath-by-breath fit's options need --breathing)",
            id.replace('_', "-")
        );
    }
    let fitted = fitted_params::<M, N>(a, &file_fit)?;
    let data = fit_data::<M, N>(a, ctx, &file_fit, &model, fitted.len())?;
    opts.seed = ctx.pick("seed", a.seed, file_fit.seed);
    (opts.start, opts.start_at) = start_of::<M, N>(a, ctx, &file_fit, &fitted)?;
    opts.bounds = (file_fit.bounds.iter())
        .map(|(name, [lo, hi])| Ok((M::table().index(name)?, *lo, *hi)))
        .collect::<Result<_>>()?;
    let f = fitting::fit(&model, &fitted, &data, &opts).map_err(|e| in_file(ctx, e))?;
    let profiles = profiles_of(a, profile, &model, &f)?;
    let verdict = match (a.verdict_width(), &profiles) {
        (Some(width), Some(p)) => {
            let pb = progress(1, "checking the combinations");
            let v = identifiability(&model, s.name, &f, p, &verdict_options(width));
            pb.finish_and_clear();
            Some(v.context("--identifiability")?)
        }
        _ => None,
    };
    let classes = verdict.as_ref().map(|v| &v.verdict);
    save_profiles(a.plot.as_deref(), profiles.as_deref(), &f.result, classes)?;
    let shown = Shown {
        profiles: profiles.as_deref(),
        verdict: verdict.as_ref(),
    };
    print_fit(M::NAME, s.name, &f, &shown, a.json)?;
    match (&f.result.status, f.result.converged) {
        (_, true) => Ok(()),
        (Status::ModelFailure(why), false) => bail!("the fit did not converge: {why}"),
        (status, false) => bail!("the fit did not converge: {}", status.name()),
    }
}

/// A fit's error, a refused set-up placed in the configuration file's `[fit]` (where bounds and
/// start values other than `--start`'s come from).
fn in_file(ctx: &Ctx<'_>, e: AnalysisError) -> anyhow::Error {
    match (&ctx.cfg, &e) {
        (Some(c), AnalysisError::Setup(_)) => {
            anyhow::Error::new(e).context(format!("{} [fit]", c.file))
        }
        _ => e.into(),
    }
}

/// The fitted parameters: `--params`, else the file's `[fit] params`, else the model's default
/// (the lung's μ_est); a model without one asks for them.
fn fitted_params<M: Catalogued<N>, const N: usize>(
    a: &FitArgs,
    file_fit: &neolung::config::FitSection,
) -> Result<Vec<usize>> {
    let (list, from) = match (&a.params, &file_fit.params) {
        (Some(list), _) => (Some(list.clone()), "--params"),
        (None, Some(names)) => (Some(names.join(",")), "[fit] params"),
        (None, None) => (None, "--params"),
    };
    fitting::fitted_or_default::<M, N>(list.as_deref()).with_context(|| match &list {
        Some(list) => format!("in {from} {list}"),
        None => from.to_string(),
    })
}

/// The data: `--data FILE` on `--window` (else the file's, else the model's: breaths 3 and
/// 4), or pseudo-data (`--noise`, `--noise-kind`).
fn fit_data<M: Catalogued<N>, const N: usize>(
    a: &FitArgs,
    ctx: &Ctx<'_>,
    file_fit: &neolung::config::FitSection,
    model: &M,
    fitted: usize,
) -> Result<FitData> {
    let Some(path) = &a.data else {
        if ctx.typed("window") {
            bail!(
                "--window applies to a recording (--data FILE): pseudo-data lie on the model's window"
            );
        }
        if !a.exclude.is_empty() || !a.exclude_annotations.is_empty() || a.channels.is_some() {
            bail!(
                "--exclude, --exclude-annotations and --channels apply to a recording (--data FILE)"
            );
        }
        let noise = parse_noise_kind(&a.noise_kind)?;
        let level = noise_level(a, ctx, file_fit)?;
        return Ok(FitData::Pseudo { level, noise });
    };
    let file = path.display().to_string();
    let (rec, annotated) = read_data(path, &channels_of(a)?, &a.exclude_annotations)?;
    let file_window = (ctx.cfg.as_ref())
        .and_then(|c| c.time.as_ref()?.window)
        .map(|[x, y]| (x, y));
    let window = match &a.window {
        Some(text) => Some(parse_window(text)?),
        None => file_window,
    };
    let excluded = [exclusions_of(a)?, annotated].concat();
    let rec = rec.without(&Exclusions::of(excluded, &rec).with_context(|| file.clone())?);
    let data = FitData::recorded(model, &rec, &file, fitted, window)?;
    if let FitData::Recorded(o) = &data {
        note_unused(&file, &o.unused);
    }
    Ok(data)
}

/// The start: `--start` (nominal, perturbed or NAME=VALUE,...; perturbed for pseudo-data,
/// nominal for a recording by default), then the file's `[fit] start` where `--start` is not
/// typed.
fn start_of<M: Catalogued<N>, const N: usize>(
    a: &FitArgs,
    ctx: &Ctx<'_>,
    file_fit: &neolung::config::FitSection,
    fitted: &[usize],
) -> Result<(Start, Vec<(usize, f64)>)> {
    let default = if a.data.is_some() {
        "nominal"
    } else {
        "perturbed"
    };
    let table = M::table();
    let mut values = table.nominal();
    let mut at = Vec::new();
    let start = match a.start.as_deref().unwrap_or(default).trim() {
        "nominal" => Start::Nominal,
        "perturbed" => Start::Perturbed,
        list => {
            for item in list.split(',').filter(|s| !s.trim().is_empty()) {
                let i = (table.assign(&mut values, item))
                    .with_context(|| format!("in --start {item}"))?;
                if !fitted.contains(&i) {
                    bail!(
                        "--start sets {}, which is not among the fitted parameters",
                        table.names()[i]
                    );
                }
                at.push((i, values[i]));
            }
            Start::Nominal
        }
    };
    if !ctx.typed("start") {
        for (name, v) in &file_fit.start {
            at.push((table.index(name)?, *v));
        }
    }
    Ok((start, at))
}

/// The pseudo-data's noise level: `--noise` typed, else the file's single level, else the default.
fn noise_level(a: &FitArgs, ctx: &Ctx<'_>, file_fit: &neolung::config::FitSection) -> Result<f64> {
    let file_noise = file_fit
        .noise
        .as_ref()
        .and_then(|n| match n.levels().as_slice() {
            [one] => Some(*one),
            _ => None,
        });
    let level = ctx.pick("noise", a.noise, file_noise);
    check_level(level)?;
    Ok(level)
}

/// Whether profiles are asked for (`--profile` or `neolung profile`); `--plot` and
/// `--profile-params` without them are refused.
pub(super) fn profiles_wanted(a: &FitArgs, profile: bool) -> Result<bool> {
    let wanted = profile || a.profile || a.identifiability;
    if !wanted && (a.plot.is_some() || a.profile_params.is_some() || a.simultaneous) {
        bail!("--plot, --profile-params and --simultaneous need --profile (or `neolung profile`)");
    }
    Ok(wanted)
}

/// The profiles of a fit when asked for (`--profile` or `neolung profile`; a fit whose model
/// failed has no optimum to profile), the figure written if `--plot`.
fn profiles_of<M: Catalogued<N>, const N: usize>(
    a: &FitArgs,
    profile: bool,
    model: &M,
    f: &Fitted,
) -> Result<Option<Vec<Profile>>>
where
    StateCount<N>: Dispatch,
{
    let failed = matches!(f.result.status, Status::ModelFailure(_));
    if !profiles_wanted(a, profile)? || failed {
        return Ok(None);
    }
    let which = match &a.profile_params {
        Some(list) => M::table().parse_list(list).context("--profile-params")?,
        None => Vec::new(),
    };
    let pb = progress(1, "profiles");
    let out =
        fitting::profile(model, f, &which, &a.profile_options()).context("--profile-params")?;
    pb.finish_and_clear();
    Ok(Some(out))
}

/// What a fit shows beside its estimates.
struct Shown<'a> {
    profiles: Option<&'a [Profile]>,
    verdict: Option<&'a Identifiability>,
}

/// A fit's JSON (with its profiles and verdict) or its readable table.
fn print_fit(model: &str, scenario: &str, f: &Fitted, shown: &Shown<'_>, json: bool) -> Result<()> {
    if json {
        let mut v = neolung::report::json::fitted(model, scenario, f);
        if let Some(p) = shown.profiles {
            v = neolung::report::json::with_profiles(v, p);
        }
        if let Some(verdict) = shown.verdict {
            v = with_verdict(v, verdict)?;
        }
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    let r = &f.result;
    let state = if r.converged {
        "converged"
    } else {
        "unconverged"
    };
    let what = match model {
        "lung" => scenario.to_string(),
        _ => format!("{model} {scenario}"),
    };
    println!(
        "{state} fit of {what} ({} Jacobian, {} samples): {} after {} iterations, cost {:.6e}, ‖pg‖ {:.2e}, {:.3} s",
        f.spec.jacobian.name(),
        f.data.t.len(),
        r.status.name(),
        r.iterations,
        r.cost,
        r.gradient_norm,
        r.wall_seconds
    );
    print!("{}", super::print::loss_line(&f.spec));
    print_fit_table(r);
    if let Some(p) = shown.profiles {
        print_profiles(p);
    }
    if let Some(v) = shown.verdict {
        print_verdict(&v.verdict);
        if let Some(r) = &v.remedies {
            print_remedies(r);
        }
    }
    Ok(())
}

/// `--volume-baseline`, checked.
pub(super) fn volume_baseline_of(a: &FitArgs) -> Result<Baseline> {
    Baseline::from_name(a.volume_baseline.trim()).context("--volume-baseline")
}

/// `--loss` and `--loss-scale`, checked.
pub(super) fn loss_of(a: &FitArgs) -> Result<(Loss, f64)> {
    let loss = Loss::from_name(&a.loss).context("--loss")?;
    if !(a.loss_scale.is_finite() && a.loss_scale > 0.0) {
        bail!("--loss-scale {} must be > 0 (noise SDs)", a.loss_scale);
    }
    Ok((loss, a.loss_scale))
}

/// What `fit --breathing detect|FILE` was given: the window only where typed (else the whole
/// recording), the parameters only where typed (else the model's defaults).
pub(super) fn breathing_input<'a>(
    a: &'a FitArgs,
    scenario: &'a str,
    (jacobian, solver, method): (JacobianKind, Options, neolung::fit::LmVariant),
    profile: bool,
) -> Result<super::breathing::FitInput<'a>> {
    if !(a.warmup.is_finite() && (0.0..=20.0).contains(&a.warmup)) {
        bail!("--warmup {} must lie in 0 … 20 breaths", a.warmup);
    }
    let auto = a.waveform.trim() == "auto";
    let name = if auto { "sine" } else { a.waveform.as_str() };
    let (waveform, phi) = super::breathing::waveform(name, a.inspiratory_fraction)?;
    let window = a.window.as_deref().map(parse_window).transpose()?;
    Ok(super::breathing::FitInput {
        scenario,
        source: &a.breathing,
        waveform,
        auto,
        phi,
        warmup: a.warmup,
        min_apnea: a.min_apnea,
        loss: loss_of(a)?,
        volume_baseline: volume_baseline_of(a)?,
        exclude: exclusions_of(a)?,
        channels: channels_of(a)?,
        exclude_annotations: &a.exclude_annotations,
        params: a.params.as_deref(),
        data: a.data.as_deref(),
        window,
        jacobian,
        solver,
        method,
        json: a.json,
        profile: profiles_wanted(a, profile)?,
        profile_params: a.profile_params.as_deref(),
        plot: a.plot.as_deref(),
        identifiability: a.verdict_width(),
        profile_options: a.profile_options(),
    })
}

fn parse_window(text: &str) -> Result<(f64, f64)> {
    parse_pair(text, "--window")
}

/// `A,B` in seconds, for option `flag`.
fn parse_pair(text: &str, flag: &str) -> Result<(f64, f64)> {
    text.split_once(',')
        .and_then(|(x, y)| Some((x.trim().parse::<f64>().ok()?, y.trim().parse::<f64>().ok()?)))
        .with_context(|| format!("{flag} '{text}' must be A,B in seconds"))
}

/// Every `--exclude T0,T1`.
pub(super) fn exclusions_of(a: &FitArgs) -> Result<Vec<(f64, f64)>> {
    a.exclude
        .iter()
        .map(|t| parse_pair(t, "--exclude"))
        .collect()
}

/// `--channels`, parsed.
pub(super) fn channels_of(a: &FitArgs) -> Result<ChannelMap> {
    Ok(ChannelMap::parse(a.channels.as_deref().unwrap_or(""))?)
}

/// The recording at `path` (an EDF file's signals from the channels `channels` names), noting
/// the columns it ignores, and the stretches of its annotations that contain any of `patterns`.
pub(super) fn read_data(
    path: &Path,
    channels: &ChannelMap,
    patterns: &[String],
) -> Result<(Recording, Vec<(f64, f64)>)> {
    let file = path.display().to_string();
    let rec = Recording::read_with(path, channels)?;
    if !rec.ignored_columns.is_empty() {
        eprintln!(
            "note: {file}: ignoring columns {}",
            rec.ignored_columns.join(", ")
        );
    }
    let mut stretches = Vec::new();
    for p in patterns {
        let found = rec.annotated(&file, p)?;
        if found.is_empty() {
            eprintln!("note: {file}: no annotation contains '{p}'; nothing excluded for it");
        }
        stretches.extend(found);
    }
    Ok((rec, stretches))
}

/// Says which recorded signals the model does not observe (and so does not fit).
pub(super) fn note_unused(file: &str, unused: &[&str]) {
    if !unused.is_empty() {
        eprintln!(
            "note: {file}: not observed by this model, not fitted: {}",
            unused.join(", ")
        );
    }
}
