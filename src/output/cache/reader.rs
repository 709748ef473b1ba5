//! Reading a cache back: [`Cache::open`] reads and checks `manifest.json` (its parameters, scans
//! and classes), [`Cache::scan`] finds a scan's folder (checked to lie inside the cache;
//! [`Cache::complete_scan`] also checks it is complete), and its
//! arrays come back typed, through `ndarray-npy`: dtype, rank and size are checked against the
//! file, and Fortran-ordered arrays are read in their logical order.

use super::files;
use super::manifest::{read_manifest, Manifest, Params, ScanEntry};
use crate::core::error::{Error, Result};
use crate::input::lists::{Entry, Resolver, ScanKeys};
use ndarray::{Array, Array1, Array2, Array3, Dimension};
use ndarray_npy::{ViewElement, ViewNpyExt};
use std::path::{Path, PathBuf};

/// A cache opened for reading.
pub struct Cache {
    root: PathBuf,
    manifest: Manifest,
    /// the scans by the names a split list gives them, as a dataset's are
    keys: Resolver,
}

impl Cache {
    /// Opens the cache at `root` by its `manifest.json`.
    /// Opens the cache at `root`. Its manifest is lasermix's file but untrusted input: a range
    /// image over the limits ([`crate::core::limits`], the default budget of one scan) is refused here,
    /// before any reader sizes anything by it.
    pub fn open(root: &Path) -> Result<Cache> {
        let path = root.join(files::MANIFEST);
        // a folder or file that exists but holds no manifest (a missing one keeps its I/O error)
        if root.exists() && (!root.is_dir() || std::fs::symlink_metadata(&path).is_err()) {
            return Err(Error::invalid(
                root,
                format!(
                    "not a lasermix cache: a cache is a folder with a {} (written by convert)",
                    files::MANIFEST
                ),
            ));
        }
        let manifest = read_manifest(&path)?;
        if let Some(r) = &manifest.params.range {
            crate::core::limits::check_range(
                r.height,
                r.width,
                crate::core::limits::DEFAULT_SCAN_BYTES,
            )
            .map_err(|e| Error::invalid(&path, format!("params.range: {e}")))?;
        }
        if let Some(twice) = super::manifest::listed_twice(&manifest) {
            return Err(Error::invalid(&path, format!("a manifest may not {twice}")));
        }
        let nuscenes = manifest.params.dataset == "nuscenes";
        let keys = Resolver::from_keys(manifest.scans.iter().map(|e| {
            ScanKeys {
                id: &e.id,
                sample_token: e.sample_token.as_deref(),
                points_file: nuscenes
                    .then(|| e.sources.first().map(String::as_str))
                    .flatten(),
            }
        }));
        Ok(Cache {
            root: root.to_path_buf(),
            manifest,
            keys,
        })
    }

    /// The cache folder, as given to [`Cache::open`].
    pub fn root(&self) -> &Path {
        &self.root
    }
    /// The manifest, as read and checked by [`Cache::open`].
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }
    /// The parameters the cache was made with (the manifest's `params`).
    pub fn params(&self) -> &Params {
        &self.manifest.params
    }

    /// The class index written for ignore (and empty pixels): recorded in the manifest; for caches
    /// made before it was recorded, 0, or the class count of the dataset's built-in label map
    /// under mmdet3d indexing.
    pub fn ignore_index(&self) -> u8 {
        if let Some(l) = &self.manifest.labels {
            return l.ignore_index;
        }
        let indexing = match self.manifest.params.class_indexing.as_str() {
            "mmdet3d" => crate::input::labels::ClassIndexing::Mmdet3d,
            _ => crate::input::labels::ClassIndexing::Ignore0,
        };
        crate::input::presets::ignore_index(indexing, self.num_classes())
    }

    /// The class count C of the cache's label map (not counting ignore): so every class index it
    /// writes is at most C (1..C with ignore 0; 0..C−1 with ignore C under mmdet3d's indexing).
    pub fn num_classes(&self) -> usize {
        match &self.manifest.labels {
            Some(l) => l.class_names.len().saturating_sub(1),
            None => match self.manifest.params.dataset.as_str() {
                "nuscenes" => crate::input::labels::LabelMap::nuscenes(),
                _ => crate::input::labels::LabelMap::semantickitti(),
            }
            .num_classes(),
        }
    }

    /// The manifest entry of scan `id`.
    pub fn entry(&self, id: &str) -> Option<&ScanEntry> {
        self.keys.by_id(id).map(|i| &self.manifest.scans[i])
    }

    /// The manifest entry of the scan a split list's entry names: by its id (a KITTI path by
    /// `SS/FFFFFF`), or a nuScenes scan by its sample token (the form of LaserMix's nuScenes
    /// lists) or its `.pcd.bin` file name, as a dataset's scans are found ([`Resolver::find`]).
    pub fn find(&self, entry: &Entry) -> Option<&ScanEntry> {
        self.keys.find(entry).map(|i| &self.manifest.scans[i])
    }

    /// Whether the manifest records sample tokens (nuScenes caches of this version on).
    pub fn has_sample_tokens(&self) -> bool {
        self.keys.has_sample_tokens()
    }

    /// The folder of scan `id`, which must be listed and lie inside the cache.
    pub fn scan(&self, id: &str) -> Result<CachedScan> {
        let entry = self.entry(id).ok_or_else(|| {
            Error::invalid(&self.root, format!("{id} is not in this cache's manifest"))
        })?;
        let manifest = self.root.join(files::MANIFEST);
        let dir = self
            .root
            .join(crate::input::paths::relative(&manifest, &entry.dir)?);
        crate::input::paths::inside(&self.root, &dir, "the cache")?;
        Ok(CachedScan {
            dir,
            root: self.root.clone(),
        })
    }

    /// [`Cache::scan`], refused unless the folder is complete as the writer left it: its
    /// `meta.json` of this cache's parameters, listing every array they call for, each of the
    /// size it records ([`super::writer::check_folder`], what `info` counts as complete). A
    /// reader that hands the arrays on (the Python `Cache[i]`) calls this, so that an unfinished
    /// or damaged folder is named rather than read.
    pub fn complete_scan(&self, id: &str) -> Result<CachedScan> {
        let scan = self.scan(id)?;
        let m = &self.manifest;
        super::writer::check_folder(&scan.dir, id, &m.params, &m.fingerprint).map_err(|why| {
            Error::invalid(
                &scan.dir,
                format!("{why}; rerun the conversion that wrote the cache"),
            )
        })?;
        Ok(scan)
    }
}

