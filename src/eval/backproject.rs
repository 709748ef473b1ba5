//! Back-projection: the class of every point (not only the pixels' owners) from the classes of a
//! range image's pixels, by one of three rules (docs/eval.md gives each):
//!
//! - `direct`: the class of the point's own pixel.
//! - `nla`: FIDNet's nearest label assignment (`semantic_inference.py`, `if_KNN == 2`): a point
//!   whose range equals its pixel's range takes the pixel's class; any other takes the class of
//!   the first of the 5×5 window's pixels (row by row, zero-padded: range 0, class 0; an empty
//!   pixel has range −1) whose range is nearest to the point's.
//! - `knn`: RangeNet++'s post-processing (`postproc/KNN.py`): the window's ranges (empty pixels
//!   infinitely far, padding 0, the centre replaced by the point's own range), their distances
//!   to the point's range weighted by 1 − a normalised Gaussian of the window ([`knn_weights`],
//!   bit for bit torch's), the k nearest (ties at the k-th distance to the lowest window index,
//!   as torch's CUDA `topk` takes them) voting with their classes; votes farther than the cutoff
//!   (when it is > 0) and votes for the ignore class do not count; the most voted class wins,
//!   the lowest on ties (class 1 when nothing counts, as the reference's argmax over zeros).
//!
//! tests/eval_backproject_reference.rs checks both against numpy ports of the references
//! (tests/reference/backproject_reference.py, which names the commits), point for point, on
//! SemanticKITTI 00/000000 and a synthetic scan.

use crate::geometry::range_image::RangeImage;

/// RangeNet++'s KNN parameters (its defaults: k 5, search 5, sigma 1.0, cutoff 1.0).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Knn {
    /// the number of nearest window positions that vote
    pub k: usize,
    /// the window side, odd
    pub search: usize,
    /// a Python float in the reference (f64 until it meets the f32 tensors)
    pub sigma: f64,
    /// the largest weighted range difference (metres) of a vote that counts; 0: no cutoff
    pub cutoff: f32,
}

impl Default for Knn {
    fn default() -> Self {
        Knn {
            k: 5,
            search: 5,
            sigma: 1.0,
            cutoff: 1.0,
        }
    }
}

/// A back-projection rule.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Rule {
    /// each point takes the class of its own pixel
    Direct,
    /// FIDNet's nearest label assignment over the [`NLA_WINDOW`]-sided window
    Nla,
    /// RangeNet++'s KNN vote with these parameters
    Knn(Knn),
}

/// FIDNet's window side.
pub const NLA_WINDOW: usize = 5;

/// The per-pixel range of the reference projection: the owner's depth, −1 where empty.
fn proj_range(img: &RangeImage) -> Vec<f32> {
    img.gather(&img.depth, -1.0)
}

/// The classes of every point of `img` from `pixel_class` (H×W, classes 0..=C).
pub fn backproject(img: &RangeImage, pixel_class: &[u8], classes: usize, rule: Rule) -> Vec<u8> {
    let w = img.width;
    let own = |p: &[i32; 2]| p[0] as usize * w + p[1] as usize;
    match rule {
        Rule::Direct => img
            .point_pixel
            .iter()
            .map(|p| pixel_class[own(p)])
            .collect(),
        Rule::Nla => {
            let range = proj_range(img);
            img.point_pixel
                .iter()
                .zip(&img.depth)
                .map(|(p, &d)| {
                    if range[own(p)] == d {
                        return pixel_class[own(p)];
                    }
                    let mut best = (f32::INFINITY, 0u8);
                    window(img, p, NLA_WINDOW, |_, px| {
                        let (r, c) = px.map_or((0.0, 0), |q| (range[q], pixel_class[q]));
                        let dist = (r - d).abs();
                        if dist < best.0 {
                            best = (dist, c);
                        }
                    });
                    best.1
                })
                .collect()
        }
        Rule::Knn(k) => knn(img, pixel_class, classes, k),
    }
}

