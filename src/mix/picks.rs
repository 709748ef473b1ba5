//! Which input point each output point is, as segments of consecutive input points from one source.
//! Sensor-ordered scans keep each beam contiguous, so a LaserMix output is a few thousand segments
//! copied with `memcpy`, not a per-point gather.

use crate::core::scan::Scan;

/// The provenance of an output scan: (from B, first input index, length) segments, in output order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Picks {
    segs: Vec<(bool, u32, u32)>,
    len: usize,
}

impl Picks {
    #[inline]
    fn push(&mut self, from_b: bool, i: u32, n: u32) {
        if n == 0 {
            return;
        }
        self.len += n as usize;
        if let Some(last) = self.segs.last_mut() {
            if last.0 == from_b && last.1 + last.2 == i {
                last.2 += n;
                return;
            }
        }
        self.segs.push((from_b, i, n));
    }
    /// Appends input point `i` of A.
    pub fn push_a(&mut self, i: usize) {
        self.push(false, i as u32, 1);
    }
    /// Appends input point `i` of B.
    pub fn push_b(&mut self, i: usize) {
        self.push(true, i as u32, 1);
    }
    /// Appends a run of input points `start..start + n` of A (or B).
    pub fn push_run(&mut self, from_b: bool, start: usize, n: usize) {
        self.push(from_b, start as u32, n as u32);
    }
    /// Appends the segments of another list.
    pub fn append(&mut self, other: &Picks) {
        for &(b, i, n) in &other.segs {
            self.push(b, i, n);
        }
    }
    /// The number of output points.
    pub fn len(&self) -> usize {
        self.len
    }
    /// Whether the output has no points.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// (from A, from B) counts.
    pub fn counts(&self) -> (usize, usize) {
        let b: usize = self.segs.iter().filter(|s| s.0).map(|s| s.2 as usize).sum();
        (self.len - b, b)
    }
    /// The output as (from B, first input index, length) segments, in output order.
    pub fn segments(&self) -> impl Iterator<Item = (bool, usize, usize)> + '_ {
        self.segs
            .iter()
            .map(|&(b, i, n)| (b, i as usize, n as usize))
    }
    /// Materialises the output of row-major arrays of `width` values per point (A's and B's
    /// points as `[N, width]` arrays, every column kept): segment by segment, one copy each.
    /// Panics where a segment lies outside its array.
    pub fn gather_rows<T: Copy>(&self, a: &[T], b: &[T], width: usize) -> Vec<T> {
        let mut out = Vec::with_capacity(self.len * width);
        for &(from_b, i, n) in &self.segs {
            let src = if from_b { b } else { a };
            out.extend_from_slice(&src[i as usize * width..(i + n) as usize * width]);
        }
        out
    }
    /// Every output point as (from_b, input index).
    pub fn iter(&self) -> impl Iterator<Item = (bool, usize)> + '_ {
        self.segs
            .iter()
            .flat_map(|&(b, i, n)| (i..i + n).map(move |k| (b, k as usize)))
    }
    /// Materialises the output: every column of A and B, in pick order.
    pub fn gather(&self, a: &Scan, b: &Scan) -> Scan {
        let col = |ca: Option<&[f32]>, cb: Option<&[f32]>| gather_col(&self.segs, self.len, ca, cb);
        let either = |x: bool, y: bool| x || y;
        Scan {
            x: col(Some(&a.x), Some(&b.x)),
            y: col(Some(&a.y), Some(&b.y)),
            z: col(Some(&a.z), Some(&b.z)),
            intensity: col(Some(&a.intensity), Some(&b.intensity)),
            ring: either(a.ring.is_some(), b.ring.is_some())
                .then(|| gather_col(&self.segs, self.len, a.ring.as_deref(), b.ring.as_deref())),
            time: either(a.time.is_some(), b.time.is_some())
                .then(|| gather_col(&self.segs, self.len, a.time.as_deref(), b.time.as_deref())),
            labels: either(a.labels.is_some(), b.labels.is_some()).then(|| {
                gather_col(
                    &self.segs,
                    self.len,
                    a.labels.as_deref(),
                    b.labels.as_deref(),
                )
            }),
        }
    }
}

/// One column, segment by segment; a side without the column gives defaults.
fn gather_col<T: Copy + Default>(
    segs: &[(bool, u32, u32)],
    len: usize,
    a: Option<&[T]>,
    b: Option<&[T]>,
) -> Vec<T> {
    let mut out = Vec::with_capacity(len);
    for &(from_b, i, n) in segs {
        let (i, n) = (i as usize, n as usize);
        match if from_b { b } else { a } {
            Some(src) => out.extend_from_slice(&src[i..i + n]),
            None => out.resize(out.len() + n, T::default()),
        }
    }
    out
}
