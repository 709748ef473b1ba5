//! An output folder readied under its writers' locks, for the commands whose outputs are a few
//! files replaced whole (`stats`, `eval`, `split`, `synth`): one unsharded run per folder, or one run per shard, and
//! an unsharded run and a shard exclude each other ([`crate::output::lock`]). The refusals that
//! need no lock come first (nothing is created), then the folder is created and locked, and
//! readied by [`prepare`] (unsharded: checked again under the lock, since another writer may have
//! written in between) or [`prepare_shard_files`].

use super::layout::Layout;
use super::prepare::{check, prepare};
use super::shards::prepare_shard_files;
use crate::core::error::{Error, Result};
use crate::output::lock::{lock_as, unless_busy, CacheLock, Writers};
use crate::output::shard::Shard;
use std::path::Path;

/// Readies `out` for `layout`'s command (`overwrite` as [`prepare`]; `shard`: one shard of a run
/// whose shards share `out`); the lock is held as long as the returned value lives. A refusal of
/// the folder's contents names the folder's writer instead where another writer holds it now.
pub fn ready_locked(
    out: &Path,
    overwrite: bool,
    layout: &Layout,
    shard: Option<Shard>,
    writers: &Writers,
) -> Result<CacheLock> {
    if shard.is_none() {
        unless_busy(out, writers, check(out, overwrite, layout))?;
    } else if out.exists() && !out.is_dir() {
        return Err(Error::invalid(out, "exists and is not a folder"));
    }
    let held = lock_out(out, shard, writers)?;
    match shard {
        Some(s) => prepare_shard_files(out, layout, s)?,
        None => prepare(out, overwrite, layout)?,
    }
    Ok(held)
}

/// Creates `out` where it is missing and takes its writers' locks (one unsharded writer, or one
/// per shard), before the caller removes or writes anything there.
pub fn lock_out(out: &Path, shard: Option<Shard>, writers: &Writers) -> Result<CacheLock> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    lock_as(out, shard.map(|s| (s.index, s.count)), writers)
}
