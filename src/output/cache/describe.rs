//! What `lasermix info` says of lasermix's own cache folders: a `convert` cache and a
//! `mix --cache` output (a cache whose scans are mixed range images, with `mix.jsonl` beside it).
//! Read from the manifest and the scan folders' `meta.json`, no array opened: the scans per
//! sequence, the parameters, the sensor, the classes, and how complete it is (the scans whose
//! folders are complete, those listed whose folders are not, those that failed, and shard
//! manifests not yet merged).

use super::files;
use super::manifest::{LabelRecord, Params};
use super::reader::Cache;
use crate::core::error::Result;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// A cache, described.
#[derive(Clone, Debug, Serialize)]
pub struct CacheInfo {
    /// `cache` (convert) or `mix-cache` (mix --cache)
    pub kind: String,
    /// the cache folder described, as given
    pub root: String,
    /// the dataset the scans come from (the root `convert` or `mix --cache` read, and its kind)
    pub source: String,
    /// that dataset's kind, as `params.dataset` records it (`semantickitti`, `nuscenes`, ...)
    pub dataset: String,
    /// lasermix's version that wrote it
    pub version: String,
    /// scans the manifest lists
    pub scans: usize,
    /// scans listed per sequence, by sequence name
    pub sequences: BTreeMap<String, usize>,
    /// scans with labels (their label arrays written)
    pub labeled_scans: usize,
    /// points of the scans (a mix cache: filled pixels)
    pub points: u64,
    /// the range image, voxel grid, class indexing and sensor (`params.sensor`) it was made with
    pub params: Params,
    /// the label map the classes come from (None: a cache of lasermix before 0.1.1)
    pub labels: Option<LabelRecord>,
    /// the listed scans whose folders are complete
    pub finished: usize,
    /// the listed scans whose folders are missing or incomplete (first 20)
    pub incomplete: Vec<String>,
    /// how many listed scans' folders are missing or incomplete (all, not only the 20 named)
    pub incomplete_count: usize,
    /// the scans that failed when it was written (`id: error`)
    pub failed: Vec<String>,
    /// the source files read in part or not at all when it was written (`file: error`)
    pub lost_sources: Vec<String>,
    /// `mix --cache`: the pairs recorded in `mix.jsonl`
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pairs: Option<usize>,
    /// shard manifests beside `manifest.json` (`lasermix merge` joins them)
    pub shard_manifests: Vec<String>,
    /// whether `manifest.json` is the join of those shard manifests as they are now (a merge
    /// that ran since the last shard wrote); false without shard manifests
    pub merged: bool,
    /// whether every listed scan is complete, none failed and no source was lost
    pub complete: bool,
    /// the failed scans and lost sources, as every reader reports them ([`super::manifest::Manifest::losses`])
    #[serde(skip)]
    pub losses: Vec<super::manifest::Loss>,
}

/// Whether `root` is a cache folder (it has a `manifest.json`).
pub fn is_cache(root: &Path) -> bool {
    root.join(files::MANIFEST).is_file()
}

/// The shard manifests in `root` (`manifest.shard-I-of-N.json`), by name: a sharded `convert` or
/// `mix --cache` writes them, and `lasermix merge` joins them into `manifest.json`.
pub fn shard_manifests(root: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(root)
        .map(|rd| {
            rd.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with("manifest.shard-") && n.ends_with(".json"))
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    names
}

/// Describes the cache at `root` (see the module).
pub fn describe(root: &Path) -> Result<CacheInfo> {
    let cache = Cache::open(root)?;
    let m = cache.manifest();
    let mut sequences = BTreeMap::new();
    let (mut finished, mut incomplete, mut incomplete_count) = (0, Vec::new(), 0);
    for e in &m.scans {
        *sequences.entry(e.sequence.clone()).or_insert(0) += 1;
        let complete = cache.scan(&e.id).ok().is_some_and(|s| {
            super::writer::folder_entry(&s.dir, &e.id, &m.params, &m.fingerprint).is_some()
        });
        if complete {
            finished += 1;
        } else {
            incomplete_count += 1;
            if incomplete.len() < 20 {
                incomplete.push(e.id.clone());
            }
        }
    }
    let mix_lines = root.join("mix.jsonl");
    let pairs = if mix_lines.is_file() {
        let bytes = crate::input::formats::read_regular(
            &mix_lines,
            crate::input::lists::MAX_LIST_BYTES,
            "mix.jsonl",
        )?;
        let mut pairs: Vec<u64> = bytes
            .split(|&b| b == b'\n')
            .filter_map(|l| serde_json::from_slice::<serde_json::Value>(l).ok())
            .filter_map(|v| v["pair"].as_u64())
            .collect();
        pairs.dedup();
        Some(pairs.len())
    } else {
        None
    };
    let shard_manifests = shard_manifests(root);
    let merged = !shard_manifests.is_empty()
        && super::manifest::merged(root).is_ok_and(|joined| &joined == m);
    let failed: Vec<String> = m
        .failed
        .iter()
        .map(|f| format!("{}: {}", f.id, f.error))
        .collect();
    Ok(CacheInfo {
        kind: if pairs.is_some() {
            "mix-cache"
        } else {
            "cache"
        }
        .into(),
        root: root.display().to_string(),
        source: m.root.clone(),
        dataset: m.params.dataset.clone(),
        version: m.version.clone(),
        scans: m.scans.len(),
        sequences,
        labeled_scans: m.scans.iter().filter(|e| e.labeled).count(),
        points: m.scans.iter().map(|e| e.points as u64).sum(),
        params: m.params.clone(),
        labels: m.labels.clone(),
        finished,
        complete: incomplete_count == 0 && failed.is_empty() && m.lost_sources.is_empty(),
        losses: m.losses(),
        lost_sources: m
            .lost_sources
            .iter()
            .map(|f| format!("{}: {}", f.id, f.error))
            .collect(),
        incomplete,
        incomplete_count,
        failed,
        pairs,
        shard_manifests,
        merged,
    })
}
