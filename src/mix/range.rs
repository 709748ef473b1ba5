//! The range-view variant: LaserMix on cached range images (convert's cache), by row bands with
//! edges linspace(0, H, n + 1) truncated, as range-view LaserMix code does it.

use super::Strategy;
use crate::core::error::{Error, Result};
use crate::core::rng::Rng;
use crate::output::cache::files;
use crate::output::cache::reader::CachedScan;
use serde::Serialize;

/// numpy's `linspace(0, H, n + 1).astype(int)`.
pub fn band_edges(h: usize, n: usize) -> Vec<usize> {
    let step = h as f64 / n as f64;
    let mut e: Vec<usize> = (0..=n).map(|i| (i as f64 * step) as usize).collect();
    e[n] = h;
    e
}

/// One cached range image: [5, H, W] channels and the optional [H, W] labels.
#[derive(Clone, Debug, PartialEq)]
pub struct CachedRange {
    /// H, the image's rows
    pub height: usize,
    /// W, the image's columns
    pub width: usize,
    /// the [5, H, W] channels (range, x, y, z, intensity), row-major; −1 where empty
    pub range: Vec<f32>,
    /// the [H, W] class of each pixel, row-major (None: the scan has no `range_label.npy`)
    pub label: Option<Vec<u8>>,
}

/// Reads `range.npy` (and `range_label.npy` when present) of a cached scan.
pub fn read(scan: &CachedScan) -> Result<CachedRange> {
    read_sized(scan, None)
}

/// [`read`], with the image's size (H, W) checked against `expect` before the labels are read.
fn read_sized(scan: &CachedScan, expect: Option<(usize, usize)>) -> Result<CachedRange> {
    let range = scan.range()?;
    let (c, height, width) = range.dim();
    if c != 5 {
        return Err(Error::invalid(
            scan.dir.join(files::RANGE),
            format!("expected float32 [5, H, W], found {:?}", range.shape()),
        ));
    }
    if let Some((h, w)) = expect.filter(|&e| e != (height, width)) {
        return Err(Error::invalid(
            scan.dir.join(files::RANGE),
            format!("an image of {height}x{width}, but the cache's range images are {h}x{w}"),
        ));
    }
    let label = match scan.range_label()? {
        Some(l) if l.dim() != (height, width) => {
            return Err(Error::invalid(
                scan.dir.join(files::RANGE_LABEL),
                format!("expected uint8 [{height}, {width}], found {:?}", l.shape()),
            ))
        }
        Some(l) => Some(l.into_raw_vec_and_offset().0),
        None => None,
    };
    Ok(CachedRange {
        height,
        width,
        range: range.into_raw_vec_and_offset().0,
        label,
    })
}

/// Reads scan `id` of `cache` ([`read`]) and checks it against the cache: its image the size the
/// manifest records (`params.range`), and every label at most the cache's class count (a class or
/// the ignore index), so that a damaged array is named rather than mixed into the output.
pub fn read_in(cache: &crate::output::cache::reader::Cache, id: &str) -> Result<CachedRange> {
    let scan = cache.complete_scan(id)?;
    let expect = cache.params().range.as_ref().map(|r| (r.height, r.width));
    let img = read_sized(&scan, expect)?;
    let classes = cache.num_classes();
    if let Some(l) = img
        .label
        .as_ref()
        .and_then(|l| l.iter().find(|&&l| l as usize > classes))
    {
        return Err(Error::invalid(
            scan.dir.join(files::RANGE_LABEL),
            format!("class index {l} is not a class of this cache's label map ({classes} classes)"),
        ));
    }
    Ok(img)
}

