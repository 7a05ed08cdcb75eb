//! `neolung gsa`: global sensitivity of any model's breath quantities, through one sweep of
//! journaled runs (shards, resumed runs, `merge`).
// The per-input vectors of one result are built together with its inputs, of the same length.
#![allow(clippy::indexing_slicing)]

use super::common::progress;
use super::sweep::{
    Journal, Line, RUNS, RUNS_CONFIG, ScenarioResults, SweepConfig, prepare, read_config,
    read_lines,
};
use anyhow::{Context, Result, bail};
use clap::ArgMatches;
use clap::parser::ValueSource;
use neolung::fsutil::write_atomic;
use neolung::gsa::{self, Plan, dgsm, morris, sobol};
use neolung::models::catalogue::{Catalogued, SCREENED_BREATH};
use neolung::models::screening::{self, BoxChoice};
use neolung::shard::Shard;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub(super) struct GsaArgs {
    /// The model: `lung` (the seed paper's, default), `foster` (treated/deficient lung under
    /// CPAP) or `taa` (thoraco-abdominal asynchrony); see `neolung scenarios --model NAME`.
    #[arg(long, default_value = "lung")]
    pub(super) model: String,
    /// Scenario name, list or `all`.
    #[arg(long, default_value = "all")]
    pub(super) scenario: String,
    /// `morris`, `sobol`, `dgsm`, `local` (repeated local analysis), a list, or `all`.
    #[arg(long, default_value = "all")]
    pub(super) method: String,
    /// N: Sobol' rows (a power of two; N(d + 2) runs) and DGSM points (N dual solves).
    #[arg(long, default_value_t = 256)]
    pub(super) samples: usize,
    /// Latin-hypercube points of the repeated local analysis (one dual solve each).
    #[arg(long, default_value_t = 64)]
    pub(super) points: usize,
    /// Morris trajectories r (r(d + 1) runs).
    #[arg(long, default_value_t = 64)]
    pub(super) trajectories: usize,
    /// Morris grid levels p (even; step Δ = p/(2(p − 1))).
    #[arg(long, default_value_t = 4)]
    pub(super) levels: usize,
    /// Bootstrap replicates for the intervals.
    #[arg(long, default_value_t = 1000)]
    pub(super) bootstrap: usize,
    /// The varied parameters: `all` (those of the model's default box: the lung's 20 analysed)
    /// or a comma-separated list; with `--box`, some of the box's.
    #[arg(long, default_value = "all")]
    pub(super) params: String,
    /// The box: each parameter uniform on [a, b] × its nominal value (linear; one of value 0
    /// stays at 0). Default 0.5,1.5 for the lung; 0.75,1.25 for foster (c_w, of value 0, on
    /// [−0.25, 0.25]); the authors' box for taa.
    #[arg(long, default_value = "0.5,1.5")]
    pub(super) range: String,
    /// The box from a CSV file `name,lower,upper` (the model's units), one row per varied
    /// parameter: a published screening's own ranges.
    #[arg(long = "box", value_name = "FILE.csv", conflicts_with = "range")]
    pub(super) box_file: Option<PathBuf>,
    /// Seed of every design and bootstrap.
    #[arg(long, default_value_t = 2019)]
    pub(super) seed: u64,
    /// Worker threads (results do not depend on it).
    #[arg(long)]
    pub(super) threads: Option<usize>,
    /// Write CSV and JSON results to DIR.
    #[arg(long)]
    pub(super) out: Option<PathBuf>,
    /// Overwrite existing output files.
    #[arg(long, conflicts_with = "resume")]
    pub(super) force: bool,
    /// Continue an interrupted run in --out DIR: keep its journaled runs, make the rest.
    #[arg(long, requires = "out")]
    pub(super) resume: bool,
    /// Make only shard i of N (1-based) of every design's runs, into --out DIR;
    /// `neolung merge` combines the shards' directories into the results.
    #[arg(long, requires = "out", value_name = "i/N")]
    pub(super) shard: Option<String>,
    /// Print JSON.
    #[arg(long)]
    pub(super) json: bool,
}

