//! `convert`'s guard for its cache folder: [`check_cache`] resumes a cache of the same parameters
//! and refuses one of other parameters unless `overwrite`; [`ready_cache`], called under the
//! cache's lock, removes the previous cache's own outputs (with `overwrite`; a shard only its own)
//! and checks the folder writable.

use super::contents::files;
use super::layout::CONVERT;
use super::prepare::create_writable;
use crate::core::error::{Advice, Error, Result};
use crate::output::cache::files;
use std::path::Path;

/// The fingerprints of the manifests in `cache` (`manifest.json` and the shard manifests), or,
/// without any, of the finished scan folders an interrupted run left.
fn cache_fingerprints(cache: &Path) -> Vec<(String, String)> {
    let mut fps = Vec::new();
    let Ok(rd) = std::fs::read_dir(cache) else {
        return fps;
    };
    for e in rd.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name == files::MANIFEST
            || (name.starts_with("manifest.shard-") && name.ends_with(".json"))
        {
            if let Ok(m) = crate::output::cache::manifest::read_manifest(&e.path()) {
                fps.push((name, m.fingerprint));
            }
        }
    }
    if fps.is_empty() {
        let mut all = Vec::new();
        let _ = files(&cache.join("scans"), &mut Vec::new(), &mut all);
        for (parts, _) in all.iter().filter(|(_, marked)| *marked) {
            let meta = cache.join("scans").join(parts.join("/")).join(files::META);
            let fp = std::fs::read(&meta)
                .ok()
                .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
                .and_then(|v| v.get("fingerprint")?.as_str().map(str::to_owned));
            if let Some(fp) = fp {
                fps.push((format!("scans/{}/meta.json", parts.join("/")), fp));
                break;
            }
        }
    }
    fps
}

/// `convert`'s guard for `cache`, whose run has parameter fingerprint `fingerprint`: a cache of
/// the same parameters (shards included) is resumed as it is; one of other parameters is refused
/// unless `overwrite`. Other files may share the folder. Nothing is written or created here:
/// [`ready_cache`] does that once the command has checked everything else, so that a refused run
/// leaves no folder behind.
pub fn check_cache(cache: &Path, fingerprint: &str, overwrite: bool) -> Result<()> {
    let other = cache_fingerprints(cache)
        .into_iter()
        .find(|(_, fp)| fp != fingerprint);
    if let (Some((file, _)), false) = (&other, overwrite) {
        return Err(Error::advised(
            cache,
            format!("holds a cache made with other parameters ({file})"),
            Advice::OverwriteOrElsewhere,
        ));
    }
    Ok(())
}

/// What one shard of a `convert` run owns in a cache that its shards share: its manifest's file
/// name, its scans' folders (relative to `scans/`) and its previews' file names.
pub struct ShardFiles<'a> {
    /// its manifest's file name (`manifest.shard-I-of-N.json`)
    pub manifest: &'a str,
    /// its scans' folders, relative to `scans/`
    pub scan_dirs: &'a [String],
    /// its previews' file names, in `preview/`
    pub previews: &'a [String],
}

/// Readies a cache that [`check_cache`] accepted, under the cache's lock: with `overwrite`,
/// lasermix's previous cache outputs are removed first (marked scan folders, manifests, previews;
/// everything else is kept) — with `shard`, only that shard's, never another shard's; the folder
/// is then checked once to be writable.
pub fn ready_cache(cache: &Path, overwrite: bool, shard: Option<ShardFiles<'_>>) -> Result<()> {
    if overwrite && cache.is_dir() {
        remove_cache(cache, shard.as_ref())?;
    }
    create_writable(cache)
}

/// Removes a cache's own outputs: manifests, `preview/*.png`, and the scan folders under `scans/`
/// that carry lasermix's marker ([`crate::input::paths::remove_scan_dir`]); everything else is kept.
/// With `shard`, only the files it names.
fn remove_cache(cache: &Path, shard: Option<&ShardFiles<'_>>) -> Result<()> {
    let rm = |p: &Path| std::fs::remove_file(p).map_err(|e| Error::io(p, e));
    for e in std::fs::read_dir(cache)
        .map_err(|e| Error::io(cache, e))?
        .flatten()
    {
        let name = e.file_name().to_string_lossy().into_owned();
        let is_file = e.file_type().is_ok_and(|t| t.is_file());
        let mine = shard.is_none_or(|s| s.manifest == name);
        if is_file && mine && (CONVERT.file)(&[name.as_str()]) {
            rm(&e.path())?;
        }
    }
    let preview = cache.join("preview");
    if std::fs::symlink_metadata(&preview).is_ok_and(|m| m.is_dir()) {
        for e in std::fs::read_dir(&preview)
            .map_err(|e| Error::io(&preview, e))?
            .flatten()
        {
            let name = e.file_name().to_string_lossy().into_owned();
            let mine = shard.is_none_or(|s| s.previews.contains(&name));
            if e.file_type().is_ok_and(|t| t.is_file()) && name.ends_with(".png") && mine {
                rm(&e.path())?;
            }
        }
    }
    let scans = cache.join("scans");
    if std::fs::symlink_metadata(&scans).is_ok_and(|m| m.is_dir()) {
        let mut all = Vec::new();
        files(&scans, &mut Vec::new(), &mut all)?;
        for (parts, _) in all.iter().filter(|(_, marked)| *marked) {
            let rel = parts.join("/");
            if shard.is_some_and(|s| !s.scan_dirs.contains(&rel)) {
                continue;
            }
            let dir = scans.join(&rel);
            if std::fs::symlink_metadata(&dir).is_ok_and(|m| m.is_dir()) {
                crate::input::paths::remove_scan_dir(cache, &dir)?;
            }
        }
    }
    Ok(())
}