/// Mixes A and B by `n` row bands: output 1 takes even bands from A, odd from B; output 2 the rest.
/// `ignore` fills B's labels when B has none.
pub fn mix_rows(
    a: &CachedRange,
    b: &CachedRange,
    n: usize,
    ignore: u8,
) -> Result<(CachedRange, CachedRange)> {
    if (a.height, a.width) != (b.height, b.width) {
        return Err(Error::Mismatch {
            what: "range image sizes",
            left: format!("{}x{}", a.height, a.width),
            right: format!("{}x{}", b.height, b.width),
        });
    }
    let (h, w) = (a.height, a.width);
    let edges = band_edges(h, n);
    let mut o1 = a.clone();
    let mut o2 = b.clone();
    let la = a.label.clone().unwrap_or_else(|| vec![ignore; h * w]);
    let lb = b.label.clone().unwrap_or_else(|| vec![ignore; h * w]);
    let (mut l1, mut l2) = (la.clone(), lb.clone());
    for band in 0..n {
        if band % 2 == 1 {
            for row in edges[band]..edges[band + 1] {
                for c in 0..5 {
                    let s = c * h * w + row * w;
                    o1.range[s..s + w].copy_from_slice(&b.range[s..s + w]);
                    o2.range[s..s + w].copy_from_slice(&a.range[s..s + w]);
                }
                l1[row * w..row * w + w].copy_from_slice(&lb[row * w..row * w + w]);
                l2[row * w..row * w + w].copy_from_slice(&la[row * w..row * w + w]);
            }
        }
    }
    let any_labels = a.label.is_some() || b.label.is_some();
    o1.label = any_labels.then_some(l1);
    o2.label = any_labels.then_some(l2);
    Ok((o1, o2))
}

/// A rectangle of pixels: rows `row0..row0 + rows`, columns `col0..col0 + cols`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Rect {
    /// the top row, 0-based
    pub row0: usize,
    /// the height in rows
    pub rows: usize,
    /// the left column, 0-based
    pub col0: usize,
    /// the width in columns
    pub cols: usize,
}

impl Rect {
    /// The box of range-view CutMix/Cutout on an `h`×`w` image: half the height and half the
    /// width (at least one pixel each), its top-left corner uniform over the positions that keep
    /// it inside the image (row first, then column, from `rng`).
    pub fn draw(h: usize, w: usize, rng: &mut crate::core::rng::Rng) -> Rect {
        let rows = (h / 2).max(1).min(h);
        let cols = (w / 2).max(1).min(w);
        let row0 = rng.below((h - rows + 1) as u64) as usize;
        let col0 = rng.below((w - cols + 1) as u64) as usize;
        Rect {
            row0,
            rows,
            col0,
            cols,
        }
    }
    /// Whether pixel (`row`, `col`), 0-based, lies in the rectangle.
    pub fn contains(&self, row: usize, col: usize) -> bool {
        (self.row0..self.row0 + self.rows).contains(&row)
            && (self.col0..self.col0 + self.cols).contains(&col)
    }
}

fn check_sizes(a: &CachedRange, b: &CachedRange) -> Result<()> {
    if (a.height, a.width) != (b.height, b.width) {
        return Err(Error::Mismatch {
            what: "range image sizes",
            left: format!("{}x{}", a.height, a.width),
            right: format!("{}x{}", b.height, b.width),
        });
    }
    Ok(())
}

/// Mixes A and B pixel by pixel: output 1 takes B where `from_b(row, col)`, A elsewhere; output 2
/// the complement. `ignore` fills the labels of a scan without them.
pub fn mix_mask(
    a: &CachedRange,
    b: &CachedRange,
    ignore: u8,
    from_b: impl Fn(usize, usize) -> bool,
) -> Result<(CachedRange, CachedRange)> {
    check_sizes(a, b)?;
    let (h, w) = (a.height, a.width);
    let mut o1 = a.clone();
    let mut o2 = b.clone();
    let la = a.label.clone().unwrap_or_else(|| vec![ignore; h * w]);
    let lb = b.label.clone().unwrap_or_else(|| vec![ignore; h * w]);
    let (mut l1, mut l2) = (la.clone(), lb.clone());
    for row in 0..h {
        for col in 0..w {
            if from_b(row, col) {
                let p = row * w + col;
                for c in 0..5 {
                    let s = c * h * w + p;
                    o1.range[s] = b.range[s];
                    o2.range[s] = a.range[s];
                }
                l1[p] = lb[p];
                l2[p] = la[p];
            }
        }
    }
    let any_labels = a.label.is_some() || b.label.is_some();
    o1.label = any_labels.then_some(l1);
    o2.label = any_labels.then_some(l2);
    Ok((o1, o2))
}

