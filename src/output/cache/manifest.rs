//! The cache's manifest: the parameters that decide a cache's bytes (and their fingerprint), one
//! entry per converted scan, the label map the classes come from, and the shard manifests that
//! [`super::writer::merge`] joins. A manifest is data: [`read_manifest`] refuses entries whose folder could lead
//! outside the cache.

use super::files;
use crate::core::error::{Error, Result};
use serde::{Deserialize, Serialize};
use sha2::Digest;
use std::path::{Path, PathBuf};

/// Everything that decides a cache's bytes; recorded in the manifest and fingerprinted.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Params {
    /// the dataset kind: `semantickitti`, `scribblekitti`, `nuscenes` or `mcap`
    pub dataset: String,
    /// a mix output's source where it is not the layout's own: the dataset its scans were
    /// recorded in and the one whose ids its labels are in (as its `mix.jsonl` records them)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mixed_from: Option<crate::core::kind::Source>,
    /// the range image; None: no range arrays (`--no-range`)
    pub range: Option<RangeSpecJson>,
    /// the voxel grid; None: no voxel arrays (`--no-voxel`, and every `mix --cache` output)
    pub voxel: Option<VoxelSpecJson>,
    /// `ignore0` (0 = ignore, classes 1..C) or `mmdet3d` (classes 0..C−1, ignore = C)
    pub class_indexing: String,
    /// `--drop-invalid`: points with non-finite values dropped instead of failing their scan
    pub drop_invalid: bool,
    /// the sensor the range images are made for: a preset given or found by `--sensor auto`, or
    /// a measured sensor; absent where the dataset's own preset decides
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor: Option<crate::input::sensor::SensorRecord>,
}

/// The range image, as the manifest records it ([`crate::geometry::range_image::RangeSpec`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RangeSpecJson {
    /// rows (H)
    pub height: usize,
    /// columns (W), covering the full 360° of azimuth
    pub width: usize,
    /// upper edge of the vertical FOV, in degrees (e.g. 3.0)
    pub fov_up_deg: f64,
    /// lower edge of the vertical FOV, in degrees (e.g. -25.0)
    pub fov_down_deg: f64,
    /// how each point's row is chosen: `inclination` (by the vertical FOV) or `ring` (ring column)
    pub rows: String,
}

/// The cylindrical voxel grid, as the manifest records it ([`crate::geometry::voxel::VoxelSpec`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VoxelSpecJson {
    /// cells along rho, phi, z
    pub grid: [usize; 3],
    /// lower bounds [rho (m), phi (rad), z (m)]
    pub min: [f64; 3],
    /// upper bounds [rho (m), phi (rad), z (m)]; values outside the bounds are clamped into them
    pub max: [f64; 3],
    /// Cylinder3D's vote: ignore (0) votes like a class; false: it wins only all-ignore cells
    pub vote_ignore: bool,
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
    /// `SS/FFFFFF` (KITTI), the sample_data token (nuScenes), `<topic>/<index>` (MCAP)
    pub id: String,
    /// sequence number, scene name, or topic
    pub sequence: String,
    /// order inside its sequence (0-based)
    pub frame: usize,
    /// folder under the cache, relative
    pub dir: String,
    /// the source files read: the points file (for MCAP the recording), then the labels file if any
    pub sources: Vec<String>,
    /// points in the per-point arrays (N, dropped ones not counted); a mix cache: its filled pixels
    pub points: usize,
    /// range-image pixels that a point owns; None without range arrays (`--no-range`)
    pub filled_pixels: Option<usize>,
    /// occupied voxel cells (V); None without voxel arrays (`--no-voxel`)
    pub occupied_voxels: Option<usize>,
    /// whether the scan has labels (and so its label arrays)
    pub labeled: bool,
    /// points dropped on loading for non-finite values (only with `drop_invalid`)
    pub dropped_points: usize,
    /// returns at the origin (x = y = z = 0) dropped before projection; the per-point arrays
    /// hold the other points, in order
    #[serde(default, skip_serializing_if = "is_zero")]
    pub origin_points: usize,
    /// points within [`crate::geometry::range_image::NEAR_SENSOR_M`] of the sensor (nuScenes'
    /// firings without a return), which share range-image pixels; counted with range arrays
    /// only, absent when 0 and in caches made before it was recorded
    #[serde(default, skip_serializing_if = "is_zero")]
    pub near_points: usize,
    /// the nuScenes sample token of the scan (LaserMix's nuScenes split lists name scans by it);
    /// absent for other datasets, and in caches made before it was recorded
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sample_token: Option<String>,
}

