//! Scan lists: one scan per line in any of the formats users have — lasermix ids (`SS/FFFFFF`,
//! sample_data tokens, `<topic>/<index>`), LaserMix's KITTI paths
//! (`…/sequences/train/SS/velodyne/FFFFFF.bin`) or nuScenes sample tokens — resolved against a dataset.

use crate::core::error::{Error, Result};
use crate::input::dataset::Dataset;
use std::collections::HashMap;
use std::path::Path;

/// One line of a list, as written.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Entry {
    /// a lasermix scan id
    Id(String),
    /// a KITTI path naming sequence and frame
    KittiPath {
        /// the sequence folder's name (`SS`)
        sequence: String,
        /// the file's stem (`FFFFFF`)
        frame: String,
    },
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

/// Whether standard input was read as a list (`-`): it can be read once.
static STDIN_READ: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// The bytes of a list or pairs file, read whole, at most [`MAX_LIST_BYTES`]: a regular file, a
/// pipe (a FIFO, or `/dev/fd/N` as a shell's `<(…)` gives) or, for `-`, standard input (once per
/// run). Lists are small text the user hands over; anything else (a directory, a device such as
/// `/dev/zero`, a socket) is refused, as every dataset file that is not regular is.
pub fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    use std::io::Read;
    let kind = "a list";
    let take = |r: &mut dyn Read| -> Result<Vec<u8>> {
        let mut bytes = Vec::new();
        r.take(MAX_LIST_BYTES + 1)
            .read_to_end(&mut bytes)
            .map_err(|e| Error::io(path, e))?;
        if bytes.len() as u64 > MAX_LIST_BYTES {
            return Err(crate::input::formats::too_large(
                path,
                bytes.len() as u64,
                kind,
                MAX_LIST_BYTES,
            ));
        }
        Ok(bytes)
    };
    if path.as_os_str() == "-" {
        if STDIN_READ.swap(true, std::sync::atomic::Ordering::Relaxed) {
            return Err(Error::invalid(
                path,
                "standard input was already read as another list; give this one as a file",
            ));
        }
        return take(&mut std::io::stdin().lock());
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
        if meta.file_type().is_fifo() {
            // a pipe: opened for reading, it waits for its writer, as a shell's reader does
            let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
            return take(&mut f);
        }
    }
    crate::input::formats::read_regular(path, MAX_LIST_BYTES, kind)
}

/// Whether `path` names a pipe or standard input rather than a file (`-`, a FIFO, `/dev/fd/N`).
pub fn is_stream(path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if std::fs::metadata(path).is_ok_and(|m| m.file_type().is_fifo()) {
            return true;
        }
    }
    path.as_os_str() == "-"
}

/// A list's bytes as text: UTF-8, a leading byte-order mark dropped (`path` names it in an error).
pub fn text_of(bytes: Vec<u8>, path: &Path) -> Result<String> {
    let text = String::from_utf8(bytes).map_err(|_| Error::invalid(path, "not UTF-8 text"))?;
    // a UTF-8 byte-order mark (as Windows editors write) is not part of the first line
    Ok(match text.strip_prefix('\u{feff}') {
        Some(rest) => rest.to_string(),
        None => text,
    })
}

/// The text of a list or pairs file ([`read_bytes`], [`text_of`]).
pub fn read_text(path: &Path) -> Result<String> {
    text_of(read_bytes(path)?, path)
}

/// The entries of a list's text: one a line, blank lines and `#` comments skipped.
pub fn parse(text: &str) -> Vec<Entry> {
    text.lines()
        .filter(|l| !l.trim().is_empty() && !l.trim_start().starts_with('#'))
        .map(parse_line)
        .collect()
}

/// Reads a list file ([`read_text`], [`parse`]).
pub fn read(path: &Path) -> Result<Vec<Entry>> {
    Ok(parse(&read_text(path)?))
}

/// Entries resolved to dataset scan indices, plus those not found (as written).
pub struct Resolved {
    /// indices into the dataset's `scans` of the entries found, in list order
    pub indices: Vec<usize>,
    /// the entries not found, as written (a KITTI path as `SS/FFFFFF`)
    pub missing: Vec<String>,
}

