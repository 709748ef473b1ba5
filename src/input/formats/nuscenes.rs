//! nuScenes files: `.pcd.bin` points (f32 x, y, z, intensity, ring), `_lidarseg.bin` labels (u8 fine
//! class per point) and the JSON tables of a dataroot (`v1.0-*/scene.json`, `sample.json`,
//! `sample_data.json`, `lidarseg.json`, `category.json`), of which only the used fields are read.

use crate::core::error::{Error, Result};
use crate::core::scan::Scan;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Reads a nuScenes `.pcd.bin`; ring is stored as a float and kept as u16.
pub fn read_pcd_bin(path: &Path) -> Result<Scan> {
    let [x, y, z, intensity, ring_f] = super::read_f32_records::<5>(path)?;
    let mut ring = Vec::with_capacity(ring_f.len());
    for (i, r) in ring_f.iter().enumerate() {
        if !(r.is_finite() && *r >= 0.0 && *r <= u16::MAX as f32 && r.fract() == 0.0) {
            return Err(Error::invalid(
                path,
                format!("point {i} has ring {r}, not a laser index"),
            ));
        }
        ring.push(*r as u16);
    }
    Ok(Scan {
        x,
        y,
        z,
        intensity,
        ring: Some(ring),
        ..Default::default()
    })
}

/// Reads a `_lidarseg.bin`; its count must equal `points`. The size is compared with the expected
/// `points` bytes from the file's metadata, before anything is mapped.
pub fn read_lidarseg(path: &Path, points: usize) -> Result<Vec<u32>> {
    let (file, len) = super::open_regular(path)?;
    if len != points as u64 {
        return Err(Error::CountMismatch {
            path: path.to_path_buf(),
            points,
            labels: len as usize,
        });
    }
    let bytes = super::map_whole_file(path, &file, len)?;
    let labels = bytes.iter().map(|&b| b as u32).collect();
    bytes.intact(path)?;
    Ok(labels)
}

/// Reads a prediction file in the devkit's lidarseg layout (`<token>_lidarseg.bin`: one class
/// byte per point, 1 to `classes`, as the lidarseg challenge's submissions and
/// `eval --write-predictions` hold them); its count must equal `points`, and a 0 or a byte past
/// `classes` is an error naming the file and the point.
pub fn read_predictions(path: &Path, points: usize, classes: usize) -> Result<Vec<u8>> {
    let raw = read_lidarseg(path, points)?;
    if let Some((i, &v)) = raw
        .iter()
        .enumerate()
        .find(|(_, &v)| v == 0 || v as usize > classes)
    {
        return Err(Error::invalid(
            path,
            format!(
                "point {i} is predicted as {v}; nuScenes predictions are classes 1 to {classes}"
            ),
        ));
    }
    Ok(raw.into_iter().map(|v| v as u8).collect())
}

