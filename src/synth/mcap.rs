//! Synthetic MCAP recordings of a sensor preset ([`crate::input::presets::SENSORS`]), one ROS 1
//! `sensor_msgs/PointCloud2` per scan on one topic, laid out as the sensor's ROS driver publishes
//! them: an Ouster sensor as ouster-ros's organised cloud (height = beams, width = columns, ring 0
//! the top row, 48-byte points x, y, z, intensity, t, reflectivity, ring, ambient, range, and the
//! missing returns as points at the origin, `is_dense` true); the others as velodyne_pointcloud's
//! flat cloud (32-byte points x, y, z, intensity, ring, time).

use super::{lidar, sequence_scene, synth_scan_with, write::Summary, SynthOptions};
use crate::core::error::Result;
use crate::core::kind::Kind;
use crate::core::scan::Scan;
use crate::input::formats::mcap::{self, Encoding};
use crate::input::formats::pointcloud2::{PointCloud2, PointField, FLOAT32, UINT16, UINT32};
use crate::input::presets::SensorPreset;
use std::path::Path;

/// The topic a recording of `sensor` is written on.
pub fn topic(sensor: &SensorPreset) -> &'static str {
    topic_of(&lidar::Sensor::preset(sensor))
}

/// The topic of a sensor model: Ouster's for organised clouds, else Velodyne's.
fn topic_of(model: &lidar::Sensor) -> &'static str {
    if model.origin_returns {
        "/ouster/points"
    } else {
        "/velodyne_points"
    }
}

/// Writes `scans` scans of `sensor` (seeded by `seed`; `columns` overrides the sensor's width)
/// to the recording `path`, 10 Hz from log time 1 s.
pub fn write_recording(
    path: &Path,
    sensor: &SensorPreset,
    scans: usize,
    seed: u64,
    columns: Option<usize>,
) -> Result<Summary> {
    write_model(path, &lidar::Sensor::preset(sensor), scans, seed, columns)
}

/// [`write_recording`] of a sensor model (a preset's, or one a file defines).
pub fn write_model(
    path: &Path,
    model: &lidar::Sensor,
    scans: usize,
    seed: u64,
    columns: Option<usize>,
) -> Result<Summary> {
    let opts = SynthOptions {
        kind: Kind::Mcap,
        sequences: 1,
        scans_per_sequence: scans,
        seed,
        columns,
    };
    let scene = sequence_scene(&opts, 0);
    let width = columns.map_or(model.columns, |c| c.max(8));
    let mut messages = Vec::with_capacity(scans);
    let mut summary = Summary::default();
    for f in 0..scans {
        let scan = synth_scan_with(&opts, model, &scene, 0, f);
        summary.scans += 1;
        summary.points += scan.len() as u64;
        let stamp_ns = 1_000_000_000u64 + f as u64 * 100_000_000;
        let msg = if model.origin_returns {
            ouster_cloud(&scan, model.elevations.len(), width, stamp_ns)
        } else {
            velodyne_cloud(&scan, stamp_ns)
        };
        messages.push((topic_of(model).to_string(), stamp_ns, msg));
    }
    mcap::write(path, Encoding::Ros1, &messages)?;
    Ok(summary)
}

/// Writes `opts.sequences` recordings of the sensor `model` under `out`, `synth-<name>-SS.mcap`, each of
/// `opts.scans_per_sequence` scans (recording SS seeded by `opts.seed` + SS).
pub fn write_recordings(
    out: &Path,
    name: &str,
    model: &lidar::Sensor,
    opts: &SynthOptions,
) -> Result<Summary> {
    let mut total = Summary::default();
    let name = crate::input::paths::component(name);
    for seq in 0..opts.sequences {
        let path = out.join(format!("synth-{name}-{seq:02}.mcap"));
        let seed = opts.seed.wrapping_add(seq as u64);
        let s = write_model(&path, model, opts.scans_per_sequence, seed, opts.columns)?;
        total.scans += s.scans;
        total.points += s.points;
    }
    Ok(total)
}

