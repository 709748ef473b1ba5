//! `convert`: each scan projected ([`crate::project`]) and voxelised ([`crate::voxel`]) once, and
//! cached as `.npy` arrays that numpy memory-maps. A scan's folder is complete when its `meta.json`
//! (written last) carries the current parameters' fingerprint; reruns skip complete scans and
//! redo the rest. Shards write their own manifests, which [`merge`] joins into one.

use crate::dataset::{Dataset, Kind, LoadOptions, ScanRef};
use crate::error::{Error, Result};
use crate::geometry::range_image::{project, RangeSpec, Rows};
use crate::geometry::voxel::{voxelize, VoxelSpec};
use crate::labels::ClassIndexing;
use crate::npy;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sha2::Digest;
use std::path::{Path, PathBuf};

/// Everything that decides a cache's bytes; recorded in the manifest and fingerprinted.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Params {
    pub dataset: String,
    pub range: Option<RangeSpecJson>,
    pub voxel: Option<VoxelSpecJson>,
    pub class_indexing: String,
    pub drop_invalid: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RangeSpecJson {
    pub height: usize,
    pub width: usize,
    pub fov_up_deg: f64,
    pub fov_down_deg: f64,
    pub rows: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VoxelSpecJson {
    pub grid: [usize; 3],
    pub min: [f64; 3],
    pub max: [f64; 3],
    pub vote_ignore: bool,
}

/// What to compute for each scan.
#[derive(Clone, Debug)]
pub struct ConvertSpec {
    pub range: Option<RangeSpec>,
    pub voxel: Option<VoxelSpec>,
    pub indexing: ClassIndexing,
    pub load: LoadOptions,
}

impl ConvertSpec {
    pub fn params(&self, kind: Kind) -> Params {
        Params {
            dataset: kind.name().into(),
            range: self.range.map(|r| RangeSpecJson {
                height: r.height,
                width: r.width,
                fov_up_deg: r.fov_up,
                fov_down_deg: r.fov_down,
                rows: if r.rows == Rows::Ring {
                    "ring".into()
                } else {
                    "inclination".into()
                },
            }),
            voxel: self.voxel.map(|v| VoxelSpecJson {
                grid: v.grid,
                min: v.min,
                max: v.max,
                vote_ignore: v.vote_ignore,
            }),
            class_indexing: match self.indexing {
                ClassIndexing::Ignore0 => "ignore0".into(),
                ClassIndexing::Mmdet3d => "mmdet3d".into(),
            },
            drop_invalid: self.load.drop_invalid,
        }
    }
}

/// A fingerprint of the parameters (sha256 of their JSON).
pub fn fingerprint(p: &Params) -> String {
    let json = serde_json::to_vec(p).unwrap_or_default();
    sha2::Sha256::digest(&json)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// One converted scan, as the manifest lists it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScanEntry {
    pub id: String,
    pub sequence: String,
    pub frame: usize,
    /// folder under the cache, relative
    pub dir: String,
    pub sources: Vec<String>,
    pub points: usize,
    pub filled_pixels: Option<usize>,
    pub occupied_voxels: Option<usize>,
    pub labeled: bool,
    pub dropped_points: usize,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Failure {
    pub id: String,
    pub error: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub tool: String,
    pub version: String,
    pub root: String,
    pub params: Params,
    pub fingerprint: String,
    pub scans: Vec<ScanEntry>,
    pub failed: Vec<Failure>,
}

#[derive(Serialize, Deserialize)]
struct Meta {
    fingerprint: String,
    entry: ScanEntry,
}

/// Converts one scan into `dir` (all files atomic, `meta.json` last).
pub fn convert_scan(
    ds: &Dataset,
    r: &ScanRef,
    spec: &ConvertSpec,
    cache: &Path,
    fp: &str,
) -> Result<ScanEntry> {
    let rel = format!("scans/{}", crate::paths::scan_dir(ds.kind, &r.id));
    let dir = cache.join(&rel);
    crate::paths::remove_scan_dir(cache, &dir)?;
    let loaded = ds.load(r, spec.load)?;
    crate::paths::create_scan_dir(cache, &dir)?;
    let scan = &loaded.scan;
    let n = scan.len();
    let classes = match (&scan.labels, &r.labels) {
        (Some(l), Some(path)) => Some(ds.label_map.map_labels(l, path, ClassIndexing::Ignore0)?),
        _ => None,
    };
    let out_index = |c: u8| ds.label_map.index(c, spec.indexing);
    let mut entry = ScanEntry {
        id: r.id.clone(),
        sequence: r.sequence.clone(),
        frame: r.frame,
        dir: rel,
        sources: r.sources(),
        points: n,
        filled_pixels: None,
        occupied_voxels: None,
        labeled: classes.is_some(),
        dropped_points: loaded.dropped,
    };
    if let Some(rs) = &spec.range {
        if rs.rows == Rows::Ring && scan.ring.is_none() {
            return Err(Error::invalid(
                r.points_path(),
                "--rows ring needs a ring column, and this scan has none",
            ));
        }
        let img = project(scan, rs);
        let (h, w) = (rs.height, rs.width);
        npy::write(&dir.join("range.npy"), &[5, h, w], &img.channels(scan))?;
        npy::write(&dir.join("range_index.npy"), &[h, w], &img.index)?;
        npy::write(
            &dir.join("point_pixel.npy"),
            &[n, 2],
            img.point_pixel.as_flattened(),
        )?;
        if let Some(c) = &classes {
            let out: Vec<u8> = c.iter().map(|&c| out_index(c)).collect();
            npy::write(
                &dir.join("range_label.npy"),
                &[h, w],
                &img.gather(&out, out_index(0)),
            )?;
        }
        entry.filled_pixels = Some(img.filled());
    }
    if let Some(vs) = &spec.voxel {
        let vox = voxelize(&scan.x, &scan.y, &scan.z, classes.as_deref(), vs);
        let coord = vox.point_cell.as_flattened();
        npy::write(&dir.join("voxel_coord.npy"), &[n, 3], coord)?;
        let cells = vox.cells.as_flattened();
        npy::write(&dir.join("voxel_cells.npy"), &[vox.cells.len(), 3], cells)?;
        if classes.is_some() {
            let labels: Vec<u8> = vox.labels.iter().map(|&c| out_index(c)).collect();
            npy::write(&dir.join("voxel_label.npy"), &[labels.len()], &labels)?;
        }
        entry.occupied_voxels = Some(vox.cells.len());
    }
    if let Some(c) = &classes {
        let out: Vec<u8> = c.iter().map(|&c| out_index(c)).collect();
        npy::write(&dir.join("point_label.npy"), &[n], &out)?;
    }
    let meta = Meta {
        fingerprint: fp.to_string(),
        entry: entry.clone(),
    };
    let bytes =
        serde_json::to_vec_pretty(&meta).map_err(|e| Error::invalid(&dir, e.to_string()))?;
    crate::atomic::write(&dir.join("meta.json"), &bytes)?;
    Ok(entry)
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

/// The outcome of a run.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Report {
    pub done: usize,
    pub skipped: usize,
    pub failed: usize,
    #[serde(skip)]
    pub entries: Vec<ScanEntry>,
    #[serde(skip)]
    pub failures: Vec<Failure>,
}

/// Converts the scans `indices` of `ds` into `cache`, skipping complete ones; `on_scan` is called
/// after each scan (for progress and per-scan error reporting).
pub fn run(
    ds: &Dataset,
    indices: &[usize],
    spec: &ConvertSpec,
    cache: &Path,
    on_scan: &(dyn Fn(&ScanRef, &Result<ScanEntry>) + Sync),
) -> Report {
    let fp = fingerprint(&spec.params(ds.kind));
    let results: Vec<(bool, Result<ScanEntry>)> = indices
        .par_iter()
        .map(|&i| {
            let r = &ds.scans[i];
            if let Some(e) = completed(cache, ds.kind, &r.id, &fp) {
                let res = Ok(e);
                on_scan(r, &res);
                return (true, res);
            }
            let res = convert_scan(ds, r, spec, cache, &fp);
            if res.is_err() {
                // only a folder this run marked as its own; anything else stays
                let dir = cache
                    .join("scans")
                    .join(crate::paths::scan_dir(ds.kind, &r.id));
                let _ = crate::paths::remove_scan_dir(cache, &dir);
            }
            on_scan(r, &res);
            (false, res)
        })
        .collect();
    let mut report = Report::default();
    for (&i, (skipped, res)) in indices.iter().zip(results) {
        match res {
            Ok(e) => {
                if skipped {
                    report.skipped += 1;
                } else {
                    report.done += 1;
                }
                report.entries.push(e);
            }
            Err(e) => {
                report.failed += 1;
                report.failures.push(Failure {
                    id: ds.scans[i].id.clone(),
                    error: e.to_string(),
                });
            }
        }
    }
    report
}

/// The manifest of a run.
pub fn manifest(ds: &Dataset, spec: &ConvertSpec, report: &Report) -> Manifest {
    let params = spec.params(ds.kind);
    let mut m = Manifest {
        tool: "lasermix".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        root: ds.root.display().to_string(),
        fingerprint: fingerprint(&params),
        params,
        scans: report.entries.clone(),
        failed: report.failures.clone(),
    };
    sort(&mut m);
    m
}

fn sort(m: &mut Manifest) {
    m.scans
        .sort_by(|a, b| (&a.sequence, a.frame, &a.id).cmp(&(&b.sequence, b.frame, &b.id)));
    m.failed.sort_by(|a, b| a.id.cmp(&b.id));
}

/// The manifest's file name: `manifest.json`, or `manifest.shard-I-of-N.json` for a shard.
pub fn manifest_path(cache: &Path, shard: Option<(usize, usize)>) -> PathBuf {
    match shard {
        Some((i, n)) => cache.join(format!("manifest.shard-{i}-of-{n}.json")),
        None => cache.join("manifest.json"),
    }
}

pub fn write_manifest(path: &Path, m: &Manifest) -> Result<()> {
    let mut bytes =
        serde_json::to_vec_pretty(m).map_err(|e| Error::invalid(path, e.to_string()))?;
    bytes.push(b'\n');
    crate::atomic::write(path, &bytes)
}

/// The largest manifest read: 1 GiB (SemanticKITTI's 43k scans take about 20 MB).
pub const MAX_MANIFEST_BYTES: u64 = 1 << 30;

/// Reads a manifest, refusing any scan folder that is not a safe relative path under `scans/`
/// (a manifest is data: a crafted `dir` must not make a reader leave the cache).
pub fn read_manifest(path: &Path) -> Result<Manifest> {
    let bytes = crate::formats::read_regular(path, MAX_MANIFEST_BYTES, "a cache manifest")?;
    let m: Manifest = serde_json::from_slice(&bytes).map_err(|e| Error::Json {
        path: path.into(),
        message: e.to_string(),
    })?;
    for e in &m.scans {
        let rel = crate::paths::relative(path, &e.dir)?;
        if !rel.starts_with("scans") || rel.components().count() < 2 {
            return Err(Error::invalid(
                path,
                format!(
                    "scan {:?} has dir {:?}, not a folder under scans/",
                    e.id, e.dir
                ),
            ));
        }
    }
    Ok(m)
}

/// Joins the shard manifests of `cache` into `manifest.json`: all N shards must be there and agree
/// on root and parameters.
pub fn merge(cache: &Path) -> Result<Manifest> {
    let mut shards: Vec<(usize, usize, PathBuf)> = Vec::new();
    for e in std::fs::read_dir(cache).map_err(|e| Error::io(cache, e))? {
        let p = e.map_err(|e| Error::io(cache, e))?.path();
        let name = p
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        if let Some(rest) = name
            .strip_prefix("manifest.shard-")
            .and_then(|r| r.strip_suffix(".json"))
        {
            if let Some((i, n)) = rest.split_once("-of-") {
                if let (Ok(i), Ok(n)) = (i.parse(), n.parse()) {
                    shards.push((i, n, p));
                }
            }
        }
    }
    if shards.is_empty() {
        return Err(Error::invalid(
            cache,
            "no manifest.shard-I-of-N.json files to merge",
        ));
    }
    shards.sort();
    // N comes from file names: compared with the files found, never allocated from
    let n = shards[0].1;
    let complete =
        shards.len() == n && shards.iter().enumerate().all(|(k, s)| s.0 == k && s.1 == n);
    if !complete {
        let found: Vec<String> = shards.iter().map(|s| format!("{}/{}", s.0, s.1)).collect();
        return Err(Error::invalid(
            cache,
            format!(
                "the shard manifests do not make one complete set of {n} (found {})",
                found.join(", ")
            ),
        ));
    }
    let mut merged: Option<Manifest> = None;
    for (i, _, p) in &shards {
        let m = read_manifest(p)?;
        match &mut merged {
            None => merged = Some(m),
            Some(acc) => {
                if acc.params != m.params || acc.root != m.root {
                    return Err(Error::invalid(
                        p,
                        format!("shard {i} was made with other parameters or another root"),
                    ));
                }
                acc.scans.extend(m.scans);
                acc.failed.extend(m.failed);
            }
        }
    }
    let mut m = merged.expect("at least one shard");
    sort(&mut m);
    write_manifest(&manifest_path(cache, None), &m)?;
    Ok(m)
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
