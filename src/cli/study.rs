//! `neolung study`: the pseudo-data study of any model (fits of many noisy data sets), its
//! journal, shards and outputs.
// Printing indexes per-parameter vectors of one summary row by its own parameter positions.
#![allow(clippy::indexing_slicing)]

use super::common::{ConfigArg, Ctx, differing, progress};
use super::fit::{check_level, parse_jacobian, parse_noise_kind};
use anyhow::{Context, Result, bail};
use clap::ArgMatches;
use neolung::fit::JacobianKind;
use neolung::fsutil::write_atomic;
use neolung::models::catalogue::Catalogued;
use neolung::models::study::{self, FitRecord, StudyConfig};
use neolung::shard::Shard;
use serde_json::{Value, json};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub(super) struct StudyArgs {
    /// The model: `lung` (default), `foster` or `taa`.
    #[arg(long, default_value = "lung")]
    model: String,
    /// Scenario name, list or `all`.
    #[arg(long, default_value = "all")]
    scenario: String,
    /// The fitted parameters (comma-separated; default the lung's μ_est, or the model's
    /// default mechanics; taa has none: name them).
    #[arg(long)]
    params: Option<String>,
    /// Noise levels (comma-separated fractions).
    #[arg(long, default_value = "0.02,0.05,0.10")]
    noise: String,
    /// Noise scaling: `additive` or `proportional`.
    #[arg(long, default_value = "additive")]
    noise_kind: String,
    /// Realizations per scenario and noise level.
    #[arg(long, default_value_t = 100)]
    realizations: usize,
    /// Seed.
    #[arg(long, default_value_t = 2019)]
    seed: u64,
    /// Jacobian: `ad`, `fd` or `both` (same data and starts).
    #[arg(long, default_value = "ad")]
    jacobian: String,
    /// One more fitted parameter (for the lung a 7th: Rsm, Cve, Ks, cc, Ku, Rsd or any analysed
    /// one).
    #[arg(long)]
    extra_param: Option<String>,
    /// The LM: `scaled` (Moré-scaled, projected active set) or `paper` (ALGORITHMS.md's).
    #[arg(long, default_value = "scaled")]
    solver: String,
    /// Worker threads.
    #[arg(long)]
    threads: Option<usize>,
    /// Write fits and summary (CSV and JSON) to DIR.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Overwrite existing output files.
    #[arg(long)]
    force: bool,
    /// Continue an interrupted study in --out DIR: keep its finished fits, run the rest.
    #[arg(long, requires = "out")]
    resume: bool,
    /// Run only shard i of N (1-based) of the (scenario, noise, realization) data sets, into
    /// --out DIR; `neolung merge` combines the shards' directories.
    #[arg(long, requires = "out", value_name = "i/N")]
    shard: Option<String>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    config: ConfigArg,
}

fn fits_csv(fits: &[FitRecord]) -> String {
    let mut s = String::from(
        "scenario,noise,realization,jacobian,param,start,estimate,lower,upper,truth,converged,status,iterations,cost,cost_true,wall_seconds,error,std_error,ci_low,ci_high\n",
    );
    for f in fits {
        match &f.result {
            Ok(r) => {
                for p in &r.params {
                    let _ = writeln!(
                        s,
                        "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},,{},{},{}",
                        f.scenario,
                        f.noise,
                        f.realization,
                        f.jacobian.name(),
                        p.name,
                        p.start,
                        p.estimate,
                        p.lower,
                        p.upper,
                        p.truth.map_or(String::new(), |t| t.to_string()),
                        r.converged,
                        r.status.name(),
                        r.iterations,
                        r.cost,
                        f.cost_true.map_or(String::new(), |c| c.to_string()),
                        r.wall_seconds,
                        p.std_error,
                        p.ci_low,
                        p.ci_high
                    );
                }
            }
            Err(e) => {
                let _ = writeln!(
                    s,
                    "{},{},{},{},,,,,,,false,error,,,{},,\"{}\",,,",
                    f.scenario,
                    f.noise,
                    f.realization,
                    f.jacobian.name(),
                    f.cost_true.map_or(String::new(), |c| c.to_string()),
                    e.message.replace('"', "'")
                );
            }
        }
    }
    s
}

fn summary_csv(rows: &[study::SummaryRow]) -> String {
    let mut s = String::from(
        "scenario,noise,jacobian,param,truth,mean,sd,mean_rel_error,fits,converged,failures,mean_iterations,mean_cost,mean_cost_true,mean_wall_seconds\n",
    );
    for r in rows {
        for k in 0..r.params.len() {
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                r.scenario,
                r.noise,
                r.jacobian.name(),
                r.params[k],
                r.truth[k],
                r.mean[k],
                r.sd[k],
                r.mean_rel_error[k],
                r.fits,
                r.converged,
                r.failures,
                r.mean_iterations,
                r.mean_cost,
                r.mean_cost_true,
                r.mean_wall_seconds
            );
        }
    }
    s
}