/// The bytes of a `.pcd.bin` (ring 0 where the scan has none).
pub fn encode_pcd_bin(scan: &Scan) -> Vec<u8> {
    let mut out = Vec::with_capacity(scan.len() * 20);
    for i in 0..scan.len() {
        let ring = scan.ring.as_ref().map_or(0.0, |r| r[i] as f32);
        for v in [scan.x[i], scan.y[i], scan.z[i], scan.intensity[i], ring] {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

/// Writes a `_lidarseg.bin`; every label must fit in a byte (fine ids are 0..31).
pub fn write_lidarseg(path: &Path, labels: &[u32]) -> Result<()> {
    let bytes = labels
        .iter()
        .map(|&l| {
            u8::try_from(l).map_err(|_| {
                Error::invalid(path, format!("label {l} does not fit a lidarseg byte"))
            })
        })
        .collect::<Result<Vec<u8>>>()?;
    crate::core::atomic::write(path, &bytes)
}

/// A record of `scene.json`: one scene, a chain of samples.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SceneRec {
    /// the scene's token
    pub token: String,
    /// the token of its log (`log.json`)
    pub log_token: String,
    /// the number of samples in the scene
    pub nbr_samples: usize,
    /// the token of its first sample
    pub first_sample_token: String,
    /// the token of its last sample
    pub last_sample_token: String,
    /// the scene's name (`scene-0001`), which decides its subset
    pub name: String,
    /// a free-text description of the scene
    pub description: String,
}
/// A record of `sample.json`: one annotated key frame of a scene.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SampleRec {
    /// the sample's token
    pub token: String,
    /// Unix time in microseconds
    pub timestamp: i64,
    /// the token of the previous sample of the scene (empty for the first)
    pub prev: String,
    /// the token of the next sample of the scene (empty for the last)
    pub next: String,
    /// the token of its scene
    pub scene_token: String,
}
/// A record of `sample_data.json`: one sensor file (a LiDAR sweep, a camera image, ...).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SampleDataRec {
    /// the record's token (lasermix's scan id for a LIDAR_TOP key frame)
    pub token: String,
    /// the token of the sample it is associated with
    pub sample_token: String,
    /// the token of the ego vehicle's pose at its time (`ego_pose.json`)
    pub ego_pose_token: String,
    /// the token of the sensor's calibration (`calibrated_sensor.json`)
    pub calibrated_sensor_token: String,
    /// Unix time in microseconds
    pub timestamp: i64,
    /// the file's format (`pcd` for LiDAR, `jpg` for cameras)
    pub fileformat: String,
    /// whether it is the sample's key frame (otherwise an intermediate sweep)
    pub is_key_frame: bool,
    /// image height in pixels (0 for a point cloud)
    pub height: u32,
    /// image width in pixels (0 for a point cloud)
    pub width: u32,
    /// its path relative to the dataroot (key frames under `samples/`, sweeps under `sweeps/`)
    pub filename: String,
    /// the token of the same sensor's previous record (empty for the first)
    pub prev: String,
    /// the token of the same sensor's next record (empty for the last)
    pub next: String,
}
/// A record of `lidarseg.json`: the label file of one LiDAR key frame.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LidarsegRec {
    /// the record's token
    pub token: String,
    /// the token of the labelled `sample_data` record
    pub sample_data_token: String,
    /// the `_lidarseg.bin` file's path relative to the dataroot
    pub filename: String,
}
/// A record of `category.json`: one fine class.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CategoryRec {
    /// the category's token
    pub token: String,
    /// the category's name (`vehicle.car`)
    pub name: String,
    /// a free-text description of the category
    pub description: String,
    /// its nuScenes-lidarseg fine id; None: the record has no `index`
    #[serde(default)]
    pub index: Option<u32>,
}

/// The path of one JSON table of a dataroot version folder.
pub fn table_path(dir: &Path, name: &str) -> std::path::PathBuf {
    dir.join(format!("{name}.json"))
}

/// Reads one JSON table of a dataroot version folder (a regular file of at most
/// [`MAX_TABLE_BYTES`](super::MAX_TABLE_BYTES)).
pub fn read_table<T: for<'de> Deserialize<'de>>(dir: &Path, name: &str) -> Result<Vec<T>> {
    let path = table_path(dir, name);
    let bytes = super::read_regular(&path, super::MAX_TABLE_BYTES, "a JSON table")?;
    serde_json::from_slice(&bytes).map_err(|e| Error::Json {
        path,
        message: e.to_string(),
    })
}

/// Whether `s` is a nuScenes token: 32 lowercase hex digits, as every token of the real tables is.
pub fn is_token(s: &str) -> bool {
    s.len() == 32 && s.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f'))
}

/// A value from a table, quoted and cut to 200 characters for an error message.
pub(crate) fn quoted(value: &str) -> String {
    if value.chars().count() > 200 {
        format!("{:?}…", value.chars().take(200).collect::<String>())
    } else {
        format!("{value:?}")
    }
}

/// Checks a token field of a record of `table` (`empty_ok` for the links `next`/`prev`, empty at
/// a chain's end). The error names the table, the field and the value.
pub fn check_token(table: &Path, field: &str, value: &str, empty_ok: bool) -> Result<()> {
    if is_token(value) || (empty_ok && value.is_empty()) {
        Ok(())
    } else {
        Err(Error::invalid(
            table,
            format!(
                "{field} {} is not a token (32 lowercase hex digits)",
                quoted(value)
            ),
        ))
    }
}