/// Resolves entries one by one against a dataset: its maps are built once (by [`Resolver::new`])
/// and shared by every look-up. It owns its keys, so a long-lived reader (Python's `ds[key]`)
/// keeps one beside its dataset.
pub struct Resolver {
    by_id: HashMap<String, usize>,
    by_sample: HashMap<String, usize>,
    by_file: HashMap<String, usize>,
}

/// What a scan may be named by in a list.
pub struct ScanKeys<'k> {
    /// its id
    pub id: &'k str,
    /// its nuScenes sample token
    pub sample_token: Option<&'k str>,
    /// the path of its nuScenes `.pcd.bin` (None elsewhere)
    pub points_file: Option<&'k str>,
}

/// The file name a list line names a nuScenes scan by: `….pcd.bin` (a `samples/LIDAR_TOP/…`
/// path, as mmdet3d's infos and the devkit's tables give it, or the bare name), without its
/// folders; None for any other line.
pub fn nuscenes_file_name(line: &str) -> Option<&str> {
    let name = line.rsplit(['/', '\\']).next()?;
    (name.len() > ".pcd.bin".len() && name.ends_with(".pcd.bin")).then_some(name)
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

impl Resolver {
    /// Builds the id, sample-token and file-name maps of `ds`.
    pub fn new(ds: &Dataset) -> Self {
        let nuscenes = ds.kind == crate::core::kind::Kind::NuScenes;
        Self::from_keys(ds.scans.iter().map(|s| ScanKeys {
            id: &s.id,
            sample_token: s.sample_token.as_deref(),
            points_file: nuscenes.then(|| s.points_path().to_str()).flatten(),
        }))
    }

    /// Builds the maps from each scan's keys, in scan order (a cache's manifest entries give
    /// them as a dataset's scans do).
    pub fn from_keys<'k>(scans: impl Iterator<Item = ScanKeys<'k>>) -> Self {
        MAPS_BUILT.with(|c| c.set(c.get() + 1));
        let mut r = Resolver {
            by_id: HashMap::new(),
            by_sample: HashMap::new(),
            by_file: HashMap::new(),
        };
        for (i, k) in scans.enumerate() {
            r.by_id.insert(k.id.to_string(), i);
            if let Some(t) = k.sample_token {
                r.by_sample.insert(t.to_string(), i);
            }
            if let Some(name) = k.points_file.and_then(nuscenes_file_name) {
                r.by_file.insert(name.to_string(), i);
            }
        }
        r
    }

    /// The scan index of id `id` (exactly, as written).
    pub fn by_id(&self, id: &str) -> Option<usize> {
        self.by_id.get(id).copied()
    }

    /// Whether any scan has a sample token (a nuScenes dataset, or a cache made from one by
    /// this version of lasermix).
    pub fn has_sample_tokens(&self) -> bool {
        !self.by_sample.is_empty()
    }

    /// The scan index of one entry: ids and KITTI paths by scan id, tokens by sample_data token
    /// or by sample token, and a nuScenes `.pcd.bin` path by its file name.
    pub fn find(&self, e: &Entry) -> Option<usize> {
        match e {
            Entry::Id(id) => self
                .by_id
                .get(id.as_str())
                .or_else(|| self.by_file.get(nuscenes_file_name(id)?))
                .copied(),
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
/// pair's two scan indices, each `None` where that scan is missing (so pair k keeps its number,
/// and its failure names the scan missing).
pub fn resolve_pairs<'e>(
    ds: &Dataset,
    pairs: impl IntoIterator<Item = (&'e Entry, &'e Entry)>,
) -> Vec<(Option<usize>, Option<usize>)> {
    let r = Resolver::new(ds);
    pairs
        .into_iter()
        .map(|(a, b)| (r.find(a), r.find(b)))
        .collect()
}

/// Whether each entry names a scan of `ds` ([`resolve`]'s rule; the maps built once).
pub fn found(ds: &Dataset, entries: &[Entry]) -> Vec<bool> {
    let r = Resolver::new(ds);
    entries.iter().map(|e| r.find(e).is_some()).collect()
}

/// Resolves entries against `ds`: ids and KITTI paths by scan id, tokens by sample_data token
/// or by sample token, nuScenes `.pcd.bin` paths by file name ([`Resolver::find`]).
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
