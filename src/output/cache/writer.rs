//! Writing a cache: one marked folder per scan ([`ScanWriter`]), arrays written atomically, the
//! source stamps, then `meta.json` last, recording the size of every array. A folder is complete
//! ([`completed`]) when its `meta.json` carries the current fingerprint, lists every array the
//! parameters call for, and every array is a regular file of the size recorded; a rerun also redoes
//! it when its sources changed ([`super::sources`]). Also the clean-up of a killed run's temporary
//! files.

use super::files;
use super::manifest::ScanEntry;
use crate::core::error::{Error, Result};
use crate::core::kind::Kind;
use crate::input::dataset::ScanRef;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A scan folder being written: `CACHE/scans/<scan_dir>`.
pub struct ScanWriter {
    /// the folder, relative to the cache (`scans/…`), as the manifest records it
    pub rel: String,
    /// the folder's path: the cache joined with `rel`
    pub dir: PathBuf,
    /// the arrays written so far and their sizes in bytes
    files: BTreeMap<String, u64>,
}

impl ScanWriter {
    /// Starts the folder of scan `id`: a previous folder of lasermix's is removed (anything else
    /// there is an error), and a new one is made and marked (see [`crate::input::paths::MARKER`]).
    pub fn begin(cache: &Path, kind: Kind, id: &str) -> Result<ScanWriter> {
        let rel = format!("scans/{}", crate::input::paths::scan_dir(kind, id));
        let dir = cache.join(&rel);
        crate::input::paths::remove_scan_dir(cache, &dir)?;
        crate::input::paths::create_scan_dir(cache, &dir)?;
        Ok(ScanWriter {
            rel,
            dir,
            files: BTreeMap::new(),
        })
    }

    /// Writes one array of the scan (see docs/cache-format.md for the names).
    pub fn array<T: crate::input::formats::npy::Element>(
        &mut self,
        name: &str,
        shape: &[usize],
        data: &[T],
    ) -> Result<()> {
        let path = self.dir.join(name);
        crate::input::formats::npy::write(&path, shape, data)?;
        let size = std::fs::symlink_metadata(&path)
            .map_err(|e| Error::io(&path, e))?
            .len();
        self.files.insert(name.to_string(), size);
        Ok(())
    }

    /// Writes the source stamps, then `meta.json` (the fingerprint, the scan's entry and the size
    /// of every array): the folder is complete.
    pub fn finish(
        self,
        fingerprint: &str,
        entry: &ScanEntry,
        stamps: &[super::sources::SourceStamp],
    ) -> Result<()> {
        super::sources::write(&self.dir, stamps)?;
        let meta = Meta {
            fingerprint: fingerprint.to_string(),
            entry: entry.clone(),
            files: self.files,
        };
        let bytes = serde_json::to_vec_pretty(&meta)
            .map_err(|e| Error::invalid(&self.dir, e.to_string()))?;
        crate::core::atomic::write(&self.dir.join(files::META), &bytes)
    }
}

/// Removes the folder of scan `id` after a failure, when it is lasermix's (nothing else is touched).
pub fn discard(cache: &Path, kind: Kind, id: &str) {
    let dir = cache
        .join("scans")
        .join(crate::input::paths::scan_dir(kind, id));
    let _ = crate::input::paths::remove_scan_dir(cache, &dir);
}

/// A scan folder's `meta.json`.
#[derive(Serialize, Deserialize)]
struct Meta {
    fingerprint: String,
    entry: ScanEntry,
    /// every array of the folder and its size in bytes (a `meta.json` without it, from lasermix
    /// 0.1.0, does not parse, so its scan is redone)
    files: BTreeMap<String, u64>,
}

/// The arrays that a scan converted with `params` must have (`labeled`: it has labels).
pub fn expected_files(params: &super::manifest::Params, labeled: bool) -> Vec<&'static str> {
    let mut v = Vec::new();
    if params.range.is_some() {
        v.extend([files::RANGE, files::RANGE_INDEX, files::POINT_PIXEL]);
        if labeled {
            v.push(files::RANGE_LABEL);
        }
    }
    if params.voxel.is_some() {
        v.extend([files::VOXEL_COORD, files::VOXEL_CELLS]);
        if labeled {
            v.push(files::VOXEL_LABEL);
        }
    }
    if labeled {
        v.push(files::POINT_LABEL);
    }
    v
}

/// The entry of scan `id` when its folder is complete for `params` (fingerprint `fp`): its
/// `meta.json` carries `fp` and lists every array `params` call for, and every array listed is a
/// regular file of the recorded size. The sources are not looked at (see [`completed`]).
pub fn complete_folder(
    cache: &Path,
    kind: Kind,
    id: &str,
    params: &super::manifest::Params,
    fp: &str,
) -> Option<(PathBuf, ScanEntry)> {
    let dir = cache
        .join("scans")
        .join(crate::input::paths::scan_dir(kind, id));
    // a real folder inside the cache: a link (to a complete folder elsewhere) is never complete,
    // so that no manifest points out of its cache
    let real = std::fs::symlink_metadata(&dir).is_ok_and(|m| m.is_dir());
    if !real || crate::input::paths::inside(cache, &dir, "the cache").is_err() {
        return None;
    }
    folder_entry(&dir, id, params, fp).map(|e| (dir, e))
}

