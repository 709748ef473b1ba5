//! `lasermix stats`: the per-area class distribution of a dataset and the spatial prior of a
//! partition, measured. One streaming pass over the scans ([`accumulate`]) fills integer tables
//! ([`counts`]): `counts[class][area]` for the chosen partition (and, with the sweep, for every
//! partition kind and size, [`sweep`]) and a range-view heatmap per class. From the tables come
//! the entropies ([`entropy`]) and every output file ([`report`], [`write`](mod@write)); shards' tables add up
//! to one run's exactly ([`write::merge`]). docs/stats.md describes the partitions and the files.

pub mod accumulate;
pub mod charts;
pub mod counts;
pub mod entropy;
pub mod fused;
pub mod report;
pub mod source;
pub mod sweep;
pub mod write;

use crate::core::kind::Kind;
use crate::geometry::partition::{Partition, PartitionKind};
use crate::geometry::range_image::RangeSpec;
use counts::Counts;

/// What one run measures.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StatsSpec {
    /// the partition whose table and entropies are reported
    pub partition: Partition,
    /// the range image of the beams and the heatmaps (its rows: the ring column where a scan has
    /// one, else the inclination)
    pub range: RangeSpec,
    /// every partition kind with M = 1…8 and the grid with I, M = 1…6 as well
    pub sweep: bool,
}

/// One class (index 0 = ignore) as the outputs name and draw it.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ClassMeta {
    /// the class's name in the label map (e.g. `car`)
    pub name: String,
    /// `dynamic` (a class that moves: vehicles, riders and people), `static`, or `ignore` for
    /// class 0 (unlabeled and whatever the map ignores, neither)
    #[serde(rename = "type")]
    pub kind: String,
    /// RGB, the dataset's colour of the class (semantic-kitti.yaml's `color_map`)
    pub color: [u8; 3],
}

/// The class names that are dynamic: SemanticKITTI's and nuScenes' vehicles, riders and people
/// (the paper's table marks the same). Every other class is static.
const DYNAMIC: &[&str] = &[
    "car",
    "bicycle",
    "motorcycle",
    "truck",
    "other-vehicle",
    "person",
    "bicyclist",
    "motorcyclist",
    "bus",
    "construction_vehicle",
    "pedestrian",
    "trailer",
];

/// The classes of a label map: names, static/dynamic by name, colours.
pub fn class_meta(map: &crate::input::labels::LabelMap) -> Vec<ClassMeta> {
    map.class_names
        .iter()
        .enumerate()
        .map(|(i, n)| meta(i, n, map.class_color(i as u8)))
        .collect()
}

/// Class `index` named `name`: class 0 is the ignore class, whatever its name.
fn meta(index: usize, name: &str, color: [u8; 3]) -> ClassMeta {
    ClassMeta {
        name: name.to_string(),
        kind: if index == 0 {
            "ignore"
        } else if DYNAMIC.contains(&name) {
            "dynamic"
        } else {
            "static"
        }
        .into(),
        color,
    }
}

/// The classes of a cache: the names it recorded, the colours of the built-in map that names
/// most of them (a cache of a nuScenes `mix` output has the SemanticKITTI layout and nuScenes'
/// classes), or of its dataset's where none is recorded.
pub fn cache_class_meta(cache: &crate::output::cache::reader::Cache) -> Vec<ClassMeta> {
    use crate::input::labels::LabelMap;
    let own = match cache.params().mixed_from.map(|m| m.labels) {
        Some(crate::core::kind::Kind::NuScenes) => LabelMap::nuscenes(),
        Some(_) => LabelMap::semantickitti(),
        None => match cache.params().dataset.as_str() {
            "nuscenes" => LabelMap::nuscenes(),
            _ => LabelMap::semantickitti(),
        },
    };
    match &cache.manifest().labels {
        Some(l) => {
            let named = |m: &LabelMap| {
                l.class_names
                    .iter()
                    .filter(|n| m.class_names.contains(n))
                    .count()
            };
            let other = match own.name.as_str() {
                "nuscenes" => LabelMap::semantickitti(),
                _ => LabelMap::nuscenes(),
            };
            let builtin = if named(&other) > named(&own) {
                other
            } else {
                own
            };
            l.class_names
                .iter()
                .enumerate()
                .map(|(i, n)| {
                    let color = builtin
                        .class_names
                        .iter()
                        .position(|b| b == n)
                        .map_or([128, 128, 128], |j| builtin.class_color(j as u8));
                    meta(i, n, color)
                })
                .collect()
        }
        None => class_meta(&own),
    }
}

/// The parameters of a partition as `stats.json` records them (only those its kind uses, and
/// the range image always: the heatmaps are drawn on it).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PartitionRecord {
    /// the partition's rule
    pub kind: PartitionKind,
    /// M: the areas (the grid: its inclination bands per sector)
    pub areas: usize,
    /// the grid's I, its azimuth sectors; None for the other kinds
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub azimuth_areas: Option<usize>,
    /// [down, up] in degrees
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pitch_deg: Option<[f64; 2]>,
    /// R: the rings' outer radius in metres; None for kinds other than `radius`
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius_max_m: Option<f64>,
    /// the seed of the areas' draws; None for kinds other than `random`
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// the range image: height, width, fov
    pub range: RangeRecord,
    /// where area 0 (a1) lies
    pub area_0: String,
}