fn record_json(f: &FitRecord) -> Value {
    let mut v = match &f.result {
        Ok(r) => neolung::report::json::fit(r),
        Err(e) => json!({
            "converged": false, "status": "error", "error": e.message,
            "failure": {"stage": e.stage, "kind": e.kind},
        }),
    };
    super::common::set(&mut v, "scenario", json!(f.scenario));
    super::common::set(&mut v, "noise", json!(f.noise));
    super::common::set(&mut v, "realization", json!(f.realization));
    super::common::set(&mut v, "jacobian", json!(f.jacobian.name()));
    super::common::set(&mut v, "cost_true", json!(f.cost_true));
    v
}

pub(super) const STUDY_FILES: [&str; 4] = ["fits.csv", "fits.json", "summary.csv", "summary.json"];

/// The finished fits of a study in --out DIR, one JSON record per line, appended as each
/// (scenario, noise, realization) finishes: what `--resume` continues from.
const JOURNAL: &str = "journal.jsonl";
/// The configuration a journal belongs to.
pub(super) const JOURNAL_CONFIG: &str = "journal-config.json";

/// The study configuration as a resume compares it (the thread count does not change results).
pub(super) fn resumable_config(cfg: &StudyConfig) -> Result<Value> {
    let mut v = serde_json::to_value(cfg)?;
    if let Some(o) = v.as_object_mut() {
        o.remove("threads");
    }
    Ok(v)
}

/// The fits of an interrupted run in `dir`, after checking they belong to `cfg`.
fn read_journal(dir: &Path, cfg: &StudyConfig) -> Result<Vec<FitRecord>> {
    let stored = journal_config(dir).context("--resume")?;
    let now = resumable_config(cfg)?;
    if stored != now {
        bail!(
            "--resume: the study in {} was run with other settings ({}); resume it with the same options",
            dir.display(),
            differing(&stored, &now).join(", ")
        );
    }
    journal_records(dir, cfg)
}

/// The configuration stored with the journal in `dir`.
pub(super) fn journal_config(dir: &Path) -> Result<Value> {
    let path = dir.join(JOURNAL_CONFIG);
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("{} is not readable (no study there?)", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not valid JSON", path.display()))
}

/// The journaled fits in `dir`, of the study `cfg`.
pub(super) fn journal_records(dir: &Path, cfg: &StudyConfig) -> Result<Vec<FitRecord>> {
    let path = dir.join(JOURNAL);
    let lines: Vec<neolung::fit::study::FitRecord<String>> =
        super::common::read_journal_lines(&path)?;
    (lines.into_iter())
        .map(|r| study::relabel(cfg, r).with_context(|| format!("{}", path.display())))
        .collect()
}

/// Appends finished records to the journal, one line each, flushed.
struct Journal(std::sync::Mutex<std::fs::File>);

impl Journal {
    fn open(dir: &Path, cfg: &StudyConfig, resume: bool) -> Result<Journal> {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        if !resume {
            let c = serde_json::to_string_pretty(&resumable_config(cfg)?)?;
            write_atomic(&dir.join(JOURNAL_CONFIG), c.as_bytes())?;
        }
        let path = dir.join(JOURNAL);
        let file = neolung::fsutil::open_journal(&path, resume)
            .with_context(|| format!("cannot open {}", path.display()))?;
        Ok(Journal(std::sync::Mutex::new(file)))
    }

    fn append(&self, records: &[FitRecord]) {
        use std::io::Write as _;
        let mut text = String::new();
        for r in records {
            if let Ok(line) = serde_json::to_string(r) {
                text.push_str(&line);
                text.push('\n');
            }
        }
        if let Ok(mut f) = self.0.lock() {
            // One write per task keeps its records together; a failed write only costs the
            // resume of this task.
            let _ = f.write_all(text.as_bytes()).and_then(|_| f.flush());
        }
    }
}

/// Set by Ctrl-C: the study starts no new fit and keeps what it has.
static INTERRUPTED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Writes the study's records; the caller has checked that nothing is overwritten unasked.
pub(super) fn write_outputs(dir: &Path, res: &study::StudyResult) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let files = STUDY_FILES;
    let fits: Vec<Value> = res.fits.iter().map(record_json).collect();
    let contents = [
        fits_csv(&res.fits),
        serde_json::to_string_pretty(&fits)?,
        summary_csv(&res.summary),
        serde_json::to_string_pretty(&res.summary)?,
    ];
    for (f, c) in files.iter().zip(contents) {
        let p = dir.join(f);
        write_atomic(&p, c.as_bytes()).with_context(|| format!("cannot write {}", p.display()))?;
    }
    Ok(())
}