fn is_zero(v: &usize) -> bool {
    *v == 0
}

/// A scan that could not be converted, and why.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Failure {
    /// the scan's id
    pub id: String,
    /// the error's message
    pub error: String,
}

/// A cache's manifest: `manifest.json`, or `manifest.shard-I-of-N.json` for one shard.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// the program that wrote it: `lasermix`
    pub tool: String,
    /// the version of lasermix that wrote it
    pub version: String,
    /// where the scans were read from: the dataset (`convert`) or the input cache (`mix --cache`)
    pub root: String,
    /// the parameters the scans were made with
    pub params: Params,
    /// sha256 of the parameters' JSON, in lowercase hex ([`fingerprint`])
    pub fingerprint: String,
    /// one entry per converted scan, sorted by sequence, frame, id
    pub scans: Vec<ScanEntry>,
    /// the scans that could not be converted, each with its error (sorted by id)
    pub failed: Vec<Failure>,
    /// the source files read in part (a damaged recording) or not at all when the run that wrote
    /// it opened the dataset, each with its error; their lost scans are in no other list, as
    /// they have no id (`id` is the file; sorted)
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub lost_sources: Vec<Failure>,
    /// the label map the class indices come from (absent in caches of lasermix before 0.1.1)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub labels: Option<LabelRecord>,
    /// the shard this manifest covers (`manifest.shard-I-of-N.json`); absent in a whole or merged one
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<crate::output::shard::ShardRecord>,
}

/// The classes of a cache: the label map's name, its class names (index 0 is the ignore class),
/// its learning map (raw semantic id → class), and the index written for ignore under the cache's
/// class indexing (0, or C with `--mmdet3d-labels`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LabelRecord {
    /// the label map's name (`semantickitti`, `nuscenes`, or the configuration file's stem)
    pub name: String,
    /// the class names, by class index; index 0 is the ignore class
    pub class_names: Vec<String>,
    /// raw semantic id → class (0 = ignore)
    pub learning_map: std::collections::BTreeMap<u32, u8>,
    /// the value written for ignore and for empty pixels: 0, or C with `--mmdet3d-labels`
    pub ignore_index: u8,
}

/// Something a cache lacks: a scan that failed when it was written, or a source file read in
/// part or not at all (whose lost scans have no id). Every reader of the cache reports each.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Loss {
    /// `scan ID`, or the source file
    pub item: String,
    /// what happened to it
    pub why: String,
}

impl std::fmt::Display for Loss {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.item, self.why)
    }
}

impl Manifest {
    /// What the cache lacks: its failed scans, then its lost source files.
    pub fn losses(&self) -> Vec<Loss> {
        let failed = self.failed.iter().map(|f| Loss {
            item: format!("scan {}", f.id),
            why: format!("failed when converted: {}", f.error),
        });
        let lost = self.lost_sources.iter().map(|f| Loss {
            item: f.id.clone(),
            why: format!(
                "{}, when converted; the scans lost with it are not in the cache",
                f.error
            ),
        });
        failed.chain(lost).collect()
    }
}

pub(crate) fn sort(m: &mut Manifest) {
    m.scans
        .sort_by(|a, b| (&a.sequence, a.frame, &a.id).cmp(&(&b.sequence, b.frame, &b.id)));
    m.failed.sort_by(|a, b| a.id.cmp(&b.id));
    m.lost_sources.sort_by(|a, b| a.id.cmp(&b.id));
}

/// The manifest's file name: `manifest.json`, or `manifest.shard-I-of-N.json` for a shard.
pub fn manifest_path(cache: &Path, shard: Option<(usize, usize)>) -> PathBuf {
    match shard {
        Some((i, n)) => cache.join(format!("manifest.shard-{i}-of-{n}.json")),
        None => cache.join(files::MANIFEST),
    }
}

