//! Dataset statistics for `lasermix info`: scans per sequence, points per scan, the label
//! histogram, the inclination range, and an estimate of the beam count and vertical FOV.

use crate::dataset::{Dataset, LoadOptions};
use crate::geometry::angles::inclination;
use crate::scan::Scan;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;

const BIN_DEG: f64 = 0.01;
const BINS: usize = (180.0 / BIN_DEG) as usize;

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct PointStats {
    pub total: u64,
    pub min: usize,
    pub median: usize,
    pub max: usize,
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Inclination {
    pub min_deg: f64,
    pub max_deg: f64,
    pub p0_5_deg: f64,
    pub p99_5_deg: f64,
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Beams {
    /// estimated number of beams, when an estimate could be made
    pub count: Option<usize>,
    /// "ring" (from the ring column) or "scan-order" (from azimuth wrap-arounds in point order)
    pub source: String,
    pub fov_up_deg: f64,
    pub fov_down_deg: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Info {
    pub kind: String,
    pub root: String,
    pub scans: usize,
    pub sequences: BTreeMap<String, usize>,
    pub subsets: BTreeMap<String, usize>,
    pub points: PointStats,
    /// raw semantic id -> point count
    pub labels: BTreeMap<u32, u64>,
    pub label_names: BTreeMap<u32, String>,
    pub labeled_scans: usize,
    pub instances: usize,
    pub inclination: Option<Inclination>,
    pub beams: Option<Beams>,
    pub dropped_points: usize,
    pub skipped_nan_points: usize,
    pub failed: usize,
    pub problems: Vec<String>,
}

struct PerScan {
    points: usize,
    labels: BTreeMap<u32, u64>,
    labeled: bool,
    instances: usize,
    hist: Vec<u32>,
    min: f32,
    max: f32,
    beams: Option<(usize, &'static str)>,
    dropped: usize,
    skipped: usize,
}

/// Beam count from the ring column, or from the number of azimuth wrap-arounds in point order
/// (sensor-ordered scans such as KITTI's unroll beam after beam); None when neither is plausible.
pub fn estimate_beams(scan: &Scan) -> Option<(usize, &'static str)> {
    if let Some(r) = &scan.ring {
        let mut seen = [false; 65536];
        r.iter().for_each(|&v| seen[v as usize] = true);
        return Some((seen.iter().filter(|s| **s).count(), "ring"));
    }
    if scan.len() < 1000 {
        return None;
    }
    // A beam sweeps one revolution, so each beam holds one ±180° wrap. A scan that starts at ±180°
    // has wraps + 1 segments, one per beam; a scan that starts mid-revolution (as KITTI's do) splits
    // one beam between its first and last segment. Wraps closer than `min_gap` points are noise.
    let min_gap = scan.len() / 512;
    let mut cuts = vec![0usize];
    let mut prev = scan.y[0].atan2(scan.x[0]);
    for i in 1..scan.len() {
        let yaw = scan.y[i].atan2(scan.x[i]);
        if (yaw - prev).abs() > std::f32::consts::PI && i - cuts[cuts.len() - 1] >= min_gap {
            cuts.push(i);
        }
        prev = yaw;
    }
    cuts.push(scan.len());
    let mut segments: Vec<usize> = cuts.windows(2).map(|w| w[1] - w[0]).collect();
    let wraps = segments.len() - 1;
    let (first, last) = (segments[0], segments[segments.len() - 1]);
    segments.sort_unstable();
    let median = segments[segments.len() / 2];
    let beams = if wraps >= 2 && (first + last) * 2 < median * 3 {
        wraps
    } else {
        wraps + 1
    };
    (8..=256).contains(&beams).then_some((beams, "scan-order"))
}

fn per_scan(scan: &Scan) -> PerScan {
    let mut hist = vec![0u32; BINS];
    let (mut min, mut max) = (f32::INFINITY, f32::NEG_INFINITY);
    for i in 0..scan.len() {
        let deg = inclination(scan.x[i], scan.y[i], scan.z[i]).to_degrees();
        min = min.min(deg);
        max = max.max(deg);
        let b = (((deg as f64) + 90.0) / BIN_DEG)
            .floor()
            .clamp(0.0, (BINS - 1) as f64) as usize;
        hist[b] += 1;
    }
    let mut labels = BTreeMap::new();
    let mut instances = std::collections::BTreeSet::new();
    if let Some(l) = &scan.labels {
        for &raw in l {
            *labels.entry(crate::scan::semantic(raw)).or_insert(0) += 1;
            if crate::scan::instance(raw) != 0 {
                instances.insert(crate::scan::instance(raw));
            }
        }
    }
    PerScan {
        points: scan.len(),
        labels,
        labeled: scan.labels.is_some(),
        instances: instances.len(),
        hist,
        min,
        max,
        beams: estimate_beams(scan),
        dropped: 0,
        skipped: 0,
    }
}

fn percentile(hist: &[u64], total: u64, q: f64) -> f64 {
    let target = (q * total as f64).ceil().max(1.0) as u64;
    let mut acc = 0;
    for (i, &h) in hist.iter().enumerate() {
        acc += h;
        if acc >= target {
            return (i as f64 + 0.5) * BIN_DEG - 90.0;
        }
    }
    90.0
}

/// Reads every scan of `ds` (in parallel) and summarises it. Scans that fail to load are counted and
/// their errors listed in `problems`.
pub fn collect(ds: &Dataset, load: LoadOptions, progress: &(dyn Fn() + Sync)) -> Info {
    let results: Vec<Result<PerScan, String>> = ds
        .scans
        .par_iter()
        .map(|r| {
            let out = ds.load(r, load).map(|l| {
                let mut p = per_scan(&l.scan);
                p.dropped = l.dropped;
                p.skipped = l.skipped_nan;
                p
            });
            progress();
            out.map_err(|e| e.to_string())
        })
        .collect();
    let mut problems = ds.problems.clone();
    let mut counts = Vec::new();
    let mut labels = BTreeMap::new();
    let mut hist = vec![0u64; BINS];
    let (mut min, mut max) = (f32::INFINITY, f32::NEG_INFINITY);
    let mut beams: BTreeMap<(usize, &'static str), usize> = BTreeMap::new();
    let (mut failed, mut labeled, mut instances, mut dropped, mut skipped) = (0, 0, 0, 0, 0);
    for r in results {
        match r {
            Err(e) => {
                failed += 1;
                problems.push(e);
            }
            Ok(p) => {
                counts.push(p.points);
                for (k, v) in p.labels {
                    *labels.entry(k).or_insert(0) += v;
                }
                labeled += p.labeled as usize;
                instances += p.instances;
                for (h, v) in hist.iter_mut().zip(&p.hist) {
                    *h += *v as u64;
                }
                min = min.min(p.min);
                max = max.max(p.max);
                if let Some(b) = p.beams {
                    *beams.entry(b).or_insert(0) += 1;
                }
                dropped += p.dropped;
                skipped += p.skipped;
            }
        }
    }
    if dropped > 0 {
        problems.push(format!("{dropped} points with non-finite values dropped"));
    }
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
    let inclination = (total > 0).then(|| Inclination {
        min_deg: round3(min as f64),
        max_deg: round3(max as f64),
        p0_5_deg: round3(percentile(&hist, total, 0.005)),
        p99_5_deg: round3(percentile(&hist, total, 0.995)),
    });
    let beams = inclination.as_ref().map(|inc| {
        let best = beams.iter().max_by_key(|(_, n)| **n).map(|(b, _)| *b);
        Beams {
            count: best.map(|b| b.0),
            source: best.map_or("none".into(), |b| b.1.to_string()),
            fov_up_deg: (inc.p99_5_deg * 10.0).round() / 10.0,
            fov_down_deg: (inc.p0_5_deg * 10.0).round() / 10.0,
        }
    });
    let mut sequences = BTreeMap::new();
    let mut subsets = BTreeMap::new();
    for s in &ds.scans {
        *sequences.entry(s.sequence.clone()).or_insert(0) += 1;
        *subsets.entry(s.subset.name().to_string()).or_insert(0) += 1;
    }
    let label_names = labels
        .keys()
        .map(|&k| (k, ds.label_map.raw_name(k)))
        .collect();
    Info {
        kind: ds.kind.name().into(),
        root: ds.root.display().to_string(),
        scans: ds.scans.len(),
        sequences,
        subsets,
        points,
        labels,
        label_names,
        labeled_scans: labeled,
        instances,
        inclination,
        beams,
        dropped_points: dropped,
        skipped_nan_points: skipped,
        failed,
        problems,
    }
}

fn round3(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}
