//! Scan lists: one scan per line in any of the formats users have — lasermix ids (`SS/FFFFFF`,
//! sample_data tokens, `<topic>/<index>`), LaserMix's KITTI paths
//! (`…/sequences/train/SS/velodyne/FFFFFF.bin`) or nuScenes sample tokens — resolved against a dataset.

use crate::dataset::Dataset;
use crate::error::{Error, Result};
use std::collections::HashMap;
use std::path::Path;

/// One line of a list, as written.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Entry {
    /// a lasermix scan id
    Id(String),
    /// a KITTI path naming sequence and frame
    KittiPath { sequence: String, frame: String },
    /// a 32-hex token: a nuScenes sample or sample_data token
    Token(String),
}

/// Parses one non-empty line.
pub fn parse_line(line: &str) -> Entry {
    let line = line.trim();
    if line.ends_with(".bin") {
        let parts: Vec<&str> = line.split('/').filter(|p| !p.is_empty()).collect();
        if parts.len() >= 3 && parts[parts.len() - 2] == "velodyne" {
            let frame = parts[parts.len() - 1].trim_end_matches(".bin").to_string();
            return Entry::KittiPath {
                sequence: parts[parts.len() - 3].to_string(),
                frame,
            };
        }
    }
    if line.len() == 32 && line.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Entry::Token(line.to_ascii_lowercase());
    }
    Entry::Id(line.to_string())
}

/// The largest list or pairs file read: 256 MiB (a list of all 43k SemanticKITTI scans takes 0.4 MB).
pub const MAX_LIST_BYTES: u64 = 256 << 20;

/// The text of a list or pairs file: a regular UTF-8 file of at most [`MAX_LIST_BYTES`]; a leading
/// UTF-8 byte-order mark is dropped.
pub fn read_text(path: &Path) -> Result<String> {
    let bytes = crate::formats::read_regular(path, MAX_LIST_BYTES, "a list")?;
    let text = String::from_utf8(bytes).map_err(|_| Error::invalid(path, "not UTF-8 text"))?;
    // a UTF-8 byte-order mark (as Windows editors write) is not part of the first line
    Ok(match text.strip_prefix('\u{feff}') {
        Some(rest) => rest.to_string(),
        None => text,
    })
}

/// Reads a list file.
pub fn read(path: &Path) -> Result<Vec<Entry>> {
    let text = read_text(path)?;
    Ok(text
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.trim_start().starts_with('#'))
        .map(parse_line)
        .collect())
}

/// Entries resolved to dataset scan indices, plus those not found (as written).
pub struct Resolved {
    pub indices: Vec<usize>,
    pub missing: Vec<String>,
}

/// Resolves entries one by one against a dataset: its maps are built once (by [`Resolver::new`])
/// and shared by every look-up.
pub struct Resolver<'a> {
    by_id: HashMap<&'a str, usize>,
    by_sample: HashMap<&'a str, usize>,
}

thread_local! {
    static MAPS_BUILT: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

/// How many times this thread has built a dataset's look-up maps ([`Resolver::new`]): a command
/// resolving K entries should build them once, not K times (a 1 % SemanticKITTI split has ~400
/// pairs over ~19k scans; maps per pair cost ~10⁹ inserts). Tests read it; nothing else does.
pub fn maps_built() -> usize {
    MAPS_BUILT.with(|c| c.get())
}

impl<'a> Resolver<'a> {
    /// Builds the id and sample-token maps of `ds`.
    pub fn new(ds: &'a Dataset) -> Self {
        MAPS_BUILT.with(|c| c.set(c.get() + 1));
        Resolver {
            by_id: ds.index_by_id(),
            by_sample: ds
                .scans
                .iter()
                .enumerate()
                .filter_map(|(i, s)| s.sample_token.as_deref().map(|t| (t, i)))
                .collect(),
        }
    }
    /// The scan index of one entry: ids and KITTI paths by scan id, tokens by sample_data token
    /// or by sample token.
    pub fn find(&self, e: &Entry) -> Option<usize> {
        match e {
            Entry::Id(id) => self.by_id.get(id.as_str()).copied(),
            Entry::KittiPath { sequence, frame } => self
                .by_id
                .get(format!("{sequence}/{frame}").as_str())
                .copied(),
            Entry::Token(t) => self
                .by_id
                .get(t.as_str())
                .or_else(|| self.by_sample.get(t.as_str()))
                .copied(),
        }
    }
}

/// Resolves pairs of entries against `ds` with one [`Resolver`]: the k-th result is the k-th
/// pair's two scan indices, `None` where either scan is missing (so pair k keeps its number).
pub fn resolve_pairs<'e>(
    ds: &Dataset,
    pairs: impl IntoIterator<Item = (&'e Entry, &'e Entry)>,
) -> Vec<Option<(usize, usize)>> {
    let r = Resolver::new(ds);
    pairs
        .into_iter()
        .map(|(a, b)| Some((r.find(a)?, r.find(b)?)))
        .collect()
}

/// Resolves entries against `ds`: ids and KITTI paths by scan id, tokens by sample_data token
/// or by sample token.
pub fn resolve(ds: &Dataset, entries: &[Entry]) -> Resolved {
    let r = Resolver::new(ds);
    let mut indices = Vec::new();
    let mut missing = Vec::new();
    for e in entries {
        match r.find(e) {
            Some(i) => indices.push(i),
            None => missing.push(match e {
                Entry::Id(s) | Entry::Token(s) => s.clone(),
                Entry::KittiPath { sequence, frame } => format!("{sequence}/{frame}"),
            }),
        }
    }
    Resolved { indices, missing }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn parses_every_format() {
        assert_eq!(
            parse_line("/data_odometry_velodyne/dataset/sequences/train/01/velodyne/000876.bin"),
            Entry::KittiPath {
                sequence: "01".into(),
                frame: "000876".into()
            }
        );
        assert_eq!(
            parse_line("ae3d7a4d63d44736b635af04efea9730"),
            Entry::Token("ae3d7a4d63d44736b635af04efea9730".into())
        );
        assert_eq!(parse_line("07/001059"), Entry::Id("07/001059".into()));
    }
}
