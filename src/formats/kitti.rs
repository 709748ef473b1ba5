//! KITTI odometry point files (`.bin`: f32 x, y, z, remission) and SemanticKITTI label files
//! (`.label`: u32, semantic id in the low 16 bits, instance id in the high 16).

use crate::error::{Error, Result};
use crate::scan::Scan;
use std::path::Path;

/// Reads a KITTI `.bin`. A size that is not a multiple of 16 bytes is an error.
pub fn read_bin(path: &Path) -> Result<Scan> {
    let [x, y, z, intensity] = super::read_f32_records::<4>(path)?;
    Ok(Scan {
        x,
        y,
        z,
        intensity,
        ..Default::default()
    })
}

/// Reads a `.label` file; its count must equal `points`. The size is compared with the expected
/// `points` × 4 bytes from the file's metadata, before anything is mapped.
pub fn read_label(path: &Path, points: usize) -> Result<Vec<u32>> {
    let (file, len) = super::open_regular(path)?;
    if len % 4 != 0 {
        return Err(Error::BadSize {
            path: path.to_path_buf(),
            size: len,
            record: 4,
        });
    }
    if len / 4 != points as u64 {
        return Err(Error::CountMismatch {
            path: path.to_path_buf(),
            points,
            labels: (len / 4) as usize,
        });
    }
    let bytes = super::map_whole_file(path, &file, len)?;
    Ok(bytes
        .chunks_exact(4)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect())
}

/// The bytes of a KITTI `.bin` for `scan`.
pub fn encode_bin(scan: &Scan) -> Vec<u8> {
    let mut out = Vec::with_capacity(scan.len() * 16);
    for i in 0..scan.len() {
        for v in [scan.x[i], scan.y[i], scan.z[i], scan.intensity[i]] {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

/// The bytes of a `.label` file.
pub fn encode_label(labels: &[u32]) -> Vec<u8> {
    labels.iter().flat_map(|l| l.to_le_bytes()).collect()
}

/// Writes `scan` as a `.bin` atomically.
pub fn write_bin(path: &Path, scan: &Scan) -> Result<()> {
    crate::atomic::write(path, &encode_bin(scan))
}

/// Writes labels as a `.label` atomically.
pub fn write_label(path: &Path, labels: &[u32]) -> Result<()> {
    crate::atomic::write(path, &encode_label(labels))
}
