//! Scans that are not finished: a folder that `mix` or `synth` is writing now, or stopped writing
//! midway (its lock file still names it, [`super::lock::stopped_writers`]), or the shards of a
//! mix not yet merged. Read as a dataset, its scans would be partial, and a mix's would lack
//! `mix.jsonl`, the record of the sensor and source they were made from (a mix of a recording
//! would read with SemanticKITTI's range image). Every reader of a dataset — each command, and
//! Python's `open` and `Cache` — refuses such a folder through [`check`].

use super::lock::{live_writers, stopped_writers, Writer};
use crate::core::error::{Advice, Error, Result};
use crate::input::formats::mix_record::MIX_RECORD;
use std::path::Path;

/// The commands whose output folders hold scans: datasets (`synth`) or mix outputs (`mix`).
const SCAN_WRITERS: [&str; 2] = ["mix", "synth"];

fn writes_scans(w: &Writer) -> bool {
    w.command
        .as_deref()
        .is_some_and(|c| SCAN_WRITERS.contains(&c))
}

/// The shard files of a mix run in `root` (`mix.shard-I-of-N.jsonl` and `.json`), by name,
/// where `root` holds no `mix.jsonl`; empty otherwise.
pub fn unmerged_mix_shards(root: &Path) -> Vec<String> {
    if root.join(MIX_RECORD).exists() {
        return Vec::new();
    }
    let stem = MIX_RECORD.trim_end_matches(".jsonl");
    let mut names: Vec<String> = std::fs::read_dir(root)
        .map(|rd| {
            rd.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| {
                    ["jsonl", "json"]
                        .iter()
                        .any(|ext| super::shard::parse_file_name(n, stem, ext).is_some())
                })
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    names
}

/// Refuses `root` where its scans are unfinished (see the module), naming the writer or the merge
/// that finishes them.
pub fn check(root: &Path) -> Result<()> {
    if let Some(w) = live_writers(root).into_iter().find(writes_scans) {
        return Err(Error::invalid(
            root,
            format!(
                "{} is writing its scans here now (it holds {}): read them when it has finished",
                w.who,
                w.lock.display()
            ),
        ));
    }
    if let Some(w) = stopped_writers(root).into_iter().find(writes_scans) {
        return Err(Error::advised(
            root,
            format!(
                "{} stopped before it finished writing here (its lock file {} still names it): the scans here are partial",
                w.who,
                w.lock.display()
            ),
            Advice::RerunOver,
        ));
    }
    let shards = unmerged_mix_shards(root);
    if !shards.is_empty() {
        return Err(Error::invalid(
            root,
            format!(
                "the shards of a mix output ({}), not yet merged: `lasermix merge {}` writes its {MIX_RECORD}, which records the sensor and source of these scans",
                shards.join(", "),
                root.display()
            ),
        ));
    }
    Ok(())
}
