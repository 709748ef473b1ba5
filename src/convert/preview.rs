//! The previews of converted scans: a depth picture and, when labeled, a class picture of each
//! range image, drawn by [`crate::render::range_view`].

use super::ConvertSpec;
use crate::core::error::{Error, Result};
use crate::geometry::range_image::project;
use crate::input::dataset::{Dataset, ScanRef};
use crate::input::labels::ClassIndexing;
use crate::output::cache::writer::preview_names;
use crate::render::range_view::{write_classes, write_depth};
use std::path::Path;

/// The previews of one converted scan: `CACHE/preview/<dir>_range.png` (depth, 50 m dark) and, when
/// labeled, `_label.png` (classes in the dataset's colours). Nothing without a range image.
pub fn write_preview(ds: &Dataset, r: &ScanRef, spec: &ConvertSpec, cache: &Path) -> Result<()> {
    let Some(rs) = &spec.range else { return Ok(()) };
    let loaded = ds.load(r, spec.load)?;
    let img = project(&loaded.scan, rs);
    let [range_name, label_name] = preview_names(ds.kind, r);
    let out = cache.join("preview");
    std::fs::create_dir_all(&out).map_err(|e| Error::io(&out, e))?;
    crate::input::paths::inside(cache, &out, "the cache")?;
    write_depth(&out.join(range_name), &img)?;
    if let (Some(l), Some(path)) = (&loaded.scan.labels, &r.labels) {
        let classes = ds.label_map.map_labels(l, path, ClassIndexing::Ignore0)?;
        write_classes(&out.join(label_name), &img, &classes, &ds.label_map)?;
    }
    Ok(())
}