/// The output files of `--out` (besides the journal of runs).
pub(super) const FILES: [&str; 6] = [
    "gsa.json",
    "local.csv",
    "morris.csv",
    "sobol.csv",
    "sobol_convergence.csv",
    "dgsm.csv",
];

fn plan(a: &GsaArgs) -> Result<Plan> {
    let mut plan = Plan::default();
    for m in a.method.split(',').map(|m| m.trim().to_ascii_lowercase()) {
        let all = m == "all";
        match m.as_str() {
            "morris" | "all" => {
                plan.morris = Some({
                    let mut o = morris::Options::default();
                    o.trajectories = a.trajectories;
                    o.bootstrap = a.bootstrap;
                    o.seed = a.seed;
                    o.levels = a.levels;
                    o
                })
            }
            "sobol" | "dgsm" | "local" => {}
            other => bail!("unknown --method '{other}': morris, sobol, dgsm, local or all"),
        }
        if m == "sobol" || all {
            plan.sobol = Some({
                let mut o = sobol::Options::default();
                o.samples = a.samples;
                o.bootstrap = a.bootstrap;
                o.seed = a.seed;
                o
            });
        }
        if m == "dgsm" || all {
            plan.dgsm = Some({
                let mut o = dgsm::Options::default();
                o.samples = a.samples;
                o.bootstrap = a.bootstrap;
                o.seed = a.seed;
                o
            });
        }
    }
    if a.bootstrap == 0 {
        bail!("--bootstrap must be at least 1");
    }
    Ok(plan)
}

pub(super) fn parse_range(s: &str) -> Result<(f64, f64)> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("--range '{s}': two numbers a,b"))?;
    match v[..] {
        [a, b] if a.is_finite() && b.is_finite() && a < b => Ok((a, b)),
        _ => bail!("--range '{s}': two finite numbers a < b, as in 0.5,1.5"),
    }
}

/// The points of the repeated local analysis, if `--method` asks for it.
fn local_points(a: &GsaArgs) -> Result<Option<usize>> {
    let wanted = (a.method.split(','))
        .any(|m| matches!(m.trim().to_ascii_lowercase().as_str(), "local" | "all"));
    match (wanted, a.points) {
        (true, 0) => bail!("--points must be at least 1"),
        (true, m) => Ok(Some(m)),
        (false, _) => Ok(None),
    }
}

/// The settings of `a` for model `M`: its scenarios, and its box over `--params`, from
/// `--box`, a typed `--range` or the model's default.
fn sweep_config<M: Catalogued<N>, const N: usize>(
    a: &GsaArgs,
    range_typed: bool,
) -> Result<SweepConfig> {
    let scenarios: Vec<String> = (M::table().scenario_list(&a.scenario)?.iter())
        .map(|s| s.name.to_string())
        .collect();
    let keep = screening::varied::<M, N>(&a.params)?;
    let given = (a.box_file.as_deref())
        .map(|p| super::files::read_box(p, &M::box_param))
        .transpose()?;
    let range = parse_range(&a.range)?;
    let choice = BoxChoice::of::<M, N>(given.clone(), range_typed.then_some(range));
    let first = scenarios.first().context("--scenario: no scenario")?;
    let model = M::scenario(first).with_context(|| format!("scenario {first}"))?;
    let bounds = screening::screening_box(&model, &choice, keep.as_deref()).context("--params")?;
    let params: Vec<String> = bounds.iter().map(|r| r.0.clone()).collect();
    let plan = plan(a)?;
    screening::check_plan(&params, &plan)?;
    Ok(SweepConfig {
        model: M::NAME.to_string(),
        scenarios,
        params,
        range,
        bounds: given.map(|_| bounds.iter().map(|r| (r.1, r.2)).collect()),
        own_box: choice == BoxChoice::Own,
        plan,
        local_points: local_points(a)?,
        seed: a.seed,
        shard: (a.shard.as_deref().map(str::parse::<Shard>))
            .transpose()?
            .unwrap_or(Shard::WHOLE),
    })
}

