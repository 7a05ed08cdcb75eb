//! The runs of `neolung gsa` as a journal that shards, resumed runs and `neolung merge` share:
//! every model run is one line of `runs.jsonl`, next to the settings in `runs-config.json`.
//! Results depend only on the runs in design order, so however they were split, the analysis
//! of the whole is the same.
// Local slots are indexed by positions checked against the design's length.
#![allow(clippy::indexing_slicing)]

use anyhow::{Context, Result, bail};
use neolung::fsutil::write_atomic;
use neolung::gsa::runs::{self, Record, Runs};
use neolung::gsa::{Plan, PointFailure};
use neolung::ident::Analysis;
use neolung::models::catalogue::Catalogued;
use neolung::models::screening::{self, BoxChoice, LocalAnalysis, RepeatedLocal};
use neolung::ode::Options;
use neolung::shard::Shard;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::io::Write as _;
use std::path::Path;

/// One scenario's global-sensitivity results, as `gsa --json` prints them.
#[derive(Serialize)]
pub(super) struct ScenarioResults {
    pub scenario: String,
    #[serde(flatten)]
    pub results: neolung::gsa::Results,
    pub local: Option<RepeatedLocal>,
}

/// The journal of runs in `--out DIR`.
pub(super) const RUNS: &str = "runs.jsonl";
/// The settings the journal belongs to.
pub(super) const RUNS_CONFIG: &str = "runs-config.json";

/// Everything that decides the runs and the results (not the thread count).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(super) struct SweepConfig {
    /// The model (written unless it is the lung, whose journals came first).
    #[serde(default = "lung", skip_serializing_if = "is_lung")]
    pub model: String,
    pub scenarios: Vec<String>,
    pub params: Vec<String>,
    pub range: (f64, f64),
    /// A box from `--box FILE` in place of the range: `(lower, upper)` per parameter.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bounds: Option<Vec<(f64, f64)>>,
    /// The model's own box, each scenario's, in place of the range.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub own_box: bool,
    pub plan: Plan,
    /// Points of the repeated local analysis, if run.
    pub local_points: Option<usize>,
    pub seed: u64,
    pub shard: Shard,
}

fn lung() -> String {
    "lung".into()
}

fn is_lung(model: &String) -> bool {
    model == "lung"
}

impl SweepConfig {
    /// Where each scenario's box comes from.
    pub fn choice(&self) -> BoxChoice {
        match (&self.bounds, self.own_box) {
            (Some(b), _) => BoxChoice::Given(
                (self.params.iter().zip(b))
                    .map(|(n, &(lo, hi))| (n.clone(), lo, hi))
                    .collect(),
            ),
            (None, true) => BoxChoice::Own,
            (None, false) => BoxChoice::Range(self.range.0, self.range.1),
        }
    }
}

/// One journal line: a run of an estimator, or one point of the repeated local analysis.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub(super) enum Line {
    Gsa {
        scenario: String,
        record: Record,
    },
    Local {
        scenario: String,
        index: usize,
        run: Result<Analysis, PointFailure>,
    },
}

impl Line {
    fn scenario(&self) -> &str {
        match self {
            Line::Gsa { scenario, .. } | Line::Local { scenario, .. } => scenario,
        }
    }
}

/// One scenario's designs and the runs in so far.
pub(super) struct ScenarioSweep<M: Catalogued<N>, const N: usize> {
    scenario: String,
    quantities: M::Screening,
    space: neolung::gsa::Space,
    runs: Runs,
    local: Option<(LocalAnalysis<M, N>, Vec<Vec<f64>>)>,
    local_runs: Vec<Option<Result<Analysis, PointFailure>>>,
}

impl<M: Catalogued<N> + Send + Sync, const N: usize> ScenarioSweep<M, N> {
    pub fn new(cfg: &SweepConfig, scenario: &str) -> Result<Self> {
        let model = M::scenario(scenario).with_context(|| format!("scenario {scenario}"))?;
        let bounds = screening::screening_box(&model, &cfg.choice(), Some(&cfg.params))
            .with_context(|| format!("{scenario}: the box"))?;
        let space = screening::space(&bounds)?;
        let opts = Options::default();
        let names: Vec<&str> = cfg.params.iter().map(String::as_str).collect();
        let quantities = (model.screening(&names, &opts))
            .with_context(|| format!("{scenario}: the quantities"))?;
        let runs = Runs::new(&space, &cfg.plan)?;
        let local = match cfg.local_points {
            Some(m) => {
                let la = LocalAnalysis::new(scenario, model, &bounds, opts)?;
                let design = la.design(m, cfg.seed);
                Some((la, design))
            }
            None => None,
        };
        let n = local.as_ref().map_or(0, |(_, d)| d.len());
        Ok(ScenarioSweep {
            scenario: scenario.to_string(),
            quantities,
            space,
            runs,
            local,
            local_runs: vec![None; n],
        })
    }
    /// Takes a stored line of this scenario; refuses one that does not belong here.
    pub fn insert(&mut self, line: Line) -> Result<()> {
        match line {
            Line::Gsa { record, .. } => Ok(self.runs.insert(record)?),
            Line::Local { index, run, .. } => {
                let n = self.local_runs.len();
                match self.local_runs.get_mut(index) {
                    Some(Some(old)) if *old != run => {
                        bail!("local point {index}: differs from the run already there")
                    }
                    Some(slot) => {
                        *slot = Some(run);
                        Ok(())
                    }
                    None => bail!("local point {index}: past the design's {n} points"),
                }
            }
        }
    }

