//! Dataset statistics for `lasermix info`: scans per sequence, points per scan, the label
//! histogram, the inclination range, an estimate of the beam count and vertical FOV, each
//! recording's sensor, and the range image the other commands would use. Scans are folded into
//! per-thread totals as they are read ([`crate::input::sensor::Survey`]), so memory does not grow with
//! the number of scans (beyond one point count per scan, for the median).

use crate::core::scan::Scan;
use crate::geometry::range_image::RingOrder;
use crate::input::dataset::{Dataset, LoadOptions};
pub use crate::input::sensor::estimate_beams;
use crate::input::sensor::{Choice, Survey, BIN_DEG};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;

/// Points per scan over the scans read, counted after non-finite and origin points are dropped.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct PointStats {
    /// the points of every scan read
    pub total: u64,
    /// the fewest points in one scan (0 when no scan was read)
    pub min: usize,
    /// the median points per scan (the lower one for an even count; 0 when no scan was read)
    pub median: usize,
    /// the most points in one scan (0 when no scan was read)
    pub max: usize,
}

/// The inclination (angle above the sensor's horizontal plane) of every point read, in degrees.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Inclination {
    /// the smallest inclination, rounded to 0.001°
    pub min_deg: f64,
    /// the largest inclination, rounded to 0.001°
    pub max_deg: f64,
    /// the 0.5th percentile, rounded to 0.001°
    pub p0_5_deg: f64,
    /// the 99.5th percentile, rounded to 0.001°
    pub p99_5_deg: f64,
    /// the percentiles are the centres of 0.01° histogram bins: within half of this of the exact
    /// values (the minimum and maximum are exact)
    pub percentile_resolution_deg: f64,
}

/// The beam count and vertical FOV estimated over all the scans read.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Beams {
    /// estimated number of beams, when an estimate could be made
    pub count: Option<usize>,
    /// "ring" (from the ring column) or "scan-order" (from azimuth wrap-arounds in point order)
    pub source: String,
    /// the 99.5th inclination percentile in degrees, rounded to 0.1°
    pub fov_up_deg: f64,
    /// the 0.5th inclination percentile in degrees, rounded to 0.1°
    pub fov_down_deg: f64,
}

/// What `lasermix info` reports of a dataset.
#[derive(Clone, Debug, Serialize)]
pub struct Info {
    /// the dataset kind: `semantickitti`, `scribblekitti`, `nuscenes` or `mcap`
    pub kind: String,
    /// whose defaults the dataset takes where they are not its kind's own: a mix output's
    /// source, as its `mix.jsonl` records it
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mixed_from: Option<crate::core::kind::Source>,
    /// the dataset's root path, as displayed
    pub root: String,
    /// the scans listed, including those that failed to load
    pub scans: usize,
    /// scans per sequence (sequence number, scene name or topic)
    pub sequences: BTreeMap<String, usize>,
    /// scans per subset (`train`, `val`, `test`, `other`)
    pub subsets: BTreeMap<String, usize>,
    /// points per scan, over the scans read
    pub points: PointStats,
    /// raw semantic id -> point count
    pub labels: BTreeMap<u32, u64>,
    /// raw semantic id of `labels` -> its name in the label map (`?` for an id it lacks)
    pub label_names: BTreeMap<u32, String>,
    /// the scans that have labels (a label file), whatever their classes
    pub labeled_scans: usize,
    /// the points whose label is a class other than the ignore class, as `stats` counts its
    /// labeled points (all-`unlabeled` scans have labels but no labeled point)
    pub labeled_points: u64,
    /// the distinct non-zero instance ids of each labeled scan, summed over the scans
    pub instances: usize,
    /// the points' inclination (None when no point was read)
    pub inclination: Option<Inclination>,
    /// the beam estimate over all scans (None when no point was read)
    pub beams: Option<Beams>,
    /// each sensor: one per recording topic (MCAP), one for a KITTI or nuScenes dataset
    pub sensors: Vec<SensorGroup>,
    /// the range image `convert` and `mix` would use (None where `--sensor auto` found recordings
    /// of different sensors: see `sensors`)
    pub range_image: Option<RangeUsed>,
    /// points dropped for non-finite values (with `drop_invalid`)
    pub dropped_points: usize,
    /// NaN points of non-dense PointCloud2 clouds, skipped as the format intends
    pub skipped_nan_points: usize,
    /// returns at the origin (x = y = z = 0, no-return points), dropped before anything else
    pub origin_points: usize,
    /// the scans that failed to load
    pub failed: usize,
    /// the dataset's listing problems, then each failed scan's error, the non-finite points
    /// dropped, and why no range image could be chosen
    pub problems: Vec<crate::core::error::Reported>,
}

