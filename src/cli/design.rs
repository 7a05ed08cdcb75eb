//! `neolung design --candidates FILE.toml`: which data to collect, for every model.

use anyhow::{Context, Result};
use neolung::fsutil::write_atomic;
use neolung::ident::design::Criterion;
use neolung::models::design::{AnyCandidates, DesignReport, table};
use neolung::report::figures::{LogSeries, save_log_categories, scenario_color, written};
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub(super) struct DesignArgs {
    /// The candidate experiments (TOML; see docs/design.md).
    #[arg(long, value_name = "FILE.toml")]
    candidates: PathBuf,
    /// The model (lung, foster or taa); default: the file's `model`, else lung.
    #[arg(long)]
    model: Option<String>,
    /// Rank by `d` (largest ln det F), `a` (smallest tr F⁻¹), `e` (largest λ_min) or `me`
    /// (smallest λ_max/λ_min).
    #[arg(long, default_value = "d")]
    criterion: String,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// Write design.json, design.txt and the figure design.svg/png to DIR.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Overwrite existing files in --out DIR.
    #[arg(long)]
    force: bool,
}

const FILES: [&str; 2] = ["design.json", "design.txt"];

pub(super) fn cmd_design(a: DesignArgs) -> Result<()> {
    let criterion = Criterion::from_name(&a.criterion)?;
    let candidates = AnyCandidates::read_for(&a.candidates, a.model.as_deref())?;
    if let Some(dir) = &a.out {
        let paths: Vec<_> = (FILES.iter().map(|f| dir.join(f)))
            .chain(written(&dir.join("design")))
            .collect();
        super::files::refuse_existing(paths.iter().map(|p| p.as_path()), a.force)?;
    }
    // Quick (milliseconds a design): no progress bar.
    let report = (candidates.predict_all(criterion))
        .with_context(|| format!("evaluating {}", a.candidates.display()))?;
    let v = neolung::report::json::design(&report);
    let text = table(&report);
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        for (f, c) in FILES
            .iter()
            .zip([serde_json::to_string_pretty(&v)?, text.clone()])
        {
            let p = dir.join(f);
            write_atomic(&p, c.as_bytes())
                .with_context(|| format!("cannot write {}", p.display()))?;
        }
        save_figure(&dir.join("design"), &report)?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!("{text}");
    }
    Ok(())
}

/// Relative SE per parameter, one line per design, log scale.
fn save_figure(stem: &Path, report: &DesignReport) -> Result<()> {
    let mut names: Vec<String> = Vec::new();
    for d in &report.designs {
        for p in &d.params {
            if !names.contains(p) {
                names.push(p.clone());
            }
        }
    }
    let series: Vec<LogSeries> = (report.designs.iter().enumerate())
        .map(|(i, d)| LogSeries {
            label: d.name.clone(),
            color: scenario_color(i % 6),
            dashed: i >= 6,
            values: (names.iter())
                .map(|n| {
                    let k = d.params.iter().position(|p| p == n)?;
                    d.criteria.relative_se.get(k).copied().flatten()
                })
                .collect(),
        })
        .collect();
    let width = (120 * names.len() as u32).clamp(700, 2400);
    save_log_categories(
        stem,
        "Predicted relative standard errors (√diag F⁻¹)",
        &names,
        "relative SE",
        &series,
        (width, 500),
    )
    .map_err(|e| anyhow::anyhow!("cannot write the figure: {e}"))
}
