//! Where `stats` reads its scans: a dataset (any layout `info` reads, a `mix` output included),
//! whose points are projected with the range spec, or a `convert` cache, whose `point_pixel` and
//! `point_label` are read as they are (a `mix --cache` output, which keeps range images only,
//! counts every filled pixel as one point). Each scan comes back with its class per point
//! (0 = ignore, 1…C) and its pixel per point.

use crate::core::error::{Error, Result};
use crate::core::scan::Scan;
use crate::geometry::range_image::{self, RangeSpec, Rows};
use crate::input::dataset::{Dataset, LoadOptions};
use crate::output::cache::files;
use crate::output::cache::reader::Cache;

/// The scans' source.
pub enum Source<'a> {
    /// a dataset, whose points are loaded and projected
    Dataset {
        /// the dataset (its scans and label map)
        ds: &'a Dataset,
        /// how each scan is loaded
        load: LoadOptions,
    },
    /// a `convert` cache, whose pixels and labels are read as stored
    Cache(&'a Cache),
}

/// One scan as `stats` counts it.
pub struct ScanData {
    /// the points, when the source has them (a dataset)
    pub scan: Option<Scan>,
    /// (row, col) of every point
    pub pixels: Vec<[i32; 2]>,
    /// the class of every point (0 = ignore), or None for an unlabeled scan
    pub classes: Option<Vec<u8>>,
}

impl Source<'_> {
    /// The number of scans.
    pub fn len(&self) -> usize {
        match self {
            Source::Dataset { ds, .. } => ds.scans.len(),
            Source::Cache(c) => c.manifest().scans.len(),
        }
    }
    /// Whether the source has no scan.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The id of scan `i`.
    pub fn id(&self, i: usize) -> &str {
        match self {
            Source::Dataset { ds, .. } => &ds.scans[i].id,
            Source::Cache(c) => &c.manifest().scans[i].id,
        }
    }
    /// Whether the source keeps the points' coordinates (a cache keeps their pixels only).
    pub fn has_points(&self) -> bool {
        matches!(self, Source::Dataset { .. })
    }

    /// Reads scan `i`: its classes (at most `classes` − 1) and pixels under `range`.
    pub fn read(&self, i: usize, range: &RangeSpec, classes: usize) -> Result<ScanData> {
        match self {
            Source::Dataset { ds, load } => {
                let r = &ds.scans[i];
                let scan = ds.load(r, *load)?.scan;
                let cls = scan.labels.as_ref().map(|raw| {
                    raw.iter()
                        .map(|&l| {
                            ds.label_map
                                .class_of(crate::core::scan::semantic(l))
                                .unwrap_or(0)
                        })
                        .collect::<Vec<u8>>()
                });
                // the beams: the ring column where the scan has one, else the inclination
                let mut spec = *range;
                spec.rows = if scan.ring.is_some() {
                    Rows::Ring
                } else {
                    Rows::Inclination
                };
                range_image::check_rings(&scan, &spec, r.points_path())?;
                let pixels = range_image::pixels(&scan, &spec);
                Ok(ScanData {
                    scan: Some(scan),
                    pixels,
                    classes: cls,
                })
            }
            Source::Cache(cache) => read_cached(cache, i, range, classes),
        }
    }
}

fn read_cached(cache: &Cache, i: usize, range: &RangeSpec, classes: usize) -> Result<ScanData> {
    let id = &cache.manifest().scans[i].id;
    let cs = cache.complete_scan(id)?;
    let ignore = cache.ignore_index();
    let to_class = |l: u8, path: &std::path::Path| -> Result<u8> {
        // the cache's indexing (ignore 0, or mmdet3d's 0..C-1 with ignore C) to 0 = ignore, 1…C
        let c = if ignore == 0 {
            l
        } else if l == ignore {
            0
        } else {
            l.wrapping_add(1)
        };
        if c as usize >= classes || (ignore != 0 && l > ignore) {
            return Err(Error::invalid(
                path,
                format!("class index {l} is not a class of this cache's label map"),
            ));
        }
        Ok(c)
    };
    let pp = cs.dir.join(files::POINT_PIXEL);
    let (pixels, labels, label_path) = if std::fs::symlink_metadata(&pp).is_ok() {
        let px = cs.point_pixel()?;
        if px.ncols() != 2 {
            return Err(Error::invalid(&pp, "expected [N, 2] (row, col)"));
        }
        let pixels: Vec<[i32; 2]> = px.rows().into_iter().map(|r| [r[0], r[1]]).collect();
        let labels = cs.point_label()?.map(|l| l.to_vec());
        (pixels, labels, cs.dir.join(files::POINT_LABEL))
    } else {
        // range images only (`mix --cache`): every filled pixel is one point
        let img = cs.range()?;
        let (h, w) = (img.shape()[1], img.shape()[2]);
        let label = cs.range_label()?;
        let mut pixels = Vec::new();
        let mut labels = Vec::new();
        for r in 0..h {
            for c in 0..w {
                if img[[0, r, c]] >= 0.0 {
                    pixels.push([r as i32, c as i32]);
                    if let Some(l) = &label {
                        labels.push(l[[r, c]]);
                    }
                }
            }
        }
        let labels = label.is_some().then_some(labels);
        (pixels, labels, cs.dir.join(files::RANGE_LABEL))
    };
    for p in &pixels {
        if p[0] < 0 || p[1] < 0 || p[0] as usize >= range.height || p[1] as usize >= range.width {
            return Err(Error::invalid(
                &cs.dir,
                format!(
                    "pixel ({}, {}) lies outside the cache's {}x{} range image",
                    p[0], p[1], range.height, range.width
                ),
            ));
        }
    }
    let classes = match labels {
        Some(l) => {
            if l.len() != pixels.len() {
                return Err(Error::invalid(
                    &label_path,
                    format!("{} labels for {} points", l.len(), pixels.len()),
                ));
            }
            Some(
                l.iter()
                    .map(|&v| to_class(v, &label_path))
                    .collect::<Result<Vec<u8>>>()?,
            )
        }
        None => None,
    };
    Ok(ScanData {
        scan: None,
        pixels,
        classes,
    })
}
