//! KITTI odometry point files (`.bin`: f32 x, y, z, remission) and SemanticKITTI label files
//! (`.label`: u32, semantic id in the low 16 bits, instance id in the high 16).

use crate::core::error::{Error, Result};
use crate::core::scan::Scan;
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

/// Decodes the bytes of a KITTI `.bin` (`name` names them in errors, e.g. a member of an
/// archive): a length that is not a multiple of the 16-byte record is an error.
pub fn decode_bin(name: &Path, bytes: &[u8]) -> Result<Scan> {
    if !bytes.len().is_multiple_of(16) {
        return Err(Error::BadSize {
            path: name.to_path_buf(),
            size: bytes.len() as u64,
            record: 16,
        });
    }
    let mut scan = Scan::with_capacity(bytes.len() / 16);
    let f = |b: &[u8]| f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    for r in bytes.chunks_exact(16) {
        scan.x.push(f(&r[0..4]));
        scan.y.push(f(&r[4..8]));
        scan.z.push(f(&r[8..12]));
        scan.intensity.push(f(&r[12..16]));
    }
    Ok(scan)
}

/// Reads a KITTI `.bin` from `reader` (a stream, an archive member), at most
/// [`MAX_POINT_FILE_BYTES`](super::MAX_POINT_FILE_BYTES); `name` names it in errors.
pub fn read_bin_from(name: &Path, reader: impl std::io::Read) -> Result<Scan> {
    decode_bin(
        name,
        &read_capped(name, reader, super::MAX_POINT_FILE_BYTES)?,
    )
}

/// Decodes the bytes of a `.label` file of a scan of `points` points (`name` names them in errors).
pub fn decode_label(name: &Path, bytes: &[u8], points: usize) -> Result<Vec<u32>> {
    if !bytes.len().is_multiple_of(4) {
        return Err(Error::BadSize {
            path: name.to_path_buf(),
            size: bytes.len() as u64,
            record: 4,
        });
    }
    if bytes.len() / 4 != points {
        return Err(Error::CountMismatch {
            path: name.to_path_buf(),
            points,
            labels: bytes.len() / 4,
        });
    }
    Ok(bytes
        .chunks_exact(4)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect())
}

/// Reads a `.label` file of a scan of `points` points from `reader`; `name` names it in errors.
pub fn read_label_from(name: &Path, reader: impl std::io::Read, points: usize) -> Result<Vec<u32>> {
    // four bytes a point, and one more to tell a longer file
    let cap = (points as u64).saturating_mul(4).saturating_add(1);
    decode_label(name, &read_capped(name, reader, cap)?, points)
}

/// At most `cap` bytes of `reader`, and one more to tell that it holds more.
fn read_capped(name: &Path, reader: impl std::io::Read, cap: u64) -> Result<Vec<u8>> {
    use std::io::Read;
    let mut bytes = Vec::new();
    reader
        .take(cap.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(name, e))?;
    if bytes.len() as u64 > cap {
        return Err(Error::invalid(name, format!("holds more than {cap} bytes")));
    }
    Ok(bytes)
}

/// Reads a file of one `R`-byte little-endian record per point of a scan of `points` points,
/// decoded by `decode`: its size is compared with `points` × R from the file's metadata, before
/// anything is mapped (`mismatch` words a count that differs).
fn read_per_point<const R: usize, T>(
    path: &Path,
    points: usize,
    mismatch: impl FnOnce(usize) -> Error,
    decode: impl Fn([u8; R]) -> T,
) -> Result<Vec<T>> {
    let (file, len) = super::open_regular(path)?;
    if len % R as u64 != 0 {
        return Err(Error::BadSize {
            path: path.to_path_buf(),
            size: len,
            record: R,
        });
    }
    if len / R as u64 != points as u64 {
        return Err(mismatch((len / R as u64) as usize));
    }
    let bytes = super::map_whole_file(path, &file, len)?;
    let values = bytes
        .chunks_exact(R)
        .map(|b| {
            let mut r = [0u8; R];
            r.copy_from_slice(b);
            decode(r)
        })
        .collect();
    bytes.intact(path)?;
    Ok(values)
}

/// Reads a `.label` file; its count must equal `points`. The size is compared with the expected
/// `points` × 4 bytes from the file's metadata, before anything is mapped.
pub fn read_label(path: &Path, points: usize) -> Result<Vec<u32>> {
    let mismatch = |labels| Error::CountMismatch {
        path: path.to_path_buf(),
        points,
        labels,
    };
    read_per_point(path, points, mismatch, u32::from_le_bytes)
}

/// Reads a `.ring` file (u16 per point, little-endian, as `mix` writes it beside a scan of a
/// sensor with a ring column); its count must equal `points`.
pub fn read_ring(path: &Path, points: usize) -> Result<Vec<u16>> {
    let mismatch = |rings| {
        Error::invalid(
            path,
            format!("holds {rings} rings but its scan has {points} points"),
        )
    };
    read_per_point(path, points, mismatch, u16::from_le_bytes)
}

/// Writes a `.ring` file atomically (see [`read_ring`]).
pub fn write_ring(path: &Path, ring: &[u16]) -> Result<()> {
    let bytes: Vec<u8> = ring.iter().flat_map(|r| r.to_le_bytes()).collect();
    crate::core::atomic::write(path, &bytes)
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
    crate::core::atomic::write(path, &encode_bin(scan))
}

/// Writes labels as a `.label` atomically.
pub fn write_label(path: &Path, labels: &[u32]) -> Result<()> {
    crate::core::atomic::write(path, &encode_label(labels))
}

