//! Files of the commands: what a previous run wrote is not overwritten without `--force`; a box
//! file is read for every model.

use anyhow::{Context, Result, bail};
use neolung::models::bounds::{self, Bounds};
use std::path::Path;

/// Refuses, before anything is computed, if one of `paths` exists and `force` is not given.
pub(super) fn refuse_existing<'a>(
    paths: impl IntoIterator<Item = &'a Path>,
    force: bool,
) -> Result<()> {
    if force {
        return Ok(());
    }
    if let Some(p) = paths.into_iter().find(|p| p.exists()) {
        bail!(
            "{} exists; refusing to overwrite a previous run (use --force)",
            p.display()
        );
    }
    Ok(())
}

/// The box of `--box FILE`, each name resolved by `resolve` (see `bounds::parse`).
pub(super) fn read_box(path: &Path, resolve: &bounds::Resolve<'_>) -> Result<Bounds> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {file}"))?;
    Ok(bounds::parse(&text, &file, resolve)?)
}
