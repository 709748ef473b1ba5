//! Readying an output folder for one whole (unsharded) run: [`check`] refuses a non-empty folder
//! unless `overwrite`, and anything in it that is not the command's; [`prepare`] then removes the
//! command's previous outputs and creates the folder, checked once to be writable
//! ([`create_writable`], which the shard and cache guards call too).

use super::contents::{has_files, refuse_foreign};
use super::layout::{hidden_own, Layout};
use crate::core::error::{Advice, Error, Result};
use std::path::Path;

/// Removes `layout`'s outputs from `out` after [`foreign`] found nothing else there.
fn remove_own(layout: &Layout, out: &Path) -> Result<()> {
    remove_own_but(layout, out, |_| false)
}

/// [`remove_own`], leaving also the entries whose names `keep` takes.
pub(super) fn remove_own_but(
    layout: &Layout,
    out: &Path,
    keep: impl Fn(&str) -> bool,
) -> Result<()> {
    for e in std::fs::read_dir(out).map_err(|e| Error::io(out, e))? {
        let e = e.map_err(|e| Error::io(out, e))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if hidden_own(layout, &name) || keep(&name) {
            continue;
        }
        let p = e.path();
        let ty = e.file_type().map_err(|er| Error::io(&p, er))?;
        if ty.is_dir() {
            std::fs::remove_dir_all(&p).map_err(|er| Error::io(&p, er))?;
        } else {
            std::fs::remove_file(&p).map_err(|er| Error::io(&p, er))?;
        }
    }
    Ok(())
}

/// Makes `out` (when missing) and checks once that a file can be written in it.
pub(super) fn create_writable(out: &Path) -> Result<()> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let probe = out.join(".lasermix-write-test");
    std::fs::write(&probe, b"").map_err(|e| Error::io(out, e))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Readies `out` for `layout`'s command: a missing or empty folder is created and checked to be
/// writable; a folder holding files is refused unless `overwrite`, and with it lasermix's previous
/// outputs of that command are removed — anything else there is refused, named, and left alone.
pub fn prepare(out: &Path, overwrite: bool, layout: &Layout) -> Result<()> {
    if check(out, overwrite, layout)? {
        remove_own(layout, out)?;
    }
    create_writable(out)
}

/// [`prepare`]'s refusals, without writing anything: Ok(true) when `overwrite` will remove
/// lasermix's previous outputs there. A command that locks `out` before it writes calls this
/// first, then creates the folder, locks it, and calls [`prepare`].
pub fn check(out: &Path, overwrite: bool, layout: &Layout) -> Result<bool> {
    match std::fs::symlink_metadata(out) {
        Ok(m) if !m.is_dir() && !out.is_dir() => {
            Err(Error::invalid(out, "exists and is not a folder"))
        }
        Ok(_) if has_files(layout, out)? => {
            if !overwrite {
                return Err(Error::advised(
                    out,
                    format!(
                        "is not empty: it may hold the previous outputs of lasermix {} there",
                        layout.command
                    ),
                    Advice::OverwriteOrElsewhere,
                ));
            }
            refuse_foreign(
                layout,
                out,
                "; nothing was removed",
                Some(Advice::MoveAwayOrElsewhere),
            )?;
            Ok(true)
        }
        _ => Ok(false),
    }
}