/// The checkerboard of range-view LaserMix-grid: `n` row bands ([`band_edges`]) × `sectors`
/// column sectors (`band_edges(W, sectors)`); output 1 takes A where band + sector is even, B
/// where it is odd; output 2 the complement.
pub fn mix_grid(
    a: &CachedRange,
    b: &CachedRange,
    n: usize,
    sectors: usize,
    ignore: u8,
) -> Result<(CachedRange, CachedRange)> {
    let band = index_of(&band_edges(a.height, n), a.height);
    let sector = index_of(&band_edges(a.width, sectors), a.width);
    mix_mask(a, b, ignore, |r, c| (band[r] + sector[c]) % 2 == 1)
}

/// Range-view CutMix: output 1 = A with `rect` taken from B, output 2 = B with `rect` from A.
pub fn cutmix(
    a: &CachedRange,
    b: &CachedRange,
    rect: Rect,
    ignore: u8,
) -> Result<(CachedRange, CachedRange)> {
    mix_mask(a, b, ignore, |r, c| rect.contains(r, c))
}

/// Range-view Cutout: `img` with `rect` emptied as convert writes empty pixels (every channel −1,
/// label `ignore`).
pub fn cutout(img: &CachedRange, rect: Rect, ignore: u8) -> CachedRange {
    let (h, w) = (img.height, img.width);
    let mut o = img.clone();
    for row in rect.row0..(rect.row0 + rect.rows).min(h) {
        for col in rect.col0..(rect.col0 + rect.cols).min(w) {
            let p = row * w + col;
            for c in 0..5 {
                o.range[c * h * w + p] = -1.0;
            }
            if let Some(l) = &mut o.label {
                l[p] = ignore;
            }
        }
    }
    o
}

/// The strategies that have a range-view form: LaserMix by row bands, its grid, and the box of
/// CutMix and Cutout.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RangeStrategy {
    /// [`mix_rows`]
    Lasermix,
    /// [`mix_grid`]
    LasermixGrid,
    /// [`cutmix`]
    Cutmix,
    /// [`cutout`] of both images
    Cutout,
}

impl RangeStrategy {
    /// The range-view form of `strategy`, if it has one.
    pub fn of(strategy: Strategy) -> Option<RangeStrategy> {
        match strategy {
            Strategy::Lasermix => Some(RangeStrategy::Lasermix),
            Strategy::LasermixGrid => Some(RangeStrategy::LasermixGrid),
            Strategy::Cutmix => Some(RangeStrategy::Cutmix),
            Strategy::Cutout => Some(RangeStrategy::Cutout),
            Strategy::Mixup | Strategy::Mix3d | Strategy::Polarmix => None,
        }
    }
}

/// What a range-view mix drew, as `mix.jsonl` records it.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct RangeDraw {
    /// the number of row bands (LaserMix and its grid)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub n: Option<usize>,
    /// the bands' row edges ([`band_edges`])
    #[serde(skip_serializing_if = "Option::is_none")]
    pub band_edges: Option<Vec<usize>>,
    /// the grid's column sectors
    #[serde(skip_serializing_if = "Option::is_none")]
    pub azimuth_areas: Option<usize>,
    /// the sectors' column edges
    #[serde(skip_serializing_if = "Option::is_none")]
    pub column_edges: Option<Vec<usize>>,
    /// CutMix's and Cutout's box
    #[serde(rename = "box", skip_serializing_if = "Option::is_none")]
    pub rect: Option<Rect>,
}

/// Mixes two cached range images as `mix --cache` does pair by pair: the number of bands is `n`,
/// else drawn from `areas` ([`super::draw_areas`]), the box drawn by [`Rect::draw`], both from
/// the pair's `rng`. `ignore` fills the labels of an image without them.
#[allow(clippy::too_many_arguments)]
pub fn mix_images(
    a: &CachedRange,
    b: &CachedRange,
    strategy: RangeStrategy,
    areas: &[usize],
    n: Option<usize>,
    azimuth_areas: usize,
    ignore: u8,
    rng: &mut Rng,
) -> Result<(CachedRange, CachedRange, RangeDraw)> {
    check_sizes(a, b)?;
    let (h, w) = (a.height, a.width);
    let mut draw = RangeDraw::default();
    let (o1, o2) = match strategy {
        RangeStrategy::Lasermix | RangeStrategy::LasermixGrid => {
            let n = n.unwrap_or_else(|| super::draw_areas(areas, rng));
            draw.n = Some(n);
            draw.band_edges = Some(band_edges(h, n));
            if strategy == RangeStrategy::Lasermix {
                mix_rows(a, b, n, ignore)?
            } else {
                draw.azimuth_areas = Some(azimuth_areas);
                draw.column_edges = Some(band_edges(w, azimuth_areas));
                mix_grid(a, b, n, azimuth_areas, ignore)?
            }
        }
        RangeStrategy::Cutmix | RangeStrategy::Cutout => {
            let rect = Rect::draw(h, w, rng);
            draw.rect = Some(rect);
            if strategy == RangeStrategy::Cutmix {
                cutmix(a, b, rect, ignore)?
            } else {
                (cutout(a, rect, ignore), cutout(b, rect, ignore))
            }
        }
    };
    Ok((o1, o2, draw))
}