pub(super) fn cmd_study(a: StudyArgs, given: Option<&ArgMatches>) -> Result<()> {
    // The study fits pseudo-data of the scenarios' table values.
    let ctx = Ctx::any(given, &a.config, "study", &["scenario", "[fit]"])?;
    let cfg = study_config(&a, &ctx)?;
    if let Some(dir) = &a.out {
        let paths: Vec<_> = (STUDY_FILES.iter().chain([&JOURNAL]))
            .map(|f| dir.join(f))
            .collect();
        super::files::refuse_existing(paths.iter().map(|p| p.as_path()), a.force || a.resume)?;
    }
    let res = run_study(&cfg, &a)?;
    let failures = res.fits.iter().filter(|f| f.result.is_err()).count();
    if let (Some(dir), true) = (&a.out, cfg.shard.count > 1) {
        println!(
            "shard {}: {} fits in {:.2} s ({failures} failed), journaled in {}; when every shard is done, combine them with `neolung merge DIR... --out OUT`",
            cfg.shard,
            res.fits.len(),
            res.wall_seconds,
            dir.join(JOURNAL).display()
        );
        if failures > 0 {
            bail!(
                "{failures} of {} fits of this shard failed (their reasons are in the journal)",
                res.fits.len()
            );
        }
        return Ok(());
    }
    finish_study(&res, a.out.as_deref(), a.json)
}

/// The noise levels of `--noise` (or the configuration's).
fn study_levels(
    a: &StudyArgs,
    ctx: &Ctx<'_>,
    file_fit: &neolung::config::FitSection,
) -> Result<Vec<f64>> {
    let mut levels = Vec::new();
    for item in a.noise.split(',').filter(|s| !s.trim().is_empty()) {
        let v: f64 = item
            .trim()
            .parse()
            .with_context(|| format!("--noise '{item}' is not a number"))?;
        check_level(v)?;
        levels.push(v);
    }
    if let Some(n) = &file_fit.noise
        && !ctx.typed("noise")
    {
        levels = n.levels();
    }
    if levels.is_empty() {
        bail!("--noise lists no levels");
    }
    Ok(levels)
}

/// The fitted parameters: `--params`, the configuration's, or the model's default; then
/// `--extra-param`.
fn study_fitted(
    a: &StudyArgs,
    ctx: &Ctx<'_>,
    model: &str,
    default: Option<Vec<String>>,
) -> Result<Vec<String>> {
    let from_file = (ctx.cfg.as_ref())
        .and_then(|c| c.fit.as_ref()?.params.clone())
        .map(|list| canonical_names(model, &list))
        .transpose()?;
    let typed = (a.params.as_deref()).map(|l| {
        (l.split(',').map(str::trim))
            .filter(|n| !n.is_empty())
            .map(str::to_string)
            .collect::<Vec<_>>()
    });
    let mut fitted = match (typed, from_file, default) {
        (Some(list), ..) => list,
        (None, Some(list), _) => list,
        (None, None, Some(list)) => list,
        (None, None, None) => {
            bail!("model {model} has no default parameters for a study: name them with --params")
        }
    };
    if fitted.is_empty() {
        bail!("--params names no parameter");
    }
    if let Some(extra) = &a.extra_param {
        if fitted.iter().any(|p| p == extra.trim()) {
            bail!("--extra-param {} is already fitted", extra.trim());
        }
        fitted.push(extra.trim().to_string());
    }
    Ok(fitted)
}

/// The names of a configuration's `[fit] params` as model `model`'s table spells them.
fn canonical_names(model: &str, list: &[String]) -> Result<Vec<String>> {
    neolung::for_model!(model, M, N => (list.iter())
        .map(|n| {
            let row = M::table().rows().get(M::fittable(n)?).map(|r| r.name);
            Ok(row.unwrap_or(n).to_string())
        })
        .collect(),
        other => bail!("unknown model '{other}': lung, foster or taa"))
}

