//! Which scans of a dataset a command works on: the `--sequences` and `--list` options that
//! convert, stats and eval share, their checks, and the dealing of the selection to a `--shard`.
//! Each command keeps its own message for a selection that ends empty (what it says depends on
//! what else narrowed it).

use super::Printer;
use lasermix::input::dataset::Dataset;
use std::path::PathBuf;

#[derive(clap::Args, Debug, Clone, Default)]
pub struct SelectArgs {
    /// Only these sequences or scenes (comma-separated)
    #[arg(long, value_delimiter = ',')]
    pub sequences: Vec<String>,
    /// Only the scans of this list (ids, LaserMix paths, nuScenes tokens or .pcd.bin files, or an
    /// mmdet3d info pickle)
    #[arg(long)]
    pub list: Option<PathBuf>,
}

impl SelectArgs {
    /// Whether `--sequences` or `--list` was given.
    pub fn narrowed(&self) -> bool {
        !self.sequences.is_empty() || self.list.is_some()
    }

    /// Keeps of `indices` (scans of `ds`) those of the sequences and of the list; a list entry
    /// that is not in `ds` is warned of. Returns the number of such entries.
    pub fn apply(
        &self,
        p: &Printer,
        ds: &Dataset,
        indices: &mut Vec<usize>,
    ) -> anyhow::Result<usize> {
        if !self.sequences.is_empty() {
            let wanted = check_sequences(&self.sequences, ds)?;
            indices.retain(|&i| wanted.contains(&ds.scans[i].sequence));
        }
        let Some(list) = &self.list else {
            return Ok(0);
        };
        let names = lasermix::split::files::read_given(list)?;
        if names.is_empty() {
            anyhow::bail!("--list {}: the list names no scan", list.display());
        }
        let resolved = lasermix::input::lists::resolve(ds, &names);
        for m in &resolved.missing {
            p.warn(format!(
                "{}: {m} is not in {}",
                list.display(),
                ds.root.display()
            ));
        }
        let keep: std::collections::HashSet<usize> = resolved.indices.into_iter().collect();
        indices.retain(|i| keep.contains(i));
        Ok(resolved.missing.len())
    }
}

/// The scans of `indices` that shard `s` takes (sorted by id, dealt round robin), said on `p`.
pub fn deal(
    p: &Printer,
    ds: &Dataset,
    indices: Vec<usize>,
    s: lasermix::output::shard::Shard,
) -> Vec<usize> {
    let ids: Vec<&str> = indices.iter().map(|&i| ds.scans[i].id.as_str()).collect();
    let all = indices.len();
    let mine: Vec<usize> = s.deal(&ids).into_iter().map(|k| indices[k]).collect();
    p.line(format!(
        "shard {s}: {} of the {all} selected scans",
        mine.len()
    ));
    mine
}

/// The sequences (or scenes, or MCAP topics) of the dataset, in order: `00, 01`.
pub fn found_sequences(ds: &Dataset) -> String {
    let mut seen: Vec<&str> = Vec::new();
    for s in ds.scans.iter().filter(|s| !s.sequence.is_empty()) {
        if !seen.contains(&s.sequence.as_str()) {
            seen.push(&s.sequence);
        }
    }
    if seen.is_empty() {
        // a single file, a nuScenes folder without its tables
        "none: its scans have no sequence or scene".into()
    } else {
        seen.iter()
            .map(|s| lasermix::input::paths::printable(s, false))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// `--sequences`: the names given (empty items, as in `,,`, are no names); every one must be a
/// sequence of the dataset.
fn check_sequences(given: &[String], ds: &Dataset) -> anyhow::Result<Vec<String>> {
    let wanted: Vec<String> = given
        .iter()
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .collect();
    if wanted.is_empty() {
        anyhow::bail!(
            "--sequences names no sequence (sequences in {}: {})",
            ds.root.display(),
            found_sequences(ds)
        );
    }
    let missing: Vec<String> = wanted
        .iter()
        .filter(|w| !ds.scans.iter().any(|s| &s.sequence == *w))
        .map(|w| lasermix::input::paths::printable(w, false).into_owned())
        .collect();
    if !missing.is_empty() {
        anyhow::bail!(
            "--sequences: no sequence {} in {} (sequences found: {})",
            missing.join(", "),
            ds.root.display(),
            found_sequences(ds)
        );
    }
    Ok(wanted)
}