/// Visits the `side`×`side` window around pixel `p` row by row: (window index, pixel index or
/// None outside the image).
#[inline]
fn window(img: &RangeImage, p: &[i32; 2], side: usize, mut f: impl FnMut(usize, Option<usize>)) {
    let half = (side / 2) as i64;
    let (h, w) = (img.height as i64, img.width as i64);
    let mut k = 0;
    for dr in -half..=half {
        for dc in -half..=half {
            let (r, c) = (p[0] as i64 + dr, p[1] as i64 + dc);
            let inside = (0..h).contains(&r) && (0..w).contains(&c);
            f(k, inside.then(|| (r * w + c) as usize));
            k += 1;
        }
    }
}

/// 1 − RangeNet++'s `get_gaussian_kernel(search, sigma)`, flattened row by row, bit for bit as
/// torch computes it on the CPU: the Python floats (`mean`, `sigma**2`, `2 * variance`,
/// `1 / (2π·variance)`) in f64 and rounded to f32 where they meet the f32 tensors, `exp` in f32
/// (correctly rounded; torch's is within 1 ulp), the normalising sum in torch's order
/// (`torch_sum_f32`).
pub fn knn_weights(search: usize, sigma: f64) -> Vec<f32> {
    let mean = (search as f64 - 1.0) / 2.0;
    let variance = sigma * sigma;
    let (mean, two_var) = (mean as f32, (2.0 * variance) as f32);
    let scale = (1.0 / (2.0 * std::f64::consts::PI * variance)) as f32;
    let mut g = Vec::with_capacity(search * search);
    for y in 0..search {
        for x in 0..search {
            let (dx, dy) = (x as f32 - mean, y as f32 - mean);
            let d2 = dx * dx + dy * dy;
            let e = ((-d2 / two_var) as f64).exp() as f32;
            g.push(scale * e);
        }
    }
    let sum = torch_sum_f32(&g);
    g.iter().map(|v| 1.0 - v / sum).collect()
}

/// `torch.sum` of a contiguous f32 tensor on the CPU (torch ≥ 1.8, `SumKernel.cpp`
/// `cascade_sum`): 8-lane vectors (AVX2) summed by `row_sum` (four interleaved accumulators,
/// cascaded every 16 steps by `multi_row_sum`), then the scalar tail and the lanes in order.
/// The order decides the last bit of some kernels' weights (not the default's).
fn torch_sum_f32(x: &[f32]) -> f32 {
    const LANES: usize = 8;
    type V = [f32; LANES];
    fn add(a: V, b: V) -> V {
        std::array::from_fn(|l| a[l] + b[l])
    }
    if x.len() < LANES {
        return row_sum(|i| x[i], x.len(), 0.0, |a, b| a + b);
    }
    let nv = x.len() / LANES;
    let vector = |i: usize| -> V { std::array::from_fn(|l| x[i * LANES + l]) };
    let lanes = row_sum(vector, nv, [0.0; LANES], add);
    let tail = x[nv * LANES..].iter().fold(0f32, |t, &v| t + v);
    lanes.iter().fold(tail, |t, &v| t + v)
}

/// `SumKernel.cpp` `row_sum` (ilp factor 4) over `size` elements `load(i)`.
fn row_sum<T: Copy>(load: impl Fn(usize) -> T, size: usize, zero: T, add: fn(T, T) -> T) -> T {
    const ILP: usize = 4;
    const LEVELS: usize = 4;
    let rows = size / ILP;
    // multi_row_sum over a (rows, 4) view
    let level_power = 4.max(ceil_log2(rows) / LEVELS as u32);
    let step = 1usize << level_power;
    let mask = step - 1;
    let mut acc = [[zero; ILP]; LEVELS];
    let mut i = 0;
    while i + step <= rows {
        for _ in 0..step {
            for (k, a) in acc[0].iter_mut().enumerate() {
                *a = add(*a, load(i * ILP + k));
            }
            i += 1;
        }
        for j in 1..LEVELS {
            let (lower, upper) = acc.split_at_mut(j);
            for (a, b) in upper[0].iter_mut().zip(lower[j - 1].iter_mut()) {
                *a = add(*a, *b);
                *b = zero;
            }
            if i & (mask << (j as u32 * level_power)) != 0 {
                break;
            }
        }
    }
    for i in i..rows {
        for (k, a) in acc[0].iter_mut().enumerate() {
            *a = add(*a, load(i * ILP + k));
        }
    }
    let mut partial = acc[0];
    for level in &acc[1..] {
        for (p, &l) in partial.iter_mut().zip(level) {
            *p = add(*p, l);
        }
    }
    for i in rows * ILP..size {
        partial[0] = add(partial[0], load(i));
    }
    (1..ILP).fold(partial[0], |t, k| add(t, partial[k]))
}