    /// Runs the missing slots `shard` owns; `on_line` gets each new line.
    pub fn evaluate(&mut self, shard: Shard, on_line: &(dyn Fn(&Line) + Sync)) -> Result<()> {
        let scenario = &self.scenario;
        runs::evaluate(&self.quantities, &mut self.runs, shard, &|record| {
            on_line(&Line::Gsa {
                scenario: scenario.clone(),
                record: record.clone(),
            })
        })?;
        let Some((la, design)) = &self.local else {
            return Ok(());
        };
        let todo: Vec<usize> = (0..design.len())
            .filter(|&k| shard.owns(k) && self.local_runs[k].is_none())
            .collect();
        let made: Vec<(usize, Result<Analysis, PointFailure>)> = todo
            .par_iter()
            .with_max_len(1) // one point per piece: no thread idles at the end
            .map(|&k| {
                let run = la.point(&design[k]);
                on_line(&Line::Local {
                    scenario: scenario.clone(),
                    index: k,
                    run: run.clone(),
                });
                (k, run)
            })
            .collect();
        for (k, run) in made {
            self.local_runs[k] = Some(run);
        }
        Ok(())
    }

    /// Runs still to make by `shard`.
    pub fn todo(&self, shard: Shard) -> usize {
        let gsa = self.runs.todo(shard);
        let local = (self.local_runs.iter().enumerate())
            .filter(|(k, s)| shard.owns(*k) && s.is_none())
            .count();
        gsa + local
    }

    /// The analysis of the complete runs.
    pub fn finish(self, plan: &Plan) -> Result<ScenarioResults> {
        let names = neolung::gsa::Quantities::names(&self.quantities);
        let results = runs::analyse(&names, &self.space, plan, &self.runs)
            .with_context(|| self.scenario.clone())?;
        let local = match &self.local {
            Some((la, _)) => {
                let missing = self.local_runs.iter().filter(|s| s.is_none()).count();
                if missing > 0 {
                    bail!(
                        "{}: {missing} points of the repeated local analysis are missing (a shard not merged, or not finished)",
                        self.scenario
                    );
                }
                let done: Vec<_> = self.local_runs.into_iter().flatten().collect();
                Some(la.collect(&done))
            }
            None => None,
        };
        Ok(ScenarioResults {
            scenario: self.scenario,
            results,
            local,
        })
    }
}

/// The sweeps of every scenario, with the stored `lines` put in place.
pub(super) fn prepare<M: Catalogued<N> + Send + Sync, const N: usize>(
    cfg: &SweepConfig,
    lines: Vec<Line>,
) -> Result<Vec<ScenarioSweep<M, N>>> {
    let mut out: Vec<ScenarioSweep<M, N>> = (cfg.scenarios.iter())
        .map(|s| ScenarioSweep::new(cfg, s))
        .collect::<Result<_>>()?;
    for line in lines {
        let s = line.scenario();
        let Some(sweep) = out.iter_mut().find(|w| w.scenario == s) else {
            bail!("a stored run of {s}, which this analysis does not have");
        };
        sweep.insert(line)?;
    }
    Ok(out)
}

/// The results of every scenario from the complete `lines` of a sweep of `cfg`'s model.
pub(super) fn finish_all(cfg: &SweepConfig, lines: Vec<Line>) -> Result<Vec<ScenarioResults>> {
    neolung::for_model!(cfg.model, M, N => (prepare::<M, N>(cfg, lines)?.into_iter())
            .map(|w| w.finish(&cfg.plan))
            .collect(),
        other => bail!("unknown model '{other}' in the runs' settings"))
}

/// The stored settings in `dir`.
pub(super) fn read_config(dir: &Path) -> Result<SweepConfig> {
    let path = dir.join(RUNS_CONFIG);
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("{} is not readable (no gsa run there?)", path.display()))?;
    serde_json::from_str(&text)
        .with_context(|| format!("{} is not a gsa configuration", path.display()))
}

/// The journaled runs in `dir`.
pub(super) fn read_lines(dir: &Path) -> Result<Vec<Line>> {
    super::common::read_journal_lines(&dir.join(RUNS))
}

/// Appends runs to the journal as they are made, one flushed line each.
pub(super) struct Journal(std::sync::Mutex<std::fs::File>);

impl Journal {
    /// Opens the journal in `dir`: a new one with `cfg` stored, or (resuming) the old one.
    pub fn open(dir: &Path, cfg: &SweepConfig, resume: bool) -> Result<Journal> {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        if !resume {
            let c = serde_json::to_string_pretty(cfg)?;
            write_atomic(&dir.join(RUNS_CONFIG), c.as_bytes())?;
        }
        let path = dir.join(RUNS);
        let file = neolung::fsutil::open_journal(&path, resume)
            .with_context(|| format!("cannot open {}", path.display()))?;
        Ok(Journal(std::sync::Mutex::new(file)))
    }

    pub fn append(&self, line: &Line) {
        let Ok(mut text) = serde_json::to_string(line) else {
            return;
        };
        text.push('\n');
        if let Ok(mut f) = self.0.lock() {
            // A failed write only costs the resume of this run.
            let _ = f.write_all(text.as_bytes());
        }
    }
}
