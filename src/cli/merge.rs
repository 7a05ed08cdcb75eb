//! `neolung merge`: the shards of a `gsa` or `study` sweep combined into the results of the
//! whole, identical to those of one unsharded run (the wall times aside).

use super::gsa::{FILES, refuse_overwrite, report};
use super::study::{JOURNAL_CONFIG, STUDY_FILES, finish_study, journal_config, journal_records};
use super::sweep::{RUNS_CONFIG, SweepConfig, finish_all, read_config, read_lines};
use anyhow::{Context, Result, bail};
use neolung::models::study::{self, StudyConfig};
use neolung::shard::{Shard, complete};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

#[derive(clap::Args, Debug)]
pub(super) struct MergeArgs {
    /// The shards' --out directories (all shards of one `gsa` or one `study`).
    #[arg(required = true, num_args = 1..)]
    dirs: Vec<PathBuf>,
    /// Write the merged results to DIR.
    #[arg(long)]
    out: PathBuf,
    /// Overwrite existing output files.
    #[arg(long)]
    force: bool,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

pub(super) fn cmd_merge(a: MergeArgs) -> Result<()> {
    let has = |f: &str| a.dirs.iter().all(|d| d.join(f).exists());
    if has(RUNS_CONFIG) {
        merge_gsa(&a)
    } else if has(JOURNAL_CONFIG) {
        merge_study(&a)
    } else {
        let lacking = (a.dirs.iter())
            .find(|d| !d.join(RUNS_CONFIG).exists())
            .map_or(String::new(), |d| d.display().to_string());
        bail!(
            "{lacking}: not a shard of a gsa run ({RUNS_CONFIG}) nor of the same kind as the others; merge the --out directories of `gsa --shard` or of `study --shard`"
        )
    }
}

/// Checks that the directories hold the shards of one split of one configuration, given as
/// JSON with its shard; returns that configuration (shard removed) and the shards.
fn one_split(dirs: &[PathBuf], configs: &[Value]) -> Result<Value> {
    let mut shards = Vec::new();
    let mut first: Option<(Value, &Path)> = None;
    for (dir, c) in dirs.iter().zip(configs) {
        let mut c = c.clone();
        let shard: Shard = match c.as_object_mut().and_then(|o| o.remove("shard")) {
            Some(s) => serde_json::from_value(s)
                .with_context(|| format!("{}: unreadable shard", dir.display()))?,
            None => Shard::WHOLE,
        };
        shards.push(shard);
        match &first {
            None => first = Some((c, dir)),
            Some((f, fdir)) if *f != c => bail!(
                "{} and {} are shards of different runs (they differ in {})",
                fdir.display(),
                dir.display(),
                super::common::differing(f, &c).join(", ")
            ),
            Some(_) => {}
        }
    }
    complete(&shards)?;
    first.map(|(c, _)| c).context("no shard directories given")
}

fn merge_gsa(a: &MergeArgs) -> Result<()> {
    if !a.force {
        refuse_overwrite(&a.out, &FILES)?;
    }
    let start = std::time::Instant::now();
    let configs = (a.dirs.iter())
        .map(|d| read_config(d).and_then(|c| Ok(serde_json::to_value(c)?)))
        .collect::<Result<Vec<_>>>()?;
    let mut whole = one_split(&a.dirs, &configs)?;
    if let Some(o) = whole.as_object_mut() {
        o.insert("shard".into(), serde_json::to_value(Shard::WHOLE)?);
    }
    let cfg: SweepConfig = serde_json::from_value(whole)?;
    let mut lines = Vec::new();
    for d in &a.dirs {
        lines.extend(read_lines(d)?);
    }
    let all = finish_all(&cfg, lines)?;
    report(
        &cfg.model,
        &all,
        Some(&a.out),
        a.json,
        start.elapsed().as_secs_f64(),
    )
}

fn merge_study(a: &MergeArgs) -> Result<()> {
    if !a.force {
        refuse_overwrite(&a.out, &STUDY_FILES)?;
    }
    let configs = (a.dirs.iter())
        .map(|d| journal_config(d))
        .collect::<Result<Vec<_>>>()?;
    let mut cfg: StudyConfig = serde_json::from_value(one_split(&a.dirs, &configs)?)
        .context("the shards' journal-config.json is not a study configuration")?;
    cfg.shard = Shard::WHOLE;
    let mut records = Vec::new();
    for d in &a.dirs {
        records.extend(journal_records(d, &cfg)?);
    }
    // Nothing is fitted here: every data set must come from a shard.
    let res = study::run_resumable(&cfg, records, &AtomicBool::new(true), &|_| {})?;
    if !res.complete {
        let total = cfg.scenarios.len() * cfg.noise_levels.len() * cfg.realizations;
        let have = res.fits.len() / cfg.jacobians.len().max(1);
        bail!(
            "{} of {total} data sets are missing from the shards (one not finished? continue it with --resume)",
            total - have
        );
    }
    finish_study(&res, Some(&a.out), a.json)
}
