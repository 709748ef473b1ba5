//! Range-view pictures: a range image drawn as a PNG, each row repeated so that a 32- or 64-row
//! image is tall enough to see, coloured by depth or by a per-point value (class, source scan).
//! `convert --preview` and `mix --preview` draw theirs here.

use super::{label_rgb, range_rgb, repeat_rows, write_rgb};
use crate::cache::writer::preview_names;
use crate::convert::ConvertSpec;
use crate::dataset::{Dataset, ScanRef};
use crate::error::{Error, Result};
use crate::geometry::range_image::{project, RangeImage};
use crate::labels::ClassIndexing;
use std::path::Path;

/// How many times each row of an image `height` rows tall is repeated: pictures are at least 256
/// pixels tall.
pub fn row_repeat(height: usize) -> usize {
    (256 / height).max(1)
}

/// Writes `rgb` (one colour per pixel of `img`) with every row repeated [`row_repeat`] times.
fn write_tall(path: &Path, img: &RangeImage, rgb: &[u8]) -> Result<()> {
    let rows = row_repeat(img.height);
    let tall = repeat_rows(rgb, img.width, rows);
    write_rgb(path, img.width, img.height * rows, &tall)
}

/// The depth of every pixel in greyscale: 0 m white, `max_range` and beyond dark grey, empty
/// pixels black.
pub fn write_depth(path: &Path, img: &RangeImage, max_range: f32) -> Result<()> {
    let range = img.gather(&img.depth, -1.0);
    write_tall(path, img, &range_rgb(&range, max_range))
}

/// Every pixel coloured by `colour` of its point's value in `per_point`; empty pixels black.
pub fn write_per_point(
    path: &Path,
    img: &RangeImage,
    per_point: &[u8],
    colour: impl Fn(u8) -> [u8; 3],
) -> Result<()> {
    let per_pixel = img.gather(per_point, 0);
    write_tall(path, img, &label_rgb(&per_pixel, &img.index, colour))
}

/// The previews of one converted scan: `CACHE/preview/<dir>_range.png` (depth, 50 m dark) and, when
/// labeled, `_label.png` (classes in the dataset's colours). Nothing without a range image.
pub fn write_preview(ds: &Dataset, r: &ScanRef, spec: &ConvertSpec, cache: &Path) -> Result<()> {
    let Some(rs) = &spec.range else { return Ok(()) };
    let loaded = ds.load(r, spec.load)?;
    let img = project(&loaded.scan, rs);
    let [range_name, label_name] = preview_names(ds.kind, r);
    let out = cache.join("preview");
    std::fs::create_dir_all(&out).map_err(|e| Error::io(&out, e))?;
    crate::paths::inside(cache, &out, "the cache")?;
    write_depth(&out.join(range_name), &img, 50.0)?;
    if let (Some(l), Some(path)) = (&loaded.scan.labels, &r.labels) {
        let classes = ds.label_map.map_labels(l, path, ClassIndexing::Ignore0)?;
        write_per_point(&out.join(label_name), &img, &classes, |c| {
            ds.label_map.class_color(c)
        })?;
    }
    Ok(())
}
