//! The range-view variant: LaserMix on cached range images (convert's cache), by row bands with
//! edges linspace(0, H, n + 1) truncated, as range-view LaserMix code does it.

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

/// Reads `range.npy` (and `range_label.npy` when present) of a cached scan folder.
pub fn read(dir: &Path) -> Result<CachedRange> {
    let path = dir.join("range.npy");
    let (h, data) = npy::read(&path)?;
    if h.descr != "<f4" || h.shape.len() != 3 || h.shape[0] != 5 {
        return Err(Error::invalid(
            &path,
            format!(
                "expected float32 [5, H, W], found {} {:?}",
                h.descr, h.shape
            ),
        ));
    }
    // npy::read checked the data size against the shape without overflow
    let (height, width) = (h.shape[1], h.shape[2]);
    let range = data
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    let lpath = dir.join("range_label.npy");
    let label = if lpath.is_file() {
        let (lh, l) = npy::read(&lpath)?;
        if lh.descr != "|u1" || lh.shape != vec![height, width] {
            return Err(Error::invalid(
                &lpath,
                format!(
                    "expected uint8 [{height}, {width}], found {} {:?}",
                    lh.descr, lh.shape
                ),
            ));
        }
        Some(l)
    } else {
        None
    };
    Ok(CachedRange {
        height,
        width,
        range,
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