/// Writes `m` to `path` atomically, as pretty-printed JSON with a trailing newline.
pub fn write_manifest(path: &Path, m: &Manifest) -> Result<()> {
    let mut bytes =
        serde_json::to_vec_pretty(m).map_err(|e| Error::invalid(path, e.to_string()))?;
    bytes.push(b'\n');
    crate::core::atomic::write(path, &bytes)
}

/// The largest manifest read: 1 GiB (SemanticKITTI's 43k scans take about 20 MB).
pub const MAX_MANIFEST_BYTES: u64 = 1 << 30;

/// Reads a manifest, refusing any scan folder that is not a safe relative path under `scans/`
/// (a manifest is data: a crafted `dir` must not make a reader leave the cache).
pub fn read_manifest(path: &Path) -> Result<Manifest> {
    let bytes = crate::input::formats::read_regular(path, MAX_MANIFEST_BYTES, "a cache manifest")?;
    let m: Manifest = serde_json::from_slice(&bytes).map_err(|e| Error::Json {
        path: path.into(),
        message: e.to_string(),
    })?;
    for e in &m.scans {
        let rel = crate::input::paths::relative(path, &e.dir)?;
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

/// The shard manifests of `cache` joined, nothing written: all N shards must be there and agree
/// on root, parameters and labels, and list no scan twice. (The scan folders they list are
/// checked by [`super::writer::merged`], which [`super::writer::merge`] writes.)
pub fn merged(cache: &Path) -> Result<Manifest> {
    use crate::output::merge::{differs, fold_set};
    let mut m = fold_set(
        cache,
        "manifest",
        "json",
        |_, p| read_manifest(p),
        |m| m.shard,
        |acc, _, p, m| {
            let Some((mut acc, first)) = acc else {
                return Ok(m);
            };
            if acc.params != m.params {
                return Err(differs(p, first, "parameters", "convert"));
            }
            if !crate::input::paths::same_root(&acc.root, &m.root) {
                return Err(differs(p, first, "dataset root", "convert"));
            }
            if acc.labels != m.labels {
                return Err(differs(p, first, "label map", "convert"));
            }
            acc.scans.extend(m.scans);
            acc.failed.extend(m.failed);
            // every shard opened the same dataset: a lost source is named once
            for f in m.lost_sources {
                if !acc.lost_sources.iter().any(|g| g.id == f.id) {
                    acc.lost_sources.push(f);
                }
            }
            Ok(acc)
        },
    )?;
    m.shard = None;
    sort(&mut m);
    // a scan listed twice (in one shard, or by two), or two scans in one folder, is a crafted or
    // mixed-up set: every id and every folder once, wherever they stand after sorting
    if let Some(twice) = listed_twice(&m) {
        return Err(Error::invalid(
            cache,
            format!("the shard manifests {twice}; not merging"),
        ));
    }
    Ok(m)
}

/// What is listed twice in a manifest, if anything: a scan id, two scans' folder or two scans'
/// sample token (the error's words, "list scan … more than once", "put two scans in the folder …"
/// or "give two scans the sample token …").
pub fn listed_twice(m: &Manifest) -> Option<String> {
    let (mut ids, mut dirs, mut samples) = (
        std::collections::HashSet::new(),
        std::collections::HashSet::new(),
        std::collections::HashSet::new(),
    );
    for e in &m.scans {
        if let Some(t) = e.sample_token.as_deref().filter(|t| !samples.insert(*t)) {
            return Some(format!(
                "give two scans the sample token {:?}",
                crate::input::paths::printable(t, false)
            ));
        }
        if !ids.insert(e.id.as_str()) {
            return Some(format!(
                "list scan {:?} more than once",
                crate::input::paths::printable(&e.id, false)
            ));
        }
        if !dirs.insert(e.dir.as_str()) {
            return Some(format!(
                "put two scans in the folder {:?}",
                crate::input::paths::printable(&e.dir, false)
            ));
        }
    }
    None
}