/// One sensor's beams and FOV, as its scans show them.
#[derive(Clone, Debug, Serialize)]
pub struct SensorGroup {
    /// the recording's topic (MCAP; `<file stem><topic>` in a folder), empty for a dataset
    pub group: String,
    /// the scans of this sensor that were read
    pub scans: usize,
    /// the points of those scans (after origin points are dropped)
    pub points: u64,
    /// the beam count, when it could be estimated
    pub beams: Option<usize>,
    /// "ring", "scan-order" or "none"
    pub source: String,
    /// the top and bottom beams' elevations: the ring column's highest and lowest median
    /// inclination, or else the 99.5th and 0.5th inclination percentiles
    pub fov_up_deg: f64,
    /// the bottom beam's elevation in degrees (see `fov_up_deg`)
    pub fov_down_deg: f64,
    /// the ring order, when the ring column shows it (absent otherwise)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ring_order: Option<RingOrder>,
    /// the sensor preset it matches (`--sensor auto` would take it)
    pub preset: Option<String>,
}

/// The range image the other commands would use, and how it was chosen.
#[derive(Clone, Debug, Serialize)]
pub struct RangeUsed {
    /// the image's rows
    pub height: usize,
    /// the image's columns
    pub width: usize,
    /// the image's upper FOV edge, in degrees
    pub fov_up_deg: f64,
    /// the image's lower FOV edge, in degrees (negative below the horizon)
    pub fov_down_deg: f64,
    /// how points get their row: from the inclination or from the ring column
    pub rows: crate::geometry::range_image::Rows,
    /// the sensor (a preset, or `measured`); absent where the dataset's preset decides
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sensor: Option<crate::input::sensor::SensorRecord>,
    /// how the image was chosen (written as its description)
    pub how: crate::input::sensor::How,
}

/// The totals of the scans read so far (by one thread, or merged).
#[derive(Default)]
struct Acc {
    counts: Vec<usize>,
    labels: BTreeMap<u32, u64>,
    labeled: usize,
    instances: usize,
    overall: Survey,
    /// per recording topic (MCAP only)
    groups: BTreeMap<String, Survey>,
    failed: usize,
    errors: Vec<crate::core::error::Reported>,
    dropped: usize,
    skipped: usize,
    origin: usize,
    /// the scans that hold no point at all, by index
    empty: Vec<usize>,
}

impl Acc {
    fn add(&mut self, scan: &Scan, origin: usize, group: Option<&str>) {
        self.counts.push(scan.len());
        if let Some(l) = &scan.labels {
            let mut instances = std::collections::BTreeSet::new();
            for &raw in l {
                *self
                    .labels
                    .entry(crate::core::scan::semantic(raw))
                    .or_insert(0) += 1;
                if crate::core::scan::instance(raw) != 0 {
                    instances.insert(crate::core::scan::instance(raw));
                }
            }
            self.instances += instances.len();
            self.labeled += 1;
        }
        let survey = Survey::of_loaded(scan, origin);
        if let Some(g) = group {
            self.groups
                .entry(g.to_string())
                .or_default()
                .merge(survey.clone());
        }
        self.overall.merge(survey);
    }
    /// Adds `b`, whose scans come after this one's (errors stay in scan order).
    fn merge(mut self, b: Acc) -> Acc {
        self.counts.extend(b.counts);
        for (k, v) in b.labels {
            *self.labels.entry(k).or_insert(0) += v;
        }
        self.labeled += b.labeled;
        self.instances += b.instances;
        self.overall.merge(b.overall);
        for (g, s) in b.groups {
            self.groups.entry(g).or_default().merge(s);
        }
        self.failed += b.failed;
        self.errors.extend(b.errors);
        self.dropped += b.dropped;
        self.skipped += b.skipped;
        self.origin += b.origin;
        self.empty.extend(b.empty);
        self
    }
}

/// Reads every scan of `ds` (in parallel) and summarises it. Scans that fail to load are counted and
/// their errors listed in `problems`.
pub fn collect(ds: &Dataset, load: LoadOptions, progress: &(dyn Fn() + Sync)) -> Info {
    collect_with(ds, load, None, progress)
}