/// The range image of the heatmaps and the beams as `stats.json` records it.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RangeRecord {
    /// rows (H)
    pub height: usize,
    /// columns (W), covering the full 360° of azimuth
    pub width: usize,
    /// the top of the vertical field of view, in degrees (e.g. 3.0)
    pub fov_up_deg: f64,
    /// the bottom of the vertical field of view, in degrees (e.g. -25.0)
    pub fov_down_deg: f64,
}

impl PartitionRecord {
    /// The record of partition `p` on the range image `range` (None for the parameters its kind
    /// does not use; with `sweep`, which measures every kind, the pitch range, radius and seed
    /// always, so that a sweep's record says what made its numbers and shards of other values
    /// are not merged).
    pub fn new(p: &Partition, range: &RangeSpec, sweep: bool) -> Self {
        use PartitionKind as K;
        let k = p.kind;
        PartitionRecord {
            kind: k,
            areas: p.areas,
            azimuth_areas: (k == K::Grid).then_some(p.azimuth_areas),
            pitch_deg: (sweep || matches!(k, K::Inclination | K::Grid))
                .then_some([p.pitch.down, p.pitch.up]),
            radius_max_m: (sweep || k == K::Radius).then_some(p.radius_max),
            seed: (sweep || k == K::Random).then_some(p.seed),
            range: RangeRecord {
                height: range.height,
                width: range.width,
                fov_up_deg: range.fov_up,
                fov_down_deg: range.fov_down,
            },
            area_0: area_0(p, range),
        }
    }
}

/// Where area 0 — a1 in the paper's notation — lies under partition `p` (the beam groups' rows
/// named in full: the first ⌈H/M⌉ rows of the range image `range`).
pub fn area_0(p: &Partition, range: &RangeSpec) -> String {
    match p.kind {
        PartitionKind::Inclination => {
            "a1 is the top band (highest inclination, from the pitch range's top down)".into()
        }
        PartitionKind::Beam => {
            let h = range.height;
            let rows = (0..h as i32)
                .filter(|&r| crate::geometry::partition::beam_group(r, h, p.areas) == 0)
                .count();
            format!(
                "a1 is the top group of beams (range-image rows 0-{}, the beams aimed highest)",
                rows.saturating_sub(1)
            )
        }
        PartitionKind::Azimuth => {
            "a1 is the sector starting at azimuth -pi (behind, to the right)".into()
        }
        PartitionKind::Grid => {
            "area = sector * M + band; a1 is sector 0 (from -pi), top band".into()
        }
        PartitionKind::Radius => "a1 is the innermost ring (from 0 m)".into(),
        PartitionKind::Random => "areas drawn uniformly per point (seeded)".into(),
    }
}

/// One sweep entry's table: the partition's kind and size and its counts.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepCounts {
    /// the partition's rule
    pub kind: PartitionKind,
    /// M: the areas (the grid: its inclination bands per sector)
    pub areas: usize,
    /// the grid's I; None for the other kinds
    pub azimuth_areas: Option<usize>,
    /// `counts[class][area]` under this partition (I · M areas for the grid)
    pub counts: Counts,
}

/// Everything a run measured: the mergeable tables and what names them.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    /// the dataset kind's name (`semantickitti`, …)
    pub dataset: String,
    /// index 0 = ignore
    pub classes: Vec<ClassMeta>,
    /// the partition measured and its range image
    pub partition: PartitionRecord,
    /// the scans counted (those that could not be read left out)
    pub scans: u64,
    /// scans that had labels
    pub labeled_scans: u64,
    /// every point of every scan read (labeled or not)
    pub points: u64,
    /// the scans that could not be read, by id, sorted
    pub failed: Vec<String>,
    /// what the input lacked before any scan was read, each as `ITEM: why`, sorted: a dataset's
    /// source files read in part or not at all (a damaged recording), a cache's failed scans
    /// and lost sources. Every shard records them; a merge names them once and exits 1.
    pub lost: Vec<String>,
    /// `counts[class][area]` under `partition`, class 0 (ignore) included
    pub counts: Counts,
    /// the sweep's tables in the sweep's canonical order, not ranked (empty without the sweep)
    pub sweep: Vec<SweepCounts>,
    /// [C+1, H, W]
    pub heat: Vec<u32>,
    /// the heatmaps' rows (H of the range image)
    pub height: usize,
    /// the heatmaps' columns (W of the range image)
    pub width: usize,
    /// the shard (`--shard I/N`) this summary covers; None for a whole or merged run
    pub shard: Option<crate::output::shard::ShardRecord>,
}

impl Summary {
    /// The labeled points: those of classes 1…C over all areas (class 0 left out).
    pub fn labeled_points(&self) -> u64 {
        (1..self.counts.classes)
            .map(|c| self.counts.class_total(c))
            .sum()
    }
}

/// The name of a dataset kind as `stats.json` records it.
pub fn dataset_name(kind: Kind) -> &'static str {
    kind.name()
}