/// The study `a` asks for.
fn study_config(a: &StudyArgs, ctx: &Ctx<'_>) -> Result<StudyConfig> {
    let file_fit = (ctx.cfg.as_ref())
        .and_then(|c| c.fit.clone())
        .unwrap_or_default();
    if a.realizations == 0 {
        bail!("--realizations must be at least 1");
    }
    if a.threads == Some(0) {
        bail!("--threads must be at least 1");
    }
    let jacobian = ctx.pick("jacobian", a.jacobian.clone(), file_fit.jacobian.clone());
    let jacobians = match jacobian.trim().to_ascii_lowercase().as_str() {
        "both" => vec![JacobianKind::Ad, JacobianKind::Fd],
        other => vec![parse_jacobian(other)?],
    };
    let model = ctx.model(&a.model)?;
    let model_default = StudyConfig::of(&model)?;
    let file_scenario = ctx.cfg.as_ref().and_then(|c| c.scenario.clone());
    let scenario = ctx.pick("scenario", a.scenario.clone(), file_scenario);
    let scenarios = study::scenarios(&model, &scenario)?;
    let mut cfg = StudyConfig::default();
    cfg.fitted = study_fitted(a, ctx, &model, model_default.map(|c| c.fitted))?;
    cfg.model = model;
    cfg.scenarios = scenarios;
    cfg.noise_levels = study_levels(a, ctx, &file_fit)?;
    cfg.realizations = a.realizations;
    cfg.seed = ctx.pick("seed", a.seed, file_fit.seed);
    cfg.jacobians = jacobians;
    cfg.noise = parse_noise_kind(&a.noise_kind)?;
    cfg.threads = a.threads;
    cfg.lm_variant = neolung::fit::LmVariant::from_name(&a.solver)?;
    cfg.shard = (a.shard.as_deref().map(str::parse::<Shard>))
        .transpose()?
        .unwrap_or(Shard::WHOLE);
    // The parameters and scenarios checked before anything runs.
    study::summarize(&cfg, &[])?;
    Ok(cfg)
}

/// Runs the study (resumed, journaled), with a progress bar; stopped by Ctrl-C with what is
/// finished kept.
fn run_study(cfg: &StudyConfig, a: &StudyArgs) -> Result<study::StudyResult> {
    let done = match (&a.out, a.resume) {
        (Some(dir), true) => read_journal(dir, cfg)?,
        _ => Vec::new(),
    };
    let journal = match &a.out {
        Some(dir) => Some(Journal::open(dir, cfg, a.resume)?),
        None => None,
    };
    // Ctrl-C stops starting fits; the running ones finish and everything is kept. (A handler
    // can be installed once per process; a second study in the same process reuses it.)
    let _ = ctrlc::set_handler(|| {
        INTERRUPTED.store(true, std::sync::atomic::Ordering::Relaxed);
    });
    let all_tasks = cfg.scenarios.len() * cfg.noise_levels.len() * cfg.realizations;
    let total = cfg.shard.share(all_tasks) as u64;
    let pb = progress(total, "fits");
    pb.inc((done.len() / cfg.jacobians.len().max(1)) as u64);
    let finished = |records: &[FitRecord]| {
        if let Some(j) = &journal {
            j.append(records);
        }
        pb.inc(1);
    };
    let res = study::run_resumable(cfg, done, &INTERRUPTED, &finished)?;
    pb.finish_and_clear();
    if !res.complete {
        let kept = res.fits.len() / cfg.jacobians.len().max(1);
        match &a.out {
            Some(dir) => bail!(
                "interrupted: {kept} of {total} data sets fitted and kept in {}; continue with the same options and --resume",
                dir.join(JOURNAL).display()
            ),
            None => bail!(
                "interrupted: {kept} of {total} data sets fitted; use --out DIR to keep finished fits and --resume"
            ),
        }
    }
    Ok(res)
}

/// Writes a complete study's outputs (if `out`), prints it, and fails if any fit failed.
pub(super) fn finish_study(res: &study::StudyResult, out: Option<&Path>, json: bool) -> Result<()> {
    let failures = res.fits.iter().filter(|f| f.result.is_err()).count();
    if let Some(dir) = out {
        write_outputs(dir, res)?;
    }
    if json {
        let v = json!({
            "fits": res.fits.iter().map(record_json).collect::<Vec<_>>(),
            "summary": res.summary,
            "wall_seconds": res.wall_seconds,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{} fits in {:.2} s ({} failed)",
            res.fits.len(),
            res.wall_seconds,
            failures
        );
        for r in &res.summary {
            let cells: Vec<String> = (0..r.params.len())
                .map(|k| format!("{} {:.4} ({:.4})", r.params[k], r.mean[k], r.sd[k]))
                .collect();
            println!(
                "  {} noise {} {}: {}/{} converged, {:.1} iterations; {}",
                r.scenario,
                r.noise,
                r.jacobian.name(),
                r.converged,
                r.fits,
                r.mean_iterations,
                cells.join(", ")
            );
        }
    }
    if failures > 0 {
        bail!(
            "{failures} of {} fits failed (their reasons are in the results)",
            res.fits.len()
        );
    }
    Ok(())
}
