//! The limits of every size lasermix accepts, whether a user typed it or a file says it (a
//! cache's manifest, a shard's record): the command line checks its options against them, and
//! the readers check the same values read from files, before anything is allocated or removed.

/// The largest range image side and voxel grid axis accepted.
pub const MAX_SIDE: usize = 65536;

/// The most worker threads a run may ask for (`--jobs`, Python's `LASERMIX_NUM_THREADS`).
pub const MAX_THREADS: u64 = 1024;

/// The bytes one scan's range image needs per pixel while it is made: five f32 planes (range,
/// x, y, z, intensity), the i32 point index, the u8 label and the u64 owner of each pixel.
pub const RANGE_BYTES_PER_PIXEL: u64 = 5 * 4 + 4 + 1 + 8;

/// The default budget of one scan's range image, in bytes (1 GiB).
pub const DEFAULT_SCAN_BYTES: u64 = 1 << 30;

/// A range image that the limits refuse.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum RangeLimit {
    /// a side of 0 or over [`MAX_SIDE`]
    #[error("a range image of {height}x{width}: each side must be 1 to {MAX_SIDE}")]
    Side {
        /// the rows of the range image
        height: usize,
        /// the columns of the range image
        width: usize,
    },
    /// more bytes per scan than the budget
    #[error("a range image of {height}x{width} needs {bytes} bytes per scan ({RANGE_BYTES_PER_PIXEL} bytes per pixel), over the budget of {budget} bytes")]
    Bytes {
        /// the rows of the range image
        height: usize,
        /// the columns of the range image
        width: usize,
        /// the bytes it needs per scan: height × width × [`RANGE_BYTES_PER_PIXEL`] (saturating)
        bytes: u64,
        /// the most bytes per scan allowed
        budget: u64,
    },
}

/// The bytes a `height`×`width` range image needs per scan (saturating).
pub fn range_bytes(height: usize, width: usize) -> u64 {
    (height as u64)
        .saturating_mul(width as u64)
        .saturating_mul(RANGE_BYTES_PER_PIXEL)
}

/// Refuses a range image whose sides or per-scan bytes are over the limits.
pub fn check_range(height: usize, width: usize, budget: u64) -> Result<(), RangeLimit> {
    if !(1..=MAX_SIDE).contains(&height) || !(1..=MAX_SIDE).contains(&width) {
        return Err(RangeLimit::Side { height, width });
    }
    let bytes = range_bytes(height, width);
    if bytes > budget {
        return Err(RangeLimit::Bytes {
            height,
            width,
            bytes,
            budget,
        });
    }
    Ok(())
}

/// A compressed (zstd, lz4) chunk may declare at most this many uncompressed bytes per compressed
/// byte, plus [`CHUNK_RATIO_SLACK`]: real point clouds compress 2-10×, lz4 cannot pass 255×.
pub const MAX_CHUNK_RATIO: u64 = 1000;
/// What a compressed chunk may declare beyond [`MAX_CHUNK_RATIO`] × its compressed bytes (1 MiB),
/// for small, highly repetitive chunks.
pub const CHUNK_RATIO_SLACK: u64 = 1 << 20;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_limits_refuse_what_they_say() {
        assert_eq!(check_range(64, 2048, DEFAULT_SCAN_BYTES), Ok(()));
        assert!(matches!(
            check_range(0, 2048, DEFAULT_SCAN_BYTES),
            Err(RangeLimit::Side { .. })
        ));
        assert!(matches!(
            check_range(65537, 1, u64::MAX),
            Err(RangeLimit::Side { .. })
        ));
        // 8192 x 8192 x 33 bytes = 2214592512 > 1 GiB
        assert_eq!(
            check_range(8192, 8192, DEFAULT_SCAN_BYTES),
            Err(RangeLimit::Bytes {
                height: 8192,
                width: 8192,
                bytes: 2_214_592_512,
                budget: DEFAULT_SCAN_BYTES
            })
        );
    }
}