/// Decodes the `.bin` records in `bytes` (16 bytes each: x, y, z, remission as little-endian f32;
/// as many as the columns hold) into the columns `x`, `y`, `z`, the remission only checked;
/// whether every one of the four values is finite. Eight records at a time with AVX2 where
/// [`crate::geometry::fastmath::wide`] (a 4 × 8 transpose), one at a time otherwise: the same
/// values either way.
#[inline]
pub fn decode_xyz(bytes: &[u8], x: &mut [f32], y: &mut [f32], z: &mut [f32]) -> bool {
    let n = (bytes.len() / 16).min(x.len()).min(y.len()).min(z.len());
    let mut done = 0;
    let mut finite = true;
    #[cfg(target_arch = "x86_64")]
    if crate::geometry::fastmath::wide() {
        done = n / 8 * 8;
        // SAFETY: the CPU has AVX2 (`wide`)
        finite = unsafe { decode_xyz_avx2(&bytes[..16 * done], x, y, z) };
    }
    let records = bytes[16 * done..16 * n].chunks_exact(16);
    let cols = x[done..n]
        .iter_mut()
        .zip(&mut y[done..n])
        .zip(&mut z[done..n]);
    for (r, ((x, y), z)) in records.zip(cols) {
        let f = |k: usize| u32::from_le_bytes([r[k], r[k + 1], r[k + 2], r[k + 3]]);
        let (bx, by, bz, bi) = (f(0), f(4), f(8), f(12));
        finite &= [bx, by, bz, bi]
            .iter()
            .all(|b| b & 0x7f80_0000 != 0x7f80_0000);
        (*x, *y, *z) = (f32::from_bits(bx), f32::from_bits(by), f32::from_bits(bz));
    }
    finite
}

/// [`decode_xyz`] of whole groups of eight records (`bytes.len()` a multiple of 128), with AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn decode_xyz_avx2(bytes: &[u8], x: &mut [f32], y: &mut [f32], z: &mut [f32]) -> bool {
    use std::arch::x86_64::*;
    let exponent = _mm256_set1_epi32(0x7f80_0000);
    // the transpose leaves the records in the order 0 2 4 6 1 3 5 7
    let order = _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7);
    let mut bad = _mm256_setzero_si256();
    let groups = bytes.chunks_exact(128);
    let cols = x
        .chunks_exact_mut(8)
        .zip(y.chunks_exact_mut(8))
        .zip(z.chunks_exact_mut(8));
    for (g, ((x, y), z)) in groups.zip(cols) {
        let p = g.as_ptr().cast::<f32>();
        // SAFETY: `g` holds 128 bytes, the four unaligned loads of 32 bytes each read inside it
        let [r0, r1, r2, r3] = unsafe { [0, 8, 16, 24].map(|k| _mm256_loadu_ps(p.add(k))) };
        // r0 = x0 y0 z0 i0 | x1 y1 z1 i1, r1 = records 2 and 3, …
        let (t0, t1) = (_mm256_unpacklo_ps(r0, r1), _mm256_unpackhi_ps(r0, r1));
        let (t2, t3) = (_mm256_unpacklo_ps(r2, r3), _mm256_unpackhi_ps(r2, r3));
        let xs = _mm256_permutevar8x32_ps(_mm256_shuffle_ps::<0x44>(t0, t2), order);
        let ys = _mm256_permutevar8x32_ps(_mm256_shuffle_ps::<0xEE>(t0, t2), order);
        let zs = _mm256_permutevar8x32_ps(_mm256_shuffle_ps::<0x44>(t1, t3), order);
        let is = _mm256_shuffle_ps::<0xEE>(t1, t3);
        for v in [xs, ys, zs, is] {
            let e = _mm256_and_si256(_mm256_castps_si256(v), exponent);
            bad = _mm256_or_si256(bad, _mm256_cmpeq_epi32(e, exponent));
        }
        // SAFETY: each column chunk holds 8 f32, the unaligned store writes exactly those
        unsafe {
            _mm256_storeu_ps(x.as_mut_ptr(), xs);
            _mm256_storeu_ps(y.as_mut_ptr(), ys);
            _mm256_storeu_ps(z.as_mut_ptr(), zs);
        }
    }
    _mm256_testz_si256(bad, bad) == 1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scan_read_from_bytes_or_a_stream_equals_the_file_read() {
        let scan = Scan::new(
            vec![1.0, -2.5, 3.25],
            vec![0.5, 0.0, -7.0],
            vec![-1.0, 2.0, 0.125],
            vec![0.1, 0.9, 0.0],
        )
        .unwrap();
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("000000.bin");
        write_bin(&p, &scan).unwrap();
        let bytes = encode_bin(&scan);
        assert_eq!(read_bin(&p).unwrap(), scan);
        assert_eq!(decode_bin(&p, &bytes).unwrap(), scan);
        assert_eq!(read_bin_from(&p, &bytes[..]).unwrap(), scan);
        assert!(matches!(
            decode_bin(&p, &bytes[..bytes.len() - 1]),
            Err(Error::BadSize { record: 16, .. })
        ));
        let labels = vec![10, 40 | 7 << 16, 0];
        let lb = encode_label(&labels);
        assert_eq!(read_label_from(&p, &lb[..], 3).unwrap(), labels);
        assert!(matches!(
            read_label_from(&p, &lb[..], 2),
            Err(Error::Invalid { .. }) | Err(Error::CountMismatch { .. })
        ));
        assert!(matches!(
            decode_label(&p, &lb, 4),
            Err(Error::CountMismatch { labels: 3, .. })
        ));
    }
}
