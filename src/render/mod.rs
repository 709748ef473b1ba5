//! PNG pictures: the encoder, the per-pixel colourings (range in the perceptual viridis colour map
//! on a scale fitted to the data, near is bright, with a scale bar; labels in the dataset's colours;
//! any per-pixel colouring; empty pixels always [`EMPTY`], white) that
//! [`range_view`] draws with, and the legends ([`legend`]) drawn under them; the charts of `stats`
//! (`stats::charts`). Both draw on one canvas with anti-aliased text ([`canvas`]).

pub mod canvas;

pub mod legend;
pub mod range_view;

use crate::core::error::{Error, Result};
use std::path::Path;

pub use canvas::Canvas;

/// `rgb` (`width` × `height`) with `legend` drawn under it.
pub fn with_legend(width: usize, height: usize, rgb: &[u8], legend: &legend::Legend) -> Canvas {
    let extra = legend.height(width);
    let mut c = Canvas::new(width, height + extra, [0; 3]);
    c.rgb[..rgb.len()].copy_from_slice(rgb);
    legend.draw(&mut c, height);
    c
}

/// Writes an RGB image atomically.
pub fn write_rgb(path: &Path, width: usize, height: usize, rgb: &[u8]) -> Result<()> {
    let mut bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut bytes, width as u32, height as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc
            .write_header()
            .map_err(|e| Error::invalid(path, e.to_string()))?;
        w.write_image_data(rgb)
            .map_err(|e| Error::invalid(path, e.to_string()))?;
    }
    crate::core::atomic::write(path, &bytes)
}

/// Writes an 8-bit greyscale image atomically, filled one row at a time (`row(y, pixels)`), so
/// that a wide image (a synthetic nuScenes map mask) never holds all its pixels in memory.
pub fn write_gray_rows(
    path: &Path,
    width: usize,
    height: usize,
    mut row: impl FnMut(usize, &mut [u8]),
) -> Result<()> {
    use std::io::Write;
    let bad = |e: &dyn std::fmt::Display| Error::invalid(path, e.to_string());
    let (w, h) = match (u32::try_from(width), u32::try_from(height)) {
        (Ok(w), Ok(h)) if w > 0 && h > 0 && w < 1 << 31 && h < 1 << 31 => (w, h),
        _ => {
            return Err(bad(&format!(
                "a {width}x{height} PNG is out of PNG's range"
            )))
        }
    };
    let mut bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut bytes, w, h);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(|e| bad(&e))?;
        let mut s = writer.stream_writer().map_err(|e| bad(&e))?;
        let mut pixels = vec![0u8; width];
        for y in 0..height {
            row(y, &mut pixels);
            s.write_all(&pixels).map_err(|e| bad(&e))?;
        }
        s.finish().map_err(|e| bad(&e))?;
        writer.finish().map_err(|e| bad(&e))?;
    }
    crate::core::atomic::write(path, &bytes)
}

/// The colour of empty pixels (no point) in every range-view picture: white, which no class
/// colour, no source colour and no colour of the range map is — so that an empty pixel never reads
/// as `unlabeled` (black in semantic-kitti.yaml's `color_map`) or as a range.
pub const EMPTY: [u8; 3] = [255, 255, 255];

/// Labels coloured by `color(class)`; empty pixels (`owner < 0`) [`EMPTY`].
pub fn label_rgb(labels: &[u8], owner: &[i32], color: impl Fn(u8) -> [u8; 3]) -> Vec<u8> {
    labels
        .iter()
        .zip(owner)
        .flat_map(|(&l, &o)| if o < 0 { EMPTY } else { color(l) })
        .collect()
}

/// Repeats every row of an RGB image `times` times, so that a 64-row range image is tall enough to see.
pub fn repeat_rows(rgb: &[u8], width: usize, times: usize) -> Vec<u8> {
    rgb.chunks(width * 3)
        .flat_map(|row| std::iter::repeat_n(row, times).flatten().copied())
        .collect()
}

/// Writes a range-view picture: `rgb` (`width` × `height` pixels, one per range-image pixel) with
/// every row repeated [`range_view::row_repeat`] times and `legend` under it.
pub fn write_range_view(
    path: &Path,
    width: usize,
    height: usize,
    rgb: &[u8],
    legend: &legend::Legend,
) -> Result<()> {
    let rows = range_view::row_repeat(height);
    let tall = repeat_rows(rgb, width, rows);
    with_legend(width, height * rows, &tall, legend).save(path)
}

/// The legend of a picture coloured by class: a swatch and the name of each class in `classes`
/// (values of the filled pixels), in class order, then [`EMPTY`]'s.
pub fn class_legend(
    classes: impl IntoIterator<Item = u8>,
    name: impl Fn(u8) -> String,
    colour: impl Fn(u8) -> [u8; 3],
) -> legend::Legend {
    let present: std::collections::BTreeSet<u8> = classes.into_iter().collect();
    legend::Legend {
        entries: present
            .into_iter()
            .map(|c| legend::Entry::swatch(colour(c), name(c)))
            .chain([legend::Entry::swatch(EMPTY, "empty")])
            .collect(),
        scale: None,
    }
}

/// The colours of a source picture: pixels from scan A orange, from B blue.
pub const SOURCE_A: [u8; 3] = [255, 150, 40];
/// Blue: the pixels from scan B.
pub const SOURCE_B: [u8; 3] = [60, 120, 255];

/// The legend of a source picture.
pub fn source_legend() -> legend::Legend {
    legend::Legend {
        entries: vec![
            legend::Entry::swatch(SOURCE_A, "A (first scan)"),
            legend::Entry::swatch(SOURCE_B, "B (second scan)"),
            legend::Entry::swatch(EMPTY, "empty"),
        ],
        scale: None,
    }
}
