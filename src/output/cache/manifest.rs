//! The cache's manifest: the parameters that decide a cache's bytes (and their fingerprint), one
//! entry per converted scan, the label map the classes come from, and the shard manifests that
//! [`merge`] joins. A manifest is data: [`read_manifest`] refuses entries whose folder could lead
//! outside the cache.

use super::files;
use crate::core::error::{Error, Result};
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
    /// the sensor the range images are made for: a preset given or found by `--sensor auto`, or
    /// a measured sensor; absent where the dataset's own preset decides
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor: Option<crate::input::sensor::SensorRecord>,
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
    /// returns at the origin (x = y = z = 0) dropped before projection; the per-point arrays
    /// hold the other points, in order
    #[serde(default, skip_serializing_if = "is_zero")]
    pub origin_points: usize,
}

fn is_zero(v: &usize) -> bool {
    *v == 0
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
    /// the label map the class indices come from (absent in caches of lasermix before 0.1.1)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub labels: Option<LabelRecord>,
    /// the shard this manifest covers (`manifest.shard-I-of-N.json`); absent in a whole or merged one
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<ShardRecord>,
}

/// Shard I of N, as a shard's run recorded it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardRecord {
    /// the shard's index I
    pub index: usize,
    /// the shard count N
    pub count: usize,
}

impl ShardRecord {
    /// The shard recorded (as read: not checked to be one of 0…N−1).
    pub fn shard(self) -> crate::output::shard::Shard {
        crate::output::shard::Shard {
            index: self.index,
            count: self.count,
        }
    }
}

/// The classes of a cache: the label map's name, its class names (index 0 is the ignore class),
/// its learning map (raw semantic id → class), and the index written for ignore under the cache's
/// class indexing (0, or C with `--mmdet3d-labels`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LabelRecord {
    pub name: String,
    pub class_names: Vec<String>,
    pub learning_map: std::collections::BTreeMap<u32, u8>,
    pub ignore_index: u8,
}

pub(crate) fn sort(m: &mut Manifest) {
    m.scans
        .sort_by(|a, b| (&a.sequence, a.frame, &a.id).cmp(&(&b.sequence, b.frame, &b.id)));
    m.failed.sort_by(|a, b| a.id.cmp(&b.id));
}

/// The manifest's file name: `manifest.json`, or `manifest.shard-I-of-N.json` for a shard.
pub fn manifest_path(cache: &Path, shard: Option<(usize, usize)>) -> PathBuf {
    match shard {
        Some((i, n)) => cache.join(format!("manifest.shard-{i}-of-{n}.json")),
        None => cache.join(files::MANIFEST),
    }
}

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

/// Joins the shard manifests of `cache` into `manifest.json`: all N shards must be there and agree
/// on root and parameters.
pub fn merge(cache: &Path) -> Result<Manifest> {
    let m = merged(cache)?;
    write_manifest(&manifest_path(cache, None), &m)?;
    Ok(m)
}

/// The manifest [`merge`] would write, every check made, nothing written.
pub fn merged(cache: &Path) -> Result<Manifest> {
    use crate::output::merge::{differs, fold_set};
    let mut m = fold_set(
        cache,
        "manifest",
        "json",
        |_, p| read_manifest(p),
        |m| m.shard.map(ShardRecord::shard),
        |acc, _, p, m| {
            let Some((mut acc, first)) = acc else {
                return Ok(m);
            };
            if acc.params != m.params {
                return Err(differs(p, first, "parameters", "convert"));
            }
            if acc.root != m.root {
                return Err(differs(p, first, "dataset root", "convert"));
            }
            if acc.labels != m.labels {
                return Err(differs(p, first, "label map", "convert"));
            }
            acc.scans.extend(m.scans);
            acc.failed.extend(m.failed);
            Ok(acc)
        },
    )?;
    m.shard = None;
    sort(&mut m);
    // a scan listed twice (in one shard, or by two), or two scans in one folder, is a crafted or
    // mixed-up set: every id and every folder once, wherever they stand after sorting
    let (mut ids, mut dirs) = (
        std::collections::HashSet::new(),
        std::collections::HashSet::new(),
    );
    for e in &m.scans {
        let twice = if !ids.insert(e.id.as_str()) {
            format!(
                "list scan {:?} more than once",
                crate::input::paths::printable(&e.id, false)
            )
        } else if !dirs.insert(e.dir.as_str()) {
            format!(
                "put two scans in the folder {:?}",
                crate::input::paths::printable(&e.dir, false)
            )
        } else {
            continue;
        };
        return Err(Error::invalid(
            cache,
            format!("the shard manifests {twice}; not merging"),
        ));
    }
    Ok(m)
}
