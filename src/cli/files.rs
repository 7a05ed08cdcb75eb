//! Output files of the commands: what a previous run wrote is not overwritten without `--force`.

use anyhow::{Result, bail};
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
