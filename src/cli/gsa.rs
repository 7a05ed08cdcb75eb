//! `neolung gsa`: global sensitivity of the lung model's breath quantities.
// The per-input vectors of one result are built together with its inputs, of the same length.
#![allow(clippy::indexing_slicing)]

use super::fit::progress;
use anyhow::{Context, Result, bail};
use neolung::fsutil::write_atomic;
use neolung::gsa::{self, Plan, Results, dgsm, morris, sobol};
use neolung::lung::SensParam;
use neolung::lung::gsa::{RepeatedLocal, repeated_local, setup};
use neolung::lung::scenario::Scenario;
use neolung::lung::simulation::SimConfig;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub(super) struct GsaArgs {
    /// Scenario name, list or `all`.
    #[arg(long, default_value = "all")]
    scenario: String,
    /// `morris`, `sobol`, `dgsm`, `local` (repeated local analysis), a list, or `all`.
    #[arg(long, default_value = "all")]
    method: String,
    /// N: Sobol' rows (a power of two; N(d + 2) runs) and DGSM points (N dual solves).
    #[arg(long, default_value_t = 256)]
    samples: usize,
    /// Latin-hypercube points of the repeated local analysis (one dual solve each).
    #[arg(long, default_value_t = 64)]
    points: usize,
    /// Morris trajectories r (r(d + 1) runs).
    #[arg(long, default_value_t = 64)]
    trajectories: usize,
    /// Bootstrap replicates for the intervals.
    #[arg(long, default_value_t = 1000)]
    bootstrap: usize,
    /// The varied parameters: `all` (the 20 analysed) or a comma-separated list.
    #[arg(long, default_value = "all")]
    params: String,
    /// The box: each parameter uniform on [a, b] × its nominal value (linear).
    #[arg(long, default_value = "0.5,1.5")]
    range: String,
    /// Seed of every design and bootstrap.
    #[arg(long, default_value_t = 2019)]
    seed: u64,
    /// Worker threads (results do not depend on it).
    #[arg(long)]
    threads: Option<usize>,
    /// Write CSV and JSON results to DIR.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Overwrite existing output files.
    #[arg(long)]
    force: bool,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// The output files of `--out`.
const FILES: [&str; 6] = [
    "gsa.json",
    "local.csv",
    "morris.csv",
    "sobol.csv",
    "sobol_convergence.csv",
    "dgsm.csv",
];

#[derive(Serialize)]
struct ScenarioResults {
    scenario: Scenario,
    #[serde(flatten)]
    results: Results,
    local: Option<RepeatedLocal>,
}

fn plan(a: &GsaArgs) -> Result<Plan> {
    let mut plan = Plan::default();
    for m in a.method.split(',').map(|m| m.trim().to_ascii_lowercase()) {
        let all = m == "all";
        match m.as_str() {
            "morris" | "all" => {
                plan.morris = Some(morris::Options {
                    trajectories: a.trajectories,
                    bootstrap: a.bootstrap,
                    seed: a.seed,
                })
            }
            "sobol" | "dgsm" | "local" => {}
            other => bail!("unknown --method '{other}': morris, sobol, dgsm, local or all"),
        }
        if m == "sobol" || all {
            plan.sobol = Some(sobol::Options {
                samples: a.samples,
                bootstrap: a.bootstrap,
                seed: a.seed,
            });
        }
        if m == "dgsm" || all {
            plan.dgsm = Some(dgsm::Options {
                samples: a.samples,
                bootstrap: a.bootstrap,
                seed: a.seed,
            });
        }
    }
    if a.bootstrap == 0 {
        bail!("--bootstrap must be at least 1");
    }
    Ok(plan)
}

fn parse_range(s: &str) -> Result<(f64, f64)> {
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

pub(super) fn cmd_gsa(a: GsaArgs) -> Result<()> {
    let scenarios = Scenario::parse_list(&a.scenario)?;
    let wrt = SensParam::parse_list(&a.params)?;
    let range = parse_range(&a.range)?;
    let plan = plan(&a)?;
    let local = local_points(&a)?;
    if a.threads == Some(0) {
        bail!("--threads must be at least 1");
    }
    if let Some(dir) = &a.out
        && !a.force
        && let Some(f) = FILES.iter().map(|f| dir.join(f)).find(|p| p.exists())
    {
        bail!(
            "{} exists; refusing to overwrite a previous run (use --force)",
            f.display()
        );
    }
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(t) = a.threads {
        pool = pool.num_threads(t);
    }
    let pool = pool.build().context("cannot start the worker threads")?;
    let start = std::time::Instant::now();
    let cfg = SimConfig::default();
    let runs = plan.runs(wrt.len()) + local.unwrap_or(0);
    let pb = progress((runs * scenarios.len()) as u64, "model runs");
    let mut all = Vec::new();
    for &s in &scenarios {
        let (space, q) = setup(s, &wrt, range, &cfg)?;
        let results = pool.install(|| gsa::run(&q, &space, &plan, &|n| pb.inc(n as u64)))?;
        let local = local
            .map(|m| pool.install(|| repeated_local(s, &wrt, range, &cfg, m, a.seed)))
            .transpose()?;
        pb.inc(local.as_ref().map_or(0, |l| l.points as u64));
        all.push(ScenarioResults {
            scenario: s,
            results,
            local,
        });
    }
    pb.finish_and_clear();
    let wall = start.elapsed().as_secs_f64();
    if let Some(dir) = &a.out {
        write_outputs(dir, &all, wall)?;
    }
    if a.json {
        let v = serde_json::json!({ "scenarios": all, "wall_seconds": wall });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!("{}", readable(&all));
        println!("{:.1} s", wall);
    }
    Ok(())
}

fn write_outputs(dir: &Path, all: &[ScenarioResults], wall: f64) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let json = serde_json::json!({ "scenarios": all, "wall_seconds": wall });
    let contents = [
        serde_json::to_string_pretty(&json)?,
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
            let used = l.numerical_rank.len();
            let mut rho = l.numerical_rank.clone();
            rho.sort_unstable();
            let _ = writeln!(
                s,
                "{} — repeated local analysis at {used} of {} Latin-hypercube points: ρ {}–{} (median {}); in the SVD/QR subset:",
                r.scenario,
                l.points,
                rho.first().copied().unwrap_or(0),
                rho.last().copied().unwrap_or(0),
                rho.get(used / 2).copied().unwrap_or(0)
            );
            reasons(&mut s, &l.failures);
            for (j, p) in l.params.iter().enumerate() {
                let _ = writeln!(s, "  {p:<8} {:>4} of {used}", l.in_subset[j]);
            }
        }
        if let Some(so) = &r.results.sobol {
            let _ = writeln!(
                s,
                "{} — Sobol' S1 / ST ({} rows of {} used, {} failed runs):",
                r.scenario, so.rows_used, so.options.samples, so.failures.points
            );
            let cells = |i: usize| -> Vec<String> {
                so.quantities
                    .iter()
                    .map(|q| format!("{:.3} / {:.3}", q.first[i].estimate, q.total[i].estimate))
                    .collect()
            };
            reasons(&mut s, &so.failures);
            table(
                &mut s,
                inputs,
                &so.quantities
                    .iter()
                    .map(|q| q.name.clone())
                    .collect::<Vec<_>>(),
                cells,
            );
        }
        if let Some(m) = &r.results.morris {
            let _ = writeln!(
                s,
                "{} — Morris μ* (σ), per whole range ({} trajectories, {} failed runs):",
                r.scenario, m.options.trajectories, m.failures.points
            );
            let cells = |i: usize| -> Vec<String> {
                m.quantities
                    .iter()
                    .map(|q| format!("{:.3} ({:.3})", q.mu_star[i].estimate, q.sigma[i]))
                    .collect()
            };
            reasons(&mut s, &m.failures);
            table(
                &mut s,
                inputs,
                &m.quantities
                    .iter()
                    .map(|q| q.name.clone())
                    .collect::<Vec<_>>(),
                cells,
            );
        }
        if let Some(d) = &r.results.dgsm {
            let _ = writeln!(
                s,
                "{} — DGSM bound on S_T, ν(b − a)²/(π² V) ({} points, {} failed):",
                r.scenario, d.points_used, d.failures.points
            );
            let cells = |i: usize| -> Vec<String> {
                d.quantities
                    .iter()
                    .map(|q| format!("{:.3}", q.bound[i].estimate))
                    .collect()
            };
            reasons(&mut s, &d.failures);
            table(
                &mut s,
                inputs,
                &d.quantities
                    .iter()
                    .map(|q| q.name.clone())
                    .collect::<Vec<_>>(),
                cells,
            );
        }
    }
    s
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
