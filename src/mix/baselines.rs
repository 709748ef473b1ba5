//! The mixing baselines LaserMix is compared with, on the same pairs: CutMix and Cutout (a box in
//! the range view), Mixup (a random point partition) and Mix3D (the union); PolarMix is in
//! [`super::polarmix`].

use super::range::Rect;
use super::Picks;
use crate::core::rng::Rng;
use crate::core::scan::Scan;
use crate::geometry::range_image::{project, RangeSpec};

/// CutMix's box in the range view of a scan: area fraction 1 − λ with λ ~ U(0, 1), centre
/// uniform, clipped to the image (rows `[row0, row0 + rows)`, columns alike). The range-view
/// variant draws its own ([`Rect::draw`]); both are recorded in one form.
pub fn random_box(spec: &RangeSpec, rng: &mut Rng) -> Rect {
    let cut = (1.0 - rng.f64()).sqrt();
    let (h, w) = (spec.height as f64, spec.width as f64);
    let (bh, bw) = ((h * cut).floor(), (w * cut).floor());
    let (cy, cx) = (rng.range(0.0, h), rng.range(0.0, w));
    let clip = |v: f64, n: f64| v.clamp(0.0, n) as usize;
    let (r0, r1) = (clip(cy - bh / 2.0, h), clip(cy + bh / 2.0, h));
    let (c0, c1) = (clip(cx - bw / 2.0, w), clip(cx + bw / 2.0, w));
    Rect {
        row0: r0,
        rows: r1 - r0,
        col0: c0,
        cols: c1 - c0,
    }
}

/// Whether each point's range-view pixel lies in the box.
/// (A point without a pixel, at the origin, is outside it.)
pub fn in_box(scan: &Scan, spec: &RangeSpec, bx: &Rect) -> Vec<bool> {
    project(scan, spec)
        .point_pixel
        .iter()
        .map(|&[r, c]| {
            let pixel = usize::try_from(r).ok().zip(usize::try_from(c).ok());
            pixel.is_some_and(|(r, c)| bx.contains(r, c))
        })
        .collect()
}

/// CutMix: output 1 = A outside the box, then B inside it; output 2 = B outside, then A inside.
pub fn cutmix(a: &Scan, b: &Scan, spec: &RangeSpec, bx: &Rect) -> (Picks, Picks) {
    let (ina, inb) = (in_box(a, spec, bx), in_box(b, spec, bx));
    let mut o1 = Picks::default();
    let mut o2 = Picks::default();
    (0..a.len()).filter(|&i| !ina[i]).for_each(|i| o1.push_a(i));
    (0..b.len()).filter(|&i| inb[i]).for_each(|i| o1.push_b(i));
    (0..b.len()).filter(|&i| !inb[i]).for_each(|i| o2.push_b(i));
    (0..a.len()).filter(|&i| ina[i]).for_each(|i| o2.push_a(i));
    (o1, o2)
}

/// Cutout: output 1 = A with the box emptied; output 2 = B with the same box emptied.
pub fn cutout(a: &Scan, b: &Scan, spec: &RangeSpec, bx: &Rect) -> (Picks, Picks) {
    let (ina, inb) = (in_box(a, spec, bx), in_box(b, spec, bx));
    let mut o1 = Picks::default();
    let mut o2 = Picks::default();
    (0..a.len()).filter(|&i| !ina[i]).for_each(|i| o1.push_a(i));
    (0..b.len()).filter(|&i| !inb[i]).for_each(|i| o2.push_b(i));
    (o1, o2)
}

/// Mixup as a random point partition: every point of A, then of B, goes to output 1 or 2 with p = 0.5.
pub fn mixup(a: &Scan, b: &Scan, rng: &mut Rng) -> (Picks, Picks) {
    let mut o1 = Picks::default();
    let mut o2 = Picks::default();
    for i in 0..a.len() {
        if rng.next_u64() >> 63 == 0 {
            o1.push_a(i)
        } else {
            o2.push_a(i)
        }
    }
    for i in 0..b.len() {
        if rng.next_u64() >> 63 == 0 {
            o1.push_b(i)
        } else {
            o2.push_b(i)
        }
    }
    (o1, o2)
}

/// Mix3D: output 1 = A then B; output 2 = B then A.
pub fn mix3d(a: &Scan, b: &Scan) -> (Picks, Picks) {
    let mut o1 = Picks::default();
    let mut o2 = Picks::default();
    (0..a.len()).for_each(|i| o1.push_a(i));
    (0..b.len()).for_each(|i| o1.push_b(i));
    (0..b.len()).for_each(|i| o2.push_b(i));
    (0..a.len()).for_each(|i| o2.push_a(i));
    (o1, o2)
}
