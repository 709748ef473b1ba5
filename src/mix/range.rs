//! The range-view variant: LaserMix on cached range images (convert's cache), by row bands with
//! edges linspace(0, H, n + 1) truncated, as range-view LaserMix code does it.

use crate::cache::reader::CachedScan;
use crate::error::{Error, Result};
use crate::npy;
use std::path::Path;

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
    pub height: usize,
    pub width: usize,
    pub range: Vec<f32>,
    pub label: Option<Vec<u8>>,
}

/// Reads `range.npy` (and `range_label.npy` when present) of a cached scan.
pub fn read(scan: &CachedScan) -> Result<CachedRange> {
    let range = scan.range()?;
    let (c, height, width) = range.dim();
    if c != 5 {
        return Err(Error::invalid(
            scan.dir.join("range.npy"),
            format!("expected float32 [5, H, W], found {:?}", range.shape()),
        ));
    }
    let label = match scan.range_label()? {
        Some(l) if l.dim() != (height, width) => {
            return Err(Error::invalid(
                scan.dir.join("range_label.npy"),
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

/// Writes a mixed range image in convert's cache layout.
pub fn write(dir: &Path, img: &CachedRange) -> Result<()> {
    npy::write(
        &dir.join("range.npy"),
        &[5, img.height, img.width],
        &img.range,
    )?;
    if let Some(l) = &img.label {
        npy::write(&dir.join("range_label.npy"), &[img.height, img.width], l)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn edges_truncate_like_numpy() {
        assert_eq!(band_edges(64, 3), vec![0, 21, 42, 64]);
        assert_eq!(band_edges(32, 5), vec![0, 6, 12, 19, 25, 32]);
    }
}