fn field(name: &str, offset: u32, datatype: u8) -> PointField {
    PointField {
        name: name.into(),
        offset,
        datatype,
        count: 1,
    }
}

fn put(b: &mut [u8], offset: usize, bytes: &[u8]) {
    b[offset..offset + bytes.len()].copy_from_slice(bytes);
}

/// ouster-ros's organised cloud: row r holds beam r (ring r, 0 at the top), one point per column.
fn ouster_cloud(scan: &Scan, beams: usize, width: usize, stamp_ns: u64) -> PointCloud2 {
    const STEP: usize = 48;
    let n = scan.len();
    let mut data = vec![0u8; n * STEP];
    let ring = scan.ring.as_deref().unwrap_or_default();
    for i in 0..n {
        let b = &mut data[i * STEP..(i + 1) * STEP];
        let range_mm =
            ((scan.x[i].powi(2) + scan.y[i].powi(2) + scan.z[i].powi(2)).sqrt() * 1000.0) as u32;
        put(b, 0, &scan.x[i].to_le_bytes());
        put(b, 4, &scan.y[i].to_le_bytes());
        put(b, 8, &scan.z[i].to_le_bytes());
        put(b, 16, &(scan.intensity[i] * 1000.0).to_le_bytes());
        let t = (i % width) as u64 * 100_000_000 / width as u64;
        put(b, 20, &(t as u32).to_le_bytes());
        put(b, 24, &((scan.intensity[i] * 255.0) as u16).to_le_bytes());
        put(b, 26, &ring.get(i).copied().unwrap_or(0).to_le_bytes());
        put(b, 28, &50u16.to_le_bytes());
        put(b, 32, &range_mm.to_le_bytes());
    }
    PointCloud2 {
        stamp_sec: (stamp_ns / 1_000_000_000) as i64,
        stamp_nsec: (stamp_ns % 1_000_000_000) as u32,
        frame_id: "os_sensor".into(),
        height: beams as u32,
        width: (n / beams.max(1)) as u32,
        fields: vec![
            field("x", 0, FLOAT32),
            field("y", 4, FLOAT32),
            field("z", 8, FLOAT32),
            field("intensity", 16, FLOAT32),
            field("t", 20, UINT32),
            field("reflectivity", 24, UINT16),
            field("ring", 26, UINT16),
            field("ambient", 28, UINT16),
            field("range", 32, UINT32),
        ],
        is_bigendian: false,
        point_step: STEP as u32,
        row_step: ((n / beams.max(1)) * STEP) as u32,
        data,
        is_dense: true,
    }
}

/// velodyne_pointcloud's flat cloud (PointXYZIRT).
fn velodyne_cloud(scan: &Scan, stamp_ns: u64) -> PointCloud2 {
    const STEP: usize = 32;
    let n = scan.len();
    let mut data = vec![0u8; n * STEP];
    let ring = scan.ring.as_deref().unwrap_or_default();
    for i in 0..n {
        let b = &mut data[i * STEP..(i + 1) * STEP];
        put(b, 0, &scan.x[i].to_le_bytes());
        put(b, 4, &scan.y[i].to_le_bytes());
        put(b, 8, &scan.z[i].to_le_bytes());
        put(b, 16, &(scan.intensity[i] * 255.0).to_le_bytes());
        put(b, 20, &ring.get(i).copied().unwrap_or(0).to_le_bytes());
        put(b, 24, &(0.1f32 * i as f32 / n.max(1) as f32).to_le_bytes());
    }
    PointCloud2 {
        stamp_sec: (stamp_ns / 1_000_000_000) as i64,
        stamp_nsec: (stamp_ns % 1_000_000_000) as u32,
        frame_id: "velodyne".into(),
        height: 1,
        width: n as u32,
        fields: vec![
            field("x", 0, FLOAT32),
            field("y", 4, FLOAT32),
            field("z", 8, FLOAT32),
            field("intensity", 16, FLOAT32),
            field("ring", 20, UINT16),
            field("time", 24, FLOAT32),
        ],
        is_bigendian: false,
        point_step: STEP as u32,
        row_step: (n * STEP) as u32,
        data,
        is_dense: true,
    }
}