/// c10's `CeilLog2`.
fn ceil_log2(x: usize) -> u32 {
    if x <= 2 {
        1
    } else {
        usize::BITS - (x - 1).leading_zeros()
    }
}

fn knn(img: &RangeImage, pixel_class: &[u8], classes: usize, p: Knn) -> Vec<u8> {
    let range = proj_range(img);
    let weights = knn_weights(p.search, p.sigma);
    let n = p.search * p.search;
    let centre = (n - 1) / 2;
    let mut dist = vec![0f32; n];
    let mut label = vec![0u8; n];
    let mut order: Vec<usize> = (0..n).collect();
    let mut votes = vec![0u32; classes + 2];
    img.point_pixel
        .iter()
        .zip(&img.depth)
        .map(|(px, &d)| {
            window(img, px, p.search, |k, q| {
                let (r, c) = match q {
                    None => (0.0, 0),
                    Some(q) if range[q] < 0.0 => (f32::INFINITY, pixel_class[q]),
                    Some(q) => (range[q], pixel_class[q]),
                };
                let r = if k == centre { d } else { r };
                dist[k] = (r - d).abs() * weights[k];
                label[k] = c;
            });
            // the k smallest, ties to the lowest window index
            order.sort_by(|&a, &b| dist[a].total_cmp(&dist[b]).then(a.cmp(&b)));
            votes.iter_mut().for_each(|v| *v = 0);
            for &j in &order[..p.k.min(n)] {
                let invalid = p.cutoff > 0.0 && dist[j] > p.cutoff;
                let bin = if invalid {
                    classes + 1
                } else {
                    label[j] as usize
                };
                votes[bin] += 1;
            }
            // argmax over classes 1..=C, the first on ties
            let mut best = 1;
            for c in 1..=classes {
                if votes[c] > votes[best] {
                    best = c;
                }
            }
            best as u8
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 3×5 image: points 0..4 own pixels of row 1; point 5 shares point 1's pixel, farther.
    fn image() -> RangeImage {
        let (h, w) = (3, 5);
        let mut index = vec![-1; h * w];
        for c in 0..5 {
            index[w + c] = c as i32;
        }
        RangeImage {
            height: h,
            width: w,
            point_pixel: vec![[1, 0], [1, 1], [1, 2], [1, 3], [1, 4], [1, 1]],
            depth: vec![10.0, 5.0, 20.0, 20.0, 20.0, 19.5],
            index,
        }
    }

    #[test]
    fn direct_takes_the_own_pixel() {
        let img = image();
        let mut cls = vec![0u8; 15];
        cls[5..10].copy_from_slice(&[1, 2, 3, 3, 3]);
        assert_eq!(
            backproject(&img, &cls, 3, Rule::Direct),
            vec![1, 2, 3, 3, 3, 2]
        );
    }

    #[test]
    fn nla_takes_the_nearest_range_in_the_window() {
        let img = image();
        let mut cls = vec![0u8; 15];
        cls[5..10].copy_from_slice(&[1, 2, 3, 1, 1]);
        let out = backproject(&img, &cls, 3, Rule::Nla);
        // owners keep their pixel; point 5 (19.5 m) is nearest to pixel (1, 2) at 20 m: class 3
        assert_eq!(out, vec![1, 2, 3, 1, 1, 3]);
    }

    #[test]
    fn knn_votes_with_the_nearest_ranges() {
        let img = image();
        let mut cls = vec![0u8; 15];
        cls[5..10].copy_from_slice(&[1, 2, 3, 3, 3]);
        let out = backproject(&img, &cls, 3, Rule::Knn(Knn::default()));
        // point 5 (19.5 m, in pixel (1, 1) of class 2): its own range votes class 2 at distance 0;
        // (1, 2) and (1, 3) at 20 m are 0.5 m away times their weights (< 1): class 3 wins 2 to 1
        assert_eq!(out[5], 3);
        // point 1 (5 m): only its own vote is within the cutoff
        assert_eq!(out[1], 2);
        let g = knn_weights(5, 1.0);
        assert!(g[12] < g[0] && g[0] < 1.0);
    }
}