/// For every index `0..len`, the part of `edges` it falls in.
fn index_of(edges: &[usize], len: usize) -> Vec<usize> {
    let mut out = vec![0; len];
    for (k, w) in edges.windows(2).enumerate() {
        for v in &mut out[w[0]..w[1]] {
            *v = k;
        }
    }
    out
}

/// The pixels of `img` that hold a point (range ≥ 0).
pub fn filled_pixels(img: &CachedRange) -> usize {
    img.range[..img.height * img.width]
        .iter()
        .filter(|&&r| r >= 0.0)
        .count()
}

/// The point list of a mixed range image, in convert's layout: a mixed image keeps one point per
/// filled pixel (the pixel's owner in its source scan), so its points are its filled pixels in
/// row-major order. `range_index` [H, W] is each pixel's point (−1 where empty), `point_pixel`
/// [N, 2] each point's (row, col), `point_label` `[N]` each point's class (when labeled).
pub struct PointArrays {
    /// [H, W], row-major: each pixel's point number, −1 where empty
    pub range_index: Vec<i32>,
    /// [N, 2], row-major: each point's (row, col)
    pub point_pixel: Vec<i32>,
    /// `[N]`: each point's class (None: the image has no labels)
    pub point_label: Option<Vec<u8>>,
}

impl PointArrays {
    /// The point arrays of `img`: its filled pixels (range ≥ 0) as points, in row-major order.
    pub fn of(img: &CachedRange) -> PointArrays {
        let (h, w) = (img.height, img.width);
        let mut range_index = vec![-1i32; h * w];
        let mut point_pixel = Vec::new();
        let mut point_label = img.label.as_ref().map(|_| Vec::new());
        let mut n = 0i32;
        for p in 0..h * w {
            if img.range[p] >= 0.0 {
                range_index[p] = n;
                n += 1;
                point_pixel.extend([(p / w) as i32, (p % w) as i32]);
                if let (Some(pl), Some(l)) = (&mut point_label, &img.label) {
                    pl.push(l[p]);
                }
            }
        }
        PointArrays {
            range_index,
            point_pixel,
            point_label,
        }
    }

    /// The number of points N.
    pub fn len(&self) -> usize {
        self.point_pixel.len() / 2
    }

    /// Whether there are no points (no filled pixel).
    pub fn is_empty(&self) -> bool {
        self.point_pixel.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn points_are_the_filled_pixels_in_row_major_order() {
        let img = CachedRange {
            height: 2,
            width: 3,
            // range channel: pixels 1, 3 and 5 filled; the other 4 channels unused here
            range: [vec![-1.0, 2.0, -1.0, 4.0, -1.0, 6.0], vec![0.0; 24]].concat(),
            label: Some(vec![0, 7, 0, 8, 0, 9]),
        };
        let p = PointArrays::of(&img);
        assert_eq!(p.range_index, vec![-1, 0, -1, 1, -1, 2]);
        assert_eq!(p.point_pixel, vec![0, 1, 1, 0, 1, 2]);
        assert_eq!(p.point_label, Some(vec![7, 8, 9]));
        assert_eq!(p.len(), 3);
    }
    #[test]
    fn edges_truncate_like_numpy() {
        assert_eq!(band_edges(64, 3), vec![0, 21, 42, 64]);
        assert_eq!(band_edges(32, 5), vec![0, 6, 12, 19, 25, 32]);
    }
}