/// [`collect`], reporting the range image that `--sensor` `choice` gives (None: the default).
pub fn collect_with(
    ds: &Dataset,
    load: LoadOptions,
    choice: Option<Choice>,
    progress: &(dyn Fn() + Sync),
) -> Info {
    let per_recording = ds.kind == crate::core::kind::Kind::Mcap;
    let acc = ds
        .scans
        .par_iter()
        .enumerate()
        .fold(Acc::default, |mut acc, (i, r)| {
            match ds.load(r, load) {
                Ok(l) => {
                    let group = per_recording.then(|| crate::input::sensor::group_of(ds, i));
                    acc.add(&l.scan, l.origin, group);
                    if l.scan.is_empty() && l.origin == 0 && l.dropped == 0 {
                        acc.empty.push(i);
                    }
                    acc.dropped += l.dropped;
                    acc.skipped += l.skipped_nan;
                    acc.origin += l.origin;
                }
                Err(e) => {
                    acc.failed += 1;
                    acc.errors.push((&e).into());
                }
            }
            progress();
            acc
        })
        .reduce(Acc::default, Acc::merge);
    let mut problems: Vec<crate::core::error::Reported> =
        ds.problems.iter().cloned().map(Into::into).collect();
    problems.extend(acc.errors);
    let (failed, labeled, instances, dropped, skipped) = (
        acc.failed,
        acc.labeled,
        acc.instances,
        acc.dropped,
        acc.skipped,
    );
    let labels = acc.labels;
    if dropped > 0 {
        problems.push(format!("{dropped} points with non-finite values dropped").into());
    }
    // a file of 0 bytes is a valid scan of no points, and most often a download or copy that
    // failed
    if let Some(&first) = acc.empty.first() {
        problems.push(
            format!(
                "{} scans hold no points (first: {}, {}); an empty file is most often a download or copy that failed",
                acc.empty.len(),
                ds.scans[first].id,
                ds.scans[first].points_path().display()
            )
            .into(),
        );
    }
    let mut counts = acc.counts;
    counts.sort_unstable();
    let total: u64 = counts.iter().map(|&c| c as u64).sum();
    let points = PointStats {
        total,
        min: counts.first().copied().unwrap_or(0),
        median: counts
            .get(counts.len().saturating_sub(1) / 2)
            .copied()
            .unwrap_or(0),
        max: counts.last().copied().unwrap_or(0),
    };
    let overall = &acc.overall;
    let inclination = match (overall.range_deg(), total > 0) {
        (Some((min, max)), true) => Some(Inclination {
            min_deg: round3(min as f64),
            max_deg: round3(max as f64),
            p0_5_deg: round3(overall.percentile(0.005).unwrap_or(0.0)),
            p99_5_deg: round3(overall.percentile(0.995).unwrap_or(0.0)),
            percentile_resolution_deg: BIN_DEG,
        }),
        _ => None,
    };
    let beams = inclination.as_ref().map(|inc| {
        let best = overall.beam_estimate();
        Beams {
            count: best.map(|b| b.0),
            source: best.map_or("none".into(), |b| b.1.to_string()),
            fov_up_deg: (inc.p99_5_deg * 10.0).round() / 10.0,
            fov_down_deg: (inc.p0_5_deg * 10.0).round() / 10.0,
        }
    });
    let groups: Vec<(String, Survey)> = if per_recording {
        acc.groups.into_iter().collect()
    } else {
        vec![(String::new(), acc.overall)]
    };
    let sensors = groups
        .iter()
        .filter_map(|(g, s)| {
            let m = s.measure()?;
            Some(SensorGroup {
                group: g.clone(),
                scans: s.scans,
                points: s.points,
                beams: m.beams,
                source: m.source.clone(),
                fov_up_deg: m.up_deg,
                fov_down_deg: m.down_deg,
                ring_order: m.ring_order,
                preset: crate::input::sensor::snap(&m).map(|p| p.name.to_string()),
            })
        })
        .collect();
    let range_image = match crate::input::sensor::decide(ds, choice, &groups) {
        Ok(d) => Some(RangeUsed {
            height: d.range.height,
            width: d.range.width,
            fov_up_deg: d.range.fov_up,
            fov_down_deg: d.range.fov_down,
            rows: d.range.rows,
            sensor: d.sensor,
            how: d.how,
        }),
        Err(e) => {
            problems.push((&e).into());
            None
        }
    };
    let mut sequences = BTreeMap::new();
    let mut subsets = BTreeMap::new();
    for s in &ds.scans {
        *sequences.entry(s.sequence.clone()).or_insert(0) += 1;
        *subsets.entry(s.subset.name().to_string()).or_insert(0) += 1;
    }
    let labeled_points = labels
        .iter()
        .filter(|(&id, _)| ds.label_map.class_of(id).is_some_and(|c| c != 0))
        .map(|(_, &n)| n)
        .sum();
    let label_names = labels
        .keys()
        .map(|&k| (k, ds.label_map.raw_name(k)))
        .collect();
    Info {
        kind: ds.kind.name().into(),
        mixed_from: (ds.source != crate::core::kind::Source::of(ds.kind)).then_some(ds.source),
        root: ds.root.display().to_string(),
        scans: ds.scans.len(),
        sequences,
        subsets,
        points,
        labels,
        label_names,
        labeled_scans: labeled,
        labeled_points,
        instances,
        inclination,
        beams,
        sensors,
        range_image,
        dropped_points: dropped,
        skipped_nan_points: skipped,
        origin_points: acc.origin,
        failed,
        problems,
    }
}

fn round3(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}