/// Refuses to overwrite the outputs or the journal of a previous run in `dir`.
pub(super) fn refuse_overwrite(dir: &Path, files: &[&str]) -> Result<()> {
    let paths: Vec<_> = files.iter().map(|f| dir.join(f)).collect();
    super::files::refuse_existing(paths.iter().map(|p| p.as_path()), false)
}

/// The journaled runs to keep: those of an interrupted run with the same settings.
fn resumed(dir: &Path, cfg: &SweepConfig) -> Result<Vec<Line>> {
    let stored = read_config(dir).context("--resume")?;
    if stored != *cfg {
        let (a, b) = (serde_json::to_value(&stored)?, serde_json::to_value(cfg)?);
        bail!(
            "--resume: the runs in {} were made with other settings ({}); resume with the same options",
            dir.display(),
            super::common::differing(&a, &b).join(", ")
        );
    }
    read_lines(dir)
}

pub(super) fn cmd_gsa(a: GsaArgs, given: Option<&ArgMatches>) -> Result<()> {
    let range_typed =
        given.is_some_and(|g| g.value_source("range") == Some(ValueSource::CommandLine));
    neolung::for_model!(a.model, M, N => gsa_with::<M, N>(&a, range_typed),
        other => bail!("unknown --model '{other}': lung, foster or taa"))
}

fn gsa_with<M: Catalogued<N> + Send + Sync, const N: usize>(
    a: &GsaArgs,
    range_typed: bool,
) -> Result<()> {
    let cfg = sweep_config::<M, N>(a, range_typed)?;
    if a.threads == Some(0) {
        bail!("--threads must be at least 1");
    }
    if let Some(dir) = &a.out
        && !a.force
        && !a.resume
    {
        refuse_overwrite(dir, &[&FILES[..], &[RUNS, RUNS_CONFIG]].concat())?;
    }
    let done = match (&a.out, a.resume) {
        (Some(dir), true) => resumed(dir, &cfg)?,
        _ => Vec::new(),
    };
    let journal = (a.out.as_ref())
        .map(|dir| Journal::open(dir, &cfg, a.resume))
        .transpose()?;
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(t) = a.threads {
        pool = pool.num_threads(t);
    }
    let pool = pool.build().context("cannot start the worker threads")?;
    let start = std::time::Instant::now();
    let mut sweeps = prepare::<M, N>(&cfg, done)?;
    let todo: usize = sweeps.iter().map(|w| w.todo(cfg.shard)).sum();
    let pb = progress(todo as u64, "model runs");
    let on_line = |line: &Line| {
        if let Some(j) = &journal {
            j.append(line);
        }
        pb.inc(1);
    };
    for w in &mut sweeps {
        pool.install(|| w.evaluate(cfg.shard, &on_line))?;
    }
    pb.finish_and_clear();
    let wall = start.elapsed().as_secs_f64();
    if let (Some(dir), true) = (&a.out, cfg.shard.count > 1) {
        println!(
            "shard {}: {todo} runs in {wall:.1} s, journaled in {}; when every shard is done, combine them with `neolung merge DIR... --out OUT`",
            cfg.shard,
            dir.join(RUNS).display()
        );
        return Ok(());
    }
    let all = (sweeps.into_iter())
        .map(|w| w.finish(&cfg.plan))
        .collect::<Result<Vec<_>>>()?;
    report(M::NAME, &all, a.out.as_deref(), a.json, wall)
}

/// Writes the outputs (if `out`) and prints the results.
pub(super) fn report(
    model: &str,
    all: &[ScenarioResults],
    out: Option<&Path>,
    json: bool,
    wall: f64,
) -> Result<()> {
    let v = results_json(model, all, wall)?;
    if let Some(dir) = out {
        write_outputs(dir, &v, all)?;
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!("{}", readable(all));
        println!("{:.1} s", wall);
    }
    Ok(())
}

/// The results as JSON: the lung's as they always were; another model's with its name and the
/// breath its quantities are of.
fn results_json(model: &str, all: &[ScenarioResults], wall: f64) -> Result<serde_json::Value> {
    let mut v = serde_json::json!({ "scenarios": all, "wall_seconds": wall });
    if model != "lung"
        && let Some(o) = v.as_object_mut()
    {
        o.insert("model".into(), model.into());
        o.insert("breath".into(), SCREENED_BREATH.into());
    }
    Ok(v)
}

