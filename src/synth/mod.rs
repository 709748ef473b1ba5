//! `lasermix synth`: realistic synthetic datasets in the exact layout of the real ones, so that
//! every feature can be tested, shown and benchmarked without a download. A seeded street scene
//! per sequence (see [`scene`]) is scanned by a simulated spinning LiDAR ([`lidar`]) as the ego
//! vehicle drives along it; [`write`](mod@write) lays the scans out as SemanticKITTI, ScribbleKITTI or nuScenes.

pub mod lidar;
pub mod mcap;
pub mod scene;
pub mod write;

use crate::core::kind::Kind;
use crate::core::rng::{Rng, Stream};
use crate::core::scan::Scan;

/// What to generate.
#[derive(Clone, Debug)]
pub struct SynthOptions {
    /// the dataset layout to write; it also picks the sensor, the frame interval and the label ids
    pub kind: Kind,
    /// the sequences (KITTI), scenes (nuScenes) or recordings (MCAP) to write
    pub sequences: usize,
    /// the scans of each sequence
    pub scans_per_sequence: usize,
    /// the seed every scene and scan is derived from
    pub seed: u64,
    /// azimuth columns per revolution (default: the sensor's, 2048 or 1084); fewer make tiny fixtures
    pub columns: Option<usize>,
}

/// Seconds between consecutive scans of a sequence: 10 Hz for KITTI, 2 Hz key frames for nuScenes.
pub fn frame_interval(kind: Kind) -> f32 {
    if kind == Kind::NuScenes {
        0.5
    } else {
        0.1
    }
}

/// The scene of one sequence.
pub fn sequence_scene(opts: &SynthOptions, sequence: usize) -> scene::Scene {
    let mut rng = Rng::derive(opts.seed, Stream::SynthScene, sequence as u64);
    let length = 11.0 * frame_interval(opts.kind) * opts.scans_per_sequence as f32;
    scene::generate(&mut rng, -100.0, length + 150.0)
}

/// Scans frame `frame` of a sequence: the point cloud and its raw labels (KITTI ids with instance
/// ids in the high 16 bits, or nuScenes fine ids), in sensor order.
pub fn synth_scan(
    opts: &SynthOptions,
    scene: &scene::Scene,
    sequence: usize,
    frame: usize,
) -> Scan {
    let sensor = if opts.kind == Kind::NuScenes {
        lidar::Sensor::hdl32()
    } else {
        lidar::Sensor::hdl64()
    };
    synth_scan_with(opts, &sensor, scene, sequence, frame)
}

/// [`synth_scan`] with another sensor (`opts.columns` still overrides its columns). The ring
/// column is kept for nuScenes and MCAP recordings; the missing returns of a sensor that reports
/// them are points at the origin, labeled 0 (unlabeled).
pub fn synth_scan_with(
    opts: &SynthOptions,
    sensor: &lidar::Sensor,
    scene: &scene::Scene,
    sequence: usize,
    frame: usize,
) -> Scan {
    let nuscenes = opts.kind == Kind::NuScenes;
    let mut sensor = sensor.clone();
    if let Some(c) = opts.columns {
        sensor.columns = c.max(8);
    }
    let keep_ring = nuscenes || opts.kind == Kind::Mcap;
    let t = frame as f32 * frame_interval(opts.kind);
    let mut rng = Rng::derive(
        opts.seed,
        Stream::SynthScans {
            sequence: sequence as u32,
        },
        frame as u64,
    );
    let hits = lidar::scan(&sensor, scene, scene.ego_speed * t, t, &mut rng);
    let mut scan = Scan::with_capacity(hits.len());
    let mut labels = Vec::with_capacity(hits.len());
    let mut ring = Vec::with_capacity(hits.len());
    for h in &hits {
        scan.x.push(h.p[0]);
        scan.y.push(h.p[1]);
        scan.z.push(h.p[2]);
        if keep_ring {
            ring.push(h.ring);
        }
        if !h.returned {
            scan.intensity.push(0.0);
            labels.push(0);
        } else if nuscenes {
            scan.intensity.push((h.remission * 255.0).round());
            labels.push(h.material.nuscenes_id());
        } else {
            scan.intensity.push((h.remission * 100.0).round() / 100.0);
            labels.push(h.material.kitti_id() | (h.instance as u32) << 16);
        }
    }
    if keep_ring {
        scan.ring = Some(ring);
    }
    scan.labels = Some(labels);
    scan
}
