//! Output folders that the shards of one run share: [`prepare_shard`] (and its check,
//! [`check_shard`]) for `mix` shards, which remove only their own outputs on `overwrite`;
//! [`prepare_shard_files`] for `stats` and `eval` shards, which write only their own shard files;
//! and [`prepare_merge`], which readies a finished set of shards for their merge.

use super::contents::{files, refuse_foreign};
use super::layout::{hidden_own, untemp, Layout};
use super::prepare::{create_writable, remove_own_but};
use crate::core::error::{Advice, Error, Result};
use std::path::Path;

/// [`prepare`](super::prepare) for one shard of a run whose shards share `out` (on one host or
/// many): the other shards' outputs may be there. `mine` tells the files of this shard (relative
/// parts, temporary names stripped; a marked scan folder by its folder's parts). A file that is not
/// one of `layout`'s outputs is refused, named; files of this shard are refused unless
/// `overwrite`, and with it exactly those are removed — never another shard's.
pub fn prepare_shard(
    out: &Path,
    overwrite: bool,
    layout: &Layout,
    mine: &dyn Fn(&[&str]) -> bool,
) -> Result<()> {
    for (parts, marked) in check_shard(out, overwrite, layout, mine)? {
        let path = out.join(parts.join("/"));
        if marked {
            crate::input::paths::remove_scan_dir(out, &path)?;
        } else {
            match std::fs::remove_file(&path) {
                // another shard, rerun at the same time, removed a file of the whole set first
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                r => r.map_err(|e| Error::io(&path, e))?,
            }
        }
    }
    create_writable(out)
}

/// [`prepare_shard`]'s refusals, without writing anything: the files of this shard that
/// `overwrite` will remove (and whether each is a marked scan folder).
pub fn check_shard(
    out: &Path,
    overwrite: bool,
    layout: &Layout,
    mine: &dyn Fn(&[&str]) -> bool,
) -> Result<Vec<(Vec<String>, bool)>> {
    match std::fs::symlink_metadata(out) {
        Ok(m) if !m.is_dir() && !out.is_dir() => {
            return Err(Error::invalid(out, "exists and is not a folder"))
        }
        Ok(_) => {}
        Err(_) => return Ok(Vec::new()),
    }
    refuse_foreign(
        layout,
        out,
        ": shards share their folder only with the other shards of their run",
        Some(Advice::MoveAwayOrElsewhere),
    )?;
    let mut all = Vec::new();
    files(out, &mut Vec::new(), &mut all)?;
    let own: Vec<(Vec<String>, bool)> = all
        .into_iter()
        .filter(|(parts, _)| {
            let mut v: Vec<&str> = parts.iter().map(String::as_str).collect();
            let last = v.len() - 1;
            v[last] = untemp(v[last]);
            !(v.len() == 1 && hidden_own(layout, v[0])) && mine(&v)
        })
        .collect();
    if let (Some((first, _)), false) = (own.first(), overwrite) {
        return Err(Error::advised(
            out,
            format!(
                "holds outputs of this shard from an earlier run ({})",
                first.join("/")
            ),
            Advice::OverwriteShardOrElsewhere,
        ));
    }
    Ok(own)
}

/// Readies `out` for one shard of a command whose shards write only their own shard files,
/// replaced atomically on a rerun (`stats`, `eval`; `mix` shards, which also write per-pair
/// outputs, use [`prepare_shard`]), in a folder the N shards share (on one host or many): a missing folder is created; a folder holding only `layout`'s outputs (other
/// shards' files, a previous merge) is accepted as it is — the shard writes and replaces only its
/// own files; anything else there is refused, named. Nothing is removed.
pub fn prepare_shard_files(
    out: &Path,
    layout: &Layout,
    shard: crate::output::shard::Shard,
) -> Result<()> {
    if let Ok(rd) = std::fs::read_dir(out) {
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let of = name
                .split_once(".shard-")
                .and_then(|(_, r)| r.split_once("-of-"))
                .and_then(|(_, r)| r.split_once('.'))
                .and_then(|(n, _)| n.parse::<usize>().ok());
            if of.is_some_and(|n| n != shard.count) && (layout.file)(&[untemp(&name)]) {
                return Err(Error::advised(
                    out,
                    format!(
                        "holds {name}, a shard of a run of {} shards, and this is shard {shard}: the shards of one run share a folder",
                        of.unwrap_or(0)
                    ),
                    Advice::ElsewhereOrRemoveShards,
                ));
            }
        }
    }
    match std::fs::symlink_metadata(out) {
        Ok(m) if !m.is_dir() && !out.is_dir() => {
            return Err(Error::invalid(out, "exists and is not a folder"));
        }
        Ok(_) => {
            refuse_foreign(
                layout,
                out,
                ": the shards of a run share a folder of their own",
                Some(Advice::Elsewhere),
            )?;
        }
        Err(_) => {}
    }
    create_writable(out)
}

/// Refuses a folder of shards that holds anything not one of `layout`'s outputs, naming it;
/// nothing is removed (for a merge that replaces its outputs in place).
pub fn check_merge(out: &Path, layout: &Layout) -> Result<()> {
    refuse_foreign(layout, out, "; nothing was merged (move it away)", None)
}

/// Readies the folder of a finished set of shards for their merge: anything that is not one of
/// `layout`'s outputs is refused, named; a previous merge's outputs are removed (the shard files
/// are kept), so that the merge leaves exactly what one unsharded run writes beside them.
pub fn prepare_merge(out: &Path, layout: &Layout) -> Result<()> {
    refuse_foreign(layout, out, "; nothing was merged (move it away)", None)?;
    // the shards' files stay: the merge reads them
    remove_own_but(layout, out, |name| name.contains(".shard-"))?;
    create_writable(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::folder::contents::foreign;
    use crate::output::folder::{MIX, STATS};

    /// A shard starting while another shard writes its record at the top of the shared folder
    /// sees that file by its temporary name: it is that shard's, not a foreign file (found by a
    /// CI run: `mix --shard 2/3` refused `.mix.shard-0-of-3.json.cJSoZE.lasermix.tmp`).
    #[test]
    fn another_shards_top_level_temporary_is_not_foreign() {
        let d = tempfile::tempdir().unwrap();
        let out = d.path();
        std::fs::write(out.join(".mix.shard-0-of-3.json.cJSoZE.lasermix.tmp"), b"{").unwrap();
        std::fs::write(out.join(".stats.shard-0-of-3.json.Ab12.lasermix.tmp"), b"{").unwrap();
        assert_eq!(
            foreign(&MIX, out).unwrap(),
            Some(".stats.shard-0-of-3.json.Ab12.lasermix.tmp".into())
        );
        std::fs::remove_file(out.join(".stats.shard-0-of-3.json.Ab12.lasermix.tmp")).unwrap();
        assert_eq!(foreign(&MIX, out).unwrap(), None);
        let shard = crate::output::shard::Shard::new(2, 3).unwrap();
        check_shard(out, false, &MIX, &|p: &[&str]| {
            p.first()
                .is_some_and(|n| n.starts_with(&crate::output::shard::file_name("mix", shard, "")))
        })
        .unwrap();
        let s = tempfile::tempdir().unwrap();
        std::fs::write(
            s.path().join(".stats.shard-0-of-3.json.Ab12.lasermix.tmp"),
            b"{",
        )
        .unwrap();
        prepare_shard_files(s.path(), &STATS, shard).unwrap();
    }
}