fn write_outputs(dir: &Path, json: &serde_json::Value, all: &[ScenarioResults]) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let contents = [
        serde_json::to_string_pretty(json)?,
        local_csv(all),
        morris_csv(all),
        sobol_csv(all),
        convergence_csv(all),
        dgsm_csv(all),
    ];
    for (f, c) in FILES.iter().zip(contents) {
        let p = dir.join(f);
        write_atomic(&p, c.as_bytes()).with_context(|| format!("cannot write {}", p.display()))?;
    }
    Ok(())
}

fn local_csv(all: &[ScenarioResults]) -> String {
    let mut s =
        String::from("scenario,input,points_used,in_subset,rank_median,rank_min,rank_max\n");
    for r in all {
        let Some(l) = &r.local else { continue };
        for (j, input) in l.params.iter().enumerate() {
            let mut ranks = l.ranks[j].clone();
            ranks.sort_unstable();
            let (lo, med, hi) = (
                ranks.first().copied().unwrap_or(0),
                ranks.get(ranks.len() / 2).copied().unwrap_or(0),
                ranks.last().copied().unwrap_or(0),
            );
            let _ = writeln!(
                s,
                "{},{input},{},{},{med},{lo},{hi}",
                r.scenario,
                l.numerical_rank.len(),
                l.in_subset[j]
            );
        }
    }
    s
}

fn morris_csv(all: &[ScenarioResults]) -> String {
    let mut s =
        String::from("scenario,quantity,input,mu,mu_star,mu_star_low,mu_star_high,sigma,effects\n");
    for r in all {
        let Some(m) = &r.results.morris else { continue };
        for q in &m.quantities {
            for (i, input) in m.inputs.iter().enumerate() {
                let (ms, e) = (q.mu_star[i], q.effects[i]);
                let _ = writeln!(
                    s,
                    "{},{},{input},{},{},{},{},{},{e}",
                    r.scenario, q.name, q.mu[i], ms.estimate, ms.low, ms.high, q.sigma[i]
                );
            }
        }
    }
    s
}

fn sobol_csv(all: &[ScenarioResults]) -> String {
    let mut s =
        String::from("scenario,quantity,input,S1,S1_low,S1_high,ST,ST_low,ST_high,variance\n");
    for r in all {
        let Some(so) = &r.results.sobol else { continue };
        for q in &so.quantities {
            for (i, input) in so.inputs.iter().enumerate() {
                let (f, t) = (q.first[i], q.total[i]);
                let _ = writeln!(
                    s,
                    "{},{},{input},{},{},{},{},{},{},{}",
                    r.scenario,
                    q.name,
                    f.estimate,
                    f.low,
                    f.high,
                    t.estimate,
                    t.low,
                    t.high,
                    q.variance
                );
            }
        }
    }
    s
}

fn convergence_csv(all: &[ScenarioResults]) -> String {
    let mut s = String::from("scenario,quantity,input,rows,S1,ST\n");
    for r in all {
        let Some(so) = &r.results.sobol else { continue };
        for q in &so.quantities {
            for c in &q.convergence {
                for (i, input) in so.inputs.iter().enumerate() {
                    let _ = writeln!(
                        s,
                        "{},{},{input},{},{},{}",
                        r.scenario, q.name, c.rows, c.first[i], c.total[i]
                    );
                }
            }
        }
    }
    s
}

fn dgsm_csv(all: &[ScenarioResults]) -> String {
    let mut s = String::from(
        "scenario,quantity,input,nu,nu_low,nu_high,ST_bound,ST_bound_low,ST_bound_high,sobol_ST\n",
    );
    for r in all {
        let Some(d) = &r.results.dgsm else { continue };
        for (k, q) in d.quantities.iter().enumerate() {
            for (i, input) in d.inputs.iter().enumerate() {
                let (nu, b) = (q.nu[i], q.bound[i]);
                let st = (r.results.sobol.as_ref())
                    .and_then(|so| so.quantities.get(k))
                    .map_or(String::new(), |sq| sq.total[i].estimate.to_string());
                let _ = writeln!(
                    s,
                    "{},{},{input},{},{},{},{},{},{},{st}",
                    r.scenario, q.name, nu.estimate, nu.low, nu.high, b.estimate, b.low, b.high
                );
            }
        }
    }
    s
}