/// The entry recorded in the scan folder `dir` when it is complete for scan `id` under `params`
/// (fingerprint `fp`): see [`complete_folder`].
pub fn folder_entry(
    dir: &Path,
    id: &str,
    params: &super::manifest::Params,
    fp: &str,
) -> Option<ScanEntry> {
    check_folder(dir, id, params, fp).ok()
}

/// [`folder_entry`], or why the folder is not complete.
pub fn check_folder(
    dir: &Path,
    id: &str,
    params: &super::manifest::Params,
    fp: &str,
) -> std::result::Result<ScanEntry, String> {
    let unfinished = |why: &str| format!("{why}: the scan's folder is unfinished");
    let bytes = crate::input::formats::read_regular(&dir.join(files::META), 1 << 20, files::META)
        .map_err(|_| unfinished("no readable meta.json"))?;
    let meta: Meta = serde_json::from_slice(&bytes)
        .map_err(|_| unfinished("meta.json is not one lasermix wrote"))?;
    if meta.fingerprint != fp || meta.entry.id != id {
        return Err(unfinished(
            "its meta.json is of another scan or of other parameters than the manifest's",
        ));
    }
    if let Some(n) = expected_files(params, meta.entry.labeled)
        .into_iter()
        .find(|n| !meta.files.contains_key(*n))
    {
        return Err(unfinished(&format!("meta.json lists no {n}")));
    }
    for (name, &size) in &meta.files {
        match std::fs::symlink_metadata(dir.join(name)) {
            Ok(m) if m.is_file() && m.len() == size => {}
            Ok(m) if m.is_file() => {
                return Err(format!(
                    "{name} is {} bytes, where meta.json records {size}: the array was changed \
                     after it was written",
                    m.len()
                ))
            }
            // a cache's arrays are files of its own: a link (out of the cache, or anywhere) is
            // never read through
            Ok(m) if m.file_type().is_symlink() => {
                return Err(format!(
                    "{name} is a symbolic link, and a cache's arrays are its own files (a link could lead outside the cache)"
                ))
            }
            _ => return Err(unfinished(&format!("{name} is missing or not a file"))),
        }
    }
    Ok(meta.entry)
}

/// The entry of scan `r`, already converted with `params` (fingerprint `fp`), when its folder is
/// complete ([`complete_folder`]) and its sources are unchanged since (size and modification time,
/// and the sha256 when `stamper` verifies).
pub fn completed(
    cache: &Path,
    kind: Kind,
    r: &ScanRef,
    params: &super::manifest::Params,
    fp: &str,
    stamper: &super::sources::Stamper,
) -> Option<ScanEntry> {
    let (dir, entry) = complete_folder(cache, kind, &r.id, params, fp)?;
    let recorded = super::sources::read(&dir)?;
    stamper
        .unchanged(&recorded, &r.source_paths())
        .then_some(entry)
}

/// Removes the temporary files that an interrupted run left for the files `targets` (names of
/// files in `dir` that this run is about to write): lasermix's own temporary names for those
/// files only, so that other programs' files and other shards' files are never touched.
pub fn clean_stale(dir: &Path, targets: &[String]) {
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let is_file = e.file_type().is_ok_and(|t| t.is_file());
            if is_file
                && targets
                    .iter()
                    .any(|t| crate::core::atomic::is_temp_for(&name, t))
            {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

/// The file names of the previews of scan `r` (in `CACHE/preview`).
pub fn preview_names(kind: Kind, r: &ScanRef) -> [String; 2] {
    let name = crate::input::paths::scan_dir(kind, &r.id).replace('/', "_");
    [format!("{name}_range.png"), format!("{name}_label.png")]
}

/// The manifest [`merge`] would write, every check made, nothing written: the shard manifests
/// joined ([`super::manifest::merged`]), and every scan folder they list here and complete (shard
/// folders copied together, one per machine, may have lost one), as a rerun finds it.
pub fn merged(cache: &Path) -> Result<super::manifest::Manifest> {
    let m = super::manifest::merged(cache)?;
    let missing: Vec<&str> = m
        .scans
        .iter()
        .filter(|e| {
            let complete = crate::input::paths::relative(cache, &e.dir)
                .ok()
                .map(|rel| cache.join(rel))
                .filter(|dir| crate::input::paths::inside(cache, dir, "the cache").is_ok())
                .and_then(|dir| folder_entry(&dir, &e.id, &m.params, &m.fingerprint));
            complete.is_none()
        })
        .map(|e| e.dir.as_str())
        .collect();
    if let Some(first) = missing.first() {
        return Err(Error::invalid(
            cache,
            format!(
                "{} of the {} scan folders the shard manifests list are missing or incomplete \
                 (the first: {}); copy them from their shard's output, or convert that shard \
                 again; not merging",
                missing.len(),
                m.scans.len(),
                crate::input::paths::printable(first, false)
            ),
        ));
    }
    Ok(m)
}

/// Joins the shard manifests of `cache` into `manifest.json` ([`merged`]'s checks made first).
pub fn merge(cache: &Path) -> Result<super::manifest::Manifest> {
    let m = merged(cache)?;
    super::manifest::write_manifest(&super::manifest::manifest_path(cache, None), &m)?;
    Ok(m)
}
