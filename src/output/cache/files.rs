//! The file names of the cache contract (docs/cache-format.md), the one place they are written:
//! the cache's manifest, and in each scan's folder its arrays, its completion marker and its
//! source stamps. The writer, the reader and every command that reads a cache use these.

/// The cache's manifest (`manifest.shard-I-of-N.json` for a shard).
pub const MANIFEST: &str = "manifest.json";
/// A scan folder's completion marker, written last.
pub const META: &str = "meta.json";
/// The stamps of a scan's source files, written before [`META`].
pub const SOURCES: &str = ".lasermix-sources.json";
/// float32 `[5, H, W]`: range, x, y, z, intensity; −1 where empty.
pub const RANGE: &str = "range.npy";
/// int32 `[H, W]`: the index of the point owning each pixel; −1 where empty.
pub const RANGE_INDEX: &str = "range_index.npy";
/// int32 `[N, 2]`: the (row, column) of every point.
pub const POINT_PIXEL: &str = "point_pixel.npy";
/// uint8 `[H, W]`: the class of each pixel's owning point (labeled scans).
pub const RANGE_LABEL: &str = "range_label.npy";
/// uint8 `[N]`: the class of every point (labeled scans).
pub const POINT_LABEL: &str = "point_label.npy";
/// int32 `[N, 3]`: the (rho, phi, z) cell of every point.
pub const VOXEL_COORD: &str = "voxel_coord.npy";
/// int32 `[V, 3]`: the occupied cells, sorted lexicographically.
pub const VOXEL_CELLS: &str = "voxel_cells.npy";
/// uint8 `[V]`: the label of each occupied cell (labeled scans).
pub const VOXEL_LABEL: &str = "voxel_label.npy";
