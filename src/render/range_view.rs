//! Range-view pictures: a range image drawn as a PNG, each row repeated so that a 32- or 64-row
//! image is tall enough to see, coloured by depth or by a per-point value (class, source scan),
//! with a legend under it.
//! `convert --preview` and `mix --preview` draw theirs here.

use super::legend::{Legend, RangeScale};
use super::{class_legend, label_rgb, write_range_view};
use crate::core::error::Result;
use crate::geometry::range_image::RangeImage;
use crate::input::labels::LabelMap;
use std::path::Path;

/// How many times each row of an image `height` rows tall is repeated: pictures are at least 256
/// pixels tall.
pub fn row_repeat(height: usize) -> usize {
    (256 / height).max(1)
}

/// The depth of every pixel in viridis on the scale of the data ([`RangeScale::of`]: yellow at its
/// 1st percentile of range, dark purple at its 99th), empty pixels [`super::EMPTY`], with the
/// scale's legend and bar.
pub fn write_depth(path: &Path, img: &RangeImage) -> Result<()> {
    let range = img.gather(&img.depth, -1.0);
    let scale = RangeScale::of(&range, 50.0);
    write_range_view(
        path,
        img.width,
        img.height,
        &scale.rgb(&range),
        &scale.legend(),
    )
}

/// Every pixel coloured by `colour` of its point's value in `per_point`; empty pixels
/// [`super::EMPTY`];
/// `legend` under it.
pub fn write_per_point(
    path: &Path,
    img: &RangeImage,
    per_point: &[u8],
    colour: impl Fn(u8) -> [u8; 3],
    legend: &Legend,
) -> Result<()> {
    let per_pixel = img.gather(per_point, 0);
    let rgb = label_rgb(&per_pixel, &img.index, colour);
    write_range_view(path, img.width, img.height, &rgb, legend)
}

/// Every pixel coloured by its point's class (0 = ignore, 1..C) in `map`'s colours, with a legend
/// of the classes that show (colour and name).
pub fn write_classes(path: &Path, img: &RangeImage, classes: &[u8], map: &LabelMap) -> Result<()> {
    let shown = img
        .index
        .iter()
        .filter(|&&o| o >= 0)
        .map(|&o| classes[o as usize]);
    let legend = class_legend(
        shown,
        |c| {
            map.class_names
                .get(c as usize)
                .cloned()
                .unwrap_or_else(|| format!("class {c}"))
        },
        |c| map.class_color(c),
    );
    write_per_point(path, img, classes, |c| map.class_color(c), &legend)
}
