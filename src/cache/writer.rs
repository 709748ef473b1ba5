//! Writing a cache: one marked folder per scan ([`ScanWriter`]), arrays written atomically,
//! `meta.json` last — so a folder is complete exactly when its `meta.json` carries the current
//! fingerprint ([`completed`]) — and the clean-up of a killed run's temporary files.

use super::manifest::ScanEntry;
use crate::dataset::{Kind, ScanRef};
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A scan folder being written: `CACHE/scans/<scan_dir>`.
pub struct ScanWriter {
    /// the folder, relative to the cache (`scans/…`), as the manifest records it
    pub rel: String,
    pub dir: PathBuf,
}

impl ScanWriter {
    /// Starts the folder of scan `id`: a previous folder of lasermix's is removed (anything else
    /// there is an error), and a new one is made and marked (see [`crate::paths::MARKER`]).
    pub fn begin(cache: &Path, kind: Kind, id: &str) -> Result<ScanWriter> {
        let rel = format!("scans/{}", crate::paths::scan_dir(kind, id));
        let dir = cache.join(&rel);
        crate::paths::remove_scan_dir(cache, &dir)?;
        crate::paths::create_scan_dir(cache, &dir)?;
        Ok(ScanWriter { rel, dir })
    }

    /// Writes one array of the scan (see docs/cache-format.md for the names).
    pub fn array<T: crate::npy::Element>(
        &self,
        name: &str,
        shape: &[usize],
        data: &[T],
    ) -> Result<()> {
        crate::npy::write(&self.dir.join(name), shape, data)
    }

    /// Writes `meta.json` (the scan's entry and the fingerprint): the folder is complete.
    pub fn finish(self, fingerprint: &str, entry: &ScanEntry) -> Result<()> {
        let meta = Meta {
            fingerprint: fingerprint.to_string(),
            entry: entry.clone(),
        };
        let bytes = serde_json::to_vec_pretty(&meta)
            .map_err(|e| Error::invalid(&self.dir, e.to_string()))?;
        crate::atomic::write(&self.dir.join("meta.json"), &bytes)
    }
}

/// Removes the folder of scan `id` after a failure, when it is lasermix's (nothing else is touched).
pub fn discard(cache: &Path, kind: Kind, id: &str) {
    let dir = cache.join("scans").join(crate::paths::scan_dir(kind, id));
    let _ = crate::paths::remove_scan_dir(cache, &dir);
}

#[derive(Serialize, Deserialize)]
struct Meta {
    fingerprint: String,
    entry: ScanEntry,
}

/// The entry of a scan already converted with fingerprint `fp`, if its folder is complete.
pub fn completed(cache: &Path, kind: Kind, id: &str, fp: &str) -> Option<ScanEntry> {
    let path = cache
        .join("scans")
        .join(crate::paths::scan_dir(kind, id))
        .join("meta.json");
    let meta: Meta = serde_json::from_slice(&std::fs::read(path).ok()?).ok()?;
    (meta.fingerprint == fp).then_some(meta.entry)
}

/// Removes the temporary files that an interrupted run left for the files `targets` (names of
/// files in `dir` that this run is about to write): lasermix's own temporary names for those
/// files only, so that other programs' files and other shards' files are never touched.
pub fn clean_stale(dir: &Path, targets: &[String]) {
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let is_file = e.file_type().is_ok_and(|t| t.is_file());
            if is_file && targets.iter().any(|t| crate::atomic::is_temp_for(&name, t)) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

/// The file names of the previews of scan `r` (in `CACHE/preview`).
pub fn preview_names(kind: Kind, r: &ScanRef) -> [String; 2] {
    let name = crate::paths::scan_dir(kind, &r.id).replace('/', "_");
    [format!("{name}_range.png"), format!("{name}_label.png")]
}