/// The arrays of one cached scan (names, dtypes and shapes: docs/cache-format.md). Each array is
/// read only where it lies inside the cache once links are resolved: a cache is untrusted input,
/// and a link out of it (`point_pixel.npy → /elsewhere`) is refused, naming it.
pub struct CachedScan {
    /// the scan's folder (the cache joined with its entry's `dir`)
    pub dir: PathBuf,
    root: PathBuf,
}

impl CachedScan {
    /// A scan folder read on its own, outside a cache: its arrays must lie inside the folder.
    pub fn at(dir: PathBuf) -> CachedScan {
        CachedScan {
            root: dir.clone(),
            dir,
        }
    }
    /// `range.npy`: float32 [5, H, W] (range, x, y, z, intensity; −1 where empty).
    pub fn range(&self) -> Result<Array3<f32>> {
        read_array(&self.file(files::RANGE)?)
    }
    /// `range_index.npy`: int32 [H, W], the point owning each pixel (−1 where empty).
    pub fn range_index(&self) -> Result<Array2<i32>> {
        read_array(&self.file(files::RANGE_INDEX)?)
    }
    /// `point_pixel.npy`: int32 [N, 2], (row, col) of every point.
    pub fn point_pixel(&self) -> Result<Array2<i32>> {
        read_array(&self.file(files::POINT_PIXEL)?)
    }
    /// `range_label.npy`: uint8 [H, W], when the scan is labeled.
    pub fn range_label(&self) -> Result<Option<Array2<u8>>> {
        self.optional(files::RANGE_LABEL)
    }
    /// `point_label.npy`: uint8 `[N]`, when the scan is labeled.
    pub fn point_label(&self) -> Result<Option<Array1<u8>>> {
        self.optional(files::POINT_LABEL)
    }
    /// `voxel_coord.npy`: int32 [N, 3], the (rho, phi, z) cell of every point.
    pub fn voxel_coord(&self) -> Result<Array2<i32>> {
        read_array(&self.file(files::VOXEL_COORD)?)
    }
    /// `voxel_cells.npy`: int32 [V, 3], the occupied cells.
    pub fn voxel_cells(&self) -> Result<Array2<i32>> {
        read_array(&self.file(files::VOXEL_CELLS)?)
    }
    /// `voxel_label.npy`: uint8 `[V]`, when the scan is labeled.
    pub fn voxel_label(&self) -> Result<Option<Array1<u8>>> {
        self.optional(files::VOXEL_LABEL)
    }

    fn optional<T: ViewElement + Clone, D: Dimension>(
        &self,
        name: &str,
    ) -> Result<Option<Array<T, D>>> {
        let path = self.dir.join(name);
        if std::fs::symlink_metadata(&path).is_err() {
            return Ok(None);
        }
        read_array(&self.file(name)?).map(Some)
    }

    /// The path of array `name` (one of [`files`]' names) in this folder, refused where it leads
    /// out of the cache once links are resolved.
    pub fn file(&self, name: &str) -> Result<PathBuf> {
        crate::input::paths::inside(&self.root, &self.dir.join(name), "the cache")
    }
}

/// Reads one `.npy` array of element type `T` and rank `D`, in C order whatever the file's order.
/// The file is mapped, not read (a regular file of at most [`MAX_NPY_BYTES`]); its header must lie
/// within the file, and its dtype, rank and data size must be what `T`, `D` and the shape say
/// (checked without overflow), so no header can make the reader allocate more than the file holds.
pub fn read_array<T: ViewElement + Clone, D: Dimension>(path: &Path) -> Result<Array<T, D>> {
    let bytes = crate::input::formats::map_file(path)?;
    if bytes.len() as u64 > MAX_NPY_BYTES {
        return Err(Error::invalid(
            path,
            format!(
                "{} bytes, above the {MAX_NPY_BYTES}-byte limit for an .npy array",
                bytes.len()
            ),
        ));
    }
    let array = crate::input::formats::npy::parse_header(path, &bytes).and_then(|_| {
        let view = ndarray::ArrayView::<T, D>::view_npy(&bytes).map_err(|e| {
            Error::invalid(
                path,
                format!(
                    "not a {}-dimensional array of {}: {e}",
                    D::NDIM.map_or("n".into(), |n| n.to_string()),
                    std::any::type_name::<T>()
                ),
            )
        })?;
        Ok(view.as_standard_layout().into_owned())
    });
    // a file that shrank while read: that, not what its zeros made, is the error
    bytes.intact(path)?;
    array
}

/// The largest `.npy` file read: 4 GiB (a 64×2048 range image takes 2.6 MB).
pub const MAX_NPY_BYTES: u64 = 4 << 30;