/// Per scenario and method, inputs as rows and quantities as columns.
fn readable(all: &[ScenarioResults]) -> String {
    let mut s = String::new();
    for r in all {
        let inputs = &r.results.space.names;
        if let Some(l) = &r.local {
            readable_local(&mut s, &r.scenario, l);
        }
        if let Some(so) = &r.results.sobol {
            let _ = writeln!(
                s,
                "{} — Sobol' S1 / ST ({} rows of {} used, {} failed runs):",
                r.scenario, so.rows_used, so.options.samples, so.failures.points
            );
            let names: Vec<String> = so.quantities.iter().map(|q| q.name.clone()).collect();
            let cells = |i: usize| -> Vec<String> {
                (so.quantities.iter())
                    .map(|q| format!("{:.3} / {:.3}", q.first[i].estimate, q.total[i].estimate))
                    .collect()
            };
            reasons(&mut s, &so.failures);
            table(&mut s, inputs, &names, cells);
        }
        if let Some(m) = &r.results.morris {
            let _ = writeln!(
                s,
                "{} — Morris μ* (σ), per whole range ({} trajectories, {} failed runs):",
                r.scenario, m.options.trajectories, m.failures.points
            );
            let names: Vec<String> = m.quantities.iter().map(|q| q.name.clone()).collect();
            let cells = |i: usize| -> Vec<String> {
                (m.quantities.iter())
                    .map(|q| format!("{:.3} ({:.3})", q.mu_star[i].estimate, q.sigma[i]))
                    .collect()
            };
            reasons(&mut s, &m.failures);
            table(&mut s, inputs, &names, cells);
        }
        if let Some(d) = &r.results.dgsm {
            let _ = writeln!(
                s,
                "{} — DGSM bound on S_T, ν(b − a)²/(π² V) ({} points, {} failed):",
                r.scenario, d.points_used, d.failures.points
            );
            let names: Vec<String> = d.quantities.iter().map(|q| q.name.clone()).collect();
            let cells = |i: usize| -> Vec<String> {
                (d.quantities.iter())
                    .map(|q| format!("{:.3}", q.bound[i].estimate))
                    .collect()
            };
            reasons(&mut s, &d.failures);
            table(&mut s, inputs, &names, cells);
        }
    }
    s
}

/// The repeated local analysis of one scenario: ρ's range and how often each parameter is in
/// the SVD/QR subset.
fn readable_local(s: &mut String, scenario: &str, l: &neolung::models::screening::RepeatedLocal) {
    let used = l.numerical_rank.len();
    let mut rho = l.numerical_rank.clone();
    rho.sort_unstable();
    let _ = writeln!(
        s,
        "{scenario} — repeated local analysis at {used} of {} Latin-hypercube points: ρ {}–{} (median {}); in the SVD/QR subset:",
        l.points,
        rho.first().copied().unwrap_or(0),
        rho.last().copied().unwrap_or(0),
        rho.get(used / 2).copied().unwrap_or(0)
    );
    reasons(s, &l.failures);
    for (j, p) in l.params.iter().enumerate() {
        let _ = writeln!(s, "  {p:<8} {:>4} of {used}", l.in_subset[j]);
    }
}

fn reasons(s: &mut String, f: &gsa::Failures) {
    for r in &f.reasons {
        let _ = writeln!(s, "  failed {} × {}", r.count, r.pattern);
    }
}

fn table(
    s: &mut String,
    inputs: &[String],
    columns: &[String],
    cells: impl Fn(usize) -> Vec<String>,
) {
    let _ = write!(s, "  {:<8}", "input");
    for c in columns {
        let _ = write!(s, " {c:>15}");
    }
    s.push('\n');
    for (i, input) in inputs.iter().enumerate() {
        let _ = write!(s, "  {input:<8}");
        for c in cells(i) {
            let _ = write!(s, " {c:>15}");
        }
        s.push('\n');
    }
}
